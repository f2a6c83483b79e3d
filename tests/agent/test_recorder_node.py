"""The recorder across processes: simulator + recorder started as installed executables, a
client in this process drives interactions; SIGINT/SIGTERM finalise the bag, SIGKILL leaves
a readable prefix."""
import signal
import time
import warnings

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from mcap.records import Message  # noqa: E402
from mcap.stream_reader import StreamReader  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402

from intuphys_agent.recording import TruncatedMcapWarning, read_messages, ros_messages, topic_counts  # noqa: E402
from intuphys_msgs.msg import ForceCommand, SceneState, Transition  # noqa: E402

from rosutil import Proc, spin_until  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture
def graph(ros, tmp_path):
    """Starts a simulator and a recorder writing to tmp_path/bag; yields (client, recorder, bag)."""
    procs = []
    client = None

    def start(*recorder_args, wait=True):
        nonlocal client
        # markers_rate 0: a MarkerArray with every state, so the bag's counts are exact
        procs.append(Proc("intuphys_sim", "simulator", "-p", "scene:=three_objects", "-p", "markers_rate:=0",
                          log_dir=tmp_path))
        rec = Proc("intuphys_agent", "recorder", "-p", f"output:={tmp_path / 'bag'}",
                   "-p", "discovery_period:=0.1", *recorder_args, log_dir=tmp_path)
        procs.append(rec)
        client = Client()
        if wait:
            client.wait_ready(rec)
        return client, rec, tmp_path / "bag"

    yield start
    if client is not None:
        client.node.destroy_node()
    for p in procs:
        p.stop()


class Client:
    def __init__(self):
        self.node = Node("test_client")
        self.states, self.transitions = [], []
        self.node.create_subscription(SceneState, "scene_state", self.states.append, LATCHED)
        self.node.create_subscription(Transition, "transition", self.transitions.append, 100)
        self.pub = self.node.create_publisher(ForceCommand, "force_command", 10)
        self.recorded = set()  # topics the recorder's /diagnostics say it has recorded
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, 10)

    def wait_ready(self, rec):
        n = self.node
        spin_until(n, lambda: self.states and n.count_subscribers("transition") >= 2
                   and n.count_subscribers("force_command") >= 2 and n.count_subscribers("scene_state") >= 2
                   and n.count_subscribers("markers") >= 1 and n.count_subscribers("/clock") >= 1,
                   20, "the simulator and the recorder's subscriptions")
        spin_until(n, lambda: "recording /clock" in rec.output() and "recording /force_command" in rec.output(),
                   10, "the recorder's log of its subscriptions")
        # The simulator's latched state is depth 1: driving before its publisher has matched the
        # recorder would replace the first state before the recorder got it (a sleep of 0.3 s was
        # not always enough). The recorder's /diagnostics say when it has it.
        spin_until(n, lambda: {"/scene_state", "/markers"} <= self.recorded, 20,
                   "the recorder's /diagnostics: the latched first state recorded")

    def on_diagnostics(self, msg):
        for st in msg.status:
            if st.name.endswith("/recorder"):
                self.recorded = {kv.key.split()[1] for kv in st.values
                                 if kv.key.startswith("recorded ") and int(kv.value) > 0}

    def drive(self, count):
        for k in range(count):
            self.send(k)

    def send(self, k):
        """Interaction k, once the simulator has answered it."""
        cmd = ForceCommand(interaction_id=k, focus=k % 3, relation=(k + 1) % 3, action=k)
        cmd.force.x, cmd.force.y = 300.0, 10.0 * k
        n = len(self.transitions)
        self.pub.publish(cmd)
        spin_until(self.node, lambda: len(self.transitions) > n and self.states[-1].interaction_id == k + 1,
                   10, f"interaction {k}")


def stop_and_read(rec, bag, sig):
    time.sleep(0.5)  # the recorder receives the last messages
    assert rec.stop(sig) == 0, rec.log_path.read_text()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a finalised file: no truncation warning
        return topic_counts(bag)


