"""The asset cache (REART_CACHE_DIR: convex decompositions, background analyses): a job's bytes
do not depend on whether it was cold or warm, and tests never use the user's cache."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh
import yaml

from samert.config import load_config
from samert.job import generate


def test_tests_do_not_use_the_users_cache(fresh_cache: Path):
    from reart_data.io import cache_dir

    assert cache_dir() == fresh_cache and os.environ["REART_CACHE_DIR"] == str(fresh_cache)
    assert not any(fresh_cache.iterdir())
    user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "reart-data"
    assert cache_dir() != user


ASSETS = Path(__file__).resolve().parents[1] / "assets"


def _small_job(tmp_path: Path) -> Path:
    """Two images of the bundled staplers on one bundled desk: the least that decomposes models
    (or takes their packages' pieces), analyses a background, and places, settles and renders."""
    cfg = {
        "seed": 3, "images": 2, "shard_size": 2,
        "models": {"library": str(ASSETS / "models"), "categories": ["stapler"], "split": "all"},
        # the bundled frames as a capture folder (a library would keep its analyses beside it)
        "backgrounds": {"library": str(ASSETS / "backgrounds" / "frames"), "layout": "reart",
                        "ids": ["frames_synthetic_desk_01"]},
        "placement": {"objects_per_image": [2, 2], "images_per_arrangement": 2},
    }
    path = tmp_path / "job.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_a_cold_cache_gives_the_same_job_bytes_as_a_warm_one(tmp_path, fresh_cache):
    cfg = load_config(_small_job(tmp_path))
    generate(cfg, tmp_path / "cold", workers=1, progress=False)
    cached = _files(fresh_cache)
    assert any("collision" in k for k in cached) and any("backgrounds" in k for k in cached), sorted(cached)
    stamps = {p: p.stat().st_mtime_ns for p in fresh_cache.rglob("*") if p.is_file()}
    generate(cfg, tmp_path / "warm", workers=1, progress=False)
    # the warm run read the entries the cold one wrote, and wrote none
    assert {p: p.stat().st_mtime_ns for p in fresh_cache.rglob("*") if p.is_file()} == stamps
    assert _files(fresh_cache) == cached
    cold, warm = _files(tmp_path / "cold"), _files(tmp_path / "warm")
    assert cold.keys() == warm.keys() and any(k.endswith(".tar") for k in cold)
    for k in cold:
        assert warm[k] == cold[k], f"{k} differs between a cold and a warm cache"


def test_a_decomposition_is_the_same_in_two_cold_caches(tmp_path):
    """The job's decomposition settings on a ring, into two empty caches: the same pieces and the
    same entry files, byte for byte (a warm cache could not tell a non-deterministic decomposition:
    it hands back whatever the first run stored). The ring's pieces depend on CoACD's random
    search (another seed gives others), so an unseeded search fails here."""
    from reart_data.collision import DecompositionParams, convex_pieces

    mesh = trimesh.creation.annulus(0.3, 0.5, 0.2, sections=24)
    names = ("a", "b", "c")  # three: a search drawn at random repeats itself now and then
    got = [convex_pieces(mesh, DecompositionParams(), cache=tmp_path / n, name="ring") for n in names]
    assert not any(g.cached for g in got) and len({g.key for g in got}) == 1
    assert len(got[0].pieces) >= 4
    for other in got[1:]:
        for p, q in zip(got[0].pieces, other.pieces, strict=True):
            assert np.array_equal(p.vertices, q.vertices) and np.array_equal(p.faces, q.faces)
    files = [_files(tmp_path / n) for n in names]
    for other in files[1:]:
        assert other.keys() == files[0].keys()
        for k in other:
            if not k.endswith("meta.json"):  # (it records the decomposition's time)
                assert other[k] == files[0][k], f"{k} differs"
