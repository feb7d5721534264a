"""faom check's measures mean what they say (faom.sweep, faom.check.check_line), on shapes whose
answers are known: a block pushed into a box (depth and volume of the overlap), an open box whose
front is a door (no inside where the box is open), a cap on a tube and a lid on a box (the contact
at the axis is kept about the right line and lost about a line beside it); and on the real
dishwasher whose door opens cleanly."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from faom.check import check_line
from faom.project import JointSpec, build_model
from faom.sweep import Sweeper


def _sweeper(meshes: dict, jtype: str, origin, axis, lower: float, upper: float, n_points: int = 3000) -> Sweeper:
    names = list(meshes)
    j = JointSpec("j", jtype, names[0], names[1], np.asarray(origin, float), np.asarray(axis, float), lower, upper)
    return Sweeper(build_model(names, [j], meshes, "t", "test"), "j", n_points=n_points, meshes=meshes)


def _open_box(size=(0.4, 0.4, 0.4), missing: str = "+x") -> trimesh.Trimesh:
    """A closed box's surface without its ``missing`` face (an open soup, as PartNet bodies are)."""
    b = trimesh.creation.box(size)
    axis, sign = "xyz".index(missing[1]), 1.0 if missing[0] == "+" else -1.0
    keep = ~(b.face_normals[:, axis] * sign > 0.99)
    return trimesh.Trimesh(b.vertices, b.faces[keep], process=False)


def test_depth_and_volume_of_a_block_pushed_into_a_box():
    body = trimesh.creation.box((0.4, 0.4, 0.4))
    block = trimesh.creation.box((0.1, 0.1, 0.1)).apply_translation([0.25, 0.0, 0.0])  # touches the +x face
    sw = _sweeper({"body": body, "block": block}, "prismatic", [0.25, 0, 0], [-1.0, 0, 0], 0.0, 0.06)
    res = sw.run(volume=True, n_steps=6)
    diag = sw.diag
    # the leading face goes 0.06 deep: depth is the distance to the body's surface, inside its solid
    assert res.max_pen == pytest.approx(0.06, abs=2e-3)
    # the overlap is 0.06 x 0.1 x 0.1 = 6e-4 (voxels of pitch diag / 128 ~ 0.0066: within 35 %)
    assert res.max_volume == pytest.approx(6e-4, rel=0.35)
    row = check_line(sw, "j", "prismatic", [0.25, 0, 0], [-1.0, 0, 0], 0.0, 0.06)
    assert not row.ok and "interpenetrate" in row.failures[0]
    assert row.collide_upper is not None and row.collide_upper < 0.06
    # pulled out instead: no depth, and the block loses its contact with the body
    row = check_line(sw, "j", "prismatic", [0.25, 0, 0], [1.0, 0, 0], 0.0, 0.06)
    assert row.pen == 0.0 and row.gap == pytest.approx(0.06, abs=1e-3) and row.gap > 0.01 * diag


def test_an_open_box_has_no_inside_where_it_is_open():
    """A door hinged on the bottom front edge of a box without a front face, opening forward: the
    samples in front of the opening are not inside the box (a ray through the opening crosses one
    wall: plain ray parity would say they are)."""
    body = _open_box()
    door = trimesh.creation.box((0.01, 0.4, 0.4)).apply_translation([0.205, 0.0, 0.0])
    hinge, axis = np.array([0.2, 0.0, -0.2]), np.array([0.0, 1.0, 0.0])  # +q opens forward and down
    sw = _sweeper({"body": body, "door": door}, "revolute", hinge, axis, 0.0, 1.5)
    in_front = np.array([[0.3, 0.0, 0.0], [0.6, 0.05, -0.1], [1.0, 0.0, 0.1]])
    assert not sw.inside(in_front).any()
    # a single ray through the opening crosses the back wall once: odd, "inside" by plain parity
    import open3d as o3d

    ray = np.array([[0.6, 0.05, -0.1, -1.0, 0.0, 0.0]], np.float32)
    assert int(sw._static_scene.count_intersections(o3d.core.Tensor(ray)).numpy()[0]) == 1
    row = check_line(sw, "j", "revolute", hinge, axis, 0.0, 1.5)
    assert row.pen < 1e-3 * sw.diag, row.failures
    assert row.ok, row.failures


def _cap_on_tube():
    tube = trimesh.creation.cylinder(radius=0.010, height=0.10, sections=128).apply_translation([0, 0, 0.05])
    sleeve = trimesh.creation.annulus(r_min=0.010, r_max=0.0136, height=0.02, sections=128)
    sleeve.apply_translation([0, 0, 0.095])
    top = trimesh.creation.cylinder(radius=0.0136, height=0.003, sections=128).apply_translation([0, 0, 0.1065])
    return tube, trimesh.util.concatenate([sleeve, top])


