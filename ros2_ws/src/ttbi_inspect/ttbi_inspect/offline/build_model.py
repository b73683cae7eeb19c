"""A finder model for a scenario's own train, track and bridge: the response table, the threshold
and the calibration, made on Dask and kept in the cache (docs/inspect.md, "Models").

    python -m ttbi_inspect.offline.build_model [--scenario S] [--cars N] [--output MODEL.json]
                                               [--tuning-passes 40] [--workers N | --scheduler ADDR]
    python -m ttbi_inspect.offline.build_model --resize MODEL.json --sub-bands LO-HI,... --output OUT.json
                                               [--scenario S] [--cars N] [--tuning-passes 40]

The steps, each on the scenario's smooth-rail variant (its train and bridge as the finder is told
them):

1. the response table (response_table.make_tables: the twin's defect responses over speed,
   length and depth relative to the template, one Dask task per kind and speed);
2. the threshold (calibrate.threshold_from_scores) from TUNING_PASSES defect-free tuning passes
   (cases.draw_cases with the tuning seed, the speed told up to TUNING_PRIOR off, the kinematics
   estimated as in use) and as many with the true bridge off its model (TUNING_BRIDGE_OFF_SEED);
3. the calibration (calibrate.py) of the position and size uncertainties from as many tuning
   passes with an RSSI, and of the train's kinematics from those and the exact bridge's
   defect-free ones.

``--resize MODEL.json --sub-bands 30-90,90-225,225-450 --output OUT.json`` makes MODEL.json's
size part again with other sub-bands (resize): the response table and the size calibration
(scale_floor) from ``--tuning-passes`` tuning passes with an RSSI; its threshold and its position
and kinematics calibration are kept (the sub-bands are read at the fitted position only).

The template defect, the bands and the priors are the template model's (default the bundled one),
the first stage's band moved above the bridge's second loaded frequency where that is higher
(band_above_modes). Without ``--output`` the model goes into the cache (model/store.py), where
the finder looks for it. A model for the bundled calibrated deck with one car takes about 7 minutes
on two workers; with three cars about 15 (README, "Measured figures").
"""

from __future__ import annotations

import argparse
import copy
import json
import dataclasses
import sys
import time

from ttbi_common.scenario import ScenarioError

from ..estimator import twin_runs
from ..model.finder_model import FinderModel, FinderModelError, default_model, describe_scenario, load_model, scenario_key
from ..model.store import save_in_cache
from . import calibrate, cases, response_table

TUNING_PASSES = 40
"""Defect-free tuning passes for the threshold, and as many with an RSSI for the calibration."""
TUNING_PRIOR = 0.02
"""The tuning passes' speed is told up to this relative error off (the finder estimates it)."""
TUNING_BRIDGE_OFF_SEED = cases.TUNING_SEED + 1
"""The threshold's defect-free tuning passes are as many again with the true bridge off its model
(cases.random_bridge_off: E, density and damping drawn within cases.BRIDGE_OFF_BOUNDS), drawn from
this seed: a real bridge is never exactly its model, and tuned on the exact bridge alone (40
passes, scores up to 4.05, threshold 5.0) the calibrated deck's one-car model gave a false alarm
on 1 of 50 held-out passes with the bridge off (score 5.07)."""
BAND_ABOVE_MODE = 1.35
"""The first stage's band starts at least this factor above the bridge's second loaded frequency
(the deck's forced response at its first modes is not an impact's ringing)."""


def target_scenario(name_or_path: str | None = None, cars: int | None = None) -> dict:
    """The scenario a model is made for, as the finder is told it: the file's (or bundled name's;
    default the calibrated deck with one car) train and bridge on a smooth rail."""
    if name_or_path is None:
        return cases.nominal_scenario(cases.DEFAULT_DECK, 1 if cars is None else cars)
    return twin_runs.variant(twin_runs.base_scenario(name_or_path), cars=cars, rssi=[], random_profile=None)


def band_above_modes(template: FinderModel, scenario: dict) -> tuple:
    """(band_hz, sub_bands_hz) of the template, their lower edges raised to BAND_ABOVE_MODE times
    the bridge's second loaded frequency where that is higher."""
    from ttbi_bridge.bridge_modes import loaded_bridge_modes
    from ttbi_contact.runner.simulation import build_simulation
    f2 = float(loaded_bridge_modes(build_simulation(scenario).track_bridge, 2).frequencies_Hz[1])
    low = max(template.band_hz[0], BAND_ABOVE_MODE * f2)
    if low >= template.sub_bands_hz[0][1]:
        raise ScenarioError("bridge", f"a second loaded frequency of {f2:.1f} Hz",
                            f"one whose band above it ({low:.0f} Hz) leaves the template's first sub-band "
                            f"{list(template.sub_bands_hz[0])} Hz (a stiffer deck needs another template)")
    sub = ((max(template.sub_bands_hz[0][0], low), template.sub_bands_hz[0][1]),) + tuple(template.sub_bands_hz[1:])
    return (low, template.band_hz[1]), sub


