"""The dashboard's parts without ROS or a browser: CDR field decoding, the min/max buckets and
frames (no peak lost, nothing lost when frames are skipped, a new run), the web server's paths,
the launcher hook and the Foxglove layout."""

import asyncio
import json
import math
import struct
import sys
import threading
import urllib.error
import urllib.request

import numpy as np
import pytest

from ttbi_dashboard import dashboard_command
from ttbi_dashboard.aggregator import Aggregator, BucketSeries, Cursor
from ttbi_dashboard.dashboard_node import build_parser, split_ros_args
from ttbi_io import cdr
from ttbi_io.cdr import (CdrError, decode_clock, decode_imu_z, decode_point_stamped, decode_stamp,
                         decode_wheel_rail_forces)


# --- CDR ------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("frame_id", ["", "b", "bridge/span_1_8", "bridge/midspan", "x" * 37])
def test_imu_and_point_fields_read_from_the_bytes_ttbi_common_writes(frame_id):
    rng = np.random.default_rng(len(frame_id))
    for _ in range(20):
        sec, nsec, a = int(rng.integers(0, 100)), int(rng.integers(0, 10**9)), float(rng.normal() * 5)
        t, z = decode_imu_z(cdr.encode_imu_z(sec, nsec, frame_id, a))
        assert z == a and t == sec + nsec * 1e-9
        x, d = float(rng.normal() * 10), float(rng.normal() * 1e-3)
        t, px, pz = decode_point_stamped(cdr.encode_point_stamped(sec, nsec, frame_id, x, 0.5, d))
        assert (px, pz) == (x, d) and t == sec + nsec * 1e-9
        assert decode_stamp(cdr.encode_imu_z(sec, nsec, frame_id, a)) == t
    assert decode_clock(cdr.encode_clock(12, 345_000_000)) == pytest.approx(12.345, abs=1e-12)


def test_wheel_rail_forces_read_from_the_bytes_ttbi_common_writes():
    rng = np.random.default_rng(3)
    for n_wheels in (0, 1, 4, 12):
        ids = [f"car{i // 4}/bogie{(i // 2) % 2}/axle{i % 2}"[: 3 + i] for i in range(n_wheels)]
        counts = [int(c) for c in rng.integers(0, 4, n_wheels)]
        cpos = [rng.normal(size=c) for c in counts]
        cfrc = [rng.normal(size=c) * 1e4 for c in counts]
        xs, fs = rng.normal(size=n_wheels) * 20, rng.normal(size=n_wheels) * 1e5
        touch = [c > 0 for c in counts]
        data = cdr.encode_wheel_rail_forces(3, 7, "track", ids, xs, fs, counts, cpos, cfrc, touch)
        t, got_ids, got_x, got_f, got_touch = decode_wheel_rail_forces(data)
        assert t == 3 + 7e-9 and got_ids == ids and got_touch == touch
        assert got_x == list(xs) and got_f == list(fs)


def test_big_endian_cdr_is_read_too():
    body = struct.pack(">iI", 5, 250_000_000) + struct.pack(">I", 2) + b"a\x00" + b"\x00" * 2 \
        + struct.pack(">3d", 1.5, 0.0, -0.25)
    assert decode_point_stamped(b"\x00\x00\x00\x00" + body) == (5.25, 1.5, -0.25)


@pytest.mark.parametrize("decode,data", [
    (decode_imu_z, cdr.encode_imu_z(1, 2, "bridge/span_1_8", 1.0)),
    (decode_point_stamped, cdr.encode_point_stamped(1, 2, "bridge", 1.0, 0.0, 2.0)),
    (decode_clock, cdr.encode_clock(1, 2)),
    (decode_wheel_rail_forces, cdr.encode_wheel_rail_forces(1, 2, "track", ["a", "bb"], [1.0, 2.0], [3.0, 4.0],
                                                            [1, 0], [[1.0], []], [[3.0], []], [True, False])),
])
def test_truncated_or_garbage_bytes_raise_cdr_error_only(decode, data):
    for cut in range(len(data)):
        try:
            decode(data[:cut])
        except CdrError:
            pass
    rng = np.random.default_rng(0)
    for _ in range(300):
        junk = bytearray(data)
        for i in rng.integers(0, len(junk), 3):
            junk[i] = int(rng.integers(0, 256))
        try:
            decode(bytes(junk))
        except CdrError:
            pass
    with pytest.raises(CdrError):
        decode(b"\x01\x02\x03")


