"""Second stage: the twin's own response fitted to the measured signals (model updating).

Given the first stage's position x1, the twin (the bridge model of the scenario, the train of
the pass) is run without a defect (S) and with a template defect at x1 (a cavity of the finder
model's ``template_depth_m`` x ``template_length_m``, R). Their band-passed difference D = bp(R - S) is
the response the defect adds; it has the same shape for every depth and length of the defect
(measured on the twin: correlation >= 0.99 between 0.1 and 1.5 mm, 20 and 200 mm) and changes
sign for a bulge. The measurement's band-passed excess y = bp(m - S) is then fitted by least
squares (model updating by output error, e.g. Friswell and Mottershead 1995, "Finite element
model updating in structural dynamics", ch. 4) with

    y(t) ~ a D(t - tau),

a shift tau (a defect dx further along the span is struck dx / v later by every axle: x = x1 +
v tau) and a scale a (linear, solved in closed form for every tau). The sign of a tells cavity
(a > 0) from bulge (a < 0); for a bulge a bulge template is run and fitted again (tau within
0.1 m).

Depth and length: at the fitted shift the template's scale is measured in the model's sub-bands
(``sub_bands_hz``, :func:`band_scales`); size.py reads depth and length off the twin's response
table (offline/response_table.py: the same scales for defects of known depth and length) with
their posterior ranges; where the length is not identified the range says so.

Uncertainties: the noise variance s2 is the residual's, the statistical position interval where
the residual rises by s2 (Delta chi^2 = 1, one parameter), widened by the model's calibrated
factor, with the shift grid's discretisation and the model error measured on the tuning set (the
model's ``position_stat_factor`` and ``position_floor_m``, offline/calibrate.py) added in quadrature,
so that the reported sigma covers about 68 % of the errors (:func:`position_sigma`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from ..model.finder_model import FinderModel
from . import twin_runs
from .detect import bandpassed, start_positions
from .kinematics import TrainKinematics
from .measurement import Measurement

SEARCH_HALF_WIDTH_M = 0.6
"""The shift search of the first fit spans this far either side of the first stage's position (m)."""
TAU_STEP_S = 1.0e-4
"""Step of the fine shift search (s)."""
FINE_SAMPLES = 3
"""The fine search (TAU_STEP_S steps) spans this many samples either side of the best whole-sample shift."""


@dataclass
class Refinement:
    """The second stage's outcome, with its evidence: the fit's residual over the defect's position."""

    x_m: float
    x_sigma_m: float         # calibrated (position_sigma)
    x_sigma_stat_m: float    # statistical only (Delta chi^2 = 1)
    kind: str                # "cavity" or "bulge"
    scale: float             # full-band scale of the template
    band_scales: list        # per sub-band, and their standard errors
    band_sigmas: list
    noise_sigma_mps2: float
    twin_runs: int           # twin runs this stage made (the defect-free pass, if it made it, and the templates)
    x_grid_m: np.ndarray     # positions x1 + v tau of the shifts fitted (m)
    residual: np.ndarray     # the least-squares residual at each of them
    template_x_m: float | None = None   # x1: where the template fitted is (m)
    shift_s: float | None = None        # tau of the fit (s): x_m = template_x_m + v tau


def _on_times(rec, t_s: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t_s, rec.t_s, rec.acc_mps2[:, j]) for j in range(rec.acc_mps2.shape[1])])


def _shifted(d: np.ndarray, fs_hz: float, tau_s: float) -> np.ndarray:
    """d(t - tau) by linear interpolation (zero outside)."""
    k = np.arange(d.shape[0]) - tau_s * fs_hz
    base = np.arange(d.shape[0])
    return np.column_stack([np.interp(k, base, d[:, j], left=0.0, right=0.0) for j in range(d.shape[1])])


def _fit_at(y: np.ndarray, d: np.ndarray, fs_hz: float, taus: np.ndarray):
    """a(tau) and residual(tau) of y ~ a d(t - tau) at the given shifts (d interpolated)."""
    a, r = np.empty(taus.size), np.empty(taus.size)
    yy = float(np.sum(y * y))
    for i, tau in enumerate(taus):
        ds = _shifted(d, fs_hz, tau)
        dd = float(np.sum(ds * ds))
        yd = float(np.sum(y * ds))
        a[i] = yd / dd if dd > 0 else 0.0
        r[i] = yy - a[i] * yd
    return a, r


