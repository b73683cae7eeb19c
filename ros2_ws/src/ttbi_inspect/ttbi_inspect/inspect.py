"""Inspect one train pass: is there an RSSI on the span, where, how deep (docs/inspect.md).

    python -m ttbi_inspect.inspect BAG [--scenario S | --speed-kmh V --axles=X0,X1,... --span-m L]
                                   [--no-refine] [--json OUT]

BAG: a rosbag2/MCAP bag with /ttbi/bridge/accel/<station> (sensor_msgs/Imu; two or more
stations, sample rate >= 500 Hz). The scenario (a YAML file or a bundled name) gives the train's
speed and axle positions at t = 0 of the bag, the span and the bridge model for the second
stage; without it, --speed-kmh, --axles=... (m, at t = 0; '=' because the positions are
negative) and --span-m give what the first stage
needs and the second stage is skipped. Prints the estimate as JSON (and writes it to OUT).
Exit 0 on an answer (defect or none), 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ttbi_common.scenario import ScenarioError

from . import detect, locate, twin_runs
from .measurement import Measurement, read_bag

FALSE_ALARM_NOTE = ("threshold from defect-free twin runs with sensor noise (python -m ttbi_inspect.tune); "
                    "docs/inspect.md states the false-alarm rate measured on held-out runs")


def first_stage_sigma_m(det: detect.Detection) -> float:
    """Half-width (m) of the comb peak at half its height over the median: the first stage's
    position uncertainty (at least the grid step)."""
    z, x = det.comb, det.x_grid_m
    i = int(np.argmax(z))
    half = 0.5 * z[i]
    lo, hi = i, i
    while lo > 0 and z[lo - 1] >= half:
        lo -= 1
    while hi < z.size - 1 and z[hi + 1] >= half:
        hi += 1
    return float(max(0.5 * (x[hi] - x[lo]), detect.GRID_STEP_M))


def analyse(meas: Measurement, speed_mps: float, axle_x0_m, span_m: float, base: dict | None = None,
            refine: bool = True, run=twin_runs.run_accel) -> dict:
    """The estimate for one pass as a JSON-ready dict (both stages; the second only with a
    base scenario, when the first finds an RSSI). With a base scenario, the twin's defect-free
    pass is taken off the measurement first (its deck ringing at sleeper passing scored up to 20
    on defect-free tuning passes at 100 km/h and low noise, 3.5-5 once taken off)."""
    smooth = None
    if base is not None:
        smooth = locate.smooth_response(meas.t_s, meas.stations, base, speed_mps * 3.6, run)
    excess = meas.acc_mps2 if smooth is None else meas.acc_mps2 - smooth
    det = detect.detect(meas.t_s, excess, speed_mps, np.asarray(axle_x0_m, dtype=float), span_m)
    out = {"rssi_present": det.present, "score": round(det.score, 3), "threshold": det.threshold,
           "threshold_note": FALSE_ALARM_NOTE,
           "first_stage": {"position_m": det.x_m, "position_sigma_m": first_stage_sigma_m(det)},
           "position_m": None, "position_sigma_m": None, "kind": None, "depth_m": None,
           "depth_sigma_m": None, "depth_range_m": None, "length_m": None, "length_range_m": None,
           "stations": meas.stations, "sample_rate_Hz": round(meas.sample_rate_hz, 3),
           "speed_kmh": round(speed_mps * 3.6, 6), "axles": len(axle_x0_m), "span_m": span_m,
           "twin_background": smooth is not None}
    if not det.present:
        return out
    out["position_m"], out["position_sigma_m"] = det.x_m, out["first_stage"]["position_sigma_m"]
    if base is None or not refine:
        return out
    ref = locate.refine(meas.t_s, meas.acc_mps2, meas.stations, det.x_m, base, speed_mps * 3.6, run=run,
                        smooth=smooth)
    out.update({"position_m": ref.x_m, "position_sigma_m": ref.x_sigma_m, "kind": ref.kind,
                "depth_m": ref.depth_m, "depth_sigma_m": ref.depth_sigma_m, "depth_range_m": list(ref.depth_range_m),
                "length_m": ref.length_m, "length_range_m": list(ref.length_range_m),
                "second_stage": {"position_sigma_stat_m": ref.x_sigma_stat_m, "scale": ref.scale, "band_scales": ref.band_scales, "band_sigmas": ref.band_sigmas,
                                 "noise_sigma_mps2": ref.noise_sigma_mps2, "twin_runs": ref.twin_runs + 1,
                                 "size_note": "depth and length: posterior medians on the twin's response table; "
                                              "ranges 2.5-97.5 %; depth_sigma_m half the 16-84 % interval"}})
    return out


def _parse_axles(text: str) -> list:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ScenarioError("--axles", text, "comma-separated axle positions at t = 0 in m") from None
    if not values:
        raise ScenarioError("--axles", text, "at least one axle position (m)")
    return values


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m ttbi_inspect.inspect", description=__doc__.split("\n\n")[0])
    p.add_argument("bag")
    p.add_argument("--scenario", help="scenario YAML or bundled name: train, span and bridge model")
    p.add_argument("--speed-kmh", type=float, help="train speed (km/h), without --scenario")
    p.add_argument("--axles", help="axle positions at t = 0 of the bag (m, comma-separated), without --scenario")
    p.add_argument("--span-m", type=float, help="span length (m), without --scenario")
    p.add_argument("--no-refine", action="store_true", help="first stage only")
    p.add_argument("--json", help="write the estimate to this file")
    return p


def _inputs(args):
    if args.scenario is not None:
        base = twin_runs.base_scenario(args.scenario)
        speed, axles = twin_runs.axle_layout(base)
        if args.speed_kmh is not None:
            speed = args.speed_kmh / 3.6
        return base, speed, list(axles), float(base["bridge"]["length_m"])
    if args.speed_kmh is None or args.axles is None or args.span_m is None:
        raise ScenarioError("--scenario", None, "a scenario, or all of --speed-kmh, --axles and --span-m")
    if not 1.0 <= args.speed_kmh <= 500.0:
        raise ScenarioError("--speed-kmh", args.speed_kmh, "a train speed in [1, 500] km/h")
    if not args.span_m > 1.0:
        raise ScenarioError("--span-m", args.span_m, "a span length > 1 m")
    return None, args.speed_kmh / 3.6, _parse_axles(args.axles), float(args.span_m)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        base, speed, axles, span = _inputs(args)
        meas = read_bag(args.bag, base, span)
        out = analyse(meas, speed, axles, span, base, refine=not args.no_refine)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
