"""What the STM solver asks of the vehicle and the track-bridge (docs/design.md, "The STM contract").

The solver (stm.StaggeredTimeMarching) and its run recorder reach the two subsystems only
through these Protocols, whether a subsystem is a model of this process or a node of the twin
behind a ROS 2 service (ttbi_twin.ros_proxies):

- ``VehicleSubsystem`` and ``TrackBridgeSubsystem``: the static start, the tentative step under
  the predicted forces, the flexibilities of the condensed responses, the commit (the paper's
  section 3.1, steps 1-4 of docs/design.md), and the fixed facts and sensors the recorder reads;
- ``CompiledVehicle`` and ``CompiledTrackBridge`` add what the compiled in-process step needs
  (compiled_step.py): the step-size context with its kernel inputs, and the committed Newmark
  state;
- ``RemoteVehicle`` and ``RemoteTrackBridge`` add what subsystems behind services offer: the
  tentative step asked for without waiting (``predict_async``, so that both are answered in
  parallel) and sensor readings handed over with a later exchange (``*_later``).

The solver picks its step path from these once, when it is built (step_paths.choose_step_path);
tests/test_protocols.py has mypy check that the models and the proxies satisfy them.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from ttbi_bridge.rail_interface import RailInterface
from ttbi_bridge.track_bridge_model import TrackStepContext
from ttbi_common.newmark import StateArrays
from ttbi_vehicle.vehicle_model import VehicleStepContext


class Pending(Protocol):
    """An answer on its way (a service call): ``result()`` waits for it."""

    def result(self) -> Any: ...


class VehicleSubsystem(Protocol):
    """The vehicle as the STM solver and the run recorder see it (forces in N, upward on the
    wheels; displacements in m, upward; t and dt in s)."""

    @property
    def n_wheels(self) -> int: ...
    @property
    def wheel_ids(self) -> list: ...
    @property
    def car_ids(self) -> list: ...
    @property
    def speed_mps(self) -> float: ...             # at t = 0
    @property
    def acceleration_mps2(self) -> float: ...     # constant (ttbi_vehicle.longitudinal_motion)

    def wheel_positions_m(self, t: float) -> np.ndarray: ...
    def static_wheel_loads_N(self, wheel_disp_m: np.ndarray | None = None) -> np.ndarray: ...
    def set_static_state(self, wheel_disp_m: np.ndarray, wheel_disp_next_m: np.ndarray | None = None,
                         delta_t: float | None = None) -> np.ndarray: ...
    def predict(self, step: int, dt: float, wheel_forces_N: np.ndarray) -> np.ndarray: ...
    def wheel_flexibility_m_per_N(self, dt: float) -> np.ndarray: ...
    def commit(self, step: int, dt: float, wheel_forces_N: np.ndarray) -> None: ...
    def body_accelerations_mps2(self, t_s: float) -> np.ndarray: ...


class TrackBridgeSubsystem(Protocol):
    """The track-bridge as the STM solver and the run recorder see it (forces in N, downward on
    the rail; positions in m; interface loads and displacements on the rail DOFs of
    ttbi_bridge.rail_interface)."""

    @property
    def track(self) -> Any: ...                   # ttbi_bridge TrackParameters (``model``)
    @property
    def sensors(self) -> Any: ...                 # ttbi_bridge SensorParameters (``sample_rate_Hz``)
    @property
    def station_names(self) -> list: ...
    @property
    def station_x(self) -> np.ndarray: ...
    @property
    def deck_link_x(self) -> np.ndarray: ...
    @property
    def track_weight_on_bridge_N(self) -> float: ...
    @property
    def bridge_frequencies_Hz(self) -> np.ndarray: ...

    def static_response(self, positions_m: np.ndarray, forces_down_N: np.ndarray,
                        sample_positions_m: np.ndarray) -> np.ndarray: ...
    def set_static_state(self, positions_m: np.ndarray, forces_down_N: np.ndarray,
                         positions_next_m: np.ndarray | None = None, forces_next_down_N: np.ndarray | None = None,
                         delta_t: float | None = None) -> None: ...
    def rail_interface(self, sample_positions_m: np.ndarray, force_positions_m: np.ndarray) -> RailInterface: ...
    def predict(self, step: int, dt: float, interface_dofs: np.ndarray,
                interface_loads_N: np.ndarray) -> np.ndarray: ...
    def interface_flexibility(self, dt: float, interface_dofs: np.ndarray) -> np.ndarray: ...
    def foundation_flexibility(self, wheel_x_m: np.ndarray) -> np.ndarray: ...
    def commit(self, step: int, dt: float, interface_dofs: np.ndarray, interface_loads_N: np.ndarray) -> None: ...
    def sensor_readings(self, t_s: float) -> dict: ...


@runtime_checkable
class CompiledVehicle(VehicleSubsystem, Protocol):
    """A vehicle model of this process: the compiled step takes its inputs and state directly."""

    def step_context(self, dt: float) -> VehicleStepContext: ...
    def committed_state(self) -> StateArrays: ...
    def set_committed_state(self, u: np.ndarray, v: np.ndarray, a: np.ndarray) -> None: ...


@runtime_checkable
class CompiledTrackBridge(TrackBridgeSubsystem, Protocol):
    """A track-bridge model of this process: the compiled step takes its inputs and state directly."""

    def step_context(self, dt: float) -> TrackStepContext: ...
    def committed_state(self) -> StateArrays: ...
    def set_committed_state(self, u: np.ndarray, v: np.ndarray, a: np.ndarray) -> None: ...


@runtime_checkable
class RemoteVehicle(VehicleSubsystem, Protocol):
    """A vehicle behind a service: the tentative step and the body accelerations come later."""

    def predict_async(self, step: int, dt: float, wheel_forces_N: np.ndarray) -> Pending: ...
    def body_accelerations_later(self, t_s: float) -> Pending: ...


@runtime_checkable
class RemoteTrackBridge(TrackBridgeSubsystem, Protocol):
    """A track-bridge behind a service: the tentative step and the sensor readings come later."""

    def predict_async(self, step: int, dt: float, interface_dofs: np.ndarray,
                      interface_loads_N: np.ndarray) -> Pending: ...
    def sensor_readings_later(self, t_s: float) -> Pending: ...
