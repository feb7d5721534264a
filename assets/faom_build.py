"""One bundled model through FAOM, as an annotator would build it from a scan.

``build_with_faom(spec, model_dir, work_dir, rng)`` writes the exported URDF package of one
procedural model into ``model_dir`` and returns its build record: the segmentation steps and
their check against the truth, FAOM's joint proposals, the deliberately imperfect first guess,
the check (sweep) before and after refine, and the joint errors before and after refine.

Frames. The scan is written in the MODEL frame of ``assets/shapes.py`` (metres, z up, x to the
front), which is therefore the project's *scan frame*; FAOM proposes the canonical frame
(``T_scan_canon``); every step and joint given to FAOM is converted into it here.
"""

from __future__ import annotations

import importlib.util
import logging
from pathlib import Path

import numpy as np
import trimesh
from make_assets import perturbed_guess, scan_mesh
from shapes import GAP, JointSpec, ModelSpec

from reart_data.io import atomic_folder
from reart_data.transforms import apply, invert

log = logging.getLogger("make_assets")

FAOM_MODULES = ("faom.project", "faom.segment", "faom.sweep", "faom.joints", "faom.refine", "faom.urdf_io")

# The annotator's first guess: each axis tilted by 3-6 degrees, a hinge line moved 3-6 mm.
GUESS_TILT_DEG = (3.0, 6.0)
GUESS_SHIFT_M = (0.003, 0.006)
MAX_ROUNDS = 3

# Template semantics of our parts, in ``spec.parts`` order (drawers: one "drawer" per drawer).
SEMANTICS = {"box": ("base", "lid"), "stapler": ("base", "arm"), "cutter": ("base", "blade"),
             "drawer": ("base", "drawer"), "scissors": ("blade", "blade_b")}


def faom_available() -> bool:
    """Whether the FAOM modules this build uses are there (FAOM is being written alongside)."""
    try:
        return all(importlib.util.find_spec(m) is not None for m in FAOM_MODULES)
    except ImportError:
        return False


def project_parts(spec: ModelSpec) -> list[dict]:
    """The annotation's parts: our link names with their template semantics."""
    sem = SEMANTICS[spec.category]
    return [{"name": name, "semantic": sem[min(k, len(sem) - 1)]} for k, name in enumerate(spec.parts)]


def segmentation_steps(spec: ModelSpec) -> tuple[str, list[dict]]:
    """(default part, steps) in the MODEL frame: what the annotator does on the scan.

    box: a cut plane just above the walls gives the lid (it cuts through the hinge knuckles and
    pin: exact face splitting), then a component seed on the lid and one on the base claim what
    the plane cut through; scissors: a cut plane between the two blades' layers, then a seed on
    the lower blade (its pivot pin crosses the plane); stapler, cutter, drawer: a component seed
    clicked on each moving part."""
    names = list(spec.parts)
    p = spec.params
    if spec.category == "box":
        lid, base = spec.parts[names[1]].vertices, spec.parts[names[0]].vertices
        steps = [{"op": "plane", "part": names[1], "origin": [0.0, 0.0, p["H"] + GAP / 2],
                  "normal": [0.0, 0.0, 1.0]},
                 {"op": "components", "part": names[1], "seeds": [lid[np.argmax(lid[:, 2])].tolist()]},
                 {"op": "components", "part": names[0], "seeds": [base[np.argmin(base[:, 2])].tolist()]}]
        return names[0], steps
    if spec.category == "scissors":  # the plane cuts the pin (of the lower blade): a seed takes it back
        low = spec.parts[names[0]].vertices
        return names[0], [{"op": "plane", "part": names[1], "origin": [0.0, 0.0, p["layer_z"]],
                           "normal": [0.0, 0.0, 1.0]},
                          {"op": "components", "part": names[0], "seeds": [low[np.argmin(low[:, 2])].tolist()]}]
    steps = []
    for name in names[1:]:  # click on the most forward-up point of the moving part
        v = spec.parts[name].vertices
        seed = v[np.argmax(v @ np.array([1.0, 0.0, 0.6]))]
        steps.append({"op": "components", "part": name, "seeds": [[float(x) for x in seed]]})
    return names[0], steps


