"""Desks you can trust on captures the toolkit has never seen: right, or refused with the reason.

One fixture per failure class, each built from real frames (``tests/desk_views.py``):

* views the captures never had: the point cloud of a real frame seen by a virtual camera straight
  above the desk, past vertical, and rolled; the true desk is the one found on the original frame,
  transformed;
* a noisy plane planted along the top image border, parallel to the real table and 0.36-0.75 m
  above it (the planted plane is seen edge-on: the old finder called the table "floor" and took the
  strip, 70-80 cm off, or refused the frame);
* depth in the wrong units (millimetres read as /5000: every depth x 0.2);
* the 7-Scenes kitchen sequence: the desk of each frame, mapped to the world by the frame's pose,
  agrees with the others.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from desk_views import load_real_frame, look_at_desk, plane_in, plant_plane, reproject

from reart_data.errors import InputError
from reart_data.rgbd import RGBDFrame, list_frames, load_frame, save_frame
from reart_data.shards import iter_samples
from reart_data.transforms import invert
from samert import cli
from samert.backgrounds import BackgroundLibrary, BackgroundRecord, analyse_record, analysis_key, set_overrides
from samert.desk import Desk, DeskParams, NoDeskError, find_desk
from samert.placement import unseen_instances


@pytest.fixture(scope="module")
def original(real_data: Path):
    """name -> (frame, its desk), each real frame analysed once."""
    cache: dict[str, tuple[RGBDFrame, Desk]] = {}

    def get(name: str):
        if name not in cache:
            frame = load_real_frame(real_data, name)
            cache[name] = (frame, find_desk(frame))
        return cache[name]

    return get


def _agree(desk: Desk, normal: np.ndarray, offset: float) -> tuple[float, float]:
    """(angle deg, offset difference m) between a found desk and the true plane."""
    angle = float(np.degrees(np.arccos(np.clip(desk.normal @ normal, -1.0, 1.0))))
    return angle, abs(desk.offset - offset)


# ------------------------------------------------------------------------- any viewing angle
# (frame, degrees below the horizontal: 90 straight down, more past vertical; roll about the axis)
VIEWS = [("ucn_tabletop/000002", 90, 0), ("ucn_tabletop/000002", 110, 0), ("ucn_tabletop/000002", 45, 90),
         ("ucn_tabletop/000007", 90, 37), ("ucn_tabletop/000007", 130, 0), ("ucn_tabletop/000007", 60, -120),
         ("ycbvideo_posecnn/000005", 90, 180), ("ycbvideo_posecnn/000005", 150, 60)]


@pytest.mark.real
@pytest.mark.parametrize(("name", "down", "roll"), VIEWS)
def test_any_viewing_angle_finds_the_transformed_desk(original, name: str, down: float, roll: float) -> None:
    """No up is given: it is estimated from the planes, whatever the look and the roll. Measured
    (ALGORITHM_VERSION 3) worst: normal 0.89 deg (ycbv 000005 rolled 180) and offset 0.38 cm
    (ycbv 000005 150 deg down) from the truth; with the up given 0.89 deg, tilt 0.89 deg."""
    frame, d0 = original(name)
    T_cam_vcam = look_at_desk(d0.T_cam_desk, down, roll, 0.6)
    view = reproject(frame, T_cam_vcam, name=f"{name}_down{down}_roll{roll}")
    n_true, d_true = plane_in(invert(T_cam_vcam), d0.normal, d0.offset)
    desk = find_desk(view)
    angle, dd = _agree(desk, n_true, d_true)
    assert angle < 1.0 and dd < 0.0045, f"{view.name}: {angle:.2f} deg, {100 * dd:.2f} cm"
    assert desk.up_source == "planes" and desk.confidence >= 0.5
    # The same view with its up given (an IMU, a calibrated rig): the same desk, judged against it.
    view.up = n_true
    known = find_desk(view)
    assert known.up_source == "frame" and _agree(known, n_true, d_true)[0] < 1.0
    assert known.tilt_deg < 1.0


@pytest.mark.real
def test_a_hint_defines_up_where_none_is_known(original) -> None:
    """Straight down, a hint on the table takes it (the old finder refused it as 'not horizontal');
    with a level camera's up given, the same plane is refused as not horizontal."""
    frame, d0 = original("ucn_tabletop/000002")
    T = look_at_desk(d0.T_cam_desk, 90, 0, 0.6)
    view = reproject(frame, T, name="top")
    n_true, d_true = plane_in(invert(T), d0.normal, d0.offset)
    uv = view.intrinsics.project(-n_true * d_true)          # the pixel straight below the camera
    desk = find_desk(view, hint_pixel=(float(uv[0]), float(uv[1])))
    assert desk.rule == "hint pixel" and _agree(desk, n_true, d_true)[0] < 0.4  # measured 0.32 deg
    view.up = np.array([0.0, -1.0, 0.0])
    with pytest.raises(NoDeskError, match="hint pixel is not horizontal"):
        find_desk(view, hint_pixel=(float(uv[0]), float(uv[1])))


