"""`reart-data eval` on `label-sequence` output, unchanged: a short semi-real sequence (tests/test_track.py)
labelled from a click file (the format `reart-data click-pairs` saves), then the semi-real ground
truth, written as predictions, scored against the tool's labels. The eval's figures are the
labels' errors: all within 1 deg and 1 cm (as the bench measures them), the mean joint-axis error
equal to the one computed here from the labels directly, and a ground truth turned by 2.5 deg loses
exactly the 1 and 2 deg thresholds."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_track import BOX, _write_frames, perturbed, semi_real

pytestmark = pytest.mark.real
N_FRAMES = 4


def _gt_predictions(data, labels_dir, turn_deg: float = 0.0) -> dict[str, list[dict]]:
    """The ground truth of every labelled sample as a prediction (docs/evaluation.md), its parts'
    rotations turned by ``turn_deg`` about the camera's x axis (about each part's NOCS centre)."""
    from reart_data.labels import T_cam_nocs, nocs_pose
    from reart_data.model import ArticulatedModel
    from reart_data.shards import iter_labels
    from reart_data.transforms import apply, axis_angle

    model = ArticulatedModel.from_urdf(BOX)
    R_turn = axis_angle([1.0, 0.0, 0.0], np.radians(turn_deg))
    out = {}
    for key, doc in iter_labels(labels_dir):
        k = doc["real"]["frame_index"]
        links, q, T_cm = data.T_cam_link[k], data.q[k], data.T_cam_model[k]
        parts = []
        for link in model.parts:
            pose = nocs_pose(T_cam_nocs(links[link], 1.0, model.T_nocs_link(link)))
            R, t, s = np.array(pose["R"]), np.array(pose["t"]), pose["s"]
            c = s * R @ np.full(3, 0.5) + t                     # the NOCS centre stays where it is
            R2 = R_turn @ R
            norm = model.part_norms[link]
            parts.append({"part_id": model.part_ids[link], "name": link,
                          "nocs_pose": {"R": R2.tolist(), "t": (c - s * R2 @ np.full(3, 0.5)).tolist(), "s": s},
                          "nocs_extents": (norm.extents / norm.diagonal).tolist()})
        joints = []
        for joint in model.joints.values():
            T_mj = model.link_poses(q)[joint.parent] @ joint.T_parent_joint
            joints.append({"child": model.part_ids[joint.child], "type": joint.type,
                           "axis": (T_cm[:3, :3] @ T_mj[:3, :3] @ joint.axis).tolist(),
                           "origin": apply(T_cm, T_mj[:3, 3]).tolist()})
        out[key] = [{"category": "box", "score": 1.0, "parts": parts, "joints": joints}]
    return out


@pytest.fixture(scope="module")
def labelled(real_data, tmp_path_factory):
    """label-sequence on the first frames, from a click file (pixels 5 px off)."""
    from reart_data.cli import main
    from reart_data.track.clicks import save_clicks

    tmp = tmp_path_factory.mktemp("track_eval")
    data = semi_real(str(real_data))
    _write_frames(data, tmp / "seq", N_FRAMES)
    save_clicks(tmp / "clicks.txt", perturbed(data.clicks_px, 5.0, seed=1), data.clicks_model)
    rc = main(["label-sequence", str(tmp / "seq"), "--layout", "reart", "--model", str(BOX.parent),
               "--clicks", f"@{tmp / 'clicks.txt'}", "--out", str(tmp / "labels")])
    assert rc == 0
    return tmp, data


def test_eval_scores_the_labels_against_the_ground_truth(labelled, capsys):
    from reart_data.cli import main
    from reart_data.evaluate import save_predictions
    from reart_data.metrics import vector_angle_deg
    from reart_data.shards import iter_labels

    tmp, data = labelled
    docs = dict(iter_labels(tmp / "labels"))
    assert len(docs) == N_FRAMES and not any(f.startswith("poor") for d in docs.values() for f in d["real"]["flags"])
    gt = _gt_predictions(data, tmp / "labels")
    save_predictions(tmp / "gt.jsonl", gt)
    assert main(["eval", str(tmp / "gt.jsonl"), str(tmp / "labels"), "--json", str(tmp / "r.json")]) == 0
    table = capsys.readouterr().out
    r = json.loads((tmp / "r.json").read_text())
    box, curves = r["metrics"]["box"], r["curves"]["box"]
    print("\n" + table)
    assert r["samples"] == N_FRAMES and r["counts"]["box"]["n_gt"] == 2 * N_FRAMES   # base and lid, every frame
    # every part within 1 deg and 1 cm of the truth (the bench: 0.4 deg, 1.7 mm at most)
    assert curves["rot_AP"][0] == 100.0 and curves["trans_AP"][0] == 100.0, curves
    assert box["iou_AP_0.7"] == 100.0 and box["joint_type_acc"] == 100.0
    # the joint axis error is the labels' own, measured here from the label documents
    direct = []
    for key, doc in docs.items():
        pred = gt[key][0]["joints"][0]
        direct.append(vector_angle_deg(np.array(pred["axis"]), np.array(doc["instances"][0]["joints"][0]["axis_cam"]),
                                      directed=False))
    print(f"TRACK eval: joint axis error {box['axis_err_deg']:.4f} deg (direct {np.mean(direct):.4f}), "
          f"line {box['line_dist_cm']:.4f} cm")
    assert abs(box["axis_err_deg"] - float(np.mean(direct))) < 1e-3
    assert 0 < box["axis_err_deg"] < 2.0 and box["line_dist_cm"] < 0.5

    # the truth turned by 2.5 deg: errors of 2.5 +- the labels' (< 0.5 deg): AP lost at 1 and 2 deg only
    save_predictions(tmp / "turned.jsonl", _gt_predictions(data, tmp / "labels", turn_deg=2.5))
    assert main(["eval", str(tmp / "turned.jsonl"), str(tmp / "labels"), "--json", str(tmp / "t.json")]) == 0
    turned = json.loads((tmp / "t.json").read_text())
    assert turned["curves"]["box"]["rot_AP"] == [0.0, 0.0] + [100.0] * 8, turned["curves"]["box"]["rot_AP"]
    assert turned["metrics"]["box"]["rot_AP_1:10"] == 80.0


def test_labels_as_predictions_score_full_marks(labelled):
    """The labels read back as predictions (evaluate.ground_truth_predictions) score 100 on every AP."""
    from reart_data.evaluate import evaluate, ground_truth_predictions

    tmp, _ = labelled
    res = evaluate(ground_truth_predictions(tmp / "labels"), tmp / "labels")
    m = res.metrics["box"]
    for k in ("rot_AP_1:10", "trans_AP_1:10", "iou_AP_0.5:0.7", "AP_5deg5cm"):
        assert m[k] == 100.0, (k, m[k])
    assert m["axis_err_deg"] < 1e-6


def test_reartnocs_reads_the_labels(labelled, capsys):
    """`reartnocs oracle` (the `reartnocs eval` path, with the labels in place of the network) on the
    tool's output unchanged: pose recovery from the labels' NOCS maps and the real depth finds the
    labels' own part poses (measured 0.07 deg, 0.1 mm median), every part found."""
    pytest.importorskip("torch", reason="reartnocs needs torch (the model extra)")
    import re

    from reartnocs.cli import main

    tmp, _ = labelled
    assert main(["oracle", str(tmp / "labels"), "--out", str(tmp / "oracle")]) == 0
    out = capsys.readouterr().out
    simple = json.loads(re.search(r"^simple: (\{.*\})$", out, re.M).group(1))
    print(f"\nTRACK reartnocs oracle: {simple}")
    assert simple["parts"] == 2 * N_FRAMES and simple["found"] == 1.0 and simple["joint_type_acc"] == 1.0
    assert simple["rot_deg_median"] < 0.5 and simple["trans_cm_median"] < 0.1
    assert (tmp / "oracle" / "predictions_labels.jsonl").is_file()


def test_label_sequence_is_deterministic(labelled):
    """The same frames and clicks again: the same shard bytes (Open3D's odometry is rounded to 1e-9;
    unrounded, its run-to-run last-bit noise moved the lid by ~1e-3 rad)."""
    from reart_data.cli import main

    tmp, _ = labelled
    assert main(["label-sequence", str(tmp / "seq"), "--layout", "reart", "--model", str(BOX.parent),
                 "--clicks", f"@{tmp / 'clicks.txt'}", "--out", str(tmp / "again")]) == 0
    shards = sorted(p.name for p in (tmp / "labels").glob("*.tar"))
    assert shards and shards == sorted(p.name for p in (tmp / "again").glob("*.tar"))
    for name in shards:
        assert (tmp / "labels" / name).read_bytes() == (tmp / "again" / name).read_bytes(), name
