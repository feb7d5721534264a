"""Re-derive a dataset's labels from its pixels and say where they disagree (``reart-data validate``).

Checks, per sample:
- NOCS: every part pixel with depth is back-projected, mapped through the part's NOCS pose
  (``p' = (R^T (p_cam - t)) / s``) and compared with the NOCS map; the error in metres is
  ``s * |p' - nocs|`` (median and 99th percentile, mm). Each part is judged (its own median) and
  the dataset (median and p99). Where the sample says a depth-sensor model was on, the depth is
  noisy along the rays only (zero-mean noise and quantisation, docs/labels.md), so the error of a
  pixel is measured without it: the NOCS point ``p = s R nocs + t`` against the ray of its pixel
  (lateral, exact) combined with the part's median depth offset ``median(p_z - depth)`` less
  three of its standard errors (the noise averages out of the median); same limits.
- masks: each instance's visible 2D box and pixel counts equal those of the maps; no id in the
  maps without a label; NOCS values inside [0, 1].
- distractors (schema 4): the same mask checks; none carries parts, joints, a category or NOCS
  (its pixels hold no NOCS value and part id 0), and no id is both an instance and a distractor.
- joints: the child link pose equals the parent pose composed with the rest offset and the
  joint motion (rotation about / translation along the labelled axis by state - rest).
- files: shards against the manifest (sizes, checksums, counts), readable members.
- samples marked ``real`` (labelled real frames, ``reart-data label-sequence``): every check above
  but NOCS, whose reprojection against the real depth is reported as the labels' fit quality.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .camera import Intrinsics
from .errors import InputError
from .labels import Sample, box_2d, joint_motion
from .rle import rle_decode
from .shards import check_manifest, load_manifest, read_shard
from .transforms import rotation_angle

log = logging.getLogger(__name__)


@dataclass
class Thresholds:
    nocs_median_mm: float = 1.0
    nocs_p99_mm: float = 3.0
    nocs_range_tol: float = 1e-3
    joint_mm: float = 0.05
    joint_deg: float = 0.01


@dataclass
class Report:
    samples: int = 0
    instances: int = 0
    distractors: int = 0               # distractor entries checked (schema 4)
    nocs_errors_mm: list[np.ndarray] = field(default_factory=list)
    noisy_nocs_errors_mm: list[np.ndarray] = field(default_factory=list)  # lateral + median depth offset
    parts_checked: int = 0
    noisy_offsets_mm: list[float] = field(default_factory=list)  # |median(z_nocs - depth)| per noisy part
    expected_samples: int = 0          # the manifest's count
    unread: list[str] = field(default_factory=list)  # shards with samples not read: "path: N not read"
    joint_errors: list[tuple[float, float]] = field(default_factory=list)  # (mm, deg)
    failures: list[str] = field(default_factory=list)
    noisy_samples: int = 0
    real_nocs_errors_mm: list[np.ndarray] = field(default_factory=list)  # samples marked real: fit quality
    real_samples: int = 0

    @property
    def ok(self) -> bool:
        return not self.failures

    def nocs_stats(self, noisy: bool = False) -> tuple[float, float, int]:
        """(median, 99th percentile, count) of the NOCS reprojection errors in mm."""
        errs = self.noisy_nocs_errors_mm if noisy else self.nocs_errors_mm
        if not errs:
            return float("nan"), float("nan"), 0
        e = np.concatenate(errs)
        if e.size == 0:
            return float("nan"), float("nan"), 0
        return float(np.median(e)), float(np.percentile(e, 99)), int(e.size)

    def table(self, thresholds: Thresholds) -> str:
        med, p99, n = self.nocs_stats()
        nmed, np99, nn = self.nocs_stats(noisy=True)
        jmm = max((e[0] for e in self.joint_errors), default=0.0)
        jdeg = max((e[1] for e in self.joint_errors), default=0.0)
        rows = [
            ("samples", f"{self.samples}", ""),
            ("instances", f"{self.instances}", ""),
            ("NOCS reprojection median (mm), exact depth", f"{med:.3f}" if n else "none",
             f"< {thresholds.nocs_median_mm}"),
            ("NOCS reprojection p99 (mm), exact depth", f"{p99:.3f}" if n else "none",
             f"< {thresholds.nocs_p99_mm}"),
            ("NOCS pixels checked (exact depth + depth-sensor)", f"{n} + {nn}", ""),
            ("joint error max (mm / deg)", f"{jmm:.4f} / {jdeg:.4f}",
             f"< {thresholds.joint_mm} / {thresholds.joint_deg}"),
            ("samples with a depth-sensor model", f"{self.noisy_samples}", ""),
            ("  their NOCS error median / p99 (mm, see docs)", f"{nmed:.3f} / {np99:.3f}",
             f"< {thresholds.nocs_median_mm} / {thresholds.nocs_p99_mm}"),
            ("  their median depth offset per part, median / max (mm)",
             f"{np.median(self.noisy_offsets_mm) if self.noisy_offsets_mm else float('nan'):.3f} / "
             f"{max(self.noisy_offsets_mm, default=float('nan')):.3f}", "(noise: 3 s.e. allowed)"),
            ("parts judged (own median)", f"{self.parts_checked}", f"< {thresholds.nocs_median_mm} each"),
            ("samples read / in the manifest", f"{self.samples} / {self.expected_samples}", "equal"),
            ("failures", f"{len(self.failures)}", "0"),
        ]
        if self.distractors:
            rows[2:2] = [("distractors (no parts, joints or NOCS)", f"{self.distractors}", "")]
        if self.real_samples:   # labelled real frames (reart-data label-sequence): reported, not judged
            e = np.concatenate(self.real_nocs_errors_mm) if self.real_nocs_errors_mm else np.zeros(0)
            fit = f"{np.median(e):.2f} / {np.percentile(e, 99):.2f}" if e.size else "none"
            rows[-1:-1] = [("real samples (labelled frames)", f"{self.real_samples}", ""),
                           ("  their NOCS reprojection median / p99 (mm): the fit quality", fit, "(reported)")]
        w = max(len(r[0]) for r in rows)
        lines = [f"{'check':<{w}}  {'measured':>18}  limit", "-" * (w + 30)]
        lines += [f"{a:<{w}}  {b:>18}  {c}" for a, b, c in rows]
        return "\n".join(lines)


def _T(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


def part_nocs_errors_mm(sample: Sample, noisy: bool | None = None, offsets: list[float] | None = None
                        ) -> list[tuple[dict, dict, np.ndarray]]:
    """``(instance, part, per-pixel errors in mm)`` of every part with checked pixels.

    Exact depth (``noisy`` False): ``s |p' - nocs|`` with ``p'`` the pixel back-projected through
    its depth into the part's NOCS frame. Depth with a sensor model (``noisy`` True; default: the
    sample's ``depth_sensor_model``): ``sqrt(lateral^2 + offset^2)`` where ``lateral`` is the
    distance of the NOCS point ``s R nocs + t`` from its pixel's ray (noise-free) and ``offset`` the
    part's median ``z_nocs - depth`` less three standard errors of that median (from the spread of
    the sample's offsets about their part medians), floored at 0."""
    if noisy is None:
        noisy = bool(sample.labels.get("depth_sensor_model"))
    K = Intrinsics.from_K(np.asarray(sample.labels["K"]), sample.labels["image"]["width"],
                          sample.labels["image"]["height"])
    ok = np.isfinite(sample.depth) & np.isfinite(sample.nocs).all(axis=-1)
    rays = K.pixel_rays() if noisy else None
    pts = None if noisy else K.backproject(np.nan_to_num(sample.depth, nan=0.0))
    found = []
    for inst in sample.instances:
        for part in inst["parts"]:
            m = (sample.instance == inst["id"]) & (sample.part == part["part_id"]) & ok
            if not m.any():
                continue
            pose = part["nocs_pose"]
            R, t, s = _T(pose["R"]), _T(pose["t"]), float(pose["s"])
            if not noisy:
                p_nocs = (pts[m] - t) @ R / s
                found.append((inst, part, np.linalg.norm(p_nocs - sample.nocs[m], axis=1) * s * 1000.0))
                continue
            p = s * sample.nocs[m].astype(np.float64) @ R.T + t          # NOCS points, camera frame
            lateral = np.linalg.norm(p - rays[m] * p[:, 2:3], axis=1)
            found.append((inst, part, (lateral, p[:, 2] - sample.depth[m].astype(np.float64))))
    if not noisy:
        return found
    spread = np.concatenate([dz - np.median(dz) for _, _, (_, dz) in found]) if found else np.zeros(0)
    sigma = 1.4826 * float(np.median(np.abs(spread))) if spread.size else 0.0   # robust noise s.d.
    out = []
    for inst, part, (lateral, dz) in found:
        se = 1.2533 * sigma / np.sqrt(dz.size)                                # s.e. of a median
        raw = abs(float(np.median(dz)))
        if offsets is not None:
            offsets.append(raw * 1000.0)
        offset = max(raw - 3.0 * se, 0.0)
        out.append((inst, part, np.hypot(lateral, offset) * 1000.0))
    return out


