"""Rigid-body settling with pybullet: articulated instances dropped onto a static desk.

World frame = the desk frame (``Desk.T_cam_desk``): metres, z up along the plane normal, the desk
plane at z = 0. The desk is a static plane there (infinite: whether an instance is still over the
real desk is decided by the caller from the support polygon), obstacles are static boxes.

An instance is loaded from a *physics URDF* written by :func:`physics_urdf`: every link of the
model, scaled to metres, its collision geometry the link's convex pieces (``reart_data.collision``),
its mass and inertia those of the pieces at a uniform density. Joints are held at their sampled
states by writing every joint as ``fixed`` at ``T_parent_joint @ T_joint_child(q)``: the state is
exact (no motor compliance or drift), the instance falls as one rigid body, and the links stay
separate bodies of the multibody, so their frames are read back from the simulation.

Frames read back (measured with pybullet 3.2.7): ``getBasePositionAndOrientation`` is the base's
centre-of-mass frame, not the URDF base link frame; the URDF frame is recovered with the local
inertial frame ``getDynamicsInfo(b, -1)[3:5]``. Link frames are ``getLinkState(...,
computeForwardKinematics=1)[4:6]`` (URDF link frames; without the flag they are stale after a reset).

Scale: ``loadURDF(globalScaling=s)`` scales geometry and inertia (by s^2) but keeps the URDF's
masses (measured), so a 10 cm instance of a model authored ~2 units across would keep its
authored mass; masses here are computed from the scaled pieces instead (density x volume).

Determinism: DIRECT mode, ``deterministicOverlappingPairs=1``, the world reset before every scene
and bodies always added in the same order: the same inputs give the same result, bit for bit.
"""

from __future__ import annotations

import hashlib
import logging
import math
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pybullet as pb

from reart_data.collision import ConvexPieces
from reart_data.errors import InputError
from reart_data.model import ArticulatedModel, Joint
from reart_data.transforms import invert, make_T
from reart_data.urdf_write import UrdfInertial, UrdfLink, urdf_text

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PhysicsParams:
    """Simulation settings: SI units (s, m, kg, m/s, rad/s).

    Settled: after ``min_steps``, every dynamic body's speed below ``linear_tol`` and its angular
    speed below ``angular_tol`` for ``quiet_steps`` consecutive steps; ``max_steps`` caps a settle.
    Measured: a 2 cm box sinks and jitters at 1/120 s while 1/240 s holds 1-30 cm boxes
    (1/180 s also held them), hence the default step. Without rolling / spinning friction a slim
    13 cm cutter (1.8 cm across) rocked in place past the cap in 11 of 12 drops; with 1 mm, 0 of 12.
    The cap: on the bundled assets (64 images, 17 settles, ``bench/generate.py --reuse 4``) every
    drop that settled did so within 28-121 steps; the one that did not was still moving at 1500
    and rejected there. 480 steps (2 s) leaves 4x the slowest settle and rejects such a drop
    after a third of the time (its instance is dropped again, as before).
    """

    time_step: float = 1.0 / 240.0
    solver_iterations: int = 50
    max_steps: int = 480
    min_steps: int = 24
    quiet_steps: int = 12
    linear_tol: float = 0.005
    angular_tol: float = 0.05
    density: float = 500.0
    friction: float = 0.7
    rolling_friction: float = 0.001      # m; 0 lets a slim 13 cm cutter rock for ever (measured)
    spinning_friction: float = 0.001     # m
    gravity: float = 9.81

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> PhysicsParams:
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise InputError(f"unknown physics parameter(s): {', '.join(sorted(unknown))}")
        out = cls(**d)
        if not (0 < out.time_step <= 0.02 and out.max_steps > 0 and out.density > 0):
            raise InputError(f"physics parameters out of range: {d}")
        return out


# ------------------------------------------------------------------------------- physics URDF

@dataclass(frozen=True)
class LinkInertia:
    """Mass (kg), centre of mass (link frame, m) and principal inertia (kg m^2) with its axes."""

    mass: float
    com: np.ndarray
    principal: np.ndarray
    axes: np.ndarray  # 3x3, columns = principal axes in the link frame (det +1)


def piece_inertia(pieces: ConvexPieces | None, m_per_unit: float, density: float) -> LinkInertia | None:
    """Inertia of a link's convex pieces scaled by ``m_per_unit`` (model units -> m) at ``density``."""
    if pieces is None or not pieces.pieces:
        return None
    mass, first, second = 0.0, np.zeros(3), np.zeros((3, 3))
    for p in pieces.pieces:
        vol = float(p.volume)
        if not np.isfinite(vol) or vol <= 0:
            continue
        m = density * vol * m_per_unit ** 3
        c = np.asarray(p.center_mass, dtype=float) * m_per_unit
        inertia = np.asarray(p.moment_inertia, dtype=float) * density * m_per_unit ** 5  # about c
        mass += m
        first += m * c
        second += inertia + m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))  # about the link origin
    if mass <= 0:
        return None
    com = first / mass
    inertia = second - mass * (np.dot(com, com) * np.eye(3) - np.outer(com, com))
    inertia = (inertia + inertia.T) / 2.0
    w, v = np.linalg.eigh(inertia)
    if np.linalg.det(v) < 0:
        v[:, 0] = -v[:, 0]
    w = np.maximum(w, 1e-12 * max(float(w.max()), 1e-12))
    return LinkInertia(mass, com, w, v)


