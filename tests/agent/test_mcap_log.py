"""mcap_log without ROS: definitions, QoS metadata, round trips through mcap-ros2-support and
rosbags, truncated files (the prefix of a killed writer), corrupt and foreign files."""
import os
import pathlib
import warnings

import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from mcap.writer import Writer
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from intuphys_agent.recording import (
    CUSTOM_GAP,
    CUSTOM_IDS,
    CUSTOM_RECOVERED,
    SEPARATOR,
    DefinitionNotFound,
    IdSet,
    McapError,
    McapWriter,
    TruncatedMcapWarning,
    interaction_id,
    message_definition,
    new_bag_directory,
    qos_profile,
    qos_profiles_yaml,
    read_messages,
    topic_counts,
)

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
    end = {"mid_chunk": size + (flushes[2][0] - size) // 2, "at_chunk_boundary": size,
           "mid_header_of_record": size + 5}[cut]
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


# ------------------------------------------------------------- continuing a bag
def test_interaction_id_reads_header_and_id_of_any_cdr_layout(ts):
    T = ts.types
    for frame_id in ("", "w", "world", "a_longer_frame_id"):  # every alignment of the id after the string
        for k in (0, 7, 2**40 + 3):
            header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=2),
                                              frame_id=frame_id)
            cmd = T[COMMAND](header=header, interaction_id=k, focus=0, relation=1, action=2,
                             force=T["geometry_msgs/msg/Vector3"](x=1.0, y=2.0, z=3.0))
            for little in (True, False):
                assert interaction_id(ts.serialize_cdr(cmd, COMMAND, little_endian=little)) == k
    assert interaction_id(transition(ts, 12)[0]) == 12
    for bad in (b"", b"\x01\x00\x00\x00" + bytes(40), b"\x00\x01\x00\x00" + b"\xff" * 20):
        with pytest.raises(ValueError):
            interaction_id(bad)


def test_id_set_keeps_ranges_counts_repeats_and_names_the_gaps():
    s = IdSet()
    for i in [*range(0, 5), 9, 10, 7, 3, 11]:
        s.add(i)
    assert s.ranges() == [(0, 4), (7, 7), (9, 11)] and len(s) == 9 and s.repeated == 1
    assert str(s) == "0-4,7,9-11" and IdSet.parse(str(s)) == s and str(s.missing()) == "5-6,8"
    assert list(s.missing()) == [5, 6, 8] and str(IdSet()) == "" and str(IdSet.parse("").missing()) == ""
    t = IdSet.parse("10-20")
    t.update(s)
    assert str(t) == "0-4,7,9-20" and t.repeated == 1 + 2


def killed_bag(ts, directory, ids, tail=b"\x06" + (5000).to_bytes(8, "little") + b"abc"):
    """A bag directory as a SIGKILLed recorder leaves it: whole chunks of the transitions `ids`
    (and their commands) on disk, no summary, no footer, no metadata.yaml, half a record at the end."""
    w = McapWriter.create_bag(directory, chunk_size=1024)
    w.add_topic("/transition", TRANSITION, [STREAM])
    w.add_topic("/force_command", COMMAND, [qos_profile(depth=10)])
    for k in ids:
        t, c = transition(ts, k)
        w.write("/force_command", COMMAND, c, 1_000_000_000 + 10 * k)
        w.write("/transition", TRANSITION, t, 1_000_000_000 + 10 * k + 5)
    w.flush()
    w._file.close()  # the process dies: no summary, and its lock goes with it
    with open(w.path, "ab") as f:
        f.write(tail)
    return w.path


