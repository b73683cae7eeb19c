"""Many passes of one bridge: every bag inspected, their evidence fused, the depth's trend
(docs/inspect.md, "Many passes: the command").

    bag_paths(["FOLDER", "BAG", ...])  -> the bags: each argument a bag, or a folder of bags
    read_passes(paths, base, span_m)   -> one BagPass per bag: its label, time, bridge, measurement
    check_one_bridge(passes, span_m)   -> ScenarioError (exit 2) for bags of different bridges
    inspect_passes(passes, model, ...) -> each pass's estimate (finder.estimate_pass), or its refusal
    fuse_passes(passes, model, ...)    -> ManyPasses: the rows, the fused estimate, the trend

A pass's time is its bag's metadata.yaml custom_data ``recorded_utc`` (the run's wall-clock start,
ISO 8601 UTC: the twin's and the runner's bags have it), else the bag's starting time (its first
log time): the messages' header stamps are simulation time from 0 and say nothing of the day.

A bag that cannot be inspected on its own (unreadable, no deck accelerometers, one station, no
train the twin recognises in it, a record shorter than the train's pass) is a refused row with
its reason, and the others go on; bags of different bridges in one call are refused as a whole.
The fused estimate is estimator/fusion.py's over the inspected passes; the trend estimator/trend.py's
over their depths at the fused position, made only where the fused estimate finds an RSSI (and
was refined) and there are at least MIN_TREND_PASSES passes at two or more distinct times.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import yaml

from ttbi_common.scenario import ScenarioError
from ttbi_io.bag_metadata import RECORDED_UTC_KEY, parse_utc
from ttbi_io.bag_reader import BagReadError, open_bag

from .estimator import fusion, trend
from .estimator.finder import estimate_pass
from .estimator.fusion import FusedEstimate, PassRecord
from .estimator.measurement import Measurement, read_bag
from .estimator.pass_estimate import PassEstimate
from .estimator.trend import DepthTrend
from .model.finder_model import FinderModel

MIN_TREND_PASSES = 3
"""The trend needs this many inspected passes (at two or more distinct times)."""
STATION_MATCH_M = 1.0e-3
"""Two bags' stations of one name lie on one bridge when their positions agree this well (m)."""
SPAN_MATCH_REL = 1.0e-6
"""... and their spans (metadata.yaml bridge_length_m) to this relative difference."""


@dataclass
class BagPass:
    """One bag of the call: where it is, when its pass was, what it says of its bridge, and what
    came of it (its measurement and estimate, or why it was refused)."""

    label: str                              # the bag folder's name (made unique in the call)
    path: Path
    time_utc: datetime | None               # None: the bag could not be opened
    time_source: str                        # "recorded_utc" or "starting_time"
    bridge_sha256: str | None = None        # metadata.yaml custom_data, where the bag has it
    bridge_length_m: float | None = None
    meas: Measurement | None = None
    estimate: PassEstimate | None = None
    refused: str | None = None              # the reason ("<field>: got <value>; <allowed>")

    @property
    def time_s(self) -> float:
        """The pass's time as POSIX seconds (UTC)."""
        return self.time_utc.timestamp()

    @property
    def time_text(self) -> str:
        """The pass's time as ISO 8601 UTC to the second ('2026-12-24T10:15:30Z'), '-' if unknown."""
        if self.time_utc is None:
            return "-"
        return self.time_utc.astimezone(timezone.utc).isoformat(timespec="seconds").replace("+00:00", "Z")

    def to_json(self) -> dict:
        """The pass's estimate as the one-pass command prints it (PassEstimate.to_json) with its
        label, bag and time; a refused pass has its reason instead."""
        out = {"pass": self.label, "bag": str(self.path), "time_utc": None if self.time_utc is None else self.time_text,
               "time_source": self.time_source, "refused": self.refused}
        if self.estimate is not None:
            out.update(self.estimate.to_json())
        return out


@dataclass
class ManyPasses:
    """What the command reports for many passes: the rows, the fused estimate, the trend."""

    passes: list                            # BagPass, in time order
    fused: FusedEstimate | None
    trend: DepthTrend | None
    trend_note: str                         # why there is no trend, or what it was fitted to
    refined: bool                           # the fused estimate's second stage ran (not --no-refine)

    @property
    def inspected(self) -> list:
        return [p for p in self.passes if p.estimate is not None]

    def to_json(self) -> dict:
        fused = None
        if self.fused is not None:
            fused = self.fused.to_json()
            times = {p.label: p.time_text for p in self.passes}
            for row in fused["per_pass_at_fused_position"]:
                row["time_utc"] = times.get(row["pass"])
        tr = None
        if self.trend is not None:
            tr = self.trend.to_json()
            tr.update({"first_utc": _iso(self.trend.t_first_s), "last_utc": _iso(self.trend.t_last_s),
                       "kind": self.fused.kind})
        return {"passes": [p.to_json() for p in self.passes], "fused": fused, "trend": tr,
                "trend_note": self.trend_note}


