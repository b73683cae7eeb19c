"""The train's kinematics from the deck accelerations: its speed, a constant speed change, and where
its axles are at t = 0 of the record, with no axle counter on the track.

Every wheel rolls over the sleepers one after the other, and the deck rings with each: the
deck's response above its first modes (``HIGH_BAND_HZ``) is fixed by where every wheel is over
the sleepers, which the twin reproduces for a train at a given speed and start (it has the
same sleepers; the long-wave profile it does not know and a bridge a few per cent off change this
part little). So the measurement m(t) is fitted by the twin's defect-free pass r of the train at a
reference speed v_ref from x_ref, read at the time its train reaches where the measured one is:

    m(t) ~ r((x0 + v t + a t^2 / 2 - x_ref) / v_ref)

over the speed v, the acceleration a and the start x0 (``_warp_search``: for each (v, a) the
record is warped and its correlation with the measurement taken at every lag at once by FFT; the
lag gives x0). The fitted speed is sharp to a few hundredths of a per cent, the start to
centimetres, but the sleeper ringing repeats every sleeper spacing and the forced response below
the high band (``LOW_BAND_HZ``: the train's weight going over the span) nearly repeats every
bogie spacing, so the lag is where the two bands' correlations together peak. A second twin run at the fitted speed
refines both (the reference's own speed then differs from the train's by less than the search's
step). This is model updating by output error on the train's kinematic parameters (the
approach of the finder's second stage), the twin used as the matched filter; Lorenzen et al.
(2022, Sensors 22, 8963) find axles from deck accelerations with a learned detector instead.

Without a speed to start from, the first search is a ladder of references (ladder_speeds_mps):
rungs whose +-6 % searches abut, about the speed the time the deck rings while the train crosses
gives (envelope_speed_mps: the span and the train's length over that time), from 0.85 to 1.6
times it (an RSSI's strikes shorten the ringing), and the best fit of all rungs is kept. The
sleeper-passing line of the deck's spectrum is no surer: the deck's modes, which do not move with
the speed, are the strongest lines at every speed.

Only starts with which the record holds the whole pass are considered (whole_pass_starts): a
short train's forced response nearly repeats one bogie spacing later, and at a heavy deck and
high noise that start can fit as well as the true one.

The fit's score is the two bands' correlations at the fit in units of their noise-alone spread
(_match_score); below ``MIN_SCORE`` there is no train in the record that the twin recognises (a
record without a pass, the wrong train or bridge), and the estimate is refused.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import fft, ndimage, signal

from ttbi_common.scenario import ScenarioError
from ttbi_bridge.track_bridge_scenario import parse_track
from ttbi_vehicle.vehicle_scenario import parse_vehicle

from . import twin_runs
from .measurement import Measurement

HIGH_BAND_HZ = (30.0, 450.0)
"""The sleeper ringing's band (Hz; the upper edge at most 0.45 fs; its lower edge is moved below
the sleeper-passing frequency where that is lower, by ``FUNDAMENTAL_MARGIN``: without the
fundamental the ringing repeats every half spacing)."""
FUNDAMENTAL_MARGIN = 0.7
LOW_BAND_HZ = (0.5, 30.0)
"""The forced response's band (Hz): the train's weight crossing the span; its upper edge moves up
to LOW_BAND_GAP below the lowest sleeper band where that is higher (low_band_hz)."""
LOW_BAND_GAP = 0.9
MIN_SCORE = 6.0
"""The least score of a pass (_match_score): records of noise alone reached at most 4.6 (32 records
of the one-car pass's length and stations, the speed given or not)."""
COARSE_HALF_WIDTH = 0.06
"""The first search spans the starting speed +-6 % (the speed given, 1-2 % off)."""
LADDER_HALF_WIDTH = 0.06
LADDER_ENVELOPE_RANGE = (0.85, 1.6)
"""With no speed given: rungs of references whose +-6 % searches abut, over the speeds whose
ringing envelope (envelope_speed_mps) would be 0.85 to 1.6 times theirs. One reference warped
over +-14 % chose speeds near its own (its sleeper bands, that wide, take in the deck's modes,
which do not move with the speed); an RSSI's strikes raise the envelope's speed up to 1.56
times the train's (44 twin passes: 0.90-1.08 of it on 16 defect-free ones, 0.98-1.56 with an RSSI
of 0.2-1.4 mm)."""
ENVELOPE_BAND_HZ = (30.0, 450.0)
ENVELOPE_SMOOTH_S = 0.05
ENVELOPE_LEVEL = 0.2
ENVELOPE_MEDIAN_S = 0.4
ENVELOPE_BIAS = 1.035
"""The envelope's speed was 0.86-1.09 of the train's on 48 twin passes (one and three cars on the
calibrated deck, one car on the light deck, 60-200 km/h, 0.005-0.05 m/s^2 noise, 3-7 stations):
the deck rings a little before the first axle enters and after the last leaves. Times 1.035,
it is centred on the defect-free passes (LADDER_ENVELOPE_RANGE holds the rest)."""
LADDER_RECENTRED = True
"""With no speed given, the ladder's best fit is searched once more about its own speed at
mid-pass (a reference run there, +-COARSE_HALF_WIDTH, speed changes too), and that search's best
kept where it fits better: a rung's reference warped 5 % to reach the train fits it worse than
one at its speed (three cars accelerating at +0.5 m/s^2 from 169.7 km/h, between rungs at 160.9
and 181.4 km/h: the better rung's fit, braking at -1.0 m/s^2 from 177.6 km/h and 1.0 m behind,
scored 23.6; searched again about its 174.1 km/h at mid-pass, -0.50 m/s^2 from 171.5 km/h and
0.08 m behind, 27.5; tests/test_kinematics.py)."""
COARSE_STEP = 0.001
FINE_HALF_WIDTH = 0.006
FINE_STEP = 0.0001
"""Relative speed steps of the searches, and the fine search's half-width."""
ACCELERATIONS_MPS2 = (-1.0, 1.0)
"""The speed changes considered (m/s^2, from braking to accelerating)."""
RIDGE_ACCELERATION_STEP_MPS2 = 0.05
RIDGE_HALF_WIDTH = 0.002
RIDGE_STEP = 0.0002
"""The search along the ridge of equal speed at mid-pass (ridge_pairs): accelerations in these
steps, each with speeds +-RIDGE_HALF_WIDTH about the ridge in relative steps of RIDGE_STEP."""
COARSE_ACCELERATION_STEP_MPS2 = 0.5
COARSE_ACCELERATION_SPEED_STEP = 0.002
"""Where speed changes are fitted, the first search spans them too, in these steps (m/s^2), with
speeds in these relative steps. A constant-speed first search of a train braking at 0.5 m/s^2
fits the speed of one part of the record, up to 2 % off its speed at mid-pass (three cars, 2.65
s), where the search along the ridge of equal speed at mid-pass then does not look: it took +0.27
m/s^2 for -0.5 and placed the axles 0.45 m off."""
ACCELERATION_MIN_GAIN = 0.5
"""A speed change is kept only where it raises the fit's score (_match_score) by at least this
much over the constant speed's: along the ridge, and over the best constant-speed start of the
first search refined at constant speed (a one-car train at constant speed, fitted with +0.5 m/s^2
from the first search's best start, scored 16.5, its start 0.12 m off; refined at constant speed
from its best constant-speed start, 16.5 too, 0.07 m off); else the speed is taken as constant."""
FINE_ACCELERATION_STEP_MPS2 = 0.01
FINE_RIDGE_HALF_WIDTH = 0.0005
"""The last search: accelerations +-RIDGE_ACCELERATION_STEP_MPS2 about the ridge's best in these
steps, speeds +-FINE_RIDGE_HALF_WIDTH about the ridge in steps of FINE_STEP."""
REFERENCE_LEAD_M = 10.0
"""The twin's reference pass starts this far before the measured one is thought to (m)."""
REFERENCE_SPEED_STEP = 0.002
REFERENCE_START_STEP_M = 1.0
REFERENCE_END_STEP_M = 5.0
"""A reference pass is run at the speed asked for rounded to relative steps of
REFERENCE_SPEED_STEP (its searches warp it to the speeds they try, as they warp it up to
COARSE_HALF_WIDTH away), from its start rounded down to a whole REFERENCE_START_STEP_M, to its end
rounded up to REFERENCE_END_STEP_M: the fits of one pass that ask for nearly the same reference
(the refits of finder.py at the RSSI's strikes' speed, the fits of one pass told different speeds)
then ask for the same twin run, which is made once (finder.once_per_scenario)."""


@dataclass
class TrainKinematics:
    """Where the train is: its leading axle at x0 + v t + a t^2 / 2 (m, x = 0 at the bridge start,
    t from the record's first sample), every axle ``axle_offsets_m`` behind it."""

    speed_mps: float
    x0_m: float
    axle_offsets_m: np.ndarray
    acceleration_mps2: float = 0.0
    estimated: bool = False
    speed_sigma_mps: float | None = None
    x0_sigma_m: float | None = None
    acceleration_sigma_mps2: float | None = None
    score: float | None = None
    twin_runs: int = 0
    note: str = ""
    prior: dict = field(default_factory=dict)
    runner_up: dict = field(default_factory=dict)
    """With no speed told: the best of the first search's fits at another speed (runner_up_fit):
    its speed at mid-pass (km/h) and its score beside the best fit's, all of the first search."""

    @property
    def axle_x0_m(self) -> np.ndarray:
        """Every axle's position at t = 0 (m)."""
        return self.x0_m + self.axle_offsets_m

    def axle_times_s(self, x_m) -> np.ndarray:
        """The time (s) each axle reaches each position ``x_m``: (positions x axles); NaN where it
        never does (a braking train that stops first)."""
        x = np.asarray(x_m, dtype=float)[:, None] - self.axle_x0_m[None, :]
        v, a = self.speed_mps, self.acceleration_mps2
        if abs(a) < 1e-12:
            return x / v
        disc = v * v + 2.0 * a * x
        with np.errstate(invalid="ignore"):
            return np.where(disc >= 0.0, (np.sqrt(np.maximum(disc, 0.0)) - v) / a, np.nan)

    def speed_at(self, t_s) -> np.ndarray:
        """The speed (m/s) at times ``t_s``."""
        return self.speed_mps + self.acceleration_mps2 * np.asarray(t_s, dtype=float)

    def strike_speed_mps(self, x_m: float) -> float:
        """The mean speed (m/s) the axles pass ``x_m`` with (at constant speed: the speed)."""
        if self.acceleration_mps2 == 0.0:
            return self.speed_mps
        return float(np.nanmean(self.speed_at(self.axle_times_s([x_m])[0])))

    def to_json(self) -> dict:
        out = {"estimated": self.estimated, "speed_kmh": round(self.speed_mps * 3.6, 4),
               "speed_sigma_kmh": None if self.speed_sigma_mps is None else round(self.speed_sigma_mps * 3.6, 4),
               "acceleration_mps2": round(self.acceleration_mps2, 4),
               "acceleration_sigma_mps2": (None if self.acceleration_sigma_mps2 is None
                                           else round(self.acceleration_sigma_mps2, 4)),
               "leading_axle_x0_m": round(self.x0_m, 4),
               "leading_axle_sigma_m": None if self.x0_sigma_m is None else round(self.x0_sigma_m, 4),
               "axles": int(self.axle_offsets_m.size), "score": None if self.score is None else round(self.score, 3),
               "twin_runs": self.twin_runs}
        if self.prior:
            out["prior"] = self.prior
        if self.runner_up:
            out["runner_up"] = self.runner_up
        if self.note:
            out["note"] = self.note
        return out


def sleeper_spacing_m(scenario: dict) -> float:
    """The scenario's sleeper spacing (m), as its track is parsed (ttbi_bridge: default 0.6 m)."""
    return float(parse_track(scenario).sleeper_spacing_m)


def scenario_kinematics(scenario: dict, speed_mps: float | None = None) -> TrainKinematics:
    """The kinematics a scenario states (its train at its speed from its start: given, not
    estimated); ``speed_mps`` overrides the speed."""
    p = parse_vehicle(scenario)
    return TrainKinematics(float(p.speed_mps if speed_mps is None else speed_mps), float(p.leading_wheel_start_m),
                           np.asarray(p.wheel_offsets_m(), dtype=float))


def layout_kinematics(speed_mps: float, axle_x0_m) -> TrainKinematics:
    """The kinematics of a speed and axle positions at t = 0 given on the command line."""
    axles = np.sort(np.asarray(axle_x0_m, dtype=float))[::-1]
    return TrainKinematics(float(speed_mps), float(axles[0]), axles - axles[0])


SLEEPER_HARMONICS = 4
"""The sleeper-passing harmonics whose bands make the high band."""
SLEEPER_BAND_MARGIN = 0.08
"""Each harmonic's band spans its frequency over the search's speeds, widened by this fraction."""


def sleeper_bands_hz(v_mps: float, half_width: float, sleeper_m: float, fs: float) -> list:
    """The bands (Hz) of the sleeper-passing harmonics h v / spacing for speeds v_mps (1 +-
    half_width), each widened by SLEEPER_BAND_MARGIN, below 0.45 fs: where the sleeper ringing
    is, and an impact's broadband ringing mostly is not."""
    out = []
    for h in range(1, SLEEPER_HARMONICS + 1):
        lo = h * v_mps * (1.0 - half_width) / sleeper_m * (1.0 - SLEEPER_BAND_MARGIN)
        hi = h * v_mps * (1.0 + half_width) / sleeper_m * (1.0 + SLEEPER_BAND_MARGIN)
        if hi < 0.45 * fs and lo > LOW_BAND_HZ[1] * 0.5:
            out.append((lo, hi))
    return out


def low_band_hz(high_bands: list, fs: float) -> tuple:
    """The forced response's band (Hz) with these sleeper bands: LOW_BAND_HZ, its upper edge raised
    to LOW_BAND_GAP times the lowest sleeper band's lower edge where that is higher (at high speed
    the forced response up to the sleeper fundamental tells which sleeper the axles are at, which
    the sleeper ringing, repeating every spacing, does not), at most 0.45 fs."""
    top = LOW_BAND_HZ[1]
    if high_bands:
        top = max(top, LOW_BAND_GAP * min(lo for lo, _ in high_bands))
    return (LOW_BAND_HZ[0], min(top, 0.45 * fs))


def _bands(y: np.ndarray, fs: float, bands: list) -> np.ndarray:
    """The sum of ``y`` band-passed in each of ``bands``."""
    return sum(_band(y, fs, b) for b in bands)


def _band(y: np.ndarray, fs: float, band: tuple) -> np.ndarray:
    sos = signal.butter(4, [band[0], min(band[1], 0.45 * fs)], btype="bandpass", fs=fs, output="sos")
    return signal.sosfiltfilt(sos, y, axis=0)


def envelope_speed_mps(meas: Measurement, span_m: float, train_length_m: float) -> float:
    """A first speed (m/s) with no speed given: the train's length plus the span over the time the
    deck rings, times ENVELOPE_BIAS. The ringing (ENVELOPE_BAND_HZ, summed over stations, smoothed
    over ENVELOPE_SMOOTH_S) counts from where it first rises ENVELOPE_LEVEL of the way from its
    floor (5th percentile) to its top (the largest of its running median over ENVELOPE_MEDIAN_S: an
    RSSI's strikes, far above the sleeper ringing and shorter than that, would otherwise set it and
    shorten the time) to where it last does."""
    fs = meas.sample_rate_hz
    y = _band(meas.acc_mps2, fs, ENVELOPE_BAND_HZ)
    width = max(1, int(round(ENVELOPE_SMOOTH_S * fs)))
    energy = np.convolve(np.sum(y * y, axis=1), np.ones(width) / width, mode="same")
    floor = float(np.percentile(energy, 5))
    top = float(ndimage.median_filter(energy, size=max(1, int(round(ENVELOPE_MEDIAN_S * fs))), mode="nearest").max())
    on = np.nonzero(energy > floor + ENVELOPE_LEVEL * (top - floor))[0]
    ringing_s = (on[-1] - on[0]) / fs if on.size > 1 else 0.0
    if ringing_s <= 0.0:
        raise ScenarioError("bag", "deck accelerations", "a record of a train's pass (the deck does not ring)")
    return float(ENVELOPE_BIAS * (span_m + train_length_m) / ringing_s)


def high_band_hz(speed_mps: float, sleeper_m: float) -> tuple:
    """The high band for a train at ``speed_mps``: HIGH_BAND_HZ, its lower edge at most
    FUNDAMENTAL_MARGIN times the sleeper-passing frequency."""
    return (min(HIGH_BAND_HZ[0], FUNDAMENTAL_MARGIN * speed_mps / sleeper_m), HIGH_BAND_HZ[1])


def reference_extent(v_mps: float, x_start_m: float, x_end_m: float) -> tuple[float, float, float]:
    """The reference pass run for one asked for at v_mps from x_start_m to x_end_m (m/s, m, m):
    (speed, start, end) rounded as REFERENCE_SPEED_STEP says; it holds the one asked for."""
    step = math.log1p(REFERENCE_SPEED_STEP)
    v_run = math.exp(round(math.log(v_mps) / step) * step)
    x_run = math.floor(x_start_m / REFERENCE_START_STEP_M) * REFERENCE_START_STEP_M
    x_end_run = math.ceil(x_end_m / REFERENCE_END_STEP_M) * REFERENCE_END_STEP_M
    return v_run, x_run, max(x_end_run, x_end_m)


def _reference(base: dict, meas: Measurement, v_ref: float, x_ref: float, x_end: float, run, high_band: list,
               low_band: tuple):
    """The twin's defect-free pass of the train at about v_ref from about x_ref until its leading
    axle is at least at x_end (m; reference_extent): (t_s, acc band-passed in both bands), the
    speed and the start it was run with."""
    fs = meas.sample_rate_hz
    v_run, x_run, x_end_run = reference_extent(v_ref, x_ref, x_end)
    sc = twin_runs.variant(base, speed_kmh=v_run * 3.6, rssi=[], random_profile=None, stations=meas.stations,
                           sample_rate_Hz=twin_runs.twin_rate_hz(fs), start_m=x_run,
                           duration_s=(x_end_run - x_run) / v_run)
    rec = run(sc)
    return (rec.t_s, _bands(rec.acc_mps2, fs, high_band), _band(rec.acc_mps2, fs, low_band)), v_run, x_run


def _warp_search(t_s, m_high, m_low, ref, v_ref, x_ref, x_centre, pairs, whole_pass, dropped=None):
    """For every (v, a) of ``pairs``: the measured record against the reference warped to the
    train's position, correlated at every lag (FFT) in both bands; the lag is where their sum peaks
    (the sleeper ringing repeats every sleeper spacing, the weight's response along the train's
    bogies: where both agree is the one start), among the lags whose start lets the record hold the
    whole pass (``whole_pass(v, a) -> (x0_min, x0_max)``, m). ``dropped``: per band (high, low), 1
    on the samples left out of the fit (their measurement set to zero) or None; each lag's
    correlation is then normalised by the warped reference's energy on the samples kept at that
    lag (normalised by its whole energy, a lag that puts the reference's strong part on the
    left-out samples would be favoured; on the passes measured the two chose the same fits).
    The measurement's spectra are taken once (_Correlator), each pair's warped reference's once.
    Returns (that sum per pair; of the best pair: the speed v0 at t = 0, a, x0 (m) and the
    correlations of the low and the high band there; _start_at_lag)."""
    t_ref, r_high, r_low = ref
    dropped = dropped or (None, None)
    tt = t_s - t_s[0]
    n = tt.size
    fs = 1.0 / float(np.median(np.diff(t_s)))
    tau = np.arange(-n + 1, n) / fs
    bands = (_Correlator(m_high, r_high, dropped[0]), _Correlator(m_low, r_low, dropped[1]))
    corr = np.full(len(pairs), -np.inf)
    best = None
    for k, (v, a) in enumerate(pairs):
        s = (x_centre - x_ref + v * tt + 0.5 * a * tt * tt) / v_ref
        c_high, c_low = (band.normalised_correlation(s, t_ref) for band in bands)
        both = c_high + c_low
        x0_min, x0_max = whole_pass(v, a)
        x0_lags = _start_at_lag(x_centre, v, a, tau)[0]
        both = np.where((x0_lags >= x0_min) & (x0_lags <= x0_max), both, -np.inf)
        i = int(np.argmax(both))
        if not np.isfinite(both[i]):
            continue
        corr[k] = both[i]
        if best is None or corr[k] > best[0]:
            best = (corr[k], v, a, i, both, c_low[i], c_high[i])
    if best is None:
        return corr, None, None, None, 0.0, 0.0
    _, v, a, i, both = best[:5]
    inside = 0 < i < both.size - 1 and np.all(np.isfinite(both[i - 1:i + 2]))
    lag_s = tau[i] + ((_parabola(both[i - 1:i + 2]) / fs) if inside else 0.0)
    x0, v0 = _start_at_lag(x_centre, v, a, lag_s)
    return corr, v0, a, x0, best[5], best[6]


class _Correlator:
    """One band's measurement m (samples x stations) against warped references r: the
    correlation sum_j sum_t m_j(t + lag) r_j(t) at every lag (-n+1 .. n-1, as
    scipy.signal.correlate's "full"), over |m| |r| (|r| on the samples kept at each lag where some
    are ``dropped``), by FFT with m's spectrum (and the dropped mask's) taken once."""

    def __init__(self, m: np.ndarray, r: np.ndarray, dropped: np.ndarray | None):
        self.n = m.shape[0]
        self.size = fft.next_fast_len(2 * self.n - 1, real=True)
        self.m_spectrum = fft.rfft(m, self.size, axis=0)
        self.m_norm = float(np.sqrt(np.sum(m ** 2)))
        self.r = r
        self.dropped_spectrum = None if dropped is None else fft.rfft(dropped, self.size)

    def _full(self, spectrum: np.ndarray) -> np.ndarray:
        """The lags -n+1 .. n-1 of the circular correlation with this spectrum."""
        c = fft.irfft(spectrum, self.size)
        return np.concatenate([c[self.size - self.n + 1:], c[:self.n]])

    def normalised_correlation(self, s: np.ndarray, t_ref: np.ndarray) -> np.ndarray:
        """The correlation with the reference read at its times ``s`` (zero outside it)."""
        warped = np.column_stack([np.interp(s, t_ref, self.r[:, j], left=0.0, right=0.0)
                                  for j in range(self.r.shape[1])])
        w_spectrum = fft.rfft(warped, self.size, axis=0)
        c = self._full(np.sum(self.m_spectrum * np.conj(w_spectrum), axis=1))
        energy = np.full(2 * self.n - 1, np.sum(warped ** 2))
        if self.dropped_spectrum is not None:
            energy = energy - self._full(self.dropped_spectrum * np.conj(fft.rfft(np.sum(warped ** 2, axis=1),
                                                                                    self.size)))
        return c / (self.m_norm * np.sqrt(np.maximum(energy, 0.0)) + 1e-30)


def _start_at_lag(x_centre: float, v: float, a: float, lag_s):
    """(x0, v0) of the measured train at t = 0 when it matches the warped reference at a lag of
    ``lag_s`` (s): m(t) ~ r(s(t - lag)), the reference's train at s(t) where a train from x_centre
    at v with a is at t, so the measured train is at x_centre + v (t - lag) + a (t - lag)^2 / 2,
    which at t = 0 is x_centre - v lag + a lag^2 / 2 (m), moving at v - a lag (m/s)."""
    lag = np.asarray(lag_s, dtype=float)
    return x_centre - v * lag + 0.5 * a * lag * lag, v - a * lag


def speed_grid(v_mps: float, half_width: float, step: float) -> np.ndarray:
    """Speeds v_mps (1 + k step) for |k step| <= half_width (m/s)."""
    return v_mps * (1.0 + np.arange(-half_width, half_width + 1e-12, step))


def constant_speed_pairs(v_mps: float, half_width: float, step: float, acceleration_mps2: float = 0.0) -> np.ndarray:
    """(v, a) pairs over speed_grid, a held (default 0: constant speed)."""
    return np.array([(v, float(acceleration_mps2)) for v in speed_grid(v_mps, half_width, step)])


def ridge_pairs(v_mps: float, a_centre: float, t_mid_s: float, accelerations, half_width: float,
                step: float) -> np.ndarray:
    """(v0, a) pairs along the ridge a constant-speed fit leaves: a train that fits at v_mps with
    acceleration a_centre at t = 0 of the record has about the same speed at t_mid_s (where the
    record's information is centred) with any other acceleration a, so v0 = v_mps + (a_centre - a)
    t_mid_s, each with speeds (1 +- half_width) about it."""
    out = []
    for a in accelerations:
        v0 = v_mps + (a_centre - a) * t_mid_s
        out.extend((v, float(a)) for v in speed_grid(v0, half_width, step))
    return np.array(out)


def _match_score(peaks: tuple, meas: Measurement, bands: tuple) -> float:
    """How surely the record holds the twin's train: each band's correlation at the fit times the
    square root of the number of independent samples it has (2 B per second and station, B its
    bandwidth), which for noise alone is a standard normal variable at any one lag, and the two
    summed over sqrt(2), again standard normal for noise alone (its largest over every lag and
    speed tried stays below 5 where the starts are held to whole passes). The low band tells the train's weight going over the span, the
    sleeper bands where its wheels are; a heavy deck under a light train has little of the first."""
    fs = meas.sample_rate_hz
    samples = meas.t_s.size * meas.acc_mps2.shape[1] * 2.0 / fs
    high_bands, low_band = bands
    z_low = peaks[0] * np.sqrt(samples * (low_band[1] - low_band[0]))
    z_high = peaks[1] * np.sqrt(samples * sum(min(hi, 0.45 * fs) - lo for lo, hi in high_bands))
    return float((z_low + z_high) / np.sqrt(2.0))


def _parabola(y3) -> float:
    """The offset (-0.5..0.5) of the vertex of the parabola through three equally spaced values."""
    den = y3[0] - 2.0 * y3[1] + y3[2]
    return float(0.5 * (y3[0] - y3[2]) / den) if den != 0 else 0.0


def whole_pass_starts(span_m: float, last_offset_m: float, duration_s: float, window_m: tuple | None = None):
    """(v, a) -> the leading axle's starts (x0_min, x0_max) (m) with which a record of
    ``duration_s`` holds the whole pass of a train whose last axle is ``last_offset_m`` (< 0)
    behind its first: the first axle not yet on the span at t = 0, the last off it at the end
    (finder.check_whole_pass refuses any other). It keeps the fit from a start one bogie or car
    spacing off, where the forced response of a short train nearly repeats. ``window_m``: the starts
    held within it too (m)."""
    lo_w, hi_w = window_m if window_m is not None else (-np.inf, np.inf)

    def starts(v: float, a: float) -> tuple:
        return max(span_m - last_offset_m - (v * duration_s + 0.5 * a * duration_s ** 2), lo_w), min(0.0, hi_w)
    return starts


@dataclass
class _Prepared:
    """What a warp search needs of one reference run: the measured bands, the reference's, the
    bands themselves and the whole-pass rule."""
    m_bands: tuple
    dropped: tuple
    ref: tuple
    v_ref: float
    x_ref: float
    x_centre: float
    bands: tuple
    whole_pass: object


def _prepare(meas, base, v_ref, band_half_width, x_ref, x_centre, x_end, sleeper_m, run, keep,
             x0_window_m: tuple | None = None) -> _Prepared:
    """One reference run at about v_ref from about x_ref to x_end (_reference; lag 0: the measured train from x_centre), the measurement in the sleeper bands for
    speeds v_ref (1 +- band_half_width) and the low band, on the samples ``keep`` (high band, low
    band: the others set to zero after the band-passes)."""
    fs = meas.sample_rate_hz
    high = sleeper_bands_hz(v_ref, band_half_width, sleeper_m, fs)
    low = low_band_hz(high, fs)
    m_bands = (_bands(meas.acc_mps2, fs, high) * keep[0], _band(meas.acc_mps2, fs, low) * keep[1])
    ref, v_run, x_run = _reference(base, meas, v_ref, x_ref, x_end, run, high, low)
    geometry = scenario_kinematics(base)
    whole_pass = whole_pass_starts(float(base["bridge"]["length_m"]), float(geometry.axle_offsets_m[-1]),
                                   float(meas.t_s[-1] - meas.t_s[0]), x0_window_m)
    dropped = tuple(None if np.all(k > 0.0) else 1.0 - k[:, 0] for k in keep)
    return _Prepared(m_bands, dropped, ref, v_run, x_run, x_centre, (high, low), whole_pass)


def _search(meas, prepared: _Prepared, pairs):
    """The warp search over ``pairs`` (v, a) against a prepared reference, among the starts that
    hold the whole pass: (corr per pair, v, a, x0, (low, high) correlations, bands)."""
    corr, v, a, x0, c_low, c_high = _warp_search(meas.t_s, *prepared.m_bands, prepared.ref, prepared.v_ref,
                                                 prepared.x_ref, prepared.x_centre, pairs, prepared.whole_pass,
                                                 prepared.dropped)
    return corr, v, a, x0, (c_low, c_high), prepared.bands


def mid_pass_time_s(span_m: float, x0_m: float, axle_offsets_m, speed_mps: float, duration_s: float) -> float:
    """When the middle of the train is at midspan (s from the record's start, within it), for a
    train at constant speed: where the record's information on the speed is centred."""
    middle = x0_m + 0.5 * float(np.asarray(axle_offsets_m)[-1])
    return float(np.clip((0.5 * span_m - middle) / speed_mps, 0.0, duration_s))


def ladder_speeds_mps(envelope_mps: float, least_mps: float) -> np.ndarray:
    """The rungs' speeds (m/s) with no speed given: from envelope_mps / LADDER_ENVELOPE_RANGE[1] to
    envelope_mps / LADDER_ENVELOPE_RANGE[0], in steps of (1 + LADDER_HALF_WIDTH) / (1 -
    LADDER_HALF_WIDTH) so that their searches (+-LADDER_HALF_WIDTH) abut, but none whose search lies
    wholly below ``least_mps`` (the slowest train whose whole pass the record holds)."""
    ratio = (1.0 + LADDER_HALF_WIDTH) / (1.0 - LADDER_HALF_WIDTH)
    lo, hi = envelope_mps / LADDER_ENVELOPE_RANGE[1], envelope_mps / LADDER_ENVELOPE_RANGE[0]
    count = int(np.ceil(np.log(hi / lo) / np.log(ratio)))
    rungs = lo * (1.0 + LADDER_HALF_WIDTH) * ratio ** np.arange(count)
    kept = rungs[rungs * (1.0 + LADDER_HALF_WIDTH) >= least_mps]
    return kept if kept.size else rungs[-1:]


def _coarse_fit(v_mps, half_width, *, meas, base, x_guess, a, accelerations, a_max, sleeper_m, run, keep,
                x0_window_m):
    """The first search: one reference run at v_mps, the speeds within +-half_width of it (where
    speed changes are fitted, those too, COARSE_ACCELERATION_*): (v, a, x0, peaks, bands) of its
    best fit, v None where no start holds the whole pass, and (where speed changes are fitted) the
    same of its best fit at constant speed, else None."""
    duration = float(meas.t_s[-1] - meas.t_s[0])
    x_ref = x_guess - REFERENCE_LEAD_M
    x_end = x_guess + 1.1 * v_mps * (1.0 + half_width) * duration + REFERENCE_LEAD_M + a_max * duration ** 2
    prepared = _prepare(meas, base, v_mps, half_width, x_ref, x_guess, x_end, sleeper_m, run, keep, x0_window_m)
    if not accelerations:
        _, v, a, x0, peaks, bands = _search(meas, prepared, constant_speed_pairs(v_mps, half_width, COARSE_STEP, a))
        return v, a, x0, peaks, bands, None
    pairs = np.array([(u, float(b)) for b in _steps(ACCELERATIONS_MPS2, COARSE_ACCELERATION_STEP_MPS2)
                      for u in speed_grid(v_mps, half_width, COARSE_ACCELERATION_SPEED_STEP)])
    _, v, a, x0, peaks, bands = _search(meas, prepared, pairs)
    constant = _search(meas, prepared, pairs[np.abs(pairs[:, 1]) < 1e-9])[1:5]
    return v, a, x0, peaks, bands, (*constant, bands)


RECENTRE_M = 0.5
"""A fit that keeps the prior's speed (half_width 0) with a speed change keeps it where the
reference's train starts, the prior's start: where the start found is farther than this (m) from
it, the fit is made once more from the start found (a train braking at 0.5 m/s^2 placed 28 m off
by a first fit had its speed, so kept, 0.65 % off)."""


def estimate_kinematics(meas: Measurement, base: dict, prior: TrainKinematics | None = None,
                        run=twin_runs.run_accel, accelerations: bool = True,
                        keep: tuple | None = None, half_width: float | None = None,
                        x0_window_m: tuple | None = None, held_acceleration_mps2: float | None = None,
                        min_score: float = MIN_SCORE, speed_held_at_s: float | None = None) -> TrainKinematics:
    """:func:`fit_kinematics`, made once more from the start found where a fit that keeps the
    prior's speed with a speed change found it far from the prior's (RECENTRE_M)."""
    options = dict(run=run, accelerations=accelerations, keep=keep, half_width=half_width, x0_window_m=x0_window_m,
                   held_acceleration_mps2=held_acceleration_mps2, min_score=min_score, speed_held_at_s=speed_held_at_s)
    train = fit_kinematics(meas, base, prior, **options)
    if half_width == 0.0 and prior is not None and train.acceleration_mps2 != 0.0 and \
            abs(train.x0_m - min(prior.x0_m, 0.0)) > RECENTRE_M:
        again = fit_kinematics(meas, base, dataclasses.replace(prior, x0_m=train.x0_m), **options)
        again.twin_runs += train.twin_runs
        return again
    return train


def fit_kinematics(meas: Measurement, base: dict, prior: TrainKinematics | None = None,
                   run=twin_runs.run_accel, accelerations: bool = True,
                   keep: tuple | None = None, half_width: float | None = None,
                   x0_window_m: tuple | None = None, held_acceleration_mps2: float | None = None,
                   min_score: float = MIN_SCORE, speed_held_at_s: float | None = None) -> TrainKinematics:
    """The train's speed, speed change and axle positions from the deck accelerations (module
    doc). ``base``: the scenario of the train, track and bridge (its sleeper spacing, the twin's
    model); ``prior``: a speed and start to start the search from (the scenario's or the command
    line; None: from the deck's ringing envelope). ``accelerations``: a constant speed change is
    fitted too (within ACCELERATIONS_MPS2; False: the speed is taken as constant). ``keep``: the
    samples to fit, (high band, low band) (default all; finder.py leaves out an RSSI's strikes and
    the deck's ringing after them, which the twin's defect-free pass does not have);
    ``half_width``: the searches' relative half-width about the prior's speed (default
    COARSE_HALF_WIDTH, then FINE_HALF_WIDTH; 0: the prior's speed at mid-pass is kept and only the
    start and the speed change are fitted); ``x0_window_m``: the leading axle's start at t = 0 held
    within it (m; default anywhere the record holds the whole pass); ``held_acceleration_mps2``:
    the speed change held at this value (m/s^2), not fitted; ``min_score``: the least score of a
    recognised pass (a refit of a pass already recognised: 0); ``speed_held_at_s``: with
    half_width 0, the time (s from the record's start) at which the prior's speed is kept as the
    speed change is fitted (default mid-pass; finder.py: when the RSSI's strikes come). ScenarioError
    when no pass is recognised."""
    keep = tuple((np.ones(meas.t_s.size) if k is None else np.asarray(k, dtype=float))[:, None]
                 for k in (keep or (None, None)))
    sleeper_m = sleeper_spacing_m(base)
    span_m = float(base["bridge"]["length_m"])
    geometry = scenario_kinematics(base)
    duration = float(meas.t_s[-1] - meas.t_s[0])
    x_guess = min(prior.x0_m if prior is not None else geometry.x0_m, 0.0)
    if held_acceleration_mps2 is not None:
        accelerations = False
    a = prior.acceleration_mps2 if prior is not None and accelerations else float(held_acceleration_mps2 or 0.0)
    x0, runs, runner_up = x_guess, 0, {}
    a_max = max(abs(x) for x in ACCELERATIONS_MPS2) if accelerations else abs(a)
    coarse = dict(meas=meas, base=base, x_guess=x_guess, a=a, accelerations=accelerations, a_max=a_max,
                  sleeper_m=sleeper_m, run=run, keep=keep, x0_window_m=x0_window_m)
    v = prior.speed_mps if prior is not None else None
    constant = None
    if prior is None:
        # no speed to start from: the rungs of speeds about the ringing envelope's, the best fit of all
        train_length = -float(geometry.axle_offsets_m[-1])
        fits = [_coarse_fit(v_rung, LADDER_HALF_WIDTH, **coarse)
                for v_rung in ladder_speeds_mps(envelope_speed_mps(meas, span_m, train_length),
                                                (span_m + train_length) / duration)]
        runs += len(fits)
        found = [f for f in fits if f[0] is not None]
        v, a, x0, peaks, bands, _ = max(found, key=lambda f: _match_score(f[3], meas, f[4])) if found else fits[-1]
        _check_recognised(v, peaks, bands, meas, duration, min_score)
        if LADDER_RECENTRED:
            v_mid = v + a * mid_pass_time_s(span_m, x0, geometry.axle_offsets_m, v, duration)
            again = _coarse_fit(v_mid, COARSE_HALF_WIDTH, **dict(coarse, x_guess=min(x0, 0.0), a=0.0))
            runs += 1
            if again[0] is not None:
                found.append(again)
                if _match_score(again[3], meas, again[4]) > _match_score(peaks, meas, bands):
                    v, a, x0, peaks, bands, _ = again
        at_rest = [f[5] for f in found if f[5] is not None and f[5][0] is not None]
        constant = max(at_rest, key=lambda f: _match_score(f[3], meas, f[4])) if at_rest else None
        runner_up = runner_up_fit(found + at_rest, (v, a, x0, peaks, bands), meas, span_m, geometry.axle_offsets_m)
    elif half_width is None or half_width > 0.0:
        v, a, x0, peaks, bands, constant = _coarse_fit(v, COARSE_HALF_WIDTH if half_width is None else half_width,
                                                       **coarse)
        runs += 1
        _check_recognised(v, peaks, bands, meas, duration, min_score)
    fine_half = 0.0 if half_width == 0.0 else FINE_HALF_WIDTH

    def refine(v, a, x0, accelerations):
        """The twin at the fitted speed, a finer search around it (with half_width 0: the speed
        kept): (v, a, x0, peaks, bands, sigma_v, sigma_a)."""
        x_ref = min(x0, 0.0) - REFERENCE_LEAD_M
        x_end = x0 + 1.1 * v * (1.0 + FINE_HALF_WIDTH) * duration + REFERENCE_LEAD_M + a_max * duration ** 2
        t_mid = mid_pass_time_s(span_m, x0, geometry.axle_offsets_m, v, duration)
        if speed_held_at_s is not None and half_width == 0.0:
            t_mid = float(speed_held_at_s)
        fine = _prepare(meas, base, v + a * t_mid, FINE_HALF_WIDTH, x_ref, x0, x_end, sleeper_m, run, keep,
                        x0_window_m)
        if accelerations:
            # along the ridge of equal speed at mid-pass, then a fine grid about its best point
            ridge = ridge_pairs(v, a, t_mid, _steps(ACCELERATIONS_MPS2, RIDGE_ACCELERATION_STEP_MPS2),
                                min(fine_half, RIDGE_HALF_WIDTH), RIDGE_STEP)
            _, v_r, a_r, _, peaks, bands = _search(meas, fine, ridge)
            score_a = _check_recognised(v_r, peaks, bands, meas, duration, min_score)
            _, _, _, _, peaks_0, _ = _search(meas, fine, ridge[np.abs(ridge[:, 1]) < 1e-9])
            accelerations = score_a - _match_score(peaks_0, meas, bands) >= ACCELERATION_MIN_GAIN
            if not accelerations:
                # taken as constant: the ridge's speed at mid-pass
                v, a = v + a * t_mid, 0.0
        if not accelerations:
            pairs = constant_speed_pairs(v, fine_half, FINE_STEP, a)
            corr_f, v, a, x0, peaks, bands = _search(meas, fine, pairs)
            return v, a, x0, peaks, bands, _half_width(pairs[:, 0], corr_f), None
        a_fine = a_r + _steps((-RIDGE_ACCELERATION_STEP_MPS2, RIDGE_ACCELERATION_STEP_MPS2),
                              FINE_ACCELERATION_STEP_MPS2)
        a_fine = a_fine[(a_fine >= ACCELERATIONS_MPS2[0] - 1e-9) & (a_fine <= ACCELERATIONS_MPS2[1] + 1e-9)]
        grid = ridge_pairs(v_r, a_r, t_mid, a_fine, min(fine_half, FINE_RIDGE_HALF_WIDTH), FINE_STEP)
        corr_f, v, a, x0, peaks, bands = _search(meas, fine, grid)
        corr_f = corr_f.reshape(a_fine.size, -1)
        row = int(np.argmax(corr_f.max(axis=1)))
        sigma_v = _half_width(grid[row * corr_f.shape[1]:(row + 1) * corr_f.shape[1], 0], corr_f[row])
        return v, a, x0, peaks, bands, sigma_v, _half_width(a_fine, corr_f.max(axis=1))

    v, a, x0, peaks, bands, sigma_v, sigma_a = refine(v, a, x0, accelerations)
    runs += 1
    if constant is not None and a != 0.0:
        # the best constant-speed start of the first search refined at constant speed: the speed
        # change kept only where it explains the record clearly better (ACCELERATION_MIN_GAIN)
        held = refine(constant[0], 0.0, constant[2], False)
        runs += 1
        if held[0] is not None and _match_score(peaks, meas, bands) - _match_score(held[3], meas, held[4]) < \
                ACCELERATION_MIN_GAIN:
            v, a, x0, peaks, bands, sigma_v, sigma_a = held
    score = _check_recognised(v, peaks, bands, meas, duration, min_score)
    note = "speed, speed change and axle positions from the deck accelerations (estimator/kinematics.py)"
    return TrainKinematics(float(v), float(x0), geometry.axle_offsets_m, float(a), True, sigma_v,
                           float(sigma_v * duration + sleeper_m / 40.0), sigma_a, float(score), runs, note,
                           {} if prior is None else {"speed_kmh": round(prior.speed_mps * 3.6, 4),
                                                     "leading_axle_x0_m": round(prior.x0_m, 4)}, runner_up)


RUNNER_UP_SPEED_APART = 0.03
"""A fit of the first search is at another speed than the best where their speeds at mid-pass
differ by more than this fraction (the rungs' searches abut: two neighbours' best fits at one
speed are the same fit)."""


def runner_up_fit(fits: list, best: tuple, meas: Measurement, span_m: float, axle_offsets_m) -> dict:
    """Of the first search's ``fits`` (v, a, x0, peaks, bands, ...), the best one whose speed at
    mid-pass (mid_pass_time_s) differs from that of ``best`` by more than RUNNER_UP_SPEED_APART:
    {"speed_kmh", "score", "best_speed_kmh", "best_score"} (speeds at mid-pass, the scores of the
    first search, _match_score), {} where there is none.
    How far the best fit leads it says whether the record tells the speed (finder.py refuses a
    pass whose fits at two speeds score alike)."""
    duration = float(meas.t_s[-1] - meas.t_s[0])

    def mid_speed(f) -> float:
        return f[0] + f[1] * mid_pass_time_s(span_m, f[2], axle_offsets_m, f[0], duration)

    v_best = mid_speed(best)
    others = [f for f in fits if abs(mid_speed(f) / v_best - 1.0) > RUNNER_UP_SPEED_APART]
    if not others:
        return {}
    other = max(others, key=lambda f: _match_score(f[3], meas, f[4]))
    return {"speed_kmh": round(float(mid_speed(other)) * 3.6, 2),
            "score": round(_match_score(other[3], meas, other[4]), 3),
            "best_speed_kmh": round(float(v_best) * 3.6, 2),
            "best_score": round(_match_score(best[3], meas, best[4]), 3)}


def _steps(bounds: tuple, step: float) -> np.ndarray:
    """bounds[0], bounds[0] + step, ..., bounds[1]."""
    return bounds[0] + step * np.arange(int(round((bounds[1] - bounds[0]) / step)) + 1)


def _check_recognised(v, peaks, bands, meas: Measurement, duration_s: float, min_score: float = MIN_SCORE) -> float:
    """The fit's score (_match_score); ScenarioError where no start held the whole pass or the score
    is below ``min_score``."""
    if v is None:
        raise ScenarioError("bag", f"a record of {duration_s:.3f} s",
                            "a record long enough to hold the train's whole pass over the span at the speeds tried")
    score = _match_score(peaks, meas, bands)
    if score < min_score:
        raise ScenarioError("bag", f"deck accelerations (best fit score {score:.2f})",
                            f"a pass of the scenario's train on its bridge that the twin recognises (score at "
                            f"least {min_score}): the record holds no pass, or another train or bridge")
    return score


def _half_width(grid, values) -> float:
    """Half the width of the region around the maximum of ``values`` where they stay above 99 % of it."""
    i = int(np.argmax(values))
    keep = values >= values[i] - 0.01 * abs(values[i])
    lo, hi = i, i
    while lo > 0 and keep[lo - 1]:
        lo -= 1
    while hi < len(values) - 1 and keep[hi + 1]:
        hi += 1
    step = float(grid[1] - grid[0]) if len(grid) > 1 else 0.0
    return float(max(0.5 * (grid[hi] - grid[lo]), 0.5 * step))
