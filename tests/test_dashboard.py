"""The live dashboard: a real headless Chromium (Debian's, driven by Playwright) on the
page the dashboard node serves, fed by a publisher of known synthetic data and by the live twin.

Every test runs its processes with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID
of its own (reserved on this host through ros-domain-coordinator: tests/ros_processes.py), stops
only the processes it started, by PID, and asserts on what the page shows, never on wall-clock
durations; it waits for events (a line in a log, a file written completely, the page showing
the samples) with generous timeouts only so that a broken run ends. A screenshot of the page is kept
in test-artifacts/dashboard.png (and dashboard-twin.png, dashboard-restart.png).
"""

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dashboard_processes import http_get, published, start_dashboard, start_source
from inprocess_bag import inprocess_run
from ros_processes import DomainIds, ros_env

REPO = Path(__file__).resolve().parents[1]
ARTIFACTS = REPO / "test-artifacts"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]

_DOMAINS = DomainIds(80, 4)
fresh_domain = _DOMAINS.fresh


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} missing: apt-get install -y chromium (scripts/setup.sh does)")
    from playwright.sync_api import sync_playwright
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    context = browser.new_context(viewport={"width": 1600, "height": 1000})
    pg = context.new_page()
    pg.errors = []
    pg.on("pageerror", lambda e: pg.errors.append(str(e)))
    yield pg
    context.close()


def wait_all_samples(page, n_channels, n_samples, timeout_ms=300_000, min_epoch=0):
    """Wait until the page shows n_samples on each of n_channels cards, in run >= min_epoch."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout
    try:
        page.wait_for_function(
            """([nc, ns, ep]) => {
                 const cards = [...document.querySelectorAll('.card')];
                 const f = window.ttbi.frame;
                 return f && f.epoch >= ep && cards.length >= nc && cards.every(c => +c.dataset.samples >= ns);
               }""", arg=[n_channels, n_samples, min_epoch], timeout=timeout_ms, polling=100)
    except PlaywrightTimeout:
        state = page.evaluate("""() => ({state: window.ttbi.state, frames: window.ttbi.frames,
            epoch: window.ttbi.frame && window.ttbi.frame.epoch,
            samples: [...document.querySelectorAll('.card')].map(c => c.dataset.channel + ':' + c.dataset.samples)})""")
        raise AssertionError(f"the page did not show {n_samples} samples on {n_channels} channels: {state}") from None


def shown_peak(page, station, role="peak") -> float:
    return float(page.locator(f'.card[data-channel="{station}"] [data-role="{role}"]').inner_text())


def card_is_over(page, station) -> bool:
    """Whether a card shows its raw peak over the limit (amber frame, 'raw > limit')."""
    card = page.locator(f'.card[data-channel="{station}"]')
    over = card.get_attribute("data-over") == "true"
    assert over == ("over" in card.get_attribute("class").split())
    assert card.locator(".rawtag").is_visible() == over
    return over


def wait_analysis(page, n_samples, timeout_ms=300_000):
    """Wait until the page has the analysis of a run of n_samples per channel (every channel)."""
    page.wait_for_function("""(n) => { const a = window.ttbi.shownAnalysis;
        return a && a.channels.length > 0 && a.channels.every(c => c.samples >= n); }""",
                           arg=n_samples, timeout=timeout_ms, polling=200)


def assert_verdict_shown(page, stations, t, acc, f1, f3, limit=3.5):
    """The EN 1990 filtered peak and verdict of each card and of the table: ttbi_record.signals'
    (the function scripts/analyse.sh uses), to the display's 3 decimals."""
    from ttbi_record.signals import sensor_figures
    rows = {r["id"]: r for r in page.evaluate("""() => [...document.querySelectorAll('#summary tbody tr')].map(r =>
        ({id: r.cells[0].textContent, raw: r.cells[2].textContent, filtered: r.cells[3].textContent,
          verdict: r.cells[6].textContent}))""")}
    for c, station in enumerate(stations):
        fig = sensor_figures(station, t, acc[:, c], f1, f3, limit)
        shown = shown_peak(page, station, "fpeak")
        assert abs(shown - fig.filtered_peak) <= 0.0005 + 1e-12, (station, shown, fig.filtered_peak)
        card = page.locator(f'.card[data-channel="{station}"]')
        assert card.get_attribute("data-verdict") == ("pass" if fig.passed else "fail"), station
        assert (card.locator(".badge").inner_text() == "EN 1990 FAIL") == (not fig.passed)
        assert float(rows[station]["filtered"]) == float(f"{fig.filtered_peak:.3f}")
        assert float(rows[station]["raw"]) == float(f"{fig.peak:.3f}")
        assert rows[station]["verdict"] == ("PASS" if fig.passed else "FAIL")


