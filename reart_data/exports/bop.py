"""BOP export (the BOP challenge's scene-folder format): poses in millimetres, visible masks.

A BOP "object" is a rigid model at a fixed size. Here an object is one articulated model at one
instance scale (``(model_id, scale)``, posed by its root link ``T_cam_model``), or with ``parts`` one
link of it (``(model_id, scale, link)``, posed by ``T_cam_link``: rigid, as BOP's metrics expect).
Scales are drawn per instance, so most instances are their own object. ``objects.json`` maps each
``obj_id`` to its model, category, scale (metres per model unit) and link; ``models_info.json``
gives BOP's per-object box and diameter in mm (from the labels' rest-state NOCS boxes: the
diameter is the box diagonal, an upper bound of BOP's vertex diameter). No meshes are written.

Layout: ``OUT/<split>/<scene:06d>/`` with ``scene_camera.json`` (``cam_K``, ``depth_scale`` = mm per
depth unit), ``scene_gt.json`` (``obj_id``, ``cam_R_m2c`` row-major, ``cam_t_m2c`` mm),
``scene_gt_info.json``, ``sample_keys.json`` (image id -> sample key), ``rgb/<im:06d>.png``,
``depth/<im:06d>.png`` (uint16, ``value * depth_scale`` = mm, 0 = no reading) and
``mask_visib/<im:06d>_<gt:06d>.png`` (8-bit, 255 = visible). ``docs/exports.md`` lists how each
``scene_gt_info`` field is derived.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import cv2
import numpy as np

from .. import image_io
from ..errors import InputError
from ..io import atomic_write_bytes, atomic_write_text
from ..labels import Sample, round_floats
from . import samples_with_progress, staged_output

log = logging.getLogger(__name__)

_U16 = 65535


def _xywh(mask: np.ndarray) -> list[int]:
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return [-1, -1, -1, -1]
    return [int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)]


def projected_box(K: np.ndarray, points_cam: np.ndarray) -> list[int]:
    """BOP ``[x, y, w, h]`` of the pixels that camera-frame points (metres) project into (not
    clipped to the image); ``[-1, -1, -1, -1]`` if a point is not in front of the camera."""
    p = np.asarray(points_cam, float).reshape(-1, 3)
    if len(p) == 0 or (p[:, 2] <= 1e-6).any():
        return [-1, -1, -1, -1]
    uvw = p @ np.asarray(K, float).T
    uv = np.floor(uvw[:, :2] / uvw[:, 2:] + 0.5)  # pixel u covers [u - 0.5, u + 0.5)
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    return [int(lo[0]), int(lo[1]), int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1)]


def bop_json(doc: dict) -> str:
    """JSON as the BOP toolkit writes it: one top-level key per line, values compact."""
    rows = [f" {json.dumps(str(k))}: {json.dumps(v, sort_keys=True)}" for k, v in doc.items()]
    return "{\n" + ",\n".join(rows) + "\n}\n"


def encode_mask_png(mask: np.ndarray) -> bytes:
    """An 8-bit single-channel PNG of a mask: 255 where set, 0 elsewhere (BOP's mask files)."""
    ok, buf = cv2.imencode(".png", np.where(mask, 255, 0).astype(np.uint8))
    if not ok:
        raise InputError("cannot encode a mask as PNG")
    return buf.tobytes()


class _Objects:
    """obj_id assignment (first appearance, from 1) and the per-object files."""

    def __init__(self) -> None:
        self.ids: dict[tuple, int] = {}
        self.info: dict[str, dict] = {}
        self.models: dict[str, dict] = {}

    def get(self, key: tuple, describe) -> int:
        if key not in self.ids:
            oid = len(self.ids) + 1
            self.ids[key] = oid
            entry, (lo_mm, size_mm, diameter_mm) = describe()
            self.info[str(oid)] = entry
            self.models[str(oid)] = {"diameter": diameter_mm,
                                     "min_x": lo_mm[0], "min_y": lo_mm[1], "min_z": lo_mm[2],
                                     "size_x": size_mm[0], "size_y": size_mm[1], "size_z": size_mm[2]}
        return self.ids[key]


def _whole_object(inst: dict):
    s = float(inst["scale"])
    c, e = np.asarray(inst["naocs"]["center"], float), np.asarray(inst["naocs"]["extents"], float)
    entry = {"model_id": inst["model_id"], "category": inst["category"], "scale": s, "link": None,
             "part_id": None, "part_name": None, "frame": "model (root link)"}
    return entry, (((c - e / 2) * s * 1000).tolist(), (e * s * 1000).tolist(),
                   float(np.linalg.norm(e) * s * 1000))


def _part_object(inst: dict, part: dict):
    T = np.asarray(part["T_cam_link"], float)
    corners = (np.asarray(part["bbox3d_cam"], float) - T[:3, 3]) @ T[:3, :3]  # link frame, metres
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    entry = {"model_id": inst["model_id"], "category": inst["category"], "scale": float(inst["scale"]),
             "link": part["link"], "part_id": part["part_id"], "part_name": part["name"], "frame": "link"}
    return entry, ((lo * 1000).tolist(), ((hi - lo) * 1000).tolist(), float(part["nocs_pose"]["s"] * 1000))


def _depth_units(depth_m: np.ndarray, depth_scale: float, key: str) -> bytes:
    """uint16 PNG with ``value * depth_scale`` = mm; depths beyond the range become 0 (logged)."""
    d = np.asarray(depth_m, np.float64)
    far = np.isfinite(d) & (d * 1000.0 / depth_scale > _U16 + 0.49)
    if far.any():
        log.warning("sample %s: %d depth pixels beyond %.3f m written as 0 (no reading)", key,
                    int(far.sum()), _U16 * depth_scale / 1000.0)
        d = np.where(far, np.nan, d)
    return image_io.encode_depth_png(d, depth_scale / 1000.0, key)


class _Scene:
    def __init__(self, folder: Path):
        self.folder = folder
        self.camera: dict[str, dict] = {}
        self.gt: dict[str, list] = {}
        self.gt_info: dict[str, list] = {}
        self.keys: dict[str, str] = {}

    def flush(self) -> None:
        for name, doc in (("scene_camera", self.camera), ("scene_gt", self.gt),
                          ("scene_gt_info", self.gt_info), ("sample_keys", self.keys)):
            atomic_write_text(self.folder / f"{name}.json", bop_json(round_floats(doc, 9)))


def _gt_entries(sample: Sample, objects: _Objects, parts: bool):
    """(obj_id, T_cam_obj, visible mask, px_count_all, 3D points for bbox_obj) per BOP object."""
    for inst in sample.instances:
        m = sample.instance == inst["id"]
        key0 = (inst["model_id"], round(float(inst["scale"]), 9))
        if not parts:
            oid = objects.get(key0, lambda inst=inst: _whole_object(inst))
            pts = np.concatenate([np.asarray(p["bbox3d_cam"], float).reshape(-1, 3) for p in inst["parts"]]
                                 or [np.zeros((0, 3))])
            yield oid, np.asarray(inst["T_cam_model"], float), m, int(inst["pixels_all"]), pts
            continue
        for p in inst["parts"]:
            oid = objects.get((*key0, p["link"]), lambda inst=inst, p=p: _part_object(inst, p))
            yield (oid, np.asarray(p["T_cam_link"], float), m & (sample.part == p["part_id"]),
                   int(p["pixels_all"]), np.asarray(p["bbox3d_cam"], float))


def export_bop(dataset: str | Path, out: str | Path, *, parts: bool = False, split: str = "train",
               depth_scale: float = 1.0, scene_size: int = 1000, force: bool = False,
               progress: bool = False) -> dict:
    """Write the BOP export of a dataset folder (or shard) to ``out``; return counts.

    ``depth_scale``: millimetres per depth unit (BOP's meaning; 1.0 keeps our millimetres exactly,
    0.1 gives 0.1 mm steps up to 6.5 m). ``scene_size``: images per scene folder.
    """
    dataset = Path(dataset)
    if not (math.isfinite(depth_scale) and depth_scale > 0):
        raise InputError(f"depth_scale must be a positive number of mm per unit, got {depth_scale}")
    if scene_size < 1 or not split or "/" in split:
        raise InputError("scene_size must be >= 1 and split a plain folder name")
    info = {"format": "bop", "source": str(dataset), "parts": parts, "split": split,
            "depth_scale": depth_scale, "scene_size": scene_size}
    objects = _Objects()
    n_images = n_gt = 0
    with staged_output(out, force, info, dataset) as tmp:
        scene: _Scene | None = None
        for sample in samples_with_progress(dataset, progress, "export bop"):
            scene_id, im_id = divmod(n_images, scene_size)
            if im_id == 0:
                if scene is not None:
                    scene.flush()
                scene = _Scene(tmp / split / f"{scene_id:06d}")
            n_images += 1
            K = np.asarray(sample.labels["K"], float)
            sid = str(im_id)
            scene.keys[sid] = sample.key
            scene.camera[sid] = {"cam_K": K.reshape(-1).tolist(), "depth_scale": depth_scale}
            atomic_write_bytes(scene.folder / "rgb" / f"{im_id:06d}.png",
                               image_io.encode_color(sample.rgb, ".png", sample.key))
            atomic_write_bytes(scene.folder / "depth" / f"{im_id:06d}.png",
                               _depth_units(sample.depth, depth_scale, sample.key))
            valid = np.isfinite(sample.depth)
            gts, infos = [], []
            for gt_id, (oid, T, mask, px_all, pts) in enumerate(_gt_entries(sample, objects, parts)):
                atomic_write_bytes(scene.folder / "mask_visib" / f"{im_id:06d}_{gt_id:06d}.png",
                                   encode_mask_png(mask))
                gts.append({"obj_id": oid, "cam_R_m2c": T[:3, :3].reshape(-1).tolist(),
                            "cam_t_m2c": (T[:3, 3] * 1000.0).tolist()})
                visib = int(mask.sum())
                infos.append({"bbox_obj": projected_box(K, pts), "bbox_visib": _xywh(mask),
                              "px_count_all": px_all, "px_count_visib": visib,
                              "px_count_valid": int((mask & valid).sum()) + max(px_all - visib, 0),
                              "visib_fract": visib / px_all if px_all > 0 else 0.0})
            n_gt += len(gts)
            scene.gt[sid], scene.gt_info[sid] = gts, infos
        if scene is None:
            raise InputError("the dataset has no samples", dataset)
        scene.flush()
        for name, doc in (("models_info", round_floats(objects.models, 6)),
                          ("objects", round_floats(objects.info, 9))):
            atomic_write_text(tmp / f"{name}.json", bop_json(doc))
    counts = {"images": n_images, "scenes": (n_images - 1) // scene_size + 1, "gt": n_gt,
              "objects": len(objects.ids)}
    log.info("BOP export %s: %s", out, counts)
    return counts
