"""bench/generate.py's Cycles comparison: the scenes it hands to Blender's process
(``bench/blender_scene.py``, numpy and bpy only) arrive whole. That Cycles then draws them where
the pipeline does is the bench's own check, printed with its figures (object-pixel IoU, ids and
depth against the pipeline's render): Blender is an optional environment (``make
bench-blender-env``) that the tests, which may not skip on CI, do not install."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pytest

from reart_data.render import RenderItem, RenderMesh

BENCH = Path(__file__).resolve().parents[1] / "bench"
sys.path.append(str(BENCH))  # appended: bench/ must not shadow any installed module

import blender_scene  # noqa: E402
import generate  # noqa: E402


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> dict:
    """The bundled-assets job's first scene as bench/generate.py takes it, plus one textured item
    (the bundled scenes' meshes carry vertex colours)."""
    from samert.config import load_config

    tmp = tmp_path_factory.mktemp("bench")
    cfg = load_config(generate.config(argparse.Namespace(images=1, reuse=1, real=False), tmp))
    sc = generate.pipeline_scenes(cfg, 1)[0]
    rng = np.random.default_rng(0)
    quad = RenderMesh(vertices=[[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]], faces=[[0, 2, 1], [0, 3, 2]],
                      normals=[[0, 0, -1]] * 4, uv=[[0, 0], [1, 0], [1, 1], [0, 1]],
                      texture=rng.integers(0, 256, (8, 16, 3), dtype=np.uint8), base_color=(0.2, 0.3, 0.4, 1.0))
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 3.0]
    return sc | {"items": [*sc["items"], RenderItem(quad, T, instance_id=99)]}


def test_scene_round_trip_through_npz(scene, tmp_path):
    """Every array of every item (mesh, normals, colours or uv + texture, pose), the ids, colours,
    camera, lights and ambient come back bit for bit, from a file read without pickles."""
    path = tmp_path / "scenes.npz"
    blender_scene.save_scenes([scene, scene], path)
    back = blender_scene.load_scenes(path)  # allow_pickle=False inside
    assert len(back) == 2
    for got in back:
        K = scene["intrinsics"]
        assert got["intrinsics"] == {k: getattr(K, k) for k in blender_scene.INTRINSICS}
        assert got["ambient"] == [float(a) for a in scene["ambient"]]
        assert len(got["lights"]) == len(scene["lights"]) > 0
        for g, lt in zip(got["lights"], scene["lights"], strict=True):
            assert g["direction"] == list(lt.direction) and g["color"] == list(lt.color)
            assert g["intensity"] == lt.intensity
        assert len(got["items"]) == len(scene["items"])
        for g, it in zip(got["items"], scene["items"], strict=True):
            assert g["instance_id"] == it.instance_id
            assert g["base_color"] == list(it.mesh.base_color)
            np.testing.assert_array_equal(g["T_cam_obj"], it.T_cam_obj)
            for name in blender_scene.MESH_ARRAYS:
                a = getattr(it.mesh, name)
                assert (name in g) == (a is not None), name
                if a is not None:
                    assert g[name].dtype == a.dtype and g[name].shape == a.shape
                    np.testing.assert_array_equal(g[name], a)
    kinds = {("texture" in g) + 2 * ("colors" in g) for g in back[0]["items"]}
    assert {1, 2} <= kinds  # both a textured and a vertex-coloured item went through
