"""The one place that reads and writes image files: colour, depth, float (EXR), label maps, 16-bit PGM.

In memory: colour is ``(H, W, 3) uint8`` RGB (never BGR); depth is ``(H, W) float32`` metres with
NaN where invalid (never 0 m); label maps are ``(H, W) uint16`` ids. On disk: depth PNGs are
single-channel uint16 in units of ``scale`` metres (ours: millimetres, ``scale = 0.001``), 0 = no
reading; floats are EXR (float32, lossless ZIP). Every write goes through :func:`reart_data.io.atomic_path`
(temp name, then rename). Unreadable files, wrong dtypes and wrong shapes raise
:class:`~reart_data.errors.InputError` naming the file.
"""

from __future__ import annotations

import logging
import re
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np

from .errors import InputError
from .io import atomic_write_bytes

log = logging.getLogger(__name__)

COLOR_SUFFIXES = (".png", ".jpg", ".jpeg", ".ppm")
_MAX_U16 = 65535
# Every PNG we write (:func:`encode_png`): the "sub" row filter on every row, then one zlib stream
# from libdeflate (the ``deflate`` package) at level 1 for colour and depth, 2 for label maps
# (mostly long runs, where level 2 is both smaller and faster). Measured on generated samples
# (``bench/encode.py``): about twice as fast as OpenCV's libpng + zlib at its fastest exact
# settings (level 1, run-length strategy, "sub" filter: what was written before), within 11 % of
# its bytes. libdeflate's output depends only on its version, the level and the
# input (no CPU-dependent paths), so the bytes are the same on every machine; pinned in
# pyproject.toml so that they do not change with it.
PNG_LEVEL_IMAGE = 1
PNG_LEVEL_MAP = 2
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


# --------------------------------------------------------------------------------------- helpers
def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise InputError("file does not exist", path) from None
    except IsADirectoryError:
        raise InputError("is a folder, expected an image file", path) from None
    except OSError as e:
        raise InputError(f"cannot read ({e.strerror or e})", path) from None


def _decode_bytes(data: bytes, where: str | Path) -> np.ndarray:
    """Decode any image OpenCV reads, unchanged (channels BGR[A], native bit depth)."""
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    if img is None:
        raise InputError("cannot decode image (corrupt, truncated or not an image)", where)
    return img


def _decode(path: Path) -> np.ndarray:
    return _decode_bytes(_read_bytes(path), path)


def _encode_bytes(suffix: str, img: np.ndarray, where: str | Path, params: list[int] | None = None) -> bytes:
    """OpenCV's encoder for the formats other than PNG (JPEG, PPM)."""
    suffix = suffix.lower()
    try:
        ok, buf = cv2.imencode(suffix, img, params or [])
    except cv2.error as e:
        raise InputError(f"cannot encode as {suffix!r} ({str(e).strip().splitlines()[-1]})", where) from None
    if not ok:
        raise InputError(f"cannot encode as {suffix!r}", where)
    return buf.tobytes()


def _png_chunk(tag: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(data, zlib.crc32(tag)))


def encode_png(img: np.ndarray, level: int = PNG_LEVEL_IMAGE, where: str | Path = "<bytes>") -> bytes:
    """PNG bytes of ``(H, W) uint8|uint16`` (grey) or ``(H, W, 3) uint8`` (RGB, in that order):
    8-bit or 16-bit (big-endian, as PNG stores it), every row "sub"-filtered, the rows compressed
    as one zlib stream by libdeflate at ``level``; no other chunks (see ``PNG_LEVEL_IMAGE``)."""
    import deflate

    if img.dtype not in (np.uint8, np.uint16) or not (img.ndim == 2 or (img.ndim == 3 and img.shape[2] == 3)):
        raise InputError(f"PNG needs (H, W) or (H, W, 3) uint8/uint16, got {img.shape} {img.dtype}", where)
    if min(img.shape[:2]) <= 0:
        raise InputError(f"cannot encode an empty image as PNG (shape {img.shape})", where)
    H, W = img.shape[:2]
    channels = 1 if img.ndim == 2 else img.shape[2]
    rows = img.reshape(H, W * channels)
    if img.dtype == np.uint16:
        rows = rows.astype(">u2").view(np.uint8)
    bpp = channels * img.dtype.itemsize  # bytes per pixel: "sub" subtracts the pixel to the left
    filtered = np.empty((H, rows.shape[1] + 1), np.uint8)
    filtered[:, 0] = 1  # filter type 1: sub
    filtered[:, 1:bpp + 1] = rows[:, :bpp]
    np.subtract(rows[:, bpp:], rows[:, :-bpp], out=filtered[:, bpp + 1:])  # modulo 256, as PNG wants
    header = struct.pack(">IIBBBBB", W, H, 8 * img.dtype.itemsize, 2 if channels == 3 else 0, 0, 0, 0)
    return (_PNG_SIGNATURE + _png_chunk(b"IHDR", header)
            + _png_chunk(b"IDAT", deflate.zlib_compress(filtered, level)) + _png_chunk(b"IEND", b""))


