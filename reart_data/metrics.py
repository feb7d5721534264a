"""Pose, box and joint metrics of category-level articulated pose estimation (NOCS / ReArtNOCS style).

Per part: rotation error (degrees, geodesic), translation error (centimetres, between part
centres), exact 3D IoU of oriented boxes. Matching: greedy by score per image and class, each
prediction taking the unmatched ground truth of highest 3D IoU (ties: first listed), as NOCS'
``compute_3d_matches``. AP: PASCAL VOC all-point interpolation (area under the monotone precision
envelope). Joints: axis angle error (degrees) and the closest distance between axis lines.
Lengths are in the caller's unit (metres in labels) except where a name says ``_cm``; boxes and
lines in one common frame (the OpenCV camera frame in labels). ``docs/evaluation.md`` has the
definitions and the prediction format.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .transforms import rotation_angle

log = logging.getLogger(__name__)

# Thresholds of the paper's table (ReArtNOCS, Experiments: Metrics).
ROT_THRESHOLDS_DEG = tuple(float(d) for d in range(1, 11))      # AP_{1:10} deg
TRANS_THRESHOLDS_CM = tuple(float(c) for c in range(1, 11))     # AP_{1:10} cm
IOU_THRESHOLDS = (0.5, 0.55, 0.6, 0.65, 0.7)                    # AP_{0.5:0.7}
# The sign pattern of box corner i: (x, y, z) = SIGNS[i]; i = 4 ix + 2 iy + iz (labels' bbox3d_cam order).
SIGNS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
# The 6 faces as corner indices in cyclic order: x-, x+, y-, y+, z-, z+.
_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))


# ------------------------------------------------------------------------------------ part errors
def rotation_error_deg(R_pred: np.ndarray, R_gt: np.ndarray, sym_axis: Sequence[float] | None = None
                       ) -> float:
    """Geodesic angle between two 3x3 rotations, in degrees (0..180).

    ``sym_axis`` (a direction in the object frame, e.g. ``(0, 1, 0)``): the object is symmetric
    about it, and the error is the angle between the axis as each rotation maps it (NOCS' rule for
    bottles, bowls, cans).
    """
    R_pred, R_gt = np.asarray(R_pred, float), np.asarray(R_gt, float)
    if sym_axis is not None:
        return vector_angle_deg(R_pred @ np.asarray(sym_axis, float), R_gt @ np.asarray(sym_axis, float))
    return float(np.degrees(rotation_angle(R_pred, R_gt)))


def translation_error_cm(t_pred: Sequence[float], t_gt: Sequence[float]) -> float:
    """Euclidean distance between two points given in metres, in centimetres."""
    return float(np.linalg.norm(np.asarray(t_pred, float) - np.asarray(t_gt, float)) * 100.0)


def vector_angle_deg(a: Sequence[float], b: Sequence[float], directed: bool = True) -> float:
    """Angle between two non-zero vectors in degrees; undirected (lines): ``min(angle, 180 - angle)``."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    cos = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    if not directed:
        cos = abs(cos)
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def line_distance(p1: Sequence[float], d1: Sequence[float], p2: Sequence[float], d2: Sequence[float],
                  parallel_tol: float = 1e-9) -> float:
    """Closest distance between the 3D lines ``p1 + a d1`` and ``p2 + b d2`` (units of the points).

    Skew or intersecting lines: ``|(p2 - p1) . (d1 x d2)| / |d1 x d2|``. Parallel lines (``|sin|`` of
    the angle between the directions below ``parallel_tol``): the distance from ``p2`` to line 1.
    Directions need not be unit length but must be non-zero.
    """
    p1, d1, p2, d2 = (np.asarray(v, float) for v in (p1, d1, p2, d2))
    u1, u2 = d1 / np.linalg.norm(d1), d2 / np.linalg.norm(d2)
    w = p2 - p1
    n = np.cross(u1, u2)
    sin = float(np.linalg.norm(n))
    if sin < parallel_tol:
        return float(np.linalg.norm(np.cross(w, u1)))
    return float(abs(w @ n) / sin)


