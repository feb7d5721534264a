"""Placement and physics: convex decomposition cache, physics frames and masses, scenes on real
desks checked on the visual meshes without the physics engine, determinism, bad input."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest
import trimesh
from scipy.spatial import ConvexHull
from shapely.geometry import Polygon

from reart_data.collision import DecompositionParams, convex_pieces, merged_mesh
from reart_data.model import ArticulatedModel, Joint, Link
from reart_data.rgbd import list_frames, load_frame
from reart_data.transforms import apply, axis_angle, make_T
from samert.collision import MeshProbe, box_penetration, penetration_depth, surface_points
from samert.desk import Desk, find_desk
from samert.library import ModelEntry, load_library
from samert.obstacles import Obstacle
from samert.physics import PhysicsWorld, physics_urdf, piece_inertia
from samert.placement import PlacementError, PlacementParams, ScenePlacer, prepare_model
from samert.plausibility import check_scene
from samert.scene import PlacedInstance, Scene

FAST = DecompositionParams.fast()
CATEGORIES = ("stapler", "box", "laptop", "eyeglasses")
SCALES = {"stapler": (0.10, 0.20), "box": (0.10, 0.25), "laptop": (0.25, 0.35), "eyeglasses": (0.12, 0.17)}


def _outside(points: np.ndarray, pieces) -> np.ndarray:
    """Distance (lower bound) of points outside the union of convex pieces; <= 0 inside."""
    d = np.full(len(points), np.inf)
    for p in pieces:
        eq = ConvexHull(p.vertices).equations
        d = np.minimum(d, (points @ eq[:, :3].T + eq[:, 3]).max(axis=1))
    return d


def _u_mesh() -> trimesh.Trimesh:
    """A U-shaped (concave) solid, 1 x 0.3 x 0.6 units: a floor and two walls."""
    parts = [trimesh.creation.box([1.0, 0.3, 0.1], transform=make_T(t=[0, 0, 0.05])),
             trimesh.creation.box([0.1, 0.3, 0.6], transform=make_T(t=[-0.45, 0, 0.3])),
             trimesh.creation.box([0.1, 0.3, 0.6], transform=make_T(t=[0.45, 0, 0.3]))]
    return trimesh.boolean.union(parts, engine="manifold")


# ------------------------------------------------------------------------------- decomposition

def test_decomposition_is_not_one_hull_covers_every_face_and_is_cached(tmp_path):
    mesh = _u_mesh()
    first = convex_pieces(mesh, FAST, cache=tmp_path, name="u")
    assert not first.cached
    assert len(first.pieces) >= 3, "a U shape needs at least three convex pieces"
    # the pieces together are much smaller than the single hull (the notch stays free)
    assert sum(p.volume for p in first.pieces) < 0.8 * mesh.convex_hull.volume
    # every point of the surface lies in a piece (refit), lowest points agree exactly
    pts = trimesh.sample.sample_surface(mesh, 20000, seed=1)[0]
    assert _outside(pts, first.pieces).max() < 1e-9
    assert first.points[:, 2].min() == pytest.approx(mesh.vertices[:, 2].min(), abs=1e-12)
    # cached: same content -> same entry; a changed vertex -> another key; nothing half-written
    again = convex_pieces(mesh.copy(), FAST, cache=tmp_path, name="u")
    assert again.cached and again.key == first.key and len(again.pieces) == len(first.pieces)
    for a, b in zip(first.pieces, again.pieces, strict=True):
        assert np.array_equal(a.vertices, b.vertices)
    moved = mesh.copy()
    moved.vertices[0] += 1e-6
    assert convex_pieces(moved, FAST, cache=tmp_path).key != first.key
    entries = [p for p in tmp_path.rglob("*") if p.is_dir() and len(p.name) == 64]
    assert len(entries) == 2
    assert not [p for p in tmp_path.rglob(".*")], "temporary folders left behind"
    meta = json.loads((Path(first.obj_paths[0]).parent / "meta.json").read_text())
    assert meta["key"] == first.key and meta["pieces"] == len(first.pieces)
    # a broken entry is recomputed, not trusted
    (Path(first.obj_paths[0]).parent / "pieces.npz").write_bytes(b"broken")
    assert not convex_pieces(mesh, FAST, cache=tmp_path).cached


def test_flat_sheet_gets_a_thickness():
    sheet = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    pieces = convex_pieces(sheet, FAST, cache=None).pieces
    thick = max(np.ptp(p.vertices[:, 2]) for p in pieces)
    assert thick == pytest.approx(FAST.min_thickness * np.sqrt(2), rel=1e-6)


# ------------------------------------------------------------------------------------ physics

def _hinge_model() -> ArticulatedModel:
    """A base box (root link, its centre of mass off the link origin), a fixed handle and a lid
    on a revolute hinge, model units."""
    base = trimesh.creation.box([1.0, 0.6, 0.2], transform=make_T(t=[0.2, 0, 0.1]))
    handle = trimesh.creation.box([0.1, 0.1, 0.1], transform=make_T(t=[0.0, 0.0, 0.05]))
    lid = trimesh.creation.box([0.8, 0.5, 0.1], transform=make_T(t=[0.0, 0.3, 0.05]))
    links = [Link("base", (base,)), Link("handle", (handle,)), Link("lid", (lid,))]
    joints = [Joint("fix", "fixed", "base", "handle", make_T(axis_angle([0, 0, 1], 0.3), [0.65, 0.0, 0.0]),
                    [1, 0, 0]),
              Joint("hinge", "revolute", "base", "lid", make_T(t=[0.2, 0.3, 0.2]), [1, 0, 0], 0.0, 2.0)]
    return ArticulatedModel(links, joints, name="hinge")


def test_physics_frames_masses_and_rigid_hold(tmp_path):
    model = _hinge_model()
    pieces = {n: convex_pieces(merged_mesh(model.links[n].meshes), FAST, cache=tmp_path) for n in model.parts}
    q = {"hinge": 0.6}
    masses = {}
    for scale in (0.1, 0.3):
        inert = piece_inertia(pieces["base"], scale, 500.0)
        assert inert.mass == pytest.approx(500.0 * 0.12 * scale ** 3, rel=1e-6)   # 1 x 0.6 x 0.2 units
        masses[scale] = inert.mass
    assert masses[0.3] / masses[0.1] == pytest.approx(27.0, rel=1e-9)

    scale = 0.15
    poses = model.link_poses(q)
    with PhysicsWorld() as world:
        world.reset()
        T0 = make_T(axis_angle([0, 0, 1], 0.4), [0.05, -0.02, 0.01 + 0.3 * scale])
        body = world.add(physics_urdf(model, pieces, scale, q), T0)
        # pybullet's base pose is the centre of mass frame, not the URDF frame of the root link
        assert np.linalg.norm(body.T_base_com[:3, 3] - [0.2 * scale, 0, 0.1 * scale]) < 1e-6
        T_model, T_links = world.poses(body)
        for n in model.links:   # before stepping: exactly the pose we asked for
            T = poses[n].copy()
            T[:3, 3] *= scale
            np.testing.assert_allclose(T_links[n], T0 @ T, atol=1e-6)
        res = world.settle()
        assert res.settled and res.steps < world.params.max_steps
        T_model, T_links = world.poses(body)
        for n in model.links:   # joints held: links keep the sampled state relative to the root
            T = poses[n].copy()
            T[:3, 3] *= scale
            np.testing.assert_allclose(T_links[n], T_model @ T, atol=2e-6)
        low = min(apply(T_links[n] @ np.diag([scale] * 3 + [1]), model.links[n].vertices)[:, 2].min()
                  for n in model.parts)
        assert 0.0 <= low < 0.002        # resting on the plane: pybullet's 1 mm collision margin


def test_contacts_tell_stacked_and_intersecting_bodies(tmp_path):
    """The signals the placer rejects on: a body on another body has no desk contact; bodies
    placed into each other report contacts deeper than 1 mm."""
    model = _hinge_model()
    pieces = {n: convex_pieces(merged_mesh(model.links[n].meshes), FAST, cache=tmp_path) for n in model.parts}
    urdf = physics_urdf(model, pieces, 0.1, {"hinge": 0.0})
    with PhysicsWorld() as world:
        world.reset()
        low = world.add(urdf, make_T(t=[0, 0, 0.0015]))
        high = world.add(urdf, make_T(t=[0.0, 0.0, 0.05]))
        res = world.settle()
        assert res.settled
        on_ground = {b.id: any(o == world.ground and d <= 0.001 for o, d in world.contacts(b))
                     for b in (low, high)}
        assert on_ground == {low.id: True, high.id: False}
        assert any(o == low.id for o, _ in world.contacts(high))
        world.reset()
        a = world.add(urdf, make_T(t=[0, 0, 0.0015]))
        world.add(urdf, make_T(t=[0.02, 0.0, 0.0015]))      # 2 cm apart: boxes 10 cm long overlap
        pb.performCollisionDetection(physicsClientId=world.client)
        assert min(d for _, d in world.contacts(a)) < -0.001


# ----------------------------------------------------------------------------- real scenes

@pytest.fixture(scope="module")
def desks(real_data) -> list[Desk]:
    root = real_data / "backgrounds"
    out = []
    for folder, layout, pattern in (("ucn_tabletop", "ucn", None), ("ycbvideo_posecnn", "ycbv", None),
                                    ("formats", "tum", "TUM*")):
        for path in list_frames(root / folder, layout, pattern)[:5]:
            desk = find_desk(load_frame(path, layout))
            desk.name = f"{folder}/{desk.name}"
            out.append(desk)
    return out


@pytest.fixture(scope="module")
def entries(real_data) -> list[ModelEntry]:
    return [e for e in load_library(real_data / "articulated") if e.category in CATEGORIES]


@pytest.fixture(scope="module")
def placer(entries):
    with ScenePlacer(entries, PlacementParams(size_m=SCALES, decomposition=FAST)) as p:
        p.prepared()
        yield p


@pytest.fixture(scope="module")
def scenes(placer, desks):
    out = []
    for k in range(14):
        desk = desks[[0, 1, 2, 3, 4, 5, 6, 9, 10][k % 9]]
        try:
            out.append((placer.place(desk, seed=100 + k, sample_index=k), desk))
        except PlacementError:
            continue
    return out


def test_real_scenes_rest_on_the_desk_without_interpenetration(placer, scenes):
    assert len(scenes) >= 12
    models = {m.entry.id: m.model for m in placer.prepared()}
    n_instances, floats, pens = 0, [], []
    for scene, desk in scenes:
        check = check_scene(scene, desk, models)
        assert not check.faults(max_float_m=0.003, max_penetration_m=0.002), (scene.background_id, scene.seed)
        assert check.joints_ok
        floats.append(check.max_float_m)
        pens.append(check.max_penetration_m)
        n_instances += len(scene.instances)
        assert scene.tries >= 1 and scene.stats["steps"] > 0
        assert scene.stats["steps"] <= scene.tries * placer.params.physics.max_steps
        for inst in scene.instances:
            model = models[inst.model_id]
            assert set(inst.T_cam_link) == set(model.links)
            assert set(inst.joint_state) == set(model.movable_joints)
            lo, hi = placer.params.size_m[inst.category]
            assert lo - 1e-9 <= inst.m_per_unit * model.object_norm.diagonal <= hi + 1e-9
            for T in (inst.T_cam_model, *inst.T_cam_link.values()):   # rigid
                np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6)
            # recorded link poses agree with the model's kinematics at the recorded state
            poses = model.link_poses(inst.joint_state)
            for n, T in inst.T_cam_link.items():
                want = poses[n].copy()
                want[:3, 3] *= inst.m_per_unit
                np.testing.assert_allclose(T, inst.T_cam_model @ want, atol=1e-5)
        # the round trip through the Scene record keeps everything
        again = Scene.from_dict(json.loads(json.dumps(scene.to_dict())))
        assert again.to_dict() == scene.to_dict()
    assert n_instances >= 40
    assert max(floats) < 0.003 and max(pens) < 0.002


def test_same_seed_same_scene_bit_for_bit(placer, desks, entries):
    desk = desks[3]
    a = placer.place(desk, seed=7)
    placer.place(desks[0], seed=8)               # another scene in between
    b = placer.place(desk, seed=7)
    with ScenePlacer(entries, placer.params) as fresh:   # another pybullet client
        c = fresh.place(desk, seed=7)
    strip = [_strip(s) for s in (a, b, c)]
    assert strip[0] == strip[1] == strip[2]
    assert _strip(placer.place(desk, seed=9)) != strip[0]


def _strip(scene: Scene) -> str:
    d = scene.to_dict()
    d["stats"] = {k: v for k, v in d["stats"].items() if k in ("steps", "rejected", "placed")}
    return json.dumps(d, sort_keys=True)


def test_the_check_finds_floating_and_interpenetration(placer, scenes):
    """The engine-independent check can fail: move settled instances and measure again."""
    models = {m.entry.id: m.model for m in placer.prepared()}
    scene, desk = next((s, d) for s, d in scenes if len(s.instances) >= 2)
    up = np.asarray(desk.T_cam_desk)[:3, 2]   # desk normal in the camera frame

    def moved(inst: PlacedInstance, d: np.ndarray) -> PlacedInstance:
        return inst.moved(make_T(t=d))

    def only(*instances) -> Scene:
        return dataclasses.replace(scene, instances=instances)

    a, b = scene.instances[:2]
    base = check_scene(only(a), desk, models).instances[0].float_m
    lifted = check_scene(only(moved(a, 0.010 * up)), desk, models).instances[0]
    assert lifted.float_m == pytest.approx(base + 0.010, abs=1e-6)
    sunk = check_scene(only(moved(a, -0.005 * up)), desk, models).instances[0]
    assert sunk.float_m == 0.0 and sunk.desk_penetration_m == pytest.approx(0.005 - base, abs=1e-6)
    # push b into a: along the line between their centres until the meshes overlap
    ca, cb = a.T_cam_model[:3, 3], b.T_cam_model[:3, 3]
    d = (ca - cb) - np.dot(ca - cb, up) * up
    step = d / np.linalg.norm(d) * 0.005
    for k in range(1, 120):
        check = check_scene(only(a, moved(b, k * step)), desk, models)
        if check.pair_penetration_m[(a.instance_id, b.instance_id)] > 0.002:
            break
    else:
        pytest.fail("pushing one instance into another never registered as interpenetration")
    assert any("interpenetrate" in f for f in check.faults())


def test_penetration_depth_of_known_shapes():
    a = trimesh.creation.box([0.1, 0.1, 0.1])
    for gap in (0.01, -0.004, -0.02):
        b = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
        b.apply_translation([0.1 + gap, 0.0, 0.0])
        depth = penetration_depth(a, b, spacing=0.002, reach=0.03)
        if gap > 0:
            assert depth == 0.0
        else:
            assert depth == pytest.approx(-gap, abs=0.002)
    probe = MeshProbe(a)
    pts = surface_points(a, 0.002)
    T_box = make_T(t=[0.0, 0.0, 0.05 + 0.1 - 0.003])      # a 0.2 m box 3 mm into the top face
    assert box_penetration(probe, pts, T_box, [0.2, 0.2, 0.2], 0.002, 0.02) == pytest.approx(0.003, abs=1e-6)
    T_far = make_T(t=[0.0, 0.0, 0.3])
    assert box_penetration(probe, pts, T_far, [0.2, 0.2, 0.2], 0.002, 0.02) == 0.0


# ---------------------------------------------------------------------------------- bad input

def test_model_too_big_is_skipped_with_its_name(entries, desks):
    params = PlacementParams(size_m={**SCALES, "laptop": (3.0, 4.0)}, decomposition=FAST,
                             objects_per_image=(3, 3))
    with ScenePlacer(entries, params) as p:
        scene = p.place(desks[0], seed=1)
    assert "laptop_10040" in scene.stats["skipped_models"]
    assert "too big" in scene.stats["skipped_models"]["laptop_10040"]
    assert scene.instances and all(i.model_id != "laptop_10040" for i in scene.instances)


def test_desk_without_room_names_the_frame(entries, desks):
    d = desks[0]
    x0, y0, x1, y1 = d.support.bounds
    wall = Obstacle(((x0 + x1) / 2, (y0 + y1) / 2), (x1 - x0 + 0.1, y1 - y0 + 0.1), 0.0, 0.2)
    full = Desk("full_desk", d.normal, d.offset, d.T_cam_desk, d.support, [wall])
    tiny = Desk("tiny_desk", d.normal, d.offset, d.T_cam_desk,
                Polygon([(0, 0), (0.04, 0), (0.04, 0.04), (0, 0.04)]))
    with ScenePlacer(entries, PlacementParams(size_m=SCALES, decomposition=FAST)) as p:
        with pytest.raises(PlacementError, match="full_desk: no free room"):
            p.place(full, seed=0)
        with pytest.raises(PlacementError, match="tiny_desk: no model fits") as err:
            p.place(tiny, seed=0)
        assert "stapler_103299" in str(err.value)
        scene = p.place(d, seed=0)       # and it carries on with the next desk
        assert scene.instances


def test_unusable_models_are_left_out_with_a_reason(entries, tmp_path):
    bad = tmp_path / "broken" / "model.urdf"
    bad.parent.mkdir()
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='fixed'><parent link='a'/>"
                   "<child link='missing'/></joint></robot>")
    models = [*entries[:1], ModelEntry("broken", "stapler", bad), ModelEntry("fridge", "refrigerator",
                                                                               entries[0].urdf)]
    with ScenePlacer(models, PlacementParams(size_m=SCALES, decomposition=FAST)) as p:
        assert [m.entry.id for m in p.prepared()] == [entries[0].id]
    assert "missing" in p.excluded["broken"]
    assert "no size range for category 'refrigerator'" in p.excluded["fridge"]


def test_a_ten_centimetre_stapler_is_stable(entries):
    """Small instances at 1/240 s: lands, settles well before the cap, nothing sinks."""
    stapler = next(e for e in entries if e.category == "stapler")
    prep = prepare_model(stapler, PlacementParams(size_m=SCALES, decomposition=FAST))
    scale = 0.10 / prep.diagonal
    with PhysicsWorld() as world:
        for k, q in enumerate(({}, {n: prep.model.joints[n].upper for n in prep.model.movable_joints})):
            world.reset()
            pts = prep.collision_points(q, scale)
            T0 = make_T(axis_angle([0, 0, 1], 0.3 * k), [0, 0, 0.02 - pts[:, 2].min()])
            body = world.add(physics_urdf(prep.model, prep.pieces, scale, q), T0)
            assert body.mass < 0.05
            res = world.settle()
            assert res.settled and res.steps < 400
            _, T_links = world.poses(body)
            low = min(apply(T_links[n], prep.pieces[n].points * scale)[:, 2].min() for n in prep.pieces)
            assert 0.0 < low < 0.0015


def test_job_config_placement_drives_the_placer(desks):
    """The job config's placement section (sizes per category, drop height, tries) on bundled models."""
    from samert.config import JobConfig

    root = Path(__file__).resolve().parents[1] / "assets" / "models"
    entries = [e for e in load_library(root) if e.id in ("box_01", "stapler_01", "drawer_02")]
    cfg = JobConfig().placement
    params = PlacementParams.from_config(cfg, decomposition=FAST)
    assert params.drop_height_m == cfg.drop_height_m and params.max_tries == cfg.max_tries
    with ScenePlacer(entries, params) as p:
        models = {m.entry.id: m.model for m in p.prepared()}
        for seed in range(3):
            scene = p.place(desks[seed], seed=seed)
            assert cfg.objects_per_image[0] <= scene.stats["requested"] <= cfg.objects_per_image[1]
            check = check_scene(scene, desks[seed], models)
            assert not check.faults(), check.faults()
            for inst in scene.instances:
                lo, hi = cfg.size_m[inst.category]
                assert lo - 1e-9 <= inst.m_per_unit * models[inst.model_id].object_norm.diagonal <= hi + 1e-9
