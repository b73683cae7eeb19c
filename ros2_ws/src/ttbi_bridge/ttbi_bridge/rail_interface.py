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
def _element_of(node_x, x, guess):
    """Index of the element that holds x (m), as BeamLine.locate: the last node at or before x,
    clipped to the line's elements. ``guess`` (an element at or before the answer, e.g. the
    previous sample's in ascending samples; -1: none) saves the binary search."""
    if guess >= 0 and node_x[guess] <= x:
        e = guess
        while e + 1 < node_x.size and node_x[e + 1] <= x:
            e += 1
    else:
        e = np.searchsorted(node_x, x, side="right") - 1
    return min(max(e, 0), node_x.size - 2)


@njit(cache=True)
def interface_tables(node_x, lengths, phi, element_dofs, samples, points):
    """The interface of :class:`RailInterface`: its DOFs (sorted global indices), its elements'
    start x, length and shear parameter, their local DOF indices (-1: fixed), and for every
    sample the local DOF indices and shape functions (0 off the line or on a fixed DOF).

    The samples come zone by zone, ascending within a zone, so each sample's element is found
    from the previous one's; the elements and DOFs in use are marked in tables over the range
    they span, which gives them sorted without sorting."""
    n_s = samples.size
    element = np.empty(n_s + points.size, dtype=np.int64)
    guess = -1
    for i in range(n_s):
        if i > 0 and samples[i] < samples[i - 1]:
            guess = -1
        element[i] = _element_of(node_x, samples[i], guess)
        guess = element[i]
    for i in range(points.size):
        element[n_s + i] = _element_of(node_x, points[i], -1)
    if element.size == 0:
        return (np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros((0, 4), dtype=np.int64),
                np.zeros((0, 4), dtype=np.int64), np.zeros((0, 4)))
    first, last = element.min(), element.max()
    # Elements in use, ascending, and each one's place among them.
    place = np.full(last - first + 1, -1, dtype=np.int64)
    for i in range(element.size):
        place[element[i] - first] = 0
    n_e = 0
    for k in range(place.size):
        if place[k] == 0:
            place[k] = n_e
            n_e += 1
    elements = np.empty(n_e, dtype=np.int64)
    for k in range(place.size):
        if place[k] >= 0:
            elements[place[k]] = first + k
    # Their DOFs, ascending (fixed ones left out), and each one's local index.
    low, high = -1, -1
    for e in range(n_e):
        for m in range(4):
            d = element_dofs[elements[e], m]
            if d >= 0:
                if low < 0 or d < low:
                    low = d
                if d > high:
                    high = d
    span = high - low + 1 if high >= 0 else 0
    dof_place = np.full(span, -1, dtype=np.int64)
    for e in range(n_e):
        for m in range(4):
            d = element_dofs[elements[e], m]
            if d >= 0:
                dof_place[d - low] = 0
    n_d = 0
    for k in range(span):
        if dof_place[k] == 0:
            dof_place[k] = n_d
            n_d += 1
    dofs = np.empty(n_d, dtype=np.int64)
    for k in range(span):
        if dof_place[k] >= 0:
            dofs[dof_place[k]] = low + k
    local = np.full((n_e, 4), -1, dtype=np.int64)
    for e in range(n_e):
        for m in range(4):
            d = element_dofs[elements[e], m]
            if d >= 0:
                local[e, m] = dof_place[d - low]
    sample_local = np.zeros((n_s, 4), dtype=np.int64)
    sample_N = np.zeros((n_s, 4))
    N = np.empty(4)
    for i in range(n_s):
        x = samples[i]
        if x < node_x[0] or x > node_x[-1]:
            continue
        g = element[i]
        e = place[g - first]
        shape_functions_at((x - node_x[g]) / lengths[g], lengths[g], phi[g], N)
        for m in range(4):
            if local[e, m] >= 0:
                sample_local[i, m] = local[e, m]
                sample_N[i, m] = N[m]
    return dofs, node_x[elements], lengths[elements], phi[elements], local, sample_local, sample_N
