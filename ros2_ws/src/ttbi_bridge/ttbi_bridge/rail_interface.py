"""The rail under the wheels during one time step, condensed to a few DOFs (paper 2.5, 3.1).

Within a step the track-bridge is linear: the rail displacement anywhere in the wheels'
detection zones follows from the displacements q of the rail elements' end DOFs there, and
point forces on the rail enter only through those same DOFs. With the predicted state q_p
(under the predicted contact forces, from the track-bridge model) and the flexibility
G = K_eff^-1 restricted to these DOFs, contact forces l at positions x give exactly

    q(l) = q_p + G (B(x) l - B(x_p) l_p),     w(s) = N(s) q(l)

(B: consistent nodal loads of point forces, N: the elements' shape functions, the same ones
that ttbi_bridge.beam_elements uses for the full model). The STM loop iterates over this
instead of re-solving the whole track-bridge system in every iteration.

The look-ups are kept as flat tables (``element_*``, ``sample_*``) so that the compiled STM
iteration (ttbi_contact.stm_iteration) uses them through :func:`add_point_loads` and
:func:`rail_displacement_into`, the same functions as the methods here.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .beam_elements import BeamLine, shape_functions_at


class RailInterface:
    """Rail DOFs under the detection zones and force points of one step, with their look-ups."""

    def __init__(self, line: BeamLine, sample_positions_m: np.ndarray, force_positions_m: np.ndarray):
        samples = np.ascontiguousarray(sample_positions_m, dtype=float)
        points = np.ascontiguousarray(force_positions_m, dtype=float)
        # The interface's DOFs, and its elements: start x (m), length (m), shear parameter, local
        # DOF indices (-1: fixed); each sample's local DOF indices and shape functions.
        (self.dofs, self.element_x0_m, self.element_length_m, self.element_phi, self.element_local,
         self.sample_local, self.sample_N) = interface_tables(line.node_x, line.lengths, line.phi,
                                                               line.element_dofs, samples, points)
        self.line_start_m = line.start_m
        self.line_end_m = line.end_m

    def rail_displacement_m(self, q: np.ndarray) -> np.ndarray:
        """Rail displacement (m, up) at the sample positions from the interface DOF values q."""
        out = np.empty(self.sample_N.shape[0])
        rail_displacement_into(self.sample_local, self.sample_N, np.ascontiguousarray(q, dtype=float), out)
        return out

    def load_vector(self, positions_m: np.ndarray, forces_down_N: np.ndarray) -> np.ndarray:
        """Consistent nodal loads on the interface DOFs of downward point forces (N) at x (m);
        a force beyond the ends of the rail line carries nothing (it is off the structure)."""
        loads = np.zeros(self.dofs.size)
        outside = add_point_loads(self.element_x0_m, self.element_length_m, self.element_phi, self.element_local,
                                  self.line_start_m, self.line_end_m, np.ascontiguousarray(positions_m, dtype=float),
                                  np.ascontiguousarray(forces_down_N, dtype=float), 1.0, loads)
        if outside:
            raise ValueError(f"{outside} contact force(s) lie outside the rail elements of this step's detection zones")
        return loads


@njit(cache=True)
def point_load_entries(element_x0, element_length, element_phi, element_local, line_start, line_end, x,
                       local_dofs, per_newton):
    """Consistent nodal loads of a unit downward point force at x (m): the interface DOFs it
    loads into ``local_dofs`` (4,; -1: a fixed DOF) and the load on each per newton (N/N or
    N m/N, downward positive: the shape functions) into ``per_newton`` (4,). Returns 1 for a
    force on the interface elements, 0 for one off the rail line (it carries nothing), -1 for
    one on the rail line but outside the interface elements."""
    if x < line_start or x > line_end:
        return 0
    e = np.searchsorted(element_x0, x, side="right") - 1
    if e < 0 or e > element_x0.size - 1 or x > element_x0[e] + element_length[e] * (1.0 + 1e-12):
        return -1
    shape_functions_at((x - element_x0[e]) / element_length[e], element_length[e], element_phi[e], per_newton)
    for m in range(4):
        local_dofs[m] = element_local[e, m]
    return 1


@njit(cache=True)
def add_point_loads(element_x0, element_length, element_phi, element_local, line_start, line_end,
                    positions, forces_down, sign, loads):
    """Add the consistent nodal loads of downward point forces at x (m) to ``loads`` (over the
    interface DOFs), times ``sign`` (1: the upward nodal loads of the equations of motion);
    returns the number of forces on the rail line but outside the interface elements."""
    N = np.empty(4)
    local = np.empty(4, dtype=np.int64)
    outside = 0
    for p in range(positions.size):
        found = point_load_entries(element_x0, element_length, element_phi, element_local, line_start, line_end,
                                   positions[p], local, N)
        if found < 0:
            outside += 1
        elif found > 0:
            for m in range(4):
                if local[m] >= 0:
                    loads[local[m]] -= sign * N[m] * forces_down[p]
    return outside


@njit(cache=True)
def rail_displacement_into(sample_local, sample_N, q, out):
    """w(s) = N(s) q at every sample (m, up), into ``out``."""
    for i in range(out.size):
        w = 0.0
        for m in range(4):
            w += sample_N[i, m] * q[sample_local[i, m]]
        out[i] = w


@njit(cache=True)
def _element_of(node_x, x):
    """Index of the element that holds x (m), as BeamLine.locate: clipped to the line."""
    e = np.searchsorted(node_x, x, side="right") - 1
    return min(max(e, 0), node_x.size - 2)


@njit(cache=True)
def interface_tables(node_x, lengths, phi, element_dofs, samples, points):
    """The interface of :class:`RailInterface`: its DOFs (sorted global indices), its elements'
    start x, length and shear parameter, their local DOF indices (-1: fixed), and for every
    sample the local DOF indices and shape functions (0 off the line or on a fixed DOF)."""
    n_s = samples.size
    element = np.empty(n_s + points.size, dtype=np.int64)
    for i in range(n_s):
        element[i] = _element_of(node_x, samples[i])
    for i in range(points.size):
        element[n_s + i] = _element_of(node_x, points[i])
    elements = np.unique(element)
    global_dofs = element_dofs[elements]
    dofs = np.unique(global_dofs.ravel())
    dofs = dofs[dofs >= 0]
    local = np.full(global_dofs.shape, -1, dtype=np.int64)
    for e in range(elements.size):
        for m in range(4):
            if global_dofs[e, m] >= 0:
                local[e, m] = np.searchsorted(dofs, global_dofs[e, m])
    sample_local = np.zeros((n_s, 4), dtype=np.int64)
    sample_N = np.zeros((n_s, 4))
    N = np.empty(4)
    for i in range(n_s):
        x = samples[i]
        if x < node_x[0] or x > node_x[-1]:
            continue
        g = element[i]
        e = np.searchsorted(elements, g)
        shape_functions_at((x - node_x[g]) / lengths[g], lengths[g], phi[g], N)
        for m in range(4):
            if local[e, m] >= 0:
                sample_local[i, m] = local[e, m]
                sample_N[i, m] = N[m]
    return dofs, node_x[elements], lengths[elements], phi[elements], local, sample_local, sample_N