def hist_counts(page, which="channels"):
    """Buckets with data over the whole run, per channel (or per deflection station)."""
    return page.evaluate("""(which) => {
        const C = window.TTBIcharts, out = {};
        const src = which === "channels" ? [...window.ttbi.channels].map(([id, ch]) => [id, ch.hist]) : [...window.ttbi.dispHists];
        for (const [id, h] of src) out[id] = C.histCount(h, -1e9, 1e9);
        return out; }""", which)


def wait_text(page, selector, pattern, timeout_ms=60_000):
    """Wait until the element's text matches the regular expression ``pattern``."""
    page.wait_for_function("([sel, pat]) => new RegExp(pat).test(document.querySelector(sel).textContent)",
                           arg=[selector, pattern], timeout=timeout_ms, polling=100)


def set_slider(page, t_end):
    page.evaluate("""(t) => { const s = document.getElementById('time-slider'); s.value = t;
        s.dispatchEvent(new Event('input')); }""", t_end)
    # the view moved, and the side panels (drawn at most 10 times a second) were drawn for it
    page.wait_for_function("(t) => { const v = window.ttbi.viewRange(); "
                           "return v && Math.abs(v.t1 - t) < 1e-6 && window.ttbi.panelsDrawn(); }",
                           arg=t_end, timeout=30_000)


def trace_pixels(page, station) -> int:
    """Pixels of the trace colour (or the over-limit red) drawn on a channel's canvas."""
    return page.evaluate("""(st) => {
        const cv = document.querySelector(`.card[data-channel="${st}"] canvas`);
        const d = cv.getContext('2d').getImageData(0, 0, cv.width, cv.height).data;
        let n = 0;
        for (let i = 0; i < d.length; i += 4) {
          const r = d[i], g = d[i + 1], b = d[i + 2];
          if ((b > 200 && g > 150 && r < 120) || (r > 200 && g < 90 && b < 90)) n++;
        }
        return n;
    }""", station)


def assert_peaks_shown(page, pub):
    acc = pub["acc"]
    for c, station in enumerate(pub["stations"]):
        true_peak = float(np.max(np.abs(acc[:, c])))
        shown = shown_peak(page, str(station))
        assert abs(shown - true_peak) <= 0.0005 + 1e-12, (station, shown, true_peak)   # shown with 3 decimals
        assert card_is_over(page, str(station)) == (true_peak > 3.5), station


# --- 1. known data: traces, peaks, the channel over the limit, a screenshot -----------------------------

def assert_scrubbing(page):
    """Pause, zoom in to a 1 s view, slide back to t = 1.5 s of the synthetic run: the view and
    the train drawn where it was then; then the whole run in view."""
    page.click("#pause-btn")
    assert page.get_attribute("#pause-btn", "data-follow") == "false"
    page.click("#zoom-in")
    page.wait_for_function("() => Math.abs(window.ttbi.viewRange().t1 - window.ttbi.viewRange().t0 - 1.0) < 1e-9")
    set_slider(page, 1.5)
    view = page.evaluate("window.ttbi.viewRange()")
    assert view["t0"] == pytest.approx(0.5) and not view["live"] and view["tc"] == pytest.approx(1.5)
    from ttbi_io.synthetic import BRIDGE_L, train_wheels
    speed = 140 / 3.6
    lead_at = -0.45 * speed * 2.0 + BRIDGE_L / 2 + float(np.max(train_wheels()[1])) + speed * 1.502   # bucket 1.500-1.5025 s
    text = page.locator("#train-info").inner_text()
    m = re.search(r"At t = 1\.500 s: leading wheel at x = (-?[0-9.]+) m", text)
    assert m and float(m.group(1)) == pytest.approx(lead_at, abs=0.011), text
    assert trace_pixels(page, "span_3_9") > 100
    page.click("#all-btn")                      # the whole run in view
    page.wait_for_function("() => window.ttbi.viewRange().t0 <= 0 && window.ttbi.viewRange().t1 >= 2.0")
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "dashboard-whole-run.png"), full_page=True)


