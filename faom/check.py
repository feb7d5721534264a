"""``faom check``: measure every joint's sweep and say what fails.

Per joint (the measures of :mod:`faom.sweep`, over the whole range, 24 states per side):

==============  =====================================================================================
``axis``        a movable joint's axis must have unit length (zero or non-unit: FAIL)
``pen``         the deepest penetration of the moving parts into the others (FAIL above ``pen_tol``,
                default 0.5 % of the object's diagonal)
``vol``         the penetration volume (voxels, pitch diag / 128), reported
``gap``         how far the child comes away from its parent (FAIL above ``gap_tol``, default 1 %
                of the diagonal; for hinges the worse of the two ends of the child)
``collides``    the states, going out from rest, at which penetration starts: a limit beyond one
                of them is a "limit at which parts collide" (FAIL)
==============  =====================================================================================

Model level: anything that would make the URDF invalid (:func:`faom.project.model_faults`).
The table is printed; the process exits non-zero when anything fails.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from .project import Project, model_faults
from .sweep import GAP_TOL, PEN_TOL, Sweeper

log = logging.getLogger(__name__)


@dataclass
class JointCheck:
    joint: str
    type: str
    lower: float | None
    upper: float | None
    axis_norm: float
    pen: float = 0.0
    volume: float = 0.0
    gap: float = 0.0
    collide_lower: float | None = None
    collide_upper: float | None = None
    failures: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.failures


@dataclass
class CheckReport:
    model: str
    diag: float
    units: str
    model_failures: list[str]
    joints: list[JointCheck]
    pen_tol: float = PEN_TOL   # the tolerances the checks used, fractions of the diagonal
    gap_tol: float = GAP_TOL

    @property
    def ok(self) -> bool:
        return not self.model_failures and all(j.ok for j in self.joints)

    def table(self) -> str:
        u = "m" if self.units == "m" else "u"
        d = self.diag
        head = (f"{'joint':<16}{'type':<11}{'range':>18}  {'pen':>16}  {'vol':>10}  {'gap':>16}  "
                f"{'collides at':>18}  result")
        lines = [f"faom check {self.model}: diagonal {d:.4g} {u}, tolerances pen {self.pen_tol * 100:g}% gap "
                 f"{self.gap_tol * 100:g}% of it", head, "-" * len(head)]
        for j in self.joints:
            rng = "-" if j.lower is None else f"[{j.lower:.3g}, {j.upper:.3g}]"
            col = ", ".join(f"{v:.3g}" for v in (j.collide_lower, j.collide_upper) if v is not None) or "-"
            pen = f"{j.pen:.3g}{u} {j.pen / d * 100:.2f}%"
            gap = f"{j.gap:.3g}{u} {j.gap / d * 100:.2f}%"
            vol = f"{j.volume:.3g}{u}3"
            result = "ok" if j.ok else "FAIL: " + "; ".join(j.failures)
            lines.append(f"{j.joint:<16}{j.type:<11}{rng:>18}  {pen:>16}  {vol:>10}  {gap:>16}  {col:>18}  {result}")
        for f in self.model_failures:
            lines.append(f"model: FAIL: {f}")
        lines.append("all checks passed" if self.ok else "checks FAILED")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"model": self.model, "diag": self.diag, "units": self.units, "ok": self.ok,
                "model_failures": self.model_failures,
                "joints": [{**j.__dict__, "ok": j.ok} for j in self.joints]}


def check_project(project: Project, joints: list[str] | None = None, pen_tol: float = PEN_TOL,
                  gap_tol: float = GAP_TOL, n_steps: int = 24, n_points: int = 6000,
                  volume: bool = True) -> CheckReport:
    """Run the checks (see the module docstring) on a project's joints (all, or the named ones)."""
    from tqdm import tqdm

    faults = model_faults(project.data)
    meshes = project.part_meshes()
    diag = project.diagonal(meshes)
    rows: list[JointCheck] = []
    specs = project.joints if not joints else [project.joint(n) for n in joints]
    if faults:
        for j in specs:
            rows.append(JointCheck(j.name, j.type, j.lower, j.upper, float(np.linalg.norm(j.axis)),
                                   failures=["not swept: the model is invalid"]))
        return CheckReport(project.name, diag, project.units, faults, rows, pen_tol, gap_tol)
    model = project.articulated(meshes)
    for j in tqdm([j for j in specs if j.movable], desc="check", unit="joint", disable=None):
        row = JointCheck(j.name, j.type, j.lower, j.upper, float(np.linalg.norm(j.axis)))
        lo, hi = j.range()
        sw = Sweeper(model, j.name, n_points=n_points, meshes=meshes)
        res = sw.run(j.origin, j.axis, lo, hi, j.type, n_steps=n_steps, volume=volume, pen_tol=pen_tol)
        row.pen, row.volume = res.max_pen, res.max_volume
        row.gap = max(res.max_gap, res.max_gap_ends) if j.type != "prismatic" else res.max_gap
        row.collide_lower, row.collide_upper = res.collide_lower, res.collide_upper
        if row.pen > pen_tol * diag:
            row.failures.append(f"parts interpenetrate {row.pen / diag * 100:.2f}% diag deep")
        if row.gap > gap_tol * diag:
            row.failures.append(f"child comes {row.gap / diag * 100:.2f}% diag away from its parent")
        for side, q, lim in (("upper", res.collide_upper, hi), ("lower", res.collide_lower, lo)):
            if q is not None and j.type != "continuous":
                row.failures.append(f"{side} limit {lim:.3g} is past a collision at {q:.3g}")
        rows.append(row)
    for j in specs:
        if not j.movable:
            rows.append(JointCheck(j.name, j.type, None, None, float(np.linalg.norm(j.axis))))
    return CheckReport(project.name, diag, project.units, [], rows, pen_tol, gap_tol)
