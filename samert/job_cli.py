"""``samert generate`` and ``samert config init``: the dataset builders' commands."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from reart_data.errors import InputError
from reart_data.io import atomic_write_text

from .cli import command_group, common


def _cmd_generate(args: argparse.Namespace) -> int:
    from .config import load_config
    from .job import generate

    cfg = load_config(args.config)
    if args.images is not None:
        cfg.images = args.images
    if args.seed is not None:
        cfg.seed = args.seed
    summary = generate(cfg, args.out, workers=args.workers, progress=not args.quiet and sys.stderr.isatty(),
                       executor=args.executor)
    if not args.quiet:
        print(summary.text())
        print(f"dataset: {args.out} (check it: reart-data validate {args.out})")
    return 0


def _cmd_config_init(args: argparse.Namespace) -> int:
    from .config import DEFAULT_YAML

    out = Path(args.out)
    if out.exists() and not args.force:
        raise InputError("exists; use --force to overwrite it", out)
    atomic_write_text(out, DEFAULT_YAML)
    print(f"wrote {out}: edit it, then run: samert generate {out} --out DATASET")
    return 0


@command_group
def _generate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "generate", parents=[common()], help="run a generation job: config -> dataset of shards",
        description="Make a dataset from a job config (see `samert config init`). Resumable: rerun the "
                    "same command after an interruption (even kill -9) to finish it; the result is "
                    "byte-identical to an uninterrupted run with any number of workers.")
    p.add_argument("config", help="job config (YAML)")
    p.add_argument("--out", "-o", required=True, type=Path, help="dataset folder (created; resumed if it "
                   "holds the same job)")
    p.add_argument("--workers", "-j", type=int, help="worker processes (default: the config's)")
    p.add_argument("--executor", choices=["local", "ray"], default="local",
                   help="local processes (default) or a Ray cluster (RAY_ADDRESS; needs reart-data[ray])")
    p.add_argument("--images", type=int, help="override the config's number of images")
    p.add_argument("--seed", type=int, help="override the config's seed")
    p.set_defaults(func=_cmd_generate)


@command_group
def _config(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("config", help="job configs")
    s = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    init = s.add_parser("init", parents=[common()], help="write a commented default job config")
    init.add_argument("out", nargs="?", default="samert.yaml", help="file to write (default samert.yaml)")
    init.add_argument("--force", action="store_true", help="overwrite an existing file")
    init.set_defaults(func=_cmd_config_init)
