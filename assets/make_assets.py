#!/usr/bin/env python
"""Rebuild the bundled assets (``assets/models``, ``assets/distractors``, ``assets/backgrounds``).

    .venv/bin/python assets/make_assets.py                 # every library, into assets/
    .venv/bin/python assets/make_assets.py --only models --preview /tmp/assets_preview
    .venv/bin/python assets/make_assets.py --scans ../shared/real/scans   # where the real scans are
    .venv/bin/python assets/make_assets.py --variants 4 --out out/reartnocs/models_more   # training-only models

Real scans (``assets/scan_models.py``). The real-scan models (``models/<category>/<id>_scan``) and
the rigid distractors (``distractors/``) are built from the real scans in ``--scans`` (default
``$REART_REAL_DATA/scans``, else the repository's ``../shared/real/scans``), through FAOM for the
articulated ones, from the annotations in ``assets/scans/``. Without the scans, one line says so:
the committed real-scan models are carried over into the rebuilt models library as they are, and
``distractors/`` is left as it is.

Models. Every model is made the way an annotator makes one from a scan (``assets/faom_build.py``,
``docs/assets.md``): the procedural parts (``assets/shapes.py``) are merged into ONE scan-like
mesh (vertex colours, no part information), which goes through FAOM: a project from the scan,
segmentation steps, joint proposals, a deliberately imperfect first joint guess that FAOM's check
rejects, refine, check again, export of the URDF package. The per-face truth of the parts and the
true joints are kept only to verify what FAOM produced (segmentation exact, refined joints on the
designed ones); ``models/build_report.json`` records it all.

Backgrounds. Rendered tabletop scenes (``assets/scenes.py``) with a depth-sensor model, stored as
a samert background library in the ``reart`` frame layout; each frame keeps its rendered truth
(the desk plane) in ``frame.json`` ``source.truth``. They are SYNTHETIC stand-ins; real captures
are the user's to bring.

Deterministic: fixed seeds, no clocks or absolute paths in any file; rerunning gives the same
bytes (checked by ``--check-determinism``). Each library is written into a temporary sibling
folder and renamed into place, so ``assets/models`` and ``assets/backgrounds`` are either the old
or the new complete library, never half of one. Frames and units: metres, radians; model frame
z up, x to the object's front; camera frames OpenCV.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh
from tqdm import tqdm

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

import scan_models  # noqa: E402  (siblings of this script)
import scenes  # noqa: E402
import shapes  # noqa: E402
from shapes import ModelSpec  # noqa: E402

from faom.project import JointSpec  # noqa: E402
from reart_data.errors import InputError  # noqa: E402
from reart_data.io import atomic_folder  # noqa: E402
from reart_data.transforms import axis_angle, make_T  # noqa: E402

log = logging.getLogger("make_assets")

MODELS_FORMAT = "reart.assets.models/1"
SEED = 20240601
# One unseen model per category (held out for validation, as ReArt-48 held out 11 of 48).
UNSEEN = ("box_03", "stapler_03", "cutter_03", "drawer_03", "scissors_03")
# The seed's category names (seed_faom/urdf_metas.json) where they differ from ours.
SEED_CATEGORY = {"scissors": "scissor"}
SYNTHETIC_SOURCE = "synthetic: procedural parts (assets/shapes.py) through FAOM (assets/faom_build.py)"


# ------------------------------------------------------------------------------- small helpers

def sha256_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_json(path: Path, data: object) -> None:
    """Stable JSON (sorted keys, 1-space indent, trailing newline)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1, sort_keys=True, allow_nan=False) + "\n")


def joint_transform(j: JointSpec, q: float) -> np.ndarray:
    """4x4 motion (MODEL frame) of joint ``j``'s child at state ``q`` relative to rest."""
    if j.type == "revolute":
        R = axis_angle(j.axis, q)
        return make_T(R, j.origin - R @ j.origin)
    return make_T(t=j.axis * q)


# ------------------------------------------------------------------------------ annotator input

