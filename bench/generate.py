"""End-to-end generation throughput: labelled images/s on 1 and 2 workers, time per stage,
the ratio to rendering alone, peak memory per worker, and the first ``--blender-images`` scenes
rendered with Blender's Cycles (16 samples, no denoising; ``bench/blender_scene.py`` in a child
process under ``.venv-blender/bin/python``, made by ``make bench-blender-env``: bpy 5.0 needs
Python 3.11 and NumPy 1.x), with the ratio of its time per image to the pipeline's and a check of
its object-index and depth passes against the pipeline's render. Without that environment (or a
``bpy`` that imports here) it says how to make it and prints the rest.

640x480 backgrounds, 3-6 objects per image. Uses the bundled assets by default, or
``--real`` (``REART_REAL_DATA``, default ../shared/real: UCN tabletop frames + PartNet-Mobility
models). Run: ``.venv/bin/python bench/generate.py [--images 64] [--reuse 4] [--real]
[--blender-images 3]``. On a shared machine compare runs of one command, not absolute figures.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def config(args, tmp: Path) -> Path:
    import yaml

    if args.real:
        real = Path(os.environ.get("REART_REAL_DATA", REPO / "../shared/real")).resolve()
        d = {"models": {"library": str(real / "articulated"), "split": "all",
                        "categories": ["stapler", "laptop", "box", "eyeglasses", "trashcan"]},
             "backgrounds": {"library": str(real / "backgrounds/ucn_tabletop"), "layout": "ucn"},
             "placement": {"size_m": {"default": [0.12, 0.25]}}}
    else:
        d = {"models": {"library": str(REPO / "assets/models")},
             "backgrounds": {"library": str(REPO / "assets/backgrounds")}}
    d |= {"seed": 0, "images": args.images, "shard_size": 8}
    d["placement"] = d.get("placement", {}) | {"objects_per_image": [3, 6],
                                                "images_per_arrangement": args.reuse}
    path = tmp / "bench.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--images", type=int, default=32)
    ap.add_argument("--reuse", type=int, default=2, help="images per settled arrangement")
    ap.add_argument("--real", action="store_true", help="real backgrounds and PartNet-Mobility models")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--blender-images", type=int, default=3, help="scenes rendered with Cycles (0: none)")
    args = ap.parse_args()
    from samert.config import load_config
    from samert.job import generate

    tmp = Path(tempfile.mkdtemp(prefix="reart-bench-"))
    # Warm the caches (collision decompositions, background analyses) outside the timing.
    generate(load_config(config(argparse.Namespace(**{**vars(args), "images": 2}), tmp)), tmp / "warm",
             workers=1, progress=False)
    cfg = load_config(config(args, tmp))
    per_image_wall = {}
    for w in [int(x) for x in args.workers.split(",")]:
        t, cpu, own = time.perf_counter(), cpu_seconds(), cpu_seconds(children=False)
        s = generate(cfg, tmp / f"w{w}", workers=w, progress=False)
        stop_fork_server()  # its CPU and its workers' then count among this process's children
        dt, cpu, own = time.perf_counter() - t, cpu_seconds() - cpu, cpu_seconds(children=False) - own
        per_image_wall[w] = dt / args.images
        per = {k: 1e3 * v / args.images for k, v in s.times.items()}
        stages = ", ".join(f"{k} {v:.0f}" for k, v in per.items())
        shard_kb = sum(p.stat().st_size for p in (tmp / f"w{w}").glob("*.tar")) / args.images / 1e3
        print(f"workers {w}: {args.images / dt:5.2f} images/s, {1e3 * dt / args.images:.0f} ms/image wall "
              f"(includes worker start-up); per image summed over workers (ms): {stages} "
              f"(sum {sum(per.values()):.0f}); all stages / render alone = "
              f"{sum(per.values()) / max(per['render'], 1e-9):.1f}x; shards {shard_kb:.0f} kB/image")
        # CPU time is what a busy (shared) machine distorts least; 2 idle cores make at most
        # 2 / (CPU s per image) images per second.
        kids = max(cpu - own, 0.0)
        print(f"  CPU (all processes, start-up included) {1e3 * cpu / args.images:.0f} ms/image "
              f"(this process {1e3 * own / args.images:.0f}, worker processes {1e3 * kids / args.images:.0f}): "
              f"2 idle cores kept busy would make {2 / (cpu / args.images):.1f} images/s")
        if s.startup:  # worker processes (1 worker runs in this process)
            print("  worker start-up, per worker: process start to its first sample "
                  + ", ".join(f"{x['first_sample_s']:.2f}" for x in s.startup) + " s (ready "
                  + ", ".join(f"{x['ready_s']:.2f}" for x in s.startup) + " s, CPU until ready "
                  + ", ".join(f"{x['cpu_s']:.2f}" for x in s.startup) + " s)")
    # 1 worker runs in this process; more run in child processes.
    self_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"peak worker memory: {rss:.0f} MB (child workers), {self_mb:.0f} MB (this process, 1 worker)")
    if args.blender_images > 0:
        blender(cfg, tmp, args.blender_images, per_image_wall)
    shutil.rmtree(tmp, ignore_errors=True)


def stop_fork_server() -> None:
    """End the fork server of samert's local workers (``samert.job.worker_context``), if one runs:
    ``RUSAGE_CHILDREN`` counts a process once it has ended (the server waits for its workers, so
    theirs come with it). The next job starts a new one, as a new command would."""
    from multiprocessing import forkserver

    stop = getattr(forkserver._forkserver, "_stop", None)  # private (Python 3.8+): the bench's only
    if stop is not None:
        stop()


def cpu_seconds(children: bool = True) -> float:
    """User + system CPU seconds of this process and (``children``) its finished children."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + (kids.ru_utime + kids.ru_stime if children else 0.0)


