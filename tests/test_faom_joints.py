"""faom.joints / faom.refine on synthetic parts whose joints are known exactly."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from faom.joints import knuckle_axis, propose_slide, snap_direction
from faom.project import JointSpec, build_model
from faom.refine import RefineOptions, line_errors, perturb, refine_joint
from faom.sweep import Sweeper


def _cabinet():
    """An open-front cabinet (5 walls) with a drawer box sliding in it along +x."""
    walls = [((0.02, 0.3, 0.2), (-0.14, 0, 0)), ((0.3, 0.02, 0.2), (0, 0.16, 0)), ((0.3, 0.02, 0.2), (0, -0.16, 0)),
             ((0.3, 0.34, 0.02), (0, 0, 0.11)), ((0.3, 0.34, 0.02), (0, 0, -0.11))]
    body = trimesh.util.concatenate([trimesh.creation.box(e).apply_translation(t) for e, t in walls])
    drawer = trimesh.creation.box((0.26, 0.3, 0.2)).apply_translation([0.01, 0, 0])
    return body, drawer


def test_slide_axis_from_contact_faces():
    body, drawer = _cabinet()
    meshes = {"body": body, "drawer": drawer}
    j = JointSpec("slide", "prismatic", "body", "drawer", [0, 0, 0], [0.9, 0.3, 0.1] / np.linalg.norm([0.9, 0.3, 0.1]),
                  0.0, 0.2)
    sw = Sweeper(build_model(["body", "drawer"], [j], meshes, "cab", "test"), "slide", n_points=3000, meshes=meshes)
    # no guess: parallel to the faces the drawer touches the cabinet with, pointing out of it
    a, _ = propose_slide(drawer, body, sw.points, sw.d0_parent, sw.diag)
    assert a @ np.array([1.0, 0, 0]) > np.cos(np.radians(0.5))
    # from a guess 10 deg off, refine snaps back to the slide
    fit = refine_joint(sw, "prismatic", j.origin, j.axis, 0.0, 0.2, RefineOptions(tighten=False))
    assert np.degrees(np.arccos(abs(fit.axis @ [1.0, 0, 0]))) < 0.5
    # pushing the drawer in (negative states) runs into the back wall: check finds it, refine stops there
    res = sw.run([0, 0, 0], [1.0, 0, 0], -0.1, 0.2, "prismatic", n_steps=24)
    assert res.collide_lower is not None and -0.03 < res.collide_lower < 0
    assert res.collide_upper is None
    fit2 = refine_joint(sw, "prismatic", [0, 0, 0], [1.0, 0, 0], -0.1, 0.2, RefineOptions())
    assert -0.03 < fit2.lower <= 0 and fit2.upper == 0.2


def _box_with_lid(wall: float):
    walls = [((0.2, wall, 0.1), (0, 0.08 - wall / 2, 0.05)), ((0.2, wall, 0.1), (0, -0.08 + wall / 2, 0.05)),
             ((wall, 0.16, 0.1), (0.1 - wall / 2, 0, 0.05)), ((wall, 0.16, 0.1), (-0.1 + wall / 2, 0, 0.05)),
             ((0.2, 0.16, 0.01), (0, 0, 0.005))]
    body = trimesh.util.concatenate([trimesh.creation.box(e).apply_translation(t) for e, t in walls])
    lid = trimesh.creation.box((0.2, 0.16, 0.01)).apply_translation([0, 0, 0.105])
    return {"body": body, "lid": lid}


@pytest.mark.parametrize("wall,sink,tol", [(0.002, 1.0, 0.01), (0.01, 3.0, 0.01), (0.01, 1.0, 0.03)])
def test_lid_hinge_recovered_on_a_box(wall, sink, tol):
    """An open box with a lid resting on its rim, hinged on the back top edge. With the default
    symmetric attachment cost a thick rim pulls the hinge into the middle of the contact strip
    (about 2.2 % of the diagonal on a 1 cm rim); weighting sinking 3x removes most of that."""
    meshes = _box_with_lid(wall)
    lid = meshes["lid"]
    o_gt, a_gt = np.array([-0.1, 0.0, 0.1]), np.array([0.0, -1.0, 0.0])  # back top edge, opens upward
    rng = np.random.default_rng(3)
    diag = float(np.linalg.norm([0.2, 0.16, 0.11]))
    for _ in range(2):
        og, ag = perturb(o_gt, a_gt, diag, rng)
        j = JointSpec("hinge", "revolute", "body", "lid", og, ag, 0.0, 1.5)
        sw = Sweeper(build_model(["body", "lid"], [j], meshes, "box", "test"), "hinge", n_points=4000, meshes=meshes)
        fit = refine_joint(sw, "revolute", og, ag, 0.0, 1.5, RefineOptions(tighten=False, sink_weight=sink))
        ang, dist = line_errors(o_gt, a_gt, fit.origin, fit.axis, lid.vertices)
        assert ang < 1.0 and dist < tol * diag, (ang, dist / diag, fit.notes)
    # about the true hinge the lid opens without touching the walls and stays on its edge
    res = sw.run(o_gt, a_gt, 0.0, 1.5, "revolute")
    assert res.max_pen < 0.005 * diag and res.max_gap_ends < 0.01 * diag


def test_knuckle_and_snap():
    # a barrel of radius 0.006 (2 % of the 0.3 diagonal) along y through (0.05, *, 0.02) on a plate
    barrel = trimesh.creation.cylinder(radius=0.006, height=0.2, sections=64)
    barrel.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    barrel.apply_translation([0.05, 0, 0.02])
    plate = trimesh.creation.box((0.2, 0.2, 0.004)).apply_translation([-0.05, 0, 0.02])
    child = trimesh.util.concatenate([barrel, plate])
    pts, _ = trimesh.sample.sample_surface(child, 20000, seed=0)
    kn = knuckle_axis(pts, 0.3, ([0.055, 0.0, 0.026], [0.0, 1.0, 0.0]))
    assert kn is not None
    o, a, info = kn
    assert np.linalg.norm(np.cross(o - [0.05, 0, 0.02], a)) < 1e-3 and info["arc_deg"] >= 350
    # a flat plate alone has no knuckle
    pts2, _ = trimesh.sample.sample_surface(plate, 20000, seed=0)
    assert knuckle_axis(pts2, 0.3, ([-0.15, 0.0, 0.02], [0.0, 1.0, 0.0])) is None
    d, ang, ok = snap_direction([0.1, 0.99, 0.05], [np.array([0, 1.0, 0]), np.array([1.0, 0, 0])])
    assert ok and np.allclose(d, [0, 1, 0]) and 5 < ang < 7
    _, _, ok = snap_direction([0.5, 0.5, 0.0], [np.array([0, 1.0, 0])])
    assert not ok


def _box_project(tmp_path, wall: float = 0.002):
    """The lid-on-a-box of ``_box_with_lid`` as a project (a URDF written here, imported), the lid
    hinged on the back top edge."""
    from faom.cli import main
    from faom.project import Project

    meshes = _box_with_lid(wall)
    hinge = np.array([-0.1, 0.0, 0.1])
    meshes["body"].export(tmp_path / "body.obj")
    meshes["lid"].copy().apply_translation(-hinge).export(tmp_path / "lid.obj")
    (tmp_path / "box.urdf").write_text(f"""<robot name="lidbox">
 <link name="base_link"><visual><geometry><mesh filename="body.obj"/></geometry></visual></link>
 <link name="link1"><visual><geometry><mesh filename="lid.obj"/></geometry></visual></link>
 <joint name="hinge" type="revolute"><parent link="base_link"/><child link="link1"/>
  <origin xyz="{hinge[0]} {hinge[1]} {hinge[2]}"/><axis xyz="0 -1 0"/><limit lower="0" upper="1.5"/></joint>
