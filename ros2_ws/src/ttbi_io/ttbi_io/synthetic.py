"""The synthetic source: publishers of known messages on the twin's topics, for the tests and the
benchmarks of the recorder, the player and the dashboard (values are deterministic, so a test can
rebuild every message; the bytes are those ttbi_io.cdr writes and the twin publishes).

    python -m ttbi_io.synthetic twin [--rate HZ] [--samples N] [--stations A B ...]
        [--cars C ...] [--wheels N] [--durability transient_local|volatile] [--depth N]
        [--wait-subscribers N] [--wait-timeout S] [--linger S]
    python -m ttbi_io.synthetic flood --rate MSG_PER_S --count N [--topic T] [--depth N] ...
    python -m ttbi_io.synthetic deck [--channels 8] [--duration 2.0] [--rate 1000]
        [--over 2 --over-peak 4.2] [--output published.npz] [--wait-subscribers 10] [--linger 2]

``twin``: at every sample k (simulation time t = k / rate) the same topics as the twin, in its
order: /clock, per station /ttbi/bridge/accel/<s> (Imu, linear_acceleration.z) and
/ttbi/bridge/displacement/<s> (PointStamped), per car /ttbi/vehicle/<car>/body_accel, and
/ttbi/contact/wheel_rail_force; values are deterministic functions of k (see
:func:`twin_sample`). ``flood``: Imu messages on one topic at a given rate; message k carries k
in header.frame_id and in the stamp (k ms), so a receiver can count what it lost. Both wait until
every publisher has ``--wait-subscribers`` subscriptions (default 1) before publishing, publish in
real time (bursts of messages paced on the wall clock), wait for all messages to be acknowledged
(reliable), linger, and print one JSON line {"published": N, "elapsed_s": ..., "rate": ...}.
(``python -m ttbi_record.synthetic twin|flood`` is the same.)

``deck``: for the dashboard, like the twin on the twin's topic names and types: per station
/ttbi/bridge/accel/<station> (Imu) and /ttbi/bridge/displacement/<station> (PointStamped), /clock,
and /ttbi/contact/wheel_rail_force for a train of three cars (12 wheels) crossing a 16 m bridge.
The stations are ``span_k_<n+1>`` at x = k L/(n+1). Samples are 1 ms apart in simulation time
(stamped 0, 0.001, ...); ``--rate`` is how many samples per wall second (0: as fast as it can).
The accelerations are a deterministic mix of decaying modes (|a| < 2 m/s^2); with ``--over I``
channel I gets an impact-like burst whose largest |a| is exactly ``--over-peak`` (default
4.2 m/s^2, above the EN 1990 A2 limit of 3.5). ``--output`` writes what was published:
``t`` (s), ``acc`` (samples x channels, m/s^2), ``stations``, ``x`` (m) and ``pub_wall``
(time.time() just before each sample's first message), for tests and the latency benchmark.
``--wait-subscribers S`` waits up to S s for a subscriber on every accel topic. Prints
"synthetic_source: published N samples x C channels in T s wall"; exit code 0, 130 if stopped
by SIGINT/SIGTERM before the end.

QoS: the twin's sensor QoS (ttbi_io.constants.sensor_qos), with the depth and durability given.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time

import numpy as np

from . import cdr
from .sample_messages import bridge_sample_messages, clock_message
from .constants import (CLOCK_TOPIC, CLOCK_TYPE, IMU_TYPE, POINT_TYPE, WHEEL_FORCE_TOPIC, WHEEL_FORCES_TYPE,
                        SENSOR_QOS_DEPTH, accel_topic, body_accel_topic, displacement_topic)

DEFAULT_STATIONS = ("midspan", "quarter")
DEFAULT_CARS = ("car1",)
#: The flood mode's namespace and topic (the recorder benchmark records FLOOD_NAMESPACE + "**").
FLOOD_NAMESPACE = "/ttbi/bench/"
FLOOD_TOPIC = FLOOD_NAMESPACE + "imu"


def twin_topics(stations=DEFAULT_STATIONS, cars=DEFAULT_CARS) -> dict[str, str]:
    """topic -> type published by the ``twin`` mode, in publishing order."""
    out = {CLOCK_TOPIC: CLOCK_TYPE}
    for s in stations:
        out[accel_topic(s)] = IMU_TYPE
        out[displacement_topic(s)] = POINT_TYPE
    for c in cars:
        out[body_accel_topic(c)] = IMU_TYPE
    out[WHEEL_FORCE_TOPIC] = WHEEL_FORCES_TYPE
    return out


def station_signal(k: int, rate: float, index: int) -> tuple[float, float]:
    """(acceleration m/s^2, displacement m) of station ``index`` at sample k."""
    t = k / rate
    acc = (0.5 + 0.25 * index) * math.sin(2 * math.pi * (8.0 + 3.0 * index) * t)
    disp = -1e-3 * (1 + index) * math.sin(math.pi * min(t, 1.0)) ** 2
    return acc, disp


def twin_sample(k: int, rate: float = 1000.0, stations=DEFAULT_STATIONS, cars=DEFAULT_CARS,
                wheels: int = 4) -> list[tuple[str, bytes]]:
    """(topic, CDR bytes) of every message of sample k, in publishing order."""
    ns = int(round(k * 1e9 / rate))
    sec, nsec = divmod(ns, 1_000_000_000)
    out = [(CLOCK_TOPIC, cdr.encode_clock(sec, nsec))]
    for i, s in enumerate(stations):
        acc, disp = station_signal(k, rate, i)
        out.append((accel_topic(s), cdr.encode_imu_z(sec, nsec, f"bridge/{s}", acc)))
        out.append((displacement_topic(s), cdr.encode_point_stamped(sec, nsec, "bridge", 4.0 * (i + 1), 0.0, disp)))
    for i, c in enumerate(cars):
        out.append((body_accel_topic(c), cdr.encode_imu_z(sec, nsec, f"{c}/body", 0.01 * (i + 1) * ((k % 50) - 25))))
    ids = [f"car1/wheel{w}" for w in range(wheels)]
    x = [k / rate * 38.9 - 2.5 * w for w in range(wheels)]
    f = [56_000.0 + 100.0 * w + 500.0 * math.sin(0.01 * k + w) for w in range(wheels)]
    out.append((WHEEL_FORCE_TOPIC, cdr.encode_wheel_rail_forces(
        sec, nsec, "track", ids, x, f, [1] * wheels, [[xi] for xi in x], [[fi] for fi in f], [True] * wheels)))
    return out


def flood_message(k: int) -> bytes:
    """Imu number k of the flood: frame_id str(k), stamp k ms, linear_acceleration.z = k * 1e-3."""
    ns = k * 1_000_000
    sec, nsec = divmod(ns, 1_000_000_000)
    return cdr.encode_imu_z(sec, nsec, str(k), k * 1e-3)


def message_classes() -> dict:
    """type name -> rclpy message class of the types the synthetic source publishes."""
    from geometry_msgs.msg import PointStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu
    from ttbi_interfaces.msg import WheelRailForces

    return {IMU_TYPE: Imu, POINT_TYPE: PointStamped, CLOCK_TYPE: Clock, WHEEL_FORCES_TYPE: WheelRailForces}


def create_publishers(node, topics: dict[str, str], qos) -> dict:
    """topic -> publisher for a {topic: type name} map, all with ``qos``."""
    classes = message_classes()
    return {topic: node.create_publisher(classes[type_name], topic, qos) for topic, type_name in topics.items()}


def _run(publishers: dict, messages, count: int, rate: float, args) -> dict:
    """Publish ``count`` groups from ``messages(k)`` at ``rate`` groups per second."""
    from rclpy.duration import Duration

    deadline = time.monotonic() + args.wait_timeout
    while any(p.get_subscription_count() < args.wait_subscribers for p in publishers.values()):
        if time.monotonic() > deadline:
            missing = [t for t, p in publishers.items() if p.get_subscription_count() < args.wait_subscribers]
            print(f"error: no subscriber on {', '.join(missing)} within {args.wait_timeout:g} s", file=sys.stderr)
            return {"published": 0, "error": "no subscriber"}
        time.sleep(0.01)
    time.sleep(args.settle)
    # everything encoded beforehand; published through the rcl publisher handles directly
    # (rclpy's Publisher.publish(bytes) does the same after a type check)
    groups = [[(publishers[topic].handle, data) for topic, data in messages(k)] for k in range(count)]
    published = 0
    burst = max(1, int(args.burst))
    clock = time.perf_counter
    t0 = clock()
    for k, group in enumerate(groups):
        for handle, data in group:
            handle.publish_raw(data)
        published += len(group)
        if (k + 1) % burst == 0:
            ahead = t0 + (k + 1) / rate - clock()
            if ahead > 0:
                time.sleep(ahead)
    elapsed = clock() - t0
    for p in publishers.values():
        p.wait_for_all_acked(Duration(seconds=args.ack_timeout))
    time.sleep(args.linger)
    return {"published": published, "elapsed_s": elapsed, "rate": published / elapsed if elapsed > 0 else 0.0}


def build_parser(prog: str = "python -m ttbi_io.synthetic") -> argparse.ArgumentParser:
    """The options of the ``twin`` and ``flood`` modes."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("mode", choices=("twin", "flood"),
                   help="twin or flood (the deck mode has options of its own: deck --help)")
    p.add_argument("--rate", type=float, default=1000.0, help="samples (twin) or messages (flood) per second")
    p.add_argument("--samples", type=int, default=500, help="twin: number of samples")
    p.add_argument("--count", type=int, default=100_000, help="flood: number of messages")
    p.add_argument("--topic", default=FLOOD_TOPIC, help="flood: topic")
    p.add_argument("--stations", nargs="+", default=list(DEFAULT_STATIONS))
    p.add_argument("--cars", nargs="+", default=list(DEFAULT_CARS))
    p.add_argument("--wheels", type=int, default=4)
    p.add_argument("--durability", choices=("transient_local", "volatile"), default="transient_local")
    p.add_argument("--depth", type=int, default=SENSOR_QOS_DEPTH, help="publisher KEEP_LAST depth")
    p.add_argument("--wait-subscribers", type=int, default=1)
    p.add_argument("--wait-timeout", type=float, default=30.0)
    p.add_argument("--settle", type=float, default=0.2, help="s to wait after the subscribers appeared")
    p.add_argument("--burst", type=int, default=1, help="groups published between two pacing sleeps")
    p.add_argument("--ack-timeout", type=float, default=10.0)
    p.add_argument("--linger", type=float, default=0.5, help="s to stay up after the last message")
    p.add_argument("--node-name", default="ttbi_synthetic")
    return p


