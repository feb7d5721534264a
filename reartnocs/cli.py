"""The ``reartnocs`` command line.

- ``reartnocs train CONFIG [--restart] [--epochs N]``: train (resuming from ``OUT/last.pt``);
- ``reartnocs eval CKPT DATA... [--out DIR] [--jitter F] [--no-refine] [--limit N] [--models ...]``:
  predict every instance (ground-truth boxes), recover poses, print the paper's AP table and
  simple per-part errors; with ``--out``, predictions and ``report.json``.

Exit codes: 0 success, 2 bad input or usage.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Sequence

from reart_data.errors import ReartError

log = logging.getLogger("reartnocs")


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


def _eval(args: argparse.Namespace) -> int:
    from .train import evaluate_checkpoint

    report = evaluate_checkpoint(args.ckpt, args.data, out=args.out, jitter=args.jitter,
                                 refine=not args.no_refine, limit=args.limit, batch_size=args.batch_size,
                                 models=set(args.models) if args.models else None,
                                 exclude=set(args.exclude) if args.exclude else None, progress=not args.quiet)
    for folder, entry in report["datasets"].items():
        print(f"== {folder}")
        if "table" in entry:
            print(entry["table"])
        simple = {k: v for k, v in entry["simple"].items() if k != "by_category"}
        print("simple:", json.dumps(simple))
        for cat, st in entry["simple"].get("by_category", {}).items():
            print(f"  {cat}: {json.dumps(st)}")
    return 0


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
    e = sub.add_parser("eval", help="evaluate a checkpoint on dataset folders")
    e.add_argument("ckpt")
    e.add_argument("data", nargs="+")
    e.add_argument("--out", default=None, help="folder for predictions_*.jsonl and report.json")
    e.add_argument("--jitter", type=float, default=0.0, help="box jitter (fraction of the box size)")
    e.add_argument("--no-refine", action="store_true", help="no kinematic refinement")
    e.add_argument("--limit", type=int, default=0, help="at most this many instances per dataset")
    e.add_argument("--batch-size", type=int, default=16)
    e.add_argument("--models", nargs="*", default=None, help="only these model ids")
    e.add_argument("--exclude", nargs="*", default=None, help="not these model ids")
    e.set_defaults(func=_eval)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    level = logging.DEBUG if args.verbose else logging.WARNING if args.quiet else logging.INFO
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except ReartError as e:
        print(f"reartnocs: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
