"""What a run produces: time histories in memory, a rosbag2/MCAP bag, and summary.json.

Topics (README "Outputs"), all stamped in simulation time:
- /clock                                rosgraph_msgs/Clock         at every sensor sample
- /ttbi/bridge/accel/<station>          sensor_msgs/Imu             deck acceleration, linear_acceleration.z
                                                                    (m/s^2, up, gravity excluded)
- /ttbi/bridge/displacement/<station>   geometry_msgs/PointStamped  deck displacement point.z (m, up),
                                                                    point.x = station position (m)
- /ttbi/bridge/interface_force          ttbi_interfaces/InterfaceForce  ballast-deck force (N, down)
- /ttbi/vehicle/<car>/body_accel        sensor_msgs/Imu             car body acceleration (m/s^2, up)
- /ttbi/contact/wheel_rail_force        ttbi_interfaces/WheelRailForces at every committed solver step
Sensors sample at sensors.sample_rate_Hz in simulation time; the wheel-rail forces are a
simulation result, kept at the solver's own (adaptive) step so that impact peaks survive.

The bag is what the twin's recorder writes for the same run: every topic offered reliable and
transient-local (SENSOR_QOS_PROFILE), log times = the wall-clock time the run started plus the
simulation time of the message (header stamps and /clock stay in simulation time), and
metadata.yaml custom_data naming the scenario, the bridge (its hash), the run's wall-clock start,
the vehicle's speed and acceleration, its bridge frequencies and stations (bag_custom_data).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from ttbi_bridge.track_bridge_scenario import bridge_sha256
from ttbi_common.scenario import scenario_hash
from ttbi_io.bag import Rosbag2Writer
from ttbi_io.bag_metadata import RECORDED_UTC_KEY, utc_iso
from ttbi_io.cdr import split_ns
from ttbi_io.constants import (CLOCK_TOPIC, CLOCK_TYPE, IMU_TYPE, INTERFACE_FORCE_TYPE, INTERFACE_TOPIC,
                               POINT_TYPE, SENSOR_QOS_PROFILE, WHEEL_FORCE_TOPIC, WHEEL_FORCES_TYPE, accel_topic,
                               body_accel_topic, displacement_topic)
from ttbi_io.sample_messages import (bridge_sample_messages, clock_message, vehicle_sample_messages,
                                     wheel_force_message)
from ttbi_vehicle.longitudinal_motion import speed_at_mps

from ..assessment.force_filter import max_lowpass_force_N
from ..assessment.verdict import run_verdict
from ..solver.subsystems import RemoteTrackBridge, RemoteVehicle

def _stack(rows: list, width: int) -> np.ndarray:
    """Rows of equal length as a 2-D array (also when there are no rows or no columns)."""
    return np.array(rows, dtype=float).reshape(len(rows), width)


class RunRecorder:
    """Collects the histories of one run and writes them to a bag as they come (a listener of
    StaggeredTimeMarching.run: ``on_step``, ``on_sample``)."""

    def __init__(self, sim, output_dir: Path | None, compression: str | None = "zstd", write_bag: bool = True):
        self.sim = sim
        self.output_dir = output_dir
        tb = sim.track_bridge
        self.stations = list(tb.station_names)
        self.cars = list(sim.vehicle.car_ids)
        self.wheel_ids = list(sim.vehicle.wheel_ids)
        self.sample_t, self.acc, self.disp, self.interface, self.body_acc = [], [], [], [], []
        self.step_t, self.step_dt, self.wheel_force, self.iterations = [], [], [], []
        self.point_wheel, self.point_force = [], []      # per step: each contact point's wheel and force
        self.interface_local_max = None                  # per ballast-deck connection: largest force so far
        self._deferred = []
        self._arrays = None             # (steps, samples) recorded and arrays() of them
        # Subsystems behind services hand their readings over later (subsystems.RemoteTrackBridge)
        self._remote = isinstance(tb, RemoteTrackBridge) and isinstance(sim.vehicle, RemoteVehicle)
        self.bag = None
        # log time of a message = wall-clock start of the run + its simulation time (ns)
        self.log_t0_ns = time.time_ns()
        if output_dir is not None and write_bag:
            # crash_safe: every full chunk goes out with a summary and footer, so a killed run's
            # bag opens in any reader (the finished file is byte for byte the same)
            self.bag = Rosbag2Writer(output_dir / "bag", compression=compression, crash_safe=True)
            topics = [(CLOCK_TOPIC, CLOCK_TYPE)]
            for s in self.stations:
                topics += [(accel_topic(s), IMU_TYPE), (displacement_topic(s), POINT_TYPE)]
            if tb.track.model == "ballasted":
                topics.append((INTERFACE_TOPIC, INTERFACE_FORCE_TYPE))
            topics += [(body_accel_topic(c), IMU_TYPE) for c in self.cars]
            topics.append((WHEEL_FORCE_TOPIC, WHEEL_FORCES_TYPE))
            for topic, msg_type in topics:
                self.bag.add_topic(topic, msg_type, offered_qos_profiles=[SENSOR_QOS_PROFILE])
            self.bag.set_custom_data(bag_custom_data(sim, utc_iso(self.log_t0_ns)))

    # ------------------------------------------------------------------ recording
    def on_sample(self, t: float) -> None:
        """Sensor readings of the committed state at a sample instant t (s).

        Subsystems behind ROS 2 services hand their readings over with a later exchange
        (ttbi_twin.ros_proxies.SampleLater); without a bag to write they are collected at the end."""
        tb, vehicle = self.sim.track_bridge, self.sim.vehicle
        if self._remote:
            # Both requests first: the first result() flushes both proxies' commits.
            readings, body_later = tb.sensor_readings_later(t), vehicle.body_accelerations_later(t)
            if self.bag is None:
                self._deferred.append((t, readings, body_later))
                return
            r, body = readings.result(), body_later.result()
        else:
            r = tb.sensor_readings(t)
            body = vehicle.body_accelerations_mps2(t)
        self._append_sample(t, r, body)
        if self.bag is None:
            return
        _, _, ns = split_ns(t)
        tb = self.sim.track_bridge
        ballasted = tb.track.model == "ballasted"
        messages = [clock_message(t)]
        messages += bridge_sample_messages(t, self.stations, tb.station_x, r["acc_mps2"], r["disp_m"],
                                           tb.deck_link_x if ballasted else None, r["interface_forces_N"])
        messages += vehicle_sample_messages(t, self.cars, body)
        self.bag.write_serialized_many(messages, self.log_t0_ns + ns)

    def _append_sample(self, t: float, r: dict, body: np.ndarray) -> None:
        self.sample_t.append(t)
        self.acc.append(r["acc_mps2"])
        self.disp.append(r["disp_m"])
        self.interface.append(r["interface_force_total_N"])
        local = np.asarray(r["interface_forces_N"], dtype=float)
        self.interface_local_max = local.copy() if self.interface_local_max is None else np.maximum(
            self.interface_local_max, local)
        self.body_acc.append(body)

    def collect_deferred(self) -> None:
        """Take the sensor readings that were still on their way (remote subsystems)."""
        for t, readings, body in self._deferred:
            self._append_sample(t, readings.result(), body.result())
        self._deferred = []

    def on_step(self, t: float, dt: float, state, iterations: int) -> None:
        """Wheel-rail contact state of a committed solver step.

        Only what the step produced is kept here; the wheel positions and contact-point counts
        of all steps are derived in one pass by :meth:`arrays`."""
        self.step_t.append(t)
        self.step_dt.append(dt)
        self.wheel_force.append(state.wheel_force_N.copy())
        self.point_wheel.append(state.point_wheel)
        self.point_force.append(state.point_force_N)
        self.iterations.append(iterations)
        if self.bag is None:
            return
        topic, data = wheel_force_message(t, self.wheel_ids, self.sim.vehicle.wheel_positions_m(t), state)
        self.bag.write_serialized(topic, data, self.log_t0_ns + split_ns(t)[2])

    def _contact_points(self) -> np.ndarray:
        """Number of contact points that carry force, per step and wheel (ContactState.counts)."""
        n_w = len(self.wheel_ids)
        if not self.point_wheel:
            return np.zeros((0, n_w), dtype=int)
        sizes = np.array([w.size for w in self.point_wheel])
        step = np.repeat(np.arange(sizes.size), sizes)
        wheel = np.concatenate(self.point_wheel)
        carries = np.concatenate(self.point_force) > 0.0
        flat = np.bincount(step[carries] * n_w + wheel[carries], minlength=sizes.size * n_w)
        return flat.reshape(sizes.size, n_w).astype(int)

    # ------------------------------------------------------------------ results
    def arrays(self) -> dict:
        """The histories as numpy arrays (sample-rate and solver-step series), made once for the
        steps and samples recorded so far (the summary and the caller both ask for them; for a
        long train they are millions of values)."""
        key = (len(self.step_t), len(self.sample_t))
        cached = self._arrays
        if cached is not None and cached[0] == key:
            return cached[1]
        arrays = self._make_arrays()
        self._arrays = (key, arrays)
        return arrays

    def _make_arrays(self) -> dict:
        return {
            "sample_t_s": np.array(self.sample_t),
            "bridge_acc_mps2": _stack(self.acc, len(self.stations)),
            "bridge_disp_m": _stack(self.disp, len(self.stations)),
            "interface_force_N": np.array(self.interface),
            "body_acc_mps2": _stack(self.body_acc, len(self.cars)),
            "step_t_s": np.array(self.step_t),
            "step_dt_s": np.array(self.step_dt),
            "wheel_force_N": _stack(self.wheel_force, len(self.wheel_ids)),
            "wheel_x_m": np.asarray(self.sim.vehicle.wheel_positions_m(np.array(self.step_t)[:, None]),
                                    dtype=float).reshape(-1, len(self.wheel_ids)),
            "contact_points": self._contact_points(),
            "iterations": np.array(self.iterations, dtype=int),
            "interface_force_local_max_N": (self.interface_local_max if self.interface_local_max is not None
                                            else np.zeros(0)),
        }

    def summary(self, complete: bool, wall_time_s: float, error: str | None = None) -> dict:
        """summary.json of the run (docs/outputs.md); a run stopped before its first step or sample
        has the figures of no steps and no samples (_step_figures, _sample_figures)."""
        a = self.arrays()
        sim = self.sim
        tb = sim.track_bridge
        static = sim.stm.static_loads_N
        steps = _step_figures(a, sim.solver.coarse_step_s)
        samples = self._sample_figures(a)
        ballasted = tb.track.model == "ballasted"
        out = {
            "scenario": sim.scenario.get("name", ""),
            "scenario_sha256": scenario_hash(sim.scenario),
            "complete": bool(complete),
            "simulated_time_s": steps["simulated_time_s"],
            "planned_time_s": float(sim.run.duration_s),
            **_motion_summary(sim.vehicle, steps["simulated_time_s"]),
            "static_wheel_load_N": float(np.mean(static)) if static is not None else None,
            "static_wheel_loads_N": [float(v) for v in static] if static is not None else [],
            **{k: steps[k] for k in ("max_wheel_rail_force_N", "min_wheel_rail_force_N", "contact_loss_steps",
                                     "max_contact_points")},
            "max_bridge_acc_mps2": samples["max_bridge_acc_mps2"],
            "max_bridge_disp_m": samples["max_bridge_disp_m"],
            "max_interface_force_N": samples["max_interface_force_N"] if ballasted else None,
            "track_weight_on_bridge_N": tb.track_weight_on_bridge_N if ballasted else None,
            **_interface_force_summary(self, a),
            "max_body_acc_mps2": samples["max_body_acc_mps2"],
            "bridge_periods_s": [float(1.0 / f) for f in tb.bridge_frequencies_Hz[:3]],
            "loaded_bridge_frequencies_Hz": _local_model(tb).loaded_bridge_frequencies_Hz(3),
            "steps": int(len(self.step_t)),
            **{k: steps[k] for k in ("fine_steps", "mean_iterations", "max_iterations")},
            "sample_rate_Hz": float(tb.sensors.sample_rate_Hz),
            "samples": int(len(self.sample_t)),
            "wall_time_s": float(wall_time_s),
        }
        has_steps = a["wheel_force_N"].size > 0
        wf = a["wheel_force_N"]
        cutoff = sim.contact.params.reported_force_lowpass_Hz
        if cutoff is not None and has_steps:
            # contact.reported_force_lowpass_Hz: the force also low-pass filtered (force_filter.py).
            out["wheel_rail_force_lowpass_Hz"] = cutoff
            out["max_wheel_rail_force_lowpass_N"] = max_lowpass_force_N(a["step_t_s"], wf, cutoff)
        # the end-of-run verdict (verdict.py), of a complete run only: half a train proves nothing
        out["verdict"] = run_verdict(sim, a) if complete else None
        if error:
            out["error"] = error
        if self.bag is not None:
            out["bag"] = str(self.bag.folder)
            out["bag_message_counts"] = self.bag.message_counts()
        return out

    def _sample_figures(self, a: dict) -> dict:
        """The peaks of the sensor samples: per station, per car, the deck total (empty or None
        without samples)."""
        if not self.sample_t:
            return {"max_bridge_acc_mps2": {}, "max_bridge_disp_m": {}, "max_interface_force_N": None,
                    "max_body_acc_mps2": {}}
        return {"max_bridge_acc_mps2": {s: float(np.max(np.abs(a["bridge_acc_mps2"][:, i])))
                                        for i, s in enumerate(self.stations)},
                "max_bridge_disp_m": {s: float(np.max(np.abs(a["bridge_disp_m"][:, i])))
                                      for i, s in enumerate(self.stations)},
                "max_interface_force_N": float(a["interface_force_N"].max()) if a["interface_force_N"].size else None,
                "max_body_acc_mps2": {c: float(np.max(np.abs(a["body_acc_mps2"][:, i])))
                                      for i, c in enumerate(self.cars)}}

    def close(self) -> None:
        if self.bag is not None and not self.bag.closed:
            self.bag.close()


def _step_figures(a: dict, coarse_step_s: float) -> dict:
    """The figures of the solver steps: simulated time, wheel-rail force peaks, contact loss and
    points, fine steps and iterations (those of no steps for a run stopped before its first)."""
    wf = a["wheel_force_N"]
    if wf.size == 0:
        return {"simulated_time_s": 0.0, "max_wheel_rail_force_N": None, "min_wheel_rail_force_N": None,
                "contact_loss_steps": 0, "max_contact_points": 0, "fine_steps": 0, "mean_iterations": 0.0,
                "max_iterations": 0}
    return {"simulated_time_s": float(a["step_t_s"][-1]),
            "max_wheel_rail_force_N": float(wf.max()), "min_wheel_rail_force_N": float(wf.min()),
            "contact_loss_steps": int(np.sum(np.any(a["contact_points"] == 0, axis=1))),
            "max_contact_points": int(a["contact_points"].max()),
            "fine_steps": int(np.sum(a["step_dt_s"] < coarse_step_s * (1 - 1e-9))),
            "mean_iterations": float(np.mean(a["iterations"])), "max_iterations": int(np.max(a["iterations"]))}


def _motion_summary(vehicle, simulated_time_s: float) -> dict:
    """The vehicle's motion along the track (ttbi_vehicle.longitudinal_motion): its speed at t = 0
    (m/s), its constant acceleration (m/s^2, < 0 braking) and its speed at the end of the
    simulated time (m/s)."""
    return {"vehicle_speed_mps": float(vehicle.speed_mps),
            "vehicle_acceleration_mps2": float(vehicle.acceleration_mps2),
            "vehicle_speed_end_mps": float(speed_at_mps(vehicle.speed_mps, vehicle.acceleration_mps2,
                                                        simulated_time_s))}


def bag_custom_data(sim, recorded_utc: str | None = None) -> dict:
    """What a bag of this run says about itself (metadata.yaml custom_data): scenario name and
    SHA-256, the bridge's SHA-256 (ttbi_bridge.track_bridge_scenario.bridge_sha256: the same for
    every pass over one bridge), the run's wall-clock start ``recorded_utc`` (ISO 8601 UTC, where
    given: the header stamps are simulation time from 0), the vehicle's speed at t = 0 (m/s) and
    constant acceleration (m/s^2), bare bridge periods (s) and loaded bridge frequencies (Hz) as
    in summary.json, the sensor stations' positions along the bridge (m), the bridge length (m),
    the RSSI positions (m) and the track's weight on the bridge (N; null without ballasted
    track), so that the analysis can say where a sensor is, where the train was, mark the RSSI
    and split the interface force, and the finder when a pass was and over which bridge."""
    tb = sim.track_bridge
    local = _local_model(tb)
    rssi = ((sim.scenario.get("irregularities") or {}).get("rssi")) or []
    out = {"scenario": sim.scenario.get("name", ""), "scenario_sha256": scenario_hash(sim.scenario),
           "bridge_sha256": bridge_sha256(sim.scenario)}
    if recorded_utc is not None:
        out[RECORDED_UTC_KEY] = str(recorded_utc)
    return {**out,
            "vehicle_speed_mps": float(sim.vehicle.speed_mps),
            "vehicle_acceleration_mps2": float(sim.vehicle.acceleration_mps2),
            "bridge_periods_s": [float(1.0 / f) for f in tb.bridge_frequencies_Hz[:3]],
            "loaded_bridge_frequencies_Hz": [float(f) for f in local.loaded_bridge_frequencies_Hz(3)],
            "station_x_m": {name: float(x) for name, x in zip(tb.station_names, tb.station_x)},
            "bridge_length_m": float(local.bridge.length_m),
            "rssi_x_m": [float(r["position_m"]) for r in rssi],
            "track_weight_on_bridge_N": float(tb.track_weight_on_bridge_N) if tb.track.model == "ballasted" else None}


def _local_model(track_bridge):
    """The in-process track-bridge model (a twin's proxy holds one of the same scenario)."""
    return getattr(track_bridge, "local", track_bridge)


def _interface_force_summary(recorder: RunRecorder, a: dict) -> dict:
    """Ballast-deck forces (N, downward): the largest single connection over the run, total and
    train-induced (minus that connection's share of the track's weight) and where it is, the
    deck total's train-induced part (its total is max_interface_force_N), and per connection
    (positions interface_connection_x_m) the largest train-induced force over the run."""
    tb = recorder.sim.track_bridge
    if tb.track.model != "ballasted" or not recorder.sample_t or a["interface_force_local_max_N"].size == 0:
        return {"max_interface_force_train_N": None, "max_local_interface_force_N": None,
                "max_local_interface_force_train_N": None, "max_local_interface_force_train_x_m": None,
                "interface_connection_x_m": [], "local_interface_force_max_train_N": []}
    local_train = a["interface_force_local_max_N"] - _local_model(tb).dead_interface_forces_N
    return {"max_interface_force_train_N": float(a["interface_force_N"].max() - tb.track_weight_on_bridge_N),
            "max_local_interface_force_N": float(a["interface_force_local_max_N"].max()),
            "max_local_interface_force_train_N": float(local_train.max()),
            "max_local_interface_force_train_x_m": float(tb.deck_link_x[int(np.argmax(local_train))]),
            "interface_connection_x_m": [float(x) for x in tb.deck_link_x],
            "local_interface_force_max_train_N": [float(f) for f in local_train]}


def write_histories(output_dir: Path, histories: dict) -> Path:
    """Write the time histories as histories.npz (numpy arrays, names as in RunRecorder.arrays)."""
    path = output_dir / "histories.npz"
    tmp = output_dir / "histories.tmp.npz"
    np.savez_compressed(tmp, **histories)
    os.replace(tmp, path)
    return path


def write_summary(output_dir: Path, summary: dict) -> Path:
    """Write summary.json atomically (a reader never sees half a file)."""
    path = output_dir / "summary.json"
    tmp = output_dir / "summary.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2) + "\n")
    os.replace(tmp, path)
    return path
