"""Rigid distractors (issue 21): scanned objects dropped with physics beside the models, labelled
as the distractor kind (masks and a pose, never joints, parts or NOCS), validated, exported as
``distractor`` or left out, the same bytes with one or two workers, bad libraries in one line.

The distractor library is built here from the real scans (``../shared/real/scans``: single-link
URDFs with a textured visual and a convex collision mesh), in the index format of
``assets/distractors/index.json`` (``reart_data.distractors``).
"""

from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from reart_data.datasets import instance_kinds
from reart_data.distractors import FORMAT, load_distractors
from reart_data.errors import InputError
from reart_data.labels import Sample
from reart_data.shards import iter_samples
from reart_data.validate import Report, Thresholds, check_sample, validate

ROOT = Path(__file__).resolve().parents[1]
# the three scans whose collision mesh is one convex piece (no decomposition: fast)
SCANS = ("black_marker", "soap", "remote_controller_1")
URDF = """<?xml version="1.0"?>
<robot name="{name}">
  <link name="base_link">
    <visual><geometry><mesh filename="textured.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision.obj"/></geometry></collision>
  </link>
</robot>
"""


def build_library(scans: Path, out: Path, names=SCANS) -> Path:
    """A distractor library (index.json + one package per scan) from the real scans."""
    out.mkdir(parents=True, exist_ok=True)
    items = []
    for name in names:
        d = out / name
        d.mkdir(exist_ok=True)
        for f in (scans / name).iterdir():
            if f.name != "model.urdf":  # theirs is not valid XML (version "0.0"): written anew
                shutil.copy(f, d / f.name)
        (d / "model.urdf").write_text(URDF.format(name=name))
        mesh = trimesh.load(d / "textured.obj", force="mesh")
        items.append({"id": name, "urdf": f"{name}/model.urdf", "diagonal_m": float(np.linalg.norm(mesh.extents)),
                      "description": f"{name} (real scan)", "source": "shared/real/scans", "license": "CC BY 4.0"})
    index = out / "index.json"
    index.write_text(json.dumps({"format": FORMAT, "distractors": items}))
    return index


def job_yaml(tmp: Path, library: Path | str, **over) -> Path:
    cfg = {
        "seed": 3, "images": 4, "shard_size": 2,
        "models": {"library": str(ROOT / "assets" / "models"), "split": "all"},
        "backgrounds": {"library": str(ROOT / "assets" / "backgrounds")},
        "placement": {"objects_per_image": [1, 2], "images_per_arrangement": 2},
        "distractors": {"library": str(library), "count": [2, 3]},
        "noise": {"enabled": False}, "textures": {"probability": 0.0},
    }
    cfg.update(over)
    path = tmp / "job.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _bytes(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.glob("*.tar"))} | {
        "manifest.json": (out / "manifest.json").read_bytes()}


@pytest.fixture(scope="module")
def library(real_data, tmp_path_factory) -> Path:
    return build_library(real_data / "scans", tmp_path_factory.mktemp("distractors"))


@pytest.fixture(scope="module")
def dataset(library, tmp_path_factory):
    from samert.config import load_config
    from samert.job import generate

    tmp = tmp_path_factory.mktemp("djob")
    cfg = load_config(job_yaml(tmp, library))
    out = tmp / "one_worker"
    generate(cfg, out, workers=1, progress=False)
    return cfg, out, list(iter_samples(out))


# ------------------------------------------------------------------------------- the library

def test_library_reads_the_index_or_its_folder(library):
    by_file, by_folder = load_distractors(library), load_distractors(library.parent)
    assert by_file == by_folder and [e.id for e in by_file] == sorted(SCANS)
    for e in by_file:
        assert e.urdf.is_file() and 0.05 < e.diagonal_m < 0.3


def _error(fn) -> str:
    with pytest.raises(InputError) as e:
        fn()
    msg = str(e.value)
    assert "\n" not in msg, msg
    return msg


