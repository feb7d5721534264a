"""Category templates: canonical frame, rest state, part order and semantic names per category.

Why one module of ~600 lines: the built-in category table (one ``_add(Template(...))`` per
category, about 120 lines of data) stays beside the Template class and the user-template reader, so
that one file says what a category is. Move the table out if it grows.

A :class:`Template` says, for one category, how a model of it must look when it is exported:

- the *canonical frame* (where the origin is, which way is up and which way is front), proposed
  from the scan by ``faom init`` and kept in the project's annotation file;
- the *parts* as slots (:class:`PartSlot`): a semantic name, the joint type that connects it,
  the slot of its parent, how many of it a model may have, what joint state 0 means (the rest
  state) and what a positive state does;
- the *kinematic structure* that follows: the ReArt-48 categories (``box``, ``stapler``,
  ``cutter``, ``drawer``, ``scissors``) as in the seed's ``urdf_metas.json`` (box: one revolute
  lid; stapler: one revolute arm; cutter: one prismatic blade; drawer: one or three prismatic
  drawers; scissors: two blades on one revolute pin, the root being one blade, neither a base),
  and the PartNet-Mobility categories of the real test data.

Exported link names follow ``urdf_metas.json``: the root is ``base_link`` (``link1`` for
scissors, whose root is a blade) and the other parts are ``link1``, ``link2``, ... in *part
order*: slots in template order, and inside one slot by canonical position (top to bottom, then
left to right, then front to back: z descending, y descending, x descending, of the part's box
centre at rest).

Any category: a category without a template gets the **generic template** (:data:`GENERIC`: a
root part and any number of other parts, any semantic names, any joint types, no frame rule
beyond the convention below), with a logged note; ``get_template(c, strict=True)`` refuses it
instead. **User templates** are read from YAML files or folders of them (:func:`load_templates`):
the paths in ``REART_FAOM_TEMPLATES`` (``os.pathsep``-separated), those registered with
:func:`add_template_path` (``faom --templates FILE|DIR``) and a project's own
``MODEL/templates.yaml`` (``faom init`` writes the user template it used there, so a project
stays readable without the user's file). The YAML schema is in :func:`load_templates`.

Canonical frame, all templates: right-handed, metres (or the model's normalised units), origin
at the centre of the object's tight axis-aligned box at rest (so NAOCS is centred), **z up**
(the object standing on the face it rests on), **x front** (per category below), y = z x x.
"""

from __future__ import annotations

import difflib
import logging
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from reart_data.categories import plausible_size
from reart_data.errors import InputError
from reart_data.io import load_yaml
from reart_data.model import JOINT_TYPES

log = logging.getLogger(__name__)

#: Canonical-frame convention shared by every template (see the module docstring).
FRAME_CONVENTION = ("origin at the centre of the tight box at rest; z up (the object stands on the face "
                    "it rests on); x front; y = z cross x")


@dataclass(frozen=True)
class PartSlot:
    """One kind of part in a template.

    ``semantic`` its name (also the semantic label written to the metadata); ``joint`` the joint
    type(s) allowed between it and its parent (None for the root slot); ``parent`` the semantic
    name of the parent slot; ``counts`` the allowed numbers of such parts (``None`` in the
    second element of a ``(min, None)`` pair means "any number from min"); ``rest`` what joint
    state 0 means; ``positive`` what a positive state does; ``axis_hint`` the joint axis in the
    canonical frame up to sign (checked at export within ``axis_tol_deg``; None: not checked);
    ``closed_at_rest`` whether state 0 must be the closed (smallest) configuration of the sweep.
    """

    semantic: str
    joint: tuple[str, ...] | None = None
    parent: str | None = None
    counts: tuple[int, ...] | tuple[int, None] = (1,)
    rest: str = ""
    positive: str = ""
    axis_hint: tuple[float, float, float] | None = None
    axis_tol_deg: float = 25.0
    closed_at_rest: bool = False
    synonyms: tuple[str, ...] = ()
    any_semantic: bool = False  # the generic template's "any other part" slot

    def count_ok(self, n: int) -> bool:
        """Whether ``n`` parts of this slot are allowed."""
        if len(self.counts) == 2 and self.counts[1] is None:
            return n >= self.counts[0]
        return n in self.counts

    def counts_text(self) -> str:
        if len(self.counts) == 2 and self.counts[1] is None:
            return f"{self.counts[0]} or more"
        return " or ".join(str(c) for c in self.counts)

    def matches(self, semantic: str) -> bool:
        s = semantic.lower()
        return s == self.semantic or s in self.synonyms or (self.any_semantic and bool(s))


