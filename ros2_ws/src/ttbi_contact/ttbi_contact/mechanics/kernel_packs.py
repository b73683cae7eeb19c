"""The named argument packs of the compiled STM step and iteration (paper section 3.1).

compiled_step.compiled_step and stm_iteration.iterate_step take their inputs and give their
results as these typing.NamedTuple packs, read by name, so that the order of two dozen arrays
is defined once, here, and not at every call. The packs of the subsystems live beside the
models that build them, since ttbi_vehicle and ttbi_bridge do not import ttbi_contact:
ttbi_vehicle.vehicle_model.VehicleKernelInputs, ttbi_bridge.track_bridge_model.TrackKernelInputs
and InterfaceBlock, ttbi_bridge.rail_interface.RailLine and InterfaceTables,
ttbi_common.newmark.StateArrays, DenseStepInputs and SparseStepInputs.

Across the call from Python into the compiled step the packs travel as plain nested tuples
(:func:`ttbi_common.newmark.plain_tuples`; :func:`unpack_as` makes the packs again, in the
kernel and in Python): numba's dispatcher takes about 2 us per NamedTuple and call to find the
argument types (its type fingerprint spells out every field name), 0.3 us for a plain tuple;
for the step's nineteen packs in and out that was 40 us a step, some 6 % of the default
scenario's step (measured 2026-12-16 on this project's 2-core VM).

The packs' layouts are compiled into the njit kernels that unpack them, and numba checks a
cached kernel against its own file only: scripts/setup.sh compiles the kernels again when a file
that names njit changes, which is why this file and ttbi_vehicle.vehicle_model (whose pack has
no kernel beside it) name it.

Positions x are along the track (m), forces upward on the wheel (N, compression positive).
"""

from __future__ import annotations

import functools
import typing
from typing import NamedTuple

import numpy as np
from numba.extending import overload

from ttbi_bridge.track_bridge_model import InterfaceBlock
from ttbi_common.newmark import StateArrays


def is_pack(cls) -> bool:
    """Whether ``cls`` is a pack class (a typing.NamedTuple)."""
    return isinstance(cls, type) and issubclass(cls, tuple) and hasattr(cls, "_fields")


def _fields_and_packs(cls) -> list:
    """(field name, the field's pack class or None) of every field of the pack class ``cls``."""
    hints = typing.get_type_hints(cls)
    return [(name, hints[name] if is_pack(hints.get(name)) else None) for name in cls._fields]


@functools.cache
def _builder(cls):
    """A Python function: nested plain tuples -> the pack of class ``cls`` (nested packs too).
    It makes the packs with tuple.__new__, without the NamedTuple's own __new__ (a Python call)
    and its argument checks: the tuples come from the compiled step, one value per field."""
    env = {"cls": cls, "new": tuple.__new__}
    items = []
    for i, (_, sub) in enumerate(_fields_and_packs(cls)):
        if sub is None:
            items.append(f"values[{i}]")
        else:
            env[f"build{i}"] = _builder(sub)
            items.append(f"build{i}(values[{i}])")
    if all(sub is None for _, sub in _fields_and_packs(cls)):
        exec("def build(values):\n    return new(cls, values)\n", env)
    else:
        exec(f"def build(values):\n    return new(cls, ({', '.join(items)},))\n", env)
    return env["build"]


def unpack_as(cls, values):
    """The pack of class ``cls`` from its plain nested tuples (ttbi_common.newmark.plain_tuples),
    nested packs made too; in Python and in compiled code (where it costs nothing)."""
    return _builder(cls)(values)


def pack_as_plain(pack):
    """A pack as plain nested tuples, in compiled code (ttbi_common.newmark.plain_tuples there)."""
    raise NotImplementedError("pack_as_plain is for compiled code; in Python use ttbi_common.newmark.plain_tuples")


