"""Reading a URDF package safely: hardened XML, element readers, asset paths and mesh files.

Everything here refuses bad input with an :class:`~reart_data.errors.InputError` naming the file:
XML is parsed without entity expansion, DTD loading or network access; mesh and texture paths
must stay inside the model folder (the URDF's folder); meshes must be finite and have faces.

Mesh formats: OBJ (+ MTL + textures), PLY, STL, OFF, GLB/GLTF through trimesh; FBX through the
``assimp`` command-line tool (Debian package ``assimp-utils``), converted once to OBJ in a cache
folder keyed by the file's hash (:func:`cache_dir`). FBX vertices are read as stored (assimp
applies the node transforms but not the file's unit), scaled to metres by the file's
``UnitScaleFactor`` / 100 and mapped into the link frame with :data:`R_LINK_FBX`.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import shutil
import struct
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from lxml import etree
from trimesh.resolvers import Resolver

from .errors import InputError
from .io import cache_dir
from .transforms import make_T, rpy_to_matrix

log = logging.getLogger(__name__)

MAX_URDF_BYTES = 64 * 2**20
MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf", ".fbx")
DEFAULT_RGBA = (0.7, 0.7, 0.7, 1.0)

# FBX raw coordinates -> URDF link frame: (x, y, z) <- (z, x, y). The convention of Unity's URDF
# exporter (FBX is read Y-up with x mirrored into Unity, whose ROS export maps Unity (x, y, z) to
# (z, -x, y)); checked on seed_faom/box2, whose hinge only lies on the lid's back edge this way.
R_LINK_FBX = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

# "<!ENTITY" as UTF-8 / ASCII and as UTF-16 (either byte order), whitespace allowed after "<!"
_ENTITY_DECLARATIONS = tuple(
    re.compile(re.escape("<!".encode(enc)) + rb"(?:\s|\x00)*" + re.escape("ENTITY".encode(enc)))
    for enc in ("utf-8", "utf-16-le", "utf-16-be"))
_FBX_RECIPE = b"reart-data fbx->obj v1"  # part of the cache key: change it to invalidate old caches


# --------------------------------------------------------------------------------------------- XML


def parse_xml(path: str | Path) -> etree._Element:
    """Root element of an XML file, parsed with entity expansion, DTD loading and network off.

    Any ``<!ENTITY`` declaration is refused outright (URDF never needs one; it is how entity
    expansion bombs start), so a billion-laughs file fails at once instead of eating memory.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_URDF_BYTES:
            raise InputError(f"XML file is {size} bytes, over the {MAX_URDF_BYTES} byte limit", path)
        data = path.read_bytes()
    except OSError as err:
        raise InputError(f"cannot read the file: {err.strerror or err}", path) from None
    if any(pattern.search(data) for pattern in _ENTITY_DECLARATIONS):
        raise InputError("XML entity declarations are not allowed (entity-expansion risk)", path)
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False, load_dtd=False,
                             dtd_validation=False, remove_comments=True, remove_pis=True)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as err:
        msg = str(err).splitlines()[0] if str(err) else "syntax error"
        raise InputError(f"malformed XML: {msg}", path) from None
    if root is None:
        raise InputError("malformed XML: empty document", path)
    return root


def read_floats(elem: etree._Element, attr: str, n: int, where: str | Path, what: str,
                default: tuple[float, ...] | None = None) -> np.ndarray:
    """``n`` finite floats from a whitespace-separated attribute; ``default`` if it is absent."""
    text = elem.get(attr)
    if text is None:
        if default is None:
            raise InputError(f"{what}: missing attribute '{attr}'", where)
        return np.asarray(default, dtype=float)
    try:
        values = np.array([float(v) for v in text.split()], dtype=float)
    except ValueError:
        raise InputError(f"{what}: {attr}='{text}' is not {n} numbers", where) from None
    if values.shape != (n,) or not np.isfinite(values).all():
        raise InputError(f"{what}: {attr}='{text}' is not {n} finite numbers", where)
    return values


def read_float(elem: etree._Element, attr: str, where: str | Path, what: str,
               default: float | None = None) -> float | None:
    """One finite float attribute; ``default`` if absent."""
    if elem.get(attr) is None:
        return default
    return float(read_floats(elem, attr, 1, where, what)[0])


def read_origin(parent: etree._Element, where: str | Path, what: str) -> np.ndarray:
    """4x4 transform of a URDF ``<origin xyz rpy>`` child of ``parent`` (identity if absent)."""
    origin = parent.find("origin")
    if origin is None:
        return np.eye(4)
    xyz = read_floats(origin, "xyz", 3, where, what, default=(0.0, 0.0, 0.0))
    rpy = read_floats(origin, "rpy", 3, where, what, default=(0.0, 0.0, 0.0))
    return make_T(rpy_to_matrix(rpy), xyz)


