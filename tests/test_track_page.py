"""`reart-data click-pairs` driven in a real headless browser (Debian's chromium through playwright,
as tests/test_faom_ui.py): on the first frame of the semi-real red-kitchen sequence
(tests/test_track.py: box_01 composited with the true camera poses), three model points and their
pixels (5 px off, as the issue's first case) are clicked on the page, Fit runs, Save writes the
click file; the page's fit is within the issue's limits and the file is what ``--clicks @FILE``
reads. Plus the page's safety (no file served but viser's client) and the browser-free state.

Screenshots go to ``tmp/shots`` of the test (and to ``$TRACK_UI_SHOTS`` when set)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from browser import free_port, need_browser, raw_get
from test_track import BOX, frame_errors, perturbed, semi_real

ROOT = Path(__file__).resolve().parents[1]
VIEWPORT = {"width": 1440, "height": 540}   # the frame (720 px wide here) clear of the panel; few pixels to draw
SHOWN_AT = {"lid_hinge": 0.6}     # the Model view's lid: open, so the inside of the box can be clicked
MODEL_VIEW = "front-left"         # the side of the box the first camera sees

pytestmark = pytest.mark.real


@pytest.fixture(scope="module")
def work(real_data, tmp_path_factory):
    """The semi-real sequence's first frame as a reart frame folder (what the annotator has)."""
    from reart_data.rgbd import save_frame

    tmp = tmp_path_factory.mktemp("track_page")
    data = semi_real(str(real_data))
    save_frame(tmp / "seq" / "frame_000", data.frames[0])
    return tmp, data


