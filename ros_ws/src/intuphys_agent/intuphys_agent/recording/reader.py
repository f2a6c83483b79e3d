"""Reading a recording back: the messages of a bag (its files in order, a truncated file read
through to its last whole chunk, with a warning), per-topic counts, and decoded ROS messages."""
from __future__ import annotations

import os
import pathlib
from typing import Callable, Dict, Iterable, Iterator, List, Optional

import yaml

from .bag import bag_files
from .mcapfile import McapError, RecordedMessage, _Scan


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
