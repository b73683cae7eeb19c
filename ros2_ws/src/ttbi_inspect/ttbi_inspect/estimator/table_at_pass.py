"""The response table brought to one pass's conditions: where the defect is, which stations, what train.

The table (offline/response_table.py) holds the sub-band scales g_k(d, l; v) of a defect on the
template's at one place of the span (the model's ``reference_x_m``) seen by all seven 1/8-point
stations. On a pass the defect is elsewhere and fewer stations see it, and the scale in a
sub-band is a ratio of two responses whose spectra differ inside that band, weighted by the
deck's transfer from the contact to those stations: in the highest sub-band (225-450 Hz) the
twin's own scales of a defect at its pass's place and stations came out 30-40 % above the
table's (a 0.36 mm x 76 mm cavity at 4.22 m and a 0.73 mm x 105 mm one at 2.59 m, three cars on
the light deck; a 0.63 mm x 179 mm one at 4.24 m, one car), 3-15 % in the middle one and
within 5 % in the lowest. The posterior, asked for a larger high-band share, answered with a
deeper defect (+58 % and +159 % on the first two).

So the second stage's size is read once from the table, and then the twin is run with that
defect (the posterior's medians d, l) at the fitted position, with the pass's train, stations
and samples, and its response measured exactly as the pass's was (the same template, at the
same shift: locate.band_scales). Each sub-band's factor

    c_k = a_k(twin, d, l) / g_k(d, l; v)

brings the table to the pass (size.predicted_scales: c_k g_k), and the size is read again; the
factor is measured again at the new medians (PASS_ITERATIONS in all). A factor is measured
where the sub-band tells something on this pass (the table's scale at least INFORMATIVE_SIGMAS
of the pass's standard errors) and held to FACTOR_LIMITS. The table's
own shape over depth and length is kept: the factors are what the place and the stations
change, the same for nearby depths and lengths.
"""

from __future__ import annotations

import numpy as np

from ..model.finder_model import FinderModel
from . import locate, size, twin_runs
from .kinematics import TrainKinematics
from .measurement import Measurement

PASS_ITERATIONS = 2
"""Twin runs made to bring the table to a pass (each at the size read with the factors before)."""
INFORMATIVE_SIGMAS = 2.0
"""A sub-band whose table scale at the medians is below this many of the pass's standard errors
keeps factor 1: it tells the size nothing on this pass, and its twin scale, as small, nothing of
the factor (a 173 mm bulge at 76 km/h above 225 Hz: 0.5 and 2 on successive medians)."""
FACTOR_LIMITS = (0.5, 2.0)
"""The factors are held to this range: the place and the stations changed the twin's scales by
-5 % to +40 % on the cases above."""


def band_factors(meas: Measurement, base: dict, train: TrainKinematics, model: FinderModel,
                 fitted: locate.Refinement, smooth: np.ndarray, depth_m: float, length_m: float,
                 run=twin_runs.run_accel) -> np.ndarray:
    """c_k (module doc) for the defect of ``fitted``'s kind, ``depth_m`` x ``length_m`` (m), at
    ``fitted.x_m`` on this pass: one twin run with it (the template's run is made again only where
    ``run`` does not keep it: finder.once_per_scenario does)."""
    sign = 1.0 if fitted.kind == "bulge" else -1.0
    template = locate.defect_response(meas, base, train, model,
                                      locate.template_rssi(model, fitted.kind, fitted.template_x_m), smooth, run)
    defect = locate.defect_response(meas, base, train, model, {
        "position_m": fitted.x_m, "length_m": float(length_m), "amplitude_m": sign * float(depth_m)}, smooth, run)
    twin, _, _ = locate.band_scales(defect, template, meas.sample_rate_hz, 0.0, model.sub_bands_hz,
                                    tau_s=fitted.shift_s)
    speed_kmh = train.strike_speed_mps(fitted.x_m) * 3.6
    table = size.predicted_scales(model, fitted.kind, speed_kmh, [depth_m], [length_m])[0, 0]
    informative = table >= INFORMATIVE_SIGMAS * np.asarray(fitted.band_sigmas, dtype=float)
    factors = np.where(informative, np.asarray(twin) / np.maximum(table, 1e-12), 1.0)
    return np.clip(factors, *FACTOR_LIMITS)


def estimate(meas: Measurement, base: dict, train: TrainKinematics, model: FinderModel, fitted: locate.Refinement,
             smooth: np.ndarray, run=twin_runs.run_accel, iterations: int = PASS_ITERATIONS):
    """(size.SizePosterior, the factors c_k, twin runs made): the size of ``fitted``'s defect read
    from the table brought to this pass (module doc)."""
    speed_kmh = train.strike_speed_mps(fitted.x_m) * 3.6
    posterior = size.estimate(model, fitted.band_scales, fitted.band_sigmas, fitted.kind, speed_kmh)
    factors = np.ones(len(model.sub_bands_hz))
    for _ in range(iterations):
        factors = band_factors(meas, base, train, model, fitted, smooth, posterior.depth_m, posterior.length_m, run)
        posterior = size.estimate(model, fitted.band_scales, fitted.band_sigmas, fitted.kind, speed_kmh,
                                  band_factors=factors)
    return posterior, factors, iterations
