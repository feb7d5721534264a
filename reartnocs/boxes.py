"""2D box operations of the detector in plain torch (torchvision's compiled ops do not load with
the project's CPU torch, and torchvision is not a dependency).

Boxes are ``(N, 4)`` float tensors ``[x0, y0, x1, y1]`` in pixels of the image they refer to,
max exclusive (as the labels' ``bbox_visible``): width ``x1 - x0``, area ``(x1 - x0) (y1 - y0)``.

- :func:`box_iou`: pairwise IoU;
- :func:`nms` (greedy, by score) and :func:`batched_nms` (per class);
- :func:`encode` / :func:`decode`: the R-CNN box coding of a box relative to an anchor,
  ``(dx, dy, dw, dh) = ((gx - ax) / aw, (gy - ay) / ah, log(gw / aw), log(gh / ah))`` with centres
  ``g``, ``a`` and sizes ``w``, ``h``, divided by ``weights`` (RetinaNet: 1, 1, 1, 1);
- :func:`make_anchors`: the anchors of one feature map (``stride`` pixels a cell, centres at
  ``(i + 0.5) stride``; one anchor per size x aspect ratio, ratio = height / width).

Tests: ``tests/test_detector.py`` (against a numpy reference and hand-computed cases).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

# dw, dh are clamped before exp so that a wild regression cannot overflow (torchvision's value)
BBOX_CLIP = math.log(1000.0 / 16)


def box_area(b: torch.Tensor) -> torch.Tensor:
    return (b[:, 2] - b[:, 0]).clamp(min=0) * (b[:, 3] - b[:, 1]).clamp(min=0)


def box_iou(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(N, M) IoU of boxes ``a`` (N, 4) and ``b`` (M, 4); 0 where both are empty."""
    lt = torch.maximum(a[:, None, :2], b[None, :, :2])
    rb = torch.minimum(a[:, None, 2:], b[None, :, 2:])
    wh = (rb - lt).clamp(min=0)
    inter = wh[..., 0] * wh[..., 1]
    union = box_area(a)[:, None] + box_area(b)[None, :] - inter
    return torch.where(union > 0, inter / union.clamp(min=1e-12), torch.zeros_like(inter))


def nms(boxes: torch.Tensor, scores: torch.Tensor, iou_threshold: float) -> torch.Tensor:
    """Greedy non-maximum suppression: indices of the kept boxes, highest score first. A box is
    dropped when its IoU with a kept, higher-scoring box is above ``iou_threshold``; ties in score
    keep the lower index first (a stable sort)."""
    if boxes.numel() == 0:
        return torch.zeros(0, dtype=torch.long)
    order = torch.sort(scores, descending=True, stable=True).indices
    iou = box_iou(boxes[order], boxes[order])
    keep = torch.ones(len(order), dtype=torch.bool)
    for i in range(len(order)):
        if keep[i]:
            keep[i + 1:] &= iou[i, i + 1:] <= iou_threshold
    return order[keep]


def batched_nms(boxes: torch.Tensor, scores: torch.Tensor, labels: torch.Tensor,
                iou_threshold: float) -> torch.Tensor:
    """:func:`nms` within each label separately; indices of the kept boxes, highest score first."""
    if boxes.numel() == 0:
        return torch.zeros(0, dtype=torch.long)
    keep = [idx[nms(boxes[idx], scores[idx], iou_threshold)] for idx in
            (torch.nonzero(labels == c).flatten() for c in torch.unique(labels))]
    keep = torch.cat(keep)
    return keep[torch.sort(scores[keep], descending=True, stable=True).indices]


def _centre_size(b: torch.Tensor) -> tuple[torch.Tensor, ...]:
    w, h = b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]
    return b[:, 0] + 0.5 * w, b[:, 1] + 0.5 * h, w, h


def encode(anchors: torch.Tensor, boxes: torch.Tensor,
           weights: Sequence[float] = (1.0, 1.0, 1.0, 1.0)) -> torch.Tensor:
    """(N, 4) regression targets ``(dx, dy, dw, dh)`` of ``boxes`` relative to ``anchors`` (N, 4)."""
    ax, ay, aw, ah = _centre_size(anchors)
    gx, gy, gw, gh = _centre_size(boxes)
    wx, wy, ww, wh = weights
    return torch.stack([wx * (gx - ax) / aw, wy * (gy - ay) / ah, ww * torch.log(gw / aw),
                        wh * torch.log(gh / ah)], dim=1)


def decode(anchors: torch.Tensor, deltas: torch.Tensor,
           weights: Sequence[float] = (1.0, 1.0, 1.0, 1.0)) -> torch.Tensor:
    """The inverse of :func:`encode`: (N, 4) boxes from ``deltas`` (N, 4) on ``anchors`` (N, 4)
    (``dw``, ``dh`` clamped at :data:`BBOX_CLIP`)."""
    ax, ay, aw, ah = _centre_size(anchors)
    wx, wy, ww, wh = weights
    dx, dy = deltas[:, 0] / wx, deltas[:, 1] / wy
    dw = (deltas[:, 2] / ww).clamp(max=BBOX_CLIP)
    dh = (deltas[:, 3] / wh).clamp(max=BBOX_CLIP)
    cx, cy = ax + dx * aw, ay + dy * ah
    w, h = aw * torch.exp(dw), ah * torch.exp(dh)
    return torch.stack([cx - 0.5 * w, cy - 0.5 * h, cx + 0.5 * w, cy + 0.5 * h], dim=1)


def make_anchors(height: int, width: int, stride: int, sizes: Sequence[float],
                 ratios: Sequence[float]) -> torch.Tensor:
    """(height * width * A, 4) anchors of a ``height`` x ``width`` feature map, A = len(sizes) x
    len(ratios), cell-major (cell (row, col), then size, then ratio); an anchor of size ``s`` and
    ratio ``r`` (height / width) has area ``s^2``: width ``s / sqrt(r)``, height ``s sqrt(r)``."""
    ws = torch.tensor([s / math.sqrt(r) for s in sizes for r in ratios], dtype=torch.float32)
    hs = torch.tensor([s * math.sqrt(r) for s in sizes for r in ratios], dtype=torch.float32)
    base = torch.stack([-ws / 2, -hs / 2, ws / 2, hs / 2], dim=1)             # (A, 4)
    cy, cx = torch.meshgrid((torch.arange(height, dtype=torch.float32) + 0.5) * stride,
                            (torch.arange(width, dtype=torch.float32) + 0.5) * stride, indexing="ij")
    shifts = torch.stack([cx, cy, cx, cy], dim=-1).reshape(-1, 1, 4)          # (HW, 1, 4)
    return (shifts + base[None]).reshape(-1, 4)


def clip_boxes(boxes: torch.Tensor, width: float, height: float) -> torch.Tensor:
    """Boxes clipped to the image ``[0, width] x [0, height]``."""
    return torch.stack([boxes[:, 0].clamp(0, width), boxes[:, 1].clamp(0, height),
                        boxes[:, 2].clamp(0, width), boxes[:, 3].clamp(0, height)], dim=1)
