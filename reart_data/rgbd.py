"""RGB-D frames: one in-memory type, loaders for public capture layouts, and our own layout.

An :class:`RGBDFrame` holds colour ``(H, W, 3) uint8`` RGB, depth ``(H, W) float32`` metres along
the camera z axis (NaN = no reading, never 0 m), both in the pixel grid of one pinhole camera
(:class:`~reart_data.camera.Intrinsics`, OpenCV frame: x right, y down, z forward).

Layouts (``LAYOUTS``; encodings, units and intrinsics sources are in ``docs/formats.md``):

``reart``  ours: a folder per frame (``color.png``, ``depth.png``, optional ``depth.exr``, ``frame.json``)
``ucn``    UnseenObjectClustering: ``NNNNNN-color.png`` / ``NNNNNN-depth.png`` (mm) + ``camera_params.json``
``ycbv``   YCB-Video: same names, depth / 10000 = metres, ``camera_LOV.json``
``tum``    TUM RGB-D: depth / 5000 = metres; default intrinsics TUM freiburg1
``nyu``    NYU Depth v2 raw: little-endian 11-bit Kinect disparity PGM, registered to the colour camera
``sun``    SUN RGB-D: bit-rotated uint16 mm; default intrinsics Kinect (525, 525, 319.5, 239.5)

Frames are named by a ``path`` (what :func:`list_frames` returns): the frame folder for ``reart``,
the depth file for the other layouts, whose colour file is the sibling with ``depth`` replaced by
``color`` (or ``rgb``) in its name. Any pair can also be given explicitly:
``load_frame(layout="tum", depth_path=..., color_path=..., intrinsics=...)``.
"""

from __future__ import annotations

import fnmatch
import json
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from . import image_io
from .camera import Intrinsics, load_intrinsics
from .errors import InputError
from .io import atomic_folder

log = logging.getLogger(__name__)

FRAME_JSON = "frame.json"
FRAME_FORMAT = "reart-rgbd-frame"
FRAME_VERSION = 1

# Published default intrinsics (640x480).
TUM_FR1 = Intrinsics(517.3, 516.5, 318.6, 255.3, 640, 480)  # TUM RGB-D freiburg1 colour camera
KINECT_DEFAULT = Intrinsics(525.0, 525.0, 319.5, 239.5, 640, 480)  # the common Kinect v1 default


# ------------------------------------------------------------------------------ NYU calibration
@dataclass(frozen=True)
class NYUCalibration:
    """Kinect v1 depth/colour calibration of the NYU Depth v2 toolbox (``camera_params.m``, RGBDemo).

    Pixels in the OpenCV convention (RGBDemo calibrates with OpenCV); distortion ``(k1, k2, p1, p2, k3)``;
    ``T_color_depth`` maps depth-camera points (metres) to the colour camera. Disparity to metres:
    ``z = depth_param1 / (depth_param2 - raw)``.
    """

    depth: Intrinsics
    depth_dist: tuple[float, ...]
    color: Intrinsics
    color_dist: tuple[float, ...]
    T_color_depth: np.ndarray = field(repr=False)
    depth_param1: float = 351.3
    depth_param2: float = 1092.5
    max_depth: float = 10.0  # toolbox maxDepth; farther readings are dropped (NaN), not clamped
    no_reading: int = 2047