def _iso(posix_s: float) -> str:
    return datetime.fromtimestamp(posix_s, tz=timezone.utc).isoformat(timespec="seconds").replace("+00:00", "Z")


# ---------------------------------------------------------------------------------------- the bags
def is_bag(path: Path) -> bool:
    """A rosbag2 folder (metadata.yaml, or .mcap files) or an .mcap file."""
    if path.is_file():
        return path.suffix == ".mcap"
    return path.is_dir() and ((path / "metadata.yaml").is_file() or any(path.glob("*.mcap")))


def bag_paths(arguments: list) -> list:
    """The bags the arguments name: each a bag (:func:`is_bag`), or a folder whose subfolders are
    bags (in name order); ScenarioError naming an argument that is neither."""
    out = []
    for text in arguments:
        path = Path(text)
        if is_bag(path):
            out.append(path)
            continue
        inner = sorted(p for p in path.iterdir() if is_bag(p)) if path.is_dir() else []
        if not inner:
            raise ScenarioError("bag", str(text), "a bag (a folder with metadata.yaml and an .mcap file, or an "
                                "MCAP file) or a folder whose subfolders are bags")
        out.extend(inner)
    seen = set()
    for path in out:
        key = path.resolve()
        if key in seen:
            raise ScenarioError("bag", str(path), "each bag once (it is named twice, or also by its folder)")
        seen.add(key)
    return out


def _labels(paths: list) -> list:
    """Each bag's label: its folder's name (an .mcap file's own stem where its folder is no bag
    folder), with the parent folder's name put first where two would be alike."""
    base = [p.name if p.is_dir() else (p.parent.name if (p.parent / "metadata.yaml").is_file() else p.stem)
            for p in paths]
    labels = []
    for p, name in zip(paths, base):
        folder = p if p.is_dir() else p.parent
        labels.append(f"{folder.parent.name}/{name}" if base.count(name) > 1 else name)
    return [lab if labels.count(lab) == 1 else f"{lab}#{k + 1}" for k, lab in enumerate(labels)]


def _custom_data(metadata: dict | None) -> dict:
    """metadata.yaml custom_data as strings (rosbag2 keeps its values as strings)."""
    raw = (metadata or {}).get("custom_data") or {}
    return {str(k): v for k, v in raw.items()} if isinstance(raw, dict) else {}


def bag_facts(path: Path, label: str) -> BagPass:
    """A bag's label, time and bridge as its metadata says them (the pass not yet read)."""
    try:
        bag = open_bag(path)
    except BagReadError as exc:
        return BagPass(label, path, None, "-", refused=str(ScenarioError("bag", str(path),
                                                                        f"a readable rosbag2/MCAP bag ({exc})")))
    custom = _custom_data(bag.metadata)
    when, source = None, "starting_time"
    if custom.get(RECORDED_UTC_KEY):
        try:
            when, source = parse_utc(custom[RECORDED_UTC_KEY]), RECORDED_UTC_KEY
        except ValueError:
            return BagPass(label, path, None, "-", refused=str(ScenarioError(
                f"{path} metadata.yaml custom_data.{RECORDED_UTC_KEY}", custom[RECORDED_UTC_KEY],
                "an ISO 8601 time (the run's wall-clock start in UTC)")))
    if when is None:                     # metadata.yaml's starting_time, else the first log time
        start_ns = ((bag.metadata or {}).get("starting_time") or {}).get("nanoseconds_since_epoch")
        start_ns = int(start_ns if start_ns is not None else (bag.start_ns or 0))
        when = datetime.fromtimestamp(start_ns / 1e9, tz=timezone.utc)
    length = None
    try:
        value = yaml.safe_load(custom["bridge_length_m"]) if "bridge_length_m" in custom else None
        length = float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None
    except yaml.YAMLError:
        length = None
    digest = custom.get("bridge_sha256") or None
    return BagPass(label, path, when, source, bridge_sha256=None if digest is None else str(digest),
                   bridge_length_m=length)


def read_passes(paths: list, base: dict | None, span_m: float) -> list:
    """One BagPass per bag, its measurement read (measurement.read_bag) or its refusal kept; in
    time order (then label)."""
    passes = []
    for path, label in zip(paths, _labels(paths)):
        p = bag_facts(path, label)
        if p.refused is None:
            try:
                p.meas = read_bag(str(path), base, span_m)
            except ScenarioError as exc:
                p.refused = str(exc)
        passes.append(p)
    far = datetime.max.replace(tzinfo=timezone.utc)
    return sorted(passes, key=lambda p: (p.time_utc or far, p.label))


