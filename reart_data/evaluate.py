"""Score part-level pose predictions against a dataset's labels, in the paper's table layout.

``evaluate(pred, dataset)`` reads predictions (``docs/evaluation.md``: JSON lines, one sample per
line, or one JSON document), matches predicted parts to ground-truth parts per sample and class by
3D IoU (greedy by score, :func:`reart_data.metrics.greedy_match`) and returns AP (percent, VOC
all-point) at rotation / translation / 3D IoU thresholds, plus joint errors of matched parts. All
poses are in the OpenCV camera frame of the sample, metres; errors in degrees and centimetres.

Why one module (~520 lines): reading predictions, matching, AP and the report table are one
pipeline over one prediction schema; split, each piece would import all the others.
"""

from __future__ import annotations

import json
import logging
import math
from collections import defaultdict
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .io import atomic_write_text
from .labels import round_floats
from .metrics import (
    IOU_THRESHOLDS,
    ROT_THRESHOLDS_DEG,
    TRANS_THRESHOLDS_CM,
    Box3D,
    average_precision,
    box_iou,
    box_iou_2d,
    greedy_match,
    line_distance,
    rotation_error_deg,
    translation_error_cm,
    vector_angle_deg,
)
from .shards import iter_labels, load_manifest

log = logging.getLogger(__name__)

PRED_SCHEMA = "reart-data/predictions/1"
JOINT_TYPES = ("fixed", "revolute", "prismatic")
_TYPE_ALIAS = {"continuous": "revolute"}
# Metric names, in the table's order. AP values are percent; NaN where a class has no ground truth.
TABLE_COLUMNS = ("rot_AP_1:10", "rot_AP_5", "rot_AP_10", "trans_AP_1:10", "trans_AP_5", "trans_AP_10",
                 "iou_AP_0.5:0.7", "iou_AP_0.5", "iou_AP_0.7")
EXTRA_COLUMNS = ("AP_5deg5cm", "AP_10deg10cm", "det2d_AP_0.5", "joint_type_acc", "axis_err_deg",
                 "line_dist_cm")


# ------------------------------------------------------------------------------------- reading
def _samples_of(doc: object, where: Path) -> Iterator[tuple[str, object]]:
    if isinstance(doc, dict) and "key" in doc and "samples" not in doc:
        doc = [doc]  # JSON lines with a single line
    if isinstance(doc, dict) and "samples" in doc:
        samples = doc["samples"]
        if isinstance(samples, dict):
            yield from samples.items()
            return
        doc = samples
    if not isinstance(doc, list):
        raise InputError("expected JSON lines of samples or a document with 'samples'", where)
    for s in doc:
        if not isinstance(s, dict) or "key" not in s:
            raise InputError("every sample needs a 'key'", where)
        yield str(s["key"]), s


