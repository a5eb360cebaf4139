"""The BARN protocol: the one home of every constant of the benchmark.

Nothing else in barn-eval writes these numbers again; import them from here.
Facts from the BARN dataset (Perille et al., SSRR 2020) and the ICRA BARN
Challenge's ``run.py``; see ``docs`` in the repository for the sources.
"""

from __future__ import annotations

import math
from enum import Enum

import numpy as np

# --------------------------------------------------------------------------
# World geometry (the real BARN world frame, shared by generated and imported
# worlds exactly).
# --------------------------------------------------------------------------
GRID_SIZE = 30  # cells per side of the obstacle field
CELL_SIZE = 0.15  # m, grid pitch
CYLINDER_RADIUS = 0.075  # m, every BARN obstacle is this cylinder
CYLINDER_HEIGHT = 1.0  # m, only used for 3D export
FIELD_X0 = -4.425  # m, x of the centre of field cell (r=0, .)
FIELD_Y0 = 5.175  # m, y of the centre of field cell (., c=0)
# The challenge maps path-file cells with a half-cell... different offset:
PATH_X0 = -4.575  # m, x = 0.15 r - 4.575 (challenge run.py)
PATH_Y0 = 5.075  # m, y = 0.15 c + 5.075 (challenge run.py)

START_POSE = (-2.25, 3.0, math.pi / 2)  # x, y, yaw of the robot at t = 0
GOAL_XY = (-2.25, 13.0)  # 10 m straight ahead of the start
SUCCESS_RADIUS = 1.0  # m, success = within this distance of the goal
TIMEOUT_S = 100.0  # s, episode time limit
CLOCK_MOVE_THRESHOLD = 0.1  # m, the challenge starts its clock after this much motion
# The challenge's run.py of March 2022 (commit 9eb0fa1), under which the Gazebo DWA log was written
# (../shared/gazebo_dwa_calibration, "Corrections"): start x -2 (not -2.25), yaw 1.57, success 0.5 m.
START_POSE_2022 = (-2.0, 3.0, 1.57)
GOAL_XY_2022 = (-2.0, 13.0)
SUCCESS_RADIUS_2022 = 0.5  # m

# Containment box the robot starts in (cylinders, as in the BARN .world files).
BOX_BACK_Y = 0.075  # m, back wall along this y
BOX_SIDE_X = (-4.425, -0.075)  # m, side walls along these x
BOX_SIDE_Y_MAX = 4.95  # m, side walls run from the back wall up to about here

# Cellular automaton (BARN generator rules)
CA_FILL_VALUES = (0.15, 0.20, 0.25, 0.30)
CA_SMOOTH_VALUES = (2, 3, 4)
CA_WORLDS_PER_SET = 25
CA_BIRTH = 5  # a cell fills at >= 5 filled 8-neighbours
CA_DEATH = 1  # and empties at <= 1
CSPACE_RADIUS_CELLS = 2  # robot radius in cells for the C-space
ASTAR_NEAR_OBSTACLE_M = 0.3  # the 5/d penalty applies within this distance
ASTAR_NEAR_OBSTACLE_GAIN = 5.0

# --------------------------------------------------------------------------
# Robot (Clearpath Jackal)
# --------------------------------------------------------------------------
JACKAL_LENGTH = 0.42  # m, design-card footprint
JACKAL_WIDTH = 0.21  # m
JACKAL_COSTMAP_LENGTH = 0.42  # m, the BARN move_base footprint (+-0.21 x +-0.165)
JACKAL_COSTMAP_WIDTH = 0.33  # m
JACKAL_MAX_V = 2.0  # m/s
JACKAL_MAX_ACC = 20.0  # m/s^2
JACKAL_MAX_W = 4.0  # rad/s
JACKAL_MAX_ALPHA = 25.0  # rad/s^2
JACKAL_CMD_TIMEOUT_S = 0.25  # s, the base stops if no command arrives for this long
PHYSICS_DT = 0.01  # s, fixed simulation step

BENCHMARK_SPEEDS = (0.5, 1.0)  # m/s, the paper's two maximal speeds

# --------------------------------------------------------------------------
# Test sets
# --------------------------------------------------------------------------
PAPER_SET_SIZE = 100  # the paper: 100 worlds drawn at random
PAPER_SET_SEED = 2025  # our fixed draw of those 100 worlds
CHALLENGE_WORLDS = tuple(range(0, 300, 6))  # 0, 6, ..., 294
CHALLENGE_RUNS = 10