def _nyu_calibration() -> NYUCalibration:
    # camera_params.m writes R = inv(reshape(-v, 3, 3)') with v the nine numbers below, i.e.
    # R_tb = -inv(A) for A = v read row-major, and depth_world2rgb_world.m applies
    # p_rgb = R_tb p_d + [t_x; t_z; t_y] (the toolbox's t_y / t_z names are swapped, the vector
    # order is what counts). -(R_tb p + T_tb) projects to the same pixel, so the rigid transform
    # is R = inv(A), t = -T_tb (colour camera ~2.5 cm to +x of the IR camera).
    A = np.array([
        [9.9997798940829263e-01, 5.0518419386157446e-03, 4.3011152014118693e-03],
        [-5.0359919480810989e-03, 9.9998051861143999e-01, -3.6879781309514218e-03],
        [-4.3196624923060242e-03, 3.6662365748484798e-03, 9.9998394948385538e-01],
    ])
    T_tb = np.array([2.5031875059141302e-02, -2.9342312935846411e-04, 6.6238747008330102e-04])
    T = np.eye(4)
    T[:3, :3] = np.linalg.inv(A)
    T[:3, 3] = -T_tb
    T.setflags(write=False)
    return NYUCalibration(
        depth=Intrinsics(5.8262448167737955e02, 5.8269103270988637e02,
                         3.1304475870804731e02, 2.3844389626620386e02, 640, 480),
        depth_dist=(-9.9897236553084481e-02, 3.9065324602765344e-01, 1.9290592870229277e-03,
                    -1.9422022475975055e-03, -5.1031725053400578e-01),
        color=Intrinsics(5.1885790117450188e02, 5.1946961112127485e02,
                         3.2558244941119034e02, 2.5373616633400465e02, 640, 480),
        color_dist=(2.0796615318809061e-01, -5.8613825163911781e-01, 7.2231363135888329e-04,
                    1.0479627195765181e-03, 4.9856986684705107e-01),
        T_color_depth=T,
    )


NYU_CALIBRATION = _nyu_calibration()


# ------------------------------------------------------------------------------------ the frame
@dataclass(eq=False)
class RGBDFrame:
    """One registered RGB-D frame.

    ``color``: (H, W, 3) uint8 RGB. ``depth``: (H, W) float32 metres along +z of the camera, NaN where
    invalid (no zeros, no negatives, no infinities). ``intrinsics``: the camera of both images, its
    size (W, H). ``name``: a short id. ``source``: JSON-serialisable provenance (layout, files, encoding).
    """

    color: np.ndarray
    depth: np.ndarray
    intrinsics: Intrinsics
    name: str = ""
    source: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = f"frame {self.name!r}" if self.name else None
        c, d, K = self.color, self.depth, self.intrinsics
        if not isinstance(K, Intrinsics):
            raise InputError(f"intrinsics must be an Intrinsics, got {type(K).__name__}", where)
        if not isinstance(c, np.ndarray) or c.dtype != np.uint8 or c.ndim != 3 or c.shape[2] != 3:
            raise InputError(f"colour must be (H, W, 3) uint8 RGB, got {_desc(c)}", where)
        if not isinstance(d, np.ndarray) or d.dtype != np.float32 or d.ndim != 2:
            raise InputError(f"depth must be (H, W) float32 metres, got {_desc(d)}", where)
        if c.shape[:2] != d.shape:
            raise InputError(f"colour is {c.shape[1]}x{c.shape[0]} but depth is {d.shape[1]}x{d.shape[0]}",
                             where)
        if (K.width, K.height) != (d.shape[1], d.shape[0]):
            raise InputError(f"intrinsics are for {K.width}x{K.height} but the images are "
                             f"{d.shape[1]}x{d.shape[0]}", where)
        bad = np.count_nonzero(~(np.isnan(d) | (np.isfinite(d) & (d > 0))))
        if bad:
            raise InputError(f"depth has {bad} pixels that are <= 0 or infinite; mark invalid pixels NaN",
                             where)
        if not isinstance(self.name, str) or not isinstance(self.source, dict):
            raise InputError("name must be a str and source a dict", where)

    @property
    def height(self) -> int:
        return self.depth.shape[0]

    @property
    def width(self) -> int:
        return self.depth.shape[1]

    @property
    def valid(self) -> np.ndarray:
        """(H, W) bool: pixels with a depth reading."""
        return ~np.isnan(self.depth)

    def points(self) -> np.ndarray:
        """(H, W, 3) float64 camera-frame points in metres (OpenCV frame); NaN where invalid."""
        return self.intrinsics.backproject(self.depth)


def _make_frame(where: Path, color: np.ndarray, depth: np.ndarray, K: Intrinsics, name: str,
                source: dict) -> RGBDFrame:
    """Build a frame from loaded files; a validation error names ``where`` (the file or folder)."""
    try:
        return RGBDFrame(color, depth, K, name, source)
    except InputError as e:
        raise InputError(e.what, where) from None


def _desc(a: object) -> str:
    return f"{a.shape} {a.dtype}" if isinstance(a, np.ndarray) else type(a).__name__


