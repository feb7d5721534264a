"""The Scene description: what is where in one composited image. No rendering, no physics here.

A :class:`Scene` holds everything that decides one sample except the background's pixels: the
camera (``intrinsics``), the desk plane, the placed instances, lights and textures. So a sample is
``SampleMaker.make(scene, frame)`` (``samert.sample``) with ``frame`` the background whose
intrinsics the scene names. Placement and physics (``samert.placement``, ``samert.physics``) make
the settled scene; the job (``samert.worker``) derives each sample's final scene from it with
:func:`dataclasses.replace` (its index, seed, background, lights, textures).

Immutable: the dataclasses are frozen, their sequences tuples and their arrays read-only; their
mappings are their own copies, made at construction (plain dicts, so scenes pickle; never edit
them). A changed scene or instance is a new one (``dataclasses.replace``, :meth:`PlacedInstance.moved`).

Frames and units:
- every pose is a 4x4 rigid transform in metres, in the OpenCV camera frame of the background;
- a model is drawn at a uniform ``m_per_unit`` (metres per model unit): a point ``p`` in the
  model's own units (model or link frame) lands at ``T_cam_link @ (m_per_unit * p)``;
  ``T_cam_link`` and ``T_cam_model`` are rigid;
- joint states are in the model's own units: radians (revolute, continuous), model units
  (prismatic; metres after multiplying by ``m_per_unit``);
- the desk plane is ``normal . x + offset = 0`` in the camera frame (``normal`` unit, pointing up
  towards the camera side; ``offset`` metres).

The sample labels keep the key ``scale`` for ``m_per_unit`` (``docs/labels.md``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from reart_data.camera import Intrinsics


def _mat(x) -> list[list[float]]:
    return np.asarray(x, dtype=float).round(9).tolist()


def _frozen(a, shape: tuple[int, ...]) -> np.ndarray:
    """A read-only float copy of ``a`` with the given shape."""
    out = np.array(a, dtype=float).reshape(shape)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class PlacedInstance:
    """One model instance after placement and settling. ``kind`` ``"distractor"``: a rigid
    distractor (``samert.distractors``; ``model_id`` its id in the distractor library, category
    ``distractor``, one link, no joints), labelled apart from the articulated instances."""

    instance_id: int                       # 1-based, unique in the scene; 0 is background
    model_id: str                          # the model's name in the model library
    urdf_path: str                         # the model's URDF (as the library gives it)
    category: str
    m_per_unit: float                      # metres per model unit (labels: "scale")
    joint_state: Mapping[str, float]       # movable joint name -> state (model units / radians)
    T_cam_model: np.ndarray                # 4x4 rigid, camera <- model (root link) frame
    T_cam_link: Mapping[str, np.ndarray] = field(default_factory=dict)  # read back from the simulation
    kind: str = "articulated"              # or "distractor"

    def __post_init__(self) -> None:
        if self.kind not in ("articulated", "distractor"):
            raise ValueError(f"PlacedInstance.kind must be 'articulated' or 'distractor', got {self.kind!r}")
        object.__setattr__(self, "joint_state", dict(self.joint_state))
        object.__setattr__(self, "T_cam_model", _frozen(self.T_cam_model, (4, 4)))
        object.__setattr__(self, "T_cam_link", {k: _frozen(v, (4, 4)) for k, v in self.T_cam_link.items()})

    def moved(self, T_new_old: np.ndarray) -> PlacedInstance:
        """The instance moved rigidly: every pose premultiplied by ``T_new_old`` (camera <- camera)."""
        T = np.asarray(T_new_old, dtype=float)
        return replace(self, T_cam_model=T @ self.T_cam_model,
                       T_cam_link={n: T @ L for n, L in self.T_cam_link.items()})

    def to_dict(self) -> dict:
        return {
            "instance_id": self.instance_id, "model_id": self.model_id, "urdf_path": self.urdf_path,
            "category": self.category, "m_per_unit": float(self.m_per_unit),
            "joint_state": {k: float(v) for k, v in self.joint_state.items()},
            "T_cam_model": _mat(self.T_cam_model),
            "T_cam_link": {k: _mat(v) for k, v in self.T_cam_link.items()}, "kind": self.kind,
        }

    @classmethod
    def from_dict(cls, d: dict) -> PlacedInstance:
        return cls(
            instance_id=int(d["instance_id"]), model_id=d["model_id"], urdf_path=d["urdf_path"],
            category=d["category"], m_per_unit=float(d["m_per_unit"]), joint_state=dict(d["joint_state"]),
            T_cam_model=np.asarray(d["T_cam_model"], float),
            T_cam_link={k: np.asarray(v, float) for k, v in d["T_cam_link"].items()},
            kind=d.get("kind", "articulated"),
        )


@dataclass(frozen=True)
class LightSpec:
    """A directional light in the camera frame (direction the light travels), linear RGB colour."""

    direction: tuple[float, float, float]
    color: tuple[float, float, float]
    intensity: float = 1.0


@dataclass(frozen=True, eq=False)
class DeskPlane:
    """The desk plane ``normal . x + offset = 0`` in the camera frame (``normal`` unit, up; metres)."""

    normal: np.ndarray
    offset: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "normal", _frozen(self.normal, (3,)))
        object.__setattr__(self, "offset", float(self.offset))

    @classmethod
    def of(cls, desk) -> DeskPlane:
        """The plane of a :class:`samert.desk.Desk` (anything with ``normal`` and ``offset``)."""
        return cls(desk.normal, desk.offset)

    def to_dict(self) -> dict:
        return {"normal": self.normal.tolist(), "offset": self.offset}


@dataclass(frozen=True, eq=False, kw_only=True)
class Scene:
    """Everything that decides one sample, before rendering (see the module docstring)."""

    sample_index: int
    seed: int                               # the per-sample seed everything random derives from
    background_id: str
    intrinsics: Intrinsics                  # the background's camera (the render's)
    instances: tuple[PlacedInstance, ...]
    desk_plane: DeskPlane | None = None     # None: no desk (composited without the desk-band test)
    lights: tuple[LightSpec, ...] = ()
    ambient: tuple[float, float, float] = (0.35, 0.35, 0.35)
    textures: Mapping[int, Mapping] = field(default_factory=dict)  # instance id -> texture spec
    background_info: Mapping[str, object] = field(default_factory=dict)  # extra label "background" fields
    tries: int = 1                          # placement/physics attempts it took
    stats: Mapping = field(default_factory=dict)  # physics steps, timings, settle figures

    def __post_init__(self) -> None:
        if not isinstance(self.intrinsics, Intrinsics):
            raise TypeError(f"Scene.intrinsics must be an Intrinsics, got {type(self.intrinsics).__name__}")
        object.__setattr__(self, "instances", tuple(self.instances))
        object.__setattr__(self, "lights", tuple(self.lights))
        object.__setattr__(self, "ambient", tuple(self.ambient))
        object.__setattr__(self, "textures", dict(self.textures))
        object.__setattr__(self, "background_info", dict(self.background_info))
        object.__setattr__(self, "stats", dict(self.stats))

    def to_dict(self) -> dict:
        K = self.intrinsics
        return {
            "sample_index": self.sample_index, "seed": self.seed, "background_id": self.background_id,
            "intrinsics": {"fx": K.fx, "fy": K.fy, "cx": K.cx, "cy": K.cy, "width": K.width, "height": K.height},
            "desk_plane": None if self.desk_plane is None else self.desk_plane.to_dict(),
            "instances": [i.to_dict() for i in self.instances],
            "lights": [{"direction": list(map(float, lt.direction)), "color": list(map(float, lt.color)),
                        "intensity": float(lt.intensity)} for lt in self.lights],
            "ambient": list(map(float, self.ambient)),
            "textures": {str(k): v for k, v in self.textures.items()},
            "background_info": dict(self.background_info),
            "tries": self.tries, "stats": dict(self.stats),
        }

    @classmethod
    def from_dict(cls, d: dict) -> Scene:
        plane = d.get("desk_plane")
        return cls(
            sample_index=int(d["sample_index"]), seed=int(d["seed"]), background_id=d["background_id"],
            intrinsics=Intrinsics(**d["intrinsics"]),
            desk_plane=None if plane is None else DeskPlane(plane["normal"], plane["offset"]),
            instances=[PlacedInstance.from_dict(i) for i in d["instances"]],
            lights=[LightSpec(tuple(x["direction"]), tuple(x["color"]), x["intensity"]) for x in d["lights"]],
            ambient=tuple(d["ambient"]), textures={int(k): v for k, v in d.get("textures", {}).items()},
            background_info=dict(d.get("background_info", {})),
            tries=int(d.get("tries", 1)), stats=dict(d.get("stats", {})),
        )
