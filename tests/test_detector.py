"""ReArtNOCS's RGB-D detector: box ops against a numpy reference and hand-computed cases, the input
channels, an overfit on a handful of images (AP at IoU 0.5 >= 0.9), and the paths from the image:
``eval --boxes detected``, ``predict`` on raw frames, and every command of the docs' detector section.

Data: 8 toy samples (``samert.toy_data``: real models on real UCN desks, no physics), 640x480,
resized to 160x120 for the detector.
"""

from __future__ import annotations

import json
import math
import re
import shlex
from pathlib import Path

import numpy as np
import pytest
import yaml

torch = pytest.importorskip("torch")

from reartnocs.boxes import batched_nms, box_iou, decode, encode, make_anchors, nms  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MODELS = ["stapler_103299", "storagefurniture_46236", "laptop_10040", "eyeglasses_101287", "box_100676"]
STEPS = 300


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


# ------------------------------------------------------------------ numpy references (plain loops)


def iou_ref(a, b):
    out = np.zeros((len(a), len(b)))
    for i, p in enumerate(a):
        for j, q in enumerate(b):
            w = max(0.0, min(p[2], q[2]) - max(p[0], q[0]))
            h = max(0.0, min(p[3], q[3]) - max(p[1], q[1]))
            union = (p[2] - p[0]) * (p[3] - p[1]) + (q[2] - q[0]) * (q[3] - q[1]) - w * h
            out[i, j] = w * h / union if union > 0 else 0.0
    return out


def nms_ref(boxes, scores, thr):
    order = list(np.argsort(-scores, kind="stable"))
    keep = []
    while order:
        i = order.pop(0)
        keep.append(i)
        order = [j for j in order if iou_ref(boxes[[i]], boxes[[j]])[0, 0] <= thr]
    return keep


def encode_ref(anchor, box):
    aw, ah = anchor[2] - anchor[0], anchor[3] - anchor[1]
    gw, gh = box[2] - box[0], box[3] - box[1]
    ax, ay = anchor[0] + aw / 2, anchor[1] + ah / 2
    gx, gy = box[0] + gw / 2, box[1] + gh / 2
    return [(gx - ax) / aw, (gy - ay) / ah, math.log(gw / aw), math.log(gh / ah)]


def random_boxes(rng, n, extent=60.0):
    xy = rng.uniform(0, extent, (n, 2))
    wh = rng.uniform(1, 30, (n, 2))
    return np.concatenate([xy, xy + wh], 1)


# ------------------------------------------------------------------------------------ box ops


def test_box_iou_matches_the_reference_and_hand_cases():
    t = torch.tensor
    assert box_iou(t([[0.0, 0, 2, 2]]), t([[1.0, 1, 3, 3]])).item() == pytest.approx(1 / 7)
    assert box_iou(t([[0.0, 0, 2, 2]]), t([[2.0, 0, 4, 2]])).item() == 0.0      # touching: max exclusive
    assert box_iou(t([[3.0, 4, 9, 8]]), t([[3.0, 4, 9, 8]])).item() == pytest.approx(1.0)
    assert box_iou(t([[0.0, 0, 10, 10]]), t([[5.0, 0, 15, 10]])).item() == pytest.approx(50 / 150)
    rng = np.random.default_rng(0)
    a, b = random_boxes(rng, 40), random_boxes(rng, 30)
    got = box_iou(torch.from_numpy(a).float(), torch.from_numpy(b).float()).numpy()
    ref = iou_ref(a, b)
    assert (ref > 0).sum() > 50          # the fixture overlaps a lot
    assert np.abs(got - ref).max() < 1e-5


