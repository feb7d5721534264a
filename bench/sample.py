"""Time per sample, split into render / shadows / composite / labels / encode, on a real desk.

3-6 PartNet-Mobility models stand on a real UCN tabletop frame (placed, not dropped: this
measures the sample stage alone; ``bench/generate.py`` measures whole jobs). Renders the same
scenes with shadows on and off. Run: ``.venv/bin/python bench/sample.py [--samples 20]``
(needs ``REART_REAL_DATA``, default ``../shared/real``).
"""

from __future__ import annotations

import argparse
import os
import time
from collections import Counter
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=20)
    args = ap.parse_args()
    from reart_data.labels import scale_T
    from reart_data.rgbd import load_frame
    from reart_data.shards import encode_sample
    from reart_data.transforms import axis_angle, make_T
    from samert.composite import CompositeParams
    from samert.desk import find_desk
    from samert.look import LightParams, sample_lights
    from samert.sample import SampleMaker, SampleParams
    from samert.scene import DeskPlane, PlacedInstance, Scene

    real = Path(os.environ.get("REART_REAL_DATA", Path(__file__).resolve().parents[1] / "../shared/real"))
    frame = load_frame(real / "backgrounds/ucn_tabletop/000003-depth.png", layout="ucn")
    desk = find_desk(frame)
    names = ["stapler_103299", "laptop_10040", "box_100676", "eyeglasses_101287", "trashcan_102209"]
    urdfs = [str(real / "articulated" / n / "mobility.urdf") for n in names]
    rng = np.random.default_rng(0)
    c = np.asarray(desk.support.representative_point().coords[0])
    scenes = []
    for i in range(args.samples):
        insts = []
        for k in range(int(rng.integers(3, 7))):
            urdf = urdfs[int(rng.integers(len(urdfs)))]
            xy, yaw, size = c + rng.uniform(-0.2, 0.2, 2), rng.uniform(0, 6.28), rng.uniform(0.1, 0.2)
            insts.append((urdf, xy, yaw, size, k + 1))
        lights, ambient = sample_lights(rng, LightParams())
        scenes.append((i, insts, lights, ambient))
    for shadows in (True, False):
        maker = SampleMaker(SampleParams(composite=CompositeParams(shadows=shadows)))
        totals: Counter = Counter()
        for i, insts, lights, ambient in scenes:
            placed = []
            for urdf, xy, yaw, size, iid in insts:
                model = maker.model(urdf)
                lo, hi = model.mesh_at().bounds
                s = size / float(np.linalg.norm(hi - lo))
                T_cam_model = desk.T_cam_desk @ make_T(axis_angle([0, 0, 1], yaw), [xy[0], xy[1], -lo[2] * s])
                poses = model.link_poses()
                placed.append(PlacedInstance(iid, model.name, urdf, "x", s, {}, T_cam_model,
                                             {n: T_cam_model @ scale_T(T, s) for n, T in poses.items()}))
            scene = Scene(sample_index=i, seed=i, background_id="ucn/000003", intrinsics=frame.intrinsics,
                          desk_plane=DeskPlane.of(desk), instances=placed, lights=lights, ambient=ambient)
            sample, t = maker.make(scene, frame)
            t0 = time.perf_counter()
            encode_sample(sample)
            t["encode"] = time.perf_counter() - t0
            if i > 0:  # the first sample uploads meshes and compiles shaders
                totals.update(t)
        n = len(scenes) - 1
        total = sum(totals.values())
        parts = ", ".join(f"{k} {1e3 * v / n:.1f} ms" for k, v in totals.items())
        print(f"shadows {'on ' if shadows else 'off'}: {1e3 * total / n:6.1f} ms/sample ({parts})")


if __name__ == "__main__":
    main()
