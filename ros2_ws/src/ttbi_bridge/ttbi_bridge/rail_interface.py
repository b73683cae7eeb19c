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
"""

from __future__ import annotations

import numpy as np

from .beam_elements import BeamLine


class RailInterface:
    """Rail DOFs under the detection zones and force points of one step, with their look-ups."""

    def __init__(self, line: BeamLine, sample_positions_m: np.ndarray, force_positions_m: np.ndarray):
        self.line = line
        samples = np.asarray(sample_positions_m, dtype=float)
        _, dofs, N, _ = line.locate(np.concatenate([samples, np.asarray(force_positions_m, dtype=float)]))
        self.dofs = np.unique(dofs[dofs >= 0])          # global DOF indices, sorted
        sample_dofs = dofs[:samples.size]
        self._sample_local = np.searchsorted(self.dofs, np.maximum(sample_dofs, 0))
        self._sample_N = np.where(sample_dofs >= 0, N[:samples.size], 0.0)

    @property
    def size(self) -> int:
        return int(self.dofs.size)

    def rail_displacement_m(self, q: np.ndarray) -> np.ndarray:
        """Rail displacement (m, up) at the sample positions from the interface DOF values q."""
        return np.einsum("ij,ij->i", self._sample_N, q[self._sample_local])

    def load_vector(self, positions_m: np.ndarray, forces_down_N: np.ndarray) -> np.ndarray:
        """Consistent nodal loads on the interface DOFs of downward point forces (N) at x (m)."""
        _, dofs, N, _ = self.line.locate(np.asarray(positions_m, dtype=float))
        loads = N * (-np.asarray(forces_down_N, dtype=float))[:, None]
        keep = dofs >= 0
        local = np.searchsorted(self.dofs, dofs[keep])
        local = np.minimum(local, self.dofs.size - 1)
        if not np.array_equal(self.dofs[local], dofs[keep]):
            raise ValueError("a contact force lies outside the rail elements of this step's detection zones")
        return np.bincount(local, weights=loads[keep], minlength=self.dofs.size)
