"""ReArtNOCS: crops and labels, PointNet++ ops, loss, pose recovery and refinement, train/eval CLI.

Data: real articulated models on a real desk (``samert.toy_data``, no physics), rendered
once per module into a temporary dataset with the depth sensor model off.
"""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
import torch

from reart_data.metrics import rotation_error_deg
from reartnocs.data import CropParams, eval_instances
from reartnocs.pose import (
    JointConstraint,
    PartFit,
    Similarity,
    constraint_violation,
    estimate_parts,
    pose_errors,
    ransac_similarity,
    refine_kinematic,
    umeyama,
)

log = logging.getLogger(__name__)

MODELS = ["stapler_103299", "storagefurniture_46236", "laptop_10040", "eyeglasses_101287", "box_100676"]


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """One torch thread: on a shared 2-core machine two threads are many times slower."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def toy(real_data, tmp_path_factory):
    """10 samples (2 shards) of 1-2 instances, depth noise off, no shadows (fast)."""
    from samert.toy_data import make_dataset

    out = tmp_path_factory.mktemp("toy") / "ds"
    return make_dataset(out, real_data, samples=10, seed=5, models=MODELS, unseen=["laptop_10040"],
                        per_image=(1, 2), sensor_noise=False, shadows=False, shard_size=5, frames=[0, 3, 6])


def gt_pose(c: dict, k: int) -> Similarity:
    return Similarity(c["gt_R"][k].astype(float), c["gt_t"][k].astype(float), float(c["gt_s"][k]))


# ------------------------------------------------------------------------------ data / labels


def test_crop_labels_are_consistent_with_the_poses(toy):
    """Per-point labels: NOCS maps onto the camera points by the part pose; the joint votes lie
    on the labelled joint axis line; the per-part axis is the labelled camera axis."""
    n_rev = n_pri = 0
    for sample, inst, c in eval_instances([toy], CropParams(num_points=2048)):
        assert c["xyz"].shape == (2048, 3) and c["feat"].shape == (2048, 6)
        assert np.abs(np.linalg.norm(c["feat"][:, :3], axis=1)).max() <= 1.0 + 1e-5
        joints = {j["child"]: j for j in inst["joints"]}
        links = {p["part_id"]: p["link"] for p in inst["parts"]}
        for k in np.unique(c["seg"][c["seg"] > 0]):
            m = c["seg"] == k
            pose = gt_pose(c, k)
            err = np.linalg.norm(pose.apply(c["nocs"][m]) - c["xyz"][m], axis=1)
            assert np.median(err) < 0.0015, (sample.key, k, np.median(err))
            j = joints.get(links[k])
            jt = int(c["part_jtype"][k])
            assert jt == {None: 0, "fixed": 0, "prismatic": 1, "revolute": 2, "continuous": 2}[
                None if j is None else j["type"]]
            assert (c["jtype"][m] == jt).all()
            if jt == 0:
                assert not c["axis"][m].any() and not c["loc"][m].any()
                continue
            axis_cam = pose.R @ c["part_axis"][k]
            assert np.allclose(axis_cam, np.asarray(j["axis_cam"]) / np.linalg.norm(j["axis_cam"]), atol=1e-4)
            if jt == 2:
                n_rev += 1
                votes = pose.apply(c["nocs"][m] + c["loc"][m])
                d = votes - np.asarray(j["origin_cam"])
                off = np.linalg.norm(d - (d @ axis_cam)[:, None] * axis_cam, axis=1)
                assert off.max() < 1e-3, off.max()
            else:
                n_pri += 1
                assert not c["loc"][m].any()
        # the parent table follows the kinematic tree (stapler: a chain of three parts)
        if inst["model_id"] == "stapler_103299":
            assert list(c["part_parent"][1:4]) == [0, 1, 2]
    assert n_rev > 0 and n_pri > 0


def test_desk_frame_puts_the_desk_flat_and_the_objects_upright(toy):
    """frame="desk": the input cloud is the camera cloud turned so that the labels' desk plane is
    z = const (up = +z) and every upright model's z axis is +z; frame="camera" leaves it as is."""
    from reartnocs.data import input_rotation

    n_desk = 0
    for params in (CropParams(num_points=2048, frame="desk"), CropParams(num_points=2048)):
        for sample, inst, c in eval_instances([toy], params):
            R = c["R_in"].astype(float)
            assert np.allclose(R @ R.T, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0.999
            p = (c["xyz"] - c["center"]) @ R.T / c["radius"]
            assert np.abs(p - c["feat"][:, :3]).max() < 1e-5
            if params.frame == "camera":
                assert np.allclose(R, np.eye(3))
                continue
            n = np.asarray(sample.labels["desk_plane"]["normal"])
            assert np.allclose(R[2], n / np.linalg.norm(n), atol=1e-6)       # up = the desk normal
            ex = np.array([1.0, 0.0, 0.0]) - n[0] * n / (n @ n)
            assert np.allclose(R[0], ex / np.linalg.norm(ex), atol=1e-6)     # x = camera x on the desk
            up = R @ np.asarray(inst["T_cam_model"])[:3, 2]                  # the model's z, upright
            assert np.degrees(np.arccos(np.clip(up[2], -1, 1))) < 10.0
            n_desk += 1
    assert n_desk > 0
    flipped = {"desk_plane": {"normal": [0.0, 0.6, 0.8], "offset": -1.0}}  # normal given pointing down
    assert np.allclose(input_rotation(flipped, "desk")[2], [0.0, -0.6, -0.8])
    with pytest.raises(ValueError, match="desk_plane"):
        input_rotation({"key": "x"}, "desk")


@pytest.mark.filterwarnings("ignore:This DataLoader will create")
def test_shard_dataset_workers_see_every_instance_once_and_shuffle(toy):
    from torch.utils.data import DataLoader

    from reartnocs.data import ShardInstances, count_instances, dataset_shards

    shards = dataset_shards([toy])
    assert len(shards) == 2
    params = CropParams(num_points=64)
    n = count_instances(shards, params.max_parts)

    def keys(workers: int, seed: int, shuffle: bool = True) -> list:
        ds = ShardInstances(shards, params, seed=seed, buffer=4, shuffle=shuffle)
        dl = DataLoader(ds, batch_size=None, num_workers=workers)
        return [(d["key"], d["instance_id"], d["model_id"]) for d in dl]

    plain = keys(0, 0, shuffle=False)
    assert len(plain) == n > 0
    two = keys(2, 0)
    assert sorted(two) == sorted(plain)                # every instance once, across both workers
    assert keys(2, 0) == two                           # deterministic for a seed
    assert keys(2, 1) != two                           # another seed, another order
    three = keys(3, 0)                                 # more workers than shards: split by sample
    assert sorted(three) == sorted(plain)
    held = ShardInstances(shards, params, exclude={"laptop_10040"}, buffer=2)
    assert all(d["model_id"] != "laptop_10040" for d in held)


# ----------------------------------------------------------------------------------- PointNet++


def brute_fps(x: np.ndarray, n: int) -> list[int]:
    idx = [0]
    d = np.full(len(x), np.inf)
    for _ in range(n - 1):
        d = np.minimum(d, ((x - x[idx[-1]]) ** 2).sum(1))
        idx.append(int(np.argmax(d)))
    return idx


def brute_ball(x: np.ndarray, c: np.ndarray, r: float, k: int) -> list[list[int]]:
    out = []
    for ci in c:
        inside = [i for i in range(len(x)) if ((x[i] - ci) ** 2).sum() < r * r][:k]
        if not inside:
            inside = [int(np.argmin(((x - ci) ** 2).sum(1)))]
        out.append(inside + [inside[0]] * (k - len(inside)))
    return out


def test_fps_and_ball_query_match_brute_force():
    from reartnocs.pointnet2 import ball_query, farthest_point_sample

    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (3, 60, 3))
    t = torch.from_numpy(x).float()
    fps = farthest_point_sample(t, 17)
    for b in range(3):
        assert fps[b].tolist() == brute_fps(x[b].astype(np.float32), 17)
    centers = torch.from_numpy(rng.uniform(-1.2, 1.2, (3, 11, 3))).float()
    for r, k in [(0.3, 5), (0.6, 8), (2.0, 70), (0.05, 4)]:
        got = ball_query(r, k, t, centers)
        assert got.shape == (3, 11, k)
        for b in range(3):
            assert got[b].tolist() == brute_ball(x[b].astype(np.float32), centers[b].numpy(), r, k), (r, k)


