"""A FAOM model project: a folder with one annotation file (``faom.yaml``) and its data.

Layout of ``MODEL_DIR``::

    faom.yaml          the annotation (schema below), the only file a person edits
    scan/              the scan as read by ``faom init`` (OBJ + MTL + texture, scan frame, metres)
    parts/             (import-urdf projects) one mesh per part, canonical frame, rest state
    labels/            per-face label files named by segmentation steps
    views/             named rendered views (``faom views``) to draw polygons in
    renders/           ``faom animate`` output (GIF / MP4 and contact sheets per joint)
    .cache/            derived data (segmentations), safe to delete

The annotation's schema, its validation and YAML writer are :mod:`faom.schema` (imported here,
so ``faom.project`` offers the whole project API: :class:`Project`, :class:`JointSpec`,
:func:`validate`, :func:`model_faults`, :func:`dump_yaml`, ...).
"""

from __future__ import annotations

import copy
import hashlib
import json
import logging
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import trimesh

from reart_data.errors import InputError
from reart_data.io import atomic_folder, atomic_write_text, load_yaml, replace_folder
from reart_data.model import ArticulatedModel, Joint, Link
from reart_data.transforms import apply, invert, make_T
from reart_data.urdf_write import write_obj

from .schema import (
    ANNOTATION,
    SCHEMA_VERSION,
    JointSpec,
    dump_yaml,
    frame_dict,
    model_faults,
    transform_annotation,
    validate,
)
from .segment import CutMesh, Segmentation, ViewCamera, segment, view_camera
from .templates import Template, get_template

if TYPE_CHECKING:
    from .meshio import ScanInfo

log = logging.getLogger(__name__)


# ------------------------------------------------------------------------------------- project


