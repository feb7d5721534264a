"""Scene -> one rendered, composited, labelled sample (see ``docs/labels.md`` for the fields).

A sample is ``SampleMaker.make(scene, frame)``: the scene (``samert.scene``) holds the camera, the
desk plane, the instances, lights and textures; the frame gives the background's pixels (its
intrinsics must be the scene's). One :class:`SampleMaker` per worker process: it keeps the renderer
(one GL context), the loaded models and their GPU meshes across samples.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from reart_data.camera import Intrinsics
from reart_data.errors import InputError
from reart_data.labels import (
    SCHEMA,
    SCHEMA_DISTRACTORS,
    Sample,
    T_cam_nocs,
    box_2d,
    box_corners_cam,
    nocs_pose,
    scale_T,
)
from reart_data.model import ArticulatedModel
from reart_data.render import Light, Renderer, RenderItem, RenderMesh, Silhouette
from reart_data.rgbd import RGBDFrame
from reart_data.rle import rle_encode
from reart_data.transforms import apply, apply_rotation

from .composite import (
    CompositeParams,
    SensorParams,
    blend_colour,
    desk_pixels,
    light_view,
    sensor_depth,
    shadow_mask,
    visible_mask,
)
from .look import match_brightness, texture_colors
from .scene import DeskPlane, PlacedInstance, Scene

log = logging.getLogger(__name__)


@dataclass
class SampleParams:
    composite: CompositeParams = field(default_factory=CompositeParams)
    sensor: SensorParams = field(default_factory=SensorParams)
    brightness_match: float = 0.0      # 0 = off; else the strength of the pull towards the background
    distractors: bool = False          # the job places distractors: schema 4, a `distractors` list in every sample


def _amodal_fields(sil: Silhouette) -> dict:
    """The label fields of one amodal silhouette (``docs/labels.md``)."""
    return {"mask_all": rle_encode(sil.mask), "pixels_all": int(sil.mask.sum()),
            "pixels_truncated": int(sil.truncated), "bbox_all": None if sil.box is None else list(sil.box)}


def _drawn_box(render_depth: np.ndarray) -> tuple[slice, slice] | None:
    """The rows and columns around a render's drawn (finite-depth) pixels; None if none."""
    drawn = np.isfinite(render_depth)
    rows, cols = np.flatnonzero(drawn.any(axis=1)), np.flatnonzero(drawn.any(axis=0))
    if len(rows) == 0:
        return None
    return slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1)


def sample_key(index: int) -> str:
    return f"{index:08d}"


