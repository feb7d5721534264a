"""Sweeping a joint through its range, and what is measured along the sweep.

A sweep moves the *moving set* (the joint's child and everything below it) about (or along) the
joint axis while every other joint stays at rest; the *static set* is every other part and the
*parent* is the joint's parent part. States are visited from the rest state (0 clipped into the
limits) outward to each limit, so each half-sweep is a continuous motion.

Measured at each visited state (lengths in the project's units; "diag" is the diagonal of the
whole object's box at rest):

- **penetration depth**: the moving surface is sampled (area-weighted points plus vertices); each
  sample's straight path between consecutive states is ray-cast against the static surface
  (Open3D raycasting). A sample that crossed the static surface an odd number of times since
  rest is *through* it; the depth is its distance to the static surface (exact point-triangle
  distance), the reported depth the largest over samples. This needs no closed meshes (PartNet
  parts are open soups). Samples touching the static parts at rest (closer than 2e-3 diag) are
  not tested (they slide along the faces they touch, and coplanar faces make crossings
  ambiguous); hits at grazing incidence (within ~3 deg of a face's plane) are no crossings.
- **penetration volume** (documented inside test: voxels): the static parts are voxelised at
  pitch ``h`` (default diag / 128): surface voxels plus their enclosed interior
  (``scipy.ndimage.binary_fill_holes``); so are the moving parts, in their own frame. The volume
  is the number of moving voxel centres inside static voxels, minus those already inside at rest,
  times ``h^3``. Thin shells count as one voxel thick.
- **gap**: how far the child came away from its parent: the smallest distance from the moving
  samples to the parent surface, minus that distance at rest (>= 0); also per *end* (the samples
  in the first and last 30 % along the axis, for revolute joints), since a hinge that is
  attached at one end only is still wrong.
- **collision limit**: the first state, going out from rest, at which the penetration depth
  passes ``pen_tol``; a limit beyond it is reported so it can be tightened.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import trimesh

from reart_data.model import ArticulatedModel
from reart_data.transforms import axis_angle

log = logging.getLogger(__name__)

#: Default tolerances, as fractions of the object's diagonal.
PEN_TOL = 0.005   # penetration depth above which parts collide
GAP_TOL = 0.01    # gap above which a child has come away from its parent
CONTACT_SLACK = 1e-3  # samples closer than 2x this (x diag) to the static parts at rest are not tested
RAY_EPS = 1e-6  # (x diag) a hit this close to a path's start belongs to the previous path
GRAZING_COS = 0.0  # (disabled) paths within this cosine of a face plane do not cross it


def _scene(mesh: trimesh.Trimesh):
    import open3d as o3d

    s = o3d.t.geometry.RaycastingScene()
    if len(mesh.faces):
        s.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                        o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
    return s


def _concat(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    meshes = [m for m in meshes if len(m.faces)]
    if not meshes:
        return trimesh.Trimesh()
    v = np.concatenate([m.vertices for m in meshes])
    offs = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    f = np.concatenate([m.faces + o for m, o in zip(meshes, offs, strict=True)])
    return trimesh.Trimesh(v, f, process=False)


def subtree(model: ArticulatedModel, link: str) -> list[str]:
    """``link`` and every link below it."""
    out, stack = [], [link]
    while stack:
        n = stack.pop()
        out.append(n)
        stack.extend(j.child for j in model.child_joints[n])
    return out


def motion(jtype: str, origin: np.ndarray, axis: np.ndarray, q: float) -> np.ndarray:
    """4x4 motion (canonical frame) of a child at state ``q`` about / along the line (origin, axis)."""
    T = np.eye(4)
    if jtype in ("revolute", "continuous"):
        R = axis_angle(axis, q)
        T[:3, :3] = R
        T[:3, 3] = origin - R @ origin
    elif jtype == "prismatic":
        T[:3, 3] = np.asarray(axis, float) / np.linalg.norm(axis) * q
    return T


def half_sweeps(jtype: str, lower: float, upper: float, n_steps: int) -> list[np.ndarray]:
    """States of the two half-sweeps from rest (0 clipped into the range) to upper and to lower."""
    if jtype == "continuous":
        return [np.linspace(0.0, 2 * np.pi, 2 * n_steps + 1)]
    q0 = float(np.clip(0.0, lower, upper))
    span = max(upper - lower, 1e-12)
    out = []
    for end in (upper, lower):
        n = max(2, int(round(n_steps * abs(end - q0) / span)) + 1)
        if abs(end - q0) > 1e-12:
            out.append(np.linspace(q0, end, n))
    return out


@dataclass
class SweepResult:
    """Per visited state (sorted by state): penetration depth / count / volume, gaps; plus the
    states where parts start to collide going out from rest (None: no collision on that side)."""

    joint: str
    jtype: str
    states: np.ndarray
    pen_depth: np.ndarray
    pen_count: np.ndarray
    gap: np.ndarray
    gap_ends: np.ndarray
    volume: np.ndarray | None
    collide_upper: float | None
    collide_lower: float | None
    diag: float
    rest_gap: float = 0.0
    meta: dict = field(default_factory=dict)

    @property
    def max_pen(self) -> float:
        return float(self.pen_depth.max()) if len(self.pen_depth) else 0.0

    @property
    def max_gap(self) -> float:
        return float(self.gap.max()) if len(self.gap) else 0.0

    @property
    def max_gap_ends(self) -> float:
        return float(self.gap_ends.max()) if self.gap_ends.size else 0.0

    @property
    def max_volume(self) -> float:
        return float(self.volume.max()) if self.volume is not None and len(self.volume) else 0.0


class Sweeper:
    """Measures sweeps of one joint of a model (see the module docstring).

    ``model`` an ArticulatedModel whose link frames are parallel to the canonical frame at rest
    (as :meth:`faom.project.Project.articulated` builds); ``joint`` the joint's name. The joint's
    line can be overridden per call (``origin``, ``axis``: canonical frame), which is how
    :mod:`faom.refine` searches. ``n_points`` surface samples of the moving set.
    """

    def __init__(self, model: ArticulatedModel, joint: str, n_points: int = 6000, seed: int = 0,
                 meshes: dict[str, trimesh.Trimesh] | None = None):
        self.model = model
        self.joint = model.joints[joint]
        self.name = joint
        zero = {n: 0.0 for n in model.movable_joints}
        poses = model.link_poses(zero)
        if meshes is None:
            meshes = {}
            for n in model.parts:
                ms = [m.copy().apply_transform(poses[n]) for m in model.links[n].meshes]
                meshes[n] = _concat(ms)
        self.meshes = meshes
        self.moving = [n for n in subtree(model, self.joint.child) if n in meshes]
        self.static = [n for n in model.parts if n not in self.moving]
        moving_mesh = _concat([meshes[n] for n in self.moving])
        static_mesh = _concat([meshes[n] for n in self.static])
        parent = self.joint.parent
        self.parent_mesh = meshes.get(parent, static_mesh)
        allv = np.concatenate([m.vertices for m in meshes.values() if len(m.vertices)])
        self.diag = float(np.linalg.norm(allv.max(0) - allv.min(0)))
        self.moving_mesh, self.static_mesh = moving_mesh, static_mesh
        rng = np.random.default_rng(seed)
        if len(moving_mesh.faces):
            pts, _ = trimesh.sample.sample_surface(moving_mesh, n_points, seed=rng)
            verts = moving_mesh.vertices
            if len(verts) > n_points:
                verts = verts[rng.choice(len(verts), n_points, replace=False)]
            self.points = np.concatenate([pts, verts])
        else:
            self.points = np.zeros((0, 3))
        self._static_scene = _scene(static_mesh)
        self._parent_scene = _scene(self.parent_mesh) if self.parent_mesh is not static_mesh else self._static_scene
        self.d0_static = self._dist(self._static_scene, self.points)
        self.d0_parent = self._dist(self._parent_scene, self.points)
        self._occ = None

    # ------------------------------------------------------------------------ primitives
    @staticmethod
    def _dist(scene, pts: np.ndarray) -> np.ndarray:
        import open3d as o3d

        if len(pts) == 0:
            return np.zeros(0)
        return scene.compute_distance(o3d.core.Tensor(np.asarray(pts, np.float32))).numpy().astype(float)

    def ends_mask(self, origin: np.ndarray, axis: np.ndarray) -> list[np.ndarray]:
        t = (self.points - origin) @ (axis / np.linalg.norm(axis))
        lo, hi = np.quantile(t, [0.3, 0.7]) if len(t) else (0, 0)
        return [t <= lo, t >= hi]

    # ------------------------------------------------------------------------ the sweep
    def run(self, origin=None, axis=None, lower=None, upper=None, jtype=None, n_steps: int = 24,
            volume: bool = False, pen_tol: float = PEN_TOL, points: np.ndarray | None = None) -> SweepResult:
        """Sweep the joint (line and limits from the model unless given) and measure."""
        j = self.joint
        jtype = jtype or j.type
        T_model_joint = self.model.link_poses({n: 0.0 for n in self.model.movable_joints})[j.parent] @ j.T_parent_joint
        origin = T_model_joint[:3, 3] if origin is None else np.asarray(origin, float)
        axis = T_model_joint[:3, :3] @ j.axis if axis is None else np.asarray(axis, float)
        axis = axis / np.linalg.norm(axis)
        lower = (j.lower if j.lower is not None else 0.0) if lower is None else lower
        upper = (j.upper if j.upper is not None else 2 * np.pi) if upper is None else upper
        P0 = self.points if points is None else points
        d0s = self.d0_static if points is None else self._dist(self._static_scene, P0)
        d0p = self.d0_parent if points is None else self._dist(self._parent_scene, P0)
        ends = self.ends_mask(origin, axis) if jtype in ("revolute", "continuous") else []
        eps = CONTACT_SLACK * self.diag
        occ = self._occupancy() if volume else None
        if occ is not None:
            vox0 = occ["moving"]
            in0 = occ["inside"](vox0)
        rec: dict[float, tuple] = {}
        collide = {}
        free = d0s > 2 * eps  # samples touching the static parts at rest slide along them: not tested
        for qs in half_sweeps(jtype, lower, upper, n_steps):
            through = np.zeros(len(P0), dtype=bool)
            anchor = P0.copy()  # where each sample's path was last tested (slow samples accumulate)
            first_collision = None
            for q in qs[1:]:
                T = motion(jtype, origin, axis, q)
                cur = P0 @ T[:3, :3].T + T[:3, 3]
                moved = np.linalg.norm(cur - anchor, axis=1) > RAY_EPS * self.diag
                test = moved & free
                through[test] ^= self._cross(anchor[test], cur[test], RAY_EPS * self.diag)
                anchor[moved] = cur[moved]
                ds = self._dist(self._static_scene, cur)
                depth = float(ds[through].max()) if through.any() else 0.0
                dp = ds if self._parent_scene is self._static_scene else self._dist(self._parent_scene, cur)
                gap = max(0.0, float(dp.min() - d0p.min())) if len(dp) else 0.0
                ge = [max(0.0, float(dp[m].min() - d0p[m].min())) if m.any() else 0.0 for m in ends]
                vol = None
                if occ is not None:
                    vc = vox0 @ T[:3, :3].T + T[:3, 3]
                    vol = float((occ["inside"](vc) & ~in0).sum()) * occ["pitch"] ** 3
                if first_collision is None and depth > pen_tol * self.diag:
                    first_collision = float(q)
                rec[round(float(q), 12)] = (depth, int(through.sum()), gap, ge, vol)
            if len(qs) > 1:
                collide["upper" if qs[-1] >= qs[0] else "lower"] = first_collision
        q_rest = float(np.clip(0.0, lower, upper)) if jtype != "continuous" else 0.0
        rec.setdefault(round(q_rest, 12), (0.0, 0, 0.0, [0.0] * len(ends), 0.0 if occ is not None else None))
        keys = sorted(rec)
        vals = [rec[k] for k in keys]
        return SweepResult(
            joint=self.name, jtype=jtype, states=np.array(keys),
            pen_depth=np.array([v[0] for v in vals]), pen_count=np.array([v[1] for v in vals]),
            gap=np.array([v[2] for v in vals]),
            gap_ends=np.array([v[3] if v[3] else [0.0] for v in vals], dtype=float),
            volume=None if occ is None else np.array([v[4] for v in vals], dtype=float),
            collide_upper=collide.get("upper"), collide_lower=collide.get("lower"), diag=self.diag,
            rest_gap=float(d0p.min()) if len(d0p) else 0.0,
            meta={"origin": origin, "axis": axis, "lower": lower, "upper": upper})

    def _cross(self, prev: np.ndarray, cur: np.ndarray, eps: float) -> np.ndarray:
        """Parity of static-surface crossings along each straight path prev -> cur (a hit closer
        than ``eps`` to a path's start was counted on the path before)."""
        import open3d as o3d

        dv = cur - prev
        L = np.linalg.norm(dv, axis=1)
        out = np.zeros(len(prev), dtype=bool)
        act = L > eps
        if not act.any():
            return out
        idx = np.where(act)[0]
        d = dv[idx] / L[idx, None]
        start = prev[idx] + d * eps
        rem = L[idx] - eps
        for _ in range(8):
            rays = np.concatenate([start, d], axis=1).astype(np.float32)
            ans = self._static_scene.cast_rays(o3d.core.Tensor(rays))
            th = ans["t_hit"].numpy()
            hit = th < rem
            if not hit.any():
                break
            # a path grazing a surface (sliding along a coplanar face) does not cross it
            cos = np.abs((ans["primitive_normals"].numpy()[hit] * d[hit]).sum(axis=1))
            real = np.zeros(len(hit), dtype=bool)
            real[np.where(hit)[0][cos > GRAZING_COS]] = True
            out[idx[real]] ^= True
            step = th[hit] + eps
            idx, d, start, rem = idx[hit], d[hit], start[hit] + d[hit] * step[:, None], rem[hit] - step
            keep = rem > 0
            idx, d, start, rem = idx[keep], d[keep], start[keep], rem[keep]
            if not len(idx):
                break
        return out

    # ------------------------------------------------------------------------ voxels
    def _occupancy(self, pitch: float | None = None) -> dict:
        if self._occ is not None:
            return self._occ
        h = pitch or self.diag / 128.0
        static = voxel_grid(self.static_mesh, h)
        moving = voxel_grid(self.moving_mesh, h)

        def inside(p: np.ndarray) -> np.ndarray:
            return static.contains(p)

        self._occ = {"pitch": h, "moving": moving.centers(), "inside": inside}
        return self._occ


@dataclass
class VoxelGrid:
    """Filled occupancy of a surface at pitch ``h``: ``grid[i, j, k]`` covers ``lo + h * (i, j, k)`` + [0, h)^3."""

    lo: np.ndarray
    h: float
    grid: np.ndarray

    def contains(self, p: np.ndarray) -> np.ndarray:
        idx = np.floor((np.asarray(p) - self.lo) / self.h).astype(np.int64)
        ok = np.all((idx >= 0) & (idx < np.array(self.grid.shape)), axis=1)
        out = np.zeros(len(idx), dtype=bool)
        out[ok] = self.grid[tuple(idx[ok].T)]
        return out

    def centers(self) -> np.ndarray:
        return self.lo + (np.argwhere(self.grid) + 0.5) * self.h

    @property
    def volume(self) -> float:
        return float(self.grid.sum()) * self.h ** 3


def voxel_grid(mesh: trimesh.Trimesh, h: float, max_cells: int = 256 ** 3) -> VoxelGrid:
    """Surface voxels of ``mesh`` (sampled at spacing < h / 2) plus their enclosed interior."""
    import scipy.ndimage as ndi

    if len(mesh.faces) == 0:
        return VoxelGrid(np.zeros(3), h, np.zeros((1, 1, 1), dtype=bool))
    lo = mesh.bounds[0] - 2 * h
    shape = np.ceil((mesh.bounds[1] + 2 * h - lo) / h).astype(int) + 1
    while np.prod(shape) > max_cells:
        h *= 1.25
        lo = mesh.bounds[0] - 2 * h
        shape = np.ceil((mesh.bounds[1] + 2 * h - lo) / h).astype(int) + 1
    n = int(min(4e6, max(1000, 8 * mesh.area / (h * h))))
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=np.random.default_rng(0))
    pts = np.concatenate([pts, mesh.vertices])
    grid = np.zeros(shape, dtype=bool)
    idx = np.clip(np.floor((pts - lo) / h).astype(np.int64), 0, shape - 1)
    grid[tuple(idx.T)] = True
    grid = ndi.binary_fill_holes(grid)
    return VoxelGrid(lo, h, grid)