def physics_urdf(model: ArticulatedModel, pieces: Mapping[str, ConvexPieces], m_per_unit: float,
                 joint_state: Mapping[str, float] | None = None, density: float = 500.0) -> str:
    """URDF text of ``model`` for pybullet: metres (``m_per_unit`` metres per model unit), every joint
    fixed at its state in ``joint_state`` (actuated joints, model units / radians; missing ones at
    rest; mimic joints follow), collision = ``pieces[link]`` (its OBJ files, absolute paths), inertia
    from the pieces at ``density`` (kg/m^3). Links without pieces get 1e-3 of the total mass.
    Written by :func:`reart_data.urdf_write.urdf_text`."""
    states = model.joint_states(joint_state or {})
    inertias = {n: piece_inertia(pieces.get(n), m_per_unit, density) for n in model.links}
    total = sum(i.mass for i in inertias.values() if i is not None)
    if total <= 0:
        raise InputError("no collision pieces with volume: cannot simulate", model.source or model.name)
    size = float(np.linalg.norm(model.object_norm.extents)) * m_per_unit
    links = []
    for name in model.links:
        inert = inertias[name]
        if inert is None:
            m = 1e-3 * total
            inert = LinkInertia(m, np.zeros(3), np.full(3, m * (0.05 * size) ** 2), np.eye(3))
        cp = pieces.get(name)
        links.append(UrdfLink(name, UrdfInertial(inert.mass, make_T(inert.axes, inert.com), np.diag(inert.principal)),
                              collisions=[str(p) for p in (cp.obj_paths if cp is not None else ())],
                              collision_scale=m_per_unit))
    joints = []
    for name, joint in model.joints.items():
        T = np.array(joint.T_parent_child(states.get(name, 0.0)))
        T[:3, 3] *= m_per_unit
        joints.append(Joint(name, "fixed", joint.parent, joint.child, T, joint.axis))
    return urdf_text(model.name, links, joints)


# -------------------------------------------------------------------------------------- world

@dataclass
class Body:
    """A loaded instance: pybullet id, link index -> name (-1 = root), local inertial frame of the
    base (``T_base_com``), and its mass (kg)."""

    id: int
    root: str
    links: dict[int, str]
    T_base_com: np.ndarray
    mass: float


@dataclass
class SettleResult:
    steps: int
    settled: bool
    seconds: float
    unsettled: list[int] = field(default_factory=list)    # body ids still moving at the cap
    max_linear: float = 0.0                                # m/s at the end, over dynamic bodies
    max_angular: float = 0.0                               # rad/s


def _T(pos, orn) -> np.ndarray:
    return make_T(np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3), pos)