class Project:
    """A model project folder; see the module docstring. Load with :meth:`load`."""

    def __init__(self, directory: Path, data: dict):
        self.dir = Path(directory)
        self.data = data
        self._scan: tuple[tuple, list[trimesh.Trimesh]] | None = None  # (file version, meshes as read)

    # ---------------------------------------------------------------------------- file
    @property
    def path(self) -> Path:
        return self.dir / ANNOTATION

    @classmethod
    def load(cls, directory: str | Path) -> Project:
        directory = Path(directory)
        path = directory / ANNOTATION
        if not path.is_file():
            raise InputError(f"not a FAOM project: no {ANNOTATION} (make one with `faom init` or `faom import-urdf`)",
                             directory)
        data = load_yaml(path)
        return cls(directory, validate(data, path, directory))

    def save(self) -> None:
        """Validate and write the annotation atomically."""
        self.data = validate(self.data, self.path, self.dir)
        atomic_write_text(self.path, dump_yaml(self.data))
        for k in ("joints", "parts", "template"):
            self.__dict__.pop(k, None)

    # ---------------------------------------------------------------------------- contents
    @property
    def name(self) -> str:
        return str(self.data.get("name", self.dir.name))

    @cached_property
    def template(self) -> Template:
        return get_template(self.data["category"], project_dir=self.dir)

    @property
    def units(self) -> str:
        return self.data["units"]

    @property
    def part_names(self) -> list[str]:
        return [p["name"] for p in self.data["parts"]]

    @property
    def semantics(self) -> dict[str, str]:
        return {p["name"]: p["semantic"] for p in self.data["parts"]}

    @property
    def joints(self) -> list[JointSpec]:
        out = []
        for j in self.data["joints"]:
            lim = j.get("limits")
            out.append(JointSpec(j["name"], j["type"], j["parent"], j["child"], j["origin"], j["axis"],
                                 None if lim is None else lim[0], None if lim is None else lim[1]))
        return out

    def joint(self, name: str) -> JointSpec:
        for j in self.joints:
            if j.name == name:
                return j
        raise InputError(f"unknown joint {name!r} (joints: {', '.join(j.name for j in self.joints) or 'none'})",
                         self.path)

    def set_joint(self, spec: JointSpec) -> None:
        """Add or replace (by name) a joint in the annotation (call :meth:`save` to write)."""
        d = spec.to_dict()
        js = self.data["joints"]
        for i, j in enumerate(js):
            if j["name"] == spec.name:
                js[i] = d
                break
        else:
            js.append(d)

    @property
    def T_scan_canon(self) -> np.ndarray:
        fr = self.data["frame"]
        x, z = np.asarray(fr["x_axis"], float), np.asarray(fr["z_axis"], float)
        x = x - (x @ z) * z
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        return make_T(np.stack([x, y, z], axis=1), fr["origin"])

    @property
    def is_scan(self) -> bool:
        return "scan" in self.data["source"]

    def set_frame(self, T_scan_canon: np.ndarray) -> None:
        """Make ``T_scan_canon`` the canonical frame; the segmentation steps and joints move with it
        (they keep their place on the scan). Call :meth:`save` to write."""
        from .frame import change_of_frame

        transform_annotation(self.data, change_of_frame(self.T_scan_canon, T_scan_canon))
        self.data["frame"] = frame_dict(T_scan_canon)

    def edit_frame(self, propose: bool = False, flip_x: bool = False, rotate_z_deg: float = 0.0,
                   up: str | None = None) -> np.ndarray:
        """Change the canonical frame (see :meth:`set_frame`) and return it (``T_scan_canon``):
        proposed from the scan again, or the current one flipped, turned about z or given a new up
        axis (see :func:`faom.frame.edit_frame`). Call :meth:`save` to write."""
        from .frame import edit_frame, propose_frame

        if not self.is_scan:
            raise InputError("only scan projects have a proposed frame; import-urdf projects keep the URDF's",
                             self.path)
        if propose:
            new = propose_frame(self._scan_meshes()[0].copy(include_cache=True), self.template)
        else:
            pts_scan = apply(self.T_scan_canon, self.scan_mesh().vertices)
            new = edit_frame(self.T_scan_canon, pts_scan, flip_x=flip_x, rotate_z_deg=rotate_z_deg, up=up)
        self.set_frame(new)
        return new

    # ---------------------------------------------------------------------------- geometry
    def _scan_meshes(self) -> list[trimesh.Trimesh]:
        """The scan file's meshes as read (scan frame): read once, again only when the file changes
        (another size or modification time). Not to be modified: callers take copies."""
        from reart_data.urdf import load_mesh_file

        path = self.dir / self.data["source"]["scan"]
        if not path.is_file():
            raise InputError("the project's scan is missing", path)
        st = path.stat()
        version = (str(path), st.st_size, st.st_mtime_ns)
        if self._scan is None or self._scan[0] != version:
            self._scan = (version, load_mesh_file(path, path.parent))
        return self._scan[1]

    def scan_mesh(self) -> trimesh.Trimesh:
        """The scan in the canonical frame (scan projects): a new mesh on every call."""
        meshes = [m.copy(include_cache=True) for m in self._scan_meshes()]
        mesh = meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)
        mesh.apply_transform(invert(self.T_scan_canon))
        return mesh

    def segmentation(self) -> Segmentation:
        """Run (or read from the cache) the segmentation of a scan project."""
        if not self.is_scan:
            raise InputError("this project has part meshes; it is not segmented", self.path)
        seg = self.data["segmentation"]
        key = self._seg_key()
        cache = self.dir / ".cache" / f"seg-{key}.npz"
        mesh = self.scan_mesh()
        if cache.is_file():
            try:
                z = np.load(cache)
                cm = CutMesh(z["vertices"], z["faces"], uv=z["uv"] if "uv" in z else None,
                             colors=z["colors"] if "colors" in z else None, origin=z["origin"], labels=z["labels"])
                cm.image = CutMesh.from_trimesh(mesh).image
                return Segmentation(cm, self.part_names)
            except (OSError, ValueError, KeyError):
                log.info("%s: unreadable segmentation cache, recomputing", cache)
        steps = [self._prepared_step(s) for s in copy.deepcopy(seg["steps"])]
        result = segment(mesh, self.part_names, steps, seg["default"], self.dir, str(self.path))
        self._write_cache(cache, result.mesh)
        return result

    def _prepared_step(self, step: dict) -> dict:
        if step["op"] == "polygon":
            if "camera" in step:
                step["_camera"] = ViewCamera.from_dict(step["camera"], str(self.path))
            else:
                step["_camera"] = view_camera(step["view"], self.scan_bounds())
        return step

    def scan_bounds(self) -> np.ndarray:
        return self.scan_mesh().bounds

    def _seg_key(self) -> str:
        h = hashlib.sha256()
        h.update(json.dumps([self.data["source"], self.data["frame"], self.data["segmentation"],
                             self.part_names], sort_keys=True).encode())
        scan = self.dir / self.data["source"]["scan"]
        h.update(str(scan.stat().st_size if scan.is_file() else 0).encode())
        for st in self.data["segmentation"]["steps"]:
            if st["op"] == "labels":
                f = self.dir / st["file"]
                h.update(hashlib.sha256(f.read_bytes()).digest() if f.is_file() else b"-")
        return h.hexdigest()[:20]

    @staticmethod
    def _write_cache(path: Path, cm: CutMesh) -> None:
        from reart_data.io import atomic_path

        arrays = {"vertices": cm.vertices, "faces": cm.faces, "origin": cm.origin, "labels": cm.labels}
        if cm.uv is not None:
            arrays["uv"] = cm.uv
        if cm.colors is not None:
            arrays["colors"] = cm.colors
        try:
            with atomic_path(path) as tmp:
                with open(tmp, "wb") as f:
                    np.savez(f, **arrays)
        except OSError as err:
            log.warning("cannot write the segmentation cache %s (%s)", path, err)

    def part_meshes(self) -> dict[str, trimesh.Trimesh]:
        """Part name -> mesh in the canonical frame at rest (textured where the source is)."""
        if self.is_scan:
            return self.segmentation().part_meshes()
        from reart_data.urdf import load_mesh_file

        out = {}
        T = invert(self.T_scan_canon)
        for name in self.part_names:
            path = self.dir / self.data["source"]["parts"][name]
            if not path.is_file():
                raise InputError(f"mesh of part {name!r} is missing", path)
            ms = load_mesh_file(path, self.dir)
            m = ms[0] if len(ms) == 1 else trimesh.util.concatenate(ms)
            m.apply_transform(T)
            out[name] = m
        return out

    def diagonal(self, meshes: dict[str, trimesh.Trimesh] | None = None) -> float:
        meshes = meshes or self.part_meshes()
        pts = np.concatenate([m.vertices for m in meshes.values()])
        return float(np.linalg.norm(pts.max(0) - pts.min(0)))

    def articulated(self, meshes: dict[str, trimesh.Trimesh] | None = None) -> ArticulatedModel:
        """The project as a :class:`reart_data.model.ArticulatedModel` (kinematics, validation).

        Link frames: the root's is the canonical frame, every other link's is parallel to it at
        rest with its origin at the link's joint origin; meshes are moved into their link frame.
        """
        faults = model_faults(self.data)
        if faults:
            raise InputError("the model is invalid: " + "; ".join(faults), self.path)
        meshes = meshes if meshes is not None else self.part_meshes()
        return build_model(self.part_names, self.joints, meshes, self.name, self.path)