def test_a_bad_distractor_library_is_refused_in_one_line(library, tmp_path):
    from samert.config import load_config

    assert "does not exist" in _error(lambda: load_config(job_yaml(tmp_path, tmp_path / "nothing.json")))
    bad = tmp_path / "bad"
    shutil.copytree(library.parent, bad)
    index = bad / "index.json"
    doc = json.loads(index.read_text())

    def refused(d: dict) -> str:
        index.write_text(json.dumps(d))
        msg = _error(lambda: load_config(job_yaml(tmp_path, index)))
        assert str(index) in msg, msg
        return msg

    assert "not a distractor index" in refused({**doc, "format": "reart.assets.models/1"})
    assert "'distractors' must be a non-empty list" in refused({**doc, "distractors": []})
    no_size = copy.deepcopy(doc)
    del no_size["distractors"][0]["diagonal_m"]
    assert "has no diagonal_m" in refused(no_size)
    outside = copy.deepcopy(doc)
    outside["distractors"][0]["urdf"] = "../../elsewhere/model.urdf"
    assert "leaves the library folder" in refused(outside)
    # a distractor with a joint (two links): refused, naming the joint
    urdf = bad / SCANS[0] / "model.urdf"
    urdf.write_text(urdf.read_text().replace("</robot>", """  <link name="cap"><visual><geometry>
    <box size="0.01 0.01 0.01"/></geometry></visual></link>
  <joint name="cap_hinge" type="revolute"><parent link="base_link"/><child link="cap"/>
    <axis xyz="0 0 1"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>
</robot>"""))
    msg = refused(doc)
    assert f"distractor {SCANS[0]}: its URDF has joints (cap_hinge)" in msg


def test_an_old_config_is_unchanged(tmp_path):
    """No distractors section: none in the config's dict (manifest, digest) and off."""
    from samert.config import DEFAULT_YAML, JobConfig

    cfg = JobConfig()
    assert "distractors" not in cfg.to_dict() and not cfg.has_distractors
    assert JobConfig.from_dict(cfg.to_dict()).to_dict() == cfg.to_dict()
    assert "distractors" in yaml.safe_load(DEFAULT_YAML)
    on = JobConfig.from_dict({"distractors": {"library": "x.json", "count": [1, 2]}})
    assert on.has_distractors and on.to_dict()["distractors"]["count"] == [1, 2]
    with pytest.raises(InputError, match="'distractors.count'"):
        JobConfig.from_dict({"distractors": {"count": [3, 1]}})


# ------------------------------------------------------------------------------- a job

def _visual(library: Path) -> dict[str, np.ndarray]:
    """Each distractor's visual mesh vertices (URDF units)."""
    return {e.id: np.asarray(trimesh.load(e.urdf.parent / "textured.obj", force="mesh").vertices)
            for e in load_distractors(library)}


def test_distractors_are_labelled_as_their_own_kind(dataset, library):
    cfg, out, samples = dataset
    report = validate(out)
    assert report.ok, report.failures[:3]
    verts = _visual(library)
    n = 0
    for s in samples:
        assert s.labels["schema"] == "reart-data/sample/4"
        inst_ids = {i["id"] for i in s.instances}
        plane_n, plane_d = np.asarray(s.labels["desk_plane"]["normal"]), s.labels["desk_plane"]["offset"]
        for d in s.distractors:
            n += 1
            assert d["kind"] == "distractor" and d["id"] not in inst_ids
            assert not {"parts", "joints", "category", "naocs", "nocs"} & set(d), d.keys()
            assert d["model_id"] in verts and s.kind(d["id"]) == "distractor"
            m = s.instance == d["id"]
            assert m.sum() == d["pixels_visible"] > 0             # a non-empty visible mask
            assert s.mask_all(d["id"]).sum() == d["pixels_all"] >= d["pixels_visible"]
            assert not np.isfinite(s.nocs[m]).any()                 # no NOCS on its pixels
            assert not s.part[m].any()                              # no part ids either
            # at rest on the desk: its lowest visual point within a few mm of the plane (the
            # pose is the one read back from the physics after settling)
            T = np.asarray(d["T_cam_model"])
            p = verts[d["model_id"]] * d["scale"] @ T[:3, :3].T + T[:3, 3]
            height = p @ plane_n + plane_d
            assert -0.5e-3 < height.min() < 3e-3, (s.key, d["model_id"], height.min())
        for i in s.instances:                                      # articulated ones keep their NOCS
            assert i["parts"] and s.kind(i["id"]) == "articulated"
        kinds = instance_kinds(s.labels)                           # every id of the map has one kind
        assert set(np.unique(s.instance).tolist()) - {0} == set(kinds)
        assert sorted(k for k, v in kinds.items() if v == "distractor") == [d["id"] for d in s.distractors]
    assert n >= len(samples) and report.distractors == n  # 2-3 drawn per image: most stay
    manifest = load_json(out / "manifest.json")
    assert manifest["config"]["distractors"]["library"] == str(library) and manifest["counts"]["distractors"] == n


