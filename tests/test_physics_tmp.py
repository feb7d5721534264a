"""A job leaves nothing in the temp folder (issue 17): the physics URDFs pybullet reads live only
while it reads them. Before, every PhysicsWorld made a ``reart-physics-*`` folder that only
``close()`` removed, and a job's workers never close theirs (they end as daemon processes):
/tmp gathered hundreds of them."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

from reart_data.collision import ConvexPieces
from reart_data.model import ArticulatedModel
from samert.physics import PhysicsWorld, physics_urdf

REPO = Path(__file__).resolve().parents[1]


def test_a_physics_world_keeps_no_folder(tmp_path, monkeypatch):
    """In-process: a world that loads a body and is never closed leaves no folder."""
    import trimesh

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    model = ArticulatedModel.from_urdf(REPO / "assets" / "models" / "box" / "box_01" / "model.urdf")
    box = trimesh.creation.box([1.0, 1.0, 1.0])
    obj = tmp_path / "piece.obj"
    box.export(obj)
    pieces = {n: ConvexPieces("box", (box,), (obj,)) for n in model.parts}
    world = PhysicsWorld()
    world.reset()
    body = world.add(physics_urdf(model, pieces, 0.1), np.eye(4))
    assert body.mass > 0
    assert not list(tmp_path.glob("reart-physics-*"))


def test_a_job_leaves_no_physics_folder_behind(tmp_path):
    """A small job on the bundled assets, two worker processes, in a private TMPDIR: no
    ``reart-physics-*`` folder afterwards (the code before the fix left one per worker)."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    cfg = {
        "seed": 0, "images": 8, "shard_size": 4,
        "models": {"library": str(REPO / "assets" / "models"), "split": "seen"},
        "backgrounds": {"library": str(REPO / "assets" / "backgrounds")},
        "placement": {"objects_per_image": [1, 2], "images_per_arrangement": 4},
        "noise": {"enabled": False},
    }
    path = tmp_path / "job.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "out"
    # the tree under test (not whichever samert the environment has installed)
    env = os.environ | {"TMPDIR": str(tmp), "PYTHONPATH": os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])])}
    subprocess.run([sys.executable, "-m", "samert", "generate", str(path), "--out", str(out), "-j", "2", "-q"],
                   env=env, check=True, timeout=600, cwd=tmp_path)
    assert len(list(out.glob("*.tar"))) == 2
    left = sorted(p.name for p in tmp.glob("reart-physics-*"))
    assert not left, f"{len(left)} physics folders left in TMPDIR: {left}"