def test_nms_matches_the_reference_and_hand_cases():
    boxes = torch.tensor([[0.0, 0, 10, 10], [1, 0, 11, 10], [20, 20, 30, 30], [0, 0, 10, 10]])
    scores = torch.tensor([0.9, 0.8, 0.7, 0.6])
    # B overlaps A by 90 / 110 = 0.82; the last box is A again
    assert nms(boxes, scores, 0.5).tolist() == [0, 2]
    assert nms(boxes, scores, 0.85).tolist() == [0, 1, 2]
    assert nms(boxes, torch.tensor([0.5, 0.8, 0.7, 0.6]), 0.5).tolist() == [1, 2]   # A loses to B now
    labels = torch.tensor([0, 1, 0, 0])
    assert batched_nms(boxes, scores, labels, 0.5).tolist() == [0, 1, 2]       # B is another class
    assert nms(torch.zeros(0, 4), torch.zeros(0), 0.5).tolist() == []
    rng = np.random.default_rng(1)
    for trial in range(5):
        b = random_boxes(rng, 80, extent=30.0)
        s = rng.uniform(0, 1, 80)
        lab = rng.integers(0, 3, 80)
        for thr in (0.3, 0.5, 0.7):
            got = nms(torch.from_numpy(b).float(), torch.from_numpy(s).float(), thr).tolist()
            ref = nms_ref(b, s, thr)
            assert got == ref, (trial, thr)
            assert 5 < len(ref) < 80
            got = batched_nms(torch.from_numpy(b).float(), torch.from_numpy(s).float(), torch.from_numpy(lab),
                              thr).tolist()
            ref = sorted((int(i) for c in range(3) for i in np.flatnonzero(lab == c)[
                nms_ref(b[lab == c], s[lab == c], thr)]), key=lambda i: -s[i])
            assert got == ref


def test_box_coding_matches_the_reference_and_inverts():
    t = torch.tensor
    # anchor centre (5, 5) 10 x 10, box centre (10, 15) 10 x 20
    d = encode(t([[0.0, 0, 10, 10]]), t([[5.0, 5, 15, 25]]))[0].tolist()
    assert d == pytest.approx([0.5, 1.0, 0.0, math.log(2)])
    assert decode(t([[0.0, 0, 10, 10]]), t([[0.5, 1.0, 0.0, math.log(2)]]))[0].tolist() == pytest.approx(
        [5, 5, 15, 25], abs=1e-5)
    assert encode(t([[0.0, 0, 10, 10]]), t([[0.0, 0, 10, 10]]), weights=(10, 10, 5, 5))[0].tolist() == \
        pytest.approx([0, 0, 0, 0])
    rng = np.random.default_rng(2)
    a, b = random_boxes(rng, 50), random_boxes(rng, 50)
    A, B = torch.from_numpy(a).double(), torch.from_numpy(b).double()
    got = encode(A, B).numpy()
    ref = np.array([encode_ref(p, q) for p, q in zip(a, b, strict=True)])
    assert np.abs(got - ref).max() < 1e-9
    assert np.abs(decode(A, encode(A, B)).numpy() - b).max() < 1e-9
    w = (10.0, 10.0, 5.0, 5.0)
    assert np.abs(encode(A, B, w).numpy() - ref * np.array(w)).max() < 1e-9
    assert np.abs(decode(A, encode(A, B, w), w).numpy() - b).max() < 1e-9
    huge = decode(t([[0.0, 0, 10, 10]]), t([[0.0, 0, 50.0, 50.0]]))      # clamped, finite
    assert torch.isfinite(huge).all() and (huge[0, 2] - huge[0, 0]).item() == pytest.approx(10 * 1000 / 16, rel=1e-4)


def test_anchors_and_their_matching_are_as_computed_by_hand():
    from reartnocs.detector import match_anchors

    assert make_anchors(1, 2, 8, [8], [1.0]).tolist() == [[0, 0, 8, 8], [8, 0, 16, 8]]
    # ratio 4 (height / width), size 8: 4 wide, 16 high, centred on the cell centre (4, 4)
    assert make_anchors(1, 1, 8, [8], [4.0]).tolist() == [[2, -4, 6, 12]]
    a = make_anchors(3, 4, 16, [16, 32], [0.5, 1.0, 2.0])
    assert a.shape == (3 * 4 * 6, 4)
    assert a[6 * 5 + 4].tolist() == pytest.approx([24 - 16, 24 - 16, 24 + 16, 24 + 16])   # cell (1, 1), 32, 1:1
    areas = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    assert areas[:3].tolist() == pytest.approx([256] * 3) and areas[3:6].tolist() == pytest.approx([1024] * 3)
    anchors = torch.tensor([[0.0, 0, 10, 10], [5, 0, 15, 10], [2, 0, 12, 10], [4, 0, 14, 10], [50, 50, 60, 60]])
    gt = torch.tensor([[0.0, 0, 10, 10], [52, 52, 70, 70]])
    # IoU with gt 0: 1, 0.33 (negative), 0.67 (positive), 0.43 (ignored); the last is gt 1's best
    # anchor (IoU 0.18) and so positive too
    assert match_anchors(anchors, gt).tolist() == [0, -1, 0, -2, 1]
    assert match_anchors(anchors, torch.zeros(0, 4)).tolist() == [-1] * 5