def _fit_whole_samples(y: np.ndarray, d: np.ndarray, max_lag: int):
    """a(k) and residual(k) for every whole-sample shift |k| <= max_lag at once: the
    cross-correlation by FFT, the shifted template's energy from cumulative sums."""
    n = d.shape[0]
    lags = np.arange(-max_lag, max_lag + 1)
    full = sum(signal.correlate(y[:, j], d[:, j], mode="full", method="fft") for j in range(d.shape[1]))
    yd = full[n - 1 + lags]
    c = np.concatenate([[0.0], np.cumsum(np.sum(d * d, axis=1))])
    dd = np.where(lags >= 0, c[np.clip(n - lags, 0, n)], c[n] - c[np.clip(-lags, 0, n)])
    a = np.where(dd > 0, yd / np.where(dd > 0, dd, 1.0), 0.0)
    return lags, a, float(np.sum(y * y)) - a * yd


def fit_shift_scale(y: np.ndarray, d: np.ndarray, fs_hz: float, half_width_s: float):
    """Least squares of y ~ a d(t - tau) over tau in [-w, w]: (taus, a(tau), residual(tau)).

    Every whole-sample shift first (one FFT cross-correlation), then ``TAU_STEP_S`` steps within
    ``FINE_SAMPLES`` samples of the best one (d linearly interpolated); returned on the union
    of both grids, sorted. The same minimum as a scan of the whole window in TAU_STEP_S steps
    (tests/test_inspect.py), at a few per cent of its cost."""
    max_lag = int(np.floor(half_width_s * fs_hz + 1e-9))
    lags, a_k, r_k = _fit_whole_samples(y, d, max_lag)
    best = lags[int(np.argmin(r_k))] / fs_hz
    fine = np.arange(best - FINE_SAMPLES / fs_hz, best + FINE_SAMPLES / fs_hz + 1e-12, TAU_STEP_S)
    fine = fine[np.abs(fine) <= half_width_s + 1e-12]
    a_f, r_f = _fit_at(y, d, fs_hz, fine)
    coarse = lags / fs_hz
    keep = (coarse < fine[0] - 1e-12) | (coarse > fine[-1] + 1e-12)
    taus = np.concatenate([coarse[keep], fine])
    order = np.argsort(taus, kind="stable")
    return taus[order], np.concatenate([a_k[keep], a_f])[order], np.concatenate([r_k[keep], r_f])[order]


def fit_shift_scale_scan(y: np.ndarray, d: np.ndarray, fs_hz: float, half_width_s: float):
    """The same fit by a scan of the whole window in TAU_STEP_S steps (the reference of the test)."""
    taus = np.arange(-half_width_s, half_width_s + 1e-12, TAU_STEP_S)
    return (taus, *_fit_at(y, d, fs_hz, taus))


def band_scales(y: np.ndarray, d: np.ndarray, fs_hz: float, half_width_s: float, sub_bands_hz: tuple,
                tau_s: float | None = None):
    """The scale a_k of y ~ a_k d(t - tau) in each sub-band of ``sub_bands_hz`` at the shift tau
    of the full-band fit (or ``tau_s``), and its standard error: (a, sigma_a, tau). The noise
    level is the sub-band residual's, brought back to the white level by fs / (2 B_k) (the node
    noise is white; a band of width B_k keeps 2 B_k / fs of its variance)."""
    if tau_s is None:
        taus, _, r = fit_shift_scale(y, d, fs_hz, half_width_s)
        tau_s = float(taus[int(np.argmin(r))])
    ds = _shifted(d, fs_hz, tau_s)
    a, sig = [], []
    for lo, hi in sub_bands_hz:
        sos = signal.butter(4, [lo, min(hi, 0.45 * fs_hz)], btype="bandpass", fs=fs_hz, output="sos")
        yk, dk = signal.sosfiltfilt(sos, y, axis=0), signal.sosfiltfilt(sos, ds, axis=0)
        dd = max(float(np.sum(dk * dk)), 1e-30)
        ak = float(np.sum(yk * dk)) / dd
        s2 = float(np.sum((yk - ak * dk) ** 2)) / max(yk.size - 1, 1) * fs_hz / (2.0 * (min(hi, 0.45 * fs_hz) - lo))
        a.append(ak)
        sig.append(float(np.sqrt(s2 / dd)))
    return np.array(a), np.array(sig), tau_s


