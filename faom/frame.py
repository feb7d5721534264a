"""Proposing and editing the canonical frame of a scan (the convention: :mod:`faom.templates`).

Proposal (:func:`propose_frame`), in the scan frame:

1. **up** (+z): the outward normal of the face the scan rests on, negated. Candidate faces are
   the facets of the scan's convex hull (coplanar hull triangles merged); a facet is a resting
   face when the centre of mass, projected along its normal, falls inside it (statically
   stable); the largest stable facet wins, ties (within 10 %) going to the one facing the scan
   frame's -z (scanners mostly export z up).
2. **front** (+x): an axis of the smallest rectangle around the scan seen from above: its long
   side for stapler, cutter, scissors and most PartNet categories, its short side for box and
   drawer (their hinge / drawer fronts run along the long side). The sign cannot be read from
   the shape: +x points to the side holding less of the scan's surface area (the stapling end
   of a stapler, the free edge of a lid are thinner than the hinge end) - check it in the
   ``front`` view and flip it with ``faom frame MODEL --flip-x`` where it is wrong.
3. **origin**: the centre of the tight box in these axes.
"""

from __future__ import annotations

import numpy as np
import trimesh

from reart_data.transforms import axis_angle, invert, make_T

from .templates import Template

#: Categories whose +x runs along the short side of the footprint.
SHORT_SIDE_FRONT = ("box", "drawer", "storagefurniture", "refrigerator", "microwave", "table")


def _frame_from_axes(x: np.ndarray, z: np.ndarray, points: np.ndarray) -> np.ndarray:
    z = z / np.linalg.norm(z)
    x = x - (x @ z) * z
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)  # columns: canonical axes in the scan frame
    local = points @ R
    center_local = (local.min(axis=0) + local.max(axis=0)) / 2
    return make_T(R, R @ center_local)


def resting_normal(mesh: trimesh.Trimesh) -> np.ndarray:
    """Outward normal (scan frame) of the face the scan most plausibly rests on."""
    hull = mesh.convex_hull
    com = mesh.center_mass if mesh.is_watertight else mesh.triangles_center.T @ mesh.area_faces / mesh.area
    facets = list(hull.facets) + [[i] for i in range(len(hull.faces)) if not any(i in f for f in hull.facets)]
    best = []
    for f in facets:
        f = np.asarray(f)
        n = hull.face_normals[f[0]]
        area = float(hull.area_faces[f].sum())
        # project the centre of mass on the facet's plane and test it against the facet triangles
        p0 = hull.vertices[hull.faces[f[0]][0]]
        proj = com - ((com - p0) @ n) * n
        tri = hull.vertices[hull.faces[f]]
        inside = trimesh.triangles.points_to_barycentric(tri, np.repeat(proj[None], len(f), axis=0))
        stable = bool((inside >= -1e-9).all(axis=1).any())
        best.append((stable, area, n))
    stable = [b for b in best if b[0]] or best
    top = max(b[1] for b in stable)
    down = np.array([0.0, 0.0, -1.0])
    # scanners mostly export z up: a stable face under the scan (normal within 20 deg of -z)
    # holding a fair share of the largest one's area wins
    under = [b for b in stable if b[2] @ down > np.cos(np.radians(20.0)) and b[1] >= 0.3 * top]
    if under:
        return max(under, key=lambda b: b[1])[2]
    near = [b for b in stable if b[1] >= 0.9 * top]
    return max(near, key=lambda b: float(b[2] @ down))[2]


def propose_frame(mesh: trimesh.Trimesh, template: Template) -> np.ndarray:
    """``T_scan_canon`` proposed for a scan (see the module docstring)."""
    n = resting_normal(mesh)
    z = -n
    # footprint rectangle in the plane normal to z
    e1 = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(z, e1)
    pts = np.asarray(mesh.vertices)
    hull2 = np.stack([pts @ e1, pts @ e2], axis=1)
    T2, ext = trimesh.bounds.oriented_bounds_2D(hull2)
    R2 = T2[:2, :2].T  # columns: rectangle axes in (e1, e2) coordinates
    axes = [R2[0, i] * e1 + R2[1, i] * e2 for i in range(2)]
    long_i = int(np.argmax(ext))
    short = template.category in SHORT_SIDE_FRONT
    x = axes[1 - long_i] if short else axes[long_i]
    x = x / np.linalg.norm(x)
    # sign: toward the side with less surface area
    c = mesh.triangles_center
    side = (c - c.mean(axis=0)) @ x
    mid = (side.max() + side.min()) / 2
    if mesh.area_faces[side > mid].sum() > mesh.area_faces[side < mid].sum():
        x = -x
    return _frame_from_axes(x, z, pts)


def edit_frame(T_scan_canon: np.ndarray, points_scan: np.ndarray, flip_x: bool = False, rotate_z_deg: float = 0.0,
               up: str | None = None) -> np.ndarray:
    """A new ``T_scan_canon``: the canonical x flipped (180 deg about z), rotated about z, or a new up
    axis named in the *current* canonical frame ('+x', '-y', ...); re-centred on the scan's box."""
    R = T_scan_canon[:3, :3].copy()
    x, z = R[:, 0], R[:, 2]
    if up:
        sign = -1.0 if up.startswith("-") else 1.0
        k = "xyz".index(up[-1])
        new_z = sign * R[:, k]
        new_x = x if abs(x @ new_z) < 0.9 else (R[:, 2] if k != 2 else R[:, 0]) * (1.0 if k != 2 else -sign)
        x, z = new_x - (new_x @ new_z) * new_z, new_z
    if flip_x:
        x = -x
    if rotate_z_deg:
        x = axis_angle(z, np.radians(rotate_z_deg)) @ x
    return _frame_from_axes(x, z, points_scan)


def change_of_frame(T_scan_old: np.ndarray, T_scan_new: np.ndarray) -> np.ndarray:
    """``T_new_old``: maps old canonical coordinates to new ones."""
    return invert(T_scan_new) @ T_scan_old
