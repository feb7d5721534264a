"""Synthetic tabletop backgrounds for the bundled assets: a desk, a wall, a floor, some clutter,
rendered with the project's renderer and given a depth-sensor model (noise, quantisation, holes).

World frame (metres): z up, the desk's top surface is the plane z = 0, its depth runs along x
towards the wall (+x), its width along y. Camera frame: OpenCV (x right, y down, z forward);
``T_world_cam`` places the camera in the world. Every frame keeps its rendered truth (the desk
plane in the camera frame, the camera pose, the clutter) in ``frame.source["truth"]``.

These frames are SYNTHETIC: stand-ins so the demo runs without data. Real captures are the
user's to bring (``samert backgrounds import``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import manifold3d as mf
import numpy as np
import trimesh
from PIL import Image
from shapes import box, cylinder, paint, to_trimesh, union

from reart_data.camera import Intrinsics
from reart_data.render import Light, Renderer, RenderItem, RenderMesh
from reart_data.rgbd import RGBDFrame
from reart_data.transforms import apply, axis_angle, invert, look_at, make_T
from samert.composite import SensorParams, light_view, sensor_depth

WIDTH, HEIGHT = 640, 480


@dataclass
class SceneSpec:
    """One background: camera, desk, wall, lights and clutter (world frame, metres, radians)."""

    bg_id: str
    description: str
    seed: int
    K: Intrinsics
    eye: tuple[float, float, float]            # camera position
    target: tuple[float, float, float]         # point it looks at
    roll_deg: float = 0.0                      # camera roll about its optical axis
    desk_size: tuple[float, float] = (0.75, 1.5)  # x (depth), y (width)
    desk_style: str = "oak"                    # oak | white | dark
    wall_rgb: tuple[int, int, int] = (226, 222, 212)
    wall_gap: float = 0.03                     # wall this far behind the desk's back edge
    side_wall: bool = False                    # a second wall at the desk's left end
    floor_rgb: tuple[int, int, int] = (120, 110, 100)
    light_dir: tuple[float, float, float] = (0.3, 0.2, -1.0)  # world direction the key light travels
    light_rgb: tuple[float, float, float] = (1.0, 0.97, 0.92)
    ambient: float = 0.45
    clutter: list[tuple] = field(default_factory=list)  # (kind, x, y, yaw_deg, *params)


# ------------------------------------------------------------------------------------ textures

def periodic_noise(rng: np.random.Generator, size: int, sigma: tuple[float, float]) -> np.ndarray:
    """(size, size) float32 smooth noise that tiles (white noise low-passed in the Fourier domain);
    ``sigma`` (rows, columns) its correlation lengths in pixels; unit standard deviation."""
    f0 = np.fft.fftfreq(size)[:, None]
    f1 = np.fft.fftfreq(size)[None, :]
    g = np.exp(-2 * np.pi ** 2 * ((f0 * sigma[0]) ** 2 + (f1 * sigma[1]) ** 2))
    n = np.real(np.fft.ifft2(np.fft.fft2(rng.normal(0, 1, (size, size))) * g))
    return (n / max(float(n.std()), 1e-9)).astype(np.float32)


def wood_texture(rng: np.random.Generator, base: tuple[int, int, int], size: int = 512) -> np.ndarray:
    """(size, size, 3) uint8 tileable wood grain: lines along the image's u axis (columns)."""
    v = np.mgrid[0:size, 0:size][0] / size
    warp = 0.035 * periodic_noise(rng, size, (40.0, 160.0)) + 0.006 * periodic_noise(rng, size, (6.0, 40.0))
    phase = (v + warp) * int(rng.integers(20, 30))
    rings = np.abs(np.sin(np.pi * phase)) ** 0.35            # wide light bands, narrow dark lines
    streak = periodic_noise(rng, size, (1.5, 60.0))            # fine fibres along the grain
    blotch = periodic_noise(rng, size, (60.0, 120.0))
    shade = 0.86 + 0.16 * rings + 0.035 * streak + 0.04 * blotch
    img = np.asarray(base, np.float32)[None, None] * shade[..., None]
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def plain_texture(rng: np.random.Generator, base: tuple[int, int, int], amount: float = 0.03,
                  size: int = 256, blotch: float = 20.0) -> np.ndarray:
    """(size, size, 3) uint8 tileable painted or plastic surface: a colour, soft blotches, grain."""
    low = periodic_noise(rng, size, (blotch, blotch))
    grain = rng.normal(0, 1, (size, size)).astype(np.float32)
    shade = 1.0 + 0.5 * amount * low + 0.3 * amount * grain
    img = np.asarray(base, np.float32)[None, None] * shade[..., None]
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def textured_quad(corners: np.ndarray, image: np.ndarray, repeat: tuple[float, float] = (1.0, 1.0),
                  n: int = 8) -> trimesh.Trimesh:
    """A planar quad (corners (4, 3) counter-clockwise seen from its front) as an n x n grid with
    uv coordinates (``repeat`` copies of the texture along each side; the texture must tile)."""
    c = np.asarray(corners, float)
    s, t = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    s, t = s.reshape(-1), t.reshape(-1)
    p = ((1 - s) * (1 - t))[:, None] * c[0] + (s * (1 - t))[:, None] * c[1] + (s * t)[:, None] * c[2] \
        + ((1 - s) * t)[:, None] * c[3]
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, cc, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    faces = np.concatenate([np.stack([a, b, cc], -1).reshape(-1, 3), np.stack([a, cc, d], -1).reshape(-1, 3)])
    uv = np.stack([s * repeat[0], t * repeat[1]], axis=1)
    mesh = trimesh.Trimesh(p, faces, process=False)
    mat = trimesh.visual.material.SimpleMaterial(image=Image.fromarray(image))
    mesh.visual = trimesh.visual.TextureVisuals(uv=uv, material=mat)
    return mesh