def nocs_errors_mm(sample: Sample, noisy: bool | None = None) -> np.ndarray:
    """Per-pixel NOCS errors (mm) of one sample, all parts together (see :func:`part_nocs_errors_mm`)."""
    errs = [e for _, _, e in part_nocs_errors_mm(sample, noisy)]
    return np.concatenate(errs) if errs else np.zeros(0)


def _check_amodal(visible: np.ndarray, entry: dict, what: str, fail) -> None:
    """The amodal mask (``mask_all``, schema 2 on) holds every visible pixel, and its pixel count
    is ``pixels_all``; samples made before it have neither and are not judged here."""
    if "mask_all" not in entry:
        return
    try:
        amodal = rle_decode(entry["mask_all"])
    except (InputError, KeyError, TypeError, ValueError, AttributeError) as e:
        fail(f"{what}: mask_all cannot be decoded ({getattr(e, 'what', e)})")
        return
    if amodal.shape != visible.shape:
        fail(f"{what}: mask_all is {amodal.shape[1]}x{amodal.shape[0]}, the image "
             f"{visible.shape[1]}x{visible.shape[0]}")
        return
    outside = int((visible & ~amodal).sum())
    if outside:
        fail(f"{what}: {outside} visible pixels lie outside its amodal mask (mask_all)")
    n = int(amodal.sum())
    if n != entry.get("pixels_all"):
        fail(f"{what}: amodal mask has {n} pixels, label says pixels_all {entry.get('pixels_all')}")


