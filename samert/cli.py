"""The ``samert`` command line: ``samert <group> <command> ...``.

Command groups register themselves with :func:`command_group`: a function that gets the
top-level subparsers object and adds its own parser, setting ``func`` (``args -> exit code``)
on every leaf. Add a group by writing such a function (here or in its own module, imported
below) decorated with ``@command_group``.

Exit codes: 0 success, 1 the command ran but produced nothing usable, 2 bad input or usage.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

from reart_data.errors import ReartError, run_command

GroupAdder = Callable[[argparse._SubParsersAction], None]
_GROUPS: list[GroupAdder] = []



def command_group(fn: GroupAdder) -> GroupAdder:
    """Register a function that adds a subcommand (group) to the ``samert`` parser."""
    _GROUPS.append(fn)
    return fn


def common() -> argparse.ArgumentParser:
    """Options every leaf command takes (pass as ``parents=[common()]``): --quiet, --verbose."""
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bars, warnings only")
    p.add_argument("--verbose", "-v", action="store_true", help="debug logging")
    return p


def _params(path: str | None):
    from .desk import DeskParams

    if not path:
        return DeskParams()
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise ReartError(f"cannot read ({e.strerror or e})", p) from None
    try:
        if p.suffix.lower() in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text) or {}
        else:
            data = json.loads(text)
    except Exception as e:  # noqa: BLE001 - any parse error is the user's file
        raise ReartError(f"cannot parse desk parameters ({e})", p) from None
    if not isinstance(data, dict):
        raise ReartError("desk parameters must be a mapping", p)
    return DeskParams.from_dict(data.get("desk", data))


def _parse_hint(text: str) -> tuple[str, list[float]]:
    try:
        id_, uv = text.split("=", 1)
        u, v = (float(x) for x in uv.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected ID=U,V (a desk pixel), got {text!r}") from None
    return id_, [u, v]


# ---------------------------------------------------------------------------------- backgrounds
def _cmd_import(args: argparse.Namespace) -> int:
    from .backgrounds import import_backgrounds

    rep = import_backgrounds(args.src, args.layout, args.into, pattern=args.pattern, prefix=args.prefix,
                             intrinsics=args.intrinsics, overwrite=args.overwrite,
                             progress=not args.quiet)
    print(f"imported {len(rep.added)} frame(s) into {args.into}; skipped {len(rep.skipped)}")
    for path, why in rep.skipped:
        print(f"  skipped {path}: {why}")
    return 0 if rep.added or not rep.skipped or all("already in" in w for _, w in rep.skipped) else 1


def _cmd_analyse(args: argparse.Namespace) -> int:
    from .backgrounds import BackgroundLibrary, analyse_library

    lib = BackgroundLibrary.open(args.lib)
    if args.hint:
        for id_, uv in args.hint:
            lib.record(id_).hint_pixel = uv
        lib.save()
    for id_ in args.clear_hint or []:
        lib.record(id_).hint_pixel = None
        lib.save()
    params = _params(args.params)
    results = analyse_library(lib, params, args.ids, force=args.force, progress=not args.quiet)
    ok = [r for r in results if r.ok]
    bad = [r for r in results if not r.ok]
    computed = [r for r in results if not r.cached]
    for r in results:
        if r.ok:
            d = r.desk
            print(f"  {r.id}: desk n=({d.normal[0]:+.3f},{d.normal[1]:+.3f},{d.normal[2]:+.3f}) "
                  f"d={d.offset:.3f} m, support {d.support_area_m2:.2f} m^2, "
                  f"{len(d.obstacles)} obstacles{' (cached)' if r.cached else f', {r.seconds:.2f} s'}")
    for r in bad:
        print(f"  {r.id}: SKIPPED: {r.reason}")
    timing = ""
    if computed:
        timing = f"; {sum(r.seconds for r in computed) / len(computed):.2f} s per analysed frame"
    print(f"{len(results)} frame(s): {len(ok)} usable desk(s), {len(bad)} skipped{timing}")
    return 0 if ok else 1


def _cmd_show(args: argparse.Namespace) -> int:
    from .backgrounds import BackgroundLibrary, show

    lib = BackgroundLibrary.open(args.lib)
    out = args.out or (Path(args.lib) / "show")
    paths = show(lib, args.ids, out, _params(args.params), progress=not args.quiet)
    for p in paths:
        print(p)
    return 0 if paths else 1


@command_group
def _backgrounds(sub: argparse._SubParsersAction) -> None:
    from reart_data.rgbd import LAYOUTS

    p = sub.add_parser("backgrounds", help="the library of real RGB-D backgrounds and their desks")
    s = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    imp = s.add_parser("import", parents=[common()], help="bring RGB-D captures into a library folder")
    imp.add_argument("src", help="capture folder")
    imp.add_argument("--layout", "-l", required=True, choices=sorted(LAYOUTS), help="capture layout")
    imp.add_argument("--into", required=True, metavar="LIB", help="library folder (created if missing)")
    imp.add_argument("--pattern", help="only frames whose file name matches (fnmatch), e.g. 'TUM_*'")
    imp.add_argument("--prefix", help="id prefix (default: the source folder's name)")
    imp.add_argument("--intrinsics", help="intrinsics JSON overriding the layout's")
    imp.add_argument("--overwrite", action="store_true", help="replace frames already in the library")
    imp.set_defaults(func=_cmd_import)

    an = s.add_parser("analyse", parents=[common()], aliases=["analyze"],
                      help="find (and cache) each frame's desk")
    an.add_argument("lib", help="library folder")
    an.add_argument("ids", nargs="*", help="frame ids or fnmatch patterns (default: all)")
    an.add_argument("--hint", action="append", type=_parse_hint, metavar="ID=U,V",
                    help="a pixel on the bare desk of frame ID (kept in the library); repeatable")
    an.add_argument("--clear-hint", action="append", metavar="ID", help="forget the hint of frame ID")
    an.add_argument("--params", help="desk parameters (JSON or YAML; a 'desk' mapping or the fields)")
    an.add_argument("--force", action="store_true", help="recompute even where a cached result exists")
    an.set_defaults(func=_cmd_analyse)

    sh = s.add_parser("show", parents=[common()], help="draw the desk analysis over the colour images (PNG)")
    sh.add_argument("lib", help="library folder")
    sh.add_argument("ids", nargs="*", help="frame ids or fnmatch patterns (default: all)")
    sh.add_argument("--out", "-o", help="output folder, or a .png for one frame (default LIB/show)")
    sh.add_argument("--params", help="desk parameters (as for analyse)")
    sh.set_defaults(func=_cmd_show)


# ----------------------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    from . import job_cli  # noqa: F401  (registers the generate and config groups)

    parser = argparse.ArgumentParser(prog="samert", description="SAMERT: real desks, mixed-reality data.")
    sub = parser.add_subparsers(dest="group", required=True, metavar="GROUP")
    for add in _GROUPS:
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_command("samert", args.func, args, debug=getattr(args, "verbose", False))


if __name__ == "__main__":
    sys.exit(main())