# ------------------------------------------------------------------------------------- clutter

def _placed(m: mf.Manifold, x: float, y: float, yaw_deg: float) -> trimesh.Trimesh:
    R = axis_angle([0, 0, 1], np.radians(yaw_deg))
    T = np.concatenate([R, [[x], [y], [0.0]]], axis=1)
    return to_trimesh(m.transform(T))


def clutter_mesh(kind: str, x: float, y: float, yaw: float, *p) -> trimesh.Trimesh:
    """A clutter object standing on the desk at (x, y), turned by ``yaw`` degrees about z."""
    if kind == "mug":
        r, h, c = p
        body = cylinder(r, [0, 0, 0], [0, 0, h], c, 32) - cylinder(r - 0.004, [0, 0, 0.006], [0, 0, h + 0.01],
                                                                   tuple(int(v * 0.6) for v in c), 32)
        handle = box([r - 0.002, -0.005, h * 0.25], [r + 0.022, 0.005, h * 0.8], c, 0.004) - box(
            [r + 0.002, -0.01, h * 0.35], [r + 0.014, 0.01, h * 0.7], c)
        return _placed(union([body, handle]), x, y, yaw)
    if kind == "books":
        n, w, d, colors = p
        parts, z = [], 0.0
        for i in range(n):
            t = 0.022 + 0.008 * (i % 2)
            s = 1.0 - 0.06 * i
            rot = np.radians(7 * ((i * 37) % 5 - 2))
            b = box([-w * s / 2, -d * s / 2, 0], [w * s / 2, d * s / 2, t], colors[i % len(colors)], 0.002)
            b = b.transform(np.concatenate([axis_angle([0, 0, 1], rot), [[0], [0], [z]]], axis=1))
            parts.append(b)
            z += t
        return _placed(union(parts), x, y, yaw)
    if kind == "pens":
        r, h, c = p
        cup = cylinder(r, [0, 0, 0], [0, 0, h], c, 28)
        cup = cup - cylinder(r - 0.003, [0, 0, 0.005], [0, 0, h + 0.01], c, 28)
        pens = [cylinder(0.004, [0.4 * r * np.cos(a), 0.4 * r * np.sin(a), 0.006],
                         [0.8 * r * np.cos(a), 0.8 * r * np.sin(a), h + 0.06 + 0.02 * np.sin(3 * a)], pc, 10)
                for a, pc in zip(np.radians([20, 140, 260]), [(30, 60, 170), (200, 40, 40), (30, 30, 30)],
                                 strict=True)]
        return _placed(union([cup, *pens]), x, y, yaw)
    if kind == "laptop":
        w, d, c = p
        base = box([-d / 2, -w / 2, 0], [d / 2, w / 2, 0.016], c, 0.004)
        keys = box([-d / 2 + 0.03, -w / 2 + 0.03, 0.0155], [d / 2 - 0.08, w / 2 - 0.03, 0.0168], (40, 40, 44))
        lid = box([0, -w / 2, 0], [0.007, w / 2, d], c, 0.003)
        screen = box([-0.0006, -w / 2 + 0.012, 0.012], [0.001, w / 2 - 0.012, d - 0.012], (20, 22, 30))
        tilt = np.radians(-18)
        Rl = axis_angle([0, 1, 0], tilt)
        T_lid = np.concatenate([Rl, [[d / 2 - 0.004], [0], [0.014]]], axis=1)
        lid_all = union([lid, screen]).transform(T_lid)
        return _placed(union([base, keys, lid_all]), x, y, yaw)
    if kind == "plant":
        r, h, c = p
        pot = cylinder(r * 0.75, [0, 0, 0], [0, 0, h], c, 28, radius1=r)
        soil = cylinder(r * 0.92, [0, 0, h - 0.01], [0, 0, h - 0.004], (70, 50, 35), 28)
        leaves = []
        for k in range(7):
            a = np.radians(k * 51.4)
            leaf = mf.Manifold.sphere(1.0, 12).scale([0.05, 0.016, 0.008])
            leaf = paint(leaf, (60 + 8 * k, 130 + 6 * k, 55))
            R = axis_angle([np.cos(a + np.pi / 2), np.sin(a + np.pi / 2), 0], np.radians(-35))
            R = R @ axis_angle([0, 0, 1], a)
            leaves.append(leaf.transform(np.concatenate([R, [[0.035 * np.cos(a)], [0.035 * np.sin(a)],
                                                             [h + 0.03]]], axis=1)))
        return _placed(union([pot, soil, *leaves]), x, y, yaw)
    if kind == "monitor":
        w, hgt, c = p
        foot = box([-0.09, -0.12, 0], [0.09, 0.12, 0.012], c, 0.004)
        neck = box([0.02, -0.025, 0.01], [0.045, 0.025, 0.12], c, 0.004)
        panel = box([0.0, -w / 2, 0.10], [0.025, w / 2, 0.10 + hgt], c, 0.006)
        glass = box([-0.0008, -w / 2 + 0.01, 0.11], [0.001, w / 2 - 0.01, 0.09 + hgt], (12, 14, 20))
        return _placed(union([foot, neck, panel, glass]), x, y, yaw)
    if kind == "box":
        sx, sy, sz, c = p
        return _placed(box([-sx / 2, -sy / 2, 0], [sx / 2, sy / 2, sz], c, 0.002), x, y, yaw)
    raise ValueError(f"unknown clutter kind {kind!r}")