def tiny_config():
    from reartnocs.model import ModelConfig

    return ModelConfig(max_parts=8, width=0.25, npoints=[64, 16, 8], radii=[0.2, 0.4, 0.8],
                       nsamples=[16, 16, 8], head_channels=32)


def test_shapes_and_the_loss_decreases_on_a_tiny_batch(toy):
    from reartnocs.loss import reart_loss, soft_iou
    from reartnocs.model import ReArtNOCS

    torch.manual_seed(0)
    items = [c for _, _, c in eval_instances([toy], CropParams(num_points=256))][:4]
    keys = ("feat", "seg", "nocs", "jtype", "axis", "loc")
    batch = {k: torch.from_numpy(np.stack([c[k] for c in items])) for k in keys}
    model = ReArtNOCS(tiny_config())
    out = model(batch["feat"])
    B, M, K1 = len(items), 256, 9
    assert out["seg"].shape == (B, K1, M) and out["nocs"].shape == (B, 3 * K1, M)
    assert out["jtype"].shape == (B, 3, M) and out["joint"].shape == (B, 6 * K1, M)
    nocs = out["nocs"].detach()
    assert float(nocs.min()) >= 0 and float(nocs.max()) <= 1
    # the soft IoU of a one-hot prediction is 1 for the right class and 0 for a wrong one
    onehot = torch.nn.functional.one_hot(torch.tensor([[0, 2]]), 3).permute(0, 2, 1).float()
    assert soft_iou(onehot, torch.tensor([[0, 2]])).tolist() == [[1.0, 1.0]]
    assert soft_iou(onehot, torch.tensor([[1, 0]])).tolist() == [[0.0, 0.0]]
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    losses = []
    for _ in range(8):
        total, terms = reart_loss(model(batch["feat"]), batch)
        opt.zero_grad()
        total.backward()
        opt.step()
        losses.append(float(total.detach()))
    log.info("tiny-batch loss: %s", [round(v, 3) for v in losses])
    assert set(terms) == {"seg", "nocs", "loc", "axis", "type"}
    assert losses[-1] < 0.85 * losses[0], losses