def tuning_cases(scenario: dict, n_defect: int, n_free: int, bridge_off: bool = False) -> list:
    """The tuning passes of ``scenario``'s train and bridge (cases.draw_cases, tuning seed);
    ``bridge_off``: the true bridge off its model, each pass its own (TUNING_BRIDGE_OFF_SEED)."""
    cars = int((scenario.get("vehicle") or {}).get("number_of_cars", 1))
    return cases.draw_cases(n_defect, n_free, TUNING_BRIDGE_OFF_SEED if bridge_off else cases.TUNING_SEED,
                            deck=str(scenario.get("name", "scenario")), cars=cars,
                            span_m=float(scenario["bridge"]["length_m"]), prior=TUNING_PRIOR,
                            bridge_off="random" if bridge_off else None,
                            prefix="tune-off-" if bridge_off else "tune-")


def threshold_passes(client, scenario: dict, model: FinderModel, passes: int, progress=None) -> tuple:
    """The threshold's defect-free tuning passes, on the exact bridge and as many with it off
    (TUNING_BRIDGE_OFF_SEED): (the exact bridge's results, the bridge off's, the provenance text)."""
    exact = run_tuning(client, tuning_cases(scenario, 0, passes), model, scenario, refine=False, progress=progress)
    off = run_tuning(client, tuning_cases(scenario, 0, passes, bridge_off=True), model, scenario, refine=False,
                     progress=progress)

    def summary(scores, results):
        top = f"{min(scores):.2f}-{max(scores):.2f}" if scores else "none"
        return f"scores {top}, {sum(1 for r in results if r['error'])} refused"

    text = (f"{passes} defect-free tuning passes (tuning seed {cases.TUNING_SEED}, speed told up to "
            f"{100 * TUNING_PRIOR:g} % off, kinematics estimated): {summary(scores_of(exact), exact)}; {passes} more "
            f"with the true bridge off its model (seed {TUNING_BRIDGE_OFF_SEED}, cases.random_bridge_off): "
            f"{summary(scores_of(off), off)}; threshold {calibrate.THRESHOLD_MARGIN} above the largest, rounded "
            f"up to {calibrate.THRESHOLD_STEP}")
    return exact, off, text


def scores_of(results: list) -> list:
    """The first-stage scores of the tuning passes inspected (the refused have none)."""
    return [r["estimate"]["score"] for r in results if r["estimate"]]


def run_tuning(client, todo: list, model: FinderModel, nominal: dict, refine: bool = True, progress=None) -> list:
    """Every tuning case on the Dask client with ``model`` (cases.run_case), in case order."""
    from distributed import as_completed
    shared = client.scatter([nominal], broadcast=True, hash=False)[0]
    futures = client.map(cases.run_case, todo, model=model, refine=refine, nominal=shared, pure=False)
    results = []
    for k, fut in enumerate(as_completed(futures), 1):
        results.append(fut.result())
        if progress:
            progress(f"{k}/{len(todo)} tuning passes")
    order = {c["id"]: i for i, c in enumerate(todo)}
    return sorted(results, key=lambda r: order[r["case"]["id"]])


