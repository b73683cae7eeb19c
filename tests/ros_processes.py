"""What the tests that start ROS 2 processes share: a ROS environment of the test's own, and
the processes a test started, stopped by PID when it ends.

Every such process gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, a ROS_DOMAIN_ID of the test's
own, and the project's packages first on PYTHONPATH from the paths this test process uses
(tests/workspace.py).
"""

import os
import signal
import subprocess
from pathlib import Path

from workspace import child_env


class DomainIds:
    """ROS_DOMAIN_IDs for one test module, from ``first`` to ``first + 5 * blocks - 1``, in blocks
    of five, so that two test runs on one machine, or two pytest-xdist workers of one run
    (scripts/test.sh runs ``pytest -n 2``), do not share a domain: each worker of a run takes a
    block of its own (by worker number), the run's blocks are chosen by the process id of the
    pytest that started it."""

    def __init__(self, first: int, blocks: int):
        worker = os.environ.get("PYTEST_XDIST_WORKER", "")          # "gw0", "gw1", ... under xdist
        workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
        if worker.startswith("gw") and workers > 1:
            if blocks < workers:
                raise ValueError(f"{blocks} domain blocks for {workers} pytest-xdist workers")
            run = os.getppid() % (blocks // workers)
            block = run * workers + int(worker[2:]) % workers
        else:
            block = os.getpid() % blocks
        self.base = first + block * 5
        self.count = 0

    def fresh(self) -> int:
        self.count += 1
        return self.base + self.count % 5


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
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise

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
