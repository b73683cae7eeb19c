"""What the dashboard keeps of a run, per channel (no ROS import): min/max buckets over the whole
run, and the raw samples of the accelerometers for the analysis (docs/dashboard.md).

- ``BucketSeries``: fixed buckets of ``dt`` s of simulation time, each with the min and the max of
  the samples that fell in it, from the run's first bucket on (contiguous arrays, grown as the run
  goes; beyond ``max_buckets`` the oldest go). A browser merges buckets into pixel columns (min of
  mins, max of maxes), so a single-sample peak is drawn however far the view is zoomed out.
- ``SampleStore``: every (t, value) of one accelerometer in arrival order, for the EN 1990 A2
  filtered peak, the spectrum, the exceedance log and the CSV export; samples older than
  ``history_s`` before the newest go.
"""

from __future__ import annotations

import bisect
import math
from array import array

__all__ = ["BucketSeries", "SampleStore"]

_NAN = float("nan")


class BucketSeries:
    """Min/max per bucket of ``dt`` s from the first sample's bucket on, at most ``max_buckets``."""

    __slots__ = ("dt", "max_buckets", "base", "mn", "mx", "last_k")

    def __init__(self, dt: float, max_buckets: int):
        self.dt = float(dt)
        self.max_buckets = int(max_buckets)
        self.clear()

    def clear(self) -> None:
        self.base = None                 # bucket number of mn[0]
        self.mn = array("d")
        self.mx = array("d")
        self.last_k = None

    @property
    def first_k(self):
        return self.base

    def add(self, t: float, v: float) -> None:
        k = math.floor(t / self.dt + 1e-9)
        if self.base is None:
            self.base = k
        i = k - self.base
        if i < 0:
            return                       # older than what is kept
        n = len(self.mn)
        if i >= n:
            gap = i - n
            if gap:
                filler = array("d", [_NAN]) * gap
                self.mn.extend(filler)
                self.mx.extend(filler)
            self.mn.append(v)
            self.mx.append(v)
        else:
            lo = self.mn[i]
            if lo != lo:                 # NaN: an empty bucket
                self.mn[i] = v
                self.mx[i] = v
            else:
                if v < lo:
                    self.mn[i] = v
                if v > self.mx[i]:
                    self.mx[i] = v
        if self.last_k is None or k > self.last_k:
            self.last_k = k
        if len(self.mn) > self.max_buckets + (self.max_buckets >> 3):
            drop = len(self.mn) - self.max_buckets
            del self.mn[:drop]
            del self.mx[:drop]
            self.base += drop

    def value_at(self, k: int):
        """(min, max) of bucket k, or None when empty or not kept."""
        if self.base is None:
            return None
        i = k - self.base
        if 0 <= i < len(self.mn) and self.mn[i] == self.mn[i]:
            return self.mn[i], self.mx[i]
        return None

    def export(self, k_from: int, k_to: int, scale: float = 1.0, digits: int = 5):
        """(min list, max list) for buckets k_from..k_to (inclusive); None where empty."""
        mn, mx = [], []
        base, bmn, bmx = self.base, self.mn, self.mx
        n = len(bmn)
        for k in range(k_from, k_to + 1):
            i = k - base if base is not None else -1
            if 0 <= i < n and bmn[i] == bmn[i]:
                mn.append(round(bmn[i] * scale, digits))
                mx.append(round(bmx[i] * scale, digits))
            else:
                mn.append(None)
                mx.append(None)
        return mn, mx


class SampleStore:
    """The (t s, value) samples of one channel, the last ``history_s`` s of simulation time."""

    __slots__ = ("history_s", "t", "v")

    def __init__(self, history_s: float):
        self.history_s = float(history_s)
        self.t = array("d")
        self.v = array("d")

    def add(self, t: float, v: float) -> None:
        self.t.append(t)
        self.v.append(v)
        if len(self.t) & 1023 == 0 and t - self.t[0] > self.history_s * 1.125:
            cut = bisect.bisect_left(self.t, t - self.history_s)
            del self.t[:cut]
            del self.v[:cut]

    def copy(self) -> tuple[array, array]:
        return array("d", self.t), array("d", self.v)

    def __len__(self) -> int:
        return len(self.t)
