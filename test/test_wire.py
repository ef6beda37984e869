"""The loop's serialised messages (contour_control.nodes.wire) against rclpy's own
serialisation: what the decoders read is what rclpy reads, what the writers write rclpy
reads as written, and bytes that are not a sample raise WireError, never anything else.

rclpy.serialization serialises with the middleware's typesupport (Fast DDS here) and opens
no DDS participant."""

from __future__ import annotations

import math
import random
import struct
from array import array
from typing import Any

import pytest

from contour_control.nodes import wire

SPECIALS = (math.inf, -math.inf, math.nan, -0.0, 5e-324, 1.7976931348623157e308)
ALPHABET = "abz_=,.0129 éü"  # with two-byte UTF-8 characters: lengths count bytes


def _text(rng: random.Random, longest: int) -> str:
    return "".join(rng.choice(ALPHABET) for _ in range(rng.randint(0, longest)))


def _values(rng: random.Random, n: int) -> list[float]:
    return [rng.choice(SPECIALS) if rng.random() < 0.2 else rng.uniform(-1e3, 1e3)
            for _ in range(n)]


def _same_doubles(a: Any, b: Any) -> bool:
    """Equal bit for bit (NaN included)."""
    return struct.pack(f"{len(a)}d", *a) == struct.pack(f"{len(b)}d", *b)


def _random_joint_state(rng: random.Random) -> Any:
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.header.stamp.sec = rng.randint(-2**31, 2**31 - 1)
    msg.header.stamp.nanosec = rng.randint(0, 2**32 - 1)
    msg.header.frame_id = _text(rng, 40)
    msg.name = [_text(rng, 9) for _ in range(rng.randint(0, 5))]
    for field in ("position", "velocity", "effort"):
        setattr(msg, field, array("d", _values(rng, rng.randint(0, 5))))
    return msg


def _random_multiarray(rng: random.Random) -> Any:
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=_text(rng, 25), size=rng.randint(0, 2**32 - 1),
                                          stride=rng.randint(0, 2**32 - 1))
                      for _ in range(rng.randint(0, 4))]
    msg.layout.data_offset = rng.randint(0, 2**32 - 1)
    msg.data = array("d", _values(rng, rng.randint(0, 6)))
    return msg


def test_decoders_read_every_field_as_rclpy_serialises_it() -> None:
    from rclpy.serialization import serialize_message

    rng = random.Random(20261224)
    for _ in range(400):
        state = _random_joint_state(rng)
        fields = wire.decode_joint_state(serialize_message(state))
        assert fields is not None
        assert (fields.sec, fields.nanosec) == (state.header.stamp.sec,
                                                state.header.stamp.nanosec)
        assert fields.frame_id == state.header.frame_id and fields.name == tuple(state.name)
        for field in ("position", "velocity", "effort"):
            assert _same_doubles(getattr(fields, field), getattr(state, field))

        command = _random_multiarray(rng)
        fields = wire.decode_multiarray(serialize_message(command))
        assert fields is not None
        dims = command.layout.dim
        assert fields.labels == tuple(d.label for d in dims)
        assert fields.sizes == tuple(d.size for d in dims)
        assert fields.strides == tuple(d.stride for d in dims)
        assert fields.data_offset == command.layout.data_offset
        assert _same_doubles(fields.data, command.data)


def test_writers_write_what_rclpy_reads_back() -> None:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    rng = random.Random(7)
    for _ in range(400):
        names = [_text(rng, 9) for _ in range(rng.randint(0, 4))]
        states = wire.JointStateWriter(names, _text(rng, 40))
        for frame_id in (states.frame_id, _text(rng, 40)):  # the first run and a new one
            states.set_frame(frame_id)
            stamp_ns = rng.randint(0, (2**31 - 1) * 1_000_000_000)
            values = [_values(rng, len(names)) for _ in range(3)]
            msg = deserialize_message(states.encode(stamp_ns, *values), JointState)
            assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == stamp_ns
            assert msg.header.frame_id == frame_id and list(msg.name) == names
            for got, sent in zip((msg.position, msg.velocity, msg.effort), values,
                                 strict=True):
                assert _same_doubles(got, sent)

        fields = [_text(rng, 9) for _ in range(rng.randint(1, 4))]
        commands = wire.MultiArrayWriter(fields)
        for tag in (None, f"stamp_ns={rng.randint(0, 10**rng.randint(0, 19))}",
                    _text(rng, 30)):
            values = _values(rng, len(fields))
            msg = deserialize_message(commands.encode(values, tag), Float64MultiArray)
            expected = [(",".join(fields), len(fields), len(fields))]
            if tag is not None:
                expected.append((tag, 1, 1))
            assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == expected
            assert msg.layout.data_offset == 0 and _same_doubles(msg.data, values)


