"""The simulator node across two processes: lockstep, QoS, bad commands, services."""
import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from intuphys_msgs.msg import ForceCommand, SceneState, Transition  # noqa: E402
from intuphys_sim.plumbing.conversions import arrays  # noqa: E402
from intuphys_sim.plumbing.ids import IdFile  # noqa: E402
from intuphys_sim.scenes import load_scene  # noqa: E402
from intuphys_sim.world import World, WorldConfig  # noqa: E402

from rosutil import Proc, spin_until  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Client:
    """A test client node in this (pytest) process driving the simulator in another."""

    def __init__(self, ns=""):
        self.node = Node("test_client", namespace=ns)
        self.states, self.transitions, self.markers, self.clock = [], [], [], []
        self.node.create_subscription(SceneState, "scene_state", self.states.append, LATCHED)
        self.node.create_subscription(Transition, "transition", self.transitions.append, 100)
        self.node.create_subscription(MarkerArray, "markers", self.markers.append, LATCHED)
        self.node.create_subscription(Clock, "/clock", self.clock.append, 10)
        self.pub = self.node.create_publisher(ForceCommand, "force_command", 10)
        self.reset = self.node.create_client(Trigger, "reset")

    def wait_ready(self):
        spin_until(self.node, lambda: self.states and self.pub.get_subscription_count() > 0, 20, "the simulator")

    def send(self, interaction_id, focus, force, relation=None, action=0, header=None):
        relation = (1 if focus == 0 else 0) if relation is None else relation  # any object but the focus
        cmd = ForceCommand(interaction_id=interaction_id, focus=focus, relation=relation, action=action)
        if header is not None:
            cmd.header = header
        cmd.force.x, cmd.force.y, cmd.force.z = (float(f) for f in force)
        self.pub.publish(cmd)

    def close(self):
        self.node.destroy_node()


@pytest.fixture
def sim(ros, tmp_path):
    procs = []

    def start(*ros_args):
        p = Proc("intuphys_sim", "simulator", *ros_args, log_dir=tmp_path)
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.stop()


def test_lockstep_transitions_match_the_world(sim):
    proc = sim("-p", "scene:=three_objects")
    c = Client()
    c.wait_ready()
    assert c.states[-1].interaction_id == 0 and c.states[-1].scene == "three_objects"
    local = World(load_scene("three_objects"))
    pushes = [(k % 3, [400.0 * math.cos(k), 400.0 * math.sin(k), 300.0 * (k % 2)]) for k in range(12)]
    for k, (focus, force) in enumerate(pushes):
        c.send(k, focus, force, relation=(focus + 1) % 3, action=k)
        spin_until(c.node, lambda: len(c.transitions) > k and c.states[-1].interaction_id == k + 1, 10,
                   f"interaction {k}")
        t = c.transitions[k]
        assert t.interaction_id == k and t.command.focus == focus and t.command.action == k
        assert t.command.relation == (focus + 1) % 3 and t.reset  # stationary: reset every time
        expected = local.push(focus, force)
        after = arrays(t.after)
        # Bit-identical to the same world in this process: same scene, same commands.
        assert np.array_equal(after["position"], expected.after_position)
        assert np.array_equal(after["velocity"], expected.after_velocity)
        assert np.array_equal(arrays(t.before)["position"], local.initial_position)
    assert c.states[-1].episode == 12
    assert c.clock and c.clock[-1].clock.nanosec > 0 or c.clock[-1].clock.sec > 0
    assert len(c.markers[-1].markers) == 3
    m = c.markers[-1].markers[0]
    assert m.scale.x == pytest.approx(2 * 0.075) and m.color.r == 1.0
    assert proc.alive()
    local.close()
    c.close()


BAD = [
    ("wrong id", dict(interaction_id=5, focus=0, relation=1, force=[10, 0, 0]), "ahead of the expected 1"),
    ("stale id", dict(interaction_id=0, focus=0, relation=1, force=[10, 0, 0]), "older than the expected 1"),
    ("unknown focus", dict(interaction_id=1, focus=7, relation=1, force=[10, 0, 0]), "not an object index"),
    ("bad relation", dict(interaction_id=1, focus=1, relation=1, force=[10, 0, 0]), "other than focus"),
    ("non-finite", dict(interaction_id=1, focus=0, relation=1, force=[float("nan"), 0, 0]), "is not finite"),
    ("too large", dict(interaction_id=1, focus=0, relation=1, force=[0, 0, 400.5]), "exceeds max_force"),
]