# ------------------------------------------------------------------------------- registration
@lru_cache(maxsize=8)
def _undistorted_rays(fx: float, fy: float, cx: float, cy: float, w: int, h: int,
                      dist: tuple[float, ...]) -> np.ndarray:
    """(H, W, 2) normalised (x/z, y/z) of every pixel centre of a distorted camera."""
    uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pts = np.stack([uu.ravel(), vv.ravel()], axis=-1).reshape(-1, 1, 2)
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 1e-10)
    out = cv2.undistortPoints(pts, K, np.asarray(dist, dtype=np.float64), None, None, criteria=crit)
    rays = out.reshape(h, w, 2)
    rays.setflags(write=False)
    return rays


def register_depth(depth: np.ndarray, depth_intrinsics: Intrinsics, color_intrinsics: Intrinsics,
                   T_color_depth: np.ndarray, depth_dist: tuple[float, ...] | None = None) -> np.ndarray:
    """Warp a depth image (metres, NaN invalid) from the depth camera into a colour camera.

    Each depth pixel is back-projected (undistorted with ``depth_dist`` = OpenCV ``(k1, k2, p1, p2, k3)``
    when given), moved by ``T_color_depth`` and projected with the pinhole ``color_intrinsics`` to the
    nearest pixel; where several land on one pixel the nearest wins (z-buffer). Returns ``(H_c, W_c)``
    float32 colour-camera z in metres; pixels nothing lands on stay NaN (no hole filling).
    """
    K = depth_intrinsics
    depth = np.asarray(depth)
    if depth.shape != (K.height, K.width):
        raise InputError(f"depth is {depth.shape[1]}x{depth.shape[0]} but the depth camera is "
                         f"{K.width}x{K.height}")
    if depth_dist is None:
        rays = K.pixel_rays()[..., :2]
    else:
        dist = tuple(float(x) for x in depth_dist)
        rays = _undistorted_rays(K.fx, K.fy, K.cx, K.cy, K.width, K.height, dist)
    ok = np.isfinite(depth) & (depth > 0)
    z = depth[ok].astype(np.float64)
    P = np.concatenate([rays[ok] * z[:, None], z[:, None]], axis=1)
    T = np.asarray(T_color_depth, dtype=np.float64)
    Q = P @ T[:3, :3].T + T[:3, 3]
    C = color_intrinsics
    front = Q[:, 2] > 1e-6
    Q = Q[front]
    u = np.rint(C.fx * Q[:, 0] / Q[:, 2] + C.cx)
    v = np.rint(C.fy * Q[:, 1] / Q[:, 2] + C.cy)
    inside = (u >= 0) & (u < C.width) & (v >= 0) & (v < C.height)
    flat = v[inside].astype(np.int64) * C.width + u[inside].astype(np.int64)
    zbuf = np.full(C.width * C.height, np.inf)
    np.minimum.at(zbuf, flat, Q[inside, 2])
    zbuf[np.isinf(zbuf)] = np.nan
    return zbuf.reshape(C.height, C.width).astype(np.float32)


# ------------------------------------------------------------------------------ depth decoders
def decode_sun_depth(raw: np.ndarray) -> np.ndarray:
    """SUN RGB-D uint16 (bit-rotated) -> float32 metres: ``d = (raw >> 3) | (raw << 13)`` (16 bit) / 1000."""
    r = raw.astype(np.uint32)
    mm = ((r >> 3) | (r << 13)) & 0xFFFF
    depth = mm.astype(np.float32) / np.float32(1000.0)
    depth[mm == 0] = np.nan
    return depth


def decode_nyu_disparity(raw: np.ndarray, calib: NYUCalibration = NYU_CALIBRATION) -> np.ndarray:
    """NYU raw Kinect disparity (11 bit) -> float32 metres in the depth camera; NaN for no reading.

    ``z = 351.3 / (1092.5 - raw)``; ``raw == 2047`` (no reading), raw values that give ``z <= 0`` and
    ``z > max_depth`` (10 m, the toolbox's maxDepth) are NaN.
    """
    r = raw.astype(np.float64)
    with np.errstate(divide="ignore"):
        z = calib.depth_param1 / (calib.depth_param2 - r)
    bad = (raw >= calib.no_reading) | ~(z > 0) | (z > calib.max_depth)
    z[bad] = np.nan
    return z.astype(np.float32)


