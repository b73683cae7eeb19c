"""DDS stays on this machine: a participant started by the project's scripts (scripts/record.sh,
which sources scripts/env.sh and so gets scripts/fastdds_localhost.xml with LOCALHOST discovery)
binds every receive socket (the domain's RTPS ports) to 127.0.0.1; what is bound elsewhere are
only send sockets on ports the kernel chose (ephemeral). Without the profile Fast DDS binds its
unicast receive ports to 0.0.0.0. The sockets are read from /proc (the process's fds and
/proc/net/udp), and the same recorder still records a publisher's messages over the profile."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path


import pytest

from ros_processes import DomainIds, ros_env, wait_until

pytestmark = [pytest.mark.ros]

REPO = Path(__file__).resolve().parents[1]
_DOMAINS = DomainIds()


def udp_sockets(pid: int) -> list[tuple[str, int]]:
    """(local address, port) of every IPv4 UDP socket the process holds."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if fields[9] in inodes:
            hex_ip, hex_port = fields[1].split(":")
            ip = ".".join(str(int(hex_ip[i:i + 2], 16)) for i in (6, 4, 2, 0))
            out.append((ip, int(hex_port, 16)))
    return out


def test_receive_sockets_bind_to_loopback_and_the_recorder_still_records(procs, tmp_path):
    domain = _DOMAINS.fresh()
    env = ros_env(domain)
    for var in ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE"):
        env.pop(var, None)                               # what the script sets is under test
    bag = tmp_path / "bag"
    recorder = procs.start("recorder", ["bash", str(REPO / "scripts" / "record.sh"), "-o", str(bag)], env)
    wait_until(lambda: "recording to" in procs.log("recorder") or recorder.poll() is not None, 120,
               "the recorder to start")
    assert recorder.poll() is None, procs.log("recorder")
    # record.sh execs python: the script's PID is the recorder's
    environ = dict(e.split("=", 1) for e in Path(f"/proc/{recorder.pid}/environ").read_text().split("\0") if "=" in e)
    profile = str(REPO / "scripts" / "fastdds_localhost.xml")
    assert environ["FASTDDS_DEFAULT_PROFILES_FILE"] == environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == profile
    sockets = wait_until(lambda: udp_sockets(recorder.pid), 60, "the recorder's DDS sockets")
    low, high = map(int, Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split())
    rtps_base = 7400 + 250 * domain                      # the domain's well-known RTPS ports
    rtps = [(ip, port) for ip, port in sockets if rtps_base <= port < rtps_base + 250]
    assert rtps, sockets                                 # it listens on the domain's ports ...
    assert all(ip == "127.0.0.1" for ip, _ in rtps), sockets      # ... on the loopback only
    elsewhere = [(ip, port) for ip, port in sockets if ip != "127.0.0.1"]
    assert all(low <= port <= high for _, port in elsewhere), sockets   # kernel-chosen send ports
    assert len(elsewhere) <= 2, sockets
    # and it records over the profile: a publisher with the same environment (shared memory / loopback)
    source = procs.start("source", [sys.executable, "-m", "ttbi_record.synthetic", "twin", "--samples", "200",
                                    "--wait-subscribers", "1", "--wait-timeout", "120"],
                         {**env, "FASTDDS_DEFAULT_PROFILES_FILE": profile, "FASTRTPS_DEFAULT_PROFILES_FILE": profile})
    assert source.wait(timeout=180) == 0, procs.log("source")
    published = json.loads(procs.log("source").strip().splitlines()[-1])["published"]
    assert procs.stop("recorder", timeout=60) == 0, procs.log("recorder")
    out = subprocess.run([sys.executable, "-m", "ttbi_record.analyse", str(bag)], env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    from ttbi_io.bag_reader import open_bag
    assert open_bag(bag).message_count == published == 7 * 200
