"""The finder's study on held-out twin passes, by what its users meet, in one command.

    python -m ttbi_inspect.offline.evaluate --output DIR [--overwrite] [--scale X] [--only TEXT]
                                            [--no-fusion] [--workers N | --scheduler ADDR]

Single passes, each category on its own draw of passes (cases.draw_cases, seeds of their own,
never the tuning seed), each pass inspected with the finder model made for its train and bridge
(model/store.py: the bundled models of both decks with one and three cars):

- per deck (calibrated, light) and train (one car, the default three cars): GROUP_DEFECTS passes
  with an RSSI and GROUP_FREE without, each inspected three times, with the speed told exactly,
  told 1-2 % off, and not told (the same passes, each measured once: the prior is the only
  difference);
- the bridge model off (the calibrated deck, one car): every pass's true bridge has E, density
  and damping off the model's (cases.BRIDGE_OFF_BOUNDS), the speed told 1-2 % off;
- braking and accelerating trains (0.5 m/s^2, either sign), the calibrated deck, one and three
  cars, the speed not told;
- many passes (fusion_study.py): fused sets of a 0.2 mm cavity, defect-free fused sets, a growing
  and a constant cavity's trend.

Runs on Dask (a LocalCluster of N workers, or the scheduler at ADDR; ttbi_studies.execute).
Writes DIR/results.json (every case, estimate and figure), DIR/report.md and DIR/*.png; the
results are written as the passes come in, so a study stopped early keeps them. ``--scale``
multiplies every category's number of passes and the fused sets' pools (0.25 for a quick look);
``--only`` keeps the categories whose name contains its text.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ttbi_common.output_lock import OutputLockedError, acquire_output_lock, prepare_output_folder
from ttbi_common.scenario import ScenarioError

from ..model.store import find_model
from . import cases, fusion_study, study_metrics, study_report

CALIBRATED = "paper_calibrated_140kmh_rssi_quarter"
LIGHT = "paper_base_140kmh_rssi_quarter"
GROUP_DEFECTS = 5
GROUP_FREE = 3
PRIORS = (("exact", "exact"), ("2 % off", 0.02), ("not told", "none"))
BRIDGE_OFF_DEFECTS = 10
BRIDGE_OFF_FREE = 50
ACCELERATION_MPS2 = 0.5
ACCELERATION_DEFECTS = 4
ACCELERATION_FREE = 2
SEED = cases.EVALUATION_SEED


@dataclass(frozen=True)
class Category:
    """A row of the study: which passes, and what the finder is told of them."""

    name: str
    deck: str
    cars: int
    prior: object
    n_defect: int
    n_free: int
    seed: int
    bridge_off: object = None
    acceleration_mps2: float = 0.0


MANY_PASSES = Category("many passes", cases.DEFAULT_DECK, 1, 0.02, 0, 0, 0)
"""The train and bridge of the many-pass part (fusion_study.py)."""


def categories(scale: float = 1.0) -> list:
    """The study's categories (module doc), ``scale`` times as many passes each (at least 1)."""
    n = lambda k: max(1, int(round(k * scale)))  # noqa: E731
    out = []
    for g, (deck, deck_name) in enumerate(((CALIBRATED, "calibrated"), (LIGHT, "light"))):
        for cars in (1, 3):
            for prior_name, prior in PRIORS:
                out.append(Category(f"{deck_name}, {cars} car{'s' if cars > 1 else ''}, speed {prior_name}", deck,
                                    cars, prior, n(GROUP_DEFECTS), n(GROUP_FREE), SEED + 10 * g + cars))
    out.append(Category("calibrated, 1 car, bridge model off, speed 2 % off", CALIBRATED, 1, 0.02,
                        n(BRIDGE_OFF_DEFECTS), n(BRIDGE_OFF_FREE), SEED + 100, bridge_off="random"))
    for cars in (1, 3):
        out.append(Category(f"calibrated, {cars} car{'s' if cars > 1 else ''}, braking or accelerating "
                            f"{ACCELERATION_MPS2:g} m/s², speed not told", CALIBRATED, cars, "none",
                            n(ACCELERATION_DEFECTS), n(ACCELERATION_FREE), SEED + 200 + cars,
                            acceleration_mps2=ACCELERATION_MPS2))
    return out


