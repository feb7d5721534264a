"""The desk's data types and their JSON: :class:`DeskParams` (the analysis parameters, part of the
cache key), :class:`Desk` (a found desk: plane, desk frame, support region, obstacles, why it was
taken) and :class:`NoDeskError`. Documented and imported as ``samert.desk.Desk`` etc.; they live
here so that the analysis modules (:mod:`samert.desk_choice`, :mod:`samert.support`) can use them
without an import cycle. Frames and units: see :mod:`samert.desk`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.ops import unary_union

from reart_data.camera import Intrinsics
from reart_data.errors import InputError
from reart_data.transforms import apply, invert

from .obstacles import Obstacle
from .regions import sample_in_region

DESK_FORMAT = "samert.desk/1"


class NoDeskError(InputError):
    """The frame has valid depth but no plane that passes as a desk, or the best is doubtful (the
    reason says why). ``details``: the rule that decided and the refused plane's measures, if any."""

    def __init__(self, what: str, where=None, details: dict | None = None):
        super().__init__(what, where)
        self.details = dict(details or {})


@dataclass(frozen=True)
class DeskParams:
    """Parameters of :func:`find_desk` (metres, degrees). Part of the analysis cache key."""

    stride: int = 2                      # analyse every stride-th pixel in u and v
    min_depth_m: float = 0.05            # depth readings outside [min, max] are ignored
    max_depth_m: float = 6.0
    ransac_iterations: int = 300         # plane hypotheses per extracted plane
    ransac_sample: int = 6000            # pixels each hypothesis is scored on
    ransac_window_px: int = 12           # a hypothesis' three pixels lie this close (analysed px)
    max_planes: int = 10
    min_plane_pixels: int = 300          # stop extracting planes below this many analysed pixels
    inlier_base_m: float = 0.008         # refined inlier band |n.x + d| < base + per_m2 * z^2
    inlier_per_m2: float = 0.004         # (wide: real depth of a flat desk bends by ~1 cm)
    up: tuple[float, float, float] | None = None  # camera-frame up (against gravity); None: the
                                         # frame's own up, else estimated from the planes
    look_down_deg: float = 35.0          # image prior for up = image -y tilted towards the camera by this
    max_tilt_deg: float = 45.0           # the prior backs an up within this of it
    off_prior_weight: float = 0.35       # weight of an up hypothesis the prior does not back
    level_tilt_deg: float = 15.0         # a support's normal lies within this of up (given or estimated)
    max_grazing_deg: float = 80.0        # a pixel's footprint counts as at most this incidence angle
    max_rms_band: float = 0.5            # credible: RMS residual at most this fraction of the band ...
    min_fill: float = 0.5                # ... inliers fill at least this much of their region ...
    border_px: int = 12                  # ... and at most max_border_fraction of them lie within
    max_border_fraction: float = 0.6     # border_px (full-resolution pixels) of the image edge
    min_desk_distance_m: float = 0.2     # a desk nearer to the camera than this is refused (units?)
    min_confidence: float = 0.5          # a desk less confident than this is refused
    min_camera_height_m: float = 0.05    # a floor witness lies at least this far below the camera
    max_camera_height_m: float = 2.0     # a desk lies at most this far below the camera ...
    max_range_m: float = 3.5             # ... and its inliers' centroid within this of it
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
    def from_dict(cls, d: dict, base: DeskParams | None = None) -> DeskParams:
        """Parameters from a mapping of field names (the rest from ``base`` or the defaults);
        unknown names and values of the wrong type are an :class:`InputError` naming the field."""
        import difflib

        if not isinstance(d, dict):
            raise InputError(f"desk parameters must be a mapping, got {type(d).__name__}")
        base = base or cls()
        kw = {}
        for k, v in d.items():
            if k not in {f.name for f in dataclasses.fields(cls)}:
                close = difflib.get_close_matches(str(k), [f.name for f in dataclasses.fields(cls)], n=1)
                raise InputError(f"unknown desk parameter {k!r}" + (f" (did you mean {close[0]!r}?)" if close
                                                                     else ""))
            kw[k] = _param_value(k, v, getattr(cls(), k))
        return dataclasses.replace(base, **kw)

    def key(self) -> str:
        """Stable hash of the parameters (hex)."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]


def _param_value(name: str, v, default):
    """A desk parameter's value checked against the type of its default (tuples from lists)."""
    def num(x) -> bool:
        return isinstance(x, int | float) and not isinstance(x, bool) and np.isfinite(x)

    if name == "up":
        if v is None:
            return None
        if (not isinstance(v, list | tuple) or len(v) != 3 or not all(num(x) for x in v)
                or np.linalg.norm(np.asarray(v, float)) < 1e-9):
            raise InputError(f"desk parameter 'up' must be null or three numbers (camera frame), got {v!r}")
        return tuple(float(x) for x in v)
    if isinstance(default, tuple):
        if not isinstance(v, list | tuple) or len(v) != len(default) or not all(num(x) for x in v):
            raise InputError(f"desk parameter {name!r} must be {len(default)} numbers, got {v!r}")
        return tuple(float(x) for x in v)
    if isinstance(default, int):
        if isinstance(v, bool) or not isinstance(v, int):
            raise InputError(f"desk parameter {name!r} must be an integer, got {v!r}")
        return v
    if not num(v):
        raise InputError(f"desk parameter {name!r} must be a number, got {v!r}")
    return float(v)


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
    confidence: float = 1.0              # in [0, 1]: the least of the factors in ``reasons``
    reasons: list[str] = field(default_factory=list)
    rule: str = ""                       # what decided: the hint pixel, or the largest level surface (up from ...)
    up: np.ndarray | None = None         # (3,) the up the frame was judged against (camera frame)
    up_source: str = ""                  # parameter | frame | planes | prior | hint
    tilt_deg: float = 0.0                # the desk normal against that up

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
        rays = K.backproject_pixels(uv, np.ones(len(uv)))  # z = 1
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
            "confidence": float(self.confidence), "reasons": list(self.reasons), "rule": self.rule,
            "up": None if self.up is None else [float(v) for v in self.up], "up_source": self.up_source,
            "tilt_deg": float(self.tilt_deg),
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
            confidence=float(d.get("confidence", 1.0)), reasons=list(d.get("reasons", [])),
            rule=str(d.get("rule", "")), up=None if d.get("up") is None else np.asarray(d["up"], dtype=float),
            up_source=str(d.get("up_source", "")), tilt_deg=float(d.get("tilt_deg", 0.0)),
        )


def _support_from(polys: list[dict]) -> Polygon | MultiPolygon:
    parts = [Polygon(p["exterior"], p.get("holes", [])) for p in polys]
    if not parts:
        return Polygon()
    return parts[0] if len(parts) == 1 else MultiPolygon(parts)
