"""``faom ui MODEL_DIR``: the annotator's tool in the browser, over the same project and library.

Why one module of ~640 lines: one class, :class:`App`, whose methods lay out the page's panels and
wire their callbacks (viser binds widgets to closures); every decision and file edit is in
:mod:`faom.ui_state`.

A local web page served by `viser <https://viser.studio>`_ (its browser client ships in the
wheel: no JavaScript build). Everything the page does is an edit of ``faom.yaml`` that the CLI
could make, through :class:`faom.ui_state.Session` (the same library calls as ``faom segment``,
``joint --propose``, ``check``, ``refine``, ``export``), so the page and the CLI can be used in
turn on one project.

The page (world frame = the project's canonical frame, metres):

- **Model**: the scan, textured (tinted per part), orbit / zoom, the canonical axes; frame
  flip / rotate / re-propose; undo, redo, reload. Drawn through display meshes of at most
  ``display_faces`` faces (:mod:`faom.ui_display`; *Full mesh* draws every face); every edit and
  pick uses the full mesh.
- **Segment**: the part that selected faces go to; named views (``faom views``' cameras); tools:
  *lasso* (drag on the model: a polygon step in the page's view), *rectangle* (drag anywhere),
  *pick* (click a connected piece: a components step), *brush* (drag over the surface: a labels
  step), *plane* and *box* (gizmos, then Apply); the part table (colours, faces, areas).
- **Joints**: name, type, parent, child, limits; *Propose* (``faom joint --propose``); the axis
  gizmo (drag it: the joint's origin and axis); limits from the scrub slider.
- **Articulate**: a slider per movable joint and *Play* (rest -> upper -> lower -> rest).
- **Check / refine / export**: the check table and its findings on the model (red: samples that
  sink into the parent at the worst state; yellow: contact samples that drift off), refine's
  before / after, export to the folder fixed on the command line.

Safe by default: 127.0.0.1 unless ``--host``; the HTTP server serves viser's client files only
(the model reaches the page through the websocket, never as a file path); one ``faom ui`` per
project (:class:`faom.ui_state.ProjectLock`); bad input is one line on the page, nothing written.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import numpy as np

from reart_data.errors import InputError

from .project import JointSpec
from .segment import VIEW_DIRECTIONS
from .ui_display import DISPLAY_FACES, MODES, DisplayMeshes, display_mesh, face_budgets
from .ui_state import Session, camera_from_view, screen_to_pixels, simplify_path

log = logging.getLogger(__name__)

TOOLS = ("Orbit", "Lasso", "Rectangle", "Pick", "Brush", "Plane", "Box")
VIEWS = ("front", "back", "left", "right", "top", "iso")
NEW_JOINT = "(new joint)"
PLAY_SECONDS = 2.0


def _wxyz(R: np.ndarray) -> np.ndarray:
    import viser.transforms as vtf

    return vtf.SO3.from_matrix(np.asarray(R, float)).wxyz


def _rot(wxyz) -> np.ndarray:
    import viser.transforms as vtf

    return vtf.SO3(np.asarray(wxyz, float)).as_matrix()


def _frame_with_z(axis: np.ndarray) -> np.ndarray:
    """A rotation whose third column is ``axis``."""
    z = np.asarray(axis, float) / np.linalg.norm(axis)
    x = np.cross([0.0, 0.0, 1.0], z) if abs(z[2]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


class App:
    """The page of one :class:`Session` (see the module docstring)."""

    def __init__(self, session: Session, host: str = "127.0.0.1", port: int = 8080,
                 display_faces: int | None = DISPLAY_FACES):
        import viser

        self.s = session
        #: faces drawn, all parts together, unless "Full mesh" is ticked (None: always the full mesh);
        #: every edit and pick uses the full mesh whatever is drawn (faom.ui_display)
        self.display_faces = display_faces
        self._display = DisplayMeshes()
        self.server = viser.ViserServer(host=host, port=port, label=f"faom ui: {session.project.name}",
                                        verbose=False)
        self.server.scene.set_up_direction("+z")
        self._busy = threading.Lock()
        self._nodes: dict = {}
        self._drag: dict = {}
        self._q: dict[str, float] = {}
        self._model = None
        self._sliders: dict = {}
        self._syncing = False    # the scrub and a joint's Articulate slider being set to agree
        self._n_actions = 0
        self._said = 0
        self._new_joint = False   # keep the joint form on "(new joint)" (set by Add part, until a joint is saved)
        self._build_gui()
        self._lights()
        self._refresh()
        self.server.scene.on_click()(self._on_scene_click)
        self.server.on_client_connect(lambda client: self._set_view(client, "iso", count=False))

    # ------------------------------------------------------------------------ gui
    def _build_gui(self) -> None:
        gui, p = self.server.gui, self.s.project
        gui.configure_theme(control_width="medium", dark_mode=False)
        gui.add_markdown(f"**faom ui** · {p.name} ({p.template.category}) · `{p.path.name}`")
        self.status = gui.add_markdown("**✔ 0** ready: segment with a tool, then Propose a joint, Play, Check, "
                                       "Refine, Export")
        with gui.add_folder("Model"):
            self.show = gui.add_dropdown("Show", MODES, initial_value=MODES[0])
            self.show.on_update(lambda _: self._draw_parts())
            self.full_mesh = gui.add_checkbox("Full mesh", self.display_faces is None,
                                              hint=f"draw every face (slow without a GPU); otherwise at most "
                                                   f"{self.display_faces or 0} faces are drawn, the full mesh kept for "
                                                   "every edit")
            self.full_mesh.on_update(lambda _: self._draw_parts())
            frame = gui.add_button_group("Frame", ("Flip x", "Turn z 90", "Propose frame"))
            frame.on_click(self._act("frame", lambda e: self.s.edit_frame(
                flip_x=e.target.value == "Flip x", rotate_z_deg=90.0 if e.target.value == "Turn z 90" else 0.0,
                propose=e.target.value == "Propose frame")))
            hist = gui.add_button_group("History", ("Undo", "Redo", "Reload"))
            hist.on_click(self._act("history", lambda e: {"Undo": self.s.undo, "Redo": self.s.redo,
                                                          "Reload": self.s.reload}[e.target.value]()))
        with gui.add_folder("Segment"):
            names = p.part_names
            self.part = gui.add_dropdown("Part", tuple(names), initial_value=names[1] if len(names) > 1 else names[0])
            self.view = gui.add_button_group("View", VIEWS)
            self.view.on_click(lambda e: self._set_view(e.client, e.target.value))
            self._tool = "Orbit"
            gui.add_button_group("Tool", TOOLS).on_click(lambda e: self._tool_changed(e.target.value))
            self.tool_md = gui.add_markdown("tool: **Orbit**")
            self.brush_radius = gui.add_slider("Brush (% diag)", 0.5, 10.0, 0.5, 2.0)
            self.box_size = gui.add_vector3("Box size", (0.02, 0.02, 0.02), step=0.001)
            self.box_size.on_update(lambda _: self._draw_tools())
            self.apply = gui.add_button("Apply plane / box")
            self.apply.on_click(self._act("apply", self._apply_tool))
            self.new_part = gui.add_text("New part", "")
            sems = tuple(sl.semantic for sl in p.template.slots) or ("part",)
            self.new_sem = gui.add_dropdown("Semantic", sems, initial_value=sems[-1])
            gui.add_button("Add part").on_click(self._act("add part", self._add_part))
            self.parts_md = gui.add_markdown("")
        with gui.add_folder("Joints"):
            self.joint_sel = gui.add_dropdown("Joint", (NEW_JOINT,), initial_value=NEW_JOINT)
            self.joint_sel.on_update(lambda _: self._joint_form())
            self.j_name = gui.add_text("Name", "")
            self.j_type = gui.add_dropdown("Type", ("revolute", "prismatic", "continuous", "fixed"),
                                           initial_value="revolute")
            self.j_parent = gui.add_dropdown("Parent", tuple(names), initial_value=names[0])
            self.j_child = gui.add_dropdown("Child", tuple(names), initial_value=names[-1])
            self.j_lower = gui.add_number("Lower", 0.0, step=0.005)
            self.j_upper = gui.add_number("Upper", float(np.round(np.pi / 2, 4)), step=0.005)
            jb = gui.add_button_group("Joint action", ("Propose", "Save", "Remove"))
            jb.on_click(self._act("joint", self._joint_action))
            self.j_gizmo = gui.add_checkbox("Axis gizmo", True)
            self.j_gizmo.on_update(lambda _: self._draw_axis())
            self.scrub = gui.add_slider("Scrub", -np.pi, np.pi, 0.005, 0.0)
            self.scrub.on_update(lambda _: self._scrubbed())
            lim = gui.add_button_group("Set limit", ("Lower = scrub", "Upper = scrub"))
            lim.on_click(self._act("limit", self._limit_from_scrub))
        self.art_folder = gui.add_folder("Articulate")
        with self.art_folder:
            self.play = gui.add_button("Play")
            self.play.on_click(lambda e: self._play())
        with gui.add_folder("Check / refine / export"):
            cb = gui.add_button_group("Verify", ("Check", "Refine", "Export"))
            cb.on_click(self._act("verify", self._verify))
            self.report = gui.add_markdown("")

    def _lights(self) -> None:
        """viser's default lights without their shadow maps: no part casts a shadow, and a browser
        without a GPU would draw the maps for nothing on every frame."""
        self.server.scene.configure_default_lights(True, cast_shadow=False)

    def _say(self, text: str, error: bool = False) -> None:
        """The page's status line: ``✔ N`` / ``✖ N`` (N counts the messages) then the message."""
        self._said += 1
        self.status.content = f"**{'✖' if error else '✔'} {self._said}** " + text.replace("\n", "  \n")
        log.log(logging.WARNING if error else logging.INFO, "%s", text)

    def _act(self, what: str, fn):
        """A GUI callback: run ``fn(event)``; its InputError is shown on the page; redraw after."""

        def cb(event) -> None:
            self._n_actions += 1
            if not self._busy.acquire(blocking=False):
                self._say(f"busy: wait for the current action to finish ({what} ignored)", error=True)
                return
            try:
                self.status.content = f"… {what}"
                t0 = time.perf_counter()
                msg = fn(event)
                self._refresh()
                self._say(f"{msg} ({time.perf_counter() - t0:.1f} s)" if msg else f"{what} done")
            except InputError as err:
                self._say(str(err), error=True)
            except Exception as err:  # a bug must not kill the page; it is logged in full
                log.exception("faom ui: %s failed", what)
                self._say(f"{what} failed: {type(err).__name__}: {err}", error=True)
            finally:
                self._busy.release()

        return cb

    # ------------------------------------------------------------------------ drawing
    def _refresh(self) -> None:
        """Redraw after an edit: parts, part table, joints, sliders, tools."""
        s = self.s
        names = s.part_choices()
        for dd in (self.part, self.j_parent, self.j_child):
            keep = dd.value
            dd.options = tuple(names)
            if keep in names:
                dd.value = keep
        self._model = s.articulated()
        self._q = {k: v for k, v in self._q.items() if self._model and k in self._model.movable_joints}
        rows = s.part_rows()
        total = sum(r.area for r in rows) or 1.0
        lines = ["| | part | semantic | faces | area |", "|---|---|---|---:|---:|"]
        for r in rows:
            lines.append(f"| <span style='color:rgb{r.colour}'>■</span> | {r.name} | {r.semantic} | {r.faces} | "
                         f"{r.area / total * 100:.1f}% |")
        steps = s.steps()
        lines.append("")
        lines.append(f"{len(steps)} step(s): " + "; ".join(f"{i + 1}. {t}" for i, t in enumerate(steps))
                     if steps else "no segmentation step yet")
        self.parts_md.content = "\n".join(lines)
        joints = [j["name"] for j in s.data["joints"]]
        keep = self.joint_sel.value
        self.joint_sel.options = (*joints, NEW_JOINT)
        new_form = keep == NEW_JOINT and self._new_joint   # a part was just added: its joint is next
        self.joint_sel.value = keep if keep in joints or new_form else (joints[-1] if joints else NEW_JOINT)
        self._joint_form()
        self._draw_parts()
        self._build_sliders()
        self._draw_tools()
        self.server.scene.add_frame("/axes", axes_length=0.35 * self._diag(), axes_radius=0.004 * self._diag(),
                                    origin_radius=0.008 * self._diag())

    def _diag(self) -> float:
        b = self.s.bounds()
        return float(np.linalg.norm(b[1] - b[0]))

    def _draw_parts(self) -> None:
        for h in self._nodes.values():
            h.remove()
        self._nodes = {}
        meshes = self.s.part_meshes()
        budget = face_budgets({n: len(m.faces) for n, m in meshes.items()},
                              None if self.full_mesh.value else self.display_faces)
        self.drawn_faces = 0
        for r in self.s.part_rows():
            if r.name not in meshes:
                continue
            shown = self._display.get(meshes[r.name], r.colour, self.show.value, budget[r.name])
            self.drawn_faces += len(shown.faces)
            h = self.server.scene.add_mesh_trimesh(f"/model/{r.name}", shown, cast_shadow=False,
                                                   receive_shadow=False)
            self._nodes[r.name] = h
        self._bind_drag()
        self._pose()

    def _pose(self) -> None:
        """Place every part at the sliders' states (live articulation: transforms only), all in one
        message batch sent at once (not after viser's 1/60 s batching window)."""
        if self._model is None:
            return
        with self.server.atomic():
            for n, T in self.s.display_poses(self._model, self._q).items():
                h = self._nodes.get(n)
                if h is not None:
                    h.position, h.wxyz = T[:3, 3], _wxyz(T[:3, :3])
        self.server.flush()

    def _build_sliders(self) -> None:
        for h in self._sliders.values():
            h.remove()
        self._sliders = {}
        if self._model is None:
            return
        with self.art_folder:
            for j in self.s.project.joints:
                if not j.movable:
                    continue
                lo, hi = j.range()
                q = float(np.clip(self._q.get(j.name, 0.0), lo, hi))
                self._q[j.name] = q
                sl = self.server.gui.add_slider(j.name, lo, hi, max((hi - lo) / 500, 1e-4), q)
                sl.on_update(lambda e, n=j.name: self._slid(n, e.target.value))
                self._sliders[j.name] = sl
        self._scrub_to(self.joint_sel.value)
        self._pose()

    def _slid(self, joint: str, q: float) -> None:
        """A joint's Articulate slider moved (by hand or by Play): the scrub follows when it shows that joint."""
        if self._syncing:
            return
        self._q[joint] = float(q)
        self._scrub_to(joint)
        self._pose()

    def _scrub_to(self, joint: str) -> None:
        """Set the scrub to ``joint``'s state when the joint form shows that joint."""
        if joint != self.joint_sel.value or joint not in self._q:
            return
        self._syncing = True
        try:
            self.scrub.value = float(self._q[joint])
        finally:
            self._syncing = False

    def _play(self) -> None:
        """Sweep every movable joint rest -> upper -> lower -> rest (the paper's animate-to-verify)."""
        self._n_actions += 1
        if self._model is None or not self._sliders:
            self._say("nothing to play: no movable joint (or the joints are invalid)", error=True)
            return
        from .animate import sweep_states

        def run() -> None:
            fps = 30
            for j in self.s.project.joints:
                if j.name not in self._sliders:
                    continue
                lo, hi = j.range()
                for q in sweep_states(j.type, lo, hi, int(PLAY_SECONDS * fps)):
                    self._sliders[j.name].value = float(np.clip(q, lo, hi))
                    time.sleep(1.0 / fps)
                self._sliders[j.name].value = float(np.clip(0.0, lo, hi))  # back at rest
            self._say(f"played {', '.join(self._sliders)}")

        self.status.content = "… playing"
        threading.Thread(target=run, daemon=True).start()

    # ------------------------------------------------------------------------ views and tools
    def _set_view(self, client, name: str, count: bool = True) -> None:
        self._n_actions += count
        cam = self.s.named_view(name)
        T = np.linalg.inv(cam.T_cam_canon)
        up = np.asarray(VIEW_DIRECTIONS[name][1], float)
        with client.atomic():
            client.camera.fov = np.radians(40.0)
            client.camera.up_direction = up
            client.camera.position = T[:3, 3]
            client.camera.look_at = (self.s.project.scan_bounds() if self.s.project.is_scan else
                                     self.s.bounds()).mean(axis=0)
        if count:
            self._say(f"view {name} (the camera of `faom views`)")

    def _tool_changed(self, tool: str) -> None:
        self._n_actions += 1
        self._tool = tool
        self.tool_md.content = f"tool: **{tool}**"
        self.server.scene.remove_rect_select_callback("all")
        if tool == "Rectangle":
            self.server.scene.on_rect_select()(self._on_rect)
        self._bind_drag()
        self._draw_tools()
        hints = {"Orbit": "drag to orbit, scroll to zoom", "Lasso": "drag on the model around the faces",
                 "Rectangle": "drag a rectangle (it selects through the model)", "Pick": "click a piece",
                 "Brush": "drag over the surface", "Plane": "move the plane gizmo, then Apply (faces above it)",
                 "Box": "move the box gizmo, set its size, then Apply"}
        self._say(f"tool {tool}: {hints[tool]} -> part {self.part.value}")

    def _bind_drag(self) -> None:
        for h in self._nodes.values():
            h.remove_drag_callback("all")
            if self._tool in ("Lasso", "Brush"):
                h.on_drag("left")(self._on_drag)

    def _draw_tools(self) -> None:
        sc, tool = self.server.scene, self._tool
        b = self.s.bounds()
        c, d = b.mean(axis=0), self._diag()
        if "plane" not in self._drag:
            self._drag["plane"] = sc.add_transform_controls("/tools/plane", scale=0.3 * d, position=c)
            self._drag["box"] = sc.add_transform_controls("/tools/box", scale=0.3 * d, position=c)
        self._drag["plane"].visible = tool == "Plane"
        self._drag["box"].visible = tool == "Box"
        sc.add_box("/tools/plane/quad", (120, 120, 255), (d, d, 1e-4), opacity=0.35, visible=tool == "Plane",
                   side="double")
        sc.add_box("/tools/box/shape", (255, 80, 80), np.abs(self.box_size.value), wireframe=True,
                   visible=tool == "Box")
        self._draw_axis()

    def _on_scene_click(self, event) -> None:
        if self._tool != "Pick":
            return
        self._act("pick", lambda e: self._pick(e))(event)

    def _pick(self, event) -> str:
        hit = self.s.pick(event.ray_origin, event.ray_direction, self._display_poses())
        if hit is None:
            raise InputError("the click hit no part of the model")
        _, part, _, rest = hit
        return self.s.component_step(self.part.value, rest, within=part)

    def _display_poses(self):
        return None if self._model is None else self.s.display_poses(self._model, self._q)

    def _on_rect(self, event) -> None:
        cam = event.client.camera
        W, H = cam.image_width, cam.image_height
        (x0, y0), (x1, y1) = event.screen_min, event.screen_max
        corners = screen_to_pixels([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], W, H)
        camera = camera_from_view(W, H, cam.fov, self._T_canon_cam(cam))
        self._act("rectangle", lambda e: self.s.polygon_step(self.part.value, corners, camera))(event)

    @staticmethod
    def _T_canon_cam(cam) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = _rot(cam.wxyz), cam.position
        return T

    def _on_drag(self, event) -> None:
        cam = event.client.camera
        st = self._drag.setdefault("stroke", {})
        if event.phase == "start":
            st.clear()
            W, H = cam.image_width, cam.image_height
            # viser's end_screen_pos is (pointer + 0.5) / size, but start_screen_pos is the grab point
            # projected by the browser's ray (pointer / size): put both in the pointer's convention,
            # so the lasso's first corner is where the others would be (half a pixel off otherwise)
            start = np.asarray(event.start_screen_pos, float) + 0.5 / np.array([W, H])
            st.update(W=W, H=H, fov=cam.fov, T=self._T_canon_cam(cam), screen=[start, event.end_screen_pos])
        elif st:
            st["screen"].append(event.end_screen_pos)
        if event.phase != "end" or not st:
            return
        screen, W, H, T = np.asarray(st.pop("screen"), float), st["W"], st["H"], st["T"]
        if self._tool == "Lasso":
            uv = simplify_path(screen_to_pixels(screen, W, H))
            camera = camera_from_view(W, H, st["fov"], T)
            self._act("lasso", lambda e: self.s.polygon_step(self.part.value, uv, camera))(event)
        elif self._tool == "Brush":
            self._act("brush", lambda e: self._brush(screen, W, H, st["fov"], T))(event)
        st.clear()

    def _brush(self, screen, W, H, fov, T) -> str:
        f = (H / 2) / np.tan(fov / 2)
        uv = screen_to_pixels(screen, W, H)
        rays = np.stack([(uv[:, 0] - (W - 1) / 2) / f, (uv[:, 1] - (H - 1) / 2) / f, np.ones(len(uv))], axis=1)
        rays = rays @ T[:3, :3].T
        pts = []
        poses = self._display_poses()
        for r in rays:
            hit = self.s.pick(T[:3, 3], r / np.linalg.norm(r), poses)
            if hit is not None:
                pts.append(hit[3])
        if not pts:
            raise InputError("the brush stroke touched no part of the model")
        faces = self.s.faces_near(pts, self.brush_radius.value / 100 * self._diag())
        return self.s.brush_step(self.part.value, faces)

    def _add_part(self, _event) -> str:
        """A new part, chosen at once as the part to segment and as the child of a new joint."""
        name = self.new_part.value.strip()
        msg = self.s.add_part(name, self.new_sem.value)
        for dd in (self.part, self.j_child):
            dd.options = tuple(self.s.part_choices())
            dd.value = name
        self.joint_sel.value = NEW_JOINT
        self._new_joint = True
        return msg

    def _apply_tool(self, _event) -> str:
        tool = self._tool
        if tool == "Plane":
            g = self._drag["plane"]
            return self.s.plane_step(self.part.value, g.position, _rot(g.wxyz)[:, 2])
        if tool == "Box":
            g = self._drag["box"]
            return self.s.box_step(self.part.value, g.position, self.box_size.value, _rot(g.wxyz))
        raise InputError(f"Apply places the plane or box; the tool is {tool} (choose Plane or Box)")

    # ------------------------------------------------------------------------ joints
    def _joint_form(self) -> None:
        p = self.s.project
        name = self.joint_sel.value
        if name != NEW_JOINT:
            j = p.joint(name)
            self.j_name.value, self.j_type.value = j.name, j.type
            self.j_parent.value, self.j_child.value = j.parent, j.child
            if j.lower is not None:
                self.j_lower.value, self.j_upper.value = float(j.lower), float(j.upper)
        else:
            child = self.j_child.value
            self.j_name.value = f"joint_{child}"
            slot = next((sl for sl in p.template.slots if sl.matches(p.semantics.get(child, ""))), None)
            if slot is not None and slot.joint:
                self.j_type.value = slot.joint[0]
        self._scrub_to(name)
        self._draw_axis()

    def _limits(self):
        lo, hi = float(self.j_lower.value), float(self.j_upper.value)
        return None if self.j_type.value in ("continuous", "fixed") else (lo, hi)

    def _joint_action(self, event) -> str:
        what = event.target.value
        self._new_joint = False
        name = self.j_name.value.strip() or f"joint_{self.j_child.value}"
        if what == "Propose":
            msg, notes = self.s.propose_joint(name, self.j_type.value, self.j_parent.value, self.j_child.value,
                                              self._limits())
            self.joint_sel.options = (*[j["name"] for j in self.s.data["joints"]], NEW_JOINT)
            self.joint_sel.value = name
            j = self.s.project.joint(name)
            return f"{msg}: axis {np.round(j.axis, 4).tolist()} through {np.round(j.origin, 4).tolist()}"
        if what == "Remove":
            if self.joint_sel.value == NEW_JOINT:
                raise InputError("choose a joint to remove")
            return self.s.remove_joint(self.joint_sel.value)
        lim = self._limits()
        if self.joint_sel.value != NEW_JOINT:
            j = self.s.project.joint(self.joint_sel.value)
            origin, axis = j.origin, j.axis
        else:
            b = self.s.part_meshes()[self.j_child.value].bounds
            origin, axis = b.mean(axis=0), np.array([0.0, 1.0, 0.0])
        spec = JointSpec(name, self.j_type.value, self.j_parent.value, self.j_child.value, origin, axis,
                         None if lim is None else lim[0], None if lim is None else lim[1])
        msg = self.s.set_joint(spec)
        self.joint_sel.options = (*[j["name"] for j in self.s.data["joints"]], NEW_JOINT)
        self.joint_sel.value = name
        return msg

    def _draw_axis(self) -> None:
        sc = self.server.scene
        name = self.joint_sel.value
        if name == NEW_JOINT or not self.j_gizmo.value:
            if "axis" in self._drag:
                self._drag.pop("axis").remove()
            sc.add_line_segments("/joint_axis", np.zeros((1, 2, 3)), (255, 0, 0), visible=False)
            return
        j = self.s.project.joint(name)
        d = self._diag()
        R = _frame_with_z(j.axis)
        if "axis" not in self._drag:
            g = sc.add_transform_controls("/tools/axis", scale=0.25 * d)
            g.on_update(lambda e: self._axis_dragged(e))
            self._drag["axis"] = g
        g = self._drag["axis"]
        g.position, g.wxyz = j.origin, _wxyz(R)
        seg = np.array([[[0, 0, -0.6 * d], [0, 0, 0.6 * d]]])
        sc.add_line_segments("/tools/axis/line", seg, (230, 30, 30), thickness=0.006 * d)

    def _axis_dragged(self, event) -> None:
        if getattr(event, "phase", "end") != "end" or self.joint_sel.value == NEW_JOINT:
            return
        g = self._drag["axis"]

        def move(_e) -> str:
            j = self.s.project.joint(self.joint_sel.value)
            j.origin, j.axis = np.asarray(g.position, float), _rot(g.wxyz)[:, 2]
            return self.s.set_joint(j)

        self._act("axis", move)(event)

    def _scrubbed(self) -> None:
        """The scrub moved: the joint form's joint goes there, and its Articulate slider with it (held at
        the slider's end while the scrub is past the joint's limits, which scrubbing is for)."""
        name = self.joint_sel.value
        if self._syncing or self._model is None or name not in self._sliders:
            return
        q = float(self.scrub.value)
        sl = self._sliders[name]
        self._syncing = True
        try:
            sl.value = float(np.clip(q, sl.min, sl.max))
        finally:
            self._syncing = False
        self._q[name] = q
        self._pose()

    def _limit_from_scrub(self, event) -> str:
        name = self.joint_sel.value
        if name == NEW_JOINT:
            raise InputError("choose a joint first")
        j = self.s.project.joint(name)
        if j.type not in ("revolute", "prismatic"):
            raise InputError(f"a {j.type} joint has no limits")
        q = float(self.scrub.value)
        if event.target.value.startswith("Lower"):
            j.lower = q
        else:
            j.upper = q
        return self.s.set_joint(j)

    # ------------------------------------------------------------------------ verify
    def _verify(self, event) -> str:
        what = event.target.value
        if what == "Check":
            rep = self.s.check()
            rows = []   # one two-column table per joint: it fits the panel's width
            for j in rep.joints:
                rng = "-" if j.lower is None else f"[{j.lower:.3g}, {j.upper:.3g}]"
                col = ", ".join(f"{v:.3g}" for v in (j.collide_lower, j.collide_upper) if v is not None) or "-"
                res = "ok" if j.ok else "FAIL: " + "; ".join(j.failures)
                rows += [f"| joint | {j.joint} |", "|---|---|", f"| range | {rng} |",
                         f"| pen / gap (% diag) | {j.pen / rep.diag * 100:.2f} / {j.gap / rep.diag * 100:.2f} |",
                         f"| collides at | {col} |", f"| result | {res} |", ""]
            rows += [f"model: FAIL: {f}" for f in rep.model_failures]
            self.report.content = "**check**\n\n" + "\n".join(rows)
            self._draw_findings(rep)
            return "check: all checks passed" if rep.ok else "check: checks FAILED (see the table and the model)"
        if what == "Refine":
            res = self.s.refine()
            u = "m" if self.s.project.units == "m" else "u"
            rows = []
            for r in res:
                rows += [f"| joint | {r.joint} |", "|---|---|",
                         f"| pen before → after | {r.pen_before:.3g} → {r.pen_after:.3g} {u} |",
                         f"| gap before → after | {r.gap_before:.3g} → {r.gap_after:.3g} {u} |",
                         f"| line moved / turned | {r.moved:.3g} {u} / {r.turned_deg:.2f}° |",
                         f"| limits | [{r.before.lower:.3g}, {r.before.upper:.3g}] → [{r.after.lower:.3g}, "
                         f"{r.after.upper:.3g}] |", ""]
            self.report.content = "**refine** (written to faom.yaml)\n\n" + "\n".join(rows)
            self._draw_findings(None)
            return "refine: " + ", ".join(f"{r.joint} limits [{r.after.lower:.3g}, {r.after.upper:.3g}]" for r in res)
        rep = self.s.export()
        files = sorted(str(f.relative_to(rep.path)) for f in Path(rep.path).rglob("*") if f.is_file())
        self.report.content = (f"**export** `{rep.path}`: {len(files)} files (model.urdf, meta.json, meshes, "
                               f"collision); links {', '.join(f'{k}→{v}' for k, v in rep.links.items())}; reloaded "
                               f"with reart_data, yourdfpy and pybullet: kinematics agree to {rep.roundtrip_error:.1e}")
        return f"export: {rep.path}"

    def _draw_findings(self, rep) -> None:
        sc = self.server.scene
        for n in self.s.project.part_names:
            sc.remove_by_name(f"/model/{n}/pen")
            sc.remove_by_name(f"/model/{n}/gap")
        if rep is None:
            return
        size = 0.006 * self._diag()
        for j in rep.joints:
            if j.ok or j.lower is None:
                continue
            spec = self.s.project.joint(j.joint)
            f = self.s.findings(j.joint)
            if len(f["pen"]):
                sc.add_point_cloud(f"/model/{spec.child}/pen", f["pen"], (230, 20, 20), point_size=size)
            if len(f["gap"]):
                sc.add_point_cloud(f"/model/{spec.child}/gap", f["gap"], (250, 200, 0), point_size=size)

    # ------------------------------------------------------------------------ run
    def serve_forever(self) -> None:
        while True:
            time.sleep(1.0)


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def serve(model_dir: str | Path, host: str = "127.0.0.1", port: int = 8080, export_dir: str | Path | None = None,
          ready=None, display_faces: int | None = DISPLAY_FACES) -> None:
    """Open the project (taking its lock), serve the page until interrupted, release the lock.
    ``display_faces``: the faces drawn (see :class:`App`; None or 0: the full mesh)."""
    import signal

    if display_faces is not None and display_faces < 0:
        raise InputError(f"--display-faces must be 0 (draw the full mesh) or a number of faces, got {display_faces}")
    if threading.current_thread() is threading.main_thread():  # SIGTERM ends it like Ctrl-C: the lock goes
        signal.signal(signal.SIGTERM, _interrupt)
    session = Session(model_dir, export_dir=export_dir, lock_info={"port": port})
    app = None
    try:
        app = App(session, host, port, display_faces=display_faces or None)
        if session.lock is not None:
            session.lock.update(port=app.server.get_port())
        if ready is not None:
            ready(app)
        app.serve_forever()
    finally:
        session.close()  # first: the project is free even while a library call finishes in a worker
        if app is not None:
            app.server.stop()


__all__ = ["App", "display_mesh", "serve"]
