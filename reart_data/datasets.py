"""Loading shards for training: webdataset decoders, a collate, an image-level map-style dataset,
and the rank- and worker-aware split of the data for distributed training (DDP).

- :func:`wds_decode` is a `webdataset <https://github.com/webdataset/webdataset>`_ decoder for our
  members: ``.decode(wds_decode)`` gives the very arrays :func:`reart_data.shards.iter_samples`
  gives (16-bit PNGs kept 16-bit, depth in metres with 0 -> NaN, NOCS EXR float32, labels dict),
  bit for bit, because both call the same decoders of :mod:`reart_data.image_io`.
- :func:`collate` batches samples: arrays of one shape are stacked (torch tensors when torch is
  installed), everything else (labels, whose instances differ per image; keys) is kept as a list.
- :class:`ShardImages` indexes the shards once (tar member offsets) and reads any sample by
  index: ``len`` and random access, for image-level training (detectors, segmentation).
- Every id of the ``instance`` map is of one kind (:func:`instance_kinds`): ``"articulated"``
  (``labels["instances"]``: parts, joints, NOCS, the training targets) or ``"distractor"``
  (``labels["distractors"]``, schema 4: rigid clutter with a mask and a pose, no parts or NOCS;
  :meth:`Sample.kind <reart_data.labels.Sample.kind>` asks for one id).
- :func:`distributed_split` finds the rank and world size (arguments, else
  ``torch.distributed``, else ``RANK`` / ``WORLD_SIZE``); :func:`rank_indices` gives one rank its
  share of an epoch, every sample exactly once over all ranks (no padding: counts differ by at
  most one between ranks), and the map-style loader's workers then share the rank's indices.
  ``reartnocs.data.ShardInstances`` (streamed instance crops) splits shards over
  ``rank x worker`` the same way (:func:`stream_split`).

See ``docs/labels.md`` ("Loading for training") for the snippets; tests: ``tests/test_loading.py``.
"""

from __future__ import annotations

import json
import os
import tarfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import image_io
from .errors import InputError
from .labels import Sample
from .shards import DEPTH_SCALE, decode_sample, shard_paths

# --------------------------------------------------------------------------------- webdataset
_LABEL_MAPS = ("instance.png", "part.png")


def wds_decode(key: str, data: bytes):
    """webdataset decoder of our members (``key`` the member suffix, e.g. ``"depth.png"``, with or
    without webdataset's leading dot): rgb and
    nocs previews uint8 RGB, ``depth.png`` float32 metres (NaN = no reading), ``instance.png`` /
    ``part.png`` uint16, ``nocs.exr`` float32 (H, W, 3), ``json`` the label dict. Other keys:
    None (webdataset then tries its next handler)."""
    key = key.lower().lstrip(".")  # webdataset passes ".depth.png"
    where = f"<webdataset {key}>"
    if key == "depth.png":
        return image_io.decode_depth_png(data, DEPTH_SCALE, where)
    if key in _LABEL_MAPS:
        return image_io.decode_label_png(data, where)
    if key in ("rgb.png", "nocs.png"):
        return image_io.decode_color(data, where)
    if key == "nocs.exr":
        return image_io.decode_exr(data, where)
    if key == "json":
        return json.loads(data.decode("utf-8"))
    return None


def collate(batch: Sequence):
    """Batch a list of samples (dicts or tuples of one layout): numeric arrays of one shape are
    stacked (``torch.Tensor`` when torch is installed, else numpy), the rest (label dicts, keys,
    strings, ragged arrays) kept as lists. Use as ``collate_fn`` / webdataset ``collation_fn``."""
    if not batch:
        return batch
    first = batch[0]
    if isinstance(first, dict):
        return {k: _stack([b[k] for b in batch]) for k in first}
    if isinstance(first, tuple | list):
        return type(first)(_stack(list(col)) for col in zip(*batch, strict=True))
    return _stack(list(batch))


def _stack(values: list):
    v0 = values[0]
    if isinstance(v0, np.ndarray) and v0.dtype.kind in "biuf" and all(
            isinstance(v, np.ndarray) and v.shape == v0.shape and v.dtype == v0.dtype for v in values):
        arr = np.stack(values)
        try:
            import torch
        except ImportError:
            return arr
        if arr.dtype == np.uint16:  # torch has no uint16 for most ops: widen without loss
            arr = arr.astype(np.int32)
        return torch.from_numpy(arr)
    return values


def sample_dict(sample: Sample) -> dict:
    """A sample as a plain dict (what :class:`ShardImages` returns): ``key``, the maps, ``labels``."""
    return {"key": sample.key, "rgb": sample.rgb, "depth": sample.depth, "instance": sample.instance,
            "part": sample.part, "nocs": sample.nocs, "labels": sample.labels}


def instance_kinds(labels: dict) -> dict[int, str]:
    """Instance id -> ``"articulated"`` or ``"distractor"`` for every labelled id of a sample's
    ``instance`` map (docs/labels.md); 0 (background) is not in it."""
    kinds = {int(i["id"]): "articulated" for i in labels.get("instances", [])}
    kinds.update({int(d["id"]): "distractor" for d in labels.get("distractors", [])})
    return kinds


# ------------------------------------------------------------------------------ distribution
def distributed_split(rank: int | None = None, world_size: int | None = None) -> tuple[int, int]:
    """``(rank, world_size)``: the arguments; else ``torch.distributed`` when initialised; else the
    ``RANK`` and ``WORLD_SIZE`` environment variables (torchrun); else ``(0, 1)``."""
    if rank is None or world_size is None:
        r, w = 0, 1
        try:
            import torch.distributed as dist

            if dist.is_available() and dist.is_initialized():
                r, w = dist.get_rank(), dist.get_world_size()
            else:
                r, w = int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1))
        except ImportError:
            r, w = int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1))
        rank = r if rank is None else rank
        world_size = w if world_size is None else world_size
    if not (world_size >= 1 and 0 <= rank < world_size):
        raise InputError(f"bad distributed split: rank {rank} of world size {world_size}")
    return int(rank), int(world_size)


