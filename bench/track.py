"""Labelling real RGB-D videos (reart_data.track) on the semi-real redkitchen sequence: accuracy
table and time per frame of propagation.

The sequence is the one of ``tests/test_track.py`` (box_01 composited onto the real 7-Scenes table
with the true camera poses, depth-sensor model on; the tool sees the composited frames only). Runs:
clicks perturbed by 5 px and by 15 px (several seeds), a wrong model (another category, clicks at
the same places of its own box), and a run in which the lid opens half-way. Per run: per-part
rotation / translation errors (median / max), joint error, share of frames within 2 deg / 5 mm /
2 deg, frames left out as poor, camera tracking error against the ground-truth poses, and seconds
per frame of propagation (odometry + touch-up; the first frame's fit apart).

Run: ``REART_REAL_DATA=../shared/real .venv/bin/python bench/track.py [--frames 16] [--stride 3]
[--seeds 3] [--subsample 1] [--gt-check 4] [--clicks-px 5 15] [--baseline] [--only-clicks]``;
``--baseline`` runs each click set again without the first fit's local-minimum escape
(``FitSettings.escape_deg = 0``), the before / after of it in one process. The last lines check
the ground-truth camera poses against the real depth (frame-to-frame ICP), which bounds what the
camera tracking error means.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import test_track as tt  # noqa: E402  (the semi-real sequence and the error measures)


def propagation_seconds(labels) -> tuple[float, float, float]:
    """Mean seconds per frame after the first: odometry, touch-up, both."""
    odo = [lab.seconds.get("odometry", 0.0) for lab in labels[1:]]
    fit = [lab.seconds.get("fit", 0.0) for lab in labels[1:]]
    return float(np.mean(odo)), float(np.mean(fit)), float(np.mean(odo) + np.mean(fit))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=tt.N_FRAMES)
    ap.add_argument("--stride", type=int, default=tt.STRIDE)
    ap.add_argument("--subsample", type=int, default=1, help="every n-th pixel (1: 640x480)")
    ap.add_argument("--seeds", type=int, default=3, help="click perturbations per run")
    ap.add_argument("--gt-check", type=int, default=4, help="frame pairs of the ground-truth check (0: none)")
    ap.add_argument("--clicks-px", type=float, nargs="+", default=[5.0, 15.0],
                    help="click perturbations (pixels) of the accuracy runs")
    ap.add_argument("--baseline", action="store_true",
                    help="also run each click set without the first fit's local-minimum escape "
                         "(FitSettings.escape_deg = 0), for a before / after in one process")
    ap.add_argument("--only-clicks", action="store_true", help="the click runs only (no wrong models, joint change)")
    args = ap.parse_args()
    root = os.environ.get("REART_REAL_DATA")
    if not root:
        print("set REART_REAL_DATA to ../shared/real", file=sys.stderr)
        return 2
    tt.STRIDE, tt.SUBSAMPLE = args.stride, args.subsample
    from reart_data.model import ArticulatedModel
    from reart_data.track import FitSettings, ModelFitter, coarse_pose

    t0 = time.perf_counter()
    data = tt.semi_real(root, n_frames=args.frames)
    print(f"semi-real sequence: {args.frames} frames, stride {args.stride}, "
          f"{data.frames[0].width}x{data.frames[0].height}, made in {time.perf_counter() - t0:.1f} s")
    rows = []
    variants = [("", None)] + ([(" no escape", FitSettings(escape_deg=0.0))] if args.baseline else [])
    for by, seed, (tag, settings) in ((b, s, v) for b in args.clicks_px for s in range(args.seeds) for v in variants):
        fitter, labels = tt.run_sequence(data, tt.perturbed(data.clicks_px, by, seed=seed), settings=settings)
        errs = [tt.frame_errors(fitter, lab.fit.T_cam_model, lab.fit.q, data, lab.index) for lab in labels]
        odo, fit, both = propagation_seconds(labels)
        first = labels[0].fit
        rows.append(tt.table_row(f"{by:.0f}px seed {seed}{tag}", errs, labels, tt.camera_errors(labels, data))
                    + f" | first fit residual {first.residual_mm:.2f} mm (depth noise there "
                      f"{first.depth_sigma_mm:.1f} mm), inliers {first.inlier_share:.3f}"
                    + (f" POOR ({first.reason})" if first.poor else "")
                    + f" | propagation {both:.2f} s/frame (odometry {odo:.2f}, touch-up {fit:.2f}),"
                      f" first frame {labels[0].seconds['fit']:.1f} s")
        print(rows[-1], flush=True)
    if args.only_clicks:
        return 0
    box = ArticulatedModel.from_urdf(tt.BOX)
    for name in ("stapler/stapler_01", "drawer/drawer_01", "scissors/scissors_01", "cutter/cutter_01"):
        wrong = ArticulatedModel.from_urdf(ROOT / "assets/models" / name / "model.urdf")
        pts = wrong.object_norm.from_nocs(box.object_norm.to_nocs(data.clicks_model))
        fit = ModelFitter(wrong).fit_start(data.frames[0], coarse_pose(data.frames[0], data.clicks_px, pts))
        rows.append(f"TRACK wrong model {name}: first fit residual {fit.residual_mm:.2f} mm, inliers "
                    f"{fit.inlier_share:.3f}, hidden {fit.hidden_share:.2f} -> "
                    + (f"rejected ({fit.reason})" if fit.poor else "NOT rejected"))
        print(rows[-1], flush=True)
    moving = tt.semi_real(root, joint_change=True, n_frames=args.frames)
    fitter, labels = tt.run_sequence(moving, tt.perturbed(moving.clicks_px, 5.0, seed=1))
    errs = [tt.frame_errors(fitter, lab.fit.T_cam_model, lab.fit.q, moving, lab.index) for lab in labels]
    n_joint = sum(any(f.startswith("joint") for f in lab.flags) for lab in labels)
    rows.append(tt.table_row("joint change 5px", errs, labels, tt.camera_errors(labels, moving))
                + f" | frames flagged 'joint' {n_joint} | propagation {propagation_seconds(labels)[2]:.2f} s/frame")
    print(rows[-1], flush=True)
    if args.gt_check:
        gt_check(root, args.stride, args.gt_check)
    return 0


def gt_check(root: str, stride: int, pairs: int) -> None:
    """How well the ground-truth camera poses fit the real depth: frame-to-frame point-to-plane ICP
    (Open3D, 1 cm voxels) against the ground-truth relative pose, and the share of points each
    explains within 1.5 cm. The camera tracking error above is measured against these poses."""
    import open3d as o3d

    from reart_data.rgbd import list_frames, load_frame
    from reart_data.transforms import invert, rotation_angle

    frames = [load_frame(p, "7scenes") for p in list_frames(Path(root) / tt.SEQ, "7scenes")[::stride][:pairs + 1]]

    def cloud(f):
        p = f.points().reshape(-1, 3)
        c = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p[np.isfinite(p[:, 2]) & (p[:, 2] < 3.5)]))
        c = c.voxel_down_sample(0.01)
        c.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.05, max_nn=30))
        return c

    reg = o3d.pipelines.registration
    for k in range(1, len(frames)):
        src, dst = cloud(frames[k]), cloud(frames[k - 1])
        gt = invert(frames[k - 1].T_world_cam) @ frames[k].T_world_cam
        r = reg.registration_icp(src, dst, 0.05, gt, reg.TransformationEstimationPointToPlane())
        r = reg.registration_icp(src, dst, 0.015, r.transformation, reg.TransformationEstimationPointToPlane())
        T = r.transformation
        e = reg.evaluate_registration(src, dst, 0.015, gt)
        print(f"GT check frames {k - 1}->{k}: ground-truth motion {np.linalg.norm(gt[:3, 3]) * 1000:.0f} mm; ICP "
              f"from it differs by {np.linalg.norm(T[:3, 3] - gt[:3, 3]) * 1000:.0f} mm / "
              f"{np.degrees(rotation_angle(T[:3, :3], gt[:3, :3])):.2f} deg; points within 1.5 cm: "
              f"ICP {r.fitness:.3f}, ground truth {e.fitness:.3f}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
