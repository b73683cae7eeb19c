"""The figures behind the findings' explanations (ttbi_studies.paper_explanations), per bridge family:

- ``f11c_force_band_<family>.png``: the RSSI's force change and the deck's answer against speed
  (the means over the places: raw peak change, change low-passed at the deck's band, unloading
  impulse), the RSSI's part of the deck acceleration against the band-limited and against the raw
  change over every grid case, and the effect on the peak against speed for each RSSI length at L/4;
- ``mode2_places_<family>.png``: at the model's own mode-2 speed and with f2 at the paper's 20 Hz,
  per RSSI place the effect on the peak and the mode-2 band of the RSSI's part, beside
  |sin(2 pi x / L)| (mode 2's shape) scaled to that band's largest value;
- ``f12_interface_<family>.png``: the smooth runs' largest train-induced force per ballast-deck
  connection along the deck (the family's model and the ablation's variants), and every interface
  force definition's largest increase over the grid beside the paper's +15 %.

Data in SI units from results.json; forces drawn in kN.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import paper_studies as ps


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_f11c(r: dict, path: Path, title: str) -> None:
    """The F11c figure (module doc) of one family's results."""
    import matplotlib.pyplot as plt

    g = r["f11c_grid"]
    fig, axes = plt.subplots(2, 2, figsize=(13, 9))
    ax, ax2, ax3, ax4 = axes.ravel()
    by = r["f11c_mean_by_speed"]
    v = np.array([float(k) for k in by])
    fc = r["f11c_force_band_Hz"]
    ax.plot(v, [by[k]["raw_N"] / 1e3 for k in by], "o-", color="C3", label="raw peak force change")
    ax.plot(v, [by[k]["lowpass_N"] / 1e3 for k in by], "s-", color="C0", label=f"load change low-passed at {fc:g} Hz")
    ax.set_xlabel("train speed (km/h)")
    ax.set_ylabel("force change (kN)")
    ax.set_yscale("log")
    axr = ax.twinx()
    axr.plot(v, [by[k]["part_mps2"] for k in by], "^--", color="k", label="RSSI's part of the deck acceleration")
    axr.set_ylabel("deck acceleration (m/s²)")
    axr.set_yscale("log")
    lines = ax.get_lines() + axr.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], fontsize=7, loc="lower left")
    ax.set_title(f"{1e3 * r['f11c_base_length_m']:.0f} mm x 1.5 mm cavity: means over the RSSI places", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    speeds = np.array(g["speeds_kmh"], float)
    for a, key, label, corr in ((ax2, "lowpass_N", f"load change low-passed at {fc:g} Hz (kN)",
                                 r.get("f11c_place_corr_part_lowpass_min")),
                                (ax3, "raw_N", "raw peak force change (kN)", r.get("f11c_place_corr_part_raw_max"))):
        x = np.array(g[key], dtype=float) / 1e3
        y = np.array(g["part_mps2"], dtype=float)
        c = np.broadcast_to(speeds, x.shape)
        ends = np.array([p <= 0.0 or p >= ps.SPAN_M for p in g["places_m"]])
        sc = a.scatter(x[~ends].ravel(), y[~ends].ravel(), c=c[~ends].ravel(), cmap="viridis", s=18,
                       vmin=speeds.min(), vmax=speeds.max(), label="RSSI inside the span")
        if ends.any():
            a.scatter(x[ends].ravel(), y[ends].ravel(), c=c[ends].ravel(), cmap="viridis", s=30, marker="x",
                      vmin=speeds.min(), vmax=speeds.max(), label="RSSI over a bridge end")
            a.legend(fontsize=7)
        a.set_xlabel(label)
        a.set_ylabel("RSSI's part of the deck acceleration (m/s²)")
        a.set_title(f"every grid case; at each place over the speeds r {'>=' if key == 'lowpass_N' else '<='} "
                    f"{corr:+.2f}" if corr is not None else "every grid case", fontsize=9)
        a.grid(alpha=0.3)
        fig.colorbar(sc, ax=a, label="speed (km/h)")
    for length, n in sorted((r.get("f11c_by_length") or {}).items(), key=lambda kv: float(kv[0])):
        ax4.plot(n["speeds_kmh"], n["effect_mps2"], "o-", label=f"{float(length) * 1e3:.0f} mm")
    ax4.axhline(0.0, color="k", lw=0.6)
    ax4.set_xlabel("train speed (km/h)")
    ax4.set_ylabel("RSSI effect on the max deck acceleration (m/s²)")
    ax4.set_title(f"RSSI at L/4, 1.5 mm deep, by length (l* = 115 mm)", fontsize=9)
    ax4.legend(fontsize=7)
    ax4.grid(alpha=0.3)
    fig.suptitle(f"F11c: what the deck feels of the RSSI's force change; {title}", fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def plot_mode2(r: dict, path: Path, title: str) -> None:
    """The F11a/b figure (module doc) of one family's results."""
    import matplotlib.pyplot as plt

    studies = [(k, r[k]) for k in ("mode2", "mode2_paper_f2") if r.get(k)]
    fig, axes = plt.subplots(1, len(studies), figsize=(6.5 * len(studies), 4.8), squeeze=False)
    for ax, (key, m) in zip(axes[0], studies):
        places = np.array([float(p) for p in m["by_place"]])
        eighths = places * 8 / ps.SPAN_M
        effect = np.array([m["by_place"][p]["effect_mps2"] for p in m["by_place"]])
        mode2 = np.array([m["by_place"][p]["part_band_max_mps2"]["mode_2"] for p in m["by_place"]])
        ax.bar(eighths - 0.2, effect, width=0.4, color="C1", label="effect on the max deck acceleration")
        ax.set_ylabel("effect on the peak (m/s²)")
        ax.set_xlabel("RSSI place (span eighths)")
        axr = ax.twinx()
        axr.bar(eighths + 0.2, mode2, width=0.4, color="C0", label="mode-2 band of the RSSI's part")
        xs = np.linspace(0, 8, 161)
        axr.plot(xs, np.abs(np.sin(2 * np.pi * xs / 8)) * mode2.max(), "k--", lw=0.8, label="|sin 2πx/L| (mode 2)")
        axr.set_ylabel("mode-2 band (m/s²)")
        axr.set_ylim(0, 1.15 * mode2.max())
        bars = [c for c in ax.containers] + [c for c in axr.containers] + axr.get_lines()
        ax.legend(bars, [b.get_label() for b in bars], fontsize=7, loc="upper left")
        what = "own mode-2 speed" if key == "mode2" else f"f2 moved to {m['frequencies_Hz'][1]:.1f} Hz"
        ax.set_title(f"{what}: {m['speed_kmh']:g} km/h = 2.5 m x f2; smooth peak {m['smooth_peak_mps2']:.3f} m/s²",
                     fontsize=9)
        ax.set_xticks(eighths)
        ax.set_xticklabels([f"{e:g}/8" for e in eighths])
        ax.grid(alpha=0.3)
    fig.suptitle(f"F11a/b: the RSSI's place at the 2.5 m / T2 resonance; {title}", fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def plot_f12(r: dict, path: Path, title: str) -> None:
    """The F12 figure (module doc) of one family's results."""
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(14, 5), gridspec_kw={"width_ratios": [1.2, 1]})
    abl = r.get("f12_ablation") or {}
    for variant, entry in abl.items():
        prof = entry["smooth"]
        name = {"base": "the family's deck", "stiff_deck": "a deck that does not bend",
                "shear_at_bridge_ends": "ballast shear across the ends " + ("on" if entry.get("shear_at_bridge_ends")
                                                                            else "off")}.get(variant, variant)
        ax.plot(prof["x_m"], np.array(prof["force_N"]) / 1e3, "o-", ms=3,
                label=f"{name} (end / midspan {prof['end_over_midspan']:.2f})")
    speed = next(iter(abl.values()))["speed_kmh"] if abl else None
    ax.set_xlabel("connection position x (m)")
    ax.set_ylabel("largest train-induced force in the connection (kN)")
    ax.set_title(f"smooth rail{f', {speed:g} km/h' if speed else ''}: the ablation", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    defs = r.get("f12_definitions") or {}
    labels = [d["what"] for d in defs.values()]
    inc = [100 * d["increase"] for d in defs.values()]
    y = np.arange(len(labels))
    ax2.barh(y, inc, color=["C2" if abs(i / 15.0 - 1) <= 0.2 else "C7" for i in inc])
    ax2.axvline(15.0, color="k", ls="--", lw=1, label="paper: +15 %")
    ax2.axvspan(12.0, 18.0, color="k", alpha=0.08, label="within 20 %")
    ax2.set_yticks(y)
    ax2.set_yticklabels(labels, fontsize=7)
    ax2.set_xlabel("largest increase over the smooth rail, over the grid (%)")
    ax2.set_title("interface force definitions", fontsize=9)
    ax2.grid(alpha=0.3, axis="x")
    ax2.legend(fontsize=7)
    fig.suptitle(f"F12: the ballast-deck interface force; {title}", fontsize=10)
    fig.tight_layout()
    _save(fig, path)
