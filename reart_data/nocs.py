"""Normalised coordinate spaces: per-part NPCS ("part NOCS") and whole-object NAOCS.

A :class:`NocsNorm` is the affine map ``p' = (p - c) / d + 0.5`` where ``c`` is the centre and ``d``
the diagonal length of the tight axis-aligned box of a point set (ANCSH's NPCS; the seed's
``norm_factors`` are ``1 / d``). Every point of the set then lies in ``[0, 1]^3``: on the box's
longest axis it spans ``0.5 +- extent / (2 d)``, never the full ``[0, 1]`` (that would need a
cube of side ``d``, i.e. a degenerate set). NOCS coordinates are unitless; ``c`` and ``d`` are in
the units of the frame the points were given in (metres, or a PartNet-Mobility model's own units).

For an :class:`~reart_data.model.ArticulatedModel` the part norms are taken over each part's
vertices at the rest state in the model frame, the object norm (NAOCS) over all parts at rest;
see ``ArticulatedModel.part_norms``, ``object_norm`` and ``T_nocs_link``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True, eq=False)
class NocsNorm:
    """NOCS normalisation of one point set in one frame.

    ``center`` (3,) and ``extents`` (3,) of the tight axis-aligned box and ``diagonal`` = its
    diagonal length ``d``, all in the frame's units.
    """

    center: np.ndarray
    diagonal: float
    extents: np.ndarray

    def __post_init__(self) -> None:
        center = np.asarray(self.center, dtype=float).reshape(3)
        extents = np.asarray(self.extents, dtype=float).reshape(3)
        diagonal = float(self.diagonal)
        if not (np.isfinite(center).all() and np.isfinite(extents).all() and np.isfinite(diagonal)):
            raise ValueError("NOCS normalisation with non-finite values")
        if diagonal <= 0.0:
            raise ValueError(f"NOCS normalisation needs a positive diagonal, got {diagonal}")
        for arr in (center, extents):
            arr.setflags(write=False)
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "extents", extents)
        object.__setattr__(self, "diagonal", diagonal)

    @classmethod
    def from_bounds(cls, lower: np.ndarray, upper: np.ndarray) -> NocsNorm:
        """Normalisation of the box ``[lower, upper]`` (each (3,), frame units)."""
        lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        extents = upper - lower
        if np.any(extents < 0):
            raise ValueError(f"box bounds out of order: {lower} > {upper}")
        return cls(center=(lower + upper) / 2.0, diagonal=float(np.linalg.norm(extents)), extents=extents)

    @classmethod
    def from_points(cls, points: np.ndarray) -> NocsNorm:
        """Normalisation of the tight axis-aligned box of (N, 3) points."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if len(points) == 0:
            raise ValueError("NOCS normalisation of an empty point set")
        return cls.from_bounds(points.min(axis=0), points.max(axis=0))

    @property
    def norm_factor(self) -> float:
        """``1 / d``, as the seed's ``urdf_metas.json`` ``norm_factors`` (per frame unit)."""
        return 1.0 / self.diagonal

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) lower and upper corners of the box, frame units."""
        return np.stack([self.center - self.extents / 2.0, self.center + self.extents / 2.0])

    @property
    def nocs_bounds(self) -> np.ndarray:
        """(2, 3) the box in NOCS: ``0.5 -+ extents / (2 d)`` (inside ``[0, 1]^3``)."""
        half = self.extents / (2.0 * self.diagonal)
        return np.stack([0.5 - half, 0.5 + half])

    @cached_property
    def T_nocs_frame(self) -> np.ndarray:
        """4x4 affine map from frame points to NOCS: ``diag(1/d) | 0.5 - c/d``."""
        T = np.eye(4)
        T[:3, :3] /= self.diagonal
        T[:3, 3] = 0.5 - self.center / self.diagonal
        T.setflags(write=False)
        return T

    @cached_property
    def T_frame_nocs(self) -> np.ndarray:
        """4x4 inverse of :attr:`T_nocs_frame`: NOCS -> frame points."""
        T = np.eye(4)
        T[:3, :3] *= self.diagonal
        T[:3, 3] = self.center - 0.5 * self.diagonal
        T.setflags(write=False)
        return T

    def to_nocs(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) frame points -> NOCS coordinates."""
        return (np.asarray(points, dtype=float) - self.center) / self.diagonal + 0.5

    def from_nocs(self, nocs: np.ndarray) -> np.ndarray:
        """(..., 3) NOCS coordinates -> frame points."""
        return (np.asarray(nocs, dtype=float) - 0.5) * self.diagonal + self.center


def norms_from_urdf_meta(meta: Mapping) -> list[NocsNorm]:
    """Norms of one entry of the seed's ``urdf_metas.json`` from its ``corner_pts``.

    Index 0 is the whole object, index ``i`` the link ``link_names[i - 1]``. The corners are in the
    raw scanned-mesh frame (not the URDF frame, which the entry's ``joint_xyz`` uses), so only the
    frame-independent parts (``diagonal``, ``norm_factor``, the extents up to an axis permutation)
    compare with a model loaded from the URDF. The returned ``norm_factor`` equal the entry's
    ``norm_factors``.
    """
    corners: Sequence = meta["corner_pts"]
    out = []
    for pair in corners:
        lo, hi = (np.asarray(c, dtype=float).reshape(3) for c in pair)
        out.append(NocsNorm.from_bounds(np.minimum(lo, hi), np.maximum(lo, hi)))
    return out
