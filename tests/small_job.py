"""The small generation job that tests/test_job.py and tests/test_reliability.py share: 4 images
of three PartNet staplers, laptops and boxes on two real ucn desks, noise off. Its one-worker
output is made once per session (the ``small_job`` fixture of tests/conftest.py)."""

from __future__ import annotations

from pathlib import Path

import yaml

UCN_IDS = ["ucn_tabletop_000000", "ucn_tabletop_000003"]


def small_job_dict(real_data: Path, **over) -> dict:
    """The job's config as a dict; a dict value in ``over`` updates that section, others replace."""
    cfg = {
        "seed": 5, "images": 4, "shard_size": 2,
        "models": {"library": str(real_data / "articulated"), "categories": ["stapler", "laptop", "box"],
                   "split": "all"},
        "backgrounds": {"library": str(real_data / "backgrounds" / "ucn_tabletop"), "layout": "ucn",
                        "ids": UCN_IDS},
        "placement": {"objects_per_image": [2, 3], "size_m": {"default": [0.12, 0.22]},
                      "images_per_arrangement": 2},
        "noise": {"enabled": False},
    }
    for k, v in over.items():
        cfg[k] = v if not isinstance(v, dict) else {**cfg.get(k, {}), **v}
    return cfg


def write_small_job(tmp_path: Path, real_data: Path, name: str = "job.yaml", **over) -> Path:
    """:func:`small_job_dict` written as ``tmp_path / name``; returns its path."""
    path = tmp_path / name
    path.write_text(yaml.safe_dump(small_job_dict(real_data, **over)))
    return path


def shard_bytes(out: Path) -> dict[str, bytes]:
    """A job folder's shards and manifest, by name: what must be identical between runs."""
    return {p.name: p.read_bytes() for p in sorted(out.glob("*.tar"))} | {
        "manifest.json": (out / "manifest.json").read_bytes()}
