"""Just enough of the protobuf wire format to reuse encoded message parts from one sample to the next.

foxglove-sdk builds a message from immutable objects and encodes it in one call, so a sample
built with it costs thousands of objects although only timestamps, poses, joint values and
colours change. The MCAP logger instead encodes the unchanging parts once with foxglove-sdk and
lays them out with slots for what changes (:class:`Template`); a sample writes its values into
the slots. This is sound because a protobuf message is the concatenation of its encoded fields,
and a repeated message field is one length-delimited record per element; parts are laid out in
field-number order, as foxglove-sdk writes them. Doubles in slots are always written, also when
0 (foxglove-sdk leaves a 0 out unless the field is ``optional``); both decode to the same message
(with -0.0 written as 0.0, :func:`positive_zero`).
"""

from __future__ import annotations

import functools

import numpy as np

FIXED64 = 1
LENGTH_DELIMITED = 2
DOUBLE = None
"""A part of a layout that is an 8-byte little-endian double, filled in per sample."""


class Stamp:
    """A part of a layout that is the sample's encoded timestamp field, ``size`` bytes, filled in per sample.

    A record's length prefix counts its timestamp, so a layout holding stamps is made per stamp size.
    """

    def __init__(self, size: int):
        self.size = size

    def __len__(self) -> int:
        return self.size


Part = bytes | Stamp | None


@functools.cache  # lengths and tags repeat every sample
def varint(value: int) -> bytes:
    """Base-128 varint of a non-negative integer."""
    out = bytearray()
    while value > 0x7F:
        out.append(value & 0x7F | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def tag(number: int, wire_type: int) -> bytes:
    """The key of field ``number``."""
    return varint(number << 3 | wire_type)


def doubles(numbers) -> list[Part]:
    """Double fields ``numbers`` of a message, each a slot."""
    return [part for number in numbers for part in (tag(number, FIXED64), DOUBLE)]


def submessage(number: int, parts: list[Part]) -> list[Part]:
    """Field ``number`` holding the message made of ``parts``: key and length, then the parts."""
    size = sum(8 if part is DOUBLE else len(part) for part in parts)
    return [tag(number, LENGTH_DELIMITED) + varint(size), *parts]


def positive_zero(values: np.ndarray) -> np.ndarray:
    """``values`` with -0.0 as 0.0, as a reader sees a plain (not ``optional``) double foxglove-sdk left out."""
    return values + 0.0  # IEEE: -0.0 + 0.0 is 0.0; every other value is unchanged


def stamped_records(number: int, stamp_field: bytes, bodies) -> bytes:
    """Repeated message field ``number`` whose every element is ``stamp_field`` followed by its body.

    ``stamp_field`` is an encoded field 1 (the elements' timestamp), so it comes first.
    """
    key = tag(number, LENGTH_DELIMITED)
    stamp_size = len(stamp_field)
    return b"".join([piece for body in bodies for piece in (key, varint(stamp_size + len(body)), stamp_field, body)])


class Template:
    """Encoded bytes with slots for doubles and for the timestamp, rewritten in place each sample.

    ``parts`` are bytes, ``DOUBLE`` slots and ``Stamp`` slots (all of one size); :meth:`fill`
    writes the doubles and the timestamp into their slots with one vectorised assignment each.
    """

    def __init__(self, parts: list[Part]):
        template, doubles_at, stamps_at, stamp_size = bytearray(), [], [], 0
        for part in parts:
            if part is DOUBLE:
                doubles_at.append(len(template))
                template += bytes(8)
            elif isinstance(part, Stamp):
                stamps_at.append(len(template))
                stamp_size = part.size
                template += bytes(part.size)
            else:
                template += part
        self._buffer = np.frombuffer(bytes(template), dtype=np.uint8).copy()
        self._double_bytes = (np.array(doubles_at, dtype=np.intp)[:, None] + np.arange(8)).ravel()
        self._stamp_bytes = np.array(stamps_at, dtype=np.intp)[:, None] + np.arange(stamp_size)

    def fill(self, values, stamp_field: bytes = b"") -> bytes:
        """The bytes with ``values`` (doubles, in slot order) and ``stamp_field`` in their slots."""
        self._buffer[self._double_bytes] = np.ascontiguousarray(values, dtype="<f8").ravel().view(np.uint8)
        if len(self._stamp_bytes):
            self._buffer[self._stamp_bytes] = np.frombuffer(stamp_field, dtype=np.uint8)
        return self._buffer.tobytes()
