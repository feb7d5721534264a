"""What a generation job needs before and inside its workers.

:func:`prepare` runs once in the main process: it loads the model library and its split, opens
or imports the backgrounds and analyses their desks (cached), then prepares the models (which may
decompose them: the slow step last), so that bad input is reported before anything is written.
:class:`JobWorker` runs in each worker process: it keeps one renderer, one physics world and the
caches, and makes whole shards (:class:`ShardResult`; what the shards hold and their seeds:
:mod:`samert.plan`). :class:`WorkerDied` and :class:`WorkerBug`
are how a failed worker is reported.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import pickle
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reart_data.errors import InputError
from reart_data.io import cache_dir
from reart_data.shards import encode_sample, shard_name, write_encoded_shard

from .backgrounds import BackgroundLibrary, analyse_library, import_backgrounds, load_desk
from .config import JobConfig
from .library import ModelEntry, load_library, split_models
from .plan import sample_seed, shard_ranges
from .scene import DeskPlane

log = logging.getLogger(__name__)


@dataclass
class ShardResult:
    """A finished shard: its index, its manifest entry, the seconds per stage, the placement
    rejections of its samples and, on a worker process's first shard, ``startup``: the seconds from
    the start of that process to its first sample (``first_sample_s``), to its worker being ready
    (``ready_s``) and the CPU seconds it spent until then (``cpu_s``)."""

    index: int
    entry: dict
    times: dict[str, float] = field(default_factory=dict)
    rejected: dict[str, int] = field(default_factory=dict)
    startup: dict[str, float] = field(default_factory=dict)


class WorkerDied(RuntimeError):
    """A worker process ended (killed by a signal, e.g. the OOM killer) before finishing its shard.
    Not the user's input at fault: the CLI prints this one line and exits 1."""


class WorkerBug(RuntimeError):
    """An unexpected exception inside a worker (a bug, not bad input); ``traceback`` is the
    worker's formatted traceback. The CLI prints it (and keeps it in a log file) and exits 1."""

    def __init__(self, message: str, traceback: str = ""):
        super().__init__(message)
        self.traceback = traceback


def detect_layout(folder: str | Path) -> str:
    """Guess the layout of a capture folder from its files (for ``samert demo --backgrounds``)."""
    folder = Path(folder)
    if (folder / "library.json").is_file():
        return "library"
    if (folder / "camera_params.json").is_file():
        return "ucn"
    if (folder / "camera_LOV.json").is_file():
        return "ycbv"
    if any(folder.glob("*/frame.json")):
        return "reart"
    for name, pattern in (("tum", "TUM_depth*"), ("nyu", "*.pgm"), ("sun", "SUN_depth*")):
        if any(folder.glob(pattern)):
            return name
    raise InputError("cannot tell the layout of this capture folder; import it with "
                     "`samert backgrounds import SRC --layout L --into LIB` and pass LIB", folder)


def background_library(cfg: JobConfig, progress: bool = True) -> BackgroundLibrary:
    """The job's background library: the folder itself if it is one, else its raw captures
    imported (once, cached by folder, layout and pattern) into a library under the cache."""
    root = Path(cfg.backgrounds.library)
    if (root / "library.json").is_file():
        return BackgroundLibrary.open(root)
    key = hashlib.sha256(f"{root.resolve()}|{cfg.backgrounds.layout}|{cfg.backgrounds.pattern}".encode())
    lib_root = cache_dir() / "backgrounds" / key.hexdigest()[:16]
    lib = BackgroundLibrary.open(lib_root, create=True)
    if not lib.records:
        log.info("importing %s (%s) into %s", root, cfg.backgrounds.layout, lib_root)
        import_backgrounds(root, cfg.backgrounds.layout, lib_root, pattern=cfg.backgrounds.pattern or None,
                           progress=progress)
        lib = BackgroundLibrary.open(lib_root)
    return lib


def folder_digest(folder: Path, extra: dict | None = None) -> str:
    """SHA-256 of the files under ``folder`` (relative names and bytes, sorted), and ``extra``:
    what a job's identity keys on, wherever the folder lies."""
    h = hashlib.sha256(json.dumps(extra or {}, sort_keys=True).encode())
    folder = Path(folder)
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        h.update(str(path.relative_to(folder)).encode() + b"\0")
        with open(path, "rb") as f:
            for block in iter(lambda f=f: f.read(1 << 20), b""):
                h.update(block)
        h.update(b"\0")
    return h.hexdigest()


