"""End-to-end generation throughput: labelled images/s on 1 and 2 workers, time per stage,
the ratio to rendering alone, peak memory per worker, and the same scenes rendered with
Blender's Cycles (16 samples, no denoising; ``bench/blender_scene.py``) when ``bpy`` is installed
(the optional extra ``blender``), with the ratio of its time per image to the pipeline's.

640x480 backgrounds, 3-6 objects per image. Uses the bundled assets by default, or
``--real`` (``REART_REAL_DATA``, default ../shared/real: UCN tabletop frames + PartNet-Mobility
models). Run: ``.venv/bin/python bench/generate.py [--images 64] [--reuse 4] [--real]
[--blender-images 3]``. On a shared machine compare runs of one command, not absolute figures.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import tempfile
import time
from pathlib import Path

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
    # 1 worker runs in this process; more run in child processes.
    self_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"peak worker memory: {rss:.0f} MB (child workers), {self_mb:.0f} MB (this process, 1 worker)")
    if args.blender_images > 0:
        blender(cfg, tmp, args.blender_images, per_image_wall)
    shutil.rmtree(tmp, ignore_errors=True)


def cpu_seconds(children: bool = True) -> float:
    """User + system CPU seconds of this process and (``children``) its finished children."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + (kids.ru_utime + kids.ru_stime if children else 0.0)


def pipeline_scenes(cfg, n: int) -> list[dict]:
    """The first ``n`` scenes of the job as the pipeline renders them: render items (meshes,
    colours, poses), lights, ambient and the background's intrinsics."""
    from samert.plan import sample_seed
    from samert.worker import JobWorker, prepare

    context = prepare(cfg, progress=False)
    context["out"] = ""
    worker = JobWorker(cfg, context)
    out = []
    for i in range(n):
        scene, bg_id, _ = worker.scene(i, sample_seed(cfg, i), 0)
        frame, _ = worker.frame_and_desk(bg_id)
        out.append({"items": worker.maker.render_items(scene), "lights": scene.lights,
                    "ambient": scene.ambient, "intrinsics": frame.intrinsics})
    return out


def blender(cfg, tmp: Path, n: int, per_image_wall: dict[int, float]) -> None:
    import blender_scene

    why = blender_scene.available()
    if why is not None:
        print(f"Blender: not compared (bpy does not import: {why}; install the extra: "
              "`.venv/bin/pip install --no-deps bpy`)")
        return
    scenes = pipeline_scenes(cfg, n)
    r = blender_scene.render_cycles(scenes, tmp / "cycles")
    tri = sum(r["triangles"]) / len(r["triangles"])
    print(f"Blender Cycles (16 samples, no denoising, RGB + depth + object index, {n} of the same scenes, "
          f"{tri / 1e3:.0f}k triangles on average): {r['render']:.2f} s/image render "
          f"(+ {r['build']:.2f} s scene set-up)")
    for w, wall in sorted(per_image_wall.items()):
        print(f"  Cycles render time / pipeline time per image with {w} worker(s): {r['render'] / wall:.0f}x "
              "(pipeline: physics, render, labels, encode and shard write included)")


if __name__ == "__main__":
    main()