# What an articulated instance has and a distractor must not (docs/labels.md).
_NOT_DISTRACTOR = ("parts", "joints", "category", "naocs", "naocs_pose", "nocs", "nocs_pose")


def _check_distractors(sample: Sample, report: Report, instance_ids: set[int], where: str, fail) -> set[int]:
    """The checks of the sample's distractors (docs/labels.md); returns their ids."""
    ids: set[int] = set()
    for d in sample.distractors:
        what = f"{where} distractor {d.get('id')}"
        if d.get("kind") != "distractor":
            fail(f"{what}: kind {d.get('kind')!r}, expected 'distractor'")
        extra = [k for k in _NOT_DISTRACTOR if k in d]
        if extra:
            fail(f"{what}: carries {', '.join(extra)} (a distractor has no parts, joints, category or NOCS)")
        if d["id"] in instance_ids or d["id"] in ids:
            fail(f"{what}: id used twice")
        ids.add(d["id"])
        report.distractors += 1
        m = sample.instance == d["id"]
        n = int(m.sum())
        if n != d["pixels_visible"]:
            fail(f"{what}: {n} visible pixels, label says {d['pixels_visible']}")
        if box_2d(m) != d["bbox_visible"]:
            fail(f"{what}: visible box {box_2d(m)}, label says {d['bbox_visible']}")
        if np.isfinite(sample.nocs[m]).any():
            fail(f"{what}: {int(np.isfinite(sample.nocs[m]).any(axis=-1).sum())} of its pixels hold NOCS values")
        if (sample.part[m] != 0).any():
            fail(f"{what}: its pixels hold part ids {sorted(set(np.unique(sample.part[m]).tolist()) - {0})}")
        _check_amodal(m, d, what, fail)
    return ids


