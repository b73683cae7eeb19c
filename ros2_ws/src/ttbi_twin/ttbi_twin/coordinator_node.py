"""The contact coordinator node of the twin: runs the STM loop over the two step services.

    python -m ttbi_twin.coordinator_node --ros-args -p scenario:=/path/to/scenario.yaml \\
        [-p output:=DIR] [-p pace:=0.0] [-p peer_timeout_s:=300.0] [-p call_timeout_s:=5.0] \\
        [-p transport:=waitset|executor] [-p record_exchange:=false] [-p wheel_forces:=sample|step]

Loads and runs its own kernels once (throw_away_split_steps), waits for the vehicle and
track-bridge nodes (any start order; each answers the handshake only after running its own
kernels once, which on a busy machine can take minutes: hence the generous peer_timeout_s)
and checks with the handshake that they run the same scenario; then runs the same time loop as
the in-process runner (ttbi_contact.runner.in_process.run_simulation) with the subsystems behind ROS 2
(ttbi_twin.ros_proxies), owning the clock. ``transport`` (ttbi_io.lockstep): waitset (default),
the step services' request and response messages over the lockstep topics, waited for without
rclpy's executor; executor, the step services through rclpy's executor (the handshake goes over
the handshake services either way). ``record_exchange`` (waitset only; every node of the twin
takes the same): the lockstep topics reliable and transient-local for a recorder, and the
summary's ``exchange`` says what was sent and received (ttbi_twin.lockstep_client.ExchangeDigest).
Publishes /clock and the wheel-rail forces (/ttbi/contact/wheel_rail_force) at every sensor
sample (``wheel_forces`` sample, default), or the forces at every committed step (``wheel_forces``
step, as the in-process bag has them: one more message a step to encode and send, on the
critical path). ``pace`` 0 runs as fast as possible; a positive value holds simulation time to at
most that multiple of wall time (1.0 = real time): it only waits, so a twin slower than that runs
as it would with 0.
Writes OUTPUT/summary.json (no bag: the recorder records the live topics) when ``output``
is set. Exit codes: 0 run complete, 1 a node was lost or a step failed, 2 a scenario or
handshake error, 130 stopped by SIGINT/SIGTERM (summary marked incomplete).
"""

from __future__ import annotations

import copy
import math
import signal
import sys
import time
from pathlib import Path

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from ttbi_common.scenario import ScenarioError, load_scenario_file, scenario_hash
from ttbi_io.constants import (CLOCK_TOPIC, TRACK_BRIDGE_HANDSHAKE_SERVICE, TRACK_BRIDGE_STEP_SERVICE,
                               VEHICLE_HANDSHAKE_SERVICE, VEHICLE_STEP_SERVICE, WHEEL_FORCE_TOPIC)
from ttbi_io.ros_support import SERVICE_QOS, create_sensor_publisher, warm_up_kernels
from ttbi_io.sample_messages import clock_message, wheel_force_message
from ttbi_contact.runner.run_output import write_summary
from ttbi_contact.runner.in_process import format_summary, run_simulation
from ttbi_contact.runner.simulation import build_simulation
from ttbi_contact.solver.schedule import fixed_steps
from ttbi_contact.solver.step_paths import STEP_SPLIT
from ttbi_interfaces.msg import WheelRailForces
from ttbi_interfaces.srv import Handshake, TrackBridgeStep, VehicleStep

from ttbi_io.lockstep import TRANSPORT_WAITSET, declare_record_exchange, declare_transport
from .lockstep_client import ReplyHub, TopicLink
from .ros_proxies import LockstepExchange, PeerLost, ServiceLink, TrackBridgeProxy, VehicleProxy


WHEEL_FORCE_RATES = ("sample", "step")
"""When the wheel-rail forces are published: at every sensor sample (default) or every step."""

PEER_TIMEOUT_S = 300.0
"""Default wait (s) for both peers to appear and answer the handshake: a node starts, builds its
model and runs its kernels once first (tens of seconds on a machine busy with other work)."""


class HandshakeError(RuntimeError):
    """A peer did not appear in time or runs another scenario."""