def _require_array(a: object, path: Path, what: str) -> np.ndarray:
    if not isinstance(a, np.ndarray):
        raise InputError(f"{what} must be a numpy array, got {type(a).__name__}", path)
    return a


# ---------------------------------------------------------------------------------------- colour
def load_color(path: str | Path) -> np.ndarray:
    """Read an 8-bit colour image (PNG, JPEG, PPM, ...) as ``(H, W, 3) uint8`` RGB.

    Grey images are replicated to three channels and alpha is dropped; 16-bit colour is refused.
    """
    path = Path(path)
    return decode_color(_read_bytes(path), path)


def decode_color(data: bytes, where: str | Path = "<bytes>") -> np.ndarray:
    """:func:`load_color` of an encoded image held in memory."""
    img = _decode_bytes(data, where)
    if img.dtype != np.uint8:
        raise InputError(f"colour image is {img.dtype}, expected 8-bit", where)
    if img.ndim == 2:
        return np.repeat(img[..., None], 3, axis=2)
    if img.ndim == 3 and img.shape[2] == 3:
        return np.ascontiguousarray(img[..., ::-1])
    if img.ndim == 3 and img.shape[2] == 4:
        return np.ascontiguousarray(img[..., 2::-1])
    raise InputError(f"colour image has shape {img.shape}, expected (H, W, 3)", where)


def save_color(path: str | Path, rgb: np.ndarray, *, jpeg_quality: int = 95) -> None:
    """Write ``(H, W, 3) uint8`` RGB; the format follows the suffix (``.png``, ``.jpg``, ``.ppm``)."""
    path = Path(path)
    atomic_write_bytes(path, encode_color(rgb, path.suffix, path, jpeg_quality=jpeg_quality))


def encode_color(rgb: np.ndarray, suffix: str = ".png", where: str | Path = "<bytes>", *,
                 jpeg_quality: int = 95, png_level: int = PNG_LEVEL_IMAGE) -> bytes:
    """:func:`save_color` into memory: the encoded bytes of ``(H, W, 3) uint8`` RGB (``png_level``:
    see :func:`encode_png`)."""
    rgb = _require_array(rgb, where, "colour")
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise InputError(f"colour must be (H, W, 3) uint8 RGB, got {rgb.shape} {rgb.dtype}", where)
    if suffix.lower() not in COLOR_SUFFIXES:
        raise InputError(f"unknown colour image suffix {suffix!r} (use one of {COLOR_SUFFIXES})", where)
    if suffix.lower() == ".png":
        return encode_png(rgb, png_level, where)
    is_jpeg = suffix.lower() in (".jpg", ".jpeg")
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] if is_jpeg else None
    return _encode_bytes(suffix, np.ascontiguousarray(rgb[..., ::-1]), where, params)


# ------------------------------------------------------------------------------- 16-bit rasters
def load_uint16_png(path: str | Path) -> np.ndarray:
    """Read a single-channel 16-bit PNG as ``(H, W) uint16``, values as stored."""
    path = Path(path)
    return decode_uint16_png(_read_bytes(path), path)


def decode_uint16_png(data: bytes, where: str | Path = "<bytes>") -> np.ndarray:
    """:func:`load_uint16_png` of bytes in memory."""
    img = _decode_bytes(data, where)
    if img.ndim != 2:
        raise InputError(f"expected a single-channel image, got shape {img.shape}", where)
    if img.dtype != np.uint16:
        raise InputError(f"expected a 16-bit image, got {img.dtype}", where)
    return img


