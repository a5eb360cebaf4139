"""The registries by entry point: planners (here) and trainers (barn_eval.training.trainers), found by name.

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
BUILTIN_DIST = "barn-eval"  # the distribution whose entry points are the built-in planners (and trainers)


@dataclass(frozen=True)
class Entry:
    name: str
    target: str  # "module:attribute"
    source: str  # "entry-point (dist)" or "runtime"


PlannerEntry = Entry  # the planner registry's rows


class EntryPoints:
    """One entry-point group of one kind (planners, trainers): its entries read lazily from the installed
    metadata, a name resolved to its object (importing only that module), closest-match errors."""

    def __init__(self, group: str, kind: str, error: type[Exception] = KeyError):
        self.group, self.kind, self.error = group, kind, error

    def entries(self) -> dict[str, Entry]:
        out: dict[str, Entry] = {}
        for ep in entry_points(group=self.group):
            dist = getattr(ep, "dist", None)
            dname = dist.metadata["Name"] if dist is not None else "?"
            if ep.name in out and out[ep.name].target != ep.value:
                raise self.error(f"{self.kind} {ep.name!r} is registered twice ({out[ep.name].source} and "
                                 f"{dname}); uninstall one of the packages")
            out[ep.name] = Entry(ep.name, ep.value, f"entry-point ({dname})")
        return out

    def unknown(self, name: str, valid: list[str]) -> Exception:
        close = difflib.get_close_matches(name, valid, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        return self.error(f"unknown {self.kind} {name!r}.{hint} Valid {self.kind}s: {', '.join(valid) or 'none'}")

    @staticmethod
    def load(target: str):
        """The object a "module:attr.attr" target names."""
        mod_name, _, attr = target.partition(":")
        obj = importlib.import_module(mod_name)
        for part in attr.split("."):
            obj = getattr(obj, part)
        return obj


_PLANNERS = EntryPoints(GROUP, "planner")
_runtime: dict[str, str | type] = {}


def register(name: str, target: str | type, *, overwrite: bool = False) -> None:
    """Register a planner under ``name`` ("module:Class" or the class itself)."""
    if not overwrite and (name in _runtime or name in _entry_point_targets()):
        raise KeyError(f"planner {name!r} is already registered")
    _runtime[name] = target


def unregister(name: str) -> None:
    _runtime.pop(name, None)


def _entry_point_targets() -> dict[str, Entry]:
    return _PLANNERS.entries()


def entries() -> dict[str, Entry]:
    out = _entry_point_targets()
    for name, target in _runtime.items():
        t = target if isinstance(target, str) else f"{target.__module__}:{target.__qualname__}"
        out[name] = Entry(name, t, "runtime")
    return dict(sorted(out.items()))


def names() -> list[str]:
    return list(entries())


def builtin_names() -> list[str]:
    """The planners barn-eval itself ships (its own entry points), without plugins or runtime ones."""
    return [n for n, e in entries().items() if e.source == f"entry-point ({BUILTIN_DIST})"]


def _unknown(name: str) -> KeyError:
    return _PLANNERS.unknown(name, names())


def get(name: str) -> type[Planner]:
    """The planner class registered as ``name`` (imports its module)."""
    target = _runtime.get(name)
    if target is None:
        eps = _entry_point_targets()
        if name not in eps:
            raise _unknown(name)
        target = eps[name].target
    cls = target if isinstance(target, type) else _PLANNERS.load(target)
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
