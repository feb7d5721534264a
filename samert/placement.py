"""Placement: choose models, sizes, joint states and spots on a desk, drop them with physics, and
record the settled scene (the engine-independent check of the result: ``samert.plausibility``).

Why one module of ~530 lines: the placer's loop (draw a candidate, drop, judge, resample) works on
its candidates, the prepared models and distractors and its one physics world together; the
parameters and the prepared models beside it are what that loop reads. (``unseen_instances``, a
judge of rendered labels, could move to ``samert.sample``.)

Frames and units: metres, radians. The desk frame (``Desk.T_cam_desk``: z up along the plane
normal, the plane at z = 0) is the physics world; the Scene records poses in the OpenCV camera
frame (``T_cam_x = desk.T_cam_desk @ T_desk_x``), see ``samert.scene``.

Size. A category's size range (``size_m``, metres) is the diagonal of the model's rest-state
tight axis-aligned box in the model frame (``ArticulatedModel.object_norm.diagonal``, the NAOCS
normaliser, model units), so ``m_per_unit = size / diagonal`` metres per model unit. Models stand upright: the
model frame's +z (PartNet-Mobility's up after its root joint) along the desk normal, any yaw.

One scene (:meth:`ScenePlacer.place`), seeded by ``seed`` only:
1. N ~ U{objects_per_image}; for each slot a model (uniform over those that fit this desk), a
   size, joint states (``joint_sampling``), a yaw, and a spot where the instance's footprint
   (the convex hull of its collision pieces, projected) lies in the desk's free region and
   ``gap_m`` clear of the edges, the obstacles and the instances already there; its lowest point
   ``drop_height_m`` above the desk.
2. All instances fall together and settle (``samert.physics``: static plane and obstacle boxes,
   joints held at their states).
3. An instance is rejected if it did not settle, touches anything deeper than
   ``contact_tolerance_m``, does not touch the desk (it rests on something else), or its settled
   footprint leaves the free region by more than ``edge_tolerance_m`` (fell off the desk, onto
   or over an obstacle). Rejected instances are removed and resampled, and the scene falls again
   (a *try*); after ``max_tries`` tries, rejects are only removed. ``Scene.tries`` counts the
   tries, ``Scene.stats`` the reasons, steps and times.

Collision pieces (``reart_data.collision``): those the model's package ships (FAOM's export
writes them: ``collision/<link>_<k>.obj``), else, for a part without convex pieces of its own
(PartNet-Mobility), a decomposition of its visual meshes (cached on disk);
``PlacementParams.package_collision=False`` decomposes every part.

Bad input never stops a batch: a model that does not load or has no size range is left out of the
placer (``ScenePlacer.excluded``); a model too big for a desk is skipped on that desk
(``stats['skipped_models']``); a desk with no free room raises :class:`PlacementError` naming the
frame (callers skip it and go on).

Distractors (``samert.distractors``; ``ScenePlacer(..., distractors=)``, ``PlacementParams.
distractor_count``): rigid scanned objects prepared like models, drawn after the models' slots
(same sizes-to-spots rule, same drop, same verdicts, resampled the same way), numbered after them
in the scene (``PlacedInstance.kind == "distractor"``). A scene needs one articulated instance.

Why one module of ~520 lines: sampling a candidate, the drop and the verdicts share the candidates,
the free region and the physics world of one scene; split, each part would pass all of them around.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import shapely
from scipy.spatial import ConvexHull, QhullError
from shapely import affinity
from shapely.geometry import MultiPolygon, Polygon
from shapely.ops import polylabel, unary_union

from reart_data.camera import Intrinsics
from reart_data.categories import PLACED_SIZE_M
from reart_data.collision import (
    ConvexPieces,
    DecompositionParams,
    collision_cache_dir,
    convex_pieces,
    merged_mesh,
    package_pieces,
    pieces_of,
)
from reart_data.errors import InputError
from reart_data.model import ArticulatedModel
from reart_data.transforms import apply, axis_angle, make_T

from .config import JOINT_SAMPLING
from .desk import Desk
from .library import ModelEntry
from .physics import Body, PhysicsParams, PhysicsWorld, physics_urdf, piece_inertia
from .regions import sample_in_region
from .scene import DeskPlane, PlacedInstance, Scene

log = logging.getLogger(__name__)

class PlacementError(InputError):
    """A desk that takes no instance (no free room, or nothing fitted); names the frame."""


@dataclass(frozen=True)
class PlacementParams:
    """How scenes are sampled and checked (metres, radians).

    The first six mirror ``samert.config.PlacementConfig`` (see :meth:`from_config`).
    """

    objects_per_image: tuple[int, int] = (3, 6)
    size_m: Mapping[str, tuple[float, float]] = field(default_factory=lambda: dict(PLACED_SIZE_M))
    joint_sampling: str = "uniform"          # uniform within limits | rest | limits (either end)
    drop_height_m: float = 0.02
    max_tries: int = 20                      # physics tries (drop + settle) that may add instances
    gap_m: float = 0.005                     # footprint clearance at the drop
    spot_tries: int = 40                     # spots tried per model for one slot
    model_tries: int = 4                     # models tried for one slot before it is given up
    edge_tolerance_m: float = 0.003          # settled footprint may leave the free region this much
    contact_tolerance_m: float = 0.001       # physics contacts deeper than this: intersecting
    touch_m: float = 0.001                   # a desk contact within this: resting on the desk
    min_visible_px: int = 1                  # a rendered instance with fewer visible pixels is dropped
    package_collision: bool = True           # the package's convex pieces where it ships them
    decomposition: DecompositionParams = field(default_factory=DecompositionParams)
    physics: PhysicsParams = field(default_factory=PhysicsParams)
    distractor_count: tuple[int, int] = (0, 0)      # distractors per scene [min, max] (samert.distractors)
    distractor_size_factor: tuple[float, float] = (1.0, 1.0)  # factor on each distractor's diagonal_m

    def __post_init__(self) -> None:
        lo, hi = self.objects_per_image
        if not 1 <= lo <= hi:
            raise InputError(f"objects_per_image must be [min, max] with 1 <= min <= max, got {[lo, hi]}")
        for cat, rng in self.size_m.items():
            if len(rng) != 2 or not 0 < rng[0] <= rng[1]:
                raise InputError(f"size_m[{cat!r}] must be [min, max] metres, got {list(rng)}")
        if self.joint_sampling not in JOINT_SAMPLING:
            raise InputError(f"joint_sampling must be one of {', '.join(JOINT_SAMPLING)}, "
                             f"got {self.joint_sampling!r}")
        if self.max_tries < 1 or self.spot_tries < 1 or self.model_tries < 1:
            raise InputError("max_tries, spot_tries and model_tries must be at least 1")

    @classmethod
    def from_config(cls, cfg, **overrides) -> PlacementParams:
        """From a job config's ``placement`` section (``samert.config.PlacementConfig``)."""
        return cls(objects_per_image=tuple(cfg.objects_per_image),
                   size_m={k: tuple(v) for k, v in cfg.size_m.items()},
                   joint_sampling=cfg.joint_sampling, drop_height_m=float(cfg.drop_height_m),
                   max_tries=int(cfg.max_tries),
                   min_visible_px=int(getattr(cfg, "min_visible_px", 1)), **overrides)

    def size_range(self, category: str) -> tuple[float, float] | None:
        """The size range of a category (or the ``default`` one; None when neither exists)."""
        rng = self.size_m.get(category, self.size_m.get("default"))
        return None if rng is None else (float(rng[0]), float(rng[1]))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["size_m"] = {k: list(v) for k, v in self.size_m.items()}
        d["objects_per_image"] = list(self.objects_per_image)
        return d


