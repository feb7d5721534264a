"""A real scan (stapler_1) through the whole `faom` CLI, as the README's walkthrough writes it: init,
frame, views, segment, joint, animate, check, refine, export -- what each step must have produced,
and the figures its comments claim."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from faom.project import Project

README = Path(__file__).resolve().parents[1] / "README.md"
GUIDE = Path(__file__).resolve().parents[1] / "docs" / "faom.md"


def walkthrough(text: str, marker: str, prog: str) -> list[tuple[list[str], str]]:
    """The (argv, comment) steps of the FAOM walkthrough block that starts with ``marker``."""
    rest = text.split(marker, 1)[1]
    if not marker.startswith("```"):
        rest = rest.split("```\n", 1)[1]   # the first code block after the heading
    block = rest.split("```", 1)[0].replace("\\\n", " ")
    steps = []
    for line in block.splitlines():
        cmd, _, comment = line.partition("#")
        for part in cmd.split("&&"):
            if part.strip():
                argv = shlex.split(part)
                assert argv[0] == prog, line
                steps.append((argv[1:], comment.strip()))
    return steps


def claimed(comment: str, pattern: str) -> float:
    m = re.search(pattern, comment)
    assert m, f"the walkthrough's comment {comment!r} no longer says {pattern!r}"
    return float(m.group(1))


def test_the_guide_runs_the_readme_walkthrough():
    """docs/faom.md's example is the README's, command for command (only the scan's path differs)."""
    ours = [(a[:1] + a[2:] if a[0] == "init" else a) for a, _ in
            walkthrough(README.read_text(), "```\nF=.venv/bin/faom\n", "$F")]
    guide = [(a[:1] + a[2:] if a[0] == "init" else a) for a, _ in
             walkthrough(GUIDE.read_text(), "## Example: a real scan end to end", "faom")]
    assert ours == guide


def test_stapler_through_the_cli(stapler_walkthrough):
    """The README's walkthrough, run as written (once for the session: tests/conftest.py), and what
    each step must have produced and claims: each step judged on the project as that step left it."""
    tmp, steps = stapler_walkthrough
    assert [s["argv"][0] for s in steps] == ["init", "frame", "views", "segment", "joint", "animate", "check",
                                             "refine", "check", "export"]
    run = iter(steps)
    m = None   # st1 as the last step taken left it

    def step() -> tuple[int, str]:
        nonlocal m
        s = next(run)
        m = s["snapshot"]
        return s["rc"], s["comment"]

    assert step()[0] == 0   # init
    p = Project.load(m)
    ext = np.ptp(p.scan_mesh().vertices, axis=0)
    # z up: the stapler stands on its felt pad (0.043 m tall), x along its length
    assert ext[2] == pytest.approx(0.0427, abs=1e-3) and ext[0] == pytest.approx(0.0629, abs=1e-3)
    # the proposed front is the hinge end (a documented guess): flip it
    assert step()[0] == 0   # frame --flip-x
    assert step()[0] == 0   # views
    assert (m / "views" / "right.png").is_file()
    assert step()[0] == 0   # segment
    out = steps[3]["stdout"]
    # exact face splitting: the parts' areas add up to the scan's (the printed relative difference;
    # measured 1.7e-16, rounding only; dropping the cut's sliver pieces under 1e-8 m^2 shows as 4.7e-05)
    assert float(re.search(r"difference ([0-9.e+-]+)\)", out).group(1)) < 1e-12, out
    p = Project.load(m)
    seg = p.segmentation()
    areas = seg.areas()
    assert abs(sum(areas.values()) - p.scan_mesh().area) < 1e-12 * p.scan_mesh().area
    parts = seg.part_meshes()
    assert parts["link1"].vertices[:, 2].mean() > parts["base_link"].vertices[:, 2].mean()
    assert 0.3 < areas["link1"] / sum(areas.values()) < 0.7
    assert all(pm.visual.kind == "texture" for pm in parts.values())

    # joint from the geometry: the hinge at the back (-x), along y
    assert step()[0] == 0
    h = Project.load(m).joint("hinge")
    assert h.origin[0] < -0.02, h.origin
    assert abs(h.axis[1]) > np.cos(np.radians(5))

    # animate: a GIF per joint whose frames show the arm moving, and a contact sheet
    assert step()[0] == 0
    import imageio.v3 as iio

    frames = iio.imread(m / "renders" / "hinge.gif", index=None)
    size = frames.shape[1]
    assert frames.shape[0] >= 8 and frames.shape[1:3] == (size, size)
    moved = np.abs(frames[0].astype(float) - frames[len(frames) // 3].astype(float)).mean()
    assert moved > 2.0, "the arm does not move in the GIF"
    sheet = iio.imread(m / "renders" / "hinge_sheet.png")
    assert sheet.shape[0] == 2 * size and sheet.shape[1] == 4 * size
    assert (sheet < 250).any(axis=-1).mean() > 0.05  # something drawn

    # check: opening 1.2 rad the arm's back end runs into the base's riser, where the README says
    rc, comment = step()
    assert rc == 1 and "fails" in comment
    row = json.loads((tmp / "check_06.json").read_text())["joints"][0]
    assert row["collide_upper"] is not None and row["collide_upper"] < 1.2
    assert row["collide_upper"] == pytest.approx(claimed(comment, r"at ([0-9.]+) rad"), abs=0.05)
    # refine: the line moves little (under 3 deg and 5 mm), and the upper limit comes back from the
    # annotator's 1.2 rad to where the refined line's parts meet (the collision check found on the
    # proposed line moves with the line); the check after it passes
    rc, comment = step()
    assert rc == 0
    h2 = Project.load(m).joint("hinge")
    assert 0.3 < h2.upper < 1.2
    assert np.degrees(np.arccos(min(1.0, abs(float(np.dot(h2.axis, h.axis)))))) < 3.0
    assert h2.upper == pytest.approx(claimed(comment, r"pulled back to ([0-9.]+)"), abs=0.05)
    assert np.linalg.norm(np.cross(h2.origin - h.origin, h.axis)) < 0.005
    assert step()[0] == 0   # check

    # export: a URDF package that yourdfpy and pybullet load
    pkg = tmp / "st1_pkg"
    assert step()[0] == 0   # export
    meta = json.loads((pkg / "meta.json").read_text())
    assert meta["category_name"] == "stapler" and meta["link_names"] == ["base_link", "link1"]
    assert meta["joint_types"] == ["revolute"] and meta["joint_parents"] == [1] and meta["joint_children"] == [2]
    assert len(meta["norm_factors"]) == 3 and all(f > 0 for f in meta["norm_factors"])
    for ln in ("base_link", "link1"):
        mtl = (pkg / "meshes" / ln / f"{ln}.mtl").read_text()
        assert "map_Kd" in mtl, "visual mesh lost its texture"
    import pybullet as pb
    import yourdfpy

    yd = yourdfpy.URDF.load(str(pkg / "model.urdf"))
    assert set(yd.link_map) == {"base_link", "link1"} and yd.joint_map["hinge"].type == "revolute"
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(pkg / "model.urdf"), useFixedBase=True, physicsClientId=cid)
        assert pb.getNumJoints(body, physicsClientId=cid) == 1
        mass = pb.getDynamicsInfo(body, 0, physicsClientId=cid)[0]
        assert 0.001 < mass < 0.1  # a 6 cm stapler's arm at 500 kg/m^3
    finally:
        pb.disconnect(cid)
