"""Run a generation job's shards on a Ray cluster (``pip install 'reart-data[ray]'``).

Each Ray actor is one worker (its own GL context, physics world and caches) and writes its
shards straight into the output folder, which must be storage every node sees (a shared file
system). Like local workers, the actors adopt the models the driver prepared
(``samert.worker.prepared_models``, put once in the object store) instead of loading them again.
Determinism and resume are the job's: shard ``i`` depends only on the config, and a shard appears
whole (temp name + rename) or not at all. ``RAY_ADDRESS`` selects a running cluster; without it a
local one is started.
"""

from __future__ import annotations

import os
from pathlib import Path

from reart_data.errors import InputError

from .config import JobConfig
from .worker import JobWorker, WorkerBug, WorkerDied, prepared_or_none


def run_ray(cfg: JobConfig, context: dict, pending: list[int], workers: int):
    """Yield :class:`~samert.worker.ShardResult` objects as the actors finish shards."""
    try:
        import ray
        from ray.util import ActorPool
    except ImportError:
        raise InputError("the ray executor needs Ray: pip install 'reart-data[ray]'") from None
    started = not ray.is_initialized()
    reaper = None
    if started:
        address = os.environ.get("RAY_ADDRESS") or None
        kwargs = {} if address else {"num_cpus": max(workers, 1)}
        ray.init(address=address, include_dashboard=False, log_to_driver=False, **kwargs)
        if not address:
            reaper = _start_reaper(_local_ray_pids(), ray.get_runtime_context().get_node_id(), _session_dir())

    @ray.remote(num_cpus=1)
    class ShardActor:
        def __init__(self, cfg_dict: dict, ctx: dict, prepared: bytes | None):
            self.worker = JobWorker(JobConfig.from_dict(cfg_dict), ctx, prepared)

        def make(self, index: int):
            return self.worker.make_shard(index)

    try:
        prepared = ray.put(prepared_or_none(cfg, context))  # in the object store once, for every actor
        actors = [ShardActor.remote(cfg.to_dict(), context, prepared) for _ in range(max(1, workers))]
        pool = ActorPool(actors)
        try:
            yield from pool.map_unordered(lambda actor, i: actor.make.remote(i), pending)
        except ray.exceptions.RayTaskError as e:
            cause = getattr(e, "cause", None)
            if isinstance(cause, InputError):
                raise InputError(str(cause)) from None
            raise WorkerBug(f"internal error in a Ray worker: {type(cause or e).__name__}: "
                            f"{str(cause or e).splitlines()[0] if str(cause or e) else '?'}", str(e)) from None
        except ray.exceptions.RayError as e:
            raise WorkerDied(f"a Ray worker died ({type(e).__name__}: {str(e).splitlines()[0]}); finished "
                             "shards are kept: rerun the same command to finish the job") from None
    finally:
        if started:
            ray.shutdown()
        if reaper is not None:
            reaper.kill()
            reaper.wait()


# ------------------------------------------------------------------- the local cluster's fate
def _local_ray_pids() -> list[int]:
    """The processes of the local Ray node this driver started (GCS, raylet, ...)."""
    try:
        from ray._private import worker

        node = worker._global_node
        return [info.process.pid for infos in node.all_processes.values() for info in infos
                if info.process is not None]
    except (ImportError, AttributeError):
        return []


def _session_dir() -> str:
    try:
        from ray._private import worker

        return str(worker._global_node.get_session_dir_path())
    except (ImportError, AttributeError):
        return ""


def _start_reaper(pids: list[int], node_id: str, session_dir: str):
    """A small process that kills the local Ray node (and what it started) when this driver
    dies without shutting it down (kill -9): Ray's own processes outlive their driver otherwise
    (its agents detach: they are found by the node id in their environment or by the files they
    hold open in the node's session folder)."""
    import subprocess
    import sys

    if not pids:
        return None
    stamps = [f"{pid}:{_start_time(pid)}" for pid in pids]
    return subprocess.Popen([sys.executable, "-m", "samert.ray_executor", str(os.getpid()), node_id, session_dir,
                             *stamps],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


def _start_time(pid: int) -> str:
    """The start time of a process (field 22 of /proc/PID/stat): tells a reused pid apart."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return "?"


def _tree(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                todo += [int(c) for c in (task / "children").read_text().split()]
            except OSError:
                pass
    return out


def _of_node(node_id: str, session_dir: str) -> list[int]:
    """Processes whose environment names the Ray node ``node_id`` or that hold a file open in
    its session folder."""
    needle = f"RAY_NODE_ID={node_id}".encode() + b"\0" if node_id else None
    inside = session_dir.rstrip("/") + "/" if session_dir else None
    out = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            if needle and needle in (proc / "environ").read_bytes() + b"\0":
                out.append(int(proc.name))
                continue
            if inside and any(os.readlink(fd).startswith(inside) for fd in (proc / "fd").iterdir()):
                out.append(int(proc.name))
        except OSError:
            pass
    return out


def _reap(parent: int, node_id: str, session_dir: str, stamps: list[str]) -> None:
    import signal
    import time

    while Path(f"/proc/{parent}").exists() and os.getppid() == parent:
        time.sleep(0.5)
    roots = []
    for stamp in stamps:
        pid, _, started = stamp.partition(":")
        if _start_time(int(pid)) == started:
            roots.append(int(pid))
    for _ in range(20):  # again until none is left: a dying raylet may still be starting one
        victims = [p for r in roots for p in _tree(r)] + _of_node(node_id, session_dir)
        if not victims:
            return
        for pid in victims:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        roots = []
        time.sleep(0.25)


if __name__ == "__main__":
    import sys

    _reap(int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4:])
