"""Fuzzing the two inputs users hand us most (issue 14): job configs and label files.

200 randomly mutated job configs (types, ranges, keys, encodings) and 200 mutated label files,
from a seeded RNG. A config is either accepted by the loader (and a few of those accepted are
run) or refused by ``samert generate`` in one line with exit 2, no traceback and nothing written.
A label file is either read or refused with one line; ``reart-data validate`` on it ends with a
verdict (exit 0 or 1, its failures naming the sample) or one line with exit 2, never a traceback.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import random
import tarfile
from pathlib import Path

import pytest
import yaml

from reart_data import cli as rcli
from reart_data.errors import InputError
from reart_data.shards import iter_samples, load_manifest, save_manifest, sha256_file
from samert import cli as scli
from samert.config import JobConfig, load_config
from samert.job import generate

VALUES = [-1, 0, 1, 2, 3, 7, 10**30, -(10**30), 0.5, -0.5, 1e308, float("nan"), float("inf"), "", "abc",
          "é", True, False, None, [], [1], [1, 2, 3], [3, 1], [0.1, 0.2], [-1, 5], {}, {"a": 1}, [[1, 2]],
          "ucn", "seen", "uniform", ["box"], [0.0, 0.0]]


def _base(real_data: Path) -> dict:
    return {
        "seed": 3, "images": 2, "shard_size": 2,
        "models": {"library": str(real_data / "articulated"), "categories": ["stapler", "box"], "split": "all"},
        "backgrounds": {"library": str(real_data / "backgrounds" / "ucn_tabletop"), "layout": "ucn",
                        "ids": ["ucn_tabletop_000000"]},
        "placement": {"objects_per_image": [1, 2], "size_m": {"default": [0.12, 0.2]},
                      "images_per_arrangement": 2, "max_tries": 20},
        "lights": {"count": [1, 2], "intensity": [0.4, 0.9]},
        "textures": {"probability": 0.3, "kinds": ["flat", "checker"]},
        "noise": {"enabled": False, "sigma_m": 0.0008, "dropout": 0.002},
        "composite": {"shadows": True, "margin_m": 0.01},
    }


def _paths(d, prefix=()):
    for k, v in d.items():
        yield (*prefix, k)
        if isinstance(v, dict):
            yield from _paths(v, (*prefix, k))


def _mutated_config(rng: random.Random, base: dict) -> bytes:
    d = copy.deepcopy(base)
    for _ in range(rng.randint(1, 3)):
        paths = list(_paths(d)) or [("seed",)]
        path = rng.choice(paths)
        node = d
        for k in path[:-1]:
            node = node[k] if isinstance(node.get(k), dict) else node.setdefault(k, {})
        key = path[-1]
        op = rng.choice(["value", "value", "value", "rename", "delete", "add"])
        if op == "value":
            node[key] = copy.deepcopy(rng.choice(VALUES))
        elif op == "rename" and key in node:
            name = str(key)
            i = rng.randrange(len(name))
            node[name[:i] + name[i + 1:] if rng.random() < 0.5 else name + "s"] = node.pop(key)
        elif op == "delete":
            node.pop(key, None)
        else:
            node[rng.choice(["imagez", "extra", "Seed", "noise_sigma", "workers"])] = rng.choice(VALUES)
    text = yaml.safe_dump(d, allow_unicode=True)
    enc = rng.random()
    if enc < 0.08:
        return text.encode("utf-16")
    if enc < 0.14:
        return text.encode("utf-8") + "# café\n".encode("latin-1")
    if enc < 0.2:
        b = bytearray(text.encode())
        b[rng.randrange(len(b))] = rng.randrange(256)
        return bytes(b)
    if enc < 0.25:
        return text.encode()[: rng.randrange(len(text))]
    if enc < 0.3:
        lines = text.splitlines(keepends=True)
        return "".join(lines + [rng.choice(lines)]).encode()           # a key given twice (or not)
    if enc < 0.33:
        return rng.choice([b"- 1\n- 2\n", b"42\n", b"", b"\t seed: 1\n", b"seed: [\n", b"a: &x [*x]\n"])
    return text.encode()


def _one_line(err: str, prog: str) -> str:
    assert "Traceback" not in err, err
    lines = [x for x in err.splitlines() if x.startswith(f"{prog}: error:")]
    assert len(lines) == 1 and "\n" not in lines[0], err
    return lines[0]


def _run_cli(main, argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def test_200_mutated_job_configs(real_data, tmp_path):
    rng = random.Random(1414)
    base = _base(real_data)
    accepted, refused = [], 0
    for n in range(200):
        path = tmp_path / f"job{n}.yaml"
        path.write_bytes(_mutated_config(rng, base))
        try:
            cfg = load_config(path)
        except InputError as e:
            assert "\n" not in str(e) and str(path) in str(e), str(e)
            out = tmp_path / f"out{n}"
            code, _, err = _run_cli(scli.main, ["generate", str(path), "--out", str(out), "-q"])
            assert code == 2, (path.read_bytes(), err)
            _one_line(err, "samert")
            assert not out.exists(), "written on refusal"
            refused += 1
            continue
        assert isinstance(cfg, JobConfig)
        accepted.append(path)
    assert refused > 50 and len(accepted) >= 5, (refused, len(accepted))
    # Some accepted ones, run for real (one image each): they make a dataset or are refused later,
    # still before writing, in one line.
    ran = 0
    for path in accepted[:4]:
        out = tmp_path / f"run_{path.stem}"
        code, _, err = _run_cli(scli.main, ["generate", str(path), "--out", str(out), "-q", "--images", "1"])
        if code == 0:
            assert (out / "manifest.json").is_file()
            ran += 1
        else:
            assert code == 2, err
            _one_line(err, "samert")
            assert not out.exists()
    assert ran >= 1


def _mutate_doc(rng: random.Random, doc):
    """A mutated copy of a JSON label document: a value replaced, a key removed, a number nudged."""
    doc = copy.deepcopy(doc)
    nodes = []

    def walk(node):
        if isinstance(node, dict):
            for k, v in node.items():
                nodes.append((node, k))
                walk(v)
        elif isinstance(node, list):
            for i, v in enumerate(node):
                nodes.append((node, i))
                walk(v)

    walk(doc)
    for _ in range(rng.randint(1, 3)):
        parent, key = rng.choice(nodes)
        op = rng.random()
        try:
            if op < 0.45:
                parent[key] = copy.deepcopy(rng.choice(VALUES + ["1", [None], {"R": 1}]))
            elif op < 0.65 and isinstance(parent, dict):
                parent.pop(key, None)
            elif isinstance(parent[key], int | float) and not isinstance(parent[key], bool):
                parent[key] = parent[key] + rng.choice([1, -1, 0.01, 1000, -1e6])
            else:
                parent[key] = str(parent[key])
        except (KeyError, IndexError):
            pass
    return doc


def _label_bytes(rng: random.Random, doc: dict) -> bytes:
    r = rng.random()
    if r < 0.75:
        return json.dumps(_mutate_doc(rng, doc), sort_keys=True).encode()
    text = json.dumps(doc).encode()
    return rng.choice([
        text[: rng.randrange(len(text))], b"\xff\xfe" + text, b"", b"[]", b"null", b"[" * 100000,
        text.replace(b"[", b"{", 1), b"NaN", text.replace(b'"instances"', b'"instances"', 1) + b"x",
    ])


def test_200_mutated_label_files(real_data, tmp_path):
    cfg = load_config(_write(tmp_path / "job.yaml", _base(real_data) | {"images": 1}))
    folder = tmp_path / "ds"
    generate(cfg, folder, workers=1, progress=False)
    shard = folder / "000000.tar"
    with tarfile.open(shard) as tar:
        members = [(info, tar.extractfile(info).read()) for info in tar if info.isfile()]
    key = members[0][0].name.partition(".")[0]
    doc = json.loads(next(b for i, b in members if i.name.endswith(".json")))
    manifest = load_manifest(folder)
    manifest.pop("schema")
    rng = random.Random(2718)
    verdicts = {0: 0, 1: 0, 2: 0}
    for n in range(200):
        data = _label_bytes(rng, doc)
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w", format=tarfile.USTAR_FORMAT) as tar:
            for info, body in members:
                body = data if info.name.endswith(".json") else body
                info = copy.copy(info)
                info.size = len(body)
                tar.addfile(info, io.BytesIO(body))
        shard.write_bytes(buf.getvalue())
        m = copy.deepcopy(manifest)
        m["shards"][0].update(bytes=shard.stat().st_size, sha256=sha256_file(shard))
        save_manifest(folder, m)
        if n % 4 == 0:
            try:                                              # the reader: a sample or one line
                assert len(list(iter_samples(folder, verify=True))) == 1
            except InputError as e:
                assert "\n" not in str(e) and key in str(e), str(e)
        code, out, err = _run_cli(rcli.main, ["validate", str(folder)])
        assert "Traceback" not in err + out
        assert code in (0, 1, 2), code
        if code == 2:
            _one_line(err, "reart-data")
        elif code == 1:
            fails = [x for x in out.splitlines() if x.startswith("FAIL ")]
            assert fails and all(key in x or "samples not read" in x or "no samples" in x or "NOCS" in x
                                 for x in fails), out
        verdicts[code] += 1
    assert verdicts[1] > 100, verdicts   # most mutations are found


def _write(path: Path, d: dict) -> Path:
    path.write_text(yaml.safe_dump(d))
    return path


@pytest.fixture(autouse=True)
def _quiet_logging():
    import logging

    yield
    logging.getLogger().handlers.clear()
