"""Transition and SceneState to and from their CDR bytes, without a Python object per field.

rclpy converts an ObjectState[] field by field through the generated classes' checked setters: on
this machine a Transition of 8 spheres took about 190 us to publish and 240 us to take, a
SceneState 80 us and 97 us, against about 20 us each here. Those two messages go out once per
interaction per environment and are read by three nodes each (issue 40's profile), so the simulator
publishes these bytes and the learners take them raw and decode them here.

The bytes are what rclpy's serialize_message writes (XCDR1 little-endian, the rmw_fastrtps wire
format), padding zeroed where rclpy leaves whatever was in memory; tests/sim/test_cdr.py checks both
ways against rclpy, so the recording, `ros2 topic echo`
and Foxglove see the same messages. Decoding gives a message-like object whose ObjectState[] is an
ObjectStates (ids and one float64 block) that conversions.arrays reads without a loop; header and
command are real messages, so they can be copied into other messages. Bytes that are not a whole
message of the type raise CdrError (a ValueError) with what was wrong; other encapsulations (big
endian) go through rclpy's own deserialization.

No rclpy here (message classes and rclpy.serialization only).
"""
from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Vector3
from std_msgs.msg import Header

from intuphys_msgs.msg import ForceCommand, ObjectState, SceneState, Transition

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian, no options
_U32, _I32, _U64, _F64 = struct.Struct("<I"), struct.Struct("<i"), struct.Struct("<Q"), struct.Struct("<d")
_STAMP = struct.Struct("<iI")
_COMMAND = struct.Struct("<QIII")  # interaction_id, focus, relation, action (8-aligned start)
_OBJECT = struct.Struct("<11d")  # position, velocity, initial_position [3] each, radius, mass
_V3 = struct.Struct("<3d")
_BOOL = struct.Struct("<B")
OBJECT_FIELDS = 11
_RECORD = np.dtype([("id", "<u4"), ("pad", "<u4"), ("values", "<f8", (OBJECT_FIELDS,))])  # 8-aligned ObjectState
MIN_OBJECT_BYTES = 4 + 8 * OBJECT_FIELDS  # an ObjectState with no padding


class CdrError(ValueError):
    """Bytes that are not one whole message of the expected type."""


class ObjectStates(Sequence):
    """A decoded ObjectState[]: ids [N] and values [N, 11] (position, velocity, initial_position, radius,
    mass, in m, m/s, m, m, kg). Indexing builds an ObjectState message (the slow path, for code that
    wants one); conversions.arrays takes as_arrays()."""

    __slots__ = ("ids", "values")

    def __init__(self, ids: tuple, values: np.ndarray):
        self.ids, self.values = ids, values  # values: [N, 11]

    def __len__(self) -> int:
        return len(self.ids)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        v = self.values[k]
        return ObjectState(id=self.ids[k], position=Point(x=v[0], y=v[1], z=v[2]),
                           velocity=Vector3(x=v[3], y=v[4], z=v[5]),
                           initial_position=Point(x=v[6], y=v[7], z=v[8]), radius=v[9], mass=v[10])

    def as_arrays(self) -> dict[str, np.ndarray]:
        v = self.values
        return {"position": v[:, 0:3].copy(), "velocity": v[:, 3:6].copy(), "initial_position": v[:, 6:9].copy(),
                "radius": v[:, 9].copy(), "mass": v[:, 10].copy()}  # [N, 3] x 3, [N] x 2


class DecodedTransition:
    """A Transition taken raw: the same fields; before / after are ObjectStates."""

    __slots__ = ("header", "interaction_id", "episode", "command", "before", "after", "reset")

    def to_message(self) -> Transition:
        return Transition(header=self.header, interaction_id=self.interaction_id, episode=self.episode,
                          command=self.command, before=list(self.before), after=list(self.after), reset=self.reset)


class DecodedSceneState:
    """A SceneState taken raw: the same fields; objects is an ObjectStates."""

    __slots__ = ("header", "interaction_id", "episode", "scene", "mode", "max_force", "rejected_commands", "objects")

    def to_message(self) -> SceneState:
        return SceneState(header=self.header, interaction_id=self.interaction_id, episode=self.episode,
                          scene=self.scene, mode=self.mode, max_force=self.max_force,
                          rejected_commands=self.rejected_commands, objects=list(self.objects))