def test_bad_commands_are_rejected_counted_and_change_nothing(sim):
    proc = sim("-p", "scene:=three_objects", "-p", "max_force:=400.0")
    c = Client()
    c.wait_ready()
    c.send(0, 1, [400.0, 0.0, 0.0])  # taken: from now on only interaction 1 is
    spin_until(c.node, lambda: c.states[-1].interaction_id == 1, 10, "interaction 0")
    first = c.states[-1]
    for count, (_, kwargs, why) in enumerate(BAD, start=1):
        c.send(**kwargs)
        spin_until(c.node, lambda: c.states[-1].rejected_commands == count, 10, f"rejection {count}")
        s = c.states[-1]
        assert s.interaction_id == 1 and s.episode == first.episode
        assert np.array_equal(arrays(s.objects)["position"], arrays(first.objects)["position"])
        spin_until(c.node, lambda: why in proc.output(), 5, f"log line saying {why!r}")
    assert len(c.transitions) == 1
    assert proc.alive()
    # ... and it still takes a valid command.
    c.send(1, 0, [400.0, 0.0, 0.0])
    spin_until(c.node, lambda: len(c.transitions) == 2, 10, "a transition after the rejections")
    assert c.transitions[1].interaction_id == 1
    # One line per reason (each is new here); the flood case is in tests/graph/test_fuzz.py.
    assert proc.output().count("rejected force_command message #") == len(BAD)
    c.close()


def test_a_simulator_that_has_taken_no_command_joins_the_run_at_the_actors_id(sim):
    """Started again by hand (no id_file) it would count from 0: until its first command it takes one whose
    id is ahead, if the command is otherwise valid, and goes on from there; never once it has taken one."""
    proc = sim("-p", "scene:=three_objects")
    c = Client()
    c.wait_ready()
    mine = c.states[-1].header  # a command answers the state it was made for (its stamp and frame)
    c.send(7, 5, [10.0, 0.0, 0.0], relation=1, header=mine)  # ahead, but no object 5: refused, adopts nothing
    spin_until(c.node, lambda: c.states[-1].rejected_commands == 1, 10, "the refusal")
    c.send(100, 0, [400.0, 0.0, 0.0])  # ahead and valid, but made for another state (a predecessor's)
    spin_until(c.node, lambda: c.states[-1].rejected_commands == 2, 10, "the refusal of another state's command")
    c.send(212, 0, [400.0, 0.0, 0.0], header=mine)
    spin_until(c.node, lambda: c.transitions, 10, "the adopted interaction")
    assert c.transitions[0].interaction_id == 212
    spin_until(c.node, lambda: c.states[-1].interaction_id == 213, 10, "the next state")
    assert "joining the run at interaction 212" in proc.output()
    c.send(500, 0, [400.0, 0.0, 0.0], header=c.states[-1].header)  # ahead again, after a command was taken
    spin_until(c.node, lambda: c.states[-1].rejected_commands == 3, 10, "the refusal of an ahead id")
    assert c.states[-1].interaction_id == 213 and len(c.transitions) == 1
    c.close()


def test_late_subscriber_gets_the_state_the_simulator_waits_on(sim):
    sim()
    early = Client()
    early.wait_ready()
    early.send(0, 0, [400.0, 0.0, 0.0])
    spin_until(early.node, lambda: early.states[-1].interaction_id == 1, 10, "interaction 0")
    late = Client()  # joins after the state was published: transient local delivers it
    spin_until(late.node, lambda: late.states and late.markers, 10, "the latched state")
    assert late.states[-1].interaction_id == 1
    early.close()
    late.close()


