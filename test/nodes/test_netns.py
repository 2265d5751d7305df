"""Across hosts: the planner in one network namespace, observer and recorder in another,
joined by a veth pair, with Fast DDS on UDPv4 only (no shared memory: the data really crosses the link) and
discovery by unicast to the peer's address only (no multicast). Then the same with 10% of the UDP packets on
the link dropped at random by nftables (`numgen random mod 10 0 drop`): every pose still arrives (reliable
QoS) and the beliefs are still the core's batch posterior.

Network safety: all traffic stays inside the two namespaces this test creates (the host's interfaces are
never touched); the namespaces (and with them the veth pair and the nftables rules) are deleted at the end,
also when the test fails. Where namespaces cannot be created (not root, no `ip`), the test is skipped and
says why. nftables is installed from Debian (`apt-get install -y nftables`) when `nft` is missing.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")

from pedirl_ros.bag.cdr import decode_string
from pedirl_ros.bag.reader import BagReader
from pedirl_ros.core.observer import batch_log_posterior
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.showing import log_prior_from
from pedirl_ros.core.world import load_world

pytestmark = pytest.mark.ros

NS = "/nx"
STEP_PERIOD = 0.05
TIMEOUT = 240.0


def _run(*args: str, check: bool = True, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run(list(args), capture_output=True, text=True, timeout=timeout, check=check)


def _ensure_nft() -> str:
    """Path of `nft`, installing Debian's nftables package when it is missing."""
    found = shutil.which("nft")
    if found:
        return found
    if shutil.which("apt-get"):
        env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
        subprocess.run(["apt-get", "install", "-y", "nftables"], capture_output=True, timeout=600, env=env)
    found = shutil.which("nft") or ("/usr/sbin/nft" if Path("/usr/sbin/nft").exists() else None)
    if not found:
        pytest.fail("nftables (nft) is missing and `apt-get install -y nftables` did not install it")
    return found


@dataclass
class Link:
    ns_a: str
    ns_b: str
    dev_a: str
    dev_b: str
    ip_a: str
    ip_b: str


def _namespaces_unavailable() -> str:
    """Why network namespaces cannot be created here ('' when they can): probed once, at collection."""
    if sys.platform != "linux" or shutil.which("ip") is None:
        return "no `ip` command: network namespaces cannot be created here"
    probe = f"pedirlprobe{os.getpid()}"
    made = _run("ip", "netns", "add", probe, check=False)
    if made.returncode != 0:
        return f"cannot create network namespaces here (ip netns add: {made.stderr.strip()})"
    _run("ip", "netns", "del", probe, check=False)
    return ""


NETNS_UNAVAILABLE = _namespaces_unavailable()
if NETNS_UNAVAILABLE:
    print(f"test_netns: skipped: {NETNS_UNAVAILABLE}")
pytestmark = pytest.mark.skipif(bool(NETNS_UNAVAILABLE), reason=NETNS_UNAVAILABLE or "namespaces available")


@pytest.fixture
def link() -> Iterator[Link]:
    tag = f"{os.getpid() % 100000}{random.randint(0, 99):02d}"
    subnet = random.randint(0, 255)
    ln = Link(f"pedirl7a{tag}", f"pedirl7b{tag}", f"pv{tag}a", f"pv{tag}b", f"10.231.{subnet}.1",
              f"10.231.{subnet}.2")
    _run("ip", "netns", "add", ln.ns_a)
    try:
        _run("ip", "netns", "add", ln.ns_b)
        _run("ip", "link", "add", ln.dev_a, "type", "veth", "peer", "name", ln.dev_b)
        _run("ip", "link", "set", ln.dev_a, "netns", ln.ns_a)
        _run("ip", "link", "set", ln.dev_b, "netns", ln.ns_b)
        for ns, dev, ip in ((ln.ns_a, ln.dev_a, ln.ip_a), (ln.ns_b, ln.dev_b, ln.ip_b)):
            _run("ip", "-n", ns, "addr", "add", f"{ip}/30", "dev", dev)
            _run("ip", "-n", ns, "link", "set", "lo", "up")
            _run("ip", "-n", ns, "link", "set", dev, "up")
        yield ln
    finally:
        for ns in (ln.ns_a, ln.ns_b):
            _run("ip", "netns", "del", ns, check=False)
        # A veth end still in the host namespace (set-up failed half-way) goes too.
        _run("ip", "link", "del", ln.dev_a, check=False)
        leftovers = _run("ip", "netns", "list", check=False).stdout
        assert ln.ns_a not in leftovers and ln.ns_b not in leftovers


