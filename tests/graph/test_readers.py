"""First messages reach every reader: the `<topic>_readers` gates (intuphys_sim.plumbing.readers).

A run's monitor once missed 13 of its first 300 prediction_loss messages and its recorder the
first force_command: the streams are volatile, and those readers had not matched the
publishers yet."""
import time

import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Int32  # noqa: E402

from intuphys_msgs.msg import ForceCommand, PredictionLoss, SceneState, Transition  # noqa: E402
from intuphys_sim.plumbing.qos import STREAM  # noqa: E402
from intuphys_sim.plumbing.readers import ReaderGate  # noqa: E402

from rosutil import Proc, spin_until  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def spin_for(node, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)


@pytest.mark.parametrize("want", [2, 2.0])
def test_a_gate_holds_its_messages_in_order_until_its_readers_have_matched(ros, want):
    node = Node("gate_test")
    try:
        gate = ReaderGate(node, node.create_publisher(Int32, "gated", STREAM), want)
        first, second = [], []
        node.create_subscription(Int32, "gated", lambda m: first.append(m.data), STREAM)
        for k in range(3):
            gate.publish(Int32(data=k))
        spin_for(node, 0.5)
        assert first == [] and not gate.is_open and len(gate.held) == 3
        node.create_subscription(Int32, "gated", lambda m: second.append(m.data), STREAM)
        gate.publish(Int32(data=3))
        spin_until(node, lambda: len(first) == len(second) == 4, 10, "every message on both readers")
        assert first == second == [0, 1, 2, 3] and gate.is_open and not gate.held
    finally:
        node.destroy_node()


def test_a_gate_opens_its_timeout_after_the_first_reader_and_a_zero_gate_at_once(ros):
    """5 readers wanted, 1 comes: the gate opens `timeout` after that one matched, not after it was made."""
    node = Node("gate_test")
    try:
        got = []
        gate = ReaderGate(node, node.create_publisher(Int32, "late", STREAM), 5, timeout=0.3)
        gate.publish(Int32(data=7))
        spin_for(node, 1.0)  # 0.3 s and more with no reader at all: it keeps waiting
        assert not gate.is_open and gate.first_reader is None
        node.create_subscription(Int32, "late", lambda m: got.append(m.data), STREAM)
        spin_until(node, lambda: got == [7], 10, "the held message, 0.3 s after its first reader matched")
        assert gate.is_open and gate.first_reader is not None
        assert ReaderGate(node, node.create_publisher(Int32, "open", STREAM), 0).is_open
    finally:
        node.destroy_node()


def test_a_gate_with_no_reader_waits_as_long_as_it_takes_and_says_so(ros):
    """Either host of a split graph may come up minutes before the other: no clock opens the gate while
    nobody listens, and the log says every `timeout` what it still waits for."""
    node = Node("gate_test")
    try:
        gate = ReaderGate(node, node.create_publisher(Int32, "nobody", STREAM), 2, timeout=0.2)
        gate.publish(Int32(data=1))
        spin_for(node, 1.5)
        assert not gate.is_open and len(gate.held) == 1 and gate.told > gate.started
    finally:
        node.destroy_node()


def test_a_full_gate_drops_its_oldest_and_counts_them(ros):
    """Bounded memory, no silent loss: beyond held_max the oldest go, counted, and the newest go out."""
    node = Node("gate_test")
    try:
        gate = ReaderGate(node, node.create_publisher(Int32, "full", STREAM), 1, held_max=3)
        for k in range(5):
            gate.publish(Int32(data=k))
        assert gate.dropped == 2 and [m.data for m in gate.held] == [2, 3, 4]
        got = []
        node.create_subscription(Int32, "full", lambda m: got.append(m.data), STREAM)
        spin_until(node, lambda: gate.is_open, 10, "the gate's own poll, once its reader matched")
        gate.publish(Int32(data=5))
        spin_until(node, lambda: got == [2, 3, 4, 5], 10, "the newest held messages, in order")
        assert gate.dropped == 2
    finally:
        node.destroy_node()


@pytest.mark.slow
def test_a_predictor_holds_its_first_loss_until_loss_readers_have_matched(ros, tmp_path):
    """The real node: loss_readers 2 (as YAML may type it, 2.0) and one reader: the first
    transition is learned but its loss is held; a second reader gets it, and so does the first."""
    procs = [Proc("intuphys_sim", "simulator", log_dir=tmp_path),
             Proc("intuphys_agent", "predictor", "-p", "loss_readers:=2.0", log_dir=tmp_path)]
    node = Node("readers_client")
    try:
        states, transitions, first, second = [], [], [], []
        node.create_subscription(SceneState, "scene_state", states.append, LATCHED)
        node.create_subscription(Transition, "transition", transitions.append, 100)
        node.create_subscription(PredictionLoss, "prediction_loss", first.append, 100)
        pub = node.create_publisher(ForceCommand, "force_command", 10)
        spin_until(node, lambda: states and pub.get_subscription_count() > 0
                   and node.count_subscribers("transition") >= 2, 60, "the simulator and the predictor")
        spin_for(node, 1.0)  # the simulator's own match of the predictor's subscription
        cmd = ForceCommand(interaction_id=0, focus=0, relation=1, action=0)
        cmd.force.x = 100.0
        pub.publish(cmd)
        spin_until(node, lambda: transitions, 10, "the first transition")
        spin_for(node, 2.0)
        assert first == [], "the loss went out to one reader of the two it waits for"
        node.create_subscription(PredictionLoss, "prediction_loss", second.append, 100)
        spin_until(node, lambda: first and second, 20, "the held loss on both readers")
        assert first[0].interaction_id == second[0].interaction_id == 0
        assert "prediction_loss has 2 readers" in procs[1].output()
    finally:
        node.destroy_node()
        for p in procs:
            p.stop()
