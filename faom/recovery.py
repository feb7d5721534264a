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

``python -m faom.recovery ARTICULATED_DIR`` prints the table for every model folder.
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
from .templates import template_for_partnet

log = logging.getLogger(__name__)

#: Where a joint cannot be recovered, why (filled from measurements; see docs/faom.md).
KNOWN_REASONS = {
    ("stapler_103299", "joint_0"): "URDF axis passes through the model origin, 0.11 units from the body part: "
                                   "sweeping about it the body detaches and sinks into the base (check: pen 21%, "
                                   "gap 3% of the diagonal); mobility_v2.json puts it at the physical hinge",
    ("stapler_103299", "joint_1"): "URDF axis passes through the model origin, 0.22 units from the lid part (check: "
                                   "pen 20%, gap 10% diag); no contact-preserving hinge there",
    ("microwave_7128", "joint_0"): "URDF door axis lies 0.6% diag outside the door's side face at mid-thickness: "
                                   "about it the door's hinge edge lifts 1.4% diag off the body (check: gap); the "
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
    for j in model.joints.values():
        if j.parent not in model.parts:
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
        p.set_joint(JointSpec(j.name, j.type, j.parent, j.child, og, ag, j.lower, j.upper))
    p.save()
    p = Project.load(proj_dir)
    res = refine_project(p, opt=opt or RefineOptions(tighten=False), n_points=n_points)
    meshes = p.part_meshes()
    from .sweep import subtree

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
        note = KNOWN_REASONS.get((name, r.joint), "") if not ok else ""
        rows.append(RecoveryRow(name, r.joint, r.type, g_ang, g_d / diag, ang, dist, ok, required,
                                note or "; ".join(r.after.notes[:2])))
    return rows


def table(rows: list[RecoveryRow]) -> str:
    head = "| model | joint | type | guess (deg / % diag) | axis err deg | line dist % diag | result |"
    lines = [head, "|---|---|---|---|---|---|---|"]
    for r in rows:
        dist = "-" if np.isnan(r.dist) else f"{r.dist * 100:.2f}"
        res = "ok" if r.ok else ("reported" if not r.required else "NOT recovered: " + r.notes)
        lines.append(f"| {r.model} | {r.joint} | {r.type} | {r.guess_deg:.1f} / {r.guess_dist * 100:.1f} | "
                     f"{r.axis_deg:.2f} | {dist} | {res} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = argv if argv is not None else sys.argv[1:]
    logging.basicConfig(level=logging.WARNING)
    root = Path(argv[0]) if argv else Path("../shared/real/articulated")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for d in sorted(p for p in root.iterdir() if (p / "mobility.urdf").is_file()):
            rows.extend(recover_model(d / "mobility.urdf", Path(tmp)))
            print(table([r for r in rows if r.model == d.name]).split("\n", 2)[-1], flush=True)
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
