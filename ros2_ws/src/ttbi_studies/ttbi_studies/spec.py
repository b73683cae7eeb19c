"""Sweep files: a base scenario, the parameters to vary, the output folder; validated up front.

A sweep file is YAML (docs/studies.md has the full reference)::

    name: speed_location                      # optional; default: the file name without .yaml
    description: max bridge acceleration over speed and RSSI location
    base: paper_base_140kmh_rssi_quarter       # bundled scenario name, or a YAML path
    set:                                       # optional: the same value in every case
      vehicle.number_of_cars: 1
    parameters:                                # cartesian product, first key varies slowest
      vehicle.speed_kmh: {start: 40, stop: 200, step: 10}     # stop included
      irregularities.rssi[0].position_m: [0, 2, 4, 6, 8, 10, 12, 14, 16]
    cases:                                     # optional: explicit rows, run after the product
      - {label: smooth, irregularities.rssi: []}
    output: results/speed_location             # optional; relative to this file's folder
    outputs: summary                           # summary (default) | histories | sampled | bag | a list

Every case is built into a full scenario and checked with ``check_scenario`` (every check of
ttbi_contact's ``build_simulation``, without assembling the models) before any case runs; the
first problem raises :class:`SweepError`, whose message names the sweep field, the value and
what is allowed.

A case is identified by the SHA-256 of its full scenario (``ttbi_common.scenario.scenario_hash``,
the same as ``scenario_sha256`` in the run's summary); ``case_id`` is its first 16 hex digits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

from ttbi_common.scenario import (ScenarioError, finite_number, load_scenario_file, load_yaml_mapping,
                                  scenario_hash, show_value)
from ttbi_contact.runner.simulation import bundled_scenarios, check_scenario, resolve_scenario

from .paths import PathError, has_path, parse_path, set_path

SWEEP_KEYS = ("name", "description", "base", "set", "parameters", "cases", "output", "outputs")
OUTPUT_KINDS = ("summary", "histories", "sampled", "bag")
RANGE_KEYS = ("start", "stop", "step")
MAX_RANGE_VALUES = 100_000
MAX_CASES = 10_000
"""Most cases of one sweep (each is checked before any runs; the paper's largest study has 153)."""
MAX_NAME_CHARS = 100
MAX_DESCRIPTION_CHARS = 4000
MAX_PATH_CHARS = 1024
CASE_ID_LENGTH = 16


class SweepError(ScenarioError):
    """A sweep file value that is not allowed: ``<field>: got <value>; <what is allowed>``.

    ``field`` names the place in the sweep file, e.g. ``parameters['vehicle.speed_kmh'].step``
    or ``cases[2]['irregularities.rssi[0].position_m']``.
    """


@dataclass(frozen=True)
class Case:
    """One run of a sweep.

    index: position in the sweep (0-based: product cases first, then explicit rows);
    parameters: the varied values, parameter path -> value (units: those of the scenario field);
    scenario: the full scenario dict of the case; scenario_sha256 / case_id: its identity.
    """

    index: int
    label: str
    parameters: dict
    scenario: dict
    scenario_sha256: str

    @property
    def case_id(self) -> str:
        return self.scenario_sha256[:CASE_ID_LENGTH]


@dataclass
class Sweep:
    """A validated sweep: its cases and where their results go."""

    name: str
    description: str
    base: str
    base_path: Path
    fixed: dict
    parameter_paths: list
    cases: list
    output_dir: Path
    outputs: tuple
    document: dict = field(repr=False, default_factory=dict)

    def case_by_id(self) -> dict:
        return {c.case_id: c for c in self.cases}


# ---------------------------------------------------------------------------------------------
# values
# ---------------------------------------------------------------------------------------------

def _number(value: Any, fieldname: str) -> float | int:
    """A finite int or float within +/-MAX_MAGNITUDE (numeric strings such as '1e-4', which YAML 1.1
    reads as text, too)."""
    try:
        number = finite_number(value, fieldname)
    except ScenarioError as exc:
        raise SweepError(fieldname, value, exc.allowed) from None
    return value if isinstance(value, int) else number


def _clean(value: float, step: float) -> float:
    """Round a range value to 12 digits below the step's magnitude (0.1 + 0.2 -> 0.3; no -0.0)."""
    digits = 12 - int(math.floor(math.log10(abs(step))))
    return round(value, digits) + 0.0


def range_values(spec: Mapping, fieldname: str) -> list:
    """The values of a range ``{start, stop, step}``: start, start + step, ..., up to stop included.

    ``step`` must be > 0 and ``stop`` >= ``start``; ints stay ints when all three are ints.
    Floating-point values are rounded so that a value meant to be 0 is exactly 0.
    """
    for key in spec:
        if key not in RANGE_KEYS:
            raise SweepError(f"{fieldname}.{key}", spec[key],
                             f"unknown key in a range; a range is {{start, stop, step}} (stop included)")
    for key in RANGE_KEYS:
        if key not in spec:
            raise SweepError(f"{fieldname}.{key}", None, "a range needs start, stop and step (stop included)")
    start = _number(spec["start"], f"{fieldname}.start")
    stop = _number(spec["stop"], f"{fieldname}.stop")
    step = _number(spec["step"], f"{fieldname}.step")
    if not step > 0:
        raise SweepError(f"{fieldname}.step", step, "must be > 0 (the range runs from start up to stop)")
    if stop < start:
        raise SweepError(fieldname, dict(spec), f"empty range: stop ({stop}) is below start ({start}); "
                         "need start <= stop")
    count = (stop - start) / step
    if not count < MAX_RANGE_VALUES:            # also an overflow to inf
        raise SweepError(fieldname, dict(spec), f"the range has more than {MAX_RANGE_VALUES} values; at most "
                         f"{MAX_RANGE_VALUES} allowed")
    n = int(math.floor(count + 1e-9)) + 1
    if all(isinstance(v, int) for v in (start, stop, step)):
        return [start + i * step for i in range(n)]
    return [_clean(start + i * step, step) for i in range(n)]


def parameter_values(spec: Any, fieldname: str) -> list:
    """The values of one parameter: a non-empty list, or a range mapping."""
    if isinstance(spec, list):
        if not spec:
            raise SweepError(fieldname, spec, "empty list of values; give at least one value")
        return list(spec)
    if isinstance(spec, Mapping):
        return range_values(spec, fieldname)
    raise SweepError(fieldname, spec, "expected a list of values or a range {start, stop, step}; "
                     "to give every case the same value use the 'set' section")


# ---------------------------------------------------------------------------------------------
# the file
# ---------------------------------------------------------------------------------------------

def _check_path(path: Any, fieldname: str, base: dict) -> str:
    try:
        parse_path(path)
    except PathError as exc:
        raise SweepError(fieldname, path, f"unknown parameter path: {exc}") from None
    return path


def _label(parameters: Mapping) -> str:
    if not parameters:
        return "base"
    parts = []
    for path, value in parameters.items():
        short = path.rsplit(".", 1)[-1]
        parts.append(f"{short}={_label_value(value)}")
    return ", ".join(parts)


def _label_value(value) -> str:
    """A parameter value as the case label shows it: str() of a scalar, flow YAML of a list or a
    mapping, cut to 40 characters (never expanding a large value first)."""
    if isinstance(value, (list, dict)):
        return _short_repr(value)
    if isinstance(value, str):
        return value if len(value) <= 40 and value.isprintable() else show_value(value, 40)
    text = show_value(value, 41)
    return str(value) if len(text) <= 40 else text[:37] + "..."


def _short_repr(value) -> str:
    text = show_value(value, 41)
    if len(text) <= 40:
        text = yaml.safe_dump(value, default_flow_style=True).strip()
    return text if len(text) <= 40 else text[:37] + "..."


def _name_and_description(doc: Mapping, sweep_name: Any) -> tuple:
    """The sweep's name (letters, digits, '_', '-', '.') and description (bounded text), checked."""
    if (not isinstance(sweep_name, str) or len(sweep_name) > MAX_NAME_CHARS
            or not sweep_name.replace("-", "_").replace(".", "_").isidentifier()):
        raise SweepError("name", sweep_name, f"expected a name of letters, digits, '_', '-' or '.' (at most "
                         f"{MAX_NAME_CHARS} characters)")
    description = doc.get("description") or ""
    if (not isinstance(description, str) or len(description) > MAX_DESCRIPTION_CHARS
            or not description.replace("\n", " ").replace("\t", " ").isprintable()):
        raise SweepError("description", description, f"expected a text of at most {MAX_DESCRIPTION_CHARS} "
                         "characters without control characters but line breaks and tabs")
    return sweep_name, description


def load_sweep_document(path: str | Path) -> dict:
    """Read a sweep YAML file into a dict (no validation beyond 'a mapping')."""
    return load_yaml_mapping(path, "sweep file", SweepError)


def load_sweep(source: str | Path | Mapping, *, output: str | Path | None = None, validate: bool = True,
               name: str | None = None) -> Sweep:
    """Read and validate a sweep (a YAML file path, or the same content as a dict).

    ``output`` overrides the file's ``output`` (relative to the current folder). Relative paths
    inside a file (``base``, ``output``) are relative to the file's folder; for a dict, to the
    current folder. With ``validate`` (default) every case's scenario goes through
    ``check_scenario``; any refusal raises SweepError naming the case and the parameter.

    The sections are checked in this order, so the first problem found is always the same one:
    the keys, name and description, ``base``, ``set``, ``parameters`` and ``cases``, ``outputs``
    and ``output``, then every case built and checked.
    """
    doc, folder, stem = _sweep_document(source)
    sweep_name, description = _name_and_description(doc, name or doc.get("name") or stem)
    base_name, base_path, base = _base_scenario(doc, folder)
    fixed, scenario0 = _fixed_values(doc, base)
    raw_cases = _raw_cases(doc, base, fixed)
    out_dir, extra = _outputs(doc, output, folder, sweep_name)
    cases, paths_seen = _build_cases(raw_cases, scenario0, fixed, base, validate)
    return Sweep(sweep_name, description, base_name, Path(base_path), dict(fixed), paths_seen, cases,
                 out_dir, extra, doc)


def _sweep_document(source: str | Path | Mapping) -> tuple:
    """(document, folder of relative paths, default name) of a sweep file or dict; its keys checked."""
    if isinstance(source, Mapping):
        doc, folder, stem = dict(source), Path.cwd(), "sweep"
    else:
        doc, folder, stem = load_sweep_document(source), Path(source).resolve().parent, Path(source).stem
    for key in doc:
        if key not in SWEEP_KEYS:
            raise SweepError(str(key), doc[key], f"unknown key in a sweep file; allowed keys are {list(SWEEP_KEYS)}")
    return doc, folder, stem


def _base_scenario(doc: Mapping, folder: Path) -> tuple:
    """(the ``base`` value, its scenario file, the loaded scenario) of a sweep document."""
    if "base" not in doc:
        raise SweepError("base", None, f"required: a bundled scenario name {sorted(bundled_scenarios())} "
                         "or a scenario YAML path")
    base_name = doc["base"]
    if not isinstance(base_name, str) or not base_name or len(base_name) > MAX_PATH_CHARS or "\x00" in base_name:
        raise SweepError("base", base_name, "expected a bundled scenario name or a YAML path (a string of at "
                         f"most {MAX_PATH_CHARS} characters)")
    candidate = folder / base_name
    try:
        base_path = resolve_scenario(str(candidate) if candidate.is_file() else base_name)
        base = load_scenario_file(base_path)
    except ScenarioError as exc:
        raise SweepError("base", base_name, exc.allowed) from None
    return base_name, base_path, base


def _fixed_values(doc: Mapping, base: dict) -> tuple:
    """(the ``set`` section, the base scenario with those values set)."""
    fixed = doc.get("set") or {}
    if not isinstance(fixed, Mapping):
        raise SweepError("set", fixed, "expected a mapping of parameter path -> value")
    scenario0 = base
    for p, v in fixed.items():
        f = f"set['{p}']"
        _check_path(p, f, base)
        try:
            scenario0 = set_path(scenario0, p, v)
        except PathError as exc:
            raise SweepError(f, v, f"unknown parameter path: {exc}") from None
    return fixed, scenario0


def _raw_cases(doc: Mapping, base: dict, fixed: Mapping) -> list:
    """The cases as (fieldname prefix for errors, label or None, parameters): the product of the
    ``parameters`` first, then the explicit ``cases`` rows."""
    params = doc.get("parameters") or {}
    if not isinstance(params, Mapping):
        raise SweepError("parameters", params, "expected a mapping of parameter path -> list of values or "
                         "{start, stop, step}")
    axes = []
    for p, spec in params.items():
        f = f"parameters['{p}']"
        _check_path(p, f, base)
        if p in fixed:
            raise SweepError(f, spec, f"'{p}' is also in 'set'; a path is either fixed or varied")
        axes.append((p, parameter_values(spec, f)))
    rows = doc.get("cases") or []
    if not isinstance(rows, list):
        raise SweepError("cases", rows, "expected a list of mappings parameter path -> value")
    if not axes and not rows:
        raise SweepError("parameters", params, "the sweep has no cases: give 'parameters' (non-empty) or "
                         "'cases' (a non-empty list)")

    raw_cases = []
    n_product = math.prod(len(values) for _, values in axes) if axes else 0
    if n_product + len(rows) > MAX_CASES:
        raise SweepError("parameters" if n_product > MAX_CASES else "cases", f"{n_product + len(rows)} cases",
                         f"at most {MAX_CASES} cases in one sweep (split it into several)")
    if axes:
        combos = [[]]
        for p, values in axes:
            combos = [c + [(p, v)] for c in combos for v in values]
        for combo in combos:
            raw_cases.append(("parameters", None, dict(combo)))
    for i, row in enumerate(rows):
        raw_cases.append(_case_row(i, row, base, fixed))
    return raw_cases


def _case_row(i: int, row: Any, base: dict, fixed: Mapping) -> tuple:
    """One explicit row of ``cases`` as (fieldname prefix, label or None, parameters), checked."""
    f = f"cases[{i}]"
    if not isinstance(row, Mapping):
        raise SweepError(f, row, "expected a mapping parameter path -> value (and an optional label)")
    row = dict(row)
    label = row.pop("label", None)
    if label is not None and not isinstance(label, str):
        raise SweepError(f"{f}.label", label, "expected a string")
    for p in row:
        _check_path(p, f"{f}['{p}']", base)
        if p in fixed:
            raise SweepError(f"{f}['{p}']", row[p], f"'{p}' is also in 'set'; a path is either fixed or varied")
    return f, label, row


def _outputs(doc: Mapping, output: str | Path | None, folder: Path, sweep_name: str) -> tuple:
    """(output folder, the extra outputs besides the summary: 'histories' or 'sampled', and/or 'bag')."""
    outputs = doc.get("outputs", "summary")
    kinds = [outputs] if isinstance(outputs, str) else outputs
    if not isinstance(kinds, list) or not kinds or any(k not in OUTPUT_KINDS for k in kinds):
        raise SweepError("outputs", outputs, f"expected one of {list(OUTPUT_KINDS)} or a list of them")
    if "histories" in kinds and "sampled" in kinds:
        raise SweepError("outputs", outputs, "'histories' or 'sampled', not both: the sampled arrays are a part of the "
                         "histories")
    extra = tuple(k for k in ("histories", "sampled", "bag") if k in kinds)
    if output is not None:
        out_dir = Path(output)
    elif doc.get("output") is not None:
        if not isinstance(doc["output"], str) or len(doc["output"]) > MAX_PATH_CHARS or "\x00" in doc["output"]:
            raise SweepError("output", doc["output"], f"expected a folder path (a string of at most "
                             f"{MAX_PATH_CHARS} characters)")
        out_dir = folder / doc["output"]
    else:
        out_dir = Path("output") / "sweeps" / sweep_name
    return out_dir, extra


def _build_cases(raw_cases: list, scenario0: dict, fixed: Mapping, base: dict, validate: bool) -> tuple:
    """(the Cases, the parameter paths in the order first seen): each case's scenario built from
    ``scenario0``, checked (with ``validate``) and hashed; two cases with one scenario are refused."""
    cases, seen = [], {}
    paths_seen: list = []
    for index, (prefix, label, values) in enumerate(raw_cases):
        scenario = scenario0
        for p, v in values.items():
            if p not in paths_seen:
                paths_seen.append(p)
            f = f"parameters['{p}']" if prefix == "parameters" else f"{prefix}['{p}']"
            try:
                scenario = set_path(scenario, p, v)
            except PathError as exc:
                raise SweepError(f, v, f"unknown parameter path: {exc}") from None
        if validate:
            _validate_case(scenario, index, prefix, values, fixed, base)
        digest = scenario_hash(scenario)
        if digest in seen:
            raise SweepError(f"{prefix}" if prefix != "parameters" else "parameters", values,
                             f"case {index} has the same scenario as case {seen[digest]}: each case must differ")
        seen[digest] = index
        cases.append(Case(index, label or _label(values), values, scenario, digest))
    return cases, paths_seen


def _validate_case(scenario: dict, index: int, prefix: str, values: Mapping, fixed: Mapping, base: dict) -> None:
    """The scenario check on the case; a refusal becomes a SweepError naming the parameter."""
    try:
        check_scenario(scenario)
    except ScenarioError as exc:
        field_path = exc.path[len("scenario."):] if exc.path.startswith("scenario.") else exc.path
        # Which sweep field set the refused scenario field? The longest parameter path that is
        # the field or lies on the way to it (or below it); else the scenario field itself.
        culprit, where = None, None
        for source, mapping in (("set", fixed), (prefix, values)):
            for p in mapping:
                if field_path == p or field_path.startswith(p + ".") or field_path.startswith(p + "[") \
                        or p.startswith(field_path + ".") or p.startswith(field_path + "["):
                    if culprit is None or len(p) > len(culprit):
                        culprit, where = p, source
        what = f"case {index} ({_label(values)})"
        # the sweep field: set['p'], parameters['p'] or cases[i]['p']
        f = f"{where}['{culprit}']"
        if culprit is not None and "unknown key" in exc.allowed and not has_path(base, culprit):
            raise SweepError(f, culprit, f"unknown parameter path: the scenario check says {exc}") from None
        if culprit is not None:
            value = fixed[culprit] if where == "set" else values[culprit]
            raise SweepError(f, value, f"refused by the scenario check in {what}: {exc}") from None
        raise SweepError(f"{prefix}", dict(values),
                         f"the scenario of {what} is refused by the scenario check: {exc}") from None
