"""Read a trial's MCAP log back as arrays: joint states, inner force, pressures, events, metadata.

The file is read in one linear pass (mcap's stream reader), so a log whose process died before
``on_end`` (no summary, a torn last chunk) still yields everything up to its last whole
record; ``TrialLog.complete`` says whether the file was closed properly.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

from softsim.errors import Location, SoftsimError
from softsim.log.colour_scale import METADATA_NAME as COLOUR_SCALE_METADATA
from softsim.log.colour_scale import ColourScale

_READ_TOPICS = ("/joint_states", "/pressure", "/events")
_MCAP_MAGIC = b"\x89MCAP0\r\n"  # the 8 bytes every MCAP file starts with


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
    """Read ``/joint_states``, ``/pressure``, ``/events`` and all metadata of a trial's MCAP."""
    path = Path(path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders: dict[int, object] = {}
    factory = DecoderFactory()
    metadata: dict[str, dict[str, str]] = {}
    joints: list = []
    pressures: list = []
    events: list[tuple[float, str]] = []
    complete = False
    try:
        with open(path, "rb") as stream:
            # Checked here because the stream reader's bad-magic error would pass for a torn tail.
            if stream.read(len(_MCAP_MAGIC)) != _MCAP_MAGIC:
                raise SoftsimError("not an MCAP file (it does not start with the MCAP magic bytes)",
                                   Location(path))
            stream.seek(0)
            try:
                for record in StreamReader(stream).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Metadata):
                        metadata[record.name] = dict(record.metadata)
                    elif isinstance(record, Footer):
                        complete = True
                    elif isinstance(record, Message):
                        channel = channels[record.channel_id]
                        if channel.topic not in _READ_TOPICS:
                            continue
                        time_s = record.log_time * 1e-9
                        if channel.topic == "/pressure":
                            pressures.append((time_s, json.loads(record.data)))
                            continue
                        if record.channel_id not in decoders:
                            decoders[record.channel_id] = factory.decoder_for(
                                channel.message_encoding, schemas.get(channel.schema_id))
                        decoded = decoders[record.channel_id](record.data)
                        if channel.topic == "/joint_states":
                            joints.append((time_s, decoded))
                        else:
                            events.append((time_s, decoded.message))
            except (McapError, struct.error, EOFError, ValueError):
                pass  # a torn tail: keep what was whole
    except OSError as error:
        raise SoftsimError(f"cannot read the trial log: {error}", Location(path)) from None
    log = TrialLog(path=path, complete=complete, metadata=metadata, events=events)
    if joints:
        log.joint_names = tuple(j.name for j in joints[0][1].joints)
        log.time_s = np.array([t for t, _ in joints])
        log.joint_position = np.array([[j.position for j in m.joints] for _, m in joints])
        log.joint_velocity = np.array([[j.velocity for j in m.joints] for _, m in joints])
        log.joint_effort = np.array([[j.effort for j in m.joints] for _, m in joints])
    if pressures:
        log.pressure_time_s = np.array([t for t, _ in pressures])
        names = list(pressures[0][1]["pressure_pa"])
        log.pressure_pa = {name: np.array([m["pressure_pa"][name] for _, m in pressures]) for name in names}
    return log
