"""Engine-independent plausibility check of a settled scene: measured on the visual meshes, with
no physics engine (``samert.collision``: python-fcl, winding numbers, exact box distances).

Per instance: how far its lowest visual point floats above the desk (or above an obstacle's top
where it lies over one), how deep it reaches below the desk plane and into each obstacle box,
whether its joint states are within their limits. Per pair of instances: the interpenetration
depth of their visual meshes and their clearance. Frames and units: the desk frame, metres.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
import shapely
import trimesh

from reart_data.collision import merged_mesh
from reart_data.model import ArticulatedModel
from reart_data.transforms import apply, invert

from .collision import MeshProbe, box_penetration, penetration_depth, solid_mesh, surface_points
from .desk import Desk
from .scene import PlacedInstance, Scene


@dataclass
class InstanceCheck:
    """Measured on the visual meshes, desk frame, metres."""

    instance_id: int
    model_id: str
    float_m: float                 # lowest point above the desk (or an obstacle top beneath it)
    desk_penetration_m: float      # lowest point below the desk plane
    obstacle_penetration_m: float  # deepest reach into an obstacle box
    joints_in_limits: bool
    joint_faults: list[str] = field(default_factory=list)


@dataclass
class SceneCheck:
    instances: list[InstanceCheck]
    pair_penetration_m: dict[tuple[int, int], float]   # (id a, id b) -> depth
    pair_clearance_m: dict[tuple[int, int], float] = field(default_factory=dict)  # surface gap, 0 if crossing

    @property
    def min_clearance_m(self) -> float | None:
        """Closest approach of two instances' visual surfaces (None with fewer than two)."""
        return min(self.pair_clearance_m.values(), default=None)

    @property
    def max_float_m(self) -> float:
        return max((i.float_m for i in self.instances), default=0.0)

    @property
    def max_penetration_m(self) -> float:
        """Deepest interpenetration: instance pairs, desk, obstacles."""
        vals = [*self.pair_penetration_m.values(), *(i.desk_penetration_m for i in self.instances),
                *(i.obstacle_penetration_m for i in self.instances)]
        return max(vals, default=0.0)

    @property
    def joints_ok(self) -> bool:
        return all(i.joints_in_limits for i in self.instances)

    def faults(self, max_float_m: float = 0.003, max_penetration_m: float = 0.002) -> list[str]:
        """Human-readable violations of the given limits."""
        out = []
        for i in self.instances:
            tag = f"instance {i.instance_id} ({i.model_id})"
            if i.float_m > max_float_m:
                out.append(f"{tag} floats {i.float_m * 1000:.2f} mm")
            if i.desk_penetration_m > max_penetration_m:
                out.append(f"{tag} is {i.desk_penetration_m * 1000:.2f} mm into the desk")
            if i.obstacle_penetration_m > max_penetration_m:
                out.append(f"{tag} is {i.obstacle_penetration_m * 1000:.2f} mm into an obstacle")
            out += [f"{tag}: {f}" for f in i.joint_faults]
        for (a, b), d in self.pair_penetration_m.items():
            if d > max_penetration_m:
                out.append(f"instances {a} and {b} interpenetrate by {d * 1000:.2f} mm")
        return out


_SOLIDS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()   # model -> {part: solid mesh}


def _part_solid(model: ArticulatedModel, name: str) -> trimesh.Trimesh:
    per_model = _SOLIDS.setdefault(model, {})
    if name not in per_model:
        per_model[name] = solid_mesh(merged_mesh(model.links[name].meshes))
    return per_model[name]


