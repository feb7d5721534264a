"""Semi-automatic part segmentation with exact cuts.

A segmentation is a list of *steps* applied in order to the scan (in the canonical frame); each
step gives some faces to one part, later steps overriding earlier ones; faces no step claims
belong to the default part. Steps:

- ``plane``: faces on the positive side of a plane (``origin``, ``normal``);
- ``box``: faces inside an oriented box (``center``, ``size``, optional ``rpy``);
- ``polygon``: faces whose projection into a named rendered view falls inside a polygon drawn
  in that view's pixel coordinates (the polygon is extruded along the view rays: it selects
  through the whole object, front and back);
- ``components``: the connected components (vertices joined by position) nearest to seed points;
- ``labels``: a per-face label file over the ORIGINAL scan faces (one part name, or 0-based part
  index, or ``-`` for "leave as is", per line; or a ``.npy`` integer array, -1 = leave).

Cuts are exact: every triangle that straddles a cutting plane (a plane, a box face, or a plane
through the view's camera centre and a polygon edge) is split on it, new vertices get
interpolated UVs / colours, shared edges get one new vertex (no cracks). So no face is lost or
duplicated: the part areas add up to the scan's area (to rounding), and each piece keeps its
texture coordinates. Each output face remembers the scan face it came from (``origin``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from reart_data.camera import Intrinsics
from reart_data.errors import InputError
from reart_data.transforms import apply, invert, make_T, rpy_to_matrix

log = logging.getLogger(__name__)

STEP_OPS = ("plane", "box", "polygon", "components", "labels")


@dataclass
class CutMesh:
    """A triangle mesh being cut: per-vertex ``uv`` / ``colors`` (optional), per-face ``origin``
    (index of the scan face it came from) and ``labels`` (part index, -1 = unassigned)."""

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None = None
    colors: np.ndarray | None = None
    image: object | None = None  # PIL image of the texture
    origin: np.ndarray = field(default=None)  # type: ignore[assignment]
    labels: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=np.float64)
        self.faces = np.asarray(self.faces, dtype=np.int64)
        if self.origin is None:
            self.origin = np.arange(len(self.faces))
        if self.labels is None:
            self.labels = np.full(len(self.faces), -1, dtype=np.int64)

    @classmethod
    def from_trimesh(cls, mesh: trimesh.Trimesh) -> CutMesh:
        uv = colors = image = None
        vis = mesh.visual
        if isinstance(vis, trimesh.visual.TextureVisuals) and vis.uv is not None:
            uv = np.asarray(vis.uv, dtype=np.float64)
            image = getattr(vis.material, "image", None)
        elif vis.kind == "vertex":
            colors = np.asarray(vis.vertex_colors, dtype=np.uint8)
        return cls(np.array(mesh.vertices), np.array(mesh.faces), uv=uv, colors=colors, image=image)

    @property
    def area_faces(self) -> np.ndarray:
        tri = self.vertices[self.faces]
        return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)

    @property
    def centroids(self) -> np.ndarray:
        return self.vertices[self.faces].mean(axis=1)

    def submesh(self, mask: np.ndarray, name: str = "") -> trimesh.Trimesh:
        """The faces in ``mask`` as a trimesh with compacted vertices and the same visual."""
        faces = self.faces[mask]
        used, inverse = np.unique(faces.ravel(), return_inverse=True)
        mesh = trimesh.Trimesh(self.vertices[used], inverse.reshape(-1, 3), process=False)
        if self.uv is not None:
            mat = trimesh.visual.material.SimpleMaterial(image=self.image, diffuse=(255, 255, 255, 255),
                                                         name=name or "material")
            mesh.visual = trimesh.visual.TextureVisuals(uv=self.uv[used], material=mat)
        elif self.colors is not None:
            mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=self.colors[used])
        mesh.metadata["origin_faces"] = self.origin[mask]
        return mesh


# ------------------------------------------------------------------------------------ exact cut


def split_plane(cm: CutMesh, origin: np.ndarray, normal: np.ndarray, face_mask: np.ndarray | None = None,
                tol: float | None = None) -> CutMesh:
    """Split every face (in ``face_mask``) that straddles the plane into pieces on either side.

    ``origin`` a point of the plane, ``normal`` its normal (any length), both in the mesh frame.
    Vertices closer than ``tol`` (default 1e-9 of the mesh size) count as on the plane. New
    vertices interpolate position, uv and colour along the cut edge; faces keep ``origin`` and
    ``labels``. Orientation (winding) is preserved.
    """
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    if tol is None:
        tol = 1e-9 * max(float(np.ptp(cm.vertices, axis=0).max()), 1e-12)
    d = (cm.vertices - np.asarray(origin, dtype=float)) @ n
    s = np.where(d > tol, 1, np.where(d < -tol, -1, 0))
    sf = s[cm.faces]
    straddle = (sf.max(axis=1) > 0) & (sf.min(axis=1) < 0)
    if face_mask is not None:
        straddle &= face_mask
    if not straddle.any():
        return cm
    idx = np.where(straddle)[0]
    F = cm.faces[idx]
    S = sf[idx]
    # roll each face so that its "lonely" vertex comes first: the one whose sign differs from both
    # others (sign 0 vertices: the face has one vertex on the plane, the other two on either side)
    one_zero = (S == 0).any(axis=1)
    majority = np.sign(S.sum(axis=1))
    lonely = np.where(one_zero, np.argmax(S == 0, axis=1), np.argmax(S != majority[:, None], axis=1))
    rows = np.arange(len(F))[:, None]
    order = (lonely[:, None] + np.arange(3)[None, :]) % 3
    F = F[rows, order]
    # unique cut edges -> one new vertex each
    nv = len(cm.vertices)
    e_ab = np.sort(F[:, [0, 1]], axis=1)
    e_ac = np.sort(F[:, [0, 2]], axis=1)
    e_bc = np.sort(F[:, [1, 2]], axis=1)
    need = np.concatenate([e_ab[~one_zero], e_ac[~one_zero], e_bc[one_zero]])
    edges, inv = np.unique(need, axis=0, return_inverse=True)
    inv = inv.ravel()
    t = d[edges[:, 0]] / (d[edges[:, 0]] - d[edges[:, 1]])
    t = np.clip(t, 0.0, 1.0)[:, None]
    new_v = cm.vertices[edges[:, 0]] * (1 - t) + cm.vertices[edges[:, 1]] * t
    # the cut point lies on the plane: project out the rounding
    new_v -= ((new_v - origin) @ n)[:, None] * n
    vertices = np.concatenate([cm.vertices, new_v])
    uv = None if cm.uv is None else np.concatenate([cm.uv, cm.uv[edges[:, 0]] * (1 - t) + cm.uv[edges[:, 1]] * t])
    colors = None
    if cm.colors is not None:
        c = cm.colors[edges[:, 0]].astype(float) * (1 - t) + cm.colors[edges[:, 1]].astype(float) * t
        colors = np.concatenate([cm.colors, np.clip(np.round(c), 0, 255).astype(np.uint8)])
    m2 = int((~one_zero).sum())
    m1 = int(one_zero.sum())
    x_ab = np.empty(len(F), dtype=np.int64)
    x_ac = np.empty(len(F), dtype=np.int64)
    x_bc = np.empty(len(F), dtype=np.int64)
    x_ab[~one_zero] = nv + inv[:m2]
    x_ac[~one_zero] = nv + inv[m2:2 * m2]
    x_bc[one_zero] = nv + inv[2 * m2:2 * m2 + m1]
    a, b, c = F[:, 0], F[:, 1], F[:, 2]
    tz = one_zero
    tn = ~one_zero
    pieces = [
        np.stack([a[tz], b[tz], x_bc[tz]], axis=1), np.stack([a[tz], x_bc[tz], c[tz]], axis=1),
        np.stack([a[tn], x_ab[tn], x_ac[tn]], axis=1), np.stack([x_ab[tn], b[tn], c[tn]], axis=1),
        np.stack([x_ab[tn], c[tn], x_ac[tn]], axis=1),
    ]
    src = [idx[tz], idx[tz], idx[tn], idx[tn], idx[tn]]
    keep = ~straddle
    faces = np.concatenate([cm.faces[keep]] + pieces)
    src_all = np.concatenate([np.where(keep)[0]] + src)
    out = CutMesh(vertices, faces, uv=uv, colors=colors, image=cm.image,
                  origin=cm.origin[src_all], labels=cm.labels[src_all])
    return out


# ------------------------------------------------------------------------------------ named views

VIEW_DIRECTIONS = {  # camera position direction from the object centre (canonical frame), image up
    "front": ((1, 0, 0), (0, 0, 1)), "back": ((-1, 0, 0), (0, 0, 1)),
    "left": ((0, 1, 0), (0, 0, 1)), "right": ((0, -1, 0), (0, 0, 1)),
    "top": ((0, 0, 1), (-1, 0, 0)), "bottom": ((0, 0, -1), (1, 0, 0)),
    "iso": ((1, -1, 0.8), (0, 0, 1)), "iso_back": ((-1, 1, 0.8), (0, 0, 1)),
}


@dataclass(frozen=True)
class ViewCamera:
    """A named view: pinhole intrinsics and ``T_cam_canon`` (OpenCV camera <- canonical frame)."""

    name: str
    intrinsics: Intrinsics
    T_cam_canon: np.ndarray

    def to_dict(self) -> dict:
        k = self.intrinsics
        return {"view": self.name, "width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy,
                "cx": k.cx, "cy": k.cy, "T_cam_canon": np.round(self.T_cam_canon, 9).tolist()}

    @classmethod
    def from_dict(cls, d: dict, where: str = "view") -> ViewCamera:
        try:
            k = Intrinsics(float(d["fx"]), float(d["fy"]), float(d["cx"]), float(d["cy"]), int(d["width"]),
                           int(d["height"]))
            T = np.asarray(d["T_cam_canon"], dtype=float).reshape(4, 4)
        except (KeyError, TypeError, ValueError) as err:
            raise InputError(f"bad view camera ({err})", where) from None
        return cls(str(d.get("view", "custom")), k, T)


def view_camera(name: str, bounds: np.ndarray, size: int = 640) -> ViewCamera:
    """The named view of an object with canonical-frame ``bounds`` (2, 3): a 40 deg camera
    looking at the box centre from ``VIEW_DIRECTIONS[name]``, far enough to see the whole box."""
    from reart_data.transforms import look_at

    if name not in VIEW_DIRECTIONS:
        raise InputError(f"unknown view {name!r}; views: {', '.join(VIEW_DIRECTIONS)}")
    direction, up = (np.asarray(v, dtype=float) for v in VIEW_DIRECTIONS[name])
    direction /= np.linalg.norm(direction)
    bounds = np.asarray(bounds, dtype=float)
    center = bounds.mean(axis=0)
    radius = 0.5 * float(np.linalg.norm(bounds[1] - bounds[0]))
    fov = np.radians(40.0)
    dist = radius / np.sin(fov / 2) * 1.05
    T_canon_cam = look_at(center + direction * dist, center, up)
    f = (size / 2) / np.tan(fov / 2)
    k = Intrinsics(f, f, (size - 1) / 2, (size - 1) / 2, size, size)
    return ViewCamera(name, k, invert(T_canon_cam))


# ------------------------------------------------------------------------------------ region tests


def _point_in_polygon(pts: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd test of (N, 2) points against a (K, 2) polygon (pixels)."""
    x, y = pts[:, 0], pts[:, 1]
    inside = np.zeros(len(pts), dtype=bool)
    k = len(poly)
    for i in range(k):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % k]
        cond = (y1 > y) != (y2 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xs = (x2 - x1) * (y - y1) / (y2 - y1) + x1
        inside ^= cond & (x < xs)
    return inside


def _box_frame(step: dict) -> tuple[np.ndarray, np.ndarray]:
    center = np.asarray(step["center"], dtype=float)
    R = rpy_to_matrix(step.get("rpy", (0.0, 0.0, 0.0)))
    return make_T(R, center), np.asarray(step["size"], dtype=float)


def apply_step(cm: CutMesh, step: dict, part_index: dict[str, int], project_dir: Path | None,
               where: str) -> tuple[CutMesh, np.ndarray]:
    """Apply one segmentation step; return the cut mesh and the mask of faces it selects.

    ``step`` is one validated entry of the annotation's ``segmentation.steps`` (see
    :mod:`faom.project`); the selected faces are not yet relabelled (the caller does that).
    """
    op = step["op"]
    if op == "plane":
        o, n = np.asarray(step["origin"], float), np.asarray(step["normal"], float)
        cm = split_plane(cm, o, n)
        sel = (cm.centroids - o) @ n > 0
        return cm, sel
    if op == "box":
        T, size = _box_frame(step)
        R, c = T[:3, :3], T[:3, 3]
        for axis in range(3):
            for sign in (1.0, -1.0):
                n = R[:, axis] * sign
                cm = split_plane(cm, c + n * size[axis] / 2, n)
        local = (cm.centroids - c) @ R
        sel = np.all(np.abs(local) <= size / 2, axis=1)
        return cm, sel
    if op == "polygon":
        cam = step["_camera"]
        poly = np.asarray(step["points"], dtype=float)
        # the same polygon cuts the same faces wherever it starts and whichever way it runs: its edges
        # are cut in one order (from the lowest (u, v) corner, positive shoelace area)
        if np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1]) < 0:
            poly = poly[::-1]
        poly = np.roll(poly, -int(np.lexsort((poly[:, 1], poly[:, 0]))[0]), axis=0)
        T_canon_cam = invert(cam.T_cam_canon)
        C = T_canon_cam[:3, 3]
        k = cam.intrinsics
        rays = k.backproject_pixels(poly, np.ones(len(poly)))  # through the corners, z = 1
        rays_canon = rays @ T_canon_cam[:3, :3].T
        for i in range(len(poly)):
            r1, r2 = rays_canon[i], rays_canon[(i + 1) % len(poly)]
            n = np.cross(r1, r2)
            if np.linalg.norm(n) < 1e-15:
                continue
            # only faces whose projection's box meets this edge's box need the cut; the slack is an
            # angle (1e-6 rad), not pixels, so the same polygon cuts the same faces at any view size
            uv, front = _project(cm, cam)
            slack = 1e-6 * k.fx
            lo = np.minimum(poly[i], poly[(i + 1) % len(poly)]) - slack
            hi = np.maximum(poly[i], poly[(i + 1) % len(poly)]) + slack
            tri = uv[cm.faces]
            near = (tri.max(axis=1) >= lo).all(axis=1) & (tri.min(axis=1) <= hi).all(axis=1)
            near &= front[cm.faces].all(axis=1)
            cm = split_plane(cm, C, n, face_mask=near)
        cent_cam = apply(cam.T_cam_canon, cm.centroids)
        z = cent_cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uvc = k.project(cent_cam)
        sel = (z > 0) & _point_in_polygon(uvc, poly)
        return cm, sel
    if op == "components":
        plain = trimesh.Trimesh(cm.vertices, cm.faces, process=False)
        plain.merge_vertices(merge_tex=True, merge_norm=True)
        comps = trimesh.graph.connected_components(plain.face_adjacency, nodes=np.arange(len(cm.faces)),
                                                   min_len=1)
        comp_of = np.empty(len(cm.faces), dtype=np.int64)
        for ci, comp in enumerate(comps):
            comp_of[comp] = ci
        sel = np.zeros(len(cm.faces), dtype=bool)
        within = step.get("within")
        cand = np.ones(len(cm.faces), dtype=bool) if within is None else cm.labels == part_index[within]
        cents = cm.centroids
        for seed in np.asarray(step["seeds"], dtype=float).reshape(-1, 3):
            dist = np.linalg.norm(cents - seed, axis=1)
            dist[~cand] = np.inf
            f = int(np.argmin(dist))
            if np.isfinite(dist[f]):
                sel |= (comp_of == comp_of[f]) & cand
        return cm, sel
    if op == "labels":
        labels = read_label_file(project_dir / step["file"] if project_dir else Path(step["file"]),
                                 part_index, int(cm.origin.max()) + 1 if len(cm.origin) else 0)
        per_face = labels[cm.origin]
        step["_labels"] = per_face
        return cm, per_face >= 0
    raise InputError(f"unknown segmentation op {op!r} (ops: {', '.join(STEP_OPS)})", where)


