"""The one text of an unknown registered name (protocols, simulator profiles, rule sets), with the closest
valid name when there is one."""

from __future__ import annotations

import difflib


def unknown_name(what: str, name, valid, plural: str = "") -> str:
    """``unknown WHAT 'x'; valid PLURAL: a, b (did you mean 'y'?)``."""
    valid = list(valid)
    close = difflib.get_close_matches(name, valid, n=1) if isinstance(name, str) else []
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown {what} {name!r}; valid{' ' + plural if plural else ''}: {', '.join(valid)}{hint}"
