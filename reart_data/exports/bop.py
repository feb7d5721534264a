"""BOP export (the BOP challenge's scene-folder format): poses in millimetres, models, masks.

A BOP "object" is a rigid mesh of a fixed size (its renderers, ``calc_gt_info`` and the pose
metrics read ``models/obj_XXXXXX.ply`` and draw it at ``cam_R_m2c``, ``cam_t_m2c``; a scale has no
place there). So an object is one library model at one size, the size being the rest-state box
diagonal in whole millimetres (``size_mm``); with ``parts`` one link of it. The id is stable, read
from the model library and not from the data: ``obj_id = model_number * 10**6 + part_id * 10**4 +
size_mm`` (``model_number`` the model's position in the library sorted by id, from 1; ``part_id`` 0
for the whole object). The PLY is the model at exactly ``size_mm`` (vertices x ``scale_ply`` x
1000, with ``scale_ply = size_mm / 1000 / diagonal``); an instance's own scale differs from it by
less than 0.5 mm over the diagonal and is kept, exact, in ``scene_gt_reart.json``. Whole objects
are meshed at the rest state (rigid only there: use ``parts`` for articulated poses).

Distractors (the samples' rigid ``distractors``) are objects too, numbered from the distractor
library (sorted by id, from 1): ``obj_id = distractor_number * 10**7 + 99 * 10**5 + size code``
(part slot 99, which no articulated part uses), posed by ``T_cam_model``, with ``"kind":
"distractor"`` and category ``distractor`` in ``objects.json`` and ``"kind": "distractor"`` in
``scene_gt_reart.json``; ``include_distractors=False`` leaves them out (no gt, no mask).

Layout: ``OUT/models/obj_XXXXXX.ply`` (mm, binary PLY with normals), ``models_info.json``
(diameter = largest vertex distance, min / size of the vertex box, mm), ``objects.json`` (obj_id ->
model, link, size), and ``OUT/<split>/<scene:06d>/`` with ``scene_camera.json``, ``scene_gt.json``,
``scene_gt_info.json`` (BOP's ``calc_gt_info`` definitions, from the samples' amodal masks),
``scene_gt_reart.json`` (per gt: instance id, model id, link, exact scale), ``sample_keys.json``,
``rgb/``, ``depth/`` (uint16, ``value * depth_scale`` = mm, 0 = no reading), ``mask/`` (full
silhouettes) and ``mask_visib/`` (visible pixels), 8-bit 255 / 0. ``docs/exports.md`` has it all.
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
from ..library import ModelEntry, load_library
from ..rle import rle_decode
from ..shards import load_manifest
from . import samples_with_progress, staged_output

log = logging.getLogger(__name__)

_U16 = 65535
SIZE_STEP_MM = 0.1  # object sizes (rest diagonals) are binned to this: part of the obj_id
DISTRACTOR_SLOT = 99  # the part slot of distractor obj_ids (articulated part ids stay below it)


def bop_box(x0: int, y0: int, x1: int, y1: int) -> list[int]:
    """BOP's ``[x, y, w, h]`` of pixels ``x0..x1-1``, ``y0..y1-1`` (``misc.calc_2d_bbox``: ``w`` is
    ``x_max - x_min`` of the pixels, one less than their number)."""
    return [int(x0), int(y0), int(x1 - 1 - x0), int(y1 - 1 - y0)]


def mask_box(mask: np.ndarray) -> list[int]:
    """BOP ``[x, y, w, h]`` of a mask's pixels, ``[-1, -1, -1, -1]`` if it is empty."""
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return [-1, -1, -1, -1]
    return bop_box(xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)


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


def write_ply(path: Path, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray) -> None:
    """A binary little-endian PLY (float x y z nx ny nz; uchar-int face lists), as BOP's loaders read."""
    n, m = len(vertices), len(faces)
    header = ("ply\nformat binary_little_endian 1.0\ncomment reart-data BOP model, millimetres\n"
              f"element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
              "property float nx\nproperty float ny\nproperty float nz\n"
              f"element face {m}\nproperty list uchar int vertex_indices\nend_header\n").encode("ascii")
    v = np.empty(n, dtype=[("p", "<f4", 3), ("n", "<f4", 3)])
    v["p"], v["n"] = vertices, normals
    f = np.empty(m, dtype=[("k", "u1"), ("i", "<i4", 3)])
    f["k"], f["i"] = 3, faces
    atomic_write_bytes(path, header + v.tobytes() + f.tobytes())