def assert_exports(page, port, pub, stations, n):
    """CSV of the run and of the view, and the PNG of the page."""
    # CSV export: the samples as published
    status, body = http_get(port, "/run.csv")
    lines = body.decode().splitlines()
    assert status == 200 and lines[0] == "t_s," + ",".join(f"{s}_acc_mps2" for s in stations) and len(lines) == n + 1
    table = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    assert np.allclose(table[:, 0], pub["t"], rtol=0, atol=1e-9)           # the stamps (ns), in s
    assert np.array_equal(table[:, 1:], pub["acc"])
    status, body = http_get(port, "/run.csv?t0=0.5&t1=0.502")
    assert len(body.decode().splitlines()) == 4
    assert http_get(port, "/run.csv?t0=abc")[0] == 400
    with page.expect_download() as download:
        page.click("#csv-view-btn")
    assert Path(download.value.path()).read_text().count("\n") == 2 * 1000 + 2        # 2 s of view: t = 0 to 2 s
    # PNG export: the page as one image
    with page.expect_download() as download:
        page.click("#png-btn")
    png = Path(download.value.path()).read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert width == 1600 and height >= 1000


@pytest.mark.browser
@pytest.mark.ros
def test_page_shows_the_true_peak_and_marks_the_channel_over_the_limit(procs, page, tmp_path):
    domain = fresh_domain()
    _, port = start_dashboard(procs, domain)
    page.goto(f"http://127.0.0.1:{port}/")
    page.wait_for_function("window.ttbi.state !== 'connecting'", timeout=120_000)
    _, npz = start_source(procs, domain, tmp_path, over=2, over_peak=4.2, duration=2.0)
    pub = published(npz)
    n = pub["t"].size
    assert n == 2001 and np.max(np.abs(pub["acc"][:, 2])) == pytest.approx(4.2)
    wait_all_samples(page, 8, n)
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "dashboard.png"), full_page=True)

    stations = [str(s) for s in pub["stations"]]
    assert page.locator(".card").count() == 8
    assert_peaks_shown(page, pub)
    assert [s for s in stations if card_is_over(page, s)] == ["span_3_9"]
    for s in stations:                          # the traces are drawn
        assert trace_pixels(page, s) > 300, s
    # every 2.5 ms bucket of the run (t = 0 to 2 s) holds data, for every channel (nothing lost)
    assert hist_counts(page) == {s: 801 for s in stations}
    # train position and wheel-rail force from the wheel messages, a legend entry per wheel
    assert "wheels on the span" in page.locator("#train-info").inner_text()
    assert "kN" in page.locator("#force-info").inner_text()
    assert page.locator("#force-legend span").count() == 12
    summary = page.locator("#summary tbody tr.over td").first.inner_text()
    assert summary == "span_3_9"

    # the EN 1990 verdict on the filtered peak (no scenario: analyse.sh's default bridge), raw beside it
    wait_analysis(page, n)
    assert page.evaluate("window.ttbi.analysis.frequency_source").startswith("default bridge")
    assert_verdict_shown(page, stations, pub["t"], pub["acc"], 5.53, 47.9)
    an = page.evaluate("window.ttbi.analysis")
    assert an["cutoff_hz"] == 47.9 and an["f1_hz"] == 5.53
    # a spectrum per channel, drawn, its largest peak at the station's first frequency (5.6 + 0.1 c Hz)
    for c, s in enumerate(stations):
        ch = [x for x in an["channels"] if x["id"] == s][0]
        f, psd = np.array(ch["spectrum"]["f"]), np.array(ch["spectrum"]["psd"])
        low = f < 15
        assert f[low][np.argmax(psd[low])] == pytest.approx(5.6 + 0.1 * c, abs=0.3), s
        assert int(page.locator(f'.card[data-channel="{s}"] canvas.spectrum').get_attribute("data-points")) > 50
    # the exceedance log: the burst on span_3_9, raw, at its first sample
    log = page.evaluate("""() => [...document.querySelectorAll('#exceed-log tbody tr')].map(r => [...r.cells].map(c => c.textContent))""")
    i0 = int(0.4 * n)
    assert [row[1] for row in log] == ["span_3_9"] * len(log) and ["span_3_9", "raw"] == log[0][1:3]
    assert float(log[0][3]) == 4.2 and float(log[0][4]) == pytest.approx(pub["t"][i0], abs=1e-9)

    assert_scrubbing(page)
    assert_exports(page, port, pub, stations, n)
    assert page.errors == []


