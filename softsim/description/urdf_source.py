"""A URDF read for checking: its elements with their ``line:col``, and the checks softsim makes
before it accepts one.

The text of a ``.urdf`` file is the file itself, so its problems are reported at the element's
``file:line:col``. The text xacro writes for a ``.urdf.xacro`` (or the compiler for a YAML
description) is not what the user wrote: its problems are reported at the given location (the
file, or the description's top), the field path naming the element, e.g.
``link[palm].inertial.mass``.

:func:`check_structure` refuses what pybullet would refuse or simulate wrongly: a joint naming a
link that does not exist, links not joined into one tree, a mass that is not > 0 and finite, a
negative or non-finite moment of inertia, a joint limit that is not a number.
:func:`check_inertial` with ``solid`` also refuses an inertia no real body has (the links of an
object to pick are held to it; robot descriptions keep the checks above). Two things in a robot
are changed, with a note, rather than refused: :func:`repair_inertias` and
:func:`fill_missing_inertials`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from xml.etree import ElementTree as ET
from xml.parsers import expat

import numpy as np

from softsim.description import urdf_elements as ue
from softsim.errors import Location, SoftsimError
from softsim.source import ROOT_FIELD

LIMIT_ATTRIBUTES = ("lower", "upper", "effort", "velocity")
INERTIA_DIAGONAL = ("ixx", "iyy", "izz")
INERTIA_OFF_DIAGONAL = ("ixy", "ixz", "iyz")
TRIANGLE_SLACK = 1e-6
"""Relative slack of the triangle inequality of principal moments, for the rounding of a file's
digits (a thin plate's largest moment is exactly the sum of the other two)."""


@dataclass(frozen=True)
class UrdfSource:
    """A parsed URDF and where its problems are reported.

    ``positions`` maps each element to its 1-based (line, column) in the file at ``location``;
    it is empty when the text is not that file (xacro output, a compiled description).
    """

    root: ET.Element
    location: Location
    positions: dict[ET.Element, tuple[int, int]]

    def error(self, element: ET.Element, field_path: str, message: str) -> SoftsimError:
        """A SoftsimError about ``element``, at its line and column where known."""
        if element in self.positions:
            return SoftsimError(message, Location(self.location.file, *self.positions[element]), field_path)
        return SoftsimError(message, self.location, field_path)

    def text(self, element: ET.Element, attribute: str, field_path: str) -> str:
        """The text of ``element``'s ``attribute``, which must be there."""
        text = element.get(attribute)
        if text is None:
            raise self.error(element, field_path, f"attribute {attribute!r} required")
        return text

    def number(self, element: ET.Element, attribute: str, field_path: str, *, default: float | None = None,
               greater_than: float | None = None, at_least: float | None = None) -> float:
        """The finite number in ``element``'s ``attribute`` (``default`` when it is absent and a
        default is given), checked against the bounds given."""
        if attribute not in element.attrib and default is not None:
            return default
        text = self.text(element, attribute, field_path)
        where = f"{field_path}.{attribute}"
        try:
            value = float(text)
        except ValueError:
            raise self.error(element, where, f"must be a number (got {text!r})") from None
        if not math.isfinite(value):
            raise self.error(element, where, f"must be a finite number (got {text!r})")
        if greater_than is not None and not value > greater_than:
            raise self.error(element, where, f"must be > {greater_than:g} (got {text!r})")
        if at_least is not None and not value >= at_least:
            raise self.error(element, where, f"must be >= {at_least:g} (got {text!r})")
        return value

    def vector(self, element: ET.Element | None, attribute: str, field_path: str) -> tuple[float, float, float]:
        """The three finite numbers in ``element``'s ``attribute`` (an origin's ``xyz`` or ``rpy``);
        zeros when the element or the attribute is absent, as in URDF."""
        if element is None or attribute not in element.attrib:
            return (0.0, 0.0, 0.0)
        text = element.get(attribute)
        try:
            values = tuple(float(word) for word in text.split())
        except ValueError:
            values = ()
        if len(values) != 3 or not all(math.isfinite(value) for value in values):
            raise self.error(element, f"{field_path}.{attribute}", f"must be three finite numbers (got {text!r})")
        return values

    def name(self, element: ET.Element, field_path: str) -> str:
        """The ``name`` attribute of a link, joint or channel; an error when it has none."""
        name = element.get("name")
        if not name:
            raise self.error(element, field_path, f"a <{element.tag}> needs a name")
        return name


def parse_urdf(text: str, location: Location, *, text_is_the_file: bool) -> UrdfSource:
    """Parse URDF ``text``; with ``text_is_the_file``, record every element's line and column.

    Not well-formed XML is a SoftsimError at the parser's line and column (when the text is the
    file) or at ``location``.
    """
    builder = ET.TreeBuilder()
    positions: dict[ET.Element, tuple[int, int]] = {}
    parser = expat.ParserCreate(namespace_separator="}")

    def start(tag: str, attributes: dict[str, str]) -> None:
        element = builder.start(_clark(tag), {_clark(k): v for k, v in attributes.items()})
        if text_is_the_file:
            positions[element] = (parser.CurrentLineNumber, parser.CurrentColumnNumber + 1)

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: builder.end(_clark(tag))
    parser.CharacterDataHandler = builder.data
    try:
        parser.Parse(text, True)
    except expat.ExpatError as error:
        where = Location(location.file, error.lineno, error.offset + 1) if text_is_the_file else location
        raise SoftsimError(f"not valid XML: {expat.ErrorString(error.code)}", where, ROOT_FIELD) from None
    return UrdfSource(builder.close(), location, positions)


def _clark(name: str) -> str:
    """expat's ``uri}local`` name in ElementTree's ``{uri}local`` form."""
    return "{" + name if "}" in name else name


def check_structure(source: UrdfSource) -> None:
    """Refuse a URDF pybullet could not load or would simulate wrongly (see the module docstring)."""
    robot = source.root
    if robot.tag != "robot":
        raise source.error(robot, ROOT_FIELD, f"the root element is <{robot.tag}>, a URDF's is <robot>")
    links = check_elements(source)
    parent_of: dict[str, str] = {}
    children: dict[str, list[str]] = {}
    for joint in robot.findall("joint"):
        name = joint.get("name")
        child = joint.find("child").get("link")
        if child in parent_of:
            raise source.error(joint.find("child"), f"joint[{name}].child",
                               f"link {child!r} is already the child of joint {parent_of[child]!r}")
        parent_of[child] = name
        children.setdefault(joint.find("parent").get("link"), []).append(child)
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        raise source.error(robot, ROOT_FIELD, f"has {len(roots)} root links {roots[:4]}; the links must form one "
                                              "tree: every link but one is the child of a joint")
    reached, stack = set(), roots[:]
    while stack:
        name = stack.pop()
        reached.add(name)
        stack.extend(children.get(name, []))
    for name, link in links.items():
        if name not in reached:
            raise source.error(link, f"link[{name}]", f"link {name!r} is in a loop of joints, not below {roots[0]!r}")


def check_elements(source: UrdfSource) -> dict[str, ET.Element]:
    """Check every link and joint on its own (names unique, a joint's links exist, inertials and
    limits are sound numbers); return the links by name."""
    robot = source.root
    links = _by_name(source, robot.findall("link"))
    for link_name, link in links.items():
        check_inertial(source, link, f"link[{link_name}].inertial")
    for name, joint in _by_name(source, robot.findall("joint")).items():
        for role in ("parent", "child"):
            element = joint.find(role)
            where = f"joint[{name}].{role}"
            if element is None or not element.get("link"):
                raise source.error(joint if element is None else element, where, f'needs a <{role} link="..."/>')
            if element.get("link") not in links:
                raise source.error(element, where, f"link {element.get('link')!r} does not exist")
        limit = joint.find("limit")
        for attribute in LIMIT_ATTRIBUTES if limit is not None else ():
            source.number(limit, attribute, f"joint[{name}].limit", default=0.0)
    return links


def _by_name(source: UrdfSource, elements: list[ET.Element]) -> dict[str, ET.Element]:
    """Links or joints by name; a nameless one or a name used twice is an error."""
    named: dict[str, ET.Element] = {}
    for element in elements:
        name = source.name(element, element.tag)
        if name in named:
            raise source.error(element, f"{element.tag}[{name}]", f"two <{element.tag}>s are named {name!r}")
        named[name] = element
    return named


def check_inertial(source: UrdfSource, link: ET.Element, where: str, *,
                   solid: bool = False) -> tuple[float, np.ndarray] | None:
    """A link's ``<inertial>`` checked: its mass (kg) and inertia matrix (kg m^2, about the centre
    of mass, in the inertial frame), None when the link has none.

    Always: mass >= 0 and finite (0 is pybullet's static link, as pybullet_data's kuka_iiwa base),
    inertia diagonal >= 0 and finite. With ``solid``: mass > 0, an ``<inertia>`` given, and the
    inertia of a real body: positive principal moments, the largest at most the sum of the other
    two (Ixx + Iyy - Izz is twice the mass's second moment along z, never negative).
    """
    inertial = link.find("inertial")
    if inertial is None:
        return None
    mass = inertial.find("mass")
    if mass is None:
        raise source.error(inertial, where, 'needs a <mass value="..."/> (kg)')
    mass_kg = source.number(mass, "value", f"{where}.mass", greater_than=0 if solid else None,
                            at_least=None if solid else 0)
    inertia = inertial.find("inertia")
    if inertia is None and solid:
        raise source.error(inertial, where, 'needs an <inertia ixx="..." .../> (kg m2)')
    values = dict.fromkeys(INERTIA_DIAGONAL + INERTIA_OFF_DIAGONAL, 0.0)
    if inertia is not None:
        values = {attribute: source.number(inertia, attribute, f"{where}.inertia", default=0.0,
                                           at_least=0 if attribute in INERTIA_DIAGONAL else None)
                  for attribute in values}
    tensor = np.array([[values["ixx"], values["ixy"], values["ixz"]],
                       [values["ixy"], values["iyy"], values["iyz"]],
                       [values["ixz"], values["iyz"], values["izz"]]])
    if solid:
        _check_real_body(source, inertia, f"{where}.inertia", tensor)
    return mass_kg, tensor


def repair_inertias(source: UrdfSource) -> tuple[str, ...]:
    """Replace in ``source`` each link inertia that no body has by the nearest that a body has
    (:func:`~softsim.description.urdf_elements.nearest_real_inertia`): pybullet would give that
    link zero rotational inertia instead (its "Bad inertia tensor properties" warning). Returns
    a note per link replaced, located. pybullet_data's xArm 6 has two such links (link2, link3:
    the largest principal moment above the sum of the other two by 0.6 % and 13 %)."""
    notes = []
    for link in source.root.findall("link"):
        where = f"link[{link.get('name')}].inertial"
        inertial = check_inertial(source, link, where)
        repaired = None if inertial is None or inertial[0] == 0 else ue.nearest_real_inertia(inertial[1])
        if repaired is None:
            continue
        inertia = link.find("inertial").find("inertia")
        before, after = (", ".join(f"{m:.4g}" for m in np.linalg.eigvalsh(t)) for t in (inertial[1], repaired))
        for row, column in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
            inertia.set(f"i{'xyz'[row]}{'xyz'[column]}", ue.number(repaired[row, column]))
        notes.append(str(source.error(inertia, f"{where}.inertia", f"principal moments {before} kg m2 break the "
                                      "triangle inequality (pybullet would zero them); using the nearest a body "
                                      f"can have, {after} kg m2, on the same axes")))
    return tuple(notes)


def fill_missing_inertials(source: UrdfSource) -> tuple[str, ...]:
    """Give each link that a joint moves and that has no ``<inertial>`` an explicit tiny one
    (:data:`~softsim.description.urdf_elements.TINY_MASS_KG`, ``TINY_INERTIA_KG_M2``); returns a
    note per link, located. Such a link is massless in URDF, and so it is when merged into its
    carrier (:func:`~softsim.description.fixed_frames.merge_fixed_links`), but pybullet gives a
    moving one 1 kg and 1 kg m2; the base (fixed in the scene) and fixed links are left as they are."""
    links = {link.get("name"): link for link in source.root.findall("link")}
    notes = []
    for joint in source.root.findall("joint"):
        link = links.get(joint.find("child").get("link"))
        if joint.get("type") == "fixed" or link is None or link.find("inertial") is not None:
            continue
        link.insert(0, ue.inertial())
        notes.append(str(source.error(link, f"link[{link.get('name')}]", (
            f"has no <inertial>, so it is massless (pybullet would give it 1 kg and 1 kg m2); using "
            f"{ue.TINY_MASS_KG:g} kg and {ue.TINY_INERTIA_KG_M2:g} kg m2, for joint {joint.get('name')!r} to move it"))))
    return tuple(notes)


def _check_real_body(source: UrdfSource, inertia: ET.Element, where: str, tensor: np.ndarray) -> None:
    """Refuse an inertia matrix no body has: a principal moment <= 0, or the largest above the sum
    of the other two (beyond :data:`TRIANGLE_SLACK`)."""
    low, middle, high = np.linalg.eigvalsh(tensor)
    moments = f"principal moments {low:.4g}, {middle:.4g}, {high:.4g} kg m2"
    if not low > 0.0:
        raise source.error(inertia, where, f"{moments}: a solid body's are all > 0")
    if high > (low + middle) * (1.0 + TRIANGLE_SLACK):
        raise source.error(inertia, where, f"{moments}: no body has these, the largest must be at most "
                                           "the sum of the other two (Ixx + Iyy >= Izz)")
