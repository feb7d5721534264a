"""The bundled assets made from REAL scans (``../shared/real/scans``, MIT / YCB CC BY 4.0).

Two kinds, each from one annotation file in ``assets/scans/`` (small, committed):

- **Articulated models** (``assets/scans/<scan>.yaml``, ``kind: articulated``): the scan through
  FAOM the way an annotator does it (``docs/faom.md``): ``faom init`` on the scan (its texture
  first downscaled, below), the frame edits, the segmentation steps, a first joint guess (scan
  frame), ``faom check`` (before), ``faom refine``, ``faom check`` (after), then
  ``faom.urdf_io.export_package`` into ``models/<category>/<id>/``. The check tables, the joint
  before / after and the export figures go into the build record (``models/scan_report.json``).
- **Rigid distractors** (``assets/scans/distractors.yaml``): one-link URDF packages in
  ``distractors/<id>/``: ``model.urdf`` (link ``base_link``, no joints), the visual OBJ + MTL +
  downscaled JPEG texture (``meshes/``), convex collision pieces from ``reart_data.collision``
  (the one decomposition; ``collision/base_link_<k>.obj``), mass from the pieces' volume and a
  per-object effective density (``faom.urdf_io.inertial``), metres, frame: the scan's axes
  (z up as scanned, the object resting on its base), origin at the centre of its tight box.
  ``distractors/index.json``::

      {"format": "reart.assets.distractors/1", "distractors": [
        {"id", "urdf" (relative to distractors/), "description", "source", "license", "diagonal_m",
         "mass_kg", "texture_px"}, ...]}

Textures. A scan's texture (2-4k px) is downscaled to what a 640x480 render needs: the source's
texel density on the surface (``texel_density``: sqrt(texels covered by the UV map / surface
area), texels per metre) against the image's pixels per metre at the closest typical distance
(``FX`` / ``Z_NEAR``) times the largest scale the object is drawn at, with ``TEXELS_PER_PIXEL``
texels per image pixel (``texture_plan``). Resampled with PIL's Lanczos filter, written as JPEG
at a fixed quality (``JPEG_QUALITY``, no metadata): the same bytes on every run.

Deterministic: no clock, no absolute path in any written file (trimesh's OBJ ``o`` line, which
names the file a mesh was read from, is rewritten to the link's name).
"""

from __future__ import annotations

import io
import json
import logging
import math
import os
import shutil
from pathlib import Path

import numpy as np
import trimesh
import yaml
from PIL import Image

from reart_data.errors import InputError

log = logging.getLogger("make_assets")

HERE = Path(__file__).resolve().parent
ANNOTATIONS = HERE / "scans"
DISTRACTORS_FORMAT = "reart.assets.distractors/1"
SCAN_SOURCE = ("real scan from github.com/ChenEating716/pybullet-URDF-models "
               "(urdf_models/models/{scan}, snapshot 64281636), as copied to ../shared/real/scans/{scan}")
SCAN_LICENSE = ("MIT (Copyright (c) 2021 Chen Yiting; part of the scans come from the YCB object set, "
                "CC BY 4.0); see SCANS_LICENSE.md beside the index")

# Texture sizing (measured, docs/assets.md): the largest focal length of the bundled and the real
# (ucn_tabletop) backgrounds, the closest typical object depth on their desks, and the texels
# wanted per image pixel there.
FX = 615.2            # px (synthetic_desk_01/04; ucn_tabletop 612.9)
Z_NEAR = 0.40         # m (ucn_tabletop: 1st percentile of the lower half's depth 0.39-0.69 m; bundled desks 0.49-0.67)
TEXELS_PER_PIXEL = 2.0
TEXTURE_STEP = 128    # the longest side is rounded up to a multiple of this (>= 256, <= the source's)
JPEG_QUALITY = 90
OBJ_DIGITS = 6        # distractor visual meshes: micrometres


# ------------------------------------------------------------------------------------ finding

def find_scans(given: Path | None = None) -> Path | None:
    """The real scans folder: ``given``, else ``$REART_REAL_DATA/scans``, else the repository's
    ``../shared/real/scans``; None where there is none."""
    if given is not None:
        if not (given / "SOURCE.md").is_file():
            raise InputError("not the real scans folder (no SOURCE.md)", given)
        return given
    env = os.environ.get("REART_REAL_DATA")
    for cand in ([Path(env) / "scans"] if env else []) + [HERE.parent.parent / "shared" / "real" / "scans"]:
        if (cand / "SOURCE.md").is_file():
            return cand
    return None


