"""URDF in and out: import an existing URDF into a project, export a project as a URDF package.

Import (:func:`import_urdf`) reads the URDF through :class:`reart_data.model.ArticulatedModel`
(which refuses invalid files: a link declared twice, a child with two parents, a cycle, ...),
bakes every part's visual meshes into the model frame at joint state 0, and writes a project
whose joints are lines in that frame. A PartNet-Mobility folder (``meta.json``,
``semantics.txt``) gives the category and the part semantics; the project is in ``normalised``
units. A geometry-less root link joined by a fixed joint (PartNet's ``base``) is dropped and
its child becomes the root; other geometry-less links are refused.

Export (:func:`export_package`) writes, into a temporary folder renamed into place at the end::

    PKG/model.urdf           links in template part order, named base_link / link1 / ...
    PKG/meshes/<link>/<link>.obj (+ .mtl + texture)   visual mesh in the link frame
    PKG/collision/<link>_<k>.obj                        convex pieces (reart_data.collision)
    PKG/meta.json            category, parts, joints, NOCS norms (urdf_metas.json fields)

The URDF and OBJ files are written by ``reart_data.urdf_write``; the convex pieces are
``reart_data.collision``'s refitted CoACD decomposition (cached), the pieces SAMERT simulates with.

Link frames: the root's is the canonical frame; every other link's is parallel to it with its
origin on its joint axis (the joint origin). Inertials: uniform density (default 500 kg/m^3)
over the part's volume (the mesh's if watertight, else the union of its convex pieces), mass,
centre of mass and inertia tensor from the convex pieces. Export then reloads the package with
reart_data, yourdfpy and pybullet and refuses it if their link poses disagree with the project's
at a set of joint states.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from reart_data.collision import DecompositionParams, merged_mesh
from reart_data.collision import convex_pieces as _convex_pieces
from reart_data.errors import InputError
from reart_data.io import atomic_folder, atomic_write_text
from reart_data.model import ArticulatedModel, Joint, check_structure
from reart_data.nocs import NocsNorm
from reart_data.transforms import make_T, rotation_angle
from reart_data.urdf_write import UrdfInertial, UrdfLink, urdf_text, write_obj

from .project import ANNOTATION, JointSpec, Project, build_model, dump_yaml, validate
from .templates import (
    Template,
    export_link_names,
    get_template,
    part_order,
    structure_faults,
    template_for_partnet,
)

log = logging.getLogger(__name__)

DEFAULT_DENSITY = 500.0  # kg / m^3


# ------------------------------------------------------------------------------------------ import


def _partnet_info(urdf: Path) -> tuple[str | None, dict[str, str]]:
    meta = urdf.parent / "meta.json"
    cat = None
    if meta.is_file():
        try:
            cat = json.loads(meta.read_text()).get("model_cat")
        except (json.JSONDecodeError, OSError):
            log.warning("%s: unreadable meta.json", meta)
    sem = {}
    st = urdf.parent / "semantics.txt"
    if st.is_file():
        for line in st.read_text().splitlines():
            parts = line.split()
            if len(parts) >= 3:
                sem[parts[0]] = parts[2]
    return cat, sem


def import_urdf(urdf: str | Path, out: str | Path, category: str | None = None, force: bool = False,
                units: str | None = None) -> Project:
    """Write a project for an existing URDF (see the module docstring); return it."""
    urdf = Path(urdf)
    if not urdf.is_file():
        raise InputError("URDF file does not exist", urdf)
    model = ArticulatedModel.from_urdf(urdf)
    pn_cat, pn_sem = _partnet_info(urdf)
    if category:
        template = get_template(category)
    elif pn_cat:
        template = template_for_partnet(pn_cat)
    else:
        raise InputError("no category: pass --category (templates: see `faom templates`)", urdf)
    for j in model.joints.values():
        if j.mimic is not None:
            raise InputError(f"joint {j.name!r} is a mimic joint; faom projects do not model mimic joints", urdf)
    zero = {n: 0.0 for n in model.movable_joints}
    poses = model.link_poses(zero)
    parts = list(model.parts)
    root = model.root
    drop = set()
    if root not in parts:
        kids = model.child_joints[root]
        if len(kids) == 1 and kids[0].type == "fixed":
            drop.add(root)
        else:
            raise InputError(f"the root link {root!r} has no geometry and is not joined by one fixed joint to "
                             "the rest; faom needs every link to be a part", urdf)
    empty = [n for n in model.links if n not in parts and n not in drop]
    if empty:
        raise InputError(f"link(s) {', '.join(map(repr, empty))} have no visual geometry; faom needs every link "
                         "to be a part", urdf)
    joints = []
    for j in model.joints.values():
        if j.parent in drop:
            continue
        T = poses[j.parent] @ j.T_parent_joint
        axis = T[:3, :3] @ j.axis
        axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 0 else np.array([1.0, 0, 0])
        joints.append(JointSpec(j.name, j.type, j.parent, j.child, T[:3, 3], axis, j.lower, j.upper))
    # semantics
    sem = {}
    for n in parts:
        cand = pn_sem.get(n)
        if cand is not None:
            try:
                template.slot(cand)
                sem[n] = template.slot(cand).semantic
                continue
            except InputError:
                log.warning("%s: link %s semantic %r is not a %s part; guessing", urdf, n, cand, template.category)
        sem[n] = _guess_semantic(template, n, joints, n == _new_root(model, drop))
    out = _free(Path(out), force)
    with atomic_folder(out) as tmp:
        (tmp / "parts").mkdir()
        src = {}
        for n in parts:
            meshes = [m.copy().apply_transform(poses[n]) for m in model.links[n].meshes]
            mesh = meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)
            rel = write_obj(mesh, tmp / "parts" / n / f"{n}.obj", appearance=True)
            src[n] = str(rel.relative_to(tmp))
        ordered = [n for n in parts]
        data = {
            "faom": 1, "name": urdf.parent.name if urdf.stem == "mobility" else urdf.stem,
            "category": template.category,
            "units": units or ("normalised" if pn_cat else "m"),
            "source": {"parts": src},
            "frame": {"origin": [0.0, 0.0, 0.0], "x_axis": [1.0, 0.0, 0.0], "z_axis": [0.0, 0.0, 1.0]},
            "parts": [{"name": n, "semantic": sem[n]} for n in ordered],
            "joints": [j.to_dict() for j in joints],
            "notes": f"imported from {urdf}",
        }
        data = validate(data, tmp / ANNOTATION, tmp)
        atomic_write_text(tmp / ANNOTATION, dump_yaml(data))
    return Project.load(out)


def _free(out: Path, force: bool) -> Path:
    """``out``, refused when it exists and ``force`` is off (the folder is written atomically)."""
    if out.exists() and not force:
        raise InputError("already exists (pass --force to replace it)", out)
    return out


def _new_root(model: ArticulatedModel, drop: set[str]) -> str:
    if model.root in drop:
        return model.child_joints[model.root][0].child
    return model.root


def _guess_semantic(template: Template, name: str, joints: list[JointSpec], is_root: bool) -> str:
    if is_root:
        return template.root.semantic
    jt = next((j.type for j in joints if j.child == name), None)
    for s in template.slots[1:]:
        if s.joint and jt in s.joint:
            return s.semantic
    return template.slots[-1].semantic


# ------------------------------------------------------------------------------------------ export


@dataclass
class ExportReport:
    path: Path
    links: dict[str, str]
    collision_pieces: dict[str, int]
    masses: dict[str, float]
    roundtrip_error: float


def template_faults(project: Project, meshes: dict[str, trimesh.Trimesh], model: ArticulatedModel) -> list[str]:
    """Everything the project's template forbids (structure, axis directions, rest state)."""
    from .sweep import motion, subtree

    t = project.template
    sem = project.semantics
    faults = structure_faults(t, [(n, sem[n]) for n in project.part_names],
                              [(j.name, j.type, j.parent, j.child) for j in project.joints])
    if faults:
        return faults
    for j in project.joints:
        slot = t.slot(sem[j.child])
        if slot.axis_hint is not None and j.movable:
            ang = np.degrees(np.arccos(min(1.0, abs(float(np.dot(j.axis, slot.axis_hint))))))
            if ang > slot.axis_tol_deg:
                faults.append(f"joint {j.name!r}: a {t.category}'s {slot.semantic} moves along/about the canonical "
                              f"{_axis_letter(slot.axis_hint)} axis, this one is {ang:.0f} deg from it; fix the "
                              "canonical frame (`faom frame`) or the joint")
        if slot.closed_at_rest and j.type in ("revolute", "prismatic"):
            lo, hi = j.range()
            moving = subtree(model, j.child)
            static_pts = np.concatenate([meshes[n].vertices for n in meshes if n not in moving])
            mov_pts = np.concatenate([meshes[n].vertices for n in moving])
            qs = np.linspace(lo, hi, 25)
            vols = []
            for q in qs:
                T = motion(j.type, j.origin, j.axis, q)
                p = np.concatenate([static_pts, mov_pts @ T[:3, :3].T + T[:3, 3]])
                vols.append(float(np.prod(p.max(0) - p.min(0))))
            vols = np.array(vols)
            v0 = vols[np.argmin(np.abs(qs - np.clip(0.0, lo, hi)))]
            if v0 > 1.03 * vols.min() and abs(qs[np.argmin(vols)]) > 0.05 * max(abs(hi - lo), 1e-9):
                faults.append(f"joint {j.name!r}: state 0 must be the closed state ({slot.rest}), but the object is "
                              f"smallest at state {qs[np.argmin(vols)]:.3g}; make the closed state 0 (a scan "
                              f"of the closed object, or `faom joint --axis/--limits`)")
            if hi <= 0:
                faults.append(f"joint {j.name!r}: a positive state {slot.positive}, but the upper limit is {hi:g}")
    return faults


