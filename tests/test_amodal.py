"""Amodal masks, and the BOP export read back as the BOP format documentation describes it.

The scenes are made on a real desk with real PartNet-Mobility models: one instance stands in front
of another (sample 0), one hangs over the image border (sample 1). The amodal masks are checked
against the instance rendered alone; the BOP export is read with a reader written from the BOP
format docs (``docs/bop_datasets_format.md`` of the BOP toolkit: JSON per scene, 3x3 row-major
``cam_R_m2c``, ``cam_t_m2c`` in mm, PLY models in mm) and its models are rendered at the poses.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from reart_data.camera import Intrinsics
from reart_data.exports.bop import export_bop
from reart_data.image_io import load_label_png
from reart_data.render import Renderer, RenderItem, RenderMesh
from reart_data.shards import iter_samples, save_manifest, write_shard


def _pixel_on_desk(frame, desk, u: float, v: float) -> np.ndarray:
    """Desk (x, y) of the point of the desk plane seen at pixel (u, v)."""
    K = frame.intrinsics
    ray = np.array([(u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0])
    lam = -desk.offset / float(np.asarray(desk.normal) @ ray)
    p_desk = np.linalg.inv(desk.T_cam_desk) @ np.append(lam * ray, 1.0)
    return p_desk[:2]


def build_amodal_dataset(real: Path, out: Path) -> tuple[Path, list]:
    """Two samples (model ids from the library ``real/articulated``): a stapler in front of a box,
    and a stapler cut by the image border beside a box. Returns the dataset and the scenes."""
    from test_sample import exact_params, place, scene_of

    from reart_data.rgbd import load_frame
    from samert.desk import find_desk
    from samert.sample import SampleMaker

    frame = load_frame(real / "backgrounds" / "ucn_tabletop" / "000000-depth.png", layout="ucn")
    desk = find_desk(frame)
    maker = SampleMaker(exact_params(shadows=False))
    stapler = str(real / "articulated" / "stapler_103299" / "mobility.urdf")
    box = str(real / "articulated" / "box_100676" / "mobility.urdf")
    K = frame.intrinsics
    c = _pixel_on_desk(frame, desk, K.width * 0.5, K.height * 0.45)
    near = _pixel_on_desk(frame, desk, K.width * 0.5, K.height * 0.62)  # nearer the camera, below in the image
    edge = _pixel_on_desk(frame, desk, K.width - 4.0, K.height * 0.55)
    js = maker.model(stapler).movable_joints[0]
    layouts = [[(box, c, 0.4, 0.22, {}), (stapler, c + 0.75 * (near - c), 1.2, 0.17, {js: 0.4})],
               [(stapler, edge, 0.3, 0.18, {js: 0.2}), (box, c, -0.5, 0.2, {})]]
    samples, scenes = [], []
    for i, layout in enumerate(layouts):
        instances = []
        for iid, (urdf, xy, yaw, size, q) in enumerate(layout, 1):
            inst = place(maker, urdf, desk, xy, yaw, size, q, iid)
            model_id = Path(urdf).parent.name  # the library id
            instances.append(dataclasses.replace(inst, model_id=model_id, category=model_id.split("_")[0]))
        scene = scene_of(instances, frame, desk, seed=i, index=i)
        samples.append(maker.make(scene, frame)[0])
        scenes.append(scene)
    entry = write_shard(out / "000000.tar", samples)
    save_manifest(out, {"shards": [entry], "counts": {"samples": len(samples)},
                        "models": {"library": str(real / "articulated")}})
    return out, [(maker, frame, scenes)]


@pytest.fixture(scope="module")
def amodal_data(real_data, tmp_path_factory):
    return build_amodal_dataset(real_data, tmp_path_factory.mktemp("amodal") / "ds")


def test_hidden_instance_amodal_mask_is_its_silhouette_alone(amodal_data):
    dataset, [(maker, frame, scenes)] = amodal_data
    samples = list(iter_samples(dataset))
    renderer = maker.renderer(frame.intrinsics)
    s, scene = samples[0], scenes[0]
    box, stapler = s.instances
    # The stapler stands in front of the box and hides part of it.
    hidden = box["pixels_all"] - box["pixels_visible"]
    assert hidden > 500, (box["pixels_all"], box["pixels_visible"])
    items = maker.render_items(scene)
    for inst in s.instances:
        own = [it for it in items if it.instance_id == inst["id"]]
        alone = renderer.render(own).instance_id > 0
        assert np.array_equal(s.mask_all(inst["id"]), alone)  # pixel for pixel
        assert inst["pixels_all"] == int(alone.sum()) and inst["pixels_truncated"] == 0
        ys, xs = np.nonzero(alone)
        assert inst["bbox_all"] == [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]
        assert not (s.instance == inst["id"])[~alone].any()  # visible pixels lie inside the amodal mask
        for p in inst["parts"]:
            part_alone = renderer.render([it for it in own if it.part_id == p["part_id"]]).instance_id > 0
            assert np.array_equal(s.mask_all(inst["id"], p["part_id"]), part_alone)
            assert p["pixels_all"] == int(part_alone.sum())
    assert box["visibility"] == pytest.approx(box["pixels_visible"] / box["pixels_all"])
    assert box["visibility"] < 0.97
    # Sample 1: the stapler crosses the right border; the truncated pixels are counted on BOP's canvas.
    s1, items1 = samples[1], maker.render_items(scenes[1])
    cut = s1.instances[0]
    K = frame.intrinsics
    big = Renderer(Intrinsics(K.fx, K.fy, K.cx + K.width, K.cy + K.height, 3 * K.width, 3 * K.height))
    canvas = big.render([it for it in items1 if it.instance_id == cut["id"]]).instance_id > 0
    big.close()
    assert cut["pixels_truncated"] > 100
    assert cut["pixels_all"] + cut["pixels_truncated"] == pytest.approx(int(canvas.sum()), abs=2)
    assert cut["bbox_all"][2] > K.width  # not clipped to the image


# ------------------------------------------------------------------ BOP, read as its docs say
def read_ply(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (mm) and triangles of a PLY (ascii or binary little-endian; x y z first)."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    fmt = next(line.split()[1] for line in header if line.startswith("format"))
    elements, current = [], None
    for line in header:
        w = line.split()
        if w[0] == "element":
            current = [w[1], int(w[2]), []]
            elements.append(current)
        elif w[0] == "property":
            current[2].append(w[1:])
    types = {"float": "<f4", "double": "<f8", "uchar": "u1", "int": "<i4", "uint": "<u4"}
    assert fmt == "binary_little_endian"
    off, verts, faces = end, None, None
    for name, n, props in elements:
        if name == "vertex":
            dt = np.dtype([(p[-1], types[p[0]]) for p in props])
            v = np.frombuffer(data, dt, n, off)
            off += n * dt.itemsize
            verts = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64)
        elif name == "face":
            cnt_t, idx_t = types[props[0][1]], types[props[0][2]]
            dt = np.dtype([("n", cnt_t), ("i", idx_t, 3)])
            f = np.frombuffer(data, dt, n, off)
            assert (f["n"] == 3).all()
            faces = f["i"].astype(np.int64)
    return verts, faces


def read_bop_scene(folder: Path) -> dict:
    """A BOP scene folder: the per-image JSON files with int keys, matrices as arrays."""
    def load(name):
        return {int(k): v for k, v in json.loads((folder / f"{name}.json").read_text()).items()}
    cam, gt, info = load("scene_camera"), load("scene_gt"), load("scene_gt_info")
    for v in cam.values():
        v["cam_K"] = np.reshape(v["cam_K"], (3, 3))
    for im in gt.values():
        for g in im:
            g["cam_R_m2c"] = np.reshape(g["cam_R_m2c"], (3, 3))
            g["cam_t_m2c"] = np.reshape(g["cam_t_m2c"], (3, 1))
    return {"camera": cam, "gt": gt, "info": info}


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


@pytest.mark.parametrize("parts", [True, False])
def test_bop_export_reads_back_and_models_reproduce_the_masks(amodal_data, tmp_path, parts):
    dataset, _ = amodal_data
    samples = list(iter_samples(dataset))
    out = tmp_path / "bop"
    export_bop(dataset, out, parts=parts)
    models_info = {int(k): v for k, v in json.loads((out / "models_info.json").read_text()).items()}
    objects = {int(k): v for k, v in json.loads((out / "objects.json").read_text()).items()}
    scene = read_bop_scene(out / "train" / "000000")
    ious, checked = [], 0
    renderer = None
    for im_id, s in enumerate(samples):
        K = scene["camera"][im_id]["cam_K"]
        h, w = s.rgb.shape[:2]
        if renderer is None:
            renderer = Renderer(Intrinsics.from_K(K, w, h))
        depth = load_label_png(out / "train" / "000000" / "depth" / f"{im_id:06d}.png").astype(float)
        depth *= scene["camera"][im_id]["depth_scale"]  # mm
        entries = [(i, p) for i in s.instances for p in (i["parts"] if parts else [None])]
        assert len(scene["gt"][im_id]) == len(entries)
        for gt_id, (g, gi, (inst, part)) in enumerate(zip(scene["gt"][im_id], scene["info"][im_id], entries,
                                                            strict=True)):
            name = f"{im_id:06d}_{gt_id:06d}.png"
            mask = load_label_png(out / "train" / "000000" / "mask" / name) > 0
            visib = load_label_png(out / "train" / "000000" / "mask_visib" / name) > 0
            oid = g["obj_id"]
            assert oid in models_info and objects[oid]["model_id"] == inst["model_id"]
            # BOP's definitions (calc_gt_info): counts and boxes from the full and visible masks.
            entry = inst if part is None else part
            assert np.array_equal(mask, s.mask_all(inst["id"], None if part is None else part["part_id"]))
            assert gi["px_count_visib"] == int(visib.sum())
            assert gi["px_count_all"] == int(mask.sum()) + entry["pixels_truncated"]
            assert gi["px_count_valid"] == int((mask & (depth > 0)).sum())
            assert gi["visib_fract"] == pytest.approx(visib.sum() / gi["px_count_all"])
            if visib.any():
                ys, xs = np.nonzero(visib)
                assert gi["bbox_visib"] == [xs.min(), ys.min(), xs.max() - xs.min(), ys.max() - ys.min()]
                if not entry["pixels_truncated"]:
                    ys, xs = np.nonzero(mask)
                    assert gi["bbox_obj"] == [xs.min(), ys.min(), xs.max() - xs.min(), ys.max() - ys.min()]
            # The PLY model (mm) drawn at cam_R_m2c, cam_t_m2c gives the full silhouette.
            verts, faces = read_ply(out / f"models/obj_{oid:06d}.ply")
            lo, hi = verts.min(axis=0), verts.max(axis=0)
            mi = models_info[oid]
            assert [mi["min_x"], mi["min_y"], mi["min_z"]] == pytest.approx(lo.tolist(), abs=1e-3)
            assert [mi["size_x"], mi["size_y"], mi["size_z"]] == pytest.approx((hi - lo).tolist(), abs=1e-3)
            assert np.linalg.norm(hi - lo) >= mi["diameter"] >= 0.5 * np.linalg.norm(hi - lo)
            mesh = RenderMesh(verts / 1000.0, faces, np.zeros_like(verts))
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = g["cam_R_m2c"], g["cam_t_m2c"][:, 0] / 1000.0
            drawn = renderer.render([RenderItem(mesh, T)]).instance_id > 0
            if part is not None or not any(j["state"] != j["rest_state"] for j in inst["joints"]):
                # (whole objects are meshed at the rest state: rigid only there)
                ious.append((_iou(drawn, mask), int(mask.sum()), int((drawn ^ mask).sum())))
            checked += 1
            renderer.forget(mesh)
    renderer.close()
    assert checked and ious and min(i[0] for i in ious) >= 0.99, ious
    # Ids come from the library, not the data: model number, part id, size in mm.
    for oid, o in objects.items():
        assert oid // 10**7 == o["model_number"] and oid % 10**5 == round(o["size_mm"] * 10)
        assert (oid // 10**5) % 100 == (o["part_id"] or 0)


def test_bop_ids_are_stable_across_exports(amodal_data, tmp_path):
    dataset, _ = amodal_data
    a, b = tmp_path / "a", tmp_path / "b"
    export_bop(dataset, a, parts=True)
    export_bop(dataset / "000000.tar", b, parts=True, library=json.loads(
        (dataset / "manifest.json").read_text())["models"]["library"], scene_size=1)
    oa = json.loads((a / "objects.json").read_text())
    ob = json.loads((b / "objects.json").read_text())
    assert oa == ob
    assert (a / "models").is_dir() and sorted(p.name for p in (a / "models").iterdir()) == sorted(
        f"obj_{int(k):06d}.ply" for k in oa)