# --- buckets, statistics, frames -------------------------------------------------------------------------

def test_a_single_sample_spike_survives_decimation():
    agg = Aggregator(window_s=2.0, buckets=100)          # 20 samples per bucket
    t = np.arange(2001) * 1e-3
    a = 0.3 * np.sin(2 * np.pi * 7 * t)
    a[1234] = -4.321
    for ti, ai in zip(t, a):
        agg.add_accel("s", float(ti), float(ai))
    f = agg.frame(Cursor())
    ch = f["accel"][0]
    assert min(v for v in ch["mn"] if v is not None) == -4.321
    assert ch["peak"] == 4.321 and ch["peak_val"] == -4.321 and ch["peak_t"] == pytest.approx(1.234)
    assert ch["over"] and ch["n_over"] == 1
    assert ch["rms"] == pytest.approx(math.sqrt(np.mean(a ** 2)), rel=1e-12)
    assert ch["n"] == 2001 and ch["k0"] == 0 and len(ch["mn"]) == 101        # the whole run: buckets 0..100


def _merge(client: dict, frame: dict) -> None:
    if frame["full"]:
        client.clear()
    for ch in frame["accel"]:
        if "k0" in ch:
            for i, (lo, hi) in enumerate(zip(ch["mn"], ch["mx"])):
                client.setdefault(ch["id"], {})[ch["k0"] + i] = (lo, hi)


def test_frames_skipped_by_a_slow_browser_lose_nothing():
    rng = np.random.default_rng(1)
    agg = Aggregator(window_s=1.0, buckets=200)
    slow, fast = Cursor(), Cursor()
    slow_view, fast_view = {}, {}
    t = 0.0
    for chunk in range(60):
        for _ in range(int(rng.integers(1, 80))):
            for c in range(3):
                agg.add_accel(f"c{c}", t, float(rng.normal()))
            t += 1e-3
        _merge(fast_view, agg.frame(fast))
        if chunk % 7 == 3:                                  # the slow browser gets one frame in seven
            _merge(slow_view, agg.frame(slow))
    _merge(slow_view, agg.frame(slow))
    _merge(fast_view, agg.frame(fast))
    reference = {}
    _merge(reference, agg.frame(Cursor()))                  # what a new browser gets: the whole run
    assert all(len(reference[c]) == math.floor(t / 1e-3 / 5 + 1e-9) + 1 for c in reference)   # 5 ms buckets
    for c in reference:
        for k, v in reference[c].items():
            assert slow_view[c][k] == v and fast_view[c][k] == v


def test_time_going_backwards_starts_a_new_run():
    agg = Aggregator(window_s=1.0, buckets=100)
    cursor = Cursor()
    for i in range(500):
        agg.add_accel("a", i * 1e-3, 5.0 if i == 100 else 0.1)
        agg.add_clock(i * 1e-3)
    assert agg.frame(cursor)["accel"][0]["over"]
    assert agg.epoch == 0 and not agg.frame(cursor)["full"]
    agg.add_accel("a", 0.0, 0.2)                            # the source was restarted
    f = agg.frame(cursor)
    assert agg.epoch == 1 and f["full"] and f["epoch"] == 1
    ch = f["accel"][0]
    assert ch["n"] == 1 and ch["peak"] == 0.2 and not ch["over"]
    assert f["head_t"] == 0.0


def test_a_run_of_another_scenario_replaces_the_channels_and_the_span():
    """A 25 m bridge with stations at midspan and the quarter point (the dashboard started with
    its scenario), then a run of a 16 m bridge with stations at the 1/8 points: only the new
    stations are shown, the span comes from them, the wheels are those of the new train."""
    agg = Aggregator(window_s=1.0, buckets=100, bridge_length_m=25.0)
    for i in range(200):
        t = i * 1e-3
        agg.add_clock(t)
        for name, x in (("midspan", 12.5), ("quarter", 6.25)):
            agg.add_accel(name, t, 0.3)
            agg.add_disp(name, t, x, -2e-3)
        agg.add_wheels(t, ["mass_w1"], [1.0 + 0.05 * i], [56e3], [True])
    assert agg.frame(Cursor())["bridge_length_m"] == 25.0
    cursor = Cursor()
    for i in range(100):
        t = i * 1e-3
        agg.add_clock(t)
        for k in range(1, 8):
            agg.add_accel(f"span_{k}_8", t, 0.1 * k)
            agg.add_disp(f"span_{k}_8", t, 2.0 * k, -1e-3)
        agg.add_wheels(t, ["car1_w1", "car1_w2"], [-3.0, -5.5], [80e3, 81e3], [True, True])
    f = agg.frame(cursor)
    assert agg.epoch == 1 and f["full"]
    assert [c["id"] for c in f["accel"]] == [f"span_{k}_8" for k in range(1, 8)]
    assert all(c["n"] == 100 for c in f["accel"])            # no card left without data
    assert [d["id"] for d in f["disp"]] == [f"span_{k}_8" for k in range(1, 8)]
    assert f["bridge_length_m"] == 16.0
    assert f["wheels"]["ids"] == ["car1_w1", "car1_w2"] and f["wheels"]["x"] == [-3.0, -5.5]


