"""ROS-free MCAP recording in the rosbag2 layout, and a tolerant reader.

Writing (what `ros2 bag record -s mcap` in Jazzy writes, so that the files open in
Foxglove, `ros2 bag info|play`, mcap-ros2-support and rosbags):

- header profile ``ros2``; a metadata record ``rosbag2`` with ``ROS_DISTRO``;
- one schema per message type, encoding ``ros2msg``, name ``pkg/msg/Name``, data the
  full definition: the type's own .msg text, then for each dependency (depth first,
  sorted, each type once) a line of 80 ``=``, ``MSG: pkg/Name`` and its text;
- one channel per topic, message encoding ``cdr``, metadata ``offered_qos_profiles``
  (the YAML list rosbag2 Jazzy writes) and ``topic_type_hash`` (RIHS01, if known);
- messages in chunks; after each chunk the file is flushed to the OS, so a process
  killed with SIGKILL leaves a prefix of whole chunks that `read_messages` recovers;
- `close()` writes the summary (schemas, channels, statistics, chunk indexes) and,
  for a bag directory (`McapWriter.create_bag`), ``metadata.yaml`` (rosbag2 version 9)
  with every file of the bag, and in ``custom_data`` the interaction ids of the
  /transition messages and the ids missing among them (``intuphys.transition_gap``);
  with parallel environments (``/env0/transition``, ...: each simulator counts its own
  ids) the same per namespace (``intuphys.transition_gap.env0``, see transition_summary).

Continuing a bag: `McapWriter.create_bag` on a directory a killed writer left closes
each of its files where the last whole record ends (`close_truncated`: a DataEnd and
a Footer appended, no summary, so every reader scans it) and records into the next
``<dir>_<k>.mcap``; a finished bag is refused unless asked to append.

Reading: `read_messages(path, topics)` yields `RecordedMessage(topic, type_name,
log_time_ns, data)` (data = the CDR bytes) from a .mcap file or a bag directory (all
its files, in recording order). A truncated file gives its readable prefix and one
`TruncatedMcapWarning`; an empty, corrupt or foreign file (not MCAP, profile not
ros2, encoding not cdr) raises `McapError` naming the file and what is wrong.

This module does not import rclpy (`ros_messages` imports it when called).
"""
from __future__ import annotations

import datetime
import fcntl
import json
import os
import pathlib
import re
import struct
import warnings
from typing import Callable, Dict, Iterable, Iterator, List, NamedTuple, Optional, Sequence

import yaml
from mcap.records import Channel, DataEnd, Footer, Header, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

SEPARATOR = "=" * 80
PROFILE = "ros2"
LIBRARY = "intuphys mcap_log (mcap-python)"
MAGIC = b"\x89MCAP0\r\n"
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}
# RMW_DURATION_INFINITE as rosbag2 Jazzy writes it ({sec, nsec} of 2**63 - 1 ns).
INFINITE_NS = 2**63 - 1
COMPRESSION = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}


class McapError(ValueError):
    """A file that is not a readable ros2 MCAP recording; the message names the file."""


class TruncatedMcapWarning(UserWarning):
    """A recording without its summary (writer killed): only its readable prefix was used."""


class DefinitionNotFound(LookupError):
    """No .msg file for a type in the ament prefixes searched."""


class RecordedMessage(NamedTuple):
    topic: str
    type_name: str
    log_time_ns: int
    data: bytes


# ----------------------------------------------------------------- definitions
def _prefixes(extra: Sequence[os.PathLike | str] = ()) -> List[pathlib.Path]:
    env = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [pathlib.Path(p) for p in [*env, *extra]]


def _split_type(type_name: str, context: str = "") -> tuple[str, str, str]:
    """'pkg/msg/Name', 'pkg/Name' or 'Name' (in package `context`) -> (pkg, 'msg', Name)."""
    parts = type_name.split("/")
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 1 and type_name == "Header":
        return "std_msgs", "msg", "Header"
    if len(parts) == 1 and context:
        return context, "msg", type_name
    raise DefinitionNotFound(f"type name {type_name!r} is not pkg/msg/Name")


def _dependencies(text: str, package: str) -> List[str]:
    """Non-primitive field types of a .msg text, as 'pkg/Name', sorted, each once."""
    deps = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        base = re.sub(r"\[[^\]]*\]$", "", field_type)       # Foo[], Foo[3], Foo[<=3]
        base = re.sub(r"<=\d+$", "", base)                  # string<=10
        if base in PRIMITIVES:
            continue
        pkg, _, name = _split_type(base, package)
        deps.add(f"{pkg}/{name}")
    return sorted(deps)


