"""The result folder of a sweep: one JSON record per case, a CSV table of all cases; resumable.

Layout (``OUT`` = the sweep's output folder)::

    OUT/sweep.yaml              the sweep document as given (for the record)
    OUT/cases.json              the plan: index, case_id, label, parameters of every case
    OUT/cases/<case_id>.json    one record per finished case (done or failed)
    OUT/cases/<case_id>/        the case's files, only when asked for (outputs: histories, bag):
                                histories.npz, and summary.json + bag/ (rosbag2/MCAP)
    OUT/results.csv             every case of the plan, one row each, rewritten as cases finish

Every file is written to a temporary name in the same folder, flushed to disk and renamed
over the old one (``os.replace``), so a reader or a rerun after a kill never sees half a file;
a killed sweep loses only the cases still running.

Record keys: ``sweep``, ``index``, ``case_id``, ``scenario_sha256``, ``label``, ``parameters``,
``status`` ("done" | "failed"), ``error`` (message or null), ``error_kind`` ("case": the case
itself failed, e.g. no convergence, kept on rerun; "worker": the infrastructure failed, e.g. a
worker died, run again on rerun), ``traceback``, ``summary`` (the run's summary.json content,
SI units, null when it failed before producing one), ``output_dir`` (the case's folder,
relative to OUT, or null), ``files`` (name -> path relative to OUT), ``worker``, ``host``,
``pid``, ``started_utc``, ``finished_utc``, ``wall_time_s`` (s, including model building),
``cpu_time_s`` (s, the worker's CPU time for the case),
``scenario`` (the full scenario of the case).
"""

from __future__ import annotations

import csv
import io
import json
import os
import sys
import tempfile
from pathlib import Path

import yaml

from .spec import Sweep

RECORD_VERSION = 1

# Scalars of summary.json that go into the table, in this order (SI units as in the summary).
SUMMARY_COLUMNS = ("complete", "static_wheel_load_N", "max_wheel_rail_force_N", "min_wheel_rail_force_N",
                   "max_interface_force_N", "contact_loss_steps", "max_contact_points", "steps", "fine_steps",
                   "mean_iterations", "max_iterations", "simulated_time_s", "wall_time_s")