def load_json(path: Path) -> dict:
    return json.loads(path.read_text())


def test_validate_fails_a_distractor_with_nocs_or_joints(dataset):
    _, _, samples = dataset
    s = next(s for s in samples if s.distractors)
    d = s.distractors[0]

    def failures(sample: Sample) -> list[str]:
        report = Report()
        check_sample(sample, report, Thresholds(), "test")
        return report.failures

    assert failures(s) == []
    nocs = s.nocs.copy()
    nocs[s.instance == d["id"]] = 0.5
    assert any("hold NOCS values" in f for f in failures(Sample(s.key, s.rgb, s.depth, s.instance, s.part, nocs,
                                                                s.labels)))
    labels = copy.deepcopy(s.labels)
    labels["distractors"][0]["joints"] = []
    assert any("carries joints" in f for f in failures(Sample(s.key, s.rgb, s.depth, s.instance, s.part, s.nocs,
                                                              labels)))
    labels = copy.deepcopy(s.labels)
    del labels["distractors"]  # its pixels then have no label
    assert any("have no label" in f for f in failures(Sample(s.key, s.rgb, s.depth, s.instance, s.part, s.nocs,
                                                             labels)))


def test_two_workers_give_the_same_bytes_with_distractors(dataset, tmp_path):
    from samert.job import generate

    cfg, out, _ = dataset
    out2 = tmp_path / "two"
    generate(cfg, out2, workers=2, progress=False)
    assert _bytes(out2) == _bytes(out)


def test_training_crops_ignore_distractors(dataset):
    """reartnocs never takes a distractor as a target; in a crop its points are background."""
    from reartnocs.data import CropParams, crop_cloud, instance_samples, part_table

    _, _, samples = dataset
    rng = np.random.default_rng(0)
    params = CropParams(num_points=4096)
    on_distractors = 0
    for s in samples:
        dis = [d["id"] for d in s.distractors]
        assert {inst["id"] for inst, _ in instance_samples(s, params, rng)} <= {i["id"] for i in s.instances}
        for inst in s.instances:   # a box over the instance and every distractor: they are in the crop
            boxes = [inst["bbox_visible"]] + [d["bbox_visible"] for d in s.distractors]
            box = [min(b[0] for b in boxes), min(b[1] for b in boxes), max(b[2] for b in boxes),
                   max(b[3] for b in boxes)]
            cloud = crop_cloud(s, box, inst["id"], params, rng, part_table(inst, params.max_parts))
            if cloud is None:
                continue
            U, V = cloud["pixels"][:, 0], cloud["pixels"][:, 1]
            on = np.isin(s.instance[V, U], dis)
            assert not cloud["seg"][on].any() and not cloud["nocs"][on].any()
            assert cloud["seg"][s.instance[V, U] == inst["id"]].all()      # its own points are its parts
            on_distractors += int(on.sum())
    assert on_distractors > 100


# ------------------------------------------------------------------------------- exports

