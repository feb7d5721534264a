"""Local workers start as forks of a fork server that has imported what a worker needs (issue 16):
no GL context and no pybullet connection is inherited, the native thread pools the imports
started (OpenBLAS, OpenCV) still work after the fork, the worker takes the job's environment (not
the server's), and a job's summary says how long each worker took to start.

Determinism with 2 workers and the kill -9 / dead-worker handling are tests/test_job.py and
tests/test_reliability.py.
"""

from __future__ import annotations

import os
import sys

from samert.job import begin_worker, start_worker_server, worker_context


def _inherited(conn, env: dict[str, str]) -> None:
    """In a forked worker: what it holds before doing anything, then after begin_worker(env)."""
    held = {"modules": sorted(m for m in ("pybullet", "trimesh", "samert.sample", "samert.placement",
                                          "reart_data.render.gl", "OpenGL.GL") if m in sys.modules)}
    import pybullet

    from reart_data.render.context import PLATFORM

    held["platform"] = PLATFORM
    held["pyrender_platform"] = f"pyrender.platforms.{PLATFORM}" in sys.modules
    held["bullet_connected"] = any(pybullet.isConnected(i) for i in range(8))
    if PLATFORM == "egl":
        from OpenGL import EGL

        held["gl_context"] = bool(EGL.eglGetCurrentContext())
    held["pools"] = _pools()
    begin_worker(env)
    held["mark"] = os.environ.get("REART_TEST_WORKER_MARK")
    held["comm"] = open("/proc/self/comm").read().strip()  # noqa: SIM115, PTH123 - one read
    conn.send(held)


def _pools():
    """Work for the thread pools of OpenCV and OpenBLAS, which the server's imports started."""
    import cv2
    import numpy as np

    a = np.random.default_rng(0).random((1500, 1500)).astype(np.float32)
    return cv2.getNumThreads(), cv2.GaussianBlur(a, (31, 31), 5).tobytes(), (a @ a).tobytes()


def test_a_worker_is_a_fork_with_the_modules_and_nothing_else(monkeypatch):
    start_worker_server()                   # the server's environment: without the mark
    monkeypatch.setenv("REART_TEST_WORKER_MARK", "the job's")
    ctx = worker_context()
    mine, theirs = ctx.Pipe()
    proc = ctx.Process(target=_inherited, args=(theirs, dict(os.environ)))
    proc.start()
    theirs.close()
    assert mine.poll(120)
    held = mine.recv()
    proc.join(10)
    assert proc.exitcode == 0
    # imported by the server before the fork, not by the worker
    assert held["modules"] == sorted(["pybullet", "trimesh", "samert.sample", "samert.placement",
                                      "reart_data.render.gl", "OpenGL.GL"])
    assert held["pyrender_platform"]
    # nothing that must be the worker's own came with the fork
    assert not held["bullet_connected"]
    assert not held.get("gl_context", False)
    assert held["pools"] == _pools()         # same threads, same results as here
    assert held["mark"] == "the job's" and held["comm"] == "samert-worker"


def test_two_workers_report_their_start_up(small_job, tmp_path):
    from samert.job import generate

    cfg, _, _ = small_job
    summary = generate(cfg, tmp_path / "two", workers=2, progress=False)
    assert len(summary.startup) == 2
    for s in summary.startup:
        assert 0 < s["ready_s"] < s["first_sample_s"]
        # a fork has its imports: a spawned worker spent ~1 s of CPU importing before it was ready
        assert s["cpu_s"] < 0.5, s
    assert "worker start-up" in summary.text()


def test_a_temporary_folder_too_deep_for_the_server_socket_spawns_the_workers(tmp_path):
    """The fork server listens on a Unix socket under TMPDIR (at most 107 bytes of path): under a
    deeper TMPDIR the workers are spawned instead, and a 2-worker job still runs there (it failed
    with "AF_UNIX path too long" before); under /tmp they fork from the server."""
    import subprocess

    deep = tmp_path / ("d" * 60) / ("e" * 40)
    deep.mkdir(parents=True)
    probe = "from samert.job import worker_context; print(worker_context().get_start_method())"
    for tmpdir, method in ((deep, "spawn"), ("/tmp", "forkserver")):
        out = subprocess.run([sys.executable, "-c", probe], env=os.environ | {"TMPDIR": str(tmpdir)},
                             capture_output=True, text=True, check=True)
        assert out.stdout.split()[-1] == method, (tmpdir, out.stdout, out.stderr)
