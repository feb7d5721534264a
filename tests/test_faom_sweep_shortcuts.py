"""The shortcuts that make faom's sweeps cheap give the figures of the plain definitions, bit for
bit (faom.sweep, faom.refine.ContactCost, faom.joints): the inside vote that stops casting once its
answer is known (and calls points beyond the static box outside uncast), the depths and contact
distances queried only where they count, the attachment cost's states in one query (and a grid
search's line that cannot be its best told so from its farthest states), remembered sweeps, and
the parts' directions measured once per mesh content. On an open soup (a box without its front
face), a closed box and the real dishwasher (an open PartNet soup)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from faom.joints import _dominant_normals, dominant_normals, oriented_bounds
from faom.project import JointSpec, build_model
from faom.refine import ContactCost, RefineOptions
from faom.sweep import INSIDE_VOTE, VOTE_DIRECTIONS, VOTE_FIRST, Sweeper, motion


def _open_box_and_door():
    b = trimesh.creation.box((0.4, 0.4, 0.4))
    body = trimesh.Trimesh(b.vertices, b.faces[b.face_normals[:, 0] < 0.99], process=False)  # no +x face
    door = trimesh.creation.box((0.01, 0.4, 0.4)).apply_translation([0.205, 0.0, 0.0])
    return {"body": body, "door": door}


def _closed_box_and_lid():
    body = trimesh.creation.box((0.3, 0.2, 0.1))
    lid = trimesh.creation.box((0.3, 0.2, 0.01)).apply_translation([0.0, 0.0, 0.055])
    return {"body": body, "lid": lid}


def _sweeper(meshes: dict, origin, axis) -> Sweeper:
    names = list(meshes)
    j = JointSpec("j", "revolute", names[0], names[1], np.asarray(origin, float), np.asarray(axis, float), 0.0, 1.5)
    return Sweeper(build_model(names, [j], meshes, "t", "test"), "j", n_points=2000, meshes=meshes)


@pytest.fixture(params=["open_box", "closed_box", "dishwasher"])
def case(request, real_data):
    if request.param == "open_box":
        return _sweeper(_open_box_and_door(), [0.2, 0.0, -0.2], [0.0, 1.0, 0.0]), ([0.2, 0.0, -0.2], [0.0, 1.0, 0.0])
    if request.param == "closed_box":
        return _sweeper(_closed_box_and_lid(), [-0.15, 0.0, 0.05], [0.0, -1.0, 0.0]), ([-0.15, 0.0, 0.05],
                                                                                       [0.0, -1.0, 0.0])
    from reart_data.model import ArticulatedModel

    m = ArticulatedModel.from_urdf(real_data / "articulated_dev" / "dishwasher_11700" / "mobility.urdf")
    sw = Sweeper(m, "joint_0", n_points=2000)
    j = m.joints["joint_0"]
    T = m.link_poses({n: 0.0 for n in m.movable_joints})[j.parent] @ j.T_parent_joint
    return sw, (T[:3, 3], T[:3, :3] @ j.axis)


def _full_vote(sw: Sweeper, pts: np.ndarray) -> np.ndarray:
    """The plain vote: every ray at every point."""
    return sw._parity(pts, VOTE_DIRECTIONS).mean(axis=1) >= INSIDE_VOTE - 1e-9


def test_the_vote_stops_only_where_its_answer_is_known():
    # 12 odd rays of 15 make a point inside, so 4 even ones make it outside
    assert VOTE_FIRST == 4
    assert all(int((s * VOTE_DIRECTIONS[:, i] > 1e-3).sum()) >= VOTE_FIRST for i in range(3) for s in (1, -1))


def test_inside_and_depth_are_the_full_vote(case):
    sw, _ = case
    rng = np.random.default_rng(0)
    lo, hi = sw.static_mesh.bounds
    pad = 0.2 * (hi - lo)
    pts = np.concatenate([rng.uniform(lo - pad, hi + pad, size=(4000, 3)),   # in and beyond the box
                          sw.points + rng.normal(scale=0.01 * sw.diag, size=sw.points.shape)])  # near the surfaces
    full = _full_vote(sw, pts)
    assert full.any() and not full.all()
    np.testing.assert_array_equal(sw.inside(pts), full)
    dist = sw._dist(sw._static_scene, pts)
    np.testing.assert_array_equal(sw.depth(pts), np.where(full, dist, 0.0))


def test_a_sweep_is_the_plain_definition(case):
    """Penetration depth per state and the contact's drift, measured the plain way (every distance,
    the full vote) along the sweep, are the sweeper's figures; a second call gives the same."""
    sw, (o, a) = case
    a = np.asarray(a, float) / np.linalg.norm(a)
    for origin in (np.asarray(o, float), np.asarray(o, float) + 0.02 * sw.diag * np.cross(a, [0.3, 0.5, 0.8])):
        res = sw.run(origin, a, 0.0, 1.2, "revolute", n_steps=6)
        contact = sw.contact_mask()
        drift = np.zeros(contact.sum())
        for k, q in enumerate(res.states[1:], start=1):
            T = motion("revolute", origin, a, q)
            cur = sw.points @ T[:3, :3].T + T[:3, 3]
            deeper = np.where(_full_vote(sw, cur), sw._dist(sw._static_scene, cur), 0.0) - sw.depth0
            assert res.pen_depth[k] == max(0.0, float(deeper.max()))
            assert res.pen_count[k] == int((deeper > 1e-3 * sw.diag).sum())
            dp = sw._dist(sw._parent_scene, cur)
            drift = np.maximum(drift, np.abs(dp[contact] - sw.d0_parent[contact]))
            k2 = int(0.02 * len(drift))
            assert res.gap[k] == float(np.partition(drift, k2)[k2])
        assert sw.run(origin, a, 0.0, 1.2, "revolute", n_steps=6) is res


