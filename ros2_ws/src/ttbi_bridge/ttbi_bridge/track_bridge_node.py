"""The track-bridge node of the twin: track and bridge behind the TrackBridgeStep service.

    python -m ttbi_bridge.track_bridge_node --ros-args -p scenario:=/path/to/scenario.yaml \\
        [-p accel_noise_std_mps2:=0.0 -p disp_noise_std_m:=0.0 -p noise_seed:=0] [-p transport:=waitset|executor]

Serves /ttbi/track_bridge/step (the track-bridge side of the STM exchange, docs/design.md) and
/ttbi/track_bridge/handshake, and publishes the simulated bridge sensors at every sample the
coordinator commits (sensors.sample_rate_Hz in simulation time):
/ttbi/bridge/accel/<station> (sensor_msgs/Imu), /ttbi/bridge/displacement/<station>
(geometry_msgs/PointStamped) and /ttbi/bridge/interface_force (ttbi_interfaces/InterfaceForce).
Optional Gaussian sensor noise (seeded) is added to what is published; the coordinator always
receives the noise-free values. With ``transport`` waitset (default) the same step requests also
come as messages over the lockstep topics, served without rclpy's executor, and the sensor
messages are made and published after the answer has gone out, while the coordinator iterates
(ttbi_io.lockstep). A thin adapter: the physics is ttbi_bridge.track_bridge_model.
"""

from __future__ import annotations

import copy

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from sensor_msgs.msg import Imu

from ttbi_common.newmark import newmark_parameters
from ttbi_io.constants import (INTERFACE_TOPIC, TRACK_BRIDGE_HANDSHAKE_SERVICE, TRACK_BRIDGE_STEP_SERVICE,
                               accel_topic, displacement_topic)
from ttbi_io.ros_support import (SERVICE_QOS, WARM_UP_STEPS_S, answer_handshake, as_indices, as_numpy,
                                 create_sensor_publisher, float_array, guarded_step, load_node_scenario,
                                 warm_up_kernels)
from ttbi_io.sample_messages import bridge_sample_messages
from ttbi_interfaces.msg import InterfaceForce
from ttbi_interfaces.srv import Handshake, TrackBridgeStep
from ttbi_io.lockstep import TRANSPORT_WAITSET, declare_transport, spin_lockstep_node

from .track_bridge_model import TrackBridgeModel
from .track_bridge_scenario import parse_bridge, parse_sensors, parse_track


