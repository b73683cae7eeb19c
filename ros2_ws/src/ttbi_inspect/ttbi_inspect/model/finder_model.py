"""The RSSI finder's model: everything the estimator learned offline, in one validated artifact.

The estimator (ttbi_inspect.estimator) takes a model and a pass and returns a pass estimate, the
way scikit-learn's ``predict`` takes a fitted estimator; the offline tools
(ttbi_inspect.offline: the response table, the threshold, the calibration; build_model puts them
together) make the model, like ``fit``. A model holds:

- ``scenario_key``: what it was made for, one hash per scenario part the learned values depend
  on (:func:`scenario_key`: the train without its speed and start, the track without its
  approach and exit lengths, the bridge, the contact model, the solver); ``made_for`` says it in
  words. The estimator refuses a pass of a scenario whose key differs (:meth:`FinderModel.check`:
  FinderModelMismatch names the parts that differ);
- the first stage's band, window and threshold (detect.py) and where on the span it looks;
- the second stage's template defect and sub-bands (locate.py), and the calibration of its
  position uncertainty (factor and floor);
- the response table of depth and length per kind (size.py), the priors it covers and its
  relative model error (the scale floor);
- the calibration of the train's kinematics (the speed's and the start's uncertainty);
- ``provenance``: how each value was obtained (commands, seeds, what was measured).

Stored as JSON (:meth:`FinderModel.save`, :func:`load_model`), checked when read: every field
present with the right type, the table's axes increasing and its scales finite and positive, the
bands inside each other. A file that fails a check is a FinderModelError naming the field.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from ttbi_common.scenario import ScenarioError

FORMAT = "ttbi-rssi-finder-model/1"
DEFAULT_MODEL_FILE = Path(__file__).with_name("calibrated_deck_one_car.json")
"""The bundled model: the calibrated 16 m deck of the RSSI bridge paper with the one-car train."""
KINDS = ("cavity", "bulge")
KEY_PARTS = ("vehicle", "track", "bridge", "contact", "solver")
"""The scenario parts a model depends on (:func:`scenario_key`)."""
KEY_IGNORED = {"vehicle": ("speed_mps", "leading_wheel_start_m", "acceleration_mps2"),
               "track": ("approach_length_m", "exit_length_m")}
"""What of a part does not change what a model learned: the speed is an axis of the response table
(and of the pass), the start position only shifts the pass in time, the speed change is the pass's
own (estimated with the speed), and the approach and exit lengths are cut to the train for every
twin run of the finder."""
KEY_IGNORED_WHEN_NONE = {"vehicle": ("hslm",)}
"""Fields left out of a part's key where they are None (a vehicle of another type than hslm), so
that a key does not change when a field is added for another type."""


class FinderModelError(ScenarioError):
    """A model file that cannot be used: ``<field>: got <value>; <allowed>``."""


class FinderModelMismatch(ScenarioError):
    """A pass of a scenario the model was not made for."""


def _canonical(value):
    """A value of a parsed scenario part as plain JSON, floats to 12 significant digits."""
    if dataclasses.is_dataclass(value):
        return {f.name: _canonical(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(f"{float(value):.12g}")
    if isinstance(value, np.integer):
        return int(value)
    return value


def scenario_key(scenario: dict) -> dict:
    """Part -> a 16-hex-digit hash of the parsed part (KEY_PARTS, less KEY_IGNORED): equal for two
    scenarios whose trains, tracks, bridges, contact models and solvers are the same, however
    their files write the numbers."""
    from ttbi_bridge.track_bridge_scenario import parse_bridge, parse_track
    from ttbi_contact.mechanics.contact_model import parse_contact
    from ttbi_contact.solver.stm import parse_solver
    from ttbi_vehicle.vehicle_scenario import parse_vehicle

    parsed = {"vehicle": parse_vehicle(scenario), "track": parse_track(scenario), "bridge": parse_bridge(scenario),
              "contact": parse_contact(scenario), "solver": parse_solver(scenario)}
    key = {}
    for part in KEY_PARTS:
        values = _canonical(parsed[part])
        for name in KEY_IGNORED.get(part, ()):
            values.pop(name, None)
        for name in KEY_IGNORED_WHEN_NONE.get(part, ()):
            if values.get(name, 0) is None:
                values.pop(name)
        text = json.dumps(values, sort_keys=True)
        key[part] = hashlib.sha256(text.encode()).hexdigest()[:16]
    return key


def describe_scenario(scenario: dict) -> str:
    """What a model made on ``scenario`` is for, in words: its name, train and bridge."""
    vehicle, bridge = scenario.get("vehicle") or {}, scenario.get("bridge") or {}
    train = (f"{vehicle.get('number_of_cars', 1)} car(s)" if vehicle.get("type") == "train"
             else str(vehicle.get("type", "vehicle")))
    return f"{scenario.get('name', 'a scenario')}: {train} on a {bridge.get('length_m', '?')} m bridge"


@dataclass(frozen=True)
class ResponseTable:
    """The twin's defect response of one kind on the template's, per sub-band: ``scale[v, l, d, k]``
    at speeds ``speeds_kmh``, lengths ``lengths_m`` and depths ``depths_m`` (offline/response_table.py)."""

    speeds_kmh: tuple
    lengths_m: tuple
    depths_m: tuple
    scale: np.ndarray

    def to_json(self) -> dict:
        return {"speeds_kmh": list(self.speeds_kmh), "lengths_m": list(self.lengths_m),
                "depths_m": list(self.depths_m), "scale": self.scale.tolist()}


@dataclass(frozen=True)
class FinderModel:
    """The learned values of the finder (module doc). Lengths in m, frequencies in Hz, times in s."""

    scenario_key: dict
    made_for: str
    threshold: float                      # first stage: score above which an RSSI is reported
    band_hz: tuple                        # first stage: band-pass (low, high); high capped at 0.45 fs
    ring_s: float                         # first stage: window after each strike
    end_margin_m: float                   # candidate positions this far from the bridge ends
    grid_step_m: float                    # spacing of the candidate positions
    template_depth_m: float               # second stage: the template cavity (a bulge's is its mirror)
    template_length_m: float
    sub_bands_hz: tuple                   # second stage: ((low, high), ...) the template's scale is measured in
    position_stat_factor: float           # calibrated position sigma = sqrt((k s)^2 + q^2 + f^2): k
    position_floor_m: float               # ... and f
    scale_floor: float                    # relative model error of the response table
    depth_prior_m: tuple                  # uniform prior of the depth (low, high)
    length_prior_m: tuple                 # uniform prior of the length (low, high)
    reference_x_m: float                  # where on the span the table's defects were
    tables: dict                          # kind -> ResponseTable
    provenance: dict = field(default_factory=dict)
    kinematics_calibration: dict = field(default_factory=dict)
    """The train's kinematics' uncertainty on the tuning passes (offline/calibrate.py):
    speed_sigma_factor (on the fit's half-width) and x0_sigma_m (m); empty: not calibrated."""

    # ------------------------------------------------------------------ use
    def check(self, scenario: dict) -> None:
        """FinderModelMismatch unless ``scenario`` has this model's key (the parts that differ named)."""
        key = scenario_key(scenario)
        differ = [part for part in KEY_PARTS if key[part] != self.scenario_key.get(part)]
        if differ:
            raise FinderModelMismatch(
                "--scenario", scenario.get("name", "(unnamed)"),
                f"a scenario of the finder model's train, track and bridge ({self.made_for}); this one's "
                f"{', '.join(differ)} differ: make a model for it (python -m ttbi_inspect.offline.build_model "
                "--scenario S --output MODEL.json) and pass --model MODEL.json")

    def table(self, kind: str) -> ResponseTable:
        return self.tables[kind]

    # ------------------------------------------------------------------ files
    def to_json(self) -> dict:
        out = {"format": FORMAT}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "tables":
                value = {kind: table.to_json() for kind, table in value.items()}
            elif isinstance(value, tuple):
                value = [list(v) if isinstance(v, tuple) else v for v in value]
            out[f.name] = value
        return out

    def save(self, path: str | Path) -> Path:
        """Write the model as JSON (to a temporary file first: a reader never sees half a model)."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(self.to_json(), indent=1) + "\n")
        tmp.replace(path)
        return path


def _number(data: dict, name: str, where: str, low: float = -math.inf, high: float = math.inf) -> float:
    value = data.get(name)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
        raise FinderModelError(f"{where}.{name}", value, f"a number in [{low:g}, {high:g}]")
    return float(value)


def _pair(data: dict, name: str, where: str, low: float = 0.0) -> tuple:
    value = data.get(name)
    if (not isinstance(value, list) or len(value) != 2 or any(isinstance(v, bool) or not isinstance(v, (int, float))
                                                               for v in value) or not low <= value[0] < value[1]):
        raise FinderModelError(f"{where}.{name}", value, f"[low, high] with {low:g} <= low < high")
    return (float(value[0]), float(value[1]))


def _axis(data: dict, name: str, where: str) -> tuple:
    value = data.get(name)
    if (not isinstance(value, list) or len(value) < 2 or not all(isinstance(v, (int, float)) and v > 0 for v in value)
            or any(b <= a for a, b in zip(value[:-1], value[1:]))):
        raise FinderModelError(f"{where}.{name}", value, "at least 2 positive values, increasing")
    return tuple(float(v) for v in value)


def model_from_json(data: dict, where: str = "model") -> FinderModel:
    """A checked FinderModel from its JSON (FinderModelError naming the first field that is wrong)."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise FinderModelError(f"{where}.format", None if not isinstance(data, dict) else data.get("format"),
                               f"'{FORMAT}' (a model written by ttbi_inspect.offline.build_model)")
    key = data.get("scenario_key")
    if not isinstance(key, dict) or set(key) != set(KEY_PARTS) or not all(isinstance(v, str) for v in key.values()):
        raise FinderModelError(f"{where}.scenario_key", key, f"one hash per part: {', '.join(KEY_PARTS)}")
    sub_bands = data.get("sub_bands_hz")
    if not isinstance(sub_bands, list) or not sub_bands:
        raise FinderModelError(f"{where}.sub_bands_hz", sub_bands, "a list of [low, high] bands (Hz)")
    sub = tuple(_pair({"band": b}, "band", f"{where}.sub_bands_hz[{i}]") for i, b in enumerate(sub_bands))
    band = _pair(data, "band_hz", where)
    if any(lo < band[0] or hi > band[1] for lo, hi in sub):
        raise FinderModelError(f"{where}.sub_bands_hz", sub_bands, f"bands inside band_hz {list(band)}")
    tables = {}
    raw = data.get("tables")
    if not isinstance(raw, dict) or set(raw) != set(KINDS):
        raise FinderModelError(f"{where}.tables", None if not isinstance(raw, dict) else sorted(raw),
                               f"one table per kind: {', '.join(KINDS)}")
    for kind in KINDS:
        t, w = raw[kind], f"{where}.tables.{kind}"
        axes = [_axis(t, name, w) for name in ("speeds_kmh", "lengths_m", "depths_m")]
        scale = np.asarray(t.get("scale"), dtype=float) if isinstance(t.get("scale"), list) else None
        shape = tuple(len(a) for a in axes) + (len(sub),)
        if scale is None or scale.shape != shape or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
            raise FinderModelError(f"{w}.scale", None if scale is None else list(scale.shape),
                                   f"finite positive scales of shape {list(shape)} (speeds, lengths, depths, sub-bands)")
        tables[kind] = ResponseTable(*axes, scale)
    text = data.get("made_for")
    if not isinstance(text, str) or not text:
        raise FinderModelError(f"{where}.made_for", text, "a text saying what the model was made for")
    provenance = data.get("provenance", {})
    if not isinstance(provenance, dict):
        raise FinderModelError(f"{where}.provenance", provenance, "a mapping")
    kinematics = data.get("kinematics_calibration", {})
    if not isinstance(kinematics, dict) or any(isinstance(v, bool) or not isinstance(v, (int, float)) or v < 0
                                               for v in kinematics.values()):
        raise FinderModelError(f"{where}.kinematics_calibration", kinematics,
                               "a mapping of non-negative numbers (speed_sigma_factor, x0_sigma_m, ...)")
    return FinderModel(
        scenario_key=dict(key), made_for=text,
        threshold=_number(data, "threshold", where, 0.0), band_hz=band,
        ring_s=_number(data, "ring_s", where, 1e-4, 1.0),
        end_margin_m=_number(data, "end_margin_m", where, 0.0, 10.0),
        grid_step_m=_number(data, "grid_step_m", where, 1e-4, 1.0),
        template_depth_m=_number(data, "template_depth_m", where, 1e-6, 0.02),
        template_length_m=_number(data, "template_length_m", where, 1e-3, 10.0),
        sub_bands_hz=sub,
        position_stat_factor=_number(data, "position_stat_factor", where, 0.0, 100.0),
        position_floor_m=_number(data, "position_floor_m", where, 0.0, 10.0),
        scale_floor=_number(data, "scale_floor", where, 0.0, 10.0),
        depth_prior_m=_pair(data, "depth_prior_m", where), length_prior_m=_pair(data, "length_prior_m", where),
        reference_x_m=_number(data, "reference_x_m", where, 0.0),
        tables=tables, provenance=provenance, kinematics_calibration=dict(kinematics))


def load_model(path: str | Path) -> FinderModel:
    """The checked model of a JSON file (FinderModelError: unreadable or wrong, naming the field)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise FinderModelError("--model", str(path), f"a readable finder model JSON file ({exc})") from None
    return model_from_json(data, where=f"model {Path(path).name}")


@lru_cache(maxsize=1)
def default_model() -> FinderModel:
    """The bundled model (DEFAULT_MODEL_FILE), read once per process."""
    return load_model(DEFAULT_MODEL_FILE)