# --------------------------------------------------------------------------------- models

@dataclass(eq=False)
class PreparedModel:
    """A library model ready to place: its kinematics, convex pieces per part, size range."""

    entry: ModelEntry
    model: ArticulatedModel
    pieces: dict[str, ConvexPieces]
    size_range: tuple[float, float]
    decompose_seconds: float = 0.0
    _smallest: tuple[Polygon, float] | None = field(default=None, repr=False)

    @property
    def diagonal(self) -> float:
        """Rest-state box diagonal in model units (size = m_per_unit * diagonal)."""
        return float(self.model.object_norm.diagonal)

    def collision_points(self, q: Mapping[str, float], m_per_unit: float) -> np.ndarray:
        """(N, 3) the pieces' hull vertices in the model frame, metres, at joint states q."""
        poses = self.model.link_poses(q)
        return np.concatenate([apply(poses[n], p.points) for n, p in self.pieces.items()]) * m_per_unit

    def footprint(self, q: Mapping[str, float], m_per_unit: float) -> tuple[Polygon, float]:
        """Model-frame xy footprint (convex hull of the collision points, metres) and lowest z."""
        pts = self.collision_points(q, m_per_unit)
        return _hull2d(pts[:, :2]), float(pts[:, 2].min())

    def smallest_footprint(self) -> tuple[Polygon, float]:
        """The footprint at rest and at the smallest size, and the radius of the largest disc inside
        it (metres): what decides whether the model fits a desk at all. The same for every scene,
        so computed once."""
        if self._smallest is None:
            fp, _ = self.footprint(self.model.rest_state(), self.size_range[0] / self.diagonal)
            self._smallest = (fp, _inradius(fp))
        return self._smallest


