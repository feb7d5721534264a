"""The background library: real RGB-D frames, each with its desk analysed and cached.

Layout of a library folder (see ``docs/backgrounds.md``)::

    LIB/library.json                 index: one record per frame (id, K, depth scale, source, hint,
                                     desk parameters of that frame)
    LIB/frames/<id>/                 the frame in the ``reart`` layout (reart_data.rgbd.save_frame)
    LIB/analysis/<id>.<key>.json     the desk (or why there is none), key = hash(depth, K, up, params, hint)

Every file is written atomically (temp name, then rename), so an interrupted run leaves either the
old or the new file, never half of one.

Why one module (~510 lines): the library index, its import and its per-frame desk cache are one
file format with its reader and writer (as bop_toolkit keeps a format's I/O in one place).
"""

from __future__ import annotations

import hashlib
import json
import logging
import re
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from reart_data.camera import Intrinsics
from reart_data.errors import InputError
from reart_data.image_io import save_color
from reart_data.io import atomic_write_text
from reart_data.rgbd import RGBDFrame, check_depth_units, list_frames, load_frame, save_frame, with_up

from .desk import ALGORITHM_VERSION, Desk, DeskParams, NoDeskError, find_desk
from .support import desk_inliers

log = logging.getLogger(__name__)

LIBRARY_FILE = "library.json"
LIBRARY_FORMAT = "samert.backgrounds/1"
ANALYSIS_FORMAT = "samert.desk-analysis/1"
FRAMES_DIR = "frames"
ANALYSIS_DIR = "analysis"
LIBRARY_DEPTH_SCALE = 0.0001  # metres per unit of the library's depth.png (0.1 mm; EXR kept exact too)


# ------------------------------------------------------------------------------------- library
@dataclass
class BackgroundRecord:
    """One frame of the library. ``K`` is the 3x3 camera matrix (pixels, OpenCV), ``depth_scale``
    metres per unit of ``frames/<id>/depth.png``; ``source`` the frame's provenance as loaded."""

    id: str
    name: str
    path: str                   # relative to the library root
    width: int
    height: int
    K: list[list[float]]
    depth_scale: float
    layout: str
    source: dict = field(default_factory=dict)
    hint_pixel: list[float] | None = None
    params: dict = field(default_factory=dict)   # DeskParams fields overriding the job's for this frame

    def to_dict(self) -> dict:
        return dict(self.__dict__)

    def desk_params(self, base: DeskParams | None = None) -> DeskParams:
        """The desk parameters of this frame: ``base`` (the job's or the command's) with the
        frame's own overrides on top."""
        try:
            return DeskParams.from_dict(self.params, base)
        except InputError as e:
            raise InputError(f"frame {self.id}: {e.what}") from None

    @classmethod
    def from_dict(cls, d: dict) -> BackgroundRecord:
        try:
            return cls(id=str(d["id"]), name=str(d["name"]), path=str(d["path"]), width=int(d["width"]),
                       height=int(d["height"]), K=d["K"], depth_scale=float(d["depth_scale"]),
                       layout=str(d.get("layout", "")), source=dict(d.get("source") or {}),
                       hint_pixel=d.get("hint_pixel"), params=dict(d.get("params") or {}))
        except (KeyError, TypeError, ValueError) as e:
            raise InputError(f"bad library record ({e!r})") from None