def main(argv=None, prog: str = "python -m ttbi_io.synthetic") -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["deck"]:
        return deck_main(argv[1:])
    args = build_parser(prog).parse_args(argv)
    import rclpy

    from .constants import sensor_qos

    qos = sensor_qos(args.depth, args.durability)
    rclpy.init()
    node = rclpy.create_node(args.node_name)
    try:
        if args.mode == "twin":
            pubs = create_publishers(node, twin_topics(args.stations, args.cars), qos)
            result = _run(pubs, lambda k: twin_sample(k, args.rate, args.stations, args.cars, args.wheels),
                          args.samples, args.rate, args)
        else:
            pubs = create_publishers(node, {args.topic: IMU_TYPE}, qos)
            topic = args.topic
            result = _run(pubs, lambda k: ((topic, flood_message(k)),), args.count, args.rate, args)
    except KeyboardInterrupt:
        result = {"published": -1, "error": "interrupted"}
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    print(json.dumps(result), flush=True)
    return 0 if result.get("published", 0) > 0 else 1


# --------------------------------------------------------------------------------------------
# deck: known bridge data for the dashboard
# --------------------------------------------------------------------------------------------

SAMPLE_DT = 1e-3
BRIDGE_L = 16.0


def signals(n_channels: int, n_samples: int, over: int | None, over_peak: float, seed: int = 0):
    """(t, acc[n_samples, n_channels], disp, x) of the synthetic run; exact known peaks."""
    t = np.arange(n_samples) * SAMPLE_DT
    x = np.array([(k + 1) * BRIDGE_L / (n_channels + 1) for k in range(n_channels)])
    rng = np.random.default_rng(seed)
    acc = np.empty((n_samples, n_channels))
    for c in range(n_channels):
        mode = np.sin(math.pi * x[c] / BRIDGE_L)
        f1, f2 = 5.6 + 0.1 * c, 23.0 + 1.3 * c
        acc[:, c] = (0.9 * mode * np.sin(2 * math.pi * f1 * t + 0.3 * c) * (1 - np.exp(-3 * t))
                     + 0.35 * np.sin(2 * math.pi * f2 * t) * np.exp(-0.5 * t)
                     + 0.05 * rng.standard_normal(n_samples))
    if over is not None and n_samples > 10:
        # an impact at 40 % of the run: a decaying 60 Hz burst starting at its largest value
        i0 = int(0.4 * n_samples)
        tau = t[i0:] - t[i0]
        acc[i0:, over] += over_peak * np.exp(-tau / 0.02) * np.cos(2 * math.pi * 60.0 * tau)
        # make the burst's first sample the exact peak (the base signal stays below 2 m/s^2)
        acc[i0, over] = over_peak
        others = np.abs(np.delete(acc[:, over], i0))
        assert others.max() < over_peak, "burst peak not unique"
    disp = -1.5e-3 * np.sin(math.pi * x / BRIDGE_L)[None, :] * np.clip(t[:, None] / 0.5, 0, 1) \
        * (1 + 0.05 * np.sin(2 * math.pi * 5.6 * t[:, None]))
    return t, acc, disp, x