# ---------------------------------------------------------------- planes that earn their place
# (frame, planted plane's height above the table (m), image rows it covers); the old finder (v2)
# got TUM 76 cm off and ucn 000008 36 cm off (the strip as the desk), and refused ucn 000006
# (the table "at the floor's level" once the strip made it a floor).
STRIPS = [("formats/TUM", 0.75, 16), ("ucn_tabletop/000008", 0.36, 16), ("ucn_tabletop/000006", 0.36, 16)]


@pytest.mark.real
@pytest.mark.parametrize(("name", "gap", "rows"), STRIPS)
def test_a_noisy_border_strip_neither_wins_nor_vetoes(original, name: str, gap: float, rows: int) -> None:
    frame, d0 = original(name)
    mask = np.zeros(frame.depth.shape, bool)
    mask[:rows] = True
    planted = plant_plane(frame, mask, d0.normal, d0.offset - gap, noise_m=0.02, name=f"{name}_strip")
    desk = find_desk(planted)
    angle, dd = _agree(desk, d0.normal, d0.offset)
    # measured worst 0.036 deg and 0.16 cm from the desk of the untouched frame
    assert angle < 0.05 and dd < 0.002, f"{name}: {angle:.3f} deg, {100 * dd:.2f} cm"
    # The planted plane, however RANSAC fitted it: on its height, or mostly along the border.
    strip = [c for c in desk.candidates if abs(c["offset"] - (d0.offset - gap)) < 0.05 or c["border"] > 0.4]
    assert strip and all(c["verdict"].startswith("not credible") for c in strip), strip
    assert not any(c["verdict"].startswith("floor") and abs(c["offset"] - d0.offset) < 0.02
                   for c in desk.candidates)
    # Floor and table: the real floor of these frames is still the floor.
    if name in ("formats/TUM", "ucn_tabletop/000006"):
        assert any(c["verdict"].startswith("floor (a parallel plane") for c in desk.candidates)


@pytest.mark.real
@pytest.mark.parametrize("box", [(40, 120, 260, 380), (60, 140, 40, 160)])
def test_a_surface_above_the_desk_does_not_make_it_the_floor(original, box) -> None:
    """Floor and table (TUM): a clean level surface planted 0.38 m above the desk (a shelf, a
    mattress above a bench) made version 2 call the desk "floor" and take the shelf (38-40 cm off).
    The floor is the lowest level surface: a desk with the floor under it is not one."""
    frame, d0 = original("formats/TUM")
    r0, r1, c0, c1 = box
    mask = np.zeros(frame.depth.shape, bool)
    mask[r0:r1, c0:c1] = True
    planted = plant_plane(frame, mask, d0.normal, d0.offset - 0.38, noise_m=0.002, name="TUM_shelf")
    desk = find_desk(planted)
    angle, dd = _agree(desk, d0.normal, d0.offset)
    assert angle < 0.03 and dd < 0.001, f"{angle:.3f} deg, {100 * dd:.2f} cm"  # measured 0.018 deg, 0.07 cm
    shelf = [c for c in desk.candidates if abs(c["offset"] - (d0.offset - 0.38)) < 0.02]
    assert shelf and shelf[0]["verdict"] == "candidate"          # credible, level: only smaller
    floor = [c for c in desk.candidates if c["verdict"].startswith("floor")]
    assert floor and all(c["offset"] > desk.offset + 0.3 for c in floor)


@pytest.mark.real
def test_a_desk_nearer_than_20_cm_is_refused_with_the_likely_cause(original) -> None:
    """Millimetre depth read as /5000: every depth x 0.2, the table 0.14 m from the camera (the old
    finder took the scaled floor instead, 35 cm off the scaled table)."""
    frame, _ = original("ucn_tabletop/000000")
    scaled = RGBDFrame(frame.color, frame.depth * 0.2, frame.intrinsics, "mm_as_5000")
    with pytest.raises(NoDeskError, match=r"0\.1\d\d m from the camera.*millimetres read as /5000") as e:
        find_desk(scaled)
    assert e.value.where == "mm_as_5000" and e.value.details["offset"] < 0.2


