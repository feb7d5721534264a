"""The bundled assets made from real scans (``assets/scan_models.py``, ``docs/assets.md``): the
articulated real-scan models in ``assets/models`` and the rigid distractors in
``assets/distractors``.

Kinematics are computed by yourdfpy and by pybullet, each from the URDF on its own (not through
reart_data), and compared with each other; the distractors are one link with no joint in both;
textures are the downscaled JPEGs the index names; rebuilding a distractor from the scan gives the
committed bytes (needs ``../shared/real``).
"""

from __future__ import annotations

import importlib.util
import json
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from reart_data.categories import SIZES

ROOT = Path(__file__).resolve().parents[1]
ASSETS = ROOT / "assets"
MODELS = ASSETS / "models"
DISTRACTORS = ASSETS / "distractors"
CATEGORIES = ("box", "stapler", "cutter", "drawer", "scissors")


def _scan_entries() -> list[dict]:
    return [e for e in json.loads((MODELS / "index.json").read_text())["models"]
            if e["source"].startswith("real scan")]


def _distractors() -> dict:
    return json.loads((DISTRACTORS / "index.json").read_text())


@pytest.fixture(scope="module")
def scan_models():
    """The assets/scan_models.py module (a sibling of make_assets.py, not a package)."""
    sys.path.insert(0, str(ASSETS))
    try:
        spec = importlib.util.spec_from_file_location("scan_models", ASSETS / "scan_models.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        yield mod
    finally:
        sys.path.remove(str(ASSETS))


# ------------------------------------------------------------------------- independent FK

def _yourdfpy_poses(urdf: Path, q: dict[str, float]) -> dict[str, np.ndarray]:
    import yourdfpy

    yd = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=False,
                            build_collision_scene_graph=False, load_collision_meshes=False)
    yd.update_cfg(q) if q else None
    return {ln: yd.get_transform(ln, yd.base_link) for ln in yd.link_map}


def _pybullet_poses(urdf: Path, qs: list[dict[str, float]]) -> list[dict[str, np.ndarray]]:
    import pybullet as pb

    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(urdf), useFixedBase=True, physicsClientId=cid)
        root = pb.getBodyInfo(body, physicsClientId=cid)[0].decode()
        joints = {pb.getJointInfo(body, i, physicsClientId=cid)[1].decode(): i
                  for i in range(pb.getNumJoints(body, physicsClientId=cid))}
        out = []
        for q in qs:
            for name, i in joints.items():
                pb.resetJointState(body, i, q.get(name, 0.0), physicsClientId=cid)
            poses = {root: np.eye(4)}
            for i in joints.values():
                st = pb.getLinkState(body, i, computeForwardKinematics=True, physicsClientId=cid)
                T = np.eye(4)
                T[:3, :3] = np.array(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3)
                T[:3, 3] = st[4]
                poses[pb.getJointInfo(body, i, physicsClientId=cid)[12].decode()] = T
            out.append(poses)
        return out
    finally:
        pb.disconnect(cid)


def _limits(urdf: Path) -> dict[str, tuple[float, float]]:
    robot = ET.parse(urdf).getroot()
    return {j.get("name"): (float(j.find("limit").get("lower")), float(j.find("limit").get("upper")))
            for j in robot.findall("joint") if j.get("type") in ("revolute", "prismatic")}


# ------------------------------------------------------------------------------ the models

def test_real_scan_models_are_in_the_index():
    entries = _scan_entries()
    assert {e["id"] for e in entries} == {"stapler_scan", "scissors_scan"}
    for e in entries:
        assert e["category"] in CATEGORIES and e["split"] in ("seen", "unseen")
        assert "MIT" in e["license"] and "CC BY 4.0" in e["license"]
        assert (MODELS / e["urdf"]).is_file()
    assert "CC BY 4.0" in (MODELS / "SCANS_LICENSE.md").read_text()
    assert "Permission is hereby granted" in (MODELS / "SCANS_LICENSE.md").read_text()
    # every procedural model says it is synthetic; no index-wide "synthetic" claim any more
    index = json.loads((MODELS / "index.json").read_text())
    assert "synthetic" not in index
    assert all(e["source"].startswith(("synthetic", "real scan")) for e in index["models"])