def prepare_model(entry: ModelEntry, params: PlacementParams, cache: str | Path | None = None
                  ) -> PreparedModel:
    """Load a library model and its convex pieces (the package's, else decomposed and cached; see
    the module docstring). InputError names the model."""
    rng = params.size_range(entry.category)
    if rng is None:
        raise InputError(f"no size range for category {entry.category!r} (placement size_m has no "
                         "entry for it and no 'default')", entry.id)
    model = ArticulatedModel.from_urdf(entry.urdf)
    if not model.parts:
        raise InputError("model has no visual geometry", entry.id)
    t0 = time.perf_counter()
    shipped = package_pieces(entry.urdf) if params.package_collision else {}
    pieces = {}
    for name in model.parts:
        if name in shipped:
            pieces[name] = pieces_of(shipped[name], cache, name=f"{entry.id}/{name}")
        else:
            pieces[name] = convex_pieces(merged_mesh(model.links[name].meshes), params.decomposition,
                                         cache, name=f"{entry.id}/{name}")
    if not any(piece_inertia(p, 1.0, 1.0) for p in pieces.values()):
        raise InputError("its collision pieces have no volume: cannot simulate", entry.id)
    return PreparedModel(entry, model, pieces, rng, time.perf_counter() - t0)


_PREPARED: dict[tuple, PreparedModel] = {}  # this process's last prepared models (prepared_once)
_PREPARED_KEEP = 32


def prepared_once(entry: ModelEntry, params: PlacementParams, cache: str | Path | None = None) -> PreparedModel:
    """:func:`prepare_model`, kept in this process for the same model files (each file's name, size
    and modification time), entry and preparation parameters: a job prepares its models once to
    check them and again in its worker, which is this process with one worker (the last
    ``_PREPARED_KEEP`` are kept)."""
    folder = Path(entry.urdf).parent
    stamp = tuple((str(f), st.st_size, st.st_mtime_ns) for f in sorted(folder.rglob("*")) if f.is_file()
                  for st in [f.stat()])  # the folder is the model, as for the job's content digest
    key = (entry, stamp, params.size_range(entry.category), params.package_collision, params.decomposition,
           str(cache if cache is not None else collision_cache_dir()))
    kept = _PREPARED.get(key)
    if kept is None or not all(Path(f).is_file() for p in kept.pieces.values() for f in p.obj_paths):
        # (physics loads the pieces from the cache's files: a cleared cache prepares again)
        prep = prepare_model(entry, params, cache)
        while len(_PREPARED) >= _PREPARED_KEEP:
            _PREPARED.pop(next(iter(_PREPARED)))
        _PREPARED[key] = prep
    return _PREPARED[key]


