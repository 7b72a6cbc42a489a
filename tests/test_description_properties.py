"""Property tests: random valid descriptions compile and load; random mutations never crash the loader."""

from __future__ import annotations

import contextlib
import copy
import math
import os

import pybullet as p
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from ruamel.yaml import YAML

from softsim.description.compiler import compile_file, write_urdf
from softsim.description.soft_tags import DOFS
from softsim.errors import SoftsimError

SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
DH_ARM = {
    "kind": "dh",
    "links": [
        {"a_m": 0.0, "alpha_rad": 1.5708, "d_m": 0.089},
        {"a_m": -0.425, "alpha_rad": 0.0, "d_m": 0.0},
        {"a_m": -0.392, "alpha_rad": 0.0, "d_m": 0.0},
        {"a_m": 0.0, "alpha_rad": 1.5708, "d_m": 0.109},
        {"a_m": 0.0, "alpha_rad": -1.5708, "d_m": 0.095},
        {"a_m": 0.0, "alpha_rad": 0.0, "d_m": 0.082},
    ],
}
URDF_ARM = {"kind": "urdf", "path": "pybullet_data:xarm/xarm6_robot.urdf", "flange_link": "link6"}

positive = st.floats(min_value=0.005, max_value=0.2, allow_nan=False)


def finger(side_max_m: float):
    """A random finger template whose section sides are at most ``side_max_m``."""
    return st.fixed_dictionaries(
        {  # always drawn: the description's default section may not fit between the roots
            "width_m": st.floats(min_value=0.005, max_value=side_max_m),
            "thickness_m": st.floats(min_value=0.005, max_value=side_max_m),
        },
        optional={
            "length_m": st.floats(min_value=0.02, max_value=0.2),
            "segments": st.integers(min_value=1, max_value=15),
            # a finger needs its bend DOF (its channel's air acts on nothing else); any others beside it
            "dofs": st.lists(st.sampled_from(DOFS[1:]), max_size=3, unique=True).map(lambda rest: ["bend", *rest]),
            "joint_placement": st.sampled_from(["midpoint", "ends"]),
            "material": st.fixed_dictionaries(
                {
                    "youngs_modulus_pa": st.floats(min_value=1e4, max_value=1e8),
                    "poisson_ratio": st.floats(min_value=0.0, max_value=0.499),
                    "density_kg_m3": st.floats(min_value=500, max_value=3000),
                }
            ),
            "damping": st.fixed_dictionaries({"ratio": st.floats(min_value=0.0, max_value=2.0)}),
        },
    )


ROOT_RADIUS_M = (0.015, 0.025)
"""Finger roots drawn this far from the palm axis: on both palms' faces (the box's inscribed
radius is 0.025 m), and far enough apart for sections that fit between them."""


def _side_max_m(count: int, spread_rad: float) -> float:
    """Largest section side with which ``count`` roots whose angles are at least ``spread_rad``
    apart, at the least radius, cannot overlap (their circumscribed circles are apart)."""
    if count == 1:
        return 0.03
    distance = 2 * ROOT_RADIUS_M[0] * math.sin(spread_rad / 2)
    return min(0.03, 0.99 * distance / math.sqrt(2))


