"""Joint proposals from geometry: hinge lines, knuckle (pin) axes and slide axes.

All functions work on part meshes in the canonical frame at rest and return lines
``(origin, unit axis)`` in that frame.

- :func:`contact_points`: samples of the child's surface closer than ``delta`` to the parent.
- :func:`fit_line`: a line through points (PCA) with its spread; RANSAC variant
  :func:`ransac_lines` for several straight runs (the four edges of a lid's rim).
- :func:`hinge_from_contact`: the hinge line as the straight run of the contact region between
  child and parent (near a guess when one is given): a lid touches its body along the rim, the
  hinge is the rim edge the lid turns about.
- :func:`knuckle_axis`: the axis of a cylindrical patch of the child around a guessed axis (a hinge
  barrel or knuckle turns about its own axis), when the patch is convincingly cylindrical.
- :func:`slide_candidates` / :func:`propose_slide`: slide directions along the child's box axes and
  dominant face normals, preferring those parallel to the faces the child touches the parent with
  (a drawer slides along its side walls); the sign makes positive states move the child out,
  away from the parent's centre.
"""

from __future__ import annotations

import logging

import numpy as np
import trimesh

log = logging.getLogger(__name__)


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def contact_points(child_pts: np.ndarray, d_parent: np.ndarray, diag: float, delta: float = 0.005,
                   min_points: int = 20) -> np.ndarray:
    """Child samples within ``delta * diag`` of the parent (widened to the ``min_points`` nearest
    when the parts do not quite touch)."""
    mask = d_parent < delta * diag
    if mask.sum() < min_points and len(d_parent) >= min_points:
        mask = d_parent <= np.partition(d_parent, min_points - 1)[min_points - 1]
    return child_pts[mask]


