"""What the many-passes command shows (inspect_passes.ManyPasses): the table printed, and the
report folder (docs/inspect.md, "Many passes: the command").

- :func:`table_text`: one row per pass (pass, time UTC, speed and whether estimated, the train's
  and the detection's scores, position, kind, depth and length with their 95 % ranges; a refused
  pass with its reason), then the fused estimate, each pass at the fused position and the trend,
  in words with their units;
- :func:`write_report`: report.md (the same tables in Markdown and the verdict in words),
  passes.csv (one line per pass) and trend.png (each pass's depth at the fused position with its
  95 % range against time, the fitted line, the rate in mm/day and whether the depth grows).

Lengths are printed in m (positions) and mm (depth, length), speeds in km/h, rates in mm/day.
"""

from __future__ import annotations

import csv
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from .estimator.size import RESOLVED_RANGE_RATIO
from .estimator.trend import DAY_S
from .inspect_passes import BagPass, ManyPasses

COLUMNS = ("pass", "time (UTC)", "speed km/h", "train score", "detection score", "position m", "kind",
           "depth mm (95 %)", "length mm (95 %)")
CSV_COLUMNS = ("pass", "bag", "time_utc", "time_source", "speed_kmh", "speed_estimated", "train_score",
               "detection_score", "rssi_present", "position_m", "position_sigma_m", "kind", "depth_mm",
               "depth_min_mm", "depth_max_mm", "depth_resolved", "length_mm", "length_min_mm", "length_max_mm",
               "refused")


def _mm(value_m) -> str:
    return "-" if value_m is None else f"{1000.0 * value_m:.2f}"


def _sized(value_m, range_m, digits: int) -> str:
    """'0.85 (0.57-1.47)' in mm, '-' where there is none."""
    if value_m is None:
        return "-"
    lo, hi = range_m
    return f"{1000 * value_m:.{digits}f} ({1000 * lo:.{digits}f}-{1000 * hi:.{digits}f})"


def _depth(size) -> str:
    """The depth's cell: '0.85 (0.57-1.47)' in mm, ' unresolved' added where its range is wide
    (size.RESOLVED_RANGE_RATIO), '-' where there is none."""
    if size is None:
        return "-"
    return _sized(size.depth_m, size.depth_range_m, 2) + ("" if size.depth_resolved else " unresolved")


def pass_cells(p: BagPass) -> list:
    """The table's cells of one pass (COLUMNS); a refused pass: its label, time and reason."""
    e = p.estimate
    if e is None:
        return [p.label, p.time_text, f"refused: {p.refused}"]
    speed = f"{e.train.speed_mps * 3.6:.1f} {'estimated' if e.train.estimated else 'given'}"
    train_score = "-" if e.train.score is None else f"{e.train.score:.1f}"
    position = "-" if e.position_m is None else f"{e.position_m:.3f}"
    size = e.size
    return [p.label, p.time_text, speed, train_score, f"{e.detection.score:.1f}", position,
            e.kind or "-",
            _depth(size),
            _sized(None if size is None else size.length_m, None if size is None else size.length_range_m, 0)]


def _text_table(header: tuple, rows: list) -> list:
    """Aligned lines; a row shorter than the header (a refusal) runs on after its first cells."""
    widths = [len(h) for h in header]
    for row in rows:
        if len(row) == len(header):
            widths = [max(w, len(c)) for w, c in zip(widths, row)]
    line = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()   # noqa: E731
    out = [line(header)]
    for row in rows:
        if len(row) == len(header):
            out.append(line(row))
        else:
            out.append("  ".join([line(row[:-1]), row[-1]]))
    return out


