"""Collision geometry: convex pieces of part meshes, decomposed (cached) or as a package ships them.

The one convex decomposition of the project: FAOM's export writes its pieces into a package
(``collision/<link>_<k>.obj``) and SAMERT simulates with them (:func:`package_pieces`), or
decomposes the visual meshes itself where a model ships no convex pieces (PartNet-Mobility).

Decomposition (:func:`decompose`). A mesh (any frame, any units) is cut into convex pieces by
CoACD, run in a child process (``python -m reart_data._coacd``: CoACD is native code that can
crash on open or non-manifold meshes; a crash, a timeout or no usable piece falls back to one
hull, with a warning). Then every piece is *refitted*: the mesh's faces, split to edges of at most
``max_edge``, are grouped by the piece nearest to each face, and each piece becomes the convex
hull of its faces' vertices (pieces flatter than ``min_thickness`` are thickened). So the union of
the pieces covers every face, and its lowest point in any direction is the lowest point of the
mesh: CoACD's voxel remeshing of non-manifold input (a few % of the size) does not leak into
resting heights. Pieces are in the same frame and units as the input; scale them at load time.

Cache. ``cache_dir() / "collision" / <key[:2]> / <key>/`` (``reart_data.io.cache_dir``, i.e.
``$REART_CACHE_DIR``, else ``$XDG_CACHE_HOME/reart-data``, else ``~/.cache/reart-data``) holds
``pieces.npz``, one ``piece_NNN.obj`` per piece (what pybullet loads) and ``meta.json``; the key is
the SHA-256 of the mesh's vertices and faces and of the parameters (:func:`convex_pieces`), or of
the pieces themselves (:func:`pieces_of`, a package's pieces). A folder is built under a temporary
name and renamed into place, so readers never see half an entry; a concurrent writer of the same
key loses the rename and uses the winner's entry.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from .errors import InputError
from .io import cache_dir, current_umask
from .urdf import load_mesh_file, parse_xml, primitive_mesh, read_visuals
from .urdf_write import write_obj

log = logging.getLogger(__name__)

RECIPE = "reart-data collision v1"  # part of the cache key: change it to invalidate old entries
PACKAGE_RECIPE = "reart-data package pieces v1"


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

    @classmethod
    def export(cls, quality: str = "fast", threshold: float = 0.1, max_hulls: int = 8) -> DecompositionParams:
        """FAOM export's settings: ``quality`` ``fast`` or ``high`` (a finer search, slower)."""
        if quality not in ("fast", "high"):
            raise InputError(f"collision quality must be fast or high, got {quality!r}")
        if quality == "fast":
            return cls(threshold=threshold, max_convex_hull=max_hulls, resolution=500, preprocess_resolution=30,
                       mcts_iterations=30, mcts_nodes=10, mcts_max_depth=2)
        return cls(threshold=threshold, max_convex_hull=max_hulls, resolution=2000, preprocess_resolution=50,
                   mcts_iterations=150, mcts_nodes=20, mcts_max_depth=3)

    def coacd_options(self) -> dict:
        """The keyword arguments of ``coacd.run_coacd``."""
        d = self.to_dict()
        for k in ("max_edge", "min_thickness"):
            d.pop(k)
        return d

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
    return cache_dir() / "collision"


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


def _hash_mesh(h, vertices: np.ndarray, faces: np.ndarray) -> None:
    v = np.ascontiguousarray(vertices, dtype="<f8")
    f = np.ascontiguousarray(faces, dtype="<i8")
    h.update(np.array(v.shape + f.shape, dtype="<i8").tobytes())
    h.update(v.tobytes())
    h.update(f.tobytes())


def mesh_key(vertices: np.ndarray, faces: np.ndarray, params: DecompositionParams) -> str:
    """SHA-256 (hex) of a mesh's vertices (float64) and faces (int64) and of the parameters."""
    h = hashlib.sha256(RECIPE.encode())
    h.update(json.dumps(params.to_dict(), sort_keys=True).encode())
    _hash_mesh(h, vertices, faces)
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
    got = _read_entry(_entry(cache, key), key)
    if got is not None:
        return got
    t0 = time.perf_counter()
    pieces = decompose(mesh, params, name)
    seconds = time.perf_counter() - t0
    log.info("%s: %d convex pieces in %.1f s (%d faces)", name, len(pieces), seconds, len(mesh.faces))
    got = _store(cache, key, pieces, {"name": name, "faces": int(len(mesh.faces)), "seconds": round(seconds, 3),
                                      "params": params.to_dict()}, name)
    return ConvexPieces(got.key, got.pieces, got.obj_paths, seconds=seconds, cached=False)


def pieces_of(meshes: Sequence[trimesh.Trimesh], cache: str | Path | None = None,
              name: str = "mesh") -> ConvexPieces:
    """Given convex pieces (e.g. :func:`package_pieces`) as a cache entry: their OBJ files as
    :func:`convex_pieces` writes them (full precision), keyed by their content."""
    if not meshes:
        raise InputError("no convex pieces", name)
    h = hashlib.sha256(PACKAGE_RECIPE.encode())
    for m in meshes:
        _hash_mesh(h, m.vertices, m.faces)
    key = h.hexdigest()
    got = _read_entry(_entry(cache, key), key)
    if got is not None:
        return got
    got = _store(cache, key, list(meshes), {"name": name, "source": "package"}, name)
    return ConvexPieces(got.key, got.pieces, got.obj_paths, cached=False)


