"""A screenshot of the dashboard on a replayed bag (the README's picture).

    python -m ttbi_dashboard.screenshot BAG --scenario S --output docs/img/dashboard.png
        [--width 1400] [--height 900] [--inspect] [--domain-id 97]

Starts the dashboard node (``--scenario``), a headless Chromium (Debian's /usr/bin/chromium
driven by Playwright) on its page, and ttbi_record.player on BAG (the deck, the wheel-rail
forces, the interface force and /clock, in simulation time); with ``--inspect`` also
ttbi_inspect.inspect_node, whose RSSI estimate of the pass then shows on the span (and the pass,
fused on its own, in the RSSI history). Waits until the page holds every sample of the bag and
their analysis (and the estimate, and the fused one unless the pass was refused), shows the whole
run and saves the page as PNG. Everything runs on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=
LOCALHOST) in ROS domain ``--domain-id``; the processes it started are stopped by PID at the end.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from pathlib import Path

from .benchmark import CHROMIUM, CHROMIUM_ARGS, _env, _stop


def _wait_log(path: Path, pattern: str, proc, timeout_s: float = 120.0) -> re.Match:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = re.search(pattern, path.read_text())
        if m:
            return m
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    raise RuntimeError(f"no {pattern!r} in {path}:\n{path.read_text()}")


def _samples_per_station(bag_path: str) -> int:
    from ttbi_io.bag_reader import open_bag
    bag = open_bag(bag_path)
    counts = [bag.topics[t].count for t in bag.topics if t.startswith("/ttbi/bridge/accel/")]
    if not counts:
        raise RuntimeError(f"{bag_path}: no /ttbi/bridge/accel/* topic")
    return min(counts)


def shoot(bag: str, scenario: str, output: Path, width: int, height: int, inspect: bool, domain_id: int) -> None:
    import subprocess

    from playwright.sync_api import sync_playwright

    env = _env(domain_id)
    n = _samples_per_station(bag)
    procs = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        def start(name, cmd):
            log = open(tmp / f"{name}.log", "w")
            procs.append(subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT))
            return procs[-1], tmp / f"{name}.log"

        try:
            node, node_log = start("dashboard", [sys.executable, "-m", "ttbi_dashboard.dashboard_node", "--port", "0",
                                                 "--scenario", scenario])
            port = int(_wait_log(node_log, r"serving http://127\.0\.0\.1:(\d+)/", node).group(1))
            if inspect:
                start("inspect", [sys.executable, "-m", "ttbi_inspect.inspect_node", "--ros-args",
                                  "-p", f"scenario:={scenario}"])
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
                page = browser.new_page(viewport={"width": width, "height": height})
                page.goto(f"http://127.0.0.1:{port}/")
                page.wait_for_function("window.ttbi.frame !== null", timeout=60_000)
                start("player", [sys.executable, "-m", "ttbi_record.player", bag, "--topics", "/ttbi/bridge/**",
                                 "/ttbi/contact/wheel_rail_force", "/clock", "--wait-for-subscribers", "1",
                                 "--wait-timeout", "300", "--linger", "600"])
                page.wait_for_function(
                    """(n) => { const f = window.ttbi.frame, a = window.ttbi.analysis;
                       return f && f.accel.length > 0 && f.accel.every(c => c.n >= n) && a &&
                              a.channels.every(c => c.samples >= n); }""", arg=n, timeout=600_000, polling=250)
                if inspect:
                    # a refused pass (its estimate says why) is not kept, and no fused estimate follows it
                    page.wait_for_function("(e => e !== null && (e.error !== '' || window.ttbi.fused !== null))"
                                           "(window.ttbi.frame.estimate)", timeout=900_000, polling=500)
                page.click("#all-btn")
                page.wait_for_timeout(500)
                output.parent.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(output))
                browser.close()
        finally:
            for proc in reversed(procs):
                _stop(proc)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ttbi_dashboard.screenshot", description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", help="a bag folder (or .mcap) with the deck accelerometer topics")
    parser.add_argument("--scenario", required=True, help="the scenario of the bag (YAML or bundled name)")
    parser.add_argument("--output", required=True, type=Path, help="the PNG to write")
    parser.add_argument("--width", type=int, default=1400)
    parser.add_argument("--height", type=int, default=900)
    parser.add_argument("--inspect", action="store_true", help="also run the inspection node (its RSSI estimate)")
    parser.add_argument("--domain-id", type=int, default=97)
    args = parser.parse_args(argv)
    shoot(args.bag, args.scenario, args.output, args.width, args.height, args.inspect, args.domain_id)
    print(f"screenshot: {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