def type_hash(type_name: str, prefixes: Sequence[os.PathLike | str] = ()) -> str:
    """The RIHS01 type hash of `type_name` from its share/<pkg>/msg/<Name>.json (rosidl's type
    description), or "" if no such file is found (the hash is optional metadata)."""
    pkg, kind, name = _split_type(type_name)
    for root in _prefixes(prefixes):
        path = root / "share" / pkg / kind / f"{name}.json"
        if path.is_file():
            for entry in json.loads(path.read_text()).get("type_hashes", []):
                if entry.get("type_name") == f"{pkg}/{kind}/{name}":
                    return str(entry.get("hash_string", ""))
    return ""


def message_definition(type_name: str, prefixes: Sequence[os.PathLike | str] = ()) -> str:
    """The ros2msg full definition of `type_name` ("intuphys_msgs/msg/Transition"), as rosbag2
    writes it, from share/<pkg>/msg/<Name>.msg under $AMENT_PREFIX_PATH and then `prefixes`."""
    roots = _prefixes(prefixes)
    cache: Dict[str, str] = {}

    def load(pkg: str, name: str) -> str:
        key = f"{pkg}/{name}"
        if key not in cache:
            for root in roots:
                path = root / "share" / pkg / "msg" / f"{name}.msg"
                if path.is_file():
                    cache[key] = path.read_text()
                    break
            else:
                raise DefinitionNotFound(
                    f"no share/{pkg}/msg/{name}.msg in any of {[str(r) for r in roots]} "
                    f"(needed for {type_name}); source the workspace or pass prefixes")
        return cache[key]

    pkg, _, name = _split_type(type_name)
    seen = set()

    def full_text(pkg: str, name: str, depth: int) -> str:
        if depth > 50:
            raise DefinitionNotFound(f"recursion too deep resolving {type_name}")
        text = load(pkg, name)
        out = text
        for dep in _dependencies(text, pkg):
            if dep in seen or dep == f"{pkg}/{name}":
                continue
            seen.add(dep)
            dpkg, dname = dep.split("/")
            out += f"\n{SEPARATOR}\nMSG: {dep}\n" + full_text(dpkg, dname, depth + 1)
        return out

    seen.add(f"{pkg}/{name}")
    return full_text(pkg, name, 0)


# ------------------------------------------------------------------------- QoS
def _duration(ns: int) -> dict:
    ns = min(int(ns), INFINITE_NS)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_profile(history: str = "keep_last", depth: int = 10, reliability: str = "reliable",
                durability: str = "volatile", deadline_ns: int = INFINITE_NS,
                lifespan_ns: int = INFINITE_NS, liveliness: str = "automatic",
                liveliness_lease_duration_ns: int = INFINITE_NS,
                avoid_ros_namespace_conventions: bool = False) -> dict:
    """One offered QoS profile in rosbag2 Jazzy's (metadata version 9) layout: policies as
    lower-case names ('keep_last', 'reliable', 'transient_local', ...), times as {sec, nsec}."""
    return {"history": history, "depth": int(depth), "reliability": reliability,
            "durability": durability, "deadline": _duration(deadline_ns),
            "lifespan": _duration(lifespan_ns), "liveliness": liveliness,
            "liveliness_lease_duration": _duration(liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions)}


def qos_profiles_yaml(profiles: Iterable[dict]) -> str:
    """The offered_qos_profiles string of a channel: a YAML list of `qos_profile` dicts."""
    profiles = list(profiles)
    return yaml.safe_dump(profiles, default_flow_style=False, sort_keys=False) if profiles else ""


# ------------------------------------------------------------ interaction ids
def interaction_id(data: bytes) -> int:
    """The `interaction_id` of a CDR message whose fields begin with a std_msgs/Header and a
    uint64 (Transition, ForceCommand, SceneState, ...), read without deserializing the rest.
    Raises ValueError for bytes that cannot be such a message."""
    data = bytes(data[:4096])
    if len(data) < 24 or data[0] != 0:
        raise ValueError("not a CDR message")
    endian = "<" if data[1] & 1 else ">"
    align = 4 if data[1] >= 6 else 8  # XCDR2 aligns 8-byte primitives to 4, classic CDR to 8
    (length,) = struct.unpack_from(endian + "I", data, 4 + 8)  # frame_id, after stamp (sec, nanosec)
    offset = 12 + length
    offset += -offset % align
    if 4 + offset + 8 > len(data):
        raise ValueError("CDR message too short for a header and an id")
    return struct.unpack_from(endian + "Q", data, 4 + offset)[0]


