"""The bundled assets (``assets/``, rebuilt by ``assets/make_assets.py``): models and backgrounds.

Models: every model of ``assets/models/index.json`` loads with ``ArticulatedModel.from_urdf``, has
its category's kinematic structure (the ReArt-48 templates of ``seed_faom/urdf_metas.json``,
restated below and cross-checked against the file when the real data is there), metric
hand-scale size, sane limits, and sweeps its joints without its parts interpenetrating.
Backgrounds: every frame of the ``assets/backgrounds`` library loads, is 640x480 with plausible
intrinsics and metric depth, and ``samert.desk.find_desk`` finds the desk that was rendered
(normal within 2 degrees, height within 1 cm).
"""

from __future__ import annotations

import importlib.util
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from faom import sweep
from reart_data.categories import SIZES
from reart_data.model import ArticulatedModel
from reart_data.transforms import apply

ROOT = Path(__file__).resolve().parents[1]
ASSETS = ROOT / "assets"
MODELS = ASSETS / "models"
BACKGROUNDS = ASSETS / "backgrounds"

# Category templates (seed_faom/urdf_metas.json): joint types, and the allowed joint counts.
TEMPLATES = {
    "box": {"type": "revolute", "counts": {1}, "base": True},
    "stapler": {"type": "revolute", "counts": {1}, "base": True},
    "cutter": {"type": "prismatic", "counts": {1}, "base": True},
    "drawer": {"type": "prismatic", "counts": {1, 3}, "base": True},
    "scissors": {"type": "revolute", "counts": {1}, "base": False},  # two blades, neither a base
}
SEED_CATEGORY = {"scissors": "scissor"}


def _index() -> list[dict]:
    return json.loads((MODELS / "index.json").read_text())["models"]


@pytest.fixture(scope="module")
def models() -> dict[str, tuple[dict, ArticulatedModel]]:
    """The procedural models (the real-scan ones, ``source: real scan ...``, are tested by
    tests/test_assets_scans.py: textured, real sizes, joints from FAOM's refine)."""
    return {e["id"]: (e, ArticulatedModel.from_urdf(MODELS / e["urdf"])) for e in _index()
            if e["source"].startswith("synthetic")}


def test_index_covers_every_category():
    entries = _index()
    assert len(entries) >= 12
    per_cat = Counter(e["category"] for e in entries)
    assert set(per_cat) == set(TEMPLATES)
    assert min(per_cat.values()) >= 2
    for cat in TEMPLATES:
        splits = {e["split"] for e in entries if e["category"] == cat}
        assert "seen" in splits and splits <= {"seen", "unseen"}
    assert len({e["id"] for e in entries}) == len(entries)


def test_samert_reads_the_library():
    from samert.library import load_library

    lib = load_library(MODELS)
    assert len(lib) == len(_index())
    assert all(e.urdf.is_file() for e in lib)


def test_kinematic_structure_matches_the_category(models):
    for model_id, (entry, model) in models.items():
        t = TEMPLATES[entry["category"]]
        joints = [model.joints[n] for n in model.movable_joints]
        assert len(joints) in t["counts"], model_id
        assert all(j.type == t["type"] for j in joints), model_id
        assert len(model.joints) == len(joints), f"{model_id}: fixed joints"
        assert len(model.parts) == len(joints) + 1, model_id
        assert all(j.parent == model.root for j in joints), f"{model_id}: every joint hangs off the root"
        assert ("base_link" in model.links) == t["base"], model_id


def test_templates_agree_with_the_seed(real_data):
    metas = json.loads((real_data / "seed_faom" / "urdf_metas.json").read_text())["urdf_metas"]
    for cat, t in TEMPLATES.items():
        seed = [m for m in metas if m["category_name"] == SEED_CATEGORY.get(cat, cat)]
        assert seed, cat
        assert {len(m["joint_types"]) for m in seed} == t["counts"], cat
        assert {jt for m in seed for jt in m["joint_types"]} == {t["type"]}, cat
        assert all(("base_link" in m["link_names"]) == t["base"] for m in seed), cat
        assert all(set(m["joint_parents"]) == {1} for m in seed), cat


def test_metric_size_and_limits(models):
    for model_id, (entry, model) in models.items():
        lo, hi = SIZES[entry["category"]].bundled
        ext = model.object_norm.extents
        assert lo <= model.object_norm.diagonal <= hi, f"{model_id}: diagonal {model.object_norm.diagonal:.3f} m"
        for name in model.movable_joints:
            j = model.joints[name]
            assert j.lower is not None and j.upper is not None
            assert j.lower <= j.rest <= j.upper and j.lower == 0.0, model_id
            if j.type == "revolute":
                assert np.radians(30) < j.upper <= np.pi, f"{model_id}: {name} upper {j.upper}"
            else:
                assert 0.02 < j.upper < 0.8 * ext.max(), f"{model_id}: {name} travel {j.upper}"
        # FAOM's canonical frame: origin at the centre of the object's box at rest
        assert np.abs(model.object_norm.center).max() < 1e-6, model_id