def test_a_new_station_whose_first_sample_starts_a_new_run_keeps_that_sample():
    """A run of another bridge: its first station's first sample comes before any topic of the
    old run goes back in time (here /clock); that sample is the new run's and is kept. A late
    joiner's history (a station behind the others that catches up) is not a new run."""
    agg = Aggregator(window_s=1.0, buckets=100)
    for i in range(300):
        agg.add_clock(i * 1e-3)
        agg.add_accel("old", i * 1e-3, 0.1)
    for i in range(300):                                   # history of a station joined late
        agg.add_accel("late", i * 1e-3, 0.2)
    assert agg.epoch == 0 and agg.accel["late"].n == 300 and not agg.accel["late"].behind
    for i in range(50):                                    # the new run: 'new' first, then /clock
        agg.add_accel("new", i * 1e-3, 0.3)
        agg.add_disp("new", i * 1e-3, 8.0, -1e-3)
        agg.add_clock(i * 1e-3)
    f = agg.frame(Cursor())
    assert agg.epoch == 1 and [c["id"] for c in f["accel"]] == ["new"] and f["accel"][0]["n"] == 50
    assert [d["id"] for d in f["disp"]] == ["new"]


def test_a_rerun_of_the_same_scenario_keeps_the_configured_span():
    agg = Aggregator(window_s=1.0, buckets=100, bridge_length_m=25.0)
    for run in range(2):
        for i in range(50):
            agg.add_accel("quarter", i * 1e-3, 0.3)
            agg.add_disp("quarter", i * 1e-3, 6.25, -2e-3)
    assert agg.epoch == 1 and agg.frame(Cursor())["bridge_length_m"] == 25.0


def test_reset_stats_keeps_the_traces():
    agg = Aggregator(window_s=1.0, buckets=100)
    for i in range(300):
        agg.add_accel("a", i * 1e-3, 4.0 if i == 10 else 0.5)
    agg.reset_stats()
    f = agg.frame(Cursor())
    ch = f["accel"][0]
    assert ch["n"] == 0 and ch["peak"] is None and not ch["over"]
    assert max(v for v in ch["mx"] if v is not None) == 4.0


def test_channels_sorted_by_station_position_and_span_from_the_stations():
    agg = Aggregator()
    for name, x in (("span_7_8", 14.0), ("span_1_8", 2.0), ("span_4_8", 8.0)):
        agg.add_accel(name, 0.0, 0.0)
        agg.add_disp(name, 0.0, x, -1e-3)
    f = agg.frame(Cursor())
    assert [c["id"] for c in f["accel"]] == ["span_1_8", "span_4_8", "span_7_8"]
    assert f["bridge_length_m"] == 16.0
    assert Aggregator(bridge_length_m=25.0).bridge_length() == 25.0


def test_bucket_series_keeps_the_whole_run_up_to_its_history():
    s = BucketSeries(0.01, 10)
    for i in range(200):                       # buckets 0..19, at most 10 (+1/8) kept
        s.add(i * 1e-3, float(i))
    assert 9 <= s.first_k <= 10 and s.last_k == 19
    assert s.export(0, s.first_k - 1) == ([None] * s.first_k, [None] * s.first_k)
    mn, mx = s.export(10, 19)
    assert mn == [100.0 + 10 * j for j in range(10)] and mx == [109.0 + 10 * j for j in range(10)]
    s.add(0.2555, 7.0)                         # a gap: the buckets between stay empty
    assert s.export(20, 25) == ([None] * 5 + [7.0], [None] * 5 + [7.0])
    assert s.value_at(25) == (7.0, 7.0) and s.value_at(22) is None


