"""``reart-data``: the trainers' command line — validate, show, export, eval (and the demo).

Each subcommand is ``_add_<name>(sub)``, which adds its parser, and ``cmd_<name>(args) -> int``;
:data:`COMMANDS` lists them in help order (a new subcommand: one more function and entry there).
User errors (:class:`~reart_data.errors.ReartError`) print one line and exit 2; no tracebacks.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable
from pathlib import Path

from .errors import run_command

log = logging.getLogger("reart_data")


def _add_validate(sub: argparse._SubParsersAction) -> None:
    text = "re-derive every label from the pixels; exit non-zero on any disagreement"
    p = sub.add_parser("validate", help=text, description=text)
    p.add_argument("dataset", type=Path, help="dataset folder (manifest.json + shards)")
    p.add_argument("--nocs-median-mm", type=float, default=1.0, help="limit on the NOCS reprojection median")
    p.add_argument("--nocs-p99-mm", type=float, default=3.0, help="limit on its 99th percentile")
    p.add_argument("--max-failures", type=int, default=20, help="failures printed (all are counted)")
    p.set_defaults(func=cmd_validate)


def cmd_validate(args: argparse.Namespace) -> int:
    from .validate import Thresholds, validate

    th = Thresholds(nocs_median_mm=args.nocs_median_mm, nocs_p99_mm=args.nocs_p99_mm)
    report = validate(args.dataset, th, progress=sys.stderr.isatty())
    print(report.table(th))
    for line in report.failures[: args.max_failures]:
        print(f"FAIL {line}")
    if len(report.failures) > args.max_failures:
        print(f"... and {len(report.failures) - args.max_failures} more failures")
    print("validate: OK" if report.ok else f"validate: FAILED ({len(report.failures)} problems)")
    return 0 if report.ok else 1


def _add_show(sub: argparse._SubParsersAction) -> None:
    text = "draw samples' overlays (masks, part axes, 3D boxes, joint axes) into a PNG"
    p = sub.add_parser("show", help=text, description=text)
    p.add_argument("dataset", type=Path, help="dataset folder, or one shard .tar")
    p.add_argument("key", nargs="*", help="sample keys (default: the first sample)")
    p.add_argument("--out", type=Path, default=Path("show.png"), help="PNG to write (default show.png)")
    p.set_defaults(func=cmd_show)


def cmd_show(args: argparse.Namespace) -> int:
    from .draw import contact_sheet
    from .errors import InputError
    from .image_io import save_color
    from .shards import iter_samples

    wanted = set(args.key)
    found = []
    for sample in iter_samples(args.dataset):
        if not wanted or sample.key in wanted:
            found.append(sample)
            if not wanted or len(found) == len(wanted):
                break
    if not found or (wanted and len(found) < len(wanted)):
        missing = sorted(wanted - {s.key for s in found}) or ["any sample"]
        raise InputError(f"no sample {', '.join(missing)}", args.dataset)
    save_color(args.out, contact_sheet(found))
    print(f"wrote {args.out}: {len(found)} row(s) of RGB | depth | parts | NOCS | labels")
    return 0


def _add_inspect(sub: argparse._SubParsersAction) -> None:
    text = "load a URDF or an RGB-D frame as the toolkit does and summarise it"
    p = sub.add_parser("inspect", help=text, description=text)
    p.add_argument("path", type=Path, help="a URDF, or an RGB-D frame (its depth image or a reart folder)")
    p.add_argument("--layout", default=None, help="frame layout: reart, ucn, ycbv, tum, nyu, sun (guessed)")
    p.add_argument("--intrinsics", help="intrinsics JSON for a frame whose layout has none")
    p.set_defaults(func=cmd_inspect)


def _guess_layout(path: Path) -> tuple[str, Path]:
    """The layout of a frame path and the path to load it by (a reart frame: its folder, also when
    given its frame.json or one of its images)."""
    if path.is_dir():
        return "reart", path
    if (path.parent / "frame.json").is_file():
        return "reart", path.parent
    name = path.name.lower()
    if name.endswith(".pgm"):
        return "nyu", path
    for layout in ("tum", "sun"):   # TUM_depth_*.png / SUN_depth_*.png (docs/formats.md)
        if name.startswith(f"{layout}_"):
            return layout, path
    if (path.parent / "camera_LOV.json").is_file():
        return "ycbv", path
    return "ucn", path


def cmd_inspect(args: argparse.Namespace) -> int:
    """Load a model or a frame the way the toolkit does and summarise it (units and frames stated)."""
    import numpy as np

    path = args.path
    if path.suffix.lower() == ".urdf":
        from .model import ArticulatedModel

        model = ArticulatedModel.from_urdf(path)
        print(f"{model.name}: {len(model.links)} links, {len(model.joints)} joints, {len(model.parts)} parts "
              "(model frame = URDF root; model units)")
        for name, j in model.joints.items():
            limits = "" if j.lower is None else f" [{j.lower:.4g}, {j.upper:.4g}]"
            print(f"  joint {name}: {j.type} {j.parent} -> {j.child}, axis {np.round(j.axis, 4).tolist()}{limits}")
        for name in model.parts:
            n = model.part_norms[name]
            print(f"  part {model.part_ids[name]} {name}: NOCS centre {np.round(n.center, 4).tolist()}, "
                  f"diagonal {n.diagonal:.4g}")
        return 0
    from .rgbd import load_frame

    layout, guessed = _guess_layout(path)
    frame = load_frame(path if args.layout else guessed, args.layout or layout, intrinsics=args.intrinsics)
    d = frame.depth[np.isfinite(frame.depth)]
    K = frame.intrinsics
    print(f"{frame.name}: {K.width}x{K.height}, fx {K.fx:.2f} fy {K.fy:.2f} cx {K.cx:.2f} cy {K.cy:.2f} (pixels)")
    if d.size:
        print(f"  depth: {100 * d.size / frame.depth.size:.1f}% valid, median {np.median(d):.3f} m, "
              f"1st-99th percentile {np.percentile(d, 1):.3f}-{np.percentile(d, 99):.3f} m")
    else:
        print("  depth: no valid pixel")
    return 0


def _add_demo(sub: argparse._SubParsersAction) -> None:
    text = "render a procedural box with a hinged lid at several joint states (a first look)"
    p = sub.add_parser("demo", help=text, description=text)
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    from .demo import hinged_box_sheet

    path = hinged_box_sheet(args.out)
    print(f"wrote {path}")
    return 0


def _add_export(sub: argparse._SubParsersAction) -> None:
    text = "export a dataset for other trainers: COCO instances (RLE masks) or BOP scene folders"
    p = sub.add_parser("export", help=text, description=text)
    p.add_argument("format", choices=("coco", "bop"),
                   help="coco: instance masks as RLE; bop: BOP scene folders")
    p.add_argument("dataset", type=Path, help="dataset folder (manifest.json + shards), or one shard .tar")
    p.add_argument("--out", type=Path, required=True, help="export folder (must be empty or absent)")
    p.add_argument("--force", action="store_true", help="replace OUT if it holds an earlier export")
    p.add_argument("--parts", action="store_true",
                   help="coco: also annotations/parts.json; bop: every part is its own object")
    p.add_argument("--depth", action="store_true", help="coco: also write depth/<key>.png (uint16 mm)")
    p.add_argument("--split", default="train", help="bop: split folder name (default train)")
    p.add_argument("--depth-scale", type=float, default=1.0, help="bop: mm per depth unit (default 1.0)")
    p.add_argument("--scene-size", type=int, default=1000, help="bop: images per scene folder")
    p.add_argument("--library", type=Path,
                   help="the model library the data was made from (default: the one the manifest names); "
                        "coco: its categories give the ids; bop: its models give the PLYs and ids")
    p.add_argument("--categories", type=Path,
                   help="coco: category list file (one name per line, parts as category/link): fixes the ids")
    p.add_argument("--amodal", action="store_true", help="coco: masks are the full (amodal) silhouettes")
    p.add_argument("--polygons", action="store_true", help="coco: segmentations as polygons, not RLE")
    p.add_argument("--no-distractors", dest="distractors", action="store_false",
                   help="leave the rigid distractors out (default: annotated as category / objects 'distractor')")
    p.add_argument("--distractor-library", type=Path,
                   help="bop: the distractor library the data was made from (default: the one the manifest names)")
    p.set_defaults(func=cmd_export)


def cmd_export(args: argparse.Namespace) -> int:
    progress = sys.stderr.isatty()
    if args.format == "coco":
        from .exports.coco import export_coco

        counts = export_coco(args.dataset, args.out, parts=args.parts, depth=args.depth, amodal=args.amodal,
                             polygons=args.polygons, categories=args.categories, library=args.library,
                             include_distractors=args.distractors, force=args.force, progress=progress)
    else:
        from .exports.bop import export_bop

        counts = export_bop(args.dataset, args.out, parts=args.parts, split=args.split,
                            depth_scale=args.depth_scale, scene_size=args.scene_size, library=args.library,
                            include_distractors=args.distractors, distractor_library=args.distractor_library,
                            force=args.force, progress=progress)
    print(f"wrote {args.out} ({args.format}): " + ", ".join(f"{v} {k}" for k, v in counts.items()))
    return 0


def _add_eval(sub: argparse._SubParsersAction) -> None:
    text = "score pose predictions against a dataset: AP at rotation / translation / 3D IoU thresholds"
    p = sub.add_parser("eval", help=text, description=text)
    p.add_argument("pred", type=Path,
                   help="predictions (JSON lines or one JSON document; docs/evaluation.md)")
    p.add_argument("dataset", type=Path, help="dataset folder (manifest.json + shards), or one shard .tar")
    p.add_argument("--json", type=Path, help="also write the results as JSON here")
    p.add_argument("--iou-pose-threshold", type=float, default=0.1,
                   help="3D IoU a prediction needs to be scored on pose (default 0.1, as NOCS)")
    p.add_argument("--min-visible-px", type=int, default=1,
                   help="ground-truth parts with fewer visible pixels are ignored (default 1)")
    p.add_argument("--classes", choices=("category", "part"), default="category",
                   help="AP classes: categories, or category/part name")
    p.add_argument("--only-predicted", action="store_true",
                   help="score only the samples that have an entry in PRED")
    p.add_argument("--directed-axes", action="store_true", help="a flipped joint axis counts as 180 deg off")
    p.set_defaults(func=cmd_eval)


def cmd_eval(args: argparse.Namespace) -> int:
    import json

    from .evaluate import EvalSettings, evaluate
    from .io import atomic_write_text

    settings = EvalSettings(iou_pose_threshold=args.iou_pose_threshold, min_visible_px=args.min_visible_px,
                            classes=args.classes, only_predicted=args.only_predicted,
                            directed_axes=args.directed_axes)
    results = evaluate(args.pred, args.dataset, settings, progress=sys.stderr.isatty())
    print(results.table())
    if args.json:
        atomic_write_text(args.json, json.dumps(results.to_dict(), indent=1, sort_keys=True) + "\n")
        print(f"wrote {args.json}")
    return 0


def _add_sequence_args(p: argparse.ArgumentParser) -> None:
    """The options that say which frames of a sequence and how the model is sized: shared by
    label-sequence and click-pairs, so that a click file's frame K is label-sequence's frame K."""
    p.add_argument("sequence", type=Path, help="folder of RGB-D frames in a known layout")
    p.add_argument("--layout", required=True, help="frame layout (reart, 7scenes, ucn, tum, bop, generic, ...)")
    p.add_argument("--frames", help="START:STOP:STEP of the sequence's frames (default all)")
    p.add_argument("--pattern", help="only frame files matching this glob")
    p.add_argument("--intrinsics", help="intrinsics file for a layout without them")
    p.add_argument("--scale", type=float, default=1.0, help="metres per model unit (default 1)")


def _add_label_sequence(sub: argparse._SubParsersAction) -> None:
    text = ("label a real RGB-D video of an articulated object (clicks + ICP on the first frame, "
            "propagation, touch-ups) into shards (docs/track.md)")
    p = sub.add_parser("label-sequence", help=text, description=text)
    _add_sequence_args(p)
    p.add_argument("--model", type=Path, required=True, action="append",
                   help="exported model package (its folder or URDF); repeat for several objects, each "
                        "followed by its --clicks (instance ids 1, 2, ... in this order)")
    p.add_argument("--clicks", nargs="+", required=True, action="append", metavar="U,V:X,Y,Z",
                   help=">= 3 pairs on the first frame: pixel u,v and the model-frame point x,y,z (metres); "
                        "@FILE reads a click file (as `reart-data click-pairs` saves it); one --clicks per --model")
    p.add_argument("--joint", nargs="*", metavar="NAME=VALUE",
                   help="joint states the first fit starts from (for every model with that joint)")
    p.add_argument("--correct", action="append", metavar="[M#]K:FIX",
                   help="fix frame K and re-propagate from it: K:U,V:X,Y,Z;U,V:X,Y,Z;..., K:@FILE or K:NAME=VALUE; "
                        "M# names the model (1-based; default 1)")
    p.add_argument("--out", type=Path, required=True, help="dataset folder to write (shards + manifest.json)")
    p.add_argument("--reanchor-every", type=int, default=5, help="frames between registrations to the anchor")
    p.add_argument("--min-inlier-share", type=float, default=0.97, help="a fit below this share is poor")
    p.add_argument("--max-residual-mm", type=float, default=6.0, help="a fit above this residual is poor")
    p.add_argument("--depth-noise", default="0.0008,0.0012", metavar="S0,K",
                   help="the depth sensor's noise sigma(z) = S0 + K z^2, metres (default: Kinect-class); beyond "
                        "1.2 m the limits widen with it (residual 2.4 sigma, inlier band 4 sigma; docs/track.md)")
    p.add_argument("--keep-poor", action="store_true", help="write poor frames too (flagged in their labels)")
    p.add_argument("--force", action="store_true", help="replace a non-empty OUT")
    p.set_defaults(func=cmd_label_sequence)


def cmd_label_sequence(args: argparse.Namespace) -> int:
    from .track.cli import run_label_sequence

    return run_label_sequence(args)


def _add_click_pairs(sub: argparse._SubParsersAction) -> None:
    text = ("click the pairs of label-sequence's --clicks in the browser (a model point and its pixel), see the "
            "fit, save them as a click file (docs/track.md)")
    p = sub.add_parser("click-pairs", help=text, description=text)
    _add_sequence_args(p)
    p.add_argument("--model", type=Path, required=True, help="exported model package (its folder or URDF)")
    p.add_argument("--out", type=Path, required=True, help="click file that Save writes (for --clicks @FILE)")
    p.add_argument("--frame", type=int, default=0, help="which labelled frame (0: the first; K for --correct K:@FILE)")
    p.add_argument("--joint", nargs="*", metavar="NAME=VALUE", help="joint states the model is shown at")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    p.set_defaults(func=cmd_click_pairs)


def cmd_click_pairs(args: argparse.Namespace) -> int:
    from .track.cli import run_click_pairs

    return run_click_pairs(args)


#: The subcommands, in help order: each adds its parser (help, options, ``func``) to the subparsers.
COMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (
    _add_validate, _add_show, _add_inspect, _add_demo, _add_export, _add_eval, _add_label_sequence,
    _add_click_pairs)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="reart-data",
        description="Read, check and export reart-data datasets (shards of composited RGB-D samples "
                    "with part masks, part poses, joint labels and NOCS maps).")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress and details")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add in COMMANDS:
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_command("reart-data", args.func, args, verbose=args.verbose)


if __name__ == "__main__":
    sys.exit(main())