def load_nyu_raw_depth(path: str | Path, calib: NYUCalibration = NYU_CALIBRATION) -> np.ndarray:
    """Read an NYU Depth v2 raw ``.pgm`` as depth-camera metres (unregistered), NaN for no reading.

    The files carry a 16-bit PGM header (which implies big-endian) but hold little-endian samples;
    Kinect disparity is 11 bit (<= 2047), which tells the two apart: little-endian is read first and a
    genuinely big-endian file is accepted too (logged); anything else is refused.
    """
    path = Path(path)
    raw = image_io.load_pgm16(path, byteorder="<")
    if raw.max(initial=0) > calib.no_reading:
        swapped = raw.byteswap()
        if swapped.max(initial=0) > calib.no_reading:
            raise InputError("not Kinect raw disparity: samples exceed 2047 in either byte order", path)
        log.info("%s: samples are big-endian (standard PGM), not the NYU little-endian", path)
        raw = swapped
    return decode_nyu_disparity(raw, calib)


# ----------------------------------------------------------------------------------- layouts
IntrinsicsArg = Intrinsics | str | Path | None


@dataclass(frozen=True)
class Layout:
    """A capture layout: how to list its frames and how to load one (see :func:`load_frame`)."""

    name: str
    description: str
    list: Callable[[Path, str | None], list[Path]]
    load: Callable[..., RGBDFrame]


def _resolve_intrinsics(intrinsics: IntrinsicsArg) -> Intrinsics | None:
    if intrinsics is None or isinstance(intrinsics, Intrinsics):
        return intrinsics
    if isinstance(intrinsics, (str, Path)):
        return load_intrinsics(intrinsics)
    raise InputError(f"intrinsics must be an Intrinsics or a path to an intrinsics JSON, "
                     f"got {type(intrinsics).__name__}")


def _swap_token(name: str, tokens: tuple[str, ...], new: str) -> str | None:
    low = name.lower()
    best = max((low.rfind(t), t) for t in tokens)
    if best[0] < 0:
        return None
    i, t = best
    return name[:i] + new + name[i + len(t):]


def _frame_name(depth_path: Path) -> str:
    stem = depth_path.stem
    i = stem.lower().rfind("depth")
    name = (stem[:i] + stem[i + 5:]).strip("-_. ") if i >= 0 else stem
    return name or stem


def _pair(path: str | Path | None, color_path: str | Path | None, depth_path: str | Path | None,
          depth_suffix: str, layout: str) -> tuple[Path, Path]:
    """(colour file, depth file) from a frame path or explicit paths; both must exist."""
    if path is not None and (color_path is not None or depth_path is not None):
        raise InputError(f"layout {layout!r}: give either a frame path or color_path/depth_path, not both",
                         path)
    if path is None and depth_path is None:
        raise InputError(f"layout {layout!r}: need a frame path or depth_path")
    if path is not None:
        p = Path(path)
        stem_c = _swap_token(p.stem, ("color", "rgb"), "depth")
        if "depth" in p.stem.lower():
            depth_path = p
        elif stem_c is not None:
            depth_path, color_path = p.with_name(stem_c + depth_suffix), p
        else:
            raise InputError("cannot tell colour from depth by the name (no 'depth'/'color' in it); "
                             "pass depth_path= and color_path=", p)
    depth_path = Path(depth_path)
    if not depth_path.is_file():
        raise InputError("depth file does not exist", depth_path)
    if color_path is None:
        stem = _swap_token(depth_path.stem, ("depth",), "color")
        stems = [] if stem is None else [stem, stem.replace("color", "rgb")]
        cands = [depth_path.with_name(s + x) for s in stems for x in image_io.COLOR_SUFFIXES]
        found = [c for c in cands if c.is_file()]
        if not found:
            raise InputError("no colour image beside this depth file (looked for "
                             f"{', '.join(sorted({c.name for c in cands})) or 'a *color* name'}); "
                             "pass color_path=", depth_path)
        color_path = found[0]
    color_path = Path(color_path)
    if not color_path.is_file():
        raise InputError("colour file does not exist", color_path)
    return color_path, depth_path


