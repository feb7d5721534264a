"""Training and evaluation of ReArtNOCS on the CPU (or a GPU when torch has one and the config asks).

Why one module of ~570 lines: config, checkpoints, the training loop and evaluation of the pose
network, which all read the same :class:`Config`.

Config (YAML, ``docs/reartnocs.md`` has a commented example; unknown keys are refused):

.. code-block:: yaml

    data:
      train: [data/toy_train]       # dataset folders (manifest.json + shards) or shard files
      val: [data/toy_val]           # optional: loss on it after every epoch
      unseen_models: []             # model ids never trained on (added to the manifests' unseen split)
      use_manifest_split: true      # also hold out the ``split.unseen`` models of the train manifests
    model: {num_points: 1024, max_parts: 8, width: 0.5, npoints: [256, 64, 16], ..., frame: desk,
            mirror_nocs: true}      # the input frame and the handedness-free NOCS (docs/reartnocs.md)
    train: {epochs: 10, lr: 0.001, batch_size: 16, seed: 0, workers: 2, jitter: 0.1, ...}
    out: runs/toy                   # checkpoints (last.pt), history.jsonl

Paths are relative to the working directory. Checkpoints are written atomically (a temporary file
renamed over ``last.pt``) every ``checkpoint_every`` steps and at the end of every epoch; a
``train`` with an existing ``last.pt`` resumes from it (same epoch, skipping the batches already
done: the data order is a function of the seed, the epoch and the worker count).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import yaml
from torch.utils.data import DataLoader

from reart_data.errors import InputError
from reart_data.evaluate import EvalSettings, evaluate, save_predictions
from reart_data.io import atomic_write_text, load_yaml
from reart_data.labels import round_floats

from .data import (
    INPUT_FRAMES,
    JOINT_CLASSES,
    CropParams,
    ShardInstances,
    dataset_shards,
    eval_instances,
    manifest_split,
    mirror_nocs,
)
from .loop import TrainingRun, start_run
from .loss import PAPER_WEIGHTS, reart_loss
from .model import ModelConfig, ReArtNOCS, per_class, split_joint
from .pose import Similarity, estimate_parts, pose_errors

log = logging.getLogger(__name__)

CKPT_FORMAT = "reartnocs/checkpoint/1"


# A category whose validation instances took the mirrored labels less often than this has learned
# its handedness (it is not mirror-symmetric): its poses are fitted as predicted, never mirrored.
MIRROR_RATE_MIN = 0.1
# A category whose root part rests upright (one NPCS axis within REST_TILT_DEG of the desk normal)
# in at least REST_SHARE_MIN of its validation instances gets that axis as its resting axis: the
# poses keep its root upright on the desk (pose.Rest) unless its points contradict it. The
# tolerance is well under the finest rotation threshold scored (5 deg): a body that stands on its
# base is within 0.25 deg in the labels (mostly 0.02); scissors lying on one blade, 0-6 deg
# off by model and by blade, do not rest on a fixed axis and are left alone.
REST_TILT_DEG = 3.0
REST_SHARE_MIN = 0.9
# The vertical faces seen in a crop give an upright body's yaw modulo 90 deg (data.edge_yaw). A
# category whose labelled upright roots have their side faces within EDGE_SPREAD_MAX_DEG of that
# direction in 90 % of its validation instances (that spread, on the bundled assets: box 3.2, drawer
# 2.6, stapler 4.3 deg; the cutter's and the flat scissors' more) has its poses turned onto it where
# they are farther off than that spread (pose.turned_to_edges). The cap is the coarsest rotation
# threshold scored: a direction off by more than that in a tenth of the instances cannot be
# expected to give poses within it.
EDGE_SPREAD_MAX_DEG = 10.0
LR_SCHEDULES = ("step", "cosine")


@dataclass
class DataConfig:
    train: list[str] = field(default_factory=list)
    val: list[str] = field(default_factory=list)
    unseen_models: list[str] = field(default_factory=list)
    use_manifest_split: bool = True


@dataclass
class NetConfig(ModelConfig):
    """The ``model:`` section: the network (:class:`ModelConfig`, its fields and defaults) and the
    points it reads (``num_points`` per crop, in ``frame``) and how its NOCS is judged."""

    num_points: int = 1024
    frame: str = "desk"      # input frame of the crops: "desk" (gravity-aligned) or "camera"
    mirror_nocs: bool = True  # handedness-free NOCS loss; poses resolve the mirror (reartnocs.loss)


@dataclass
class TrainConfig:
    epochs: int = 10
    lr: float = 1e-3
    batch_size: int = 16
    seed: int = 0
    workers: int = 2
    jitter: float = 0.1
    min_points: int = 64
    shuffle_buffer: int = 256
    weights: list[float] = field(default_factory=lambda: list(PAPER_WEIGHTS))
    type_ce: bool = True              # the joint type term adds cross-entropy to 1 - IoU (reartnocs.loss)
    lr_decay_epochs: int = 0          # halve the learning rate every this many epochs (0 = never)
    lr_schedule: str = "step"         # "step": lr_decay_epochs; "cosine": lr -> 0 over the step budget
    max_steps_per_epoch: int = 0      # 0 = the whole epoch
    max_minutes: float = 0.0          # stop (with a checkpoint) after this long; 0 = no limit
    checkpoint_every: int = 100       # steps
    val_batches: int = 50             # at most this many batches of data.val per epoch
    threads: int = 1                  # torch intra-op threads (0 = torch's default; on a shared CPU, more
                                      # threads than free cores is many times slower than 1)
    device: str = "cpu"


@dataclass
class Config:
    data: DataConfig = field(default_factory=DataConfig)
    model: NetConfig = field(default_factory=NetConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    out: str = "runs/reartnocs"

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def model_config(self) -> ModelConfig:
        values = {f.name: getattr(self.model, f.name) for f in dataclasses.fields(ModelConfig)}
        return ModelConfig(**{k: list(v) if isinstance(v, list) else v for k, v in values.items()})

    def crop(self, jitter: float | None = None) -> CropParams:
        return CropParams(self.model.num_points, self.model.max_parts,
                          self.train.jitter if jitter is None else jitter, self.train.min_points,
                          frame=self.model.frame)


def _build(cls, data: dict, where: str, path: Path):
    if not isinstance(data, dict):
        raise InputError(f"'{where}' must be a mapping", path)
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise InputError(f"unknown key(s) in '{where}': {', '.join(unknown)}", path)
    kwargs = {}
    for k, v in data.items():
        default = names[k].default_factory() if names[k].default_factory is not dataclasses.MISSING \
            else names[k].default
        key = f"{where}.{k}" if where else k
        if dataclasses.is_dataclass(default):
            v = _build(type(default), v or {}, key, path)
        elif isinstance(default, list):
            if isinstance(v, str):
                v = [v]
            if not isinstance(v, list):
                raise InputError(f"'{key}' must be a list", path)
        elif isinstance(default, bool):
            if not isinstance(v, bool):
                raise InputError(f"'{key}' must be true or false", path)
        elif isinstance(default, int | float):
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise InputError(f"'{key}' must be a number", path)
            v = type(default)(v)
        elif isinstance(default, str) and not isinstance(v, str):
            raise InputError(f"'{key}' must be a string", path)
        kwargs[k] = v
    return cls(**kwargs)


def load_config(path: str | Path) -> Config:
    """The training config from a YAML file (see the module doc); one-line InputError on problems."""
    path = Path(path)
    cfg = _build(Config, load_yaml(path) or {}, "", path)
    if not cfg.data.train:
        raise InputError("'data.train' lists no dataset", path)
    if cfg.model.frame not in INPUT_FRAMES:
        raise InputError(f"'model.frame' must be one of {', '.join(INPUT_FRAMES)}", path)
    if len(cfg.train.weights) != 5:
        raise InputError("'train.weights' needs 5 numbers (seg, nocs, loc, axis, type)", path)
    if cfg.train.lr_schedule not in LR_SCHEDULES:
        raise InputError(f"'train.lr_schedule' must be one of {', '.join(LR_SCHEDULES)}", path)
    if cfg.train.lr_schedule == "cosine" and cfg.train.max_steps_per_epoch <= 0:
        raise InputError("'train.lr_schedule: cosine' needs a step budget: 'train.max_steps_per_epoch' > 0 "
                         "(the budget is epochs x max_steps_per_epoch)", path)
    return cfg


def learning_rate(t: TrainConfig, epoch: int, global_step: int) -> float:
    """The learning rate of a step: ``"step"`` halves ``t.lr`` every ``t.lr_decay_epochs`` epochs;
    ``"cosine"`` goes from ``t.lr`` to 0 along half a cosine over the step budget
    ``t.epochs * t.max_steps_per_epoch`` (``global_step`` steps done before this one)."""
    if t.lr_schedule == "cosine":
        total = max(t.epochs * t.max_steps_per_epoch, 1)
        return t.lr * 0.5 * (1.0 + math.cos(math.pi * min(global_step, total) / total))
    return t.lr * (0.5 ** (epoch // t.lr_decay_epochs) if t.lr_decay_epochs > 0 else 1.0)


def held_out_models(cfg: Config) -> set[str]:
    """Model ids excluded from training: ``data.unseen_models`` plus the manifests' unseen split."""
    held = set(cfg.data.unseen_models)
    if cfg.data.use_manifest_split:
        for d in cfg.data.train:
            if Path(d).is_dir():
                held |= set(manifest_split(d)["unseen"])
    return held


