"""What a generation job needs before and inside its workers.

:func:`prepare` runs once in the main process: it loads the model library and its split, opens
or imports the backgrounds and analyses their desks (cached), so that bad input is reported
before anything is written. :class:`JobWorker` runs in each worker process: it keeps one
renderer, one physics world and the caches, and makes whole shards.
"""

from __future__ import annotations

import hashlib
import logging
import time
from collections import Counter
from pathlib import Path

import numpy as np

from reart_data.errors import InputError
from reart_data.shards import shard_name, write_shard
from reart_data.urdf import cache_dir

from .backgrounds import BackgroundLibrary, analyse_library, import_backgrounds
from .config import JobConfig
from .library import load_library, split_models

log = logging.getLogger(__name__)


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
    lib = background_library(cfg, progress)
    results = analyse_library(lib, ids=cfg.backgrounds.ids or None, progress=progress)
    usable = [r.id for r in results if r.ok]
    skipped = [(r.id, r.reason or "?") for r in results if not r.ok]
    for id_, why in skipped:
        log.warning("background %s skipped: %s", id_, why)
    if not usable:
        raise InputError("no usable backgrounds: " + "; ".join(f"{i}: {w}" for i, w in skipped[:5]),
                         cfg.backgrounds.library)
    return {
        "models": [(e.id, e.category, str(e.urdf)) for e in pool],
        "background_root": str(lib.root),
        "background_ids": usable,
        "skipped": skipped,
        "manifest_models": {
            "library": cfg.models.library, "used": [e.id for e in pool],
            "split": {"seen": [e.id for e in seen], "unseen": [e.id for e in unseen]},
            "categories": {e.id: e.category for e in seen + unseen},
        },
    }


class JobWorker:
    """Makes shards of one job in one process (renderer, physics world and caches kept)."""

    def __init__(self, cfg: JobConfig, context: dict):
        from .sample import SampleMaker

        self.cfg = cfg
        self.context = context
        self.out = Path(context["out"])
        self.library = BackgroundLibrary.open(context["background_root"])
        self.maker = SampleMaker(sample_params(cfg))
        self._frames: dict[str, object] = {}
        self._desks: dict[str, object] = {}

    def frame_and_desk(self, id_: str):
        from .backgrounds import load_desk

        if id_ not in self._frames:
            if len(self._frames) > 16:
                self._frames.pop(next(iter(self._frames)))
            self._frames[id_] = self.library.load(id_)
            self._desks[id_] = load_desk(self.library, id_)
        return self._frames[id_], self._desks[id_]

    def make_shard(self, index: int):
        from .job import ShardResult, sample_seed, shard_ranges

        rng_range = shard_ranges(self.cfg)[index]
        times: Counter = Counter()
        rejected: Counter = Counter()
        samples = []
        for n in rng_range:
            t0 = time.perf_counter()
            scene, bg_id, why = self.scene(n, sample_seed(self.cfg, n), rng_range.start)
            times["physics"] += time.perf_counter() - t0
            rejected.update(why)
            frame, desk = self.frame_and_desk(bg_id)
            sample, t = self.maker.make(scene, frame, (desk.normal, desk.offset), {"name": frame.name})
            sample.labels["rejected"] = dict(sorted(why.items()))
            times.update(t)
            samples.append(sample)
        t0 = time.perf_counter()
        entry = write_shard(self.out / shard_name(index), samples)
        times["encode"] += time.perf_counter() - t0
        return ShardResult(index, entry, dict(times), dict(rejected))

    def scene(self, index: int, seed: int, shard_start: int):
        raise NotImplementedError  # wired to samert.placement below


def sample_params(cfg: JobConfig):
    from .composite import CompositeParams, SensorParams
    from .sample import SampleParams

    n = cfg.noise
    return SampleParams(
        composite=CompositeParams(shadows=cfg.composite.shadows, margin_m=cfg.composite.margin_m),
        sensor=SensorParams(enabled=n.enabled, sigma_m=n.sigma_m, sigma_per_m2=n.sigma_per_m2,
                            edge_drop=n.edge_drop, dropout=n.dropout),
        brightness_match=cfg.composite.brightness_match,
    )


_ = np  # numpy is used by the placement wiring