def _list_pairs(default_glob: str) -> Callable[[Path, str | None], list[Path]]:
    def list_(folder: Path, pattern: str | None) -> list[Path]:
        return sorted(p for p in folder.glob(default_glob)
                      if p.is_file() and (pattern is None or fnmatch.fnmatch(p.name, pattern)))
    return list_


def _file_layout(name: str, description: str, depth_glob: str, depth_suffix: str,
                 read_depth: Callable[[Path], np.ndarray], encoding: str,
                 default_intrinsics: Callable[[Path], tuple[Intrinsics, str]]) -> Layout:
    """A layout of colour/depth file pairs whose colour is already registered to the depth."""

    def load(path: str | Path | None = None, *, color_path: str | Path | None = None,
             depth_path: str | Path | None = None, intrinsics: IntrinsicsArg = None,
             name: str | None = None) -> RGBDFrame:
        cpath, dpath = _pair(path, color_path, depth_path, depth_suffix, layout_name)
        K = _resolve_intrinsics(intrinsics)
        if K is None:
            K, K_from = default_intrinsics(dpath)
        else:
            K_from = str(intrinsics) if isinstance(intrinsics, (str, Path)) else "given"
        color = image_io.load_color(cpath)
        depth = read_depth(dpath)
        source = {"layout": layout_name, "color": str(cpath), "depth": str(dpath),
                  "depth_encoding": encoding, "intrinsics": K_from}
        return _make_frame(dpath, color, depth, K, name or _frame_name(dpath), source)

    layout_name = name
    return Layout(name, description, _list_pairs(depth_glob), load)


def _json_beside(filename: str) -> Callable[[Path], tuple[Intrinsics, str]]:
    def find(depth_path: Path) -> tuple[Intrinsics, str]:
        p = depth_path.parent / filename
        if not p.is_file():
            raise InputError(f"no {filename} beside the frame and no intrinsics given", depth_path)
        return load_intrinsics(p), str(p)
    return find


def _constant(K: Intrinsics, label: str) -> Callable[[Path], tuple[Intrinsics, str]]:
    return lambda _p: (K, label)


def _load_nyu(path: str | Path | None = None, *, color_path: str | Path | None = None,
              depth_path: str | Path | None = None, intrinsics: IntrinsicsArg = None,
              name: str | None = None) -> RGBDFrame:
    """NYU raw: disparity -> metres -> registered into the undistorted colour camera (toolbox calibration)."""
    if intrinsics is not None:
        raise InputError("layout 'nyu' registers depth with the NYU toolbox calibration; "
                         "intrinsics cannot be overridden", path or depth_path)
    cal = NYU_CALIBRATION
    cpath, dpath = _pair(path, color_path, depth_path, ".pgm", "nyu")
    depth_d = load_nyu_raw_depth(dpath, cal)
    if depth_d.shape != (cal.depth.height, cal.depth.width):
        raise InputError(f"NYU raw depth must be 640x480, got {depth_d.shape[1]}x{depth_d.shape[0]}", dpath)
    color = image_io.load_color(cpath)
    if color.shape[:2] != (cal.color.height, cal.color.width):
        raise InputError(f"NYU colour must be 640x480, got {color.shape[1]}x{color.shape[0]}", cpath)
    Kc = cal.color.K
    color = cv2.undistort(color, Kc, np.asarray(cal.color_dist), None, Kc)
    depth = register_depth(depth_d, cal.depth, cal.color, cal.T_color_depth, cal.depth_dist)
    source = {"layout": "nyu", "color": str(cpath), "depth": str(dpath),
              "depth_encoding": "Kinect disparity, little-endian PGM; m = 351.3 / (1092.5 - raw); "
                                "2047 = none",
              "intrinsics": "NYU toolbox camera_params.m (colour camera)",
              "registered": "depth warped into the colour camera (toolbox calibration, z-buffer)",
              "color_undistorted": True}
    return _make_frame(dpath, color, depth, cal.color, name or _frame_name(dpath), source)


# ------------------------------------------------------------------------------- our layout
def _list_reart(folder: Path, pattern: str | None) -> list[Path]:
    return sorted(p.parent for p in folder.glob(f"{pattern or '*'}/{FRAME_JSON}") if p.is_file())


