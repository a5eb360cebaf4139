"""Strict construction of typed configs from dicts, TOML files and ``key=value`` overrides.

An unknown key is an error naming the key and the valid ones; a value of the
wrong type is an error naming the field, the value and the expected type.
"""

from __future__ import annotations

import dataclasses
import difflib
import tomllib
import typing
from pathlib import Path


class ConfigError(ValueError):
    """A config that cannot be built: the message names the field and the fix."""


def field_docs(cls) -> list[tuple[str, str, object, str]]:
    """(name, type, default, help) for each field of a config dataclass."""
    out = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None
        )
        tp = hints.get(f.name, f.type)
        out.append((f.name, getattr(tp, "__name__", str(tp)), default, f.metadata.get("help", "")))
    return out


def _coerce(cls_name: str, name: str, tp, value):
    origin = typing.get_origin(tp)
    if tp is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false", "1", "0", "yes", "no"):
            return value.lower() in ("true", "1", "yes")
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, str):
            try:
                return int(value)
            except ValueError:
                pass
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                pass
    elif tp is str:
        if isinstance(value, str):
            return value
    elif origin is tuple:
        if isinstance(value, str):
            value = [v for v in value.split(",") if v.strip()]
        if isinstance(value, (list, tuple)):
            args = typing.get_args(tp)
            inner = args[0] if args else float
            return tuple(_coerce(cls_name, name, inner, v) for v in value)
    else:
        return value
    tname = getattr(tp, "__name__", str(tp))
    raise ConfigError(f"{cls_name}.{name}: expected {tname}, got {value!r}")


def build(cls, values: dict | None = None):
    """Build config ``cls`` from ``values`` (strict keys and types), then validate."""
    values = dict(values or {})
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    kwargs = {}
    for key, value in values.items():
        if key not in names:
            close = difflib.get_close_matches(key, names, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(
                f"{cls.__name__}: unknown key {key!r}{hint}; valid keys: {', '.join(names)}"
            )
        kwargs[key] = _coerce(cls.__name__, key, hints[key], value)
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        if isinstance(e, ConfigError):
            raise
        raise ConfigError(f"{cls.__name__}: {e}") from None


def load_toml(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such config file")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not a UTF-8 text file (byte {e.start}); TOML config files are UTF-8") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML ({e})") from None


def parse_overrides(items: list[str] | None) -> dict:
    """['a=1', 'b=x'] -> {'a': '1', 'b': 'x'} (typed later by :func:`build`)."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError(f"bad override {item!r}; write KEY=VALUE")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out