def load_depth_png(path: str | Path, scale: float) -> np.ndarray:
    """Read a uint16 depth PNG: ``metres = value * scale``; 0 (no reading) becomes NaN.

    ``scale`` is metres per stored unit (0.001 for millimetres; 1 / 5000 for TUM; 1e-4 for YCB-Video).
    Returns ``(H, W) float32`` metres.
    """
    path = Path(path)
    return decode_depth_png(_read_bytes(path), scale, path)


def decode_depth_png(data: bytes, scale: float, where: str | Path = "<bytes>") -> np.ndarray:
    """:func:`load_depth_png` of bytes in memory."""
    if not (np.isfinite(scale) and scale > 0):
        raise InputError(f"depth scale must be a positive number of metres per unit, got {scale}", where)
    raw = decode_uint16_png(data, where)
    depth = raw.astype(np.float32) * np.float32(scale)
    depth[raw == 0] = np.nan
    return depth


def save_depth_png(path: str | Path, depth_m: np.ndarray, scale: float = 0.001) -> None:
    """Write ``(H, W)`` float depth (metres) as a uint16 PNG in units of ``scale`` metres (default mm).

    Values are rounded to the nearest unit (error <= scale / 2); NaN, infinities and depths <= 0 are
    written as 0 (no reading); a positive depth that would round to 0 is stored as 1 unit so it stays
    valid. A finite depth beyond ``65535 * scale`` (65.535 m for mm) is an error.
    """
    path = Path(path)
    atomic_write_bytes(path, encode_depth_png(depth_m, scale, path))


def encode_depth_png(depth_m: np.ndarray, scale: float = 0.001, where: str | Path = "<bytes>") -> bytes:
    """:func:`save_depth_png` into memory: PNG bytes."""
    path = where
    depth_m = _require_array(depth_m, path, "depth")
    if depth_m.ndim != 2 or not np.issubdtype(depth_m.dtype, np.floating):
        raise InputError(f"depth must be (H, W) float metres, got {depth_m.shape} {depth_m.dtype}", path)
    if not (np.isfinite(scale) and scale > 0):
        raise InputError(f"depth scale must be a positive number of metres per unit, got {scale}", path)
    valid = np.isfinite(depth_m)  # on the input dtype: the same truth, fewer bytes read
    with np.errstate(invalid="ignore"):
        valid &= depth_m > 0
    units = np.divide(depth_m, scale, dtype=np.float64)  # in float64, whatever the input dtype
    np.rint(units, out=units)
    if units.size and units.max(where=valid, initial=0.0) > _MAX_U16:
        raise InputError(f"depth {np.nanmax(depth_m[valid]):.3f} m exceeds the uint16 range of this scale "
                         f"({_MAX_U16 * scale:.3f} m at {scale} m per unit)", path)
    np.maximum(units, 1.0, out=units)
    stored = np.zeros(units.shape, np.uint16)  # 0: no reading
    np.copyto(stored, units, casting="unsafe", where=valid)  # whole-array ops with where=: no gathers
    return encode_png(stored, PNG_LEVEL_IMAGE, path)


def load_label_png(path: str | Path) -> np.ndarray:
    """Read a single-channel id map (8- or 16-bit PNG) as ``(H, W) uint16``."""
    path = Path(path)
    return decode_label_png(_read_bytes(path), path)


def decode_label_png(data: bytes, where: str | Path = "<bytes>") -> np.ndarray:
    """:func:`load_label_png` of bytes in memory."""
    img = _decode_bytes(data, where)
    if img.ndim != 2 or img.dtype not in (np.uint8, np.uint16):
        raise InputError(f"label map must be a single-channel 8/16-bit image, got {img.shape} {img.dtype}",
                         where)
    return img.astype(np.uint16, copy=False)


def save_label_png(path: str | Path, labels: np.ndarray) -> None:
    """Write an ``(H, W)`` integer id map (values 0..65535) as a uint16 PNG."""
    path = Path(path)
    atomic_write_bytes(path, encode_label_png(labels, path))


