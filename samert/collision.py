"""Collision geometry: convex decomposition of part meshes (cached), and engine-independent checks
of how far meshes interpenetrate.

Decomposition. A part's visual meshes (its LINK frame, model units) are cut into convex pieces by
CoACD, then every piece is *refitted*: the surface of the part (all vertices plus area-uniform
samples) is assigned to the piece that reaches it first, and each piece becomes the convex hull of
the points it was given (pieces flatter than ``min_thickness`` are thickened). So the union of the
pieces covers the sampled surface, and its lowest point in any direction is the lowest point of
the visual mesh: CoACD's voxel remeshing of non-manifold input (a few % of the size) does not
leak into resting heights. Pieces are in the same frame and units as the input; scale them at
load time.

Cache. ``cache_dir() / "collision" / <key[:2]> / <key>/`` (``reart_data.io.cache_dir``, i.e.
``$REART_CACHE_DIR`` or ``~/.cache/reart-data``) holds ``pieces.npz``, one ``piece_NNN.obj`` per
piece (what pybullet loads) and ``meta.json``; the key is the SHA-256 of the mesh's vertices and
faces and of the parameters. A folder is built under a temporary name and renamed into place, so
readers never see half an entry; a concurrent writer of the same key loses the rename and uses
the winner's entry.

Checks (no physics engine involved): :func:`penetration_depth` between two triangle meshes,
:func:`box_penetration` of a mesh into a box, both in the meshes' common frame and units.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from reart_data.errors import InputError
from reart_data.io import cache_dir as _asset_cache_dir
from reart_data.io import current_umask
from reart_data.transforms import invert

log = logging.getLogger(__name__)

RECIPE = "reart-data collision v1"  # part of the cache key: change it to invalidate old entries


@dataclass(frozen=True)
class DecompositionParams:
    """CoACD settings (see ``coacd.run_coacd``) and the refit. Part of the cache key.

    ``threshold`` is CoACD's concavity bound (fraction of the part's size); ``max_convex_hull``
    caps the pieces per part (-1: no cap). For the refit the part's faces are first split to edges
    of at most ``max_edge``; ``min_thickness`` is the least thickness of a piece (flat sheets are
    thickened to it, both sides equally); both are fractions of the part's box diagonal.
    """

    threshold: float = 0.08
    max_convex_hull: int = 16
    resolution: int = 500
    preprocess_resolution: int = 40
    mcts_iterations: int = 40
    mcts_nodes: int = 10
    mcts_max_depth: int = 2
    seed: int = 0
    max_edge: float = 0.02
    min_thickness: float = 0.004

    @classmethod
    def fast(cls) -> DecompositionParams:
        """Coarser, quicker settings (tests)."""
        return cls(threshold=0.12, max_convex_hull=8, resolution=400, preprocess_resolution=30,
                   mcts_iterations=30, mcts_nodes=8, max_edge=0.03)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> DecompositionParams:
        names = set(cls.__dataclass_fields__)
        unknown = set(d) - names
        if unknown:
            raise InputError(f"unknown decomposition parameter(s): {', '.join(sorted(unknown))}")
        return cls(**d)


def collision_cache_dir() -> Path:
    """Default cache folder of decompositions: ``<reart cache>/collision``."""
    return _asset_cache_dir() / "collision"


@dataclass(frozen=True, eq=False)
class ConvexPieces:
    """The convex pieces of one mesh (input frame and units) and their OBJ files (pybullet)."""

    key: str
    pieces: tuple[trimesh.Trimesh, ...]
    obj_paths: tuple[Path, ...]
    seconds: float = 0.0          # decomposition time when computed, 0 when read from the cache
    cached: bool = False

    @property
    def points(self) -> np.ndarray:
        """(N, 3) all hull vertices (the pieces' support points)."""
        return np.concatenate([p.vertices for p in self.pieces]) if self.pieces else np.zeros((0, 3))


def mesh_key(vertices: np.ndarray, faces: np.ndarray, params: DecompositionParams) -> str:
    """SHA-256 (hex) of a mesh's vertices (float64) and faces (int64) and of the parameters."""
    h = hashlib.sha256(RECIPE.encode())
    h.update(json.dumps(params.to_dict(), sort_keys=True).encode())
    v = np.ascontiguousarray(vertices, dtype="<f8")
    f = np.ascontiguousarray(faces, dtype="<i8")
    h.update(np.array(v.shape + f.shape, dtype="<i8").tobytes())
    h.update(v.tobytes())
    h.update(f.tobytes())
    return h.hexdigest()


def merged_mesh(meshes: Sequence[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Geometry of several meshes as one (no colours), vertices merged, degenerate faces dropped."""
    if not meshes:
        raise ValueError("no meshes to merge")
    vs, fs, off = [], [], 0
    for m in meshes:
        vs.append(np.asarray(m.vertices, dtype=float))
        fs.append(np.asarray(m.faces, dtype=np.int64) + off)
        off += len(m.vertices)
    mesh = trimesh.Trimesh(np.concatenate(vs), np.concatenate(fs), process=False)
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    return mesh


def convex_pieces(mesh: trimesh.Trimesh, params: DecompositionParams | None = None,
                  cache: str | Path | None = None, name: str = "mesh") -> ConvexPieces:
    """The refitted convex decomposition of ``mesh``, from the cache or computed and cached.

    ``cache`` defaults to :func:`collision_cache_dir`; ``name`` is used in messages only.
    Raises :class:`InputError` (naming ``name``) for an empty mesh or an unwritable cache.
    """
    params = params or DecompositionParams()
    if len(mesh.faces) == 0:
        raise InputError("mesh has no faces to decompose", name)
    key = mesh_key(mesh.vertices, mesh.faces, params)
    root = Path(cache) if cache is not None else collision_cache_dir()
    entry = root / key[:2] / key
    got = _read_entry(entry, key)
    if got is not None:
        return got
    t0 = time.perf_counter()
    pieces = decompose(mesh, params)
    seconds = time.perf_counter() - t0
    log.info("%s: %d convex pieces in %.1f s (%d faces)", name, len(pieces), seconds, len(mesh.faces))
    try:
        _write_entry(entry, key, pieces, {"name": name, "faces": int(len(mesh.faces)),
                                          "seconds": round(seconds, 3), "params": params.to_dict()})
    except OSError as err:
        raise InputError(f"cannot write the collision cache {entry.parent} ({err.strerror}); "
                         "set REART_CACHE_DIR to a writable folder", name) from None
    got = _read_entry(entry, key)
    if got is None:  # pragma: no cover - only if the folder vanished between write and read
        raise InputError(f"collision cache entry {entry} unreadable right after writing", name)
    return ConvexPieces(got.key, got.pieces, got.obj_paths, seconds=seconds, cached=False)


def decompose(mesh: trimesh.Trimesh, params: DecompositionParams) -> list[trimesh.Trimesh]:
    """CoACD pieces of ``mesh`` refitted to its faces (see the module docstring); no cache."""
    import coacd

    coacd.set_log_level("error")
    raw = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64)),
        threshold=params.threshold, max_convex_hull=params.max_convex_hull,
        resolution=params.resolution, preprocess_resolution=params.preprocess_resolution,
        mcts_iterations=params.mcts_iterations, mcts_nodes=params.mcts_nodes,
        mcts_max_depth=params.mcts_max_depth, seed=params.seed)
    hulls = [np.asarray(v, dtype=float) for v, _ in raw if len(v) >= 4]
    diag = float(np.linalg.norm(mesh.extents))
    vertices, faces = trimesh.remesh.subdivide_to_size(
        np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces), params.max_edge * diag,
        max_iter=20)
    return refit(hulls, vertices, faces, params.min_thickness * diag)


def refit(hulls: Sequence[np.ndarray], vertices: np.ndarray, faces: np.ndarray,
          min_thickness: float) -> list[trimesh.Trimesh]:
    """Convex hulls of whole faces grouped by the piece (given by its hull vertices) nearest to
    each face's centroid, so that every face lies inside one output hull.

    Nearness is the largest signed plane distance of a point to a piece's hull (exact inside, a
    lower bound outside). A piece given no face is dropped. A group thinner than
    ``min_thickness`` along its thinnest principal axis is thickened to it. With no usable
    piece, all faces make one hull.
    """
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    planes = []
    for v in hulls:
        try:
            planes.append(ConvexHull(v, qhull_options="QJ").equations)
        except (QhullError, ValueError):
            continue
    if not planes:
        return [_hull(vertices[np.unique(faces)], min_thickness)]
    centroids = vertices[faces].mean(axis=1)
    dist = np.empty((len(centroids), len(planes)))
    for i, eq in enumerate(planes):
        for s in range(0, len(centroids), 8192):
            chunk = centroids[s:s + 8192]
            dist[s:s + 8192, i] = (chunk @ eq[:, :3].T + eq[:, 3]).max(axis=1)
    assign = np.argmin(dist, axis=1)
    out = []
    for i in range(len(planes)):
        mine = faces[assign == i]
        if len(mine):
            out.append(_hull(vertices[np.unique(mine)], min_thickness))
    return out


def _hull(points: np.ndarray, min_thickness: float) -> trimesh.Trimesh:
    """Convex hull of points, thickened along the thinnest principal axis to ``min_thickness``."""
    centred = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    axis = vt[-1]
    spread = centred @ axis
    thickness = float(spread.max() - spread.min()) if len(points) else 0.0
    if thickness < min_thickness or len(points) < 4:
        h = max(min_thickness - thickness, 1e-9) / 2.0
        points = np.concatenate([points + h * axis, points - h * axis])
    try:
        hull = trimesh.convex.convex_hull(points, qhull_options="QbB Pp Qt")
    except QhullError:
        hull = trimesh.convex.convex_hull(points, qhull_options="QbB Pp QJ")
    hull.fix_normals()
    return hull


# ------------------------------------------------------------------------------------ cache IO

def _write_obj(path: Path, mesh: trimesh.Trimesh) -> None:
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in np.asarray(mesh.vertices, dtype=float).tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(mesh.faces).tolist()]
    path.write_text("\n".join(lines) + "\n")


def _write_entry(entry: Path, key: str, pieces: list[trimesh.Trimesh], meta: dict) -> None:
    entry.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{key[:16]}.", dir=entry.parent))
    os.chmod(tmp, 0o777 & ~current_umask())  # mkdtemp makes 0700 folders; a shared cache is read by all
    try:
        arrays = {}
        for i, p in enumerate(pieces):
            arrays[f"v{i}"] = np.asarray(p.vertices, dtype="<f8")
            arrays[f"f{i}"] = np.asarray(p.faces, dtype="<i8")
            _write_obj(tmp / f"piece_{i:03d}.obj", p)
        np.savez(tmp / "pieces.npz", **arrays)
        meta = {"format": RECIPE, "key": key, "pieces": len(pieces), **meta}
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
        try:
            os.rename(tmp, entry)
        except OSError:
            if _read_entry(entry, key) is None:  # not a lost race but a broken entry: replace it
                shutil.rmtree(entry, ignore_errors=True)
                os.rename(tmp, entry)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _read_entry(entry: Path, key: str) -> ConvexPieces | None:
    try:
        meta = json.loads((entry / "meta.json").read_text())
        if meta.get("key") != key or meta.get("format") != RECIPE:
            return None
        n = int(meta["pieces"])
        with np.load(entry / "pieces.npz") as z:
            pieces = tuple(trimesh.Trimesh(z[f"v{i}"], z[f"f{i}"], process=False) for i in range(n))
        paths = tuple(entry.resolve() / f"piece_{i:03d}.obj" for i in range(n))
        if not all(p.is_file() for p in paths):
            return None
    except (OSError, ValueError, KeyError, json.JSONDecodeError):
        return None
    return ConvexPieces(key, pieces, paths, cached=True)


# ------------------------------------------------------------------------------------- checks

def surface_points(mesh: trimesh.Trimesh, spacing: float, seed: int = 0, max_points: int = 200000
                   ) -> np.ndarray:
    """(N, 3) the mesh's vertices plus area-uniform samples about ``spacing`` apart (mesh units)."""
    n = int(np.clip(mesh.area / max(spacing, 1e-12) ** 2, 0, max_points))
    pts = [np.asarray(mesh.vertices, dtype=float)]
    if n > 0:
        pts.append(trimesh.sample.sample_surface(mesh, n, seed=seed)[0])
    return np.concatenate(pts)


def solid_mesh(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh as a solid for inside tests: double-sided faces (the same triangle twice, opposite
    orientations, as PartNet-Mobility ships them: their winding numbers cancel to 0 everywhere)
    kept once, and every connected body's faces oriented consistently, outward where the body
    encloses a volume. Same surface, same frame."""
    m = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces), process=False)
    m.merge_vertices()
    _, keep = np.unique(np.sort(m.faces, axis=1), axis=0, return_index=True)
    m = trimesh.Trimesh(m.vertices, m.faces[np.sort(keep)], process=False)
    m.update_faces(m.nondegenerate_faces())
    trimesh.repair.fix_normals(m, multibody=True)
    return m


def winding_number(mesh: trimesh.Trimesh, points: np.ndarray, chunk: int = 500_000) -> np.ndarray:
    """Generalised winding number of ``mesh`` at ``points`` (Jacobson et al. 2013): ~1 inside a
    closed, outward-oriented mesh, ~0 outside; robust to small holes and open seams. Use a
    :func:`solid_mesh` (double-sided faces cancel)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    tri = np.asarray(mesh.triangles, dtype=float)
    out = np.zeros(len(points))
    step = max(1, chunk // max(len(tri), 1))
    for s in range(0, len(points), step):
        p = points[s:s + step]
        a = tri[None, :, 0, :] - p[:, None, :]
        b = tri[None, :, 1, :] - p[:, None, :]
        c = tri[None, :, 2, :] - p[:, None, :]
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        det = np.einsum("ijk,ijk->ij", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ijk,ijk->ij", a, b) * lc + np.einsum("ijk,ijk->ij", b, c) * la
               + np.einsum("ijk,ijk->ij", c, a) * lb)
        out[s:s + step] = np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)
    return out


class MeshProbe:
    """Queries against one triangle mesh: unsigned distance (open3d ray casting scene), inside
    (winding number > 0.5 in magnitude), and surface crossing tests (python-fcl BVH).

    ``solid`` (default: :func:`solid_mesh` of ``mesh``) is what the inside test uses; pass one
    built per rigid part when the mesh joins several bodies that were oriented separately.
    """

    def __init__(self, mesh: trimesh.Trimesh, solid: trimesh.Trimesh | None = None):
        import open3d as o3d

        self.mesh = mesh
        self.solid = solid if solid is not None else solid_mesh(mesh)
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
                                  o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)))
        self.bounds = np.asarray(mesh.bounds, dtype=float)
        self._fcl = None

    @property
    def fcl_object(self):
        """The mesh as a python-fcl collision object (BVH), built once."""
        if self._fcl is None:
            import fcl

            m = fcl.BVHModel()
            m.beginModel(len(self.mesh.vertices), len(self.mesh.faces))
            m.addSubModel(np.asarray(self.mesh.vertices, dtype=float),
                          np.asarray(self.mesh.faces, dtype=np.int32))
            m.endModel()
            self._fcl = fcl.CollisionObject(m, fcl.Transform())
        return self._fcl

    def crosses(self, other) -> bool:
        """Whether this surface and another probe's surface (or a python-fcl object) intersect."""
        import fcl

        obj = other.fcl_object if isinstance(other, MeshProbe) else other
        return fcl.collide(self.fcl_object, obj, fcl.CollisionRequest()) > 0

    def clearance(self, other) -> float:
        """Smallest distance between this surface and another probe's surface (or a python-fcl
        object); 0 when they cross."""
        import fcl

        obj = other.fcl_object if isinstance(other, MeshProbe) else other
        return max(0.0, float(fcl.distance(self.fcl_object, obj, fcl.DistanceRequest())))

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Unsigned distance of (N, 3) points to the surface (float32 precision)."""
        import open3d as o3d

        q = o3d.core.Tensor(np.asarray(points, dtype=np.float32).reshape(-1, 3))
        return self._scene.compute_distance(q).numpy().astype(float)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Whether points lie inside (winding number > 0.5)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if len(points) == 0:
            return np.zeros(0, bool)
        return np.abs(winding_number(self.solid, points)) > 0.5

    def depth_of(self, points: np.ndarray, reach: float, floor: float = 0.0) -> float:
        """Largest distance to the surface of those points that lie inside and within ``reach`` of
        the surface (``floor`` when none is deeper than it)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        lo, hi = self.bounds[0] - reach, self.bounds[1] + reach
        cand = points[np.all((points >= lo) & (points <= hi), axis=1)]
        if not len(cand):
            return floor
        d = self.distance(cand)
        sel = (d <= reach) & (d > floor)
        cand, d = cand[sel], d[sel]
        order = np.argsort(-d, kind="stable")      # deepest first: the first inside point wins
        for s in range(0, len(order), 256):
            idx = order[s:s + 256]
            inside = self.inside(cand[idx])
            if inside.any():
                return max(floor, float(d[idx][inside].max()))
        return floor


