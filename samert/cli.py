"""The ``samert`` command line: ``samert <group> <command> ...``.

Each group is a function ``_add_<group>(sub)`` that adds its parser to the top-level subparsers
and sets ``func`` (``args -> exit code``) on every leaf command; :data:`GROUPS` lists them in
help order. A new group is one such function and one more entry in :data:`GROUPS`.

Exit codes: 0 success, 1 the command ran but produced nothing usable, 2 bad input or usage.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

from reart_data.errors import InputError, ReartError, run_command
from reart_data.io import atomic_write_text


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


def _parse_up(text: str) -> list[float]:
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 3:
        raise argparse.ArgumentTypeError(f"expected X,Y,Z (an up vector), got {text!r}")
    return v


def _parse_uv(text: str) -> list[float]:
    try:
        u, v = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected U,V (a pixel), got {text!r}") from None
    return [u, v]


def _parse_param(text: str) -> tuple[str, object]:
    """``K=V``: V read as YAML (numbers, null, [lists]); ``a,b,c`` is a list of numbers."""
    import yaml

    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE (a desk parameter), got {text!r}")
    try:
        if "," in value and not value.strip().startswith("["):
            return key, [float(x) for x in value.split(",")]
        return key, yaml.safe_load(value)
    except (ValueError, yaml.YAMLError):
        raise argparse.ArgumentTypeError(f"cannot read the value of {key!r}: {value!r}") from None


# ---------------------------------------------------------------------------------- backgrounds
def _cmd_import(args: argparse.Namespace) -> int:
    from .backgrounds import import_backgrounds

    rep = import_backgrounds(args.src, args.layout, args.into, pattern=args.pattern, prefix=args.prefix,
                             intrinsics=args.intrinsics, overwrite=args.overwrite,
                             progress=not args.quiet and sys.stderr.isatty(), depth_scale=args.depth_scale,
                             color_pattern=args.color_pattern, depth_pattern=args.depth_pattern,
                             up=args.up, up_frame=args.up_frame)
    print(f"imported {len(rep.added)} frame(s) into {args.into}; skipped {len(rep.skipped)}")
    for path, why in rep.skipped:
        print(f"  skipped {path}: {why}")
    return 0 if rep.added or not rep.skipped or all("already in" in w for _, w in rep.skipped) else 1


def _cmd_analyse(args: argparse.Namespace) -> int:
    from .backgrounds import BackgroundLibrary, analyse_library, analysis_table

    lib = BackgroundLibrary.open(args.lib)
    if args.hint:
        for id_, uv in args.hint:
            lib.record(id_).hint_pixel = uv
        lib.save()
    for id_ in args.clear_hint or []:
        lib.record(id_).hint_pixel = None
        lib.save()
    params = _params(args.params)
    results = analyse_library(lib, params, args.ids, force=args.force, progress=not args.quiet and sys.stderr.isatty())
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
    print()
    print(analysis_table(results))
    return 0 if ok else 1


def _cmd_set(args: argparse.Namespace) -> int:
    from .backgrounds import BackgroundLibrary, set_overrides

    lib = BackgroundLibrary.open(args.lib)
    rec = set_overrides(lib, args.frame, hint=args.hint, clear_hint=args.clear_hint,
                        params=dict(args.param or []), clear_params=args.clear_params)
    print(f"{rec.id}: hint {rec.hint_pixel}, desk parameters {rec.params or '{}'}")
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    from .backgrounds import BackgroundLibrary, show

    lib = BackgroundLibrary.open(args.lib)
    out = args.out or (Path(args.lib) / "show")
    paths = show(lib, args.ids, out, _params(args.params), progress=not args.quiet and sys.stderr.isatty())
    for p in paths:
        print(p)
    return 0 if paths else 1


def _add_backgrounds(sub: argparse._SubParsersAction) -> None:
    from reart_data.rgbd import LAYOUTS

    p = sub.add_parser("backgrounds", help="the library of real RGB-D backgrounds and their desks")
    s = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    imp = s.add_parser("import", parents=[common()], help="bring RGB-D captures into a library folder")
    imp.add_argument("src", help="capture folder")
    imp.add_argument("--layout", "-l", required=True, choices=sorted(LAYOUTS), help="capture layout")
    imp.add_argument("--into", required=True, metavar="LIB", help="library folder (created if missing)")
    imp.add_argument("--pattern", help="only frames whose file name matches (fnmatch), e.g. 'TUM_*'")
    imp.add_argument("--prefix", help="id prefix (default: the source folder's name)")
    imp.add_argument("--intrinsics", help="intrinsics overriding the layout's: a file in any known format "
                     "(JSON: ours/UCN/YCB-Video/Open3D/BOP camera.json; 3x3 K .txt or .npy) or fx,fy,cx,cy")
    imp.add_argument("--depth-scale", type=float, metavar="M",
                     help="generic layout: metres per stored depth unit (0.001 for mm; .npy/.exr floats are m)")
    imp.add_argument("--color-pattern", metavar="GLOB", help="generic layout: colour files, one '*' = the "
                     "frame key, relative to SRC (e.g. 'rgb/*.jpg'); with --depth-pattern")
    imp.add_argument("--depth-pattern", metavar="GLOB", help="generic layout: depth files (e.g. 'depth/*.png')")
    imp.add_argument("--up", type=_parse_up, metavar="X,Y,Z",
                     help="the up direction (against gravity) of every frame, in --up-frame")
    imp.add_argument("--up-frame", choices=("camera", "world"), default="camera",
                     help="frame of --up: the camera (OpenCV: x right, y down, z forward) or the "
                     "capture's world frame (needs camera poses: 7scenes, bop, graspnet)")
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

    st = s.add_parser("set", parents=[common()],
                      help="store a frame's desk hint pixel and desk parameters in the library",
                      description="Overrides for one frame, kept in LIB/library.json and part of its "
                                  "analysis cache key: the hint (a pixel on the bare desk) and desk "
                                  "parameters (samert.desk.DeskParams fields, e.g. up=0,0,-1 for a camera "
                                  "looking straight down, or look_down_deg=90). `analyse` and `samert "
                                  "generate` use them on top of the job's `desk:` section.")
    st.add_argument("lib", help="library folder")
    st.add_argument("frame", help="frame id")
    st.add_argument("--hint", type=_parse_uv, metavar="U,V", help="a pixel on the bare desk")
    st.add_argument("--clear-hint", action="store_true", help="forget the frame's hint")
    st.add_argument("--param", action="append", type=_parse_param, metavar="NAME=VALUE",
                    help="a desk parameter for this frame (repeatable; VALUE as YAML, a,b,c a list)")
    st.add_argument("--clear-params", action="store_true", help="drop the frame's stored parameters first")
    st.set_defaults(func=_cmd_set)

    sh = s.add_parser("show", parents=[common()], help="draw the desk analysis over the colour images (PNG)")
    sh.add_argument("lib", help="library folder")
    sh.add_argument("ids", nargs="*", help="frame ids or fnmatch patterns (default: all)")
    sh.add_argument("--out", "-o", help="output folder, or a .png for one frame (default LIB/show)")
    sh.add_argument("--params", help="desk parameters (as for analyse)")
    sh.set_defaults(func=_cmd_show)


# ---------------------------------------------------------------------- generate, config, demo
def _cmd_generate(args: argparse.Namespace) -> int:
    from .config import load_config
    from .job import WorkerBug, WorkerDied, generate

    cfg = load_config(args.config, overrides={"images": args.images, "seed": args.seed, "workers": args.workers})
    try:
        summary = generate(cfg, args.out, workers=args.workers,
                           progress=not args.quiet and sys.stderr.isatty(), executor=args.executor)
    except WorkerDied as e:
        print(f"samert: error: {e}", file=sys.stderr)
        return 1
    except WorkerBug as e:
        log_path = Path(args.out) / "worker-error.log"
        try:
            atomic_write_text(log_path, e.traceback)
            kept = f"; the traceback is in {log_path}"
        except OSError:
            kept = ""
        print(e.traceback, file=sys.stderr, end="")
        print(f"samert: error: {e} (a bug, not your input: please report it{kept})", file=sys.stderr)
        return 1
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


def _add_generate(sub: argparse._SubParsersAction) -> None:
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


def _add_config(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("config", help="job configs")
    s = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    init = s.add_parser("init", parents=[common()], help="write a commented default job config")
    init.add_argument("out", nargs="?", default="samert.yaml", help="file to write (default samert.yaml)")
    init.add_argument("--force", action="store_true", help="overwrite an existing file")
    init.set_defaults(func=_cmd_config_init)


DEMO_README = """\
# A reart-data demo dataset