def category_cases(cat: Category) -> list:
    """The category's passes (cases.draw_cases) with its prior: the speed told drawn from a stream
    of its own, so that the categories of one group share their passes."""
    drawn = cases.draw_cases(cat.n_defect, cat.n_free, cat.seed, deck=cat.deck, cars=cat.cars, prior="exact",
                             bridge_off=cat.bridge_off, acceleration_mps2=cat.acceleration_mps2,
                             prefix=f"s{cat.seed}-")
    rng = np.random.default_rng(cat.seed + 7)
    out = []
    for case in drawn:
        case = copy.deepcopy(case)
        error = rng.uniform(0.5, 1.0) * (cat.prior if isinstance(cat.prior, float) else 0.0)
        case["prior"] = float(np.round(error if rng.random() < 0.5 else -error, 4)) if isinstance(cat.prior, float) \
            else cat.prior
        case["category"] = cat.name
        case["id"] += {"exact": "-exact", "none": "-none"}.get(cat.prior, "-off") if isinstance(cat.prior, str) \
            else "-off"
        out.append(case)
    return out


def same_pass_groups(todo: list) -> list:
    """The cases grouped by the pass they measure (cases.same_pass: a group's categories inspect the
    same passes told different things), the groups in the order of their first case."""
    groups = {}
    for case in todo:
        groups.setdefault(cases.same_pass(case), []).append(case)
    return list(groups.values())


def models_for(cats: list) -> dict:
    """(deck, cars) -> the finder model made for that train and bridge; ScenarioError naming what to
    build where one is missing."""
    out = {}
    for cat in cats:
        if (cat.deck, cat.cars) in out:
            continue
        model, _ = find_model(cases.nominal_scenario(cat.deck, cat.cars))
        if model is None:
            raise ScenarioError("model", f"{cat.deck} with {cat.cars} car(s)",
                                "a finder model made for it: python -m ttbi_inspect.offline.build_model "
                                f"--scenario {cat.deck} --cars {cat.cars}")
        out[(cat.deck, cat.cars)] = model
    return out


ANALYSIS_PRIORITY = 1000
"""A pool's many-pass analysis runs before any pass still waiting (it waits for its pool's passes)."""


def expected_cost(group: list) -> int:
    """A relative cost of inspecting ``group`` (cases of one measured pass): its inspections times
    the train's cars, times 3 with an RSSI on the rail (measured on the study: a pass with an RSSI
    runs about three times as many twin runs, a three-car twin run takes about three times a one-car
    one). The study submits the dearest first (Dask priority), so that the last passes to finish are
    short ones (longest processing time first: Graham 1969, "Bounds on multiprocessing timing
    anomalies", SIAM J. Appl. Math. 17(2))."""
    case = group[0]
    return len(group) * int(case["cars"]) * (3 if case.get("rssi") else 1)