class IdSet:
    """A set of non-negative integers kept as sorted, disjoint ranges: the interaction ids of a
    recording of any length in a few bytes (adding the next id in order is O(1)).
    `repeated` counts ids added that were already in the set."""

    def __init__(self, ranges: Iterable[Sequence[int]] = ()):
        self._ranges: List[List[int]] = []
        self.repeated = 0
        for first, last in ranges:
            self.add_range(first, last)

    def add(self, value: int) -> None:
        self.add_range(value, value)

    def add_range(self, first: int, last: int) -> None:
        r = self._ranges
        if r and first == r[-1][1] + 1:
            r[-1][1] = max(r[-1][1], last)
        elif not r or first > r[-1][1] + 1:
            r.append([first, last])
        else:  # out of order or repeated: merge (rare, so a rebuild is fine)
            self.repeated += sum(max(0, min(last, b) - max(first, a) + 1) for a, b in r)
            merged: List[List[int]] = []
            for a, b in sorted([*r, [first, last]]):
                if merged and a <= merged[-1][1] + 1:
                    merged[-1][1] = max(merged[-1][1], b)
                else:
                    merged.append([a, b])
            self._ranges = merged

    def update(self, other: "IdSet") -> None:
        for first, last in other.ranges():
            self.add_range(first, last)
        self.repeated += other.repeated

    def ranges(self) -> List[tuple]:
        return [(a, b) for a, b in self._ranges]

    def missing(self) -> "IdSet":
        """The ids between the smallest and the largest that are not in the set."""
        return IdSet((b + 1, a2 - 1) for (_, b), (a2, _) in zip(self._ranges, self._ranges[1:]))

    def __len__(self) -> int:
        return sum(b - a + 1 for a, b in self._ranges)

    def __iter__(self) -> Iterator[int]:
        for a, b in self._ranges:
            yield from range(a, b + 1)

    def __eq__(self, other) -> bool:
        return isinstance(other, IdSet) and self._ranges == other._ranges

    def __str__(self) -> str:
        """'0-120,185-300' (one id alone as '7'; empty: '')."""
        return ",".join(f"{a}" if a == b else f"{a}-{b}" for a, b in self._ranges)

    __repr__ = __str__

    @classmethod
    def parse(cls, text: str) -> "IdSet":
        out = cls()
        for part in filter(None, (p.strip() for p in str(text or "").split(","))):
            first, _, last = part.partition("-")
            out.add_range(int(first), int(last or first))
        return out


# ---------------------------------------------------------------------- writer
class _Topic(NamedTuple):
    channel_id: int
    type_name: str
    qos: List[dict]
    type_hash: str


class BagFile(NamedTuple):
    """One file of a bag as metadata.yaml describes it, plus the interaction ids of its transitions."""
    name: str
    topics: Dict[str, _Topic]
    counts: Dict[str, int]
    start_ns: Optional[int]
    end_ns: Optional[int]
    ids: Dict[str, IdSet]  # per transition topic: '/transition', or '/env0/transition', ... (E > 1)


# What recording into a bag adds to its metadata.yaml custom_data (a string map in rosbag2).
CUSTOM_IDS = "intuphys.transition_ids"
CUSTOM_GAP = "intuphys.transition_gap"
CUSTOM_REPEATED = "intuphys.transition_ids_repeated"
CUSTOM_RECOVERED = "intuphys.recovered_files"
ID_TOPIC = "/transition"


def is_id_topic(topic: str, id_topic: Optional[str] = ID_TOPIC) -> bool:
    """`id_topic` itself or in a namespace ('/env0/transition': one of E parallel environments)."""
    return id_topic is not None and (topic == id_topic or (topic.startswith("/") and topic.endswith(id_topic)))


# Appended to a killed writer's file (summary offset 0: readers scan its records instead):
# a DataEnd without a CRC, a Footer, the closing magic.
_DATA_END = b"\x0f" + struct.pack("<QI", 4, 0)
_FOOTER = b"\x02" + struct.pack("<QQQI", 20, 0, 0, 0) + MAGIC


def _check_options(chunk_size: int, compression: str) -> None:
    if chunk_size <= 0:
        raise ValueError(f"chunk_size must be > 0 bytes, got {chunk_size}")
    if compression not in COMPRESSION:
        raise ValueError(f"compression {compression!r} is not one of {sorted(COMPRESSION)}")


