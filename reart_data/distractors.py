"""The distractor library: rigid scanned objects (a cup, a marker, soap...) that jobs drop beside
the articulated models as the real clutter of a desk (``samert.distractors`` places them). In the
labels they are of the **distractor kind**: masks and a pose, never parts, joints or NOCS
(``docs/labels.md``); the exports name them so (``docs/exports.md``).

A distractor library is one index file (``index.json``; a folder holding one is read the same)::

    {"format": "reart.assets.distractors/1",
     "distractors": [{"id": "blue_cup", "urdf": "blue_cup/model.urdf", "diagonal_m": 0.145,
                      "description": "...", "source": "...", "license": "..."}, ...]}

``urdf`` is relative to the index's folder and must stay inside it; each is a single-link URDF
package (one link with a visual mesh, no joints) whose collision meshes are convex pieces (else
its visual mesh is decomposed, as for any model: ``reart_data.collision``). ``diagonal_m`` is the
object's real size: the diagonal of its rest box in metres (a job draws sizes around it).

Every problem of the index is one :class:`~reart_data.errors.InputError` naming the index (a
missing file, another format, a bad entry, a URDF with joints or several links).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

from .errors import InputError
from .io import load_json_object
from .library import ModelEntry
from .urdf import parse_xml

log = logging.getLogger(__name__)

FORMAT = "reart.assets.distractors/1"
INDEX = "index.json"
KIND = "distractor"        # the ``kind`` of a distractor's label entry (docs/labels.md)
CATEGORY = "distractor"    # their category in the exports and in placement (never an articulated one)


@dataclass(frozen=True)
class DistractorEntry:
    """One distractor of a library: its id, URDF (absolute) and real size (``diagonal_m``)."""

    id: str
    urdf: Path
    diagonal_m: float
    description: str = ""
    source: str = ""
    license: str = ""

    def model_entry(self) -> ModelEntry:
        """As a model library entry (category ``distractor``), for placement and the exports."""
        return ModelEntry(self.id, CATEGORY, self.urdf)


def index_path(library: str | Path) -> Path:
    """The index file of a distractor library given as the file or as its folder."""
    p = Path(library)
    return p / INDEX if p.is_dir() else p


def load_distractors(library: str | Path) -> list[DistractorEntry]:
    """Every distractor of a library (its index file, or a folder holding ``index.json``), sorted
    by id; one-line InputErrors naming the index (see the module docstring)."""
    path = index_path(library)
    if not path.is_file():
        raise InputError("distractor library not found (expected an index.json)", path)
    doc = load_json_object(path)
    if doc.get("format") != FORMAT:
        raise InputError(f"not a distractor index: format {doc.get('format')!r}, expected {FORMAT!r}", path)
    items = doc.get("distractors")
    if not isinstance(items, list) or not items:
        raise InputError("'distractors' must be a non-empty list", path)
    root = path.parent.resolve()
    out: dict[str, DistractorEntry] = {}
    for i, d in enumerate(items):
        where = f"distractors[{i}]"
        if not isinstance(d, dict):
            raise InputError(f"{where} must be an object", path)
        missing = [k for k in ("id", "urdf", "diagonal_m") if k not in d]
        if missing:
            raise InputError(f"{where} has no {', '.join(missing)}", path)
        id_, rel, diag = d["id"], d["urdf"], d["diagonal_m"]
        if not isinstance(id_, str) or not id_ or "/" in id_:
            raise InputError(f"{where}: 'id' must be a non-empty name without '/', got {id_!r}", path)
        if id_ in out:
            raise InputError(f"distractor id {id_!r} given twice", path)
        if isinstance(diag, bool) or not isinstance(diag, int | float) or not (math.isfinite(diag) and 0 < diag < 5):
            raise InputError(f"distractor {id_}: 'diagonal_m' must be a size in metres (0, 5), got {diag!r}", path)
        if not isinstance(rel, str) or Path(rel).is_absolute():
            raise InputError(f"distractor {id_}: 'urdf' must be a path relative to the index, got {rel!r}", path)
        urdf = (root / rel).resolve()
        if root not in urdf.parents:
            raise InputError(f"distractor {id_}: URDF path leaves the library folder", path)
        if not urdf.is_file():
            raise InputError(f"distractor {id_}: URDF {urdf} does not exist", path)
        _check_rigid(urdf, id_, path)
        text = {k: str(d.get(k, "")) for k in ("description", "source", "license")}
        out[id_] = DistractorEntry(id_, urdf, float(diag), **text)
    return sorted(out.values(), key=lambda e: e.id)


def _check_rigid(urdf: Path, id_: str, index: Path) -> None:
    """A distractor is one rigid link: no joints, one link (the URDF's XML only, no meshes read)."""
    try:
        robot = parse_xml(urdf)
    except InputError as e:
        raise InputError(f"distractor {id_}: {e.what}", index) from None
    joints = [j.get("name") for j in robot.findall("joint")]
    if joints:
        raise InputError(f"distractor {id_}: its URDF has joints ({', '.join(map(str, joints))}): a distractor "
                         "is one rigid link", index)
    links = robot.findall("link")
    if len(links) != 1:
        raise InputError(f"distractor {id_}: its URDF has {len(links)} links, a distractor has one", index)
    if links[0].find("visual") is None:
        raise InputError(f"distractor {id_}: its link has no visual geometry", index)
