"""Two objects in one `label-sequence` run: box_01 and stapler_01 (two packages, two categories)
composited side by side on the red-kitchen table with the true camera poses (as tests/test_track.py
does for one), labelled from one click file each. Every part of both within the issue's limits on
every frame; one sample per frame with both instances (ids in --model order, mutual occlusion from
one render); validate and the COCO export take it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_track import BOX, LIMIT_DEG, LIMIT_MM, SEQ, STRIDE, _table, perturbed

ROOT = Path(__file__).resolve().parents[1]
STAPLER = ROOT / "assets/models/stapler/stapler_01/model.urdf"
N_FRAMES = 3           # the first fits, two propagated frames: every part of both within the limits on each
STATES = {BOX: 0.35, STAPLER: 0.25}

pytestmark = pytest.mark.real


def two_objects(real_root: Path):
    """The composited frames (no pose), and per model: ground-truth link poses per frame, the joint
    state, and three clicks (pixels in frame 0, model points) spread over its visible base."""
    import cv2

    from reart_data.frame import RGBDFrame
    from reart_data.model import ArticulatedModel
    from reart_data.rgbd import list_frames, load_frame
    from reart_data.transforms import apply, invert, make_T
    from samert.sample import SampleMaker, SampleParams
    from samert.scene import DeskPlane, LightSpec, PlacedInstance, Scene

    real = [load_frame(p, "7scenes") for p in list_frames(real_root / SEQ, "7scenes")[::STRIDE][:N_FRAMES]]
    n0, d0 = _table(real[0])
    K, T_w0 = real[0].intrinsics, real[0].T_world_cam
    pts0 = real[0].points()
    vs, us = np.nonzero(np.abs(pts0 @ n0 + d0)[K.height // 3:] < 0.008)
    cand = pts0[vs + K.height // 3, us][::7]
    margin = np.full(len(cand), np.inf)
    for f in real:
        uv = f.intrinsics.project(apply(invert(f.T_world_cam) @ T_w0, cand))
        margin = np.minimum(margin, np.min([uv[:, 0], f.width - uv[:, 0], uv[:, 1], f.height - uv[:, 1]], axis=0))
    ok = cand[margin > 0.12 * K.width]
    first = ok[np.argmin(ok[:, 2])]
    apart = np.linalg.norm(ok - first, axis=1)
    beside = ok[(apart > 0.25) & (apart < 0.45)]
    assert len(beside), "no second table spot seen in every frame"
    spots = [first, beside[np.argmin(beside[:, 2])]]
    z = n0
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)
    models = {p: ArticulatedModel.from_urdf(p) for p in STATES}
    T_world = {p: T_w0 @ make_T(R, spot - z * models[p].object_norm.bounds[0][2])
               for p, spot in zip(STATES, spots, strict=True)}
    maker = SampleMaker(SampleParams())
    frames, gt = [], {p: [] for p in STATES}
    for i, f in enumerate(real):
        insts = []
        for iid, (p, q) in enumerate(STATES.items(), start=1):
            m = models[p]
            (joint,) = m.movable_joints
            T_cm = invert(f.T_world_cam) @ T_world[p]
            links = {n: T_cm @ T for n, T in m.link_poses({joint: q}).items()}
            insts.append(PlacedInstance(iid, m.name, str(p), p.parent.parent.name, 1.0, {joint: q}, T_cm, links))
            gt[p].append(links)
        Rw = invert(f.T_world_cam) @ T_w0
        n = Rw[:3, :3] @ n0
        scene = Scene(sample_index=i, seed=2000 + i, background_id=f.name, intrinsics=f.intrinsics,
                      desk_plane=DeskPlane(n, d0 - float(n @ Rw[:3, 3])), instances=insts,
                      lights=[LightSpec((0.3, 0.6, 1.0), (1, 1, 1), 0.8)])
        sample, _ = maker.make(scene, f)
        if i == 0:
            sample0 = sample
        frames.append(RGBDFrame(sample.rgb, sample.depth, f.intrinsics, f.name))
    clicks = {}
    for iid, p in enumerate(STATES, start=1):
        m0 = cv2.erode(((sample0.part == 1) & (sample0.instance == iid)).astype(np.uint8), np.ones((5, 5), np.uint8))
        v, u = np.nonzero(m0)
        uv = np.stack([u, v], axis=1).astype(float)
        assert len(uv) > 50, f"instance {iid} barely visible in frame 0"
        a, b = uv[np.argmin(uv[:, 0] + uv[:, 1])], uv[np.argmax(uv[:, 0] - uv[:, 1])]
        line = (b - a) / np.linalg.norm(b - a)
        c = uv[np.argmax(np.abs((uv - a) @ np.array([-line[1], line[0]])))]
        picks = np.array([a, b, c])
        T_link_nocs = np.linalg.inv(models[p].T_nocs_link(models[p].parts[0]))
        clicks[p] = (picks, np.array([apply(T_link_nocs, sample0.nocs[int(v), int(u)].astype(float))
                                      for u, v in picks]))
    return frames, gt, clicks


@pytest.mark.slow
def test_two_objects_in_one_run(real_data, tmp_path, capsys):
    from reart_data.cli import main
    from reart_data.rgbd import save_frame
    from reart_data.shards import iter_samples
    from reart_data.track.clicks import save_clicks
    from reart_data.transforms import rotation_angle

    frames, gt, clicks = two_objects(Path(real_data))
    for k, f in enumerate(frames):
        save_frame(tmp_path / "seq" / f"frame_{k:03d}", f)
    argv = ["label-sequence", str(tmp_path / "seq"), "--layout", "reart"]
    for i, p in enumerate(STATES):
        px, pts = clicks[p]
        save_clicks(tmp_path / f"clicks_{i}.txt", perturbed(px, 5.0, seed=i), pts)
        argv += ["--model", str(p.parent), "--clicks", f"@{tmp_path / f'clicks_{i}.txt'}"]
    out = tmp_path / "labels"
    rc = main(argv + ["--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    samples = list(iter_samples(out))
    assert len(samples) == N_FRAMES
    worst = {p: [0.0, 0.0] for p in STATES}
    for s in samples:
        k = s.labels["real"]["frame_index"]
        insts = s.labels["instances"]
        assert [i["id"] for i in insts] == [1, 2] and [i["model_id"] for i in insts] == ["box_01", "stapler_01"]
        assert [r["model_id"] for r in s.labels["real"]["instances"]] == ["box_01", "stapler_01"]
        for inst, p in zip(insts, STATES, strict=True):
            assert (s.instance == inst["id"]).sum() == inst["pixels_visible"] > 100
            for part in inst["parts"]:
                T, G = np.array(part["T_cam_link"]), gt[p][k][part["link"]]
                worst[p][0] = max(worst[p][0], float(np.degrees(rotation_angle(T[:3, :3], G[:3, :3]))))
                worst[p][1] = max(worst[p][1], float(np.linalg.norm(T[:3, 3] - G[:3, 3]) * 1000))
    with capsys.disabled():
        print("\nTRACK two objects, " + ", ".join(f"{p.parent.name} worst part {w[0]:.2f} deg / {w[1]:.2f} mm"
                                                 for p, w in worst.items()))
    for p, (deg, mm) in worst.items():
        assert deg <= LIMIT_DEG and mm <= LIMIT_MM, (p.parent.name, deg, mm)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["counts"]["instances"] == 2 * N_FRAMES
    assert manifest["models"]["categories"] == {"box_01": "box", "stapler_01": "stapler"}
    track = json.loads((out / "track.json").read_text())
    assert [o["model_id"] for o in track["objects"]] == ["box_01", "stapler_01"]
    assert main(["validate", str(out)]) == 0
    assert "validate: OK" in capsys.readouterr().out
    assert main(["export", "coco", str(out), "--out", str(tmp_path / "coco")]) == 0
    coco = json.loads((tmp_path / "coco" / "annotations" / "instances.json").read_text())
    assert len(coco["annotations"]) == 2 * N_FRAMES
    assert {c["name"] for c in coco["categories"]} >= {"box", "stapler"}