@pytest.mark.browser
@pytest.mark.ros
def test_page_follows_the_live_twin(procs, page, tmp_path):
    domain = fresh_domain()
    from ttbi_contact.runner.simulation import resolve_scenario
    scenario = resolve_scenario("sprung_mass_biggs").resolve()
    _, port = start_dashboard(procs, domain, scenario=scenario)
    page.goto(f"http://127.0.0.1:{port}/")
    page.wait_for_function("window.ttbi.state === 'nodata'", timeout=120_000)
    out = tmp_path / "twin"
    twin = procs.start("twin", [sys.executable, "-m", "ttbi_twin.twin", "sprung_mass_biggs", "--output", str(out),
                                "--domain-id", str(domain), "--peer-timeout", "300"], ros_env(domain))
    assert twin.wait(timeout=900) == 0, procs.log("twin")
    acc = np.load(out / "histories.npz")["bridge_acc_mps2"][:, 0]
    wait_all_samples(page, 1, acc.size)
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "dashboard-twin.png"), full_page=True)
    assert abs(shown_peak(page, "midspan") - float(np.max(np.abs(acc)))) <= 0.0005 + 1e-12
    frame = page.evaluate("window.ttbi.frame")
    assert frame["limit"] == 5.0                             # no ballasted track: EN 1990's direct-fastened limit
    assert card_is_over(page, "midspan") == bool(np.max(np.abs(acc)) > 5.0)
    assert trace_pixels(page, "midspan") > 100
    from ttbi_dashboard.scenario_info import scenario_info
    info = scenario_info(scenario)
    h = np.load(out / "histories.npz")
    wait_analysis(page, acc.size)
    stations = page.evaluate("window.ttbi.frame.accel.map(a => a.id)")
    names = list(info["stations"])
    assert_verdict_shown(page, stations, h["sample_t_s"], h["bridge_acc_mps2"][:, [names.index(s) for s in stations]],
                         info["f1_hz"], info["f3_hz"], limit=5.0)
    assert frame["bridge_length_m"] == 25.0                  # from the scenario
    assert page.locator("#scenario").inner_text() == "sprung_mass_biggs"
    assert frame["wheels"]["ids"] and frame["wheels"]["t"] == pytest.approx(0.9, abs=1e-6)
    assert page.errors == []


# --- 1b. an in-process bag replayed: the live run's page, markers, the RSSI estimate, then another scenario --

REPLAY_S = 0.3          # simulated s of the default scenario: the train onto the span, two axles over the RSSI


