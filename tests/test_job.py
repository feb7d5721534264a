"""Generation jobs: same bytes whatever the workers, resume after kill -9, clear config errors."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from small_job import shard_bytes, write_small_job

from reart_data.errors import InputError
from reart_data.validate import validate
from samert.config import load_config
from samert.job import generate


def _config(tmp_path: Path, real_data: Path, **over) -> Path:
    return write_small_job(tmp_path, real_data, **over)


@pytest.fixture(scope="module")
def reference(small_job):
    """The one-worker run the others must equal (made once per session, tests/conftest.py)."""
    return small_job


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
    assert shard_bytes(out2) == shard_bytes(out)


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
    assert shard_bytes(out3) == shard_bytes(out)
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
    before = shard_bytes(out)
    with pytest.raises(InputError, match="holds a different job"):
        generate(other, out, workers=1, progress=False)
    assert shard_bytes(out) == before
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="not empty"):
        generate(other, foreign, workers=1, progress=False)


def test_ray_executor_gives_the_same_bytes(reference, tmp_path):
    cfg, out, _ = reference
    out4 = tmp_path / "ray"
    generate(cfg, out4, workers=2, progress=False, executor="ray")
    assert shard_bytes(out4) == shard_bytes(out)


def test_zero_usable_backgrounds_is_refused_before_writing(real_data, tmp_path):
    path = _config(tmp_path, real_data, backgrounds={
        "library": str(real_data / "backgrounds" / "formats"), "layout": "nyu", "pattern": "NYU_*", "ids": []})
    out = tmp_path / "nothing"
    with pytest.raises(InputError, match="no usable backgrounds"):
        generate(load_config(path), out, workers=1, progress=False)
    assert not out.exists()