# ------------------------------------------------------------------------------ 7-Scenes
@pytest.mark.real
def test_seven_scenes_desks_agree_in_the_world(real_data: Path) -> None:
    """Every 12th frame of the kitchen sequence (8 of 95): each desk, mapped to the world by the
    frame's camera-to-world pose, agrees with every other within 2 deg and 0.9 cm (the two planes'
    distance halfway between the desk origins) and with the others' consensus (median normal;
    median height of their origins along it) within 1.5 deg and 0.5 cm, or the frame is refused.
    Measured on these 8 (ALGORITHM_VERSION 3): pairwise worst 1.78 deg and 0.79 cm, against the
    consensus 1.36 deg and 0.45 cm. On all 95 (``python bench/desks.py``): 95 found; pairwise
    worst 2.86 deg and 1.28 cm; against the consensus worst 1.96 deg and 0.92 cm."""
    paths = list_frames(real_data / "sequences" / "sevenscenes_redkitchen", "7scenes")
    assert len(paths) == 95
    normals, origins, refused = [], [], []
    for p in paths[::12]:
        f = load_frame(p, "7scenes")
        try:
            d = find_desk(f)
        except NoDeskError as e:
            refused.append(e.what)
            continue
        R, t = f.T_world_cam[:3, :3], f.T_world_cam[:3, 3]
        normals.append(R @ d.normal)
        origins.append(R @ d.T_cam_desk[:3, 3] + t)
    N, O = np.array(normals), np.array(origins)
    assert len(N) >= 7, refused            # measured: 8 of 8 found
    angle = np.degrees(np.arccos(np.clip(N @ N.T, -1.0, 1.0)))
    mid = (O[:, None, :] + O[None, :, :]) / 2
    h = np.einsum("jk,ijk->ij", N, mid) - np.einsum("jk,jk->j", N, O)[None, :]   # above plane j
    assert angle.max() <= 2.0 and np.abs(h - h.T).max() <= 0.009, (angle.max(), np.abs(h - h.T).max())
    for i in range(len(N)):
        others = np.delete(np.arange(len(N)), i)
        m = np.median(N[others], axis=0)
        m /= np.linalg.norm(m)
        a = np.degrees(np.arccos(np.clip(N[i] @ m, -1.0, 1.0)))
        height = O[i] @ m - np.median(O[others] @ m)
        assert a <= 1.5 and abs(height) <= 0.005, (i, a, height)


# ------------------------------------------------------------------- overrides reach the job
def _top_down_library(tmp: Path, original, names=("ucn_tabletop/000002", "ucn_tabletop/000007")) -> Path:
    """A background library of real frames seen straight down (up (0, 0, -1) in their camera)."""
    root = tmp / "topdown"
    lib = BackgroundLibrary.open(root, create=True)
    for name in names:
        frame, d0 = original(name)
        view = reproject(frame, look_at_desk(d0.T_cam_desk, 90, 0, 0.6), name=name.replace("/", "_") + "_top")
        save_frame(root / "frames" / view.name, view, depth_scale=0.0001, exr=True)
        K = view.intrinsics
        lib.records.append(BackgroundRecord(view.name, view.name, f"frames/{view.name}", K.width, K.height,
                                            K.K.tolist(), 0.0001, "reart"))
    lib.save()
    return root


@pytest.mark.real
def test_frame_overrides_are_stored_and_key_the_cache(original, tmp_path: Path, capsys) -> None:
    root = _top_down_library(tmp_path, original, names=("ucn_tabletop/000002",))
    lib = BackgroundLibrary.open(root)
    (rec,) = lib.records
    auto = analyse_record(lib, rec)
    assert auto.ok and auto.desk.up_source == "planes"
    assert cli.main(["backgrounds", "set", str(root), rec.id, "--hint", "320,240", "--param", "up=0,0,-1",
                     "--param", "min_confidence=0.6", "-q"]) == 0
    lib = BackgroundLibrary.open(root)
    rec = lib.record(rec.id)
    assert rec.hint_pixel == [320.0, 240.0] and rec.params == {"up": [0.0, 0.0, -1.0], "min_confidence": 0.6}
    frame = lib.load(rec)
    key = analysis_key(frame, rec.desk_params(), rec.hint_pixel)
    assert key != auto.key
    res = analyse_record(lib, rec)
    assert res.ok and res.key == key and res.desk.rule == "hint pixel" and res.desk.up_source == "parameter"
    assert (root / "analysis" / f"{rec.id}.{key}.json").is_file()
    # Bad overrides are refused in one line, naming the frame; nothing is stored.
    with pytest.raises(InputError, match="unknown desk parameter 'look_down'.*look_down_deg") as e:
        set_overrides(lib, rec.id, params={"look_down": 90})
    assert e.value.where == rec.id
    assert cli.main(["backgrounds", "set", str(root), rec.id, "--param", "up=1,2", "-q"]) == 2
    assert BackgroundLibrary.open(root).record(rec.id).params == rec.params
    # The table analyse ends with: one row per frame with the rule that decided.
    capsys.readouterr()
    assert cli.main(["backgrounds", "analyse", str(root), "-q"]) == 0
    out = capsys.readouterr().out
    head = next(line for line in out.splitlines() if line.startswith("frame "))
    assert all(w in head for w in ("result", "area m^2", "rms mm", "tilt deg", "conf", "rule", "reason"))
    row = next(line for line in out.splitlines() if line.startswith(rec.id))
    assert " found " in row and "hint pixel" in row


