"""``reart-data label-sequence``: what the subcommand runs (its options are in :mod:`reart_data.cli`)."""

from __future__ import annotations

import argparse
import logging
import time

from ..errors import InputError

log = logging.getLogger(__name__)


def parse_slice(text: str | None) -> slice:
    """``START:STOP:STEP`` (any part may be empty) -> a slice of the sequence's frames."""
    if not text:
        return slice(None)
    parts = text.split(":")
    try:
        vals = [int(p) if p else None for p in parts]
    except ValueError:
        vals = []
    if not 1 <= len(vals) <= 3 or (len(vals) == 3 and vals[2] is not None and vals[2] <= 0):
        raise InputError(f"--frames {text!r}: expected START:STOP:STEP (integers, STEP > 0)")
    if len(vals) == 1:
        return slice(vals[0], vals[0] + 1 if vals[0] is not None else None)
    return slice(*vals)


def _split_model_number(text: str, n_models: int) -> tuple[int, str]:
    """``"M#REST"`` -> ``(M - 1, REST)`` (M counts ``--model`` from 1); no ``#``: the first model."""
    head, sep, rest = str(text).partition("#")
    if not sep:
        return 0, str(text)
    try:
        m = int(head)
    except ValueError:
        m = 0
    if not 1 <= m <= n_models:
        raise InputError(f"{text!r}: M# must name one of the {n_models} --model (1 to {n_models})")
    return m - 1, rest


def run_label_sequence(args: argparse.Namespace) -> int:
    from ..model import ArticulatedModel
    from ..rgbd import list_frames, load_frame
    from . import _floats, parse_clicks, parse_correction, parse_states
    from .clicks import expand_clicks
    from .fit import FitSettings, ModelFitter
    from .output import Tracked, model_ref, write_labels
    from .propagate import Correction, SequenceLabeller, TrackSettings

    model_args, click_args = list(args.model), list(args.clicks)
    if len(click_args) != len(model_args):
        raise InputError(f"{len(model_args)} --model but {len(click_args)} --clicks: each model takes its own "
                         "--clicks, in the same order")
    refs = [model_ref(m) for m in model_args]
    models = [ArticulatedModel.from_urdf(r.urdf) for r in refs]
    given = parse_states(args.joint or [])
    unknown = [n for n in given if not any(n in m.movable_joints for m in models)]
    if unknown:
        names = sorted({j for m in models for j in m.movable_joints})
        raise InputError(f"no actuated joint named {unknown[0]!r} (joints: {', '.join(names)})", refs[0].urdf)
    corrections: list[dict[int, Correction]] = []
    all_clicks, all_states = [], []
    for model, texts in zip(models, click_args, strict=True):
        clicks, file_states = expand_clicks(texts)
        uv, xyz = parse_clicks(clicks)
        q0 = {**parse_states(file_states), **{n: v for n, v in given.items() if n in model.movable_joints}}
        corrections.append({0: Correction(uv, xyz, q0)})
        all_clicks.append(clicks)
        all_states.append(file_states)
    for text in args.correct or []:
        m, rest = _split_model_number(text, len(models))
        k, c = parse_correction(rest)
        if k == 0:
            raise InputError(f"correction {text!r}: frame 0 takes --clicks and --joint, not --correct")
        corrections[m][k] = c
    paths = list_frames(args.sequence, args.layout, args.pattern)[parse_slice(args.frames)]
    if not paths:
        raise InputError(f"no {args.layout} frames here (with --frames {args.frames or ':'})", args.sequence)
    late = sorted(k for c in corrections for k in c if k >= len(paths))
    if late:
        raise InputError(f"corrections on frames {late}, but only {len(paths)} frames are labelled")
    for model, ref, corr in zip(models, refs, corrections, strict=True):
        unknown = [n for c in corr.values() for n in c.q if n not in model.movable_joints]
        if unknown:
            raise InputError(f"no actuated joint named {unknown[0]!r} (joints: {', '.join(model.movable_joints)})",
                             ref.urdf)
    t0 = time.perf_counter()
    frames = [load_frame(p, args.layout, intrinsics=args.intrinsics) for p in paths]
    t_load = time.perf_counter() - t0
    noise_m, noise_per_m2 = _floats(args.depth_noise, 2, "--depth-noise")
    if noise_m < 0 or noise_per_m2 < 0:
        raise InputError(f"--depth-noise {args.depth_noise!r}: the noise terms cannot be negative")
    fit_settings = FitSettings(min_inlier_share=args.min_inlier_share, max_residual_mm=args.max_residual_mm,
                               noise_m=noise_m, noise_per_m2=noise_per_m2)
    objects = []
    t0 = time.perf_counter()
    for i, (model, ref, corr) in enumerate(zip(models, refs, corrections, strict=True), start=1):
        fitter = ModelFitter(model, m_per_unit=args.scale, settings=fit_settings)
        labels = SequenceLabeller(fitter, TrackSettings(reanchor_every=args.reanchor_every)).label(frames, corr)
        objects.append(Tracked(fitter, ref, labels))
        if len(models) > 1:
            print(f"object {i}: {ref.model_id}")
        print(f"{'frame':>5}  {'name':<24} {'residual mm':>11} {'inliers':>7}  joints / flags")
        for lab in labels:
            q = " ".join(f"{n}={v:.4f}" for n, v in lab.fit.q.items())
            print(f"{lab.index:>5}  {lab.name[:24]:<24} {lab.fit.residual_mm:>11.2f} {lab.fit.inlier_share:>7.3f}  {q}"
                  + ("" if not lab.flags else "  [" + "; ".join(lab.flags) + "]"))
    t_label = time.perf_counter() - t0
    for o in objects:
        first = o.labels[0].fit
        if first.poor and not args.keep_poor:
            print(f"label-sequence: the fit of the first frame is poor ({first.reason}; residual "
                  f"{first.residual_mm:.2f} mm, inlier share {first.inlier_share:.3f})"
                  + (f" for {o.ref.model_id}" if len(objects) > 1 else "")
                  + ": check the clicks and the model; nothing written")
            return 1
    one = len(objects) == 1
    joints = [s + list(args.joint or []) for s in all_states]
    info = {"sequence": str(args.sequence), "layout": args.layout, "frames": [str(p) for p in paths],
            "model": str(refs[0].urdf) if one else [str(r.urdf) for r in refs], "scale": args.scale,
            "clicks": all_clicks[0] if one else all_clicks,
            "joint": joints[0] if one else joints,
            "corrections": list(args.correct or []),
            "seconds_per_frame": t_label / len(frames), "load_seconds_per_frame": t_load / len(frames)}
    manifest = write_labels(args.out, frames, objects, info, keep_poor=args.keep_poor, force=args.force)
    n, left = manifest["counts"]["samples"], manifest["counts"]["left_out"]
    print(f"wrote {args.out}: {n} samples of {len(frames)} frames"
          + (f" ({left} poor frames left out, listed in track.json)" if left else "")
          + f"; {t_label / len(frames):.2f} s per frame")
    return 0