def bag_info(directory):
    return yaml.safe_load((directory / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_a_killed_bag_is_continued_in_the_next_file_and_the_gap_is_named(ts, tmp_path):
    bag = tmp_path / "bag"
    first = killed_bag(ts, bag, range(0, 20))
    size = first.stat().st_size
    w = McapWriter.create_bag(bag, chunk_size=1024)
    assert w.path == bag / "bag_1.mcap"
    assert w.recovered == ["bag_0.mcap: closed after 40 messages (12 bytes of an unfinished record dropped)"]
    assert first.stat().st_size == size - 12 + 13 + 37  # cut, then DataEnd, Footer and magic appended
    w.add_topic("/transition", TRANSITION, [STREAM])
    for k in range(26, 30):
        w.write("/transition", TRANSITION, transition(ts, k)[0], 2_000_000_000 + k)
    w.close()
    info = bag_info(bag)
    assert info["relative_file_paths"] == ["bag_0.mcap", "bag_1.mcap"]
    assert [f["message_count"] for f in info["files"]] == [40, 4] and info["message_count"] == 44
    assert info["files"][1]["starting_time"]["nanoseconds_since_epoch"] == 2_000_000_026
    by_topic = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert by_topic == {"/transition": 24, "/force_command": 20}
    assert info["custom_data"][CUSTOM_IDS] == "0-19,26-29" and info["custom_data"][CUSTOM_GAP] == "20-25"
    assert "bag_0.mcap: closed after 40 messages" in info["custom_data"][CUSTOM_RECOVERED]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the killed file is whole again: no truncation warning
        assert topic_counts(bag) == by_topic
    with Rosbag2Reader(bag) as reader:
        assert reader.storage.metadata.custom[CUSTOM_GAP] == "20-25" and reader.message_count == 44
    with AnyReader([bag]) as reader:  # rosbags reads both files through metadata.yaml
        conn = next(c for c in reader.connections if c.topic == "/transition")
        ids = [reader.deserialize(raw, conn.msgtype).interaction_id for _, _, raw in reader.messages([conn])]
    assert ids == [*range(20), *range(26, 30)]
    with open(first, "rb") as f:  # mcap's seeking reader falls back to scanning a file without summary
        got = [d.interaction_id for _, c, _, d in make_reader(f, decoder_factories=[DecoderFactory()])
               .iter_decoded_messages(topics=["/transition"])]
    assert got == list(range(20))


def test_killed_twice_then_closed_lists_every_file_in_order(ts, tmp_path):
    bag = tmp_path / "b"
    killed_bag(ts, bag, range(0, 10))
    (bag / "b_0.mcap").rename(bag / "b_9.mcap")  # _10 must come after _9, not before _2
    w = McapWriter.create_bag(bag)
    assert w.path.name == "b_10.mcap"
    w.add_topic("/transition", TRANSITION, [STREAM])
    for k in range(10, 15):
        w.write("/transition", TRANSITION, transition(ts, k)[0], 3_000 + k)
    w.flush()
    w._file.close()  # killed again
    w = McapWriter.create_bag(bag)
    assert w.path.name == "b_11.mcap" and len(w.recovered) == 1  # b_9 was closed by the first restart
    w.write("/transition", TRANSITION, transition(ts, 15)[0], 4_000)
    w.close()
    assert bag_info(bag)["relative_file_paths"] == ["b_9.mcap", "b_10.mcap", "b_11.mcap"]
    assert bag_info(bag)["custom_data"][CUSTOM_IDS] == "0-15" and bag_info(bag)["custom_data"][CUSTOM_GAP] == ""
    assert [interaction_id(m.data) for m in read_messages(bag, ["transition"])] == list(range(16))


def test_a_finished_bag_is_refused_unless_appending_and_a_live_one_always(ts, tmp_path):
    record(ts, tmp_path / "bag", n=5)
    with pytest.raises(FileExistsError, match="finished recording .*never overwritten or mixed"):
        McapWriter.create_bag(tmp_path / "bag")
    w = McapWriter.create_bag(tmp_path / "bag", append=True)
    assert w.path.name == "bag_1.mcap" and w.recovered == []
    with pytest.raises(FileExistsError, match="bag_1.mcap is being recorded by another running process"):
        McapWriter.create_bag(tmp_path / "bag", append=True)
    w.write("/transition", TRANSITION, transition(ts, 5)[0], 10**9)
    w.flush()
    w._file.close()  # killed while appending: metadata.yaml is stale (lists bag_0 only)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ids = [interaction_id(m.data) for m in read_messages(tmp_path / "bag", ["transition"])]
    assert ids == list(range(6)), "the file the old metadata.yaml does not list is read too"
    assert len(caught) == 1 and "bag_1.mcap" in str(caught[0].message)
    w = McapWriter.create_bag(tmp_path / "bag")  # no longer finished: continued without asking
    w.close()
    assert bag_info(tmp_path / "bag")["relative_file_paths"] == ["bag_0.mcap", "bag_1.mcap", "bag_2.mcap"]
    assert bag_info(tmp_path / "bag")["custom_data"][CUSTOM_IDS] == "0-5"


def test_a_file_damaged_before_its_end_is_left_alone_and_refused(ts, tmp_path):
    path = killed_bag(ts, tmp_path / "bag", range(0, 30), tail=b"")
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF  # inside a whole chunk: disk damage, not a killed writer
    path.write_bytes(bytes(data))
    with pytest.raises(McapError, match="damaged before its end"):
        McapWriter.create_bag(tmp_path / "bag")
    assert path.read_bytes() == bytes(data) and sorted(p.name for p in (tmp_path / "bag").iterdir()) == ["bag_0.mcap"]


def test_a_file_killed_before_its_first_record_is_removed(tmp_path):
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "bag_0.mcap").write_bytes(b"\x89MCAP0\r\n\x01\x40")
    w = McapWriter.create_bag(tmp_path / "bag")
    assert w.path.name == "bag_0.mcap" and w.recovered == ["bag_0.mcap: removed (no record in it)"]
    w.close()
    assert bag_info(tmp_path / "bag")["relative_file_paths"] == ["bag_0.mcap"]


def test_a_directory_with_other_files_is_refused(tmp_path):
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "d_0.mcap").write_bytes(b"")
    (tmp_path / "d" / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="not part of a rosbag2 MCAP bag"):
        McapWriter.create_bag(tmp_path / "d")