def encode_label_png(labels: np.ndarray, where: str | Path = "<bytes>") -> bytes:
    """:func:`save_label_png` into memory: PNG bytes."""
    path = where
    labels = _require_array(labels, path, "label map")
    if labels.ndim != 2 or not (np.issubdtype(labels.dtype, np.integer) or labels.dtype == np.bool_):
        raise InputError(f"label map must be (H, W) integers, got {labels.shape} {labels.dtype}", path)
    if labels.size and (int(labels.min()) < 0 or int(labels.max()) > _MAX_U16):
        raise InputError(f"label ids must be in 0..{_MAX_U16}, got {labels.min()}..{labels.max()}", path)
    return encode_png(labels.astype(np.uint16), PNG_LEVEL_MAP, path)


# ------------------------------------------------------------------------------------ 16-bit PGM
_PGM_HEADER = re.compile(rb"P5(?:\s|#[^\n]*\n)+(\d+)(?:\s|#[^\n]*\n)+(\d+)(?:\s|#[^\n]*\n)+(\d+)\s")


def load_pgm16(path: str | Path, byteorder: str = ">") -> np.ndarray:
    """Read a binary (P5) PGM as ``(H, W) uint16``, reading the samples ourselves.

    Netpbm stores 16-bit samples big-endian (``byteorder=">"``); some writers (the NYU Depth v2 raw
    Kinect frames) store them little-endian under the same header: pass ``byteorder="<"``.
    8-bit PGMs (maxval < 256) are returned widened to uint16.
    """
    path = Path(path)
    if byteorder not in ("<", ">"):
        raise InputError(f"byteorder must be '<' or '>', got {byteorder!r}", path)
    data = _read_bytes(path)
    m = _PGM_HEADER.match(data)
    if m is None:
        raise InputError("not a binary PGM (expected a 'P5 width height maxval' header)", path)
    w, h, maxval = (int(g) for g in m.groups())
    if w <= 0 or h <= 0 or not 0 < maxval <= _MAX_U16:
        raise InputError(f"bad PGM header: {w}x{h}, maxval {maxval}", path)
    nbytes = 2 if maxval > 255 else 1
    body = data[m.end():]
    if len(body) < w * h * nbytes:
        raise InputError(f"PGM data is truncated: {len(body)} bytes for {w}x{h}x{nbytes}", path)
    dtype = np.dtype(np.uint8) if nbytes == 1 else np.dtype(f"{byteorder}u2")
    img = np.frombuffer(body, dtype=dtype, count=w * h).reshape(h, w)
    return img.astype(np.uint16)


def save_pgm16(path: str | Path, image: np.ndarray, byteorder: str = ">") -> None:
    """Write ``(H, W) uint16`` as a binary PGM (maxval 65535) with samples in ``byteorder``."""
    path = Path(path)
    image = _require_array(image, path, "image")
    if image.ndim != 2 or image.dtype != np.uint16:
        raise InputError(f"PGM image must be (H, W) uint16, got {image.shape} {image.dtype}", path)
    if byteorder not in ("<", ">"):
        raise InputError(f"byteorder must be '<' or '>', got {byteorder!r}", path)
    h, w = image.shape
    body = np.ascontiguousarray(image, dtype=np.dtype(f"{byteorder}u2")).tobytes()
    atomic_write_bytes(path, f"P5 {w} {h} {_MAX_U16}\n".encode("ascii") + body)


# ------------------------------------------------------------------------------------------- EXR
_EXR_NAMES = {1: ("Y",), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}


def load_exr(path: str | Path) -> np.ndarray:
    """Read an EXR (first part) as float32: ``(H, W)`` for one channel, ``(H, W, 3|4)`` for RGB(A)."""
    path = Path(path)
    if not path.is_file():
        raise InputError("file does not exist" if not path.exists() else "is not a file", path)
    return decode_exr(_read_bytes(path), path)


def decode_exr(data: bytes, where: str | Path = "<bytes>") -> np.ndarray:
    """:func:`load_exr` of bytes in memory."""
    import io

    import OpenEXR

    try:
        f = OpenEXR.File(io.BytesIO(data), separate_channels=True)
        channels = {name: np.asarray(ch.pixels) for name, ch in f.channels().items()}
    except (RuntimeError, ValueError, TypeError) as e:
        raise InputError(f"cannot read EXR ({str(e).strip().splitlines()[0]})", where) from None
    names = set(channels)
    if len(names) == 1:
        out = channels.popitem()[1].astype(np.float32, copy=False)
    else:
        order = next((o for o in (("R", "G", "B"), ("R", "G", "B", "A")) if names == set(o)), None)
        if order is None:
            raise InputError(f"unsupported EXR channels {sorted(names)} (expected one channel, RGB or RGBA)",
                             where)
        out = np.stack([channels[c] for c in order], axis=-1).astype(np.float32, copy=False)
    return _display_window(out, f.header(), where)