def _load_reart(path: str | Path | None = None, *, color_path: str | Path | None = None,
                depth_path: str | Path | None = None, intrinsics: IntrinsicsArg = None,
                name: str | None = None) -> RGBDFrame:
    if path is None or color_path is not None or depth_path is not None or intrinsics is not None:
        raise InputError("layout 'reart' takes only the frame folder (its frame.json names the rest)",
                         path or depth_path)
    folder = Path(path)
    meta_path = folder / FRAME_JSON
    if not meta_path.is_file():
        raise InputError(f"not a reart frame folder (no {FRAME_JSON})", folder)
    try:
        meta = json.loads(meta_path.read_text())
        if meta.get("format") != FRAME_FORMAT:
            raise InputError(f"format is {meta.get('format')!r}, expected {FRAME_FORMAT!r}", meta_path)
        if int(meta.get("version", 0)) > FRAME_VERSION:
            raise InputError(f"version {meta['version']} is newer than this reader ({FRAME_VERSION})",
                             meta_path)
        k = meta["intrinsics"]
        K = Intrinsics(float(k["fx"]), float(k["fy"]), float(k["cx"]), float(k["cy"]),
                       int(k["width"]), int(k["height"]))
        scale = float(meta["depth_scale"])
        color_file, depth_file, exr_file = meta["color"], meta["depth"], meta.get("depth_exr")
        source = dict(meta.get("source") or {})
        frame_name = str(meta.get("name", folder.name))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"not valid JSON ({e})", meta_path) from None
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise InputError(f"missing or bad field ({e!r})", meta_path) from None
    color = image_io.load_color(folder / color_file)
    if exr_file:
        depth = image_io.load_exr(folder / exr_file)
        if depth.ndim != 2:
            raise InputError(f"depth EXR must have one channel, got shape {depth.shape}", folder / exr_file)
    else:
        depth = image_io.load_depth_png(folder / depth_file, scale)
    return _make_frame(folder, color, depth, K, name or frame_name, source)


