"""The desk in real RGB-D frames, against hand-picked reference pixels; the background library.

References (tests/fixtures/desk_pixels.json) were picked by looking at each colour image: pixels
on the bare desk, and on things standing on it. The reference plane is a least-squares fit
through the depth at the desk pixels (5x5 median each); the chosen plane must agree with it
(normal within 1.4 deg, the two planes within 4.7 mm of each other at those pixels: a little above
the measured worst), and at least 95 % of the pixels must fall in the support region.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from desk_views import load_real_frame
from scipy.spatial import cKDTree
from shapely.geometry import Point

from reart_data import image_io
from reart_data.camera import Intrinsics
from reart_data.errors import InputError
from reart_data.rgbd import RGBDFrame, list_frames, load_frame
from samert import cli
from samert.backgrounds import (
    BackgroundLibrary,
    analyse_record,
    analysis_key,
    draw_desk,
)
from samert.desk import Desk, DeskParams, NoDeskError, find_desk

FIXTURE = json.loads((Path(__file__).parent / "fixtures" / "desk_pixels.json").read_text())["frames"]
DESK_FRAMES = [k for k, v in FIXTURE.items() if v["desk"]]
NO_DESK_FRAMES = [k for k, v in FIXTURE.items() if not v["desk"]]
TIMES: dict[str, float] = {}




@pytest.fixture(scope="module")
def analysed(real_data: Path):
    """name -> (frame, Desk or the NoDeskError), each frame analysed once (timed)."""
    cache: dict[str, tuple[RGBDFrame, object]] = {}

    def get(name: str):
        if name not in cache:
            frame = load_real_frame(real_data, name)
            t0 = time.perf_counter()
            try:
                res: object = find_desk(frame)
            except NoDeskError as e:
                res = e
            TIMES[name] = time.perf_counter() - t0
            cache[name] = (frame, res)
        return cache[name]

    return get


def _ref_points(frame: RGBDFrame, pixels: list[list[int]], r: int = 2) -> np.ndarray:
    pts = []
    for u, v in pixels:
        z = np.nanmedian(frame.depth[v - r: v + r + 1, u - r: u + r + 1])
        pts.append(frame.intrinsics.backproject_pixels(np.array([[u, v]], float), np.array([z]))[0])
    return np.array(pts)


def _rays(K: Intrinsics, pixels) -> np.ndarray:
    uv = np.asarray(pixels, float)
    return np.c_[(uv[:, 0] - K.cx) / K.fx, (uv[:, 1] - K.cy) / K.fy, np.ones(len(uv))]


# ------------------------------------------------------------------------------------ real frames
@pytest.mark.real
def test_fixture_names_every_background_frame(real_data: Path) -> None:
    root = real_data / "backgrounds"
    names = {f"ucn_tabletop/{p.name[:6]}" for p in list_frames(root / "ucn_tabletop", "ucn")}
    names |= {f"ycbvideo_posecnn/{p.name[:6]}" for p in list_frames(root / "ycbvideo_posecnn", "ycbv")}
    names |= {"formats/TUM", "formats/NYU", "formats/SUN"}
    assert set(FIXTURE) == names and len(names) == 17
    for name in DESK_FRAMES:
        px = FIXTURE[name]["pixels"]
        assert len(px) >= 6, name
        frame = load_real_frame(real_data, name)
        z = np.array([frame.depth[v, u] for u, v in px])
        assert np.isfinite(z).all(), f"{name}: a reference pixel has no depth reading"


@pytest.mark.real
@pytest.mark.parametrize("name", DESK_FRAMES)
def test_desk_matches_hand_picked_reference(analysed, name: str) -> None:
    frame, desk = analysed(name)
    assert isinstance(desk, Desk), f"{name}: {desk}"
    px = FIXTURE[name]["pixels"]
    P = _ref_points(frame, px)
    c = P.mean(axis=0)
    n_ref = np.linalg.svd(P - c)[2][2]
    n_ref = n_ref if n_ref @ desk.normal > 0 else -n_ref
    angle = np.degrees(np.arccos(np.clip(n_ref @ desk.normal, -1, 1)))
    rays = _rays(frame.intrinsics, px)
    on_ref = rays * ((n_ref @ c) / (rays @ n_ref))[:, None]  # the pixels' rays on the reference plane
    dist = np.abs(desk.height_above(on_ref))
    inside = desk.in_support(desk.pixels_to_desk(np.array(px, float)))
    print(f"{name}: normal {angle:.2f} deg, distance max {100 * dist.max():.2f} cm, "
          f"inside {inside.mean():.0%}, {TIMES[name]:.2f} s")
    # Measured worst over the 15 frames (ALGORITHM_VERSION 3): normal 1.28 deg (ucn 000006),
    # distance 0.44 cm (TUM), inside 100 %; the bounds are 1.5 deg and 0.5 cm.
    assert angle < 1.4
    assert dist.max() < 0.0047
    assert inside.mean() >= 0.95
    # Conventions: unit normal pointing to the camera side; the camera is above the desk.
    assert abs(np.linalg.norm(desk.normal) - 1) < 1e-9 and desk.offset > 0
    assert desk.normal @ np.array([0.0, -1.0, 0.0]) > 0.3  # up is image -y-ish
    R = desk.T_cam_desk[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(R[:, 2], desk.normal, atol=1e-12)
    assert abs(desk.height_above(desk.T_cam_desk[:3, 3])) < 1e-9  # origin on the plane
    assert desk.support.distance(Point(0.0, 0.0)) < 0.05  # origin at (or by) the support's centre
    assert TIMES[name] < 10.0


@pytest.mark.real
@pytest.mark.parametrize("name", NO_DESK_FRAMES)
def test_no_desk_where_there_is_none(analysed, name: str) -> None:
    """NYU (a basement) and SUN (a corridor): the floor and walls are not desks."""
    _, res = analysed(name)
    assert isinstance(res, NoDeskError)
    assert res.where == name and "floor" in res.what


@pytest.mark.real
@pytest.mark.parametrize("name", [k for k in DESK_FRAMES if "objects" in FIXTURE[k]])
def test_obstacles_cover_the_things_on_the_desk(analysed, name: str) -> None:
    frame, desk = analysed(name)
    objs = FIXTURE[name]["objects"]
    pts = desk.to_desk(_ref_points(frame, objs, r=1))
    for (u, v), p in zip(objs, pts, strict=True):
        hit = [o for o in desk.obstacles
               if o.footprint().buffer(0.01).contains(Point(p[:2]))
               and -0.01 <= p[2] <= o.height + 0.01]
        assert hit, f"{name}: object pixel ({u}, {v}) at {p.round(3)} is in no obstacle box"
    # Free samples: nothing real stands there (no depth point 2 cm to 1 m above the desk within
    # 1.5 cm of the sample); and they keep the clearance from the outline.
    xy = desk.sample_free(1500, clearance=0.02, rng=0)
    assert len(xy) == 1500 and desk.contains(xy).all() and desk.in_support(xy).all()
    P = frame.points()[::2, ::2].reshape(-1, 3)
    P = P[np.isfinite(P[:, 2])]
    q = desk.to_desk(P)
    above = q[(q[:, 2] > 0.02) & (q[:, 2] < 1.0)]
    d, _ = cKDTree(above[:, :2]).query(xy, k=1)
    assert np.mean(d < 0.015) < 0.01


@pytest.mark.real
def test_desk_round_trips_through_json(analysed) -> None:
    frame, desk = analysed("ycbvideo_posecnn/000003")  # a support in two parts
    back = Desk.from_dict(json.loads(json.dumps(desk.to_dict())))
    np.testing.assert_allclose(back.normal, desk.normal)
    assert back.offset == desk.offset and back.name == desk.name
    np.testing.assert_allclose(back.T_cam_desk, desk.T_cam_desk)
    assert back.support.equals_exact(desk.support, 0.0)
    assert len(back.obstacles) == len(desk.obstacles) and back.obstacles[0] == desk.obstacles[0]
    xy = np.random.default_rng(1).uniform(-0.4, 0.4, (500, 2))
    assert (back.contains(xy) == desk.contains(xy)).all()
    assert back.intrinsics == frame.intrinsics


@pytest.mark.real
def test_hint_pixel_picks_the_surface_under_it(real_data: Path, analysed) -> None:
    """ycbv 000004: a small school desk among chair seats; a hint on a seat takes the seat."""
    frame, auto = analysed("ycbvideo_posecnn/000004")
    on_desk = find_desk(frame, hint_pixel=(450, 420))
    # measured: the same plane (0.0 mm, 0.002 deg apart)
    assert abs(on_desk.offset - auto.offset) < 0.001 and on_desk.normal @ auto.normal > np.cos(np.radians(0.05))
    seat = find_desk(frame, hint_pixel=(520, 60))  # the chair seat at the top right, ~0.27 m lower
    assert 0.2 < seat.offset - auto.offset < 0.35
    assert seat.in_support(seat.pixels_to_desk(np.array([[520.0, 60.0]])))[0]
    with pytest.raises(InputError, match="outside"):
        find_desk(frame, hint_pixel=(700, 10))


@pytest.mark.real
def test_show_draws_every_frame(analysed, tmp_path: Path) -> None:
    for name in ["ucn_tabletop/000000", "formats/SUN"]:
        frame, res = analysed(name)
        desk = res if isinstance(res, Desk) else None
        img = draw_desk(frame, desk, None if desk else res.what)
        assert img.shape == frame.color.shape and img.dtype == np.uint8
        assert np.abs(img.astype(int) - frame.color).mean() > 5  # something was drawn


# --------------------------------------------------------------------------------------- bad input
def _frame(depth: np.ndarray, name: str = "synthetic", K: Intrinsics | None = None) -> RGBDFrame:
    K = K or Intrinsics(600.0, 600.0, 319.5, 239.5, 640, 480)
    color = np.full(depth.shape + (3,), 128, np.uint8)
    return RGBDFrame(color, depth.astype(np.float32), K, name)


def test_all_zero_depth_is_a_clear_error() -> None:
    with pytest.raises(InputError, match="no usable depth") as e:
        find_desk(_frame(np.full((480, 640), np.nan), "empty_frame"))
    assert e.value.where == "empty_frame" and "\n" not in str(e.value)


def test_a_wall_is_not_a_desk() -> None:
    K = Intrinsics(600.0, 600.0, 319.5, 239.5, 640, 480)
    rays = K.pixel_rays()
    n = np.array([0.0, 0.1, -1.0]) / np.linalg.norm([0.0, 0.1, -1.0])  # facing the camera, 1.5 m
    z = 1.5 / -(rays @ n)
    z += np.random.default_rng(0).normal(0, 0.002, z.shape)
    # With gravity known (the camera level), it is a wall.
    frame = _frame(z, "wall")
    frame.up = np.array([0.0, -1.0, 0.0])
    with pytest.raises(NoDeskError, match="not horizontal") as e:
        find_desk(frame)
    assert e.value.where == "wall"
    # Without it, a lone plane facing the camera could be a bare table seen from straight above:
    # at 1.5 m with nothing below it, it is taken for a floor; at 0.7 m nothing (no things on it,
    # no floor or wall beside it) says which it is: refused as doubtful.
    with pytest.raises(NoDeskError, match="floor"):
        find_desk(_frame(z, "wall"))
    with pytest.raises(NoDeskError, match="doubtful.*nothing confirms") as e:
        find_desk(_frame(z * 0.7 / 1.5, "wall"))
    assert e.value.details["rule"].startswith("the only level surface")


def test_a_synthetic_desk_is_found_exactly() -> None:
    """A level desk 0.6 m below the camera, looked at 40 deg down, with a box on it."""
    K = Intrinsics(600.0, 600.0, 319.5, 239.5, 640, 480)
    a = np.radians(40)
    n = np.array([0.0, -np.cos(a), -np.sin(a)])
    rays = K.pixel_rays()
    den = rays @ n
    z = np.where(den < 0, -0.6 / den, np.nan)
    z[z > 4] = np.nan
    z[200:260, 300:340] -= 0.05  # a thing 3-4 cm high
    z += np.random.default_rng(0).normal(0, 0.001, z.shape)
    desk = find_desk(_frame(z, "synthetic_desk"))
    # measured 0.0005 deg and 0.001 mm off (1 mm depth noise)
    assert desk.normal @ n > np.cos(np.radians(0.01)) and abs(desk.offset - 0.6) < 0.0001
    assert len(desk.obstacles) >= 1
    (u, v) = (320.0, 230.0)
    assert not desk.contains(desk.pixels_to_desk(np.array([[u, v]])))[0]


def test_intrinsics_of_another_image_size_are_refused() -> None:
    depth = np.full((480, 640), 1.0, np.float32)
    with pytest.raises(InputError, match="intrinsics are for 1280x960"):
        RGBDFrame(np.zeros((480, 640, 3), np.uint8), depth, Intrinsics(1200, 1200, 639.5, 479.5, 1280, 960))
    duck = SimpleNamespace(depth=depth, color=None, name="odd_K",
                           intrinsics=Intrinsics(1200, 1200, 639.5, 479.5, 1280, 960))
    with pytest.raises(InputError, match="1280x960") as e:
        find_desk(duck)
    assert e.value.where == "odd_K"
    # The right size but the principal point of a 1280x960 camera.
    with pytest.raises(InputError, match="principal point") as e:
        find_desk(_frame(depth, "cx_of_1280", Intrinsics(1200, 1200, 639.5, 479.5, 640, 480)))
    assert e.value.where == "cx_of_1280"


def test_params_round_trip_and_key() -> None:
    p = DeskParams(max_tilt_deg=40.0)
    assert DeskParams.from_dict(json.loads(json.dumps(p.to_dict()))) == p
    assert p.key() != DeskParams().key()
    with pytest.raises(InputError, match="unknown desk parameter"):
        DeskParams.from_dict({"no_such": 1})
    with pytest.raises(InputError, match="did you mean 'look_down_deg'"):
        DeskParams.from_dict({"look_down": 90})
    for bad, what in (({"stride": 2.5}, "integer"), ({"max_tilt_deg": "x"}, "number"),
                      ({"floor_gap_m": [1]}, "2 numbers"), ({"up": [0, 0]}, "three numbers"),
                      ({"up": [0, 0, 0]}, "three numbers")):
        with pytest.raises(InputError, match=what):
            DeskParams.from_dict(bad)
    q = DeskParams.from_dict({"up": [0, 0, -1], "floor_gap_m": [0.3, 1.0]}, base=p)
    assert q.up == (0.0, 0.0, -1.0) and q.floor_gap_m == (0.3, 1.0) and q.max_tilt_deg == 40.0
    assert DeskParams.from_dict(json.loads(json.dumps(q.to_dict()))) == q


# ------------------------------------------------------------------------------ library and CLI
def _capture(tmp: Path, real_data: Path, frames=("000000", "000007")) -> Path:
    """A UCN-layout capture folder: two real frames and one whose depth is all zero."""
    src = real_data / "backgrounds" / "ucn_tabletop"
    dst = tmp / "capture"
    dst.mkdir()
    shutil.copy(src / "camera_params.json", dst)
    for f in frames:
        shutil.copy(src / f"{f}-color.png", dst)
        shutil.copy(src / f"{f}-depth.png", dst)
    shutil.copy(src / "000000-color.png", dst / "000099-color.png")
    cv2.imwrite(str(dst / "000099-depth.png"), np.zeros((480, 640), np.uint16))
    return dst


@pytest.mark.real
def test_import_analyse_show(real_data: Path, tmp_path: Path, capsys) -> None:
    src = _capture(tmp_path, real_data)
    lib_dir = tmp_path / "lib"
    assert cli.main(["backgrounds", "import", str(src), "--layout", "ucn", "--into", str(lib_dir),
                     "--prefix", "ucn", "-q"]) == 0
    lib = BackgroundLibrary.open(lib_dir)
    assert lib.ids() == ["ucn_000000", "ucn_000007", "ucn_000099"]
    rec = lib.record("ucn_000000")
    np.testing.assert_allclose(rec.K, [[612.937, 0, 322.549], [0, 613.173, 248.158], [0, 0, 1]])
    assert rec.source["layout"] == "ucn" and rec.depth_scale > 0
    back = lib.load(rec)
    orig = load_frame(src / "000000-depth.png", "ucn")
    np.testing.assert_array_equal(np.isnan(back.depth), np.isnan(orig.depth))
    np.testing.assert_allclose(back.depth[back.valid], orig.depth[orig.valid], atol=1e-6)
    capsys.readouterr()

    assert cli.main(["backgrounds", "analyse", str(lib_dir), "-q"]) == 0
    out = capsys.readouterr().out
    assert "3 frame(s): 2 usable desk(s), 1 skipped" in out
    assert "ucn_000099: SKIPPED: " in out and "no usable depth" in out
    cached = sorted(p.name for p in (lib_dir / "analysis").iterdir())
    assert len(cached) == 3 and not any(".part" in p for p in cached)
    frame = lib.load("ucn_000000")
    key = analysis_key(frame, DeskParams())
    assert f"ucn_000000.{key}.json" in cached
    assert analyse_record(lib, rec).cached
    assert cli.main(["backgrounds", "analyse", str(lib_dir), "ucn_0000*", "-q"]) == 0
    assert "(cached)" in capsys.readouterr().out
    # A hint is kept in the library and keys a new cache entry; on the desk it changes nothing.
    auto = analyse_record(lib, lib.record("ucn_000007")).desk
    assert cli.main(["backgrounds", "analyse", str(lib_dir), "ucn_000007", "--hint", "ucn_000007=300,300",
                     "-q"]) == 0
    lib = BackgroundLibrary.open(lib_dir)
    assert lib.record("ucn_000007").hint_pixel == [300.0, 300.0]
    hinted = analyse_record(lib, lib.record("ucn_000007")).desk
    assert hinted.hint_pixel == (300.0, 300.0) and abs(hinted.offset - auto.offset) < 0.003
    assert len(list((lib_dir / "analysis").iterdir())) == 4
    capsys.readouterr()

    show_dir = tmp_path / "show"
    assert cli.main(["backgrounds", "show", str(lib_dir), "-o", str(show_dir), "-q"]) == 0
    pngs = sorted(show_dir.glob("*.png"))
    assert [p.stem for p in pngs] == lib.ids()
    assert all(image_io.load_color(p).shape == (480, 640, 3) for p in pngs)
    one = tmp_path / "one.png"
    assert cli.main(["backgrounds", "show", str(lib_dir), "ucn_000007", "-o", str(one), "-q"]) == 0
    assert one.is_file()


def test_analysis_key_follows_depth_k_and_params() -> None:
    depth = np.full((48, 64), 1.0, np.float32)
    K = Intrinsics(60.0, 60.0, 31.5, 23.5, 64, 48)
    f = RGBDFrame(np.zeros((48, 64, 3), np.uint8), depth, K, "a")
    k0 = analysis_key(f, DeskParams())
    assert analysis_key(f, DeskParams()) == k0
    assert analysis_key(f, DeskParams(max_tilt_deg=30)) != k0
    assert analysis_key(f, DeskParams(), hint_pixel=(3, 4)) != k0
    d2 = depth.copy()
    d2[0, 0] = 1.001
    assert analysis_key(RGBDFrame(f.color, d2, K, "a"), DeskParams()) != k0
    K2 = Intrinsics(61.0, 60.0, 31.5, 23.5, 64, 48)
    assert analysis_key(RGBDFrame(f.color, depth, K2, "a"), DeskParams()) != k0


def test_analyse_with_no_usable_desk_exits_1(tmp_path: Path, capsys) -> None:
    from reart_data.rgbd import save_frame

    lib_dir = tmp_path / "lib"
    lib = BackgroundLibrary.open(lib_dir, create=True)
    from samert.backgrounds import BackgroundRecord

    for name in ("empty", "wall"):
        z = np.full((120, 160), np.nan) if name == "empty" else np.full((120, 160), 1.2)
        K = Intrinsics(150.0, 150.0, 79.5, 59.5, 160, 120)
        frame = RGBDFrame(np.zeros((120, 160, 3), np.uint8), z.astype(np.float32), K, name)
        save_frame(lib_dir / "frames" / name, frame)
        lib.records.append(BackgroundRecord(name, name, f"frames/{name}", 160, 120, K.K.tolist(), 0.001,
                                            "reart"))
    lib.save()
    assert cli.main(["backgrounds", "analyse", str(lib_dir), "-q"]) == 1
    out = capsys.readouterr().out
    assert "empty: SKIPPED: no usable depth" in out and "wall: SKIPPED: " in out
    assert "2 frame(s): 0 usable desk(s), 2 skipped" in out
    rows = {line.split()[0]: line for line in out.splitlines()[-2:]}   # the table's rows
    assert set(rows) == {"empty", "wall"} and all(" refused " in r for r in rows.values())
    assert "no usable depth" in rows["empty"]


@pytest.mark.real
def test_import_with_wrong_intrinsics_names_each_frame(real_data: Path, tmp_path: Path, capsys) -> None:
    src = _capture(tmp_path, real_data, frames=("000001",))
    (src / "camera_params.json").write_text(json.dumps({"img_width": 1280, "img_height": 960, "fx": 1225.9,
                                                        "fy": 1226.3, "x_offset": 645.1, "y_offset": 496.3}))
    rc = cli.main(["backgrounds", "import", str(src), "--layout", "ucn", "--into", str(tmp_path / "lib"),
                   "-q"])
    out = capsys.readouterr().out
    assert rc == 1 and "imported 0 frame(s)" in out
    assert out.count("intrinsics are for 1280x960") == 2 and "000001-depth.png" in out
