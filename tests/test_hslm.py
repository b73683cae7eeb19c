"""The EN 1991-2 HSLM-A trains and the dynamic check built on them.

1. Axle geometry: every train's axles against EN 1991-2's Table E.1 and its power car / end
   coach figure, and against the train lengths tabulated axle by axle by CALDINTAV (the
   Technical University of Madrid's railway bridge program, Software Impacts 2024; the first
   and last axle of its files caldintav/trains/a01.def ... a10.def, typed in here).
2. The moving-force response of a simply supported Euler-Bernoulli beam under the HSLM force
   trains against a modal solution written here (closed-form response of each mode to each
   moving force, summed): deflection over the whole run and the low-passed acceleration peak
   within 1 % of the peak.
3. Resonance: the check's peaks fall where v = n0 D / i predicts (the command
   ``python -m ttbi_studies.assess`` on the same beam, run in this process without Dask).
"""

import csv
import importlib
import json
import math

import numpy as np
import pytest
import yaml
from scipy import signal

from ttbi_common.scenario import ScenarioError, load_scenario_file
from ttbi_contact.runner.in_process import run_simulation
from ttbi_contact.runner.simulation import build_simulation, resolve_scenario
from ttbi_studies import assess
from ttbi_studies.hslm_cases import additional_damping_percent
from ttbi_studies.hslm_speeds import resonant_speeds_kmh, speed_grid_kmh
from ttbi_vehicle.hslm import HSLM_A, HSLM_NAMES, hslm_axle_positions_m
from ttbi_vehicle.vehicle_scenario import parse_vehicle

pytestmark = [pytest.mark.physics]

# EN 1991-2 Table E.1 (2003 edition: Table 6.3): N, D (m), d (m), P (kN).
TABLE_E1 = {"A1": (18, 18, 2.0, 170), "A2": (17, 19, 3.5, 200), "A3": (16, 20, 2.0, 180),
            "A4": (15, 21, 3.0, 190), "A5": (14, 22, 2.0, 170), "A6": (13, 23, 2.0, 180),
            "A7": (13, 24, 2.0, 190), "A8": (12, 25, 2.5, 190), "A9": (11, 26, 2.0, 210),
            "A10": (11, 27, 2.0, 210)}
# CALDINTAV's a01.def ... a10.def: the last axle's position (m) and the first articulated
# bogie's first axle (m), read from the files.
CALDINTAV = {"A1": (397.525, 35.7625), "A2": (398.525, 36.0125), "A3": (397.525, 37.7625),
             "A4": (394.525, 38.2625), "A5": (389.525, 39.7625), "A6": (382.525, 40.7625),
             "A7": (397.525, 41.7625), "A8": (387.525, 42.5125), "A9": (375.525, 43.7625),
             "A10": (388.525, 44.7625)}


# --- 1. axle geometry ---------------------------------------------------------------------

@pytest.mark.parametrize("name", HSLM_NAMES)
def test_axle_positions_follow_table_e1_and_the_power_car_figure(name):
    N, D, d, P = TABLE_E1[name]
    t = HSLM_A[name]
    assert (t.intermediate_coaches, t.coach_length_m, t.bogie_axle_spacing_m, t.axle_force_N) == (N, D, d, P * 1e3)
    x = hslm_axle_positions_m(t)
    assert x.size == 2 * N + 14
    # Power cars: axles at 0, 3, 14, 17 m, at both ends (the train is symmetric).
    assert np.allclose(x[:4], [0, 3, 14, 17], atol=1e-12)
    assert np.allclose(x[-1] - x[::-1], x, atol=1e-9)
    # 3.525 m to the end coach; every other bogie has the axle spacing d.
    assert x[4] - x[3] == pytest.approx(3.525, abs=1e-12)
    coach = x[4:-4]
    assert np.allclose(coach[1::2] - coach[0::2], d, atol=1e-12)
    # Articulated bogies: centres D apart, the first at 17 + 3.525 / 2 + D.
    centres = 0.5 * (coach[2:-2:2] + coach[3:-2:2])
    assert centres.size == N + 1
    assert np.allclose(np.diff(centres), D, atol=1e-9)
    assert centres[0] == pytest.approx(17 + 3.525 / 2 + D, abs=1e-12)
    # CALDINTAV's files: the train's length and its first articulated axle.
    last, first_articulated = CALDINTAV[name]
    assert x[-1] == pytest.approx(last, abs=1e-9)
    assert x[6] == pytest.approx(first_articulated, abs=1e-9)


