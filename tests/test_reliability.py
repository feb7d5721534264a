"""The reliability pass (issue 14): dead and orphaned workers, command-line and config checks,
internal errors apart from bad input, validate judging every part and every sample, job
identity by content, the output-folder lock, safe umask and synced atomic writes.

Each test builds the exact input of its item; the jobs are small (a few 640x480 images).
"""

from __future__ import annotations

import contextlib
import fcntl
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import tarfile
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from small_job import UCN_IDS, shard_bytes, small_job_dict, write_small_job

from reart_data.errors import InputError
from reart_data.shards import (
    iter_labels,
    iter_samples,
    load_manifest,
    read_shard,
    save_manifest,
    sha256_file,
    write_shard,
)
from reart_data.validate import validate
from samert.config import load_config
from samert.job import WorkerBug, _run_local, generate, job_digest


def _config(tmp_path: Path, real_data: Path, name: str = "job.yaml", **over) -> Path:
    return write_small_job(tmp_path, real_data, name, **over)


def _samert(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "samert", *args], capture_output=True, text=True,
                          timeout=timeout)


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            kids += [int(x) for x in (task / "children").read_text().split()]
        except OSError:
            pass
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def _workers(pid: int) -> list[int]:
    """The job's worker processes: its descendants named samert-worker (forks of its fork server)."""
    out, todo = [], [pid]
    while todo:
        try:
            kids = _children(todo.pop())
        except OSError:
            continue
        todo += kids
        for k in kids:
            with contextlib.suppress(OSError):
                if Path(f"/proc/{k}/comm").read_text().strip() == "samert-worker":
                    out.append(k)
    return out


def _wait_for(path: Path, proc: subprocess.Popen, limit: float = 120) -> None:
    deadline = time.time() + limit
    while not path.exists():
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else proc.returncode
        assert time.time() < deadline, f"{path} never appeared"
        time.sleep(0.05)


@pytest.fixture(scope="module")
def reference8(real_data, tmp_path_factory):
    """An uninterrupted one-worker run of the 8-image job the kill tests use."""
    tmp = tmp_path_factory.mktemp("ref8")
    cfg = load_config(_config(tmp, real_data, images=8))
    out = tmp / "out"
    generate(cfg, out, workers=1, progress=False)
    return out


# ------------------------------------------------------------------------ 1, 2: workers
def test_item1_killed_worker_is_named_and_the_rerun_gives_the_same_bytes(real_data, tmp_path, reference8):
    path = _config(tmp_path, real_data, images=8)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "samert", "generate", str(path), "--out", str(out), "-q", "-j", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _wait_for(out / "000000.tar", proc)
    time.sleep(0.3)                         # both workers are inside a shard
    victims = _workers(proc.pid)
    assert len(victims) == 2
    t0 = time.time()
    os.kill(victims[0], signal.SIGKILL)     # as the OOM killer would
    _, err = proc.communicate(timeout=30)
    assert time.time() - t0 < 30
    assert proc.returncode == 1, err
    assert "Traceback" not in err
    line = [x for x in err.splitlines() if x.startswith("samert: error:")]
    assert len(line) == 1, err
    assert "was killed by SIGKILL" in line[0] and "rerun the same command" in line[0]
    assert f"pid {victims[0]}" in line[0] and ".tar) was not finished" in line[0]
    assert not (out / "manifest.json").exists()
    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    assert shard_bytes(out) == shard_bytes(reference8)
    assert not list(out.glob(".*part*"))


