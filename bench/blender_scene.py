"""The pipeline's scenes rendered with Blender's Cycles through the ``bpy`` wheel, for
``bench/generate.py``'s side-by-side comparison.

bpy 5.0 is built against NumPy 1.x and wants Python 3.11, so it runs in its own environment
(``make bench-blender-env``: ``.venv-blender/``) and in its own process::

    .venv-blender/bin/python bench/blender_scene.py SCENES.npz OUT_DIR

``SCENES.npz`` is written by :func:`save_scenes` in the project's environment: plain arrays and a
JSON header, no pickles, so this side needs only numpy and bpy (it imports nothing of the
project). ``OUT_DIR`` gets one multilayer EXR per scene (``0000.exr``, ...) and ``timings.json``.

The same render items as the pipeline (``SampleMaker.render_items``: the meshes with their smooth
normals, vertex colours, textures or flat colours, their poses ``T_cam_obj``), the same camera
intrinsics (image size, focal lengths, principal point) and the same lights: each directional
light a sun (strength = intensity x pi, the irradiance that gives our Lambert term), the ambient
colour the world's. Cycles, 16 samples, no adaptive sampling, no denoising, on the CPU with every
core; passes: colour (RGBA, transparent film), depth (Z, along the camera axis) and instance ids
(object index = the item's instance id). Only the render is Blender's: no physics, compositing or
labels, so the ratio printed is in Blender's favour.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

# OpenCV camera (x right, y down, z forward) -> Blender camera (x right, y up, looks along -z).
_R_CV_BLENDER_CAM = np.diag([1.0, -1.0, -1.0])
# A RenderMesh's arrays (reart_data.render.scene); uv, texture and colors may be absent.
MESH_ARRAYS = ("vertices", "faces", "normals", "uv", "texture", "colors")
INTRINSICS = ("fx", "fy", "cx", "cy", "width", "height")


# ------------------------------------------------------------------------------ transport
def save_scenes(scenes: list[dict], path: Path) -> None:
    """Write the pipeline's scenes (``{"items": [RenderItem], "lights": [Light], "ambient",
    "intrinsics": Intrinsics}``, as ``bench/generate.py``'s ``pipeline_scenes`` makes them) to
    ``path`` (.npz): each item's mesh arrays and ``T_cam_obj`` as arrays named ``s{n}.i{i}.NAME``,
    the rest in a JSON header (``meta``). Read back with :func:`load_scenes`."""
    arrays: dict[str, np.ndarray] = {}
    meta = []
    for n, sc in enumerate(scenes):
        items = []
        for i, it in enumerate(sc["items"]):
            key = f"s{n}.i{i}."
            arrays[key + "T_cam_obj"] = np.asarray(it.T_cam_obj, dtype=np.float64)
            for name in MESH_ARRAYS:
                a = getattr(it.mesh, name)
                if a is not None:
                    arrays[key + name] = np.ascontiguousarray(a)
            items.append({"instance_id": int(it.instance_id),
                          "base_color": [float(c) for c in it.mesh.base_color]})
        K = sc["intrinsics"]
        meta.append({
            "intrinsics": {k: (int if k in ("width", "height") else float)(getattr(K, k)) for k in INTRINSICS},
            "lights": [{"direction": [float(v) for v in lt.direction], "color": [float(v) for v in lt.color],
                        "intensity": float(lt.intensity)} for lt in sc["lights"]],
            "ambient": [float(a) for a in sc["ambient"]],
            "items": items,
        })
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)


def load_scenes(path: Path) -> list[dict]:
    """:func:`save_scenes`' file as plain data: per scene ``intrinsics`` (dict), ``lights`` (dicts),
    ``ambient`` and ``items``, each item a dict of its arrays (those it has of :data:`MESH_ARRAYS`,
    ``T_cam_obj``) with ``instance_id`` and ``base_color``."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        for n, sc in enumerate(meta):
            for i, item in enumerate(sc["items"]):
                key = f"s{n}.i{i}."
                item["T_cam_obj"] = z[key + "T_cam_obj"]
                item |= {name: z[key + name] for name in MESH_ARRAYS if key + name in z}
    return meta


# ------------------------------------------------------------------------------ Blender scene
def _matrix(T: np.ndarray):
    """A 4x4 array as a Blender matrix. (A plain nested list given to ``matrix_world`` is read
    column by column: the transpose.)"""
    import mathutils

    return mathutils.Matrix(np.asarray(T, dtype=float).tolist())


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


