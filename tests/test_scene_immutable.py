"""The Scene is self-contained and immutable (issue 17): camera and desk plane inside, frozen
records, new scenes by ``dataclasses.replace``; a sample is ``make(scene, frame)``. And the
placement size range's old config name ``scale_m`` still reads, with a warning."""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path

import numpy as np
import pytest

from reart_data.camera import Intrinsics
from reart_data.errors import InputError
from reart_data.frame import RGBDFrame
from reart_data.labels import scale_T
from reart_data.model import ArticulatedModel
from reart_data.transforms import axis_angle, make_T
from samert.config import JobConfig
from samert.scene import DeskPlane, LightSpec, PlacedInstance, Scene

BOX = Path(__file__).resolve().parents[1] / "assets" / "models" / "box" / "box_01" / "model.urdf"
K = Intrinsics(80.0, 80.0, 31.5, 23.5, 64, 48)


def _instance() -> PlacedInstance:
    """The bundled box, 0.5 m per model unit, 0.6 m in front of the camera, its lid a little open."""
    model = ArticulatedModel.from_urdf(BOX)
    q = {model.movable_joints[0]: 0.2}
    T = make_T(axis_angle([1, 0, 0], 0.4), [0.0, 0.0, 0.6])
    return PlacedInstance(1, "box_01", str(BOX), "box", 0.5, q, T,
                          {n: T @ scale_T(P, 0.5) for n, P in model.link_poses(q).items()})


def _scene(**over) -> Scene:
    kw = dict(sample_index=3, seed=11, background_id="bg", intrinsics=K,
              desk_plane=DeskPlane([0.0, -1.0, 0.0], 0.1), instances=[_instance()],
              lights=[LightSpec((0.0, 0.5, 1.0), (1.0, 1.0, 1.0), 0.8)], background_info={"name": "x"})
    return Scene(**(kw | over))


def test_scene_and_its_instances_cannot_be_changed_in_place():
    scene = _scene()
    inst = scene.instances[0]
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.sample_index = 4
    with pytest.raises(dataclasses.FrozenInstanceError):
        inst.m_per_unit = 2.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.desk_plane.offset = 0.2
    for arr in (inst.T_cam_model, inst.T_cam_link["link1"], scene.desk_plane.normal):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 1.0
    assert isinstance(scene.instances, tuple) and isinstance(scene.lights, tuple)
    # the record holds its own copies: the caller's arrays and lists do not reach into it
    T = np.eye(4)
    insts = [PlacedInstance(1, "m", "u", "c", 1.0, {}, T)]
    s = Scene(sample_index=0, seed=0, background_id="b", intrinsics=K, instances=insts)
    T[0, 3] = 5.0
    insts.append(insts[0])
    assert s.instances[0].T_cam_model[0, 3] == 0.0 and len(s.instances) == 1


def test_changed_scenes_are_new_ones():
    scene = _scene()
    inst = scene.instances[0]
    G = make_T(axis_angle([0, 1, 0], 0.2), [0.05, 0.0, 0.01])
    moved = inst.moved(G)
    assert moved is not inst and moved.m_per_unit == inst.m_per_unit
    np.testing.assert_array_equal(moved.T_cam_model, G @ inst.T_cam_model)
    np.testing.assert_array_equal(moved.T_cam_link["link1"], G @ inst.T_cam_link["link1"])
    before = json.dumps(scene.to_dict())
    K2 = Intrinsics(90.0, 90.0, 31.5, 23.5, 64, 48)
    other = dataclasses.replace(scene, sample_index=4, intrinsics=K2, instances=[moved])
    assert other.sample_index == 4 and other.intrinsics == K2 and isinstance(other.instances, tuple)
    assert json.dumps(scene.to_dict()) == before        # the original is untouched


def test_scene_record_round_trips_with_its_camera_and_plane():
    scene = _scene()
    again = Scene.from_dict(json.loads(json.dumps(scene.to_dict())))
    assert again.to_dict() == scene.to_dict()
    assert again.intrinsics == K
    np.testing.assert_array_equal(again.desk_plane.normal, [0.0, -1.0, 0.0])
    assert again.background_info == {"name": "x"}


def test_a_scene_holds_its_camera():
    with pytest.raises(TypeError, match="Intrinsics"):
        _scene(intrinsics=None)


def test_a_sample_is_the_scene_over_its_frame():
    """``make(scene, frame)``: the camera, desk plane and background fields of the labels are the
    scene's; a frame of another camera is refused, naming it."""
    from samert.composite import CompositeParams, SensorParams
    from samert.sample import SampleMaker, SampleParams

    depth = np.full((K.height, K.width), 1.2, np.float32)
    frame = RGBDFrame(np.full((K.height, K.width, 3), 90, np.uint8), depth, K, "flat")
    maker = SampleMaker(SampleParams(composite=CompositeParams(shadows=False), sensor=SensorParams(enabled=False)))
    scene = _scene()
    sample, _ = maker.make(scene, frame)
    lab = sample.labels
    assert lab["K"] == K.K.tolist() and lab["image"] == {"width": 64, "height": 48}
    assert lab["desk_plane"] == {"normal": [0.0, -1.0, 0.0], "offset": 0.1}
    assert lab["background"] == {"id": "bg", "name": "x"}
    assert lab["sample_index"] == 3 and lab["seed"] == 11
    assert lab["instances"][0]["scale"] == 0.5        # the label key for m_per_unit
    assert lab["instances"][0]["pixels_visible"] > 50
    other = RGBDFrame(frame.color, depth, Intrinsics(81.0, 80.0, 31.5, 23.5, 64, 48), "other")
    with pytest.raises(InputError, match="other.*intrinsics"):
        maker.make(scene, other)


def test_old_config_key_scale_m_reads_as_size_m_with_a_warning(caplog):
    with caplog.at_level(logging.WARNING, logger="samert.config"):
        cfg = JobConfig.from_dict({"placement": {"scale_m": {"default": [0.1, 0.2]}}}, "old.yaml")
    assert cfg.placement.size_m == {"default": [0.1, 0.2]}
    assert any("scale_m" in r.getMessage() and "deprecated" in r.getMessage() for r in caplog.records)
    assert "scale_m" not in cfg.to_dict()["placement"]
    with pytest.raises(InputError, match="both 'placement.size_m' and its old name"):
        JobConfig.from_dict({"placement": {"scale_m": {"default": [0.1, 0.2]},
                                           "size_m": {"default": [0.1, 0.2]}}}, "both.yaml")
    with pytest.raises(InputError, match=r"placement\.size_m\.default"):
        JobConfig.from_dict({"placement": {"scale_m": {"default": [0.3, 0.2]}}}, "bad.yaml")
