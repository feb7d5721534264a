"""Joint recovery on PartNet-Mobility models (faom.recovery.recover_model: merged into one mesh,
parts restored from a per-face label file, every joint started 5-10 deg and 2-5 % of the diagonal
off, refined, compared with the URDF), on a subset that covers each way it failed before:

- a door hinged along its bottom front edge, on a body that is an open soup (dishwasher_11700,
  a category without a template), seeds 0, 1, 2;
- prismatic joints: a drawer (drawer_19179, seeds 0, 1, 2) and a cabinet's door + drawer
  (storagefurniture_46236);
- four hinges on one body (box_100676's flaps);
- a guess tilted 9.7 deg whose candidates were all filtered out by their distance at the child's
  ends (refrigerator_11178 seed 1: 2.9 % diag off before, rated 6.41 by check);
- joints whose URDF line is not identifiable by check (``NOT_IDENTIFIABLE``: refine must say
  "ambiguous", check must pass both lines and rate refine's no worse than the URDF's): a door
  that is one quad (door_8877) and a rocker switch turning 0.31 rad (switch_100952);
- a pot lid lifted off (kitchen_pot_100015, prismatic), which check rated best tilted before;
- a cover turning on a drum about the drum's axis, far from any edge (coffee_machine_102145 seeds
  0 and 1): refine kept its guess (seed 1) or took a flap's box edge 10 % away that check rated
  worse than the drum's axis (seed 0); the lines the contact normals meet bring it in;
- URDF axes the parts cannot turn about (stapler_103299, microwave_7128, oven_7138,
  refrigerator_11846): check on the URDF's own line fails, with the figures of ``EXCUSED``;
- a real scan's cap turning about its symmetry axis (black_marker, split across its axis):
  check fails a drifting axis, refine keeps the right one and brings a drifted one back.

The criteria are this file's own (``MAX_AXIS_DEG``, ``MAX_LINE_DIAG``, ``EXCUSED``,
``NOT_IDENTIFIABLE``): every revolute and prismatic joint within 2 deg and, for revolute joints,
1 % of the diagonal (the largest distance between the two axis lines over the child's extent),
unless check rates the URDF's own line as failing (``EXCUSED``) or the URDF line is not
identifiable by check (``NOT_IDENTIFIABLE``: refine says "ambiguous", check passes both lines
and rates refine's answer no worse than the URDF's line, to within check's resolution
``RATING_RESOLUTION``; where check rates the URDF line better, refine missed it and the joint
fails); and refine never returns a line that check rates worse
than the one it started from (full table of the 28 models x 3 seeds: ``python -m faom.recovery``).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from faom.check import check_line, check_project
from faom.cli import main
from faom.project import JointSpec, Project, build_model
from faom.recovery import recover_model, table
from faom.refine import RefineOptions, line_errors, perturb, refine_joint
from faom.sweep import Sweeper
from reart_data.model import ArticulatedModel

MAX_AXIS_DEG = 2.0      # the criteria of this test, not faom's
MAX_LINE_DIAG = 0.01
#: check's resolution in rating units: a sample counts as touching within 0.25 % diag of the
#: parent (faom.sweep.CONTACT_DELTA), 0.25 of the gap tolerance (1 % diag); ratings closer than
#: this do not tell two lines apart
RATING_RESOLUTION = 0.25

#: Joints whose URDF line fails the model's own check, and how (``python -m faom.recovery --truth``,
#: 6000 samples, default tolerances pen 0.5 % / gap 1 % of the diagonal): (measure that fails, why).
EXCUSED = {
    # both hinges pass through the model origin, 0.11 / 0.22 units from the moving parts
    # (mobility_v2.json puts the hinge 0.79 units away): pen 5.28 % / 2.33 %, gap 6.74 % / 18.74 %
    ("stapler_103299", "joint_0"): ("pen+gap", "URDF hinge through the model origin, 0.11 units from the body"),
    ("stapler_103299", "joint_1"): ("pen+gap", "URDF hinge through the model origin, 0.22 units from the lid"),
    # the door axis lies 0.6 % diag outside the door's side face: its hinge edge lifts, gap 1.96 %
    ("microwave_7128", "joint_0"): ("gap", "door axis outside the door's side face"),
    # a button (0.012 stroke) pushed in penetrates 0.60 % whatever the direction
    ("microwave_7128", "joint_1"): ("pen", "button penetrates its housing"),
    # door / lid touching its body only away from the hinge: gap 1.13 % / 1.57 % / 2.23 %
    ("oven_7138", "joint_0"): ("gap", "the door's samples near the axis float 0.8 % diag off the body"),
    ("toilet_102622", "joint_0"): ("gap", "the lid touches the bowl only away from the hinge"),
    ("trash_can_102155", "joint_2"): ("gap", "the lid touches the can only away from the hinge"),
    # sweeps through the parent: pen 1.61 % / 1.10 % (the door's inset part behind the hinge
    # line sweeps into the body's side wall), laptops 1.36 % / 1.41 % (the screen's knuckle
    # through the base's), stapler_press 1.55 %, washing machine 1.63 % (and gap 1.26 %)
    ("refrigerator_11846", "joint_0"): ("pen", "the door's inset part sweeps into the side wall"),
    ("refrigerator_11846", "joint_1"): ("pen", "the door's inset part sweeps into the side wall"),
    ("laptop_10040", "joint_1"): ("pen", "the screen's knuckle sweeps through the base's"),
    ("laptop_rotate_10098", "joint_1"): ("pen", "the screen's knuckle sweeps through the base's"),
    ("stapler_press_102990", "joint_1"): ("pen", "the arm sweeps into the base"),
    ("washing_machine_103480", "joint_6"): ("pen", "the door sweeps into the body"),
}

#: Joints whose URDF line check cannot prefer to refine's answer (measured with the recovery
#: protocol's samples, 4000; docs/faom.md has the table). The criterion (``_judge``): refine says
#: "ambiguous", check passes both lines, and rates refine's answer no worse than the URDF line
#: (to within ``RATING_RESOLUTION``).
NOT_IDENTIFIABLE = {
    # one quad (zero thickness): the URDF hinge lies 0.87 % diag past the quad's edge and 0.57 %
    # off its plane, 1.04 % from the edge line, in empty space; check rates it 0.90 (gap 0.90 %),
    # refine's line (1.33 % off) 0.04, and its valley of passing lines runs 3 % diag across
    ("door_8877", "joint_1"): "the URDF hinge lies in empty space beside the door's only quad",
    # the rocker turns 0.31 rad: check rates every line on a 20 x 5 % diag patch behind the
    # rocker's face 0.00 (no penetration, contact kept at both ends) and the URDF line 0.80-0.84
    # (pen 0.40-0.42 %); the URDF line is on the rocker's mid-plane (0.12 % diag) but 1.4 % diag
    # from its box centre across its 7 % thickness, where nothing in the geometry marks it
    ("switch_100952", "joint_0"): "the rocker's pivot depth is unmarked; check passes a 20 x 5 % patch",
}


def _judge(model: str, joint: str, jtype: str, axis_deg: float, dist: float, truth_failures: str,
           ambiguous: str, rating_after: float, truth_rating: float) -> None:
    """This file's criteria for one refined revolute / prismatic joint."""
    if axis_deg <= MAX_AXIS_DEG and (jtype == "prismatic" or dist <= MAX_LINE_DIAG):
        return
    where = f"{model} {joint}: axis {axis_deg:.2f} deg, line {dist * 100:.2f}% diag off"
    if (model, joint) in EXCUSED:
        assert truth_failures, f"{where}, excused but the URDF's line passes check"
        return
    assert (model, joint) in NOT_IDENTIFIABLE, f"{where} (not recovered, not excused)"
    assert ambiguous, f"{where}, and refine did not say the joint is ambiguous"
    assert not truth_failures and rating_after <= 1.0, f"{where}: 'ambiguous' but check fails a line"
    assert rating_after <= truth_rating + RATING_RESOLUTION, (
        f"{where}: check rates the URDF line {truth_rating:.3f}, better than refine's {rating_after:.3f}: "
        "refine missed it")