def build(scenario: dict, client, template: FinderModel | None = None, passes: int = TUNING_PASSES,
          progress=None, tuning_out: list | None = None) -> FinderModel:
    """The finder model of ``scenario`` (module doc), on the Dask client; the tuning passes'
    results appended to ``tuning_out`` if given."""
    say = progress or (lambda text: None)
    template = template or default_model()
    nominal = copy.deepcopy(scenario)
    t0 = time.perf_counter()
    band, sub = band_above_modes(template, nominal)
    model = dataclasses.replace(template, scenario_key=scenario_key(nominal), made_for=describe_scenario(nominal),
                                band_hz=band, sub_bands_hz=sub, reference_x_m=response_table.REFERENCE_X_M,
                                provenance={}, kinematics_calibration={})
    say("response table ...")
    tables = response_table.make_tables(client, response_table.table_base_of(nominal), model)
    model = dataclasses.replace(model, tables=tables)
    t_table = time.perf_counter() - t0
    say(f"response table made ({t_table:.0f} s); threshold from {2 * passes} defect-free tuning passes ...")
    free, off, threshold_text = threshold_passes(client, nominal, model, passes, progress=say)
    scores = scores_of(free + off)
    failed_free = [r for r in free + off if r["error"]]
    if len(scores) < 0.8 * len(free + off):
        raise ScenarioError("scenario", describe_scenario(nominal),
                            f"a train and bridge the finder recognises on its own tuning passes ({len(failed_free)} of "
                            f"{len(free + off)} refused, first: {failed_free[0]['error'] if failed_free else '-'})")
    threshold = calibrate.threshold_from_scores(scores)
    model = dataclasses.replace(model, threshold=threshold)
    say(f"threshold {threshold} (scores up to {max(scores):.2f}); calibration from {passes} tuning passes with an RSSI ...")
    defect = run_tuning(client, tuning_cases(nominal, passes, 0), model, nominal, refine=True, progress=say)
    k, f, stat_cover = calibrate.position_floors(defect)
    model = dataclasses.replace(model, position_stat_factor=k, position_floor_m=f)
    floor, coverage = calibrate.scale_floor_from(defect, model)
    kinematics = calibrate.kinematics_calibration(free + defect)
    if tuning_out is not None:
        tuning_out.extend(free + off + defect)
    model = dataclasses.replace(model, scale_floor=floor, kinematics_calibration=kinematics)
    wall = time.perf_counter() - t0
    n_refined = len(calibrate.refined(defect))
    model = dataclasses.replace(model, provenance={
        "built": f"python -m ttbi_inspect.offline.build_model on {describe_scenario(nominal)}: {wall:.0f} s "
                 f"({len(client.scheduler_info().get('workers', {}))} Dask workers)",
        "template": f"template defect, bands and priors from {template.made_for}",
        "tables": _tables_text(tables, t_table),
        "threshold": threshold_text,
        "position_calibration": f"{n_refined} of {passes} tuning passes with an RSSI refined: k = {k}, f = {f:.4f} m "
                                f"(the statistical interval alone held {_pct(stat_cover)})",
        "scale_floor": _scale_floor_text(f"the {n_refined} refined tuning passes", floor, coverage),
        "kinematics_calibration": f"calibrate.kinematics_calibration on {kinematics.get('passes', 0)} tuning passes: "
                                  f"speed error p90 {100 * kinematics.get('speed_error_p90', float('nan')):.3f} %, "
                                  f"leading axle p90 {kinematics.get('x0_error_p90_m', float('nan')):.3f} m",
    })
    return model


def resize(model: FinderModel, scenario: dict, client, sub_bands_hz: tuple, passes: int = TUNING_PASSES,
           progress=None) -> FinderModel:
    """``model`` (made for ``scenario``) with the sub-bands ``sub_bands_hz`` (the first one's lower
    edge raised as band_above_modes raises it): its response table made again and its size
    calibration (calibrate.scale_floor_from) on ``passes`` tuning passes with an RSSI (the tuning
    seed, as build's); the threshold and the position and kinematics calibration kept."""
    say = progress or (lambda text: None)
    nominal = copy.deepcopy(scenario)
    model.check(nominal)
    t0 = time.perf_counter()
    _, sub = band_above_modes(dataclasses.replace(model, sub_bands_hz=tuple(sub_bands_hz)), nominal)
    resized = dataclasses.replace(model, sub_bands_hz=sub)
    say(f"response table in the sub-bands {[list(b) for b in sub]} Hz ...")
    tables = response_table.make_tables(client, response_table.table_base_of(nominal), resized)
    resized = dataclasses.replace(resized, tables=tables)
    t_table = time.perf_counter() - t0
    say(f"response table made ({t_table:.0f} s); size calibration from {passes} tuning passes with an RSSI ...")
    defect = run_tuning(client, tuning_cases(nominal, passes, 0), resized, nominal, refine=True, progress=say)
    floor, coverage = calibrate.scale_floor_from(defect, resized)
    n_refined = len(calibrate.refined(defect))
    provenance = dict(model.provenance)
    provenance.update({
        "tables": _tables_text(tables, t_table, sub),
        "scale_floor": _scale_floor_text(f"the {n_refined} refined of {passes} tuning passes with an RSSI", floor,
                                         coverage),
        "resized": f"python -m ttbi_inspect.offline.build_model --resize: {time.perf_counter() - t0:.0f} s "
                   f"({len(client.scheduler_info().get('workers', {}))} Dask workers); threshold, position and "
                   f"kinematics calibration kept from the build above"})
    return dataclasses.replace(resized, scale_floor=floor, provenance=provenance)