def penetration_depth(a: trimesh.Trimesh, b: trimesh.Trimesh, spacing: float, reach: float,
                      probes: tuple[MeshProbe, MeshProbe] | None = None,
                      points: tuple[np.ndarray, np.ndarray] | None = None) -> float:
    """How deep two triangle meshes (same frame and units) interpenetrate; 0 when they do not.

    The depth is the largest distance, to the other mesh's surface, of a surface point of one
    mesh (its vertices and samples ``spacing`` apart) that lies inside the other (winding number
    > 0.5); both ways. Only points within ``reach`` of the other surface are examined: deeper
    penetrations pass through every smaller depth, so they are found too, and reported as at
    least ``reach``. No physics engine is involved: the surfaces are first tested for crossing with
    python-fcl (BVH against BVH); surfaces that do not cross give 0 unless one mesh lies inside
    the other.
    """
    lo = np.maximum(a.bounds[0], b.bounds[0])
    hi = np.minimum(a.bounds[1], b.bounds[1])
    if np.any(lo > hi):
        return 0.0
    pa, pb = probes or (MeshProbe(a), MeshProbe(b))
    if not pa.crosses(pb):
        # disjoint surfaces: either apart, or one inside the other (a vertex tells)
        if pb.inside(a.vertices[:1]).any():
            return float(pb.distance(a.vertices).max())
        if pa.inside(b.vertices[:1]).any():
            return float(pa.distance(b.vertices).max())
        return 0.0
    sa, sb = points or (surface_points(a, spacing), surface_points(b, spacing))
    depth = pb.depth_of(sa, reach)
    return pa.depth_of(sb, reach, floor=depth)


