"""Seeded fuzzing of scenario files: every mutated file is refused with a ScenarioError naming
a field, or accepted; nothing else is raised, and accepted files build.

1000 files are made from the bundled scenarios by a seeded generator (random.Random(17)):
wrong types, huge, tiny, negative, NaN and inf values, numbers beyond float range, missing and
unknown keys, RSSI off the track or overlapping, many or misplaced sensor stations, binary
garbage, non-UTF-8 bytes, cut files, deep nesting and YAML alias bombs. Each goes through
load_scenario_file and check_scenario; a sample of the accepted ones also through
build_simulation. The CPU time of each case is measured and the slowest are printed (a report,
not an assertion: refusals are cheap by construction, see ttbi_common.scenario and
ttbi_contact.runner.scenario_bounds).
"""

from __future__ import annotations

import copy
import datetime
import json
import math
import random
import time

import pytest

from ttbi_common.scenario import ScenarioError, load_scenario_file
from ttbi_contact.runner.simulation import build_simulation, bundled_scenarios, check_scenario

pytestmark = [pytest.mark.physics]

N_CASES = 1000
SEED = 17
BUILD_SAMPLE = 8          # accepted files also built with build_simulation

NUMBER_CHANGES = [0, -1, -1e-9, 1e-300, 1e300, 10 ** 400, -(10 ** 30), 2 ** 64, math.nan, math.inf, -math.inf,
                  1e6, 1e-6, 1e12, 1e-12, 0.5, 3, 1000]
OTHER_VALUES = ["abc", "", None, [], {}, True, [1, 2, 3], {"x": 1}, datetime.date(2026, 1, 1), "1e400", "nan",
                "x" * 5000, [[[[[[1]]]]]], -0.0]


def _leaves(tree, prefix=()):
    """Every (path, value) below a dict/list tree, containers included."""
    out = []
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) if isinstance(tree, list) else ()
    for key, value in items:
        path = prefix + (key,)
        out.append((path, value))
        out.extend(_leaves(value, path))
    return out


def _set(tree, path, value):
    node = tree
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value


def _delete(tree, path):
    node = tree
    for key in path[:-1]:
        node = node[key]
    del node[path[-1]]


def _mutate_values(rng: random.Random, scenario: dict) -> dict:
    """One to three changes of values, keys or list items in a copy of the scenario."""
    s = copy.deepcopy(scenario)
    for _ in range(rng.randint(1, 3)):
        leaves = _leaves(s)
        if not leaves:
            break
        path, value = rng.choice(leaves)
        kind = rng.random()
        if kind < 0.35 and isinstance(value, (int, float)) and not isinstance(value, bool) and abs(value) < 1e300:
            _set(s, path, value * rng.choice([10.0 ** k for k in range(-15, 16)] + [-1, 0, math.nan]))
        elif kind < 0.6:
            _set(s, path, rng.choice(NUMBER_CHANGES))
        elif kind < 0.75:
            _set(s, path, rng.choice(OTHER_VALUES))
        elif kind < 0.87:
            _delete(s, path)
        else:
            parent = s
            for key in path[:-1]:
                parent = parent[key]
            if isinstance(parent, dict):
                parent[rng.choice(["unknown_key", "speed_kmh", "length_m", "source", "rssi", 7])] = rng.choice(
                    NUMBER_CHANGES + OTHER_VALUES)
    return s


