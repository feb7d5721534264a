"""The shard encoders are exact and their bytes fixed: the pinned PNG encoder (libdeflate), the whole-array depth
conversion, the NOCS preview and EXR, and shards written from pre-encoded members (the writer thread)."""

from __future__ import annotations

import io
import struct
import zlib

import cv2
import numpy as np
import pytest

from reart_data import image_io
from reart_data.errors import InputError
from reart_data.labels import Sample
from reart_data.rle import rle_counts
from reart_data.shards import (
    encode_sample,
    finite_box,
    iter_samples,
    nocs_preview,
    write_encoded_shard,
    write_shard,
)


def _rng():
    return np.random.default_rng(7)


def _png_chunks(data: bytes) -> list[tuple[bytes, bytes]]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    out, i = [], 8
    while i < len(data):
        n = struct.unpack(">I", data[i:i + 4])[0]
        tag, payload = data[i + 4:i + 8], data[i + 8:i + 8 + n]
        assert struct.unpack(">I", data[i + 8 + n:i + 12 + n])[0] == zlib.crc32(tag + payload)
        out.append((tag, payload))
        i += 12 + n
    return out


def _sub_rows_reference(img: np.ndarray) -> bytes:
    """PNG's "sub" filter by its definition, byte by byte: each byte minus the byte one pixel to its
    left (0 at the row start) modulo 256, a filter-type byte 1 before each row; 16-bit big-endian."""
    rows = img.astype(">u2").view(np.uint8) if img.dtype == np.uint16 else img
    rows = rows.reshape(img.shape[0], -1)
    bpp = rows.shape[1] // img.shape[1]
    out = bytearray()
    for row in rows.tolist():
        out.append(1)
        out += bytes((row[i] - (row[i - bpp] if i >= bpp else 0)) % 256 for i in range(len(row)))
    return bytes(out)


def test_pngs_are_sub_filtered_libdeflate_streams_that_decode_bit_for_bit():
    import deflate
    from PIL import Image

    rgb = _rng().integers(0, 256, (48, 64, 3), dtype=np.uint8)
    rgb[10:30, 5:40] = (200, 10, 30)  # runs, as in real images
    ids = np.zeros((48, 64), np.uint16)
    ids[5:20, 3:50], ids[25:40, 10:60] = 3, 65535
    depth = _rng().uniform(0.3, 2.0, (48, 64)).astype(np.float32)
    units = np.rint(depth.astype(np.float64) / 0.001).astype(np.uint16)
    for img, level, data in [(rgb, image_io.PNG_LEVEL_IMAGE, image_io.encode_color(rgb)),
                             (ids, image_io.PNG_LEVEL_MAP, image_io.encode_label_png(ids)),
                             (units, image_io.PNG_LEVEL_IMAGE, image_io.encode_depth_png(depth, 0.001))]:
        chunks = _png_chunks(data)
        assert [tag for tag, _ in chunks] == [b"IHDR", b"IDAT", b"IEND"]
        W, H, bits, colour = struct.unpack(">IIBB", chunks[0][1][:10])
        assert (H, W, bits, colour) == (*img.shape[:2], 8 * img.dtype.itemsize, 2 if img.ndim == 3 else 0)
        rows = _sub_rows_reference(img)
        assert zlib.decompress(chunks[1][1]) == rows
        assert chunks[1][1] == deflate.zlib_compress(rows, level)  # the pinned encoder and level
        back = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        assert np.array_equal(back if back.ndim == 2 else back[..., ::-1], img)
        assert np.array_equal(np.asarray(Image.open(io.BytesIO(data))).astype(img.dtype), img)
    assert np.array_equal(image_io.decode_color(image_io.encode_color(rgb)), rgb)
    with pytest.raises(InputError, match="empty image"):
        image_io.encode_label_png(np.zeros((0, 4), np.uint16))


def _depth_units_reference(d: np.ndarray, scale: float) -> np.ndarray:
    """The stored units by the definition in docs/labels.md, pixel by pixel."""
    out = np.zeros(d.shape, np.uint16)
    for idx, v in np.ndenumerate(d.astype(np.float64)):
        if np.isfinite(v) and v > 0:
            out[idx] = max(1, int(np.rint(v / scale)))
    return out


def test_depth_png_rounds_every_kind_of_value_as_documented():
    d = _rng().uniform(0.2, 3.0, (20, 30)).astype(np.float32)
    d[0, :8] = [np.nan, np.inf, -np.inf, 0.0, -0.5, 0.0004, 0.0005, 0.0015]  # invalid, tiny, ties
    d[1, :3] = [65.535, 0.0025, 1.0005]
    units = image_io.decode_uint16_png(image_io.encode_depth_png(d, 0.001))
    assert np.array_equal(units, _depth_units_reference(d, 0.001))
    assert units[0, :5].tolist() == [0] * 5 and units[0, 5] == 1 and units[1, 0] == 65535