def _project(cm: CutMesh, cam: ViewCamera) -> tuple[np.ndarray, np.ndarray]:
    p = apply(cam.T_cam_canon, cm.vertices)
    z = p[:, 2]
    k = cam.intrinsics
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = k.project(p)
    uv[~np.isfinite(uv)] = 0.0
    return uv, z > 0


def read_label_file(path: Path, part_index: dict[str, int], n_faces: int) -> np.ndarray:
    """Per-scan-face part indices (-1 = leave) from a label file (text: one name / index / '-' per
    line; ``.npy``: integer array). Refuses unknown part names and a wrong face count."""
    if not path.is_file():
        raise InputError("label file does not exist", path)
    names = {i: n for n, i in part_index.items()}
    if path.suffix == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except (ValueError, OSError) as err:
            raise InputError(f"not a readable .npy array ({err})", path) from None
        if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
            raise InputError(f"label array must be 1-D integers, got {arr.shape} {arr.dtype}", path)
        labels = arr.astype(np.int64)
        bad = labels[(labels >= len(part_index)) | (labels < -1)]
        if len(bad):
            raise InputError(f"label {int(bad[0])} is not a part index (parts 0..{len(part_index) - 1}, -1 = none)",
                             path)
    else:
        lines = [ln.strip() for ln in path.read_text().splitlines()]
        lines = [ln for ln in lines if ln and not ln.startswith("#")]
        labels = np.empty(len(lines), dtype=np.int64)
        for i, ln in enumerate(lines):
            if ln == "-":
                labels[i] = -1
            elif ln in part_index:
                labels[i] = part_index[ln]
            elif ln.lstrip("-").isdigit() and -1 <= int(ln) < len(part_index):
                labels[i] = int(ln)
            else:
                raise InputError(f"line {i + 1}: {ln!r} is not a part (parts: {', '.join(names.values())})", path)
    if len(labels) != n_faces:
        raise InputError(f"label file has {len(labels)} labels but the scan has {n_faces} faces", path)
    return labels