def _mutate_physics(rng: random.Random, scenario: dict) -> dict:
    """Targeted: RSSI off the track, overlapping or many; stations; sizes of the run."""
    s = copy.deepcopy(scenario)
    choice = rng.randrange(9)
    irr = s.setdefault("irregularities", {}) or {}
    s["irregularities"] = irr
    if choice == 0:
        irr["rssi"] = [{"position_m": rng.uniform(-500, 500), "length_m": 0.06, "amplitude_m": -0.0015}]
    elif choice == 1:
        x = rng.uniform(2, 14)
        irr["rssi"] = [{"position_m": x, "length_m": 0.1, "amplitude_m": -0.001},
                       {"position_m": x + rng.uniform(-0.12, 0.12), "length_m": 0.1, "amplitude_m": 0.001}]
    elif choice == 2:
        irr["rssi"] = [{"position_m": 1 + 0.1 * i, "length_m": 0.05, "amplitude_m": 1e-4}
                       for i in range(rng.choice([5, 50, 150]))]
    elif choice == 3:
        s.setdefault("sensors", {})["stations"] = [rng.uniform(-5, 30) for _ in range(rng.choice([1, 3, 200, 2000]))]
    elif choice == 4:
        s["vehicle"][rng.choice(["speed_kmh", "number_of_cars", "wheel_radius_m", "acceleration_mps2"])] = rng.choice(
            [1e-6, 0.5, 1e9, 10 ** 9, 1e300, 25, 700, -2.9])
    elif choice == 5:
        s.setdefault("bridge", {})[rng.choice(["length_m", "max_element_length_m"])] = rng.choice(
            [1e5, 1e-3, 0.01, 150.0, 1e300])
    elif choice == 6:
        s.setdefault("solver", {}).update(rng.choice([
            {"coarse_step_s": 10.0}, {"fine_step_s": 1e-300}, {"coarse_step_s": 1e-6, "fine_step_s": 1e-7},
            {"fine_window_m": [math.nan, 0.2]}, {"fine_window_m": [0.05, math.inf]}, {"max_iterations": 10 ** 12}]))
    elif choice == 7:
        s.setdefault("bridge", {}).setdefault("damping", {})["modes"] = rng.choice([[100, 200], [1, 50], [2, 1]])
    else:
        s.setdefault("run", {})["duration_s"] = rng.choice([1e-9, 1e-4, 1e6, 1e300])
        if "track" in s and isinstance(s["track"], dict):
            s["track"]["sleeper_spacing_m"] = rng.choice([0.6, 1e6, 1e-3])
    return s