def test_a_new_browser_gets_a_long_run_over_several_frames_and_nothing_twice_is_lost():
    agg = Aggregator(window_s=1.0, buckets=100)             # 10 ms buckets
    for i in range(100_001):                                 # 100 s at 1 kHz: 10 001 buckets
        agg.add_accel("a", i * 1e-3, math.sin(i * 1e-3))
    cursor, got, frames = Cursor(), {}, 0
    while True:
        ch = agg.frame(cursor)["accel"][0]
        frames += 1
        if "k0" not in ch or (frames > 1 and len(ch["mn"]) == 1 and ch["k0"] == 10_000):
            break
        got.update({ch["k0"] + j: v for j, v in enumerate(ch["mx"])})
    assert frames >= 3 and sorted(got) == list(range(10_001))
    assert got[5000] == pytest.approx(math.sin(50.009), abs=1e-5)


def _train(agg, t_end=1.0, dt=1e-3, speed=20.0, offsets=(0.0, 2.5, 10.0, 12.5), start=-2.0):
    """A train of four wheels at ``speed`` m/s, the leading one at ``start`` m at t = 0."""
    n = int(round(t_end / dt))
    for i in range(n + 1):
        t = i * dt
        agg.add_wheels(t, [f"car1_w{j + 1}" for j in range(len(offsets))],
                       [start + speed * t - o for o in offsets], [80e3 + 1e3 * j for j in range(len(offsets))],
                       [True] * len(offsets))


SCENARIO = {"name": "test_bridge", "length_m": 16.0, "f1_hz": 5.6, "f3_hz": 43.3, "bare_f1_hz": 5.5,
            "limit_mps2": 3.5, "rssi": [{"position_m": 4.0, "length_m": 0.06, "amplitude_m": -0.0015}],
            "speed_mps": 20.0, "stations": {"span_4_8": 8.0}, "track_weight_n": 1.5e5}


def test_markers_train_entry_exit_and_each_wheel_over_the_rssi_and_the_speed():
    agg = Aggregator(window_s=1.0, buckets=100, scenario=SCENARIO)
    agg.add_disp("span_4_8", 0.0, 8.0, 0.0)
    _train(agg)
    f = agg.frame(Cursor())
    assert f["speed_mps"] == pytest.approx(20.0, rel=1e-9)
    assert f["scenario"]["name"] == "test_bridge" and f["scenario"]["applies"] and f["bridge_length_m"] == 16.0
    assert "events" not in agg.frame(Cursor(epoch=0, events_seq=agg.events_seq))   # sent when they change
    events = {(e["kind"], e["wheel"]): e["t"] for e in f["events"]}
    assert events[("entry", 0)] == pytest.approx(0.1, abs=1e-9)              # 2 m at 20 m/s
    for j, off in enumerate((0.0, 2.5, 10.0, 12.5)):
        assert events[("rssi", j)] == pytest.approx((2.0 + 4.0 + off) / 20.0, abs=1e-9)
    assert ("exit", 3) not in events                                          # the last wheel is at 5.5 m
    _train(agg, t_end=2.0)                                       # a second run (time starts again), 2 s long
    f = agg.frame(Cursor())
    assert agg.epoch == 1 and [e["kind"] for e in f["events"]].count("entry") == 1
    assert {(e["kind"], e["wheel"]): e["t"] for e in f["events"]}[("exit", 3)] == pytest.approx(1.525, abs=1e-9)
    assert f["wheels"]["offsets"] == [0.0, 2.5, 10.0, 12.5]
    lead = f["wheels"]["lead"]
    assert lead["k0"] == 0 and lead["mx"][100] == pytest.approx(-2.0 + 20.0 * 1.009, abs=1e-9)   # bucket 1.00-1.01 s


def test_a_station_of_another_bridge_drops_the_scenario_and_its_markers():
    agg = Aggregator(window_s=1.0, buckets=100, scenario=SCENARIO)
    agg.add_disp("span_1_9", 0.0, 2.5, 0.0)                   # not a station of the scenario
    f = agg.frame(Cursor())
    assert not f["scenario"]["applies"] and f["scenario"]["rssi"] == [] and f["bridge_length_m"] == 5.0
    _train(agg)
    events = agg.frame(Cursor())["events"]
    assert [e["kind"] for e in events] == ["entry", "exit"]                    # no RSSI markers; off at x = 5 m
    assert events[1]["t"] == pytest.approx((2.0 + 5.0 + 12.5) / 20.0, abs=1e-9)


