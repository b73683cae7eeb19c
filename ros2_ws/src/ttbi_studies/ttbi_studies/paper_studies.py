"""The paper's parametric studies as sweep documents, for two bridge families and four contact variants.

Studies (the RSSI bridge paper, section 4); x = 0 is the bridge start, span 16 m, 3 cars,
R = 0.45 m, RSSI 60 mm x 1.5 mm cavity unless said:

- ``fig09``: 140 km/h, RSSI at the quarter point (x = 4 m) and the smooth rail; histories kept
  (Figures 9 and 10, the band split);
- ``grid``: speed x RSSI centre at the nine 1/8 points 0, 2, ..., 16 m (Figures 11 and 12);
- ``grid_smooth``: the same speeds on the smooth rail (the reference for the RSSI effect);
- ``modes180``: 180 km/h, RSSI at 2/8, 4/8, 6/8 and the smooth rail; histories kept (band split
  at the speed where the paper sees mode 2);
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

Budget (``scripts/reproduce_paper.sh``, 2 workers, under 15 minutes): both families' grids at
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
MODES180_PLACES_M = [4.0, 8.0, 12.0]

SPEEDS_QUICK = [100, 180]
EIGHTHS_QUICK_M = [4.0, 8.0]
LENGTHS_QUICK_M = [0.06, 0.45]
AMPLITUDES_QUICK_M = [-0.0008, 0.0, 0.0008]
MODES180_QUICK_M = [4.0]

QUICK_SET = {"vehicle.number_of_cars": 1, "track.approach_length_m": 30.0, "track.exit_length_m": 30.0}
"""Short model of ``--quick``: one car; 30 m of track before and after the bridge is enough for it."""

STUDY_NAMES = ("fig09", "grid", "grid_smooth", "modes180", "fig13", "fig14")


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
            "parameters": {"vehicle.speed_kmh": speeds, f"{RSSI}.position_m": places},
        },
        "grid_smooth": {
            "description": "Figures 11 and 12: the smooth rail at the same speeds (reference)",
            "base": base, "set": {**extra, **SMOOTH}, "parameters": {"vehicle.speed_kmh": speeds},
        },
        "modes180": {
            "description": "Band split at 180 km/h: RSSI at 2/8, 4/8, 6/8 and the smooth rail",
            "base": base, "set": {**extra, "vehicle.speed_kmh": 180.0},
            "parameters": {f"{RSSI}.position_m": MODES180_QUICK_M if quick else MODES180_PLACES_M},
            "cases": [{"label": "smooth", **SMOOTH}], "outputs": "histories",
        },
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
