"""softsim against what a user would pick instead, on the same finger, in one run.

The finger is a description's finger on the stand (``softsim.bench.rig``): same length,
section, material, segments and joint placement for every peer. Each peer runs at a step where
it is stable and is scored by

- tip error: distance of its tip at rest from the reference tip, in % of the finger's length
  (the elastica for a fixed-direction tip load of ``alpha = P L^2 / EI``; for pybullet's
  deformable body, which takes no tip force, the finger's own weight across it, against the
  self-weight elastica, with softsim's error under the same load beside it);
- real-time factor: simulated seconds per wall second of a fixed run from straight under the
  load (gravity off except for the self-weight case).

Peers: softsim's default (``scaled`` at the description's step); ``euler``, the SoMo-style
explicit springs at the true inertia, at the least number of substeps that keeps it stable
(found by bisection); MuJoCo with the same chain (every URDF link's inertia, hinge joints with
the soft joints' stiffness and damping, implicit-in-velocity integration); pybullet's own
deformable body (a NeoHookean tetrahedral box of the finger's dimensions, root nodes anchored).
"""

from __future__ import annotations

import itertools
import math
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pybullet as p
from scipy.integrate import cumulative_trapezoid, solve_bvp
from scipy.spatial.transform import Rotation

from softsim.bench.measurements import deflection
from softsim.bench.rig import FingerModel, FingerRig, RestDetector
from softsim.description.soft_tags import read_soft_tags
from softsim.physics import references
from softsim.quiet_output import STDOUT_FD, silenced
from softsim.physics.guard import Diverged, GuardLimits
from softsim.physics.solver import SolverSettings

GRAVITY_M_S2 = 9.81
MAX_SPEED_RAD_S = GuardLimits().max_speed
"""A chain faster than this anywhere has blown up (the solver's own guard bound)."""


@dataclass(frozen=True)
class PeerConfig:
    """What ``softsim bench peers`` runs; the defaults are the full bench."""

    alpha: float = 1.0
    base_dt_s: float = 1.0 / 240.0
    max_substeps: int = 256
    stability_run_s: float = 1.0
    speed_run_s: float = 2.0
    settle_max_s: float = 30.0
    deformable_nodes: tuple[int, int, int] = (41, 5, 5)  # along the length, thickness, width
    deformable_dt_s: float = 1e-3
    deformable_run_s: float = 0.5
    deformable_damping: float = 0.01
    poisson_ratio: float = 0.49


@dataclass(frozen=True)
class PeerResult:
    """One row of peers.csv."""

    peer: str
    setting: str
    load: str
    dt_s: float
    stable: bool
    tip_error_percent_L: float
    real_time_factor: float
    speed_vs_softsim: float  # this peer's real-time factor / softsim default's (> 1: faster)
    error_vs_softsim: float  # this peer's tip error / softsim default's on the same load
    note: str

    def as_dict(self) -> dict:
        return asdict(self)


def tip_force_n(model: FingerModel, alpha: float) -> float:
    """The tip force (N) of a load parameter ``alpha = P L^2 / EI``."""
    return alpha * model.bending_stiffness_nm2 / model.length_m**2


def elastica_tip_m(model: FingerModel, force_n: float) -> np.ndarray:
    """(x, y) of the elastica's tip under a fixed-direction tip force along +y."""
    curve = references.elastica_tip_load_physical(model.length_m, model.bending_stiffness_nm2, force_n)
    return np.array([curve.tip_x_m, curve.tip_y_m])


def self_weight_tip_m(model: FingerModel, gravity_m_s2: float = GRAVITY_M_S2) -> np.ndarray:
    """(x, y) of the tip of an inextensible cantilever bent by its own weight along -y.

    Solves EI theta'' = w (L - s) cos theta, theta(0) = 0, theta'(L) = 0 (w the weight per
    length; the moment of the load beyond s has derivative -w cos theta (L - s)).
    """
    length, ei = model.length_m, model.bending_stiffness_nm2
    w = model.mass_per_length_kg_m * gravity_m_s2
    s = np.linspace(0.0, length, 401)

    def rhs(si, y):
        return np.vstack([y[1], w * (length - si) * np.cos(y[0]) / ei])

    def bc(y0, y1):
        return np.array([y0[0], y1[1]])

    guess = np.vstack([-w * (length**3 - (length - s) ** 3) / (6 * ei), -w * (length - s) ** 2 / (2 * ei)])
    solution = solve_bvp(rhs, bc, s, guess, tol=1e-10)
    theta = solution.sol(s)[0]
    return np.array([cumulative_trapezoid(np.cos(theta), s)[-1], cumulative_trapezoid(np.sin(theta), s)[-1]])


