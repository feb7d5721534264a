"""Per-instance training samples for ReArtNOCS, read from reart-data shards.

One *instance sample* is the crop of a 2D box around one object instance, turned into a coloured
point cloud of ``M`` points with per-point labels. Frames and units:

- ``xyz`` (M, 3) float32: camera frame (OpenCV: x right, y down, z forward), metres. A pixel
  ``(u, v)`` with depth ``z`` back-projects to ``((u - cx) z / fx, (v - cy) z / fy, z)``.
- ``feat`` (M, 6) float32: the network input, ``R_in_cam (xyz - center) / radius`` (unitless,
  inside the unit ball) then ``rgb / 255``. ``center`` (3,) metres is the cloud's centroid,
  ``radius`` (m) its largest distance from the centroid. ``R_in_cam`` (3, 3) (returned as
  ``R_in``) turns camera directions into the *input frame* (:func:`input_rotation`): the camera
  frame itself (``frame="camera"``), or the gravity-aligned desk frame (``frame="desk"``: z up
  along the labels' ``desk_plane`` normal, x the camera's x axis laid onto the desk, y = z x x),
  so that the network sees every object upright whatever the camera's tilt and roll.
  ``up`` (3,) float32: the desk's unit normal turned towards the camera (:func:`desk_up`), camera
  frame, whatever the input frame; zeros when the labels have no ``desk_plane``. ``edge`` (3,)
  float32: the horizontal direction of the vertical faces seen in the box (:func:`edge_yaw`,
  modulo 90 deg), camera frame; zeros without a desk plane.
- ``seg`` (M,) int64: the part label. **0 = background** (desk, other objects, other instances in
  the box, rigid distractors: the labels' ``distractors`` are never training targets, their
  pixels are background points and occluders); **k = 1..K = the part id of the model**, i.e.
  the (k-1)-th part in the model's part order (``ArticulatedModel.parts``: links with geometry
  in depth-first tree order, the ``part`` map of the shards). ``K`` (``max_parts``) is the
  largest part count the network handles; an instance whose model has more parts is skipped with
  a warning. Class k therefore means "part k of whatever model this is": class-aware heads are
  indexed by it.
- ``nocs`` (M, 3) float32: the part's NPCS (per-part NOCS, ``docs/conventions.md``) of each
  foreground point, in ``[0, 1]``; zeros on background.
- Joint labels, one joint per part (the paper's one-to-one assumption): part k's joint is the
  URDF joint whose child is part k's link (the root part: none, taken as *fixed* to the world).
  ``jtype`` (M,) int64 per point: :data:`JOINT_CLASSES` ``0 fixed, 1 prismatic, 2 revolute``
  (continuous joints count as revolute). Joint geometry is expressed in **the part's own NPCS**
  (its canonical space; every part's NPCS has the orientation of the model frame at rest, so a
  direction means the same in the NPCS of the parent and of the child):

  * ``axis`` (M, 3): the unit joint axis (URDF sign) for revolute and prismatic parts, zero for
    fixed parts;
  * ``loc`` (M, 3): for revolute parts the displacement, in NPCS units, from the point's NOCS
    coordinate to its orthogonal projection on the joint axis line (A-NCSH's per-point
    "heatmap x unit vector" in one vector); each point then *votes* ``nocs + loc``, a point on the
    axis line, and the joint location is the mean vote. Zero for prismatic and fixed parts (a
    prismatic joint has a direction but no location).

  Per instance the same joint labels are also given per class: ``part_jtype`` (K+1,),
  ``part_axis`` (K+1, 3), ``part_pivot`` (K+1, 3) (a point on the revolute axis, in the part's NPCS),
  ``part_parent`` (K+1,) (the nearest ancestor part, 0 for none) and ``part_valid`` (K+1,) bool.
- Ground truth for pose evaluation: ``gt_R`` (K+1, 3, 3), ``gt_t`` (K+1, 3) metres, ``gt_s``
  (K+1,) metres per NOCS unit (the labels' ``nocs_pose``: ``p_cam = s R p' + t``) and
  ``gt_extents`` (K+1, 3) the part's tight box in NOCS units.

Boxes are ``[x0, y0, x1, y1]`` pixels, max exclusive. In training the ground-truth
``bbox_visible`` is jittered (:func:`jitter_box`), standing in for the paper's RetinaNet; at test
time a detector's box can be passed instead.
"""