def sample_joint_state(model: ArticulatedModel, mode: str, rng: np.random.Generator) -> dict[str, float]:
    """Actuated joint -> state within its limits: uniform, rest, or one of the limits (either end).
    Continuous joints: uniform in [-pi, pi) (rest for ``rest``)."""
    q = {}
    for name in model.movable_joints:
        j = model.joints[name]
        if mode == "rest":
            q[name] = j.rest
        elif j.type == "continuous":
            q[name] = float(rng.uniform(-np.pi, np.pi))
        elif mode == "limits":
            q[name] = float(j.lower if rng.random() < 0.5 else j.upper)
        else:
            q[name] = float(rng.uniform(j.lower, j.upper))
    return q


def _hull2d(xy: np.ndarray) -> Polygon:
    try:
        h = ConvexHull(xy)
        return Polygon(xy[h.vertices])
    except (QhullError, ValueError):
        return shapely.MultiPoint(xy).convex_hull.buffer(1e-4)


def _Rz(yaw: float) -> np.ndarray:
    return axis_angle([0.0, 0.0, 1.0], yaw)


# --------------------------------------------------------------------------------- placing

@dataclass(eq=False)
class _Candidate:
    prep: PreparedModel
    m_per_unit: float
    q: dict[str, float]
    T_desk_model: np.ndarray
    footprint: Polygon          # desk xy at the drop
    body: Body | None = None
    settled_footprint: Polygon | None = None
    kind: str = "articulated"   # or "distractor"



def _prepare_each(entries: Sequence, done: dict, excluded: dict[str, str], what: str,
                  prepare: Callable) -> list[PreparedModel]:
    """``prepare(entry)`` for each entry not yet in ``done`` (kept there); one that fails is put in
    ``excluded`` with its reason and logged (a bad model or distractor must not stop the batch)."""
    out = []
    for e in entries:
        if e.id in excluded:
            continue
        if e.id not in done:
            try:
                done[e.id] = prepare(e)
            except InputError as err:
                excluded[e.id] = str(err)
                log.warning("%s left out: %s", what, err)
                continue
            except Exception as err:  # noqa: BLE001
                excluded[e.id] = f"{e.id}: cannot prepare ({type(err).__name__}: {err})"
                log.warning("%s left out: %s", what, excluded[e.id], exc_info=True)
                continue
        out.append(done[e.id])
    return out