def test_reset_service_and_non_stationary_mode(sim):
    sim("-p", "mode:=non_stationary", "-p", "scene:=three_objects")
    c = Client()
    c.wait_ready()
    c.send(0, 1, [400.0, 0.0, 0.0])
    spin_until(c.node, lambda: c.transitions and c.states[-1].interaction_id == 1, 10, "interaction 0")
    assert not c.transitions[0].reset and c.states[-1].episode == 0
    moved = arrays(c.states[-1].objects)["position"]
    assert not np.allclose(moved, arrays(c.transitions[0].before)["position"])
    spin_until(c.node, lambda: c.reset.service_is_ready(), 10, "the reset service")
    future = c.reset.call_async(Trigger.Request())
    spin_until(c.node, future.done, 10, "the reset response")
    assert future.result().success
    spin_until(c.node, lambda: c.states[-1].episode == 1, 10, "the state after reset")
    assert np.array_equal(arrays(c.states[-1].objects)["position"], arrays(c.transitions[0].before)["position"])
    # The reset invalidates a command in flight: one made for interaction 1 (the state before the
    # reset) is refused as stale, not applied to the reset state.
    assert c.states[-1].interaction_id == 2
    c.send(1, 1, [400.0, 0.0, 0.0])
    spin_until(c.node, lambda: c.states[-1].rejected_commands == 1, 10, "the stale command refused")
    assert len(c.transitions) == 1 and c.states[-1].episode == 1
    c.send(2, 1, [400.0, 0.0, 0.0], relation=0)
    spin_until(c.node, lambda: len(c.transitions) == 2, 10, "the command for the reset state")
    assert c.transitions[1].interaction_id == 2
    c.close()


def test_reset_jitter_gives_each_episode_the_worlds_layout_of_its_seed(sim):
    """`-p reset_jitter:=0.03 -p reset_seed:=5` (YAML: a float and an int): every reset rests at the
    layout World draws for (5, episode), the scene's own layout stays the initial_position field."""
    sim("-p", "reset_jitter:=0.03", "-p", "reset_seed:=5")
    c = Client()
    c.wait_ready()
    ref = World(load_scene("three_objects"))
    jittered = World(load_scene("three_objects"), WorldConfig(reset_jitter=0.03, reset_seed=5))
    first = arrays(c.states[-1].objects)
    assert np.array_equal(first["position"], ref.initial_position)
    for k in range(3):
        c.send(k, k, [0.0, 0.0, 400.0])
        spin_until(c.node, lambda: c.states[-1].interaction_id == k + 1, 10, f"interaction {k}")
        got = arrays(c.states[-1].objects)
        assert c.states[-1].episode == k + 1
        assert np.array_equal(got["position"], jittered.reset_layout(k + 1))
        assert np.array_equal(got["initial_position"], ref.initial_position)
        assert not np.allclose(got["position"], ref.initial_position)
    ref.close()
    jittered.close()
    c.close()


def test_namespace_runs_side_by_side(sim):
    sim("-r", "__ns:=/env0", "-p", "scene:=three_objects")
    sim("-r", "__ns:=/env1", "-p", "scene:=six_objects")
    a, b = Client("/env0"), Client("/env1")
    a.wait_ready()
    b.wait_ready()
    assert len(a.states[-1].objects) == 3 and len(b.states[-1].objects) == 6
    a.close()
    b.close()


@pytest.mark.parametrize("args, why", [
    (("-p", "scene:=seven_objects"), "known scenes: eight_objects, six_objects, three_objects"),
    (("-p", "mode:=bandit"), "mode must be one of"),
    (("-p", "max_force:=-3.0"), "max_force must be a finite number > 0"),
    (("-p", "max_force:=loud"), "'loud' (str) is not a number"),
    (("-p", "publish_markers:=1"), "is not a bool"),
    (("-p", "reset_jitter:=0.6"), "reset_jitter must be a finite number in [0, 0.5]"),
    (("-p", "reset_seed:=-2"), "reset_seed must be an integer >= 0"),
    (("-p", "first_episode:=-1"), "first_episode must be an integer >= 0"),
    (("-p", "first_episode:=1.5"), "first_episode: 1.5 (float) is not an integer"),
])
def test_bad_parameters_fail_at_start_with_the_reason(sim, args, why):
    proc = sim(*args)
    proc.popen.wait(20)
    assert proc.popen.returncode == 2
    assert why in proc.output()