def test_mirror_loss_accepts_the_mirror_image_of_an_instance_and_nothing_else(toy):
    """mirror=True: a prediction equal to the mirrored labels (NPCS y -> 1 - y, axes and votes
    y -> -y) costs nothing; one mirrored in x still costs; mirror=False charges the mirror."""
    from reartnocs.data import mirror_axes, mirror_nocs, mirror_vectors
    from reartnocs.loss import reart_loss

    items = [c for _, _, c in eval_instances([toy], CropParams(num_points=256))][:4]
    batch = {k: torch.from_numpy(np.stack([c[k] for c in items])) for k in ("seg", "nocs", "jtype", "axis", "loc")}
    K1 = 9

    def out_for(nocs: np.ndarray, loc: np.ndarray, axis: np.ndarray) -> dict:
        rep = lambda a: torch.from_numpy(a).permute(0, 2, 1).repeat(1, K1, 1)  # noqa: E731  every class
        seg = torch.nn.functional.one_hot(batch["seg"], K1).permute(0, 2, 1).float() * 50
        return {"seg": seg, "nocs": rep(nocs), "joint": torch.cat([rep(loc), rep(axis)], 1),
                "jtype": torch.nn.functional.one_hot(batch["jtype"], 3).permute(0, 2, 1).float() * 50}

    n, lo, ax = (batch[k].numpy() for k in ("nocs", "loc", "axis"))
    mirrored = out_for(mirror_nocs(n), mirror_vectors(lo), mirror_axes(ax, batch["jtype"].numpy()))
    _, t = reart_loss(mirrored, batch, mirror=True)
    assert t["nocs"] < 1e-6 and t["loc"] < 1e-6 and t["axis"] < 1e-6, t
    _, t = reart_loss(out_for(n, lo, ax), batch, mirror=True)
    assert t["nocs"] < 1e-6 and t["loc"] < 1e-6, t
    _, t = reart_loss(mirrored, batch, mirror=False)
    assert t["nocs"] > 0.05, t
    xm = n.copy()
    xm[..., 0] = 1 - xm[..., 0]
    _, t = reart_loss(out_for(xm, lo, ax), batch, mirror=True)
    assert t["nocs"] > 0.05, t


def test_type_cross_entropy_keeps_a_gradient_where_the_soft_iou_has_none():
    """A joint type predicted wrong with a saturated softmax: the paper's 1 - IoU term is 1 with a
    vanishing gradient on the logits; ``type_ce`` adds a term whose gradient is ~1."""
    from reartnocs.loss import reart_loss

    B, M, K1 = 1, 8, 9
    batch = {"seg": torch.ones(B, M, dtype=torch.long), "nocs": torch.zeros(B, M, 3), "loc": torch.zeros(B, M, 3),
             "axis": torch.zeros(B, M, 3), "jtype": torch.ones(B, M, dtype=torch.long)}   # prismatic
    grads = {}
    for ce in (False, True):
        jt = torch.tensor([30.0, -30.0, -30.0]).view(1, 3, 1).repeat(B, 1, M).requires_grad_()  # sure: fixed
        out = {"seg": torch.zeros(B, K1, M), "nocs": torch.zeros(B, 3 * K1, M), "joint": torch.zeros(B, 6 * K1, M),
               "jtype": jt}
        total, terms = reart_loss(out, batch, weights=(0, 0, 0, 0, 1), type_ce=ce)
        total.backward()
        grads[ce] = float(jt.grad.abs().max())
        assert terms["type"] == pytest.approx(61.0 if ce else 1.0, rel=1e-3)
    assert grads[False] < 1e-20 < 0.1 < grads[True]


# ----------------------------------------------------------------------------------------- poses


def test_umeyama_and_ransac_recover_a_similarity():
    rng = np.random.default_rng(1)
    R = Similarity(np.linalg.qr(rng.normal(size=(3, 3)))[0], rng.normal(size=3), 0.3)
    if np.linalg.det(R.R) < 0:
        R.R[:, 0] *= -1
    p = rng.uniform(0, 1, (200, 3))
    q = R.apply(p)
    est = umeyama(p, q)
    assert np.allclose(est.R, R.R, atol=1e-9) and np.isclose(est.s, 0.3) and np.allclose(est.t, R.t)
    q[:60] += rng.normal(0, 0.2, (60, 3))          # 30 % gross outliers
    est, inl = ransac_similarity(p, q, threshold_m=0.01, rng=0)
    r, t, s = pose_errors(est, R)
    assert r < 1e-4 and t < 1e-9 and inl[60:].all() and inl[:60].mean() < 0.1