# ------------------------------------------------------------------------------- one bridge only
def _stations(p: BagPass) -> dict:
    return {} if p.meas is None else {s["name"]: float(s["position_m"]) for s in p.meas.stations}


def different_bridges(a: BagPass, b: BagPass) -> str | None:
    """Why bags a and b are of different bridges, or None: their bridge_sha256 where both have it,
    else their spans (bridge_length_m) where both say it and the positions of their stations of one
    name."""
    if a.bridge_sha256 and b.bridge_sha256:
        if a.bridge_sha256 != b.bridge_sha256:
            return f"bridge_sha256 {a.bridge_sha256[:12]}... and {b.bridge_sha256[:12]}..."
        return None
    if a.bridge_length_m is not None and b.bridge_length_m is not None and (
            abs(a.bridge_length_m - b.bridge_length_m) > SPAN_MATCH_REL * max(a.bridge_length_m, b.bridge_length_m)):
        return f"bridge_length_m {a.bridge_length_m:g} and {b.bridge_length_m:g} m"
    sa, sb = _stations(a), _stations(b)
    for name in sorted(set(sa) & set(sb)):
        if abs(sa[name] - sb[name]) > STATION_MATCH_M:
            return f"station {name} at x = {sa[name]:.4f} and {sb[name]:.4f} m"
    return None


def check_one_bridge(passes: list, span_m: float) -> None:
    """ScenarioError naming both bags where two bags are of different bridges (:func:`different_bridges`),
    or a bag's span is not the scenario's."""
    for p in passes:
        if p.bridge_length_m is not None and abs(p.bridge_length_m - span_m) > SPAN_MATCH_REL * span_m:
            raise ScenarioError(f"{p.path} metadata.yaml bridge_length_m", p.bridge_length_m,
                                f"the scenario's bridge.length_m = {span_m:g} m: a pass of another bridge")
    for i, b in enumerate(passes):
        for a in passes[:i]:
            why = different_bridges(a, b)
            if why:
                raise ScenarioError("bags", f"{a.path} and {b.path}",
                                    f"bags of one bridge in one call (these two differ: {why}); inspect each "
                                    "bridge's passes on their own")


# ---------------------------------------------------------------------------- inspect and fuse
def inspect_passes(passes: list, model: FinderModel, train, span_m: float, base: dict | None,
                   refine: bool = True, train_given: bool = False, progress=None) -> None:
    """Each readable pass's estimate (finder.estimate_pass with ``train`` as the prior), or its
    refusal (a ScenarioError of that pass: no train recognised, a record shorter than the pass)."""
    say = progress or (lambda text: None)
    todo = [p for p in passes if p.refused is None]
    for k, p in enumerate(todo, 1):
        say(f"pass {k}/{len(todo)}: {p.label} ...")
        try:
            p.estimate = estimate_pass(model, p.meas, train, span_m, base, refine=refine, train_given=train_given)
        except ScenarioError as exc:
            p.refused = str(exc)


def fuse_passes(passes: list, model: FinderModel, base: dict | None, refine: bool = True) -> ManyPasses:
    """The fused estimate of the inspected passes (fusion.fuse) and, where it finds an RSSI and was
    refined, the depth's trend over them (trend.depth_trend; module doc). No pass inspected:
    ScenarioError."""
    done = [p for p in passes if p.estimate is not None]
    if not done:
        raise ScenarioError("bags", f"{len(passes)} bags, none inspected",
                            "at least one pass that can be inspected (each row says why it was refused)")
    records = [PassRecord(p.label, p.time_s, p.meas, base, p.estimate) for p in done]
    refine = refine and base is not None
    fused = fusion.fuse(records, model, refine=refine)
    result = ManyPasses(passes, fused, None, "", refine)
    distinct = len({p.time_s for p in done})
    if not fused.rssi_present:
        result.trend_note = "no trend: the fused estimate finds no RSSI"
    elif fused.size is None:
        result.trend_note = "no trend: the fused estimate was not refined (--no-refine or no scenario)"
    elif len(done) < MIN_TREND_PASSES or distinct < 2:
        result.trend_note = (f"no trend: {len(done)} pass(es) at {distinct} distinct time(s); at least "
                             f"{MIN_TREND_PASSES} passes at 2 or more times")
    else:
        at = fused.agreeing
        result.trend = trend.fused_trend(model, fused)
        result.trend_note = (f"the depth at the fused position of {len(at)} passes against their times "
                             "(estimator/trend.py)" + ("" if len(at) == len(fused.at_fused) else
                                                       f"; {len(fused.at_fused) - len(at)} pass(es) placing the "
                                                       "defect elsewhere left out"))
    return result