def test_sigint_finalises_a_complete_bag_with_every_message(graph):
    c, rec, bag = graph("-p", "flush_period:=0.2")
    c.drive(30)
    counts = stop_and_read(rec, bag, signal.SIGINT)
    assert counts["/transition"] == 30 and counts["/force_command"] == 30
    assert (counts["/scene_state"], counts["/markers"]) == (31, 31), counts  # + the latched first state
    assert counts["/clock"] >= 30
    # The recorded messages are exactly what the simulator sent (compared decoded: CDR padding
    # bytes may differ between the publisher's serializer and this process's).
    assert [m for _, m, _ in ros_messages(bag, ["transition"])] == c.transitions
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    by_topic = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert by_topic["/transition"]["message_count"] == 30
    assert by_topic["/scene_state"]["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert by_topic["/transition"]["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    with AnyReader([bag]) as reader:  # rosbags checks the type hashes against the definitions
        conn = next(x for x in reader.connections if x.topic == "/transition")
        ids = [reader.deserialize(raw, conn.msgtype).interaction_id for _, _, raw in reader.messages([conn])]
    assert ids == list(range(30))
    out = rec.log_path.read_text()  # the process has ended (its log is closed)
    assert f"closed {bag / 'bag_0.mcap'}" in out and "/transition 30" in out and "transition ids 0-29" in out
    # The last line is logged after the node is gone: under SIGINT its context already is.
    assert "Failed to publish log message to rosout" not in out, out


def test_sigterm_also_finalises(graph):
    c, rec, bag = graph()
    c.drive(5)
    counts = stop_and_read(rec, bag, signal.SIGTERM)
    assert counts["/transition"] == 5 and (bag / "metadata.yaml").is_file()
    assert "closed" in rec.log_path.read_text() and "/scene_state 6" in rec.log_path.read_text()


def test_sigkill_leaves_a_prefix_readable_up_to_the_last_flushed_chunk(graph):
    c, rec, bag = graph("-p", "chunk_size:=4096", "-p", "flush_period:=0.0")
    c.drive(30)
    time.sleep(0.3)
    rec.stop(signal.SIGKILL)
    assert not (bag / "metadata.yaml").exists()
    path = bag / "bag_0.mcap"
    with pytest.warns(TruncatedMcapWarning, match="recovered"):
        got = list(read_messages(path))
    ids = [t.interaction_id for t in (m for _, m, _ in _deserialize(got, "/transition"))]
    assert ids == list(range(len(ids)))  # a prefix, in order
    # At most one chunk (4096 bytes, about 2-3 interactions of all topics) was lost.
    assert len(ids) >= 30 - 4, ids
    assert [m for _, m, _ in _deserialize(got, "/transition")] == c.transitions[:len(ids)]
    # mcap's own stream reader reads the same messages, then stops at the unfinished end.
    seen = []
    with open(path, "rb") as f, pytest.raises(Exception):
        for r in StreamReader(f).records:
            if isinstance(r, Message):
                seen.append(r.data)
    assert seen == [m.data for m in got]


def _counts(path):
    """Message counts per topic of a file that may still be being written: {} while not even its
    header is complete (a poll can come between the file's creation and its first write)."""
    from intuphys_agent.recording import McapError

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedMcapWarning)  # a file still being written
        try:
            return topic_counts(path)
        except McapError as err:
            if "header" in str(err) or "empty file" in str(err):
                return {}
            raise


def _deserialize(msgs, topic):
    from rclpy.serialization import deserialize_message
    return [(m.topic, deserialize_message(m.data, Transition), m.log_time_ns) for m in msgs if m.topic == topic]


def test_a_recorder_restarted_on_a_killed_ones_bag_continues_it_and_names_the_gap(graph, tmp_path):
    c, rec, bag = graph("-p", "flush_period:=0.1")
    c.drive(10)
    time.sleep(0.5)  # flushed
    rec.stop(signal.SIGKILL)
    for k in range(10, 15):  # no recorder runs now: these five are not recorded
        c.send(k)
    rec2 = Proc("intuphys_agent", "recorder", "-p", f"output:={bag}", "-p", "discovery_period:=0.1",
                "-p", "flush_period:=0.1", log_dir=tmp_path)
    try:
        # The killed recorder's readers linger in the graph until their lease ends, so the counts
        # of subscribers say nothing here; the latched scene_state in the new file does: the
        # simulator's writers have found the new recorder.
        spin_until(c.node, lambda: (bag / "bag_1.mcap").exists() and "/scene_state" in _counts(bag / "bag_1.mcap"),
                   20, "the latched state in the new file")
        for k in range(15, 25):
            c.send(k)
        assert stop_and_read(rec2, bag, signal.SIGINT)["/transition"] <= 20
    finally:
        rec2.stop()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == ["bag_0.mcap", "bag_1.mcap"]
    with AnyReader([bag]) as reader:  # both files, the killed one closed by the restarted recorder
        counts = {conn.topic: conn.msgcount for conn in reader.connections}
        conn = next(x for x in reader.connections if x.topic == "/transition")
        ids = [reader.deserialize(raw, conn.msgtype).interaction_id for _, _, raw in reader.messages([conn])]
    by_topic = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]
                if t["message_count"]}  # the graph topics without a publisher here are listed with 0
    assert by_topic == topic_counts(bag) and by_topic["/transition"] == len(ids) and counts["/transition"] == len(ids)
    assert ids[:10] == list(range(10)) and ids[-1] == 24 and len(set(ids)) == len(ids)
    assert ids == [*range(10), *range(15, 25)], "all but the five sent while no recorder ran"
    assert meta["custom_data"]["intuphys.transition_gap"] == "10-14"
    log = rec2.log_path.read_text()
    assert "continuing the bag" in log and "transition ids recorded so far 0-9" in log
    assert f"missing {meta['custom_data']['intuphys.transition_gap']}" in log


def test_a_finished_bag_is_refused_and_appended_to_only_when_asked(graph, tmp_path):
    c, rec, bag = graph()
    c.drive(2)
    stop_and_read(rec, bag, signal.SIGINT)
    again = Proc("intuphys_agent", "recorder", "-p", f"output:={bag}", log_dir=tmp_path)
    more = None
    try:
        again.popen.wait(20)
        assert again.popen.returncode == 2 and "holds a finished recording" in again.output()
        more = Proc("intuphys_agent", "recorder", "-p", f"output:={bag}", "-p", "append:=true", log_dir=tmp_path)
        spin_until(c.node, lambda: "recording /clock" in more.output(), 20, "the appending recorder")
        assert more.stop() == 0
    finally:  # a recorder that wrongly started must not outlive the test
        for p in (again, more):
            if p is not None:
                p.stop()
    assert yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"][
        "relative_file_paths"] == ["bag_0.mcap", "bag_1.mcap"]


@pytest.mark.parametrize("args, why", [
    (("-p", "chunk_size:=0"), "chunk_size"),
    (("-p", "compression:=gzip"), "compression"),
])
def test_bad_parameters_fail_at_start_with_the_reason(ros, tmp_path, args, why):
    rec = Proc("intuphys_agent", "recorder", "-p", f"output:={tmp_path / 'bag'}", *args, log_dir=tmp_path)
    rec.popen.wait(20)
    assert rec.popen.returncode == 2 and why in rec.output()
