"""Webdataset-style tar shards of samples, the dataset manifest, and a streaming reader.

A shard ``NNNNNN.tar`` holds, per sample key ``KKKKKKKK``, the members ``KKKKKKKK.rgb.png``,
``.depth.png`` (uint16 mm), ``.instance.png``, ``.part.png`` (uint16), ``.nocs.exr`` (float32, the
object pixels' box as its data window),
``.nocs.png`` (8-bit, for viewing) and ``.json`` (the labels), in that order. Tar headers are
fixed (mtime 0, uid/gid 0, mode 0644) so equal samples give equal bytes. A shard is written to a
temporary name and renamed: it exists whole or not at all. ``manifest.json`` beside the shards
lists each shard with its sample count and SHA-256.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import tarfile
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from . import image_io
from .errors import InputError
from .io import atomic_path, atomic_write_text
from .labels import Sample, round_floats

log = logging.getLogger(__name__)

MANIFEST = "manifest.json"
MANIFEST_SCHEMA = "reart-data/manifest/1"
DEPTH_SCALE = 0.001  # metres per unit in depth PNGs
MEMBERS = ("rgb.png", "depth.png", "instance.png", "part.png", "nocs.exr", "nocs.png", "json")
REQUIRED = ("rgb.png", "depth.png", "instance.png", "part.png", "nocs.exr", "json")


def shard_name(index: int) -> str:
    return f"{index:06d}.tar"


def finite_box(nocs: np.ndarray) -> tuple[int, int, int, int] | None:
    """``(x0, y0, x1, y1)`` (max exclusive) around the pixels of a map with any finite channel,
    None if there are none."""
    finite = np.logical_or.reduce([np.isfinite(nocs[..., c]) for c in range(nocs.shape[-1])])
    rows, cols = np.flatnonzero(finite.any(axis=1)), np.flatnonzero(finite.any(axis=0))
    if len(rows) == 0:
        return None
    return int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1


def nocs_preview(nocs: np.ndarray, box: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """8-bit RGB view of a NOCS map (black off objects); ``box``: where its finite pixels lie
    (:func:`finite_box`; computed if not given)."""
    out = np.zeros(nocs.shape, np.uint8)
    box = finite_box(nocs) if box is None else box
    if box is None:
        return out
    x0, y0, x1, y1 = box
    crop = nocs[y0:y1, x0:x1]
    # Channel by channel, then flat indices: ~8x cheaper than isfinite(nocs).all(-1) and a 2-D mask.
    finite = np.flatnonzero(np.logical_and.reduce([np.isfinite(crop[..., c]) for c in range(crop.shape[-1])]))
    flat = crop.reshape(-1, crop.shape[-1])
    part = np.zeros(crop.shape, np.uint8)
    part.reshape(flat.shape)[finite] = np.clip(np.rint(flat[finite] * 255.0), 0, 255).astype(np.uint8)
    out[y0:y1, x0:x1] = part
    return out


def encode_sample(sample: Sample) -> dict[str, bytes]:
    """The members of one sample as bytes, by suffix (see :data:`MEMBERS`). The NOCS EXR holds
    the box of the object pixels only (its data window; NaN outside it when read back)."""
    where = f"sample {sample.key}"
    box = finite_box(sample.nocs)
    return {
        "rgb.png": image_io.encode_color(sample.rgb, ".png", where),
        "depth.png": image_io.encode_depth_png(sample.depth, DEPTH_SCALE, where),
        "instance.png": image_io.encode_label_png(sample.instance, where),
        "part.png": image_io.encode_label_png(sample.part, where),
        "nocs.exr": image_io.encode_exr(sample.nocs.astype(np.float32, copy=False), where, box or (0, 0, 1, 1)),
        "nocs.png": image_io.encode_color(nocs_preview(sample.nocs, box), ".png", where,
                                          png_level=image_io.PNG_LEVEL_MAP),
        "json": encode_labels(sample.labels),
    }


def encode_labels(labels: dict) -> bytes:
    """The JSON member of a label document: floats rounded, keys sorted, one line (without an
    indent the json module's C encoder runs: half the time of ``indent=1``, ``bench/encode.py``)."""
    return (json.dumps(round_floats(labels), sort_keys=True) + "\n").encode("utf-8")


def decode_sample(key: str, members: dict[str, bytes], where: str | Path) -> Sample:
    """A :class:`Sample` from its member bytes; a missing or broken member is an InputError."""
    missing = [m for m in REQUIRED if m not in members]
    if missing:
        raise InputError(f"sample {key} has no member {', '.join(missing)}", where)
    w = f"{where}: {key}"
    try:
        labels = json.loads(members["json"].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise InputError(f"{key}.json is not valid JSON ({type(e).__name__}: {e})", where) from None
    if not isinstance(labels, dict):
        raise InputError(f"{key}.json is not a label document (a JSON object)", where)
    scale = labels.get("depth_scale", DEPTH_SCALE)
    if isinstance(scale, bool) or not isinstance(scale, int | float) or not 0 < scale <= 1:
        raise InputError(f"{key}.json: depth_scale must be a positive number of metres, got {scale!r}", where)
    return Sample(
        key=key,
        rgb=image_io.decode_color(members["rgb.png"], f"{w}.rgb.png"),
        depth=image_io.decode_depth_png(members["depth.png"], float(scale), f"{w}.depth.png"),
        instance=image_io.decode_label_png(members["instance.png"], f"{w}.instance.png"),
        part=image_io.decode_label_png(members["part.png"], f"{w}.part.png"),
        nocs=image_io.decode_exr(members["nocs.exr"], f"{w}.nocs.exr"),
        labels=labels,
    )


def _tarinfo(name: str, size: int) -> tarfile.TarInfo:
    info = tarfile.TarInfo(name)
    info.size, info.mtime, info.mode = size, 0, 0o644
    info.uid = info.gid = 0
    info.uname = info.gname = ""
    return info


def write_shard(path: str | Path, samples: Iterable[Sample]) -> dict:
    """Write samples into one tar shard atomically; return its manifest entry."""
    return write_encoded_shard(path, ((s.key, encode_sample(s)) for s in samples))


def write_encoded_shard(path: str | Path, encoded: Iterable[tuple[str, dict[str, bytes]]]) -> dict:
    """:func:`write_shard` of samples already encoded: ``(key, encode_sample(sample))`` pairs."""
    path = Path(path)
    keys = []
    digest = hashlib.sha256()
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f, tarfile.open(fileobj=f, mode="w", format=tarfile.USTAR_FORMAT) as tar:
            for key, members in encoded:
                for suffix, data in members.items():
                    tar.addfile(_tarinfo(f"{key}.{suffix}", len(data)), io.BytesIO(data))
                keys.append(key)
        data = tmp.read_bytes()
        digest.update(data)
    return {"name": path.name, "samples": len(keys), "keys": keys, "bytes": len(data),
            "sha256": digest.hexdigest()}


def _split_member(name: str) -> tuple[str, str]:
    key, _, suffix = name.partition(".")
    return key, suffix


def read_shard(path: str | Path, skip_bad: bool = False, errors: list[str] | None = None) -> Iterator[Sample]:
    """Stream the samples of one shard without unpacking it.

    A truncated shard, a sample with a missing member or a member that does not decode raises
    :class:`InputError` naming the shard and the sample; with ``skip_bad`` such samples are logged
    and skipped (a truncated tail ends the shard); with an ``errors`` list they are skipped and
    their messages appended to it (what ``validate`` does, to read every good sample).
    """
    path = Path(path)
    if errors is not None:
        skip_bad = True
    if not path.is_file():
        raise InputError("shard does not exist", path)
    current: str | None = None
    members: dict[str, bytes] = {}

    def flush() -> Iterator[Sample]:
        if current is None:
            return
        try:
            yield decode_sample(current, members, path)
        except InputError as e:
            if not skip_bad:
                raise
            if errors is not None:
                errors.append(str(e))
            else:
                log.warning("skipping bad sample: %s", e)

    try:
        with tarfile.open(path, mode="r:") as tar:
            for info in tar:
                if not info.isfile():
                    continue
                key, suffix = _split_member(info.name)
                if key != current:
                    yield from flush()
                    current, members = key, {}
                f = tar.extractfile(info)
                data = f.read() if f is not None else b""
                if len(data) != info.size:
                    raise tarfile.ReadError(f"member {info.name} truncated")
                members[suffix] = data
    except (tarfile.TarError, EOFError, OSError) as e:
        where_in = f" after sample {current}" if current else ""
        msg = f"shard is truncated or corrupt{where_in} ({e})"
        if not skip_bad:
            raise InputError(msg, path) from None
        if errors is not None:
            errors.append(f"{path}: {msg}")
        else:
            log.warning("%s: %s", path, msg)
        return
    yield from flush()


def sha256_file(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def save_manifest(folder: str | Path, manifest: dict) -> None:
    """Write ``manifest.json`` atomically (sorted keys, stable bytes)."""
    manifest = {"schema": MANIFEST_SCHEMA, **manifest}
    text = json.dumps(round_floats(manifest), indent=1, sort_keys=True) + "\n"
    atomic_write_text(Path(folder) / MANIFEST, text)


def load_manifest(folder: str | Path) -> dict:
    path = Path(folder) / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError("no manifest.json: not a reart-data dataset folder", Path(folder)) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"manifest is not valid JSON ({e})", path) from None
    if manifest.get("schema") != MANIFEST_SCHEMA or not isinstance(manifest.get("shards"), list):
        raise InputError(f"not a {MANIFEST_SCHEMA} manifest", path)
    return manifest


def check_manifest(folder: str | Path) -> list[str]:
    """Disagreements between the manifest and the shards on disk (empty when they agree)."""
    folder = Path(folder)
    manifest = load_manifest(folder)
    problems = []
    listed = {s["name"] for s in manifest["shards"]}
    for entry in manifest["shards"]:
        path = folder / entry["name"]
        if not path.is_file():
            problems.append(f"{path}: listed in the manifest but missing")
            continue
        if path.stat().st_size != entry["bytes"]:
            problems.append(f"{path}: {path.stat().st_size} bytes, manifest says {entry['bytes']}")
        elif sha256_file(path) != entry["sha256"]:
            problems.append(f"{path}: checksum differs from the manifest")
    for path in sorted(folder.glob("*.tar")):
        if path.name not in listed:
            problems.append(f"{path}: shard not listed in the manifest")
    total = sum(s["samples"] for s in manifest["shards"])
    if manifest.get("counts", {}).get("samples", total) != total:
        problems.append(f"{folder / MANIFEST}: counts.samples={manifest['counts']['samples']} but shards "
                        f"hold {total}")
    return problems


def shard_paths(folder: str | Path) -> list[Path]:
    """The shards of a dataset folder in manifest order."""
    folder = Path(folder)
    return [folder / s["name"] for s in load_manifest(folder)["shards"]]


def iter_samples(folder_or_shards: str | Path | Iterable[str | Path], skip_bad: bool = False,
                 verify: bool = False) -> Iterator[Sample]:
    """All samples of a dataset folder (manifest order) or of the given shard files.

    ``verify`` (a dataset folder only): check each shard's size and SHA-256 against the manifest
    before reading it; a shard that differs raises :class:`InputError` (``validate`` always checks)."""
    entries: dict[str, dict] = {}
    if isinstance(folder_or_shards, str | Path) and Path(folder_or_shards).is_dir():
        folder = Path(folder_or_shards)
        listed = load_manifest(folder)["shards"]
        shards = [folder / s["name"] for s in listed]
        entries = {s["name"]: s for s in listed}
    elif isinstance(folder_or_shards, str | Path):
        shards = [Path(folder_or_shards)]
    else:
        shards = [Path(p) for p in folder_or_shards]
    if verify and not entries:
        raise InputError("verify needs a dataset folder (its manifest holds the checksums)", str(folder_or_shards))
    for path in shards:
        if verify:
            entry = entries[path.name]
            if not path.is_file():
                raise InputError("shard listed in the manifest is missing", path)
            if path.stat().st_size != entry.get("bytes") or sha256_file(path) != entry.get("sha256"):
                raise InputError("shard differs from the manifest (size or SHA-256): changed or damaged", path)
        yield from read_shard(path, skip_bad=skip_bad)


def iter_labels(dataset: str | Path) -> Iterator[tuple[str, dict]]:
    """``(key, label document)`` of every sample of a dataset folder (manifest order) or one shard,
    reading only the ``.json`` members (no image decoding)."""
    dataset = Path(dataset)
    paths = shard_paths(dataset) if dataset.is_dir() else [dataset]
    for path in paths:
        if not path.is_file():
            raise InputError("shard does not exist", path)
        try:
            with tarfile.open(path, mode="r:") as tar:
                for info in tar:
                    if not (info.isfile() and info.name.endswith(".json")):
                        continue
                    key = info.name.partition(".")[0]
                    f = tar.extractfile(info)
                    try:
                        doc = json.loads(f.read().decode("utf-8")) if f else None
                    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
                        raise InputError(f"{info.name} is not valid JSON ({e})", path) from None
                    yield key, doc
        except (tarfile.TarError, EOFError) as e:
            raise InputError(f"shard is truncated or corrupt ({e})", path) from None