class BackgroundLibrary:
    """A library folder: :attr:`records` in ``library.json`` order."""

    def __init__(self, root: str | Path, records: list[BackgroundRecord] | None = None):
        self.root = Path(root)
        self.records: list[BackgroundRecord] = records or []

    @property
    def index_path(self) -> Path:
        return self.root / LIBRARY_FILE

    @classmethod
    def open(cls, root: str | Path, create: bool = False) -> BackgroundLibrary:
        """Open a library folder (``create``: start an empty one where there is none)."""
        root = Path(root)
        idx = root / LIBRARY_FILE
        if not idx.is_file():
            if create and (not root.exists() or root.is_dir()):
                return cls(root, [])
            raise InputError(f"not a background library (no {LIBRARY_FILE})", root)
        try:
            data = json.loads(idx.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise InputError(f"not valid JSON ({e})", idx) from None
        if not isinstance(data, dict) or data.get("format") != LIBRARY_FORMAT:
            raise InputError(f"not a background library index (expected format {LIBRARY_FORMAT!r})", idx)
        return cls(root, [BackgroundRecord.from_dict(r) for r in data.get("frames", [])])

    def save(self) -> None:
        data = {"format": LIBRARY_FORMAT, "frames": [r.to_dict() for r in self.records]}
        atomic_write_text(self.index_path, json.dumps(data, indent=1))

    def ids(self) -> list[str]:
        return [r.id for r in self.records]

    def record(self, id_: str) -> BackgroundRecord:
        for r in self.records:
            if r.id == id_:
                return r
        raise InputError(f"no frame {id_!r} in the library ({len(self.records)} frames)", self.root)

    def select(self, ids: Iterable[str] | None) -> list[BackgroundRecord]:
        """Records by id or fnmatch pattern (all when ``ids`` is empty or None)."""
        import fnmatch

        ids = list(ids or [])
        if not ids:
            return list(self.records)
        out: list[BackgroundRecord] = []
        for pat in ids:
            hits = [r for r in self.records if fnmatch.fnmatchcase(r.id, pat)]
            if not hits:
                raise InputError(f"no frame matches {pat!r} in the library", self.root)
            out += [r for r in hits if r not in out]
        return out

    def load(self, rec: BackgroundRecord | str) -> RGBDFrame:
        """The frame of a record, read back from the library."""
        rec = self.record(rec) if isinstance(rec, str) else rec
        frame = load_frame(self.root / rec.path, "reart")
        frame.name = rec.id
        return frame

    def analysis_path(self, id_: str, key: str) -> Path:
        return self.root / ANALYSIS_DIR / f"{id_}.{key}.json"


def _safe_id(text: str) -> str:
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._-")
    return s or "frame"


@dataclass
class ImportReport:
    added: list[str] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)   # (source path, why)


def import_backgrounds(src: str | Path, layout: str, into: str | Path, *, pattern: str | None = None,
                       prefix: str | None = None, intrinsics: str | Path | None = None,
                       overwrite: bool = False, progress: bool = True, depth_scale: float | None = None,
                       color_pattern: str | None = None, depth_pattern: str | None = None,
                       up=None, up_frame: str = "camera") -> ImportReport:
    """Bring the frames of a capture folder into a library (created if missing).

    Ids are ``<prefix>_<frame name>`` (prefix defaults to the source folder's name). A frame whose
    id is already there is kept unless ``overwrite``. A frame that does not load, or whose depth
    fails :func:`~reart_data.rgbd.check_depth_units` (a wrong scale), is reported and skipped.
    ``depth_scale``/``color_pattern``/``depth_pattern``: for layout ``generic``. ``up``: gravity's
    opposite for every frame, in the ``up_frame`` (``camera`` or ``world``, the latter through each
    frame's pose). Frames are stored in the ``reart`` layout: depth.png in 0.1 mm plus an exact depth.exr.
    """
    src = Path(src)
    if up_frame not in ("camera", "world"):
        raise InputError(f"up_frame must be 'camera' or 'world', got {up_frame!r}")
    lib = BackgroundLibrary.open(into, create=True)
    paths = list_frames(src, layout, pattern, depth_pattern=depth_pattern)
    if not paths:
        raise InputError(f"no {layout!r} frames found" + (f" matching {pattern!r}" if pattern else ""), src)
    prefix = _safe_id(prefix if prefix is not None else src.resolve().name)
    report = ImportReport()
    for path in tqdm(paths, desc="import", unit="frame", disable=not progress):
        try:
            frame = load_frame(path, layout, intrinsics=intrinsics, depth_scale=depth_scale,
                               color_pattern=color_pattern, depth_pattern=depth_pattern)
            if up is not None:
                frame = with_up(frame, up, up_frame)
            check_depth_units(frame)
        except InputError as e:
            log.warning("skipped %s", e)
            report.skipped.append((str(path), e.what))
            continue
        id_ = _safe_id(f"{prefix}_{frame.name}" if prefix else frame.name)
        exists = any(r.id == id_ for r in lib.records)
        if exists and not overwrite:
            report.skipped.append((str(path), f"already in the library as {id_}"))
            continue
        rel = f"{FRAMES_DIR}/{id_}"
        scale = LIBRARY_DEPTH_SCALE
        if np.nanmax(frame.depth, initial=0.0) > 65535 * scale:
            scale = 0.001
        save_frame(lib.root / rel, frame, depth_scale=scale, exr=True, overwrite=True)
        K = frame.intrinsics
        rec = BackgroundRecord(id=id_, name=frame.name, path=rel, width=K.width, height=K.height,
                               K=K.K.tolist(), depth_scale=scale, layout=layout, source=frame.source)
        if exists:
            lib.records = [rec if r.id == id_ else r for r in lib.records]
        else:
            lib.records.append(rec)
        report.added.append(id_)
        lib.save()  # after each frame: an interrupted import keeps what it has
    lib.save()
    return report


