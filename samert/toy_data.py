"""Toy ReArtNOCS datasets: real articulated models on real desks, placed without physics.

A development tool, not library code: it needs ``samert`` (the renderer and compositor), which the
rest of ``reartnocs`` never imports. It stands in for ``samert generate`` until that lands:

    python -m samert.toy_data OUT --real /work/shared/real --samples 200 --seed 0 \\
        --unseen laptop_10040

writes ``OUT/000000.tar ...`` and ``OUT/manifest.json`` (with ``split: {seen, unseen}`` model ids).
Each sample puts 1-2 instances of the articulated models (``REAL/articulated/*/mobility.urdf``)
standing on the desk of a real UCN table-top frame at a random free spot, yaw and joint state
(uniform in the limits), at a hand-scale size (rest-state box diagonal, metres, per category).
Objects are not checked against each other beyond their spacing and there is no settling: good
for labels, not for realism.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reart_data.labels import scale_T
from reart_data.rgbd import load_frame
from reart_data.shards import save_manifest, shard_name, write_shard
from reart_data.transforms import axis_angle, make_T

from .placement import sample_joint_state

log = logging.getLogger(__name__)

SIZE_M = {"box": (0.18, 0.28), "eyeglasses": (0.14, 0.2), "laptop": (0.28, 0.38), "microwave": (0.3, 0.42),
          "refrigerator": (0.3, 0.45), "stapler": (0.12, 0.2), "storagefurniture": (0.3, 0.42),
          "table": (0.3, 0.42), "trashcan": (0.2, 0.3)}
DEFAULT_SIZE_M = (0.15, 0.35)


@dataclass
class ToyModel:
    model_id: str
    category: str
    urdf: str


def find_models(real_root: str | Path, only: Sequence[str] | None = None) -> list[ToyModel]:
    """The articulated models under ``REAL/articulated`` (folder ``category_id``)."""
    out = []
    for d in sorted((Path(real_root) / "articulated").iterdir()):
        urdf = d / "mobility.urdf"
        if urdf.is_file() and (not only or d.name in only):
            out.append(ToyModel(d.name, d.name.split("_")[0], str(urdf)))
    return out


def place(maker, model: ToyModel, desk, xy, yaw: float, size_m: float, q: dict, iid: int):
    """A model standing on the desk at desk coordinates ``xy`` (metres), yaw (radians) about the
    desk normal, scaled to a rest-state box diagonal of ``size_m`` metres; joint states ``q``."""
    from samert.scene import PlacedInstance

    art = maker.model(model.urdf)
    q = art.clip_state(q)
    lo, hi = art.mesh_at(q).bounds
    m_per_unit = size_m / float(np.linalg.norm(hi - lo))
    T_desk_model = make_T(axis_angle([0, 0, 1], yaw), [xy[0], xy[1], -lo[2] * m_per_unit])
    T_cam_model = desk.T_cam_desk @ T_desk_model
    poses = art.link_poses(q)
    return PlacedInstance(iid, model.model_id, model.urdf, model.category, m_per_unit, q, T_cam_model,
                          {n: T_cam_model @ scale_T(T, m_per_unit) for n, T in poses.items()})


def make_dataset(out: str | Path, real_root: str | Path, samples: int, seed: int = 0,
                 models: Sequence[str] | None = None, unseen: Sequence[str] = (),
                 per_image: tuple[int, int] = (1, 2), sensor_noise: bool = True, shadows: bool = True,
                 shard_size: int = 50, frames: Sequence[int] | None = None) -> Path:
    """Write a toy dataset of ``samples`` samples to ``out``; return ``out``.

    ``models`` restricts the model folders used (default all); ``unseen`` model ids are recorded
    as the manifest's unseen split (they are drawn like the others: filter at training time).
    ``frames`` picks UCN table-top frame indices (default all 9). Deterministic in ``seed``.
    """
    from samert.composite import CompositeParams, SensorParams
    from samert.desk import NoDeskError, find_desk
    from samert.sample import SampleMaker, SampleParams
    from samert.scene import DeskPlane, LightSpec, Scene

    out = Path(out)
    real_root = Path(real_root)
    toy = find_models(real_root, models)
    if not toy:
        raise ValueError(f"no articulated models under {real_root / 'articulated'}")
    bg_dir = real_root / "backgrounds" / "ucn_tabletop"
    paths = sorted(bg_dir.glob("*-depth.png"))
    if frames is not None:
        paths = [paths[i] for i in frames]
    backgrounds = []
    for p in paths:
        frame = load_frame(p, layout="ucn")
        try:
            backgrounds.append((f"ucn/{p.name[:6]}", frame, find_desk(frame)))
        except NoDeskError:
            log.warning("%s: no desk, frame not used", p)
    params = SampleParams(composite=CompositeParams(shadows=shadows),
                          sensor=SensorParams(enabled=sensor_noise))
    maker = SampleMaker(params)
    rng = np.random.default_rng(seed)
    entries, batch, index, made = [], [], 0, 0
    while made < samples:
        bg_id, frame, desk = backgrounds[int(rng.integers(len(backgrounds)))]
        n = int(rng.integers(per_image[0], per_image[1] + 1))
        insts, spots = [], []
        for iid in range(1, n + 1):
            m = toy[int(rng.integers(len(toy)))]
            lo_s, hi_s = SIZE_M.get(m.category, DEFAULT_SIZE_M)
            size = float(rng.uniform(lo_s, hi_s))
            for _ in range(20):
                xy = desk.sample_free(1, clearance=0.3 * size, rng=rng)
                if len(xy) and all(np.linalg.norm(xy[0] - s) > 0.55 * (size + z) for s, z in spots):
                    break
            else:
                continue
            spots.append((xy[0], size))
            q = sample_joint_state(maker.model(m.urdf), "uniform", rng)
            insts.append(place(maker, m, desk, xy[0], float(rng.uniform(-np.pi, np.pi)), size, q, iid))
        if not insts:
            continue
        lights = [LightSpec(tuple(rng.normal([0.2, 0.7, 0.6], 0.2)), (1.0, 0.95, 0.9),
                            float(rng.uniform(0.5, 0.9)))]
        scene = Scene(sample_index=made, seed=int(rng.integers(2**31)), background_id=bg_id,
                      intrinsics=frame.intrinsics, desk_plane=DeskPlane.of(desk), instances=insts,
                      lights=lights, ambient=(float(rng.uniform(0.3, 0.5)),) * 3,
                      background_info={"layout": "ucn"})
        sample, _ = maker.make(scene, frame)
        index += 1
        if not any((inst.get("pixels_visible") or 0) >= 200 for inst in sample.instances):
            continue
        batch.append(sample)
        made += 1
        if len(batch) == shard_size or made == samples:
            entries.append(write_shard(out / shard_name(len(entries)), batch))
            batch = []
    unseen = sorted(set(unseen))
    save_manifest(out, {"shards": entries, "counts": {"samples": made},
                        "split": {"seen": sorted(m.model_id for m in toy if m.model_id not in unseen),
                                  "unseen": unseen},
                        "generator": {"tool": "samert.toy_data", "seed": seed, "tries": index}})
    log.info("wrote %d samples in %d shards to %s", made, len(entries), out)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m samert.toy_data", description=__doc__.split("\n")[0])
    ap.add_argument("out")
    ap.add_argument("--real", required=True, help="the shared real data folder (REART_REAL_DATA)")
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--models", nargs="*", default=None, help="model folder names (default: all)")
    ap.add_argument("--unseen", nargs="*", default=[], help="model ids recorded as the unseen split")
    ap.add_argument("--per-image", type=int, nargs=2, default=(1, 2), metavar=("MIN", "MAX"))
    ap.add_argument("--no-sensor-noise", action="store_true")
    ap.add_argument("--shard-size", type=int, default=50)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    make_dataset(args.out, args.real, args.samples, args.seed, args.models, args.unseen,
                 tuple(args.per_image), not args.no_sensor_noise, shard_size=args.shard_size)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
