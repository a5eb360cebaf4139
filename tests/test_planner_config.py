"""Planner configs: the documented defaults, strict building from dicts / TOML / --set, rejected values."""

from __future__ import annotations

import dataclasses
import math

import pytest

from barn_eval import registry
from barn_eval.cli.run import planner_overrides
from barn_eval.config import ConfigError, build, load_toml, parse_overrides
from planners.dwa import DWAConfig
from planners.eband import EBandConfig
from planners.fast_dwa import FastDWAConfig


def test_dwa_defaults_are_the_barn_challenge_values():
    c = DWAConfig()
    assert (c.acc_lim_x, c.acc_lim_theta, c.max_vel_x, c.min_vel_x) == (10.0, 20.0, 0.5, 0.1)
    assert (c.max_vel_theta, c.min_in_place_vel_theta, c.vx_samples, c.vtheta_samples) == (1.57, 0.314, 6, 20)
    assert (c.sim_time, c.sim_granularity, c.angular_sim_granularity) == (2.0, 0.02, 0.02)
    assert (c.pdist_scale, c.gdist_scale, c.occdist_scale, c.meter_scoring) == (0.75, 1.0, 0.1, True)
    assert (c.heading_lookahead, c.escape_vel, c.oscillation_reset_dist) == (0.325, -0.5, 0.05)
    assert (c.control_rate, c.resolution, c.obstacle_range, c.raytrace_range) == (20.0, 0.05, 2.5, 3.0)
    assert (c.inflation_radius, c.cost_scaling, c.footprint, c.footprint_padding) == (0.3, 10.0, "barn_costmap", 0.1)
    assert (c.local_size, c.global_size) == (10.0, 40.0)


def test_eband_defaults():
    c = EBandConfig()
    assert (c.min_relative_overlap, c.tiny_bubble_distance, c.tiny_bubble_expansion) == (0.7, 0.01, 0.01)
    assert (c.internal_force_gain, c.external_force_gain, c.num_iterations) == (1.0, 2.0, 3)
    assert (c.equilibrium_max_recursion_depth, c.equilibrium_relative_overshoot, c.significant_force) == (4, 0.75, 0.15)
    assert (c.costmap_weight, c.max_vel_lin, c.max_vel_th, c.min_vel_lin, c.k_prop) == (10.0, 0.75, 1.0, 0.1, 4.0)
    assert (c.bubble_velocity_multiplier, c.rotation_threshold_multiplier) == (2.0, 1.0)


@pytest.mark.parametrize("cls", [DWAConfig, FastDWAConfig, EBandConfig])
def test_every_field_is_documented_and_frozen(cls):
    c = cls()
    for f in dataclasses.fields(cls):
        assert f.metadata.get("help"), f"{cls.__name__}.{f.name} has no help text"
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.control_rate = 5.0


def test_inscribed_radius_from_padded_barn_footprint():
    from barn_eval.nav.movebase import padded_corners

    corners = padded_corners(DWAConfig())
    assert corners.max(axis=0).tolist() == pytest.approx([0.31, 0.265])  # +-0.21 x +-0.165 plus 0.1
    assert float(min(abs(corners).max(axis=0))) == pytest.approx(0.265)


def test_strict_build_types_and_values():
    c = build(DWAConfig, {"vx_samples": "8", "sim_time": "1.5", "meter_scoring": "false"})
    assert (c.vx_samples, c.sim_time, c.meter_scoring) == (8, 1.5, False)
    with pytest.raises(ConfigError, match="unknown key 'vx_sample' .*did you mean 'vx_samples'"):
        build(DWAConfig, {"vx_sample": 3})
    with pytest.raises(ConfigError, match="expected int, got 2.5"):
        build(DWAConfig, {"vx_samples": 2.5})
    with pytest.raises(ConfigError, match="expected float, got True"):
        build(DWAConfig, {"sim_time": True})
    for bad in [{"max_vel_x": -0.5}, {"min_vel_x": -0.1}, {"vx_samples": 0}, {"vtheta_samples": 0},
                {"sim_granularity": 0.0}, {"min_vel_x": 0.8}, {"control_rate": 0.0}, {"resolution": math.inf},
                {"footprint": "tank"}, {"planner_rate": -1.0}]:
        with pytest.raises(ConfigError):
            build(DWAConfig, bad)
    for bad in [{"max_vel_lin": -1.0}, {"k_prop": 0.0}, {"num_iterations": -2}, {"max_bubbles": 2}]:
        with pytest.raises(ConfigError):
            build(EBandConfig, bad)


def test_toml_and_overrides(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("vx_samples = 10\nsim_time = 1.0\n")
    assert planner_overrides("dwa", str(f), ["sim_time=1.5"]) == {"vx_samples": 10, "sim_time": "1.5"}
    p = registry.make("dwa", planner_overrides("dwa", str(f), ["sim_time=1.5"]))
    assert (p.config.vx_samples, p.config.sim_time) == (10, 1.5)
    f.write_text("[eband]\nk_prop = 2.0\n")
    assert registry.make("eband", planner_overrides("eband", str(f), None)).config.k_prop == 2.0
    f.write_text("[other]\nk_prop = 2.0\n")
    with pytest.raises(ConfigError, match="not config fields"):
        planner_overrides("eband", str(f), None)
    f.write_text("k_prop = [\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_toml(f)
    with pytest.raises(ConfigError, match="write KEY=VALUE"):
        parse_overrides(["k_prop"])


def test_speed_cap_follows_the_run():
    import numpy as np

    from barn_eval.agents.api import EpisodeContext
    from barn_eval.sim.specs import RobotSpec, lidar_preset

    for name in ("dwa", "fast_dwa", "eband"):
        for speed in (0.5, 1.0):
            p = registry.make(name)
            p.reset(EpisodeContext(0, speed, RobotSpec(), lidar_preset("paper"), np.array([0.0, 10.0])))
            assert p.vmax == speed
    p = registry.make("fast_dwa", {"use_run_speed": False})
    p.reset(EpisodeContext(0, 2.0, RobotSpec(), lidar_preset("paper"), np.array([0.0, 10.0])))
    assert p.vmax == 1.0  # capped by max_vel_x
