"""A job's plan, from its config alone: which samples each shard holds and every sample's seed.

Shard ``i`` holds samples ``[i * shard_size, (i + 1) * shard_size)`` (the last one fewer);
everything random in sample ``n`` derives from ``SeedSequence([seed, n])``. The job
(:mod:`samert.job`), its workers (:mod:`samert.worker`) and the benchmarks read the plan here, so
a shard's bytes depend on the config, not on which process made it.
"""

from __future__ import annotations

import math

import numpy as np

from .config import JobConfig


def shard_ranges(cfg: JobConfig) -> list[range]:
    """The sample indices of every shard, in shard order."""
    n = math.ceil(cfg.images / cfg.shard_size)
    return [range(i * cfg.shard_size, min((i + 1) * cfg.shard_size, cfg.images)) for i in range(n)]


def sample_seed(cfg: JobConfig, index: int) -> int:
    """The per-sample seed: from the job seed and the sample index only."""
    return int(np.random.SeedSequence([cfg.seed, index]).generate_state(1, np.uint64)[0] >> 1)


__all__ = ["sample_seed", "shard_ranges"]
