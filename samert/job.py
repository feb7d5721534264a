"""Generation jobs: a config -> a dataset folder of shards, resumable and deterministic.

The unit of work is a shard: shard ``i`` holds samples ``[i * shard_size, (i + 1) * shard_size)``.
Everything random in sample ``n`` derives from ``SeedSequence([seed, n])`` (its arrangement from
the first sample of its group of ``images_per_arrangement`` inside the shard), so the bytes of a
shard depend on the config alone, not on which worker made it or when. A shard is written to a
temporary name and renamed; a rerun skips shards that exist, removes stale temporary files and
finishes the rest. ``manifest.json`` is written last, from the shards themselves.
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reart_data.errors import InputError
from reart_data.io import atomic_write_text
from reart_data.shards import iter_labels, save_manifest, sha256_file, shard_name, write_shard

from .config import JobConfig

log = logging.getLogger(__name__)

JOB_FILE = "job.json"
STAGES = ("physics", "render", "shadows", "composite", "labels", "encode")


@dataclass
class ShardResult:
    index: int
    entry: dict
    times: dict[str, float] = field(default_factory=dict)
    rejected: dict[str, int] = field(default_factory=dict)


@dataclass
class Summary:
    images: int = 0
    shards_made: int = 0
    shards_reused: int = 0
    seconds: float = 0.0
    times: dict[str, float] = field(default_factory=dict)
    rejected: Counter = field(default_factory=Counter)
    skipped_backgrounds: list[tuple[str, str]] = field(default_factory=list)

    def text(self) -> str:
        lines = [f"images: {self.images} ({self.shards_made} shards made, "
                 f"{self.shards_reused} already there)"]
        if self.seconds > 0 and self.shards_made:
            made = self.images if not self.shards_reused else None
            rate = f", {made / self.seconds:.2f} images/s" if made else ""
            lines.append(f"time: {self.seconds:.1f} s{rate}")
        total = sum(self.times.values())
        if total > 0:
            lines.append("time per stage (all workers): " + ", ".join(
                f"{k} {v:.1f} s ({100 * v / total:.0f}%)" for k, v in self.times.items() if v > 0))
        if self.rejected:
            lines.append("placement: "
                         + ", ".join(f"{k} {v}" for k, v in sorted(self.rejected.items())))
        for id_, why in self.skipped_backgrounds:
            lines.append(f"skipped background {id_}: {why}")
        return "\n".join(lines)


def shard_ranges(cfg: JobConfig) -> list[range]:
    n = math.ceil(cfg.images / cfg.shard_size)
    return [range(i * cfg.shard_size, min((i + 1) * cfg.shard_size, cfg.images)) for i in range(n)]


def sample_seed(cfg: JobConfig, index: int) -> int:
    """The per-sample seed: from the job seed and the sample index only."""
    return int(np.random.SeedSequence([cfg.seed, index]).generate_state(1, np.uint64)[0] >> 1)


def _check_out(cfg: JobConfig, out: Path) -> None:
    """Refuse an output folder that holds something else; record this job in it."""
    import json

    job = out / JOB_FILE
    if job.is_file():
        try:
            digest = json.loads(job.read_text()).get("digest")
        except (json.JSONDecodeError, UnicodeDecodeError):
            digest = None
        if digest != cfg.digest():
            raise InputError(f"holds a different job (config digest {str(digest)[:12]}, this one "
                             f"{cfg.digest()[:12]}): choose another --out or remove it", out)
        return
    if out.exists() and any(out.iterdir()):
        raise InputError("is not empty and holds no samert job: choose another --out", out)
    out.mkdir(parents=True, exist_ok=True)
    record = {"digest": cfg.digest(), "config": cfg.to_dict()}
    atomic_write_text(job, json.dumps(record, indent=1, sort_keys=True))


def _clean_partial(out: Path) -> int:
    n = 0
    for tmp in out.glob(".*.part*"):
        tmp.unlink(missing_ok=True)
        n += 1
    return n


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for pkg in ("reart-data", "numpy", "trimesh", "pybullet", "open3d", "opencv-python-headless", "PyOpenGL",
                "pyrender2", "OpenEXR"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            pass
    return out


def write_manifest(cfg: JobConfig, out: Path, models: dict, backgrounds: list[str]) -> dict:
    """The manifest, computed from the finished shards (so a resumed job writes the same bytes)."""
    entries, instances, per_cat = [], 0, Counter()
    rejected: Counter = Counter()
    for i, rng in enumerate(shard_ranges(cfg)):
        path = out / shard_name(i)
        keys = []
        for key, labels in iter_labels(path):
            keys.append(key)
            instances += len(labels["instances"])
            per_cat.update(inst["category"] for inst in labels["instances"])
            rejected.update(labels.get("rejected", {}))
        if len(keys) != len(rng):
            raise InputError(f"shard holds {len(keys)} samples, expected {len(rng)}", path)
        entries.append({"name": path.name, "samples": len(keys), "first_key": keys[0], "last_key": keys[-1],
                        "bytes": path.stat().st_size, "sha256": sha256_file(path)})
    manifest = {
        "config": cfg.to_dict() | {"workers": None}, "seed": cfg.seed, "versions": _versions(),
        "models": models, "backgrounds": backgrounds, "split": models.get("split", {}),
        "counts": {"samples": cfg.images, "shards": len(entries), "instances": instances,
                   "instances_per_category": dict(sorted(per_cat.items())),
                   "rejected": dict(sorted(rejected.items()))},
        "shards": entries,
    }
    save_manifest(out, manifest)
    return manifest


# ----------------------------------------------------------------------------------- workers
_WORKER = None


def _init_worker(cfg_dict: dict, context: dict) -> None:
    global _WORKER
    from .worker import JobWorker

    _WORKER = JobWorker(JobConfig.from_dict(cfg_dict), context)


def _make_shard(index: int) -> ShardResult:
    return _WORKER.make_shard(index)


def generate(cfg: JobConfig, out: str | Path, workers: int | None = None, progress: bool = True,
             executor: str = "local") -> Summary:
    """Run (or finish) the job ``cfg`` into ``out``; see the module docstring."""
    from .worker import prepare

    out = Path(out)
    t_start = time.perf_counter()
    context = prepare(cfg)          # models, split, backgrounds analysed (cached); errors before writing
    _check_out(cfg, out)
    removed = _clean_partial(out)
    if removed:
        log.info("removed %d partial shard file(s) left by an interrupted run", removed)
    ranges = shard_ranges(cfg)
    pending = [i for i in range(len(ranges)) if not (out / shard_name(i)).is_file()]
    summary = Summary(shards_reused=len(ranges) - len(pending), skipped_backgrounds=context["skipped"])
    workers = max(1, int(workers or cfg.workers or 1))
    context["out"] = str(out)
    from tqdm import tqdm

    bar = tqdm(total=cfg.images, initial=sum(len(ranges[i]) for i in range(len(ranges)) if i not in pending),
               unit="img", desc="generate", disable=not progress, dynamic_ncols=True)
    times: Counter = Counter()
    try:
        for res in _run(executor, cfg, context, pending, workers):
            summary.shards_made += 1
            times.update(res.times)
            summary.rejected.update(res.rejected)
            bar.update(res.entry["samples"])
    finally:
        bar.close()
    summary.times = {k: times.get(k, 0.0) for k in STAGES}
    write_manifest(cfg, out, context["manifest_models"], context["background_ids"])
    summary.images = cfg.images
    summary.seconds = time.perf_counter() - t_start
    return summary


def _run(executor: str, cfg: JobConfig, context: dict, pending: list[int], workers: int):
    if not pending:
        return
    if executor == "ray":
        from .ray_executor import run_ray

        yield from run_ray(cfg, context, pending, workers)
        return
    if executor != "local":
        raise InputError(f"unknown executor {executor!r} (local or ray)")
    if workers == 1:
        _init_worker(cfg.to_dict(), context)
        for i in pending:
            yield _make_shard(i)
        return
    import multiprocessing as mp

    ctx = mp.get_context("spawn")  # a fresh process per worker: its own GL context and caches
    with ctx.Pool(workers, initializer=_init_worker, initargs=(cfg.to_dict(), context)) as pool:
        try:
            yield from pool.imap_unordered(_make_shard, pending)
        except Exception as e:
            raise InputError(f"a worker failed ({type(e).__name__}: {e}); finished shards are kept, "
                             "rerun the same command to finish the job") from None


def cpu_count() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


__all__ = ["Summary", "generate", "sample_seed", "shard_ranges", "write_manifest", "write_shard"]
