"""The ``reartnocs`` command line.

- ``reartnocs train CONFIG [--restart] [--epochs N]``: train (resuming from ``OUT/last.pt``);
- ``reartnocs eval CKPT DATA... [--out DIR] [--jitter F] [--no-refine] [--no-rest] [--no-edges] [--limit N]
  [--models ...]``:
  predict every instance (ground-truth boxes), recover poses, print the paper's AP table and
  simple per-part errors; with ``--out``, predictions and ``report.json``;
- ``reartnocs oracle DATA... [--num-points M]``: the same with the labels in place of the network;
- ``reartnocs eval CKPT DATA... --boxes detected --detector DET``: the same from a detector's boxes;
- ``reartnocs train-detector CONFIG [--restart] [--steps N]``: train the RGB-D detector;
- ``reartnocs detect DET DATA... [--out DIR]``: detect, print the AP at IoU 0.5 per category;
- ``reartnocs predict INPUT --model CKPT --detector DET --out PRED``: raw RGB-D frames (or shards) to
  predictions and overlay pictures.

Each subcommand is ``_add_<name>(sub)``, which adds its parser and sets ``func``; :data:`COMMANDS`
lists them in help order.

Exit codes: 0 success, 2 bad input or usage, 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence

from reart_data.errors import run_command


def _train(args: argparse.Namespace) -> int:
    from .train import load_config, train

    cfg = load_config(args.config)
    if args.epochs is not None:
        cfg.train.epochs = args.epochs
    if args.out:
        cfg.out = args.out
    state = train(cfg, resume=not args.restart, progress=not args.quiet)
    if state["history"]:
        print(json.dumps(state["history"][-1]))
    return 0


REST_HELP = ("do not keep upright the objects of the categories that rest upright on the desk in the "
             "checkpoint's validation labels (docs/reartnocs.md)")
EDGES_HELP = ("do not turn the upright objects onto the vertical faces seen in the depth (docs/reartnocs.md, "
              "'Side faces')")


def _print_report(report: dict) -> None:
    for folder, entry in report["datasets"].items():
        print(f"== {folder}")
        print(entry["table"])
        simple = {k: v for k, v in entry["simple"].items() if k != "by_category"}
        print("simple:", json.dumps(simple))
        for cat, st in entry["simple"].get("by_category", {}).items():
            print(f"  {cat}: {json.dumps(st)}")


def _eval_options(args: argparse.Namespace) -> dict:
    return {"out": args.out, "jitter": args.jitter, "refine": not args.no_refine, "limit": args.limit,
            "batch_size": args.batch_size, "models": set(args.models) if args.models else None,
            "exclude": set(args.exclude) if args.exclude else None, "progress": not args.quiet,
            "rest": not getattr(args, "no_rest", False), "edges": not getattr(args, "no_edges", False)}


def _eval(args: argparse.Namespace) -> int:
    from reart_data.errors import InputError

    from .train import evaluate_checkpoint

    if args.boxes == "gt":
        _print_report(evaluate_checkpoint(args.ckpt, args.data, **_eval_options(args)))
        return 0
    from .detector_pipeline import evaluate_detected

    if not args.detector:
        raise InputError("--boxes detected needs --detector (OUT/last.pt of `reartnocs train-detector`)")
    if args.models or args.exclude or args.jitter:
        raise InputError("--models, --exclude and --jitter are for ground-truth boxes only")
    report = evaluate_detected(args.ckpt, args.detector, args.data, out=args.out, refine=not args.no_refine,
                               limit=args.limit, batch_size=args.batch_size, min_score=args.min_score,
                               progress=not args.quiet, rest=not args.no_rest, edges=not args.no_edges)
    for entry in report["datasets"].values():
        entry["table"] = "detector, AP at IoU 0.5:\n" + entry["detection"]["table"] + "\n\n" + entry["table"]
    _print_report(report)
    return 0


def _oracle(args: argparse.Namespace) -> int:
    from .data import CropParams
    from .train import evaluate_checkpoint

    crop = CropParams(num_points=args.num_points, max_parts=args.max_parts)
    _print_report(evaluate_checkpoint(None, args.data, crop=crop, **_eval_options(args)))
    return 0


def _add_eval_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("data", nargs="+", help="dataset folders (scored one by one)")
    p.add_argument("--out", default=None, help="folder for predictions_*.jsonl and report.json")
    p.add_argument("--jitter", type=float, default=0.0, help="box jitter (fraction of the box size)")
    p.add_argument("--no-refine", action="store_true", help="no kinematic refinement")
    p.add_argument("--limit", type=int, default=0, help="at most this many instances per dataset")
    p.add_argument("--batch-size", type=int, default=16, help="instances per forward pass")
    p.add_argument("--models", nargs="*", default=None, help="only these model ids")
    p.add_argument("--exclude", nargs="*", default=None, help="not these model ids")


def _add_train(sub: argparse._SubParsersAction) -> None:
    t = sub.add_parser("train", help="train from a YAML config (resumes from OUT/last.pt)")
    t.add_argument("config", help="training config (YAML: data, model, train, out)")
    t.add_argument("--restart", action="store_true", help="ignore an existing checkpoint")
    t.add_argument("--epochs", type=int, default=None, help="override train.epochs")
    t.add_argument("--out", default=None, help="override the config's out folder")
    t.set_defaults(func=_train)


def _add_eval(sub: argparse._SubParsersAction) -> None:
    e = sub.add_parser("eval", help="evaluate a checkpoint on dataset folders (ground-truth or detected boxes)",
                       description="Predict every labelled instance, recover the part poses, print the "
                                   "paper's AP table and simple per-part errors.")
    e.add_argument("ckpt", help="a checkpoint (OUT/last.pt of `reartnocs train`)")
    _add_eval_options(e)
    e.add_argument("--boxes", choices=("gt", "detected"), default="gt",
                   help="crop ground-truth boxes, or the boxes of --detector (--limit then counts images)")
    e.add_argument("--detector", default=None, help="a detector checkpoint (OUT/last.pt of `reartnocs train-detector`)")
    e.add_argument("--min-score", type=float, default=0.3, help="detections below this score are not posed")
    e.add_argument("--no-rest", action="store_true", help=REST_HELP)
    e.add_argument("--no-edges", action="store_true", help=EDGES_HELP)
    e.set_defaults(func=_eval)


def _add_oracle(sub: argparse._SubParsersAction) -> None:
    o = sub.add_parser("oracle", help="the same evaluation with the labels in place of the network",
                       description="Pose recovery from ground-truth segmentation, NOCS and joint labels "
                                   "on the same crops: the ceiling of what a perfect network scores.")
    _add_eval_options(o)
    o.add_argument("--num-points", type=int, default=1024, help="points per crop (the network's M)")
    o.add_argument("--max-parts", type=int, default=8, help="most parts per model (the network's K)")
    o.set_defaults(func=_oracle)


def _train_detector(args: argparse.Namespace) -> int:
    from .detector import load_detector_config, train_detector

    cfg = load_detector_config(args.config)
    if args.steps is not None:
        cfg.train.steps = args.steps
    if args.out:
        cfg.out = args.out
    state = train_detector(cfg, resume=not args.restart, progress=not args.quiet)
    if state["history"]:
        print(json.dumps(state["history"][-1]))
    for folder, entry in state.get("val", {}).items():
        print(f"== {folder}\n{entry['table']}")
    return 0


def _add_train_detector(sub: argparse._SubParsersAction) -> None:
    t = sub.add_parser("train-detector", help="train the RGB-D detector from a YAML config (resumes from OUT/last.pt)")
    t.add_argument("config", help="detector config (YAML: data, model, train, test, out)")
    t.add_argument("--restart", action="store_true", help="ignore an existing checkpoint")
    t.add_argument("--steps", type=int, default=None, help="override train.steps (the budget)")
    t.add_argument("--out", default=None, help="override the config's out folder")
    t.set_defaults(func=_train_detector)


def _detect(args: argparse.Namespace) -> int:
    from reart_data.io import atomic_write_text

    from .detector import detection_report, load_detector

    det = load_detector(args.detector)
    if args.score_threshold is not None:
        det.cfg.test.score_threshold = args.score_threshold
    report = detection_report(det, args.data, limit=args.limit, out=args.out, progress=not args.quiet)
    for folder, entry in report.items():
        print(f"== {folder}\n{entry['table']}")
    if args.out:
        atomic_write_text(f"{args.out}/report.json", json.dumps({"detector": args.detector, "datasets": report},
                                                                indent=1) + "\n")
    return 0


def _add_detect(sub: argparse._SubParsersAction) -> None:
    d = sub.add_parser("detect", help="detect instances in dataset folders; AP at IoU 0.5 per category",
                       description="Run the detector on every sample and score its boxes against the labels' "
                                   "bbox_visible (reart_data.evaluate.evaluate_detections).")
    d.add_argument("detector", help="a detector checkpoint (OUT/last.pt of `reartnocs train-detector`)")
    d.add_argument("data", nargs="+", help="dataset folders (scored one by one)")
    d.add_argument("--out", default=None, help="folder for detections_*.jsonl and report.json")
    d.add_argument("--limit", type=int, default=0, help="at most this many images per dataset")
    d.add_argument("--score-threshold", type=float, default=None, help="override test.score_threshold")
    d.set_defaults(func=_detect)


def _predict(args: argparse.Namespace) -> int:
    from .detector_pipeline import predict

    preds = predict(args.input, args.model, args.detector, args.out, layout=args.layout, intrinsics=args.intrinsics,
                    pattern=args.pattern, limit=args.limit, min_score=args.min_score, refine=not args.no_refine,
                    rest=not args.no_rest, edges=not args.no_edges)
    for key, insts in preds.items():
        print(f"{key}: " + ", ".join(f"{i['category']} {i['score']:.2f} ({len(i['parts'])} parts)" for i in insts))
    return 0


def _add_predict(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("predict", help="RGB-D frames (any layout) or shards -> part poses and overlay pictures",
                       description="Detect, crop, segment into parts, NOCS, joints, poses: writes "
                                   "OUT/predictions.jsonl (reart-data/predictions/1) and OUT/overlay_KEY.png "
                                   "per frame.")
    p.add_argument("input", help="a frame (reart folder or a depth/colour file), a capture folder, a dataset "
                                 "folder or a shard")
    p.add_argument("--model", required=True, help="pose checkpoint (OUT/last.pt of `reartnocs train`)")
    p.add_argument("--detector", required=True, help="detector checkpoint (OUT/last.pt of `reartnocs train-detector`)")
    p.add_argument("--out", required=True, help="output folder (replaced atomically)")
    p.add_argument("--layout", default="reart", help="layout of raw frames (reart_data.rgbd.LAYOUTS)")
    p.add_argument("--intrinsics", default=None, help="intrinsics file or 'fx,fy,cx,cy' (layouts that take them)")
    p.add_argument("--pattern", default=None, help="file-name filter of a capture folder's frames")
    p.add_argument("--limit", type=int, default=0, help="at most this many frames")
    p.add_argument("--min-score", type=float, default=0.3, help="detections below this score are not posed")
    p.add_argument("--no-refine", action="store_true", help="no kinematic refinement")
    p.add_argument("--no-rest", action="store_true", help=REST_HELP)
    p.add_argument("--no-edges", action="store_true", help=EDGES_HELP)
    p.set_defaults(func=_predict)


#: The subcommands, in help order: each adds its parser to the subparsers.
COMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (
    _add_train, _add_eval, _add_oracle, _add_train_detector, _add_detect, _add_predict)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="reartnocs",
                                 description="ReArtNOCS: train and evaluate on reart-data shards")
    ap.add_argument("--quiet", "-q", action="store_true", help="no progress bars, warnings only")
    ap.add_argument("--verbose", "-v", action="store_true", help="debug logging")
    sub = ap.add_subparsers(dest="command", required=True)
    for add in COMMANDS:
        add(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_command("reartnocs", args.func, args, verbose=not args.quiet, debug=args.verbose)


if __name__ == "__main__":
    raise SystemExit(main())