def _error_percent(model: FingerModel, tip_m, reference_m) -> float:
    """Distance of a tip from the reference tip (in the bending plane), % of the length."""
    tip = np.asarray(tip_m, float)
    offset = np.append(tip[:2] - reference_m, tip[2] if len(tip) > 2 else 0.0)
    return 100.0 * float(np.linalg.norm(offset)) / model.length_m


def smallest_stable(stable: Callable[[int], bool], largest: int) -> int | None:
    """The least n in 1..largest with ``stable(n)``, by bisection (stability taken to be
    monotone in n); None if even ``largest`` is unstable."""
    if stable(1):
        return 1
    if not stable(largest):
        return None
    lo, hi = 1, largest  # stable(lo) is False, stable(hi) is True
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if stable(mid) else (mid, hi)
    return hi


# --- softsim (default and euler) -----------------------------------------------------------


def _rig_real_time_factor(model: FingerModel, settings: SolverSettings, force_n: float, run_s: float) -> float:
    """Simulated s per wall s of the finger stand under a tip force, from straight."""
    with FingerRig(model, settings) as rig:
        rig.set_tip_force(force_n)
        start = time.perf_counter()
        rig.run(run_s)
        return run_s / (time.perf_counter() - start)


def _rig_stable(model: FingerModel, settings: SolverSettings, force_n: float, run_s: float) -> bool:
    """Whether the stand runs ``run_s`` under a suddenly applied tip force without diverging."""
    try:
        with FingerRig(model, settings) as rig:
            rig.set_tip_force(force_n)
            rig.run(run_s)
        return True
    except Diverged:
        return False


def softsim_peer(name: str, model: FingerModel, settings: SolverSettings, config: PeerConfig) -> PeerResult:
    """A softsim integrator under the tip load: settled tip error and speed."""
    force = tip_force_n(model, config.alpha)
    result = deflection(model, settings, tip_force_n=force, max_time_s=config.settle_max_s)
    rtf = _rig_real_time_factor(model, settings, force, config.speed_run_s)
    settled = "settled" if result.settle_time_s is not None else f"still moving after {config.settle_max_s:g} s"
    return PeerResult(name, f"{settings.integrator}, dt 1/{1 / settings.dt_s:.0f} s x {settings.substeps}",
                      f"tip alpha={config.alpha:g}", settings.dt_s / settings.substeps, True,
                      100.0 * result.tip_error_m / model.length_m, rtf, math.nan, math.nan, settled)


def euler_peer(model: FingerModel, config: PeerConfig) -> PeerResult:
    """Explicit springs at the true inertia at the largest stable step (fewest substeps)."""
    force = tip_force_n(model, config.alpha)

    def settings(substeps: int) -> SolverSettings:
        return SolverSettings("euler", config.base_dt_s, substeps)

    substeps = smallest_stable(lambda n: _rig_stable(model, settings(n), force, config.stability_run_s),
                               config.max_substeps)
    if substeps is None:
        return PeerResult("euler (SoMo-style)", f"unstable up to {config.max_substeps} substeps",
                          f"tip alpha={config.alpha:g}", config.base_dt_s / config.max_substeps, False,
                          math.nan, math.nan, math.nan, math.nan, "diverged at every step tried")
    row = softsim_peer("euler (SoMo-style)", model, settings(substeps), config)
    return replace(row, note=f"{row.note}; largest stable step by bisection on substeps")