def pipeline_scenes(cfg, n: int) -> list[dict]:
    """The first ``n`` scenes of the job as the pipeline renders them: render items (meshes,
    colours, poses), lights, ambient, the background's intrinsics, and ``render``: the pipeline's
    own render of them (its depth and instance ids are what Cycles' passes are checked against)."""
    from reart_data.render import Light
    from samert.plan import sample_seed
    from samert.worker import JobWorker, prepare

    context = prepare(cfg, progress=False)
    context["out"] = ""
    worker = JobWorker(cfg, context)
    out = []
    for i in range(n):
        scene, bg_id, _ = worker.scene(i, sample_seed(cfg, i), 0)
        frame, _ = worker.frame_and_desk(bg_id)
        items = worker.maker.render_items(scene)
        lights = tuple(Light(lt.direction, lt.color, lt.intensity) for lt in scene.lights)
        render = worker.maker.renderer(frame.intrinsics).render(items, lights=lights, ambient=scene.ambient)
        out.append({"items": items, "lights": scene.lights, "ambient": scene.ambient,
                    "intrinsics": frame.intrinsics, "render": render})
    return out


BLENDER_VENV = REPO / ".venv-blender"


def blender_python() -> tuple[str | None, str]:
    """The Python that imports ``bpy`` cleanly: .venv-blender's (``make bench-blender-env``), else
    this one; ``(None, why not)`` when neither does. Tried in a child process. bpy 5.0 under
    NumPy 2 "imports", but only after an ImportError of its own NumPy 1.x modules on stderr: that
    counts as not importing."""
    why = []
    for py in (BLENDER_VENV / "bin/python", Path(sys.executable)):
        if not py.exists():
            why.append(f"no {py}")
            continue
        p = subprocess.run([str(py), "-c", "import bpy"], capture_output=True, text=True)
        errors = [ln for ln in p.stderr.splitlines() if "Error" in ln]
        if p.returncode == 0 and not errors:
            return str(py), ""
        why.append(f"{py}: {(errors or [f'exit {p.returncode}'])[-1].strip()}")
    return None, "; ".join(why)


