"""Two-node beam elements with vertical displacement w and rotation theta at each node.

Paper section 2.2 (Euler-Bernoulli rail) and section 2.3 (Timoshenko bridge, direct stiffness
method). Node DOF order in every 4-vector: [w1, theta1, w2, theta2]; w upward positive, theta
counter-clockwise (dw/dx for Euler-Bernoulli).

The Timoshenko element is the exact two-node element of Friedman and Kosmatka (1993, Computers
& Structures 47(3), 473-481): its interpolation functions solve the homogeneous static
Timoshenko equations, so with phi = 12 E I / (kappa G A L^2) -> 0 it reduces to the Hermite
cubic Euler-Bernoulli element. The same interpolation functions give both the displacement at
an arbitrary point and the equivalent nodal loads of a point force there, which keeps the two
consistent (reciprocal).
"""

from __future__ import annotations

import numpy as np
from numba import njit


def shear_parameter(E: float, G: float, kappa: float, A: float, I: float, L: float) -> float:
    """phi = 12 E I / (kappa G A L^2) (dimensionless); 0 for an Euler-Bernoulli beam."""
    return 12.0 * E * I / (kappa * G * A * L * L)


def element_stiffness(E: float, I: float, L: float, phi: float = 0.0) -> np.ndarray:
    """Stiffness matrix (N/m, N, N m) of a Timoshenko element; phi = 0 gives Euler-Bernoulli."""
    c = E * I / ((1.0 + phi) * L ** 3)
    return c * np.array([
        [12.0, 6.0 * L, -12.0, 6.0 * L],
        [6.0 * L, (4.0 + phi) * L * L, -6.0 * L, (2.0 - phi) * L * L],
        [-12.0, -6.0 * L, 12.0, -6.0 * L],
        [6.0 * L, (2.0 - phi) * L * L, -6.0 * L, (4.0 + phi) * L * L],
    ])


def element_mass(rho_A: float, L: float, phi: float = 0.0, rho_I: float = 0.0) -> np.ndarray:
    """Consistent mass matrix (kg, kg m, kg m^2): translational part plus rotary inertia.

    rho_A is the mass per length (kg/m), rho_I the rotary inertia per length (kg m).
    Friedman and Kosmatka (1993), eqs. for M_rhoA and M_rhoI.
    """
    p = phi
    d = (1.0 + p) ** 2
    ct = rho_A * L / (210.0 * d)
    m11 = 70 * p * p + 147 * p + 78
    m12 = (35 * p * p + 77 * p + 44) * L / 4.0
    m13 = 35 * p * p + 63 * p + 27
    m14 = -(35 * p * p + 63 * p + 26) * L / 4.0
    m22 = (7 * p * p + 14 * p + 8) * L * L / 4.0
    m24 = -(7 * p * p + 14 * p + 6) * L * L / 4.0
    translational = ct * np.array([
        [m11, m12, m13, m14],
        [m12, m22, -m14, m24],
        [m13, -m14, m11, -m12],
        [m14, m24, -m12, m22],
    ])
    if rho_I == 0.0:
        return translational
    cr = rho_I / (30.0 * d * L)
    r12 = -(15 * p - 3) * L
    r22 = (10 * p * p + 5 * p + 4) * L * L
    r24 = (5 * p * p - 5 * p - 1) * L * L
    rotary = cr * np.array([
        [36.0, r12, -36.0, r12],
        [r12, r22, -r12, r24],
        [-36.0, -r12, 36.0, -r12],
        [r12, r24, -r12, r22],
    ])
    return translational + rotary


@njit(cache=True)
def shape_functions_at(xi, L, phi, out):
    """Interpolation functions of w at local coordinate xi = x/L in [0, 1] of one element of
    length L (m) and shear parameter phi, into ``out`` (4,):

    w(xi) = N1 w1 + N2 theta1 + N3 w2 + N4 theta2 (Friedman and Kosmatka 1993, eq. (13));
    for phi = 0 these are the Hermite cubics of the Euler-Bernoulli element.
    """
    x2 = xi * xi
    x3 = x2 * xi
    s = 1.0 / (1.0 + phi)
    out[0] = s * (2.0 * x3 - 3.0 * x2 - phi * xi + 1.0 + phi)
    out[1] = s * L * (x3 - (2.0 + 0.5 * phi) * x2 + (1.0 + 0.5 * phi) * xi)
    out[2] = -s * (2.0 * x3 - 3.0 * x2 - phi * xi)
    out[3] = s * L * (x3 - (1.0 - 0.5 * phi) * x2 - 0.5 * phi * xi)


