"""CPU time of the GL side of generation per image: the stages render, amodal and shadows (and the
others of ``SampleMaker.make``) on the scenes of a job, in one process, physics and encoding left out.

CPU seconds (``time.process_time``: this process's threads, llvmpipe's rasteriser threads
included) are what a shared machine distorts least; wall time is printed beside them. The scenes
are made first, then made into samples twice: the first pass pays the mesh uploads (each image's
procedural textures are new meshes), the second only the drawing. ``--dump DIR`` writes every
sample's maps (``KEY.npz``) and labels (``KEY.json``) of the first pass, to compare two trees
byte for byte with ``--compare A B``. Run: ``.venv/bin/python bench/gl_stages.py [--config
configs/demo.yaml] [--images 32] [--dump DIR]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import types
from collections import Counter
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def bench_config(tmp: Path, images: int) -> Path:
    """The scenes of ``bench/generate.py`` (bundled assets, 3-6 objects, 4 images per arrangement)."""
    import yaml

    d = {"models": {"library": str(REPO / "assets/models")},
         "backgrounds": {"library": str(REPO / "assets/backgrounds")}, "seed": 0, "images": images, "shard_size": 8,
         "placement": {"objects_per_image": [3, 6], "images_per_arrangement": 4}}
    path = tmp / "bench.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


def run(config: Path, images: int, dump: Path | None) -> None:
    import samert.sample
    from samert.config import load_config
    from samert.plan import sample_seed
    from samert.worker import JobWorker, prepare

    cfg = load_config(config)
    context = prepare(cfg, progress=False)
    context["out"] = tempfile.mkdtemp(prefix="reart-gl-stages-")
    worker = JobWorker(cfg, context)
    scenes = []
    for i in range(images):
        scene, bg_id, _ = worker.scene(i, sample_seed(cfg, i), 0)
        scenes.append((scene, worker.frame_and_desk(bg_id)[0]))
    worker.maker.make(*scenes[0])  # the GL context and shaders, outside the timing
    samert.sample.time = types.SimpleNamespace(perf_counter=time.process_time)  # stage times in CPU seconds
    tri = np.mean([sum(len(it.mesh.faces) for it in worker.maker.render_items(s)) for s, _ in scenes])
    print(f"{images} images of {config.name}, {tri / 1e3:.1f}k triangles per image on average")
    for name in ("first (uploads)", "second (warm)"):
        stages: Counter = Counter()
        cpu, wall = time.process_time(), time.perf_counter()
        for scene, frame in scenes:
            sample, t = worker.maker.make(scene, frame)
            stages.update(t)
            if dump is not None and name.startswith("first"):
                dump.mkdir(parents=True, exist_ok=True)
                np.savez(dump / f"{sample.key}.npz", rgb=sample.rgb, depth=sample.depth, instance=sample.instance,
                         part=sample.part, nocs=sample.nocs)
                (dump / f"{sample.key}.json").write_text(json.dumps(sample.labels, sort_keys=True))
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        per = {k: 1e3 * v / images for k, v in stages.items()}
        gl = per.get("render", 0) + per.get("amodal", 0) + per.get("shadows", 0)
        print(f"  {name:16} CPU ms/image: " + ", ".join(f"{k} {v:.1f}" for k, v in per.items())
              + f"; GL side (render + amodal + shadows) {gl:.1f}; all {1e3 * cpu / images:.1f} "
              f"(wall {1e3 * wall / images:.1f})")


def compare(a: Path, b: Path) -> int:
    """Every map and label document of two dumps; colour differences in 8-bit levels."""
    keys = sorted(p.stem for p in a.glob("*.npz"))
    if not keys or keys != sorted(p.stem for p in b.glob("*.npz")):
        print(f"the dumps hold different samples: {a} {b}")
        return 1
    differ, rgb_max = [], 0
    for k in keys:
        x, y = np.load(a / f"{k}.npz"), np.load(b / f"{k}.npz")
        differ += [f"{k}:{f}" for f in ("depth", "instance", "part", "nocs") if x[f].tobytes() != y[f].tobytes()]
        if (a / f"{k}.json").read_text() != (b / f"{k}.json").read_text():
            differ.append(f"{k}:labels")
        rgb_max = max(rgb_max, int(np.abs(x["rgb"].astype(int) - y["rgb"].astype(int)).max()))
    verdict = "differ: " + " ".join(differ) if differ else "identical"
    print(f"{len(keys)} samples: depth, ids, NOCS and labels {verdict}; "
          f"colour max abs difference {rgb_max} (8-bit levels)")
    return 1 if differ else 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path, help="a job config (default: the scenes of bench/generate.py)")
    ap.add_argument("--images", type=int, default=32)
    ap.add_argument("--dump", type=Path, help="write the first pass's maps and labels here")
    ap.add_argument("--compare", nargs=2, type=Path, metavar=("A", "B"), help="compare two dumps and exit")
    args = ap.parse_args()
    if args.compare:
        sys.exit(compare(*args.compare))
    config = args.config or bench_config(Path(tempfile.mkdtemp(prefix="reart-gl-stages-")), args.images)
    run(config, args.images, args.dump)


if __name__ == "__main__":
    main()