def test_vehicle_section_gives_the_axles_and_half_the_axle_force_per_rail():
    v = parse_vehicle({"vehicle": {"type": "hslm", "hslm": "A4", "speed_kmh": 250}})
    assert np.allclose(-v.wheel_offsets_m(), hslm_axle_positions_m(HSLM_A["A4"]))
    assert np.all(v.hslm.axle_forces_N == 95e3)
    with pytest.raises(ScenarioError, match=r"vehicle.hslm: got 'A11'"):
        parse_vehicle({"vehicle": {"type": "hslm", "hslm": "A11", "speed_kmh": 250}})


def test_railcar_model_puts_cars_on_the_same_axles_with_half_the_axle_force_per_wheel(calibrated_car):
    sc = {"vehicle": {"type": "hslm", "hslm": "A2", "model": "railcar", "speed_kmh": 200, "car": calibrated_car},
          "bridge": {"length_m": 16.0, "youngs_modulus_Pa": 3e10, "area_m2": 26.8, "second_moment_m4": 1.8497,
                     "density_kg_per_m3": 2500.0}, "track": {"model": "none"}}
    sim = build_simulation(sc)
    assert np.allclose(sim.vehicle.wheel_positions_m(0.0), -2.0 - hslm_axle_positions_m(HSLM_A["A2"]), atol=1e-12)
    assert np.allclose(sim.vehicle.static_wheel_loads_N(), 100e3, rtol=1e-9)
    sc["vehicle"]["hslm"] = "A1"        # 25 bogies: no pairing into two-bogie cars
    with pytest.raises(ScenarioError, match=r"vehicle.model: got 'railcar'.*odd number"):
        build_simulation(sc)


@pytest.fixture(scope="module")
def calibrated_car():
    car = load_scenario_file(resolve_scenario("paper_calibrated_140kmh_smooth"))["vehicle"]["car"]
    return {k: v for k, v in car.items() if k not in ("car_body_mass_kg", "bogie_centre_distance_m", "wheelbase_m")}


# --- 2. moving forces on a simply supported beam against a modal solution ------------------

L_M, F1_HZ, MASS_KG_PER_M, ZETA = 16.0, 4.0, 15000.0, 0.02
EI_NM2 = (2 * math.pi * F1_HZ) ** 2 * MASS_KG_PER_M * (L_M / math.pi) ** 4     # f1 = 4 Hz
E_PA = 3.0e10


def beam_scenario(train: str, speed_kmh: float) -> dict:
    """A 16 m simply supported Euler-Bernoulli beam, f1 = 4 Hz, 2 % Rayleigh damping on modes 1
    and 2, the forces on the beam itself; the train's first axle at the support at t = 0, at rest."""
    return {"name": "hslm_beam", "description": "16 m simply supported beam, f1 = 4 Hz",
            "vehicle": {"type": "hslm", "hslm": train, "speed_kmh": speed_kmh, "leading_wheel_start_m": 0.0},
            "track": {"model": "none"},
            "bridge": {"beam_theory": "euler_bernoulli", "length_m": L_M, "youngs_modulus_Pa": E_PA,
                       "area_m2": MASS_KG_PER_M / 2500.0, "second_moment_m4": EI_NM2 / E_PA,
                       "density_kg_per_m3": 2500.0, "max_element_length_m": 0.5,
                       "damping": {"ratio": ZETA, "modes": [1, 2]}},
            "sensors": {"stations": [{"name": "midspan", "position_m": L_M / 2},
                                     {"name": "quarter", "position_m": L_M / 4}], "sample_rate_Hz": 1000.0},
            "solver": {"initial_state": "rest", "coarse_step_s": 1e-3, "fine_step_s": 1e-3},
            "run": {"end_gap_m": 20.0}}