def train_wheels():
    """(wheel ids, offsets behind the front m) of the deck mode's three-car train."""
    ids, offsets = [], []
    for car in range(3):
        for bogie, xb in enumerate((2.5, 17.5)):
            for axle, xa in enumerate((0.0, 2.5)):
                ids.append(f"car{car}/bogie{bogie}/axle{axle}")
                offsets.append(-(car * 24.0 + xb + xa))
    return ids, np.array(offsets)


def deck_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m ttbi_io.synthetic deck",
                                     description="Publish known synthetic bridge data for the dashboard.")
    parser.add_argument("--channels", type=int, default=8, help="accelerometer stations (default 8)")
    parser.add_argument("--duration", type=float, default=2.0, help="simulation seconds to publish (default 2.0)")
    parser.add_argument("--rate", type=float, default=1000.0,
                        help="samples per wall second (default 1000: the sensors' rate in real time; 0: no pacing)")
    parser.add_argument("--wheel-messages", type=int, default=1, help="wheel-rail force messages per sample (default 1)")
    parser.add_argument("--over", type=int, default=None, help="index of the channel that exceeds the limit")
    parser.add_argument("--over-peak", type=float, default=4.2, help="its exact peak |a|, m/s^2 (default 4.2)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--speed", type=float, default=140 / 3.6, help="train speed, m/s (default 140 km/h)")
    parser.add_argument("--output", default=None, help="write what was published to this .npz")
    parser.add_argument("--wait-subscribers", type=float, default=0.0,
                        help="wait up to this many s for a subscriber on every accel topic before publishing")
    parser.add_argument("--linger", type=float, default=1.0, help="s to stay up after the last sample (default 1)")
    return parser


