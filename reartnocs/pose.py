"""Part poses from NOCS -> camera correspondences, and their kinematically constrained refinement.

A part pose is a similarity ``p_cam = s R p' + t`` from the part's NPCS (unitless) to the OpenCV
camera frame (metres): ``R`` (3, 3) rotation, ``t`` (3,) metres, ``s`` metres per NOCS unit (the
labels' ``nocs_pose``). Per part, :func:`ransac_similarity` fits it to the points' (predicted)
NOCS coordinates and their back-projected camera points with RANSAC over minimal 4-point
Umeyama fits, then refits on the inliers.

:func:`refine_kinematic` then follows A-NCSH's pose optimisation with kinematic constraints
(Li et al., CVPR 2020) by nonlinear least squares (``scipy.optimize.least_squares``) over every
part's pose at once: the data term is each part's inlier residuals ``s R p' + t - p`` divided by
the part's size ``s`` and by ``sqrt(n)`` (every part weighs the same whatever its point count);
the constraints, for a joint between a parent and a child part with unit axis ``u`` given in the
NPCS (every part's NPCS has the orientation of the model frame at rest, so ``u`` is the same in
both):

- revolute: both parts agree on the joint axis in the camera, ``R_parent u = R_child u``;
- prismatic: the parts share a rotation, ``R_parent = R_child``;
- an object resting on the desk (:class:`Rest`): its root part's resting NPCS axis points up,
  ``R_root a = up``, the desk's normal.

Each constraint residual is multiplied by ``weight`` (unitless, like the data term).
:func:`refine_checked` drops the constraints that contradict the data (a wrong predicted tree or
axis), and :func:`estimate_parts` runs the whole chain on one instance's per-point predictions,
guessing the kinematic tree (:func:`guess_parents`) when it is not given.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from reart_data.metrics import rotation_error_deg, vector_angle_deg

from .data import mirror_axes, mirror_nocs, mirror_vectors

log = logging.getLogger(__name__)


@dataclass
class Similarity:
    """``p_cam = s R p' + t``: ``R`` (3, 3), ``t`` (3,) metres, ``s`` metres per NOCS unit."""

    R: np.ndarray
    t: np.ndarray
    s: float

    def apply(self, p: np.ndarray) -> np.ndarray:
        """(N, 3) NOCS points -> camera points (metres)."""
        return self.s * np.asarray(p, float) @ self.R.T + self.t

    def matrix(self) -> np.ndarray:
        """4x4 similarity matrix."""
        T = np.eye(4)
        T[:3, :3] = self.s * self.R
        T[:3, 3] = self.t
        return T

    def center(self) -> np.ndarray:
        """Camera position (metres) of the NOCS centre ``(0.5, 0.5, 0.5)``."""
        return self.apply(np.full((1, 3), 0.5))[0]

    def as_dict(self) -> dict:
        return {"R": self.R.tolist(), "t": self.t.tolist(), "s": float(self.s)}


def umeyama(src: np.ndarray, dst: np.ndarray, with_scale: bool = True) -> Similarity:
    """Least-squares similarity ``dst ~ s R src + t`` (Umeyama 1991) for (N, 3) point pairs, N >= 3."""
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    cov = b.T @ a / len(src)
    U, D, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1
    R = U @ S @ Vt
    var = (a**2).sum() / len(src)
    s = float(np.trace(np.diag(D) @ S) / var) if with_scale and var > 0 else 1.0
    return Similarity(R, mu_d - s * R @ mu_s, s)


