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
  for a bag directory (`McapWriter.create_bag`), ``metadata.yaml`` (rosbag2 version 9).

Reading: `read_messages(path, topics)` yields `RecordedMessage(topic, type_name,
log_time_ns, data)` (data = the CDR bytes) from a .mcap file or a bag directory.
A truncated file gives its readable prefix and one `TruncatedMcapWarning`; an empty,
corrupt or foreign file (not MCAP, profile not ros2, encoding not cdr) raises
`McapError` naming the file and what is wrong.

This module does not import rclpy (`ros_messages` imports it when called).
"""
from __future__ import annotations

import datetime
import json
import os
import pathlib
import re
import warnings
from typing import Dict, Iterable, Iterator, List, NamedTuple, Optional, Sequence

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


# ---------------------------------------------------------------------- writer
class _Topic(NamedTuple):
    channel_id: int
    type_name: str
    qos: List[dict]
    type_hash: str


def _check_options(chunk_size: int, compression: str) -> None:
    if chunk_size <= 0:
        raise ValueError(f"chunk_size must be > 0 bytes, got {chunk_size}")
    if compression not in COMPRESSION:
        raise ValueError(f"compression {compression!r} is not one of {sorted(COMPRESSION)}")


class McapWriter:
    """Writes serialized (CDR) ROS 2 messages to one MCAP file in the rosbag2 layout.

    Messages are buffered into a chunk; when the chunk holds `chunk_size` bytes of
    messages (or on `flush()`), it is written and the file flushed to the OS.
    `flushed_counts` holds the per-topic counts that are on disk.
    """

    def __init__(self, path: os.PathLike | str, *, chunk_size: int = 256 * 1024,
                 compression: str = "zstd", prefixes: Sequence[os.PathLike | str] = (),
                 ros_distro: str = "jazzy", bag_metadata: bool = False):
        _check_options(chunk_size, compression)
        self.path = pathlib.Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.chunk_size = int(chunk_size)
        self.compression = compression
        self.prefixes = list(prefixes)
        self.bag_metadata = bag_metadata
        self._file = open(self.path, "wb")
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
    def create_bag(cls, directory: os.PathLike | str, **kwargs) -> "McapWriter":
        """A rosbag2 directory `<dir>/` holding `<dir>_0.mcap` (and metadata.yaml on close).
        Refuses a directory that exists and is not empty, as `ros2 bag record` does."""
        _check_options(kwargs.get("chunk_size", 1), kwargs.get("compression", "zstd"))
        directory = pathlib.Path(directory)
        if directory.suffix == ".mcap":
            directory = directory.with_suffix("")
        if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
            raise FileExistsError(f"{directory} exists and is not an empty directory")
        directory.mkdir(parents=True, exist_ok=True)
        return cls(directory / f"{directory.name}_0.mcap", bag_metadata=True, **kwargs)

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
            write_bag_metadata(self.path.parent, [self.path.name], self._topics, self.counts,
                               self.start_ns, self.end_ns, self._ros_distro)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def write_bag_metadata(directory: pathlib.Path, files: List[str], topics: Dict[str, _Topic],
                       counts: Dict[str, int], start_ns: Optional[int], end_ns: Optional[int],
                       ros_distro: str = "jazzy") -> pathlib.Path:
    """metadata.yaml of a rosbag2 (version 9, storage mcap) directory; written atomically."""
    total = sum(counts.values())
    start = start_ns or 0
    duration = (end_ns - start_ns) if total and start_ns is not None else 0
    info = {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": name, "type": t.type_name, "serialization_format": "cdr",
                                "offered_qos_profiles": t.qos, "type_description_hash": t.type_hash},
             "message_count": counts.get(name, 0)}
            for name, t in topics.items()],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": list(files),
        "files": [{"path": f, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": total} for f in files],
        "custom_data": {},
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


# ---------------------------------------------------------------------- reader
def _files(path: pathlib.Path) -> List[pathlib.Path]:
    if not path.is_dir():
        return [path]
    meta = path / "metadata.yaml"
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            names = [pathlib.PurePath(p).name for p in info["relative_file_paths"]]
        except (yaml.YAMLError, KeyError, TypeError) as err:
            raise McapError(f"{meta}: not a rosbag2 metadata file ({err})") from None
        if info.get("storage_identifier", "mcap") != "mcap":
            raise McapError(f"{meta}: storage {info.get('storage_identifier')!r} is not mcap")
        return [path / n for n in names]
    found = sorted(path.glob("*.mcap"))
    if not found:
        raise McapError(f"{path}: a directory without metadata.yaml or any .mcap file")
    return found


def read_messages(path: os.PathLike | str, topics: Optional[Iterable[str]] = None,
                  ) -> Iterator[RecordedMessage]:
    """Yield RecordedMessage(topic, type_name, log_time_ns, data) in file order from a .mcap
    file or a rosbag2 directory; `topics` filters by name ('/transition' or 'transition')."""
    wanted = None
    if topics is not None:
        wanted = set()
        for t in topics:
            wanted |= {t, t if t.startswith("/") else "/" + t}
    for file in _files(pathlib.Path(path)):
        yield from _read_file(file, wanted)


def _read_file(path: pathlib.Path, wanted: Optional[set]) -> Iterator[RecordedMessage]:
    try:
        size = path.stat().st_size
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
        schemas: Dict[int, Schema] = {}
        channels: Dict[int, Channel] = {}
        header_seen = complete = False
        count = 0
        damage = None
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except Exception as err:  # noqa: BLE001 - any damage ends the readable prefix
                if not header_seen:
                    raise McapError(f"{path}: damaged MCAP header ({type(err).__name__}: {err})") from None
                damage = f"{type(err).__name__}{': ' + str(err) if str(err) else ''} near byte {f.tell()} of {size}"
                break
            if isinstance(record, Header):
                header_seen = True
                if record.profile != PROFILE:
                    raise McapError(f"{path}: MCAP profile {record.profile!r}, expected {PROFILE!r} "
                                    f"(not a ROS 2 recording; written by {record.library!r})")
            elif isinstance(record, Schema):
                if record.encoding not in ("ros2msg", "ros2idl"):
                    raise McapError(f"{path}: schema {record.name!r} has encoding {record.encoding!r}, "
                                    "expected 'ros2msg' or 'ros2idl'")
                schemas[record.id] = record
            elif isinstance(record, Channel):
                if record.message_encoding != "cdr":
                    raise McapError(f"{path}: channel {record.topic!r} has message encoding "
                                    f"{record.message_encoding!r}, expected 'cdr'")
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    raise McapError(f"{path}: message on unknown channel {record.channel_id} (corrupt file)")
                if wanted is not None and channel.topic not in wanted:
                    continue
                schema = schemas.get(channel.schema_id)
                count += 1
                yield RecordedMessage(channel.topic, schema.name if schema else "", record.log_time,
                                      bytes(record.data))
            elif isinstance(record, (DataEnd, Footer)):
                complete = complete or isinstance(record, Footer)
        if not header_seen:
            raise McapError(f"{path}: no MCAP header record (truncated before any data)")
        if not complete:
            why = damage or f"ends after {size} bytes without summary and footer"
            warnings.warn(TruncatedMcapWarning(
                f"{path}: truncated or damaged MCAP file ({why}); recovered {count} messages "
                "from the readable prefix"), stacklevel=3)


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
           "message_definition", "qos_profile", "qos_profiles_yaml", "read_messages", "topic_counts",
           "ros_messages", "write_bag_metadata", "default_bag_name"]