def box_penetration(probe: MeshProbe, points: np.ndarray, T_frame_box: np.ndarray, extents: np.ndarray,
                    spacing: float, reach: float) -> float:
    """How deep a mesh and a solid box interpenetrate; 0 when they do not.

    ``probe`` is the mesh and ``points`` its surface points (same frame); the box has full
    ``extents`` (3,) and centre pose ``T_frame_box``. The depth is the larger of: the deepest mesh
    point inside the box (distance to the box's faces, exact), and the deepest point of the box's
    surface (sampled ``spacing`` apart) inside the mesh (a box corner pushed into a large flat
    face has no mesh point inside the box). Surfaces that do not cross (python-fcl) give 0 unless
    one lies inside the other.
    """
    import fcl

    T_frame_box = np.asarray(T_frame_box, dtype=float)
    extents = np.asarray(extents, dtype=float)
    box = trimesh.creation.box(extents, transform=T_frame_box)
    lo = np.maximum(box.bounds[0], probe.bounds[0])
    hi = np.minimum(box.bounds[1], probe.bounds[1])
    if np.any(lo > hi):
        return 0.0
    T_inv = invert(T_frame_box)
    q = np.asarray(points, dtype=float) @ T_inv[:3, :3].T + T_inv[:3, 3]
    slack = extents / 2.0 - np.abs(q)
    inside = np.all(slack > 0, axis=1)
    fbox = fcl.CollisionObject(fcl.Box(*extents), fcl.Transform(T_frame_box[:3, :3], T_frame_box[:3, 3]))
    if not probe.crosses(fbox):
        if inside.all():                       # the mesh lies inside the box
            return float(slack.min(axis=1).max())
        if probe.inside(T_frame_box[:3, 3]).any():  # the box lies inside the mesh
            return float(probe.distance(box.vertices).max())
        return 0.0
    depth = float(slack[inside].min(axis=1).max()) if inside.any() else 0.0
    return probe.depth_of(surface_points(box, spacing), reach, floor=depth)

