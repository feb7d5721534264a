"""Benchmark: `faom ui`'s slider redraw on a 100k-face textured scan (a printed figure; target < 100 ms).

The model is bench/faom.py's: the real stapler_1 scan subdivided to 100 000 faces, its top
segmented by the README's polygon, the stapler's hinge. The page (faom.ui.App) is served
in this process and opened in headless chromium (playwright, Debian's /usr/bin/chromium). A
slider move sends only the moving parts' transforms (no geometry). It is timed three ways, over N
moves between the limits:

- *server*: the slider's callback (the joint states -> every part's transform -> the messages
  to the page); what a move costs the Python side, whatever the browser;
- *frame*: from the move (Python's wall clock) to the second animation frame the page begins after
  it (the page's requestAnimationFrame times on the same wall clock): by then the frame that applied
  the new pose has been drawn; what the annotator waits for the picture to follow (an upper bound);
- *frame interval*: the median time between frames while idle (the renderer's cost alone);
- *round trip* (``--round-trip``): move -> a frame rendered at the new pose and received back
  (viser's ``get_render``, 640x360 JPEG, an extra offscreen render), the figure of earlier stops.

Chromium renders with SwiftShader (software WebGL) unless ``--gl`` says otherwise: ``--gl egl``
tries Mesa's llvmpipe through ANGLE's GL-EGL back end, ``--gl gpu`` leaves chromium its defaults.

    REART_REAL_DATA=../shared/real .venv/bin/python bench/faom_ui.py [--moves 30] [--viewport 1280x720]
        [--gl swiftshader|egl|gpu] [--round-trip] [--chromium PATH]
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
#: In the page: the wall-clock time (ms, the same clock as Python's time.time) of every animation frame.
PAGE_CLOCK = """
window.__frames = [];
(function loop() { window.__frames.push(performance.timeOrigin + performance.now()); requestAnimationFrame(loop); })();
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--moves", type=int, default=30)
    ap.add_argument("--viewport", default="1280x720", help="browser window WxH (default 1280x720)")
    ap.add_argument("--gl", choices=sorted(GL_ARGS), default="swiftshader", help="chromium's WebGL back end")
    ap.add_argument("--round-trip", action="store_true", help="also time viser's get_render after each move")
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    ap.add_argument("--out", help="work folder (default: a temporary one)")
    args = ap.parse_args()
    real = Path(os.environ.get("REART_REAL_DATA", "../shared/real"))
    scan = real / "scans" / "stapler_1" / "textured.obj"
    if not scan.is_file():
        print(f"no real data at {real} (set REART_REAL_DATA)", file=sys.stderr)
        return 2
    from playwright.sync_api import sync_playwright

    from faom.ui import App
    from faom.ui_state import Session

    bf = _bench_faom()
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
            app = App(session, "127.0.0.1", port)
            faces = sum(len(x.faces) for x in session.part_meshes().values())
            print(f"model: {faces} faces in {len(session.part_meshes())} parts; page built in "
                  f"{time.perf_counter() - t0:.2f} s")
            slider = app._sliders["hinge"]
            W, H = (int(x) for x in args.viewport.split("x"))
            with sync_playwright() as pw:
                br = pw.chromium.launch(executable_path=args.chromium, headless=True, args=GL_ARGS[args.gl])
                page = br.new_page(viewport={"width": W, "height": H})
                page.add_init_script(PAGE_CLOCK)
                page.goto(f"http://127.0.0.1:{port}/")
                page.get_by_role("button", name="Check", exact=True).wait_for(timeout=120_000)
                while not app.server.get_clients():
                    time.sleep(0.1)
                client = next(iter(app.server.get_clients().values()))
                client.get_render(360, 640, timeout=120)  # the meshes are in the page
                renderer = page.evaluate("""() => { const c = document.createElement('canvas');
                    const g = c.getContext('webgl2'); const e = g && g.getExtension('WEBGL_debug_renderer_info');
                    return e ? g.getParameter(e.UNMASKED_RENDERER_WEBGL) : 'unknown'; }""")
                time.sleep(2.0)
                idle = np.diff(page.evaluate("window.__frames.slice(-40)"))
                states = np.linspace(0.0, 0.6, args.moves)
                server, frame_ms, trip_ms = [], [], []
                rest = client.get_render(360, 640, timeout=60).astype(float)
                img = rest
                for q in states:
                    wall = time.time() * 1000
                    t = time.perf_counter()
                    slider.value = float(q)
                    server.append(time.perf_counter() - t)
                    # the second frame begun after the move: the frame that applied the pose has been drawn
                    after = f"window.__frames.filter(f => f > {wall})"
                    page.wait_for_function(f"{after}.length >= 2", timeout=120_000)
                    frame_ms.append(page.evaluate(f"{after}[1] - {wall}"))
                    if args.round_trip:
                        img = client.get_render(360, 640, timeout=60)
                        trip_ms.append((time.perf_counter() - t) * 1000)
                if not args.round_trip:
                    img = client.get_render(360, 640, timeout=60)
                moved = float(np.abs(img.astype(float) - rest).mean())
                br.close()
        finally:
            session.close()
    s, f = np.array(server) * 1000, np.array(frame_ms)
    print(f"slider redraw, {args.moves} moves over [0, 0.6] rad on {faces} faces, chromium {W}x{H}, "
          f"--gl {args.gl} ({renderer}):")
    print(f"  server (callback -> part transforms sent): median {np.median(s):.2f} ms, max {s.max():.2f} ms")
    print(f"  frame (move -> the second frame begun after it): median {np.median(f):.1f} ms, "
          f"p90 {np.percentile(f, 90):.1f} ms (target < 100 ms)")
    print(f"  frame interval while idle: median {np.median(idle):.1f} ms ({1000 / np.median(idle):.1f} fps)")
    if trip_ms:
        print(f"  round trip (move -> get_render frame received): median {np.median(trip_ms):.0f} ms")
    print(f"  the last frame differs from the rest frame by {moved:.1f} grey levels on average (the arm moved)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