def _be_string(text: str, index: int) -> bytes:
    raw = text.encode() + b"\x00"
    return struct.pack(">I", len(raw)) + raw + bytes(-(index + 4 + len(raw)) % 4)


def test_big_endian_samples_read_as_rclpy_reads_them() -> None:
    """A sample in big-endian plain CDR (encapsulation 00 00), built by hand: both the
    decoder and rclpy read the same fields from it."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    body = bytearray(struct.pack(">iI", 7, 250))
    body += _be_string("run=2 t0=5 plan=hold", len(body) + 4)
    body += struct.pack(">I", 2)
    for name in ("joint2", "joint1"):
        body += _be_string(name, len(body) + 4)
    for values in ((0.5, -1.25), (3.0,), ()):
        body += struct.pack(">I", len(values))
        if values:
            body += bytes(-len(body) % 8) + struct.pack(f">{len(values)}d", *values)
    sample = b"\x00\x00\x00\x00" + bytes(body)
    msg = deserialize_message(sample, JointState)
    assert wire.decode_joint_state(sample) == wire.JointStateFields(
        msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id, tuple(msg.name),
        tuple(msg.position), tuple(msg.velocity), tuple(msg.effort))
    assert msg.position[1] == -1.25 and msg.header.frame_id == "run=2 t0=5 plan=hold"

    body = bytearray(struct.pack(">I", 1)) + _be_string("joint1,joint2", 8)
    body += struct.pack(">II", 2, 2) + struct.pack(">II", 0, 2)
    body += bytes(-len(body) % 8) + struct.pack(">2d", 0.1, -0.2)
    sample = b"\x00\x00\x00\x00" + bytes(body)
    msg = deserialize_message(sample, Float64MultiArray)
    assert wire.decode_multiarray(sample) == wire.MultiArrayFields(
        ("joint1,joint2",), (2,), (2,), 0, tuple(msg.data))
    assert list(msg.data) == [0.1, -0.2]


def test_other_encapsulations_are_read_by_rclpy() -> None:
    """An XCDR2 sample (encapsulation 00 07: doubles aligned to 4) is not the decoder's: it
    gives None and the nodes' reader hands the bytes to rclpy; one that rclpy cannot read
    either is a WireError."""
    from contour_control.nodes import ros_common as rc

    body = bytearray(struct.pack("<iI", 3, 9))
    body += struct.pack("<I", 2) + b"f\x00\x00\x00"
    body += struct.pack("<I", 1) + struct.pack("<I", 2) + b"j\x00\x00\x00"
    body += struct.pack("<Id", 1, 1.5) + struct.pack("<Id", 1, 2.5) + struct.pack("<I", 0)
    sample = b"\x00\x07\x00\x00" + bytes(body)
    assert wire.decode_joint_state(sample) is None
    states = wire.JointStateReader()
    assert rc.joint_state_fields(states, sample) == wire.JointStateFields(
        3, 9, "f", ("j",), (1.5,), (2.5,), ())
    with pytest.raises(wire.WireError, match="not a JointState"):
        rc.joint_state_fields(states, sample[:20])
    command = b"\x00\x07\x00\x00" + struct.pack("<III", 0, 0, 1) + struct.pack("<d", 4.0)
    assert wire.decode_multiarray(command) is None
    commands = wire.MultiArrayReader()
    assert rc.multiarray_fields(commands, command) == wire.MultiArrayFields((), (), (), 0,
                                                                          (4.0,))
    with pytest.raises(wire.WireError, match="not a Float64MultiArray"):
        rc.multiarray_fields(commands, command[:10])


@pytest.mark.parametrize("decode", [wire.decode_joint_state, wire.decode_multiarray])
def test_bytes_that_are_not_a_sample_raise_wire_error_only(decode: Any) -> None:
    """Every truncation of a sample and random corruption of its bytes: a WireError or
    fields, nothing else (an absurd count or length is refused before anything is
    allocated for it)."""
    from rclpy.serialization import serialize_message

    rng = random.Random(11)
    make = _random_joint_state if decode is wire.decode_joint_state else _random_multiarray
    samples = [serialize_message(make(rng)) for _ in range(20)]
    refused = 0
    for sample in samples:
        for cut in range(len(sample)):
            try:
                decode(sample[:cut])
            except wire.WireError:
                refused += 1
        for _ in range(300):
            bad = bytearray(sample)
            for _ in range(rng.randint(1, 4)):
                bad[rng.randrange(len(bad))] = rng.randrange(256)
            try:
                decode(bytes(bad))
            except wire.WireError:
                refused += 1
    assert refused > sum(len(s) for s in samples) // 2  # most truncations cut a field
    huge = struct.pack("<I", 2**32 - 1)
    with pytest.raises(wire.WireError, match="does not fit"):
        decode(wire.HEADER_LE + (bytes(8) + b"\x01\x00\x00\x00\x00\x00\x00\x00"
                                 if decode is wire.decode_joint_state else b"") + huge)


def test_padding_bytes_carry_no_value() -> None:
    """rclpy's serialiser leaves padding as it finds it: a sample whose padding is not zero
    decodes as the same one with zeros (our writer's)."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    states = wire.JointStateWriter(("joint1", "joint2"), "run=1 t0=0 plan=none")
    sample = states.encode(1_500_000_000, (0.25, 0.5), (1.0, 2.0), (0.0, -3.0))
    msg = JointState(name=["joint1", "joint2"], position=[0.25, 0.5], velocity=[1.0, 2.0],
                     effort=[0.0, -3.0])
    msg.header.frame_id = "run=1 t0=0 plan=none"
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1, 500_000_000
    rclpy_sample = serialize_message(msg)
    assert wire.decode_joint_state(rclpy_sample) == wire.decode_joint_state(sample)
    # "joint1" + NUL is 7 bytes, one byte of padding after each name
    name_end = sample.index(b"joint1\x00") + 7
    smeared = bytearray(sample)
    smeared[name_end] = 0xAB
    assert wire.decode_joint_state(bytes(smeared)) == wire.decode_joint_state(sample)


def test_a_string_that_is_not_utf8_reads_as_rclpy_reads_it() -> None:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    sample = bytearray(wire.JointStateWriter(("joint1",), "run=1").encode(0, (0.0,), (0.0,),
                                                                       (0.0,)))
    sample[sample.index(b"run=1")] = 0xFF  # a lone continuation byte
    fields = wire.decode_joint_state(bytes(sample))
    assert fields is not None
    assert fields.frame_id == deserialize_message(bytes(sample), JointState).header.frame_id
    assert fields.frame_id == "\ufffdun=1"


def _outcome(decode: Any, sample: bytes) -> Any:
    """What ``decode`` gives for ``sample``, fields with their doubles as bytes (NaN equal
    to itself), or WireError."""
    try:
        fields = decode(sample)
    except wire.WireError:
        return wire.WireError
    if fields is None:
        return None
    return tuple(struct.pack(f"{len(f)}d", *f)
                 if isinstance(f, tuple) and f and isinstance(f[0], float) else f
                 for f in fields)


def _command(dims: list[tuple[str, int, int]], values: list[float]) -> bytes:
    """A Float64MultiArray in little-endian plain CDR with zero padding, built by hand."""
    body = bytearray(struct.pack("<I", len(dims)))
    for label, size, stride in dims:
        raw = label.encode() + b"\x00"
        body += struct.pack("<I", len(raw)) + raw
        body += bytes(-len(body) % 4) + struct.pack("<II", size, stride)
    body += struct.pack("<II", 0, len(values))
    if values:
        body += bytes(-len(body) % 8) + struct.pack(f"<{len(values)}d", *values)
    return wire.HEADER_LE + bytes(body)


def _damaged(rng: random.Random, sample: bytes) -> bytes:
    if rng.random() < 0.5:
        return sample[:rng.randrange(len(sample))]
    bad = bytearray(sample)
    for _ in range(rng.randint(1, 3)):
        bad[rng.randrange(len(bad))] = rng.randrange(256)
    return bytes(bad)


def _counted(monkeypatch: pytest.MonkeyPatch, parser: str) -> list[int]:
    """Count the calls of the codec's full parser ``parser`` (in [0], from now on)."""
    calls = [0]
    parse = getattr(wire, parser)

    def counted(data: bytes, order: str) -> Any:
        calls[0] += 1
        return parse(data, order)

    monkeypatch.setattr(wire, parser, counted)
    return calls


def test_the_joint_state_reader_reads_a_stream_as_the_decoder_reads_each_sample(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A stream mostly of one run's states (the kept layout's fast path), with new runs,
    other publishers' samples (rclpy's, padding not zero), the same names and frame with
    other array lengths, damaged samples: every sample reads as decode_joint_state reads
    it, and most of the run's states do not need a full parse."""
    from rclpy.serialization import serialize_message

    full_parses = _counted(monkeypatch, "_joint_state")
    rng = random.Random(3)
    reader = wire.JointStateReader()
    states = wire.JointStateWriter(("joint1", "joint2"), "run=1 t0=0 plan=none")
    run_states = 0
    for k in range(3000):
        state = states.encode(k * 1_000_000, *(_values(rng, 2) for _ in range(3)))
        kind = rng.random()
        if kind < 0.8:
            sample = state
            run_states += 1
        elif kind < 0.85:
            states.set_frame(f"run={k} t0={k} plan=none")
            sample = state
        elif kind < 0.9:
            sample = serialize_message(_random_joint_state(rng))
        elif kind < 0.95:  # the same head, other effort lengths (the last 24 bytes)
            effort = _values(rng, rng.choice((0, 1, 3)))
            sample = state[:-24] + struct.pack("<I", len(effort)) + (
                struct.pack(f"<4x{len(effort)}d", *effort) if effort else b"")
        else:
            sample = _damaged(rng, state)
        assert _outcome(reader.read, sample) == _outcome(wire.decode_joint_state, sample)
    # the oracle's own 3000 parses counted too; a foreign sample costs the reader two (its
    # own, and the next run state's, whose layout it no longer keeps)
    assert full_parses[0] - 3000 <= 2 * (3000 - run_states) + 1


