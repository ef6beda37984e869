"""The loop's two messages as serialised CDR, ROS-free: ``sensor_msgs/JointState`` on
``/joint_states`` and ``std_msgs/Float64MultiArray`` on ``/effort_controller/commands``,
read and written without rclpy's message objects.

rclpy turns every sample a subscription takes into a Python message (the generated
``__init__``, a property setter per field, a nested object per header and stamp) and every
message it publishes back into C; on the 2-vCPU VM of docs/performance.md that conversion,
both ways on both sides, cost a bare rclpy ping-pong 22-32 % of its round trip. The
controller and the bridge take these two topics serialised (rclpy's ``raw`` subscriptions)
and publish bytes (``Publisher.publish`` of ``bytes``); what travels is the same sample, so
other nodes and ``ros2 topic echo`` see ordinary messages.

The format is OMG CDR as ROS 2 serialises these types (XCDR version 1, "plain CDR"): a
4-byte encapsulation header (``00 01``: little endian, ``00 00``: big endian, then two option
bytes), then the fields in declaration order, each primitive aligned to its own size counted
from the end of the header; a string is a uint32 length that counts its terminating NUL, the
UTF-8 bytes and the NUL; a sequence is a uint32 count and its elements (the first double of
a non-empty one aligned to 8). Padding bytes carry no value (rclpy's serialiser leaves them
as it finds them, this module writes zeros) and bytes after the last field are ignored.
:func:`decode_joint_state` and :func:`decode_multiarray` return None for any other
encapsulation (XCDR2), for the caller to hand to rclpy's own deserialisation; a sample that
does not parse raises :class:`WireError`. A subscription reads through a
:class:`JointStateReader` or :class:`MultiArrayReader`: they keep the layout of the last
sample, so a stream from one publisher (frame_id, names and the command's first dim the
same from sample to sample) costs a comparison and a precompiled unpack per sample instead
of a parse field by field; they read every sample as the decode functions do.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import NamedTuple

HEADER_LE = b"\x00\x01\x00\x00"
"""Encapsulation header of a little-endian plain-CDR sample (what this module writes)."""
_BYTE_ORDER = {b"\x00\x01": "<", b"\x00\x00": ">"}
"""Encapsulation identifier (the header's first two bytes) -> struct byte order."""
_HEADER = len(HEADER_LE)
_STAMP = struct.Struct("<iI")


class WireError(ValueError):
    """A sample that does not parse as its type (truncated, a length past its end, a string
    without its NUL). Bytes that are not UTF-8 in a string are read as rclpy reads them, as
    U+FFFD."""


class JointStateFields(NamedTuple):
    """The fields of a ``sensor_msgs/JointState`` the loop reads."""

    sec: int
    nanosec: int
    frame_id: str
    name: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


class MultiArrayFields(NamedTuple):
    """The fields of a ``std_msgs/Float64MultiArray``, its dims as three parallel tuples."""

    labels: tuple[str, ...]
    sizes: tuple[int, ...]
    strides: tuple[int, ...]
    data_offset: int
    data: tuple[float, ...]


def _pad4(index: int) -> int:
    """Bytes to the next 4-aligned field at sample index ``index`` (the header is 4 long)."""
    return -index % 4


def _pad8(index: int) -> int:
    """Bytes to the next 8-aligned field at sample index ``index``: 8-aligned counted from
    the end of the 4-byte header."""
    return (_HEADER - index) % 8


def _uint(data: bytes, index: int, order: str) -> tuple[int, int]:
    """The uint32 at the next 4-aligned index: (value, index after it)."""
    index += -index % 4
    (value,) = struct.unpack_from(order + "I", data, index)
    return value, index + 4


def _string(data: bytes, index: int, order: str) -> tuple[str, int]:
    """The string at ``index`` (aligned first): (text, index after its NUL)."""
    length, index = _uint(data, index, order)
    end = index + length
    if length == 0 or end > len(data) or data[end - 1] != 0:
        raise WireError(f"a string of length {length} at byte {index - 4} does not end in "
                        f"its NUL within the sample's {len(data)} bytes")
    return data[index:end - 1].decode(errors="replace"), end  # as rclpy decodes


def _doubles(data: bytes, index: int, order: str) -> tuple[tuple[float, ...], int]:
    """The sequence of doubles at ``index``: (values, index after them)."""
    count, index = _uint(data, index, order)
    if count == 0:
        return (), index
    index += (_HEADER - index) % 8
    if index + 8 * count > len(data):
        raise WireError(f"{count} doubles at byte {index} run past the sample's "
                        f"{len(data)} bytes")
    return struct.unpack_from(f"{order}{count}d", data, index), index + 8 * count


def _count(data: bytes, index: int, order: str, least_bytes: int) -> tuple[int, int]:
    """A sequence's element count, checked against what is left of the sample (each
    element takes at least ``least_bytes``)."""
    count, index = _uint(data, index, order)
    if count * least_bytes > len(data) - index:
        raise WireError(f"a sequence of {count} elements at byte {index - 4} does not fit "
                        f"the sample's {len(data)} bytes")
    return count, index


def _byte_order(data: bytes) -> str | None:
    if len(data) < _HEADER:
        raise WireError(f"a sample of {len(data)} bytes has no encapsulation header")
    return _BYTE_ORDER.get(data[:2])


def _doubles_layout(order: str, index: int, counts: Sequence[int]) -> str:
    """The struct format of consecutive sequences of doubles with ``counts`` elements, the
    first count at sample index ``index`` or after it (each count aligned to 4, the first
    double of a non-empty sequence to 8)."""
    layout = order
    for n in counts:
        layout += f"{_pad4(index)}xI"
        index += _pad4(index) + 4
        if n:
            layout += f"{_pad8(index)}x{n}d"
            index += _pad8(index) + 8 * n
    return layout


def _joint_state(data: bytes, order: str) -> tuple[JointStateFields, int]:
    """The fields of a plain-CDR JointState, and the index after its names (where the
    arrays begin)."""
    try:
        sec, nanosec = struct.unpack_from(order + "iI", data, _HEADER)
        frame_id, index = _string(data, _HEADER + 8, order)
        count, index = _count(data, index, order, 5)
        name = []
        for _ in range(count):
            text, index = _string(data, index, order)
            name.append(text)
        arrays_at = index
        position, index = _doubles(data, index, order)
        velocity, index = _doubles(data, index, order)
        effort, _ = _doubles(data, index, order)
    except struct.error as exc:
        raise WireError(f"not a JointState: {exc}") from None
    return (JointStateFields(sec, nanosec, frame_id, tuple(name), position, velocity, effort),
            arrays_at)


def decode_joint_state(data: bytes) -> JointStateFields | None:
    """A serialised JointState's fields, or None for an encapsulation other than plain CDR;
    raises :class:`WireError` for bytes that are not one."""
    order = _byte_order(data)
    return None if order is None else _joint_state(data, order)[0]


def _multiarray(data: bytes, order: str) -> tuple[MultiArrayFields, int]:
    """The fields of a plain-CDR Float64MultiArray, and the index of its last dim's label
    (of the length before it; -1 without dims)."""
    try:
        count, index = _count(data, _HEADER, order, 13)
        labels, sizes, strides = [], [], []
        label_at = -1
        for _ in range(count):
            label_at = index + _pad4(index)
            label, index = _string(data, index, order)
            index += -index % 4
            size, stride = struct.unpack_from(order + "II", data, index)
            labels.append(label)
            sizes.append(size)
            strides.append(stride)
            index += 8
        data_offset, index = _uint(data, index, order)
        values, _ = _doubles(data, index, order)
    except struct.error as exc:
        raise WireError(f"not a Float64MultiArray: {exc}") from None
    return (MultiArrayFields(tuple(labels), tuple(sizes), tuple(strides), data_offset, values),
            label_at)


def decode_multiarray(data: bytes) -> MultiArrayFields | None:
    """A serialised Float64MultiArray's fields, or None for an encapsulation other than
    plain CDR; raises :class:`WireError` for bytes that are not one."""
    order = _byte_order(data)
    return None if order is None else _multiarray(data, order)[0]


class JointStateReader:
    """:func:`decode_joint_state` for one subscription's stream, the layout of the last
    sample kept: a sample whose bytes from ``header.frame_id`` to the end of ``name`` equal
    the last one's (our bridge's within a run: written once, padding zero) and whose arrays
    have the same lengths is read with two precompiled unpacks; any other is parsed in full
    and its layout kept instead. What it returns is what :func:`decode_joint_state` returns
    (the ``name`` tuple and ``frame_id`` shared between the samples of one layout)."""

    def __init__(self) -> None:
        self._id = b""
        """The kept layout's encapsulation identifier (empty: none kept)."""
        self._head = b""
        self._stamp = _STAMP
        self._arrays = struct.Struct("")
        self._arrays_at = 0
        self._counts = (0, 0, 0)
        self._frame_id = ""
        self._name: tuple[str, ...] = ()

    def read(self, data: bytes) -> JointStateFields | None:
        """The sample's fields, None for another encapsulation than plain CDR; raises
        :class:`WireError` for bytes that are not a JointState."""
        if (self._id and data.startswith(self._id)
                and data.startswith(self._head, _HEADER + 8)):
            try:
                values = self._arrays.unpack_from(data, self._arrays_at)
            except struct.error:  # shorter than the kept layout: parsed below
                values = ()
            n0, n1, _ = self._counts
            if values and (values[0], values[n0 + 1], values[n0 + n1 + 2]) == self._counts:
                sec, nanosec = self._stamp.unpack_from(data, _HEADER)
                return JointStateFields(sec, nanosec, self._frame_id, self._name,
                                        values[1:n0 + 1], values[n0 + 2:n0 + n1 + 2],
                                        values[n0 + n1 + 3:])
        order = _byte_order(data)
        if order is None:
            return None
        fields, at = _joint_state(data, order)
        self._counts = (len(fields.position), len(fields.velocity), len(fields.effort))
        self._arrays = struct.Struct(_doubles_layout(order, at, self._counts))
        self._id, self._head, self._arrays_at = data[:2], data[_HEADER + 8:at], at
        self._stamp = struct.Struct(order + "iI")
        self._frame_id, self._name = fields.frame_id, fields.name
        return fields


class MultiArrayReader:
    """:func:`decode_multiarray` for one subscription's stream, the layout of the last
    sample kept up to the length of its last dim's label: a sample equal to the last one up
    to there (our controller's commands: the joint-names dim, then the step tag, whose label
    changes with every command but not its length) with as many data is read with one
    label decoded and one precompiled unpack; any other is parsed in full and its layout
    kept instead. What it returns is what :func:`decode_multiarray` returns."""

    def __init__(self) -> None:
        self._id = b""
        """The kept layout's encapsulation identifier (empty: none kept)."""
        self._head = b""
        self._label_at = self._label_end = 0
        self._tail = struct.Struct("")
        self._n = 0
        self._dims: tuple[tuple[str, ...], tuple[int, ...], tuple[int, ...]] = ((), (), ())

    def read(self, data: bytes) -> MultiArrayFields | None:
        """The sample's fields, None for another encapsulation than plain CDR; raises
        :class:`WireError` for bytes that are not a Float64MultiArray."""
        end = self._label_end
        if (self._id and data.startswith(self._id) and data.startswith(self._head, _HEADER)
                and len(data) >= end and data[end - 1] == 0):
            try:
                tail = self._tail.unpack_from(data, end)
            except struct.error:  # shorter than the kept layout: parsed below
                tail = ()
            if tail and tail[3] == self._n:
                labels, sizes, strides = self._dims
                label = data[self._label_at:end - 1].decode(errors="replace")
                return MultiArrayFields((*labels, label), (*sizes, tail[0]),
                                        (*strides, tail[1]), tail[2], tail[4:])
        order = _byte_order(data)
        if order is None:
            return None
        fields, at = _multiarray(data, order)
        if at < 0:  # no dims: nothing to keep
            self._id = b""
            return fields
        (length,) = struct.unpack_from(order + "I", data, at)
        self._label_at, self._label_end = at + 4, at + 4 + length
        self._n = len(fields.data)
        size_at = self._label_end + _pad4(self._label_end)  # size, stride, data_offset
        self._tail = struct.Struct(f"{order}{_pad4(self._label_end)}xIII"
                                   + _doubles_layout("", size_at + 12, (self._n,)))
        self._id, self._head = data[:2], data[_HEADER:self._label_at]
        self._dims = (fields.labels[:-1], fields.sizes[:-1], fields.strides[:-1])
        return fields


def _string_bytes(text: str, index: int) -> bytes:
    """``text`` as a CDR string written at the 4-aligned sample index ``index``, zero padded
    to the next 4-aligned index."""
    raw = text.encode() + b"\x00"
    return struct.pack("<I", len(raw)) + raw + bytes(_pad4(index + 4 + len(raw)))


class JointStateWriter:
    """Serialises JointStates of fixed joint names, little endian: the bytes up to the
    arrays are built once per ``frame_id`` (:meth:`set_frame`), a state writes its stamp and
    the three arrays into them with one precompiled struct each."""

    def __init__(self, joint_names: Sequence[str], frame_id: str = "") -> None:
        self.joint_names = tuple(joint_names)
        self.frame_id: str | None = None
        self._buffer = bytearray()
        self._arrays: struct.Struct | None = None
        self._arrays_at = 0
        self.set_frame(frame_id)

    def set_frame(self, frame_id: str) -> None:
        """Every state from now on carries ``header.frame_id = frame_id``."""
        if frame_id == self.frame_id:
            return
        head = bytearray(HEADER_LE) + bytes(8)  # header, stamp
        head += _string_bytes(frame_id, len(head))
        head += struct.pack("<I", len(self.joint_names))
        for name in self.joint_names:
            head += _string_bytes(name, len(head))
        n = len(self.joint_names)
        layout = _doubles_layout("<", len(head), (n, n, n))  # position, velocity, effort
        self._arrays = struct.Struct(layout)
        self._arrays_at = len(head)
        self._buffer = head + bytes(self._arrays.size)
        self.frame_id = frame_id

    def encode(self, stamp_ns: int, position: Sequence[float], velocity: Sequence[float],
               effort: Sequence[float]) -> bytes:
        """The serialised state stamped ``stamp_ns`` [ns] (``header.stamp``, sec and
        nanosec), one value per joint in each array [rad, rad/s, N m]."""
        assert self._arrays is not None
        n = len(self.joint_names)
        _STAMP.pack_into(self._buffer, _HEADER, *divmod(stamp_ns, 1_000_000_000))
        self._arrays.pack_into(self._buffer, self._arrays_at, n, *position, n, *velocity,
                               n, *effort)
        return bytes(self._buffer)


class MultiArrayWriter:
    """Serialises one-row Float64MultiArrays, little endian: a first dim labelled with the
    field names (size and stride their count, the ros2_control forward-command layout) and,
    when a label is given to :meth:`encode`, a second dim of size 1 with that label (the
    command's step tag, :func:`~contour_control.nodes.joint_input.stamp_tag`)."""

    def __init__(self, fields: Sequence[str]) -> None:
        n = len(fields)
        self.n = n
        first = _string_bytes(",".join(fields), _HEADER + 4) + struct.pack("<II", n, n)
        self._prefix = {count: HEADER_LE + struct.pack("<I", count) + first
                        for count in (1, 2)}
        self._tails: dict[int, struct.Struct] = {}
        """A tail struct (the tag dim, data_offset, the data) per tag label length."""

    def _tail(self, label_bytes: int | None) -> struct.Struct:
        """The struct of what follows the first dim for a tag of ``label_bytes`` bytes
        (None: untagged)."""
        index = len(self._prefix[1])
        layout = "<"
        if label_bytes is not None:
            raw = label_bytes + 1
            layout += f"I{raw}s{_pad4(index + 4 + raw)}xII"
            index += 4 + raw + _pad4(index + 4 + raw) + 8
        layout += "I"  # data_offset
        return struct.Struct(layout + _doubles_layout("", index + 4, (self.n,)))

    def encode(self, values: Sequence[float], tag: str | None = None) -> bytes:
        """The serialised array of ``values`` (one per field), tagged with the label ``tag``
        when it is given."""
        if tag is None:
            tail = self._tails.get(-1)
            if tail is None:
                tail = self._tails[-1] = self._tail(None)
            return self._prefix[1] + tail.pack(0, self.n, *values)
        raw = tag.encode()
        tail = self._tails.get(len(raw))
        if tail is None:
            tail = self._tails[len(raw)] = self._tail(len(raw))
        return self._prefix[2] + tail.pack(len(raw) + 1, raw, 1, 1, 0, self.n, *values)