def load_annotation(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise InputError(f"bad YAML: {e}", path) from None
    if not isinstance(data, dict):
        raise InputError("an annotation file holds a mapping", path)
    return data


def articulated_specs() -> list[dict]:
    """The articulated real-scan annotations (``assets/scans/*.yaml`` with ``kind: articulated``)."""
    out = []
    for p in sorted(ANNOTATIONS.glob("*.yaml")):
        d = load_annotation(p)
        if d.get("kind") == "articulated":
            d["_file"] = f"assets/scans/{p.name}"
            out.append(d)
    return out


def distractor_specs() -> list[dict]:
    return load_annotation(ANNOTATIONS / "distractors.yaml")["distractors"]


# ------------------------------------------------------------------------------------ textures

def load_scan_mesh(scans: Path, scan: str) -> trimesh.Trimesh:
    """A scan's textured mesh (metres) through FAOM's reader, its file metadata dropped."""
    from faom.meshio import load_scan

    folder = scans / scan
    if not (folder / "textured.obj").is_file():
        raise InputError("no textured.obj", folder)
    mesh, _ = load_scan(folder / "textured.obj", allow_nonmanifold=True)
    mesh.metadata.clear()
    return mesh


def texel_density(mesh: trimesh.Trimesh) -> float:
    """Texels per metre on the surface: sqrt(texels the UV map covers / surface area, m^2)."""
    W, H = mesh.visual.material.image.size
    t = np.asarray(mesh.visual.uv)[mesh.faces]
    uv_area = 0.5 * np.abs((t[:, 1, 0] - t[:, 0, 0]) * (t[:, 2, 1] - t[:, 0, 1])
                           - (t[:, 2, 0] - t[:, 0, 0]) * (t[:, 1, 1] - t[:, 0, 1])).sum()
    return float(math.sqrt(uv_area * W * H / mesh.area))


def texture_plan(mesh: trimesh.Trimesh, scale_max: float) -> dict:
    """The texture size a 640x480 render needs (module doc) and the figures behind it."""
    W, H = mesh.visual.material.image.size
    have = texel_density(mesh)
    need = TEXELS_PER_PIXEL * FX / Z_NEAR * scale_max
    longest = max(W, H)
    side = min(longest, max(256, TEXTURE_STEP * math.ceil(longest * need / have / TEXTURE_STEP)))
    f = side / longest
    size = (max(1, round(W * f)), max(1, round(H * f)))
    return {"source_px": [W, H], "source_texels_per_m": round(have, 1), "scale_max": round(scale_max, 4),
            "image_px_per_m_near": round(FX / Z_NEAR * scale_max, 1), "needed_texels_per_m": round(need, 1),
            "px": list(size), "texels_per_m": round(have * f, 1),
            "texels_per_image_px_near": round(have * f / (FX / Z_NEAR * scale_max), 3)}


def downscale(mesh: trimesh.Trimesh, size: tuple[int, int]) -> trimesh.Trimesh:
    """The mesh with its texture resampled to ``size`` (Lanczos), UVs unchanged."""
    out = mesh.copy()
    img = mesh.visual.material.image.convert("RGB")
    out.visual.material.image = img.resize(tuple(size), Image.LANCZOS)
    out.metadata.clear()
    return out


def jpeg_bytes(img: Image.Image) -> bytes:
    buf = io.BytesIO()
    img.convert("RGB").save(buf, format="JPEG", quality=JPEG_QUALITY, optimize=False, progressive=False)
    return buf.getvalue()


def finish_visuals(pkg: Path) -> list[str]:
    """Make the package's visual meshes final: every texture the MTL files name becomes a JPEG
    (``<link>.jpg``, fixed quality) and each OBJ's ``o`` line names its link, not the file the
    mesh was read from. Returns the texture files written (relative to ``pkg``)."""
    written = []
    for mtl in sorted(pkg.rglob("*.mtl")):
        lines = mtl.read_text().splitlines()
        for i, line in enumerate(lines):
            if line.startswith("map_Kd "):
                src = mtl.parent / line.split(None, 1)[1].strip()
                dst = mtl.with_suffix(".jpg")
                if src != dst:
                    with Image.open(src) as img:
                        data = jpeg_bytes(img)
                    src.unlink()
                    dst.write_bytes(data)
                lines[i] = f"map_Kd {dst.name}"
                written.append(str(dst.relative_to(pkg)))
        mtl.write_text("\n".join(lines) + "\n")
        obj = mtl.with_suffix(".obj")
        if obj.is_file():
            text = obj.read_text().splitlines()
            obj.write_text("\n".join(f"o {obj.stem}" if t.startswith("o ") else t for t in text) + "\n")
    return written


# --------------------------------------------------------------------------------- distractors

def build_distractor(spec: dict, scans: Path, out: Path) -> dict:
    """One rigid distractor package into ``out`` (module doc); returns its index entry."""
    from faom.urdf_io import inertial
    from reart_data.collision import DecompositionParams, convex_pieces, merged_mesh
    from reart_data.transforms import make_T
    from reart_data.urdf_write import UrdfInertial, UrdfLink, urdf_text, write_obj

    mesh = load_scan_mesh(scans, spec["scan"])
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    plan = texture_plan(mesh, 1.0)   # real objects at their real size
    visual = downscale(mesh, plan["px"])
    write_obj(visual, out / "meshes" / "base_link.obj", appearance=True, digits=OBJ_DIGITS)
    finish_visuals(out)
    pieces = list(convex_pieces(merged_mesh([mesh]), DecompositionParams.export("fast", 0.1, 8),
                                name=spec["id"]).pieces)
    for k, piece in enumerate(pieces):
        write_obj(piece, out / "collision" / f"base_link_{k}.obj")
    mass, com, inertia = inertial(mesh, pieces, float(spec["density"]))
    link = UrdfLink("base_link", UrdfInertial(mass, make_T(t=com), inertia), visuals=["meshes/base_link.obj"],
                    collisions=[f"collision/base_link_{k}.obj" for k in range(len(pieces))])
    comment = (f"rigid distractor {spec['id']} from the real scan {spec['scan']}; metres; "
               f"density {spec['density']} kg/m^3 over its convex pieces")
    (out / "model.urdf").write_text(urdf_text(spec["id"], [link], [], comment))
    return {"id": spec["id"], "urdf": f"{spec['id']}/model.urdf", "description": spec["description"],
            "source": SCAN_SOURCE.format(scan=spec["scan"]), "license": SCAN_LICENSE,
            "diagonal_m": round(float(np.linalg.norm(mesh.extents)), 6), "mass_kg": round(float(mass), 6),
            "density_kg_m3": float(spec["density"]), "collision_pieces": len(pieces),
            "texture": plan}


def build_distractors(out_dir: Path, scans: Path, only: list[str] | None = None, progress: bool = True) -> list[dict]:
    """Every distractor of ``assets/scans/distractors.yaml`` into ``out_dir/<id>/`` + ``index.json``."""
    from tqdm import tqdm

    specs = [s for s in distractor_specs() if not only or s["id"] in only]
    entries = []
    for spec in tqdm(specs, desc="distractors", unit="object", disable=not progress):
        entries.append(build_distractor(spec, scans, out_dir / spec["id"]))
    index = {"format": DISTRACTORS_FORMAT, "generator": "assets/make_assets.py",
             "license": "SCANS_LICENSE.md",
             "distractors": [{k: e[k] for k in ("id", "urdf", "description", "source", "license", "diagonal_m",
                                                "mass_kg")} | {"texture_px": e["texture"]["px"]} for e in entries]}
    _write_json(out_dir / "index.json", index)
    _write_json(out_dir / "build_report.json", {"distractors": entries})
    write_license(out_dir)
    return entries


def _write_json(path: Path, data: object) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1, sort_keys=True, allow_nan=False) + "\n")


