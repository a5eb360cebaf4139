"""Checked argument types shared by the verbs: a bad value is a one-line argparse error, exit 2."""

from __future__ import annotations

import argparse
import math


def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def nonnegative_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {v}")
    return v


def positive_seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite positive number of seconds, got {text}")
    return v


def add_profile_args(parser) -> None:
    """--profile and --profile-set, the same for every verb that simulates."""
    from barn_eval.sim.specs import LIDAR_PRESETS, PROFILES

    parser.add_argument("--profile", choices=tuple(PROFILES), default="ideal",
                        help="simulator profile: ideal (an exact unicycle that knows its pose) or gazebo (the "
                        "challenge's Gazebo Jackal: its body, drive lag and slip, drifting odometry, UST-10, "
                        "latency; calibrated on the challenge's Gazebo DWA log) (default: ideal)")
    parser.add_argument("--profile-set", action="append", default=[], metavar="FIELD=VALUE",
                        help="override one field of the profile (repeatable; 'none' turns an effect off), "
                        "e.g. turn_slip=0 or lag_v_s=none; see barn_eval/sim/specs.py SimProfile")
    parser.add_argument("--lidar", default=None, choices=tuple(LIDAR_PRESETS),
                        help="LiDAR preset: paper (1080 beams) or ust10 (720 beams, the Jackal's) (default: the "
                        "profile's: paper under ideal, ust10 under gazebo)")


def profile_sets(items) -> tuple[tuple[str, str], ...]:
    """--profile-set FIELD=VALUE items as sorted (field, value) pairs; a malformed item is a ValueError."""
    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not (eq and key.strip()):
            raise ValueError(f"bad --profile-set {item!r}; write FIELD=VALUE, e.g. plan_latency_s=0.1")
        out[key.strip()] = value.strip()
    return tuple(sorted(out.items()))