def test_a_flood_of_bad_commands_is_counted_cheaply_and_does_not_starve_a_valid_one(sim):
    """4,000 bad commands in well under a second, a valid one in the middle of them. How fast the
    simulator drains them is DDS's delivery on a shared 2-core machine (seen from about 400 to 5000 per
    second), so the waits are generous; what must hold is that the valid one gets through and that each
    refusal costs O(1) (bounded log lines and state republications)."""
    import time

    from rclpy.qos import QoSProfile, ReliabilityPolicy

    proc = sim("-p", "scene:=three_objects")
    c = Client()
    flood = c.node.create_publisher(ForceCommand, "force_command",
                                    QoSProfile(depth=10_000, reliability=ReliabilityPolicy.RELIABLE))
    c.wait_ready()
    spin_until(c.node, lambda: flood.get_subscription_count() > 0, 10, "the flood's match")
    n, t0 = 4_000, time.monotonic()
    for k in range(n):
        bad = ForceCommand(interaction_id=k % 7, focus=9, relation=1)  # no object 9: refused whatever the id
        flood.publish(bad)
        if k == n // 2:
            c.send(0, 0, [400.0, 0.0, 0.0])
    sent_s = time.monotonic() - t0
    spin_until(c.node, lambda: c.transitions, 60, "the valid command's transition during the flood")
    applied = time.monotonic() - t0
    spin_until(c.node, lambda: c.states[-1].rejected_commands == n, 60, f"all {n} refusals counted")
    took = time.monotonic() - t0
    print(f"\nflood: {n} bad commands sent in {sent_s:.2f} s; the valid one applied after {applied:.2f} s, "
          f"all refusals counted after {took:.2f} s; {len(c.states)} states received")
    assert c.transitions[0].interaction_id == 0 and proc.alive()
    # O(1) per refusal: one log line per reason (bad focus, stale and future id) and second, the state
    # republished at most twice a second.
    lines = proc.output().count("rejected force_command message #")
    assert lines <= 3 * (1 + took), lines
    assert len(c.states) <= 4 + 2 * took, len(c.states)
    c.close()


