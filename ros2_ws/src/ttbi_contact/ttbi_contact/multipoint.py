"""Multi-point wheel-rail contact search (paper sections 2.5.2 and 2.5.3, Figures 4-6).

A rigid circular wheel of radius R with its centre above x_w. Over the contact detection zone
x_w + xi, xi in [-a, a], the wheel's lower contour lies at

    b(xi) = y_w + R - sqrt(R^2 - xi^2)       (y_w: wheel-centre displacement, m, upward),

and the rail surface at s(xi) = rail displacement + irregularity (m, upward). The virtual
penetration p(xi) = s(xi) - b(xi) is what the paper's two-step search evaluates: step 1 places
the wheel on its virtual path and finds the virtual penetration/separation over the zone;
step 2 moves the wheel centre vertically by the largest of them, which gives the actual path
of the wheel centre and the actual contact point(s) where that maximum is attained. With a
compliant (Hertz) contact the wheel centre is not on the actual path but below it by the
compression; every local maximum of p with p > 0 is then an actual contact point, carrying
one Hertz element of compression p there (Figure 6a: one point most of the time, two while
the wheel spans a dip).

Grid maxima are refined by a parabola through the three samples around them, so that the
contact height is exact to far below a micrometre for sub-millimetre sampling.
"""

from __future__ import annotations

import numpy as np


def circle_sag_m(xi_m: np.ndarray, radius_m: float) -> np.ndarray:
    """Height of the wheel contour above its lowest point at horizontal offset xi (m)."""
    xi = np.asarray(xi_m, dtype=float)
    return radius_m - np.sqrt(np.maximum(radius_m * radius_m - xi * xi, 0.0))


def zone_offsets_m(half_width_m: float, spacing_m: float) -> np.ndarray:
    """Symmetric detection-zone offsets xi (m) from -a to a, a sample at xi = 0."""
    n = max(1, int(np.ceil(half_width_m / spacing_m - 1e-9)))
    return spacing_m * np.arange(-n, n + 1)


def local_maxima(values: np.ndarray) -> np.ndarray:
    """Indices of the local maxima of a sampled curve (ends included when they are maxima)."""
    v = np.asarray(values)
    if v.size == 1:
        return np.array([0])
    left = np.empty(v.size, dtype=bool)
    right = np.empty(v.size, dtype=bool)
    left[0] = True
    left[1:] = v[1:] > v[:-1]
    right[-1] = True
    right[:-1] = v[:-1] >= v[1:]
    return np.flatnonzero(left & right)


def refine_maxima(xi: np.ndarray, values: np.ndarray, idx: np.ndarray):
    """Parabolic refinement of grid maxima: (positions xi*, values p*) for each index."""
    x_out = xi[idx].astype(float).copy()
    v_out = values[idx].astype(float).copy()
    inner = (idx > 0) & (idx < values.size - 1)
    if np.any(inner):
        i = idx[inner]
        ym, y0, yp = values[i - 1], values[i], values[i + 1]
        denom = ym - 2.0 * y0 + yp
        safe = denom < 0.0
        shift = np.where(safe, 0.5 * (ym - yp) / np.where(safe, denom, -1.0), 0.0)
        h = xi[i + 1] - xi[i]
        x_out[inner] = xi[i] + shift * h
        v_out[inner] = y0 - 0.25 * (ym - yp) * shift
    return x_out, v_out


def contact_points(xi_m: np.ndarray, rail_surface_m: np.ndarray, wheel_centre_disp_m: float,
                   radius_m: float | None):
    """Actual contact points of one wheel: (offsets xi (m), compressions (m)), compression > 0.

    ``radius_m`` None: a point follower (single point at xi = 0, compression may be <= 0,
    for the linear benchmark spring).
    """
    if radius_m is None:
        return np.array([0.0]), np.array([rail_surface_m[0] - wheel_centre_disp_m])
    p = rail_surface_m - wheel_centre_disp_m - circle_sag_m(xi_m, radius_m)
    idx = local_maxima(p)
    idx = idx[p[idx] > 0.0]
    if idx.size == 0:
        return np.zeros(0), np.zeros(0)
    return refine_maxima(xi_m, p, idx)


def single_contact_points(xi_m: np.ndarray, rail_surface_m: np.ndarray, wheel_centre_disp_m: np.ndarray,
                          radius_m: float | None):
    """One contact point per wheel for many wheels at once (rows of ``rail_surface_m``).

    For narrow zones over a smooth rail, where the penetration has a single maximum: returns
    (offsets xi (m), compressions (m), possibly <= 0 = no contact) per row.
    """
    y = np.asarray(wheel_centre_disp_m, dtype=float)[:, None]
    if radius_m is None:
        return np.zeros(len(y)), rail_surface_m[:, 0] - y[:, 0]
    p = rail_surface_m - y - circle_sag_m(xi_m, radius_m)[None, :]
    i = np.minimum(np.maximum(np.argmax(p, axis=1), 1), xi_m.size - 2)
    rows = np.arange(p.shape[0])
    ym, y0, yp = p[rows, i - 1], p[rows, i], p[rows, i + 1]
    denom = ym - 2.0 * y0 + yp
    safe = denom < 0.0
    shift = np.where(safe, 0.5 * (ym - yp) / np.where(safe, denom, -1.0), 0.0)
    shift = np.minimum(np.maximum(shift, -1.0), 1.0)
    return xi_m[i] + shift * (xi_m[1] - xi_m[0]), y0 - 0.25 * (ym - yp) * shift


def actual_centre_path(wheel_x_m: np.ndarray, profile, radius_m: float, half_width_m: float,
                       spacing_m: float):
    """Actual path of the wheel centre over a rigid rail with profile r(x) (paper Figure 6).

    Returns (path_m, contacts): path_m[i] is the lowest wheel-centre height (relative to R
    above the smooth rail) at which the wheel at wheel_x_m[i] touches without penetrating,
    i.e. max over the zone of r(x_w + xi) - sag(xi); contacts[i] lists the x (m) of the
    contact points, the local maxima that reach that height within 1e-9 m.
    """
    xi = zone_offsets_m(half_width_m, spacing_m)
    path = np.empty(len(wheel_x_m))
    contacts = []
    sag = circle_sag_m(xi, radius_m)
    for i, xw in enumerate(wheel_x_m):
        p = profile(xw + xi) - sag
        idx = local_maxima(p)
        xs, vs = refine_maxima(xi, p, idx)
        top = vs.max()
        path[i] = top
        contacts.append(xw + xs[vs >= top - 1e-9])
    return path, contacts
