"""Reference back end on pyrender (the numpy-2 fork ``pyrender2``): three passes per frame.

Pass 1 colour + depth (pyrender's own shading, 4x MSAA), pass 2 ids (pyrender's SEG mode, no
blending), pass 3 NOCS as flat vertex colours (8-bit, MSAA-blended at silhouettes). It exists to
check the default back end; its colour shading differs, its depth, ids and NOCS must agree.
"""

from __future__ import annotations

import numpy as np

from ..camera import Intrinsics
from ..transforms import T_GL_CV, apply
from . import context  # noqa: F401  (chooses the GL platform before PyOpenGL is imported)
from .scene import DEFAULT_AMBIENT, DEFAULT_LIGHTS, Light, RenderItem, RenderMesh, RenderOutput

import pyrender  # noqa: E402  isort: skip


def _primitive(mesh: RenderMesh, colors: np.ndarray | None = None, both_sides: bool = False) -> pyrender.Mesh:
    """A pyrender mesh; ``both_sides`` adds reversed faces (pyrender's SEG pass culls back faces)."""
    texcoord = texture = None
    base = (1.0, 1.0, 1.0, 1.0)
    if colors is None and mesh.textured:
        texture = pyrender.Texture(source=np.flipud(mesh.texture), source_channels="RGBA")
        texcoord = mesh.uv
    elif colors is None and mesh.colors is None:
        base = mesh.base_color
    material = pyrender.MetallicRoughnessMaterial(baseColorTexture=texture, baseColorFactor=base,
                                                  metallicFactor=0.0, roughnessFactor=1.0, doubleSided=True)
    if colors is None:
        colors = mesh.colors.astype(np.float32) / 255.0 if mesh.colors is not None else None
    faces = np.concatenate([mesh.faces, mesh.faces[:, ::-1]]) if both_sides else mesh.faces
    prim = pyrender.Primitive(positions=mesh.vertices, normals=mesh.normals, texcoord_0=texcoord,
                              color_0=colors, indices=faces, material=material)
    return pyrender.Mesh([prim])


class PyrenderRenderer:
    """pyrender in three passes; same interface as :class:`~reart_data.render.gl.GLRenderer`."""

    name = "pyrender"

    def __init__(self, intrinsics: Intrinsics, near: float = 0.01, far: float = 100.0):
        self.intrinsics = intrinsics
        self._renderer = pyrender.OffscreenRenderer(intrinsics.width, intrinsics.height)
        # pyrender's IntrinsicsCamera(cx, cy) is OpenCV (cx - 0.5, cy - 0.5): shift by half a pixel.
        self._camera = pyrender.IntrinsicsCamera(intrinsics.fx, intrinsics.fy, intrinsics.cx + 0.5,
                                                 intrinsics.cy + 0.5, znear=near, zfar=far)
        self._meshes: dict[int, pyrender.Mesh] = {}
        self._seg_meshes: dict[int, pyrender.Mesh] = {}
        self._nocs_meshes: dict[tuple[int, bytes], pyrender.Mesh] = {}

    def _mesh(self, mesh: RenderMesh) -> pyrender.Mesh:
        if mesh.key not in self._meshes:
            self._meshes[mesh.key] = _primitive(mesh)
        return self._meshes[mesh.key]

    def _seg_mesh(self, mesh: RenderMesh) -> pyrender.Mesh:
        if mesh.key not in self._seg_meshes:
            self._seg_meshes[mesh.key] = _primitive(mesh, both_sides=True)
        return self._seg_meshes[mesh.key]

    def _nocs_mesh(self, mesh: RenderMesh, T_nocs_obj: np.ndarray) -> pyrender.Mesh:
        key = (mesh.key, np.asarray(T_nocs_obj, np.float64).tobytes())
        if key not in self._nocs_meshes:
            nocs = apply(T_nocs_obj, mesh.vertices).astype(np.float32)
            self._nocs_meshes[key] = _primitive(mesh, colors=np.concatenate(
                [np.clip(nocs, 0, 1), np.ones((len(nocs), 1), np.float32)], axis=1))
        return self._nocs_meshes[key]

    def forget(self, mesh: RenderMesh) -> None:
        self._meshes.pop(mesh.key, None)
        self._seg_meshes.pop(mesh.key, None)
        for key in [k for k in self._nocs_meshes if k[0] == mesh.key]:
            del self._nocs_meshes[key]

    def render(self, items: list[RenderItem], lights: tuple[Light, ...] = DEFAULT_LIGHTS,
               ambient: tuple[float, float, float] = DEFAULT_AMBIENT) -> RenderOutput:
        scene = pyrender.Scene(bg_color=(0, 0, 0, 0), ambient_light=ambient)
        seg_scene = pyrender.Scene(bg_color=(0, 0, 0, 0))
        nocs_scene = pyrender.Scene(bg_color=(0, 0, 0, 0), ambient_light=(1, 1, 1))
        for s in (scene, seg_scene, nocs_scene):
            s.add(self._camera, pose=T_GL_CV)
        for light in lights:
            d = np.asarray(light.direction, dtype=float)
            d /= np.linalg.norm(d)
            # A pyrender directional light shines along its node's -z axis (camera frame = world).
            z = -d
            x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
            x /= np.linalg.norm(x)
            pose = np.eye(4)
            pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
            sun = pyrender.DirectionalLight(color=light.color, intensity=light.intensity * 3.0)
            scene.add(sun, pose=pose)
        seg_map = {}
        for item in items:
            pose = np.asarray(item.T_cam_obj, dtype=float)
            scene.add(self._mesh(item.mesh), pose=pose)
            seg_map[seg_scene.add(self._seg_mesh(item.mesh), pose=pose)] = (item.instance_id, item.part_id, 0)
            if item.T_nocs_obj is not None:
                nocs_scene.add(self._nocs_mesh(item.mesh, item.T_nocs_obj), pose=pose)
        flags = pyrender.RenderFlags
        rgb, depth = self._renderer.render(scene)
        seg, _ = self._renderer.render(seg_scene, flags=flags.SEG, seg_node_map=seg_map)
        nocs8, nocs_depth = self._renderer.render(nocs_scene, flags=flags.FLAT)
        depth = depth.astype(np.float32)
        depth[depth <= 0] = np.nan
        nocs = nocs8.astype(np.float32) / 255.0
        nocs[~(nocs_depth > 0) | (seg[..., 0] == 0)] = np.nan
        return RenderOutput(rgb=np.ascontiguousarray(rgb[..., :3]), depth=depth,
                            instance_id=seg[..., 0].astype(np.uint16), part_id=seg[..., 1].astype(np.uint16),
                            nocs=nocs)

    def close(self) -> None:
        if self._renderer is None:
            return
        platform = self._renderer._platform
        platform.make_current()
        self._renderer._renderer.delete()
        context.release_platform(platform)
        # OffscreenRenderer.__del__ would call eglTerminate on the shared display: disarm it.
        self._renderer._platform = self._renderer._renderer = None
        self._renderer = None
