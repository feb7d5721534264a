"""``reart-data click-pairs``: click the first frame's pairs in the browser, see the fit, save them.

A local page served by `viser <https://viser.studio>`_ (its browser client ships in the wheel, as
for ``faom ui``). The page's world frame is the frame's camera frame (OpenCV: x right, y down, z
forward; metres), and its camera starts at the real camera with the real vertical field of view,
so the **Frame** view shows the frame's coloured point cloud as the image. The **Model** view shows
the model alone, placed in front of the same camera (from its -y side, above: orbit to see other
sides). A click in the Frame view picks a pixel (the cloud point nearest the click's ray); a click
in the Model view picks a point on the model (the first mesh hit). The n-th pixel and the n-th model
point make pair n, in whatever order they are clicked (all model points first, then all pixels, is
fine); **Fit** runs exactly what ``label-sequence`` runs on its first frame (coarse pose,
ICP over base pose and joints, the quality) and overlays the coarse pose (wireframe) and the fit
on the cloud with its residual, inlier share and verdict; **Save** writes the pairs as a click file
(:mod:`.clicks`, atomically) to the path fixed on the command line.

Safe by default: 127.0.0.1 unless ``--host``; the page names no file: the frame, the model and the
output path come from the command line, and the HTTP server serves viser's client files only.

:class:`ClickSession` holds every decision (picking, pairs, fit, save) without a browser;
:class:`ClickPage` lays out the page and wires its callbacks to it.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from ..errors import InputError
from ..frame import RGBDFrame
from ..model import ArticulatedModel
from ..transforms import apply, invert, make_T
from .clicks import save_clicks
from .fit import FitResult, FitSettings, ModelFitter, coarse_pose
from .propagate import Correction, SequenceLabeller

log = logging.getLogger(__name__)

PART_COLOURS = ((80, 160, 255), (255, 150, 60), (120, 210, 120), (220, 110, 220), (240, 220, 80), (90, 220, 220))
CLOUD_STEP = 2          # the page shows every 2nd pixel of the frame (picking uses all of them)
PICK_PX = 2.0           # a frame click takes a point within this many pixels of its ray
#: The Model view's named directions (model frame, z up): where the page's camera sees the model from.
MODEL_VIEWS = {"front": (0.0, -1.0, 0.6), "back": (0.0, 1.0, 0.6), "left": (-1.0, 0.0, 0.6), "right": (1.0, 0.0, 0.6),
               "front-left": (-0.5, -1.0, 0.7), "front-right": (0.5, -1.0, 0.7), "back-left": (-0.5, 1.0, 0.7),
               "back-right": (0.5, 1.0, 0.7), "top": (0.0, -0.4, 1.0)}


@dataclass
class Pair:
    """One click pair: a pixel ``(u, v)`` of the frame, and a point on the model's link ``link`` in
    that link's frame (metres)."""

    pixel: tuple[float, float] | None = None
    link: str | None = None
    p_link: np.ndarray | None = None

    @property
    def complete(self) -> bool:
        return self.pixel is not None and self.link is not None


def vertical_fov(frame: RGBDFrame) -> float:
    """The frame camera's vertical field of view (radians), as the page's camera takes it."""
    K = frame.intrinsics
    return float(2 * np.arctan(K.height / (2 * K.fy)))


def screen_of(p_cam: np.ndarray, fov: float, width: float, height: float) -> np.ndarray:
    """(N, 2) screen positions (pixels of a ``width`` x ``height`` canvas) of page-world points
    seen by the page's start camera (at the origin, looking along +z, y down, vertical ``fov``)."""
    p = np.asarray(p_cam, float).reshape(-1, 3)
    f = (height / 2) / np.tan(fov / 2)
    return np.stack([(width - 1) / 2 + f * p[:, 0] / p[:, 2], (height - 1) / 2 + f * p[:, 1] / p[:, 2]], axis=1)