# ------------------------------------------------------------------------------------ visuals


@dataclass(frozen=True, eq=False)
class UrdfVisual:
    """One ``<visual>`` of a link as written in the URDF, with its mesh path resolved.

    ``T_link_visual`` (4x4) places the geometry in the link frame; ``kind`` is ``mesh``, ``box``,
    ``cylinder`` or ``sphere``; ``path`` the mesh file (inside the model folder) and ``scale``
    its per-axis scale; ``size`` the primitive's box size / (radius, length) / (radius,);
    ``rgba`` the URDF material colour (None if none), used for meshes without colours of their own.
    """

    name: str | None
    T_link_visual: np.ndarray
    kind: str
    path: Path | None = None
    scale: np.ndarray | None = None
    size: tuple[float, ...] = ()
    rgba: np.ndarray | None = None


def read_materials(robot: etree._Element, where: str | Path) -> dict[str, np.ndarray]:
    """Robot-level named materials: name -> rgba (4,) in [0, 1] (materials without colour left out)."""
    out = {}
    for mat in robot.findall("material"):
        color = mat.find("color")
        if mat.get("name") and color is not None:
            out[mat.get("name")] = read_floats(color, "rgba", 4, where, f"material '{mat.get('name')}'")
    return out


def read_visuals(link: etree._Element, materials: dict[str, np.ndarray], model_dir: Path,
                 where: str | Path, tag: str = "visual") -> list[UrdfVisual]:
    """The ``<visual>`` elements of a ``<link>`` (``tag="collision"``: its ``<collision>`` ones, no
    colour), mesh paths resolved inside ``model_dir``."""
    name = link.get("name")
    out = []
    for i, vis in enumerate(link.findall(tag)):
        what = f"link '{name}' {tag} {i}"
        T = read_origin(vis, where, what)
        rgba = None
        mat = vis.find("material")
        if mat is not None:
            color = mat.find("color")
            if color is not None:
                rgba = read_floats(color, "rgba", 4, where, what + " material")
            elif mat.get("name") in materials:
                rgba = materials[mat.get("name")]
        geom = vis.find("geometry")
        shape = None if geom is None else next((g for g in geom if isinstance(g.tag, str)), None)
        if shape is None:
            raise InputError(f"{what}: no <geometry>", where)
        kind = shape.tag
        if kind == "mesh":
            filename = shape.get("filename")
            if not filename:
                raise InputError(f"{what}: <mesh> without a filename", where)
            path = resolve_asset_path(filename, model_dir, where, what)
            scale = read_floats(shape, "scale", 3, where, what, default=(1.0, 1.0, 1.0))
            if np.any(scale == 0):
                raise InputError(f"{what}: mesh scale {scale.tolist()} has a zero", where)
            out.append(UrdfVisual(vis.get("name"), T, "mesh", path=path, scale=scale, rgba=rgba))
        elif kind == "box":
            size = tuple(read_floats(shape, "size", 3, where, what))
            out.append(UrdfVisual(vis.get("name"), T, "box", size=size, rgba=rgba))
        elif kind == "cylinder":
            size = (read_float(shape, "radius", where, what), read_float(shape, "length", where, what))
            if None in size:
                raise InputError(f"{what}: <cylinder> needs radius and length", where)
            out.append(UrdfVisual(vis.get("name"), T, "cylinder", size=size, rgba=rgba))
        elif kind == "sphere":
            radius = read_float(shape, "radius", where, what)
            if radius is None:
                raise InputError(f"{what}: <sphere> needs a radius", where)
            out.append(UrdfVisual(vis.get("name"), T, "sphere", size=(radius,), rgba=rgba))
        else:
            raise InputError(f"{what}: unsupported geometry <{kind}>", where)
    return out


def resolve_asset_path(filename: str, model_dir: Path, where: str | Path, what: str) -> Path:
    """The file a URDF ``filename`` names, refusing absolute paths, URLs and paths leaving ``model_dir``.

    ``package://pkg/rest`` is looked up as ``model_dir/pkg/rest``, then ``model_dir/rest``.
    """
    root = model_dir.resolve()
    raw = filename.strip()
    if raw.startswith("package://"):
        rest = raw[len("package://"):]
        candidates = [rest]
        if "/" in rest:
            candidates.append(rest.split("/", 1)[1])
    elif "://" in raw:
        raise InputError(f"{what}: '{filename}': only relative paths and package:// are allowed", where)
    else:
        candidates = [raw]
    for rel in candidates:
        if rel.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:[\\/]", rel) or rel.startswith("~"):
            raise InputError(f"{what}: absolute path '{filename}' is not allowed (must be relative "
                             f"to the model folder)", where)
        path = (root / rel).resolve()
        if not path.is_relative_to(root):
            raise InputError(f"{what}: path '{filename}' leaves the model folder", where)
    for rel in candidates:
        path = (root / rel).resolve()
        if path.is_file():
            return path
    raise InputError(f"{what}: mesh file '{filename}' does not exist", where)