def modal_response(t, axle_x0, forces, v, x_obs, n_modes=9):
    """Deflection and acceleration (m, m/s^2, upward) at x_obs of the simply supported beam
    (L_M, EI_NM2, MASS_KG_PER_M) under downward forces ``forces`` (N) that start at x = axle_x0
    (m) at t = 0 and move at v (m/s): modes sin(n pi x / L), omega_n = (n pi / L)^2 sqrt(EI / m),
    Rayleigh damping alpha / (2 omega) + beta omega / 2 fitted to ZETA at modes 1 and 2. Each
    mode's response to each force is the closed form from rest of q'' + 2 zeta w q' + w^2 q =
    A sin(W tau) while the force is on the beam (tau = 0 ... L / v), free vibration after."""
    w = (np.arange(1, n_modes + 1) * math.pi / L_M) ** 2 * math.sqrt(EI_NM2 / MASS_KG_PER_M)
    alpha, beta = 2 * ZETA * w[0] * w[1] / (w[0] + w[1]), 2 * ZETA / (w[0] + w[1])
    y, a = np.zeros_like(t), np.zeros_like(t)
    for n in range(1, n_modes + 1):
        wn = w[n - 1]
        z = alpha / (2 * wn) + beta * wn / 2
        wd = wn * math.sqrt(1 - z * z)
        W = n * math.pi * v / L_M
        shape = math.sin(n * math.pi * x_obs / L_M)
        q = np.zeros_like(t)
        qd = np.zeros_like(t)
        for x0, F in zip(axle_x0, forces):
            A = -2.0 * F / (MASS_KG_PER_M * L_M)            # modal force per unit modal mass, downward force
            tau = t - (-x0) / v                              # time since the force entered at x = 0
            delta = (wn * wn - W * W) ** 2 + (2 * z * wn * W) ** 2

            def forced(s):
                xp = A * ((wn * wn - W * W) * np.sin(W * s) - 2 * z * wn * W * np.cos(W * s)) / delta
                xpd = A * W * ((wn * wn - W * W) * np.cos(W * s) + 2 * z * wn * W * np.sin(W * s)) / delta
                c1 = A * 2 * z * wn * W / delta
                c2 = (z * wn * c1 - A * W * (wn * wn - W * W) / delta) / wd
                e = np.exp(-z * wn * s)
                xh = e * (c1 * np.cos(wd * s) + c2 * np.sin(wd * s))
                xhd = e * ((-z * wn * c1 + wd * c2) * np.cos(wd * s) + (-z * wn * c2 - wd * c1) * np.sin(wd * s))
                return xp + xh, xpd + xhd

            on = (tau >= 0) & (tau <= L_M / v)
            after = tau > L_M / v
            x_on, v_on = forced(tau[on])
            q[on] += x_on
            qd[on] += v_on
            if np.any(after):
                xe, ve = forced(np.array([L_M / v]))
                s = tau[after] - L_M / v
                e = np.exp(-z * wn * s)
                q[after] += e * (xe[0] * np.cos(wd * s) + (ve[0] + z * wn * xe[0]) / wd * np.sin(wd * s))
                qd[after] += e * (ve[0] * (np.cos(wd * s) - z * wn / wd * np.sin(wd * s))
                                  - xe[0] * wn * wn / wd * np.sin(wd * s))
        # The forcing at each t, for the acceleration q'' = f - 2 z w q' - w^2 q.
        f = np.zeros_like(t)
        for x0, F in zip(axle_x0, forces):
            x = x0 + v * t
            f += np.where((x >= 0) & (x <= L_M), -2.0 * F / (MASS_KG_PER_M * L_M) * np.sin(n * math.pi * x / L_M), 0.0)
        y += shape * q
        a += shape * (f - 2 * z * wn * qd - wn * wn * q)
    return y, a


def lowpass(x, fs_hz, fc_hz):
    sos = signal.butter(4, fc_hz, fs=fs_hz, output="sos")
    return signal.sosfiltfilt(sos, x)