# ------------------------------------------------------------------------------------ analysis
def analysis_key(frame: RGBDFrame, params: DeskParams, hint_pixel=None) -> str:
    """Hash (hex, 16) of the depth (float32 metres, NaN as 0), K, image size, the frame's up,
    params, hint and :data:`~samert.desk.ALGORITHM_VERSION`."""
    h = hashlib.sha256()
    depth = np.nan_to_num(np.ascontiguousarray(frame.depth, dtype="<f4"), nan=0.0)
    h.update(depth.tobytes())
    K = frame.intrinsics
    meta = {"algorithm": ALGORITHM_VERSION, "K": [K.fx, K.fy, K.cx, K.cy, K.width, K.height],
            "params": params.to_dict(),
            "up": None if getattr(frame, "up", None) is None else [round(float(v), 9) for v in frame.up],
            "hint": None if hint_pixel is None else [float(v) for v in hint_pixel]}
    h.update(json.dumps(meta, sort_keys=True).encode())
    return h.hexdigest()[:16]


@dataclass
class Analysis:
    """The outcome for one frame: a desk, or why there is none."""

    id: str
    key: str
    desk: Desk | None
    reason: str | None
    seconds: float
    cached: bool = False
    details: dict = field(default_factory=dict)   # a refusal's rule and refused plane (NoDeskError.details)

    @property
    def ok(self) -> bool:
        return self.desk is not None

    def row(self) -> dict:
        """One line of the analysis table: found or refused, why, area (m^2), rms (mm), tilt
        against up (deg), confidence and the rule that decided (None where not known)."""
        if self.desk is not None:
            d = self.desk
            return {"id": self.id, "status": "found", "reason": "", "area_m2": d.support_area_m2,
                    "rms_mm": 1000 * d.inlier_rms_m, "tilt_deg": d.tilt_deg, "confidence": d.confidence,
                    "rule": d.rule}
        x = self.details
        return {"id": self.id, "status": "refused", "reason": self.reason or "", "area_m2": x.get("area_m2"),
                "rms_mm": x.get("rms_mm"), "tilt_deg": x.get("tilt_deg"), "confidence": None,
                "rule": x.get("rule", "")}

    def to_dict(self) -> dict:
        return {"format": ANALYSIS_FORMAT, "id": self.id, "key": self.key, "ok": self.ok,
                "reason": self.reason, "seconds": round(self.seconds, 4), "details": self.details,
                "desk": None if self.desk is None else self.desk.to_dict()}

    @classmethod
    def from_dict(cls, d: dict) -> Analysis:
        if d.get("format") != ANALYSIS_FORMAT:
            raise InputError(f"not a desk analysis (format {d.get('format')!r})")
        desk = None if d.get("desk") is None else Desk.from_dict(d["desk"])
        return cls(d["id"], d["key"], desk, d.get("reason"), float(d.get("seconds", 0.0)), cached=True,
                   details=dict(d.get("details") or {}))


