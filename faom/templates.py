"""Category templates: canonical frame, rest state, part order and semantic names per category.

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

Canonical frame, all templates: right-handed, metres (or the model's normalised units), origin
at the centre of the object's tight axis-aligned box at rest (so NAOCS is centred), **z up**
(the object standing on the face it rests on), **x front** (per category below), y = z x x.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reart_data.errors import InputError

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
        return s == self.semantic or s in self.synonyms


@dataclass(frozen=True)
class Template:
    """A category template; see the module docstring. ``slots[0]`` is the root slot."""

    category: str
    description: str
    front: str
    slots: tuple[PartSlot, ...]
    size_range_m: tuple[float, float] = (0.02, 1.0)
    source: str = "ReArt-48"
    aliases: tuple[str, ...] = field(default=())

    @property
    def root(self) -> PartSlot:
        return self.slots[0]

    @property
    def root_link(self) -> str:
        """Exported name of the root link (``base_link``, or ``link1`` when the root is no base)."""
        return "base_link" if self.root.semantic in ("base", "body", "frame") else "link1"

    def slot(self, semantic: str) -> PartSlot:
        """The slot whose semantic name (or synonym) is ``semantic``."""
        for s in self.slots:
            if s.matches(semantic):
                return s
        names = ", ".join(s.semantic for s in self.slots)
        raise InputError(f"category {self.category!r} has no part {semantic!r} (its parts: {names})")

    def semantics(self) -> list[str]:
        return [s.semantic for s in self.slots]

    def describe(self) -> str:
        """Several lines for ``faom templates`` and the docs."""
        lines = [f"{self.category} ({self.source}): {self.description}",
                 f"  frame: {FRAME_CONVENTION}; front (+x): {self.front}"]
        for s in self.slots:
            if s.joint is None:
                lines.append(f"  - {s.semantic}: root")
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
    TEMPLATES[t.category] = t


# --- ReArt-48 categories (urdf_metas.json) ------------------------------------------------------
_add(Template(
    "box", "a box with one hinged lid (ReArt-48 box1-8: base_link + link1, one revolute joint)",
    front="from the hinge toward the lid's free edge (the hinge is at the back, -x, top)",
    slots=(PartSlot("base", synonyms=("body", "box_body", "base_body")),
           PartSlot("lid", _REV, "base", (1,), rest="lid closed on the body",
                    positive="opens the lid (its free edge rises)", axis_hint=(0, 1, 0),
                    closed_at_rest=True, synonyms=("rotation_lid", "top", "cover"))),
    size_range_m=(0.03, 1.0)))
_add(Template(
    "stapler", "a stapler whose arm turns on one hinge (ReArt-48 stapler1-7: base_link + link1, revolute)",
    front="from the hinge toward the stapling end (the hinge is at the back, -x)",
    slots=(PartSlot("base", synonyms=("stapler_base", "body", "bottom")),
           PartSlot("arm", _REV, "base", (1,), rest="arm closed down on the base",
                    positive="lifts the arm", axis_hint=(0, 1, 0), closed_at_rest=True,
                    synonyms=("top", "lid", "handle"))),
    size_range_m=(0.03, 0.5)))
_add(Template(
    "cutter", "a utility knife whose blade slides out (ReArt-48 cutter1-9: base_link + link1, prismatic)",
    front="the direction the blade extends",
    slots=(PartSlot("base", synonyms=("handle", "body")),
           PartSlot("blade", _PRI, "base", (1,), rest="blade retracted", positive="extends the blade",
                    axis_hint=(1, 0, 0), closed_at_rest=True, synonyms=("slider",))),
    size_range_m=(0.03, 0.5)))
_add(Template(
    "drawer", "a drawer cabinet with one or three drawers (ReArt-48 drawer1-15: prismatic)",
    front="the side the drawers come out of",
    slots=(PartSlot("base", synonyms=("body", "cabinet", "furniture_body")),
           PartSlot("drawer", _PRI, "base", (1, 3), rest="drawer pushed in (closed)",
                    positive="pulls the drawer out", axis_hint=(1, 0, 0), closed_at_rest=True)),
    size_range_m=(0.03, 1.5)))
_add(Template(
    "scissors", "scissors: two blades on one revolute pin, the root is one blade, neither is a base "
                "(ReArt-48 scissor1-9: link1 + link2)",
    front="toward the blade tips (the scissors lie flat: z is the pin axis)",
    slots=(PartSlot("blade", synonyms=("blade_a", "blade1", "link1")),
           PartSlot("blade_b", _REV, "blade", (1,), rest="blades closed", positive="opens the blades",
                    axis_hint=(0, 0, 1), closed_at_rest=True, synonyms=("blade2", "link2"))),
    size_range_m=(0.03, 0.5), aliases=("scissor",)))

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
    size_range_m=(0.1, 3.0), source=_PM))
_add(Template(
    "table", "a table with drawers and/or doors", front="the drawer fronts",
    slots=(PartSlot("body", synonyms=("furniture_body", "base", "table_body")),
           PartSlot("drawer", _PRI, "body", (0, None), rest=_PM_REST, positive="pulls out"),
           PartSlot("door", _REV, "body", (0, None), rest=_PM_REST, positive="opens",
                    synonyms=("rotation_door",))),
    size_range_m=(0.1, 3.0), source=_PM))
_add(Template(
    "refrigerator", "a refrigerator with hinged doors", front="the doors",
    slots=(PartSlot("body", synonyms=("refrigerator_body", "base")),
           PartSlot("door", _REV, "body", (1, None), rest=_PM_REST, positive="opens"),
           PartSlot("handle", ("fixed",), "door", (0, None), rest="fixed")),
    size_range_m=(0.2, 3.0), source=_PM))
_add(Template(
    "microwave", "a microwave: door, buttons, knobs, turntable", front="the door",
    slots=(PartSlot("body", synonyms=("microwave_body", "base")),
           PartSlot("door", _REV, "body", (1, None), rest=_PM_REST, positive="opens"),
           PartSlot("button", _PRI, "body", (0, None), rest=_PM_REST, positive="pushes in"),
           PartSlot("knob", _REV + ("continuous",), "body", (0, None), rest=_PM_REST, positive="turns"),
           PartSlot("tray", ("continuous", "revolute"), "body", (0, None), rest=_PM_REST, positive="turns",
                    synonyms=("rotation_tray", "turntable"))),
    size_range_m=(0.1, 2.0), source=_PM))
_add(Template(
    "laptop", "a laptop: base and screen on one hinge", front="the keyboard's front edge",
    slots=(PartSlot("base", synonyms=("laptop_base", "body", "keyboard")),
           PartSlot("screen", _REV, "base", (1,), rest=_PM_REST, positive="opens or closes the screen",
                    synonyms=("lid", "display"))),
    size_range_m=(0.1, 1.0), source=_PM))
_add(Template(
    "eyeglasses", "eyeglasses: a frame and two legs (temples) on hinges", front="the lenses",
    slots=(PartSlot("frame", synonyms=("glasses_body", "body", "base")),
           PartSlot("leg", _REV, "frame", (1, 2), rest=_PM_REST, positive="folds or unfolds the leg",
                    synonyms=("temple",))),
    size_range_m=(0.05, 0.5), source=_PM))
_add(Template(
    "trashcan", "a trash can with a hinged lid (and wheels)", front="the side the lid opens to",
    slots=(PartSlot("body", synonyms=("trashcan_body", "base")),
           PartSlot("lid", _REV, "body", (1, None), rest=_PM_REST, positive="opens the lid"),
           PartSlot("wheel", ("continuous", "revolute", "fixed"), "body", (0, None), rest=_PM_REST,
                    positive="turns the wheel")),
    size_range_m=(0.1, 2.0), source=_PM))
_add(Template(
    "partnet_box", "a PartNet-Mobility box whose top has up to four hinged flaps", front="any side",
    slots=(PartSlot("body", synonyms=("box_body", "base", "base_body")),
           PartSlot("lid", _REV, "body", (1, 2, 3, 4), rest=_PM_REST, positive="turns the flap",
                    synonyms=("rotation_lid", "flap"))),
    size_range_m=(0.05, 2.0), source=_PM))
_add(Template(
    "partnet_stapler", "a PartNet-Mobility stapler: base, lid on the base, body on the lid",
    front="the stapling end",
    slots=(PartSlot("base", synonyms=("stapler_base", "base_body")),
           PartSlot("lid", _REV, "base", (1,), rest=_PM_REST, positive="turns the lid"),
           PartSlot("body", _REV, "lid", (0, 1), rest=_PM_REST, positive="turns the body",
                    synonyms=("stapler_body",))),
    size_range_m=(0.05, 0.5), source=_PM))

#: PartNet-Mobility ``meta.json`` ``model_cat`` -> template (where the name differs).
PARTNET_CATEGORY = {"box": "partnet_box", "stapler": "partnet_stapler"}


def get_template(category: str) -> Template:
    """The template of ``category`` (case-insensitive; aliases such as ``scissor`` accepted)."""
    key = (category or "").strip().lower()
    if key in TEMPLATES:
        return TEMPLATES[key]
    for t in TEMPLATES.values():
        if key in t.aliases:
            return t
    raise InputError(f"unknown category {category!r}; templates: {', '.join(sorted(TEMPLATES))}")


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
        slot_index = template.semantics().index(template.slot(parts[name]).semantic)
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