@pytest.mark.real
def test_a_job_on_top_down_frames_with_desk_parameters(original, real_data: Path, tmp_path: Path) -> None:
    from reart_data.validate import validate
    from samert.config import load_config
    from samert.job import generate

    root = _top_down_library(tmp_path, original)
    cfg = {
        "seed": 3, "images": 2, "shard_size": 2,
        "models": {"library": str(real_data / "articulated"), "categories": ["stapler", "box"], "split": "all"},
        "backgrounds": {"library": str(root)},
        "placement": {"objects_per_image": [1, 2], "size_m": {"default": [0.12, 0.2]},
                      "images_per_arrangement": 2},
        "noise": {"enabled": False},
    }
    path = tmp_path / "job.yaml"
    # The desk: section reaches the analysis: a confidence no desk reaches refuses every frame.
    path.write_text(yaml.safe_dump({**cfg, "desk": {"min_confidence": 1.01}}))
    with pytest.raises(InputError, match="no usable backgrounds.*doubtful desk"):
        generate(load_config(path), tmp_path / "refused", workers=1, progress=False)
    assert not (tmp_path / "refused" / "manifest.json").exists()
    path.write_text(yaml.safe_dump({**cfg, "desk": {"foo": 1}}))
    with pytest.raises(InputError, match="'desk': unknown desk parameter 'foo'"):
        load_config(path)
    # The rig's up, given once for the library: the job runs and its samples validate.
    path.write_text(yaml.safe_dump({**cfg, "desk": {"up": [0.0, 0.0, -1.0], "min_confidence": 0.6}}))
    job = load_config(path)
    assert job.desk_params() == DeskParams(up=(0.0, 0.0, -1.0), min_confidence=0.6)
    out = tmp_path / "out"
    summary = generate(job, out, workers=1, progress=False)
    assert summary.images == 2
    report = validate(out)
    assert report.ok, report.failures
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["desk"] == {"up": [0.0, 0.0, -1.0], "min_confidence": 0.6}
    lib = BackgroundLibrary.open(root)
    for rec in lib.records:   # the analysis the job used is the one keyed by its desk parameters
        key = analysis_key(lib.load(rec), job.desk_params(), None)
        assert (root / "analysis" / f"{rec.id}.{key}.json").is_file()
    samples = list(iter_samples(out))
    assert all(unseen_instances(s.labels) == {} and s.labels["instances"] for s in samples)
    assert all(i["pixels_visible"] >= 1 for s in samples for i in s.labels["instances"])
    # Instances a sample would not show are dropped and the sample rendered again without them:
    # with a minimum no instance reaches, every one is dropped and the samples still validate.
    strict = {**cfg, "placement": {**cfg["placement"], "min_visible_px": 10**6},
              "desk": {"up": [0.0, 0.0, -1.0]}}
    path.write_text(yaml.safe_dump(strict))
    out2 = tmp_path / "out_strict"
    generate(load_config(path), out2, workers=1, progress=False)
    report = validate(out2)
    assert report.ok, report.failures
    for s in iter_samples(out2):
        assert s.labels["instances"] == [] and s.labels["dropped"]
        assert all(d["reason"].startswith("fewer than 1000000 visible") for d in s.labels["dropped"])
        assert not (s.instance > 0).any()


def test_unseen_instances_names_the_rule() -> None:
    K = [[500.0, 0, 320.0], [0, 500.0, 240.0], [0, 0, 1]]

    def inst(id_, t, px):
        return {"id": id_, "pixels_visible": px, "naocs_pose": {"R": np.eye(3).tolist(), "t": t, "s": 0.2}}

    labels = {"K": K, "image": {"width": 640, "height": 480},
              "instances": [inst(1, [-0.1, -0.1, 0.9], 500),        # centre (0, 0, 1): the image centre
                            inst(2, [-0.1, -0.1, 0.9], 0),          # nothing visible
                            inst(3, [0.6, -0.1, 0.9], 40),          # centre at u = 670: outside
                            inst(4, [-0.1, -0.1, -0.5], 40)]}       # behind the camera
    assert unseen_instances(labels) == {2: "fewer than 1 visible pixel(s)", 3: "centre outside the image",
                                        4: "centre outside the image"}
    assert set(unseen_instances(labels, min_visible_px=501)) == {1, 2, 3, 4}
