"""E-Band: bubble radius from the costmap, the overlap / refinement rules, forces, and whole episodes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from barn_eval import registry
from barn_eval.episode.loop import run_episode
from barn_eval.protocol import Status
from barn_eval.sim.testworlds import corridor_world
from barn_eval.worlds.world import resolve_world_set
from planners.eband import EBandConfig, bubble_radius


def _cost(values):
    return np.array(values, dtype=np.uint8)


def test_bubble_radius_formula():
    cost = _cost([[0, 177, 252, 253, 254, 100]])
    r = [bubble_radius(cost, 0.0, 0.0, 0.05, 0.025, 0.05 * k + 0.025, 10.0) for k in range(6)]
    assert math.isclose(r[0], -math.log(1 / 252) / 10)  # free: c = 0 counts as 1 -> 0.553 m
    assert math.isclose(r[0], 0.5529429, rel_tol=1e-6)
    assert math.isclose(r[1], -math.log(177 / 252) / 10) and 0.035 < r[1] < 0.0354  # 0.30 m from an obstacle
    assert r[2] == 0.0 and r[3] == 0.0 and r[4] == 0.0  # 252 -> 0; inscribed and lethal are invalid
    assert math.isclose(r[5], -math.log(100 / 252) / 10)
    # off the map counts as cost 1 (calcObstacleKinematicDistance), as free space; it was invalid here
    # before the source check of issue 18
    assert math.isclose(bubble_radius(cost, 0.0, 0.0, 0.05, -1.0, 0.0, 10.0), r[0])


# The refinement, force and optimisation kernels are checked against the source in
# tests/test_eband_source.py (removeAndFill's halving replaced the greedy pass tested here before).


def test_empty_corridor_is_solved():
    r = run_episode(corridor_world(), registry.make("eband"), max_speed=0.5, seed=0)
    assert r.status == Status.SUCCESS and r.min_clearance_m > 0.5
    # free-space speed: 2 x 0.7 x 0.553 x vmax = 0.774 vmax at most
    assert 10.0 / 0.5 < r.time_s < 10.0 / (0.5 * 0.7)


def test_real_barn_world_is_solved():
    w = resolve_world_set("barn_real_sample").load(1)
    r = run_episode(w, registry.make("eband"), max_speed=0.5, seed=0)
    assert r.status == Status.SUCCESS, r


def test_config_bad_values():
    with pytest.raises(ValueError, match="min_relative_overlap"):
        EBandConfig(min_relative_overlap=0.0)
    with pytest.raises(ValueError, match="max_vel_lin"):
        EBandConfig(max_vel_lin=-0.75)
    with pytest.raises(ValueError, match="num_iterations"):
        EBandConfig(num_iterations=-1)


def test_bubble_radii_equal_bubble_radius_point_by_point():
    from planners._eband_kernels import bubble_radii, bubble_radius

    rng = np.random.default_rng(7)
    cost = rng.choice(np.array([0, 1, 17, 128, 252, 253, 254, 255], dtype=np.uint8), size=(40, 30))
    xs, ys = rng.uniform(-0.5, 2.5, 500), rng.uniform(-0.5, 2.0, 500)  # some off the map
    got = bubble_radii(cost, 0.0, 0.0, 0.05, xs, ys, 10.0)
    ref = [bubble_radius(cost, 0.0, 0.0, 0.05, float(x), float(y), 10.0) for x, y in zip(xs, ys)]
    assert got.tolist() == ref and 0.0 in ref and any(r > 0 for r in ref)