# ------------------------------------------------------------------------------------ rendering

def scene_meshes(spec: SceneSpec, rng: np.random.Generator
                 ) -> tuple[list[trimesh.Trimesh], list[trimesh.Trimesh]]:
    """(room meshes: desk, wall, floor; clutter meshes), world frame."""
    dx, dy = spec.desk_size
    x0, x1, y0, y1 = -dx / 2, dx / 2, -dy / 2, dy / 2
    style = {"oak": (178, 128, 80), "white": (214, 212, 206), "dark": (92, 64, 44)}[spec.desk_style]
    if spec.desk_style == "white":
        top_img = plain_texture(rng, style, 0.04, 256, 30.0)
    else:
        top_img = wood_texture(rng, style)
    desk_top = textured_quad([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], top_img, (1.0, 2.0), 12)
    edge_c = tuple(int(v * 0.8) for v in style)
    slab = to_trimesh(box([x0, y0, -0.03], [x1, y1, -0.0005], edge_c, 0.003))
    legs = [to_trimesh(box([sx * (dx / 2 - 0.05) - 0.025, sy * (dy / 2 - 0.05) - 0.025, -0.74],
                           [sx * (dx / 2 - 0.05) + 0.025, sy * (dy / 2 - 0.05) + 0.025, -0.03], (60, 60, 64)))
            for sx in (-1, 1) for sy in (-1, 1)]
    xw = x1 + spec.wall_gap
    wall_img = plain_texture(rng, spec.wall_rgb, 0.05, 256, 25.0)
    wall = textured_quad([[xw, y1 + 1.5, -0.74], [xw, y0 - 1.5, -0.74], [xw, y0 - 1.5, 1.6],
                          [xw, y1 + 1.5, 1.6]], wall_img, (4.0, 3.0), 16)
    floor_img = plain_texture(rng, spec.floor_rgb, 0.10, 256, 6.0)
    floor = textured_quad([[x0 - 2.5, y0 - 2.5, -0.74], [xw, y0 - 2.5, -0.74], [xw, y1 + 2.5, -0.74],
                           [x0 - 2.5, y1 + 2.5, -0.74]], floor_img, (8.0, 8.0), 16)
    room = [desk_top, slab, *legs, wall, floor]
    if spec.side_wall:
        ys = y1 + 0.03
        side = textured_quad([[x0 - 2.5, ys, -0.74], [xw, ys, -0.74], [xw, ys, 1.6], [x0 - 2.5, ys, 1.6]],
                             plain_texture(rng, tuple(int(v * 0.93) for v in spec.wall_rgb), 0.05),
                             (4.0, 3.0), 16)
        room.append(side)
    clutter = [clutter_mesh(*c) for c in spec.clutter]
    return room, clutter


