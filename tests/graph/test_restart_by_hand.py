"""A node killed and started again by hand, under a plain launch (no respawn, no checkpoint_dir):
the run goes on within 2 s of the new node being up, for every node.

Before: a restarted motivator's first reward waited for the actor's reward_timeout (10 s; three in a
row with 8 objects / 75 actions), and a restarted simulator counted the run's ids from 0 again. Now
every node's /diagnostics names its process (`instance`): the actor stops waiting for a reward that
went with a dead predictor or motivator as soon as the new one has the scene, and a simulator started
again adopts the run's next id from the actor's first command.

The graph is started from the launch file's command lines (tests/launchshim) as real processes; with
INTUPHYS_REAL_ROS2 set, the same is done under the real `ros2 launch` too. The node started by hand is
what `ros2 run <pkg> <node>` runs: the installed executable with its default parameters.
"""
import os
import pathlib
import signal
import time

import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.node import Node  # noqa: E402

from intuphys_msgs.msg import Transition  # noqa: E402
from intuphys_sim.plumbing.qos import STREAM  # noqa: E402

import launchshim  # noqa: E402
import realtools  # noqa: E402
from rosutil import ROOT, Launched, Proc  # noqa: E402

AGENT_LAUNCH = ROOT / "ros_ws" / "src" / "intuphys_agent" / "launch" / "intuphys.launch.py"
PKG = {"simulator": "intuphys_sim"}
# Each in turn; the recorder's by-hand start records into a folder of its own (the default output).
ORDER = ["motivator", "predictor", "simulator", "actor", "recorder"]
ARGS = ["stop_at_full_coverage:=false", "actions:=75"]  # K = 450: the run lasts through every restart
LIMIT = 2.0  # [s] the longest pause after the new node is up
# What a user passes by hand: the actor as the launch gave it its run (the launch says so when it is killed).
BY_HAND = {"actor": ("-p", "action_set:=75", "-p", "stop_at_full_coverage:=false")}


class Watch:
    """The test's own node: every transition (id, arrival time) and each node's processes on /diagnostics."""

    def __init__(self):
        self.node = Node("restart_watch")
        self.transitions: list[tuple[int, float]] = []
        self.instances: dict[str, dict[str, float]] = {}  # node -> {instance: first seen}
        self.node.create_subscription(Transition, "transition",
                                      lambda m: self.transitions.append((m.interaction_id, time.monotonic())), STREAM)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, STREAM)

    def on_diagnostics(self, msg):
        """A node is up once its /diagnostics come with the scene: it is on the graph and has the
        simulator's state (a learner), or serves one (the simulator); the recorder, which serves no
        scene, with its first. Before that, discovery is not done."""
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if values.get("instance") and values.get("scene", "recorder" in st.name):
                self.instances.setdefault(st.name.rsplit("/", 1)[-1], {}).setdefault(values["instance"],
                                                                                     time.monotonic())

    def spin(self, seconds: float, until=lambda: False):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            rclpy.spin_once(self.node, timeout_sec=0.05)