class CoordinatorNode(Node):
    """Owns the clock and the STM loop; the subsystems are peers behind services."""

    def __init__(self):
        super().__init__("ttbi_coordinator")
        for name in ("scenario", "output"):
            self.declare_parameter(name, "")
        self.pace = self._number_parameter("pace", 0.0, positive=False)
        self.peer_timeout_s = self._number_parameter("peer_timeout_s", PEER_TIMEOUT_S)
        self.call_timeout_s = self._number_parameter("call_timeout_s", 5.0)
        self.transport = declare_transport(self)
        self.record_exchange = declare_record_exchange(self)
        if self.record_exchange and self.transport != TRANSPORT_WAITSET:
            raise ScenarioError("record_exchange", True, "records the lockstep topics of transport waitset; "
                                f"transport {self.transport} has none")
        self.forces_every_step = self._choice_parameter("wheel_forces", WHEEL_FORCE_RATES) == "step"
        self.output = self.get_parameter("output").value
        path = self.get_parameter("scenario").value
        if not path:
            raise ScenarioError("scenario", path, "set the ROS parameter: --ros-args -p scenario:=/path/to/file.yaml")
        self.scenario = load_scenario_file(path)
        self.scenario_sha256 = scenario_hash(self.scenario)
        self.sim = build_simulation(self.scenario)        # validates; local models give the fixed facts
        warm_up_kernels(self, lambda: throw_away_split_steps(self.sim))
        self.clock_pub = create_sensor_publisher(self, Clock, CLOCK_TOPIC)
        self.force_pub = create_sensor_publisher(self, WheelRailForces, WHEEL_FORCE_TOPIC)
        self.wall0 = None
        self.hub = None                     # the lockstep transport's ReplyHub, once connected
        self.links = {}                     # and its TopicLinks by node

    def _number_parameter(self, name: str, default: float, positive: bool = True) -> float:
        """A number of seconds (or a factor) given as an integer or a float (``:=300`` or
        ``:=300.0``); anything else, or a value out of range, is a ScenarioError naming it."""
        value = self.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True)).value
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ScenarioError(name, value, "must be a number")
        if value <= 0 if positive else value < 0:
            raise ScenarioError(name, value, "must be > 0" if positive else "must be >= 0")
        return float(value)

    def _choice_parameter(self, name: str, choices: tuple) -> str:
        """A string parameter, one of ``choices`` (the first is the default)."""
        value = self.declare_parameter(name, choices[0]).value
        if value not in choices:
            raise ScenarioError(name, value, f"expected one of {', '.join(choices)}")
        return value

    # ------------------------------------------------------------------ peers
    def connect(self, executor) -> None:
        """Wait for both peers (any start order) and shake hands; replace the local subsystems."""
        exchange = LockstepExchange()
        deadline = time.monotonic() + self.peer_timeout_s
        if self.transport == TRANSPORT_WAITSET:
            hub = ReplyHub(self)
            vehicle_link = TopicLink(self, hub, VehicleStep, "vehicle", VEHICLE_STEP_SERVICE, "vehicle",
                                     self.call_timeout_s, self.record_exchange)
            track_link = TopicLink(self, hub, TrackBridgeStep, "track_bridge", TRACK_BRIDGE_STEP_SERVICE,
                                   "track-bridge", self.call_timeout_s, self.record_exchange)
        else:
            vehicle_link = ServiceLink(self, executor, VehicleStep, VEHICLE_STEP_SERVICE, "vehicle",
                                       self.call_timeout_s)
            track_link = ServiceLink(self, executor, TrackBridgeStep, TRACK_BRIDGE_STEP_SERVICE, "track-bridge",
                                     self.call_timeout_s)
        for peer, service in (("vehicle", VEHICLE_HANDSHAKE_SERVICE), ("track-bridge", TRACK_BRIDGE_HANDSHAKE_SERVICE)):
            self._handshake(executor, peer, service, deadline)
        if self.transport == TRANSPORT_WAITSET:
            try:
                hub.connect(deadline)
            except TimeoutError as exc:
                raise HandshakeError(f"{exc} within {self.peer_timeout_s:g} s after the handshake: was it started "
                                     "with transport:=executor? (every node of a twin takes the same transport)")
        else:
            for link in (vehicle_link, track_link):
                while not link.client.service_is_ready():
                    if time.monotonic() > deadline:
                        raise HandshakeError(f"the {link.peer} node offers no {link.service} service")
                    executor.spin_once(timeout_sec=0.05)
        if self.transport == TRANSPORT_WAITSET:
            self.hub = hub
            self.links = {"vehicle": vehicle_link, "track_bridge": track_link}
        sim = self.sim
        sim.vehicle = VehicleProxy(sim.vehicle, vehicle_link, exchange)
        sim.track_bridge = TrackBridgeProxy(sim.track_bridge, track_link, exchange)
        # The run's schedule; the local parts of a step compiled, both tentative steps asked for
        # at once (step_paths.SplitCompiledPath).
        sim.stm = sim.marching(STEP_SPLIT)
        self.exchange = exchange

    def _handshake(self, executor, peer: str, service: str, deadline: float) -> None:
        client = self.create_client(Handshake, service, qos_profile=SERVICE_QOS)
        self.get_logger().info(f"waiting for the {peer} node ({service}) ...")
        t0 = time.monotonic()
        while not client.service_is_ready():
            if time.monotonic() > deadline:
                raise HandshakeError(f"the {peer} node did not appear within {self.peer_timeout_s:g} s "
                                     f"(no {service} service on ROS_DOMAIN_ID {self._domain()}; a node offers it "
                                     "once it has built its model and run its kernels once, which on a busy machine "
                                     "can take minutes): start it with the same scenario, or raise peer_timeout_s")
            executor.spin_once(timeout_sec=0.05)
        request = Handshake.Request(scenario_sha256=self.scenario_sha256, coordinator=self.get_fully_qualified_name())
        future = client.call_async(request)
        while not future.done():
            if time.monotonic() > deadline:
                raise HandshakeError(f"the {peer} node offers {service} but did not answer the handshake within "
                                     f"{self.peer_timeout_s:g} s: it hangs, or raise peer_timeout_s")
            executor.spin_once(timeout_sec=0.05)
        answer = future.result()
        if not answer.accepted:
            raise HandshakeError(f"the {peer} node {answer.node} refused the run: {answer.error}")
        self.get_logger().info(f"{peer} node {answer.node} ready (handshake answered after "
                               f"{time.monotonic() - t0:.1f} s of waiting)")
        self.destroy_client(client)

    @staticmethod
    def _domain() -> str:
        import os
        return os.environ.get("ROS_DOMAIN_ID", "0")

    # ------------------------------------------------------------------ run listener
    def on_step(self, t, dt, state, iterations) -> None:
        if self.forces_every_step:
            self._publish_forces(t, state)

    def _publish_forces(self, t, state) -> None:
        _, data = wheel_force_message(t, self.sim.vehicle.wheel_ids, self.sim.vehicle.wheel_positions_m(t), state)
        self.force_pub.publish(data)

    def on_sample(self, t) -> None:
        state = self.sim.stm.state           # of the step that ended at t
        if self.hub is not None:             # the lockstep transport: sent while the nodes take the next step
            self.hub.idle.append(lambda: self._publish_sample(t, state))
        else:
            self._publish_sample(t, state)
        self._hold_pace(t)

    def _publish_sample(self, t, state) -> None:
        self.clock_pub.publish(clock_message(t)[1])
        if not self.forces_every_step:
            self._publish_forces(t, state)

    def _hold_pace(self, t) -> None:
        if self.pace > 0.0:
            if self.wall0 is None:
                self.wall0 = time.monotonic()
            ahead = t / self.pace - (time.monotonic() - self.wall0)
            if ahead > 0:
                time.sleep(ahead)


