"""What the dashboard keeps of the live topics, and the frames it sends to a browser (no ROS import).

The ROS side does the heavy lifting so that a browser only ever gets a few kilobytes per
frame, however fast the twin runs:

- every channel (an accelerometer, the deflection at a station, the wheel-rail force of one
  wheel, the leading wheel's position, the ballast-deck interface force) goes into a
  ``series.BucketSeries``: fixed buckets of ``window_s / buckets`` in simulation time over the
  whole run (up to ``history_s``), each holding the min and max of the samples that fell in it.
  A browser merges buckets into pixel columns (min of mins, max of maxes), so a peak is never
  lost to decimation, and it can scroll and zoom over the whole run;
- the raw samples of every accelerometer (``series.SampleStore``), for the EN 1990 A2 filtered
  peak, the spectra and the exceedance log (analysis.py) and the CSV export;
- running statistics per accelerometer over the run: peak |a| (with its time and sign), RMS,
  min, max, count, samples over the limit;
- the last wheel positions and forces (where the train is), the train's speed, and the times at
  which the train entered and left the span and each wheel passed an RSSI (``events``);
- the scenario (``scenario_info``), while the run's stations are the scenario's, and the
  inspection's latest RSSI estimate;
- the inspection's latest fused estimate (ttbi_interfaces/FusedRssiEstimate: its passes so far
  fused, each pass's depth at the fused position and the depth's trend), kept across runs (each
  train of a twin is a run of its own) and sent to a browser only when it changed.

A frame for one browser holds only the buckets that changed since that browser's last frame
(its ``Cursor``), at most ``MAX_BUCKETS_PER_FRAME`` per series: a browser that was too slow for
a few frames gets everything it missed in the next ones (no peak is lost), a new browser gets
the whole run over its first frames.

A channel whose simulation time goes backwards means a new run (the twin or a replay was
restarted, perhaps on another scenario): everything is cleared, the channels too (the new run's
data creates its own), and the run counter (``epoch``) goes up; browsers clear too. The
scenario given at start (its span length, frequencies, RSSIs, name) holds while the stations
are those of the first run; a station of another run (a name or position not seen in the first)
makes the span come from the station positions of the data instead, and the scenario is no
longer shown as the run's.
All methods are thread-safe (one lock): the ROS executor thread adds, the web thread reads.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

from ttbi_contact.assessment.en1990 import EN1990_BALLASTED_LIMIT_MPS2

from .series import BucketSeries, SampleStore

__all__ = ["Aggregator", "BucketSeries", "Cursor"]

#: EN 1990 Annex A2 (A2.4.4.2.1): peak deck acceleration limits, m/s^2 (ttbi_io.constants).

# Tolerance for "time went backwards" (s): a sample stamped earlier than the last one of the
# same channel by more than this starts a new run.
_BACKWARDS_S = 1e-7
#: Buckets of one series in one frame: a new browser gets a long run over a few frames.
MAX_BUCKETS_PER_FRAME = 4000
# The train speed is the leading wheel's distance over at least this much simulation time, s.
_SPEED_BASE_S = 0.02


class AccelChannel:
    """One deck accelerometer: its buckets, samples and running statistics (m/s^2)."""

    def __init__(self, name: str, topic: str, dt: float, max_buckets: int, history_s: float):
        self.name = name
        self.topic = topic
        self.x = None                      # station position (m), from the displacement topic
        self.behind = False                # first sample earlier than the run's newest (Aggregator._behind)
        self.series = BucketSeries(dt, max_buckets)
        self.samples = SampleStore(history_s)
        self.reset_stats()
        self.last_t = None
        self.last = None

    def set_fused(self, fused: dict) -> None:
        """The inspection's latest fused estimate over its passes (the fields of
        ttbi_interfaces/FusedRssiEstimate, arrays as lists); kept when a new run starts."""
        with self.lock:
            self.fused = dict(fused)
            self.fused_seq += 1

    def reset_stats(self) -> None:
        self.n = 0
        self.sumsq = 0.0
        self.peak_abs = 0.0
        self.peak_val = None
        self.peak_t = None
        self.vmin = math.inf
        self.vmax = -math.inf
        self.n_over = 0


@dataclass
class Cursor:
    """What one browser has been sent: the run (epoch), the last bucket of each series, the
    analysis it has."""

    epoch: int = -1
    sent: dict = field(default_factory=dict)
    frames: int = 0
    analysis_seq: int = -1
    events_seq: int = -1
    fused_seq: int = -1


class Aggregator:
    """The dashboard's state; fed by the ROS callbacks, read by the web server."""

    def __init__(self, window_s: float = 2.0, buckets: int = 800,
                 limit_mps2: float = EN1990_BALLASTED_LIMIT_MPS2, stale_s: float = 2.0,
                 bridge_length_m: float = 0.0, monotonic=time.monotonic, history_s: float = 600.0,
                 scenario: dict | None = None):
        if window_s <= 0 or buckets < 10 or history_s < window_s:
            raise ValueError("window_s must be > 0, buckets >= 10 and history_s >= window_s")
        self.window_s = float(window_s)
        self.n_window = int(buckets)
        self.dt = self.window_s / self.n_window
        self.history_s = float(history_s)
        self.max_buckets = int(math.ceil(self.history_s / self.dt))
        self.limit = float(limit_mps2)
        self.stale_s = float(stale_s)
        self.scenario = scenario                         # scenario_info() of --scenario, or None
        if scenario and bridge_length_m <= 0:
            bridge_length_m = scenario["length_m"]
        self.bridge_length_m = float(bridge_length_m)   # 0: from the station positions
        self.scenario_applies = True                    # False once another bridge's stations appear
        self._length_stations: set = set()              # (name, x) of the first run's stations
        self._mono = monotonic
        self.lock = threading.Lock()
        self.accel: dict[str, AccelChannel] = {}
        self.disp: dict[str, dict] = {}
        self.epoch = 0
        self.events_seq = 0                             # goes up when the markers change
        self.started_mono = monotonic()
        self._clear_run()
        self.total_samples = 0
        self.last_data_mono = None
        self._rate_mark = (self.started_mono, 0)
        self.rate_hz = 0.0
        self.decode_errors = 0
        self.analysis = None                            # analysis.analyse() of the run, set by its worker
        self.analysis_seq = 0
        self.fused = None                               # the latest FusedRssiEstimate's fields: not a run's
        self.fused_seq = 0

    # ------------------------------------------------------------------ run state
    def _new_series(self) -> BucketSeries:
        return BucketSeries(self.dt, self.max_buckets)

    def _clear_run(self) -> None:
        self.head_t = None
        self.clock_t = None
        self.wheel_t = None
        self.wheel_ids = []
        self.wheel_x = []
        self.wheel_f = []
        self.wheel_touch = []
        self.force_series: list[BucketSeries] = []
        self.lead_series = self._new_series()
        self.force_max = None
        self.force_max_t = None
        self.force_min = None
        self.force_min_t = None
        self.events: list[dict] = []
        self.events_seq += 1
        self._speed_ref = None
        self.speed_mps = None
        self.interface_series = self._new_series()
        self.interface_t = None
        self.interface_n = None
        self.interface_max = None
        self.interface_max_t = None
        self.estimate = None
        self.run_samples = 0

    def _new_run(self) -> None:
        """The channels of the new run come with its data: only those whose first sample came
        behind the old run's newest (a new station whose first sample came before the run's
        other topics went back in time) are the new run's already, and stay."""
        self.epoch += 1
        self._clear_run()
        self.accel = {n: ch for n, ch in self.accel.items() if ch.behind}
        self.disp = {n: d for n, d in self.disp.items() if d["behind"]}
        for ch in self.accel.values():
            ch.behind = False
        for d in self.disp.values():
            d["behind"] = False
        self.analysis = None
        self.analysis_seq += 1

    def _advance(self, t: float) -> None:
        if self.head_t is None or t > self.head_t:
            self.head_t = t

    def rssi_positions(self) -> list:
        """Positions (m) of the RSSIs whose passing wheels are marked: the scenario's."""
        if self.scenario and self.scenario_applies:
            return [r["position_m"] for r in self.scenario["rssi"]]
        return []

    # ------------------------------------------------------------------ input (ROS thread)
    def channel(self, name: str, topic: str = "") -> AccelChannel:
        with self.lock:
            return self._channel(name, topic)

    def _channel(self, name: str, topic: str, t: float | None = None) -> AccelChannel:
        ch = self.accel.get(name)
        if ch is None:
            ch = self.accel[name] = AccelChannel(name, topic, self.dt, self.max_buckets, self.history_s)
            ch.x = self.disp.get(name, {}).get("x")
            ch.behind = self._behind(t)
        return ch

    def _behind(self, t: float | None) -> bool:
        """A new channel's first sample is earlier than the run's newest: perhaps a new run."""
        return t is not None and self.head_t is not None and t < self.head_t - _BACKWARDS_S

    def add_accel(self, name: str, t: float, a: float, topic: str = "") -> None:
        with self.lock:
            ch = self.accel.get(name)
            if ch is not None and ch.last_t is not None and t < ch.last_t - _BACKWARDS_S:
                self._new_run()
            ch = self._channel(name, topic, t)
            if not math.isfinite(a):
                return
            ch.series.add(t, a)
            ch.samples.add(t, a)
            ch.last_t = t
            ch.last = a
            ch.n += 1
            ch.sumsq += a * a
            mag = -a if a < 0 else a
            if mag > ch.peak_abs or ch.peak_val is None:
                ch.peak_abs, ch.peak_val, ch.peak_t = mag, a, t
            if a < ch.vmin:
                ch.vmin = a
            if a > ch.vmax:
                ch.vmax = a
            if mag > self.limit:
                ch.n_over += 1
            if ch.behind and not self._behind(t):
                ch.behind = False           # caught up: a late joiner's history, not a new run
            self._advance(t)
            self.total_samples += 1
            self.run_samples += 1
            self.last_data_mono = self._mono()

    def add_disp(self, name: str, t: float, x: float, z: float) -> None:
        with self.lock:
            d = self.disp.get(name)
            if d is not None and d["t"] is not None and t < d["t"] - _BACKWARDS_S:
                self._new_run()
                d = None
            if d is None:
                d = self.disp[name] = {"t": None, "z": None, "zmin": math.inf, "zmax": -math.inf, "x": x,
                                       "series": self._new_series(), "behind": self._behind(t)}
            self._check_station(name, x)
            d.update(t=t, x=x, z=z)
            if d["behind"] and not self._behind(t):
                d["behind"] = False
            d["series"].add(t, z)
            if z < d["zmin"]:
                d["zmin"] = z
            if z > d["zmax"]:
                d["zmax"] = z
            ch = self.accel.get(name)
            if ch is not None:
                ch.x = x
            self.last_data_mono = self._mono()

    def _check_station(self, name: str, x: float) -> None:
        """The first run's stations are the scenario's; a station of another bridge drops it."""
        if not self.scenario_applies or (self.bridge_length_m <= 0 and not self.scenario):
            return
        if self.epoch == 0:
            self._length_stations.add((name, x))
            stations = self.scenario["stations"] if self.scenario else None
            if stations is not None and (name not in stations or abs(stations[name] - x) > 1e-6):
                self._other_bridge()
        elif (name, x) not in self._length_stations:
            self._other_bridge()

    def _other_bridge(self) -> None:
        self.bridge_length_m = 0.0           # another bridge: its length from its stations
        self.scenario_applies = False
        self.events = []
        self.events_seq += 1

    def add_clock(self, t: float) -> None:
        with self.lock:
            if self.clock_t is not None and t < self.clock_t - _BACKWARDS_S:
                self._new_run()
            self.clock_t = t
            self._advance(t)

    def add_wheels(self, t: float, ids, xs, fs, touch) -> None:
        with self.lock:
            if self.wheel_t is not None and t < self.wheel_t - _BACKWARDS_S:
                self._new_run()
            xs = list(xs)
            if list(ids) != self.wheel_ids:
                self.wheel_ids = list(ids)
                self.force_series = [self._new_series() for _ in ids]
            elif self.wheel_t is not None and t > self.wheel_t:
                self._crossings(self.wheel_t, self.wheel_x, t, xs)
            self.wheel_t, self.wheel_x, self.wheel_f, self.wheel_touch = t, xs, list(fs), list(touch)
            for series, f in zip(self.force_series, fs):
                series.add(t, f)
            if xs:
                lead = max(xs)
                self.lead_series.add(t, lead)
                self._speed(t, lead)
            if fs:
                fmax, fmin = max(fs), min(fs)
                if self.force_max is None or fmax > self.force_max:
                    self.force_max, self.force_max_t = fmax, t
                if self.force_min is None or fmin < self.force_min:
                    self.force_min, self.force_min_t = fmin, t
            self._advance(t)
            self.last_data_mono = self._mono()

    def _speed(self, t: float, lead: float) -> None:
        if self._speed_ref is None:
            self._speed_ref = (t, lead)
        elif t - self._speed_ref[0] >= _SPEED_BASE_S:
            self.speed_mps = (lead - self._speed_ref[1]) / (t - self._speed_ref[0])
            self._speed_ref = (t, lead)

    def _crossings(self, t0: float, x0: list, t1: float, x1: list) -> None:
        """Events between two wheel messages: the first wheel onto the span (x = 0), the last
        off it (x = L), each wheel over each RSSI; times interpolated linearly."""
        length = self.bridge_length()
        if not x0 or len(x0) != len(x1):
            return
        before = len(self.events)

        def cross(a, b, at):
            return a < at <= b and b > a

        def when(a, b, at):
            return t0 + (at - a) / (b - a) * (t1 - t0)

        if cross(max(x0), max(x1), 0.0) and not any(e["kind"] == "entry" for e in self.events):
            i = x1.index(max(x1))
            self.events.append({"kind": "entry", "t": when(x0[i], x1[i], 0.0), "wheel": i, "x": 0.0})
        if length and cross(min(x0), min(x1), length):
            i = x1.index(min(x1))
            self.events.append({"kind": "exit", "t": when(x0[i], x1[i], length), "wheel": i, "x": length})
        for xr in self.rssi_positions():
            for i, (a, b) in enumerate(zip(x0, x1)):
                if cross(a, b, xr):
                    self.events.append({"kind": "rssi", "t": when(a, b, xr), "wheel": i, "x": xr})
        if len(self.events) != before:
            self.events_seq += 1
            del self.events[:max(0, len(self.events) - 2000)]

    def add_interface(self, t: float, total_n: float) -> None:
        with self.lock:
            if self.interface_t is not None and t < self.interface_t - _BACKWARDS_S:
                self._new_run()
            self.interface_series.add(t, total_n)
            self.interface_t, self.interface_n = t, total_n
            if self.interface_max is None or total_n > self.interface_max:
                self.interface_max, self.interface_max_t = total_n, t
            self._advance(t)
            self.last_data_mono = self._mono()

    def set_estimate(self, estimate: dict) -> None:
        """The inspection's latest RSSI estimate (the fields of ttbi_interfaces/RssiEstimate)."""
        with self.lock:
            self.estimate = dict(estimate)

    def set_fused(self, fused: dict) -> None:
        """The inspection's latest fused estimate over its passes (the fields of
        ttbi_interfaces/FusedRssiEstimate, arrays as lists); kept when a new run starts."""
        with self.lock:
            self.fused = dict(fused)
            self.fused_seq += 1

    def reset_stats(self) -> None:
        """Peak, RMS and counters start again (the traces stay)."""
        with self.lock:
            for ch in self.accel.values():
                ch.reset_stats()
            for d in self.disp.values():
                d.update(zmin=math.inf, zmax=-math.inf)
            self.force_max = self.force_min = self.force_max_t = self.force_min_t = None
            self.interface_max = self.interface_max_t = None

    # ------------------------------------------------------------------ output (web thread)
    def config(self) -> dict:
        return {"window_s": self.window_s, "bucket_dt_s": self.dt, "buckets": self.n_window,
                "limit_mps2": self.limit, "stale_s": self.stale_s, "history_s": self.history_s}

    def bridge_length(self) -> float | None:
        if self.bridge_length_m > 0:
            return self.bridge_length_m
        xs = [d["x"] for d in self.disp.values() if d.get("x") is not None]
        if not xs:
            return None
        # stations symmetric about midspan (the 1/8 points, or one at midspan): L = min + max
        return min(xs) + max(xs)

    def analysis_input(self) -> dict:
        """A copy of what analysis.analyse needs (taken under the lock)."""
        with self.lock:
            return {"epoch": self.epoch, "run_samples": self.run_samples, "limit": self.limit,
                    "scenario": self.scenario if self.scenario_applies else None,
                    "channels": [(ch.name, ch.x) + ch.samples.copy() for ch in self.accel.values()]}

    def set_analysis(self, epoch: int, result: dict) -> None:
        with self.lock:
            if epoch == self.epoch:
                self.analysis = result
                self.analysis_seq += 1

    def samples_snapshot(self) -> list:
        """[(station, x, t array, a array)] of every accelerometer, in station order."""
        with self.lock:
            order = sorted(self.accel.values(), key=lambda c: (c.x if c.x is not None else math.inf, c.name))
            return [(ch.name, ch.x) + ch.samples.copy() for ch in order]

    def _range(self, series: BucketSeries, key, cursor: Cursor):
        if series.last_k is None:
            return None
        start = max(series.base, cursor.sent.get(key, series.base))
        end = min(series.last_k, start + MAX_BUCKETS_PER_FRAME - 1)
        if end < start:
            return None
        cursor.sent[key] = end
        return start, end

    def _series_out(self, series: BucketSeries, key, cursor: Cursor, scale: float, digits: int):
        rng = self._range(series, key, cursor)
        if rng is None:
            return None
        mn, mx = series.export(rng[0], rng[1], scale, digits)
        return {"k0": rng[0], "mn": mn, "mx": mx}

    def frame(self, cursor: Cursor) -> dict:
        """The next frame for one browser, and its cursor moved on."""
        now = self._mono()
        with self.lock:
            full = cursor.epoch != self.epoch
            if full:
                cursor.epoch = self.epoch
                cursor.sent = {}
                cursor.analysis_seq = -1
                cursor.events_seq = -1
                cursor.fused_seq = -1
            head = self.head_t
            out = {"type": "frame", "epoch": self.epoch, "full": full, "seq": cursor.frames,
                   "server_time": time.time(), "head_t": head, "clock_t": self.clock_t, "dt": self.dt,
                   "total_samples": self.total_samples, "run_samples": self.run_samples,
                   "data_age_s": None if self.last_data_mono is None else now - self.last_data_mono,
                   "limit": self.limit, "bridge_length_m": self.bridge_length(),
                   "decode_errors": self.decode_errors, "speed_mps": self.speed_mps,
                   "estimate": self.estimate,
                   "scenario": self._scenario_out(), "analysis_seq": self.analysis_seq}
            mark_t, mark_n = self._rate_mark
            if now - mark_t >= 0.5:
                self.rate_hz = (self.total_samples - mark_n) / (now - mark_t)
                self._rate_mark = (now, self.total_samples)
            out["rate_hz"] = self.rate_hz
            out["k_hi"] = math.floor(head / self.dt + 1e-9) if head is not None else 0
            firsts = [ch.series.first_k for ch in self.accel.values() if ch.series.first_k is not None]
            out["k_first"] = min(firsts) if firsts else None
            out["accel"] = self._accel_out(cursor)
            out["disp"] = self._disp_out(cursor)
            out["wheels"] = self._wheels_out(cursor)
            if cursor.events_seq != self.events_seq:       # the markers, when they changed
                out["events"] = list(self.events)
                cursor.events_seq = self.events_seq
            if cursor.analysis_seq != self.analysis_seq:
                out["analysis"] = self.analysis            # None: the run has none yet
                cursor.analysis_seq = self.analysis_seq
            if cursor.fused_seq != self.fused_seq:        # the fused estimate and its passes, when new
                out["fused"] = self.fused
                cursor.fused_seq = self.fused_seq
            out["interface"] = {"t": self.interface_t, "total_n": self.interface_n, "max_n": self.interface_max,
                                "max_t": self.interface_max_t,
                                "series": self._series_out(self.interface_series, "i", cursor, 1e-3, 3)}
            cursor.frames += 1
            return out

    def _scenario_out(self):
        s = self.scenario
        if not s:
            return None
        return {"name": s["name"], "applies": self.scenario_applies, "length_m": s["length_m"],
                "rssi": s["rssi"] if self.scenario_applies else [], "speed_mps": s["speed_mps"],
                "f1_hz": s["f1_hz"], "track_weight_n": s["track_weight_n"]}

    def _accel_out(self, cursor: Cursor) -> list:
        channels = []
        order = sorted(self.accel.values(), key=lambda c: (c.x if c.x is not None else math.inf, c.name))
        for ch in order:
            entry = {"id": ch.name, "topic": ch.topic, "x": ch.x, "n": ch.n, "last": ch.last,
                     "last_t": ch.last_t, "peak": ch.peak_abs if ch.n else None,
                     "peak_val": ch.peak_val, "peak_t": ch.peak_t,
                     "rms": math.sqrt(ch.sumsq / ch.n) if ch.n else None,
                     "min": ch.vmin if ch.n else None, "max": ch.vmax if ch.n else None,
                     "n_over": ch.n_over, "over": ch.n > 0 and ch.peak_abs > self.limit}
            s = self._series_out(ch.series, ("a", ch.name), cursor, 1.0, 5)
            if s is not None:
                entry.update(s)
            channels.append(entry)
        return channels

    def _disp_out(self, cursor: Cursor) -> list:
        out = []
        for name, d in self.disp.items():
            out.append({"id": name, "x": d["x"], "z": d["z"], "t": d["t"],
                        "zmin": d["zmin"] if math.isfinite(d["zmin"]) else None,
                        "zmax": d["zmax"] if math.isfinite(d["zmax"]) else None,
                        "series": self._series_out(d["series"], ("d", name), cursor, 1e3, 5)})   # mm
        out.sort(key=lambda d: (d["x"] if d["x"] is not None else math.inf, d["id"]))
        return out

    def _wheels_out(self, cursor: Cursor) -> dict:
        lead = max(self.wheel_x) if self.wheel_x else None
        wheels = {"t": self.wheel_t, "ids": self.wheel_ids, "x": self.wheel_x, "f": self.wheel_f,
                  "contact": self.wheel_touch, "fmax": self.force_max, "fmax_t": self.force_max_t,
                  "fmin": self.force_min, "fmin_t": self.force_min_t,
                  "offsets": [lead - x for x in self.wheel_x] if lead is not None else [],
                  "lead": self._series_out(self.lead_series, "lead", cursor, 1.0, 4),
                  "series": [self._series_out(s, ("f", i), cursor, 1e-3, 3)      # kN
                             for i, s in enumerate(self.force_series)]}
        return wheels