def analysis_table(results: list[Analysis], width: int = 60) -> str:
    """The per-frame table ``analyse`` ends with (plain text, one row per frame): found or
    refused, the reason (cut to ``width`` characters), area, rms, tilt against up, confidence and
    the rule that decided."""
    def num(v, fmt: str) -> str:
        return "-" if v is None else format(v, fmt)

    head = ("frame", "result", "area m^2", "rms mm", "tilt deg", "conf", "rule", "reason")
    rows = []
    for r in results:
        x = r.row()
        reason = x["reason"] if len(x["reason"]) <= width else x["reason"][: width - 3] + "..."
        rows.append((x["id"], x["status"], num(x["area_m2"], ".3f"), num(x["rms_mm"], ".1f"),
                     num(x["tilt_deg"], ".1f"), num(x["confidence"], ".2f"), x["rule"] or "-", reason or "-"))
    widths = [max(len(str(c)) for c in col) for col in zip(head, *rows, strict=True)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths[:-1]) + "  {}"
    lines = [fmt.format(*head), fmt.format(*("-" * w for w in widths))]
    lines += [fmt.format(*row) for row in rows]
    return "\n".join(line.rstrip() for line in lines)


def analyse_frame(frame: RGBDFrame, params: DeskParams | None = None, hint_pixel=None,
                  id_: str | None = None) -> Analysis:
    """Find the desk of one frame; unusable input becomes a reason, never an exception."""
    params = params or DeskParams()
    key = analysis_key(frame, params, hint_pixel)
    t0 = time.perf_counter()
    details: dict = {}
    try:
        desk = find_desk(frame, hint_pixel=hint_pixel, params=params)
        reason = None
    except InputError as e:
        desk, reason = None, e.what
        details = dict(getattr(e, "details", None) or {})
    except Exception as e:  # noqa: BLE001 - a batch never dies on one frame; the bug is reported
        log.exception("%s: the desk analysis failed", id_ or frame.name)
        return Analysis(id_ or frame.name, "", None, f"analysis failed ({type(e).__name__}: {e})",
                        time.perf_counter() - t0)
    return Analysis(id_ or frame.name, key, desk, reason, time.perf_counter() - t0, details=details)


