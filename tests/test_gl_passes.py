"""The gl back end's cheaper passes give what the plain passes give, bit for bit.

``render_with_silhouettes`` takes each group's amodal silhouette from the render's own ids where
no other item's screen box reaches and draws the group again (coverage only) over the rest; the
coverage and shadow-map passes use a position-only program. All must equal the plain passes
exactly, hidden, overlapping and truncated groups included.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from reart_data.camera import Intrinsics
from reart_data.render import Light, Renderer, RenderItem, RenderMesh
from reart_data.transforms import axis_angle, make_T

K = Intrinsics(fx=610.0, fy=605.0, cx=322.3, cy=241.7, width=640, height=480)
LIGHTS = (Light((0.2, 0.5, 1.0), (1.0, 0.9, 0.8), 0.8), Light((-0.4, 0.1, 1.0), (0.5, 0.6, 1.0), 0.3))


def _item(mesh: trimesh.Trimesh, T: np.ndarray, inst: int, part: int, colors: bool = False) -> RenderItem:
    lo, hi = mesh.bounds
    d = np.linalg.norm(hi - lo)
    rm = RenderMesh.from_trimesh(mesh)
    if colors:
        rng = np.random.default_rng(inst * 10 + part)
        rm = RenderMesh(rm.vertices, rm.faces, rm.normals, colors=rng.integers(0, 256, (len(rm.vertices), 4)))
    return RenderItem(rm, T, inst, part, make_T(np.eye(3) / d, -(lo + hi) / 2 / d + 0.5))


def _scene() -> tuple[list[RenderItem], list[list[RenderItem]]]:
    """A box whose lid hides part of it, a sphere in front of both, an open (two-sided) sheet,
    and a box reaching past the image's left edge; groups per part, per instance and one of
    everything (groups overlap and share items)."""
    base = _item(trimesh.creation.box([0.3, 0.2, 0.12]), make_T(axis_angle([1, 0, 0], -2.1), [0.02, 0.03, 0.9]), 1, 1)
    lid = _item(trimesh.creation.box([0.3, 0.2, 0.02]), make_T(axis_angle([1, 0.2, 0], -1.6), [0.0, -0.02, 0.85]),
                1, 2, colors=True)
    ball = _item(trimesh.creation.icosphere(subdivisions=3, radius=0.06), make_T(t=[0.05, 0.0, 0.7]), 2, 1)
    sheet = trimesh.Trimesh([[0, 0, 0], [0.2, 0, 0], [0.2, 0.15, 0], [0, 0.15, 0]], [[0, 1, 2], [0, 2, 3]],
                            process=False)
    open_sheet = _item(sheet, make_T(axis_angle([0, 1, 0], 1.2), [-0.1, 0.05, 0.95]), 3, 1)
    cut = _item(trimesh.creation.box([0.2, 0.1, 0.1]), make_T(axis_angle([0, 0, 1], 0.4), [-0.62, 0.1, 1.0]), 4, 1)
    items = [base, lid, ball, open_sheet, cut]
    groups = [[base], [lid], [ball], [open_sheet], [cut], [base, lid], items]
    return items, groups


def _same_render(a, b) -> None:
    for name in ("rgb", "depth", "instance_id", "part_id", "nocs"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name


def _same_silhouettes(a, b) -> None:
    assert len(a) == len(b)
    for s, t in zip(a, b, strict=True):
        assert np.array_equal(s.mask, t.mask)
        assert (s.box, s.truncated) == (t.box, t.truncated)


def test_render_with_silhouettes_is_render_and_silhouettes():
    items, groups = _scene()
    with Renderer(K, backend="gl") as r:
        out, sils = r.render_with_silhouettes(items, groups, lights=LIGHTS)
        _same_render(out, r.render(items, lights=LIGHTS))
        _same_silhouettes(sils, r.silhouettes(groups))
        for g, sil in zip(groups, sils, strict=True):  # each: its group drawn alone
            assert np.array_equal(sil.mask, r.render(g).instance_id > 0)
    ball = sils[2].mask
    assert (sils[0].mask & ball).any() and not (out.instance_id[sils[0].mask & ball] == 1).any()  # hidden, kept
    assert sils[4].truncated > 0 and sils[4].box[0] < 0  # past the left edge: counted and boxed outside
    assert np.array_equal(sils[5].mask, sils[0].mask | sils[1].mask)


def test_more_groups_than_one_pass_of_bits():
    """40 overlapping spheres, one group each: the groups past 32 take a second coverage pass."""
    rng = np.random.default_rng(3)
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=0.03)
    items = [_item(sphere, make_T(t=[rng.uniform(-0.2, 0.2), rng.uniform(-0.15, 0.15), rng.uniform(0.6, 0.9)]),
                   k + 1, 1) for k in range(40)]
    groups = [[it] for it in items]
    with Renderer(K, backend="gl") as r:
        out, sils = r.render_with_silhouettes(items, groups, lights=LIGHTS)
        _same_render(out, r.render(items, lights=LIGHTS))
        _same_silhouettes(sils, r.silhouettes(groups))
    assert all(s.mask.any() for s in sils)


def test_groups_the_ids_cannot_tell_apart_are_drawn_alone():
    """A group of items the render did not draw, and one of two items that share their ids: each
    drawn alone over its whole box, the same pixels."""
    items, groups = _scene()
    stranger = _item(trimesh.creation.box([0.1, 0.1, 0.1]), make_T(t=[0.1, -0.1, 0.8]), 9, 1)
    twin = _item(trimesh.creation.box([0.1, 0.1, 0.1]), make_T(t=[0.3, 0.15, 1.2]), 2, 1)  # the ball's ids
    drawn = items + [twin]
    odd = [[items[0]], [stranger], [items[2]], [twin], [items[2], twin]]
    with Renderer(K, backend="gl") as r:
        out, sils = r.render_with_silhouettes(drawn, odd)
        _same_render(out, r.render(drawn))
        _same_silhouettes(sils, r.silhouettes(odd))
        empty, none = r.render_with_silhouettes([], [])
    assert all(s.mask.any() for s in sils) and not (empty.instance_id > 0).any() and none == []


@pytest.mark.parametrize("size", [64, 256])
def test_view_depth_is_the_view_frame_z_at_pixel_centres(size):
    """A tilted plane seen orthographically: every pixel holds the plane's z at its centre (the
    convention of ``render_view_depth``), NaN beyond the plane's edge."""
    e = 0.1
    plane = trimesh.Trimesh([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], [[0, 1, 2], [0, 2, 3]], process=False)
    plane.apply_scale([0.08, 0.2, 1])  # x in [-0.08, 0.08]: the image's outer columns see nothing
    T_view_plane = make_T(axis_angle([0, 1, 0], 0.5), [0, 0, 0.2])
    with Renderer(K, backend="gl") as r:
        z = r.render_view_depth([_item(plane, T_view_plane, 1, 1)], np.eye(4), e, size, 0.0, 0.4)
    c = (np.arange(size) + 0.5) * 2 * e / size - e
    x, y = np.meshgrid(c, c)
    n, p0 = T_view_plane[:3, 2], T_view_plane[:3, 3]
    expected = (n @ p0 - n[0] * x - n[1] * y) / n[2]  # the plane's z above (x, y)
    q = (np.stack([x, y, expected], axis=-1) - p0) @ T_view_plane[:3, :3]  # in the plane's frame
    hit = (np.abs(q[..., 0]) < 0.08 - 3 * 2 * e / size) & (np.abs(q[..., 1]) < 0.2)
    assert hit.mean() > 0.5
    assert np.isfinite(z[hit]).all() and np.abs(z[hit] - expected[hit]).max() < 1e-5
    assert np.isnan(z[:, 0]).all() and np.isnan(z[:, -1]).all()