class McapWriter:
    """Writes serialized (CDR) ROS 2 messages to one MCAP file in the rosbag2 layout.

    Messages are buffered into a chunk; when the chunk holds `chunk_size` bytes of
    messages (or on `flush()`), it is written and the file flushed to the OS.
    `flushed_counts` holds the per-topic counts that are on disk; `ids` the interaction
    ids of the messages on `id_topic` and on it in any namespace, per topic. The file is flock'ed while open, so that a
    second recorder can tell a live bag from one a killed recorder left.
    """

    def __init__(self, path: os.PathLike | str, *, chunk_size: int = 256 * 1024,
                 compression: str = "zstd", prefixes: Sequence[os.PathLike | str] = (),
                 ros_distro: str = "jazzy", bag_metadata: bool = False, previous: Sequence[BagFile] = (),
                 id_topic: Optional[str] = ID_TOPIC):
        _check_options(chunk_size, compression)
        self.path = pathlib.Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.chunk_size = int(chunk_size)
        self.compression = compression
        self.prefixes = list(prefixes)
        self.bag_metadata = bag_metadata
        self.previous = list(previous)  # the files of the bag before this one (a continued bag)
        self.recovered: List[str] = []  # what continuing the bag did to the files a killed recorder left
        self.id_topic = id_topic
        self.ids: Dict[str, IdSet] = {}
        # A bag's file is never overwritten: two recorders racing for one name, one loses here.
        self._file = open(self.path, "xb" if bag_metadata else "wb")
        fcntl.flock(self._file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        # The chunk size is ours (see write); mcap's own threshold is set out of reach.
        self._writer = Writer(self._file, chunk_size=2**62, compression=COMPRESSION[compression])
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._writer.add_metadata("rosbag2", {"ROS_DISTRO": ros_distro})
        self._ros_distro = ros_distro
        self._file.flush()
        self._schemas: Dict[str, int] = {}
        self._topics: Dict[str, _Topic] = {}
        self._pending = 0
        self.counts: Dict[str, int] = {}
        self.flushed_counts: Dict[str, int] = {}
        self.chunks = 0
        self.start_ns: Optional[int] = None
        self.end_ns: Optional[int] = None
        self.closed = False

    @classmethod
    def create_bag(cls, directory: os.PathLike | str, *, append: bool = False, **kwargs) -> "McapWriter":
        """A rosbag2 directory `<dir>/` holding `<dir>_0.mcap` (and metadata.yaml on close).

        A directory that a killed recorder left (its last file without summary and footer,
        metadata.yaml missing or not listing every file) is continued the rosbag2 way: each
        such file is closed where its last whole record ends (`close_truncated`), and this
        writer records into the next `<dir>_<k>.mcap`; metadata.yaml, on close, lists every
        file. A finished bag (closed cleanly: metadata.yaml lists every file, each complete)
        is refused unless `append`: a recording is never mixed with another one by accident.
        A directory with other files, or one whose file another process is writing, is
        refused (FileExistsError)."""
        _check_options(kwargs.get("chunk_size", 1), kwargs.get("compression", "zstd"))
        directory = pathlib.Path(directory)
        if directory.suffix == ".mcap":
            directory = directory.with_suffix("")
        if directory.exists() and not directory.is_dir():
            raise FileExistsError(f"{directory} exists and is not a directory")
        directory.mkdir(parents=True, exist_ok=True)
        files = bag_files(directory)
        if not files:
            if any(directory.iterdir()):
                raise FileExistsError(f"{directory} exists and is not an empty directory")
            return cls(directory / f"{directory.name}_0.mcap", bag_metadata=True, **kwargs)
        others = sorted(p.name for p in directory.iterdir()
                        if p.suffix != ".mcap" and p.name not in ("metadata.yaml", "metadata.yaml.tmp"))
        if others:
            raise FileExistsError(f"{directory} holds files that are not part of a rosbag2 MCAP bag "
                                  f"({', '.join(others[:3])}); record into another directory")
        busy = [p.name for p in files if _locked(p)]
        if busy:
            raise FileExistsError(f"{directory}: {', '.join(busy)} is being recorded by another running "
                                  "process; record into another directory")
        if not append and _finished(directory, files):
            raise FileExistsError(
                f"{directory} holds a finished recording ({', '.join(p.name for p in files)} and the "
                "metadata.yaml of a clean close); a recording is never overwritten or mixed with another "
                "run: choose another output, or append to add a file to it")
        previous, notes = [], []
        for p in files:
            if _unstarted(p):  # killed before its first record: it holds nothing
                p.unlink()
                notes.append(f"{p.name}: removed (no record in it)")
                continue
            info, dropped = close_truncated(p)
            previous.append(info)
            if dropped is not None:
                notes.append(f"{p.name}: closed after {sum(info.counts.values())} messages "
                             + (f"({dropped} bytes of an unfinished record dropped)" if dropped
                                else "(it ended on a whole record)"))
        pattern = re.compile(rf"{re.escape(directory.name)}_(\d+)\.mcap")
        used = [int(m.group(1)) for p in files if p.exists() and (m := pattern.fullmatch(p.name))]
        k = max(used, default=len(previous) - 1) + 1
        while (directory / f"{directory.name}_{k}.mcap").exists():
            k += 1
        writer = cls(directory / f"{directory.name}_{k}.mcap", bag_metadata=True, previous=previous, **kwargs)
        writer.recovered = notes
        return writer

    def add_topic(self, topic: str, type_name: str, offered_qos_profiles: Iterable[dict] = (),
                  type_hash: str = "", definition: Optional[str] = None) -> int:
        """Register a topic (once); returns its channel id. `definition` defaults to
        `message_definition(type_name)` read from the ament index."""
        if topic in self._topics:
            known = self._topics[topic]
            if known.type_name != type_name:
                raise ValueError(f"topic {topic} is recorded as {known.type_name}, not {type_name}")
            return known.channel_id
        if type_name not in self._schemas:
            text = definition if definition is not None else message_definition(type_name, self.prefixes)
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding="ros2msg", data=text.encode())
        qos = list(offered_qos_profiles)
        metadata = {"offered_qos_profiles": qos_profiles_yaml(qos), "topic_type_hash": type_hash}
        cid = self._writer.register_channel(topic=topic, message_encoding="cdr",
                                            schema_id=self._schemas[type_name], metadata=metadata)
        self._topics[topic] = _Topic(cid, type_name, qos, type_hash)
        self.counts.setdefault(topic, 0)
        return cid

    def write(self, topic: str, type_name: str, data: bytes, log_time_ns: int,
              publish_time_ns: Optional[int] = None) -> None:
        """Add one serialized message (registering the topic on first use)."""
        if self.closed:
            raise ValueError(f"{self.path}: write after close")
        cid = self.add_topic(topic, type_name)
        data = bytes(data)
        log_time_ns = int(log_time_ns)
        publish = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        self._writer.add_message(channel_id=cid, log_time=log_time_ns, data=data, publish_time=publish)
        self.counts[topic] += 1
        if is_id_topic(topic, self.id_topic):
            try:
                self.ids.setdefault(topic, IdSet()).add(interaction_id(data))
            except (ValueError, struct.error):
                pass  # not a message with a header and an id: nothing to count
        self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
        self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)
        self._pending += len(data) + 31  # + the Message record's own bytes
        if self._pending >= self.chunk_size:
            self.flush()

    def flush(self) -> None:
        """Write the chunk in progress (if it holds messages) and flush the file to the OS."""
        if self.closed:
            return
        if self._pending:
            self.chunks += 1
        self._writer.flush()
        self._pending = 0
        self.flushed_counts = dict(self.counts)

    def bag(self) -> List[BagFile]:
        """Every file of the bag, this one last (as metadata.yaml will list them)."""
        return [*self.previous, BagFile(self.path.name, dict(self._topics), dict(self.counts), self.start_ns,
                                        self.end_ns, dict(self.ids))]

    def close(self) -> None:
        """Write the last chunk, the summary and the footer; then metadata.yaml for a bag."""
        if self.closed:
            return
        if self._pending:
            self.chunks += 1
        self._writer.finish()
        self._file.close()
        self.closed = True
        self.flushed_counts = dict(self.counts)
        if self.bag_metadata:
            files = self.bag()
            custom = transition_summary(files)
            if self.recovered:
                custom[CUSTOM_RECOVERED] = "; ".join(self.recovered)
            write_bag_metadata(self.path.parent, files, self._ros_distro, custom)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def transition_summary(files: Sequence[BagFile]) -> Dict[str, str]:
    """The custom_data a bag gets: the interaction ids of its transitions (all files, and each
    file's), the ids missing between the smallest and the largest (the gap a killed recorder
    left, named), and how many ids were recorded more than once.

    With parallel environments each namespace's simulator counts its own ids, so the summary is
    per namespace: `intuphys.transition_ids.env0`, `intuphys.transition_gap.env0`,
    `intuphys.transition_ids_repeated.env0` (and `intuphys.transition_ids.env0.<file>`); the
    keys without a namespace then list them all (`env0 0-99; env1 0-40,45-99`), and the gap
    key only the namespaces with a gap ('' when none has one)."""
    topics = sorted({t for f in files for t in f.ids}) or [ID_TOPIC]
    out: Dict[str, str] = {}
    parts = {CUSTOM_IDS: [], CUSTOM_GAP: []}
    repeated = 0
    for topic in topics:
        ids = IdSet()
        for f in files:
            ids.update(f.ids.get(topic, IdSet()))
        repeated += ids.repeated
        if topic == ID_TOPIC:
            out.update({CUSTOM_IDS: str(ids), CUSTOM_GAP: str(ids.missing()), CUSTOM_REPEATED: str(ids.repeated)})
            if len(files) > 1:
                out.update({f"{CUSTOM_IDS}.{f.name}": str(f.ids.get(topic, IdSet())) for f in files})
            continue
        ns = topic[1:-len(ID_TOPIC)]  # '/env0/transition' -> 'env0'
        out.update({f"{CUSTOM_IDS}.{ns}": str(ids), f"{CUSTOM_GAP}.{ns}": str(ids.missing()),
                    f"{CUSTOM_REPEATED}.{ns}": str(ids.repeated)})
        if len(files) > 1:
            out.update({f"{CUSTOM_IDS}.{ns}.{f.name}": str(f.ids.get(topic, IdSet())) for f in files})
        parts[CUSTOM_IDS].append(f"{ns} {ids or 'none'}")
        if ids.missing():
            parts[CUSTOM_GAP].append(f"{ns} {ids.missing()}")
    if ID_TOPIC not in topics:  # namespaces only: the plain keys list them
        out.update({CUSTOM_IDS: "; ".join(parts[CUSTOM_IDS]), CUSTOM_GAP: "; ".join(parts[CUSTOM_GAP]),
                    CUSTOM_REPEATED: str(repeated)})
    return out


