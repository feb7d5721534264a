"""The ``faom`` command: one raw scan -> a verified articulated URDF, one subcommand per step.

    faom init SCAN --category C --out MODEL      a project: annotation file + canonical frame
    faom frame MODEL [--flip-x|--rotate-z D|--up A]   edit the canonical frame
    faom views MODEL                             render named views to draw polygons in
    faom segment MODEL --part P (--plane|--box|--polygon|--components|--labels) ...
    faom joint MODEL --type T --parent P --child C [--origin --axis --limits | --propose]
    faom animate MODEL                           GIF (or MP4) + contact sheet per joint
    faom check MODEL                             sweep measures; exit 1 on failures
    faom refine MODEL [--joint J]                fit axis lines / tighten limits
    faom import-urdf URDF --out MODEL            an existing URDF as a project
    faom export MODEL --out PKG                  the URDF package
    faom templates [CATEGORY]                    the category templates
    faom ui MODEL [--port P] [--host H]          the same steps on a page in the browser

Exit status: 0 success, 1 ``check`` found failures, 2 bad input (one line on stderr).
"""

# Over ~500 lines for a reason: a dozen subcommands, each a short ``cmd_<name>`` (the work is in the
# library: faom.project, faom.segment, faom.joints, faom.refine, faom.urdf_io) and an ``_add_<name>``
# that adds its parser with the help text, which is about a third of the file.

from __future__ import annotations

import argparse
import json
import logging
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from reart_data.errors import InputError, run_command

log = logging.getLogger("faom")