def test_every_part_has_colour_and_faces(models):
    for model_id, (_, model) in models.items():
        for n in model.parts:
            for m in model.links[n].meshes:
                assert len(m.faces) >= 12, (model_id, n)
                c = np.asarray(m.visual.vertex_colors)
                assert c.shape == (len(m.vertices), 4) and np.ptp(c[:, :3]) > 0, (model_id, n)


def test_parts_do_not_interpenetrate_along_the_sweep(models):
    """Every joint swept from lower to upper (all together): no two parts cross (python-fcl)."""
    import fcl

    def bvh(vertices, faces):
        b = fcl.BVHModel()
        b.beginModel(len(vertices), len(faces))
        b.addSubModel(np.asarray(vertices, float), np.asarray(faces, np.int32))
        b.endModel()
        return b

    for model_id, (_, model) in models.items():
        geo = {n: (np.concatenate([m.vertices for m in model.links[n].meshes]),
                   np.concatenate([m.faces + sum(len(x.vertices) for x in model.links[n].meshes[:i])
                                   for i, m in enumerate(model.links[n].meshes)])) for n in model.parts}
        objs = {n: bvh(*geo[n]) for n in model.parts}
        for f in np.linspace(0.0, 1.0, 7):
            q = {n: model.joints[n].lower + f * (model.joints[n].upper - model.joints[n].lower)
                 for n in model.movable_joints}
            poses = model.link_poses(q)
            co = {n: fcl.CollisionObject(objs[n], fcl.Transform(poses[n][:3, :3], poses[n][:3, 3]))
                  for n in model.parts}
            names = list(model.parts)
            for i, a in enumerate(names):
                for b in names[i + 1:]:
                    hit = fcl.collide(co[a], co[b], fcl.CollisionRequest())
                    assert hit == 0, f"{model_id}: {a} and {b} cross at {f:.2f} of the range"


@pytest.fixture(scope="module")
def designs() -> dict:
    """model id -> its procedural design (``assets/shapes.py``): the parts and joints the build
    was given as truth, in the MODEL frame (the scan's frame)."""
    spec = importlib.util.spec_from_file_location("assets_shapes", ASSETS / "shapes.py")
    shapes = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = shapes  # (its dataclasses look their module up)
    spec.loader.exec_module(shapes)
    return {s.model_id: s for s in shapes.catalogue()}


def test_exported_models_are_the_designed_ones(models, designs):
    """Re-derived from the files (not from build_report.json): every exported part is its designed
    part (the segmentation put every face where it belongs, none lost), and every joint lies on the
    designed one. The export's frame is FAOM's canonical one: origin at the centre of the object's
    box at rest, axes as scanned. Measured worst: area 2.3e-7 relative and a vertex 7.5e-7 m off
    its part's surface (the OBJ's rounding), axis 0.0 deg, hinge line 0.02 mm; the build claims
    < 0.5 deg and < 1 mm."""
    assert set(designs) == set(models)
    for model_id, (_, model) in models.items():
        design = designs[model_id]
        allv = np.concatenate([m.vertices for m in design.parts.values()])
        centre = (allv.min(0) + allv.max(0)) / 2
        # links by their joints' names: the export may name links differently
        link_of = {}
        for j in design.joints:
            got = model.joints[j.name]
            assert got.type == j.type, (model_id, j.name)
            for ours, theirs in ((got.parent, j.parent), (got.child, j.child)):
                assert link_of.setdefault(theirs, ours) == ours, (model_id, j.name)
        assert sorted(link_of) == sorted(design.parts) and sorted(link_of.values()) == sorted(model.parts)
        for name, part in design.parts.items():
            link = link_of[name]
            truth = part.copy()
            truth.apply_translation(-centre)
            v = apply(model.rest_poses[link], model.links[link].vertices)
            d, _ = cKDTree(truth.vertices).query(v)
            off = d > 1e-7  # vertices made by an exact cut lie on the part's faces, not on its vertices
            if off.any():
                d[off] = trimesh.proximity.closest_point(truth, v[off])[1]
            area = sum(m.area for m in model.links[link].meshes)
            assert d.max() < 5e-6, f"{model_id}: {link} has a vertex {d.max():.2e} m off {name}"  # parts: 1 mm apart
            assert abs(area - truth.area) < 1e-6 * truth.area, f"{model_id}: {link} area {area} vs {truth.area}"
        for j in design.joints:
            o, a = model.joint_axis_line(j.name)
            o_true, a_true = j.origin - centre, j.axis / np.linalg.norm(j.axis)
            angle = np.degrees(np.arccos(np.clip(a @ a_true, -1.0, 1.0)))
            assert angle < 0.5, f"{model_id}: {j.name} axis {angle:.3f} deg off"
            if j.type == "revolute":  # the line, over the child's extent along it
                child = apply(model.rest_poses[link_of[j.child]], model.links[link_of[j.child]].vertices)
                t = (child - o_true) @ a_true
                ends = o_true + np.outer([t.min(), t.max()], a_true)
                rel = ends - o
                dist = np.linalg.norm(rel - np.outer(rel @ a, a), axis=1).max()
                assert dist < 0.001, f"{model_id}: {j.name} line {dist * 1000:.2f} mm off"
            got = model.joints[j.name]
            assert got.lower == pytest.approx(j.lower, abs=1e-6) and 0.3 * j.upper < got.upper <= j.upper + 1e-6