@dataclass(frozen=True)
class Template:
    """A category template; see the module docstring. ``slots[0]`` is the root slot."""

    category: str
    description: str
    front: str
    slots: tuple[PartSlot, ...]
    size_range_m: tuple[float, float] = plausible_size("default")  # diagonal, m (reart_data.categories)
    source: str = "ReArt-48"
    aliases: tuple[str, ...] = field(default=())
    generic: bool = False  # the generic template (any parts, any joints): structure rules relaxed
    file: str | None = None  # the YAML file of a user template

    @property
    def root(self) -> PartSlot:
        return self.slots[0]

    @property
    def root_link(self) -> str:
        """Exported name of the root link (``base_link``, or ``link1`` when the root is no base)."""
        return "base_link" if self.root.semantic in ("base", "body", "frame") else "link1"

    def slot(self, semantic: str) -> PartSlot:
        """The slot whose semantic name (or synonym) is ``semantic`` (the generic template: the
        root slot for base / body / frame, else an "any part" slot named ``semantic``)."""
        for s in self.slots:
            if s.matches(semantic):
                return replace(s, semantic=semantic.lower()) if s.any_semantic else s
        names = ", ".join(s.semantic for s in self.slots)
        raise InputError(f"category {self.category!r} has no part {semantic!r} (its parts: {names})")

    def semantics(self) -> list[str]:
        return [s.semantic for s in self.slots]

    def slot_index(self, semantic: str) -> int:
        """Position of the slot of ``semantic`` in template order (part order)."""
        got = self.slot(semantic)
        for i, s in enumerate(self.slots):
            if s is got or (s.any_semantic and s.matches(semantic)):
                return i
        return len(self.slots)

    def describe(self) -> str:
        """Several lines for ``faom templates`` and the docs."""
        lines = [f"{self.category} ({self.source}{', ' + self.file if self.file else ''}): {self.description}",
                 f"  frame: {FRAME_CONVENTION}; front (+x): {self.front}"]
        for s in self.slots:
            if s.joint is None:
                syn = f" (or {', '.join(s.synonyms)})" if s.synonyms else ""
                lines.append(f"  - {s.semantic}{syn}: root" + (" (any semantic name may be the root)" if self.generic
                                                                else ""))
                continue
            if s.any_semantic:
                lines.append(f"  - any other part, any semantic name x {s.counts_text()}: "
                             f"{'/'.join(s.joint)} on any part; state 0 = {s.rest}")
                continue
            if s.joint == ("fixed",):
                lines.append(f"  - {s.semantic} x {s.counts_text()}: fixed to the {s.parent}")
                continue
            hint = "" if s.axis_hint is None else f", axis along {_axis_name(s.axis_hint)}"
            lines.append(f"  - {s.semantic} x {s.counts_text()}: {'/'.join(s.joint)} on {s.parent}{hint}; "
                         f"state 0 = {s.rest}; positive state {s.positive}")
        return "\n".join(lines)


def _axis_name(v) -> str:
    names = {(1, 0, 0): "x", (0, 1, 0): "y", (0, 0, 1): "z"}
    key = tuple(int(round(abs(c))) for c in v)
    return names.get(key, str(tuple(v)))


_REV = ("revolute",)
_PRI = ("prismatic",)

