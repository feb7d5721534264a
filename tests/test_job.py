"""Generation jobs: same bytes whatever the workers, resume after kill -9, clear config errors."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from reart_data.errors import InputError
from reart_data.validate import validate
from samert.config import load_config
from samert.job import generate


def _config(tmp_path: Path, real_data: Path, **over) -> Path:
    cfg = {
        "seed": 5, "images": 4, "shard_size": 2,
        "models": {"library": str(real_data / "articulated"), "categories": ["stapler", "laptop", "box"],
                   "split": "all"},
        "backgrounds": {"library": str(real_data / "backgrounds" / "ucn_tabletop"), "layout": "ucn",
                        "ids": ["ucn_tabletop_000000", "ucn_tabletop_000003"]},
        "placement": {"objects_per_image": [2, 3], "size_m": {"default": [0.12, 0.22]}, "images_per_arrangement": 2},
        "noise": {"enabled": False},
    }
    for k, v in over.items():
        cfg[k] = v if not isinstance(v, dict) else {**cfg.get(k, {}), **v}
    path = tmp_path / "job.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _shard_bytes(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.glob("*.tar"))} | {
        "manifest.json": (out / "manifest.json").read_bytes()}


@pytest.fixture(scope="module", autouse=True)
def job_cache(tmp_path_factory):
    """This module's own empty REART_CACHE_DIR: the reference job decomposes and analyses cold,
    whatever other modules of the session put in theirs; the later jobs here read what it wrote
    (tests/test_cache.py shows that a cold and a warm cache give the same bytes)."""
    path = tmp_path_factory.mktemp("job-cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("REART_CACHE_DIR", str(path))
        yield path


@pytest.fixture(scope="module")
def reference(real_data, tmp_path_factory, job_cache):
    tmp = tmp_path_factory.mktemp("job")
    cfg = load_config(_config(tmp, real_data))
    out = tmp / "one_worker"
    assert not any(job_cache.iterdir())
    summary = generate(cfg, out, workers=1, progress=False)
    assert any((job_cache / "collision").iterdir()), "the reference job decomposed nothing"
    return cfg, out, summary


def test_job_makes_a_valid_dataset(reference):
    cfg, out, summary = reference
    assert summary.images == 4 and summary.shards_made == 2
    report = validate(out)
    assert report.ok, report.failures
    med, p99, n = report.nocs_stats()
    assert med < 1.0 and p99 < 3.0 and n > 1000


def test_two_workers_give_the_same_bytes(reference, tmp_path):
    cfg, out, _ = reference
    out2 = tmp_path / "two_workers"
    generate(cfg, out2, workers=2, progress=False)
    assert _shard_bytes(out2) == _shard_bytes(out)


def test_kill_9_then_rerun_finishes_with_the_same_bytes(reference, real_data, tmp_path):
    cfg, out, _ = reference
    path = _config(tmp_path, real_data)
    out3 = tmp_path / "killed"
    cmd = [sys.executable, "-m", "samert", "generate", str(path), "--out", str(out3), "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline and not (out3 / "000000.tar").exists():
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # kill -9, mid-job
    proc.wait()
    assert (out3 / "000000.tar").exists() and not (out3 / "manifest.json").exists()
    rerun = subprocess.run(cmd, capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr
    assert _shard_bytes(out3) == _shard_bytes(out)
    assert not list(out3.glob(".*part*")), "no partial shard left behind"


def test_bad_configs_are_refused_in_one_line(real_data, tmp_path):
    def error_of(text: str) -> str:
        p = tmp_path / "bad.yaml"
        p.write_text(text)
        with pytest.raises(InputError) as e:
            load_config(p)
        return str(e.value)

    assert "unknown key 'imagez' (did you mean 'images'?)" in error_of("imagez: 3\n")
    assert "'images' must be an integer" in error_of("images: many\n")
    assert "'placement.objects_per_image'" in error_of("placement: {objects_per_image: [3, 1]}\n")
    lib = str(real_data / "articulated")
    missing = error_of(f"models: {{library: {lib}}}\nbackgrounds: {{library: /nonexistent/backgrounds}}\n")
    assert "backgrounds.library" in missing and "does not exist" in missing
    assert "\n" not in missing


def test_output_folder_of_another_job_is_refused(reference, real_data, tmp_path):
    cfg, out, _ = reference
    other = load_config(_config(tmp_path, real_data, seed=6))
    before = _shard_bytes(out)
    with pytest.raises(InputError, match="holds a different job"):
        generate(other, out, workers=1, progress=False)
    assert _shard_bytes(out) == before
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="not empty"):
        generate(other, foreign, workers=1, progress=False)


def test_ray_executor_gives_the_same_bytes(reference, tmp_path):
    cfg, out, _ = reference
    out4 = tmp_path / "ray"
    generate(cfg, out4, workers=2, progress=False, executor="ray")
    assert _shard_bytes(out4) == _shard_bytes(out)


def test_zero_usable_backgrounds_is_refused_before_writing(real_data, tmp_path):
    path = _config(tmp_path, real_data, backgrounds={
        "library": str(real_data / "backgrounds" / "formats"), "layout": "nyu", "pattern": "NYU_*", "ids": []})
    out = tmp_path / "nothing"
    with pytest.raises(InputError, match="no usable backgrounds"):
        generate(load_config(path), out, workers=1, progress=False)
    assert not out.exists()