def test_real_scan_models_have_the_same_kinematics_in_yourdfpy_and_pybullet():
    """Link poses at rest, both limits and two states between, from yourdfpy and from pybullet,
    agree to 1e-6; the moving link really moves, about a line that stays put."""
    for e in _scan_entries():
        urdf = MODELS / e["urdf"]
        lim = _limits(urdf)
        assert len(lim) == 1, e["id"]
        (name, (lo, hi)), = lim.items()
        assert lo == 0.0 and hi > 0.15, f"{e['id']}: limits {lo, hi}"
        qs = [{name: v} for v in (0.0, lo, 0.3 * hi, 0.77 * hi, hi)]
        bullet = _pybullet_poses(urdf, qs)
        for q, b in zip(qs, bullet, strict=True):
            y = _yourdfpy_poses(urdf, q)
            assert set(y) == set(b), e["id"]
            for ln in y:
                assert np.abs(y[ln] - b[ln]).max() < 1e-6, f"{e['id']}: {ln} at {q}: yourdfpy and pybullet differ"
        child = [ln for ln in bullet[0] if np.abs(bullet[-1][ln] - bullet[0][ln]).max() > 1e-3]
        assert len(child) == 1, f"{e['id']}: moving links {child}"
        # the child's frame origin is on the joint axis: it does not move as the joint turns
        assert np.abs(bullet[-1][child[0]][:3, 3] - bullet[0][child[0]][:3, 3]).max() < 1e-7


def test_real_scan_models_are_textured_real_sized_and_pass_faom_check():
    from faom import sweep
    from reart_data.model import ArticulatedModel

    report = {r["id"]: r for r in json.loads((MODELS / "scan_report.json").read_text())["models"]}
    for e in _scan_entries():
        model = ArticulatedModel.from_urdf(MODELS / e["urdf"])
        lo, hi = SIZES[e["category"]].plausible
        assert lo <= float(np.linalg.norm(model.object_norm.extents)) <= hi, e["id"]
        rec = report[e["id"]]
        for ln in model.parts:
            mtl = (MODELS / e["urdf"]).parent / "meshes" / ln / f"{ln}.mtl"
            tex = [line.split()[1] for line in mtl.read_text().splitlines() if line.startswith("map_Kd")]
            assert tex == [f"{ln}.jpg"], (e["id"], ln)
            with Image.open(mtl.parent / tex[0]) as img:
                assert img.format == "JPEG" and list(img.size) == rec["texture"]["px"], (e["id"], ln)
            assert model.links[ln].meshes[0].visual.kind == "texture", (e["id"], ln)
        assert rec["texture"]["texels_per_image_px_near"] >= 2.0, e["id"]
        # FAOM's table: the refined joint passes check (the stapler's first guess, opening past a
        # collision, failed it; the scissors' click on the screw passed already); the exported joint
        # passes FAOM's sweep again here, from the package
        assert rec["check_after"]["passes"], e["id"]
        if e["id"] == "stapler_scan":
            assert not rec["check_before"]["passes"], e["id"]
        for name in model.movable_joints:
            r = sweep.Sweeper(model, name, n_points=2000).run(n_steps=8)
            assert r.max_pen <= sweep.PEN_TOL * r.diag, f"{e['id']}: {name} penetrates {r.max_pen / r.diag:.4f} diag"


def test_split_keeps_a_real_scan_model_per_category_where_documented():
    doc = (ROOT / "docs" / "assets.md").read_text()
    for e in _scan_entries():
        assert f"| {e['id']} | {e['split']} |" in doc, f"docs/assets.md's split table does not say {e['id']}'s split"


# ------------------------------------------------------------------------------ distractors

def test_distractor_index_format():
    d = _distractors()
    assert d["format"] == "reart.assets.distractors/1"
    ids = [x["id"] for x in d["distractors"]]
    assert sorted(ids) == sorted(["blue_cup", "black_marker", "glue_1", "soap", "remote_controller_1",
                                  "medium_clamp"])
    for x in d["distractors"]:
        assert {"id", "urdf", "description", "source", "license", "diagonal_m"} <= set(x)
        assert x["source"].startswith("real scan") and "MIT" in x["license"]
        assert (DISTRACTORS / x["urdf"]).is_file()
    assert (DISTRACTORS / "SCANS_LICENSE.md").is_file()


