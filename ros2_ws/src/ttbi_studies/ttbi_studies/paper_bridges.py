"""Bridges and speeds the reproduction derives from a family's model: its mode-2 speed and the
same bridge with its second frequency moved to the paper's.

The paper (section 4.3, Figure 11) reads its largest RSSI effect, at 180 km/h with the RSSI at
2/8 and 6/8, as the 2.5 m bogie exciting mode 2: 2.5 m / 180 km/h = 0.05 s = T2. Our loaded
bridges (with the track's mass) have f2 = 20.9 Hz (light) and 21.7 Hz (calibrated), so their own
2.5 m x f2 speeds are 188 and 196 km/h. Two ways to test the reading on our model:

- :func:`mode2_speed_kmh`: run at the model's own resonance speed v = d f2 (d = 2.5 m);
- :func:`bridge_with_loaded_f2`: the same bridge with its loaded f2 at the paper's 1 / T2 = 20 Hz
  and its loaded f1 kept, then run at 2.5 m x 20 Hz = 180 km/h. The section's shear stiffness is
  the free parameter: a simply supported Timoshenko beam's f2 falls with kappa G A faster than
  its f1, and the second moment I is solved to keep f1 (closed form of
  ttbi_bridge.bridge_modes.timoshenko_first_frequency_Hz). The bare-beam targets are corrected by
  the ratio of the loaded to the bare f2 (the track's mass and the ballast shear) until the loaded
  f2, from the eigen-analysis of the whole track-bridge model, is within ``tolerance_Hz``.

Loaded frequencies come from ttbi_bridge (TrackBridgeModel.loaded_bridge_frequencies_Hz, cached
per structure there); 0.1-0.2 s per bridge on the 2-core AMD EPYC VM.
"""

from __future__ import annotations

import copy
import functools
import json

from scipy.optimize import brentq

PAPER_F2_HZ = 20.0
"""The paper's second frequency: 1 / T2, T2 = 0.05 s (section 4.3)."""
BOGIE_WHEELBASE_M = 2.5


def loaded_frequencies_Hz(scenario: dict) -> list:
    """The first three loaded bridge frequencies (Hz) of a scenario's track-bridge model."""
    return list(_loaded(json.dumps(scenario, sort_keys=True, default=str)))


@functools.lru_cache(maxsize=32)
def _loaded(scenario_json: str) -> tuple:
    from ttbi_bridge.track_bridge_model import TrackBridgeModel
    from ttbi_bridge.track_bridge_scenario import parse_bridge, parse_sensors, parse_track
    sc = json.loads(scenario_json)
    bridge = parse_bridge(sc)
    model = TrackBridgeModel(parse_track(sc), bridge, parse_sensors(sc, bridge))
    return tuple(float(f) for f in model.loaded_bridge_frequencies_Hz()[:3])


def mode2_speed_kmh(scenario: dict, spacing_m: float = BOGIE_WHEELBASE_M) -> float:
    """v = d f2 (km/h): the speed at which loads ``spacing_m`` apart arrive one period of the
    loaded mode 2 apart (paper 4.3; ttbi_bridge.bridge_modes.critical_speeds with k = 1)."""
    return 3.6 * spacing_m * loaded_frequencies_Hz(scenario)[1]


def _section(bridge: dict) -> dict:
    E = float(bridge["youngs_modulus_Pa"])
    return {"E_Pa": E, "G_Pa": float(bridge.get("shear_modulus_Pa", E / 2.4)),
            "kappa": float(bridge.get("shear_coefficient", 5.0 / 6.0)), "area_m2": float(bridge["area_m2"]),
            "I_m4": float(bridge["second_moment_m4"]), "density_kg_per_m3": float(bridge["density_kg_per_m3"]),
            "length_m": float(bridge["length_m"])}


def _bare_Hz(s: dict, mode: int, G_Pa: float | None = None, I_m4: float | None = None) -> float:
    from ttbi_bridge.bridge_modes import timoshenko_first_frequency_Hz
    return timoshenko_first_frequency_Hz(s["E_Pa"], s["G_Pa"] if G_Pa is None else G_Pa, s["kappa"], s["area_m2"],
                                         s["I_m4"] if I_m4 is None else I_m4, s["density_kg_per_m3"], s["length_m"],
                                         mode=mode)


def _section_for_bare_f2(s: dict, f2_Hz: float) -> tuple:
    """(G, I) of the simply supported Timoshenko beam with the section's bare f1 and the bare f2 ``f2_Hz``."""
    f1 = _bare_Hz(s, 1)

    def I_keeping_f1(G):
        return brentq(lambda I: _bare_Hz(s, 1, G, I) - f1, 0.2 * s["I_m4"], 20.0 * s["I_m4"], xtol=1e-14 * s["I_m4"])

    G = brentq(lambda g: _bare_Hz(s, 2, g, I_keeping_f1(g)) - f2_Hz, 0.0101 * s["E_Pa"], 1.0 * s["E_Pa"],
               xtol=1e-12 * s["E_Pa"])
    return G, I_keeping_f1(G)


def bridge_with_loaded_f2(scenario: dict, f2_Hz: float = PAPER_F2_HZ, tolerance_Hz: float = 0.01,
                          max_rounds: int = 5) -> dict:
    """``{"shear_modulus_Pa", "second_moment_m4", "loaded_frequencies_Hz", "base_loaded_frequencies_Hz"}``:
    the scenario's bridge section with its loaded f2 at ``f2_Hz`` and its loaded f1 as before (module doc)."""
    s = _section(scenario["bridge"])
    base = loaded_frequencies_Hz(scenario)
    target_bare = _bare_Hz(s, 2) * f2_Hz / base[1]
    for _ in range(max_rounds):
        G, I = _section_for_bare_f2(s, target_bare)
        moved = copy.deepcopy(scenario)
        moved["bridge"]["shear_modulus_Pa"], moved["bridge"]["second_moment_m4"] = G, I
        loaded = loaded_frequencies_Hz(moved)
        if abs(loaded[1] - f2_Hz) <= tolerance_Hz:
            break
        target_bare *= f2_Hz / loaded[1]
    return {"shear_modulus_Pa": G, "second_moment_m4": I, "loaded_frequencies_Hz": loaded,
            "base_loaded_frequencies_Hz": base}
