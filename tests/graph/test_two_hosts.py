"""The graph split over two hosts: `experiment --role learner` on host A, `experiment --role simulators
--envs 2` on host B, found through a Fast DDS Discovery Server on A, over a real network link.

The two hosts are two network namespaces of this machine joined by a veth pair (as root; skipped with
the reason where namespaces cannot be made). They have no other interface than that link and their
loopback and no route anywhere else, so nothing leaves this machine. Fast DDS is limited to UDPv4
(FASTDDS_BUILTIN_TRANSPORTS): processes of two namespaces still share /dev/shm, and its shared-memory
transport would otherwise carry the data past the link. The namespaces are removed on every exit path.

The run reaches full coverage, the recording on A holds both environments' transitions, and the link
carried the traffic (its packet counters). With INTUPHYS_REAL_ROS2 set, the same runs with
`ros2 launch ... role:=learner` on A and `role:=simulators envs:=2` on B.
"""
import json
import os
import shutil
import subprocess
import sys
import time

import pytest

import realtools
from rosutil import ROOT, executable

pytestmark = pytest.mark.slow
NET = f"10.{200 + os.getpid() % 50}.{os.getpid() % 250}"  # a /24 of this test process's own
A_ADDR, B_ADDR = f"{NET}.1", f"{NET}.2"
PORT = 11811


def ip(*args, check=True):
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


@pytest.fixture
def hosts():
    """Two namespaces (A, B) joined by a veth pair; removed whatever happens."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("two hosts need network namespaces: run as root with iproute2 (`ip`)")
    tag = os.getpid()
    a, b = f"intuphysA{tag}", f"intuphysB{tag}"
    made = []
    try:
        for ns in (a, b):
            r = ip("netns", "add", ns, check=False)
            if r.returncode:
                pytest.skip(f"cannot make a network namespace here: {r.stderr.strip()}")
            made.append(ns)
        va, vb = f"vA{tag % 100000}", f"vB{tag % 100000}"
        ip("link", "add", va, "type", "veth", "peer", "name", vb)
        ip("link", "set", va, "netns", a)
        ip("link", "set", vb, "netns", b)
        for ns, dev, addr in ((a, va, A_ADDR), (b, vb, B_ADDR)):
            ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "link", "set", dev, "up")
        yield {"A": (a, va), "B": (b, vb)}
    finally:
        for ns in made:
            ip("netns", "del", ns, check=False)  # takes its end of the veth pair with it


def interfaces(ns) -> set:
    return {line.split(":")[1].strip().split("@")[0] for line in ip("-n", ns, "-o", "link", "show").stdout.splitlines()}


def packets(ns, dev) -> int:
    """Packets the namespace's end of the link sent and received."""
    stats = json.loads(ip("-n", ns, "-j", "-s", "link", "show", dev).stdout)[0]["stats64"]
    return stats["rx"]["packets"] + stats["tx"]["packets"]


def env(extra=None):
    e = {**os.environ, "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
         "ROS_DISCOVERY_SERVER": f"{A_ADDR}:{PORT}", "PYTHONUNBUFFERED": "1"}
    e.update(extra or {})
    return e


def in_ns(ns, cmd, log, cwd, environ):
    return subprocess.Popen(["ip", "netns", "exec", ns, *map(str, cmd)], env=environ, cwd=cwd,
                            stdout=open(log, "wb"), stderr=subprocess.STDOUT, start_new_session=True)


def stop(p, timeout=30):
    if p.poll() is None:
        os.killpg(p.pid, 2)
        try:
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, 9)
            p.wait(5)
    return p.returncode


def check_the_run(hosts, recording, before_a):
    from intuphys_agent.recording import topic_counts

    a, va = hosts["A"]
    b, vb = hosts["B"]
    counts = topic_counts(recording)
    for k in (0, 1):
        assert counts.get(f"/env{k}/transition", 0) > 20, counts
    crossed = packets(a, va) - before_a
    assert crossed > 500, f"only {crossed} packets on the link"
    # The link and loopback are all each host has: nothing else could have carried a packet.
    assert interfaces(a) == {"lo", va} and interfaces(b) == {"lo", vb}
    return crossed


