"""Bad input through the command lines: one line naming the file and the fault, exit 2, no traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

BOX_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"


def _urdf(mesh: str) -> str:
    return (f'<robot name="r"><link name="base"><visual><geometry><mesh filename="{mesh}"/></geometry>'
            "</visual></link></robot>")


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "reart_data.cli", *args], capture_output=True, text=True,
                          timeout=120)


def _assert_one_line_error(proc: subprocess.CompletedProcess, *needles: str) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("reart-data: error:")]
    assert len(errors) == 1, proc.stderr
    for needle in needles:
        assert needle in errors[0], errors[0]


@pytest.mark.parametrize("case", ["escape", "absolute", "missing", "malformed", "bomb", "nan", "nofaces"])
def test_bad_urdf(tmp_path: Path, case: str):
    model = tmp_path / "model"
    model.mkdir()
    (model / "box.obj").write_text(BOX_OBJ)
    (tmp_path / "outside.obj").write_text(BOX_OBJ)
    urdf = model / "model.urdf"
    expect = {"escape": "leaves the model folder", "absolute": "model folder", "missing": "does not exist",
              "malformed": "XML", "bomb": "entity", "nan": "NaN", "nofaces": "no faces"}[case]
    if case == "escape":
        urdf.write_text(_urdf("../outside.obj"))
    elif case == "absolute":
        urdf.write_text(_urdf(str(tmp_path / "outside.obj")))
    elif case == "missing":
        urdf.write_text(_urdf("nothere.obj"))
    elif case == "malformed":
        urdf.write_text("<robot name='r'><link name='base'>")
    elif case == "bomb":
        lol = "".join(f'<!ENTITY l{i} "{f"&l{i - 1};" * 10 if i else "lol"}">' for i in range(9))
        urdf.write_text(f'<?xml version="1.0"?><!DOCTYPE robot [{lol}]><robot name="&l8;"></robot>')
    elif case == "nan":
        (model / "box.obj").write_text(BOX_OBJ.replace("v 0 0 1", "v 0 0 nan"))
        urdf.write_text(_urdf("box.obj"))
    elif case == "nofaces":
        (model / "box.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
        urdf.write_text(_urdf("box.obj"))
    proc = run_cli("inspect", str(urdf))
    # the line names the faulty file by its full path (the mesh where the mesh is bad), then the fault
    culprit = model / ("box.obj" if case in ("nan", "nofaces") else "model.urdf")
    _assert_one_line_error(proc, expect)
    line = next(x for x in proc.stderr.splitlines() if x.startswith("reart-data: error:"))
    assert line.startswith(f"reart-data: error: {culprit}: "), line


def test_bad_depth_images(tmp_path: Path, real_data: Path):
    import cv2

    src = real_data / "backgrounds" / "ucn_tabletop"
    folder = tmp_path / "ucn"
    folder.mkdir()
    (folder / "camera_params.json").write_bytes((src / "camera_params.json").read_bytes())
    (folder / "000000-color.png").write_bytes((src / "000000-color.png").read_bytes())
    depth = cv2.imread(str(src / "000000-depth.png"), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(folder / "000000-depth.png"), (depth // 10).astype(np.uint8))  # wrong dtype
    _assert_one_line_error(run_cli("inspect", str(folder / "000000-depth.png")), "000000-depth.png", "8")
    cv2.imwrite(str(folder / "000000-depth.png"), depth[:240, :320])                # wrong size
    _assert_one_line_error(run_cli("inspect", str(folder / "000000-depth.png")), "000000")
    (folder / "000000-depth.png").write_bytes(b"not a png")                        # corrupt
    _assert_one_line_error(run_cli("inspect", str(folder / "000000-depth.png")), "000000-depth.png")


def test_good_inputs_summarise(real_data: Path):
    proc = run_cli("inspect", str(real_data / "articulated" / "stapler_103299" / "mobility.urdf"))
    assert proc.returncode == 0 and "revolute" in proc.stdout
    proc = run_cli("inspect", str(real_data / "backgrounds" / "ucn_tabletop" / "000000-depth.png"))
    assert proc.returncode == 0 and "median" in proc.stdout


def test_inspect_finds_a_reart_frame_by_its_folder_or_any_of_its_files():
    """A bundled reart frame is one frame whether named by its folder, frame.json or an image."""
    frame = Path(__file__).resolve().parents[1] / "assets" / "backgrounds" / "frames" / "synthetic_desk_01"
    outs = set()
    for p in (frame, frame / "frame.json", frame / "depth.png", frame / "color.png"):
        proc = run_cli("inspect", str(p))
        assert proc.returncode == 0, (p, proc.stderr)
        outs.add(proc.stdout)
    assert len(outs) == 1 and "synthetic_desk_01: 640x480" in outs.pop()
