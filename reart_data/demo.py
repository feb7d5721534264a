"""A first look without any data: a procedural box with a hinged lid, rendered at several states."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from .camera import Intrinsics
from .image_io import save_color
from .model import ArticulatedModel, Joint, Link
from .render import Light, Renderer, RenderItem, RenderMesh
from .transforms import axis_angle, look_at, make_T


def _coloured_box(extents, center, rgba) -> trimesh.Trimesh:
    box = trimesh.creation.box(extents)
    box.unmerge_vertices()  # one vertex per face corner: flat normals, crisp edges
    box.apply_translation(center)
    box.visual = trimesh.visual.ColorVisuals(box, vertex_colors=np.tile(rgba, (len(box.vertices), 1)))
    return box


def hinged_box(width: float = 0.20, depth: float = 0.14, height: float = 0.08, wall: float = 0.008
               ) -> ArticulatedModel:
    """A 20 x 14 x 8 cm open box (metres, z up, x front) and a lid hinged on its back top edge (y)."""
    brown, lid_c = (176, 122, 74, 255), (205, 160, 105, 255)
    w, d, h, t = width, depth, height, wall
    walls = [
        _coloured_box([w, d, t], [0, 0, t / 2], brown),                       # floor
        _coloured_box([t, d, h], [w / 2 - t / 2, 0, h / 2], brown),           # front
        _coloured_box([t, d, h], [-w / 2 + t / 2, 0, h / 2], brown),          # back
        _coloured_box([w, t, h], [0, d / 2 - t / 2, h / 2], brown),           # sides
        _coloured_box([w, t, h], [0, -d / 2 + t / 2, h / 2], brown),
    ]
    base = trimesh.util.concatenate(walls)
    lid = _coloured_box([w, d, t], [w / 2, 0, t / 2], lid_c)  # lid frame: origin on the hinge line
    hinge = Joint("lid_hinge", "revolute", "base", "lid", make_T(t=[-w / 2, 0, h]), np.array([0, -1.0, 0]),
                  lower=0.0, upper=np.deg2rad(110))
    return ArticulatedModel([Link("base", (base,)), Link("lid", (lid,))], [hinge], name="hinged_box")


def hinged_box_sheet(out: str | Path, states_deg=(0, 30, 70, 110)) -> Path:
    """Render the hinged box at several lid angles side by side into ``out/hinged_box.png``."""
    model = hinged_box()
    K = Intrinsics(520.0, 520.0, 319.5, 239.5, 640, 480)
    T_world_cam = look_at([0.30, -0.22, 0.22], [0.0, 0.0, 0.06], up=[0, 0, 1])
    T_cam_world = np.linalg.inv(T_world_cam)
    meshes = {n: RenderMesh.from_trimesh(model.links[n].meshes[0]) for n in model.parts}
    tiles = []
    with Renderer(K) as r:
        for deg in states_deg:
            poses = model.link_poses({"lid_hinge": np.deg2rad(deg)})
            items = [RenderItem(meshes[n], T_cam_world @ poses[n], 1, model.part_ids[n], model.T_nocs_link(n))
                     for n in model.parts]
            lights = (Light(tuple(axis_angle([0, 0, 1], 0.4) @ [0.3, 0.8, 0.6]), (1, 0.97, 0.92), 0.8),)
            o = r.render(items, lights=lights, ambient=(0.35, 0.35, 0.38))
            rgb = o.rgb.copy()
            rgb[o.instance_id == 0] = (235, 235, 240)
            nocs = np.where(np.isfinite(o.nocs), o.nocs * 255, 235).astype(np.uint8)
            tiles.append(np.concatenate([rgb, nocs], axis=0))
    path = Path(out) / "hinged_box.png"
    save_color(path, np.concatenate(tiles, axis=1))
    return path