def softsim_self_weight(model: FingerModel, settings: SolverSettings, config: PeerConfig) -> PeerResult:
    """softsim's finger bent by its own weight across it (the deformable body's load)."""
    with FingerRig(model, settings) as rig:
        p.setGravity(0.0, -GRAVITY_M_S2, 0.0, physicsClientId=rig.client)
        start = time.perf_counter()
        settle = rig.settle(config.settle_max_s)
        wall = time.perf_counter() - start
        tip = rig.tip_position_m()
        sim = rig.solver.time_s
    error = _error_percent(model, tip, self_weight_tip_m(model))
    return PeerResult("softsim default", f"{settings.integrator}, dt 1/{1 / settings.dt_s:.0f} s",
                      "self-weight", settings.dt_s, True, error, sim / wall, math.nan, math.nan,
                      "settled" if settle is not None else "still moving")


# --- MuJoCo --------------------------------------------------------------------------------


def mujoco_xml(model: FingerModel, dt_s: float) -> tuple[str, str]:
    """MJCF of the finger's chain and the name of its tip body.

    Every URDF link becomes a body with the link's inertial; revolute joints become hinges with
    the soft joint's stiffness and damping; fixed joints weld. No geometry: nothing touches.
    """
    urdf = ET.fromstring(model.urdf_text)
    tags = {t.joint_name: t for t in read_soft_tags(model.urdf_text)[0]}
    links = {link.get("name"): link for link in urdf.findall("link")}
    children: dict[str, list] = {}
    for joint in urdf.findall("joint"):
        children.setdefault(joint.find("parent").get("link"), []).append(joint)
    child_names = {j.find("child").get("link") for j in urdf.findall("joint")}
    root = next(name for name in links if name not in child_names)

    def pose(element) -> dict[str, str]:
        origin = element.find("origin") if element is not None else None
        xyz = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
        rpy = [float(x) for x in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
        x, y, z, w = Rotation.from_euler("xyz", rpy).as_quat()
        return {"pos": xyz, "quat": " ".join(repr(float(c)) for c in (w, x, y, z))}

    def inertial(link, body) -> None:
        element = link.find("inertial")
        if element is None:
            return
        i = {k: float(v) for k, v in element.find("inertia").attrib.items()}
        tensor = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                           [i["ixz"], i["iyz"], i["izz"]]])
        origin = element.find("origin")
        rpy = [float(x) for x in origin.get("rpy", "0 0 0").split()] if origin is not None else [0.0] * 3
        rotation = Rotation.from_euler("xyz", rpy).as_matrix()
        tensor = rotation @ tensor @ rotation.T  # MJCF takes it in the body frame
        ET.SubElement(body, "inertial", {
            "pos": pose(element)["pos"], "mass": element.find("mass").get("value"),
            "fullinertia": " ".join(repr(float(tensor[a, b])) for a, b in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))),
        })

    mujoco = ET.Element("mujoco", {"model": model.name})
    ET.SubElement(mujoco, "option", {"timestep": repr(dt_s), "gravity": "0 0 0", "integrator": "implicitfast"})
    world = ET.SubElement(mujoco, "worldbody")
    base = ET.SubElement(world, "body", {"name": root})
    inertial(links[root], base)

    def attach(parent_name: str, parent_body) -> None:
        for joint in children.get(parent_name, []):
            name = joint.find("child").get("link")
            body = ET.SubElement(parent_body, "body", {"name": name, **pose(joint)})
            if joint.get("type") in ("revolute", "continuous"):
                tag = tags.get(joint.get("name"))
                ET.SubElement(body, "joint", {
                    "name": joint.get("name"), "type": "hinge",
                    "axis": joint.find("axis").get("xyz") if joint.find("axis") is not None else "1 0 0",
                    "stiffness": repr(tag.stiffness if tag else 0.0), "damping": repr(tag.damping if tag else 0.0),
                    "springref": repr(tag.rest if tag else 0.0),
                })
            inertial(links[name], body)
            attach(name, body)

    attach(root, base)
    return ET.tostring(mujoco, encoding="unicode"), f"{model.name}_tip"