PER_STATION = ("max_bridge_acc_mps2", "max_bridge_disp_m")


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` (UTF-8, line ends as given) so that the file is either the old or
    the new content, whole."""
    atomic_write_bytes(path, lambda f: f.write(text.encode("utf-8")))


def atomic_write_bytes(path: Path, writer) -> None:
    """Write what ``writer(file_object)`` writes to a binary file object to ``path``, atomically:
    into a temporary file of the same folder, flushed to disk, then renamed over ``path``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            writer(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def flat_metrics(summary: dict | None) -> dict:
    """The table's metric columns from one summary (empty for a case without summary).

    Adds the overall maxima over the sensor stations, ``max_bridge_acc_mps2`` /
    ``max_bridge_disp_m`` with the station that has them (``..._station``), the per-station
    values as ``max_bridge_acc_mps2.<station>``, the car body maxima and the bridge's first
    three periods ``bridge_period_<n>_s``.
    """
    if not summary:
        return {}
    out = {k: summary.get(k) for k in SUMMARY_COLUMNS}
    for key in PER_STATION:
        per = summary.get(key) or {}
        if per:
            station = max(per, key=lambda s: per[s])
            out[key] = per[station]
            out[key + "_station"] = station
        for station, value in per.items():
            out[f"{key}.{station}"] = value
    for car, value in (summary.get("max_body_acc_mps2") or {}).items():
        out[f"max_body_acc_mps2.{car}"] = value
    for i, period in enumerate(summary.get("bridge_periods_s") or []):
        out[f"bridge_period_{i + 1}_s"] = period
    return out


def _cell(value):
    if value is None:
        return ""
    if isinstance(value, (list, dict)):
        return json.dumps(value, separators=(",", ":"))
    return value


class ResultStore:
    """Reads and writes one sweep's result folder."""

    def __init__(self, sweep: Sweep):
        self.sweep = sweep
        self.root = Path(sweep.output_dir)
        self.cases_dir = self.root / "cases"

    # ------------------------------------------------------------------ layout
    def prepare(self) -> None:
        """Create the folders; write the sweep document and the plan (cases.json).

        Leftover temporary files of a killed sweep (``.<name>.*.tmp``, never read as records)
        are removed.
        """
        self.cases_dir.mkdir(parents=True, exist_ok=True)
        for folder in (self.root, self.cases_dir):
            for tmp in folder.glob(".*.tmp"):
                try:
                    tmp.unlink()
                except OSError:
                    pass
        doc = dict(self.sweep.document)
        doc.setdefault("name", self.sweep.name)
        atomic_write_text(self.root / "sweep.yaml", yaml.safe_dump(doc, sort_keys=False))
        plan = [{"index": c.index, "case_id": c.case_id, "label": c.label, "parameters": c.parameters,
                 "scenario_sha256": c.scenario_sha256} for c in self.sweep.cases]
        atomic_write_text(self.root / "cases.json", json.dumps({
            "sweep": self.sweep.name, "base": self.sweep.base, "base_path": str(self.sweep.base_path),
            "set": self.sweep.fixed, "parameter_paths": self.sweep.parameter_paths, "outputs": list(self.sweep.outputs),
            "cases": plan}, indent=1) + "\n")

    def record_path(self, case_id: str) -> Path:
        return self.cases_dir / f"{case_id}.json"

    def case_dir(self, case_id: str) -> Path:
        return self.cases_dir / case_id

    # ------------------------------------------------------------------ records
    def load_records(self, warn=sys.stderr) -> dict:
        """case_id -> record, for the records of this sweep's cases that are readable and match.

        A record whose scenario hash differs from the case's, or that cannot be read, counts as
        absent (the case runs again) and is reported on ``warn``.
        """
        out = {}
        for case in self.sweep.cases:
            path = self.record_path(case.case_id)
            if not path.is_file():
                continue
            try:
                rec = json.loads(path.read_text())
            except (OSError, ValueError) as exc:
                if warn is not None:
                    print(f"sweep {self.sweep.name}: ignoring unreadable record {path} ({exc})", file=warn)
                continue
            if rec.get("scenario_sha256") != case.scenario_sha256:
                if warn is not None:
                    print(f"sweep {self.sweep.name}: ignoring {path}: its scenario hash differs from case "
                          f"{case.index}'s", file=warn)
                continue
            out[case.case_id] = rec
        return out

    def write_record(self, record: dict) -> Path:
        """Write one case's record atomically."""
        path = self.record_path(record["case_id"])
        atomic_write_text(path, json.dumps(record, indent=1, allow_nan=True) + "\n")
        return path

    # ------------------------------------------------------------------ table
    def table_rows(self, records: dict) -> tuple[list, list]:
        """(columns, rows) of the table: every case of the plan, finished or not."""
        params = list(self.sweep.parameter_paths)
        metric_cols: list = []
        rows = []
        for case in self.sweep.cases:
            rec = records.get(case.case_id)
            row = {"index": case.index, "case_id": case.case_id, "label": case.label,
                   "status": rec["status"] if rec else "pending"}
            for p in params:
                row[p] = case.parameters.get(p)
            metrics = flat_metrics(rec.get("summary") if rec else None)
            for k in metrics:
                if k not in metric_cols:
                    metric_cols.append(k)
            row.update(metrics)
            row["error"] = (rec or {}).get("error")
            row["output_dir"] = (rec or {}).get("output_dir")
            row["scenario_sha256"] = case.scenario_sha256
            rows.append(row)
        # Stable, readable column order: fixed scalars first, then per-station/per-car columns.
        simple = [c for c in metric_cols if "." not in c]
        dotted = [c for c in metric_cols if "." in c]
        columns = ["index", "case_id", "label", "status"] + params + simple + dotted + \
            ["error", "output_dir", "scenario_sha256"]
        return columns, rows

    def write_table(self, records: dict) -> Path:
        """Rewrite results.csv atomically from the records."""
        columns, rows = self.table_rows(records)
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        for row in rows:
            w.writerow({k: _cell(row.get(k)) for k in columns})
        path = self.root / "results.csv"
        atomic_write_text(path, buf.getvalue())
        return path


def read_table(path: str | Path) -> list:
    """results.csv as a list of dicts (numbers parsed back to int/float where they look like them)."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        for k, v in row.items():
            row[k] = _parse(v)
    return rows


def _parse(text: str):
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        pass
    if text[:1] in "[{":
        try:
            return json.loads(text)
        except ValueError:
            pass
    return text
