"""A rosbag2 directory: its metadata.yaml, a new folder's name, the files of a bag, and closing the
file a killed recorder left so that a restarted one continues the bag."""
from __future__ import annotations

import datetime
import fcntl
import os
import pathlib
import re
import struct
import warnings
from typing import Dict, List, Optional, Sequence

import yaml

from .ids import CUSTOM_GAP, CUSTOM_IDS, CUSTOM_REPEATED, ID_TOPIC, IdSet, interaction_id, is_id_topic
from .mcapfile import _DATA_END, _FOOTER, MAGIC, BagFile, McapError, TruncatedMcapWarning, _Scan, _Topic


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
