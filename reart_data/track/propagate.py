"""Propagate a fitted articulated model along an RGB-D video.

Camera: the motion between consecutive frames by Open3D's RGB-D odometry (photometric + geometric,
coarse to fine), composed along the video; every ``reanchor_every`` frames the frame is registered
to the anchor frame (the first one, or the last corrected one) directly, starting from the
composed estimate, which bounds the drift. ``T_a_k``: frame k's camera in the anchor camera's frame
(metres, OpenCV frames), ``p_a = T_a_k @ p_k``.

Object: fixed in the world (the anchor camera's frame) while it is: frame k's prediction is
``T_k_model = inv(T_a_k) @ T_a_model``; then an ICP touch-up of the base pose and the joint states
(:meth:`~reart_data.track.fit.ModelFitter.fit`, started from the prediction and the previous
frame's joint states, so a joint that moves is followed). Flags on a frame (``FrameLabel.flags``):
``odometry`` (the registration failed: the composed estimate was kept), ``poor`` (the fit quality
is poor, with the reason), ``moved`` (the touch-up moved the base further than ``max_move_m`` /
``max_move_deg`` from the prediction: the camera estimate drifted or the object was moved),
``joint`` (a joint state changed by more than ``joint_step`` since the previous frame: informative,
the fit follows it). A frame flagged ``poor`` is not kept: the labeller's output leaves it out and
says so.

Corrections (:class:`Correction`): new clicks or a joint state on frame k; the fit there starts
again from them, frame k becomes the anchor and the video is propagated from there.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..frame import RGBDFrame
from ..transforms import invert, rotation_angle
from .fit import FitResult, ModelFitter, coarse_pose

log = logging.getLogger(__name__)


@dataclass
class TrackSettings:
    reanchor_every: int = 5           # frames between direct registrations to the anchor frame
    depth_max_m: float = 4.0          # odometry uses depth readings up to this
    depth_diff_max_m: float = 0.07    # odometry's correspondence gate
    odometry_subsample: int = 2       # odometry on every n-th pixel (exact: the camera scaled by 1/n)
    touch_iterations: int = 12        # ICP iterations of the per-frame touch-up
    max_move_m: float = 0.03          # touch-up moves beyond these flag the frame 'moved'
    max_move_deg: float = 5.0
    joint_step: float = 0.03          # joint change per frame flagged 'joint' (radians / model units)
    reanchor_gate_m: float = 0.1      # a re-anchoring further than this from the composed pose is refused
    reanchor_gate_deg: float = 10.0


@dataclass
class Correction:
    """A fix on one frame: clicks (``pixels`` (N, 2), ``model_points`` (N, 3) model frame, metres)
    and/or joint states (model units) the fit there starts from (held for that frame's fit)."""

    pixels: np.ndarray | None = None
    model_points: np.ndarray | None = None
    q: dict[str, float] = field(default_factory=dict)


@dataclass
class FrameLabel:
    index: int
    name: str
    T_anchor_cam: np.ndarray          # this camera in the first frame's camera frame (estimated)
    fit: FitResult
    flags: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def kept(self) -> bool:
        return not any(f.startswith("poor") for f in self.flags)

    def summary(self) -> dict:
        return {"index": self.index, "name": self.name, "T_first_cam": self.T_anchor_cam.tolist(),
                "T_cam_model": self.fit.T_cam_model.tolist(), "q": self.fit.q, "fit": self.fit.summary(),
                "flags": self.flags, "kept": self.kept, "seconds": self.seconds}


def _o3d_rgbd(frame: RGBDFrame, depth_max: float, n: int):
    import open3d as o3d

    depth = np.ascontiguousarray(np.nan_to_num(frame.depth[::n, ::n], nan=0.0).astype(np.float32))
    return o3d.geometry.RGBDImage.create_from_color_and_depth(
        o3d.geometry.Image(np.ascontiguousarray(frame.color[::n, ::n])), o3d.geometry.Image(depth),
        depth_scale=1.0, depth_trunc=depth_max, convert_rgb_to_intensity=True)


def odometry(source: RGBDFrame, target: RGBDFrame, init: np.ndarray | None = None,
             settings: TrackSettings | None = None, _cache: dict | None = None) -> tuple[bool, np.ndarray]:
    """``(ok, T_target_source)``: the source camera in the target camera's frame by RGB-D odometry
    (both frames of one camera, metres)."""
    import open3d as o3d

    s = settings or TrackSettings()
    K = source.intrinsics
    if target.intrinsics != K:
        raise InputError("the frames of a sequence must share one camera (intrinsics differ)", source.name)
    n = max(int(s.odometry_subsample), 1)
    W, H = len(range(0, K.width, n)), len(range(0, K.height, n))
    intr = o3d.camera.PinholeCameraIntrinsic(W, H, K.fx / n, K.fy / n, K.cx / n, K.cy / n)
    option = o3d.pipelines.odometry.OdometryOption()
    option.depth_max = s.depth_max_m
    option.depth_diff_max = s.depth_diff_max_m
    cache = {} if _cache is None else _cache

    def img(f):
        if id(f) not in cache:
            cache[id(f)] = _o3d_rgbd(f, s.depth_max_m, n)
        return cache[id(f)]

    ok, T, _ = o3d.pipelines.odometry.compute_rgbd_odometry(
        img(source), img(target), intr, np.eye(4) if init is None else np.asarray(init, float),
        o3d.pipelines.odometry.RGBDOdometryJacobianFromHybridTerm(), option)
    # Open3D's parallel sums differ from run to run in the last bits (~1e-16), which the touch-ups'
    # discrete choices (pairs, gates) amplify to ~1e-3: rounded to 1e-9 (a nanometre), runs agree.
    return bool(ok), np.round(np.asarray(T, float), 9)


def _step(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(metres, degrees) between two rigid transforms."""
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), float(np.degrees(rotation_angle(a[:3, :3], b[:3, :3])))


class SequenceLabeller:
    """Labels a list of frames of one camera with one articulated model (see the module docstring)."""

    def __init__(self, fitter: ModelFitter, settings: TrackSettings | None = None):
        self.fitter = fitter
        self.settings = settings or TrackSettings()

    def first_fit(self, frame: RGBDFrame, correction: Correction, T_pred: np.ndarray | None = None,
                  q_prev: Mapping[str, float] | None = None) -> FitResult:
        """The fit of a frame from clicks (coarse pose, then ICP with joint restarts) or, without
        clicks, from the predicted pose with the given joint states held."""
        if correction.pixels is not None:
            T0 = coarse_pose(frame, correction.pixels, correction.model_points)
            q0 = {**(q_prev or {}), **correction.q}
            if correction.q:
                fit = self.fitter.fit(frame, T0, q0, fixed_joints=tuple(correction.q))
                return self.fitter.fit(frame, fit.T_cam_model, fit.q)
            return self.fitter.fit_start(frame, T0, q0)
        if T_pred is None:
            raise InputError("the first frame needs clicks (at least 3 pixel / model-point pairs)")
        q0 = {**(q_prev or {}), **correction.q}
        fit = self.fitter.fit(frame, T_pred, q0, fixed_joints=tuple(correction.q))
        return self.fitter.fit(frame, fit.T_cam_model, fit.q)

    def touch_up(self, frame: RGBDFrame, k: int, T_first_cam: np.ndarray, T_first_model: np.ndarray,
                 T_first_last: np.ndarray, q_prev: Mapping[str, float]) -> tuple[FitResult, np.ndarray]:
        """The per-frame ICP: from the object where the world keeps it (the anchor fit) and, if
        that fit is poor, from where the last good frame left it; if both are poor, with joint
        restarts; where a joint moved, a full fit from there settles it. Returns the best fit and
        the prediction it started from."""
        s = self.settings
        best, best_pred = None, None
        for T_first in (T_first_model, T_first_last):
            T_pred = invert(T_first_cam) @ T_first
            fit = self.fitter.fit(frame, T_pred, q_prev, iterations=s.touch_iterations, base_first=3, seed=k)
            if best is None or fit.score > best.score:
                best, best_pred = fit, T_pred
            if not best.poor:
                break
        else:
            fit = self.fitter.fit_start(frame, best_pred, q_prev)
            if fit.score > best.score:
                best = fit
        if any(abs(v - q_prev.get(n, v)) > s.joint_step for n, v in best.q.items()):
            fit = self.fitter.fit(frame, best.T_cam_model, best.q, seed=k)   # a moving joint: settle it
            if fit.score > best.score:
                best = fit
        return best, best_pred

    def label(self, frames: Sequence[RGBDFrame], corrections: Mapping[int, Correction]) -> list[FrameLabel]:
        """Label every frame; ``corrections[0]`` (clicks on the first frame) is required."""
        if 0 not in corrections:
            raise InputError("the first frame needs clicks (at least 3 pixel / model-point pairs)")
        s = self.settings
        cache: dict = {}
        out: list[FrameLabel] = []
        T_first_cam = np.eye(4)         # camera k in the first camera's frame
        T_first_anchor = np.eye(4)      # the anchor camera in the first camera's frame
        T_first_model = None            # the object in the first camera's frame (fixed world)
        q_prev: dict[str, float] = {}
        T_last = None                   # the object in the first camera's frame at the last good fit
        anchor = 0
        for k, frame in enumerate(frames):
            times: dict[str, float] = {}
            flags: list[str] = []
            if k > 0:
                t0 = time.perf_counter()
                prev = frames[k - 1]
                ok, T_prev_k = odometry(frame, prev, None, s, cache)
                if not ok:
                    flags.append("odometry: frame-to-frame registration failed")
                    T_prev_k = np.eye(4)
                T_first_cam = T_first_cam @ T_prev_k
                if (k - anchor) % s.reanchor_every == 0:
                    T_anchor_k = invert(T_first_anchor) @ T_first_cam
                    ok, T_direct = odometry(frame, frames[anchor], T_anchor_k, s, cache)
                    dm, dd = _step(T_direct, T_anchor_k)
                    if ok and dm < s.reanchor_gate_m and dd < s.reanchor_gate_deg:
                        T_first_cam = T_first_anchor @ T_direct
                    else:
                        log.info("frame %d: re-anchoring refused (ok=%s, %.3f m, %.1f deg)", k, ok, dm, dd)
                times["odometry"] = time.perf_counter() - t0
                stale = [key for key in cache if key not in (id(frame), id(frames[anchor]))]
                for key in stale:
                    del cache[key]
            t0 = time.perf_counter()
            if k in corrections:
                T_pred = None if T_first_model is None else invert(T_first_cam) @ T_first_model
                fit = self.first_fit(frame, corrections[k], T_pred, q_prev)
                anchor, T_first_anchor = k, T_first_cam.copy()
                if k > 0:
                    flags.append("corrected")
            else:
                fit, T_pred = self.touch_up(frame, k, T_first_cam, T_first_model, T_last, q_prev)
                dm, dd = _step(fit.T_cam_model, T_pred)
                if dm > s.max_move_m or dd > s.max_move_deg:
                    flags.append(f"moved: the touch-up moved the base {dm * 1000:.0f} mm / {dd:.1f} deg")
            times["fit"] = time.perf_counter() - t0
            if fit.poor:
                flags.append(f"poor: {fit.reason}")
            else:
                if T_first_model is None or k in corrections:
                    T_first_model = T_first_cam @ fit.T_cam_model
                steps = {n: v - q_prev.get(n, v) for n, v in fit.q.items()}
                moving = [f"{n} {d:+.3f}" for n, d in steps.items() if abs(d) > s.joint_step]
                if moving and k not in corrections:
                    flags.append("joint: " + ", ".join(moving))
                q_prev = dict(fit.q)
                T_last = T_first_cam @ fit.T_cam_model
            if T_first_model is None:
                T_first_model = T_first_cam @ fit.T_cam_model   # a poor first fit still seeds the track
                T_last = T_first_model
                q_prev = dict(fit.q)
            out.append(FrameLabel(k, frame.name, T_first_cam.copy(), fit, flags, times))
            log.info("frame %d %s: residual %.2f mm, inliers %.2f%s", k, frame.name, fit.residual_mm,
                     fit.inlier_share, "" if not flags else " [" + "; ".join(flags) + "]")
        return out
