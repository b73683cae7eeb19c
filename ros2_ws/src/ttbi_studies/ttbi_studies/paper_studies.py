"""The paper's parametric studies as sweep documents, for two bridge families and four contact variants.

Studies (the RSSI bridge paper, section 4); x = 0 is the bridge start, span 16 m, 3 cars,
R = 0.45 m, RSSI 60 mm x 1.5 mm cavity unless said:

- ``fig09``: 140 km/h, RSSI at the quarter point (x = 4 m) and the smooth rail; histories kept
  (Figures 9 and 10, the band split);
- ``grid``: speed x RSSI centre at the nine 1/8 points 0, 2, ..., 16 m (Figures 11 and 12); sampled
  histories kept (ttbi_studies.sampled: the deck records and the train's load, for F11c);
- ``grid_smooth``: the same speeds on the smooth rail (the reference for the RSSI effect);
- ``mode2``: the model's own mode-2 speed v = 2.5 m x f2 (loaded f2; ttbi_studies.paper_bridges),
  RSSI at the seven interior 1/8 points and the smooth rail; sampled histories kept (the band split
  of the RSSI's part where the paper sees mode 2: F11a/b, F10);
- ``mode2_paper_f2``: the same on the bridge with its loaded f2 moved to the paper's 20 Hz (f1 kept),
  at its own 2.5 m x f2 speed (180 km/h);
- ``speed_length``: RSSI at L/4, lengths 0.3 and 1 m (longer than l* = pi sqrt(2 A R) = 115 mm, the
  shortest 1.5 mm cavity the wheel follows) at 40, 80, ..., 200 km/h; sampled histories kept (with the
  grid's 60 mm at L/4: how the RSSI's effect goes with speed for a bridged and a followed defect, F11c);
- ``f12_ablation``: smooth rail and RSSI at the bridge start (over the end connection) and at
  midspan, at one speed, on the family's model, with the ballast shear across the bridge ends
  switched the other way, and on a deck that does not bend (I = 300 m^4): where the largest
  ballast-deck connection force sits and why (F12);
- ``fig13``: RSSI length 40 mm .. 1 m (dense near the force maximum), 0.5 mm deep cavity, at
  midspan, 100 km/h;
- ``fig14``: RSSI amplitude -0.8 .. +0.8 mm in 0.1 mm steps (0 included: an RSSI of height 0 is a
  smooth rail with the fine steps and wide contact zone of an RSSI), 60 mm long, at midspan,
  100 km/h, plus the smooth rail; histories kept (the low-pass variant (d) is read from them);
- ``ablation_<v>``: Figure 9's pair and Figure 14's sweep (0.4 mm steps) under contact variant v.

Bridge families (``FAMILIES``): ``light``, today's half deck of 10 t/m per rail (bundled
``paper_base_140kmh_rssi_quarter``), and ``calibrated``, the heavier deck whose smooth 100 km/h
peak deck acceleration is near the paper's 0.05 m/s^2 (bundled
``paper_calibrated_140kmh_rssi_quarter``). The light family's study names are those of earlier
versions (``paper_grid`` ...), so ``python -m ttbi_studies.benchmark`` output is reused.

Contact variants (``VARIANTS``): (a) multi-point nonlinear Hertz with separation (the default);
(b) linearised Hertz without separation; (c) the rigid-wheel path (Figure 6's envelope) as the
input profile, single-point contact; (d) (a)'s contact force low-pass filtered at 500 Hz and 1 kHz,
read from (a)'s own runs (the filter changes only what is reported).

Budget (``scripts/reproduce_paper.sh``, 2 workers, under 10 minutes on the 2-core AMD EPYC VM): both families' grids at
20 km/h steps (9 speeds x 9 places, 81 + 9 cases each); Figure 13 with 14 / 9 lengths; Figure 14
at 0.2 mm steps; the ablation's amplitude sweep at 0.4 mm steps. ``paper_grid=True``
(``--paper-grid``) runs the light family's grid at the paper's 10 km/h steps instead (its 153
cases, about 5 minutes more on 2 cores). A case of the 3-car model takes 1 to 15 s of CPU: the
run lasts longer at low speed.

``quick=True``: a coarse subset on a short model (1 car, 30 m of track before and after the
bridge), for tests and a first look: every study is there, with few cases.
"""