from __future__ import annotations

import logging
import tarfile
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reart_data.labels import Sample
from reart_data.shards import iter_samples, load_manifest, read_shard, shard_paths

log = logging.getLogger(__name__)

JOINT_CLASSES = ("fixed", "prismatic", "revolute")
JOINT_CLASS = {"fixed": 0, "prismatic": 1, "revolute": 2, "continuous": 2}


@dataclass
class CropParams:
    """How an instance becomes a point cloud.

    ``num_points`` M; ``max_parts`` K; ``jitter`` the box jitter as a fraction of the box size
    (0 = the box as given); ``min_points`` the fewest finite-depth pixels of the instance itself
    in the box for the instance to be used; ``max_depth_m`` drops farther pixels (0 = keep all);
    ``frame`` the input frame of ``feat``, ``"camera"`` or ``"desk"`` (:func:`input_rotation`).
    """

    num_points: int = 1024
    max_parts: int = 8
    jitter: float = 0.0
    min_points: int = 64
    max_depth_m: float = 0.0
    frame: str = "camera"


INPUT_FRAMES = ("camera", "desk")


def desk_up(labels: dict) -> np.ndarray | None:
    """The unit normal of ``labels["desk_plane"]`` turned towards the camera (up), camera frame;
    None without a desk plane."""
    plane = labels.get("desk_plane")
    if not plane or plane.get("normal") is None:
        return None
    z = np.asarray(plane["normal"], float)
    z = z / np.linalg.norm(z)
    return -z if z[2] > 0 else z   # the camera looks along +z at the desk: up points back at it


def input_rotation(labels: dict, frame: str) -> np.ndarray:
    """``R_in_cam`` (3, 3): camera-frame directions to the network's input frame.

    ``"camera"``: the identity. ``"desk"``: rows are the desk frame's axes in the camera frame:
    z = the unit normal of ``labels["desk_plane"]`` turned towards the camera (up), x = the
    camera's x axis projected onto the desk (the camera's y axis when x is almost the normal),
    y = z x x (right-handed). A sample without a desk plane is refused (ValueError).
    """
    if frame == "camera":
        return np.eye(3)
    if frame != "desk":
        raise ValueError(f"unknown input frame {frame!r} (one of {', '.join(INPUT_FRAMES)})")
    z = desk_up(labels)
    if z is None:
        raise ValueError(f"sample {labels.get('key', '?')}: frame 'desk' needs the labels' desk_plane")
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = ref - (ref @ z) * z
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def edge_yaw(depth: np.ndarray, x0: int, y0: int, K: np.ndarray, R_desk_cam: np.ndarray, step: int = 2) -> float:
    """The turn about the desk normal (radians, in ``[-pi/4, pi/4)``) that lines the desk frame's x
    axis up with the dominant direction of the vertical faces seen in a depth crop, modulo 90 deg.

    ``depth`` (h, w) metres (0 or NaN: no reading) is the crop of the image whose top-left pixel is
    ``(x0, y0)``; ``K`` (3, 3) the intrinsics; ``R_desk_cam`` the desk frame (:func:`input_rotation`).
    Surface normals come from central differences ``step`` pixels apart; each votes with its
    horizontal direction angle ``theta`` four times over (``exp(4 i theta)``: a cuboid's four side
    faces vote alike), weighted by the square of its horizontal part, so the desk and lids (normals
    up) hardly count and no threshold is needed. 0 when nothing votes.
    """
    h, w = depth.shape
    if h <= 2 * step or w <= 2 * step:
        return 0.0
    z = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan).astype(np.float64)
    u = np.arange(x0, x0 + w, dtype=np.float64)[None, :]
    v = np.arange(y0, y0 + h, dtype=np.float64)[:, None]
    P = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=-1) @ R_desk_cam.T
    dx = P[step:-step, 2 * step:] - P[step:-step, :-2 * step]
    dy = P[2 * step:, step:-step] - P[:-2 * step, step:-step]
    n = np.cross(dx, dy).reshape(-1, 3)
    n = n[np.isfinite(n).all(1)]
    norm = np.linalg.norm(n, axis=1)
    n = n[norm > 0] / norm[norm > 0, None]
    hx, hy = n[:, 0], n[:, 1]
    # (hx + i hy)^4 = |h|^4 exp(4 i theta); divided by |h|^2: weight |h|^2.
    c = hx + 1j * hy
    h2 = np.abs(c) ** 2
    keep = h2 > 0
    s = np.sum(c[keep] ** 4 / h2[keep])
    if abs(s) == 0:
        return 0.0
    yaw = float(np.angle(s)) / 4.0
    return yaw - np.pi / 2 if yaw >= np.pi / 4 else yaw