def _quat(R: np.ndarray) -> tuple[float, float, float, float]:
    """xyzw quaternion of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
    q = np.asarray(q) / np.linalg.norm(q)
    return tuple(float(v) for v in q)


class PhysicsWorld:
    """One pybullet DIRECT client (keep one per process and :meth:`reset` it per scene)."""

    def __init__(self, params: PhysicsParams | None = None):
        self.params = params or PhysicsParams()
        self.client = pb.connect(pb.DIRECT)
        self.ground: int | None = None
        self.static: list[int] = []
        self.bodies: dict[int, Body] = {}
        self.steps = 0

    def close(self) -> None:
        if self.client is not None and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = None

    def __enter__(self) -> PhysicsWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def reset(self, obstacles: Sequence[tuple[np.ndarray, np.ndarray]] = ()) -> None:
        """Empty world: gravity, the static desk plane z = 0, and static boxes ``(T_world_box,
        extents)`` (box centre pose, full extents in metres)."""
        c, P = self.client, self.params
        pb.resetSimulation(physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=P.time_step, numSolverIterations=P.solver_iterations,
                                     deterministicOverlappingPairs=1, physicsClientId=c)
        pb.setGravity(0.0, 0.0, -P.gravity, physicsClientId=c)
        self.bodies, self.static, self.steps = {}, [], 0
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        self.ground = pb.createMultiBody(0.0, plane, physicsClientId=c)
        self._surface(self.ground, -1)
        for T, ext in obstacles:
            shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=(np.asarray(ext, float) / 2).tolist(),
                                            physicsClientId=c)
            bid = pb.createMultiBody(0.0, shape, basePosition=np.asarray(T)[:3, 3].tolist(),
                                     baseOrientation=_quat(np.asarray(T)[:3, :3]), physicsClientId=c)
            self._surface(bid, -1)
            self.static.append(bid)

    def _surface(self, bid: int, link: int) -> None:
        P = self.params
        pb.changeDynamics(bid, link, lateralFriction=P.friction, rollingFriction=P.rolling_friction,
                          spinningFriction=P.spinning_friction, restitution=0.0, physicsClientId=self.client)

    def add(self, urdf_text: str, T_world_model: np.ndarray, name: str = "instance") -> Body:
        """Load a physics URDF with its root (model) frame at ``T_world_model`` (metres), at rest."""
        # pybullet keeps parsed URDFs by file name (across resetSimulation; measured): name each
        # file by its content, so a name never stands for two different texts. The file exists only
        # while pybullet reads it, in a folder of its own removed at once: a job's workers end by a
        # signal (daemon processes, never closed), and a world-long folder stayed behind in /tmp.
        digest = hashlib.sha256(urdf_text.encode()).hexdigest()[:24]
        with tempfile.TemporaryDirectory(prefix="reart-physics-") as tmp:
            path = Path(tmp) / f"{digest}.urdf"
            path.write_text(urdf_text)
            try:
                bid = pb.loadURDF(str(path), flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=self.client)
            except pb.error as err:
                raise InputError(f"pybullet cannot load the physics URDF ({err})", name) from None
        info = pb.getDynamicsInfo(bid, -1, physicsClientId=self.client)
        T_base_com = _T(info[3], info[4])
        links = {-1: pb.getBodyInfo(bid, physicsClientId=self.client)[0].decode()}
        mass = info[0]
        for j in range(pb.getNumJoints(bid, physicsClientId=self.client)):
            links[j] = pb.getJointInfo(bid, j, physicsClientId=self.client)[12].decode()
            mass += pb.getDynamicsInfo(bid, j, physicsClientId=self.client)[0]
        body = Body(bid, links[-1], links, T_base_com, float(mass))
        for link in links:
            self._surface(bid, link)
        self.bodies[bid] = body
        self.place(body, T_world_model)
        return body

    def place(self, body: Body, T_world_model: np.ndarray) -> None:
        """Put a body's root frame at ``T_world_model``, velocities zero."""
        T_com = np.asarray(T_world_model, dtype=float) @ body.T_base_com
        pb.resetBasePositionAndOrientation(body.id, T_com[:3, 3].tolist(), _quat(T_com[:3, :3]),
                                           physicsClientId=self.client)
        pb.resetBaseVelocity(body.id, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=self.client)

    def remove(self, body: Body) -> None:
        pb.removeBody(body.id, physicsClientId=self.client)
        self.bodies.pop(body.id, None)

    def settle(self) -> SettleResult:
        """Step until every body is settled (see :class:`PhysicsParams`) or the step cap."""
        P, c = self.params, self.client
        t0 = time.perf_counter()
        ids = list(self.bodies)
        quiet, steps, lin, ang = 0, 0, 0.0, 0.0
        moving: list[int] = []
        while steps < P.max_steps:
            pb.stepSimulation(physicsClientId=c)
            steps += 1
            lin = ang = 0.0
            moving = []
            for bid in ids:
                v, w = pb.getBaseVelocity(bid, physicsClientId=c)
                lv, av = math.hypot(*v), math.hypot(*w)
                lin, ang = max(lin, lv), max(ang, av)
                if lv >= P.linear_tol or av >= P.angular_tol:
                    moving.append(bid)
            quiet = quiet + 1 if not moving else 0
            if steps >= P.min_steps and quiet >= P.quiet_steps:
                break
        self.steps += steps
        settled = not moving and quiet >= P.quiet_steps
        return SettleResult(steps, settled, time.perf_counter() - t0, moving, lin, ang)

    def poses(self, body: Body) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """``T_world_model`` (root link frame) and ``T_world_link`` of every link, read back."""
        c = self.client
        pos, orn = pb.getBasePositionAndOrientation(body.id, physicsClientId=c)
        T_model = _T(pos, orn) @ invert(body.T_base_com)
        out = {body.root: T_model}
        for j, name in body.links.items():
            if j < 0:
                continue
            st = pb.getLinkState(body.id, j, computeForwardKinematics=1, physicsClientId=c)
            out[name] = _T(st[4], st[5])
        return T_model, out

    def contacts(self, body: Body) -> list[tuple[int, float]]:
        """(other body id, signed distance in m; negative = penetration) of each contact point of a
        body with others (its own links excluded), distances between margin-expanded shapes."""
        pts = pb.getContactPoints(bodyA=body.id, physicsClientId=self.client)
        return [(int(cp[2]), float(cp[8])) for cp in pts if cp[2] != body.id]
