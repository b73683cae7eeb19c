"""Vehicle and track-bridge subsystems behind ROS 2 services, as the STM loop sees them.

``VehicleProxy`` and ``TrackBridgeProxy`` have the methods of the local models that the STM
loop and the run recorder use (ttbi_contact.solver.stm.VehicleSubsystem and TrackBridgeSubsystem);
each call becomes a request to the node's step service. Fixed facts (wheel ids, station names, bridge
periods) come from a local copy of the model built from the same scenario (the handshake has
checked that the scenario hashes agree); every number that evolves comes from the nodes.

Round trips are what sets the twin's speed, so there is one per time step (ttbi_contact.solver.stm):
- the vehicle's and the track-bridge's predictions of a step go out together
  (``predict_async``) and are answered in parallel; the STM iteration then runs here over
  their affine responses, with the flexibilities taken from the local models (fixed
  properties of the structures for a step size, like the station positions);
- a commit (the converged forces of step n) travels with the prediction request of step
  n + 1 (``commit_before``), and so does a sensor sample of step n: the node publishes it
  and returns the readings with that answer (``SampleLater``). Only at the end of the run,
  or where no prediction follows (prescribed forces), does a commit go out on its own;
- the link is a ``ServiceLink`` (the step services through rclpy's executor, waiting with
  ``spin_once``: docs/design.md, spin_until_future_complete slows down call after call) or a
  ttbi_twin.lockstep_client.TopicLink (the same request and response messages over a topic pair, no executor).
A node that stops answering ends the run within ``call_timeout_s`` with ``PeerLost`` naming it.
"""

from __future__ import annotations

import time

import numpy as np

from ttbi_io.ros_support import as_numpy, float_array, index_array
from ttbi_interfaces.srv import TrackBridgeStep, VehicleStep


class PeerLost(RuntimeError):
    """A node of the twin stopped answering its service."""


class ServiceLink:
    """A client of one node's step service, with bounded waits."""

    def __init__(self, node, executor, srv_type, service: str, peer: str, call_timeout_s: float):
        self.node = node
        self.executor = executor
        self.srv_type = srv_type
        self.service = service
        self.peer = peer
        self.call_timeout_s = call_timeout_s
        self.client = node.create_client(srv_type, service)

    def new_request(self):
        return self.srv_type.Request()

    def send(self, request) -> "PendingCall":
        return PendingCall(self, self.client.call_async(request), request)

    def call(self, request):
        return self.send(request).response()

    def wait_a_little(self) -> None:
        self.executor.spin_once(timeout_sec=0.05)

    def cancel(self, future) -> None:
        self.client.remove_pending_request(future)


class PendingCall:
    """A request on its way; ``response()`` waits for it (``link.wait_a_little()``: spinning the
    executor, or waiting on the lockstep topics' wait set, ttbi_twin.lockstep_client.TopicLink).

    The call timeout counts the time spent waiting for the answer, from the first
    ``response()``: the coordinator's own work between sending a request and waiting for it
    (the STM iteration of that step) is not the peer's delay. Every call has that same budget,
    the first one included (the nodes run their kernels once before the handshake). An
    answer waited for more than ``SLOW_ANSWER_S`` (a step takes milliseconds) is logged with
    the time since it was sent, naming the peer and the step.
    """

    SLOW_ANSWER_S = 1.0      # s

    def __init__(self, link: ServiceLink, future, request):
        self.link = link
        self.future = future
        self.request = request
        self.sent = time.monotonic()
        self.checked = False            # the answer's delay was looked at (and reported if slow)

    def response(self):
        link = self.link
        waiting_since = time.monotonic()
        while not self.future.done():
            link.wait_a_little()
            if not self.future.done() and time.monotonic() - waiting_since > link.call_timeout_s:
                link.cancel(self.future)
                raise PeerLost(f"the {link.peer} node did not answer {link.service} within {link.call_timeout_s:g} s "
                               f"(step {self.request.step}, mode {self.request.mode}; sent "
                               f"{time.monotonic() - self.sent:.1f} s before): it stopped or hangs")
        if not self.checked:
            self.checked = True
            now = time.monotonic()
            if now - waiting_since > self.SLOW_ANSWER_S:
                link.node.get_logger().warning(
                    f"the {link.peer} node answered step {self.request.step} (mode {self.request.mode}) after "
                    f"{now - self.sent:.1f} s ({now - waiting_since:.1f} s of them waited for; call_timeout_s "
                    f"{link.call_timeout_s:g} s)")
        response = self.future.result()
        if not response.ok:
            raise RuntimeError(response.error)
        return response


class _Deferred:
    """The result of a request on its way, converted when asked for."""

    def __init__(self, call: PendingCall, convert):
        self.call = call
        self.convert = convert

    def result(self):
        return self.convert(self.call.response())


class SampleLater:
    """Sensor readings of a committed step; they come with a later exchange (module doc)."""

    def __init__(self, exchange: "LockstepExchange"):
        self.exchange = exchange
        self.value = None

    def result(self):
        if self.value is None:
            self.exchange.flush()
        return self.value


