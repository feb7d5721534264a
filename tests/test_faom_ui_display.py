"""What `faom ui` draws and how its sliders agree, in process (faom.ui.App on a real viser server, no
browser): the display meshes (faom.ui_display: each part decimated on its own, the full mesh kept
for every edit, made once per geometry, "Full mesh" draws every face); the scrub and the joint's
Articulate slider move together; the texture's colours survive the decimation with the UV seams
closed (the real stapler_1 scan)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from browser import free_port

from faom.cli import main
from faom.project import Project
from faom.ui_display import face_budgets


def _blocks(tmp_path, joint: bool = False):
    """A big block (12k faces) and two small cubes beside it; the faces above z = 0.005 (the canonical
    frame: the box centred) are the part lid."""
    def box(extents, centre, subdivisions):
        m = trimesh.creation.box(extents)
        for _ in range(subdivisions):
            m = m.subdivide()
        return m.apply_translation(centre)

    obj = tmp_path / "blocks.obj"
    trimesh.util.concatenate([box((0.06, 0.04, 0.02), (-0.01, 0, 0.01), 5),
                              box((0.02, 0.02, 0.02), (0.045, 0.012, 0.01), 1),
                              box((0.016, 0.016, 0.016), (0.045, -0.018, 0.008), 1)]).export(obj)
    m = tmp_path / "blocks"
    assert main(["init", str(obj), "--category", "blocks", "--out", str(m), "--frame", "scan"]) == 0
    assert main(["segment", str(m), "--part", "lid", "--semantic", "lid", "--plane", "0 0 0.005 0 0 1"]) == 0
    if joint:
        assert main(["joint", str(m), "--name", "hinge", "--type", "revolute", "--parent", "base_link", "--child",
                     "lid", "--origin", "-0.04 0 0.01", "--axis", "0 -1 0", "--limits", "0 1"]) == 0
    return m


@pytest.fixture
def app_of():
    """``app_of(model, display_faces)``: the page of a project, served on a free port, closed after."""
    from faom.ui import App
    from faom.ui_state import Session

    apps = []

    def make(model, display_faces):
        app = App(Session(model), "127.0.0.1", free_port(), display_faces=display_faces)
        apps.append(app)
        return app

    yield make
    for app in apps:
        app.s.close()
        app.server.stop()


def _distance(points, mesh) -> np.ndarray:
    return np.abs(trimesh.proximity.signed_distance(mesh, points))


def test_parts_are_drawn_decimated_and_edited_whole(tmp_path, app_of):
    m = _blocks(tmp_path)
    full = Project.load(m).part_meshes()
    n_full = sum(len(x.faces) for x in full.values())
    assert n_full > 10_000
    app = app_of(m, 2000)
    budgets = face_budgets({n: len(x.faces) for n, x in full.items()}, 2000)
    assert sum(budgets.values()) == 2000
    drawn = {n: app._display.get(full[n], (0, 0, 0), "part colours", b) for n, b in budgets.items()}
    assert 1900 <= app.drawn_faces <= 2000 and app.drawn_faces == sum(len(d.faces) for d in drawn.values())
    diag = float(np.linalg.norm(np.ptp(np.concatenate([x.vertices for x in full.values()]), axis=0)))
    for n, d in drawn.items():
        # each part decimated on its own: its display mesh lies on the part's surface, over all of it
        assert _distance(d.vertices[:: max(1, len(d.vertices) // 300)], full[n]).max() < 1e-3 * diag, n
        assert np.allclose(d.bounds, full[n].bounds, atol=1e-3 * diag), (n, d.bounds, full[n].bounds)
        assert d.area == pytest.approx(full[n].area, rel=0.01), n
    # every edit and pick uses the full mesh
    assert sum(len(x.faces) for x in app.s.part_meshes().values()) == n_full
    # made once per geometry: a redraw (after a joint edit, check, refine) decimates nothing again
    made = dict(app._display._cache)
    app._draw_parts()
    assert app._display._cache.keys() == made.keys()
    assert all(app._display._cache[k] is made[k] for k in made)
    # a segmentation edit changes the parts: they are decimated again
    app.s.plane_step("lid", [0.0, 0.0, 0.002], [0.0, 0.0, 1.0])
    app._refresh()
    assert len(app._display._cache) == len(made) + 2 and app.drawn_faces <= 2000
    # "Full mesh" draws every face
    app.full_mesh.value = True
    assert app.drawn_faces == sum(len(x.faces) for x in app.s.part_meshes().values())


def test_a_model_within_the_budget_is_drawn_whole(tmp_path, app_of):
    m = _blocks(tmp_path)
    n_full = sum(len(x.faces) for x in Project.load(m).part_meshes().values())
    app = app_of(m, n_full)
    assert app.drawn_faces == n_full and not app._display._cache


def test_scrub_and_articulate_slider_agree(tmp_path, app_of):
    m = _blocks(tmp_path, joint=True)
    app = app_of(m, None)
    assert app.joint_sel.value == "hinge"
    slider, lid = app._sliders["hinge"], app._nodes["lid"]

    def pose_at(q: float) -> np.ndarray:
        return app.s.display_poses(app._model, {"hinge": q})["lid"]

    def drawn() -> np.ndarray:
        import viser.transforms as vtf

        T = np.eye(4)
        T[:3, :3], T[:3, 3] = vtf.SO3(np.asarray(lid.wxyz, float)).as_matrix(), lid.position
        return T

    app.scrub.value = 0.4            # the scrub moves the part and the joint's Articulate slider
    assert slider.value == pytest.approx(0.4) and np.allclose(drawn(), pose_at(0.4), atol=1e-6)
    slider.value = 0.7               # and the Articulate slider (by hand, or Play) moves the scrub
    assert app.scrub.value == pytest.approx(0.7) and np.allclose(drawn(), pose_at(0.7), atol=1e-6)
    app.scrub.value = 1.3            # past the upper limit (finding where the parts meet): the part follows
    assert slider.value == pytest.approx(1.0) and np.allclose(drawn(), pose_at(1.3), atol=1e-6)
    slider.value = 0.2
    assert app.scrub.value == pytest.approx(0.2) and np.allclose(drawn(), pose_at(0.2), atol=1e-6)


def test_texture_colours_survive_with_the_seams_closed(real_data):
    """stapler_1 decimated to 2000 faces: its UV seams (vertices doubled in the textured mesh) stay
    closed, and its area-weighted colour is the texture's over the full mesh."""
    from faom.ui_display import decimate, vertex_colours

    scan = trimesh.load(real_data / "scans" / "stapler_1" / "textured.obj", process=False)
    small = decimate(scan, 2000)
    assert 1900 <= len(small.faces) <= 2000

    def open_edges(mesh) -> int:
        m = mesh.copy()
        m.merge_vertices(merge_tex=True, merge_norm=True)
        e = np.sort(m.edges, axis=1)
        return int((np.unique(e, axis=0, return_counts=True)[1] == 1).sum())

    assert open_edges(scan) == 0 and open_edges(small) == 0

    def mean_colour(mesh, colours) -> np.ndarray:
        w = np.zeros(len(mesh.vertices))
        np.add.at(w, mesh.faces.ravel(), np.repeat(mesh.area_faces / 3, 3))
        return (colours[:, :3].astype(float) * w[:, None]).sum(0) / w.sum()

    ref = mean_colour(scan, vertex_colours(scan))
    got = mean_colour(small, np.asarray(small.visual.vertex_colors))
    assert np.abs(got - ref).max() < 6.0, (got, ref)
    assert np.ptp(np.asarray(small.visual.vertex_colors)[:, :3].astype(float), axis=0).min() > 50  # not one colour