def test_focal_loss_and_normals_are_as_computed_by_hand():
    from reartnocs.detector import normals_from_depth, sigmoid_focal_loss

    v = sigmoid_focal_loss(torch.zeros(2), torch.tensor([1.0, 0.0]), 0.25, 2.0)
    assert v.tolist() == pytest.approx([0.25 * 0.25 * math.log(2), 0.75 * 0.25 * math.log(2)])
    easy = sigmoid_focal_loss(torch.tensor([4.0]), torch.tensor([1.0]), 0.25, 2.0).item()
    assert easy < 1e-4          # a confident right answer costs almost nothing
    # the plane z = 1 + 0.5 x seen by a pinhole camera: normal (0.5, 0, -1) / |.| (towards the camera)
    fx = fy = 100.0
    cx, cy = 31.5, 23.5
    u, v = np.meshgrid(np.arange(64.0), np.arange(48.0))
    xr = (u - cx) / fx
    depth = (1.0 / (1.0 - 0.5 * xr)).astype(np.float32)
    depth[10, 10] = np.nan
    n = normals_from_depth(depth, fx, fy, cx, cy)
    want = np.array([0.5, 0.0, -1.0]) / np.linalg.norm([0.5, 0.0, -1.0])
    inner = n[1:-1, 1:-1]
    ok = np.linalg.norm(inner, axis=-1) > 0
    assert np.abs(inner[ok] - want).max() < 1e-3
    assert not n[0].any() and not n[:, -1].any()                   # no neighbours: 0
    assert not n[10, 9].any() and not n[9, 10].any()               # a neighbour without depth: 0
    assert not n[10, 10].any()                                      # no depth: 0
    assert ok.sum() == 46 * 62 - 5


def test_the_image_stream_is_seeded_and_resumable():
    from reartnocs.detector import StreamSampler

    full = list(StreamSampler(10, seed=3, start=0, stop=35))
    assert [p for _, p in full] == list(range(35))
    for k in range(3):   # every pass is a permutation
        assert sorted(i for i, _ in full[10 * k:10 * k + 10]) == list(range(10))
    assert [i for i, _ in full[:10]] != [i for i, _ in full[10:20]]
    assert list(StreamSampler(10, seed=3, start=17, stop=35)) == full[17:]   # a resumed run: the same images


# ------------------------------------------------------------------------------- toy data, runs


@pytest.fixture(scope="module")
def toy(real_data, tmp_path_factory):
    """8 samples (2 shards) of 1-2 instances of five categories, depth noise off."""
    from samert.toy_data import make_dataset

    out = tmp_path_factory.mktemp("dettoy") / "ds"
    return make_dataset(out, real_data, samples=8, seed=5, models=MODELS, unseen=["laptop_10040"],
                        per_image=(1, 2), sensor_noise=False, shadows=False, shard_size=4, frames=[0, 3, 6])


def tiny_detector_config(toy: Path, out: Path) -> dict:
    """The shipped config with tiny data, a 160x120 input and a 300-step budget."""
    cfg = yaml.safe_load((ROOT / "configs" / "reartnocs_detector.yaml").read_text())
    cfg["data"].update(train=[str(toy)], val=[str(toy)])
    cfg["model"].update(image_width=160, anchor_sizes=[16, 32, 64], fpn_channels=32, head_convs=1)
    cfg["train"].update(steps=STEPS, batch_size=4, lr=0.003, lr_drop_steps=[], flip=False, cache=True, workers=0,
                        checkpoint_every=100, log_every=50)
    cfg["out"] = str(out)
    return cfg