class TrackBridgeNode(Node):
    """Holds track and bridge; steps them on request; publishes the bridge sensors."""

    def __init__(self):
        super().__init__("ttbi_track_bridge")
        scenario, self.scenario_sha256 = load_node_scenario(self)
        self.transport = declare_transport(self)
        self.deferred = [] if self.transport == TRANSPORT_WAITSET else None    # samples to publish after the reply
        self.declare_parameter("accel_noise_std_mps2", 0.0)
        self.declare_parameter("disp_noise_std_m", 0.0)
        self.declare_parameter("noise_seed", 0)
        self.acc_noise = float(self.get_parameter("accel_noise_std_mps2").value)
        self.disp_noise = float(self.get_parameter("disp_noise_std_m").value)
        self.rng = np.random.default_rng(int(self.get_parameter("noise_seed").value))
        beta, gamma = newmark_parameters(scenario)
        bridge = parse_bridge(scenario)
        self.model = TrackBridgeModel(parse_track(scenario), bridge, parse_sensors(scenario, bridge), beta, gamma)
        m = self.model
        self.ballasted = m.track.model == "ballasted"
        topics = [(Imu, accel_topic(name)) for name in m.station_names]
        topics += [(PointStamped, displacement_topic(name)) for name in m.station_names]
        if self.ballasted:
            topics.append((InterfaceForce, INTERFACE_TOPIC))
        self.publishers_by_topic = {topic: create_sensor_publisher(self, msg_type, topic) for msg_type, topic in topics}
        warm_up_kernels(self, lambda: throw_away_steps(m))
        self.create_service(Handshake, TRACK_BRIDGE_HANDSHAKE_SERVICE, self.on_handshake, qos_profile=SERVICE_QOS)
        self.create_service(TrackBridgeStep, TRACK_BRIDGE_STEP_SERVICE, self.on_step, qos_profile=SERVICE_QOS)
        self.get_logger().info(f"ready: {m.n_dof} DOFs, stations {', '.join(m.station_names)}, "
                               f"{m.sensors.sample_rate_Hz:g} Hz, scenario {self.scenario_sha256[:12]}")

    def on_handshake(self, request, response):
        return answer_handshake(self, self.scenario_sha256, request, response)

    def on_step(self, request, response):
        return guarded_step(self, "track-bridge", self._step, request, response)

    def _step(self, request, response) -> None:
        m = self.model
        R = TrackBridgeStep.Request
        positions = as_numpy(request.force_positions_m)
        forces = as_numpy(request.forces_n)
        if positions.size != forces.size:
            raise ValueError(f"force_positions_m has {positions.size} values, forces_n {forces.size}")
        if request.mode == R.MODE_PREDICT:
            if request.commit_before:
                dofs, loads = self._interface_loads(request.commit_interface_dofs, request.commit_interface_loads_n,
                                                    "commit_interface")
                m.commit(request.step - 1, request.commit_dt_s, dofs, loads)
            if request.publish_sample:
                self._publish_sample(request.commit_t_s, response)
            dofs, loads = self._interface_loads(request.interface_dofs, request.interface_loads_n, "interface")
            response.interface_disp_m = float_array(m.predict(request.step, request.dt_s, dofs, loads))
        elif request.mode == R.MODE_COMMIT:
            if request.step > 0:          # step 0: the static start state, nothing to commit
                dofs, loads = self._interface_loads(request.interface_dofs, request.interface_loads_n, "interface")
                m.commit(request.step, request.dt_s, dofs, loads)
            if request.publish_sample:
                self._publish_sample(request.t_s, response)
        elif request.mode == R.MODE_STATIC_RESPONSE:
            rail = m.static_response(positions, forces, as_numpy(request.sample_positions_m))
            response.rail_disp_m = float_array(rail)
        elif request.mode == R.MODE_SET_STATIC:
            if len(request.force_positions_next_m):
                m.set_static_state(positions, forces, as_numpy(request.force_positions_next_m),
                                   as_numpy(request.forces_next_n), request.delta_t_s)
            else:
                m.set_static_state(positions, forces)
        else:
            raise ValueError(f"unknown mode {request.mode}")

    def _interface_loads(self, dofs_field, loads_field, name: str):
        dofs = as_indices(dofs_field)
        loads = as_numpy(loads_field)
        if dofs.size != loads.size:
            raise ValueError(f"{name}_dofs has {dofs.size} values, {name}_loads_n {loads.size}")
        if dofs.size and dofs.max() >= self.model.n_dof:
            raise ValueError(f"{name}_dofs has DOF {int(dofs.max())}; the model has {self.model.n_dof} DOFs")
        return dofs, loads

    def _publish_sample(self, t_s: float, response) -> None:
        m = self.model
        r = m.sensor_readings()
        response.station_acc_mps2 = float_array(r["acc_mps2"])
        response.station_disp_m = float_array(r["disp_m"])
        response.interface_forces_n = float_array(r["interface_forces_N"])
        if self.deferred is not None:
            self.deferred.append((t_s, r))
        else:
            self._publish_readings(t_s, r)

    def publish_after_reply(self) -> None:
        """Publish the samples of the request just answered (lockstep transport: off the critical path)."""
        while self.deferred:
            self._publish_readings(*self.deferred.pop(0))

    def _publish_readings(self, t_s: float, r: dict) -> None:
        """The sensor messages of one sample (readings ``r``, noise added here, seeded)."""
        m = self.model
        acc, disp = r["acc_mps2"], r["disp_m"]
        if self.acc_noise > 0.0:
            acc = acc + self.rng.normal(0.0, self.acc_noise, acc.size)
        if self.disp_noise > 0.0:
            disp = disp + self.rng.normal(0.0, self.disp_noise, disp.size)
        messages = bridge_sample_messages(t_s, m.station_names, m.station_x, acc, disp,
                                          m.deck_link_x if self.ballasted else None, r["interface_forces_N"])
        for topic, data in messages:
            self.publishers_by_topic[topic].publish(data)


def throw_away_steps(model: TrackBridgeModel) -> None:
    """What the node's requests run, once, on a copy of the model (ros_support.warm_up_kernels):
    a static response and start under a point load at the middle of the rail, a prediction and
    a commit per step size with that load on its DOFs, the sensor readings."""
    m = copy.deepcopy(model)
    x = np.array([0.5 * (m.rail_start_m + m.rail_end_m)])       # m
    force = np.array([1.0e5])                                   # N, down
    m.static_response(x, force, x)
    m.set_static_state(x, force, x + 1.0e-3, force, 1.0e-3)
    load = m.load_vector(x, force)
    dofs = np.flatnonzero(load).astype(np.int64)
    for step, dt in enumerate(WARM_UP_STEPS_S, start=1):
        m.predict(step, dt, dofs, load[dofs])
        m.commit(step, dt, dofs, load[dofs])
    m.sensor_readings()


def main(args=None) -> int:
    return spin_lockstep_node(TrackBridgeNode, TrackBridgeStep, "track_bridge", args)


if __name__ == "__main__":
    raise SystemExit(main())