# --------------------------------------------------------------------------------- checkpoints


def load_checkpoint(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise InputError("checkpoint does not exist", path)
    state = torch.load(path, map_location="cpu", weights_only=False)
    if not isinstance(state, dict) or state.get("format") != CKPT_FORMAT:
        raise InputError(f"not a {CKPT_FORMAT} checkpoint", path)
    return state


def model_from_checkpoint(state: dict) -> ReArtNOCS:
    model = ReArtNOCS(ModelConfig(**state["model_config"]))
    model.load_state_dict(state["model"])
    model.eval()
    return model


# ------------------------------------------------------------------------------------ training


def _batch_to(batch: dict, device: torch.device) -> dict:
    return {k: v.to(device) if torch.is_tensor(v) else v for k, v in batch.items()}


def _loader(ds: ShardInstances, cfg: Config) -> DataLoader:
    w = cfg.train.workers
    return DataLoader(ds, batch_size=cfg.train.batch_size, num_workers=w, drop_last=True,
                      persistent_workers=False, prefetch_factor=2 if w > 0 else None)


class RestTally:
    """Per category, how the root part of labelled crops stands on the desk: the root's NPCS
    direction of the desk normal ``gt_R[root]^T up`` per instance (the root: the lowest valid part
    without a parent part)."""

    def __init__(self) -> None:
        self.ups: dict[str, list[np.ndarray]] = {}
        self.edges: dict[str, list[float]] = {}
        self.with_edges = False   # whether any batch came with edges (then every category gets the keys)

    def add(self, categories: Sequence[str], up: np.ndarray, gt_R: np.ndarray, parent: np.ndarray,
            valid: np.ndarray, edge: np.ndarray | None = None) -> None:
        """One batch: ``up`` (B, 3) camera frame (zeros: no desk plane), ``gt_R`` (B, K+1, 3, 3),
        ``parent`` (B, K+1), ``valid`` (B, K+1), ``edge`` (B, 3) as in the crops (:mod:`reartnocs.data`).
        With ``edge``, an upright root's side-face error is kept too (:meth:`result`)."""
        for b, cat in enumerate(categories):
            roots = np.flatnonzero(np.asarray(valid[b], bool) & (np.asarray(parent[b]) == 0))
            roots = roots[roots > 0]
            if not len(roots) or np.linalg.norm(up[b]) < 0.5:
                continue
            R = np.asarray(gt_R[b][roots[0]], float)
            u = np.asarray(up[b], float)
            self.ups.setdefault(cat, []).append(R.T @ u)
            self.with_edges |= edge is not None
            if edge is None or np.linalg.norm(edge[b]) < 0.5:
                continue
            a = R.T @ u
            i = int(np.argmax(np.abs(a)))
            if np.degrees(np.arccos(min(abs(a[i]), 1.0))) > REST_TILT_DEG:
                continue   # not upright on an NPCS axis: its sides are not vertical faces
            side = R @ np.eye(3)[(i + 1) % 3]
            e = np.asarray(edge[b], float)
            phi = np.arctan2(u @ np.cross(e, side), e @ side)
            self.edges.setdefault(cat, []).append(abs(np.degrees((phi + np.pi / 4) % (np.pi / 2) - np.pi / 4)))

    def result(self) -> dict[str, dict]:
        """Per category ``{"axis": [x, y, z] | None, "share": s, "n": n}``: the signed NPCS axis
        nearest the up direction most often, the share of instances within
        :data:`REST_TILT_DEG` of it, and ``axis`` None below :data:`REST_SHARE_MIN`; with edges,
        ``edge_spread_deg`` the 90th percentile of how far upright roots' side faces turn from the
        crops' ``edge`` (modulo 90 deg) and ``edge_tol_deg`` that spread, None above
        :data:`EDGE_SPREAD_MAX_DEG`."""
        out = {}
        cos = np.cos(np.radians(REST_TILT_DEG))
        for cat, ups in sorted(self.ups.items()):
            d = np.asarray(ups)
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            axes = np.concatenate([np.eye(3), -np.eye(3)])
            shares = (d @ axes.T >= cos).mean(0)
            i = int(np.argmax(shares))
            out[cat] = {"axis": axes[i].tolist() if shares[i] >= REST_SHARE_MIN else None,
                        "share": round(float(shares[i]), 4), "n": len(d)}
            if self.with_edges:   # None: no upright root with an edge, or too wide a spread
                spread = float(np.quantile(self.edges[cat], 0.9)) if cat in self.edges else None
                out[cat]["edge_spread_deg"] = None if spread is None else round(spread, 3)
                out[cat]["edge_tol_deg"] = (round(spread, 3) if spread is not None and spread <= EDGE_SPREAD_MAX_DEG
                                            else None)
        return out


@torch.no_grad()
def validation_loss(model: ReArtNOCS, cfg: Config, device: torch.device, max_batches: int = 50) -> dict:
    """Mean loss terms over (at most ``max_batches`` batches of) ``data.val``, no jitter; with
    ``model.mirror_nocs`` also ``mirror_rate``: per category, the share of instances whose
    mirrored labels were nearer the prediction (:data:`MIRROR_RATE_MIN`); and ``rest``: how the
    categories rest on the desk (:class:`RestTally`, from the labels)."""
    ds = ShardInstances(dataset_shards(cfg.data.val), cfg.crop(jitter=0.0), seed=cfg.train.seed,
                        shuffle=False)
    model.eval()
    sums: dict[str, float] = {}
    flips: dict[str, list[int]] = {}
    rest = RestTally()
    n = 0
    for i, batch in enumerate(DataLoader(ds, batch_size=cfg.train.batch_size, num_workers=0)):
        if i >= max_batches:
            break
        rest.add(batch["category"], batch["up"].numpy(), batch["gt_R"].numpy(), batch["part_parent"].numpy(),
                 batch["part_valid"].numpy(), batch["edge"].numpy())
        batch = _batch_to(batch, device)
        info: dict = {}
        total, terms = reart_loss(model(batch["feat"]), batch, tuple(cfg.train.weights), cfg.model.mirror_nocs,
                                  info, cfg.train.type_ce)
        terms["total"] = float(total)
        for k, v in terms.items():
            sums[k] = sums.get(k, 0.0) + v
        for cat, f in zip(batch["category"], info.get("flip", []), strict=False):
            flips.setdefault(cat, []).append(int(f))
        n += 1
    model.train()
    out: dict = {k: v / max(n, 1) for k, v in sums.items()}
    if cfg.model.mirror_nocs:
        out["mirror_rate"] = {c: round(float(np.mean(f)), 4) for c, f in sorted(flips.items())}
    out["rest"] = rest.result()
    return out


def train(cfg: Config, resume: bool = True, progress: bool = True) -> dict:
    """Train (resuming from ``out/last.pt`` when ``resume`` and it exists); return the last
    checkpoint's state (without the weights)."""
    from tqdm import tqdm

    t = cfg.train
    out = start_run(cfg.out, t.threads, t.seed)
    device = torch.device(t.device)
    np.random.seed(t.seed)
    model = ReArtNOCS(cfg.model_config()).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=t.lr)
    held = held_out_models(cfg)
    state = {"format": CKPT_FORMAT, "config": cfg.to_dict(), "model_config": cfg.model_config().to_dict(),
             "crop": dataclasses.asdict(cfg.crop()), "unseen_models": sorted(held), "epoch": 0, "step": 0,
             "global_step": 0, "history": [], "workers": t.workers, "seconds": 0.0}
    run = TrainingRun(out, model, opt, state)
    old = run.resume(load_checkpoint, lambda old: old["model_config"] == state["model_config"] and
                     old["crop"] == state["crop"] and old["config"]["model"] == state["config"]["model"],
                     "model", ("epoch", "step", "global_step", "history", "seconds")) if resume else None
    if old is not None:
        if old.get("workers") != t.workers and state["step"]:
            log.warning("resuming mid-epoch with %s workers instead of %s: the rest of this epoch's data "
                        "order differs", t.workers, old.get("workers"))
        log.info("resumed from %s: epoch %d, step %d", run.last, state["epoch"], state["step"])
    atomic_write_text(out / "config.yaml", yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    shards = dataset_shards(cfg.data.train)
    ds = ShardInstances(shards, cfg.crop(), seed=t.seed, buffer=t.shuffle_buffer, exclude=held)
    log.info("training on %d shards, %d held-out models: %s", len(shards), len(held), ", ".join(sorted(held)))

    stopped = False
    model.train()
    while state["epoch"] < t.epochs and not stopped:
        epoch = state["epoch"]
        lr = learning_rate(t, epoch, state["global_step"])
        run.set_lr(lr)
        ds.set_epoch(epoch)
        skip = state["step"]
        bar = tqdm(_loader(ds, cfg), desc=f"epoch {epoch + 1}/{t.epochs}", unit="batch", disable=not progress,
                   total=t.max_steps_per_epoch or None)
        for i, batch in enumerate(bar):
            if i < skip:
                continue
            if t.max_steps_per_epoch and i >= t.max_steps_per_epoch:
                break
            batch = _batch_to(batch, device)
            if t.lr_schedule == "cosine":
                run.set_lr(learning_rate(t, epoch, state["global_step"]))
            terms = run.step(*reart_loss(model(batch["feat"]), batch, tuple(t.weights), cfg.model.mirror_nocs,
                                         type_ce=t.type_ce))
            state["step"] = i + 1
            state["global_step"] += 1
            bar.set_postfix(loss=f"{terms['total']:.3f}", seg=f"{terms['seg']:.3f}",
                            nocs=f"{terms['nocs']:.3f}")
            if t.checkpoint_every and state["global_step"] % t.checkpoint_every == 0:
                run.checkpoint()
            if run.out_of_time(t.max_minutes):
                stopped = True
                break
        bar.close()
        if stopped:
            log.info("time limit reached in epoch %d at step %d", epoch + 1, state["step"])
            run.checkpoint()
            break
        n, means = run.take_means()
        row = {"epoch": epoch + 1, "steps": n, "lr": lr, "seconds": round(state["seconds"], 1), "train": means}
        if cfg.data.val:
            row["val"] = validation_loss(model, cfg, device, t.val_batches)
        state["history"].append(row)
        state["epoch"], state["step"] = epoch + 1, 0
        run.checkpoint()
        with open(out / "history.jsonl", "a") as f:
            f.write(json.dumps(row) + "\n")
        log.info("epoch %d: %s", epoch + 1, json.dumps(row))
    return run.summary()


# ---------------------------------------------------------------------------------- inference


@torch.no_grad()
def predict_clouds(model: ReArtNOCS, clouds: Sequence[dict]) -> list[dict[str, np.ndarray]]:
    """Network outputs per cloud, per point (class-aware channels already picked by the predicted
    class): ``seg`` (M,), ``seg_prob`` (M,), ``nocs`` (M, 3), ``jtype_prob`` (M, 3), ``axis`` (M, 3),
    ``loc`` (M, 3)."""
    feat = torch.from_numpy(np.stack([c["feat"] for c in clouds]))
    out = model(feat)
    prob = out["seg"].softmax(1)
    conf, seg = prob.max(1)
    loc_all, axis_all = split_joint(out["joint"])
    res = {"seg": seg, "seg_prob": conf, "nocs": per_class(out["nocs"], seg).transpose(1, 2),
           "jtype_prob": out["jtype"].softmax(1).transpose(1, 2),
           "axis": per_class(axis_all, seg).transpose(1, 2), "loc": per_class(loc_all, seg).transpose(1, 2)}
    return [{k: v[i].numpy() for k, v in res.items()} for i in range(len(clouds))]


def instance_prediction(inst: dict, cloud: dict, pred: dict, refine: bool = True, score: float = 1.0,
                        rng: np.random.Generator | int | None = 0, mirror: bool = False,
                        rest_axis: np.ndarray | None = None, edge_tol_deg: float | None = None) -> dict:
    """One instance in the prediction format of ``reart_data.evaluate`` (poses in the camera frame,
    metres): parts with ``part_id``, ``nocs_pose``, ``nocs_extents`` (from the NOCS of the
    part's points), ``score`` (instance score x inlier share x mean class confidence); joints with
    ``child``, ``type``, ``axis``, ``origin``. ``mirror``: the network's NOCS is handedness-free
    (``model.mirror_nocs``). ``rest_axis``: the category's resting axis (:func:`rest_axes`); the
    root is kept upright on the crop's desk (``cloud["up"]``); ``edge_tol_deg``: the category's edge
    tolerance (:func:`edge_tolerances`); the upright root is turned onto the crop's ``edge``."""
    up, edge = cloud.get("up"), cloud.get("edge")
    est = estimate_parts(cloud["xyz"].astype(float), pred["seg"], pred["nocs"].astype(float),
                         pred["jtype_prob"], pred["axis"].astype(float), pred["loc"].astype(float),
                         refine=refine, rng=rng, mirror=mirror,
                         up=None if up is None else np.asarray(up, float), rest_axis=rest_axis,
                         edge=None if edge is None else np.asarray(edge, float), edge_tol_deg=edge_tol_deg)
    parts, joints = [], []
    for k, e in sorted(est.items()):
        m = pred["seg"] == k
        nocs = pred["nocs"][m]
        ext = np.clip(2.0 * np.quantile(np.abs(nocs - 0.5), 0.98, axis=0), 1e-3, 1.0)
        parts.append({"part_id": k, "nocs_pose": e.pose.as_dict(), "nocs_extents": ext.tolist(),
                      "score": float(score * e.score * pred["seg_prob"][m].mean())})
        jt = JOINT_CLASSES[e.jtype]
        j = {"child": k, "type": jt, "parent": e.parent}
        if e.axis_cam is not None:
            j["axis"] = e.axis_cam.tolist()
        if e.origin_cam is not None:
            j["origin"] = e.origin_cam.tolist()
        joints.append(j)
    return {"category": inst.get("category", ""), "score": float(score), "box": cloud["box"].tolist(),
            "instance_id": inst.get("id"), "model_id": inst.get("model_id", ""), "parts": parts,
            "joints": joints}


@dataclass
class _EvalAccumulator:
    """Predictions and simple per-part errors of one dataset."""

    refine: bool = True
    mirror: bool = False
    mirror_categories: set[str] | None = None   # None: every category may be mirrored
    rest_axes: dict = field(default_factory=dict)   # category -> resting axis (rest_axes)
    edge_tols: dict = field(default_factory=dict)   # category -> edge tolerance, deg (edge_tolerances)
    preds: dict = field(default_factory=dict)
    rows: list = field(default_factory=list)
    seg_ok: int = 0
    seg_n: int = 0
    nocs_err: list = field(default_factory=list)
    count: int = 0

    def add(self, predict: Callable[[list[dict]], list[dict]], items: list[tuple]) -> None:
        """Predict a batch of ``(sample, instance, cloud)`` with ``predict`` (clouds -> per-point
        outputs, :func:`predict_clouds`) and record their errors."""
        outs = predict([c for _, _, c in items])
        for (sample, inst, cloud), p in zip(items, outs, strict=True):
            self.count += 1
            self.seg_ok += int((p["seg"] == cloud["seg"]).sum())
            self.seg_n += len(cloud["seg"])
            ok = (cloud["seg"] > 0) & (p["seg"] == cloud["seg"])
            if ok.any():
                errs = [np.linalg.norm(p["nocs"][ok] - cloud["nocs"][ok], axis=1)]
                if self.mirror:  # the nearer of the labels and their mirror image, as in the loss
                    errs.append(np.linalg.norm(p["nocs"][ok] - mirror_nocs(cloud["nocs"][ok]), axis=1))
                self.nocs_err.extend(min(errs, key=np.mean).tolist())
            mirror = self.mirror and (self.mirror_categories is None or inst.get("category") in self.mirror_categories)
            pi = instance_prediction(inst, cloud, p, refine=self.refine, score=float(inst.get("score", 1.0)),
                                     mirror=mirror,   # a detection's score; labels have none
                                     rest_axis=self.rest_axes.get(inst.get("category")),
                                     edge_tol_deg=self.edge_tols.get(inst.get("category")))
            self.preds.setdefault(sample.key, []).append(pi)
            by_id = {q["part_id"]: q for q in pi["parts"]}
            jt = {j["child"]: j for j in pi["joints"]}
            for k in np.flatnonzero(cloud["part_valid"]):
                k = int(k)
                if not (cloud["seg"] == k).any():
                    continue   # part not visible in the crop
                row = {"key": sample.key, "model_id": inst.get("model_id"), "category": inst.get("category"),
                       "part": k, "rot_deg": math.inf, "trans_cm": math.inf, "type_ok": False}
                if k in by_id:
                    q = by_id[k]["nocs_pose"]
                    gt = Similarity(cloud["gt_R"][k].astype(float), cloud["gt_t"][k].astype(float),
                                    float(cloud["gt_s"][k]))
                    r, t, _ = pose_errors(Similarity(np.asarray(q["R"]), np.asarray(q["t"]), q["s"]), gt)
                    row.update(rot_deg=r, trans_cm=100 * t,
                               type_ok=JOINT_CLASSES.index(jt[k]["type"]) == int(cloud["part_jtype"][k]))
                self.rows.append(row)

    def summary(self) -> dict:
        out = summarise(self.rows)
        out["seg_acc"] = self.seg_ok / max(self.seg_n, 1)
        out["nocs_err_median"] = float(np.median(self.nocs_err)) if self.nocs_err else math.nan
        out["instances"] = self.count
        return out


def mirror_rates(state: dict, model: ReArtNOCS) -> dict[str, float] | None:
    """Per category, the share of validation instances the handedness-free network answered
    mirrored (:func:`validation_loss`): the last epoch's in the checkpoint's history, or measured
    now on its config's ``data.val`` when that is at hand; None when neither is."""
    for row in reversed(state.get("history", [])):
        if row.get("val", {}).get("mirror_rate"):
            return dict(row["val"]["mirror_rate"])
    cfg = _build(Config, state["config"], "", Path("checkpoint config"))
    if not cfg.data.val or not all(Path(p).exists() for p in cfg.data.val):
        log.warning("the checkpoint has no mirror rates and its validation data is not at hand: "
                    "every category's poses are tried mirrored")
        return None
    val = validation_loss(model, cfg, torch.device("cpu"), cfg.train.val_batches)
    model.eval()
    return val.get("mirror_rate")


def _rest_tally(state: dict, need: str) -> dict[str, dict] | None:
    """The last epoch's :class:`RestTally` result from the checkpoint's history when its rows hold
    ``need``, else measured now on the labels of its config's ``data.val``; None when neither is."""
    rest = next((row["val"]["rest"] for row in reversed(state.get("history", []))
                 if row.get("val", {}).get("rest")), None)
    if rest is not None and all(need in r for r in rest.values()):
        return rest
    cfg = _build(Config, state["config"], "", Path("checkpoint config"))
    if not cfg.data.val or not all(Path(p).exists() for p in cfg.data.val):
        return None
    tally = RestTally()
    ds = ShardInstances(dataset_shards(cfg.data.val), CropParams(**state["crop"]), seed=cfg.train.seed,
                        shuffle=False)
    n = cfg.train.val_batches * cfg.train.batch_size
    keys = ("up", "gt_R", "part_parent", "part_valid", "edge")
    for i, c in enumerate(ds):
        if i >= n:
            break
        tally.add([c["category"]], *(np.asarray(c[k])[None] for k in keys))
    return tally.result()


def rest_axes(state: dict) -> dict[str, np.ndarray]:
    """Per category resting upright (:class:`RestTally`), its root's NPCS resting axis: from the
    last epoch's validation in the checkpoint's history, or measured now on the labels of its
    config's ``data.val`` when that is at hand; empty when neither is (no category is kept upright)."""
    rest = _rest_tally(state, "axis")
    if rest is None:
        log.warning("the checkpoint has no resting axes and its validation data is not at hand: "
                    "no category is kept upright")
        return {}
    return {c: np.asarray(r["axis"], float) for c, r in rest.items() if r["axis"] is not None}


def edge_tolerances(state: dict) -> dict[str, float]:
    """Per category resting upright whose side faces follow the crops' edges (:class:`RestTally`,
    :data:`EDGE_SPREAD_MAX_DEG`), the tolerance in degrees beyond which its poses are turned onto
    them (:func:`reartnocs.pose.turned_to_edges`); as :func:`rest_axes`, from the history or the
    validation labels, empty when neither is at hand."""
    rest = _rest_tally(state, "edge_tol_deg")
    if rest is None:
        log.warning("the checkpoint has no edge tolerances and its validation data is not at hand: "
                    "no pose is turned onto the edges seen")
        return {}
    axes = rest_axes(state)
    return {c: float(r["edge_tol_deg"]) for c, r in rest.items() if r.get("edge_tol_deg") is not None and c in axes}


def oracle_outputs(clouds: Sequence[dict]) -> list[dict[str, np.ndarray]]:
    """The labels of labelled clouds in the form of :func:`predict_clouds` (segmentation, NOCS,
    joint type, axis and votes as given, confidence 1): the oracle that bounds what poses from
    a perfect network can score."""
    return [{"seg": c["seg"], "seg_prob": np.ones(len(c["seg"]), np.float32), "nocs": c["nocs"],
             "jtype_prob": np.eye(3, dtype=np.float32)[c["jtype"]], "axis": c["axis"], "loc": c["loc"]}
            for c in clouds]


def evaluate_checkpoint(ckpt: str | Path | None, data: Sequence[str | Path], out: str | Path | None = None,
                        jitter: float = 0.0, refine: bool = True, limit: int = 0, batch_size: int = 16,
                        models: set[str] | None = None, exclude: set[str] | None = None,
                        progress: bool = True, seed: int = 0, crop: CropParams | None = None,
                        rest: bool = True, edges: bool = True) -> dict:
    """Predict every labelled instance of ``data`` (ground-truth boxes, jittered by ``jitter``),
    recover part poses, and score them: simple per-part errors here (median rotation error in
    degrees, translation error of the part centre in cm, accuracy at 5 deg 5 cm / 10 deg 10 cm,
    segmentation accuracy, NOCS error in NPCS units) and the paper's AP table from
    ``reart_data.evaluate`` per dataset folder. With ``out``, writes ``predictions_NAME.jsonl`` per
    dataset and ``report.json`` there. ``ckpt`` None: the oracle (:func:`oracle_outputs`) on crops
    made with ``crop`` (default :class:`CropParams`), never kept upright. ``rest``: keep the roots
    of the categories that rest upright upright (:func:`rest_axes`); ``edges``: and turn them onto
    the vertical faces seen (:func:`edge_tolerances`)."""
    from tqdm import tqdm

    mirror_cats, axes, tols = None, {}, {}
    if ckpt is None:
        predict, mirror, epoch = oracle_outputs, False, None
        crop = dataclasses.replace(crop or CropParams(), jitter=jitter)
    else:
        state = load_checkpoint(ckpt)
        model = model_from_checkpoint(state)
        predict = lambda clouds: predict_clouds(model, clouds)  # noqa: E731
        mirror, epoch = bool(state["config"]["model"].get("mirror_nocs", False)), state["epoch"]
        crop = CropParams(**{**state["crop"], "jitter": jitter})
        if mirror:
            rates = mirror_rates(state, model)
            if rates is not None:
                mirror_cats = {c for c, r in rates.items() if r >= MIRROR_RATE_MIN}
                log.info("mirror-symmetric categories (share of mirrored validation instances): %s",
                         ", ".join(f"{c} {r:.2f}" for c, r in sorted(rates.items())))
        axes = rest_axes(state) if rest else {}
        tols = edge_tolerances(state) if rest and edges else {}
    outdir = Path(out) if out else None
    report: dict = {"checkpoint": "oracle" if ckpt is None else str(ckpt), "epoch": epoch, "datasets": {},
                    "mirror_categories": None if mirror_cats is None else sorted(mirror_cats),
                    "rest_axes": {c: a.tolist() for c, a in sorted(axes.items())},
                    "edge_tolerances_deg": dict(sorted(tols.items()))}
    for folder in data:
        acc = _EvalAccumulator(refine=refine, mirror=mirror, mirror_categories=mirror_cats, rest_axes=axes,
                               edge_tols=tols)
        batch: list[tuple] = []
        it = tqdm(eval_instances([folder], crop, seed=seed, models=models, exclude=exclude),
                  desc=f"eval {Path(folder).name}", unit="inst", disable=not progress)
        for n, item in enumerate(it):
            if limit and n >= limit:
                break
            batch.append(item)
            if len(batch) == batch_size:
                acc.add(predict, batch)
                batch = []
        if batch:
            acc.add(predict, batch)
        add_dataset_result(report, folder, acc, EvalSettings(only_predicted=bool(limit)), outdir)
    if outdir is not None:
        atomic_write_text(outdir / "report.json", json.dumps(round_floats(report, 4), indent=1) + "\n")
    return report


def add_dataset_result(report: dict, folder, acc: _EvalAccumulator, settings: EvalSettings,
                       outdir: Path | None, entry: dict | None = None) -> None:
    """Score one dataset's predictions (``acc``) and put them in ``report["datasets"]``: the simple
    figures, the paper's table, plus what ``entry`` already holds; writes ``predictions_NAME.jsonl``
    to ``outdir`` when given."""
    entry = {"simple": acc.summary(), **(entry or {})}
    if outdir is not None:
        save_predictions(outdir / f"predictions_{Path(folder).name}.jsonl", acc.preds)
    res = evaluate(acc.preds, folder, settings)
    entry["paper"] = res.to_dict()
    entry["table"] = res.table()
    report["datasets"][str(folder)] = entry


def summarise(rows: list[dict]) -> dict:
    """Per-part error rows -> medians and accuracies (all parts, and per category)."""
    def stats(rs: list[dict]) -> dict:
        if not rs:
            return {"parts": 0}
        r = np.array([x["rot_deg"] for x in rs])
        t = np.array([x["trans_cm"] for x in rs])
        return {"parts": len(rs), "rot_deg_median": float(np.median(r)),
                "trans_cm_median": float(np.median(t)),
                "acc_5deg5cm": float(np.mean((r <= 5) & (t <= 5))),
                "acc_10deg10cm": float(np.mean((r <= 10) & (t <= 10))),
                "joint_type_acc": float(np.mean([x["type_ok"] for x in rs])),
                "found": float(np.mean(np.isfinite(r)))}

    out = stats(rows)
    out["by_category"] = {c: stats([x for x in rows if x["category"] == c])
                          for c in sorted({x["category"] for x in rows})}
    return out