TEMPLATES: dict[str, Template] = {}


def _add(t: Template) -> None:
    """Register a built-in template, its size range from ``reart_data.categories``."""
    TEMPLATES[t.category] = replace(t, size_range_m=plausible_size(t.category))


# --- ReArt-48 categories (urdf_metas.json) ------------------------------------------------------
_add(Template(
    "box", "a box with one hinged lid (ReArt-48 box1-8: base_link + link1, one revolute joint)",
    front="from the hinge toward the lid's free edge (the hinge is at the back, -x, top)",
    slots=(PartSlot("base", synonyms=("body", "box_body", "base_body")),
           PartSlot("lid", _REV, "base", (1,), rest="lid closed on the body",
                    positive="opens the lid (its free edge rises)", axis_hint=(0, 1, 0),
                    closed_at_rest=True, synonyms=("rotation_lid", "top", "cover")))))
_add(Template(
    "stapler", "a stapler whose arm turns on one hinge (ReArt-48 stapler1-7: base_link + link1, revolute)",
    front="from the hinge toward the stapling end (the hinge is at the back, -x)",
    slots=(PartSlot("base", synonyms=("stapler_base", "body", "bottom")),
           PartSlot("arm", _REV, "base", (1,), rest="arm closed down on the base",
                    positive="lifts the arm", axis_hint=(0, 1, 0), closed_at_rest=True,
                    synonyms=("top", "lid", "handle")))))
_add(Template(
    "cutter", "a utility knife whose blade slides out (ReArt-48 cutter1-9: base_link + link1, prismatic)",
    front="the direction the blade extends",
    slots=(PartSlot("base", synonyms=("handle", "body")),
           PartSlot("blade", _PRI, "base", (1,), rest="blade retracted", positive="extends the blade",
                    axis_hint=(1, 0, 0), closed_at_rest=True, synonyms=("slider",)))))
_add(Template(
    "drawer", "a drawer cabinet with one or three drawers (ReArt-48 drawer1-15: prismatic)",
    front="the side the drawers come out of",
    slots=(PartSlot("base", synonyms=("body", "cabinet", "furniture_body")),
           PartSlot("drawer", _PRI, "base", (1, 3), rest="drawer pushed in (closed)",
                    positive="pulls the drawer out", axis_hint=(1, 0, 0), closed_at_rest=True))))
_add(Template(
    "scissors", "scissors: two blades on one revolute pin, the root is one blade, neither is a base "
                "(ReArt-48 scissor1-9: link1 + link2)",
    front="toward the blade tips (the scissors lie flat: z is the pin axis)",
    slots=(PartSlot("blade", synonyms=("blade_a", "blade1", "link1")),
           PartSlot("blade_b", _REV, "blade", (1,), rest="blades closed", positive="opens the blades",
                    axis_hint=(0, 0, 1), closed_at_rest=True, synonyms=("blade2", "link2"))),
    aliases=("scissor",)))

# --- PartNet-Mobility categories of the real test data ---------------------------------------------
_PM = "PartNet-Mobility"
_PM_REST = "the pose the model was authored in (PartNet-Mobility)"
_add(Template(
    "storagefurniture", "a cabinet with doors and/or drawers", front="the doors / drawer fronts",
    slots=(PartSlot("body", synonyms=("furniture_body", "base", "cabinet")),
           PartSlot("door", _REV + ("continuous",), "body", (0, None), rest=_PM_REST, positive="opens",
                    synonyms=("rotation_door",)),
           PartSlot("drawer", _PRI, "body", (0, None), rest=_PM_REST, positive="pulls out"),
           PartSlot("handle", ("fixed",), "door", (0, None), rest="fixed")),
    source=_PM))
_add(Template(
    "table", "a table with drawers and/or doors", front="the drawer fronts",
    slots=(PartSlot("body", synonyms=("furniture_body", "base", "table_body")),
           PartSlot("drawer", _PRI, "body", (0, None), rest=_PM_REST, positive="pulls out"),
           PartSlot("door", _REV, "body", (0, None), rest=_PM_REST, positive="opens",
                    synonyms=("rotation_door",))),
    source=_PM))