DAY_S = 86400.0
T0_UTC_S = 1797746400.0           # 2026-12-20 06:00 UTC
FUSED = {                         # three passes a day apart, the cavity 0.15 mm deeper each day
    "passes_in_history": 3, "passes_fused": 3, "rssi_present": True, "score": 21.5, "threshold": 6.0,
    "first_stage_position_m": 4.02, "position_m": 4.012, "position_sigma_m": 0.004, "kind": "cavity",
    "depth_m": 0.96e-3, "depth_sigma_m": 0.07e-3, "depth_min_m": 0.83e-3, "depth_max_m": 1.10e-3,
    "length_m": 0.060, "length_min_m": 0.030, "length_max_m": 0.150,
    "trend_passes": 3, "trend_rate_m_per_s": 0.15e-3 / DAY_S, "trend_rate_sigma_m_per_s": 0.04e-3 / DAY_S,
    "trend_p_value": 0.0021, "trend_alpha": 0.01, "growing": True,
    "trend_depth_at_mean_m": 0.95e-3, "trend_mean_utc_s": T0_UTC_S + DAY_S,
    "pass_numbers": [4, 5, 6], "pass_end_utc_s": [T0_UTC_S, T0_UTC_S + DAY_S, T0_UTC_S + 2 * DAY_S],
    "pass_speed_mps": [38.9, 38.6, 39.2], "pass_position_m": [4.01, 4.014, 4.011],
    "pass_position_sigma_m": [0.006, 0.007, 0.005], "pass_depth_m": [0.80e-3, 0.95e-3, 1.10e-3],
    "pass_depth_sigma_m": [0.10e-3, 0.12e-3, 0.08e-3], "pass_depth_min_m": [0.6e-3, 0.7e-3, 0.9e-3],
    "pass_depth_max_m": [1.0e-3, 1.2e-3, 1.3e-3],
}
ESTIMATE_PUBLISHER = f"FUSED = {FUSED!r}\n" + r'''
import sys, time
import rclpy
from ttbi_interfaces.msg import FusedRssiEstimate, RssiEstimate
from ttbi_io.constants import FUSED_ESTIMATE_TOPIC, RSSI_ESTIMATE_TOPIC
rclpy.init()
node = rclpy.create_node("estimate_source")
pub = node.create_publisher(RssiEstimate, RSSI_ESTIMATE_TOPIC, 10)
msg = RssiEstimate()
msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = 0, 300_000_000, "bridge"
msg.pass_number, msg.error, msg.rssi_present, msg.score, msg.threshold = 1, "", True, 9.5, 4.0
msg.position_m, msg.position_sigma_m, msg.kind = 4.01, 0.03, "cavity"
msg.depth_m, msg.depth_sigma_m, msg.length_m, msg.length_min_m, msg.length_max_m = 1.5e-3, 2e-4, 0.06, 0.04, 0.11
msg.speed_mps = 38.9
fused_pub = node.create_publisher(FusedRssiEstimate, FUSED_ESTIMATE_TOPIC, 10)
fused = FusedRssiEstimate()
fused.header.stamp.sec, fused.header.frame_id = int(FUSED["pass_end_utc_s"][-1]), "bridge"
for name, value in FUSED.items():
    setattr(fused, name, value)
print("publishing", flush=True)
while rclpy.ok():                 # until stopped: the dashboard subscribes once it has seen the topics
    pub.publish(msg)
    fused_pub.publish(fused)
    rclpy.spin_once(node, timeout_sec=0.2)
'''