@pytest.mark.parametrize("mirrored", [False, True])
def test_pose_from_ground_truth_nocs_recovers_every_part(toy, mirrored):
    """GT segmentation + GT NOCS + rendered depth (sensor model off): every part within 1 deg / 5 mm;
    also from the mirror image of the labels with ``mirror=True`` (the handedness-free network)."""
    from reartnocs.data import mirror_axes, mirror_nocs, mirror_vectors

    worst_r = worst_t = 0.0
    n = 0
    for _, inst, c in eval_instances([toy], CropParams(num_points=4096)):
        parents = {k: int(p) for k, p in enumerate(c["part_parent"]) if p}
        jprob = np.eye(3)[c["jtype"]]
        nocs, axis, loc = (c[k].astype(float) for k in ("nocs", "axis", "loc"))
        if mirrored:
            nocs, axis, loc = mirror_nocs(nocs), mirror_axes(axis, c["jtype"]), mirror_vectors(loc)
        est = estimate_parts(c["xyz"].astype(float), c["seg"], nocs, jprob, axis, loc, parents=parents,
                             mirror=mirrored)
        visible = [int(k) for k in np.unique(c["seg"]) if k > 0 and (c["seg"] == k).sum() >= 16]
        assert set(visible) <= set(est)
        for k in visible:
            r, t, _ = pose_errors(est[k].pose, gt_pose(c, k))
            worst_r, worst_t = max(worst_r, r), max(worst_t, t)
            n += 1
            assert r < 1.0 and t < 0.005, (inst["model_id"], k, r, t)
            if c["part_jtype"][k] > 0 and parents.get(k):
                link = {p["part_id"]: p["link"] for p in inst["parts"]}[k]
                j = {j["child"]: j for j in inst["joints"]}[link]
                a = np.asarray(j["axis_cam"]) / np.linalg.norm(j["axis_cam"])
                assert np.degrees(np.arccos(np.clip(est[k].axis_cam @ a, -1, 1))) < 1.0
    log.info("GT-NOCS pose recovery over %d parts: worst %.3f deg, %.2f mm", n, worst_r, 1000 * worst_t)
    assert n >= 10


def test_kinematic_refinement_improves_a_perturbed_start(toy):
    """Noisy NOCS (2 % of the part size) and a start 6 deg / 1 cm off: the joint-constrained least
    squares lands nearer the truth than the start, and no worse than refining each part alone,
    with the constraints met."""
    rng = np.random.default_rng(7)
    start_r, free_r, kin_r, start_t, kin_t, viol_start, viol_kin = [], [], [], [], [], [], []
    for _, _, c in eval_instances([toy], CropParams(num_points=2048)):
        parents = {k: int(p) for k, p in enumerate(c["part_parent"]) if p}
        fits, gts = {}, {}
        for k in np.unique(c["seg"]):
            m = c["seg"] == k
            if k == 0 or m.sum() < 30:
                continue
            gt = gt_pose(c, k)
            noisy = c["nocs"][m] + rng.normal(0, 0.02, (m.sum(), 3))
            axis = rng.normal(size=3)
            angle = np.radians(6.0)
            from scipy.spatial.transform import Rotation

            dR = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
            start = Similarity(dR @ gt.R, gt.t + rng.normal(0, 0.01 / np.sqrt(3), 3), gt.s)
            fits[int(k)] = PartFit(noisy, c["xyz"][m].astype(float), start)
            gts[int(k)] = gt
        joints = [JointConstraint(parents[k], k, "revolute" if c["part_jtype"][k] == 2 else "prismatic",
                                  c["part_axis"][k].astype(float))
                  for k in fits if parents.get(k) in fits and c["part_jtype"][k] > 0]
        if not joints:
            continue
        free = refine_kinematic(fits, [])
        kin = refine_kinematic(fits, joints)
        viol_start.append(np.mean(constraint_violation({k: f.pose for k, f in fits.items()}, joints)))
        viol_kin.append(np.mean(constraint_violation(kin, joints)))
        for k in fits:
            start_r.append(pose_errors(fits[k].pose, gts[k])[0])
            start_t.append(pose_errors(fits[k].pose, gts[k])[1])
            free_r.append(pose_errors(free[k], gts[k])[0])
            kin_r.append(pose_errors(kin[k], gts[k])[0])
            kin_t.append(pose_errors(kin[k], gts[k])[1])
    log.info("rotation error deg: start %.2f, per part %.2f, kinematic %.2f; translation mm: start %.1f, "
             "kinematic %.1f; constraint violation deg: start %.2f, kinematic %.3f (%d parts)",
             np.mean(start_r), np.mean(free_r), np.mean(kin_r), 1000 * np.mean(start_t),
             1000 * np.mean(kin_t), np.mean(viol_start), np.mean(viol_kin), len(kin_r))
    assert len(kin_r) >= 6
    assert np.mean(kin_r) < 0.5 * np.mean(start_r)
    assert np.mean(kin_t) < 0.5 * np.mean(start_t)
    assert np.mean(kin_r) <= np.mean(free_r) + 1e-6
    assert np.mean(viol_kin) < 0.1 * np.mean(viol_start)


def test_rest_tally_finds_the_axis_the_models_stand_on(toy):
    """The toy models stand on the desk (z up, any yaw): every category's resting axis is NPCS +z
    in every crop; a category upright in only half its crops gets none."""
    from scipy.spatial.transform import Rotation

    from reartnocs.train import RestTally

    tally = RestTally()
    n = 0
    for _, inst, c in eval_instances([toy], CropParams()):
        tally.add([inst["category"]], *(np.asarray(c[k])[None] for k in ("up", "gt_R", "part_parent", "part_valid")))
        tilted = Rotation.from_rotvec([np.radians(30) * (n % 2), 0, 0]).as_matrix()
        tally.add(["leaning"], c["up"][None], (c["gt_R"] @ tilted)[None], c["part_parent"][None],
                  c["part_valid"][None])
        n += 1
    res = tally.result()
    assert n >= 10 and res["leaning"]["axis"] is None and res["leaning"]["share"] == pytest.approx(0.5, abs=0.1)
    for cat, r in res.items():
        if cat != "leaning":
            assert r["axis"] == [0.0, 0.0, 1.0] and r["share"] == 1.0, (cat, r)


