"""The BARN-like training worlds and their reset distribution, shared by the trainers.

- :class:`WorldsConfig`: where the E2E and DRL-VO episodes happen (``worlds/train``: generated with another
  seed than the test sets, which are refused by name here and by content hash in :func:`load_train_worlds`:
  barn_eval.worlds.heldout).
- :func:`barn_episodes`: the BARN start-or-path reset distribution of :class:`~barn_eval.training.vec_env.
  VecTrainEnv`: a world drawn uniformly, then the BARN start with probability ``start_prob``, else a random
  point of the leading ``path_frac`` of its reference path heading along it plus uniform +-``yaw_noise``
  (:func:`barn_eval.training.sim.reset_on_path`); the goal is the world's, success the protocol's
  SUCCESS_RADIUS. DRL-NSUO mixes it with its rooms (planners/drl_nsuo/train_env.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from barn_eval import protocol as P
from barn_eval.training.sim import reset_on_path, training_profile
from barn_eval.training.vec_env import EpisodeStart
from barn_eval.worlds.heldout import refuse_test_worlds
from barn_eval.worlds.world import World, WorldError, resolve_world_set

FORBIDDEN_SETS = ("barn300", "barn_real", "barn_real_sample")  # test sets: never trained on


@dataclass(frozen=True)
class WorldsConfig:
    """Where training episodes happen."""

    world_set: str = "train"  # world set name under worlds/ or a folder (never the test set barn300)
    world_ids: tuple[int, ...] = ()  # subset of the set; () = all
    start_prob: float = 0.5  # chance an episode starts at the BARN start (else on the reference path)
    path_frac: float = 0.7  # random starts lie on this leading fraction of the reference path
    yaw_noise: float = 0.5  # rad, uniform +- noise on the heading of a random start
    speeds: tuple[float, ...] = (0.5, 1.0)  # m/s, the run's maximal speed is drawn from these per episode
    profile: str = "ideal"  # simulator profile of the training robots (barn_eval.sim.specs.PROFILES)

    def __post_init__(self):
        if Path(self.world_set).name in FORBIDDEN_SETS:
            raise ValueError(f"WorldsConfig.world_set {self.world_set!r} is a test set; train on 'train'")
        if not 0.0 <= self.start_prob <= 1.0:
            raise ValueError(f"WorldsConfig.start_prob must be in [0, 1], got {self.start_prob}")
        if not 0.0 < self.path_frac <= 1.0:
            raise ValueError(f"WorldsConfig.path_frac must be in (0, 1], got {self.path_frac}")
        if not self.speeds or any(not (s > 0) for s in self.speeds):
            raise ValueError(f"WorldsConfig.speeds must be positive m/s values, got {self.speeds!r}")
        training_profile(self.profile)  # KeyError listing the profiles


def load_train_worlds(world_set: str, world_ids=()) -> list[World]:
    """The worlds ``world_ids`` (() = all) of ``world_set``, refusing a test set by name and by content."""
    ws = resolve_world_set(world_set)
    if ws.name in FORBIDDEN_SETS or ws.root.name in FORBIDDEN_SETS:
        raise WorldError(f"{ws.root}: {ws.name!r} is a test set; never train on it (train on worlds/train)")
    ids = tuple(world_ids) or tuple(ws.ids)
    worlds = [ws.load(i) for i in ids]
    refuse_test_worlds(ws, worlds)  # by content hash: a renamed copy or subset of a test set too
    return worlds


def barn_episodes(worlds: list[World], *, start_prob: float, path_frac: float, yaw_noise: float,
                  max_steps: int, path: str = "centers"):
    """The BARN start-or-path reset distribution over ``worlds`` (see the module docstring); ``path``:
    the reference path the random starts lie on, ``"centers"`` (World.path_centers(), E2E and DRL-VO) or
    ``"path"`` (World.path, DRL-NSUO)."""
    if not worlds:
        raise ValueError("barn_episodes needs at least one world")
    if path not in ("centers", "path"):
        raise ValueError(f"barn_episodes: path must be 'centers' or 'path', got {path!r}")

    def draw(rb) -> EpisodeStart:
        rng = rb.rng
        world = worlds[int(rng.integers(len(worlds)))]
        ref = world.path_centers() if path == "centers" else world.path
        from_start = reset_on_path(rb.sims[world].sim, ref, world.start, rng, start_prob=start_prob,
                                   path_frac=path_frac, yaw_noise=yaw_noise)
        return EpisodeStart(world, np.array(world.goal, dtype=np.float64), P.SUCCESS_RADIUS, max_steps,
                            from_start, "barn")

    return draw
