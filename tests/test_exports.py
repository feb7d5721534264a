"""COCO and BOP exports: RLE against pycocotools, files re-read against the samples, safe output."""

from __future__ import annotations

import json
import tarfile
from pathlib import Path

import numpy as np
import pytest

from reart_data.cli import main
from reart_data.errors import InputError
from reart_data.exports import MARKER
from reart_data.exports.bop import export_bop
from reart_data.exports.coco import (
    bbox_xywh,
    counts_to_string,
    export_coco,
    mask_polygons,
    rle_counts,
    rle_decode,
    rle_encode,
    string_to_counts,
)
from reart_data.image_io import load_color, load_depth_png, load_label_png
from reart_data.shards import iter_samples


def _masks() -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    out = [np.zeros((5, 7), bool), np.ones((5, 7), bool), np.zeros((1, 1), bool), np.ones((1, 1), bool)]
    one = np.zeros((40, 30), bool)
    one[0, 0] = True  # first pixel set: counts start with a 0-run
    out.append(one)
    blob = np.zeros((480, 640), bool)
    blob[100:300, 200:260] = True  # long runs: multi-character counts, negative differences
    blob[310:311, 10:630] = True
    out.append(blob)
    out += [rng.random((60, 45)) < p for p in (0.02, 0.5, 0.97)]
    return out


def test_rle_round_trip_and_counts():
    m = np.array([[0, 1], [1, 1], [0, 0]], bool)  # column-major: 0 1 0 | 1 1 0
    assert rle_counts(m) == [1, 1, 1, 2, 1]
    assert rle_counts(np.array([[1, 1]], bool)) == [0, 2]
    for mask in _masks():
        rle = rle_encode(mask)
        assert isinstance(rle["counts"], str) and rle["size"] == list(mask.shape)
        assert np.array_equal(rle_decode(rle), mask)
        assert np.array_equal(rle_decode(rle_encode(mask, compressed=False)), mask)
        assert string_to_counts(rle["counts"]) == rle_counts(mask)
        assert sum(rle_counts(mask)) == mask.size
    assert counts_to_string([]) == ""
    with pytest.raises(InputError, match="sum"):
        rle_decode({"size": [2, 2], "counts": [1, 2]})


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # pycocotools' own numpy-2 notice
def test_rle_is_byte_identical_to_pycocotools():
    from pycocotools import mask as mask_api
    for mask in _masks():
        ref = mask_api.encode(np.asfortranarray(mask.astype(np.uint8)))
        ours = rle_encode(mask)
        assert ours["counts"] == ref["counts"].decode("ascii")
        back = mask_api.decode({"size": ours["size"], "counts": ours["counts"].encode()})
        assert np.array_equal(back, mask)
        assert int(mask_api.area(ref)) == int(mask.sum())
        if mask.any():
            assert bbox_xywh(mask) == mask_api.toBbox(ref).astype(int).tolist()
    # pycocotools reads uncompressed RLE through frPyObjects.
    mask = _masks()[-2]
    unc = rle_encode(mask, compressed=False)
    frm = mask_api.frPyObjects(unc, *unc["size"])
    assert np.array_equal(mask_api.decode(frm), mask)


# ------------------------------------------------------------------------------- real dataset
@pytest.fixture(scope="module")
def dataset(real_data, tmp_path_factory) -> Path:
    """Two samples with model ids from the library ``real/articulated`` (named by the manifest)."""
    from test_amodal import build_amodal_dataset

    return build_amodal_dataset(real_data, tmp_path_factory.mktemp("exports") / "ds")[0]


@pytest.fixture(scope="module")
def library_categories(real_data) -> tuple[list[str], list[str]]:
    from reart_data.library import category_lists, load_library

    return category_lists(load_library(real_data / "articulated"))