def write_bag_metadata(directory: pathlib.Path, files: Sequence[BagFile], ros_distro: str = "jazzy",
                       custom_data: Optional[Dict[str, str]] = None) -> pathlib.Path:
    """metadata.yaml of a rosbag2 (version 9, storage mcap) directory of `files`; written atomically."""
    def span(start, end, count):
        return ({"nanoseconds_since_epoch": start if count and start is not None else 0},
                {"nanoseconds": end - start if count and start is not None else 0})

    topics: Dict[str, _Topic] = {}
    counts: Dict[str, int] = {}
    for f in files:
        for name, t in f.topics.items():
            topics.setdefault(name, t)
            counts[name] = counts.get(name, 0) + f.counts.get(name, 0)
    total = sum(counts.values())
    starts = [f.start_ns for f in files if f.start_ns is not None and sum(f.counts.values())]
    ends = [f.end_ns for f in files if f.end_ns is not None and sum(f.counts.values())]
    start, duration = span(min(starts, default=None), max(ends, default=None), total)
    entries = []
    for f in files:
        n = sum(f.counts.values())
        f_start, f_duration = span(f.start_ns, f.end_ns, n)
        entries.append({"path": f.name, "starting_time": f_start, "duration": f_duration, "message_count": n})
    info = {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": duration,
        "starting_time": start,
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": name, "type": t.type_name, "serialization_format": "cdr",
                                "offered_qos_profiles": t.qos, "type_description_hash": t.type_hash},
             "message_count": counts.get(name, 0)}
            for name, t in topics.items()],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.name for f in files],
        "files": entries,
        "custom_data": {str(k): str(v) for k, v in (custom_data or {}).items()},
        "ros_distro": ros_distro,
    }
    path = directory / "metadata.yaml"
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
    tmp.replace(path)
    return path


