"""Samples end to end on a real background: composite, labels, shards, validate."""

from __future__ import annotations

import json
import tarfile

import numpy as np
import pybullet as pb
import pytest

from reart_data.labels import scale_T
from reart_data.rgbd import load_frame
from reart_data.shards import check_manifest, iter_samples, read_shard, save_manifest, write_shard
from reart_data.transforms import axis_angle, make_T
from reart_data.validate import validate
from samert.composite import CompositeParams, SensorParams
from samert.desk import find_desk
from samert.sample import SampleMaker, SampleParams
from samert.scene import DeskPlane, LightSpec, PlacedInstance, Scene


@pytest.fixture(scope="module")
def background(real_data):
    frame = load_frame(real_data / "backgrounds" / "ucn_tabletop" / "000000-depth.png", layout="ucn")
    return frame, find_desk(frame)


@pytest.fixture(scope="module")
def stapler(real_data):
    return str(real_data / "articulated" / "stapler_103299" / "mobility.urdf")


def _T_pb(pos, orn) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.reshape(pb.getMatrixFromQuaternion(orn), (3, 3))
    T[:3, 3] = pos
    return T


def pybullet_link_poses(urdf: str, q: dict[str, float]) -> dict[str, np.ndarray]:
    """``T_model_link`` of every link at joint states ``q``, as pybullet reads the URDF and poses
    it (its own parser and forward kinematics: the physics engine the jobs take poses from)."""
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(urdf, useFixedBase=True, flags=pb.URDF_IGNORE_COLLISION_SHAPES, physicsClientId=cid)
        names = {}
        for i in range(pb.getNumJoints(body, physicsClientId=cid)):
            info = pb.getJointInfo(body, i, physicsClientId=cid)
            names[i] = info[12].decode()
            joint = info[1].decode()
            if joint in q:
                pb.resetJointState(body, i, q.pop(joint), physicsClientId=cid)
        assert not q, f"pybullet has no joints {sorted(q)}"
        # the base's URDF frame: pybullet reports its inertial frame
        T_world_com = _T_pb(*pb.getBasePositionAndOrientation(body, physicsClientId=cid))
        T_base_com = _T_pb(*pb.getDynamicsInfo(body, -1, physicsClientId=cid)[3:5])
        T_world_base = T_world_com @ np.linalg.inv(T_base_com)
        poses = {pb.getBodyInfo(body, physicsClientId=cid)[0].decode(): np.eye(4)}
        for i, name in names.items():
            st = pb.getLinkState(body, i, computeForwardKinematics=1, physicsClientId=cid)
            poses[name] = np.linalg.inv(T_world_base) @ _T_pb(st[4], st[5])  # URDF link frame
        return poses
    finally:
        pb.disconnect(cid)


def place(maker: SampleMaker, urdf: str, desk, xy, yaw: float, size_m: float, q: dict,
          iid: int) -> PlacedInstance:
    """A model standing on the desk at desk coordinates ``xy`` (no physics: for label tests). The
    link poses come from pybullet, not from our forward kinematics, so that the joint labels
    (ours) are judged against an independent reading of the URDF, as in a job."""
    model = maker.model(urdf)
    q = model.clip_state(q)
    lo, hi = model.mesh_at(q).bounds
    scale = size_m / float(np.linalg.norm(hi - lo))
    T_desk_model = make_T(axis_angle([0, 0, 1], yaw), [xy[0], xy[1], -lo[2] * scale])
    T_cam_model = desk.T_cam_desk @ T_desk_model
    assert all(model.joints[n].mimic is None for n in model.joints), "pybullet does not follow mimic joints"
    poses = pybullet_link_poses(urdf, dict(q))
    assert set(poses) == set(model.links)
    return PlacedInstance(iid, model.name, urdf, "stapler", scale, q, T_cam_model,
                          {n: T_cam_model @ scale_T(T, scale) for n, T in poses.items()})


def scene_of(instances, frame, desk=None, seed=3, index=0) -> Scene:
    """A scene over ``frame`` (its camera) on ``desk`` (its plane; None: no desk plane)."""
    return Scene(sample_index=index, seed=seed, background_id="ucn/000000", intrinsics=frame.intrinsics,
                 desk_plane=None if desk is None else DeskPlane.of(desk), instances=instances,
                 lights=[LightSpec((0.2, 0.7, 0.6), (1, 0.95, 0.9), 0.8)], ambient=(0.4, 0.4, 0.4))


def exact_params(shadows: bool = True) -> SampleParams:
    return SampleParams(composite=CompositeParams(shadows=shadows), sensor=SensorParams(enabled=False))


def test_samples_validate_and_a_corrupted_label_fails(background, stapler, tmp_path):
    frame, desk = background
    maker = SampleMaker(exact_params())
    c = np.asarray(desk.support.representative_point().coords[0])
    samples = []
    for i, (dx, yaw, open_) in enumerate([(0.0, 0.3, 0.2), (0.12, 2.0, 0.5), (-0.1, -1.0, 0.0)]):
        model = maker.model(stapler)
        joint = model.movable_joints[0]
        inst = place(maker, stapler, desk, c + [dx, 0.02 * i], yaw, 0.16, {joint: open_}, 1)
        sample, _ = maker.make(scene_of([inst], frame, desk, seed=i, index=i), frame)
        samples.append(sample)
    out = tmp_path / "ds"
    entry = write_shard(out / "000000.tar", samples)
    save_manifest(out, {"shards": [entry], "counts": {"samples": len(samples)}})
    report = validate(out)
    med, p99, n = report.nocs_stats()
    assert report.ok, report.failures
    assert n > 1000 and med < 1.0 and p99 < 3.0, (med, p99, n)
    assert len(report.joint_errors) == 3 * len(maker.model(stapler).joints)
    # our joint labels against pybullet's link poses: worst measured 0 mm / 2.3e-5 deg (pybullet's
    # float rounding), inside validate's 0.05 mm / 0.01 deg

    # Corrupt one label: a part's NOCS pose moved by 5 mm. validate must fail and say where.
    bad = tmp_path / "bad"
    samples[1].labels["instances"][0]["parts"][0]["nocs_pose"]["t"][0] += 0.005
    entry = write_shard(bad / "000000.tar", samples)
    save_manifest(bad, {"shards": [entry], "counts": {"samples": len(samples)}})
    report = validate(bad)
    assert not report.ok
    assert any("NOCS" in f for f in report.failures)