@njit(cache=True)
def _shape_functions_rows(xi, L, phi, out):
    for i in range(xi.size):
        shape_functions_at(xi[i], L[i], phi[i], out[i])


def shape_functions(xi: np.ndarray, L: np.ndarray | float, phi: np.ndarray | float = 0.0) -> np.ndarray:
    """:func:`shape_functions_at` for many points: shape xi.shape + (4,), L and phi given per
    point or once for all."""
    xi = np.asarray(xi, dtype=float)
    # Fresh, writable, contiguous copies: the kernel is compiled (and cached) for those only.
    flat = np.array(xi.ravel(), dtype=float)
    L = np.array(np.broadcast_to(np.asarray(L, dtype=float), xi.shape).ravel(), dtype=float)
    phi = np.array(np.broadcast_to(np.asarray(phi, dtype=float), xi.shape).ravel(), dtype=float)
    out = np.empty((flat.size, 4))
    _shape_functions_rows(flat, L, phi, out)
    return out.reshape(xi.shape + (4,))


class BeamLine:
    """A line of beam elements over sorted node positions, with vectorised point look-up.

    Used for the rail (Euler-Bernoulli, phi = 0) and, when there is no track, for the bridge
    itself. ``dof_w`` and ``dof_theta`` map each node to its global DOF index, or -1 where
    that DOF is fixed (a support).
    """

    def __init__(self, node_x: np.ndarray, dof_w: np.ndarray, dof_theta: np.ndarray, phi: np.ndarray):
        self.node_x = np.asarray(node_x, dtype=float)
        self.lengths = np.diff(self.node_x)
        self.phi = np.broadcast_to(np.asarray(phi, dtype=float), self.lengths.shape).copy()
        n_el = self.lengths.size
        self.euler_bernoulli = not np.any(self.phi)
        self.element_dofs = np.empty((n_el, 4), dtype=int)
        self.element_dofs[:, 0] = dof_w[:-1]
        self.element_dofs[:, 1] = dof_theta[:-1]
        self.element_dofs[:, 2] = dof_w[1:]
        self.element_dofs[:, 3] = dof_theta[1:]

    @property
    def start_m(self) -> float:
        return float(self.node_x[0])

    @property
    def end_m(self) -> float:
        return float(self.node_x[-1])

    def locate(self, x: np.ndarray):
        """Element index, the element's 4 DOFs and N (n, 4) for points x (m) on the line.

        Points outside the line get the mask ``inside`` False (and zero shape functions).
        """
        x = np.asarray(x, dtype=float)
        element = np.searchsorted(self.node_x, x, side="right") - 1
        np.minimum(element, self.lengths.size - 1, out=element)
        np.maximum(element, 0, out=element)
        length = self.lengths[element]
        xi = (x - self.node_x[element]) / length
        N = shape_functions(xi, length, 0.0 if self.euler_bernoulli else self.phi[element])
        inside = (x >= self.node_x[0]) & (x <= self.node_x[-1])
        if not inside.all():
            N[~inside] = 0.0
        return element, self.element_dofs[element], N, inside

    def sampler(self, x: np.ndarray):
        """A function u -> w (m) at the fixed points x, with the look-up done once."""
        _, dofs, N, _ = self.locate(x)
        N = np.where(dofs >= 0, N, 0.0)
        dofs = np.maximum(dofs, 0)

        def sample(u: np.ndarray) -> np.ndarray:
            return np.einsum("ij,ij->i", N, u[dofs])
        return sample

    def displacement_at(self, u: np.ndarray, x: np.ndarray) -> np.ndarray:
        """w (m) at points x from the global displacement vector u (0 off the line)."""
        return self.sampler(x)(u)

    def point_force_vector(self, n_dof: int, x: np.ndarray, force_up_N: np.ndarray) -> np.ndarray:
        """Equivalent nodal loads (length n_dof) of vertical point forces (N, upward) at x (m)."""
        _, dofs, N, _ = self.locate(x)
        loads = N * np.asarray(force_up_N, dtype=float)[:, None]
        keep = dofs >= 0
        return np.bincount(dofs[keep], weights=loads[keep], minlength=n_dof)