def test_distractors_are_one_link_without_joints():
    """In the URDF text, in yourdfpy and in pybullet: one link ``base_link``, no joint; convex
    collision pieces; a plausible mass; metres (the diagonal the index says)."""
    import pybullet as pb
    import yourdfpy

    from reart_data.collision import package_pieces

    for x in _distractors()["distractors"]:
        urdf = DISTRACTORS / x["urdf"]
        robot = ET.parse(urdf).getroot()
        assert [link.get("name") for link in robot.findall("link")] == ["base_link"], x["id"]
        assert robot.findall("joint") == [], x["id"]
        yd = yourdfpy.URDF.load(str(urdf), load_meshes=False, load_collision_meshes=False)
        assert list(yd.link_map) == ["base_link"] and not yd.joint_map, x["id"]
        cid = pb.connect(pb.DIRECT)
        try:
            body = pb.loadURDF(str(urdf), physicsClientId=cid)
            assert pb.getNumJoints(body, physicsClientId=cid) == 0, x["id"]
            mass = pb.getDynamicsInfo(body, -1, physicsClientId=cid)[0]
        finally:
            pb.disconnect(cid)
        assert 0.005 < mass < 0.5, f"{x['id']}: {mass} kg"
        pieces = package_pieces(urdf)
        assert list(pieces) == ["base_link"] and pieces["base_link"], x["id"]
        visual = trimesh.load(urdf.parent / "meshes" / "base_link.obj", force="mesh")
        assert visual.visual.kind == "texture", x["id"]
        diag = float(np.linalg.norm(visual.extents))
        assert abs(diag - x["diagonal_m"]) < 1e-4 and 0.05 < diag < 0.3, x["id"]
        assert np.abs(visual.bounds.mean(axis=0)).max() < 1e-5, f"{x['id']}: origin not at the box centre"
        # the convex pieces cover the visual surface (no piece lost): every vertex inside or on them
        pts = visual.vertices[:: max(1, len(visual.vertices) // 400)]
        inside = np.zeros(len(pts), bool)
        for p in pieces["base_link"]:
            inside |= trimesh.Trimesh(p.vertices, p.faces).contains(pts) | (
                trimesh.proximity.closest_point(p, pts)[1] < 2e-4)
        assert inside.mean() > 0.99, f"{x['id']}: {1 - inside.mean():.1%} of the surface outside the pieces"


def test_without_scans_the_committed_models_are_carried_over(scan_models, tmp_path):
    """No scans: the rebuilt models library gets the committed real-scan packages, byte for byte."""
    entries, records = scan_models.carry_over_scan_models(MODELS, tmp_path)
    assert {e["id"] for e in entries} == {e["id"] for e in _scan_entries()}
    assert {r["id"] for r in records} == {e["id"] for e in entries}
    for e in entries:
        src = (MODELS / e["urdf"]).parent
        for f in src.rglob("*"):
            if f.is_file():
                assert (tmp_path / f.relative_to(MODELS)).read_bytes() == f.read_bytes(), f


def test_rebuilding_a_distractor_gives_the_committed_bytes(real_data, scan_models, tmp_path):
    """black_marker rebuilt from the scan (texture plan, JPEG, OBJ, CoACD pieces, URDF): the same
    bytes as the committed package, and the same index entry."""
    spec = next(s for s in scan_models.distractor_specs() if s["id"] == "black_marker")
    entry = scan_models.build_distractor(spec, real_data / "scans", tmp_path / "black_marker")
    committed = DISTRACTORS / "black_marker"
    files = sorted(p.relative_to(committed) for p in committed.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(tmp_path / "black_marker") for p in (tmp_path / "black_marker").rglob("*")
                           if p.is_file())
    for f in files:
        assert (tmp_path / "black_marker" / f).read_bytes() == (committed / f).read_bytes(), f
    idx = next(x for x in _distractors()["distractors"] if x["id"] == "black_marker")
    assert all(idx[k] == entry[k] for k in ("urdf", "source", "license", "diagonal_m", "mass_kg"))