# ------------------------------------------------------------------------- articulated models

def _round(v, n: int = 6) -> list[float]:
    return [round(float(x), n) for x in v]


def _check_rows(rep) -> dict:
    """faom check's table as a record: per joint pen / gap (metres and % of the diagonal), limits,
    where it collides, passes, failures."""
    d = rep.diag
    rows = {}
    for j in rep.joints:
        collides = [None if v is None else round(v, 4) for v in (j.collide_lower, j.collide_upper)]
        rows[j.joint] = {"range": [j.lower, j.upper], "pen_m": round(j.pen, 6),
                         "pen_pct_diag": round(j.pen / d * 100, 3),
                         "gap_m": round(j.gap, 6), "gap_pct_diag": round(j.gap / d * 100, 3), "collides_at": collides,
                         "passes": j.ok, "failures": list(j.failures)}
    return {"diag_m": round(d, 6), "tolerances_pct_diag": {"pen": rep.pen_tol * 100, "gap": rep.gap_tol * 100},
            "passes": rep.ok, "joints": rows}


def _joint_record(j) -> dict:
    return {"origin": _round(j.origin), "axis": _round(j.axis), "limits": [round(float(j.lower), 6),
                                                                          round(float(j.upper), 6)]}


def placed_scale_max(category: str, diagonal: float) -> float:
    """The largest scale samert draws a model of ``category`` at (its placed diagonal range over
    the model's diagonal), at least 1 (the real size)."""
    from reart_data.categories import SIZES

    placed = SIZES[category].placed
    return max(1.0, placed[1] / diagonal) if placed else 1.0