class ScenePlacer:
    """Places library models on desks with physics. Keep one per process (it owns a pybullet
    client); models and their collision pieces are loaded on first use (decompositions cached on disk)."""

    def __init__(self, models: Sequence[ModelEntry], params: PlacementParams | None = None,
                 cache: str | Path | None = None, distractors: Sequence = ()):
        self.params = params or PlacementParams()
        self.cache = cache
        self.entries = list(models)
        if not self.entries:
            raise InputError("no models to place")
        self.excluded: dict[str, str] = {}       # model id -> why it is left out
        self._prepared: dict[str, PreparedModel] = {}
        # rigid distractors (reart_data.distractors.DistractorEntry), placed after the models
        self.distractor_entries = list(distractors)
        self.excluded_distractors: dict[str, str] = {}
        self._prepared_distractors: dict[str, PreparedModel] = {}
        self.world = PhysicsWorld(self.params.physics)

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> ScenePlacer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def prepared(self) -> list[PreparedModel]:
        """Every usable model, prepared (loads and decomposes what is not yet)."""
        out = _prepare_each(self.entries, self._prepared, self.excluded, "model",
                            lambda e: prepared_once(e, self.params, self.cache))
        if not out:
            raise InputError("no usable model: " + "; ".join(self.excluded.values()))
        return out

    def model(self, model_id: str) -> ArticulatedModel:
        return self._prepared[model_id].model

    def adopt(self, models: Sequence[PreparedModel], distractors: Sequence[PreparedModel] = ()) -> None:
        """Take models and distractors prepared in another process of the job for the same entries
        (``samert.worker.prepared_models``, unpickled); any other is ignored, and prepared here."""
        for done, entries, given in ((self._prepared, self.entries, models),
                                     (self._prepared_distractors, [d.model_entry() for d in self.distractor_entries],
                                      distractors)):
            mine = {e.id: e for e in entries}
            done.update((p.entry.id, p) for p in given if mine.get(p.entry.id) == p.entry)

    def prepared_distractors(self) -> list[PreparedModel]:
        """Every usable distractor, prepared like a model (``samert.distractors``); one that cannot
        be is left out with its reason (``excluded_distractors``), none usable is an InputError."""
        from .distractors import prepare_distractor

        out = _prepare_each(self.distractor_entries, self._prepared_distractors, self.excluded_distractors,
                            "distractor", lambda e: prepare_distractor(e, self.params.distractor_size_factor,
                                                                       self.params, self.cache))
        if self.distractor_entries and not out:
            raise InputError("no usable distractor: " + "; ".join(self.excluded_distractors.values()))
        return out

    # ------------------------------------------------------------------------------ scene
    def place(self, desk: Desk, seed: int, sample_index: int = 0, background_id: str | None = None) -> Scene:
        """One settled scene on ``desk`` from ``seed`` (same inputs -> same scene, bit for bit),
        with the desk's intrinsics and plane."""
        P = self.params
        name = background_id or desk.name
        t_start = time.perf_counter()
        rng = np.random.default_rng(seed)
        models = self.prepared()
        free = desk.free_region(P.gap_m)
        if free.is_empty or free.area <= 1e-6:
            raise PlacementError(f"no free room on the desk (support {desk.support_area_m2:.3f} m^2, "
                                 f"{len(desk.obstacles)} obstacles, free area with a {P.gap_m * 1000:.0f} mm "
                                 f"clearance {free.area:.4f} m^2)", name)
        skipped: dict[str, str] = {}
        fitting = []
        free_r = _inradius(free)
        for m in models:
            fp, fp_r = m.smallest_footprint()
            if fp.area > free.area or fp_r > free_r:
                skipped[m.entry.id] = (
                    f"too big for this desk: at its smallest size ({m.size_range[0]:.2f} m) its footprint "
                    f"is {fp.area:.4f} m^2 holding a {2 * fp_r:.3f} m disc; the free region is "
                    f"{free.area:.4f} m^2 and holds no disc over {2 * free_r:.3f} m")
                log.info("%s: model %s %s", name, m.entry.id, skipped[m.entry.id])
            else:
                fitting.append(m)
        if not fitting:
            raise PlacementError("no model fits the free region of the desk (" +
                                 "; ".join(f"{k}: {v}" for k, v in skipped.items()) + ")", name)

        if desk.intrinsics is None:
            raise PlacementError("the desk has no intrinsics (a scene holds its camera)", name)
        obstacles = [(o.T_desk_box(), o.extents) for o in desk.obstacles]
        self.world.reset(obstacles)
        self._allowed = desk.free_region(0.0).buffer(P.edge_tolerance_m)
        shapely.prepare(self._allowed)
        n_target = int(rng.integers(P.objects_per_image[0], P.objects_per_image[1] + 1))
        distractors = self.prepared_distractors() if P.distractor_count[1] > 0 else []
        d_target = int(rng.integers(P.distractor_count[0], P.distractor_count[1] + 1)) if distractors else 0
        open_d = d_target
        live: list[_Candidate] = []
        rejected: Counter = Counter()
        rejections: list[dict] = []
        unplaced: list[str] = []
        open_slots = n_target
        tries = 0
        settle_stats = []
        while True:
            adding = tries < P.max_tries
            if adding:  # the models' open slots, then the distractors' (none without distractors)
                for pool, slots, kind in ((fitting, open_slots, "articulated"), (distractors, open_d, "distractor")):
                    for _ in range(slots):
                        cand, why = self._sample(pool, desk, live, rng)
                        if cand is None:
                            unplaced.append(why)
                            continue
                        cand.kind = kind
                        urdf = physics_urdf(cand.prep.model, cand.prep.pieces, cand.m_per_unit, cand.q,
                                            P.physics.density)
                        cand.body = self.world.add(urdf, cand.T_desk_model, cand.prep.entry.id)
                        live.append(cand)
                open_slots = open_d = 0
            if not live:
                break
            tries += 1
            res = self.world.settle()
            settle_stats.append({"steps": res.steps, "ms": round(res.seconds * 1000, 2),
                                 "settled": res.settled, "max_linear": res.max_linear,
                                 "max_angular": res.max_angular})
            bad = []
            for cand in live:
                why = self._verdict(cand, desk, res.unsettled)
                if why:
                    bad.append(cand)
                    rejected[why] += 1
                    rejections.append({"try": tries, "model": cand.prep.entry.id, "why": why})
            for cand in bad:
                self.world.remove(cand.body)
                live.remove(cand)
            open_slots = sum(c.kind == "articulated" for c in bad)
            open_d = len(bad) - open_slots
            if not bad:
                break
        if not any(c.kind == "articulated" for c in live):  # distractors alone make no sample
            if not tries:
                raise PlacementError(
                    f"no free spot for any instance (free area {free.area:.4f} m^2, no free disc over "
                    f"{2 * free_r:.3f} m; " + "; ".join(dict.fromkeys(unplaced)) + ")", name)
            raise PlacementError(f"no instance stayed after {tries} tries (rejected: {dict(rejected)}; "
                                 f"unplaced: {'; '.join(dict.fromkeys(unplaced)) or 'none'})", name)

        instances = []
        ordered = [c for c in live if c.kind == "articulated"] + [c for c in live if c.kind == "distractor"]
        for i, cand in enumerate(ordered, start=1):  # distractors numbered after the models
            T_model, T_links = self.world.poses(cand.body)
            e = cand.prep.entry
            instances.append(PlacedInstance(
                instance_id=i, model_id=e.id, urdf_path=str(e.urdf), category=e.category,
                m_per_unit=float(cand.m_per_unit), joint_state=dict(cand.q),
                T_cam_model=desk.T_cam_desk @ T_model,
                T_cam_link={k: desk.T_cam_desk @ v for k, v in T_links.items()}, kind=cand.kind))
        total = time.perf_counter() - t_start
        stats = {
            "requested": n_target, "placed": len(instances), "steps": self.world.steps,
            "physics_ms": round(sum(s["ms"] for s in settle_stats), 2), "total_ms": round(total * 1000, 2),
            "rejected": dict(rejected), "rejections": rejections, "unplaced": unplaced,
            "skipped_models": skipped,
            "settle": settle_stats,
        }
        if distractors:
            stats["distractors"] = {"requested": d_target, "placed": len(ordered) - sum(
                c.kind == "articulated" for c in live)}
        if len(instances) < P.objects_per_image[0]:
            log.info("%s: placed %d of %d instances (min %d)", name, len(instances), n_target,
                     P.objects_per_image[0])
        return Scene(sample_index=sample_index, seed=int(seed), background_id=name,
                     intrinsics=desk.intrinsics, desk_plane=DeskPlane.of(desk), instances=instances,
                     tries=tries, stats=stats)

    def _sample(self, models: list[PreparedModel], desk: Desk, live: list[_Candidate],
                rng: np.random.Generator) -> tuple[_Candidate | None, str]:
        """A new instance at a free spot, or None and why."""
        P = self.params
        region = desk.free_region(P.gap_m)
        if live:
            taken = unary_union([(c.settled_footprint or c.footprint).buffer(P.gap_m) for c in live])
            region = region.difference(taken)
        shapely.prepare(region)
        why = "no free room left"
        for _ in range(P.model_tries):
            if region.is_empty or region.area <= 1e-6:
                return None, why
            prep = models[int(rng.integers(len(models)))]
            lo, hi = prep.size_range
            m_per_unit = float(rng.uniform(lo, hi)) / prep.diagonal
            q = sample_joint_state(prep.model, P.joint_sampling, rng)
            fp_model, zmin = prep.footprint(q, m_per_unit)
            if fp_model.area >= region.area:
                why = (f"{prep.entry.id}: no spot (footprint {fp_model.area:.4f} m^2 > free "
                       f"{region.area:.4f} m^2)")
                continue
            spots = sample_in_region(region, P.spot_tries, rng)
            yaws = rng.uniform(0.0, 2.0 * np.pi, size=len(spots))
            for (x, y), yaw in zip(spots, yaws, strict=True):
                fp = affinity.rotate(fp_model, float(yaw), origin=(0.0, 0.0), use_radians=True)
                c = fp.centroid
                dx, dy = float(x - c.x), float(y - c.y)
                fp = affinity.translate(fp, dx, dy)
                if region.contains(fp):
                    T = make_T(_Rz(float(yaw)), [dx, dy, P.drop_height_m - zmin])
                    return _Candidate(prep, m_per_unit, q, T, fp), ""
            why = f"{prep.entry.id}: no spot found in {len(spots)} tries"
        return None, why

    def _verdict(self, cand: _Candidate, desk: Desk, unsettled: list[int]) -> str:
        """Why a settled candidate is rejected ('' if it is kept); updates its settled footprint."""
        P = self.params
        if cand.body.id in unsettled:
            return "unsettled"
        contacts = self.world.contacts(cand.body)
        if any(d < -P.contact_tolerance_m for _, d in contacts):
            return "intersecting"
        if not any(o == self.world.ground and d <= P.touch_m for o, d in contacts):
            return "not_on_desk"
        _, T_links = self.world.poses(cand.body)
        pts = np.concatenate([apply(T_links[n], p.points * cand.m_per_unit) for n, p in cand.prep.pieces.items()])
        fp = _hull2d(pts[:, :2])
        cand.settled_footprint = fp
        if not self._allowed.contains(fp):
            return "off_desk"
        return ""