def jitter_box(box: Sequence[float], jitter: float, rng: np.random.Generator, width: int,
               height: int) -> list[int]:
    """A box ``[x0, y0, x1, y1]`` (pixels, max exclusive) with its centre shifted and its sides
    scaled by up to ``jitter`` of its size, clipped to the image, at least one pixel."""
    x0, y0, x1, y1 = (float(v) for v in box)
    w, h = x1 - x0, y1 - y0
    if jitter > 0:
        cx = (x0 + x1) / 2 + rng.uniform(-jitter, jitter) * w
        cy = (y0 + y1) / 2 + rng.uniform(-jitter, jitter) * h
        w *= 1 + rng.uniform(-jitter, jitter)
        h *= 1 + rng.uniform(-jitter, jitter)
        x0, x1, y0, y1 = cx - w / 2, cx + w / 2, cy - h / 2, cy + h / 2
    x0 = int(np.clip(np.floor(x0), 0, width - 1))
    y0 = int(np.clip(np.floor(y0), 0, height - 1))
    x1 = int(np.clip(np.ceil(x1), x0 + 1, width))
    y1 = int(np.clip(np.ceil(y1), y0 + 1, height))
    return [x0, y0, x1, y1]


# ----------------------------------------------------------------------------- joint tables


@dataclass
class PartTable:
    """Per-class labels of one instance (index = part id, 0 = background), see the module doc."""

    valid: np.ndarray          # (K+1,) bool
    jtype: np.ndarray          # (K+1,) int64
    axis: np.ndarray           # (K+1, 3) unit axis in the part's NPCS (0 for fixed)
    pivot: np.ndarray          # (K+1, 3) point on a revolute axis in the part's NPCS (0 otherwise)
    parent: np.ndarray         # (K+1,) int64 nearest ancestor part id, 0 for none
    R: np.ndarray              # (K+1, 3, 3) nocs_pose rotation
    t: np.ndarray              # (K+1, 3) metres
    s: np.ndarray              # (K+1,) metres per NOCS unit
    extents: np.ndarray        # (K+1, 3) tight part box in NOCS units
    joint_names: list[str] = field(default_factory=list)  # per class, "" where none