def unusable_models(cfg: JobConfig, pool: list) -> dict[str, str]:
    """The models of ``pool`` a job cannot place (a broken URDF or mesh, no size range for its
    category...), each with its reason: left out of the job and recorded in the manifest, the same
    way in every worker. None usable is an InputError, before anything is written."""
    from .placement import ScenePlacer

    with ScenePlacer(pool, placement_params(cfg)) as placer:
        try:
            placer.prepared()
        except InputError as e:
            raise InputError(e.what, cfg.models.library) from None
        return dict(sorted(placer.excluded.items()))


def placement_params(cfg: JobConfig):
    """The job's ``samert.placement.PlacementParams``: its ``placement`` section, and its
    ``distractors`` count and scale where it has distractors."""
    from .placement import PlacementParams

    extra = {}
    if cfg.has_distractors:
        extra = {"distractor_count": tuple(cfg.distractors.count),
                 "distractor_size_factor": tuple(cfg.distractors.size_factor)}
    return PlacementParams.from_config(cfg.placement, **extra)


def usable_distractors(cfg: JobConfig) -> list:
    """The job's distractors (``reart_data.distractors.DistractorEntry``), each prepared once here
    so that a broken one is an InputError naming it before anything is written; [] without."""
    if not cfg.has_distractors:
        return []
    from .distractors import load_distractors, prepare_distractor

    entries = load_distractors(cfg.distractors.library)
    params = placement_params(cfg)
    for e in entries:
        try:
            prepare_distractor(e, params.distractor_size_factor, params)
        except InputError as err:
            raise InputError(f"distractor {e.id}: {err.what}", cfg.distractors.library) from None
    return entries


def prepare(cfg: JobConfig, progress: bool = True) -> dict:
    """Models, split and usable backgrounds of a job, as plain data for the workers."""
    entries = load_library(cfg.models.library)
    if cfg.models.categories:
        wanted = {c.lower() for c in cfg.models.categories}
        unknown = wanted - {e.category for e in entries}
        if unknown:
            raise InputError(f"no models of categories {sorted(unknown)} in the library", cfg.models.library)
        entries = [e for e in entries if e.category in wanted]
    seen, unseen = split_models(entries, cfg.models.unseen, cfg.models.unseen_per_category)
    pool = {"seen": seen, "unseen": unseen, "all": seen + unseen}[cfg.models.split]
    if not pool:
        raise InputError(f"no {cfg.models.split} models to draw from", cfg.models.library)
    # The backgrounds before the models: preparing a model may decompose it (minutes, the first
    # time), so a job refused for its backgrounds must be refused before that.
    lib = background_library(cfg, progress)
    results = analyse_library(lib, cfg.desk_params(), ids=cfg.backgrounds.ids or None, progress=progress)
    usable = [r.id for r in results if r.ok]
    skipped = [(r.id, (str(r.reason or "").strip().splitlines() or ["the desk analysis gave no reason"])[0])
               for r in results if not r.ok]
    if not usable:  # one line: how many, and the first reason
        why = skipped[0][1] if skipped else ""
        if len(why) > 160:  # the desk analysis details every plane: `samert backgrounds analyse` shows them
            why = why.split(" (", 1)[0][:160] + " (details: samert backgrounds analyse LIB)"
        first = f"{skipped[0][0]}: {why}" if skipped else "none selected"
        more = f" (and {len(skipped) - 1} more skipped)" if len(skipped) > 1 else ""
        raise InputError(f"no usable backgrounds: {first}{more}", cfg.backgrounds.library)
    for id_, why in skipped:
        log.warning("background %s skipped: %s", id_, why)
    left_out = unusable_models(cfg, pool)
    pool = [e for e in pool if e.id not in left_out]
    seen, unseen = ([e for e in group if e.id not in left_out] for group in (seen, unseen))
    content = {"models": {e.id: folder_digest(Path(e.urdf).parent) for e in pool},
               "backgrounds": {r.id: folder_digest(lib.root / r.path, r.to_dict())
                               for r in lib.records if r.id in set(usable)}}
    distractors = usable_distractors(cfg)
    if distractors:  # only then: a job without keeps its digest
        content["distractors"] = {e.id: folder_digest(e.urdf.parent, {"diagonal_m": e.diagonal_m})
                                  for e in distractors}
    return {
        "content": content,
        "content_digest": hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest(),
        "models": [(e.id, e.category, str(e.urdf)) for e in pool],
        "distractors": [(e.id, str(e.urdf), e.diagonal_m) for e in distractors],
        "background_root": str(lib.root),
        "background_ids": usable,
        "skipped": skipped,
        "manifest_models": {
            "library": cfg.models.library, "used": [e.id for e in pool], "left_out": left_out,
            "split": {"seen": [e.id for e in seen], "unseen": [e.id for e in unseen]},
            "categories": {e.id: e.category for e in seen + unseen},
        },
    }