class ClickSession:
    """The page's state: one frame, one model, the pairs, the last fit (see the module docstring)."""

    def __init__(self, frame: RGBDFrame, model: ArticulatedModel, out: str | Path, m_per_unit: float = 1.0,
                 q: dict[str, float] | None = None, settings: FitSettings | None = None, title: str = ""):
        self.frame = frame
        self.fitter = ModelFitter(model, m_per_unit=m_per_unit, settings=settings)
        self.model = model
        self.q = self.fitter.clip(q or {})
        self.out = Path(out)
        self.title = title or frame.name
        self.pairs: list[Pair] = []
        self.result: tuple[np.ndarray, FitResult] | None = None
        self.result_pairs: int = 0          # the number of pairs the last fit used
        pts = frame.points()
        ok = np.isfinite(pts[..., 2])
        v, u = np.nonzero(ok)
        self._pts, self._uv = pts[v, u].astype(float), np.stack([u, v], axis=1)
        self.moving = self._moving_links()
        self._shown: tuple | None = None
        self.model_view = "front-right"
        self.T_view_model = self.view_pose(self.model_view)

    # ------------------------------------------------------------------------ geometry
    def _moving_links(self) -> set[str]:
        """Links whose pose depends on a joint state (points on them need the states)."""
        out = set()
        for j in self.fitter.joints:
            a = self.fitter.T_model_link(self.fitter.clip({**self.q, j: self.q[j] - 1e-3}))
            b = self.fitter.T_model_link(self.fitter.clip({**self.q, j: self.q[j] + 1e-3}))
            out |= {n for n, T in a.items() if not np.allclose(T, b[n], atol=1e-9)}
        return out

    def view_pose(self, name: str) -> np.ndarray:
        """``T_view_model`` of a named Model view (:data:`MODEL_VIEWS`): the page's camera at the
        origin sees the model's centre from that direction, the model filling about half the view."""
        norm = self.model.object_norm
        s = self.fitter.m_per_unit
        centre, diag = norm.center * s, norm.diagonal * s
        dist = 0.5 * diag / np.tan(vertical_fov(self.frame) / 2) * 1.8
        if name not in MODEL_VIEWS:
            raise InputError(f"no model view {name!r} (views: {', '.join(MODEL_VIEWS)})")
        d = np.array(MODEL_VIEWS[name])
        eye = centre + dist * d / np.linalg.norm(d)
        z = (centre - eye) / np.linalg.norm(centre - eye)
        y = np.array([0.0, 0.0, -1.0]) - z * (-z[2])
        y /= np.linalg.norm(y)
        return invert(make_T(np.stack([np.cross(y, z), y, z], axis=1), eye))

    def view_meshes(self, T_view_model: np.ndarray, q: dict[str, float]) -> dict[str, trimesh.Trimesh]:
        """The model's parts, one mesh each, at states ``q`` placed by ``T_view_model`` (metres)."""
        links = self.fitter.T_model_link(q)
        out = {}
        for link in self.model.parts:
            m = trimesh.util.concatenate([trimesh.Trimesh(mm.vertices, mm.faces, process=False)
                                          for mm in self.model.links[link].meshes])
            out[link] = trimesh.Trimesh(apply(T_view_model @ links[link], m.vertices * self.fitter.m_per_unit),
                                        m.faces, process=False)
        return out

    def pick_pixel(self, origin, direction) -> tuple[int, int] | None:
        """The pixel of the frame's point whose direction from the ray's origin is nearest the ray's
        (within ``PICK_PX`` pixels at its depth; from the start camera: the pixel under the cursor);
        None if the ray passes no point."""
        o, d = np.asarray(origin, float), np.asarray(direction, float)
        d = d / np.linalg.norm(d)
        rel = self._pts - o
        t = rel @ d
        perp = np.linalg.norm(rel - t[:, None] * d, axis=1)
        near = np.flatnonzero((t > 0) & (perp <= PICK_PX * np.maximum(t, 1e-6) / self.frame.intrinsics.fy))
        if not len(near):
            return None
        i = near[np.argmin(perp[near] / t[near])]
        return int(self._uv[i, 0]), int(self._uv[i, 1])

    def pick_model(self, origin, direction) -> tuple[str, np.ndarray] | None:
        """``(link, point in the link's frame, metres)`` of the first model surface a page ray hits
        (the model as the Model view shows it); None if it misses."""
        o, d = np.asarray(origin, float), np.asarray(direction, float)
        key = (self.T_view_model.tobytes(), tuple(sorted(self.q.items())))
        if self._shown is None or self._shown[0] != key:     # the meshes (and their ray index) as shown
            self._shown = (key, self.view_meshes(self.T_view_model, self.q))
        best = None
        for link, mesh in self._shown[1].items():
            locs, _, _ = mesh.ray.intersects_location([o], [d], multiple_hits=False)
            if len(locs):
                t = float(np.linalg.norm(locs[0] - o))
                if best is None or t < best[0]:
                    best = (t, link, locs[0])
        if best is None:
            return None
        _, link, p = best
        T_view_link = self.T_view_model @ self.fitter.T_model_link(self.q)[link]
        return link, apply(invert(T_view_link), p)

    # ------------------------------------------------------------------------ pairs
    def add_pixel(self, uv: tuple[float, float]) -> int:
        """Put a pixel into the first pair without one (or a new pair); returns its number (1-based)."""
        uv = tuple(float(x) for x in uv)
        for i, p in enumerate(self.pairs):
            if p.pixel is None:
                p.pixel = uv
                return i + 1
        self.pairs.append(Pair(pixel=uv))
        return len(self.pairs)

    def add_model_point(self, link: str, p_link: np.ndarray) -> int:
        """Put a model point into the first pair without one (or a new pair); returns its number (1-based)."""
        for i, p in enumerate(self.pairs):
            if p.link is None:
                p.link, p.p_link = link, np.asarray(p_link, float)
                return i + 1
        self.pairs.append(Pair(link=link, p_link=np.asarray(p_link, float)))
        return len(self.pairs)

    def remove_last(self) -> int:
        if not self.pairs:
            raise InputError("no pair to remove")
        self.pairs.pop()
        return len(self.pairs)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
        """``(pixels (N, 2), model points (N, 3), states)`` of the pairs: model-frame points at the
        page's joint states; ``states`` are those states where a point lies on a moving part
        (else empty: the points do not depend on them)."""
        open_ = [i + 1 for i, p in enumerate(self.pairs) if not p.complete]
        if open_:
            side = "pixel" if self.pairs[open_[0] - 1].pixel is None else "model point"
            raise InputError(f"pair {open_[0]} has no {side} yet: click it, or remove the pair")
        if len(self.pairs) < 3:
            raise InputError(f"need at least 3 pairs, have {len(self.pairs)}")
        uv = np.array([p.pixel for p in self.pairs], float)
        xyz = np.array([self.fitter.model_point(p.link, p.p_link, self.q) for p in self.pairs])
        on_moving = any(p.link in self.moving for p in self.pairs)
        return uv, xyz, (dict(self.q) if on_moving else {})

    def fit(self) -> tuple[np.ndarray, FitResult]:
        """The coarse pose and the fit ``label-sequence`` computes on its first frame from these pairs."""
        uv, xyz, states = self.arrays()
        T0 = coarse_pose(self.frame, uv, xyz)
        fit = SequenceLabeller(self.fitter).first_fit(self.frame, Correction(uv, xyz, states))
        self.result, self.result_pairs = (T0, fit), len(self.pairs)
        return T0, fit

    def save(self) -> Path:
        """Write the pairs (and their states) to the output click file, with the fit as a comment."""
        uv, xyz, states = self.arrays()
        comments = [f"reart-data click-pairs: frame {self.title}, model {self.model.name}",
                    "pixel u,v : model-frame point x,y,z (metres); NAME=VALUE: the joint states of the points"]
        if self.result is not None and self.result_pairs == len(self.pairs):
            T0, fit = self.result
            comments.append("fit: " + json.dumps({"T_cam_model": np.round(fit.T_cam_model, 6).tolist(),
                                                  "q": fit.q, **fit.summary()}))
        save_clicks(self.out, uv, xyz, states, comments)
        return self.out


