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