_add(Template(
    "refrigerator", "a refrigerator with hinged doors", front="the doors",
    slots=(PartSlot("body", synonyms=("refrigerator_body", "base")),
           PartSlot("door", _REV, "body", (1, None), rest=_PM_REST, positive="opens"),
           PartSlot("handle", ("fixed",), "door", (0, None), rest="fixed")),
    source=_PM))
_add(Template(
    "microwave", "a microwave: door, buttons, knobs, turntable", front="the door",
    slots=(PartSlot("body", synonyms=("microwave_body", "base")),
           PartSlot("door", _REV, "body", (1, None), rest=_PM_REST, positive="opens"),
           PartSlot("button", _PRI, "body", (0, None), rest=_PM_REST, positive="pushes in"),
           PartSlot("knob", _REV + ("continuous",), "body", (0, None), rest=_PM_REST, positive="turns"),
           PartSlot("tray", ("continuous", "revolute"), "body", (0, None), rest=_PM_REST, positive="turns",
                    synonyms=("rotation_tray", "turntable"))),
    source=_PM))
_add(Template(
    "laptop", "a laptop: base and screen on one hinge", front="the keyboard's front edge",
    slots=(PartSlot("base", synonyms=("laptop_base", "body", "keyboard")),
           PartSlot("screen", _REV, "base", (1,), rest=_PM_REST, positive="opens or closes the screen",
                    synonyms=("lid", "display"))),
    source=_PM))
_add(Template(
    "eyeglasses", "eyeglasses: a frame and two legs (temples) on hinges", front="the lenses",
    slots=(PartSlot("frame", synonyms=("glasses_body", "body", "base")),
           PartSlot("leg", _REV, "frame", (1, 2), rest=_PM_REST, positive="folds or unfolds the leg",
                    synonyms=("temple",))),
    source=_PM))
_add(Template(
    "trashcan", "a trash can with a hinged lid (and wheels)", front="the side the lid opens to",
    slots=(PartSlot("body", synonyms=("trashcan_body", "base")),
           PartSlot("lid", _REV, "body", (1, None), rest=_PM_REST, positive="opens the lid"),
           PartSlot("wheel", ("continuous", "revolute", "fixed"), "body", (0, None), rest=_PM_REST,
                    positive="turns the wheel")),
    source=_PM))
_add(Template(
    "partnet_box", "a PartNet-Mobility box whose top has up to four hinged flaps", front="any side",
    slots=(PartSlot("body", synonyms=("box_body", "base", "base_body")),
           PartSlot("lid", _REV, "body", (1, 2, 3, 4), rest=_PM_REST, positive="turns the flap",
                    synonyms=("rotation_lid", "flap"))),
    source=_PM))
_add(Template(
    "partnet_stapler", "a PartNet-Mobility stapler: base, lid on the base, body on the lid",
    front="the stapling end",
    slots=(PartSlot("base", synonyms=("stapler_base", "base_body")),
           PartSlot("lid", _REV, "base", (1,), rest=_PM_REST, positive="turns the lid"),
           PartSlot("body", _REV, "lid", (0, 1), rest=_PM_REST, positive="turns the body",
                    synonyms=("stapler_body",))),
    source=_PM))

#: PartNet-Mobility ``meta.json`` ``model_cat`` -> template (where the name differs).
PARTNET_CATEGORY = {"box": "partnet_box", "stapler": "partnet_stapler"}


#: The generic template: any category without a template of its own (see the module docstring).
GENERIC = Template(
    "generic", "any object: a root part and any other parts (any semantic names), joined by joints of any "
               "type (revolute, prismatic, continuous, fixed) to any part",
    front="as the canonical frame proposal or `faom frame` sets it (no category rule)",
    slots=(PartSlot("base", synonyms=("body", "frame", "root", "base_link")),
           PartSlot("part", JOINT_TYPES, "*", (0, None), rest="as annotated (the scan's pose)",
                    positive="as the axis says (right hand)", any_semantic=True)),
    size_range_m=plausible_size("default"), source="generic", generic=True)