from __future__ import annotations

from dataclasses import dataclass

SPAN_M = 16.0
MIDSPAN_M = 8.0
EIGHTHS_M = [SPAN_M * k / 8 for k in range(9)]          # 0, 2, ..., 16 m
RSSI = "irregularities.rssi[0]"
SMOOTH = {"irregularities.rssi": []}


@dataclass(frozen=True)
class Family:
    """A bridge family: its bundled base scenario, a title, its grid speeds (km/h) and study-name prefix."""
    key: str
    base: str
    title: str
    grid_speeds_full: dict
    prefix: str
    lengths_full_m: tuple


FAMILIES = {
    "light": Family("light", "paper_base_140kmh_rssi_quarter",
                    "light deck (today's bundled model, 10 t/m per rail)",
                    {"start": 40, "stop": 200, "step": 20}, "",
                    (0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.10, 0.12, 0.15, 0.20, 0.30, 0.45, 0.60, 1.00)),
    "calibrated": Family("calibrated", "paper_calibrated_140kmh_rssi_quarter",
                         "calibrated deck (smooth 100 km/h peak near the paper's 0.05 m/s²)",
                         {"start": 40, "stop": 200, "step": 20}, "calibrated_",
                         (0.04, 0.06, 0.07, 0.08, 0.10, 0.15, 0.30, 0.45, 1.00)),
}

VARIANTS = {
    "a": {"title": "(a) multi-point nonlinear Hertz, separation (default)", "set": {}},
    "b": {"title": "(b) linearised Hertz, no separation", "set": {"contact.law": "linearised_hertz"}},
    "c": {"title": "(c) rigid-wheel path as input, single point", "set": {"contact.search": "rigid_wheel_path"}},
}
LOWPASS_HZ = (500.0, 1000.0)
"""Variant (d): cut-offs of the low-pass filter applied to (a)'s contact force."""
LOWPASS_KEY = "contact.reported_force_lowpass_Hz"
LOWPASS_SUMMARY_KEY = "max_wheel_rail_force_lowpass_N"

AMPLITUDES_FULL_M = {"start": -0.0008, "stop": 0.0008, "step": 0.0002}
PAPER_GRID_SPEEDS_KMH = {"start": 40, "stop": 200, "step": 10}
"""The paper's grid speeds: with the nine 1/8 points, its 153 cases (``paper_grid=True``, light family)."""
AMPLITUDES_ABLATION_M = {"start": -0.0008, "stop": 0.0008, "step": 0.0004}
MODE2_PLACES_M = EIGHTHS_M[1:-1]
"""The interior 1/8 points (2 .. 14 m): the mode-2 studies' RSSI places."""
SPEED_LENGTHS_M = [0.3, 1.0]
"""RSSI lengths of ``speed_length`` (besides the grid's 60 mm), both longer than l* = 115 mm."""
SPEED_LENGTH_SPEEDS_KMH = [40, 80, 120, 160, 200]
"""Speeds of ``speed_length``: every other grid speed (its smooth runs are the grid's); a long RSSI
takes fine steps over its whole length, the 1 m one at 40 km/h 3 s of CPU."""
F11C_PLACE_M = 4.0
F12_SPEED_KMH = 120.0
F12_PLACES_M = [0.0, MIDSPAN_M]
STIFF_DECK_SECOND_MOMENT_M4 = 300.0
"""A deck that does not bend: E I = 9e12 N m^2, 1 um under 100 kN (tests/test_interface_forces.py)."""

SPEEDS_QUICK = [100, 180]
EIGHTHS_QUICK_M = [4.0, 8.0]
LENGTHS_QUICK_M = [0.06, 0.45]
AMPLITUDES_QUICK_M = [-0.0008, 0.0, 0.0008]
MODE2_QUICK_M = [4.0, 8.0]
SPEED_LENGTHS_QUICK_M = [0.3]
F12_PLACES_QUICK_M: list = []
"""The quick subset's F12 ablation: the smooth runs only (where the largest connection force sits)."""