def parse_sub_bands(text: str) -> tuple:
    """'30-90,90-225' -> ((30.0, 90.0), (90.0, 225.0)); ScenarioError naming --sub-bands."""
    try:
        bands = tuple(tuple(float(v) for v in part.split("-")) for part in text.split(","))
        if not bands or any(len(b) != 2 or not 0.0 < b[0] < b[1] for b in bands):
            raise ValueError
    except ValueError:
        raise ScenarioError("--sub-bands", text, "bands LOW-HIGH in Hz separated by commas, 0 < LOW < HIGH, "
                            "e.g. 30-90,90-225,225-450") from None
    return bands


def _tables_text(tables: dict, wall_s: float, sub_bands_hz: tuple | None = None) -> str:
    """The provenance of response tables made in ``wall_s`` (s), their sub-bands named where given."""
    bands = "" if sub_bands_hz is None else f", sub-bands {[list(b) for b in sub_bands_hz]} Hz"
    return f"response_table.make_tables ({wall_s:.0f} s){bands}: " + ", ".join(
        f"{kind} {len(t.speeds_kmh)} speeds x {len(t.lengths_m)} lengths x {len(t.depths_m)} depths"
        for kind, t in tables.items())


def _scale_floor_text(passes_text: str, floor: float, coverage: dict) -> str:
    """The provenance of a scale floor calibrated on ``passes_text`` with its coverage."""
    return (f"calibrate.scale_floor_from on {passes_text}: {floor}; true depth in its 95 % range "
            f"{_pct(coverage.get('depth_in_range'))}, length {_pct(coverage.get('length_in_range'))}, "
            f"depth within 1 sigma {_pct(coverage.get('depth_within_1_sigma'))}")


def _pct(value) -> str:
    return "-" if value is None else f"{100 * value:.0f} %"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ttbi_inspect.offline.build_model", description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", help="scenario YAML or bundled name (default: the calibrated deck, one car)")
    p.add_argument("--cars", type=int, help="the number of cars of the train (default: the scenario's)")
    p.add_argument("--template", help="the finder model whose template, bands and priors are kept (default: bundled)")
    p.add_argument("--output", help="the model JSON to write (default: the cache, where the finder looks)")
    p.add_argument("--tuning-passes", type=int, default=TUNING_PASSES)
    p.add_argument("--tuning-output", help="write the tuning passes' cases and estimates to this JSON file")
    p.add_argument("--resize", help="a model whose response table and size calibration are made again (resize)")
    p.add_argument("--sub-bands", help="with --resize: the sub-bands, LOW-HIGH Hz separated by commas")
    p.add_argument("--workers", type=int)
    p.add_argument("--scheduler")
    args = p.parse_args(argv)
    from ttbi_studies.execute import dask_client
    try:
        if args.tuning_passes < 10:
            raise ScenarioError("--tuning-passes", args.tuning_passes, "at least 10")
        if args.cars is not None and not 1 <= args.cars <= 50:
            raise ScenarioError("--cars", args.cars, "a number of cars in 1..50")
        scenario = target_scenario(args.scenario, args.cars)
        say = lambda text: print(f"build_model: {text}", file=sys.stderr, flush=True)  # noqa: E731
        tuning = []
        if args.resize:
            if not args.sub_bands or not args.output:
                raise ScenarioError("--resize", args.resize, "given with --sub-bands and --output")
            sub_bands = parse_sub_bands(args.sub_bands)
            old_model = load_model(args.resize)
            with dask_client(args.scheduler, args.workers) as client:
                model = resize(old_model, scenario, client, sub_bands, args.tuning_passes, progress=say)
        else:
            template = load_model(args.template) if args.template else default_model()
            with dask_client(args.scheduler, args.workers) as client:
                model = build(scenario, client, template, args.tuning_passes, progress=say, tuning_out=tuning)
    except (ScenarioError, FinderModelError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.tuning_output:
        with open(args.tuning_output, "w") as f:
            json.dump(tuning, f, indent=1, default=str)
    path = model.save(args.output) if args.output else save_in_cache(model)
    print(f"build_model: {model.made_for} -> {path}" + ("" if args.output else " (the cache)"), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

