"""`faom ui` driven in a real headless browser (Debian's chromium through playwright).

- The README's stapler_1 walkthrough through the page alone -- flip the frame, lasso the top in the
  right view, propose the hinge, play it, check, refine, check, export -- then the package loaded
  in yourdfpy and pybullet and compared with the CLI's walkthrough (the same faces, the same hinge).
- Every other tool on a small scan of three separate blocks, each against geometry computed here:
  rectangle, pick (a connected piece), brush, the plane and box gizmos, the axis gizmo, scrub to a
  limit (the joint's Articulate slider following the scrub).
- The page's safety: no path escape, a second writer refused, bad input refused with nothing written.

One chromium serves both page tests. Screenshots of every step go to ``tmp/shots`` (and to
``$FAOM_UI_SHOTS`` when set); the number of page actions and the time are printed and written to
``shots/actions.json``."""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from browser import free_port, need_browser, raw_get

from faom.cli import main
from faom.project import Project

ROOT = Path(__file__).resolve().parents[1]
#: The README's polygon (right view, 320 px), started on the model at its 7th corner.
POLYGON = [(30, 120), (260, 70), (290, 135), (262, 142), (262, 194), (160, 194), (148, 168), (132, 153), (42, 170),
           (30, 170)]
#: 640 px high: the page's camera is the 320 px view scaled by exactly 2, so every corner of the
#: README's polygon falls on a whole pointer position; 1401 wide keeps the model clear of the panel
VIEWPORT = {"width": 1401, "height": 640}

pytestmark = pytest.mark.real


@pytest.fixture(scope="module")
def work(stapler_walkthrough, real_data, tmp_path_factory):
    """st1: `faom init` of the scan (the page does the rest); cli: the README's walkthrough through
    its refine (the CLI walkthrough's hinge, to compare with). Both are copies of what the session's
    run of the README's walkthrough (tests/conftest.py: stapler_walkthrough) left after ``init`` and
    after ``refine`` (its views, animate and check steps in between write no annotation)."""
    tmp = tmp_path_factory.mktemp("faom_ui")
    _, steps = stapler_walkthrough
    after = {s["argv"][0]: s for s in reversed(steps)}   # each command's first run
    for name in ("init", "frame", "segment", "joint", "refine"):
        assert after[name]["rc"] == 0, (name, after[name]["stdout"])
    assert after["init"]["argv"] == ["init", str(real_data / "scans" / "stapler_1" / "textured.obj"), "--category",
                                     "stapler", "--out", "st1"], after["init"]["argv"]
    shutil.copytree(after["init"]["snapshot"], tmp / "st1")
    shutil.copytree(after["refine"]["snapshot"], tmp / "cli")
    # the CLI's proposal, before refine
    (tmp / "cli_proposed.json").write_text(json.dumps(Project.load(after["joint"]["snapshot"]).joint("hinge")
                                                      .axis.tolist()))
    return tmp