def test_real_object_in_front_hides_the_model(background, stapler):
    """Drop a model behind a real object on the desk: the real thing hides it, pixel for pixel."""
    frame, desk = background
    assert desk.obstacles, "this frame has real objects on the desk"
    ob = max(desk.obstacles, key=lambda o: o.size[0] * o.size[1] * o.height)
    cam_xy = desk.T_desk_cam[:2, 3]
    away = np.asarray(ob.center) - cam_xy
    away /= np.linalg.norm(away)
    xy = np.asarray(ob.center) + away * (max(ob.size) / 2 + 0.08)
    maker = SampleMaker(exact_params(shadows=False))
    model = maker.model(stapler)
    inst = place(maker, stapler, desk, xy, 0.5, max(0.2, ob.height * 2.5), {model.movable_joints[0]: 0.6}, 1)
    scene = scene_of([inst], frame, desk)
    sample, _ = maker.make(scene, frame)
    render = maker.renderer(scene.intrinsics).render(maker.render_items(scene))
    drawn = render.instance_id > 0
    visible = sample.instance > 0
    hidden = drawn & ~visible
    assert hidden.sum() > 100, "the real object should hide part of the model"
    assert visible.sum() > 100, "part of the model stays visible"
    # Hidden pixels: the real surface is nearer than the render by more than the margin, off the desk.
    margin = CompositeParams().margin_m
    assert (frame.depth[hidden] < render.depth[hidden] - margin).all()
    assert (sample.rgb[hidden] == frame.color[hidden]).all()
    assert np.isnan(sample.nocs[hidden]).all() and (sample.part[hidden] == 0).all()
    assert np.allclose(sample.depth[hidden], frame.depth[hidden], equal_nan=True)
    # Visible pixels carry the rendered depth (sensor model off).
    assert np.allclose(sample.depth[visible], render.depth[visible])
    real = np.isfinite(frame.depth) & visible
    near_real = frame.depth[real] < render.depth[real] - margin
    assert not near_real.any() or near_real.mean() < 0.05  # only desk-plane pixels may be "in front"


def test_reader_names_the_bad_file(background, stapler, tmp_path):
    frame, desk = background
    maker = SampleMaker(exact_params(shadows=False))
    c = np.asarray(desk.support.representative_point().coords[0])
    model = maker.model(stapler)
    inst = place(maker, stapler, desk, c, 0.0, 0.15, {model.movable_joints[0]: 0.1}, 1)
    samples = []
    for i in range(2):
        s, _ = maker.make(Scene(sample_index=i, seed=i, background_id="ucn/000000",
                                intrinsics=frame.intrinsics, instances=[inst]), frame)
        s.key = f"{i:08d}"
        samples.append(s)
    path = tmp_path / "000000.tar"
    write_shard(path, samples)
    assert [s.key for s in read_shard(path)] == ["00000000", "00000001"]
    # Truncated mid-file.
    data = path.read_bytes()
    cut = tmp_path / "cut.tar"
    cut.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(Exception, match="cut.tar"):
        list(read_shard(cut))
    assert [s.key for s in read_shard(cut, skip_bad=True)] == ["00000000"]
    # A sample with a missing member.
    holed = tmp_path / "holed.tar"
    with tarfile.open(path) as src, tarfile.open(holed, "w") as dst:
        for info in src:
            if info.name != "00000001.nocs.exr":
                dst.addfile(info, src.extractfile(info))
    with pytest.raises(Exception, match="00000001 has no member nocs.exr"):
        list(read_shard(holed))
    assert [s.key for s in read_shard(holed, skip_bad=True)] == ["00000000"]
    # A manifest that does not match its shards.
    ds = tmp_path / "ds"
    ds.mkdir()
    (ds / "000000.tar").write_bytes(data)
    wrong = {"name": "000000.tar", "samples": 2, "bytes": len(data), "sha256": "0" * 64}
    save_manifest(ds, {"shards": [wrong], "counts": {"samples": 2}})
    assert any("checksum" in p for p in check_manifest(ds))
    assert len(list(iter_samples(ds))) == 2
    manifest = json.loads((ds / "manifest.json").read_text())
    assert manifest["schema"].startswith("reart-data/manifest")


def test_same_scene_same_bytes(background, stapler):
    """Two makers (fresh caches, fresh GL contexts) give byte-identical shard members."""
    from reart_data.shards import encode_sample

    frame, desk = background
    c = np.asarray(desk.support.representative_point().coords[0])
    out = []
    for _ in range(2):
        maker = SampleMaker(SampleParams())  # sensor model on: its noise is seeded by the scene
        model = maker.model(stapler)
        inst = place(maker, stapler, desk, c, 0.7, 0.15, {model.movable_joints[0]: 0.3}, 1)
        sample, _ = maker.make(scene_of([inst], frame, desk, seed=11), frame)
        out.append(encode_sample(sample))
    assert out[0].keys() == out[1].keys()
    for k in out[0]:
        assert out[0][k] == out[1][k], f"member {k} differs"
