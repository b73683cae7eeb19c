"""The figures of the EN 1991-2 HSLM check (PNG): deck acceleration and dynamic amplification
against speed per train with the envelope and the resonant speeds, and the governing pass.

Every function draws one file from the numbers of hslm_results (SI units in; km/h, m/s^2 and
mm on the axes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _colours(n: int) -> list:
    plt = _pyplot()
    cmap = plt.get_cmap("tab10")
    return [cmap(k % 10) for k in range(n)]


def _mark_resonances(ax, curves, colours, y_top: float) -> None:
    """A tick at every resonant speed v_i = n0 D / i of every train, labelled with i."""
    for c, colour in zip(curves, colours):
        for i, v in c.resonances_kmh:
            ax.axvline(v, color=colour, lw=0.6, ls=":", alpha=0.8)
            ax.annotate(f"{c.name} i={i}", (v, y_top), rotation=90, fontsize=6, color=colour, ha="right",
                        va="top", xytext=(-1, 0), textcoords="offset points")


def plot_acceleration(curves: list, env: dict, gov: dict, path: Path, title: str) -> Path:
    """EN 1990 peak deck acceleration against speed: every train, the envelope, the governing
    case, the resonant speeds; the limit as a line when it is within 3x the largest peak,
    written in the legend otherwise."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 5.5))
    colours = _colours(len(curves))
    for c, colour in zip(curves, colours):
        ax.plot(c.speeds_kmh, c.acc_mps2, "-", color=colour, lw=1.2, marker=".", ms=3, label=f"HSLM-{c.name}")
    ax.plot(env["speeds_kmh"], env["acc_mps2"], "k-", lw=2.4, alpha=0.35, label="envelope")
    top = float(np.nanmax(env["acc_mps2"])) if np.any(np.isfinite(env["acc_mps2"])) else 1.0
    limit = gov["limit_mps2"]
    if limit <= 3.0 * top:
        ax.axhline(limit, color="r", lw=1.5, label=f"limit {limit:g} m/s²")
    else:
        ax.plot([], [], " ", label=f"limit {limit:g} m/s² (off the scale)")
    if "speed_kmh" in gov:
        ax.plot([gov["speed_kmh"]], [gov["acc_mps2"]], "k*", ms=14,
                label=f"governing: {gov['train']} at {gov['speed_kmh']:.1f} km/h, {gov['acc_mps2']:.3f} m/s²")
    y_top = max(top, limit if limit <= 3.0 * top else 0.0) * 1.12
    ax.set_ylim(0.0, y_top)
    _mark_resonances(ax, curves, colours, y_top)
    ax.set_xlabel("speed (km/h)")
    ax.set_ylabel("peak deck acceleration, EN 1990 A2 filtered (m/s²)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_amplification(curves: list, env: dict, path: Path, title: str) -> Path:
    """1 + phi'_dyn = max |y_dyn| / max |y_stat| against speed: every train and the envelope."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 5))
    colours = _colours(len(curves))
    for c, colour in zip(curves, colours):
        ax.plot(c.speeds_kmh, c.amplification, "-", color=colour, lw=1.2, marker=".", ms=3, label=f"HSLM-{c.name}")
    ax.plot(env["speeds_kmh"], env["amplification"], "k-", lw=2.4, alpha=0.35, label="envelope")
    ax.axhline(1.0, color="0.5", lw=0.8)
    finite = env["amplification"][np.isfinite(env["amplification"])]
    y_top = float(finite.max()) * 1.08 if finite.size else 2.0
    ax.set_ylim(min(0.9, float(finite.min()) - 0.02) if finite.size else 0.9, y_top)
    _mark_resonances(ax, curves, colours, y_top)
    ax.set_xlabel("speed (km/h)")
    ax.set_ylabel("dynamic amplification 1 + φ'dyn = max|y_dyn| / max|y_stat|")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_governing_pass(t_s, acc_mps2, acc_filtered_mps2, disp_m, station: str, path: Path, title: str) -> Path:
    """The governing pass at its station: raw and EN 1990-filtered deck acceleration, deflection."""
    plt = _pyplot()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    a1.plot(t_s, acc_mps2, color="0.6", lw=0.6, label="as sampled")
    a1.plot(t_s, acc_filtered_mps2, "C3", lw=1.0, label="EN 1990 A2 low-pass")
    a1.set_ylabel(f"deck acceleration at {station} (m/s²)")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.plot(t_s, np.asarray(disp_m) * 1e3, "C0", lw=1.0)
    a2.set_ylabel(f"deflection at {station} (mm, up)")
    a2.set_xlabel("time (s)")
    a2.grid(alpha=0.3)
    a1.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