def test_coco_names_distractors_and_leaves_them_out_on_request(dataset, tmp_path):
    from reart_data.exports.coco import export_coco

    _, out, samples = dataset
    visible = sum(d["pixels_visible"] > 0 for s in samples for d in s.distractors)
    from reart_data.cli import main

    export_coco(out, tmp_path / "with")
    assert main(["export", "coco", str(out), "--out", str(tmp_path / "without"), "--no-distractors"]) == 0
    doc = load_json(tmp_path / "with" / "annotations" / "instances.json")
    cats = {c["id"]: c for c in doc["categories"]}
    dis_cat = [c for c in cats.values() if c["name"] == "distractor"]
    assert len(dis_cat) == 1 and dis_cat[0]["supercategory"] == "distractor"
    assert all(c["supercategory"] == "articulated" for c in cats.values() if c["name"] != "distractor")
    dis = [a for a in doc["annotations"] if a.get("kind") == "distractor"]
    assert len(dis) == visible > 0
    assert all(a["category_id"] == dis_cat[0]["id"] for a in dis)
    assert all(cats[a["category_id"]]["name"] != "distractor" for a in doc["annotations"] if a not in dis)
    without = load_json(tmp_path / "without" / "annotations" / "instances.json")
    assert "distractor" not in {c["name"] for c in without["categories"]}
    assert not any(a.get("kind") for a in without["annotations"])
    strip = [{k: v for k, v in a.items() if k != "id"} for a in doc["annotations"] if a not in dis]
    assert strip == [{k: v for k, v in a.items() if k != "id"} for a in without["annotations"]]


def test_bop_names_distractors_and_leaves_them_out_on_request(dataset, tmp_path):
    from reart_data.exports.bop import export_bop

    _, out, samples = dataset
    n_dis = sum(len(s.distractors) for s in samples)
    n_inst = sum(len(s.instances) for s in samples)
    with_counts = export_bop(out, tmp_path / "with")
    without_counts = export_bop(out, tmp_path / "without", include_distractors=False)
    assert with_counts["distractors"] == n_dis and "distractors" not in without_counts
    assert with_counts["gt"] == n_inst + n_dis and without_counts["gt"] == n_inst
    objects = load_json(tmp_path / "with" / "objects.json")
    kinds = {int(k): o.get("kind") for k, o in objects.items()}
    assert {o["model_id"] for o in objects.values() if o.get("kind") == "distractor"} == {
        d["model_id"] for s in samples for d in s.distractors}
    for oid, kind in kinds.items():  # the part slot 99 is the distractors'
        assert (oid // 10**5 % 100 == 99) == (kind == "distractor")
    assert not any(o.get("kind") for o in load_json(tmp_path / "without" / "objects.json").values())
    reart = load_json(tmp_path / "with" / "train" / "000000" / "scene_gt_reart.json")
    gt = load_json(tmp_path / "with" / "train" / "000000" / "scene_gt.json")
    for im, rows in reart.items():
        for row, g in zip(rows, gt[im], strict=True):
            assert (row.get("kind") == "distractor") == (kinds[g["obj_id"]] == "distractor")
    # a distractor's PLY drawn at its gt pose lies where the label's pose puts the scan
    s = samples[0]
    d = s.distractors[0]
    row = next(i for i, r in enumerate(reart["0"]) if r["instance_id"] == d["id"])
    ply = trimesh.load(tmp_path / "with" / "models" / f"obj_{gt['0'][row]['obj_id']:06d}.ply")
    R = np.asarray(gt["0"][row]["cam_R_m2c"]).reshape(3, 3)
    t = np.asarray(gt["0"][row]["cam_t_m2c"])
    T = np.asarray(d["T_cam_model"])
    assert np.allclose(R, T[:3, :3], atol=1e-6) and np.allclose(t, T[:3, 3] * 1000, atol=1e-3)
    assert abs(np.linalg.norm(ply.extents) - d["size_m"] * 1000) < 0.1



def test_the_demo_sheet_shows_the_most_models(dataset):
    """``samert demo``'s contact sheet takes the samples that together show the most different
    models and distractors (greedy, deterministic): at least as many as the first samples did."""
    from reart_data.shards import iter_labels
    from samert.cli import showcase

    _, out, _ = dataset
    labels = dict(iter_labels(out))

    def shown(keys) -> set[str]:
        return {m for k in keys for m in [i["model_id"] for i in labels[k]["instances"]]
                + ["D:" + d["model_id"] for d in labels[k].get("distractors", [])]}

    keys = showcase(out, 2)
    assert len(keys) == 2 and keys <= set(labels)
    assert max(len(shown({k})) for k in keys) == max(len(shown({k})) for k in labels)
    assert len(shown(keys)) >= len(shown(sorted(labels)[:2]))
    assert any(k.startswith("D:") for k in shown(keys))  # the clutter is on the sheet
    assert showcase(out, 2) == keys
