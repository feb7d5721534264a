"""The Scene description: what is where in one composited image. No rendering, no physics here.

Placement and physics (``samert.placement``, ``samert.physics``) fill it in; the sample writer
(``samert.sample``) renders and labels it. Frames and units:
- every pose is a 4x4 rigid transform in metres, in the OpenCV camera frame of the background;
- a model is drawn at a uniform metric ``scale``: a point ``p`` in the model's own units (model
  or link frame) lands at ``T_cam_link @ (scale * p)``; ``T_cam_link`` and ``T_cam_model`` are rigid;
- joint states are in the model's own units: radians (revolute, continuous), model units (prismatic;
  metres after multiplying by ``scale``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _mat(x) -> list[list[float]]:
    return np.asarray(x, dtype=float).round(9).tolist()


@dataclass
class PlacedInstance:
    """One model instance after placement and settling."""

    instance_id: int                       # 1-based, unique in the scene; 0 is background
    model_id: str                          # the model's name in the model library
    urdf_path: str                         # the model's URDF (as the library gives it)
    category: str
    scale: float                           # metres per model unit
    joint_state: dict[str, float]          # movable joint name -> state (model units / radians)
    T_cam_model: np.ndarray                # 4x4 rigid, camera <- model (root link) frame
    T_cam_link: dict[str, np.ndarray] = field(default_factory=dict)  # read back from the simulation

    def to_dict(self) -> dict:
        return {
            "instance_id": self.instance_id, "model_id": self.model_id, "urdf_path": self.urdf_path,
            "category": self.category, "scale": float(self.scale),
            "joint_state": {k: float(v) for k, v in self.joint_state.items()},
            "T_cam_model": _mat(self.T_cam_model),
            "T_cam_link": {k: _mat(v) for k, v in self.T_cam_link.items()},
        }

    @classmethod
    def from_dict(cls, d: dict) -> PlacedInstance:
        return cls(
            instance_id=int(d["instance_id"]), model_id=d["model_id"], urdf_path=d["urdf_path"],
            category=d["category"], scale=float(d["scale"]), joint_state=dict(d["joint_state"]),
            T_cam_model=np.asarray(d["T_cam_model"], float),
            T_cam_link={k: np.asarray(v, float) for k, v in d["T_cam_link"].items()},
        )


@dataclass
class LightSpec:
    """A directional light in the camera frame (direction the light travels), linear RGB colour."""

    direction: tuple[float, float, float]
    color: tuple[float, float, float]
    intensity: float = 1.0


@dataclass
class Scene:
    """Everything that decides one sample, before rendering."""

    sample_index: int
    seed: int                               # the per-sample seed everything random derives from
    background_id: str
    instances: list[PlacedInstance]
    lights: list[LightSpec] = field(default_factory=list)
    ambient: tuple[float, float, float] = (0.35, 0.35, 0.35)
    textures: dict[int, dict] = field(default_factory=dict)  # instance id -> texture augmentation spec
    tries: int = 1                          # placement/physics attempts it took
    stats: dict = field(default_factory=dict)  # physics steps, timings, settle figures

    def to_dict(self) -> dict:
        return {
            "sample_index": self.sample_index, "seed": self.seed, "background_id": self.background_id,
            "instances": [i.to_dict() for i in self.instances],
            "lights": [{"direction": list(map(float, lt.direction)), "color": list(map(float, lt.color)),
                        "intensity": float(lt.intensity)} for lt in self.lights],
            "ambient": list(map(float, self.ambient)),
            "textures": {str(k): v for k, v in self.textures.items()},
            "tries": self.tries, "stats": self.stats,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Scene:
        return cls(
            sample_index=int(d["sample_index"]), seed=int(d["seed"]), background_id=d["background_id"],
            instances=[PlacedInstance.from_dict(i) for i in d["instances"]],
            lights=[LightSpec(tuple(x["direction"]), tuple(x["color"]), x["intensity"]) for x in d["lights"]],
            ambient=tuple(d["ambient"]), textures={int(k): v for k, v in d.get("textures", {}).items()},
            tries=int(d.get("tries", 1)), stats=dict(d.get("stats", {})),
        )