CASES = [("articulated_dev", "dishwasher_11700", 0), ("articulated_dev", "dishwasher_11700", 1),
         ("articulated_dev", "dishwasher_11700", 2), ("articulated_dev", "drawer_19179", 0),
         ("articulated_dev", "drawer_19179", 1), ("articulated_dev", "drawer_19179", 2),
         ("articulated", "storagefurniture_46236", 0), ("articulated", "box_100676", 0),
         ("articulated_dev", "refrigerator_11178", 1), ("articulated_dev", "door_8877", 0),
         ("articulated_dev", "switch_100952", 0)]


@pytest.mark.parametrize("folder,name,seed", CASES, ids=[f"{n}-seed{s}" for _, n, s in CASES])
def test_recover_joints(real_data, tmp_path, folder, name, seed):
    rows = recover_model(real_data / folder / name / "mobility.urdf", tmp_path, seed=seed)
    print("\n" + table(rows))
    assert rows, "no joints"
    for r in rows:
        assert r.guess_deg >= 5.0 - 1e-6  # the guess really was off
        # refine never returns a line check rates worse than its start
        assert r.rating_after <= r.rating_before + 1e-9, f"{name} {r.joint}: {r.rating_before} -> {r.rating_after}"
        if r.type in ("revolute", "prismatic"):
            dist = 0.0 if r.type == "prismatic" else r.dist
            _judge(name, r.joint, r.type, r.axis_deg, dist, r.truth_failures, r.ambiguous, r.rating_after,
                   r.truth_rating)
            if not r.ok and (name, r.joint) in NOT_IDENTIFIABLE:
                # the refusal reaches the annotator: refine's own notes say so and what to do
                assert "ambiguous: check also passes" in r.notes and "set it by hand" in r.notes, r.notes


