"""The generation job's config: a YAML file validated field by field with clear errors.

``samert config init`` writes :data:`DEFAULT_YAML` (commented). Unknown keys, wrong types and
missing folders are refused with one line naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from reart_data.errors import InputError


@dataclass
class ModelsConfig:
    library: str = "assets/models"             # folder with index.json (one URDF package per model)
    categories: list[str] = field(default_factory=list)   # empty: every category in the library
    unseen: list[str] = field(default_factory=list)       # model ids held out for validation
    unseen_per_category: int = 1               # if `unseen` is empty: the last N models of each category
    split: str = "seen"                        # which models this job draws: seen | unseen | all


@dataclass
class BackgroundsConfig:
    library: str = "assets/backgrounds"        # a background library, or a folder of raw captures
    layout: str = "reart"                      # layout of raw captures (reart, ucn, ycbv, tum, nyu, sun)
    pattern: str = ""                          # file pattern inside a raw capture folder (e.g. TUM_*)
    ids: list[str] = field(default_factory=list)          # restrict to these background ids


@dataclass
class PlacementConfig:
    objects_per_image: list[int] = field(default_factory=lambda: [3, 6])   # [min, max]
    scale_m: dict[str, list[float]] = field(default_factory=lambda: {
        "box": [0.10, 0.25], "stapler": [0.10, 0.20], "cutter": [0.12, 0.18], "drawer": [0.20, 0.40],
        "scissors": [0.12, 0.20], "default": [0.10, 0.30]})   # size (rest-state box diagonal), metres
    joint_sampling: str = "uniform"            # uniform | rest | limits: how joint states are drawn
    drop_height_m: float = 0.02
    max_tries: int = 20                        # placement/physics attempts per scene
    images_per_arrangement: int = 4            # settle once, re-place on other desks, this many images


@dataclass
class LightsConfig:
    count: list[int] = field(default_factory=lambda: [1, 3])
    intensity: list[float] = field(default_factory=lambda: [0.4, 0.9])
    ambient: list[float] = field(default_factory=lambda: [0.25, 0.5])
    color_jitter: float = 0.25


@dataclass
class TexturesConfig:
    probability: float = 0.3                   # chance an instance gets an augmented texture
    kinds: list[str] = field(default_factory=lambda: ["flat", "gradient", "checker", "noise"])


@dataclass
class NoiseConfig:
    enabled: bool = True                       # depth-sensor model on rendered pixels
    sigma_m: float = 0.0008
    sigma_per_m2: float = 0.0012
    edge_drop: float = 0.5
    dropout: float = 0.002


@dataclass
class CompositeConfig:
    shadows: bool = True
    margin_m: float = 0.01
    brightness_match: float = 0.0


@dataclass
class JobConfig:
    seed: int = 0
    images: int = 50
    shard_size: int = 16                       # samples per shard (a multiple of images_per_arrangement)
    workers: int = 1                           # default worker processes (--workers overrides)
    image_size: list[int] = field(default_factory=list)   # [width, height]; empty: the backgrounds' own
    models: ModelsConfig = field(default_factory=ModelsConfig)
    backgrounds: BackgroundsConfig = field(default_factory=BackgroundsConfig)
    placement: PlacementConfig = field(default_factory=PlacementConfig)
    lights: LightsConfig = field(default_factory=LightsConfig)
    textures: TexturesConfig = field(default_factory=TexturesConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    composite: CompositeConfig = field(default_factory=CompositeConfig)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict, src: str | Path = "<config>") -> JobConfig:
        """Build and validate from a mapping (library paths are taken as they are)."""
        cfg = _build(cls, d, "", Path(src))
        _validate(cfg, Path(src))
        return cfg

    def digest(self) -> str:
        """SHA-256 of the canonical config: the job's identity (workers excluded)."""
        d = self.to_dict()
        d.pop("workers")
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def _check(value, tp, where: str, src: Path):
    """``value`` converted to type ``tp`` or an InputError naming ``where``."""
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise InputError(f"'{where}' must be a mapping, got {type(value).__name__}", src)
        return _build(tp, value, where + ".", src)
    if origin is list:
        if not isinstance(value, list):
            raise InputError(f"'{where}' must be a list, got {type(value).__name__}", src)
        (item,) = typing.get_args(tp)
        return [_check(v, item, f"{where}[{i}]", src) for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise InputError(f"'{where}' must be a mapping, got {type(value).__name__}", src)
        _, item = typing.get_args(tp)
        return {str(k): _check(v, item, f"{where}.{k}", src) for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise InputError(f"'{where}' must be true or false, got {value!r}", src)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"'{where}' must be an integer, got {value!r}", src)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"'{where}' must be a number, got {value!r}", src)
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise InputError(f"'{where}' must be a string, got {value!r}", src)
        return value
    if isinstance(tp, types.UnionType):
        raise TypeError(tp)
    return value


def _build(cls, data: dict, prefix: str, src: Path):
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    kwargs = {}
    for key, value in data.items():
        if key not in names:
            close = difflib.get_close_matches(str(key), names, n=1)
            hint = f" (did you mean '{prefix}{close[0]}'?)" if close else f" (known: {', '.join(names)})"
            raise InputError(f"unknown key '{prefix}{key}'{hint}", src)
        kwargs[key] = _check(value, hints[key], prefix + key, src)
    return cls(**kwargs)