def test_resting_root_is_kept_upright_against_tilted_nocs(toy):
    """Ground-truth labels with the NOCS turned 8 deg about the NPCS x axis, plus noise (2 % of the
    part's size): a network unsure of the tilt; no joints, so the resting constraint acts alone.
    Each root part (which stands upright) is tilted by about the 8 deg without the resting
    constraint and by under 0.5 deg with it; a wrong resting axis (x: the object would lie on its
    side) contradicts the points, is dropped, and gives the poses without it."""
    from scipy.spatial.transform import Rotation

    tilt = Rotation.from_rotvec([np.radians(8.0), 0, 0]).as_matrix()
    rng = np.random.default_rng(3)

    def tilt_deg(pose: Similarity, up: np.ndarray) -> float:   # NPCS z from the desk normal
        return float(np.degrees(np.arccos(np.clip((pose.R.T @ up)[2], -1, 1))))

    free_t, rest_t = [], []
    for _, inst, c in eval_instances([toy], CropParams(num_points=2048)):
        parents = {k: 0 for k in range(1, len(c["part_valid"]))}
        root = next(k for k in range(1, len(c["part_valid"])) if c["part_valid"][k] and not c["part_parent"][k])
        if (c["seg"] == root).sum() < 100:
            continue
        assert tilt_deg(gt_pose(c, root), c["up"]) < 0.1   # the toy models stand upright
        nocs = (c["nocs"] - 0.5) @ tilt.T + 0.5 + rng.normal(0, 0.02, c["nocs"].shape)
        nocs = np.where(c["seg"][:, None] > 0, nocs, 0.0)
        args = (c["xyz"].astype(float), c["seg"], nocs, np.eye(3)[c["jtype"]], c["axis"].astype(float),
                c["loc"].astype(float))
        free = estimate_parts(*args, parents=parents)
        rest = estimate_parts(*args, parents=parents, up=c["up"].astype(float), rest_axis=np.array([0.0, 0, 1]))
        side = estimate_parts(*args, parents=parents, up=c["up"].astype(float), rest_axis=np.array([1.0, 0, 0]))
        assert np.allclose(side[root].pose.R, free[root].pose.R, atol=1e-9), inst["model_id"]
        free_t.append(tilt_deg(free[root].pose, c["up"]))
        rest_t.append(tilt_deg(rest[root].pose, c["up"]))
    log.info("root tilt deg with the NOCS tilted 8 deg: free %s, resting %s", np.round(free_t, 2), np.round(rest_t, 2))
    assert len(rest_t) >= 8
    assert min(free_t) > 5.0 and max(rest_t) < 0.5


def _side_error_deg(c: dict, k: int) -> float:
    """How far part ``k``'s NPCS side axes turn from the crop's ``edge`` about the desk normal,
    modulo 90 deg (the root stands on NPCS z)."""
    side = c["gt_R"][k].astype(float)[:, 0]
    e, up = c["edge"].astype(float), c["up"].astype(float)
    phi = np.arctan2(up @ np.cross(e, side), e @ side)
    return abs(float(np.degrees((phi + np.pi / 4) % (np.pi / 2) - np.pi / 4)))


def test_edges_follow_the_side_faces_of_box_like_models(toy):
    """The crops' ``edge`` (the vertical faces seen, data.edge_yaw) lies along the sides of the
    box-like models' bodies (the storage furniture, the box: NPCS x or y, modulo 90 deg) within
    3 deg."""
    errs = []
    for _, inst, c in eval_instances([toy], CropParams(num_points=512)):
        e, up = c["edge"].astype(float), c["up"].astype(float)
        assert abs(np.linalg.norm(e) - 1) < 1e-5 and abs(e @ up) < 1e-5   # horizontal, unit
        root = next(k for k in range(1, len(c["part_valid"])) if c["part_valid"][k] and not c["part_parent"][k])
        if inst["model_id"].split("_")[0] in ("storagefurniture", "box") and (c["seg"] == root).sum() > 200:
            errs.append(_side_error_deg(c, root))
    log.info("box-like bodies' side faces from the crops' edges (deg): %s", np.round(errs, 2))
    assert len(errs) >= 3 and max(errs) < 3.0


