"""Processes of the dashboard tests: the dashboard node and the synthetic deck source, started
through tests/ros_processes.py's process set, and what the source wrote when it was done."""

import http.client
import sys
import time
import zipfile
from pathlib import Path

import numpy as np

from ttbi_dashboard import dashboard_command

from ros_processes import ros_env, wait_for_log


def start_dashboard(procs, domain, name="dashboard", **options):
    proc = procs.start(name, dashboard_command(0, **options), ros_env(domain))
    port = int(wait_for_log(procs, name, r"serving http://127\.0\.0\.1:(\d+)/").group(1))
    return proc, port


def start_source(procs, domain, tmp_path, name="source", *, over=2, over_peak=4.2, duration=2.0, seed=0,
                 rate=1000.0, linger=600.0, channels=8):
    out = tmp_path / f"{name}.npz"
    cmd = [sys.executable, "-m", "ttbi_io.synthetic", "deck", "--channels", str(channels),
           "--duration", str(duration), "--rate", str(rate), "--seed", str(seed), "--output", str(out),
           "--wait-subscribers", "300", "--linger", str(linger)]
    if over is not None:
        cmd += ["--over", str(over), "--over-peak", str(over_peak)]
    return procs.start(name, cmd, ros_env(domain)), out


PUBLISHED_KEYS = {"t", "acc", "disp", "x", "stations", "pub_wall"}


def published(path: Path, timeout_s=600.0) -> dict:
    """What the synthetic source published, once it has written the whole file: an .npz (zip)
    whose end has not been written yet does not open, or lacks arrays."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with np.load(path) as z:
                data = {k: z[k] for k in z.files}
            if PUBLISHED_KEYS <= data.keys():
                return data
        except (OSError, ValueError, EOFError, zipfile.BadZipFile):
            pass                    # not there yet, or still being written
        if time.monotonic() > deadline:
            raise AssertionError(f"{path} was not written completely within {timeout_s:g} s")
        time.sleep(0.1)


def http_get(port, path):
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.request("GET", path)
    resp = conn.getresponse()
    body = resp.read()
    conn.close()
    return resp.status, body