@pytest.fixture(scope="module")
def detector_run(toy, tmp_path_factory):
    """``reartnocs train-detector`` on the toy data for 300 steps (the overfit)."""
    from reartnocs.cli import main

    root = tmp_path_factory.mktemp("detrun")
    cfg_path = root / "detector.yaml"
    cfg_path.write_text(yaml.safe_dump(tiny_detector_config(toy, root / "run")))
    assert main(["-q", "train-detector", str(cfg_path)]) == 0
    return cfg_path, root / "run"


@pytest.fixture(scope="module")
def pose_ckpt(toy, tmp_path_factory):
    """A tiny pose network (3 steps): poses are poor, the path is what is tested."""
    from reartnocs.cli import main

    root = tmp_path_factory.mktemp("poserun")
    cfg = {"data": {"train": [str(toy)], "val": [str(toy)], "unseen_models": []},
           "model": {"num_points": 256, "max_parts": 8, "width": 0.25, "npoints": [64, 16, 8],
                     "radii": [0.2, 0.4, 0.8], "nsamples": [16, 16, 8], "head_channels": 32},
           "train": {"epochs": 1, "batch_size": 2, "workers": 0, "lr": 0.003, "seed": 0, "max_steps_per_epoch": 3,
                     "checkpoint_every": 0, "val_batches": 2},
           "out": str(root / "run")}
    (root / "cfg.yaml").write_text(yaml.safe_dump(cfg))
    assert main(["-q", "train", str(root / "cfg.yaml")]) == 0
    return root / "run" / "last.pt"


def test_detector_overfits_a_handful_of_images(toy, detector_run, tmp_path):
    """300 steps on 8 images: AP at IoU 0.5 >= 90 % for every category on those images, against
    under 50 % before training; the run's history, val.json and resumption by steps."""
    from reart_data.shards import iter_labels
    from reartnocs.cli import main
    from reartnocs.detector import load_detector

    cfg_path, run = detector_run
    assert main(["-q", "detect", str(run / "last.pt"), str(toy), "--out", str(tmp_path / "det")]) == 0
    entry = json.loads((tmp_path / "det" / "report.json").read_text())["datasets"][str(toy)]
    cats = {i["category"] for _, doc in iter_labels(toy) for i in doc["instances"]}
    assert set(entry["AP50"]) == cats and len(cats) == 5
    assert entry["mean"] >= 90.0 and min(entry["AP50"].values()) >= 90.0, entry["table"]
    val = json.loads((run / "val.json").read_text())[str(toy)]
    assert val["mean"] == pytest.approx(entry["mean"])
    rows = [json.loads(line) for line in (run / "history.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == list(range(50, STEPS + 1, 50))
    assert rows[-1]["train"]["total"] < 0.5 * rows[0]["train"]["total"]
    # the detections file is the predictions format, boxes in the original 640x480 pixels
    from reart_data.evaluate import evaluate_detections

    again = evaluate_detections(tmp_path / "det" / f"detections_{toy.name}.jsonl", toy)
    assert again["AP50"] == entry["AP50"]
    det = load_detector(run / "last.pt")
    assert det.categories == sorted(cats)
    # untrained (0 steps): the same measurement fails
    assert main(["-q", "train-detector", str(cfg_path), "--steps", "0", "--out", str(tmp_path / "zero")]) == 0
    assert main(["-q", "detect", str(tmp_path / "zero" / "last.pt"), str(toy), "--out", str(tmp_path / "d0")]) == 0
    zero = json.loads((tmp_path / "d0" / "report.json").read_text())["datasets"][str(toy)]
    assert zero["mean"] < 50.0
    # resumption: a larger budget continues from the checkpoint's step
    import shutil

    shutil.copytree(run, tmp_path / "more")
    assert main(["-q", "train-detector", str(cfg_path), "--steps", str(STEPS + 4), "--out",
                 str(tmp_path / "more")]) == 0
    state = torch.load(tmp_path / "more" / "last.pt", weights_only=False)
    assert state["step"] == STEPS + 4 and len(state["history"]) == len(rows)
    bad = yaml.safe_load(cfg_path.read_text())
    bad["model"]["width"] = 4
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(bad))
    assert main(["-q", "train-detector", str(tmp_path / "bad.yaml"), "--out", str(tmp_path / "more")]) == 2
    bad["model"]["inputs"] = ["rgb", "thermal"]
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(bad))
    assert main(["-q", "train-detector", str(tmp_path / "bad.yaml")]) == 2


