"""Loading for training: the documented webdataset snippet, the map-style image dataset, and the
rank x worker split (every image and every instance read exactly once per epoch)."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from reart_data.datasets import ShardImages, collate, rank_indices, wds_decode
from reart_data.shards import iter_samples, save_manifest, write_shard

DOC = Path(__file__).resolve().parents[1] / "docs" / "labels.md"
MAPS = ("rgb", "depth", "instance", "part", "nocs")


@pytest.fixture(scope="module")
def shards_ds(real_data, tmp_path_factory) -> Path:
    """Five shards (2, 2, 1, 1, 1 samples): re-keyed copies of the two rendered samples."""
    from test_amodal import build_amodal_dataset

    base, _ = build_amodal_dataset(real_data, tmp_path_factory.mktemp("load") / "base")
    originals = list(iter_samples(base))
    out = tmp_path_factory.mktemp("load") / "ds"
    entries, n = [], 0
    for si, size in enumerate((2, 2, 1, 1, 1)):
        batch = []
        for _ in range(size):
            s = originals[n % 2]
            key = f"{n:08d}"
            batch.append(dataclasses.replace(s, key=key, labels={**s.labels, "key": key}))
            n += 1
        entries.append(write_shard(out / f"{si:06d}.tar", batch))
    save_manifest(out, {"shards": entries, "counts": {"samples": n}})
    return out


def _snippet() -> str:
    text = DOC.read_text()
    m = re.search(r"<!-- webdataset snippet -->\s*```python\n(.*?)```", text, re.S)
    assert m, "docs/labels.md has no webdataset snippet"
    return m.group(1)


def test_documented_webdataset_snippet_gives_iter_samples_bit_for_bit(shards_ds):
    import webdataset  # noqa: F401  (a dev dependency: a missing one fails, never skips)
    code = _snippet().replace('DATASET = "out/demo"', f'DATASET = "{shards_ds}"')
    scope: dict = {}
    exec(compile(code, str(DOC), "exec"), scope)  # the snippet as a user runs it
    ref = list(iter_samples(shards_ds))
    got = list(scope["pipeline"])
    assert [g[0] for g in got] == [s.key for s in ref]
    for g, s in zip(got, ref, strict=True):
        for name, arr in zip(MAPS, g[1:6], strict=True):
            want = getattr(s, name)
            assert arr.dtype == want.dtype and arr.shape == want.shape, name
            assert arr.tobytes() == want.tobytes(), name  # bit for bit (NaNs included)
        assert g[6] == s.labels
    assert ref[0].instance.dtype == np.uint16 and np.isnan(ref[0].depth).any()
    batch = scope["batch"]
    assert batch[0] == [s.key for s in ref[:2]]
    assert tuple(batch[1].shape) == (2, *ref[0].rgb.shape) and str(batch[1].dtype) == "torch.uint8"
    assert np.array_equal(batch[2].numpy(), np.stack([s.depth for s in ref[:2]]), equal_nan=True)
    assert np.array_equal(batch[3].numpy(), np.stack([s.instance for s in ref[:2]]).astype(np.int32))
    assert batch[6] == [s.labels for s in ref[:2]]  # labels stay a list of dicts


def test_decoder_leaves_unknown_members_alone():
    assert wds_decode("weights.bin", b"\x00") is None


def test_map_style_dataset_len_and_random_access(shards_ds):
    ref = {s.key: s for s in iter_samples(shards_ds)}
    ds = ShardImages(shards_ds)
    assert len(ds) == len(ref) == 7 and ds.shard_sizes == [2, 2, 1, 1, 1]
    for i in (6, 0, 3, -1):
        d = ds[i]
        s = ref[f"{i % 7:08d}"]
        assert d["key"] == s.key and d["labels"] == s.labels
        for name in MAPS:
            assert d[name].tobytes() == getattr(s, name).tobytes()
    with pytest.raises(IndexError):
        ds[7]
    b = collate([ds[0], ds[1]])
    assert tuple(b["rgb"].shape) == (2, *ref["00000000"].rgb.shape) and len(b["labels"]) == 2


def test_rank_indices_cover_every_sample_once():
    sizes = [5, 3, 4, 1, 7]
    for world in (1, 2, 3, 4):
        for epoch in (0, 1):
            parts = [rank_indices(sizes, r, world, epoch, seed=3) for r in range(world)]
            assert sorted(i for p in parts for i in p) == list(range(sum(sizes)))
            assert max(map(len, parts)) - min(map(len, parts)) <= 1
    assert rank_indices(sizes, 0, 2, 0, seed=3) != rank_indices(sizes, 0, 2, 1, seed=3)


def test_two_ranks_two_workers_read_every_image_once(shards_ds):
    import torch
    ds = ShardImages(shards_ds)
    seen = []
    for rank in range(2):
        sampler = ds.sampler(rank=rank, world_size=2, seed=1)
        sampler.set_epoch(1)
        loader = torch.utils.data.DataLoader(ds, batch_size=2, sampler=sampler, num_workers=2,
                                             collate_fn=collate, multiprocessing_context="fork")
        for batch in loader:
            seen += [(b["key"], inst["id"]) for b in batch["labels"] for inst in b["instances"]]
    every = [(s.key, i["id"]) for s in iter_samples(shards_ds) for i in s.instances]
    assert sorted(seen) == sorted(every) and len(set(seen)) == len(seen)


@pytest.mark.parametrize("shard_level", [True, False])
def test_shard_instances_two_ranks_two_workers_read_every_instance_once(shards_ds, shard_level):
    import torch

    from reart_data.shards import shard_paths
    from reartnocs.data import CropParams, ShardInstances

    shards = shard_paths(shards_ds)
    if not shard_level:
        shards = shards[:2]  # fewer shards than the 4 readers: split by sample
    params = CropParams(num_points=64)
    single = ShardInstances(shards, params, seed=0, rank=0, world_size=1)
    every = sorted((d["key"], d["instance_id"]) for d in single)
    assert len(every) > 4
    seen = []
    for rank in range(2):
        ds = ShardInstances(shards, params, seed=0, rank=rank, world_size=2)
        ds.set_epoch(2)
        loader = torch.utils.data.DataLoader(ds, batch_size=None, num_workers=2, multiprocessing_context="fork")
        seen += [(d["key"], d["instance_id"]) for d in loader]
    assert sorted(seen) == every and len(set(seen)) == len(seen)