def read_cycles_exr(path: Path) -> dict[str, np.ndarray]:
    """Blender's multilayer EXR: ``rgba`` (H, W, 4), ``depth`` (H, W; metres along the camera
    axis, inf or huge where nothing was hit) and ``index`` (H, W; the object index, 0 = none)."""
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as f:  # Blender 5: one part per pass
        ch = {name.split(".", 1)[-1]: c.pixels for part in f.parts  # names less "ViewLayer."
              for name, c in part.channels.items()}
    return {"rgba": np.stack([ch[f"Combined.{c}"] for c in "RGBA"], axis=-1),
            "depth": ch["Depth.Z"], "index": np.rint(ch["Object Index.X"]).astype(np.int64)}


def check_cycles(render, exr: dict[str, np.ndarray]) -> dict[str, float]:
    """Cycles' passes against the pipeline's render of the same scene: IoU of the object pixels
    (either's union of instances), the share of the pixels both cover where the instance ids
    agree, and the median and 90th percentile |depth difference| (mm) where they agree."""
    ours, theirs = render.instance_id.astype(np.int64), exr["index"]
    a, b = ours > 0, theirs > 0
    both = a & b
    same = both & (ours == theirs)
    dz = np.abs(exr["depth"][same].astype(np.float64) - render.depth[same]) * 1e3
    return {"iou": both.sum() / max((a | b).sum(), 1), "ids": same.sum() / max(both.sum(), 1),
            "dz_med": float(np.median(dz)) if dz.size else math.nan,
            "dz_p90": float(np.percentile(dz, 90)) if dz.size else math.nan}


def blender(cfg, tmp: Path, n: int, per_image_wall: dict[int, float]) -> None:
    import blender_scene

    python, why = blender_python()
    if python is None:
        print(f"Blender: not compared (bpy does not import: {why}). Make its environment with "
              "`make bench-blender-env` (.venv-blender/: Python 3.11, bpy 5.0.1 and its numpy<2, ~1 GB) "
              "and run this again.")
        return
    scenes = pipeline_scenes(cfg, n)
    blender_scene.save_scenes(scenes, tmp / "scenes.npz")
    out = tmp / "cycles"
    t = time.perf_counter()
    p = subprocess.run([python, str(Path(blender_scene.__file__)), str(tmp / "scenes.npz"), str(out)],
                       capture_output=True, text=True)
    wall = time.perf_counter() - t
    if p.returncode != 0:
        tail = " | ".join((p.stderr or p.stdout).strip().splitlines()[-3:])
        print(f"Blender: failed (exit {p.returncode} of {python} bench/blender_scene.py): {tail}")
        return
    r = json.loads((out / "timings.json").read_text())
    tri = sum(r["triangles"]) / len(r["triangles"])
    print(f"Blender {r['blender']} Cycles (16 samples, no denoising, RGB + depth + object index, CPU "
          f"{r['threads']} threads, {n} of the same scenes, {tri / 1e3:.0f}k triangles on average; {python}): "
          f"{r['render']:.2f} s/image render ({r['render_cpu']:.2f} s CPU), + {r['build']:.2f} s scene set-up; "
          f"{wall:.1f} s for the whole child process, bpy import and warm-up included")
    checks = [check_cycles(sc["render"], read_cycles_exr(out / f"{i:04d}.exr")) for i, sc in enumerate(scenes)]
    print("  Cycles' passes vs the pipeline's render, per scene: object-pixel IoU "
          + ", ".join(f"{c['iou']:.4f}" for c in checks) + "; instance ids agree on "
          + ", ".join(f"{100 * c['ids']:.2f}%" for c in checks) + " of the pixels both cover; |depth difference| "
          + "there median " + ", ".join(f"{c['dz_med']:.3f}" for c in checks)
          + " mm, p90 " + ", ".join(f"{c['dz_p90']:.3f}" for c in checks) + " mm")
    bad = [i for i, c in enumerate(checks) if not (c["iou"] > 0.9 and c["dz_med"] < 1.0)]
    if bad:
        print(f"  MISMATCH: Cycles did not render scene(s) {bad} as the pipeline did (IoU <= 0.9 or median "
              "|depth difference| >= 1 mm): its time is not comparable")
    for w, wall_w in sorted(per_image_wall.items()):
        print(f"  Cycles render time / pipeline time per image with {w} worker(s): {r['render'] / wall_w:.1f}x "
              "(pipeline: physics, render, labels, encode and shard write included)")


if __name__ == "__main__":
    main()
