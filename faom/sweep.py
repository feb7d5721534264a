"""Sweeping a joint through its range, and what is measured along the sweep.

A sweep moves the *moving set* (the joint's child and everything below it) about (or along) the
joint axis while every other joint stays at rest; the *static set* is every other part and the
*parent* is the joint's parent part. States are visited from the rest state (0 clipped into the
limits) outward to each limit, so each half-sweep is a continuous motion.

The moving set is represented by surface samples (area-weighted points plus vertices). Measured
at each visited state; every length is in the project's units (metres, or the normalised units
of a PartNet-Mobility model), "diag" is the diagonal of the whole object's box at rest:

- **penetration depth** (length): how deep the moving samples are inside the static parts'
  *solid*. A sample's depth is its distance to the static surface (exact point-triangle
  distance, Open3D) when it is inside the solid, else 0; the reported depth is the largest
  increase of a sample's depth over its depth at rest (a sample inside at rest, e.g. in a
  pocket the scan closes, only counts for going deeper). *Inside* must work on PartNet's open
  triangle soups and on scans, watertight or not, so it is a **ray-parity vote**: 15 rays in
  fixed, well-spread directions (a Fibonacci sphere) are cast from the sample against the
  static surface (Open3D ``count_intersections``) and the sample is inside when at least 80 %
  of them cross it an odd number of times. On a closed mesh every ray agrees (the exact inside
  test); a hole only flips the rays that leave through it, so a sample in an open cavity (a
  dishwasher's tub, whose front is the moving door) or in front of one is outside, where a plain
  parity test or a majority vote says inside (measured on dishwasher_11700's door: 52 % diag
  with Open3D's ``compute_signed_distance``, 2.4 % with a 50 % vote, 0 with 80 %). A single
  sheet with no volume has no inside: crossing it shows in the penetration volume, not here.
- **penetration volume** (length^3): the static parts are voxelised at pitch ``h`` (default
  diag / 128): surface voxels plus their enclosed interior (``scipy.ndimage.binary_fill_holes``);
  so are the moving parts, in their own frame. The volume is the number of moving voxel centres
  inside static voxels, minus those already inside at rest, times ``h^3``. Thin shells count as
  one voxel thick.
- **gap** (length): whether the contact with the parent is *kept*. The *contact samples* are
  the moving samples that touch the parent at rest (closer than the closest one plus
  ``CONTACT_DELTA`` = 0.25 % diag). A sample's drift is the largest change of its distance to
  the parent, ``|d_q - d_0|``, since rest (on that side of rest). A child that stays attached
  keeps some contact: a drawer slides along its rails, a hinge's edge or barrel turns in place,
  a cap's ring turns on the tube's surface of revolution. ``gap`` is the drift of the best-kept
  contact sample (past the best 2 %, so a few stray samples do not decide); for revolute and
  continuous joints also per *end* (the contact samples in the first and last 30 % of the
  contact's extent along the axis): about a correct hinge the contact on the axis at both ends stays put, about a line
  beside the contact every contact sample turns off it (a hinge off by ``e`` lifts its edge by
  about ``e sin q``; a cap turned about an axis ``e`` off its tube's sinks and lifts by up to
  ``2e``), and a tilted hinge keeps its contact at one end only. For a **prismatic** joint a
  contact sample's drift is its distance from the tangent plane of the parent's surface at its
  rest contact point, ``|q a . n|`` (``a`` the slide direction, ``n`` the parent's normal there,
  or the direction from it where the sample does not touch it: beside an edge):
  a slide keeps its contact on the surface it runs along (a drawer on its rails, a lid's rim in
  the pot's wall), while a sample that runs off the end of that surface (the lid lifted clear of
  the wall) is not counted as coming away. The distance itself would be: it grows for every
  sample once the child is clear, and grows *less* for a lift tilted into the wall (the sample
  pressed into a thin wall stays close to it), so it rated a tilted lift-off better than the
  straight one (kitchen_pot_100015: 0.61 % diag at 0 deg, 0.52 % at 8 deg).
- **collision limit**: the first state, going out from rest, at which the penetration depth
  passes ``pen_tol``; a limit beyond it is reported so it can be tightened.

What a sweep costs (the figures are those of the definitions above, bit for bit:
``tests/test_faom_sweep_shortcuts.py``): the vote stops casting at a sample once its answer is
known (4 even rays of 15 make it outside: the first 4 rays are cast at every sample, the other 11
only where one of them was odd), a sample beyond the static surface's box (plus 1e-3 diag) is
outside uncast (each of the six half-spaces holds at least 4 of the rays, which all miss), and the
exact distances, the dear query, are asked only where they count (the samples inside, for their
depth; the contact samples, for their drift). A sweeper keeps its sweeps by their arguments:
refine rates many lines more than once.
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
CONTACT_DELTA = 0.0025  # (x diag) samples this much farther than the closest one still touch the parent
N_VOTE_RAYS = 15        # rays of the inside vote
INSIDE_VOTE = 0.8       # share of odd-parity rays that makes a sample inside
GAP_SHARE = 0.02        # the gap is the drift of the best-kept contact sample past this share of them


def _vote_directions(k: int = N_VOTE_RAYS) -> np.ndarray:
    i = np.arange(k) + 0.5
    phi = np.arccos(1 - 2 * i / k)
    th = np.pi * (1 + 5 ** 0.5) * i + 0.3  # offset: no ray along a frame axis (faces are often axis-aligned)
    return np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], axis=1)


VOTE_DIRECTIONS = _vote_directions()


def _vote_plan(dirs: np.ndarray) -> tuple[int, bool]:
    """How the vote can stop early without changing its answer: (the number of rays to cast first,
    whether a point outside the static box may be called outside uncast).

    A point is inside when at least ``need`` of the k rays cross the surface an odd number of times,
    so ``k - need + 1`` even rays make it outside: where the first that many are all even, the rest
    cannot change the answer. Outside the static surface's box (a margin beyond it) every ray that
    points away from the box (along the coordinate the point is beyond) misses the surface, even
    parity; with at least ``k - need + 1`` such rays in each of the six half-spaces the point is
    outside whatever the other rays say."""
    k = len(dirs)
    need = next(n for n in range(k + 1) if n / k >= INSIDE_VOTE - 1e-9)
    first = k - need + 1
    box_ok = all(int((s * dirs[:, i] > 1e-3).sum()) >= first for i in range(3) for s in (1.0, -1.0))
    return min(first, k), box_ok


VOTE_FIRST, VOTE_BOX = _vote_plan(VOTE_DIRECTIONS)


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
        # the static surface's box with a margin (1e-3 diag, far above float32 rounding): outside it
        # the inside vote's answer is known without casting (:func:`_vote_plan`)
        if len(static_mesh.faces):
            margin = 1e-3 * self.diag
            self._vote_box = (static_mesh.bounds[0] - margin, static_mesh.bounds[1] + margin)
        else:
            self._vote_box = None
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
        self.depth0 = self.depth(self.points, self.d0_static)
        self._occ = None
        self._runs: dict[tuple, SweepResult] = {}  # run()'s results by its arguments (ratings repeat)
        self._scenes: dict[int, tuple[trimesh.Trimesh, object]] = {}

    def scene(self, mesh: trimesh.Trimesh):
        """The Open3D raycasting scene of ``mesh`` (the static, parent or moving mesh, or another one),
        built once per sweeper: refine asks for the child's and the parent's many times."""
        if mesh is self.static_mesh:
            return self._static_scene
        if mesh is self.parent_mesh:
            return self._parent_scene
        if id(mesh) not in self._scenes:
            self._scenes[id(mesh)] = (mesh, _scene(mesh))  # the mesh kept: its id stays its own
        return self._scenes[id(mesh)][1]

    # ------------------------------------------------------------------------ primitives
    @staticmethod
    def _dist(scene, pts: np.ndarray) -> np.ndarray:
        import open3d as o3d

        if len(pts) == 0:
            return np.zeros(0)
        return scene.compute_distance(o3d.core.Tensor(np.asarray(pts, np.float32))).numpy().astype(float)

    def inside(self, pts: np.ndarray) -> np.ndarray:
        """Whether each point is inside the static parts' solid (the ray-parity vote of the module
        docstring)."""
        pts = np.asarray(pts, float)
        out = np.zeros(len(pts), dtype=bool)
        if len(pts) == 0 or len(self.static_mesh.faces) == 0:
            return out
        # the same answer as casting every ray at every point, cheaper (:func:`_vote_plan`): points
        # beyond the static box are outside; the first rays' all-even points are outside
        idx = np.arange(len(pts))
        if VOTE_BOX:
            lo, hi = self._vote_box
            idx = idx[np.all((pts >= lo) & (pts <= hi), axis=1)]
        if not len(idx):
            return out
        odd = np.zeros((len(idx), len(VOTE_DIRECTIONS)), dtype=np.int64)
        odd[:, :VOTE_FIRST] = self._parity(pts[idx], VOTE_DIRECTIONS[:VOTE_FIRST])
        maybe = odd[:, :VOTE_FIRST].any(axis=1)
        if VOTE_FIRST < len(VOTE_DIRECTIONS) and maybe.any():
            odd[np.ix_(maybe, np.arange(VOTE_FIRST, len(VOTE_DIRECTIONS)))] = self._parity(
                pts[idx[maybe]], VOTE_DIRECTIONS[VOTE_FIRST:])
        out[idx] = maybe & (odd.mean(axis=1) >= INSIDE_VOTE - 1e-9)
        return out

    def _parity(self, pts: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """(n, len(dirs)): 1 where the ray from a point along a direction crosses the static surface an
        odd number of times (Open3D ``count_intersections``), else 0."""
        import open3d as o3d

        k = len(dirs)
        rays = np.concatenate([np.repeat(pts, k, axis=0), np.tile(dirs, (len(pts), 1))], axis=1)
        c = self._static_scene.count_intersections(o3d.core.Tensor(rays.astype(np.float32))).numpy()
        return c.reshape(len(pts), k).astype(np.int64) % 2

    def depth(self, pts: np.ndarray, dist: np.ndarray | None = None) -> np.ndarray:
        """Depth of each point inside the static solid (its distance to the static surface; 0 outside)."""
        pts = np.asarray(pts, float)
        ins = self.inside(pts)
        if dist is not None:
            return np.where(ins, dist, 0.0)
        out = np.zeros(len(pts))
        out[ins] = self._dist(self._static_scene, pts[ins])  # the distance only where it counts
        return out

    def contact_mask(self, d0_parent: np.ndarray | None = None) -> np.ndarray:
        """The samples touching the parent at rest (closer than the closest one plus CONTACT_DELTA diag;
        at least the 20 closest)."""
        d0 = self.d0_parent if d0_parent is None else d0_parent
        if len(d0) == 0:
            return np.zeros(0, dtype=bool)
        m = d0 <= d0.min() + CONTACT_DELTA * self.diag
        if m.sum() < 20:
            m = d0 <= np.partition(d0, min(19, len(d0) - 1))[min(19, len(d0) - 1)]
        return m

    def parent_normals(self, pts: np.ndarray) -> np.ndarray:
        """Unit normals (unsigned) of the parent's distance field at ``pts``: the direction from the
        nearest point of the parent's surface (beside an edge or a corner that is not its face's
        normal), or that face's normal where the point touches it (closer than 1e-4 diag, well
        above float32 noise)."""
        import open3d as o3d

        if len(pts) == 0:
            return np.zeros((0, 3))
        pts = np.asarray(pts, float)
        ans = self._parent_scene.compute_closest_points(o3d.core.Tensor(pts.astype(np.float32)))
        n = ans["primitive_normals"].numpy().astype(float)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        g = pts - ans["points"].numpy().astype(float)
        d = np.linalg.norm(g, axis=1)
        apart = d > 1e-4 * self.diag
        n[apart] = g[apart] / d[apart, None]
        return n

    def ends_mask(self, origin: np.ndarray, axis: np.ndarray, pts: np.ndarray | None = None) -> list[np.ndarray]:
        """The samples of ``pts`` (default: the contact samples) in the first and last 30 % of
        their extent along the axis."""
        pts = self.points[self.contact_mask()] if pts is None else pts
        t = (pts - origin) @ (axis / np.linalg.norm(axis))
        if not len(t):
            return [t < 0, t < 0]
        lo, hi = t.min() + 0.3 * np.ptp(t), t.max() - 0.3 * np.ptp(t)
        return [t <= lo, t >= hi]

    # ------------------------------------------------------------------------ the sweep
    def run(self, origin=None, axis=None, lower=None, upper=None, jtype=None, n_steps: int = 24,
            volume: bool = False, pen_tol: float = PEN_TOL, points: np.ndarray | None = None) -> SweepResult:
        """Sweep the joint (line and limits from the model unless given) and measure. The result of a
        sweep of the sweeper's own samples is kept and given again for the same arguments (refine
        rates many lines more than once): treat it as read-only."""
        key = None
        if points is None:
            key = (None if origin is None else np.asarray(origin, float).tobytes(),
                   None if axis is None else np.asarray(axis, float).tobytes(),
                   lower, upper, jtype, n_steps, volume, pen_tol)
            if key in self._runs:
                return self._runs[key]
        res = self._run(origin, axis, lower, upper, jtype, n_steps, volume, pen_tol, points)
        if key is not None:
            if len(self._runs) >= 1024:
                self._runs.pop(next(iter(self._runs)))
            self._runs[key] = res
        return res

    def _run(self, origin, axis, lower, upper, jtype, n_steps: int, volume: bool, pen_tol: float,
             points: np.ndarray | None) -> SweepResult:
        j = self.joint
        jtype = jtype or j.type
        T_model_joint = self.model.link_poses({n: 0.0 for n in self.model.movable_joints})[j.parent] @ j.T_parent_joint
        origin = T_model_joint[:3, 3] if origin is None else np.asarray(origin, float)
        axis = T_model_joint[:3, :3] @ j.axis if axis is None else np.asarray(axis, float)
        axis = axis / np.linalg.norm(axis)
        lower = (j.lower if j.lower is not None else 0.0) if lower is None else lower
        upper = (j.upper if j.upper is not None else 2 * np.pi) if upper is None else upper
        P0 = self.points if points is None else np.asarray(points, float)
        dep0 = self.depth0 if points is None else self.depth(P0)
        d0p = self.d0_parent if points is None else self._dist(self._parent_scene, P0)
        contact = self.contact_mask(d0p)
        Pc, d0c = P0[contact], d0p[contact]
        ends = self.ends_mask(origin, axis, Pc) if jtype in ("revolute", "continuous") else []
        # a slide: how fast each contact sample leaves the tangent plane of the parent's surface at
        # its rest contact point (|a . n|; the module docstring)
        off_plane = np.abs(self.parent_normals(Pc) @ axis) if jtype == "prismatic" else None
        occ = self._occupancy() if volume else None
        if occ is not None:
            vox0 = occ["moving"]
            in0 = occ["inside"](vox0)
        rec: dict[float, tuple] = {}
        collide = {}
        for qs in half_sweeps(jtype, lower, upper, n_steps):
            drift = np.zeros(len(Pc))  # largest |d_q - d_0| of each contact sample since rest
            first_collision = None
            for q in qs[1:]:
                T = motion(jtype, origin, axis, q)
                cur = P0 @ T[:3, :3].T + T[:3, 3]
                # distances only where they count: a sample's depth inside the static solid, and the
                # contact samples' distance to the parent
                ins = self.inside(cur)
                parent_is_static = self._parent_scene is self._static_scene
                need = ins | contact if off_plane is None and parent_is_static else ins
                ds = np.zeros(len(cur))
                ds[need] = self._dist(self._static_scene, cur[need])
                deeper = np.where(ins, ds, 0.0) - dep0
                depth = max(0.0, float(deeper.max())) if len(deeper) else 0.0
                n_deeper = int((deeper > 1e-3 * self.diag).sum())
                if off_plane is not None:
                    drift = np.maximum(drift, abs(q) * off_plane)
                else:
                    dpc = ds[contact] if parent_is_static else self._dist(self._parent_scene, cur[contact])
                    drift = np.maximum(drift, np.abs(dpc - d0c))
                gap = _kept(drift)
                ge = [_kept(drift[m]) for m in ends]
                vol = None
                if occ is not None:
                    vc = vox0 @ T[:3, :3].T + T[:3, 3]
                    vol = float((occ["inside"](vc) & ~in0).sum()) * occ["pitch"] ** 3
                if first_collision is None and depth > pen_tol * self.diag:
                    first_collision = float(q)
                rec[round(float(q), 12)] = (depth, n_deeper, gap, ge, vol)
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


def _kept(drift: np.ndarray) -> float:
    """The drift of the best-kept sample past the GAP_SHARE best (0 without samples)."""
    if len(drift) == 0:
        return 0.0
    k = int(GAP_SHARE * len(drift))
    return float(np.partition(drift, k)[k])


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
    """Surface voxels of ``mesh`` (area-weighted samples, ~8 per voxel face) plus their enclosed
    interior (holes of one voxel in the sampled shell closed first)."""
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
    # random samples miss a few surface voxels of a large face, and one missing voxel lets the
    # outside leak in: close the shell (dilate), fill, and take the dilation back (erode)
    ball = ndi.generate_binary_structure(3, 3)
    filled = ndi.binary_erosion(ndi.binary_fill_holes(ndi.binary_dilation(grid, ball)), ball, border_value=0)
    return VoxelGrid(lo, h, filled | grid)
