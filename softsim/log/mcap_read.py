"""Read a trial's MCAP log back as arrays: joint states, inner force, pressures, events, metadata.

The file is read in one linear pass (mcap's stream reader) after its record framing was walked
once, so a log whose process died before ``on_end`` (no summary, a torn last chunk) still
yields everything up to its last whole record; ``TrialLog.complete`` says whether the file was
closed properly. Damage is an error, never a silent or partial reading of a closed file, nor a
Python exception from the decoders: a file that ends with the MCAP magic (it was closed) must
hold whole records up to its footer, pass every CRC the writer wrote (each chunk's contents,
the data section, the summary) and decode; a file that was not closed is read up to its last
whole record, whose CRCs (chunks) it must pass. Either way a damaged file raises a
``SoftsimError`` at the file saying what is wrong and where (byte offset).
"""

from __future__ import annotations

import io
import json
import struct
import zlib
from bisect import bisect_right
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.opcode import Opcode
from mcap.records import Channel, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, StreamReader
from mcap_protobuf.decoder import DecoderFactory

from softsim.errors import Location, SoftsimError
from softsim.log.colour_scale import METADATA_NAME as COLOUR_SCALE_METADATA
from softsim.log.colour_scale import ColourScale

_READ_TOPICS = ("/joint_states", "/pressure", "/events")
_MCAP_MAGIC = b"\x89MCAP0\r\n"  # the 8 bytes every MCAP file starts (and a closed one ends) with
_RECORD_HEAD = struct.Struct("<BQ")  # every record: opcode, length of what follows
_FOOTER_BODY = struct.Struct("<QQI")  # summary start, summary offset start, summary CRC
_FOOTER_SIZE = _RECORD_HEAD.size + _FOOTER_BODY.size
_OPCODES = {int(opcode): opcode.name.lower().replace("_", " ") for opcode in Opcode}


@dataclass
class TrialLog:
    """What a trial log holds, as arrays over samples (times in s from the trial's start)."""

    path: Path
    complete: bool
    metadata: dict[str, dict[str, str]]
    joint_names: tuple[str, ...] = ()
    time_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    joint_position: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # rad, m
    joint_velocity: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    joint_effort: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # N m, N
    pressure_time_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    pressure_pa: dict[str, np.ndarray] = field(default_factory=dict)
    events: list[tuple[float, str]] = field(default_factory=list)  # (time s, message)

    @property
    def colour_scale(self) -> ColourScale | None:
        """The inner-force colour scale written into the file, if any."""
        record = self.metadata.get(COLOUR_SCALE_METADATA)
        return ColourScale.from_metadata(record) if record else None

    @property
    def outcome(self) -> str | None:
        """The trial's outcome, from the ``outcome`` metadata record (None if it never ended)."""
        return self.metadata.get("outcome", {}).get("outcome")

    @property
    def soft_joints(self) -> list[dict[str, str]]:
        """Each soft DOF's name, dof, finger and segment, from the ``soft_joints`` record."""
        record = self.metadata.get("soft_joints")
        if not record or not record.get("names"):
            return []
        columns = {key: record[key].split(",") for key in ("names", "dofs", "fingers", "segments")}
        return [{"name": n, "dof": d, "finger": f, "segment": s}
                for n, d, f, s in zip(columns["names"], columns["dofs"], columns["fingers"], columns["segments"])]

    def efforts_of(self, names) -> np.ndarray:
        """Effort columns (samples x joints) of the named joints, N m (N for stretch)."""
        column = {name: i for i, name in enumerate(self.joint_names)}
        unknown = [name for name in names if name not in column]
        if unknown:
            known = f"e.g. {', '.join(self.joint_names[:4])}" if self.joint_names else "none"
            raise SoftsimError(f"unknown joint(s) {', '.join(unknown)}: the log has "
                               f"{len(self.joint_names)} joints ({known})", Location(self.path))
        return self.joint_effort[:, [column[name] for name in names]]


