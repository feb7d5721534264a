"""The generation job's config: a YAML file validated field by field with clear errors.

``samert config init`` writes :data:`DEFAULT_YAML` (commented). Unknown keys, wrong types and
missing folders are refused with one line naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import logging
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from reart_data.categories import PLACED_SIZE_M
from reart_data.errors import InputError

log = logging.getLogger(__name__)

MAX_IMAGES = 100_000_000
#: How joint states are drawn (``placement.joint_sampling``): uniform within the limits, the rest
#: state, or one of the limits (either end).
JOINT_SAMPLING = ("uniform", "rest", "limits")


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
    size_m: dict[str, list[float]] = field(default_factory=lambda: {
        k: list(v) for k, v in PLACED_SIZE_M.items()})   # size (rest-state box diagonal), metres
    joint_sampling: str = "uniform"            # one of JOINT_SAMPLING: how joint states are drawn
    drop_height_m: float = 0.02
    max_tries: int = 20                        # placement/physics attempts per scene
    images_per_arrangement: int = 4            # settle once, re-place on other desks, this many images
    min_visible_px: int = 1                    # an instance with fewer visible pixels (or its centre outside
                                               # the image) is dropped: the sample is rendered without it


@dataclass
class DistractorsConfig:
    """Rigid distractors (scanned desk clutter) dropped beside the models (``samert.distractors``).
    Off while ``library`` is empty or ``count`` is [0, 0]; an old config gives the same bytes."""

    library: str = ""                          # a distractor index (index.json) or its folder; "" = off
    count: list[int] = field(default_factory=lambda: [1, 3])   # distractors per image [min, max]
    size_factor: list[float] = field(default_factory=lambda: [1.0, 1.0])  # factor on each one's real size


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
    models: ModelsConfig = field(default_factory=ModelsConfig)
    backgrounds: BackgroundsConfig = field(default_factory=BackgroundsConfig)
    placement: PlacementConfig = field(default_factory=PlacementConfig)
    distractors: DistractorsConfig = field(default_factory=DistractorsConfig)
    lights: LightsConfig = field(default_factory=LightsConfig)
    textures: TexturesConfig = field(default_factory=TexturesConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    composite: CompositeConfig = field(default_factory=CompositeConfig)
    # Desk-finder parameters for every background of the job (samert.desk.DeskParams fields,
    # docs/backgrounds.md); a frame's own overrides (`samert backgrounds set`) go on top.
    desk: dict[str, typing.Any] = field(default_factory=dict)

    def desk_params(self):
        """The job's :class:`samert.desk.DeskParams` (defaults where the `desk:` section is silent)."""
        from .desk import DeskParams

        return DeskParams.from_dict(self.desk)

    @property
    def has_distractors(self) -> bool:
        """Whether the job places distractors (a library and a count above 0)."""
        return bool(self.distractors.library) and self.distractors.count[1] > 0

    def to_dict(self) -> dict:
        """The config as plain data; the ``distractors`` section only where it differs from the
        default (so a config without one keeps its manifest bytes and its digest)."""
        d = dataclasses.asdict(self)
        if self.distractors == DistractorsConfig():
            d.pop("distractors")
        return d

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
        if not math.isfinite(value):
            raise InputError(f"'{where}' must be a finite number, got {value!r}", src)
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise InputError(f"'{where}' must be a string, got {value!r}", src)
        return value
    if isinstance(tp, types.UnionType):
        raise TypeError(tp)
    return value


def _build(cls, data: dict, prefix: str, src: Path | str):
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    kwargs = {}
    for key, value in data.items():
        if cls is PlacementConfig and key == "scale_m":  # its name before issue 17
            if "size_m" in data:
                raise InputError(f"both '{prefix}size_m' and its old name '{prefix}scale_m' are given; "
                                 "keep 'size_m'", src)
            log.warning("%s: '%sscale_m' is deprecated: call it '%ssize_m' (the same metres)", src, prefix, prefix)
            key = "size_m"
        if cls is JobConfig and key == "image_size":
            raise InputError("'image_size' is not supported: samples keep the size of their backgrounds "
                             "(resize the captures before importing them); remove the key", src)
        if key not in names:
            close = difflib.get_close_matches(str(key), names, n=1)
            hint = f" (did you mean '{prefix}{close[0]}'?)" if close else f" (known: {', '.join(names)})"
            raise InputError(f"unknown key '{prefix}{key}'{hint}", src)
        kwargs[key] = _check(value, hints[key], prefix + key, src)
    return cls(**kwargs)


