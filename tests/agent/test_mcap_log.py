"""mcap_log without ROS: definitions, QoS metadata, round trips through mcap-ros2-support and
rosbags, truncated files (the prefix of a killed writer), corrupt and foreign files."""
import os
import pathlib
import warnings

import pytest
import yaml
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Message
from mcap.writer import Writer
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

from intuphys_agent.mcap_log import (
    SEPARATOR, DefinitionNotFound, McapError, McapWriter, TruncatedMcapWarning, message_definition,
    qos_profile, qos_profiles_yaml, read_messages, topic_counts)

pytestmark = pytest.mark.skipif(
    not any((pathlib.Path(p) / "share/intuphys_msgs/msg/Transition.msg").is_file()
            for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p),
    reason="needs the built workspace in AMENT_PREFIX_PATH (. scripts/env.sh)")

TRANSITION = "intuphys_msgs/msg/Transition"
COMMAND = "intuphys_msgs/msg/ForceCommand"
LATCHED = qos_profile(depth=1, durability="transient_local")
STREAM = qos_profile(depth=100)


@pytest.fixture(scope="module")
def ts():
    """A rosbags typestore that knows the intuphys types: serializes test messages to CDR."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for name in (TRANSITION, "intuphys_msgs/msg/SceneState"):
        store.register(get_types_from_msg(message_definition(name), name))
    return store


def transition(ts, k):
    T = ts.types
    stamp = T["builtin_interfaces/msg/Time"](sec=k, nanosec=1000 * k)
    header = T["std_msgs/msg/Header"](stamp=stamp, frame_id="world")
    cmd = T[COMMAND](header=header, interaction_id=k, focus=k % 3, relation=(k + 1) % 3, action=k,
                     force=T["geometry_msgs/msg/Vector3"](x=400.0, y=-1.5 * k, z=0.25))
    objs = [T["intuphys_msgs/msg/ObjectState"](
        id=i, position=T["geometry_msgs/msg/Point"](x=i + 0.5 * k, y=0.0, z=0.075),
        velocity=T["geometry_msgs/msg/Vector3"](x=0.0, y=float(k), z=0.0),
        initial_position=T["geometry_msgs/msg/Point"](x=float(i), y=0.0, z=0.075), radius=0.075, mass=1.0)
        for i in range(3)]
    msg = T[TRANSITION](header=header, interaction_id=k, episode=k, command=cmd, before=objs, after=objs,
                        reset=bool(k % 2))
    return ts.serialize_cdr(msg, TRANSITION), ts.serialize_cdr(cmd, COMMAND)


def record(ts, path, n=40, chunk_size=2048, bag=True, sizes=None):
    """n transitions and n commands; returns the writer (closed) and the file sizes after each flush."""
    w = McapWriter.create_bag(path, chunk_size=chunk_size) if bag else McapWriter(path, chunk_size=chunk_size)
    w.add_topic("/transition", TRANSITION, [STREAM], type_hash=ts.hash_rihs01(TRANSITION))
    w.add_topic("/force_command", COMMAND, [qos_profile(depth=10)])
    flushes = []
    for k in range(n):
        t, c = transition(ts, k)
        chunks = w.chunks
        w.write("/force_command", COMMAND, c, 1_000_000_000 + 10 * k)
        w.write("/transition", TRANSITION, t, 1_000_000_000 + 10 * k + 5, publish_time_ns=1_000_000_000 + 10 * k + 1)
        if w.chunks != chunks:
            flushes.append((w.path.stat().st_size, dict(w.flushed_counts)))
    w.close()
    return w, flushes


def test_definition_has_every_dependency_once_in_rosbag2_format():
    d = message_definition(TRANSITION)
    own = next(p for p in os.environ["AMENT_PREFIX_PATH"].split(os.pathsep)
               if (pathlib.Path(p) / "share/intuphys_msgs/msg/Transition.msg").is_file())
    assert d.startswith((pathlib.Path(own) / "share/intuphys_msgs/msg/Transition.msg").read_text())
    names = [line[5:] for line in d.splitlines() if line.startswith("MSG: ")]
    assert sorted(names) == sorted(["intuphys_msgs/ForceCommand", "intuphys_msgs/ObjectState", "std_msgs/Header",
                                    "builtin_interfaces/Time", "geometry_msgs/Point", "geometry_msgs/Vector3"])
    assert d.count(SEPARATOR + "\nMSG: ") == 6 and d.count(SEPARATOR) == 6
    for line in d.splitlines():
        assert line == SEPARATOR or "=" * 20 not in line


def test_definition_resolves_same_package_names_header_and_reports_missing(tmp_path):
    share = tmp_path / "share" / "foo_msgs" / "msg"
    share.mkdir(parents=True)
    (share / "A.msg").write_text("Header header\nB b # same package\nB[] bs\nstring<=5 s\nint32 X=3\n"
                                 "builtin_interfaces/Duration[<=2] d\n")
    (share / "B.msg").write_text("builtin_interfaces/Time t\n")
    d = message_definition("foo_msgs/msg/A", prefixes=[tmp_path])
    names = [line[5:] for line in d.splitlines() if line.startswith("MSG: ")]
    assert sorted(names) == ["builtin_interfaces/Duration", "builtin_interfaces/Time", "foo_msgs/B", "std_msgs/Header"]
    (share / "C.msg").write_text("Missing m\n")
    with pytest.raises(DefinitionNotFound, match="foo_msgs/msg/Missing.msg"):
        message_definition("foo_msgs/msg/C", prefixes=[tmp_path])


def test_round_trip_through_mcap_ros2_support(ts, tmp_path):
    w, _ = record(ts, tmp_path / "bag")
    assert w.path == tmp_path / "bag" / "bag_0.mcap" and w.chunks > 3
    with open(w.path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == 80 and summary.statistics.chunk_count == w.chunks
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {TRANSITION, COMMAND} and {s.encoding for s in schemas.values()} == {"ros2msg"}
        channels = {c.topic: c for c in summary.channels.values()}
        assert {c.message_encoding for c in channels.values()} == {"cdr"}
        assert yaml.safe_load(channels["/transition"].metadata["offered_qos_profiles"]) == [STREAM]
        assert channels["/transition"].metadata["topic_type_hash"].startswith("RIHS01_")
        assert [m.name for m in reader.iter_metadata()] == ["rosbag2"]
        got = [(c.topic, m.log_time, m.publish_time, d) for _, c, m, d in reader.iter_decoded_messages()]
    transitions = [g for g in got if g[0] == "/transition"]
    assert len(transitions) == 40 and len(got) == 80
    for k, (_, log, pub, msg) in enumerate(transitions):
        assert (log, pub) == (1_000_000_000 + 10 * k + 5, 1_000_000_000 + 10 * k + 1)
        assert msg.interaction_id == k and msg.command.force.y == -1.5 * k and msg.header.stamp.sec == k
        assert msg.after[2].position.x == 2 + 0.5 * k and msg.reset == bool(k % 2)


def test_round_trip_through_rosbags_directory_and_file(ts, tmp_path):
    w, _ = record(ts, tmp_path / "bag")
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap" and meta["message_count"] == 80
    assert meta["relative_file_paths"] == ["bag_0.mcap"]
    with AnyReader([tmp_path / "bag"]) as reader:  # the rosbag2 directory, through metadata.yaml
        conns = {c.topic: c for c in reader.connections}
        assert conns["/transition"].msgcount == 40 and conns["/transition"].msgtype == TRANSITION
        qos = conns["/transition"].ext.offered_qos_profiles[0]
        assert qos.reliability == QosReliability.RELIABLE and qos.depth == 100
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages([conns["/transition"]])]
    assert [m.interaction_id for m in msgs] == list(range(40)) and msgs[7].command.force.y == -10.5
    with Rosbag2Reader(w.path) as reader:  # the bare .mcap file
        assert reader.message_count == 80
        assert {c.topic: c.msgcount for c in reader.connections} == {"/transition": 40, "/force_command": 40}


def test_latched_qos_is_parsed_by_rosbags(ts, tmp_path):
    w = McapWriter.create_bag(tmp_path / "b")
    w.add_topic("/scene_cmd", COMMAND, [LATCHED])
    w.write("/scene_cmd", COMMAND, transition(ts, 0)[1], 5)
    w.close()
    with AnyReader([tmp_path / "b"]) as reader:
        q = reader.connections[0].ext.offered_qos_profiles[0]
    assert q.durability == QosDurability.TRANSIENT_LOCAL and q.depth == 1 and q.deadline.sec == 9223372036
    assert qos_profiles_yaml([]) == ""


def test_read_messages_good_file_bag_dir_and_topic_filter(ts, tmp_path):
    w, _ = record(ts, tmp_path / "bag")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        all_msgs = list(read_messages(tmp_path / "bag"))
        only = list(read_messages(w.path, topics=["transition"]))
    assert len(all_msgs) == 80 and len(only) == 40
    assert only[3].topic == "/transition" and only[3].type_name == TRANSITION
    assert ts.deserialize_cdr(only[3].data, TRANSITION).interaction_id == 3
    assert topic_counts(w.path) == {"/transition": 40, "/force_command": 40}


@pytest.mark.parametrize("cut", ["mid_chunk", "at_chunk_boundary", "mid_header_of_record"])
def test_truncated_file_gives_its_prefix_and_one_warning(ts, tmp_path, cut):
    w, flushes = record(ts, tmp_path / "full.mcap", bag=False)
    assert len(flushes) >= 3
    size, counts = flushes[1]
    data = w.path.read_bytes()
    end = {"mid_chunk": size + (flushes[2][0] - size) // 2, "at_chunk_boundary": size, "mid_header_of_record": size + 5}[cut]
    prefix = tmp_path / "killed.mcap"
    prefix.write_bytes(data[:end])
    with pytest.warns(TruncatedMcapWarning) as caught:
        got = list(read_messages(prefix))
    assert len(caught) == 1
    text = str(caught[0].message)
    assert str(prefix) in text and f"recovered {sum(counts.values())} messages" in text
    assert len(got) == sum(counts.values()) and len(got) > 0
    assert got == list(read_messages(w.path))[:len(got)]
    # mcap's own stream reader reads the same messages before it fails at the damaged tail.
    seen = []
    with open(prefix, "rb") as f, pytest.raises(Exception):
        for r in StreamReader(f, validate_crcs=True).records:
            if isinstance(r, Message):
                seen.append(r.data)
    assert seen == [m.data for m in got]


def test_damaged_chunk_in_a_complete_file_stops_there_with_a_warning(ts, tmp_path):
    w, flushes = record(ts, tmp_path / "f.mcap", bag=False, chunk_size=4096)
    data = bytearray(w.path.read_bytes())
    size, counts = flushes[0]
    data[size + 200] ^= 0xFF  # inside the second chunk's (compressed) data
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.warns(TruncatedMcapWarning, match="bad.mcap"):
        got = list(read_messages(bad))
    assert len(got) == sum(counts.values())


def foreign(path, profile="", encoding="json", schema_encoding="jsonschema"):
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile=profile, library="test")
        sid = w.register_schema("Thing", schema_encoding, b"{}")
        cid = w.register_channel("/thing", encoding, sid)
        w.add_message(cid, 1, b"{}", 1)
        w.finish()
    return path


@pytest.mark.parametrize("make, why", [
    (lambda p: p.write_text("hello, not a recording\n"), "not an MCAP file"),
    (lambda p: p.write_bytes(b""), "empty file"),
    (lambda p: p.write_bytes(b"\x89MCAP0\r\n\x01\x05"), "header"),
    (lambda p: foreign(p), "profile ''"),
    (lambda p: foreign(p, profile="ros2"), "expected 'ros2msg'"),
    (lambda p: foreign(p, profile="ros2", schema_encoding="ros2msg"), "message encoding 'json'"),
])
def test_corrupt_or_foreign_file_raises_mcap_error_naming_it(tmp_path, make, why):
    path = tmp_path / "other.mcap"
    make(path)
    with pytest.raises(McapError) as err:
        list(read_messages(path))
    assert str(path) in str(err.value) and why in str(err.value)
    assert isinstance(err.value, ValueError)


def test_missing_file_and_bad_directory(tmp_path):
    with pytest.raises(McapError, match="cannot open"):
        list(read_messages(tmp_path / "nope.mcap"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(McapError, match="without metadata.yaml"):
        list(read_messages(tmp_path / "empty"))


def test_writer_refuses_a_used_directory_and_bad_options(tmp_path):
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "x").write_text("x")
    with pytest.raises(FileExistsError):
        McapWriter.create_bag(tmp_path / "used")
    with pytest.raises(ValueError, match="chunk_size"):
        McapWriter(tmp_path / "a.mcap", chunk_size=0)
    with pytest.raises(ValueError, match="compression"):
        McapWriter(tmp_path / "a.mcap", compression="gzip")
