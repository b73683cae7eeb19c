"""Latency from a sensor sample's publication to its appearance in the browser.

    python -m ttbi_dashboard.benchmark [--rate 1000] [--duration 10] [--channels 8]
        [--wheel-messages 1] [--domain-id 97] [--markdown]

Starts the dashboard node, a headless Chromium (Debian's /usr/bin/chromium driven by
Playwright) on the page with ``?bench`` (the page then logs, for every frame it draws, the
wall time right after drawing and the newest simulation time present on every channel), and
the synthetic source (ttbi_io.synthetic deck) publishing ``--channels`` accelerometers plus their
displacements, /clock and ``--wheel-messages`` wheel-rail force messages per sample, at
``--rate`` samples per wall second, recording the wall time just before each sample's first
message. A sample's latency = wall time of the first drawn frame that holds that sample on
every channel - its publication time. Both clocks are this machine's (time.time() and the
page's performance.timeOrigin + now()). It includes the frame period (20 Hz: up to 50 ms of
waiting for the next frame) and the animation frame; it is what a person sees.

Prints p50, p90, p99 and max in ms, the samples lost (should be 0) and the frames the node
skipped for the page, as text or (``--markdown``) as a table row.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from ttbi_common.processes import stop_with_sigint

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]


def _env(domain_id: int) -> dict:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["PYTHONUNBUFFERED"] = "1"
    here = Path(__file__).resolve().parents[1]                 # the package's source or install dir
    env["PYTHONPATH"] = os.pathsep.join([str(here)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


def _stop(proc) -> None:
    stop_with_sigint(proc, 15.0)


def latencies(pub_t, pub_wall, draw_log, column: int = 0) -> tuple[np.ndarray, int]:
    """(latency s of every sample that appeared, number of samples that never appeared).

    ``draw_log`` rows: [drawn (ms), newest sample on every channel (s), run, frame built by the
    node (ms), frame received by the page (ms)]; ``column`` 0 measures to the drawing, 3 to
    the node's frame, 4 to the page's reception.
    """
    log = np.array([(row[column], row[1]) for row in draw_log
                    if row[1] is not None and np.isfinite(row[1])], dtype=float)
    if log.size == 0:
        return np.array([]), len(pub_t)
    wall_ms, shown_t = log[:, 0], log[:, 1]
    order = np.argsort(wall_ms, kind="stable")
    wall_ms, shown_t = wall_ms[order], shown_t[order]
    reach = np.maximum.accumulate(shown_t)                       # newest sample shown by each draw
    idx = np.searchsorted(reach, np.asarray(pub_t) - 1e-9, side="left")
    seen = idx < len(reach)
    lat = wall_ms[idx[seen]] / 1e3 - np.asarray(pub_wall)[seen]
    return lat, int((~seen).sum())


def run(rate: float, duration: float, channels: int, wheel_messages: int, domain_id: int,
        frame_rate: float = 20.0, dump: str | None = None) -> dict:
    from playwright.sync_api import sync_playwright

    env = _env(domain_id)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        node_log = open(tmp / "node.log", "w")
        node = subprocess.Popen([sys.executable, "-m", "ttbi_dashboard.dashboard_node", "--port", "0",
                                 "--frame-rate", str(frame_rate)], env=env, stdout=node_log,
                                stderr=subprocess.STDOUT)
        source = None
        try:
            port = None
            deadline = time.monotonic() + 60
            while port is None and time.monotonic() < deadline:
                m = re.search(r"serving http://127\.0\.0\.1:(\d+)/", (tmp / "node.log").read_text())
                port = int(m.group(1)) if m else None
                if node.poll() is not None:
                    raise RuntimeError((tmp / "node.log").read_text())
                time.sleep(0.1)
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
                page = browser.new_page(viewport={"width": 1600, "height": 1000})
                page.goto(f"http://127.0.0.1:{port}/?bench")
                page.wait_for_function("window.ttbi.frame !== null", timeout=30_000)
                out = tmp / "published.npz"
                source = subprocess.Popen(
                    [sys.executable, "-m", "ttbi_io.synthetic", "deck", "--channels", str(channels),
                     "--duration", str(duration), "--rate", str(rate), "--wheel-messages", str(wheel_messages),
                     "--output", str(out), "--wait-subscribers", "30", "--linger", "5"], env=env,
                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
                text, _ = source.communicate(timeout=duration * 5 + 300)
                n_pub = int(round(duration / 1e-3)) + 1
                page.wait_for_function(
                    "(n) => window.ttbi.frame && window.ttbi.frame.accel.length > 0 && "
                    "window.ttbi.frame.accel.every(a => a.n >= n)", arg=n_pub, timeout=120_000)
                time.sleep(0.3)
                draw_log = page.evaluate("window.ttbi.drawLog")
                dropped = page.evaluate("window.ttbi.frame.dropped")
                frames = page.evaluate("window.ttbi.frames")
                browser.close()
            with np.load(out) as z:
                pub_t, pub_wall = z["t"], z["pub_wall"]
            achieved = re.search(r"in ([0-9.]+) s wall", text)
            lat, missing = latencies(pub_t, pub_wall, draw_log)
            lat_node, _ = latencies(pub_t, pub_wall, draw_log, 3)
            lat_recv, _ = latencies(pub_t, pub_wall, draw_log, 4)
            if dump:
                np.savez(dump, pub_t=pub_t, pub_wall=pub_wall, draw_log=np.array(
                    [[np.nan if v is None else v for v in row] for row in draw_log], dtype=float))
        finally:
            if source is not None:
                _stop(source)
            _stop(node)
    ms = lat * 1e3
    return {"rate": rate, "achieved_rate": (len(pub_t) - 1) / float(achieved.group(1)) if achieved else None,
            "duration": duration, "channels": channels, "wheel_messages": wheel_messages,
            "messages_per_s": rate * (2 * channels + 1 + wheel_messages),
            "samples": int(len(pub_t)), "missing": missing, "frames": frames, "dropped": dropped,
            "p50": float(np.percentile(ms, 50)), "p90": float(np.percentile(ms, 90)),
            "p99": float(np.percentile(ms, 99)), "max": float(ms.max()),
            "node_p50": float(np.percentile(lat_node * 1e3, 50)), "node_p99": float(np.percentile(lat_node * 1e3, 99)),
            "recv_p50": float(np.percentile(lat_recv * 1e3, 50)), "recv_p99": float(np.percentile(lat_recv * 1e3, 99))}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ttbi_dashboard.benchmark", description=__doc__.split("\n\n")[0])
    parser.add_argument("--rate", type=float, nargs="+", default=[1000.0],
                        help="samples per wall second of the source; several values run one after another")
    parser.add_argument("--duration", type=float, default=10.0, help="simulation s per run (default 10)")
    parser.add_argument("--channels", type=int, default=8)
    parser.add_argument("--wheel-messages", type=int, default=1, help="wheel-rail force messages per sample")
    parser.add_argument("--domain-id", type=int, default=97)
    parser.add_argument("--markdown", action="store_true", help="print table rows for BENCHMARKS-dashboard.md")
    parser.add_argument("--dump", default=None, help="save publication times and the page's draw log (.npz)")
    args = parser.parse_args(argv)
    if args.markdown:
        print(f"<!-- {time.strftime('%Y-%m-%d')} on {platform.node()}: {platform.processor() or platform.machine()}, "
              f"{os.cpu_count()} cores, Python {platform.python_version()} -->")
        print("| samples/s (per channel) | achieved | messages/s | channels | wheel msgs/sample | samples | "
              "lost | p50 ms | p90 ms | p99 ms | max ms | frame built p50/p99 ms | page received p50/p99 ms | frames | "
              "skipped by node |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for rate in args.rate:
        r = run(rate, args.duration, args.channels, args.wheel_messages, args.domain_id, dump=args.dump)
        if args.markdown:
            print(f"| {r['rate']:g} | {r['achieved_rate']:.0f} | {r['messages_per_s']:.0f} | {r['channels']} | "
                  f"{r['wheel_messages']} | {r['samples']} | {r['missing']} | {r['p50']:.1f} | {r['p90']:.1f} | "
                  f"{r['p99']:.1f} | {r['max']:.1f} | {r['node_p50']:.1f} / {r['node_p99']:.1f} | "
                  f"{r['recv_p50']:.1f} / {r['recv_p99']:.1f} | {r['frames']} | {r['dropped']} |", flush=True)
        else:
            print(f"rate {r['rate']:g} samples/s/channel (achieved {r['achieved_rate']:.0f}), "
                  f"{r['messages_per_s']:.0f} messages/s, {r['samples']} samples, lost {r['missing']}: "
                  f"latency p50 {r['p50']:.1f} ms, p90 {r['p90']:.1f} ms, p99 {r['p99']:.1f} ms, "
                  f"max {r['max']:.1f} ms (frame built: p50 {r['node_p50']:.1f}, p99 {r['node_p99']:.1f}; page received: "
                  f"p50 {r['recv_p50']:.1f}, p99 {r['recv_p99']:.1f}); frames {r['frames']}, "
                  f"skipped by the node {r['dropped']}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
