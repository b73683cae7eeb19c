"""The moving subsystem: every car of the train (or a benchmark vehicle), stepped by Newmark-beta.

The cars run independently (paper 4.1: "the railcars are considered independently"), so the
train's matrices are block-diagonal; one dense factorisation per step size serves all cars.

This is the vehicle side of the STM contract (docs/design.md, ttbi_contact.solver.stm): predicted wheel-rail
forces in (N, upward on the wheel), wheel-centre displacements out (m, upward, measured from the
position where the wheel just touches the undeformed, smooth rail), plus the wheel flexibility
for the step size; then a commit with the converged forces.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.linalg

from ttbi_common.constants import GRAVITY_MPS2
from ttbi_common.newmark import DenseStepInputs, NewmarkIntegrator, StateArrays, plain_tuples

from .longitudinal_motion import travel_m
from .railcar import N_DOF, WHEEL_DOFS, gravity_load, railcar_matrices
from .vehicle_scenario import VehicleParameters

CONTACT_HERTZ = "hertz"
CONTACT_LINEAR = "linear_spring"
CONTACT_PRESCRIBED = "prescribed"


class VehicleKernelInputs(NamedTuple):
    """The vehicle's fixed inputs of a compiled step of size dt (ttbi_contact.solver.compiled_step).

    Its layout is compiled into the njit kernel that unpacks it (ttbi_contact.mechanics.kernel_packs:
    after a change of its fields scripts/setup.sh compiles the kernels again)."""

    newmark: DenseStepInputs     # the train's M, C, predictor coefficients, K_eff^-1, beta, gamma
    gravity_N: np.ndarray        # gravity load on every DOF (N, upward positive)
    wheel_dof: np.ndarray        # the DOF of every wheel (int64)
    D: np.ndarray                # wheel flexibility (m/N): VehicleModel.wheel_flexibility_m_per_N


@dataclass(frozen=True)
class VehicleStepContext:
    """What the vehicle keeps for one step size dt (s), computed once."""

    D: np.ndarray                               # wheel flexibility (m/N)
    kernel_inputs: VehicleKernelInputs | None   # None for a vehicle without DOFs (a moving force)
    kernel_arguments: tuple | None              # the same as plain tuples, as the compiled step is called


class VehicleModel:
    """Train, sprung mass or moving force, with the same stepping interface."""

    def __init__(self, params: VehicleParameters, beta: float = 0.25, gamma: float = 0.5):
        self.params = params
        self.speed_mps = params.speed_mps                  # at t = 0
        self.acceleration_mps2 = params.acceleration_mps2  # constant (longitudinal_motion.py)
        self.wheel_offsets_m = params.wheel_offsets_m()
        self.n_wheels = self.wheel_offsets_m.size
        if params.type == "train":
            self.contact_kind = CONTACT_HERTZ
            self.car_ids = [f"car{k + 1}" for k in range(params.number_of_cars)]
            self.wheel_ids = [f"car{k + 1}_w{j + 1}" for k in range(params.number_of_cars) for j in range(4)]
            m, c, k = railcar_matrices(params.car)
            n = params.number_of_cars
            M = scipy.linalg.block_diag(*([m] * n))
            C = scipy.linalg.block_diag(*([c] * n))
            K = scipy.linalg.block_diag(*([k] * n))
            self.gravity = np.tile(gravity_load(params.car), n)
            self.wheel_dof = np.concatenate([np.array(WHEEL_DOFS) + N_DOF * car for car in range(n)])
            self.body_dof = np.array([N_DOF * car for car in range(n)])   # car body bounce DOFs
        elif params.type == "hslm" and params.hslm.cars:
            # An HSLM train as railcars (hslm_railcars.py): cars of their own geometry, still
            # independent, so the matrices stay block-diagonal.
            self.contact_kind = CONTACT_HERTZ
            cars = params.hslm.cars
            self.car_ids = [f"car{k + 1}" for k in range(len(cars))]
            self.wheel_ids = [f"car{k + 1}_w{j + 1}" for k in range(len(cars)) for j in range(4)]
            blocks = [railcar_matrices(car) for car in cars]
            M, C, K = (scipy.linalg.block_diag(*[b[i] for b in blocks]) for i in range(3))
            self.gravity = np.concatenate([gravity_load(car) for car in cars])
            self.wheel_dof = np.concatenate([np.array(WHEEL_DOFS) + N_DOF * car for car in range(len(cars))])
            self.body_dof = np.array([N_DOF * car for car in range(len(cars))])
        elif params.type == "sprung_mass":
            self.contact_kind = CONTACT_LINEAR
            self.car_ids = ["mass"]
            self.wheel_ids = ["mass"]
            M = np.array([[params.mass_kg]])
            C = np.zeros((1, 1))
            K = np.zeros((1, 1))   # the spring is the contact element
            self.gravity = np.array([-GRAVITY_MPS2 * params.mass_kg])
            self.wheel_dof = np.array([0])
            self.body_dof = np.array([0])
        else:
            self.contact_kind = CONTACT_PRESCRIBED
            self.car_ids = []
            self.wheel_ids = ["force"] if params.type != "hslm" else [f"axle{i + 1}" for i in range(self.n_wheels)]
            M = C = K = None
            self.gravity = np.zeros(0)
            self.wheel_dof = np.zeros(0, dtype=int)
            self.body_dof = np.zeros(0, dtype=int)
        # The cars run independently: the train's matrices are block-diagonal, one block per car.
        block = N_DOF if self.contact_kind == CONTACT_HERTZ else None
        self.integrator = NewmarkIntegrator(M, C, K, beta, gamma, block) if M is not None else None
        self._step_contexts: dict[float, VehicleStepContext] = {}

    # ------------------------------------------------------------------ geometry
    @property
    def wheel_radius_m(self):
        return self.params.wheel_radius_m

    @property
    def contact_stiffness_N_per_m(self) -> float:
        return self.params.stiffness_N_per_m

    @property
    def contact_damping_Ns_per_m(self) -> float:
        return self.params.damping_Ns_per_m

    def wheel_positions_m(self, t: float) -> np.ndarray:
        """x of every wheel (m) at time t (s): x_i0 + v0 t + a t^2 / 2 (longitudinal_motion.py)."""
        return self.params.leading_wheel_start_m + self.wheel_offsets_m + travel_m(self.speed_mps,
                                                                                    self.acceleration_mps2, t)

    # ------------------------------------------------------------------ statics
    def static_wheel_loads_N(self, wheel_disp_m=None) -> np.ndarray:
        """Static wheel loads (N) with the wheels held at the given displacements (m; default:
        all on a rigid level rail). The state is not changed."""
        if self.integrator is None:
            if self.params.type == "hslm":
                return self.params.hslm.axle_forces_N.copy()
            return np.full(self.n_wheels, self.params.force_N)
        disp = np.zeros(self.n_wheels) if wheel_disp_m is None else np.asarray(wheel_disp_m, dtype=float)
        return self._static_reactions(disp)[1]

    def _static_reactions(self, wheel_disp_m: np.ndarray):
        """Static state for prescribed wheel displacements, and the wheel forces it needs."""
        n = self.integrator.n
        free = np.setdiff1d(np.arange(n), self.wheel_dof)
        u = np.zeros(n)
        u[self.wheel_dof] = wheel_disp_m
        K = self.integrator.K
        if free.size:
            rhs = self.gravity[free] - K[np.ix_(free, self.wheel_dof)] @ wheel_disp_m
            u[free] = np.linalg.solve(K[np.ix_(free, free)], rhs)
        forces = (K @ u - self.gravity)[self.wheel_dof]
        return u, forces

    def set_static_state(self, wheel_disp_m: np.ndarray, wheel_disp_next_m=None,
                         delta_t: float | None = None) -> np.ndarray:
        """Put the vehicle in static equilibrium with the given wheel displacements; return the
        wheel forces (N, upward on the wheels) that hold it there.

        With the wheel displacements a short time delta_t later as well, the vehicle starts
        quasi-static moving (NewmarkIntegrator.set_quasi_static_state); without them, at rest.
        """
        if self.integrator is None:
            return self.static_wheel_loads_N()
        u, forces = self._static_reactions(np.asarray(wheel_disp_m, dtype=float))
        if delta_t is None:
            self.integrator.set_static_state(u)
        else:
            u1, _ = self._static_reactions(np.asarray(wheel_disp_next_m, dtype=float))
            self.integrator.set_quasi_static_state(u, u1, delta_t)
        return forces

    # ------------------------------------------------------------------ STM contract
    def predict(self, step: int, dt: float, wheel_forces_N: np.ndarray) -> np.ndarray:
        """Tentative step n -> n+1 from the committed state under wheel forces at t_{n+1} (N,
        upward on the wheels); returns the wheel-centre displacements (m, upward).

        Within one step the vehicle is linear, so the displacements under any other forces f
        are y + D (f - f_pred) with D = :meth:`wheel_flexibility_m_per_N` (the STM loop
        iterates over that; stm.py)."""
        if self.integrator is None:
            return np.zeros(self.n_wheels)
        u_next = self.integrator.step_displacement(dt, self.gravity, self.wheel_dof,
                                                   np.asarray(wheel_forces_N, dtype=float))
        return u_next[self.wheel_dof]

    def wheel_flexibility_m_per_N(self, dt: float) -> np.ndarray:
        """D[i, j]: wheel-centre displacement of wheel i (m, up) at the end of a step of size dt
        per newton of upward force on wheel j: the wheel rows and columns of K_eff^-1
        (ttbi_common.newmark). A fixed property of the train for a step size."""
        return self.step_context(dt).D

    def step_context(self, dt: float) -> VehicleStepContext:
        """The wheel flexibility and the compiled step's inputs (:class:`VehicleKernelInputs`:
        the integrator's matrices, predictor coefficients and inverse, the gravity loads, the
        wheel DOFs and D) for step size dt (s), computed once."""
        context = self._step_contexts.get(dt)
        if context is None:
            if self.integrator is None:
                context = VehicleStepContext(np.zeros((self.n_wheels, self.n_wheels)), None, None)
            else:
                inverse = self.integrator.effective_solver(dt).solve(np.eye(self.integrator.n))
                D = inverse[np.ix_(self.wheel_dof, self.wheel_dof)].copy()
                inputs = VehicleKernelInputs(self.integrator.kernel_inputs(dt), self.gravity,
                                             self.wheel_dof.astype(np.int64), D)
                context = VehicleStepContext(D, inputs, plain_tuples(inputs))
            self._step_contexts[dt] = context
        return context

    def compiled_step_inputs(self, dt: float) -> VehicleKernelInputs | None:
        """The fixed inputs of a compiled step of size dt (ttbi_contact.solver.compiled_step; None for
        a vehicle without DOFs): those of :meth:`step_context`."""
        return self.step_context(dt).kernel_inputs

    def committed_state(self) -> StateArrays:
        """(u, v, a) of the committed state, for a compiled step (ttbi_contact.solver.compiled_step)."""
        return self.integrator.state_arrays()

    def set_committed_state(self, u: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        """Keep the state a compiled step committed (ttbi_contact.solver.compiled_step)."""
        self.integrator.set_committed_state(u, v, a)

    def commit(self, step: int, dt: float, wheel_forces_N: np.ndarray) -> None:
        """Complete step n -> n+1 under the converged wheel forces (N) and keep that state."""
        if self.integrator is None:
            return
        self.integrator.commit_step(dt, self.gravity, self.wheel_dof, np.asarray(wheel_forces_N, dtype=float))

    # ------------------------------------------------------------------ outputs
    def body_accelerations_mps2(self, t_s: float | None = None) -> np.ndarray:
        """Car body (or sprung mass) vertical acceleration of the committed state (m/s^2, up).

        ``t_s`` is the sample time; unused here, a remote (ROS) subsystem stamps its sensor
        messages with it."""
        if self.integrator is None:
            return np.zeros(0)
        return self.integrator.state.a[self.body_dof].copy()

    def wheel_state(self):
        """Committed wheel displacement and velocity (m, m/s, upward)."""
        if self.integrator is None:
            zeros = np.zeros(self.n_wheels)
            return zeros, zeros
        s = self.integrator.state
        return s.u[self.wheel_dof].copy(), s.v[self.wheel_dof].copy()