def scan_mesh(spec: ModelSpec, rng: np.random.Generator) -> tuple[trimesh.Trimesh, np.ndarray]:
    """The parts merged into one scan-like mesh (MODEL frame, metres, vertex colours with a
    scanner's albedo unevenness) and the true part index (0-based, ``spec.parts`` order) per face.
    The mesh itself carries no part information: that is what segmentation recovers."""
    meshes, labels = [], []
    for k, mesh in enumerate(spec.parts.values()):
        meshes.append(shapes.mottle(mesh, rng, 0.05))
        labels.append(np.full(len(mesh.faces), k, np.int32))
    merged = trimesh.util.concatenate(meshes)
    return merged, np.concatenate(labels)


def perturbed_guess(spec: ModelSpec, rng: np.random.Generator, tilt_deg: tuple[float, float] = (2.0, 4.0),
                    shift_m: tuple[float, float] = (0.002, 0.004)) -> list[JointSpec]:
    """A deliberately imperfect first joint guess, as an annotator clicks it: each axis tilted by
    ``tilt_deg`` (degrees) about a random perpendicular; a revolute axis line moved by ``shift_m``
    (metres) in a random direction perpendicular to it (MODEL frame)."""
    out = []
    for j in spec.joints:
        perp = np.cross(j.axis, rng.normal(size=3))
        perp /= np.linalg.norm(perp)
        axis = axis_angle(perp, np.radians(rng.uniform(*tilt_deg))) @ j.axis
        origin = j.origin.copy()
        if j.type == "revolute":
            d = np.cross(j.axis, rng.normal(size=3))
            origin = origin + rng.uniform(*shift_m) * d / np.linalg.norm(d)
        out.append(JointSpec(j.name, j.type, j.parent, j.child, origin, axis / np.linalg.norm(axis),
                             j.lower, j.upper))
    return out


# ------------------------------------------------------------------------------------ models

BuildModel = Callable[[ModelSpec, Path, Path, np.random.Generator], dict]


def build_models(out_dir: Path, build_one: BuildModel, only: list[str] | None = None,
                 progress: bool = True, scans: Path | None = None, old_dir: Path | None = None) -> list[dict]:
    """Build every catalogue model into ``out_dir/<category>/<model_id>/``, the real-scan models
    (from ``scans``; without them, carried over from the committed library ``old_dir``), and write
    ``out_dir/index.json``, ``build_report.json`` (procedural) and ``scan_report.json`` (real scans).
    ``build_one(spec, model_dir, work_dir, rng)`` returns the model's build record (what FAOM did,
    before/after figures)."""
    specs = [s for s in shapes.catalogue() if not only or s.model_id in only]
    records = []
    with tempfile.TemporaryDirectory(prefix="make_assets_work_") as work_root:
        for k, spec in enumerate(tqdm(specs, desc="models", unit="model", disable=not progress)):
            rng = np.random.default_rng([SEED, k])
            model_dir = out_dir / spec.category / spec.model_id
            rec = build_one(spec, model_dir, Path(work_root) / spec.model_id, rng)
            records.append(rec)
    entries = []
    for spec, rec in zip(specs, records, strict=True):
        entries.append({"id": spec.model_id, "category": spec.category,
                        "seed_category": SEED_CATEGORY.get(spec.category, spec.category),
                        "urdf": rec["urdf"], "split": "unseen" if spec.model_id in UNSEEN else "seen",
                        "description": spec.description, "source": SYNTHETIC_SOURCE,
                        "joints": [{"name": j.name, "type": j.type} for j in spec.joints]})
    if scans is not None:
        scan_entries, scan_records = scan_models.build_scan_models(out_dir, scans, only, progress)
    else:
        scan_entries, scan_records = scan_models.carry_over_scan_models(old_dir, out_dir) if old_dir else ([], [])
    if scan_entries:
        scan_models.write_license(out_dir)
        write_json(out_dir / "scan_report.json", {"models": scan_records})
    write_json(out_dir / "index.json", {"format": MODELS_FORMAT, "generator": "assets/make_assets.py",
                                        "models": entries + scan_entries})
    write_json(out_dir / "build_report.json", {"models": records})
    return records