def position_sigma(stat_m: float, speed_mps: float, factor: float, floor_m: float) -> float:
    """The calibrated position sigma (m), sqrt((k s)^2 + q^2 + f^2): s the statistical interval
    (Delta chi^2 = 1, which takes the band-passed noise as white; it is not), q = v TAU_STEP_S /
    sqrt(12) the shift grid's discretisation, f the model error; k = ``factor``, f = ``floor_m``."""
    return float(np.sqrt((factor * stat_m) ** 2 + (speed_mps * TAU_STEP_S) ** 2 / 12.0 + floor_m ** 2))


def _interval(taus, r, s2, i_best):
    """Half-width of the tau interval where r <= r_min + s2 (Delta chi^2 = 1)."""
    ok = r <= r[i_best] + s2
    lo, hi = i_best, i_best
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < taus.size - 1 and ok[hi + 1]:
        hi += 1
    return max(0.5 * (taus[hi] - taus[lo]), 0.5 * TAU_STEP_S)


def _scenario(base, train: TrainKinematics, t_end_s: float, stations, rate, rssi):
    """The twin's run of ``base``'s train with ``train``'s speed, speed change and start, at least
    until t_end_s."""
    return twin_runs.variant(base, speed_kmh=train.speed_mps * 3.6, rssi=rssi, random_profile=None,
                             stations=stations, sample_rate_Hz=rate, start_m=train.x0_m,
                             duration_s=twin_runs.duration_to_cover(base, train, t_end_s),
                             acceleration_mps2=train.acceleration_mps2)


def _pass_run(meas: Measurement, base: dict, train: TrainKinematics, rssi: list, run) -> np.ndarray:
    """The twin's pass of ``train`` with the RSSIs ``rssi`` (m/s^2) at the measurement's stations and
    times."""
    return _on_times(run(_scenario(base, train, float(meas.t_s[-1]), meas.stations,
                                   twin_runs.twin_rate_hz(meas.sample_rate_hz), rssi)), meas.t_s)


def template_rssi(model: FinderModel, kind: str, x_m: float) -> dict:
    """The model's template defect of ``kind`` ("cavity" or "bulge") centred at ``x_m`` (m)."""
    amp = model.template_depth_m if kind == "bulge" else -model.template_depth_m
    return {"position_m": x_m, "length_m": model.template_length_m, "amplitude_m": amp}


def smooth_response(meas: Measurement, base: dict, train: TrainKinematics, run=twin_runs.run_accel) -> np.ndarray:
    """The twin's defect-free pass (m/s^2) of ``train`` at the measurement's stations and times:
    what the train does to a smooth rail (its sleeper passing included), taken off before both
    stages."""
    return _pass_run(meas, base, train, [], run)


def fitted_response(meas: Measurement, base: dict, train: TrainKinematics, model: FinderModel, fitted: Refinement,
                    smooth: np.ndarray, run=twin_runs.run_accel) -> np.ndarray:
    """The deck's response (m/s^2, the measurement's samples) to the template defect of ``fitted``'s
    kind at its position, scaled by its fitted scale, in the full band: what the fit took the
    measurement to hold, a D(t - tau), with D the twin's run with the template where the fit had
    it (``fitted.template_x_m``: the run the fit made, which ``run`` hands out again where it keeps
    its runs, finder.once_per_scenario) less the defect-free one."""
    excess = _pass_run(meas, base, train, [template_rssi(model, fitted.kind, fitted.template_x_m)], run) - smooth
    return fitted.scale * _shifted(excess, meas.sample_rate_hz, fitted.shift_s)


def defect_response(meas: Measurement, base: dict, train: TrainKinematics, model: FinderModel, rssi: dict,
                    smooth: np.ndarray, run=twin_runs.run_accel) -> np.ndarray:
    """bp(R - S): what the RSSI ``rssi`` ({position_m, length_m, amplitude_m}) adds to the twin's
    pass of ``train`` (the measurement's stations and samples, the model's band), ``smooth`` the
    defect-free pass S (:func:`smooth_response`)."""
    return bandpassed(_pass_run(meas, base, train, [rssi], run) - smooth, meas.sample_rate_hz, model.band_hz)