@pytest.fixture(scope="module")
def server(work):
    """`reart-data click-pairs` in its own process, as an annotator starts it; yields its port."""
    need_browser()
    tmp, _ = work
    log_path = tmp / "page.log"
    log = open(log_path, "w")
    proc = subprocess.Popen([sys.executable, "-m", "reart_data.cli", "click-pairs", str(tmp / "seq"), "--layout",
                             "reart", "--model", str(BOX.parent), "--out", str(tmp / "clicks.txt"), "--port",
                             str(free_port()), "--joint", *(f"{k}={v}" for k, v in SHOWN_AT.items())],
                            stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
    port = None
    for _ in range(1200):
        m = re.search(r"click-pairs: frame 0 .* on http://127\.0\.0\.1:(\d+)", log_path.read_text())
        if m:
            port = int(m.group(1))
            break
        assert proc.poll() is None, log_path.read_text()
        time.sleep(0.1)
    assert port, log_path.read_text()
    yield port
    proc.terminate()
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    log.close()


def test_page_serves_no_files(server, work):
    """The page is served; the frame, the model and traversal attempts are not."""
    tmp, _ = work
    status, body = raw_get(server, "/")
    assert status == 200 and b"<html" in body.lower()
    for path in ("/../clicks.txt", "/%2e%2e/%2e%2e/%2e%2e/etc/passwd", "/..%2f..%2fetc%2fpasswd", "/seq/frame_000",
                 "/" + str(tmp / "seq" / "frame_000" / "frame.json"), "/" + str(BOX), "//etc/passwd"):
        status, body = raw_get(server, path)
        assert status == 404, (path, status)
        assert b"root:" not in body


class Page:
    """The page's status line (``✔ N`` / ``✖ N`` then the message), as tests/test_faom_ui.py reads it."""

    def __init__(self, page):
        self.p = page

    def status(self) -> tuple[int, str]:
        loc = self.p.locator("strong").filter(has_text=re.compile(r"^[✔✖] \d+$"))
        try:
            n = int(loc.first.inner_text(timeout=2000).split()[1])
            return n, loc.first.locator("xpath=..").inner_text(timeout=2000)
        except Exception:  # noqa: BLE001 -- no number while an action runs
            return -1, ""

    def wait(self, after: int, timeout: float = 30) -> str:
        t = time.time()
        while time.time() - t < timeout:
            n, text = self.status()
            if n > after:
                return text
            time.sleep(0.1)
        raise TimeoutError(f"the page said nothing after message {after} in {timeout} s")

    def settled(self) -> int:
        for _ in range(3000):
            n = self.status()[0]
            if n >= 0:
                return n
            time.sleep(0.1)
        raise TimeoutError("the page stays busy")

    def click(self, name: str, timeout: float = 30) -> str:
        n = self.settled()
        self.p.get_by_role("button", name=name, exact=True).click()
        return self.wait(n, timeout)

    def click_at(self, xy) -> str:
        n = self.settled()
        self.p.mouse.click(float(xy[0]), float(xy[1]))
        return self.wait(n)


@pytest.mark.slow
def test_pairs_clicked_in_the_browser_fit_within_limits(server, work, chromium):
    """Three pairs clicked on the page (pixels 5 px off), Fit, Save: the page's fit is within 2 deg /
    5 mm per part and 2 deg on the lid, and the saved file gives back the clicked pairs."""
    from reart_data.model import ArticulatedModel
    from reart_data.track import parse_clicks
    from reart_data.track.clicks import expand_clicks
    from reart_data.track.page import ClickSession, screen_of, vertical_fov
    from reart_data.transforms import apply

    tmp, data = work
    frame = data.frames[0]
    K = frame.intrinsics
    shots = [tmp / "shots"] + ([Path(os.environ["TRACK_UI_SHOTS"])] if os.environ.get("TRACK_UI_SHOTS") else [])
    for d in shots:
        d.mkdir(parents=True, exist_ok=True)
    # where the page draws things: the start camera, and the model placed as the named view places it
    T_view_model = ClickSession(frame, ArticulatedModel.from_urdf(BOX), tmp / "unused.txt",
                                q=SHOWN_AT).view_pose(MODEL_VIEW)
    want_px = perturbed(data.clicks_px, 5.0, seed=1)
    fov = vertical_fov(frame)
    t0 = time.perf_counter()
    page = chromium.new_page(viewport=VIEWPORT)
    try:
        pg = Page(page)
        pg.p.goto(f"http://127.0.0.1:{server}/")
        pg.p.get_by_role("button", name="Fit", exact=True).wait_for(timeout=120_000)
        pg.p.wait_for_timeout(1000)
        try:   # the software-WebGL notice of a GPU-less browser
            pg.p.locator(".mantine-Notification-closeButton").first.click(timeout=5_000, force=True)
        except Exception:  # noqa: BLE001 -- only a notice
            pass
        t_load = time.perf_counter() - t0
        box = pg.p.locator("canvas").first.bounding_box()
        at = np.array([box["x"], box["y"]])

        def screen(p_view: np.ndarray) -> np.ndarray:
            return at + screen_of(p_view, fov, box["width"], box["height"])[0]

        # the model points in one view, then their pixels in the other (pair n: the n-th of each)
        assert f"seen {MODEL_VIEW}" in pg.click(MODEL_VIEW)
        for i, p in enumerate(data.clicks_model, start=1):
            msg = pg.click_at(screen(apply(T_view_model, p)))
            assert f"pair {i}: model point" in msg, msg
        assert "view Frame" in pg.click("Frame")
        for i, uv in enumerate(want_px, start=1):
            msg = pg.click_at(screen(K.backproject_pixels(uv[None], np.ones(1))))
            assert f"pair {i}: pixel" in msg, msg
        t_clicks = time.perf_counter() - t0
        msg = pg.click("Fit", timeout=300)
        assert msg.startswith("✔") and "fit: residual" in msg and "good" in msg, msg
        pg.p.wait_for_timeout(500)
        for d in shots:
            pg.p.screenshot(path=str(d / "track_page_fit.png"))
        msg = pg.click("Save")
        assert "saved 3 pairs to clicks.txt" in msg and "not fitted" not in msg, msg
    finally:
        page.close()
    seconds = time.perf_counter() - t0

    clicks, states = expand_clicks([f"@{tmp / 'clicks.txt'}"])
    uv, xyz = parse_clicks(clicks)
    assert states == []          # the points are on the base: they do not depend on the lid
    assert np.abs(uv - want_px).max() <= 2.5, (uv, want_px)          # the pixels the page picked
    assert np.linalg.norm(xyz - data.clicks_model, axis=1).max() < 0.003, (xyz, data.clicks_model)
    text = (tmp / "clicks.txt").read_text()
    fit = json.loads(re.search(r"^# fit: (.*)$", text, re.M).group(1))
    from reart_data.track import ModelFitter

    e = frame_errors(ModelFitter(ArticulatedModel.from_urdf(BOX)), np.array(fit["T_cam_model"]), fit["q"], data, 0)
    print(f"\nTRACK page: 3 pairs clicked in the browser, {seconds:.0f} s (page up {t_load:.0f} s, pairs clicked "
          f"{t_clicks:.0f} s); fit residual {fit['residual_mm']:.2f} mm, "
          f"inlier share {fit['inlier_share']:.3f}; parts {max(e['rot']):.2f} deg / {max(e['tra']):.2f} mm, "
          f"lid {e['joint']:.2f} deg")
    assert not fit["poor"] and e["ok"], (fit, e)


def test_session_pairs_without_a_browser(work, tmp_path):
    """The page's state: a frame ray picks its pixel, a model ray its point; pairs fill in either
    order; an open pair, or fewer than 3, is refused and nothing is written; points on the lid
    carry the lid's state into the file."""
    from reart_data.errors import InputError
    from reart_data.model import ArticulatedModel
    from reart_data.track.clicks import load_clicks
    from reart_data.track.page import ClickSession
    from reart_data.transforms import apply

    _, data = work
    frame = data.frames[0]
    s = ClickSession(frame, ArticulatedModel.from_urdf(BOX), tmp_path / "c.txt", q=SHOWN_AT)
    s.T_view_model = s.view_pose(MODEL_VIEW)
    K = frame.intrinsics
    for (u, v), p in zip(data.clicks_px, data.clicks_model, strict=True):
        assert s.pick_pixel([0, 0, 0], K.backproject_pixels(np.array([[u, v]]), np.ones(1))[0]) == (int(u), int(v))
        pv = apply(s.T_view_model, p)
        link, p_link = s.pick_model([0, 0, 0], pv)
        assert link == "base_link" and np.linalg.norm(s.fitter.model_point(link, p_link, s.q) - p) < 1e-5
    assert s.pick_pixel([0, 0, 0], [0, -1, 0]) is None and s.pick_model([0, 0, 0], [0, 0, -1]) is None
    assert s.add_pixel((10, 20)) == 1
    assert s.add_model_point("base_link", np.zeros(3)) == 1 and s.add_model_point("base_link", np.ones(3) * 0.01) == 2
    with pytest.raises(InputError, match="pair 2 has no pixel"):
        s.save()
    s.add_pixel((30, 40))
    with pytest.raises(InputError, match="at least 3 pairs"):
        s.save()
    assert not (tmp_path / "c.txt").exists()
    s.add_pixel((50, 60))
    s.add_model_point("link1", np.array([0.05, 0.0, 0.0]))
    s.save()
    clicks, states = load_clicks(tmp_path / "c.txt")
    assert len(clicks) == 3 and states == ["lid_hinge=0.600000"]


def test_click_pairs_bad_input_is_one_line(work):
    """A frame the sequence lacks, an unknown joint: one line, exit 2, nothing served or written."""
    tmp, _ = work
    for extra, says in ((["--frame", "3"], "the sequence has 1 frames"),
                        (["--joint", "hinge=0.3"], "no actuated joint named 'hinge'")):
        r = subprocess.run([sys.executable, "-m", "reart_data.cli", "click-pairs", str(tmp / "seq"), "--layout",
                            "reart", "--model", str(BOX.parent), "--out", str(tmp / "bad.txt"), "--port",
                            str(free_port()), *extra], capture_output=True, text=True, timeout=120, cwd=ROOT)
        assert r.returncode == 2 and says in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert not (tmp / "bad.txt").exists()