def part_table(inst: dict, max_parts: int) -> PartTable:
    """The per-part joint and pose labels of one instance entry of a label document."""
    K1 = max_parts + 1
    valid = np.zeros(K1, bool)
    jtype = np.zeros(K1, np.int64)
    axis = np.zeros((K1, 3), np.float32)
    pivot = np.zeros((K1, 3), np.float32)
    parent = np.zeros(K1, np.int64)
    R = np.tile(np.eye(3, dtype=np.float32), (K1, 1, 1))
    t = np.zeros((K1, 3), np.float32)
    s = np.zeros(K1, np.float32)
    extents = np.zeros((K1, 3), np.float32)
    names = [""] * K1
    link_part = {p["link"]: int(p["part_id"]) for p in inst["parts"]}
    joint_of_child = {j["child"]: j for j in inst.get("joints", [])}
    for p in inst["parts"]:
        k = int(p["part_id"])
        if k > max_parts:
            raise ValueError(f"part id {k} > max_parts {max_parts}")
        pose = p["nocs_pose"]
        Rk, tk, sk = np.asarray(pose["R"], float), np.asarray(pose["t"], float), float(pose["s"])
        valid[k] = True
        R[k], t[k], s[k] = Rk, tk, sk
        nocs = p.get("nocs", {})
        if "extents" in nocs and "diagonal" in nocs:
            extents[k] = np.asarray(nocs["extents"], float) / float(nocs["diagonal"])
        else:
            extents[k] = 1.0 / np.sqrt(3.0)
        # nearest ancestor that is a part, and the joint right above this part
        link, j = p["link"], joint_of_child.get(p["link"])
        if j is not None:
            names[k] = j.get("name", "")
            jtype[k] = JOINT_CLASS.get(j["type"], 0)
            if jtype[k] > 0:
                a = Rk.T @ np.asarray(j["axis_cam"], float)
                axis[k] = a / max(np.linalg.norm(a), 1e-12)
                if jtype[k] == 2:
                    pivot[k] = Rk.T @ (np.asarray(j["origin_cam"], float) - tk) / sk
        seen = {link}
        while j is not None:
            up = j["parent"]
            if up in link_part:
                parent[k] = link_part[up]
                break
            if up in seen:
                break
            seen.add(up)
            j = joint_of_child.get(up)
    return PartTable(valid, jtype, axis, pivot, parent, R, t, s, extents, names)


def mirror_nocs(nocs: np.ndarray) -> np.ndarray:
    """NPCS points mirrored through the part box's mid-plane ``y = 0.5``: ``(x, 1 - y, z)``."""
    out = np.array(nocs, dtype=np.result_type(nocs, np.float32))
    out[..., 1] = 1.0 - out[..., 1]
    return out


def mirror_vectors(v: np.ndarray) -> np.ndarray:
    """NPCS displacements (polar vectors) mirrored like :func:`mirror_nocs`: ``(x, -y, z)``."""
    out = np.array(v, dtype=np.result_type(v, np.float32))
    out[..., 1] = -out[..., 1]
    return out


def mirror_axes(axis: np.ndarray, jtype: np.ndarray | int) -> np.ndarray:
    """Joint axes mirrored like :func:`mirror_nocs`: a prismatic direction is a polar vector,
    ``(x, -y, z)``; a revolute axis is a pseudovector (its sign is the sense of rotation, which a
    mirror reverses), ``(-x, y, -z)``. ``jtype`` per row or one for all (:data:`JOINT_CLASS`)."""
    out = mirror_vectors(axis)
    rev = np.broadcast_to(np.asarray(jtype) == 2, out.shape[:-1])
    out[rev] = -out[rev]
    return out


