"""COCO run-length encoding (RLE) of binary masks, our own implementation (no dependency).

``rle_encode(mask)`` gives ``{"size": [h, w], "counts": str}``: run lengths over the column-major
pixel order, starting with a run of zeros, compressed to COCO's string form; byte-identical to
``pycocotools.mask.encode``. ``rle_decode`` reads compressed and uncompressed RLE. Samples store
their amodal masks this way (``mask_all``, ``docs/labels.md``); the COCO export writes them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .errors import InputError


def rle_counts(mask: np.ndarray) -> list[int]:
    """Uncompressed COCO RLE counts of a 2D mask: run lengths over the column-major (Fortran)
    pixel order, starting with a run of zeros (0 when the first pixel is set)."""
    mask = np.asarray(mask, bool)
    if mask.size == 0:
        return []
    # Only the columns holding set pixels are scanned: in column-major order they are one
    # stretch of the pixels, the columns before and after it add to the first and last runs.
    cols = np.flatnonzero(mask.any(axis=0))
    if len(cols) == 0:
        return [mask.size]
    h = mask.shape[0]
    flat = mask[:, cols[0]:cols[-1] + 1].ravel(order="F")
    change = np.flatnonzero(flat[1:] != flat[:-1]) + 1 + int(cols[0]) * h
    edges = [int(cols[0]) * h] if flat[0] else []  # the stretch starts with a set pixel
    end = (int(cols[-1]) + 1) * h
    tail = [end] if flat[-1] and end < mask.size else []  # ... and ends with one before the last column
    counts = np.diff(np.concatenate([[0], edges, change, tail, [mask.size]])).tolist()
    return counts


def counts_to_string(counts: Sequence[int]) -> str:
    """COCO's compressed RLE string (``rleToString`` of the COCO API): each count, less the count two
    before it from the fourth on, as 5-bit groups with a continuation bit, offset by 48 (ASCII)."""
    out = []
    for i, c in enumerate(counts):
        x = int(c) - (int(counts[i - 2]) if i > 2 else 0)
        more = True
        while more:
            ch = x & 0x1F
            x >>= 5  # arithmetic shift: a negative difference ends at -1
            more = x != -1 if ch & 0x10 else x != 0
            if more:
                ch |= 0x20
            out.append(chr(ch + 48))
    return "".join(out)


def string_to_counts(s: str) -> list[int]:
    """Inverse of :func:`counts_to_string` (``rleFrString`` of the COCO API)."""
    counts: list[int] = []
    p = 0
    while p < len(s):
        x, k, more = 0, 0, True
        while more:
            if p >= len(s):
                raise InputError("truncated RLE string")
            c = ord(s[p]) - 48
            x |= (c & 0x1F) << (5 * k)
            more = bool(c & 0x20)
            p += 1
            k += 1
            if not more and c & 0x10:
                x |= -1 << (5 * k)
        if len(counts) > 2:
            x += counts[-2]
        counts.append(x)
    return counts


def rle_encode(mask: np.ndarray, compressed: bool = True) -> dict:
    """``{"size": [h, w], "counts": ...}`` of a 2D mask: counts as COCO's string (compressed) or as
    a list of ints (uncompressed RLE, as COCO writes for ``iscrowd`` annotations)."""
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise InputError(f"a mask must be 2D, got shape {mask.shape}")
    counts = rle_counts(mask)
    return {"size": [int(mask.shape[0]), int(mask.shape[1])],
            "counts": counts_to_string(counts) if compressed else counts}


def rle_decode(rle: dict) -> np.ndarray:
    """The ``(h, w)`` bool mask of a compressed or uncompressed COCO RLE."""
    h, w = (int(v) for v in rle["size"])
    counts = rle["counts"]
    if isinstance(counts, bytes):
        counts = counts.decode("ascii")
    if isinstance(counts, str):
        counts = string_to_counts(counts)
    counts = np.asarray(counts, np.int64)
    if counts.sum() != h * w or (counts < 0).any():
        raise InputError(f"RLE counts sum to {int(counts.sum())}, expected {h * w} for size {h}x{w}")
    values = np.arange(len(counts)) % 2 == 1
    return np.repeat(values, counts).reshape((h, w), order="F")