QUICK_SET = {"vehicle.number_of_cars": 1, "track.approach_length_m": 30.0, "track.exit_length_m": 30.0}
"""Short model of ``--quick``: one car; 30 m of track before and after the bridge is enough for it."""

STUDY_NAMES = ("fig09", "grid", "grid_smooth", "mode2", "mode2_paper_f2", "speed_length", "f12_ablation", "fig13",
               "fig14")


def _fig09(base, extra, outputs="histories"):
    return {"description": "Figure 9: 140 km/h, RSSI 60 mm x 1.5 mm at the quarter point vs the smooth rail",
            "base": base, "set": dict(extra),
            "cases": [{"label": "rssi_quarter"}, {"label": "smooth", **SMOOTH}], "outputs": outputs}


def _fig14(base, extra, amplitudes, outputs="histories"):
    return {"description": "Figure 14: RSSI amplitude (cavity < 0 < bulge), 60 mm long at midspan, 100 km/h",
            "base": base, "set": {**extra, "vehicle.speed_kmh": 100.0, f"{RSSI}.position_m": MIDSPAN_M,
                                  f"{RSSI}.length_m": 0.06},
            "parameters": {f"{RSSI}.amplitude_m": amplitudes},
            "cases": [{"label": "smooth", **SMOOTH}], "outputs": outputs}


def grid_speeds(family: Family, quick: bool = False, paper_grid: bool = False):
    """The grid's speeds (km/h; a list, or a start/stop/step range) of one family."""
    if quick:
        return SPEEDS_QUICK
    return PAPER_GRID_SPEEDS_KMH if paper_grid and family.key == "light" else family.grid_speeds_full


def _six_digits(x: float) -> float:
    """x to 6 significant digits: a derived model value that stays the same case (scenario hash)
    when its eigen-analysis differs in the last bits."""
    return float(f"{x:.6g}")


def family_scenario(family: Family, extra: dict) -> dict:
    """The family's base scenario with ``extra`` (path: value) applied."""
    from ttbi_common.scenario import load_scenario_file
    from ttbi_contact.runner.simulation import resolve_scenario
    from .paths import set_path
    scenario = load_scenario_file(resolve_scenario(family.base))
    for path, value in extra.items():
        scenario = set_path(scenario, path, value)
    return scenario


def _mode2(family: Family, extra: dict, quick: bool) -> dict:
    """The two mode-2 studies: at the model's own 2.5 m x f2 speed, and on the bridge with its loaded
    f2 at the paper's 20 Hz, at that bridge's 2.5 m x f2 speed (ttbi_studies.paper_bridges)."""
    from .paper_bridges import BOGIE_WHEELBASE_M, PAPER_F2_HZ, bridge_with_loaded_f2, mode2_speed_kmh
    scenario = family_scenario(family, extra)
    places = MODE2_QUICK_M if quick else MODE2_PLACES_M
    moved = bridge_with_loaded_f2(scenario, PAPER_F2_HZ)
    v_own = round(mode2_speed_kmh(scenario), 1)
    v_paper = round(3.6 * BOGIE_WHEELBASE_M * moved["loaded_frequencies_Hz"][1], 1)
    common = {"base": family.base, "parameters": {f"{RSSI}.position_m": places},
              "cases": [{"label": "smooth", **SMOOTH}], "outputs": "sampled"}
    return {
        "mode2": {"description": f"The model's own mode-2 speed 2.5 m x f2 = {v_own:g} km/h: RSSI at the interior "
                                 "1/8 points and the smooth rail", "set": {**extra, "vehicle.speed_kmh": v_own},
                  **common},
        "mode2_paper_f2": {
            "description": f"The bridge with its loaded f2 at the paper's {PAPER_F2_HZ:g} Hz (f1 kept), at 2.5 m x f2 = "
                           f"{v_paper:g} km/h: RSSI at the interior 1/8 points and the smooth rail",
            "set": {**extra, "vehicle.speed_kmh": v_paper,
                    "bridge.shear_modulus_Pa": _six_digits(moved["shear_modulus_Pa"]),
                    "bridge.second_moment_m4": _six_digits(moved["second_moment_m4"])}, **common},
    }