def test_learner_on_one_host_and_two_simulators_on_the_other_reach_full_coverage(hosts, tmp_path):
    a, va = hosts["A"]
    b, _ = hosts["B"]
    exp = executable("intuphys_agent", "experiment")
    before = packets(a, va)
    server = in_ns(a, [sys.executable, ROOT / "scripts" / "discovery_server.py", "-i", "0", "-l", A_ADDR, "-p", PORT],
                   tmp_path / "server.log", tmp_path, env())
    procs = [server]
    try:
        # The simulators first: they wait for the learner, as long as it takes.
        sims = in_ns(b, [exp, "--role", "simulators", "--envs", "2", "--runs-dir", tmp_path / "B", "--quiet"],
                     tmp_path / "B.log", tmp_path, env())
        procs.append(sims)
        time.sleep(5)
        learner = in_ns(a, [exp, "--role", "learner", "--envs", "2", "--runs-dir", tmp_path / "A", "--quiet"],
                        tmp_path / "A.log", tmp_path, env())
        procs.append(learner)
        learner.wait(300)
        sims.wait(60)
    finally:
        for p in reversed(procs):
            stop(p)
    out_a, out_b = (tmp_path / "A.log").read_text(), (tmp_path / "B.log").read_text()
    assert learner.returncode == 0 and "full coverage" in out_a, out_a[-3000:]
    assert sims.returncode == 0 and "full coverage" in out_b, out_b[-3000:]
    assert "role simulators: waiting for the learner" in out_b
    (run_a,) = (tmp_path / "A").iterdir()
    (run_b,) = (tmp_path / "B").iterdir()
    summary = json.loads((run_a / "summary.json").read_text())
    assert summary["role"] == "learner" and summary["full_coverage_at"] and summary["recording"]["confirmed"]
    assert not (run_b / "recording").exists()
    assert json.loads((run_b / "summary.json").read_text())["role"] == "simulators"
    # Each host started its part of the graph, and only that.
    assert {f.stem for f in (run_a / "logs").iterdir()} == {"predictor", "motivator", "actor", "recorder"}
    assert {f.stem for f in (run_b / "logs").iterdir()} == {"env0_simulator", "env1_simulator"}
    crossed = check_the_run(hosts, run_a / "recording", before)
    print(f"\ntwo hosts: full coverage at {summary['full_coverage_at']}, {crossed} packets over the link")


@realtools.needs_real_ros2
@pytest.mark.real_ros2
def test_the_same_with_the_real_ros2_launch(hosts, tmp_path):
    a, va = hosts["A"]
    b, _ = hosts["B"]
    before = packets(a, va)
    real = realtools.env()
    extra = {k: env()[k] for k in ("FASTDDS_BUILTIN_TRANSPORTS", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                                   "ROS_DISCOVERY_SERVER")}
    server = in_ns(a, [sys.executable, ROOT / "scripts" / "discovery_server.py", "-i", "0", "-l", A_ADDR, "-p", PORT],
                   tmp_path / "server.log", tmp_path, env())
    procs = [server]
    try:
        learner = in_ns(a, ["ros2", "launch", "intuphys_agent", "intuphys.launch.py", "role:=learner", "envs:=2"],
                        tmp_path / "A.log", tmp_path, {**real, **extra})
        procs.append(learner)
        time.sleep(5)
        sims = in_ns(b, ["ros2", "launch", "intuphys_agent", "intuphys.launch.py", "role:=simulators", "envs:=2"],
                     tmp_path / "B.log", tmp_path, {**real, **extra})
        procs.append(sims)
        learner.wait(300)
    finally:
        for p in reversed(procs):
            stop(p)
    out_a = (tmp_path / "A.log").read_text()
    assert learner.returncode == 0 and "done: full coverage" in out_a, out_a[-3000:]
    assert sims.returncode == 0, (tmp_path / "B.log").read_text()[-3000:]
    (recording,) = (tmp_path / "runs").glob("recording-*")
    crossed = check_the_run(hosts, recording, before)
    print(f"\ntwo hosts, real ros2 launch: {crossed} packets over the link")
