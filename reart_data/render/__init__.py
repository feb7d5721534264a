"""The headless renderer: one interface, two back ends.

``gl`` (default): our single-pass multi-target shader (colour, depth, ids, NOCS at once).
``pyrender``: the reference, three pyrender passes. Choose with ``backend=`` or the setting
``REART_RENDER_BACKEND``; the GL platform (EGL or OSMesa) with ``REART_GL_PLATFORM``.

>>> r = Renderer(Intrinsics(600, 600, 319.5, 239.5, 640, 480))
>>> out = r.render([RenderItem(RenderMesh.from_trimesh(mesh), T_cam_obj, instance_id=1, part_id=1)])
"""

from __future__ import annotations

import os

from ..camera import Intrinsics
from ..errors import InputError
from .scene import DEFAULT_AMBIENT, DEFAULT_LIGHTS, Light, RenderItem, RenderMesh, RenderOutput, Silhouette

BACKENDS = ("gl", "pyrender")

__all__ = ["BACKENDS", "Light", "RenderItem", "RenderMesh", "RenderOutput", "Renderer", "Silhouette"]


class Renderer:
    """Renders lists of :class:`RenderItem` seen by one pinhole camera (OpenCV convention).

    GPU buffers are cached per :class:`RenderMesh`; keep one renderer per process and reuse it.
    """

    def __init__(self, intrinsics: Intrinsics, backend: str | None = None, near: float = 0.01,
                 far: float = 100.0):
        backend = (backend or os.environ.get("REART_RENDER_BACKEND") or "gl").lower()
        if backend == "gl":
            from .gl import GLRenderer as impl
        elif backend == "pyrender":
            from .pyrender_backend import PyrenderRenderer as impl
        else:
            raise InputError(f"unknown render back end {backend!r}; choose one of {', '.join(BACKENDS)}")
        self.backend = impl(intrinsics, near=near, far=far)
        self.intrinsics = intrinsics
        self._canvas: Renderer | None = None  # BOP's enlarged canvas (silhouettes without a native pass)

    @property
    def name(self) -> str:
        return self.backend.name

    def render(self, items: list[RenderItem], lights: tuple[Light, ...] = DEFAULT_LIGHTS,
               ambient: tuple[float, float, float] = DEFAULT_AMBIENT) -> RenderOutput:
        """Draw the items; see :class:`RenderOutput` for the maps, units and conventions."""
        return self.backend.render(items, lights=lights, ambient=ambient)

    def set_intrinsics(self, intrinsics: Intrinsics) -> None:
        """Render with another camera from now on (gl back end; pyrender: a new renderer)."""
        if hasattr(self.backend, "set_intrinsics"):
            self.backend.set_intrinsics(intrinsics)
        elif intrinsics != self.intrinsics:
            self.backend.close()
            self.backend = type(self.backend)(intrinsics)
        self.intrinsics = intrinsics

    def silhouettes(self, groups: list[list[RenderItem]]) -> list[Silhouette]:
        """The full (amodal) silhouette of each group of items, each group drawn alone: what the
        group covers with every other object removed. Pixels inside the image are exactly those
        that :meth:`render` of the group alone covers; see :class:`Silhouette` for the rest."""
        if hasattr(self.backend, "silhouettes"):
            return self.backend.silhouettes(groups)
        return [_silhouette_by_render(self, items) for items in groups]

    def render_with_silhouettes(self, items: list[RenderItem], groups: list[list[RenderItem]],
                                lights: tuple[Light, ...] = DEFAULT_LIGHTS,
                                ambient: tuple[float, float, float] = DEFAULT_AMBIENT
                                ) -> tuple[RenderOutput, list[Silhouette]]:
        """``(render(items), silhouettes(groups))``, each group a list of some of ``items``; the gl
        back end takes each silhouette from the render's ids where no other item reaches and draws
        the rest only (the same maps and silhouettes, bit for bit)."""
        if hasattr(self.backend, "render_with_silhouettes"):
            return self.backend.render_with_silhouettes(items, groups, lights=lights, ambient=ambient)
        return self.render(items, lights, ambient), self.silhouettes(groups)

    def render_view_depth(self, items: list[RenderItem], T_view_cam, half_extent: float, size: int,
                          near: float, far: float):
        """Orthographic depth from a view frame (shadow maps); gl back end only."""
        if not hasattr(self.backend, "render_view_depth"):
            raise InputError(f"the {self.name} back end renders no orthographic views (shadows need 'gl')")
        return self.backend.render_view_depth(items, T_view_cam, half_extent, size, near, far)

    def canvas(self) -> Renderer:
        """A renderer of the same back end on BOP's canvas (the image extended by its width and
        height on every side), made once."""
        K = self.intrinsics
        big = Intrinsics(K.fx, K.fy, K.cx + K.width, K.cy + K.height, 3 * K.width, 3 * K.height)
        if self._canvas is None or self._canvas.intrinsics != big:
            if self._canvas is not None:
                self._canvas.close()
            self._canvas = Renderer(big, backend=self.name)
        return self._canvas

    def forget(self, mesh: RenderMesh) -> None:
        """Drop a mesh's cached GPU buffers."""
        self.backend.forget(mesh)

    def close(self) -> None:
        if self._canvas is not None:
            self._canvas.close()
            self._canvas = None
        self.backend.close()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _silhouette_by_render(renderer: Renderer, items: list[RenderItem]) -> Silhouette:
    """A silhouette from full renders of the group alone (back ends without their own pass)."""
    import numpy as np

    mask = renderer.backend.render(items).instance_id > 0
    K = renderer.intrinsics
    big = renderer.canvas().backend.render(items).instance_id > 0
    inner = big[K.height:2 * K.height, K.width:2 * K.width]
    ys, xs = np.nonzero(big)
    box = None if len(xs) == 0 else (int(xs.min()) - K.width, int(ys.min()) - K.height,
                                     int(xs.max()) + 1 - K.width, int(ys.max()) + 1 - K.height)
    return Silhouette(mask, int(big.sum() - inner.sum()), box)