def _inradius(region) -> float:
    """Radius of the largest disc inside a polygon (approximate, via the pole of inaccessibility)."""
    polys = list(region.geoms) if isinstance(region, MultiPolygon) else [region]
    best = 0.0
    for poly in polys:
        if poly.is_empty:
            continue
        tol = max(1e-4, 0.002 * np.sqrt(poly.area))
        pt = polylabel(poly, tolerance=tol)
        best = max(best, float(poly.boundary.distance(pt)))
    return best


def unseen_instances(labels: dict, min_visible_px: int = 1) -> dict[int, str]:
    """The instances of a rendered sample's labels (``docs/labels.md``) that must not stay in it:
    fewer visible pixels than ``min_visible_px``, or the centre of their NAOCS box (the object's
    rest-state box) behind the camera or projecting outside the image; distractors with fewer
    visible pixels than ``min_visible_px``. ``{id: reason}``.

    The job drops them: the sample is rendered again without them (every other instance rests on
    the desk: step 3 of the placement rejects one that does not), and ``labels["dropped"]`` says which and why.
    """
    cam = Intrinsics.from_K(labels["K"], labels["image"]["width"], labels["image"]["height"])
    out: dict[int, str] = {}
    for d in labels.get("distractors", ()):  # rigid distractors: the pixel count only
        if int(d["pixels_visible"]) < min_visible_px:
            out[int(d["id"])] = f"fewer than {min_visible_px} visible pixel(s)"
    for inst in labels["instances"]:
        pose = inst["naocs_pose"]
        c = float(pose["s"]) * np.asarray(pose["R"], float) @ np.full(3, 0.5) + np.asarray(pose["t"], float)
        if int(inst["pixels_visible"]) < min_visible_px:
            out[int(inst["id"])] = f"fewer than {min_visible_px} visible pixel(s)"
            continue
        # the image spans [-0.5, W - 0.5) x [-0.5, H - 0.5): pixel centres at integers (OpenCV)
        u, v = cam.project(c) if c[2] > 0 else (np.nan, np.nan)
        if not (-0.5 <= u < cam.width - 0.5 and -0.5 <= v < cam.height - 0.5):
            out[int(inst["id"])] = "centre outside the image"
    return out