def worker_split() -> tuple[int, int]:
    """``(worker id, number of workers)`` of the current torch DataLoader worker, ``(0, 1)`` outside."""
    try:
        import torch.utils.data as tud
    except ImportError:
        return 0, 1
    info = tud.get_worker_info()
    return (0, 1) if info is None else (info.id, info.num_workers)


def stream_split(rank: int, world_size: int) -> tuple[int, int]:
    """``(reader index, readers)`` of this process for iterable datasets: the readers are every
    (rank, worker) pair, ``index = rank * workers + worker``."""
    worker, workers = worker_split()
    return rank * workers + worker, world_size * workers


def rank_indices(shard_sizes: Sequence[int], rank: int, world_size: int, epoch: int = 0, seed: int = 0,
                 shuffle: bool = True) -> list[int]:
    """The sample indices (global, in shard order) this rank reads in ``epoch``.

    The shards are permuted with ``(seed, epoch)`` (unless ``shuffle`` is off), their samples laid
    end to end, and the run cut into ``world_size`` contiguous pieces (sizes differing by at most
    one): each rank reads few shards, and every sample is read once per epoch over all ranks. The
    rank's piece is then shuffled with ``(seed, epoch, rank)``."""
    starts = np.concatenate([[0], np.cumsum(shard_sizes)]).astype(np.int64)
    order = np.arange(len(shard_sizes))
    if shuffle:
        order = np.random.default_rng([seed, epoch]).permutation(len(shard_sizes))
    run = np.concatenate([np.arange(starts[i], starts[i + 1]) for i in order] or [np.zeros(0, np.int64)])
    n = len(run)
    piece = run[rank * n // world_size:(rank + 1) * n // world_size]
    if shuffle:
        piece = np.random.default_rng([seed, epoch, rank]).permutation(piece)
    return piece.astype(int).tolist()


# ------------------------------------------------------------------------- map-style dataset
def _base():
    try:
        import torch.utils.data as tud
    except ImportError:  # pragma: no cover - torch is optional
        return object
    return tud.Dataset


class ShardImages(_base()):
    """Image-level, map-style dataset over a dataset folder (or shard files): ``len`` and
    ``ds[i]`` (:func:`sample_dict`), samples in manifest order, read straight from the tars.

    The index (per sample: its shard and the offset and size of each member) is built once from
    the tar headers. For DDP pass :meth:`sampler` to the DataLoader: each rank gets its
    :func:`rank_indices` (call ``sampler.set_epoch``); the loader's workers share them out.
    """

    def __init__(self, folder_or_shards: str | Path | Sequence[str | Path]):
        if isinstance(folder_or_shards, str | Path):
            p = Path(folder_or_shards)
            self.shards = shard_paths(p) if p.is_dir() else [p]
        else:
            self.shards = [Path(s) for s in folder_or_shards]
        self.index: list[tuple[int, str, dict[str, tuple[int, int]]]] = []
        self.shard_sizes: list[int] = []
        for si, path in enumerate(self.shards):
            n0 = len(self.index)
            try:
                with tarfile.open(path, "r:") as tar:
                    for info in tar:
                        if not info.isfile():
                            continue
                        key, _, suffix = info.name.partition(".")
                        if not self.index or self.index[-1][1] != key or self.index[-1][0] != si:
                            self.index.append((si, key, {}))
                        self.index[-1][2][suffix] = (info.offset_data, info.size)
            except (tarfile.ReadError, EOFError, OSError) as e:
                raise InputError(f"cannot index the shard ({e})", path) from None
            self.shard_sizes.append(len(self.index) - n0)

    def __len__(self) -> int:
        return len(self.index)

    def read(self, i: int) -> Sample:
        """Sample ``i`` (0 <= i < len) as a :class:`Sample`."""
        si, key, members = self.index[i]
        path = self.shards[si]
        data = {}
        with open(path, "rb") as f:
            for suffix, (offset, size) in members.items():
                f.seek(offset)
                data[suffix] = f.read(size)
                if len(data[suffix]) != size:
                    raise InputError(f"member {key}.{suffix} truncated", path)
        return decode_sample(key, data, path)

    def __getitem__(self, i: int) -> dict:
        if not -len(self) <= i < len(self):
            raise IndexError(i)
        return sample_dict(self.read(i % len(self)))

    def sampler(self, rank: int | None = None, world_size: int | None = None, seed: int = 0,
                shuffle: bool = True) -> RankSampler:
        """A sampler giving this rank its share of every epoch (see :func:`rank_indices`)."""
        return RankSampler(self.shard_sizes, *distributed_split(rank, world_size), seed=seed, shuffle=shuffle)


class RankSampler:
    """Indices of one rank per epoch (:func:`rank_indices`); ``set_epoch`` as DistributedSampler."""

    def __init__(self, shard_sizes: Sequence[int], rank: int, world_size: int, seed: int = 0,
                 shuffle: bool = True):
        self.shard_sizes = list(shard_sizes)
        self.rank, self.world_size = rank, world_size
        self.seed, self.shuffle, self.epoch = seed, shuffle, 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def _indices(self) -> list[int]:
        return rank_indices(self.shard_sizes, self.rank, self.world_size, self.epoch, self.seed, self.shuffle)

    def __iter__(self):
        return iter(self._indices())

    def __len__(self) -> int:
        n = sum(self.shard_sizes)
        return (self.rank + 1) * n // self.world_size - self.rank * n // self.world_size