def test_pot_lid_lift_is_recovered(real_data):
    """A lid lifted off its pot (prismatic): its rim runs along the pot's wall, then clears it.
    When check's slide gap was the change of the distance to the pot, it grew for every sample once
    the lid was clear and grew less for a lift tilted into the wall (0.61 % diag straight, 0.52 %
    at 8 deg), so check preferred the tilted guess and refine kept it (5.1-9.7 deg off). With the
    gap as the drift off the wall's tangent plane the straight lift rates 0.00 (2 deg: 0.11, 8 deg:
    0.44) and refine must recover it. Straight from the URDF (1500 samples: seconds)."""
    model = ArticulatedModel.from_urdf(real_data / "articulated_dev" / "kitchen_pot_100015" / "mobility.urdf")
    sw = Sweeper(model, "joint_0", n_points=1500)
    j = model.joints["joint_0"]
    T = model.link_poses({n: 0.0 for n in model.movable_joints})[j.parent] @ j.T_parent_joint
    o, a = T[:3, 3], T[:3, :3] @ j.axis
    truth = check_line(sw, "joint_0", "prismatic", o, a, j.lower, j.upper)
    og, ag = perturb(o, a, sw.diag, np.random.default_rng(0))
    fit = refine_joint(sw, "prismatic", og, ag, j.lower, j.upper, RefineOptions(tighten=False))
    ang, _ = line_errors(o, a, fit.origin, fit.axis, sw.moving_mesh.vertices)
    print(f"\naxis {ang:.2f} deg off; check {fit.rating_before:.2f} -> {fit.rating_after:.2f}; URDF line "
          f"{truth.rating:.2f}; {fit.ambiguous or 'not ambiguous'}")
    assert fit.rating_after <= fit.rating_before + 1e-9
    assert truth.ok and truth.rating < 0.05, truth.failures
    assert ang <= MAX_AXIS_DEG, fit.notes


@pytest.mark.parametrize("seed", [0, 1])
def test_cover_on_a_drum_turns_about_the_drum(real_data, seed):
    """coffee_machine_102145's cover turns 0.7 rad on a drum, about the drum's axis 8.8 % diag from
    the cover: far from every edge the attachment cost sees. From the protocol's seed-1 guess (9.7
    deg, 3.3 % diag off, rated 0.58) no line of the search was rated as well, and refine kept the
    guess (until the rescue); from its seed-0 guess the flap's box edge 10 % diag away passed check
    (0.056) and won on the attachment cost, though check rates the drum's axis better (0.035).
    The line the contact normals meet is now a candidate, polished on check's rating, and the
    whole contact's drift counts as attachment: refine must land on the drum's axis. Straight from
    the URDF (joint_3 is its only movable joint: the protocol's draw), 1500 samples."""
    model = ArticulatedModel.from_urdf(real_data / "articulated_dev" / "coffee_machine_102145" / "mobility.urdf")
    sw = Sweeper(model, "joint_3", n_points=1500)
    j = model.joints["joint_3"]
    T = model.link_poses({n: 0.0 for n in model.movable_joints})[j.parent] @ j.T_parent_joint
    o, a = T[:3, 3], T[:3, :3] @ j.axis
    og, ag = perturb(o, a, sw.diag, np.random.default_rng(seed))
    fit = refine_joint(sw, "revolute", og, ag, j.lower, j.upper, RefineOptions(tighten=False))
    ang, d = line_errors(o, a, fit.origin, fit.axis, sw.moving_mesh.vertices)
    print(f"\n{ang:.2f} deg, {d / sw.diag * 100:.2f}% diag; check {fit.rating_before:.2f} -> {fit.rating_after:.2f}; "
          f"{fit.notes[0]}")
    assert fit.rating_after <= fit.rating_before + 1e-9
    assert ang <= MAX_AXIS_DEG and d / sw.diag <= MAX_LINE_DIAG, fit.notes