def _validate(cfg: JobConfig, src: Path | str) -> None:
    def bad(msg: str) -> None:
        raise InputError(msg, src)

    def in_range(name: str, value, lo, hi) -> None:
        if not lo <= value <= hi:
            bad(f"'{name}' must be in [{lo}, {hi}], got {value}")

    in_range("seed", cfg.seed, 0, 2**63 - 1)
    in_range("images", cfg.images, 1, MAX_IMAGES)
    in_range("shard_size", cfg.shard_size, 1, 100_000)
    in_range("workers", cfg.workers, 1, 1024)
    in_range("models.unseen_per_category", cfg.models.unseen_per_category, 0, 1_000_000)
    in_range("placement.max_tries", cfg.placement.max_tries, 1, 10_000)
    in_range("placement.min_visible_px", cfg.placement.min_visible_px, 1, 1_000_000)
    in_range("placement.drop_height_m", cfg.placement.drop_height_m, 0.0, 1.0)
    in_range("lights.color_jitter", cfg.lights.color_jitter, 0.0, 1.0)
    for name in ("sigma_m", "sigma_per_m2"):
        in_range(f"noise.{name}", getattr(cfg.noise, name), 0.0, 0.1)
    for name in ("edge_drop", "dropout"):
        in_range(f"noise.{name}", getattr(cfg.noise, name), 0.0, 1.0)
    in_range("composite.margin_m", cfg.composite.margin_m, 0.0, 1.0)
    in_range("composite.brightness_match", cfg.composite.brightness_match, 0.0, 1.0)
    from reart_data.rgbd import LAYOUTS

    if cfg.backgrounds.layout not in LAYOUTS:
        bad(f"'backgrounds.layout' must be one of {', '.join(sorted(LAYOUTS))}, got {cfg.backgrounds.layout!r}")
    from .look import TEXTURE_KINDS

    for kind in cfg.textures.kinds:
        if kind not in TEXTURE_KINDS:
            bad(f"'textures.kinds' must hold only {', '.join(TEXTURE_KINDS)}, got {kind!r}")
    k = cfg.placement.images_per_arrangement
    if k < 1 or cfg.shard_size % k:
        bad(f"'shard_size' ({cfg.shard_size}) must be a multiple of 'placement.images_per_arrangement' ({k})")
    lo_hi = cfg.placement.objects_per_image
    if len(lo_hi) != 2 or not 1 <= lo_hi[0] <= lo_hi[1] <= 100:
        bad(f"'placement.objects_per_image' must be [min, max] with 1 <= min <= max <= 100, got {lo_hi}")
    for name, rng in cfg.placement.size_m.items():
        if len(rng) != 2 or not 0 < rng[0] <= rng[1] < 5:
            bad(f"'placement.size_m.{name}' must be [min, max] metres, got {rng}")
    if cfg.models.split not in ("seen", "unseen", "all"):
        bad(f"'models.split' must be seen, unseen or all, got {cfg.models.split!r}")
    if cfg.placement.joint_sampling not in JOINT_SAMPLING:
        bad(f"'placement.joint_sampling' must be one of {', '.join(JOINT_SAMPLING)}, "
            f"got {cfg.placement.joint_sampling!r}")
    if not 0 <= cfg.textures.probability <= 1:
        bad(f"'textures.probability' must be in [0, 1], got {cfg.textures.probability}")
    dc = cfg.distractors
    if len(dc.count) != 2 or not 0 <= dc.count[0] <= dc.count[1] <= 50:
        bad(f"'distractors.count' must be [min, max] with 0 <= min <= max <= 50, got {dc.count}")
    if len(dc.size_factor) != 2 or not 0 < dc.size_factor[0] <= dc.size_factor[1] <= 10:
        bad(f"'distractors.size_factor' must be [min, max] with 0 < min <= max <= 10, got {dc.size_factor}")
    for name, rng in (("lights.count", cfg.lights.count), ("lights.intensity", cfg.lights.intensity),
                      ("lights.ambient", cfg.lights.ambient)):
        if len(rng) != 2 or rng[0] > rng[1] or rng[0] < 0 or rng[1] > 100:
            bad(f"'{name}' must be [min, max] with 0 <= min <= max <= 100, got {rng}")
    try:
        cfg.desk_params()
    except InputError as e:
        bad(f"'desk': {e.what}")


