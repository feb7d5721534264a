"""The desk in a real RGB-D frame: its plane, the free support region on it, and what stands on it.

Frames and units: metres, radians. The camera frame is OpenCV (x right, y down, z forward).
The plane is ``n . x + d = 0`` in the camera frame, with the unit normal ``n`` pointing up, to the
camera's side, so ``d > 0`` is the camera's height above the desk and ``n . x + d`` the height of a
point above it. The desk frame (``T_cam_desk`` maps desk to camera) has its origin on the plane
near the centre of the support region, z along ``n`` (up) and x along the camera's x axis
projected onto the plane (to the right in the image), y = z x x (away from the camera).

How the desk is chosen (details in ``docs/backgrounds.md``): planes are found by sequential
RANSAC on the back-projected depth (triangles of nearby pixels, a depth-dependent inlier band),
each refined on its largest connected inlier region by weighted least squares (Tukey). A plane is
a candidate if it is roughly horizontal (normal within ``max_tilt_deg`` of the rough up: the
image's -y axis tilted towards the camera by ``look_down_deg``), the camera is above it, it is
within reach and large enough. A candidate is the floor if a parallel plane of some size lies
0.35-1.2 m above it, or if nothing in view lies below it while the camera is high above it;
candidates at a floor's level or tilted against the main floor are rejected too. Of the rest the
desk is the one that fills most of the image (pixels, the central half counted twice), unless a
hint pixel names it. The support region is the plane's connected inlier region (plus parts of
the same plane that only things on the desk separate from it); obstacles are the points above
it, grouped as surfaces and boxed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import cv2
import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from shapely import affinity
from shapely.geometry import MultiPolygon, Polygon
from shapely.ops import unary_union

from reart_data.camera import Intrinsics
from reart_data.errors import InputError
from reart_data.transforms import apply, invert, make_T

if TYPE_CHECKING:
    from reart_data.rgbd import RGBDFrame

log = logging.getLogger(__name__)

DESK_FORMAT = "samert.desk/1"
ALGORITHM_VERSION = 2  # bump when find_desk's results change for the same input (part of the cache key)


class NoDeskError(InputError):
    """The frame has valid depth but no plane that passes as a desk (the reason says why)."""


def sample_in_region(region, n: int, rng: np.random.Generator) -> np.ndarray:
    """Up to ``n`` points (n, 2) uniform in a shapely (multi)polygon, by rejection sampling in its
    bounds (same units as the region, here desk-frame metres); fewer only where it is empty."""
    if region.is_empty or region.area <= 0:
        return np.zeros((0, 2))
    x0, y0, x1, y1 = region.bounds
    box_area = (x1 - x0) * (y1 - y0)
    out: list[np.ndarray] = []
    have = 0
    for _ in range(100):
        m = int(min(200000, max(64, 2 * (n - have) * box_area / region.area)))
        xy = rng.uniform([x0, y0], [x1, y1], size=(m, 2))
        xy = xy[shapely.contains_xy(region, xy[:, 0], xy[:, 1])]
        out.append(xy)
        have += len(xy)
        if have >= n:
            break
    return np.concatenate(out)[:n]


@dataclass(frozen=True)
class DeskParams:
    """Parameters of :func:`find_desk` (metres, degrees). Part of the analysis cache key."""

    stride: int = 2                      # analyse every stride-th pixel in u and v
    min_depth_m: float = 0.15            # depth readings outside [min, max] are ignored
    max_depth_m: float = 6.0
    ransac_iterations: int = 300         # plane hypotheses per extracted plane
    ransac_sample: int = 6000            # pixels each hypothesis is scored on
    ransac_window_px: int = 12           # a hypothesis' three pixels lie this close (analysed px)
    max_planes: int = 10
    min_plane_pixels: int = 300          # stop extracting planes below this many analysed pixels
    inlier_base_m: float = 0.008         # refined inlier band |n.x + d| < base + per_m2 * z^2
    inlier_per_m2: float = 0.004         # (wide: real depth of a flat desk bends by ~1 cm)
    look_down_deg: float = 35.0          # rough up = image -y tilted towards the camera by this
    max_tilt_deg: float = 45.0           # a desk normal lies within this of the rough up
    min_camera_height_m: float = 0.05    # camera height above a desk plane (d) ...
    max_camera_height_m: float = 2.0
    max_range_m: float = 3.5             # ... and its support centroid within this of the camera
    min_support_area_m2: float = 0.03
    parallel_deg: float = 10.0           # floor test: another plane this parallel ...
    floor_gap_m: tuple[float, float] = (0.35, 1.2)  # ... this far above ...
    floor_other_area_m2: float = 0.05    # ... and at least this large makes it the floor
    below_m: float = 0.25                # floor test 2: under this fraction of points this far below
    below_fraction: float = 0.01
    below_min_height_m: float = 0.8      # ... while the camera is this high above it
    min_above_floor_m: float = 0.2       # a desk's support centroid lies this far above any floor
    level_deg: float = 12.0              # and its normal within this of the main floor's ...
    level_floor_min_px: int = 3000       # ... where that floor has this many analysed pixels
    level_floor_min_m2: float = 0.5      # ... and this area
    close_px: int = 3                    # morphological closing of the inlier mask (analysed pixels)
    min_hole_px: int = 6                 # holes in the support smaller than this are filled
    polygon_epsilon_px: float = 1.0      # contour simplification (analysed pixels)
    obstacle_min_height_m: float = 0.005  # above the inlier band
    obstacle_max_height_m: float = 1.0
    obstacle_margin_m: float = 0.02      # obstacles may stand this far outside the support outline
    obstacle_cell_m: float = 0.01        # smallest box side
    obstacle_step_m: float = 0.02        # neighbouring points closer in depth than this (+2 %) join
    obstacle_min_points: int = 15
    obstacle_max_reach_m: float = 0.1    # how far a footprint may grow into the hidden region behind
    obstacle_min_fill: float = 0.6       # a footprint its points fill less than this is split in two
    join_gap_m: float = 0.3              # join parts of the desk that things on it separate, this close
    join_min_px: int = 50
    join_max_chroma: float = 15.0        # ... and look alike (8-bit CIELAB a, b distance ...
    join_max_lightness: float = 50.0     # ... and L difference, of their medians)
    hint_radius_px: int = 12
    seed: int = 0

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> DeskParams:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise InputError(f"unknown desk parameter(s): {', '.join(sorted(unknown))}")
        kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}
        return cls(**kw)

    def key(self) -> str:
        """Stable hash of the parameters (hex)."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Obstacle:
    """A real thing standing on the desk, as a box in the desk frame (metres, radians).

    The box stands on the plane: its footprint is the rectangle of size ``size`` centred at
    ``center`` and turned by ``yaw`` about the desk z axis; it reaches from z = 0 to ``height``.
    """

    center: tuple[float, float]
    size: tuple[float, float]
    yaw: float
    height: float
    n_points: int = 0

    def T_desk_box(self) -> np.ndarray:
        """4x4 pose of the box centre (half the height up) in the desk frame."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return make_T(R, [self.center[0], self.center[1], self.height / 2.0])

    @property
    def extents(self) -> np.ndarray:
        """Full box extents (x, y, z) in its own frame, metres."""
        return np.array([self.size[0], self.size[1], self.height])

    def footprint(self) -> Polygon:
        """The footprint rectangle in desk xy (metres)."""
        hx, hy = self.size[0] / 2.0, self.size[1] / 2.0
        corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return Polygon(corners @ np.array([[c, s], [-s, c]]) + np.asarray(self.center))

    def corners_desk(self) -> np.ndarray:
        """(8, 3) box corners in the desk frame: the 4 bottom ones, then the 4 top ones."""
        fp = np.asarray(self.footprint().exterior.coords)[:4]
        return np.concatenate([np.c_[fp, np.zeros(4)], np.c_[fp, np.full(4, self.height)]])

    def to_dict(self) -> dict:
        return {"center": list(self.center), "size": list(self.size), "yaw": self.yaw,
                "height": self.height, "n_points": self.n_points}

    @classmethod
    def from_dict(cls, d: dict) -> Obstacle:
        return cls(tuple(map(float, d["center"])), tuple(map(float, d["size"])), float(d["yaw"]),
                   float(d["height"]), int(d.get("n_points", 0)))


@dataclass(eq=False)
class Desk:
    """A desk found in one frame. See the module docstring for frames and units.

    ``support`` is the region of plane inliers the camera sees, as a polygon in desk xy (metres)
    whose holes are where things stand or the depth is missing (a MultiPolygon where things on
    the desk cut it into parts); ``obstacles`` are the things standing on it. ``candidates``
    lists every plane considered and why it was or was not the desk (for reports).
    """

    name: str
    normal: np.ndarray                   # (3,) unit, camera frame, pointing up (camera side)
    offset: float                        # d in n . x + d = 0 (metres); the camera's height above it
    T_cam_desk: np.ndarray               # (4, 4)
    support: Polygon | MultiPolygon      # desk xy, metres
    obstacles: list[Obstacle] = field(default_factory=list)
    intrinsics: Intrinsics | None = None
    inlier_count: int = 0                # analysed pixels (every stride-th) in the support
    inlier_rms_m: float = 0.0
    hint_pixel: tuple[float, float] | None = None
    candidates: list[dict] = field(default_factory=list)
    params_key: str = ""

    # ---- geometry -------------------------------------------------------------------------
    @property
    def plane(self) -> np.ndarray:
        """(4,) plane [nx, ny, nz, d] in the camera frame."""
        return np.r_[self.normal, self.offset]

    @property
    def camera_height_m(self) -> float:
        return float(self.offset)

    @property
    def T_desk_cam(self) -> np.ndarray:
        return invert(self.T_cam_desk)

    @property
    def support_area_m2(self) -> float:
        return float(self.support.area)

    def height_above(self, points_cam: np.ndarray) -> np.ndarray:
        """Signed height (metres) of (..., 3) camera-frame points above the plane."""
        return np.asarray(points_cam, dtype=float) @ self.normal + self.offset

    def to_desk(self, points_cam: np.ndarray) -> np.ndarray:
        """(..., 3) camera-frame points -> desk frame."""
        return apply(self.T_desk_cam, points_cam)

    def to_cam(self, points_desk: np.ndarray) -> np.ndarray:
        """(..., 3) desk-frame points -> camera frame."""
        return apply(self.T_cam_desk, points_desk)

    def pixels_to_desk(self, uv: np.ndarray, intrinsics: Intrinsics | None = None) -> np.ndarray:
        """(N, 2) pixels -> (N, 2) desk xy where their rays meet the plane (NaN if they miss it)."""
        K = intrinsics or self.intrinsics
        if K is None:
            raise ValueError("pixels_to_desk needs intrinsics")
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        rays = np.stack([(uv[:, 0] - K.cx) / K.fx, (uv[:, 1] - K.cy) / K.fy, np.ones(len(uv))], axis=1)
        den = rays @ self.normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(den < -1e-9, -self.offset / den, np.nan)
        return self.to_desk(rays * t[:, None])[:, :2]

    def polygons(self) -> list[Polygon]:
        """The support's parts (one polygon each, with holes), largest first."""
        parts = list(getattr(self.support, "geoms", [self.support]))
        return sorted((p for p in parts if not p.is_empty), key=lambda p: -p.area)

    def in_support(self, xy: np.ndarray) -> np.ndarray:
        """Whether desk-frame points (..., 2) (metres) lie in the support region (holes excluded,
        obstacle footprints not)."""
        xy = np.asarray(xy, dtype=float)
        return shapely.contains_xy(self.support, xy[..., 0], xy[..., 1])

    def contains(self, xy: np.ndarray, clearance: float = 0.0) -> np.ndarray:
        """Whether desk-frame points (..., 2) (metres) lie in the free support region.

        ``clearance`` (metres) keeps the points that far from the support's outline, its holes
        and the obstacles' footprints.
        """
        xy = np.asarray(xy, dtype=float)
        region = self.free_region(clearance)
        return shapely.contains_xy(region, xy[..., 0], xy[..., 1])

    def free_region(self, clearance: float = 0.0) -> Polygon | MultiPolygon:
        """The support region minus the obstacle footprints, shrunk by ``clearance`` (metres).

        Cached per clearance: build a new Desk rather than editing ``support`` or ``obstacles``.
        """
        key = round(float(clearance), 6)
        cache = self.__dict__.setdefault("_free_cache", {})
        if key not in cache:
            region = self.support.buffer(-key) if key > 0 else self.support
            if self.obstacles:
                blocked = unary_union([o.footprint().buffer(key) if key > 0 else o.footprint()
                                       for o in self.obstacles])
                region = region.difference(blocked)
            shapely.prepare(region)
            cache[key] = region
        return cache[key]

    def sample_free(self, n: int, clearance: float = 0.0,
                    rng: np.random.Generator | int | None = None) -> np.ndarray:
        """``n`` points (n, 2) in desk xy drawn uniformly from :meth:`free_region`.

        Returns fewer rows (possibly none) only where the free region is empty.
        """
        return sample_in_region(self.free_region(clearance), n, np.random.default_rng(rng))

    # ---- serialisation -------------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-serialisable form (lists and floats)."""
        return {
            "format": DESK_FORMAT,
            "name": self.name,
            "plane": {"normal": [float(v) for v in self.normal], "offset": float(self.offset),
                      "frame": "camera (OpenCV)", "equation": "n . x + offset = 0, metres"},
            "T_cam_desk": np.asarray(self.T_cam_desk, dtype=float).tolist(),
            "support": {
                "frame": "desk xy, metres",
                "polygons": [{"exterior": np.asarray(p.exterior.coords).tolist(),
                              "holes": [np.asarray(h.coords).tolist() for h in p.interiors]}
                             for p in self.polygons()],
                "area_m2": float(self.support.area),
            },
            "obstacles": [o.to_dict() for o in self.obstacles],
            "intrinsics": None if self.intrinsics is None else self.intrinsics.to_dict(),
            "inlier_count": int(self.inlier_count),
            "inlier_rms_m": float(self.inlier_rms_m),
            "hint_pixel": None if self.hint_pixel is None else [float(v) for v in self.hint_pixel],
            "candidates": self.candidates,
            "params_key": self.params_key,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Desk:
        if d.get("format") != DESK_FORMAT:
            raise InputError(f"not a desk record (format {d.get('format')!r}, expected {DESK_FORMAT!r})")
        s = d["support"]
        K = d.get("intrinsics")
        return cls(
            name=d["name"],
            normal=np.asarray(d["plane"]["normal"], dtype=float),
            offset=float(d["plane"]["offset"]),
            T_cam_desk=np.asarray(d["T_cam_desk"], dtype=float),
            support=_support_from(s["polygons"]),
            obstacles=[Obstacle.from_dict(o) for o in d.get("obstacles", [])],
            intrinsics=None if K is None else Intrinsics(K["fx"], K["fy"], K["cx"], K["cy"],
                                                         K["width"], K["height"]),
            inlier_count=int(d.get("inlier_count", 0)),
            inlier_rms_m=float(d.get("inlier_rms_m", 0.0)),
            hint_pixel=None if d.get("hint_pixel") is None else tuple(d["hint_pixel"]),
            candidates=list(d.get("candidates", [])),
            params_key=d.get("params_key", ""),
        )


def _support_from(polys: list[dict]) -> Polygon | MultiPolygon:
    parts = [Polygon(p["exterior"], p.get("holes", [])) for p in polys]
    if not parts:
        return Polygon()
    return parts[0] if len(parts) == 1 else MultiPolygon(parts)


# ---- plane finding ------------------------------------------------------------------------------

@dataclass
class _Plane:
    n: np.ndarray
    d: float
    comp: np.ndarray | None = None      # (h, w) bool: the chosen connected inlier component
    inliers: np.ndarray | None = None   # (h, w) bool: inliers in comp
    pixels: int = 0
    score: float = 0.0
    area: float = 0.0
    centroid: np.ndarray | None = None
    tilt_deg: float = 0.0
    below: float = 0.0
    verdict: str = ""

    def summary(self) -> dict:
        return {"normal": [round(float(v), 4) for v in self.n], "offset": round(float(self.d), 4),
                "tilt_deg": round(self.tilt_deg, 1), "pixels": int(self.pixels),
                "area_m2": round(self.area, 3),
                "range_m": None if self.centroid is None else round(float(np.linalg.norm(self.centroid)), 3),
                "below_fraction": round(self.below, 4), "verdict": self.verdict}


def _fit_plane(P: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, float]:
    """Weighted least-squares plane through (N, 3) points; normal oriented so that d >= 0."""
    w = w / w.sum()
    c = w @ P
    Q = (P - c) * np.sqrt(w)[:, None]
    _, evec = np.linalg.eigh(Q.T @ Q)
    n = evec[:, 0]
    d = -float(n @ c)
    if d < 0:
        n, d = -n, -d
    return n, d


def rough_up(params: DeskParams) -> np.ndarray:
    """The camera-frame direction a desk normal is expected near: image -y tilted towards -z."""
    a = np.radians(params.look_down_deg)
    return np.array([0.0, -np.cos(a), -np.sin(a)])


def _check_frame(frame: RGBDFrame) -> tuple[np.ndarray, Intrinsics, str]:
    name = getattr(frame, "name", "") or "frame"
    K = frame.intrinsics
    depth = np.asarray(frame.depth)
    if depth.ndim != 2:
        raise InputError(f"depth must be one channel (H, W), got shape {depth.shape}", name)
    h, w = depth.shape
    if (K.width, K.height) != (w, h):
        raise InputError(f"intrinsics are for {K.width}x{K.height} but the depth is {w}x{h}", name)
    color = getattr(frame, "color", None)
    if color is not None and np.asarray(color).shape[:2] != (h, w):
        cw, ch = np.asarray(color).shape[1], np.asarray(color).shape[0]
        raise InputError(f"colour is {cw}x{ch} but the depth is {w}x{h}", name)
    if not (0.25 * w < K.cx < 0.75 * w and 0.25 * h < K.cy < 0.75 * h):
        raise InputError(f"principal point ({K.cx:.1f}, {K.cy:.1f}) is far from the centre of the {w}x{h} "
                         "image (intrinsics of another image size?)", name)
    return depth.astype(np.float32, copy=False), K, name


def inlier_band(z: np.ndarray, params: DeskParams) -> np.ndarray:
    """Plane inlier half-width (metres) at depth z (metres): noise grows with z^2."""
    return params.inlier_base_m + params.inlier_per_m2 * np.square(z)


def _components(mask: np.ndarray, close_px: int) -> tuple[int, np.ndarray, np.ndarray]:
    m = mask.astype(np.uint8)
    if close_px > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((close_px, close_px), np.uint8))
    k, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    return k, lab, stats


