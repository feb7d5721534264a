"""Pictures of samples for people: id colours, depth colour maps, label overlays, contact sheets."""

from __future__ import annotations

import cv2
import numpy as np

from .camera import Intrinsics
from .labels import Sample

DISTRACTOR_GREY = (150, 150, 150)
_BOX_EDGES = [(0, 1), (0, 2), (1, 3), (2, 3), (4, 5), (4, 6), (5, 7), (6, 7), (0, 4), (1, 5), (2, 6), (3, 7)]


def id_colors(n: int = 256, seed: int = 7) -> np.ndarray:
    """(n, 3) uint8 distinct colours; index 0 is black."""
    rng = np.random.default_rng(seed)
    hsv = np.stack([rng.permutation(np.linspace(0, 179, n)).astype(np.uint8),
                    np.full(n, 200, np.uint8), np.full(n, 255, np.uint8)], axis=1)
    rgb = cv2.cvtColor(hsv[None], cv2.COLOR_HSV2RGB)[0]
    rgb[0] = 0
    return rgb


def colorize_ids(ids: np.ndarray) -> np.ndarray:
    """(H, W) integer ids -> (H, W, 3) uint8 colours (0 black)."""
    return id_colors(int(ids.max()) + 1 if ids.size else 1)[ids]


def colorize_depth(depth: np.ndarray, near: float | None = None, far: float | None = None) -> np.ndarray:
    """(H, W) metres -> (H, W, 3) uint8 (turbo; black where NaN)."""
    finite = np.isfinite(depth)
    if not finite.any():
        return np.zeros(depth.shape + (3,), np.uint8)
    near = float(np.percentile(depth[finite], 1)) if near is None else near
    far = float(np.percentile(depth[finite], 99)) if far is None else far
    t = np.clip((np.nan_to_num(depth, nan=far) - near) / max(far - near, 1e-6), 0, 1)
    rgb = cv2.applyColorMap((t * 255).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1]
    rgb[~finite] = 0
    return rgb


def colorize_nocs(nocs: np.ndarray) -> np.ndarray:
    finite = np.isfinite(nocs).all(axis=-1)
    out = np.zeros(nocs.shape, np.uint8)
    out[finite] = np.clip(nocs[finite] * 255, 0, 255).astype(np.uint8)
    return out


def _px(K: Intrinsics, p: np.ndarray) -> tuple[int, int] | None:
    if p[2] <= 1e-6:
        return None
    u, v = K.project(p)
    return int(round(u)), int(round(v))


def draw_labels(sample: Sample, boxes: bool = True, part_axes: bool = True,
                joints: bool = True) -> np.ndarray:
    """The sample's colour with masks, 3D part boxes, part axes and joint axes drawn over it."""
    lab = sample.labels
    K = Intrinsics.from_K(np.asarray(lab["K"]), lab["image"]["width"], lab["image"]["height"])
    img = sample.rgb.copy()
    mask = sample.instance > 0
    tint = part_colors(sample)
    img[mask] = (0.6 * img[mask] + 0.4 * tint[mask]).astype(np.uint8)
    colors = id_colors(64)
    for inst in sample.instances:
        for part in inst["parts"]:
            c = tuple(int(x) for x in colors[(inst["id"] * 8 + part["part_id"]) % 64])
            corners = np.asarray(part["bbox3d_cam"])
            if boxes:
                for a, b in _BOX_EDGES:
                    pa, pb = _px(K, corners[a]), _px(K, corners[b])
                    if pa and pb:
                        cv2.line(img, pa, pb, c, 1, cv2.LINE_AA)
            if part_axes:
                pose = part["nocs_pose"]
                R, t, s = np.asarray(pose["R"]), np.asarray(pose["t"]), pose["s"]
                o = s * R @ np.full(3, 0.5) + t
                for k, col in enumerate(((255, 0, 0), (0, 255, 0), (0, 0, 255))):
                    po, pe = _px(K, o), _px(K, o + R[:, k] * s * 0.25)
                    if po and pe:
                        cv2.line(img, po, pe, col, 2, cv2.LINE_AA)
        if joints:
            for j in inst["joints"]:
                if j["type"] == "fixed":
                    continue
                o, a = np.asarray(j["origin_cam"]), np.asarray(j["axis_cam"])
                length = 0.6 * inst["naocs_pose"]["s"]
                p0, p1 = _px(K, o - a * length / 2), _px(K, o + a * length / 2)
                if p0 and p1:
                    col = (255, 255, 0) if j["type"] == "prismatic" else (255, 0, 255)
                    cv2.arrowedLine(img, p0, p1, col, 2, cv2.LINE_AA, tipLength=0.15)
    return img


def part_colors(sample: Sample) -> np.ndarray:
    """(H, W, 3) uint8: a colour per (instance, part); rigid distractors (``sample.distractors``)
    in grey, so they are never taken for an articulated part."""
    out = colorize_ids(sample.instance.astype(np.int64) * 8 + sample.part)
    for d in sample.distractors:
        out[sample.instance == d["id"]] = DISTRACTOR_GREY
    return out


def sample_row(sample: Sample) -> np.ndarray:
    """RGB | depth | part masks | NOCS | label overlay, side by side."""
    parts = part_colors(sample)
    return np.concatenate([sample.rgb, colorize_depth(sample.depth), parts, colorize_nocs(sample.nocs),
                           draw_labels(sample)], axis=1)


def contact_sheet(samples: list[Sample], width: int = 1600) -> np.ndarray:
    """Rows of :func:`sample_row`, scaled to ``width`` pixels."""
    rows = []
    for s in samples:
        row = sample_row(s)
        h = int(round(row.shape[0] * width / row.shape[1]))
        rows.append(cv2.resize(row, (width, h), interpolation=cv2.INTER_AREA))
    return np.concatenate(rows, axis=0)
