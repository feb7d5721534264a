"""Reading a raw scan and refusing bad ones: empty, NaN, non-manifold, missing textures, wrong unit.

A *scan* is one triangle mesh (OBJ + MTL + texture, PLY, STL, GLB, ...) in the scanner's frame.
It is read through :func:`reart_data.urdf.load_mesh_file` (one visual per mesh: texture + uv,
vertex colours, or none; several materials are concatenated into one mesh with trimesh's texture
packing) and checked here; every refusal is one :class:`~reart_data.errors.InputError` line.

Units. Scans are expected in metres. ``units="auto"`` compares the bounding-box diagonal with the
category's size range (:attr:`faom.templates.Template.size_range_m`): a diagonal a thousand times
too large is a scan in millimetres, refused with a message that says so (re-run with
``units="mm"``, which scales by 0.001). ``units="normalised"`` (PartNet-Mobility models, about 1-2
units across) skips the check and keeps the numbers.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from reart_data.errors import InputError
from reart_data.urdf import load_mesh_file

from .templates import Template

log = logging.getLogger(__name__)

UNITS = ("auto", "m", "mm", "cm", "normalised")
_SCALE = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "normalised": 1.0}


@dataclass
class ScanInfo:
    """What :func:`load_scan` found: the unit it decided on and the metres per scan unit applied."""

    path: Path
    units: str
    m_per_unit: float
    faces: int
    diagonal: float
    textured: bool
    colored: bool


def referenced_files(path: Path) -> list[tuple[Path, Path]]:
    """(file that names it, referenced file) for an OBJ's ``mtllib`` and its MTLs' texture maps."""
    if path.suffix.lower() != ".obj":
        return []
    out: list[tuple[Path, Path]] = []
    try:
        text = path.read_text(errors="replace")
    except OSError as err:
        raise InputError(f"cannot read the file: {err.strerror or err}", path) from None
    for m in re.finditer(r"^\s*mtllib\s+(.+?)\s*$", text, flags=re.M):
        mtl = (path.parent / m.group(1)).resolve()
        out.append((path, mtl))
        if mtl.is_file():
            for t in re.finditer(r"^\s*(?:map_Kd|map_Ka|map_d|map_bump|bump)\s+(?:-\S+\s+\S+\s+)*(.+?)\s*$",
                                 mtl.read_text(errors="replace"), flags=re.M):
                out.append((mtl, (mtl.parent / t.group(1)).resolve()))
    return out


def check_manifold(mesh: trimesh.Trimesh, where: str | Path) -> None:
    """Refuse a mesh with an edge shared by more than two faces (vertices merged by position)."""
    plain = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), process=False)
    plain.merge_vertices(merge_tex=True, merge_norm=True)
    edges = np.sort(plain.edges, axis=1)
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    bad = counts > 2
    if bad.any():
        e = uniq[np.argmax(bad)]
        p = plain.vertices[e].mean(axis=0)
        raise InputError(f"mesh is non-manifold: {int(bad.sum())} edge(s) are shared by more than two faces "
                         f"(e.g. the edge at ({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g})); repair it (e.g. MeshLab "
                         "'Repair non manifold edges') or pass allow_nonmanifold / --allow-nonmanifold", where)


def guess_units(diagonal: float, template: Template | None) -> str | None:
    """'mm' or 'cm' where a diagonal (in file units) fits the category only after that scaling."""
    lo, hi = template.size_range_m if template is not None else (0.02, 3.0)
    if lo / 3 <= diagonal <= hi * 3:
        return None
    for unit in ("mm", "cm"):
        if lo / 3 <= diagonal * _SCALE[unit] <= hi * 3:
            return unit
    return None


def load_scan(path: str | Path, units: str = "auto", template: Template | None = None,
              allow_nonmanifold: bool = False, require_texture: bool = False) -> tuple[trimesh.Trimesh, ScanInfo]:
    """Read and check one scan; return it in metres (or normalised units) and what was found.

    Refused, one message each: a missing or unreadable file, a mesh with no faces (or a point
    cloud), NaN / infinite vertices, a non-manifold mesh (unless ``allow_nonmanifold``), an MTL
    or texture the file names but that does not exist, no texture when ``require_texture``, and
    a diagonal that says millimetres (or centimetres) while ``units="auto"``.
    """
    path = Path(path)
    if units not in UNITS:
        raise InputError(f"unknown units {units!r}; choose one of {', '.join(UNITS)}")
    if not path.is_file():
        raise InputError("scan file does not exist", path)
    for owner, ref in referenced_files(path):
        if not ref.is_file():
            kind = "material library" if ref.suffix.lower() == ".mtl" else "texture"
            raise InputError(f"missing texture: the {kind} '{ref.name}' named by {owner.name} does not exist "
                             f"(looked in {ref.parent})", path)
    if path.suffix.lower() in (".ply", ".obj"):
        _refuse_nan_text(path)
    if path.suffix.lower() == ".obj":
        _refuse_bad_obj_faces(path)
    meshes = load_mesh_file(path, path.parent)
    mesh = meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)
    if len(mesh.faces) == 0:
        raise InputError("mesh is empty: it has no faces", path)
    if not np.isfinite(mesh.vertices).all():
        bad = int((~np.isfinite(mesh.vertices)).any(axis=1).sum())
        raise InputError(f"mesh has {bad} vertices with NaN or infinite coordinates", path)
    areas = mesh.area_faces
    if not np.isfinite(areas).all() or areas.sum() <= 0:
        raise InputError("mesh has no area (all faces degenerate)", path)
    if not allow_nonmanifold:
        check_manifold(mesh, path)
    textured = isinstance(mesh.visual, trimesh.visual.TextureVisuals)
    colored = mesh.visual.kind == "vertex"
    if require_texture and not textured:
        raise InputError("missing texture: the scan has no texture map (and require_texture is set)", path)
    if not textured and not colored:
        log.warning("%s: the scan has no texture and no vertex colours; parts will render grey", path)
    diagonal = float(np.linalg.norm(mesh.extents))
    if units == "auto":
        guess = guess_units(diagonal, template)
        if guess is not None:
            cat = f"a {template.category}" if template is not None else "a hand-scale object"
            lo, hi = template.size_range_m if template is not None else (0.02, 3.0)
            raise InputError(f"wrong unit: the scan is {diagonal:.4g} units across, but {cat} is {lo:g}-{hi:g} m; "
                             f"it looks like a scan in {'millimetres' if guess == 'mm' else 'centimetres'}: "
                             f"re-run with --units {guess} (scales by {_SCALE[guess]:g})", path)
        units = "m"
    scale = _SCALE[units]
    if scale != 1.0:
        mesh.apply_scale(scale)
        diagonal *= scale
    if template is not None and units == "m":
        lo, hi = template.size_range_m
        if not lo / 3 <= diagonal <= hi * 3:
            log.warning("%s: %.4g m across is unusual for a %s (%g-%g m)", path, diagonal, template.category, lo, hi)
    info = ScanInfo(path, units, scale, len(mesh.faces), diagonal, textured, colored)
    return mesh, info


def _refuse_bad_obj_faces(path: Path) -> None:
    """An OBJ face naming a vertex the file does not have (``f 1 2 9`` with 8 vertices; 0;
    negative indices past the start): refused naming the line."""
    try:
        with open(path, "rb") as f:
            total = sum(1 for line in f if line.startswith(b"v "))
    except OSError as err:
        raise InputError(f"cannot read the file: {err.strerror or err}", path) from None
    n_vertices = 0
    try:
        with open(path, "rb") as f:
            for line_no, line in enumerate(f, 1):
                if line.startswith(b"v "):
                    n_vertices += 1
                elif line.startswith(b"f "):
                    for corner in line.split()[1:]:
                        head = corner.split(b"/")[0]
                        try:
                            k = int(head)
                        except ValueError:
                            raise InputError(f"line {line_no}: face corner {corner.decode(errors='replace')!r} "
                                             "is not a vertex index", path) from None
                        if k == 0 or k > total or -k > n_vertices:
                            raise InputError(f"line {line_no}: a face uses vertex {k}, but the file has "
                                             f"{total} vertices", path)
    except OSError as err:
        raise InputError(f"cannot read the file: {err.strerror or err}", path) from None


def _refuse_nan_text(path: Path) -> None:
    """NaN in a text OBJ/PLY: trimesh may drop or keep such vertices, so look at the text first."""
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError as err:
        raise InputError(f"cannot read the file: {err.strerror or err}", path) from None
    if path.suffix.lower() == ".ply" and b"binary" in head.split(b"end_header")[0]:
        return
    pattern = re.compile(rb"^v\s.*\b(nan|inf)\b", re.I | re.M) if path.suffix.lower() == ".obj" \
        else re.compile(rb"\b(nan|inf)\b", re.I)
    data = path.read_bytes()
    m = pattern.search(data)
    if m:
        line = data.count(b"\n", 0, m.start()) + 1
        raise InputError(f"mesh has NaN or infinite vertex coordinates (line {line})", path)
