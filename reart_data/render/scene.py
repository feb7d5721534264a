"""What a renderer draws: meshes, their placements, lights; and what it returns.

Kept apart from the back ends (Kubric-style): a :class:`RenderMesh` holds geometry in its own
frame (metres or the model's units), a :class:`RenderItem` places it in the OpenCV camera frame
with ``T_cam_obj`` and names its instance and part ids and its NOCS map ``T_nocs_obj``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import trimesh

from ..errors import InputError

_ids = itertools.count(1)


@dataclass(eq=False)
class RenderMesh:
    """Triangle mesh for rendering, in its own frame.

    ``vertices`` (N, 3) float32; ``faces`` (M, 3) uint32; ``normals`` (N, 3) float32 unit;
    optional ``uv`` (N, 2) float32 with ``texture`` (H, W, 3|4) uint8 (row 0 = top of the image),
    or ``colors`` (N, 4) uint8 per vertex; otherwise ``base_color`` (4,) floats in [0, 1].
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    uv: np.ndarray | None = None
    texture: np.ndarray | None = None
    colors: np.ndarray | None = None
    base_color: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)
    name: str = ""
    key: int = field(default_factory=lambda: next(_ids))

    def __post_init__(self) -> None:
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float32).reshape(-1, 3)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.uint32).reshape(-1, 3)
        self.normals = np.ascontiguousarray(self.normals, dtype=np.float32).reshape(-1, 3)
        where = self.name or "mesh"
        if len(self.faces) == 0:
            raise InputError("mesh has no faces", where)
        if not np.isfinite(self.vertices).all():
            raise InputError("mesh has NaN or infinite vertices", where)
        if self.faces.max() >= len(self.vertices):
            raise InputError("mesh faces index missing vertices", where)
        if self.uv is not None:
            self.uv = np.ascontiguousarray(self.uv, dtype=np.float32).reshape(-1, 2)
        if self.texture is not None:
            tex = np.asarray(self.texture)
            if tex.dtype != np.uint8 or tex.ndim != 3 or tex.shape[2] not in (3, 4):
                raise InputError(f"texture must be (H, W, 3|4) uint8, got {tex.shape} {tex.dtype}", where)
            if tex.shape[2] == 3:
                tex = np.concatenate([tex, np.full(tex.shape[:2] + (1,), 255, np.uint8)], axis=2)
            self.texture = np.ascontiguousarray(tex)
        if self.colors is not None:
            c = np.asarray(self.colors)
            if c.dtype != np.uint8:
                c = np.clip(np.round(c * 255.0 if c.max() <= 1.0 else c), 0, 255).astype(np.uint8)
            if c.shape[1] == 3:
                c = np.concatenate([c, np.full((len(c), 1), 255, np.uint8)], axis=1)
            self.colors = np.ascontiguousarray(c)

    @cached_property
    def box_corners(self) -> np.ndarray:
        """(8, 3) corners of the vertices' axis-aligned bounding box (mesh frame)."""
        lo, hi = self.vertices.min(axis=0).astype(float), self.vertices.max(axis=0).astype(float)
        return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])

    @property
    def textured(self) -> bool:
        return self.uv is not None and self.texture is not None

    @classmethod
    def from_trimesh(cls, mesh: trimesh.Trimesh, name: str = "") -> RenderMesh:
        """Take geometry, smooth normals and the visual (texture + uv, vertex colours or a flat colour)."""
        uv = texture = colors = None
        base = (0.7, 0.7, 0.7, 1.0)
        visual = mesh.visual
        if isinstance(visual, trimesh.visual.TextureVisuals):
            mat = visual.material
            img = getattr(mat, "image", None) or getattr(mat, "baseColorTexture", None)
            if visual.uv is not None and img is not None and len(visual.uv) == len(mesh.vertices):
                uv = np.asarray(visual.uv, dtype=np.float32)
                texture = np.asarray(img.convert("RGBA"))
            col = getattr(mat, "main_color", None)
            if col is not None:
                base = tuple(float(c) / 255.0 for c in np.asarray(col)[:4])
        elif isinstance(visual, trimesh.visual.ColorVisuals) and visual.kind in ("vertex", "face"):
            colors = np.asarray(visual.vertex_colors, dtype=np.uint8)
        return cls(
            vertices=mesh.vertices, faces=mesh.faces, normals=mesh.vertex_normals,
            uv=uv, texture=texture, colors=colors, base_color=base, name=name,
        )


@dataclass
class RenderItem:
    """One placed mesh: ``T_cam_obj`` (4x4, OpenCV camera <- mesh frame; may hold a uniform scale),
    ids written to the id maps (0 = background), and ``T_nocs_obj`` (4x4 affine, mesh frame ->
    NOCS) for the NOCS map (None: NOCS not written for this item)."""

    mesh: RenderMesh
    T_cam_obj: np.ndarray
    instance_id: int = 1
    part_id: int = 1
    T_nocs_obj: np.ndarray | None = None


@dataclass
class Light:
    """Directional light: ``direction`` in the camera frame (the way the light travels), linear RGB
    ``color`` in [0, 1] and an ``intensity`` multiplier."""

    direction: tuple[float, float, float] = (0.0, 0.5, 1.0)
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 1.0


@dataclass
class RenderOutput:
    """What one render returns; all maps (H, W[, C]) with row 0 at the top.

    ``rgb`` uint8; ``depth`` float32 metres along the camera z axis (NaN where nothing was drawn);
    ``instance_id`` and ``part_id`` uint16 (0 = background); ``nocs`` float32 (NaN where no NOCS).
    Where nothing was drawn every map holds its background value (colour 0, ids 0, NaN).
    """

    rgb: np.ndarray
    depth: np.ndarray
    instance_id: np.ndarray
    part_id: np.ndarray
    nocs: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        """Pixels covered by any item."""
        return self.instance_id > 0


@dataclass
class Silhouette:
    """The full silhouette of a group of items drawn alone (nothing else in the scene hides it).

    ``mask`` (H, W) bool: its pixels inside the image; ``truncated``: its pixels outside the image,
    counted on BOP's canvas (the image extended by its width and its height on every side);
    ``box`` ``(x0, y0, x1, y1)`` (pixels, max exclusive) of the whole silhouette, not clipped to the
    image (so it can reach below 0 or past the width and height), None if nothing is drawn.
    """

    mask: np.ndarray
    truncated: int = 0
    box: tuple[int, int, int, int] | None = None


DEFAULT_LIGHTS = (Light((0.3, 0.6, 1.0), (1.0, 1.0, 1.0), 0.8),)
DEFAULT_AMBIENT = (0.35, 0.35, 0.35)
