"""The FAOM annotation file (``faom.yaml``): its schema, validation, YAML writer and the
geometry of moving it to another canonical frame. :mod:`faom.project` is the project folder
around it.

Annotation schema (version 1; every length in the project's ``units``, angles in radians)::

    faom: 1
    name: stapler_1
    category: stapler                 # a template of faom.templates (none: the generic template)
    units: m                          # m | normalised (PartNet-Mobility units)
    source:                           # exactly one of
      scan: scan/textured.obj         #   a scan (scan frame), segmented by `segmentation`
      parts: {base_link: parts/base_link.obj, ...}   # or part meshes (canonical frame)
    frame:                            # the canonical frame, given in the scan frame (T_scan_canon)
      origin: [x, y, z]               #   canonical origin
      x_axis: [x, y, z]               #   canonical +x (front), need not be unit
      z_axis: [x, y, z]               #   canonical +z (up); y = z cross x
    parts:                            # in template order
      - {name: base_link, semantic: base}
      - {name: link1, semantic: arm}
    segmentation:                     # scan projects only
      default: base_link              # part of the faces no step claims
      steps:                          # applied in order, later steps override
        - {op: plane, part: link1, origin: [..], normal: [..]}          # canonical frame
        - {op: box, part: link1, center: [..], size: [..], rpy: [..]}  # rpy optional
        - {op: polygon, part: link1, view: top, points: [[u, v], ...], camera: {...}}
        - {op: components, part: link1, seeds: [[x, y, z], ...], within: base_link}
        - {op: labels, file: labels/faces.txt}
    joints:
      - name: joint1
        type: revolute                # revolute | prismatic | continuous | fixed
        parent: base_link
        child: link1
        origin: [x, y, z]             # canonical frame: a point on the axis (child frame origin)
        axis: [x, y, z]               # unit vector, canonical frame
        limits: [lower, upper]        # revolute / prismatic (radians / length units)

Every load validates the whole file and refuses it with one line naming the file, the field
and the fault (unknown keys, wrong types, non-finite numbers, unknown part or joint names, a
part or joint declared twice, ...). What would make the model's URDF invalid (a child with two
parents, a cycle, a revolute joint without limits, a zero or non-unit axis) is not a schema
error: ``faom check`` reports it (:func:`model_faults`) and sweeps and ``faom export`` refuse it.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from reart_data.errors import InputError
from reart_data.model import JOINT_TYPES
from reart_data.transforms import apply, apply_rotation, invert, matrix_to_rpy, rpy_to_matrix

from .segment import STEP_OPS
from .templates import get_template

ANNOTATION = "faom.yaml"
SCHEMA_VERSION = 1
_TOP_KEYS = {"faom", "name", "category", "units", "source", "frame", "parts", "segmentation", "joints", "notes"}
_STEP_KEYS = {
    "plane": {"op", "part", "origin", "normal"},
    "box": {"op", "part", "center", "size", "rpy"},
    "polygon": {"op", "part", "view", "points", "camera"},
    "components": {"op", "part", "seeds", "within"},
    "labels": {"op", "file"},
}


@dataclass
class JointSpec:
    """One joint of a project, in the canonical frame at rest (see the schema).

    An editable annotation, not :class:`reart_data.model.Joint`: a line (``origin``, a point on the
    axis, and the unit ``axis``, both in the canonical frame) and limits, as the project file
    holds them and the tools edit them (``faom joint``, refine); ``build_model`` turns it into the
    immutable URDF joint (a frame in the parent link frame). The bundled assets' designs use it too.
    """

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float | None = None
    upper: float | None = None

    def __post_init__(self) -> None:
        self.origin = np.asarray(self.origin, dtype=float).reshape(3)
        self.axis = np.asarray(self.axis, dtype=float).reshape(3)

    @property
    def movable(self) -> bool:
        return self.type in ("revolute", "prismatic", "continuous")

    def range(self) -> tuple[float, float]:
        """The sweep range: the limits, or one full turn for a continuous joint, 0 for fixed."""
        if self.type == "continuous":
            return (0.0, 2 * np.pi)
        if self.type == "fixed":
            return (0.0, 0.0)
        return (float(self.lower), float(self.upper))

    def to_dict(self) -> dict:
        d = {"name": self.name, "type": self.type, "parent": self.parent, "child": self.child,
             "origin": _round(self.origin), "axis": _round(self.axis)}
        if self.type in ("revolute", "prismatic"):
            d["limits"] = [float(self.lower), float(self.upper)]
        return d


def _round(v) -> list[float]:
    return [float(f"{x:.9g}") for x in np.asarray(v, dtype=float).ravel()]


# ------------------------------------------------------------------------------------- validation


class _V:
    """Small validator that names the file and the field in every refusal."""

    def __init__(self, where: Path | str):
        self.where = where

    def fail(self, field_: str, what: str):
        raise InputError(f"{field_}: {what}", self.where)

    def keys(self, d, allowed: set[str], required: set[str], field_: str) -> None:
        if not isinstance(d, dict):
            self.fail(field_, f"must be a mapping, got {type(d).__name__}")
        unknown = sorted(set(d) - allowed)
        if unknown:
            self.fail(field_, f"unknown key(s) {', '.join(map(repr, unknown))} (allowed: {', '.join(sorted(allowed))})")
        missing = sorted(required - set(d))
        if missing:
            self.fail(field_, f"missing key(s) {', '.join(map(repr, missing))}")

    def vec(self, v, n: int, field_: str) -> np.ndarray:
        try:
            arr = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            self.fail(field_, f"must be a list of {n} numbers, got {v!r}")
        if arr.shape != (n,):
            self.fail(field_, f"must be a list of {n} numbers, got {v!r}")
        if not np.isfinite(arr).all():
            self.fail(field_, f"has a NaN or infinite value: {v!r}")
        return arr

    def name(self, v, field_: str) -> str:
        if not isinstance(v, str) or not v or any(c in v for c in " /\\\t\n:") or v.startswith("."):
            self.fail(field_, f"must be a non-empty name without spaces, slashes or colons, got {v!r}")
        return v

    def part(self, v, parts: list[str], field_: str) -> str:
        if v not in parts:
            self.fail(field_, f"unknown part {v!r} (parts: {', '.join(parts)})")
        return v


def validate(data: dict, where: Path | str, project_dir: Path | None = None) -> dict:
    """Check an annotation dict against the schema; return a normalised deep copy.

    Raises :class:`InputError` ``"<file>: <field>: <fault>"`` on the first fault.
    """
    v = _V(where)
    if not isinstance(data, dict):
        raise InputError("the annotation file must hold a YAML mapping", where)
    data = copy.deepcopy(data)
    v.keys(data, _TOP_KEYS, {"faom", "category", "source", "frame", "parts", "joints"}, "top level")
    if data["faom"] != SCHEMA_VERSION:
        v.fail("faom", f"schema version {data['faom']!r} is not supported (this faom reads {SCHEMA_VERSION})")
    if not isinstance(data["category"], str) or not data["category"].strip():
        v.fail("category", f"must be a category name, got {data['category']!r}")
    # a category without a template gets the generic one (any parts, any joints); user templates
    # come from REART_FAOM_TEMPLATES, `faom --templates` and the project's own templates.yaml
    template = get_template(data["category"], project_dir=project_dir)
    data["category"] = template.category
    data.setdefault("units", "m")
    if data["units"] not in ("m", "normalised"):
        v.fail("units", f"must be 'm' or 'normalised', got {data['units']!r}")
    data.setdefault("name", Path(str(project_dir or "model")).name)

    src = data["source"]
    v.keys(src, {"scan", "parts"}, set(), "source")
    if ("scan" in src) == ("parts" in src):
        v.fail("source", "give exactly one of 'scan' (a scan to segment) or 'parts' (part meshes)")

    fr = data["frame"]
    v.keys(fr, {"origin", "x_axis", "z_axis"}, {"origin", "x_axis", "z_axis"}, "frame")
    o = v.vec(fr["origin"], 3, "frame.origin")
    x = v.vec(fr["x_axis"], 3, "frame.x_axis")
    z = v.vec(fr["z_axis"], 3, "frame.z_axis")
    if np.linalg.norm(x) < 1e-9 or np.linalg.norm(z) < 1e-9:
        v.fail("frame", "x_axis and z_axis must be non-zero")
    x, z = x / np.linalg.norm(x), z / np.linalg.norm(z)
    if abs(float(x @ z)) > 0.02:
        ang = np.degrees(np.arccos(np.clip(x @ z, -1, 1)))
        v.fail("frame", f"x_axis and z_axis must be perpendicular (they are {ang:.2f} deg apart)")
    fr["origin"], fr["x_axis"], fr["z_axis"] = o.tolist(), x.tolist(), z.tolist()

    if not isinstance(data["parts"], list) or not data["parts"]:
        v.fail("parts", "must be a non-empty list of {name, semantic}")
    names: list[str] = []
    for i, p in enumerate(data["parts"]):
        v.keys(p, {"name", "semantic"}, {"name", "semantic"}, f"parts[{i}]")
        n = v.name(p["name"], f"parts[{i}].name")
        if n in names:
            v.fail(f"parts[{i}].name", f"part {n!r} is declared twice")
        names.append(n)
        try:
            template.slot(str(p["semantic"]))
        except InputError as err:
            v.fail(f"parts[{i}].semantic", err.what)
    if "parts" in src:
        if not isinstance(src["parts"], dict):
            v.fail("source.parts", "must map part names to mesh files")
        for k in src["parts"]:
            v.part(k, names, f"source.parts.{k}")
        missing = [n for n in names if n not in src["parts"]]
        if missing:
            v.fail("source.parts", f"no mesh for part(s) {', '.join(missing)}")

    seg = data.get("segmentation")
    if "scan" in src:
        if seg is None:
            seg = data["segmentation"] = {"default": names[0], "steps": []}
        v.keys(seg, {"default", "steps"}, {"default"}, "segmentation")
        v.part(seg["default"], names, "segmentation.default")
        seg.setdefault("steps", [])
        if not isinstance(seg["steps"], list):
            v.fail("segmentation.steps", "must be a list")
        for i, st in enumerate(seg["steps"]):
            f = f"segmentation.steps[{i}]"
            if not isinstance(st, dict) or st.get("op") not in STEP_OPS:
                got = st.get("op") if isinstance(st, dict) else st
                v.fail(f, f"needs an 'op', one of {', '.join(STEP_OPS)}; got {got!r}")
            allowed = _STEP_KEYS[st["op"]]
            required = allowed - {"rpy", "camera", "within", "view"}
            v.keys(st, allowed, required, f)
            if "part" in st:
                v.part(st["part"], names, f + ".part")
            if st["op"] == "plane":
                st["origin"] = v.vec(st["origin"], 3, f + ".origin").tolist()
                n_ = v.vec(st["normal"], 3, f + ".normal")
                if np.linalg.norm(n_) < 1e-12:
                    v.fail(f + ".normal", "is zero")
                st["normal"] = n_.tolist()
            elif st["op"] == "box":
                st["center"] = v.vec(st["center"], 3, f + ".center").tolist()
                size = v.vec(st["size"], 3, f + ".size")
                if (size <= 0).any():
                    v.fail(f + ".size", f"must be positive, got {size.tolist()}")
                st["size"] = size.tolist()
                if "rpy" in st:
                    st["rpy"] = v.vec(st["rpy"], 3, f + ".rpy").tolist()
            elif st["op"] == "polygon":
                pts = np.asarray(st["points"], dtype=float) if isinstance(st["points"], list) else None
                if pts is None or pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3 or not np.isfinite(pts).all():
                    v.fail(f + ".points", "must be a list of at least 3 [u, v] pixel coordinates")
                if "camera" not in st and "view" not in st:
                    v.fail(f, "a polygon needs a 'view' name (or a 'camera')")
            elif st["op"] == "components":
                seeds = np.asarray(st["seeds"], dtype=float) if isinstance(st["seeds"], list) else None
                if seeds is None or seeds.size == 0 or seeds.size % 3 or not np.isfinite(seeds).all():
                    v.fail(f + ".seeds", "must be a list of [x, y, z] points")
                if "within" in st:
                    v.part(st["within"], names, f + ".within")
            elif st["op"] == "labels":
                if not isinstance(st["file"], str):
                    v.fail(f + ".file", "must be a path relative to the project")
                if project_dir is not None and not (project_dir / st["file"]).is_file():
                    v.fail(f + ".file", f"label file {st['file']!r} does not exist in {project_dir}")
    elif seg is not None:
        v.fail("segmentation", "only scan projects are segmented (this one has part meshes)")

    if not isinstance(data["joints"], list):
        v.fail("joints", "must be a list (empty: no joints yet)")
    jnames: list[str] = []
    parent_of: dict[str, str] = {}
    for i, j in enumerate(data["joints"]):
        f = f"joints[{i}]"
        v.keys(j, {"name", "type", "parent", "child", "origin", "axis", "limits"},
               {"name", "type", "parent", "child", "origin", "axis"}, f)
        jn = v.name(j["name"], f + ".name")
        if jn in jnames:
            v.fail(f + ".name", f"joint {jn!r} is declared twice")
        jnames.append(jn)
        if j["type"] not in JOINT_TYPES:
            v.fail(f + ".type", f"must be one of {', '.join(JOINT_TYPES)}, got {j['type']!r}")
        v.part(j["parent"], names, f + ".parent")
        v.part(j["child"], names, f + ".child")
        if j["parent"] == j["child"]:
            v.fail(f, f"joint {jn!r} connects part {j['child']!r} to itself")
        parent_of.setdefault(j["child"], jn)
        j["origin"] = v.vec(j["origin"], 3, f + ".origin").tolist()
        j["axis"] = v.vec(j["axis"], 3, f + ".axis").tolist()
        if "limits" in j:
            j["limits"] = v.vec(j["limits"], 2, f + ".limits").tolist()
    return data


def model_faults(data: dict) -> list[str]:
    """What would make the annotation's URDF invalid (reported by ``faom check``, refused by
    ``faom export`` and by every sweep): a child with two parents, a cycle, several roots, a
    revolute / prismatic joint without ordered limits, limits on a continuous / fixed joint, a
    zero or non-unit axis on a movable joint."""
    faults = []
    names = [p["name"] for p in data["parts"]]
    parents: dict[str, list[str]] = {}
    for j in data["joints"]:
        parents.setdefault(j["child"], []).append(j["name"])
        movable = j["type"] in ("revolute", "prismatic", "continuous")
        na = float(np.linalg.norm(j["axis"]))
        if movable and na < 1e-9:
            faults.append(f"joint {j['name']!r} has a zero axis")
        elif movable and abs(na - 1.0) > 1e-6:
            faults.append(f"joint {j['name']!r} axis {np.round(j['axis'], 6).tolist()} is not a unit vector "
                          f"(length {na:.6g})")
        if j["type"] in ("revolute", "prismatic"):
            lim = j.get("limits")
            if lim is None:
                faults.append(f"{j['type']} joint {j['name']!r} has no limits")
            elif lim[0] > lim[1]:
                faults.append(f"joint {j['name']!r} limits [{lim[0]:g}, {lim[1]:g}] are out of order")
        elif "limits" in j:
            faults.append(f"{j['type']} joint {j['name']!r} takes no limits")
    for child, js in parents.items():
        if len(js) > 1:
            faults.append(f"part {child!r} has {len(js)} parent joints ({', '.join(map(repr, js))}); a part has "
                          "one parent")
    parent_link = {}
    for j in data["joints"]:
        parent_link.setdefault(j["child"], j["parent"])
    cyclic = None
    for n in names:
        seen, cur = set(), n
        while cur in parent_link and cyclic is None:
            if cur in seen:
                cyclic = n
            seen.add(cur)
            cur = parent_link[cur]
    if cyclic is not None:
        faults.append(f"the joints form a cycle through part {cyclic!r}")
    roots = [n for n in names if n not in parent_link]
    if data["joints"] and len(roots) > 1 and not any("cycle" in f for f in faults):
        faults.append(f"several root parts (not connected by joints): {', '.join(map(repr, roots))}")
    elif not data["joints"] and len(names) > 1:
        faults.append(f"{len(names)} parts but no joints: every part but the root needs a parent joint")
    return faults


def dump_yaml(data: dict) -> str:
    """YAML text of an annotation: keys in schema order, short lists inline."""
    order = ["faom", "name", "category", "units", "source", "frame", "parts", "segmentation", "joints", "notes"]
    ordered = {k: data[k] for k in order if k in data}

    class _Dumper(yaml.SafeDumper):
        pass

    def _list(dumper, value):
        def numbers(v) -> bool:
            return all(isinstance(y, (int, float)) for y in v)

        flow = numbers(value) or (all(isinstance(x, list) and numbers(x) for x in value) and len(value) <= 64)
        return dumper.represent_sequence("tag:yaml.org,2002:seq", value, flow_style=flow)

    def _dict(dumper, value):
        return dumper.represent_mapping("tag:yaml.org,2002:map", value.items(), flow_style=False)

    _Dumper.add_representer(list, _list)
    _Dumper.add_representer(dict, _dict)
    _Dumper.add_representer(np.ndarray, lambda d, v: _list(d, v.tolist()))
    _Dumper.add_representer(np.float64, lambda d, v: d.represent_float(float(v)))
    header = "# FAOM annotation (schema: docs/faom.md). Lengths in the project's units, angles in radians.\n"
    return header + yaml.dump(ordered, Dumper=_Dumper, sort_keys=False, width=110)


def frame_dict(T_scan_canon: np.ndarray) -> dict:
    """The annotation's ``frame`` entry of a canonical frame given as ``T_scan_canon``."""
    return {"origin": T_scan_canon[:3, 3].tolist(), "x_axis": T_scan_canon[:3, 0].tolist(),
            "z_axis": T_scan_canon[:3, 2].tolist()}