def test_nocs_preview_matches_its_formula_and_encode_exr_is_exact():
    nocs = _rng().uniform(-0.05, 1.05, (24, 32, 3)).astype(np.float32)
    nocs[:5] = np.nan
    nocs[6, 7, 1] = np.nan  # one channel only: the pixel is off objects
    prev = nocs_preview(nocs)
    finite = np.isfinite(nocs).all(axis=-1)
    expected = np.where(finite[..., None], np.clip(np.rint(np.nan_to_num(nocs) * 255.0), 0, 255), 0)
    assert np.array_equal(prev, expected.astype(np.uint8))
    for a in (nocs, nocs[:, ::2], nocs[..., 0], np.concatenate([nocs, nocs[..., :1]], axis=-1)):
        back = image_io.decode_exr(image_io.encode_exr(a))  # non-contiguous, one channel, RGBA
        assert back.dtype == np.float32
        assert np.array_equal(back.view(np.uint32), np.ascontiguousarray(a).view(np.uint32))
    half = nocs.astype(np.float16)
    assert np.array_equal(image_io.decode_exr(image_io.encode_exr(half)), half.astype(np.float32), equal_nan=True)


def test_a_shard_from_pre_encoded_members_is_the_same_file(tmp_path):
    g = _rng()
    samples = []
    for k in range(2):
        nocs = g.uniform(0, 1, (16, 20, 3)).astype(np.float32)
        nocs[:, :10] = np.nan
        samples.append(Sample(key=f"{k:08d}", rgb=g.integers(0, 256, (16, 20, 3), dtype=np.uint8),
                              depth=g.uniform(0.5, 2, (16, 20)).astype(np.float32),
                              instance=np.full((16, 20), k + 1, np.uint16), part=np.ones((16, 20), np.uint16),
                              nocs=nocs, labels={"depth_scale": 0.001, "k": k}))
    a = write_shard(tmp_path / "a.tar", samples)
    b = write_encoded_shard(tmp_path / "b.tar", [(s.key, encode_sample(s)) for s in samples])
    assert (tmp_path / "a.tar").read_bytes() == (tmp_path / "b.tar").read_bytes()
    assert {k: v for k, v in a.items() if k != "name"} == {k: v for k, v in b.items() if k != "name"}
    for s, back in zip(samples, iter_samples(tmp_path / "b.tar"), strict=True):
        assert np.array_equal(back.rgb, s.rgb) and np.array_equal(back.instance, s.instance)
        assert np.array_equal(back.nocs.view(np.uint32), s.nocs.view(np.uint32))


def test_nocs_exr_holds_the_object_box_and_reads_back_whole():
    """encode_sample stores the NOCS over the box of its finite pixels (the EXR's data window):
    it decodes bit for bit to the whole map, NaN outside; an empty map too."""
    nocs = np.full((48, 64, 3), np.nan, np.float32)
    nocs[10:30, 20:41] = _rng().uniform(0, 1, (20, 21, 3))
    nocs[31, 5, 2] = 0.25  # a lone finite channel widens the box
    for n in (nocs, np.full((48, 64, 3), np.nan, np.float32)):
        sample = Sample("00000000", np.zeros((48, 64, 3), np.uint8), np.full((48, 64), np.nan, np.float32),
                        np.zeros((48, 64), np.uint16), np.zeros((48, 64), np.uint16), n, {"k": 1.5})
        data = encode_sample(sample)["nocs.exr"]
        back = image_io.decode_exr(data)
        assert back.shape == n.shape and np.array_equal(back.view(np.uint32), n.view(np.uint32))
    assert finite_box(nocs) == (5, 10, 41, 32)
    assert len(image_io.encode_exr(nocs, window=finite_box(nocs))) < len(image_io.encode_exr(nocs))
    with pytest.raises(InputError, match="window"):
        image_io.encode_exr(nocs, window=(3, 3, 3, 9))


def test_rle_counts_scan_only_the_set_columns_and_match_the_plain_runs():
    def plain(mask):  # every pixel in column-major order
        flat = mask.ravel(order="F")
        change = np.flatnonzero(flat[1:] != flat[:-1]) + 1
        counts = np.diff(np.concatenate([[0], change, [flat.size]])).tolist()
        return [0, *counts] if flat[0] else counts

    g = _rng()
    for _ in range(400):
        h, w = (int(v) for v in g.integers(1, 9, 2))
        m = g.random((h, w)) < g.choice([0.0, 0.2, 0.6, 1.0])
        m[:, : int(g.integers(0, w + 1))] = False
        assert rle_counts(m) == plain(m)
    assert rle_counts(np.zeros((3, 4), bool)) == [12] and rle_counts(np.ones((3, 4), bool)) == [0, 12]