@pytest.fixture(scope="module")
def samples(dataset) -> list:
    return list(iter_samples(dataset))


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_coco_export_masks_boxes_categories(dataset, samples, tmp_path, library_categories):
    out = tmp_path / "coco"
    counts = export_coco(dataset, out, parts=True, depth=True)
    doc = json.loads((out / "annotations" / "instances.json").read_text())
    parts_doc = json.loads((out / "annotations" / "parts.json").read_text())
    # Categories: the library's, sorted, ids from 1 (not just the ones in the data).
    assert [c["name"] for c in doc["categories"]] == library_categories[0]
    assert [c["id"] for c in doc["categories"]] == list(range(1, len(library_categories[0]) + 1))
    assert [c["name"] for c in parts_doc["categories"]] == library_categories[1]
    assert {i["category"] for s in samples for i in s.instances} == {"box", "stapler"}
    cat_name = {c["id"]: c["name"] for c in doc["categories"]}
    assert counts["images"] == len(doc["images"]) == len(samples)
    assert len({a["id"] for a in doc["annotations"]}) == len(doc["annotations"]) == counts["instances"]
    by_image = {im["id"]: im for im in doc["images"]}
    for s, im in zip(samples, doc["images"], strict=True):
        assert im["file_name"] == f"{s.key}.png" and (im["height"], im["width"]) == s.rgb.shape[:2]
        assert np.array_equal(load_color(out / "images" / im["file_name"]), s.rgb)
        assert np.allclose(load_depth_png(out / im["depth_file"], 0.001), s.depth, equal_nan=True)
    n_anns = 0
    for a in doc["annotations"]:
        s = samples[[im["id"] for im in doc["images"]].index(a["image_id"])]
        inst = next(i for i in s.instances if i["id"] == a["instance_id"])
        mask = s.instance == inst["id"]
        assert np.array_equal(rle_decode(a["segmentation"]), mask)
        assert a["area"] == inst["pixels_visible"] == int(mask.sum())
        x0, y0, x1, y1 = inst["bbox_visible"]
        assert a["bbox"] == [x0, y0, x1 - x0, y1 - y0]
        assert cat_name[a["category_id"]] == inst["category"] and a["iscrowd"] == 0
        assert by_image[a["image_id"]]["sample_key"] == s.key
        n_anns += 1
    assert n_anns == sum(len(s.instances) for s in samples)
    # Parts: one annotation per visible part, exact masks.
    assert {c["name"] for c in parts_doc["categories"]} >= {
        f"{i['category']}/{p['name']}" for s in samples for i in s.instances for p in i["parts"]}
    for a in parts_doc["annotations"]:
        s = samples[a["image_id"] - 1]
        mask = (s.instance == a["instance_id"]) & (s.part == a["part_id"])
        assert np.array_equal(rle_decode(a["segmentation"]), mask) and a["area"] == int(mask.sum())
    assert len(parts_doc["annotations"]) == sum(
        p["pixels_visible"] > 0 for s in samples for i in s.instances for p in i["parts"])
    # pycocotools' own COCO API reads the file and rebuilds the same masks.
    from pycocotools import coco as coco_api
    api = coco_api.COCO(str(out / "annotations" / "instances.json"))
    for a in api.loadAnns(api.getAnnIds()):
        s = samples[a["image_id"] - 1]
        assert np.array_equal(api.annToMask(a).astype(bool), s.instance == a["instance_id"])


def test_bop_export_poses_masks_depth(dataset, samples, tmp_path):
    out = tmp_path / "bop"
    counts = export_bop(dataset, out, scene_size=1)  # one image per scene: two scenes
    assert counts == {"images": 2, "scenes": 2, "gt": 4, "objects": 4}
    objects = json.loads((out / "objects.json").read_text())
    models = json.loads((out / "models_info.json").read_text())
    assert objects.keys() == models.keys() and len(objects) == 4
    assert all((out / o["file"]).is_file() for o in objects.values())
    for scene_id, s in enumerate(samples):
        folder = out / "train" / f"{scene_id:06d}"
        cam = json.loads((folder / "scene_camera.json").read_text())["0"]
        gt = json.loads((folder / "scene_gt.json").read_text())["0"]
        info = json.loads((folder / "scene_gt_info.json").read_text())["0"]
        assert json.loads((folder / "sample_keys.json").read_text()) == {"0": s.key}
        K = np.asarray(s.labels["K"])
        assert np.allclose(np.reshape(cam["cam_K"], (3, 3)), K) and cam["depth_scale"] == 1.0
        depth_mm = load_label_png(folder / "depth" / "000000.png").astype(float) * cam["depth_scale"]
        assert np.allclose(np.where(depth_mm > 0, depth_mm / 1000.0, np.nan), s.depth, equal_nan=True,
                           atol=1e-6)
        assert np.array_equal(load_color(folder / "rgb" / "000000.png"), s.rgb)
        assert len(gt) == len(info) == len(s.instances)
        for k, (g, gi, inst) in enumerate(zip(gt, info, s.instances, strict=True)):
            T = np.asarray(inst["T_cam_model"])
            assert np.allclose(np.reshape(g["cam_R_m2c"], (3, 3)), T[:3, :3], atol=1e-7)
            assert np.allclose(g["cam_t_m2c"], T[:3, 3] * 1000.0, atol=1e-4)  # mm
            assert objects[str(g["obj_id"])]["model_id"] == inst["model_id"]
            assert objects[str(g["obj_id"])]["scale"] == pytest.approx(inst["scale"], rel=1e-3)
            mask = load_label_png(folder / "mask_visib" / f"000000_{k:06d}.png")
            assert set(np.unique(mask)) <= {0, 255}
            assert np.array_equal(mask > 0, s.instance == inst["id"])
            x0, y0, x1, y1 = inst["bbox_visible"]
            assert gi["bbox_visib"] == [x0, y0, x1 - 1 - x0, y1 - 1 - y0]  # BOP: w = x_max - x_min
            assert gi["px_count_visib"] == inst["pixels_visible"]
            assert gi["px_count_all"] == inst["pixels_all"] + inst["pixels_truncated"]
            assert gi["visib_fract"] == pytest.approx(inst["visibility"])
            bo = gi["bbox_obj"]  # the full silhouette's box encloses the visible one
            assert bo[0] <= x0 and bo[1] <= y0 and bo[0] + bo[2] >= x1 - 1 and bo[1] + bo[3] >= y1 - 1
            size = np.asarray(inst["naocs"]["extents"]) * inst["scale"] * 1000.0
            m = models[str(g["obj_id"])]
            assert [m["size_x"], m["size_y"], m["size_z"]] == pytest.approx(size.tolist(), rel=2e-3, abs=0.05)


