"""Figures 11 to 14 of the paper reproduction: the speed x location maps and the RSSI size curves.

Data from ttbi_studies.paper_results (SI units); forces drawn in kN, accelerations in m/s^2.
Critical speeds are those of the loaded bridge (with the track's mass), v = d f_n / k.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import paper_studies as ps


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _edges(values):
    v = np.asarray(values, float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def crit_label(c: dict) -> str:
    d, k, n = c["spacing_m"], c["harmonic"], c["mode"]
    return f"{d:g} m·f{n}" if k == 1 else f"{d:g} m·f{n}/{k}"


def _critical_axis(ax, crit: list) -> None:
    """Critical speeds as dotted lines (white: mode 1, yellow: mode 2) and as labelled ticks on a top axis."""
    for c in crit:
        ax.axvline(c["speed_kmh"], color="w" if c["mode"] == 1 else "yellow", ls=":" if c["harmonic"] == 1 else "-.",
                   lw=1)
    _critical_ticks(ax, crit)


def _critical_ticks(ax, crit: list) -> None:
    """The critical speeds as labelled ticks on a top axis."""
    top = ax.secondary_xaxis("top")
    top.set_xticks([c["speed_kmh"] for c in crit])
    top.set_xticklabels([crit_label(c) for c in crit], rotation=60, fontsize=7, ha="left")


def _heat(fig, ax, g, values, cmap, label, crit, **kw):
    places_8 = np.array(g["places_m"]) / ps.SPAN_M * 8
    m = ax.pcolormesh(_edges(g["speeds_kmh"]), _edges(places_8), values, shading="flat", cmap=cmap, **kw)
    fig.colorbar(m, ax=ax, label=label)
    ax.set_yticks(places_8)
    ax.set_yticklabels([f"{p:g}/8" for p in places_8])
    ax.set_xlabel("train speed (km/h)")
    ax.set_ylabel("RSSI location (span fraction)")
    if crit:
        _critical_axis(ax, crit)


def plot_figure11(g: dict, path: Path, crit: list, title: str) -> None:
    """Max deck acceleration over speed and RSSI location, the RSSI effect, and the curves per location."""
    import matplotlib.pyplot as plt

    fig, (ax, ax3, ax2) = plt.subplots(1, 3, figsize=(20, 6.2), gridspec_kw={"width_ratios": [1.2, 1.2, 1.1]})
    _heat(fig, ax, g, g["acc_mps2"], "viridis", "max deck acceleration, 7 stations (m/s²)", crit)
    ax.set_title("max deck acceleration", fontsize=10, pad=48)
    effect = g["acc_mps2"] - g["smooth_acc_mps2"][None, :]
    _heat(fig, ax3, g, effect, "inferno", "RSSI effect: minus the smooth rail at the same speed (m/s²)", crit)
    ax3.set_title("RSSI effect on the max deck acceleration", fontsize=10, pad=48)
    for i, p in enumerate(g["places_m"]):
        ax2.plot(g["speeds_kmh"], g["acc_mps2"][i], "o-", ms=3, lw=1, label=f"RSSI at {p * 8 / ps.SPAN_M:g}/8")
    ax2.plot(g["speeds_kmh"], g["smooth_acc_mps2"], "k--", lw=2, label="smooth rail")
    for c in crit:
        ax2.axvline(c["speed_kmh"], color="grey" if c["mode"] == 1 else "goldenrod",
                    ls=":" if c["harmonic"] == 1 else "-.", lw=0.8)
    if crit:
        _critical_ticks(ax2, crit)
    ax2.set_xlabel("train speed (km/h)")
    ax2.set_ylabel("max deck acceleration (m/s²)")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7, ncol=2)
    fig.suptitle(f"Fig. 11: {title}. Critical speeds v = d·f_n/k of the loaded bridge (top axes; grey/white: "
                 "mode 1, yellow: mode 2; dash-dot: harmonics k > 1)", fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def plot_figure12(g: dict, path: Path, title: str) -> None:
    """The largest ballast-deck connection force (kN) and its increase over the smooth rail (%)."""
    import matplotlib.pyplot as plt

    for key, what in (("local_train_N", "largest single ballast-deck connection force, train-induced"),
                      ("local_N", "largest single ballast-deck connection force"),
                      ("interface_N", "deck total ballast-bridge force, incl. track weight")):
        if np.isfinite(g[key]).any():
            break
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(14, 5.2))
    _heat(fig, ax, g, g[key] / 1e3, "magma", f"{what} (kN)", [])
    ax.set_title(f"Fig. 12: {what}", fontsize=9)
    inc = 100 * (g[key] / g[f"smooth_{key}"][None, :] - 1)
    lim = float(np.nanmax(np.abs(inc))) if np.isfinite(inc).any() else 1.0
    _heat(fig, ax2, g, inc, "coolwarm", "increase over the smooth rail at the same speed (%)", [], vmin=-lim, vmax=lim)
    ax2.set_title("RSSI effect on that force", fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def _mark_max(ax, x, y, fmt):
    k = int(np.argmax(y))
    ax.plot([x[k]], [y[k]], "o", ms=11, mfc="none", mec="k")
    ax.annotate(fmt.format(x=x[k], y=y[k]), (x[k], y[k]), textcoords="offset points", xytext=(8, 6), fontsize=8)


def _size_curves(ax, ax2, d: dict) -> tuple:
    """The curves of an RSSI size study (Figures 13 and 14): the max deck acceleration over the stations
    and at midspan (left), the max wheel-rail force (right). Returns x (mm), acc (m/s^2), force (kN)."""
    x = np.array([r["value"] for r in d["rows"]]) * 1e3
    acc = np.array([r["acc_mps2"] for r in d["rows"]])
    force = np.array([r["force_N"] for r in d["rows"]]) / 1e3
    ax.plot(x, acc, "o-", label="max over the 7 stations")
    ax.plot(x, [r["acc_mid_mps2"] for r in d["rows"]], "s--", ms=4, label="midspan")
    ax2.plot(x, force, "o-", color="C3", label="ours")
    return x, acc, force


def _smooth_lines(ax, ax2, d: dict, label: str) -> None:
    """The smooth rail's acceleration and force as horizontal lines, where the study has its run."""
    if d.get("smooth") is not None:
        ax.axhline(d["smooth"]["acc_mps2"], color="k", ls=":", label=label)
        ax2.axhline(d["smooth"]["force_N"] / 1e3, color="k", ls=":", label=label)