class ClickPage:
    """The page of one :class:`ClickSession` (see the module docstring)."""

    def __init__(self, session: ClickSession, host: str = "127.0.0.1", port: int = 8080):
        import viser

        self.s = session
        self.server = viser.ViserServer(host=host, port=port, label="reart-data click-pairs", verbose=False)
        self.server.scene.set_up_direction("-y")
        self._worker = ThreadPoolExecutor(max_workers=1)    # one thread owns the renderer's GL context
        self._busy = threading.Lock()
        self._said = 0
        self._view = "Frame"
        self._build()
        self.server.scene.on_click()(self._on_click)
        self.server.on_client_connect(lambda client: self._set_camera(client))

    # ------------------------------------------------------------------------ layout
    def _build(self) -> None:
        gui, sc, s = self.server.gui, self.server.scene, self.s
        gui.configure_theme(control_width="medium", dark_mode=False)
        gui.add_markdown(f"**reart-data click-pairs** · {s.title} · model {s.model.name}")
        self.status = gui.add_markdown("")
        self._say("ready: click a point on the model (Model view) and its pixel (Frame view), 3 pairs or more; "
                  "then Fit, Save")
        gui.add_button_group("View", ("Frame", "Model")).on_click(lambda e: self._switch(e.client, e.target.value))
        gui.add_button_group("Model view", tuple(MODEL_VIEWS)).on_click(lambda e: self._model_view(e.client,
                                                                                                   e.target.value))
        gui.add_button_group("Pairs", ("Remove last", "Clear")).on_click(self._act(self._edit_pairs))
        gui.add_button("Fit").on_click(self._act(self._fit))
        gui.add_button("Save").on_click(self._act(self._save))
        with gui.add_folder("Joints (the model's state in the Model view)"):
            for name in s.fitter.joints:
                j = s.model.joints[name]
                lo, hi = (j.lower, j.upper) if j.lower is not None else (-np.pi, np.pi)
                sl = gui.add_slider(name, lo, hi, max((hi - lo) / 500, 1e-4), s.q[name])
                sl.on_update(lambda e, name=name: self._slid(name, e.target.value))
        self.table = gui.add_markdown("")
        self.report = gui.add_markdown("")
        step = CLOUD_STEP
        f = s.frame
        pts = f.points()[::step, ::step].reshape(-1, 3)
        col = f.color[::step, ::step].reshape(-1, 3)
        ok = np.isfinite(pts[:, 2])
        size = 1.5 * step * float(np.median(pts[ok, 2])) / f.intrinsics.fy
        self.cloud = sc.add_point_cloud("/frame/cloud", pts[ok].astype(np.float32), col[ok], point_size=size,
                                        point_shape="square", point_shading="flat")
        self.model_nodes = []
        self._draw_model()
        self._draw_pairs()

    def _draw_model(self) -> None:
        for n in self.model_nodes:
            n.remove()
        s = self.s
        self.model_nodes = [self.server.scene.add_mesh_simple(f"/model/{link}", m.vertices, m.faces,
                                                              color=self._colour(link), visible=self._view == "Model")
                            for link, m in s.view_meshes(s.T_view_model, s.q).items()]

    def _slid(self, name: str, value: float) -> None:
        """A joint slider: the Model view's state (points on moving parts move with them)."""
        self.s.q = self.s.fitter.clip({**self.s.q, name: float(value)})
        self._draw_model()
        self._draw_pairs()

    def _colour(self, link: str) -> tuple[int, int, int]:
        return PART_COLOURS[(self.s.model.part_ids[link] - 1) % len(PART_COLOURS)]

    def _say(self, text: str, error: bool = False) -> None:
        """The status line: ``✔ N`` / ``✖ N`` (N counts the messages), then the message."""
        self._said += 1
        self.status.content = f"**{'✖' if error else '✔'} {self._said}** {text}"
        log.log(logging.WARNING if error else logging.INFO, "%s", text)

    def _act(self, fn):
        """A callback: one at a time; an InputError is a line on the page, nothing changes."""

        def cb(event) -> None:
            if not self._busy.acquire(blocking=False):
                self._say("busy: wait for the current action to finish", error=True)
                return
            try:
                self._say(f"{fn(event)}")
            except InputError as e:
                self._say(str(e), error=True)
            except Exception as e:  # noqa: BLE001 -- the page stays up; the log has the traceback
                log.exception("click-pairs action failed")
                self._say(f"failed: {e}", error=True)
            finally:
                self._busy.release()
                self._draw_pairs()

        return cb

    # ------------------------------------------------------------------------ views and clicks
    def _set_camera(self, client) -> None:
        with client.atomic():
            client.camera.fov = vertical_fov(self.s.frame)
            client.camera.up_direction = (0.0, -1.0, 0.0)
            client.camera.position = (0.0, 0.0, 0.0)
            client.camera.look_at = (0.0, 0.0, 1.0)

    def _switch(self, client, view: str) -> None:
        self._view = view
        self.cloud.visible = view == "Frame"
        for n in self.model_nodes:
            n.visible = view == "Model"
        for n in self._fit_nodes():
            n.visible = view == "Frame"
        self._set_camera(client)
        what = "a pixel" if view == "Frame" else f"a point on the model (seen {self.s.model_view})"
        self._say(f"view {view}: click {what}")
        self._draw_pairs()

    def _model_view(self, client, name: str) -> None:
        self.s.T_view_model, self.s.model_view = self.s.view_pose(name), name
        self._draw_model()
        self._switch(client, "Model")

    def _on_click(self, event) -> None:
        def pick(_e) -> str:
            if self._view == "Frame":
                uv = self.s.pick_pixel(event.ray_origin, event.ray_direction)
                if uv is None:
                    raise InputError("the click hit no point of the frame (a hole in the depth?)")
                n = self.s.add_pixel(uv)
                return f"pair {n}: pixel {uv[0]},{uv[1]}"
            hit = self.s.pick_model(event.ray_origin, event.ray_direction)
            if hit is None:
                raise InputError("the click hit no part of the model")
            n = self.s.add_model_point(*hit)
            p = self.s.fitter.model_point(hit[0], hit[1], self.s.q)
            return f"pair {n}: model point {p[0]:.4f},{p[1]:.4f},{p[2]:.4f} on {hit[0]}"

        self._act(pick)(event)

    def _edit_pairs(self, event) -> str:
        if event.target.value == "Clear":
            self.s.pairs.clear()
            return "pairs cleared"
        return f"removed the last pair ({self.s.remove_last()} left)"

    def _fit(self, _event) -> str:
        self.status.content = "fitting ... (coarse pose, then ICP over base pose and joints)"   # no number yet
        t0 = time.perf_counter()
        T0, fit = self._worker.submit(self.s.fit).result()
        self._draw_fit(T0, fit)
        q = ", ".join(f"{n} {v:.3f}" for n, v in fit.q.items())
        verdict = f"**poor**: {fit.reason}" if fit.poor else "good"
        self.report.content = (f"| fit | |\n|---|---|\n| residual | {fit.residual_mm:.2f} mm |\n"
                               f"| inlier share | {fit.inlier_share:.3f} |\n"
                               f"| hidden | {100 * fit.hidden_share:.0f} % |\n"
                               f"| pixels | {fit.pixels} |\n| joints | {q or '-'} |\n| verdict | {verdict} |")
        return (f"fit: residual {fit.residual_mm:.2f} mm, inlier share {fit.inlier_share:.3f}, "
                f"{'POOR (' + fit.reason + ')' if fit.poor else 'good'}; {time.perf_counter() - t0:.1f} s")

    def _save(self, _event) -> str:
        path = self.s.save()
        stale = "" if self.s.result is not None and self.s.result_pairs == len(self.s.pairs) else " (not fitted)"
        return f"saved {len(self.s.pairs)} pairs to {path.name}{stale}"

    # ------------------------------------------------------------------------ drawing
    def _fit_nodes(self) -> list:
        return getattr(self, "_fit_handles", [])

    def _draw_fit(self, T0: np.ndarray, fit: FitResult) -> None:
        sc, s = self.server.scene, self.s
        for n in self._fit_nodes():
            n.remove()
        handles = []
        for link, m in s.view_meshes(T0, fit.q).items():
            handles.append(sc.add_mesh_simple(f"/fit/coarse/{link}", m.vertices, m.faces, color=(160, 160, 160),
                                              wireframe=True, visible=self._view == "Frame"))
        for link, m in s.view_meshes(fit.T_cam_model, fit.q).items():
            handles.append(sc.add_mesh_simple(f"/fit/icp/{link}", m.vertices, m.faces, color=self._colour(link),
                                              opacity=0.6, visible=self._view == "Frame"))
        self._fit_handles = handles

    def _draw_pairs(self) -> None:
        sc, s = self.server.scene, self.s
        for h in getattr(self, "_pair_handles", []):
            h.remove()
        handles = self._pair_handles = []
        pts = s.frame.points()
        r = 0.006 * max(float(s.model.object_norm.diagonal * s.fitter.m_per_unit) / 0.3, 0.3)
        rows = ["| pair | pixel | model point |", "|---|---|---|"]
        for i, p in enumerate(s.pairs, start=1):
            px = mp = "-"
            if p.pixel is not None:
                u, v = (int(round(c)) for c in p.pixel)
                px = f"{u}, {v}"
                P = pts[v, u]
                if np.isfinite(P).all():
                    handles += [sc.add_icosphere(f"/pairs/px{i}", r, (255, 40, 40), position=P,
                                                 visible=self._view == "Frame"),
                                sc.add_label(f"/pairs/px{i}_label", str(i), position=P, visible=self._view == "Frame")]
            if p.link is not None:
                m = s.fitter.model_point(p.link, p.p_link, s.q)
                mp = f"{m[0]:.3f}, {m[1]:.3f}, {m[2]:.3f} ({p.link})"
                at = apply(s.T_view_model, m)
                seen = self._view == "Model"
                handles += [sc.add_icosphere(f"/pairs/m{i}", r, (255, 40, 40), position=at, visible=seen),
                            sc.add_label(f"/pairs/m{i}_label", str(i), position=at, visible=seen)]
            rows.append(f"| {i} | {px} | {mp} |")
        self.table.content = "\n".join(rows) if s.pairs else "no pairs yet"

    def close(self) -> None:
        self._worker.shutdown(wait=False)
        self.server.stop()


def serve(session: ClickSession, host: str = "127.0.0.1", port: int = 8080, ready=None) -> None:
    """Serve the page until interrupted (Ctrl-C or SIGTERM)."""
    import signal

    def _interrupt(signum, frame) -> None:
        raise KeyboardInterrupt

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _interrupt)
    page = ClickPage(session, host, port)
    try:
        if ready is not None:
            ready(page)
        while True:
            time.sleep(1.0)
    finally:
        page.close()


__all__ = ["ClickPage", "ClickSession", "Pair", "screen_of", "serve", "vertical_fov"]
