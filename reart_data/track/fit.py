"""Fit an articulated model to one RGB-D frame: a coarse pose from point pairs, then a robust ICP
over the base pose and the joint states through the kinematic chain.

Units and frames: metres, radians, the OpenCV camera frame of the frame. A model is drawn at
``m_per_unit`` metres per model unit; ``T_cam_model`` is rigid (metres); joint states ``q`` are in the
model's own units (radians, or model units for prismatic joints), as
:meth:`~reart_data.model.ArticulatedModel.link_poses` takes them, and always inside the limits.

The ICP (:meth:`ModelFitter.fit`): the model is rendered at the current estimate (the core renderer:
visibility and self-occlusion are exact); each visible model pixel is a point attached to its link
(its link-frame coordinates come back from the NOCS map), paired with the nearest observed point of
the frame (a k-d tree), and the point-to-plane residual along the rendered surface normal is
minimised by damped Gauss-Newton over the 6 base-pose parameters and every actuated joint (joint
derivatives by finite differences of the forward kinematics, so mimic joints follow). Pairs further
than a shrinking distance are dropped, the rest weighted by Huber; states are clipped into their
limits after each step.

Fit quality (:class:`FitResult`), judged on the final render against the real depth, pixel by pixel
along the rays: a model pixel *agrees* when the real depth is within a band of the model's
(``inlier_m``, or ``band_sigmas`` times the sensor's depth noise at the model's median depth where
that is wider), *contradicts* when the real surface is further than that behind the model (the camera sees through
where the model claims to be), and is *hidden* when the real surface is in front (an occluder; not
counted). ``inlier_share = agrees / (agrees + contradicts)``; ``residual_mm`` is the RMS of the
depth differences of the agreeing pixels. A fit with too few pixels, a low share or a residual
above ``max_residual_mm`` (or ``residual_sigmas`` times the noise, where larger) is ``poor``, with
the reason.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..camera import Intrinsics
from ..errors import InputError
from ..frame import RGBDFrame
from ..labels import scale_T
from ..model import ArticulatedModel
from ..render import Renderer, RenderItem, RenderMesh
from ..transforms import apply, axis_angle, make_T

log = logging.getLogger(__name__)


@dataclass
class FitSettings:
    """ICP and quality settings (metres unless named)."""

    iterations: int = 30
    max_dist_start_m: float = 0.04     # pairs further apart are dropped; shrinks to ...
    max_dist_end_m: float = 0.012      # ... this by the last third of the iterations
    huber_m: float = 0.004
    max_points: int = 4000             # model pixels used per iteration
    render_step: int = 1               # the ICP renders every n-th pixel (the quality: every pixel)
    damping: float = 1e-3
    projective_iterations: int = 14    # the last ones pair each model pixel with the real point on its ray
    projective_gate_m: float = 0.03
    crop_margin_px: int = 40           # observed points within this of the model's screen box
    inlier_m: float = 0.01             # quality: a model pixel agrees within this (at least) ...
    min_pixels: int = 150              # quality: fewer agreeing + contradicting pixels is poor
    min_inlier_share: float = 0.97
    max_hidden_share: float = 0.2      # quality: more model pixels behind real surfaces is poor
    max_residual_mm: float = 6.0       # ... and a residual above this (at least) is poor
    escape_deg: float = 3.0            # first fits are nudged by this to leave a local minimum (0: not)
    # The depth noise at the object's depth z: sigma(z) = noise_m + noise_per_m2 * z^2 (a Kinect-class
    # structured-light / ToF sensor; samert's sensor model). The inlier band is at least band_sigmas
    # sigma(z), the residual limit at least residual_sigmas sigma(z): the two constants above are this
    # rule at 1.2 m, and a farther (noisier) object gets proportionally wider limits.
    noise_m: float = 0.0008
    noise_per_m2: float = 0.0012
    band_sigmas: float = 4.0
    residual_sigmas: float = 2.4


@dataclass
class FitResult:
    """One fitted frame: the pose, the joint states and how well they explain the depth."""

    T_cam_model: np.ndarray
    q: dict[str, float]
    residual_mm: float = float("nan")
    inlier_share: float = 0.0
    pixels: int = 0                    # agreeing + contradicting model pixels
    hidden_share: float = 0.0          # model pixels behind a real occluder / all with depth
    depth_sigma_mm: float = float("nan")   # the sensor's noise at the model's median depth (the limits' scale)
    iterations: int = 0
    poor: bool = True
    reason: str = ""
    flags: list[str] = field(default_factory=list)

    @property
    def score(self) -> tuple[float, float]:
        """For choosing between fits: agreeing less contradicting pixels (a fit that hides behind
        real surfaces earns nothing), then the lower residual."""
        return self.pixels * (2 * self.inlier_share - 1), -self.residual_mm

    def summary(self) -> dict:
        return {"residual_mm": self.residual_mm, "inlier_share": self.inlier_share, "pixels": self.pixels,
                "hidden_share": self.hidden_share, "depth_sigma_mm": self.depth_sigma_mm,
                "iterations": self.iterations, "poor": self.poor, "reason": self.reason}


def se3_exp(xi: np.ndarray) -> np.ndarray:
    """4x4 rigid motion of a twist ``(omega, v)`` (rotation vector, radians; translation, metres),
    applied as rotation then translation (first order in the coupling, exact for small steps)."""
    w, v = np.asarray(xi[:3], float), np.asarray(xi[3:6], float)
    angle = float(np.linalg.norm(w))
    R = np.eye(3) if angle < 1e-12 else axis_angle(w, angle)
    return make_T(R, v)


def kabsch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """4x4 rigid ``T`` minimising ``sum |T src_i - dst_i|^2`` ((N, 3) each, N >= 3, not collinear)."""
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    U, S, Vt = np.linalg.svd((src - cs).T @ (dst - cd))
    if S[1] < 1e-9 * max(S[0], 1e-12):
        raise InputError("the model points of the clicks are collinear: give 3 points not on one line")
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return make_T(R, cd - R @ cs)


def click_depth(frame: RGBDFrame, uv: Sequence[float], window: int = 2, band_m: float = 0.015) -> float | None:
    """Depth (metres) at a clicked pixel: the median of the readings in a small window that lie
    within ``band_m`` of the pixel's own reading (or, where it has none, of the nearest one): a
    click beside an edge keeps to its own surface. None if no reading near it."""
    u, v = int(round(uv[0])), int(round(uv[1]))
    if not (0 <= u < frame.width and 0 <= v < frame.height):
        return None
    d = frame.depth[max(v - window, 0):v + window + 1, max(u - window, 0):u + window + 1]
    d = d[np.isfinite(d)]
    if d.size == 0:
        return None
    ref = float(frame.depth[v, u]) if np.isfinite(frame.depth[v, u]) else float(d.min())
    return float(np.median(d[np.abs(d - ref) <= band_m]))


def coarse_pose(frame: RGBDFrame, pixels: np.ndarray, model_points: np.ndarray) -> np.ndarray:
    """``T_cam_model`` from >= 3 pairs: ``pixels`` (N, 2) (u, v) in the frame, ``model_points``
    (N, 3) the same points in the model frame (metres, at the joint states the fit starts from).

    Each click gives a ray and the depth read near it (:func:`click_depth`). The pose minimises
    the points' distances from their rays plus their depth differences, robustly (Cauchy, 1 cm):
    a click that slipped off the object onto the background loses its depth, not its ray. Started
    from Kabsch on the clicked depths, and on each set with one click's depth replaced by the median
    of the others'; the start with the lowest cost wins."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    pixels = np.asarray(pixels, float).reshape(-1, 2)
    model_points = np.asarray(model_points, float).reshape(-1, 3)
    if len(pixels) < 3 or len(pixels) != len(model_points):
        raise InputError(f"need at least 3 click pairs (pixel and model point), got {len(pixels)}")
    K = frame.intrinsics
    z = np.array([np.nan if (d := click_depth(frame, uv)) is None else d for uv in pixels])
    if np.isfinite(z).sum() < 2:
        raise InputError("fewer than 2 clicks have a depth reading near them (outside the image or "
                         "holes): click points on the object's surface", frame.name or None)
    rays = K.backproject_pixels(pixels, np.ones(len(pixels)))
    units = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    starts = [np.where(np.isfinite(z), z, np.nanmedian(z))]
    for i in range(len(z)):
        alt = starts[0].copy()
        alt[i] = np.nanmedian(np.delete(z, i))
        starts.append(alt)
    has = np.isfinite(z)

    def residuals(x, T0):
        T = make_T(Rotation.from_rotvec(x[:3]).as_matrix(), x[3:]) @ T0
        p = apply(T, model_points)
        perp = p - units * np.sum(p * units, axis=1, keepdims=True)
        return np.concatenate([perp.reshape(-1), p[has, 2] - z[has]])

    best, best_cost = None, np.inf
    for zs in starts:
        T0 = kabsch(model_points, rays * zs[:, None])
        sol = least_squares(residuals, np.zeros(6), args=(T0,), loss="cauchy", f_scale=0.01)
        if sol.cost < best_cost:
            best_cost = sol.cost
            best = make_T(Rotation.from_rotvec(sol.x[:3]).as_matrix(), sol.x[3:]) @ T0
    return best


