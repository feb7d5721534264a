"""``reart-data``: the trainers' command line — validate, show, export, eval (and the demo).

Each subcommand is ``_<name>_args(parser)`` + ``cmd_<name>(args) -> int``, listed in :data:`COMMANDS`.
User errors (:class:`~reart_data.errors.ReartError`) print one line and exit 2; no tracebacks.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable
from pathlib import Path

from .errors import ReartError

log = logging.getLogger("reart_data")

def _validate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", type=Path, help="dataset folder (manifest.json + shards)")
    p.add_argument("--nocs-median-mm", type=float, default=1.0, help="limit on the NOCS reprojection median")
    p.add_argument("--nocs-p99-mm", type=float, default=3.0, help="limit on its 99th percentile")
    p.add_argument("--max-failures", type=int, default=20, help="failures printed (all are counted)")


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


def _show_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", type=Path, help="dataset folder, or one shard .tar")
    p.add_argument("key", nargs="*", help="sample keys (default: the first sample)")
    p.add_argument("--out", type=Path, default=Path("show.png"), help="PNG to write (default show.png)")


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


def _demo_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")


def cmd_demo(args: argparse.Namespace) -> int:
    from .demo import hinged_box_sheet

    path = hinged_box_sheet(args.out)
    print(f"wrote {path}")
    return 0


Command = tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]
# name -> (help, add_arguments, run); a new subcommand is one more line here.
COMMANDS: dict[str, Command] = {
    "validate": ("re-derive every label from the pixels; exit non-zero on any disagreement",
                 _validate_args, cmd_validate),
    "show": ("draw samples' overlays (masks, part axes, 3D boxes, joint axes) into a PNG",
             _show_args, cmd_show),
    "demo": ("render a procedural box with a hinged lid at several joint states (a first look)",
             _demo_args, cmd_demo),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="reart-data",
        description="Read, check and export reart-data datasets (shards of composited RGB-D samples "
                    "with part masks, part poses, joint labels and NOCS maps).")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress and details")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (help_, add_args, run) in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        add_args(p)
        p.set_defaults(run=run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.run(args) or 0)
    except ReartError as e:
        print(f"reart-data: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("reart-data: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
