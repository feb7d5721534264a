"""The RGB-D instance detector of ReArtNOCS (the paper's RetinaNet on colour and depth), trained from
scratch on our shards on the CPU.

Why one module of ~650 lines: the detector's config, input channels, network, loss, training loop
and inference; the box operations are in :mod:`reartnocs.boxes` and the image-to-pose glue in
:mod:`reartnocs.detector_pipeline`. Next clean-up: share the training loop and checkpointing with
:mod:`reartnocs.train` (``duplicates`` lists the repeated runs) and the module shrinks below 500.

Input (:func:`prepare_image`): the frame resized (one scale factor for both axes) to
``model.image_width`` pixels wide, as channels ``model.inputs`` of:

- ``rgb`` (3): colour ``(rgb / 255 - 0.45) / 0.25``;
- ``depth`` (2): depth along the camera z axis in metres divided by ``model.depth_scale_m``
  (0 where there is no reading), and the validity mask (1 where there is a reading);
- ``normals`` (3): unit surface normals of the back-projected depth (camera frame, OpenCV: x right,
  y down, z forward; turned towards the camera), from central differences of the points of the
  resized depth and the scaled intrinsics; 0 where a neighbour has no reading.

The network (:class:`Detector`): a small from-scratch backbone (a stride-2 stem and four stride-2
stages of two 3x3 conv + GroupNorm + ReLU, channels ``model.width`` x (1, 2, 4, 8, 16), strides
2-32), a feature pyramid (FPN: 1x1 laterals on the stride 8/16/32 maps, nearest top-down
upsampling, 3x3 smoothing, ``model.fpn_channels``), and RetinaNet's two heads shared over the levels
(``model.head_convs`` 3x3 conv + GroupNorm + ReLU, then per anchor C sigmoid class logits, the
categories, and 4 box deltas, :func:`reartnocs.boxes.encode`). Anchors per level (stride ``s``):
``model.anchor_sizes[level] x model.anchor_scales`` pixels of the resized input x the aspect ratios
``model.anchor_ratios`` (height / width).

Training (:func:`detector_loss`): an anchor is positive for the ground truth it overlaps most when
that IoU is >= 0.5 (and every ground truth's best anchors are positive), negative below 0.4,
ignored between; sigmoid focal loss (alpha 0.25, gamma 2) over the non-ignored anchors and L1 on
the box deltas of the positives, both divided by the number of positives. Ground truth: the
labels' ``bbox_visible`` and ``category`` of every instance with at least ``data.min_visible_px``
visible pixels. Budgets are in steps (``train.steps`` batches of ``train.batch_size`` images); the
image order is a seeded permutation per pass over the data, so a run resumes from ``OUT/last.pt``
at the same image and reproduces the same batches.

Output (:func:`detect`): per image, up to ``test.max_detections`` boxes after per-category NMS
(``test.nms_iou``), each ``{"category", "score", "box"}`` with ``box`` ``[x0, y0, x1, y1]`` in
pixels of the original image (max exclusive), the ``reart-data/predictions/1`` instance fields.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F
import yaml
from torch import nn

from reart_data.errors import InputError
from reart_data.io import atomic_write_text, load_yaml

from .boxes import batched_nms, box_iou, clip_boxes, decode, encode, make_anchors
from .data import dataset_shards
from .loop import TrainingRun, start_run

log = logging.getLogger(__name__)

DET_FORMAT = "reartnocs/detector/1"
INPUTS = {"rgb": 3, "depth": 2, "normals": 3}
STRIDES = (8, 16, 32)   # the pyramid levels P3-P5


@dataclass
class DetData:
    train: list[str] = field(default_factory=list)
    val: list[str] = field(default_factory=list)
    categories: list[str] = field(default_factory=list)   # empty: those of the training labels, sorted
    min_visible_px: int = 1          # ground truths with fewer visible pixels are not trained on


@dataclass
class DetModel:
    inputs: list[str] = field(default_factory=lambda: ["rgb", "depth", "normals"])
    image_width: int = 320           # frames are resized to this width (height by the same factor)
    depth_scale_m: float = 2.0       # the depth channel is metres / this
    width: int = 8                   # backbone channels: width x (1, 2, 4, 8, 16)
    fpn_channels: int = 64
    head_convs: int = 2
    anchor_sizes: list[float] = field(default_factory=lambda: [20.0, 40.0, 80.0])  # per level, pixels
    anchor_scales: list[float] = field(default_factory=lambda: [1.0, 1.26, 1.59])
    anchor_ratios: list[float] = field(default_factory=lambda: [0.5, 1.0, 2.0])


@dataclass
class DetTrain:
    steps: int = 2000                # the budget: batches
    batch_size: int = 8
    lr: float = 1e-3                 # AdamW
    weight_decay: float = 1e-4
    lr_drop_steps: list[int] = field(default_factory=list)   # multiply the learning rate by 0.1 at each
    seed: int = 0
    workers: int = 1
    flip: bool = True                # random horizontal flips
    cache: bool = False              # keep the prepared images in memory (small datasets only)
    focal_alpha: float = 0.25
    focal_gamma: float = 2.0
    box_weight: float = 1.0
    checkpoint_every: int = 200      # steps
    log_every: int = 50              # steps: a history row (mean losses)
    max_minutes: float = 0.0         # a safety stop (with a checkpoint); 0 = none
    threads: int = 1
    device: str = "cpu"


@dataclass
class DetTest:
    score_threshold: float = 0.05
    nms_iou: float = 0.5
    max_detections: int = 50
    topk: int = 1000                 # best anchors per level before NMS


@dataclass
class DetConfig:
    data: DetData = field(default_factory=DetData)
    model: DetModel = field(default_factory=DetModel)
    train: DetTrain = field(default_factory=DetTrain)
    test: DetTest = field(default_factory=DetTest)
    out: str = "runs/detector"

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def load_detector_config(path: str | Path) -> DetConfig:
    """The detector config from a YAML file (module doc; unknown keys and wrong types refused)."""
    from .train import _build

    path = Path(path)
    cfg = _build(DetConfig, load_yaml(path) or {}, "", path)
    check_detector_config(cfg, path)
    return cfg


def check_detector_config(cfg: DetConfig, where: Path | str | None = None) -> None:
    m = cfg.model
    if not cfg.data.train:
        raise InputError("'data.train' lists no dataset", where)
    bad = [i for i in m.inputs if i not in INPUTS]
    if bad or not m.inputs or len(set(m.inputs)) != len(m.inputs):
        raise InputError(f"'model.inputs' must be distinct names of {', '.join(INPUTS)}", where)
    if len(m.anchor_sizes) != len(STRIDES):
        raise InputError(f"'model.anchor_sizes' needs {len(STRIDES)} sizes (levels of stride "
                         f"{', '.join(map(str, STRIDES))})", where)
    if m.image_width < 64 or m.width < 1 or m.depth_scale_m <= 0:
        raise InputError("'model.image_width' must be >= 64, 'model.width' >= 1, 'model.depth_scale_m' > 0",
                         where)
    if cfg.train.steps < 0 or cfg.train.batch_size < 1:
        raise InputError("'train.steps' must be >= 0 and 'train.batch_size' >= 1", where)


# ------------------------------------------------------------------------------------ inputs


def input_channels(inputs: Sequence[str]) -> int:
    return sum(INPUTS[i] for i in inputs)


def resize_scale(width: int, image_width: int) -> float:
    return image_width / float(width)


def normals_from_depth(depth: np.ndarray, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """(H, W, 3) unit normals (camera frame, towards the camera) of a depth map in metres (NaN = no
    reading) from central differences of the back-projected points; 0 where the pixel or a
    neighbour has no reading."""
    H, W = depth.shape
    u, v = np.meshgrid(np.arange(W, dtype=np.float32), np.arange(H, dtype=np.float32))
    z = depth.astype(np.float32)
    P = np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], axis=-1)
    du = np.full_like(P, np.nan)
    dv = np.full_like(P, np.nan)
    du[:, 1:-1] = P[:, 2:] - P[:, :-2]
    dv[1:-1] = P[2:] - P[:-2]
    n = np.cross(du, dv)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = n / norm
    n = np.where(np.sum(n * P, axis=-1, keepdims=True) > 0, -n, n)
    n[~np.isfinite(z)] = np.nan
    return np.nan_to_num(n, nan=0.0).astype(np.float32)


def prepare_image(rgb: np.ndarray, depth: np.ndarray, K: np.ndarray, m: DetModel) -> tuple[np.ndarray, float]:
    """The network input ``(C, h, w)`` float32 (module doc) of a frame (``rgb`` (H, W, 3) uint8,
    ``depth`` (H, W) metres with NaN = none, ``K`` 3x3 pixels) and the scale factor ``w / W``."""
    H, W = depth.shape
    s = resize_scale(W, m.image_width)
    w, h = m.image_width, max(1, int(round(H * s)))
    chans = []
    z = cv2.resize(depth.astype(np.float32), (w, h), interpolation=cv2.INTER_NEAREST)
    ok = np.isfinite(z) & (z > 0)
    for name in m.inputs:
        if name == "rgb":
            c = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32)
            chans.append(((c / 255.0 - 0.45) / 0.25).transpose(2, 0, 1))
        elif name == "depth":
            chans.append(np.stack([np.where(ok, z, 0.0) / m.depth_scale_m, ok.astype(np.float32)]))
        else:
            K = np.asarray(K, float)
            n = normals_from_depth(np.where(ok, z, np.nan), K[0, 0] * s, K[1, 1] * s,
                                   (K[0, 2] + 0.5) * s - 0.5, (K[1, 2] + 0.5) * s - 0.5)
            chans.append(n.transpose(2, 0, 1))
    return np.concatenate(chans).astype(np.float32), s


def flip_input(x: np.ndarray, inputs: Sequence[str]) -> np.ndarray:
    """A prepared input mirrored left-right (the normals' x component changes sign)."""
    x = x[:, :, ::-1].copy()
    c = 0
    for name in inputs:
        if name == "normals":
            x[c] = -x[c]
        c += INPUTS[name]
    return x


def pad_batch(images: Sequence[np.ndarray], multiple: int = STRIDES[-1]) -> torch.Tensor:
    """(B, C, H, W): the images padded with zeros at the bottom and right to a common size, a
    multiple of ``multiple``."""
    H = max(x.shape[1] for x in images)
    W = max(x.shape[2] for x in images)
    H, W = -(-H // multiple) * multiple, -(-W // multiple) * multiple
    out = torch.zeros(len(images), images[0].shape[0], H, W)
    for i, x in enumerate(images):
        out[i, :, :x.shape[1], :x.shape[2]] = torch.from_numpy(x)
    return out


# ----------------------------------------------------------------------------------- network


def _conv(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False),
                         nn.GroupNorm(max(1, cout // 8), cout), nn.ReLU(inplace=True))


class Detector(nn.Module):
    """RetinaNet (module doc): backbone -> FPN P3-P5 -> class and box heads shared over levels."""

    def __init__(self, m: DetModel, num_classes: int):
        super().__init__()
        self.cfg, self.num_classes = m, num_classes
        w = m.width
        ch = [w, 2 * w, 4 * w, 8 * w, 16 * w]
        cin = input_channels(m.inputs)
        self.stem = _conv(cin, ch[0], 2)
        self.stages = nn.ModuleList(nn.Sequential(_conv(a, b, 2), _conv(b, b)) for a, b in zip(ch[:-1], ch[1:],
                                                                                           strict=True))
        f = m.fpn_channels
        self.lateral = nn.ModuleList(nn.Conv2d(c, f, 1) for c in ch[2:])
        self.smooth = nn.ModuleList(nn.Conv2d(f, f, 3, 1, 1) for _ in ch[2:])
        self.num_anchors = len(m.anchor_scales) * len(m.anchor_ratios)
        A = self.num_anchors
        self.cls_tower = nn.Sequential(*[_conv(f, f) for _ in range(m.head_convs)])
        self.box_tower = nn.Sequential(*[_conv(f, f) for _ in range(m.head_convs)])
        self.cls_out = nn.Conv2d(f, A * num_classes, 3, 1, 1)
        self.box_out = nn.Conv2d(f, A * 4, 3, 1, 1)
        nn.init.normal_(self.cls_out.weight, std=0.01)
        nn.init.constant_(self.cls_out.bias, -math.log((1 - 0.01) / 0.01))   # prior 0.01
        nn.init.normal_(self.box_out.weight, std=0.01)
        nn.init.zeros_(self.box_out.bias)

    def features(self, x: torch.Tensor) -> list[torch.Tensor]:
        c = [self.stem(x)]
        for stage in self.stages:
            c.append(stage(c[-1]))
        lat = [layer(ci) for layer, ci in zip(self.lateral, c[2:], strict=True)]   # strides 8, 16, 32
        out = [lat[-1]]
        for li in reversed(lat[:-1]):
            out.insert(0, li + F.interpolate(out[0], size=li.shape[-2:], mode="nearest"))
        return [s(p) for s, p in zip(self.smooth, out, strict=True)]

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, list[tuple[int, int]]]:
        """``(cls (B, N, C) logits, box (B, N, 4) deltas, level sizes)``, N anchors in the order of
        :meth:`anchors`."""
        cls, box, sizes = [], [], []
        B, A, C = x.shape[0], self.num_anchors, self.num_classes
        for p in self.features(x):
            h, w = p.shape[-2:]
            sizes.append((h, w))
            cls.append(self.cls_out(self.cls_tower(p)).view(B, A, C, h, w).permute(0, 3, 4, 1, 2).reshape(B, -1, C))
            box.append(self.box_out(self.box_tower(p)).view(B, A, 4, h, w).permute(0, 3, 4, 1, 2).reshape(B, -1, 4))
        return torch.cat(cls, 1), torch.cat(box, 1), sizes

    def anchors(self, sizes: Sequence[tuple[int, int]]) -> list[torch.Tensor]:
        """Per level, the (h w A, 4) anchors in pixels of the (padded) input."""
        m = self.cfg
        return [make_anchors(h, w, s, [a * k for k in m.anchor_scales], m.anchor_ratios)
                for (h, w), s, a in zip(sizes, STRIDES, m.anchor_sizes, strict=True)]


# -------------------------------------------------------------------------------------- loss


def match_anchors(anchors: torch.Tensor, gt: torch.Tensor, pos: float = 0.5, neg: float = 0.4) -> torch.Tensor:
    """(N,) per anchor: the index of its ground truth (>= 0, positive), -1 negative, -2 ignored
    (module doc: every ground truth's best anchors are positive too)."""
    if len(gt) == 0:
        return torch.full((len(anchors),), -1, dtype=torch.long)
    iou = box_iou(anchors, gt)                                # (N, G)
    best, idx = iou.max(1)
    match = torch.where(best >= pos, idx, torch.where(best < neg, -1, -2))
    best_per_gt = iou.max(0).values
    a, g = torch.nonzero((iou == best_per_gt[None]) & (best_per_gt[None] > 0), as_tuple=True)
    match[a] = g
    return match


def sigmoid_focal_loss(logits: torch.Tensor, targets: torch.Tensor, alpha: float, gamma: float) -> torch.Tensor:
    """Elementwise focal loss (RetinaNet) of sigmoid ``logits`` against 0/1 ``targets``."""
    p = torch.sigmoid(logits)
    ce = F.binary_cross_entropy_with_logits(logits, targets, reduction="none")
    pt = p * targets + (1 - p) * (1 - targets)
    loss = ce * (1 - pt) ** gamma
    if alpha >= 0:
        loss = loss * (alpha * targets + (1 - alpha) * (1 - targets))
    return loss


def detector_loss(cls: torch.Tensor, box: torch.Tensor, anchors: torch.Tensor, targets: Sequence[dict],
                  t: DetTrain) -> tuple[torch.Tensor, dict[str, float]]:
    """The focal + L1 loss of a batch (module doc); ``targets`` per image ``{"boxes" (G, 4) input
    pixels, "labels" (G,)}``. Returns the total and its terms."""
    cls_sum = cls.new_zeros(())
    box_sum = cls.new_zeros(())
    n_pos = 0
    for b, tg in enumerate(targets):
        match = match_anchors(anchors, tg["boxes"])
        pos = match >= 0
        valid = match > -2
        onehot = torch.zeros_like(cls[b])
        if pos.any():
            onehot[pos, tg["labels"][match[pos]]] = 1.0
            reg = encode(anchors[pos], tg["boxes"][match[pos]])
            box_sum = box_sum + F.l1_loss(box[b][pos], reg, reduction="sum")
        cls_sum = cls_sum + sigmoid_focal_loss(cls[b][valid], onehot[valid], t.focal_alpha, t.focal_gamma).sum()
        n_pos += int(pos.sum())
    n = max(1, n_pos)
    cls_loss, box_loss = cls_sum / n, box_sum / n
    total = cls_loss + t.box_weight * box_loss
    return total, {"cls": float(cls_loss.detach()), "box": float(box_loss.detach()), "positives": n_pos / len(targets)}


# -------------------------------------------------------------------------------- inference


@torch.no_grad()
def postprocess(model: Detector, cls: torch.Tensor, box: torch.Tensor, sizes: Sequence[tuple[int, int]],
                image_sizes: Sequence[tuple[int, int]], test: DetTest) -> list[dict[str, torch.Tensor]]:
    """Per image ``{"boxes" (D, 4) input pixels, "scores" (D,), "labels" (D,)}`` (module doc);
    ``image_sizes`` the unpadded ``(h, w)`` of each input."""
    anchors = model.anchors(sizes)
    counts = [len(a) for a in anchors]
    C = model.num_classes
    out = []
    for b, (h, w) in enumerate(image_sizes):
        boxes, scores, labels = [], [], []
        for a, c, d in zip(anchors, cls[b].split(counts), box[b].split(counts), strict=True):
            s = torch.sigmoid(c).flatten()
            keep = torch.nonzero(s > test.score_threshold).flatten()
            if len(keep) > test.topk:
                keep = keep[s[keep].topk(test.topk).indices]
            ai, lab = keep // C, keep % C
            boxes.append(decode(a[ai], d[ai]))
            scores.append(s[keep])
            labels.append(lab)
        bx = clip_boxes(torch.cat(boxes), w, h)
        sc, lb = torch.cat(scores), torch.cat(labels)
        ok = (bx[:, 2] > bx[:, 0]) & (bx[:, 3] > bx[:, 1])
        bx, sc, lb = bx[ok], sc[ok], lb[ok]
        keep = batched_nms(bx, sc, lb, test.nms_iou)[:test.max_detections]
        out.append({"boxes": bx[keep], "scores": sc[keep], "labels": lb[keep]})
    return out


@dataclass
class LoadedDetector:
    """A detector ready for inference: the network, its config and categories."""

    model: Detector
    cfg: DetConfig
    categories: list[str]

    @torch.no_grad()
    def detect(self, frames: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
               test: DetTest | None = None) -> list[list[dict]]:
        """Detections per frame ``(rgb, depth, K)`` (module doc), boxes in original pixels."""
        test = test or self.cfg.test
        xs, scales = zip(*(prepare_image(rgb, d, K, self.cfg.model) for rgb, d, K in frames), strict=True)
        cls, box, sizes = self.model(pad_batch(xs))
        res = postprocess(self.model, cls, box, sizes, [x.shape[1:] for x in xs], test)
        out = []
        for r, s, (_, d, _) in zip(res, scales, frames, strict=True):
            H, W = d.shape
            b = (r["boxes"] / s).numpy()
            b[:, [0, 2]] = b[:, [0, 2]].clip(0, W)
            b[:, [1, 3]] = b[:, [1, 3]].clip(0, H)
            out.append([{"category": self.categories[int(lab)], "score": float(sc), "box": bb.tolist()}
                        for bb, sc, lab in zip(b, r["scores"].numpy(), r["labels"].numpy(), strict=True)])
        return out


def load_detector(path: str | Path) -> LoadedDetector:
    path = Path(path)
    if not path.is_file():
        raise InputError("detector checkpoint does not exist", path)
    state = torch.load(path, map_location="cpu", weights_only=False)
    if not isinstance(state, dict) or state.get("format") != DET_FORMAT:
        raise InputError(f"not a {DET_FORMAT} checkpoint", path)
    from .train import _build

    cfg = _build(DetConfig, state["config"], "", path)
    model = Detector(cfg.model, len(state["categories"]))
    model.load_state_dict(state["model"])
    model.eval()
    return LoadedDetector(model, cfg, list(state["categories"]))


def sample_frame(sample) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rgb, depth, K)`` of a shard :class:`~reart_data.labels.Sample`."""
    return sample.rgb, sample.depth, np.asarray(sample.labels["K"], float)


def detect_dataset(det: LoadedDetector, folders: Sequence[str | Path], batch_size: int = 4, limit: int = 0,
                   progress: bool = False) -> Iterator[tuple[object, list[dict]]]:
    """``(sample, detections)`` for every sample of the datasets (at most ``limit`` a dataset)."""
    from tqdm import tqdm

    from reart_data.shards import iter_samples

    for folder in folders:
        batch = []
        it = tqdm(iter_samples(folder, skip_bad=True), desc=f"detect {Path(folder).name}", unit="img",
                  disable=not progress)
        for n, sample in enumerate(it):
            if limit and n >= limit:
                break
            batch.append(sample)
            if len(batch) == batch_size:
                yield from zip(batch, det.detect([sample_frame(s) for s in batch]), strict=True)
                batch = []
        if batch:
            yield from zip(batch, det.detect([sample_frame(s) for s in batch]), strict=True)


# -------------------------------------------------------------------------------- training


def dataset_categories(folders: Sequence[str | Path]) -> list[str]:
    """The sorted categories of every labelled instance of the datasets (labels only: fast)."""
    from reart_data.shards import iter_labels

    cats: set[str] = set()
    for f in folders:
        for _, doc in iter_labels(f):
            cats |= {i["category"] for i in doc.get("instances", [])}
    return sorted(cats)


class DetectionImages(torch.utils.data.Dataset):
    """Prepared training images of shards: ``ds[(index, position)]`` is ``(input (C, h, w), boxes
    (G, 4) input pixels, labels (G,))``, flipped when ``flip`` and the seeded coin of
    ``position`` (the place in the run's image stream) says so."""

    def __init__(self, folders: Sequence[str | Path], cfg: DetConfig, categories: Sequence[str],
                 train: bool = True):
        from reart_data.datasets import ShardImages

        self.images = ShardImages(dataset_shards(folders))
        self.cfg, self.train = cfg, train
        self.cat = {c: i for i, c in enumerate(categories)}
        self.cache: dict[int, tuple] = {}

    def __len__(self) -> int:
        return len(self.images)

    def prepared(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if i in self.cache:
            return self.cache[i]
        s = self.images.read(i)
        x, scale = prepare_image(*sample_frame(s), self.cfg.model)
        boxes, labels = [], []
        for inst in s.instances:
            if not inst.get("bbox_visible") or inst.get("pixels_visible", 0) < self.cfg.data.min_visible_px:
                continue
            if inst["category"] not in self.cat:
                continue
            boxes.append(np.asarray(inst["bbox_visible"], np.float32) * scale)
            labels.append(self.cat[inst["category"]])
        item = (x, np.asarray(boxes, np.float32).reshape(-1, 4), np.asarray(labels, np.int64))
        if self.cfg.train.cache:
            self.cache[i] = item
        return item

    def __getitem__(self, key: tuple[int, int]):
        i, position = key
        x, boxes, labels = self.prepared(int(i))
        if self.train and self.cfg.train.flip and np.random.default_rng([self.cfg.train.seed, position]).random() < 0.5:
            w = x.shape[2]
            x = flip_input(x, self.cfg.model.inputs)
            boxes = np.stack([w - boxes[:, 2], boxes[:, 1], w - boxes[:, 0], boxes[:, 3]], 1) if len(boxes) \
                else boxes
        return x, boxes, labels


class StreamSampler(torch.utils.data.Sampler):
    """``(index, position)`` from ``start`` on: passes over ``n`` images, each a permutation seeded
    by ``(seed, pass)``; position ``p`` is image ``perm_{p // n}[p % n]``."""

    def __init__(self, n: int, seed: int, start: int, stop: int):
        self.n, self.seed, self.start, self.stop = n, seed, start, stop

    def __iter__(self):
        p = self.start
        while p < self.stop:
            perm = np.random.default_rng([self.seed, p // self.n]).permutation(self.n)
            for q in range(p % self.n, self.n):
                if p >= self.stop:
                    return
                yield int(perm[q]), p
                p += 1

    def __len__(self) -> int:
        return max(0, self.stop - self.start)


def _collate(batch):
    xs, boxes, labels = zip(*batch, strict=True)
    return list(xs), [torch.from_numpy(b) for b in boxes], [torch.from_numpy(lab) for lab in labels]


def train_detector(cfg: DetConfig, resume: bool = True, progress: bool = True) -> dict:
    """Train for ``train.steps`` steps (resuming from ``out/last.pt``); returns the final state
    without the weights. Writes ``last.pt`` atomically every ``checkpoint_every`` steps and at the
    end, ``history.jsonl`` (a row per ``log_every`` steps), ``config.yaml``; with ``data.val``,
    the AP at IoU 0.5 on it at the end (``val`` of the state, ``val.json``)."""
    from tqdm import tqdm

    for f in [*cfg.data.train, *cfg.data.val]:
        if not Path(f).exists():
            raise InputError("dataset does not exist", f)
    t = cfg.train
    out = start_run(cfg.out, t.threads, t.seed)
    categories = list(cfg.data.categories) or dataset_categories(cfg.data.train)
    if not categories:
        raise InputError("the training data has no labelled instances", cfg.data.train[0])
    model = Detector(cfg.model, len(categories)).to(t.device)
    opt = torch.optim.AdamW(model.parameters(), lr=t.lr, weight_decay=t.weight_decay)
    state = {"format": DET_FORMAT, "config": cfg.to_dict(), "categories": categories, "step": 0,
             "history": [], "seconds": 0.0}
    run = TrainingRun(out, model, opt, state)
    if resume and run.resume(lambda p: torch.load(p, map_location="cpu", weights_only=False),
                             lambda old: old.get("format") == DET_FORMAT and old["categories"] == categories and
                             old["config"]["model"] == state["config"]["model"],
                             "detector", ("step", "history", "seconds")) is not None:
        log.info("resumed from %s at step %d", run.last, state["step"])
    atomic_write_text(out / "config.yaml", yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    ds = DetectionImages(cfg.data.train, cfg, categories)
    workers = 0 if t.cache else t.workers
    B = t.batch_size
    loader = torch.utils.data.DataLoader(ds, batch_size=B, sampler=StreamSampler(len(ds), t.seed, state["step"] * B,
                                                                                t.steps * B),
                                         num_workers=workers, collate_fn=_collate, drop_last=True)
    log.info("training the detector on %d images, %d categories (%s), steps %d -> %d", len(ds), len(categories),
             ", ".join(categories), state["step"], t.steps)

    model.train()
    bar = tqdm(loader, desc="detector", unit="step", disable=not progress, initial=state["step"], total=t.steps)
    for xs, boxes, labels in bar:
        step = state["step"]
        lr = t.lr * 0.1 ** sum(step >= s for s in t.lr_drop_steps)
        run.set_lr(lr)
        x = pad_batch(xs).to(t.device)
        cls, box, sizes = model(x)
        anchors = torch.cat(model.anchors(sizes)).to(t.device)
        targets = [{"boxes": b.to(t.device), "labels": lab.to(t.device)} for b, lab in zip(boxes, labels, strict=True)]
        terms = run.step(*detector_loss(cls, box, anchors, targets, t))
        state["step"] = step + 1
        bar.set_postfix(loss=f"{terms['total']:.3f}", cls=f"{terms['cls']:.3f}", box=f"{terms['box']:.3f}")
        if t.log_every and state["step"] % t.log_every == 0:
            _, means = run.take_means()
            row = {"step": state["step"], "lr": lr, "seconds": round(state["seconds"], 1), "train": means}
            state["history"].append(row)
            with open(out / "history.jsonl", "a") as f:
                f.write(json.dumps(row) + "\n")
        if t.checkpoint_every and state["step"] % t.checkpoint_every == 0:
            run.checkpoint()
        if run.out_of_time(t.max_minutes):
            log.warning("train.max_minutes reached at step %d of %d: stopped with a checkpoint (run again "
                        "to go on)", state["step"], t.steps)
            break
    bar.close()
    run.checkpoint()
    if cfg.data.val and state["step"] >= t.steps:
        det = LoadedDetector(model.eval(), cfg, categories)
        state["val"] = {str(f): detection_report(det, [f])[str(f)] for f in cfg.data.val}
        atomic_write_text(out / "val.json", json.dumps(state["val"], indent=1) + "\n")
        run.checkpoint()
    return run.summary()


def detection_report(det: LoadedDetector, folders: Sequence[str | Path], limit: int = 0, out: str | Path | None = None,
                     progress: bool = False) -> dict:
    """Per dataset folder the AP at IoU 0.5 per category (``reart_data.evaluate.evaluate_detections``);
    with ``out``, ``detections_NAME.jsonl`` (the predictions format, no parts) per dataset."""
    from reart_data.evaluate import EvalSettings, evaluate_detections, save_predictions

    report = {}
    for folder in folders:
        preds = {s.key: d for s, d in detect_dataset(det, [folder], limit=limit, progress=progress)}
        if out is not None:
            save_predictions(Path(out) / f"detections_{Path(folder).name}.jsonl", preds)
        report[str(folder)] = evaluate_detections(preds, folder, EvalSettings(only_predicted=bool(limit)))
    return report