def assert_history_shown(page):
    """The history plot of FUSED: each pass's point where its time and depth are on the plot's
    axes (to a tenth of a pixel) and drawn there in the points' colour, its error bar 2 sigma
    long, the trend line from 0.80 to 1.10 mm drawn in red (growing), and the verdict in words."""
    wait_text(page, "#fused-info", "^Fused over 3 of 3 passes kept \\(passes 4\u20136\\): cavity at x = 4\\.012 "
              "\u00b1 0\\.004 m, 0\\.96 \u00b1 0\\.07 mm deep \\(95 %: 0\\.83\u20131\\.10 mm\\), 60 mm long "
              "\\(score 21\\.50 / 6\\.00\\)$", timeout_ms=300_000)
    assert page.locator("#trend-info").inner_text() == ("Trend over 3 passes: +0.150 \u00b1 0.040 mm/day, GROWING "
                                                        "(p = 0.0021; growth when p < 0.01)")
    assert "growing" in page.get_attribute("#trend-info", "class").split()
    page.wait_for_function("window.ttbi.historyPlot && window.ttbi.historyPlot.points.length === 3", timeout=30_000)
    plot = page.evaluate("window.ttbi.historyPlot")
    box = plot["box"]

    def t_at(x):
        return plot["t0"] + (x - box["left"]) / box["pw"] * (plot["t1"] - plot["t0"])

    def d_at(y):                                                       # mm
        return plot["lo"] + (box["top"] + box["ph"] - y) / box["ph"] * (plot["hi"] - plot["lo"])

    px_per_mm = box["ph"] / (plot["hi"] - plot["lo"])
    s_per_px = (plot["t1"] - plot["t0"]) / box["pw"]
    for p, t, d, sd, n in zip(plot["points"], FUSED["pass_end_utc_s"], FUSED["pass_depth_m"],
                              FUSED["pass_depth_sigma_m"], FUSED["pass_numbers"]):
        assert p["pass"] == n and p["t"] == t and p["d"] == pytest.approx(d * 1e3, rel=1e-12)
        assert abs(t_at(p["x"]) - t) < 0.1 * s_per_px and abs(d_at(p["y"]) - d * 1e3) < 0.1 / px_per_mm
        assert p["yBottom"] - p["yTop"] == pytest.approx(2 * sd * 1e3 * px_per_mm, rel=1e-9)
    trend = plot["trend"]
    assert trend["d0"] == pytest.approx(0.80, rel=1e-9) and trend["d1"] == pytest.approx(1.10, rel=1e-9)
    assert abs(d_at(trend["y0"]) - 0.80) < 1e-9 and abs(d_at(trend["y1"]) - 1.10) < 1e-9
    # what the canvas holds there: the points in their yellow, the line between them in red
    colours = page.evaluate("""([pts, line]) => { const cv = document.getElementById('history-canvas');
        const ctx = cv.getContext('2d'), r = window.devicePixelRatio || 1;
        const at = (x, y) => Array.from(ctx.getImageData(Math.round(x * r), Math.round(y * r), 1, 1).data);
        return {points: pts.map(p => at(p.x, p.y)),
                line: [-1, 0, 1].map(dy => at(0.75 * line.x0 + 0.25 * line.x1, 0.75 * line.y0 + 0.25 * line.y1 + dy))}; }""",
                           [plot["points"], trend])
    for rgba in colours["points"]:
        assert rgba[:3] == [250, 204, 21], rgba                        # #facc15
    assert any(rgba[0] > 180 and rgba[1] < 120 and rgba[2] < 120 for rgba in colours["line"]), colours["line"]   # #ef4444


def entry_and_rssi_times(run: Path, rssi_x: float) -> tuple[float, list]:
    """When the leading wheel reached x = 0 and each wheel x = rssi_x, from the run's histories
    (linear between solver steps, as the dashboard interpolates between wheel messages)."""
    h = np.load(run / "histories.npz")
    t, x = h["step_t_s"], h["wheel_x_m"]

    def crossing(xs, at):
        i = int(np.flatnonzero((xs[:-1] < at) & (xs[1:] >= at))[0]) + 1
        return t[i - 1] + (at - xs[i - 1]) / (xs[i] - xs[i - 1]) * (t[i] - t[i - 1])

    lead = x.max(axis=1)
    passes = [crossing(x[:, j], rssi_x) for j in range(x.shape[1]) if x[:, j].max() >= rssi_x > x[0, j]]
    return crossing(lead, 0.0), passes


