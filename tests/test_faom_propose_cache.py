"""The proposal cache of ``faom joint --propose`` and ``faom ui``'s Propose (faom.joints.propose_joint,
``MODEL/.cache/propose-KEY.json``): a repeat of the same proposal on the same annotation is read
back, exactly; an edit that changes what the proposal depends on (the parts' faces) misses it and
proposes again; the joint's own line does not matter to it.

The scan: a tube with its cap, cut by a plane (a continuous joint: a proposal in closed form, fast)."""

from __future__ import annotations

import numpy as np
import trimesh

from faom.cli import main
from faom.joints import propose_joint, propose_joint_uncached
from faom.project import Project


def _tube(tmp_path):
    tube = trimesh.creation.cylinder(radius=0.01, height=0.12, sections=48)
    for _ in range(2):
        tube = tube.subdivide()
    obj = tmp_path / "tube.obj"
    tube.apply_translation([0.0, 0.0, 0.06]).export(obj)
    m = tmp_path / "tube"
    assert main(["init", str(obj), "--category", "marker", "--out", str(m), "--frame", "scan"]) == 0
    assert main(["segment", str(m), "--part", "cap", "--semantic", "cap", "--plane", "0 0 0.04 0 0 1"]) == 0
    return m


def _cached(m) -> list:
    return sorted((m / ".cache").glob("propose-*.json"))


def test_propose_cache_is_hit_and_an_edit_misses_it(tmp_path, capsys):
    m = _tube(tmp_path)
    args = ["joint", str(m), "--name", "cap", "--type", "continuous", "--parent", "base_link", "--child", "cap",
            "--propose"]
    capsys.readouterr()
    assert main(args) == 0
    first = capsys.readouterr().out
    assert "from the proposal cache" not in first and len(_cached(m)) == 1
    j1 = Project.load(m).joint("cap")
    assert abs(abs(j1.axis[2]) - 1.0) < 1e-3   # the tube's axis

    # the same proposal again (the CLI, then the library as the page calls it): read back, exactly
    assert main(args) == 0
    assert "from the proposal cache" in capsys.readouterr().out
    p = Project.load(m)
    spec, notes = propose_joint(p, "cap", "continuous", "base_link", "cap", cache=True)
    assert "from the proposal cache" in notes[-1] and len(_cached(m)) == 1
    fresh, _ = propose_joint_uncached(p, "cap", "continuous", "base_link", "cap")
    assert np.array_equal(spec.origin, fresh.origin) and np.array_equal(spec.axis, fresh.axis)
    # another name, or the joint's own line moved by hand: the proposal ignores both, the cache too
    moved = p.joint("cap")
    moved.origin = moved.origin + [0.003, 0.0, 0.0]
    p.set_joint(moved)
    p.save()
    spec2, notes2 = propose_joint(Project.load(m), "turn", "continuous", "base_link", "cap", cache=True)
    assert "from the proposal cache" in notes2[-1] and np.array_equal(spec2.origin, fresh.origin)

    # an edit of the segmentation (the cut moved down: the cap gets faces) misses it and proposes again
    cap_faces = len(p.part_meshes()["cap"].faces)
    assert main(["segment", str(m), "--part", "cap", "--plane", "0 0 0.03 0 0 1"]) == 0
    p = Project.load(m)
    assert len(p.part_meshes()["cap"].faces) > cap_faces
    spec3, notes3 = propose_joint(p, "cap", "continuous", "base_link", "cap", cache=True)
    assert "from the proposal cache" not in notes3[-1] and len(_cached(m)) == 2
    fresh3, _ = propose_joint_uncached(p, "cap", "continuous", "base_link", "cap")
    assert np.array_equal(spec3.origin, fresh3.origin) and np.array_equal(spec3.axis, fresh3.axis)
    # and asking for another type is another proposal (a fixed joint: the child's box centre)
    spec4, notes4 = propose_joint(p, "cap", "fixed", "base_link", "cap", cache=True)
    assert spec4.type == "fixed" and len(_cached(m)) == 3
    assert np.allclose(spec4.origin, p.part_meshes()["cap"].bounds.mean(axis=0))


def test_unreadable_cache_is_proposed_again(tmp_path):
    m = _tube(tmp_path)
    p = Project.load(m)
    spec, _ = propose_joint(p, "cap", "continuous", "base_link", "cap", cache=True)
    (path,) = _cached(m)
    path.write_text("{not json")
    again, notes = propose_joint(p, "cap", "continuous", "base_link", "cap", cache=True)
    assert "from the proposal cache" not in notes[-1]
    assert np.array_equal(again.axis, spec.axis) and path.read_text().startswith("{\"origin\"")
