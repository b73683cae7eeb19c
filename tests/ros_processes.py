"""What the tests that start ROS 2 processes share: a ROS environment of the test's own, and
the processes a test started, stopped by PID when it ends.

Every such process gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, a ROS_DOMAIN_ID of the test's
own, and the project's packages first on PYTHONPATH from the paths this test process uses
(tests/workspace.py).
"""

import os
import random
import re
import signal
import subprocess
import time
from pathlib import Path

import yaml
from domain_coordinator import domain_id as reserve_domain_id
from ttbi_common.processes import stop_with_sigint

from workspace import child_env


class DomainIds:
    """ROS_DOMAIN_IDs for the tests of one module, each reserved on this host while the test
    that took it runs, through ros-domain-coordinator (``domain_coordinator.domain_id``: a
    domain is taken by binding the TCP port 32768 + id, so a second pytest run from another
    checkout, another pytest-xdist worker or any other user of the coordinator on the host gets
    another one). The ids are 1-100, tried from a random start; ``first`` and ``blocks`` name the
    module's preferred range of the ids before (``first`` to ``first + 5 * blocks - 1``), tried
    first where it lies in 1-100. The fixed ids of the project's tools (scripts/env.sh's 42,
    the benchmarks' 79 and 97), which do not reserve theirs, are never given out. The
    reservations of a test are released when it ends (tests/conftest.py calls
    :func:`release_domains`), after its processes have stopped."""

    def __init__(self, first: int = 1, blocks: int = 20):
        preferred = [d for d in range(first, first + 5 * blocks) if 1 <= d <= 100]
        start = random.randrange(100)
        others = [1 + (start + k) % 100 for k in range(100)]
        self.candidates = [d for d in preferred + [d for d in others if d not in preferred]
                           if d not in UNRESERVED_TOOL_DOMAINS]

    def fresh(self) -> int:
        """A domain id no other holder of a reservation on this host uses, held until the test ends."""
        candidates = iter(self.candidates)
        reservation = reserve_domain_id(lambda: next(candidates))
        try:
            domain = reservation.__enter__()
        except (RuntimeError, StopIteration) as exc:
            raise RuntimeError("ros-domain-coordinator: all ROS domain ids 1-100 of this host are taken") from exc
        _RESERVED.append(reservation)
        return domain


UNRESERVED_TOOL_DOMAINS = (42, 79, 97)
"""ROS_DOMAIN_IDs the project's scripts and benchmarks use by default without a reservation."""

_RESERVED: list = []
"""The domain reservations (domain_coordinator context managers) taken since the last release."""


def release_domains() -> None:
    """Give back every domain id taken by :meth:`DomainIds.fresh` since the last call."""
    while _RESERVED:
        _RESERVED.pop().__exit__(None, None, None)


def ros_env(domain_id: int) -> dict:
    return child_env(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain_id),
                     PYTHONUNBUFFERED="1")


class Processes:
    """Processes started by one test, by name; all stopped (SIGINT, then SIGKILL) when it ends."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.procs: dict = {}

    def start(self, name: str, cmd: list, env: dict) -> subprocess.Popen:
        log = open(self.log_dir / f"{name}.log", "w")
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
        self.procs[name] = proc
        return proc

    def log(self, name: str) -> str:
        return (self.log_dir / f"{name}.log").read_text()

    def stop(self, name: str, timeout: float = 20.0) -> int:
        proc = self.procs[name]
        code, killed = stop_with_sigint(proc, timeout)
        if killed:
            raise subprocess.TimeoutExpired(proc.args, timeout)
        return code

    def stop_all(self, timeout: float = 15.0) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.procs.values():
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def wait_until(predicate, timeout: float, what: str, poll: float = 0.05):
    """The first true value of ``predicate()``, polled every ``poll`` s; AssertionError naming
    ``what`` after ``timeout`` s (generous deadlines: the tests run on busy machines too)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


def wait_for_log(procs, name, pattern, timeout_s=300.0) -> re.Match:
    """The first match of regex ``pattern`` in the log of process ``name``; AssertionError with
    the log when it has not come after ``timeout_s`` s, or at once when the process ended."""
    deadline = time.monotonic() + timeout_s
    proc = procs.procs[name]
    while time.monotonic() < deadline:
        m = re.search(pattern, procs.log(name))
        if m:
            return m
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    raise AssertionError(f"{name}: no {pattern!r} in its log:\n{procs.log(name)}")


def child_pid(parent: int, module: str) -> int | None:
    """The PID of the child of ``parent`` running ``python -m module`` (None if there is none yet)."""
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
            cmdline = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == parent and module.encode() in cmdline:
            return int(entry)
    return None


def bag_metadata_counts(bag: Path) -> dict:
    """Per-topic message counts in a bag's metadata.yaml (the recorder rewrites it at every
    flush); empty while the file is missing or half written."""
    try:
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return {}
    return {e["topic_metadata"]["name"]: e["message_count"] for e in info.get("topics_with_message_count") or []}