def fused_words(result: ManyPasses) -> str:
    """The fused estimate in words with units."""
    f = result.fused
    n = len(f.passes)
    head = f"fused over {n} pass{'es' if n != 1 else ''}:"
    if not f.rssi_present:
        return (f"{head} no RSSI found (score {f.score:.1f}, threshold {f.threshold:g}; strongest place "
                f"x = {f.first_stage_x_m:.2f} m)")
    if f.position_m is None:
        return (f"{head} an RSSI (score {f.score:.1f} > threshold {f.threshold:g}) near x = {f.first_stage_x_m:.2f} m "
                "(first stage only: not refined)")
    s = f.size
    return (f"{head} an RSSI (score {f.score:.1f} > threshold {f.threshold:g}): a {f.kind} at "
            f"x = {f.position_m:.3f} m +- {f.position_sigma_m:.3f} m, {1000 * s.depth_m:.2f} mm deep "
            f"(95 % range {1000 * s.depth_range_m[0]:.2f}-{1000 * s.depth_range_m[1]:.2f} mm"
            f"{'' if s.depth_resolved else ': unresolved'}), "
            f"{1000 * s.length_m:.0f} mm long ({1000 * s.length_range_m[0]:.0f}-{1000 * s.length_range_m[1]:.0f} mm)")


AT_FUSED_COLUMNS = ("pass", "time (UTC)", "speed km/h", "position m", "depth mm (95 %)", "length mm (95 %)")


def at_fused_cells(result: ManyPasses) -> list:
    times = {p.label: p.time_text for p in result.passes}
    return [[q.label, times.get(q.label, "-"), f"{q.speed_kmh:.1f}", f"{q.refinement.x_m:.3f}",
             _depth(q.size), _sized(q.size.length_m, q.size.length_range_m, 0)]
            for q in result.fused.at_fused]


def trend_words(result: ManyPasses) -> str:
    """The trend in words: the rate in mm/day with its sigma, the fitted depth at the first and last
    pass, and whether it grows (the one-sided p-value against alpha)."""
    t = result.trend
    if t is None:
        return result.trend_note
    rate, sigma = 1000.0 * t.rate_m_per_s * DAY_S, 1000.0 * t.rate_sigma_m_per_s * DAY_S
    first, last = (1000.0 * float(t.depth_at(x)) for x in (t.t_first_s, t.t_last_s))
    days = (t.t_last_s - t.t_first_s) / DAY_S
    verdict = (f"growing (one-sided p = {t.p_value:.2g} < {t.alpha:g})" if t.growing
               else f"not shown to grow (one-sided p = {t.p_value:.2g}, growth needs p < {t.alpha:g})")
    return (f"depth trend over {t.passes} passes in {days:.1f} days: {rate:+.3f} +- {sigma:.3f} mm/day "
            f"(fitted depth {first:.2f} mm at the first pass, {last:.2f} mm at the last; {1000 * t.length_m:.0f} mm "
            f"long): {verdict}")


def table_text(result: ManyPasses) -> str:
    """What the command prints for many passes (module doc)."""
    lines = _text_table(COLUMNS, [pass_cells(p) for p in result.passes])
    inspected = len(result.inspected)
    lines.append(f"{inspected} of {len(result.passes)} passes inspected")
    if result.fused is not None:
        lines += ["", fused_words(result)]
        if result.fused.at_fused:
            lines += ["at the fused position:"] + ["  " + x for x in _text_table(AT_FUSED_COLUMNS, at_fused_cells(result))]
        lines += ["", trend_words(result)]
    return "\n".join(lines)


def _markdown_table(header: tuple, rows: list) -> list:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        cells = list(row) + [""] * (len(header) - len(row)) if len(row) < len(header) else list(row)
        out.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    return out


def csv_row(p: BagPass) -> dict:
    e = p.estimate
    row = {"pass": p.label, "bag": str(p.path), "time_utc": p.time_text, "time_source": p.time_source,
           "refused": p.refused or ""}
    if e is not None:
        size = e.size
        row.update({"speed_kmh": f"{e.train.speed_mps * 3.6:.4f}", "speed_estimated": str(e.train.estimated).lower(),
                    "train_score": "" if e.train.score is None else f"{e.train.score:.3f}",
                    "detection_score": f"{e.detection.score:.3f}", "rssi_present": str(e.rssi_present).lower(),
                    "position_m": "" if e.position_m is None else f"{e.position_m:.4f}",
                    "position_sigma_m": "" if e.position_sigma_m is None else f"{e.position_sigma_m:.4f}",
                    "kind": e.kind or ""})
        if size is not None:
            row.update({"depth_mm": f"{1000 * size.depth_m:.4f}", "depth_min_mm": f"{1000 * size.depth_range_m[0]:.4f}",
                        "depth_max_mm": f"{1000 * size.depth_range_m[1]:.4f}",
                        "depth_resolved": str(size.depth_resolved).lower(), "length_mm": f"{1000 * size.length_m:.2f}",
                        "length_min_mm": f"{1000 * size.length_range_m[0]:.2f}",
                        "length_max_mm": f"{1000 * size.length_range_m[1]:.2f}"})
    return row


