"""COCO instance-segmentation export: images as files, masks as RLE, categories from the labels.

``OUT/images/<key>.png`` (RGB), optional ``OUT/depth/<key>.png`` (uint16 mm, 0 = no reading),
``OUT/annotations/instances.json`` (one annotation per visible instance) and, with ``parts``,
``OUT/annotations/parts.json`` (one per visible part, category ``"<category>/<part name>"``).
Masks are COCO RLE (column-major run lengths, compressed to COCO's string form by
:func:`rle_encode`, byte-identical to ``pycocotools.mask.encode``); ``bbox`` is ``[x, y, w, h]``
of the mask in pixels, ``area`` its pixel count.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .. import image_io
from ..errors import InputError
from ..io import atomic_write_bytes, atomic_write_text
from ..labels import Sample
from . import samples_with_progress, staged_output

log = logging.getLogger(__name__)


# ------------------------------------------------------------------------------------------ RLE
def rle_counts(mask: np.ndarray) -> list[int]:
    """Uncompressed COCO RLE counts of a 2D mask: run lengths over the column-major (Fortran)
    pixel order, starting with a run of zeros (0 when the first pixel is set)."""
    flat = np.asarray(mask, bool).ravel(order="F")
    if flat.size == 0:
        return []
    change = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    counts = np.diff(np.concatenate([[0], change, [flat.size]])).tolist()
    return [0, *counts] if flat[0] else counts


def counts_to_string(counts: Sequence[int]) -> str:
    """COCO's compressed RLE string (``rleToString`` of the COCO API): each count, less the count two
    before it from the fourth on, as 5-bit groups with a continuation bit, offset by 48 (ASCII)."""
    out = []
    for i, c in enumerate(counts):
        x = int(c) - (int(counts[i - 2]) if i > 2 else 0)
        more = True
        while more:
            ch = x & 0x1F
            x >>= 5  # arithmetic shift: a negative difference ends at -1
            more = x != -1 if ch & 0x10 else x != 0
            if more:
                ch |= 0x20
            out.append(chr(ch + 48))
    return "".join(out)


def string_to_counts(s: str) -> list[int]:
    """Inverse of :func:`counts_to_string` (``rleFrString`` of the COCO API)."""
    counts: list[int] = []
    p = 0
    while p < len(s):
        x, k, more = 0, 0, True
        while more:
            if p >= len(s):
                raise InputError("truncated RLE string")
            c = ord(s[p]) - 48
            x |= (c & 0x1F) << (5 * k)
            more = bool(c & 0x20)
            p += 1
            k += 1
            if not more and c & 0x10:
                x |= -1 << (5 * k)
        if len(counts) > 2:
            x += counts[-2]
        counts.append(x)
    return counts


def rle_encode(mask: np.ndarray, compressed: bool = True) -> dict:
    """``{"size": [h, w], "counts": ...}`` of a 2D mask: counts as COCO's string (compressed) or as
    a list of ints (uncompressed RLE, as COCO writes for ``iscrowd`` annotations)."""
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise InputError(f"a mask must be 2D, got shape {mask.shape}")
    counts = rle_counts(mask)
    return {"size": [int(mask.shape[0]), int(mask.shape[1])],
            "counts": counts_to_string(counts) if compressed else counts}


def rle_decode(rle: dict) -> np.ndarray:
    """The ``(h, w)`` bool mask of a compressed or uncompressed COCO RLE."""
    h, w = (int(v) for v in rle["size"])
    counts = rle["counts"]
    if isinstance(counts, bytes):
        counts = counts.decode("ascii")
    if isinstance(counts, str):
        counts = string_to_counts(counts)
    counts = np.asarray(counts, np.int64)
    if counts.sum() != h * w or (counts < 0).any():
        raise InputError(f"RLE counts sum to {int(counts.sum())}, expected {h * w} for size {h}x{w}")
    values = np.arange(len(counts)) % 2 == 1
    return np.repeat(values, counts).reshape((h, w), order="F")


def bbox_xywh(mask: np.ndarray) -> list[int]:
    """COCO ``[x, y, width, height]`` (pixels) of a non-empty mask."""
    ys, xs = np.nonzero(mask)
    return [int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)]


# --------------------------------------------------------------------------------------- export
class _Coco:
    """One COCO document under construction: annotations keep category names until :meth:`doc`."""

    def __init__(self, description: str):
        self.description = description
        self.annotations: list[dict] = []
        self.supercategory: dict[str, str] = {}

    def add(self, image_id: int, category: str, supercategory: str, mask: np.ndarray, extra: dict) -> None:
        self.supercategory.setdefault(category, supercategory)
        self.annotations.append({
            "id": len(self.annotations) + 1, "image_id": image_id, "category": category,
            "segmentation": rle_encode(mask), "area": int(mask.sum()), "bbox": bbox_xywh(mask),
            "iscrowd": 0, **extra})

    def doc(self, images: list[dict]) -> dict:
        names = sorted(self.supercategory)
        ids = {n: i for i, n in enumerate(names, 1)}
        anns = [{**{k: v for k, v in a.items() if k != "category"}, "category_id": ids[a["category"]]}
                for a in self.annotations]
        return {"info": {"description": self.description, "version": "1.0"}, "licenses": [],
                "images": images, "annotations": anns,
                "categories": [{"id": ids[n], "name": n, "supercategory": self.supercategory[n]}
                               for n in names]}


def _image_entry(sample: Sample, image_id: int, depth: bool) -> dict:
    h, w = sample.rgb.shape[:2]
    entry = {"id": image_id, "file_name": f"{sample.key}.png", "width": int(w), "height": int(h),
             "sample_key": sample.key, "K": sample.labels.get("K")}
    if depth:
        entry["depth_file"] = f"depth/{sample.key}.png"
    return entry


def export_coco(dataset: str | Path, out: str | Path, *, parts: bool = False, depth: bool = False,
                force: bool = False, progress: bool = False) -> dict:
    """Write the COCO export of a dataset folder (or shard) to ``out``; return counts.

    Instances (and parts) with no visible pixel get no annotation (counted as ``skipped_empty``).
    """
    dataset = Path(dataset)
    info = {"format": "coco", "source": str(dataset), "parts": parts, "depth": depth}
    inst_doc, part_doc = _Coco("reart-data instances"), _Coco("reart-data parts")
    images: list[dict] = []
    skipped = 0
    with staged_output(out, force, info, dataset) as tmp:
        for sample in samples_with_progress(dataset, progress, "export coco"):
            image_id = len(images) + 1
            atomic_write_bytes(tmp / "images" / f"{sample.key}.png",
                               image_io.encode_color(sample.rgb, ".png", sample.key))
            if depth:
                atomic_write_bytes(tmp / "depth" / f"{sample.key}.png",
                                   image_io.encode_depth_png(sample.depth, 0.001, sample.key))
            images.append(_image_entry(sample, image_id, depth))
            for inst in sample.instances:
                m = sample.instance == inst["id"]
                if not m.any():
                    skipped += 1
                    continue
                common = {"instance_id": inst["id"], "model_id": inst["model_id"]}
                inst_doc.add(image_id, inst["category"], "articulated", m,
                             {**common, "visibility": inst.get("visibility")})
                if not parts:
                    continue
                for p in inst["parts"]:
                    pm = m & (sample.part == p["part_id"])
                    if not pm.any():
                        skipped += 1
                        continue
                    part_doc.add(image_id, f"{inst['category']}/{p['name']}", inst["category"], pm,
                                 {**common, "part_id": p["part_id"], "part_name": p["name"]})
        if not images:
            raise InputError("the dataset has no samples", dataset)
        atomic_write_text(tmp / "annotations" / "instances.json", json.dumps(inst_doc.doc(images)) + "\n")
        if parts:
            atomic_write_text(tmp / "annotations" / "parts.json", json.dumps(part_doc.doc(images)) + "\n")
    counts = {"images": len(images), "instances": len(inst_doc.annotations),
              "parts": len(part_doc.annotations), "skipped_empty": skipped}
    log.info("COCO export %s: %s", out, counts)
    return counts
