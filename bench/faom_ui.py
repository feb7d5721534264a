"""Benchmark: `faom ui`'s slider redraw on a 100k-face textured scan, drawn whole and decimated (target < 100 ms).

The model is bench/faom.py's: the real stapler_1 scan subdivided to 100 000 faces, its top
segmented by the README's polygon, the stapler's hinge. The page (faom.ui.App) is served in this
process and opened in headless chromium (playwright, Debian's /usr/bin/chromium). A slider move
sends only the parts' transforms (no geometry). In one run, one page, every setting is measured in
turn, in ``--rounds`` interleaved rounds (a change of the machine's load falls on all alike): each
``--display`` (``full``: every face, textured, the page's "Full mesh"; N: the page's display
meshes, at most N faces in all, faom.ui_display) in each ``--viewport`` (the browser's window) and
``--lights``. Per move:

- *server*: the slider's callback (the joint states -> every part's transform -> the messages
  to the page); what a move costs the Python side, whatever the browser;
- *move -> drawn*: from the move (Python's wall clock) to the end of the first frame the page
  draws after the move's message reached it, its WebGL commands finished (a 1-pixel
  ``readPixels`` after the frame waits for them); each move starts from an idle page (no frame
  drawn for 300 ms). The page's clock (performance.timeOrigin + now) is the same wall clock.
  This is what the annotator waits for the picture to follow;
- *frame*: the draw alone (the frame's first ``clear`` -> its commands finished).

Chromium's WebGL is Mesa's llvmpipe through ANGLE's GL-EGL back end, as in the tests (``--gl``:
``swiftshader``, or ``gpu``: chromium's defaults, for a machine with a GPU). ``--dpr R`` opens the
page as ``http://HOST:PORT/?fixedDpr=R`` (viser's client draws R canvas pixels per CSS pixel; a
list: one page load per ratio and round);
``--gl-attrs`` forces WebGL context attributes, to see what the client's own choices cost.

    REART_REAL_DATA=../shared/real .venv/bin/python bench/faom_ui.py [--moves 8] [--rounds 2]
        [--display full,20000,1000] [--viewport 1280x720,640x360] [--lights page,shadows,off]
        [--dpr adaptive,0.5] [--gl egl|swiftshader|gpu] [--gl-attrs JSON] [--chromium PATH]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import socket
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _bench_faom():
    spec = importlib.util.spec_from_file_location("bench_faom", ROOT / "bench" / "faom.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


GL_ARGS = {"swiftshader": ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
           "egl": ["--use-angle=gl-egl", "--ozone-platform=headless", "--ignore-gpu-blocklist"],
           "gpu": ["--ignore-gpu-blocklist"]}
#: In the page, on the wall clock (ms, as Python's time.time() * 1000): when each message from the
#: server reached the page's main thread (viser's websocket runs in a Worker), and every frame
#: drawn: [its first clear, its WebGL commands finished (readPixels after the frame's task)].
PAGE_PROBE = """
(() => {
  const now = () => performance.timeOrigin + performance.now();
  window.__msgs = []; window.__draws = [];
  const W = window.Worker;
  window.Worker = function (...a) {
    const w = new W(...a);
    w.addEventListener('message', () => window.__msgs.push(now()));
    return w;
  };
  window.Worker.prototype = W.prototype;
  const getContext = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function (type, attrs, ...rest) {
    if (window.__glAttrs && /webgl/.test(type)) attrs = Object.assign({}, attrs || {}, window.__glAttrs);
    const gl = getContext.call(this, type, attrs, ...rest);
    if (gl && /webgl/.test(type) && !gl.__probed) {
      gl.__probed = true;
      const clear = gl.clear.bind(gl);
      let start = null;
      gl.clear = (mask) => {
        if (start === null) {
          start = now();
          setTimeout(() => {   // after the frame's task: wait for its commands, then record
            gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, new Uint8Array(4));
            window.__draws.push([start, now()]);
            start = null;
          }, 0);
        }
        return clear(mask);
      };
    }
    return gl;
  };
})();
"""


#: The page's WebGL renderer, as the browser names it.
RENDERER = """() => { const c = document.createElement('canvas'); const g = c.getContext('webgl2');
    const e = g && g.getExtension('WEBGL_debug_renderer_info');
    return e ? g.getParameter(e.UNMASKED_RENDERER_WEBGL) : 'unknown'; }"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _idle(page, quiet_ms: float = 300.0, timeout_s: float = 60.0) -> None:
    """Wait until the page has drawn no frame for ``quiet_ms``."""
    t = time.time()
    while time.time() - t < timeout_s:
        last = page.evaluate("window.__draws.length ? window.__draws[window.__draws.length - 1][1] : 0")
        if time.time() * 1000 - last > quiet_ms:
            return
        time.sleep(0.05)


