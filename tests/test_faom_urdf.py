"""import-urdf / export: invalid URDFs refused, box2 rebuilt from its parts, PartNet round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest

from faom.cli import main
from faom.project import Project
from faom.refine import line_errors
from reart_data.model import ArticulatedModel


def test_box5_is_refused(real_data, tmp_path, capsys):
    out = tmp_path / "box5"
    assert main(["import-urdf", str(real_data / "seed_faom" / "box5" / "box5.urdf"), "--out", str(out),
                 "--category", "box"]) == 2
    err = capsys.readouterr().err
    assert "link(s) declared twice: 'base_link', 'link1'" in err
    assert "link 'link1' has 2 parent joints" in err
    assert not out.exists()


def test_box2_rebuilt_from_its_parts(real_data, tmp_path, capsys):
    """The hinge proposed from the two part meshes (no guess), then refined: within 2 deg / 5 mm."""
    urdf = real_data / "seed_faom" / "box2" / "box2.urdf"
    gt = ArticulatedModel.from_urdf(urdf)
    o_gt, a_gt = gt.joint_axis_line("base_link_link1_joint")
    m = tmp_path / "box2"
    assert main(["import-urdf", str(urdf), "--out", str(m), "--category", "box"]) == 0
    assert main(["joint", str(m), "--remove", "base_link_link1_joint"]) == 0
    j = gt.joints["base_link_link1_joint"]
    assert main(["joint", str(m), "--name", "hinge", "--type", "revolute", "--parent", "base_link", "--child",
                 "link1", "--propose", "--limits", f"{j.lower} {j.upper}"]) == 0
    assert main(["refine", str(m), "--no-tighten"]) == 0
    p = Project.load(m)
    h = p.joint("hinge")
    lid = p.part_meshes()["link1"].vertices
    ang, dist = line_errors(o_gt, a_gt, h.origin, h.axis, lid)
    print(f"box2: axis {ang:.3f} deg, line distance {dist * 1000:.2f} mm over the lid")
    assert ang <= 2.0 and dist <= 0.005
    # box2 was scanned with its lid open flat: the box template wants state 0 closed
    capsys.readouterr()
    assert main(["export", str(m), "--out", str(tmp_path / "pkg")]) == 2
    assert "state 0 must be the closed state" in capsys.readouterr().err
    assert not (tmp_path / "pkg").exists()


def _poses_pybullet(urdf, q: dict[str, float]) -> dict[str, np.ndarray]:
    import pybullet as pb

    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(urdf), useFixedBase=True, physicsClientId=cid)
        out = {}
        for i in range(pb.getNumJoints(body, physicsClientId=cid)):
            info = pb.getJointInfo(body, i, physicsClientId=cid)
            pb.resetJointState(body, i, q.get(info[1].decode(), 0.0), physicsClientId=cid)
        for i in range(pb.getNumJoints(body, physicsClientId=cid)):
            info = pb.getJointInfo(body, i, physicsClientId=cid)
            st = pb.getLinkState(body, i, computeForwardKinematics=True, physicsClientId=cid)
            T = np.eye(4)
            T[:3, :3] = np.array(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3)
            T[:3, 3] = st[4]
            out[info[12].decode()] = T
        return out
    finally:
        pb.disconnect(cid)


@pytest.mark.parametrize("name", ["storagefurniture_46236", "refrigerator_11846"])
def test_partnet_import_export_round_trip(real_data, tmp_path, name):
    import yourdfpy

    urdf = real_data / "articulated" / name / "mobility.urdf"
    src = ArticulatedModel.from_urdf(urdf)
    m, pkg = tmp_path / "proj", tmp_path / "pkg"
    assert main(["import-urdf", str(urdf), "--out", str(m)]) == 0
    assert main(["export", str(m), "--out", str(pkg)]) == 0
    meta = json.loads((pkg / "meta.json").read_text())
    p = Project.load(m)
    assert meta["category_name"] == p.template.category
    assert meta["link_names"][0] == "base_link" and len(meta["norm_factors"]) == len(meta["link_names"]) + 1
    assert len(meta["joint_types"]) == len(src.movable_joints)
    names = dict(zip(meta["source_part_names"], meta["link_names"], strict=True))
    # same kinematics in the source URDF, yourdfpy and pybullet at random states
    yd = yourdfpy.URDF.load(str(pkg / "model.urdf"), build_scene_graph=True, load_meshes=False)
    rng = np.random.default_rng(0)
    zero = {n: 0.0 for n in src.movable_joints}
    T0 = src.link_poses(zero)
    for _ in range(3):
        q = {n: float(rng.uniform(src.joints[n].lower, src.joints[n].upper)) for n in src.movable_joints}
        ref = src.link_poses({**zero, **q})
        yd.update_cfg(q)
        pb_poses = _poses_pybullet(pkg / "model.urdf", q)
        for part, ln in names.items():
            # a part's motion from rest, in the model frame: T(q) T(0)^-1 (link frames differ by a constant)
            want = ref[part] @ np.linalg.inv(T0[part])
            for T in (yd.get_transform(ln, yd.base_link), pb_poses.get(ln, np.eye(4))):
                got = T @ np.linalg.inv(_rest(yd, ln))
                np.testing.assert_allclose(got, want, atol=1e-6)
    # collision pieces and inertials exist for every link
    for ln in meta["link_names"]:
        assert list((pkg / "collision").glob(f"{ln}_*.obj"))
        assert (pkg / "meshes" / ln / f"{ln}.obj").is_file()


def _rest(yd, ln):
    cfg = yd.cfg.copy()
    yd.update_cfg(np.zeros_like(cfg))
    T = yd.get_transform(ln, yd.base_link).copy()
    yd.update_cfg(cfg)
    return T
