"""Scene benchmark: settled SAMERT scenes on the real desks, checked without the physics engine.

Desks: every frame of ``backgrounds/ucn_tabletop`` (ucn), ``backgrounds/ycbvideo_posecnn`` (ycbv)
and ``backgrounds/formats/TUM_*`` (tum) under ``$REART_REAL_DATA``, found once (the plane is cached:
desk finding is not part of the time per scene). Models: the PartNet-Mobility models there that
fit a desk, at desk-object sizes. Scene k uses desk k mod n and seed ``--seed + k`` until
``--scenes`` scenes are made (a desk that takes nothing is recorded and skipped).

Printed: time per scene (placement + physics, ms), physics steps and tries per scene; from the
check on the visual meshes (``samert.plausibility.check_scene``: python-fcl, winding numbers, exact
plane and box distances): the lowest point's height above the desk (or an obstacle beneath it),
the deepest interpenetration (instance pairs, desk, obstacles) and joint states outside their
limits; and whether seeds repeat bit for bit. Run: ``.venv/bin/python bench/scenes.py --scenes 200``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from reart_data.collision import DecompositionParams  # noqa: E402
from reart_data.rgbd import list_frames, load_frame  # noqa: E402
from samert.desk import find_desk  # noqa: E402
from samert.library import load_library  # noqa: E402
from samert.placement import PlacementError, PlacementParams, ScenePlacer  # noqa: E402
from samert.plausibility import check_scene  # noqa: E402

# PartNet-Mobility categories that fit a desk, with sizes (rest-state box diagonal, metres)
DESK_SIZES = {
    "stapler": (0.10, 0.20), "box": (0.10, 0.25), "laptop": (0.25, 0.38), "eyeglasses": (0.12, 0.17),
    "trashcan": (0.15, 0.28), "storagefurniture": (0.20, 0.35), "table": (0.20, 0.35),  # table_drawers
}
BACKGROUNDS = (("ucn_tabletop", "ucn", None), ("ycbvideo_posecnn", "ycbv", None), ("formats", "tum", "TUM*"))


def stats(values, unit: str = "", scale: float = 1.0, fmt: str = ".2f") -> str:
    v = np.asarray(values, dtype=float) * scale
    if not len(v):
        return "none"
    q = np.percentile(v, [0, 50, 95, 100])
    return (f"min {q[0]:{fmt}}  median {q[1]:{fmt}}  p95 {q[2]:{fmt}}  max {q[3]:{fmt}} {unit}  "
            f"(mean {v.mean():{fmt}}, n {len(v)})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--objects", type=int, nargs=2, default=(3, 6), metavar=("MIN", "MAX"))
    ap.add_argument("--gap", type=float, default=0.005, help="footprint clearance at the drop, m")
    ap.add_argument("--drop", type=float, default=0.02, help="drop height, m")
    ap.add_argument("--fast", action="store_true", help="coarser convex decomposition (quicker cold cache)")
    ap.add_argument("--no-check", action="store_true", help="skip the visual-mesh check")
    ap.add_argument("--repeat", type=int, default=5, help="scenes regenerated to test determinism")
    ap.add_argument("--json", type=Path, help="write every scene's figures here")
    ap.add_argument("--real", type=Path, default=Path(os.environ.get("REART_REAL_DATA", "../shared/real")))
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("reart_data.model").setLevel(logging.ERROR)   # box_100676's unnormalised axes

    t0 = time.perf_counter()
    desks = []
    for folder, layout, pattern in BACKGROUNDS:
        for path in list_frames(args.real / "backgrounds" / folder, layout, pattern):
            desk = find_desk(load_frame(path, layout))
            desk.name = f"{folder}/{desk.name}"
            desks.append(desk)
    t_desks = time.perf_counter() - t0
    entries = [e for e in load_library(args.real / "articulated") if e.category in DESK_SIZES]
    params = PlacementParams(objects_per_image=tuple(args.objects), size_m=DESK_SIZES, gap_m=args.gap,
                             drop_height_m=args.drop,
                             decomposition=DecompositionParams.fast() if args.fast else DecompositionParams())
    placer = ScenePlacer(entries, params)
    t0 = time.perf_counter()
    prepared = placer.prepared()
    t_models = time.perf_counter() - t0
    models = {m.entry.id: m.model for m in prepared}
    print(f"{len(desks)} desks found in {t_desks:.1f} s; {len(prepared)} models prepared in {t_models:.1f} s "
          f"({', '.join(f'{m.entry.id}: {sum(len(p.pieces) for p in m.pieces.values())} pieces' for m in prepared)})")

    rows, skipped, scenes = [], [], []
    k = 0
    while len(rows) < args.scenes and k < 3 * args.scenes:
        desk = desks[k % len(desks)]
        seed = args.seed + k
        k += 1
        t = time.perf_counter()
        try:
            scene = placer.place(desk, seed=seed, sample_index=len(rows))
        except PlacementError as err:
            skipped.append(str(err))
            continue
        ms = (time.perf_counter() - t) * 1000
        row = {"desk": desk.name, "seed": seed, "ms": ms, "steps": scene.stats["steps"], "tries": scene.tries,
               "requested": scene.stats["requested"], "placed": len(scene.instances),
               "rejected": scene.stats["rejected"], "skipped_models": sorted(scene.stats["skipped_models"])}
        if not args.no_check:
            t = time.perf_counter()
            chk = check_scene(scene, desk, models)
            row.update(check_ms=(time.perf_counter() - t) * 1000, max_float_mm=chk.max_float_m * 1000,
                       max_pen_mm=chk.max_penetration_m * 1000,
                       joint_faults=sum(len(i.joint_faults) for i in chk.instances),
                       min_gap_mm=None if chk.min_clearance_m is None else chk.min_clearance_m * 1000,
                       gaps_mm=[g * 1000 for g in chk.pair_clearance_m.values()],
                       faults=chk.faults(0.003, 0.002),
                       floats_mm=[i.float_m * 1000 for i in chk.instances])
        rows.append(row)
        scenes.append((desk, scene))

    n = len(rows)
    inst = sum(r["placed"] for r in rows)
    print(f"\n{n} scenes ({k} attempted; {len(skipped)} desks refused), {inst} instances "
          f"({inst / max(n, 1):.2f} per scene; requested {sum(r['requested'] for r in rows)})")
    print("time per scene  ", stats([r["ms"] for r in rows], "ms", fmt=".1f"))
    print("physics steps   ", stats([r["steps"] for r in rows], "steps", fmt=".0f"))
    print("tries per scene ", stats([r["tries"] for r in rows], "", fmt=".0f"), " histogram",
          dict(sorted(Counter(r["tries"] for r in rows).items())))
    rej = Counter()
    for r in rows:
        rej.update(r["rejected"])
    print("rejected instances (resampled):", dict(rej) or "none")
    skip_models = Counter(m for r in rows for m in r["skipped_models"])
    print("models skipped as too big, per scene:", dict(skip_models) or "none")
    by_desk: dict[str, list[str]] = {}
    for reason in skipped:
        desk_name, _, why = reason.partition(": ")
        by_desk.setdefault(desk_name, []).append(why)
    for desk_name, whys in by_desk.items():
        print(f"refused {len(whys)} x {desk_name}, e.g.: {whys[0]}")
    if not args.no_check:
        print("check per scene ", stats([r["check_ms"] for r in rows], "ms", fmt=".0f"))
        print("lowest point above support, per instance ",
              stats([f for r in rows for f in r["floats_mm"]], "mm"))
        print("max float per scene      ", stats([r["max_float_mm"] for r in rows], "mm"))
        print("max interpenetration     ", stats([r["max_pen_mm"] for r in rows], "mm", fmt=".3f"))
        gaps = [g for r in rows for g in r["gaps_mm"]]
        print("closest approach of two instances, per scene ",
              stats([r["min_gap_mm"] for r in rows if r["min_gap_mm"] is not None], "mm"))
        print(f"instance pairs within 3 mm of each other (touching): {sum(g < 3.0 for g in gaps)} of {len(gaps)}")
        floating = sum(1 for r in rows for f in r["floats_mm"] if f > 3.0)
        deep = sum(1 for r in rows if r["max_pen_mm"] > 2.0)
        print(f"instances floating > 3 mm: {floating};  scenes with interpenetration > 2 mm: {deep};  "
              f"joint states outside limits: {sum(r['joint_faults'] for r in rows)}")
        for r in rows:
            for f in r["faults"]:
                print(f"  FAULT {r['desk']} seed {r['seed']}: {f}")

    same = 0
    for desk, scene in scenes[: args.repeat]:
        again = placer.place(desk, seed=scene.seed, sample_index=scene.sample_index)
        a, b = scene.to_dict(), again.to_dict()
        for d in (a, b):
            d["stats"] = {key: v for key, v in d["stats"].items() if key not in ("physics_ms", "total_ms", "settle")}
        same += a == b
    print(f"determinism: {same} of {min(args.repeat, len(scenes))} scenes regenerated bit for bit")
    placer.close()
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "refused": skipped}, indent=1))
    bad = (not args.no_check and any(r["faults"] for r in rows)) or same < min(args.repeat, len(scenes))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
