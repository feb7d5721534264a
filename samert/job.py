"""Generation jobs: a config -> a dataset folder of shards, resumable and deterministic.

The unit of work is a shard: shard ``i`` holds samples ``[i * shard_size, (i + 1) * shard_size)``
(the plan, :mod:`samert.plan`; each worker process is a :class:`~samert.worker.JobWorker`).
Everything random in sample ``n`` derives from ``SeedSequence([seed, n])`` (its arrangement from
the first sample of its group of ``images_per_arrangement`` inside the shard), so the bytes of a
shard depend on the config alone, not on which worker made it or when. A shard is written to a
temporary name and renamed; a rerun skips shards that exist, removes stale temporary files and
finishes the rest. ``manifest.json`` is written last, from the shards themselves.

Local workers are supervised processes (one pipe each), forks of a fork server that has imported
what they need (:func:`worker_context`), each named ``samert-worker``: a worker that dies (kill -9,
the OOM killer) is noticed at once and named with its shard and signal (:class:`WorkerDied`, exit
1, "rerun the same command"); an unexpected exception in a worker is a :class:`WorkerBug` (exit 1,
traceback kept), bad input met in a worker stays an ``InputError`` (exit 2). Workers die with
their parent (``PR_SET_PDEATHSIG`` and a watchdog thread; the fork server ends with it too). The
output folder is locked (``.samert.lock``) while a job writes it, and ``job.json`` records the
job's identity (:func:`job_digest`: the config and the content of the models and backgrounds, not
their paths).
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from reart_data.errors import InputError
from reart_data.io import atomic_write_text
from reart_data.shards import iter_labels, save_manifest, sha256_file, shard_name, write_shard

from .config import JobConfig
from .plan import shard_ranges
from .ray_executor import run_ray
from .worker import JobWorker, WorkerBug, WorkerDied, prepare, prepared_or_none

log = logging.getLogger(__name__)

JOB_FILE = "job.json"
LOCK_FILE = ".samert.lock"
STAGES = ("physics", "render", "amodal", "shadows", "composite", "labels", "encode")


@dataclass
class Summary:
    images: int = 0
    shards_made: int = 0
    shards_reused: int = 0
    seconds: float = 0.0
    times: dict[str, float] = field(default_factory=dict)
    rejected: Counter = field(default_factory=Counter)
    skipped_backgrounds: list[tuple[str, str]] = field(default_factory=list)
    startup: list[dict[str, float]] = field(default_factory=list)  # per worker process (ShardResult.startup)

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
        if self.startup:
            lines.append("worker start-up (to the first sample; CPU until ready): " + ", ".join(
                f"{s['first_sample_s']:.2f} s ({s['cpu_s']:.2f} s CPU)" for s in self.startup))
        for id_, why in self.skipped_backgrounds:
            lines.append(f"skipped background {id_}: {why}")
        return "\n".join(lines)


def job_digest(cfg: JobConfig, context: dict) -> str:
    """The job's identity: the config (workers and library locations left out) and the content of
    the models and backgrounds it uses (``context["content_digest"]``, see :func:`~samert.worker.prepare`).
    Moving the libraries keeps it; editing a model or a background changes it."""
    import hashlib
    import json

    d = cfg.to_dict()
    d.pop("workers")
    d["models"].pop("library")
    d["backgrounds"].pop("library")
    if "distractors" in d:  # only where the job has the section (samert.config.JobConfig.to_dict)
        d["distractors"].pop("library")
    d["content"] = context["content_digest"]
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def _held_digest(out: Path) -> str | None:
    import json

    try:
        record = json.loads((out / JOB_FILE).read_text())
    except (OSError, ValueError):
        return None
    return record.get("digest") if isinstance(record, dict) else None


def _refuse_foreign(out: Path, digest: str) -> None:
    if (out / JOB_FILE).is_file():
        held = _held_digest(out)
        if held != digest:
            raise InputError(f"holds a different job (digest {str(held)[:12]}, this one {digest[:12]}: "
                             "another config, or its models or backgrounds changed): choose another --out "
                             "or remove it", out)
    elif out.exists() and not out.is_dir():
        raise InputError("is not a folder: choose another --out", out)
    elif out.exists() and any(p.name != LOCK_FILE for p in out.iterdir()):
        raise InputError("is not empty and holds no samert job: choose another --out", out)


@contextlib.contextmanager
def _claim_out(cfg: JobConfig, context: dict, out: Path):
    """Hold ``out`` for this job: refuse a folder that holds something else, lock it against a
    second ``generate`` (``flock`` on ``.samert.lock``, released when this process ends, even by
    kill -9) and record the job in ``job.json``."""
    import fcntl
    import json

    digest = job_digest(cfg, context)
    _refuse_foreign(out, digest)            # before writing anything
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as e:
        raise InputError(f"cannot write the output folder ({e.strerror or e})", out) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError("another `samert generate` is writing into this folder: let it finish (or stop "
                             "it), then rerun", out) from None
        _refuse_foreign(out, digest)        # again, now that no one else writes
        if not (out / JOB_FILE).is_file():
            record = {"digest": digest, "config": cfg.to_dict(), "content": context["content"]}
            try:
                atomic_write_text(out / JOB_FILE, json.dumps(record, indent=1, sort_keys=True))
            except OSError as e:
                raise InputError(f"cannot write the output folder ({e.strerror or e})", out) from None
        yield
    finally:
        os.close(fd)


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
    distractors = 0
    for i, rng in enumerate(shard_ranges(cfg)):
        path = out / shard_name(i)
        keys = []
        for key, labels in iter_labels(path):
            keys.append(key)
            instances += len(labels["instances"])
            per_cat.update(inst["category"] for inst in labels["instances"])
            distractors += len(labels.get("distractors", ()))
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
                   **({"distractors": distractors} if cfg.has_distractors else {}),
                   "rejected": dict(sorted(rejected.items()))},
        "shards": entries,
    }
    save_manifest(out, manifest)
    return manifest


# ----------------------------------------------------------------------------------- workers
def die_with_parent(parent_pid: int) -> None:
    """Make this (worker) process end when ``parent_pid`` (the job's process) does, even after
    kill -9 of it: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` on Linux (against the process that started
    this one: the job's, or the fork server of its workers, which ends when the job's process does),
    and a thread that watches both."""
    import signal
    import sys
    import threading

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            log.debug("prctl(PR_SET_PDEATHSIG) unavailable; relying on the parent watchdog")

    started_by = os.getppid()

    def gone() -> bool:
        return os.getppid() != started_by or not _running(parent_pid)

    def watch() -> None:
        while True:
            if gone():
                os._exit(1)
            time.sleep(0.5)

    if gone():
        os._exit(1)
    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and has not ended (a zombie has ended)."""
    if not os.path.isdir("/proc/self"):  # not Linux: whether it can be signalled
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            pass
        return True
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except (OSError, IndexError):
        return False


def _describe(e: BaseException) -> tuple[bool, str, str]:
    import traceback

    return isinstance(e, InputError), f"{type(e).__name__}: {e}", "".join(traceback.format_exception(e))


def _worker_main(conn, cfg_dict: dict, context: dict, parent_pid: int, log_level: int,
                 prepared: bytes | None = None, start: dict | None = None) -> None:
    """A local worker: make the shards the parent sends (one index at a time, None to stop);
    ``prepared``: the parent's models (:func:`~samert.worker.prepared_models`); ``start``: the
    parent's ``time.time()`` as it started this process and the environment it gives it."""
    start = start or {}
    begin_worker(start.get("env"))
    die_with_parent(parent_pid)
    logging.basicConfig(level=log_level, format="%(levelname)s %(name)s: %(message)s")
    try:
        worker = JobWorker(JobConfig.from_dict(cfg_dict), context, prepared)
        ready, cpu = time.time(), time.process_time()
        first = True
        while (index := conn.recv()) is not None:
            try:
                result = worker.make_shard(index)
            except Exception as e:  # noqa: BLE001 - reported to the parent, which decides
                conn.send(("error", index, _describe(e)))
                return
            if first and "time" in start:
                result.startup = {"first_sample_s": worker.first_sample_at - start["time"],
                                  "ready_s": ready - start["time"], "cpu_s": cpu}
            first = False
            conn.send(("done", index, result))
    except KeyboardInterrupt:
        return
    except EOFError:
        return
    except Exception as e:  # noqa: BLE001 - the initializer failed
        conn.send(("error", None, _describe(e)))


def begin_worker(env: dict[str, str] | None) -> None:
    """The first thing a local worker does: take the job's environment ``env`` (a fork of the fork
    server has the server's, as it was when the server started) and name itself ``samert-worker``
    (``/proc/PID/comm``, what ps and top show)."""
    if env is not None:
        os.environ.clear()
        os.environ.update(env)
    _name_process(b"samert-worker")


def _name_process(name: bytes) -> None:
    """Name this process (``/proc/PID/comm``, what ps and top show; Linux ``PR_SET_NAME``)."""
    import sys

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(15, name[:15], 0, 0, 0)  # 15 = PR_SET_NAME
        except (OSError, AttributeError):
            pass


def worker_context():
    """The multiprocessing context of local workers: a fork server that has imported what a worker
    imports (:mod:`samert.worker_imports`), so that each worker is a fork of it (a few ms) rather
    than a new interpreter importing numpy, trimesh, pybullet, the renderer... again (~1 s of CPU
    each). The server has no GL context and no pybullet connection: each worker
    makes its own after the fork. It starts on first use (:func:`start_worker_server`) and lasts as
    long as this process. The server listens on a Unix socket under the temporary folder; where
    that path would be too long for one (``TMPDIR`` deep in a tree), each worker is spawned as a
    new interpreter instead (same results, ~1 s more CPU each to start)."""
    import multiprocessing as mp

    if not _fork_server_fits():
        log.debug("TMPDIR too long for the fork server's socket: workers are spawned")
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["__main__", "samert.worker_imports"])
    return ctx


# A Unix socket path holds at most 107 bytes (Linux sun_path); the fork server's is
# TMPDIR/pymp-XXXXXXXX/listener-XXXXXXXX (multiprocessing.util.get_temp_dir, arbitrary_address).
_SOCKET_PATH_MAX = 107


def _fork_server_fits() -> bool:
    """Whether the fork server's socket path fits under this process's temporary folder."""
    import tempfile

    path = os.path.join(tempfile.gettempdir(), "pymp-" + "x" * 8, "listener-" + "x" * 8)
    return len(os.fsencode(path)) <= _SOCKET_PATH_MAX


def start_worker_server() -> None:
    """Start the fork server of :func:`worker_context` now (its imports run beside this process)."""
    from multiprocessing import forkserver

    if worker_context().get_start_method() == "forkserver":
        forkserver.ensure_running()


def _died(index: int, pid: int, exitcode: int | None) -> WorkerDied:
    import signal

    if exitcode is not None and exitcode < 0:
        try:
            how = f"was killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            how = f"was killed by signal {-exitcode}"
        if exitcode == -signal.SIGKILL:
            how += " (out of memory?)"
    else:
        how = f"exited with status {exitcode}"
    return WorkerDied(f"shard {index} ({shard_name(index)}) was not finished: its worker (pid {pid}) {how}; "
                      "finished shards are kept: rerun the same command to finish the job")


def _raise_remote(index: int | None, info: tuple[bool, str, str]):
    is_input, text, tb = info
    what = f"shard {index} ({shard_name(index)})" if index is not None else "starting a worker"
    if is_input:
        raise InputError(text.partition(": ")[2] or text)
    raise WorkerBug(f"internal error in a worker, {what}: {text.splitlines()[0] if text else '?'}", tb)


def _run_local(cfg: JobConfig, context: dict, pending: list[int], workers: int):
    """Run the shards on ``workers`` supervised processes; yield results as they finish. A worker
    that dies is noticed at once (its pipe closes) and named with its shard and signal."""
    from multiprocessing.connection import wait

    ctx = worker_context()  # a process per worker, forked from a server that has imported what it needs
    todo = list(pending)
    level = logging.getLogger().getEffectiveLevel()
    running: dict = {}  # parent end of the pipe -> [process, shard index or None]
    # The models prepared here (prepare() did), pickled once: each worker unpickles them (~10 ms)
    # rather than loading them again (~0.6 s of CPU per worker on the bundled assets).
    prepared = prepared_or_none(cfg, context)
    try:
        for _ in range(min(workers, len(todo))):
            mine, theirs = ctx.Pipe()
            start = {"time": time.time(), "env": dict(os.environ)}
            proc = ctx.Process(target=_worker_main,
                               args=(theirs, cfg.to_dict(), context, os.getpid(), level, prepared, start),
                               daemon=True, name="samert-worker")
            proc.start()
            theirs.close()
            index = todo.pop(0)
            mine.send(index)
            running[mine] = [proc, index]
        while running:
            for conn in wait(list(running), timeout=1.0):
                proc, index = running[conn]
                try:
                    kind, index, payload = conn.recv()
                except (EOFError, ConnectionResetError, OSError):
                    proc.join(timeout=5)
                    del running[conn]
                    conn.close()
                    if index is None:
                        continue
                    raise _died(index, proc.pid, proc.exitcode) from None
                if kind == "error":
                    _raise_remote(index, payload)
                nxt = todo.pop(0) if todo else None
                conn.send(nxt)
                running[conn][1] = nxt
                yield payload
    finally:
        for conn, (proc, _) in running.items():
            if proc.is_alive():
                proc.kill()
            proc.join(timeout=5)
            conn.close()


def generate(cfg: JobConfig, out: str | Path, workers: int | None = None, progress: bool = True,
             executor: str = "local") -> Summary:
    """Run (or finish) the job ``cfg`` into ``out``; see the module docstring."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InputError(f"--workers must be at least 1, got {workers}")
    if executor not in ("local", "ray"):
        raise InputError(f"unknown executor {executor!r} (local or ray)")
    out = Path(out)
    t_start = time.perf_counter()
    if executor == "local" and (workers or cfg.workers) > 1:
        start_worker_server()  # its imports run while this process prepares the job
    context = prepare(cfg, progress)  # models, split, backgrounds analysed (cached); errors before writing
    with _claim_out(cfg, context, out):
        removed = _clean_partial(out)
        if removed:
            log.info("removed %d partial shard file(s) left by an interrupted run", removed)
        ranges = shard_ranges(cfg)
        pending = [i for i in range(len(ranges)) if not (out / shard_name(i)).is_file()]
        summary = Summary(shards_reused=len(ranges) - len(pending), skipped_backgrounds=context["skipped"])
        workers = workers or cfg.workers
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
                if res.startup:
                    summary.startup.append(res.startup)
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
        yield from run_ray(cfg, context, pending, workers)
    elif workers == 1:  # in this process, with the config as a worker process receives it
        worker = JobWorker(JobConfig.from_dict(cfg.to_dict()), context)
        for i in pending:
            yield worker.make_shard(i)
    else:
        yield from _run_local(cfg, context, pending, workers)


def cpu_count() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


__all__ = ["Summary", "WorkerBug", "WorkerDied", "generate", "job_digest", "write_manifest", "write_shard"]
