"""What ``faom ui`` draws: a part's display mesh, decimated for the browser's renderer.

A browser without a GPU draws in software (chromium's llvmpipe or SwiftShader), and its time per
frame grows with the faces drawn and the canvas's pixels: 100k faces take 0.15-1 s a frame there
(bench/faom_ui.py), too slow for a slider. So the page draws each part through a *display mesh* of at most its share of
:data:`DISPLAY_FACES` faces, and keeps the full-resolution part for everything else: every edit,
the picking rays, the brush, check and refine all use :meth:`faom.ui_state.Session.part_meshes`.

A display mesh is the part's mesh with its vertices merged by position (so the UV seams do not
open), its texture sampled into vertex colours, then decimated by Open3D's quadric error
decimation (``simplify_quadric_decimation``; the colours go with the vertices). Each part is
decimated on its own, so no face changes part. The result is cached per part geometry (a digest
of its vertices and faces), so a joint edit, check or refine redraws without decimating again,
and undo back to a segmentation finds it still there.

Units and frames: the part's (canonical frame, metres); colours RGB(A) 0-255.
"""

from __future__ import annotations

import hashlib
import logging
from collections import OrderedDict

import numpy as np
import trimesh

log = logging.getLogger(__name__)

#: The page's default budget of faces drawn, all parts together (``faom ui --display-faces``): a
#: slider move drawn 1.2-3.6x sooner than with 100k faces in software WebGL (bench/faom_ui.py; the
#: rest of a frame there grows with the browser window), still a close look at the scan
DISPLAY_FACES = 20_000
DISPLAY_TEXTURE = 1024  # longest side of the texture sent to the page (pixels)
MODES = ("texture + parts", "texture", "part colours")
_CACHE_SIZE = 32


def face_budgets(face_counts: dict[str, int], total: int | None) -> dict[str, int | None]:
    """Per part, the faces its display mesh may have (None: draw it whole). ``total`` shared in
    proportion to the parts' face counts; None (or a model within it) draws every part whole."""
    n = sum(face_counts.values())
    if total is None or n <= total:
        return {k: None for k in face_counts}
    return {k: (None if c <= max(1, round(total * c / n)) else max(4, round(total * c / n)))
            for k, c in face_counts.items()}


def _digest(mesh: trimesh.Trimesh) -> str:
    h = hashlib.sha1(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return h.hexdigest()


def _texture_image(mesh: trimesh.Trimesh):
    vis = mesh.visual
    if vis.kind != "texture" or getattr(vis, "uv", None) is None:
        return None
    return getattr(getattr(vis, "material", None), "image", None)


def vertex_colours(mesh: trimesh.Trimesh) -> np.ndarray | None:
    """The texture sampled at each vertex's UV, (n_vertices, 3) uint8; None without a texture."""
    image = _texture_image(mesh)
    if image is None:
        return None
    return trimesh.visual.color.uv_to_color(np.asarray(mesh.visual.uv, float), image)[:, :3]


def decimate(mesh: trimesh.Trimesh, faces: int) -> trimesh.Trimesh:
    """``mesh`` with about ``faces`` faces (Open3D's quadric decimation), its vertices merged by
    position first; the texture, if any, as vertex colours (``visual.vertex_colors``)."""
    import open3d as o3d

    colours = vertex_colours(mesh)
    if colours is None and mesh.visual.kind == "vertex":
        colours = np.asarray(mesh.visual.vertex_colors)[:, :3]
    # merge the copies of a vertex (UV seams) so the seams stay closed; their colours are averaged
    keep, inverse = trimesh.grouping.unique_rows(np.asarray(mesh.vertices, float), digits=9)
    v, f = np.asarray(mesh.vertices, float)[keep], inverse[np.asarray(mesh.faces)]
    om = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f))
    if colours is not None:
        acc = np.zeros((len(v), 3))
        np.add.at(acc, inverse, colours.astype(float) / 255.0)
        om.vertex_colors = o3d.utility.Vector3dVector(acc / np.bincount(inverse, minlength=len(v))[:, None])
    level = o3d.utility.get_verbosity_level()
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    try:
        d = om.simplify_quadric_decimation(int(faces))
    finally:
        o3d.utility.set_verbosity_level(level)
    d.remove_degenerate_triangles()
    d.remove_unreferenced_vertices()
    out = trimesh.Trimesh(np.asarray(d.vertices), np.asarray(d.triangles), process=False)
    if d.has_vertex_colors():
        c = np.clip(np.asarray(d.vertex_colors) * 255.0 + 0.5, 0, 255).astype(np.uint8)
        out.visual = trimesh.visual.ColorVisuals(out, vertex_colors=np.c_[c, np.full(len(c), 255, np.uint8)])
    return out