def fastdds_profile(own_ip: str, peer_ip: str) -> str:
    """UDPv4 only (no shared memory), every locator on the veth address, discovery by unicast to both ends."""
    peers = "".join(f"<locator><udpv4><address>{ip}</address></udpv4></locator>" for ip in (own_ip, peer_ip))
    own = f"<locator><udpv4><address>{own_ip}</address></udpv4></locator>"
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor><transport_id>veth_udp</transport_id><type>UDPv4</type></transport_descriptor>
    </transport_descriptors>
    <participant profile_name="pedirl_veth" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>veth_udp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <defaultUnicastLocatorList>{own}</defaultUnicastLocatorList>
        <builtin>
          <metatrafficUnicastLocatorList>{own}</metatrafficUnicastLocatorList>
          <initialPeersList>{peers}</initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
"""


DRIVER = r'''
"""Runs inside the observer's namespace: asks the planner (across the link) for every hypothesis and
writes what arrived (poses, beliefs, episode ends) as JSON."""
import json, sys, time
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from geometry_msgs.msg import PoseStamped
from pedirl_ros.nodes.qos import LATCHED
from std_msgs.msg import Float64MultiArray, String

ns, out_clean, go_file, out_lossy = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
timeout, hypotheses = float(sys.argv[5]), sys.argv[6].split(",")
out = out_clean
deep = QoSProfile(depth=10000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
rclpy.init()
node = rclpy.create_node("netns_driver")
poses, beliefs, ends, diag = [], [], [], []
node.create_subscription(PoseStamped, ns + "/pose",
                         lambda m: poses.append([m.pose.position.x, m.pose.position.y]), deep)
node.create_subscription(Float64MultiArray, ns + "/belief", lambda m: beliefs.append(list(m.data)), deep)
starts = []
node.create_subscription(String, ns + "/episode",
                         lambda m: (ends if '"end"' in m.data else starts).append(json.loads(m.data)), deep)
node.create_subscription(String, ns + "/status", lambda m: diag.append(json.loads(m.data)), LATCHED)
reward = node.create_publisher(String, ns + "/reward", deep)

def observer_sees_planner():
    return any(d.get("node") == ns + "/observer" and d.get("planner_hypotheses") for d in diag)

def spin_until(cond, seconds, what):
    deadline = time.monotonic() + seconds
    while not cond():
        if time.monotonic() > deadline:
            json.dump({"error": "timed out waiting for " + what, "poses": len(poses), "beliefs": len(beliefs),
                       "ends": [e.get("n_steps") for e in ends]}, open(out, "w"))
            sys.exit(1)
        rclpy.spin_once(node, timeout_sec=0.05)

t0 = time.monotonic()
spin_until(lambda: reward.get_subscription_count() >= 2 and node.count_subscribers(ns + "/pose") >= 2
           and node.count_publishers(ns + "/pose") >= 1 and observer_sees_planner(), timeout, "discovery")
discovery_s = time.monotonic() - t0
# A warm-up episode (not checked): the observer's pose reader has certainly matched the planner once an
# episode has gone through end to end.
# Under loss our readers may match after the first warm-up went by: ask again every 10 s.
deadline = time.monotonic() + timeout
while not ends:
    reward.publish(String(data=hypotheses[0]))
    spin_until(lambda t=time.monotonic() + 10.0: ends or time.monotonic() > t, timeout, "the warm-up episode")
    if time.monotonic() > deadline:
        spin_until(lambda: False, 0, "the warm-up episode")
margin = time.monotonic() + 2.0
spin_until(lambda: time.monotonic() > margin and len(ends) >= len(starts), timeout, "the warm-ups to end")
import os

def phase(result_path):
    """Every hypothesis once; what arrived goes to result_path."""
    global out
    out = result_path
    n0, b0, ends[:], starts[:] = len(poses), len(beliefs), [], []
    for h in hypotheses:
        reward.publish(String(data=h))
    steps = lambda: sum(e["n_steps"] for e in ends)
    spin_until(lambda: len(ends) >= len(hypotheses) and len(beliefs) - b0 >= steps()
               and len(poses) - n0 >= steps() + len(ends), timeout, "the episodes")
    settle = time.monotonic() + 1.0
    spin_until(lambda: time.monotonic() > settle, 5, "settling")
    json.dump({"poses": poses[n0:], "beliefs": beliefs[b0:], "ends": list(ends), "discovery_s": discovery_s,
               "warmup_poses": n0}, open(result_path + ".tmp", "w"))
    os.replace(result_path + ".tmp", result_path)

phase(out_clean)
# The test now turns packet loss on for the link; the same, already matched, participant goes on, so what
# is measured is delivery under loss (discovery under loss is up to the middleware's timing).
spin_until(lambda: os.path.exists(go_file), timeout, "the test to turn the loss on")
phase(out_lossy)
node.destroy_node()
rclpy.shutdown()
'''


def _popen(ns: str, env: dict[str, str], args: list[str], log: Path) -> subprocess.Popen:
    with log.open("wb") as err:
        return subprocess.Popen(["ip", "netns", "exec", ns, *args], env=env, stdout=subprocess.DEVNULL,
                                stderr=err, start_new_session=True)


def _stop(proc: subprocess.Popen, sig: int = signal.SIGINT) -> int:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
    return proc.returncode


def _check_episodes(result: dict, hypotheses: list[str]) -> int:
    """Every pose arrived, and every belief is the batch posterior of its episode's poses; returns #poses."""
    assert "error" not in result, result
    world = load_world("exp2")
    log_pi = doing_log_policy(value_iteration(world), 2.0)
    log_prior = log_prior_from(None, world.n_hypotheses)
    ends = result["ends"]
    assert len(ends) == len(hypotheses)
    n_steps = [e["n_steps"] for e in ends]
    assert len(result["poses"]) == sum(n + 1 for n in n_steps)  # every pose arrived, none twice
    assert len(result["beliefs"]) == sum(n_steps)
    offset_pose = offset_belief = 0
    for n in n_steps:
        cells = [(math.floor(x), math.floor(y)) for x, y in result["poses"][offset_pose: offset_pose + n + 1]]
        assert cells[0] == world.cell(world.start)
        states = np.array([world.state(c) for c in cells])
        actions = np.array([world.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)])
        for t in range(1, n + 1):
            expected = np.exp(batch_log_posterior(log_pi, states[:t], actions[:t], log_prior))
            np.testing.assert_allclose(result["beliefs"][offset_belief + t - 1], expected, rtol=0, atol=1e-9)
        offset_pose += n + 1
        offset_belief += n
    return offset_pose


