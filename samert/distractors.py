"""Placing rigid distractors (``reart_data.distractors`` reads their library): each is prepared
like a model (its one link, its convex pieces: the package's, else decomposed) and dropped with
the same physics beside the articulated models (``samert.placement``).

Size: a distractor's size (rest-box diagonal, metres) is its library's ``diagonal_m`` times a
factor uniform in the job's ``distractors.size_factor``, so it is drawn at ``size / diagonal``
metres per URDF unit (1 for a scan in metres whose ``diagonal_m`` is its mesh's).
"""

from __future__ import annotations

import dataclasses

from reart_data.distractors import (  # noqa: F401  (re-exported: one reader, in the core)
    CATEGORY,
    FORMAT,
    KIND,
    DistractorEntry,
    index_path,
    load_distractors,
)
from reart_data.errors import InputError


def size_range(entry: DistractorEntry, size_factor: tuple[float, float] | list[float]) -> tuple[float, float]:
    """The distractor's size range (rest-box diagonal, metres): ``diagonal_m`` times ``size_factor``."""
    return entry.diagonal_m * float(size_factor[0]), entry.diagonal_m * float(size_factor[1])


def prepare_distractor(entry: DistractorEntry, size_factor, params, cache=None):
    """A distractor ready to place (``samert.placement.PreparedModel``: its one link, its convex
    pieces, its size range), loaded the way a model is (``placement.prepare_model``)."""
    from .placement import prepare_model

    own = dataclasses.replace(params, size_m={CATEGORY: size_range(entry, size_factor)})
    prep = prepare_model(entry.model_entry(), own, cache)
    if prep.model.joints or len(prep.model.links) != 1:  # the index check reads the XML: the model agrees
        raise InputError("a distractor is one rigid link", entry.urdf)
    return prep
