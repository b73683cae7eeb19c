"""A loaded four-axle freight wagon as the project's railcar (per rail: half the wagon), for the
freight-against-passenger study (train_type_study.py).

Sources:

- the wagon: United Wagon Company's Sgmmns 40' container flat wagon, technical specification
  (uniwagon.com, "Sgmmns 40' flat car"): tare 15.5 t, load capacity 74.5 t, length over buffers
  13 600 mm, "flat car base" (distance between the bogie centres) 8 000 mm, Y25 bogies, static
  load of a wheelset on the rails 220.5 kN (22.5 t);
- the bogie: the UIC Y25 freight bogie (carrimerci.it, "Y25"): axle spacing 1.80 m, primary
  suspension of coil springs with Lenoir friction damping, the body on the bogie's centre pivot.

Not found in a published source available here: the Y25's bogie frame and wheelset masses and
its spring rates. Those are the project's benchmark car's (Iwnicki 1998, the Manchester
benchmark car, halved for one rail: bogie 1307.5 kg and 738 kg m^2, wheelset 906.5 kg), with the
suspension scaled with the mass it carries, as the bundled passenger car's is (its scenario
files say how): primary x (m_body + 2 m_bogie) / 18 615 kg, secondary x m_body / 16 000 kg, the
body's pitch inertia x m_body / 16 000 kg x (8.0 / 19)^2. The freight car's running gear is
therefore the passenger car's, scaled; what the study compares is the wagon's mass, axle load
and geometry against the passenger car's (docs/studies.md says so beside the results).
"""

from __future__ import annotations

from ttbi_common.constants import GRAVITY_MPS2

TARE_KG, LOAD_KG = 15_500.0, 74_500.0
LENGTH_OVER_BUFFERS_M = 13.6
BOGIE_CENTRES_M = 8.0
Y25_AXLE_SPACING_M = 1.80
WHEELSET_LOAD_N = 220.5e3

# The benchmark car (Iwnicki 1998) halved, as in the bundled scenarios.
BOGIE_KG, BOGIE_PITCH_KGM2, WHEELSET_KG = 1307.5, 738.0, 906.5
BENCH_BODY_KG, BENCH_PITCH_KGM2, BENCH_BOGIE_CENTRES_M = 16_000.0, 9.85e5, 19.0
BENCH_PRIMARY = (1.2e6, 4.0e3)          # N/m, N s/m per wheelset (one side)
BENCH_SECONDARY = (4.3e5, 2.0e4)        # N/m, N s/m per bogie (one side)


def freight_vehicle_section(number_of_cars: int = 3, speed_kmh: float = 100.0) -> dict:
    """The ``vehicle`` section of a train of loaded Sgmmns wagons (module doc), per rail."""
    per_rail = 0.5 * (TARE_KG + LOAD_KG)
    body = per_rail - 2 * BOGIE_KG - 4 * WHEELSET_KG
    primary = (body + 2 * BOGIE_KG) / (BENCH_BODY_KG + 2 * BOGIE_KG)
    secondary = body / BENCH_BODY_KG
    return {
        "type": "train", "speed_kmh": speed_kmh, "wheel_radius_m": 0.45,       # the passenger car's (the paper's)
        "number_of_cars": number_of_cars,
        "gap_between_cars_m": LENGTH_OVER_BUFFERS_M - BOGIE_CENTRES_M - Y25_AXLE_SPACING_M,
        "leading_wheel_start_m": -2.0,
        "source": "ttbi_studies.freight_wagon: Sgmmns 40' (uniwagon.com) on Y25 bogies (carrimerci.it); running gear "
                  "of the benchmark car (Iwnicki 1998), scaled",
        "car": {"car_body_mass_kg": body,
                "car_body_pitch_inertia_kgm2": BENCH_PITCH_KGM2 * secondary * (BOGIE_CENTRES_M / BENCH_BOGIE_CENTRES_M) ** 2,
                "bogie_mass_kg": BOGIE_KG, "bogie_pitch_inertia_kgm2": BOGIE_PITCH_KGM2, "wheelset_mass_kg": WHEELSET_KG,
                "primary_stiffness_N_per_m": BENCH_PRIMARY[0] * primary,
                "primary_damping_Ns_per_m": BENCH_PRIMARY[1] * primary,
                "secondary_stiffness_N_per_m": BENCH_SECONDARY[0] * secondary,
                "secondary_damping_Ns_per_m": BENCH_SECONDARY[1] * secondary,
                "bogie_centre_distance_m": BOGIE_CENTRES_M, "wheelbase_m": Y25_AXLE_SPACING_M}}


def static_wheel_load_N() -> float:
    """The loaded wagon's weight per wheel (one rail), (tare + load) g / 8 = 110.36 kN: half the
    specification's 220.5 kN per wheelset within 0.1 % (it takes g = 9.80 m/s^2)."""
    return (TARE_KG + LOAD_KG) * GRAVITY_MPS2 / 8.0