def depth_normals(points: np.ndarray, step: int = 1, max_jump_m: float = 0.02) -> np.ndarray:
    """(H, W, 3) unit normals of an organised (H, W, 3) point map from central differences,
    facing the camera; NaN where a neighbour is missing or a depth jump (> ``max_jump_m``)."""
    P = points
    dx = np.full_like(P, np.nan)
    dy = np.full_like(P, np.nan)
    dx[:, step:-step] = P[:, 2 * step:] - P[:, :-2 * step]
    dy[step:-step] = P[2 * step:] - P[:-2 * step]
    n = np.cross(dx, dy)
    with np.errstate(invalid="ignore", divide="ignore"):
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        bad = (np.abs(dx[..., 2]) > max_jump_m) | (np.abs(dy[..., 2]) > max_jump_m)
        flip = np.sum(n * P, axis=-1) > 0
    n[flip] *= -1
    n[bad] = np.nan
    return n


class ModelFitter:
    """One articulated model at ``m_per_unit`` metres per model unit, renderable and fittable to frames.

    Keeps a renderer (one GL context) and the model's render meshes; reuse it across frames.
    """

    def __init__(self, model: ArticulatedModel, m_per_unit: float = 1.0, renderer: Renderer | None = None,
                 settings: FitSettings | None = None):
        if not model.parts:
            raise InputError("model has no visual geometry to fit", model.source or model.name)
        if not (np.isfinite(m_per_unit) and m_per_unit > 0):
            raise InputError(f"the scale must be a positive number of metres per model unit, got {m_per_unit}")
        self.model = model
        self.m_per_unit = float(m_per_unit)
        self.settings = settings or FitSettings()
        self._renderer = renderer
        self.meshes = {link: [RenderMesh.from_trimesh(m, name=f"{model.name}/{link}")
                              for m in model.links[link].meshes] for link in model.parts}
        self.T_link_nocs = {link: np.linalg.inv(model.T_nocs_link(link)) for link in model.parts}
        self.joints = list(model.movable_joints)
        self._rays: tuple[Intrinsics, np.ndarray] | None = None

    # ------------------------------------------------------------------------------ model
    def renderer(self, K: Intrinsics) -> Renderer:
        if self._renderer is None:
            self._renderer = Renderer(K)
        elif self._renderer.intrinsics != K:
            self._renderer.set_intrinsics(K)
        return self._renderer

    def clip(self, q: Mapping[str, float]) -> dict[str, float]:
        full = self.model.rest_state()
        full.update({k: float(v) for k, v in q.items()})
        return self.model.clip_state(full)

    def T_model_link(self, q: Mapping[str, float]) -> dict[str, np.ndarray]:
        """Link frames in the model frame, metres (translations scaled)."""
        return {n: scale_T(T, self.m_per_unit) for n, T in self.model.link_poses(q).items()}

    def T_cam_link(self, T_cam_model: np.ndarray, q: Mapping[str, float]) -> dict[str, np.ndarray]:
        return {n: T_cam_model @ T for n, T in self.T_model_link(q).items()}

    def items(self, T_cam_model: np.ndarray, q: Mapping[str, float], instance_id: int = 1) -> list[RenderItem]:
        S = np.diag([self.m_per_unit, self.m_per_unit, self.m_per_unit, 1.0])
        links = self.T_cam_link(T_cam_model, q)
        return [RenderItem(mesh, links[link] @ S, instance_id, self.model.part_ids[link],
                           self.model.T_nocs_link(link))
                for link in self.model.parts for mesh in self.meshes[link]]

    def render(self, K: Intrinsics, T_cam_model: np.ndarray, q: Mapping[str, float]):
        return self.renderer(K).render(self.items(T_cam_model, q))

    def model_point(self, link: str, p_link: np.ndarray, q: Mapping[str, float]) -> np.ndarray:
        """A link-frame point (metres) in the model frame (metres) at states ``q``."""
        return apply(self.T_model_link(q)[link], p_link)

    # ------------------------------------------------------------------------------ fitting
    def _visible(self, K: Intrinsics, T: np.ndarray, q: dict, rng: np.random.Generator):
        """Visible model points: camera points (N, 3), link-frame points (N, 3, metres), link index
        (N,), camera-frame normals (N, 3) of the rendered surface; and the render."""
        n = max(int(self.settings.render_step), 1)
        if n > 1:   # every n-th pixel: the camera with its focal lengths and centre divided by n
            K = Intrinsics(K.fx / n, K.fy / n, K.cx / n, K.cy / n, len(range(0, K.width, n)),
                           len(range(0, K.height, n)))
        out = self.render(K, T, q)
        ys, xs = np.nonzero(out.part_id > 0)
        if len(xs) == 0:
            return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, int), np.zeros((0, 3)), out
        y0, y1 = max(ys.min() - 2, 0), min(ys.max() + 3, K.height)
        x0, x1 = max(xs.min() - 2, 0), min(xs.max() + 3, K.width)
        d = out.depth[y0:y1, x0:x1].astype(float)
        if self._rays is None or self._rays[0] != K:
            self._rays = (K, K.pixel_rays())
        pts = self._rays[1][y0:y1, x0:x1] * d[..., None]
        normals = depth_normals(pts)
        part = out.part_id[y0:y1, x0:x1]
        ok = (part > 0) & np.isfinite(normals).all(axis=-1)
        idx = np.flatnonzero(ok)
        if len(idx) > self.settings.max_points:
            idx = np.sort(rng.choice(idx, self.settings.max_points, replace=False))
        pid = part.reshape(-1)[idx].astype(int)
        nocs = out.nocs[y0:y1, x0:x1].reshape(-1, 3)[idx].astype(float)
        p_link = np.zeros((len(idx), 3))
        for k, link in enumerate(self.model.parts, start=1):
            m = pid == k
            p_link[m] = apply(self.T_link_nocs[link], nocs[m]) * self.m_per_unit
        return pts.reshape(-1, 3)[idx], p_link, pid - 1, normals.reshape(-1, 3)[idx], out

    def _observed(self, frame: RGBDFrame, out) -> tuple[np.ndarray, cKDTree | None]:
        ys, xs = np.nonzero(out.part_id > 0)
        if len(xs) == 0:
            return np.zeros((0, 3)), None
        n = max(int(self.settings.render_step), 1)
        ys, xs = ys * n, xs * n
        m = self.settings.crop_margin_px
        y0, y1 = max(ys.min() - m, 0), min(ys.max() + m + 1, frame.height)
        x0, x1 = max(xs.min() - m, 0), min(xs.max() + m + 1, frame.width)
        d = frame.depth[y0:y1, x0:x1]
        K = frame.intrinsics
        v, u = np.nonzero(np.isfinite(d))
        z = d[v, u].astype(float)
        obs = K.backproject_pixels(np.stack([u + x0, v + y0], axis=1).astype(float), z)
        return obs, cKDTree(obs)

    def fit(self, frame: RGBDFrame, T_cam_model: np.ndarray, q: Mapping[str, float] | None = None, *,
            iterations: int | None = None, fixed_joints: Sequence[str] = (), base_first: int = 0,
            projective: int | None = None, seed: int = 0) -> FitResult:
        """Refine ``T_cam_model`` and the joint states on ``frame`` (see the module docstring).
        ``fixed_joints``: joints kept at their given state; ``base_first``: iterations that move the
        base alone before the joints join in; ``projective``: the last iterations that pair pixels
        along their rays (default: ``projective_iterations``, at most a third of them). Returns the
        fit and its quality."""
        s = self.settings
        rng = np.random.default_rng(seed)
        K = frame.intrinsics
        T = np.array(T_cam_model, float)
        qd = self.clip(q or {})
        free = [j for j in self.joints if j not in set(fixed_joints)]
        n_iter = s.iterations if iterations is None else iterations
        n_proj = min(s.projective_iterations, n_iter // 3) if projective is None else projective
        tree, obs = None, None
        it_done = 0
        for it in range(n_iter):
            P, p_link, li, nrm, out = self._visible(K, T, qd, rng)
            if len(P) < 10:
                break
            if tree is None:
                obs, tree = self._observed(frame, out)
                if tree is None or len(obs) < 10:
                    break
            frac = min(it / max(2 * n_iter / 3, 1), 1.0)
            max_d = s.max_dist_start_m + (s.max_dist_end_m - s.max_dist_start_m) * frac
            if it < n_iter - n_proj:
                dist, nn = tree.query(P, distance_upper_bound=max_d)
                keep = np.isfinite(dist)
                o = obs[nn[keep]] if keep.any() else np.zeros((0, 3))
            else:   # the last iterations: each model pixel against the real point on its own ray
                o, keep = self._projective(frame, P, s.projective_gate_m)
            if keep.sum() < 10:
                break
            P, p_link, li, nrm = P[keep], p_link[keep], li[keep], nrm[keep]
            r = np.sum(nrm * (P - o), axis=1)
            J = [np.cross(P, nrm), nrm]
            moving = free if it >= base_first else []
            if moving:
                J.append(self._joint_jacobian(T, qd, moving, p_link, li, P, nrm))
            J = np.concatenate(J, axis=1)
            w = np.where(np.abs(r) <= s.huber_m, 1.0, s.huber_m / np.maximum(np.abs(r), 1e-12))
            H = J.T @ (J * w[:, None])
            g = J.T @ (w * r)
            H += s.damping * np.diag(np.maximum(np.diag(H), 1e-9)) + 1e-9 * np.eye(len(H))
            dx = -np.linalg.solve(H, g)
            T = se3_exp(dx[:6]) @ T
            for j, name in enumerate(moving):
                qd[name] = qd[name] + float(dx[6 + j])
            qd = self.clip(qd)
            it_done = it + 1
            if it >= base_first and np.linalg.norm(dx[:3]) < 1e-5 and np.linalg.norm(dx[3:6]) < 1e-5 and (
                    not moving or np.max(np.abs(dx[6:])) < 1e-5):
                break
        T[:3, :3] = _orthonormal(T[:3, :3])
        result = self.quality(frame, T, qd)
        result.iterations = it_done
        return result

    def fit_start(self, frame: RGBDFrame, T_cam_model: np.ndarray, q: Mapping[str, float] | None = None,
                  starts: int = 4) -> FitResult:
        """:meth:`fit` where the joint states are not known (a first frame): short fits from ``q`` and
        from ``starts`` states spread over each joint's range (the others at ``q``); again from the
        best one's base pose over a grid twice as fine; then full fits from the two best; the best
        by agreeing less contradicting pixels, then residual; then :meth:`escape` from it."""
        short = max(self.settings.iterations // 4, 5)

        def grid(q0: dict, n: int) -> list[dict]:
            out = [q0]
            for name in self.joints:
                j = self.model.joints[name]
                lo, hi = (j.lower, j.upper) if j.lower is not None else (-np.pi, np.pi * (1 - 2 / n))
                out += [{**q0, name: float(v)} for v in np.linspace(lo, hi, n)]
            return out

        q0 = self.clip(q or {})
        first = max((self.fit(frame, T_cam_model, qs, iterations=short, projective=0) for qs in grid(q0, starts)),
                    key=FitResult.score.fget)
        second = sorted((self.fit(frame, first.T_cam_model, qs, iterations=short)
                         for qs in grid(first.q, 2 * starts - 1)), key=FitResult.score.fget, reverse=True)
        fits = [self.fit(frame, r.T_cam_model, r.q) for r in second[:2]]
        return self.escape(frame, max(fits, key=FitResult.score.fget))

    def escape(self, frame: RGBDFrame, fit: FitResult, step_deg: float | None = None,
               rounds: int = 1) -> FitResult:
        """Leave a local minimum of a converged fit: fits again (half as many iterations) from the
        base turned by ``+-step_deg`` (default: ``escape_deg``) about each camera axis through the
        object's centre, and from each joint moved by as much (a prismatic joint: the arc of that
        turn at half the object's diagonal); a full fit from the best of them by
        :attr:`FitResult.score` replaces ``fit`` when it scores higher (and the same again from
        there, ``rounds`` times at most). A base tilted against a joint that compensates it (the
        parts' union explains the depth nearly as well) is such a minimum: one nudge away from the
        right fit, far from it for ICP."""
        step = np.radians(self.settings.escape_deg if step_deg is None else step_deg)
        if step <= 0:
            return fit
        norm = self.model.object_norm
        for _ in range(rounds):
            c = apply(fit.T_cam_model, norm.center * self.m_per_unit)
            starts = []
            for axis in np.eye(3):
                for sign in (1.0, -1.0):
                    R = make_T(axis_angle(axis, sign * step))
                    starts.append((make_T(t=c) @ R @ make_T(t=-c) @ fit.T_cam_model, fit.q))
            for name in self.joints:
                d = step if self.model.joints[name].type != "prismatic" else step * norm.diagonal / 2
                starts += [(fit.T_cam_model, {**fit.q, name: fit.q[name] + sign * d}) for sign in (1.0, -1.0)]
            half = max(self.settings.iterations // 2, 5)
            nudged = max((self.fit(frame, T, q, iterations=half) for T, q in starts), key=FitResult.score.fget)
            best = self.fit(frame, nudged.T_cam_model, nudged.q)
            if not best.score > fit.score:
                break
            log.debug("fit escaped a local minimum: score %.0f -> %.0f", fit.score[0], best.score[0])
            fit = best
        return fit

    @staticmethod
    def _projective(frame: RGBDFrame, P: np.ndarray, gate_m: float) -> tuple[np.ndarray, np.ndarray]:
        """The real point at the pixel of each model point (its ray), where the real depth is within
        ``gate_m`` of the model's: ``(points (M, 3), keep (N,) bool)``."""
        K = frame.intrinsics
        uv = np.rint(K.project(P)).astype(int)
        inside = (uv[:, 0] >= 0) & (uv[:, 0] < K.width) & (uv[:, 1] >= 0) & (uv[:, 1] < K.height)
        z = np.full(len(P), np.nan)
        z[inside] = frame.depth[uv[inside, 1], uv[inside, 0]]
        with np.errstate(invalid="ignore"):
            keep = np.isfinite(z) & (np.abs(z - P[:, 2]) < gate_m)
        o = K.backproject_pixels(uv[keep].astype(float), z[keep])
        return o, keep

    def _joint_jacobian(self, T: np.ndarray, q: dict, free: list[str], p_link: np.ndarray, li: np.ndarray,
                        P: np.ndarray, nrm: np.ndarray, eps: float = 1e-5) -> np.ndarray:
        """(N, len(free)) derivatives of the point-to-plane residuals by the joint states."""
        parts = self.model.parts
        out = np.zeros((len(P), len(free)))
        for j, name in enumerate(free):
            qe = dict(q)
            qe[name] = q[name] + eps
            links = self.T_cam_link(T, qe)
            for k, link in enumerate(parts):
                m = li == k
                if m.any():
                    out[m, j] = np.sum(nrm[m] * (apply(links[link], p_link[m]) - P[m]), axis=1) / eps
        return out

    def quality(self, frame: RGBDFrame, T_cam_model: np.ndarray, q: Mapping[str, float]) -> FitResult:
        """How well the posed model explains the frame's depth (see the module docstring)."""
        s = self.settings
        qd = self.clip(q)
        out = self.render(frame.intrinsics, T_cam_model, qd)
        drawn = (out.part_id > 0) & np.isfinite(frame.depth)
        diff = frame.depth[drawn].astype(float) - out.depth[drawn].astype(float)  # real - model
        z = float(np.median(out.depth[drawn])) if drawn.any() else 0.0
        sigma = s.noise_m + s.noise_per_m2 * z * z
        band = max(s.inlier_m, s.band_sigmas * sigma)
        max_res_mm = max(s.max_residual_mm, s.residual_sigmas * sigma * 1000.0)
        agree = np.abs(diff) <= band
        behind = diff > band
        n_agree, n_behind = int(agree.sum()), int(behind.sum())
        n = n_agree + n_behind
        res = FitResult(np.array(T_cam_model, float), qd)
        res.pixels = n
        res.inlier_share = n_agree / n if n else 0.0
        res.hidden_share = float(np.mean(diff < -band)) if diff.size else 0.0
        res.depth_sigma_mm = sigma * 1000.0
        res.residual_mm = float(np.sqrt(np.mean(diff[agree] ** 2)) * 1000.0) if n_agree else float("nan")
        reasons = []
        if n < s.min_pixels:
            reasons.append(f"only {n} model pixels meet the depth (< {s.min_pixels})")
        if res.inlier_share < s.min_inlier_share:
            reasons.append(f"inlier share {res.inlier_share:.2f} < {s.min_inlier_share}")
        if res.hidden_share > s.max_hidden_share:
            reasons.append(f"{100 * res.hidden_share:.0f} % of the model is behind real surfaces "
                           f"(> {100 * s.max_hidden_share:.0f} %)")
        if not res.residual_mm <= max_res_mm:
            reasons.append(f"residual {res.residual_mm:.1f} mm > {max_res_mm:.1f}")
        res.poor = bool(reasons)
        res.reason = "; ".join(reasons)
        return res


def _orthonormal(R: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(R)
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    return R