class _MujocoFinger:
    """The MJCF chain loaded in MuJoCo with a constant tip force along +y."""

    def __init__(self, model: FingerModel, dt_s: float, force_n: float):
        import mujoco

        self._mujoco = mujoco
        xml, tip = mujoco_xml(model, dt_s)
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self.tip = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, tip)
        self.data.xfrc_applied[self.tip, 1] = force_n

    def run(self, duration_s: float) -> bool:
        """Step for ``duration_s``; False as soon as the chain blows up."""
        step, model, data = self._mujoco.mj_step, self.model, self.data
        for _ in range(max(1, round(duration_s / model.opt.timestep))):
            step(model, data)
        return bool(np.all(np.isfinite(data.qvel)) and np.max(np.abs(data.qvel)) < MAX_SPEED_RAD_S)

    def settle(self, max_time_s: float, period_s: float) -> bool:
        """Step until the chain is at rest (softsim's own :class:`RestDetector`, over ``period_s``,
        the chain's slowest period)."""
        step, model, data = self._mujoco.mj_step, self.model, self.data
        rest = RestDetector(data.qpos, model.opt.timestep, period_s)
        for _ in range(round(max_time_s / model.opt.timestep)):
            step(model, data)
            if rest.still(data.qpos):
                return True
        return False

    def tip_position_m(self) -> np.ndarray:
        self._mujoco.mj_forward(self.model, self.data)
        return np.array(self.data.xpos[self.tip])


def mujoco_peer(model: FingerModel, config: PeerConfig) -> PeerResult:
    """MuJoCo on the same chain at its largest stable step (fewest substeps of the base step)."""
    force = tip_force_n(model, config.alpha)

    def stable(substeps: int) -> bool:
        return _MujocoFinger(model, config.base_dt_s / substeps, force).run(config.stability_run_s)

    substeps = smallest_stable(stable, config.max_substeps)
    if substeps is None:
        return PeerResult("MuJoCo", "implicitfast", f"tip alpha={config.alpha:g}", math.nan, False,
                          math.nan, math.nan, math.nan, math.nan, "diverged at every step tried")
    dt = config.base_dt_s / substeps
    finger = _MujocoFinger(model, dt, force)
    period_s = 1.0 / references.cantilever_frequency_hz(model.bending_stiffness_nm2, model.mass_per_length_kg_m,
                                                        model.length_m)
    settled = finger.settle(config.settle_max_s, period_s)
    error = _error_percent(model, finger.tip_position_m(), elastica_tip_m(model, force))
    timed = _MujocoFinger(model, dt, force)
    start = time.perf_counter()
    timed.run(config.speed_run_s)
    rtf = config.speed_run_s / (time.perf_counter() - start)
    import mujoco

    return PeerResult("MuJoCo", f"mujoco {mujoco.__version__} implicitfast, hinge stiffness + damping",
                      f"tip alpha={config.alpha:g}", dt, True, error, rtf, math.nan, math.nan,
                      "settled" if settled else "still moving")


# --- pybullet deformable -------------------------------------------------------------------


def box_tetrahedra(size_m: tuple[float, float, float], nodes: tuple[int, int, int]):
    """Nodes (n x 3, m) and positively oriented tetrahedra (6 per hexahedron, Kuhn split) of a
    box from the origin along +x, centred on the x axis."""
    axes = [np.linspace(0.0, size_m[0], nodes[0]),
            np.linspace(-size_m[1] / 2, size_m[1] / 2, nodes[1]),
            np.linspace(-size_m[2] / 2, size_m[2] / 2, nodes[2])]
    points = np.array(list(itertools.product(*axes)))

    def index(i, j, k) -> int:
        return (i * nodes[1] + j) * nodes[2] + k

    tetrahedra = []
    for cell in itertools.product(*(range(n - 1) for n in nodes)):
        for order in itertools.permutations(range(3)):
            corner = list(cell)
            vertices = [index(*corner)]
            for axis in order:
                corner[axis] += 1
                vertices.append(index(*corner))
            a, b, c, d = points[vertices]
            if np.linalg.det(np.array([b - a, c - a, d - a])) < 0:
                vertices[2], vertices[3] = vertices[3], vertices[2]
            tetrahedra.append(vertices)
    return points, np.array(tetrahedra)