def _move(page, slider, q: float) -> tuple[float, float, float]:
    """One slider move from an idle page: (server ms, move -> drawn ms, frame ms)."""
    assert abs(slider.value - q) > 1e-9, "a move to where the slider is sends nothing"
    _idle(page)
    wall = time.time() * 1000
    t = time.perf_counter()
    slider.value = float(q)
    server = (time.perf_counter() - t) * 1000
    first = f"(window.__msgs.find(m => m > {wall}) || Infinity)"
    drawn = f"window.__draws.find(d => d[0] >= {first})"
    page.wait_for_function(f"!!{drawn}", timeout=120_000)
    start, end = page.evaluate(drawn)
    return server, end - wall, end - start


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--moves", type=int, default=8, help="slider moves timed per setting and round (default 8)")
    ap.add_argument("--rounds", type=int, default=2,
                    help="rounds over all the settings, interleaved so that a change of the machine's load "
                         "falls on every setting alike (default 2)")
    ap.add_argument("--display", default="full,20000,1000",
                    help="comma-separated: 'full' or a face budget (default full,20000,1000)")
    ap.add_argument("--viewport", default="1280x720", help="comma-separated browser windows WxH (default 1280x720)")
    ap.add_argument("--lights", default="page",
                    help="comma-separated: page (the page's), shadows (viser's default), off (no default lights)")
    ap.add_argument("--gl", choices=sorted(GL_ARGS), default="egl", help="chromium's WebGL back end (default egl)")
    ap.add_argument("--dpr", default="adaptive",
                    help="comma-separated canvas pixel ratios: adaptive (viser's own) or R (the page opened as "
                         "?fixedDpr=R, one page load per ratio and round; default adaptive)")
    ap.add_argument("--gl-attrs", help="WebGL context attributes forced on the page (JSON), e.g. "
                    "'{\"antialias\": false}': what the page's own choice costs")
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    ap.add_argument("--out", help="work folder (default: a temporary one)")
    args = ap.parse_args()
    real = Path(os.environ.get("REART_REAL_DATA", "../shared/real"))
    scan = real / "scans" / "stapler_1" / "textured.obj"
    if not scan.is_file():
        print(f"no real data at {real} (set REART_REAL_DATA)", file=sys.stderr)
        return 2
    displays = [None if d.strip() == "full" else int(d) for d in args.display.split(",")]
    viewports = [tuple(int(x) for x in v.split("x")) for v in args.viewport.split(",")]
    lights = args.lights.split(",")
    dprs = [None if x.strip() == "adaptive" else float(x) for x in args.dpr.split(",")]
    settings = [(v, li, d) for v in viewports for li in lights for d in displays]
    from playwright.sync_api import sync_playwright

    from faom.ui import App
    from faom.ui_state import Session

    bf = _bench_faom()
    res: dict = {(r, *k): [] for r in dprs for k in settings}
    made: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.out or tmp)
        obj = bf.model_100k(scan, work / "scan")
        m = work / "model"
        bf.run(["init", str(obj), "--category", "stapler", "--out", str(m), "--force"])
        bf.run(["frame", str(m), "--flip-x"])
        bf.run(["segment", str(m), "--part", "link1", "--polygon", "right", *bf.TOP_POLYGON, "--view-size", "320"])
        bf.run(["joint", str(m), "--name", "hinge", "--type", "revolute", "--parent", "base_link", "--child",
                "link1", "--origin", "-0.0273 0 -0.002", "--axis", "0 -1 0", "--limits", "0 0.6"])
        session = Session(m)
        try:
            port = free_port()
            t0 = time.perf_counter()
            app = App(session, "127.0.0.1", port, display_faces=displays[0])
            faces = sum(len(x.faces) for x in session.part_meshes().values())
            print(f"model: {faces} faces in {len(session.part_meshes())} parts; page built in "
                  f"{time.perf_counter() - t0:.2f} s")
            slider = app._sliders["hinge"]
            with sync_playwright() as pw:
                br = pw.chromium.launch(executable_path=args.chromium, headless=True, args=GL_ARGS[args.gl])
                def open_page(dpr):
                    page = br.new_page(viewport={"width": viewports[0][0], "height": viewports[0][1]})
                    if args.gl_attrs:
                        page.add_init_script(f"window.__glAttrs = {args.gl_attrs};")
                    page.add_init_script(PAGE_PROBE)
                    page.goto(f"http://127.0.0.1:{port}/" + (f"?fixedDpr={dpr}" if dpr else ""))
                    page.get_by_role("button", name="Check", exact=True).wait_for(timeout=120_000)
                    while not app.server.get_clients():
                        time.sleep(0.1)
                    _move(page, slider, next(warm))   # the page is up and drawn
                    time.sleep(2.0)
                    return page

                warm = iter(np.linspace(0.2, 0.4, args.rounds * len(dprs) * (len(settings) + 1)))
                renderer = None
                for rnd in range(args.rounds):
                    for dpr in dprs:
                        page = open_page(dpr)
                        renderer = renderer or page.evaluate(RENDERER)
                        for key in settings:
                            (W, H), li, d = key
                            page.set_viewport_size({"width": W, "height": H})
                            if li != "page":
                                app.server.scene.configure_default_lights(li == "shadows",
                                                                          cast_shadow=li == "shadows")
                            else:
                                app._lights()
                            t = time.perf_counter()
                            app.display_faces = d
                            app.full_mesh.value = d is None
                            app._draw_parts()        # the meshes of this display, sent to the page
                            made.setdefault(d, (time.perf_counter() - t, app.drawn_faces))
                            _move(page, slider, next(warm))  # once the new meshes reached the page and were drawn
                            time.sleep(1.0)
                            r = [_move(page, slider, q) for q in np.linspace(0.05, 0.6, args.moves)]
                            res[(dpr, *key)] += r
                            print(f"  round {rnd + 1}: pixel ratio {dpr or 'adaptive'}, {W}x{H}, lights {li}, "
                                  f"{'full mesh' if d is None else d}: move -> drawn median "
                                  f"{np.median(np.array(r)[:, 1]):.0f} ms", flush=True)
                        page.close()
                br.close()
        finally:
            session.close()
    print(f"slider redraw, {args.rounds} x {args.moves} moves over [0.05, 0.6] rad per setting on the {faces}-face "
          f"model, chromium --gl {args.gl} ({renderer}){', WebGL ' + args.gl_attrs if args.gl_attrs else ''}; "
          "move -> drawn target < 100 ms:")
    print("| pixel ratio | window | lights | drawn | faces drawn | server, median | move -> drawn, median (p90) "
          "| frame, median |")
    print("|---|---|---|---|---:|---:|---:|---:|")
    for (dpr, (W, H), li, d), r in res.items():
        r = np.array(r)
        print(f"| {dpr or 'adaptive'} | {W}x{H} | {li} | {'full mesh' if d is None else f'decimated to {d}'} | "
              f"{made[d][1]} | {np.median(r[:, 0]):.2f} ms | {np.median(r[:, 1]):.0f} ms "
              f"({np.percentile(r[:, 1], 90):.0f}) | {np.median(r[:, 2]):.0f} ms |")
    for (dpr, (W, H), li, d), r in res.items():
        full = res.get((dpr, (W, H), li, None))
        if d is not None and full:
            ratio = np.median(np.array(full)[:, 1]) / np.median(np.array(r)[:, 1])
            print(f"pixel ratio {dpr or 'adaptive'}, {W}x{H}, lights {li}: decimated to {d} (made in {made[d][0]:.1f} "
                  f"s) draws a move {ratio:.1f}x faster than the full mesh")
    return 0


if __name__ == "__main__":
    sys.exit(main())