def throw_away_split_steps(sim) -> float:
    """The coordinator's own kernels of a twin step (step_paths.SplitCompiledPath: the compiled
    step's kernels around the exchange) loaded and run once on a copy of its simulation, with
    its local models in place of the nodes: the static start, a coarse and a fine step (as
    ttbi_contact.runner.warm_kernels.throw_away_steps). Returns the simulated time (s)."""
    sim = copy.deepcopy(sim)
    stm = sim.marching(STEP_SPLIT, fixed_steps([sim.solver.coarse_step_s, sim.solver.fine_step_s]))
    stm.static_start()
    while stm.status == "running":
        stm.step()
    return stm.t


def _prepare_output(out: Path) -> Path:
    """The output folder, shared with the recorder's bag: only this run's own files are
    replaced, and the old summary goes first so that no stale "complete" summary remains."""
    out.mkdir(parents=True, exist_ok=True)
    for name in ("summary.json", "histories.npz"):
        (out / name).unlink(missing_ok=True)
    return out


def main(args=None) -> int:
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"signal": None}

    def request_stop(signum, _frame):
        stop["signal"] = signum

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, request_stop)
    node = None
    try:
        try:
            node = CoordinatorNode()
            out = _prepare_output(Path(node.output)) if node.output else None
        except ScenarioError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            node.connect(executor)
        except HandshakeError as exc:
            node.get_logger().error(str(exc))
            print(f"error: {exc}", file=sys.stderr)
            return 2
        node.get_logger().info("peers ready: running the STM loop")
        try:
            result = run_simulation(node.sim, out, progress=True, stop_requested=lambda: stop["signal"] is not None,
                                    write_bag=False, listeners=[node])
            node.exchange.flush()
            if node.hub is not None:
                node.hub.run_idle()          # the last sample's publications
        except (PeerLost, RuntimeError) as exc:
            node.get_logger().error(str(exc))
            print(f"error: {exc}", file=sys.stderr)
            return 1
        summary = result.summary
        summary["twin"] = True
        if node.record_exchange:
            summary["exchange"] = {key: link.digest.summary() for key, link in node.links.items()}
        if out is not None:
            write_summary(out, summary)
        print(format_summary(summary))
        if not summary["complete"]:
            print(f"run incomplete: {summary.get('error', '')}", file=sys.stderr)
            return 130 if stop["signal"] is not None else 1
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
