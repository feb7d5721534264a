"""Contact sheets of the bundled assets, read back the way users read them.

Models: every model of ``models/index.json`` loaded with ``ArticulatedModel.from_urdf`` and
rendered at four states from the rest state to the upper limits (all joints together), one row
per model, the part ids tinted in a fifth tile. Distractors: one tile each, three to a row.
Backgrounds: colour beside depth (0-2 m grey, holes black) with the desk found by ``samert.desk.find_desk`` outlined.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from reart_data.camera import Intrinsics
from reart_data.image_io import save_color
from reart_data.model import ArticulatedModel
from reart_data.render import Light, Renderer, RenderItem, RenderMesh
from reart_data.transforms import apply, invert, look_at

PART_TINTS = np.array([[0, 0, 0], [230, 80, 60], [60, 140, 230], [90, 200, 90], [230, 200, 60]], np.uint8)


def model_row(model: ArticulatedModel, renderer: Renderer, fractions=(0.0, 0.33, 0.67, 1.0)) -> np.ndarray:
    """One row of tiles: the model at ``fractions`` of its joint ranges, then its part ids."""
    K = renderer.intrinsics
    meshes = {n: [RenderMesh.from_trimesh(m) for m in model.links[n].meshes] for n in model.parts}
    pts = []
    for f in fractions:  # frame the whole sweep
        q = {n: model.joints[n].lower + f * (model.joints[n].upper - model.joints[n].lower)
             for n in model.movable_joints}
        poses = model.link_poses(q)
        pts += [apply(poses[n], model.links[n].vertices) for n in model.parts]
    pts = np.concatenate(pts)
    c = (pts.min(0) + pts.max(0)) / 2
    diag = float(np.linalg.norm(pts.max(0) - pts.min(0)))
    T_cam_model = invert(look_at(c + diag * np.array([1.0, -0.8, 0.85]), c, up=[0, 0, 1]))
    tiles = []
    last = None
    for f in fractions:
        q = {n: model.joints[n].lower + f * (model.joints[n].upper - model.joints[n].lower)
             for n in model.movable_joints}
        poses = model.link_poses(q)
        items = [RenderItem(m, T_cam_model @ poses[n], 1, model.part_ids[n])
                 for n in model.parts for m in meshes[n]]
        o = renderer.render(items, lights=(Light((0.3, 0.8, 0.6), (1, 1, 1), 0.75),), ambient=(0.42,) * 3)
        rgb = o.rgb.copy()
        rgb[o.instance_id == 0] = (236, 236, 240)
        tiles.append(rgb)
        last = o
    tint = np.full((K.height, K.width, 3), 236, np.uint8)
    tint[last.part_id > 0] = PART_TINTS[np.minimum(last.part_id[last.part_id > 0], len(PART_TINTS) - 1)]
    tiles.append(tint)
    return np.concatenate(tiles, axis=1)


def distractor_tile(urdf: Path, renderer: Renderer) -> np.ndarray:
    """A rigid distractor (one link) seen from the front-left above, on a light grey ground."""
    model = ArticulatedModel.from_urdf(urdf)
    meshes = [RenderMesh.from_trimesh(m) for n in model.parts for m in model.links[n].meshes]
    pts = np.concatenate([model.links[n].vertices for n in model.parts])
    c = (pts.min(0) + pts.max(0)) / 2
    diag = float(np.linalg.norm(pts.max(0) - pts.min(0)))
    T_cam_model = invert(look_at(c + diag * np.array([1.0, -0.8, 0.85]), c, up=[0, 0, 1]))
    o = renderer.render([RenderItem(m, T_cam_model, 1, 1) for m in meshes],
                        lights=(Light((0.3, 0.8, 0.6), (1, 1, 1), 0.75),), ambient=(0.42,) * 3)
    rgb = o.rgb.copy()
    rgb[o.instance_id == 0] = (236, 236, 240)
    return rgb


def write_previews(assets: Path, out: Path) -> list[Path]:
    """Write ``models_<category>.png``, ``distractors.png`` and ``backgrounds.png`` into ``out``;
    returns the paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    index = assets / "models" / "index.json"
    if index.is_file():
        entries = json.loads(index.read_text())["models"]
        K = Intrinsics(420.0, 420.0, 159.5, 119.5, 320, 240)
        rows: dict[str, list[np.ndarray]] = {}
        with Renderer(K) as r:
            for e in entries:
                model = ArticulatedModel.from_urdf(assets / "models" / e["urdf"])
                rows.setdefault(e["category"], []).append(model_row(model, r))
        for cat, rr in rows.items():
            p = out / f"models_{cat}.png"
            save_color(p, np.concatenate(rr, axis=0))
            paths.append(p)
    dindex = assets / "distractors" / "index.json"
    if dindex.is_file():
        K = Intrinsics(420.0, 420.0, 159.5, 119.5, 320, 240)
        with Renderer(K) as r:
            tiles = [distractor_tile(assets / "distractors" / d["urdf"], r)
                     for d in json.loads(dindex.read_text())["distractors"]]
        p = out / "distractors.png"
        save_color(p, np.concatenate([np.concatenate(tiles[i:i + 3], axis=1) for i in range(0, len(tiles), 3)
                                      if len(tiles[i:i + 3]) == 3] or tiles, axis=0))
        paths.append(p)
    lib = assets / "backgrounds"
    if (lib / "library.json").is_file():
        import cv2

        from samert.backgrounds import BackgroundLibrary, draw_desk
        from samert.desk import find_desk

        bl = BackgroundLibrary.open(lib)
        rows = []
        for rec in bl.records:
            frame = bl.load(rec)
            desk = find_desk(frame)
            d = np.nan_to_num(frame.depth, nan=0.0)
            grey = (np.clip(d / 2.0, 0, 1) * 255).astype(np.uint8)
            depth_rgb = np.repeat(grey[..., None], 3, axis=2)
            shown = draw_desk(frame, desk)
            if shown.shape != frame.color.shape:
                shown = cv2.resize(shown, (frame.width, frame.height))
            rows.append(np.concatenate([frame.color, shown, depth_rgb], axis=1)[::2, ::2])
        p = out / "backgrounds.png"
        save_color(p, np.concatenate(rows, axis=0))
        paths.append(p)
    return paths