#: Environment variable: YAML template files or folders, ``os.pathsep``-separated.
TEMPLATES_ENV = "REART_FAOM_TEMPLATES"
#: Name of a project's own template file (written by ``faom init`` when it used a user template).
PROJECT_TEMPLATES = "templates.yaml"
_extra_paths: list[Path] = []
_noted: set[str] = set()


def add_template_path(path: str | Path) -> None:
    """Read user templates from ``path`` (a YAML file or a folder of them) from now on; checked now."""
    path = Path(path)
    load_templates(path)
    if path not in _extra_paths:
        _extra_paths.append(path)


def template_paths() -> list[Path]:
    """Where user templates are read from: ``REART_FAOM_TEMPLATES`` then :func:`add_template_path`."""
    env = [Path(p) for p in os.environ.get(TEMPLATES_ENV, "").split(os.pathsep) if p.strip()]
    return env + [p for p in _extra_paths if p not in env]


def user_templates(project_dir: str | Path | None = None) -> dict[str, Template]:
    """Category -> user template, from :func:`template_paths` and ``project_dir/templates.yaml``
    (the project's own copy wins)."""
    out: dict[str, Template] = {}
    paths = template_paths()
    if project_dir is not None and (Path(project_dir) / PROJECT_TEMPLATES).is_file():
        paths.append(Path(project_dir) / PROJECT_TEMPLATES)
    for path in paths:
        for t in load_templates(path):
            out[t.category] = t
    return out


def all_templates(project_dir: str | Path | None = None) -> dict[str, Template]:
    """Built-in, generic and user templates by category."""
    return {**TEMPLATES, GENERIC.category: GENERIC, **user_templates(project_dir)}


def get_template(category: str, project_dir: str | Path | None = None, strict: bool = False) -> Template:
    """The template of ``category`` (case-insensitive; aliases such as ``scissor`` accepted): a
    built-in one, a user one (:func:`user_templates`), or, for a category without one, the
    generic template under that category's name (logged; ``strict``: refused instead)."""
    key = (category or "").strip().lower()
    if not key:
        raise InputError("the category is empty; name the kind of object (e.g. box, stapler, toothpaste)")
    found = all_templates(project_dir)
    if key in found:
        return found[key]
    for t in found.values():
        if key in t.aliases:
            return t
    close = difflib.get_close_matches(key, list(found), n=1, cutoff=0.8)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    if strict:
        raise InputError(f"unknown category {category!r}{hint} (templates: {', '.join(sorted(found))})")
    if key not in _noted:  # once per category and process (every project load asks)
        _noted.add(key)
        log.info("no template for category %r%s; using the generic template (any parts, any joints)", key, hint)
    return replace(GENERIC, category=key, source=f"generic: no template for {key!r}")


def _as_tuple(v, where: str, what: str) -> tuple:
    if v is None:
        return ()
    if isinstance(v, str):
        return (v.lower(),)
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise InputError(f"{what}: must be a name or a list of names, got {v!r}", where)
    return tuple(x.lower() for x in v)


def _counts(v, where: str, what: str) -> tuple:
    if v is None:
        return (1,)
    if isinstance(v, str) and v.strip().endswith("+") and v.strip()[:-1].isdigit():
        return (int(v.strip()[:-1]), None)
    if isinstance(v, int) and not isinstance(v, bool) and v >= 0:
        return (v,)
    if isinstance(v, list) and v and all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in v):
        return tuple(v)
    raise InputError(f"{what}: must be a count, a list of allowed counts or 'N+' (N or more), got {v!r}", where)