def _axis_letter(v) -> str:
    return "xyz"[int(np.argmax(np.abs(v)))]


def export_package(project: Project, out: str | Path, force: bool = False, density: float = DEFAULT_DENSITY,
                   coacd_threshold: float = 0.1, max_hulls: int = 8, check_template: bool = True,
                   verify: bool = True, collision_quality: str = "fast") -> ExportReport:
    """Write the URDF package (see the module docstring); refuse invalid models with one message."""
    from tqdm import tqdm

    out = Path(out)
    meshes = project.part_meshes()
    # structural validity first: the same checks as any URDF reart_data reads (link twice, two
    # parents, cycle, limits, axis), on top of the annotation file's own validation
    model = project.articulated(meshes)
    check_structure(project.part_names, list(model.joints.values()), project.path)
    for j in project.joints:
        if j.type in ("revolute", "prismatic") and (j.lower is None or j.upper is None):
            raise InputError(f"joint {j.name!r}: a {j.type} joint needs limits", project.path)
    if check_template:
        faults = template_faults(project, meshes, model)
        if faults:
            raise InputError("does not fit the " + project.template.category + " template: " + "; ".join(faults),
                             project.path)
    t = project.template
    centers = {n: m.bounds.mean(axis=0) for n, m in meshes.items()}
    try:
        ordered = part_order(t, project.semantics, centers)
    except InputError:
        ordered = list(project.part_names)
    # the root must come first
    roots = [n for n in project.part_names if n not in {j.child for j in project.joints}]
    ordered = roots + [n for n in ordered if n not in roots]
    names = export_link_names(t, ordered)
    origin_of = {n: np.zeros(3) for n in project.part_names}
    for j in project.joints:
        origin_of[j.child] = j.origin
    out = _free(out, force)
    with atomic_folder(out) as tmp:
        pieces_n, masses = {}, {}
        links = []
        for n in tqdm(ordered, desc="export", unit="part", disable=None):
            ln = names[n]
            m = meshes[n].copy()
            m.apply_translation(-origin_of[n])
            write_obj(m, tmp / "meshes" / ln / f"{ln}.obj", appearance=True)
            hulls = convex_pieces(m, coacd_threshold, max_hulls, collision_quality)
            for k, h in enumerate(hulls):
                write_obj(h, tmp / "collision" / f"{ln}_{k}.obj")
            pieces_n[ln] = len(hulls)
            mass, com, inertia = inertial(m, hulls, density)
            masses[ln] = mass
            links.append(UrdfLink(ln, UrdfInertial(mass, make_T(t=com), inertia), visuals=[f"meshes/{ln}/{ln}.obj"],
                                  collisions=[f"collision/{ln}_{k}.obj" for k in range(len(hulls))]))
        joints = [Joint(_xml_name(j.name), j.type, names[j.parent], names[j.child],
                        make_T(t=j.origin - origin_of[j.parent]), j.axis, j.lower, j.upper)
                  for j in sorted(project.joints, key=lambda j: ordered.index(j.child))]
        comment = (f"exported by faom from {project.name} ({t.category} template); lengths in "
                   f"{'metres' if project.units == 'm' else 'normalised units'}")
        (tmp / "model.urdf").write_text(urdf_text(_xml_name(project.name), links, joints, comment))
        meta = metadata(project, meshes, ordered, names)
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
        err = verify_package(tmp / "model.urdf", project, model, names) if verify else float("nan")
    return ExportReport(out, names, pieces_n, masses, err)