def load_predictions(path: str | Path) -> dict[str, list[dict]]:
    """Predictions by sample key: a JSON-lines file (one ``{"key", "instances"}`` per line) or one
    JSON document ``{"schema", "samples": [...] | {key: {"instances": [...]}}}``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("prediction file does not exist", path) from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read predictions ({e})", path) from None
    try:
        docs = _samples_of(json.loads(text), path)
    except json.JSONDecodeError:  # JSON lines
        rows = []
        for n, line in enumerate(text.splitlines(), 1):
            if line.strip():
                try:
                    rows.append(json.loads(line))
                except json.JSONDecodeError as e:
                    raise InputError(f"line {n} is not valid JSON ({e.msg})", path) from None
        docs = _samples_of(rows, path)
    out: dict[str, list[dict]] = {}
    for key, sample in docs:
        if key in out:
            raise InputError(f"sample {key} appears twice", path)
        instances = sample.get("instances") if isinstance(sample, dict) else sample
        if not isinstance(instances, list):
            raise InputError(f"sample {key}: 'instances' must be a list", path)
        out[key] = instances
    return out


def save_predictions(path: str | Path, predictions: Mapping[str, list[dict]]) -> None:
    """Write predictions as JSON lines (one sample per line, keys in order), atomically."""
    lines = [json.dumps({"key": k, "instances": round_floats(v, 9)}, sort_keys=True)
             for k, v in predictions.items()]
    atomic_write_text(path, "\n".join(lines) + ("\n" if lines else ""))


def ground_truth_predictions(dataset: str | Path) -> dict[str, list[dict]]:
    """The labels of a dataset as predictions (score 1): a perfect submission, for checks."""
    out = {}
    for key, doc in iter_labels(dataset):
        instances = []
        for inst in doc.get("instances", []):
            by_link = {p["link"]: p["part_id"] for p in inst["parts"]}
            parts = [{"part_id": p["part_id"], "name": p["name"], "nocs_pose": p["nocs_pose"],
                      "nocs_extents": (np.asarray(p["nocs"]["extents"]) / p["nocs"]["diagonal"]).tolist()}
                     for p in inst["parts"]]
            joints = [{"child": by_link[j["child"]], "type": j["type"], "axis": j["axis_cam"],
                       "origin": j["origin_cam"]} for j in inst["joints"] if j["child"] in by_link]
            instances.append({"category": inst["category"], "score": 1.0, "box": inst["bbox_visible"],
                              "parts": parts, "joints": joints})
        out[key] = instances
    return out


# ------------------------------------------------------------------------------ internal items
@dataclass
class _Part:
    cls: str
    score: float
    R: np.ndarray
    center: np.ndarray      # camera frame, metres: the NOCS centre p' = (0.5, 0.5, 0.5)
    box: Box3D
    joint: dict | None      # {"type", "axis", "origin"} in the camera frame
    ignore: bool = False


def _array(x: object, shape: tuple[int, ...], where: str) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float).reshape(shape)
    except (TypeError, ValueError):
        raise InputError(f"expected numbers of shape {shape}, got {str(x)[:60]}", where) from None
    if not np.isfinite(a).all():
        raise InputError("non-finite number", where)
    return a


def _pred_box(part: dict, where: str) -> Box3D | None:
    b = part.get("box3d")
    if b is None:
        return None
    if isinstance(b, dict):
        return Box3D(_array(b.get("center"), (3,), f"{where}.box3d.center"),
                     _array(b.get("R"), (3, 3), f"{where}.box3d.R"),
                     _array(b.get("size"), (3,), f"{where}.box3d.size"))
    return Box3D.from_corners(_array(b, (8, 3), f"{where}.box3d"))


def _pred_part(part: dict, inst: dict, cls: str, joint: dict | None, where: str) -> _Part:
    score = float(_array(part.get("score", inst.get("score")), (), f"{where}.score"))
    box = _pred_box(part, where)
    pose = part.get("nocs_pose")
    if pose is not None:
        if not isinstance(pose, dict):
            raise InputError("'nocs_pose' must be {R, t, s}", where)
        R = _array(pose.get("R"), (3, 3), f"{where}.nocs_pose.R")
        t = _array(pose.get("t"), (3,), f"{where}.nocs_pose.t")
        s = float(_array(pose.get("s"), (), f"{where}.nocs_pose.s"))
        center = s * R @ np.full(3, 0.5) + t
        if box is None and part.get("nocs_extents") is not None:
            box = Box3D.from_nocs_pose(R, t, s, _array(part["nocs_extents"], (3,), f"{where}.nocs_extents"))
    elif box is not None:
        R, center = box.R, box.center
    else:
        raise InputError("a part needs 'nocs_pose' or 'box3d'", where)
    if box is None:
        raise InputError("a part needs a 3D box: 'box3d', or 'nocs_extents' with its 'nocs_pose'", where)
    return _Part(cls, score, R, center, box, joint)


def _pred_joints(inst: dict, where: str) -> dict[object, dict]:
    joints = {}
    for j, jt in enumerate(inst.get("joints") or []):
        w = f"{where}.joints[{j}]"
        if not isinstance(jt, dict) or "child" not in jt:
            raise InputError("a joint needs 'child' (the part_id it moves)", w)
        jtype = _TYPE_ALIAS.get(jt.get("type"), jt.get("type"))
        if jtype not in JOINT_TYPES:
            raise InputError(f"joint type must be one of {', '.join(JOINT_TYPES)}, got {jt.get('type')!r}", w)
        axis = None if jt.get("axis") is None else _array(jt["axis"], (3,), f"{w}.axis")
        if axis is not None and not np.linalg.norm(axis) > 0:
            raise InputError("a joint axis must not be zero", w)
        joints[jt["child"]] = {
            "type": jtype, "axis": axis,
            "origin": None if jt.get("origin") is None else _array(jt["origin"], (3,), f"{w}.origin"),
        }
    return joints


def _class_of(category: str, part_name: object, classes: str) -> str:
    return category if classes == "category" else f"{category}/{part_name}"


def _gt_items(doc: dict, classes: str, min_visible_px: int) -> tuple[list[_Part], list[tuple]]:
    parts, instances = [], []
    for inst in doc.get("instances", []):
        cat = inst["category"]
        joints = {j["child"]: j for j in inst.get("joints", [])}
        for p in inst["parts"]:
            pose = p["nocs_pose"]
            R, t, s = np.asarray(pose["R"], float), np.asarray(pose["t"], float), float(pose["s"])
            j = joints.get(p["link"])
            joint = None if j is None else {"type": _TYPE_ALIAS.get(j["type"], j["type"]),
                                            "axis": np.asarray(j["axis_cam"], float),
                                            "origin": np.asarray(j["origin_cam"], float)}
            parts.append(_Part(_class_of(cat, p.get("name"), classes), 1.0, R, s * R @ np.full(3, 0.5) + t,
                               Box3D.from_corners(p["bbox3d_cam"]), joint,
                               ignore=p.get("pixels_visible", 0) < min_visible_px))
        instances.append((cat, inst.get("bbox_visible"), inst.get("pixels_visible", 0) < min_visible_px))
    return parts, instances


def _pred_items(key: str, instances: list, classes: str) -> tuple[list[_Part], list[tuple]]:
    parts, boxes = [], []
    for i, inst in enumerate(instances):
        where = f"sample {key}: instances[{i}]"
        if not isinstance(inst, dict) or not isinstance(inst.get("category"), str):
            raise InputError("an instance needs a 'category' (string)", where)
        if "score" not in inst:
            raise InputError("an instance needs a 'score'", where)
        joints = _pred_joints(inst, where)
        for k, p in enumerate(inst.get("parts") or []):
            if not isinstance(p, dict):
                raise InputError("a part must be an object", f"{where}.parts[{k}]")
            parts.append(_pred_part(p, inst, _class_of(inst["category"], p.get("name"), classes),
                                    joints.get(p.get("part_id", k + 1)), f"{where}.parts[{k}]"))
        box = inst.get("box")
        boxes.append((inst["category"], float(_array(inst["score"], (), f"{where}.score")),
                      None if box is None else _array(box, (4,), f"{where}.box").tolist()))
    return parts, boxes


# ---------------------------------------------------------------------------------- accumulate
@dataclass
class _ClassStats:
    n_gt: int = 0
    n_ignored: int = 0
    n_pred: int = 0
    scores: list = field(default_factory=list)       # pose matching: one row per counted prediction
    rot: list = field(default_factory=list)          # error of the matched pair, inf if unmatched
    trans: list = field(default_factory=list)
    iou_scores: dict = field(default_factory=lambda: defaultdict(list))  # threshold -> scores
    iou_tp: dict = field(default_factory=lambda: defaultdict(list))
    joint_type_ok: list = field(default_factory=list)
    axis_err: list = field(default_factory=list)
    line_dist: list = field(default_factory=list)
    det_n_gt: int = 0
    det_scores: list = field(default_factory=list)
    det_tp: list = field(default_factory=list)


@dataclass
class EvalSettings:
    """``iou_pose_threshold``: the 3D IoU a prediction needs with a ground-truth part to be scored on
    pose (NOCS' 0.1). ``min_visible_px``: ground-truth parts (and instances) with fewer visible pixels
    are ignored (neither missed nor matched). ``classes``: ``"category"`` or ``"part"`` (category and
    part name). ``sym_axes``: category -> NOCS-frame axis of rotational symmetry. ``directed_axes``:
    joint axis errors keep the sign (else a flipped axis is 0 degrees off). ``min_box_size_m``: box
    edges shorter than this are lengthened to it before 3D IoU (flat parts, e.g. a box's flaps
    modelled as planes, would otherwise have zero volume and never match)."""

    iou_pose_threshold: float = 0.1
    min_visible_px: int = 1
    classes: str = "category"
    only_predicted: bool = False
    sym_axes: dict = field(default_factory=dict)
    directed_axes: bool = False
    min_box_size_m: float = 0.005


@dataclass
class EvalResults:
    """Per class (and ``mean`` over classes with ground truth): metric name -> value. AP in percent,
    ``axis_err_deg`` and ``line_dist_cm`` means over matched parts, ``joint_type_acc`` percent."""

    metrics: dict[str, dict[str, float]]
    mean: dict[str, float]
    counts: dict[str, dict[str, int]]
    curves: dict[str, dict[str, list[float]]]
    settings: dict
    samples: int

    def to_dict(self) -> dict:
        return round_floats({"schema": "reart-data/eval/1", "samples": self.samples,
                             "settings": self.settings, "metrics": self.metrics, "mean": self.mean,
                             "counts": self.counts, "curves": self.curves}, 4)

    def table(self) -> str:
        """The paper's table (Rotation Error | Translation Error | 3D IoU, AP in percent) and a
        second one with combined thresholds, 2D detection, joints and counts."""
        def f(v: float) -> str:
            return "-" if v is None or not math.isfinite(v) else f"{v:.1f}"

        rows = sorted(self.metrics) + ["mean"]
        w = max(8, *(len(r) for r in rows))
        head = (f"{'':<{w}} | {'Rotation Error':^22} | {'Translation Error':^22} | {'3D IoU':^24}\n"
                f"{'Category':<{w}} | {'AP1:10':>6} {'AP5':>6} {'AP10':>8} | {'AP1:10':>6} {'AP5':>6} "
                f"{'AP10':>8} | {'AP.5:.7':>8} {'AP.5':>6} {'AP.7':>8}")
        lines = [head, "-" * len(head.splitlines()[1])]
        for r in rows:
            m = self.mean if r == "mean" else self.metrics[r]
            v = [f(m.get(c)) for c in TABLE_COLUMNS]
            if r == "mean":
                lines.append("-" * len(head.splitlines()[1]))
            lines.append(f"{r:<{w}} | {v[0]:>6} {v[1]:>6} {v[2]:>8} | {v[3]:>6} {v[4]:>6} {v[5]:>8} | "
                         f"{v[6]:>8} {v[7]:>6} {v[8]:>8}")
        head2 = (f"{'Category':<{w}} | {'5°5cm':>6} {'10°10cm':>8} {'det@.5':>7} | {'type%':>6} "
                 f"{'axis°':>6} {'line cm':>8} | {'GT parts':>8} {'preds':>6}")
        lines += ["", head2, "-" * len(head2)]
        for r in rows:
            m = self.mean if r == "mean" else self.metrics[r]
            v = [f(m.get(c)) for c in EXTRA_COLUMNS]
            n = self.counts.get(r, {})
            if r == "mean":
                lines.append("-" * len(head2))
                n = {k: sum(c[k] for c in self.counts.values()) for k in ("n_gt", "n_pred")}
            lines.append(f"{r:<{w}} | {v[0]:>6} {v[1]:>8} {v[2]:>7} | {v[3]:>6} {v[4]:>6} {v[5]:>8} | "
                         f"{n.get('n_gt', 0):>8} {n.get('n_pred', 0):>6}")
        return "\n".join(lines)


def _score_image(stats: dict[str, _ClassStats], gt: list[_Part], pred: list[_Part], s: EvalSettings) -> None:
    for cls in {p.cls for p in gt} | {p.cls for p in pred}:
        g = [p for p in gt if p.cls == cls]
        q = [p for p in pred if p.cls == cls]
        st = stats[cls]
        st.n_gt += sum(not p.ignore for p in g)
        st.n_ignored += sum(p.ignore for p in g)
        st.n_pred += len(q)
        if not q:
            continue
        scores = [p.score for p in q]
        pad = s.min_box_size_m
        ious = np.array([[box_iou(a.box.padded(pad), b.box.padded(pad)) for b in g] for a in q])
        ious = ious.reshape(len(q), len(g))
        ignore = [p.ignore for p in g]
        for thr in IOU_THRESHOLDS:
            for p, m in zip(q, greedy_match(scores, ious, thr, ignore), strict=True):
                if m >= 0 and g[m].ignore:
                    continue  # matched an ignored part: not counted
                st.iou_scores[thr].append(p.score)
                st.iou_tp[thr].append(m >= 0)
        sym = s.sym_axes.get(cls.split("/")[0])
        for p, m in zip(q, greedy_match(scores, ious, s.iou_pose_threshold, ignore), strict=True):
            if m >= 0 and g[m].ignore:
                continue
            st.scores.append(p.score)
            if m < 0:
                st.rot.append(math.inf)
                st.trans.append(math.inf)
                continue
            t = g[m]
            st.rot.append(rotation_error_deg(p.R, t.R, sym))
            st.trans.append(translation_error_cm(p.center, t.center))
            if t.joint is None:
                continue
            pj = p.joint
            st.joint_type_ok.append(pj is not None and pj["type"] == t.joint["type"])
            if pj is None or pj["axis"] is None or t.joint["type"] == "fixed":
                continue
            st.axis_err.append(vector_angle_deg(pj["axis"], t.joint["axis"], directed=s.directed_axes))
            if t.joint["type"] == "revolute" and pj["origin"] is not None:
                st.line_dist.append(100.0 * line_distance(pj["origin"], pj["axis"], t.joint["origin"],
                                                          t.joint["axis"]))


def _score_detections(stats: dict[str, _ClassStats], gt: list[tuple], pred: list[tuple]) -> None:
    for cat in {c for c, *_ in gt} | {c for c, *_ in pred}:
        g = [(b, ign) for c, b, ign in gt if c == cat and b is not None]
        q = [(sc, b) for c, sc, b in pred if c == cat]
        st = stats[cat]
        st.det_n_gt += sum(not ign for _, ign in g)
        ious = np.array([[0.0 if b is None else box_iou_2d(b, gb) for gb, _ in g] for _, b in q])
        match = greedy_match([sc for sc, _ in q], ious.reshape(len(q), len(g)), 0.5, [i for _, i in g])
        for (sc, _), m in zip(q, match, strict=True):
            if m >= 0 and g[m][1]:
                continue
            st.det_scores.append(sc)
            st.det_tp.append(m >= 0)


def _pct(x: float) -> float:
    return 100.0 * x


def _finish(st: _ClassStats, has_boxes: bool) -> tuple[dict[str, float], dict[str, list[float]]]:
    rot, trans = np.asarray(st.rot, float), np.asarray(st.trans, float)

    def ap(ok: np.ndarray) -> float:
        return _pct(average_precision(st.scores, ok, st.n_gt))

    rot_curve = [ap(rot <= d) for d in ROT_THRESHOLDS_DEG]
    trans_curve = [ap(trans <= c) for c in TRANS_THRESHOLDS_CM]
    iou_curve = [_pct(average_precision(st.iou_scores[t], st.iou_tp[t], st.n_gt)) for t in IOU_THRESHOLDS]
    by = dict(zip(ROT_THRESHOLDS_DEG, rot_curve, strict=True))
    bt = dict(zip(TRANS_THRESHOLDS_CM, trans_curve, strict=True))
    bi = dict(zip(IOU_THRESHOLDS, iou_curve, strict=True))
    m = {
        "rot_AP_1:10": float(np.mean(rot_curve)), "rot_AP_5": by[5.0], "rot_AP_10": by[10.0],
        "trans_AP_1:10": float(np.mean(trans_curve)), "trans_AP_5": bt[5.0], "trans_AP_10": bt[10.0],
        "iou_AP_0.5:0.7": float(np.mean(iou_curve)), "iou_AP_0.5": bi[0.5], "iou_AP_0.7": bi[0.7],
        "AP_5deg5cm": ap((rot <= 5.0) & (trans <= 5.0)), "AP_10deg10cm": ap((rot <= 10.0) & (trans <= 10.0)),
        "det2d_AP_0.5": _pct(average_precision(st.det_scores, st.det_tp, st.det_n_gt)) if has_boxes
        else float("nan"),
        "joint_type_acc": _pct(float(np.mean(st.joint_type_ok))) if st.joint_type_ok else float("nan"),
        "axis_err_deg": float(np.mean(st.axis_err)) if st.axis_err else float("nan"),
        "line_dist_cm": float(np.mean(st.line_dist)) if st.line_dist else float("nan"),
    }
    curves = {"rot_deg": list(ROT_THRESHOLDS_DEG), "rot_AP": rot_curve, "trans_cm": list(TRANS_THRESHOLDS_CM),
              "trans_AP": trans_curve, "iou": list(IOU_THRESHOLDS), "iou_AP": iou_curve}
    return m, curves


def evaluate(pred: str | Path | Mapping[str, list[dict]], dataset: str | Path,
             settings: EvalSettings | None = None, progress: bool = False) -> EvalResults:
    """Score predictions (a file, or a mapping key -> instances) against a dataset folder or shard.

    Every dataset sample counts (a sample without predictions has all its parts missed) unless
    ``settings.only_predicted``; a predicted key that is not in the dataset is an InputError.
    """
    s = settings or EvalSettings()
    if s.classes not in ("category", "part"):
        raise InputError(f"classes must be 'category' or 'part', got {s.classes!r}")
    preds = load_predictions(pred) if isinstance(pred, str | Path) else dict(pred)
    has_boxes = any(i.get("box") is not None for v in preds.values() for i in v if isinstance(i, dict))
    stats: dict[str, _ClassStats] = defaultdict(_ClassStats)
    det_stats: dict[str, _ClassStats] = defaultdict(_ClassStats)
    seen, n = set(), 0
    labels: Iterable = iter_labels(dataset)
    if progress:
        from tqdm import tqdm

        total = load_manifest(dataset).get("counts", {}).get("samples") if Path(dataset).is_dir() else None
        labels = tqdm(labels, total=total, desc="eval", unit="sample")
    for key, doc in labels:
        seen.add(key)
        if s.only_predicted and key not in preds:
            continue
        n += 1
        gt_parts, gt_inst = _gt_items(doc, s.classes, s.min_visible_px)
        pr_parts, pr_inst = _pred_items(key, preds.get(key, []), s.classes)
        _score_image(stats, gt_parts, pr_parts, s)
        _score_detections(det_stats, gt_inst, pr_inst)
    unknown = sorted(set(preds) - seen)
    if unknown:
        raise InputError(f"{len(unknown)} predicted sample(s) not in the dataset: {', '.join(unknown[:5])}",
                         pred if isinstance(pred, str | Path) else None)
    missing = n - len(set(preds) & seen)
    if missing:
        log.warning("%d of %d samples have no predictions (their parts count as missed)", missing, n)
    metrics, counts, curves = {}, {}, {}
    for cls in sorted(stats):
        st = stats[cls]
        d = det_stats[cls.split("/")[0]]
        st.det_n_gt, st.det_scores, st.det_tp = d.det_n_gt, d.det_scores, d.det_tp
        metrics[cls], curves[cls] = _finish(st, has_boxes)
        counts[cls] = {"n_gt": st.n_gt, "n_ignored": st.n_ignored, "n_pred": st.n_pred,
                       "n_joints": len(st.joint_type_ok)}
    names = TABLE_COLUMNS + EXTRA_COLUMNS
    with_gt = [c for c in metrics if counts[c]["n_gt"] > 0]
    mean = {k: _nanmean([metrics[c][k] for c in with_gt]) for k in names}
    sdict = {"iou_pose_threshold": s.iou_pose_threshold, "min_visible_px": s.min_visible_px,
             "classes": s.classes, "only_predicted": s.only_predicted, "sym_axes": s.sym_axes,
             "directed_axes": s.directed_axes, "min_box_size_m": s.min_box_size_m}
    return EvalResults(metrics, mean, counts, curves, sdict, n)


def _nanmean(values: list[float]) -> float:
    v = [x for x in values if math.isfinite(x)]
    return float(np.mean(v)) if v else float("nan")


def evaluate_detections(pred: str | Path | Mapping[str, list[dict]], dataset: str | Path,
                        settings: EvalSettings | None = None) -> dict:
    """2D detection AP at IoU 0.5 (percent, VOC all-point) per category of the instances' ``box``
    and ``score`` (parts are not needed), matched greedily by score to the labels' ``bbox_visible``
    of the same category; instances with fewer than ``settings.min_visible_px`` visible pixels are
    ignored. Returns ``{"AP50": {category: AP}, "mean": AP, "counts": {category: {"n_gt",
    "n_pred"}}, "samples": n, "table": text}``."""
    s = settings or EvalSettings()
    preds = load_predictions(pred) if isinstance(pred, str | Path) else dict(pred)
    stats: dict[str, _ClassStats] = defaultdict(_ClassStats)
    seen, n = set(), 0
    for key, doc in iter_labels(dataset):
        seen.add(key)
        if s.only_predicted and key not in preds:
            continue
        n += 1
        _, gt_inst = _gt_items(doc, "category", s.min_visible_px)
        _, pr_inst = _pred_items(key, preds.get(key, []), "category")
        if any(b is None for _, _, b in pr_inst):
            raise InputError("every instance needs a 'box' for the detection AP", f"sample {key}")
        _score_detections(stats, gt_inst, pr_inst)
    unknown = sorted(set(preds) - seen)
    if unknown:
        raise InputError(f"{len(unknown)} predicted sample(s) not in the dataset: {', '.join(unknown[:5])}",
                         pred if isinstance(pred, str | Path) else None)
    ap = {c: _pct(average_precision(st.det_scores, st.det_tp, st.det_n_gt)) for c, st in sorted(stats.items())}
    counts = {c: {"n_gt": st.det_n_gt, "n_pred": len(st.det_scores)} for c, st in sorted(stats.items())}
    mean = _nanmean([ap[c] for c in ap if counts[c]["n_gt"] > 0])
    w = max(8, *(len(c) for c in ap)) if ap else 8
    lines = [f"{'Category':<{w}} | {'AP50':>6} | {'GT':>5} {'dets':>5}", "-" * (w + 23)]
    lines += [f"{c:<{w}} | {ap[c]:>6.1f} | {counts[c]['n_gt']:>5} {counts[c]['n_pred']:>5}" for c in ap]
    lines += ["-" * (w + 23), f"{'mean':<{w}} | {mean:>6.1f} |"]
    return round_floats({"AP50": ap, "mean": mean, "counts": counts, "samples": n, "table": "\n".join(lines)}, 4)
