"""Joint recovery on the PartNet-Mobility models: merged into one mesh, parts restored from a
per-face label file, every joint started from a perturbed guess, refined, compared with the URDF.

Required: every revolute and prismatic joint within 2 deg (axis) and, for revolute joints,
within 1 % of the diagonal (largest distance between the two axis lines over the child's
extent). Continuous joints are reported. The joints listed in faom.recovery.KNOWN_REASONS are
those whose URDF axis is not where the parts can turn about; for them the test asserts what the
reason says: `faom check` on the imported URDF itself fails with the stated gap / penetration.
"""

from __future__ import annotations

import pytest

from faom.check import check_project
from faom.cli import main
from faom.project import Project
from faom.recovery import KNOWN_REASONS, recover_model, table

MODELS = ["box_100676", "eyeglasses_101287", "laptop_10040", "microwave_7128", "refrigerator_11846",
          "stapler_103299", "storagefurniture_46236", "table_drawers_32052", "trashcan_102209"]


@pytest.mark.parametrize("name", MODELS)
def test_recover_joints(real_data, tmp_path, name):
    rows = recover_model(real_data / "articulated" / name / "mobility.urdf", tmp_path, seed=0)
    print("\n" + table(rows))
    assert rows, "no joints"
    for r in rows:
        assert r.guess_deg >= 5.0 - 1e-6  # the guess really was off
        if not r.required:
            continue
        if (name, r.joint) in KNOWN_REASONS:
            assert not r.ok, f"{name} {r.joint} is recovered now: drop it from KNOWN_REASONS"
            continue
        assert r.ok, f"{name} {r.joint}: axis {r.axis_deg:.2f} deg, line {r.dist * 100:.2f}% diag"


@pytest.mark.parametrize("name", sorted({m for m, _ in KNOWN_REASONS}))
def test_unrecoverable_urdf_axes_fail_check(real_data, tmp_path, name, capsys):
    """Where a URDF axis is not recovered, sweeping the URDF's own joint shows why."""
    assert main(["import-urdf", str(real_data / "articulated" / name / "mobility.urdf"), "--out",
                 str(tmp_path / name)]) == 0
    p = Project.load(tmp_path / name)
    joints = [j for m, j in KNOWN_REASONS if m == name]
    rep = check_project(p, joints=joints, n_points=3000, volume=False, pen_tol=0.004, gap_tol=0.008)
    assert "tolerances pen 0.4% gap 0.8% of it" in rep.table()  # the tolerances used, not the defaults
    for row in rep.joints:
        assert not row.ok, f"{name} {row.joint}: the URDF joint passes check"
        if name == "microwave_7128":
            assert row.gap > 0.01 * rep.diag  # the door comes away from the body
        else:
            assert row.pen > 0.05 * rep.diag or row.gap > 0.02 * rep.diag