Made by `make demo` ({command}): {images} composited RGB-D images of the bundled articulated
models ({models}) dropped with physics onto {n_bg} desk(s) ({backgrounds}){distractors}.

- `000000.tar`, ...: the shards (webdataset-style tar: per sample `.rgb.png`, `.depth.png` (uint16 mm),
  `.instance.png`, `.part.png` (uint16 ids), `.nocs.exr` (float32), `.nocs.png`, `.json` labels).
- `manifest.json`: the job's config, seed, package versions, models, backgrounds, split, counts and
  a SHA-256 per shard.
- `contact_sheet.png`: some samples (the ones showing the most models), one per row: RGB | depth |
  part masks (distractors grey) | NOCS | labels (3D part boxes, part axes, joint axes).
- `validate.txt`: the output of `reart-data validate` on this folder.

Read it in Python: `from reart_data.shards import iter_samples; for s in iter_samples("{out}"): ...`
Every field is described in docs/labels.md of the reart-data repository.
"""


def showcase(dataset: Path, n: int) -> set[str]:
    """The keys of ``n`` samples of ``dataset`` that together show the most different models and
    distractors: greedily the sample adding most not yet shown (ties: the earliest), at most one
    per background frame while others remain. Deterministic; labels only are read."""
    from reart_data.shards import iter_labels

    shown = {}
    for key, lab in iter_labels(dataset):
        ids = {i["model_id"] for i in lab.get("instances", [])} | {d["model_id"] for d in lab.get("distractors", [])}
        shown[key] = (ids, lab.get("background", {}).get("id"))
    chosen: list[str] = []
    seen_ids: set[str] = set()
    seen_bg: set = set()
    while len(chosen) < min(n, len(shown)):
        rest = [k for k in shown if k not in chosen]
        fresh = [k for k in rest if shown[k][1] not in seen_bg] or rest
        best = max(fresh, key=lambda k: (len(shown[k][0] - seen_ids), -rest.index(k)))
        chosen.append(best)
        seen_ids |= shown[best][0]
        seen_bg.add(shown[best][1])
        if len(seen_bg) == len({bg for _, bg in shown.values()}):
            seen_bg = set()
    return set(chosen)


def _cmd_demo(args: argparse.Namespace) -> int:
    from reart_data.draw import contact_sheet
    from reart_data.image_io import save_color
    from reart_data.shards import iter_samples
    from reart_data.validate import Thresholds, validate

    from .config import load_config
    from .job import cpu_count, generate
    from .worker import detect_layout

    repo = Path(__file__).resolve().parents[1]
    cfg = load_config(args.config or repo / "configs" / "demo.yaml")
    if args.backgrounds:
        layout = args.layout or detect_layout(args.backgrounds)
        cfg.backgrounds.library = str(Path(args.backgrounds).resolve())
        cfg.backgrounds.layout = "reart" if layout == "library" else layout
        cfg.backgrounds.ids = []
    out = Path(args.out)
    summary = generate(cfg, out, workers=args.workers or cpu_count(), progress=sys.stderr.isatty())
    print(summary.text())
    report = validate(out)
    lines = [report.table(Thresholds()), *(f"FAIL {f}" for f in report.failures),
             "validate: OK" if report.ok else "validate: FAILED"]
    atomic_write_text(out / "validate.txt", "\n".join(lines) + "\n")
    print("\n".join(lines))
    keys = showcase(out, args.sheet)
    samples = []
    for s in iter_samples(out):
        if s.key in keys:
            samples.append(s)
        if len(samples) == len(keys):
            break
    save_color(out / "contact_sheet.png", contact_sheet(samples))
    manifest = json.loads((out / "manifest.json").read_text())
    models = manifest["models"]["used"]
    atomic_write_text(out / "README.md", DEMO_README.format(
        command="samert demo" + (f" --backgrounds {args.backgrounds}" if args.backgrounds else ""),
        images=cfg.images, models=", ".join(models[:8]) + (", ..." if len(models) > 8 else ""),
        n_bg=len(manifest["backgrounds"]), backgrounds=cfg.backgrounds.library, out=out,
        distractors=(f", with real scanned rigid distractors from {cfg.distractors.library} beside them (labelled"
                     " as `distractors`: masks and poses, no parts, joints or NOCS)") if cfg.has_distractors else ""))
    print(f"demo dataset: {out} (README.md, contact_sheet.png, validate.txt)")
    return 0 if report.ok else 1


def _add_demo(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo", parents=[common()], help="the main job on the bundled assets: generate, validate, sheet",
        description="Generate ~50 images from the bundled models and backgrounds (or your own captures "
                    "with --backgrounds), validate them and draw a contact sheet.")
    p.add_argument("--out", "-o", default="out/demo", help="dataset folder (default out/demo)")
    p.add_argument("--config", help="job config (default configs/demo.yaml)")
    p.add_argument("--backgrounds", help="a folder of real RGB-D captures (layout detected) or a library")
    p.add_argument("--layout", help="layout of --backgrounds when it cannot be detected")
    p.add_argument("--workers", "-j", type=int, help="worker processes (default: all cores)")
    p.add_argument("--sheet", type=int, default=6, help="samples on the contact sheet")
    p.set_defaults(func=_cmd_demo)


# ----------------------------------------------------------------------------------------- main
#: The command groups, in help order: each adds its parser to the top-level subparsers.
GROUPS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (
    _add_backgrounds, _add_generate, _add_config, _add_demo)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="samert", description="SAMERT: real desks, mixed-reality data.")
    sub = parser.add_subparsers(dest="group", required=True, metavar="GROUP")
    for add in GROUPS:
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_command("samert", args.func, args, debug=getattr(args, "verbose", False))


if __name__ == "__main__":
    sys.exit(main())