def build_scan_model(spec: dict, scans: Path, model_dir: Path, work_dir: Path) -> dict:
    """One articulated model from a real scan through FAOM (module doc); returns its record."""
    from faom.check import check_project
    from faom.project import JointSpec, Project, create_scan_project
    from faom.refine import refine_project
    from faom.segment import view_camera
    from faom.templates import get_template
    from faom.urdf_io import export_package
    from reart_data.transforms import apply, invert

    work_dir.mkdir(parents=True, exist_ok=True)
    mesh = load_scan_mesh(scans, spec["scan"])
    plan = texture_plan(mesh, placed_scale_max(spec["category"], float(np.linalg.norm(mesh.extents))))
    scan_obj = work_dir / "scan_in" / "textured.obj"
    from reart_data.urdf_write import write_obj

    write_obj(downscale(mesh, plan["px"]), scan_obj, appearance=True)
    rec: dict = {"id": spec["id"], "scan": spec["scan"], "category": spec["category"], "annotation": spec["_file"],
                 "urdf": f"{spec['category']}/{spec['id']}/model.urdf", "built_with": "faom", "texture": plan}
    # 1. faom init + frame edits
    proj, info = create_scan_project(scan_obj, work_dir / "project", get_template(spec["category"]),
                                     name=spec["id"], allow_nonmanifold=True)
    fr = spec.get("frame") or {}
    if fr:
        proj.edit_frame(flip_x=bool(fr.get("flip_x")), rotate_z_deg=fr.get("rotate_z_deg"))
        proj.save()
        proj = Project.load(proj.dir)
    T_scan_canon = proj.T_scan_canon
    T_canon_scan = invert(T_scan_canon)
    rec["frame"] = {"T_scan_canon": [_round(r, 9) for r in T_scan_canon.tolist()], "edits": fr}
    # 2. segmentation (polygons: pixels of a named view of the canonical frame; the rest: scan frame)
    proj.data["parts"] = spec["parts"]
    steps = []
    for st in spec["segmentation"]["steps"]:
        st = dict(st)
        in_scan = st.pop("frame", "scan") == "scan"   # (or "canonical": as FAOM stores it)
        if st["op"] == "polygon":
            cam = view_camera(st["view"], proj.scan_bounds(), int(st.pop("view_size")))
            st["camera"] = cam.to_dict()
        elif not in_scan:
            pass
        elif st["op"] == "plane":
            st["origin"] = _round(apply(T_canon_scan, st["origin"]), 9)
            st["normal"] = _round(T_canon_scan[:3, :3] @ np.asarray(st["normal"], float), 9)
        elif st["op"] == "components":
            st["seeds"] = [_round(p, 9) for p in apply(T_canon_scan, np.asarray(st["seeds"], float))]
        else:
            raise InputError(f"segmentation step {st['op']!r}: give it in the canonical frame (frame: canonical)",
                             spec["_file"])
        steps.append(st)
    proj.data["segmentation"] = {"default": spec["segmentation"]["default"], "steps": steps}
    proj.save()
    proj = Project.load(proj.dir)
    seg = proj.segmentation()
    areas = seg.areas()
    rec["segmentation"] = {"steps": [s["op"] for s in steps], "faces_in": int(info.faces),
                           "faces_out": int(len(seg.mesh.faces)),
                           "faces": dict(zip(seg.parts, np.bincount(seg.mesh.labels, minlength=len(seg.parts)).tolist(),
                                             strict=True)),
                           "area_share": {n: round(a / sum(areas.values()), 4) for n, a in areas.items()},
                           "area_difference": float(abs(sum(areas.values()) - proj.scan_mesh().area)
                                                    / proj.scan_mesh().area)}
    # 3. the annotator's first guess (scan frame -> canonical)
    for g in spec["joints"]:
        proj.set_joint(JointSpec(g["name"], g["type"], g["parent"], g["child"],
                                 apply(T_canon_scan, g["origin"]), T_canon_scan[:3, :3] @ np.asarray(g["axis"], float),
                                 float(g["limits"][0]), float(g["limits"][1])))
    proj.save()
    proj = Project.load(proj.dir)
    rec["guess"] = {j.name: _joint_record(j) for j in proj.joints}
    # 4. check, refine, check
    rec["check_before"] = _check_rows(check_project(proj))
    res = refine_project(proj, save=True)
    rec["refine"] = {r.joint: {"moved_m": round(r.moved, 6), "turned_deg": round(r.turned_deg, 3),
                               "pen_before_m": round(r.pen_before, 6), "pen_after_m": round(r.pen_after, 6),
                               "gap_before_m": round(r.gap_before, 6), "gap_after_m": round(r.gap_after, 6),
                               "notes": list(r.after.notes)} for r in res}
    proj = Project.load(proj.dir)
    rec["refined"] = {j.name: _joint_record(j) for j in proj.joints}
    rec["check_after"] = _check_rows(check_project(proj))
    if not rec["check_after"]["passes"]:
        raise RuntimeError(f"{spec['id']}: FAOM's check fails after refine: {rec['check_after']}")
    # 5. export (FAOM reloads it with reart_data, yourdfpy and pybullet)
    rep = export_package(proj, model_dir, force=True)
    finish_visuals(model_dir)
    rec["export"] = {"links": rep.links, "collision_pieces": rep.collision_pieces,
                     "masses_kg": {k: round(v, 6) for k, v in rep.masses.items()},
                     "roundtrip_error": float(rep.roundtrip_error)}
    return rec


