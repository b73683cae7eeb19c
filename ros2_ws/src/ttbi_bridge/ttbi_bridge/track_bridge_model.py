"""The stationary subsystem: rail-sleeper-ballast track on a Timoshenko bridge (paper 2.2, 2.3).

Model, per rail (half-track):
- rail: Euler-Bernoulli beam elements (``rail_elements_per_bay`` per sleeper bay);
- at every sleeper: rail pad spring-dashpot (rail -> sleeper mass), ballast spring-dashpot
  (sleeper -> ballast mass), shear spring-dashpot between neighbouring ballast masses (on the
  deck and across the bridge ends only if ``track.ballast.shear_on_deck`` /
  ``shear_at_bridge_ends``, both true by default; docs/model.md);
- off the bridge each ballast mass rests on the subgrade (spring-dashpot to ground), on the
  bridge on the deck (spring-dashpot to the bridge node under that sleeper);
- bridge: Timoshenko beam elements; vertical DOF fixed at each support; Rayleigh damping
  fitted to the unloaded bridge's own modes.
With ``track.model: none`` the wheels act on the bridge beam itself (benchmarks of section 3.2).

The modelled track is the bridge with its approach and exit (track_bridge_scenario: by default
the rule of track_waves, set by the bridge and the track, not the train). Wheels beyond it ride
on the track's static flexibility (track_foundation), and in the first and last
rail_interface.HANDOVER_LENGTH_M of it they pass from one to the other (rail_interface, module
doc): the modelled rail takes the share s(x) of a wheel's force there. Neither the foundation
nor the zones add a DOF: the model's size is the bridge's and its approaches'.

Displacements are upward positive and measured from the dead-load equilibrium (self-weight of
rail, sleepers, ballast and bridge), which is what a zeroed deflection sensor shows. The
ballast-deck interface force is reported in total: the track's weight on the deck plus the
train-induced part (the bridge's own weight is not an interface force).

DOFs are numbered along x, so every matrix is narrow-banded and a banded Cholesky factor
serves each step size (ttbi_common.newmark).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from numba import njit

from ttbi_common.constants import GRAVITY_MPS2
from ttbi_common.newmark import NewmarkIntegrator, SparseStepInputs, StateArrays, plain_tuples

from .beam_elements import BeamLine, element_mass, element_stiffness, shear_parameter
from .rail_interface import HANDOVER_LENGTH_M, NO_HANDOVER, RailInterface, RailLine, modelled_shares, rail_line
from .track_bridge_scenario import BridgeParameters, SensorParameters, TrackParameters
from .track_foundation import FoundationTable, foundation_flexibility, foundation_table, no_foundation

_MERGE_TOL_M = 1e-6


class _Assembler:
    """COO triplets for M, C and K, kept in plain lists in the order they are added (duplicates
    are summed in that order when a matrix is made)."""

    def __init__(self):
        self.rows = {"M": [], "C": [], "K": []}
        self.cols = {"M": [], "C": [], "K": []}
        self.vals = {"M": [], "C": [], "K": []}

    def add_block(self, which: str, dofs, block: np.ndarray) -> None:
        """A square element block on ``dofs`` (-1: a fixed DOF, its rows and columns left out)."""
        keep = [i for i, d in enumerate(dofs) if d >= 0]
        d = [int(dofs[i]) for i in keep]
        b = np.asarray(block, dtype=float).tolist()
        rows, cols, vals = self.rows[which], self.cols[which], self.vals[which]
        for a, i in zip(keep, d):
            row = b[a]
            rows.extend([i] * len(d))
            cols.extend(d)
            vals.extend([row[c] for c in keep])

    def add_link(self, i: int, j: int, k: float, c: float) -> None:
        """Spring k (N/m) and dashpot c (N s/m) between DOF i and DOF j (j = -1: ground): the
        block [[1, -1], [-1, 1]] times k into K and times c into C."""
        i, j = int(i), int(j)
        for which, value in (("K", float(k)), ("C", float(c))):
            if i >= 0 and j >= 0:
                self.rows[which].extend((i, i, j, j))
                self.cols[which].extend((i, j, i, j))
                self.vals[which].extend((value, -value, -value, value))
            elif max(i, j) >= 0:
                self.rows[which].append(max(i, j))
                self.cols[which].append(max(i, j))
                self.vals[which].append(value)

    def add_mass(self, i: int, m: float) -> None:
        """A lumped mass m (kg) on DOF i."""
        self.rows["M"].append(int(i))
        self.cols["M"].append(int(i))
        self.vals["M"].append(float(m))

    def matrix(self, which: str, n: int) -> sp.csr_matrix:
        if not self.rows[which]:
            return sp.csr_matrix((n, n))
        r = np.asarray(self.rows[which], dtype=np.int64)
        c = np.asarray(self.cols[which], dtype=np.int64)
        v = np.asarray(self.vals[which], dtype=float)
        return sp.csr_matrix(sp.coo_matrix((v, (r, c)), shape=(n, n)))


def _merge_positions(xs) -> np.ndarray:
    xs = np.sort(np.asarray(list(xs), dtype=float))
    keep = np.concatenate([[True], np.diff(xs) > _MERGE_TOL_M])
    return xs[keep]


def _has_shear_link(track: TrackParameters, first_on_bridge: bool, second_on_bridge: bool) -> bool:
    """Whether neighbouring ballast masses are tied by a shear spring: always off the bridge;
    on the deck if ``ballast_shear_on_deck``; across a bridge end (one on the deck, one on the
    subgrade) if ``ballast_shear_at_bridge_ends``."""
    if first_on_bridge and second_on_bridge:
        return track.ballast_shear_on_deck
    if first_on_bridge or second_on_bridge:
        return track.ballast_shear_at_bridge_ends
    return True


class InterfaceBlock(NamedTuple):
    """G on one set of interface DOFs (interface_block)."""

    dofs: np.ndarray    # global interface DOFs (int64)
    G: np.ndarray       # K_eff^-1 restricted to them (m/N, rad/N, m/(N m), ...)


NO_INTERFACE = InterfaceBlock(np.zeros(0, dtype=np.int64), np.zeros((0, 0)))
"""The last interface block of a step size before its first interface_block."""


class TrackKernelInputs(NamedTuple):
    """The track-bridge's fixed inputs of a compiled step of size dt (ttbi_contact.solver.compiled_step)."""

    newmark: SparseStepInputs       # CSR M and C, predictor coefficients, banded factor of K_eff, beta, gamma
    rail_flexibility: np.ndarray    # K_eff^-1 over all rail DOFs (m/N, rad/N, ...): rail_flexibility
    rail_position: np.ndarray       # each global DOF's row in rail_flexibility (int64; -1: not a rail DOF)
    line: RailLine                  # the rail line's elements and handover zones (rail_interface.RailLine)
    foundation: FoundationTable     # the track beyond the modelled one (track_foundation)


