"""The ReArtNOCS multi-task loss (paper, "Multi-task Loss Function").

``L = w1 L_seg + w2 L_nocs + w3 L_loc + w4 L_ax + w5 L_type`` with the paper's weights
``(1, 10, 1, 0.5, 1)`` (:data:`PAPER_WEIGHTS`):

- ``L_seg``: cross-entropy of the part class over all points;
- ``L_nocs``, ``L_loc``, ``L_ax``: the L2 distance ``||pred - gt||_2`` (not squared) between the
  prediction in the ground-truth class's channels and the label, on foreground points only
  (``seg* > 0``), in NPCS units;
- ``L_type``: ``1 - IoU`` of the joint type on foreground points, the IoU of the predicted class
  probabilities ``p`` and the one-hot label ``y`` being ``sum(p y) / sum(p + y - p y)`` per point
  (a soft IoU; ``p_c / (2 - p_c)`` for the true class ``c``).

The paper writes sums over points; here each term is the mean over the points it covers and over
the batch (so the weights keep their balance whatever ``M`` is).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from .model import per_class, split_joint

PAPER_WEIGHTS = (1.0, 10.0, 1.0, 0.5, 1.0)
TERMS = ("seg", "nocs", "loc", "axis", "type")


def soft_iou(prob: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-point soft IoU of (B, C, M) probabilities with (B, M) class labels: (B, M)."""
    y = F.one_hot(target, prob.shape[1]).permute(0, 2, 1).to(prob.dtype)
    inter = (prob * y).sum(1)
    union = (prob + y - prob * y).sum(1)
    return inter / union.clamp_min(1e-8)


def reart_loss(out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor],
               weights: tuple[float, ...] = PAPER_WEIGHTS) -> tuple[torch.Tensor, dict[str, float]]:
    """Total loss (scalar tensor) and each term's value (floats, unweighted) for a batch with
    ``seg`` (B, M), ``nocs`` / ``loc`` / ``axis`` (B, M, 3), ``jtype`` (B, M)."""
    seg = batch["seg"].long()
    fg = (seg > 0).to(out["nocs"].dtype)
    n_fg = fg.sum().clamp_min(1.0)

    def l2(pred: torch.Tensor, key: str) -> torch.Tensor:
        d = torch.linalg.vector_norm(pred - batch[key].transpose(1, 2), dim=1)   # (B, M)
        return (d * fg).sum() / n_fg

    loc_all, axis_all = split_joint(out["joint"])
    terms = {
        "seg": F.cross_entropy(out["seg"], seg),
        "nocs": l2(per_class(out["nocs"], seg), "nocs"),
        "loc": l2(per_class(loc_all, seg), "loc"),
        "axis": l2(per_class(axis_all, seg), "axis"),
        "type": ((1.0 - soft_iou(out["jtype"].softmax(1), batch["jtype"].long())) * fg).sum() / n_fg,
    }
    total = sum(w * terms[k] for w, k in zip(weights, TERMS, strict=True))
    return total, {k: float(v.detach()) for k, v in terms.items()}