def check_sample(sample: Sample, report: Report, th: Thresholds, where: str) -> None:
    """Add one sample's checks to the report."""
    fail = report.failures.append
    key = sample.key
    lab = sample.labels
    report.samples += 1
    H, W = lab["image"]["height"], lab["image"]["width"]
    for name, arr in (("rgb", sample.rgb), ("depth", sample.depth), ("instance", sample.instance),
                      ("part", sample.part), ("nocs", sample.nocs)):
        if arr.shape[:2] != (H, W):
            fail(f"{where}: {key}.{name} is {arr.shape[1]}x{arr.shape[0]}, labels say {W}x{H}")
            return
    ids = {inst["id"] for inst in sample.instances}
    ids |= _check_distractors(sample, report, ids, f"{where}: {key}", fail)
    in_map = set(np.unique(sample.instance).tolist()) - {0}
    if in_map - ids:
        fail(f"{where}: {key}: instance ids {sorted(in_map - ids)} in the map have no label")
    finite = np.isfinite(sample.nocs).all(axis=-1)
    if finite.any():
        lo, hi = float(sample.nocs[finite].min()), float(sample.nocs[finite].max())
        if lo < -th.nocs_range_tol or hi > 1 + th.nocs_range_tol:
            fail(f"{where}: {key}: NOCS values in [{lo:.4f}, {hi:.4f}], outside [0, 1]")
    if (finite & (sample.instance == 0)).any():
        fail(f"{where}: {key}: NOCS values on background pixels")
    for inst in sample.instances:
        report.instances += 1
        m = sample.instance == inst["id"]
        n = int(m.sum())
        if n != inst["pixels_visible"]:
            fail(f"{where}: {key} instance {inst['id']}: {n} visible pixels, "
                 f"label says {inst['pixels_visible']}")
        if box_2d(m) != inst["bbox_visible"]:
            fail(f"{where}: {key} instance {inst['id']}: visible box {box_2d(m)}, "
                 f"label says {inst['bbox_visible']}")
        part_ids = {p["part_id"] for p in inst["parts"]}
        extra = set(np.unique(sample.part[m]).tolist()) - part_ids - {0}
        if extra:
            fail(f"{where}: {key} instance {inst['id']}: part ids {sorted(extra)} have no label")
        _check_amodal(m, inst, f"{where}: {key} instance {inst['id']}", fail)
        for part in inst["parts"]:
            pm = m & (sample.part == part["part_id"])
            k = int(pm.sum())
            if k != part["pixels_visible"]:
                fail(f"{where}: {key} instance {inst['id']} part {part['link']}: {k} visible pixels, "
                     f"label says {part['pixels_visible']}")
            _check_amodal(pm, part, f"{where}: {key} instance {inst['id']} part {part['link']}", fail)
        links = {name: _T(T) for name, T in inst["T_cam_link"].items()}
        for j in inst["joints"]:
            if j["parent"] not in links or j["child"] not in links:
                fail(f"{where}: {key} joint {j['name']}: parent or child link pose missing")
                continue
            M = joint_motion(j["type"], _T(j["axis_cam"]), _T(j["origin_cam"]), j["state"] - j["rest_state"])
            expected = M @ links[j["parent"]] @ _T(j["T_parent_child_rest"])
            got = links[j["child"]]
            dt = float(np.linalg.norm(expected[:3, 3] - got[:3, 3])) * 1000.0
            dr = float(np.degrees(rotation_angle(expected[:3, :3], got[:3, :3])))
            report.joint_errors.append((dt, dr))
            if not (dt <= th.joint_mm and dr <= th.joint_deg):  # NaN fails too
                fail(f"{where}: {key} instance {inst['id']} joint {j['name']}: child pose off by "
                     f"{dt:.3f} mm / {dr:.4f} deg from its joint state")
    if lab.get("real") is not None:   # real depth against a fitted model: the error is the fit's quality
        report.real_samples += 1
        report.real_nocs_errors_mm += [e for _, _, e in part_nocs_errors_mm(sample, noisy=False)]
        return
    noisy = bool(lab.get("depth_sensor_model"))
    report.noisy_samples += noisy
    for inst, part, errs in part_nocs_errors_mm(sample, noisy, report.noisy_offsets_mm):
        (report.noisy_nocs_errors_mm if noisy else report.nocs_errors_mm).append(errs)
        report.parts_checked += 1
        med = float(np.median(errs))
        if not med <= th.nocs_median_mm:  # NaN fails too
            fail(f"{where}: {key} instance {inst['id']} part {part['link']}: NOCS reprojection median "
                 f"{med:.2f} mm over {errs.size} pixels (limit {th.nocs_median_mm})")


def validate(folder: str | Path, th: Thresholds | None = None, progress: bool = False) -> Report:
    """Check every sample of a dataset folder; the report lists each disagreement."""
    th = th or Thresholds()
    report = Report()
    folder = Path(folder)
    report.failures += check_manifest(folder)
    entries = load_manifest(folder)["shards"]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(entries), unit="shard", desc="validate")
    for entry in entries:
        path = folder / str(entry.get("name"))
        expected = int(entry.get("samples", 0) or 0)
        report.expected_samples += expected
        read, bad = 0, []
        if path.is_file():
            for sample in read_shard(path, errors=bad):
                read += 1
                try:
                    check_sample(sample, report, th, str(path))
                except (KeyError, TypeError, ValueError, IndexError, AttributeError, ArithmeticError,
                        InputError) as e:
                    report.failures.append(f"{path}: {sample.key}: labels do not follow docs/labels.md "
                                           f"({type(e).__name__}: {e})")
            report.failures += bad
        if read < expected:
            report.unread.append(f"{path}: {expected - read} of its {expected} samples not read")
            report.failures.append(report.unread[-1])
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    for noisy, name in ((False, "NOCS reprojection"), (True, "NOCS error (depth-sensor samples)")):
        med, p99, n = report.nocs_stats(noisy)
        if n and not (med <= th.nocs_median_mm and p99 <= th.nocs_p99_mm):
            report.failures.append(f"{folder}: {name} median {med:.3f} mm / p99 {p99:.3f} mm exceeds "
                                   f"{th.nocs_median_mm} / {th.nocs_p99_mm} mm")
    if report.samples == 0:
        report.failures.append(f"{folder}: no samples")
    return report