def axis_displacement(nocs: np.ndarray, pivot: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """(N, 3) vectors from points ``nocs`` to their projections on the line(s) through ``pivot``
    along the unit ``axis``; pivot and axis (3,) or one per point (N, 3). NPCS units."""
    d = nocs - pivot
    return -(d - np.sum(d * axis, axis=-1, keepdims=True) * axis)


# ------------------------------------------------------------------------------ the crop


def crop_cloud(sample: Sample, box: Sequence[int], instance_id: int | None, params: CropParams,
               rng: np.random.Generator, table: PartTable | None = None) -> dict[str, np.ndarray] | None:
    """The coloured point cloud of the pixels of ``box`` (see the module doc for the fields).

    ``instance_id`` selects whose parts are foreground (None: no labels, e.g. a detector's box at
    test time: only ``xyz``, ``feat``, ``center``, ``radius``, ``pixels`` are returned). Returns
    None when the box holds fewer than ``params.min_points`` usable pixels (of the instance, when
    labelled).
    """
    K = np.asarray(sample.labels["K"], float)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    x0, y0, x1, y1 = (int(v) for v in box)
    z = sample.depth[y0:y1, x0:x1]
    ok = np.isfinite(z) & (z > 0)
    if params.max_depth_m > 0:
        ok &= z <= params.max_depth_m
    if instance_id is not None:
        fg_all = sample.instance[y0:y1, x0:x1] == instance_id
        fg_ok = fg_all & ok & np.isfinite(sample.nocs[y0:y1, x0:x1]).all(-1)
        ok &= ~fg_all | fg_ok   # drop instance pixels without a NOCS label (none in valid data)
        if fg_ok.sum() < params.min_points:
            return None
    elif ok.sum() < params.min_points:
        return None
    vs, us = np.nonzero(ok)
    M = params.num_points
    pick = rng.choice(len(vs), M, replace=len(vs) < M)
    vs, us = vs[pick], us[pick]
    zz = z[vs, us].astype(np.float64)
    U, V = us + x0, vs + y0
    xyz = np.stack([(U - cx) * zz / fx, (V - cy) * zz / fy, zz], axis=1)
    rgb = sample.rgb[V, U].astype(np.float32) / 255.0
    center = xyz.mean(axis=0)
    radius = max(float(np.linalg.norm(xyz - center, axis=1).max()), 1e-6)
    up = desk_up(sample.labels)
    edge = np.zeros(3)
    if up is not None:
        R_desk = input_rotation(sample.labels, "desk")
        yaw = edge_yaw(z, x0, y0, K, R_desk)
        edge = R_desk.T @ np.array([np.cos(yaw), np.sin(yaw), 0.0])
    R_in = input_rotation(sample.labels, params.frame)
    out = {
        "xyz": xyz.astype(np.float32),
        "feat": np.concatenate([(xyz - center) @ R_in.T / radius, rgb], axis=1).astype(np.float32),
        "center": center.astype(np.float32),
        "radius": np.float32(radius),
        "R_in": R_in.astype(np.float32),
        "up": np.zeros(3, np.float32) if up is None else up.astype(np.float32),
        "edge": edge.astype(np.float32),
        "pixels": np.stack([U, V], axis=1).astype(np.int32),
        "box": np.asarray([x0, y0, x1, y1], np.int32),
    }
    if instance_id is None:
        return out
    fg = sample.instance[V, U] == instance_id
    seg = np.where(fg, sample.part[V, U], 0).astype(np.int64)
    if seg.max() > params.max_parts:
        raise ValueError(f"part id {seg.max()} > max_parts {params.max_parts}")
    nocs = np.where(fg[:, None], sample.nocs[V, U], 0.0).astype(np.float32)
    if table is not None:
        jt = np.where(fg, table.jtype[seg], 0)
        axis = np.where(fg[:, None], table.axis[seg], 0.0).astype(np.float32)
        loc = np.zeros_like(nocs)
        rev = fg & (jt == 2)
        if rev.any():
            loc[rev] = axis_displacement(nocs[rev], table.pivot[seg[rev]], table.axis[seg[rev]])
        out.update(jtype=jt.astype(np.int64), axis=axis, loc=loc.astype(np.float32))
        out.update(part_valid=table.valid, part_jtype=table.jtype, part_axis=table.axis,
                   part_pivot=table.pivot, part_parent=table.parent, gt_R=table.R, gt_t=table.t,
                   gt_s=table.s, gt_extents=table.extents)
    out.update(seg=seg, nocs=nocs)
    return out


def instance_samples(sample: Sample, params: CropParams, rng: np.random.Generator,
                     models: set[str] | None = None, exclude: set[str] | None = None
                     ) -> Iterator[tuple[dict, dict[str, np.ndarray]]]:
    """``(instance entry, cloud)`` for each usable labelled instance of one sample, cropped from its
    ``bbox_visible`` jittered by ``params.jitter``. ``models`` keeps only those model ids,
    ``exclude`` drops those."""
    H, W = sample.depth.shape
    for inst in sample.instances:
        mid = inst.get("model_id", "")
        if (models is not None and mid not in models) or (exclude and mid in exclude):
            continue
        if not inst.get("bbox_visible"):
            continue
        n_parts = max((int(p["part_id"]) for p in inst["parts"]), default=0)
        if n_parts > params.max_parts:
            log.warning("%s instance %s (%s): %d parts > max_parts %d: skipped", sample.key, inst["id"],
                        mid, n_parts, params.max_parts)
            continue
        table = part_table(inst, params.max_parts)
        box = jitter_box(inst["bbox_visible"], params.jitter, rng, W, H)
        cloud = crop_cloud(sample, box, int(inst["id"]), params, rng, table)
        if cloud is not None:
            yield inst, cloud


# ----------------------------------------------------------------------------- datasets


def dataset_shards(folders: Iterable[str | Path]) -> list[Path]:
    """Every shard of the given dataset folders (manifest order) or shard files."""
    out: list[Path] = []
    for f in folders:
        p = Path(f)
        out.extend(shard_paths(p) if p.is_dir() else [p])
    return out


def manifest_split(folder: str | Path) -> dict[str, list[str]]:
    """The seen/unseen model ids a dataset's manifest lists under ``split`` (empty lists if none).

    Accepted forms: ``{"seen": [...], "unseen": [...]}`` (model ids), or
    ``{"unseen_models": [...]}``; anything else gives no split.
    """
    split = load_manifest(folder).get("split")
    out: dict[str, list[str]] = {"seen": [], "unseen": []}
    if isinstance(split, dict):
        for key, name in (("seen", "seen"), ("unseen", "unseen"), ("seen_models", "seen"),
                          ("unseen_models", "unseen")):
            if isinstance(split.get(key), list):
                out[name].extend(str(m) for m in split[key])
    return out


def count_instances(shards: Iterable[str | Path], max_parts: int | None = None,
                    models: set[str] | None = None, exclude: set[str] | None = None) -> int:
    """Labelled instances in the shards (reads only the JSON members: fast), with the same
    model filters as :func:`instance_samples` (no pixel-count check)."""
    import json

    n = 0
    for path in shards:
        with tarfile.open(path, "r:") as tar:
            for info in tar:
                if not info.name.endswith(".json"):
                    continue
                doc = json.loads(tar.extractfile(info).read())
                for inst in doc.get("instances", []):
                    mid = inst.get("model_id", "")
                    if (models is not None and mid not in models) or (exclude and mid in exclude):
                        continue
                    if not inst.get("bbox_visible"):
                        continue
                    if max_parts is not None and max((p["part_id"] for p in inst["parts"]),
                                                     default=0) > max_parts:
                        continue
                    n += 1
    return n


TENSOR_KEYS = ("feat", "xyz", "center", "radius", "up", "edge", "seg", "nocs", "jtype", "axis", "loc", "part_valid",
               "part_jtype", "part_axis", "part_pivot", "part_parent", "gt_R", "gt_t", "gt_s", "gt_extents")


def _torch_dataset_base():
    import torch.utils.data as tud

    return tud.IterableDataset


try:  # torch is an optional extra; the crop functions above work without it
    _Base = _torch_dataset_base()
except ImportError:  # pragma: no cover - exercised only without torch
    _Base = object


class ShardInstances(_Base):
    """A torch IterableDataset of instance samples streamed from shards.

    Each epoch (:meth:`set_epoch`) the shards are permuted with ``seed``; the readers are every
    (DDP rank, loader worker) pair (``rank``, ``world_size``: arguments, else ``torch.distributed``,
    else ``RANK`` / ``WORLD_SIZE``; reader ``rank * workers + worker``), and each reads its own
    shards (``shards[reader::readers]``) or, when there are fewer shards than readers, every
    shard keeping every ``readers``-th sample. Every instance is read once per epoch over all
    ranks; ranks can get unequal counts (give each rank the same number of steps, or at least
    as many shards as readers). Instances pass through a shuffle buffer of
    ``buffer`` items seeded by ``(seed, epoch, worker)``, which mixes samples across shards; the
    box jitter and point choice use the same generator. Items are dicts of tensors
    (:data:`TENSOR_KEYS`) plus ``key`` (sample key), ``instance_id``, ``model_id`` and ``category``.
    """

    def __init__(self, shards: Sequence[str | Path], params: CropParams, seed: int = 0, buffer: int = 256,
                 models: set[str] | None = None, exclude: set[str] | None = None, shuffle: bool = True,
                 rank: int | None = None, world_size: int | None = None):
        from reart_data.datasets import distributed_split

        self.rank, self.world_size = distributed_split(rank, world_size)
        self.shards = [Path(p) for p in shards]
        self.params = params
        self.seed = int(seed)
        self.buffer = max(1, int(buffer))
        self.models = models
        self.exclude = exclude
        self.shuffle = shuffle
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def _worker(self) -> tuple[int, int]:
        """(reader index, readers) over every (rank, worker) pair (``reart_data.datasets.stream_split``)."""
        from reart_data.datasets import stream_split

        return stream_split(self.rank, self.world_size)

    def _samples(self, worker: int, workers: int, rng: np.random.Generator) -> Iterator[Sample]:
        order = list(range(len(self.shards)))
        if self.shuffle:
            order = list(np.random.default_rng([self.seed, self.epoch]).permutation(len(self.shards)))
        if len(self.shards) >= workers:
            for i in order[worker::workers]:
                yield from read_shard(self.shards[i], skip_bad=True)
        else:
            n = 0
            for i in order:
                for s in read_shard(self.shards[i], skip_bad=True):
                    if n % workers == worker:
                        yield s
                    n += 1

    def __iter__(self):
        import torch

        worker, workers = self._worker()
        rng = np.random.default_rng([self.seed, self.epoch, worker])
        buf: list[dict] = []

        def item(sample: Sample, inst: dict, cloud: dict) -> dict:
            d = {k: torch.from_numpy(np.asarray(cloud[k])) for k in TENSOR_KEYS if k in cloud}
            d["key"] = sample.key
            d["instance_id"] = int(inst["id"])
            d["model_id"] = inst.get("model_id", "")
            d["category"] = inst.get("category", "")
            return d

        for sample in self._samples(worker, workers, rng):
            for inst, cloud in instance_samples(sample, self.params, rng, self.models, self.exclude):
                it = item(sample, inst, cloud)
                if not self.shuffle:
                    yield it
                    continue
                if len(buf) < self.buffer:
                    buf.append(it)
                    continue
                j = int(rng.integers(len(buf)))
                buf[j], it = it, buf[j]
                yield it
        rng.shuffle(buf)
        yield from buf


def eval_instances(folders_or_shards: Iterable[str | Path], params: CropParams, seed: int = 0,
                   models: set[str] | None = None, exclude: set[str] | None = None
                   ) -> Iterator[tuple[Sample, dict, dict[str, np.ndarray]]]:
    """``(sample, instance entry, cloud)`` in file order for evaluation (no shuffling)."""
    rng = np.random.default_rng(seed)
    for folder in folders_or_shards:
        for sample in iter_samples(folder, skip_bad=True):
            for inst, cloud in instance_samples(sample, params, rng, models, exclude):
                yield sample, inst, cloud
