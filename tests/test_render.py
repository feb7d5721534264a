"""The renderer measured against the camera model, ray casting and the NOCS definition."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from reart_data.camera import Intrinsics
from reart_data.render import Light, Renderer, RenderItem, RenderMesh
from reart_data.transforms import apply, axis_angle, invert, make_T

K = Intrinsics(fx=610.0, fy=605.0, cx=322.3, cy=241.7, width=640, height=480)
BACKENDS = ["gl", "pyrender"]
# pyrender resolves depth from one 4x-MSAA sample, which is not at the pixel centre: on a sloped
# surface its depth is off by the slope times ~0.3 px, and at silhouettes it can miss the surface
# (NaN) or hit the one behind. Ours is exact at the pixel centre. Its NOCS is 8-bit.
SLOPED_DEPTH_TOL = {"gl": 1e-4, "pyrender": 2e-3}
NOCS_TOL = {"gl": 1e-3, "pyrender": 1.5e-2}


def _interior(mask: np.ndarray, labels: np.ndarray | None = None) -> np.ndarray:
    """Pixels of ``mask`` at least 2 px from its border (and from any change of ``labels``)."""
    from scipy.ndimage import binary_erosion, maximum_filter, minimum_filter

    inside = binary_erosion(mask, iterations=2)
    if labels is not None:
        inside &= maximum_filter(labels, size=5) == minimum_filter(labels, size=5)
    return inside


@pytest.fixture(scope="module", params=BACKENDS)
def renderer(request):
    r = Renderer(K, backend=request.param)
    yield r
    r.close()


def _labels(out) -> np.ndarray:
    return out.instance_id.astype(np.int64) * 65536 + out.part_id


def _quad(x0: float, x1: float, y0: float, y1: float) -> RenderMesh:
    """An axis-aligned rectangle in the z = 0 plane, facing -z (towards a camera at the origin)."""
    v = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], float)
    return RenderMesh.from_trimesh(trimesh.Trimesh(v, [[0, 2, 1], [0, 3, 2]], process=False))


def test_plane_one_metre_reads_one_metre(renderer):
    out = renderer.render([RenderItem(_quad(-10, 10, -10, 10), make_T(t=[0, 0, 1.0]))])
    assert np.isfinite(out.depth).all(), "the plane must cover every pixel"
    assert np.abs(out.depth - 1.0).max() < 1e-4
    # Tilted plane: depth equals the ray-plane intersection at every pixel centre.
    T = make_T(axis_angle([1, 0, 0], np.deg2rad(30)), [0.1, -0.05, 1.5])
    out = renderer.render([RenderItem(_quad(-10, 10, -10, 10), T)])
    n, p0 = T[:3, 2], T[:3, 3]
    rays = K.pixel_rays()
    expected = (n @ p0) / (rays @ n)
    ok = np.isfinite(out.depth)
    assert ok.mean() > 0.99
    assert np.abs(out.depth[ok] - expected[ok]).max() < SLOPED_DEPTH_TOL[renderer.name]


@pytest.mark.parametrize("frac", [0.3, 0.7])
def test_edges_land_where_the_camera_model_puts_them(renderer, frac):
    """A rectangle whose right / bottom edges project to u = 300 + frac, v = 200 + frac covers the
    pixel centres left of / above them and no others (pins the half-pixel convention both ways)."""
    z = 2.0
    u_edge, v_edge = 300 + frac, 200 + frac
    x1 = (u_edge - K.cx) / K.fx * z
    y1 = (v_edge - K.cy) / K.fy * z
    out = renderer.render([RenderItem(_quad(-10, x1, -10, y1), make_T(t=[0, 0, z]))])
    covered = out.instance_id > 0
    assert covered[:201, :301].all() and not covered[201:, :].any() and not covered[:, 301:].any()


def test_vertex_projects_to_its_pixel(renderer):
    """A sub-pixel triangle around a 3D point lights exactly the pixel that K.project predicts."""
    rng = np.random.default_rng(0)
    offsets_px = np.array([[-0.35, -0.3], [0.35, -0.3], [0.0, 0.4]])  # contains (0, 0), spans < 1 px
    for _ in range(8):
        pixel = rng.integers([20, 20], [620, 460])
        uv = pixel + rng.uniform(-0.05, 0.05, 2)
        z = rng.uniform(0.4, 4.0)
        p = K.backproject_pixels(uv[None], np.array([z]))[0]
        assert np.allclose(K.project(p), uv)
        corners = K.backproject_pixels(uv + offsets_px, np.full(3, z)) - p
        mesh = RenderMesh.from_trimesh(trimesh.Trimesh(corners, [[0, 1, 2]], process=False))
        out = renderer.render([RenderItem(mesh, make_T(t=p), 7, 3)])
        lit = [tuple(x) for x in np.argwhere(out.instance_id > 0)]
        assert lit == [(pixel[1], pixel[0])], f"point at {uv} lit {lit}"
        if renderer.name == "gl":  # pyrender's depth sample is not at the pixel centre
            assert abs(out.depth[pixel[1], pixel[0]] - z) < 1e-4


def _two_part_scene():
    """A box base and a hinged lid (two parts) plus a sphere (another instance), camera frame."""
    base = trimesh.creation.box([0.3, 0.2, 0.12])
    lid = trimesh.creation.box([0.3, 0.2, 0.02])
    lid.apply_translation([0, 0.1, 0.01])  # lid frame: hinge along x at the back edge
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.06)
    T_cam_model = make_T(axis_angle([1, 0, 0], np.deg2rad(-120)), [0.02, 0.03, 0.9])
    T_model_lid = make_T(axis_angle([1, 0, 0], np.deg2rad(-35)), [0, -0.1, 0.06])
    T_cam_sphere = make_T(t=[0.2, 0.05, 0.8])
    parts = [(base, T_cam_model, 1, 1), (lid, T_cam_model @ T_model_lid, 1, 2), (sphere, T_cam_sphere, 2, 1)]
    items = []
    for mesh, T, inst, part in parts:
        lo, hi = mesh.bounds
        center, diag = (lo + hi) / 2, np.linalg.norm(hi - lo)
        T_nocs = make_T(np.eye(3) / diag, -center / diag + 0.5)
        items.append(RenderItem(RenderMesh.from_trimesh(mesh), T, inst, part, T_nocs))
    return parts, items


def test_ids_name_the_triangle_under_each_pixel(renderer):
    parts, items = _two_part_scene()
    out = renderer.render(items, lights=(Light((0, 0.3, 1), (1, 0.9, 0.8)),))
    # Ray-cast every pixel centre against the posed meshes (independent of OpenGL).
    scene = [(mesh.copy().apply_transform(T), inst, part) for mesh, T, inst, part in parts]
    rays = K.pixel_rays().reshape(-1, 3)
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    best = np.full(len(rays), np.inf)
    want = np.zeros((len(rays), 2), np.int64)
    for mesh, inst, part in scene:
        locs, idx_ray, _ = mesh.ray.intersects_location(np.zeros_like(rays), rays, multiple_hits=True)
        dist = np.linalg.norm(locs, axis=1)
        order = np.argsort(-dist)  # assign far first so the nearest hit wins
        for r, d in zip(idx_ray[order], dist[order], strict=True):
            if d < best[r]:
                best[r], want[r] = d, (inst, part)
    got = np.stack([out.instance_id.ravel(), out.part_id.ravel()], axis=1)
    hit = np.isfinite(best)
    agree = (got == want).all(axis=1)
    # Pixels whose ray grazes an edge can go either way; they must still name a real neighbour.
    assert agree.mean() > 0.999, f"{(~agree).sum()} pixels disagree with ray casting"
    valid_ids = {(0, 0)} | {(inst, part) for _, _, inst, part in parts}
    assert {tuple(x) for x in np.unique(got, axis=0)} <= valid_ids, "an id that belongs to no item"
    assert (got[~hit] == 0).all() or (~agree[~hit]).sum() < 0.001 * hit.size
    # Depth where hit agrees with the ray distance along z.
    depth = out.depth.ravel()
    z_ray = best * rays[:, 2]
    both = hit & np.isfinite(depth) & agree
    if renderer.name == "pyrender":
        both &= _interior(out.instance_id > 0, _labels(out)).ravel()
    assert np.abs(depth[both] - z_ray[both]).max() < SLOPED_DEPTH_TOL[renderer.name]


def test_nocs_maps_back_through_the_part_pose(renderer):
    parts, items = _two_part_scene()
    out = renderer.render(items)
    pts = K.backproject(out.depth)
    tol = NOCS_TOL[renderer.name]
    for (_, T, inst, part), item in zip(parts, items, strict=True):
        m = (out.instance_id == inst) & (out.part_id == part)
        if renderer.name == "pyrender":  # its NOCS pass is MSAA-blended at silhouettes: interior only
            m = _interior(m)
        assert m.sum() > 200
        expected = apply(item.T_nocs_obj @ invert(T), pts[m])
        err = np.abs(out.nocs[m] - expected).max()
        assert err < tol, f"instance {inst} part {part}: NOCS error {err:.2e}"
        assert (out.nocs[m] >= -tol).all() and (out.nocs[m] <= 1 + tol).all()
    assert np.isnan(out.nocs[out.instance_id == 0]).all()


def test_back_ends_agree():
    parts, items = _two_part_scene()
    gl = Renderer(K, backend="gl")
    pr = Renderer(K, backend="pyrender")
    a, b = gl.render(items), pr.render(items)
    gl.close()
    pr.close()
    same_ids = (a.instance_id == b.instance_id) & (a.part_id == b.part_id)
    assert same_ids.mean() > 0.999
    interior = _interior(a.instance_id > 0, _labels(a)) & same_ids
    assert np.isfinite(b.depth[interior]).all() and np.isfinite(a.depth[interior]).all()
    assert np.abs(a.depth[interior] - b.depth[interior]).max() < SLOPED_DEPTH_TOL["pyrender"]
    assert np.abs(a.nocs[interior] - b.nocs[interior]).max() < NOCS_TOL["pyrender"]


def test_textured_real_scan_renders_its_texture(real_data, renderer):
    """A real textured scan: every rendered pixel lies on the mesh surface; colours come from the map."""
    scan = trimesh.load(real_data / "scans" / "stapler_1" / "textured.obj", force="mesh")
    mesh = RenderMesh.from_trimesh(scan)
    assert mesh.textured
    T = make_T(axis_angle([1, 0, 0], np.deg2rad(-110)), -scan.bounds.mean(axis=0) + [0, 0, 0.3])
    out = renderer.render([RenderItem(mesh, T, 1, 1)], lights=(), ambient=(1, 1, 1))
    m = (out.instance_id > 0) & np.isfinite(out.depth)
    assert m.sum() > 2000
    pts = apply(invert(T), K.backproject(out.depth)[m])
    _, dist, _ = trimesh.proximity.closest_point(scan, pts[:: max(1, len(pts) // 1500)])
    assert np.percentile(dist, 99) < 5e-4
    # Ambient-only light: the colour follows the texture, so it is not a flat colour.
    rgb = out.rgb[m].astype(float)
    assert (rgb.std(axis=0) / rgb.mean(axis=0)).mean() > 0.1


def test_bad_mesh_is_refused():
    from reart_data.errors import InputError

    with pytest.raises(InputError, match="NaN"):
        RenderMesh(np.array([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]]), [[0, 1, 2]], np.zeros((3, 3)))
    with pytest.raises(InputError, match="no faces"):
        RenderMesh(np.zeros((3, 3)), np.zeros((0, 3)), np.zeros((3, 3)))


def test_orthographic_view_depth_makes_shadows():
    """A 10 cm box 5 cm above a floor: the floor points straight under it are shadowed from a
    light shining down, the others are not (the shadow map of the composite step)."""
    from samert.composite import light_view, shadow_mask

    box = trimesh.creation.box([0.1, 0.1, 0.1])
    T_cam_box = make_T(t=[0.0, 0.0, 1.0])  # box centre 1 m ahead; "down" is +z (the camera looks down)
    item = RenderItem(RenderMesh.from_trimesh(box), T_cam_box)
    r = Renderer(K, backend="gl")
    T_view_cam = light_view(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]), 0.1)
    depth = r.render_view_depth([item], T_view_cam, 0.1, 256, 0.0, 0.4)
    r.close()
    # The box's near face is at z = 0.95 (camera frame): 0.2 - 0.05 = 0.15 m along the view from its origin.
    assert np.nanmin(depth) == pytest.approx(0.15, abs=1e-4)
    floor = np.array([[0.0, 0.0, 1.1], [0.04, -0.04, 1.1], [0.07, 0.0, 1.1], [0.0, -0.2, 1.1]])
    s = shadow_mask(floor, depth, T_view_cam, 0.1, 0.004)
    assert s.tolist() == [1.0, 1.0, 0.0, 0.0]


_PLANE_SCRIPT = """
import numpy as np, trimesh
from reart_data.camera import Intrinsics
from reart_data.render import Renderer, RenderItem, RenderMesh
from reart_data.render.context import PLATFORM
from reart_data.transforms import make_T
v = np.array([[-9, -9, 0], [9, -9, 0], [9, 9, 0], [-9, 9, 0]], float)
mesh = RenderMesh.from_trimesh(trimesh.Trimesh(v, [[0, 2, 1], [0, 3, 2]], process=False))
for backend in ("gl", "pyrender"):
    out = Renderer(Intrinsics(500, 500, 79.5, 59.5, 160, 120), backend=backend).render(
        [RenderItem(mesh, make_T(t=[0, 0, 1.0]))])
    print(PLATFORM, backend, float(np.abs(out.depth - 1.0).max()))