def _encode_timed(sample) -> tuple[str, dict[str, bytes], float]:
    """The sample's key, members and encoding time: the writer thread's CPU seconds, as its wall
    time overlaps the other stages (summing that would count the overlap twice)."""
    t0 = time.thread_time()
    members = encode_sample(sample)
    return sample.key, members, time.thread_time() - t0


def _placer(cfg: JobConfig, context: dict):
    """The job's ``samert.placement.ScenePlacer`` (its models and distractors not yet prepared)."""
    from reart_data.distractors import DistractorEntry

    from .placement import ScenePlacer

    entries = [ModelEntry(id_, cat, Path(urdf)) for id_, cat, urdf in context["models"]]
    distractors = [DistractorEntry(id_, Path(urdf), float(diag)) for id_, urdf, diag in context.get("distractors", ())]
    return ScenePlacer(entries, placement_params(cfg), distractors=distractors)


def prepared_models(cfg: JobConfig, context: dict) -> bytes:
    """The job's models and distractors prepared (``ScenePlacer.prepared``; in the process that ran
    :func:`prepare` the models are its own, kept by ``placement.prepared_once``), pickled: what the
    parent hands each worker process (:class:`JobWorker` ``prepared``)."""
    with _placer(cfg, context) as placer:
        return pickle.dumps((placer.prepared(), placer.prepared_distractors()), protocol=pickle.HIGHEST_PROTOCOL)


def prepared_or_none(cfg: JobConfig, context: dict) -> bytes | None:
    """:func:`prepared_models`, or None where preparing them fails: the workers then prepare their
    own and report the failure as usual (a WorkerBug, an InputError)."""
    try:
        return prepared_models(cfg, context)
    except Exception:  # noqa: BLE001 - reported by the workers, which meet it again
        log.debug("the workers prepare their own models", exc_info=True)
        return None


