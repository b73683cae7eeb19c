"""Scenario files: loading, and the checks every section uses to validate itself.

A scenario is one YAML file. Each package reads and validates its own section
(vehicle -> ttbi_vehicle, track/bridge/sensors -> ttbi_bridge, irregularities/contact/
solver/run -> ttbi_contact); this module only holds the shared vocabulary so that
every error names the field path, the value and what is allowed.

Reading a file is bounded before anything is built from it, so that no file, however
hostile, makes the loader raise anything but ScenarioError or run for long: at most
MAX_FILE_BYTES bytes of UTF-8 text without NUL bytes, YAML nesting at most MAX_DEPTH
levels deep, at most MAX_NODES values counted with every alias expanded (an alias
"bomb" of a few KB is refused while parsing), no alias of a collection inside itself.
Numbers read by :func:`get_number` must be finite and within +/-MAX_MAGNITUDE.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any, Iterable, Mapping

import yaml

MAX_FILE_BYTES = 1 << 20
"""Largest scenario or sweep file read (1 MiB; the bundled scenarios are below 4 KB)."""
MAX_DEPTH = 32
"""Deepest YAML nesting of mappings and lists accepted (the scenario format uses 5 levels)."""
MAX_NODES = 20_000
"""Most YAML values (scalars, lists, mappings) in a file, every alias counted as what it expands to
(the bundled scenarios have about 200; reading 20 000 takes about 0.3 s)."""
MAX_MAGNITUDE = 1.0e15
"""Largest magnitude of any number in a scenario (the largest physical value, a Young's modulus,
is about 2e11 Pa)."""
MAX_SHOWN_CHARS = 200
"""A value shown in an error message is cut to this many characters."""

_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_YAML_FAILURES = (yaml.YAMLError, ValueError, TypeError, OverflowError, RecursionError, AttributeError)


def show_value(value: Any, limit: int = MAX_SHOWN_CHARS) -> str:
    """repr() of a value for a message, at most ``limit`` characters, without ever expanding more
    than that (a huge or alias-shared structure is cut while it is written)."""
    parts: list = []
    _emit(value, parts, [limit + 1], 0)
    text = "".join(parts)
    return text if len(text) <= limit else text[:max(limit - 3, 0)] + "..."


def _emit(value: Any, parts: list, budget: list, depth: int) -> None:
    if budget[0] <= 0:
        return
    if isinstance(value, (dict, list, tuple)) and depth >= 8:
        text = "..."
    elif isinstance(value, (Mapping, list, tuple)):
        is_mapping = isinstance(value, Mapping)
        opening, closing = "{}" if is_mapping else "[]" if isinstance(value, list) else "()"
        parts.append(opening)
        budget[0] -= 1
        for i, item in enumerate(value.items() if is_mapping else value):
            if budget[0] <= 0:
                return
            if i:
                parts.append(", ")
                budget[0] -= 2
            if is_mapping:                  # key: value
                _emit(item[0], parts, budget, depth + 1)
                parts.append(": ")
                budget[0] -= 2
                item = item[1]
            _emit(item, parts, budget, depth + 1)
        text = closing
    elif isinstance(value, str):
        text = repr(value[:budget[0] + 1])
    elif isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 4 * MAX_SHOWN_CHARS:
        text = f"<an integer of {value.bit_length()} bits>"
    else:
        try:
            text = repr(value)[:budget[0] + 1]
        except Exception:                   # noqa: BLE001 - an object that cannot show itself
            text = f"<{type(value).__name__}>"
    parts.append(text)
    budget[0] -= len(text)


def show_text(text: Any, limit: int = MAX_SHOWN_CHARS) -> str:
    """A field path or other text from a file for a message: control characters (such as terminal
    escape sequences) written as escapes, cut to ``limit`` characters."""
    text = str(text) if not isinstance(text, str) else text
    text = text[:limit + 1]
    if not text.isprintable():
        text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    return text if len(text) <= limit else text[:max(limit - 3, 0)] + "..."


class ScenarioError(ValueError):
    """A scenario value that is not allowed.

    The message always reads ``<field path>: got <value>; <what is allowed>`` so that a
    user can find and fix the field without reading the code. The value is shown cut to
    MAX_SHOWN_CHARS characters and the path with control characters escaped.
    """

    def __init__(self, path: str, value: Any, allowed: str):
        self.path = path
        self.value = value
        self.allowed = allowed
        super().__init__(f"{show_text(path)}: got {show_value(value)}; {show_text(allowed, 20 * MAX_SHOWN_CHARS)}")


def load_yaml_mapping(path: str | Path, field: str = "scenario", error=None) -> dict:
    """Read a YAML file whose top level is a mapping into a plain dict (no other checks).

    Problems are raised as ``error`` (default ScenarioError) naming ``field``; the file is
    bounded as the module doc says before it is turned into Python values.
    """
    error = error or ScenarioError
    path = Path(path)
    try:
        if not path.is_file():
            raise error(field, str(path), "expected an existing YAML file")
        with path.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise error(field, str(path), f"expected a readable YAML file ({exc.strerror or exc})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise error(field, str(path), f"the file is larger than {MAX_FILE_BYTES} bytes (1 MiB), the most "
                    "a scenario or sweep file may have")
    data = parse_yaml_text(raw, field, str(path), error)
    if not isinstance(data, dict):
        raise error(field, type(data).__name__, "expected a mapping at the top level")
    return data


def parse_yaml_text(raw: bytes | str, field: str = "scenario", where: str = "", error=None):
    """The Python value of a YAML document (bytes: UTF-8), refused as ``error`` naming ``field``
    unless it is text within the bounds of the module doc."""
    error = error or ScenarioError
    shown = where or field
    if isinstance(raw, bytes):
        if b"\x00" in raw:
            raise error(field, shown, f"expected a YAML text file; byte {raw.index(0)} is NUL (binary data)")
        try:
            raw = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise error(field, shown, f"expected UTF-8 text; byte {exc.start} is not UTF-8") from None
    if len(raw) > MAX_FILE_BYTES:
        raise error(field, shown, f"the text is longer than {MAX_FILE_BYTES} characters")
    try:
        _check_structure(raw, field, shown, error)
        return yaml.load(raw, Loader=_LOADER)
    except _YAML_FAILURES as exc:
        if isinstance(exc, ScenarioError):
            raise
        raise error(field, shown, f"expected valid YAML ({show_text(exc, 2 * MAX_SHOWN_CHARS)})") from None


def _check_structure(text: str, field: str, shown: str, error) -> None:
    """Walk the YAML events once (libyaml when available): nesting depth, the number of values
    with aliases expanded, and aliases of a collection inside itself (module doc)."""
    expanded = 0
    sizes: dict = {}          # anchor -> values its node expands to
    open_nodes: list = []     # (anchor, expanded count at its start) of the open collections
    for event in yaml.parse(text, Loader=_LOADER):
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            if len(open_nodes) >= MAX_DEPTH:
                raise error(field, shown, f"YAML nested deeper than {MAX_DEPTH} levels")
            if event.anchor is not None:
                sizes.pop(event.anchor, None)
            open_nodes.append((event.anchor, expanded))
            expanded += 1
        elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            anchor, start = open_nodes.pop()
            if anchor is not None:
                sizes[anchor] = expanded - start
        elif isinstance(event, yaml.ScalarEvent):
            expanded += 1
            if event.anchor is not None:
                sizes[event.anchor] = 1
        elif isinstance(event, yaml.AliasEvent):
            if event.anchor not in sizes:
                raise error(field, shown, f"alias *{show_text(event.anchor, 40)} refers to no complete node "
                            "(undefined, or a collection used inside itself)")
            expanded += sizes[event.anchor]
        if expanded > MAX_NODES:
            raise error(field, shown, f"more than {MAX_NODES} YAML values with every alias expanded; "
                        "at most that many are allowed")


def load_scenario_file(path: str | Path) -> dict:
    """Read a scenario YAML file into a plain dict (no validation here)."""
    return load_yaml_mapping(path, "scenario")


def scenario_hash(scenario: Mapping) -> str:
    """SHA-256 of the scenario's canonical YAML dump: equal for equal content."""
    text = yaml.safe_dump(_plain(scenario), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _plain(obj):
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def check_keys(section: Mapping, path: str, allowed: Iterable[str], required: Iterable[str] = ()) -> None:
    """Refuse unknown keys and missing required keys in a mapping at ``path``."""
    if not isinstance(section, Mapping):
        raise ScenarioError(path, section, "expected a mapping")
    allowed = list(allowed)
    for key in section:
        if key not in allowed:
            raise ScenarioError(f"{path}.{key}", section[key], f"unknown key; allowed keys are {sorted(allowed)}")
    for key in required:
        if key not in section:
            raise ScenarioError(f"{path}.{key}", None, "this key is required")


def get_number(section: Mapping, key: str, path: str, default: Any = None, *, positive: bool = False,
               non_negative: bool = False, minimum: float | None = None, maximum: float | None = None) -> float:
    """Read a finite real number, with optional sign and range checks."""
    full = f"{path}.{key}"
    if key not in section:
        if default is None:
            raise ScenarioError(full, None, "this key is required (a number)")
        value = default
    else:
        value = section[key]
    if minimum is not None and maximum is not None:
        # A real number outside the range is told the range, however large; NaN and (for a
        # positive value) numbers <= 0 get their own messages below.
        real = _numeric(value)
        if (isinstance(real, (int, float)) and not isinstance(real, bool) and real == real
                and not minimum <= real <= maximum and not (positive and real <= 0)):
            raise ScenarioError(full, value, f"must be in [{minimum:g}, {maximum:g}]{_unit(key)}")
    value = finite_number(value, full)
    if positive and not value > 0:
        raise ScenarioError(full, value, "must be > 0")
    if non_negative and value < 0:
        raise ScenarioError(full, value, "must be >= 0")
    if minimum is not None and maximum is not None and not minimum <= value <= maximum:
        raise ScenarioError(full, value, f"must be in [{minimum:g}, {maximum:g}]{_unit(key)}")
    if minimum is not None and value < minimum:
        raise ScenarioError(full, value, f"must be >= {minimum}")
    if maximum is not None and value > maximum:
        raise ScenarioError(full, value, f"must be <= {maximum}")
    return value


def _unit(key: str) -> str:
    """' <unit>' from a key such as speed_kmh or length_m (the unit is the last part of the name)."""
    for suffix, unit in (("_kmh", "km/h"), ("_mps", "m/s"), ("_mps2", "m/s^2"), ("_m", "m"), ("_s", "s"),
                         ("_Hz", "Hz")):
        if key.endswith(suffix):
            return " " + unit
    return ""


def finite_number(value: Any, full: str) -> float:
    """``value`` as a float if it is a real number (or a numeric string) within +/-MAX_MAGNITUDE."""
    value = _numeric(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(full, value, "expected a finite number")
    if not -MAX_MAGNITUDE <= value <= MAX_MAGNITUDE:      # NaN fails this too; exact for any int
        raise ScenarioError(full, value, f"expected a finite number within +/-{MAX_MAGNITUDE:g}")
    return float(value)


def _numeric(value: Any) -> Any:
    """A numeric string as its float (YAML 1.1, so PyYAML, reads exponents without a dot, such as
    1e6, as strings); anything else as it is."""
    if isinstance(value, str) and len(value) <= 64:
        try:
            return float(value)
        except ValueError:
            pass
    return value


def get_int(section: Mapping, key: str, path: str, default: Any = None, *, minimum: int | None = None,
            maximum: int | None = None) -> int:
    """Read an integer, with optional bounds (never beyond +/-MAX_MAGNITUDE)."""
    full = f"{path}.{key}"
    value = section.get(key, default)
    if value is None:
        raise ScenarioError(full, None, "this key is required (an integer)")
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(full, value, "expected an integer")
    if minimum is not None and value < minimum:
        raise ScenarioError(full, value, f"must be >= {minimum}")
    if maximum is not None and value > maximum:
        raise ScenarioError(full, value, f"must be <= {maximum}")
    if abs(value) > MAX_MAGNITUDE:
        raise ScenarioError(full, value, f"expected an integer within +/-{MAX_MAGNITUDE:g}")
    return value


def get_choice(section: Mapping, key: str, path: str, choices: Iterable[str], default: str | None = None) -> str:
    """Read a string that must be one of ``choices``."""
    full = f"{path}.{key}"
    choices = list(choices)
    value = section.get(key, default)
    if value not in choices:
        raise ScenarioError(full, value, f"allowed values are {choices}")
    return value


def get_list(section: Mapping, key: str, path: str, default: Any = None, max_items: int | None = None,
             item_name: str = "items") -> list:
    """Read a list (an empty one is allowed) of at most ``max_items`` ``item_name`` (no limit
    when None)."""
    full = f"{path}.{key}"
    value = section.get(key, default)
    if value is None:
        raise ScenarioError(full, None, "this key is required (a list)")
    if not isinstance(value, list):
        raise ScenarioError(full, value, "expected a list")
    if max_items is not None and len(value) > max_items:
        raise ScenarioError(full, f"a list of {len(value)}", f"at most {max_items} {item_name}")
    return value


def get_section(scenario: Mapping, key: str, path: str = "", required: bool = True) -> dict:
    """Read a sub-mapping; an absent optional section reads as an empty dict."""
    full = f"{path}.{key}" if path else key
    if key not in scenario or scenario[key] is None:
        if required:
            raise ScenarioError(full, None, "this section is required")
        return {}
    value = scenario[key]
    if not isinstance(value, Mapping):
        raise ScenarioError(full, value, "expected a mapping")
    return dict(value)
