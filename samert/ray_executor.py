"""Run a generation job's shards on a Ray cluster (``pip install 'reart-data[ray]'``).

Each Ray actor is one worker (its own GL context, physics world and caches) and writes its
shards straight into the output folder, which must be storage every node sees (a shared file
system). Determinism and resume are the job's: shard ``i`` depends only on the config, and a
shard appears whole (temp name + rename) or not at all. ``RAY_ADDRESS`` selects a running
cluster; without it a local one is started.
"""

from __future__ import annotations

import os

from reart_data.errors import InputError

from .config import JobConfig


def run_ray(cfg: JobConfig, context: dict, pending: list[int], workers: int):
    """Yield :class:`~samert.job.ShardResult` objects as the actors finish shards."""
    try:
        import ray
        from ray.util import ActorPool
    except ImportError:
        raise InputError("the ray executor needs Ray: pip install 'reart-data[ray]'") from None
    started = not ray.is_initialized()
    if started:
        address = os.environ.get("RAY_ADDRESS") or None
        kwargs = {} if address else {"num_cpus": max(workers, 1)}
        ray.init(address=address, include_dashboard=False, log_to_driver=False, **kwargs)

    @ray.remote(num_cpus=1)
    class ShardActor:
        def __init__(self, cfg_dict: dict, ctx: dict):
            from samert import job

            job._init_worker(cfg_dict, ctx)

        def make(self, index: int):
            from samert import job

            return job._make_shard(index)

    try:
        actors = [ShardActor.remote(cfg.to_dict(), context) for _ in range(max(1, workers))]
        pool = ActorPool(actors)
        try:
            yield from pool.map_unordered(lambda actor, i: actor.make.remote(i), pending)
        except ray.exceptions.RayError as e:
            raise InputError(f"a Ray worker failed ({type(e).__name__}: {str(e).splitlines()[0]}); finished "
                             "shards are kept, rerun the same command to finish the job") from None
    finally:
        if started:
            ray.shutdown()