def _hypotheses(P: np.ndarray, valid: np.ndarray, band: np.ndarray, params: DeskParams,
                rng: np.random.Generator) -> list[tuple[np.ndarray, float]]:
    """Sequential RANSAC on the (h, w, 3) analysed points: up to ``max_planes`` planes (n, d).

    Each round draws ``ransac_iterations`` triangles of nearby pixels (within ``ransac_window_px``
    of each other, so most lie on one surface), scores each plane by the pixels of a random subset
    within the depth-dependent inlier band, refits the best by least squares, and removes its
    inliers before the next round.
    """
    h, w = valid.shape
    remaining = valid.copy()
    R = max(2, int(params.ransac_window_px))
    out: list[tuple[np.ndarray, float]] = []
    Pf = P.reshape(-1, 3)
    bf = band.reshape(-1)
    for _ in range(params.max_planes):
        idx = np.flatnonzero(remaining)
        if len(idx) < params.min_plane_pixels:
            break
        sub = rng.choice(idx, size=min(len(idx), params.ransac_sample), replace=False)
        k = params.ransac_iterations
        a = rng.choice(idx, size=k)
        va, ua = np.divmod(a, w)
        off = rng.integers(-R, R + 1, size=(2, k, 2))
        vb, ub = np.clip(va + off[0, :, 0], 0, h - 1), np.clip(ua + off[0, :, 1], 0, w - 1)
        vc, uc = np.clip(va + off[1, :, 0], 0, h - 1), np.clip(ua + off[1, :, 1], 0, w - 1)
        ok = remaining[vb, ub] & remaining[vc, uc]
        p0, p1, p2 = P[va, ua][ok], P[vb, ub][ok], P[vc, uc][ok]
        nrm = np.cross(p1 - p0, p2 - p0)
        ln = np.linalg.norm(nrm, axis=1)
        good = ln > 1e-9
        if not good.any():
            break
        nrm = nrm[good] / ln[good, None]
        dd = -np.einsum("ij,ij->i", nrm, p0[good])
        scores = (np.abs(Pf[sub] @ nrm.T + dd) < bf[sub, None]).sum(axis=0)
        best = int(np.argmax(scores))
        n, d = nrm[best], float(dd[best])
        inl = remaining & (np.abs(P @ n + d) < band)
        if inl.sum() < params.min_plane_pixels:
            break
        n2, d2 = _fit_plane(P[inl], 1.0 / np.square(band[inl]))
        inl2 = remaining & (np.abs(P @ n2 + d2) < band)
        if inl2.sum() >= inl.sum():
            n, d, inl = n2, d2, inl2
        if d < 0:
            n, d = -n, -d
        out.append((n, d))
        remaining &= ~inl
    return out