@st.composite
def descriptions(draw):
    """A random valid description (plain data): fingers spread around the palm, their sections
    small enough not to overlap at the roots."""
    count = draw(st.integers(min_value=1, max_value=6))
    channel_count = draw(st.integers(min_value=1, max_value=count))
    channels = [
        {"name": f"c{i}", "max_pressure_pa": draw(st.floats(min_value=1e3, max_value=2e5)),
         "lag_s": draw(st.floats(min_value=0, max_value=0.5)),
         "calibration": draw(st.sampled_from([
             {"model": "poly2", "parameters": [3e-5, 2e-10]},
             {"model": "saturating", "parameters": [3.0, 4e4]},
         ]))}
        for i in range(channel_count)
    ]
    names = [f"c{i % channel_count}" for i in range(count)]
    spacing = 2 * math.pi / count
    if draw(st.booleans()):
        fingers = {"count": count, "channels": names, "template": draw(finger(_side_max_m(count, spacing))),
                   "radius_m": draw(st.floats(*ROOT_RADIUS_M))}
    else:  # each at its own angle, within an eighth of the spacing of an even spread
        side_max = _side_max_m(count, 0.75 * spacing)
        fingers = [{**draw(finger(side_max)), "channel": names[i], "radius_m": draw(st.floats(*ROOT_RADIUS_M)),
                    "angle_rad": i * spacing + draw(st.floats(-spacing / 8, spacing / 8))} for i in range(count)]
    palm = draw(st.sampled_from([
        {"shape": "cylinder", "radius_m": 0.04, "height_m": 0.02, "mass_kg": 0.1},
        {"shape": "box", "size_m": [0.08, 0.05, 0.02], "mass_kg": 0.2},
    ]))
    return {
        "name": "random",
        "arm": copy.deepcopy(draw(st.sampled_from([DH_ARM, URDF_ARM]))),
        "mount": {"xyz_m": [0.0, 0.0, draw(st.floats(0, 0.05))], "rpy_rad": [3.14159, 0.0, draw(st.floats(-3, 3))]},
        "gripper": {"palm": palm, "fingers": fingers},
        "actuation": {"channels": channels},
    }


def _write_yaml(data, path):
    yaml = YAML(typ="safe", pure=True)
    with open(path, "w") as stream:
        yaml.dump(data, stream)


@contextlib.contextmanager
def _pybullet():
    saved = os.dup(1)
    with open(os.devnull, "w") as devnull:
        os.dup2(devnull.fileno(), 1)
        try:
            client = p.connect(p.DIRECT)
        finally:
            os.dup2(saved, 1)
            os.close(saved)
    try:
        yield client
    finally:
        p.disconnect(client)


@SETTINGS
@given(data=descriptions())
def test_random_valid_descriptions_compile_and_load(tmp_path, data):
    source = tmp_path / "random.yaml"
    _write_yaml(data, source)
    model = compile_file(source)
    path = write_urdf(model, tmp_path / "random.urdf")
    with _pybullet() as client:
        body = p.loadURDF(str(path), useFixedBase=True, physicsClientId=client)
        types = [p.getJointInfo(body, i, physicsClientId=client)[2] for i in range(p.getNumJoints(body, physicsClientId=client))]
    assert sum(t != p.JOINT_FIXED for t in types) == 6 + model.soft_joint_count
    assert model.arm_joint_count == 6


def _paths(data, prefix=()):
    """Every (path, value) in nested data."""
    yield prefix, data
    if isinstance(data, dict):
        for key, value in data.items():
            yield from _paths(value, prefix + (key,))
    elif isinstance(data, list):
        for index, value in enumerate(data):
            yield from _paths(value, prefix + (index,))


def _mutate(data, path, how):
    data = copy.deepcopy(data)
    if not path:
        return how[1] if how[0] == "replace" else data
    parent = data
    for part in path[:-1]:
        parent = parent[part]
    key = path[-1]
    if how[0] == "delete":
        del parent[key]
    elif how[0] == "replace":
        parent[key] = how[1]
    elif how[0] == "negate" and isinstance(parent[key], (int, float)) and not isinstance(parent[key], bool):
        parent[key] = -parent[key] - 1
    elif how[0] == "unknown" and isinstance(parent[key], dict):
        parent[key]["surprise_field"] = 1
    return data


mutation = st.one_of(
    st.tuples(st.just("delete")),
    st.tuples(st.just("negate")),
    st.tuples(st.just("unknown")),
    st.tuples(st.just("replace"), st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(allow_nan=False),
                                            st.text(max_size=5), st.lists(st.integers(), max_size=3),
                                            st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))),
)


@SETTINGS
@given(data=descriptions(), choice=st.integers(min_value=0), how=mutation)
def test_mutations_never_crash_the_loader(tmp_path, data, choice, how):
    paths = [path for path, _ in _paths(data)]
    mutated = _mutate(data, paths[choice % len(paths)], how)
    source = tmp_path / "mutated.yaml"
    _write_yaml(mutated, source)
    try:
        compile_file(source)
    except SoftsimError as error:
        assert error.location.file is not None and error.message