def residuals(pose: Similarity, nocs: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(N,) distances (metres) between ``pose`` applied to NOCS points and camera points."""
    return np.linalg.norm(pose.apply(nocs) - pts, axis=1)


def ransac_similarity(nocs: np.ndarray, pts: np.ndarray, threshold_m: float | None = None,
                      iterations: int = 128, rng: np.random.Generator | int | None = 0,
                      threshold_frac: float = 0.05) -> tuple[Similarity, np.ndarray]:
    """Robust similarity from (N, 3) NOCS points to (N, 3) camera points (metres), N >= 4.

    An inlier is within ``threshold_m`` metres (default: ``threshold_frac`` times the camera
    points' extent, at least 2 mm). Returns the pose refitted on the best hypothesis' inliers
    (twice) and the inlier mask.
    """
    nocs, pts = np.asarray(nocs, float), np.asarray(pts, float)
    n = len(nocs)
    if n < 4:
        raise ValueError(f"need at least 4 correspondences, got {n}")
    if threshold_m is None:
        ext = float(np.linalg.norm(pts.max(0) - pts.min(0)))
        threshold_m = max(threshold_frac * ext, 0.002)
    rng = np.random.default_rng(rng)
    best, best_count = None, -1
    for _ in range(iterations):
        idx = rng.choice(n, 4, replace=False)
        if np.linalg.matrix_rank(nocs[idx] - nocs[idx].mean(0), tol=1e-6) < 2:
            continue
        cand = umeyama(nocs[idx], pts[idx])
        if not np.isfinite(cand.s) or cand.s <= 0:
            continue
        inl = residuals(cand, nocs, pts) < threshold_m
        count = int(inl.sum())
        if count > best_count:
            best, best_count = inl, count
            if count == n:
                break
    if best is None or best_count < 4:
        best = np.ones(n, bool)
    pose = umeyama(nocs[best], pts[best])
    for _ in range(2):
        inl = residuals(pose, nocs, pts) < threshold_m
        if inl.sum() < 4:
            break
        pose = umeyama(nocs[inl], pts[inl])
        best = inl
    return pose, best


@dataclass(eq=False)
class JointConstraint:
    """A joint between two parts (keys of the parts dict): ``kind`` revolute | prismatic, ``axis``
    (3,) the joint direction in NPCS (unit)."""

    parent: int
    child: int
    kind: str
    axis: np.ndarray


@dataclass(eq=False)
class Rest:
    """The object rests on the desk: part ``part``'s NPCS direction ``axis`` (3,) (unit) points
    along ``up`` (3,), the desk's unit normal towards the camera, camera frame."""

    part: int
    axis: np.ndarray
    up: np.ndarray
    edge: np.ndarray | None = None   # (3,) the seen vertical faces' horizontal direction (camera frame)
    edge_tol_deg: float = 0.0        # how far the root's faces may turn from ``edge`` (mod 90 deg)


UPRIGHT_DEG = 5.0   # a root within this of its resting axis stands upright (the finest threshold scored)


def turned_to_edges(poses: dict[int, Similarity], rest: Rest) -> dict[int, Similarity]:
    """The instance turned about the desk normal so that the root's side faces line up with the
    vertical faces seen in the depth (``rest.edge``, modulo 90 deg), when the root stands upright
    (within :data:`UPRIGHT_DEG` of ``rest.axis``) and its side faces are more than
    ``rest.edge_tol_deg`` off; else ``poses`` unchanged.

    The root's side direction is its NPCS axis most nearly perpendicular to ``rest.axis``. Every
    part turns alike, each about its own NPCS centre: the rotations between parts are kept and
    each part's centre stays where its points put it. The turn ignores the NOCS (they disagree with
    it), which is why it is used only beyond the edge direction's own spread in the labels
    (:func:`reartnocs.train.edge_tolerances`)."""
    root = poses.get(rest.part)
    if root is None or rest.edge is None or np.linalg.norm(rest.edge) < 0.5:
        return poses
    up = rest.up / np.linalg.norm(rest.up)
    if vector_angle_deg(root.R @ rest.axis, up) > UPRIGHT_DEG:
        return poses
    side = root.R @ np.eye(3)[int(np.argmin(np.abs(rest.axis)))]
    phi = float(np.arctan2(up @ np.cross(rest.edge, side), rest.edge @ side))
    phi = (phi + np.pi / 4) % (np.pi / 2) - np.pi / 4    # nearest of the four face directions
    if abs(np.degrees(phi)) <= rest.edge_tol_deg:
        return poses
    D = Rotation.from_rotvec(-phi * up).as_matrix()
    return {k: Similarity(D @ q.R, D @ (q.t - q.center()) + q.center(), q.s) for k, q in poses.items()}


def turned_upright(pose: Similarity, fit_nocs: np.ndarray, fit_pts: np.ndarray, rest: Rest) -> Similarity:
    """``pose`` turned by the smallest rotation that takes ``R rest.axis`` onto ``rest.up``, its
    translation set again so that the fitted points' centroids still match."""
    A = Rotation.align_vectors(rest.up[None], (pose.R @ rest.axis)[None])[0].as_matrix()
    R = A @ pose.R
    return Similarity(R, fit_pts.mean(0) - pose.s * R @ fit_nocs.mean(0), pose.s)


@dataclass(eq=False)
class PartFit:
    """One part's correspondences (inliers only) and starting pose."""

    nocs: np.ndarray            # (n, 3)
    pts: np.ndarray             # (n, 3) metres
    pose: Similarity


def constraint_violation(poses: dict[int, Similarity], joints: Sequence[JointConstraint]) -> list[float]:
    """Per joint: the angle (degrees) between the axis as the parent and as the child turn it
    (revolute) or the relative rotation angle (prismatic)."""
    out = []
    for j in joints:
        Rp, Rc = poses[j.parent].R, poses[j.child].R
        if j.kind == "revolute":
            out.append(vector_angle_deg(Rp @ j.axis, Rc @ j.axis))
        else:
            out.append(rotation_error_deg(Rp, Rc))
    return out


def refine_kinematic(parts: dict[int, PartFit], joints: Sequence[JointConstraint], weight: float = 10.0,
                     max_nfev: int = 200, rest: Rest | None = None) -> dict[int, Similarity]:
    """All part poses refined together under the joints' constraints (see the module doc), and
    with ``rest`` the resting constraint ``R_part axis = up`` (same ``weight``; that part starts
    turned upright, :func:`turned_upright`).

    Parts without joints are refined alone (a plain least-squares fit). Returns new poses; the
    inputs are not changed.
    """
    keys = list(parts)
    slot = {k: i for i, k in enumerate(keys)}
    joints = [j for j in joints
              if j.parent in slot and j.child in slot and j.kind in ("revolute", "prismatic")]
    start = {k: parts[k].pose for k in keys}
    if rest is not None and rest.part in slot:   # the resting part starts upright
        f = parts[rest.part]
        start[rest.part] = turned_upright(f.pose, f.nocs, f.pts, rest)
    R0 = [start[k].R for k in keys]
    s0 = np.array([start[k].s for k in keys])
    x0 = np.concatenate([np.r_[np.zeros(3), start[k].t, 0.0] for k in keys])
    norm = [1.0 / (max(s0[i], 1e-9) * np.sqrt(max(len(parts[k].nocs), 1))) for i, k in enumerate(keys)]

    def unpack(x: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
        out = []
        for i in range(len(keys)):
            v = x[7 * i: 7 * i + 7]
            out.append((Rotation.from_rotvec(v[:3]).as_matrix() @ R0[i], v[3:6], s0[i] * np.exp(v[6])))
        return out

    def fun(x: np.ndarray) -> np.ndarray:
        poses = unpack(x)
        res = []
        for i, k in enumerate(keys):
            R, t, s = poses[i]
            res.append(((s * parts[k].nocs @ R.T + t - parts[k].pts) * norm[i]).ravel())
        for j in joints:
            Rp, Rc = poses[slot[j.parent]][0], poses[slot[j.child]][0]
            if j.kind == "revolute":
                res.append(weight * (Rp @ j.axis - Rc @ j.axis))
            else:
                res.append(weight * (Rp - Rc).ravel())
        if rest is not None and rest.part in slot:
            res.append(weight * (poses[slot[rest.part]][0] @ rest.axis - rest.up))
        return np.concatenate(res)

    sol = least_squares(fun, x0, method="lm", max_nfev=max_nfev, x_scale="jac")
    return {k: Similarity(R, t.copy(), float(s)) for k, (R, t, s) in zip(keys, unpack(sol.x), strict=True)}


def rms_residual(fit: PartFit, pose: Similarity) -> float:
    """Root-mean-square distance (metres) of a part's correspondences under ``pose``."""
    return float(np.sqrt(np.mean(np.sum((pose.apply(fit.nocs) - fit.pts) ** 2, axis=1))))


def refine_checked(parts: dict[int, PartFit], joints: Sequence[JointConstraint], weight: float = 10.0,
                   tolerance_m: float = 0.002, rest: Rest | None = None) -> dict[int, Similarity]:
    """:func:`refine_kinematic`, dropping the joints whose child's (or parent's) fit got worse than
    its unconstrained fit by more than twice plus ``tolerance_m`` (RMS, metres): a wrong
    predicted structure or axis must not drag a well-observed part away from its data. The
    resting constraint ``rest`` is dropped first when its part gets worse (an object lying on its
    side)."""
    joints = list(joints)
    free = refine_kinematic(parts, [], weight=weight)
    base = {k: rms_residual(parts[k], free[k]) for k in parts}
    for _ in range(len(joints) + 2):
        poses = refine_kinematic(parts, joints, weight=weight, rest=rest) if joints or rest else free
        bad = {k for k in parts if rms_residual(parts[k], poses[k]) > 2 * base[k] + tolerance_m}
        if rest is not None and rest.part in bad:   # the resting constraint goes first
            log.debug("dropping the resting constraint of part %d: it contradicts the data", rest.part)
            rest = None
            continue
        drop = [j for j in joints if j.child in bad or j.parent in bad]
        if not drop:
            return poses
        log.debug("dropping %d joint constraint(s) that contradict the data", len(drop))
        joints = [j for j in joints if j not in drop]
    return free


# ---------------------------------------------------------------------------- error helpers


def pose_errors(pred: Similarity, gt: Similarity) -> tuple[float, float, float]:
    """(rotation error degrees, NOCS-centre translation error metres, relative scale error)."""
    return (rotation_error_deg(pred.R, gt.R), float(np.linalg.norm(pred.center() - gt.center())),
            abs(pred.s / gt.s - 1.0))


# --------------------------------------------------------------------- network outputs -> poses


@dataclass
class PartEstimate:
    """One recovered part: pose, inlier count, joint type (index in data.JOINT_CLASSES), joint
    axis (camera frame, unit) and a point on a revolute axis (camera, metres), parent part."""

    pose: Similarity
    points: int
    inliers: int
    jtype: int = 0
    axis_cam: np.ndarray | None = None
    origin_cam: np.ndarray | None = None
    parent: int = 0
    score: float = 0.0
    pivot_nocs: np.ndarray | None = None   # voted point on a revolute axis, the part's NPCS


def _ransac_parts(xyz: np.ndarray, seg: np.ndarray, nocs: np.ndarray, min_points: int,
                  rng: np.random.Generator, threshold_frac: float) -> dict[int, tuple[Similarity, np.ndarray]]:
    """Per part label k > 0 with enough points: :func:`ransac_similarity` of its NOCS to its points."""
    out = {}
    for k in np.unique(seg):
        k = int(k)
        m = seg == k
        if k == 0 or m.sum() < max(min_points, 4):
            continue
        try:
            out[k] = ransac_similarity(nocs[m], xyz[m], rng=rng, threshold_frac=threshold_frac)
        except ValueError:
            continue
    return out


def _msac_cost(xyz: np.ndarray, seg: np.ndarray, nocs: np.ndarray,
               fits: dict[int, tuple[Similarity, np.ndarray]], threshold_frac: float) -> float:
    """Truncated squared residual (MSAC) of the per-part fits over every part point, in units of
    each part's inlier threshold squared (a point outside costs 1). Unlike the inlier count it
    still tells the two handednesses apart where both fit everything (a nearly flat visible part)."""
    cost = 0.0
    for k, (pose, _) in fits.items():
        m = seg == k
        ext = float(np.linalg.norm(xyz[m].max(0) - xyz[m].min(0)))
        thr = max(threshold_frac * ext, 0.002)
        cost += float(np.minimum((residuals(pose, nocs[m], xyz[m]) / thr) ** 2, 1.0).sum())
    return cost


def estimate_parts(xyz: np.ndarray, seg: np.ndarray, nocs: np.ndarray, jtype_prob: np.ndarray | None = None,
                   axis: np.ndarray | None = None, loc: np.ndarray | None = None,
                   parents: dict[int, int] | None = None, min_points: int = 16, refine: bool = True,
                   weight: float = 10.0, rng: np.random.Generator | int | None = 0,
                   threshold_frac: float = 0.05, mirror: bool = False, up: np.ndarray | None = None,
                   rest_axis: np.ndarray | None = None, edge: np.ndarray | None = None,
                   edge_tol_deg: float | None = None) -> dict[int, PartEstimate]:
    """Part poses and joints of one instance from per-point predictions (or labels).

    ``xyz`` (M, 3) camera points (metres); ``seg`` (M,) part labels (0 background); ``nocs`` (M, 3)
    the NOCS of each point in its own part's channel; optional ``jtype_prob`` (M, 3) joint type
    probabilities, ``axis`` (M, 3) and ``loc`` (M, 3) each point's joint axis and displacement to
    the axis line, in its part's channel and NPCS (see :mod:`reartnocs.data`). Per part:
    RANSAC + Umeyama, the joint type by the mean probability, the axis as the mean of the part's
    per-point axes (the paper's equation), the location by voting (mean of ``nocs + loc``).
    ``parents`` (child -> parent part) gives the kinematic tree; without it the tree is guessed
    (:func:`guess_parents`). Then :func:`refine_checked` (when ``refine``). A part's ``score`` is
    its RANSAC inlier share. ``mirror``: the NOCS may be the instance's mirror image (a network
    trained with the handedness-free loss, :mod:`reartnocs.loss`): the instance is fitted as given
    and mirrored (:func:`reartnocs.data.mirror_nocs`; axes and votes with it) and the variant with
    the lower truncated residual (:func:`_msac_cost`) over all its parts is kept (a proper rotation
    fits only the true handedness; a flat part fits both, but the true one more closely).
    ``up`` (3,) the desk's unit normal towards the camera (camera frame) and ``rest_axis`` (3,) the
    root part's NPCS direction that points up when the object rests on the desk
    (:func:`reartnocs.train.rest_axes`): the refinement turns the root upright and keeps it so
    (:class:`Rest`), unless that contradicts its points (:func:`refine_checked`; nothing is turned
    without ``refine``). The root is the part with the most points among the tree's roots
    predicted fixed (all roots when none is). ``edge`` (3,) the horizontal direction of the
    vertical faces seen in the crop (camera frame, modulo 90 deg; :func:`reartnocs.data.edge_yaw`)
    and ``edge_tol_deg`` the category's tolerance (:func:`reartnocs.train.edge_tolerances`): an
    upright root whose side faces turn farther than that from it is turned onto it with its
    parts (:func:`turned_to_edges`).
    """
    rng = np.random.default_rng(rng)
    ransac = _ransac_parts(xyz, seg, nocs, min_points, rng, threshold_frac)
    mirrored = False
    if mirror:
        flipped = _ransac_parts(xyz, seg, mirror_nocs(nocs), min_points, rng, threshold_frac)
        if (_msac_cost(xyz, seg, mirror_nocs(nocs), flipped, threshold_frac)
                < _msac_cost(xyz, seg, nocs, ransac, threshold_frac)):
            ransac, nocs, mirrored = flipped, mirror_nocs(nocs), True
            loc = None if loc is None else mirror_vectors(loc)
    fits: dict[int, PartFit] = {}
    est: dict[int, PartEstimate] = {}
    u_nocs: dict[int, np.ndarray] = {}
    for k, (pose, inl) in ransac.items():
        m = seg == k
        fits[k] = PartFit(nocs[m][inl], xyz[m][inl], pose)
        e = PartEstimate(pose, int(m.sum()), int(inl.sum()), score=float(inl.mean()))
        if jtype_prob is not None:
            e.jtype = int(np.argmax(jtype_prob[m].mean(0)))
        if axis is not None and e.jtype > 0:
            u = axis[m].mean(0)
            if mirrored:
                u = mirror_axes(u, e.jtype)
            if np.linalg.norm(u) > 1e-6:
                u_nocs[k] = u / np.linalg.norm(u)
        if loc is not None and e.jtype == 2 and k in u_nocs:
            e.pivot_nocs = (nocs[m] + loc[m]).mean(0)
        est[k] = e
    if not est:
        return est
    if parents is None:
        parents = guess_parents(est, u_nocs, fits)
    joints = []
    for k, e in est.items():
        p = parents.get(k, 0)
        e.parent = p if p in est else 0
        if k in u_nocs and e.parent:
            kind = "revolute" if e.jtype == 2 else "prismatic"
            joints.append(JointConstraint(e.parent, k, kind, u_nocs[k]))
    rest = None
    roots = [k for k, e in est.items() if e.parent == 0]
    if up is not None and rest_axis is not None and np.linalg.norm(up) > 0.5 and roots:
        root = max([k for k in roots if est[k].jtype == 0] or roots, key=lambda k: est[k].points)
        a = np.asarray(rest_axis, float)
        use_edge = edge is not None and edge_tol_deg is not None
        rest = Rest(root, mirror_vectors(a) if mirrored else a, np.asarray(up, float),
                    np.asarray(edge, float) if use_edge else None, float(edge_tol_deg) if use_edge else 0.0)
    if refine and fits:
        poses = refine_checked(fits, joints, weight=weight, rest=rest)
        if rest is not None:
            poses = turned_to_edges(poses, rest)
        for k, pose in poses.items():
            est[k].pose = pose
    for k, e in est.items():
        if k in u_nocs:
            a = e.pose.R @ u_nocs[k]
            e.axis_cam = a / np.linalg.norm(a)
            if e.pivot_nocs is not None:
                e.origin_cam = e.pose.apply(e.pivot_nocs[None])[0]
    return est


def guess_parents(est: dict[int, PartEstimate], u_nocs: dict[int, np.ndarray], fits: dict[int, PartFit]
                  ) -> dict[int, int]:
    """A kinematic tree from predictions alone (see :func:`estimate_parts`).

    The root is the largest part predicted fixed; a prismatic part hangs on it. For a revolute
    part, the candidates are the parts whose points come near its axis line (the mean distance
    of their nearest tenth of points within ``max(2 d, d + 5 cm)`` of the nearest one's ``d``);
    the root is the parent when it is a candidate whose separately fitted rotation turns the axis
    within 10 degrees (or 2 degrees of the best candidate) of the child's; otherwise the candidate
    that agrees best (the constraint the refinement will impose). Most articulated objects hang
    their moving parts on the base, and for coaxial chains (a stapler) the base gives the same
    axis constraint.
    """
    fixed = [k for k, e in est.items() if e.jtype == 0] or list(est)
    root = max(fixed, key=lambda k: est[k].points)
    parents: dict[int, int] = {}
    for k, e in est.items():
        if k == root or e.jtype == 0 or k not in u_nocs:
            continue
        if e.jtype == 1 or e.pivot_nocs is None:
            parents[k] = root
            continue
        origin = e.pose.apply(e.pivot_nocs[None])[0]
        a = e.pose.R @ u_nocs[k]
        near: dict[int, float] = {}
        for o in est:
            if o == k:
                continue
            d = fits[o].pts - origin
            dist = np.linalg.norm(d - (d @ a)[:, None] * a, axis=1)
            near[o] = float(np.sort(dist)[: max(1, len(dist) // 10)].mean())
        if not near:
            continue
        d = min(near.values())
        cands = [o for o, v in near.items() if v <= max(2 * d, d + 0.05)]
        agree = {o: vector_angle_deg(est[o].pose.R @ u_nocs[k], a) for o in cands}
        best = min(agree, key=agree.get)
        log.debug("part %d: root %d, distance to axis %s, axis agreement %s", k, root,
                  {o: round(v, 4) for o, v in near.items()}, {o: round(v, 2) for o, v in agree.items()})
        parents[k] = root if root in agree and agree[root] <= max(agree[best] + 2.0, 10.0) else best
    return parents
