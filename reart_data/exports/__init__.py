"""Exports of a dataset to other trainers' formats: COCO instances (:mod:`.coco`), BOP (:mod:`.bop`).

Every export is built in a hidden folder beside ``OUT`` and renamed to ``OUT`` when complete, so
``OUT`` holds a whole export or nothing new. A non-empty ``OUT`` is refused; with ``force`` it is
replaced, but only when it is itself an earlier export (it holds :data:`MARKER`). ``docs/exports.md``
describes both layouts.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from pathlib import Path

from ..errors import InputError
from ..io import atomic_folder, atomic_write_text
from ..shards import iter_samples, load_manifest

MARKER = "reart_export.json"


def check_out(out: Path, force: bool, dataset: Path | None = None) -> None:
    """Raise InputError unless ``out`` may receive an export (see the module docstring)."""
    out = Path(out)
    if dataset is not None:
        d, o = Path(dataset).resolve(), out.resolve()
        if o == d or o in d.parents or d in o.parents:
            raise InputError("the export folder must not contain, or be inside, the dataset", out)
    if not out.exists():
        return
    if not out.is_dir():
        raise InputError("exists and is not a folder", out)
    if not any(out.iterdir()):
        return
    if not force:
        raise InputError("is not empty (pass --force to replace an earlier export)", out)
    if not (out / MARKER).is_file():
        raise InputError(f"is not empty and is no reart-data export (no {MARKER}): not replaced, even "
                         "with --force", out)


@contextlib.contextmanager
def staged_output(out: str | Path, force: bool, info: dict, dataset: str | Path | None = None
                  ) -> Iterator[Path]:
    """Yield a fresh hidden folder beside ``out``; on success write :data:`MARKER` (``info``) into it
    and move it to ``out`` (replacing an earlier export); on failure remove it."""
    out = Path(out)
    check_out(out, force, None if dataset is None else Path(dataset))
    with atomic_folder(out) as tmp:
        yield tmp
        atomic_write_text(tmp / MARKER, json.dumps(info, indent=1, sort_keys=True) + "\n")
        check_out(out, force)  # again: something may have appeared meanwhile


def samples_with_progress(dataset: str | Path, progress: bool, desc: str):
    """The samples of a dataset folder (or shard), with a tqdm bar when ``progress``."""
    samples = iter_samples(dataset)
    if not progress:
        return samples
    from tqdm import tqdm

    total = None
    if Path(dataset).is_dir():
        manifest = load_manifest(dataset)
        total = manifest.get("counts", {}).get("samples") or sum(s["samples"] for s in manifest["shards"])
    return tqdm(samples, total=total, desc=desc, unit="sample")