def default_bag_name(now: Optional[datetime.datetime] = None) -> str:
    now = now or datetime.datetime.now()
    return now.strftime("recording-%Y%m%d-%H%M%S")


def new_bag_directory(parent: os.PathLike | str, now: Optional[datetime.datetime] = None) -> pathlib.Path:
    """Create and return an empty `<parent>/recording-<date>-<time>[-<n>]`: mkdir is atomic, so
    two recorders started in the same second get two directories, never one bag."""
    parent = pathlib.Path(parent)
    parent.mkdir(parents=True, exist_ok=True)
    name = default_bag_name(now)
    for n in range(1, 10_000):
        path = parent / (name if n == 1 else f"{name}-{n}")
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
    raise FileExistsError(f"{parent}: no free name {name}-<n> for a new recording")


# ----------------------------------------------------------- continuing a bag
def bag_files(directory: os.PathLike | str) -> List[pathlib.Path]:
    """The .mcap files of a bag directory in recording order (by the `_<k>` rosbag2 gives them,
    not by name: `_10` comes after `_9`)."""
    def key(p: pathlib.Path):
        m = re.search(r"_(\d+)\.mcap$", p.name)
        return (0, int(m.group(1)), p.name) if m else (1, 0, p.name)

    return sorted((p for p in pathlib.Path(directory).glob("*.mcap") if p.is_file()), key=key)


def _locked(path: pathlib.Path) -> bool:
    with open(path, "rb") as f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(f.fileno(), fcntl.LOCK_UN)
    return False


def _complete(path: pathlib.Path) -> bool:
    """Ends with a footer and the closing magic (what a clean close writes last)."""
    size = path.stat().st_size
    if size < len(MAGIC) + 29 + len(MAGIC):
        return False
    with open(path, "rb") as f:
        f.seek(size - 29 - len(MAGIC))
        tail = f.read()
    return tail[:9] == b"\x02" + struct.pack("<Q", 20) and tail[-len(MAGIC):] == MAGIC


def _finished(directory: pathlib.Path, files: Sequence[pathlib.Path]) -> bool:
    meta = directory / "metadata.yaml"
    if not meta.is_file():
        return False
    try:
        listed = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]["relative_file_paths"]
    except (yaml.YAMLError, KeyError, TypeError):
        return False
    return ({pathlib.PurePath(p).name for p in listed} == {p.name for p in files}
            and all(_complete(p) for p in files))


def _unstarted(path: pathlib.Path) -> bool:
    """A file a writer was killed in before its header record was whole: nothing to recover."""
    with open(path, "rb") as f:
        head = f.read(len(MAGIC) + 9)
        if len(head) < len(MAGIC) + 9:
            return MAGIC.startswith(head[:len(MAGIC)])
        if head[:len(MAGIC)] != MAGIC or head[len(MAGIC)] != 0x01:
            return False
        (length,) = struct.unpack("<Q", head[len(MAGIC) + 1:])
        return len(MAGIC) + 9 + length > path.stat().st_size


