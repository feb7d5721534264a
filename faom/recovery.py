"""Joint recovery on models with ground truth: forget the parts and joints, rebuild, compare.

For one articulated model (a URDF, e.g. PartNet-Mobility's ``mobility.urdf``):

1. all visual meshes at joint state 0 are merged into ONE mesh (parts forgotten) and written as
   a "scan"; ``faom init --frame scan`` makes a project of it (PartNet-Mobility models are z up
   in their URDF frame already: the canonical frame keeps those axes, centred on the box);
2. a per-face label file is made by matching each face of the merged mesh to the nearest part
   mesh (:func:`faom.segment.labels_from_part_meshes`) and applied as a ``labels`` step;
3. every joint of the URDF is entered with its type, parent, child and limits, but from a
   perturbed guess (axis tilted 5-10 deg about a random perpendicular, line moved 2-5 % of the
   diagonal perpendicular to the axis: :func:`faom.refine.perturb`);
4. ``faom refine`` runs; each revolute / prismatic joint is compared with the URDF (axis angle,
   and for revolute joints the largest distance between the two axis lines over the child's
   extent, in % of the diagonal). Continuous joints are refined and reported, not required.

A required joint that is not recovered is *excused* when ``check`` fails the URDF's own line, and
*not identifiable* when refine said "ambiguous" (:attr:`faom.refine.LineFit.ambiguous`: check
passes another line farther than 2 deg / 1 % diag from its answer) and check cannot prefer the
URDF's line: it passes both, and rates refine's line no worse than the URDF's (``rating_after <=
truth_rating`` + :data:`RATING_RESOLUTION`, 0.25: check's contact resolution, 0.25 % diag, over
its gap tolerance, 1 %). Where check rates the URDF line better than refine's answer, refine missed it: not
recovered, whatever refine said. ``python -m faom.recovery [DIR ...]`` prints the table for every model folder
(seeds 0, 1, 2), and ``python -m faom.recovery --truth`` check's figures of every URDF joint as it is.
"""

from __future__ import annotations

import logging
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from reart_data.model import ArticulatedModel
from reart_data.transforms import apply, apply_rotation, invert

from .project import JointSpec, Project
from .refine import RefineOptions, line_errors, perturb, refine_project
from .segment import labels_from_part_meshes
from .sweep import CONTACT_DELTA, GAP_TOL
from .templates import template_for_partnet

log = logging.getLogger(__name__)

#: check's resolution in rating units: a sample touches within CONTACT_DELTA (0.25 % diag) of the
#: parent, 0.25 of the gap tolerance; ratings closer than this do not tell two lines apart
RATING_RESOLUTION = CONTACT_DELTA / GAP_TOL

#: Where a joint cannot be recovered, why (filled from measurements; see docs/faom.md).
KNOWN_REASONS = {
    ("stapler_103299", "joint_0"): "URDF axis passes through the model origin, 0.11 units from the body part: "
                                   "sweeping about it the body sinks into the base and loses its contact (check: "
                                   "pen 5.3%, gap 6.7% of the diagonal); mobility_v2.json puts it at the physical "
                                   "hinge",
    ("stapler_103299", "joint_1"): "URDF axis passes through the model origin, 0.22 units from the lid part (check: "
                                   "pen 2.3%, gap 19% diag); no contact-preserving hinge there",
    ("microwave_7128", "joint_0"): "URDF door axis lies 0.6% diag outside the door's side face at mid-thickness: "
                                   "about it the door's hinge edge lifts off the body (check: gap 2.0% diag); the "
                                   "attachment optimum is the door's back hinge corner, ~2-3% diag away",
}


