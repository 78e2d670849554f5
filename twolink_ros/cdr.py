"""
Serialised sensor_msgs/JointState and Float64MultiArray bytes, read and written with struct.

The real-time controller takes its joint states raw and publishes its command as bytes:
rclpy's message objects (a Python ``__init__`` per message, header and stamp) cost more
per tick than the control law (BENCHMARKS.md, "Where the controller's real-time tick
goes"). Only little-endian plain CDR (XCDR1, what Fast DDS and Cyclone DDS write for
these types) is read here; ``is_plain_cdr_le`` tells the caller when to fall back to
rclpy's deserialisation. No rclpy here: the bag tools can use it too.
"""

import struct
from typing import NamedTuple, Tuple

from twolink_ros.decode import NS

CDR_LE = b'\x00\x01'  # encapsulation header: plain CDR, little-endian
_HEADER = 4           # encapsulation header and options; CDR alignment counts after it
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
NAME_CACHE_SIZE = 64  # distinct name lists kept (a driver sends the same one every time)


class MalformedMessage(ValueError):
    """The bytes are not a well-formed serialised message of the expected type."""


class JointStateFields(NamedTuple):
    """The fields of a JointState that ``decode.read_joint_state`` reads."""

    stamp_ns: int
    name: Tuple[str, ...]
    position: Tuple[float, ...]
    velocity: Tuple[float, ...]
    effort: Tuple[float, ...]


def is_plain_cdr_le(data: bytes) -> bool:
    """Return True if ``data`` is little-endian plain CDR (what this module reads)."""
    return data[:2] == CDR_LE


def _align(at: int, size: int) -> int:
    return _HEADER + ((at - _HEADER + size - 1) & ~(size - 1))


def _count(buf, at: int, item_size: int) -> Tuple[int, int]:
    """Return (length of the sequence at ``at``, offset after it), checked against the buffer."""
    at = _align(at, 4)
    (n,) = _U32.unpack_from(buf, at)
    if n * item_size > len(buf) - at - 4:
        raise MalformedMessage(f'sequence of {n} at byte {at} runs past the end '
                               f'({len(buf)} bytes)')
    return n, at + 4


def _string_end(buf, at: int) -> int:
    n, at = _count(buf, at, 1)
    if n == 0 or buf[at + n - 1] != 0:
        raise MalformedMessage(f'string at byte {at - 4} is not NUL-terminated')
    return at + n


def _doubles(buf, at: int) -> Tuple[tuple, int]:
    n, at = _count(buf, at, 8)
    if n:
        at = _align(at, 8)
        if at + 8 * n > len(buf):
            raise MalformedMessage(f'{n} doubles at byte {at} run past the end')
    return struct.unpack_from(f'<{n}d', buf, at), at + 8 * n


def _names(buf, at: int, count: int) -> Tuple[str, ...]:
    out = []
    for _ in range(count):
        end = _string_end(buf, at)
        start = _align(at, 4) + 4
        out.append(bytes(buf[start:end - 1]).decode('utf-8'))
        at = end
    return tuple(out)


def decode_joint_state(data: bytes, names_cache: dict) -> JointStateFields:
    """
    Decode a serialised sensor_msgs/JointState (little-endian plain CDR).

    ``names_cache`` maps the encoded name list to the decoded tuple, so the names a
    driver repeats every message are one dict lookup. Raises MalformedMessage on bytes
    that are not a JointState (short, a length past the end, a string without its NUL,
    invalid UTF-8).
    """
    try:
        sec, nanosec = _STAMP.unpack_from(data, _HEADER)
        at = _string_end(data, _HEADER + 8)  # header.frame_id
        count, after_count = _count(data, at, 5)  # each name: length + at least a NUL
        start, at = _align(at, 4), after_count
        for _ in range(count):
            at = _string_end(data, at)
        key = bytes(data[start:at])
        names = names_cache.get(key)
        if names is None:
            names = _names(data, after_count, count)
            if len(names_cache) >= NAME_CACHE_SIZE:
                names_cache.clear()
            names_cache[key] = names
        position, at = _doubles(data, at)
        velocity, at = _doubles(data, at)
        effort, at = _doubles(data, at)
    except (struct.error, UnicodeDecodeError) as err:
        raise MalformedMessage(str(err)) from None
    return JointStateFields(sec * NS + nanosec, names, position, velocity, effort)


class Float64ArrayBytes:
    """
    A serialised Float64MultiArray whose data doubles are rewritten in place.

    ``template`` is the serialised message (any layout) with ``size`` data values, as
    rclpy.serialization.serialize_message writes it (which may pad the end).
    """

    def __init__(self, template: bytes, size: int):
        if not is_plain_cdr_le(template):
            raise ValueError('Float64ArrayBytes: expects a little-endian plain-CDR message')
        try:
            count, at = _count(template, _HEADER, 4 + 8)  # layout.dim: label, size, stride
            for _ in range(count):
                at = _string_end(template, at)
                at = _align(at, 4) + 8
            at = _align(at, 4) + 4  # layout.data_offset
            n, at = _count(template, at, 8)
        except (struct.error, MalformedMessage) as err:
            raise ValueError(f'Float64ArrayBytes: not a Float64MultiArray ({err})') from None
        if n != size:
            raise ValueError(f'Float64ArrayBytes: {n} data values, expected {size}')
        self._buffer = bytearray(template)
        self._offset = _align(at, 8) if n else at
        self._pack = struct.Struct(f'<{size}d').pack_into

    def encode(self, values) -> bytes:
        """Return the message bytes with ``values`` as its data."""
        self._pack(self._buffer, self._offset, *values)
        return bytes(self._buffer)