def package_pieces(urdf: str | Path) -> dict[str, list[trimesh.Trimesh]]:
    """The convex collision pieces a URDF package ships, per link (link frame, model units, the
    URDF's ``<origin>`` and mesh ``scale`` applied), as FAOM's export writes them.

    Only links whose every ``<collision>`` is convex (a closed mesh whose volume is within 0.1 %
    of its convex hull's, or a box / sphere) are given; the others (no collision element, or
    collision meshes that are not convex pieces, such as PartNet-Mobility's visual meshes) are
    left out, for the caller to decompose. Bad paths or meshes raise :class:`InputError`.
    """
    urdf = Path(urdf)
    robot = parse_xml(urdf)
    out: dict[str, list[trimesh.Trimesh]] = {}
    for elem in robot.findall("link"):
        pieces: list[trimesh.Trimesh] = []
        for g in read_visuals(elem, {}, urdf.parent, urdf, tag="collision"):
            if g.kind == "mesh":
                meshes = load_mesh_file(g.path, urdf.parent)
                T = g.T_link_visual @ np.diag([*g.scale, 1.0])
            elif g.kind in ("box", "sphere"):
                meshes, T = [primitive_mesh(g)], g.T_link_visual
            else:
                pieces = []
                break
            meshes = [trimesh.Trimesh(m.vertices, m.faces, process=False).apply_transform(T) for m in meshes]
            if not all(_is_convex(m) for m in meshes):
                pieces = []
                break
            pieces += meshes
        if pieces:
            out[elem.get("name")] = pieces
    return out


def _is_convex(mesh: trimesh.Trimesh) -> bool:
    if not mesh.is_watertight:
        return False
    try:  # qhull's own volume: a tenth of the time of building trimesh's hull mesh (per piece, per load)
        hull = float(ConvexHull(np.asarray(mesh.vertices, dtype=float)).volume)
    except (QhullError, ValueError):
        return False
    return bool(hull > 0 and abs(abs(mesh.volume) - hull) <= 1e-3 * hull)


# ------------------------------------------------------------------------------ decomposition

def decompose(mesh: trimesh.Trimesh, params: DecompositionParams, name: str = "mesh") -> list[trimesh.Trimesh]:
    """CoACD pieces of ``mesh`` refitted to its faces (see the module docstring); no cache."""
    hulls = run_coacd(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64),
                      params.coacd_options(), name)
    diag = float(np.linalg.norm(mesh.extents))
    vertices, faces = trimesh.remesh.subdivide_to_size(
        np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces), params.max_edge * diag,
        max_iter=20)
    return refit(hulls, vertices, faces, params.min_thickness * diag)


def run_coacd(vertices: np.ndarray, faces: np.ndarray, options: dict, name: str = "mesh",
              timeout: float = 300.0) -> list[np.ndarray]:
    """CoACD's convex hulls (their vertices, (N, 3) each, 4 or more) in a child process; [] with
    a logged warning when it crashes, times out or gives nothing (the refit then makes one hull)."""
    with tempfile.TemporaryDirectory(prefix="reart-coacd-") as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, vertices=np.asarray(vertices, np.float64), faces=np.asarray(faces, np.int64))
        try:
            run = subprocess.run([sys.executable, "-m", "reart_data._coacd", str(src), str(dst), json.dumps(options)],
                                 capture_output=True, text=True, timeout=timeout)
            why = f"exit status {run.returncode}" + (f": {run.stderr.strip().splitlines()[-1]}"
                                                     if run.stderr.strip() else "")
            ok = run.returncode == 0 and dst.is_file()
        except subprocess.TimeoutExpired:
            ok, why = False, f"no result in {timeout:.0f} s"
        hulls = []
        if ok:
            with np.load(dst) as z:
                hulls = [z[f"v{k}"] for k in range(int(z["n"])) if len(z[f"v{k}"]) >= 4]
            why = "no piece"
    if not hulls:
        log.warning("%s: CoACD failed (%s); one convex hull instead", name, why)
    return hulls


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

def _entry(cache: str | Path | None, key: str) -> Path:
    root = Path(cache) if cache is not None else collision_cache_dir()
    return root / key[:2] / key


def _store(cache: str | Path | None, key: str, pieces: list[trimesh.Trimesh], meta: dict, name: str) -> ConvexPieces:
    entry = _entry(cache, key)
    try:
        _write_entry(entry, key, pieces, meta)
    except OSError as err:
        raise InputError(f"cannot write the collision cache {entry.parent} ({err.strerror}); "
                         "set REART_CACHE_DIR to a writable folder", name) from None
    got = _read_entry(entry, key)
    if got is None:  # pragma: no cover - only if the folder vanished between write and read
        raise InputError(f"collision cache entry {entry} unreadable right after writing", name)
    return got


def _write_entry(entry: Path, key: str, pieces: list[trimesh.Trimesh], meta: dict) -> None:
    entry.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{key[:16]}.", dir=entry.parent))
    os.chmod(tmp, 0o777 & ~current_umask())  # mkdtemp makes 0700 folders; a shared cache is read by all
    try:
        arrays = {}
        for i, p in enumerate(pieces):
            arrays[f"v{i}"] = np.asarray(p.vertices, dtype="<f8")
            arrays[f"f{i}"] = np.asarray(p.faces, dtype="<i8")
            write_obj(p, tmp / f"piece_{i:03d}.obj")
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