class _UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a key given twice in one mapping (YAML keeps the last)."""

    def construct_mapping(self, node, deep=False):
        seen: dict = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                continue  # the base class raises a clear error for it
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} given twice (line {seen[key] + 1} and line "
                    f"{key_node.start_mark.line + 1})", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def read_yaml(path: Path):
    """The YAML document of a file, or one-line InputErrors (missing, unreadable, not UTF-8,
    not YAML, a key twice)."""
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise InputError("config file does not exist", path) from None
    except IsADirectoryError:
        raise InputError("is a folder, not a config file", path) from None
    except OSError as e:
        raise InputError(f"cannot read the config file ({e.strerror or e})", path) from None
    except UnicodeDecodeError as e:
        raise InputError(f"not UTF-8 text (byte {e.start})", path) from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise InputError(f"not valid YAML{at} ({problem})", path) from None
    except RecursionError:
        raise InputError("not valid YAML (nested too deeply)", path) from None


def load_config(path: str | Path, base_dir: str | Path | None = None,
                overrides: dict | None = None) -> JobConfig:
    """Read and validate a job config; relative library paths are resolved against ``base_dir``
    (default: the config file's folder) and must exist. ``overrides`` (top-level keys, e.g. from
    the command line; None values ignored) replace the file's values before the same checks."""
    path = Path(path)
    data = read_yaml(path)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise InputError("config must be a YAML mapping", path)
    cfg = _build(JobConfig, data, "", path)
    _validate(cfg, path)
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    if given:  # the same checks, naming the command line
        where = "command line (" + ", ".join(f"--{k}" for k in given) + ")"
        cfg = _build(JobConfig, {**data, **given}, "", where)
        _validate(cfg, where)
    base = Path(base_dir) if base_dir is not None else path.parent
    for section in (cfg.models, cfg.backgrounds):
        lib = Path(section.library)
        if not lib.is_absolute():
            lib = (base / lib).resolve()
        if not lib.is_dir():
            key = "models" if section is cfg.models else "backgrounds"
            raise InputError(f"'{key}.library' folder does not exist: {lib}", path)
        section.library = str(lib)
    if cfg.distractors.library:
        from .distractors import load_distractors

        lib = Path(cfg.distractors.library)
        if not lib.is_absolute():
            lib = (base / lib).resolve()
        if not lib.exists():
            raise InputError(f"'distractors.library' does not exist: {lib}", path)
        load_distractors(lib)  # its own one-line errors, naming the index
        cfg.distractors.library = str(lib)
    return cfg


DEFAULT_YAML = """\
# samert generation job. Units: metres, radians. Paths relative to this file.
seed: 0                  # same config + seed -> same bytes, whatever the number of workers
images: 50               # samples to make
shard_size: 16           # samples per tar shard (a multiple of placement.images_per_arrangement)
workers: 1               # worker processes (each with its own GL context); --workers overrides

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
  size_m:                # object size (rest-state box diagonal) per category, metres
{size_m}
  joint_sampling: uniform  # uniform within limits | rest | limits (either end)
  drop_height_m: 0.02
  max_tries: 20          # placement + physics attempts per scene before giving up on it
  images_per_arrangement: 4  # settle once, re-place on other desks for this many images
  min_visible_px: 1      # instances with fewer visible pixels, or their centre outside the image, are dropped

distractors:             # rigid scanned clutter dropped beside the models (docs/scenes.md)
  library: ""            # a distractor index (index.json, "reart.assets.distractors/1") or its folder; "" = off
  count: [1, 3]          # distractors per image [min, max]
  size_factor: [1.0, 1.0] # factor on each distractor's real size (its index's diagonal_m)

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

desk: {}                 # desk-finder parameters (samert.desk.DeskParams, docs/backgrounds.md), e.g.
                         #   up: [0, 0, -1]   camera-frame up for a camera looking straight down
                         #   min_confidence: 0.7
""".replace("{size_m}", "\n".join(f"    {k}: [{lo:.2f}, {hi:.2f}]" for k, (lo, hi) in PLACED_SIZE_M.items()))
