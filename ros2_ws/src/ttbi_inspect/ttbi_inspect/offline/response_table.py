"""The twin's defect response over depth, length and speed, relative to the template: the table the
second stage reads the depth and the length from (docs/inspect.md, "Depth and length").

    python -m ttbi_inspect.offline.response_table [--scenario S] [--model IN.json] --output OUT.json
                                                  [--workers N | --scheduler ADDR]

For every kind (cavity, bulge) and speed v, length l and depth d of its grid (``GRIDS``), the
scenario's bridge with its train (default: the bundled model's, the calibrated bridge with the
one-car train) is run with that RSSI at ``REFERENCE_X_M`` (all seven 1/8-point stations, 1 kHz),
the defect-free pass S taken off and band-passed (detect.bandpassed): D(v, kind, l, d). The
template pass of the second stage (the model's template depth and length, of the same kind)
gives D_T(v, kind) the same way. Stored is what the second stage measures on a pass: the
least-squares scale of D(v, kind, l, d) on D_T(v, kind) at its best shift, in each of the model's
sub-bands (the lowest carries the strike's size, the higher ones its length: a cosine dip of
length l struck at speed v excites up to about v / l). The scale depends on the defect's depth
and length through the wheel-rail contact (a wheel flies over a short deep cavity), not on where
the defect is or which stations see it: for one pass the deck's response to the impact force is
linear, the same transfer for the template and the defect (the floor this leaves is measured on
the tuning set: the model's scale_floor, offline/calibrate.py).

Writes a finder model (model/finder_model.py) with these tables, the key of the scenario and the
other values of the model given (``--model``, default the bundled one).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

from ttbi_common.sampling import sample_rate_hz
from ttbi_common.scenario import ScenarioError

from ..estimator import twin_runs
from ..estimator.detect import bandpassed
from ..estimator.locate import band_scales
from ..model.finder_model import (KINDS, FinderModel, ResponseTable, default_model, describe_scenario, load_model,
                                  scenario_key)

GRIDS = {
    "cavity": {"speeds_kmh": (60.0, 75.0, 90.0, 110.0, 130.0, 160.0, 200.0),
               "lengths_m": (0.020, 0.030, 0.050, 0.080, 0.100, 0.130, 0.160, 0.200),
               "depths_m": (0.1e-3, 0.3e-3, 0.7e-3, 1.5e-3)},
    "bulge": {"speeds_kmh": (60.0, 90.0, 130.0, 160.0, 200.0),
              "lengths_m": (0.020, 0.030, 0.050, 0.080, 0.110, 0.150, 0.200),
              "depths_m": (0.1e-3, 0.4e-3, 1.5e-3)},
}
"""The grids of the table, per kind, read between their nodes linearly in log speed, log length and
log depth (size.py). The highest sub-band's scale of a long defect falls steeply with its length
and rises with the speed (a cosine dip of length l struck at v has little above v / l), and a
chord between nodes that far apart lies below such a curve: on a grid of 60-90-130-200 km/h and
80-130-200 mm the table read 42 % low in 225-450 Hz for a 0.2 mm x 180 mm cavity at 100 km/h and
16 % low for 0.64 mm x 184 mm at 123 km/h against the twin's own scales there (at REFERENCE_X_M,
all seven stations), which pulls the second stage towards shorter, deeper cavities. Hence the
nodes every 20-35 % in speed and length: 20 % and 6 % (tests/test_inspect.py checks the table
between its nodes against the twin). The depths
stay few: a long defect's scales grow about in proportion to its depth, which log-log reading
follows; the bulge's depths fewer still, the wheel following a bulge's rising flank at every
depth and length (no flight over it)."""
REFERENCE_X_M = 5.0
"""Where on the span the table's defects are (m)."""
FIT_HALF_WIDTH_S = 0.003
"""The shift search of the table's fits (s): the defect and the template are at the same place."""
SCALE_MIN = 1e-3
"""The least scale stored: in a sub-band where a defect's response has nothing (a 200 mm cavity at
60 km/h above 225 Hz measured -0.03 to +0.01 on the template's) it is stored as SCALE_MIN, since
the table is positive and read in log (size.py); against the scales measured on a pass, whose
standard errors are 0.01 or more, that is nothing too."""


def _sign(kind: str) -> float:
    return -1.0 if kind == "cavity" else 1.0


def _run(base: dict, speed_kmh: float, kind: str, length_m: float, depth_m: float):
    return twin_runs.run_accel(twin_runs.variant(base, speed_kmh=speed_kmh, rssi=[{
        "position_m": REFERENCE_X_M, "length_m": length_m, "amplitude_m": _sign(kind) * depth_m}]))