def steps_to_canonical(steps: list[dict], T_scan_canon: np.ndarray) -> list[dict]:
    """Model/scan-frame step geometry -> the project's canonical frame."""
    T = invert(T_scan_canon)
    R = T[:3, :3]
    out = []
    for st in steps:
        st = dict(st)
        if st["op"] == "plane":
            st["origin"] = apply(T, st["origin"]).tolist()
            st["normal"] = (R @ np.asarray(st["normal"])).tolist()
        elif st["op"] == "box":
            st["center"] = apply(T, st["center"]).tolist()
            if not np.allclose(np.abs(R), np.eye(3), atol=1e-9):
                raise ValueError("box steps need a canonical frame aligned with the scan's axes")
        elif st["op"] == "components":
            st["seeds"] = apply(T, np.asarray(st["seeds"])).tolist()
        out.append(st)
    return out


def joint_to_canonical(j: JointSpec, T_scan_canon: np.ndarray) -> dict:
    """A MODEL-frame joint as a FAOM annotation joint (canonical frame)."""
    T = invert(T_scan_canon)
    d = {"name": j.name, "type": j.type, "parent": j.parent, "child": j.child,
         "origin": [float(f"{v:.9g}") for v in apply(T, j.origin)],
         "axis": [float(f"{v:.9g}") for v in T[:3, :3] @ j.axis], "limits": [float(j.lower), float(j.upper)]}
    return d


def check_segmentation(seg, truth: np.ndarray, names: list[str]) -> dict:
    """Every face of the cut mesh must carry the true part of the scan face it came from."""
    want = truth[seg.mesh.origin]
    got = np.asarray(seg.mesh.labels)
    index = [seg.parts.index(n) for n in names]
    want = np.asarray(index)[want]
    wrong = int((want != got).sum())
    return {"faces_in": int(len(truth)), "faces_out": int(len(got)), "split_faces": int(len(got) - len(truth)),
            "wrong_faces": wrong}