def test_upright_root_turned_onto_the_edges_keeps_its_joints(toy):
    """Poses turned 20 deg about the desk normal from the truth (a network wrong about the yaw):
    turned_to_edges brings a box-like root back within 3 deg of its truth with every part turned
    alike (relative rotations kept) about its own centre (kept); a turn within the tolerance, a
    root lying on its side (wrong resting axis) or no edge leave the poses as they are."""
    from scipy.spatial.transform import Rotation

    from reartnocs.pose import Rest, turned_to_edges

    n = 0
    for _, inst, c in eval_instances([toy], CropParams(num_points=512)):
        root = next(k for k in range(1, len(c["part_valid"])) if c["part_valid"][k] and not c["part_parent"][k])
        if inst["model_id"].split("_")[0] not in ("storagefurniture", "box") or (c["seg"] == root).sum() < 200:
            continue
        up, edge = c["up"].astype(float), c["edge"].astype(float)
        gt = {k: gt_pose(c, k) for k in range(1, len(c["part_valid"])) if c["part_valid"][k]}
        centre = gt[root].center()
        D = Rotation.from_rotvec(np.radians(20.0) * up).as_matrix()
        wrong = {k: Similarity(D @ q.R, D @ (q.t - centre) + centre, q.s) for k, q in gt.items()}
        rest = Rest(root, np.array([0.0, 0, 1]), up, edge, 5.0)
        fixed = turned_to_edges(wrong, rest)
        assert rotation_error_deg(fixed[root].R, gt[root].R) < 3.0
        for k in gt:   # every part turned with the root about its own centre
            assert np.allclose(fixed[root].R.T @ fixed[k].R, wrong[root].R.T @ wrong[k].R, atol=1e-9)
            assert np.allclose(fixed[k].center(), wrong[k].center(), atol=1e-9)
        z, x = np.array([0.0, 0, 1]), np.array([1.0, 0, 0])
        for same in (Rest(root, z, up, edge, 25.0), Rest(root, x, up, edge, 5.0), Rest(root, z, up, None, 5.0)):
            assert turned_to_edges(wrong, same) is wrong
        n += 1
    assert n >= 3


def test_oracle_predictions_score_every_found_part_in_reart_data_evaluate(toy, tmp_path):
    """Labels in place of the network's outputs (``reartnocs oracle``), through the whole inference
    path (RANSAC, guessed kinematic tree, checked refinement, prediction format) into
    ``reart_data.evaluate``: every part found is within 5 deg / 5 cm, so AP equals the share of
    parts found."""
    from reart_data.evaluate import evaluate
    from reartnocs.cli import main

    assert main(["-q", "oracle", str(toy), "--out", str(tmp_path)]) == 0
    res = evaluate(tmp_path / f"predictions_{toy.name}.jsonl", toy)
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["checkpoint"] == "oracle"
    assert report["datasets"][str(toy)]["paper"]["mean"]["AP_5deg5cm"] == pytest.approx(
        res.mean["AP_5deg5cm"], abs=1e-3)
    assert "box" in res.metrics
    for cat, m in res.metrics.items():
        n = res.counts[cat]
        found = 100.0 * n["n_pred"] / n["n_gt"]
        assert found > 30, (cat, n)
        assert m["AP_5deg5cm"] == pytest.approx(found, abs=0.5), (cat, m["AP_5deg5cm"], n)
        assert m["joint_type_acc"] == 100.0


# ------------------------------------------------------------------------------- train and eval


def test_train_resume_and_eval_end_to_end(toy, tmp_path, capsys):
    """The CLI: a tiny config trains a few steps, writes atomic checkpoints, resumes where it
    stopped (mid-epoch and at an epoch's end), and ``eval`` prints the paper's table from
    reart_data's metrics."""
    import yaml

    from reartnocs.cli import main
    from reartnocs.train import MIRROR_RATE_MIN, load_checkpoint

    cfg = {
        "data": {"train": [str(toy)], "val": [str(toy)], "unseen_models": []},
        "model": {"num_points": 256, "max_parts": 8, "width": 0.25, "npoints": [64, 16, 8],
                  "radii": [0.2, 0.4, 0.8], "nsamples": [16, 16, 8], "head_channels": 32},
        "train": {"epochs": 1, "batch_size": 2, "workers": 1, "lr": 0.003, "seed": 0,
                  "max_steps_per_epoch": 2, "checkpoint_every": 1, "val_batches": 2},
        "out": str(tmp_path / "run"),
    }
    path = tmp_path / "cfg.yaml"
    # a time limit stops it after its first step, mid-epoch, with a checkpoint
    path.write_text(yaml.safe_dump({**cfg, "train": {**cfg["train"], "max_minutes": 1e-6}}))
    assert main(["-q", "train", str(path)]) == 0
    state = load_checkpoint(tmp_path / "run" / "last.pt")
    assert (state["epoch"], state["step"], state["global_step"]) == (0, 1, 1)
    path.write_text(yaml.safe_dump(cfg))
    assert main(["-q", "train", str(path)]) == 0                       # resumes mid-epoch
    state = load_checkpoint(tmp_path / "run" / "last.pt")
    assert state["epoch"] == 1 and state["global_step"] == 2
    assert state["unseen_models"] == ["laptop_10040"]      # the manifest's unseen split is held out
    assert not list((tmp_path / "run").glob(".*part*"))    # no temporary files left
    assert "val" in state["history"][-1]
    # the handedness-free NOCS (default): per category, the share of validation instances mirrored
    from reart_data.shards import iter_labels

    cats = {i["category"] for _, doc in iter_labels(toy) for i in doc["instances"]}
    rates = state["history"][-1]["val"]["mirror_rate"]
    assert rates and set(rates) <= cats and all(0.0 <= r <= 1.0 for r in rates.values()), (rates, cats)
    assert main(["-q", "train", str(path), "--epochs", "2"]) == 0      # resumes: one more epoch
    state = load_checkpoint(tmp_path / "run" / "last.pt")
    assert state["epoch"] == 2 and state["global_step"] == 4 and len(state["history"]) == 2
    capsys.readouterr()
    assert main(["-q", "eval", str(tmp_path / "run" / "last.pt"), str(toy), "--out", str(tmp_path / "ev"),
                 "--limit", "3"]) == 0
    printed = capsys.readouterr().out
    report = json.loads((tmp_path / "ev" / "report.json").read_text())
    entry = report["datasets"][str(toy)]
    assert entry["simple"]["instances"] == 3 and "simple:" in printed
    assert report["mirror_categories"] == sorted(c for c, r in rates.items() if r >= MIRROR_RATE_MIN)
    assert "Rotation Error" in printed and "paper" in entry            # the paper's metrics (AP)
    assert (tmp_path / "ev" / f"predictions_{toy.name}.jsonl").is_file()
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**cfg, "train": {"epochz": 1}}))
    assert main(["-q", "train", str(bad)]) == 2