class LockstepExchange:
    """The two proxies together: their pending commits go out in one parallel round on flush."""

    def __init__(self):
        self.proxies = []

    def flush(self) -> None:
        """Send every pending commit now (MODE_COMMIT, both nodes at once) and take the samples."""
        calls = [(p, p.send_commit()) for p in self.proxies if p.pending is not None]
        for proxy, (call, sample) in calls:
            proxy.take_sample(call.response(), sample)


class _LockstepProxy:
    """What both proxies share: requests, the commit carried by the next step, deferred samples."""

    SERVICE = None          # the srv type (VehicleStep or TrackBridgeStep)

    def __init__(self, link: ServiceLink, exchange: LockstepExchange):
        self.link = link
        self.exchange = exchange
        exchange.proxies.append(self)
        # The commit (or, for step 0, only the sample) still to send: dict(step, dt, fields, t, sample).
        self.pending = None

    def _request(self, mode, **fields):
        request = self.link.new_request()
        request.mode = mode
        for key, value in fields.items():
            setattr(request, key, value)
        return request

    def _queue(self, step: int, dt: float, commit_fields: dict) -> None:
        if self.pending is not None:        # not carried by a prediction (prescribed forces): send it now
            self.exchange.flush()
        self.pending = {"step": step, "dt": dt, "fields": commit_fields, "t": 0.0, "sample": None}

    def _sample_later(self, t_s: float) -> SampleLater:
        if self.pending is None:
            raise RuntimeError("a sensor sample was asked for with no committed step to take it from")
        if self.pending["sample"] is None:
            self.pending["sample"] = SampleLater(self.exchange)
            self.pending["t"] = float(t_s)
        return self.pending["sample"]

    def _predict_request(self, step: int, dt: float, **fields):
        """A MODE_PREDICT request that carries the pending commit of step - 1 (and its sample)."""
        pending, self.pending = self.pending, None
        request = self._request(self.SERVICE.Request.MODE_PREDICT, step=step, dt_s=float(dt), **fields)
        sample = None
        if pending is not None:
            if pending["step"] != step - 1:
                raise RuntimeError(f"step {step} predicted with step {pending['step']} still to commit")
            if pending["step"] > 0:
                request.commit_before = True
                request.commit_dt_s = float(pending["dt"])
                for key, value in pending["fields"].items():
                    setattr(request, "commit_" + key, value)
            sample = pending["sample"]
            request.publish_sample = sample is not None
            request.commit_t_s = pending["t"]
        return request, sample

    def _predict_async(self, step: int, dt: float, answer_field: str, **fields) -> _Deferred:
        """Send the MODE_PREDICT request; its result is the response's ``answer_field`` (the
        sample carried along is taken on the way)."""
        request, sample = self._predict_request(step, dt, **fields)

        def answer(response):
            self.take_sample(response, sample)
            return as_numpy(getattr(response, answer_field))
        return _Deferred(self.link.send(request), answer)

    def predict(self, step, dt, *forces):
        return self.predict_async(step, dt, *forces).result()

    def send_commit(self):
        """The pending commit as a MODE_COMMIT request on its way: (PendingCall, SampleLater or None)."""
        pending, self.pending = self.pending, None
        request = self._request(self.SERVICE.Request.MODE_COMMIT, step=pending["step"], dt_s=float(pending["dt"]),
                                t_s=pending["t"], publish_sample=pending["sample"] is not None, **pending["fields"])
        return self.link.send(request), pending["sample"]


class VehicleProxy(_LockstepProxy):
    """The vehicle node, as a ttbi_contact.solver.stm.VehicleSubsystem."""

    SERVICE = VehicleStep

    def __init__(self, local_model, link: ServiceLink, exchange: LockstepExchange):
        super().__init__(link, exchange)
        self.local = local_model
        self.n_wheels = local_model.n_wheels
        self.wheel_ids = local_model.wheel_ids
        self.car_ids = local_model.car_ids
        self.speed_mps = local_model.speed_mps
        self.acceleration_mps2 = local_model.acceleration_mps2
        self.contact_kind = local_model.contact_kind
        self.wheel_radius_m = local_model.wheel_radius_m
        self.contact_stiffness_N_per_m = local_model.contact_stiffness_N_per_m
        self.wheel_positions_m = local_model.wheel_positions_m      # kinematics: x(t) = x0 + v0 t + a t^2 / 2

    def static_wheel_loads_N(self, wheel_disp_m=None) -> np.ndarray:
        disp = float_array([]) if wheel_disp_m is None else float_array(wheel_disp_m)
        r = self.link.call(self._request(VehicleStep.Request.MODE_STATIC_LOADS, wheel_disp_m=disp))
        return as_numpy(r.wheel_forces_n)

    def set_static_state(self, wheel_disp_m, wheel_disp_next_m=None, delta_t=None) -> np.ndarray:
        fields = {"wheel_disp_m": float_array(wheel_disp_m)}
        if delta_t is not None:
            fields.update(wheel_disp_next_m=float_array(wheel_disp_next_m),
                          delta_t_s=float(delta_t))
        r = self.link.call(self._request(VehicleStep.Request.MODE_SET_STATIC, **fields))
        self.pending = None
        self._queue(0, 0.0, {})          # nothing to commit, but the t = 0 sample may be asked for
        return as_numpy(r.wheel_forces_n)

    def wheel_flexibility_m_per_N(self, dt: float) -> np.ndarray:
        return self.local.wheel_flexibility_m_per_N(dt)      # a fixed property of the train

    def predict_async(self, step, dt, wheel_forces_N):
        return self._predict_async(step, dt, "wheel_disp_m", wheel_forces_n=float_array(wheel_forces_N))

    def commit(self, step: int, dt: float, wheel_forces_N) -> None:
        self._queue(step, dt, {"wheel_forces_n": float_array(wheel_forces_N)})

    def take_sample(self, response, sample: SampleLater | None) -> None:
        if sample is not None:
            sample.value = as_numpy(response.body_acc_mps2)

    def body_accelerations_later(self, t_s: float) -> SampleLater:
        return self._sample_later(t_s)

    def body_accelerations_mps2(self, t_s: float) -> np.ndarray:
        return self.body_accelerations_later(t_s).result().copy()


