"""A vehicle with a constant longitudinal acceleration (vehicle.acceleration_mps2; braking when
negative): x_i(t) = x_i0 + v0 t + a t^2 / 2 for every wheel (ttbi_vehicle.longitudinal_motion).

1. The wheel positions of the compiled step and of the method path at every step, and of the
   recorded histories, against x_i0 + v0 t + a t^2 / 2 written here; the default run ends when
   the last wheel is run.end_gap_m past the bridge; summary.json and the bag's custom_data carry
   the acceleration.
2. A constant force crossing a simply supported beam while braking and while accelerating,
   against a modal solution written here: the beam's modal equations with the force at x(t),
   integrated by scipy's DOP853 (Frýba 1972, Vibration of Solids and Structures under Moving
   Loads: the simply supported beam's modes under a moving force, here at a variable speed).
3. The step schedule's fine windows cover each wheel's actual arrival at the RSSI for a braking
   train, which a schedule made for its speed at t = 0 would miss.
4. Bad input: refused with exit status 2, naming the field, the value and what is allowed.
(The twin against the in-process run: tests/test_twin.py; the compiled step against the method
path: tests/test_compiled_step.py; the bounds: tests/test_scenario_fuzz.py.)
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from ttbi_common.scenario import ScenarioError, load_scenario_file
from ttbi_contact.runner.in_process import run_simulation
from ttbi_contact.runner.simulation import build_simulation, check_scenario, resolve_scenario
from ttbi_contact.solver.step_paths import STEP_METHODS

pytestmark = [pytest.mark.physics]


def bundled(name=None) -> dict:
    return load_scenario_file(resolve_scenario(name))


def exact_positions(x0_m: np.ndarray, v0_mps: float, a_mps2: float, t_s) -> np.ndarray:
    """x_i0 + v0 t + a t^2 / 2 (m) for times t (s, rows) and wheels (columns)."""
    t = np.asarray(t_s, dtype=float).reshape(-1, 1)
    return np.asarray(x0_m, dtype=float)[None, :] + v0_mps * t + 0.5 * a_mps2 * t ** 2


def _observed_wheel_positions(sim) -> list:
    """(t_next, wheel x) of every step the solver's step path took (the compiled kernel's own
    positions on the compiled path)."""
    seen = []
    take_step = sim.stm.path.iterate

    def iterate(step, t_next, dt, forces, points, controls):
        result, wheel_x = take_step(step, t_next, dt, forces, points, controls)
        seen.append((t_next, np.array(wheel_x, dtype=float)))
        return result, wheel_x

    sim.stm.path.iterate = iterate
    return seen


# --- 1. wheel positions ----------------------------------------------------------------------------

@pytest.mark.parametrize("path", [None, STEP_METHODS])
def test_wheel_positions_follow_uniformly_accelerated_motion(path, tmp_path):
    """The default train braking at 2.5 m/s^2 from 140 km/h over the RSSI for 0.25 s, on the
    compiled path (the kernel's positions) and the method path (the vehicle model's): every
    wheel at every step within 1e-12 m of x_i0 + v0 t + a t^2 / 2 (round-off of 50 m positions
    is 1e-14 m), and the positions in histories.npz at every step likewise. Against constant
    speed the leading wheel is a t^2 / 2 = 7.8 cm behind at the end, far beyond the tolerance."""
    sc = bundled()
    v0, a = 140.0 / 3.6, -2.5
    sc["vehicle"]["acceleration_mps2"] = a
    sc["run"] = {"duration_s": 0.25}
    sim = build_simulation(sc, path)
    seen = _observed_wheel_positions(sim)
    result = run_simulation(sim, tmp_path / "out" if path is None else None)
    assert result.summary["complete"] and len(seen) == result.summary["steps"] > 500
    x0 = -2.0 + sim.vehicle.params.wheel_offsets_m()
    t = np.array([s[0] for s in seen])
    stepped = np.array([s[1] for s in seen])
    assert np.max(np.abs(stepped - exact_positions(x0, v0, a, t))) <= 1e-12
    h = result.histories
    assert np.array_equal(h["step_t_s"], t)
    assert np.max(np.abs(h["wheel_x_m"] - exact_positions(x0, v0, a, h["step_t_s"]))) <= 1e-12
    assert abs(exact_positions(x0, v0, 0.0, t[-1])[0, 0] - stepped[-1, 0]) > 0.07
    s = result.summary
    assert (s["vehicle_speed_mps"], s["vehicle_acceleration_mps2"]) == (v0, a)
    assert s["vehicle_speed_end_mps"] == pytest.approx(v0 + a * 0.25, rel=1e-12)
    if path is None:            # the bag this run wrote says how the train moved
        info = yaml.safe_load((tmp_path / "out" / "bag" / "metadata.yaml").read_text())
        custom = info["rosbag2_bagfile_information"]["custom_data"]
        assert yaml.safe_load(custom["vehicle_acceleration_mps2"]) == a
        assert yaml.safe_load(custom["vehicle_speed_mps"]) == v0


@pytest.mark.parametrize("a", [-1.0, 1.5])
def test_the_default_run_ends_when_the_last_wheel_is_the_end_gap_past_the_bridge(a):
    """run.end_gap_m with the accelerating motion: the run's planned length is the positive root
    of v0 T + a T^2 / 2 = d (d: from the last wheel at t = 0 to 2 m past the 16 m bridge); the
    last wheel is there at T within 1e-9 m, and the schedule ends at the first coarse boundary
    at or after T."""
    sc = bundled()
    sc["vehicle"]["acceleration_mps2"] = a
    sim = build_simulation(sc)
    v0 = 140.0 / 3.6
    d = 16.0 + 2.0 - (-2.0 + sim.vehicle.params.wheel_offsets_m()[-1])
    T = (-v0 + np.sqrt(v0 ** 2 + 2.0 * a * d)) / a
    assert sim.run.duration_s == pytest.approx(T, rel=1e-12)
    assert abs(sim.vehicle.wheel_positions_m(sim.run.duration_s)[-1] - 18.0) < 1e-9
    end = sim.stm.schedule.end_t_s
    assert T <= end + 1e-12 and end - T < sim.solver.coarse_step_s


# --- 2. a moving force on a simply supported beam, braking and accelerating ---------------------------

def modal_midspan_deflection(t_out_s, force_N, L_m, EI_Nm2, m_kg_per_m, x_of_t, t_end_s, n_modes=15):
    """Midspan deflection w(L/2, t) (m, up) of a simply supported Euler-Bernoulli beam, undamped,
    at rest at t = 0, under a downward force P at x(t) while 0 <= x <= L: w = sum_n q_n(t) sin(n pi x/L),
    q_n'' + w_n^2 q_n = -(2 P / (m L)) sin(n pi x(t) / L), w_n = (n pi / L)^2 sqrt(EI / m)
    (Frýba 1972), integrated by DOP853 to rtol 1e-10. The odd modes to n = 15 hold the midspan
    deflection to 1e-5 of its peak (the static series converges as 1/n^4)."""
    n = np.arange(1, n_modes + 1)
    omega = (n * np.pi / L_m) ** 2 * np.sqrt(EI_Nm2 / m_kg_per_m)
    scale = 2.0 * force_N / (m_kg_per_m * L_m)

    def rhs(t, y):
        q, dq = y[:n_modes], y[n_modes:]
        x = x_of_t(t)
        load = -scale * np.sin(n * np.pi * x / L_m) if 0.0 <= x <= L_m else np.zeros(n_modes)
        return np.concatenate([dq, load - omega ** 2 * q])

    sol = solve_ivp(rhs, (0.0, t_end_s), np.zeros(2 * n_modes), method="DOP853", t_eval=t_out_s,
                    rtol=1e-10, atol=1e-14, max_step=1e-3)
    assert sol.success, sol.message
    return np.sin(n * np.pi / 2.0) @ sol.y[:n_modes]


@pytest.mark.parametrize("speed_kmh, a", [(100.0, -3.0), (50.0, 3.0)])
def test_a_force_crossing_a_beam_with_an_acceleration_matches_the_modal_solution(speed_kmh, a):
    """The 100 kN force on the 25 m beam of moving_force_beam, braking at 3 m/s^2 from 100 km/h
    (10 % slower at the end) and accelerating at 3 m/s^2 from 50 km/h (33 % faster), 0.5 ms
    steps: the midspan deflection history's peak and RMS within 1 % of the modal solution, and
    the whole history within 1 % of the peak (measured 2026-12-24: peak within 7e-5, RMS within
    6e-7, history within 2.2e-4 of the peak). The same reference at the constant speed v0
    differs from the run by 14 % and 40 % of the peak, so the check sees the acceleration
    (asserted: more than 5 %)."""
    sc = bundled("moving_force_beam")
    sc["vehicle"]["speed_kmh"] = speed_kmh
    sc["vehicle"]["acceleration_mps2"] = a
    sc["solver"]["coarse_step_s"] = sc["solver"]["fine_step_s"] = 5e-4
    sc["sensors"]["sample_rate_Hz"] = 2000.0
    res = run_simulation(build_simulation(sc))
    assert res.summary["complete"]
    br = sc["bridge"]
    EI = br["youngs_modulus_Pa"] * br["second_moment_m4"]
    m = br["area_m2"] * br["density_kg_per_m3"]
    L = br["length_m"]
    v0 = speed_kmh / 3.6
    t = res.histories["sample_t_s"]
    w_model = res.histories["bridge_disp_m"][:, 0]

    def reference(acceleration):
        return modal_midspan_deflection(t, sc["vehicle"]["force_N"], L, EI, m,
                                        lambda s: v0 * s + 0.5 * acceleration * s * s, t[-1])

    w_ref = reference(a)
    peak, rms = np.max(np.abs(w_ref)), np.sqrt(np.mean(w_ref ** 2))
    peak_error = np.max(np.abs(w_model)) / peak - 1.0
    rms_error = np.sqrt(np.mean(w_model ** 2)) / rms - 1.0
    history_error = np.max(np.abs(w_model - w_ref)) / peak
    print(f"\n{speed_kmh:g} km/h, a = {a:+g} m/s^2: peak {peak * 1e3:.4f} mm, errors peak {peak_error:+.2e}, "
          f"RMS {rms_error:+.2e}, history {history_error:.2e} of the peak")
    assert abs(peak_error) < 0.01 and abs(rms_error) < 0.01 and history_error < 0.01
    constant_error = np.max(np.abs(w_model - reference(0.0))) / peak
    print(f"  the constant-speed reference: history {constant_error:.2e} of the peak")
    assert constant_error > 0.05


# --- 3. the fine windows where the wheels actually arrive ------------------------------------------------

def arrival_time_s(x0_m, v0_mps, a_mps2, x_m):
    """When a wheel starting at x0 reaches x: the root of x0 + v0 t + a t^2 / 2 = x before the
    vehicle would stop (the smaller positive root for a < 0)."""
    d = x_m - x0_m
    return (-v0_mps + np.sqrt(v0_mps ** 2 + 2.0 * a_mps2 * d)) / a_mps2


def _uncovered(schedule, enter_s, leave_s, fine_step_s) -> int:
    """Steps of the schedule during [enter, leave] that are not fine steps."""
    t_end = schedule.t_s
    t_start = t_end - schedule.dt_s
    during = (t_end > enter_s) & (t_start < leave_s)
    return int(np.sum(during & (schedule.dt_s > 1.5 * fine_step_s)))


def test_the_fine_windows_cover_each_wheels_arrival_at_the_rssi_of_a_braking_train():
    """Three cars braking at 1 m/s^2 from 60 km/h (40 km/h when the last wheel leaves the RSSI):
    each wheel's time in the RSSI's fine window (0.05 m plus the wide zone's half width before
    it, 0.2 m after it) from the closed-form arrival times; every step over it is a fine step.
    The last wheel arrives 0.87 s later than at a constant 60 km/h: a schedule made for constant
    speed leaves part of every wheel's window in coarse steps (9 to 64 of them)."""
    sc = bundled()
    v0, a = 60.0 / 3.6, -1.0
    sc["vehicle"].pop("speed_kmh")
    sc["vehicle"]["speed_mps"] = v0
    sc["vehicle"]["acceleration_mps2"] = a
    sim = build_simulation(sc)
    rssi = sim.contact.rssi_extents.reshape(-1, 2)[0]
    enter_x = rssi[0] - sim.solver.fine_window_before_m - sim.contact.wide_half_width_m
    leave_x = rssi[1] + sim.solver.fine_window_after_m
    x0 = -2.0 + sim.vehicle.params.wheel_offsets_m()
    enter = arrival_time_s(x0, v0, a, enter_x)
    leave = arrival_time_s(x0, v0, a, leave_x)
    fine = sim.solver.fine_step_s
    schedule = sim.stm.schedule
    assert schedule.t_s[-1] > leave.max()
    assert [_uncovered(schedule, e, l, fine) for e, l in zip(enter, leave)] == [0] * x0.size
    assert (enter[-1] - (enter_x - x0[-1]) / v0) > 0.5         # the last wheel, against constant speed
    # the schedule of the same run at constant speed: the late wheels' windows in coarse steps
    sc["vehicle"]["acceleration_mps2"] = 0.0
    sc["run"] = {"duration_s": float(sim.run.duration_s)}
    constant = build_simulation(sc).stm.schedule
    missed = [_uncovered(constant, e, l, fine) for e, l in zip(enter, leave)]
    print(f"\ncoarse steps in each wheel's window on the constant-speed schedule: {missed}")
    assert all(m > 0 for m in missed), missed