def test_a_cap_turned_about_a_drifting_axis_fails_the_gap():
    """A cap whose sleeve fits a tube (cap radius 13.6 mm): about the tube's axis the sleeve keeps
    touching the tube; about an axis 6.3 mm off it (the refined axis of the issue) the contact is
    lost although the cap still touches the tube somewhere at every state."""
    tube, cap = _cap_on_tube()
    sw = _sweeper({"tube": tube, "cap": cap}, "continuous", [0, 0, 0.1], [0, 0, 1.0], 0.0, 2 * np.pi)
    diag = sw.diag
    good = check_line(sw, "j", "continuous", [0, 0, 0.1], [0, 0, 1.0], 0.0, 2 * np.pi)
    assert good.ok and good.gap < 0.002 * diag and good.pen < 0.002 * diag, good.failures
    bad = check_line(sw, "j", "continuous", [0.0063, 0, 0.1], [0, 0, 1.0], 0.0, 2 * np.pi)
    assert not bad.ok and bad.gap > 0.01 * diag
    assert any("contact" in f for f in bad.failures)
    # the old measure (the smallest distance to the parent) stays 0 there: the cap always touches
    from faom.sweep import motion

    for q in np.linspace(0.5, 2 * np.pi, 6):
        T = motion("continuous", np.array([0.0063, 0, 0.1]), np.array([0, 0, 1.0]), q)
        assert sw._dist(sw._parent_scene, sw.points @ T[:3, :3].T + T[:3, 3]).min() < 1e-3 * diag


def test_a_hinge_beside_the_lid_edge_loses_the_contact():
    """A lid resting on an open box, hinged on the back top edge: kept; the hinge 3 % of the
    diagonal behind the edge: the lid's edge lifts off (gap), 3 % inside it: the strip between edge
    and line sinks into the back wall (penetration)."""
    body = _open_box((0.2, 0.16, 0.1), missing="+z")
    lid = trimesh.creation.box((0.2, 0.16, 0.004)).apply_translation([0, 0, 0.052])
    hinge, axis = np.array([-0.1, 0.0, 0.05]), np.array([0.0, -1.0, 0.0])
    sw = _sweeper({"body": body, "lid": lid}, "revolute", hinge, axis, 0.0, 1.5)
    diag = sw.diag
    ok = check_line(sw, "j", "revolute", hinge, axis, 0.0, 1.5)
    assert ok.ok and ok.gap < 0.003 * diag, ok.failures
    behind = check_line(sw, "j", "revolute", hinge + [-0.03 * diag, 0, 0], axis, 0.0, 1.5)
    assert behind.gap > 0.01 * diag and not behind.ok
    inside = check_line(sw, "j", "revolute", hinge + [0.03 * diag, 0, 0], axis, 0.0, 1.5)
    assert inside.pen > 0.005 * diag and not inside.ok
    assert ok.rating <= 1.0 < min(behind.rating, inside.rating)


def test_dishwasher_door_that_opens_cleanly_is_not_deep_inside(real_data):
    """articulated_dev/dishwasher_11700: the URDF's door, hinged on the bottom front edge, opens
    on its contact sheet; its body is an open soup (the tub's front is the door)."""
    from reart_data.model import ArticulatedModel

    m = ArticulatedModel.from_urdf(real_data / "articulated_dev" / "dishwasher_11700" / "mobility.urdf")
    sw = Sweeper(m, "joint_0", n_points=3000)
    j = m.joints["joint_0"]
    T = m.link_poses({n: 0.0 for n in m.movable_joints})[j.parent] @ j.T_parent_joint
    row = check_line(sw, "joint_0", "revolute", T[:3, 3], T[:3, :3] @ j.axis, j.lower, j.upper)
    assert row.pen < 0.005 * sw.diag, row.failures
    assert row.ok, row.failures


def _pot_and_lid():
    """A pot of five closed slabs (floor and four 1 cm walls; 0.2 x 0.2 x 0.1) and a lid: a plate
    on the walls' tops with a 1 cm flange that fits the opening, touching the walls' inner faces."""
    slabs = [((0.2, 0.2, 0.01), (0, 0, 0.005)),
             ((0.01, 0.2, 0.09), (0.095, 0, 0.055)), ((0.01, 0.2, 0.09), (-0.095, 0, 0.055)),
             ((0.18, 0.01, 0.09), (0, 0.095, 0.055)), ((0.18, 0.01, 0.09), (0, -0.095, 0.055))]
    pot = trimesh.util.concatenate([trimesh.creation.box(s).apply_translation(c) for s, c in slabs])
    lid = trimesh.util.concatenate([trimesh.creation.box((0.2, 0.2, 0.004)).apply_translation([0, 0, 0.102]),
                                    trimesh.creation.box((0.18, 0.18, 0.01)).apply_translation([0, 0, 0.095])])
    return pot, lid


def test_a_lid_lifted_off_keeps_its_rim_on_the_wall_and_a_tilted_lift_is_rated_worse():
    """A lid lifted 3 cm off its pot (prismatic): the flange runs along the walls and then clears
    them. Along the walls' direction every flange sample stays on the wall's tangent plane (gap 0)
    and nothing penetrates: check passes. Tilted 5 deg, the flange is pressed into one wall, and
    check rates it worse. (The distance to the parent grew for every sample once the lid was clear,
    6 % diag here, and failed the straight lift.)"""
    pot, lid = _pot_and_lid()
    sw = _sweeper({"pot": pot, "lid": lid}, "prismatic", [0, 0, 0.1], [0, 0, 1.0], 0.0, 0.03)
    diag = sw.diag
    straight = check_line(sw, "j", "prismatic", [0, 0, 0.1], [0, 0, 1.0], 0.0, 0.03)
    assert straight.ok and straight.gap < 1e-3 * diag and straight.pen < 1e-3 * diag, straight.failures
    t = np.radians(5.0)
    tilted = check_line(sw, "j", "prismatic", [0, 0, 0.1], [np.sin(t), 0, np.cos(t)], 0.0, 0.03)
    assert tilted.pen > 0.1 * 0.005 * diag
    assert tilted.rating > straight.rating + 0.1, (tilted.rating, straight.rating)