def instance_mesh(inst: PlacedInstance, model: ArticulatedModel, T_frame_cam: np.ndarray
                  ) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """The instance's visual geometry (all parts) in a frame, metres, from its recorded link
    poses; and the same as a solid for inside tests (:func:`samert.collision.solid_mesh` per part)."""
    meshes, solids = [], []
    S = np.diag([inst.m_per_unit, inst.m_per_unit, inst.m_per_unit, 1.0])
    for name in model.parts:
        T = T_frame_cam @ inst.T_cam_link[name] @ S
        for m in model.links[name].meshes:
            meshes.append(trimesh.Trimesh(apply(T, m.vertices), m.faces, process=False))
        solid = _part_solid(model, name)
        solids.append(trimesh.Trimesh(apply(T, solid.vertices), solid.faces, process=False))
    offs = np.cumsum([0] + [len(m.vertices) for m in solids[:-1]])
    solid = trimesh.Trimesh(np.concatenate([m.vertices for m in solids]),
                            np.concatenate([m.faces + o for m, o in zip(solids, offs, strict=True)]),
                            process=False)
    return merged_mesh(meshes), solid


def check_scene(scene: Scene, desk: Desk, models: Mapping[str, ArticulatedModel] | Callable | None = None,
                spacing: float = 0.002, reach: float = 0.02, contact_band: float = 0.002) -> SceneCheck:
    """Measure a settled scene on the visual meshes, without the physics engine.

    ``models`` maps a model id to its :class:`ArticulatedModel` (or is a callable taking the
    instance; default: load ``urdf_path``). Per instance: the lowest visual point's height above
    the desk plane, or above an obstacle's top where it lies over that obstacle (within
    ``contact_band`` of the top or higher); how far it reaches below the plane and into each
    obstacle box; joint states within limits. Per pair of instances: the interpenetration depth of
    their visual meshes (:func:`samert.collision.penetration_depth`, surface points ``spacing``
    apart, examined within ``reach`` of the other surface) and their clearance (python-fcl).
    """
    T_desk_cam = invert(desk.T_cam_desk)

    def model_of(inst: PlacedInstance) -> ArticulatedModel:
        if callable(models):
            return models(inst)
        if models is not None and inst.model_id in models:
            return models[inst.model_id]
        return ArticulatedModel.from_urdf(inst.urdf_path)

    meshes, probes, points, checks = {}, {}, {}, []
    boxes = [(o.T_desk_box(), o.extents, o.footprint(), o.height) for o in desk.obstacles]
    for inst in scene.instances:
        model = model_of(inst)
        mesh, solid = instance_mesh(inst, model, T_desk_cam)
        meshes[inst.instance_id] = mesh
        probes[inst.instance_id] = MeshProbe(mesh, solid)
        points[inst.instance_id] = surface_points(mesh, spacing)
        v = np.asarray(mesh.vertices)
        h = v[:, 2]
        gap = h.copy()
        for _, _, foot, top in boxes:
            over = shapely.contains_xy(foot, v[:, 0], v[:, 1]) & (h >= top - contact_band)
            gap[over] = np.minimum(gap[over], h[over] - top)
        obst = 0.0
        for T, ext, _, _ in boxes:
            obst = max(obst, box_penetration(probes[inst.instance_id], points[inst.instance_id], T, ext,
                                             spacing, reach))
        faults = []
        for jn, val in inst.joint_state.items():
            j = model.joints.get(jn)
            if j is None or not j.actuated:
                faults.append(f"joint {jn!r} is not an actuated joint of the model")
            elif j.type != "continuous" and not (j.lower <= val <= j.upper):
                faults.append(f"joint {jn!r} state {val:.6g} outside [{j.lower:.6g}, {j.upper:.6g}]")
        checks.append(InstanceCheck(inst.instance_id, inst.model_id, max(0.0, float(gap.min())),
                                    max(0.0, -float(h.min())), obst, not faults, faults))
    pairs, gaps = {}, {}
    ids = [i.instance_id for i in scene.instances]
    for k, a in enumerate(ids):
        for b in ids[k + 1:]:
            pairs[(a, b)] = penetration_depth(meshes[a], meshes[b], spacing, reach,
                                              probes=(probes[a], probes[b]), points=(points[a], points[b]))
            gaps[(a, b)] = probes[a].clearance(probes[b])
    return SceneCheck(checks, pairs, gaps)