def scales_at(base: dict, model: FinderModel, speed_kmh: float, kind: str) -> list:
    """The sub-band scales of D(v, kind, l, d) on the template's D_T for every length and depth of
    the kind's grid (lengths x depths x bands), from one worker's runs (scales_of)."""
    return scales_of(base, model, speed_kmh, kind, GRIDS[kind]["lengths_m"], GRIDS[kind]["depths_m"])


def scales_on_template(model: FinderModel, smooth, template_mps2: np.ndarray):
    """acc (m/s^2, samples x stations) -> its sub-band scales on the template's (an array, one per
    ``model.sub_bands_hz``), measured as the second stage measures a pass: each response less the
    twin's defect-free pass ``smooth`` (an AccelRecord), band-passed in the model's band, the
    template's (``template_mps2``) fitted to the defect's at its best shift within
    FIT_HALF_WIDTH_S in each sub-band (locate.band_scales)."""
    fs = sample_rate_hz(smooth.t_s)
    d_t = bandpassed(template_mps2 - smooth.acc_mps2, fs, model.band_hz)

    def scales(acc_mps2: np.ndarray) -> np.ndarray:
        d = bandpassed(acc_mps2 - smooth.acc_mps2, fs, model.band_hz)
        return np.asarray(band_scales(d, d_t, fs, FIT_HALF_WIDTH_S, model.sub_bands_hz)[0], dtype=float)
    return scales


def scales_of(base: dict, model: FinderModel, speed_kmh: float, kind: str, lengths_m, depths_m) -> list:
    """The sub-band scales of D(v, kind, l, d) on the template's D_T for these lengths and depths
    (m; lengths x depths x bands): the defect-free pass, the template and each defect run
    (scales_on_template)."""
    smooth = twin_runs.run_accel(twin_runs.variant(base, speed_kmh=speed_kmh))
    scales = scales_on_template(model, smooth,
                                _run(base, speed_kmh, kind, model.template_length_m, model.template_depth_m).acc_mps2)
    return [[[float(v) for v in scales(_run(base, speed_kmh, kind, length, depth).acc_mps2)] for depth in depths_m]
            for length in lengths_m]


def make_tables(client, base: dict, model: FinderModel) -> dict:
    """kind -> ResponseTable of ``base``'s train and bridge with ``model``'s template and bands, one
    Dask task per kind and speed."""
    keys = [(v, k) for k in KINDS for v in GRIDS[k]["speeds_kmh"]]
    values = client.gather([client.submit(scales_at, base, model, v, k, pure=False) for v, k in keys])
    return {k: ResponseTable(tuple(GRIDS[k]["speeds_kmh"]), tuple(GRIDS[k]["lengths_m"]), tuple(GRIDS[k]["depths_m"]),
                             np.maximum(np.array([values[keys.index((v, k))] for v in GRIDS[k]["speeds_kmh"]],
                                                 dtype=float), SCALE_MIN))
            for k in KINDS}


def table_base(scenario: str | None) -> dict:
    """The scenario the tables are made on (table_base_of) of a scenario file or bundled name."""
    return table_base_of(twin_runs.base_scenario(scenario))


def table_base_of(base: dict) -> dict:
    """The scenario the tables are made on: ``base`` on a smooth rail, all 1/8-point stations, 1 kHz."""
    L = float(base["bridge"]["length_m"])
    return twin_runs.variant(base, rssi=[], random_profile=None, sample_rate_Hz=1000.0,
                             stations=[{"name": f"span_{k}_8", "position_m": k * L / 8.0} for k in range(1, 8)])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ttbi_inspect.offline.response_table", description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", help="scenario YAML or bundled name (default: the bundled model's scenario)")
    p.add_argument("--model", help="the finder model whose other values are kept (default: the bundled one)")
    p.add_argument("--output", required=True, help="the finder model JSON to write")
    p.add_argument("--workers", type=int)
    p.add_argument("--scheduler")
    args = p.parse_args(argv)
    from ttbi_studies.execute import dask_client
    try:
        model = load_model(args.model) if args.model else default_model()
        base = table_base(args.scenario)
        if args.scenario is None:
            base = twin_runs.variant(base, cars=1)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    with dask_client(args.scheduler, args.workers) as client:
        tables = make_tables(client, base, model)
    wall = round(time.perf_counter() - t0, 1)
    provenance = dict(model.provenance, tables=f"python -m ttbi_inspect.offline.response_table on "
                      f"{base.get('name', 'the scenario')} ({len(twin_runs.axle_layout(base)[1])} axles), {wall} s")
    dataclasses.replace(model, tables=tables, scenario_key=scenario_key(base), made_for=describe_scenario(base),
                        reference_x_m=REFERENCE_X_M,
                        provenance=provenance).save(args.output)
    print(f"response_table: {args.output}, {wall} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
