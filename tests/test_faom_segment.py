"""faom.segment: exact cuts (no lost or duplicated area, UVs interpolated), steps, label files."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from faom.segment import CutMesh, labels_from_part_meshes, read_label_file, segment, split_plane, view_camera
from reart_data.errors import InputError


def _textured_box(n: int = 4) -> trimesh.Trimesh:
    m = trimesh.creation.box((1.0, 0.6, 0.4))
    m = m.subdivide().subdivide() if n else m
    uv = (m.vertices[:, :2] - m.vertices[:, :2].min(0)) / np.ptp(m.vertices[:, :2], axis=0)
    from PIL import Image

    img = Image.fromarray((np.random.default_rng(0).random((16, 16, 3)) * 255).astype(np.uint8))
    m.visual = trimesh.visual.TextureVisuals(uv=uv, material=trimesh.visual.material.SimpleMaterial(image=img))
    return m


def _straddling(cm: CutMesh, o, n) -> int:
    n = np.asarray(n, float) / np.linalg.norm(n)
    d = (cm.vertices - o) @ n
    s = np.where(d > 1e-9, 1, np.where(d < -1e-9, -1, 0))[cm.faces]
    return int(((s.max(1) > 0) & (s.min(1) < 0)).sum())


def test_plane_cut_is_exact_and_keeps_uv():
    m = _textured_box()
    cm = CutMesh.from_trimesh(m)
    o, n = np.array([0.113, 0.021, -0.03]), np.array([0.3, -0.2, 1.0])
    out = split_plane(cm, o, n)
    assert len(out.faces) > len(cm.faces)
    assert _straddling(out, o, n) == 0
    assert abs(out.area_faces.sum() - cm.area_faces.sum()) < 1e-12 * cm.area_faces.sum()
    # each piece's area adds up to its source face's area (no face lost, none duplicated)
    per_src = np.bincount(out.origin, weights=out.area_faces, minlength=len(cm.faces))
    np.testing.assert_allclose(per_src, cm.area_faces, rtol=1e-9, atol=1e-15)
    # the cut vertices lie on the plane, their UVs are the linear interpolation of the edge's
    new = np.arange(len(cm.vertices), len(out.vertices))
    assert np.abs((out.vertices[new] - o) @ (n / np.linalg.norm(n))).max() < 1e-12
    # uv is affine in (x, y) on this mesh, so the interpolation is exact
    expect = (out.vertices[new, :2] - m.vertices[:, :2].min(0)) / np.ptp(m.vertices[:, :2], axis=0)
    np.testing.assert_allclose(out.uv[new], expect, atol=1e-12)
    # winding kept: piece normals agree with their source face normals
    tri = out.vertices[out.faces]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert (np.einsum("ij,ij->i", nrm, m.face_normals[out.origin]) > 0).all()
    # the cut mesh is still closed (shared edges get one new vertex: no cracks)
    plain = trimesh.Trimesh(out.vertices, out.faces, process=False)
    plain.merge_vertices(merge_tex=True, merge_norm=True)
    assert plain.is_watertight


def test_steps_box_components_and_default():
    m = _textured_box()
    steps = [{"op": "plane", "part": "top", "origin": [0, 0, 0.05], "normal": [0, 0, 1]},
             {"op": "box", "part": "corner", "center": [0.45, 0.25, 0.0], "size": [0.2, 0.2, 0.6]}]
    seg = segment(m, ["base", "top", "corner"], steps, "base")
    areas = seg.areas()
    assert abs(sum(areas.values()) - m.area) < 1e-12 * m.area
    pm = seg.part_meshes()
    top = pm["top"]
    assert top.vertices[:, 2].min() >= 0.05 - 1e-12
    assert isinstance(top.visual, trimesh.visual.TextureVisuals) and len(top.visual.uv) == len(top.vertices)
    c = pm["corner"]
    assert (c.vertices[:, 0] >= 0.35 - 1e-12).all() and (c.vertices[:, 1] >= 0.15 - 1e-12).all()
    # the box step came last, so it owns the whole surface inside it, cut exactly on its faces:
    # x = 0.5 face 0.15 x 0.4, y = 0.3 face 0.15 x 0.4, top and bottom 0.15 x 0.15 each
    assert abs(areas["corner"] - (0.06 + 0.06 + 2 * 0.0225)) < 1e-9
    # the plane took everything above z = 0.05 outside the box
    assert abs(areas["top"] - (m.area_faces[m.triangles_center[:, 2] > 0.199].sum() - 0.0225
                               + 2 * (1.0 + 0.6) * 0.15 - 2 * 0.15 * 0.15)) < 1e-9
    # components: two separate boxes, one seed
    two = trimesh.util.concatenate([trimesh.creation.box((0.1, 0.1, 0.1)),
                                    trimesh.creation.box((0.1, 0.1, 0.1)).apply_translation([1, 0, 0])])
    seg2 = segment(two, ["a", "b"], [{"op": "components", "part": "b", "seeds": [[1.0, 0.0, 0.06]]}], "a")
    assert np.bincount(seg2.mesh.labels).tolist() == [12, 12]


def test_empty_cut_is_refused():
    m = _textured_box(0)
    with pytest.raises(InputError, match="selects no faces"):
        segment(m, ["base", "lid"], [{"op": "plane", "part": "lid", "origin": [0, 0, 5], "normal": [0, 0, 1]}],
                "base")
    with pytest.raises(InputError, match="have no faces after segmentation"):
        segment(m, ["base", "lid"], [{"op": "plane", "part": "lid", "origin": [0, 0, -5], "normal": [0, 0, 1]}],
                "base")


def test_polygon_in_a_view_selects_through(tmp_path):
    m = _textured_box()
    cam = view_camera("top", m.bounds, 200)
    # a square around the image centre: the middle of the box seen from above, top AND bottom faces
    poly = [[70, 70], [130, 70], [130, 130], [70, 130]]
    seg = segment(m, ["base", "mid"], [{"op": "polygon", "part": "mid", "view": "top", "points": poly,
                                        "_camera": cam}], "base")
    mid = seg.part_meshes()["mid"]
    assert mid.vertices[:, 2].max() > 0.19 and mid.vertices[:, 2].min() < -0.19
    assert abs(sum(seg.areas().values()) - m.area) < 1e-12 * m.area
    # every selected face projects inside the polygon (exact cut on the polygon's edge planes)
    from reart_data.transforms import apply

    p = apply(cam.T_cam_canon, mid.vertices)
    k = cam.intrinsics
    uv = np.stack([k.fx * p[:, 0] / p[:, 2] + k.cx, k.fy * p[:, 1] / p[:, 2] + k.cy], axis=1)
    assert uv.min() >= 70 - 1e-6 and uv.max() <= 130 + 1e-6


def test_label_files(tmp_path):
    parts = {"base": 0, "lid": 1}
    f = tmp_path / "l.txt"
    f.write_text("base\nlid\n-\n")
    assert read_label_file(f, parts, 3).tolist() == [0, 1, -1]
    f.write_text("base\nhandle\n-\n")
    with pytest.raises(InputError, match="'handle' is not a part"):
        read_label_file(f, parts, 3)
    f.write_text("base\n")
    with pytest.raises(InputError, match="1 labels but the scan has 3 faces"):
        read_label_file(f, parts, 3)


def test_labels_from_part_meshes_exact():
    a = trimesh.creation.box((1, 1, 1))
    b = trimesh.creation.box((1, 1, 1)).apply_translation([1, 0, 0])  # touching: shared coplanar face region
    merged = trimesh.util.concatenate([a, b])
    lab = labels_from_part_meshes(merged, {"a": a, "b": b})
    assert lab == ["a"] * 12 + ["b"] * 12


def test_scan_cut_keeps_area_and_texture(real_data):
    from faom.meshio import load_scan

    mesh, info = load_scan(real_data / "scans" / "stapler_1" / "textured.obj")
    assert info.textured and info.units == "m"
    steps = [{"op": "plane", "part": "top", "origin": [0, 0, 0.005], "normal": [0.1, 0.05, 1]},
             {"op": "box", "part": "base", "center": [0.02, 0, 0.01], "size": [0.01, 0.05, 0.01]}]
    seg = segment(mesh, ["base", "top"], steps, "base")
    assert abs(sum(seg.areas().values()) - mesh.area) < 1e-9 * mesh.area
    for pm in seg.part_meshes().values():
        assert isinstance(pm.visual, trimesh.visual.TextureVisuals)
        assert pm.visual.material.image is not None and len(pm.visual.uv) == len(pm.vertices)
        assert np.isfinite(pm.visual.uv).all()
