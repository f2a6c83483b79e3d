"""plumbing.cdr against rclpy's own serialization: the bytes the simulator publishes are messages every
ROS tool reads, and what the learners decode is what rclpy would have given them."""
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from intuphys_msgs.msg import ForceCommand, SceneState, Transition
from intuphys_sim.plumbing import cdr
from intuphys_sim.plumbing.conversions import arrays, object_states
from intuphys_sim.plumbing.validation import ids

# Frame ids of every length mod 8 move the ObjectState[] to every alignment (the first record may have
# no padding before its numbers); 0, 1, 2 and 8 spheres.
FRAMES = ["", "w", "wo", "wor", "worl", "world", "env0/wo", "env0/wor"]


def sample(n: int, frame: str, command_frame: str, rng):
    blocks = rng.normal(size=(4, n, 3))  # before pos, vel; after pos; initial  [4, N, 3]
    radii, masses = rng.random(n), rng.random(n)
    cmd = ForceCommand(interaction_id=41, focus=1, relation=0, action=26)
    cmd.header.stamp.sec, cmd.header.stamp.nanosec, cmd.header.frame_id = 12, 345, command_frame
    cmd.force.x, cmd.force.y, cmd.force.z = 400.0, -0.0, 3.5
    before = (blocks[0], blocks[1], blocks[3], radii, masses)
    after = (blocks[2], -blocks[1], blocks[3], radii, masses)
    msg = Transition(interaction_id=41, episode=3, command=cmd, reset=n % 2 == 1,
                     before=object_states(*before), after=object_states(*after))
    msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = 7, 999_999_999, frame
    state = SceneState(interaction_id=42, episode=3, scene="six_objects", mode="stationary", max_force=400.0,
                       rejected_commands=5, objects=object_states(*after))
    state.header.stamp.sec, state.header.frame_id = 8, frame
    return msg, state, before, after


@pytest.mark.parametrize("n", [0, 1, 2, 8])
@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("command_frame", ["", "abc"])
def test_encode_and_decode_agree_with_rclpy(n, frame, command_frame):
    msg, state, before, after = sample(n, frame, command_frame, np.random.default_rng(n + len(frame)))
    data = cdr.encode_transition((7, 999_999_999), frame, 41, 3, msg.command, cdr.object_values(*before),
                                 cdr.object_values(*after), msg.reset)
    ref = serialize_message(msg)
    assert len(data) == len(ref)  # rclpy leaves its padding bytes unset, so only the length compares
    assert deserialize_message(data, Transition) == msg
    assert cdr.decode_transition(ref).to_message() == msg
    data = cdr.encode_scene_state((8, 0), frame, 42, 3, "six_objects", "stationary", 400.0, 5,
                                  cdr.object_values(*after))
    assert len(data) == len(serialize_message(state))
    assert deserialize_message(data, SceneState) == state
    assert cdr.decode_scene_state(serialize_message(state)).to_message() == state


def test_decoded_objects_give_the_same_arrays_and_ids_as_the_messages():
    msg, state, _, _ = sample(8, "env0/world", "", np.random.default_rng(1))
    decoded = cdr.decode_transition(serialize_message(msg))
    for raw, ref in ((decoded.before, msg.before), (decoded.after, msg.after)):
        fast, slow = arrays(raw), arrays(ref)
        assert fast.keys() == slow.keys()
        for k in fast:
            np.testing.assert_array_equal(fast[k], slow[k])
        assert ids(raw) == ids(ref) == list(range(8))
        assert raw[3] == ref[3] and raw[1:3] == ref[1:3]
    assert isinstance(decoded.command, ForceCommand) and decoded.command == msg.command
    assert decoded.header == msg.header  # real messages: they can be copied into others


def test_every_truncation_and_trailing_garbage_is_a_cdr_error():
    msg, state, _, _ = sample(3, "world", "a", np.random.default_rng(2))
    for data, decode in ((serialize_message(msg), cdr.decode_transition),
                         (serialize_message(state), cdr.decode_scene_state)):
        for k in range(len(data)):
            with pytest.raises(cdr.CdrError):
                decode(data[:k])
        with pytest.raises(cdr.CdrError, match="left over"):
            decode(data + b"\0" * 8)


# The header's frame_id "wor": its uint32 length at bytes 12-15 (after the 4-byte encapsulation and the
# stamp), then "wor" and its NUL at 16-19.
@pytest.mark.parametrize("bad, match", [
    (lambda d: d[:12] + b"\xff\xff\xff\x7f" + d[16:], "cut short"),  # a length of 2^31 - 1
    (lambda d: d[:19] + b"x" + d[20:], "NUL"),
    (lambda d: d[:16] + b"\xff" + d[17:], "not UTF-8"),
])
def test_malformed_fields_say_what_is_wrong(bad, match):
    msg, _, _, _ = sample(2, "wor", "", np.random.default_rng(3))
    data = serialize_message(msg)
    with pytest.raises(cdr.CdrError, match=match):
        cdr.decode_transition(bad(data))


def test_a_sequence_longer_than_its_bytes_is_refused_before_allocating():
    _, state, _, _ = sample(1, "", "", np.random.default_rng(4))
    data = bytearray(serialize_message(state))
    seq = len(data) - (4 + 8 * 11) - 4  # the uint32 count before the one 8-aligned-or-not record
    data[seq:seq + 4] = (10**9).to_bytes(4, "little")
    with pytest.raises(cdr.CdrError, match="objects"):
        cdr.decode_scene_state(bytes(data))


def test_a_reset_flag_other_than_0_or_1_is_refused():
    msg, _, _, _ = sample(1, "", "", np.random.default_rng(5))
    data = bytearray(serialize_message(msg))
    data[-1] = 7  # reset is the last byte (rmw adds no padding after it)
    with pytest.raises(cdr.CdrError, match="reset"):
        cdr.decode_transition(bytes(data))