def test_bop_export_parts_as_objects(dataset, samples, tmp_path):
    out = tmp_path / "bop_parts"
    counts = export_bop(dataset, out, parts=True, split="test", depth_scale=0.1)
    n_parts = sum(len(i["parts"]) for s in samples for i in s.instances)
    assert counts["gt"] == n_parts and counts["scenes"] == 1
    folder = out / "test" / "000000"
    gt_all = json.loads((folder / "scene_gt.json").read_text())
    objects = json.loads((out / "objects.json").read_text())
    for im_id, s in enumerate(samples):
        gt = gt_all[str(im_id)]
        k = 0
        for inst in s.instances:
            for p in inst["parts"]:
                T = np.asarray(p["T_cam_link"])
                assert np.allclose(np.reshape(gt[k]["cam_R_m2c"], (3, 3)), T[:3, :3], atol=1e-7)
                assert np.allclose(gt[k]["cam_t_m2c"], T[:3, 3] * 1000.0, atol=1e-4)
                assert objects[str(gt[k]["obj_id"])]["link"] == p["link"]
                mask = load_label_png(folder / "mask_visib" / f"{im_id:06d}_{k:06d}.png") > 0
                assert np.array_equal(mask, (s.instance == inst["id"]) & (s.part == p["part_id"]))
                k += 1
        # depth_scale 0.1: 0.1 mm units, so the stored values are 10x the mm.
        cam = json.loads((folder / "scene_camera.json").read_text())[str(im_id)]
        raw = load_label_png(folder / "depth" / f"{im_id:06d}.png").astype(float)
        near = np.isfinite(s.depth) & (s.depth * 1e4 <= 65535.4)
        assert cam["depth_scale"] == 0.1
        assert np.allclose(raw[near] * 0.1 / 1000.0, s.depth[near], atol=1e-6)
        assert (raw[~near] == 0).all()  # no reading, or beyond 6.5535 m


