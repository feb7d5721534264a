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


def run_label_sequence(args: argparse.Namespace) -> int:
    from ..model import ArticulatedModel
    from ..rgbd import list_frames, load_frame
    from . import parse_clicks, parse_correction, parse_states
    from .fit import FitSettings, ModelFitter
    from .output import model_ref, write_labels
    from .propagate import Correction, SequenceLabeller, TrackSettings

    uv, xyz = parse_clicks(args.clicks)
    corrections = {0: Correction(uv, xyz, parse_states(args.joint or []))}
    for text in args.correct or []:
        k, c = parse_correction(text)
        if k == 0:
            raise InputError(f"correction {text!r}: frame 0 takes --clicks and --joint, not --correct")
        corrections[k] = c
    paths = list_frames(args.sequence, args.layout, args.pattern)[parse_slice(args.frames)]
    if not paths:
        raise InputError(f"no {args.layout} frames here (with --frames {args.frames or ':'})", args.sequence)
    late = [k for k in corrections if k >= len(paths)]
    if late:
        raise InputError(f"corrections on frames {late}, but only {len(paths)} frames are labelled")
    ref = model_ref(args.model)
    model = ArticulatedModel.from_urdf(ref.urdf)
    unknown = [n for c in corrections.values() for n in c.q if n not in model.movable_joints]
    if unknown:
        raise InputError(f"no actuated joint named {unknown[0]!r} (joints: {', '.join(model.movable_joints)})",
                         ref.urdf)
    t0 = time.perf_counter()
    frames = [load_frame(p, args.layout, intrinsics=args.intrinsics) for p in paths]
    t_load = time.perf_counter() - t0
    fit_settings = FitSettings(min_inlier_share=args.min_inlier_share, max_residual_mm=args.max_residual_mm)
    fitter = ModelFitter(model, m_per_unit=args.scale, settings=fit_settings)
    labeller = SequenceLabeller(fitter, TrackSettings(reanchor_every=args.reanchor_every))
    t0 = time.perf_counter()
    labels = labeller.label(frames, corrections)
    t_label = time.perf_counter() - t0
    print(f"{'frame':>5}  {'name':<24} {'residual mm':>11} {'inliers':>7}  joints / flags")
    for lab in labels:
        q = " ".join(f"{n}={v:.4f}" for n, v in lab.fit.q.items())
        print(f"{lab.index:>5}  {lab.name[:24]:<24} {lab.fit.residual_mm:>11.2f} {lab.fit.inlier_share:>7.3f}  {q}"
              + ("" if not lab.flags else "  [" + "; ".join(lab.flags) + "]"))
    first = labels[0].fit
    if first.poor and not args.keep_poor:
        print(f"label-sequence: the fit of the first frame is poor ({first.reason}; residual "
              f"{first.residual_mm:.2f} mm, inlier share {first.inlier_share:.3f}): check the clicks and "
              "the model; nothing written")
        return 1
    info = {"sequence": str(args.sequence), "layout": args.layout, "frames": [str(p) for p in paths],
            "model": str(ref.urdf), "scale": args.scale, "clicks": list(args.clicks),
            "joint": list(args.joint or []), "corrections": list(args.correct or []),
            "seconds_per_frame": t_label / len(frames), "load_seconds_per_frame": t_load / len(frames)}
    manifest = write_labels(args.out, fitter, frames, labels, ref, info, keep_poor=args.keep_poor,
                            force=args.force)
    n, left = manifest["counts"]["samples"], manifest["counts"]["left_out"]
    print(f"wrote {args.out}: {n} samples of {len(labels)} frames"
          + (f" ({left} poor frames left out, listed in track.json)" if left else "")
          + f"; {t_label / len(frames):.2f} s per frame")
    return 0
