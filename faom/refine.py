"""Refining a joint: move its axis line (and tighten its limits) to fit the geometry.

Why one module of ~690 lines: the guarded search, its candidate lines, the ambiguity probes and the
local fit of each joint type, kept together so that the guard and everything it chooses between are
read in one place.

**Guarded search** (:func:`refine_joint`): the current line and candidates near it (where the
child is; :func:`candidate_lines`: the contact region's straight runs, the child's and parent's box
edges and the lines through the child's box centre, the child's axis of rotational symmetry, the
axis of the contact surface as a surface of revolution, the lines the child's and the parent's
contact normals meet along the snapped direction (:func:`_normals_meeting_lines`; polished on
check's rating where the whole contact is kept about them: a cover on a drum); for slides the box
axes / face normals, the frame axes, the contact surface's normal and the child's symmetry axis)
are each rated as they are and after the local fit below, with ``faom check``'s own measures
(:func:`faom.check.check_line`; over the current line's collision-free range when the limits are
tightened afterwards); the best (passing first, then a line from the parts' geometry before the
start left as it was, then the attachment cost for hinges, or the whole contact's drift
(:meth:`ContactCost.whole`) where smaller, the rating for slides and continuous joints) must not
be rated worse than the current line at check's resolution, else (revolute and continuous
joints) the start's snapped direction through the start and through the lines the contact
normals meet is polished on check's own rating (:func:`_rescue`), and failing that the current
line is *kept* and the notes say why. Where the answer passes check and check also passes a line
farther than ``ambiguous_deg`` / ``ambiguous_dist`` from it (one of the search, or a probe), the
joint is *ambiguous* under check and refine says so (:attr:`LineFit.ambiguous`, the notes, with
what the annotator should do: look at the sweep, set the line by hand if it is wrong).

The local fit:

Revolute (and continuous) joints. Interpenetration alone is flat for a hinge (a lid turned about
any line above its rim never collides), so the refinement combines:

1. **direction**: the *contact-boundary line* (a PCA line through the child's samples that
   touch the parent, within 8 % of the diagonal of the current line:
   :func:`faom.joints.hinge_from_contact`), then snapped (within 12 deg) to the nearest of the
   directions hinges run along: the canonical frame's axes and the directions both parts share
   first, else any box axis, dominant face normal or face-face edge direction of either part
   (:func:`faom.joints.axis_candidates`);
2. **the child stays attached** (sweep-based contact preservation): over the first
   ``qmax`` (0.5 rad) of the motion on each side of rest, the samples of the child that touch
   the parent at rest (closer than 0.25 % of the diagonal), weighted by closeness to the
   candidate axis (Gaussian, sigma 3 % of the diagonal), should keep their distance to the
   parent. The cost is the weighted mean of ``|d_q - d_0|`` over those samples and states
   (fraction of the diagonal). A hinge line offset from the true one makes the contact next to
   it either sink into the parent or lift off, linearly in the offset; the position (two
   offsets perpendicular to the axis) is searched on a coarse then a fine grid (a grid line
   whose states farthest from rest alone already cost more than the best so far is rated no
   further: it cannot win), then the
   position is polished (Nelder-Mead; the direction too when it was not snapped); finally a
   *knuckle* (a convincingly cylindrical patch of the child around the line, a hinge barrel:
   :func:`faom.joints.knuckle_axis`) within 3 % of the diagonal moves the line onto its axis,
   since a barrel turns about its own axis;
3. **limits**: the full range is swept about the refined line and a limit beyond the state at
   which the parts start to collide (penetration deeper than the tolerance) is pulled back to
   the last collision-free state (limits are only ever tightened).

Prismatic joints: the slide axis is snapped to the child's box axis or dominant face normal
nearest the current axis (within 25 deg, :func:`faom.joints.propose_slide`), keeping the one
whose sweep penetrates least; the origin does not matter for a slide and is kept.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from reart_data.transforms import axis_angle

from .joints import (
    axis_candidates,
    hinge_from_contact,
    knuckle_axis,
    propose_slide,
    shared_directions,
    snap_direction,
    unit,
)
from .sweep import GAP_TOL, PEN_TOL, Sweeper, motion

log = logging.getLogger(__name__)

#: The first step of :func:`_polish_on_rating` (fraction of the diagonal): two starts along one
#: direction closer than this fall in the same valley of check's rating, so they are one start.
POLISH_STEP = 0.005


@dataclass
class RefineOptions:
    delta: float = 0.0025      # contact: closer than delta * diag at rest
    sigma: float = 0.03        # weight of a contact sample: exp(-(r / (sigma * diag))^2)
    qmax: float = 0.5          # rad of motion on each side of rest used by the cost
    n_states: int = 6          # states per side in the cost
    sink_weight: float = 1.0   # weight of a contact sample sinking into the parent (1: |d - d0| both ways)
    coarse: float = 0.05       # half-width of the coarse position grid (fraction of diag)
    coarse_step: float = 0.005
    fine_step: float = 0.001
    polish: bool = True
    knuckle: bool = True
    snap: bool = True
    snap_deg: float = 12.0
    tighten: bool = True
    pen_tol: float = PEN_TOL
    gap_tol: float = GAP_TOL
    search: bool = True        # the guarded search over candidate starts (off: the local fit only)
    search_deg: float = 15.0   # candidates within this angle of the current line ...
    search_dist: float = 0.08  # ... and this distance (fraction of diag) over the child's extent
    max_candidates: int = 6
    candidate_coarse: float = 0.02  # coarse grid half-width from a candidate start
    check_steps: int = 12      # states per side when rating a line
    ambiguous_deg: float = 2.0   # refine says "ambiguous" when check also passes a line this far off ...
    ambiguous_dist: float = 0.01  # ... or this far (fraction of diag, over the child's extent) from its answer
    probe: bool = True           # probe lines that far off when no line of the search shows the ambiguity


@dataclass
class LineFit:
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    cost: float = float("nan")
    notes: list[str] = field(default_factory=list)
    rating_before: float = float("nan")  # check's rating of the start and of the result
    rating_after: float = float("nan")
    ambiguous: str = ""      # why check cannot tell this line from another one (empty: it can)
    structural: bool = True  # a line from the parts' geometry (False: the start, unchanged)
    kept: bool = False       # the guard kept the start: every refined line was rated worse by check


def _perp_basis(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e1 = unit(np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0]))
    return e1, np.cross(a, e1)


class ContactCost:
    """The attachment cost of a hinge line (see the module docstring) for one joint's sweep."""

    def __init__(self, sweeper: Sweeper, lower: float, upper: float, opt: RefineOptions):
        self.sw, self.opt = sweeper, opt
        diag = sweeper.diag
        mask = sweeper.d0_parent < opt.delta * diag
        if mask.sum() < 20:  # parts that do not quite touch: the nearest samples
            k = min(len(sweeper.d0_parent), 200)
            mask = np.zeros(len(sweeper.d0_parent), dtype=bool)
            mask[np.argsort(sweeper.d0_parent)[:k]] = True
        self.pts = sweeper.points[mask]
        self.d0 = sweeper.d0_parent[mask]
        self.normals = None
        if opt.sink_weight != 1.0 and len(self.pts):
            self.normals = _toward_parent_normals(sweeper, self.pts)
        q0 = float(np.clip(0.0, lower, upper))
        hi = min(upper, q0 + opt.qmax)
        lo = max(lower, q0 - opt.qmax)
        qs = []
        if hi > q0:
            qs.extend(np.linspace(q0, hi, opt.n_states + 1)[1:])
        if lo < q0:
            qs.extend(np.linspace(q0, lo, opt.n_states + 1)[1:])
        self.qs = np.array(qs)
        # the state farthest from rest on each side (most drift): rated first against a bound
        self._far = []
        for side in (np.flatnonzero(self.qs > q0), np.flatnonzero(self.qs < q0)):
            if len(side):
                self._far.append(int(side[np.argmax(np.abs(self.qs[side] - q0))]))
        self.evals = 0
        self._rot_key, self._rots = None, {}  # _motion's rotations for the last direction

    def __call__(self, origin: np.ndarray, axis: np.ndarray, bound: float = np.inf) -> float:
        """The cost of the line. With ``bound`` (a grid search's best so far), where the states
        farthest from rest alone (each state's drift is >= 0) already make the cost no smaller than
        ``bound``, that lower bound is returned instead (>= ``bound``: the line cannot be the best;
        margin 1e-9 relative, far above rounding); a cost below ``bound`` is always the exact one."""
        self.evals += 1
        a = unit(axis)
        diag = self.sw.diag
        r = np.linalg.norm(np.cross(self.pts - origin, a), axis=1)
        w = np.exp(-(r / (self.opt.sigma * diag)) ** 2)
        keep = w > 1e-3
        if not keep.any() or len(self.qs) == 0:
            return 1.0
        pts, d0, w = self.pts[keep], self.d0[keep], w[keep]
        nrm = None if self.normals is None else self.normals[keep]
        # far from any contact the weights vanish: penalise the lost support
        support = float(w.sum()) / max(1.0, 0.05 * len(self.pts))
        penalty = 0.01 * max(0.0, 1.0 - support)
        terms: dict[int, float] = {}  # each state's weighted mean drift

        def rate_states(idx: list[int]) -> None:
            # the states' distances in one query (each sample's distance is its own)
            ds, n = self._dists(pts, origin, a, idx), len(pts)
            for k, i in enumerate(idx):
                terms[i] = float((w * np.abs(ds[k * n:(k + 1) * n] - d0)).sum() / w.sum())

        if nrm is None:
            if np.isfinite(bound) and len(self._far) < len(self.qs):
                rate_states(self._far)
                low = sum(terms.values()) / len(self.qs) / diag + penalty
                if low * (1.0 - 1e-9) >= bound:
                    return low
            rate_states([i for i in range(len(self.qs)) if i not in terms])
        else:
            for i, q in enumerate(self.qs):
                T = motion("revolute", origin, a, q)
                cur = pts @ T[:3, :3].T + T[:3, 3]
                d, c = _closest(self.sw._parent_scene, cur)
                sunk = np.einsum("ij,ij->i", c - cur, nrm @ T[:3, :3].T) < 0
                v = np.where(sunk, self.opt.sink_weight * d, np.abs(d - d0))
                terms[i] = float((w * v).sum() / w.sum())
        total = 0.0
        for i in range(len(self.qs)):  # summed in the states' order, whichever were rated first
            total += terms[i]
        return total / len(self.qs) / diag + penalty


    def whole(self, origin: np.ndarray, axis: np.ndarray) -> float:
        """The whole contact's drift about a line (fraction of the diagonal): the unweighted mean of
        ``|d_q - d_0|`` over every contact sample and the cost's states. Near 0 where the child
        touches its parent on a surface of revolution about the line (a cover on a drum), whatever
        the distance from the contact to the line, which the weighted cost cannot see."""
        a = unit(axis)
        if not len(self.pts) or len(self.qs) == 0:
            return 1.0
        total = 0.0
        ds, n = self._dists(self.pts, origin, a, range(len(self.qs))), len(self.pts)
        for i in range(len(self.qs)):
            total += float(np.abs(ds[i * n:(i + 1) * n] - self.d0).mean())
        return total / len(self.qs) / self.sw.diag

    def _dists(self, pts: np.ndarray, origin: np.ndarray, a: np.ndarray, idx) -> np.ndarray:
        """The distances to the parent of ``pts`` turned about the line to the cost's states ``idx``,
        state after state, in one query."""
        cur = []
        for i in idx:
            T = self._motion(origin, a, self.qs[i])
            cur.append(pts @ T[:3, :3].T + T[:3, 3])
        return self.sw._dist(self.sw._parent_scene, np.concatenate(cur))

    def _motion(self, origin: np.ndarray, a: np.ndarray, q: float) -> np.ndarray:
        """``motion("revolute", origin, a, q)``, its rotations kept for the last direction (a grid
        search tries many origins along one direction)."""
        key = a.tobytes()
        if self._rot_key != key:
            self._rot_key, self._rots = key, {}
        R = self._rots.get(q)
        if R is None:
            R = self._rots[q] = axis_angle(a, q)
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = origin - R @ origin
        return T


