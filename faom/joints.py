"""Joint proposals from geometry: hinge lines, knuckle (pin) axes and slide axes.

Why one module of ~620 lines: each proposal (hinge from contact, knuckle pin, slide, continuous
axis from a surface of revolution) with the geometric fits it needs; they share the helpers at the
top.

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
- :func:`fit_revolution_line` / :func:`revolution_axis` / :func:`propose_continuous`: the axis of a
  child that is a surface of revolution (a cap, a knob, a wheel): the line every surface normal
  meets, fitted in closed form, then checked (:func:`radial_profile`: the outline seen along the
  axis is a circle, the surface lies all around it); a common axis with a symmetric parent.
- :func:`propose_joint`: the proposal of ``faom joint --propose`` (the CLI and the library share it),
  cached on request in ``MODEL/.cache/propose-KEY.json`` (:func:`propose_key`: the parts' geometry,
  the rest of the joint tree, the request and the code; any edit that changes one of them misses).
- :func:`slide_candidates` / :func:`propose_slide`: slide directions along the child's box axes and
  dominant face normals, preferring those parallel to the faces the child touches the parent with
  (a drawer slides along its side walls); the sign makes positive states move the child out,
  away from the parent's centre.
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
from dataclasses import dataclass
from pathlib import Path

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


#: Figures of meshes by their content (vertices and faces), so that a mesh loaded again (refine after
#: propose, check after refine) is not measured again: {(what, content hash): value}, newest last.
_BY_CONTENT: dict[tuple, object] = {}
_BY_CONTENT_MAX = 32


def _cached(mesh: trimesh.Trimesh, what: str, compute):
    """``compute(mesh)`` kept in the mesh's cache (cleared by trimesh when the mesh changes) and by the
    mesh's content; an exception it raised is raised again."""
    key = f"faom_{what}"
    if key not in mesh._cache:
        h = hashlib.blake2b(digest_size=16)
        for arr in (mesh.vertices, mesh.faces):
            arr = np.ascontiguousarray(arr)
            h.update(str((arr.dtype, arr.shape)).encode())
            h.update(arr.tobytes())
        ck = (what, h.hexdigest())
        if ck not in _BY_CONTENT:
            try:
                val = compute(mesh)
            except Exception as err:  # noqa: BLE001 - kept and raised again to every caller
                val = err
            if len(_BY_CONTENT) >= _BY_CONTENT_MAX:
                _BY_CONTENT.pop(next(iter(_BY_CONTENT)))
            _BY_CONTENT[ck] = val
        mesh._cache[key] = _BY_CONTENT[ck]
    val = mesh._cache[key]
    if isinstance(val, Exception):
        raise val
    return val


