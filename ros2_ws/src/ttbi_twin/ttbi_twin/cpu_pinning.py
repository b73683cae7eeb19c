"""Which CPU cores the twin's three processes run on (launcher and benchmark option ``--cpus``).

- ``split`` (default): each process pinned (``os.sched_setaffinity``, set in the child before
  it starts, so every thread it makes, the DDS threads included, inherits it). On two cores the
  coordinator and the vehicle share one and the track-bridge has the other: the
  track-bridge's step is the long one and runs while the coordinator prepares the next
  step or waits, and the vehicle's short step runs while the coordinator waits. On three or
  more cores each process has one of its own (the first three the launcher may use);
- ``none``: the operating system places them.

On this 2-core VM the twin took 14 % less wall time pinned than unpinned on a quiet machine,
and 21 % less with a busy loop of another program on one core (BENCHMARKS.md): unpinned, the
process that a message wakes is often put on the core of the one that sent it, and the
track-bridge's step, the long one, then shares a core. With one core there is nothing to
split and nothing is pinned.
"""

from __future__ import annotations

import os

CPU_PINNINGS = ("none", "split")
DEFAULT_PINNING = "split"
PROCESS_KINDS = ("coordinator", "vehicle", "track_bridge")


def cpu_sets(pinning: str, available=None) -> dict:
    """kind -> the set of cores it may run on, or None (no pinning). ``available``: the cores
    this process may use (default ``os.sched_getaffinity(0)``). A ValueError names a pinning
    that is not one of CPU_PINNINGS."""
    if pinning not in CPU_PINNINGS:
        raise ValueError(f"--cpus: got {pinning!r}; expected one of {', '.join(CPU_PINNINGS)}")
    cores = sorted(os.sched_getaffinity(0) if available is None else available)
    if pinning == "none" or len(cores) < 2:
        return {kind: None for kind in PROCESS_KINDS}
    if len(cores) == 2:
        return {"coordinator": {cores[0]}, "vehicle": {cores[0]}, "track_bridge": {cores[1]}}
    return {kind: {core} for kind, core in zip(PROCESS_KINDS, cores)}


def pin_before_exec(cores):
    """A subprocess.Popen ``preexec_fn`` that pins the child to ``cores`` (None: no pinning)."""
    if cores is None:
        return None
    cores = set(cores)
    return lambda: os.sched_setaffinity(0, cores)


def pin_running(pid: int, cores) -> None:
    """Pin every thread of running process ``pid`` to ``cores`` (None: every core this process
    may use), as the benchmark does to switch between pinnings from round to round (Linux:
    the threads are listed in /proc/PID/task)."""
    cores = set(os.sched_getaffinity(0) if cores is None else cores)
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            os.sched_setaffinity(int(tid), cores)
        except ProcessLookupError:          # a thread that ended meanwhile
            pass


def shortest_step_ms(cpu_ms: dict, sets: dict, available) -> tuple:
    """The least wall time a step can take on the cores ``available`` if each process needs
    ``cpu_ms[kind]`` ms of CPU a step (all its threads) and runs where ``sets[kind]`` puts it
    (cpu_sets; None: anywhere): ``(ms, what bounds it)``. Pinned, the busiest core bounds it
    (a process pinned to several cores is spread evenly over them); with any process free to
    move, the CPU spread evenly over every core. The benchmark prints it next to the measured
    step: where they are close, the cores, not the waiting, set the twin's speed."""
    cores = sorted(available)
    total = sum(cpu_ms.values())
    spread = total / len(cores)
    if any(sets[kind] is None for kind in cpu_ms):
        return spread, f"the CPU spread over {len(cores)} cores"
    load = {core: 0.0 for core in cores}
    on = {core: [] for core in cores}
    for kind, ms in cpu_ms.items():
        for core in sets[kind]:
            load[core] += ms / len(sets[kind])
            on[core].append(kind)
    busiest = max(cores, key=lambda core: load[core])
    if load[busiest] <= spread:
        return spread, f"the CPU spread over {len(cores)} cores"
    return load[busiest], f"core {busiest}: {' + '.join(on[busiest])}"


def describe(sets: dict) -> str:
    """'coordinator on core 0, vehicle on core 0, track_bridge on core 1', or 'not pinned'."""
    if all(cores is None for cores in sets.values()):
        return "not pinned"
    return ", ".join(f"{kind} on core {','.join(map(str, sorted(cores)))}" for kind, cores in sets.items())
