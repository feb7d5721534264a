"""NOCS / NAOCS normalisation: the definition, and its maps on the real models."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from reart_data.model import ArticulatedModel
from reart_data.nocs import NocsNorm, norms_from_urdf_meta
from reart_data.transforms import apply

PARTNET = ["box_100676", "eyeglasses_101287", "laptop_10040", "microwave_7128", "refrigerator_11846",
           "stapler_103299", "storagefurniture_46236", "table_drawers_32052", "trashcan_102209"]


@pytest.fixture(scope="module")
def models(real_data: Path, tmp_path_factory) -> dict[str, ArticulatedModel]:
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("REART_CACHE_DIR", str(tmp_path_factory.mktemp("reart-cache")))
        out = {n: ArticulatedModel.from_urdf(real_data / "articulated" / n / "mobility.urdf")
               for n in PARTNET}
        out["box2"] = ArticulatedModel.from_urdf(real_data / "seed_faom" / "box2" / "box2.urdf")
    return out


def test_definition_on_a_known_box():
    points = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [1.0, 1.0, 0.0]])
    norm = NocsNorm.from_points(points)
    assert norm.diagonal == 5.0 and norm.norm_factor == 0.2
    np.testing.assert_array_equal(norm.center, [1.5, 2.0, 0.0])
    np.testing.assert_allclose(norm.to_nocs(points), [[0.2, 0.1, 0.5], [0.8, 0.9, 0.5], [0.4, 0.3, 0.5]])
    np.testing.assert_allclose(norm.nocs_bounds, [[0.2, 0.1, 0.5], [0.8, 0.9, 0.5]])
    np.testing.assert_allclose(apply(norm.T_nocs_frame, points), norm.to_nocs(points), atol=1e-15)
    np.testing.assert_allclose(norm.T_frame_nocs @ norm.T_nocs_frame, np.eye(4), atol=1e-15)
    np.testing.assert_allclose(norm.from_nocs(norm.to_nocs(points)), points, atol=1e-15)
    with pytest.raises(ValueError):
        NocsNorm.from_points(np.zeros((4, 3)))  # a single point has no diagonal
    with pytest.raises(ValueError):
        NocsNorm.from_points(np.zeros((0, 3)))


@pytest.mark.real
def test_urdf_metas_norm_factors_are_one_over_the_box_diagonal(real_data):
    metas = json.loads((real_data / "seed_faom/urdf_metas.json").read_text())["urdf_metas"]
    assert len(metas) == 48
    for meta in metas:
        norms = norms_from_urdf_meta(meta)
        assert len(norms) == len(meta["link_names"]) + 1  # index 0: the whole object
        np.testing.assert_allclose([n.norm_factor for n in norms], meta["norm_factors"], rtol=1e-12)


@pytest.mark.real
@pytest.mark.parametrize("name", [*PARTNET, "box2"])
def test_part_nocs_of_rest_vertices(models, name):
    model = models[name]
    rest = model.link_poses(model.rest_state())
    for link in model.parts:
        v_model = apply(rest[link], model.links[link].vertices)
        lo, hi = v_model.min(0), v_model.max(0)
        d = np.linalg.norm(hi - lo)
        nocs = (v_model - (lo + hi) / 2) / d + 0.5  # the definition, computed here
        norm = model.part_norms[link]
        np.testing.assert_allclose(norm.to_nocs(v_model), nocs, atol=1e-12)
        # the renderer's per-mesh map: LINK-frame vertices straight to NOCS
        T = model.T_nocs_link(link)
        np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
        for mesh in model.links[link].meshes:
            expected = norm.to_nocs(apply(rest[link], mesh.vertices))
            np.testing.assert_allclose(apply(T, mesh.vertices), expected, atol=1e-12)
        np.testing.assert_allclose(apply(T, model.links[link].vertices), nocs, atol=1e-12)
        # inside the unit cube, touching the box: each axis spans extent / diagonal about 0.5
        assert nocs.min() >= 0.0 and nocs.max() <= 1.0
        span = nocs.max(0) - nocs.min(0)
        np.testing.assert_allclose(span, (hi - lo) / d, atol=1e-12)
        np.testing.assert_allclose(nocs.min(0), 0.5 - span / 2, atol=1e-12)
        assert np.linalg.norm(span) == pytest.approx(1.0)
        # back to the model frame
        np.testing.assert_allclose(norm.from_nocs(nocs), v_model, atol=1e-12 * d)
    # NAOCS: all parts at rest share one box
    everything = np.concatenate([apply(rest[p], model.links[p].vertices) for p in model.parts])
    naocs = model.object_norm.to_nocs(everything)
    assert naocs.min() >= 0 and naocs.max() <= 1
    assert np.linalg.norm(naocs.max(0) - naocs.min(0)) == pytest.approx(1.0)
    for link in model.parts:
        np.testing.assert_allclose(apply(model.T_naocs_link(link), model.links[link].vertices),
                                   model.object_norm.to_nocs(apply(rest[link], model.links[link].vertices)),
                                   atol=1e-12)


def _yourdfpy_link_vertices(urdf, cfg: dict[str, float]) -> dict[str, np.ndarray]:
    """Link -> its visual vertices in the root frame at ``cfg``, as yourdfpy loads and poses them
    (its own mesh loading, visual origins and forward kinematics): an oracle independent of ours."""
    urdf.update_cfg(cfg)
    graph, out = urdf.scene.graph, {}
    for node in graph.nodes_geometry:
        T, geom = graph.get(node)
        link = graph.transforms.parents[node]
        out.setdefault(link, []).append(apply(T, urdf.scene.geometry[geom].vertices))
    return {k: np.concatenate(v) for k, v in out.items()}


@pytest.mark.real
@pytest.mark.parametrize("name", ["table_drawers_32052", "storagefurniture_46236", "refrigerator_11846"])
def test_part_nocs_labels_of_a_posed_model_match_yourdfpy(models, real_data, name):
    """The labels of points observed on a posed model (every joint at its upper limit), mapped the
    way the renderer does (``T_nocs_link @ inv(link_poses(q))``), against the definition computed
    here from yourdfpy's vertices: NOCS of the rest pose (rest = 0 clipped into the limits), the
    part's tight box at rest, so a pulled drawer keeps its label; NAOCS of the object at rest."""
    import yourdfpy

    model = models[name]
    urdf = yourdfpy.URDF.load(str(real_data / "articulated" / name / "mobility.urdf"))
    joints = {j.name: j for j in urdf.robot.joints}
    rest_cfg = {n: float(np.clip(0.0, joints[n].limit.lower, joints[n].limit.upper))
                if joints[n].type != "continuous" else 0.0 for n in urdf.actuated_joint_names}
    q = {n: joints[n].limit.upper for n in urdf.actuated_joint_names}
    rest = _yourdfpy_link_vertices(urdf, rest_cfg)
    observed = _yourdfpy_link_vertices(urdf, q)
    assert set(rest) == set(model.parts)
    poses = model.link_poses(q)
    everything = np.concatenate(list(rest.values()))
    lo_all, hi_all = everything.min(0), everything.max(0)
    for link in model.parts:
        np.testing.assert_allclose(poses[link], urdf.get_transform(link, urdf.base_link), atol=1e-12)
        lo, hi = rest[link].min(0), rest[link].max(0)
        truth = (rest[link] - (lo + hi) / 2) / np.linalg.norm(hi - lo) + 0.5  # the definition
        label = apply(model.T_nocs_link(link) @ np.linalg.inv(poses[link]), observed[link])
        np.testing.assert_allclose(label, truth, atol=1e-9, err_msg=f"{name} {link}")
        naocs = (rest[link] - (lo_all + hi_all) / 2) / np.linalg.norm(hi_all - lo_all) + 0.5
        label = apply(model.T_naocs_link(link) @ np.linalg.inv(poses[link]), observed[link])
        np.testing.assert_allclose(label, naocs, atol=1e-9, err_msg=f"{name} {link} (NAOCS)")
    # the joints moved the parts: the posed object's box is not the one the labels are defined on
    moved = np.concatenate(list(observed.values()))
    assert np.linalg.norm(np.ptp(moved, axis=0)) > 1.05 * np.linalg.norm(hi_all - lo_all)


@pytest.mark.real
def test_box2_matches_the_seed_norm_factors(models, real_data):
    """The seed's corner_pts are in the raw FBX frame; box2.urdf's frame is a permutation of it, so
    the diagonals (norm_factors) agree and the extents agree after (x, y, z) <- (z, x, y)."""
    metas = json.loads((real_data / "seed_faom/urdf_metas.json").read_text())["urdf_metas"]
    meta = next(m for m in metas if m["object_name"] == "box2")
    assert meta["link_names"] == ["base_link", "link1"]
    seed = norms_from_urdf_meta(meta)
    model = models["box2"]
    ours = [model.object_norm, model.part_norms["base_link"], model.part_norms["link1"]]
    for mine, theirs in zip(ours, seed, strict=True):
        assert mine.norm_factor == pytest.approx(theirs.norm_factor, rel=5e-4)
        np.testing.assert_allclose(mine.extents, theirs.extents[[2, 0, 1]], atol=2e-4)
        np.testing.assert_allclose(mine.center, theirs.center[[2, 0, 1]], atol=2e-4)