def close_truncated(path: os.PathLike | str, id_topic: str = ID_TOPIC) -> tuple:
    """Read an MCAP file through; if a killed writer left it without summary and footer, cut it
    where its last whole record ends and append a DataEnd and a Footer (summary offset 0, so
    readers such as rosbags and mcap scan its records). Returns (BagFile, bytes dropped, or
    None if the file was already complete). A file damaged before its end (not merely cut
    short) raises McapError and is left as it is."""
    path = pathlib.Path(path)
    scan = _Scan(path, None)
    counts: Dict[str, int] = {}
    topics: Dict[str, _Topic] = {}
    ids: Dict[str, IdSet] = {}
    start = end = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedMcapWarning)
        for channel, schema, m in scan:
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic not in topics:
                qos = yaml.safe_load(channel.metadata.get("offered_qos_profiles", "") or "[]") or []
                topics[channel.topic] = _Topic(channel.id, schema.name if schema else "", qos,
                                               channel.metadata.get("topic_type_hash", ""))
            if is_id_topic(channel.topic, id_topic):
                try:
                    ids.setdefault(channel.topic, IdSet()).add(interaction_id(m.data))
                except (ValueError, struct.error):
                    pass
            start = m.log_time if start is None else min(start, m.log_time)
            end = m.log_time if end is None else max(end, m.log_time)
    # Topics registered but without a message in the readable part still belong in the metadata.
    for cid, channel in scan.channels.items():
        if channel.topic not in topics:
            schema = scan.schemas.get(channel.schema_id)
            qos = yaml.safe_load(channel.metadata.get("offered_qos_profiles", "") or "[]") or []
            topics[channel.topic] = _Topic(cid, schema.name if schema else "", qos,
                                           channel.metadata.get("topic_type_hash", ""))
            counts.setdefault(channel.topic, 0)
    info = BagFile(path.name, topics, counts, start, end, ids)
    if scan.complete:
        return info, None
    if not scan.cut_short:
        raise McapError(f"{path}: damaged before its end ({scan.damage}), not merely cut short by a killed "
                        "writer; left as it is")
    cut = scan.data_end_at if scan.data_end_at is not None else scan.good_end
    dropped = scan.size - cut
    with open(path, "r+b") as f:
        f.truncate(cut)
        f.seek(cut)
        f.write((b"" if scan.data_end_at is not None else _DATA_END) + _FOOTER)
        f.flush()
        os.fsync(f.fileno())
    return info, dropped


# ---------------------------------------------------------------------- reader
def _files(path: pathlib.Path) -> List[pathlib.Path]:
    if not path.is_dir():
        return [path]
    present = bag_files(path)
    meta = path / "metadata.yaml"
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            names = [pathlib.PurePath(p).name for p in info["relative_file_paths"]]
        except (yaml.YAMLError, KeyError, TypeError) as err:
            raise McapError(f"{meta}: not a rosbag2 metadata file ({err})") from None
        if info.get("storage_identifier", "mcap") != "mcap":
            raise McapError(f"{meta}: storage {info.get('storage_identifier')!r} is not mcap")
        listed = [path / n for n in names]
        # A recorder killed while it appended to a finished bag leaves a file the (older)
        # metadata.yaml does not list yet: it holds messages of the same recording.
        return listed + [p for p in present if p not in listed]
    if not present:
        raise McapError(f"{path}: a directory without metadata.yaml or any .mcap file")
    return present


def read_messages(path: os.PathLike | str, topics: Optional[Iterable[str] | Callable[[str], bool]] = None,
                  ) -> Iterator[RecordedMessage]:
    """Yield RecordedMessage(topic, type_name, log_time_ns, data) in file order from a .mcap
    file or a rosbag2 directory (every file of it, in recording order); `topics` filters by
    name ('/transition' or 'transition'), or is a test of the topic name (every namespace's
    transition topic: `is_transition_topic`)."""
    wanted = None
    if callable(topics):
        wanted = topics
    elif topics is not None:
        wanted = set()
        for t in topics:
            wanted |= {t, t if t.startswith("/") else "/" + t}
    for file in _files(pathlib.Path(path)):
        for channel, schema, record in _Scan(file, wanted):
            yield RecordedMessage(channel.topic, schema.name if schema else "", record.log_time, bytes(record.data))


