"""Articulated models: links with visual meshes, joints, forward kinematics, parts and NOCS.

Why one module of ~530 lines: the model's types, forward kinematics, parts and NOCS, and its URDF
reader with the structure checks that give each bad file its one-line error.

Frames. The *model frame* is the frame of the URDF's root link; ``T_model_link`` places a link's
frame in it. A link's visual meshes are stored in the LINK frame (URDF visual origins and mesh
scales already applied). A joint's frame is fixed to its parent: ``T_parent_joint`` is the URDF
``<origin>``, and the joint moves the child as ``T_parent_child = T_parent_joint @ T_joint_child(q)``.

Units. Lengths as the model gives them (metres for our own models; PartNet-Mobility models keep
their normalised units: nothing is rescaled). Revolute / continuous states in radians, prismatic
states in the model's length unit, along the unit joint axis.

Rest state. Every actuated joint at state 0 (the pose the meshes were authored or scanned in),
clipped into the joint's limits when 0 lies outside them; mimic joints follow their source.

Parts. The links that carry visual geometry, in the depth-first order of the kinematic tree
(children in the order their joints appear in the file); part id = index + 1, 0 = background.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import trimesh

from .errors import InputError
from .nocs import NocsNorm
from .transforms import apply, apply_rotation, axis_angle, make_T
from .urdf import (
    DEFAULT_RGBA,
    R_LINK_FBX,
    UrdfVisual,
    check_mesh,
    load_mesh_file,
    parse_xml,
    primitive_mesh,
    read_float,
    read_floats,
    read_materials,
    read_origin,
    read_visuals,
    resolve_asset_path,
)

log = logging.getLogger(__name__)

JOINT_TYPES = ("revolute", "prismatic", "continuous", "fixed")
MOVABLE_TYPES = ("revolute", "prismatic", "continuous")


@dataclass(frozen=True)
class Mimic:
    """A joint driven by another: ``state = multiplier * state(joint) + offset``."""

    joint: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True, eq=False)
class Joint:
    """One URDF joint.

    ``T_parent_joint`` (4x4) the joint frame in the parent link frame (URDF origin); ``axis`` (3,)
    unit vector in the joint frame; ``lower`` / ``upper`` limits (radians or model units; None for
    continuous and fixed joints); ``mimic`` set when another joint drives this one.
    """

    name: str
    type: str
    parent: str
    child: str
    T_parent_joint: np.ndarray
    axis: np.ndarray
    lower: float | None = None
    upper: float | None = None
    mimic: Mimic | None = None

    def __post_init__(self) -> None:
        T = np.array(self.T_parent_joint, dtype=float).reshape(4, 4)
        axis = np.array(self.axis, dtype=float).reshape(3)
        norm = np.linalg.norm(axis)
        if np.isfinite(norm) and norm > 1e-12:
            axis = axis / norm
        for arr in (T, axis):
            arr.setflags(write=False)
        object.__setattr__(self, "T_parent_joint", T)
        object.__setattr__(self, "axis", axis)

    @property
    def movable(self) -> bool:
        """Revolute, prismatic or continuous."""
        return self.type in MOVABLE_TYPES

    @property
    def actuated(self) -> bool:
        """Movable and not a mimic: its state is one of the model's free variables."""
        return self.movable and self.mimic is None

    @property
    def rest(self) -> float:
        """State 0 clipped into the limits (0 for continuous and fixed joints)."""
        return self.clip(0.0)

    def clip(self, state: float) -> float:
        """``state`` clipped into ``[lower, upper]`` (unchanged where a limit is None)."""
        state = float(state)
        if self.lower is not None:
            state = max(state, self.lower)
        if self.upper is not None:
            state = min(state, self.upper)
        return state

    def T_joint_child(self, state: float) -> np.ndarray:
        """4x4 motion of the child in the joint frame: rotation of ``state`` radians about the axis
        (revolute, continuous), translation ``state * axis`` (prismatic), identity (fixed)."""
        if self.type in ("revolute", "continuous"):
            return make_T(axis_angle(self.axis, state))
        if self.type == "prismatic":
            return make_T(t=self.axis * state)
        return np.eye(4)

    def T_parent_child(self, state: float) -> np.ndarray:
        """4x4 child link frame in the parent link frame at ``state``."""
        return self.T_parent_joint @ self.T_joint_child(state)


