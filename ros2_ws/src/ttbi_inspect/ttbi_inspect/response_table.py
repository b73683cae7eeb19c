"""The twin's defect response over depth, length and speed, relative to the template: the table the
second stage reads the depth and the length from (docs/inspect.md, "Depth and length").

    python -m ttbi_inspect.response_table [--workers N | --scheduler ADDR] [--output FILE]

For every kind (cavity, bulge) and speed v, length l and depth d of its grid (``GRIDS``), the
calibrated bridge with the one-car train is run with that RSSI at
``REFERENCE_X_M`` (all seven 1/8-point stations, 1 kHz), the defect-free pass S taken off and
band-passed (detect.bandpassed): D(v, kind, l, d). The template pass of the second stage
(locate.TEMPLATE_DEPTH_M x locate.TEMPLATE_LENGTH_M of the same kind) gives D_T(v, kind) the
same way. Stored is what the second stage measures on a pass: the least-squares scale of
D(v, kind, l, d) on D_T(v, kind) at its best shift, in each sub-band of ``locate.SUB_BANDS_HZ``
(the low band carries the strike's size, the high band its length: a cosine dip of length l
struck at speed v excites up to about v / l). The scale depends on the defect's depth and length
through the wheel-rail contact (a wheel flies over a short deep cavity), not on where the defect
is or which stations see it: for one pass the deck's response to the impact force is linear,
the same transfer for the template and the defect (the floor this leaves is measured on the
tuning set, locate.SCALE_FLOOR).

Written to ``TABLE_FILE`` (JSON) in the package, read by locate.py.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

GRIDS = {
    "cavity": {"speeds_kmh": (60.0, 90.0, 130.0, 200.0), "lengths_m": (0.020, 0.030, 0.050, 0.080, 0.130, 0.200),
               "depths_m": (0.1e-3, 0.3e-3, 0.7e-3, 1.5e-3)},
    "bulge": {"speeds_kmh": (60.0, 130.0, 200.0), "lengths_m": (0.020, 0.050, 0.110, 0.200),
              "depths_m": (0.1e-3, 0.4e-3, 1.5e-3)},
}
"""The grids of the table, per kind. The bulge's is coarser: the wheel follows a bulge's rising
flank at every depth and length (no flight over it), so its response grows smoothly with both
(on the twin at 140 km/h, 5 m: scale 1.0-3.3 between 0.3 and 1 mm, 20 and 200 mm)."""
KINDS = ("cavity", "bulge")
REFERENCE_X_M = 5.0
TABLE_FILE = Path(__file__).with_name("response_table.json")
FIT_HALF_WIDTH_S = 0.003


def _base(speed_kmh: float) -> dict:
    from . import cases, twin_runs
    return twin_runs.variant(cases.inspection_base(), speed_kmh=speed_kmh)


def _sign(kind: str) -> float:
    return -1.0 if kind == "cavity" else 1.0


def _run(speed_kmh: float, kind: str, length_m: float, depth_m: float):
    from . import twin_runs
    return twin_runs.run_accel(twin_runs.variant(_base(speed_kmh), rssi=[{
        "position_m": REFERENCE_X_M, "length_m": length_m, "amplitude_m": _sign(kind) * depth_m}]))


def scales_at(speed_kmh: float, kind: str, lengths=None, depths=None) -> list:
    """The sub-band scales of D(v, kind, l, d) on the template's D_T for every length and depth
    (lengths x depths x bands), from one worker's runs: the defect-free pass, the template and
    each defect."""
    from . import locate, twin_runs
    from .detect import bandpassed
    smooth = twin_runs.run_accel(_base(speed_kmh))
    fs = 1.0 / float(np.median(np.diff(smooth.t_s)))
    d_t = bandpassed(_run(speed_kmh, kind, locate.TEMPLATE_LENGTH_M, locate.TEMPLATE_DEPTH_M).acc_mps2
                     - smooth.acc_mps2, fs)
    out = []
    for length in lengths or GRIDS[kind]["lengths_m"]:
        row = []
        for depth in depths or GRIDS[kind]["depths_m"]:
            d = bandpassed(_run(speed_kmh, kind, length, depth).acc_mps2 - smooth.acc_mps2, fs)
            row.append([float(v) for v in locate.band_scales(d, d_t, fs, FIT_HALF_WIDTH_S)[0]])
        out.append(row)
    return out


def make_table(client) -> dict:
    from . import locate
    keys = [(v, k) for k in KINDS for v in GRIDS[k]["speeds_kmh"]]
    values = client.gather([client.submit(scales_at, v, k, pure=False) for v, k in keys])
    kinds = {k: {**{n: list(g) for n, g in GRIDS[k].items()},
                 "scale": [values[keys.index((v, k))] for v in GRIDS[k]["speeds_kmh"]]} for k in KINDS}
    return {"kinds": kinds, "sub_bands_Hz": [list(b) for b in locate.SUB_BANDS_HZ], "reference_x_m": REFERENCE_X_M,
            "template": {"depth_m": locate.TEMPLATE_DEPTH_M, "length_m": locate.TEMPLATE_LENGTH_M},
            "made_by": "python -m ttbi_inspect.response_table (the calibrated bridge, one car, 7 stations, 1 kHz)"}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ttbi_inspect.response_table")
    p.add_argument("--workers", type=int)
    p.add_argument("--scheduler")
    p.add_argument("--output", default=str(TABLE_FILE))
    args = p.parse_args(argv)
    from ttbi_studies.execute import dask_client
    t0 = time.perf_counter()
    with dask_client(args.scheduler, args.workers) as client:
        table = make_table(client)
    table["wall_s"] = round(time.perf_counter() - t0, 1)
    Path(args.output).write_text(json.dumps(table, indent=1) + "\n")
    print(f"response_table: {args.output}, {table['wall_s']} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