</robot>
""")
    assert main(["import-urdf", str(tmp_path / "box.urdf"), "--out", str(tmp_path / "proj"), "--category",
                 "lidbox"]) == 0
    return Project.load(tmp_path / "proj")


def test_propose_goes_through_the_guarded_refine(tmp_path, monkeypatch):
    """`faom joint --propose` (faom.joints.propose_joint) refines each contact run through the
    guarded refine_joint: with the local fit broken on purpose (every line moved 10 % of the
    diagonal away) the proposal is still a contact run that check passes, not the broken line."""
    import faom.refine
    from faom.check import check_line
    from faom.joints import propose_joint

    p = _box_project(tmp_path)
    truth = p.joint("hinge")
    meshes = p.part_meshes()
    lid = meshes["link1"].vertices
    diag = p.diagonal(meshes)

    def judge(spec):
        model = build_model(p.part_names, [spec], meshes, p.name, p.path)
        sw = Sweeper(model, spec.name, n_points=3000, meshes=meshes)
        return check_line(sw, spec.name, "revolute", spec.origin, spec.axis, *spec.range()), sw

    # the lid rests on the rim all round: it may open about any of the rim's four top edges
    edges = [([x, 0.0, 0.1], [0.0, 1.0, 0.0]) for x in (-0.1, 0.1)] + [([0.0, y, 0.1], [1.0, 0.0, 0.0])
                                                                       for y in (-0.08, 0.08)]
    assert any(np.allclose(e[0], truth.origin) for e in edges)
    spec, _ = propose_joint(p, "hinge", "revolute", "base_link", "link1", (0.0, 1.5))
    errs = [line_errors(np.array(o), np.array(a), spec.origin, spec.axis, lid) for o, a in edges]
    assert min(max(ang, dist / diag * 100) for ang, dist in errs) < 1.0, errs  # 1 deg and 1 % diag
    assert judge(spec)[0].ok

    local = faom.refine.refine_revolute

    def broken(sw, origin, axis, lower, upper, opt=None):
        fit = local(sw, origin, axis, lower, upper, opt)
        fit.origin = fit.origin + np.array([0.0, 0.0, 0.1]) * sw.diag  # 10 % diag above the lid
        return fit

    monkeypatch.setattr(faom.refine, "refine_revolute", broken)
    spec2, _ = propose_joint(p, "hinge", "revolute", "base_link", "link1", (0.0, 1.5))
    row, sw = judge(spec2)
    far = float(np.linalg.norm(np.cross(spec2.origin - spec.origin, spec.axis)))
    print(f"\nbroken local fit: proposal {far / diag * 100:.2f}% diag from the good one, check {row.rating:.2f}")
    assert row.rating <= 1.0, row.failures  # a contact run kept by the guard, not a line 10 % off