def diameter(points: np.ndarray) -> float:
    """The largest distance between two points (BOP's ``calc_pts_diameter``), over the convex hull."""
    from scipy.spatial import ConvexHull, QhullError
    from scipy.spatial.distance import pdist

    p = np.asarray(points, np.float64)
    try:
        p = p[ConvexHull(p).vertices]
    except (QhullError, ValueError):  # flat or tiny: every point
        pass
    return float(pdist(p).max()) if len(p) > 1 else 0.0


class _Objects:
    """Stable obj_ids from the library (see the module docstring) and the per-object files."""

    def __init__(self, library: list[ModelEntry], out: Path, distractors=None):
        self.number = {e.id: i for i, e in enumerate(library, 1)}
        self.entries = {e.id: e for e in library}
        self.distractors = distractors  # () -> the distractor library's ModelEntry list, loaded on first use
        self.d_entries: dict[str, ModelEntry] | None = None
        self.out = out
        self.models: dict[tuple[str, str], object] = {}
        self.info: dict[int, dict] = {}
        self.objects: dict[int, dict] = {}

    def model(self, model_id: str, kind: str = "articulated"):
        from ..model import ArticulatedModel

        key = (kind, model_id)
        if key not in self.models:
            entries = self.entries if kind == "articulated" else self.d_entries
            self.models[key] = ArticulatedModel.from_urdf(entries[model_id].urdf)
        return self.models[key]

    def get_distractor(self, d: dict) -> int:
        """The obj_id of a distractor label entry (see the module docstring); writes its PLY once."""
        if self.d_entries is None:
            if self.distractors is None:
                raise InputError("the samples hold distractors but the dataset names no distractor library: "
                                 "pass --distractor-library DIR, or --no-distractors")
            self.d_entries = {e.id: e for e in self.distractors()}
        mid = d["model_id"]
        if mid not in self.d_entries:
            raise InputError(f"distractor {mid!r} is not in the distractor library (pass the one the data was "
                             "made from)")
        number = sorted(self.d_entries).index(mid) + 1
        size = int(round(float(d["size_m"]) * 1000.0 / SIZE_STEP_MM))
        if not 1 <= size < 10**5:
            raise InputError(f"distractor {mid}: size {size * SIZE_STEP_MM:.1f} mm outside the obj_id scheme")
        oid = number * 10**7 + DISTRACTOR_SLOT * 10**5 + size
        if oid not in self.objects:
            diag = float(self.model(mid, "distractor").object_norm.diagonal)
            self._write(oid, mid, None, size * SIZE_STEP_MM / 1000.0 / diag, size * SIZE_STEP_MM, "distractor")
            self.objects[oid] |= {"model_number": number, "category": "distractor", "kind": "distractor"}
        return oid

    def get(self, inst: dict, part: dict | None) -> int:
        """The obj_id of an instance (``part`` None) or of one of its parts; writes its PLY once."""
        mid = inst["model_id"]
        if mid not in self.number:
            raise InputError(f"model {mid!r} is not in the model library (pass the library it was made from)")
        diag = float(inst["naocs"]["diagonal"])
        size = int(round(float(inst["scale"]) * diag * 1000.0 / SIZE_STEP_MM))  # in SIZE_STEP_MM
        part_id = 0 if part is None else int(part["part_id"])
        if not (1 <= size < 10**5 and part_id < DISTRACTOR_SLOT):
            raise InputError(f"model {mid}: size {size * SIZE_STEP_MM:.1f} mm or part id {part_id} outside the "
                             f"obj_id scheme (0.1 mm .. 10 m, part ids < {DISTRACTOR_SLOT})")
        oid = self.number[mid] * 10**7 + part_id * 10**5 + size
        if oid not in self.objects:
            self._write(oid, mid, part, size * SIZE_STEP_MM / 1000.0 / diag, size * SIZE_STEP_MM)
            self.objects[oid]["category"] = inst["category"]
        return oid

    def _write(self, oid: int, model_id: str, part: dict | None, scale: float, size_mm: float,
               kind: str = "articulated") -> None:
        import trimesh

        model = self.model(model_id, kind)
        links = model.parts if part is None else (part["link"],)
        meshes = []
        for link in links:
            T = model.rest_poses[link] if part is None else np.eye(4)  # model units
            for m in model.links[link].meshes:
                mm = m.copy()
                mm.apply_transform(T)
                meshes.append(mm)
        mesh = trimesh.util.concatenate(meshes)
        mesh.apply_scale(scale * 1000.0)
        v = np.asarray(mesh.vertices, np.float64)
        write_ply(self.out / "models" / f"obj_{oid:06d}.ply", v, np.asarray(mesh.faces), mesh.vertex_normals)
        lo, hi = v.min(axis=0), v.max(axis=0)
        self.info[oid] = {"diameter": diameter(v), "min_x": lo[0], "min_y": lo[1], "min_z": lo[2],
                          "size_x": hi[0] - lo[0], "size_y": hi[1] - lo[1], "size_z": hi[2] - lo[2]}
        self.objects[oid] = {"model_id": model_id, "model_number": self.number.get(model_id),
                             "size_mm": round(size_mm, 1),
                             "scale": scale, "link": None if part is None else part["link"],
                             "part_id": None if part is None else part["part_id"],
                             "part_name": None if part is None else part["name"],
                             "frame": "model (root link)" if part is None else "link",
                             "file": f"models/obj_{oid:06d}.ply"}