def _finish_size_figure(fig, ax, ax2, path: Path, suptitle: str) -> None:
    ax.set_ylabel("max deck acceleration (m/s²)")
    ax2.set_ylabel("max wheel-rail force (kN)")
    fig.suptitle(suptitle, fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def plot_figure13(d: dict, path: Path, title: str, radius_m: float = 0.45, follow_m: float | None = None) -> None:
    """Max deck acceleration and wheel-rail force against the RSSI length (log axis), maxima marked."""
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 4.8))
    x, acc, force = _size_curves(ax, ax2, d)
    _mark_max(ax, x, acc, "max {y:.3f} m/s² at {x:g} mm")
    _mark_max(ax2, x, force, "max {y:.1f} kN at {x:g} mm")
    _smooth_lines(ax, ax2, d, "smooth rail")
    for a in (ax, ax2):
        a.axvline(radius_m * 1e3, color="grey", ls="--", lw=0.8, label="l = R = 450 mm")
        if follow_m:
            a.axvline(follow_m * 1e3, color="C2", ls="-.", lw=0.8, label=f"l* = π√(2AR) = {follow_m * 1e3:.0f} mm")
        a.set_xscale("log")
        a.set_xlabel("RSSI length (mm, log axis)")
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=7)
    _finish_size_figure(fig, ax, ax2, path,
                        f"Fig. 13: RSSI length (0.5 mm deep cavity, midspan, 100 km/h); {title}")


def plot_figure14(d: dict, path: Path, title: str) -> None:
    """Max deck acceleration and wheel-rail force against the RSSI amplitude; the zero-amplitude case,
    the smooth rail and the paper's three values marked."""
    import matplotlib.pyplot as plt

    P = ps.PAPER
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 4.8))
    _size_curves(ax, ax2, d)
    zero = [r for r in d["rows"] if abs(r["value"]) < 1e-12]
    if zero:
        ax.plot([0.0], [zero[0]["acc_mps2"]], "D", ms=9, mfc="none", mec="C2", label="A = 0 (an RSSI of height 0)")
        ax2.plot([0.0], [zero[0]["force_N"] / 1e3], "D", ms=9, mfc="none", mec="C2", label="A = 0 (an RSSI of height 0)")
    _smooth_lines(ax, ax2, d, "smooth rail (no RSSI)")
    amps = [-0.8, 0.0, 0.8]
    ax.plot(amps, [P["fig14_acc_cavity_mps2"], P["fig14_acc_smooth_mps2"], P["fig14_acc_bulge_mps2"]], "k*", ms=11,
            label="paper")
    ax2.plot(amps, [P["fig14_force_cavity_N"] / 1e3, P["fig14_force_smooth_N"] / 1e3, P["fig14_force_bulge_N"] / 1e3],
             "k*", ms=11, label="paper")
    for a in (ax, ax2):
        a.set_xlabel("RSSI amplitude (mm; cavity < 0 < bulge)")
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    _finish_size_figure(fig, ax, ax2, path, f"Fig. 14: RSSI amplitude (60 mm long, midspan, 100 km/h); {title}")