# -- writing -------------------------------------------------------------------------------------

class _Writer:
    def __init__(self):
        self.buf = bytearray(ENCAPSULATION)

    def align(self, n: int) -> None:
        self.buf += b"\0" * (-(len(self.buf) - 4) % n)  # alignment counts from after the encapsulation

    def put(self, fmt: struct.Struct, align: int, *values) -> None:
        self.align(align)
        self.buf += fmt.pack(*values)

    def string(self, s: str) -> None:
        data = s.encode()
        self.put(_U32, 4, len(data) + 1)
        self.buf += data + b"\0"

    def header(self, stamp: tuple[int, int], frame_id: str) -> None:
        self.put(_STAMP, 4, *stamp)
        self.string(frame_id)

    def objects(self, ids, values: np.ndarray) -> None:
        self.put(_U32, 4, len(ids))
        rows = np.ascontiguousarray(values, dtype="<f8")  # [N, 11]
        for k, i in enumerate(ids):
            self.put(_U32, 4, int(i))
            self.align(8)
            self.buf += rows[k].tobytes()


def object_values(position, velocity, initial_position, radii, masses) -> np.ndarray:
    """The [N, 11] block of ObjectState[] from arrays [N, 3] x 3 and [N] x 2."""
    return np.concatenate([np.asarray(position, np.float64), np.asarray(velocity, np.float64),
                           np.asarray(initial_position, np.float64), np.asarray(radii, np.float64)[:, None],
                           np.asarray(masses, np.float64)[:, None]], axis=1)  # [N, 11]


def encode_transition(stamp: tuple[int, int], frame_id: str, interaction_id: int, episode: int,
                      command: ForceCommand, before: np.ndarray, after: np.ndarray, reset: bool) -> bytes:
    """A Transition's bytes; before / after are [N, 11] blocks (object_values), ids 0..N-1."""
    w = _Writer()
    w.header(stamp, frame_id)
    w.put(_U64, 8, interaction_id)
    w.put(_U64, 8, episode)
    s = command.header.stamp
    w.header((s.sec, s.nanosec), command.header.frame_id)
    w.put(_COMMAND, 8, command.interaction_id, command.focus, command.relation, command.action)
    f = command.force
    w.put(_V3, 8, f.x, f.y, f.z)
    w.objects(range(len(before)), before)
    w.objects(range(len(after)), after)
    w.buf += b"\x01" if reset else b"\x00"
    return bytes(w.buf)


def encode_scene_state(stamp: tuple[int, int], frame_id: str, interaction_id: int, episode: int, scene: str,
                       mode: str, max_force: float, rejected_commands: int, objects: np.ndarray) -> bytes:
    """A SceneState's bytes; objects is an [N, 11] block (object_values), ids 0..N-1."""
    w = _Writer()
    w.header(stamp, frame_id)
    w.put(_U64, 8, interaction_id)
    w.put(_U64, 8, episode)
    w.string(scene)
    w.string(mode)
    w.put(_F64, 8, max_force)
    w.put(_U64, 8, rejected_commands)
    w.objects(range(len(objects)), objects)
    return bytes(w.buf)


# -- reading -------------------------------------------------------------------------------------