def _depth_units(depth_m: np.ndarray, depth_scale: float, key: str) -> tuple[bytes, np.ndarray]:
    """uint16 PNG with ``value * depth_scale`` = mm, depths beyond the range 0 (logged); and the
    pixels with a reading in it."""
    d = np.asarray(depth_m, np.float64)
    far = np.isfinite(d) & (d * 1000.0 / depth_scale > _U16 + 0.49)
    if far.any():
        log.warning("sample %s: %d depth pixels beyond %.3f m written as 0 (no reading)", key,
                    int(far.sum()), _U16 * depth_scale / 1000.0)
        d = np.where(far, np.nan, d)
    return image_io.encode_depth_png(d, depth_scale / 1000.0, key), np.isfinite(d) & (d > 0)


class _Scene:
    def __init__(self, folder: Path):
        self.folder = folder
        self.camera: dict[str, dict] = {}
        self.gt: dict[str, list] = {}
        self.gt_info: dict[str, list] = {}
        self.keys: dict[str, str] = {}
        self.reart: dict[str, list] = {}

    def flush(self) -> None:
        for name, doc in (("scene_camera", self.camera), ("scene_gt", self.gt),
                          ("scene_gt_info", self.gt_info), ("sample_keys", self.keys),
                          ("scene_gt_reart", self.reart)):
            atomic_write_text(self.folder / f"{name}.json", bop_json(round_floats(doc, 9)))


def _gt_entries(sample: Sample, objects: _Objects, parts: bool, distractors: bool = True):
    """Per BOP object of a sample: (obj_id, T_cam_obj, visible mask, label entry, instance, part);
    the distractors (whole, rigid) after the instances when ``distractors``."""
    for inst in sample.instances:
        if "mask_all" not in inst:
            raise InputError(f"sample {sample.key} has no amodal masks (made before they were stored): "
                             "regenerate the dataset for a BOP export")
        m = sample.instance == inst["id"]
        if not parts:
            yield objects.get(inst, None), np.asarray(inst["T_cam_model"], float), m, inst, inst, None
            continue
        for p in inst["parts"]:
            yield (objects.get(inst, p), np.asarray(p["T_cam_link"], float), m & (sample.part == p["part_id"]),
                   p, inst, p)
    for d in sample.distractors if distractors else ():
        yield objects.get_distractor(d), np.asarray(d["T_cam_model"], float), sample.instance == d["id"], d, d, None


def gt_info(entry: dict, visible: np.ndarray, valid: np.ndarray) -> dict:
    """One ``scene_gt_info`` record as BOP's ``calc_gt_info`` defines it, from a label entry's amodal
    fields (``mask_all``, ``pixels_truncated``, ``bbox_all``), the visible mask and the depth pixels
    with a reading."""
    full = rle_decode(entry["mask_all"])
    px_all = int(full.sum()) + int(entry.get("pixels_truncated", 0))
    px_visib = int(visible.sum())
    box = entry.get("bbox_all")
    return {"bbox_obj": bop_box(*box) if px_visib > 0 and box else [-1, -1, -1, -1],
            "bbox_visib": mask_box(visible), "px_count_all": px_all,
            "px_count_valid": int((full & valid).sum()), "px_count_visib": px_visib,
            "visib_fract": px_visib / px_all if px_all > 0 else 0.0}