# --------------------------------------------------------------------------------------- meshes


class _ConfinedResolver(Resolver):
    """trimesh resolver: names relative to ``bases`` (tried in order), reads confined to ``roots``.

    Names that leave every root are recorded in ``escaped`` (the loader turns them into an
    InputError); names not found in ``missing``.
    """

    def __init__(self, bases: list[Path], roots: list[Path]):
        self.bases = [b.resolve() for b in bases]
        self.roots = [r.resolve() for r in roots]
        self.escaped: list[str] = []
        self.missing: list[str] = []

    def get(self, name: str) -> bytes:
        name = name.strip().replace("\\", "/")
        for base in self.bases:
            path = (base / name).resolve()
            if not any(path.is_relative_to(r) for r in self.roots):
                self.escaped.append(name)
                raise ValueError(f"'{name}' leaves the model folder")
            if path.is_file():
                return path.read_bytes()
        self.missing.append(name)
        raise FileNotFoundError(name)

    def write(self, name: str, data) -> None:
        raise OSError("read-only resolver")

    def namespaced(self, namespace: str) -> _ConfinedResolver:
        sub = _ConfinedResolver([b / namespace for b in self.bases], self.roots)
        sub.escaped, sub.missing = self.escaped, self.missing
        return sub

    def keys(self):
        return iter(())


def fbx_unit_scale(path: Path) -> float:
    """The FBX file's ``UnitScaleFactor`` (centimetres per file unit; FBX default 1.0)."""
    data = path.read_bytes()
    key = b"UnitScaleFactor"
    i = data.find(b"S" + struct.pack("<I", len(key)) + key)
    if i >= 0:  # binary FBX: P record "UnitScaleFactor", "double", "Number", "", D value
        j = i + 5 + len(key)
        try:
            for _ in range(3):
                if data[j:j + 1] != b"S":
                    raise ValueError
                j += 5 + struct.unpack("<I", data[j + 1:j + 5])[0]
            if data[j:j + 1] == b"D":
                return float(struct.unpack("<d", data[j + 1:j + 9])[0])
            if data[j:j + 1] == b"F":
                return float(struct.unpack("<f", data[j + 1:j + 5])[0])
        except (ValueError, struct.error):
            pass
    m = re.search(rb'"UnitScaleFactor"\s*,\s*"[^"]*"\s*,\s*"[^"]*"\s*,\s*"[^"]*"\s*,\s*([-+0-9.eE]+)', data)
    if m:
        return float(m.group(1))
    log.warning("%s: no UnitScaleFactor found; taking the FBX default 1 (centimetres)", path)
    return 1.0