def _wait_then_sleep(publishers, seconds: float, stop) -> None:
    """Wait up to ``seconds`` for a subscriber on every publisher, then let discovery settle."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not stop["flag"]:
        if all(p.get_subscription_count() > 0 for p in publishers):
            break
        time.sleep(0.05)
    time.sleep(0.3)


def _wheel_message(args, tj: float, x_front0: float, wheel_ids, wheel_off) -> bytes:
    sj, nj = divmod(int(round(tj * 1e9)), 1_000_000_000)
    xw = x_front0 + args.speed * tj + wheel_off
    on = (xw > 0) & (xw < BRIDGE_L)
    fw = 80e3 + 6e3 * np.sin(2 * math.pi * 9.0 * tj + wheel_off) + 4e3 * on
    return cdr.encode_wheel_rail_forces(sj, nj, "track", wheel_ids, xw, fw, [1] * len(wheel_ids),
                                        [np.array([v]) for v in xw], [np.array([v]) for v in fw],
                                        [True] * len(wheel_ids))


def _publish_deck(args, pubs: dict, data, pub_wall: np.ndarray, stop) -> int:
    """The deck mode's samples, paced at ``args.rate``; returns how many were published."""
    t, acc, disp, x, stations = data
    wheel_ids, wheel_off = train_wheels()
    x_front0 = -0.45 * args.speed * args.duration + BRIDGE_L / 2      # the train's middle crosses the bridge
    start = time.monotonic()
    published = 0
    for i in range(len(t)):
        if stop["flag"]:
            break
        if args.rate > 0:
            ahead = start + i / args.rate - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)
        ti = float(t[i])
        pub_wall[i] = time.time()
        for topic, message in bridge_sample_messages(ti, stations, x, acc[i], disp[i]):
            pubs[topic].publish(message)
        topic, message = clock_message(ti)
        pubs[topic].publish(message)
        for j in range(args.wheel_messages):
            tj = ti + j * SAMPLE_DT / args.wheel_messages
            pubs[WHEEL_FORCE_TOPIC].publish(_wheel_message(args, tj, x_front0, wheel_ids, wheel_off))
        published = i + 1
    print(f"synthetic_source: published {published} samples x {args.channels} channels in "
          f"{time.monotonic() - start:.2f} s wall", flush=True)
    return published


