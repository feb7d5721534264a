"""ArticulatedModel on the real models: loading, forward kinematics, box2's FBX frames, bad input."""

from __future__ import annotations

import json
import logging
import time
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from reart_data.errors import InputError
from reart_data.model import ArticulatedModel, Joint, Link
from reart_data.transforms import apply, invert

PARTNET = ["box_100676", "eyeglasses_101287", "laptop_10040", "microwave_7128", "refrigerator_11846",
           "stapler_103299", "storagefurniture_46236", "table_drawers_32052", "trashcan_102209"]

# name: (links, joint type counts, parts) as read from each mobility.urdf
EXPECTED = {
    "box_100676": (6, {"revolute": 4, "fixed": 1}, 5),
    "eyeglasses_101287": (4, {"revolute": 2, "fixed": 1}, 3),
    "laptop_10040": (3, {"revolute": 1, "fixed": 1}, 2),
    "microwave_7128": (7, {"revolute": 1, "prismatic": 1, "continuous": 3, "fixed": 1}, 6),
    "refrigerator_11846": (6, {"revolute": 2, "fixed": 3}, 5),
    "stapler_103299": (4, {"revolute": 2, "fixed": 1}, 3),
    "storagefurniture_46236": (4, {"revolute": 1, "prismatic": 1, "fixed": 1}, 3),
    "table_drawers_32052": (9, {"prismatic": 7, "fixed": 1}, 8),
    "trashcan_102209": (5, {"revolute": 1, "fixed": 3}, 4),
}


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("reart-cache")


@pytest.fixture(scope="module")
def models(real_data: Path, cache: Path) -> dict[str, ArticulatedModel]:
    """Every real model, loaded once (FBX converted into a fresh cache)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("REART_CACHE_DIR", str(cache))
        out = {n: ArticulatedModel.from_urdf(real_data / "articulated" / n / "mobility.urdf")
               for n in PARTNET}
        out["box2"] = ArticulatedModel.from_urdf(real_data / "seed_faom" / "box2" / "box2.urdf")
    return out


def urdf_joint(model: ArticulatedModel, name: str) -> dict:
    """The joint as written in the file, read with the standard library (independent of the loader)."""
    for j in ET.parse(model.source).getroot().iter("joint"):
        if j.get("name") == name:
            origin = j.find("origin")
            origin = {} if origin is None else origin.attrib
            axis = j.find("axis")
            return {
                "xyz": np.array(origin.get("xyz", "0 0 0").split(), float),
                "rpy": np.array(origin.get("rpy", "0 0 0").split(), float),
                "axis": np.array(("1 0 0" if axis is None else axis.get("xyz")).split(), float),
            }
    raise KeyError(name)


def axis_line_from_file(model: ArticulatedModel, name: str, q: dict) -> tuple[np.ndarray, np.ndarray]:
    """Axis point and unit direction in the model frame: parent pose x the file's origin and axis."""
    raw = urdf_joint(model, name)
    R = Rotation.from_euler("xyz", raw["rpy"]).as_matrix()  # URDF rpy: fixed axes x, y, z
    T_model_parent = model.link_poses(q)[model.joints[name].parent]
    point = apply(T_model_parent, raw["xyz"])
    direction = T_model_parent[:3, :3] @ R @ (raw["axis"] / np.linalg.norm(raw["axis"]))
    return point, direction


def subtree(model: ArticulatedModel, link: str) -> list[str]:
    out = [link]
    for j in model.child_joints[link]:
        out += subtree(model, j.child)
    return out


def model_vertices(model: ArticulatedModel, link: str, q: dict) -> np.ndarray:
    return apply(model.link_poses(q)[link], model.links[link].vertices)


# ------------------------------------------------------------------------------------- loading