def read_trial_log(path: str | Path) -> TrialLog:
    """Read ``/joint_states``, ``/pressure``, ``/events`` and all metadata of a trial's MCAP.

    A file that was not closed (``complete`` False) is read up to its last whole record; a
    damaged file (see the module docstring) raises a SoftsimError at the file.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as error:
        raise SoftsimError(f"cannot read the trial log: {error}", Location(path)) from None
    framing = _Framing.of(path, data)
    log = _Records(path, framing).read()
    if framing.closed:
        _check_summary(path, data, log.footer)
    return log.trial_log()


@dataclass(frozen=True)
class _Framing:
    """The file's top-level records, walked by their length fields (no record is parsed)."""

    closed: bool  # it ends with the MCAP magic after a footer: on_end finished it
    starts: tuple[int, ...]  # byte offset of each whole record
    opcodes: tuple[int, ...]
    ends: frozenset[int]  # byte offset just past each whole record
    whole_end: int  # byte offset just past the last whole record
    readable: bytes  # what the stream reader reads: the file, or its whole records closed by a footer

    @classmethod
    def of(cls, path: Path, data: bytes) -> _Framing:
        """Walk the records; raise at a damaged file, cut a file that was not closed at its torn end.

        A file that ends with the magic was closed: its records must fit exactly between the
        magics, the last one its footer. Any other file was not closed (the process died, or
        the file was cut short): its last record may be torn (it claims more bytes than are
        left, or the rest is zeros, as a crashed file system leaves it) and is left out.
        """
        size = len(data)
        magic = len(_MCAP_MAGIC)
        if not data.startswith(_MCAP_MAGIC):
            if not data:
                raise SoftsimError("not an MCAP file: it is empty (0 bytes)", Location(path))
            if _MCAP_MAGIC.startswith(data):
                raise SoftsimError(f"not an MCAP file: cut off after {size} bytes, inside the 8 bytes of "
                                   "the MCAP magic; nothing was written", Location(path))
            raise SoftsimError("not an MCAP file (it does not start with the MCAP magic bytes)", Location(path))
        closed = size >= 2 * magic + _FOOTER_SIZE and data.endswith(_MCAP_MAGIC)
        end = size - magic if closed else size
        starts, opcodes, offset = [], [], magic
        while offset < end:
            if end - offset < _RECORD_HEAD.size:
                if closed:
                    raise _damaged(path, f"{end - offset} bytes at byte {offset}, before the closing magic, "
                                         "are no record")
                break  # a torn record header
            opcode, length = _RECORD_HEAD.unpack_from(data, offset)
            if opcode not in _OPCODES:
                if not closed and not any(memoryview(data)[offset:]):
                    break  # zeros: the file was written no further
                raise _damaged(path, f"byte {offset} starts a record of unknown opcode 0x{opcode:02x}")
            if length > end - offset - _RECORD_HEAD.size:
                if closed:
                    raise _damaged(path, f"the {_OPCODES[opcode]} record at byte {offset} claims {length} "
                                         f"bytes, past the closing magic at byte {end}")
                break  # torn: the process died while writing it, or the file was cut short
            starts.append(offset)
            opcodes.append(opcode)
            offset += _RECORD_HEAD.size + length
            if opcode == Opcode.FOOTER:
                break
        if not starts:
            raise SoftsimError(f"holds no whole record after the MCAP magic ({size} bytes): it was cut off "
                               "before its header was written", Location(path))
        if opcodes[0] != Opcode.HEADER:
            raise _damaged(path, f"its first record (byte {magic}) is a {_OPCODES[opcodes[0]]} record, not the header")
        footer = opcodes[-1] == Opcode.FOOTER
        if closed and not (footer and offset == end):
            what = (f"its footer (byte {starts[-1]}) is followed by {end - offset} more bytes" if footer else
                    "it ends with the MCAP magic, but no footer comes before it")
            raise _damaged(path, what)
        if not closed and footer:
            raise _damaged(path, f"it has a footer (byte {starts[-1]}) but does not end with the MCAP magic after "
                                 f"it ({size - offset} bytes follow): cut off or overwritten in its last bytes")
        ends = frozenset(start + _RECORD_HEAD.size + _RECORD_HEAD.unpack_from(data, start)[1] for start in starts)
        readable = data
        if not closed:  # the whole records, then a footer of no summary, so the reader stops cleanly
            readable = (data[:offset] + _RECORD_HEAD.pack(Opcode.FOOTER, _FOOTER_BODY.size)
                        + _FOOTER_BODY.pack(0, 0, 0) + _MCAP_MAGIC)
            ends |= {offset + _FOOTER_SIZE}
        return cls(closed, tuple(starts), tuple(opcodes), ends, offset, readable)

    def record_at(self, position: int) -> str:
        """Which record holds byte ``position`` (for errors)."""
        if position >= self.whole_end:
            return "the closing magic" if self.closed else f"the end of its whole records (byte {self.whole_end})"
        row = bisect_right(self.starts, position) - 1
        if row < 0:
            return "the MCAP magic"
        return f"the {_OPCODES[self.opcodes[row]]} record at byte {self.starts[row]}"