def build_variants(out_dir: Path, n: int, seed: int, build_one: BuildModel, progress: bool = True) -> list[dict]:
    """``n`` training-only variants per category (``shapes.variants``) built like the catalogue's
    models into the model library ``out_dir`` (``index.json``, every model ``split: seen``;
    ``build_report.json``). A variant FAOM cannot build (its check fails after refine) is left
    out with a warning and listed under ``failed`` in the report."""
    specs = [s for c in shapes.VARIANT_CATEGORIES for s in shapes.variants(c, n, seed)]
    records, entries, failed = [], [], []
    with tempfile.TemporaryDirectory(prefix="make_assets_work_") as work_root:
        for k, spec in enumerate(tqdm(specs, desc="variants", unit="model", disable=not progress)):
            rng = np.random.default_rng([SEED, seed, k])
            try:
                rec = build_one(spec, out_dir / spec.category / spec.model_id, Path(work_root) / spec.model_id, rng)
            except (RuntimeError, InputError) as e:
                log.warning("variant %s left out: %s", spec.model_id, str(e).splitlines()[0])
                failed.append({"id": spec.model_id, "error": str(e).splitlines()[0]})
                continue
            records.append(rec)
            entries.append({"id": spec.model_id, "category": spec.category,
                            "seed_category": SEED_CATEGORY.get(spec.category, spec.category),
                            "urdf": rec["urdf"], "split": "seen", "description": spec.description,
                            "source": f"synthetic training variant (assets/shapes.py variants, seed {seed}) "
                                      "through FAOM (assets/faom_build.py)",
                            "joints": [{"name": j.name, "type": j.type} for j in spec.joints]})
    write_json(out_dir / "index.json", {"format": MODELS_FORMAT, "generator": "assets/make_assets.py --variants",
                                        "models": entries})
    write_json(out_dir / "build_report.json", {"models": records, "failed": failed, "variants": n, "seed": seed})
    return records


# -------------------------------------------------------------------------------- backgrounds

def build_backgrounds(out_dir: Path, only: list[str] | None = None, progress: bool = True) -> list[str]:
    """Render every catalogue background into a samert background library at ``out_dir``:
    ``library.json`` + ``frames/<id>/`` (reart layout, depth in millimetres)."""
    from reart_data.render import Renderer
    from reart_data.rgbd import save_frame
    from samert.backgrounds import LIBRARY_FORMAT, BackgroundRecord

    specs = [s for s in scenes.catalogue() if not only or s.bg_id in only]
    if not specs:
        return []
    records = []
    with Renderer(specs[0].K) as renderer:
        for spec in tqdm(specs, desc="backgrounds", unit="frame", disable=not progress):
            frame = scenes.render_background(spec, renderer)
            rel = f"frames/{spec.bg_id}"
            save_frame(out_dir / rel, frame, depth_scale=0.001)
            K = frame.intrinsics
            records.append(BackgroundRecord(id=spec.bg_id, name=spec.bg_id, path=rel, width=K.width,
                                            height=K.height, K=np.round(K.K, 6).tolist(), depth_scale=0.001,
                                            layout="reart", source=frame.source))
    write_json(out_dir / "library.json", {"format": LIBRARY_FORMAT, "synthetic": True,
                                          "frames": [r.to_dict() for r in records]})
    return [r.id for r in records]


# ----------------------------------------------------------------------------------- checking

def tree_digest(root: Path) -> dict[str, str]:
    """Relative path -> SHA-256 of every file under ``root``."""
    return {str(p.relative_to(root)): sha256_file(p) for p in sorted(root.rglob("*")) if p.is_file()}


