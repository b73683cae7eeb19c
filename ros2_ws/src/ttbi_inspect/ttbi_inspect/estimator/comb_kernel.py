"""The first stage's comb C(x) in one compiled loop (numba), for detect.coherent_comb.

    python -m ttbi_inspect.estimator.comb_kernel     (scripts/setup.sh: compiles it into the cache)

C(x) = sum over the window's samples j and the stations s of S_x(j, s)^2 / N_x(j), with S_x the sum
over the axles of the band-passed record w samples from each axle's strike at x, and N_x(j) the
axles whose sample j lies inside the record (detect.coherent_comb has the physics). The loop
over the axles, the window and the stations is the numpy expression's sum written out: the
same additions in the same order for S_x, the final sum taken sample by sample (numpy sums
pairwise: C agrees with it to about 1e-15 relative, a test). It is the first stage's dearest
step: a strong RSSI's strike search evaluates the comb about a thousand times per inspection.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def comb_energy(padded, strike_index, window, n_samples):
    """C for each candidate (a vector): ``padded`` the record (samples x stations, in noise sigmas)
    with ``window`` zero rows before and after it, ``strike_index`` each candidate's strike sample
    per axle in the padded record (candidates x axles, int64, in [0, n_samples + window]),
    ``n_samples`` the record's own samples."""
    n_x, n_axles = strike_index.shape
    n_st = padded.shape[1]
    out = np.zeros(n_x)
    total = np.zeros((window, n_st))
    for x in range(n_x):
        total[:, :] = 0.0
        for a in range(n_axles):
            k0 = strike_index[x, a]
            for j in range(window):
                for s in range(n_st):
                    total[j, s] += padded[k0 + j, s]
        c = 0.0
        for j in range(window):
            inside = 0.0
            for a in range(n_axles):
                i = strike_index[x, a] + j
                if window <= i < n_samples + window:
                    inside += 1.0
            inside = max(inside, 1.0)
            for s in range(n_st):
                c += total[j, s] ** 2 / inside
        out[x] = c
    return out


def warm() -> float:
    """Compile the kernel (or load it from the cache) with the argument types of the finder's calls."""
    padded = np.zeros((8, 2))
    return float(comb_energy(padded, np.zeros((3, 2), dtype=np.int64), 2, 4).sum())


if __name__ == "__main__":
    warm()