@dataclass
class RecoveryRow:
    model: str
    joint: str
    type: str
    guess_deg: float
    guess_dist: float
    axis_deg: float
    dist: float           # fraction of the diagonal (revolute: line distance; else nan)
    ok: bool
    required: bool
    notes: str
    rating_before: float = float("nan")  # faom check's rating of the guess and of the refined line
    rating_after: float = float("nan")
    truth_failures: str = ""             # what faom check says of the URDF's own line ("" passes)
    truth_pen: float = float("nan")      # check's figures of the URDF's own line, fractions of diag
    truth_gap: float = float("nan")
    seed: int = 0
    ambiguous: str = ""                  # refine's own word that check cannot place this joint ("" it can)
    truth_rating: float = float("nan")   # check's rating of the URDF's own line (<= 1 passes)

    @property
    def not_identifiable(self) -> bool:
        """Not recovered, refine said "ambiguous", and check cannot prefer the URDF's line: it passes
        both lines and rates refine's no worse than the URDF's (to within RATING_RESOLUTION)."""
        return (self.required and not self.ok and bool(self.ambiguous) and not self.truth_failures
                and self.rating_after <= 1.0 and self.rating_after <= self.truth_rating + RATING_RESOLUTION)

    @property
    def excused(self) -> bool:
        """Not recovered, but the URDF's own line fails ``faom check`` (the reason is measured)."""
        return self.required and not self.ok and bool(self.truth_failures)

    @property
    def result(self) -> str:
        if self.ok:
            return "ok"
        if not self.required:
            return "reported"
        if self.excused:
            return "URDF line fails check: " + self.truth_failures + (f" ({self.notes})" if self.notes else "")
        if self.not_identifiable:
            return (f"not identifiable by check: it rates refine's line {self.rating_after:.2f} and the URDF line "
                    f"{self.truth_rating:.2f} (both pass); refine says ambiguous: {self.ambiguous}")
        if self.ambiguous and not self.truth_failures:
            return (f"NOT recovered: check rates the URDF line {self.truth_rating:.2f}, better than refine's "
                    f"{self.rating_after:.2f} (refine said ambiguous: {self.ambiguous})")
        return "NOT recovered: " + self.notes


def merged_scan(model: ArticulatedModel) -> tuple[trimesh.Trimesh, dict[str, trimesh.Trimesh]]:
    """All parts at joint state 0 in the model frame merged into one mesh; and the part meshes."""
    zero = {n: 0.0 for n in model.movable_joints}
    poses = model.link_poses(zero)
    parts = {}
    for n in model.parts:
        ms = [trimesh.Trimesh(apply(poses[n], m.vertices), m.faces, process=False) for m in model.links[n].meshes]
        parts[n] = trimesh.util.concatenate(ms) if len(ms) > 1 else ms[0]
    merged = trimesh.util.concatenate(list(parts.values()))
    return merged, parts


