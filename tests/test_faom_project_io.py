"""faom.project: the scan is read once per file version, and a frame change keeps every
segmentation step and joint where it was on the scan (faom.schema.transform_annotation)."""

from __future__ import annotations

import os

import numpy as np
import trimesh

import reart_data.urdf
from faom.cli import main
from faom.project import Project
from reart_data.transforms import apply, apply_rotation


def _box_project(tmp_path, size=(0.2, 0.15, 0.1)) -> Project:
    scan = tmp_path / "box.ply"
    trimesh.creation.box(size).export(scan)
    assert main(["init", str(scan), "--category", "box", "--frame", "scan", "--out", str(tmp_path / "m")]) == 0
    return Project.load(tmp_path / "m")


def test_scan_is_read_once_and_again_when_its_file_changes(tmp_path, monkeypatch):
    p = _box_project(tmp_path)
    reads = []
    real = reart_data.urdf.load_mesh_file
    monkeypatch.setattr(reart_data.urdf, "load_mesh_file", lambda *a, **k: reads.append(a[0]) or real(*a, **k))
    first = p.scan_mesh()
    np.testing.assert_allclose(np.ptp(first.vertices, axis=0), [0.2, 0.15, 0.1], atol=1e-7)
    first.apply_translation([1.0, 0.0, 0.0])          # a caller's change stays the caller's
    p.edit_frame(flip_x=True)                          # reads the scan's vertices
    p.scan_bounds()
    again = p.scan_mesh()
    assert len(reads) == 1, reads
    np.testing.assert_allclose(again.bounds.mean(axis=0), 0.0, atol=1e-7)
    # another scan in the same file (the project's frame is centred on the old one's box)
    path = p.dir / p.data["source"]["scan"]
    stat = path.stat()
    bigger = trimesh.creation.box((0.3, 0.15, 0.1))
    path.write_text(trimesh.exchange.obj.export_obj(bigger, include_normals=False, include_texture=False))
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000_000))
    np.testing.assert_allclose(np.ptp(p.scan_mesh().vertices, axis=0), [0.3, 0.15, 0.1], atol=1e-7)
    assert len(reads) == 2


def test_a_frame_change_keeps_steps_and_joints_on_the_scan(tmp_path):
    p = _box_project(tmp_path)
    base, lid = p.part_names                         # the box template's base_link and link1
    p.data["segmentation"]["steps"] = [
        {"op": "plane", "part": lid, "origin": [0.0, 0.0, 0.03], "normal": [0.0, 0.0, 1.0]},
        {"op": "box", "part": base, "center": [0.08, 0.0, 0.04], "size": [0.05, 0.2, 0.03],
         "rpy": [0.0, 0.0, 0.3]},
    ]
    p.data["joints"] = [{"name": "hinge", "type": "revolute", "parent": base, "child": lid,
                         "origin": [-0.1, 0.0, 0.05], "axis": [0.0, 1.0, 0.0], "limits": [0.0, 1.5]}]
    p.save()
    areas_before = p.segmentation().areas()
    T_old = p.T_scan_canon
    plane_o, plane_n = apply(T_old, [0.0, 0.0, 0.03]), apply_rotation(T_old, [0.0, 0.0, 1.0])
    hinge_o, hinge_a = apply(T_old, [-0.1, 0.0, 0.05]), apply_rotation(T_old, [0.0, 1.0, 0.0])

    p.edit_frame(rotate_z_deg=30.0, up="+x")             # a new frame: turned and tipped over,
    T = p.T_scan_canon.copy()
    T[:3, 3] += [0.02, -0.01, 0.03]                      # and moved off the box's centre
    p.set_frame(T)
    p.save()
    p = Project.load(p.dir)
    T_new = p.T_scan_canon
    assert not np.allclose(T_new, T_old)
    plane, joint = p.data["segmentation"]["steps"][0], p.data["joints"][0]
    np.testing.assert_allclose(apply(T_new, plane["origin"]), plane_o, atol=1e-9)
    np.testing.assert_allclose(apply_rotation(T_new, plane["normal"]), plane_n, atol=1e-9)
    np.testing.assert_allclose(apply(T_new, joint["origin"]), hinge_o, atol=1e-9)
    np.testing.assert_allclose(apply_rotation(T_new, joint["axis"]), hinge_a, atol=1e-9)
    areas_after = p.segmentation().areas()            # the same faces go to the same parts
    assert set(areas_after) == set(areas_before)
    for name, area in areas_before.items():
        assert abs(areas_after[name] - area) < 1e-9 * sum(areas_before.values()), (name, area, areas_after[name])
    assert min(areas_before.values()) > 0.05 * sum(areas_before.values())  # both parts hold faces