def fbx_to_obj(path: Path) -> Path:
    """OBJ (+ MTL) of an FBX file made by ``assimp export``, cached under :func:`cache_dir`.

    The cache entry is keyed by the SHA-256 of the file (and the conversion recipe) and written
    atomically (a temporary folder renamed into place), so concurrent loaders are safe.
    """
    exe = shutil.which("assimp")
    digest = hashlib.sha256(_FBX_RECIPE + path.read_bytes()).hexdigest()[:24]
    target = cache_dir() / "fbx" / digest
    obj = target / (path.stem + ".obj")
    if obj.is_file():
        return obj
    if exe is None:
        raise InputError("FBX meshes need the 'assimp' command-line tool (Debian: apt-get install "
                         "assimp-utils), which is not installed", path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{digest}.", dir=target.parent))
    except OSError as err:
        raise InputError(f"cannot write the FBX conversion cache {target.parent} ({err.strerror}); "
                         "set REART_CACHE_DIR to a writable folder", path) from None
    try:
        try:
            run = subprocess.run([exe, "export", str(path), str(tmp / obj.name)], capture_output=True,
                                 text=True, timeout=600)
        except subprocess.TimeoutExpired:
            raise InputError("assimp took over 600 s to convert it", path) from None
        if run.returncode != 0 or not (tmp / obj.name).is_file():
            lines = (run.stderr or run.stdout or "no output").strip().splitlines()
            raise InputError(f"assimp could not convert it: {lines[-1] if lines else 'no output'}", path)
        try:
            os.replace(tmp, target)
        except OSError:  # another process got there first
            if not obj.is_file():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    log.info("%s: converted with assimp into %s", path, target)
    return obj


def load_mesh_file(path: Path, model_dir: Path, fbx_rotation: np.ndarray = R_LINK_FBX
                   ) -> list[trimesh.Trimesh]:
    """Triangle meshes of one mesh file, in the file's frame (FBX: mapped by ``fbx_rotation`` and
    scaled to metres), each with one visual: a texture (uv + image) or per-vertex colours, or no
    colour at all (``visual.kind is None``: the caller paints it). Refuses files without faces,
    with NaN vertices, or whose textures lie outside ``model_dir``."""
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InputError(f"unsupported mesh format '{suffix}' (supported: {', '.join(MESH_SUFFIXES)})", path)
    T = np.eye(4)
    if suffix == ".fbx":
        obj = fbx_to_obj(path)
        resolver = _ConfinedResolver([obj.parent, path.parent], [obj.parent, model_dir])
        scale = fbx_unit_scale(path) / 100.0
        if scale != 1.0:
            log.info("%s: FBX UnitScaleFactor -> vertices scaled by %g to metres", path, scale)
        T[:3, :3] = np.asarray(fbx_rotation, dtype=float) * scale
        source, file_type = obj, "obj"
    else:
        resolver = _ConfinedResolver([path.parent], [model_dir])
        source, file_type = path, suffix[1:]
    try:
        with open(source, "rb") as f:
            scene = trimesh.load_scene(f, file_type=file_type, resolver=resolver, process=False)
    except InputError:
        raise
    except Exception as err:  # trimesh raises many kinds; the user needs one line
        raise InputError(f"cannot read the mesh: {type(err).__name__}: {err}".splitlines()[0], path) from None
    if resolver.escaped:
        raise InputError(f"texture or material path '{resolver.escaped[0]}' leaves the model folder", path)
    if resolver.missing:
        log.warning("%s: material/texture file(s) not found: %s", path,
                    ", ".join(sorted(set(resolver.missing))))
    meshes = []
    for geom in scene.dump(concatenate=False):
        if not isinstance(geom, trimesh.Trimesh):
            log.info("%s: skipping non-triangle geometry %s", path, type(geom).__name__)
            continue
        if len(geom.faces) == 0:
            continue
        check_mesh(geom, path)
        mesh = _normalise_visual(geom)
        if not np.allclose(T, np.eye(4)):
            mesh.apply_transform(T)
        meshes.append(mesh)
    if not meshes:
        raise InputError("mesh has no faces (a point cloud or an empty file)", path)
    return meshes


def check_mesh(mesh: trimesh.Trimesh, where: str | Path) -> None:
    """Refuse a mesh with no faces, non-finite vertices or faces indexing missing vertices."""
    if len(mesh.faces) == 0:
        raise InputError("mesh has no faces", where)
    if not np.isfinite(mesh.vertices).all():
        raise InputError("mesh has NaN or infinite vertex coordinates", where)
    if mesh.faces.min() < 0 or mesh.faces.max() >= len(mesh.vertices):
        raise InputError("mesh faces index vertices that do not exist", where)


def _normalise_visual(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """One of three visuals: texture (uv per vertex + image), vertex colours, or none.

    Materials without an image become vertex colours of their main (diffuse) colour; face colours
    become vertex colours by giving every face its own vertices.
    """
    visual = mesh.visual
    if isinstance(visual, trimesh.visual.TextureVisuals):
        material = visual.material
        image = getattr(material, "image", None)
        if image is None:
            image = getattr(material, "baseColorTexture", None)
        uv = visual.uv
        if image is not None and uv is not None and len(uv) == len(mesh.vertices):
            if image.mode not in ("RGB", "RGBA"):
                image = image.convert("RGBA" if "A" in image.mode else "RGB")
            mat = trimesh.visual.material.SimpleMaterial(image=image, diffuse=(255, 255, 255, 255))
            mesh.visual = trimesh.visual.TextureVisuals(uv=np.asarray(uv, dtype=float), material=mat)
            return mesh
        color = getattr(material, "main_color", None)
        if color is None:
            mesh.visual = trimesh.visual.ColorVisuals(mesh)
        else:
            colors = np.tile(np.asarray(color, dtype=np.uint8)[:4], (len(mesh.vertices), 1))
            mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=colors)
        return mesh
    if isinstance(visual, trimesh.visual.ColorVisuals) and visual.kind == "face":
        face_colors = np.asarray(visual.face_colors)
        mesh = trimesh.Trimesh(mesh.vertices[mesh.faces].reshape(-1, 3),
                               np.arange(3 * len(mesh.faces)).reshape(-1, 3), process=False)
        mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=np.repeat(face_colors, 3, axis=0))
    return mesh


def primitive_mesh(visual: UrdfVisual) -> trimesh.Trimesh:
    """Triangle mesh of a box / cylinder / sphere visual, centred on its origin (URDF convention)."""
    if visual.kind == "box":
        return trimesh.creation.box(extents=visual.size)
    if visual.kind == "cylinder":
        radius, length = visual.size
        return trimesh.creation.cylinder(radius=radius, height=length, sections=48)
    return trimesh.creation.icosphere(subdivisions=3, radius=visual.size[0])
