"""The detection threshold from defect-free twin passes with sensor noise (a tuning set).

    python -m ttbi_inspect.offline.tune [--scenario S] [--cars N] [--runs N] [--workers N | --scheduler ADDR] [--write MODEL.json]

Runs N defect-free tuning cases (cases.draw_cases with the tuning seed; never the evaluation's) of
the scenario's train and bridge, and N more with the true bridge off its model
(build_model.threshold_passes), through the first stage (the train's kinematics estimated, the
twin's defect-free pass taken off) and prints their scores and the threshold
calibrate.threshold_from_scores makes of them, which build_model.py puts in the finder model: the
false-alarm rate on the tuning set is then 0 of 2 N (the evaluation measures it on held-out cases).
``--write``: the threshold and its provenance written into that model file.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from .calibrate import threshold_from_scores

def main(argv=None) -> int:
    from ..estimator import twin_runs
    from ..model.store import find_model
    from . import build_model
    p = argparse.ArgumentParser(prog="python -m ttbi_inspect.offline.tune", description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default=None, help="scenario YAML or bundled name (default: the calibrated deck, one car)")
    p.add_argument("--cars", type=int, help="number of cars of the train (default the scenario's)")
    p.add_argument("--runs", type=int, default=40, help="defect-free passes on the exact bridge, as many with it off")
    p.add_argument("--workers", type=int)
    p.add_argument("--scheduler")
    p.add_argument("--write", metavar="MODEL.json", help="write the threshold into this finder model file")
    args = p.parse_args(argv)
    from ttbi_studies.execute import dask_client
    scenario = build_model.target_scenario(args.scenario, args.cars)
    model, _ = find_model(scenario)
    if model is None:
        print("error: --scenario: no finder model for it yet: make one with python -m ttbi_inspect.offline.build_model",
              file=sys.stderr)
        return 2
    if args.write:
        with open(args.write) as f:
            saved = json.load(f)
        if saved.get("scenario_key") != json.loads(json.dumps(model.scenario_key)):
            print(f"error: --write: {args.write} is a model of {saved.get('made_for')!r}, not of the scenario tuned "
                  f"({model.made_for!r})", file=sys.stderr)
            return 2
    with dask_client(args.scheduler, args.workers) as client:
        exact, off, text = build_model.threshold_passes(client, scenario, model, args.runs)
    results = exact + off
    scores = build_model.scores_of(results)
    refused = [r for r in results if r["error"]]
    threshold = threshold_from_scores(scores) if scores else None
    passes = [{"id": r["case"]["id"], "bridge_off": r["case"]["bridge_off"],
               "score": r["estimate"]["score"] if r["estimate"] else None, "error": r["error"]} for r in results]
    print(json.dumps({"runs": 2 * args.runs, "passes": passes, "max": max(scores, default=None),
                      "threshold": threshold, "provenance": text, "refused": len(refused),
                      "scenario": twin_runs.base_scenario(args.scenario).get("name") if args.scenario else None}, indent=1))
    if args.write and threshold is not None:
        saved["threshold"] = threshold
        saved.setdefault("provenance", {})["threshold"] = f"python -m ttbi_inspect.offline.tune: {text}"
        with open(args.write + ".tmp", "w") as f:
            json.dump(saved, f, indent=1)
            f.write("\n")
        os.replace(args.write + ".tmp", args.write)
    return 0


if __name__ == "__main__":
    sys.exit(main())