def test_eval_with_detected_boxes_feeds_the_pose_pipeline(toy, detector_run, pose_ckpt, tmp_path):
    """``eval --boxes detected``: each detection of score >= 0.3 is cropped as detected and posed;
    the report carries the detector's AP, and its pose table is ``reart_data.evaluate`` of the
    written predictions."""
    from reart_data.evaluate import evaluate, load_predictions
    from reartnocs.cli import main

    _, run = detector_run
    out = tmp_path / "ev"
    assert main(["-q", "eval", str(pose_ckpt), str(toy), "--boxes", "detected", "--detector", str(run / "last.pt"),
                 "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    entry = report["datasets"][str(toy)]
    assert report["boxes"] == "detected" and entry["detection"]["mean"] >= 90.0
    preds = load_predictions(out / f"predictions_{toy.name}.jsonl")
    dets = load_predictions(out / f"detections_{toy.name}.jsonl")
    assert set(preds) == set(dets) and len(preds) == 8
    n = 0
    for key, insts in preds.items():
        strong = [d for d in dets[key] if d["score"] >= 0.3]
        assert len(insts) == len(strong)
        for inst, d in zip(sorted(insts, key=lambda i: -i["score"]), sorted(strong, key=lambda d: -d["score"]),
                           strict=True):
            x0, y0, x1, y1 = d["box"]
            assert inst["box"] == [math.floor(x0), math.floor(y0), min(640, math.ceil(x1)), min(480, math.ceil(y1))]
            assert inst["category"] == d["category"] and inst["score"] == pytest.approx(d["score"])
            n += 1
    assert n >= 11                                              # every instance was detected
    assert entry["simple"]["instances"] >= 11                   # matched detections carry labels for the stats
    res = evaluate(out / f"predictions_{toy.name}.jsonl", toy)
    assert entry["paper"]["mean"]["trans_AP_10"] == pytest.approx(res.mean["trans_AP_10"], abs=1e-3, nan_ok=True)
    assert main(["-q", "eval", str(pose_ckpt), str(toy), "--boxes", "detected"]) == 2       # no --detector


def test_predict_on_two_raw_frames(toy, detector_run, pose_ckpt, tmp_path):
    """``predict`` from raw RGB-D frames (a reart capture folder of two frames, no labels: the desk
    plane is fitted to the depth) to the predictions format and an overlay per frame; the same
    detections as on the shard samples they came from."""
    from reart_data.camera import Intrinsics
    from reart_data.evaluate import load_predictions
    from reart_data.image_io import load_color
    from reart_data.rgbd import RGBDFrame, save_frame
    from reart_data.shards import iter_samples
    from reartnocs.cli import main
    from reartnocs.detector import load_detector, sample_frame

    _, run = detector_run
    samples = list(iter_samples(toy))[:2]
    for s in samples:
        K = Intrinsics.from_K(np.asarray(s.labels["K"]), s.depth.shape[1], s.depth.shape[0])
        save_frame(tmp_path / "frames" / f"f{s.key}", RGBDFrame(s.rgb, s.depth, K, name=f"f{s.key}"))
    out = tmp_path / "pred"
    assert main(["-q", "predict", str(tmp_path / "frames"), "--model", str(pose_ckpt), "--detector",
                 str(run / "last.pt"), "--out", str(out)]) == 0
    preds = load_predictions(out / "predictions.jsonl")
    assert sorted(preds) == [f"f{s.key}" for s in samples]
    det = load_detector(run / "last.pt")
    for s in samples:
        insts = preds[f"f{s.key}"]
        want = [d for d in det.detect([sample_frame(s)])[0] if d["score"] >= 0.3]
        assert len(insts) == len(want) >= len(s.instances)
        assert sorted(i["category"] for i in insts) == sorted(d["category"] for d in want)
        for inst in insts:
            assert inst["parts"] and all("nocs_pose" in p and "nocs_extents" in p for p in inst["parts"])
            x0, y0, x1, y1 = inst["box"]
            assert 0 <= x0 < x1 <= 640 and 0 <= y0 < y1 <= 480
        img = load_color(out / f"overlay_f{s.key}.png")
        assert img.shape == s.rgb.shape
        x0, y0, x1, y1 = (int(v) for v in insts[0]["box"])
        assert np.abs(img.astype(int) - s.rgb.astype(int)).any(-1)[y0:y1, x0:x1].mean() > 0.01   # drawn on
    # shards as input, at most two images
    assert main(["-q", "predict", str(toy), "--model", str(pose_ckpt), "--detector", str(run / "last.pt"),
                 "--out", str(tmp_path / "p2"), "--limit", "2"]) == 0
    assert len(load_predictions(tmp_path / "p2" / "predictions.jsonl")) == 2
    assert len(list((tmp_path / "p2").glob("overlay_*.png"))) == 2
    # bad input: one line, non-zero exit, no output folder
    assert main(["-q", "predict", str(tmp_path / "nothing"), "--model", str(pose_ckpt), "--detector",
                 str(run / "last.pt"), "--out", str(tmp_path / "p3")]) == 2
    assert not (tmp_path / "p3").exists()


def documented_commands() -> list[list[str]]:
    """The ``reartnocs`` commands of the bash block of docs/reartnocs.md's detector section."""
    text = (ROOT / "docs" / "reartnocs.md").read_text()
    section = text.split("\n## The detector", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    cmds = []
    for line in block.replace("\\\n", " ").splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            cmds.append(shlex.split(line))
    return cmds


def test_every_documented_detector_command_runs(toy, detector_run, pose_ckpt, real_data, tmp_path):
    """The docs' detector section, command by command, on the tiny data: the datasets replaced by the
    toy, the config by its tiny copy (whose run is already at its budget: train-detector resumes and
    stops), the checkpoints by the tiny ones, outputs into a temporary folder."""
    from reartnocs.cli import main

    cfg_path, run = detector_run
    cmds = documented_commands()
    subs = {"configs/reartnocs_detector.yaml": str(cfg_path), "out/reartnocs/runs/detector": str(run),
            "out/reartnocs/runs/assets_steps/last.pt": str(pose_ckpt), "out/reartnocs/a_test_unseen_ucn": str(toy),
            "out/reartnocs/a_test_unseen": str(toy),
            "out/reartnocs/a_val_seen": str(toy), "../shared/real": str(real_data),
            "out/reartnocs": str(tmp_path / "out")}
    seen = set()
    for cmd in cmds:
        assert cmd[0] == ".venv/bin/reartnocs", cmd
        argv = []
        for tok in cmd[1:]:
            for old, new in subs.items():
                if tok.startswith(old):
                    tok = new + tok[len(old):]
                    break
            argv.append(tok)
        seen.add(argv[0] if argv[0] != "eval" else f"eval {argv[argv.index('--boxes') + 1]}")
        assert main(["-q", *argv]) == 0, cmd
    assert seen >= {"train-detector", "detect", "eval detected", "eval gt", "oracle", "predict"}, seen


def test_shipped_detector_config_loads_with_a_budget_in_steps(tmp_path):
    from reart_data.errors import InputError
    from reartnocs.detector import Detector, input_channels, load_detector_config

    cfg = load_detector_config(ROOT / "configs" / "reartnocs_detector.yaml")
    assert cfg.train.steps == 3000 and 0 < cfg.train.max_minutes <= 60     # the budget is steps
    assert cfg.data.train == ["out/reartnocs/a_train_syn", "out/reartnocs/a_train_ucn"]
    assert cfg.model.inputs == ["rgb", "depth", "normals"] and input_channels(cfg.model.inputs) == 8
    net = Detector(cfg.model, 5)
    cls, box, sizes = net(torch.zeros(1, 8, 256, 320))
    assert sizes == [(32, 40), (16, 20), (8, 10)]
    n = sum(h * w for h, w in sizes) * 9
    assert cls.shape == (1, n, 5) and box.shape == (1, n, 4)
    assert sum(len(a) for a in net.anchors(sizes)) == n
    assert 4e5 < sum(p.numel() for p in net.parameters()) < 1e6
    text = (ROOT / "configs" / "reartnocs_detector.yaml").read_text()
    (tmp_path / "c.yaml").write_text(text.replace("  steps: 3000", "  stepz: 3000"))
    with pytest.raises(InputError, match="stepz"):
        load_detector_config(tmp_path / "c.yaml")


def test_flipped_training_images_keep_their_boxes_on_the_objects(toy):
    """The flip augmentation: the input mirrored (normals' x negated) and every box still on its
    instance's pixels (the box of the resized, mirrored instance mask, within a pixel)."""
    import cv2

    from reart_data.labels import box_2d
    from reartnocs.detector import DetConfig, DetectionImages, dataset_categories

    cfg = DetConfig()
    cfg.data.train = [str(toy)]
    cfg.model.image_width = 160
    ds = DetectionImages([toy], cfg, dataset_categories([toy]))
    flipped = 0
    for i in range(len(ds)):
        x0, b0, _ = ds.prepared(i)
        sample = ds.images.read(i)
        masks = [cv2.resize((sample.instance == inst["id"]).astype(np.uint8), (160, 120),
                            interpolation=cv2.INTER_NEAREST) for inst in sample.instances]
        for pos in range(4):
            x, b, lab = ds[(i, 4 * i + pos)]
            flip = not np.array_equal(x, x0)
            if flip:
                want = x0[:, :, ::-1].copy()
                want[5] = -want[5]                   # rgb 0-2, depth 3-4, normals 5-7: x negated
                assert np.array_equal(x, want)
                flipped += 1
            for box, m in zip(b, masks, strict=True):
                mb = box_2d(m[:, ::-1] if flip else m)
                assert np.abs(np.asarray(mb) - box).max() <= 1.0, (i, flip, box, mb)
    assert 0 < flipped < 4 * len(ds)


class LabelBoxes:
    """A perfect detector: the labels' ``bbox_visible`` of every instance, score 1, in label order
    (answers the samples of one dataset in file order, as ``evaluate_detected`` asks)."""

    def __init__(self, folder):
        from reart_data.shards import iter_labels

        self.queue = [[{"category": i["category"], "score": 1.0, "box": [float(v) for v in i["bbox_visible"]]}
                       for i in doc["instances"] if i.get("bbox_visible")] for _, doc in iter_labels(folder)]

    def detect(self, frames):
        return [self.queue.pop(0) for _ in frames]


def test_detected_path_with_perfect_boxes_equals_the_ground_truth_path(toy, pose_ckpt):
    """Detections equal to the labels' boxes give the very crops, poses and tables of
    ``eval --boxes gt``: the detected path is the ground-truth path with other boxes."""
    from reartnocs.detector_pipeline import evaluate_detected
    from reartnocs.train import evaluate_checkpoint

    gt = evaluate_checkpoint(pose_ckpt, [toy], progress=False)["datasets"][str(toy)]
    det = evaluate_detected(pose_ckpt, LabelBoxes(toy), [toy], min_score=0.0, progress=False)["datasets"][str(toy)]
    assert det["detection"]["mean"] == 100.0
    assert det["simple"]["instances"] == gt["simple"]["instances"] == 11
    for k, v in gt["paper"]["mean"].items():
        assert det["paper"]["mean"][k] == pytest.approx(v, abs=1e-6, nan_ok=True), k
    for k in ("rot_deg_median", "trans_cm_median", "seg_acc", "nocs_err_median", "found"):
        assert det["simple"][k] == pytest.approx(gt["simple"][k], abs=1e-9), k