# -------------------------------------------------------------------------------------- 3D boxes
@dataclass(frozen=True)
class Box3D:
    """An oriented box: ``center`` (3,), ``R`` (3, 3) with the box axes as columns, ``size`` (3,) full
    edge lengths, all in one frame and unit. Corner i is ``center + R (SIGNS[i] * size / 2)``."""

    center: np.ndarray
    R: np.ndarray
    size: np.ndarray

    @staticmethod
    def from_corners(corners: Sequence[Sequence[float]]) -> Box3D:
        """The box through 8 corners in the labels' order (``SIGNS``); a slightly non-rectangular
        input is fitted (mean edge vectors, nearest rotation by SVD). A flat box (an edge of length
        0) keeps its orientation: the missing axis is the cross product of the other two."""
        c = np.asarray(corners, float).reshape(8, 3)
        axes = []
        for bit in (4, 2, 1):  # x, y, z
            axes.append(np.mean([c[i ^ bit] - c[i] for i in range(8) if not i & bit], axis=0))
        A = np.stack(axes, axis=1)
        size = np.linalg.norm(A, axis=0)
        ok = size > 1e-12 * max(float(size.max()), 1e-300)
        U = np.zeros((3, 3))
        U[:, ok] = A[:, ok] / size[ok]
        for _ in range(3 - int(ok.sum())):  # complete missing axes (right-handed, cyclic order)
            k = int(np.flatnonzero(~ok)[0])
            i, j = (k + 1) % 3, (k + 2) % 3
            if ok[i] and ok[j]:
                U[:, k] = np.cross(U[:, i], U[:, j])
            elif ok[i] or ok[j]:
                known = U[:, i] if ok[i] else U[:, j]
                other = np.eye(3)[int(np.argmin(np.abs(known)))]
                U[:, k] = np.cross(known, other) if ok[i] else np.cross(other, known)
            else:
                U[:, k] = np.eye(3)[k]
            n = np.linalg.norm(U[:, k])
            U[:, k] = U[:, k] / n if n > 0 else np.eye(3)[k]
            ok[k] = True
        W, _, Vt = np.linalg.svd(U)
        R = W @ Vt
        if np.linalg.det(R) < 0:  # a mirrored corner order: flip z (the same box, now a rotation)
            R[:, 2] *= -1
        return Box3D(c.mean(axis=0), R, size)

    @staticmethod
    def from_nocs_pose(R: Sequence, t: Sequence[float], s: float, extents_nocs: Sequence[float]) -> Box3D:
        """The part box ``0.5 +- extents_nocs / 2`` in NOCS mapped by ``p = s R p' + t``."""
        R = np.asarray(R, float)
        center = s * R @ np.full(3, 0.5) + np.asarray(t, float)
        return Box3D(center, R, s * np.asarray(extents_nocs, float))

    def padded(self, min_size: float) -> Box3D:
        """The same box with every edge at least ``min_size`` long (flat parts get a thickness)."""
        return Box3D(self.center, self.R, np.maximum(self.size, min_size))

    def corners(self) -> np.ndarray:
        """(8, 3) corners in the ``SIGNS`` order."""
        return self.center + (SIGNS * self.size / 2.0) @ self.R.T

    @property
    def volume(self) -> float:
        return float(np.prod(self.size))

    def contains(self, points: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """Boolean (N,): points inside the box, faces included, grown by ``tol``."""
        local = (np.asarray(points, float) - self.center) @ self.R
        return np.all(np.abs(local) <= self.size / 2.0 + tol, axis=-1)


def _clip(poly: list[list[float]], axis: int, sign: float, h: float, tol: float) -> list[list[float]]:
    """Sutherland-Hodgman: the part of a convex polygon where ``sign * p[axis] <= h`` (points up to
    ``tol`` outside count as on the plane, so coincident faces survive rounding). Plain floats:
    polygons have at most a dozen vertices."""
    d = [sign * p[axis] - h for p in poly]
    if max(d) <= tol:
        return poly
    if min(d) > tol:
        return []
    out = []
    k = len(poly)
    for i in range(k):
        j = (i + 1) % k
        inside_i, inside_j = d[i] <= tol, d[j] <= tol
        if inside_i:
            out.append(poly[i])
        if inside_i != inside_j:
            lam = min(max(d[i] / (d[i] - d[j]), 0.0), 1.0)
            p, q = poly[i], poly[j]
            out.append([p[0] + (q[0] - p[0]) * lam, p[1] + (q[1] - p[1]) * lam, p[2] + (q[2] - p[2]) * lam])
    return out


def _faces_inside(a: Box3D, b: Box3D) -> list[np.ndarray]:
    """The faces of box ``a`` clipped to box ``b``: polygons on the boundary of their intersection."""
    ca = ((a.corners() - b.center) @ b.R).tolist()  # in b's frame: b is the axis-aligned box +- size / 2
    half = (b.size / 2.0).tolist()
    tol = 1e-9 * float(max(a.size.max(), b.size.max()))
    out = []
    for face in _FACES:
        poly = [ca[i] for i in face]
        for axis in range(3):
            for sign in (1.0, -1.0):
                if poly:
                    poly = _clip(poly, axis, sign, half[axis], tol)
        if poly:
            out.append(np.asarray(poly) @ b.R.T + b.center)
    return out


def box_intersection_volume(a: Box3D, b: Box3D) -> float:
    """Exact volume of the intersection of two oriented boxes.

    The boundary of the intersection (a convex polytope) is made of the faces of each box clipped
    to the other box (Sutherland-Hodgman, robust to coincident faces); the volume is
    that of the convex hull of those polygons' vertices. Agrees with dense sampling to the sampling
    error, and gives 1/3 for a unit cube against itself shifted by half its side
    (tests/test_metrics.py).
    """
    if a.volume <= 0 or b.volume <= 0:
        return 0.0
    if np.linalg.norm(a.center - b.center) > (np.linalg.norm(a.size) + np.linalg.norm(b.size)) / 2.0:
        return 0.0
    if a.contains(b.corners()).all():
        return b.volume
    if b.contains(a.corners()).all():
        return a.volume
    polys = _faces_inside(a, b) + _faces_inside(b, a)
    if not polys:
        return 0.0
    pts = np.concatenate(polys)
    if len(pts) < 4:
        return 0.0
    scale = float(max(a.size.max(), b.size.max()))
    origin = pts.mean(axis=0)
    try:
        return float(ConvexHull((pts - origin) / scale).volume) * scale**3
    except QhullError:  # flat or degenerate: zero volume
        return 0.0


def box_iou(a: Box3D, b: Box3D) -> float:
    """Exact 3D IoU of two oriented boxes (0..1)."""
    inter = box_intersection_volume(a, b)
    union = a.volume + b.volume - inter
    return float(min(max(inter / union, 0.0), 1.0)) if union > 0 else 0.0


def box_iou_2d(a: Sequence[float], b: Sequence[float]) -> float:
    """IoU of two 2D boxes ``[x_min, y_min, x_max, y_max]`` (max exclusive, pixels)."""
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    inter = max(w, 0.0) * max(h, 0.0)
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return float(inter / union) if union > 0 else 0.0


# ---------------------------------------------------------------------------------- matching, AP
def greedy_match(scores: Sequence[float], overlaps: np.ndarray, threshold: float,
                 gt_ignore: Sequence[bool] | None = None) -> np.ndarray:
    """Match the predictions of one image and class to its ground truths.

    ``overlaps`` (P, G): IoU of prediction p with ground truth g. In order of decreasing score
    (ties: the listed order), each prediction takes the unmatched ground truth of highest overlap
    if that overlap is ``>= threshold``. Ground truths flagged in ``gt_ignore`` are matched last
    (only when no counted one qualifies). Returns (P,) the matched ground-truth index, -1 for none.
    """
    overlaps = np.asarray(overlaps, float)
    if overlaps.ndim != 2:
        overlaps = overlaps.reshape(len(scores), -1 if overlaps.size else 0)
    n_pred, n_gt = overlaps.shape
    ignore = np.zeros(n_gt, bool) if gt_ignore is None else np.asarray(gt_ignore, bool)
    match = np.full(n_pred, -1, int)
    taken = np.zeros(n_gt, bool)
    for p in np.argsort(-np.asarray(scores, float), kind="stable"):
        best, best_key = -1, None
        for g in range(n_gt):
            if taken[g] or overlaps[p, g] < threshold:
                continue
            key = (not ignore[g], overlaps[p, g])  # counted before ignored, then highest overlap
            if best_key is None or key > best_key:
                best, best_key = g, key
        if best >= 0:
            match[p] = best
            taken[best] = True
    return match


def average_precision(scores: Sequence[float], tp: Sequence[bool], n_gt: int) -> float:
    """VOC all-point interpolated AP (0..1) of detections pooled over images.

    Detections are ranked by decreasing score (ties: the given order); precision and recall after
    each; AP = sum over recall steps of (step) x (the highest precision at this or any higher
    recall). NaN when there is no ground truth; 0 when there are no detections.
    """
    if n_gt <= 0:
        return float("nan")
    scores = np.asarray(scores, float)
    if scores.size == 0:
        return 0.0
    order = np.argsort(-scores, kind="stable")
    hits = np.asarray(tp, bool)[order]
    ctp = np.cumsum(hits)
    cfp = np.cumsum(~hits)
    recall = ctp / float(n_gt)
    precision = ctp / np.maximum(ctp + cfp, 1)
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[0.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    steps = np.flatnonzero(mrec[1:] != mrec[:-1])
    return float(np.sum((mrec[steps + 1] - mrec[steps]) * mpre[steps + 1]))