def test_item2_workers_die_with_their_parent(real_data, tmp_path):
    path = _config(tmp_path, real_data, images=8)
    out = tmp_path / "orphans"
    proc = subprocess.Popen([sys.executable, "-m", "samert", "generate", str(path), "--out", str(out), "-q",
                             "-j", "2"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for(out / "000000.tar", proc)
    workers = _workers(proc.pid)
    assert len(workers) == 2
    os.kill(proc.pid, signal.SIGKILL)       # the parent only, not its process group
    proc.wait()
    deadline = time.time() + 5
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.05)
    assert not [w for w in workers if _alive(w)], "a worker outlived its parent"
    shards = sorted(p.name for p in out.glob("*.tar"))
    time.sleep(1.0)
    assert sorted(p.name for p in out.glob("*.tar")) == shards, "shards written after the parent died"


def test_item2_ray_processes_die_with_the_driver(real_data, tmp_path):
    import ray  # noqa: F401  (the ray extra: a missing one fails, never skips)
    path = _config(tmp_path, real_data, images=8)
    out = tmp_path / "ray_orphans"
    before = {int(p) for p in os.listdir("/proc") if p.isdigit()}
    proc = subprocess.Popen([sys.executable, "-m", "samert", "generate", str(path), "--out", str(out), "-q",
                             "-j", "2", "--executor", "ray"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)

    def ray_processes() -> list[int]:
        found = []
        for p in os.listdir("/proc"):
            if p.isdigit() and int(p) not in before:
                try:
                    cmd = Path(f"/proc/{p}/cmdline").read_bytes()
                except OSError:
                    continue
                if (cmd.startswith(b"ray::") or b"/ray/" in cmd) and _alive(int(p)):
                    found.append(int(p))
        return found

    _wait_for(out / "000000.tar", proc, limit=180)
    assert ray_processes()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 15
    while time.time() < deadline and ray_processes():
        time.sleep(0.2)
    left = ray_processes()
    names = []
    for pid in left:
        try:
            names.append(Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0].decode(errors="replace"))
        except OSError:
            names.append(str(pid))
    for pid in left:                        # do not leave them to the other tests
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    assert not left, f"Ray processes outlived the driver: {names}"


# ------------------------------------------------------------ 3, 4, 5, 7: the command line
def _cli_error(args: list[str], out: Path | None = None) -> tuple[int, str]:
    proc = _samert(*args)
    assert "Traceback" not in proc.stderr, proc.stderr
    errors = [x for x in proc.stderr.splitlines() if x.startswith("samert: error:")]
    assert len(errors) == 1, proc.stderr
    if out is not None:
        assert not out.exists(), "something was written on refusal"
    return proc.returncode, errors[0]


@pytest.mark.parametrize(("extra", "needle"), [
    (["--images", "-3"], "'images' must be in [1,"),
    (["--images", "0"], "'images' must be in [1,"),
    (["--workers", "0"], "'workers' must be in [1,"),
    (["--workers", "-1"], "'workers' must be in [1,"),
    (["--seed", "-2"], "'seed' must be in [0,"),
])
def test_item4_5_command_line_overrides_are_checked(real_data, tmp_path, extra, needle):
    out = tmp_path / "out"
    code, line = _cli_error(["generate", str(_config(tmp_path, real_data)), "--out", str(out), *extra], out)
    assert code == 2 and needle in line and "command line (--" in line


@pytest.mark.parametrize(("case", "needle"), [
    ("seed: -1", "'seed' must be in [0,"),
    ("placement.max_tries: 0", "'placement.max_tries' must be in [1,"),
    ("noise.sigma_m: -1", "'noise.sigma_m' must be in [0.0,"),
    ("backgrounds.layout: kinect", "'backgrounds.layout' must be one of"),
    ("image_size: [320, 240]", "'image_size' is not supported"),
    ("image_size: [100000, 100000]", "'image_size' is not supported"),
    ("noise.sigma_m: .nan", "must be a finite number"),
    ("duplicate key", "key 'images' given twice"),
    ("not UTF-8", "not UTF-8"),
    ("a folder", "is a folder, not a config file"),
])
def test_item5_7_bad_configs_are_one_line_before_writing(real_data, tmp_path, case, needle):
    path = tmp_path / "job.yaml"
    if case == "duplicate key":
        path.write_text(yaml.safe_dump(small_job_dict(real_data)) + "images: 5\n")
    elif case == "not UTF-8":
        path.write_bytes(yaml.safe_dump(small_job_dict(real_data)).encode() + b"# caf\xe9\n")
    elif case == "a folder":
        path.mkdir()
    else:
        key, value = case.split(": ", 1)
        d = small_job_dict(real_data)
        *parents, leaf = key.split(".")
        node = d
        for k in parents:
            node = node.setdefault(k, {})
        node[leaf] = yaml.safe_load(value)
        path.write_text(yaml.safe_dump(d))
    out = tmp_path / "out"
    code, line = _cli_error(["generate", str(path), "--out", str(out)], out)
    assert code == 2 and needle in line and str(path) in line, line


def test_item5_unwritable_output_folder_is_one_line(real_data, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    out = blocker / "out"                   # (root ignores permission bits; a file in the way fails for all)
    code, line = _cli_error(["generate", str(_config(tmp_path, real_data)), "--out", str(out)])
    assert code == 2 and "cannot write the output folder" in line and str(out) in line


# ------------------------------------------------------------------- 15: bugs are not input
def test_item15_internal_errors_are_bugs_with_a_traceback_input_errors_stay_input(real_data, tmp_path):
    cfg = load_config(_config(tmp_path, real_data))
    from samert.worker import prepare

    context = prepare(cfg, progress=False)
    out = tmp_path / "out"
    out.mkdir()
    context["out"] = str(out)
    broken = dict(context, models=[(1, 2, None)])            # a programming error: not paths
    with pytest.raises(WorkerBug) as e:
        list(_run_local(cfg, broken, [0, 1], 2))
    assert "internal error in a worker" in str(e.value) and "Traceback" in e.value.traceback
    unknown = dict(context, background_ids=["no_such_frame"])  # bad input met inside a worker
    with pytest.raises(InputError, match="no frame 'no_such_frame'"):
        list(_run_local(cfg, unknown, [0, 1], 2))


# -------------------------------------------------------------- 9-12: validate and read
def _replace_member(folder: Path, shard: str, member: str, data: bytes) -> None:
    """Put ``data`` in place of one member of a shard, and the shard's new size and checksum in
    the manifest (so that the label checks, not the checksum, must find the fault)."""
    path = folder / shard
    with tarfile.open(path) as tar:
        members = [(i, tar.extractfile(i).read()) for i in tar if i.isfile()]
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w", format=tarfile.USTAR_FORMAT) as tar:
        for info, body in members:
            body = data if info.name == member else body
            info.size = len(body)
            tar.addfile(info, io.BytesIO(body))
    path.write_bytes(buf.getvalue())
    manifest = load_manifest(folder)
    for entry in manifest["shards"]:
        if entry["name"] == shard:
            entry["bytes"], entry["sha256"] = path.stat().st_size, sha256_file(path)
    manifest.pop("schema")
    save_manifest(folder, manifest)


def _shift_one_part(folder: Path, along_ray: bool = False) -> tuple[str, int, str, int]:
    """Shift the NOCS pose of the biggest part of the first sample by 5 mm; return (key,
    instance id, link, part pixels)."""
    sample = next(iter_samples(folder))
    labels = sample.labels
    inst, part = max(((i, p) for i in labels["instances"] for p in i["parts"]),
                     key=lambda ip: ip[1]["pixels_visible"])
    t = np.asarray(part["nocs_pose"]["t"], float)
    step = t / np.linalg.norm(t) if along_ray else np.array([1.0, 0.0, 0.0])
    part["nocs_pose"]["t"] = (t + 0.005 * step).tolist()
    _replace_member(folder, "000000.tar", f"{sample.key}.json",
                    (json.dumps(labels, indent=1, sort_keys=True) + "\n").encode())
    return sample.key, inst["id"], part["link"], part["pixels_visible"]


@pytest.fixture(scope="module")
def clean_set(small_job):
    """The session's small job (tests/conftest.py): the tests copy it before changing it."""
    return small_job[1]


@pytest.fixture(scope="module")
def noisy_set(real_data, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("noisy")
    out = tmp / "out"
    generate(load_config(_config(tmp, real_data, noise={"enabled": True})), out, workers=1, progress=False)
    return out


def test_item9_one_shifted_part_fails_and_is_named(clean_set, tmp_path):
    folder = tmp_path / "ds"
    shutil.copytree(clean_set, folder)
    assert validate(folder).ok
    key, inst, link, pixels = _shift_one_part(folder)
    report = validate(folder)
    assert not report.ok
    named = [f for f in report.failures if f"{key} instance {inst} part {link}" in f]
    assert named and "NOCS reprojection median" in named[0], report.failures
    assert report.samples == 4


def test_amodal_masks_are_judged(clean_set, tmp_path):
    """validate decodes every mask_all: a wrong pixels_all, or an amodal mask that misses visible
    pixels, fails and is named."""
    from reart_data.rle import rle_encode

    folder = tmp_path / "ds"
    shutil.copytree(clean_set, folder)
    sample = next(iter_samples(folder))
    labels = sample.labels
    inst = max(labels["instances"], key=lambda i: i["pixels_visible"])
    part = max(inst["parts"], key=lambda p: p["pixels_visible"])
    inst["pixels_all"] += 1
    amodal = sample.mask_all(inst["id"], part["part_id"]).copy()
    visible = (sample.instance == inst["id"]) & (sample.part == part["part_id"])
    drop = np.argwhere(visible)[:10]
    amodal[drop[:, 0], drop[:, 1]] = False          # the amodal mask loses 10 visible pixels
    part["mask_all"] = rle_encode(amodal)
    part["pixels_all"] = int(amodal.sum())
    _replace_member(folder, "000000.tar", f"{sample.key}.json",
                    (json.dumps(labels, indent=1, sort_keys=True) + "\n").encode())
    failures = validate(folder).failures
    where = f"{sample.key} instance {inst['id']}"
    assert any(where + ": amodal mask has" in f and "pixels_all" in f for f in failures), failures
    assert any(f"{where} part {part['link']}: 10 visible pixels lie outside its amodal mask" in f
               for f in failures), failures


def test_item10_a_bad_sample_does_not_hide_the_rest_of_its_shard(clean_set, tmp_path):
    folder = tmp_path / "ds"
    shutil.copytree(clean_set, folder)
    first = next(iter_samples(folder)).key
    _replace_member(folder, "000000.tar", f"{first}.depth.png", b"not a png")
    report = validate(folder)
    assert report.samples == 3 and report.expected_samples == 4       # the second sample was read
    assert any("1 of its 2 samples not read" in f for f in report.failures), report.failures
    assert any(f"{first}.depth.png" in f for f in report.failures)


def test_item11_iter_samples_checks_the_manifest_checksums(clean_set, tmp_path):
    folder = tmp_path / "ds"
    shutil.copytree(clean_set, folder)
    path = folder / "000000.tar"
    data = bytearray(path.read_bytes())
    at = data.index(b'"sample_index": ') + len(b'"sample_index": ')
    data[at] = ord("7") if data[at] != ord("7") else ord("8")   # one changed digit in a label
    path.write_bytes(bytes(data))
    assert len(list(iter_samples(folder))) == 4                    # off by default: yielded silently
    with pytest.raises(InputError, match="differs from the manifest"):
        list(iter_samples(folder, verify=True))
    assert any("checksum differs" in f for f in validate(folder).failures)


def test_item12_noisy_samples_are_judged(noisy_set, tmp_path):
    report = validate(noisy_set)
    assert report.ok, report.failures
    med, p99, n = report.nocs_stats(noisy=True)
    assert report.noisy_samples == 4 and n > 1000 and med < 1.0 and p99 < 3.0
    for along_ray in (False, True):       # sideways, and along the ray (the depth noise's direction)
        folder = tmp_path / f"ds_{along_ray}"
        shutil.copytree(noisy_set, folder)
        key, inst, link, _ = _shift_one_part(folder, along_ray)
        report = validate(folder)
        assert any(f"{key} instance {inst} part {link}" in f for f in report.failures), report.failures


# --------------------------------------------------------------- 13: identity and the lock
def test_item13_identity_follows_content_not_location(real_data, tmp_path):
    from samert.worker import prepare

    lib = tmp_path / "moved" / "articulated"
    lib.mkdir(parents=True)
    for name in ("stapler_103299", "laptop_10040", "box_100676", "eyeglasses_101287"):
        shutil.copytree(real_data / "articulated" / name, lib / name)
    for f in (real_data / "articulated").iterdir():
        if f.is_file():
            shutil.copy(f, lib / f.name)
    here = load_config(_config(tmp_path, real_data, "a.yaml"))
    moved = load_config(_config(tmp_path, real_data, "b.yaml", models={"library": str(lib)}))
    d_here, d_moved = (job_digest(c, prepare(c, progress=False)) for c in (here, moved))
    assert d_here == d_moved
    urdf = lib / "stapler_103299" / "mobility.urdf"
    urdf.write_text(urdf.read_text() + "\n<!-- edited -->\n")
    assert job_digest(moved, prepare(moved, progress=False)) != d_here


def test_item13_a_second_generate_on_the_same_folder_is_refused(real_data, tmp_path):
    cfg = load_config(_config(tmp_path, real_data))
    out = tmp_path / "out"
    from samert.job import _claim_out
    from samert.worker import prepare

    context = prepare(cfg, progress=False)
    with _claim_out(cfg, context, out):     # what a first run does before its first shard
        pass
    lock = os.open(out / ".samert.lock", os.O_RDWR)
    fcntl.flock(lock, fcntl.LOCK_EX)        # a first run still writing it
    partial = out / ".000000.tar.abc.part.tar"
    partial.write_bytes(b"being written")
    try:
        with pytest.raises(InputError, match="another `samert generate` is writing"):
            generate(cfg, out, workers=1, progress=False)
        assert partial.exists(), "the other run's partial file was deleted"
    finally:
        os.close(lock)


# ------------------------------------------------------------ 14: umask and synced writes
def test_item14_umask_is_read_without_changing_it_and_writes_are_synced(tmp_path, monkeypatch):
    from reart_data import io as rio

    old = os.umask(0o027)
    try:
        changes = []
        real_umask, real_fsync = os.umask, os.fsync
        monkeypatch.setattr(os, "umask", lambda m: changes.append(m) or real_umask(m))
        synced = []
        monkeypatch.setattr(os, "fsync", lambda fd: synced.append(os.readlink(f"/proc/self/fd/{fd}"))
                            or real_fsync(fd))
        rio.atomic_write_text(tmp_path / "a.txt", "hello")
        assert changes == [], "the umask was changed to read it"
        assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o640
        assert str(tmp_path) in synced and any(".a.txt." in s for s in synced), synced
    finally:
        os.umask(old)


def test_item14_shards_are_complete_after_write(tmp_path, clean_set):
    samples = list(read_shard(clean_set / "000000.tar"))
    entry = write_shard(tmp_path / "x.tar", samples)
    assert entry["sha256"] == sha256_file(tmp_path / "x.tar") == sha256_file(clean_set / "000000.tar")


# ------------------------------------------------------------------ 6: a broken model
def _library_with_a_broken_model(real_data: Path, tmp_path: Path, broken_only: bool = False) -> Path:
    lib = tmp_path / "lib"
    lib.mkdir()
    if not broken_only:
        shutil.copytree(real_data / "articulated" / "stapler_103299", lib / "stapler_103299")
    shutil.copytree(real_data / "articulated" / "box_100676", lib / "box_999")
    urdf = lib / "box_999" / "mobility.urdf"
    urdf.write_text(urdf.read_text()[:300])                 # malformed XML
    return lib


def test_item6_a_broken_model_is_left_out_and_recorded(real_data, tmp_path):
    lib = _library_with_a_broken_model(real_data, tmp_path)
    cfg = load_config(_config(tmp_path, real_data, images=2, models={"library": str(lib), "categories": []}))
    out = tmp_path / "out"
    generate(cfg, out, workers=1, progress=False)
    models = json.loads((out / "manifest.json").read_text())["models"]
    assert models["used"] == ["stapler_103299"]
    assert list(models["left_out"]) == ["box_999"] and "XML" in models["left_out"]["box_999"]
    assert "box_999" not in models["split"]["seen"] + models["split"]["unseen"]
    used = {inst["model_id"] for _, labels in iter_labels(out) for inst in labels["instances"]}
    assert used == {"stapler_103299"}


def test_item6_only_broken_models_is_refused_before_writing(real_data, tmp_path):
    lib = _library_with_a_broken_model(real_data, tmp_path, broken_only=True)
    out = tmp_path / "out"
    code, line = _cli_error(["generate", str(_config(tmp_path, real_data, models={"library": str(lib),
                                                                                "categories": []})),
                             "--out", str(out)], out)
    assert code == 2 and "no usable model" in line and "box_999" in line


# ------------------------------------------------------------ 8: stderr stays readable
def test_item8_no_progress_bars_off_a_terminal_and_one_line_for_no_desk(real_data, tmp_path):
    out = tmp_path / "out"
    proc = _samert("generate", str(_config(tmp_path, real_data, images=2)), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "analyse" not in proc.stderr and "%|" not in proc.stderr, proc.stderr
    path = _config(tmp_path, real_data, "nyu.yaml", backgrounds={
        "library": str(real_data / "backgrounds" / "formats"), "layout": "nyu", "pattern": "NYU_*", "ids": []})
    code, line = _cli_error(["generate", str(path), "--out", str(tmp_path / "none")], tmp_path / "none")
    assert code == 2 and "no usable backgrounds: " in line
    assert not line.rstrip().endswith(":") and len(line.split("no usable backgrounds: ")[1]) > 10


# ------------------------------------------------------- 16: settling anew is a new arrangement
def test_item16_settled_anew_is_not_the_first_arrangement_again(real_data, tmp_path):
    path = _config(tmp_path, real_data, images=4, shard_size=4, backgrounds={"ids": UCN_IDS[:1]},
                   placement={"objects_per_image": [6, 6], "size_m": {"default": [0.28, 0.34]},
                              "images_per_arrangement": 4})
    out = tmp_path / "out"
    generate(load_config(path), out, workers=1, progress=False)
    docs = [labels for _, labels in iter_labels(out)]

    def arrangement(labels):
        return sorted((i["model_id"], np.round(np.asarray(i["T_cam_model"]), 6).tobytes()) for i in labels["instances"])

    anew = [d for d in docs[1:] if any("settled anew" in k for k in d.get("rejected", {}))]
    assert anew, "this crowded desk no longer needs the fallback: make it more crowded"
    for d in anew:
        assert arrangement(d) != arrangement(docs[0])


# ------------------------------------------------------------------- 17: command lines
def _faom(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "faom.cli", *args], capture_output=True, text=True, timeout=120)


def test_item17_obj_face_out_of_range_is_named_by_line(tmp_path):
    obj = tmp_path / "bad.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 9\n")
    proc = _faom("init", str(obj), "--category", "box", "--out", str(tmp_path / "proj"))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [f"faom: error: {obj}: line 6: a face uses vertex 9, but the file "
                                                "has 4 vertices"]
    assert not (tmp_path / "proj").exists()


@pytest.mark.parametrize(("args", "needle"), [
    (["segment", "m", "--part", "p", "--plane", "0 0 0 nan 0 1"], "--plane: expected 6 finite numbers"),
    (["check", "m", "--pen-tol", "0"], "--pen-tol: must be a positive number, got '0'"),
])
def test_item17_faom_usage_errors_are_one_line(args, needle):
    proc = _faom(*args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr


def test_item17_samert_cli_module_lists_every_group():
    proc = subprocess.run([sys.executable, "-m", "samert.cli", "--help"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0
    for group in ("backgrounds", "generate", "config", "demo"):
        assert f"    {group}" in proc.stdout, proc.stdout