def test_exports_refuse_to_overwrite_and_leave_nothing_half_written(dataset, tmp_path):
    other = tmp_path / "notes"
    other.mkdir()
    (other / "mine.txt").write_text("keep")
    with pytest.raises(InputError, match="not empty"):
        export_coco(dataset, other)
    with pytest.raises(InputError, match="no reart-data export"):
        export_coco(dataset, other, force=True)
    assert (other / "mine.txt").read_text() == "keep"
    with pytest.raises(InputError, match="inside"):
        export_bop(dataset, dataset / "bop")
    out = tmp_path / "out"
    out.mkdir()  # an empty folder is fine
    export_coco(dataset, out)
    assert (out / MARKER).is_file()
    (out / "stale.txt").write_text("old")
    with pytest.raises(InputError, match="--force"):
        export_bop(dataset, out)
    export_bop(dataset, out, force=True)  # replaces the earlier export whole
    assert not (out / "stale.txt").exists() and not (out / "images").exists()
    assert json.loads((out / MARKER).read_text())["format"] == "bop"
    # A dataset that breaks mid-way: no output folder, no hidden partial folder left behind.
    bad = tmp_path / "bad"
    bad.mkdir()
    data = (dataset / "000000.tar").read_bytes()
    (bad / "000000.tar").write_bytes(data[: len(data) * 3 // 4])
    (bad / "manifest.json").write_text((dataset / "manifest.json").read_text())
    with pytest.raises(InputError, match="000000.tar"):
        export_coco(bad, tmp_path / "never")
    assert not (tmp_path / "never").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    with tarfile.open(dataset / "000000.tar") as tar:
        assert any(m.name.endswith(".json") for m in tar)


def test_cli_export(dataset, tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["export", "coco", str(dataset), "--out", str(out), "--parts"]) == 0
    assert "2 images" in capsys.readouterr().out
    assert (out / "annotations" / "parts.json").is_file()
    assert main(["export", "coco", str(dataset), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["export", "bop", str(dataset), "--out", str(out), "--force", "--scene-size", "1"]) == 0
    assert (out / "train" / "000001" / "scene_gt.json").is_file()


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_coco_disjoint_subsets_share_category_ids(dataset, samples, tmp_path):
    """A train and a val export made apart (disjoint samples, different categories present)."""
    from pycocotools import coco as coco_api
    assert {i["category"] for i in samples[0].instances} == {i["category"] for i in samples[1].instances}
    docs = []
    for i, name in enumerate(("train", "val")):
        sub = tmp_path / f"ds_{name}"
        from reart_data.shards import save_manifest, write_shard

        manifest = json.loads((dataset / "manifest.json").read_text())
        entry = write_shard(sub / "000000.tar", [samples[i]])
        save_manifest(sub, {"shards": [entry], "counts": {"samples": 1}, "models": manifest["models"]})
        out = tmp_path / f"coco_{name}"
        export_coco(sub, out, parts=True)
        docs.append(json.loads((out / "annotations" / "instances.json").read_text()))
        api = coco_api.COCO(str(out / "annotations" / "instances.json"))  # pycocotools reads it
        for a in api.loadAnns(api.getAnnIds()):
            assert np.array_equal(api.annToMask(a).astype(bool), samples[i].instance == a["instance_id"])
            assert api.loadCats(a["category_id"])[0]["name"] == next(
                inst["category"] for inst in samples[i].instances if inst["id"] == a["instance_id"])
    assert docs[0]["categories"] == docs[1]["categories"]
    # A fixed list from a file: its order gives the ids.
    cats = tmp_path / "cats.txt"
    cats.write_text("stapler\nbox\n")
    out = tmp_path / "coco_file"
    export_coco(dataset, out, categories=cats)
    doc = json.loads((out / "annotations" / "instances.json").read_text())
    assert [(c["id"], c["name"]) for c in doc["categories"]] == [(1, "stapler"), (2, "box")]
    cats.write_text("stapler\n")
    with pytest.raises(InputError, match="'box' is not in the category list"):
        export_coco(dataset, tmp_path / "coco_bad", categories=cats)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_coco_polygons_and_amodal_masks(dataset, samples, tmp_path):
    from pycocotools import coco as coco_api
    from pycocotools import mask as mask_api
    out = tmp_path / "poly"
    export_coco(dataset, out, polygons=True)
    api = coco_api.COCO(str(out / "annotations" / "instances.json"))
    for a in api.loadAnns(api.getAnnIds()):
        assert isinstance(a["segmentation"], list) and all(len(p) >= 6 for p in a["segmentation"])
        want = samples[a["image_id"] - 1].instance == a["instance_id"]
        got = api.annToMask(a).astype(bool)
        assert (got & want).sum() / (got | want).sum() > 0.9  # outer boundaries (holes filled), half a pixel in
    # A square's polygon runs through its boundary pixels' centres: pycocotools fills the inside.
    sq = np.zeros((30, 40), bool)
    sq[5:20, 8:30] = True
    assert mask_polygons(sq) == [[8.5, 5.5, 8.5, 19.5, 29.5, 19.5, 29.5, 5.5]]
    back = mask_api.decode(mask_api.merge(mask_api.frPyObjects(mask_polygons(sq), 30, 40))).astype(bool)
    assert not (back & ~sq).any() and back.sum() >= 0.85 * sq.sum()
    # Amodal: the full silhouettes, the visible ones kept beside them.
    out = tmp_path / "amodal"
    export_coco(dataset, out, amodal=True, parts=True)
    for name, key in (("instances", None), ("parts", "part_id")):
        doc = json.loads((out / "annotations" / f"{name}.json").read_text())
        for a in doc["annotations"]:
            s = samples[a["image_id"] - 1]
            full = s.mask_all(a["instance_id"], a.get(key) if key else None)
            assert np.array_equal(rle_decode(a["segmentation"]), full) and a["area"] == int(full.sum())
            vis = rle_decode(a["visible_segmentation"])
            assert a["visible_area"] == int(vis.sum()) and not (vis & ~full).any()
    assert any(a["visible_area"] < a["area"] for a in json.loads(
        (out / "annotations" / "instances.json").read_text())["annotations"])
