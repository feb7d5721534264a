"""Label real RGB-D videos of articulated objects (``reart-data label-sequence``; ``docs/track.md``).

``fit``        coarse pose from >= 3 click pairs; robust ICP over the base pose and the joint states
               through the kinematic chain, limits kept; the fit's quality (residual, inlier share)
``propagate``  camera motion by RGB-D odometry, composed and re-anchored; per-frame touch-up; flags;
               corrections on any frame
``output``     labelled frames (one or several objects) as shard samples (docs/labels.md), marked ``real``
``clicks``     click files (``--clicks @FILE``): the pairs and the joint states they assume
``page``       ``reart-data click-pairs``: click the pairs in the browser, see the fit, save a click file

Reads frames through :mod:`reart_data.rgbd` layouts and models through :mod:`reart_data.model`;
renders with :mod:`reart_data.render`. Imports neither ``faom`` nor ``samert``.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .fit import FitResult, FitSettings, ModelFitter, coarse_pose
from .propagate import Correction, FrameLabel, SequenceLabeller, TrackSettings

__all__ = ["Correction", "FitResult", "FitSettings", "FrameLabel", "ModelFitter", "SequenceLabeller",
           "TrackSettings", "coarse_pose", "parse_clicks", "parse_correction"]


def _floats(text: str, n: int, what: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != n or not all(np.isfinite(vals)):
        raise InputError(f"{what}: expected {n} comma-separated numbers, got {text!r}")
    return vals


def parse_clicks(texts: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """``["u,v:x,y,z", ...]`` (pixel; model-frame point in metres) -> ``(pixels (N, 2), points (N, 3))``."""
    uv, xyz = [], []
    for t in texts:
        a, sep, b = str(t).partition(":")
        if not sep:
            raise InputError(f"click {t!r}: expected u,v:x,y,z (pixel, then the model point in metres)")
        uv.append(_floats(a, 2, f"click {t!r} pixel"))
        xyz.append(_floats(b, 3, f"click {t!r} model point"))
    if len(uv) < 3:
        raise InputError(f"need at least 3 clicks (u,v:x,y,z), got {len(uv)}")
    return np.array(uv), np.array(xyz)


def parse_states(texts: list[str]) -> dict[str, float]:
    """``["name=value", ...]`` -> joint states (radians, or model units for prismatic joints)."""
    out = {}
    for t in texts:
        name, sep, value = str(t).partition("=")
        if not sep or not name:
            raise InputError(f"joint state {t!r}: expected NAME=VALUE")
        out[name] = _floats(value, 1, f"joint state {t!r}")[0]
    return out


def parse_correction(text: str) -> tuple[int, Correction]:
    """``"K:u,v:x,y,z;u,v:x,y,z;u,v:x,y,z"`` (new clicks on frame K) or ``"K:NAME=VALUE[,NAME=VALUE]"``
    (joint states on frame K) or ``"K:@FILE"`` (a click file, :mod:`.clicks`); K indexes the labelled
    frames from 0."""
    k_text, sep, rest = str(text).partition(":")
    try:
        k = int(k_text)
    except ValueError:
        k = -1
    if not sep or k < 0 or not rest:
        raise InputError(f"correction {text!r}: expected K:CLICKS (u,v:x,y,z;...) or K:NAME=VALUE[,...]")
    if rest.startswith("@"):
        from .clicks import load_clicks

        clicks, states = load_clicks(rest[1:])
        uv, xyz = parse_clicks(clicks)
        return k, Correction(uv, xyz, parse_states(states))
    if "=" in rest:
        return k, Correction(q=parse_states(rest.split(",")))
    uv, xyz = parse_clicks(rest.split(";"))
    return k, Correction(uv, xyz)