def test_new_bag_directories_in_one_second_never_share_a_name(tmp_path):
    import datetime

    now = datetime.datetime(2026, 12, 15, 1, 2, 3)
    made = [new_bag_directory(tmp_path, now) for _ in range(3)]
    assert [p.name for p in made] == ["recording-20261215-010203", "recording-20261215-010203-2",
                                      "recording-20261215-010203-3"]
    assert all(p.is_dir() and not any(p.iterdir()) for p in made)


def test_parallel_environments_get_their_transition_ids_and_gaps_per_namespace(ts, tmp_path):
    """E simulators count their own ids: one summary over /env0/transition and /env1/transition
    would call every id repeated and name no gap. Killed, then continued: each namespace's gap."""
    bag = tmp_path / "bag"
    w = McapWriter.create_bag(bag, chunk_size=1024)
    for ns in ("env0", "env1"):
        w.add_topic(f"/{ns}/transition", TRANSITION, [STREAM])
    w.add_topic("/env0/my_transition", TRANSITION, [STREAM])  # not a transition topic of an environment
    for k in range(10):
        w.write("/env0/transition", TRANSITION, transition(ts, k)[0], 1_000 + k)
        if k < 5:
            w.write("/env1/transition", TRANSITION, transition(ts, k)[0], 1_000 + k)
    w.write("/env0/my_transition", TRANSITION, transition(ts, 99)[0], 2_000)
    w.flush()
    w._file.close()  # killed: env1's ids 5 and 6 go unrecorded
    w = McapWriter.create_bag(bag, chunk_size=1024)
    assert w.recovered and w.path.name == "bag_1.mcap"
    for k in range(7, 12):
        w.write("/env1/transition", TRANSITION, transition(ts, k)[0], 3_000 + k)
    w.write("/env0/transition", TRANSITION, transition(ts, 10)[0], 3_100)
    w.close()
    custom = bag_info(bag)["custom_data"]
    assert custom["intuphys.transition_ids.env0"] == "0-10" and custom["intuphys.transition_gap.env0"] == ""
    assert custom["intuphys.transition_ids.env1"] == "0-4,7-11" and custom["intuphys.transition_gap.env1"] == "5-6"
    assert custom["intuphys.transition_ids_repeated.env0"] == custom["intuphys.transition_ids_repeated.env1"] == "0"
    assert custom["intuphys.transition_ids.env1.bag_0.mcap"] == "0-4"
    assert custom["intuphys.transition_ids.env1.bag_1.mcap"] == "7-11"
    assert custom[CUSTOM_IDS] == "env0 0-10; env1 0-4,7-11" and custom[CUSTOM_GAP] == "env1 5-6"
    assert not [k for k in custom if "my_transition" in k or "env0/my" in k]
    assert IdSet.parse(custom["intuphys.transition_gap.env1"]) == IdSet([(5, 6)])


@pytest.mark.parametrize("topic, is_one", [
    ("/transition", True), ("/env0/transition", True), ("/env12/transition", True),
    ("transition", False), ("/env/transition", False), ("/envx/transition", False), ("/env0/transitions", False),
    ("/a/env0/transition", False), ("/env0/scene_state", False), ("/env\u0663/transition", False),
])
def test_is_transition_topic(topic, is_one):
    from intuphys_agent.recording import is_transition_topic

    assert is_transition_topic(topic) is is_one