class JobWorker:
    """Makes shards of one job in one process (renderer, physics world and caches kept)."""

    def __init__(self, cfg: JobConfig, context: dict, prepared: bytes | None = None):
        """``prepared``: :func:`prepared_models` of this job, made by the parent process (a worker
        process then unpickles its models instead of loading them: ~10 ms instead of ~0.6 s)."""
        from .sample import SampleMaker

        self.cfg = cfg
        self.context = context
        self.out = Path(context["out"])
        self.library = BackgroundLibrary.open(context["background_root"])
        self.maker = SampleMaker(sample_params(cfg))
        self.placer = _placer(cfg, context)
        if prepared is not None:
            self.placer.adopt(*pickle.loads(prepared))
        self.maker._models = {str(p.entry.urdf): p.model  # share loads
                              for p in self.placer.prepared() + self.placer.prepared_distractors()}
        self._frames: dict[str, object] = {}
        self._desks: dict[str, object] = {}
        self._arrangement: tuple[int, object, str] | None = None  # (group start, scene, background id)
        self._feet: tuple[object, str, tuple] | None = None  # (settled scene, its desk, _footprints of it)
        self.first_sample_at: float | None = None  # time.time() when its first sample was made

    def frame_and_desk(self, id_: str):
        if id_ not in self._frames:
            if len(self._frames) > 16:
                self._frames.pop(next(iter(self._frames)))
            self._frames[id_] = self.library.load(id_)
            self._desks[id_] = load_desk(self.library, id_, self.cfg.desk_params(), frame=self._frames[id_])
        return self._frames[id_], self._desks[id_]

    def make_shard(self, index: int) -> ShardResult:
        rng_range = shard_ranges(self.cfg)[index]
        times: Counter = Counter()
        rejected: Counter = Counter()
        # A writer thread encodes each sample while the next one is made (the codecs release the
        # GIL); the shard is written from the results in sample order, so the bytes are unchanged.
        writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="encode")
        try:
            encoding = [writer.submit(_encode_timed, sample) for sample in self._samples(rng_range, times, rejected)]
            encoded = [f.result() for f in encoding]
        finally:
            writer.shutdown(cancel_futures=True)
        t0 = time.perf_counter()
        entry = write_encoded_shard(self.out / shard_name(index), [(key, members) for key, members, _ in encoded])
        times["encode"] += time.perf_counter() - t0 + sum(dt for _, _, dt in encoded)
        return ShardResult(index, entry, dict(times), dict(rejected))

    def _samples(self, rng_range: range, times: Counter, rejected: Counter):
        """The samples of one shard, one at a time (stage times and rejections added up)."""
        for n in rng_range:
            t0 = time.perf_counter()
            scene, bg_id, why = self.scene(n, sample_seed(self.cfg, n), rng_range.start)
            times["physics"] += time.perf_counter() - t0
            rejected.update(why)
            frame, _ = self.frame_and_desk(bg_id)
            sample, t = self.maker.make(scene, frame)
            from .placement import unseen_instances

            drop = unseen_instances(sample.labels, self.placer.params.min_visible_px)
            if drop:  # rendered again without them (docs/labels.md: "dropped")
                kept = dataclasses.replace(scene, instances=[i for i in scene.instances if i.instance_id not in drop])
                sample, t = self.maker.make(kept, frame)
                sample.labels["dropped"] = [{"id": k, "reason": v} for k, v in sorted(drop.items())]
            sample.labels["rejected"] = dict(sorted(why.items()))
            times.update(t)
            if self.first_sample_at is None:
                self.first_sample_at = time.time()
            yield sample

    def scene(self, index: int, seed: int, shard_start: int):
        """The scene of sample ``index``: a settled arrangement (new for the first sample of its
        group, else the group's re-placed on this sample's desk when it fits), then, made with
        ``dataclasses.replace``, the sample's index, seed, background (its camera, desk plane and
        name), lights and textures. Returns the scene, its background id and the rejection counts
        of its placement."""
        from .look import LightParams, sample_lights, sample_texture
        from .placement import PlacementError

        cfg = self.cfg
        k = cfg.placement.images_per_arrangement
        group = shard_start + (index - shard_start) // k * k
        rng = np.random.default_rng(seed)
        ids = self.context["background_ids"]
        rejected: Counter = Counter()
        scene = None
        if group != index and self._arrangement is not None and self._arrangement[0] == group:
            # The settled instances re-placed on one of a few desks tried (their own desk last).
            _, settled, home = self._arrangement
            for bg_id in [ids[int(i)] for i in rng.integers(len(ids), size=3)] + [home]:
                scene = self.replace(settled, home, bg_id, rng)
                if scene is not None:
                    break
            if scene is None:
                rejected["settled instances fit no desk tried: settled anew"] += 1
        if scene is None:
            bg_seed = seed  # the sample's own: settling anew must give a new arrangement, not the group's
            for attempt in range(len(ids)):
                g = np.random.default_rng([bg_seed, attempt])
                bg_id = ids[int(g.integers(len(ids)))]
                _, desk = self.frame_and_desk(bg_id)
                try:
                    scene = self.placer.place(desk, int(g.integers(2**63 - 1)), index, bg_id)
                    break
                except PlacementError as e:
                    rejected[f"no room on {bg_id}"] += 1
                    log.warning("%s", e)
            if scene is None:
                raise InputError(f"sample {index}: no background took a scene")
            for reason, n in scene.stats.get("rejected", {}).items():
                rejected[reason] += int(n)
            self._arrangement = (group, scene, bg_id)
        lc = cfg.lights
        lights, ambient = sample_lights(rng, LightParams(
            count=tuple(lc.count), intensity=tuple(lc.intensity), ambient=tuple(lc.ambient),
            color_jitter=lc.color_jitter))
        kinds = tuple(cfg.textures.kinds)
        textures = {inst.instance_id: sample_texture(rng, kinds) for inst in scene.instances  # not distractors
                    if inst.kind == "articulated" and kinds and rng.random() < cfg.textures.probability}
        frame, desk = self.frame_and_desk(bg_id)
        scene = dataclasses.replace(
            scene, sample_index=index, seed=seed, background_id=bg_id, intrinsics=frame.intrinsics,
            desk_plane=DeskPlane.of(desk), background_info={"name": frame.name},
            lights=lights, ambient=ambient, textures=textures)
        return scene, bg_id, rejected

    def replace(self, scene, from_id: str, to_id: str, rng: np.random.Generator):
        """The settled instances moved onto another desk, each rigidly in the plane (its own yaw
        and spot), or None if some instance finds no spot inside that desk's free region clear of
        the others. Every instance rests on the desk alone (placement rejects any that rests on
        another), so a settled pose turned about the plane normal and shifted stays at rest."""
        from shapely import affinity

        from reart_data.transforms import axis_angle, make_T

        _, desk_b = self.frame_and_desk(to_id)
        T_a_cam, feet = self._footprints(scene, from_id)
        gap = self.placer.params.gap_m
        free = desk_b.free_region(gap)
        if free.is_empty:
            return None
        placed, moved_instances = [], []
        for inst, (foot, center) in zip(scene.instances, feet, strict=True):
            for spot in desk_b.sample_free(20, gap, rng):
                yaw = float(rng.uniform(-np.pi, np.pi))
                moved = affinity.translate(affinity.rotate(foot, yaw, origin=tuple(center), use_radians=True),
                                           *(spot - center))
                if free.contains(moved) and not any(moved.distance(o) < gap for o in placed):
                    break
            else:
                return None
            placed.append(moved)
            G = make_T(axis_angle([0, 0, 1], yaw))
            G[:2, 3] = spot - G[:2, :2] @ center
            moved_instances.append(inst.moved(desk_b.T_cam_desk @ G @ T_a_cam))
        return dataclasses.replace(scene, instances=moved_instances, intrinsics=desk_b.intrinsics,
                                   desk_plane=DeskPlane.of(desk_b), stats=dict(scene.stats, replaced_from=from_id))

    def _footprints(self, scene, home: str):
        """``(T_home_cam, [(footprint, centroid), ...])``: each settled instance's footprint on its
        home desk (the convex hull of its collision points in that desk's frame, xy, metres) and
        the footprint's centroid. The same for every re-placement of an arrangement: kept for the
        current one."""
        import shapely

        from reart_data.transforms import apply, invert

        if self._feet is not None and self._feet[0] is scene and self._feet[1] == home:
            return self._feet[2]
        _, desk_a = self.frame_and_desk(home)
        T_a_cam = invert(desk_a.T_cam_desk)
        prepared = {("articulated", p.entry.id): p for p in self.placer.prepared()}
        prepared |= {("distractor", p.entry.id): p for p in self.placer.prepared_distractors()}
        feet = []
        for inst in scene.instances:
            prep = prepared[inst.kind, inst.model_id]
            pts = apply(T_a_cam @ inst.T_cam_model, prep.collision_points(inst.joint_state, inst.m_per_unit))
            foot = shapely.multipoints(pts[:, :2]).convex_hull  # from the coordinates: no Point per row
            feet.append((foot, np.asarray(foot.centroid.coords[0])))
        self._feet = (scene, home, (T_a_cam, feet))
        return self._feet[2]


def sample_params(cfg: JobConfig):
    from .composite import CompositeParams, SensorParams
    from .sample import SampleParams

    n = cfg.noise
    return SampleParams(
        composite=CompositeParams(shadows=cfg.composite.shadows, margin_m=cfg.composite.margin_m),
        sensor=SensorParams(enabled=n.enabled, sigma_m=n.sigma_m, sigma_per_m2=n.sigma_per_m2,
                            edge_drop=n.edge_drop, dropout=n.dropout),
        brightness_match=cfg.composite.brightness_match,
        distractors=cfg.has_distractors,
    )

