"""What the tables and figures show of a planner, read from its class in one place (:func:`planner_meta`).

A planner class says it with class attributes (all optional; a planner without them is shown by its
registry name, in one of the extra styles):

- ``paper_method``: the paper's method it implements (its Table I row), e.g. ``"DWA"``;
- ``label``: the name tables and figures print, when it is not ``paper_method`` (``"DRL-VO-style"``);
- ``paper_is_other``: its Table I row is another planner's (the DRL-VO-style planner against the real DRL-VO);
- ``plot_style``: its colour, line style, width and marker in every figure;
- ``variant_of`` and ``variant``: a variant of another registered planner with other weights, e.g. the
  gazebo-trained ``drl_nsuo_gz`` (``variant_of = "drl_nsuo"``, ``variant = "gz-trained"``, and
  ``trained_profile = "gazebo"``); it is shown as that planner (its method and label, with ``(variant)``
  after the label), in a related shade of its colour, its marker hollow, dotted (VARIANT_STYLE).

Only a class's own attributes count (a plugin subclass of DWA is not shown as DWA).

The class is found through the planner registry (:mod:`barn_eval.registry`, lazily, once per name); a name
that is not registered, or whose class cannot load, gets the defaults.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

VARIANT_STYLE = {"ls": (0, (1, 1.2)), "lw": 1.3, "mfc": "white"}  # no built-in planner is dotted


@dataclass(frozen=True)
class PlannerMeta:
    name: str  # registry name
    method: str  # the paper's method (Table I row); the name itself when the paper has none
    label: str  # printed in every table and figure
    variant_of: str | None = None  # the planner whose variant (other weights) this is
    variant: str = ""  # what differs, e.g. "gz-trained"
    trained_profile: str | None = None  # the simulator profile its weights were trained under (a variant's)
    paper_is_other: bool = False  # its Table I row is another planner's
    style: dict | None = field(default=None, compare=False)  # color, ls, lw, marker (+ mfc); None: an extra's


def related_shade(color: str) -> str:
    """A variant's shade of its planner's colour: 35 % darker, or a mid grey for black."""
    r, g, b = (int(color[i:i + 2], 16) for i in (1, 3, 5))
    if max(r, g, b) < 0x40:
        return "#7a7a7a"
    return "#" + "".join(f"{int(round(0.65 * c)):02x}" for c in (r, g, b))


def _planner_class(name: str):
    from barn_eval import registry

    try:
        return registry.get(name)
    except Exception:  # not registered, or a plugin that cannot load: shown by its name
        return None


@functools.cache
def planner_meta(name: str) -> PlannerMeta:
    """The display metadata of planner ``name``: its class's own attributes (never inherited: a subclass
    of DWA is not shown as DWA), a variant's from the planner it is a variant of; defaults without them."""
    cls = _planner_class(name)
    own = {} if cls is None else vars(cls)
    base = own.get("variant_of")
    if base:
        b = planner_meta(base)
        style = None if b.style is None else {**b.style, **VARIANT_STYLE, "color": related_shade(b.style["color"])}
        variant = own.get("variant") or "variant"
        return PlannerMeta(name, b.method, f"{b.label} ({variant})", variant_of=base, variant=variant,
                           trained_profile=getattr(cls, "trained_profile", None), paper_is_other=b.paper_is_other,
                           style=style)
    method = own.get("paper_method") or name
    style = own.get("plot_style")
    return PlannerMeta(name, method, own.get("label") or method, paper_is_other=bool(own.get("paper_is_other")),
                       style=None if style is None else dict(style))
