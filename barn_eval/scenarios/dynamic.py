"""Dynamic BARN (DynaBARN-like): a BARN world (generated or imported set) with moving cylinders on
seeded trajectories across its reference path.

The static world is untouched: start, goal, obstacles, and the reference path, so the path length
and OT of a dynamic episode are exactly those of the static world (no recomputation: DynaBARN's
published harness gets a negative path length from a sign error; here the world's own
``path_length`` is used as is).

Per episode, from the episode seed (``np.random.SeedSequence([seed, DYNAMIC_STREAM])``):
``N_MOVING`` (3) cylinders of radius ``RADIUS`` (0.2 m). Each picks a point at a uniform arc length
s of the reference path in [3 m, length - 1.5 m] (past the containment box), a crossing direction
within 30 degrees of the path's normal there, and shuttles back and forth along the free segment
through that point in that direction (extended up to 2 m each way while the cylinder stays 3 cm
clear of every static obstacle; at least 0.6 m long, else drawn again) at a constant speed from
[0.3, 1.0] m/s. Its first pass over the path point is at the nominal robot's arrival there
(s / max speed) times a factor from [0.8, 1.5].

Marked region: none (the change rate column is left empty).
"""

from __future__ import annotations

import math

import numpy as np

from barn_eval.scenarios import (
    ScenarioError,
    ScenarioInstance,
    arc_lengths,
    point_at,
    timed_obstacle,
)
from barn_eval.worlds.world import World

N_MOVING = 3
RADIUS = 0.2  # m
SPEED = (0.3, 1.0)  # m/s, uniform
CROSS_FACTOR = (0.8, 1.5)
MAX_HALF = 2.0  # m, each way from the path point
MIN_LEN = 0.6  # m
CLEAR = 0.03  # m
DYNAMIC_STREAM = 0xD1BA


def _free(x: float, y: float, cyl: np.ndarray, box: np.ndarray) -> bool:
    from barn_eval.sim.collision import clearance_kernel

    return clearance_kernel(x, y, 0.0, 0.0, 0.0, cyl, box) >= RADIUS + CLEAR


def dynamic_instance(world: World, world_id: int, max_speed: float, seed: int) -> ScenarioInstance:
    path = np.asarray(world.path, dtype=float)
    name = f"dynamic/{world.name}"
    if len(path) < 2 or not (math.isfinite(world.path_length) and world.path_length > 4.5):
        raise ScenarioError(f"scenario {name!r}: the world has no reference path long enough for crossings "
                            f"(length {world.path_length!r} m)")
    cyl = np.ascontiguousarray(world.cylinders, dtype=np.float64)
    box = np.ascontiguousarray(world.boxes, dtype=np.float64)
    total = float(arc_lengths(path)[-1])
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), DYNAMIC_STREAM]))
    moving = []
    for k in range(N_MOVING):
        for _attempt in range(200):
            s = float(rng.uniform(3.0, total - 1.5))
            c, u = point_at(path, s)
            ang = math.pi / 2 + float(rng.uniform(-math.pi / 6, math.pi / 6))
            d = np.array([math.cos(ang) * u[0] - math.sin(ang) * u[1], math.sin(ang) * u[0] + math.cos(ang) * u[1]])
            if not _free(c[0], c[1], cyl, box):
                continue
            ends = []
            for sgn in (-1.0, 1.0):
                h = 0.0
                while h < MAX_HALF:
                    q = c + sgn * (h + 0.05) * d
                    if not _free(q[0], q[1], cyl, box):
                        break
                    h += 0.05
                ends.append(h)
            if ends[0] + ends[1] < MIN_LEN:
                continue
            p0, p1 = c - ends[0] * d, c + ends[1] * d
            speed = float(rng.uniform(*SPEED))
            t_meet = s / float(max_speed) * float(rng.uniform(*CROSS_FACTOR))
            moving.append(timed_obstacle(name, k, np.array([p0, p1]), ends[0], t_meet, speed, shape="circle",
                                         radius=RADIUS, mode="back_and_forth", name=f"cylinder{k}"))
            break
        else:
            raise ScenarioError(f"scenario {name!r}: no free crossing found for moving cylinder {k} in 200 draws")
    return ScenarioInstance(name, "barn", world, tuple(moving), None,
                            {"world_id": int(world_id)})