@pytest.mark.browser
@pytest.mark.ros
def test_a_replayed_inprocess_bag_with_markers_estimate_and_then_another_scenario(procs, page, tmp_path):
    from ttbi_dashboard.scenario_info import scenario_info
    from ttbi_io.bag_reader import open_bag
    from ttbi_record.analyse import analyse_bag

    scenario, run = inprocess_run(tmp_path / "inprocess", REPLAY_S)
    info = scenario_info(scenario)
    domain = fresh_domain()
    _, port = start_dashboard(procs, domain, scenario=scenario)
    page.goto(f"http://127.0.0.1:{port}/")
    page.wait_for_function("window.ttbi.state === 'nodata'", timeout=120_000)
    player = procs.start("player", [sys.executable, "-m", "ttbi_record.player", str(run / "bag"),
                                    "--topics", "/ttbi/bridge/**", "/ttbi/contact/wheel_rail_force", "/clock",
                                    "--wait-for-subscribers", "1", "--wait-timeout", "300", "--linger", "600"],
                         ros_env(domain))
    h = np.load(run / "histories.npz")
    stations = [f"span_{k}_8" for k in range(1, 8)]
    n = h["sample_t_s"].size
    wait_all_samples(page, 7, n)
    wait_analysis(page, n)
    page.wait_for_function("(n) => window.ttbi.frame.wheels.t >= n", arg=float(h["step_t_s"][-1]) - 1e-9, timeout=300_000)
    # as live: the cards in station order with the run's raw peaks, the verdict of analyse.sh with
    # the scenario's frequencies, the scenario's name, the speed
    assert page.evaluate("window.ttbi.frame.accel.map(a => a.id)") == stations
    for c, s in enumerate(stations):
        assert abs(shown_peak(page, s) - float(np.max(np.abs(h["bridge_acc_mps2"][:, c])))) <= 0.0005 + 1e-12
    assert_verdict_shown(page, stations, h["sample_t_s"], h["bridge_acc_mps2"], info["f1_hz"], info["f3_hz"])
    analysed = analyse_bag(open_bag(run / "bag"), f1=info["f1_hz"], f3=info["f3_hz"])
    by_topic = {fig.topic: fig for fig in analysed["sensors"]}
    for ch in page.evaluate("window.ttbi.analysis.channels"):
        assert ch["filtered_peak"] == pytest.approx(by_topic[f"/ttbi/bridge/accel/{ch['id']}"].filtered_peak, abs=1e-12)
    assert page.locator("#scenario").inner_text() == info["name"] == "paper_base_140kmh_rssi_quarter"
    assert page.locator("#speed").inner_text() == "140.0 km/h"
    assert page.locator("#verdict").inner_text() == "PASS"
    # markers: the train onto the span, each wheel over the RSSI at x = 4 m (the times of the run)
    t_entry, t_rssi = entry_and_rssi_times(run, 4.0)
    events = page.evaluate("window.ttbi.frame.events")
    assert [e["t"] for e in events if e["kind"] == "entry"] == [pytest.approx(t_entry, abs=1e-9)]
    assert sorted(e["t"] for e in events if e["kind"] == "rssi") == pytest.approx(sorted(t_rssi), abs=1e-9)
    assert len(t_rssi) == 2
    # deflection and interface-force histories, the span drawing with the scenario's RSSI
    # (the deflections and the interface force come on topics of their own: waited for, not assumed
    # in with the accelerations; on a loaded machine they were still arriving)
    page.wait_for_function("""() => {
        const C = window.TTBIcharts, hists = [...window.ttbi.dispHists.values()];
        return hists.length === 7 && hists.every(h => C.histCount(h, -1e9, 1e9) > 100)
               && C.histCount(window.ttbi.ifaceHist, -1e9, 1e9) > 100; }""", timeout=120_000, polling=100)
    assert set(hist_counts(page, "disp")) == set(stations) and min(hist_counts(page, "disp").values()) > 100
    assert page.evaluate("window.TTBIcharts.histCount(window.ttbi.ifaceHist, -1e9, 1e9)") > 100
    wait_text(page, "#iface-info", r"train -?[0-9.]+ kN")              # the side panels: up to 10 times a second
    # the inspection's estimate: a band on the span, kind and depth in words
    procs.start("estimate", [sys.executable, "-c", ESTIMATE_PUBLISHER], ros_env(domain))
    wait_text(page, "#estimate-info", "cavity 1\\.50 \u00b1 0\\.20 mm deep at x = 4\\.010 \u00b1 0\\.030 m", timeout_ms=300_000)
    assert page.evaluate("window.ttbi.frame.estimate.pass_number") == 1
    # and its passes fused: the history plot with the trend, the verdict in words
    assert_history_shown(page)
    # scrub to the first axle over the RSSI: the train drawn there
    page.click("#pause-btn")
    set_slider(page, round(t_rssi[0], 4))
    m = re.search(r"leading wheel at x = ([0-9.]+) m", page.locator("#train-info").inner_text())
    assert m and float(m.group(1)) == pytest.approx(4.0, abs=0.15)
    page.click("#all-btn")
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "dashboard-replay.png"), full_page=True)
    assert page.errors == []

    # then a run of another bridge (the synthetic 8-station deck): everything of the first run goes
    epoch = page.evaluate("window.ttbi.frame.epoch")
    procs.stop("player")
    procs.stop("estimate")
    _, npz = start_source(procs, domain, tmp_path, over=None, duration=1.0)
    pub = published(npz)
    # the new run's last sample on every new card (a new station's first samples can land in the
    # old run when they come before any topic of the old run goes back in time, and go with it)
    page.wait_for_function("""([ep, t, ids]) => { const f = window.ttbi.frame;
        return f.epoch > ep && ids.every(id => f.accel.some(a => a.id === id && a.n > 0 && Math.abs(a.last_t - t) < 1e-9)); }""",
                           arg=[epoch, float(pub["t"][-1]), [str(s) for s in pub["stations"]]], timeout=300_000)
    assert page.evaluate("window.ttbi.frame.accel.map(a => a.id)") == [str(s) for s in pub["stations"]]
    assert page.locator(".card").count() == 8
    assert page.locator("#scenario").inner_text() == "not " + info["name"]
    frame = page.evaluate("window.ttbi.frame")
    assert frame["estimate"] is None and all(e["kind"] != "rssi" for e in frame["events"])
    assert frame["bridge_length_m"] == pytest.approx(16.0)         # from the new stations (L/9 .. 8L/9)
    wait_text(page, "#estimate-info", "none yet")
    assert page.get_attribute("#pause-btn", "data-follow") == "true"          # a new run is followed live
    # the passes fused are not the run's: the history stays
    assert page.evaluate("window.ttbi.fused.pass_numbers") == [4, 5, 6]
    assert page.locator("#fused-info").inner_text().startswith("Fused over 3 of 3 passes kept")
    assert page.errors == []