def oriented_bounds(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """``trimesh.bounds.oriented_bounds(mesh)`` (T_box_mesh 4x4, extents), computed once per mesh
    content; raises as trimesh does (flat parts)."""
    T, ext = _cached(mesh, "oriented_bounds", trimesh.bounds.oriented_bounds)
    return T.copy(), ext.copy()


def dominant_normals(mesh: trimesh.Trimesh, n: int = 6, min_share: float = 0.03) -> list[tuple[np.ndarray, float]]:
    """Face-normal directions (up to sign) carrying the most area: [(unit normal, area share)];
    computed once per mesh content (refine asks many times). The greedy clustering finds them in
    order, so the first ``n`` of a longer run are the ``n`` asked for."""
    m = max(n, 6)
    got = _cached(mesh, f"dominant_normals_{m}_{min_share!r}", lambda x: _dominant_normals(x, m, min_share))
    return [(nrm.copy(), share) for nrm, share in got[:n]]


def _dominant_normals(mesh: trimesh.Trimesh, n: int, min_share: float) -> list[tuple[np.ndarray, float]]:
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
        nrm_i, area_i = normals[idx], areas[idx]
        sample = idx[np.argsort(-area_i)[:200]]
        scores = [(area_i[(nrm_i @ normals[s]) > cos_tol].sum(), s) for s in sample]
        score, s = max(scores)
        members = idx[(nrm_i @ normals[s]) > cos_tol]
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
        T, _ = oriented_bounds(child)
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


# ------------------------------------------------------------------------------ rotational symmetry
#: A child is taken for a surface of revolution about the fitted axis when its outline seen along
#: the axis is a circle (the outer radius per azimuth sector varies by at most this fraction of
#: the largest radius, rms), ...
MAX_OUTLINE_RMS = 0.03
#: ... surface lies all around it (this share of the azimuth sectors; a half shell is no cap), ...
MIN_COVERAGE = 0.95
#: ... and this share of its surface lies on the radial profile it has all around (a knob's grip
#: bar or a cap's clip may be off it). See :func:`radial_profile`.
MIN_ON_PROFILE = 0.75


@dataclass
class RevolutionFit:
    """The axis of a surface of revolution fitted to surface samples (see :func:`revolution_axis`).

    ``origin`` the point of the axis nearest the samples' centroid, ``axis`` unit; ``radius`` the
    largest distance of a sample from the axis; ``outline_rms``, ``coverage`` and ``on_profile``
    as :func:`radial_profile` measures them (``on_profile``: the share of the surface);
    ``normal_rms`` the rms sine of the angle between a
    sample's normal and the plane through the axis and the sample (0 on a surface of revolution);
    ``ok`` whether it is a surface of revolution (``reason`` says why not)."""

    origin: np.ndarray
    axis: np.ndarray
    radius: float
    outline_rms: float
    coverage: float
    on_profile: float
    normal_rms: float
    points: int
    ok: bool = True
    reason: str = ""

    def describe(self, unit_name: str = "m") -> str:
        return (f"axis {np.round(self.axis, 4).tolist()} through {np.round(self.origin, 5).tolist()}, radius "
                f"{self.radius:.4g} {unit_name}; outline {self.outline_rms * 100:.1f}% off a circle (rms, at most "
                f"{MAX_OUTLINE_RMS * 100:.0f}%), {self.coverage * 100:.0f}% of the turn covered, "
                f"{self.on_profile * 100:.0f}% of the surface on the radial profile, normals "
                f"{np.degrees(np.arcsin(min(1.0, self.normal_rms))):.1f} deg off the meridian planes (rms)")


def fit_revolution_line(points: np.ndarray, normals: np.ndarray, weights: np.ndarray | None = None,
                        iters: int = 10) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The line every normal line meets: the axis of a surface of revolution (origin, unit axis,
    per-sample residuals).

    A sample ``p`` with normal ``n`` lies on a surface of revolution about the line (o, a) when
    its normal line meets the axis: ``n . (a x (p - o)) = 0``. In Plücker coordinates (a, m =
    o x a) this is linear, ``a . (p x n) + n . m = 0``; with |a| = 1 the moment is solved for in
    closed form and ``a`` is the smallest eigenvector of the Schur complement (least squares).
    Robustified by iteratively reweighted least squares (Cauchy weights, scale from the median
    residual). The residual of a sample is its radius times the sine of the angle its normal
    leaves the meridian plane. Cylinders are fine (the moment's free part along the axis, the
    pitch of a helical motion, is dropped); a sphere or a plane has no single axis (the caller
    checks the fit).
    """
    c = points.mean(axis=0)
    s = float(np.linalg.norm(points.max(0) - points.min(0))) or 1.0
    p = (points - c) / s
    n = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    A1 = np.cross(p, n)
    A2 = n
    w = np.ones(len(p)) if weights is None else np.asarray(weights, float).copy()
    a = m = None
    for _ in range(iters):
        W1, W2 = A1 * w[:, None], A2 * w[:, None]
        M11, M12, M22 = A1.T @ W1, A1.T @ W2, A2.T @ W2
        K = np.linalg.pinv(M22, rcond=1e-8) @ M12.T           # m = -K a
        S = M11 - M12 @ K
        vals, vecs = np.linalg.eigh((S + S.T) / 2)
        a = vecs[:, 0]
        m = -K @ a
        r = A1 @ a + A2 @ m
        scale = max(1.4826 * float(np.median(np.abs(r))), 1e-6)
        w = (1.0 if weights is None else np.asarray(weights, float)) / (1.0 + (r / (2.5 * scale)) ** 2)
    m = m - (m @ a) * a                                          # drop the pitch
    o = np.cross(a, m) * s + c
    o = o + ((c - o) @ a) * a                                    # the axis point nearest the centroid
    return o, unit(a), (A1 @ a + A2 @ m) * s


def radial_profile(points: np.ndarray, origin, axis, n_sectors: int = 24,
                   n_cells: int = 16) -> tuple[float, float, float, np.ndarray]:
    """How far ``points`` are from rotational symmetry about a line (origin, axis).

    Returns (``outline_rms``, ``coverage``, ``radius``, ``on_profile``):

    - the **outline**: the largest distance from the axis in each of ``n_sectors`` azimuth
      sectors (the child's silhouette seen along the axis), ``outline_rms`` its rms spread about
      the sectors' median as a fraction of the largest radius ``radius``, over the 80 % of the
      sectors nearest the median (a clip or a grip may stick out of a few; a circle: 0; a square
      plate about its centre: about 0.1);
    - ``coverage``: the share of the sectors that hold any surface (a half shell: 0.5);
    - ``on_profile`` per point: whether its (height, radius) cell, of ``radius / n_cells`` in
      both (one cell of tolerance), holds surface in at least 2/3 of 12 azimuth sectors, i.e. the
      point lies on the radial profile r(t) that the surface has all around. A knob's grip bar or
      a cap's clip is off the profile; the knob's disc and the cap's shell are on it.
    """
    from scipy.ndimage import binary_dilation

    o, a = np.asarray(origin, float), unit(axis)
    e1 = unit(np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0]))
    e2 = np.cross(a, e1)
    rel = points - o
    t = rel @ a
    x, y = rel @ e1, rel @ e2
    r = np.hypot(x, y)
    R = float(r.max()) if len(r) else 0.0
    if R <= 0:
        return 1.0, 0.0, 0.0, np.zeros(len(points), bool)
    ang = (np.arctan2(y, x) + np.pi) / (2 * np.pi)
    sec = (ang * n_sectors).astype(int) % n_sectors
    outline = np.full(n_sectors, np.nan)
    np.fmax.at(outline, sec, r)
    ok = ~np.isnan(outline)
    dev = np.sort(np.abs(outline[ok] - np.median(outline[ok])) / R)
    outline_rms = float(np.sqrt(np.mean(np.square(dev[:max(1, int(np.ceil(0.8 * len(dev))))]))))
    h = R / n_cells
    tb = ((t - t.min()) / h).astype(int)
    rb = np.minimum((r / h).astype(int), n_cells)
    s12 = (ang * 12).astype(int) % 12
    occ = np.zeros((tb.max() + 1, n_cells + 1, 12), bool)
    occ[tb, rb, s12] = True
    occ = binary_dilation(occ, structure=np.ones((3, 3, 1), bool))
    on_profile = occ[tb, rb].sum(axis=1) >= 8
    return outline_rms, float(ok.mean()), R, on_profile


def _samples(mesh: trimesh.Trimesh, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    pts, fi = trimesh.sample.sample_surface(mesh, n, seed=seed)
    nrm = mesh.face_normals[fi]
    ok = np.isfinite(nrm).all(axis=1) & (np.linalg.norm(nrm, axis=1) > 0.5)
    return pts[ok], nrm[ok]


def check_revolution(points: np.ndarray, normals: np.ndarray, origin, axis, max_outline_rms: float = MAX_OUTLINE_RMS,
                     min_coverage: float = MIN_COVERAGE, min_on_profile: float = MIN_ON_PROFILE) -> RevolutionFit:
    """How well ``points`` (area-weighted surface samples, with ``normals``) form a surface of
    revolution about (origin, axis): :func:`radial_profile` and the normals' angle off the
    meridian planes; ``ok`` False with the reason past the thresholds."""
    o, a = np.asarray(origin, float), unit(axis)
    outline, cov, R, on = radial_profile(points, o, a)
    share = float(on.mean()) if len(on) else 0.0
    rel = points - o
    phi = np.cross(a, rel)
    rho = np.linalg.norm(phi, axis=1)
    far = rho > 0.2 * max(R, 1e-12)
    sin = np.abs(np.einsum("ij,ij->i", normals[far], phi[far] / rho[far, None])) if far.any() else np.ones(1)
    fit = RevolutionFit(o + ((points.mean(0) - o) @ a) * a, a, R, outline, cov, share,
                        float(np.sqrt(np.mean(sin ** 2))), len(points))
    why = []
    if cov < min_coverage:
        why.append(f"it covers only {cov * 100:.0f}% of the turn around the best-fitting axis (a surface of "
                   f"revolution: at least {min_coverage * 100:.0f}%)")
    if outline > max_outline_rms:
        why.append(f"its outline around the best-fitting axis is no circle: the outer radius varies by "
                   f"{outline * 100:.1f}% (rms; a surface of revolution: at most {max_outline_rms * 100:.0f}%)")
    if share < min_on_profile:
        why.append(f"only {share * 100:.0f}% of its surface lies on one radial profile all around the axis (a "
                   f"surface of revolution: at least {min_on_profile * 100:.0f}%)")
    fit.ok, fit.reason = not why, "; ".join(why)
    return fit


def revolution_axis(mesh: trimesh.Trimesh, n_samples: int = 12000, seed: int = 0) -> RevolutionFit:
    """The axis of ``mesh`` as a surface of revolution (:func:`fit_revolution_line` on area-weighted
    surface samples), checked with :func:`check_revolution`; ``fit.ok`` False with the reason when
    the mesh is not one."""
    pts, nrm = _samples(mesh, n_samples, seed)
    if len(pts) < 50:
        return RevolutionFit(pts.mean(0) if len(pts) else np.zeros(3), np.array([0, 0, 1.0]), 0.0, 1.0, 0.0, 0.0,
                             1.0, len(pts), False, "it has too little surface to fit an axis to")
    o, a, _ = fit_revolution_line(pts, nrm)
    return check_revolution(pts, nrm, o, a)


def propose_continuous(child: trimesh.Trimesh, parent: trimesh.Trimesh | None = None, n_samples: int = 12000,
                       seed: int = 0, common_deg: float = 5.0, common_dist: float = 0.25,
                       unit_name: str = "m") -> tuple[RevolutionFit, list[str]]:
    """The axis of a continuous joint (a cap, a knob, a wheel): the child's axis of rotational
    symmetry (:func:`revolution_axis`). Where the parent is also a surface of revolution near the
    child (the parent's surface within twice the child's size of its centre: a tube under a cap)
    about nearly the same axis (within ``common_deg`` and ``common_dist`` x the child's radius),
    the common axis of both is fitted and kept if the child is still symmetric about it. The axis
    points from the parent toward the child, so a positive state turns the child anticlockwise
    seen from its outside (unscrews a right-hand thread). Raises :class:`InputError` with the
    reason when the child is not a surface of revolution."""
    from reart_data.errors import InputError

    cp, cn = _samples(child, n_samples, seed)
    fit = revolution_axis(child, n_samples, seed)
    notes = [f"child: {fit.describe(unit_name)}"]
    if not fit.ok:
        raise InputError(f"the child is not a surface of revolution: {fit.reason}; no continuous axis to propose "
                         "(give --origin/--axis, or use --type revolute for a hinge)")
    if parent is not None and len(parent.faces):
        pp, pn = _samples(parent, n_samples, seed + 1)
        size = float(np.linalg.norm(child.extents))
        near = np.linalg.norm(pp - cp.mean(0), axis=1) < 2.0 * size
        if near.sum() >= 200:
            po, pa, _ = fit_revolution_line(pp[near], pn[near])
            pfit = check_revolution(pp[near], pn[near], po, pa)
            ang = float(np.degrees(np.arccos(min(1.0, abs(float(pa @ fit.axis))))))
            dist = float(np.linalg.norm(np.cross(fit.origin - po, pa)))
            notes.append(f"parent near the child: {pfit.describe(unit_name)}"
                         + ("" if pfit.ok else f" (not symmetric: {pfit.reason})"))
            if pfit.ok and ang <= common_deg and dist <= common_dist * fit.radius:
                o, a, _ = fit_revolution_line(np.concatenate([cp, pp[near]]), np.concatenate([cn, pn[near]]))
                both = check_revolution(cp, cn, o, a)
                if both.ok:
                    notes.append(f"common axis of child and parent ({ang:.2f} deg, {dist:.3g} apart): "
                                 f"{both.describe(unit_name)}")
                    fit = both
        away = cp.mean(0) - parent.vertices.mean(0)
        if fit.axis @ away < 0:
            fit.axis = -fit.axis
    return fit, notes


# ------------------------------------------------------------------------------ proposals for a project
@functools.lru_cache(maxsize=1)
def _code_digest() -> bytes:
    """The source of faom and reart_data (a proposal is what their code makes of the geometry)."""
    h = hashlib.sha256()
    for pkg in (Path(__file__).parent, Path(__file__).parents[1] / "reart_data"):
        for f in sorted(pkg.glob("*.py")):
            h.update(f.name.encode())
            h.update(f.read_bytes())
    return h.digest()


def propose_key(project, meshes, name: str, jtype: str, parent: str, child: str, limits=None) -> str:
    """The proposal cache's key: exactly what :func:`propose_joint` depends on. The geometry of every
    part (the child, its parent and the other static parts it must clear: vertices and faces), the
    other joints of the tree (those not named ``name`` and not moving ``child``), the type, parent,
    child, limits and units asked, and the code. Not the joint's own current line or limits (a
    proposal ignores them), nor its name, nor the texture."""
    others = [j.to_dict() for j in project.joints if j.name != name and j.child != child]
    h = hashlib.sha256(json.dumps({"type": jtype, "parent": parent, "child": child, "units": project.units,
                                   "limits": None if limits is None else [float(x) for x in limits],
                                   "parts": list(project.part_names), "joints": others}, sort_keys=True).encode())
    for n in project.part_names:
        m = meshes[n]
        h.update(n.encode())
        h.update(np.ascontiguousarray(m.vertices, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(m.faces, dtype=np.int64).tobytes())
    h.update(_code_digest())
    return h.hexdigest()[:24]


def propose_joint(project, name: str, jtype: str, parent: str, child: str, limits=None, cache: bool = False):
    """:func:`propose_joint_uncached`, read from ``MODEL/.cache/propose-KEY.json`` when ``cache`` and
    the same proposal was made before (:func:`propose_key`), written there otherwise; a refusal
    (InputError) is not cached. The CLI's ``joint --propose`` and ``faom ui``'s Propose cache."""
    from reart_data.io import atomic_write_text

    from .project import JointSpec

    meshes = project.part_meshes()
    if not cache:
        return propose_joint_uncached(project, name, jtype, parent, child, limits, meshes)
    key = propose_key(project, meshes, name, jtype, parent, child, limits)
    path = Path(project.dir) / ".cache" / f"propose-{key}.json"
    if path.is_file():
        try:
            d = json.loads(path.read_text())
            spec = JointSpec(name, jtype, parent, child, d["origin"], d["axis"], d["lower"], d["upper"])
            log.info("%s: proposal of %s read from %s", project.path, name, path)
            return spec, [*d["notes"], f"(from the proposal cache {path.name}: same parts, joints, request, code)"]
        except (OSError, ValueError, KeyError, TypeError):
            log.info("%s: unreadable proposal cache, proposing again", path)
    spec, notes = propose_joint_uncached(project, name, jtype, parent, child, limits, meshes)
    d = {"origin": spec.origin.tolist(), "axis": spec.axis.tolist(), "notes": list(notes),
         "lower": None if spec.lower is None else float(spec.lower),
         "upper": None if spec.upper is None else float(spec.upper)}
    try:
        atomic_write_text(path, json.dumps(d))
    except OSError as err:
        log.warning("cannot write the proposal cache %s (%s)", path, err)
    return spec, notes


def propose_joint_uncached(project, name: str, jtype: str, parent: str, child: str, limits=None, meshes=None):
    """A joint of ``project`` from its geometry (``faom joint --propose``): (JointSpec, notes).
    ``meshes``: the project's part meshes, when the caller has them.

    - **revolute**: the hinge line of the contact region (the candidate lines of the contact's
      straight runs, both senses, each refined through the guarded :func:`faom.refine.refine_joint`
      (never rated worse by check than the run it started from) and swept over the limits; the
      one that opens farthest before a collision while the child stays attached wins, a fitted
      hinge before a run the guard kept as it was);
    - **continuous**: the child's axis of rotational symmetry (:func:`propose_continuous`: a cap on
      its tube, a knob, a wheel), refused with the reason when the child is not a surface of
      revolution; never the hinge proposal;
    - **prismatic**: the slide axis along the child's contact faces, signed to move the child out;
    - **fixed**: the child's box centre.
    """
    from reart_data.errors import InputError

    from .project import JointSpec, build_model
    from .refine import RefineOptions, refine_joint
    from .sweep import Sweeper

    meshes = project.part_meshes() if meshes is None else meshes
    notes: list[str] = []
    if jtype == "continuous":
        if limits:
            notes.append("a continuous joint has no limits: --limits ignored")
        unit_name = "m" if project.units == "m" else "units"
        fit, notes_c = propose_continuous(meshes[child], meshes[parent], unit_name=unit_name)
        notes += notes_c
        notes.append(f"continuous axis: {fit.axis.round(4).tolist()} through {fit.origin.round(5).tolist()}")
        return JointSpec(name, jtype, parent, child, fit.origin, fit.axis), notes
    if jtype == "fixed":
        return JointSpec(name, jtype, parent, child, meshes[child].bounds.mean(0), [1.0, 0.0, 0.0]), notes
    js = [j for j in project.joints if j.name != name and j.child != child]
    tmp = JointSpec(name, jtype, parent, child, meshes[child].bounds.mean(0), [1.0, 0.0, 0.0], 0.0, 1.0)
    model = build_model(project.part_names, js + [tmp], meshes, project.name, project.path)
    sw = Sweeper(model, name, n_points=6000, meshes=meshes)
    diag = sw.diag
    if jtype == "prismatic":
        a, info = propose_slide(meshes[child], meshes[parent], sw.points, sw.d0_parent, diag)
        ext = float(np.ptp(meshes[child].vertices @ a))
        lo, hi = limits if limits else (0.0, 0.8 * ext)
        notes.append(f"slide axis {np.round(a, 3).tolist()} ({info})")
        return JointSpec(name, jtype, parent, child, meshes[child].bounds.mean(0), a, lo, hi), notes
    lo, hi = limits if limits else (0.0, np.pi / 2)
    cp = contact_points(sw.points, sw.d0_parent, diag, 0.0025)
    lines = ransac_lines(cp, tol=0.01 * diag, n_lines=6)
    if not lines:
        raise InputError(f"{child!r} does not touch {parent!r}: no hinge line to propose; give --origin/--axis")
    best = None
    # each run's line refined through the guarded path (never rated worse by check than the run itself,
    # over the limits given)
    opt = RefineOptions(coarse=0.02, coarse_step=0.005, polish=False, search=False, tighten=False, probe=False)
    for c, u, n in lines:
        for s in (1.0, -1.0):
            fit = refine_joint(sw, "revolute", c, s * u, lo, hi, opt)
            r = sw.run(fit.origin, fit.axis, lo, hi, "revolute", n_steps=16)
            free = r.collide_upper if r.collide_upper is not None else hi
            gap = float(max(r.gap[r.states <= free].max(initial=0.0), r.gap_ends[r.states <= free].max(initial=0.0)))
            attached = gap <= 0.01 * diag
            # the true hinge opens farthest without collision while the child stays attached
            cost = fit.cost if np.isfinite(fit.cost) else np.inf  # nan: the run kept as it was
            # a fitted hinge before a run the guard kept as it was (the fallback when every fit of
            # it is rated worse); then the one that opens farthest attached
            score = (attached, not fit.kept, free, -cost)
            notes.append(f"candidate hinge along {np.round(s * u, 3).tolist()} ({n} contact samples): opens "
                         f"{free:.2f} rad before a collision, gap {gap / diag * 100:.2f}% diag")
            if best is None or score > best[0]:
                best = (score, fit)
    fit = best[1]
    return JointSpec(name, jtype, parent, child, fit.origin, fit.axis, lo, hi), notes