# --- 4. bad input -------------------------------------------------------------------------------------

@pytest.mark.parametrize("value, allowed", [
    (-3.5, "must be in [-3, 3] m/s^2"),
    (4, "must be in [-3, 3] m/s^2"),
    ("fast", "expected a finite number"),
])
def test_an_acceleration_out_of_range_is_refused_naming_it(value, allowed):
    sc = bundled()
    sc["vehicle"]["acceleration_mps2"] = value
    with pytest.raises(ScenarioError) as err:
        check_scenario(sc)
    assert str(err.value).startswith(f"vehicle.acceleration_mps2: got {value!r}") and allowed in str(err.value)


def test_a_train_that_would_stop_or_pass_the_speed_range_in_the_run_is_refused_with_the_bound():
    """Braking hard at 40 km/h: the train would stop before its last wheel is past the bridge;
    the message gives the least acceleration allowed, and that acceleration is accepted. With a
    run.duration_s the speed at its end counts; too fast at the end is refused too."""
    sc = bundled()
    sc["vehicle"]["speed_kmh"] = 40.0
    sc["vehicle"]["acceleration_mps2"] = -3.0
    with pytest.raises(ScenarioError) as err:
        check_scenario(sc)
    message = str(err.value)
    assert message.startswith("vehicle.acceleration_mps2: got -3.0; from 40 km/h the speed would fall below 1 km/h")
    bound = float(message.split("at least ")[1].split(" m/s^2")[0])
    sc["vehicle"]["acceleration_mps2"] = bound
    check_scenario(sc)
    sc["vehicle"]["acceleration_mps2"] = bound - 1e-3
    with pytest.raises(ScenarioError, match="^vehicle.acceleration_mps2: got"):
        check_scenario(sc)
    sc["vehicle"]["acceleration_mps2"] = -0.5
    sc["run"] = {"duration_s": 30.0}
    with pytest.raises(ScenarioError, match=r"fall to -14 km/h by the end of the run \(run.duration_s = 30 s\)"):
        check_scenario(sc)
    sc["vehicle"]["speed_kmh"] = 590.0
    sc["vehicle"]["acceleration_mps2"] = 3.0
    sc["run"] = {"duration_s": 1.0}
    with pytest.raises(ScenarioError, match="rise to 600.8 km/h by the end of the run"):
        check_scenario(sc)


def test_the_runner_refuses_a_bad_acceleration_with_exit_2_and_writes_nothing(tmp_path):
    sc = bundled("moving_force_beam")
    sc["vehicle"]["acceleration_mps2"] = -30.0
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(sc))
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "ttbi_contact.runner.in_process", str(path), "--output", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 2, p.stdout + p.stderr
    assert "error: vehicle.acceleration_mps2: got -30.0; must be in [-3, 3] m/s^2" in p.stderr
    assert "Traceback" not in p.stderr and not out.exists()