def _nft_counters(ns: str) -> dict[str, int]:
    text = _run("ip", "netns", "exec", ns, "nft", "list", "table", "inet", "pedirl").stdout
    counters = {}
    for line in text.splitlines():
        if "counter packets" in line and "comment" in line:
            name = line.split('comment "')[1].split('"')[0]
            counters[name] = int(line.split("counter packets ")[1].split()[0])
    return counters


def test_planner_and_observer_in_two_namespaces_with_and_without_loss(link: Link, tmp_path: Path) -> None:
    _ensure_nft()
    domain = random.randint(1, 100)
    profiles = {}
    for ns, own, peer in ((link.ns_a, link.ip_a, link.ip_b), (link.ns_b, link.ip_b, link.ip_a)):
        profiles[ns] = tmp_path / f"{ns}.xml"
        profiles[ns].write_text(fastdds_profile(own, peer))
    log_dir = tmp_path / "ros_log"
    log_dir.mkdir()

    def env_for(ns: str) -> dict[str, str]:
        env = dict(os.environ)
        env.pop("ROS_STATIC_PEERS", None)
        env.update({
            "ROS_DOMAIN_ID": str(domain), "ROS_LOG_DIR": str(log_dir), "PYTHONUNBUFFERED": "1",
            "AMENT_PREFIX_PATH": os.environ.get("AMENT_PREFIX_PATH") or sys.prefix,
            # Inside the namespace SUBNET is the link itself; the profile turns multicast off and names the peer.
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
            "FASTDDS_DEFAULT_PROFILES_FILE": str(profiles[ns]), "FASTRTPS_DEFAULT_PROFILES_FILE": str(profiles[ns]),
        })
        return env

    # Counters on the link in B: every UDP packet in and out over the veth, and the drops (rule added later).
    rules = f"""table inet pedirl {{
  chain input {{
    type filter hook input priority 0; policy accept;
    iifname "{link.dev_b}" meta l4proto udp counter comment "udp_in"
  }}
  chain output {{
    type filter hook output priority 0; policy accept;
    oifname "{link.dev_b}" meta l4proto udp counter comment "udp_out"
  }}
}}
"""
    subprocess.run(["ip", "netns", "exec", link.ns_b, "nft", "-f", "-"], input=rules, text=True, check=True,
                   capture_output=True, timeout=60)
    bin_dir = Path(sys.executable).parent
    ros = ["--ros-args", "-r", f"__ns:={NS}"]
    out = tmp_path / "netns.mcap"
    procs = {}
    try:
        procs["planner"] = _popen(link.ns_a, env_for(link.ns_a), [str(bin_dir / "pedirl-planner"), *ros, "-p",
                                  f"step_period:={STEP_PERIOD}", "-p", "selection:=best"], tmp_path / "planner.err")
        procs["observer"] = _popen(link.ns_b, env_for(link.ns_b), [str(bin_dir / "pedirl-observer"), *ros],
                                   tmp_path / "observer.err")
        procs["recorder"] = _popen(link.ns_b, env_for(link.ns_b), [str(bin_dir / "pedirl-recorder"), *ros, "-p",
                                   f"output:={out}"], tmp_path / "recorder.err")
        world = load_world("exp2")
        hypotheses = list(world.hypotheses)
        driver = tmp_path / "driver.py"
        driver.write_text(DRIVER)

        clean_path, lossy_path, go_path = tmp_path / "clean.json", tmp_path / "lossy.json", tmp_path / "go"
        procs["driver"] = _popen(link.ns_b, env_for(link.ns_b), [sys.executable, str(driver), NS, str(clean_path),
                                 str(go_path), str(lossy_path), str(TIMEOUT), ",".join(hypotheses)],
                                 tmp_path / "driver.err")

        def wait_for(path: Path) -> dict:
            deadline = time.monotonic() + 3 * TIMEOUT + 60
            while not path.exists():
                for name, p in procs.items():
                    if p.poll() is not None:
                        detail = (tmp_path / (name + ".err")).read_text()[-2000:]
                        assert path.exists(), f"{name} exited ({p.returncode}) before {path.name}: {detail}"
                assert time.monotonic() < deadline, f"timed out waiting for {path.name}"
                time.sleep(0.2)
            return json.loads(path.read_text())

        clean = wait_for(clean_path)
        n_clean = _check_episodes(clean, hypotheses)
        before = _nft_counters(link.ns_b)
        assert before["udp_in"] >= n_clean  # the poses came over the veth (no shared memory)
        # 10% of the UDP packets on the link, both directions, dropped at random.
        for chain, match in (("input", f'iifname "{link.dev_b}"'), ("output", f'oifname "{link.dev_b}"')):
            _run("ip", "netns", "exec", link.ns_b, "nft", "add", "rule", "inet", "pedirl", chain, *match.split(),
                 "meta", "l4proto", "udp", "numgen", "random", "mod", "10", "0", "counter", "drop", "comment",
                 f'"drop_{chain}"')
        go_path.touch()
        lossy = wait_for(lossy_path)
        n_lossy = _check_episodes(lossy, hypotheses)
        after = _nft_counters(link.ns_b)
        dropped = after["drop_input"] + after["drop_output"]
        # The counting rules come first: they see every packet on the link, dropped ones included.
        total = after["udp_in"] + after["udp_out"] - before["udp_in"] - before["udp_out"]
        print(f"netns: clean {n_clean} poses, discovery {clean['discovery_s']:.1f} s; with 10% loss {n_lossy} "
              f"poses all delivered, {dropped} of {total} UDP packets on the link dropped "
              f"({100 * dropped / max(1, total):.1f}%)")
        assert dropped > 0
        # The recorder is a second reader of the same lossy link: let the last repairs reach it (Fast DDS
        # heartbeats every 3 s) before it is stopped.
        time.sleep(10.0)
        assert _stop(procs["recorder"]) == 0
        reader = BagReader(out)
        assert reader.complete
        recorded = sum(1 for _ in reader.messages([f"{NS}/pose"]))
        # The recorder, next to the observer, got every pose of every episode (warm-ups included).
        recorded_ends = [e for e in (json.loads(decode_string(m.data)) for m in reader.messages([f"{NS}/episode"]))
                         if e.get("event") == "end"]
        assert len(recorded_ends) >= 2 * len(hypotheses) + 1  # the two phases and at least one warm-up
        assert recorded == sum(e["n_steps"] + 1 for e in recorded_ends)
    finally:
        for proc in procs.values():
            _stop(proc)
            if proc.poll() is None:
                proc.kill()