class TrackStepContext:
    """What the track-bridge keeps for one step size dt (s): the compiled step's inputs (with the
    rail flexibility, computed once; ``kernel_arguments``: the same as plain tuples, as the
    compiled step is called) and the last interface block G, which consecutive steps often
    reuse (interface_flexibility and the compiled step both read and replace it)."""

    def __init__(self, kernel_inputs: TrackKernelInputs):
        self.kernel_inputs = kernel_inputs
        self.kernel_arguments = plain_tuples(kernel_inputs)
        self.last_interface = NO_INTERFACE

    @property
    def rail_flexibility(self) -> np.ndarray:
        return self.kernel_inputs.rail_flexibility


def _subdivide(nodes: np.ndarray, max_length: float) -> np.ndarray:
    out = [nodes[0]]
    for a, b in zip(nodes[:-1], nodes[1:]):
        n = int(np.ceil((b - a) / max_length - 1e-9))
        out.extend(a + (b - a) * np.arange(1, n + 1) / n)
    return np.array(out)


class TrackBridgeModel:
    """Track and bridge as one linear structure, stepped by Newmark-beta.

    The public methods are the track-bridge side of the STM contract (docs/design.md, ttbi_contact.solver.stm):
    predicted forces at rail positions in, displacements of the rail DOFs under the detection
    zones out (with their flexibility for the step size), then a commit with the converged forces.
    """

    def __init__(self, track: TrackParameters, bridge: BridgeParameters, sensors: SensorParameters,
                 beta: float = 0.25, gamma: float = 0.5):
        self.track = track
        self.bridge = bridge
        self.sensors = sensors
        self._build()
        self.integrator = NewmarkIntegrator(self.M, self.C, self.K, beta, gamma)
        line_dofs = self.rail_line.element_dofs.ravel()
        self._rail_dofs = np.unique(line_dofs[line_dofs >= 0])
        self._rail_dof_position = -np.ones(self.n_dof, dtype=np.int64)
        self._rail_dof_position[self._rail_dofs] = np.arange(self._rail_dofs.size)
        if track.model == "ballasted":
            # The handover zones: the first and last HANDOVER_LENGTH_M of the modelled track.
            start, end = -track.approach_length_m, bridge.length_m + track.exit_length_m
            self.handover_m = np.array([start, start + HANDOVER_LENGTH_M, end - HANDOVER_LENGTH_M, end])
            self.foundation = foundation_table(track, track.sleeper_offset_m, self.handover_m)
        else:
            self.handover_m = NO_HANDOVER.copy()
            self.foundation = no_foundation()
        self._rail_line = rail_line(self.rail_line, self.handover_m)     # the rail line as the kernels take it
        self._step_contexts: dict[float, TrackStepContext] = {}
        self._dead_load_state()

    # ------------------------------------------------------------------ assembly
    def _build(self) -> None:
        """Nodes, DOF numbering, M, C, K, the rail and bridge lines, deck links and sensors."""
        sleeper_x, rail_x, on_bridge, bridge_x, is_support = self._place_nodes()
        index = self._number_dofs(rail_x, sleeper_x, bridge_x, is_support)
        n = self.n_dof
        asm = _Assembler()
        bridge_asm = _Assembler()
        self._assemble_bridge(bridge_x, index, (asm, bridge_asm))
        C_bridge = self._rayleigh_damping(bridge_asm, index)
        if self.track.model == "ballasted":
            self._assemble_track(asm, sleeper_x, rail_x, on_bridge, bridge_x, index)
        else:
            self.deck_links = []
            self.rail_line = self.bridge_line

        self.M = asm.matrix("M", n)
        self.K = asm.matrix("K", n)
        self.C = asm.matrix("C", n) + C_bridge
        link = np.array([(bl, bw) for bl, bw, _ in self.deck_links], dtype=int).reshape(-1, 2)
        self._deck_ballast = link[:, 0]
        self._deck_bridge = link[:, 1]
        self.deck_link_x = np.array([x for _, _, x in self.deck_links])
        self._place_sensors(bridge_x, index)

    def _place_nodes(self):
        """(sleeper x, rail node x, sleeper on the deck, bridge node x, bridge node on a support),
        x in m from the bridge start; keeps sleeper_x, sleeper_on_bridge and bridge_x."""
        tr, br = self.track, self.bridge
        L = br.length_m
        # Sleepers and rail nodes (x = 0 at the bridge start).
        if tr.model == "ballasted":
            s = tr.sleeper_spacing_m
            k_first = int(np.ceil((-tr.approach_length_m - tr.sleeper_offset_m) / s))
            k_last = int(np.floor((L + tr.exit_length_m - tr.sleeper_offset_m) / s))
            sleeper_x = tr.sleeper_offset_m + s * np.arange(k_first, k_last + 1)
            n_sub = tr.rail_elements_per_bay
            rail_x = sleeper_x[0] + (s / n_sub) * np.arange((sleeper_x.size - 1) * n_sub + 1)
            on_bridge = (sleeper_x > _MERGE_TOL_M) & (sleeper_x < L - _MERGE_TOL_M)
        else:
            sleeper_x = np.zeros(0)
            rail_x = np.zeros(0)
            on_bridge = np.zeros(0, dtype=bool)
        self.sleeper_x = sleeper_x
        self.sleeper_on_bridge = on_bridge

        # Bridge nodes: ends, supports, sensor stations, sleepers on the deck, then subdivided.
        station_x = [st.position_m for st in self.sensors.stations]
        bridge_x = _merge_positions([0.0, L, *br.supports_m, *station_x, *sleeper_x[on_bridge]])
        bridge_x = _subdivide(bridge_x, br.max_element_length_m)
        bridge_x = _merge_positions(bridge_x)
        self.bridge_x = bridge_x
        is_support = np.zeros(bridge_x.size, dtype=bool)
        for sx in br.supports_m:
            is_support[np.argmin(np.abs(bridge_x - sx))] = True
        return sleeper_x, rail_x, on_bridge, bridge_x, is_support

    def _number_dofs(self, rail_x, sleeper_x, bridge_x, is_support) -> dict:
        """DOF index of every node's DOF of each kind (-1: fixed), numbered along x so that the
        matrices are narrow-banded; keeps n_dof and dof_index."""
        # DOF records (x, order, kind, index) -> numbering along x.
        records = []
        for i, x in enumerate(rail_x):
            records += [(x, 0, "rail_w", i), (x, 1, "rail_t", i)]
        for j, x in enumerate(sleeper_x):
            records += [(x, 2, "sleeper", j), (x, 3, "ballast", j)]
        for b, x in enumerate(bridge_x):
            if not is_support[b]:
                records.append((x, 4, "bridge_w", b))
            records.append((x, 5, "bridge_t", b))
        records.sort(key=lambda r: (r[0], r[1]))
        index = {"rail_w": -np.ones(rail_x.size, int), "rail_t": -np.ones(rail_x.size, int),
                 "sleeper": -np.ones(sleeper_x.size, int), "ballast": -np.ones(sleeper_x.size, int),
                 "bridge_w": -np.ones(bridge_x.size, int), "bridge_t": -np.ones(bridge_x.size, int)}
        for dof, (_, _, kind, i) in enumerate(records):
            index[kind][i] = dof
        self.n_dof = len(records)
        self.dof_index = index
        return index

    def _assemble_bridge(self, bridge_x, index: dict, assemblers) -> None:
        """The bridge's Timoshenko (or Euler-Bernoulli) elements into each of ``assemblers``;
        keeps bridge_line."""
        br = self.bridge
        rho_A = br.mass_per_length_kg_per_m
        timoshenko = br.beam_theory == "timoshenko"
        rho_I = br.density_kg_per_m3 * br.I_m4 if timoshenko else 0.0
        phis = []
        for e in range(bridge_x.size - 1):
            le = bridge_x[e + 1] - bridge_x[e]
            phi = shear_parameter(br.E_Pa, br.G_Pa, br.shear_coefficient, br.area_m2, br.I_m4, le) if timoshenko else 0.0
            phis.append(phi)
            dofs = [index["bridge_w"][e], index["bridge_t"][e], index["bridge_w"][e + 1], index["bridge_t"][e + 1]]
            ke = element_stiffness(br.E_Pa, br.I_m4, le, phi)
            me = element_mass(rho_A, le, phi, rho_I)
            for a in assemblers:
                a.add_block("K", dofs, ke)
                a.add_block("M", dofs, me)
        self.bridge_line = BeamLine(bridge_x, index["bridge_w"], index["bridge_t"], np.array(phis))

    def _rayleigh_damping(self, bridge_asm: _Assembler, index: dict):
        """Rayleigh damping matrix (N s/m) fitted to the unloaded bridge's own modes; keeps
        bridge_only_matrices, bridge_frequencies_Hz, rayleigh_alpha and rayleigh_beta."""
        br = self.bridge
        n = self.n_dof
        Kb = bridge_asm.matrix("K", n)
        Mb = bridge_asm.matrix("M", n)
        bdofs = np.array(sorted(set(index["bridge_w"][index["bridge_w"] >= 0]) | set(index["bridge_t"])))
        kb = Kb[bdofs][:, bdofs].toarray()
        mb = Mb[bdofs][:, bdofs].toarray()
        self.bridge_only_matrices = (bdofs, kb, mb)   # the bare bridge, for bridge_modes.py
        omega2 = scipy.linalg.eigh(kb, mb, eigvals_only=True)
        omega = np.sqrt(np.clip(omega2, 0.0, None))
        # Rotational "modes" of a Timoshenko mesh are far above the flexural ones; the
        # lowest ones are the flexural modes that define the bridge periods.
        self.bridge_frequencies_Hz = omega / (2.0 * np.pi)
        i, j = br.damping_modes
        wi, wj = omega[i - 1], omega[j - 1]
        zeta = br.damping_ratio
        self.rayleigh_alpha = 2.0 * zeta * wi * wj / (wi + wj)
        self.rayleigh_beta = 2.0 * zeta / (wi + wj)
        return self.rayleigh_alpha * Mb + self.rayleigh_beta * Kb

    def _assemble_track(self, asm: _Assembler, sleeper_x, rail_x, on_bridge, bridge_x, index: dict) -> None:
        """Rail elements, pads, sleepers, ballast, ballast shear, deck and subgrade links;
        keeps deck_links ((ballast DOF, bridge_w DOF, x m) of each) and rail_line."""
        tr = self.track
        m_rail = tr.rail_mass_kg_per_m
        for e in range(rail_x.size - 1):
            le = rail_x[e + 1] - rail_x[e]
            dofs = [index["rail_w"][e], index["rail_t"][e], index["rail_w"][e + 1], index["rail_t"][e + 1]]
            asm.add_block("K", dofs, element_stiffness(tr.rail_E_Pa, tr.rail_I_m4, le))
            asm.add_block("M", dofs, element_mass(m_rail, le))
        rail_node_of_sleeper = np.arange(sleeper_x.size) * tr.rail_elements_per_bay
        self.deck_links = []   # (ballast dof, bridge_w dof, x)
        for j, x in enumerate(sleeper_x):
            rw = index["rail_w"][rail_node_of_sleeper[j]]
            sl = index["sleeper"][j]
            bl = index["ballast"][j]
            asm.add_link(rw, sl, tr.pad_k_N_per_m, tr.pad_c_Ns_per_m)
            asm.add_mass(sl, tr.sleeper_mass_kg)
            asm.add_link(sl, bl, tr.ballast_k_N_per_m, tr.ballast_c_Ns_per_m)
            asm.add_mass(bl, tr.ballast_mass_kg)
            if j > 0 and _has_shear_link(tr, on_bridge[j - 1], on_bridge[j]):
                asm.add_link(index["ballast"][j - 1], bl, tr.ballast_shear_k_N_per_m, tr.ballast_shear_c_Ns_per_m)
            if on_bridge[j]:
                b = int(np.argmin(np.abs(bridge_x - x)))
                bw = index["bridge_w"][b]
                asm.add_link(bl, bw, tr.deck_k_N_per_m, tr.deck_c_Ns_per_m)
                self.deck_links.append((bl, bw, x))
            else:
                asm.add_link(bl, -1, tr.subgrade_k_N_per_m, tr.subgrade_c_Ns_per_m)
        self.rail_line = BeamLine(rail_x, index["rail_w"], index["rail_t"], 0.0)

    def _place_sensors(self, bridge_x, index: dict) -> None:
        """Sensors read nodal DOFs of the bridge directly (a node sits at every station)."""
        station_x = [st.position_m for st in self.sensors.stations]
        self.station_names = [st.name for st in self.sensors.stations]
        self.station_x = np.array(station_x)
        self._station_dof = np.array([index["bridge_w"][int(np.argmin(np.abs(bridge_x - x)))]
                                      for x in station_x])
        # A station on a fixed DOF (a support) reads 0: any DOF times 0.
        self._station_read = np.maximum(self._station_dof, 0)
        self._station_free = (self._station_dof >= 0).astype(float)

    def _dead_load_state(self) -> None:
        """Static response to the track's self-weight, kept only for the interface force.

        The bridge's own weight is carried by the bridge before the track is laid, so it
        strains neither ballast nor rail: only rail, sleepers and ballast load the system here.
        """
        g = GRAVITY_MPS2
        # Consistent loads of uniform weight on beam elements: M @ (unit downward acceleration
        # on every w DOF) is exact for beams and lumped masses alike.
        unit = np.zeros(self.n_dof)
        for kind in ("rail_w", "sleeper", "ballast"):
            d = self.dof_index[kind]
            unit[d[d >= 0]] = 1.0
        f = -g * (self.M @ unit)
        self.dead_load_u = self.integrator.static_solve(f)
        self.dead_interface_forces_N = self._deck_forces(self.dead_load_u, np.zeros(self.n_dof))
        self.track_weight_on_bridge_N = float(self.dead_interface_forces_N.sum())

    def _deck_forces(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Force of each ballast mass on the deck (N, downward positive)."""
        if self._deck_ballast.size == 0:
            return np.zeros(0)
        tr = self.track
        rel_u = u[self._deck_ballast] - u[self._deck_bridge]
        rel_v = v[self._deck_ballast] - v[self._deck_bridge]
        return -(tr.deck_k_N_per_m * rel_u + tr.deck_c_Ns_per_m * rel_v)

    # ------------------------------------------------------------------ geometry
    @property
    def rail_start_m(self) -> float:
        return self.rail_line.start_m if self.track.model == "ballasted" else -np.inf

    @property
    def rail_end_m(self) -> float:
        return self.rail_line.end_m if self.track.model == "ballasted" else np.inf

    # ------------------------------------------------------------------ loads
    def load_vector(self, positions_m: np.ndarray, forces_down_N: np.ndarray) -> np.ndarray:
        """Equivalent nodal loads of downward point forces on the rail (paper 2.5)."""
        if len(positions_m) == 0:
            return np.zeros(self.n_dof)
        return self.rail_line.point_force_vector(self.n_dof, np.asarray(positions_m), -np.asarray(forces_down_N))

    def rail_displacement(self, u: np.ndarray, sample_positions_m: np.ndarray) -> np.ndarray:
        """Rail vertical displacement (m, upward) at the sample points; 0 off a bare beam."""
        return self.rail_line.displacement_at(u, np.asarray(sample_positions_m, dtype=float))

    @property
    def fully_modelled_m(self) -> tuple:
        """(start, end) of the modelled track between its handover zones (m): where a wheel acts
        on the modelled rail alone (the whole line without zones)."""
        return float(self.handover_m[1]), float(self.handover_m[2])

    def modelled_loads(self, positions_m, forces_down_N) -> np.ndarray:
        """Equivalent nodal loads of contact forces (N, downward) at x (m): the share s(x) of each
        on the modelled rail (rail_interface, handover zones)."""
        x = np.ascontiguousarray(positions_m, dtype=float)
        return self.load_vector(x, modelled_shares(self.handover_m, x) * np.asarray(forces_down_N, dtype=float))

    # ------------------------------------------------------------------ STM contract
    def static_response(self, positions_m, forces_down_N, sample_positions_m) -> np.ndarray:
        """Rail displacement at samples under static contact forces, as the wheels see it (times
        the modelled share at each sample: rail_interface, handover zones); the state is unchanged."""
        u = self.integrator.static_solve(self.modelled_loads(positions_m, forces_down_N))
        samples = np.ascontiguousarray(sample_positions_m, dtype=float)
        return modelled_shares(self.handover_m, samples) * self.rail_displacement(u, samples)

    def station_influence_lines(self, rail_x_m) -> np.ndarray:
        """Static influence lines of the deck stations (sensors.stations): [s, j] is the static
        deck displacement (m, upward, from the dead-load state) at station s under a downward
        newton on the rail at rail_x_m[j] (m), times the modelled share s(x) of a handover zone.

        By Maxwell-Betti reciprocity (K symmetric) it is minus the rail displacement at x under
        an upward newton on the station's deck DOF: one static solve per station, whatever the
        number of positions. A station on a support reads 0."""
        x = np.ascontiguousarray(rail_x_m, dtype=float)
        out = np.zeros((len(self._station_dof), x.size))
        share = modelled_shares(self.handover_m, x)
        for s, dof in enumerate(self._station_dof):
            if dof < 0:
                continue
            unit = np.zeros(self.n_dof)
            unit[dof] = 1.0
            out[s] = -share * self.rail_displacement(self.integrator.static_solve(unit), x)
        return out

    def foundation_flexibility(self, wheel_x_m) -> np.ndarray:
        """H[i, j] (m/N): the static flexibility of the track beyond the modelled one under the
        wheels at x (m), times their foundation shares (track_foundation; all zeros while every
        wheel is between the handover zones). A fixed property of the track for given positions."""
        x = np.ascontiguousarray(wheel_x_m, dtype=float)
        H, band = foundation_flexibility(self.foundation, x)
        return H if band >= 0 else np.zeros((x.size, x.size))

    def set_static_state(self, positions_m, forces_down_N, positions_next_m=None, forces_next_down_N=None,
                         delta_t: float | None = None) -> None:
        """Start in static equilibrium under the given forces at their rail positions.

        With the forces a short time delta_t later as well, the start is quasi-static moving
        (velocities from the two static states, see NewmarkIntegrator.set_quasi_static_state);
        without them, at rest.
        """
        u = self.integrator.static_solve(self.modelled_loads(positions_m, forces_down_N))
        if delta_t is None:
            self.integrator.set_static_state(u)
        else:
            u1 = self.integrator.static_solve(self.modelled_loads(positions_next_m, forces_next_down_N))
            self.integrator.set_quasi_static_state(u, u1, delta_t)

    def rail_interface(self, sample_positions_m, force_positions_m) -> RailInterface:
        """The rail DOFs under this step's detection zones and contact points (rail_interface.py)."""
        return RailInterface(self._rail_line, sample_positions_m, force_positions_m)

    def predict(self, step: int, dt: float, interface_dofs, interface_loads_N) -> np.ndarray:
        """Tentative step n -> n+1 under the predicted contact forces, given as consistent nodal
        loads on ``interface_dofs`` (N or N m: RailInterface.load_vector); returns the
        displacements of those DOFs (m or rad). The state is not changed: :meth:`commit`
        takes the converged loads."""
        dofs = np.asarray(interface_dofs, dtype=np.int64)
        return self.integrator.step_displacement(dt, None, dofs, interface_loads_N)[dofs]

    def interface_flexibility(self, dt: float, interface_dofs) -> np.ndarray:
        """G = K_eff^-1 (step size dt) restricted to ``interface_dofs`` (m/N, rad/N, ...).

        A fixed property of the structure for a step size: K_eff^-1 over all rail DOFs is
        computed once per dt (one banded solve per rail DOF) and sliced for every step; the
        last slice of each dt is kept in its TrackStepContext, since consecutive steps often
        have the same DOFs (callers must not modify it)."""
        dofs = np.asarray(interface_dofs, dtype=np.int64)
        context = self.step_context(dt)
        last = context.last_interface
        block = interface_block(context.rail_flexibility, self._rail_dof_position, dofs, last.dofs, last.G)
        if block.shape[0] != dofs.size:
            raise ValueError(f"interface DOFs {dofs[self._rail_dof_position[dofs] < 0].tolist()} are not rail DOFs")
        context.last_interface = InterfaceBlock(dofs, block)
        return block

    def rail_flexibility(self, dt: float) -> np.ndarray:
        """K_eff^-1 (step size dt) over all rail DOFs, in the order of ``rail_dof_position``
        (m/N, rad/N, ...): one banded solve per rail DOF, computed once per dt."""
        return self.step_context(dt).rail_flexibility

    def step_context(self, dt: float) -> TrackStepContext:
        """The compiled step's inputs for step size dt (s) (:class:`TrackKernelInputs`: the
        integrator's matrices, predictor coefficients and factor, the rail flexibility with each
        global DOF's row in it, the rail line) and the last interface block, made once per dt."""
        context = self._step_contexts.get(dt)
        if context is None:
            flexibility = self.integrator.effective_solver(dt).inverse_block(self._rail_dofs)
            context = TrackStepContext(TrackKernelInputs(self.integrator.kernel_inputs(dt), flexibility,
                                                         self._rail_dof_position, self._rail_line, self.foundation))
            self._step_contexts[dt] = context
        return context

    def compiled_step_inputs(self, dt: float) -> TrackKernelInputs:
        """The fixed inputs of a compiled step of size dt (ttbi_contact.solver.compiled_step): those of
        :meth:`step_context`."""
        return self.step_context(dt).kernel_inputs

    def committed_state(self) -> StateArrays:
        """(u, v, a) of the committed state, for a compiled step (ttbi_contact.solver.compiled_step)."""
        return self.integrator.state_arrays()

    def set_committed_state(self, u: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        """Keep the state a compiled step committed (ttbi_contact.solver.compiled_step)."""
        self.integrator.set_committed_state(u, v, a)

    def commit(self, step: int, dt: float, interface_dofs, interface_loads_N) -> None:
        """Complete step n -> n+1 under the converged loads on ``interface_dofs`` and keep it."""
        self.integrator.commit_step(dt, None, interface_dofs, interface_loads_N)

    def loaded_bridge_frequencies_Hz(self, n_modes: int = 3) -> list:
        """The bridge's first ``n_modes`` frequencies (Hz) with the track on it: the track-bridge
        modes with the largest share of each unloaded bridge mode (bridge_modes.py); for
        ``track.model: none`` the unloaded ones."""
        from .bridge_modes import loaded_bridge_modes
        if self.track.model != "ballasted":
            return [float(f) for f in self.bridge_frequencies_Hz[:n_modes]]
        return list(loaded_bridge_modes(self, n_modes).frequencies_Hz)

    # ------------------------------------------------------------------ sensors
    def station_reading(self) -> tuple[np.ndarray, np.ndarray]:
        """(the DOF each sensor station reads, 1.0 where it has one and 0.0 where not): a
        station's acceleration is a[DOF] times that (sensor_readings; solver.compiled_run in
        ttbi_contact reads them so)."""
        return self._station_read, self._station_free

    def sensor_readings(self, t_s: float | None = None) -> dict:
        """Committed-state readings: deck acceleration (m/s^2, up) and displacement (m, up) per
        station, ballast-deck interface force (N, downward, dead load included).

        ``t_s`` is the sample time; unused here, a remote (ROS) subsystem stamps its sensor
        messages with it."""
        s = self.integrator.state
        acc = s.a[self._station_read] * self._station_free
        disp = s.u[self._station_read] * self._station_free
        deck = self.dead_interface_forces_N + self._deck_forces(s.u, s.v)
        return {"acc_mps2": acc, "disp_m": disp, "interface_forces_N": deck,
                "interface_force_total_N": float(deck.sum())}


@njit(cache=True)
def interface_block(rail_flexibility, rail_position, dofs, last_dofs, last_block):
    """G: the rail flexibility on the interface DOFs ``dofs`` (global indices; rail_position:
    each global DOF's row in the rail flexibility, -1 for none). ``last_block`` itself when
    ``dofs`` are ``last_dofs``; an empty (0, 0) block when a DOF is not a rail DOF."""
    same = dofs.size == last_dofs.size
    if same:
        for i in range(dofs.size):
            if dofs[i] != last_dofs[i]:
                same = False
                break
    if same:
        return last_block
    position = np.empty(dofs.size, dtype=np.int64)
    for i in range(dofs.size):
        position[i] = rail_position[dofs[i]]
        if position[i] < 0:
            return np.empty((0, 0))
    return square_block(rail_flexibility, position)


@njit(cache=True)
def square_block(matrix, index):
    """matrix[index][:, index] (the same as numpy's fancy indexing, without its overhead)."""
    n = index.size
    out = np.empty((n, n))
    for i in range(n):
        row = index[i]
        for j in range(n):
            out[i, j] = matrix[row, index[j]]
    return out