@pytest.mark.parametrize("folder,name", [("articulated", "stapler_103299"), ("articulated", "microwave_7128"),
                                         ("articulated_dev", "oven_7138"), ("articulated", "refrigerator_11846")])
def test_unrecoverable_urdf_axes_fail_check(real_data, tmp_path, folder, name):
    """Where a URDF axis is excused, sweeping the URDF's own joint fails check the way EXCUSED says."""
    assert main(["import-urdf", str(real_data / folder / name / "mobility.urdf"), "--out",
                 str(tmp_path / name)]) == 0
    p = Project.load(tmp_path / name)
    joints = [j for m, j in EXCUSED if m == name]
    rep = check_project(p, joints=joints, n_points=3000, volume=False)
    assert "tolerances pen 0.5% gap 1% of it" in rep.table()
    assert {r.joint for r in rep.joints} == set(joints)
    for row in rep.joints:
        assert not row.ok, f"{name} {row.joint}: the URDF joint passes check"
        measure = EXCUSED[(name, row.joint)][0]
        if "pen" in measure:
            assert row.pen > 0.005 * rep.diag, (name, row.joint, row.pen / rep.diag)
        if "gap" in measure:
            assert row.gap > 0.01 * rep.diag, (name, row.joint, row.gap / rep.diag)


def _marker_cap(real_data):
    """black_marker split across its axis 3.5 cm from its centre: the cap end and the body; the
    symmetry axis (principal axis of the scan) through the cut."""
    m = trimesh.load(real_data / "scans" / "black_marker" / "textured.obj", force="mesh", process=False)
    m = trimesh.Trimesh(m.vertices, m.faces, process=False)
    c = m.vertices.mean(axis=0)
    a = np.linalg.svd(m.vertices - c, full_matrices=False)[2][0]
    p = c + a * 0.035
    meshes = {"body": trimesh.intersections.slice_mesh_plane(m, -a, p),
              "cap": trimesh.intersections.slice_mesh_plane(m, a, p)}
    j = JointSpec("cap", "continuous", "body", "cap", p, a, None, None)
    sw = Sweeper(build_model(["body", "cap"], [j], meshes, "marker", "test"), "cap", n_points=2000, meshes=meshes)
    return sw, p, a, meshes["cap"]


def test_real_scan_cap_keeps_its_axis(real_data):
    sw, p, a, cap = _marker_cap(real_data)
    e = np.cross(a, [0.0, 0.0, 1.0])
    e /= np.linalg.norm(e)
    # check: about the symmetry axis the cap keeps its contact ring; 3 mm off (the cap's radius is
    # 8.3 mm) it does not, though it always touches the body somewhere
    good = check_line(sw, "cap", "continuous", p, a, 0.0, 2 * np.pi)
    assert good.ok and good.gap < 0.001, good.failures
    drifted = check_line(sw, "cap", "continuous", p + 0.003 * e, a, 0.0, 2 * np.pi)
    assert not drifted.ok and drifted.gap > 0.002
    # refine from the symmetry axis keeps it (0.5 mm), from the drifted one comes back to it
    opt = RefineOptions(tighten=False)
    for start, worst in ((p, 0.0005), (p + 0.003 * e, 0.0005)):
        fit = refine_joint(sw, "continuous", start, a, 0.0, 2 * np.pi, opt)
        ang, dist = line_errors(p, a, fit.origin, fit.axis, cap.vertices)
        assert fit.rating_after <= fit.rating_before + 1e-9
        assert dist < worst and ang < 2.0, (dist, ang, fit.notes)
