"""Labelled real frames as samples in the shard format of ``docs/labels.md``.

Per frame: the real colour and depth as they are (``depth_sensor_model`` false: nothing rendered
enters the depth), the posed model rendered with the core renderer, and a rendered pixel labelled
(instance, part, NOCS) where the real depth does not hide it: visible unless the real surface is
nearer than the model's by more than ``margin_m`` (1 cm, the compositing rule of generated data);
visible where the real depth has no reading. Amodal masks are the model's silhouettes drawn alone.
The label document holds every field of a generated sample (poses, NOCS and NAOCS poses, joints,
3D boxes, masks) plus ``real``: the fit (residual, inlier share, flags) and the frame it came from;
with several objects (instance ids 1, 2, ... in the order of ``--model``; rendered together, so
they occlude each other) ``real.fit`` and ``real.flags`` are the first object's and
``real.instances`` holds every object's.
Fields that belong to generated scenes only hold neutral values (``seed`` 0, ``lights`` [],
``tries`` 0, ``desk_plane`` null).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..frame import RGBDFrame
from ..io import atomic_folder, atomic_write_text
from ..labels import SCHEMA, Sample, T_cam_nocs, box_2d, box_corners_cam, nocs_pose, round_floats, scale_T
from ..library import load_library
from ..render import Silhouette
from ..rle import rle_encode
from ..shards import save_manifest, sha256_file, shard_name, write_shard
from ..transforms import apply, apply_rotation
from .fit import ModelFitter
from .propagate import FrameLabel

log = logging.getLogger(__name__)

TRACK_JSON = "track.json"
SHARD_SIZE = 100


@dataclass(frozen=True)
class ModelRef:
    """Where a model package sits in a model library: the exports find it by ``model_id``."""

    library: Path
    model_id: str
    category: str
    urdf: Path


def model_ref(urdf: str | Path) -> ModelRef:
    """The library entry of a model package (its URDF, or its folder): the nearest folder above
    it (up to three levels) whose ``index.json`` lists this URDF, else the package's parent folder
    scanned as a library (``*/*.urdf``, the id the package folder's name)."""
    urdf = Path(urdf)
    if urdf.is_dir():
        found = sorted(urdf.glob("*.urdf"))
        if len(found) != 1:
            raise InputError(f"a model package folder holds one URDF, found {len(found)}", urdf)
        urdf = found[0]
    if not urdf.is_file():
        raise InputError("model URDF does not exist", urdf)
    urdf = urdf.resolve()
    indexed = [lib for lib in list(urdf.parents)[1:4] if (lib / "index.json").is_file()]
    for lib in [*indexed, urdf.parent.parent]:
        try:
            entries = load_library(lib)
        except InputError:
            continue
        for e in entries:
            if Path(e.urdf).resolve() == urdf:
                return ModelRef(lib, e.id, e.category, urdf)
    raise InputError("no model library holds this URDF (put the package in a folder of packages)", urdf)


def _amodal_fields(sil: Silhouette) -> dict:
    return {"mask_all": rle_encode(sil.mask), "pixels_all": int(sil.mask.sum()),
            "pixels_truncated": int(sil.truncated), "bbox_all": None if sil.box is None else list(sil.box)}


@dataclass(frozen=True)
class Tracked:
    """One labelled object of a run: its fitter, its library entry and its per-frame labels."""

    fitter: ModelFitter
    ref: ModelRef
    labels: Sequence[FrameLabel]


def _whole(renderer, items, sils: dict) -> Silhouette:
    """The instance's amodal silhouette: the union of its parts' (a native pass when truncated)."""
    if any(x.truncated for x in sils.values()):
        return renderer.silhouettes([items])[0]
    boxes = [x.box for x in sils.values() if x.box is not None]
    box = None if not boxes else (min(b[0] for b in boxes), min(b[1] for b in boxes),
                                  max(b[2] for b in boxes), max(b[3] for b in boxes))
    return Silhouette(np.logical_or.reduce([x.mask for x in sils.values()]), 0, box)


def _entry(fitter: ModelFitter, label: FrameLabel, ref: ModelRef, iid: int, items, instance, part,
           renderer) -> dict:
    """The label entry of one instance (every field of a generated sample's instance)."""
    model, s = fitter.model, fitter.m_per_unit
    T_cm, q = label.fit.T_cam_model, label.fit.q
    groups = {pid: [it for it in items if it.part_id == pid] for pid in dict.fromkeys(it.part_id for it in items)}
    sils = dict(zip(groups, renderer.silhouettes(list(groups.values())), strict=True))
    whole = _whole(renderer, items, sils)
    links = fitter.T_cam_link(T_cm, q)
    m_vis = instance == iid
    n_vis, n_all = int(m_vis.sum()), int(whole.mask.sum())
    n_whole = n_all + whole.truncated
    onorm = model.object_norm
    entry = {
        "id": iid, "model_id": ref.model_id, "category": ref.category, "scale": s,
        "T_cam_model": T_cm.tolist(), "T_cam_link": {n: T.tolist() for n, T in links.items()},
        "naocs": {"center": onorm.center.tolist(), "diagonal": onorm.diagonal, "extents": onorm.extents.tolist(),
                  "units": "model"},
        "naocs_pose": nocs_pose(T_cam_nocs(T_cm, s, onorm.T_nocs_frame)),
        "bbox_visible": box_2d(m_vis), "pixels_visible": n_vis, **_amodal_fields(whole),
        "visibility": n_vis / n_whole if n_whole else 0.0, "parts": [], "joints": [],
    }
    empty = Silhouette(np.zeros(m_vis.shape, bool))
    for link in model.parts:
        pid = model.part_ids[link]
        norm = model.part_norms[link]
        T = T_cam_nocs(links[link], s, model.T_nocs_link(link))
        entry["parts"].append({
            "part_id": pid, "link": link, "name": link, "T_cam_link": links[link].tolist(),
            "nocs": {"center": norm.center.tolist(), "diagonal": norm.diagonal, "extents": norm.extents.tolist(),
                     "units": "model"},
            "nocs_pose": nocs_pose(T), "bbox3d_cam": box_corners_cam(T, norm.extents / norm.diagonal).tolist(),
            "pixels_visible": int((m_vis & (part == pid)).sum()), **_amodal_fields(sils.get(pid, empty)),
        })
    states = model.joint_states(q)
    rest = model.joint_states(model.rest_state())
    poses_q, poses_rest = model.link_poses(q), model.rest_poses
    for name, joint in model.joints.items():
        T_model_joint = poses_q[joint.parent] @ joint.T_parent_joint
        origin_m, axis_m = T_model_joint[:3, 3] * s, T_model_joint[:3, :3] @ joint.axis
        unit = s if joint.type == "prismatic" else 1.0
        T_pc_rest = np.linalg.inv(poses_rest[joint.parent]) @ poses_rest[joint.child]
        entry["joints"].append({
            "name": name, "type": joint.type, "parent": joint.parent, "child": joint.child,
            "axis_model": axis_m.tolist(), "origin_model": origin_m.tolist(),
            "axis_cam": apply_rotation(T_cm, axis_m).tolist(), "origin_cam": apply(T_cm, origin_m).tolist(),
            "state": states.get(name, 0.0) * unit, "rest_state": rest.get(name, 0.0) * unit,
            "lower": None if joint.lower is None else joint.lower * unit,
            "upper": None if joint.upper is None else joint.upper * unit,
            "T_parent_child_rest": scale_T(T_pc_rest, s).tolist(),
        })
    return entry


def make_sample(frame: RGBDFrame, objects: Sequence[tuple[ModelFitter, FrameLabel, ModelRef]], index: int,
                margin_m: float = 0.01) -> Sample:
    """One sample of a labelled frame with its objects (instance ids 1, 2, ... in that order; they
    occlude each other as rendered together; see the module docstring)."""
    K = frame.intrinsics
    renderer = objects[0][0].renderer(K)
    per = [fitter.items(label.fit.T_cam_model, label.fit.q, instance_id=i)
           for i, (fitter, label, _) in enumerate(objects, start=1)]
    out = renderer.render([it for items in per for it in items])
    drawn = np.isfinite(out.depth)
    with np.errstate(invalid="ignore"):
        visible = drawn & (~np.isfinite(frame.depth) | (out.depth <= frame.depth + margin_m))
    instance = np.where(visible, out.instance_id, 0).astype(np.uint16)
    part = np.where(visible, out.part_id, 0).astype(np.uint16)
    nocs = np.where(visible[..., None], out.nocs, np.nan).astype(np.float32)
    entries = [_entry(fitter, label, ref, i, items, instance, part, renderer)
               for i, ((fitter, label, ref), items) in enumerate(zip(objects, per, strict=True), start=1)]
    first = objects[0][1]
    key = f"{index:08d}"
    doc = {
        "schema": SCHEMA, "key": key, "sample_index": index, "seed": 0,
        "image": {"width": K.width, "height": K.height}, "K": K.K.tolist(), "depth_scale": 0.001,
        "background": {"id": frame.name, "source": frame.source}, "desk_plane": None,
        "lights": [], "ambient": [0.0, 0.0, 0.0], "tries": 0, "depth_sensor_model": False,
        "real": {"frame_index": first.index, "frame": frame.name, "fit": first.fit.summary(),
                 "flags": first.flags, "T_first_cam": first.T_anchor_cam.tolist(),
                 "instances": [{"id": i, "model_id": ref.model_id, "fit": label.fit.summary(), "flags": label.flags}
                               for i, (_, label, ref) in enumerate(objects, start=1)]},
        "instances": entries,
    }
    return Sample(key, frame.color, frame.depth, instance, part, nocs, doc)


def write_labels(out: str | Path, frames: Sequence[RGBDFrame], objects: Sequence[Tracked], info: dict,
                 keep_poor: bool = False, force: bool = False) -> dict:
    """Write the kept frames (every object's fit good, or ``keep_poor``) as a dataset folder ``out``
    (shards, ``manifest.json``, and ``track.json``: every frame's fits and flags, kept or not). The
    objects' packages must sit in one model library (the exports find them there). The folder
    appears whole or not at all; an existing non-empty ``out`` is refused unless ``force``.
    Returns the manifest."""
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not force:
        raise InputError("exists and is not empty (pass --force to replace it)", out)
    libraries = {o.ref.library.resolve() for o in objects}
    if len(libraries) > 1:
        raise InputError(f"the models sit in {len(libraries)} model libraries: put their packages in one "
                         "(the labels name them by model_id in one library)", objects[1].ref.urdf)
    n_frames = len(objects[0].labels)
    kept = [k for k in range(n_frames) if keep_poor or all(o.labels[k].kept for o in objects)]
    if not kept:
        raise InputError("no frame has a fit good enough to keep (see the residuals above); nothing written",
                         out)
    with atomic_folder(out) as tmp:
        entries = []
        for i in range(0, len(kept), SHARD_SIZE):
            chunk = kept[i:i + SHARD_SIZE]
            samples = (make_sample(frames[k], [(o.fitter, o.labels[k], o.ref) for o in objects], i + j)
                       for j, k in enumerate(chunk))
            e = write_shard(tmp / shard_name(i // SHARD_SIZE), samples)
            entries.append({"name": e["name"], "samples": e["samples"], "first_key": e["keys"][0],
                            "last_key": e["keys"][-1], "bytes": e["bytes"],
                            "sha256": sha256_file(tmp / e["name"])})
        per_category: dict[str, int] = {}
        for o in objects:
            per_category[o.ref.category] = per_category.get(o.ref.category, 0) + len(kept)
        manifest = {
            "kind": "real", "track": info,
            "models": {"library": str(objects[0].ref.library),
                       "categories": {o.ref.model_id: o.ref.category for o in objects}},
            "counts": {"samples": len(kept), "shards": len(entries), "instances": len(kept) * len(objects),
                       "instances_per_category": per_category,
                       "frames": n_frames, "left_out": n_frames - len(kept)},
            "shards": entries,
        }
        save_manifest(tmp, manifest)
        track = {"info": info, "frames": [lab.summary() for lab in objects[0].labels],   # the first object's
                 "objects": [{"id": i, "model_id": o.ref.model_id, "frames": [lab.summary() for lab in o.labels]}
                             for i, o in enumerate(objects, start=1)],
                 "kept": kept}
        atomic_write_text(tmp / TRACK_JSON, json.dumps(round_floats(track), indent=1, sort_keys=True) + "\n")
    return manifest