def children_running(parent: int, executable: str) -> list[int]:
    """The child processes of `parent` that run the installed node executable (as launch starts it):
    only this test's own nodes, whatever else runs on the machine."""
    exe = f"/lib/{PKG.get(executable, 'intuphys_agent')}/{executable}"
    out = []
    for stat in pathlib.Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmd = (stat.parent / "cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue
        if ppid == parent and any(c.decode(errors="replace").endswith(exe) for c in cmd):
            out.append(int(stat.parent.name))
    return out


def restart_each_node_by_hand(tmp_path, watch, pid_of) -> dict:
    """Kill each node with SIGKILL, wait 1 s, start it by hand; the pause after it is up, per node.
    `pid_of(name)`: the pid of that node as the launch started it."""
    pauses, by_hand = {}, []
    try:
        watch.spin(120, until=lambda: len(watch.transitions) >= 40)
        assert len(watch.transitions) >= 40, "the graph did not get going"
        for name in ORDER:
            pid = pid_of(name)
            before = set(watch.instances.get(name, {}))
            os.kill(pid, signal.SIGKILL)
            watch.spin(1.0)
            killed_at = len(watch.transitions)
            by_hand.append(Proc(PKG.get(name, "intuphys_agent"), name, *BY_HAND.get(name, ()), log_dir=tmp_path))
            up = lambda: set(watch.instances.get(name, {})) - before  # noqa: E731
            watch.spin(60, until=lambda: up() and len(watch.transitions) > killed_at)
            assert up(), f"the new {name} never said on /diagnostics that it is up:\n{by_hand[-1].output()[-2000:]}"
            (new,) = up()
            t_up = watch.instances[name][new]
            resumed = next((t for _, t in watch.transitions[killed_at:]), None)
            assert resumed is not None, f"no transition after the new {name} came up"
            pauses[name] = max(0.0, resumed - t_up)
            t0 = watch.transitions[0][1]
            print(f"\n{name}: up at {t_up - t0:.2f} s, transitions around: "
                  + ", ".join(f"{i}@{t - t0:.2f}" for i, t in watch.transitions[killed_at - 2:killed_at + 3]))
            watch.spin(3.0)  # it runs on
        ids = [i for i, _ in watch.transitions]
        assert len(ids) == len(set(ids)), "an interaction id of the run was used twice"
        assert ids == sorted(ids), "the ids went back (the restarted simulator counted from 0 again)"
        return pauses
    finally:
        for p in by_hand:
            p.stop()


def assert_recorded_without_a_gap(tmp_path):
    """The launched recorder (killed last) holds every transition from the run's first to its last,
    across the restarts of the others, and no id twice. One id may be missing, and only the one right
    before the restarted simulator's first: the command in flight when its predecessor was killed, which
    that one may or may not have taken; the run skips it rather than risk using an id twice."""
    import re
    import warnings

    from intuphys_agent.recording import interaction_id, read_messages

    first = sorted((tmp_path / "runs").glob("recording-*"))[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a SIGKILLed recorder's file is truncated: read through
        ids = [interaction_id(m.data) for m in read_messages(first, topics=["/transition"])]
    assert ids and ids == sorted(set(ids)), "an id twice, or out of order, in the recording"
    joined = {int(n) for log in tmp_path.glob("simulator-*.log")
              for n in re.findall(r"joining the run at interaction (\d+)", log.read_text())}
    missing = set(range(min(ids), max(ids) + 1)) - set(ids)
    assert missing <= {n - 1 for n in joined}, f"a gap in the recording: {sorted(missing)} (joined at {joined})"


@pytest.mark.slow
def test_every_node_restarted_by_hand_goes_on_within_2_s(ros, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    graph = Launched(launchshim.evaluate(AGENT_LAUNCH, ARGS), tmp_path, cwd=tmp_path)
    watch = Watch()
    try:
        pauses = restart_each_node_by_hand(tmp_path, watch, lambda name: graph.procs[name][0].pid)
    finally:
        watch.node.destroy_node()
        graph.stop()
    print("\npause after the new node was up [s]: " + ", ".join(f"{n} {s:.2f}" for n, s in pauses.items()))
    assert set(pauses) == set(ORDER)
    assert_recorded_without_a_gap(tmp_path)
    assert max(pauses.values()) < LIMIT, pauses


@pytest.mark.slow
@realtools.needs_real_ros2
@pytest.mark.real_ros2
def test_every_node_restarted_by_hand_under_the_real_ros2_launch(ros, tmp_path):
    launch = realtools.Started(["ros2", "launch", "intuphys_agent", "intuphys.launch.py", *ARGS],
                               tmp_path / "launch.log", cwd=tmp_path)
    watch = Watch()
    try:
        def pid_of(name):
            (pid,) = children_running(launch.popen.pid, name)
            return pid

        pauses = restart_each_node_by_hand(tmp_path, watch, pid_of)
        # The SIGKILLed actor did not end the launch (its nodes went on until the last was killed and
        # started by hand, outside it; then launch, with nothing left, ends by itself).
        assert "the actor was killed (signal 9); the other nodes go on" in launch.output(), launch.output()[-3000:]
    finally:
        watch.node.destroy_node()
        launch.stop()
    print("\nreal ros2 launch: pause after the new node was up [s]: "
          + ", ".join(f"{n} {s:.2f}" for n, s in pauses.items()))
    assert_recorded_without_a_gap(tmp_path)
    assert max(pauses.values()) < LIMIT, pauses
