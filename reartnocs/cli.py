"""The ``reartnocs`` command line.

- ``reartnocs train CONFIG [--restart] [--epochs N]``: train (resuming from ``OUT/last.pt``);
- ``reartnocs eval CKPT DATA... [--out DIR] [--jitter F] [--no-refine] [--limit N] [--models ...]``:
  predict every instance (ground-truth boxes), recover poses, print the paper's AP table and
  simple per-part errors; with ``--out``, predictions and ``report.json``;
- ``reartnocs oracle DATA... [--num-points M]``: the same with the labels in place of the network.

Exit codes: 0 success, 2 bad input or usage, 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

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
            "exclude": set(args.exclude) if args.exclude else None, "progress": not args.quiet}


def _eval(args: argparse.Namespace) -> int:
    from .train import evaluate_checkpoint

    _print_report(evaluate_checkpoint(args.ckpt, args.data, **_eval_options(args)))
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
    p.add_argument("--batch-size", type=int, default=16)
    p.add_argument("--models", nargs="*", default=None, help="only these model ids")
    p.add_argument("--exclude", nargs="*", default=None, help="not these model ids")


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="reartnocs",
                                 description="ReArtNOCS: train and evaluate on reart-data shards")
    ap.add_argument("--quiet", "-q", action="store_true", help="no progress bars, warnings only")
    ap.add_argument("--verbose", "-v", action="store_true", help="debug logging")
    sub = ap.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train from a YAML config (resumes from OUT/last.pt)")
    t.add_argument("config")
    t.add_argument("--restart", action="store_true", help="ignore an existing checkpoint")
    t.add_argument("--epochs", type=int, default=None, help="override train.epochs")
    t.add_argument("--out", default=None, help="override the config's out folder")
    t.set_defaults(func=_train)
    e = sub.add_parser("eval", help="evaluate a checkpoint on dataset folders (ground-truth boxes)",
                       description="Predict every labelled instance, recover the part poses, print the "
                                   "paper's AP table and simple per-part errors.")
    e.add_argument("ckpt", help="a checkpoint (OUT/last.pt of `reartnocs train`)")
    _add_eval_options(e)
    e.set_defaults(func=_eval)
    o = sub.add_parser("oracle", help="the same evaluation with the labels in place of the network",
                       description="Pose recovery from ground-truth segmentation, NOCS and joint labels "
                                   "on the same crops: the ceiling of what a perfect network scores.")
    _add_eval_options(o)
    o.add_argument("--num-points", type=int, default=1024, help="points per crop (the network's M)")
    o.add_argument("--max-parts", type=int, default=8, help="most parts per model (the network's K)")
    o.set_defaults(func=_oracle)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return run_command("reartnocs", args.func, args, verbose=not args.quiet, debug=args.verbose)


if __name__ == "__main__":
    raise SystemExit(main())