def _guess(origin: np.ndarray, axis: np.ndarray, revolute: bool) -> tuple[np.ndarray, np.ndarray]:
    """An annotator's first guess of a joint line: the axis tilted 4 deg towards the direction
    perpendicular to it and to z (to x for an axis along z), a hinge line moved 4 mm
    perpendicular to both (the build's guesses were 3-6 deg, 3-6 mm, in random directions)."""
    ref = [1.0, 0.0, 0.0] if abs(axis[2]) > 0.9 else [0.0, 0.0, 1.0]
    perp = np.cross(axis, ref)
    perp /= np.linalg.norm(perp)
    tilted = axis * np.cos(np.radians(4.0)) + perp * np.sin(np.radians(4.0))
    return (origin + 0.004 * np.cross(axis, perp) if revolute else origin), tilted


def test_faom_check_passes_the_exported_joints_and_rejects_a_guess(models):
    """FAOM's own check (faom.sweep) on the models as exported: every joint swept over its range
    penetrates less than FAOM's tolerance and the child stays attached; the same joint as an
    annotator's first guess (``_guess``) fails it, so passing means something. Measured: the
    guesses penetrate 0.007-0.022 of the diagonal (box_02 least), the tolerance is 0.005."""
    def passes(r) -> bool:
        return r.max_pen <= sweep.PEN_TOL * r.diag and max(r.max_gap, r.max_gap_ends) <= sweep.GAP_TOL * r.diag

    for model_id, (_, model) in models.items():
        for name in model.movable_joints:
            sw = sweep.Sweeper(model, name, n_points=2000)
            r = sw.run(n_steps=8)
            assert r.max_pen <= sweep.PEN_TOL * r.diag, f"{model_id}: {name} penetrates {r.max_pen:.4f} m"
            assert max(r.max_gap, r.max_gap_ends) <= sweep.GAP_TOL * r.diag, f"{model_id}: {name} comes away"
            o, a = _guess(*model.joint_axis_line(name), model.joints[name].type == "revolute")
            assert not passes(sw.run(origin=o, axis=a, n_steps=8)), f"{model_id}: {name}: the guess passes"


def test_model_metadata(models):
    for model_id, (entry, _) in models.items():
        folder = (MODELS / entry["urdf"]).parent
        metas = [p for p in (folder / "meta.json", folder / "metadata.json") if p.is_file()]
        assert metas, model_id
        meta = json.loads(metas[0].read_text())
        assert meta.get("category", meta.get("category_name")) == entry["category"], model_id


# ------------------------------------------------------------------------------- backgrounds

@pytest.fixture(scope="module")
def library():
    from samert.backgrounds import BackgroundLibrary

    return BackgroundLibrary.open(BACKGROUNDS)


def test_backgrounds_load_and_are_synthetic(library):
    from reart_data.rgbd import load_frame

    assert 3 <= len(library.records) <= 8
    for rec in library.records:
        assert rec.id.startswith("synthetic_")
        frame = load_frame(BACKGROUNDS / rec.path, "reart")
        assert frame.source["synthetic"] is True
        K = frame.intrinsics
        assert (K.width, K.height) == (640, 480)
        assert 450 < K.fx < 700 and abs(K.fx - K.fy) < 5 and abs(K.cx - 319.5) < 15 and abs(K.cy - 239.5) < 15
        z = frame.depth
        valid = np.isfinite(z)
        assert 0.8 < valid.mean() < 0.995, rec.id  # holes like a real sensor, but mostly valid
        assert 0.4 < np.median(z[valid]) < 2.5 and np.percentile(z[valid], 1) > 0.25
        assert np.percentile(z[valid], 99) < 5.0
        assert frame.color.std() > 10


def test_find_desk_finds_the_rendered_desk(library):
    from samert.desk import find_desk

    for rec in library.records:
        frame = library.load(rec)
        truth = frame.source["truth"]["desk_plane"]
        n, d = np.asarray(truth["normal"]), float(truth["offset"])
        desk = find_desk(frame)
        angle = np.degrees(np.arccos(np.clip(desk.normal @ n, -1.0, 1.0)))
        assert angle < 2.0, f"{rec.id}: desk normal {angle:.2f} deg off"
        assert abs(desk.offset - d) < 0.01, f"{rec.id}: desk height {desk.offset:.3f} vs {d:.3f} m"
        assert desk.support_area_m2 > 0.2, rec.id


def test_assets_are_small():
    size = sum(p.stat().st_size for p in ASSETS.rglob("*") if p.is_file())
    assert size < 20 * 2**20, f"assets/ holds {size / 2**20:.1f} MiB"
