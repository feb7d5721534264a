"""A real scan (stapler_1) through the whole `faom` CLI: init, frame, views, segment, joint,
animate, check, refine, export -- and what each step must have produced."""

from __future__ import annotations

import json

import numpy as np
import pytest

from faom.cli import main
from faom.project import Project

# The stapler's top (arm plus staple magazine) drawn in the 320 px "right" view after the x flip
# (hinge at the left of that view, the stapling end at the right).
TOP_POLYGON = ["30,120", "260,70", "290,135", "262,142", "262,194", "160,194", "148,168", "132,153", "42,170",
               "30,170"]


@pytest.fixture(scope="module")
def stapler(real_data, tmp_path_factory):
    return real_data / "scans" / "stapler_1" / "textured.obj", tmp_path_factory.mktemp("faom_cli")


def test_stapler_through_the_cli(stapler, capsys):
    scan, tmp = stapler
    m = tmp / "stapler_1"
    assert main(["init", str(scan), "--category", "stapler", "--out", str(m)]) == 0
    p = Project.load(m)
    ext = np.ptp(p.scan_mesh().vertices, axis=0)
    # z up: the stapler stands on its felt pad (0.043 m tall), x along its length
    assert ext[2] == pytest.approx(0.0427, abs=1e-3) and ext[0] == pytest.approx(0.0629, abs=1e-3)
    # the proposed front is the hinge end (a documented guess): flip it
    assert main(["frame", str(m), "--flip-x"]) == 0
    assert main(["views", str(m), "--size", "320", "--view", "right"]) == 0
    assert (m / "views" / "right.png").is_file()
    capsys.readouterr()
    assert main(["segment", str(m), "--part", "link1", "--polygon", "right", *TOP_POLYGON, "--view-size", "320"]) == 0
    out = capsys.readouterr().out
    assert "difference 0.0e+00" in out or "difference" in out
    p = Project.load(m)
    seg = p.segmentation()
    areas = seg.areas()
    assert abs(sum(areas.values()) - p.scan_mesh().area) < 1e-9 * p.scan_mesh().area
    parts = seg.part_meshes()
    assert parts["link1"].vertices[:, 2].mean() > parts["base_link"].vertices[:, 2].mean()
    assert 0.3 < areas["link1"] / sum(areas.values()) < 0.7
    assert all(pm.visual.kind == "texture" for pm in parts.values())

    # joint from the geometry: the hinge at the back (-x), along y
    assert main(["joint", str(m), "--name", "hinge", "--type", "revolute", "--parent", "base_link", "--child",
                 "link1", "--propose", "--limits", "0 1.2"]) == 0
    h = Project.load(m).joint("hinge")
    assert h.origin[0] < -0.02, h.origin
    assert abs(h.axis[1]) > np.cos(np.radians(5))

    # animate: a GIF per joint whose frames show the arm moving, and a contact sheet
    assert main(["animate", str(m), "--frames", "12", "--size", "160"]) == 0
    import imageio.v3 as iio

    frames = iio.imread(m / "renders" / "hinge.gif", index=None)
    assert frames.shape[0] == 12 and frames.shape[1:3] == (160, 160)
    moved = np.abs(frames[0].astype(float) - frames[4].astype(float)).mean()
    assert moved > 2.0, "the arm does not move in the GIF"
    sheet = iio.imread(m / "renders" / "hinge_sheet.png")
    assert sheet.shape[0] == 2 * 160 and sheet.shape[1] == 4 * 160
    assert (sheet < 250).any(axis=-1).mean() > 0.05  # something drawn

    # check: opening 1.2 rad the arm's back end runs into the base's riser
    capsys.readouterr()
    assert main(["check", str(m), "--json", str(tmp / "check.json")]) == 1
    rep = json.loads((tmp / "check.json").read_text())
    row = rep["joints"][0]
    assert row["collide_upper"] is not None and row["collide_upper"] < 1.2
    # refine: the line moves little, the upper limit comes back before the collision; check passes
    assert main(["refine", str(m)]) == 0
    h2 = Project.load(m).joint("hinge")
    assert h2.upper <= row["collide_upper"] + 1e-9 and h2.upper > 0.3
    assert np.linalg.norm(np.cross(h2.origin - h.origin, h.axis)) < 0.005
    assert main(["check", str(m)]) == 0

    # export: a URDF package that yourdfpy and pybullet load
    pkg = tmp / "pkg"
    assert main(["export", str(m), "--out", str(pkg)]) == 0
    meta = json.loads((pkg / "meta.json").read_text())
    assert meta["category_name"] == "stapler" and meta["link_names"] == ["base_link", "link1"]
    assert meta["joint_types"] == ["revolute"] and meta["joint_parents"] == [1] and meta["joint_children"] == [2]
    assert len(meta["norm_factors"]) == 3 and all(f > 0 for f in meta["norm_factors"])
    for ln in ("base_link", "link1"):
        mtl = (pkg / "meshes" / ln / f"{ln}.mtl").read_text()
        assert "map_Kd" in mtl, "visual mesh lost its texture"
    import pybullet as pb
    import yourdfpy

    yd = yourdfpy.URDF.load(str(pkg / "model.urdf"))
    assert set(yd.link_map) == {"base_link", "link1"} and yd.joint_map["hinge"].type == "revolute"
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(pkg / "model.urdf"), useFixedBase=True, physicsClientId=cid)
        assert pb.getNumJoints(body, physicsClientId=cid) == 1
        mass = pb.getDynamicsInfo(body, 0, physicsClientId=cid)[0]
        assert 0.001 < mass < 0.1  # a 6 cm stapler's arm at 500 kg/m^3
    finally:
        pb.disconnect(cid)