@pytest.mark.parametrize("train, harmonic", [("A1", 2), ("A5", 3), ("A10", 3), ("A8", None)])
def test_moving_forces_on_a_beam_match_the_modal_solution(train, harmonic):
    """At the resonant speed v = n0 D / i of the train (and A8 at 200 km/h, off resonance): the
    midspan deflection over the whole run within 1 % of its peak, the acceleration low-passed
    at 2.5 f1 (both the same way) within 1 % at its peak and over the run. Measured on
    2026-12-24: deflection 0.057-0.13 % of the peak, low-passed acceleration peak 0.005-0.021 %,
    its history 0.11-0.25 % (the 0.5 m beam elements and the 1 ms Newmark step against the exact
    modes); the reference's 9 modes against 13 change its deflection by 5e-5 of the peak."""
    t_train = HSLM_A[train]
    v_kmh = 3.6 * F1_HZ * t_train.coach_length_m / harmonic if harmonic else 200.0
    run = run_simulation(build_simulation(beam_scenario(train, v_kmh)))
    h = run.histories
    t = h["sample_t_s"]
    axles = hslm_axle_positions_m(t_train)
    y_ref, a_ref = modal_response(t, -axles, np.full(axles.size, t_train.force_per_rail_N), v_kmh / 3.6, L_M / 2)
    y = h["bridge_disp_m"][:, 0]
    a = h["bridge_acc_mps2"][:, 0]
    peak = np.max(np.abs(y_ref))
    assert np.max(np.abs(y - y_ref)) <= 0.01 * peak, (np.max(np.abs(y - y_ref)) / peak)
    a_f, a_ref_f = lowpass(a, 1000.0, 2.5 * F1_HZ), lowpass(a_ref, 1000.0, 2.5 * F1_HZ)
    assert abs(np.max(np.abs(a_f)) - np.max(np.abs(a_ref_f))) <= 0.01 * np.max(np.abs(a_ref_f))
    assert np.max(np.abs(a_f - a_ref_f)) <= 0.01 * np.max(np.abs(a_ref_f))


# --- 3. the check: speed grid, resonances, the command ---------------------------------------

def test_resonant_speeds_and_grid_rule():
    # v_i = n0 D / i inside the range, i ascending.
    assert resonant_speeds_kmh(5.0, 18.0, 100.0, 400.0) == [(1, 324.0), (2, 162.0), (3, 108.0)]
    grid = speed_grid_kmh(144.0, 240.0, 5.562, 18.0, 18, 0.02)
    v2 = 3.6 * 5.562 * 18.0 / 2
    assert grid[0] == 144.0 and grid[-1] == 240.0
    assert np.all(np.isin(np.arange(145.0, 241.0, 5.0), grid))
    refined = np.round(v2 * (1 + 0.02 * np.arange(-4, 5) / 4), 2)      # w = zeta = 0.02 > 0.44 / (2 x 19)
    assert np.all(np.isin(refined, grid))
    assert grid.size == 21 + 9                                         # 144, 145 ... 240 and the peak's 9
    # EN 1991-2 eq. (6.13): 0.123 / 0.374 % at L = 10 m; nothing from 30 m on.
    assert additional_damping_percent(10.0) == pytest.approx(0.123 / 0.374, rel=1e-12)
    assert additional_damping_percent(30.0) == 0.0


@pytest.fixture(scope="module")
def beam_check(tmp_path_factory):
    """The check of the beam with HSLM-A1 over 70-150 km/h (line speed 125 km/h), run once."""
    out = tmp_path_factory.mktemp("assess")
    path = out / "beam.yaml"
    sc = beam_scenario("A1", 100.0)
    sc["vehicle"].pop("leading_wheel_start_m")
    path.write_text(yaml.safe_dump(sc))
    argv = [str(path), "--line-speed", "125", "--start-speed", "70", "--trains", "A1", "--serial", "--quiet",
            "--output", str(out / "check")]
    code = assess.main(argv)
    return code, out / "check", argv


def test_check_finds_the_resonance_peaks_where_v_equals_n0_d_over_i(beam_check, capsys):
    """Measured on 2026-12-24: the EN 1990 peaks at 130.0 km/h (v_2 = 129.6) and 85.97 km/h
    (v_3 = 86.4), one grid step from v_i; 1 + phi'dyn peaks at 129.6 km/h."""
    code, out, _ = beam_check
    assert code == 0
    res = json.loads((out / "results.json").read_text())
    n0 = res["info"]["f1_Hz"]
    assert n0 == pytest.approx(F1_HZ, rel=1e-4)
    a1 = res["trains"]["A1"]
    v = np.array(a1["speeds_kmh"])
    acc = np.array(a1["en1990_peak_mps2"])
    for i in (2, 3):                      # v_2 = 129.6 km/h, v_3 = 86.4 km/h for n0 = 4 Hz, D = 18 m
        v_i = 3.6 * n0 * 18.0 / i
        band = np.abs(v - v_i) <= 0.1 * v_i
        peak_v = v[band][np.argmax(acc[band])]
        step = 0.02 * v_i / 4             # the grid's step there (hslm_speeds, w = zeta = 0.02)
        assert abs(peak_v - v_i) <= step + 1e-9, (i, peak_v, v_i)
    gov = res["governing"]
    assert gov["train"] == "A1" and abs(gov["speed_kmh"] - 3.6 * n0 * 9.0) <= 0.005 * 3.6 * n0 * 9.0 + 1e-9
    assert gov["passed"] == (gov["acc_mps2"] <= 5.0)        # no ballast: the direct-fastening limit
    for name in ("report.md", "results.csv", "figures/acceleration.png", "figures/amplification.png",
                 "figures/governing_pass.png"):
        assert (out / name).is_file(), name
    assert "Verdict: " in (out / "report.md").read_text()