def recover_model(urdf: Path, work: Path, seed: int = 0, opt: RefineOptions | None = None,
                  n_points: int = 4000) -> list[RecoveryRow]:
    """Run the protocol of the module docstring on one URDF; project written under ``work``."""
    from .cli import main as faom_main

    urdf = Path(urdf)
    name = urdf.parent.name
    model = ArticulatedModel.from_urdf(urdf)
    merged, parts = merged_scan(model)
    scan = work / f"{name}_merged.ply"
    merged.export(scan)
    meta = urdf.parent / "meta.json"
    import json

    category = template_for_partnet(json.loads(meta.read_text())["model_cat"]).category
    proj_dir = work / name
    rc = faom_main(["init", str(scan), "--category", category, "--out", str(proj_dir), "--units", "normalised",
                    "--allow-nonmanifold", "--frame", "scan", "--force"])
    if rc != 0:
        raise RuntimeError(f"faom init failed on {scan}")
    p = Project.load(proj_dir)
    # parts: one per URDF part link, semantic from semantics.txt via the template
    t = p.template
    sem = {}
    st = urdf.parent / "semantics.txt"
    for line in st.read_text().splitlines() if st.is_file() else []:
        f = line.split()
        if len(f) >= 3:
            sem[f[0]] = f[2]
    root = model.root if model.root in model.parts else model.child_joints[model.root][0].child
    p.data["parts"] = []
    for n in model.parts:
        try:
            s = t.slot(sem.get(n, "")).semantic
        except Exception:
            s = t.root.semantic if n == root else t.slots[-1].semantic
        p.data["parts"].append({"name": n, "semantic": s})
    p.data["parts"].sort(key=lambda d: d["name"] != root)
    labels = labels_from_part_meshes(p.scan_mesh(), {n: parts[n].copy().apply_transform(invert(p.T_scan_canon))
                                                     for n in parts})
    (proj_dir / "labels").mkdir(exist_ok=True)
    (proj_dir / "labels" / "faces.txt").write_text("\n".join(labels) + "\n")
    p.data["segmentation"] = {"default": root, "steps": [{"op": "labels", "file": "labels/faces.txt"}]}
    # joints: structure and limits from the URDF, lines perturbed, in the canonical frame
    T_canon_model = invert(p.T_scan_canon)
    rng = np.random.default_rng(seed)
    truth = {}
    guesses = {}
    zero = {n: 0.0 for n in model.movable_joints}
    poses = model.link_poses(zero)
    diag = float(np.linalg.norm(merged.extents))
    p.data["joints"] = []
    def part_above(link: str) -> str | None:
        """``link`` or, for a link without geometry fixed below a part (a PartNet ``*_helper``), that part."""
        while link not in model.parts:
            pj = model.parent_joint.get(link)
            if pj is None or pj.type != "fixed":
                return None
            link = pj.parent
        return link

    for j in model.joints.values():
        parent = part_above(j.parent)
        if parent is None or j.child not in model.parts:
            continue
        T = poses[j.parent] @ j.T_parent_joint
        o = apply(T_canon_model, T[:3, 3])
        a = apply_rotation(T_canon_model, T[:3, :3] @ j.axis)
        a /= np.linalg.norm(a)
        truth[j.name] = (o, a)
        if j.type in ("revolute", "prismatic", "continuous"):
            og, ag = perturb(o, a, diag, rng)
        else:
            og, ag = o, a
        guesses[j.name] = (og, ag)
        p.set_joint(JointSpec(j.name, j.type, parent, j.child, og, ag, j.lower, j.upper))
    p.save()
    p = Project.load(proj_dir)
    res = refine_project(p, opt=opt or RefineOptions(tighten=False), n_points=n_points)
    meshes = p.part_meshes()
    from .check import check_line
    from .sweep import Sweeper, subtree

    am = p.articulated(meshes)
    rows = []
    for r in res:
        o, a = truth[r.joint]
        child_pts = np.concatenate([meshes[n].vertices for n in subtree(am, am.joints[r.joint].child)])
        g_ang, g_d = line_errors(o, a, *guesses[r.joint], child_pts)
        ang, d = line_errors(o, a, r.after.origin, r.after.axis, child_pts)
        required = r.type in ("revolute", "prismatic")
        dist = d / diag if r.type != "prismatic" else float("nan")
        ok = ang <= 2.0 and (r.type == "prismatic" or d / diag <= 0.01)
        tsw = Sweeper(am, r.joint, n_points=n_points, meshes=meshes)
        tc = check_line(tsw, r.joint, r.type, o, a, r.before.lower, r.before.upper)
        note = KNOWN_REASONS.get((name, r.joint), "") if not ok else ""
        note = note if ok or note else "; ".join(r.after.notes[:2])
        rows.append(RecoveryRow(name, r.joint, r.type, g_ang, g_d / diag, ang, dist, ok, required,
                                note, r.rating_before, r.rating_after,
                                "; ".join(tc.failures), tc.pen / tsw.diag, tc.gap / tsw.diag, seed,
                                r.after.ambiguous, tc.rating))
    return rows


