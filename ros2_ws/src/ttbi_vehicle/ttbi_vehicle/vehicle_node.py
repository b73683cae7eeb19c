"""The vehicle node of the twin: the train behind the VehicleStep service.

    python -m ttbi_vehicle.vehicle_node --ros-args -p scenario:=/path/to/scenario.yaml \\
        [-p transport:=waitset|executor]

Serves /ttbi/vehicle/step (the vehicle side of the STM exchange, docs/design.md) and
/ttbi/vehicle/handshake, and publishes /ttbi/vehicle/<car>/body_accel (sensor_msgs/Imu) at
every sample the coordinator commits. With ``transport`` waitset (default) the same step
requests also come as messages over the lockstep topics, served without rclpy's executor, and
the sample is published after the answer has gone out (ttbi_io.lockstep). A thin adapter:
the physics is ttbi_vehicle.vehicle_model.
"""

from __future__ import annotations

import copy

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Imu

from ttbi_common.newmark import newmark_parameters
from ttbi_io.constants import VEHICLE_HANDSHAKE_SERVICE, VEHICLE_STEP_SERVICE, body_accel_topic
from ttbi_io.ros_support import (SERVICE_QOS, WARM_UP_STEPS_S, answer_handshake, as_numpy,
                                 create_sensor_publisher, float_array, guarded_step, load_node_scenario,
                                 warm_up_kernels)
from ttbi_io.sample_messages import vehicle_sample_messages
from ttbi_interfaces.srv import Handshake, VehicleStep
from ttbi_io.lockstep import TRANSPORT_WAITSET, declare_transport, spin_lockstep_node

from .vehicle_model import VehicleModel
from .vehicle_scenario import parse_vehicle


class VehicleNode(Node):
    """Holds the train; steps it on request; publishes car body accelerations."""

    def __init__(self):
        super().__init__("ttbi_vehicle")
        scenario, self.scenario_sha256 = load_node_scenario(self)
        self.transport = declare_transport(self)
        self.deferred = [] if self.transport == TRANSPORT_WAITSET else None    # messages to publish after the reply
        beta, gamma = newmark_parameters(scenario)
        self.model = VehicleModel(parse_vehicle(scenario), beta, gamma)
        self.body_publishers = {body_accel_topic(car): create_sensor_publisher(self, Imu, body_accel_topic(car))
                                for car in self.model.car_ids}
        warm_up_kernels(self, lambda: throw_away_steps(self.model))
        self.create_service(Handshake, VEHICLE_HANDSHAKE_SERVICE, self.on_handshake, qos_profile=SERVICE_QOS)
        self.create_service(VehicleStep, VEHICLE_STEP_SERVICE, self.on_step, qos_profile=SERVICE_QOS)
        self.get_logger().info(f"ready: {len(self.model.car_ids)} car(s), {self.model.n_wheels} wheels, "
                               f"scenario {self.scenario_sha256[:12]}")

    def on_handshake(self, request, response):
        return answer_handshake(self, self.scenario_sha256, request, response)

    def on_step(self, request, response):
        return guarded_step(self, "vehicle", self._step, request, response)

    def _step(self, request, response) -> None:
        m = self.model
        R = VehicleStep.Request
        if request.mode == R.MODE_PREDICT:
            if request.commit_before:
                self._commit(request.step - 1, request.commit_dt_s, request.commit_wheel_forces_n,
                             "commit_wheel_forces_n")
            if request.publish_sample:
                self._publish_sample(request.commit_t_s, response)
            forces = self._wheel_forces(request.wheel_forces_n, "wheel_forces_n")
            response.wheel_disp_m = float_array(m.predict(request.step, request.dt_s, forces))
        elif request.mode == R.MODE_COMMIT:
            if request.step > 0:          # step 0: the static start state, nothing to commit
                self._commit(request.step, request.dt_s, request.wheel_forces_n, "wheel_forces_n")
            if request.publish_sample:
                self._publish_sample(request.t_s, response)
        elif request.mode == VehicleStep.Request.MODE_STATIC_LOADS:
            disp = as_numpy(request.wheel_disp_m) if len(request.wheel_disp_m) else None
            response.wheel_forces_n = float_array(m.static_wheel_loads_N(disp))
        elif request.mode == VehicleStep.Request.MODE_SET_STATIC:
            nxt = as_numpy(request.wheel_disp_next_m) if len(request.wheel_disp_next_m) else None
            forces = m.set_static_state(as_numpy(request.wheel_disp_m), nxt,
                                        request.delta_t_s if nxt is not None else None)
            response.wheel_forces_n = float_array(forces)
        else:
            raise ValueError(f"unknown mode {request.mode}")

    def _wheel_forces(self, field, name: str) -> np.ndarray:
        forces = as_numpy(field)
        if forces.size != self.model.n_wheels:
            raise ValueError(f"{name} has {forces.size} values, the train has {self.model.n_wheels} wheels")
        return forces

    def _commit(self, step: int, dt: float, field, name: str) -> None:
        self.model.commit(step, dt, self._wheel_forces(field, name))

    def _publish_sample(self, t_s: float, response) -> None:
        m = self.model
        body = m.body_accelerations_mps2()
        response.body_acc_mps2 = float_array(body)
        if self.deferred is not None:
            self.deferred.append((t_s, body))
        else:
            self._publish_body(t_s, body)

    def _publish_body(self, t_s: float, body: np.ndarray) -> None:
        for topic, data in vehicle_sample_messages(t_s, self.model.car_ids, body):
            self.body_publishers[topic].publish(data)

    def publish_after_reply(self) -> None:
        """Publish the samples of the request just answered (lockstep transport: off the critical path)."""
        while self.deferred:
            self._publish_body(*self.deferred.pop(0))


def throw_away_steps(model: VehicleModel) -> None:
    """What the node's requests run, once, on a copy of the model (ros_support.warm_up_kernels):
    static loads and start, a prediction and a commit per step size, the body accelerations."""
    m = copy.deepcopy(model)
    wheel_disp = np.zeros(m.n_wheels)
    m.static_wheel_loads_N(wheel_disp)
    forces = m.set_static_state(wheel_disp, wheel_disp, 1.0e-3)
    for step, dt in enumerate(WARM_UP_STEPS_S, start=1):
        m.predict(step, dt, forces)
        m.commit(step, dt, forces)
    m.body_accelerations_mps2()


def main(args=None) -> int:
    return spin_lockstep_node(VehicleNode, VehicleStep, "vehicle", args)


if __name__ == "__main__":
    raise SystemExit(main())