@dataclass(frozen=True, eq=False)
class Link:
    """One link: its name and visual meshes in the LINK frame.

    Each mesh carries one visual: a texture (``visual.uv`` per vertex + ``visual.material.image``,
    RGB or RGBA) or per-vertex colours (``visual.vertex_colors`` uint8 RGBA); vertex normals from
    ``mesh.vertex_normals``. Treat the meshes as read-only (they are shared, not copied).
    """

    name: str
    meshes: tuple[trimesh.Trimesh, ...] = ()

    @property
    def has_geometry(self) -> bool:
        return len(self.meshes) > 0

    @cached_property
    def vertices(self) -> np.ndarray:
        """(N, 3) all visual vertices in the link frame (read-only)."""
        if not self.meshes:
            out = np.zeros((0, 3))
        else:
            out = np.concatenate([np.asarray(m.vertices, dtype=float) for m in self.meshes])
        out.setflags(write=False)
        return out


class ArticulatedModel:
    """A tree of links connected by joints, with visual meshes and forward kinematics.

    Build it with :meth:`from_urdf`, or directly from :class:`Link` and :class:`Joint` objects
    (validated the same way). ``links`` and ``joints`` are dicts in topological (depth-first) order.
    """

    def __init__(self, links: Iterable[Link], joints: Iterable[Joint], name: str = "model",
                 source: str | Path | None = None):
        links, joints = list(links), list(joints)
        self.name = name
        self.source = None if source is None else Path(source)
        where = self.source or name
        order = check_structure([link.name for link in links], joints, where)
        by_name = {link.name: link for link in links}
        self.links: dict[str, Link] = {n: by_name[n] for n in order}
        rank = {n: i for i, n in enumerate(order)}
        self.joints: dict[str, Joint] = {j.name: j for j in sorted(joints, key=lambda j: rank[j.child])}

    def __repr__(self) -> str:
        kinds = [j.type for j in self.joints.values()]
        counts = ", ".join(f"{kinds.count(t)} {t}" for t in JOINT_TYPES if t in kinds)
        return f"<ArticulatedModel {self.name!r}: {len(self.links)} links, {len(self.parts)} parts, {counts}>"

    # ------------------------------------------------------------------------------- loading

    @classmethod
    def from_urdf(cls, path: str | Path, *, fbx_rotation: np.ndarray = R_LINK_FBX) -> ArticulatedModel:
        """Load a URDF with its visual meshes and textures; the model folder is the URDF's folder.

        Raises :class:`InputError` (one line naming the file) for malformed or unsafe XML, an
        invalid kinematic tree, missing or unsafe mesh paths and unusable meshes. Missing
        collision meshes only log a warning (collision geometry is not loaded).
        ``fbx_rotation`` maps FBX raw coordinates into the link frame (see :mod:`reart_data.urdf`).
        """
        path = Path(path)
        robot = parse_xml(path)
        if robot.tag != "robot":
            raise InputError(f"not a URDF: root element is <{robot.tag}>, not <robot>", path)
        model_dir = path.parent
        link_elems = robot.findall("link")
        joints = [_read_joint(elem, i, path) for i, elem in enumerate(robot.findall("joint"))]
        check_structure([e.get("name") or "" for e in link_elems], joints, path)

        materials = read_materials(robot, path)
        loaded: dict[Path, list[trimesh.Trimesh]] = {}
        links = []
        for elem in link_elems:
            name = elem.get("name")
            visuals = read_visuals(elem, materials, model_dir, path)
            _check_collision_paths(elem, model_dir, path)
            meshes = []
            for visual in visuals:
                meshes.extend(_visual_meshes(visual, loaded, model_dir, fbx_rotation))
            links.append(Link(name, tuple(meshes)))
        model = cls(links, joints, name=robot.get("name") or path.stem, source=path)
        if not model.parts:
            log.warning("%s: no link has visual geometry", path)
        return model

    # --------------------------------------------------------------------------- structure

    @cached_property
    def root(self) -> str:
        """Name of the root link (its frame is the model frame)."""
        return next(iter(self.links))

    @cached_property
    def link_order(self) -> tuple[str, ...]:
        """Link names, parents before children (depth-first)."""
        return tuple(self.links)

    @cached_property
    def parent_joint(self) -> dict[str, Joint]:
        """Child link name -> the joint that connects it to its parent (the root has none)."""
        return {j.child: j for j in self.joints.values()}

    @cached_property
    def child_joints(self) -> dict[str, tuple[Joint, ...]]:
        """Link name -> the joints that have it as parent."""
        out: dict[str, list[Joint]] = {n: [] for n in self.links}
        for j in self.joints.values():
            out[j.parent].append(j)
        return {n: tuple(js) for n, js in out.items()}

    @cached_property
    def movable_joints(self) -> tuple[str, ...]:
        """Names of the actuated joints (revolute, prismatic, continuous; not mimic), in tree order."""
        return tuple(n for n, j in self.joints.items() if j.actuated)

    @cached_property
    def parts(self) -> tuple[str, ...]:
        """Links with visual geometry, in tree order; part id = index + 1 (0 is background)."""
        return tuple(n for n, link in self.links.items() if link.has_geometry)

    @cached_property
    def part_ids(self) -> dict[str, int]:
        """Part link name -> part id (1-based)."""
        return {n: i + 1 for i, n in enumerate(self.parts)}

    # ------------------------------------------------------------------------------ states

    def rest_state(self) -> dict[str, float]:
        """Actuated joint -> rest state (0 clipped into the limits)."""
        return {n: self.joints[n].rest for n in self.movable_joints}

    def clip_state(self, q: Mapping[str, float]) -> dict[str, float]:
        """``q`` with every state clipped into its joint's limits (names checked as in link_poses)."""
        q = self._checked(q)
        return {n: self.joints[n].clip(v) for n, v in q.items()}

    def joint_states(self, q: Mapping[str, float] | None = None) -> dict[str, float]:
        """State of every movable joint, mimic joints included, for actuated states ``q``
        (missing ones at rest). States are used as given: not clipped."""
        states = self.rest_state()
        states.update(self._checked(q or {}))
        out: dict[str, float] = {}

        def state_of(name: str) -> float:
            if name not in out:
                joint = self.joints[name]
                if joint.mimic is None:
                    out[name] = states[name]
                else:
                    out[name] = joint.mimic.multiplier * state_of(joint.mimic.joint) + joint.mimic.offset
            return out[name]

        for name, joint in self.joints.items():
            if joint.movable:
                state_of(name)
        return {n: out[n] for n, j in self.joints.items() if j.movable}

    def _checked(self, q: Mapping[str, float]) -> dict[str, float]:
        out = {}
        for name, value in q.items():
            joint = self.joints.get(name)
            if joint is None:
                raise ValueError(f"{self.name}: no joint named {name!r}")
            if not joint.actuated:
                why = "is fixed" if not joint.movable else f"mimics {joint.mimic.joint!r}"
                raise ValueError(f"{self.name}: joint {name!r} {why}; it takes no state")
            value = float(value)
            if not np.isfinite(value):
                raise ValueError(f"{self.name}: joint {name!r} state {value} is not finite")
            out[name] = value
        return out

    # -------------------------------------------------------------------------- kinematics

    def link_poses(self, q: Mapping[str, float] | None = None) -> dict[str, np.ndarray]:
        """``T_model_link`` (4x4) of every link for actuated joint states ``q`` (radians or model
        units); joints missing from ``q`` are at rest. States are used as given (see clip_state)."""
        states = self.joint_states(q)
        poses = {self.root: np.eye(4)}
        for name, joint in self.joints.items():
            poses[joint.child] = poses[joint.parent] @ joint.T_parent_child(states.get(name, 0.0))
        return {n: poses[n] for n in self.links}

    @cached_property
    def rest_poses(self) -> dict[str, np.ndarray]:
        """``T_model_link`` of every link at the rest state (read-only arrays)."""
        poses = self.link_poses()
        for T in poses.values():
            T.setflags(write=False)
        return poses

    def joint_axis_line(self, name: str, q: Mapping[str, float] | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
        """A point on joint ``name``'s axis line and its unit direction, both in the model frame at
        states ``q``. For a prismatic joint the line is through the joint origin."""
        joint = self.joints[name]
        T_model_joint = self.link_poses(q)[joint.parent] @ joint.T_parent_joint
        return T_model_joint[:3, 3].copy(), apply_rotation(T_model_joint, joint.axis)

    def mesh_at(self, q: Mapping[str, float] | None = None) -> trimesh.Trimesh:
        """All visual geometry merged in the model frame at states ``q`` (no texture or colour);
        ``face_attributes['part_id']`` holds each face's part id."""
        poses = self.link_poses(q)
        vertices, faces, part_ids, offset = [], [], [], 0
        for pid, name in enumerate(self.parts, start=1):
            for mesh in self.links[name].meshes:
                vertices.append(apply(poses[name], mesh.vertices))
                faces.append(np.asarray(mesh.faces) + offset)
                part_ids.append(np.full(len(mesh.faces), pid, dtype=np.int32))
                offset += len(mesh.vertices)
        if not vertices:
            return trimesh.Trimesh()
        return trimesh.Trimesh(np.concatenate(vertices), np.concatenate(faces), process=False,
                               face_attributes={"part_id": np.concatenate(part_ids)})

    # -------------------------------------------------------------------------------- NOCS

    @cached_property
    def part_norms(self) -> dict[str, NocsNorm]:
        """Part link -> its NPCS normalisation: tight box of its vertices at rest, model frame."""
        return {n: NocsNorm.from_points(apply(self.rest_poses[n], self.links[n].vertices))
                for n in self.parts}

    @cached_property
    def object_norm(self) -> NocsNorm:
        """NAOCS normalisation: tight box of all parts' vertices at rest, model frame."""
        if not self.parts:
            raise InputError("model has no visual geometry to normalise", self.source or self.name)
        return NocsNorm.from_points(np.concatenate(
            [apply(self.rest_poses[n], self.links[n].vertices) for n in self.parts]))

    def T_nocs_link(self, link: str) -> np.ndarray:
        """4x4 affine map from LINK-frame points of a part to its NPCS (its NOCS at rest)."""
        return self.part_norms[link].T_nocs_frame @ self.rest_poses[link]

    def T_naocs_link(self, link: str) -> np.ndarray:
        """4x4 affine map from LINK-frame points of a part to the object's NAOCS (at rest)."""
        return self.object_norm.T_nocs_frame @ self.rest_poses[link]


# ------------------------------------------------------------------------------ validation


def check_structure(link_names: list[str], joints: list[Joint], where: str | Path) -> list[str]:
    """Validate a kinematic tree; return the link names in depth-first order from the root.

    Refused (one InputError listing every fault): a link declared twice or without a name, a
    joint name used twice, an unknown joint type, a joint naming an unknown parent or child, a
    child with two parents, a joint from a link to itself, a cycle, several roots, a revolute or
    prismatic joint without (finite, ordered) limits, a zero or non-finite axis on a movable
    joint, a mimic of an unknown, fixed or mimicking-in-a-loop joint.
    """
    faults: list[str] = []
    seen: set[str] = set()
    twice = []
    for n in link_names:
        if not n:
            faults.append("a <link> has no name")
        elif n in seen and n not in twice:
            twice.append(n)
        seen.add(n)
    if twice:
        faults.append("link(s) declared twice: " + ", ".join(repr(n) for n in twice))
    names = [j.name for j in joints]
    dup_joints = sorted({n for n in names if names.count(n) > 1})
    if dup_joints:
        faults.append("joint name(s) used twice: " + ", ".join(repr(n) for n in dup_joints))
    parents_of: dict[str, list[str]] = {}
    for j in joints:
        if j.type not in JOINT_TYPES:
            faults.append(f"joint {j.name!r} has unsupported type {j.type!r} "
                          f"(supported: {', '.join(JOINT_TYPES)})")
        for role, link in (("parent", j.parent), ("child", j.child)):
            if link not in seen:
                faults.append(f"joint {j.name!r} names unknown {role} link {link!r}")
        if j.parent == j.child:
            faults.append(f"joint {j.name!r} connects link {j.child!r} to itself")
        parents_of.setdefault(j.child, []).append(j.name)
        if j.type in ("revolute", "prismatic"):
            if j.lower is None or j.upper is None:
                faults.append(f"{j.type} joint {j.name!r} has no <limit lower upper>")
            elif not (np.isfinite(j.lower) and np.isfinite(j.upper)) or j.lower > j.upper:
                faults.append(f"joint {j.name!r} limits [{j.lower}, {j.upper}] are not finite and ordered")
        if j.movable and not (np.all(np.isfinite(j.axis)) and np.linalg.norm(j.axis) > 0.5):
            faults.append(f"movable joint {j.name!r} has a zero or non-finite axis")
    for child, js in parents_of.items():
        if len(js) > 1:
            faults.append(f"link {child!r} has {len(js)} parent joints ({', '.join(repr(n) for n in js)})")
    by_name = {j.name: j for j in joints}
    for j in joints:
        if j.mimic is not None:
            src = by_name.get(j.mimic.joint)
            if src is None or not src.movable:
                faults.append(f"joint {j.name!r} mimics {j.mimic.joint!r}, which is not a movable joint")
            if not j.movable:
                faults.append(f"fixed joint {j.name!r} cannot mimic")
            chain, cur = {j.name}, src
            while cur is not None and cur.mimic is not None:
                if cur.name in chain:
                    faults.append(f"mimic joints form a loop through {j.name!r}")
                    break
                chain.add(cur.name)
                cur = by_name.get(cur.mimic.joint)
    if faults:
        raise InputError("; ".join(faults), where)

    children: dict[str, list[str]] = {n: [] for n in link_names}
    for j in joints:
        children[j.parent].append(j.child)
    roots = [n for n in link_names if n not in parents_of]
    if not roots:
        raise InputError("the joints form a cycle: every link has a parent, there is no root link", where)
    if len(roots) > 1:
        raise InputError(f"several root links (not connected by joints): {', '.join(map(repr, roots))}",
                         where)
    order: list[str] = []
    stack = [roots[0]]
    while stack:
        n = stack.pop()
        order.append(n)
        stack.extend(reversed(children[n]))
    if len(order) != len(link_names):
        lost = [n for n in link_names if n not in set(order)]
        raise InputError(f"the joints form a cycle through link(s) {', '.join(map(repr, lost))}", where)
    return order


# ---------------------------------------------------------------------------------- reading


def _read_joint(elem, index: int, where: Path) -> Joint:
    name = elem.get("name") or f"<joint #{index}>"
    what = f"joint '{name}'"
    jtype = elem.get("type") or ""
    links = {}
    for role in ("parent", "child"):
        sub = elem.find(role)
        if sub is None or not sub.get("link"):
            raise InputError(f"{what}: missing <{role} link=...>", where)
        links[role] = sub.get("link")
    T = read_origin(elem, where, what)
    axis_elem = elem.find("axis")
    axis = (np.array([1.0, 0.0, 0.0]) if axis_elem is None
            else read_floats(axis_elem, "xyz", 3, where, what + " axis", default=(1.0, 0.0, 0.0)))
    lower = upper = None
    if jtype in ("revolute", "prismatic"):
        limit = elem.find("limit")
        if limit is not None:
            lower = read_float(limit, "lower", where, what + " limit", default=0.0)
            upper = read_float(limit, "upper", where, what + " limit", default=0.0)
    norm = float(np.linalg.norm(axis))
    if jtype in MOVABLE_TYPES and norm > 1e-12 and abs(norm - 1.0) > 1e-6:
        log.warning("%s: %s axis %s has length %.6g; normalised to unit length", where, what,
                    np.array2string(axis, precision=6), norm)
    mimic = None
    mimic_elem = elem.find("mimic")
    if mimic_elem is not None:
        if not mimic_elem.get("joint"):
            raise InputError(f"{what}: <mimic> without a joint", where)
        mimic = Mimic(mimic_elem.get("joint"),
                      read_float(mimic_elem, "multiplier", where, what + " mimic", default=1.0),
                      read_float(mimic_elem, "offset", where, what + " mimic", default=0.0))
    return Joint(name, jtype, links["parent"], links["child"], T, axis, lower, upper, mimic)


def _check_collision_paths(link_elem, model_dir: Path, where: Path) -> None:
    """Collision meshes are not loaded, but their paths must be safe; missing ones are a warning."""
    for i, col in enumerate(link_elem.findall("collision")):
        mesh = col.find("geometry/mesh")
        if mesh is None or not mesh.get("filename"):
            continue
        what = f"link '{link_elem.get('name')}' collision {i}"
        try:
            resolve_asset_path(mesh.get("filename"), model_dir, where, what)
        except InputError as err:
            if "does not exist" not in err.what:
                raise
            log.warning("%s: %s (collision geometry is not loaded)", where, err.what)


def _visual_meshes(visual: UrdfVisual, loaded: dict[Path, list[trimesh.Trimesh]], model_dir: Path,
                   fbx_rotation: np.ndarray) -> list[trimesh.Trimesh]:
    """The meshes of one visual in the link frame, coloured (URDF colour or default grey if the
    mesh has none of its own)."""
    if visual.kind == "mesh":
        if visual.path not in loaded:
            loaded[visual.path] = load_mesh_file(visual.path, model_dir, fbx_rotation)
        meshes = [m.copy() for m in loaded[visual.path]]
        T = visual.T_link_visual @ np.diag([*visual.scale, 1.0])
    else:
        meshes = [primitive_mesh(visual)]
        T = visual.T_link_visual
    rgba = DEFAULT_RGBA if visual.rgba is None else visual.rgba
    for mesh in meshes:
        if mesh.visual.kind is None:
            colors = np.tile(np.round(np.asarray(rgba) * 255).astype(np.uint8), (len(mesh.vertices), 1))
            mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=colors)
        mesh.apply_transform(T)
        check_mesh(mesh, visual.path or "primitive")
    return meshes

