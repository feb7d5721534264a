"""samert.worker.prepare checks the cheap things first: a job refused for its backgrounds is
refused before any model is prepared (preparing a PartNet-Mobility model decomposes it: minutes
on a cold cache)."""

from __future__ import annotations

import pytest
import yaml

from reart_data.collision import collision_cache_dir
from reart_data.errors import InputError
from samert.config import load_config
from samert.worker import prepare


def test_no_usable_backgrounds_is_refused_before_any_model_is_decomposed(real_data, tmp_path, monkeypatch):
    monkeypatch.setenv("REART_CACHE_DIR", str(tmp_path / "cache"))  # cold: every model would decompose
    path = tmp_path / "job.yaml"
    path.write_text(yaml.safe_dump({
        "seed": 0, "images": 2,
        "models": {"library": str(real_data / "articulated"), "categories": ["stapler", "laptop"], "split": "all"},
        "backgrounds": {"library": str(real_data / "backgrounds" / "formats"), "layout": "nyu",
                        "pattern": "NYU_*", "ids": []},
    }))
    with pytest.raises(InputError, match="no usable backgrounds"):
        prepare(load_config(path), progress=False)
    cache = collision_cache_dir()
    assert not cache.exists() or not any(cache.rglob("*")), "a model was prepared before the backgrounds"


def test_a_model_is_prepared_once_per_process_until_its_files_change(tmp_path, monkeypatch):
    import os
    import shutil
    from pathlib import Path

    from reart_data.library import ModelEntry
    from samert.placement import PlacementParams, prepared_once

    monkeypatch.setenv("REART_CACHE_DIR", str(tmp_path / "cache"))
    assets = Path(__file__).resolve().parents[1] / "assets" / "models"
    shutil.copytree(assets / "box" / "box_01", tmp_path / "box_01")
    entry = ModelEntry("box_01", "box", tmp_path / "box_01" / "model.urdf")
    params = PlacementParams()
    first = prepared_once(entry, params)
    assert prepared_once(entry, params) is first  # the job's check and its in-process worker share it
    assert prepared_once(entry, PlacementParams(size_m={"default": (0.3, 0.4)})) is not first
    urdf = Path(entry.urdf)
    st = urdf.stat()
    os.utime(urdf, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # an edited model is prepared again
    again = prepared_once(entry, params)
    assert again is not first and again.diagonal == first.diagonal
    for f in {f for p in again.pieces.values() for f in p.obj_paths}:  # a cleared cache too
        Path(f).unlink()
    assert prepared_once(entry, params) is not again