def _material(bpy, name: str, item: dict, me):
    """A Lambertian material with the item's albedo: vertex colours, a texture (uv) or a flat colour."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    bsdf = nt.nodes.new("ShaderNodeBsdfDiffuse")
    nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    if "uv" in item and "texture" in item:
        uv = me.uv_layers.new(name="uv")
        uv.data.foreach_set("uv", item["uv"][item["faces"].ravel()].astype(np.float32).ravel())
        tex = item["texture"]
        img = bpy.data.images.new(f"{name}_tex", tex.shape[1], tex.shape[0], alpha=True)
        img.pixels.foreach_set((np.flipud(tex).astype(np.float32) / 255.0).ravel())
        node = nt.nodes.new("ShaderNodeTexImage")
        node.image = img
        nt.links.new(node.outputs["Color"], bsdf.inputs["Color"])
    elif "colors" in item:
        attr = me.color_attributes.new("col", "BYTE_COLOR", "POINT")
        attr.data.foreach_set("color_srgb", (item["colors"].astype(np.float32) / 255.0).ravel())
        node = nt.nodes.new("ShaderNodeVertexColor")
        node.layer_name = "col"
        nt.links.new(node.outputs["Color"], bsdf.inputs["Color"])
    else:
        bsdf.inputs["Color"].default_value = tuple(item["base_color"])
    return mat


def _mesh_object(bpy, item: dict, index: int):
    v, f = item["vertices"], item["faces"]
    me = bpy.data.meshes.new(f"mesh{index}")
    me.vertices.add(len(v))
    me.vertices.foreach_set("co", v.astype(np.float32).ravel())
    n = len(f)
    me.loops.add(3 * n)
    me.loops.foreach_set("vertex_index", f.astype(np.int32).ravel())
    me.polygons.add(n)
    me.polygons.foreach_set("loop_start", np.arange(0, 3 * n, 3, dtype=np.int32))
    me.update()
    me.shade_smooth()
    me.normals_split_custom_set_from_vertices(item["normals"].astype(np.float32))  # the pipeline's normals
    me.materials.append(_material(bpy, f"mat{index}", item, me))
    obj = bpy.data.objects.new(f"obj{index}", me)
    obj.matrix_world = _matrix(item["T_cam_obj"])  # world = the OpenCV camera frame
    obj.pass_index = int(item["instance_id"])
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _camera(bpy, K: dict) -> None:
    W, H = K["width"], K["height"]
    cam = bpy.data.cameras.new("cam")
    cam.sensor_fit = "HORIZONTAL"
    cam.sensor_width = float(W)  # so that the focal length in "mm" is fx in pixels
    cam.lens = float(K["fx"])
    big = max(W, H)
    # OpenCV pixel centres are at integers, Blender's at +0.5.
    cam.shift_x = (W / 2.0 - (K["cx"] + 0.5)) / big
    cam.shift_y = ((K["cy"] + 0.5) - H / 2.0) / big
    bpy.context.scene.render.pixel_aspect_x = 1.0
    bpy.context.scene.render.pixel_aspect_y = float(K["fx"] / K["fy"])
    cam.clip_start, cam.clip_end = 0.01, 100.0
    obj = bpy.data.objects.new("cam", cam)
    T = np.eye(4)
    T[:3, :3] = _R_CV_BLENDER_CAM
    obj.matrix_world = _matrix(T)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj


def _lights(bpy, lights: list[dict], ambient) -> None:
    for i, lt in enumerate(lights):
        sun = bpy.data.lights.new(f"sun{i}", "SUN")
        sun.color = tuple(lt["color"])
        sun.energy = float(lt["intensity"]) * math.pi
        sun.angle = 0.0
        d = np.asarray(lt["direction"], float)
        d /= np.linalg.norm(d)
        z = -d  # a sun shines along its -z
        x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
        x /= np.linalg.norm(x)
        T = np.eye(4)
        T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
        obj = bpy.data.objects.new(f"sun{i}", sun)
        obj.matrix_world = _matrix(T)
        bpy.context.scene.collection.objects.link(obj)
    world = bpy.context.scene.world
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (*[float(a) for a in ambient], 1.0)
    bg.inputs["Strength"].default_value = 1.0


def render_cycles(scenes: list[dict], out_dir: Path) -> dict:
    """Render each scene of :func:`load_scenes` with Cycles into ``out_dir/NNNN.exr``; returns
    seconds per image, ``render`` (render and EXR write), ``render_cpu`` (its CPU seconds, all
    threads) and ``build`` (the scene set-up), and ``triangles`` per scene."""
    import bpy

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    build = render = cpu = 0.0
    tris = []
    # Warm-up, untimed: Cycles loads its kernels and sets up its device at the first render.
    K = scenes[0]["intrinsics"]
    _reset(bpy, K["width"], K["height"], out_dir / "warm.exr")
    bpy.context.scene.render.resolution_percentage = 10
    _camera(bpy, K)
    bpy.ops.render.render(write_still=True)
    for n, sc in enumerate(scenes):
        t0 = time.perf_counter()
        K = sc["intrinsics"]
        _reset(bpy, K["width"], K["height"], out_dir / f"{n:04d}.exr")
        _camera(bpy, K)
        _lights(bpy, sc["lights"], sc["ambient"])
        for i, item in enumerate(sc["items"]):
            _mesh_object(bpy, item, i)
        tris.append(int(sum(len(it["faces"]) for it in sc["items"])))
        t1, c1 = time.perf_counter(), time.process_time()
        bpy.ops.render.render(write_still=True)
        t2, c2 = time.perf_counter(), time.process_time()
        if not (out_dir / f"{n:04d}.exr").is_file():
            raise RuntimeError(f"Cycles wrote no image for scene {n}")
        build += t1 - t0
        render += t2 - t1
        cpu += c2 - c1
    (out_dir / "warm.exr").unlink(missing_ok=True)
    return {"render": render / len(scenes), "render_cpu": cpu / len(scenes), "build": build / len(scenes),
            "triangles": tris,
            "blender": bpy.app.version_string, "threads": bpy.context.scene.render.threads}


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        sys.stderr.write("usage: blender_scene.py SCENES.npz OUT_DIR\n")
        return 2
    scenes, out = load_scenes(Path(argv[0])), Path(argv[1])
    r = render_cycles(scenes, out)
    (out / "timings.json").write_text(json.dumps(r))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
