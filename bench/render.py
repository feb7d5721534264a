"""Renderer benchmark: full label frames (colour, depth, ids, NOCS) per second at 640x480.

Scenes of 6 objects x 3 parts, ~50k and ~300k triangles, textured and vertex-coloured parts.
Each back end renders the same scene in the same process; the ratio of the default (gl) to the
pyrender reference (three passes) is printed. For gl also what generation draws per image: the
render with every part's amodal silhouette (``render_with_silhouettes``, or ``render`` then
``silhouettes`` where the renderer has no such method) and a 256 x 256 shadow map. Run: ``make
bench`` or ``.venv/bin/python bench/render.py [--platforms egl,osmesa] [--frames 20]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np


def make_scene(target_faces: int):
    import trimesh

    from reart_data.camera import Intrinsics
    from reart_data.render import RenderItem, RenderMesh
    from reart_data.transforms import axis_angle, make_T

    rng = np.random.default_rng(0)
    per_part = target_faces / 18
    n = max(4, int(round(np.sqrt(per_part / 4))))  # a uv sphere of count [n, n] has ~4 n^2 faces
    checker = (np.indices((256, 256)).sum(axis=0) // 32 % 2 * 180 + 40).astype(np.uint8)
    texture = np.stack([checker, 255 - checker, np.full_like(checker, 128)], axis=-1)
    items, faces = [], 0
    for obj in range(6):
        T_cam_obj = make_T(axis_angle(rng.normal(size=3), rng.uniform(0, np.pi)),
                           [(obj % 3 - 1) * 0.35, (obj // 3 - 0.5) * 0.35, 1.2])
        for part in range(3):
            sphere = trimesh.creation.uv_sphere(radius=1.0, count=[n, n])
            sphere.apply_scale(rng.uniform(0.04, 0.12, 3))
            sphere.apply_translation([(part - 1) * 0.09, 0, 0])
            if part == 0:
                uv = (sphere.vertices[:, :2] - sphere.vertices[:, :2].min(0)) / np.ptp(sphere.vertices[:, :2], 0)
                mesh = RenderMesh(sphere.vertices, sphere.faces, sphere.vertex_normals, uv=uv, texture=texture)
            else:
                colors = rng.integers(0, 255, (len(sphere.vertices), 4)).astype(np.uint8)
                mesh = RenderMesh(sphere.vertices, sphere.faces, sphere.vertex_normals, colors=colors)
            lo, hi = sphere.bounds
            d = np.linalg.norm(hi - lo)
            T_nocs = make_T(np.eye(3) / d, -(lo + hi) / 2 / d + 0.5)
            items.append(RenderItem(mesh, T_cam_obj, obj + 1, part + 1, T_nocs))
            faces += len(sphere.faces)
    return Intrinsics(615.0, 615.0, 319.5, 239.5, 640, 480), items, faces


def _timed(fn, frames: int) -> float:
    """Median seconds of ``fn()`` after two warm-up calls (uploads, shader compiles)."""
    for _ in range(2):
        fn()
    times = []
    for _ in range(frames):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def _time_backend(K, backend: str, items, lights, frames: int) -> dict:
    from reart_data.render import Renderer
    from samert.composite import light_view

    r = Renderer(K, backend=backend)
    row = {backend: _timed(lambda: r.render(items, lights=lights), frames)}
    if backend == "gl":
        groups = [[it] for it in items]  # one part each
        if hasattr(r, "render_with_silhouettes"):
            row["gl_sil"] = _timed(lambda: r.render_with_silhouettes(items, groups, lights=lights), frames)
        else:
            row["gl_sil"] = _timed(lambda: (r.render(items, lights=lights), r.silhouettes(groups)), frames)
        T_view_cam = light_view(np.array([0.3, 0.6, 1.0]), np.array([0.0, 0.0, 1.2]), 0.6)
        row["gl_shadow"] = _timed(lambda: r.render_view_depth(items, T_view_cam, 0.6, 256, 0.0, 2.4), frames)
    r.close()
    return row


def run_child(frames: int) -> dict:
    from reart_data.render import Light
    from reart_data.render.context import PLATFORM

    lights = (Light((0.3, 0.6, 1.0), (1.0, 0.95, 0.9), 0.7), Light((-0.5, 0.2, 1.0), (0.6, 0.7, 1.0), 0.4))
    results = {"platform": PLATFORM, "scenes": []}
    for target in (50_000, 300_000):
        K, items, faces = make_scene(target)
        row = {"faces": faces}
        for backend in ("gl", "pyrender"):
            row |= _time_backend(K, backend, items, lights, frames)
        results["scenes"].append(row)
    return results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--platforms", default="egl", help="comma-separated GL platforms to measure (egl, osmesa)")
    ap.add_argument("--frames", type=int, default=20, help="timed frames per back end and scene")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(run_child(args.frames)))
        return
    print(f"{'platform':8} {'triangles':>9} {'gl ms':>8} {'gl fps':>7} {'pyrender ms':>11} "
          f"{'pyr fps':>8} {'gl/pyrender':>11} {'gl+amodal ms':>12} {'shadow ms':>9}")
    for platform in args.platforms.split(","):
        env = {**os.environ, "REART_GL_PLATFORM": platform}
        out = subprocess.run([sys.executable, __file__, "--child", "--frames", str(args.frames)], env=env,
                             capture_output=True, text=True)
        if out.returncode != 0:
            print(f"{platform:8} failed: {out.stderr.strip().splitlines()[-1] if out.stderr else out.returncode}")
            continue
        res = json.loads(out.stdout.strip().splitlines()[-1])
        for row in res["scenes"]:
            gl, pr = row["gl"], row["pyrender"]
            print(f"{res['platform']:8} {row['faces']:>9} {gl * 1e3:8.1f} {1 / gl:7.1f} {pr * 1e3:11.1f} "
                  f"{1 / pr:8.1f} {pr / gl:10.2f}x {row['gl_sil'] * 1e3:12.1f} {row['gl_shadow'] * 1e3:9.1f}")


if __name__ == "__main__":
    main()