_TEMPLATE_KEYS = {"category", "description", "front", "size_range_m", "aliases", "parts"}
_PART_KEYS = {"semantic", "synonyms", "joint", "parent", "counts", "rest", "positive", "axis_hint", "axis_tol_deg",
              "closed_at_rest"}


def template_from_dict(d: dict, where: str, field_: str = "template") -> Template:
    """One user template from its YAML mapping (schema: :func:`load_templates`); refused with
    ``<file>: <field>: <fault>``."""
    def fail(f: str, what: str):
        raise InputError(f"{f}: {what}", where)

    if not isinstance(d, dict):
        fail(field_, f"must be a mapping, got {type(d).__name__}")
    unknown = sorted(set(d) - _TEMPLATE_KEYS)
    if unknown:
        fail(field_, f"unknown key(s) {', '.join(map(repr, unknown))} (allowed: {', '.join(sorted(_TEMPLATE_KEYS))})")
    for k in ("category", "parts"):
        if k not in d:
            fail(field_, f"missing key {k!r}")
    cat = d["category"]
    if not isinstance(cat, str) or not cat.strip() or any(c in cat for c in " /\\:"):
        fail(f"{field_}.category", f"must be a name without spaces or slashes, got {cat!r}")
    cat = cat.strip().lower()
    if cat in TEMPLATES or cat == GENERIC.category:
        fail(f"{field_}.category", f"{cat!r} is a built-in template; give the user template another name")
    parts = d["parts"]
    if not isinstance(parts, list) or not parts:
        fail(f"{field_}.parts", "must be a non-empty list (the first part is the root)")
    slots: list[PartSlot] = []
    for i, pd in enumerate(parts):
        f = f"{field_}.parts[{i}]"
        if not isinstance(pd, dict):
            fail(f, f"must be a mapping, got {type(pd).__name__}")
        unknown = sorted(set(pd) - _PART_KEYS)
        if unknown:
            fail(f, f"unknown key(s) {', '.join(map(repr, unknown))} (allowed: {', '.join(sorted(_PART_KEYS))})")
        sem = pd.get("semantic")
        if not isinstance(sem, str) or not sem.strip():
            fail(f + ".semantic", f"must be a name, got {sem!r}")
        sem = sem.strip().lower()
        if any(s.matches(sem) for s in slots):
            fail(f + ".semantic", f"part {sem!r} is declared twice")
        syn = _as_tuple(pd.get("synonyms"), where, f + ".synonyms")
        if i == 0:
            extra = sorted(set(pd) & {"joint", "parent", "counts", "axis_hint"})
            if extra:
                fail(f, f"the first part is the root: it takes no {', '.join(extra)}")
            slots.append(PartSlot(sem, synonyms=syn))
            continue
        joint = _as_tuple(pd.get("joint"), where, f + ".joint")
        bad = [j for j in joint if j not in JOINT_TYPES]
        if not joint or bad:
            fail(f + ".joint", f"must be one or more of {', '.join(JOINT_TYPES)}, got {pd.get('joint')!r}")
        parent = pd.get("parent", slots[0].semantic)
        if not isinstance(parent, str) or not any(s.matches(parent) for s in slots):
            fail(f + ".parent", f"must be a part declared above ({', '.join(s.semantic for s in slots)}), "
                                f"got {parent!r}")
        hint = pd.get("axis_hint")
        if hint is not None:
            try:
                h = np.asarray(hint, dtype=float)
            except (TypeError, ValueError):
                h = np.zeros(0)
            if h.shape != (3,) or not np.isfinite(h).all() or np.linalg.norm(h) < 1e-9:
                fail(f + ".axis_hint", f"must be a non-zero [x, y, z] in the canonical frame, got {hint!r}")
            hint = tuple(float(x) for x in h / np.linalg.norm(h))
        tol = pd.get("axis_tol_deg", 25.0)
        if not isinstance(tol, (int, float)) or isinstance(tol, bool) or not 0 < tol <= 90:
            fail(f + ".axis_tol_deg", f"must be a number of degrees in (0, 90], got {tol!r}")
        closed = pd.get("closed_at_rest", False)
        if not isinstance(closed, bool):
            fail(f + ".closed_at_rest", f"must be true or false, got {closed!r}")
        slots.append(PartSlot(sem, joint, parent.lower(), _counts(pd.get("counts"), where, f + ".counts"),
                              rest=str(pd.get("rest", "as annotated")), positive=str(pd.get("positive", "moves")),
                              axis_hint=hint, axis_tol_deg=float(tol), closed_at_rest=closed, synonyms=syn))
    size = d.get("size_range_m", list(plausible_size("default")))
    try:
        lo, hi = (float(x) for x in size)
    except (TypeError, ValueError):
        fail(f"{field_}.size_range_m", f"must be [smallest, largest] diagonal in metres, got {size!r}")
    if not 0 < lo < hi:
        fail(f"{field_}.size_range_m", f"must be [smallest, largest] with 0 < smallest < largest, got {size!r}")
    return Template(cat, str(d.get("description", f"a {cat} (user template)")),
                    front=str(d.get("front", "as the canonical frame proposal or `faom frame` sets it")),
                    slots=tuple(slots), size_range_m=(lo, hi), source="user template",
                    aliases=_as_tuple(d.get("aliases"), where, f"{field_}.aliases"), file=where)