# --- 2. start order and a restarted source ---------------------------------------------------------------

@pytest.mark.browser
@pytest.mark.ros
def test_dashboard_started_first_then_a_restarted_source(procs, page, tmp_path):
    domain = fresh_domain()
    _, port = start_dashboard(procs, domain)
    page.goto(f"http://127.0.0.1:{port}/")
    page.wait_for_function("window.ttbi.state === 'nodata'", timeout=120_000)
    assert "No data" in page.locator("#banner").inner_text()
    assert page.locator("#no-channels").is_visible()

    first, npz1 = start_source(procs, domain, tmp_path, name="source1", over=1, over_peak=4.2, duration=1.0,
                               linger=600.0)   # until told: a publisher that exits takes its undelivered samples along
    pub1 = published(npz1)
    wait_all_samples(page, 8, pub1["t"].size)
    assert_peaks_shown(page, pub1)
    epoch1 = page.evaluate("window.ttbi.frame.epoch")
    first.send_signal(signal.SIGINT)            # everything arrived: end its linger
    assert first.wait(timeout=300) == 0
    page.wait_for_function("window.ttbi.state === 'stale'", timeout=300_000)     # the source has gone
    assert "No data for" in page.locator("#banner").inner_text()

    _, npz2 = start_source(procs, domain, tmp_path, name="source2", over=5, over_peak=3.9, duration=1.5, seed=1)
    pub2 = published(npz2)
    wait_all_samples(page, 8, pub2["t"].size, min_epoch=epoch1 + 1)
    page.wait_for_function("window.ttbi.state === 'live' || window.ttbi.state === 'stale'")
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "dashboard-restart.png"), full_page=True)
    assert_peaks_shown(page, pub2)                  # the new run's statistics, not the old run's
    assert card_is_over(page, "span_6_9") and not card_is_over(page, "span_2_9")
    counts = page.evaluate("window.ttbi.frame.accel.map(a => a.n)")
    assert counts == [pub2["t"].size] * 8
    assert page.errors == []