def test_cosine_schedule_over_the_step_budget(toy, tmp_path):
    """``train.lr_schedule: cosine``: the learning rate of each step follows half a cosine from
    ``lr`` to 0 over ``epochs x max_steps_per_epoch`` steps, across a resumption; without a step
    budget the config is refused."""
    import yaml

    from reart_data.errors import InputError
    from reartnocs.cli import main
    from reartnocs.train import learning_rate, load_checkpoint, load_config

    cfg = {"data": {"train": [str(toy)]},
           "model": {"num_points": 128, "width": 0.25, "npoints": [32, 16, 8], "radii": [0.2, 0.4, 0.8],
                     "nsamples": [8, 8, 8], "head_channels": 16},
           "train": {"epochs": 2, "batch_size": 2, "workers": 0, "lr": 0.01, "max_steps_per_epoch": 2,
                     "lr_schedule": "cosine", "checkpoint_every": 1},
           "out": str(tmp_path / "run")}
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    t = load_config(path).train
    assert [round(learning_rate(t, 0, s), 6) for s in range(5)] == [0.01, 0.008536, 0.005, 0.001464, 0.0]
    assert learning_rate(t, 9, 3) == learning_rate(t, 0, 3)               # a function of the step only
    path.write_text(yaml.safe_dump({**cfg, "train": {**cfg["train"], "epochs": 1}}))
    assert main(["-q", "train", str(path)]) == 0                          # steps 0, 1 (budget: 2 x 2)
    path.write_text(yaml.safe_dump(cfg))
    assert main(["-q", "train", str(path)]) == 0                          # resumes: steps 2, 3
    state = load_checkpoint(tmp_path / "run" / "last.pt")
    assert state["global_step"] == 4
    assert state["optimizer"]["param_groups"][0]["lr"] == pytest.approx(0.01 * 0.5 * (1 + np.cos(np.pi * 3 / 4)))
    assert [row["lr"] for row in state["history"]] == pytest.approx([0.01, 0.005])
    path.write_text(yaml.safe_dump({**cfg, "train": {**cfg["train"], "max_steps_per_epoch": 0}}))
    with pytest.raises(InputError, match="step budget"):
        load_config(path)
    path.write_text(yaml.safe_dump({**cfg, "train": {**cfg["train"], "lr_schedule": "linear"}}))
    with pytest.raises(InputError, match="lr_schedule"):
        load_config(path)


def test_shipped_configs_load(tmp_path):
    from pathlib import Path

    import yaml

    from reartnocs.train import load_config
    from samert.config import load_config as load_job

    root = Path(__file__).resolve().parents[1] / "configs"
    unseen = {f"{c}_03" for c in ("box", "stapler", "cutter", "drawer", "scissors")}
    for name in ("reartnocs_toy.yaml", "reartnocs_assets.yaml", "reartnocs_more.yaml"):
        cfg = load_config(root / name)
        assert cfg.train.weights == [1, 10, 1, 0.5, 1] and cfg.model.max_parts == 8
        if name != "reartnocs_toy.yaml":
            assert cfg.model.frame == "desk" and cfg.model.mirror_nocs and cfg.train.max_minutes <= 60
            assert set(cfg.data.unseen_models) == unseen
        else:
            assert set(cfg.data.unseen_models) == {"laptop_10040", "eyeglasses_101287"}
    more = load_config(root / "reartnocs_more.yaml")   # the budget is steps, the cosine over them
    assert more.train.lr_schedule == "cosine" and more.train.epochs * more.train.max_steps_per_epoch > 0
    assert more.data.train[:2] == load_config(root / "reartnocs_assets.yaml").data.train
    # the generation jobs of the assets run's data: seen models for training, unseen for the test;
    # the training-only variants (assets/make_assets.py --variants) in a library outside assets/
    more_lib = (root.parent / "out" / "reartnocs" / "models_more").resolve()
    jobs = {}
    for p in sorted((root / "reartnocs_data").glob("*.yaml")):
        raw = yaml.safe_load(p.read_text())
        if (p.parent / raw["models"]["library"]).resolve() == more_lib:   # built by the user: not in a checkout
            raw["models"]["library"] = str(root.parent / "assets" / "models")
            raw["backgrounds"]["library"] = str((p.parent / raw["backgrounds"]["library"]).resolve())
            (tmp_path / p.name).write_text(yaml.safe_dump(raw))
            jobs[p.stem] = load_job(tmp_path / p.name)
            jobs[p.stem].models.library = str(more_lib)
        else:
            jobs[p.stem] = load_job(p)
    assert set(jobs) == {"train_syn", "train_ucn", "val_seen", "test_unseen", "test_unseen_ucn", "train_more_syn",
                         "train_more_ucn"}
    assert [jobs[k].models.split for k in ("train_syn", "train_ucn", "val_seen", "test_unseen", "test_unseen_ucn")] \
        == ["seen", "seen", "seen", "unseen", "unseen"]
    assert len({j.seed for j in jobs.values()}) == 7
    assets = (root.parent / "assets" / "models").resolve()
    assert all(Path(jobs[k].models.library).resolve() == assets for k in ("train_syn", "train_ucn", "val_seen",
                                                                          "test_unseen", "test_unseen_ucn"))
    for k in ("train_more_syn", "train_more_ucn"):
        assert Path(jobs[k].models.library) == more_lib
        assert jobs[k].models.split == "seen" and jobs[k].models.unseen_per_category == 0


