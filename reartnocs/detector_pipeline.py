"""ReArtNOCS from the image: detections (:mod:`reartnocs.detector`) feed the pose pipeline of
:mod:`reartnocs.train` unchanged (crop -> parts -> NOCS -> joints -> poses).

- :func:`evaluate_detected`: ``reartnocs eval --boxes detected``: every detection of at least
  ``min_score`` is cropped (the box as detected, no jitter) and posed; the paper's table from
  ``reart_data.evaluate`` scores them against every labelled part, so a missed instance's parts are
  missed. The simple per-part errors are those of detections matched (IoU >= 0.5, same category,
  greedy by score) to a labelled instance, whose labels the crop then carries for the statistics
  only; the network never sees them. The report adds the detector's AP at IoU 0.5 per category.
- :func:`predict`: ``reartnocs predict``: raw RGB-D frames (any ``reart_data.rgbd`` layout, with
  its intrinsics) or the samples of shards -> ``predictions.jsonl`` (``reart-data/predictions/1``,
  ``docs/evaluation.md``) and one overlay picture per frame (:func:`draw_prediction`). The desk
  frame's plane (``model.frame: desk``) comes from the labels of a shard sample, or from a RANSAC
  fit of the frame's depth (``samert.desk.find_desk``) for a raw frame.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from reart_data.errors import InputError
from reart_data.labels import Sample, round_floats

from .data import CropParams, crop_cloud, jitter_box, part_table
from .detector import LoadedDetector, detect_dataset, load_detector, sample_frame

log = logging.getLogger(__name__)


@dataclass
class PoseNet:
    """The pose network of a checkpoint, ready to predict crops."""

    predict: object            # clouds -> per-point outputs (train.predict_clouds)
    crop: CropParams
    mirror: bool
    mirror_categories: set[str] | None
    epoch: int
    rest_axes: dict = field(default_factory=dict)   # category -> resting axis (train.rest_axes)
    edge_tols: dict = field(default_factory=dict)   # category -> edge tolerance, deg (train.edge_tolerances)


def load_pose_net(ckpt: str | Path, rest: bool = True, edges: bool = True) -> PoseNet:
    """The network of a ``reartnocs train`` checkpoint with the crop parameters it was trained on
    (no jitter), its mirror-symmetric categories and, with ``rest``, its categories' resting axes
    and, with ``edges`` too, their edge tolerances (as ``reartnocs eval`` takes them)."""
    from .train import (
        MIRROR_RATE_MIN,
        edge_tolerances,
        load_checkpoint,
        mirror_rates,
        model_from_checkpoint,
        predict_clouds,
        rest_axes,
    )

    state = load_checkpoint(ckpt)
    model = model_from_checkpoint(state)
    mirror = bool(state["config"]["model"].get("mirror_nocs", False))
    cats = None
    if mirror:
        rates = mirror_rates(state, model)
        if rates is not None:
            cats = {c for c, r in rates.items() if r >= MIRROR_RATE_MIN}
    return PoseNet(lambda clouds: predict_clouds(model, clouds), CropParams(**{**state["crop"], "jitter": 0.0}),
                   mirror, cats, state["epoch"], rest_axes(state) if rest else {},
                   edge_tolerances(state) if rest and edges else {})


def match_detections(dets: Sequence[dict], instances: Sequence[dict], iou: float = 0.5) -> list[dict | None]:
    """Per detection, the labelled instance it matches (same category, 2D IoU >= ``iou`` with its
    ``bbox_visible``, greedy by score: ``reart_data.metrics.greedy_match``) or None."""
    from reart_data.metrics import box_iou_2d, greedy_match

    out: list[dict | None] = [None] * len(dets)
    for cat in {d["category"] for d in dets}:
        di = [i for i, d in enumerate(dets) if d["category"] == cat]
        gi = [g for g in instances if g.get("category") == cat and g.get("bbox_visible")]
        if not gi:
            continue
        ious = np.array([[box_iou_2d(dets[i]["box"], g["bbox_visible"]) for g in gi] for i in di])
        for i, m in zip(di, greedy_match([dets[i]["score"] for i in di], ious, iou), strict=True):
            if m >= 0:
                out[i] = gi[m]
    return out


def detection_crops(sample: Sample, dets: Sequence[dict], crop: CropParams, rng: np.random.Generator,
                    labelled: bool = True) -> Iterator[tuple[dict, dict, bool]]:
    """``(instance entry, cloud, has labels)`` per detection with enough depth in its box. The
    entry carries the detection's ``category`` and ``score``; with ``labelled`` a detection
    matched to a labelled instance (:func:`match_detections`) is cropped with that instance's
    labels (for the statistics), the others without."""
    H, W = sample.depth.shape
    matches = match_detections(dets, sample.instances) if labelled else [None] * len(dets)
    for d, inst in zip(dets, matches, strict=True):
        box = jitter_box(d["box"], 0.0, rng, W, H)
        entry = {"category": d["category"], "score": float(d["score"]), "id": None, "model_id": ""}
        if inst is not None and max((int(p["part_id"]) for p in inst["parts"]), default=0) <= crop.max_parts:
            cloud = crop_cloud(sample, box, int(inst["id"]), crop, rng, part_table(inst, crop.max_parts))
            if cloud is not None:
                yield {**inst, **entry, "id": inst["id"], "model_id": inst.get("model_id", "")}, cloud, True
                continue
        cloud = crop_cloud(sample, box, None, crop, rng)
        if cloud is not None:
            yield entry, cloud, False


def pose_unlabelled(net: PoseNet, items: Sequence[tuple[Sample, dict, dict]], refine: bool = True
                    ) -> list[tuple[dict, dict]]:
    """``(instance prediction, per-point outputs)`` of unlabelled crops (``train.instance_prediction``)."""
    from .train import instance_prediction

    outs = net.predict([c for _, _, c in items])
    res = []
    for (_, inst, cloud), p in zip(items, outs, strict=True):
        mirror = net.mirror and (net.mirror_categories is None or inst["category"] in net.mirror_categories)
        res.append((instance_prediction(inst, cloud, p, refine=refine, score=inst["score"], mirror=mirror,
                                        rest_axis=net.rest_axes.get(inst["category"]),
                                        edge_tol_deg=net.edge_tols.get(inst["category"])), p))
    return res


def _flush(acc, net: PoseNet, queues: dict[bool, list[tuple]], refine: bool, batch_size: int) -> None:
    """Pose the queued crops once a queue holds ``batch_size``: labelled ones through the
    accumulator of ``train.evaluate_checkpoint`` (predictions and simple errors), unlabelled ones
    into its predictions only."""
    if len(queues[True]) >= batch_size:
        acc.add(net.predict, queues[True])
        queues[True] = []
    if len(queues[False]) >= batch_size:
        for (s, _, _), (pi, _) in zip(queues[False], pose_unlabelled(net, queues[False], refine), strict=True):
            acc.preds.setdefault(s.key, []).append(pi)
        queues[False] = []


def evaluate_detected(ckpt: str | Path, detector: str | Path | LoadedDetector, data: Sequence[str | Path],
                      out: str | Path | None = None, refine: bool = True, limit: int = 0, batch_size: int = 16,
                      min_score: float = 0.3, progress: bool = True, seed: int = 0, rest: bool = True,
                      edges: bool = True) -> dict:
    """``reartnocs eval --boxes detected`` (module doc): the report of
    ``train.evaluate_checkpoint`` (``boxes: "detected"``) plus, per dataset, ``detection`` (the
    detector's AP at IoU 0.5 per category on all its detections). ``limit``: images per dataset.
    With ``out``: ``predictions_NAME.jsonl``, ``detections_NAME.jsonl`` and ``report.json``.
    ``detector``: a checkpoint, or a loaded detector (anything with ``detect(frames)`` as
    :meth:`~reartnocs.detector.LoadedDetector.detect`, called on the samples in file order)."""
    from reart_data.evaluate import EvalSettings, evaluate_detections, save_predictions
    from reart_data.io import atomic_write_text

    from .train import _EvalAccumulator, add_dataset_result

    net = load_pose_net(ckpt, rest, edges)
    det = load_detector(detector) if isinstance(detector, str | Path) else detector
    outdir = Path(out) if out else None
    name = str(detector) if isinstance(detector, str | Path) else type(detector).__name__
    report: dict = {"checkpoint": str(ckpt), "detector": name, "boxes": "detected", "min_score": min_score,
                    "epoch": net.epoch, "datasets": {},
                    "mirror_categories": None if net.mirror_categories is None else sorted(net.mirror_categories),
                    "rest_axes": {c: a.tolist() for c, a in sorted(net.rest_axes.items())},
                    "edge_tolerances_deg": dict(sorted(net.edge_tols.items()))}
    rng = np.random.default_rng(seed)
    for folder in data:
        acc = _EvalAccumulator(refine=refine, mirror=net.mirror, mirror_categories=net.mirror_categories,
                               rest_axes=net.rest_axes, edge_tols=net.edge_tols)
        all_dets: dict[str, list[dict]] = {}
        queues: dict[bool, list[tuple]] = {True: [], False: []}   # labelled crops, unlabelled ones
        for sample, dets in detect_dataset(det, [folder], limit=limit, progress=progress):
            all_dets[sample.key] = dets
            acc.preds.setdefault(sample.key, [])
            for inst, cloud, has in detection_crops(sample, [d for d in dets if d["score"] >= min_score],
                                                    net.crop, rng):
                queues[has].append((sample, inst, cloud))
            _flush(acc, net, queues, refine, batch_size)
        _flush(acc, net, queues, refine, 1)
        settings = EvalSettings(only_predicted=bool(limit))
        if outdir is not None:
            save_predictions(outdir / f"detections_{Path(folder).name}.jsonl", all_dets)
        add_dataset_result(report, folder, acc, settings, outdir,
                           {"detection": evaluate_detections(all_dets, folder, settings)})
    if outdir is not None:
        atomic_write_text(outdir / "report.json", json.dumps(round_floats(report, 4), indent=1) + "\n")
    return report


# ------------------------------------------------------------------------------------ predict


def frame_sample(frame, desk: bool) -> Sample:
    """A :class:`~reart_data.rgbd.RGBDFrame` as an unlabelled sample (what the crops read): its
    ``K``, image size and, with ``desk``, the desk plane fitted to its depth (``samert.desk``)."""
    from samert.desk import NoDeskError, find_desk

    K = frame.intrinsics
    labels = {"key": frame.name, "K": K.K.tolist(), "image": {"width": K.width, "height": K.height},
              "instances": []}
    if desk:
        try:
            d = find_desk(frame)
        except NoDeskError as e:
            raise InputError(f"no desk plane found ({e}); the pose network's desk frame needs one",
                             frame.name) from None
        labels["desk_plane"] = {"normal": np.asarray(d.normal).tolist(), "offset": float(d.offset)}
    H, W = frame.depth.shape
    return Sample(frame.name, frame.color, frame.depth, np.zeros((H, W), np.uint16), np.zeros((H, W), np.uint16),
                  np.full((H, W, 3), np.nan, np.float32), labels)


def input_samples(path: str | Path, layout: str = "reart", intrinsics: str | None = None, pattern: str | None = None,
                  desk: bool = True) -> Iterator[Sample]:
    """The samples of a dataset folder or shard (labels as stored), or the frames of ``layout`` at
    ``path`` (a frame, or a capture folder: every frame of it) as unlabelled samples."""
    from reart_data.rgbd import list_frames, load_frame
    from reart_data.shards import iter_samples

    p = Path(path)
    if not p.exists():
        raise InputError("does not exist", p)
    if p.suffix == ".tar" or (p.is_dir() and (p / "manifest.json").is_file()):
        yield from iter_samples(p, skip_bad=True)
        return
    if p.is_dir() and not (layout == "reart" and (p / "frame.json").is_file()):
        frames = list_frames(p, layout, pattern)
        if not frames:
            raise InputError(f"no {layout} frames", p)
    else:
        frames = [p]
    for f in frames:
        yield frame_sample(load_frame(f, layout, intrinsics=intrinsics), desk)


def predict(path: str | Path, ckpt: str | Path, detector: str | Path, out: str | Path, layout: str = "reart",
            intrinsics: str | None = None, pattern: str | None = None, limit: int = 0, min_score: float = 0.3,
            refine: bool = True, seed: int = 0, rest: bool = True, edges: bool = True) -> dict[str, list[dict]]:
    """``reartnocs predict`` (module doc): writes the folder ``out`` (atomically) with
    ``predictions.jsonl`` and ``overlay_KEY.png`` per frame; returns the predictions by key."""
    from reart_data.evaluate import save_predictions
    from reart_data.image_io import save_color
    from reart_data.io import atomic_folder

    net = load_pose_net(ckpt, rest, edges)
    det: LoadedDetector = load_detector(detector)
    rng = np.random.default_rng(seed)
    preds: dict[str, list[dict]] = {}
    with atomic_folder(out) as tmp:
        for n, sample in enumerate(input_samples(path, layout, intrinsics, pattern, net.crop.frame != "camera")):
            if limit and n >= limit:
                break
            dets = [d for d in det.detect([sample_frame(sample)])[0] if d["score"] >= min_score]
            items = [(sample, inst, cloud) for inst, cloud, _ in
                     detection_crops(sample, dets, net.crop, rng, labelled=False)]
            posed = pose_unlabelled(net, items, refine) if items else []
            preds[sample.key] = [pi for pi, _ in posed]
            drawn = [(pi, cloud, p) for (pi, p), (_, _, cloud) in zip(posed, items, strict=True)]
            save_color(tmp / f"overlay_{sample.key}.png", draw_prediction(sample, drawn, dets))
            log.info("%s: %d detections, %d posed", sample.key, len(dets), len(posed))
        save_predictions(tmp / "predictions.jsonl", preds)
    return preds


def draw_prediction(sample: Sample, posed: Sequence[tuple[dict, dict, dict]], dets: Sequence[dict]) -> np.ndarray:
    """The frame's colour with every detection's box, category and score, and for each posed
    instance (``(instance prediction, cloud, per-point outputs)``) its crop points coloured by
    predicted part, each part's 3D box (``nocs_pose`` + ``nocs_extents``) and axes (x red, y green,
    z blue), and its joint axes (revolute magenta, prismatic yellow)."""
    from reart_data.camera import Intrinsics
    from reart_data.draw import _BOX_EDGES, _px, id_colors
    from reart_data.labels import box_corners_cam

    lab = sample.labels
    H, W = sample.depth.shape
    K = Intrinsics.from_K(np.asarray(lab["K"]), W, H)
    img = np.ascontiguousarray(sample.rgb.copy())
    colors = id_colors(64)
    for d in dets:
        x0, y0, x1, y1 = (int(round(v)) for v in d["box"])
        cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), (255, 255, 255), 1, cv2.LINE_AA)
        cv2.putText(img, f"{d['category']} {d['score']:.2f}", (x0 + 2, max(10, y0 - 3)), cv2.FONT_HERSHEY_SIMPLEX,
                    0.4, (255, 255, 255), 1, cv2.LINE_AA)
    for i, (pi, cloud, p) in enumerate(posed):
        for (u, v), k in zip(cloud["pixels"], p["seg"], strict=True):
            if k > 0:
                cv2.circle(img, (int(u), int(v)), 1, tuple(int(c) for c in colors[(8 * (i + 1) + int(k)) % 64]), -1)
        scale = max((q["nocs_pose"]["s"] for q in pi["parts"]), default=0.1)
        for q in pi["parts"]:
            c = tuple(int(x) for x in colors[(8 * (i + 1) + q["part_id"]) % 64])
            R, t, s = np.asarray(q["nocs_pose"]["R"]), np.asarray(q["nocs_pose"]["t"]), q["nocs_pose"]["s"]
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = s * R, t
            corners = box_corners_cam(T, np.asarray(q["nocs_extents"]))
            for a, b in _BOX_EDGES:
                pa, pb = _px(K, corners[a]), _px(K, corners[b])
                if pa and pb:
                    cv2.line(img, pa, pb, c, 1, cv2.LINE_AA)
            o = s * R @ np.full(3, 0.5) + t
            for k, col in enumerate(((255, 0, 0), (0, 255, 0), (0, 0, 255))):
                po, pe = _px(K, o), _px(K, o + R[:, k] * s * 0.25)
                if po and pe:
                    cv2.line(img, po, pe, col, 2, cv2.LINE_AA)
        centres = {q["part_id"]: s_R_t_centre(q["nocs_pose"]) for q in pi["parts"]}
        for j in pi["joints"]:
            if j["type"] == "fixed" or j.get("axis") is None:
                continue
            a = np.asarray(j["axis"], float)
            a = a / max(np.linalg.norm(a), 1e-12)
            o = np.asarray(j["origin"], float) if j.get("origin") is not None else centres.get(j["child"])
            if o is None:
                continue
            p0, p1 = _px(K, o - a * 0.3 * scale), _px(K, o + a * 0.3 * scale)
            if p0 and p1:
                col = (255, 255, 0) if j["type"] == "prismatic" else (255, 0, 255)
                cv2.arrowedLine(img, p0, p1, col, 2, cv2.LINE_AA, tipLength=0.15)
    return img


def s_R_t_centre(pose: dict) -> np.ndarray:
    """The NOCS centre ``s R (0.5, 0.5, 0.5) + t`` of a ``nocs_pose``, camera frame, metres."""
    return float(pose["s"]) * np.asarray(pose["R"], float) @ np.full(3, 0.5) + np.asarray(pose["t"], float)
