"""Benchmark: `faom animate` + `faom check` on a 100k-face textured model (a printed figure).

The model is the real stapler_1 scan (10k faces) subdivided to 100 000 faces (UVs interpolated):
every face split once, then half of the result once more. It is taken through init, a polygon
segmentation of its top and the stapler's hinge, then animate (24 GIF frames + an 8-frame
contact sheet) and check (24 states per side, 6000 surface samples, voxel volume) are timed.

    REART_REAL_DATA=../shared/real .venv/bin/python bench/faom.py [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from faom.cli import main as faom  # noqa: E402

TOP_POLYGON = ["30,120", "260,70", "290,135", "262,142", "262,194", "160,194", "148,168", "132,153", "42,170",
               "30,170"]


def run(argv: list[str]) -> None:
    """One faom command; the benchmark stops with its exit code if it fails (not an assert: -O)."""
    rc = faom(argv)
    if rc != 0:
        raise SystemExit(f"faom {argv[0]} failed (exit {rc})")


def model_100k(scan: Path, out: Path, faces: int = 100_000) -> Path:
    """The scan subdivided to exactly ``faces`` faces, written as a textured OBJ."""
    from reart_data.urdf_write import write_obj

    m = trimesh.load(scan, process=False)
    v, f, uv = np.asarray(m.vertices), np.asarray(m.faces), np.asarray(m.visual.uv)
    v, f, attr = trimesh.remesh.subdivide(v, f, vertex_attributes={"uv": uv})
    extra = (faces - len(f)) // 3  # subdividing one face adds three
    v, f, attr = trimesh.remesh.subdivide(v, f, face_index=np.arange(extra), vertex_attributes=attr)
    big = trimesh.Trimesh(v, f, process=False)
    big.visual = trimesh.visual.TextureVisuals(uv=attr["uv"], material=m.visual.material)
    assert len(big.faces) == faces, len(big.faces)
    return write_obj(big, out / "stapler_100k.obj", appearance=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", help="work folder (default: a temporary one)")
    args = ap.parse_args()
    real = Path(os.environ.get("REART_REAL_DATA", "../shared/real"))
    scan = real / "scans" / "stapler_1" / "textured.obj"
    if not scan.is_file():
        print(f"no real data at {real} (set REART_REAL_DATA)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.out or tmp)
        obj = model_100k(scan, work / "scan")
        m = work / "model"
        t0 = time.perf_counter()
        run(["init", str(obj), "--category", "stapler", "--out", str(m), "--force"])
        run(["frame", str(m), "--flip-x"])
        run(["segment", str(m), "--part", "link1", "--polygon", "right", *TOP_POLYGON,
            "--view-size", "320"])
        run(["joint", str(m), "--name", "hinge", "--type", "revolute", "--parent", "base_link", "--child",
            "link1", "--origin", "-0.0273 0 -0.002", "--axis", "0 -1 0", "--limits", "0 0.6"])
        t_setup = time.perf_counter() - t0
        t1 = time.perf_counter()
        run(["animate", str(m)])
        t_anim = time.perf_counter() - t1
        t2 = time.perf_counter()
        rc = faom(["check", str(m)])
        t_check = time.perf_counter() - t2
        from faom.project import Project

        n = sum(len(pm.faces) for pm in Project.load(m).part_meshes().values())
    print(f"\nfaom bench: {n} faces after the cut (100000 in the scan); setup (init, frame, segment, joint) "
          f"{t_setup:.1f} s")
    print(f"faom bench: animate {t_anim:.2f} s + check {t_check:.2f} s = {t_anim + t_check:.2f} s "
          f"(target < 10 s; check exit {rc})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
