"""Labelling real RGB-D videos (reart_data.track): clicks + ICP, propagation, output in the shard format.

The semi-real sequence: the real 7-Scenes redkitchen video (real colour and depth, real hand-held
camera motion, ground-truth camera poses) with a bundled articulated model (box_01) placed on its
table in the world frame, composited into every frame with the true camera pose by samert (real
occlusion, the depth-sensor model on). The tool gets the composited frames only, no pose. samert is
imported here to MAKE the test data; the tool (reart_data.track) never imports it.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
BOX = ROOT / "assets/models/box/box_01/model.urdf"
STAPLER = ROOT / "assets/models/stapler/stapler_01/model.urdf"
SEQ = "sequences/sevenscenes_redkitchen"
STRIDE = 3          # every 3rd frame of the 95 (5 Hz; the 95 are every 2nd of the 30 Hz video)
N_FRAMES = 16
SUBSAMPLE = 1       # full 640x480: clicks and limits are in its pixels


@dataclass
class SemiReal:
    frames: list            # RGBDFrame for the tool: composited colour and depth, NO pose
    T_cam_model: list       # ground truth per frame (4x4, metres)
    T_cam_link: list        # ground truth per frame {link: 4x4}
    q: list                 # ground truth joint states per frame
    T_world_cam: list       # ground-truth camera poses
    clicks_model: np.ndarray  # (3, 3) model-frame points (metres) to click
    clicks_px: np.ndarray     # (3, 2) their true pixels in frame 0
    model_path: Path


def subsample_frame(frame, k: int):
    """Every k-th pixel (exact: the camera's pixel centres (k u, k v)); keeps the pose."""
    from reart_data.camera import Intrinsics
    from reart_data.frame import RGBDFrame

    K = frame.intrinsics
    Ks = Intrinsics(K.fx / k, K.fy / k, K.cx / k, K.cy / k, K.width // k, K.height // k)
    return RGBDFrame(np.ascontiguousarray(frame.color[::k, ::k]), np.ascontiguousarray(frame.depth[::k, ::k]),
                     Ks, frame.name, frame.source, frame.T_world_cam)


def _table(frame0):
    """The table plane in frame 0 (RANSAC on the lower half of the image), normal up (to the camera)."""
    import open3d as o3d

    pts = frame0.points()[frame0.height // 2:].reshape(-1, 3)
    pts = pts[np.isfinite(pts[:, 2])]
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    o3d.utility.random.seed(0)
    (a, b, c, d), _ = pc.segment_plane(0.01, 3, 1000)
    n = np.array([a, b, c])
    if d < 0:       # the camera centre (origin) is on the + side
        n, d = -n, -d
    return n, d


@lru_cache(maxsize=4)
def semi_real(real_root: str, model_path: str = str(BOX), joint_change: bool = False,
              n_frames: int = N_FRAMES, stride: int | None = None) -> SemiReal:
    """Composite ``model_path`` (fixed on the table) into the redkitchen frames (every ``stride``-th,
    default ``STRIDE``), see the module doc."""
    from reart_data.frame import RGBDFrame
    from reart_data.model import ArticulatedModel
    from reart_data.rgbd import list_frames, load_frame
    from reart_data.transforms import apply, invert, make_T
    from samert.sample import SampleMaker, SampleParams
    from samert.scene import DeskPlane, LightSpec, PlacedInstance, Scene

    paths = list_frames(Path(real_root) / SEQ, "7scenes")[::stride or STRIDE][:n_frames]
    real = [load_frame(p, "7scenes") for p in paths]
    if SUBSAMPLE > 1:
        real = [subsample_frame(f, SUBSAMPLE) for f in real]
    model = ArticulatedModel.from_urdf(model_path)
    (joint,) = model.movable_joints
    n0, d0 = _table(real[0])
    T_w0 = real[0].T_world_cam
    # A table spot seen in every frame: of the table points of frame 0 that project well inside
    # every image, the nearest to the first camera.
    K = real[0].intrinsics
    pts0 = real[0].points()
    on_table = np.abs(pts0 @ n0 + d0) < 0.008
    vs, us = np.nonzero(on_table[K.height // 3:])
    cand = pts0[vs + K.height // 3, us][::7]
    margin = np.full(len(cand), np.inf)
    for f in real:
        pc = apply(invert(f.T_world_cam) @ T_w0, cand)
        uv = f.intrinsics.project(pc)
        margin = np.minimum(margin, np.min([uv[:, 0], f.width - uv[:, 0], uv[:, 1], f.height - uv[:, 1]], axis=0))
    ok = np.flatnonzero(margin > 0.15 * K.width)         # seen well inside every frame ...
    assert len(ok), "no table spot is seen in every frame"
    best = cand[ok[np.argmin(cand[ok, 2])]]               # ... and the nearest such spot
    lo = model.object_norm.bounds[0]
    z = n0
    x = np.cross([0.0, 0.0, 1.0], z)        # the box's front roughly across the view
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T_c0_model = make_T(np.stack([x, y, z], axis=1), best - z * lo[2])
    T_world_model = T_w0 @ T_c0_model
    maker = SampleMaker(SampleParams())
    out = SemiReal([], [], [], [], [], np.zeros((3, 3)), np.zeros((3, 2)), Path(model_path))
    for i, f in enumerate(real):
        q = 0.35
        if joint_change:   # the lid opens half-way through: 0.35 -> 1.0 rad over a quarter of the frames
            q = 0.35 + float(np.clip((i - n_frames // 2 + 1) / (n_frames // 4), 0.0, 1.0)) * 0.65
        T_cm = invert(f.T_world_cam) @ T_world_model
        links = {n: T_cm @ T for n, T in model.link_poses({joint: q}).items()}
        inst = PlacedInstance(1, model.name, str(model_path), "box", 1.0, {joint: q}, T_cm, links)
        R = invert(f.T_world_cam) @ T_w0
        n = R[:3, :3] @ n0
        d = d0 - float(n @ R[:3, 3])
        scene = Scene(sample_index=i, seed=1000 + i, background_id=f.name, intrinsics=f.intrinsics,
                      desk_plane=DeskPlane(n, d), instances=[inst],
                      lights=[LightSpec((0.3, 0.6, 1.0), (1, 1, 1), 0.8)])
        sample, _ = maker.make(scene, f)
        if i == 0:
            sample0 = sample
        out.frames.append(RGBDFrame(sample.rgb, sample.depth, f.intrinsics, f.name))
        out.T_cam_model.append(T_cm)
        out.T_cam_link.append(links)
        out.q.append({joint: q})
        out.T_world_cam.append(f.T_world_cam)
    # Three points to click: spread over the visible base of frame 0 (its part map), inside its
    # edges; the model points from the NOCS map (the base does not move with the joint).
    base_id = 1
    m0 = (sample0.part == base_id) & (sample0.instance == 1)
    import cv2

    m0 = cv2.erode(m0.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    vs, us = np.nonzero(m0)
    uv = np.stack([us, vs], axis=1).astype(float)
    a = uv[np.argmin(uv[:, 0] + uv[:, 1])]
    b = uv[np.argmax(uv[:, 0] - uv[:, 1])]
    line = (b - a) / np.linalg.norm(b - a)
    off = np.abs((uv - a) @ np.array([-line[1], line[0]]))
    c = uv[np.argmax(off)]
    picks = np.array([a, b, c])
    link = model.parts[0]
    T_link_nocs = np.linalg.inv(model.T_nocs_link(link))
    pts = [apply(T_link_nocs, sample0.nocs[int(v), int(u)].astype(float)) for u, v in picks]
    out.clicks_px = picks
    out.clicks_model = np.array(pts)     # the base link frame is the model frame
    return out


# ------------------------------------------------------------------------------ measuring
LIMIT_DEG, LIMIT_MM, LIMIT_JOINT_DEG = 2.0, 5.0, 2.0


def perturbed(px: np.ndarray, by: float, seed: int) -> np.ndarray:
    """Clicks moved by ``by`` pixels each, in random directions."""
    ang = np.random.default_rng(seed).uniform(0, 2 * np.pi, len(px))
    return px + by * np.stack([np.cos(ang), np.sin(ang)], axis=1)


def frame_errors(fitter, T_cam_model, q, data: SemiReal, k: int) -> dict:
    """Per-part rotation (deg) and translation (mm) errors, joint error (deg) of one frame's fit."""
    from reart_data.transforms import rotation_angle

    links = fitter.T_cam_link(T_cam_model, q)
    gt = data.T_cam_link[k]
    rot = [float(np.degrees(rotation_angle(links[n][:3, :3], gt[n][:3, :3]))) for n in fitter.model.parts]
    tra = [float(np.linalg.norm(links[n][:3, 3] - gt[n][:3, 3]) * 1000) for n in fitter.model.parts]
    joint = max(abs(float(np.degrees(q[n] - data.q[k][n]))) for n in data.q[k])
    ok = max(rot) <= LIMIT_DEG and max(tra) <= LIMIT_MM and joint <= LIMIT_JOINT_DEG
    return {"rot": rot, "tra": tra, "joint": joint, "ok": ok}


def camera_errors(labels, data: SemiReal) -> np.ndarray:
    """(N, 2) (mm, deg): the estimated camera pose (in the first camera's frame) against the
    ground truth."""
    from reart_data.transforms import invert, rotation_angle

    out = []
    for lab in labels:
        gt = invert(data.T_world_cam[0]) @ data.T_world_cam[lab.index]
        out.append((np.linalg.norm(gt[:3, 3] - lab.T_anchor_cam[:3, 3]) * 1000,
                    np.degrees(rotation_angle(gt[:3, :3], lab.T_anchor_cam[:3, :3]))))
    return np.array(out)


def table_row(name: str, errs: list[dict], labels, cam: np.ndarray | None) -> str:
    rot = np.array([e["rot"] for e in errs])
    tra = np.array([e["tra"] for e in errs])
    joint = np.array([e["joint"] for e in errs])
    within = 100.0 * np.mean([e["ok"] for e in errs])
    flagged = sum(1 for lab in labels if not lab.kept)
    parts = " | ".join(f"{np.median(rot[:, i]):.2f} / {rot[:, i].max():.2f} deg, {np.median(tra[:, i]):.1f} / "
                       f"{tra[:, i].max():.1f} mm" for i in range(rot.shape[1]))
    c = "" if cam is None else f" | camera {np.median(cam[:, 0]):.0f} / {cam[:, 0].max():.0f} mm, " \
                               f"{np.median(cam[:, 1]):.2f} / {cam[:, 1].max():.2f} deg"
    return (f"TRACK {name}: frames {len(errs)} | parts (median / max) {parts} | joint {np.median(joint):.2f} / "
            f"{joint.max():.2f} deg | within limits {within:.0f} % | poor (left out) {flagged}{c}")


def run_sequence(data: SemiReal, clicks_px: np.ndarray, model_path=BOX, clicks_model=None, settings=None):
    from reart_data.model import ArticulatedModel
    from reart_data.track import Correction, ModelFitter, SequenceLabeller

    fitter = ModelFitter(ArticulatedModel.from_urdf(model_path), settings=settings)
    model_pts = data.clicks_model if clicks_model is None else clicks_model
    labels = SequenceLabeller(fitter).label(data.frames, {0: Correction(clicks_px, model_pts)})
    return fitter, labels


# ------------------------------------------------------------------------------ no real data
def test_click_and_correction_parsing():
    from reart_data.errors import InputError
    from reart_data.track import parse_clicks, parse_correction

    uv, xyz = parse_clicks(["10,20:0.1,0,0", "30,40:0,0.1,0", "5,6:0,0,0.1"])
    assert uv.shape == (3, 2) and xyz.shape == (3, 3) and xyz[1, 1] == 0.1
    k, c = parse_correction("7:lid_hinge=0.5")
    assert k == 7 and c.q == {"lid_hinge": 0.5} and c.pixels is None
    k, c = parse_correction("3:1,2:0,0,0;3,4:0.1,0,0;5,6:0,0.1,0")
    assert k == 3 and c.pixels.shape == (3, 2)
    for bad in (["1,2:0,0,0", "3,4:0,0,0"], ["1,2;0,0,0"] * 3, ["1,x:0,0,0"] * 3):
        with pytest.raises(InputError):
            parse_clicks(bad)
    with pytest.raises(InputError):
        parse_correction("x:lid=1")


def test_coarse_pose_and_fit_on_a_rendered_frame():
    """A model rendered alone at a known pose and joint state: 3 exact clicks give the pose, ICP
    from a pose 1 cm / 4 deg off and the lid 0.1 rad off recovers pose and joint; a shifted model
    is poor."""
    from reart_data.camera import Intrinsics
    from reart_data.frame import RGBDFrame
    from reart_data.model import ArticulatedModel
    from reart_data.track import ModelFitter, coarse_pose
    from reart_data.transforms import apply, axis_angle, make_T, rotation_angle

    model = ArticulatedModel.from_urdf(BOX)
    fitter = ModelFitter(model)
    K = Intrinsics(500.0, 500.0, 159.5, 119.5, 320, 240)
    T = make_T(axis_angle([1, 0, 0], 2.3) @ axis_angle([0, 0, 1], 0.4), [0.0, 0.0, 0.7])
    q = {"lid_hinge": 0.5}
    out = fitter.render(K, T, q)
    depth = np.where(np.isfinite(out.depth), out.depth, 1.2).astype(np.float32)   # a wall behind
    frame = RGBDFrame(np.zeros((240, 320, 3), np.uint8), depth, K, "rendered")
    base = out.part_id == 1
    vs, us = np.nonzero(base)
    picks = [np.argmin(us), np.argmax(us), np.argmax(vs)]
    px = np.stack([us[picks], vs[picks]], axis=1).astype(float)
    pts = apply(np.linalg.inv(model.T_nocs_link(model.parts[0])), out.nocs[vs[picks], us[picks]].astype(float))
    T0 = coarse_pose(frame, px, pts)
    assert np.degrees(rotation_angle(T0[:3, :3], T[:3, :3])) < 1.0
    assert np.linalg.norm(T0[:3, 3] - T[:3, 3]) < 0.003
    start = make_T(axis_angle([0.3, 1, 0.2], np.radians(4)), [0.008, -0.005, 0.004]) @ T
    fit = fitter.fit(frame, start, {"lid_hinge": 0.4})
    assert not fit.poor, fit.reason
    assert np.degrees(rotation_angle(fit.T_cam_model[:3, :3], T[:3, :3])) < 0.3
    assert np.linalg.norm(fit.T_cam_model[:3, 3] - T[:3, 3]) < 0.001
    assert abs(fit.q["lid_hinge"] - 0.5) < np.radians(0.3)
    off = fitter.quality(frame, make_T(t=[0.05, 0, 0]) @ T, q)
    assert off.poor and off.inlier_share < 0.9


# ------------------------------------------------------------------------------ semi-real video
@pytest.mark.slow
def test_semi_real_sequence_5px_clicks(real_data):
    """Every part within 2 deg / 5 mm and the joint within 2 deg on >= 95 % of the frames."""
    data = semi_real(str(real_data))
    t0 = time.perf_counter()
    fitter, labels = run_sequence(data, perturbed(data.clicks_px, 5.0, seed=1))
    seconds = (time.perf_counter() - t0) / len(labels)
    errs = [frame_errors(fitter, lab.fit.T_cam_model, lab.fit.q, data, lab.index) for lab in labels]
    cam = camera_errors(labels, data)
    print("\n" + table_row("5px clicks", errs, labels, cam) + f" | {seconds:.2f} s per frame")
    assert np.mean([e["ok"] for e in errs]) >= 0.95
    assert all(lab.kept for lab, e in zip(labels, errs, strict=True) if e["ok"])
    # Every frame whose labels are off is flagged poor (not kept).
    assert all(not lab.kept for lab, e in zip(labels, errs, strict=True) if not e["ok"])


@pytest.mark.slow
def test_clicks_off_by_15px_converge_or_say_poor(real_data):
    """Clicks 15 px off: the first-frame fit is within the limits, or it is reported poor."""
    from reart_data.model import ArticulatedModel
    from reart_data.track import ModelFitter, coarse_pose

    data = semi_real(str(real_data))
    fitter = ModelFitter(ArticulatedModel.from_urdf(BOX))
    outcomes = []
    for seed in range(2):
        px = perturbed(data.clicks_px, 15.0, seed=seed)
        fit = fitter.fit_start(data.frames[0], coarse_pose(data.frames[0], px, data.clicks_model))
        e = frame_errors(fitter, fit.T_cam_model, fit.q, data, 0)
        outcomes.append((e["ok"], fit.poor))
        print(f"\nTRACK 15px seed {seed}: rot {max(e['rot']):.2f} deg, tra {max(e['tra']):.1f} mm, joint "
              f"{e['joint']:.2f} deg, residual {fit.residual_mm:.2f} mm, inliers {fit.inlier_share:.3f}, "
              f"poor {fit.poor} {fit.reason}")
        assert e["ok"] or fit.poor, "a wrong fit must be reported poor"
        assert not (e["ok"] and fit.poor), "a right fit must not be reported poor"
    assert any(ok for ok, _ in outcomes), "at least one of the 15 px click sets converges"


@pytest.mark.slow
def test_wrong_model_is_rejected_by_its_residual(real_data):
    """A stapler fitted to the box (its clicks at the same places of its own NAOCS box) is poor."""
    from reart_data.model import ArticulatedModel
    from reart_data.track import ModelFitter, coarse_pose

    data = semi_real(str(real_data))
    box = ArticulatedModel.from_urdf(BOX)
    for path in (STAPLER, ROOT / "assets/models/drawer/drawer_01/model.urdf"):
        wrong = ArticulatedModel.from_urdf(path)
        pts = wrong.object_norm.from_nocs(box.object_norm.to_nocs(data.clicks_model))
        fit = ModelFitter(wrong).fit_start(data.frames[0], coarse_pose(data.frames[0], data.clicks_px, pts))
        print(f"\nTRACK wrong model {path.parent.name}: residual {fit.residual_mm:.2f} mm, inliers "
              f"{fit.inlier_share:.3f}, pixels {fit.pixels} -> poor {fit.poor}: {fit.reason}")
        assert fit.poor   # the right model on the same frame and clicks is not: the 5 px test


@pytest.mark.slow
def test_joint_change_is_followed_or_flagged(real_data):
    """The lid opens from 0.35 to 1.0 rad half-way through: every frame is within the limits or
    flagged (left out as poor, or marked as a frame where the joint moves), and most are within."""
    data = semi_real(str(real_data), joint_change=True)
    fitter, labels = run_sequence(data, perturbed(data.clicks_px, 5.0, seed=1))
    errs = [frame_errors(fitter, lab.fit.T_cam_model, lab.fit.q, data, lab.index) for lab in labels]
    print("\n" + table_row("joint change", errs, labels, camera_errors(labels, data)))
    flagged = [not lab.kept or any(f.startswith("joint") for f in lab.flags) for lab in labels]
    assert all(e["ok"] or f for e, f in zip(errs, flagged, strict=True))
    assert np.mean([e["ok"] for e in errs]) >= 0.9
    assert any(f.startswith("joint") for lab in labels for f in lab.flags)
    assert max(lab.fit.q["lid_hinge"] for lab in labels) > 0.9


# ------------------------------------------------------------------------------ CLI, shards
def _write_frames(data: SemiReal, folder: Path, n: int) -> None:
    from reart_data.rgbd import save_frame

    for k, f in enumerate(data.frames[:n]):
        save_frame(folder / f"frame_{k:03d}", f)


def _clicks_args(px, pts) -> list[str]:
    return [f"{u:.1f},{v:.1f}:{x:.5f},{y:.5f},{z:.5f}" for (u, v), (x, y, z) in zip(px, pts, strict=True)]


@pytest.mark.slow
def test_cli_output_validates_and_exports(real_data, tmp_path, capsys):
    from reart_data.cli import main
    from reart_data.shards import iter_samples

    data = semi_real(str(real_data))
    seq = tmp_path / "seq"
    _write_frames(data, seq, 6)
    clicks = _clicks_args(perturbed(data.clicks_px, 5.0, seed=1), data.clicks_model)
    out = tmp_path / "labels"
    rc = main(["label-sequence", str(seq), "--layout", "reart", "--model", str(BOX.parent), "--clicks", *clicks,
               "--out", str(out), "--correct", "3:lid_hinge=0.35"])
    text = capsys.readouterr().out
    assert rc == 0, text
    samples = list(iter_samples(out))
    assert len(samples) == 6
    for s in samples:
        real = s.labels["real"]
        assert real["fit"]["residual_mm"] < 6 and real["fit"]["inlier_share"] > 0.9
        assert s.labels["instances"][0]["model_id"] == "box_01"
        assert np.array_equal(s.rgb, data.frames[real["frame_index"]].color)
    assert "corrected" in samples[3].labels["real"]["flags"]
    track = json.loads((out / "track.json").read_text())
    assert len(track["frames"]) == 6
    assert main(["validate", str(out)]) == 0
    text = capsys.readouterr().out
    assert "fit quality" in text and "validate: OK" in text
    print("\n" + "\n".join(line for line in text.splitlines() if "real" in line or "fit quality" in line))
    assert main(["export", "coco", str(out), "--out", str(tmp_path / "coco")]) == 0
    assert main(["export", "bop", str(out), "--out", str(tmp_path / "bop")]) == 0
    assert list((tmp_path / "coco").rglob("*.json")) and list((tmp_path / "bop").rglob("scene_gt.json"))


@pytest.mark.slow
def test_cli_refuses_a_wrong_model(real_data, tmp_path, capsys):
    """The stapler's clicks on the box: the first fit is poor, it says so, exits 1, writes nothing."""
    from reart_data.cli import main
    from reart_data.model import ArticulatedModel

    data = semi_real(str(real_data))
    seq = tmp_path / "seq"
    _write_frames(data, seq, 2)
    box, wrong = ArticulatedModel.from_urdf(BOX), ArticulatedModel.from_urdf(STAPLER)
    pts = wrong.object_norm.from_nocs(box.object_norm.to_nocs(data.clicks_model))
    out = tmp_path / "labels"
    rc = main(["label-sequence", str(seq), "--layout", "reart", "--model", str(STAPLER), "--clicks",
               *_clicks_args(data.clicks_px, pts), "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 1 and "poor" in text and "residual" in text and not out.exists()


def test_cli_bad_input_is_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "reart_data.cli", "label-sequence", str(tmp_path), "--layout",
                        "reart", "--model", str(BOX), "--clicks", "1,2:0,0,0", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "at least 3 clicks" in r.stderr and len(r.stderr.strip().splitlines()) == 1