def _xml_name(s: str) -> str:
    return "".join(c if c.isalnum() or c in "_-." else "_" for c in s)


def convex_pieces(mesh: trimesh.Trimesh, threshold: float = 0.1, max_hulls: int = 8,
                  quality: str = "fast") -> list[trimesh.Trimesh]:
    """A part's convex pieces for the package: :func:`reart_data.collision.convex_pieces` of its
    geometry (vertices merged) with :meth:`DecompositionParams.export` settings (``threshold``:
    concavity, lower = more pieces; ``quality`` fast or high), cached."""
    params = DecompositionParams.export(quality, threshold, max_hulls)
    return list(_convex_pieces(merged_mesh([mesh]), params, name="export").pieces)


def inertial(mesh: trimesh.Trimesh, hulls: list[trimesh.Trimesh], density: float):
    """(mass, centre of mass (3,), inertia about the COM (3, 3)) in the link frame."""
    plain = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)
    solids = [plain] if plain.is_watertight and plain.volume > 0 else hulls
    mass = 0.0
    first = np.zeros(3)
    for s in solids:
        mp = s.mass_properties
        vol = abs(float(mp["volume"]))
        mass += vol * density
        first += vol * density * np.asarray(mp["center_mass"])
    if mass <= 0:
        return 1e-6, plain.bounds.mean(axis=0), np.eye(3) * 1e-9
    com = first / mass
    I = np.zeros((3, 3))
    for s in solids:
        mp = s.mass_properties
        m = abs(float(mp["volume"])) * density
        Ic = np.asarray(mp["inertia"]) * density * np.sign(mp["volume"] or 1)
        d = np.asarray(mp["center_mass"]) - com
        I += Ic + m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    I = 0.5 * (I + I.T)
    w = np.linalg.eigvalsh(I)
    if w.min() <= 0:
        I += np.eye(3) * (abs(w.min()) + 1e-12)
    return mass, com, I