def load_templates(path: str | Path) -> list[Template]:
    """User templates from a YAML file, or from every ``*.yaml`` / ``*.yml`` file of a folder.

    A file holds one template (a mapping) or several (``templates: [...]``)::

        category: toothpaste               # a name that is not a built-in template
        description: a tube with a screw cap
        front: the cap end                 # optional: what canonical +x means
        size_range_m: [0.05, 0.4]          # optional: diagonal range (unit check of `faom init`)
        aliases: [toothpaste_tube]         # optional
        parts:                             # the first is the root
        - {semantic: tube, synonyms: [body, base]}
        - semantic: cap
          joint: continuous                # or a list: [revolute, continuous]
          parent: tube                     # a part above (default: the root)
          counts: [1]                      # allowed numbers: [0, 1], 2, '1+' (one or more); default 1
          rest: cap screwed on             # what state 0 means
          positive: unscrews the cap       # what a positive state does
          axis_hint: [1, 0, 0]             # optional: checked at export (within axis_tol_deg, default 25)
          closed_at_rest: false            # optional: state 0 must be the closed (smallest) state

    Refused with one line (``<file>: <field>: <fault>``): a missing file, bad YAML, unknown or
    missing keys, unknown joint types, a parent not declared above, a built-in category name.
    """
    path = Path(path)
    if path.is_dir():
        files = sorted([*path.glob("*.yaml"), *path.glob("*.yml")])
    elif path.is_file():
        files = [path]
    else:
        raise InputError("template file or folder does not exist", path)
    out: list[Template] = []
    for f in files:
        data = load_yaml(f)
        if isinstance(data, dict) and set(data) == {"templates"}:
            items = data["templates"]
            if not isinstance(items, list):
                raise InputError("templates: must be a list of templates", f)
            out.extend(template_from_dict(d, str(f), f"templates[{i}]") for i, d in enumerate(items))
        else:
            out.append(template_from_dict(data, str(f)))
    return out


def template_to_dict(t: Template) -> dict:
    """A user template as the YAML mapping :func:`load_templates` reads (``faom init`` copies the
    template a project uses into ``MODEL/templates.yaml``)."""
    parts = []
    for i, s in enumerate(t.slots):
        d: dict = {"semantic": s.semantic}
        if s.synonyms:
            d["synonyms"] = list(s.synonyms)
        if i:
            d.update(joint=list(s.joint or ()), parent=s.parent,
                     counts=f"{s.counts[0]}+" if len(s.counts) == 2 and s.counts[1] is None else list(s.counts),
                     rest=s.rest, positive=s.positive, axis_tol_deg=s.axis_tol_deg, closed_at_rest=s.closed_at_rest)
            if s.axis_hint is not None:
                d["axis_hint"] = list(s.axis_hint)
        parts.append(d)
    return {"category": t.category, "description": t.description, "front": t.front,
            "size_range_m": list(t.size_range_m), "aliases": list(t.aliases), "parts": parts}


