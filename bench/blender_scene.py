"""The pipeline's scenes rendered with Blender's Cycles through the ``bpy`` wheel (optional extra
``blender``), for ``bench/generate.py``'s side-by-side comparison.

The same render items as the pipeline (``SampleMaker.render_items``: the meshes, their vertex
colours, textures or flat colours, their poses), the same camera intrinsics (image size, focal
lengths, principal point) and the same lights: each directional light a sun (strength = intensity
x pi, the irradiance that gives our Lambert term), the ambient colour the world's. Cycles, 16
samples, no adaptive sampling, no denoising, on the CPU with every core; passes: colour (RGBA,
transparent film), depth (Z) and instance ids (object index), written as one multilayer EXR per
image. Only the render is Blender's: no physics, compositing or labels, so the ratio printed is
in Blender's favour.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

# OpenCV camera (x right, y down, z forward) -> Blender camera (x right, y up, looks along -z).
_R_CV_BLENDER_CAM = np.diag([1.0, -1.0, -1.0])


def available() -> str | None:
    """None if bpy imports, else why not (one line)."""
    try:
        import bpy  # noqa: F401
    except Exception as e:  # noqa: BLE001 - any failure means: no Blender comparison
        return f"{type(e).__name__}: {e}".splitlines()[0]
    return None


def _reset(bpy, width: int, height: int, out: Path) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.cycles.samples = 16
    sc.cycles.use_adaptive_sampling = False
    sc.cycles.use_denoising = False
    sc.render.threads_mode = "AUTO"
    sc.render.resolution_x, sc.render.resolution_y = width, height
    sc.render.resolution_percentage = 100
    sc.render.film_transparent = True
    if hasattr(sc.render.image_settings, "media_type"):  # Blender 5: multilayer is a media type
        sc.render.image_settings.media_type = "MULTI_LAYER_IMAGE"
    sc.render.image_settings.file_format = "OPEN_EXR_MULTILAYER"
    sc.render.image_settings.color_depth = "32"
    sc.render.filepath = str(out)
    vl = sc.view_layers[0]
    vl.use_pass_combined = True
    vl.use_pass_z = True
    vl.use_pass_object_index = True
    sc.world = bpy.data.worlds.new("world")


def _material(bpy, name: str, mesh_np, me):
    """A Lambertian material with the item's albedo: vertex colours, a texture (uv) or a flat colour."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    bsdf = nt.nodes.new("ShaderNodeBsdfDiffuse")
    nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    if mesh_np.textured:
        uv = me.uv_layers.new(name="uv")
        uv.data.foreach_set("uv", mesh_np.uv[mesh_np.faces.ravel()].ravel())
        tex = mesh_np.texture
        img = bpy.data.images.new(f"{name}_tex", tex.shape[1], tex.shape[0], alpha=True)
        img.pixels.foreach_set((np.flipud(tex).astype(np.float32) / 255.0).ravel())
        node = nt.nodes.new("ShaderNodeTexImage")
        node.image = img
        nt.links.new(node.outputs["Color"], bsdf.inputs["Color"])
    elif mesh_np.colors is not None:
        attr = me.color_attributes.new("col", "BYTE_COLOR", "POINT")
        attr.data.foreach_set("color_srgb", (mesh_np.colors.astype(np.float32) / 255.0).ravel())
        node = nt.nodes.new("ShaderNodeVertexColor")
        node.layer_name = "col"
        nt.links.new(node.outputs["Color"], bsdf.inputs["Color"])
    else:
        bsdf.inputs["Color"].default_value = tuple(mesh_np.base_color)
    return mat


