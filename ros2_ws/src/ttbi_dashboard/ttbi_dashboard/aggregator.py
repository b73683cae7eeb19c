"""What the dashboard keeps of the live topics, and the frames it sends to a browser (no ROS import).

The ROS side does the heavy lifting so that a browser only ever gets a few kilobytes per
frame, however fast the twin runs:

- every channel (an accelerometer, or the wheel-rail force of one wheel) goes into a
  ``BucketSeries``: fixed buckets of ``window_s / buckets`` in simulation time, each holding the
  min and max of the samples that fell in it. A browser merges buckets into pixel columns
  (min of mins, max of maxes), so a peak is never lost to decimation;
- running statistics per accelerometer over the run: peak |a| (with its time and sign), RMS,
  min, max, count, samples over the limit;
- the last wheel positions and forces (where the train is), the last deck displacement per
  station and its extreme.

A frame for one browser holds only the buckets that changed since that browser's last frame
(its ``Cursor``): a browser that was too slow for a few frames gets everything it missed in
the next one (latest wins; no peak is lost), a new browser gets the whole window.

A channel whose simulation time goes backwards means a new run (the twin or a replay was
restarted, perhaps on another scenario): everything is cleared, the channels too (the new run's
data creates its own), and the run counter (``epoch``) goes up; browsers clear too. The bridge
length given at start (from the scenario) holds while the stations are those of the first run;
a station of another run (a name or position not seen in the first) makes it come from the
station positions of the data instead.
All methods are thread-safe (one lock): the ROS executor thread adds, the web thread reads.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

from ttbi_io.constants import EN1990_BALLASTED_LIMIT_MPS2, EN1990_DIRECT_FASTENED_LIMIT_MPS2

__all__ = ["Aggregator", "BucketSeries", "Cursor", "EN1990_A2_BALLASTED_MPS2"]

#: EN 1990 Annex A2 (A2.4.4.2.1): peak deck acceleration limits, m/s^2 (ttbi_io.constants).
EN1990_A2_BALLASTED_MPS2 = EN1990_BALLASTED_LIMIT_MPS2
EN1990_A2_DIRECT_FASTENED_MPS2 = EN1990_DIRECT_FASTENED_LIMIT_MPS2

# Tolerance for "time went backwards" (s): a sample stamped earlier than the last one of the
# same channel by more than this starts a new run.
_BACKWARDS_S = 1e-7


class BucketSeries:
    """Min/max per fixed simulation-time bucket, in a ring of ``n_slots`` buckets."""

    __slots__ = ("dt", "n", "ks", "mn", "mx", "last_k")

    def __init__(self, dt: float, n_slots: int):
        self.dt = float(dt)
        self.n = int(n_slots)
        self.clear()

    def clear(self) -> None:
        self.ks = [None] * self.n
        self.mn = [0.0] * self.n
        self.mx = [0.0] * self.n
        self.last_k = None

    def add(self, t: float, v: float) -> None:
        k = math.floor(t / self.dt + 1e-9)
        i = k % self.n
        if self.ks[i] != k:
            self.ks[i] = k
            self.mn[i] = v
            self.mx[i] = v
        else:
            if v < self.mn[i]:
                self.mn[i] = v
            if v > self.mx[i]:
                self.mx[i] = v
        if self.last_k is None or k > self.last_k:
            self.last_k = k

    def export(self, k_from: int, k_to: int, scale: float = 1.0, digits: int = 5):
        """(min list, max list) for buckets k_from..k_to (inclusive); None where empty."""
        mn, mx = [], []
        ks, bmn, bmx, n = self.ks, self.mn, self.mx, self.n
        for k in range(k_from, k_to + 1):
            i = k % n
            if ks[i] == k:
                mn.append(round(bmn[i] * scale, digits))
                mx.append(round(bmx[i] * scale, digits))
            else:
                mn.append(None)
                mx.append(None)
        return mn, mx


class AccelChannel:
    """One deck accelerometer: its buckets and running statistics (m/s^2)."""

    def __init__(self, name: str, topic: str, dt: float, n_slots: int):
        self.name = name
        self.topic = topic
        self.x = None                      # station position (m), from the displacement topic
        self.series = BucketSeries(dt, n_slots)
        self.clear()

    def clear(self) -> None:
        self.series.clear()
        self.reset_stats()
        self.last_t = None
        self.last = None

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
    """What one browser has been sent: the run (epoch) and the last bucket of each series."""

    epoch: int = -1
    sent: dict = field(default_factory=dict)
    frames: int = 0


class Aggregator:
    """The dashboard's state; fed by the ROS callbacks, read by the web server."""

    def __init__(self, window_s: float = 2.0, buckets: int = 800,
                 limit_mps2: float = EN1990_A2_BALLASTED_MPS2, stale_s: float = 2.0,
                 bridge_length_m: float = 0.0, monotonic=time.monotonic):
        if window_s <= 0 or buckets < 10:
            raise ValueError("window_s must be > 0 and buckets >= 10")
        self.window_s = float(window_s)
        self.n_window = int(buckets)
        self.dt = self.window_s / self.n_window
        self.n_slots = 2 * self.n_window + 8
        self.limit = float(limit_mps2)
        self.stale_s = float(stale_s)
        self.bridge_length_m = float(bridge_length_m)   # 0: from the station positions
        self._length_stations: set = set()              # (name, x) of the first run's stations
        self._mono = monotonic
        self.lock = threading.Lock()
        self.accel: dict[str, AccelChannel] = {}
        self.disp: dict[str, dict] = {}
        self.epoch = 0
        self.started_mono = monotonic()
        self._clear_run()
        self.total_samples = 0
        self.last_data_mono = None
        self._rate_mark = (self.started_mono, 0)
        self.rate_hz = 0.0
        self.decode_errors = 0

    # ------------------------------------------------------------------ run state
    def _clear_run(self) -> None:
        for ch in self.accel.values():
            ch.clear()
        for d in self.disp.values():
            d.update(t=None, z=None, zmin=math.inf, zmax=-math.inf)
        self.head_t = None
        self.clock_t = None
        self.wheel_t = None
        self.wheel_ids = []
        self.wheel_x = []
        self.wheel_f = []
        self.wheel_touch = []
        self.force_series: list[BucketSeries] = []
        self.force_max = None
        self.force_max_t = None
        self.force_min = None
        self.force_min_t = None
        self.run_samples = 0

    def _new_run(self) -> None:
        self.epoch += 1
        self._clear_run()
        self.accel.clear()                  # the channels of the new run come with its data
        self.disp.clear()

    def _advance(self, t: float) -> None:
        if self.head_t is None or t > self.head_t:
            self.head_t = t

    # ------------------------------------------------------------------ input (ROS thread)
    def channel(self, name: str, topic: str = "") -> AccelChannel:
        with self.lock:
            ch = self.accel.get(name)
            if ch is None:
                ch = self.accel[name] = AccelChannel(name, topic, self.dt, self.n_slots)
            return ch

    def add_accel(self, name: str, t: float, a: float, topic: str = "") -> None:
        with self.lock:
            ch = self.accel.get(name)
            if ch is not None and ch.last_t is not None and t < ch.last_t - _BACKWARDS_S:
                self._new_run()
                ch = None
            if ch is None:
                ch = self.accel[name] = AccelChannel(name, topic, self.dt, self.n_slots)
                ch.x = self.disp.get(name, {}).get("x")
            if not math.isfinite(a):
                return
            ch.series.add(t, a)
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
                d = self.disp[name] = {"t": None, "z": None, "zmin": math.inf, "zmax": -math.inf, "x": x}
            if self.bridge_length_m > 0:
                if self.epoch == 0:
                    self._length_stations.add((name, x))
                elif (name, x) not in self._length_stations:
                    self.bridge_length_m = 0.0      # another bridge: its length from its stations
            d.update(t=t, x=x, z=z)
            if z < d["zmin"]:
                d["zmin"] = z
            if z > d["zmax"]:
                d["zmax"] = z
            ch = self.accel.get(name)
            if ch is not None:
                ch.x = x
            self.last_data_mono = self._mono()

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
            if list(ids) != self.wheel_ids:
                self.wheel_ids = list(ids)
                self.force_series = [BucketSeries(self.dt, self.n_slots) for _ in ids]
            self.wheel_t, self.wheel_x, self.wheel_f, self.wheel_touch = t, list(xs), list(fs), list(touch)
            for series, f in zip(self.force_series, fs):
                series.add(t, f)
            if fs:
                fmax, fmin = max(fs), min(fs)
                if self.force_max is None or fmax > self.force_max:
                    self.force_max, self.force_max_t = fmax, t
                if self.force_min is None or fmin < self.force_min:
                    self.force_min, self.force_min_t = fmin, t
            self._advance(t)
            self.last_data_mono = self._mono()

    def reset_stats(self) -> None:
        """Peak, RMS and counters start again (the traces stay)."""
        with self.lock:
            for ch in self.accel.values():
                ch.reset_stats()
            for d in self.disp.values():
                d.update(zmin=math.inf, zmax=-math.inf)
            self.force_max = self.force_min = self.force_max_t = self.force_min_t = None

    # ------------------------------------------------------------------ output (web thread)
    def config(self) -> dict:
        return {"window_s": self.window_s, "bucket_dt_s": self.dt, "buckets": self.n_window,
                "limit_mps2": self.limit, "stale_s": self.stale_s}

    def bridge_length(self) -> float | None:
        if self.bridge_length_m > 0:
            return self.bridge_length_m
        xs = [d["x"] for d in self.disp.values() if d.get("x") is not None]
        if not xs:
            return None
        # stations symmetric about midspan (the 1/8 points, or one at midspan): L = min + max
        return min(xs) + max(xs)

    def _range(self, series: BucketSeries, key, cursor: Cursor, k_lo: int, k_hi: int):
        if series.last_k is None:
            return None
        start = max(k_lo, cursor.sent.get(key, k_lo))
        end = min(series.last_k, k_hi)
        if end < start:
            return None
        cursor.sent[key] = end
        return start, end

    def frame(self, cursor: Cursor) -> dict:
        """The next frame for one browser, and its cursor moved on."""
        now = self._mono()
        with self.lock:
            full = cursor.epoch != self.epoch
            if full:
                cursor.epoch = self.epoch
                cursor.sent = {}
            head = self.head_t
            dt = self.dt
            out = {"type": "frame", "epoch": self.epoch, "full": full, "seq": cursor.frames,
                   "server_time": time.time(), "head_t": head, "clock_t": self.clock_t, "dt": dt,
                   "total_samples": self.total_samples, "run_samples": self.run_samples,
                   "data_age_s": None if self.last_data_mono is None else now - self.last_data_mono,
                   "limit": self.limit, "bridge_length_m": self.bridge_length(),
                   "decode_errors": self.decode_errors}
            mark_t, mark_n = self._rate_mark
            if now - mark_t >= 0.5:
                self.rate_hz = (self.total_samples - mark_n) / (now - mark_t)
                self._rate_mark = (now, self.total_samples)
            out["rate_hz"] = self.rate_hz
            k_hi = math.floor(head / dt + 1e-9) if head is not None else 0
            k_lo = k_hi - self.n_window + 1
            out["k_hi"] = k_hi
            channels = []
            order = sorted(self.accel.values(),
                           key=lambda c: (c.x if c.x is not None else math.inf, c.name))
            for ch in order:
                entry = {"id": ch.name, "topic": ch.topic, "x": ch.x, "n": ch.n, "last": ch.last,
                         "last_t": ch.last_t, "peak": ch.peak_abs if ch.n else None,
                         "peak_val": ch.peak_val, "peak_t": ch.peak_t,
                         "rms": math.sqrt(ch.sumsq / ch.n) if ch.n else None,
                         "min": ch.vmin if ch.n else None, "max": ch.vmax if ch.n else None,
                         "n_over": ch.n_over, "over": ch.n > 0 and ch.peak_abs > self.limit}
                rng = self._range(ch.series, ("a", ch.name), cursor, k_lo, k_hi)
                if rng is not None:
                    entry["k0"] = rng[0]
                    entry["mn"], entry["mx"] = ch.series.export(rng[0], rng[1], 1.0, 5)
                channels.append(entry)
            out["accel"] = channels
            out["disp"] = sorted(({"id": name, "x": d["x"], "z": d["z"], "t": d["t"],
                                   "zmin": d["zmin"] if math.isfinite(d["zmin"]) else None,
                                   "zmax": d["zmax"] if math.isfinite(d["zmax"]) else None}
                                  for name, d in self.disp.items()),
                                 key=lambda d: (d["x"] if d["x"] is not None else math.inf, d["id"]))
            wheels = {"t": self.wheel_t, "ids": self.wheel_ids, "x": self.wheel_x, "f": self.wheel_f,
                      "contact": self.wheel_touch, "fmax": self.force_max, "fmax_t": self.force_max_t,
                      "fmin": self.force_min, "fmin_t": self.force_min_t, "series": []}
            for i, series in enumerate(self.force_series):
                rng = self._range(series, ("f", i), cursor, k_lo, k_hi)
                if rng is None:
                    wheels["series"].append(None)
                else:
                    mn, mx = series.export(rng[0], rng[1], 1e-3, 3)     # kN
                    wheels["series"].append({"k0": rng[0], "mn": mn, "mx": mx})
            out["wheels"] = wheels
            cursor.frames += 1
            return out
