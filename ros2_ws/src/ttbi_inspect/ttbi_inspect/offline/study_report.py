"""The finder's study report: report.md and its plots (evaluate.py's results, study_metrics.py's figures)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ttbi_common.machine import describe_machine

from ..estimator import size


def _f(v, digits=3, scale=1.0):
    return "-" if v is None else f"{scale * v:.{digits}f}"


def _pct(v):
    return "-" if v is None else f"{100 * v:.0f} %"


def _resolved(m: dict) -> str:
    """'5 of 16, 9 / 18 %, 100 %': the sized defects whose depth is resolved, their depth error and
    how many hold the truth in their range."""
    share = m.get("depth_resolved_share")
    if share is None:
        return "-"
    n = round(share * m["sized"])
    if n == 0:
        return f"0 of {m['sized']}"
    return (f"{n} of {m['sized']}, {_f(m['depth_resolved_error_median_pct'], 0)} / "
            f"{_f(m['depth_resolved_error_p90_pct'], 0)} %, {_pct(m['depth_resolved_in_range'])}")


def category_table(figures: dict) -> list:
    rows = ["| category | passes (defect / free) | refused | detected | false alarms | position error median / p90 / max (m) "
            "| depth error median / p90 | true depth in its 95 % range | depth resolved: share, error median / p90, "
            "in range | kind right | speed error p90 (mid-pass) "
            "| leading axle error p90 / max (m) |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, m in figures["categories"].items():
        det = "-" if m["detection_rate"] is None else f"{m['detected']} ({100 * m['detection_rate']:.0f} %)"
        rows.append(f"| {name} | {m['defect_cases']} / {m['defect_free_cases']} | {m['refused']} | {det} "
                    f"| {m['false_alarms']} | {_f(m['position_error_median_m'])} / {_f(m['position_error_p90_m'])} / "
                    f"{_f(m['position_error_max_m'])} | {_f(m['depth_error_median_pct'], 0)} / "
                    f"{_f(m['depth_error_p90_pct'], 0)} % | {_pct(m['depth_in_range'])} | {_resolved(m)} "
                    f"| {_pct(m['kind_correct'])} "
                    f"| {_f(m['speed_error_p90_pct'], 3)} % | {_f(m['x0_error_p90_m'])} / {_f(m['x0_error_max_m'])} |")
    return rows


def many_table(f: dict) -> list:
    return ["| question | result |", "|---|---|",
            f"| sets of 10 passes of a 0.2 mm x 80 mm cavity found (pool of {f['shallow_pool']} passes) "
            f"| {f['shallow_found']} of {f['shallow_sets']} ({_pct(f['shallow_found_rate'])}) |",
            f"| defect-free sets of 10 with a false alarm (pool of {f['free_pool']} passes) "
            f"| {f['free_false_alarms']} of {f['free_sets']} (largest fused score {_f(f['free_max_score'], 2)}) |",
            f"| a cavity deepening 0.3 -> 0.9 mm over 20 passes, a day apart: rate (true "
            f"{_f(f['growing_true_rate_mm_per_day'], 4)} mm/day) | {_f(f['growing_rate_mm_per_day'], 4)} +- "
            f"{_f(f['growing_rate_sigma_mm_per_day'], 4)} mm/day, growing: {f['growing_growing']} "
            f"(p = {_f(f['growing_p_value'], 4)}) |",
            f"| the same passes of a constant 0.6 mm cavity | {_f(f['constant_rate_mm_per_day'], 4)} +- "
            f"{_f(f['constant_rate_sigma_mm_per_day'], 4)} mm/day, growing: {f['constant_growing']} "
            f"(p = {_f(f['constant_p_value'], 4)}) |"]


def write(out: Path, meta: dict, figures: dict, run: dict, cats: list) -> None:
    """report.md and the plots in ``out``."""
    lines = ["# The RSSI finder on held-out twin passes", "",
             f"Command: `{meta['command']}` ({meta['where']}) on {describe_machine()}, {meta['date_utc']} UTC: "
             f"{meta['wall_s'] / 60:.1f} min (the passes {meta['wall_passes_s'] / 60:.1f} min); load average "
             f"{meta['load_average_before'][0]:.1f} before, {meta['load_average_after'][0]:.1f} after.", "",
             "Every pass is a twin run the finder never saw (seeds of their own), with sensor noise of 0.005-0.05 "
             "m/s² and a long-wave rail profile the finder does not know; each is inspected with the finder "
             "model made for its train and bridge. Position errors are of the detected defects; depth errors "
             "of those sized, and of those whose depth the finder calls resolved (its 95 % range within a "
             f"factor {size.RESOLVED_RANGE_RATIO:g}: a cavity the wheel flies over is not, its depth bounded from "
             "below only); the speed's error at mid-pass and the leading axle's at t = 0 over every pass.", "",
             "## Single passes", ""] + category_table(figures) + [""]
    if figures.get("many"):
        lines += ["## Many passes", "", "The calibrated deck with one car, all seven 1/8-point stations (one "
                  "installation), the speed told up to 2 % off (offline/fusion_study.py).", ""] + many_table(figures["many"])
        lines += ["", "![trend](trend.png)", ""]
    lines += ["![position](position_error.png)", "", "![depth](depth.png)", ""]
    (out / "report.md").write_text("\n".join(lines))
    plots(out, run, cats)


def plots(out: Path, run: dict, cats: list) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    results = run["results"]
    names = [c.name for c in cats]
    errs = [[abs(r["estimate"]["position_m"] - r["case"]["rssi"]["position_m"]) for r in results
             if r["case"]["category"] == n and r["estimate"] and r["case"]["rssi"] and r["estimate"]["rssi_present"]]
            for n in names]
    fig, ax = plt.subplots(figsize=(8, 0.35 * len(names) + 1.5))
    for i, e in enumerate(errs):
        ax.plot(np.maximum(e, 1e-4), np.full(len(e), i), "o", ms=3, alpha=0.7)
    ax.set_yticks(range(len(names)), names, fontsize=7)
    ax.set_xscale("log")
    ax.axvline(0.05, color="k", lw=0.6, ls="--")
    ax.set_xlabel("position error of the detected defects (m)")
    fig.tight_layout()
    fig.savefig(out / "position_error.png", dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, cars in zip(axes, (1, 3)):
        for k, cat in enumerate(c for c in cats if c.cars == cars and c.bridge_off is None and not c.acceleration_mps2):
            sel = [r for r in results if r["case"]["category"] == cat.name and r["estimate"] and r["case"]["rssi"]
                   and r["estimate"].get("depth_m") is not None]
            x = np.array([abs(r["case"]["rssi"]["amplitude_m"]) for r in sel]) * 1e3
            y = np.array([r["estimate"]["depth_m"] for r in sel]) * 1e3
            rng = np.array([r["estimate"]["depth_range_m"] for r in sel]).reshape(-1, 2) * 1e3
            resolved = np.array([size.depth_is_resolved(r) for r in rng], dtype=bool)
            for keep, face, label in ((resolved, f"C{k}", cat.name), (~resolved, "none", None)):
                if keep.any():
                    ax.errorbar(x[keep], y[keep], yerr=[y[keep] - rng[keep, 0], rng[keep, 1] - y[keep]], fmt="o",
                                ms=3, lw=0.5, label=label, color=f"C{k}", mfc=face)
        ax.plot([0, 1.5], [0, 1.5], "k--", lw=0.8)
        ax.set_xlabel("true depth (mm)")
        ax.set_title(f"{cars} car{'s' if cars > 1 else ''}")
        ax.legend(fontsize=6)
    axes[0].set_ylabel("estimated depth (mm), 95 % range; open: unresolved")
    fig.tight_layout()
    fig.savefig(out / "depth.png", dpi=110)
    plt.close(fig)
    many = run.get("many")
    if many:
        fig, ax = plt.subplots(figsize=(7, 4))
        for k, name in enumerate(("growing", "constant")):
            per = many[name]["fused"].get("per_pass_at_fused_position") or []
            if not per:
                continue
            t = np.array([p["time_s"] for p in per]) / 86400.0
            d = np.array([p["depth_m"] for p in per]) * 1e3
            lo_hi = np.array([p["depth_range_m"] for p in per]) * 1e3
            ax.errorbar(t, d, yerr=[d - lo_hi[:, 0], lo_hi[:, 1] - d], fmt="o", ms=3, lw=0.5, color=f"C{k}",
                        label=f"{name}: each pass's depth at the fused position (95 % range)")
            tr = many[name]["trend"]
            if tr:
                tt = np.array([tr["t_first_s"], tr["t_last_s"]]) / 86400.0
                ax.plot(tt, 1e3 * np.array([tr["depth_first_m"], tr["depth_last_m"]]), color=f"C{k}",
                        label=f"{name}: trend {1e3 * tr['rate_m_per_day']:+.4f} mm/day, p = {tr['p_value_growth']:.2g}")
        ax.set_xlabel("pass time (days)")
        ax.set_ylabel("depth (mm)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "trend.png", dpi=110)
        plt.close(fig)
