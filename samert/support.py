"""The desk's support region and frame: the chosen plane's connected inlier region (joined with parts
of the same plane that only things on it separate), refitted, outlined as polygons in desk xy, with
the obstacles on it (:func:`build_desk`); and the full-resolution support pixels
(:func:`desk_inliers`)."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import shapely
from scipy.spatial import cKDTree
from shapely import affinity
from shapely.geometry import MultiPolygon, Polygon
from shapely.ops import unary_union

from reart_data.camera import Intrinsics
from reart_data.transforms import make_T

from .desk_types import Desk, DeskParams, NoDeskError
from .obstacles import find_obstacles
from .planes import Plane, components, fit_plane, inlier_band


def _polygon_from_mask(mask: np.ndarray, n, d, R_dc, o_c, K: Intrinsics, s: int,
                       params: DeskParams) -> Polygon | MultiPolygon:
    """Contours of a region (analysed-pixel mask) -> polygon(s) with holes in desk xy (metres)."""
    m = mask.astype(np.uint8)
    contours, hier = cv2.findContours(m, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return Polygon()

    def to_xy(cnt: np.ndarray) -> np.ndarray:
        c = cv2.approxPolyDP(cnt, params.polygon_epsilon_px, True).reshape(-1, 2).astype(float) * s
        rays = K.backproject_pixels(c, np.ones(len(c)))  # z = 1
        den = rays @ n
        den = np.where(den < -1e-6, den, -1e-6)
        p = rays * (-d / den)[:, None]
        return ((p - o_c) @ R_dc.T)[:, :2]

    hier = hier[0]
    polys = []
    for i in range(len(contours)):
        if hier[i][3] >= 0 or len(contours[i]) < 3 or cv2.contourArea(contours[i]) < params.min_hole_px:
            continue
        holes = [to_xy(contours[j]) for j in range(len(contours))
                 if hier[j][3] == i and len(contours[j]) >= 3
                 and cv2.contourArea(contours[j]) >= params.min_hole_px]
        shell = to_xy(contours[i])
        if len(shell) < 3:
            continue
        poly = Polygon(shell, [h for h in holes if len(h) >= 3])
        if not poly.is_valid:
            poly = shapely.make_valid(poly)
        polys.append(poly)
    if not polys:
        return Polygon()
    geom = unary_union(polys)
    parts = [g for g in getattr(geom, "geoms", [geom]) if isinstance(g, Polygon) and g.area > 0]
    geom = parts[0] if len(parts) == 1 else MultiPolygon(parts) if parts else Polygon()
    return shapely.set_precision(geom, 1e-6) if not geom.is_empty else geom


def _join_components(pl: Plane, P, valid, band, params: DeskParams, R_cd, o,
                     lab_img: np.ndarray | None = None) -> np.ndarray:
    """The support mask: the plane's main component plus other components of the same plane that
    only things standing on it or missing depth separate from it, within ``join_gap_m`` on the desk,
    and that look like it (median CIELAB chroma within ``join_max_chroma``, lightness within
    ``join_max_lightness``, where the colour image is given as 8-bit Lab).

    (A bowl and its depth shadow can cut a desk in two in the image; a drop to the floor does not
    join, as the pixels beyond a desk's edge lie below the plane; a chair seat at the desk's height
    behind a tall thing on the desk is not the desk's colour.)
    """
    n, d = pl.n, pl.d
    h = P @ n + d
    inl = valid & (np.abs(h) < band)
    k, lab, stats = components(inl, params.close_px)
    main = np.unique(lab[pl.inliers & (lab > 0)])
    if k <= 2 or len(main) == 0:
        return pl.comp
    bridge = ~valid | ((h > band) & (h < params.obstacle_max_height_m))
    kj, labj = cv2.connectedComponents(((lab > 0) | bridge).astype(np.uint8), connectivity=8)
    reach = np.unique(labj[np.isin(lab, main)])
    others = [c for c in range(1, k) if c not in main and stats[c, cv2.CC_STAT_AREA] >= params.join_min_px]
    out = pl.comp.copy()
    if not others:
        return out
    main_mask = np.isin(lab, main) & inl
    main_xy = ((P[main_mask] - o) @ R_cd)[::3, :2]
    tree = cKDTree(main_xy)
    main_col = None if lab_img is None else np.median(lab_img[main_mask], axis=0)
    for c in others:
        m = lab == c
        if not np.isin(labj[m], reach).any():
            continue
        if main_col is not None:
            col = np.median(lab_img[m & inl], axis=0)
            if (np.linalg.norm(col[1:] - main_col[1:]) > params.join_max_chroma
                    or abs(col[0] - main_col[0]) > params.join_max_lightness):
                continue
        xy = ((P[m & inl] - o) @ R_cd)[::3, :2]
        gap = tree.query(xy, k=1, distance_upper_bound=params.join_gap_m)[0].min() if len(xy) else np.inf
        if gap <= params.join_gap_m:
            out |= m
    return out


def _desk_axes(n: np.ndarray) -> np.ndarray:
    """(3, 3) desk axes in the camera frame: z = n, x = the camera x projected onto the plane
    (y = z x x)."""
    ex = np.array([1.0, 0.0, 0.0])
    x = ex - (ex @ n) * n
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 0.0, 1.0]) - n[2] * n
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(n, x), n], axis=1)


def build_desk(name, pl: Plane, planes, P, rays, valid, band, params: DeskParams, K: Intrinsics, s,
               hint_pixel, color: np.ndarray | None) -> Desk:
    n, d = pl.n, pl.d
    R_cd = _desk_axes(n)                        # desk axes in camera frame
    c = P[pl.inliers].mean(axis=0)
    o = c - (c @ n + d) * n                     # provisional origin on the plane
    lab_img = None
    if color is not None:
        lab_img = cv2.cvtColor(np.ascontiguousarray(color[::s, ::s]), cv2.COLOR_RGB2LAB).astype(np.float32)
    region = _join_components(pl, P, valid, band, params, R_cd, o, lab_img)
    sel = region & valid & (np.abs(P @ n + d) < band)
    # The final plane: every support pixel counts alike (Tukey weights only), so the far part of a
    # desk steadies its tilt instead of the near part alone deciding it.
    r = (P[sel] @ n + d) / band[sel]
    n2, d2 = fit_plane(P[sel], np.square(1.0 - np.square(np.clip(r, -1.0, 1.0))) + 1e-12)
    if n2 @ n < 0:
        n2, d2 = -n2, -d2
    n, d = n2, d2
    R_cd = _desk_axes(n)
    o = c - (c @ n + d) * n
    sel = region & valid & (np.abs(P @ n + d) < band)
    support = _polygon_from_mask(region, n, d, R_cd.T, o, K, s, params)
    if support.is_empty:
        raise NoDeskError("the desk's support region is empty", name)
    resid = (P[sel] @ n + d)
    obstacles = find_obstacles(P, rays, valid, band, n, d, R_cd, o, support, params)
    if obstacles and isinstance(support, MultiPolygon):
        # Joined parts that lie inside things (the bottom of a bowl or a cup) are not support.
        blocked = unary_union([ob.footprint() for ob in obstacles])
        parts = sorted(support.geoms, key=lambda g: -g.area)
        keep = [parts[0]] + [g for g in parts[1:] if g.intersection(blocked).area < 0.5 * g.area]
        support = keep[0] if len(keep) == 1 else MultiPolygon(keep)
    # Move the origin to the support's centre (or a point inside it where the centre is not).
    ctr = support.centroid if support.contains(support.centroid) else support.representative_point()
    shift = np.array([ctr.x, ctr.y])
    support = affinity.translate(support, -float(shift[0]), -float(shift[1]))
    dx, dy = float(shift[0]), float(shift[1])
    obstacles = [dataclasses.replace(ob, center=(ob.center[0] - dx, ob.center[1] - dy)) for ob in obstacles]
    o = o + R_cd @ np.r_[shift, 0.0]
    T_cam_desk = make_T(R_cd, o)
    return Desk(
        name=name, normal=n, offset=float(d), T_cam_desk=T_cam_desk, support=support,
        obstacles=obstacles, intrinsics=K, inlier_count=int(sel.sum()),
        inlier_rms_m=float(np.sqrt(np.mean(np.square(resid)))),
        hint_pixel=None if hint_pixel is None else (float(hint_pixel[0]), float(hint_pixel[1])),
        candidates=[q.summary() for q in sorted(planes, key=lambda q: -q.pixels)],
        params_key=params.key(),
    )


def desk_inliers(depth: np.ndarray, desk: Desk, intrinsics: Intrinsics,
                 params: DeskParams | None = None) -> np.ndarray:
    """(H, W) bool: full-resolution pixels on the desk plane (within the inlier band) that lie in
    the support polygon."""
    params = params or DeskParams()
    depth = np.asarray(depth, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(depth) & (depth > 0)
    zc = np.where(valid, depth, 0.0)
    P = intrinsics.pixel_rays() * zc[..., None]
    on = valid & (np.abs(P @ desk.normal + desk.offset) < inlier_band(zc, params))
    xy = desk.to_desk(P[on])[:, :2]
    inside = shapely.contains_xy(desk.support, xy[:, 0], xy[:, 1])
    out = np.zeros(depth.shape, bool)
    out[np.nonzero(on)[0][inside], np.nonzero(on)[1][inside]] = True
    return out
