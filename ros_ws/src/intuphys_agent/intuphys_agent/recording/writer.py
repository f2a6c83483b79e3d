"""The MCAP writer of the recorder: serialized messages in, one rosbag2 file out (chunks, zstd,
schemas, channels with their QoS), flushed so a killed recorder leaves a readable file."""
from __future__ import annotations

import fcntl
import os
import pathlib
import re
import struct
from typing import Dict, Iterable, List, Optional, Sequence

from mcap.writer import Writer

from .bag import _finished, _locked, _unstarted, bag_files, close_truncated, transition_summary, write_bag_metadata
from .ids import CUSTOM_RECOVERED, ID_TOPIC, IdSet, interaction_id, is_id_topic
from .mcapfile import COMPRESSION, LIBRARY, PROFILE, BagFile, _Topic
from .schemas import message_definition, qos_profiles_yaml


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