@pytest.mark.real
@pytest.mark.parametrize("name", PARTNET)
def test_partnet_model_loads_with_expected_structure(models, name):
    model = models[name]
    n_links, types, n_parts = EXPECTED[name]
    assert len(model.links) == n_links
    assert Counter(j.type for j in model.joints.values()) == Counter(types)
    assert len(model.parts) == n_parts
    assert model.root == "base" and not model.links["base"].has_geometry
    assert [model.part_ids[p] for p in model.parts] == list(range(1, n_parts + 1))
    # topological order: every joint's parent comes before its child
    rank = {n: i for i, n in enumerate(model.link_order)}
    assert all(rank[j.parent] < rank[j.child] for j in model.joints.values())
    # PartNet-Mobility root: fixed joint rpy (pi/2, 0, -pi/2) takes the meshes' Y-up to the model's Z-up
    (body,) = [j.child for j in model.child_joints["base"]]
    np.testing.assert_allclose(model.link_poses()[body][:3, :3] @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    for joint in model.joints.values():
        if joint.movable:
            assert abs(np.linalg.norm(joint.axis) - 1.0) < 1e-12
    for link in model.links.values():
        for mesh in link.meshes:
            assert len(mesh.faces) > 0 and np.isfinite(mesh.vertices).all()
            if mesh.visual.kind == "texture":
                assert len(mesh.visual.uv) == len(mesh.vertices)
                assert np.asarray(mesh.visual.material.image).dtype == np.uint8
            else:
                assert mesh.visual.kind == "vertex"
                assert mesh.visual.vertex_colors.shape == (len(mesh.vertices), 4)


@pytest.mark.real
def test_model_quirks(models):
    trash = models["trashcan_102209"]
    assert trash.joints["joint_0"].type == trash.joints["joint_1"].type == "fixed"  # wheels, fixed in URDF
    assert trash.movable_joints == ("joint_2",)
    micro = models["microwave_7128"]
    knobs = [j for j in micro.joints.values() if j.type == "continuous"]
    assert len(knobs) == 3 and all(j.lower is None and j.upper is None for j in knobs)
    assert micro.joints["joint_1"].type == "prismatic"
    # rest = 0 clipped into the limits: the microwave button's range is [0.004, 0.012]
    assert micro.rest_state()["joint_1"] == pytest.approx(0.004)
    assert micro.rest_state()["joint_0"] == 0.0
    # a tree, not a chain: the body carries five joints
    body = micro.joints["joint_0"].parent
    assert len(micro.child_joints[body]) == 5
    # box_100676 ships non-unit axes: the loaded axis is the file's axis normalised
    box = models["box_100676"]
    for name in ("joint_0", "joint_1", "joint_2", "joint_3"):
        raw = urdf_joint(box, name)["axis"]
        assert np.linalg.norm(raw) < 0.97
        np.testing.assert_allclose(box.joints[name].axis, raw / np.linalg.norm(raw), atol=1e-12)
    # textures from ../images are found (they stay inside the model folder)
    stapler = models["stapler_103299"]
    assert sum(m.visual.kind == "texture" for link in stapler.links.values() for m in link.meshes) == 3


@pytest.mark.real
def test_box2_loads_fbx_and_warns_about_missing_collisions(models, real_data, cache, monkeypatch, caplog):
    box2 = models["box2"]
    assert list(box2.links) == ["base_link", "link1"] and box2.parts == ("base_link", "link1")
    (joint,) = box2.joints.values()
    assert joint.type == "revolute" and (joint.lower, joint.upper) == pytest.approx((-0.279253, 3.141593))
    for link in box2.links.values():
        kinds = {m.visual.kind for m in link.meshes}
        assert kinds == {"texture"}
        assert all(np.asarray(m.visual.material.image).shape[2] == 3 for m in link.meshes)
    # metres: the box is about 24 cm long and 3.3 cm thick
    ext = box2.object_norm.extents
    assert 0.23 < ext.max() < 0.25 and 0.03 < ext.min() < 0.035
    # a second load hits the cache: it works with no assimp on PATH, and warns for the collisions
    monkeypatch.setenv("REART_CACHE_DIR", str(cache))
    monkeypatch.setenv("PATH", "")
    with caplog.at_level(logging.WARNING, logger="reart_data"):
        again = ArticulatedModel.from_urdf(real_data / "seed_faom" / "box2" / "box2.urdf")
    missing = [r for r in caplog.records
               if "collision" in r.getMessage() and "does not exist" in r.getMessage()]
    assert len(missing) == 2
    np.testing.assert_array_equal(again.links["link1"].vertices, box2.links["link1"].vertices)


# ------------------------------------------------------------------------ forward kinematics


REVOLUTE = [("stapler_103299", "joint_1"), ("stapler_103299", "joint_0"), ("laptop_10040", "joint_1"),
            ("box_100676", "joint_1"), ("refrigerator_11846", "joint_0"), ("eyeglasses_101287", "joint_0")]


@pytest.mark.real
@pytest.mark.parametrize("name,joint", REVOLUTE)
@pytest.mark.parametrize("limit", ["lower", "upper"])
def test_revolute_joint_rotates_child_about_urdf_axis(models, name, joint, limit):
    model = models[name]
    j = model.joints[joint]
    q = getattr(j, limit)
    rest = model.rest_state()
    moved = {**rest, joint: q}
    point, direction = axis_line_from_file(model, joint, rest)
    R = Rotation.from_rotvec(direction * (q - rest[joint])).as_matrix()
    scale = model.object_norm.diagonal
    for link in subtree(model, j.child):  # the child and everything it carries
        if not model.links[link].has_geometry:
            continue
        v0 = model_vertices(model, link, rest)
        vq = model_vertices(model, link, moved)
        np.testing.assert_allclose(vq, (v0 - point) @ R.T + point, atol=1e-9 * scale)
    # points on the axis line stay fixed
    T_motion = model.link_poses(moved)[j.child] @ invert(model.link_poses(rest)[j.child])
    line = point + np.linspace(-1, 1, 5)[:, None] * scale * direction
    np.testing.assert_allclose(apply(T_motion, line), line, atol=1e-9 * scale)
    # the signed angle between a vertex's offsets from the axis equals the state change
    v0 = model_vertices(model, j.child, rest)
    vq = model_vertices(model, j.child, moved)
    off0 = v0 - point - np.outer((v0 - point) @ direction, direction)
    offq = vq - point - np.outer((vq - point) @ direction, direction)
    far = np.argmax(np.linalg.norm(off0, axis=1))
    a, b = off0[far], offq[far]
    angle = np.arctan2(np.cross(a, b) @ direction, a @ b)
    expected = np.arctan2(np.sin(q - rest[joint]), np.cos(q - rest[joint]))
    assert angle == pytest.approx(expected, abs=1e-9)
    # other links do not move
    for link in set(model.links) - set(subtree(model, j.child)):
        np.testing.assert_array_equal(model.link_poses(moved)[link], model.link_poses(rest)[link])


PRISMATIC = [("table_drawers_32052", f"joint_{i}") for i in range(7)] + [
    ("storagefurniture_46236", "joint_1"), ("microwave_7128", "joint_1")]


@pytest.mark.real
@pytest.mark.parametrize("name,joint", PRISMATIC)
def test_prismatic_joint_translates_child_along_urdf_axis(models, name, joint):
    model = models[name]
    j = model.joints[joint]
    rest = model.rest_state()
    _, direction = axis_line_from_file(model, joint, rest)
    for q in (j.lower, j.upper):
        moved = {**rest, joint: q}
        displacement = model_vertices(model, j.child, moved) - model_vertices(model, j.child, rest)
        np.testing.assert_allclose(displacement, np.broadcast_to((q - rest[joint]) * direction,
                                                                 displacement.shape), atol=1e-12)
        # the rotation does not change
        np.testing.assert_allclose(model.link_poses(moved)[j.child][:3, :3],
                                   model.link_poses(rest)[j.child][:3, :3], atol=1e-15)


@pytest.mark.real
def test_urdf_not_mobility_v2_is_the_kinematics(models, real_data):
    """stapler_103299: mobility_v2.json puts the lid hinge 0.79 units from the URDF's axis line; the
    URDF's line is the one that stays fixed."""
    model = models["stapler_103299"]
    annotation = json.loads((real_data / "articulated/stapler_103299/mobility_v2.json").read_text())
    lid = next(e for e in annotation if e["name"] == "lid")
    body = model.joints["joint_1"].parent
    T_model_body = model.link_poses()[body]
    v2_point = apply(T_model_body, lid["jointData"]["axis"]["origin"])  # mobility_v2 is in the mesh frame
    point, direction = model.joint_axis_line("joint_1")
    gap = np.linalg.norm(np.cross(v2_point - point, direction))
    assert gap == pytest.approx(0.79, abs=0.01)
    T_motion = model.link_poses({"joint_1": 1.0})["link_1"] @ invert(model.link_poses()["link_1"])
    np.testing.assert_allclose(apply(T_motion, point), point, atol=1e-12)
    moved = np.linalg.norm(apply(T_motion, v2_point) - v2_point)
    assert moved == pytest.approx(2 * gap * np.sin(0.5), rel=1e-9)


@pytest.mark.real
def test_states_rest_continuous_and_merged_mesh(models):
    micro = models["microwave_7128"]
    assert set(micro.movable_joints) == {"joint_0", "joint_1", "joint_2", "joint_3", "joint_4"}
    poses_default = micro.link_poses()
    for link, T in micro.link_poses(micro.rest_state()).items():
        np.testing.assert_array_equal(T, poses_default[link])
    # continuous: no limits, periodic
    a = micro.link_poses({"joint_2": 7.0})["link_2"]
    b = micro.link_poses({"joint_2": 7.0 - 2 * np.pi})["link_2"]
    np.testing.assert_allclose(a, b, atol=1e-12)
    assert micro.clip_state({"joint_0": 5.0, "joint_2": 50.0}) == {"joint_0": pytest.approx(np.pi / 2),
                                                                  "joint_2": 50.0}
    with pytest.raises(ValueError, match="fixed"):
        micro.link_poses({"joint_5": 0.1})
    with pytest.raises(ValueError, match="no joint"):
        micro.link_poses({"nope": 0.1})
    with pytest.raises(ValueError, match="finite"):
        micro.link_poses({"joint_0": float("nan")})
    q = {"joint_0": 1.0, "joint_1": 0.01}
    mesh = micro.mesh_at(q)
    expected = np.concatenate([model_vertices(micro, p, q) for p in micro.parts])
    np.testing.assert_allclose(mesh.vertices, expected, atol=1e-12)
    faces_per_part = [sum(len(m.faces) for m in micro.links[p].meshes) for p in micro.parts]
    assert np.bincount(mesh.face_attributes["part_id"]).tolist() == [0, *faces_per_part]


def test_mimic_joint_follows_its_source(tmp_path):
    (tmp_path / "m.urdf").write_text("""<robot name="gripper">
      <material name="blue"><color rgba="0 0 1 1"/></material>
      <link name="palm"><visual><geometry><box size="0.1 0.02 0.02"/></geometry>
        <material name="blue"/></visual></link>
      <link name="left"><visual><origin xyz="0 0.05 0"/>
        <geometry><box size="0.01 0.1 0.01"/></geometry></visual></link>
      <link name="right"><visual><geometry><cylinder radius="0.01" length="0.1"/></geometry></visual></link>
      <link name="tip"><visual><geometry><sphere radius="0.01"/></geometry></visual></link>
      <joint name="j_left" type="revolute"><parent link="palm"/><child link="left"/>
        <origin xyz="0.05 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1"/></joint>
      <joint name="j_right" type="revolute"><parent link="palm"/><child link="right"/>
        <origin xyz="-0.05 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1"/>
        <mimic joint="j_left" multiplier="-2" offset="0.1"/></joint>
      <joint name="j_tip" type="prismatic"><parent link="left"/><child link="tip"/>
        <origin xyz="0 0.1 0"/><axis xyz="0 2 0"/><limit lower="0" upper="0.02"/>
        <mimic joint="j_right"/></joint>
    </robot>""")
    model = ArticulatedModel.from_urdf(tmp_path / "m.urdf")
    assert model.movable_joints == ("j_left",)
    assert model.parts == ("palm", "left", "tip", "right")
    (palm,) = model.links["palm"].meshes
    np.testing.assert_allclose(palm.extents, [0.1, 0.02, 0.02])
    assert {tuple(c) for c in palm.visual.vertex_colors} == {(0, 0, 255, 255)}  # the URDF material
    (left,) = model.links["left"].meshes
    np.testing.assert_allclose(left.bounds, [[-0.005, 0.0, -0.005], [0.005, 0.1, 0.005]], atol=1e-12)
    states = model.joint_states({"j_left": 0.3})
    assert states == {"j_left": 0.3, "j_right": pytest.approx(-0.5), "j_tip": pytest.approx(-0.5)}
    poses = model.link_poses({"j_left": 0.3})
    R_right = Rotation.from_rotvec([0, 0, -0.5]).as_matrix()
    np.testing.assert_allclose(poses["right"][:3, :3], R_right, atol=1e-12)
    tip_in_left = invert(poses["left"]) @ poses["tip"]
    np.testing.assert_allclose(tip_in_left[:3, 3], [0, 0.1 - 0.5, 0], atol=1e-12)
    with pytest.raises(ValueError, match="mimics"):
        model.link_poses({"j_right": 0.1})


# --------------------------------------------------------------------------- box2's FBX frames


@pytest.mark.real
def test_box2_hinge_lies_on_the_lid_back_edge(models):
    box2 = models["box2"]
    (name,) = box2.joints
    point, direction = box2.joint_axis_line(name)
    base = np.unique(box2.links["base_link"].vertices, axis=0)  # root link: link frame = model frame
    lid_local = np.unique(box2.links["link1"].vertices, axis=0)
    lid_rest = apply(box2.link_poses()["link1"], lid_local)
    lid_ext = lid_rest.max(0) - lid_rest.min(0)
    # the hinge runs along the lid's long (back) edge
    assert abs(direction[np.argmax(lid_ext)]) > 0.999
    # ... and on both surfaces along the whole edge
    t = (lid_rest - point) @ direction
    line = point + np.linspace(t.min() + 0.01, t.max() - 0.01, 15)[:, None] * direction
    base_tree = cKDTree(base)
    assert base_tree.query(line)[0].max() < 0.002
    assert cKDTree(lid_rest).query(line)[0].max() < 0.002
    # where lid and base touch (within 3 mm), the lid is within 1 cm of the hinge
    touching = np.isfinite(base_tree.query(lid_rest, distance_upper_bound=0.003)[0])
    contact = lid_rest[touching]
    assert len(contact) > 1000
    assert np.linalg.norm(np.cross(contact - point, direction), axis=1).max() < 0.01
    # so over +-0.1 rad the contact moves under 1.5 mm (no deep interpenetration) and stays attached
    for q in (-0.1, 0.1):
        contact_q = apply(box2.link_poses({name: q})["link1"], lid_local[touching])
        assert np.linalg.norm(contact_q - contact, axis=1).max() < 0.0015
        assert base_tree.query(contact_q)[0].min() < 0.001
    # at the upper limit (pi) the lid closes onto the base: it covers the base's footprint
    lid_closed = apply(box2.link_poses({name: box2.joints[name].upper})["link1"], lid_local)
    thin = np.argmin(base.max(0) - base.min(0))
    other = [k for k in range(3) if k != thin]
    lo = np.maximum(base.min(0), lid_closed.min(0))[other]
    hi = np.minimum(base.max(0), lid_closed.max(0))[other]
    overlap = np.prod(np.clip(hi - lo, 0, None)) / np.prod((base.max(0) - base.min(0))[other])
    assert overlap > 0.85
    assert lid_closed[:, thin].min() > base[:, thin].mean()  # on top, not through the base


@pytest.mark.real
def test_box2_without_the_fbx_remap_the_hinge_is_perpendicular(real_data, cache, monkeypatch):
    monkeypatch.setenv("REART_CACHE_DIR", str(cache))
    raw = ArticulatedModel.from_urdf(real_data / "seed_faom/box2/box2.urdf", fbx_rotation=np.eye(3))
    (name,) = raw.joints
    _, direction = raw.joint_axis_line(name)
    lid = model_vertices(raw, "link1", {})
    assert abs(direction[np.argmax(lid.max(0) - lid.min(0))]) < 0.1


# ---------------------------------------------------------------------------------- bad input


@pytest.mark.real
def test_box5_is_refused(real_data):
    with pytest.raises(InputError) as err:
        ArticulatedModel.from_urdf(real_data / "seed_faom/box5/box5.urdf")
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(str(real_data / "seed_faom/box5/box5.urdf"))
    assert "declared twice" in msg and "'link1' has 2 parent joints" in msg


LINK = '<link name="{0}"><visual><geometry><box size="1 1 1"/></geometry></visual></link>'


def joint_xml(name, parent, child, jtype="revolute", extra='<limit lower="-1" upper="1"/>', axis="0 0 1"):
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/>'
            f'<axis xyz="{axis}"/>{extra}</joint>')