def run_study(out: Path, cats: list, fusion: bool, scheduler: str | None, workers: int | None,
              scale: float = 1.0) -> dict:
    """Every category's passes and the many-pass pools on Dask; results.json written as they come."""
    from distributed import as_completed
    from ttbi_studies.execute import dask_client

    models = models_for(cats + ([MANY_PASSES] if fusion else []))
    todo = [c for cat in cats for c in category_cases(cat)]
    pools = fusion_study.study_pools(scale) if fusion else {}
    t0 = time.perf_counter()
    say = lambda text: print(f"evaluate: {text} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)  # noqa: E731
    results, pooled = [], {name: [] for name in pools}
    with dask_client(scheduler, workers) as client:
        client.run(cases.warm_worker)
        shared = {key: client.scatter([m, cases.nominal_scenario(*key)], broadcast=True, hash=False) for key, m in models.items()}
        futures = {}
        # the dearest passes first (expected_cost); a pool's analysis, on a worker as soon as its
        # passes are in, before the passes still waiting
        for name, pool in pools.items():
            model, nominal = shared[(MANY_PASSES.deck, MANY_PASSES.cars)]
            for case in pool:
                futures[client.submit(fusion_study.inspect_pass, case, model, nominal, pure=False,
                                      priority=expected_cost([case]))] = ("pool", name)
        for group in same_pass_groups(todo):
            model, nominal = shared[(group[0]["deck"], group[0]["cars"])]
            futures[client.submit(cases.run_same_pass, group, model, nominal=nominal, pure=False,
                                  priority=expected_cost(group))] = ("cases", None)
        total = len(todo) + sum(len(pool) for pool in pools.values())
        k = 0
        many = {}
        pending = as_completed(list(futures))
        for fut in pending:
            what, name = futures[fut]
            if what == "analysis":
                many[name] = fut.result()
                say(f"the {name} pool's many-pass analysis done")
                continue
            if what == "cases":
                done = fut.result()
                results.extend(dict(r, load_average=os.getloadavg()[0]) for r in done)
                (out / "results.json").write_text(json.dumps({"results": results}, indent=1))
            else:
                done = [fut.result()]
                pooled[name].extend(done)
                if len(pooled[name]) == len(pools[name]):
                    model = shared[(MANY_PASSES.deck, MANY_PASSES.cars)][0]
                    records = fusion_study.in_pool_order(pools[name], pooled[name])
                    analysis = client.submit(fusion_study.analyse_pool, name, records, model, pure=False,
                                             priority=ANALYSIS_PRIORITY)
                    futures[analysis] = ("analysis", name)
                    pending.add(analysis)
                    say(f"the {name} pool's passes in: its many-pass analysis started")
            before, k = k, k + len(done)
            if k // 10 > before // 10 or k == total:
                say(f"{k}/{total} inspections")
    wall_passes = time.perf_counter() - t0
    many = {name: many[name] for name in pools} if fusion else None
    return {"results": sorted(results, key=lambda r: r["case"]["id"]), "many": many,
            "wall_passes_s": wall_passes, "wall_s": time.perf_counter() - t0}


def summarise(run: dict, cats: list) -> dict:
    """The study's figures per category and of its many-pass part."""
    per = {cat.name: study_metrics.metrics([r for r in run["results"] if r["case"]["category"] == cat.name])
           for cat in cats}
    return {"categories": per, "many": None if run["many"] is None else study_metrics.fusion_metrics(run["many"])}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ttbi_inspect.offline.evaluate", description=__doc__.split("\n\n")[0])
    p.add_argument("--output", required=True, help="the study's folder")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier study in the folder")
    p.add_argument("--scale", type=float, default=1.0, help="times as many passes per category (default 1)")
    p.add_argument("--no-fusion", action="store_true", help="single passes only")
    p.add_argument("--only", help="only the categories whose name contains this text")
    p.add_argument("--workers", type=int)
    p.add_argument("--scheduler")
    args = p.parse_args(argv)
    try:
        if not 0.0 < args.scale <= 10.0:
            raise ScenarioError("--scale", args.scale, "a factor in (0, 10]")
        lock = acquire_output_lock(args.output)
    except (ScenarioError, OutputLockedError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        out = prepare_output_folder(args.output, args.overwrite)
        cats = [c for c in categories(args.scale) if not args.only or args.only in c.name]
        if not cats:
            raise ScenarioError("--only", args.only, "text in a category's name: " + "; ".join(c.name for c in categories()))
        models_for(cats + ([] if args.no_fusion else [MANY_PASSES]))
        load0 = os.getloadavg()
        run = run_study(out, cats, not args.no_fusion, args.scheduler, args.workers, args.scale)
        load1 = os.getloadavg()
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        lock.release()
    figures = summarise(run, cats)
    where = f"scheduler {args.scheduler}" if args.scheduler else f"{args.workers or 'all'} local workers"
    meta = {"command": "python -m ttbi_inspect.offline.evaluate " + " ".join(argv if argv is not None else sys.argv[1:]),
            "where": where, "wall_s": round(run["wall_s"], 1), "wall_passes_s": round(run["wall_passes_s"], 1),
            "load_average_before": [round(v, 2) for v in load0], "load_average_after": [round(v, 2) for v in load1],
            "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime())}
    (out / "results.json").write_text(json.dumps({"meta": meta, "figures": figures, "results": run["results"],
                                                  "many": run["many"]}, indent=1, default=str))
    study_report.write(out, meta, figures, run, cats)
    print(json.dumps({"meta": meta, "figures": figures}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