@overload(unpack_as)
def _unpack_as_compiled(cls, values):
    klass = cls.instance_class
    env = {"klass": klass, "unpack_as": unpack_as}
    items = []
    for i, (_, sub) in enumerate(_fields_and_packs(klass)):
        if sub is None:
            items.append(f"values[{i}]")
        else:
            env[f"sub{i}"] = sub
            items.append(f"unpack_as(sub{i}, values[{i}])")
    exec(f"def impl(cls, values):\n    return klass({', '.join(items)})\n", env)
    return env["impl"]


@overload(pack_as_plain)
def _pack_as_plain_compiled(pack):
    klass = pack.instance_class
    env = {"pack_as_plain": pack_as_plain}
    items = [f"pack[{i}]" if sub is None else f"pack_as_plain(pack[{i}])"
             for i, (_, sub) in enumerate(_fields_and_packs(klass))]
    exec(f"def impl(pack):\n    return ({', '.join(items)},)\n", env)
    return env["impl"]


class ZoneRules(NamedTuple):
    """Where the detection zones are wide (contact_model.zone_tables; WheelRailContact.zone_inputs)."""

    rssi_start_m: np.ndarray        # start x of every RSSI a wide zone must cover (m; none for a point follower)
    rssi_end_m: np.ndarray          # end x of every such RSSI (m)
    wide_half_width_m: float        # half-width a of the wide zone (m)
    narrow_offsets_m: np.ndarray    # sample offsets of a narrow zone from the wheel centre (m)
    wide_offsets_m: np.ndarray      # sample offsets of a wide zone (m)
    narrow_sag_m: np.ndarray        # the wheel contour's height above its lowest point at each (m; multipoint.circle_sags_m)
    wide_sag_m: np.ndarray          # the same for the wide zone (m)


class ZoneTables(NamedTuple):
    """The detection zones of all wheels for one step (contact_model.DetectionZones)."""

    wheel_x_m: np.ndarray     # x of every wheel (m)
    bounds: np.ndarray        # zone i holds the samples bounds[i]:bounds[i + 1] (int64)
    xi_m: np.ndarray          # every sample's offset from its wheel centre (m)
    single: np.ndarray        # True for a narrow zone (one contact point) (bool)
    samples_m: np.ndarray     # every sample's x = wheel x + offset (m)
    sag_m: np.ndarray         # the wheel contour's height above its lowest point at every sample (m)


class ProfileTables(NamedTuple):
    """A whole rail profile as irregularity.rail_profile_heights takes it (RailProfile.kernel_tables)."""

    has_random: bool                # whether there is a random long-wave profile
    envelope: np.ndarray            # its complex envelope g on one period (m; RandomProfile)
    envelope_slope: np.ndarray      # dg/dx times the grid step (m)
    grid_step_m: float              # the envelope's grid step (m)
    w0_rad_per_m: float             # its carrier wavenumber (rad/m)
    mean_m: float                   # its mean over the track, taken off (m)
    rssi_start_m: np.ndarray        # start x0 - l/2 of every cosine RSSI (m)
    rssi_length_m: np.ndarray       # its length l (m)
    rssi_amplitude_m: np.ndarray    # its amplitude A (m; bulge > 0, cavity < 0)
    sin_amplitude_m: np.ndarray     # amplitude of every sinusoid (m)
    sin_wavelength_m: np.ndarray    # its wavelength (m)
    sin_start_m: np.ndarray         # where it starts (m)
    sin_end_m: np.ndarray           # where it ends (m)
    path_first_x_m: np.ndarray      # first x of every tabulated path (m; rigid_wheel_path)
    path_spacing_m: np.ndarray      # its spacing (m)
    path_bounds: np.ndarray         # path d holds path_values[bounds[d]:bounds[d + 1]] (int64)
    path_values_m: np.ndarray       # the paths' heights (m)


class ContactLaw(NamedTuple):
    """The contact law and the zone search's wheel (hertz.py; WheelRailContact.kernel_law)."""

    code: int                       # hertz.LAW_HERTZ or hertz.LAW_LINEAR
    radius_m: float                 # wheel radius for the zone search (m); -1: a point follower
    hertz_G: float                  # Hertz coefficient G (m/N^(2/3); 0 for a linear spring)
    linear_k_N_per_m: float         # stiffness of the linear (or linearised) contact spring (N/m)


