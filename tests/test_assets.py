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

import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from reart_data.model import ArticulatedModel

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
# Longest side at rest (metres) per category: hand-scale objects.
SIZE_M = {"box": (0.10, 0.26), "stapler": (0.12, 0.18), "cutter": (0.12, 0.18), "drawer": (0.20, 0.36),
          "scissors": (0.12, 0.21)}


def _index() -> list[dict]:
    return json.loads((MODELS / "index.json").read_text())["models"]


@pytest.fixture(scope="module")
def models() -> dict[str, tuple[dict, ArticulatedModel]]:
    return {e["id"]: (e, ArticulatedModel.from_urdf(MODELS / e["urdf"])) for e in _index()}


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
        lo, hi = SIZE_M[entry["category"]]
        ext = model.object_norm.extents
        assert lo <= ext.max() <= hi, f"{model_id}: longest side {ext.max():.3f} m"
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


def test_faom_check_passes_on_the_exported_models(models):
    """FAOM's own check (faom.sweep) on the models as exported: every joint swept over its range
    penetrates less than FAOM's tolerance and the child stays attached."""
    sweep = pytest.importorskip("faom.sweep")
    for model_id, (_, model) in models.items():
        for name in model.movable_joints:
            r = sweep.Sweeper(model, name, n_points=2000).run(n_steps=8)
            assert r.max_pen <= sweep.PEN_TOL * r.diag, f"{model_id}: {name} penetrates {r.max_pen:.4f} m"
            assert max(r.max_gap, r.max_gap_ends) <= sweep.GAP_TOL * r.diag, f"{model_id}: {name} comes away"


def test_built_through_faom():
    """Every model went through FAOM: exact segmentation, a first guess FAOM's check rejected,
    refined joints that pass it and lie on the designed ones."""
    report = {r["id"]: r for r in json.loads((MODELS / "build_report.json").read_text())["models"]}
    assert set(report) == {e["id"] for e in _index()}
    for model_id, r in report.items():
        assert r["built_with"] == "faom", model_id
        assert r["segmentation"]["wrong_faces"] == 0, model_id
        first = r["rounds"][0]
        assert not any(c["passes"] for c in first["guess_check"].values()), f"{model_id}: the guess passed"
        assert all(c["passes"] for c in r["final"]["check"].values()), model_id
        for e in r["final"]["error"]:
            assert e["axis_deg"] < 0.5 and e["offset_m"] < 0.001, (model_id, e)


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