def transform_annotation(data: dict, T_new_old: np.ndarray) -> None:
    """Map every canonical-frame quantity of an annotation through ``T_new_old`` (in place): the
    segmentation steps' points, normals, boxes, seeds and polygon cameras, and the joints' origins
    and axes. A new canonical-frame field of the schema is added here too."""
    R = T_new_old[:3, :3]
    for st in data.get("segmentation", {}).get("steps", []):
        if st["op"] == "plane":
            st["origin"] = apply(T_new_old, st["origin"]).tolist()
            st["normal"] = apply_rotation(T_new_old, st["normal"]).tolist()
        elif st["op"] == "box":
            st["center"] = apply(T_new_old, st["center"]).tolist()
            st["rpy"] = matrix_to_rpy(R @ rpy_to_matrix(st.get("rpy", [0, 0, 0]))).tolist()
        elif st["op"] == "components":
            st["seeds"] = apply(T_new_old, np.reshape(st["seeds"], (-1, 3))).tolist()
        elif st["op"] == "polygon" and "camera" in st:
            st["camera"]["T_cam_canon"] = (np.asarray(st["camera"]["T_cam_canon"]) @ invert(T_new_old)).tolist()
    for j in data["joints"]:
        j["origin"] = apply(T_new_old, j["origin"]).tolist()
        j["axis"] = apply_rotation(T_new_old, j["axis"]).tolist()


__all__ = ["ANNOTATION", "SCHEMA_VERSION", "JointSpec", "dump_yaml", "frame_dict", "model_faults",
           "transform_annotation", "validate"]