class _Scan:
    """One pass over the records of an MCAP file with mcap's non-seeking StreamReader, yielding
    (channel, schema, Message) of the `wanted` topics (None: all). A file without its footer
    yields its readable prefix and warns once (TruncatedMcapWarning); afterwards `complete`,
    `good_end` (where the last whole record ends), `data_end_at` (after a DataEnd record),
    `cut_short` (the first bad record runs past the end of the file: a killed writer) and
    `damage` say how the file ended."""

    def __init__(self, path: pathlib.Path, wanted: Optional[set]):
        self.path, self.wanted = path, wanted
        self.schemas: Dict[int, Schema] = {}
        self.channels: Dict[int, Channel] = {}
        self.complete = self.cut_short = False
        self.good_end = len(MAGIC)
        self.data_end_at: Optional[int] = None
        self.damage: Optional[str] = None
        self.size = 0

    def __iter__(self) -> Iterator[tuple]:
        path = self.path
        try:
            self.size = size = path.stat().st_size
            f = open(path, "rb")
        except OSError as err:
            raise McapError(f"{path}: cannot open: {err.strerror}") from None
        with f:
            head = f.read(len(MAGIC))
            if not head:
                raise McapError(f"{path}: empty file, not an MCAP recording")
            if head != MAGIC:
                raise McapError(f"{path}: not an MCAP file (starts with {head!r}, expected {MAGIC!r})")
            f.seek(0)
            reader = StreamReader(f, validate_crcs=True, record_size_limit=max(size, 1))
            header_seen = False
            count = 0
            records = reader.records
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    break
                except Exception as err:  # noqa: BLE001 - any damage ends the readable prefix
                    if not header_seen:
                        raise McapError(f"{path}: damaged MCAP header ({type(err).__name__}: {err})") from None
                    self.damage = (f"{type(err).__name__}{': ' + str(err) if str(err) else ''} "
                                   f"near byte {f.tell()} of {size}")
                    f.seek(self.good_end)
                    opcode_and_length = f.read(9)
                    self.cut_short = (len(opcode_and_length) < 9 or self.good_end + 9
                                      + struct.unpack("<Q", opcode_and_length[1:])[0] > size)
                    break
                self.good_end = f.tell()
                if isinstance(record, Header):
                    header_seen = True
                    if record.profile != PROFILE:
                        raise McapError(f"{path}: MCAP profile {record.profile!r}, expected {PROFILE!r} "
                                        f"(not a ROS 2 recording; written by {record.library!r})")
                elif isinstance(record, Schema):
                    if record.encoding not in ("ros2msg", "ros2idl"):
                        raise McapError(f"{path}: schema {record.name!r} has encoding {record.encoding!r}, "
                                        "expected 'ros2msg' or 'ros2idl'")
                    self.schemas[record.id] = record
                elif isinstance(record, Channel):
                    if record.message_encoding != "cdr":
                        raise McapError(f"{path}: channel {record.topic!r} has message encoding "
                                        f"{record.message_encoding!r}, expected 'cdr'")
                    self.channels[record.id] = record
                elif isinstance(record, Message):
                    channel = self.channels.get(record.channel_id)
                    if channel is None:
                        raise McapError(f"{path}: message on unknown channel {record.channel_id} (corrupt file)")
                    if self.wanted is not None and not (self.wanted(channel.topic) if callable(self.wanted)
                                                        else channel.topic in self.wanted):
                        continue
                    count += 1
                    yield channel, self.schemas.get(channel.schema_id), record
                elif isinstance(record, DataEnd):
                    self.data_end_at = self.data_end_at or f.tell()
                elif isinstance(record, Footer):
                    self.complete = True
            if not header_seen:
                raise McapError(f"{path}: no MCAP header record (truncated before any data)")
            if not self.complete:
                why = self.damage or f"ends after {size} bytes without summary and footer"
                warnings.warn(TruncatedMcapWarning(
                    f"{path}: truncated or damaged MCAP file ({why}); recovered {count} messages "
                    "from the readable prefix"), stacklevel=3)


def is_transition_topic(topic: str) -> bool:
    """/transition, or an environment's /env<k>/transition (experiment --envs E > 1)."""
    return topic == "/transition" or re.fullmatch(r"/env[0-9]+/transition", topic) is not None


def topic_counts(path: os.PathLike | str) -> Dict[str, int]:
    """Messages per topic (read through, so it works on truncated files too)."""
    counts: Dict[str, int] = {}
    for m in read_messages(path):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    return counts


def ros_messages(path: os.PathLike | str, topics: Optional[Iterable[str]] = None):
    """Yield (topic, message, log_time_ns) with the messages deserialized by rclpy (imported
    here, not at module load): e.g. ros_messages(bag, ["transition"]) for offline training."""
    import importlib

    from rclpy.serialization import deserialize_message

    classes = {}
    for m in read_messages(path, topics):
        if m.type_name not in classes:
            pkg, _, name = m.type_name.split("/")
            classes[m.type_name] = getattr(importlib.import_module(f"{pkg}.msg"), name)
        yield m.topic, deserialize_message(m.data, classes[m.type_name]), m.log_time_ns


__all__ = ["McapError", "TruncatedMcapWarning", "DefinitionNotFound", "RecordedMessage", "McapWriter",
           "BagFile", "IdSet", "interaction_id", "is_id_topic", "message_definition", "qos_profile", "qos_profiles_yaml",
           "read_messages", "topic_counts", "ros_messages", "write_bag_metadata", "transition_summary",
           "default_bag_name", "new_bag_directory", "bag_files", "close_truncated"]
