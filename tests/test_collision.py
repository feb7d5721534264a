"""The one convex decomposition (reart_data.collision), the package's pieces SAMERT uses instead of
decomposing again, and the one URDF / OBJ writer (reart_data.urdf_write)."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest
import trimesh

from reart_data.collision import (
    DecompositionParams,
    convex_pieces,
    package_pieces,
    run_coacd,
)
from reart_data.model import ArticulatedModel, Joint
from reart_data.transforms import axis_angle, make_T
from reart_data.urdf_write import UrdfInertial, UrdfLink, urdf_text, write_obj

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "assets" / "models"
FAST = DecompositionParams.fast()


def _u_mesh() -> trimesh.Trimesh:
    """A U-shaped (concave) solid: a floor and two walls."""
    parts = [trimesh.creation.box([1.0, 0.3, 0.1], transform=make_T(t=[0, 0, 0.05])),
             trimesh.creation.box([0.1, 0.3, 0.6], transform=make_T(t=[-0.45, 0, 0.3])),
             trimesh.creation.box([0.1, 0.3, 0.6], transform=make_T(t=[0.45, 0, 0.3]))]
    return trimesh.boolean.union(parts, engine="manifold")


def test_coacd_in_a_child_process_gives_what_it_gives_in_process():
    import coacd

    mesh = _u_mesh()
    v, f = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
    opts = FAST.coacd_options()
    got = run_coacd(v, f, opts)
    coacd.set_log_level("error")
    want = [np.asarray(p[0], float) for p in coacd.run_coacd(coacd.Mesh(v, f), **opts) if len(p[0]) >= 4]
    assert len(got) == len(want) >= 2
    for a, b in zip(got, want, strict=True):
        assert np.array_equal(a, b)


def test_a_failing_coacd_falls_back_to_one_hull_with_a_warning(tmp_path, caplog):
    mesh = _u_mesh()
    with caplog.at_level(logging.WARNING, logger="reart_data.collision"):
        assert run_coacd(mesh.vertices, mesh.faces, {"threshold": "not a number"}, name="u") == []
    assert any("u: CoACD failed (exit status" in r.getMessage() for r in caplog.records)
    # the decomposition goes on: one hull that holds every vertex (and is cached like any other)
    bad = DecompositionParams(resolution="not a number")  # CoACD refuses it: the child exits 1
    pieces = convex_pieces(mesh, bad, cache=tmp_path, name="u").pieces
    assert len(pieces) == 1
    hull = pieces[0]
    assert np.allclose(hull.bounds, mesh.bounds)


def test_samert_uses_the_pieces_the_package_ships(tmp_path):
    from samert.library import load_library
    from samert.placement import PlacementParams, prepare_model

    entry = next(e for e in load_library(MODELS) if e.id == "box_01")
    prep = prepare_model(entry, PlacementParams(), cache=tmp_path)
    urdf_dir = entry.urdf.parent
    for link, pieces in prep.pieces.items():
        files = sorted((urdf_dir / "collision").glob(f"{link}_*.obj"))
        assert len(files) == len(pieces.pieces) >= 2
        # the same vertices as the package's OBJ files (read here by trimesh), none decomposed
        want = np.concatenate([trimesh.load(f, process=False).vertices for f in files])
        assert np.array_equal(np.sort(pieces.points, axis=0), np.sort(want, axis=0))
    metas = [json.loads(m.read_text()) for m in tmp_path.glob("**/meta.json")]
    assert len(metas) == len(prep.pieces) and all(m["source"] == "package" for m in metas)
    # the switch off: the visual meshes are decomposed again, other pieces
    again = prepare_model(entry, PlacementParams(package_collision=False, decomposition=FAST), cache=tmp_path)
    assert any(len(again.pieces[n].pieces) != len(prep.pieces[n].pieces)
               or not np.array_equal(again.pieces[n].points, prep.pieces[n].points) for n in prep.pieces)


def test_collision_meshes_that_are_not_convex_are_not_taken(tmp_path):
    """A package whose collision mesh is a concave U (PartNet-Mobility ships its visual meshes as
    collision meshes): that link is left to the decomposition; a convex box is taken as it is."""
    write_obj(_u_mesh(), tmp_path / "u.obj")
    box = trimesh.creation.box([0.2, 0.1, 0.05])
    write_obj(box, tmp_path / "box.obj")
    links = [UrdfLink("a", visuals=["u.obj"], collisions=["u.obj"]),
             UrdfLink("b", visuals=["box.obj"], collisions=["box.obj"])]
    joints = [Joint("j", "revolute", "a", "b", make_T(t=[0, 0, 0.7]), [0, 1, 0], 0.0, 1.0)]
    (tmp_path / "m.urdf").write_text(urdf_text("m", links, joints))
    got = package_pieces(tmp_path / "m.urdf")
    assert set(got) == {"b"}
    assert np.allclose(got["b"][0].vertices, box.vertices)


def test_urdf_text_reads_back_exactly(tmp_path):
    """What the writer writes, reart_data's reader and yourdfpy read back to the bit."""
    import yourdfpy

    write_obj(trimesh.creation.box([0.1, 0.2, 0.3]), tmp_path / "m.obj")
    rng = np.random.default_rng(3)
    T = make_T(axis_angle(rng.normal(size=3), 0.7), rng.normal(size=3) / 7)
    I = np.array([[2.0, 0.1, -0.2], [0.1, 3.0, 0.3], [-0.2, 0.3, 4.0]]) / 3e4
    links = [UrdfLink("base <1>", UrdfInertial(0.3, make_T(t=[0.01, 0.0, 1 / 3]), I), visuals=["m.obj"]),
             UrdfLink("lid", UrdfInertial(0.1, np.eye(4), I), visuals=["m.obj"], collisions=["m.obj"],
                      collision_scale=0.5)]
    joints = [Joint("hinge & co", "revolute", "base <1>", "lid", T, [0.0, 1 / 3, 1.0], -0.25, 1 / 7)]
    path = tmp_path / "m.urdf"
    path.write_text(urdf_text("robot", links, joints, comment="a -- comment"))
    model = ArticulatedModel.from_urdf(path)
    j = model.joints["hinge & co"]
    assert (j.lower, j.upper) == (-0.25, 1 / 7)
    np.testing.assert_allclose(j.T_parent_joint, T, atol=1e-15)   # rpy: a round trip through angles
    np.testing.assert_allclose(j.axis, joints[0].axis, rtol=0, atol=1e-15)  # the reader normalises again
    yd = yourdfpy.URDF.load(str(path), load_meshes=False)
    inertia = yd.link_map["base <1>"].inertial
    assert inertia.mass == 0.3 and np.array_equal(inertia.inertia, I)
    assert inertia.origin[2, 3] == 1 / 3
    assert np.array_equal(yd.link_map["lid"].collisions[0].geometry.mesh.scale, [0.5, 0.5, 0.5])


def test_write_obj_geometry_reads_back_bit_for_bit(tmp_path):
    m = trimesh.creation.icosphere(2)
    m.vertices = m.vertices * np.pi / 3 + 1e-9
    back = trimesh.load(write_obj(m, tmp_path / "a" / "s.obj"), process=False)
    assert np.array_equal(back.vertices, m.vertices) and np.array_equal(back.faces, m.faces)


@pytest.mark.parametrize("category", ["laptop", "box", "refrigerator"])
def test_one_table_of_sizes(category):
    from faom.templates import get_template
    from reart_data.categories import PLACED_SIZE_M, SIZES
    from samert.config import JobConfig
    from samert.placement import PlacementParams

    job = {k: tuple(v) for k, v in JobConfig().placement.size_m.items()}
    placer = PlacementParams()
    assert job == dict(placer.size_m) == PLACED_SIZE_M
    # a laptop is placed at the same size whichever way the placer is made
    want = SIZES[category].placed or SIZES["default"].placed
    from_job = PlacementParams.from_config(JobConfig().placement)
    assert placer.size_range(category) == from_job.size_range(category) == want
    assert get_template(category).size_range_m == SIZES[category].plausible