def test_the_command_reader_reads_a_stream_as_the_decoder_reads_each_sample(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """As the JointState reader's test, for commands: tags that lengthen, untagged
    commands, more dims, other data lengths and last-dim sizes behind the same head, other
    publishers' samples, damaged samples, a label whose NUL is gone."""
    from rclpy.serialization import serialize_message

    full_parses = _counted(monkeypatch, "_multiarray")
    rng = random.Random(5)
    reader = wire.MultiArrayReader()
    commands = wire.MultiArrayWriter(("joint1", "joint2"))
    tagged = 0
    for k in range(3000):
        stamp = (k + 1) * 1_000_000  # the bridge's stamps: the tag lengthens 3 times
        kind = rng.random()
        if kind < 0.75:
            sample = commands.encode(_values(rng, 2), f"stamp_ns={stamp}")
            tagged += 1
        elif kind < 0.8:
            sample = commands.encode(_values(rng, 2))
        elif kind < 0.87:
            dims = [("joint1,joint2", 2, 2), (f"stamp_ns={stamp}", rng.randint(0, 3),
                                              rng.randint(0, 3))]
            if rng.random() < 0.3:
                dims.insert(0, ("extra", 1, 1))
            sample = _command(dims, _values(rng, rng.choice((0, 1, 2, 3))))
        elif kind < 0.93:
            sample = serialize_message(_random_multiarray(rng))
        else:
            sample = _damaged(rng, commands.encode(_values(rng, 2), f"stamp_ns={stamp}"))
        assert _outcome(reader.read, sample) == _outcome(wire.decode_multiarray, sample)
    assert full_parses[0] - 3000 <= 2 * (3000 - tagged) + 4
    tag = f"stamp_ns={3001 * 1_000_000}"
    good = commands.encode((0.1, 0.2), tag)
    assert _outcome(reader.read, good) == _outcome(wire.decode_multiarray, good)  # kept
    nul = good.index(tag.encode()) + len(tag)
    unterminated = good[:nul] + b"x" + good[nul + 1:]  # the label's NUL overwritten
    assert _outcome(reader.read, unterminated) is wire.WireError
    assert _outcome(wire.decode_multiarray, unterminated) is wire.WireError
