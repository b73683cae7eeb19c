"""Stopping a child process the way a user would (no ROS import)."""

from __future__ import annotations

import signal
import subprocess


def stop_with_sigint(proc: subprocess.Popen, timeout_s: float) -> tuple[int, bool]:
    """Ctrl-C for a child process: SIGINT (a node's clean shutdown, a recorder's finalised bag),
    then SIGKILL if it has not exited within ``timeout_s`` s. Returns (exit status, whether it had
    to be killed). A process that has already exited is only reaped."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=timeout_s), False
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait(), True