class TrackBridgeProxy(_LockstepProxy):
    """The track-bridge node, as a ttbi_contact.solver.stm.TrackBridgeSubsystem (and the recorder's sensors)."""

    SERVICE = TrackBridgeStep

    def __init__(self, local_model, link: ServiceLink, exchange: LockstepExchange):
        super().__init__(link, exchange)
        m = local_model
        self.local = m
        self.track = m.track
        self.sensors = m.sensors
        self.station_names = m.station_names
        self.station_x = m.station_x
        self.deck_link_x = m.deck_link_x
        self.track_weight_on_bridge_N = m.track_weight_on_bridge_N
        self.bridge_frequencies_Hz = m.bridge_frequencies_Hz

    _floats = staticmethod(float_array)

    def static_response(self, positions_m, forces_down_N, sample_positions_m) -> np.ndarray:
        r = self.link.call(self._request(TrackBridgeStep.Request.MODE_STATIC_RESPONSE,
                                         force_positions_m=self._floats(positions_m),
                                         forces_n=self._floats(forces_down_N),
                                         sample_positions_m=self._floats(sample_positions_m)))
        return as_numpy(r.rail_disp_m)

    def set_static_state(self, positions_m, forces_down_N, positions_next_m=None, forces_next_down_N=None,
                         delta_t=None) -> None:
        fields = {"force_positions_m": self._floats(positions_m), "forces_n": self._floats(forces_down_N)}
        if delta_t is not None:
            fields.update(force_positions_next_m=self._floats(positions_next_m),
                          forces_next_n=self._floats(forces_next_down_N), delta_t_s=float(delta_t))
        self.link.call(self._request(TrackBridgeStep.Request.MODE_SET_STATIC, **fields))
        self.pending = None
        self._queue(0, 0.0, {})          # nothing to commit, but the t = 0 sample may be asked for

    # Fixed properties of the structure come from the local model (same scenario, same numbers).
    def rail_interface(self, sample_positions_m, force_positions_m):
        return self.local.rail_interface(sample_positions_m, force_positions_m)

    def interface_flexibility(self, dt: float, interface_dofs) -> np.ndarray:
        return self.local.interface_flexibility(dt, interface_dofs)

    def foundation_flexibility(self, wheel_x_m) -> np.ndarray:
        """The track beyond the modelled one under the wheels (a static property: no node has it)."""
        return self.local.foundation_flexibility(wheel_x_m)

    def step_context(self, dt: float):
        """The local model's fixed facts for step size dt (rail line and flexibility: the
        coordinator's compiled kernels take them, step_paths.SplitCompiledPath)."""
        return self.local.step_context(dt)

    def predict_async(self, step, dt, interface_dofs, interface_loads_N):
        return self._predict_async(step, dt, "interface_disp_m", interface_dofs=index_array(interface_dofs),
                                   interface_loads_n=self._floats(interface_loads_N))

    def commit(self, step: int, dt: float, interface_dofs, interface_loads_N) -> None:
        self._queue(step, dt, {"interface_dofs": index_array(interface_dofs),
                               "interface_loads_n": self._floats(interface_loads_N)})

    def take_sample(self, response, sample: SampleLater | None) -> None:
        if sample is not None:
            forces = as_numpy(response.interface_forces_n)
            sample.value = {"acc_mps2": as_numpy(response.station_acc_mps2),
                            "disp_m": as_numpy(response.station_disp_m),
                            "interface_forces_N": forces, "interface_force_total_N": float(forces.sum())}

    def sensor_readings_later(self, t_s: float) -> SampleLater:
        return self._sample_later(t_s)

    def sensor_readings(self, t_s: float) -> dict:
        return dict(self.sensor_readings_later(t_s).result())