def test_interface_force_estimate_and_deflection_histories_in_the_frame():
    agg = Aggregator(window_s=1.0, buckets=100)
    for i in range(200):
        agg.add_interface(i * 1e-3, 1.5e5 + 1e3 * i)
        agg.add_disp("mid", i * 1e-3, 8.0, -1e-5 * i)
    agg.set_estimate({"pass_number": 1, "rssi_present": True, "position_m": 4.02, "position_sigma_m": 0.01})
    f = agg.frame(Cursor())
    assert f["interface"]["max_n"] == 1.5e5 + 199e3 and f["interface"]["series"]["mx"][19] == pytest.approx(349.0)
    assert f["disp"][0]["series"]["mn"][19] == pytest.approx(-1.99)                # mm
    assert f["estimate"]["position_m"] == 4.02
    agg.add_interface(0.0, 1.0)                                                     # a new run drops the estimate
    assert agg.frame(Cursor())["estimate"] is None


def test_fused_estimate_kept_across_runs_and_sent_when_new():
    """The inspection's fused estimate goes to a browser once per message (a new browser gets the
    latest), and a new run keeps it: its passes are earlier runs."""
    agg = Aggregator(window_s=1.0, buckets=100)
    browser = Cursor()
    assert agg.frame(browser)["fused"] is None                   # the first frame says there is none
    assert "fused" not in agg.frame(browser)
    agg.set_fused({"passes_fused": 2, "pass_numbers": [1, 2], "pass_depth_m": [8e-4, None]})
    assert agg.frame(browser)["fused"]["pass_numbers"] == [1, 2]
    assert "fused" not in agg.frame(browser)
    agg.add_interface(1.0, 1.0)
    agg.add_interface(0.0, 1.0)                                  # a new run
    f = agg.frame(browser)
    assert f["full"] and f["fused"]["pass_depth_m"] == [8e-4, None] and f["estimate"] is None
    assert agg.frame(Cursor())["fused"]["passes_fused"] == 2     # a browser that opens the page later


def test_analysis_gives_the_en1990_filtered_peak_spectrum_and_exceedances():
    from ttbi_dashboard.analysis import AnalysisWorker, run_csv
    from ttbi_record.signals import sensor_figures

    agg = Aggregator(window_s=1.0, buckets=100, scenario=SCENARIO)
    t = np.arange(3001) * 1e-3
    a = 0.8 * np.sin(2 * np.pi * 5.6 * t) + 0.2 * np.sin(2 * np.pi * 150.0 * t)
    a[1500] = 4.0                                              # one sample over the limit: raw only
    a[2000:2100] += 3.2 * np.hanning(100)                      # a slow bump over it: raw and filtered
    for ti, ai in zip(t, a):
        agg.add_accel("span_4_8", float(ti), float(ai))
    agg.add_disp("span_4_8", 0.0, 8.0, 0.0)
    worker = AnalysisWorker(agg)
    seen = worker.run_once()
    assert worker.run_once(seen) == seen and worker.runs == 1              # nothing new: not again
    cursor = Cursor()
    an = agg.frame(cursor)["analysis"]
    assert "analysis" not in agg.frame(cursor)                            # sent once
    ref = sensor_figures("span_4_8", t, a, 5.6, 43.3, 3.5)
    ch = an["channels"][0]
    assert ch["filtered_peak"] == ref.filtered_peak and ch["peak"] == 4.0 and ch["passed"] == ref.passed
    assert an["cutoff_hz"] == pytest.approx(43.3) and an["f1_hz"] == 5.6 and "test_bridge" in an["frequency_source"]
    f, psd = np.array(ch["spectrum"]["f"]), np.array(ch["spectrum"]["psd"])
    assert len(f) <= 300 and f[np.argmax(psd)] == pytest.approx(5.6, abs=0.3)
    assert ch["dominant_hz"][0] == pytest.approx(5.6, abs=0.1)
    raw = [e for e in an["exceedances"] if e["kind"] == "raw"]
    assert [round(e["peak_t"], 3) for e in raw] == [1.5, pytest.approx(2.05, abs=0.01)]
    filtered = [e for e in an["exceedances"] if e["kind"] == "EN 1990"]
    assert len(filtered) == (0 if ref.passed else 1)
    csv_text = run_csv(agg.samples_snapshot(), 1.0, 1.002).splitlines()
    assert csv_text[0] == "t_s,span_4_8_acc_mps2" and len(csv_text) == 4
    assert float(csv_text[2].split(",")[1]) == a[1001]
    agg.add_accel("span_4_8", 0.0, 0.1)                        # a new run: the old analysis goes
    assert agg.frame(cursor)["analysis"] is None


