"""Re-derive a dataset's labels from its pixels and say where they disagree (``reart-data validate``).

Checks, per sample:
- NOCS: every part pixel with depth is back-projected, mapped through the part's NOCS pose
  (``p' = (R^T (p_cam - t)) / s``) and compared with the NOCS map; the error in metres is
  ``s * |p' - nocs|`` (median and 99th percentile, mm). Skipped (reported only) where the sample
  says a depth-sensor model was on.
- masks: each instance's visible 2D box and pixel counts equal those of the maps; no id in the
  maps without a label; NOCS values inside [0, 1].
- joints: the child link pose equals the parent pose composed with the rest offset and the
  joint motion (rotation about / translation along the labelled axis by state - rest).
- files: shards against the manifest (sizes, checksums, counts), readable members.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .camera import Intrinsics
from .errors import InputError
from .labels import Sample, box_2d, joint_motion
from .shards import check_manifest, read_shard, shard_paths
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
    nocs_errors_mm: list[np.ndarray] = field(default_factory=list)
    noisy_nocs_errors_mm: list[np.ndarray] = field(default_factory=list)  # reported, not judged
    joint_errors: list[tuple[float, float]] = field(default_factory=list)  # (mm, deg)
    failures: list[str] = field(default_factory=list)
    noisy_samples: int = 0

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
        nmed, np99, _ = self.nocs_stats(noisy=True)
        jmm = max((e[0] for e in self.joint_errors), default=0.0)
        jdeg = max((e[1] for e in self.joint_errors), default=0.0)
        rows = [
            ("samples", f"{self.samples}", ""),
            ("instances", f"{self.instances}", ""),
            ("NOCS reprojection median (mm)", f"{med:.3f}", f"< {thresholds.nocs_median_mm}"),
            ("NOCS reprojection p99 (mm)", f"{p99:.3f}", f"< {thresholds.nocs_p99_mm}"),
            ("NOCS pixels checked", f"{n}", ""),
            ("joint error max (mm / deg)", f"{jmm:.4f} / {jdeg:.4f}",
             f"< {thresholds.joint_mm} / {thresholds.joint_deg}"),
            ("samples with a depth-sensor model (NOCS not judged)", f"{self.noisy_samples}", ""),
            ("  their NOCS reprojection median / p99 (mm)", f"{nmed:.2f} / {np99:.2f}", "(sensor noise)"),
            ("failures", f"{len(self.failures)}", "0"),
        ]
        w = max(len(r[0]) for r in rows)
        lines = [f"{'check':<{w}}  {'measured':>18}  limit", "-" * (w + 30)]
        lines += [f"{a:<{w}}  {b:>18}  {c}" for a, b, c in rows]
        return "\n".join(lines)


def _T(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


def nocs_errors_mm(sample: Sample) -> np.ndarray:
    """Per-pixel NOCS reprojection errors (mm) of one sample, all parts together."""
    K = Intrinsics.from_K(np.asarray(sample.labels["K"]), sample.labels["image"]["width"],
                          sample.labels["image"]["height"])
    pts = K.backproject(np.nan_to_num(sample.depth, nan=0.0))
    ok_depth = np.isfinite(sample.depth)
    errs = []
    for inst in sample.instances:
        for part in inst["parts"]:
            m = (sample.instance == inst["id"]) & (sample.part == part["part_id"]) & ok_depth
            m &= np.isfinite(sample.nocs).all(axis=-1)
            if not m.any():
                continue
            pose = part["nocs_pose"]
            R, t, s = _T(pose["R"]), _T(pose["t"]), float(pose["s"])
            p_nocs = (pts[m] - t) @ R / s
            errs.append(np.linalg.norm(p_nocs - sample.nocs[m], axis=1) * s * 1000.0)
    return np.concatenate(errs) if errs else np.zeros(0)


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
        for part in inst["parts"]:
            k = int((m & (sample.part == part["part_id"])).sum())
            if k != part["pixels_visible"]:
                fail(f"{where}: {key} instance {inst['id']} part {part['link']}: {k} visible pixels, "
                     f"label says {part['pixels_visible']}")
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
            if dt > th.joint_mm or dr > th.joint_deg:
                fail(f"{where}: {key} instance {inst['id']} joint {j['name']}: child pose off by "
                     f"{dt:.3f} mm / {dr:.4f} deg from its joint state")
    errs = nocs_errors_mm(sample)
    if lab.get("depth_sensor_model"):
        report.noisy_samples += 1
        report.noisy_nocs_errors_mm.append(errs)
    else:
        report.nocs_errors_mm.append(errs)
        if errs.size and np.median(errs) > th.nocs_median_mm * 3:
            fail(f"{where}: {key}: NOCS reprojection median {np.median(errs):.2f} mm")


def validate(folder: str | Path, th: Thresholds | None = None, progress: bool = False) -> Report:
    """Check every sample of a dataset folder; the report lists each disagreement."""
    th = th or Thresholds()
    report = Report()
    folder = Path(folder)
    report.failures += check_manifest(folder)
    paths = shard_paths(folder)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(paths), unit="shard", desc="validate")
    for path in paths:
        if path.is_file():
            try:
                for sample in read_shard(path):
                    check_sample(sample, report, th, str(path))
            except InputError as e:
                report.failures.append(str(e))
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    med, p99, n = report.nocs_stats()
    if n and (med > th.nocs_median_mm or p99 > th.nocs_p99_mm):
        report.failures.append(f"{folder}: NOCS reprojection median {med:.3f} mm / p99 {p99:.3f} mm exceeds "
                               f"{th.nocs_median_mm} / {th.nocs_p99_mm} mm")
    if report.samples == 0:
        report.failures.append(f"{folder}: no samples")
    return report