def _tinted(mesh: trimesh.Trimesh, colour, mode: str) -> trimesh.Trimesh:
    """The page's look of ``mode`` on a mesh with a texture, vertex colours or neither."""
    from PIL import Image

    out = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    tint = np.asarray(colour, float)
    image = _texture_image(mesh)
    if mode != "part colours" and image is not None:
        if max(image.size) > DISPLAY_TEXTURE:
            s = DISPLAY_TEXTURE / max(image.size)
            image = image.resize((max(1, int(image.size[0] * s)), max(1, int(image.size[1] * s))), Image.BILINEAR)
        glow = [0.0, 0.0, 0.0] if mode == "texture" else (0.3 * tint / 255).tolist()  # shows on dark textures too
        factor = [255, 255, 255, 255] if mode == "texture" else [*(0.6 * 255 + 0.4 * tint).astype(int), 255]
        mat = trimesh.visual.material.PBRMaterial(baseColorTexture=image, baseColorFactor=factor,
                                                  emissiveFactor=glow, metallicFactor=0.0, roughnessFactor=1.0)
        out.visual = trimesh.visual.TextureVisuals(uv=mesh.visual.uv, material=mat)
    elif mode != "part colours" and mesh.visual.kind == "vertex":
        c = np.asarray(mesh.visual.vertex_colors)[:, :3].astype(float)
        if mode != "texture":   # the texture's tint: 0.6 of the colour times the tint, plus a glow
            c = c * (0.6 + 0.4 * tint / 255) + 0.3 * tint * (1 - c / 255)
        c = np.clip(c + 0.5, 0, 255).astype(np.uint8)
        out.visual = trimesh.visual.ColorVisuals(out, vertex_colors=np.c_[c, np.full(len(c), 255, np.uint8)])
    else:
        out.visual = trimesh.visual.ColorVisuals(out, face_colors=np.tile([*tint.astype(np.uint8), 255],
                                                                          (len(out.faces), 1)))
    return out


class DisplayMeshes:
    """The display meshes of a session's parts, decimated once per part geometry (see the module)."""

    def __init__(self):
        self._cache: OrderedDict[tuple[str, int], trimesh.Trimesh] = OrderedDict()

    def get(self, mesh: trimesh.Trimesh, colour, mode: str, faces: int | None) -> trimesh.Trimesh:
        """The part as the page draws it (``mode``: one of :data:`MODES`), with at most ``faces``
        faces (None: the full mesh, textured)."""
        if faces is None or len(mesh.faces) <= faces:
            return _tinted(mesh, colour, mode)
        key = (_digest(mesh), int(faces))
        small = self._cache.get(key)
        if small is None:
            small = decimate(mesh, faces)
            log.info("display mesh: %d -> %d faces", len(mesh.faces), len(small.faces))
            self._cache[key] = small
            while len(self._cache) > _CACHE_SIZE:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(key)
        return _tinted(small, colour, mode)


def display_mesh(mesh: trimesh.Trimesh, colour, mode: str) -> trimesh.Trimesh:
    """The full-resolution part as the page draws it: textured and tinted by its part colour
    (``texture + parts``), textured (``texture``), or its plain colour (``part colours``)."""
    return _tinted(mesh, colour, mode)


__all__ = ["DISPLAY_FACES", "MODES", "DisplayMeshes", "decimate", "display_mesh", "face_budgets", "vertex_colours"]