def _refine(P, valid, band, n, d, params: DeskParams, seed_mask=None):
    """Refine (n, d) on its largest connected inlier component (or the one at seed_mask)."""
    comp = None
    for it in range(4):
        inl = valid & (np.abs(P @ n + d) < band)
        k, lab, stats = _components(inl, params.close_px)
        if k < 2:
            return None
        if seed_mask is not None:
            ids = np.unique(lab[seed_mask & (lab > 0)])
            if len(ids) == 0:
                return None
            cid = int(ids[np.argmax(stats[ids, cv2.CC_STAT_AREA])])
        else:
            cid = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        comp = lab == cid
        sel = comp & inl
        if sel.sum() < 3:
            return None
        if it == 3:
            break
        r = (P[sel] @ n + d) / band[sel]
        w = np.square(1.0 - np.square(np.clip(r, -1.0, 1.0))) / np.square(band[sel])  # Tukey biweight
        n_new, d_new = _fit_plane(P[sel], w + 1e-12)
        if n_new @ n < 0:
            n_new, d_new = -n_new, -d_new
        n, d = n_new, d_new
    if d < 0:
        n, d = -n, -d
    return n, d, comp, comp & valid & (np.abs(P @ n + d) < band)


def _describe(pl: _Plane, P, rays, valid, params: DeskParams, K: Intrinsics, s: int) -> None:
    sel = pl.inliers
    z = P[..., 2][sel]
    cosang = np.abs(rays[sel] @ pl.n)
    pl.area = float(np.sum(np.square(z) * s * s / (K.fx * K.fy * np.maximum(cosang, 0.05))))
    pl.centroid = P[sel].mean(axis=0)
    pl.pixels = int(sel.sum())
    h, w = sel.shape
    central = sel[h // 4: 3 * h // 4, w // 4: 3 * w // 4].sum()
    pl.score = float(pl.pixels + central)
    pl.tilt_deg = float(np.degrees(np.arccos(np.clip(pl.n @ rough_up(params), -1.0, 1.0))))
    heights = P[valid] @ pl.n + pl.d
    pl.below = float(np.mean(heights < -params.below_m)) if len(heights) else 0.0


def _judge(planes: list[_Plane], params: DeskParams) -> None:
    """Set each plane's verdict: 'desk candidate' or why not."""
    for pl in planes:
        if pl.tilt_deg > params.max_tilt_deg:
            pl.verdict = f"not horizontal ({pl.tilt_deg:.0f} deg from up: a wall or a cabinet front?)"
        elif not params.min_camera_height_m <= pl.d <= params.max_camera_height_m:
            pl.verdict = (f"camera {pl.d:.2f} m above it, outside [{params.min_camera_height_m}, "
                          f"{params.max_camera_height_m}] m")
        elif np.linalg.norm(pl.centroid) > params.max_range_m:
            pl.verdict = f"out of reach ({np.linalg.norm(pl.centroid):.2f} m away)"
        elif pl.area < params.min_support_area_m2:
            pl.verdict = f"too small ({pl.area:.3f} m^2)"
        else:
            pl.verdict = "candidate"
    cos_par = np.cos(np.radians(params.parallel_deg))
    lo, hi = params.floor_gap_m
    horizontal = [q for q in planes if q.tilt_deg <= params.max_tilt_deg and q.d > params.min_camera_height_m
                  and np.linalg.norm(q.centroid) <= params.max_range_m]
    for pl in planes:
        if pl.verdict != "candidate":
            continue
        for q in horizontal:
            if q is pl or q.n @ pl.n < cos_par or q.area < params.floor_other_area_m2:
                continue
            gap = pl.d - q.d
            if lo <= gap <= hi:
                pl.verdict = f"floor (a parallel plane {gap:.2f} m above it)"
                break
        else:
            if pl.below < params.below_fraction and pl.d > params.below_min_height_m:
                pl.verdict = (f"floor (nothing in view below it, camera {pl.d:.2f} m above it)")
    # Nothing stands lower than the floor: a plane whose support lies at or under a floor's height
    # is a piece of that floor (a warped floor gives several planes) or a spurious fit.
    floors = [q for q in planes if q.verdict.startswith("floor")]
    for pl in planes:
        if pl.verdict != "candidate":
            continue
        for q in floors:
            above = float(q.n @ pl.centroid + q.d)
            if above < params.min_above_floor_m:
                pl.verdict = f"at the floor's level ({above:+.2f} m above a floor plane)"
                break
    # Desks are level: against the main floor in view (the floor plane of most pixels, if it is
    # large enough to trust) a desk tilts by a few degrees at most.
    big = [q for q in floors if q.pixels >= params.level_floor_min_px and q.area >= params.level_floor_min_m2]
    if big:
        q = max(big, key=lambda f: f.pixels)
        for pl in planes:
            tilt = float(np.degrees(np.arccos(np.clip(q.n @ pl.n, -1.0, 1.0))))
            if pl.verdict == "candidate" and tilt > params.level_deg:
                pl.verdict = f"not level ({tilt:.0f} deg from the floor's normal)"


def find_desk(frame: RGBDFrame, hint_pixel: tuple[float, float] | None = None,
              params: DeskParams | None = None) -> Desk:
    """Find the desk in an RGB-D frame (``color``, ``depth`` in metres with NaN invalid, ``intrinsics``).

    ``hint_pixel`` (u, v), if given, is a pixel on the bare desk: the plane whose support region
    contains it is taken, even one the geometric tests would call the floor.
    Raises :class:`InputError` for unusable input (no depth, intrinsics of another size) and
    :class:`NoDeskError` when no plane passes as a desk; both name the frame.
    """
    params = params or DeskParams()
    depth, K, name = _check_frame(frame)
    s = max(1, int(params.stride))
    z = depth[::s, ::s].astype(np.float64)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(z) & (z >= params.min_depth_m) & (z <= params.max_depth_m)
    if valid.sum() < 500:
        raise InputError(f"no usable depth ({100.0 * valid.mean():.1f} % of pixels within "
                         f"{params.min_depth_m}-{params.max_depth_m} m)", name)
    rays = K.pixel_rays()[::s, ::s]
    zc = np.where(valid, z, 0.0)
    P = rays * zc[..., None]
    band = inlier_band(zc, params)

    hyps = _hypotheses(P, valid, band, params, np.random.default_rng(params.seed))
    if not hyps:
        raise NoDeskError("no plane found in the depth", name)

    seed_mask = None
    if hint_pixel is not None:
        u, v = float(hint_pixel[0]), float(hint_pixel[1])
        if not (0 <= u < K.width and 0 <= v < K.height):
            raise InputError(f"hint pixel ({u:.0f}, {v:.0f}) lies outside the {K.width}x{K.height} image",
                             name)
        seed_mask = np.zeros(z.shape, bool)
        r = max(1, params.hint_radius_px // s)
        cv2.circle(seed_mask.view(np.uint8), (int(round(u / s)), int(round(v / s))), r, 1, -1)

    planes: list[_Plane] = []
    for n, d in hyps:
        res = _refine(P, valid, band, n, d, params)
        if res is None:
            continue
        n, d, comp, inl = res
        dup = False
        for q in planes:
            # One surface found twice (refined onto the same pixels): keep the better fit.
            if n @ q.n > np.cos(np.radians(params.parallel_deg)) and (inl & q.inliers).sum() > 0.5 * min(
                    inl.sum(), q.inliers.sum()):
                dup = True
                if inl.sum() > q.inliers.sum():
                    q.n, q.d, q.comp, q.inliers = n, d, comp, inl
                break
        if not dup:
            planes.append(_Plane(n, d, comp, inl))
    if not planes:
        raise NoDeskError("no plane found in the depth", name)
    for pl in planes:
        _describe(pl, P, rays, valid, params, K, s)
    _judge(planes, params)

    if seed_mask is not None:
        chosen = _choose_by_hint(planes, P, valid, band, params, seed_mask, rays, K, s, name)
    else:
        cands = [pl for pl in planes if pl.verdict == "candidate"]
        if not cands:
            reasons = "; ".join(f"plane n={np.round(pl.n, 2).tolist()} d={pl.d:.2f} m: {pl.verdict}"
                                for pl in sorted(planes, key=lambda q: -q.pixels)[:4])
            raise NoDeskError(f"no desk among {len(planes)} planes ({reasons})", name)
        chosen = max(cands, key=lambda q: q.score)
        chosen.verdict = "desk"
    color = getattr(frame, "color", None)
    color = np.asarray(color) if color is not None and np.asarray(color).ndim == 3 else None
    return _build_desk(name, chosen, planes, P, rays, valid, band, params, K, s, hint_pixel, color)


def _choose_by_hint(planes, P, valid, band, params, seed_mask, rays, K, s, name) -> _Plane:
    """The plane whose support region contains the hint pixel (the nearest to its depth if several).

    Where none of the extracted planes reaches the hint, planes are fitted to the depth around it.
    The floor and size tests do not apply; the plane must still face up (``max_tilt_deg``).
    """

    def pick(cands) -> _Plane | None:
        best, best_key = None, None
        for n0, d0 in cands:
            res = _refine(P, valid, band, n0, d0, params, seed_mask=seed_mask)
            if res is None:
                continue
            n, d, comp, inl = res
            if not (comp & seed_mask).any():
                continue
            near = seed_mask & valid
            resid = float(np.median(np.abs(P[near] @ n + d) / band[near])) if near.any() else 0.0
            cand = _Plane(n, d, comp, inl)
            _describe(cand, P, rays, valid, params, K, s)
            key = (resid > 1.0, -cand.pixels)
            if best is None or key < best_key:
                best, best_key = cand, key
        return best

    best = pick([(pl.n, pl.d) for pl in planes if pl.d > 0])
    if best is None:
        vs, us = np.nonzero(seed_mask)
        r = 4 * max(1, params.hint_radius_px // s)
        window = np.zeros_like(valid)
        window[max(0, vs.min() - r): vs.max() + r + 1, max(0, us.min() - r): us.max() + r + 1] = True
        local = dataclasses.replace(params, max_planes=3, min_plane_pixels=min(params.min_plane_pixels, 50))
        best = pick(_hypotheses(P, valid & window, band, local, np.random.default_rng(params.seed)))
    if best is None:
        raise NoDeskError("no plane found at the hint pixel (no depth there?)", name)
    if best.tilt_deg > params.max_tilt_deg:
        raise NoDeskError(f"the plane at the hint pixel is not horizontal ({best.tilt_deg:.0f} deg from up)",
                          name)
    best.verdict = "desk (hint)"
    planes.append(best)
    return best


def _polygon_from_mask(mask: np.ndarray, n, d, R_dc, o_c, K: Intrinsics, s: int,
                       params: DeskParams) -> Polygon | MultiPolygon:
    """Contours of a region (analysed-pixel mask) -> polygon(s) with holes in desk xy (metres)."""
    m = mask.astype(np.uint8)
    contours, hier = cv2.findContours(m, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return Polygon()

    def to_xy(cnt: np.ndarray) -> np.ndarray:
        c = cv2.approxPolyDP(cnt, params.polygon_epsilon_px, True).reshape(-1, 2).astype(float) * s
        rays = np.stack([(c[:, 0] - K.cx) / K.fx, (c[:, 1] - K.cy) / K.fy, np.ones(len(c))], axis=1)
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


def _join_components(pl: _Plane, P, valid, band, params: DeskParams, R_cd, o,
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
    k, lab, stats = _components(inl, params.close_px)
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


def _build_desk(name, pl: _Plane, planes, P, rays, valid, band, params: DeskParams, K: Intrinsics, s,
                hint_pixel, color: np.ndarray | None) -> Desk:
    n, d = pl.n, pl.d
    # Desk frame axes: z = n, x = camera x projected onto the plane, y = z x x.
    ex = np.array([1.0, 0.0, 0.0])
    x = ex - (ex @ n) * n
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 0.0, 1.0]) - n[2] * n
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    R_cd = np.stack([x, y, n], axis=1)          # desk axes in camera frame
    c = P[pl.inliers].mean(axis=0)
    o = c - (c @ n + d) * n                     # provisional origin on the plane
    lab_img = None
    if color is not None:
        lab_img = cv2.cvtColor(np.ascontiguousarray(color[::s, ::s]), cv2.COLOR_RGB2LAB).astype(np.float32)
    region = _join_components(pl, P, valid, band, params, R_cd, o, lab_img)
    sel = region & valid & (np.abs(P @ n + d) < band)
    support = _polygon_from_mask(region, n, d, R_cd.T, o, K, s, params)
    if support.is_empty:
        raise NoDeskError("the desk's support region is empty", name)
    resid = (P[sel] @ n + d)
    obstacles = _obstacles(P, rays, valid, band, n, d, R_cd, o, support, params)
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


def _obstacles(P, rays, valid, band, n, d, R_cd, o, support, params: DeskParams) -> list[Obstacle]:
    """Things standing on the desk: points above the plane over the support outline, as boxes.

    Points are grouped as surfaces in the image (neighbours whose depths differ by under
    ``obstacle_step_m`` + 2 % of the depth join), so separate things stay separate boxes.
    """
    h = P @ n + d
    cand = valid & (h > band + params.obstacle_min_height_m) & (h < params.obstacle_max_height_m)
    if cand.sum() < params.obstacle_min_points:
        return []
    q = (P - o) @ R_cd                                # desk frame, (h, w, 3)
    # The outline: the support's convex hull (things at the edge cut notches into the support).
    outline = support.convex_hull.buffer(params.obstacle_margin_m)
    qc = q[cand]
    inside = np.zeros(cand.shape, bool)
    inside[cand] = shapely.contains_xy(outline, qc[:, 0], qc[:, 1])
    cand &= inside
    npts = int(cand.sum())
    if npts < params.obstacle_min_points:
        return []
    idx = np.full(cand.shape, -1, np.int64)
    idx[cand] = np.arange(npts)
    z = P[..., 2]
    tol = params.obstacle_step_m + 0.02 * z
    rows, cols = [], []
    for a, b in (((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
                 ((slice(None, -1), slice(None)), (slice(1, None), slice(None)))):
        m = cand[a] & cand[b] & (np.abs(z[a] - z[b]) < np.minimum(tol[a], tol[b]))
        rows.append(idx[a][m])
        cols.append(idx[b][m])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(npts, npts))
    k, labels = connected_components(graph, directed=False)

    xy = q[cand][:, :2]
    hh = h[cand]
    r = rays[cand]
    den = r @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(den < -1e-6, -d / den, np.nan)
    shadow = ((r * t[:, None] - o) @ R_cd)[:, :2]    # where each point's ray meets the desk
    out: list[Obstacle] = []
    counts = np.bincount(labels, minlength=k)
    for cid in np.nonzero(counts >= params.obstacle_min_points)[0]:
        m = labels == cid
        sh = shadow[m]
        ok = np.all(np.isfinite(sh), axis=1)
        out += _boxes(xy[m], sh[ok], hh[m], params)
    out.sort(key=lambda o_: -o_.n_points)
    return out


def _fill(points: np.ndarray, rect_area: float, cell: float) -> float:
    """Fraction of a rectangle's area covered by the grid cells (side ``cell``) the points occupy."""
    ij = np.floor(points / cell).astype(np.int64)
    ij -= ij.min(axis=0)
    cells = len(np.unique(ij[:, 0] * (int(ij[:, 1].max()) + 1) + ij[:, 1]))
    return min(1.0, cells * cell * cell / max(rect_area, cell * cell))


def _boxes(foot: np.ndarray, shadow: np.ndarray, heights: np.ndarray, params: DeskParams,
           depth: int = 0) -> list[Obstacle]:
    """Boxes for one group of points standing on the desk (desk xy ``foot``, their heights).

    The footprint grows into the hidden region behind the thing (``shadow``: where the points'
    rays meet the desk) by at most the thing's width; points that fill their rectangle poorly
    (two things touching, an L shape) are split in two (k-means), up to three times.
    """
    cell = params.obstacle_cell_m
    foot = foot.astype(np.float32)
    (_, _), (w0, h0), _ = cv2.minAreaRect(foot)
    reach = float(np.clip(min(w0, h0), cell, params.obstacle_max_reach_m))
    sh = shadow.astype(np.float32)
    if len(sh):
        dist, _ = cKDTree(foot).query(sh, k=1)
        sh = sh[dist <= reach]
    allp = np.concatenate([foot, sh]) if len(sh) else foot
    rect = cv2.minAreaRect(allp)
    (cx, cy), (w1, h1), ang = rect
    if (depth < 3 and len(foot) >= 4 * params.obstacle_min_points
            and w0 * h0 > 4 * cell * cell and _fill(foot, w0 * h0, 2 * cell) < params.obstacle_min_fill):
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-4)
        cv2.setRNGSeed(params.seed)
        _, lab, centres = cv2.kmeans(foot, 2, None, crit, 3, cv2.KMEANS_PP_CENTERS)
        lab = lab.ravel()
        if min(np.bincount(lab, minlength=2)) >= params.obstacle_min_points:
            sl = (np.argmin(((shadow[:, None, :] - centres[None]) ** 2).sum(-1), axis=1)
                  if len(shadow) else np.zeros(0, int))
            return [b for i in range(2)
                    for b in _boxes(foot[lab == i], shadow[sl == i], heights[lab == i], params, depth + 1)]
    height = float(np.percentile(heights, 98))
    return [Obstacle((float(cx), float(cy)), (max(float(w1), cell), max(float(h1), cell)),
                     float(np.radians(ang)), height, len(foot))]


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
