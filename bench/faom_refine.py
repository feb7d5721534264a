"""Benchmark and sameness proof for FAOM's propose / refine / check: the outputs and times of the
slow tests' work, recorded with one source tree and compared with another's.

Sections: ``box2`` (import-urdf, ``joint --propose``, ``refine --no-tighten``, ``check``: the work
of tests/test_faom_urdf.py::test_box2_rebuilt_from_its_parts), ``stapler`` (the README
walkthrough's init, frame, segment, joint --propose, check, refine, check: the tests/conftest.py
fixture without views, animate, export), ``drum`` (coffee_machine_102145's cover from the seed-0
guess: tests/test_faom_recovery.py), ``cap`` (the marker's cap: test_real_scan_cap_keeps_its_axis),
``rec:MODEL@SEED`` (:func:`faom.recovery.recover_model`). Each records the joints (origin, axis,
limits), check's figures, refine's ratings and notes, and the wall and CPU seconds; ``compare``
prints per section the largest origin / axis / limit difference and whether outputs and notes are
the same.

    git clone -q . /tmp/base   # the tree before a change
    REART_REAL_DATA=../shared/real .venv/bin/python bench/faom_refine.py record /tmp/base before.json
    REART_REAL_DATA=../shared/real .venv/bin/python bench/faom_refine.py record . after.json
    .venv/bin/python bench/faom_refine.py compare before.json after.json
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SECTIONS = "box2,stapler,drum,cap,rec:dishwasher_11700@0,rec:switch_100952@0,rec:drawer_19179@0"


def _line(j) -> dict:
    return {"origin": np.asarray(j.origin).tolist(), "axis": np.asarray(j.axis).tolist(), "lower": j.lower,
            "upper": j.upper}


def _fit(f) -> dict:
    return {**_line(f), "rb": f.rating_before, "ra": f.rating_after, "kept": f.kept, "amb": f.ambiguous,
            "notes": f.notes}


def _section(sec: str, tree: Path, real: Path, tmp: Path) -> dict:
    from faom.cli import main
    from faom.project import Project

    def run(argv):
        s = io.StringIO()
        with contextlib.redirect_stdout(s):
            rc = main(argv)
        return rc, s.getvalue()

    r: dict = {}
    if sec == "box2":
        from reart_data.model import ArticulatedModel

        urdf = real / "seed_faom" / "box2" / "box2.urdf"
        j = ArticulatedModel.from_urdf(urdf).joints["base_link_link1_joint"]
        m = tmp / "box2"
        run(["import-urdf", str(urdf), "--out", str(m), "--category", "box"])
        run(["joint", str(m), "--remove", "base_link_link1_joint"])
        for step, argv in (("propose", ["joint", str(m), "--name", "hinge", "--type", "revolute", "--parent",
                                        "base_link", "--child", "link1", "--propose", "--limits",
                                        f"{j.lower} {j.upper}"]),
                           ("refine", ["refine", str(m), "--no-tighten"]),
                           ("check", ["check", str(m), "--json", str(tmp / "c.json")])):
            t = time.perf_counter()
            _, r[f"{step}_out"] = run(argv)
            r[f"t_{step}"] = time.perf_counter() - t
            r[step] = json.loads((tmp / "c.json").read_text()) if step == "check" else _line(
                Project.load(m).joint("hinge"))
    elif sec == "stapler":
        from test_faom_cli import walkthrough

        old = os.getcwd()
        os.chdir(tmp)
        try:
            r["steps"] = []
            for i, (argv, _) in enumerate(walkthrough((tree / "README.md").read_text(), "```\nF=.venv/bin/faom\n",
                                                      "$F")):
                argv = [a.replace("../shared/real", str(real)) for a in argv]
                if argv[0] in ("views", "animate", "export"):
                    continue
                extra = ["--json", str(tmp / f"check_{i:02d}.json")] if argv[0] == "check" else []
                t = time.perf_counter()
                rc, out = run(argv + extra)
                st = {"argv": argv, "rc": rc, "t": time.perf_counter() - t, "out": out}
                if argv[0] == "check":
                    st["check"] = json.loads((tmp / f"check_{i:02d}.json").read_text())
                if argv[0] in ("joint", "refine"):
                    st["joint"] = _line(Project.load(tmp / "st1").joint("hinge"))
                r["steps"].append(st)
        finally:
            os.chdir(old)
    elif sec == "drum":
        from faom.refine import RefineOptions, perturb, refine_joint
        from faom.sweep import Sweeper
        from reart_data.model import ArticulatedModel

        model = ArticulatedModel.from_urdf(real / "articulated_dev" / "coffee_machine_102145" / "mobility.urdf")
        sw = Sweeper(model, "joint_3", n_points=1500)
        j = model.joints["joint_3"]
        T = model.link_poses({n: 0.0 for n in model.movable_joints})[j.parent] @ j.T_parent_joint
        og, ag = perturb(T[:3, 3], T[:3, :3] @ j.axis, sw.diag, np.random.default_rng(0))
        r["seed0"] = _fit(refine_joint(sw, "revolute", og, ag, j.lower, j.upper, RefineOptions(tighten=False)))
    elif sec == "cap":
        from test_faom_recovery import _marker_cap

        from faom.check import check_line
        from faom.refine import RefineOptions, refine_joint

        sw, p, a, _ = _marker_cap(real)
        e = np.cross(a, [0.0, 0.0, 1.0])
        e /= np.linalg.norm(e)
        good = check_line(sw, "cap", "continuous", p, a, 0.0, 2 * np.pi)
        r["good"] = [good.pen, good.gap, good.rating]
        for k, start in enumerate((p, p + 0.003 * e)):
            r[f"fit{k}"] = _fit(refine_joint(sw, "continuous", start, a, 0.0, 2 * np.pi,
                                             RefineOptions(tighten=False)))
    elif sec.startswith("rec:"):
        from faom.recovery import recover_model

        name, seed = sec[4:].split("@")
        folder = "articulated" if (real / "articulated" / name).exists() else "articulated_dev"
        rows = recover_model(real / folder / name / "mobility.urdf", tmp, seed=int(seed))
        r["rows"] = [{**x.__dict__, "result": x.result} for x in rows]
    else:
        raise SystemExit(f"unknown section {sec!r}")
    return r


def record(tree: Path, out: Path, sections: list[str]) -> None:
    """Run the sections with the faom of ``tree`` (imported from it) and write ``out``."""
    # bench/faom.py would shadow the package: the tree (and its tests, for their helpers) first
    here = Path(__file__).resolve().parent
    sys.path[:] = [str(tree.resolve()), str(tree.resolve() / "tests")] + [
        p for p in sys.path if Path(p or ".").resolve() != here]
    import faom

    if not Path(faom.__file__).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"faom is imported from {faom.__file__}, not {tree}: set PYTHONPATH={tree}")
    real = Path(os.environ.get("REART_REAL_DATA", "../shared/real")).resolve()
    res = json.loads(out.read_text()) if out.exists() else {}
    for sec in sections:
        t, c = time.perf_counter(), time.process_time()
        tmp = Path(tempfile.mkdtemp(prefix="faom_refine_bench_"))
        try:
            r = _section(sec, tree.resolve(), real, tmp)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        r["t"], r["cpu"] = time.perf_counter() - t, time.process_time() - c
        print(f"{sec}: {r['t']:.1f} s wall, {r['cpu']:.1f} s CPU", file=sys.stderr, flush=True)
        res[sec] = r
        out.write_text(json.dumps(res, indent=1, default=float))


def _same_lines(a: str, b: str) -> bool:
    """The same printed lines, but those naming a temporary path."""
    def keep(s):
        return [x for x in s.splitlines() if tempfile.gettempdir() not in x]

    return keep(a) == keep(b)


def _cmp_line(j1: dict, j2: dict, tag: str) -> str:
    o1, a1, o2, a2 = (np.array(j[k]) for j in (j1, j2) for k in ("origin", "axis"))
    ang = float(np.degrees(np.arccos(min(1.0, abs(a1 @ a2) / np.linalg.norm(a1) / np.linalg.norm(a2)))))
    lim = max(abs((j1.get(k) or 0.0) - (j2.get(k) or 0.0)) for k in ("lower", "upper"))
    out = f"| {tag} | origin {np.abs(o1 - o2).max():.1e} | axis {ang:.1e} deg | limits {lim:.1e} |"
    if "rb" in j1:
        out += (f" check {j1['rb']:.6g} -> {j1['ra']:.6g} / {j2['rb']:.6g} -> {j2['ra']:.6g} | kept, ambiguous, "
                f"notes same: {(j1['kept'], j1['amb'], j1['notes']) == (j2['kept'], j2['amb'], j2['notes'])} |")
    return out


def _cmp_check(c1: dict, c2: dict, tag: str) -> list[str]:
    out = []
    for r1, r2 in zip(c1["joints"], c2["joints"], strict=True):
        figs = " | ".join(f"{k} {r1[k]:.6g} / {r2[k]:.6g}" for k in ("pen", "gap", "volume", "rating"))
        out.append(f"| {tag} check {r1['joint']} | {figs} | ok {r1['ok']}/{r2['ok']} |")
    return out


def _differ(x, y) -> bool:
    if isinstance(x, float) and isinstance(y, float):
        return not (x == y or (np.isnan(x) and np.isnan(y)))
    return x != y


def compare(before: Path, after: Path) -> None:
    a, b = json.loads(before.read_text()), json.loads(after.read_text())
    for sec in [s for s in a if s in b]:
        ra, rb = a[sec], b[sec]
        print(f"## {sec}: {ra['t']:.0f} -> {rb['t']:.0f} s wall, {ra.get('cpu', float('nan')):.0f} -> "
              f"{rb.get('cpu', float('nan')):.0f} s CPU")
        lines = []
        if sec == "box2":
            lines.append(" ".join(f"{k} {ra['t_' + k]:.0f} -> {rb['t_' + k]:.0f} s;" for k in ("propose", "refine",
                                                                                                  "check")))
            lines += [_cmp_line(ra[k], rb[k], f"box2 {k}") for k in ("propose", "refine")]
            lines.append(f"outputs same: {all(_same_lines(ra[k], rb[k]) for k in ('propose_out', 'refine_out'))}")
            lines += _cmp_check(ra["check"], rb["check"], "box2")
        elif sec == "stapler":
            for s1, s2 in zip(ra["steps"], rb["steps"], strict=True):
                lines.append(f"{s1['argv'][0]}: rc {s1['rc']}/{s2['rc']}, {s1['t']:.0f} -> {s2['t']:.0f} s, output "
                             f"same: {_same_lines(s1['out'], s2['out'])}")
                if "joint" in s1:
                    lines.append(_cmp_line(s1["joint"], s2["joint"], f"stapler {s1['argv'][0]}"))
                if "check" in s1:
                    lines += _cmp_check(s1["check"], s2["check"], "stapler")
        elif sec in ("drum", "cap"):
            for k in [k for k in ra if k not in ("t", "cpu")]:
                lines.append(_cmp_line(ra[k], rb[k], f"{sec} {k}") if isinstance(ra[k], dict)
                             else f"{k}: {ra[k]} / {rb[k]}")
        elif sec.startswith("rec:"):
            for r1, r2 in zip(ra["rows"], rb["rows"], strict=True):
                diff = [k for k in r1 if _differ(r1[k], r2[k])]
                lines.append(f"| {sec} {r1['joint']} | axis {r1['axis_deg']:.6g} / {r2['axis_deg']:.6g} deg | dist "
                             f"{r1['dist']:.6g} / {r2['dist']:.6g} | check {r1['rating_before']:.6g} -> "
                             f"{r1['rating_after']:.6g} / {r2['rating_before']:.6g} -> {r2['rating_after']:.6g} | "
                             f"fields that differ: {diff or 'none'} |")
        print("\n".join("  " + x for x in lines))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="record the sections' outputs and times with the faom of a tree")
    r.add_argument("tree", type=Path, help="the source tree faom is imported from (its tests/ and README.md too)")
    r.add_argument("out", type=Path, help="JSON file (sections already in it are replaced)")
    r.add_argument("sections", nargs="?", default=SECTIONS, help=f"comma-separated (default {SECTIONS})")
    c = sub.add_parser("compare", help="compare two recordings")
    c.add_argument("before", type=Path)
    c.add_argument("after", type=Path)
    args = ap.parse_args()
    if args.cmd == "record":
        record(args.tree, args.out, args.sections.split(","))
    else:
        compare(args.before, args.after)
    return 0


if __name__ == "__main__":
    sys.exit(main())