@dataclass
class Segmentation:
    """The result of a segmentation: the cut mesh (labels set) and the part names in index order."""

    mesh: CutMesh
    parts: list[str]

    def part_mesh(self, name: str) -> trimesh.Trimesh:
        return self.mesh.submesh(self.mesh.labels == self.parts.index(name), name=name)

    def part_meshes(self) -> dict[str, trimesh.Trimesh]:
        return {n: self.part_mesh(n) for n in self.parts}

    def areas(self) -> dict[str, float]:
        a = self.mesh.area_faces
        return {n: float(a[self.mesh.labels == i].sum()) for i, n in enumerate(self.parts)}


def segment(mesh: trimesh.Trimesh, parts: list[str], steps: list[dict], default: str,
            project_dir: Path | None = None, where: str = "segmentation") -> Segmentation:
    """Run the steps on ``mesh`` (canonical frame) and check every part ends up with faces.

    Refused: a step that selects no face ("a cut that leaves a part empty" shows here first), and
    a part with no faces once all steps ran (another step took them all).
    """
    part_index = {n: i for i, n in enumerate(parts)}
    cm = CutMesh.from_trimesh(mesh)
    cm.labels[:] = part_index[default]
    for i, step in enumerate(steps):
        cm, sel = apply_step(cm, step, part_index, project_dir, where)
        desc = describe_step(step)
        if not sel.any():
            raise InputError(f"segmentation step {i + 1} ({desc}) selects no faces, so it leaves its part "
                             "empty; move or enlarge it", where)
        if step["op"] == "labels":
            cm.labels[sel] = step.pop("_labels")[sel]
        else:
            cm.labels[sel] = part_index[step["part"]]
        if sel.all() and step["op"] != "labels":
            log.warning("%s: step %d (%s) selects every face", where, i + 1, desc)
    counts = np.bincount(cm.labels, minlength=len(parts))
    empty = [parts[i] for i in range(len(parts)) if counts[i] == 0]
    if empty:
        raise InputError(f"part(s) {', '.join(map(repr, empty))} have no faces after segmentation (a later step "
                         "took them all, or no step assigns them)", where)
    return Segmentation(cm, list(parts))


