"""Crowds (the seed paper's REnv4 and REnv5, made concrete): an open walled room with pedestrians
on seeded smooth paths crossing the robot's line.

Room: x in [-1, 11], y in [-4, 4] (walls 0.1 m thick). Pedestrians are circles of radius
``PED_RADIUS`` (0.25 m) walking at a constant speed drawn from [0.5, 1.5] m/s along a smooth curve
(a parabola bending by up to 0.08 t^2 m, sampled at 17 points) that crosses the robot's line (start to goal) at a
seeded point, at the moment the nominal robot (the line at the run's maximal speed) reaches that
point times a seeded factor in [0.6, 2.0]; each walks its curve once, from wall side to wall side.
Every draw comes from the episode seed (``np.random.SeedSequence([seed, CROWD_STREAM])``): the same
seed gives the same crowd, for every planner.

Variants (instance ids in this order):

- ``renv4``: start (0, 0) heading +x, goal (10, 0), 5 pedestrians: 8 instances;
- ``renv5``: the same room with 6 static pillars (0.4 x 0.4 m boxes, seeded per instance, kept
  0.9 m off the line) and 8 pedestrians: 6 instances;
- ``seq``: REnv5's sequential goals as a chain of legs S -> G1 -> G2 -> G3 through the room, each
  leg an instance of its own (start at the previous leg's goal, heading to the next; 4 pedestrians
  crossing that leg's line), scored as a separate episode: 3 legs x 2 repetitions = 6 instances.
  The episode loop has one goal per episode, and planners that plan once per reset (the global
  path of the classical ones) would need a new reset at each goal anyway; separate legs keep every
  leg's score, OT and verdict those of an ordinary episode. A leg starts at its nominal start
  whatever the previous leg did (legs are independent, like the runs of a BARN world).

Marked region: a disc of 2 m around the middle of the robot's line (where the crossings are).
"""

from __future__ import annotations

import math

import numpy as np

from barn_eval.scenarios import (
    ScenarioError,
    ScenarioInstance,
    ScenarioSet,
    arc_lengths,
    timed_obstacle,
    validate,
)
from barn_eval.scenarios import wall as _wall
from barn_eval.worlds.world import World

ROOM = (-1.0, -4.0, 11.0, 4.0)  # xmin, ymin, xmax, ymax
PED_RADIUS = 0.25  # m
PED_SPEED = (0.5, 1.5)  # m/s, uniform
CROSS_FACTOR = (0.6, 2.0)  # crossing time / the nominal robot's arrival there
PILLAR = 0.4  # m, REnv5's static pillars (square)
CROWD_STREAM = 0xC0D5  # the crowd's own random stream of the episode seed
SEQ_CHAIN = ((0.5, -2.5), (9.5, -2.0), (6.0, 2.5), (0.5, 2.0))  # S, G1, G2, G3
REGION_RADIUS = 2.0  # m

VARIANTS = (("renv4", 8, 5, 0), ("renv5", 6, 8, 6))  # (name, instances, pedestrians, pillars)
SEQ_REPEATS = 2
SEQ_PEDESTRIANS = 4


def _instances() -> tuple[tuple, ...]:
    out = []
    for name, n, peds, pillars in VARIANTS:
        out += [(f"{name}/{k}", name, k, peds, pillars, None) for k in range(n)]
    for rep in range(SEQ_REPEATS):
        out += [(f"seq/{rep}/leg{leg + 1}", "seq", rep, SEQ_PEDESTRIANS, 0, leg)
                for leg in range(len(SEQ_CHAIN) - 1)]
    return tuple(out)


CROWD_INSTANCES = _instances()


def room_boxes() -> list[tuple]:
    x0, y0, x1, y1 = ROOM
    return [_wall(x0, y0, x1, y0), _wall(x0, y1, x1, y1), _wall(x0, y0, x0, y1), _wall(x1, y0, x1, y1)]