class SampleMaker:
    """Renders and labels scenes; caches models and meshes between calls."""

    def __init__(self, params: SampleParams | None = None, renderer: Renderer | None = None):
        self.params = params or SampleParams()
        self._renderer = renderer
        self._models: dict[str, ArticulatedModel] = {}
        self._meshes: dict[tuple, list[RenderMesh]] = {}
        self._base_meshes: dict[tuple[str, str], list[RenderMesh]] = {}  # a link's meshes as loaded
        self._frame_data: dict[tuple, dict] = {}  # per background (re-placed arrangements visit several)

    # ----------------------------------------------------------------------------- caches
    def model(self, urdf_path: str) -> ArticulatedModel:
        if urdf_path not in self._models:
            self._models[urdf_path] = ArticulatedModel.from_urdf(urdf_path)
        return self._models[urdf_path]

    def renderer(self, intrinsics: Intrinsics) -> Renderer:
        if self._renderer is None:
            self._renderer = Renderer(intrinsics)
        else:
            self._renderer.set_intrinsics(intrinsics)
        return self._renderer

    def frame_data(self, frame: RGBDFrame, desk_plane: DeskPlane | None) -> dict:
        """Per-background work done once: camera points, valid pixels, the desk-plane pixel mask
        (kept for the last 16 backgrounds: re-placed arrangements move between a few desks)."""
        plane = None
        if desk_plane is not None:
            plane = (tuple(desk_plane.normal.tolist()), desk_plane.offset)
        key = (id(frame), frame.name, plane)
        fd = self._frame_data.get(key)
        if fd is None or fd["frame"] is not frame:
            pts = frame.points().astype(np.float32)
            valid = np.isfinite(frame.depth)
            on_desk = None
            if plane is not None:
                on_desk = desk_pixels(pts, plane[0], plane[1], self.params.composite.desk_band_m)
            if len(self._frame_data) >= 16:
                self._frame_data.pop(next(iter(self._frame_data)))
            fd = {"frame": frame, "valid": valid, "points": pts, "on_desk": on_desk, "plane": plane}
            self._frame_data[key] = fd
        return fd

    def _link_meshes(self, inst: PlacedInstance, link: str, texture: dict | None) -> list[RenderMesh]:
        tex_key = None if texture is None else repr(sorted(texture.items()))
        key = (inst.urdf_path, link, tex_key, round(inst.m_per_unit, 6) if texture else None)
        if key not in self._meshes:
            base = self._base_meshes.get((inst.urdf_path, link))
            if base is None:  # converted once (a scan's texture too), re-coloured per texture below
                base = [RenderMesh.from_trimesh(m, name=f"{inst.model_id}/{link}")
                        for m in self.model(inst.urdf_path).links[link].meshes]
                if len(self._base_meshes) > 512:
                    self._base_meshes.pop(next(iter(self._base_meshes)))
                self._base_meshes[(inst.urdf_path, link)] = base
            meshes = base
            if texture is not None:  # procedural albedo evaluated in metres in the link frame
                meshes = [RenderMesh(rm.vertices, rm.faces, rm.normals,
                                     colors=texture_colors(rm.vertices * inst.m_per_unit, texture), name=rm.name)
                          for rm in base]
            if len(self._meshes) > 512:  # bound the cache (GPU buffers follow via forget)
                for old in self._meshes.pop(next(iter(self._meshes))):
                    if self._renderer is not None:
                        self._renderer.forget(old)
            self._meshes[key] = meshes
        return self._meshes[key]

    def render_items(self, scene: Scene) -> list[RenderItem]:
        items = []
        for inst in scene.instances:
            model = self.model(inst.urdf_path)
            S = np.diag([inst.m_per_unit, inst.m_per_unit, inst.m_per_unit, 1.0])
            rigid = inst.kind == "distractor"  # a distractor: part id 0, no NOCS (docs/labels.md)
            for link in model.parts:
                T_cam_obj = inst.T_cam_link[link] @ S
                for mesh in self._link_meshes(inst, link, scene.textures.get(inst.instance_id)):
                    items.append(RenderItem(mesh, T_cam_obj, inst.instance_id, 0 if rigid else model.part_ids[link],
                                            None if rigid else model.T_nocs_link(link)))
        return items

    # ------------------------------------------------------------------------------ sample
    def make(self, scene: Scene, frame: RGBDFrame) -> tuple[Sample, dict[str, float]]:
        """Render, composite and label ``scene`` over the background ``frame`` (whose intrinsics
        must be ``scene.intrinsics``). Returns the sample and the time per stage in seconds.
        """
        if frame.intrinsics != scene.intrinsics:
            raise InputError(f"the scene's intrinsics {scene.intrinsics} are not the frame's "
                             f"{frame.intrinsics}", frame.name or scene.background_id)
        p = self.params
        times: dict[str, float] = {}
        rng = np.random.default_rng([scene.seed, 1])
        t0 = time.perf_counter()
        renderer = self.renderer(scene.intrinsics)
        items = self.render_items(scene)
        lights = tuple(Light(lt.direction, lt.color, lt.intensity) for lt in scene.lights)
        # The amodal silhouettes of the parts come from the render's own pass (gl back end).
        parts = self.amodal_groups(items)
        out, sils = renderer.render_with_silhouettes(items, list(parts.values()), lights=lights,
                                                     ambient=scene.ambient)
        times["render"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        amodal = self.amodal(renderer, items, dict(zip(parts, sils, strict=True)))
        times["amodal"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        fd = self.frame_data(frame, scene.desk_plane)
        visible = visible_mask(out.depth, frame.depth, fd["on_desk"], p.composite.margin_m)
        times["composite"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        background = frame.color
        if p.composite.shadows and lights and items:
            background = self._shadowed(renderer, items, lights, scene.ambient, fd, frame.color)
        times["shadows"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        rgb_obj = out.rgb
        if p.brightness_match > 0:
            rgb_obj = match_brightness(rgb_obj, visible, frame.color, p.brightness_match)
        rgb = blend_colour(rgb_obj, background, visible, p.composite.edge_sigma_px)
        depth = frame.depth.copy()
        instance, part, nocs = out.instance_id, out.part_id, out.nocs
        # The render's own maps (fresh per render), hidden pixels cleared in place. Only inside the
        # box of the drawn pixels: outside it nothing is visible and the maps are background already.
        win = _drawn_box(out.depth)
        if win is not None:
            vis = visible[win]
            depth[win][vis] = out.depth[win][vis]
            hidden = ~vis
            instance[win][hidden] = 0
            part[win][hidden] = 0
            nocs[win][hidden] = np.nan
        depth = sensor_depth(depth, visible, scene.intrinsics.fx, rng, p.sensor)
        times["composite"] += time.perf_counter() - t0

        t0 = time.perf_counter()
        labels = self.labels(scene, amodal, instance, part)
        times["labels"] = time.perf_counter() - t0
        key = sample_key(scene.sample_index)
        return Sample(key, rgb, depth, instance, part, nocs, labels), times

    @staticmethod
    def amodal_groups(items: list[RenderItem]) -> dict[tuple[int, int], list[RenderItem]]:
        """The items of each part, key ``(instance id, part id)``."""
        parts: dict[tuple[int, int], list[RenderItem]] = {}
        for it in items:
            parts.setdefault((it.instance_id, it.part_id), []).append(it)
        return parts

    @staticmethod
    def amodal(renderer: Renderer, items: list[RenderItem],
               part_silhouettes: dict[tuple[int, int], Silhouette] | None = None
               ) -> dict[tuple[int, int | None], Silhouette]:
        """The full silhouette of every part (key ``(id, part_id)``) and every instance (``(id, None)``),
        each drawn alone: unoccluded by the other objects and by the real scene. The parts' are
        ``part_silhouettes`` (from :meth:`Renderer.render_with_silhouettes`) or drawn here (one
        pass); an instance is the union of its parts (coverage is per triangle, so the union is
        exact) and gets its own pass only when it reaches past the image (its outside pixels may overlap)."""
        parts = SampleMaker.amodal_groups(items)
        out: dict[tuple[int, int | None], Silhouette] = dict(part_silhouettes) if part_silhouettes is not None \
            else dict(zip(parts, renderer.silhouettes(list(parts.values())), strict=True))
        for iid in dict.fromkeys(k[0] for k in parts):
            own = [out[k] for k in parts if k[0] == iid]
            if any(p.truncated for p in own):
                out[(iid, None)] = renderer.silhouettes([[it for it in items if it.instance_id == iid]])[0]
                continue
            boxes = [p.box for p in own if p.box is not None]
            box = None if not boxes else (min(b[0] for b in boxes), min(b[1] for b in boxes),
                                          max(b[2] for b in boxes), max(b[3] for b in boxes))
            out[(iid, None)] = Silhouette(np.logical_or.reduce([p.mask for p in own]), 0, box)
        return out

    def _shadowed(self, renderer: Renderer, items: list[RenderItem], lights, ambient, fd: dict, color):
        """The background darkened where the objects hide the strongest light."""
        cp = self.params.composite
        strongest = max(lights, key=lambda lt: lt.intensity * float(np.mean(lt.color)))
        pts = np.concatenate([apply(it.T_cam_obj, it.mesh.vertices[:: max(1, len(it.mesh.vertices) // 500)])
                              for it in items])
        center = (pts.min(axis=0) + pts.max(axis=0)) / 2
        radius = max(float(np.linalg.norm(pts - center, axis=1).max()), 0.02) * 1.05
        box = self._shadow_region(pts, strongest.direction, fd, color.shape[:2])
        if box is None:
            return color
        y0, y1, x0, x1 = box
        T_view_cam = light_view(strongest.direction, center, radius)
        depth = renderer.render_view_depth(items, T_view_cam, radius, cp.shadow_map_px, 0.0, 4.0 * radius)
        # The shadow test at every other pixel of the box, then upsampled and blurred (soft edges).
        sub_valid = fd["valid"][y0:y1:2, x0:x1:2]
        if not sub_valid.any():
            return color
        low = np.zeros(sub_valid.shape, np.float32)
        low[sub_valid] = shadow_mask(fd["points"][y0:y1:2, x0:x1:2][sub_valid], depth, T_view_cam, radius,
                                     cp.shadow_bias_m)
        if not low.any():
            return color
        shadow = cv2.resize(low, (x1 - x0, y1 - y0), interpolation=cv2.INTER_LINEAR)
        shadow = cv2.GaussianBlur(shadow, (0, 0), 1.5)
        shadow[~fd["valid"][y0:y1, x0:x1]] = 0.0
        light = strongest.intensity * float(np.mean(strongest.color))
        share = light / (light + float(np.mean(ambient)))
        factor = 1.0 - cp.shadow_strength * share * shadow[..., None]
        out = color.copy()
        out[y0:y1, x0:x1] = np.clip(np.rint(color[y0:y1, x0:x1] * factor), 0, 255).astype(np.uint8)
        return out

    def _shadow_region(self, pts: np.ndarray, direction, fd: dict, shape) -> tuple[int, int, int, int] | None:
        """``(y0, y1, x0, x1)``: the image box where the objects' shadow can fall, around the objects
        and their projection along the light onto the desk plane (None: the light grazes or misses
        the desk)."""
        d = np.asarray(direction, float)
        d /= np.linalg.norm(d)
        cand = [pts]
        if fd["plane"] is not None:
            n, off = np.asarray(fd["plane"][0]), fd["plane"][1]
            nd = float(n @ d)
            if nd > -0.05:  # light travels along or away from the desk: no shadow on it
                return None
            lam = -(pts @ n + off) / nd
            cand.append(pts + lam[:, None] * d)
        P = np.concatenate(cand)
        P = P[P[:, 2] > 1e-3]
        if len(P) == 0:
            return None
        K = fd["frame"].intrinsics
        uv = K.project(P)
        H, W = shape
        x0, y0 = np.clip(np.floor(uv.min(axis=0)) - 8, 0, [W, H]).astype(int)
        x1, y1 = np.clip(np.ceil(uv.max(axis=0)) + 9, 0, [W, H]).astype(int)
        if x1 <= x0 or y1 <= y0:
            return None
        return int(y0), int(y1), int(x0), int(x1)

    def labels(self, scene: Scene, amodal: dict, inst_vis: np.ndarray, part_vis: np.ndarray) -> dict:
        """The label document of one sample (every field in ``docs/labels.md``); ``amodal`` from
        :meth:`amodal`."""
        K = scene.intrinsics
        doc = {
            "schema": SCHEMA_DISTRACTORS if self.params.distractors else SCHEMA,
            "key": sample_key(scene.sample_index), "sample_index": scene.sample_index,
            "seed": scene.seed,
            "image": {"width": K.width, "height": K.height}, "K": K.K.tolist(), "depth_scale": 0.001,
            "background": {"id": scene.background_id, **scene.background_info},
            "desk_plane": None if scene.desk_plane is None else scene.desk_plane.to_dict(),
            "lights": [{"direction": list(lt.direction), "color": list(lt.color), "intensity": lt.intensity}
                       for lt in scene.lights],
            "ambient": list(scene.ambient), "tries": scene.tries,
            "depth_sensor_model": self.params.sensor.enabled,
            "instances": [],
        }
        if self.params.distractors:
            doc["distractors"] = []
        H, W = inst_vis.shape
        for inst in scene.instances:
            model = self.model(inst.urdf_path)
            s = inst.m_per_unit
            empty = Silhouette(np.zeros(inst_vis.shape, bool))
            sil = amodal.get((inst.instance_id, None), empty)
            # The instance's visible pixels lie inside its amodal silhouette (the same triangles,
            # the same rasterisation): count them over the silhouette's box only.
            x0, y0, x1, y1 = (0, 0, W, H) if sil.box is None else sil.box
            win = (slice(max(y0, 0), min(max(y1, 0), H)), slice(max(x0, 0), min(max(x1, 0), W)))
            m_vis = inst_vis[win] == inst.instance_id
            n_all, n_vis = int(sil.mask[win].sum()), int(m_vis.sum())
            bbox_vis = box_2d(m_vis)
            if bbox_vis is not None:
                bbox_vis = [bbox_vis[0] + win[1].start, bbox_vis[1] + win[0].start,
                            bbox_vis[2] + win[1].start, bbox_vis[3] + win[0].start]
            n_whole = n_all + sil.truncated
            if inst.kind == "distractor":  # masks and a pose, nothing else (docs/labels.md)
                doc["schema"] = SCHEMA_DISTRACTORS
                doc.setdefault("distractors", []).append({
                    "id": inst.instance_id, "kind": "distractor", "model_id": inst.model_id, "scale": s,
                    "size_m": s * model.object_norm.diagonal, "T_cam_model": inst.T_cam_model.tolist(),
                    "bbox_visible": bbox_vis, "pixels_visible": n_vis, **_amodal_fields(sil),
                    "visibility": n_vis / n_whole if n_whole else 0.0})
                continue
            T_naocs = T_cam_nocs(inst.T_cam_model, s, model.object_norm.T_nocs_frame)
            entry = {
                "id": inst.instance_id, "model_id": inst.model_id, "category": inst.category, "scale": s,
                "T_cam_model": inst.T_cam_model.tolist(),
                "T_cam_link": {n: np.asarray(T).tolist() for n, T in inst.T_cam_link.items()},
                "naocs": {"center": model.object_norm.center.tolist(), "diagonal": model.object_norm.diagonal,
                          "extents": model.object_norm.extents.tolist(), "units": "model"},
                "naocs_pose": nocs_pose(T_naocs),
                "bbox_visible": bbox_vis, "pixels_visible": n_vis, **_amodal_fields(sil),
                "visibility": n_vis / n_whole if n_whole else 0.0,
                "parts": [], "joints": [],
            }
            for link in model.parts:
                pid = model.part_ids[link]
                norm = model.part_norms[link]
                T = T_cam_nocs(inst.T_cam_link[link], s, model.T_nocs_link(link))
                p_vis = int((m_vis & (part_vis[win] == pid)).sum())
                entry["parts"].append({
                    "part_id": pid, "link": link, "name": link,
                    "T_cam_link": inst.T_cam_link[link].tolist(),
                    "nocs": {"center": norm.center.tolist(), "diagonal": norm.diagonal,
                             "extents": norm.extents.tolist(), "units": "model"},
                    "nocs_pose": nocs_pose(T),
                    "bbox3d_cam": box_corners_cam(T, norm.extents / norm.diagonal).tolist(),
                    "pixels_visible": p_vis, **_amodal_fields(amodal.get((inst.instance_id, pid), empty)),
                })
            q = model.joint_states(inst.joint_state)
            rest = model.joint_states(model.rest_state())
            poses_q = model.link_poses(inst.joint_state)
            poses_rest = model.rest_poses
            T_cm = inst.T_cam_model
            for name, joint in model.joints.items():
                T_model_joint = poses_q[joint.parent] @ joint.T_parent_joint
                origin_m = T_model_joint[:3, 3] * s
                axis_m = T_model_joint[:3, :3] @ joint.axis
                unit = s if joint.type == "prismatic" else 1.0
                T_pc_rest = np.linalg.inv(poses_rest[joint.parent]) @ poses_rest[joint.child]
                entry["joints"].append({
                    "name": name, "type": joint.type, "parent": joint.parent, "child": joint.child,
                    "axis_model": axis_m.tolist(), "origin_model": origin_m.tolist(),
                    "axis_cam": apply_rotation(T_cm, axis_m).tolist(),
                    "origin_cam": apply(T_cm, origin_m).tolist(),
                    "state": q.get(name, 0.0) * unit, "rest_state": rest.get(name, 0.0) * unit,
                    "lower": None if joint.lower is None else joint.lower * unit,
                    "upper": None if joint.upper is None else joint.upper * unit,
                    "T_parent_child_rest": scale_T(T_pc_rest, s).tolist(),
                })
            doc["instances"].append(entry)
        return doc
