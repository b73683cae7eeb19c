"""The ``track``, ``bridge`` and ``sensors`` sections of a scenario file: checks and defaults.

Coordinates: x (m) runs along the track in the direction of travel, x = 0 at the start of the
bridge (the first abutment); the bridge occupies [0, bridge.length_m]. Values are per rail
(half-track model, one rail, one wheel per axle): see README "Scenario files".
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ttbi_common.scenario import (ScenarioError, check_keys, get_choice, get_int, get_list, get_number,
                                  get_section)

from .rail_interface import HANDOVER_LENGTH_M
from .track_waves import band_top_Hz, least_decay_rate, rule_approach_length_m

TRACK_MODELS = ("ballasted", "none")
BEAM_THEORIES = ("timoshenko", "euler_bernoulli")


@dataclass(frozen=True)
class TrackParameters:
    """Rail on discrete supports (paper section 2.2; Zhai, Wang and Lin 2004), per rail."""

    model: str                       # "ballasted", or "none" (loads act on the bridge beam itself)
    approach_length_m: float         # modelled track before the bridge (m; default: track_waves' rule)
    exit_length_m: float             # modelled track after the bridge (m; the same)
    sleeper_spacing_m: float
    rail_elements_per_bay: int
    sleeper_offset_m: float          # x of one sleeper, relative to the bridge start
    rail_E_Pa: float
    rail_I_m4: float
    rail_mass_kg_per_m: float
    pad_k_N_per_m: float
    pad_c_Ns_per_m: float
    sleeper_mass_kg: float
    ballast_mass_kg: float
    ballast_k_N_per_m: float
    ballast_c_Ns_per_m: float
    ballast_shear_k_N_per_m: float
    ballast_shear_c_Ns_per_m: float
    subgrade_k_N_per_m: float
    subgrade_c_Ns_per_m: float
    deck_k_N_per_m: float            # ballast on the bridge deck
    deck_c_Ns_per_m: float
    # Ballast shear springs (interlocking of neighbouring ballast blocks): between two ballast
    # masses on the deck, and across each bridge end (one ballast mass on the deck, one on the
    # subgrade: where the expansion joint is). Off the bridge they always act.
    ballast_shear_on_deck: bool = True
    ballast_shear_at_bridge_ends: bool = True


@dataclass(frozen=True)
class BridgeParameters:
    """Timoshenko beam bridge (paper section 2.3), direct stiffness method."""

    length_m: float
    supports_m: tuple
    E_Pa: float
    G_Pa: float
    shear_coefficient: float
    area_m2: float
    I_m4: float
    density_kg_per_m3: float
    max_element_length_m: float
    damping_ratio: float
    damping_modes: tuple             # the two bridge modes (1-based) given damping_ratio (Rayleigh)
    beam_theory: str = "timoshenko"  # or "euler_bernoulli" (no shear deformation, no rotary inertia)

    @property
    def mass_per_length_kg_per_m(self) -> float:
        return self.density_kg_per_m3 * self.area_m2


@dataclass(frozen=True)
class SensorStation:
    name: str
    position_m: float


@dataclass(frozen=True)
class SensorParameters:
    stations: tuple = field(default_factory=tuple)
    sample_rate_Hz: float = 1000.0


MAX_RULE_LENGTH_M = 500.0
"""Longest approach the rule may set (m); a track whose waves need more must be given its lengths."""


def parse_track(scenario: dict) -> TrackParameters:
    """Validate the ``track`` section (absent -> defaults of parameters.md, Zhai et al. 2004).

    ``approach_length_m`` and ``exit_length_m`` not given: the rule of ttbi_bridge.track_waves
    (the handover zone plus the distance over which the track's waves decay to 1e-3), from the
    track and the sensors' sample rate; given: at least the handover zone (HANDOVER_LENGTH_M),
    which must lie off the bridge."""
    sec = get_section(scenario, "track", required=False)
    p = "track"
    check_keys(sec, p, ["model", "approach_length_m", "exit_length_m", "sleeper_spacing_m",
                        "rail_elements_per_bay", "sleeper_offset_m", "rail", "pad", "sleeper", "ballast",
                        "subgrade", "deck", "source"])
    model = get_choice(sec, "model", p, TRACK_MODELS, default="ballasted")
    rail = get_section(sec, "rail", p, required=False)
    check_keys(rail, p + ".rail", ["youngs_modulus_Pa", "second_moment_m4", "mass_per_length_kg_per_m"])
    pad = get_section(sec, "pad", p, required=False)
    check_keys(pad, p + ".pad", ["stiffness_N_per_m", "damping_Ns_per_m"])
    sleeper = get_section(sec, "sleeper", p, required=False)
    check_keys(sleeper, p + ".sleeper", ["mass_kg"])
    ballast = get_section(sec, "ballast", p, required=False)
    check_keys(ballast, p + ".ballast", ["mass_kg", "stiffness_N_per_m", "damping_Ns_per_m",
                                         "shear_stiffness_N_per_m", "shear_damping_Ns_per_m",
                                         "shear_on_deck", "shear_at_bridge_ends"])
    subgrade = get_section(sec, "subgrade", p, required=False)
    check_keys(subgrade, p + ".subgrade", ["stiffness_N_per_m", "damping_Ns_per_m"])
    deck = get_section(sec, "deck", p, required=False)
    check_keys(deck, p + ".deck", ["stiffness_N_per_m", "damping_Ns_per_m"])
    spacing = get_number(sec, "sleeper_spacing_m", p, 0.6, positive=True)
    bridge_len = get_number(get_section(scenario, "bridge"), "length_m", "bridge", positive=True)
    default_offset = 0.5 * (bridge_len % spacing) if bridge_len % spacing > 1e-9 else 0.5 * spacing
    subgrade_k = get_number(subgrade, "stiffness_N_per_m", p + ".subgrade", 7.75e7, positive=True)
    subgrade_c = get_number(subgrade, "damping_Ns_per_m", p + ".subgrade", 3.115e4, non_negative=True)
    lengths = {key: _track_length(sec, key) if key in sec else None for key in ("approach_length_m", "exit_length_m")}
    track = TrackParameters(
        model=model,
        approach_length_m=0.0 if lengths["approach_length_m"] is None else lengths["approach_length_m"],
        exit_length_m=0.0 if lengths["exit_length_m"] is None else lengths["exit_length_m"],
        sleeper_spacing_m=spacing,
        rail_elements_per_bay=get_int(sec, "rail_elements_per_bay", p, 2, minimum=1),
        sleeper_offset_m=get_number(sec, "sleeper_offset_m", p, default_offset, minimum=0.0, maximum=spacing),
        rail_E_Pa=get_number(rail, "youngs_modulus_Pa", p + ".rail", 2.059e11, positive=True),
        rail_I_m4=get_number(rail, "second_moment_m4", p + ".rail", 3.217e-5, positive=True),
        rail_mass_kg_per_m=get_number(rail, "mass_per_length_kg_per_m", p + ".rail", 60.64, positive=True),
        pad_k_N_per_m=get_number(pad, "stiffness_N_per_m", p + ".pad", 6.5e7, positive=True),
        pad_c_Ns_per_m=get_number(pad, "damping_Ns_per_m", p + ".pad", 7.5e4, non_negative=True),
        sleeper_mass_kg=get_number(sleeper, "mass_kg", p + ".sleeper", 125.5, positive=True),
        ballast_mass_kg=get_number(ballast, "mass_kg", p + ".ballast", 531.4, positive=True),
        ballast_k_N_per_m=get_number(ballast, "stiffness_N_per_m", p + ".ballast", 1.3775e8, positive=True),
        ballast_c_Ns_per_m=get_number(ballast, "damping_Ns_per_m", p + ".ballast", 5.88e4, non_negative=True),
        ballast_shear_k_N_per_m=get_number(ballast, "shear_stiffness_N_per_m", p + ".ballast", 7.84e7,
                                           non_negative=True),
        ballast_shear_c_Ns_per_m=get_number(ballast, "shear_damping_Ns_per_m", p + ".ballast", 8.0e4,
                                            non_negative=True),
        subgrade_k_N_per_m=subgrade_k,
        subgrade_c_Ns_per_m=subgrade_c,
        deck_k_N_per_m=get_number(deck, "stiffness_N_per_m", p + ".deck", subgrade_k, positive=True),
        deck_c_Ns_per_m=get_number(deck, "damping_Ns_per_m", p + ".deck", subgrade_c, non_negative=True),
        ballast_shear_on_deck=_get_flag(ballast, "shear_on_deck", p + ".ballast", True),
        ballast_shear_at_bridge_ends=_get_flag(ballast, "shear_at_bridge_ends", p + ".ballast", True),
    )
    if model != "ballasted" or all(v is not None for v in lengths.values()):
        return track
    rate = get_number(get_section(scenario, "sensors", required=False), "sample_rate_Hz", "sensors", 1000.0,
                      positive=True)
    rule = rule_length_m(track, rate)
    return replace(track, **{key: rule for key, value in lengths.items() if value is None})


def rule_length_m(track: TrackParameters, sample_rate_Hz: float) -> float:
    """The modelled approach (and exit) the rule of ttbi_bridge.track_waves gives this track (m),
    refused with the numbers when it would be longer than MAX_RULE_LENGTH_M (a track whose
    waves hardly decay: its lengths must then be given)."""
    template = replace(track, approach_length_m=0.0, exit_length_m=0.0)      # one cache entry per track
    try:
        length = rule_approach_length_m(template, float(sample_rate_Hz), HANDOVER_LENGTH_M)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError):
        length = math.inf
    if not length <= MAX_RULE_LENGTH_M:
        top = band_top_Hz(track, sample_rate_Hz)
        try:
            rate, where = least_decay_rate(template, top)
            why = f"its waves near {where:.0f} Hz decay by only {8.686 * rate:.3g} dB/m"
        except (ArithmeticError, ValueError, np.linalg.LinAlgError):
            why = f"a sleeper bay of this track has an undamped resonance below {top:.0f} Hz"
        raise ScenarioError("track.approach_length_m", None,
                            f"not given, and the rule for it (the handover zone plus the distance over which the "
                            f"track's waves up to {top:.0f} Hz decay to 1e-3) asks for more than "
                            f"{MAX_RULE_LENGTH_M:g} m: {why}; give track.approach_length_m and exit_length_m")
    return length


def _track_length(section: dict, key: str) -> float:
    """An approach or exit length given in the scenario (m): at least the handover zone."""
    value = get_number(section, key, "track", positive=True)
    if value < HANDOVER_LENGTH_M:
        raise ScenarioError(f"track.{key}", value,
                            f"must be >= {HANDOVER_LENGTH_M:g} m: the modelled track's last {HANDOVER_LENGTH_M:g} m at "
                            "each end are the zone where wheels pass between it and the track beyond, off the bridge")
    return value


def _get_flag(section: dict, key: str, path: str, default: bool) -> bool:
    """A true/false switch (absent: ``default``)."""
    value = section.get(key, default)
    if not isinstance(value, bool):
        raise ScenarioError(f"{path}.{key}", value, "true or false")
    return value


def parse_bridge(scenario: dict) -> BridgeParameters:
    """Validate the ``bridge`` section."""
    sec = get_section(scenario, "bridge")
    p = "bridge"
    check_keys(sec, p, ["length_m", "supports_m", "youngs_modulus_Pa", "shear_modulus_Pa", "shear_coefficient",
                        "area_m2", "second_moment_m4", "density_kg_per_m3", "max_element_length_m", "damping",
                        "beam_theory", "source"],
               required=["length_m", "youngs_modulus_Pa", "area_m2", "second_moment_m4", "density_kg_per_m3"])
    length = get_number(sec, "length_m", p, positive=True)
    supports = get_list(sec, "supports_m", p, [0.0, length])
    if len(supports) < 2:
        raise ScenarioError(p + ".supports_m", supports, "at least two supports are needed")
    for i, s in enumerate(supports):
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not 0.0 <= s <= length:
            raise ScenarioError(f"{p}.supports_m[{i}]", s, f"a support position in [0, {length}] m")
    if len(set(float(s) for s in supports)) != len(supports):
        raise ScenarioError(p + ".supports_m", supports, "support positions must be distinct")
    E = get_number(sec, "youngs_modulus_Pa", p, positive=True)
    damping = get_section(sec, "damping", p, required=False)
    check_keys(damping, p + ".damping", ["ratio", "modes"])
    modes = get_list(damping, "modes", p + ".damping", [1, 2])
    if (len(modes) != 2 or any(isinstance(m, bool) or not isinstance(m, int) or m < 1 for m in modes)
            or modes[0] == modes[1]):
        raise ScenarioError(p + ".damping.modes", modes, "two different mode numbers >= 1, e.g. [1, 2]")
    return BridgeParameters(
        length_m=length,
        supports_m=tuple(sorted(float(s) for s in supports)),
        E_Pa=E,
        G_Pa=get_number(sec, "shear_modulus_Pa", p, E / 2.4, positive=True),
        shear_coefficient=get_number(sec, "shear_coefficient", p, 5.0 / 6.0, positive=True),
        area_m2=get_number(sec, "area_m2", p, positive=True),
        I_m4=get_number(sec, "second_moment_m4", p, positive=True),
        density_kg_per_m3=get_number(sec, "density_kg_per_m3", p, positive=True),
        max_element_length_m=get_number(sec, "max_element_length_m", p, 0.6, positive=True),
        damping_ratio=get_number(damping, "ratio", p + ".damping", 0.02, non_negative=True, maximum=1.0),
        damping_modes=tuple(modes),
        beam_theory=get_choice(sec, "beam_theory", p, BEAM_THEORIES, default="timoshenko"),
    )


def bridge_sha256(scenario: dict) -> str:
    """SHA-256 of the scenario's bridge as parsed (:func:`parse_bridge`: defaults filled in, the
    ``source`` note left out), as JSON with sorted keys and its numbers to 12 significant digits:
    equal for one bridge however a file writes it, whatever train crosses it, and different for
    another bridge. A run's bag carries it (custom_data ``bridge_sha256``), so that the passes of
    one bridge can be told from another's."""
    def plain(value):
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        if isinstance(value, float):
            return float(f"{value:.12g}")
        return value

    params = {k: plain(v) for k, v in asdict(parse_bridge(scenario)).items()}
    return hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()