F12_VARIANTS = ("base", "shear_at_bridge_ends", "stiff_deck")
"""The F12 ablation's models: the family's own; the ballast shear across the bridge ends switched
the other way; a deck that does not bend (STIFF_DECK_SECOND_MOMENT_M4)."""


def f12_variant_set(family: Family, variant: str) -> dict:
    """path -> value of one F12 ablation variant (F12_VARIANTS) on the family's model."""
    if variant == "base":
        return {}
    if variant == "shear_at_bridge_ends":
        ballast = family_scenario(family, {})["track"].get("ballast", {})
        return {"track.ballast.shear_at_bridge_ends": not bool(ballast.get("shear_at_bridge_ends", True))}
    if variant == "stiff_deck":
        return {"bridge.second_moment_m4": STIFF_DECK_SECOND_MOMENT_M4}
    raise ValueError(f"variant: got {variant!r}; one of {list(F12_VARIANTS)}")


def _f12_ablation(family: Family, extra: dict, quick: bool) -> dict:
    speed = float(SPEEDS_QUICK[0]) if quick else F12_SPEED_KMH
    rows = []
    for variant in F12_VARIANTS:
        change = f12_variant_set(family, variant)
        rows.append({"label": f"{variant}/smooth", **change, **SMOOTH})
        rows += [{"label": f"{variant}/rssi_{p:g}", **change, f"{RSSI}.position_m": p}
                 for p in (F12_PLACES_QUICK_M if quick else F12_PLACES_M)]
    return {"description": f"F12: where the largest ballast-deck connection force sits: smooth rail and RSSI over the "
                           f"bridge start and at midspan at {speed:g} km/h, on the family's model, with the ballast "
                           "shear across the bridge ends switched, and on a deck that does not bend",
            "base": family.base, "set": {**extra, "vehicle.speed_kmh": speed}, "cases": rows}


def family_sweeps(family: Family, quick: bool = False, paper_grid: bool = False) -> dict:
    """study -> sweep document (ttbi_studies.spec format) of one bridge family; ``output`` left to the caller."""
    extra = dict(QUICK_SET) if quick else {}
    speeds = grid_speeds(family, quick, paper_grid)
    places = EIGHTHS_QUICK_M if quick else EIGHTHS_M
    base = family.base
    return {
        "fig09": _fig09(base, extra),
        "grid": {
            "description": "Figures 11 and 12: speed x RSSI location (1/8 points), RSSI 60 mm x 1.5 mm cavity",
            "base": base, "set": dict(extra),
            # speed first: the slowest (longest) cases start first, which balances the workers
            "parameters": {"vehicle.speed_kmh": speeds, f"{RSSI}.position_m": places}, "outputs": "sampled",
        },
        "grid_smooth": {
            "description": "Figures 11 and 12: the smooth rail at the same speeds (reference)",
            "base": base, "set": {**extra, **SMOOTH}, "parameters": {"vehicle.speed_kmh": speeds},
            "outputs": "sampled",
        },
        **_mode2(family, extra, quick),
        "speed_length": {
            "description": "F11c: RSSI at L/4 longer than the wheel bridges (0.3, 1 m), 1.5 mm deep, at the grid's speeds",
            "base": base, "set": {**extra, f"{RSSI}.position_m": F11C_PLACE_M},
            "parameters": {"vehicle.speed_kmh": speeds if quick else SPEED_LENGTH_SPEEDS_KMH,
                           f"{RSSI}.length_m": SPEED_LENGTHS_QUICK_M if quick else SPEED_LENGTHS_M},
            "outputs": "sampled",
        },
        "f12_ablation": _f12_ablation(family, extra, quick),
        "fig13": {
            "description": "Figure 13: RSSI length, 0.5 mm deep cavity at midspan, 100 km/h",
            "base": base,
            "set": {**extra, "vehicle.speed_kmh": 100.0, f"{RSSI}.position_m": MIDSPAN_M,
                    f"{RSSI}.amplitude_m": -0.0005},
            "parameters": {f"{RSSI}.length_m": LENGTHS_QUICK_M if quick else list(family.lengths_full_m)},
        },
        "fig14": _fig14(base, extra, AMPLITUDES_QUICK_M if quick else AMPLITUDES_FULL_M),
    }