def camera_pose(spec: SceneSpec) -> np.ndarray:
    """``T_world_cam`` (OpenCV camera) from the eye, target and roll."""
    T = look_at(spec.eye, spec.target, up=[0, 0, 1])
    return T @ make_T(axis_angle([0, 0, 1], np.radians(spec.roll_deg)))


def ir_shadow(depth: np.ndarray, fx: float, baseline: float = 0.05, jump: float = 0.02, max_px: int = 24
              ) -> np.ndarray:
    """(H, W) bool: pixels the projector cannot light (stereo/structured-light shadow): background
    just right of a nearer edge, as wide as the disparity difference ``fx b (1/z_near - 1/z)``."""
    out = np.zeros(depth.shape, bool)
    d = np.nan_to_num(depth, nan=np.inf)
    for s in range(1, max_px + 1):
        near = np.full_like(d, np.inf)
        near[:, s:] = d[:, :-s]
        with np.errstate(invalid="ignore", divide="ignore"):
            width = fx * baseline * (1.0 / near - 1.0 / d)
        out |= (near < d - jump) & (width >= s)
    return out


def blobs(shape: tuple[int, int], rng: np.random.Generator, n: int, r: tuple[float, float]) -> np.ndarray:
    """(H, W) bool: ``n`` random elliptical holes with radii in ``r`` pixels."""
    m = np.zeros(shape, np.uint8)
    for _ in range(n):
        c = (int(rng.uniform(0, shape[1])), int(rng.uniform(0, shape[0])))
        ax = (int(rng.uniform(*r)), int(rng.uniform(*r)))
        cv2.ellipse(m, c, ax, float(rng.uniform(0, 180)), 0, 360, 1, -1)
    return m.astype(bool)


def shadowed(points_cam: np.ndarray, shadow_depth: np.ndarray, T_view_cam: np.ndarray, half_extent: float,
             bias: float) -> np.ndarray:
    """(H, W) float32 1 where a camera-frame point (H, W, 3; NaN = none) lies behind an occluder
    of the orthographic shadow map (``Renderer.render_view_depth``: ``size`` x ``size`` pixels over
    +-``half_extent`` metres, view-frame z), else 0."""
    size = shadow_depth.shape[0]
    p = apply(T_view_cam, points_cam.reshape(-1, 3))
    ok = np.isfinite(p).all(axis=1)
    scale = size / (2.0 * half_extent)
    ui = np.floor((np.nan_to_num(p[:, 0]) + half_extent) * scale).astype(np.int64)
    vi = np.floor((np.nan_to_num(p[:, 1]) + half_extent) * scale).astype(np.int64)
    ok &= (ui >= 0) & (ui < size) & (vi >= 0) & (vi < size)
    out = np.zeros(len(p), np.float32)
    with np.errstate(invalid="ignore"):
        out[ok] = shadow_depth[vi[ok], ui[ok]] < p[ok, 2] - bias  # NaN (no occluder) is False
    return out.reshape(points_cam.shape[:2])


