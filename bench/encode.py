"""Encoding cost of one sample's members, and the exact alternatives for each image.

Makes a few samples (bundled assets, 640x480, as ``bench/generate.py``), then times
``reart_data.shards.encode_sample`` member by member, and for the PNG maps (colour, depth, ids,
NOCS preview: ours, libdeflate at other levels, OpenCV's libpng + zlib) and the NOCS EXR every
lossless option tried: ms per image (median of ``--repeat``)
and kB per image. Every option is checked to decode bit for bit. Run:
``.venv/bin/python bench/encode.py [--images 8] [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import io
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]

_P = cv2
CV2_PNG_OPTIONS = {  # name: OpenCV (libpng + zlib) imencode params; the first is what was written before libdeflate
    "cv2 L1 rle sub": [_P.IMWRITE_PNG_COMPRESSION, 1, _P.IMWRITE_PNG_STRATEGY, _P.IMWRITE_PNG_STRATEGY_RLE,
                       _P.IMWRITE_PNG_FILTER, _P.IMWRITE_PNG_FILTER_SUB],
    "cv2 L0 (stored)": [_P.IMWRITE_PNG_COMPRESSION, 0],
    "cv2 L1": [_P.IMWRITE_PNG_COMPRESSION, 1],
    "cv2 L3": [_P.IMWRITE_PNG_COMPRESSION, 3],
    "cv2 L1 rle up": [_P.IMWRITE_PNG_COMPRESSION, 1, _P.IMWRITE_PNG_STRATEGY, _P.IMWRITE_PNG_STRATEGY_RLE,
                      _P.IMWRITE_PNG_FILTER, _P.IMWRITE_PNG_FILTER_UP],
    "cv2 L1 rle none": [_P.IMWRITE_PNG_COMPRESSION, 1, _P.IMWRITE_PNG_STRATEGY, _P.IMWRITE_PNG_STRATEGY_RLE,
                        _P.IMWRITE_PNG_FILTER, _P.IMWRITE_PNG_FILTER_NONE],
}


def png_options(level: int) -> dict:
    """name -> encoder of an RGB or grey raster: ours (``image_io.encode_png`` at this kind's
    ``level``), libdeflate at the other levels, and OpenCV's (BGR handed over, as it wants)."""
    from reart_data import image_io

    out = {f"libdeflate L{level} sub (ours)": lambda im: image_io.encode_png(im, level)}
    for other in (1, 2, 3, 6):
        if other != level:
            out[f"libdeflate L{other} sub"] = lambda im, lv=other: image_io.encode_png(im, lv)
    for name, params in CV2_PNG_OPTIONS.items():
        out[name] = lambda im, params=params: cv2.imencode(
            ".png", im if im.ndim == 2 else np.ascontiguousarray(im[..., ::-1]), params)[1].tobytes()
    return out


def make_samples(n: int):
    sys.path.insert(0, str(REPO / "bench"))
    import generate as bench_generate

    from reart_data.shards import iter_samples
    from samert.config import load_config
    from samert.job import generate

    tmp = Path(tempfile.mkdtemp(prefix="reart-bench-encode-"))
    try:
        cfg = load_config(bench_generate.config(argparse.Namespace(real=False, images=n, reuse=4), tmp))
        generate(cfg, tmp / "ds", workers=1, progress=False)
        return list(iter_samples(tmp / "ds"))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def timed(fn, items, repeat: int) -> tuple[float, float, list]:
    """(median ms per item, kB per item, outputs of the last run)."""
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = [fn(x) for x in items]
        runs.append((time.perf_counter() - t0) / len(items) * 1e3)
    return statistics.median(runs), sum(len(b) for b in out) / len(items) / 1e3, out


def exr_bytes(nocs: np.ndarray, compression) -> bytes:
    import OpenEXR

    buf = io.BytesIO()
    OpenEXR.File({"compression": compression, "type": OpenEXR.scanlineimage},
                 {"RGB": np.ascontiguousarray(nocs, np.float32)}).write(buf)
    return buf.getvalue()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--images", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    import OpenEXR

    from reart_data import image_io
    from reart_data.shards import DEPTH_SCALE, encode_labels, encode_sample, finite_box, nocs_preview

    samples = make_samples(args.images)
    ms, kb, _ = timed(lambda s: b"".join(encode_sample(s).values()), samples, args.repeat)
    print(f"encode_sample (all members): {ms:.1f} ms, {kb:.0f} kB per image")
    for name, fn in [
        ("rgb.png", lambda s: image_io.encode_color(s.rgb)),
        ("depth.png", lambda s: image_io.encode_depth_png(s.depth, DEPTH_SCALE)),
        ("instance.png", lambda s: image_io.encode_label_png(s.instance)),
        ("part.png", lambda s: image_io.encode_label_png(s.part)),
        ("nocs.exr (object box)", lambda s: image_io.encode_exr(s.nocs, window=finite_box(s.nocs) or (0, 0, 1, 1))),
        ("nocs.exr (whole image)", lambda s: image_io.encode_exr(s.nocs)),
        ("nocs.png (incl. preview)",
         lambda s: image_io.encode_color(nocs_preview(s.nocs), png_level=image_io.PNG_LEVEL_MAP)),
        ("json", lambda s: encode_labels(s.labels)),
    ]:
        ms, kb, _ = timed(fn, samples, args.repeat)
        print(f"  {name:26s} {ms:6.2f} ms {kb:8.1f} kB")

    rasters = {  # kind: (images in PNG channel order, the level ours uses)
        "rgb": ([s.rgb for s in samples], image_io.PNG_LEVEL_IMAGE),
        "depth": ([image_io.decode_uint16_png(image_io.encode_depth_png(s.depth)) for s in samples],
                  image_io.PNG_LEVEL_IMAGE),
        "instance": ([s.instance for s in samples], image_io.PNG_LEVEL_MAP),
        "nocs preview": ([nocs_preview(s.nocs) for s in samples], image_io.PNG_LEVEL_MAP),
    }
    print("PNG options (ms / kB per image; all decode bit for bit):")
    for kind, (images, level) in rasters.items():
        cells = []
        for opt, fn in png_options(level).items():
            ms, kb, out = timed(fn, images, args.repeat)
            for im, b in zip(images, out, strict=True):
                back = cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_UNCHANGED)
                assert np.array_equal(back if back.ndim == 2 else back[..., ::-1], im), opt
            cells.append(f"{opt} {ms:.1f}/{kb:.0f}")
        print(f"  {kind:13s} " + " | ".join(cells))
    print("NOCS float32 EXR compressions (ms / kB per image; all decode bit for bit):")
    cells = []
    for name in ("ZIP", "ZIPS", "PIZ", "RLE", "NO", "ZSTD"):
        comp = getattr(OpenEXR, f"{name}_COMPRESSION", None)
        if comp is None:
            continue
        ms, kb, out = timed(lambda s, comp=comp: exr_bytes(s.nocs, comp), samples, args.repeat)
        for s, b in zip(samples, out, strict=True):
            assert np.array_equal(image_io.decode_exr(b).view(np.uint32), s.nocs.view(np.uint32)), name
        cells.append(f"{name}{' (ours)' if name == 'ZIP' else ''} {ms:.1f}/{kb:.0f}")
    print("  " + " | ".join(cells))


if __name__ == "__main__":
    main()