def _write_scan(scan: trimesh.Trimesh, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(scan.export(file_type="ply", encoding="binary"))


def init_project(scan_path: Path, project_dir: Path, spec: ModelSpec) -> tuple[object, str]:
    """``faom init`` on the scan: (the Project, how it was made). While FAOM has no ``init``
    function, the project is written here the way ``faom init`` documents it (scan copied into
    ``scan/``, canonical frame at the scan's box centre, axes as scanned), through FAOM's own
    validation and writer."""
    import shutil

    from faom import project as fp

    init = None
    for mod, fn in (("faom.init", "init_project"), ("faom.project", "init_project"), ("faom.init", "init")):
        try:
            init = getattr(importlib.import_module(mod), fn)
            break
        except (ImportError, AttributeError):
            continue
    if init is not None:
        return init(scan_path, project_dir, category=spec.category, name=spec.model_id), f"{mod}.{fn}"
    from faom.meshio import load_scan
    from faom.templates import get_template

    mesh, _info = load_scan(scan_path, template=get_template(spec.category))
    lo, hi = mesh.bounds
    with atomic_folder(project_dir) as tmp:
        (tmp / "scan").mkdir()
        shutil.copyfile(scan_path, tmp / "scan" / scan_path.name)
        data = {"faom": 1, "name": spec.model_id, "category": spec.category, "units": "m",
                "source": {"scan": f"scan/{scan_path.name}"},
                "frame": {"origin": ((lo + hi) / 2).tolist(), "x_axis": [1.0, 0.0, 0.0], "z_axis": [0.0, 0.0, 1.0]},
                "parts": [{"name": n, "semantic": SEMANTICS[spec.category][0]} for n in list(spec.parts)[:1]],
                "joints": []}
        data = fp.validate(data, tmp / fp.ANNOTATION, tmp)
        (tmp / fp.ANNOTATION).write_text(fp.dump_yaml(data))
    return fp.Project.load(project_dir), "stand-in for faom init (faom has no init function yet)"


def sweep_check(model, joint_names: list[str]) -> dict:
    """FAOM's check of each joint: its sweep's penetration depth and gaps as fractions of the
    diagonal, and whether they pass FAOM's tolerances (``faom.sweep.PEN_TOL``, ``GAP_TOL``)."""
    from faom.sweep import GAP_TOL, PEN_TOL, Sweeper

    out = {}
    for name in joint_names:
        r = Sweeper(model, name).run(n_steps=16)
        pen, gap, ends = r.max_pen / r.diag, r.max_gap / r.diag, r.max_gap_ends / r.diag
        out[name] = {"pen": round(pen, 6), "gap": round(gap, 6), "gap_ends": round(ends, 6),
                     "passes": bool(pen <= PEN_TOL and max(gap, ends) <= GAP_TOL)}
    return out


def _errors(truth: list[JointSpec], joints: list, T_scan_canon: np.ndarray, meshes: dict) -> list[dict]:
    """Per joint: axis angle (deg) and the largest distance between the axis lines over the
    child's extent (metres; 0 for prismatic joints), FAOM's ``line_errors``."""
    from faom.refine import line_errors

    T = invert(T_scan_canon)
    out = []
    for t, j in zip(truth, joints, strict=True):
        o_ref, a_ref = apply(T, t.origin), T[:3, :3] @ t.axis
        ang, dist = line_errors(o_ref, a_ref, np.asarray(j.origin), np.asarray(j.axis), meshes[t.child].vertices)
        out.append({"joint": t.name, "axis_deg": round(ang, 4),
                    "offset_m": round(dist, 6) if t.type == "revolute" else 0.0})
    return out


def build_with_faom(spec: ModelSpec, model_dir: Path, work_dir: Path, rng: np.random.Generator) -> dict:
    """Scan -> FAOM project -> segmentation -> joints -> check -> refine -> export (module doc)."""
    work_dir.mkdir(parents=True, exist_ok=True)
    scan, truth = scan_mesh(spec, rng)
    if not faom_available():
        raise RuntimeError(f"FAOM is not importable (needs {', '.join(FAOM_MODULES)}): the models are built "
                           "through it")
    from faom.joints import hinge_from_contact, propose_slide
    from faom.project import JointSpec as FJoint
    from faom.project import Project
    from faom.refine import refine_joint
    from faom.sweep import Sweeper
    from faom.urdf_io import export_package

    rec: dict = {"id": spec.model_id, "category": spec.category,
                 "urdf": f"{spec.category}/{spec.model_id}/model.urdf", "built_with": "faom"}
    scan_path = work_dir / "scan.ply"
    _write_scan(scan, scan_path)
    # 1. init
    proj, how = init_project(scan_path, work_dir / "project", spec)
    T = proj.T_scan_canon
    rec["init"] = {"how": how, "frame": proj.data["frame"]}
    # 2. segmentation
    default, steps = segmentation_steps(spec)
    proj.data["parts"] = project_parts(spec)
    proj.data["segmentation"] = {"default": default, "steps": steps_to_canonical(steps, T)}
    proj.save()
    proj = Project.load(proj.dir)
    seg = proj.segmentation()
    rec["segmentation"] = {"steps": [s["op"] for s in steps], **check_segmentation(seg, truth, list(spec.parts))}
    if rec["segmentation"]["wrong_faces"]:
        raise RuntimeError(f"{spec.model_id}: segmentation puts {rec['segmentation']['wrong_faces']} faces in the "
                           "wrong part")
    meshes = proj.part_meshes()
    # 3. joints: FAOM's proposals (recorded), then the annotator's imperfect first guess, drawn
    #    (fixed seed) until FAOM's check rejects it, so refine has real work to do.
    true_c = [joint_to_canonical(j, T) for j in spec.joints]
    names = [j["name"] for j in true_c]
    proj.data["joints"] = true_c  # (only to build the sweepers of the proposals: the line is not used)
    proj.save()
    model = Project.load(proj.dir).articulated(meshes)
    proposals = []
    for j in Project.load(proj.dir).joints:
        sw = Sweeper(model, j.name)
        if j.type == "revolute":
            p = hinge_from_contact(sw.points, sw.d0_parent, sw.diag)
            proposals.append(None if p is None else FJoint(j.name, j.type, j.parent, j.child, p[0], p[1]))
        else:
            a, _ = propose_slide(sw.moving_mesh, sw.parent_mesh, sw.points, sw.d0_parent, sw.diag)
            proposals.append(FJoint(j.name, j.type, j.parent, j.child, j.origin, a))
    known = [p or FJoint(t["name"], t["type"], t["parent"], t["child"], [0, 0, 0], [1, 0, 0])
             for p, t in zip(proposals, true_c, strict=True)]
    rec["proposals"] = [None if p is None else e
                        for p, e in zip(proposals, _errors(spec.joints, known, T, meshes), strict=True)]
    # 4. the loop of the paper: guess -> check -> refine -> check; where the refined joint still
    #    fails the check (the annotator sees it in the animation) the joint is clicked again.
    rec["rounds"] = []
    final: dict[str, FJoint] = {}
    for _round in range(MAX_ROUNDS):
        todo = [k for k, n in enumerate(names) if n not in final]
        if not todo:
            break
        guess, tries = {}, 0
        for k in todo:  # a first guess that FAOM's check rejects (fixed seed)
            passes = True
            while passes and tries < 20 * len(todo):
                g = joint_to_canonical(perturbed_guess(spec, rng, GUESS_TILT_DEG, GUESS_SHIFT_M)[k], T)
                proj.data["joints"] = [g if x["name"] == g["name"] else x for x in true_c]
                proj.save()
                passes = sweep_check(Project.load(proj.dir).articulated(meshes), [g["name"]])[g["name"]]["passes"]
                tries += 1
            guess[names[k]] = g
        proj.data["joints"] = [guess.get(t["name"]) or final[t["name"]].to_dict() for t in true_c]
        proj.save()
        proj = Project.load(proj.dir)
        model = proj.articulated(meshes)
        todo_names = [names[k] for k in todo]
        rnd = {"joints": todo_names, "tries": tries,
               "guess_error": [e for e in _errors(spec.joints, proj.joints, T, meshes) if e["joint"] in guess],
               "guess_check": sweep_check(model, todo_names)}
        refined, notes = {}, {}
        for j in proj.joints:
            if j.name not in guess:
                continue
            fit = refine_joint(Sweeper(model, j.name), j.type, j.origin, j.axis, j.lower, j.upper)
            refined[j.name] = FJoint(j.name, j.type, j.parent, j.child, fit.origin,
                                     fit.axis / np.linalg.norm(fit.axis), fit.lower, fit.upper)
            notes[j.name] = fit.notes
            proj.set_joint(refined[j.name])
        proj.save()
        proj = Project.load(proj.dir)
        model = proj.articulated(meshes)
        rnd["refined_error"] = [e for e in _errors(spec.joints, proj.joints, T, meshes) if e["joint"] in guess]
        rnd["refined_check"] = sweep_check(model, todo_names)
        rnd["refined_limits"] = {n: [round(float(refined[n].lower), 6), round(float(refined[n].upper), 6)]
                                 for n in todo_names}
        rnd["notes"] = notes
        rec["rounds"].append(rnd)
        for n in todo_names:
            if rnd["refined_check"][n]["passes"]:
                final[n] = refined[n]
    missing = [n for n in names if n not in final]
    if missing:
        raise RuntimeError(f"{spec.model_id}: FAOM's check still fails after refine for {missing} "
                           f"({MAX_ROUNDS} rounds): {rec['rounds'][-1]}")
    proj.data["joints"] = [final[n].to_dict() for n in names]
    proj.save()
    proj = Project.load(proj.dir)
    model = proj.articulated(meshes)
    rec["final"] = {"error": _errors(spec.joints, proj.joints, T, meshes), "check": sweep_check(model, names),
                    "limits": {j.name: [round(float(j.lower), 6), round(float(j.upper), 6)] for j in proj.joints}}
    # 5. export
    # (FAOM's own reload check, verify=True, currently fails inside yourdfpy's get_transform;
    #  the package is reloaded and compared here instead, with reart_data)
    rep = export_package(proj, model_dir, force=True, verify=False)
    rec["export"] = {"links": rep.links, "collision_pieces": rep.collision_pieces,
                     "masses_kg": {k: round(v, 6) for k, v in rep.masses.items()},
                     "roundtrip_error": roundtrip_error(model_dir / "model.urdf", model, rep.links)}
    return rec


def roundtrip_error(urdf: Path, model, links: dict[str, str]) -> float:
    """Largest difference (metres / rotation-matrix entries) between the exported URDF's link
    poses (reart_data) and the project's, at rest and at the limits."""
    from reart_data.model import ArticulatedModel

    ours = ArticulatedModel.from_urdf(urdf)
    worst = 0.0
    for f in (0.0, 0.5, 1.0):
        q = {n: model.joints[n].lower + f * (model.joints[n].upper - model.joints[n].lower)
             for n in model.movable_joints}
        ref = model.link_poses(q)
        got = ours.link_poses(q)
        for part, link in links.items():
            worst = max(worst, float(np.abs(got[link] - ref[part]).max()))
    if worst > 1e-6:
        raise RuntimeError(f"{urdf}: exported kinematics differ from the project's by {worst:.3g}")
    return worst