def _mesh_object(bpy, item, index: int):
    m = item.mesh
    me = bpy.data.meshes.new(f"mesh{index}")
    me.vertices.add(len(m.vertices))
    me.vertices.foreach_set("co", m.vertices.ravel())
    n = len(m.faces)
    me.loops.add(3 * n)
    me.loops.foreach_set("vertex_index", m.faces.astype(np.int32).ravel())
    me.polygons.add(n)
    me.polygons.foreach_set("loop_start", np.arange(0, 3 * n, 3, dtype=np.int32))
    me.update()
    me.shade_smooth()
    me.materials.append(_material(bpy, f"mat{index}", m, me))
    obj = bpy.data.objects.new(f"obj{index}", me)
    obj.matrix_world = [list(r) for r in np.asarray(item.T_cam_obj, float)]  # world = the OpenCV camera frame
    obj.pass_index = int(item.instance_id)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _camera(bpy, K) -> None:
    cam = bpy.data.cameras.new("cam")
    cam.sensor_fit = "HORIZONTAL"
    cam.sensor_width = float(K.width)  # so that the focal length in "mm" is fx in pixels
    cam.lens = float(K.fx)
    big = max(K.width, K.height)
    cam.shift_x = (K.width / 2.0 - (K.cx + 0.5)) / big
    cam.shift_y = ((K.cy + 0.5) - K.height / 2.0) / big
    bpy.context.scene.render.pixel_aspect_x = 1.0
    bpy.context.scene.render.pixel_aspect_y = float(K.fx / K.fy)
    cam.clip_start, cam.clip_end = 0.01, 100.0
    obj = bpy.data.objects.new("cam", cam)
    T = np.eye(4)
    T[:3, :3] = _R_CV_BLENDER_CAM
    obj.matrix_world = [list(r) for r in T]
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj


def _lights(bpy, lights, ambient) -> None:
    for i, lt in enumerate(lights):
        sun = bpy.data.lights.new(f"sun{i}", "SUN")
        sun.color = tuple(float(c) for c in lt.color)
        sun.energy = float(lt.intensity) * math.pi
        sun.angle = 0.0
        d = np.asarray(lt.direction, float)
        d /= np.linalg.norm(d)
        z = -d  # a sun shines along its -z
        x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
        x /= np.linalg.norm(x)
        T = np.eye(4)
        T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
        obj = bpy.data.objects.new(f"sun{i}", sun)
        obj.matrix_world = [list(r) for r in T]
        bpy.context.scene.collection.objects.link(obj)
    world = bpy.context.scene.world
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (*[float(a) for a in ambient], 1.0)
    bg.inputs["Strength"].default_value = 1.0


def render_cycles(scenes: list[dict], out_dir: Path) -> dict:
    """Render each scene (``{"items", "lights", "ambient", "intrinsics"}``) with Cycles into
    ``out_dir``; returns seconds per image: ``render`` (render and EXR write) and ``build`` (the
    scene set-up), and the triangles per scene."""
    import bpy

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    build = render = 0.0
    tris = []
    # Warm-up, untimed: Cycles loads its kernels and sets up its device at the first render.
    K = scenes[0]["intrinsics"]
    _reset(bpy, K.width, K.height, out_dir / "warm.exr")
    bpy.context.scene.render.resolution_percentage = 10
    _camera(bpy, K)
    bpy.ops.render.render(write_still=True)
    for n, sc in enumerate(scenes):
        t0 = time.perf_counter()
        K = sc["intrinsics"]
        _reset(bpy, K.width, K.height, out_dir / f"{n:04d}.exr")
        _camera(bpy, K)
        _lights(bpy, sc["lights"], sc["ambient"])
        for i, item in enumerate(sc["items"]):
            _mesh_object(bpy, item, i)
        tris.append(int(sum(len(it.mesh.faces) for it in sc["items"])))
        t1 = time.perf_counter()
        bpy.ops.render.render(write_still=True)
        t2 = time.perf_counter()
        if not (out_dir / f"{n:04d}.exr").is_file():
            raise RuntimeError(f"Cycles wrote no image for scene {n}")
        build += t1 - t0
        render += t2 - t1
    return {"render": render / len(scenes), "build": build / len(scenes), "triangles": tris}