def _commands_block() -> str:
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "reartnocs.md").read_text()
    section = text.split("\n## Commands", 1)[1].split("\n## ", 1)[0]
    import re

    return re.search(r"```bash\n(.*?)```", section, re.S).group(1).replace("\\\n", " ")


def test_every_documented_command_runs(toy, tmp_path):
    """docs/reartnocs.md's "Commands", on tiny data: every ``reartnocs`` command runs (the datasets
    replaced by the toy, each shipped training config by a tiny copy of it with the same ``out``
    under a temporary folder); the data steps' job configs and scripts exist, the variants' job
    configs name the library the variants command writes, and ``make_assets.py`` takes the options
    the docs give it (building and generating are the assets' and samert's tests)."""
    import shlex
    import sys
    from pathlib import Path

    import yaml

    from reartnocs.cli import main

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "out"
    tiny = {"model": {"num_points": 128, "width": 0.25, "npoints": [32, 16, 8], "radii": [0.2, 0.4, 0.8],
                      "nsamples": [8, 8, 8], "head_channels": 16},
            "train": {"epochs": 1, "max_steps_per_epoch": 2, "batch_size": 2, "workers": 0, "val_batches": 1}}
    seen = set()
    for line in _commands_block().splitlines():
        line = line.strip()
        if not line or line.startswith("#") or line == "done":
            continue
        words = shlex.split(line.split(";")[0] if line.startswith("for ") else line)
        if line.startswith("for "):   # the job loops: "for job in CFG:OUT ...; do samert generate ..."
            for pair in words[3:]:
                assert (root / "configs" / "reartnocs_data" / f"{pair.split(':')[0]}.yaml").is_file(), pair
            continue
        if words[0] == ".venv/bin/samert":
            assert words[1] == "generate", line
            continue
        if words[0] == ".venv/bin/pip":
            continue
        if words[0] == ".venv/bin/python" and words[1] == "assets/make_assets.py":
            sys.path.insert(0, str(root / "assets"))
            import make_assets

            opts = words[2:]
            lib = Path(opts[opts.index("--out") + 1])
            for job in ("train_more_syn", "train_more_ucn"):
                raw = yaml.safe_load((root / "configs" / "reartnocs_data" / f"{job}.yaml").read_text())
                assert (root / "configs" / "reartnocs_data" / raw["models"]["library"]).resolve() == \
                    (root / lib).resolve()
            with pytest.raises(SystemExit) as e:   # the options parse: --help lists them and exits 0
                make_assets.main([*opts, "--help"])
            assert e.value.code == 0
            seen.add("make_assets")
            continue
        assert words[0] == ".venv/bin/reartnocs", line
        argv = []
        for tok in words[1:]:
            if tok.startswith("configs/reartnocs_") and tok.endswith(".yaml"):
                cfg = yaml.safe_load((root / tok).read_text())
                cfg["data"] = {"train": [str(toy)], "val": [str(toy)], "unseen_models": cfg["data"]["unseen_models"]}
                cfg["model"].update(tiny["model"])
                cfg["train"].update(tiny["train"])
                cfg["out"] = str(out / Path(cfg["out"]).relative_to("out/reartnocs"))
                tok = str(tmp_path / Path(tok).name)
                Path(tok).write_text(yaml.safe_dump(cfg))
            elif tok.startswith("out/reartnocs/a_"):
                tok = str(toy)
            elif tok.startswith("out/reartnocs/"):
                tok = str(out / Path(tok).relative_to("out/reartnocs"))
            argv.append(tok)
        assert main(["-q", *argv]) == 0, line
        seen.add(argv[0])
    assert seen >= {"make_assets", "train", "eval", "oracle"}, seen
    assert (out / "runs" / "assets_steps" / "eval" / "report.json").is_file()
    for name in ("eval_norest", "eval_noedges"):
        assert (out / "runs" / "assets_steps" / name / "report.json").is_file()
    report = json.loads((out / "runs" / "assets_steps" / "eval" / "report.json").read_text())
    assert "edge_tolerances_deg" in report and not json.loads(
        (out / "runs" / "assets_steps" / "eval_noedges" / "report.json").read_text())["edge_tolerances_deg"]
