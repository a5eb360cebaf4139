"""The planner registry: built-ins and third-party planners, found by name.

Planners are discovered through the ``barn_eval.planners`` entry-point group
(barn-eval's own built-ins are declared there in its ``pyproject.toml``, the
same way a third-party package declares its own), plus :func:`register` for
planners defined at run time. Entry points load lazily: listing names imports
nothing, so the core never imports torch.
"""

from __future__ import annotations

import difflib
import importlib
from dataclasses import dataclass
from importlib.metadata import entry_points

from barn_eval.agents.api import Planner

GROUP = "barn_eval.planners"

_runtime: dict[str, str | type] = {}


@dataclass(frozen=True)
class PlannerEntry:
    name: str
    target: str  # "module:Class"
    source: str  # "entry-point (dist)" or "runtime"


def register(name: str, target: str | type, *, overwrite: bool = False) -> None:
    """Register a planner under ``name`` ("module:Class" or the class itself)."""
    if not overwrite and (name in _runtime or name in _entry_point_targets()):
        raise KeyError(f"planner {name!r} is already registered")
    _runtime[name] = target


def unregister(name: str) -> None:
    _runtime.pop(name, None)


def _entry_point_targets() -> dict[str, PlannerEntry]:
    out: dict[str, PlannerEntry] = {}
    for ep in entry_points(group=GROUP):
        dist = getattr(ep, "dist", None)
        dname = dist.metadata["Name"] if dist is not None else "?"
        if ep.name in out and out[ep.name].target != ep.value:
            raise KeyError(
                f"planner {ep.name!r} is registered twice ({out[ep.name].source} and {dname}); "
                f"uninstall one of the packages"
            )
        out[ep.name] = PlannerEntry(ep.name, ep.value, f"entry-point ({dname})")
    return out


def entries() -> dict[str, PlannerEntry]:
    out = _entry_point_targets()
    for name, target in _runtime.items():
        t = target if isinstance(target, str) else f"{target.__module__}:{target.__qualname__}"
        out[name] = PlannerEntry(name, t, "runtime")
    return dict(sorted(out.items()))


def names() -> list[str]:
    return list(entries())


BUILTIN_DIST = "barn-eval"  # the distribution whose entry points are the built-in planners


def builtin_names() -> list[str]:
    """The planners barn-eval itself ships (its own entry points), without plugins or runtime ones."""
    return [n for n, e in entries().items() if e.source == f"entry-point ({BUILTIN_DIST})"]


def _unknown(name: str) -> KeyError:
    valid = names()
    close = difflib.get_close_matches(name, valid, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    return KeyError(f"unknown planner {name!r}.{hint} Valid planners: {', '.join(valid) or 'none'}")


def get(name: str) -> type[Planner]:
    """The planner class registered as ``name`` (imports its module)."""
    target = _runtime.get(name)
    if target is None:
        eps = _entry_point_targets()
        if name not in eps:
            raise _unknown(name)
        target = eps[name].target
    if isinstance(target, type):
        cls = target
    else:
        mod_name, _, attr = target.partition(":")
        mod = importlib.import_module(mod_name)
        cls = mod
        for part in attr.split("."):
            cls = getattr(cls, part)
    if not (isinstance(cls, type) and issubclass(cls, Planner)):
        raise TypeError(f"planner {name!r} ({target}) is not a barn_eval.agents.api.Planner subclass")
    return cls


def make(name: str, overrides: dict | None = None) -> Planner:
    """Construct planner ``name`` with its config built strictly from ``overrides``."""
    from barn_eval.config import build

    cls = get(name)
    return cls(build(cls.Config, overrides))


def describe() -> list[dict]:
    """One row per planner for ``barn-eval planners``; a plugin that fails to import is listed as broken."""
    from barn_eval.config import field_docs

    rows = []
    for name, entry in entries().items():
        try:
            cls = get(name)
            cfg = cls.Config()
            rows.append(
                {
                    "name": name,
                    "ok": True,
                    "control_rate_hz": float(getattr(cfg, "control_rate", cls.default_control_rate)),
                    "uses_global_path": cls.uses_global_path,
                    "learned": cls.learned,
                    "source": entry.source,
                    "target": entry.target,
                    "fields": field_docs(cls.Config),
                }
            )
        except Exception as e:  # a broken plugin must not break the listing
            rows.append({"name": name, "ok": False, "source": entry.source, "target": entry.target,
                         "error": f"{type(e).__name__}: {e}"})
    return rows