def _seconds(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def test_a_simulator_restarted_on_its_id_file_continues_after_every_id_it_sent(sim, tmp_path):
    """SIGKILL after three interactions; the next simulator on the same id_file waits for 3 even when
    told first_interaction 1 (what a runner that missed the last transition would say), and its sim
    time goes on from its predecessor's: its stamps and /clock do not jump back to 0."""
    import signal

    ids = tmp_path / "state" / "simulator.id"
    proc = sim("-p", f"id_file:={ids}")
    c = Client()
    c.wait_ready()
    for k in range(3):
        c.send(k, 0, [100.0, 0.0, 0.0])
        spin_until(c.node, lambda: c.states[-1].interaction_id == k + 1, 10, f"interaction {k}")
    assert IdFile(str(ids)).read() == (3, 3, 3)  # stationary: three episodes pushed in, the fourth begun; 3 frames
    last = _seconds(c.states[-1].header.stamp)
    assert last > 0
    spin_until(c.node, lambda: c.clock and _seconds(c.clock[-1].clock) == last, 10, "the clock at the last state")
    proc.stop(sig=signal.SIGKILL)
    c.close()
    proc = sim("-p", f"id_file:={ids}", "-p", "first_interaction:=1")
    c = Client()
    c.wait_ready()
    assert c.states[-1].interaction_id == 3
    assert _seconds(c.states[-1].header.stamp) == last  # the same frame: where the predecessor's clock stopped
    c.send(3, 1, [0.0, 100.0, 0.0])
    spin_until(c.node, lambda: c.transitions and c.states[-1].interaction_id == 4, 10, "interaction 3")
    assert c.transitions[-1].interaction_id == 3 and IdFile(str(ids)).read() == (4, 4, 4)
    assert _seconds(c.transitions[-1].header.stamp) > last and all(_seconds(m.clock) >= last for m in c.clock)
    # A larger first_interaction still wins (a runner that knows of later ids).
    proc.stop()
    c.close()
    proc = sim("-p", f"id_file:={ids}", "-p", "first_interaction:=9")
    c = Client()
    c.wait_ready()
    assert c.states[-1].interaction_id == 9
    c.close()


def test_a_restarted_simulator_does_not_replay_its_runs_first_layouts(sim, tmp_path):
    """With reset_jitter an episode number is a layout. SIGKILL after three stationary pushes; the next
    simulator on the id file begins episode 3, at World's layout for it, not episode 0 again. In the
    non-stationary mode the killed episode's state is gone: a restart begins the next one. And
    first_episode (typed as YAML gives it) does the same without a file."""
    import signal

    jitter = ("-p", "reset_jitter:=0.03", "-p", "reset_seed:=5")
    layouts = World(load_scene("three_objects"), WorldConfig(reset_jitter=0.03, reset_seed=5))
    ids = tmp_path / "state" / "simulator.id"
    proc = sim("-p", f"id_file:={ids}", *jitter)
    c = Client()
    c.wait_ready()
    for k in range(3):
        c.send(k, k, [0.0, 0.0, 400.0])
        spin_until(c.node, lambda: c.states[-1].interaction_id == k + 1, 10, f"interaction {k}")
    proc.stop(sig=signal.SIGKILL)
    c.close()
    proc = sim("-p", f"id_file:={ids}", *jitter)
    c = Client()
    c.wait_ready()
    assert c.states[-1].episode == 3 and c.states[-1].interaction_id == 3
    assert np.array_equal(arrays(c.states[-1].objects)["position"], layouts.reset_layout(3))
    c.send(3, 0, [0.0, 0.0, 400.0])
    spin_until(c.node, lambda: c.transitions, 10, "interaction 3")
    assert c.transitions[-1].episode == 3 and c.transitions[-1].before == c.states[0].objects
    proc.stop()
    c.close()

    ns = tmp_path / "ns.id"
    proc = sim("-p", f"id_file:={ns}", "-p", "mode:=non_stationary", *jitter)
    c = Client()
    c.wait_ready()
    c.send(0, 0, [10.0, 0.0, 0.0])  # stays in bounds: episode 0 goes on
    spin_until(c.node, lambda: c.transitions, 10, "interaction 0")
    assert not c.transitions[-1].reset and IdFile(str(ns)).read() == (1, 1, 1)
    proc.stop()
    c.close()

    proc = sim("-p", "first_episode:=7", *jitter)
    c = Client()
    c.wait_ready()
    assert c.states[-1].episode == 7
    assert np.array_equal(arrays(c.states[-1].objects)["position"], layouts.reset_layout(7))
    layouts.close()
    c.close()


def test_an_id_file_that_holds_no_id_stops_the_simulator_in_one_line(sim, tmp_path):
    ids = tmp_path / "simulator.id"
    ids.write_text("garbage")
    proc = sim("-p", f"id_file:={ids}")
    assert proc.popen.wait(timeout=20) == 2
    assert "'garbage' is not an interaction id" in proc.output() and "Traceback" not in proc.output()


def test_a_simulator_waits_for_its_transition_readers_before_it_takes_commands(sim):
    """transition_readers 2 (typed 2.0, as YAML may give it) and one reader: no state and no command
    subscription, so a command cannot be taken and lost to a reader that has not matched yet; a second
    reader starts it, and both get its first transition."""
    import time

    sim("-p", "transition_readers:=2.0")
    c = Client()
    spin_until(c.node, lambda: c.node.count_publishers("transition") > 0, 20, "the simulator's transition publisher")
    t_end = time.monotonic() + 2.0
    while time.monotonic() < t_end:
        rclpy.spin_once(c.node, timeout_sec=0.05)
        c.send(0, 0, [100.0, 0.0, 0.0])  # sent into the void: nobody takes commands yet
    assert not c.states and not c.transitions and c.pub.get_subscription_count() == 0
    second = []
    c.node.create_subscription(Transition, "transition", second.append, 100)
    c.wait_ready()
    assert c.states[-1].interaction_id == 0  # none of the commands above was taken
    c.send(0, 0, [100.0, 0.0, 0.0])
    spin_until(c.node, lambda: c.transitions and second, 10, "the first transition on both readers")
    assert c.transitions[0].interaction_id == second[0].interaction_id == 0
    c.close()


def test_markers_go_out_at_most_at_markers_rate_and_the_last_state_s_always(sim):
    """A live view needs no more than markers_rate MarkerArrays a second (each is rebuilt from scene_state
    and the scene if need be); the state the simulator ends up waiting on always gets its markers."""
    sim("-p", "markers_rate:=5")
    c = Client()
    c.wait_ready()
    spin_until(c.node, lambda: c.markers, 10, "the first markers")
    first = len(c.markers)
    t0 = time.monotonic()
    for k in range(40):  # as fast as the simulator takes them
        c.send(k, 0, [100.0, 0.0, 0.0])
        spin_until(c.node, lambda: c.states[-1].interaction_id == k + 1, 10, f"interaction {k}")
    took = time.monotonic() - t0
    last = c.states[-1]
    spin_until(c.node, lambda: c.markers[-1].markers[0].header.stamp == last.header.stamp, 5,
               "the markers of the state it waits on")
    sent = len(c.markers) - first
    assert 1 <= sent <= 5 * took + 2, (sent, took)
    assert sent < 40

