"""Object sizes per category: the one table FAOM, SAMERT and the tests read.

A size is the diagonal of the object's rest-state tight axis-aligned box in its model frame
(``ArticulatedModel.object_norm.diagonal``), in metres. Three ranges per category, for three questions:

- ``placed``: the sizes SAMERT gives an instance on a desk (``samert.placement.PlacementParams``
  and the job config's ``placement.size_m`` default to :data:`PLACED_SIZE_M`); desktop scale.
- ``plausible``: every size a real object of the category can have; FAOM's unit check
  (``faom.templates.Template.size_range_m``) calls a scan outside it a unit mistake (a diagonal a
  thousand times off), so it is wide.
- ``bundled``: the sizes the bundled models of the category are built at (``assets/shapes.py``,
  ``tests/test_assets.py`` checks them); SAMERT rescales them to ``placed`` anyway.

``default`` is the entry of a category without one of its own.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CategorySize:
    """Size ranges (rest-state box diagonal, metres, ``(smallest, largest)``) of one category."""

    placed: tuple[float, float] | None
    plausible: tuple[float, float]
    bundled: tuple[float, float] | None = None


SIZES: dict[str, CategorySize] = {
    # the bundled (ReArt-48) categories
    "box": CategorySize((0.10, 0.25), (0.03, 1.0), (0.18, 0.33)),
    "stapler": CategorySize((0.10, 0.20), (0.03, 0.5), (0.12, 0.20)),
    "cutter": CategorySize((0.12, 0.18), (0.03, 0.5), (0.12, 0.19)),
    "drawer": CategorySize((0.20, 0.40), (0.03, 1.5), (0.30, 0.46)),
    "scissors": CategorySize((0.12, 0.20), (0.03, 0.5), (0.13, 0.22)),
    # PartNet-Mobility categories of the real test data
    "storagefurniture": CategorySize((0.20, 0.40), (0.1, 3.0)),
    "table": CategorySize((0.20, 0.40), (0.1, 3.0)),
    "refrigerator": CategorySize(None, (0.2, 3.0)),
    "microwave": CategorySize(None, (0.1, 2.0)),
    "laptop": CategorySize((0.25, 0.40), (0.1, 1.0)),
    "eyeglasses": CategorySize((0.12, 0.17), (0.05, 0.5)),
    "trashcan": CategorySize((0.15, 0.30), (0.1, 2.0)),
    "partnet_box": CategorySize(None, (0.05, 2.0)),
    "partnet_stapler": CategorySize(None, (0.05, 0.5)),
    # any other category (FAOM's generic template)
    "default": CategorySize((0.10, 0.30), (0.005, 5.0)),
}

#: Placed size range per category (SAMERT's default ``size_m``), ``default`` included.
PLACED_SIZE_M: dict[str, tuple[float, float]] = {k: v.placed for k, v in SIZES.items() if v.placed is not None}


def plausible_size(category: str) -> tuple[float, float]:
    """The plausible size range of a category (the ``default`` one for others)."""
    return SIZES.get(category, SIZES["default"]).plausible
