"""Pinhole intrinsics in the OpenCV convention, and their JSON layouts.

Pixel convention (OpenCV): the centre of the pixel in column ``u`` and row ``v`` (0-based, row 0
at the top) has continuous image coordinates ``(u, v)``. A camera-frame point ``(x, y, z)``
(metres, x right, y down, z forward) projects to ``u = fx x / z + cx``, ``v = fy y / z + cy``.
OpenGL's raster puts pixel centres at half-integers, so its projection uses ``cx + 0.5``; pyrender's
``IntrinsicsCamera(cx, cy)`` therefore equals OpenCV ``(cx - 0.5, cy - 0.5)``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from .errors import InputError


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole camera: focal lengths and principal point in pixels, image size in pixels."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        vals = (self.fx, self.fy, self.cx, self.cy)
        if not all(np.isfinite(v) for v in vals) or self.fx <= 0 or self.fy <= 0:
            raise InputError(f"bad intrinsics fx={self.fx} fy={self.fy} cx={self.cx} cy={self.cy}")
        if self.width <= 0 or self.height <= 0:
            raise InputError(f"bad image size {self.width}x{self.height}")

    @classmethod
    def from_K(cls, K: np.ndarray, width: int, height: int) -> Intrinsics:
        """From a 3x3 camera matrix (pixels) and the image size."""
        K = np.asarray(K, dtype=float).reshape(3, 3)
        return cls(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), int(width), int(height))

    @cached_property
    def K(self) -> np.ndarray:
        """3x3 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return (self.width, self.height)

    def scaled(self, factor: float) -> Intrinsics:
        """The same camera for an image resized by ``factor`` (pixel-centre convention kept)."""
        f = float(factor)
        return Intrinsics(
            self.fx * f, self.fy * f, (self.cx + 0.5) * f - 0.5, (self.cy + 0.5) * f - 0.5,
            int(round(self.width * f)), int(round(self.height * f)),
        )

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """(..., 3) camera-frame points (metres) -> (..., 2) pixel coordinates (u, v)."""
        p = np.asarray(points_cam, dtype=float)
        z = p[..., 2]
        return np.stack([self.fx * p[..., 0] / z + self.cx, self.fy * p[..., 1] / z + self.cy], axis=-1)

    def pixel_rays(self) -> np.ndarray:
        """(H, W, 3) camera-frame rays through each pixel centre, scaled to z = 1."""
        u = np.arange(self.width, dtype=np.float64)
        v = np.arange(self.height, dtype=np.float64)
        uu, vv = np.meshgrid(u, v)
        return np.stack([(uu - self.cx) / self.fx, (vv - self.cy) / self.fy, np.ones_like(uu)], axis=-1)

    def backproject(self, depth: np.ndarray) -> np.ndarray:
        """(H, W) depth along z (metres; NaN where invalid) -> (H, W, 3) camera-frame points."""
        depth = np.asarray(depth, dtype=np.float64)
        if depth.shape != (self.height, self.width):
            raise InputError(f"depth is {depth.shape[::-1]} but the camera is {self.width}x{self.height}")
        # pixel_rays() * depth, written into one array (the same values, ~10x less time and memory)
        out = np.empty((self.height, self.width, 3))
        np.multiply(((np.arange(self.width, dtype=np.float64) - self.cx) / self.fx)[None, :], depth, out=out[..., 0])
        np.multiply(((np.arange(self.height, dtype=np.float64) - self.cy) / self.fy)[:, None], depth, out=out[..., 1])
        out[..., 2] = depth
        return out

    def backproject_pixels(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """(N, 2) pixel coordinates and (N,) depths (metres) -> (N, 3) camera-frame points."""
        uv = np.asarray(uv, dtype=float)
        z = np.asarray(depth, dtype=float)
        return np.stack([(uv[:, 0] - self.cx) / self.fx * z, (uv[:, 1] - self.cy) / self.fy * z, z], axis=-1)

    def gl_projection(self, near: float, far: float) -> np.ndarray:
        """4x4 OpenGL projection for an OpenGL camera frame (x right, y up, z backward).

        Rows of the image are read back top-first (flip GL's bottom-first rows), and a pixel
        centre ``(u, v)`` here lands at window coordinate ``(u + 0.5, H - v - 0.5)``.
        """
        W, H = self.width, self.height
        P = np.zeros((4, 4))
        P[0, 0] = 2.0 * self.fx / W
        P[0, 2] = 1.0 - 2.0 * (self.cx + 0.5) / W
        P[1, 1] = 2.0 * self.fy / H
        P[1, 2] = 2.0 * (self.cy + 0.5) / H - 1.0
        P[2, 2] = -(far + near) / (far - near)
        P[2, 3] = -2.0 * far * near / (far - near)
        P[3, 2] = -1.0
        return P

    def to_dict(self) -> dict:
        """Our own JSON layout (see :func:`save_intrinsics`)."""
        return {**asdict(self), "K": self.K.tolist(), "convention": "opencv"}


def _from_json_dict(d: dict, path: Path, size: tuple[int, int] | None = None) -> Intrinsics:
    """Recognise the intrinsics JSON layouts: ours, UCN ``camera_params.json``, YCB-Video rig,
    Open3D ``camera_intrinsic.json`` (column-major ``intrinsic_matrix``), BOP ``camera.json``;
    a bare ``cam_K`` / ``K`` without a size takes ``size`` (the image's (W, H))."""
    try:
        if "K" in d and "width" in d:  # ours (and BOP-like with width/height)
            return Intrinsics.from_K(np.asarray(d["K"], dtype=float), d["width"], d["height"])
        if "fx" in d and "width" in d:  # also BOP camera.json (fx, fy, cx, cy, width, height)
            return Intrinsics(d["fx"], d["fy"], d["cx"], d["cy"], d["width"], d["height"])
        if "x_offset" in d:  # UCN tabletop camera_params.json
            return Intrinsics(d["fx"], d["fy"], d["x_offset"], d["y_offset"], d["img_width"], d["img_height"])
        if "rig" in d:  # YCB-Video camera_LOV.json: the first (colour) camera of the rig
            cm = d["rig"]["camera"][0]["camera_model"]
            p = dict(zip(cm["param_names"], cm["params"], strict=False))
            return Intrinsics(p["fu"], p["fv"], p["u0"], p["v0"], cm["width"], cm["height"])
        if "intrinsic_matrix" in d and "width" in d:  # Open3D PinholeCameraIntrinsic: 9 numbers, COLUMN-major
            m = np.asarray(d["intrinsic_matrix"], dtype=float)
            if m.size != 9:
                raise InputError(f"Open3D intrinsic_matrix must have 9 numbers, got {m.size}", path)
            return Intrinsics.from_K(m.reshape(3, 3).T, d["width"], d["height"])
        for key in ("cam_K", "K"):  # BOP scene_camera entry, or a bare K: the size comes from the image
            if key in d:
                if size is None:
                    raise InputError(f"{key} has no image size; give the size", path)
                return Intrinsics.from_K(np.asarray(d[key], dtype=float), size[0], size[1])
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise InputError(f"intrinsics JSON is missing or has a bad field ({e})", path) from None
    raise InputError("unknown intrinsics layout (expected K+width+height, fx..+width, "
                     "x_offset/y_offset (UCN), rig (YCB-Video) or intrinsic_matrix+width (Open3D))", path)


def parse_intrinsics(text: str, size: tuple[int, int]) -> Intrinsics:
    """``"fx,fy,cx,cy"`` (pixels) for an image of ``size`` = (W, H)."""
    try:
        fx, fy, cx, cy = (float(v) for v in str(text).split(","))
    except ValueError:
        raise InputError(f"expected intrinsics as fx,fy,cx,cy, got {text!r}") from None
    return Intrinsics(fx, fy, cx, cy, int(size[0]), int(size[1]))


def load_intrinsics(path: str | Path, size: tuple[int, int] | None = None) -> Intrinsics:
    """Read intrinsics from any known file layout.

    JSON: ours, UCN, YCB-Video, Open3D, BOP ``camera.json`` (see :func:`_from_json_dict`). Text
    (``.txt``, e.g. 7-Scenes ``camera-intrinsics.txt``): a 3x3 K, whitespace-separated, row-major.
    NumPy ``.npy`` (e.g. GraspNet ``camK.npy``): a 3x3 K. A bare K carries no image size: it takes
    ``size`` = (W, H), and is refused without it.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("intrinsics file does not exist", path)
    suffix = path.suffix.lower()
    if suffix in (".txt", ".npy"):
        try:
            K = np.loadtxt(path, dtype=float) if suffix == ".txt" else np.load(path, allow_pickle=False)
            K = np.asarray(K, dtype=float)
        except (ValueError, OSError) as e:
            raise InputError(f"not a 3x3 camera matrix ({e})", path) from None
        if K.shape != (3, 3) or not np.allclose(K[2], [0, 0, 1]) or abs(K[0, 1]) > 1e-6 * abs(K[0, 0]):
            raise InputError(f"not a 3x3 pinhole camera matrix (shape {K.shape})", path)
        if size is None:
            raise InputError("a 3x3 K has no image size; give the size", path)
        return Intrinsics.from_K(K, size[0], size[1])
    from .io import load_json_object

    return _from_json_dict(load_json_object(path), path, size)


def save_intrinsics(path: str | Path, intrinsics: Intrinsics) -> None:
    """Write intrinsics in our layout: fx, fy, cx, cy, width, height, K (OpenCV convention)."""
    from .io import atomic_write_text

    atomic_write_text(path, json.dumps(intrinsics.to_dict(), indent=2))