def index_entry(spec: dict) -> dict:
    """A real-scan model's entry in ``models/index.json``."""
    return {"id": spec["id"], "category": spec["category"],
            "seed_category": spec.get("seed_category", spec["category"]),
            "urdf": f"{spec['category']}/{spec['id']}/model.urdf", "split": spec["split"],
            "description": spec["description"], "source": SCAN_SOURCE.format(scan=spec["scan"]),
            "license": SCAN_LICENSE, "joints": [{"name": j["name"], "type": j["type"]} for j in spec["joints"]]}


def build_scan_models(out_dir: Path, scans: Path, only: list[str] | None = None,
                      progress: bool = True) -> tuple[list[dict], list[dict]]:
    """Every articulated real-scan model into ``out_dir/<category>/<id>/``: (index entries, records)."""
    import tempfile

    from tqdm import tqdm

    specs = [s for s in articulated_specs() if not only or s["id"] in only]
    entries, records = [], []
    with tempfile.TemporaryDirectory(prefix="make_assets_scans_") as work:
        for spec in tqdm(specs, desc="scan models", unit="model", disable=not progress):
            model_dir = out_dir / spec["category"] / spec["id"]
            records.append(build_scan_model(spec, scans, model_dir, Path(work) / spec["id"]))
            entries.append(index_entry(spec))
    return entries, records


def carry_over_scan_models(old_dir: Path, out_dir: Path) -> tuple[list[dict], list[dict]]:
    """Without the scans: the committed real-scan models of ``old_dir`` (index entries with a
    ``real scan`` source, their packages and records) copied into the new library ``out_dir``."""
    index = old_dir / "index.json"
    if not index.is_file():
        return [], []
    entries = [e for e in json.loads(index.read_text())["models"] if str(e.get("source", "")).startswith("real scan")]
    report = old_dir / "scan_report.json"
    records = json.loads(report.read_text())["models"] if report.is_file() else []
    for e in entries:
        src = (old_dir / e["urdf"]).parent
        shutil.copytree(src, out_dir / Path(e["urdf"]).parent)
    return entries, [r for r in records if r["id"] in {e["id"] for e in entries}]


def write_license(out_dir: Path) -> None:
    """``SCANS_LICENSE.md`` (``assets/scans/SCANS_LICENSE.md``: where every real-scan asset came
    from, the upstream MIT license verbatim, the YCB CC BY 4.0 attribution) into a library."""
    shutil.copyfile(ANNOTATIONS / "SCANS_LICENSE.md", out_dir / "SCANS_LICENSE.md")