def _validate(cfg: JobConfig, src: Path) -> None:
    def bad(msg: str) -> None:
        raise InputError(msg, src)

    if cfg.images < 1:
        bad(f"'images' must be at least 1, got {cfg.images}")
    if cfg.shard_size < 1:
        bad(f"'shard_size' must be at least 1, got {cfg.shard_size}")
    k = cfg.placement.images_per_arrangement
    if k < 1 or cfg.shard_size % k:
        bad(f"'shard_size' ({cfg.shard_size}) must be a multiple of 'placement.images_per_arrangement' ({k})")
    lo_hi = cfg.placement.objects_per_image
    if len(lo_hi) != 2 or not 1 <= lo_hi[0] <= lo_hi[1]:
        bad(f"'placement.objects_per_image' must be [min, max] with 1 <= min <= max, got {lo_hi}")
    for name, rng in cfg.placement.scale_m.items():
        if len(rng) != 2 or not 0 < rng[0] <= rng[1] < 5:
            bad(f"'placement.scale_m.{name}' must be [min, max] metres, got {rng}")
    if cfg.models.split not in ("seen", "unseen", "all"):
        bad(f"'models.split' must be seen, unseen or all, got {cfg.models.split!r}")
    if cfg.placement.joint_sampling not in ("uniform", "rest", "limits"):
        bad("'placement.joint_sampling' must be uniform, rest or limits, "
            f"got {cfg.placement.joint_sampling!r}")
    if cfg.image_size and (len(cfg.image_size) != 2 or min(cfg.image_size) < 16):
        bad(f"'image_size' must be [width, height] in pixels, got {cfg.image_size}")
    if not 0 <= cfg.textures.probability <= 1:
        bad(f"'textures.probability' must be in [0, 1], got {cfg.textures.probability}")
    for name, rng in (("lights.count", cfg.lights.count), ("lights.intensity", cfg.lights.intensity),
                      ("lights.ambient", cfg.lights.ambient)):
        if len(rng) != 2 or rng[0] > rng[1] or rng[0] < 0:
            bad(f"'{name}' must be [min, max], got {rng}")


def load_config(path: str | Path, base_dir: str | Path | None = None) -> JobConfig:
    """Read and validate a job config; relative library paths are resolved against ``base_dir``
    (default: the config file's folder) and must exist."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except FileNotFoundError:
        raise InputError("config file does not exist", path) from None
    except yaml.YAMLError as e:
        raise InputError(f"not valid YAML ({str(e).splitlines()[0]})", path) from None
    if not isinstance(data, dict):
        raise InputError("config must be a YAML mapping", path)
    cfg = _build(JobConfig, data, "", path)
    _validate(cfg, path)
    base = Path(base_dir) if base_dir is not None else path.parent
    for section in (cfg.models, cfg.backgrounds):
        lib = Path(section.library)
        if not lib.is_absolute():
            lib = (base / lib).resolve()
        if not lib.is_dir():
            key = "models" if section is cfg.models else "backgrounds"
            raise InputError(f"'{key}.library' folder does not exist: {lib}", path)
        section.library = str(lib)
    return cfg


DEFAULT_YAML = """\
# samert generation job. Units: metres, radians. Paths relative to this file.
seed: 0                  # same config + seed -> same bytes, whatever the number of workers
images: 50               # samples to make
shard_size: 16           # samples per tar shard (a multiple of placement.images_per_arrangement)
workers: 1               # worker processes (each with its own GL context); --workers overrides
image_size: []           # [width, height] to resize backgrounds to; [] keeps their own size

models:
  library: assets/models # a model library (index.json + one URDF package per model)
  categories: []         # restrict to these categories; [] = all
  unseen: []             # model ids held out for validation (the paper's unseen split)
  unseen_per_category: 1 # if unseen is empty: hold out the last N models of each category
  split: seen            # draw from: seen | unseen | all

backgrounds:
  library: assets/backgrounds  # a background library, or a folder of raw RGB-D captures
  layout: reart          # layout of raw captures: reart, ucn, ycbv, tum, nyu, sun
  pattern: ""            # file pattern inside a capture folder (e.g. "TUM_*")
  ids: []                # restrict to these background ids; [] = all

placement:
  objects_per_image: [3, 6]
  scale_m:               # object size (rest-state box diagonal) per category, metres
    box: [0.10, 0.25]
    stapler: [0.10, 0.20]
    cutter: [0.12, 0.18]
    drawer: [0.20, 0.40]
    scissors: [0.12, 0.20]
    default: [0.10, 0.30]
  joint_sampling: uniform  # uniform within limits | rest | limits (either end)
  drop_height_m: 0.02
  max_tries: 20          # placement + physics attempts per scene before giving up on it
  images_per_arrangement: 4  # settle once, re-place on other desks for this many images

lights:
  count: [1, 3]          # directional lights, random directions and colours
  intensity: [0.4, 0.9]
  ambient: [0.25, 0.5]
  color_jitter: 0.25

textures:
  probability: 0.3       # texture augmentation for unseen-instance robustness
  kinds: [flat, gradient, checker, noise]

noise:
  enabled: true          # depth-sensor model on rendered pixels (off for exact label tests)
  sigma_m: 0.0008
  sigma_per_m2: 0.0012
  edge_drop: 0.5
  dropout: 0.002

composite:
  shadows: true          # objects cast shadows on the real desk
  margin_m: 0.01         # real depth must be this much nearer to hide an object
  brightness_match: 0.0  # 0 = off; pull object brightness towards the background
"""
