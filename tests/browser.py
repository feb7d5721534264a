"""What the page tests (tests/test_faom_ui.py, tests/test_track_page.py) share: the system's
chromium (scripts/install-system-deps.sh installs it), a free port, and raw HTTP requests that
send a path exactly as written (traversal attempts unnormalised). The session's one browser is
the ``chromium`` fixture of tests/conftest.py."""

from __future__ import annotations

import http.client
import shutil
import socket
from pathlib import Path

import pytest

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
#: WebGL through Mesa's llvmpipe (ANGLE's GL-EGL back end): 60 frames/s idle and 0.5 s a 100k-face
#: frame here, against 3.5 frames/s and 0.7 s with SwiftShader (bench/faom_ui.py --gl).
CHROMIUM_ARGS = ["--use-angle=gl-egl", "--ozone-platform=headless", "--ignore-gpu-blocklist", "--no-sandbox"]


def need_browser() -> None:
    """Skip (a failure under REART_REQUIRE_REAL_DATA=1) without playwright or chromium."""
    pytest.importorskip("playwright.sync_api", reason="playwright (the dev extra) is not installed")
    if not Path(CHROMIUM).is_file():
        pytest.skip("no chromium (scripts/install-system-deps.sh installs it)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def raw_get(port: int, raw_path: str) -> tuple[int, bytes]:
    """GET ``raw_path`` from 127.0.0.1:``port`` as written: (status, body)."""
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    c.putrequest("GET", raw_path, skip_accept_encoding=True)
    c.endheaders()
    r = c.getresponse()
    return r.status, r.read()