#: Part tints of `faom views` (part 1, 2, ...): blue, orange, green, red, purple, brown.
PART_TINTS = np.array([[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
                       [140, 86, 75]], dtype=float)


def _floats(n: int, name: str):
    def parse(s: str):
        try:
            vals = [float(x) for x in s.replace(",", " ").split()]
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: {s!r} is not {n} numbers") from None
        if len(vals) != n or not np.isfinite(vals).all():
            raise argparse.ArgumentTypeError(f"{name}: expected {n} finite numbers, got {s!r}")
        return vals
    return parse


def _load(model_dir: str):
    from .project import Project

    return Project.load(model_dir)


# ----------------------------------------------------------------------------------------- init


def cmd_init(args) -> int:
    from .project import create_scan_project
    from .templates import get_template

    template = get_template(args.category)
    p, info = create_scan_project(args.scan, args.out, template, units=args.units, name=args.name,
                                  keep_scan_axes=args.frame == "scan", allow_nonmanifold=args.allow_nonmanifold,
                                  overwrite=args.force)
    ext = np.ptp(p.scan_mesh().vertices, axis=0)
    parts = ", ".join(f"{d['name']}={d['semantic']}" for d in p.data["parts"])
    print(f"{p.dir}: {template.category} project from {args.scan} ({info.faces} faces, "
          f"{'textured' if info.textured else 'untextured'}); canonical box {ext[0]:.4g} x {ext[1]:.4g} x "
          f"{ext[2]:.4g} (x front, y left, z up); parts: {parts}")
    if template.generic:
        print(f"no template for category {template.category!r}: the generic template (a root part and any parts, "
              "any joint types); add parts with `faom segment --part P --semantic NAME`, or give a template file "
              "with --templates (see `faom templates`)")
    print(template.describe())
    return 0


def cmd_frame(args) -> int:
    p = _load(args.model)
    new = p.edit_frame(propose=args.propose, flip_x=args.flip_x, rotate_z_deg=args.rotate_z, up=args.up)
    p.save()
    print(f"{p.path}: frame updated (x {np.round(new[:3, 0], 4).tolist()}, z {np.round(new[:3, 2], 4).tolist()}); "
          f"{len(p.data['segmentation']['steps'])} segmentation step(s) and {len(p.data['joints'])} joint(s) "
          "moved with it")
    return 0


def cmd_views(args) -> int:
    from reart_data.io import atomic_write_bytes, atomic_write_text
    from reart_data.render import Light, Renderer, RenderItem, RenderMesh

    from .animate import encode_png
    from .segment import VIEW_DIRECTIONS, view_camera

    p = _load(args.model)
    meshes = p.part_meshes() if not p.is_scan or p.data["segmentation"]["steps"] else {"scan": p.scan_mesh()}
    pts = np.concatenate([m.vertices for m in meshes.values()])
    bounds = np.stack([pts.min(0), pts.max(0)])
    cams = {}
    rms = {n: RenderMesh.from_trimesh(m, name=n) for n, m in meshes.items()}
    first = view_camera("front", bounds, args.size)
    with Renderer(first.intrinsics) as r:
        for name in args.view or list(VIEW_DIRECTIONS):
            cam = view_camera(name, bounds, args.size)
            r.set_intrinsics(cam.intrinsics)
            items = [RenderItem(rms[n], cam.T_cam_canon, 1, i + 1) for i, n in enumerate(meshes)]
            out = r.render(items, lights=(Light((0.3, 0.6, 1.0), (1, 1, 1), 0.8),), ambient=(0.4, 0.4, 0.4))
            rgb = out.rgb.copy()
            if len(meshes) > 1 and not args.plain:  # tint each part so the segmentation shows
                tint = PART_TINTS[(out.part_id.astype(int) - 1) % len(PART_TINTS)]
                rgb = np.where(out.mask[..., None], (0.55 * rgb + 0.45 * tint).astype(np.uint8), rgb)
            rgb[~out.mask] = 255
            atomic_write_bytes(p.dir / "views" / f"{name}.png", encode_png(rgb))
            cams[name] = cam.to_dict()
    atomic_write_text(p.dir / "views" / "views.json", json.dumps(cams, indent=1))
    print(f"{p.dir / 'views'}: {', '.join(cams)} ({args.size}x{args.size}; cameras in views.json). Draw a polygon "
          "in one and pass its pixel corners to `faom segment --polygon VIEW u,v u,v ...`")
    return 0


# ----------------------------------------------------------------------------------------- segment


def cmd_segment(args) -> int:
    from .segment import describe_step, view_camera

    p = _load(args.model)
    if not p.is_scan:
        raise InputError("this project has part meshes (imported); there is nothing to segment", p.path)
    seg = p.data["segmentation"]
    if args.list:
        for i, st in enumerate(seg["steps"]):
            print(f"{i + 1}: {describe_step(st)}")
        return 0
    if args.clear:
        seg["steps"] = []
    elif args.undo:
        if not seg["steps"]:
            raise InputError("there is no segmentation step to undo", p.path)
        seg["steps"].pop()
    ops = [x for x in (args.plane, args.box, args.polygon, args.components, args.labels) if x]
    if len(ops) > 1:
        raise InputError("give one of --plane, --box, --polygon, --components, --labels per call")
    if ops:
        if args.labels is None and not args.part:
            raise InputError("--part is needed (the part the selected faces go to)")
        if args.part and args.part not in p.part_names:
            if not args.semantic:
                raise InputError(f"unknown part {args.part!r} (parts: {', '.join(p.part_names)}); pass --semantic to "
                                 "add it")
            p.template.slot(args.semantic)
            p.data["parts"].append({"name": args.part, "semantic": args.semantic})
        if args.plane:
            st = {"op": "plane", "part": args.part, "origin": args.plane[:3], "normal": args.plane[3:]}
        elif args.box:
            st = {"op": "box", "part": args.part, "center": args.box[:3], "size": args.box[3:]}
            if args.rpy:
                st["rpy"] = args.rpy
        elif args.polygon:
            view, *pts = args.polygon
            try:
                uv = [[float(c) for c in s.split(",")] for s in pts]
            except ValueError:
                raise InputError(f"--polygon points must be u,v pixel pairs, got {pts}") from None
            cam = view_camera(view, p.scan_bounds(), args.view_size)
            st = {"op": "polygon", "part": args.part, "view": view, "points": uv, "camera": cam.to_dict()}
        elif args.components:
            try:
                seeds = [[float(c) for c in s.split(",")] for s in args.components]
            except ValueError:
                raise InputError(f"--components seeds must be x,y,z points, got {args.components}") from None
            st = {"op": "components", "part": args.part, "seeds": seeds}
            if args.within:
                st["within"] = args.within
        else:
            src = Path(args.labels)
            if not src.is_file():
                raise InputError("label file does not exist", src)
            dst = p.dir / "labels" / src.name
            dst.parent.mkdir(exist_ok=True)
            if src.resolve() != dst.resolve():
                shutil.copyfile(src, dst)
            st = {"op": "labels", "file": f"labels/{src.name}"}
        seg["steps"].append(st)
    # validate and run before writing anything
    from .schema import validate

    p.data = validate(p.data, p.path, p.dir)
    result = p.segmentation()
    p.save()
    areas = result.areas()
    total = sum(areas.values())
    scan_area = p.scan_mesh().area
    counts = np.bincount(result.mesh.labels, minlength=len(result.parts))
    print(f"{'part':<14}{'semantic':<12}{'faces':>8}{'area':>12}{'share':>8}")
    for i, n in enumerate(result.parts):
        print(f"{n:<14}{p.semantics[n]:<12}{counts[i]:>8}{areas[n]:>12.5g}{areas[n] / total * 100:>7.1f}%")
    print(f"{len(seg['steps'])} step(s); {len(result.mesh.faces)} faces after the cuts ({len(p.scan_mesh().faces)} in "
          f"the scan); part areas add up to {total:.6g} = scan area {scan_area:.6g} "
          f"(difference {abs(total - scan_area) / scan_area:.1e})")
    return 0


# ----------------------------------------------------------------------------------------- joint


def cmd_joint(args) -> int:
    from .schema import JointSpec

    p = _load(args.model)
    if args.remove:
        before = len(p.data["joints"])
        p.data["joints"] = [j for j in p.data["joints"] if j["name"] != args.remove]
        if len(p.data["joints"]) == before:
            p.joint(args.remove)
        p.save()
        print(f"removed joint {args.remove}")
        return 0
    if not (args.type and args.parent and args.child):
        raise InputError("--type, --parent and --child are needed (or --remove NAME)")
    for role in ("parent", "child"):
        v = getattr(args, role)
        if v not in p.part_names:
            raise InputError(f"unknown {role} part {v!r} (parts: {', '.join(p.part_names)})", p.path)
    name = args.name or f"joint_{args.child}"
    if args.propose:
        from .joints import propose_joint

        spec, notes = propose_joint(p, name, args.type, args.parent, args.child, args.limits, cache=True)
        for n in notes:
            print("  " + n)
    else:
        if args.type != "fixed" and (args.origin is None or args.axis is None):
            raise InputError("give --origin and --axis, or --propose to take them from the geometry")
        origin = args.origin or [0.0, 0.0, 0.0]
        axis = args.axis or [1.0, 0.0, 0.0]
        na = float(np.linalg.norm(axis))
        if na > 0 and args.normalize:
            axis = list(np.asarray(axis) / na)
        lim = args.limits
        if args.type in ("revolute", "prismatic") and lim is None:
            raise InputError(f"a {args.type} joint needs --limits LOWER UPPER")
        spec = JointSpec(name, args.type, args.parent, args.child, origin, axis,
                         None if lim is None else lim[0], None if lim is None else lim[1])
    p.set_joint(spec)
    p.save()
    print(f"joint {spec.name}: {spec.type} {spec.parent} -> {spec.child}, origin {np.round(spec.origin, 5).tolist()}, "
          f"axis {np.round(spec.axis, 4).tolist()}, limits {spec.range()}")
    return 0


# ----------------------------------------------------------------------------------------- loop


def cmd_animate(args) -> int:
    from .animate import animate

    p = _load(args.model)
    meshes = p.part_meshes()
    model = p.articulated(meshes)
    out = Path(args.out) if args.out else p.dir / "renders"
    written = animate(model, meshes, out, joints=args.joint, n_frames=args.frames, size=args.size, fmt=args.format,
                      units=p.units)
    for j, files in written.items():
        print(f"{j}: {files['video']}  {files['sheet']}")
    if not written:
        print("no movable joints to animate")
    return 0


def cmd_check(args) -> int:
    from .check import check_project
    from .sweep import GAP_TOL, PEN_TOL

    p = _load(args.model)
    rep = check_project(p, joints=args.joint, pen_tol=PEN_TOL if args.pen_tol is None else args.pen_tol,
                        gap_tol=GAP_TOL if args.gap_tol is None else args.gap_tol, volume=not args.no_volume)
    print(rep.table())
    if args.json:
        from reart_data.io import atomic_write_text

        atomic_write_text(args.json, json.dumps(rep.to_dict(), indent=1, default=float))
    return 0 if rep.ok else 1


def cmd_refine(args) -> int:
    from .refine import RefineOptions, refine_project

    p = _load(args.model)
    opt = RefineOptions(tighten=not args.no_tighten, sink_weight=args.sink_weight)
    res = refine_project(p, joints=args.joint, opt=opt, save=not args.dry_run)
    u = "m" if p.units == "m" else "u"
    print(f"{'joint':<16}{'type':<11}{'pen before':>12}{'after':>10}{'gap before':>12}{'after':>10}"
          f"{'moved':>10}{'turned':>9}  limits")
    for r in res:
        print(f"{r.joint:<16}{r.type:<11}{r.pen_before:>11.3g}{u}{r.pen_after:>9.3g}{u}{r.gap_before:>11.3g}{u}"
              f"{r.gap_after:>9.3g}{u}{r.moved:>9.3g}{u}{r.turned_deg:>8.2f}d  [{r.before.lower:.3g}, "
              f"{r.before.upper:.3g}] -> [{r.after.lower:.3g}, {r.after.upper:.3g}]")
        for n in r.after.notes:
            print(f"    {n}")
    print("(dry run: annotation not written)" if args.dry_run else f"{p.path} updated")
    return 0


def cmd_import(args) -> int:
    from .urdf_io import import_urdf

    p = import_urdf(args.urdf, args.out, category=args.category, force=args.force)
    print(f"{p.dir}: {p.template.category} project, {len(p.part_names)} parts, "
          f"{len([j for j in p.joints if j.movable])} movable joints ({p.units} units)")
    return 0


def cmd_export(args) -> int:
    from .urdf_io import export_package

    _quiet_pybullet()
    p = _load(args.model)
    rep = export_package(p, args.out, force=args.force, density=args.density,
                         check_template=not args.no_template_check, collision_quality=args.collision_quality)
    print(f"{rep.path}: model.urdf + meta.json; links {', '.join(f'{k}->{v}' for k, v in rep.links.items())}")
    for ln, n in rep.collision_pieces.items():
        print(f"  {ln}: {n} convex piece(s), mass {rep.masses[ln]:.4g} kg")
    print(f"  reloaded with reart_data, yourdfpy and pybullet: kinematics agree to {rep.roundtrip_error:.1e}")
    return 0


def cmd_templates(args) -> int:
    from .templates import TEMPLATES_ENV, all_templates, get_template, template_paths

    ts = [get_template(args.category)] if args.category else list(all_templates().values())
    print("\n\n".join(t.describe() for t in ts))
    if not args.category:
        paths = ", ".join(map(str, template_paths())) or f"none (set {TEMPLATES_ENV} or pass --templates FILE|DIR)"
        print(f"\nA category without a template gets the generic one. User templates from: {paths}")
    return 0


def cmd_ui(args) -> int:
    from .ui import serve

    def ready(app) -> None:
        print(f"faom ui: {args.model} on http://{args.host}:{app.server.get_port()} (Ctrl-C to stop; from another "
              f"machine: ssh -L {app.server.get_port()}:localhost:{app.server.get_port()} THIS_HOST); exports go to "
              f"{app.s.export_dir}", flush=True)

    try:
        serve(args.model, host=args.host, port=args.port, export_dir=args.export, ready=ready,
              display_faces=args.display_faces)
    except KeyboardInterrupt:
        pass
    return 0


# ----------------------------------------------------------------------------------------- parser


class _OneLineParser(argparse.ArgumentParser):
    """Usage errors in one line (``faom: error: ...``, exit 2), not argparse's usage block."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _positive(name: str):
    def parse(s: str) -> float:
        try:
            v = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{s!r} is not a number") from None
        if not (np.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"must be a positive number, got {s!r}")
        return v
    return parse


def _quiet_pybullet() -> None:
    """Import pybullet with its "build time" banner (printed from C on stdout) kept off the output."""
    import os
    import sys

    if "pybullet" in sys.modules:
        return
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            import pybullet  # noqa: F401
    finally:
        os.dup2(saved, 1)
        os.close(saved)


#: Help of every subcommand's MODEL argument.
MODEL_HELP = "the project folder (made by `faom init` or `faom import-urdf`)"


def _add_init(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("init", help="start a project from a scan",
                       description="Read and check a raw scan, propose its canonical frame (z up from the face it "
                                   "rests on, x front from its footprint: see `faom templates`), write MODEL_DIR "
                                   "with the annotation file faom.yaml.")
    s.add_argument("scan", help="the scan (OBJ+MTL+texture, PLY, STL, GLB)")
    s.add_argument("--category", required=True,
                   help="category (box, stapler, cutter, drawer, scissors, ...: `faom templates`); one without a "
                        "template gets the generic template")
    s.add_argument("--templates", action="append", metavar="FILE|DIR", default=[],
                   help="read category templates from this YAML file or folder (the one used is copied into the "
                        "project)")
    s.add_argument("--out", required=True, help="project folder to create")
    s.add_argument("--units", default="auto", choices=["auto", "m", "mm", "cm", "normalised"],
                   help="unit of the scan (auto: metres, refused when the size says mm / cm)")
    s.add_argument("--name", help="model name (default: the scan's folder name)")
    s.add_argument("--frame", default="propose", choices=["propose", "scan"],
                   help="propose the canonical frame from the scan, or keep the scan's own axes (when it is "
                        "already z up, x front) and only centre it")
    s.add_argument("--allow-nonmanifold", action="store_true", help="accept edges shared by more than two faces")
    s.add_argument("--force", action="store_true", help="replace an existing project folder")
    s.set_defaults(func=cmd_init)


def _add_frame(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("frame", help="edit the canonical frame",
                       description="Flip, rotate or re-propose the canonical frame; segmentation steps and joints "
                                   "move with it.")
    s.add_argument("model", help=MODEL_HELP)
    s.add_argument("--flip-x", action="store_true", help="turn the frame 180 deg about z (front <-> back)")
    s.add_argument("--rotate-z", type=float, default=0.0, metavar="DEG", help="turn the frame about z")
    s.add_argument("--up", choices=["+x", "-x", "+y", "-y", "+z", "-z"],
                   help="make this axis of the current frame the new z (up)")
    s.add_argument("--propose", action="store_true", help="propose the frame from the scan again")
    s.set_defaults(func=cmd_frame)


def _add_views(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("views", help="render named views (to draw polygons in)",
                       description="Render the scan (or its parts) from named directions into MODEL/views/*.png "
                                   "with the cameras in views.json; polygon segmentation steps use these pixel "
                                   "coordinates.")
    s.add_argument("model", help=MODEL_HELP)
    s.add_argument("--view", action="append", help="a view name (default: all)")
    s.add_argument("--size", type=int, default=640, help="image size in pixels (square)")
    s.add_argument("--plain", action="store_true", help="do not tint the parts")
    s.set_defaults(func=cmd_views)


def _add_segment(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("segment", help="add a segmentation step and run the segmentation",
                       description="Give faces to a part with an exact cut (triangles split on the cut, UVs kept): "
                                   "a plane (faces on its + side), a box, a polygon drawn in a named view, the "
                                   "connected components at seed points, or a per-face label file. Steps apply in "
                                   "order, later ones override. Prints faces and areas per part.")
    s.add_argument("model", help=MODEL_HELP)
    s.add_argument("--part", help="the part the selected faces go to")
    s.add_argument("--semantic", help="semantic name when --part is a new part (from the template)")
    s.add_argument("--plane", type=_floats(6, "--plane"), metavar="'OX OY OZ NX NY NZ'",
                   help="point and normal (canonical frame)")
    s.add_argument("--box", type=_floats(6, "--box"), metavar="'CX CY CZ SX SY SZ'", help="centre and size")
    s.add_argument("--rpy", type=_floats(3, "--rpy"), metavar="'R P Y'", help="box orientation (radians)")
    s.add_argument("--polygon", nargs="+", metavar="VIEW U,V", help="a view name then >= 3 pixel corners u,v")
    s.add_argument("--view-size", type=int, default=640, help="size of the view the polygon was drawn in")
    s.add_argument("--components", nargs="+", metavar="X,Y,Z", help="seed points: their connected components")
    s.add_argument("--within", help="components: only among the faces of this part")
    s.add_argument("--labels", help="per-face label file (one part name / index / '-' per scan face, or .npy)")
    s.add_argument("--list", action="store_true", help="list the steps")
    s.add_argument("--undo", action="store_true", help="remove the last step")
    s.add_argument("--clear", action="store_true", help="remove every step")
    s.set_defaults(func=cmd_segment)


def _add_joint(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("joint", help="add or replace a joint",
                       description="A joint between two parts: revolute, prismatic, continuous or fixed; origin (a "
                                   "point on the axis) and axis in the canonical frame; limits in rad / m. --propose "
                                   "takes the hinge line from the contact boundary of the two parts or the slide "
                                   "axis from the child's contact faces.")
    s.add_argument("model", help=MODEL_HELP)
    s.add_argument("--name", help="joint name (default joint_<child>)")
    s.add_argument("--type", choices=["revolute", "prismatic", "continuous", "fixed"], help="joint type")
    s.add_argument("--parent", help="parent part (name)")
    s.add_argument("--child", help="child part (name): the part that moves")
    s.add_argument("--origin", type=_floats(3, "--origin"), metavar="'X Y Z'",
                   help="a point on the joint axis (canonical frame)")
    s.add_argument("--axis", type=_floats(3, "--axis"), metavar="'X Y Z'",
                   help="joint axis direction (canonical frame, unit length)")
    s.add_argument("--normalize", action="store_true", help="scale --axis to unit length")
    s.add_argument("--limits", type=_floats(2, "--limits"), metavar="'LOWER UPPER'",
                   help="joint limits (radians / length units); needed for revolute and prismatic")
    s.add_argument("--propose", action="store_true", help="origin and axis from the geometry")
    s.add_argument("--remove", metavar="NAME", help="remove a joint")
    s.set_defaults(func=cmd_joint)


def _add_animate(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("animate", help="render each joint's sweep (GIF/MP4 + contact sheet)",
                       description="Headless renders of each movable joint sweeping rest -> upper -> lower -> rest "
                                   "into MODEL/renders/<joint>.gif and <joint>_sheet.png.")
    s.add_argument("model", help=MODEL_HELP)
    s.add_argument("--joint", action="append", help="only this joint (repeatable)")
    s.add_argument("--frames", type=int, default=24, help="frames per sweep")
    s.add_argument("--size", type=int, default=320, help="frame size in pixels")
    s.add_argument("--format", default="gif", choices=["gif", "mp4"], help="video format")
    s.add_argument("--out", help="output folder (default MODEL/renders)")
    s.set_defaults(func=cmd_animate)


def _add_check(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("check", help="measure each joint's sweep; exit 1 on failures",
                       description="Along each joint's sweep: penetration depth (ray-cast crossings) and volume "
                                   "(voxels), the child's gap to its parent, the state where parts start to "
                                   "collide; plus anything that would make the URDF invalid. Tolerances are "
                                   "fractions of the object's diagonal.")
    s.add_argument("model", help=MODEL_HELP)
    s.add_argument("--joint", action="append", help="only this joint (repeatable; default: every joint)")
    s.add_argument("--pen-tol", type=_positive("--pen-tol"),
                   help="penetration tolerance (fraction of the diagonal, > 0, default 0.005)")
    s.add_argument("--gap-tol", type=_positive("--gap-tol"),
                   help="gap tolerance (fraction of the diagonal, > 0, default 0.01)")
    s.add_argument("--no-volume", action="store_true", help="skip the voxel volume (faster)")
    s.add_argument("--json", help="also write the report as JSON")
    s.set_defaults(func=cmd_check)


def _add_refine(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("refine", help="fit joint axes to the geometry and tighten limits",
                       description="Move each (or the named) joint's origin and axis to keep the child attached "
                                   "along its sweep without penetration (see faom.refine), pull limits back before "
                                   "collisions; prints before/after figures and writes the annotation.")
    s.add_argument("model", help=MODEL_HELP)
    s.add_argument("--joint", action="append", help="only this joint (repeatable; default: every joint)")
    s.add_argument("--no-tighten", action="store_true", help="keep the limits")
    s.add_argument("--sink-weight", type=float, default=1.0,
                   help="weight of contact sinking into the parent vs lifting off (default 1: symmetric; 3 suits "
                        "thick rims, where the symmetric cost centres the hinge in the contact strip)")
    s.add_argument("--dry-run", action="store_true", help="print, do not write")
    s.set_defaults(func=cmd_refine)


def _add_import_urdf(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("import-urdf", help="make a project from an existing URDF",
                       description="Read a URDF (refused if invalid: a link declared twice, two joints to one "
                                   "child, a cycle, ...) with its meshes; PartNet-Mobility folders give the category "
                                   "(meta.json) and part semantics (semantics.txt).")
    s.add_argument("urdf", help="the URDF file")
    s.add_argument("--out", required=True, help="project folder to create")
    s.add_argument("--category", help="template category (default: from meta.json)")
    s.add_argument("--force", action="store_true", help="replace an existing folder")
    s.set_defaults(func=cmd_import)


def _add_export(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("export", help="write the URDF package",
                       description="Per-part visual meshes with textures, collision meshes by convex decomposition "
                                   "(CoACD), inertials from geometry, meta.json (urdf_metas.json fields). Refuses "
                                   "invalid models and models that break their category template; the package is "
                                   "reloaded with reart_data, yourdfpy and pybullet and must match.")
    s.add_argument("model", help=MODEL_HELP)
    s.add_argument("--out", required=True, help="package folder to write")
    s.add_argument("--density", type=float, default=500.0, help="kg/m^3 for the inertials")
    s.add_argument("--no-template-check", action="store_true", help="export even if the template is not met")
    s.add_argument("--collision-quality", default="fast", choices=["fast", "high"],
                   help="CoACD settings (high: with manifold preprocessing, ~10x slower)")
    s.add_argument("--force", action="store_true", help="replace an existing folder")
    s.set_defaults(func=cmd_export)


def _add_templates(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("templates", help="print the category templates",
                       description="Built-in, generic and user templates (YAML files from --templates and "
                                   "REART_FAOM_TEMPLATES; schema in docs/faom.md).")
    s.add_argument("category", nargs="?", help="only this category (default: every template)")
    s.add_argument("--templates", action="append", metavar="FILE|DIR", default=[],
                   help="also read category templates from this YAML file or folder")
    s.set_defaults(func=cmd_templates)


def _add_ui(sub: argparse._SubParsersAction) -> None:
    from .ui_display import DISPLAY_FACES

    s = sub.add_parser("ui", help="annotate in the browser (segment, joints, animate, check, refine, export)",
                       description="Serve the project as a local web page (viser): the scan in 3D, segmentation "
                                   "tools, joints with Propose and an axis gizmo, a slider per joint and Play, the "
                                   "check table, refine and export. Every action is an edit of faom.yaml the CLI "
                                   "could make; one `faom ui` per project (a lock).")
    s.add_argument("model", help=MODEL_HELP)
    s.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    s.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1: this machine only; use SSH port forwarding)")
    s.add_argument("--export", metavar="PKG", help="package folder Export writes (default MODEL/export)")
    s.add_argument("--display-faces", type=int, default=DISPLAY_FACES, metavar="N",
                   help=f"faces the page draws, all parts together (default {DISPLAY_FACES}: a browser without a GPU "
                        "draws a slider move 1.2-3.6x sooner than 100k faces; a small browser window helps as much, "
                        "see docs/faom.md); larger parts are drawn decimated, every edit uses the full mesh; 0: "
                        "draw the full mesh (the page's 'Full mesh' box)")
    s.set_defaults(func=cmd_ui)


#: The subcommands, in help order: each adds its parser (help, options, ``func``) to the subparsers.
COMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (
    _add_init, _add_frame, _add_views, _add_segment, _add_joint, _add_animate, _add_check, _add_refine,
    _add_import_urdf, _add_export, _add_templates, _add_ui)


def build_parser() -> argparse.ArgumentParser:
    ap = _OneLineParser(prog="faom", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-v", "--verbose", action="store_true", help="log progress (INFO)")
    ap.add_argument("--templates", action="append", metavar="FILE|DIR", dest="templates_global", default=[],
                    help="also read category templates from this YAML file or folder (repeatable; also "
                         "REART_FAOM_TEMPLATES); see `faom templates`")
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="COMMAND")
    for add in COMMANDS:
        add(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_command("faom", _with_templates, args, verbose=args.verbose)


def _with_templates(args) -> int:
    from . import templates

    saved = list(templates._extra_paths)
    try:
        for path in [*args.templates_global, *getattr(args, "templates", [])]:
            templates.add_template_path(path)
        return args.func(args)
    finally:  # --templates holds for this command only
        templates._extra_paths[:] = saved


if __name__ == "__main__":
    sys.exit(main())