def plot_trend(path: Path, result: ManyPasses) -> None:
    """trend.png (module doc)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f, t = result.fused, result.trend
    when = [datetime.fromtimestamp(q.time_s, tz=timezone.utc) for q in f.at_fused]
    depth = np.array([1000.0 * q.size.depth_m for q in f.at_fused])
    lo = np.array([1000.0 * q.size.depth_range_m[0] for q in f.at_fused])
    hi = np.array([1000.0 * q.size.depth_range_m[1] for q in f.at_fused])
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    ax.errorbar(when, depth, yerr=[depth - lo, hi - depth], fmt="o", capsize=4,
                label="each pass at the fused position (median, 95 % range)")
    if t is not None:
        ts = np.linspace(t.t_first_s, t.t_last_s, 50)
        ax.plot([datetime.fromtimestamp(x, tz=timezone.utc) for x in ts], 1000.0 * t.depth_at(ts), "-",
                label=f"fitted: {1000 * t.rate_m_per_s * DAY_S:+.3f} +- {1000 * t.rate_sigma_m_per_s * DAY_S:.3f} mm/day")
        grows = "growing" if t.growing else "not shown to grow"
        title = f"{f.kind} at x = {f.position_m:.3f} m: {grows} (one-sided p = {t.p_value:.2g}, alpha {t.alpha:g})"
    else:
        title = f"{f.kind} at x = {f.position_m:.3f} m: {result.trend_note}"
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("pass time (UTC)")
    ax.set_ylabel("depth (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.autofmt_xdate()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(folder: Path, result: ManyPasses, context: str) -> list:
    """report.md, passes.csv and (where the fused estimate has the passes' depths) trend.png into
    ``folder`` (prepared by the caller); ``context``: the scenario and the model, in words.
    Returns the paths written, report.md last."""
    folder = Path(folder)
    written = []
    with open(folder / "passes.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
        w.writeheader()
        for p in result.passes:
            w.writerow(csv_row(p))
    written.append(folder / "passes.csv")
    have_depths = result.fused is not None and bool(result.fused.at_fused)
    if have_depths:
        plot_trend(folder / "trend.png", result)
        written.append(folder / "trend.png")
    lines = ["# Many passes of one bridge: the RSSI finder's report", "", context, "",
             f"{len(result.inspected)} of {len(result.passes)} passes inspected.", "", "## The passes", ""]
    lines += _markdown_table(COLUMNS, [pass_cells(p) if p.estimate is not None
                                       else [p.label, p.time_text, f"refused: {p.refused}"] for p in result.passes])
    lines += ["", "Speed: estimated from the deck accelerations, or given (--train-given); train score: the "
              "kinematics fit's score; detection score: the first stage's, against the threshold below; depth "
              "and length: medians with the shortest ranges holding 95 %; a depth whose range spans more than "
              f"a factor {RESOLVED_RANGE_RATIO:g} is marked unresolved (a cavity the wheel flies over gives nearly "
              "the same response at any greater depth: its depth is bounded from below only).", "", "## Verdict", ""]
    if result.fused is not None:
        lines += [fused_words(result) + ".", ""]
        if have_depths:
            lines += ["Each pass at the fused position:", ""] + _markdown_table(AT_FUSED_COLUMNS, at_fused_cells(result))
            lines += [""]
        lines += [trend_words(result) + ".", ""]
        if have_depths:
            lines += ["![each pass's depth at the fused position against time](trend.png)", ""]
    (folder / "report.md").write_text("\n".join(lines))
    written.append(folder / "report.md")
    return written
