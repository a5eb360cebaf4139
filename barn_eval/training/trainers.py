"""The trainers behind ``barn-eval train NAME``: found by entry point (group ``barn_eval.trainers``), lazily.

A trainer is an object (or a class, built without arguments) with

- ``name`` (str), ``summary`` (one line for ``--help``), ``default_out`` (the folder of its shipped
  weights, or None: then ``--out`` is required), ``Config`` (its frozen config dataclass);
- ``config(*, profile="ideal", speeds=None) -> Config``: its preset for a simulator profile and the
  maximal speeds (None: its own); ``--set SECTION.KEY=VALUE`` is applied on top (:func:`apply_sets`,
  strictly, by barn_eval.config.build);
- ``train(config, out, *, seed, steps, force, quiet) -> dict``: one run into folder ``out`` (``steps``
  None: the config's own; refuses weights already in ``out`` unless ``force``: harness.prepare_out),
  returning a JSON-ready summary (at least ``weights``, the file written).

The built-in trainers are registered like a plugin's, in pyproject.toml. Listing names imports nothing
but the entry-point metadata; :func:`get` imports the one trainer asked for.
"""

from __future__ import annotations

import difflib
from dataclasses import fields, is_dataclass, replace

from barn_eval.registry import Entry, EntryPoints
from barn_eval.training.harness import TrainError

GROUP = "barn_eval.trainers"
_TRAINERS = EntryPoints(GROUP, "trainer", TrainError)


def entries() -> dict[str, Entry]:
    return dict(sorted(_TRAINERS.entries().items()))


def names() -> list[str]:
    return list(entries())


def get(name: str):
    """The trainer registered as ``name`` (imports its module only)."""
    eps = entries()
    if name not in eps:
        raise _TRAINERS.unknown(name, list(eps))
    obj = _TRAINERS.load(eps[name].target)
    if isinstance(obj, type):
        obj = obj()
    for need in ("config", "train"):
        if not callable(getattr(obj, need, None)):
            raise TrainError(f"trainer {name!r} ({eps[name].target}) has no {need}() method; see 'add a trainer' "
                             f"in the README")
    return obj


def apply_sets(cfg, sets) -> object:
    """``cfg`` with the ``--set`` items applied: ``SECTION.KEY=VALUE`` for a field of a sub-config
    (a dataclass-valued field), ``KEY=VALUE`` for a plain field; every section rebuilt strictly by
    barn_eval.config.build (unknown keys and bad values are ConfigErrors naming the valid ones)."""
    from barn_eval.config import ConfigError, build

    sections = {f.name for f in fields(cfg) if is_dataclass(getattr(cfg, f.name))}
    grouped: dict[str, dict] = {}
    top: dict = {}
    for item in sets:
        if "=" not in item:
            raise TrainError(f"bad --set {item!r}; write SECTION.KEY=VALUE or KEY=VALUE")
        key, value = (s.strip() for s in item.split("=", 1))
        if "." in key:
            sec, k = key.split(".", 1)
            if sec not in sections:
                raise TrainError(f"--set {key}: unknown section {sec!r}; sections: {', '.join(sorted(sections))}")
            grouped.setdefault(sec, {})[k] = value
        else:
            top[key] = value
    for sec, vals in grouped.items():
        cur = getattr(cfg, sec)
        merged = {f.name: getattr(cur, f.name) for f in fields(cur)}
        for k in vals:
            if k not in merged:
                close = difflib.get_close_matches(k, list(merged), n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ConfigError(f"{type(cur).__name__}: unknown key {k!r}{hint}; valid keys: {', '.join(merged)}")
        merged.update(vals)
        cfg = replace(cfg, **{sec: build(type(cur), merged)})
    if top:
        merged = {f.name: getattr(cfg, f.name) for f in fields(cfg)}
        for k in top:
            if k not in merged or k in sections:
                plain = [k2 for k2 in merged if k2 not in sections]
                raise ConfigError(f"{type(cfg).__name__}: unknown key {k!r}; valid keys: {', '.join(plain)}, "
                                  f"{', '.join(sorted(s + '.KEY' for s in sections))}")
        merged.update(top)
        cfg = build(type(cfg), merged)  # sub-configs pass through unchanged
    return cfg