def render_background(spec: SceneSpec, renderer: Renderer) -> RGBDFrame:
    """Render one background and give it sensor-like colour and depth (deterministic per seed)."""
    rng = np.random.default_rng(spec.seed)
    K = spec.K
    renderer.set_intrinsics(K)
    T_world_cam = camera_pose(spec)
    T_cam_world = invert(T_world_cam)
    room, clutter = scene_meshes(spec, rng)
    room_items = [RenderItem(RenderMesh.from_trimesh(m), T_cam_world, 1, 1) for m in room]
    clutter_items = [RenderItem(RenderMesh.from_trimesh(m), T_cam_world, 2 + i, 1)
                     for i, m in enumerate(clutter)]
    items = room_items + clutter_items
    L_cam = tuple(float(v) for v in (T_cam_world[:3, :3] @ np.asarray(spec.light_dir, float)))
    fill = tuple(float(v) for v in (T_cam_world[:3, :3] @ np.array([-0.4, -0.6, -0.7])))
    lights = (Light(L_cam, spec.light_rgb, 0.62), Light(fill, (0.9, 0.95, 1.0), 0.18))
    out = renderer.render(items, lights=lights, ambient=(spec.ambient,) * 3)
    depth = out.depth.astype(np.float32)
    points = K.backproject(np.where(np.isfinite(depth), depth, np.nan))
    # Shadows of the clutter from the key light (a shadow map over the desk).
    rgb = out.rgb.astype(np.float32)
    if clutter_items:
        center = T_cam_world[:3, :3] @ np.zeros(3) + T_cam_world[:3, 3]
        radius = 1.2
        T_view_cam = light_view(np.asarray(L_cam), center, radius)
        sd = renderer.render_view_depth(clutter_items, T_view_cam, radius, 1024, 0.0, 4 * radius)
        sh = shadowed(points, sd, T_view_cam, radius, 0.004)
        sh[out.instance_id >= 2] *= 0.0  # the clutter's own lit sides are shaded by the renderer
        sh = cv2.GaussianBlur(sh, (0, 0), 2.0)
        rgb *= (1.0 - 0.45 * sh)[..., None]
    # Colour: slight blur, vignette, sensor noise.
    rgb = cv2.GaussianBlur(rgb, (0, 0), 0.6)
    v, u = np.mgrid[0:K.height, 0:K.width]
    r2 = ((u - K.cx) / K.width) ** 2 + ((v - K.cy) / K.height) ** 2
    rgb *= (1.0 - 0.35 * r2)[..., None]
    rgb += rng.normal(0, 1.6, rgb.shape)
    color = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
    # Depth: the sensor model on every pixel, IR shadows, holes on dark glossy things, range limit.
    noisy = sensor_depth(depth, np.isfinite(depth), K.fx, rng, SensorParams(dropout=0.003))
    holes = ir_shadow(depth, K.fx) | blobs(depth.shape, rng, 6, (3, 10))
    dark = color.mean(axis=2) < 28
    holes |= dark & (rng.random(depth.shape) < 0.85)
    with np.errstate(invalid="ignore"):
        holes |= (noisy > 4.0) | (noisy < 0.2)
    noisy[holes] = np.nan
    # Truth: the desk plane n . x + d = 0 in the camera frame, n up (to the camera's side).
    n_cam = T_cam_world[:3, :3] @ np.array([0.0, 0.0, 1.0])
    p_cam = T_cam_world[:3, 3]
    d = -float(n_cam @ p_cam)
    truth = {
        "desk_plane": {"normal": [round(float(v), 9) for v in n_cam], "offset": round(d, 9),
                       "frame": "camera (OpenCV)", "equation": "n . x + offset = 0, metres, n up"},
        "T_world_cam": np.round(T_world_cam, 9).tolist(),
        "world": "z up, desk top surface z = 0, metres",
        "desk_size_m": list(spec.desk_size),
        "clutter": [{"kind": c[0], "x": c[1], "y": c[2], "yaw_deg": c[3]} for c in spec.clutter],
    }
    source = {"layout": "synthetic", "synthetic": True, "generator": "assets/make_assets.py",
              "description": spec.description, "seed": spec.seed, "truth": truth}
    return RGBDFrame(color, noisy.astype(np.float32), K, spec.bg_id, source)


def desk_truth(frame: RGBDFrame) -> tuple[np.ndarray, float]:
    """The rendered desk plane of a synthetic background: (unit normal, offset), camera frame."""
    p = frame.source["truth"]["desk_plane"]
    return np.asarray(p["normal"], float), float(p["offset"])