def parse_sensors(scenario: dict, bridge: BridgeParameters) -> SensorParameters:
    """Validate the ``sensors`` section; default stations: the 1/8 points of the span."""
    sec = get_section(scenario, "sensors", required=False)
    p = "sensors"
    check_keys(sec, p, ["stations", "sample_rate_Hz"])
    L = bridge.length_m
    default = [{"name": f"span_{k}_8", "position_m": k * L / 8.0} for k in range(1, 8)]
    raw = get_list(sec, "stations", p, default)
    if not raw:
        raise ScenarioError(p + ".stations", raw, "at least one sensor station")
    stations = []
    for i, item in enumerate(raw):
        path = f"{p}.stations[{i}]"
        if isinstance(item, (int, float)) and not isinstance(item, bool):
            item = {"position_m": item}
        check_keys(item, path, ["name", "position_m"], required=["position_m"])
        x = get_number(item, "position_m", path)
        if not 0.0 <= x <= L:
            raise ScenarioError(path + ".position_m", x, f"a sensor station must be on the bridge, in [0, {L}] m")
        name = item.get("name", f"x_{int(round(x * 1000))}mm")
        if not isinstance(name, str) or not name or not (name[0].isalpha()) or not all(
                c.isalnum() or c == "_" for c in name):
            raise ScenarioError(path + ".name", name,
                                "a ROS topic name token: letters, digits and '_', starting with a letter")
        stations.append(SensorStation(name, x))
    names = [s.name for s in stations]
    if len(set(names)) != len(names):
        raise ScenarioError(p + ".stations", names, "station names must be unique")
    rate = get_number(sec, "sample_rate_Hz", p, 1000.0, positive=True)
    return SensorParameters(tuple(stations), rate)
