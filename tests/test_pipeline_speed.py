"""The generation pipeline's faster paths (issue 16) give what the plain formulas give, bit for bit:
worker processes that adopt the parent's prepared models, the sensor model and the colour blend
evaluated at the visible pixels only, the depth PNG's units, the back-projection."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from small_job import write_small_job

from reart_data import image_io
from reart_data.camera import Intrinsics
from reart_data.errors import InputError
from samert import composite
from samert.config import load_config
from samert.plan import shard_ranges


# ------------------------------------------------------------------ the plain formulas (spec)
def plain_sensor_depth(depth, visible, fx, rng, p):
    """The sensor model over the whole box around the visible pixels (before issue 16)."""
    out = np.array(depth, dtype=np.float32)
    if not p.enabled or not visible.any():
        return out
    ys, xs = np.nonzero(visible)
    H, W = depth.shape
    y0, y1, x0, x1 = max(ys.min() - 2, 0), min(ys.max() + 3, H), max(xs.min() - 2, 0), min(xs.max() + 3, W)
    d_box = depth[y0:y1, x0:x1].astype(np.float64)
    vis = visible[y0:y1, x0:x1]
    z = d_box[vis]
    z = z + rng.normal(0.0, 1.0, z.shape) * (p.sigma_m + p.sigma_per_m2 * z * z)
    step = z * z / (fx * p.baseline_m) * p.subpixel
    box = out[y0:y1, x0:x1]
    box[vis] = (np.rint(z / step) * step).astype(np.float32)
    d = np.nan_to_num(d_box, nan=0.0)
    jx = np.abs(np.diff(d, axis=1)) > p.edge_jump_m
    jy = np.abs(np.diff(d, axis=0)) > p.edge_jump_m
    jump = np.zeros(d.shape, bool)
    jump[:, 1:] |= jx
    jump[:, :-1] |= jx
    jump[1:, :] |= jy
    jump[:-1, :] |= jy
    drop = jump & (rng.random(d.shape) < p.edge_drop)
    gz_y, gz_x = np.gradient(np.where(vis, d_box, np.nan))
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = np.hypot(gz_x, gz_y) * fx / np.maximum(d_box, 1e-6)
        grazing = np.degrees(np.arctan(slope)) > p.grazing_deg
    drop |= np.nan_to_num(grazing, nan=False).astype(bool)
    drop |= rng.random(d.shape) < p.dropout
    box[vis & drop] = np.nan
    return out


def plain_blend(rgb_obj, rgb_bg, visible, sigma_px):
    out = rgb_bg.copy()
    alpha = visible.astype(np.float32)
    if sigma_px > 0:
        alpha = cv2.GaussianBlur(alpha, (0, 0), sigma_px)
        alpha = np.where(visible, np.clip(alpha * 2.0, 0.5, 1.0), 0.0)
    a = alpha[visible][:, None]
    out[visible] = np.clip(np.rint(a * rgb_obj[visible] + (1 - a) * rgb_bg[visible]), 0, 255).astype(np.uint8)
    return out


def scenes(n: int = 6, H: int = 60, W: int = 80):
    """Depth maps of boxes and slopes with holes, and visible masks touching the image's edges
    (the one-sided gradients there) or not, one empty."""
    rng = np.random.default_rng(7)
    for i in range(n):
        depth = (0.6 + 0.3 * rng.random((H, W))).astype(np.float32)
        yy, xx = np.mgrid[0:H, 0:W]
        depth += (0.004 * xx + 0.01 * (i % 3) * yy).astype(np.float32)  # slopes, some grazing
        depth[rng.random((H, W)) < 0.05] = np.nan                       # missing readings
        visible = np.zeros((H, W), bool)
        if i == 0:
            pass                                                         # nothing visible
        elif i == 1:
            visible[:] = np.isfinite(depth)                              # the whole image
        else:
            y0, x0 = rng.integers(-10, H - 5), rng.integers(-10, W - 5)
            visible[max(y0, 0):y0 + 25, max(x0, 0):x0 + 30] = True
            visible &= np.isfinite(depth) & (rng.random((H, W)) < 0.9)
        yield depth, visible


def test_sensor_depth_and_blend_are_the_plain_formulas():
    p = composite.SensorParams(edge_drop=0.5, dropout=0.05, grazing_deg=60.0)
    for k, (depth, visible) in enumerate(scenes()):
        got = composite.sensor_depth(depth, visible, 70.0, np.random.default_rng([k, 1]), p)
        want = plain_sensor_depth(depth, visible, 70.0, np.random.default_rng([k, 1]), p)
        assert np.array_equal(got.view(np.uint32), want.view(np.uint32)), k
        if visible.any():
            assert np.isnan(got[visible]).any() and np.isfinite(got[visible]).any()  # drops and keeps
        rng = np.random.default_rng(k)
        obj = rng.integers(0, 256, depth.shape + (3,), dtype=np.uint8)
        bg = rng.integers(0, 256, depth.shape + (3,), dtype=np.uint8)
        for sigma in (0.0, 0.7, 2.0):
            assert np.array_equal(composite.blend_colour(obj, bg, visible, sigma), plain_blend(obj, bg, visible, sigma))


def test_depth_png_units_are_the_plain_formula():
    rng = np.random.default_rng(3)
    depth = (rng.random((40, 50)) * 3.0).astype(np.float32)
    depth[0, :6] = [np.nan, np.inf, -np.inf, 0.0, -0.2, 1e-5]  # none, none, none, none, none, 1 unit
    units = image_io.decode_uint16_png(image_io.encode_depth_png(depth, 0.001))
    d = depth.astype(np.float64)
    valid = np.isfinite(d) & (d > 0)
    want = np.where(valid, np.maximum(np.rint(np.where(valid, d, 0.0) / 0.001), 1.0), 0.0).astype(np.uint16)
    assert np.array_equal(units, want)
    assert list(units[0, :6]) == [0, 0, 0, 0, 0, 1]
    with pytest.raises(InputError, match="exceeds the uint16 range"):
        image_io.encode_depth_png(np.full((2, 2), 70.0, np.float32), 0.001)


def test_backproject_is_pixel_rays_times_depth():
    K = Intrinsics(517.3, 516.5, 318.6, 255.3, 64, 48)
    depth = (np.random.default_rng(1).random((48, 64)) * 2).astype(np.float32)
    depth[::7, ::5] = np.nan
    want = K.pixel_rays() * depth.astype(np.float64)[..., None]
    assert np.array_equal(K.backproject(depth).view(np.uint64), want.view(np.uint64))


def test_a_worker_given_the_parents_models_loads_none_and_makes_the_same_shard(real_data, tmp_path, monkeypatch):
    import samert.placement as placement
    from samert.worker import JobWorker, prepare, prepared_models

    cfg = load_config(write_small_job(tmp_path, real_data))
    context = prepare(cfg, progress=False)
    given = prepared_models(cfg, context)
    (tmp_path / "own").mkdir()
    (tmp_path / "given").mkdir()
    own = JobWorker(cfg, context | {"out": str(tmp_path / "own")})
    own.make_shard(0)

    def no_loading(*args, **kwargs):
        raise AssertionError("a worker given the parent's models prepared one again")

    monkeypatch.setattr(placement, "prepared_once", no_loading)
    worker = JobWorker(cfg, context | {"out": str(tmp_path / "given")}, given)
    assert {p.entry.id for p in worker.placer.prepared()} == {m[0] for m in context["models"]}
    worker.make_shard(0)
    assert len(shard_ranges(cfg)[0]) == 2
    assert (tmp_path / "given/000000.tar").read_bytes() == (tmp_path / "own/000000.tar").read_bytes()