def _closest(scene, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import open3d as o3d

    ans = scene.compute_closest_points(o3d.core.Tensor(np.asarray(pts, np.float32)))
    c = ans["points"].numpy().astype(float)
    return np.linalg.norm(c - pts, axis=1), c


def _toward_parent_normals(sw: Sweeper, pts: np.ndarray) -> np.ndarray:
    """Unit normals of the child's surface at ``pts``, turned to face the parent where the two do
    not quite touch (outward child normals otherwise)."""
    import open3d as o3d

    ans = sw.scene(sw.moving_mesh).compute_closest_points(o3d.core.Tensor(np.asarray(pts, np.float32)))
    n = ans["primitive_normals"].numpy().astype(float)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    d, c = _closest(sw._parent_scene, pts)
    gap = c - pts
    apart = d > 1e-6 * sw.diag
    flip = apart & (np.einsum("ij,ij->i", gap, n) < 0)
    n[flip] *= -1.0
    return n


def refine_revolute(sw: Sweeper, origin, axis, lower: float, upper: float,
                    opt: RefineOptions | None = None) -> LineFit:
    """Refine a hinge line (see the module docstring); ``origin``/``axis`` the current line."""
    opt = opt or RefineOptions()
    origin, axis = np.asarray(origin, float), unit(axis)
    diag = sw.diag
    notes = []
    cost = ContactCost(sw, lower, upper, opt)
    prop = hinge_from_contact(sw.points, sw.d0_parent, diag, guess=(origin, axis), delta=opt.delta)
    if prop is not None:
        c, u, info = prop
        notes.append(f"contact line through {info['points']} samples (spread {info['spread']:.2f})")
        axis = u
    else:
        notes.append("no straight contact run near the line")
    if opt.snap:
        child_c = axis_candidates(sw.moving_mesh)
        parent_c = axis_candidates(sw.parent_mesh)
        frame_axes = [np.eye(3)[i] for i in range(3)]
        snapped, moved, snapped_dir = snap_direction(axis, child_c + parent_c, opt.snap_deg,
                                                     preferred=frame_axes + shared_directions(child_c, parent_c))
        if snapped_dir:
            notes.append(f"direction snapped {moved:.1f} deg to a frame axis / edge direction of the parts")
        axis = snapped
    else:
        snapped_dir = False
    e1, e2 = _perp_basis(axis)

    def grid(center: np.ndarray, half: float, step: float) -> tuple[np.ndarray, float]:
        ks = np.arange(-half, half + 1e-12, step) * diag
        best, best_c = center, cost(center, axis)
        for dx in ks:
            for dy in ks:
                o = center + e1 * dx + e2 * dy
                c_ = cost(o, axis, bound=best_c)  # the exact cost where it is below best_c
                if c_ < best_c:
                    best, best_c = o, c_
        return best, best_c

    o1, _ = grid(origin, opt.coarse, opt.coarse_step)
    o2, c2 = grid(o1, opt.coarse_step * 1.5, opt.fine_step)
    a2 = axis
    if opt.polish:
        # the direction is polished too unless it was snapped to the parts' edges (the cost is
        # nearly flat in tilt: a snapped direction is the better estimate)
        n_par = 2 if snapped_dir else 4

        def f(p):
            p = np.concatenate([p, np.zeros(4 - n_par)])
            a = unit(axis + e1 * p[2] + e2 * p[3])
            return cost(o2 + (e1 * p[0] + e2 * p[1]) * diag, a)

        simplex = np.array([[0, 0, 0, 0], [0.003, 0, 0, 0], [0, 0.003, 0, 0], [0, 0, 0.02, 0],
                            [0, 0, 0, 0.02]])[:n_par + 1, :n_par]
        res = minimize(f, np.zeros(n_par), method="Nelder-Mead",
                       options={"xatol": 1e-4, "fatol": 1e-7, "maxiter": 200, "initial_simplex": simplex})
        if res.fun < c2:
            p = np.concatenate([res.x, np.zeros(4 - n_par)])
            a2 = unit(axis + e1 * p[2] + e2 * p[3])
            o2 = o2 + (e1 * p[0] + e2 * p[1]) * diag
            c2 = float(res.fun)
    notes.append(f"attachment cost {c2 * 100:.3f}% diag after {cost.evals} evaluations")
    if opt.knuckle:
        kn = knuckle_axis(sw.points, diag, (o2, a2))
        if kn is not None:
            ko, ka, info = kn
            off = np.linalg.norm(np.cross(ko - o2, a2))
            if off < 0.03 * diag:
                notes.append(f"knuckle: cylinder r={info['radius'] * 100:.2f}% diag over {info['arc_deg']:.0f} deg "
                             f"(rms {info['rms'] * 100:.2f}% diag) {off / diag * 100:.2f}% diag away: the pin is "
                             "its axis")
                o2 = ko - a2 * ((ko - o2) @ a2)
                if not snapped_dir:
                    a2 = ka
    # keep the origin near the child: the foot of the child's centre on the line
    cc = sw.moving_mesh.bounds.mean(axis=0) if len(sw.moving_mesh.vertices) else o2
    o2 = o2 + a2 * ((cc - o2) @ a2)
    return LineFit(o2, a2, lower, upper, c2, notes)


def refine_prismatic(sw: Sweeper, origin, axis, lower: float, upper: float,
                     opt: RefineOptions | None = None) -> LineFit:
    """Snap a slide axis to the child's geometry (see the module docstring)."""
    opt = opt or RefineOptions()
    axis = unit(axis)
    a, info = propose_slide(sw.moving_mesh, sw.parent_mesh, sw.points, sw.d0_parent, sw.diag, guess_axis=axis)
    notes = [info.get("reason") or f"slide axis snapped to the child's box/face directions ({info['candidates']} "
                                   "candidates)"]
    structural = "reason" not in info
    res0 = sw.run(origin, axis, lower, upper, "prismatic", n_steps=12)
    res1 = sw.run(origin, a, lower, upper, "prismatic", n_steps=12)
    if res1.max_pen > res0.max_pen + opt.pen_tol * sw.diag:
        notes.append(f"kept the current axis: the snapped one penetrates {res1.max_pen / sw.diag * 100:.2f}% diag")
        a, structural = axis, False
    return LineFit(np.asarray(origin, float), a, lower, upper, float("nan"), notes, structural=structural)


def tighten_limits(sw: Sweeper, jtype: str, origin, axis, lower: float, upper: float,
                   pen_tol: float = PEN_TOL, n_steps: int = 48) -> tuple[float, float, list[str]]:
    """Pull each limit back to the last state before the parts collide (never widen)."""
    res = sw.run(origin, axis, lower, upper, jtype, n_steps=n_steps, pen_tol=pen_tol)
    notes = []
    q = res.states
    lo, hi = lower, upper
    q0 = float(np.clip(0.0, lower, upper))
    if res.collide_upper is not None:
        ok = q[(q >= q0) & (q < res.collide_upper)]
        hi = float(ok.max()) if len(ok) else q0
        notes.append(f"upper limit {upper:.4g} -> {hi:.4g} (parts collide from {res.collide_upper:.4g})")
    if res.collide_lower is not None:
        ok = q[(q <= q0) & (q > res.collide_lower)]
        lo = float(ok.min()) if len(ok) else q0
        notes.append(f"lower limit {lower:.4g} -> {lo:.4g} (parts collide from {res.collide_lower:.4g})")
    return lo, hi, notes


def _line_dist(o_ref, a_ref, o, a, pts: np.ndarray) -> float:
    """Largest distance between two lines over the extent of ``pts`` along the second."""
    t = (pts - o) @ a
    ends = (t.min(), t.max()) if len(t) else (0.0, 0.0)
    return max(float(np.linalg.norm(np.cross(o + a * tt - o_ref, a_ref))) for tt in ends)


def _angle(a, b) -> float:
    return float(np.degrees(np.arccos(min(1.0, abs(float(unit(a) @ unit(b)))))))


def _box_edges(mesh) -> list[tuple[np.ndarray, np.ndarray]]:
    """The 12 edges (midpoint, direction) of a mesh's axis-aligned box and of its oriented box."""
    from .joints import oriented_bounds

    out = []
    boxes = [(np.eye(4), mesh.bounds)]
    try:
        T, ext = oriented_bounds(mesh)
        Ti = np.linalg.inv(T)
        boxes.append((Ti, np.array([-ext / 2, ext / 2])))
    except Exception as err:  # flat parts
        log.debug("oriented bounds failed: %s", err)
    for T, (lo, hi) in boxes:
        for k in range(3):
            i, j = [m for m in range(3) if m != k]
            for a in (lo[i], hi[i]):
                for b in (lo[j], hi[j]):
                    c = np.zeros(3)
                    c[i], c[j], c[k] = a, b, (lo[k] + hi[k]) / 2
                    out.append((T[:3, :3] @ c + T[:3, 3], T[:3, :3][:, k].copy()))
    return out


def candidate_lines(sw: Sweeper, jtype: str, origin, axis,
                    opt: RefineOptions) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """Starts for the local fit besides the current line (the guarded search, module docstring):
    the contact region's straight runs, the child's and the parent's box edges and, for revolute
    and continuous joints, the child's axis of rotational symmetry; for prismatic joints the
    child's and the parent's box axes and face normals and the frame axes. Only those within
    ``opt.search_deg`` and ``opt.search_dist`` (diag) of the current line, signed like it,
    nearest first, at most ``opt.max_candidates``."""
    origin, axis = np.asarray(origin, float), unit(axis)
    diag = sw.diag
    pts = sw.moving_mesh.vertices if len(sw.moving_mesh.vertices) else sw.points
    centre = pts.mean(axis=0)
    raw: list[tuple[np.ndarray, np.ndarray, str]] = []
    sym = _symmetry_axis(sw.moving_mesh)
    if jtype == "prismatic":
        dirs = [(d, "child box axis / face normal") for d in propose_slide_candidates(sw.moving_mesh)]
        dirs += [(d, "parent box axis / face normal") for d in propose_slide_candidates(sw.parent_mesh)]
        dirs += [(np.eye(3)[i], "frame axis") for i in range(3)]
        # a lid lifted off its pot moves along the normal of the surface it rests on, and along
        # the axis both parts share when they are round
        n = _contact_normal(sw)
        if n is not None:
            dirs.append((n, "normal of the contact surface"))
        if sym is not None:
            dirs.append((sym[1], "child's axis of rotational symmetry"))
        for d, why in dirs:
            if _angle(d, axis) <= opt.search_deg:
                raw.append((origin, d if d @ axis > 0 else -d, why))
    else:
        from .joints import contact_points, ransac_lines

        cp = contact_points(sw.points, sw.d0_parent, diag, opt.delta)
        for c, u, n in ransac_lines(cp, tol=0.01 * diag, n_lines=6) if len(cp) >= 15 else []:
            raw.append((c, u, f"contact run ({n} samples)"))
        for who, mesh in (("child", sw.moving_mesh), ("parent", sw.parent_mesh)):
            if len(mesh.faces):
                raw.extend((c, u, f"{who} box edge") for c, u in _box_edges(mesh))
        if len(sw.moving_mesh.faces):
            # a rocker pivots on its symmetry line: the lines through the child's box centre
            raw.extend((c, u, "child box centre line") for c, u in _box_centre_lines(sw.moving_mesh))
        if sym is not None:
            raw.append((sym[0], sym[1], "child's axis of rotational symmetry"))
        # contact kept while turning: the surface the child touches is one of revolution about the axis
        for who, mesh in (("child", sw.moving_mesh), ("parent", sw.parent_mesh)):
            line = _contact_revolution_axis(sw, mesh)
            if line is not None:
                raw.append((line[0], line[1], f"axis of the {who}'s contact surface as a surface of revolution"))
    out = []
    for c, u, why in raw:
        u = unit(u)
        if u @ axis < 0:
            u = -u
        ang = _angle(u, axis)
        # how far the candidate is from the current line where the child is (a tilted guess moves
        # away from every candidate at the child's ends: that is its tilt, not its offset)
        foot = origin + axis * ((centre - origin) @ axis)
        dist = float(np.linalg.norm(np.cross(foot - c, u))) / diag if jtype != "prismatic" else 0.0
        if ang > opt.search_deg or dist > opt.search_dist:
            continue
        if any(_angle(u, v) < 0.5 and (jtype == "prismatic" or _line_dist(c, u, o, v, pts) < 0.003 * diag)
               for o, v, _, _ in out):
            continue
        out.append((c, u, why, ang / opt.search_deg + dist / opt.search_dist))
    out.sort(key=lambda x: x[3])
    return [(c, u, why) for c, u, why, _ in out[:opt.max_candidates]]


def _symmetry_axis(mesh) -> tuple[np.ndarray, np.ndarray] | None:
    """The mesh's axis of rotational symmetry (origin, axis) where it is a surface of revolution."""
    if not len(mesh.faces):
        return None
    try:
        from .joints import revolution_axis

        fit = revolution_axis(mesh, n_samples=4000)
    except Exception as err:  # no symmetry proposal available
        log.debug("no symmetry axis: %s", err)
        return None
    return (fit.origin, fit.axis) if fit.ok else None


def _contact_normal(sw: Sweeper) -> np.ndarray | None:
    """The dominant normal of the child's surface where it touches the parent at rest (the
    eigenvector of the normals' scatter with the largest eigenvalue), or None without contact."""
    import open3d as o3d

    pts = sw.points[sw.contact_mask()]
    if len(pts) < 20 or not len(sw.moving_mesh.faces):
        return None
    ans = sw.scene(sw.moving_mesh).compute_closest_points(o3d.core.Tensor(np.asarray(pts, np.float32)))
    n = ans["primitive_normals"].numpy().astype(float)
    n = n[np.linalg.norm(n, axis=1) > 0.5]
    if len(n) < 20:
        return None
    return unit(np.linalg.eigh(n.T @ n)[1][:, -1])


def _contact_revolution_axis(sw: Sweeper, mesh) -> tuple[np.ndarray, np.ndarray] | None:
    """The line every normal of ``mesh`` meets where the child touches the parent at rest
    (:func:`faom.joints.fit_revolution_line` on the contact samples' nearest points of ``mesh``),
    or None without contact."""
    import open3d as o3d

    from .joints import fit_revolution_line

    pts = sw.points[sw.contact_mask()]
    if len(pts) < 20 or not len(mesh.faces):
        return None
    ans = sw.scene(mesh).compute_closest_points(o3d.core.Tensor(np.asarray(pts, np.float32)))
    n = ans["primitive_normals"].numpy().astype(float)
    ok = np.linalg.norm(n, axis=1) > 0.5
    if ok.sum() < 20:
        return None
    o, a, _ = fit_revolution_line(ans["points"].numpy().astype(float)[ok], n[ok])
    return (o, a) if np.isfinite(o).all() and np.isfinite(a).all() else None


def _normals_meeting_line(sw: Sweeper, mesh, axis: np.ndarray) -> np.ndarray | None:
    """The origin of the line along ``axis`` that the normals of ``mesh`` meet where the child
    touches the parent at rest, or None: least squares in the plane normal to the axis (each
    normal line's distance to the point, unnormalised, so that a normal along the axis, a face
    sliding in its own plane, weighs nothing), Cauchy-reweighted. A part that slides on a surface
    of revolution about a known direction (a rotating cover on a drum) turns about this line."""
    import open3d as o3d

    pts = sw.points[sw.contact_mask()]
    if len(pts) < 20 or not len(mesh.faces):
        return None
    ans = sw.scene(mesh).compute_closest_points(o3d.core.Tensor(np.asarray(pts, np.float32)))
    n = ans["primitive_normals"].numpy().astype(float)
    p = ans["points"].numpy().astype(float)
    ok = np.linalg.norm(n, axis=1) > 0.5
    if ok.sum() < 20:
        return None
    a = unit(axis)
    e1, e2 = _perp_basis(a)
    P = np.stack([p[ok] @ e1, p[ok] @ e2], axis=1)
    N = np.stack([n[ok] @ e1, n[ok] @ e2], axis=1)
    s2 = (N ** 2).sum(axis=1)
    if (s2 > 0.25).sum() < 20:
        return None
    Q = s2[:, None, None] * np.eye(2)[None] - N[:, :, None] * N[:, None, :]
    w = np.ones(len(P))
    c = P.mean(axis=0)
    for _ in range(8):
        A = np.einsum("i,ijk->jk", w, Q)
        if abs(np.linalg.det(A)) < 1e-12 * max(1.0, float(np.trace(A))) ** 2:
            return None
        c = np.linalg.solve(A, np.einsum("i,ijk,ik->j", w, Q, P))
        res = np.abs(N[:, 0] * (c - P)[:, 1] - N[:, 1] * (c - P)[:, 0])
        scale = max(1.4826 * float(np.median(res[s2 > 0.25])), 1e-9 * sw.diag)
        w = 1.0 / (1.0 + (res / (2.5 * scale)) ** 2)
    return e1 * c[0] + e2 * c[1] + a * float(pts.mean(axis=0) @ a)


def _polish_on_rating(sw: Sweeper, jtype: str, origin, axis, lower: float, upper: float,
                      opt: RefineOptions, max_evals: int = 40) -> np.ndarray:
    """The line's origin moved (across the axis, Nelder-Mead) to lower check's own rating."""
    e1, e2 = _perp_basis(axis)
    diag = sw.diag

    def f(x):
        return rate(sw, jtype, origin + (e1 * x[0] + e2 * x[1]) * diag, axis, lower, upper, opt).rating

    res = minimize(f, np.zeros(2), method="Nelder-Mead",
                   options={"xatol": 5e-4, "fatol": 1e-3, "maxfev": max_evals,
                            "initial_simplex": np.array([[0.0, 0.0], [POLISH_STEP, 0.0], [0.0, POLISH_STEP]])})
    return origin + (e1 * res.x[0] + e2 * res.x[1]) * diag


def _snapped(sw: Sweeper, axis, opt: RefineOptions) -> np.ndarray:
    """``axis`` snapped to the parts' directions as in the local fit (unchanged when none is near)."""
    child_c, parent_c = axis_candidates(sw.moving_mesh), axis_candidates(sw.parent_mesh)
    a, _, _ = snap_direction(axis, child_c + parent_c, opt.snap_deg,
                             preferred=[np.eye(3)[i] for i in range(3)] + shared_directions(child_c, parent_c))
    return a


def _normals_meeting_lines(sw: Sweeper, origin, axis, opt: RefineOptions,
                           a: np.ndarray | None = None) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """The lines along ``a`` (default: ``axis`` snapped) that the child's and the parent's contact
    normals meet (:func:`_normals_meeting_line`), within ``opt.search_dist`` of the line
    ``(origin, axis)`` where the child is."""
    a = _snapped(sw, axis, opt) if a is None else a
    pts = sw.moving_mesh.vertices if len(sw.moving_mesh.vertices) else sw.points
    foot = origin + axis * ((pts.mean(axis=0) - origin) @ axis)
    out = []
    for who, mesh in (("child", sw.moving_mesh), ("parent", sw.parent_mesh)):
        o = _normals_meeting_line(sw, mesh, a)
        if o is None or np.linalg.norm(np.cross(foot - o, a)) > opt.search_dist * sw.diag:
            continue
        # both parts' normals meeting on nearly one line (a hinge's knuckle, a cover on its drum)
        # give one start: the polish from either ends in the same valley
        if any(np.linalg.norm(np.cross(o - o1, a)) < POLISH_STEP * sw.diag for o1, _, _ in out):
            continue
        out.append((o, a, f"the line the {who}'s contact normals meet"))
    return out


def _rescue(sw: Sweeper, jtype: str, origin, axis, lower: float, upper: float, rlo: float, rhi: float,
            r0, opt: RefineOptions):
    """Where no line of the search is rated by check at least as well as the start (revolute and
    continuous joints): the start's direction snapped to the parts' directions (as in the local
    fit), through the start and through the lines the child's and the parent's contact normals
    meet (:func:`_normals_meeting_line`, within ``opt.search_dist`` of the start where the child
    is), each polished on check's own rating; the best one check rates no worse than the start
    (``(fit, why, rating)``), or None."""
    a = _snapped(sw, axis, opt)
    starts = [(origin, "the start, direction snapped")]
    starts += [(o, why) for o, _, why in _normals_meeting_lines(sw, origin, axis, opt, a)]
    best = None
    for o, why in starts:
        o2 = _polish_on_rating(sw, jtype, o, a, rlo, rhi, opt)
        r = rate(sw, jtype, o2, a, rlo, rhi, opt, n_steps=24)
        log.debug("rescue from %s: rating %.3f", why, r.rating)
        if r.rating <= r0.rating + 1e-9 and (best is None or r.rating < best[2].rating):
            best = (LineFit(o2, a, lower, upper, notes=[f"{why}, polished on check's rating"]),
                    f"{why} (polished on check's rating; no line of the search was rated as well as the start)", r)
    return best


def _box_centre_lines(mesh) -> list[tuple[np.ndarray, np.ndarray]]:
    """The lines through the centre of a mesh's axis-aligned and oriented boxes along their axes."""
    from .joints import oriented_bounds

    out = [(mesh.bounds.mean(axis=0), np.eye(3)[k]) for k in range(3)]
    try:
        T, _ = oriented_bounds(mesh)
        Ti = np.linalg.inv(T)
        out.extend((Ti[:3, 3].copy(), Ti[:3, k].copy()) for k in range(3))
    except Exception as err:  # flat parts
        log.debug("oriented bounds failed: %s", err)
    return out


def propose_slide_candidates(mesh) -> list[np.ndarray]:
    from .joints import slide_candidates

    return slide_candidates(mesh) if len(mesh.faces) else []


def rate(sw: Sweeper, jtype: str, origin, axis, lower: float, upper: float, opt: RefineOptions,
         n_steps: int | None = None):
    """``faom check``'s figures of a line (:func:`faom.check.check_line`)."""
    from .check import check_line

    return check_line(sw, sw.name, jtype, origin, axis, lower, upper, opt.pen_tol, opt.gap_tol,
                      n_steps=n_steps or opt.check_steps)


def refine_joint(sw: Sweeper, jtype: str, origin, axis, lower: float, upper: float,
                 opt: RefineOptions | None = None) -> LineFit:
    """Refine one joint of type ``jtype`` as a guarded search (module docstring); fixed joints are
    returned unchanged. The result is never rated worse by ``check`` than the start: then the
    start is kept (the notes say so, and why)."""
    opt = opt or RefineOptions()
    origin, axis = np.asarray(origin, float), unit(axis)
    if jtype not in ("revolute", "continuous", "prismatic"):
        return LineFit(origin, axis, lower, upper, float("nan"), ["fixed joint: unchanged"])
    local = refine_prismatic if jtype == "prismatic" else refine_revolute
    # lines are rated over the current line's collision-free range when the limits are to be
    # tightened anyway (a collision past it is the limits' fault, not the line's)
    rlo, rhi = lower, upper
    if opt.tighten and jtype in ("revolute", "prismatic"):
        tlo, thi, _ = tighten_limits(sw, jtype, origin, axis, lower, upper, opt.pen_tol)
        if thi - tlo > 1e-9:
            rlo, rhi = tlo, thi
    fits = [(local(sw, origin, axis, lower, upper, opt), "the current line (fitted)")]
    if opt.search:
        wide = RefineOptions(**{**opt.__dict__, "coarse": opt.candidate_coarse})
        for c, u, why in candidate_lines(sw, jtype, origin, axis, opt):
            fits.append((LineFit(c, u, lower, upper, notes=[f"{why}, as it is"]), f"{why} (as it is)"))
            if jtype != "prismatic":
                fits.append((local(sw, c, u, lower, upper, wide), f"{why} (fitted)"))
        if jtype != "prismatic":
            # a child turning on a surface of revolution far from the line (a cover on a drum): the
            # line its contact normals meet, fitted on check's own rating where the whole contact is
            # kept about it (the local fit's attachment cost looks near the line only)
            kept = ContactCost(sw, lower, upper, opt)
            for c, u, why in _normals_meeting_lines(sw, origin, axis, opt):
                fits.append((LineFit(c, u, lower, upper, notes=[f"{why}, as it is"]), f"{why} (as it is)"))
                if kept.whole(c, u) <= opt.gap_tol:
                    o2 = _polish_on_rating(sw, jtype, c, u, rlo, rhi, opt)
                    fits.append((LineFit(o2, u, lower, upper, notes=[f"{why}, polished on check's rating"]),
                                 f"{why} (polished on check's rating)"))
    scored = []
    attach = ContactCost(sw, lower, upper, opt) if jtype == "revolute" else None
    for f, why in fits:
        r = rate(sw, jtype, f.origin, f.axis, rlo, rhi, opt)
        # passing check is what counts first; among lines that pass (or fail equally), the
        # attachment cost (hinges: the same cost for every line; the smaller of the contact's drift
        # near the line and the whole contact's, so that a child kept on a surface of revolution
        # about a line far from it counts as attached) or the rating (slides, caps)
        tie = (min(attach(f.origin, f.axis), attach.whole(f.origin, f.axis)) if attach is not None
               else r.rating)
        # where check cannot tell lines apart (both pass), a line from the parts' geometry beats
        # the start left as it was (a slide runs along a box axis, a face normal, a symmetry axis)
        scored.append(((max(1.0, round(r.rating, 3)), 0 if f.structural else 1, tie), f, why, r))
    scored.sort(key=lambda x: x[0])
    for key, _f, why, r in scored:
        log.debug("candidate %s: rating %.3f, key %s", why, r.rating, key)
    # the guard, at check's own resolution: the best candidate that check does not rate worse
    r0 = rate(sw, jtype, origin, axis, rlo, rhi, opt, n_steps=24)
    chosen = None
    for _, f, why, _r in scored[:3]:
        r1 = rate(sw, jtype, f.origin, f.axis, rlo, rhi, opt, n_steps=24)
        if r1.rating <= r0.rating + 1e-9:
            chosen = (f, why, r1)
            break
    if chosen is None and opt.search and jtype in ("revolute", "continuous"):
        chosen = _rescue(sw, jtype, origin, axis, lower, upper, rlo, rhi, r0, opt)
    if chosen is None:
        _, f, why, r1 = scored[0]
        r1 = rate(sw, jtype, f.origin, f.axis, rlo, rhi, opt, n_steps=24)
        fit = LineFit(origin, axis, lower, upper, float("nan"),
                      [f"kept: every refined line is rated worse by check than the current one (best, from {why}: "
                       f"pen {r1.pen / sw.diag * 100:.2f}% gap {r1.gap / sw.diag * 100:.2f}% diag, rating "
                       f"{r1.rating:.2f}; current: pen {r0.pen / sw.diag * 100:.2f}% gap "
                       f"{r0.gap / sw.diag * 100:.2f}%, rating {r0.rating:.2f})"], kept=True)
        r1 = r0
    else:
        fit, why, r1 = chosen
        fit.notes.insert(0, f"search: {len(fits)} starts, best from {why}: check rating {r0.rating:.2f} -> "
                            f"{r1.rating:.2f} (<= 1 passes)")
    fit.rating_before, fit.rating_after = r0.rating, r1.rating
    if r1.rating <= 1.0:
        fit.ambiguous = _ambiguity(sw, jtype, fit, r1.rating, scored, rlo, rhi, opt)
        if fit.ambiguous:
            fit.notes.insert(1, "ambiguous: " + fit.ambiguous + "; look at this joint on `faom animate`'s contact "
                                "sheet and, if the line is wrong, set it by hand (`faom joint ... --origin --axis`)")
    if (rlo, rhi) != (lower, upper):
        fit.notes.insert(1, f"lines rated over [{rlo:.4g}, {rhi:.4g}], the current line's collision-free range")
    if opt.tighten and jtype in ("revolute", "prismatic"):
        lo, hi, notes = tighten_limits(sw, jtype, fit.origin, fit.axis, lower, upper, opt.pen_tol)
        fit.lower, fit.upper = lo, hi
        fit.notes.extend(notes)
    return fit


def _ambiguity(sw: Sweeper, jtype: str, fit: LineFit, rating: float, scored: list, lower: float, upper: float,
               opt: RefineOptions) -> str:
    """Why ``check`` cannot tell the chosen line (which passes it) from another one, or "": a line
    of the search, or a probe (the line moved ``opt.ambiguous_dist`` diag across itself, or a slide
    tilted ``opt.ambiguous_deg``, four each), that passes check too and lies farther than
    ``opt.ambiguous_deg`` / ``opt.ambiguous_dist`` from it (over the child's extent)."""
    diag = sw.diag
    pts = sw.moving_mesh.vertices if len(sw.moving_mesh.vertices) else sw.points

    def apart(o, a) -> tuple[float, float]:
        ang, d = line_errors(fit.origin, fit.axis, o, a, pts)
        return ang, (d / diag if jtype != "prismatic" else 0.0)

    def far(ang: float, d: float) -> bool:
        return ang > opt.ambiguous_deg + 1e-6 or d > opt.ambiguous_dist + 1e-6

    alts = []
    for _, f, why, r in scored:
        ang, d = apart(f.origin, f.axis)
        if r.rating <= 1.0 and far(ang, d):
            alts.append((max(ang / opt.ambiguous_deg, d / opt.ambiguous_dist), why, ang, d, r.rating))
    if not alts and opt.probe:
        e1, e2 = _perp_basis(fit.axis)
        for k, e in enumerate((e1, e2, -e1, -e2)):
            if jtype == "prismatic":
                o, a = fit.origin, axis_angle(e, np.radians(opt.ambiguous_deg) * 1.001) @ fit.axis
                why = f"the slide tilted {opt.ambiguous_deg:g} deg"
            else:
                o, a = fit.origin + e * opt.ambiguous_dist * 1.001 * diag, fit.axis
                why = f"the line moved {opt.ambiguous_dist * 100:g}% diag across itself"
            r = rate(sw, jtype, o, a, lower, upper, opt)
            if r.rating <= 1.0:
                ang, d = apart(o, a)
                alts.append((1.0, f"{why} (probe {k + 1} of 4)", ang, d, r.rating))
                break
    if not alts:
        return ""
    _, why, ang, d, r = max(alts)
    where = f"{ang:.1f} deg" + (f", {d * 100:.2f}% diag" if jtype != "prismatic" else "")
    return (f"check also passes {why}, {where} from this line (rating {r:.2f}; this line {rating:.2f}): its "
            f"measures cannot place this joint to within {opt.ambiguous_deg:g} deg"
            + (f" / {opt.ambiguous_dist * 100:g}% diag" if jtype != "prismatic" else ""))


def line_errors(o_ref, a_ref, o, a, extent_pts: np.ndarray) -> tuple[float, float]:
    """(axis angle in degrees, up to sign; largest distance between the two lines over the extent
    of ``extent_pts`` along the line ``(o, a)``) — the recovery measure of the report."""
    a_ref, a = unit(a_ref), unit(a)
    ang = float(np.degrees(np.arccos(min(1.0, abs(float(a_ref @ a))))))
    t = (np.asarray(extent_pts) - o) @ a
    dists = [np.linalg.norm(np.cross(o + a * tt - o_ref, a_ref)) for tt in (t.min(), t.max())]
    return ang, float(max(dists))


def perturb(origin, axis, diag: float, rng: np.random.Generator, tilt_deg=(5.0, 10.0),
            shift=(0.02, 0.05)) -> tuple[np.ndarray, np.ndarray]:
    """A perturbed guess: axis tilted by a random angle in ``tilt_deg`` about a random
    perpendicular, origin moved by ``shift`` (fractions of ``diag``) in a random direction."""
    axis = unit(axis)
    t = rng.normal(size=3)
    t -= (t @ axis) * axis
    t = unit(t)
    a = axis_angle(t, np.radians(rng.uniform(*tilt_deg))) @ axis
    d = rng.normal(size=3)
    d = unit(d - (d @ axis) * axis)
    return np.asarray(origin, float) + d * rng.uniform(*shift) * diag, a


@dataclass
class JointRefinement:
    """Before and after figures of one refined joint (lengths in the project's units)."""

    joint: str
    type: str
    before: LineFit
    after: LineFit
    pen_before: float
    pen_after: float
    gap_before: float
    gap_after: float
    moved: float
    turned_deg: float
    rating_before: float = float("nan")  # faom check's rating (max of pen / pen_tol, gap / gap_tol)
    rating_after: float = float("nan")


def refine_project(project, joints: list[str] | None = None, opt: RefineOptions | None = None,
                   n_points: int = 6000, save: bool = True) -> list[JointRefinement]:
    """Refine the named (default: every movable) joints of a project and write the annotation."""
    from tqdm import tqdm

    opt = opt or RefineOptions()
    meshes = project.part_meshes()
    model = project.articulated(meshes)
    specs = [project.joint(n) for n in joints] if joints else [j for j in project.joints if j.movable]
    out = []
    for j in tqdm(specs, desc="refine", unit="joint", disable=None):
        if not j.movable:
            continue
        lo, hi = j.range()
        sw = Sweeper(model, j.name, n_points=n_points, meshes=meshes)
        fit = refine_joint(sw, j.type, j.origin, j.axis, lo, hi, opt)
        before = LineFit(j.origin, unit(j.axis), lo, hi)
        r0 = rate(sw, j.type, j.origin, j.axis, lo, hi, opt, n_steps=24)
        r1 = rate(sw, j.type, fit.origin, fit.axis, fit.lower, fit.upper, opt, n_steps=24)
        ang, dist = line_errors(j.origin, j.axis, fit.origin, fit.axis, sw.moving_mesh.vertices)
        out.append(JointRefinement(j.name, j.type, before, fit, r0.pen, r1.pen, r0.gap, r1.gap, dist, ang,
                                   r0.rating, r1.rating))
        if j.type == "continuous":
            new = type(j)(j.name, j.type, j.parent, j.child, fit.origin, fit.axis)
        else:
            new = type(j)(j.name, j.type, j.parent, j.child, fit.origin, fit.axis, fit.lower, fit.upper)
        project.set_joint(new)
    if save:
        project.save()
    return out
