"""The training-only procedural variants of the bundled assets (``assets/shapes.py`` ``variants``,
``assets/make_assets.py --variants``): deterministic, never a catalogue model, varied around the
seen models, and refused where they would land inside ``assets/``."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

ASSETS = Path(__file__).resolve().parents[1] / "assets"


@pytest.fixture(scope="module")
def shapes():
    sys.path.insert(0, str(ASSETS))
    spec = importlib.util.spec_from_file_location("assets_shapes_variants", ASSETS / "shapes.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # (its dataclasses look their module up)
    spec.loader.exec_module(mod)
    return mod


def _extent(spec) -> np.ndarray:
    v = np.concatenate([m.vertices for m in spec.parts.values()])
    return v.max(0) - v.min(0)


def test_variants_are_deterministic_prefix_stable_and_new(shapes):
    catalogue = {s.model_id: s for s in shapes.catalogue()}
    for cat in shapes.VARIANT_CATEGORIES:
        a, b = shapes.variants(cat, 2, 7), shapes.variants(cat, 3, 7)
        assert [s.model_id for s in b] == [f"{cat}_v7_01", f"{cat}_v7_02", f"{cat}_v7_03"]
        for x, y in zip(a, b[:2], strict=True):      # same seed: the same models, the first m of n
            assert x.params == y.params
            for name in x.parts:
                assert np.array_equal(x.parts[name].vertices, y.parts[name].vertices)
                assert np.array_equal(x.parts[name].visual.vertex_colors, y.parts[name].visual.vertex_colors)
        seen = [s for s in catalogue.values() if s.category == cat and not s.model_id.endswith("_03")]
        for v in b:
            assert v.model_id not in catalogue and v.category == cat
            ref = seen[0]
            assert list(v.parts)[:1] == list(ref.parts)[:1]            # the same kinematic structure
            assert [j.type for j in v.joints][:1] == [j.type for j in ref.joints][:1]
            for m in v.parts.values():   # closed once the vertices split at colour seams are merged
                assert trimesh.Trimesh(m.vertices, m.faces, process=True).is_watertight
        # varied: no two variants (nor a variant and a seen model) share their proportions
        ext = [_extent(s) for s in b + seen]
        for i in range(len(ext)):
            for j in range(i + 1, len(ext)):
                assert np.abs(ext[i] - ext[j]).max() > 1e-3, (cat, i, j)
        # in the ranges around the seen models: the size within 0.6-1.6 x theirs
        sizes = np.array([np.linalg.norm(_extent(s)) for s in seen])
        for v in b:
            assert 0.6 * sizes.min() < np.linalg.norm(_extent(v)) < 1.6 * sizes.max(), (v.model_id, sizes)
    # the length within the seen models' span widened by a quarter each side, which keeps the
    # held-out model's length out (the drawers vary in width and height instead)
    for cat in ("box", "stapler", "cutter", "scissors"):
        seen_L = [s.params["L"] for s in catalogue.values() if s.category == cat and not s.model_id.endswith("_03")]
        span = max(seen_L) - min(seen_L)
        lo, hi = min(seen_L) - span / 4 - 1e-9, max(seen_L) + span / 4 + 1e-9
        assert not lo <= catalogue[f"{cat}_03"].params["L"] <= hi
        assert all(lo <= v.params["L"] <= hi for v in shapes.variants(cat, 20, 1)), cat
    other = shapes.variants("box", 1, 8)[0]
    assert other.params != shapes.variants("box", 1, 7)[0].params    # another seed, other models
    with pytest.raises(ValueError, match="no variants"):
        shapes.variants("laptop", 1, 0)


def test_variants_option_refuses_an_output_inside_assets(tmp_path, capsys):
    sys.path.insert(0, str(ASSETS))
    import make_assets

    for argv in (["--variants", "2", "--out", str(ASSETS / "models_more")], ["--variants", "0", "--out",
                                                                            str(tmp_path / "lib")]):
        with pytest.raises(SystemExit) as e:
            make_assets.main(argv)
        assert e.value.code == 2
        assert "--variants needs" in capsys.readouterr().err
    assert not (ASSETS / "models_more").exists() and not (tmp_path / "lib").exists()
