"""The twin's CPU pinning (ttbi_twin.cpu_pinning): which process goes on which core, and that a
child started with it, and a running process pinned with it, run where they were put."""

import os
import subprocess
import sys

import pytest

from ttbi_twin.cpu_pinning import cpu_sets, describe, pin_before_exec, pin_running, shortest_step_ms


def test_none_leaves_every_process_to_the_operating_system():
    assert cpu_sets("none", {0, 1, 2, 3}) == {"coordinator": None, "vehicle": None, "track_bridge": None}
    assert describe(cpu_sets("none", {0, 1})) == "not pinned"


def test_split_on_two_cores_puts_the_track_bridge_alone():
    assert cpu_sets("split", {4, 7}) == {"coordinator": {4}, "vehicle": {4}, "track_bridge": {7}}
    assert describe(cpu_sets("split", {0, 1})) == "coordinator on core 0, vehicle on core 0, track_bridge on core 1"


def test_split_on_more_cores_gives_each_process_its_own():
    assert cpu_sets("split", {0, 1, 2, 3, 5}) == {"coordinator": {0}, "vehicle": {1}, "track_bridge": {2}}


def test_split_on_one_core_pins_nothing():
    assert cpu_sets("split", {3}) == {"coordinator": None, "vehicle": None, "track_bridge": None}


def test_an_unknown_pinning_is_refused_naming_the_choices():
    with pytest.raises(ValueError, match=r"--cpus: got 'all'; expected one of none, split"):
        cpu_sets("all", {0, 1})


CPU_MS = {"coordinator": 1.3, "vehicle": 0.65, "track_bridge": 1.15}     # ms of CPU a step


def test_the_floor_of_a_pinned_step_is_the_busiest_core():
    ms, bound_by = shortest_step_ms(CPU_MS, cpu_sets("split", {0, 1}), {0, 1})
    assert ms == pytest.approx(1.95, abs=1e-12)         # core 0: 1.3 + 0.65; core 1: 1.15
    assert bound_by == "core 0: coordinator + vehicle"
    ms, bound_by = shortest_step_ms(CPU_MS, cpu_sets("split", {0, 1, 2}), {0, 1, 2})
    assert (ms, bound_by) == (pytest.approx(1.3, abs=1e-12), "core 0: coordinator")


def test_the_floor_of_a_free_step_is_the_cpu_spread_over_every_core():
    ms, bound_by = shortest_step_ms(CPU_MS, cpu_sets("none", {0, 1}), {0, 1})
    assert (ms, bound_by) == (pytest.approx(1.55, abs=1e-12), "the CPU spread over 2 cores")
    # pinned so evenly that no core holds more than the even spread: the spread is the floor
    even = {"coordinator": 1.0, "vehicle": 1.0, "track_bridge": 2.0}
    ms, bound_by = shortest_step_ms(even, cpu_sets("split", {0, 1}), {0, 1})
    assert (ms, bound_by) == (pytest.approx(2.0, abs=1e-12), "the CPU spread over 2 cores")


def _first_core():
    return min(os.sched_getaffinity(0))


def test_a_child_started_pinned_runs_on_its_core_and_so_do_its_threads():
    core = _first_core()
    probe = ("import os, threading; seen = []; "
             "t = threading.Thread(target=lambda: seen.append(sorted(os.sched_getaffinity(0)))); t.start(); t.join(); "
             "print(sorted(os.sched_getaffinity(0)), seen[0])")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True,
                         preexec_fn=pin_before_exec({core}))
    assert out.stdout.split() == [f"[{core}]", f"[{core}]"]
    assert pin_before_exec(None) is None


def test_a_running_process_is_pinned_thread_by_thread_and_released():
    core = _first_core()
    child = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    try:
        pin_running(child.pid, {core})
        for tid in os.listdir(f"/proc/{child.pid}/task"):
            assert os.sched_getaffinity(int(tid)) == {core}
        pin_running(child.pid, None)                 # back to every core this process may use
        assert os.sched_getaffinity(child.pid) == os.sched_getaffinity(0)
    finally:
        child.stdin.close()
        child.wait(timeout=60)
