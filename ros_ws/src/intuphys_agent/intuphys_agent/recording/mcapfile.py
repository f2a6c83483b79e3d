"""The MCAP file as the recorder writes it and the readers scan it: profile, magic, compression, the
records that close a file, the errors, and one pass over a file that may have been cut short."""
from __future__ import annotations

import pathlib
import struct
import warnings
from typing import Dict, Iterator, List, NamedTuple, Optional

from mcap.records import Channel, DataEnd, Footer, Header, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType

from .ids import IdSet

PROFILE = "ros2"


LIBRARY = "intuphys recording (mcap-python)"


MAGIC = b"\x89MCAP0\r\n"


COMPRESSION = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}


class McapError(ValueError):
    """A file that is not a readable ros2 MCAP recording; the message names the file."""


class TruncatedMcapWarning(UserWarning):
    """A recording without its summary (writer killed): only its readable prefix was used."""


class RecordedMessage(NamedTuple):
    topic: str
    type_name: str
    log_time_ns: int
    data: bytes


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


# Appended to a killed writer's file (summary offset 0: readers scan its records instead):
# a DataEnd without a CRC, a Footer, the closing magic.
_DATA_END = b"\x0f" + struct.pack("<QI", 4, 0)


_FOOTER = b"\x02" + struct.pack("<QQQI", 20, 0, 0, 0) + MAGIC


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
