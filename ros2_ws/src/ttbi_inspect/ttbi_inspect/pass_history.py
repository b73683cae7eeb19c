"""The live node's history of inspected passes: kept, fused, and the depth's trend over them (no ROS).

:class:`PassHistory` keeps the PassRecords (estimator.fusion) of the passes the node inspected, at
most ``history_size`` of them (the oldest dropped first). :meth:`PassHistory.fuse` combines the
most recent ``fuse_max_passes`` of them (estimator.fusion.fuse: the passes' first-stage combs
summed, each pass's second stage refined again at the fused position, the fused depth and
length from all of them; docs/inspect.md, "Live node") and fits the depth's straight-line trend
to their evidence at the fused position (estimator.trend.depth_trend: its rate, standard error
and one-sided p-value of growth). The refit costs a few twin runs per fused pass (its second
stage at the fused position, and the table brought to it: estimator.fusion), every time a pass is
added, so ``fuse_max_passes`` bounds the cost of each fusion; the older passes stay in the history
but are left out of it.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

from ttbi_common.scenario import ScenarioError

from .estimator import twin_runs
from .estimator.fusion import FusedEstimate, PassRecord, fuse
from .estimator.trend import DepthTrend, fused_trend
from .model.finder_model import FinderModel


@dataclass
class HistoryFusion:
    """One fusion over the history: the passes fused (oldest first), the fused estimate and the
    trend where they could be made, or why not (``error``), and what it cost."""

    passes_in_history: int
    records: list                        # the PassRecords fused
    fused: FusedEstimate | None
    trend: DepthTrend | None
    error: str
    twin_runs: int
    wall_s: float                        # wall-clock time the fusion and the trend took, s

    def to_json(self) -> dict:
        """What the node logs after a fusion ("fused: {...}")."""
        out = {"passes_in_history": self.passes_in_history, "passes_fused": len(self.records),
               "fused_passes": [r.label for r in self.records], "error": self.error,
               "twin_runs": self.twin_runs, "wall_s": round(self.wall_s, 3)}
        if self.fused is not None:
            out.update(self.fused.to_json())
        out["trend"] = None if self.trend is None else self.trend.to_json()
        return out


class PassHistory:
    """The inspected passes of one bridge (module doc). ``run(scenario) -> AccelRecord`` runs the
    twin for the refits (in this process by default)."""

    def __init__(self, model: FinderModel, history_size: int, fuse_max_passes: int, refine: bool = True,
                 run=twin_runs.run_accel):
        for name, value in (("history_size", history_size), ("fuse_max_passes", fuse_max_passes)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ScenarioError(name, value, "a whole number of passes, at least 1")
        self.model = model
        self.records = deque(maxlen=int(history_size))
        self.fuse_max_passes = int(fuse_max_passes)
        self.refine = bool(refine)
        self.run = run

    def __len__(self) -> int:
        return len(self.records)

    def add(self, record: PassRecord) -> None:
        """Keep one more inspected pass (the oldest goes when the history is full)."""
        self.records.append(record)

    def window(self) -> list:
        """The passes the next fusion takes: the most recent ``fuse_max_passes``, oldest first."""
        return list(self.records)[-self.fuse_max_passes:]

    def fuse(self) -> HistoryFusion:
        """The fused estimate and the trend of :meth:`window` (module doc). A set the fusion refuses
        (passes of different spans: ScenarioError) comes back with its reason in ``error``."""
        records = self.window()
        runs = 0

        def counted(scenario):
            nonlocal runs
            runs += 1
            return self.run(scenario)

        start = time.monotonic()
        try:
            fused = fuse(records, self.model, refine=self.refine, run=counted)
        except ScenarioError as exc:
            return HistoryFusion(len(self.records), records, None, None, str(exc), runs, time.monotonic() - start)
        trend = fused_trend(self.model, fused)
        return HistoryFusion(len(self.records), records, fused, trend, "", runs, time.monotonic() - start)
