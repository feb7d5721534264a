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

With ``type_ce`` the type term is ``1 - IoU`` plus the cross-entropy of the joint type on the
foreground points. The soft IoU alone has no gradient left once the softmax is sure of a wrong
class (``d IoU / d logit ~ p (1 - p)``): measured, the 50-minute desk-frame run ended predicting
*fixed* for every prismatic part (the blades and drawers; type loss stuck at their share of the
points, ~0.12) where the run before it had learned them, and a prismatic part taken for fixed loses
the shared-rotation constraint of the refinement. The cross-entropy keeps that gradient.

The paper writes sums over points; here each term is the mean over the points it covers and over
the batch (so the weights keep their balance whatever ``M`` is).

``mirror=True`` makes the NOCS handedness-free: per instance, the NOCS, location and axis labels
are taken as given or mirrored (NPCS ``y -> 1 - y``, displacements ``y -> -y``, joint axes by
:func:`reartnocs.data.mirror_axes`), whichever is nearer the predicted NOCS. Left and right of a
mirror-symmetric object (all five bundled categories are, about their y mid-plane) differ only by
the handedness of the frame, which a per-point network learns slowly (it regresses ``y`` to the
mean instead); the poses recover the handedness from the depth (:func:`reartnocs.pose.estimate_parts`).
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


def _mirror_y(x: torch.Tensor, offset: float) -> torch.Tensor:
    """(B, M, 3) with channel y replaced by ``offset - y``."""
    return torch.stack([x[..., 0], offset - x[..., 1], x[..., 2]], dim=-1)


def _mirror_axes(axis: torch.Tensor, jtype: torch.Tensor) -> torch.Tensor:
    """(B, M, 3) joint axes mirrored as :func:`reartnocs.data.mirror_axes` (revolute: pseudovectors)."""
    polar = _mirror_y(axis, 0.0)
    return torch.where((jtype == 2)[..., None], -polar, polar)


def reart_loss(out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor],
               weights: tuple[float, ...] = PAPER_WEIGHTS, mirror: bool = False, info: dict | None = None,
               type_ce: bool = False) -> tuple[torch.Tensor, dict[str, float]]:
    """Total loss (scalar tensor) and each term's value (floats, unweighted) for a batch with
    ``seg`` (B, M), ``nocs`` / ``loc`` / ``axis`` (B, M, 3), ``jtype`` (B, M); ``mirror``: the
    handedness-free NOCS of the module doc (``info["flip"]`` then receives the (B,) bool tensor of
    the instances whose mirrored labels were used); ``type_ce``: ``L_type`` adds the cross-entropy
    of the joint type on foreground points to ``1 - IoU`` (see the module doc)."""
    seg = batch["seg"].long()
    fg = (seg > 0).to(out["nocs"].dtype)
    n_fg = fg.sum().clamp_min(1.0)

    def dist(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        return torch.linalg.vector_norm(pred - target.transpose(1, 2), dim=1)   # (B, M)

    nocs_pred = per_class(out["nocs"], seg)
    targets = {k: batch[k] for k in ("nocs", "loc", "axis")}
    if mirror:
        with torch.no_grad():
            per_item = lambda d: (d * fg).sum(1) / fg.sum(1).clamp_min(1.0)  # noqa: E731
            flip = per_item(dist(nocs_pred, _mirror_y(targets["nocs"], 1.0))) < \
                per_item(dist(nocs_pred, targets["nocs"]))                     # (B,)
        if info is not None:
            info["flip"] = flip
        f = flip[:, None, None]
        targets = {"nocs": torch.where(f, _mirror_y(targets["nocs"], 1.0), targets["nocs"]),
                   "loc": torch.where(f, _mirror_y(targets["loc"], 0.0), targets["loc"]),
                   "axis": torch.where(f, _mirror_axes(targets["axis"], batch["jtype"]), targets["axis"])}

    def l2(pred: torch.Tensor, key: str) -> torch.Tensor:
        return (dist(pred, targets[key]) * fg).sum() / n_fg

    loc_all, axis_all = split_joint(out["joint"])
    terms = {
        "seg": F.cross_entropy(out["seg"], seg),
        "nocs": l2(nocs_pred, "nocs"),
        "loc": l2(per_class(loc_all, seg), "loc"),
        "axis": l2(per_class(axis_all, seg), "axis"),
        "type": ((1.0 - soft_iou(out["jtype"].softmax(1), batch["jtype"].long())) * fg).sum() / n_fg,
    }
    if type_ce:
        ce = F.cross_entropy(out["jtype"], batch["jtype"].long(), reduction="none")
        terms["type"] = terms["type"] + (ce * fg).sum() / n_fg
    total = sum(w * terms[k] for w, k in zip(weights, TERMS, strict=True))
    return total, {k: float(v.detach()) for k, v in terms.items()}