def library_of(dataset: Path, library: str | Path | None) -> tuple[Path, list[ModelEntry]]:
    """The model library of a dataset: ``library`` or the one its manifest names, and its models."""
    if library is None:
        lib = load_manifest(dataset).get("models", {}).get("library") if dataset.is_dir() else None
        if not lib:
            raise InputError("the dataset does not name its model library: pass --library DIR", dataset)
        library = lib
    if not Path(library).is_dir():
        raise InputError("model library not found (pass --library DIR to point at it)", Path(library))
    return Path(library).resolve(), load_library(library)


def distractor_entries(dataset: Path, library: str | Path | None):
    """A loader of the distractor library of a dataset (``library``, else the one its manifest's
    config names), or None when there is none (an error only if a sample holds distractors)."""
    if library is None and Path(dataset).is_dir():
        library = (load_manifest(dataset).get("config", {}).get("distractors") or {}).get("library") or None
    if library is None:
        return None

    def load() -> list[ModelEntry]:
        from ..distractors import load_distractors

        return [e.model_entry() for e in load_distractors(library)]

    return load


def export_bop(dataset: str | Path, out: str | Path, *, parts: bool = False, split: str = "train",
               depth_scale: float = 1.0, scene_size: int = 1000, library: str | Path | None = None,
               include_distractors: bool = True, distractor_library: str | Path | None = None,
               force: bool = False, progress: bool = False) -> dict:
    """Write the BOP export of a dataset folder (or shard) to ``out``; return counts.

    ``depth_scale``: millimetres per depth unit (BOP's meaning; 1.0 keeps our millimetres exactly,
    0.1 gives 0.1 mm steps up to 6.5 m). ``scene_size``: images per scene folder. ``library``: the
    model library the data was made from (default: the one the manifest names).
    ``include_distractors``: the samples' distractors are objects too (module docstring), from
    ``distractor_library`` (default: the one the manifest's config names); False leaves them out.
    """
    dataset = Path(dataset)
    if not (math.isfinite(depth_scale) and depth_scale > 0):
        raise InputError(f"depth_scale must be a positive number of mm per unit, got {depth_scale}")
    if scene_size < 1 or not split or "/" in split:
        raise InputError("scene_size must be >= 1 and split a plain folder name")
    lib, entries = library_of(dataset, library)
    info = {"format": "bop", "source": str(dataset), "parts": parts, "split": split,
            "depth_scale": depth_scale, "scene_size": scene_size, "library": str(lib),
            "distractors": include_distractors}
    n_images = n_gt = n_dis = 0
    with staged_output(out, force, info, dataset) as tmp:
        objects = _Objects(entries, tmp, distractor_entries(dataset, distractor_library))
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
            depth_png, valid = _depth_units(sample.depth, depth_scale, sample.key)
            atomic_write_bytes(scene.folder / "depth" / f"{im_id:06d}.png", depth_png)
            gts, infos, extra = [], [], []
            gt_rows = _gt_entries(sample, objects, parts, include_distractors)
            for gt_id, (oid, T, mask, entry, inst, part) in enumerate(gt_rows):
                name = f"{im_id:06d}_{gt_id:06d}.png"
                atomic_write_bytes(scene.folder / "mask_visib" / name, encode_mask_png(mask))
                atomic_write_bytes(scene.folder / "mask" / name, encode_mask_png(rle_decode(entry["mask_all"])))
                gts.append({"obj_id": oid, "cam_R_m2c": T[:3, :3].reshape(-1).tolist(),
                            "cam_t_m2c": (T[:3, 3] * 1000.0).tolist()})
                infos.append(gt_info(entry, mask, valid))
                extra.append({"instance_id": inst["id"], "model_id": inst["model_id"],
                              "link": None if part is None else part["link"], "scale": float(inst["scale"])})
                if inst.get("kind") == "distractor":
                    extra[-1]["kind"] = "distractor"
                    n_dis += 1
            scene.reart[sid] = extra
            n_gt += len(gts)
            scene.gt[sid], scene.gt_info[sid] = gts, infos
        if scene is None:
            raise InputError("the dataset has no samples", dataset)
        scene.flush()
        for name, doc in (("models_info", round_floats(dict(sorted(objects.info.items())), 6)),
                          ("objects", round_floats(dict(sorted(objects.objects.items())), 9))):
            atomic_write_text(tmp / f"{name}.json", bop_json(doc))
    counts = {"images": n_images, "scenes": (n_images - 1) // scene_size + 1, "gt": n_gt,
              "objects": len(objects.objects)} | ({"distractors": n_dis} if n_dis else {})
    log.info("BOP export %s: %s", out, counts)
    return counts
