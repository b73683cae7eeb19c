"""The detection threshold from defect-free twin passes with sensor noise (a tuning set).

    python -m ttbi_inspect.offline.tune [--scenario S] [--runs N] [--workers N | --scheduler ADDR]

Runs N defect-free tuning cases (cases.draw_cases with the tuning seed; never the evaluation's) of
the scenario's train and bridge through the first stage (the train's kinematics estimated, the
twin's defect-free pass taken off) and prints their scores and the threshold
calibrate.threshold_from_scores makes of them, which build_model.py puts in the finder model: the
false-alarm rate on the tuning set is then 0 of N (the evaluation measures it on held-out cases).
"""

from __future__ import annotations

import argparse
import json
import sys

from .calibrate import threshold_from_scores

def main(argv=None) -> int:
    from ..estimator import twin_runs
    from ..model.store import find_model
    from . import build_model
    p = argparse.ArgumentParser(prog="python -m ttbi_inspect.offline.tune", description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default=None, help="scenario YAML or bundled name (default: the calibrated deck, one car)")
    p.add_argument("--runs", type=int, default=40)
    p.add_argument("--workers", type=int)
    p.add_argument("--scheduler")
    args = p.parse_args(argv)
    from ttbi_studies.execute import dask_client
    scenario = build_model.target_scenario(args.scenario)
    model, _ = find_model(scenario)
    if model is None:
        print("error: --scenario: no finder model for it yet: make one with python -m ttbi_inspect.offline.build_model",
              file=sys.stderr)
        return 2
    with dask_client(args.scheduler, args.workers) as client:
        results = build_model.run_tuning(client, build_model.tuning_cases(scenario, 0, args.runs), model, scenario,
                                         refine=False)
    scores = [r["estimate"]["score"] for r in results if r["estimate"]]
    print(json.dumps({"runs": args.runs, "scores": scores, "max": max(scores, default=None),
                      "threshold": threshold_from_scores(scores) if scores else None,
                      "errors": [r["error"] for r in results if r["error"]],
                      "scenario": twin_runs.base_scenario(args.scenario).get("name") if args.scenario else None}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