def ablation_sweeps(family: Family, quick: bool = False) -> dict:
    """variant -> sweep document: Figure 9's pair and Figure 14's sweep under variants (b) and (c),
    as explicit rows (the two studies differ in speed and RSSI)."""
    from .spec import range_values
    extra = dict(QUICK_SET) if quick else {}
    amps = [-0.0008, 0.0008] if quick else range_values(AMPLITUDES_ABLATION_M, "amplitudes")
    at_mid = {"vehicle.speed_kmh": 100.0, f"{RSSI}.position_m": MIDSPAN_M, f"{RSSI}.length_m": 0.06}
    rows = ([{"label": "fig09_rssi_quarter", "vehicle.speed_kmh": 140.0},
             {"label": "fig09_smooth", "vehicle.speed_kmh": 140.0, **SMOOTH}]
            + [{"label": f"amplitude_m={a:g}", **at_mid, f"{RSSI}.amplitude_m": a} for a in amps]
            + [{"label": "smooth", "vehicle.speed_kmh": 100.0, **SMOOTH}])
    out = {}
    for v, spec in VARIANTS.items():
        if spec["set"]:                               # (a) is the family's own fig09 and fig14
            out[v] = {"description": f"Contact variant {spec['title']}: Figure 9's pair and Figure 14's sweep",
                      "base": family.base, "set": {**extra, **spec["set"]}, "cases": [dict(r) for r in rows]}
    return out


def validation_sweep() -> dict:
    """Figure 8: the two validation cases (sprung mass over a smooth and a sinusoidal rail), histories kept."""
    return {"description": "Figure 8: sprung mass crossing a simply supported beam, smooth and sinusoidal rail",
            "base": "sprung_mass_biggs",
            "cases": [{"label": "sprung_mass_biggs"}],
            "outputs": "histories"}


def paper_sweeps(quick: bool = False, families=None, paper_grid: bool = False) -> dict:
    """study key -> sweep document for the given families (default all) and the validation cases.

    Keys: ``<prefix><study>`` per family (light: ``fig09``, ``grid``, ...; calibrated:
    ``calibrated_fig09``, ...), ``<prefix>ablation_<v>``, ``fig08_biggs`` and ``fig08_sinusoidal``;
    each document's ``name`` is ``paper_<key>``."""
    docs = {}
    for fam in (families if families is not None else FAMILIES.values()):
        for study, doc in family_sweeps(fam, quick, paper_grid).items():
            docs[f"{fam.prefix}{study}"] = doc
        for v, doc in ablation_sweeps(fam, quick).items():
            docs[f"{fam.prefix}ablation_{v}"] = doc
    docs["fig08_biggs"] = validation_sweep()
    docs["fig08_sinusoidal"] = {**validation_sweep(), "base": "sprung_mass_sinusoidal",
                                "cases": [{"label": "sprung_mass_sinusoidal"}]}
    for key, doc in docs.items():
        doc["name"] = f"paper_{key}"
    return docs


# What the paper states (section 4; its text, the figures were not available).
PAPER = {
    "periods_s": [0.18, 0.05, 0.02],
    "fig09_force_increase": 0.60,                     # "amplified by as much as 60 %"
    "fig14_force_smooth_N": 100e3, "fig14_force_cavity_N": 148e3, "fig14_force_bulge_N": 210e3,
    "fig14_acc_smooth_mps2": 0.05, "fig14_acc_cavity_mps2": 0.22, "fig14_acc_bulge_mps2": 0.27,
    "fig11_peak_places_m": [4.0, 12.0], "fig11_peak_speed_kmh": 180.0,
    "fig12_interface_increase": 0.15,                 # "up to 15 %"
    "fig13_peak_below_m": 0.45,                       # grows while l < R, then falls
    "fig06_depth_R045_m": 0.8e-3,                     # "the maximum depth the wheel (R = 45 cm) can reach"
}
AXLE_SPACINGS_M = [2.5, 5.0, 7.5, 10.0]
"""Axle spacings the paper names (within a bogie; between axles of adjacent bogies)."""
