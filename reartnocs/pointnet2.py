"""PointNet++ (Qi et al., NeurIPS 2017) in plain torch: no CUDA extensions, runs on the CPU.

Shapes: ``xyz`` (B, N, 3) point coordinates (any unit; ReArtNOCS feeds the crop normalised into
the unit ball, see :mod:`reartnocs.data`), ``features`` (B, N, C) per-point features, channels
last (the shared MLPs are ``nn.Linear`` layers: on the CPU far faster than 1x1 convolutions). The
sampling and grouping follow the reference CUDA kernels: farthest point sampling starts at point
0; ball query takes, per centre, the first ``nsample`` points (in index order) closer than
``radius`` (strictly) and repeats the first one to fill the group (a centre with no neighbour takes
its nearest point).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn


def square_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(B, N, M) squared distances between (B, N, C) and (B, M, C) points."""
    d = -2.0 * a @ b.transpose(1, 2)
    d += (a**2).sum(-1, keepdim=True)
    d += (b**2).sum(-1).unsqueeze(1)
    return d.clamp_min_(0.0)


def index_points(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Gather (B, N, C) ``points`` at (B, ...) indices: (B, ..., C)."""
    B = points.shape[0]
    flat = idx.reshape(B, -1)
    out = torch.gather(points, 1, flat.unsqueeze(-1).expand(-1, -1, points.shape[-1]))
    return out.reshape(*idx.shape, points.shape[-1])


def farthest_point_sample(xyz: torch.Tensor, npoint: int) -> torch.Tensor:
    """(B, npoint) indices of farthest point sampling of (B, N, 3) points, starting at index 0."""
    B, N, _ = xyz.shape
    idx = torch.zeros(B, npoint, dtype=torch.long, device=xyz.device)
    dist = torch.full((B, N), float("inf"), device=xyz.device, dtype=xyz.dtype)
    far = torch.zeros(B, dtype=torch.long, device=xyz.device)
    ar = torch.arange(B, device=xyz.device)
    for i in range(npoint):
        idx[:, i] = far
        c = xyz[ar, far].unsqueeze(1)
        dist = torch.minimum(dist, ((xyz - c) ** 2).sum(-1))
        far = dist.argmax(-1)
    return idx


def ball_query(radius: float, nsample: int, xyz: torch.Tensor, centers: torch.Tensor) -> torch.Tensor:
    """(B, S, nsample) indices into (B, N, 3) ``xyz`` of the points within ``radius`` of each of the
    (B, S, 3) ``centers`` (see the module doc for the order and the filling)."""
    B, N, _ = xyz.shape
    d2 = square_distance(centers, xyz)                          # (B, S, N)
    inside = d2 < radius * radius
    ar = torch.arange(N, device=xyz.device).expand_as(d2)
    key = torch.where(inside, ar, torch.full_like(ar, N))
    k = min(nsample, N)
    idx = key.topk(k, dim=-1, largest=False).values             # first k inside, in index order
    nearest = d2.argmin(-1, keepdim=True)
    first = torch.where(idx[..., :1] < N, idx[..., :1], nearest)
    idx = torch.where(idx < N, idx, first.expand_as(idx))
    if k < nsample:
        idx = torch.cat([idx, first.expand(-1, -1, nsample - k)], dim=-1)
    return idx


class SharedMLP(nn.Module):
    """Per-point MLP on the last dimension: (Linear, BatchNorm over every leading index, ReLU)*."""

    def __init__(self, channels: Sequence[int]):
        super().__init__()
        self.linears = nn.ModuleList(nn.Linear(a, b, bias=False)
                                     for a, b in zip(channels[:-1], channels[1:], strict=True))
        self.norms = nn.ModuleList(nn.BatchNorm1d(b) for b in channels[1:])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        shape = x.shape[:-1]
        x = x.reshape(-1, x.shape[-1])
        for lin, bn in zip(self.linears, self.norms, strict=True):
            x = torch.relu(bn(lin(x)))
        return x.reshape(*shape, x.shape[-1])


class SetAbstraction(nn.Module):
    """Sample ``npoint`` centres (FPS), group ``nsample`` neighbours within ``radius`` (their xyz
    relative to the centre, concatenated with their features), shared MLP, max-pool.
    ``npoint=None``: one group of all points (centre at the origin)."""

    def __init__(self, npoint: int | None, radius: float, nsample: int, in_channels: int,
                 mlp: Sequence[int]):
        super().__init__()
        self.npoint, self.radius, self.nsample = npoint, radius, nsample
        self.mlp = SharedMLP([in_channels + 3, *mlp])
        self.out_channels = mlp[-1]

    def forward(self, xyz: torch.Tensor, features: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, N, 3), (B, N, C) -> centres (B, S, 3), features (B, S, C')."""
        B, N, _ = xyz.shape
        if self.npoint is None:
            centers = xyz.new_zeros(B, 1, 3)
            grouped = xyz.unsqueeze(1)                              # (B, 1, N, 3)
            feats = None if features is None else features.unsqueeze(1)
        else:
            centers = index_points(xyz, farthest_point_sample(xyz, self.npoint))
            idx = ball_query(self.radius, self.nsample, xyz, centers)
            grouped = index_points(xyz, idx) - centers.unsqueeze(2)   # (B, S, k, 3)
            feats = None if features is None else index_points(features, idx)
        x = grouped if feats is None else torch.cat([grouped, feats], dim=-1)
        return centers, self.mlp(x).max(dim=2).values               # (B, S, k, C') -> (B, S, C')


class FeaturePropagation(nn.Module):
    """Interpolate coarse features to the fine points (inverse-distance weights of the 3 nearest
    coarse points), concatenate the fine points' skip features, shared MLP."""

    def __init__(self, in_channels: int, mlp: Sequence[int]):
        super().__init__()
        self.mlp = SharedMLP([in_channels, *mlp])
        self.out_channels = mlp[-1]

    def forward(self, xyz_fine: torch.Tensor, xyz_coarse: torch.Tensor, feat_fine: torch.Tensor | None,
                feat_coarse: torch.Tensor) -> torch.Tensor:
        """(B, N, 3), (B, S, 3), (B, N, C1) | None, (B, S, C2) -> (B, N, C')."""
        B, N, _ = xyz_fine.shape
        S = xyz_coarse.shape[1]
        if S == 1:
            interp = feat_coarse.expand(-1, N, -1)
        else:
            d2 = square_distance(xyz_fine, xyz_coarse)
            k = min(3, S)
            d, idx = d2.topk(k, dim=-1, largest=False)
            w = 1.0 / (d + 1e-8)
            w = w / w.sum(-1, keepdim=True)
            interp = (index_points(feat_coarse, idx) * w.unsqueeze(-1)).sum(2)
        x = interp if feat_fine is None else torch.cat([feat_fine, interp], dim=-1)
        return self.mlp(x)


class PointNet2(nn.Module):
    """Encoder-decoder for per-point features (PointNet++ single-scale segmentation network).

    ``in_channels`` extra per-point features besides xyz (3 for RGB); ``width`` multiplies every
    layer's channel count; ``npoints`` / ``radii`` / ``nsamples`` configure the three sampled set
    abstraction levels (a fourth groups everything). Output (B, N, ``out_channels``).
    """

    def __init__(self, in_channels: int = 3, width: float = 1.0, npoints: Sequence[int] = (512, 128, 32),
                 radii: Sequence[float] = (0.1, 0.2, 0.4), nsamples: Sequence[int] = (32, 32, 32)):
        super().__init__()

        def c(n: int) -> int:
            return max(8, int(round(n * width)))

        specs = [[c(32), c(32), c(64)], [c(64), c(64), c(128)], [c(128), c(128), c(256)]]
        self.sa = nn.ModuleList()
        ch = [in_channels]
        for npoint, r, k, mlp in zip(npoints, radii, nsamples, specs, strict=True):
            self.sa.append(SetAbstraction(npoint, r, k, ch[-1], mlp))
            ch.append(mlp[-1])
        self.sa.append(SetAbstraction(None, 0.0, 0, ch[-1], [c(256), c(512)]))
        ch.append(c(512))
        # decoder: from the global feature back to the input points
        self.fp = nn.ModuleList()
        up = ch[-1]
        fp_specs = [[c(256), c(256)], [c(256), c(128)], [c(128), c(128)], [c(128), c(128)]]
        for level, mlp in zip(range(len(ch) - 2, -1, -1), fp_specs, strict=True):
            self.fp.append(FeaturePropagation(up + ch[level], mlp))
            up = mlp[-1]
        self.out_channels = up

    def forward(self, xyz: torch.Tensor, features: torch.Tensor | None = None) -> torch.Tensor:
        """(B, N, 3), (B, N, C) -> (B, N, out_channels)."""
        xyzs, feats = [xyz], [features]
        for sa in self.sa:
            x, f = sa(xyzs[-1], feats[-1])
            xyzs.append(x)
            feats.append(f)
        f = feats[-1]
        for i, fp in enumerate(self.fp):
            level = len(self.sa) - 1 - i
            f = fp(xyzs[level], xyzs[level + 1], feats[level], f)
        return f
