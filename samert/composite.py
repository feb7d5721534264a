"""Compositing rendered objects into a real RGB-D frame.

- Occlusion: an object pixel replaces the background only where the rendered surface is nearer
  than the real depth by more than ``-margin_m`` (real depth is noisy by millimetres); where the
  real depth is missing the object wins; pixels of the desk plane itself never hide an object
  (no speckle at the contact).
- Depth: real depth, with the rendered depth where an object is visible; rendered pixels can get
  a depth-sensor model (noise growing with distance, disparity quantisation, dropped pixels at
  silhouettes and grazing angles); off for label tests.
- Colour: objects over the background with a soft edge (masks stay hard); shadows of the objects
  darken the real background (a shadow map along the strongest light).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class CompositeParams:
    margin_m: float = 0.01             # a real pixel hides an object only if nearer by more than this
    desk_band_m: float = 0.012         # real pixels this close to the desk plane never hide objects
    edge_sigma_px: float = 0.7         # softness of the colour edge
    shadows: bool = True
    shadow_strength: float = 0.65      # darkening of a fully shadowed pixel, times the light's share
    shadow_map_px: int = 256           # 1-3 mm per texel for hand-scale objects
    shadow_bias_m: float = 0.004


@dataclass
class SensorParams:
    """A RealSense/Kinect-like depth model for rendered pixels (all lengths in metres)."""

    enabled: bool = True
    sigma_m: float = 0.0008            # noise at 1 m ...
    sigma_per_m2: float = 0.0012       # ... plus this times z^2
    baseline_m: float = 0.05           # disparity quantisation: dz = z^2 / (f b) * subpixel
    subpixel: float = 0.08
    edge_drop: float = 0.5             # probability of dropping a pixel at a depth edge
    edge_jump_m: float = 0.02
    grazing_deg: float = 78.0          # pixels seen more obliquely than this are dropped
    dropout: float = 0.002             # random dropped pixels


def desk_pixels(points_cam: np.ndarray, normal: np.ndarray, offset: float, band_m: float) -> np.ndarray:
    """(H, W) mask of real pixels lying on the desk plane ``n . x + d = 0`` (within ``band_m``)."""
    dist = points_cam @ np.asarray(normal, float) + float(offset)
    return np.abs(dist) < band_m


def visible_mask(render_depth: np.ndarray, real_depth: np.ndarray, on_desk: np.ndarray | None,
                 margin_m: float) -> np.ndarray:
    """Rendered pixels not hidden by real things in front (see the module docstring)."""
    drawn = np.isfinite(render_depth)
    real_missing = ~np.isfinite(real_depth)
    with np.errstate(invalid="ignore"):
        in_front = render_depth <= real_depth + margin_m
    vis = drawn & (real_missing | in_front)
    if on_desk is not None:
        vis |= drawn & on_desk
    return vis


def blend_colour(rgb_obj: np.ndarray, rgb_bg: np.ndarray, visible: np.ndarray, sigma_px: float) -> np.ndarray:
    """Objects over the background; object pixels at the silhouette are mixed with the background."""
    out = rgb_bg.copy()
    rows, cols = np.flatnonzero(visible.any(axis=1)), np.flatnonzero(visible.any(axis=0))
    if len(rows) == 0:
        return out
    # Work on the box around the visible pixels, widened past the blur's reach (the blur of a
    # pixel sees the same neighbours, and the image border where the box meets it).
    H, W = visible.shape
    m = int(np.ceil(4.0 * sigma_px)) + 2
    box = np.s_[max(rows[0] - m, 0):min(rows[-1] + 1 + m, H), max(cols[0] - m, 0):min(cols[-1] + 1 + m, W)]
    vis = visible[box]
    view = out[box]
    view[vis] = rgb_obj[box][vis]  # alpha 1: a * obj + (1 - a) * bg is obj exactly
    if sigma_px <= 0:
        return out
    alpha = cv2.GaussianBlur(vis.astype(np.float32), (0, 0), sigma_px)
    edge = vis & (alpha < 0.5)  # mixed: 2 alpha clipped to [0.5, 1] below 1
    a = np.maximum(alpha[edge] * 2.0 - 0.0, 0.5)[:, None]
    view[edge] = np.clip(np.rint(a * rgb_obj[box][edge] + (1 - a) * rgb_bg[box][edge]), 0, 255).astype(np.uint8)
    return out


def light_view(direction: np.ndarray, center: np.ndarray, radius: float) -> np.ndarray:
    """``T_view_cam`` of an orthographic view looking along ``direction`` at ``center`` (camera frame),
    its origin ``2 radius`` before the centre."""
    z = np.asarray(direction, float)
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])  # rows: view axes in the camera frame
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = -R @ (np.asarray(center, float) - 2.0 * radius * z)
    return T


def shadow_mask(points_cam: np.ndarray, shadow_depth: np.ndarray, T_view_cam: np.ndarray,
                half_extent: float, bias_m: float) -> np.ndarray:
    """(N,) float32 in {0, 1} for (N, 3) finite camera-frame points: hidden from the light by the
    shadow-map occluders (1) or not (0)."""
    size = shadow_depth.shape[0]
    R = T_view_cam[:3, :3].astype(np.float32)
    p = points_cam.astype(np.float32, copy=False) @ R.T + T_view_cam[:3, 3].astype(np.float32)
    scale = size / (2.0 * half_extent)
    ui = np.floor((p[:, 0] + half_extent) * scale).astype(np.int64)
    vi = np.floor((p[:, 1] + half_extent) * scale).astype(np.int64)
    inside = (ui >= 0) & (ui < size) & (vi >= 0) & (vi < size)
    out = np.zeros(len(p), np.float32)
    occ = shadow_depth[vi[inside], ui[inside]]
    with np.errstate(invalid="ignore"):
        out[inside] = occ < p[inside, 2] - bias_m  # NaN (no occluder) compares False
    return out


def sensor_depth(depth: np.ndarray, visible: np.ndarray, fx: float, rng: np.random.Generator,
                 p: SensorParams) -> np.ndarray:
    """Depth with the sensor model applied to the ``visible`` rendered pixels (others untouched).

    Works on the box around the visible pixels (plus a 2-pixel border for the silhouette test);
    the random draws are made over that box, so the result depends on the scene alone. Only the
    visible pixels change, so the silhouette and grazing tests are evaluated at those alone (the
    same arithmetic as over the whole box: the 2-pixel border keeps every visible pixel inside).
    """
    out = np.array(depth, dtype=np.float32)  # a copy, whatever the input dtype
    if not p.enabled:
        return out
    rows, cols = np.flatnonzero(visible.any(axis=1)), np.flatnonzero(visible.any(axis=0))
    if len(rows) == 0:
        return out
    H, W = depth.shape
    y0, y1 = max(rows[0] - 2, 0), min(rows[-1] + 3, H)
    x0, x1 = max(cols[0] - 2, 0), min(cols[-1] + 3, W)
    z_box = depth[y0:y1, x0:x1].astype(np.float64)
    h, w = z_box.shape
    vis = visible[y0:y1, x0:x1]
    at = np.flatnonzero(vis)  # the visible pixels, flat in the box (row-major, as a mask selects)
    iy, ix = np.divmod(at, w)
    z_flat = z_box.ravel()
    z0 = z_flat[at]
    z = z0 + rng.normal(0.0, 1.0, z0.shape) * (p.sigma_m + p.sigma_per_m2 * z0 * z0)
    step = z * z / (fx * p.baseline_m) * p.subpixel  # disparity quantisation
    value = (np.rint(z / step) * step).astype(np.float32)
    # Silhouettes: a jump to a 4-neighbour larger than edge_jump_m (missing depth counts as 0 m).
    d = np.nan_to_num(z_flat, nan=0.0)
    here = d[at]
    left, right, up, down = ix > 0, ix < w - 1, iy > 0, iy < h - 1
    jump = np.zeros(len(at), bool)
    for inside, offset in ((left, -1), (right, 1), (up, -w), (down, w)):  # outside the box: itself, no jump
        jump |= np.abs(d[np.where(inside, at + offset, at)] - here) > p.edge_jump_m
    drop = jump & (rng.random((h, w)).ravel()[at] < p.edge_drop)
    # Grazing angles from the depth gradient, as np.gradient gives it at the visible pixels (central
    # differences, one-sided at the box's edges; a neighbour not visible: NaN, no drop): the
    # surface slope against the viewing ray.
    masked = np.where(vis.ravel(), z_flat, np.nan)
    gz_x = ((masked[np.where(right, at + 1, at)] - masked[np.where(left, at - 1, at)])
            / np.where(left & right, 2.0, 1.0))
    gz_y = ((masked[np.where(down, at + w, at)] - masked[np.where(up, at - w, at)])
            / np.where(up & down, 2.0, 1.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = np.hypot(gz_x, gz_y) * fx / np.maximum(z0, 1e-6)
        grazing = np.degrees(np.arctan(slope)) > p.grazing_deg
    drop |= grazing
    drop |= rng.random((h, w)).ravel()[at] < p.dropout
    value[drop] = np.nan
    box = out[y0:y1, x0:x1]
    box[iy, ix] = value
    return out
