"""Click files: the pairs of ``--clicks`` (and the joint states they assume) in a text file.

One pair a line, ``U,V:X,Y,Z`` exactly as ``--clicks`` takes it (pixel, then the model-frame point,
metres); ``NAME=VALUE`` lines are the joint states the model points are at (as ``--joint``); ``#``
starts a comment. ``reart-data click-pairs`` writes one, ``--clicks @FILE`` (and ``--correct
K:@FILE``) reads it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import atomic_write_text


def load_clicks(path: str | Path) -> tuple[list[str], list[str]]:
    """``(clicks, joint_states)``: the ``U,V:X,Y,Z`` and ``NAME=VALUE`` lines of a click file."""
    path = Path(path)
    if not path.is_file():
        raise InputError("click file does not exist", path)
    clicks, states = [], []
    for n, raw in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if ":" in line:
            clicks.append(line)
        elif "=" in line:
            states.append(line)
        else:
            raise InputError(f"line {n}: expected U,V:X,Y,Z or NAME=VALUE, got {line!r}", path)
    return clicks, states


def save_clicks(path: str | Path, pixels: np.ndarray, model_points: np.ndarray,
                states: Mapping[str, float] | None = None, comments: Sequence[str] = ()) -> None:
    """Write a click file atomically: ``pixels`` (N, 2) (u, v), ``model_points`` (N, 3) model frame,
    metres; ``states`` the joint states the points are at (written only where they matter)."""
    lines = [f"# {c}" for c in comments]
    lines += [f"{name}={value:.6f}" for name, value in (states or {}).items()]
    lines += [f"{u:.1f},{v:.1f}:{x:.6f},{y:.6f},{z:.6f}"
              for (u, v), (x, y, z) in zip(np.asarray(pixels, float), np.asarray(model_points, float), strict=True)]
    atomic_write_text(path, "\n".join(lines) + "\n")


def expand_clicks(texts: Sequence[str]) -> tuple[list[str], list[str]]:
    """``--clicks`` arguments with every ``@FILE`` replaced by its pairs; the joint states the files
    give come back apart (``--joint`` given on the command line wins over them)."""
    clicks, states = [], []
    for t in texts:
        if str(t).startswith("@"):
            c, s = load_clicks(str(t)[1:])
            clicks += c
            states += s
        else:
            clicks.append(str(t))
    return clicks, states