def template_for_partnet(model_cat: str) -> Template:
    """The template of a PartNet-Mobility ``model_cat`` (``Box`` -> ``partnet_box``, ...)."""
    key = model_cat.strip().lower()
    return get_template(PARTNET_CATEGORY.get(key, key))


@dataclass
class TemplateFault:
    """One way a model breaks its template (``part`` / ``joint`` name where one is concerned)."""

    message: str
    part: str | None = None


def structure_faults(template: Template, parts: list[tuple[str, str]],
                     joints: list[tuple[str, str, str, str]]) -> list[str]:
    """Check a model's structure against ``template``.

    ``parts``: (name, semantic) per part; ``joints``: (name, type, parent, child) per joint.
    Returns one message per fault (empty: the structure fits): unknown semantics, a root that is
    not the root slot, a wrong joint type or parent slot, a count the template does not allow.
    """
    faults: list[str] = []
    if template.generic:
        return faults  # any parts, any semantic names, any joint types (the tree is model_faults')
    slot_of: dict[str, PartSlot] = {}
    for name, semantic in parts:
        try:
            slot_of[name] = template.slot(semantic)
        except InputError:
            faults.append(f"part {name!r} has semantic {semantic!r}, which is not a part of a "
                          f"{template.category} (parts: {', '.join(template.semantics())})")
    children = {child for _, _, _, child in joints}
    roots = [n for n, _ in parts if n not in children]
    for r in roots:
        if r in slot_of and slot_of[r] is not template.root:
            faults.append(f"the root part {r!r} is a {slot_of[r].semantic}, but a {template.category}'s root "
                          f"is its {template.root.semantic}")
    for name, jtype, parent, child in joints:
        slot = slot_of.get(child)
        if slot is None or slot.joint is None:
            if slot is template.root:
                faults.append(f"joint {name!r} makes the {template.root.semantic} {child!r} a child")
            continue
        if jtype not in slot.joint:
            faults.append(f"joint {name!r} ({parent} -> {child}) is {jtype}, but a {slot.semantic} "
                          f"of a {template.category} is {'/'.join(slot.joint)}")
        pslot = slot_of.get(parent)
        if pslot is not None and not pslot.matches(slot.parent or ""):
            faults.append(f"joint {name!r}: the parent of a {slot.semantic} must be the {slot.parent}, "
                          f"not {parent!r} ({pslot.semantic})")
    for slot in template.slots:
        n = sum(1 for s in slot_of.values() if s is slot)
        if not slot.count_ok(n):
            faults.append(f"a {template.category} has {slot.counts_text()} {slot.semantic} part(s), this model "
                          f"has {n}")
    return faults


def part_order(template: Template, parts: dict[str, str], centers: dict[str, np.ndarray]) -> list[str]:
    """Part names in template order: slot order, then z, y, x descending of the box centre."""
    def key(name: str):
        slot_index = template.slot_index(parts[name])
        c = np.asarray(centers[name], dtype=float)
        return (slot_index, -round(c[2], 6), -round(c[1], 6), -round(c[0], 6), name)
    return sorted(parts, key=key)


def export_link_names(template: Template, ordered: list[str]) -> dict[str, str]:
    """Project part name -> exported link name (``base_link`` / ``link1`` ..., urdf_metas style)."""
    out = {}
    if template.root_link == "base_link":
        out[ordered[0]] = "base_link"
        for i, name in enumerate(ordered[1:], start=1):
            out[name] = f"link{i}"
    else:
        for i, name in enumerate(ordered, start=1):
            out[name] = f"link{i}"
    return out