# --- the web server without ROS ----------------------------------------------------------------------

def test_web_server_serves_the_page_404s_the_rest_and_sends_frames():
    from ttbi_dashboard.web import DashboardServer
    agg = Aggregator(window_s=1.0, buckets=50)
    for i in range(100):
        agg.add_accel("midspan", i * 1e-3, 0.01 * i)
    server = DashboardServer(agg, host="127.0.0.1", port=0, frame_rate_hz=50)
    server.start()
    try:
        base = f"http://127.0.0.1:{server.port}"
        assert b"Bridge deck monitor" in urllib.request.urlopen(base + "/", timeout=10).read()
        for path in ("/missing", "/web/dashboard.js", "/dashboard.js/", "/status"):
            with pytest.raises(urllib.error.HTTPError) as err:
                urllib.request.urlopen(base + path, timeout=10)
            assert err.value.code == 404

        async def client():
            from tornado.websocket import websocket_connect
            conn = await websocket_connect(f"ws://127.0.0.1:{server.port}/ws")
            hello = json.loads(await conn.read_message())
            frame = json.loads(await conn.read_message())
            await conn.write_message("}{")
            while True:
                m = json.loads(await conn.read_message())
                if m["type"] == "error":
                    break
            conn.close()
            return hello, frame

        result = {}
        th = threading.Thread(target=lambda: result.update(r=asyncio.run(client())))
        th.start()
        th.join(30)
        hello, frame = result["r"]
        assert hello["config"]["buckets"] == 50 and hello["config"]["limit_mps2"] == 3.5
        assert frame["type"] == "frame" and frame["full"] and frame["accel"][0]["peak"] == pytest.approx(0.99)
        assert server.bad_messages == 1
    finally:
        server.stop()


# --- command line, launcher hook, layout -----------------------------------------------------------------

def test_dashboard_command_for_the_twin_launcher():
    cmd = dashboard_command(9001, scenario="/x/s.yaml", foxglove_port=9002, limit_mps2=5.0)
    assert cmd[:3] == [sys.executable, "-m", "ttbi_dashboard.dashboard_node"]
    assert cmd[3:5] == ["--port", "9001"]
    assert cmd[cmd.index("--scenario") + 1] == "/x/s.yaml" and cmd[cmd.index("--foxglove-port") + 1] == "9002"
    assert "--host" not in dashboard_command(9001)
    args = build_parser().parse_args(split_ros_args(cmd[3:] + ["--ros-args", "-p", "x:=1"])[0])
    assert args.port == 9001 and args.limit_mps2 == 5.0 and args.host is None
    assert split_ros_args(["--port", "1", "--ros-args", "-p", "a:=b"]) == (["--port", "1"], ["--ros-args", "-p", "a:=b"])


def test_a_browser_still_receiving_its_last_frame_is_skipped_not_waited_for():
    from concurrent.futures import Future
    from types import SimpleNamespace

    from ttbi_dashboard.web import _Socket

    agg = Aggregator(window_s=1.0, buckets=100)
    sent = []
    server = SimpleNamespace(aggregator=agg, dropped_frames=0, clients=set())
    pending = Future()                                   # the last frame is still being written
    client = SimpleNamespace(server=server, pending=pending, dropped=0, cursor=Cursor(),
                             write_message=lambda text: sent.append(json.loads(text)) or Future())
    for i in range(50):
        agg.add_accel("a", i * 1e-3, 0.1)
    _Socket.send_frame(client)
    _Socket.send_frame(client)
    assert sent == [] and client.dropped == 2 and server.dropped_frames == 2 and client.cursor.frames == 0
    agg.add_accel("a", 0.05, 4.0)
    pending.set_result(None)                             # the browser caught up: it gets all it missed
    _Socket.send_frame(client)
    assert len(sent) == 1 and sent[0]["dropped"] == 2 and sent[0]["full"]
    assert sent[0]["accel"][0]["n"] == 51 and max(v for v in sent[0]["accel"][0]["mx"] if v is not None) == 4.0
