"""The soft-joint tags: what a compiled URDF tells the solver beyond plain URDF.

A soft joint is an ordinary URDF joint (revolute for bend, lateral and twist, prismatic for
stretch) with one child element in softsim's XML namespace::

    <robot name="..." xmlns:softsim="https://softsim.dev/ns/urdf/1">
      <softsim:channel name="ch0" max_pressure_pa="60000" lag_s="0.05"
                       model="poly" parameters="2.1e-05 -8e-11"/>
      <joint name="f0_s3_bend" type="revolute">
        ...
        <softsim:soft_joint finger="f0" segment="3" dof="bend" channel="ch0"
                            stiffness="0.506" damping="0.0022" rest="0" bend_share="0.1"/>
      </joint>
    </robot>

Stock URDF parsers (urdfdom, pybullet, yourdfpy) skip elements they do not know, so the file
stays a valid URDF. Units: stiffness in N m/rad (N/m for stretch), damping in N m s/rad (N s/m
for stretch), rest in rad (m for stretch), pressure in Pa, lag in s. ``bend_share`` is the
fraction of the channel's calibrated tip bending angle this joint takes at rest (1/N for uniform
curvature over N bend joints); it is 0 for the DOFs pressure does not drive.
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.etree import ElementTree as ET

from softsim.description.urdf_source import UrdfSource, parse_urdf
from softsim.errors import Location
from softsim.physics.bending_map import BendingMap

NAMESPACE = "https://softsim.dev/ns/urdf/1"
PREFIX = "softsim"
DOFS = ("bend", "lateral", "twist", "stretch")

_SOFT_JOINT = f"{{{NAMESPACE}}}soft_joint"
_CHANNEL = f"{{{NAMESPACE}}}channel"


@dataclass(frozen=True)
class SoftJointTag:
    """The solver's view of one soft-joint DOF (one URDF joint)."""

    joint_name: str
    finger: str
    segment: int
    dof: str
    channel: str
    stiffness: float
    damping: float
    rest: float = 0.0
    bend_share: float = 0.0

    def attributes(self) -> dict[str, str]:
        """XML attributes of the tag, numbers written with full precision (repr)."""
        return {
            "finger": self.finger,
            "segment": str(self.segment),
            "dof": self.dof,
            "channel": self.channel,
            "stiffness": repr(float(self.stiffness)),
            "damping": repr(float(self.damping)),
            "rest": repr(float(self.rest)),
            "bend_share": repr(float(self.bend_share)),
        }


@dataclass(frozen=True)
class ChannelTag:
    """One air channel: its pressure limit, first-order lag, and pressure-to-bending map."""

    name: str
    max_pressure_pa: float
    lag_s: float
    model: str
    parameters: tuple[float, ...]

    def attributes(self) -> dict[str, str]:
        return {
            "name": self.name,
            "max_pressure_pa": repr(float(self.max_pressure_pa)),
            "lag_s": repr(float(self.lag_s)),
            "model": self.model,
            "parameters": " ".join(repr(float(p)) for p in self.parameters),
        }


def register_namespace() -> None:
    """Make ElementTree write the namespace with the ``softsim:`` prefix."""
    ET.register_namespace(PREFIX, NAMESPACE)


def urdf_text(robot: ET.Element) -> str:
    """Serialise a URDF tree with the softsim prefix and one element per line.

    pybullet's URDF reader splits lines longer than its read buffer and inserts a newline at the
    cut, which breaks an attribute in two (``XML_ERROR_PARSING_ATTRIBUTE ... name=pa``) for a
    long single-line file; indenting keeps every line short.
    """
    register_namespace()
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def soft_joint_element(tag: SoftJointTag) -> ET.Element:
    """The ``<softsim:soft_joint>`` element to append inside the URDF ``<joint>``."""
    return ET.Element(_SOFT_JOINT, tag.attributes())


def channel_element(tag: ChannelTag) -> ET.Element:
    """The ``<softsim:channel>`` element to append inside ``<robot>``."""
    return ET.Element(_CHANNEL, tag.attributes())


def read_soft_tags(urdf_text: str) -> tuple[list[SoftJointTag], list[ChannelTag]]:
    """Read every soft-joint and channel tag of a compiled URDF, in document order (checked as
    :func:`soft_tags_of` checks them)."""
    return soft_tags_of(parse_urdf(urdf_text, Location(), text_is_the_file=False))


def soft_tags_of(source: UrdfSource) -> tuple[list[SoftJointTag], list[ChannelTag]]:
    """The soft-joint and channel tags of a parsed URDF, checked: every attribute there and a
    sound value, channel names unique, every soft joint's channel defined. A problem is a
    SoftsimError at the tag (its line where the source has positions)."""
    channels: dict[str, ChannelTag] = {}
    for element in source.root.iter(_CHANNEL):
        tag = _channel_tag(source, element)
        if tag.name in channels:
            raise source.error(element, f"channel[{tag.name}]", f"two channels are named {tag.name!r}")
        channels[tag.name] = tag
    joints = []
    for joint in source.root.findall("joint"):
        element = joint.find(_SOFT_JOINT)
        if element is not None:
            tag = _soft_joint_tag(source, joint.get("name"), element)
            if tag.channel not in channels:
                raise source.error(element, f"joint[{tag.joint_name}].soft_joint.channel",
                                   f"channel {tag.channel!r} does not exist (channels: {', '.join(channels)})")
            joints.append(tag)
    return joints, list(channels.values())


def _soft_joint_tag(source: UrdfSource, joint_name: str, element: ET.Element) -> SoftJointTag:
    """One ``<softsim:soft_joint>`` of joint ``joint_name``, checked."""
    where = f"joint[{joint_name}].soft_joint"
    dof = source.text(element, "dof", where)
    if dof not in DOFS:
        raise source.error(element, f"{where}.dof", f"must be one of {', '.join(DOFS)} (got {dof!r})")
    segment = source.number(element, "segment", where, at_least=0)
    if not segment.is_integer():
        raise source.error(element, f"{where}.segment", f"must be a whole number (got {element.get('segment')!r})")
    return SoftJointTag(
        joint_name=joint_name,
        finger=source.text(element, "finger", where),
        segment=int(segment),
        dof=dof,
        channel=source.text(element, "channel", where),
        stiffness=source.number(element, "stiffness", where, greater_than=0),
        damping=source.number(element, "damping", where, at_least=0),
        rest=source.number(element, "rest", where, default=0.0),
        bend_share=source.number(element, "bend_share", where, default=0.0, at_least=0),
    )


def _channel_tag(source: UrdfSource, element: ET.Element) -> ChannelTag:
    """One ``<softsim:channel>``, checked (its bending map as :class:`BendingMap` checks it)."""
    name = source.name(element, "channel")
    where = f"channel[{name}]"
    model = source.text(element, "model", where)
    text = element.get("parameters", "")
    try:
        parameters = tuple(float(x) for x in text.split())
    except ValueError:
        raise source.error(element, f"{where}.parameters",
                           f"must be numbers separated by spaces (got {text!r})") from None
    try:
        BendingMap(model, parameters)
    except ValueError as error:
        raise source.error(element, where, str(error)) from None
    return ChannelTag(
        name=name,
        max_pressure_pa=source.number(element, "max_pressure_pa", where, greater_than=0),
        lag_s=source.number(element, "lag_s", where, default=0.0, at_least=0),
        model=model,
        parameters=parameters,
    )