def _alias_bomb(levels: int, width: int, where: str) -> str:
    lines = ["a0: &a0 [x" + ", x" * (width - 1) + "]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return "\n".join(lines) + f"\n{where}: *a{levels - 1}\n"


def _text_case(rng: random.Random, text: str) -> bytes:
    """Hostile files: binary, non-UTF-8, cut, deep, alias bombs, huge."""
    choice = rng.randrange(10)
    if choice == 0:
        return bytes(rng.randrange(256) for _ in range(rng.choice([10, 1000, 5000])))
    if choice == 1:
        return text.encode("utf-16")
    if choice == 2:
        return text.encode()[:rng.randrange(1, len(text))]
    if choice == 3:
        raw = bytearray(text.encode())
        for _ in range(rng.randint(1, 20)):
            raw[rng.randrange(len(raw))] = rng.randrange(256)
        return bytes(raw)
    if choice == 4:
        n = rng.choice([40, 1000, 20000])
        return (text + "\nextra: " + "[" * n + "]" * n + "\n").encode()
    if choice == 5:
        n = rng.choice([40, 3000])
        return (text + "\nextra:\n" + "".join(" " * i + f"k{i}:\n" for i in range(n)) + " " * n + "v: 1\n").encode()
    if choice == 6:
        return (_alias_bomb(rng.choice([3, 9, 12]), rng.choice([3, 9]), "extra") + text).encode()
    if choice == 7:
        bomb = _alias_bomb(rng.choice([2, 10]), 9, "description")
        return (bomb + "\n".join(line for line in text.splitlines() if not line.startswith("description"))).encode()
    if choice == 8:
        return (text + "\n" + "".join(f"unknown_{i}: {i}\n" for i in range(rng.choice([10, 60000])))).encode()
    return (text + "\ndescription2: " + "y" * rng.choice([100, 2 << 20]) + "\n").encode()


def _cases():
    rng = random.Random(SEED)
    bundled = sorted(bundled_scenarios().items())
    texts = {name: path.read_text() for name, path in bundled}
    dicts = {name: load_scenario_file(path) for name, path in bundled}
    for i in range(N_CASES):
        name = rng.choice(sorted(texts))
        kind = rng.random()
        if kind < 0.55:
            data = _mutate_values(rng, dicts[name])
        elif kind < 0.85:
            data = _mutate_physics(rng, dicts[name])
        else:
            yield i, name, "text", _text_case(rng, texts[name])
            continue
        yield i, name, "values" if kind < 0.55 else "physics", _flow_yaml(data).encode()


def _flow_yaml(value) -> str:
    """YAML flow text of a tree of plain values (faster than yaml.safe_dump; same values back)."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_flow_yaml(k)}: {_flow_yaml(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(_flow_yaml(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        text = repr(value)
        return text if "." in text or "e" not in text else text.replace("e", ".0e", 1)
    if isinstance(value, (int, datetime.date)):
        return str(value)
    return json.dumps(value)


def test_mutated_scenarios_are_refused_by_field_or_accepted(tmp_path):
    outcomes = {"refused": 0, "accepted": 0}
    unexpected, slow, accepted, refused_fields = [], [], [], set()
    cpu_total = 0.0
    for i, name, kind, raw in _cases():
        path = tmp_path / f"case_{i:04d}.yaml"
        path.write_bytes(raw)
        t0 = time.process_time()
        try:
            scenario = load_scenario_file(path)
            check_scenario(scenario)
            outcomes["accepted"] += 1
            accepted.append((i, scenario))
        except ScenarioError as exc:
            outcomes["refused"] += 1
            message = str(exc)
            field = message.split(":", 1)[0]
            assert field and " " not in field and ": got " in message, (i, name, kind, message)
            refused_fields.add(field.split("[", 1)[0].split(".", 1)[0])
        except Exception as exc:                      # noqa: BLE001 - what the test is about
            unexpected.append((i, name, kind, f"{type(exc).__name__}: {exc}"[:300]))
        cpu = time.process_time() - t0
        cpu_total += cpu
        if cpu > 2.0:
            slow.append((round(cpu, 2), i, name, kind))
        path.unlink()
    print(f"\nfuzz: {N_CASES} files, {outcomes['refused']} refused naming a field, {outcomes['accepted']} accepted, "
          f"{len(unexpected)} other exceptions; CPU {cpu_total:.1f} s; slowest > 2 s CPU: {sorted(slow)[-5:]}")
    assert not unexpected, unexpected[:10]
    assert outcomes["refused"] > N_CASES // 2 and outcomes["accepted"] > N_CASES // 20
    assert {"scenario", "vehicle", "bridge", "irregularities", "solver"} <= refused_fields

    # Whatever check_scenario accepts, build_simulation builds (a sample spread over the cases).
    step = max(1, len(accepted) // BUILD_SAMPLE)
    built = 0
    for i, scenario in accepted[::step][:BUILD_SAMPLE]:
        sim = build_simulation(scenario)
        assert sim.track_bridge.n_dof > 0 and sim.vehicle.n_wheels > 0, i
        built += 1
    print(f"fuzz: {built} accepted files built with build_simulation")
    assert built == min(BUILD_SAMPLE, len(accepted))


RANGED_SCENARIOS = ("paper_base_140kmh_rssi_quarter", "sprung_mass_biggs")


def _with(scenario: dict, path: str, value) -> dict:
    s = copy.deepcopy(scenario)
    node = s
    *sections, key = path.split(".")
    for name in sections:
        node = node.setdefault(name, {})
    node[key] = value
    return s


def _at(scenario: dict, path: str, value: float) -> dict:
    """The scenario with ``path`` set to ``value`` and the products checked apart kept as they were:
    E I, G / E (with E) and rho A (with A)."""
    s = _with(scenario, path, value)
    b = s["bridge"]
    if path == "bridge.youngs_modulus_Pa":
        E0 = float(scenario["bridge"]["youngs_modulus_Pa"])
        b["second_moment_m4"] = float(scenario["bridge"]["second_moment_m4"]) * E0 / value
        b["shear_modulus_Pa"] = float(scenario["bridge"].get("shear_modulus_Pa", E0 / 2.4)) * value / E0
    if path == "bridge.area_m2":
        b["density_kg_per_m3"] = float(scenario["bridge"]["density_kg_per_m3"]) * float(scenario["bridge"]["area_m2"]) / value
    return s


def _builds_and_steps(scenario: dict) -> None:
    """Build the simulation, its loaded bridge frequencies finite, and 20 coarse steps taken."""
    from ttbi_contact.runner.run_output import bag_custom_data
    sim = build_simulation(scenario)
    frequencies = bag_custom_data(sim)["loaded_bridge_frequencies_Hz"]
    assert all(math.isfinite(f) and f > 0.0 for f in frequencies), frequencies
    steps = [0]
    sim.stm.run(stop_requested=lambda: steps.__setitem__(0, steps[0] + 1) or steps[0] >= 20)


@pytest.mark.parametrize("name", RANGED_SCENARIOS)
def test_every_ranged_bridge_and_track_number_builds_at_its_bounds_and_is_refused_beyond(name):
    """The numbers the beam elements and the modal solver divide by or raise to a power (module
    scenario_bounds.field_ranges: E, A, the shear coefficient, the element length, the track's
    masses, springs and dampers): at each end of its range the scenario builds, has finite
    bridge frequencies and steps (or another check refuses it by name); beyond either end, and at
    1e-300 and 1e300, it is refused naming that field."""
    from ttbi_bridge.track_bridge_scenario import parse_bridge, parse_track
    from ttbi_contact.runner.scenario_bounds import field_ranges
    base = load_scenario_file(bundled_scenarios()[name])
    rows = field_ranges(parse_track(base), parse_bridge(base))
    assert "bridge.shear_coefficient" in {row[0] for row in rows}
    built, refused_otherwise = 0, []
    for path, _value, (lo, hi), _unit in rows:
        for value in (lo, hi):
            try:
                check_scenario(_at(base, path, value))
            except ScenarioError as exc:               # another check (the DOF count, step adequacy)
                assert "must be in [" not in str(exc) or not str(exc).startswith(path), exc
                refused_otherwise.append(f"{path} = {value:g}: {exc}"[:160])
                continue
            _builds_and_steps(_at(base, path, value))
            built += 1
        for value in [v for v in (lo / 2.0 if lo > 0.0 else -1.0, hi * 2.0, 1e-300, 1e300) if not lo <= v <= hi]:
            with pytest.raises(ScenarioError) as err:
                check_scenario(_with(base, path, value))
            assert str(err.value).startswith(f"{path}: got"), (path, value, str(err.value))
    print(f"\n{name}: {len(rows)} ranged fields, {built} bound values built and stepped; refused by another "
          f"check: {refused_otherwise}")
    assert len(refused_otherwise) <= 1 and built == 2 * len(rows) - len(refused_otherwise), refused_otherwise


@pytest.mark.parametrize("name", RANGED_SCENARIOS)
def test_the_acceleration_builds_at_its_bounds_and_is_refused_beyond(name):
    """vehicle.acceleration_mps2 (ttbi_vehicle.vehicle_scenario.ACCELERATION_RANGE_MPS2, -3 to 3
    m/s^2): at each end of its range the scenario builds and steps; beyond either end, and at
    +/-1e300, it is refused naming that field. At a low speed the braking bound is the speed's
    (ttbi_contact.runner.scenario_bounds.passing_time_s: the speed stays at or above 1 km/h until
    the run ends): -3 m/s^2 is refused with the least acceleration allowed, which builds and steps."""
    from ttbi_vehicle.vehicle_scenario import ACCELERATION_RANGE_MPS2
    base = load_scenario_file(bundled_scenarios()[name])
    path = "vehicle.acceleration_mps2"
    lo, hi = ACCELERATION_RANGE_MPS2
    for value in (lo, hi):
        check_scenario(_with(base, path, value))
        _builds_and_steps(_with(base, path, value))
    for value in (2.0 * lo, 2.0 * hi, -1e300, 1e300):
        with pytest.raises(ScenarioError) as err:
            check_scenario(_with(base, path, value))
        assert str(err.value).startswith(f"{path}: got") and "must be in [-3, 3] m/s^2" in str(err.value)
    slow = _with(_with(base, path, lo), "vehicle.speed_kmh", 20.0)
    with pytest.raises(ScenarioError) as err:
        check_scenario(slow)
    message = str(err.value)
    assert message.startswith(f"{path}: got -3.0; from 20 km/h the speed would fall below 1 km/h"), message
    least = float(message.split("at least ")[1].split(" m/s^2")[0])
    assert lo < least < 0.0
    _builds_and_steps(_with(slow, path, least))