def table(rows: list[RecoveryRow]) -> str:
    """The per-joint table (markdown). ``check`` is faom check's rating (max of pen / pen tol, gap /
    gap tol; <= 1 passes) of the guess and of the refined line; ``URDF line`` check's figures of the
    URDF's own joint in % of the diagonal."""
    head = ("| model | joint | type | seed | guess (deg / % diag) | axis err deg | line dist % diag | "
            "check guess -> refined | URDF line pen / gap % (check rating) | result |")
    lines = [head, "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        dist = "-" if np.isnan(r.dist) else f"{r.dist * 100:.2f}"
        lines.append(f"| {r.model} | {r.joint} | {r.type} | {r.seed} | {r.guess_deg:.1f} / {r.guess_dist * 100:.1f} | "
                     f"{r.axis_deg:.2f} | {dist} | {r.rating_before:.2f} -> {r.rating_after:.2f} | "
                     f"{r.truth_pen * 100:.2f} / {r.truth_gap * 100:.2f} ({r.truth_rating:.2f}) | {r.result} |")
    return "\n".join(lines)


def truth_check(urdf: Path, n_points: int = 6000) -> list[dict]:
    """``faom check``'s measures (:func:`faom.check.check_line`, default tolerances) of every
    movable joint of a URDF as it is: penetration depth and gap in % of the diagonal."""
    from .check import check_line
    from .sweep import Sweeper

    model = ArticulatedModel.from_urdf(urdf)
    poses = model.link_poses({n: 0.0 for n in model.movable_joints})
    out = []
    for name in model.movable_joints:
        j = model.joints[name]
        T = poses[j.parent] @ j.T_parent_joint
        a = T[:3, :3] @ j.axis
        lo = j.lower if j.lower is not None else 0.0
        hi = j.upper if j.upper is not None else 2 * np.pi
        sw = Sweeper(model, name, n_points=n_points)
        c = check_line(sw, name, j.type, T[:3, 3], a / np.linalg.norm(a), lo, hi)
        out.append({"model": urdf.parent.name, "joint": name, "type": j.type, "range": (lo, hi),
                    "pen": c.pen / sw.diag, "gap": c.gap / sw.diag, "ok": c.ok, "failures": "; ".join(c.failures)})
    return out


def truth_table(rows: list[dict]) -> str:
    lines = ["| model | joint | type | range | pen depth % diag | gap % diag | check |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['model']} | {r['joint']} | {r['type']} | [{r['range'][0]:.3g}, {r['range'][1]:.3g}] | "
                     f"{r['pen'] * 100:.2f} | {r['gap'] * 100:.2f} | {'ok' if r['ok'] else r['failures']} |")
    return "\n".join(lines)


def _model_dirs(roots: list[Path], names: list[str] | None) -> list[Path]:
    out = []
    for root in roots:
        out.extend(sorted(p for p in root.iterdir() if (p / "mobility.urdf").is_file()))
    return [d for d in out if not names or d.name in names]


def main(argv: list[str] | None = None) -> int:
    """``python -m faom.recovery [DIR ...] [--seeds 0,1,2] [--models A,B] [--truth]``: the recovery
    table (exit 1 when a required joint is neither recovered nor excused by its URDF line failing
    check nor not identifiable by check (refine said ambiguous and check rates its line no worse than
    the URDF's), or when refine returned a line check rates worse
    than its guess); ``--truth``: check's
    table of every URDF joint as it is."""
    import argparse
    import os

    ap = argparse.ArgumentParser(prog="python -m faom.recovery")
    real = Path(os.environ.get("REART_REAL_DATA", "../shared/real"))
    ap.add_argument("dirs", nargs="*", type=Path, default=[real / "articulated", real / "articulated_dev"])
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--models", default="", help="comma-separated model folder names (default: all)")
    ap.add_argument("--truth", action="store_true", help="check the URDF joints as they are instead")
    ap.add_argument("--rows", type=Path, default=None,
                    help="also append every row to this file as one JSON object a line (to merge runs)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    dirs = _model_dirs(args.dirs, [m for m in args.models.split(",") if m])
    if args.truth:
        rows = []
        for d in dirs:
            rows.extend(truth_check(d / "mobility.urdf"))
            print(truth_table([r for r in rows if r["model"] == d.name]).split("\n", 2)[-1], flush=True)
        print(truth_table(rows))
        return 0
    rows, errors = [], []
    seeds = [int(s) for s in args.seeds.split(",") if s]
    with tempfile.TemporaryDirectory() as tmp:
        for d in dirs:
            for seed in seeds:
                try:
                    got = recover_model(d / "mobility.urdf", Path(tmp), seed=seed)
                except Exception as err:  # one line per model that cannot run, the others go on
                    errors.append(f"{d.name} seed {seed}: {type(err).__name__}: {err}")
                    print(f"| {d.name} | - | - | {seed} | ERROR: {errors[-1]} |", flush=True)
                    continue
                rows.extend(got)
                print(table(got).split("\n", 2)[-1], flush=True)
                if args.rows is not None:
                    import json

                    with args.rows.open("a") as f:
                        for r in got:
                            f.write(json.dumps({**r.__dict__, "result": r.result}, default=float) + "\n")
    print(table(rows))
    worse = [r for r in rows if r.rating_after > r.rating_before + 1e-9]
    failed = [r for r in rows if r.required and not r.ok and not r.excused and not r.not_identifiable]
    req = [r for r in rows if r.required]
    print(f"required joint runs: {len(req)}; recovered {sum(r.ok for r in req)}; excused (URDF line fails check) "
          f"{sum(r.excused for r in req)}; not identifiable (refine says ambiguous, and check rates its line no "
          f"worse than the URDF's, both passing) {sum(r.not_identifiable for r in req)}; not recovered {len(failed)}")
    print(f"refine runs rated worse by check after refine than before: {len(worse)} of {len(rows)}")
    for e in errors:
        print(f"not run: {e}")
    return 1 if worse or failed or errors else 0


if __name__ == "__main__":
    sys.exit(main())
