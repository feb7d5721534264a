"""The state behind ``faom ui``: one project open for editing, every action an edit of ``faom.yaml``.

:class:`Session` holds a :class:`faom.project.Project` and applies the page's actions to its
annotation with the same library calls as the ``faom`` CLI (segmentation steps, ``propose_joint``,
``check_project``, ``refine_project``, ``export_package``). An edit is tried on a copy first
(validated, segmented); only when it succeeds is the file written (atomically) and the edit put
on the undo stack, so bad input leaves ``faom.yaml`` as it was and raises one
:class:`~reart_data.errors.InputError` line for the page to show.

Two writers: :class:`ProjectLock` (``MODEL/.faom-ui.lock``, created exclusively) refuses a second
``faom ui`` on the same project, naming the first one's process; and an edit is refused when
``faom.yaml`` changed on disk since the session read it (the CLI used in between), until the
page reloads it. Nothing here knows about the browser (see :mod:`faom.ui`).

Units and frames: the project's (metres, radians); every point and direction is in the
canonical frame, which is the page's world frame.

Why one module (~530 lines): every page action is a method of one Session over one undo stack
and one lock; the browser side stays apart in :mod:`faom.ui`.
"""

from __future__ import annotations

import copy
import hashlib
import json
import logging
import os
import socket
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from reart_data.errors import InputError
from reart_data.transforms import invert, matrix_to_rpy

from .project import ANNOTATION, JointSpec, Project, model_faults, validate
from .segment import ViewCamera, describe_step, view_camera

log = logging.getLogger(__name__)

