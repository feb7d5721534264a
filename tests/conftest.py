"""Shared fixtures. Real data comes from one setting: REART_REAL_DATA (path to ../shared/real).

Where it is unset the real-data tests skip with a reason; with REART_REQUIRE_REAL_DATA=1 (CI)
a missing folder is an error instead, and so is any other skip (a missing dependency, say): under
CI nothing may silently skip. Every test that uses the ``real_data`` fixture (directly or through
another fixture) gets the ``real`` marker automatically, so ``-m "not real"`` runs exactly the
tests that need no real data.

Cache. Tests never touch the user's cache (``~/.cache/reart-data``): the session starts with
``REART_CACHE_DIR`` set to a fresh temporary folder (inherited by the subprocesses the tests
start), and ``fresh_cache`` gives a test its own empty one where a cold cache is the point.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def _real_root() -> Path | None:
    value = os.environ.get("REART_REAL_DATA", "")
    return Path(value).resolve() if value else None   # relative to where pytest runs


def _required() -> bool:
    return os.environ.get("REART_REQUIRE_REAL_DATA") == "1"


# Modules whose tests share one costly session fixture run on one pytest-xdist worker (`make test`
# runs `-n auto --dist loadgroup`): the README's stapler walkthrough (tests/conftest.py) and the
# small job (tests/small_job.py) are then made once, not once per worker.
SHARED_GROUPS = {"test_faom_cli": "stapler_walkthrough", "test_faom_ui": "stapler_walkthrough",
                 "test_job": "small_job", "test_reliability": "small_job"}


def pytest_itemcollected(item) -> None:
    """Give every test its module's xdist group (SHARED_GROUPS merge some), so a module's
    module-scoped fixtures are made on one worker only; set as each test is collected, before
    xdist reads the groups in ``pytest_collection_modifyitems``."""
    item.add_marker(pytest.mark.xdist_group(SHARED_GROUPS.get(item.path.stem, item.path.stem)))


def pytest_collection_modifyitems(config, items) -> None:
    for item in items:
        if "real_data" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.real)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Under REART_REQUIRE_REAL_DATA=1 (CI) nothing may skip: a skip is reported as a failure."""
    outcome = yield
    report = outcome.get_result()
    if _required() and report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"skipped under REART_REQUIRE_REAL_DATA=1, which allows no skip: {reason}"


@pytest.fixture(scope="session", autouse=True)
def _session_cache(tmp_path_factory):
    """The whole session's REART_CACHE_DIR: a fresh folder, never the user's cache."""
    path = tmp_path_factory.mktemp("reart-cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("REART_CACHE_DIR", str(path))
        yield path


@pytest.fixture
def fresh_cache(tmp_path_factory, monkeypatch) -> Path:
    """An empty REART_CACHE_DIR for this test only (cold cache)."""
    path = tmp_path_factory.mktemp("reart-cache-fresh")
    monkeypatch.setenv("REART_CACHE_DIR", str(path))
    return path


@pytest.fixture(scope="session")
def real_data() -> Path:
    """Root of the real test data (``../shared/real``)."""
    root = _real_root()
    if root is None or not (root / "README.md").is_file():
        reason = ("REART_REAL_DATA is not set" if root is None
                  else f"REART_REAL_DATA={root} holds no real data (no README.md)")
        if _required():
            pytest.fail(f"{reason}, but REART_REQUIRE_REAL_DATA=1", pytrace=False)
        pytest.skip(reason)
    return root


@pytest.fixture(scope="session")
def chromium():
    """One headless chromium (the system's, tests/browser.py) for every page test of the session."""
    from browser import CHROMIUM, CHROMIUM_ARGS, need_browser

    need_browser()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        br = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield br
        br.close()


@pytest.fixture(scope="session")
def small_job(real_data, tmp_path_factory):
    """``tests/small_job.py``'s job made once for the session with one worker, in the session's
    cache: (config, output folder, summary). Read it, never write into it (copy it first)."""
    from small_job import write_small_job

    from samert.config import load_config
    from samert.job import generate

    tmp = tmp_path_factory.mktemp("small_job")
    cfg = load_config(write_small_job(tmp, real_data))
    out = tmp / "one_worker"
    return cfg, out, generate(cfg, out, workers=1, progress=False)


@pytest.fixture(scope="session")
def stapler_walkthrough(real_data, tmp_path_factory):
    """The README's `faom` walkthrough of the stapler_1 scan, run once for the session through
    ``faom.cli.main``, command for command as written (``../shared/real`` read as ``real_data``), in
    a fresh folder as its working directory (so ``st1`` and ``st1_pkg`` are there); each ``check``
    also writes its report to ``check_NN.json`` (NN: the step's index). Returns (folder, steps), a
    step being a dict: argv, comment (the README's), rc, stdout, and snapshot (a copy of ``st1``
    as the step left it). tests/test_faom_cli.py judges every step; tests/test_faom_ui.py compares
    the page with it: the slow ``joint --propose`` and ``refine`` run once, not once per module."""
    import contextlib
    import io
    import shutil

    from test_faom_cli import walkthrough

    from faom.cli import main

    readme = Path(__file__).resolve().parents[1] / "README.md"
    root = tmp_path_factory.mktemp("stapler_walkthrough")
    steps = []
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)
        for i, (argv, comment) in enumerate(walkthrough(readme.read_text(), "```\nF=.venv/bin/faom\n", "$F")):
            argv = [a.replace("../shared/real", str(real_data)) for a in argv]
            extra = ["--json", str(root / f"check_{i:02d}.json")] if argv[0] == "check" else []
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                rc = main(argv + extra)
            snapshot = root / "snapshots" / f"{i:02d}_{argv[0]}"
            if (root / "st1").is_dir():
                shutil.copytree(root / "st1", snapshot)
            steps.append({"argv": argv, "comment": comment, "rc": rc, "stdout": out.getvalue(), "snapshot": snapshot})
    return root, steps