def deck_topics(stations) -> dict[str, str]:
    """topic -> type of the deck mode, in publishing order."""
    out = {}
    for s in stations:
        out[accel_topic(s)] = IMU_TYPE
    for s in stations:
        out[displacement_topic(s)] = POINT_TYPE
    out[CLOCK_TOPIC] = CLOCK_TYPE
    out[WHEEL_FORCE_TOPIC] = WHEEL_FORCES_TYPE
    return out


def deck_main(argv=None) -> int:
    """The ``deck`` mode: exit code 0 when every sample was published, 130 if stopped."""
    args = deck_parser().parse_args(argv)
    import rclpy

    from .constants import sensor_qos

    n = int(round(args.duration / SAMPLE_DT)) + 1
    t, acc, disp, x = signals(args.channels, n, args.over, args.over_peak, args.seed)
    stations = [f"span_{k + 1}_{args.channels + 1}" for k in range(args.channels)]
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"flag": False}
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda _s, _f: stop.__setitem__("flag", True))
    node = rclpy.create_node("ttbi_synthetic_source")
    pubs = create_publishers(node, deck_topics(stations), sensor_qos())
    pub_wall = np.full(n, np.nan)
    published = 0
    try:
        if args.wait_subscribers > 0:
            _wait_then_sleep([pubs[accel_topic(s)] for s in stations] + [pubs[WHEEL_FORCE_TOPIC]],
                             args.wait_subscribers, stop)
        published = _publish_deck(args, pubs, (t, acc, disp, x, stations), pub_wall, stop)
        if args.output:
            np.savez(args.output, t=t[:published], acc=acc[:published], disp=disp[:published], x=x,
                     stations=np.array(stations), pub_wall=pub_wall[:published])
        linger_end = time.monotonic() + args.linger
        while time.monotonic() < linger_end and not stop["flag"]:
            time.sleep(0.05)
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0 if published == n else 130


if __name__ == "__main__":
    raise SystemExit(main())