MAX_STARTS = 3
"""The second stage starts from at most this many of the first stage's comb peaks
(detect.start_positions) and keeps the fit that leaves the least residual (refine_from_peaks)."""


def refine_from_peaks(meas: Measurement, det, base: dict, train: TrainKinematics, model: FinderModel,
                      run=twin_runs.run_accel, smooth: np.ndarray | None = None) -> Refinement:
    """:func:`refine` from each of the first stage's start positions (detect.start_positions, more
    than SEARCH_HALF_WIDTH_M apart: each fit covers its own stretch) and the one whose fit leaves
    the least residual; its twin_runs count them all. With one start this is :func:`refine` from
    the comb's peak."""
    if smooth is None:
        smooth = smooth_response(meas, base, train, run)
    fits = [refine(meas, x, base, train, model, run=run, smooth=smooth)
            for x in start_positions(det, SEARCH_HALF_WIDTH_M, MAX_STARTS)]
    best = min(fits, key=lambda f: float(np.min(f.residual)))
    best.twin_runs = sum(f.twin_runs for f in fits)
    return best


def refine(meas: Measurement, x1_m: float, base: dict, train: TrainKinematics, model: FinderModel,
           run=twin_runs.run_accel, smooth: np.ndarray | None = None, kind: str | None = None,
           half_width_m: float = SEARCH_HALF_WIDTH_M) -> Refinement:
    """The second stage for a measurement of a pass of ``base``'s train (``train``: its speed and
    where its axles are) with a first-stage position x1_m. ``run(scenario) -> AccelRecord`` runs
    the twin (in this process by default); ``smooth``: :func:`smooth_response` if already made;
    ``kind``: "cavity" or "bulge" to fit that kind's template only (fusion.py: every pass of a
    fused set measured against the set's kind), None to let the fit's sign decide; ``half_width_m``:
    how far from x1_m the defect is sought (m)."""
    fs = meas.sample_rate_hz
    v = train.strike_speed_mps(x1_m)
    L = float(base["bridge"]["length_m"])
    template_l = model.template_length_m
    x1 = float(np.clip(x1_m, template_l, L - template_l))
    runs = 0
    if smooth is None:
        smooth = smooth_response(meas, base, train, run)
        runs = 1
    y = bandpassed(meas.acc_mps2 - smooth, fs, model.band_hz)

    def template(x, kind_tried):
        """bp(R - S) of the twin with the template defect of ``kind_tried`` at x."""
        return defect_response(meas, base, train, model, template_rssi(model, kind_tried, x), smooth, run)

    kind_fitted = "bulge" if kind == "bulge" else "cavity"
    d = template(x1, kind_fitted)
    runs += 1
    taus, a, r = fit_shift_scale(y, d, fs, half_width_m / v)
    i = int(np.argmin(r))
    if a[i] < 0.0 and kind is None:
        # a bulge: its deck response per mm is larger than a cavity's (6.6 x at 1 mm, 60 mm,
        # 140 km/h on the twin), so the scale is measured against a bulge template
        x1 = float(np.clip(x1 + v * taus[i], template_l, L - template_l))
        kind_fitted = "bulge"
        d = template(x1, kind_fitted)
        runs += 1
        taus, a, r = fit_shift_scale(y, d, fs, min(0.1, half_width_m) / v)
        i = int(np.argmin(r))
    s2 = float(r[i]) / max(y.size - 2, 1)
    x_stat = float(v * _interval(taus, r, s2, i))
    a_k, sig_k, _ = band_scales(y, d, fs, 0.0, model.sub_bands_hz, tau_s=float(taus[i]))
    return Refinement(
        x_m=float(x1 + v * taus[i]),
        x_sigma_m=position_sigma(x_stat, v, model.position_stat_factor, model.position_floor_m),
        x_sigma_stat_m=x_stat, kind=kind_fitted, scale=float(a[i]),
        band_scales=[float(b) for b in a_k], band_sigmas=[float(b) for b in sig_k],
        noise_sigma_mps2=float(np.sqrt(s2)), twin_runs=runs,
        x_grid_m=x1 + v * taus, residual=r, template_x_m=x1, shift_s=float(taus[i]))