LOCK_NAME = ".faom-ui.lock"
#: Part colours of the page (RGB 0-255), the same as ``faom views``' tints: part 1, 2, ...
PART_COLOURS = np.array([[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
                         [140, 86, 75]], dtype=np.uint8)
MAX_HISTORY = 100


# ------------------------------------------------------------------------------------------- lock


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class ProjectLock:
    """``MODEL/.faom-ui.lock``: one ``faom ui`` per project. A lock left by a process that is gone
    (same host) is taken over; a live one is refused with who holds it."""

    def __init__(self, project_dir: Path, info: dict | None = None):
        self.path = Path(project_dir) / LOCK_NAME
        self.info = {"pid": os.getpid(), "host": socket.gethostname(), **(info or {})}
        self.held = False

    def acquire(self) -> ProjectLock:
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                other = self._read()
                if other.get("host") == self.info["host"] and not _pid_alive(int(other.get("pid", -1))):
                    log.info("%s: taking over the lock of process %s, which is gone", self.path, other.get("pid"))
                    self.path.unlink(missing_ok=True)
                    continue
                where = f" on port {other['port']}" if other.get("port") else ""
                raise InputError(f"the project is already open in `faom ui` (process {other.get('pid', '?')} on "
                                 f"{other.get('host', '?')}{where}); close that one first (or delete {LOCK_NAME} "
                                 "if it crashed)", self.path.parent) from None
            with os.fdopen(fd, "w") as f:
                json.dump(self.info, f)
            self.held = True
            return self
        raise InputError("cannot take the project lock", self.path)

    def update(self, **info) -> None:
        """Add to what the lock file says (e.g. the port actually served)."""
        if self.held:
            self.info.update(info)
            from reart_data.io import atomic_write_text

            atomic_write_text(self.path, json.dumps(self.info))

    def _read(self) -> dict:
        try:
            d = json.loads(self.path.read_text())
            return d if isinstance(d, dict) else {}
        except (OSError, ValueError):
            return {}

    def release(self) -> None:
        if self.held and self._read().get("pid") == self.info["pid"]:
            self.path.unlink(missing_ok=True)
        self.held = False

    def __enter__(self) -> ProjectLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


# ------------------------------------------------------------------------------------------- helpers


def _digest(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return ""


def camera_from_view(width: int, height: int, fov_y: float, T_canon_cam: np.ndarray, name: str = "page") -> dict:
    """A polygon step's ``camera`` (see :class:`faom.segment.ViewCamera`) for a pinhole view of
    ``width`` x ``height`` pixels, vertical field of view ``fov_y`` (radians), pose ``T_canon_cam``
    (OpenCV camera -> canonical frame). Pixel centres at integers: (0, 0) is the top-left pixel."""
    from reart_data.camera import Intrinsics

    f = (height / 2) / np.tan(fov_y / 2)
    k = Intrinsics(f, f, (width - 1) / 2, (height - 1) / 2, int(width), int(height))
    return ViewCamera(name, k, invert(np.asarray(T_canon_cam, float))).to_dict()


def screen_to_pixels(screen: np.ndarray, width: int, height: int) -> np.ndarray:
    """Screen positions in [0, 1] (OpenCV: x right, y down, (0, 0) the top-left corner) -> pixels."""
    s = np.asarray(screen, float).reshape(-1, 2)
    return s * [width, height] - 0.5


def simplify_path(uv: np.ndarray, min_step: float = 2.0) -> np.ndarray:
    """Drop points of a drawn path closer than ``min_step`` pixels to the previous kept one."""
    uv = np.asarray(uv, float).reshape(-1, 2)
    keep = [0]
    for i in range(1, len(uv)):
        if np.linalg.norm(uv[i] - uv[keep[-1]]) >= min_step:
            keep.append(i)
    return uv[keep]


@dataclass
class PartRow:
    name: str
    semantic: str
    faces: int
    area: float
    colour: tuple[int, int, int]


# ------------------------------------------------------------------------------------------- session


class Session:
    """One project open in the page (see the module docstring). Thread-safe: one edit at a time."""

    def __init__(self, model_dir: str | Path, export_dir: str | Path | None = None, lock: bool = True,
                 lock_info: dict | None = None):
        self.dir = Path(model_dir)
        self.project = Project.load(self.dir)
        self.lock = ProjectLock(self.dir, lock_info).acquire() if lock else None
        self.export_dir = Path(export_dir) if export_dir else self.dir / "export"
        self.undo_stack: list[tuple[str, dict]] = []
        self.redo_stack: list[tuple[str, dict]] = []
        self._mutex = threading.RLock()
        self._disk = _digest(self.project.path)
        self._meshes: dict[str, trimesh.Trimesh] | None = None
        self._seg = None
        self.last_check = None
        self.last_refine = None
        #: parts added on the page after segmentation began, not yet written: a part must have faces,
        #: so (like ``faom segment --part P --semantic S``) its first step writes it (name -> semantic)
        self.pending_parts: dict[str, str] = {}

    def close(self) -> None:
        if self.lock is not None:
            self.lock.release()

    # ------------------------------------------------------------------------ reading
    @property
    def data(self) -> dict:
        return self.project.data

    def segmentation(self):
        if self._seg is None and self.project.is_scan and self.segmented:
            self._seg = self.project.segmentation()
        return self._seg

    @property
    def segmented(self) -> bool:
        """Whether the parts have faces (an imported project, or a scan with segmentation steps)."""
        return not self.project.is_scan or bool(self.data["segmentation"]["steps"])

    def part_meshes(self) -> dict[str, trimesh.Trimesh]:
        """Part name -> mesh (canonical frame, rest), textured where the scan is; before the first
        segmentation step, the whole scan as its default part."""
        if self._meshes is None:
            if self.segmented:
                self._meshes = self.project.part_meshes()
            else:
                self._meshes = {self.data["segmentation"]["default"]: self.project.scan_mesh()}
        return self._meshes

    def part_rows(self) -> list[PartRow]:
        meshes = self.part_meshes()
        return [PartRow(n, self.project.semantics[n], len(meshes[n].faces) if n in meshes else 0,
                        float(meshes[n].area) if n in meshes else 0.0,
                        tuple(int(c) for c in PART_COLOURS[i % len(PART_COLOURS)]))
                for i, n in enumerate(self.project.part_names)]

    def part_choices(self) -> list[str]:
        """The parts a tool can give faces to: the project's, then those added on the page and not yet
        written (see ``pending_parts``)."""
        return [*self.project.part_names, *(n for n in self.pending_parts if n not in self.project.part_names)]

    def steps(self) -> list[str]:
        return [describe_step(s) for s in self.data.get("segmentation", {}).get("steps", [])]

    def bounds(self) -> np.ndarray:
        pts = np.concatenate([m.vertices for m in self.part_meshes().values()])
        return np.stack([pts.min(0), pts.max(0)])

    def named_view(self, name: str, size: int = 640):
        """The ``faom views`` camera ``name`` (a :class:`faom.segment.ViewCamera`)."""
        return view_camera(name, self.project.scan_bounds() if self.project.is_scan else self.bounds(), size)

    def articulated(self):
        """The project's ArticulatedModel, or None while the joints do not make a valid tree."""
        if not self.segmented or model_faults(self.data):
            return None
        return self.project.articulated(self.part_meshes())

    def display_poses(self, model, q: dict[str, float]) -> dict[str, np.ndarray]:
        """Per part, the transform that moves its rest mesh (canonical frame) to states ``q``."""
        poses, rest = model.link_poses(q), model.link_poses({})
        return {n: poses[n] @ invert(rest[n]) for n in model.parts}

    # ------------------------------------------------------------------------ writing
    def _changed_on_disk(self) -> bool:
        return _digest(self.project.path) != self._disk

    def reload(self) -> str:
        """Read ``faom.yaml`` again (after the CLI changed it); the history is dropped."""
        with self._mutex:
            self.project = Project.load(self.dir)
            self._disk = _digest(self.project.path)
            self.undo_stack.clear()
            self.redo_stack.clear()
            self._invalidate()
            return f"reloaded {self.project.path}"

    def _invalidate(self) -> None:
        self._meshes = None
        self._seg = None

    def _commit(self, data: dict, label: str, history: bool = True) -> None:
        """Validate ``data``, run the segmentation on it, then write it; nothing is written on failure."""
        if self._changed_on_disk():
            raise InputError(f"{ANNOTATION} was changed by another writer since this page read it; press Reload "
                             "to read it again (your edit was not saved)", self.project.path)
        data = validate(data, self.project.path, self.dir)
        trial = Project(self.dir, data)
        seg = trial.segmentation() if trial.is_scan and data["segmentation"]["steps"] else None
        before = self.project.data
        trial.save()
        self._disk = _digest(trial.path)
        if history:
            self.undo_stack.append((label, before))
            del self.undo_stack[:-MAX_HISTORY]
            self.redo_stack.clear()
        self.project = trial
        self._invalidate()
        self._seg = seg
        log.info("%s: %s", trial.path, label)

    def edit(self, label: str, change) -> str:
        """Apply ``change(data)`` (it edits a deep copy of the annotation in place) and write it."""
        with self._mutex:
            data = copy.deepcopy(self.data)
            change(data)
            self._commit(data, label)
            return label

    def undo(self) -> str:
        with self._mutex:
            if not self.undo_stack:
                raise InputError("nothing to undo")
            label, data = self.undo_stack[-1]
            current = self.project.data
            self._commit(data, f"undo {label}", history=False)
            self.undo_stack.pop()
            self.redo_stack.append((label, current))
            return f"undid: {label}"

    def redo(self) -> str:
        with self._mutex:
            if not self.redo_stack:
                raise InputError("nothing to redo")
            label, data = self.redo_stack[-1]
            current = self.project.data
            self._commit(data, f"redo {label}", history=False)
            self.redo_stack.pop()
            self.undo_stack.append((label, current))
            return f"redid: {label}"

    # ------------------------------------------------------------------------ frame
    def edit_frame(self, flip_x: bool = False, rotate_z_deg: float = 0.0, propose: bool = False) -> str:
        """``faom frame --flip-x | --rotate-z D | --propose`` (:meth:`faom.project.Project.edit_frame`):
        segmentation steps and joints move with the frame."""
        what = "re-proposed" if propose else ("flipped (front <-> back)" if flip_x else f"turned {rotate_z_deg:g} deg")
        return self.edit(f"frame {what}", lambda d: Project(self.dir, d).edit_frame(
            propose=propose, flip_x=flip_x, rotate_z_deg=rotate_z_deg))

    # ------------------------------------------------------------------------ segmentation
    def _need_part(self, part: str) -> None:
        if part not in self.part_choices():
            raise InputError(f"unknown part {part!r} (parts: {', '.join(self.part_choices())})", self.project.path)
        if not self.project.is_scan:
            raise InputError("this project has part meshes (imported); there is nothing to segment", self.project.path)

    def _step_edit(self, label: str, part: str | None, step: dict) -> str:
        """Write one step (and its part, when the part is still pending) in one edit."""
        def change(d: dict) -> None:
            if part in self.pending_parts and part not in [p["name"] for p in d["parts"]]:
                d["parts"].append({"name": part, "semantic": self.pending_parts[part]})
            d["segmentation"]["steps"].append(copy.deepcopy(step))

        msg = self.edit(label, change)
        self.pending_parts.pop(part, None)
        return msg

    def add_step(self, step: dict) -> str:
        """Append one segmentation step (the schema of :mod:`faom.project`) and run the segmentation."""
        if "part" in step:
            self._need_part(step["part"])
        return self._step_edit(f"segment: {describe_step(step)}", step.get("part"), step)

    def add_part(self, name: str, semantic: str) -> str:
        """``faom segment --part NAME --semantic S``: a new part. Before the first segmentation step it is
        written at once (empty); after, a part without faces is refused, so it waits on the page for
        its first step (``pending_parts``), which writes both, as the CLI does."""
        if name in self.part_choices():
            raise InputError(f"part {name!r} exists already")
        self.project.template.slot(semantic)
        if not (self.project.is_scan and self.data["segmentation"]["steps"]):
            return self.edit(f"new part {name} ({semantic})",
                             lambda d: d["parts"].append({"name": name, "semantic": semantic}))
        trial = copy.deepcopy(self.data)
        trial["parts"].append({"name": name, "semantic": semantic})
        validate(trial, self.project.path, self.dir)   # the name and semantic, as the edit would check them
        self.pending_parts[name] = semantic
        return f"new part {name} ({semantic}): its first segmentation step writes it"

    def plane_step(self, part: str, origin, normal) -> str:
        n = np.asarray(normal, float)
        return self.add_step({"op": "plane", "part": part, "origin": np.asarray(origin, float).tolist(),
                              "normal": (n / np.linalg.norm(n)).tolist()})

    def box_step(self, part: str, center, size, R=None) -> str:
        st = {"op": "box", "part": part, "center": np.asarray(center, float).tolist(),
              "size": np.abs(np.asarray(size, float)).tolist()}
        if R is not None and not np.allclose(R, np.eye(3), atol=1e-9):
            st["rpy"] = matrix_to_rpy(np.asarray(R, float)).tolist()
        return self.add_step(st)

    def polygon_step(self, part: str, points_px, camera: dict) -> str:
        """A polygon drawn on the page (lasso or rectangle), in the pixels of ``camera`` (a view of the page)."""
        pts = np.asarray(points_px, float).reshape(-1, 2)
        if len(pts) < 3:
            raise InputError(f"a polygon needs at least 3 corners, got {len(pts)}: draw a larger shape")
        return self.add_step({"op": "polygon", "part": part, "view": str(camera.get("view", "page")),
                              "points": np.round(pts, 3).tolist(), "camera": camera})

    def component_step(self, part: str, seed, within: str | None = None) -> str:
        st = {"op": "components", "part": part, "seeds": [np.asarray(seed, float).tolist()]}
        if within:
            st["within"] = within
        return self.add_step(st)

    def brush_step(self, part: str, scan_faces) -> str:
        """A brush stroke: the scan faces it touched go to ``part`` (a ``labels`` step over the scan's
        faces, written to ``labels/brush_<n>.txt``; ``-`` leaves a face as it is)."""
        self._need_part(part)
        faces = np.unique(np.asarray(scan_faces, dtype=np.int64))
        n_scan = len(self.project.scan_mesh().faces)
        if len(faces) == 0:
            raise InputError("the brush touched no face of the model")
        lines = np.full(n_scan, "-", dtype=object)
        lines[faces] = part
        k = 1 + sum(1 for s in self.data["segmentation"]["steps"] if s["op"] == "labels")
        name = f"labels/brush_{k}_{hashlib.sha256(faces.tobytes()).hexdigest()[:8]}.txt"
        path = self.dir / name
        from reart_data.io import atomic_write_text

        existed = path.exists()
        atomic_write_text(path, "\n".join(lines) + "\n")
        try:
            return self._step_edit(f"brush: {len(faces)} scan faces -> {part}", part, {"op": "labels", "file": name})
        except BaseException:
            if not existed:
                path.unlink(missing_ok=True)
            raise

    def pick(self, ray_origin, ray_direction, poses: dict[str, np.ndarray] | None = None):
        """The first surface hit by a ray (canonical frame): (point, part, scan face, point at rest) or
        None. ``poses`` are the parts' display transforms (the model as the sliders show it)."""
        best = None
        o, d = np.asarray(ray_origin, float), np.asarray(ray_direction, float)
        seg = self.segmentation()
        for n, m in self.part_meshes().items():
            T = np.eye(4) if poses is None else poses.get(n, np.eye(4))
            Ti = invert(T)
            lo, ld = Ti[:3, :3] @ o + Ti[:3, 3], Ti[:3, :3] @ d
            locs, _, tri = m.ray.intersects_location([lo], [ld], multiple_hits=False)
            if len(locs):
                t = float(np.linalg.norm(locs[0] - lo))
                if best is None or t < best[0]:
                    scan_face = None
                    if seg is not None and "origin_faces" in m.metadata:
                        scan_face = int(m.metadata["origin_faces"][tri[0]])
                    best = (t, T[:3, :3] @ locs[0] + T[:3, 3], n, scan_face, locs[0])
        if best is None:
            return None
        return best[1], best[2], best[3], best[4]

    def faces_near(self, points, radius: float) -> np.ndarray:
        """Scan faces with a corner within ``radius`` of any of ``points`` (rest pose, canonical frame)."""
        from scipy.spatial import cKDTree

        scan = self.project.scan_mesh()
        tree = cKDTree(np.asarray(points, float).reshape(-1, 3))
        d, _ = tree.query(scan.triangles_center)
        return np.where(d <= radius)[0]

    def undo_segment_step(self) -> str:
        """``faom segment --undo``."""
        if not self.data["segmentation"]["steps"]:
            raise InputError("there is no segmentation step to undo", self.project.path)
        return self.edit("segment --undo", lambda d: d["segmentation"]["steps"].pop())

    # ------------------------------------------------------------------------ joints
    def set_joint(self, spec: JointSpec) -> str:
        for role in ("parent", "child"):
            v = getattr(spec, role)
            if v not in self.project.part_names:
                raise InputError(f"unknown {role} part {v!r} (parts: {', '.join(self.project.part_names)})")
        if spec.type in ("revolute", "prismatic"):
            if spec.lower is None or spec.upper is None or not spec.lower <= spec.upper:
                raise InputError(f"a {spec.type} joint needs limits lower <= upper, got [{spec.lower}, {spec.upper}]")
        na = float(np.linalg.norm(spec.axis))
        if spec.movable and na < 1e-12:
            raise InputError("the joint axis is zero")
        if na > 0:
            spec.axis = spec.axis / na

        def change(d: dict) -> None:
            p = Project(self.dir, d)
            p.set_joint(spec)

        return self.edit(f"joint {spec.name}: {spec.type} {spec.parent} -> {spec.child}", change)

    def propose_joint(self, name: str, jtype: str, parent: str, child: str, limits=None) -> tuple[str, list[str]]:
        """``faom joint --propose``: the library's proposal, written as the joint."""
        from .joints import propose_joint

        for role, v in (("parent", parent), ("child", child)):
            if v not in self.project.part_names:
                raise InputError(f"unknown {role} part {v!r} (parts: {', '.join(self.project.part_names)})")
        if parent == child:
            raise InputError(f"a joint joins two parts; parent and child are both {parent!r}")
        spec, notes = propose_joint(self.project, name, jtype, parent, child, limits, cache=True)
        return self.set_joint(spec), notes

    def remove_joint(self, name: str) -> str:
        self.project.joint(name)
        return self.edit(f"remove joint {name}", lambda d: d.__setitem__(
            "joints", [j for j in d["joints"] if j["name"] != name]))

    # ------------------------------------------------------------------------ check / refine / export
    def check(self, volume: bool = True):
        """``faom check``: the report (:class:`faom.check.CheckReport`)."""
        from .check import check_project

        with self._mutex:
            self.last_check = check_project(self.project, volume=volume)
            return self.last_check

    def findings(self, joint: str, n_points: int = 6000) -> dict[str, np.ndarray]:
        """Where a joint's check fails, drawn on the model: the child's samples that sink into the
        static parts at the worst state of the sweep ("pen", canonical frame at rest), and the
        contact samples that drift off their parent ("gap")."""
        from .sweep import Sweeper, motion

        j = self.project.joint(joint)
        model = self.articulated()
        if model is None or not j.movable:
            return {"pen": np.zeros((0, 3)), "gap": np.zeros((0, 3))}
        sw = Sweeper(model, j.name, n_points=n_points, meshes=self.part_meshes())
        lo, hi = j.range()
        res = sw.run(j.origin, j.axis, lo, hi, j.type, n_steps=12)
        q = float(res.states[int(np.argmax(res.pen_depth))]) if res.max_pen > 0 else hi
        T = motion(j.type, j.origin, j.axis / np.linalg.norm(j.axis), q)
        cur = sw.points @ T[:3, :3].T + T[:3, 3]
        deeper = sw.depth(cur) - sw.depth0
        pen = sw.points[deeper > 1e-3 * sw.diag]
        contact = sw.contact_mask()
        qg = float(res.states[int(np.argmax(res.gap))]) if len(res.gap) else hi
        Tg = motion(j.type, j.origin, j.axis / np.linalg.norm(j.axis), qg)
        pc = sw.points[contact]
        dg = sw._dist(sw._parent_scene, pc @ Tg[:3, :3].T + Tg[:3, 3])
        gap = pc[np.abs(dg - sw.d0_parent[contact]) > 0.5 * 0.01 * sw.diag]
        return {"pen": pen, "gap": gap, "state": q}

    def refine(self, joints: list[str] | None = None):
        """``faom refine``: fit the axis lines, tighten the limits; the rows of before/after figures."""
        from .refine import refine_project

        with self._mutex:
            trial = Project(self.dir, copy.deepcopy(self.data))
            rows = refine_project(trial, joints=joints, save=False)
            new = trial.data
            self._commit(new, "refine " + ", ".join(r.joint for r in rows))
            self.last_refine = rows
            return rows

    def export(self):
        """``faom export MODEL --out EXPORT_DIR --force``; the export folder is fixed when the page
        starts (``faom ui --export``), the page cannot name another."""
        from .urdf_io import export_package

        with self._mutex:
            if self._changed_on_disk():
                raise InputError(f"{ANNOTATION} was changed by another writer since this page read it; press "
                                 "Reload first", self.project.path)
            return export_package(self.project, self.export_dir, force=True)


__all__ = ["LOCK_NAME", "PART_COLOURS", "PartRow", "ProjectLock", "Session", "camera_from_view",
           "screen_to_pixels", "simplify_path"]
