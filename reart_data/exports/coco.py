"""COCO instance-segmentation export: images as files, masks as RLE (or polygons), stable categories.

``OUT/images/<key>.png`` (RGB), optional ``OUT/depth/<key>.png`` (uint16 mm, 0 = no reading),
``OUT/annotations/instances.json`` (one annotation per visible instance) and, with ``parts``,
``OUT/annotations/parts.json`` (one per visible part, category ``"<category>/<part name>"``).
Masks are COCO RLE (column-major run lengths, compressed to COCO's string form by
:func:`rle_encode`, byte-identical to ``pycocotools.mask.encode``); ``bbox`` is ``[x, y, w, h]``
of the mask in pixels, ``area`` its pixel count. Category ids come from the model library's sorted
category list (or a given list), never from the data: every export of one library agrees.
Rigid distractors (``Sample.distractors``) are annotations of their own category ``distractor``
(supercategory ``distractor``, the id after the library's categories; ``kind`` and ``model_id`` on
each), never of an articulated one; ``include_distractors=False`` leaves them out (their pixels
unlabelled).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import cv2
import numpy as np

from .. import image_io
from ..errors import InputError
from ..io import atomic_write_bytes, atomic_write_text
from ..labels import Sample
from ..rle import counts_to_string, rle_counts, rle_decode, rle_encode, string_to_counts  # noqa: F401  (re-exported)
from ..shards import load_manifest
from . import samples_with_progress, staged_output

log = logging.getLogger(__name__)


def bbox_xywh(mask: np.ndarray) -> list[int]:
    """COCO ``[x, y, width, height]`` (pixels) of a non-empty mask."""
    ys, xs = np.nonzero(mask)
    return [int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)]


def mask_polygons(mask: np.ndarray) -> list[list[float]]:
    """COCO polygons ``[[x1, y1, x2, y2, ...], ...]`` of a mask: the outer boundary of each
    connected piece (``cv2.findContours``, holes filled), vertices at pixel centres (``x + 0.5``,
    as COCO's rasteriser reads them); pieces of fewer than 3 boundary points are dropped."""
    contours, _ = cv2.findContours(np.asarray(mask, np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return [(c.reshape(-1, 2).astype(float) + 0.5).reshape(-1).tolist() for c in contours if len(c) >= 3]


def read_categories(path: str | Path) -> tuple[list[str], list[str]]:
    """A category list file: one name per line (or a JSON list of names); names with a ``/`` are
    part categories (``"<category>/<part link>"``). Ids are the order in the file, from 1."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise InputError(f"cannot read the category list ({e.strerror})", path) from None
    if text.lstrip().startswith("["):
        try:
            names = [str(n) for n in json.loads(text)]
        except json.JSONDecodeError as e:
            raise InputError(f"not a JSON list of names ({e})", path) from None
    else:
        names = [line.strip() for line in text.splitlines() if line.strip() and not line.startswith("#")]
    if len(set(names)) != len(names):
        raise InputError("category names repeat", path)
    return [n for n in names if "/" not in n], [n for n in names if "/" in n]


DISTRACTOR = "distractor"   # the category (and supercategory) of every distractor annotation


def has_distractors(dataset: Path) -> bool:
    """Whether a dataset folder's job placed distractors (its manifest's config names a library)."""
    if not Path(dataset).is_dir():
        return False
    cfg = load_manifest(dataset).get("config", {}).get("distractors") or {}
    return bool(cfg.get("library")) and int((cfg.get("count") or [0, 0])[-1]) > 0


def _category_ids(dataset: Path, categories, library, distractors: bool = False) -> tuple[list[str], list[str], str]:
    """(categories, part categories, where from): a list (or a file), else the model library's
    (with ``distractor`` after them when ``distractors``)."""
    if categories is not None:
        if isinstance(categories, str | Path):
            return (*read_categories(categories), str(categories))
        names = [str(n) for n in categories]
        return [n for n in names if "/" not in n], [n for n in names if "/" in n], "list"
    from ..library import category_lists
    from .bop import library_of

    lib, entries = library_of(dataset, library)
    cats, part_cats = category_lists(entries)
    if distractors and DISTRACTOR not in cats:
        cats = [*cats, DISTRACTOR]
    return cats, part_cats, str(lib)


class _Coco:
    """One COCO document under construction, its categories fixed up front (ids from 1, in order)."""

    def __init__(self, description: str, names: list[str], polygons: bool):
        self.description = description
        self.ids = {n: i for i, n in enumerate(names, 1)}
        self.polygons = polygons
        self.annotations: list[dict] = []

    def add(self, image_id: int, category: str, mask: np.ndarray, extra: dict) -> None:
        if category not in self.ids:
            hint = ("a list naming 'distractor', or --no-distractors" if category == DISTRACTOR else
                    "--categories or the library the data was made from")
            raise InputError(f"category {category!r} is not in the category list (pass {hint})")
        seg = mask_polygons(mask) if self.polygons else rle_encode(mask)
        self.annotations.append({
            "id": len(self.annotations) + 1, "image_id": image_id, "category_id": self.ids[category],
            "segmentation": seg, "area": int(mask.sum()), "bbox": bbox_xywh(mask), "iscrowd": 0, **extra})

    def doc(self, images: list[dict]) -> dict:
        cats = [{"id": i, "name": n, "supercategory": n.split("/")[0] if "/" in n else
                 DISTRACTOR if n == DISTRACTOR else "articulated"} for n, i in self.ids.items()]
        return {"info": {"description": self.description, "version": "1.0"}, "licenses": [],
                "images": images, "annotations": self.annotations, "categories": cats}


def _image_entry(sample: Sample, image_id: int, depth: bool) -> dict:
    h, w = sample.rgb.shape[:2]
    entry = {"id": image_id, "file_name": f"{sample.key}.png", "width": int(w), "height": int(h),
             "sample_key": sample.key, "K": sample.labels.get("K")}
    if depth:
        entry["depth_file"] = f"depth/{sample.key}.png"
    return entry


def export_coco(dataset: str | Path, out: str | Path, *, parts: bool = False, depth: bool = False,
                amodal: bool = False, polygons: bool = False, categories=None, library=None,
                include_distractors: bool = True, force: bool = False, progress: bool = False) -> dict:
    """Write the COCO export of a dataset folder (or shard) to ``out``; return counts.

    ``categories``: a list of names or a category file (:func:`read_categories`); by default the
    model library's sorted categories (``library``, or the one the manifest names), so exports of
    one library share their ids. ``amodal``: masks are the full silhouettes (``mask_all``), with the
    visible mask kept as ``visible_segmentation``; ``polygons``: segmentations as polygons
    (:func:`mask_polygons`) instead of RLE. Instances (and parts) with an empty mask get no
    annotation (counted as ``skipped_empty``). Distractors (see the module docstring) are
    annotated in ``instances.json`` as category ``distractor`` unless ``include_distractors`` is
    False (never in ``parts.json``: they have no parts).
    """
    dataset = Path(dataset)
    cats, part_cats, source = _category_ids(dataset, categories, library,
                                            include_distractors and has_distractors(dataset))
    info = {"format": "coco", "source": str(dataset), "parts": parts, "depth": depth, "amodal": amodal,
            "polygons": polygons, "categories_from": source, "distractors": include_distractors}
    inst_doc = _Coco("reart-data instances", cats, polygons)
    part_doc = _Coco("reart-data parts", part_cats, polygons)
    images: list[dict] = []
    skipped = 0

    def add(doc: _Coco, image_id: int, category: str, visible: np.ndarray, entry: dict, extra: dict) -> int:
        mask = visible
        if amodal:
            if "mask_all" not in entry:
                raise InputError("the samples hold no amodal masks (made before they were stored)", dataset)
            mask = rle_decode(entry["mask_all"])
            extra = {**extra, "visible_segmentation": rle_encode(visible), "visible_area": int(visible.sum())}
        if not mask.any():
            return 1
        doc.add(image_id, category, mask, extra)
        return 0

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
                common = {"instance_id": inst["id"], "model_id": inst["model_id"]}
                skipped += add(inst_doc, image_id, inst["category"], m, inst,
                               {**common, "visibility": inst.get("visibility")})
                if not parts:
                    continue
                for p in inst["parts"]:
                    skipped += add(part_doc, image_id, f"{inst['category']}/{p['name']}",
                                   m & (sample.part == p["part_id"]), p,
                                   {**common, "part_id": p["part_id"], "part_name": p["name"]})
            for d in sample.distractors if include_distractors else ():
                skipped += add(inst_doc, image_id, DISTRACTOR, sample.instance == d["id"], d,
                               {"instance_id": d["id"], "model_id": d["model_id"], "kind": "distractor",
                                "visibility": d.get("visibility")})
        if not images:
            raise InputError("the dataset has no samples", dataset)
        atomic_write_text(tmp / "annotations" / "instances.json", json.dumps(inst_doc.doc(images)) + "\n")
        if parts:
            atomic_write_text(tmp / "annotations" / "parts.json", json.dumps(part_doc.doc(images)) + "\n")
    n_dis = sum(a.get("kind") == "distractor" for a in inst_doc.annotations)
    counts = {"images": len(images), "instances": len(inst_doc.annotations) - n_dis,
              "parts": len(part_doc.annotations), "skipped_empty": skipped} | ({"distractors": n_dis} if n_dis else {})
    log.info("COCO export %s: %s", out, counts)
    return counts