# --------------------------------------------------------------------------
# DynaBARN (Nair et al., SSRR 2022; the challenge's dynamic worlds 300-359, run.py at bf5a226;
# ../shared/dynabarn/README.md): a 20 x 20 m arena, 5-24 keyframed cylinders, robot outside it at x = 11.
# --------------------------------------------------------------------------
DYNABARN_START_POSE = (11.0, 0.0, 3.14)  # x, y, yaw (run.py's INIT_POSITION, facing -x)
DYNABARN_GOAL_XY = (-9.0, 0.0)  # 20 m ahead of the start
DYNABARN_PATH_M = 20.0  # m, the intended reference path: the straight start-goal line (OT = this / max speed)
DYNABARN_SUCCESS_RADIUS = 1.0  # m
DYNABARN_TIMEOUT_S = 100.0  # s
DYNABARN_N_WORLDS = 60
DYNABARN_RUNS = 10  # runs per world, each with its own phase of the movers
DYNABARN_INDEX0 = 300  # the challenge's index of DynaBARN world 0
DYNABARN_LEVELS = (("easy", 0, 19), ("medium", 20, 39), ("hard", 40, 59))  # (name, first, last world)
DYNABARN_MOVER_RADIUS = 0.5  # m, every obstacle's cylinder (the importer reads it from each model)
# run.py's own DynaBARN score, as written: its path length is GOAL_POSITION[0] - INIT_POSITION[0] with the
# goal given relative to the start (-20), so -20 - 11 = -31 m; OT < 0 makes np.clip return its upper
# bound 8 OT, and every success scores OT / (8 OT) = 0.125 whatever its time.
DYNABARN_RUNPY_GOAL_X = -20.0  # m, run.py's GOAL_POSITION[0] (relative to the start)
DYNABARN_RUNPY_INIT_X = 11.0  # m, run.py's INIT_POSITION[0]


def dynabarn_level(world_id: int) -> str:
    """easy, medium or hard: the level of DynaBARN world ``world_id`` (0..59)."""
    for name, lo, hi in DYNABARN_LEVELS:
        if lo <= int(world_id) <= hi:
            return name
    raise ValueError(f"DynaBARN world id {world_id!r} outside 0..{DYNABARN_N_WORLDS - 1}")


def dynabarn_runpy_score(success: bool, time_s: float) -> float:
    """The challenge run.py's score of a DynaBARN run, its bug included (0.125 for every success)."""
    if not success:
        return 0.0
    path = DYNABARN_RUNPY_GOAL_X - DYNABARN_RUNPY_INIT_X
    ot = path / CHALLENGE_OPTIMAL_SPEED
    return float(ot / np.clip(time_s, SCORE_CLIP_LOW * ot, SCORE_CLIP_HIGH * ot))


# --------------------------------------------------------------------------
# Score
# --------------------------------------------------------------------------
CHALLENGE_OPTIMAL_SPEED = 2.0  # m/s, the challenge's OT = path / 2 m/s
SCORE_CLIP_LOW = 2.0  # x OT (the challenge used 4 until 2024)
SCORE_CLIP_HIGH = 8.0  # x OT
METRIC_VERSION = "barn-eval-score-v1"


class Status(str, Enum):
    """The verdict of one episode."""

    SUCCESS = "success"
    COLLISION = "collision"
    TIMEOUT = "timeout"
    ERROR = "error"


class ClockStart(str, Enum):
    """When the episode clock starts."""

    ZERO = "zero"  # at t = 0 (default of barn-eval)
    MOVED = "moved"  # the challenge's rule: once the robot has moved CLOCK_MOVE_THRESHOLD


DEFAULT_CLOCK_START = ClockStart.ZERO


def optimal_time(path_length: float, speed: float) -> float:
    """OT: the reference path length driven at ``speed``."""
    if speed <= 0:
        raise ValueError(f"optimal speed must be positive, got {speed}")
    return path_length / speed


def score(success: bool, time_s: float, path_length: float, speed: float) -> float:
    """BARN score of one run: 1[success] * OT / clip(AT, 2 OT, 8 OT).

    ``speed`` is the run's maximal speed for the paper's score (the default of
    the results table) or :data:`CHALLENGE_OPTIMAL_SPEED` for the challenge's.
    """
    if not success:
        return 0.0
    ot = optimal_time(path_length, speed)
    at = float(np.clip(time_s, SCORE_CLIP_LOW * ot, SCORE_CLIP_HIGH * ot))
    return ot / at


def paper_score(success: bool, time_s: float, path_length: float, max_speed: float) -> float:
    """The DRL-NSUO paper's score: OT = path / the run's maximal speed."""
    return score(success, time_s, path_length, max_speed)


def challenge_score(success: bool, time_s: float, path_length: float) -> float:
    """The BARN challenge's score: OT = path / 2 m/s."""
    return score(success, time_s, path_length, CHALLENGE_OPTIMAL_SPEED)


def field_cell_center(r, c):
    """World (x, y) of the centre of obstacle-field cell (r, c)."""
    return FIELD_X0 + CELL_SIZE * np.asarray(r), FIELD_Y0 + CELL_SIZE * np.asarray(c)


def path_cell_to_world(r, c):
    """World (x, y) of a path-file cell, as the challenge maps it."""
    return PATH_X0 + CELL_SIZE * np.asarray(r), PATH_Y0 + CELL_SIZE * np.asarray(c)


def reference_path_world(cells: np.ndarray, start=START_POSE[:2], goal=GOAL_XY) -> np.ndarray:
    """The challenge's reference path: cells mapped to the world, start prepended, goal appended."""
    cells = np.asarray(cells)
    x, y = path_cell_to_world(cells[:, 0], cells[:, 1])
    pts = np.column_stack([x, y]).astype(float)
    return np.vstack([np.array(start[:2], dtype=float), pts, np.array(goal, dtype=float)])


def path_length(points: np.ndarray) -> float:
    """Sum of segment lengths of a polyline."""
    points = np.asarray(points, dtype=float)
    if len(points) < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))
