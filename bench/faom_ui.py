"""Benchmark: `faom ui`'s slider redraw on a 100k-face textured scan (a printed figure; target < 100 ms).

The model is bench/faom.py's: the real stapler_1 scan subdivided to 100 000 faces, its top
segmented by the README's polygon, the stapler's hinge. The page (faom.ui.App) is served
in this process and opened in headless chromium (playwright, Debian's /usr/bin/chromium). A
slider move is timed two ways, over N moves between the limits:

- *server*: the slider's callback (the joint states -> every part's transform -> the messages
  to the page); what a move costs the Python side, whatever the browser;
- *page*: from the slider move to a frame rendered by the browser at the new pose and received
  back (viser's ``get_render``, 640x360 JPEG), minus nothing: an upper bound of what the
  annotator waits; a baseline ``get_render`` with no move, in the same session, gives the
  render + transfer part alone.

    REART_REAL_DATA=../shared/real .venv/bin/python bench/faom_ui.py [--moves 30] [--chromium PATH]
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


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--moves", type=int, default=30)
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
            with sync_playwright() as pw:
                br = pw.chromium.launch(executable_path=args.chromium, headless=True,
                                        args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader"])
                page = br.new_page(viewport={"width": 1280, "height": 720})
                page.goto(f"http://127.0.0.1:{port}/")
                page.get_by_role("button", name="Check", exact=True).wait_for(timeout=120_000)
                while not app.server.get_clients():
                    time.sleep(0.1)
                client = next(iter(app.server.get_clients().values()))
                client.get_render(360, 640, timeout=120)  # the meshes are in the page
                states = np.linspace(0.0, 0.6, args.moves)
                server, page_ms, base_ms = [], [], []
                rest = client.get_render(360, 640, timeout=60).astype(float)
                for q in states:
                    t = time.perf_counter()
                    slider.value = float(q)
                    server.append(time.perf_counter() - t)
                    img = client.get_render(360, 640, timeout=60)
                    page_ms.append(time.perf_counter() - t)
                    t = time.perf_counter()
                    client.get_render(360, 640, timeout=60)
                    base_ms.append(time.perf_counter() - t)
                moved = float(np.abs(img.astype(float) - rest).mean())
                br.close()
        finally:
            session.close()
    s, p, b = (np.array(x) * 1000 for x in (server, page_ms, base_ms))
    print(f"slider redraw, {args.moves} moves over [0, 0.6] rad on {faces} faces:")
    print(f"  server (callback -> part transforms sent): median {np.median(s):.2f} ms, max {s.max():.2f} ms")
    print(f"  page (move -> browser frame at the new pose received): median {np.median(p):.1f} ms, "
          f"p90 {np.percentile(p, 90):.1f} ms (target < 100 ms)")
    print(f"  baseline render + transfer, no move: median {np.median(b):.1f} ms; ratio page / baseline "
          f"{np.median(p) / np.median(b):.2f}")
    print(f"  the last frame differs from the rest frame by {moved:.1f} grey levels on average (the arm moved)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