def test_check_rerun_skips_finished_cases(beam_check, capsys):
    code, out, argv = beam_check
    assert assess.main(argv) == 0
    assert "0 case(s) run" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["--line-speed", "-5"], "--line-speed: got -5.0"),
    (["--line-speed", "200", "--trains", "A11"], "--trains: got 'A11'"),
    (["--line-speed", "200", "--start-speed", "300"], "--start-speed: got 300.0"),
])
def test_check_refuses_bad_options_with_exit_2(args, message, capsys, tmp_path):
    assert assess.main(["moving_force_beam", *args, "--output", str(tmp_path / "x")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


# --- 4. the static influence line behind y_stat; the future-work studies --------------------

def test_station_influence_lines_equal_direct_static_solves():
    """Maxwell-Betti: the deck stations' influence lines from one solve per station equal the
    static deck deflection under a newton placed on the rail (calibrated deck, on the bridge, on
    the approach and in the handover zone); measured 6e-16 of the largest."""
    sc = load_scenario_file(resolve_scenario("paper_calibrated_140kmh_smooth"))
    sc["vehicle"] = {"type": "hslm", "hslm": "A1", "speed_kmh": 180.0}
    for key in ("approach_length_m", "exit_length_m"):
        sc["track"].pop(key)
    tb = build_simulation(sc).track_bridge
    x = np.array([tb.rail_line.start_m + 2.0, -3.0, 2.3, 8.0, 11.7, 15.9, 20.0])
    lines = tb.station_influence_lines(x)
    for j, xj in enumerate(x):
        u = tb.integrator.static_solve(tb.modelled_loads(np.array([xj]), np.array([1.0])))
        tb.integrator.set_static_state(u)
        direct = tb.sensor_readings()["disp_m"]
        assert np.max(np.abs(direct - lines[:, j])) <= 1e-12 * np.max(np.abs(lines))


@pytest.mark.parametrize("module, label", [("span_study", "span/speed"), ("train_type_study", "train/speed")])
def test_future_work_studies_write_their_tables_and_plots(module, label, tmp_path, capsys):
    """The quick variants (one car, short approaches) of the two studies, in this process."""
    study = importlib.import_module(f"ttbi_studies.{module}")
    assert study.main(["--quick", "--serial", "--quiet", "--output", str(tmp_path)]) == 0
    assert f"2 {label} pairs" in capsys.readouterr().out
    rows = (tmp_path / "results.csv").read_text().splitlines()
    assert len(rows) == 3
    for name in ("report.md", "figures/" + ("span_study.png" if module == "span_study" else "train_types.png")):
        assert (tmp_path / name).is_file()
    # The RSSI raises the peak wheel-rail force in every row (the paper's Figure 9 finding).
    for row in csv.DictReader(rows):
        assert float(row["force_increase"]) > 1.0


def test_freight_wagon_carries_its_specified_axle_load():
    from ttbi_studies.freight_wagon import WHEELSET_LOAD_N, freight_vehicle_section, static_wheel_load_N
    sc = {"vehicle": freight_vehicle_section(3, 100.0), "track": {"model": "none"},
          "bridge": {"length_m": 16.0, "youngs_modulus_Pa": 3e10, "area_m2": 26.8, "second_moment_m4": 1.8497,
                     "density_kg_per_m3": 2500.0}}
    loads = build_simulation(sc).vehicle.static_wheel_loads_N()
    assert np.allclose(loads, static_wheel_load_N(), rtol=1e-9)
    assert static_wheel_load_N() == pytest.approx(WHEELSET_LOAD_N / 2, rel=1.5e-3)
