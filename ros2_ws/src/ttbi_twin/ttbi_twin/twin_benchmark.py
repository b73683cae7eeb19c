"""Benchmark of the twin: lockstep latency and real-time factor.

    python -m ttbi_twin.twin_benchmark [--exchanges 10000] [--domain-id N] [--skip-run]

1. Lockstep exchange latency: starts the vehicle and track-bridge nodes on the default
   scenario, puts them in the static start state, then times N exchanges of the STM loop
   (both predictions in parallel, the previous commit riding along), and reports p50, p99
   and the median of each tenth of the run, which shows whether latency grows with the run.
2. Real-time factor: the whole twin on the default scenario (three processes) and the
   in-process runner on the same scenario, in the same run.
Run it on a quiet machine; numbers go into BENCHMARKS.md by hand.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor

from ttbi_common.machine import cpu_model
from ttbi_common.scenario import load_scenario_file
from ttbi_io.constants import TRACK_BRIDGE_STEP_SERVICE, VEHICLE_STEP_SERVICE
from ttbi_contact.runner import run_simulation
from ttbi_contact.simulation import build_simulation, resolve_scenario
from ttbi_contact.step_paths import STEP_OVERLAPPED
from ttbi_interfaces.srv import TrackBridgeStep, VehicleStep

from .ros_proxies import LockstepExchange, ServiceLink, TrackBridgeProxy, VehicleProxy
from .twin import node_command, stop_process, twin_environment


def exchange_latency(scenario: Path, n_exchanges: int, env: dict) -> np.ndarray:
    """Seconds per lockstep exchange, for n_exchanges consecutive exchanges."""
    nodes = [subprocess.Popen(node_command(kind, scenario), env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL) for kind in ("vehicle", "track_bridge")]
    import os
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    rclpy.init()
    try:
        node = rclpy.create_node("ttbi_twin_benchmark")
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        sim = build_simulation(load_scenario_file(scenario))
        exchange = LockstepExchange()
        links = [ServiceLink(node, executor, VehicleStep, VEHICLE_STEP_SERVICE, "vehicle", 10.0),
                 ServiceLink(node, executor, TrackBridgeStep, TRACK_BRIDGE_STEP_SERVICE, "track-bridge", 10.0)]
        deadline = time.monotonic() + 60
        while not all(link.client.service_is_ready() for link in links):
            if time.monotonic() > deadline:
                raise RuntimeError("the nodes did not appear within 60 s")
            executor.spin_once(timeout_sec=0.05)
        vehicle = VehicleProxy(sim.vehicle, links[0], exchange)
        track = TrackBridgeProxy(sim.track_bridge, links[1], exchange)
        stm = sim.marching(STEP_OVERLAPPED, vehicle=vehicle, track_bridge=track)
        state = stm.static_start()
        dt = sim.solver.coarse_step_s
        zones = sim.contact.zones(sim.vehicle.wheel_positions_m(0.0))
        rail = track.rail_interface(zones.samples, state.point_x_m)
        loads = rail.load_vector(state.point_x_m, state.point_force_N)
        times = np.empty(n_exchanges)
        for n in range(1, n_exchanges + 1):
            t0 = time.perf_counter()
            pv = vehicle.predict_async(n, dt, state.wheel_force_N)
            pt = track.predict_async(n, dt, rail.dofs, loads)
            pv.result()
            pt.result()
            times[n - 1] = time.perf_counter() - t0
            vehicle.commit(n, dt, state.wheel_force_N)
            track.commit(n, dt, rail.dofs, loads)
        node.destroy_node()
        return times
    finally:
        if rclpy.ok():
            rclpy.shutdown()
        for proc in nodes:
            stop_process(proc)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--exchanges", type=int, default=10000)
    parser.add_argument("--domain-id", type=int, default=77)
    parser.add_argument("--skip-run", action="store_true", help="latency only, no full twin run")
    args = parser.parse_args(argv)
    scenario = resolve_scenario(None).resolve()
    env = twin_environment(args.domain_id)
    print(f"machine: 2 processes per exchange on {__import__('os').cpu_count()} cores, {cpu_model()}; "
          f"{time.strftime('%Y-%m-%d %H:%M')}")
    times = exchange_latency(scenario, args.exchanges, env) * 1e3
    tenths = [float(np.median(chunk)) for chunk in np.array_split(times, 10)]
    print(f"lockstep exchange (vehicle + track-bridge in parallel, default scenario), {times.size} exchanges: "
          f"p50 {np.percentile(times, 50):.3f} ms, p99 {np.percentile(times, 99):.3f} ms, max {times.max():.2f} ms")
    print("  median per tenth of the run (ms): " + ", ".join(f"{v:.3f}" for v in tenths))
    if args.skip_run:
        return 0
    t0 = time.perf_counter()
    run_simulation(build_simulation(load_scenario_file(scenario)))
    wall_local = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        code = subprocess.run([sys.executable, "-m", "ttbi_twin.twin", str(scenario), "--output", f"{tmp}/twin",
                               "--domain-id", str(args.domain_id)], env=env, capture_output=True, text=True).returncode
        wall_twin = time.perf_counter() - t0
        summary = json.loads(Path(f"{tmp}/twin/summary.json").read_text()) if code == 0 else None
    if summary is None:
        print(f"twin run failed (exit {code})")
        return 1
    sim_t = summary["simulated_time_s"]
    exchanges = summary["steps"] + 1          # one per step (stm.py), and the last commit
    print(f"in-process: {wall_local:.2f} s wall for {sim_t:.3f} s simulated (real-time factor {sim_t / wall_local:.2f})")
    print(f"twin:       {wall_twin:.2f} s wall incl. start-up, coordinator loop {summary['wall_time_s']:.2f} s "
          f"(real-time factor {sim_t / summary['wall_time_s']:.2f}); {summary['steps']} steps, "
          f"{summary['mean_iterations']:.2f} iterations per step, about {exchanges:.0f} exchanges "
          f"({1e3 * summary['wall_time_s'] / exchanges:.3f} ms each); slowdown vs in-process "
          f"{summary['wall_time_s'] / wall_local:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