def total_size(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


# --------------------------------------------------------------------------------------- main

def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=HERE, help="assets folder (default: this script's folder)")
    ap.add_argument("--only", choices=("models", "distractors", "backgrounds"), help="rebuild one library only")
    ap.add_argument("--scans", type=Path, help="the real scans folder (default: $REART_REAL_DATA/scans, else "
                    "../shared/real/scans beside the repository)")
    ap.add_argument("--ids", nargs="*", help="build only these model / background ids (for development)")
    ap.add_argument("--preview", type=Path, help="also write contact sheets of the results to this folder")
    ap.add_argument("--check-determinism", action="store_true",
                    help="build twice into temporary folders and compare every file's bytes")
    ap.add_argument("--variants", type=int, metavar="N",
                    help="build only N training-only variants per category (shapes.variants; all split 'seen') "
                    "as one model library at --out (outside assets/)")
    ap.add_argument("--seed", type=int, default=1, help="the variants' seed (default 1)")
    ap.add_argument("--quiet", "-q", action="store_true")
    args = ap.parse_args(argv)
    if args.ids and args.out.resolve() == HERE:
        ap.error("--ids builds a partial library: give another --out (e.g. /tmp/assets)")
    if args.variants is not None and (args.variants < 1 or args.out.resolve() == HERE
                                      or HERE in args.out.resolve().parents):
        ap.error("--variants needs N >= 1 and an --out outside assets/ (e.g. out/reartnocs/models_more)")
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO, format="%(message)s")
    progress = not args.quiet
    from faom_build import build_with_faom  # noqa: PLC0415

    if args.variants is not None:
        if args.check_determinism:
            with tempfile.TemporaryDirectory(prefix="make_assets_det_") as d:
                digests = []
                for name in ("a", "b"):
                    with atomic_folder(Path(d) / name) as tmp:
                        build_variants(tmp, args.variants, args.seed, build_with_faom, progress)
                    digests.append(tree_digest(Path(d) / name))
                da, db = digests
                differ = sorted(k for k in set(da) | set(db) if da.get(k) != db.get(k))
                print(f"determinism: {len(da)} files, {len(differ)} differ" + "".join(f"\n  {k}" for k in differ))
                return 1 if differ else 0
        with atomic_folder(args.out) as tmp:
            records = build_variants(tmp, args.variants, args.seed, build_with_faom, progress)
        print(f"{args.out}: {len(records)} variants, {total_size(args.out) / 2**20:.2f} MiB")
        return 0

    try:
        scans = scan_models.find_scans(args.scans)
    except InputError as e:
        ap.error(str(e))
    if scans is None:
        print("no real scans (--scans, $REART_REAL_DATA/scans, ../shared/real/scans): skipping the real-scan models "
              "(the committed ones are kept) and the distractors (assets/distractors kept as it is)")

    def build(root: Path) -> None:
        if args.only in (None, "models"):
            with atomic_folder(root / "models") as tmp:
                build_models(tmp, build_with_faom, args.ids, progress, scans, HERE / "models")
        wanted = not args.ids or any(d["id"] in args.ids for d in scan_models.distractor_specs())
        if args.only in (None, "distractors") and scans is not None and wanted:
            with atomic_folder(root / "distractors") as tmp:
                scan_models.build_distractors(tmp, scans, args.ids, progress)
        if args.only in (None, "backgrounds"):
            with atomic_folder(root / "backgrounds") as tmp:
                build_backgrounds(tmp, args.ids, progress)

    if args.check_determinism:
        with tempfile.TemporaryDirectory(prefix="make_assets_det_") as d:
            a, b = Path(d) / "a", Path(d) / "b"
            a.mkdir()
            b.mkdir()
            build(a)
            build(b)
            da, db = tree_digest(a), tree_digest(b)
            differ = sorted(k for k in set(da) | set(db) if da.get(k) != db.get(k))
            print(f"determinism: {len(da)} files, {len(differ)} differ" + "".join(f"\n  {k}" for k in differ))
            return 1 if differ else 0
    args.out.mkdir(parents=True, exist_ok=True)
    build(args.out)
    for name in ("models", "distractors", "backgrounds"):
        if (args.out / name).is_dir():
            print(f"{args.out / name}: {total_size(args.out / name) / 2**20:.2f} MiB")
    if args.preview:
        from preview import write_previews  # noqa: PLC0415

        for path in write_previews(args.out, args.preview):
            print(f"preview: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