def describe_step(step: dict) -> str:
    op = step["op"]
    if op == "plane":
        return f"plane -> {step['part']}, origin {np.round(step['origin'], 4).tolist()}, normal " \
               f"{np.round(step['normal'], 3).tolist()}"
    if op == "box":
        return f"box -> {step['part']}, centre {np.round(step['center'], 4).tolist()}, size " \
               f"{np.round(step['size'], 4).tolist()}"
    if op == "polygon":
        return f"polygon -> {step['part']} in view {step.get('view', '?')}, {len(step['points'])} points"
    if op == "components":
        return f"components -> {step['part']}, {len(np.reshape(step['seeds'], (-1, 3)))} seed(s)"
    return f"labels from {step.get('file')}"


def labels_from_part_meshes(mesh: trimesh.Trimesh, part_meshes: dict[str, trimesh.Trimesh],
                            tol: float | None = None) -> list[str]:
    """A per-face label list for ``mesh`` by matching each face to the part meshes.

    For a mesh merged from the part meshes (parts forgotten), every face is also a face of one
    part: faces are matched exactly by their three corners (rounded to ``tol``, default 1e-6 of
    the diagonal, in any vertex order). Faces that match no part triangle (a mesh re-triangulated
    since) fall back to the part whose surface is nearest to the face centre (exact distances
    through Open3D's raycasting scene).
    """
    import open3d as o3d

    diag = float(np.linalg.norm(mesh.extents)) or 1.0
    tol = tol if tol is not None else 1e-6 * diag
    names = list(part_meshes)

    def keys(m: trimesh.Trimesh) -> np.ndarray:
        flat = np.round(np.asarray(m.vertices)[np.asarray(m.faces)] / tol).astype(np.int64)  # (F, 3, 3)
        # sort the three corners of each face (lexicographically) so the key ignores vertex order
        idx = np.lexsort((flat[:, :, 2], flat[:, :, 1], flat[:, :, 0]), axis=1)
        flat = np.take_along_axis(flat, idx[:, :, None], axis=1)
        return flat.reshape(len(flat), 9)

    table: dict[bytes, int] = {}
    for i, n in enumerate(names):
        for k in keys(part_meshes[n]):
            table.setdefault(k.tobytes(), i)
    label = np.full(len(mesh.faces), -1, dtype=np.int64)
    for f, k in enumerate(keys(mesh)):
        label[f] = table.get(k.tobytes(), -1)
    miss = label < 0
    if miss.any():
        cents = mesh.triangles_center[miss].astype(np.float32)
        best = np.full(len(cents), np.inf)
        lab = np.zeros(len(cents), dtype=np.int64)
        for i, n in enumerate(names):
            pm = part_meshes[n]
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(o3d.core.Tensor(np.asarray(pm.vertices, np.float32)),
                                o3d.core.Tensor(np.asarray(pm.faces, np.uint32)))
            d = scene.compute_distance(o3d.core.Tensor(cents)).numpy()
            better = d < best
            best[better] = d[better]
            lab[better] = i
        label[miss] = lab
        log.info("%d of %d faces matched no part triangle; labelled by the nearest part", int(miss.sum()),
                 len(label))
    return [names[i] for i in label]