def _pillars(rng: np.random.Generator, n: int, a, b) -> list[tuple]:
    """n square pillars in the room, at least 0.9 m from the segment a-b, 1 m from its ends and
    0.3 m apart (drawn until they fit)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    out = []
    for _ in range(2000):
        if len(out) == n:
            break
        p = np.array([rng.uniform(ROOM[0] + 0.8, ROOM[2] - 0.8), rng.uniform(ROOM[1] + 0.8, ROOM[3] - 0.8)])
        u = (b - a) / np.linalg.norm(b - a)
        t = float(np.clip(np.dot(p - a, u), 0.0, np.linalg.norm(b - a)))
        if np.linalg.norm(p - (a + t * u)) < 0.9 + PILLAR / 2 or min(np.linalg.norm(p - a), np.linalg.norm(p - b)) < 1.0:
            continue
        if any(math.hypot(p[0] - q[0], p[1] - q[1]) < PILLAR + 0.3 for q in out):
            continue
        out.append((float(p[0]), float(p[1]), PILLAR, PILLAR, 0.0))
    return out


def pedestrian_path(rng: np.random.Generator, a, b) -> tuple[np.ndarray, float, float]:
    """(17 points of a smooth crossing curve, arc length at the crossing, the crossing's arc length
    along a-b) for one pedestrian crossing segment a-b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    ln = float(np.linalg.norm(b - a))
    u = (b - a) / ln
    n = np.array([-u[1], u[0]])
    s_cross = rng.uniform(0.2, 0.8) * ln
    c = a + s_cross * u
    ang = rng.uniform(math.radians(55), math.radians(125)) * rng.choice([-1.0, 1.0])
    d = math.cos(ang) * u + math.sin(ang) * n  # walking direction at the crossing
    # half-lengths until ~0.45 m off the walls, both ways
    halves = []
    for sgn in (-1.0, 1.0):
        h = 0.0
        while h < 6.0:
            q = c + sgn * (h + 0.1) * d
            if not (ROOM[0] + 0.45 <= q[0] <= ROOM[2] - 0.45 and ROOM[1] + 0.45 <= q[1] <= ROOM[3] - 0.45):
                break
            h += 0.1
        halves.append(max(h, 0.5))
    # a parabola through c, tangent to d there, bending sideways by kappa t^2 (|kappa| <= 0.08 / m);
    # straight when the bend would leave the room; sample 8 of 17 is c
    nd = np.array([-d[1], d[0]])
    t = np.concatenate([np.linspace(-halves[0], 0.0, 9), np.linspace(0.0, halves[1], 9)[1:]])[:, None]
    kappa = float(rng.uniform(-0.08, 0.08))
    pts = c + t * d + kappa * t**2 * nd
    lo, hi = np.array([ROOM[0] + 0.4, ROOM[1] + 0.4]), np.array([ROOM[2] - 0.4, ROOM[3] - 0.4])
    if not (np.all(pts >= lo) and np.all(pts <= hi)):
        pts = c + t * d
    s_meet = float(arc_lengths(pts)[8])
    return pts, s_meet, float(s_cross)


def _through_static(pts: np.ndarray, world: World) -> bool:
    from barn_eval.sim.collision import clearance_kernel

    cyl = np.ascontiguousarray(world.cylinders, dtype=np.float64)
    box = np.ascontiguousarray(world.boxes, dtype=np.float64)
    dense = np.vstack([np.linspace(p, q, 6, endpoint=False) for p, q in zip(pts[:-1], pts[1:])] + [pts[-1:]])
    return any(clearance_kernel(float(x), float(y), 0.0, 0.0, 0.0, cyl, box) < PED_RADIUS + 0.02 for x, y in dense)


def crowd_instance(name: str, variant: str, a, b, n_peds: int, n_pillars: int, max_speed: float, seed: int,
                   pillar_seed: int) -> ScenarioInstance:
    """One crowd episode: the room (with pillars), start a heading to goal b, pedestrians from ``seed``."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    boxes = room_boxes() + _pillars(np.random.default_rng(np.random.SeedSequence([pillar_seed, 0x9111])),
                                    n_pillars, a, b)
    yaw = math.atan2(b[1] - a[1], b[0] - a[0])
    world = World(name=name, cylinders=np.zeros((0, 3)), boxes=np.array(boxes), start=(a[0], a[1], yaw),
                  goal=tuple(b), path=np.array([a, b]), params={"kind": "crowd", "variant": variant})
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), CROWD_STREAM]))
    moving = []
    for k in range(n_peds):
        for _attempt in range(50):
            pts, s_meet, s_cross = pedestrian_path(rng, a, b)
            speed = float(rng.uniform(*PED_SPEED))
            t_meet = s_cross / float(max_speed) * float(rng.uniform(*CROSS_FACTOR))
            ob = timed_obstacle(name, k, pts, s_meet, t_meet, speed, shape="circle", radius=PED_RADIUS,
                                mode="once", name=f"pedestrian{k}")
            if _through_static(pts, world):
                continue  # the curve runs through a pillar: draw again (from the same stream)
            try:
                validate(ScenarioInstance(name, variant, world, (ob,)))
            except ScenarioError:
                continue  # drawn on the robot: draw again
            moving.append(ob)
            break
    mid = 0.5 * (a + b)
    return ScenarioInstance(name, variant, world, tuple(moving), (float(mid[0]), float(mid[1]), REGION_RADIUS))


class CrowdSet(ScenarioSet):
    """The built-in crowd suite: ``len(CROWD_INSTANCES)`` instances (20) per speed."""

    def __init__(self):
        super().__init__("crowd", "crowd", len(CROWD_INSTANCES))

    @property
    def trace_ids(self) -> tuple[int, ...]:
        return (0, next(i for i, r in enumerate(CROWD_INSTANCES) if r[1] == "seq"))

    def instance(self, i: int, max_speed: float, seed: int) -> ScenarioInstance:
        i = self._check_id(i)
        label, variant, k, peds, pillars, leg = CROWD_INSTANCES[i]
        if leg is None:
            a, b = (0.0, 0.0), (10.0, 0.0)
        else:
            a, b = SEQ_CHAIN[leg], SEQ_CHAIN[leg + 1]
        return crowd_instance(f"crowd/{label}", variant, a, b, peds, pillars, max_speed, seed,
                              pillar_seed=1000 + i)