def catalogue() -> list[SceneSpec]:
    """The bundled backgrounds (fixed seeds)."""
    realsense = Intrinsics(615.2, 615.6, 321.8, 242.3, WIDTH, HEIGHT)
    kinect = Intrinsics(525.0, 525.0, 319.5, 239.5, WIDTH, HEIGHT)
    xtion = Intrinsics(570.3, 570.3, 319.5, 239.5, WIDTH, HEIGHT)
    books = [(150, 40, 40), (40, 80, 140), (210, 190, 150), (60, 120, 70)]
    return [
        SceneSpec("synthetic_desk_01", "oak desk against a cream wall: mug, books, pen cup", 101, realsense,
                  eye=(-0.72, -0.10, 0.48), target=(0.02, 0.02, 0.0), desk_style="oak",
                  clutter=[("mug", 0.18, -0.42, 30, 0.042, 0.095, (235, 235, 230)),
                           ("books", 0.22, 0.38, -8, 3, 0.22, 0.16, books),
                           ("pens", 0.28, -0.18, 0, 0.04, 0.10, (60, 60, 66))]),
        SceneSpec("synthetic_desk_02", "white desk, grey wall, laptop and plant", 202, kinect,
                  eye=(-0.62, 0.22, 0.55), target=(0.05, -0.02, 0.0), roll_deg=2.0, desk_style="white",
                  wall_rgb=(186, 190, 196), floor_rgb=(150, 130, 105),
                  light_dir=(0.5, -0.4, -1.0),
                  clutter=[("laptop", 0.14, 0.42, -12, 0.32, 0.22, (170, 172, 178)),
                           ("plant", 0.25, -0.50, 0, 0.06, 0.11, (190, 90, 60)),
                           ("mug", -0.05, -0.52, 75, 0.04, 0.09, (40, 90, 160))]),
        SceneSpec("synthetic_desk_03", "dark walnut desk, monitor by the wall, warm light", 303, xtion,
                  eye=(-0.80, -0.25, 0.42), target=(0.05, 0.05, 0.0), roll_deg=-1.5, desk_style="dark",
                  wall_rgb=(214, 206, 190), light_rgb=(1.0, 0.9, 0.78), light_dir=(0.1, 0.5, -1.0),
                  ambient=0.4,
                  clutter=[("monitor", 0.28, 0.05, 0, 0.50, 0.30, (40, 40, 44)),
                           ("box", 0.10, -0.50, 20, 0.12, 0.09, 0.06, (200, 170, 120)),
                           ("pens", 0.20, 0.48, 0, 0.035, 0.09, (180, 180, 185))]),
        SceneSpec("synthetic_desk_04", "oak desk in a corner, books and a mug, close view", 404, realsense,
                  eye=(-0.52, -0.30, 0.40), target=(0.05, 0.15, 0.0), desk_style="oak", side_wall=True,
                  desk_size=(0.70, 1.30), wall_rgb=(235, 232, 225),
                  light_dir=(0.2, 0.6, -1.0),
                  clutter=[("books", 0.20, 0.48, 80, 4, 0.21, 0.15, books[::-1]),
                           ("mug", 0.22, -0.22, -40, 0.04, 0.10, (200, 60, 50)),
                           ("box", -0.05, 0.52, 10, 0.08, 0.14, 0.04, (90, 90, 160))]),
        SceneSpec("synthetic_desk_05", "white desk seen from higher up, clutter along the wall", 505, kinect,
                  eye=(-0.58, 0.0, 0.70), target=(0.06, 0.0, 0.0), roll_deg=0.8, desk_style="white",
                  wall_rgb=(200, 214, 205), floor_rgb=(95, 95, 100), light_dir=(-0.2, 0.3, -1.0),
                  clutter=[("plant", 0.27, 0.45, 0, 0.05, 0.10, (230, 230, 225)),
                           ("books", 0.24, -0.30, 5, 2, 0.24, 0.17, books[1:]),
                           ("pens", 0.28, 0.10, 0, 0.038, 0.10, (30, 30, 34)),
                           ("mug", 0.05, 0.55, 200, 0.041, 0.092, (240, 200, 60))]),
    ]
