"""Interaction ids in a recording: read from a Transition's CDR bytes, summed up as ranges, and the
bag metadata keys that name them and their gaps."""
from __future__ import annotations

import re
import struct
from typing import Iterable, Iterator, List, Optional, Sequence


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


# What recording into a bag adds to its metadata.yaml custom_data (a string map in rosbag2).
CUSTOM_IDS = "intuphys.transition_ids"


CUSTOM_GAP = "intuphys.transition_gap"


CUSTOM_REPEATED = "intuphys.transition_ids_repeated"


CUSTOM_RECOVERED = "intuphys.recovered_files"


ID_TOPIC = "/transition"


def is_id_topic(topic: str, id_topic: Optional[str] = ID_TOPIC) -> bool:
    """`id_topic` itself or in a namespace ('/env0/transition': one of E parallel environments)."""
    return id_topic is not None and (topic == id_topic or (topic.startswith("/") and topic.endswith(id_topic)))


def is_transition_topic(topic: str) -> bool:
    """/transition, or an environment's /env<k>/transition (experiment --envs E > 1)."""
    return topic == "/transition" or re.fullmatch(r"/env[0-9]+/transition", topic) is not None