def _display_window(data: np.ndarray, header: dict, where: str | Path) -> np.ndarray:
    """The pixels of an EXR's display window: its data window placed in it, NaN elsewhere."""
    (dx0, dy0), (dx1, dy1) = (np.asarray(v, int) for v in header["dataWindow"])
    (wx0, wy0), (wx1, wy1) = (np.asarray(v, int) for v in header.get("displayWindow", header["dataWindow"]))
    if (dx0, dy0, dx1, dy1) == (wx0, wy0, wx1, wy1):
        return data
    if wx1 < wx0 or wy1 < wy0 or (wx1 - wx0 + 1) * (wy1 - wy0 + 1) > 1 << 28:
        raise InputError(f"EXR display window {wx0},{wy0}..{wx1},{wy1} is empty or too large", where)
    out = np.full((wy1 - wy0 + 1, wx1 - wx0 + 1, *data.shape[2:]), np.nan, np.float32)
    x0, y0, x1, y1 = max(dx0, wx0), max(dy0, wy0), min(dx1, wx1) + 1, min(dy1, wy1) + 1
    if x1 > x0 and y1 > y0:
        out[y0 - wy0:y1 - wy0, x0 - wx0:x1 - wx0] = data[y0 - dy0:y1 - dy0, x0 - dx0:x1 - dx0]
    return out


def save_exr(path: str | Path, array: np.ndarray) -> None:
    """Write float data losslessly (float32, ZIP): ``(H, W)`` -> channel ``Y``, ``(H, W, 3|4)`` -> RGB(A).

    NaN and infinities are stored as they are.
    """
    path = Path(path)
    atomic_write_bytes(path, encode_exr(array, path))


def encode_exr(array: np.ndarray, where: str | Path = "<bytes>",
               window: tuple[int, int, int, int] | None = None) -> bytes:
    """:func:`save_exr` into memory: EXR bytes. ``window`` ``(x0, y0, x1, y1)`` (pixels, max
    exclusive, not empty): store only that box, as the EXR's data window inside the full image
    (the display window); :func:`decode_exr` gives NaN outside it. For maps that are NaN outside
    a box (NOCS off the objects): the bytes and time follow the box."""
    import io

    import OpenEXR

    path = where
    array = _require_array(array, path, "EXR data")
    if array.dtype not in (np.float16, np.float32):
        raise InputError(f"EXR data must be float32 (or float16), got {array.dtype}; float64 is refused "
                         "rather than rounded silently: convert with .astype(np.float32)", path)
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[..., 0]
    nch = 1 if array.ndim == 2 else (array.shape[2] if array.ndim == 3 else 0)
    if nch not in _EXR_NAMES or min(array.shape[:2], default=0) <= 0:
        raise InputError(f"EXR data must be (H, W) or (H, W, 3|4), got {array.shape}", path)
    # Interleaved RGB(A) is handed over whole (the binding splits it into R, G, B(, A): the same
    # file as three planes, without copying them out first).
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    if window is not None:
        H, W = array.shape[:2]
        x0, y0, x1, y1 = (int(v) for v in window)
        if not (0 <= x0 < x1 <= W and 0 <= y0 < y1 <= H):
            raise InputError(f"EXR window {window} is empty or outside the {W}x{H} image", path)
        array = array[y0:y1, x0:x1]
        header |= {"dataWindow": (np.array([x0, y0], np.int32), np.array([x1 - 1, y1 - 1], np.int32)),
                   "displayWindow": (np.array([0, 0], np.int32), np.array([W - 1, H - 1], np.int32))}
    a = np.ascontiguousarray(array, dtype=np.float32)
    channels = {"".join(_EXR_NAMES[nch]) if nch > 1 else _EXR_NAMES[1][0]: a}
    buf = io.BytesIO()
    try:
        OpenEXR.File(header, channels).write(buf)
    except (RuntimeError, ValueError, TypeError) as e:
        raise InputError(f"cannot write EXR ({e})", path) from None
    return buf.getvalue()