def write_urdf(folder: Path, body: str, name: str = "bad.urdf") -> Path:
    path = folder / name
    path.write_text(f'<?xml version="1.0"?>\n<robot name="t">{body}</robot>')
    return path


def refused(path: Path, match: str, where: Path | None = None) -> str:
    """Loading ``path`` fails with one line that starts with the faulty file (``where``, default the URDF)."""
    with pytest.raises(InputError) as err:
        ArticulatedModel.from_urdf(path)
    msg = str(err.value)
    assert "\n" not in msg, msg
    assert msg.startswith(str(where or path) + ": "), msg
    assert match in msg, msg
    return msg


TREE_FAULTS = {
    "cycle": (LINK.format("r") + LINK.format("a") + LINK.format("b")
              + joint_xml("j1", "a", "b") + joint_xml("j2", "b", "a"), "cycle"),
    "no_root": (LINK.format("a") + LINK.format("b") + joint_xml("j1", "a", "b") + joint_xml("j2", "b", "a"),
                "cycle"),
    "unknown_parent": (LINK.format("a") + joint_xml("j", "ghost", "a"), "unknown parent link 'ghost'"),
    "unknown_child": (LINK.format("a") + joint_xml("j", "a", "ghost"), "unknown child link 'ghost'"),
    "two_parents": (LINK.format("a") + LINK.format("b") + LINK.format("c")
                    + joint_xml("j1", "a", "c") + joint_xml("j2", "b", "c"), "has 2 parent joints"),
    "twice": (LINK.format("a") + LINK.format("a"), "declared twice"),
    "no_limit": (LINK.format("a") + LINK.format("b") + joint_xml("j", "a", "b", extra=""), "no <limit"),
    "prismatic_no_limit": (LINK.format("a") + LINK.format("b") + joint_xml("j", "a", "b", "prismatic", ""),
                           "no <limit"),
    "bad_limits": (LINK.format("a") + LINK.format("b")
                   + joint_xml("j", "a", "b", extra='<limit lower="1" upper="-1"/>'),
                   "not finite and ordered"),
    "zero_axis": (LINK.format("a") + LINK.format("b") + joint_xml("j", "a", "b", axis="0 0 0"), "zero"),
    "planar": (LINK.format("a") + LINK.format("b") + joint_xml("j", "a", "b", "planar"), "unsupported type"),
    "two_roots": (LINK.format("a") + LINK.format("b"), "several root links"),
    "nan_origin": (LINK.format("a") + LINK.format("b")
                   + joint_xml("j", "a", "b", extra='<origin xyz="0 nan 0"/><limit lower="0" upper="1"/>'),
                   "finite"),
    "bad_mimic": (LINK.format("a") + LINK.format("b")
                  + joint_xml("j", "a", "b", extra='<limit lower="0" upper="1"/><mimic joint="zz"/>'),
                  "mimics 'zz'"),
}