def metadata(project: Project, meshes: dict[str, trimesh.Trimesh], ordered: list[str],
             names: dict[str, str]) -> dict:
    """The package's ``meta.json``: the fields of the seed's ``urdf_metas.json`` (same names,
    1-based link indices, ``joint_rpy`` holding the axis as the seed does), plus explicit ones."""
    link_names = [names[n] for n in ordered]
    index = {names[n]: i + 1 for i, n in enumerate(ordered)}
    joints = sorted(project.joints, key=lambda j: ordered.index(j.child))
    movable = [j for j in joints if j.movable]
    all_pts = np.concatenate([meshes[n].vertices for n in ordered])
    obj = NocsNorm.from_points(all_pts)
    norms = [NocsNorm.from_points(meshes[n].vertices) for n in ordered]
    corner = [[[obj.bounds[0].tolist()], [obj.bounds[1].tolist()]]] + \
             [[[nm.bounds[0].tolist()], [nm.bounds[1].tolist()]] for nm in norms]
    return {
        "object_name": project.name,
        "category_name": project.template.category,
        "template": project.template.category,
        "units": "m" if project.units == "m" else "normalised",
        "frame": "canonical: origin at the object's box centre at rest, z up, x front (faom.templates)",
        "link_names": link_names,
        "semantic_names": [project.semantics[n] for n in ordered],
        "source_part_names": ordered,
        "joint_names": [j.name for j in movable],
        "joint_types": [j.type for j in movable],
        "joint_parents": [index[names[j.parent]] for j in movable],
        "joint_children": [index[names[j.child]] for j in movable],
        "joint_xyz": [np.round(j.origin, 9).tolist() for j in movable],
        "joint_rpy": [np.round(j.axis, 9).tolist() for j in movable],
        "joint_axis": [np.round(j.axis, 9).tolist() for j in movable],
        "joint_limits": [list(j.range()) for j in movable],
        "rest_state": {j.name: project.template.slot(project.semantics[j.child]).rest for j in movable},
        "fixed_joints": [{"name": j.name, "parent": names[j.parent], "child": names[j.child]}
                         for j in joints if not j.movable],
        "norm_factors": [obj.norm_factor] + [nm.norm_factor for nm in norms],
        "corner_pts": corner,
        "nocs": {"center": [obj.center.tolist()] + [nm.center.tolist() for nm in norms],
                 "scale": [obj.diagonal] + [nm.diagonal for nm in norms]},
    }