def run_click_pairs(args: argparse.Namespace) -> int:
    from ..model import ArticulatedModel
    from ..rgbd import list_frames, load_frame
    from . import parse_states
    from .output import model_ref
    from .page import ClickSession, serve

    paths = list_frames(args.sequence, args.layout, args.pattern)[parse_slice(args.frames)]
    if not paths:
        raise InputError(f"no {args.layout} frames here (with --frames {args.frames or ':'})", args.sequence)
    if not 0 <= args.frame < len(paths):
        raise InputError(f"--frame {args.frame}: the sequence has {len(paths)} frames (0 to {len(paths) - 1})")
    ref = model_ref(args.model)
    model = ArticulatedModel.from_urdf(ref.urdf)
    q = parse_states(args.joint or [])
    unknown = [n for n in q if n not in model.movable_joints]
    if unknown:
        raise InputError(f"no actuated joint named {unknown[0]!r} (joints: {', '.join(model.movable_joints)})",
                         ref.urdf)
    if args.out.is_dir():
        raise InputError("is a folder; --out names the click file to write", args.out)
    if not args.out.parent.is_dir():
        raise InputError("the folder of the click file does not exist", args.out.parent)
    frame = load_frame(paths[args.frame], args.layout, intrinsics=args.intrinsics)
    session = ClickSession(frame, model, args.out, m_per_unit=args.scale, q=q,
                           title=f"{args.frame}: {frame.name}")

    def ready(page) -> None:
        port = page.server.get_port()
        print(f"click-pairs: frame {args.frame} ({frame.name}) on http://{args.host}:{port} (Ctrl-C to stop; "
              f"from another machine: ssh -L {port}:localhost:{port} THIS_HOST); Save writes {args.out}", flush=True)

    try:
        serve(session, host=args.host, port=args.port, ready=ready)
    except KeyboardInterrupt:
        pass
    return 0