@pytest.mark.parametrize("case", sorted(TREE_FAULTS))
def test_invalid_kinematic_trees_are_refused(tmp_path, case):
    body, match = TREE_FAULTS[case]
    refused(write_urdf(tmp_path, body), match)


def test_unsafe_and_missing_mesh_paths_are_refused(tmp_path):
    model_dir = tmp_path / "model"
    model_dir.mkdir()
    (tmp_path / "outside.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    mesh = '<link name="a"><visual><geometry><mesh filename="{}"/></geometry></visual></link>'
    refused(write_urdf(model_dir, mesh.format("../outside.obj")), "leaves the model folder")
    refused(write_urdf(model_dir, mesh.format("sub/../../outside.obj")), "leaves the model folder")
    refused(write_urdf(model_dir, mesh.format(tmp_path / "outside.obj")), "absolute path")
    refused(write_urdf(model_dir, mesh.format("package://pkg/../../outside.obj")), "leaves the model folder")
    refused(write_urdf(model_dir, mesh.format("file:///etc/hostname")), "only relative paths")
    refused(write_urdf(model_dir, mesh.format("missing.obj")), "does not exist")
    refused(write_urdf(model_dir, mesh.format("notes.txt")), "does not exist")
    (model_dir / "notes.txt").write_text("hello")
    refused(write_urdf(model_dir, mesh.format("notes.txt")), "unsupported mesh format",
            model_dir / "notes.txt")
    # collision paths are checked for safety too (a missing collision mesh is only a warning)
    col = ('<link name="a"><collision><geometry><mesh filename="/etc/passwd"/></geometry></collision>'
           '</link>')
    refused(write_urdf(model_dir, col), "absolute path")
    # a texture in the MTL that leaves the model folder
    (model_dir / "t.obj").write_text("mtllib t.mtl\nusemtl m\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"
                                     "vt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    (model_dir / "t.mtl").write_text("newmtl m\nKd 1 1 1\nmap_Kd ../../secret.png\n")
    refused(write_urdf(model_dir, mesh.format("t.obj")), "leaves the model folder", model_dir / "t.obj")


def test_bad_meshes_are_refused(tmp_path):
    mesh = '<link name="a"><visual><geometry><mesh filename="{}"/></geometry></visual></link>'
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")
    refused(write_urdf(tmp_path, mesh.format("nan.obj")), "NaN", tmp_path / "nan.obj")
    (tmp_path / "points.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    refused(write_urdf(tmp_path, mesh.format("points.obj")), "no faces", tmp_path / "points.obj")
    (tmp_path / "cloud.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                        "property float y\nproperty float z\nend_header\n"
                                        "0 0 0\n1 0 0\n0 1 0\n")
    refused(write_urdf(tmp_path, mesh.format("cloud.ply")), "no faces", tmp_path / "cloud.ply")
    (tmp_path / "junk.glb").write_bytes(b"glTF\x02\x00\x00\x00garbage")
    refused(write_urdf(tmp_path, mesh.format("junk.glb")), "cannot read the mesh", tmp_path / "junk.glb")
    # a good PLY with vertex colours loads and keeps them
    (tmp_path / "ok.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                     "property float y\nproperty float z\nproperty uchar red\n"
                                     "property uchar green\nproperty uchar blue\nelement face 1\n"
                                     "property list uchar int vertex_indices\nend_header\n"
                                     "0 0 0 255 0 0\n1 0 0 255 0 0\n0 1 0 255 0 0\n3 0 1 2\n")
    model = ArticulatedModel.from_urdf(write_urdf(tmp_path, mesh.format("ok.ply"), "ok.urdf"))
    (m,) = model.links["a"].meshes
    assert m.visual.kind == "vertex" and tuple(m.visual.vertex_colors[0]) == (255, 0, 0, 255)


def test_fbx_without_assimp_or_unreadable_is_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("REART_CACHE_DIR", str(tmp_path / "cache"))
    (tmp_path / "junk.fbx").write_bytes(b"Kaydara FBX Binary  \x00\x1a\x00not really")
    path = write_urdf(tmp_path, '<link name="a"><visual><geometry><mesh filename="junk.fbx"/></geometry>'
                                '</visual></link>')
    refused(path, "assimp could not convert it", tmp_path / "junk.fbx")
    monkeypatch.setenv("PATH", "")
    refused(path, "'assimp' command-line tool", tmp_path / "junk.fbx")


def test_malformed_and_hostile_xml_is_refused(tmp_path):
    refused(write_urdf(tmp_path, "<link name='a'>"), "malformed XML")
    (tmp_path / "empty.urdf").write_text("")
    refused(tmp_path / "empty.urdf", "malformed XML")
    (tmp_path / "other.urdf").write_text("<sdf/>")
    refused(tmp_path / "other.urdf", "not a URDF")
    lol = ['<!ENTITY lol0 "lol">'] + [f'<!ENTITY lol{i} "{f"&lol{i - 1};" * 10}">' for i in range(1, 10)]
    bomb = tmp_path / "bomb.urdf"
    bomb.write_text('<?xml version="1.0"?>\n<!DOCTYPE robot [' + "".join(lol) + ']>\n'
                    '<robot name="&lol9;"><link name="&lol9;"/></robot>')
    start = time.perf_counter()
    refused(bomb, "entity")
    assert time.perf_counter() - start < 1.0
    xxe = tmp_path / "xxe.urdf"
    xxe.write_text('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
                   '<robot name="&x;"><link name="a"/></robot>')
    refused(xxe, "entity")
    xxe16 = tmp_path / "xxe16.urdf"
    xxe16.write_bytes(xxe.read_text().replace('version="1.0"', 'version="1.0" encoding="UTF-16"')
                      .encode("utf-16"))
    refused(xxe16, "entity")


def test_models_from_python_objects_are_validated():
    base, lid = Link("base"), Link("lid")
    hinge = Joint("hinge", "revolute", "base", "lid", np.eye(4), [0, 0, 3], 0.0, 1.0)
    model = ArticulatedModel([lid, base], [hinge], name="toy")
    assert model.link_order == ("base", "lid") and model.parts == ()
    np.testing.assert_allclose(hinge.axis, [0, 0, 1])
    with pytest.raises(InputError, match="toy: .*has no <limit"):
        ArticulatedModel([base, lid], [Joint("hinge", "revolute", "base", "lid", np.eye(4), [0, 0, 1])],
                         name="toy")