def fit_line(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """PCA line through points: (centroid, unit direction, spread ratio sigma2 / sigma1)."""
    c = points.mean(axis=0)
    _, s, vt = np.linalg.svd(points - c, full_matrices=False)
    ratio = float(s[1] / s[0]) if s[0] > 0 else 1.0
    return c, vt[0], ratio


def ransac_lines(points: np.ndarray, tol: float, n_lines: int = 4, iters: int = 300, min_inliers: int = 15,
                 seed: int = 0) -> list[tuple[np.ndarray, np.ndarray, int]]:
    """Up to ``n_lines`` straight runs in ``points`` (RANSAC, inlier distance ``tol``), each refit
    by PCA on its inliers and removed before the next: [(point, direction, inlier count)]."""
    rng = np.random.default_rng(seed)
    pts = points.copy()
    out = []
    for _ in range(n_lines):
        if len(pts) < min_inliers:
            break
        best, best_n = None, 0
        for _ in range(iters):
            i, j = rng.choice(len(pts), 2, replace=False)
            d = pts[j] - pts[i]
            n = np.linalg.norm(d)
            if n < tol:
                continue
            d /= n
            dist = np.linalg.norm(np.cross(pts - pts[i], d), axis=1)
            inl = dist < tol
            if inl.sum() > best_n:
                best, best_n = inl, int(inl.sum())
        if best is None or best_n < min_inliers:
            break
        c, u, _ = fit_line(pts[best])
        out.append((c, u, best_n))
        pts = pts[~best]
    return out


def hinge_from_contact(child_pts: np.ndarray, d_parent: np.ndarray, diag: float, guess=None,
                       radius: float = 0.08, delta: float = 0.005) -> tuple[np.ndarray, np.ndarray, dict] | None:
    """Hinge line from the contact region (see the module docstring).

    With ``guess`` (origin, axis): a PCA line through the contact points within ``radius * diag``
    of the guessed line, direction signed like the guess. Without: the longest straight run of
    the contact region (RANSAC). Returns (origin, axis, info) or None when there is no contact.
    """
    cp = contact_points(child_pts, d_parent, diag, delta)
    if len(cp) < 3:
        return None
    if guess is not None:
        go, ga = np.asarray(guess[0], float), unit(guess[1])
        r = np.linalg.norm(np.cross(cp - go, ga), axis=1)
        near = cp[r < radius * diag]
        if len(near) < 40:
            return None
        c, u, ratio = fit_line(near)
        if u @ ga < 0:
            u = -u
        if np.degrees(np.arccos(min(1.0, abs(u @ ga)))) > 15.0 or ratio > 0.25:
            return None  # the contact near the guess is no straight run
        return c, u, {"points": len(near), "spread": ratio}
    lines = ransac_lines(cp, tol=0.01 * diag)
    if not lines:
        return None
    c, u, n = max(lines, key=lambda x: x[2])
    return c, u, {"points": n, "candidates": lines}


def knuckle_axis(child_pts: np.ndarray, diag: float, guess, radius: float = 0.06, inlier_tol: float = 0.001,
                 min_arc_deg: float = 350.0, min_inliers: int = 60, min_span: float = 0.3, iters: int = 2000,
                 seed: int = 0) -> tuple[np.ndarray, np.ndarray, dict] | None:
    """The pin of a knuckle: the axis of a cylindrical patch of the child around a hinge line, or None.

    The child samples within ``radius * diag`` of the line are projected on the plane normal to
    the axis; a circle is fitted there (RANSAC on three-point circles, then least squares on the
    inliers, closer than ``inlier_tol * diag``). Accepted when at least ``min_inliers`` samples
    lie on it, covering ``min_arc_deg`` of the circle (a barrel, not a flat face or an edge) and
    ``min_span`` of the child's extent along the axis (a barrel, not a screw hole), with a radius
    between 0.2 % of the diagonal and half the search radius. The axis direction is the line's.
    """
    go, ga = np.asarray(guess[0], float), unit(guess[1])
    e1 = unit(np.cross(ga, [1.0, 0, 0] if abs(ga[0]) < 0.9 else [0, 1.0, 0]))
    e2 = np.cross(ga, e1)
    rel = child_pts - go
    t_all = rel @ ga
    xy_all = np.stack([rel @ e1, rel @ e2], axis=1)
    near = np.linalg.norm(xy_all, axis=1) < radius * diag
    if near.sum() < min_inliers:
        return None
    xy, t = xy_all[near], t_all[near]
    rng = np.random.default_rng(seed)
    tol = inlier_tol * diag
    best_n, best = 0, None
    for _ in range(iters):
        p = xy[rng.choice(len(xy), 3, replace=False)]
        c, r = _circle3(p)
        if c is None or not (0.002 * diag < r < radius * diag / 2):
            continue
        inl = np.abs(np.linalg.norm(xy - c, axis=1) - r) < tol
        n = int(inl.sum())
        if n < min_inliers:
            continue
        v = xy[inl] - c
        bins = np.unique(((np.degrees(np.arctan2(v[:, 1], v[:, 0])) + 180.0) // 10).astype(int)).size
        score = n * bins  # many samples all around the circle: a barrel
        if score > best_n:
            best_n, best = score, (c, r)
    if best is None:
        return None
    c, r = best
    for _ in range(3):  # least squares on the inliers (algebraic circle fit)
        inl = np.abs(np.linalg.norm(xy - c, axis=1) - r) < tol
        A = np.column_stack([2 * xy[inl], np.ones(inl.sum())])
        b = (xy[inl] ** 2).sum(axis=1)
        sol, *_ = np.linalg.lstsq(A, b, rcond=None)
        c = sol[:2]
        r = float(np.sqrt(max(sol[2] + c @ c, 1e-18)))
    inl = np.abs(np.linalg.norm(xy - c, axis=1) - r) < tol
    v = xy[inl] - c
    ang = np.degrees(np.arctan2(v[:, 1], v[:, 0]))
    hist, _ = np.histogram(ang, bins=36, range=(-180, 180))
    arc = 10.0 * int((hist >= 2).sum())
    span = float(np.ptp(t[inl]) / max(np.ptp(t_all), 1e-12)) if inl.any() else 0.0
    info = {"radius": r / diag, "arc_deg": arc, "points": int(inl.sum()), "span": span,
            "rms": float(np.sqrt(np.mean((np.linalg.norm(v, axis=1) - r) ** 2))) / diag if inl.any() else 1.0}
    log.debug("knuckle fit: %s", info)
    if inl.sum() < min_inliers or arc < min_arc_deg or span < min_span:
        return None
    return go + e1 * c[0] + e2 * c[1], ga, info


def _circle3(p: np.ndarray):
    """Centre and radius of the circle through three 2D points (None for collinear ones)."""
    (ax, ay), (bx, by), (cx, cy) = p
    d = 2 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    if abs(d) < 1e-18:
        return None, 0.0
    ux = ((ax * ax + ay * ay) * (by - cy) + (bx * bx + by * by) * (cy - ay) + (cx * cx + cy * cy) * (ay - by)) / d
    uy = ((ax * ax + ay * ay) * (cx - bx) + (bx * bx + by * by) * (ax - cx) + (cx * cx + cy * cy) * (bx - ax)) / d
    c = np.array([ux, uy])
    return c, float(np.linalg.norm(p[0] - c))


def dominant_normals(mesh: trimesh.Trimesh, n: int = 6, min_share: float = 0.03) -> list[tuple[np.ndarray, float]]:
    """Face-normal directions (up to sign) carrying the most area: [(unit normal, area share)]."""
    normals = mesh.face_normals
    areas = mesh.area_faces
    ok = np.isfinite(normals).all(axis=1) & (areas > 0)
    normals, areas = normals[ok], areas[ok]
    if len(normals) == 0:
        return []
    # fold to one hemisphere and cluster greedily (5 deg)
    flip = (normals @ np.array([0.577, 0.577, 0.577])) < 0
    normals = np.where(flip[:, None], -normals, normals)
    out = []
    remaining = np.ones(len(normals), dtype=bool)
    total = areas.sum()
    cos_tol = np.cos(np.radians(5.0))
    for _ in range(n):
        if not remaining.any():
            break
        idx = np.where(remaining)[0]
        # the normal with the most area within 5 deg
        sample = idx[np.argsort(-areas[idx])[:200]]
        scores = [(areas[idx][(normals[idx] @ normals[s]) > cos_tol].sum(), s) for s in sample]
        score, s = max(scores)
        members = idx[(normals[idx] @ normals[s]) > cos_tol]
        w = areas[members]
        nrm = unit((normals[members] * w[:, None]).sum(axis=0))
        if score / total < min_share:
            break
        out.append((nrm, float(score / total)))
        remaining[members] = False
    return out


def shared_directions(a: list[np.ndarray], b: list[np.ndarray], tol_deg: float = 2.0) -> list[np.ndarray]:
    """Directions of ``a`` that ``b`` also has (within ``tol_deg``, up to sign)."""
    c = np.cos(np.radians(tol_deg))
    return [u for u in a if any(abs(float(u @ v)) > c for v in b)]


def axis_candidates(*meshes: trimesh.Trimesh) -> list[np.ndarray]:
    """Directions a joint axis is likely parallel to: the oriented-box axes and dominant face
    normals of each mesh, and the edge directions between a mesh's dominant faces (cross
    products); duplicates within 3 deg merged. Hinges run along a part's edges, slides along
    its faces, so a guess within a few degrees of one of these snaps to it."""
    cands: list[np.ndarray] = []
    for m in meshes:
        if m is None or len(m.faces) == 0:
            continue
        cands.extend(slide_candidates(m))
        normals = [n for n, _ in dominant_normals(m, n=4)]
        for i in range(len(normals)):
            for k in range(i + 1, len(normals)):
                c = np.cross(normals[i], normals[k])
                if np.linalg.norm(c) > 0.3:
                    cands.append(unit(c))
    out: list[np.ndarray] = []
    for c in cands:
        c = unit(c)
        if all(abs(c @ o) < np.cos(np.radians(3.0)) for o in out):
            out.append(c)
    return out


def snap_direction(direction, candidates: list[np.ndarray], max_angle_deg: float = 12.0,
                   preferred: list[np.ndarray] | None = None) -> tuple[np.ndarray, float, bool]:
    """(the candidate nearest ``direction``, signed like it; the angle moved in degrees; whether it
    snapped). No snap when no candidate is within ``max_angle_deg``. ``preferred`` candidates
    (e.g. the frame's axes, directions both parts share) win when one is within the angle."""
    d = unit(direction)
    if preferred:
        got, ang, ok = snap_direction(d, preferred, max_angle_deg)
        if ok:
            return got, ang, True
    best, best_ang = d, 180.0
    for c in candidates:
        ang = float(np.degrees(np.arccos(min(1.0, abs(float(c @ d))))))
        if ang < best_ang:
            best, best_ang = (c if c @ d > 0 else -c), ang
    if best_ang > max_angle_deg:
        return d, 0.0, False
    return unit(best), best_ang, True


def slide_candidates(child: trimesh.Trimesh) -> list[np.ndarray]:
    """Candidate slide directions (up to sign): the child's oriented-box axes and its dominant
    face normals (duplicates within 3 deg merged)."""
    cands = []
    try:
        T, _ = trimesh.bounds.oriented_bounds(child)
        R = np.linalg.inv(T)[:3, :3]
        cands.extend(R[:, i] for i in range(3))
    except Exception as err:  # degenerate (flat) parts
        log.debug("oriented bounds failed: %s", err)
    cands.extend(nrm for nrm, _ in dominant_normals(child))
    out: list[np.ndarray] = []
    for c in cands:
        c = unit(c)
        if all(abs(c @ o) < np.cos(np.radians(3.0)) for o in out):
            out.append(c)
    return out


def propose_slide(child: trimesh.Trimesh, parent: trimesh.Trimesh, child_pts: np.ndarray, d_parent: np.ndarray,
                  diag: float, guess_axis=None, max_angle_deg: float = 25.0) -> tuple[np.ndarray, dict]:
    """A slide axis for a prismatic child (see the module docstring); signed so that positive states
    move the child away from the parent's box centre (or like ``guess_axis``)."""
    cands = slide_candidates(child)
    if guess_axis is not None:
        g = unit(guess_axis)
        near = [c for c in cands if np.degrees(np.arccos(min(1.0, abs(c @ g)))) <= max_angle_deg]
        if not near:
            return g, {"reason": "no box axis or face normal of the child near the guess; kept the guess"}
        best = min(near, key=lambda c: np.arccos(min(1.0, abs(c @ g))))
        return (best if best @ g > 0 else -best), {"candidates": len(cands)}
    # no guess: parallel to the contact faces' planes -> perpendicular to the contact normals
    cp_mask = d_parent < 0.005 * diag
    score = []
    contact_normals = []
    if cp_mask.sum() >= 10:
        # normals of the child at the contact samples
        _, _, tri = trimesh.proximity.closest_point(child, child_pts[cp_mask])
        contact_normals = child.face_normals[tri]
    for c in cands:
        if len(contact_normals):
            par = float(np.mean(np.abs(contact_normals @ c)))  # 0: c lies in the contact faces
        else:
            par = 0.5
        score.append(par)
    best = cands[int(np.argmin(score))] if cands else np.array([1.0, 0, 0])
    away = child.bounds.mean(axis=0) - parent.bounds.mean(axis=0)
    if best @ away < 0:
        best = -best
    return best, {"candidates": len(cands), "contact_parallelism": min(score) if score else None}
