"""RGB-D frames: every real background loads with metric depth, NYU registration, round trips, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from reart_data import image_io
from reart_data.camera import Intrinsics
from reart_data.errors import InputError
from reart_data.layouts.sensors import KINECT_DEFAULT, NYU_CALIBRATION, TUM_FR1, load_nyu_raw_depth, register_depth
from reart_data.rgbd import LAYOUTS, RGBDFrame, list_frames, load_frame, save_frame

# ------------------------------------------------------------------------ real data: sanity ranges
# Per set: (folder, layout, name filter, frame count, median-depth range m, min valid fraction,
# README intrinsics fx, fy, cx, cy). Measured medians: ucn 0.68-1.11 m (valid 0.90-0.98), ycbv
# 0.96-1.74 m (0.71-0.90), TUM 2.42 m (0.81), SUN 2.72 m (0.82), NYU 3.26 m (0.75 after
# registration). The ranges catch a wrong scale: x10 / /10 (mm vs 0.1 mm), x5 (TUM /1000), SUN
# without the bit rotation (median 21 m), NYU read big-endian (samples > 2047, refused).
SETS = {
    "ucn": ("ucn_tabletop", "ucn", None, 9, (0.4, 2.5), 0.85, (612.937, 613.173, 322.549, 248.158)),
    "ycbv": ("ycbvideo_posecnn", "ycbv", None, 5, (0.4, 2.5), 0.65, (1066.778, 1067.487, 312.9869, 241.3109)),
    "tum": ("formats", "tum", "TUM_*", 1, (1.5, 4.0), 0.70, (517.3, 516.5, 318.6, 255.3)),
    "sun": ("formats", "sun", "SUN_*", 1, (1.5, 4.0), 0.70, (525.0, 525.0, 319.5, 239.5)),
    "nyu": ("formats", "nyu", None, 1, (1.5, 5.0), 0.60,
            (5.1885790117450188e02, 5.1946961112127485e02, 3.2558244941119034e02, 2.5373616633400465e02)),
}


def _frames(real_data: Path, key: str) -> list[Path]:
    folder, layout, pattern, *_ = SETS[key]
    return list_frames(real_data / "backgrounds" / folder, layout, pattern)


@pytest.mark.real
@pytest.mark.parametrize("key", list(SETS))
def test_real_frames_have_metric_depth(real_data: Path, key: str) -> None:
    _, layout, _, count, (lo, hi), min_valid, (fx, fy, cx, cy) = SETS[key]
    paths = _frames(real_data, key)
    assert len(paths) == count
    for p in paths:
        f = load_frame(p, layout)
        assert f.color.shape == (480, 640, 3) and f.color.dtype == np.uint8
        assert f.depth.shape == (480, 640) and f.depth.dtype == np.float32
        d = f.depth[f.valid]
        med = float(np.median(d))
        assert lo <= med <= hi, f"{p.name}: median depth {med:.3f} m outside [{lo}, {hi}]"
        assert f.valid.mean() > min_valid, f"{p.name}: only {f.valid.mean():.2f} valid"
        # Depth sensors of this class read from ~0.3 m to ~10 m.
        assert np.percentile(d, 1) > 0.25 and np.percentile(d, 99) < 10.0
        assert np.nanmin(f.depth) > 0  # NaN marks invalid, never 0
        K = f.intrinsics
        np.testing.assert_allclose([K.fx, K.fy, K.cx, K.cy], [fx, fy, cx, cy], rtol=0, atol=1e-9)
        assert (K.width, K.height) == (640, 480)
        assert f.source["layout"] == layout and Path(f.source["depth"]) == p


@pytest.mark.real
def test_explicit_paths_and_names(real_data: Path) -> None:
    fmt = real_data / "backgrounds" / "formats"
    a = load_frame(layout="tum", depth_path=fmt / "TUM_depth.png", color_path=fmt / "TUM_color.png")
    b = load_frame(fmt / "TUM_color.png", "tum")  # either file of the pair names the frame
    assert a.name == b.name == "TUM"
    np.testing.assert_array_equal(a.depth, b.depth)
    c = load_frame(fmt / "TUM_depth.png", "tum", intrinsics=KINECT_DEFAULT, name="desk")
    assert c.intrinsics == KINECT_DEFAULT and c.name == "desk" and a.intrinsics == TUM_FR1
    # TUM's 1/5000 scale vs a plain millimetre reading: exactly a factor 5.
    mm = image_io.load_depth_png(fmt / "TUM_depth.png", 0.001)
    np.testing.assert_allclose(mm[a.valid], 5.0 * a.depth[a.valid], rtol=1e-6)


@pytest.mark.real
def test_sun_and_nyu_raw_encodings(real_data: Path) -> None:
    fmt = real_data / "backgrounds" / "formats"
    raw = image_io.load_uint16_png(fmt / "SUN_depth.png")
    assert np.median(raw[raw > 0]) / 1000.0 > 10.0  # without the bit rotation: nonsense (21 m)
    # The rotation (not a plain >> 3) matters: pixels whose low 3 bits are set are the far ones
    # (>= 8.192 m, 2.3 % of this frame); a plain shift would cap the depth at 8.191 m.
    sun = load_frame(fmt / "SUN_depth.png", "sun")
    low_bits = np.mean((raw & 7) != 0)
    assert low_bits > 0.01 and np.mean(sun.depth > 8.1915) == pytest.approx(low_bits)
    pgm_le = image_io.load_pgm16(fmt / "NYU_depth.pgm", byteorder="<")
    pgm_be = image_io.load_pgm16(fmt / "NYU_depth.pgm", byteorder=">")
    # Little-endian gives 11-bit Kinect disparity (<= 2047); the header's big-endian does not.
    assert pgm_le.max() == 2047 and np.mean((pgm_le >= 600) & (pgm_le <= 2047)) > 0.99
    assert np.mean(pgm_be > 2047) > 0.9
    z = load_nyu_raw_depth(fmt / "NYU_depth.pgm")
    assert 2.5 < np.nanmedian(z) < 4.0 and np.isnan(z[pgm_le == 2047]).all()


def _edge_misalignment(depth: np.ndarray, rgb: np.ndarray) -> float:
    """Mean distance (px) from depth discontinuities (>5 % jump, nearer side) to the nearest colour edge."""
    grey = cv2.GaussianBlur(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), (5, 5), 0)
    dist = cv2.distanceTransform((cv2.Canny(grey, 50, 150) == 0).astype(np.uint8), cv2.DIST_L2, 5)
    edges = np.zeros(depth.shape, bool)
    for ax in (0, 1):
        nb = np.roll(depth, -1, axis=ax)
        with np.errstate(invalid="ignore"):
            jump = np.abs(depth - nb) / np.fmin(depth, nb) > 0.05
        edges |= jump & (depth < nb)
        edges |= np.roll(jump & (nb < depth), 1, axis=ax)
    edges[:10] = edges[-10:] = False
    edges[:, :10] = edges[:, -10:] = False
    assert edges.sum() > 500
    return float(dist[edges].mean())


@pytest.mark.real
def test_nyu_registration_lands_on_colour(real_data: Path) -> None:
    fmt = real_data / "backgrounds" / "formats"
    frame = load_frame(fmt / "NYU_depth.pgm", "nyu")
    cal = NYU_CALIBRATION
    raw_depth = load_nyu_raw_depth(fmt / "NYU_depth.pgm")
    T_flip = cal.T_color_depth.copy()
    T_flip[:3, 3] *= -1
    flipped = register_depth(raw_depth, cal.depth, cal.color, T_flip, cal.depth_dist)
    registered = _edge_misalignment(frame.depth, frame.color)
    unregistered = _edge_misalignment(raw_depth, frame.color)
    wrong_sign = _edge_misalignment(flipped, frame.color)
    # Measured: 2.7 px registered, 6.5 px unregistered, 4.1 px with the baseline sign flipped.
    assert registered < 3.5
    assert registered < 0.6 * unregistered
    assert registered < wrong_sign - 0.5
    # The 2.5 cm baseline leaves the colour image's borders uncovered, but holes are few inside.
    inner = frame.valid[60:420, 80:560]
    assert 0.6 < frame.valid.mean() < 0.9 and inner.mean() > 0.85


@pytest.mark.real
def test_real_frame_round_trip(real_data: Path, tmp_path: Path) -> None:
    f = load_frame(_frames(real_data, "ucn")[0], "ucn")
    out = save_frame(tmp_path / "f0", f)
    g = load_frame(out, "reart")
    np.testing.assert_array_equal(g.color, f.color)
    np.testing.assert_array_equal(g.depth, f.depth)  # already whole millimetres: exact
    assert g.intrinsics == f.intrinsics and g.name == "000000" and g.source["layout"] == "ucn"
    assert list_frames(tmp_path, "reart") == [out]


# ---------------------------------------------------------------------------- synthetic round trips
def _synthetic(seed: int = 0, w: int = 64, h: int = 48) -> RGBDFrame:
    rng = np.random.default_rng(seed)
    color = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    depth = rng.uniform(0.3, 5.0, (h, w)).astype(np.float32)
    depth[rng.random((h, w)) < 0.2] = np.nan
    K = Intrinsics(60.0, 61.0, 31.5, 23.5, w, h)
    return RGBDFrame(color, depth, K, "synthetic", {"layout": "test", "seed": seed})


def test_save_load_png_quantises_to_half_mm(tmp_path: Path) -> None:
    f = _synthetic()
    g = load_frame(save_frame(tmp_path / "a", f), "reart")
    assert np.array_equal(g.valid, f.valid)
    err = np.abs(g.depth[f.valid].astype(np.float64) - f.depth[f.valid])
    assert err.max() <= 0.0005 + 1e-6
    assert err.max() > 0.0004  # really quantised (a uniform sample reaches near the bound)
    np.testing.assert_array_equal(g.color, f.color)
    assert g.intrinsics == f.intrinsics and g.name == f.name and g.source == f.source


def test_save_load_exr_is_exact(tmp_path: Path) -> None:
    f = _synthetic(1)
    out = save_frame(tmp_path / "b", f, exr=True)
    assert (out / "depth.exr").is_file() and (out / "depth.png").is_file()
    g = load_frame(out, "reart")
    np.testing.assert_array_equal(g.depth, f.depth)  # NaN == NaN for array_equal of floats here
    assert np.array_equal(np.isnan(g.depth), np.isnan(f.depth))


def test_save_frame_is_atomic_and_refuses_to_clobber(tmp_path: Path) -> None:
    f = _synthetic(2)
    save_frame(tmp_path / "c", f)
    with pytest.raises(InputError, match="already exists"):
        save_frame(tmp_path / "c", f)
    g = _synthetic(3)
    save_frame(tmp_path / "c", g, overwrite=True)
    np.testing.assert_array_equal(load_frame(tmp_path / "c").color, g.color)
    bad = RGBDFrame(f.color, f.depth, f.intrinsics, "x", {"not json": object()})
    with pytest.raises(InputError, match="JSON"):
        save_frame(tmp_path / "d", bad)
    with pytest.raises(InputError, match="exceeds"):
        far = RGBDFrame(f.color, np.full_like(f.depth, 70.0), f.intrinsics, "far")
        save_frame(tmp_path / "e", far)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c"]  # no temp or partial folders left


def test_depth_png_rounding_and_invalid(tmp_path: Path) -> None:
    d = np.array([[1.0004, 1.0006, np.nan, -1.0], [np.inf, 0.0, 0.0002, 65.535]], dtype=np.float32)
    image_io.save_depth_png(tmp_path / "d.png", d)
    raw = image_io.load_uint16_png(tmp_path / "d.png")
    np.testing.assert_array_equal(raw, [[1000, 1001, 0, 0], [0, 0, 1, 65535]])
    back = image_io.load_depth_png(tmp_path / "d.png", 0.001)
    assert np.isnan(back[0, 2]) and back.dtype == np.float32
    with pytest.raises(InputError, match="65.535 m") as e:
        image_io.save_depth_png(tmp_path / "far.png", np.full((2, 2), 65.6, np.float32))
    assert "far.png" in str(e.value) and not (tmp_path / "far.png").exists()


def test_exr_label_pgm_colour_round_trips(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    rgb = rng.standard_normal((5, 7, 3)).astype(np.float32)
    rgb[0, 0, 1] = np.nan
    image_io.save_exr(tmp_path / "x.exr", rgb)
    np.testing.assert_array_equal(image_io.load_exr(tmp_path / "x.exr"), rgb)
    with pytest.raises(InputError, match="float32"):
        image_io.save_exr(tmp_path / "y.exr", rgb.astype(np.float64))
    labels = rng.integers(0, 65536, (6, 9)).astype(np.int64)
    image_io.save_label_png(tmp_path / "l.png", labels)
    back = image_io.load_label_png(tmp_path / "l.png")
    assert back.dtype == np.uint16 and np.array_equal(back, labels)
    with pytest.raises(InputError, match="0..65535"):
        image_io.save_label_png(tmp_path / "l2.png", np.array([[0, -1]]))
    with pytest.raises(InputError, match="integers"):
        image_io.save_label_png(tmp_path / "l3.png", np.zeros((2, 2), np.float32))
    for suffix in (".png", ".ppm"):
        c = rng.integers(0, 256, (4, 6, 3), dtype=np.uint8)
        image_io.save_color(tmp_path / f"c{suffix}", c)
        np.testing.assert_array_equal(image_io.load_color(tmp_path / f"c{suffix}"), c)
    disp = rng.integers(600, 2048, (3, 4)).astype(np.uint16)
    image_io.save_pgm16(tmp_path / "le_depth.pgm", disp, byteorder="<")
    image_io.save_pgm16(tmp_path / "be_depth.pgm", disp, byteorder=">")
    np.testing.assert_array_equal(image_io.load_pgm16(tmp_path / "be_depth.pgm"), disp)
    a, b = load_nyu_raw_depth(tmp_path / "le_depth.pgm"), load_nyu_raw_depth(tmp_path / "be_depth.pgm")
    np.testing.assert_array_equal(a, b)  # an honest big-endian PGM is recognised too


def test_points_and_valid() -> None:
    f = _synthetic(5)
    P = f.points()
    assert P.shape == (48, 64, 3)
    vs, us = np.nonzero(f.valid)
    v, u = int(vs[100]), int(us[100])
    z = float(f.depth[v, u])
    np.testing.assert_allclose(P[v, u], [(u - 31.5) / 60.0 * z, (v - 23.5) / 61.0 * z, z], rtol=1e-6)
    assert np.array_equal(np.isnan(P[..., 2]), ~f.valid)


def test_register_depth_identity_and_shift() -> None:
    K = Intrinsics(100.0, 100.0, 31.5, 23.5, 64, 48)
    depth = np.full((48, 64), 2.0, np.float32)
    np.testing.assert_array_equal(register_depth(depth, K, K, np.eye(4)), depth)
    T = np.eye(4)
    T[0, 3] = 0.1  # colour camera 0.1 m to -x: the scene moves +5 px (f 100, z 2 m)
    out = register_depth(depth, K, K, T)
    assert np.isnan(out[:, :5]).all() and np.all(out[:, 5:] == 2.0)


# --------------------------------------------------------------------------------------- bad input
def test_frame_validation() -> None:
    f = _synthetic(6)
    with pytest.raises(InputError, match="uint8"):
        RGBDFrame(f.color.astype(np.float32), f.depth, f.intrinsics)
    with pytest.raises(InputError, match="float32"):
        RGBDFrame(f.color, f.depth.astype(np.float64), f.intrinsics)
    with pytest.raises(InputError, match="intrinsics are for 640x480 but the images are 64x48"):
        RGBDFrame(f.color, f.depth, Intrinsics(500, 500, 320, 240, 640, 480))
    with pytest.raises(InputError, match="colour is"):
        RGBDFrame(f.color[:, :-1], f.depth, f.intrinsics)
    zeros = np.nan_to_num(f.depth, nan=0.0)
    with pytest.raises(InputError, match="NaN"):
        RGBDFrame(f.color, zeros, f.intrinsics)


def test_bad_files_name_the_path(tmp_path: Path) -> None:
    missing = tmp_path / "nope-depth.png"
    for call in (lambda: image_io.load_color(missing), lambda: image_io.load_depth_png(missing, 0.001),
                 lambda: image_io.load_exr(missing), lambda: load_frame(missing, "ucn")):
        with pytest.raises(InputError) as e:
            call()
        assert str(missing) in str(e.value)
    f = _synthetic(7)
    image_io.save_depth_png(tmp_path / "good.png", f.depth)
    corrupt = tmp_path / "000000-depth.png"
    corrupt.write_bytes((tmp_path / "good.png").read_bytes()[:2000])  # truncated
    (tmp_path / "000000-color.png").write_bytes(b"not a png at all")
    for call in (lambda: image_io.load_depth_png(corrupt, 0.001), lambda: image_io.load_label_png(corrupt)):
        with pytest.raises(InputError, match="cannot decode") as e:
            call()
        assert str(corrupt) in str(e.value)
    with pytest.raises(InputError, match="cannot decode") as e:
        load_frame(corrupt, "ucn", intrinsics=KINECT_DEFAULT)
    assert "000000-" in str(e.value)
    image_io.save_color(tmp_path / "rgb.png", np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(InputError, match="single-channel") as e:
        image_io.load_depth_png(tmp_path / "rgb.png", 0.001)
    assert "rgb.png" in str(e.value)
    ids8 = np.arange(16, dtype=np.uint8).reshape(4, 4) * 17  # 0..255: a uint8 id map is stored 16-bit
    image_io.save_label_png(tmp_path / "ids8.png", ids8)
    on_disk = cv2.imread(str(tmp_path / "ids8.png"), cv2.IMREAD_UNCHANGED)
    assert on_disk.dtype == np.uint16 and (tmp_path / "ids8.png").read_bytes()[24] == 16  # IHDR bit depth
    back = image_io.load_label_png(tmp_path / "ids8.png")
    assert back.dtype == np.uint16
    np.testing.assert_array_equal(back, ids8)
    cv2.imwrite(str(tmp_path / "grey8.png"), ids8)  # an 8-bit id map from elsewhere reads the same
    np.testing.assert_array_equal(image_io.load_label_png(tmp_path / "grey8.png"), ids8)
    with pytest.raises(InputError, match="16-bit"):
        image_io.load_depth_png(tmp_path / "grey8.png", 0.001)
    with pytest.raises(InputError, match="uint8"):
        image_io.save_color(tmp_path / "bad.png", np.zeros((4, 4, 3), np.float32))
    with pytest.raises(InputError, match="float"):
        image_io.save_depth_png(tmp_path / "bad.png", np.zeros((4, 4), np.uint16))
    (tmp_path / "bad.exr").write_bytes(b"garbage")
    with pytest.raises(InputError, match="cannot read EXR"):
        image_io.load_exr(tmp_path / "bad.exr")
    # A ucn frame without its camera_params.json.
    lone = tmp_path / "lone"
    image_io.save_color(lone / "000001-color.png", f.color)
    image_io.save_depth_png(lone / "000001-depth.png", f.depth)
    with pytest.raises(InputError, match="camera_params.json"):
        load_frame(lone / "000001-depth.png", "ucn")
    with pytest.raises(InputError, match="unknown layout"):
        load_frame(lone / "000001-depth.png", "kinect")
    with pytest.raises(InputError, match="does not exist"):
        list_frames(tmp_path / "nowhere", "ucn")
    with pytest.raises(InputError, match="intrinsics cannot be overridden"):
        load_frame(lone / "000001-depth.png", "nyu", intrinsics=KINECT_DEFAULT)
    meta = tmp_path / "broken" / "frame.json"
    meta.parent.mkdir()
    meta.write_text(json.dumps({"format": "reart-rgbd-frame", "version": 1}))
    with pytest.raises(InputError, match="frame.json"):
        load_frame(meta.parent, "reart")


def test_layout_registry() -> None:
    assert set(LAYOUTS) == {"reart", "ucn", "ycbv", "tum", "nyu", "sun", "7scenes", "bop", "graspnet", "generic"}
    assert all(lay.name == key and lay.description for key, lay in LAYOUTS.items())