class _WholeReads(io.BytesIO):
    """Bytes whose reads return all that was asked for: a field that claims more bytes than
    the data holds is damage, not a shorter string (mcap's stream returns what there is)."""

    def read(self, size: int | None = -1) -> bytes:
        data = super().read(size)
        if size is not None and size > 0 and len(data) < size:
            raise EOFError(f"a field claims {size} bytes, {len(data)} are left")
        return data


@dataclass
class _Records:
    """The records of a walked file, read by mcap's stream reader with every CRC checked."""

    path: Path
    framing: _Framing
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    decoders: dict[int, object] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    joint_names: tuple[str, ...] | None = None
    joints: list[tuple[float, list[float], list[float], list[float]]] = field(default_factory=list)
    pressure_names: tuple[str, ...] | None = None
    pressures: list[tuple[float, list[float]]] = field(default_factory=list)
    events: list[tuple[float, str]] = field(default_factory=list)
    footer: Footer | None = None

    def read(self) -> _Records:
        """Every record, in file order; any failure is the file's damage, located."""
        framing = self.framing
        stream = _WholeReads(framing.readable)
        reader = StreamReader(stream, validate_crcs=True, record_size_limit=len(framing.readable))
        try:
            for record in reader.records:
                if stream.tell() not in framing.ends:  # a record read past its own length
                    raise ValueError("a record's fields run past the record's length")
                self._take(record)
            if stream.tell() != len(framing.readable):
                raise ValueError("the reader stopped before the end of the file")
        except Exception as error:  # noqa: BLE001 - decoders of damaged bytes raise anything
            # (mcap's errors, CRC mismatches, zstd, protobuf, struct, json, unicode, overflow...)
            where = framing.record_at(max(stream.tell() - 1, 0))
            what = str(error) or type(error).__name__
            if isinstance(error, CRCValidationError) and isinstance(error.record, DataEnd):
                what = f"the data section (all bytes before it) fails its CRC ({error})"
            raise _damaged(self.path, f"{where} does not read: {what}") from None
        return self

    def _take(self, record) -> None:
        """Note a record: schemas, channels and metadata by name, the footer, the messages read."""
        if isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel):
            self.channels[record.id] = record
        elif isinstance(record, Metadata):
            self.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Footer):
            self.footer = record
        elif isinstance(record, Message):
            self._take_message(record)

    def _take_message(self, message: Message) -> None:
        channel = self.channels.get(message.channel_id)
        if channel is None:
            raise ValueError(f"a message names channel {message.channel_id}, which no channel record before it defines")
        if channel.topic not in _READ_TOPICS:
            return
        time_s = message.log_time * 1e-9
        if channel.topic == "/pressure":
            pressure = json.loads(message.data)["pressure_pa"]
            names = tuple(pressure)
            if self.pressure_names is None:
                self.pressure_names = names
            elif names != self.pressure_names:
                raise ValueError(f"/pressure at t={time_s:.6f} s has channels {', '.join(names)}, the first had "
                                 f"{', '.join(self.pressure_names)}")
            self.pressures.append((time_s, [_number(pressure[name]) for name in names]))
            return
        decoded = self._decoder(channel)(message.data)
        if channel.topic == "/events":
            self.events.append((time_s, str(decoded.message)))
            return
        names = tuple(j.name for j in decoded.joints)
        if self.joint_names is None:
            self.joint_names = names
        elif names != self.joint_names:
            raise ValueError(f"/joint_states at t={time_s:.6f} s has {len(names)} joints, the first had "
                             f"{len(self.joint_names)}")
        self.joints.append((time_s, [j.position for j in decoded.joints], [j.velocity for j in decoded.joints],
                            [j.effort for j in decoded.joints]))

    def _decoder(self, channel: Channel):
        """The protobuf decoder of a channel's schema (made once per channel)."""
        decoder = self.decoders.get(channel.id)
        if decoder is None:
            schema = self.schemas.get(channel.schema_id)
            if schema is None:
                raise ValueError(f"channel {channel.topic} names schema {channel.schema_id}, which no schema "
                                 "record before it defines")
            decoder = DecoderFactory().decoder_for(channel.message_encoding, schema)
            if decoder is None:
                raise ValueError(f"channel {channel.topic} has message encoding {channel.message_encoding!r}, "
                                 "not protobuf")
            self.decoders[channel.id] = decoder
        return decoder

    def trial_log(self) -> TrialLog:
        """What was read, as arrays over samples."""
        log = TrialLog(path=self.path, complete=self.framing.closed, metadata=self.metadata, events=self.events)
        if self.joints:
            log.joint_names = self.joint_names
            log.time_s = np.array([t for t, _, _, _ in self.joints])
            log.joint_position = np.array([q for _, q, _, _ in self.joints], dtype=float)
            log.joint_velocity = np.array([v for _, _, v, _ in self.joints], dtype=float)
            log.joint_effort = np.array([e for _, _, _, e in self.joints], dtype=float)
        if self.pressures:
            log.pressure_time_s = np.array([t for t, _ in self.pressures])
            values = np.array([v for _, v in self.pressures], dtype=float)
            log.pressure_pa = {name: values[:, i] for i, name in enumerate(self.pressure_names)}
        return log


def _number(value) -> float:
    """A JSON number (bool is not one)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{value!r} is not a number")
    return float(value)


def _check_summary(path: Path, data: bytes, footer: Footer | None) -> None:
    """The summary section (the index Foxglove seeks with) and the footer's own fields against
    the footer's CRC, which mcap's stream reader does not check."""
    if footer is None or footer.summary_crc == 0:  # 0: the writer wrote none
        return
    footer_start = len(data) - len(_MCAP_MAGIC) - _FOOTER_SIZE
    start = footer.summary_start or footer_start
    if not 0 < start <= footer_start:
        raise _damaged(path, f"its footer puts the summary at byte {start}, outside the file")
    crc = zlib.crc32(memoryview(data)[start:len(data) - len(_MCAP_MAGIC) - 4])
    if crc != footer.summary_crc:
        raise _damaged(path, f"its summary section (bytes {start}-{footer_start}, the index) or its footer "
                             f"fails the footer's CRC (expected {footer.summary_crc}, calculated {crc})")


def _damaged(path: Path, what: str) -> SoftsimError:
    return SoftsimError(f"damaged trial log: {what}", Location(path))
