"""How objects look: random lights, texture augmentation, brightness matching.

Lights are directional, in the camera frame (the direction the light travels), with linear RGB
colours, plus an ambient term, as in the paper. Texture augmentation (the paper's, after
Borrego et al.) replaces an instance's albedo by a flat colour, a colour gradient, a
checkerboard or Perlin-like noise, evaluated per vertex in the part's own frame (no UVs needed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scene import LightSpec

TEXTURE_KINDS = ("flat", "gradient", "checker", "noise")


@dataclass
class LightParams:
    """Ranges the lights are drawn from."""

    count: tuple[int, int] = (1, 3)                  # directional lights per image
    intensity: tuple[float, float] = (0.4, 0.9)
    ambient: tuple[float, float] = (0.25, 0.5)
    color_jitter: float = 0.25                       # max deviation of each channel from white
    max_angle_from_view_deg: float = 70.0            # lights come from the camera's side of the scene


def sample_lights(rng: np.random.Generator, p: LightParams
                  ) -> tuple[list[LightSpec], tuple[float, float, float]]:
    """Random directional lights (camera frame) and an ambient colour."""
    lights = []
    for _ in range(int(rng.integers(p.count[0], p.count[1] + 1))):
        # A direction within a cone around the view direction (+z), biased to come from above (-y).
        theta = np.deg2rad(rng.uniform(0, p.max_angle_from_view_deg))
        phi = rng.uniform(0, 2 * np.pi)
        d = np.array([np.sin(theta) * np.cos(phi), abs(np.sin(theta) * np.sin(phi)), np.cos(theta)])
        color = np.clip(1.0 - rng.uniform(0, p.color_jitter, 3), 0, 1)
        lights.append(LightSpec(tuple(d / np.linalg.norm(d)), tuple(color), float(rng.uniform(*p.intensity))))
    a = float(rng.uniform(*p.ambient))
    ambient = tuple(np.clip(a * (1.0 - rng.uniform(0, p.color_jitter / 2, 3)), 0, 1))
    return lights, ambient


def sample_texture(rng: np.random.Generator, kinds: tuple[str, ...] = TEXTURE_KINDS) -> dict:
    """A texture-augmentation spec (JSON-able): kind, colours, scale (metres), seed."""
    kind = str(rng.choice(list(kinds)))
    return {
        "kind": kind,
        "colors": rng.integers(0, 256, (2, 3)).tolist(),
        "direction": (rng.normal(size=3) / 1.0).tolist(),
        "cell_m": float(rng.uniform(0.01, 0.04)),
        "seed": int(rng.integers(0, 2**31 - 1)),
    }


def _value_noise(points: np.ndarray, cell: float, seed: int) -> np.ndarray:
    """Smooth 3D value noise in [0, 1] at (N, 3) points, two octaves (a Perlin-like texture)."""
    out = np.zeros(len(points))
    amp_sum = 0.0
    for octave, amp in ((1.0, 1.0), (2.0, 0.5)):
        g = points / (cell / octave)
        i0 = np.floor(g).astype(np.int64)
        f = g - i0
        f = f * f * (3 - 2 * f)
        acc = np.zeros(len(points))
        for corner in np.ndindex(2, 2, 2):
            c = i0 + np.array(corner)
            h = (c[:, 0] * 73856093) ^ (c[:, 1] * 19349663) ^ (c[:, 2] * 83492791) ^ (seed * 2654435761)
            v = (h & 0xFFFF) / 65535.0
            w = np.prod(np.where(np.array(corner) == 1, f, 1 - f), axis=1)
            acc += w * v
        out += amp * acc
        amp_sum += amp
    return out / amp_sum


def texture_colors(vertices_m: np.ndarray, spec: dict) -> np.ndarray:
    """(N, 4) uint8 vertex colours of a texture spec at vertices in metres (the part's frame)."""
    c0, c1 = (np.asarray(c, float) for c in spec["colors"])
    v = np.asarray(vertices_m, float)
    kind = spec["kind"]
    if kind == "flat":
        t = np.zeros(len(v))
    elif kind == "gradient":
        d = np.asarray(spec["direction"], float)
        s = v @ (d / np.linalg.norm(d))
        t = (s - s.min()) / max(np.ptp(s), 1e-9)
    elif kind == "checker":
        t = (np.floor(v / spec["cell_m"]).astype(np.int64).sum(axis=1) % 2).astype(float)
    elif kind == "noise":
        t = _value_noise(v, spec["cell_m"] * 2, int(spec["seed"]))
    else:
        raise ValueError(f"unknown texture kind {kind!r}; choose one of {TEXTURE_KINDS}")
    rgb = c0[None] * (1 - t[:, None]) + c1[None] * t[:, None]
    return np.concatenate([np.clip(np.rint(rgb), 0, 255), np.full((len(v), 1), 255)], axis=1).astype(np.uint8)


def match_brightness(rgb_obj: np.ndarray, obj_mask: np.ndarray, rgb_bg: np.ndarray, strength: float = 0.5
                     ) -> np.ndarray:
    """Pull the objects' mean brightness towards the background's (gain limited to [0.6, 1.6])."""
    if not obj_mask.any():
        return rgb_obj
    obj = rgb_obj[obj_mask].astype(np.float32).mean()
    bg = rgb_bg.astype(np.float32).mean()
    gain = float(np.clip((bg / max(obj, 1.0)) ** strength, 0.6, 1.6))
    out = rgb_obj.astype(np.float32)
    out[obj_mask] *= gain
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)