class _Reader:
    def __init__(self, data: bytes, what: str):
        self.data, self.what, self.pos = memoryview(data), what, 4
        if len(data) < 4:
            raise CdrError(f"{what}: {len(data)} bytes, not even the 4-byte encapsulation header")

    def align(self, n: int) -> None:
        self.pos += -(self.pos - 4) % n

    def get(self, fmt: struct.Struct, align: int):
        self.align(align)
        try:
            values = fmt.unpack_from(self.data, self.pos)
        except struct.error:
            raise CdrError(f"{self.what}: the bytes end at {len(self.data)}, inside a field at {self.pos}") from None
        self.pos += fmt.size
        return values

    def string(self, field: str) -> str:
        (n,) = self.get(_U32, 4)
        raw = bytes(self.data[self.pos:self.pos + n])
        if n == 0 or len(raw) != n or raw[-1] != 0:
            raise CdrError(f"{self.what}: string {field} of {n} bytes is cut short or not NUL-terminated")
        self.pos += n
        try:
            return raw[:-1].decode()
        except UnicodeDecodeError as err:
            raise CdrError(f"{self.what}: string {field} is not UTF-8 ({err})") from None

    def header(self, field: str) -> Header:
        sec, nanosec = self.get(_STAMP, 4)
        return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=self.string(f"{field}.frame_id"))

    def objects(self, field: str) -> ObjectStates:
        (n,) = self.get(_U32, 4)
        if n * MIN_OBJECT_BYTES > len(self.data) - self.pos:
            raise CdrError(f"{self.what}: {field} says {n} objects but only {len(self.data) - self.pos} bytes follow")
        ids, values = [], np.empty((n, OBJECT_FIELDS))  # values: [N, 11]
        k = 0
        if n and (self.pos - 4) % 8 == 4:  # the first id ends 8-aligned: no padding before its numbers
            ids.append(self.get(_U32, 4)[0])
            values[0] = self.get(_OBJECT, 8)
            k = 1
        # From an 8-aligned id on, every ObjectState is id, 4 bytes of padding, 11 float64: 96 bytes.
        rest = n - k
        if rest:
            if self.pos + rest * _RECORD.itemsize > len(self.data):
                raise CdrError(f"{self.what}: the bytes end at {len(self.data)}, inside {field}")
            block = np.frombuffer(self.data, _RECORD, rest, self.pos)  # [N - k]
            ids.extend(block["id"].tolist())
            values[k:] = block["values"]
            self.pos += rest * _RECORD.itemsize
        return ObjectStates(tuple(ids), values)

    def end(self) -> None:
        # rmw pads a message to a multiple of 4 bytes (padding bytes are not zeroed); more is not this type.
        if len(self.data) - self.pos > 3:
            raise CdrError(f"{self.what}: {len(self.data) - self.pos} bytes left over after the message")


def _foreign(data: bytes) -> bool:
    return bytes(data[:2]) != ENCAPSULATION[:2]


def _decode(data: bytes, msg_type, what: str, out, rest):
    """The fields both messages start with (header, interaction_id, episode), then `rest(reader, out)`, then the
    end; another encapsulation (big endian) goes to rclpy's own deserialization."""
    if _foreign(data) and len(data) >= 4:
        return _rclpy_decode(data, msg_type)
    r = _Reader(data, what)
    out.header = r.header("header")
    (out.interaction_id,) = r.get(_U64, 8)
    (out.episode,) = r.get(_U64, 8)
    rest(r, out)
    r.end()
    return out


def _transition_rest(r: _Reader, m: DecodedTransition) -> None:
    ch = r.header("command.header")
    cid, focus, relation, action = r.get(_COMMAND, 8)
    fx, fy, fz = r.get(_V3, 8)
    m.command = ForceCommand(header=ch, interaction_id=cid, focus=focus, relation=relation, action=action,
                             force=Vector3(x=fx, y=fy, z=fz))
    m.before, m.after = r.objects("before"), r.objects("after")
    (flag,) = r.get(_BOOL, 1)
    if flag > 1:
        raise CdrError(f"transition: reset is byte {flag}, not a bool (0 or 1)")
    m.reset = bool(flag)


def _scene_state_rest(r: _Reader, m: DecodedSceneState) -> None:
    m.scene, m.mode = r.string("scene"), r.string("mode")
    (m.max_force,) = r.get(_F64, 8)
    (m.rejected_commands,) = r.get(_U64, 8)
    m.objects = r.objects("objects")


def decode_transition(data: bytes):
    """A Transition from its bytes: a DecodedTransition (or, for another encapsulation, rclpy's Transition)."""
    return _decode(data, Transition, "transition", DecodedTransition(), _transition_rest)


def decode_scene_state(data: bytes):
    """A SceneState from its bytes: a DecodedSceneState (or, for another encapsulation, rclpy's SceneState)."""
    return _decode(data, SceneState, "scene_state", DecodedSceneState(), _scene_state_rest)


def _rclpy_decode(data: bytes, msg_type):
    from rclpy.serialization import deserialize_message

    try:
        return deserialize_message(data, msg_type)
    except Exception as err:  # rclpy raises its own error types for bytes it cannot read
        raise CdrError(f"{msg_type.__name__}: not a message of this type ({err})") from None