def write_vtk(path: Path, points: np.ndarray, tetrahedra: np.ndarray) -> None:
    """A legacy ASCII VTK unstructured grid of tetrahedra (what ``loadSoftBody`` reads)."""
    lines = ["# vtk DataFile Version 2.0", "softsim finger", "ASCII", "DATASET UNSTRUCTURED_GRID",
             f"POINTS {len(points)} double"]
    lines += [" ".join(repr(float(c)) for c in point) for point in points]
    lines += [f"CELLS {len(tetrahedra)} {5 * len(tetrahedra)}"]
    lines += ["4 " + " ".join(str(int(v)) for v in t) for t in tetrahedra]
    lines += [f"CELL_TYPES {len(tetrahedra)}"] + ["10"] * len(tetrahedra)
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def deformable_peer(model: FingerModel, config: PeerConfig) -> PeerResult:
    """pybullet's NeoHookean FEM box of the finger, bent by its weight, root nodes anchored."""
    spec = model.spec
    size = (model.length_m, spec.thickness_m, spec.width_m)  # y is the bending direction
    points, tetrahedra = box_tetrahedra(size, config.deformable_nodes)
    young, nu = spec.material.youngs_modulus_pa, config.poisson_ratio
    from softsim.physics.engine import connect

    client = connect()
    try:
        with tempfile.TemporaryDirectory(prefix="softsim-peers-") as folder:
            path = Path(folder) / "finger.vtk"
            write_vtk(path, points, tetrahedra)
            p.resetSimulation(p.RESET_USE_DEFORMABLE_WORLD, physicsClientId=client)
            p.setGravity(0.0, -GRAVITY_M_S2, 0.0, physicsClientId=client)
            p.setTimeStep(config.deformable_dt_s, physicsClientId=client)
            with silenced(STDOUT_FD):
                body = p.loadSoftBody(
                    str(path), basePosition=[0, 0, 0], mass=model.mass_per_length_kg_m * model.length_m,
                    useNeoHookean=1, NeoHookeanMu=young / (2 * (1 + nu)),
                    NeoHookeanLambda=young * nu / ((1 + nu) * (1 - 2 * nu)),
                    NeoHookeanDamping=config.deformable_damping, useSelfCollision=0,
                    collisionMargin=0.001, frictionCoeff=0.5, physicsClientId=client)
        nodes = np.array(p.getMeshData(body, -1, flags=p.MESH_DATA_SIMULATION_MESH, physicsClientId=client)[1])
        for i in np.flatnonzero(nodes[:, 0] < 1e-9):
            p.createSoftBodyAnchor(body, int(i), -1, -1, physicsClientId=client)
        tip_nodes = np.flatnonzero(nodes[:, 0] > model.length_m - 1e-9)
        steps = max(1, round(config.deformable_run_s / config.deformable_dt_s))
        start = time.perf_counter()
        for _ in range(steps):
            p.stepSimulation(physicsClientId=client)
        wall = time.perf_counter() - start
        final = np.array(p.getMeshData(body, -1, flags=p.MESH_DATA_SIMULATION_MESH, physicsClientId=client)[1])
    finally:
        p.disconnect(client)
    tip = final[tip_nodes].mean(axis=0)
    stable = bool(np.all(np.isfinite(final)) and np.max(np.abs(final)) < 10 * model.length_m)
    reference = self_weight_tip_m(model)
    deflected = 100.0 * abs(tip[1]) / abs(reference[1]) if stable else math.nan
    return PeerResult(
        "pybullet deformable", f"NeoHookean FEM, {len(points)} nodes, {len(tetrahedra)} tets, nu={nu:g}",
        "self-weight", config.deformable_dt_s, stable,
        _error_percent(model, tip, reference) if stable else math.nan,
        steps * config.deformable_dt_s / wall, math.nan, math.nan,
        f"tip deflection {deflected:.0f} % of the reference's after {config.deformable_run_s:g} s")


def run_peers(model: FingerModel, config: PeerConfig = PeerConfig()) -> list[PeerResult]:
    """Every peer on ``model``, then their speed and error as ratios against softsim's default
    (on the same load: tip-load rows against the default's tip-load row, self-weight rows
    against its self-weight row)."""
    default = SolverSettings(dt_s=config.base_dt_s)
    rows = [softsim_peer("softsim default", model, default, config), euler_peer(model, config),
            mujoco_peer(model, config), softsim_self_weight(model, default, config),
            deformable_peer(model, config)]
    reference = {r.load: r for r in rows if r.peer == "softsim default"}
    return [replace(r, speed_vs_softsim=r.real_time_factor / reference[r.load].real_time_factor,
                    error_vs_softsim=r.tip_error_percent_L / reference[r.load].tip_error_percent_L)
            for r in rows]