class ContactInputs(NamedTuple):
    """What the compiled step takes from the vehicle's kinematics and the contact, fixed for a run."""

    wheel_x0_m: np.ndarray          # x of every wheel at t = 0 (m); wheel x = x0 + v0 t + a t^2 / 2
    speed_mps: float                # the vehicle's speed at t = 0, v0 (m/s)
    acceleration_mps2: float        # its constant acceleration, a (m/s^2; ttbi_vehicle.longitudinal_motion)
    zones: ZoneRules
    profile: ProfileTables
    law: ContactLaw


class ContactPoints(NamedTuple):
    """Contact points the iteration starts from: the last step's, carried along with their wheels."""

    x_m: np.ndarray         # x of every point (m)
    wheel: np.ndarray       # the wheel each point belongs to (int64)
    share: np.ndarray       # each point's share of its wheel's force (1)


class Predictions(NamedTuple):
    """Both subsystems' tentative responses under the predicted forces and their flexibilities
    for this step size: y = y_p + D (f - f_p), q = q_p + G (b - b_p) (stm.py module doc)."""

    wheel_disp_m: np.ndarray        # y_p: wheel-centre displacements (m, up)
    wheel_forces_N: np.ndarray      # f_p: the predicted wheel forces (N); the iteration starts from them
    D: np.ndarray                   # wheel flexibility (m/N)
    interface_disp: np.ndarray      # q_p: displacements of the rail interface DOFs (m, rad)
    interface_loads_N: np.ndarray   # b_p: the predicted forces' nodal loads on them (N, N m)
    G: np.ndarray                   # rail-interface flexibility (m/N, rad/N, ...)


class IterationControls(NamedTuple):
    """When the iteration stops (stm.py module doc)."""

    tolerance_N: float              # largest change of a wheel force at convergence (N)
    max_iterations: int             # most evaluations of the contact model
    newton_sweeps: int              # Newton steps on the condensed model per evaluation


NOT_CONVERGED = -1
"""IterationResult.iterations of a step whose forces did not converge (its residual says which wheel)."""
OUTSIDE_INTERFACE = -2
"""IterationResult.iterations of a step with a contact force outside the rail elements of its detection zones."""
NOT_RAIL_DOFS = -3
"""IterationResult.iterations of a step whose rail interface holds a DOF that is not a rail DOF (a broken
rail line table). These three are the only failures a compiled step reports; the solver turns them into
exceptions (solver.stm.check_step_outcome)."""


class IterationResult(NamedTuple):
    """The converged contact state of a step (stm_iteration.iterate_step)."""

    iterations: int                 # evaluations; <= 0: NOT_CONVERGED, OUTSIDE_INTERFACE, NOT_RAIL_DOFS
    forces_N: np.ndarray            # wheel forces (N)
    interface_loads_N: np.ndarray   # their nodal loads on the rail interface DOFs (N, N m)
    point_x_m: np.ndarray           # x of every contact point (m)
    point_force_N: np.ndarray       # force of every contact point (N)
    point_wheel: np.ndarray         # the wheel of every contact point (int64)
    point_compression_m: np.ndarray # spring compression at every point (m; <= 0: gap)
    point_share: np.ndarray         # each point's share of its wheel's force (1)
    residual_N: np.ndarray          # last change of every wheel force (N): which wheel did not converge


class StepResult(NamedTuple):
    """A compiled step (compiled_step.compiled_step): the contact state and both committed states.

    When ``contact.iterations`` <= 0 the states are the unchanged ones."""

    contact: IterationResult
    vehicle: StateArrays            # the vehicle's committed (u, v, a) (ttbi_common.newmark)
    track: StateArrays              # the track-bridge's
    interface: InterfaceBlock       # interface DOFs and G of this step (ttbi_bridge.track_bridge_model)
    wheel_x_m: np.ndarray           # x of every wheel at the step's end (m)