def test_the_attachment_cost_in_one_query_is_the_cost_state_by_state(case):
    sw, (o, a) = case
    o, a = np.asarray(o, float), np.asarray(a, float) / np.linalg.norm(a)
    cost = ContactCost(sw, 0.0, 1.2, RefineOptions())
    r = np.linalg.norm(np.cross(cost.pts - o, a), axis=1)
    w = np.exp(-(r / (0.03 * sw.diag)) ** 2)
    keep = w > 1e-3
    pts, d0, w = cost.pts[keep], cost.d0[keep], w[keep]
    total = whole = 0.0
    for q in cost.qs:
        T = motion("revolute", o, a, q)
        total += float((w * np.abs(sw._dist(sw._parent_scene, pts @ T[:3, :3].T + T[:3, 3]) - d0)).sum() / w.sum())
        d = sw._dist(sw._parent_scene, cost.pts @ T[:3, :3].T + T[:3, 3])
        whole += float(np.abs(d - cost.d0).mean())
    support = float(w.sum()) / max(1.0, 0.05 * len(cost.pts))
    exact = cost(o, a)
    assert exact == total / len(cost.qs) / sw.diag + 0.01 * max(0.0, 1.0 - support)
    assert cost.whole(o, a) == whole / len(cost.qs) / sw.diag
    # against a grid search's best so far: the exact cost where it is below it, else no less than it
    e = np.cross(a, [0.3, 0.5, 0.8])
    e /= np.linalg.norm(e)
    for k in (0.0, 0.005, 0.02, 0.05):
        o2 = o + k * sw.diag * e
        c2 = cost(o2, a)
        for bound in (0.5 * c2, c2, 2.0 * c2 + 1e-12, exact):
            got = cost(o2, a, bound=bound)
            assert got == c2 if c2 < bound else got >= bound, (k, bound, c2, got)


def test_directions_measured_once_per_mesh_content(real_data):
    scan = trimesh.load(real_data / "scans" / "stapler_1" / "textured.obj", force="mesh", process=False)
    m = trimesh.Trimesh(scan.vertices, scan.faces, process=False)
    got6 = dominant_normals(m)
    got4 = dominant_normals(m, n=4)
    for got, n in ((got6, 6), (got4, 4)):
        plain = _dominant_normals(trimesh.Trimesh(scan.vertices, scan.faces, process=False), n, 0.03)
        assert len(got) == len(plain)
        for (u, s), (v, t) in zip(got, plain, strict=True):
            np.testing.assert_array_equal(u, v)
            assert s == t
    # a mesh loaded again gets the same figures; one that changed gets its own
    again = trimesh.Trimesh(scan.vertices.copy(), scan.faces.copy(), process=False)
    T, ext = oriented_bounds(again)
    T0, ext0 = trimesh.bounds.oriented_bounds(m)
    np.testing.assert_array_equal(T, T0)
    np.testing.assert_array_equal(ext, ext0)
    moved = again.copy().apply_translation([1.0, 0.0, 0.0])
    assert oriented_bounds(moved)[0][:3, 3] == pytest.approx(T0[:3, 3] - T0[:3, :3] @ [1.0, 0.0, 0.0])