def analyse_record(lib: BackgroundLibrary, rec: BackgroundRecord, params: DeskParams | None = None,
                   force: bool = False, frame: RGBDFrame | None = None) -> Analysis:
    """The cached analysis of a library frame, computed and cached (atomically) if missing.

    ``params`` are the job's (or the command's) desk parameters; the frame's own overrides
    (``rec.params``) go on top, and the hint pixel stored with the frame is used. ``frame``: the
    record's frame if the caller has loaded it (``lib.load(rec)``), else it is loaded here."""
    try:
        params = rec.desk_params(params)
    except InputError as e:
        return Analysis(rec.id, "", None, f"bad desk parameters in the library: {e.what}", 0.0)
    try:
        frame = lib.load(rec) if frame is None else frame
    except InputError as e:
        return Analysis(rec.id, "", None, f"cannot load the frame: {e}", 0.0)
    key = analysis_key(frame, params, rec.hint_pixel)
    path = lib.analysis_path(rec.id, key)
    if path.is_file() and not force:
        try:
            res = Analysis.from_dict(json.loads(path.read_text()))
            if res.key == key:
                return res
        except (InputError, json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
            log.warning("%s: unreadable cache entry, recomputing (%s)", path, e)
    res = analyse_frame(frame, params, rec.hint_pixel, rec.id)
    if res.key:  # an unexpected failure (key "") is not cached
        atomic_write_text(path, json.dumps(res.to_dict(), indent=1))
    return res


def analyse_library(lib: BackgroundLibrary, params: DeskParams | None = None,
                    ids: Iterable[str] | None = None, force: bool = False,
                    progress: bool = True) -> list[Analysis]:
    """Analyse (or read from the cache) every selected frame; failures are results, not errors."""
    recs = lib.select(ids)
    out = []
    for rec in tqdm(recs, desc="analyse", unit="frame", disable=not progress):
        res = analyse_record(lib, rec, params, force)
        if not res.ok:
            log.info("%s: no usable desk: %s", rec.id, res.reason)
        out.append(res)
    return out


def set_overrides(lib: BackgroundLibrary, id_: str, *, hint: list[float] | None = None, clear_hint: bool = False,
                  params: dict | None = None, clear_params: bool = False) -> BackgroundRecord:
    """Store a frame's hint pixel and desk parameters in the library (validated; saved atomically).

    ``params`` are merged into the frame's stored overrides (``clear_params`` drops those first);
    both are part of the frame's analysis cache key, so the next analysis recomputes."""
    rec = lib.record(id_)
    if clear_hint:
        rec.hint_pixel = None
    if hint is not None:
        u, v = (float(x) for x in hint)
        if not (0 <= u < rec.width and 0 <= v < rec.height):
            raise InputError(f"hint pixel ({u:.0f}, {v:.0f}) lies outside the {rec.width}x{rec.height} image",
                             id_)
        rec.hint_pixel = [u, v]
    merged = {} if clear_params else dict(rec.params)
    merged.update(params or {})
    try:
        checked = DeskParams.from_dict(merged).to_dict()   # validates names and types
    except InputError as e:
        raise InputError(e.what, id_) from None
    rec.params = {k: checked[k] for k in merged}
    lib.save()
    return rec


def load_desk(lib: BackgroundLibrary, id_: str, params: DeskParams | None = None,
              frame: RGBDFrame | None = None) -> Desk:
    """The desk of a library frame (from the cache, analysing if needed); NoDeskError if it has none.
    ``frame``: the frame ``lib.load(id_)`` if the caller has it (not loaded again)."""
    res = analyse_record(lib, lib.record(id_), params, frame=frame)
    if res.desk is None:
        raise NoDeskError(f"no usable desk: {res.reason}", id_)
    return res.desk


# ------------------------------------------------------------------------------------- drawing
def _project(K: Intrinsics, pts: np.ndarray) -> np.ndarray:
    pts = np.array(pts, dtype=float)
    pts[..., 2] = np.maximum(pts[..., 2], 1e-6)
    return K.project(pts)


def _ring_px(desk: Desk, K: Intrinsics, xy: np.ndarray) -> np.ndarray:
    xy = np.asarray(xy, dtype=float)
    pts = desk.to_cam(np.c_[xy, np.zeros(len(xy))])
    return np.round(_project(K, pts) * 4).astype(np.int32)  # 2 bits of sub-pixel precision


def draw_desk(frame: RGBDFrame, desk: Desk | None, reason: str | None = None,
              params: DeskParams | None = None) -> np.ndarray:
    """An (H, W, 3) uint8 RGB picture of the analysis over the colour image.

    Green tint: the desk's inlier pixels; yellow: the support polygon's outline, cyan: its holes;
    magenta arrow: the plane normal (15 cm) at the desk origin, with the desk x (red) and y (green)
    axes; red boxes: obstacles, their footprints on the desk shaded red. Without a desk the reason
    is written on the image.
    """
    img = np.ascontiguousarray(frame.color.copy())
    K = frame.intrinsics
    font = cv2.FONT_HERSHEY_SIMPLEX
    scale = max(0.4, K.width / 1400.0)

    row_h = int(round(18 * scale / 0.45))

    def text(line: str, row: int, color=(255, 255, 255)) -> None:
        (tw, _), _ = cv2.getTextSize(line, font, scale, 1)
        y0, y1 = row * row_h, (row + 1) * row_h + 4
        img[y0:y1, : tw + 12] = (img[y0:y1, : tw + 12] * 0.35).astype(np.uint8)
        cv2.putText(img, line, (6, (row + 1) * row_h), font, scale, color, 1, cv2.LINE_AA)

    if desk is None:
        img = (img * 0.6).astype(np.uint8)
        text(f"{frame.name}: NO DESK", 0, (255, 80, 80))
        words, line, row = (reason or "").split(), "", 1
        for w in words:  # wrap the reason
            if len(line) + len(w) > int(K.width / (11 * scale / 0.45)):
                text(line, row)
                line, row = "", row + 1
            line = f"{line} {w}".strip()
        if line:
            text(line, row)
        return img

    inl = desk_inliers(frame.depth, desk, K, params)
    tint = np.array([40, 255, 40], np.float32)
    img[inl] = (0.55 * img[inl] + 0.45 * tint).astype(np.uint8)
    sh = 2  # shift bits of _ring_px
    n_holes = 0
    for poly in desk.polygons():
        cv2.polylines(img, [_ring_px(desk, K, np.asarray(poly.exterior.coords))], True, (255, 230, 0), 2,
                      cv2.LINE_AA, shift=sh)
        for hole in poly.interiors:
            n_holes += 1
            cv2.polylines(img, [_ring_px(desk, K, np.asarray(hole.coords))], True, (0, 220, 255), 1,
                          cv2.LINE_AA, shift=sh)
    edges = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7)]
    if desk.obstacles:
        shade = img.copy()
        for ob in desk.obstacles:
            foot = _ring_px(desk, K, np.asarray(ob.footprint().exterior.coords)[:4])
            cv2.fillPoly(shade, [foot], (255, 40, 40), cv2.LINE_AA, shift=sh)
        img = cv2.addWeighted(img, 0.6, shade, 0.4, 0.0)
    for ob in desk.obstacles:
        c = np.round(_project(K, desk.to_cam(ob.corners_desk())) * 4).astype(np.int32)
        for a, b in edges:
            cv2.line(img, tuple(c[a]), tuple(c[b]), (255, 40, 40), 1, cv2.LINE_AA, shift=sh)
    o = desk.T_cam_desk[:3, 3]
    R = desk.T_cam_desk[:3, :3]
    p0 = np.round(_project(K, o) * 4).astype(np.int32)
    for axis, col, length in ((R[:, 0], (255, 0, 0), 0.08), (R[:, 1], (0, 200, 0), 0.08),
                              (desk.normal, (255, 0, 255), 0.15)):
        p1 = np.round(_project(K, o + length * axis) * 4).astype(np.int32)
        cv2.arrowedLine(img, tuple(p0), tuple(p1), col, 2, cv2.LINE_AA, shift=sh, tipLength=0.2)
    n = desk.normal
    text(f"{frame.name}: desk n=({n[0]:+.2f},{n[1]:+.2f},{n[2]:+.2f}) d={desk.offset:.3f} m", 0)
    parts = len(desk.polygons())
    in_parts = f" in {parts} parts" if parts > 1 else ""
    text(f"support {desk.support_area_m2:.2f} m^2{in_parts}, {n_holes} holes, "
         f"{len(desk.obstacles)} obstacles, rms {1000 * desk.inlier_rms_m:.1f} mm, "
         f"confidence {desk.confidence:.2f}", 1)
    return img


def show(lib: BackgroundLibrary, ids: Iterable[str] | None, out: str | Path,
         params: DeskParams | None = None, progress: bool = True) -> list[Path]:
    """Draw the analysis of the selected frames to PNGs: ``out`` is a folder (``<id>.png`` in it)
    or, for one frame, a ``.png`` path."""
    recs = lib.select(ids)
    out = Path(out)
    single = out.suffix.lower() == ".png"
    if single and len(recs) != 1:
        raise InputError(f"a .png output takes one frame, {len(recs)} selected (give a folder)", out)
    written = []
    for rec in tqdm(recs, desc="show", unit="frame", disable=not progress):
        res = analyse_record(lib, rec, params)
        try:
            frame = lib.load(rec)
        except InputError as e:
            log.warning("%s: %s", rec.id, e)
            continue
        img = draw_desk(frame, res.desk, res.reason, params)
        path = out if single else out / f"{rec.id}.png"
        save_color(path, img)
        written.append(path)
    return written