def _serve(model: Path, export: Path, log_path: Path):
    """`faom ui MODEL` in its own process, as an annotator starts it: (process, port)."""
    log = open(log_path, "w")
    proc = subprocess.Popen([sys.executable, "-m", "faom.cli", "ui", str(model), "--port", str(free_port()),
                             "--export", str(export)], stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
    proc.log = log
    for _ in range(600):
        m = re.search(r"faom ui: .* on http://127\.0\.0\.1:(\d+)", log_path.read_text())
        if m:
            return proc, int(m.group(1))
        assert proc.poll() is None, log_path.read_text()
        time.sleep(0.1)
    raise AssertionError(log_path.read_text())


def _stop(proc, model: Path) -> None:
    proc.terminate()
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:  # a library call still running in the page's worker thread
        proc.kill()
        proc.wait()
    proc.log.close()
    assert not (model / ".faom-ui.lock").exists(), "the lock outlived the server"


@pytest.fixture(scope="module")
def server(work):
    """`faom ui st1` in its own process; yields its port."""
    need_browser()
    proc, port = _serve(work / "st1", work / "st1_pkg", work / "ui.log")
    yield port
    _stop(proc, work / "st1")


def test_serves_only_the_client_files(server, work):
    """No path from the page reaches the file system: traversal (plain, percent-encoded, backslashed)
    and the project's own files are 404; the page itself is served."""
    status, body = raw_get(server, "/")
    assert status == 200 and b"<html" in body.lower()
    secret = (work / "st1" / "faom.yaml").read_bytes()
    for path in ("/../faom.yaml", "/%2e%2e/%2e%2e/%2e%2e/etc/passwd", "/..%2f..%2f..%2fetc%2fpasswd",
                 "/..\\..\\etc\\passwd", "/faom.yaml", "/scan/scan.obj", "//etc/passwd", "/" + str(work / "st1")
                 + "/faom.yaml", "/assets/../../../../pyproject.toml"):
        status, body = raw_get(server, path)
        assert status == 404, (path, status)
        assert b"root:" not in body and secret not in body


def test_second_writer_is_refused(server, work):
    """A second `faom ui` on the same project stops with one line naming the first; nothing written."""
    before = (work / "st1" / "faom.yaml").read_bytes()
    r = subprocess.run([sys.executable, "-m", "faom.cli", "ui", str(work / "st1"), "--port", str(free_port())],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "already open in `faom ui`" in r.stderr and "process" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert (work / "st1" / "faom.yaml").read_bytes() == before


class Page:
    """The page and what the test did on it: every click, fill, drag and key press is counted."""

    def __init__(self, page, shots: list[Path]):
        self.p, self.shots, self.actions, self.t0 = page, shots, 0, time.perf_counter()
        self.said: list[str] = []

    def status(self) -> tuple[int, str]:
        """(number, text) of the page's last message; (-1, '') while an action runs (no number shown)."""
        loc = self.p.locator("strong").filter(has_text=re.compile(r"^[✔✖] \d+$"))
        try:
            n = int(loc.first.inner_text(timeout=2000).split()[1])
            return n, loc.first.locator("xpath=..").inner_text(timeout=2000)
        except Exception:  # noqa: BLE001 -- replaced by "... working" meanwhile
            return -1, ""

    def wait(self, after: int, timeout: float = 600) -> str:
        """The status message once the page has said something after message ``after``."""
        t = time.time()
        while time.time() - t < timeout:
            n, text = self.status()
            if n > after:
                self.said.append(text)
                return text
            time.sleep(0.25)
        raise TimeoutError(f"the page said nothing after message {after} in {timeout} s")

    def settled(self) -> int:
        """The number of the page's last message, once no action runs."""
        for _ in range(3600):
            n = self.status()[0]
            if n >= 0:
                return n
            time.sleep(0.25)
        raise TimeoutError("the page stays busy")

    def click(self, name: str) -> str:
        n = self.settled()
        self.p.get_by_role("button", name=name, exact=True).click()
        self.actions += 1
        return self.wait(n)

    def fill(self, label: str, value: str, press: str | None = None) -> None:
        """Type into the input labelled ``label`` (the page reacts on its own; nothing to wait for)."""
        inp = self.p.locator(f"xpath=//label[text()='{label}']/ancestor::div[contains(@class, "
                             "'mantine-Flex-root')][1]//input[not(@type='hidden')]").first
        inp.fill(value)
        if press:
            inp.press(press)
        self.actions += 1
        self.p.wait_for_timeout(600)

    def drag(self, points, pause_ms: int = 120, answer: bool = True, steps: int = 2) -> str:
        """One drag (press at the first point, through the others, release); the page's answer (none
        for a gizmo, which only moves)."""
        n = self.settled()
        self.p.mouse.move(*points[0])
        self.p.mouse.down()
        (x0, y0), (x1, y1) = points[:2]
        self.p.mouse.move(x0 + 0.2 * (x1 - x0), y0 + 0.2 * (y1 - y0))  # on the first edge: starts it
        self.p.wait_for_timeout(pause_ms)
        for x, y in points[1:]:
            self.p.mouse.move(x, y, steps=steps)
            self.p.wait_for_timeout(pause_ms)
        self.p.mouse.up()
        self.actions += 1
        if not answer:
            self.p.wait_for_timeout(500)
            return ""
        return self.wait(n)

    def shot(self, name: str) -> None:
        for d in self.shots:
            self.p.screenshot(path=str(d / f"faom_ui_{name}.png"))

    def open(self, port: int) -> None:
        self.p.goto(f"http://127.0.0.1:{port}/")
        self.p.get_by_role("button", name="Check", exact=True).wait_for(timeout=120_000)
        self.p.wait_for_timeout(1000)
        # the software-WebGL notice of a GPU-less browser (not an annotator's action: not counted)
        try:
            self.p.locator(".mantine-Notification-closeButton").first.click(timeout=5_000, force=True)
        except Exception:  # noqa: BLE001 -- only a notice; a slow page may have hidden it already
            pass
        box = self.p.locator("canvas").first.bounding_box()
        self.canvas = (box["x"], box["y"], box["width"], box["height"])
        self.t0 = time.perf_counter()

    def to_screen(self, points, view: str, bounds) -> np.ndarray:
        """Canonical-frame points -> pointer positions on the page in the named view ``view``: the page's
        camera is `faom views`' camera (40 deg, same pose) on the canvas; viser casts its pointer ray
        through pixel centre = pointer position (OpenCV pixels of the canvas)."""
        from faom.segment import view_camera
        from reart_data.transforms import apply

        x, y, W, H = self.canvas
        cam = view_camera(view, bounds, int(H))
        uv = cam.intrinsics.project(apply(cam.T_cam_canon, np.asarray(points, float).reshape(-1, 3)))
        return uv + [x + (W - H) / 2, y]


def _shot_dirs(work: Path) -> list[Path]:
    shots = [work / "shots"] + ([Path(os.environ["FAOM_UI_SHOTS"])] if os.environ.get("FAOM_UI_SHOTS") else [])
    for d in shots:
        d.mkdir(parents=True, exist_ok=True)
    return shots


def _angle(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.degrees(np.arccos(min(1.0, abs(a @ b) / np.linalg.norm(a) / np.linalg.norm(b)))))


def test_stapler_through_the_page(server, work, chromium):
    """The README's stapler walkthrough through the page alone, then the package against the CLI's."""
    shots = _shot_dirs(work)
    st1 = work / "st1"
    with chromium.new_context(viewport=VIEWPORT) as ctx:
        pg = Page(ctx.new_page(), shots)
        try:
            pg.open(server)
            pg.shot("0_open")

            # frame: the proposed front was the hinge end
            assert "frame flipped" in pg.click("Flip x")
            assert "view right" in pg.click("right")
            assert "tool Lasso" in pg.click("Lasso")
            # one drag on the model along the README's polygon (pausing at each corner): the page's camera
            # is the 320 px right view scaled by H / 320 = 2
            x, y, W, H = pg.canvas

            def screen(u: float, v: float) -> tuple[float, float]:
                return (x + (W - 1) / 2 + (u - 159.5) * H / 320, y + (H - 1) / 2 + (v - 159.5) * H / 320)

            path = POLYGON[6:] + POLYGON[:6]   # starts at (148, 168): on the model
            msg = pg.drag([screen(u, v) for u, v in path], pause_ms=150, steps=1)   # straight to each corner
            assert "segment: polygon -> link1" in msg, msg
            pg.p.wait_for_timeout(1000)
            pg.shot("1_segmented")
            table = pg.p.locator("table").filter(has_text="semantic").first.inner_text()

            # the hinge: the CLI walkthrough's limits, then the library's proposal
            pg.p.get_by_label("Upper", exact=True).fill("1.2")
            pg.actions += 1
            pg.p.wait_for_timeout(800)
            msg = pg.click("Propose")
            assert "joint joint_link1: revolute base_link -> link1" in msg, msg
            proposed = np.array(json.loads(re.search(r"axis (\[[^\]]+\])", msg).group(1)))
            pg.p.wait_for_timeout(1500)
            pg.shot("2_hinge")

            # play: the arm sweeps rest -> upper -> lower -> rest
            rest = pg.p.screenshot()
            n = pg.settled()
            pg.p.get_by_role("button", name="Play", exact=True).click()
            pg.actions += 1
            peak = 0.0
            slider = pg.p.locator('[role=slider][aria-valuemax="1.2"]').first   # the hinge's, as the page shows it
            for _ in range(200):   # until the arm is half open
                try:
                    peak = max(peak, float(slider.get_attribute("aria-valuenow", timeout=500)))
                except Exception:  # noqa: BLE001 -- redrawn meanwhile
                    pass
                if peak > 0.5:
                    break
                pg.p.wait_for_timeout(20)
            pg.shot("3_play")
            moving = pg.p.screenshot()
            assert "played joint_link1" in pg.wait(n)
            assert peak > 0.5, f"the page's hinge slider went to {peak} while playing"

            msg = pg.click("Check")
            report = pg.p.locator("table").filter(has_text="collides at").first.inner_text()
            assert "joint_link1" in report and "[0, 1.2]" in report, report
            # the README's hinge fails at 1.2 (the arm runs into the base); the table says why when it fails
            assert ("checks FAILED" in msg) == ("FAIL:" in report), (msg, report)
            pg.p.locator("table").filter(has_text="collides at").first.scroll_into_view_if_needed()
            pg.shot("4_check")
            msg = pg.click("Refine")
            assert msg.startswith("✔") and "refine: joint_link1 limits" in msg, msg
            pg.p.locator("table").filter(has_text="before").first.scroll_into_view_if_needed()
            pg.shot("5_refine")
            msg = pg.click("Check")
            assert "all checks passed" in msg, msg
            msg = pg.click("Export")
            assert "export:" in msg and "st1_pkg" in msg, msg
            pg.shot("6_export")
            actions, seconds = pg.actions, time.perf_counter() - pg.t0

            # bad input: a part name the schema refuses -> one line on the page, faom.yaml untouched
            before = (st1 / "faom.yaml").read_bytes()
            pg.fill("New part", "lid/2")
            msg = pg.click("Add part")
            assert msg.startswith("✖") and "parts[2].name" in msg and "slashes" in msg, msg
            assert (st1 / "faom.yaml").read_bytes() == before
            # a second writer: the CLI edits the project; the page refuses to overwrite it, then reloads it
            assert main(["joint", str(st1), "--name", "joint_link1", "--type", "revolute", "--parent", "base_link",
                         "--child", "link1", "--origin", "0 0 0", "--axis", "0 1 0", "--limits", "0 0.3"]) == 0
            by_cli = (st1 / "faom.yaml").read_bytes()
            msg = pg.click("Undo")
            assert msg.startswith("✖") and "changed by another writer" in msg, msg
            assert (st1 / "faom.yaml").read_bytes() == by_cli
            assert "reloaded" in pg.click("Reload")
        finally:
            timings = "; ".join(t.split("\n")[0][:70] for t in pg.said)
    summary = {"actions": actions, "seconds": round(seconds, 1)}
    for d in shots:
        (d / "actions.json").write_text(json.dumps(summary))
    print(f"\nfaom ui stapler walkthrough: {actions} page actions, {seconds:.0f} s (shots in {shots[-1]})")
    print("the page said: " + timings)
    assert actions <= 12

    # the page moved the arm while playing
    import imageio.v3 as iio

    diff = np.abs(iio.imread(rest).astype(float) - iio.imread(moving).astype(float)).mean()
    assert diff > 0.5, f"the page did not change while playing ({diff:.2f})"

    # what the page wrote is what the CLI writes: the same part (faces), a hinge within 2 deg of the CLI's
    cli = Project.load(work / "cli")
    ref = cli.joint("hinge")
    faces_cli = {n: len(m.faces) for n, m in cli.part_meshes().items()}
    pkg = work / "st1_pkg"
    meta = json.loads((pkg / "meta.json").read_text())
    assert meta["link_names"] == ["base_link", "link1"] and meta["joint_types"] == ["revolute"]
    faces_page = {ln: int(re.search(rf"{ln}\s+\w+\s+(\d+)", table).group(1)) for ln in ("base_link", "link1")}
    for ln in faces_page:   # the same cut, to float rounding of the page's camera
        assert abs(faces_page[ln] - faces_cli[ln]) <= 0.001 * faces_cli[ln], (faces_page, faces_cli)
    assert 0.4 < faces_page["link1"] / sum(faces_page.values()) < 0.6

    import pybullet as pb
    import yourdfpy

    yd = yourdfpy.URDF.load(str(pkg / "model.urdf"))
    j = yd.joint_map["joint_link1"]
    assert j.type == "revolute" and j.parent == "base_link" and j.child == "link1"
    axis = np.asarray(j.axis, float)
    turned = _angle(axis, ref.axis)
    print(f"faces page {faces_page} / CLI {faces_cli}; exported hinge {turned:.3f} deg from the CLI walkthrough's")
    assert _angle(proposed, np.array(json.loads((work / "cli_proposed.json").read_text()))) < 2.0, proposed
    # the 2 deg: the lasso is the README's polygon in the same camera, so it cuts the same faces
    # (faom.segment's cut does not depend on the view's pixel size), and propose / refine see the same parts
    assert turned < 2.0, (axis, ref.axis)
    assert 0.0 < j.limit.upper <= 1.2
    for f in ("model.urdf", "meta.json", "meshes/link1/link1.obj", "meshes/base_link/base_link.obj"):
        assert (pkg / f).is_file(), f
    assert list((pkg / "collision").glob("link1_*.obj"))
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(pkg / "model.urdf"), useFixedBase=True, physicsClientId=cid)
        assert pb.getNumJoints(body, physicsClientId=cid) == 1
        for q in (0.0, 0.5 * j.limit.upper, j.limit.upper):
            yd.update_cfg({"joint_link1": q})
            T = yd.get_transform("link1", "base_link")
            pb.resetJointState(body, 0, q, physicsClientId=cid)
            pos = pb.getLinkState(body, 0, computeForwardKinematics=True, physicsClientId=cid)[4]
            rot = np.reshape(pb.getMatrixFromQuaternion(
                pb.getLinkState(body, 0, computeForwardKinematics=True, physicsClientId=cid)[5]), (3, 3))
            assert np.allclose(T[:3, 3], pos, atol=1e-6) and np.allclose(T[:3, :3], rot, atol=1e-6), q
    finally:
        pb.disconnect(cid)


def _blocks(folder: Path) -> Path:
    """A scan of three separate blocks (a large one, two small cubes beside it), as one OBJ."""
    import trimesh

    def box(extents, centre, subdivisions):
        m = trimesh.creation.box(extents)
        for _ in range(subdivisions):
            m = m.subdivide()
        return m.apply_translation(centre)

    folder.mkdir(parents=True, exist_ok=True)
    obj = folder / "blocks.obj"
    trimesh.util.concatenate([box((0.06, 0.04, 0.02), (-0.01, 0, 0.01), 5),
                              box((0.02, 0.02, 0.02), (0.045, 0.012, 0.01), 1),
                              box((0.016, 0.016, 0.016), (0.045, -0.018, 0.008), 1)]).export(obj)
    return obj


def _inside_area(mesh, origin, normal) -> float:
    """Area of ``mesh`` on the positive side of a plane, cut by trimesh (not by faom)."""
    import trimesh

    cut = trimesh.intersections.slice_mesh_plane(mesh, np.asarray(normal, float), np.asarray(origin, float))
    return float(cut.area) if cut is not None and len(cut.faces) else 0.0


def test_tools_through_the_page(chromium, tmp_path):
    """Rectangle, pick, brush, the plane and box gizmos, the axis gizmo and scrub-to-limit, each done
    with the mouse in the browser on a scan of three separate blocks, each checked in faom.yaml and
    the parts against geometry computed here (trimesh's own cuts, the blocks' own faces)."""
    import trimesh

    assert main(["init", str(_blocks(tmp_path)), "--category", "blocks", "--out", str(tmp_path / "tools")]) == 0
    m = tmp_path / "tools"
    scan = Project.load(m).scan_mesh()          # canonical frame
    bounds = Project.load(m).scan_bounds()
    diag = float(np.linalg.norm(bounds[1] - bounds[0]))
    pieces = sorted(scan.split(only_watertight=False), key=lambda p: -p.area)
    big, cube_b, cube_c = pieces                  # 0.06 block, 0.02 cube, 0.016 cube
    proc, port = _serve(m, tmp_path / "pkg", tmp_path / "ui.log")

    def areas() -> dict[str, float]:
        return Project.load(m).segmentation().areas()

    def last_step() -> dict:
        return Project.load(m).data["segmentation"]["steps"][-1]

    try:
        with chromium.new_context(viewport=VIEWPORT) as ctx:
            pg = Page(ctx.new_page(), _shot_dirs(tmp_path))
            pg.open(port)

            # rectangle around the 0.02 cube in the top view -> part "lid" is that cube, whole
            pg.fill("New part", "lid")
            assert "new part lid" in pg.click("Add part")
            assert "view top" in pg.click("top")
            assert "tool Rectangle" in pg.click("Rectangle")
            uv = pg.to_screen(cube_b.vertices, "top", bounds)
            lo, hi = uv.min(0) - 12, uv.max(0) + 12
            msg = pg.drag([lo, [hi[0], lo[1]], hi])
            assert "segment: polygon -> lid" in msg, msg
            a = areas()
            assert a["lid"] == pytest.approx(cube_b.area, rel=1e-9), (a, cube_b.area)
            assert len(last_step()["points"]) == 4
            # its joint (Save: a new joint through the child's box centre, along y, the form's limits)
            msg = pg.click("Save")
            assert "joint joint_lid: revolute base_link -> lid" in msg, msg
            j = Project.load(m).joint("joint_lid")
            assert j.origin == pytest.approx(cube_b.bounds.mean(axis=0), abs=1e-9)
            assert j.axis == pytest.approx([0, 1, 0])

            # pick: a click on the 0.016 cube -> part "knob" is that cube (a components step)
            pg.fill("New part", "knob")
            assert "new part knob" in pg.click("Add part")
            assert "tool Pick" in pg.click("Pick")
            top_c = cube_c.vertices[cube_c.vertices[:, 2] > cube_c.vertices[:, 2].max() - 1e-9].mean(axis=0)
            n = pg.settled()
            pg.p.mouse.click(*pg.to_screen(top_c, "top", bounds)[0])
            pg.actions += 1
            msg = pg.wait(n)
            assert "segment: components -> knob" in msg, msg
            a = areas()
            assert a["knob"] == pytest.approx(cube_c.area, rel=1e-9) and a["lid"] == pytest.approx(cube_b.area)

            # brush: a stroke across the big block's top -> a labels step with the faces near the stroke
            assert "tool Brush" in pg.click("Brush")
            z_top = big.vertices[:, 2].max()
            c = big.bounds.mean(axis=0)
            ends = np.array([[c[0] - 0.012, c[1], z_top], [c[0] + 0.012, c[1], z_top]])
            stroke = pg.to_screen(ends, "top", bounds)
            msg = pg.drag([stroke[0], stroke[1]])
            assert "brush:" in msg and "-> knob" in msg, msg
            step = last_step()
            assert step["op"] == "labels"
            brushed = np.array([i for i, t in enumerate((m / step["file"]).read_text().split()) if t == "knob"])
            radius = 2.0 / 100 * diag   # the page's default brush: 2 % of the diagonal
            cent = scan.triangles_center[brushed]
            seg = ends[1] - ends[0]
            t = np.clip((cent - ends[0]) @ seg / (seg @ seg), 0, 1)
            dist = np.linalg.norm(cent - (ends[0] + t[:, None] * seg), axis=1)
            assert len(brushed) > 10 and dist.max() <= radius + 1e-9, (len(brushed), dist.max(), radius)
            near_ends = np.where(np.linalg.norm(scan.triangles_center[:, None] - ends[None], axis=2).min(1)
                                 <= 0.9 * radius)[0]
            assert set(near_ends) <= set(brushed.tolist())
            a = areas()
            assert a["knob"] == pytest.approx(cube_c.area + scan.area_faces[brushed].sum(), rel=1e-9)
            pg.shot("7_tools_brush")

            # the plane gizmo: drag its z arrow (on the shaft, past the rotation arcs at 0.65 of its size)
            # up 30 px in the front view, Apply -> a plane step there
            assert "view front" in pg.click("front")
            assert "tool Plane" in pg.click("Plane")
            centre = bounds.mean(axis=0)
            from faom.segment import view_camera
            from reart_data.transforms import apply

            cam = view_camera("front", bounds, int(pg.canvas[3]))
            depth = apply(cam.T_cam_canon, centre[None])[0, 2]
            scale = 0.3 * diag     # the page's gizmo size
            grab = pg.to_screen(centre + [0, 0, 0.9 * scale], "front", bounds)[0]
            pg.drag([grab, grab - [0, 15], grab - [0, 30]], answer=False)
            msg = pg.click("Apply plane / box")
            assert "segment: plane -> knob" in msg, msg
            step = last_step()
            dz = 30 * depth / cam.intrinsics.fy
            assert step["normal"] == pytest.approx([0, 0, 1], abs=1e-6), step
            assert step["origin"][2] - centre[2] == pytest.approx(dz, rel=0.15), (step["origin"], dz)
            sel = Project.load(m).segmentation()
            knob = sel.part_mesh("knob")
            above = knob.triangles_center[:, 2] > step["origin"][2]
            assert knob.area_faces[above].sum() == pytest.approx(_inside_area(scan, step["origin"], [0, 0, 1]),
                                                                 rel=1e-6)

            # the box gizmo: drag its z arrow down 25 px, Apply -> a box step there (size: the page's field)
            assert "tool Box" in pg.click("Box")
            grab = pg.to_screen(centre + [0, 0, 0.9 * scale], "front", bounds)[0]
            pg.drag([grab, grab + [0, 12], grab + [0, 25]], answer=False)
            msg = pg.click("Apply plane / box")
            assert "segment: box -> knob" in msg, msg
            step = last_step()
            assert np.array(step["center"])[:2] == pytest.approx(centre[:2], abs=1e-6), step
            moved = centre[2] - step["center"][2]
            assert moved == pytest.approx(25 * depth / cam.intrinsics.fy, rel=0.15), (step, depth)
            size = np.array(step["size"])
            box_region = scan
            for k in range(3):
                for sgn in (1.0, -1.0):
                    nrm = np.eye(3)[k] * -sgn
                    box_region = trimesh.intersections.slice_mesh_plane(
                        box_region, nrm, np.array(step["center"]) + sgn * np.eye(3)[k] * size[k] / 2)
            knob = Project.load(m).segmentation().part_mesh("knob")
            inside = np.all(np.abs(knob.triangles_center - step["center"]) <= size / 2, axis=1)
            assert knob.area_faces[inside].sum() == pytest.approx(box_region.area, rel=1e-6)

            # the knob's joint (Save), then its axis gizmo: drag the gizmo's arrow along the world's z up
            # 30 px -> the joint's origin moves up, its axis stays
            assert "tool Orbit" in pg.click("Orbit")
            msg = pg.click("Save")
            assert "joint joint_knob: revolute base_link -> knob" in msg, msg
            j0 = Project.load(m).joint("joint_knob")
            assert j0.axis == pytest.approx([0, 1, 0], abs=1e-9)
            depth = apply(cam.T_cam_canon, j0.origin[None])[0, 2]
            grab = pg.to_screen(j0.origin + [0, 0, 0.9 * 0.25 * diag], "front", bounds)[0]
            msg = pg.drag([grab, grab - [0, 15], grab - [0, 30]])
            assert "joint joint_knob" in msg, msg
            j1 = Project.load(m).joint("joint_knob")
            assert j1.axis == pytest.approx(j0.axis, abs=1e-6), j1.axis
            assert j1.origin[2] - j0.origin[2] == pytest.approx(30 * depth / cam.intrinsics.fy, rel=0.15)
            assert j1.origin[:2] == pytest.approx(j0.origin[:2], abs=1e-6)

            # scrub: type 0.3 into the scrub slider's box -> the knob turns; Upper = scrub -> the limit
            before = pg.p.screenshot()
            pg.fill("Scrub", "0.3", press="Enter")
            pg.p.wait_for_timeout(1000)
            pg.shot("8_tools_joint")
            moved_px = np.abs(_png(pg.p.screenshot()) - _png(before)).mean()
            # the knob's Articulate slider follows the scrub (the two agree on the page); the lid's stays
            arts = pg.p.locator(f'[role=slider][aria-valuemax="{round(np.pi / 2, 4)}"]')   # joint_lid, joint_knob
            states = [float(arts.nth(i).get_attribute("aria-valuenow", timeout=5000)) for i in range(arts.count())]
            assert states == pytest.approx([0.0, 0.3], abs=1e-6), states
            msg = pg.click("Upper = scrub")
            assert "joint joint_knob" in msg, msg
            j2 = Project.load(m).joint("joint_knob")
            assert j2.upper == pytest.approx(0.3, abs=1e-9) and j2.lower == pytest.approx(j1.lower)
            assert moved_px > 0.05, f"the scrub did not move the knob on the page ({moved_px:.3f})"
            print(f"\nfaom ui tools: {pg.actions} page actions, {time.perf_counter() - pg.t0:.0f} s")
    finally:
        _stop(proc, m)


def _png(data: bytes) -> np.ndarray:
    import imageio.v3 as iio

    return iio.imread(data).astype(float)


def test_session_undo_redo_and_lock(work):
    """Without a browser: an edit and its undo / redo write exactly the files they should; a stale lock
    is taken over, a live one refused."""
    from faom.ui_state import LOCK_NAME, Session
    from reart_data.errors import InputError

    m = work / "session"
    shutil.copytree(work / "cli", m)
    before = (m / "faom.yaml").read_bytes()
    (m / LOCK_NAME).write_text(json.dumps({"pid": 2 ** 22 + 12345, "host": socket.gethostname()}))  # no such pid
    s = Session(m)
    try:
        with pytest.raises(InputError, match="already open"):
            Session(m)
        s.plane_step("link1", [0.0, 0.0, 0.015], [0.0, 0.0, 1.0])
        after = (m / "faom.yaml").read_bytes()
        assert after != before and Project.load(m).data["segmentation"]["steps"][-1]["op"] == "plane"
        s.undo()
        assert (m / "faom.yaml").read_bytes() == before
        s.redo()
        assert (m / "faom.yaml").read_bytes() == after
        with pytest.raises(InputError, match="selects no faces"):
            s.plane_step("link1", [0.0, 0.0, 1.0], [0.0, 0.0, 1.0])   # above the whole scan
        assert (m / "faom.yaml").read_bytes() == after
        # a brush stroke over the base's front: a labels step over the scan's faces, in its own file
        base = {r.name: r.faces for r in s.part_rows()}
        front = s.part_meshes()["base_link"].vertices
        seed = front[np.argmax(front[:, 0])]
        faces = s.faces_near([seed], 0.005)
        assert 0 < len(faces) < 500
        s.brush_step("link1", faces)
        step = Project.load(m).data["segmentation"]["steps"][-1]
        assert step["op"] == "labels" and (m / step["file"]).is_file()
        assert sum(line != "-" for line in (m / step["file"]).read_text().split()) == len(faces)
        grown = {r.name: r.faces for r in s.part_rows()}
        assert grown["link1"] > base["link1"] and grown["base_link"] < base["base_link"]
        labels = sorted((m / "labels").iterdir())
        with pytest.raises(InputError, match="unknown part"):
            s.brush_step("lid", faces)
        assert sorted((m / "labels").iterdir()) == labels   # nothing left behind
    finally:
        s.close()
    assert not (m / LOCK_NAME).exists()