def build_model(part_names: list[str], joints: list[JointSpec], meshes: dict[str, trimesh.Trimesh],
                name: str, where) -> ArticulatedModel:
    """An ArticulatedModel from parts (canonical-frame meshes at rest) and joints (see Project.articulated)."""
    origin_of = {p: np.zeros(3) for p in part_names}
    for j in joints:
        origin_of[j.child] = j.origin
    links = []
    for p in part_names:
        m = meshes[p].copy()
        m.apply_translation(-origin_of[p])
        links.append(Link(p, (m,)))
    js = []
    for j in joints:
        T = make_T(t=j.origin - origin_of[j.parent])
        js.append(Joint(j.name, j.type, j.parent, j.child, T, j.axis, j.lower, j.upper))
    return ArticulatedModel(links, js, name=name, source=where)


def create_scan_project(scan: str | Path, out: str | Path, template: Template, units: str = "auto",
                        name: str | None = None, keep_scan_axes: bool = False, allow_nonmanifold: bool = False,
                        overwrite: bool = False) -> tuple[Project, ScanInfo]:
    """``faom init``: read and check ``scan`` (:func:`faom.meshio.load_scan`), propose its canonical
    frame (:func:`faom.frame.propose_frame`; with ``keep_scan_axes`` the scan's own axes, centred
    on its box), and write the project folder ``out`` whole or not at all: the scan in ``scan/``,
    a user template's copy, and the annotation with the template's required parts. Returns the
    project and what the scan held."""
    import yaml

    from .frame import propose_frame
    from .meshio import load_scan
    from .templates import PROJECT_TEMPLATES, template_to_dict

    mesh, info = load_scan(scan, units, template, allow_nonmanifold=allow_nonmanifold)
    T = make_T(None, mesh.bounds.mean(axis=0)) if keep_scan_axes else propose_frame(mesh, template)
    out = Path(out)
    if out.exists() and not overwrite:
        raise InputError("already exists (pass --force to replace it)", out)
    parts = [{"name": template.root_link, "semantic": template.root.semantic}]
    k = 1 if template.root_link == "base_link" else 2
    for slot in template.slots[1:]:
        for _ in range(slot.counts[0] if slot.counts else 0):
            parts.append({"name": f"link{k}", "semantic": slot.semantic})
            k += 1
    with atomic_folder(out) as tmp:
        write_obj(mesh, tmp / "scan" / "scan.obj", appearance=True)
        if template.file:  # a user template: the project keeps its own copy
            (tmp / PROJECT_TEMPLATES).write_text(f"# copied by faom init from {template.file}\n"
                                                 + yaml.safe_dump(template_to_dict(template), sort_keys=False))
        data = {
            "faom": SCHEMA_VERSION, "name": name or Path(scan).parent.name, "category": template.category,
            "units": "normalised" if info.units == "normalised" else "m",
            "source": {"scan": "scan/scan.obj"},
            "frame": frame_dict(T),
            "parts": parts,
            "segmentation": {"default": parts[0]["name"], "steps": []},
            "joints": [],
            "notes": f"scan {Path(scan).resolve()} ({info.faces} faces, {info.units}"
                     + (f", scaled by {info.m_per_unit:g}" if info.m_per_unit != 1 else "") + ")",
        }
        data = validate(data, tmp / ANNOTATION, tmp)
        (tmp / ANNOTATION).write_text(dump_yaml(data))
    return Project.load(out), info


def new_project_dir(out: Path, overwrite: bool = False) -> tuple[Path, Path]:
    """A temporary folder beside ``out`` to build a project in; rename it with :func:`commit_dir`."""
    import tempfile

    out = Path(out)
    if out.exists() and not overwrite:
        raise InputError("already exists (pass --force to replace it)", out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".part", dir=out.parent))
    return tmp, out


def commit_dir(tmp: Path, out: Path) -> None:
    """Move a finished temporary folder into place (replacing ``out``)."""
    replace_folder(tmp, out)


__all__ = ["ANNOTATION", "SCHEMA_VERSION", "JointSpec", "Project", "build_model", "commit_dir",
           "create_scan_project", "dump_yaml", "model_faults", "new_project_dir", "validate"]