def save_frame(folder: str | Path, frame: RGBDFrame, *, depth_scale: float = 0.001, exr: bool = False,
               overwrite: bool = False) -> Path:
    """Write ``frame`` as a ``reart`` frame folder; the folder appears complete or not at all.

    Files: ``color.png``, ``depth.png`` (uint16, ``depth_scale`` metres per unit, default mm; 0 = none),
    ``depth.exr`` when ``exr`` (float32 metres, NaN = none; exact, and preferred by :func:`load_frame`),
    ``frame.json`` (intrinsics, depth_scale, name, source). Written into a temporary sibling folder that
    is then renamed; an existing ``folder`` is an error unless ``overwrite``. Returns the folder.
    """
    folder = Path(folder)
    if not isinstance(frame, RGBDFrame):
        raise InputError(f"expected an RGBDFrame, got {type(frame).__name__}", folder)
    if folder.exists() and not overwrite:
        raise InputError("already exists (pass overwrite=True to replace it)", folder)
    meta = {"format": FRAME_FORMAT, "version": FRAME_VERSION, "name": frame.name,
            "intrinsics": frame.intrinsics.to_dict(), "depth_scale": depth_scale,
            "color": "color.png", "depth": "depth.png", "depth_exr": "depth.exr" if exr else None,
            "source": frame.source}
    try:
        text = json.dumps(meta, indent=2, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise InputError(f"frame source is not JSON-serialisable ({e})", folder) from None
    with atomic_folder(folder) as tmp:
        image_io.save_color(tmp / "color.png", frame.color)
        image_io.save_depth_png(tmp / "depth.png", frame.depth, depth_scale)
        if exr:
            image_io.save_exr(tmp / "depth.exr", frame.depth)
        (tmp / FRAME_JSON).write_text(text)
    return folder


# ---------------------------------------------------------------------------------- registry
def _read_tum(p: Path) -> np.ndarray:
    return image_io.load_depth_png(p, 1.0 / 5000.0)


LAYOUTS: dict[str, Layout] = {
    "reart": Layout("reart", "ours: frame folder with color.png, depth.png (+ depth.exr), frame.json",
                    _list_reart, _load_reart),
    "ucn": _file_layout("ucn", "UnseenObjectClustering: NNNNNN-color.png, NNNNNN-depth.png (mm), "
                        "camera_params.json", "*-depth.png", ".png",
                        lambda p: image_io.load_depth_png(p, 0.001), "uint16 PNG, millimetres, 0 = none",
                        _json_beside("camera_params.json")),
    "ycbv": _file_layout("ycbv", "YCB-Video: NNNNNN-color.png, NNNNNN-depth.png (1e-4 m), camera_LOV.json",
                         "*-depth.png", ".png", lambda p: image_io.load_depth_png(p, 1e-4),
                         "uint16 PNG, 0.1 mm (depth / 10000 = m), 0 = none", _json_beside("camera_LOV.json")),
    "tum": _file_layout("tum", "TUM RGB-D: colour PNG, depth PNG / 5000 = m; default K TUM freiburg1",
                        "*depth*.png", ".png", _read_tum, "uint16 PNG, depth / 5000 = m, 0 = none",
                        _constant(TUM_FR1, "default: TUM RGB-D freiburg1 (517.3, 516.5, 318.6, 255.3)")),
    "nyu": Layout("nyu", "NYU Depth v2 raw: little-endian Kinect disparity PGM + PPM, registered here",
                  _list_pairs("*depth*.pgm"), _load_nyu),
    "sun": _file_layout("sun", "SUN RGB-D: colour JPG/PNG, bit-rotated uint16 mm depth; default K Kinect 525",
                        "*depth*.png", ".png", lambda p: decode_sun_depth(image_io.load_uint16_png(p)),
                        "uint16 PNG, bit-rotated: ((raw >> 3) | (raw << 13)) & 0xFFFF mm",
                        _constant(KINECT_DEFAULT, "default: Kinect (525, 525, 319.5, 239.5)")),
}


def _layout(layout: str) -> Layout:
    try:
        return LAYOUTS[layout]
    except (KeyError, TypeError):
        raise InputError(f"unknown layout {layout!r} (known: {', '.join(LAYOUTS)})") from None


def load_frame(path: str | Path | None = None, layout: str = "reart", *, color_path: str | Path | None = None,
               depth_path: str | Path | None = None, intrinsics: IntrinsicsArg = None,
               name: str | None = None) -> RGBDFrame:
    """Load one frame of ``layout`` (a key of ``LAYOUTS``) as an :class:`RGBDFrame`.

    ``path`` names the frame as :func:`list_frames` does: the frame folder (``reart``) or either file
    of the pair (other layouts; the partner is found by swapping ``depth`` <-> ``color``/``rgb`` in the
    name). Or give ``depth_path`` (and ``color_path``) explicitly. ``intrinsics`` (an
    :class:`Intrinsics` or an intrinsics JSON path) overrides the layout's source (not for ``reart``,
    whose frame.json holds them, nor ``nyu``, registered with its fixed calibration). ``name``
    overrides the frame name.
    """
    return _layout(layout).load(path, color_path=color_path, depth_path=depth_path,
                                intrinsics=intrinsics, name=name)


def list_frames(folder: str | Path, layout: str, pattern: str | None = None) -> list[Path]:
    """The frames of a capture folder, sorted, as paths :func:`load_frame` accepts.

    ``reart``: subfolders holding a frame.json; others: depth files matching the layout's glob
    (``*-depth.png`` for ucn/ycbv, ``*depth*.png`` for tum/sun, ``*depth*.pgm`` for nyu). ``pattern``
    (fnmatch) further filters the names, e.g. ``"TUM_*"`` where layouts share a folder.
    """
    folder = Path(folder)
    lay = _layout(layout)
    if not folder.is_dir():
        what = "capture folder does not exist" if not folder.exists() else "is not a folder"
        raise InputError(what, folder)
    return lay.list(folder, pattern)


__all__ = [
    "FRAME_JSON", "KINECT_DEFAULT", "LAYOUTS", "Layout", "NYUCalibration", "NYU_CALIBRATION", "RGBDFrame",
    "TUM_FR1", "decode_nyu_disparity", "decode_sun_depth", "list_frames", "load_frame",
    "load_nyu_raw_depth", "register_depth", "save_frame",
]

