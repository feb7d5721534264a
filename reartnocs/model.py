"""The ReArtNOCS network: a PointNet++ encoder-decoder with four per-point heads.

Input: ``feat`` (B, M, 6) from :mod:`reartnocs.data`: xyz normalised into the unit ball, then RGB
in ``[0, 1]``. Output dict, every tensor (B, C, M) (channels first, as torch's losses take them):

- ``seg`` (K+1 channels): part class logits, 0 = background, k = the model's part k;
- ``nocs`` (3(K+1)): per-class part NOCS in ``[0, 1]`` (sigmoid), channels ``3k..3k+2`` for class k;
- ``jtype`` (3): joint type logits (:data:`reartnocs.data.JOINT_CLASSES`: fixed, prismatic,
  revolute), not class-aware (the joint of the point's part);
- ``joint`` (6(K+1)): class-aware joint regression: channels ``[0, 3(K+1))`` the displacement to the
  joint axis line (``loc``), channels ``[3(K+1), 6(K+1))`` the joint axis (``axis``), each as three
  channels per class, in the part's NPCS.

:func:`per_class` picks one class's three channels per point.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
from torch import nn

from .pointnet2 import PointNet2, SharedMLP


@dataclass
class ModelConfig:
    """Network size: ``max_parts`` K, ``width`` channel multiplier, the set abstraction levels.
    The training config's ``model:`` section (``reartnocs.train.NetConfig``) is this plus the
    input and loss settings; the defaults here are its defaults."""

    max_parts: int = 8
    width: float = 0.5
    npoints: list[int] = field(default_factory=lambda: [256, 64, 16])
    radii: list[float] = field(default_factory=lambda: [0.1, 0.2, 0.4])
    nsamples: list[int] = field(default_factory=lambda: [32, 32, 32])
    head_channels: int = 128

    def to_dict(self) -> dict:
        return asdict(self)


class _Head(nn.Module):
    """Per-point (Linear, BN, ReLU, Linear) on (B, M, C) features -> (B, C_out, M)."""

    def __init__(self, c_in: int, c_mid: int, c_out: int):
        super().__init__()
        self.mlp = SharedMLP([c_in, c_mid])
        self.out = nn.Linear(c_mid, c_out)

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        return self.out(self.mlp(f)).transpose(1, 2)


class ReArtNOCS(nn.Module):
    """PointNet++ backbone and the segmentation, NOCS, joint type and joint heads (module doc)."""

    def __init__(self, config: ModelConfig | None = None):
        super().__init__()
        self.config = cfg = config or ModelConfig()
        K1 = cfg.max_parts + 1
        self.backbone = PointNet2(3, cfg.width, cfg.npoints, cfg.radii, cfg.nsamples)
        c = self.backbone.out_channels
        h = cfg.head_channels
        self.seg = _Head(c, h, K1)
        self.nocs = _Head(c, h, 3 * K1)
        self.jtype = _Head(c, h, 3)
        self.joint = _Head(c, h, 6 * K1)

    def forward(self, feat: torch.Tensor) -> dict[str, torch.Tensor]:
        """(B, M, 6) -> the output dict (module doc)."""
        xyz = feat[..., :3].contiguous()
        rgb = feat[..., 3:].contiguous()
        f = self.backbone(xyz, rgb)
        return {"seg": self.seg(f), "nocs": torch.sigmoid(self.nocs(f)), "jtype": self.jtype(f),
                "joint": self.joint(f)}


def per_class(x: torch.Tensor, cls: torch.Tensor) -> torch.Tensor:
    """(B, 3(K+1), M) class-aware channels and (B, M) classes -> (B, 3, M) the chosen channels."""
    B, C, M = x.shape
    x = x.view(B, C // 3, 3, M)
    idx = cls.clamp_min(0).view(B, 1, 1, M).expand(B, 1, 3, M)
    return x.gather(1, idx).squeeze(1)


def split_joint(joint: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The ``joint`` head's (B, 6(K+1), M) output as (loc, axis), each (B, 3(K+1), M)."""
    half = joint.shape[1] // 2
    return joint[:, :half], joint[:, half:]
