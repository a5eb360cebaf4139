"""DynaBARN: the challenge's 60 dynamic worlds (imported: worlds/dynabarn), their movers keyframed exactly as
Gazebo's PoseAnimation moves them (:mod:`barn_eval.sim.keyframes`).

One instance per (world, episode seed): the world's walls, start, goal and straight 20 m reference path as
imported, and its movers with one **phase**, the world's animation clock at navigation start. In Gazebo
every plugin of a world animates on the same sim time, so one offset moves them all: mover j is at
``p_j(fmod(t + phase, loop_j))``. The challenge does not control the phase (the clock starts at world load,
navigation seconds later), so by default it is drawn per run from the episode seed, uniform over
``[0, the world's longest loop)`` (``np.random.SeedSequence([seed, DYNABARN_STREAM])``): reproducible from the
episode identity, different between runs. ``phase_s`` fixes it (``barn-eval benchmark --phase S``).

A mover that overlaps the robot at navigation start is a collision at t = 0 (barn_eval.episode.loop), as in
Gazebo, where the contact ends the run; the hazards the README names (world 23 ``mediumlibobs_190``,
worlds 49 and 50 ``hardlibobs_5``) are such phases.

Marked region: none (the change rate column is left empty).
"""

from __future__ import annotations

import math

import numpy as np

from barn_eval import protocol as P
from barn_eval.scenarios import ScenarioError, ScenarioInstance
from barn_eval.sim.keyframes import KeyframedObstacle, KeyframeError
from barn_eval.worlds.world import World

DYNABARN_STREAM = 0xDB21


def is_dynabarn_set(ws) -> bool:
    """A world set imported from DynaBARN (its index says so)."""
    return getattr(ws, "index", {}).get("source") == "dynabarn"


def draw_phase(world: World, seed: int) -> float:
    """The world's animation clock at navigation start for the episode seed ``seed`` (s)."""
    loops = [float(m["loop_s"]) for m in world.params.get("movers", ())]
    if not loops:
        raise ScenarioError(f"scenario 'dynabarn/{world.name}': the world has no movers; import DynaBARN with "
                            f"'barn-eval worlds import ../shared/dynabarn --out worlds/dynabarn'")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), DYNABARN_STREAM]))
    return float(rng.uniform(0.0, max(loops)))


def movers(world: World, phase_s: float) -> tuple[KeyframedObstacle, ...]:
    out = []
    for m in world.params.get("movers", ()):
        try:
            out.append(KeyframedObstacle(keyframes=m["keyframes"], loop_s=m["loop_s"], radius=m["radius"],
                                         clock_offset_s=float(phase_s), name=m["name"]))
        except (KeyError, TypeError, KeyframeError) as e:
            raise ScenarioError(f"scenario 'dynabarn/{world.name}': mover {m.get('name', '?')!r}: {e}; "
                                f"re-import the set") from None
    return tuple(out)


def dynabarn_instance(world: World, world_id: int, seed: int, phase_s: float | None = None) -> ScenarioInstance:
    if phase_s is None:
        phase = draw_phase(world, seed)
    elif isinstance(phase_s, bool) or not isinstance(phase_s, (int, float)) or not math.isfinite(phase_s):
        raise ScenarioError(f"dynabarn phase must be a finite number of seconds, got {phase_s!r}")
    else:
        phase = float(phase_s)
    level = P.dynabarn_level(world_id) if 0 <= world_id < P.DYNABARN_N_WORLDS else "other"
    name = f"dynabarn/{level}/{int(world_id)}/phase{phase:.3f}"
    return ScenarioInstance(name, level, world, movers(world, phase), None,
                            {"world_id": int(world_id), "phase_s": phase})
