"""The label schema of one sample and the functions that compute its geometric fields.

A sample is the composited RGB-D image plus maps and one JSON document (``docs/labels.md``
lists every field, unit and frame). Everything in the JSON is in metres and radians, poses in
the OpenCV camera frame; a model drawn at ``scale`` metres per model unit has its model frame in
metres too (``p_model_m = scale * p_model_units``). NOCS normalisations keep the model's own
units (they do not depend on scale) and say so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .transforms import apply, axis_angle, make_T

SCHEMA = "reart-data/sample/3"   # 3: NOCS EXR over the object box (its data window), one-line JSON
SCHEMA_DISTRACTORS = "reart-data/sample/4"  # 4: a `distractors` list (samples of jobs with distractors;
#                                             the others stay 3, byte for byte)
#                                  2: amodal masks (mask_all, bbox_all, pixels_truncated)
# Map members of a sample, by suffix: (dtype, channels, meaning).
MAPS = {
    "rgb": "colour, (H, W, 3) uint8 RGB",
    "depth": "composited depth, (H, W) float32 metres, NaN = no reading (uint16 mm PNG on disk)",
    "instance": "instance id per pixel, (H, W) uint16, 0 = background (visible pixels only)",
    "part": "part id per pixel within its instance, (H, W) uint16, 0 = background",
    "nocs": "part NOCS per pixel, (H, W, 3) float32 in [0, 1], NaN off objects (EXR; PNG for viewing)",
}
# Amodal masks are not maps (they overlap): each instance and part holds its own as COCO RLE in the
# labels (``mask_all``; :meth:`Sample.mask_all` decodes it).


@dataclass
class Sample:
    """One sample in memory: maps as numpy arrays (see :data:`MAPS`) and the label document."""

    key: str
    rgb: np.ndarray
    depth: np.ndarray
    instance: np.ndarray
    part: np.ndarray
    nocs: np.ndarray
    labels: dict = field(default_factory=dict)

    @property
    def instances(self) -> list[dict]:
        """The articulated instances (parts, joints, NOCS): every training target."""
        return self.labels.get("instances", [])

    @property
    def distractors(self) -> list[dict]:
        """The rigid distractors (schema 4): ids in ``instance``, masks and a pose, no parts, no NOCS."""
        return self.labels.get("distractors", [])

    def kind(self, instance_id: int) -> str | None:
        """``"articulated"``, ``"distractor"`` or None (no such id) of an id of the instance map."""
        if any(i["id"] == instance_id for i in self.instances):
            return "articulated"
        if any(d["id"] == instance_id for d in self.distractors):
            return "distractor"
        return None

    def mask_all(self, instance_id: int, part_id: int | None = None) -> np.ndarray:
        """(H, W) bool amodal mask: the full silhouette (inside the image) of an instance (or a
        distractor), or of one of its parts, as if nothing else were in the scene (decoded from the
        labels' ``mask_all`` RLE). ``instance == id`` is the visible part of it."""
        from .rle import rle_decode

        inst = next((i for i in self.instances + self.distractors if i["id"] == instance_id), None)
        if inst is None:
            raise KeyError(f"sample {self.key} has no instance {instance_id}")
        entry = inst if part_id is None else next((p for p in inst.get("parts", []) if p["part_id"] == part_id), None)
        if entry is None:
            raise KeyError(f"sample {self.key}: instance {instance_id} has no part {part_id}")
        if "mask_all" not in entry:
            raise KeyError(f"sample {self.key} has no amodal masks (made before schema {SCHEMA})")
        return rle_decode(entry["mask_all"])


def scale_T(T: np.ndarray, m_per_unit: float) -> np.ndarray:
    """A rigid 4x4 transform with its translation multiplied by ``m_per_unit`` (model units -> metres)."""
    T = np.array(T, dtype=float)
    T[:3, 3] *= m_per_unit
    return T


def similarity_parts(T: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Split a 4x4 similarity ``p -> s R p + t`` into ``(R, t, s)``."""
    A = T[:3, :3]
    s = float(np.cbrt(np.linalg.det(A)))
    return A / s, T[:3, 3].copy(), s


def T_cam_nocs(T_cam_frame: np.ndarray, m_per_unit: float, T_nocs_frame: np.ndarray) -> np.ndarray:
    """4x4 similarity mapping NOCS coordinates to the camera frame (metres).

    ``T_cam_frame`` rigid (camera <- link or model frame, metres); ``m_per_unit`` metres per model
    unit; ``T_nocs_frame`` the affine map from that frame's model-unit points to NOCS.
    """
    return T_cam_frame @ np.diag([m_per_unit, m_per_unit, m_per_unit, 1.0]) @ np.linalg.inv(T_nocs_frame)


def nocs_pose(T: np.ndarray) -> dict:
    """``{"R", "t", "s"}`` of a NOCS -> camera similarity: ``p_cam = s R p' + t`` (metres)."""
    R, t, s = similarity_parts(T)
    return {"R": R.tolist(), "t": t.tolist(), "s": s}


def box_corners_cam(T: np.ndarray, extents_nocs: np.ndarray) -> np.ndarray:
    """(8, 3) corners in the camera frame of the tight box ``0.5 +- extents_nocs / 2`` in NOCS."""
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    return apply(T, 0.5 + signs * np.asarray(extents_nocs, float) / 2.0)


def box_2d(mask: np.ndarray) -> list[int] | None:
    """``[x_min, y_min, x_max, y_max]`` (pixels, max exclusive) of a mask, None if empty."""
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return None
    return [int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1]


def joint_motion(joint_type: str, axis: np.ndarray, origin: np.ndarray, delta: float) -> np.ndarray:
    """4x4 motion in one frame: rotation by ``delta`` radians about the line (origin, axis) or a
    translation by ``delta`` (metres) along ``axis``; identity for fixed joints."""
    axis = np.asarray(axis, float)
    origin = np.asarray(origin, float)
    if joint_type in ("revolute", "continuous"):
        R = axis_angle(axis, delta)
        return make_T(R, origin - R @ origin)
    if joint_type == "prismatic":
        return make_T(t=axis / np.linalg.norm(axis) * delta)
    return np.eye(4)


def round_floats(x, digits: int = 7):
    """JSON-friendly copy of nested lists/dicts/arrays with floats rounded (stable bytes)."""
    if type(x) is float:  # the common leaf first (a label document is mostly floats)
        return round(x, digits) + 0.0 if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: round_floats(v, digits) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [round_floats(v, digits) for v in x]
    if isinstance(x, np.ndarray):
        return round_floats(x.tolist(), digits)
    if isinstance(x, float | np.floating):
        v = float(x)
        return None if not np.isfinite(v) else round(v, digits) + 0.0
    if isinstance(x, np.integer):
        return int(x)
    return x