"""


@pytest.mark.parametrize("platform", ["egl", "osmesa"])
def test_both_gl_platforms_render(platform):
    env = {**os.environ, "REART_GL_PLATFORM": platform}
    out = subprocess.run([sys.executable, "-c", _PLANE_SCRIPT], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = [ln.split() for ln in out.stdout.splitlines()]
    assert [ln[:2] for ln in lines] == [[platform, "gl"], [platform, "pyrender"]]
    assert all(float(ln[2]) < 1e-4 for ln in lines)


def test_unknown_platform_is_one_clear_line():
    env = {**os.environ, "REART_GL_PLATFORM": "vulkan"}
    out = subprocess.run([sys.executable, "-m", "reart_data.cli", "demo", "--out", "/nonexistent/x"], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "REART_GL_PLATFORM='vulkan': expected 'egl' or 'osmesa'" in out.stderr


def test_silhouettes_drawn_together_are_each_drawn_alone():
    """The gl back end draws up to 32 groups in one pass (one bit each, ORed): overlapping groups
    keep their own pixels, exactly those of a pass per group."""
    _, items = _two_part_scene()
    groups = [[items[0]], [items[1]], [items[2]], [items[0], items[2]], items]
    with Renderer(K, backend="gl") as r:
        together = r.silhouettes(groups)
        for g, sil in zip(groups, together, strict=True):
            alone = r.silhouettes([g])[0]
            assert sil.mask.any() and np.array_equal(sil.mask, alone.mask)
            assert (sil.box, sil.truncated) == (alone.box, alone.truncated)
            assert np.array_equal(sil.mask, r.render(g).instance_id > 0)  # a render of the group alone
    assert (together[0].mask & together[1].mask).any()  # the overlap is kept by both
