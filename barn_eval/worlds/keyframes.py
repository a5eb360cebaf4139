"""Keyframes of a DynaBARN mover as data: the checked (t, x, y) rows and their error.

The importer (barn_eval.worlds.dynabarn_io) checks them when it writes a world set, the simulator's
keyframed movers (barn_eval.sim.keyframes, the motion itself) when it builds one.
"""

from __future__ import annotations

import math


class KeyframeError(ValueError):
    """Keyframes that cannot animate an obstacle; the message names the obstacle and the entry."""


def check_keyframes(name: str, keyframes, loop_s) -> tuple[tuple[float, float, float], ...]:
    """The keyframes as a tuple of (t, x, y) floats, or KeyframeError naming the obstacle and the fault:
    fewer than 2 keyframes, a non-finite value, decreasing times, times outside [0, loop_s]."""
    label = f"mover {name!r}"
    if isinstance(loop_s, bool) or not isinstance(loop_s, (int, float)) or not math.isfinite(loop_s) or loop_s <= 0:
        raise KeyframeError(f"{label}: loop_s must be a positive finite number of seconds, got {loop_s!r}")
    try:
        kf = [tuple(float(v) for v in row) for row in keyframes]
    except (TypeError, ValueError):
        raise KeyframeError(f"{label}: keyframes must be a list of [t, x, y] numbers, got {keyframes!r}") from None
    if len(kf) < 2:
        raise KeyframeError(f"{label}: {len(kf)} keyframe(s); an animation needs at least 2")
    for i, row in enumerate(kf):
        if len(row) != 3:
            raise KeyframeError(f"{label}: keyframe {i} has {len(row)} values, expected [t, x, y]")
        if not all(math.isfinite(v) for v in row):
            raise KeyframeError(f"{label}: keyframe {i} holds a non-finite value {list(row)!r}")
        if i and row[0] < kf[i - 1][0]:
            raise KeyframeError(f"{label}: keyframe {i} time {row[0]!r} s is before keyframe {i - 1}'s "
                                f"{kf[i - 1][0]!r} s; times must not decrease")
    if kf[0][0] < 0 or kf[-1][0] > float(loop_s) + 1e-9:
        raise KeyframeError(f"{label}: keyframe times {kf[0][0]!r}..{kf[-1][0]!r} s lie outside the loop "
                            f"[0, {loop_s!r}] s")
    return tuple(kf)