# ------------------------------------------------------------------------------------------ verify


def verify_package(urdf: Path, project: Project, model: ArticulatedModel, names: dict[str, str],
                   n_states: int = 5, tol: float = 1e-6) -> float:
    """Reload the URDF with reart_data, yourdfpy and pybullet; compare link frames with the
    project's kinematics at ``n_states`` joint configurations. Return the largest position error
    (units) or rotation error (rad); refuse (InputError) above ``tol`` or if a loader fails."""
    import yourdfpy

    rng = np.random.default_rng(0)
    movable = [j for j in project.joints if j.movable]
    configs = [{j.name: 0.0 for j in movable}]
    for _ in range(n_states - 1):
        configs.append({j.name: float(rng.uniform(*j.range())) for j in movable})
    inv = {v: k for k, v in names.items()}
    jname = {j.name: _xml_name(j.name) for j in project.joints}
    worst = 0.0
    try:
        ours = ArticulatedModel.from_urdf(urdf)
    except InputError as err:
        raise InputError(f"exported URDF does not load back: {err}", urdf) from None
    try:
        yd = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=False,
                                build_collision_scene_graph=False, load_collision_meshes=False)
    except Exception as err:
        raise InputError(f"yourdfpy cannot load the exported URDF: {err}", urdf) from None
    bullet = _bullet_loader(urdf)
    try:
        for q in configs:
            ref = model.link_poses(q)
            got = ours.link_poses({jname[k]: v for k, v in q.items()})
            yd.update_cfg({jname[k]: v for k, v in q.items()} if q else {})
            b = bullet(q={jname[k]: v for k, v in q.items()})
            for ln, n in ((ln, inv[ln]) for ln in names.values()):
                for T in (got[ln], yd.get_transform(ln, yd.base_link), b[ln]):
                    worst = max(worst, float(np.abs(T[:3, 3] - ref[n][:3, 3]).max()),
                                rotation_angle(T[:3, :3], ref[n][:3, :3]))
    finally:
        bullet(close=True)
    if worst > tol:
        raise InputError(f"exported URDF's kinematics differ from the project's by {worst:.3g} (loaders: reart_data, "
                         "yourdfpy, pybullet)", urdf)
    return worst


def _bullet_loader(urdf: Path):
    """A function q -> {link: T_root_link} through pybullet (DIRECT mode); call with close=True to end."""
    import pybullet as pb

    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(urdf), useFixedBase=True, physicsClientId=cid,
                           flags=pb.URDF_USE_INERTIA_FROM_FILE)
    except pb.error as err:
        pb.disconnect(cid)
        raise InputError(f"pybullet cannot load the exported URDF: {err}", urdf) from None
    info = {}
    for i in range(pb.getNumJoints(body, physicsClientId=cid)):
        ji = pb.getJointInfo(body, i, physicsClientId=cid)
        info[ji[1].decode()] = (i, ji[12].decode())
    root = pb.getBodyInfo(body, physicsClientId=cid)[0].decode()

    def f(q=None, close=False):
        if close:
            pb.disconnect(cid)
            return None
        for jn, (i, _) in info.items():
            pb.resetJointState(body, i, float((q or {}).get(jn, 0.0)), physicsClientId=cid)
        out = {root: np.eye(4)}
        for _jn, (i, ln) in info.items():
            st = pb.getLinkState(body, i, computeForwardKinematics=True, physicsClientId=cid)
            pos, orn = np.array(st[4]), st[5]
            T = np.eye(4)
            T[:3, :3] = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
            T[:3, 3] = pos
            out[ln] = T
        return out

    return f


__all__ = ["ExportReport", "convex_pieces", "export_package", "import_urdf", "inertial",
           "metadata", "template_faults", "verify_package", "build_model"]
