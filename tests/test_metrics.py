"""Metrics against hand-computed values, and evaluate() on a small real dataset."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from reart_data.cli import main
from reart_data.errors import InputError
from reart_data.evaluate import (
    EvalSettings,
    evaluate,
    ground_truth_predictions,
    load_predictions,
    save_predictions,
)
from reart_data.metrics import (
    Box3D,
    average_precision,
    box_intersection_volume,
    box_iou,
    box_iou_2d,
    greedy_match,
    line_distance,
    rotation_error_deg,
    translation_error_cm,
    vector_angle_deg,
)
from reart_data.shards import iter_labels
from reart_data.transforms import axis_angle

I3 = np.eye(3)


def cube(center=(0.5, 0.5, 0.5), R=I3, size=(1.0, 1.0, 1.0)) -> Box3D:
    return Box3D(np.asarray(center, float), np.asarray(R, float), np.asarray(size, float))


# ------------------------------------------------------------------------------- part errors
def test_rotation_and_translation_errors():
    R = axis_angle([0.3, -1.0, 0.2], 1.1)
    assert rotation_error_deg(axis_angle([1, 2, 3], math.radians(7.0)) @ R, R) == pytest.approx(7.0, abs=1e-9)
    assert rotation_error_deg(R, R) == pytest.approx(0.0, abs=1e-6)
    assert rotation_error_deg(axis_angle([0, 0, 1], math.pi) @ R, R) == pytest.approx(180.0, abs=1e-6)
    # Symmetric about the object's y axis: spinning about it costs nothing, tilting it does.
    spin = R @ axis_angle([0, 1, 0], 1.0)
    assert rotation_error_deg(spin, R) == pytest.approx(math.degrees(1.0))
    assert rotation_error_deg(spin, R, sym_axis=(0, 1, 0)) == pytest.approx(0.0, abs=1e-6)
    assert rotation_error_deg(R @ axis_angle([1, 0, 0], 0.2), R, sym_axis=(0, 1, 0)) == pytest.approx(
        math.degrees(0.2))
    assert translation_error_cm([0.03, 0.04, 1.0], [0.0, 0.0, 1.0]) == pytest.approx(5.0)


def test_line_distance_skew_parallel_intersecting():
    # x axis vs. the line along y through (0, 0, 2): skew, 2 apart; points anywhere on the lines.
    assert line_distance([5, 0, 0], [3, 0, 0], [0, -3, 2], [0, 0.5, 0]) == pytest.approx(2.0)
    # Skew at 45 degrees: x axis vs. the line through (0, 0, 1) along (1, 1, 0).
    assert line_distance([0, 0, 0], [1, 0, 0], [0, 0, 1], [1, 1, 0]) == pytest.approx(1.0)
    # Parallel (and anti-parallel): the distance between them, sqrt(2).
    assert line_distance([0, 0, 0], [1, 0, 0], [7, 1, 1], [-2, 0, 0]) == pytest.approx(math.sqrt(2))
    # Nearly parallel is handled by the general formula, no blow-up.
    d = line_distance([0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1e-12, 0])
    assert d == pytest.approx(1.0, abs=1e-6)
    # Intersecting and identical lines: 0.
    assert line_distance([1, 1, 1], [1, 0, 0], [1, 1, 1], [0, 1, 1]) == pytest.approx(0.0)
    assert line_distance([0, 0, 0], [0, 0, 1], [0, 0, 5], [0, 0, -1]) == pytest.approx(0.0)


def test_axis_angles():
    assert vector_angle_deg([1, 0, 0], [0, 2, 0]) == pytest.approx(90.0)
    assert vector_angle_deg([1, 0, 0], [-1, 0, 0]) == pytest.approx(180.0)
    assert vector_angle_deg([1, 0, 0], [-1, 0, 0], directed=False) == pytest.approx(0.0)
    a = axis_angle([0, 0, 1], math.radians(3.0)) @ [1.0, 0, 0]
    assert vector_angle_deg(-a, [1, 0, 0], directed=False) == pytest.approx(3.0)


# ----------------------------------------------------------------------------------- 3D IoU
def test_box_iou_known_boxes():
    a = cube()
    # Unit cube vs. itself shifted by half a side: intersection 1/2, union 3/2.
    assert box_iou(a, cube(center=(1.0, 0.5, 0.5))) == pytest.approx(1.0 / 3.0, abs=1e-12)
    assert box_intersection_volume(a, cube(center=(1.0, 0.5, 0.5))) == pytest.approx(0.5, abs=1e-12)
    assert box_iou(a, a) == pytest.approx(1.0, abs=1e-12)
    # Rotated 45 deg about z: a regular octagon of area 2 (sqrt 2 - 1) in both, IoU = 1 / sqrt 2.
    turned = cube(R=axis_angle([0, 0, 1], math.pi / 4))
    assert box_iou(a, turned) == pytest.approx(1 / math.sqrt(2), abs=1e-12)
    # 120 deg about the diagonal maps the cube onto itself (coincident faces, rounding).
    assert box_iou(a, cube(R=axis_angle([1, 1, 1], 2 * math.pi / 3))) == pytest.approx(1.0, abs=1e-9)
    # A half-size cube inside: 1/8. Touching faces and disjoint: 0.
    assert box_iou(a, cube(size=(0.5, 0.5, 0.5))) == pytest.approx(0.125, abs=1e-12)
    assert box_iou(a, cube(center=(1.5, 0.5, 0.5))) == pytest.approx(0.0, abs=1e-12)
    assert box_iou(a, cube(center=(3.0, 0.5, 0.5))) == 0.0
    # A flat box has no volume; padded it does.
    flat = cube(size=(1.0, 1.0, 0.0))
    assert box_iou(flat, flat) == 0.0
    assert box_iou(flat.padded(0.01), flat.padded(0.01)) == pytest.approx(1.0, abs=1e-9)
    # A flat box given by corners keeps its orientation (flat parts: the box model's flaps).
    R = axis_angle([0.2, 1, -0.4], 0.9)
    thin = Box3D.from_corners(cube(center=(0, 0, 1), R=R, size=(0.3, 0.2, 0.0)).corners())
    assert np.allclose(thin.R, R) and np.allclose(thin.size, [0.3, 0.2, 0.0])
    stick = Box3D.from_corners(cube(R=R, size=(0.0, 0.2, 0.0)).corners())
    assert np.allclose(stick.R[:, 1], R[:, 1]) and np.linalg.det(stick.R) == pytest.approx(1.0)
    # Corners round trip (labels' order), and a mirrored corner order is the same box.
    b = cube(center=(0.2, -0.1, 1.0), R=axis_angle([1, -2, 0.5], 0.7), size=(0.3, 0.1, 0.05))
    c = Box3D.from_corners(b.corners())
    assert np.allclose(c.center, b.center) and np.allclose(c.R, b.R) and np.allclose(c.size, b.size)
    m = Box3D.from_corners(b.corners()[[1, 0, 3, 2, 5, 4, 7, 6]])
    assert np.linalg.det(m.R) == pytest.approx(1.0) and box_iou(m, b) == pytest.approx(1.0, abs=1e-9)
    assert box_iou_2d([0, 0, 10, 10], [5, 0, 15, 10]) == pytest.approx(50 / 150)


def test_box_iou_agrees_with_dense_sampling():
    """Exact IoU vs. Monte Carlo on random oriented boxes: within 5 sigma of the sampling error."""
    rng = np.random.default_rng(7)
    n = 100_000
    errors = []
    for _ in range(8):
        a = cube(rng.normal(size=3) * 0.2, axis_angle(rng.normal(size=3), rng.uniform(0, 3)),
                 rng.uniform(0.2, 1.0, 3))
        b = cube(a.center + rng.normal(size=3) * 0.2, axis_angle(rng.normal(size=3), rng.uniform(0, 3)),
                 rng.uniform(0.2, 1.0, 3))
        lo = np.minimum(a.corners().min(0), b.corners().min(0))
        hi = np.maximum(a.corners().max(0), b.corners().max(0))
        pts = rng.uniform(lo, hi, (n, 3))
        frac = float((a.contains(pts) & b.contains(pts)).mean())
        vol = float(np.prod(hi - lo))
        sigma = vol * math.sqrt(max(frac * (1 - frac), 1e-12) / n)
        exact = box_intersection_volume(a, b)
        assert abs(exact - frac * vol) < 5 * sigma + 1e-12, (exact, frac * vol, sigma)
        errors.append(abs(exact - frac * vol) / max(sigma, 1e-12))
    assert np.mean(errors) < 2.0  # the spread is the sampling error's, no bias


# ---------------------------------------------------------------------------------- matching, AP
def test_voc_all_point_ap_by_hand():
    # Ranked: TP, FP, TP, TP, FP over 5 ground truths.
    # precision 1, 1/2, 2/3, 3/4, 3/5; recall .2, .2, .4, .6, .6.
    # Envelope at recall .2: 1; at .4 and .6: 3/4. AP = .2 * 1 + .2 * .75 + .2 * .75 = 0.5.
    scores = [0.9, 0.8, 0.7, 0.6, 0.5]
    assert average_precision(scores, [1, 0, 1, 1, 0], 5) == pytest.approx(0.5)
    # Order comes from the scores, not the list.
    assert average_precision(scores[::-1], [0, 1, 1, 0, 1], 5) == pytest.approx(0.5)
    assert average_precision([0.5, 0.4], [1, 1], 2) == pytest.approx(1.0)
    assert average_precision([], [], 3) == 0.0
    assert math.isnan(average_precision([0.5], [0], 0))
    # A false positive ranked first: precision 0, 1/2, 2/3 at recall 0, 1/2, 1 -> AP = 1/2 (2/3) + 1/2 (2/3).
    assert average_precision([0.9, 0.8, 0.7], [0, 1, 1], 2) == pytest.approx(2 / 3)


def test_greedy_match_by_score_then_overlap():
    ious = np.array([[0.6, 0.8],
                     [0.9, 0.7]])
    # The higher-scored prediction 1 takes GT 0 (its best); prediction 0 gets GT 1.
    assert greedy_match([0.5, 0.9], ious, 0.5).tolist() == [1, 0]
    # Prediction 0 first: it takes GT 1 (0.8); prediction 1 takes GT 0.
    assert greedy_match([0.9, 0.5], ious, 0.5).tolist() == [1, 0]
    # Below the threshold: no match; one GT for two predictions: the better-scored wins.
    assert greedy_match([0.9, 0.5], ious, 0.85).tolist() == [-1, 0]
    assert greedy_match([0.4, 0.5], np.array([[0.9], [0.6]]), 0.5).tolist() == [-1, 0]
    # Ignored ground truths are taken only when no counted one qualifies.
    assert greedy_match([0.9], np.array([[0.9, 0.6]]), 0.5, gt_ignore=[True, False]).tolist() == [1]


# ------------------------------------------------------------------------------- real dataset
def build_dataset(real: Path, out: Path) -> Path:
    """Two samples on a real desk: (stapler, box) and (stapler, stapler partly hidden)."""
    from test_sample import exact_params, place, scene_of

    from reart_data.rgbd import load_frame
    from reart_data.shards import save_manifest, write_shard
    from samert.desk import find_desk
    from samert.sample import SampleMaker

    frame = load_frame(real / "backgrounds" / "ucn_tabletop" / "000000-depth.png", layout="ucn")
    desk = find_desk(frame)
    maker = SampleMaker(exact_params(shadows=False))
    stapler = str(real / "articulated" / "stapler_103299" / "mobility.urdf")
    box = str(real / "articulated" / "box_100676" / "mobility.urdf")
    c = np.asarray(desk.support.representative_point().coords[0])
    js = maker.model(stapler).movable_joints[0]
    layouts = [[(stapler, (0.0, 0.0), 0.3, 0.16, {js: 0.3}), (box, (0.16, 0.05), 1.0, 0.2, {})],
               [(stapler, (-0.05, 0.0), 2.0, 0.18, {js: 0.5}),
                (stapler, (0.14, -0.04), -1.0, 0.15, {js: 0.1})]]
    samples = []
    for i, layout in enumerate(layouts):
        instances = []
        for iid, (urdf, dxy, yaw, size, q) in enumerate(layout, 1):
            inst = place(maker, urdf, desk, c + dxy, yaw, size, q, iid)
            instances.append(dataclasses.replace(inst, category="box" if urdf == box else "stapler"))
        scene = scene_of(instances, frame, desk, seed=i, index=i)
        samples.append(maker.make(scene, frame)[0])
    entry = write_shard(out / "000000.tar", samples)
    save_manifest(out, {"shards": [entry], "counts": {"samples": len(samples)}})
    return out


@pytest.fixture(scope="module")
def dataset(real_data, tmp_path_factory) -> Path:
    return build_dataset(real_data, tmp_path_factory.mktemp("eval") / "ds")


@pytest.fixture(scope="module")
def gt_preds(dataset) -> dict:
    return ground_truth_predictions(dataset)


def _visible_parts(dataset: Path) -> dict[str, int]:
    n: dict[str, int] = {}
    for _, doc in iter_labels(dataset):
        for inst in doc["instances"]:
            visible = sum(p["pixels_visible"] > 0 for p in inst["parts"])
            n[inst["category"]] = n.get(inst["category"], 0) + visible
    return n


def _map_parts(preds: dict, fn) -> dict:
    out = copy.deepcopy(preds)
    for instances in out.values():
        for inst in instances:
            for p in inst["parts"]:
                fn(p, inst)
    return out


def test_ground_truth_as_predictions_scores_100(dataset, gt_preds, tmp_path):
    r = evaluate(gt_preds, dataset)
    assert set(r.metrics) == {"box", "stapler"}
    n = _visible_parts(dataset)
    assert {c: r.counts[c]["n_gt"] for c in r.counts} == n
    for row in [*r.metrics.values(), r.mean]:
        for k in ("rot_AP_1:10", "rot_AP_5", "rot_AP_10", "trans_AP_1:10", "trans_AP_5", "trans_AP_10",
                  "iou_AP_0.5:0.7", "iou_AP_0.5", "iou_AP_0.7", "AP_5deg5cm", "AP_10deg10cm",
                  "det2d_AP_0.5", "joint_type_acc"):
            assert row[k] == pytest.approx(100.0), k
        assert row["axis_err_deg"] < 1e-3 and row["line_dist_cm"] < 1e-4
    assert r.counts["stapler"]["n_joints"] == n["stapler"]
    # The file round trip (JSON lines, and one JSON document) gives the same numbers.
    path = tmp_path / "gt.jsonl"
    save_predictions(path, gt_preds)
    assert len(path.read_text().splitlines()) == len(gt_preds)
    doc = tmp_path / "gt.json"
    doc.write_text(json.dumps({"schema": "reart-data/predictions/1",
                               "samples": [{"key": k, "instances": v} for k, v in gt_preds.items()]}))
    assert load_predictions(doc).keys() == load_predictions(path).keys()
    one = tmp_path / "one.jsonl"
    one.write_text(path.read_text().splitlines()[0] + "\n")  # a single line is JSON lines too
    assert list(load_predictions(one)) == ["00000000"]
    assert evaluate(doc, dataset).to_dict()["metrics"] == evaluate(path, dataset).to_dict()["metrics"]
    table = r.table()
    assert "Rotation Error" in table and "3D IoU" in table and table.count("100.0") >= 27


def _turned(preds: dict, degrees: float) -> dict:
    """Every part turned by ``degrees`` about its centre (about its longest box axis)."""
    def turn(p, _):
        R = np.asarray(p["nocs_pose"]["R"])
        s, t = p["nocs_pose"]["s"], np.asarray(p["nocs_pose"]["t"])
        center = s * R @ np.full(3, 0.5) + t
        R2 = axis_angle(R[:, int(np.argmax(p["nocs_extents"]))], math.radians(degrees)) @ R
        p["nocs_pose"] = {"R": R2.tolist(), "t": (center - s * R2 @ np.full(3, 0.5)).tolist(), "s": s}

    return _map_parts(preds, turn)


def test_rotation_offset_of_7_degrees(dataset, gt_preds):
    r = evaluate(_turned(gt_preds, 7.0), dataset)
    for c, m in [*r.metrics.items(), ("mean", r.mean)]:
        assert m["rot_AP_5"] == 0.0 and m["rot_AP_10"] == pytest.approx(100.0)
        assert m["AP_5deg5cm"] == 0.0 and m["AP_10deg10cm"] == pytest.approx(100.0)
        assert m["trans_AP_1:10"] == pytest.approx(100.0) and m["iou_AP_0.5"] == pytest.approx(100.0)
        if c != "mean":  # 0 up to 6 deg, 100 from 8 deg (7 deg itself is on the edge: labels keep 7 digits)
            curve = r.curves[c]["rot_AP"]
            assert curve[:6] == [0.0] * 6 and curve[7:] == [pytest.approx(100.0)] * 3
    # 6.5 deg: AP at 1..6 deg is 0, at 7..10 deg 100 -> AP_{1:10} = 40 exactly.
    r = evaluate(_turned(gt_preds, 6.5), dataset)
    assert [m["rot_AP_1:10"] for m in r.metrics.values()] == [pytest.approx(40.0)] * 2


def test_translation_offset_of_1_5_cm(dataset, gt_preds):
    def shift(p, _):
        R = np.asarray(p["nocs_pose"]["R"])
        p["nocs_pose"]["t"] = (np.asarray(p["nocs_pose"]["t"]) +
                               0.015 * R[:, int(np.argmax(p["nocs_extents"]))]).tolist()

    r = evaluate(_map_parts(gt_preds, shift), dataset)
    for m in [*r.metrics.values(), r.mean]:
        assert m["trans_AP_5"] == pytest.approx(100.0) and m["rot_AP_5"] == pytest.approx(100.0)
        assert m["trans_AP_1:10"] == pytest.approx(90.0)  # 0 at 1 cm, 100 at 2..10 cm
    assert r.curves["stapler"]["trans_AP"][:2] == [0.0, pytest.approx(100.0)]


def _visible_in(dataset: Path, key: str, index: int) -> int:
    doc = dict(iter_labels(dataset))[key]
    return sum(p["pixels_visible"] > 0 for p in doc["instances"][index]["parts"])


def test_missed_instance_and_false_positive_lower_ap_as_voc_says(dataset, gt_preds):
    n = _visible_parts(dataset)["stapler"]
    preds = copy.deepcopy(gt_preds)
    dropped = preds["00000001"].pop(1)  # the second stapler of sample 1 (partly hidden)
    k = n - _visible_in(dataset, "00000001", 1)  # staplers' parts still predicted, all exact
    for inst in preds["00000000"] + preds["00000001"]:
        inst["score"] = 0.5
    r = evaluate(preds, dataset)
    # Precision 1 at every rank, recall up to k/n: AP = k/n.
    assert 0 < k < n
    assert r.metrics["stapler"]["rot_AP_5"] == pytest.approx(100.0 * k / n)
    assert r.metrics["stapler"]["iou_AP_0.5"] == pytest.approx(100.0 * k / n)
    assert r.metrics["box"]["rot_AP_5"] == pytest.approx(100.0)
    assert r.mean["rot_AP_5"] == pytest.approx((100.0 * k / n + 100.0) / 2)
    # A false positive ranked above them (a stapler part 1 m away): precision i/(i+1) at the i-th
    # true positive, its envelope k/(k+1) everywhere: AP = (k/n) (k/(k+1)).
    fp = copy.deepcopy(dropped)
    fp["score"] = 0.9
    fp["parts"] = fp["parts"][:1]
    fp["parts"][0]["nocs_pose"]["t"][2] += 1.0
    preds["00000001"].append(fp)
    r = evaluate(preds, dataset)
    assert r.metrics["stapler"]["rot_AP_5"] == pytest.approx(100.0 * (k / n) * (k / (k + 1)))
    assert r.counts["stapler"]["n_pred"] == k + 1
    # A sample with no predictions at all: all its parts are missed (unless only_predicted).
    preds = copy.deepcopy(gt_preds)
    del preds["00000001"]
    r = evaluate(preds, dataset)
    k = _visible_in(dataset, "00000000", 0)
    assert r.metrics["stapler"]["rot_AP_5"] == pytest.approx(100.0 * k / n)
    r = evaluate(preds, dataset, EvalSettings(only_predicted=True))
    assert r.metrics["stapler"]["rot_AP_5"] == pytest.approx(100.0) and r.samples == 1


def test_joint_errors(dataset, gt_preds):
    preds = copy.deepcopy(gt_preds)
    for instances in preds.values():
        for inst in instances:
            for j in inst["joints"]:
                if j["type"] != "revolute":
                    continue
                a = np.asarray(j["axis"]) / np.linalg.norm(j["axis"])
                u = np.cross(a, [0.0, 0.0, 1.0] if abs(a[2]) < 0.9 else [1.0, 0.0, 0.0])
                u /= np.linalg.norm(u)
                # Origin 1 cm off along u (perpendicular to the axis), axis turned 3 deg about u:
                # both lines lie in planes normal to u, 1 cm apart -> skew lines 1 cm apart.
                j["origin"] = (np.asarray(j["origin"]) + 0.01 * u).tolist()
                j["axis"] = (-(axis_angle(u, math.radians(3.0)) @ a)).tolist()  # sign flip: undirected
    r = evaluate(preds, dataset)
    for cat in ("box", "stapler"):
        assert r.metrics[cat]["axis_err_deg"] == pytest.approx(3.0, abs=1e-3)
        assert r.metrics[cat]["line_dist_cm"] == pytest.approx(1.0, abs=1e-4)
        assert r.metrics[cat]["joint_type_acc"] == pytest.approx(100.0)
        assert r.metrics[cat]["rot_AP_5"] == pytest.approx(100.0)
    directed = evaluate(preds, dataset, EvalSettings(directed_axes=True))
    assert directed.metrics["stapler"]["axis_err_deg"] == pytest.approx(177.0, abs=1e-3)
    # Every joint called prismatic: the true ones are fixed (root parts) or revolute, so 0 %.
    for instances in preds.values():
        for inst in instances:
            for j in inst["joints"]:
                j["type"] = "prismatic"
    assert evaluate(preds, dataset).metrics["stapler"]["joint_type_acc"] == 0.0


def test_bad_predictions_are_named(dataset, gt_preds, tmp_path):
    preds = copy.deepcopy(gt_preds)
    preds["99999999"] = []
    with pytest.raises(InputError, match="99999999"):
        evaluate(preds, dataset)
    preds = copy.deepcopy(gt_preds)
    del preds["00000000"][0]["parts"][1]["nocs_extents"]
    with pytest.raises(InputError, match=r"00000000: instances\[0\]\.parts\[1\].*3D box"):
        evaluate(preds, dataset)
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"key": "00000000", "instances": []}\n{"key": \n')
    with pytest.raises(InputError, match="line 2"):
        load_predictions(bad)


def test_cli_eval(dataset, gt_preds, tmp_path, capsys):
    path = tmp_path / "pred.jsonl"
    save_predictions(path, gt_preds)
    out = tmp_path / "results.json"
    assert main(["eval", str(path), str(dataset), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "stapler" in text and "Translation Error" in text
    res = json.loads(out.read_text())
    assert res["mean"]["rot_AP_5"] == 100.0 and res["samples"] == 2
    assert main(["eval", str(tmp_path / "missing.jsonl"), str(dataset)]) == 2
