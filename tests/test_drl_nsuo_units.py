"""DRL-NSUO pieces on hand-computed values: change rate, rewards, min-pool, inverse perception,
observation layout, the squashed Gaussian, the curriculum."""

import math

import numpy as np
import pytest

from planners.drl_nsuo.curriculum import Curriculum, CurriculumConfig
from planners.drl_nsuo.obs import ObsSpec, action_to_command, build_observation, min_pool
from planners.drl_nsuo.rewards import (
    RewardConfig,
    env_change_rate,
    r_env_of_rate,
    r_nav,
    r_speed,
    step_reward,
)


# --------------------------------------------------------------------------- change rate, r_env
def test_change_rate_hand_values():
    cfg = RewardConfig()
    prev = np.array([1.0, 1.0, 1.0, 1.0])  # S_t = 4
    grow = np.array([1.0, 1.0, 1.0, 1.2])  # S = 4.2: ratio 1.05 -> (0.05) * 10 + 1 = 1.5
    shrink = np.array([1.0, 1.0, 1.0, 0.8])  # ratio 0.95 -> 0.5
    assert env_change_rate(cfg, prev, prev, 30.0) == pytest.approx(1.0)
    assert env_change_rate(cfg, prev, grow, 30.0) == pytest.approx(1.5)
    assert env_change_rate(cfg, prev, shrink, 30.0) == pytest.approx(0.5)


def test_change_rate_beam_range_and_clip():
    # beams 1..2 only, clipped at 5 m: S_t = 5 + 1 = 6, S_t+1 = 5 + 2 = 7 -> (7/6 - 1) * 10 + 1
    cfg = RewardConfig(cr_n1=1, cr_n2=2)
    prev = np.array([100.0, 9.0, 1.0, 3.0])
    nxt = np.array([0.0, 7.0, 2.0, 0.0])
    assert env_change_rate(cfg, prev, nxt, 5.0) == pytest.approx((7 / 6 - 1) * 10 + 1)


def test_r_env_hand_values():
    # v_c = 1: c (2 / (2 - 1) - 1.9) = 0.1 c
    assert r_env_of_rate(1.0, 1.5, 2.0, 1.9) == pytest.approx(0.15)
    # v_c = 1.5 > 1: 1.5 (2 / 1.5 - 1.9) = -0.85
    assert r_env_of_rate(1.5, 1.5, 2.0, 1.9) == pytest.approx(1.5 * (2 / 1.5 - 1.9))
    assert r_env_of_rate(1.5, 1.5, 2.0, 1.9) == pytest.approx(-0.85)
    # v_c = 0.5 <= 1: 1.5 (2 / 1.5 - 1.9): symmetric
    assert r_env_of_rate(0.5, 1.5, 2.0, 1.9) == pytest.approx(-0.85)
    # v_c = 4, c = 2.5: 2.5 (0.5 - 1.9) = -3.5 ; v_c = -2: 2.5 (2/4 - 1.9) = -3.5
    assert r_env_of_rate(4.0, 2.5, 2.0, 1.9) == pytest.approx(-3.5)
    assert r_env_of_rate(-2.0, 2.5, 2.0, 1.9) == pytest.approx(-3.5)
    with pytest.raises(ValueError, match="not finite"):
        r_env_of_rate(float("inf"), 1.5, 2.0, 1.9)


def test_r_nav_and_r_speed():
    cfg = RewardConfig()
    assert r_nav(cfg, 5.0, 4.9, False, False) == pytest.approx(1.0)  # 10 * 0.1
    assert r_nav(cfg, 5.0, 5.2, False, False) == pytest.approx(-2.0)
    assert r_nav(cfg, 1.0, 0.4, True, False) == 60.0
    assert r_nav(cfg, 1.0, 0.4, True, True) == -60.0  # a crash wins
    assert r_speed(cfg, 0.4, 1.5, 1.5) == pytest.approx(0.2)
    assert r_speed(cfg, 0.4, 2.0, 1.5) == 0.0
    assert r_speed(RewardConfig(use_speed=False), 0.4, 1.5, 1.5) == 0.0


def test_step_reward_sum_and_ipaprec():
    prev = np.ones(4)
    nxt = np.array([1.0, 1.0, 1.0, 1.2])
    kw = dict(d_prev=3.0, d_next=2.9, reached=False, crashed=False, prev_ranges=prev, ranges=nxt,
              range_max=30.0, v=0.5, c=1.5, first_c=1.5)
    r = step_reward(RewardConfig(), **kw)
    assert r.v_c == pytest.approx(1.5)
    assert r.total == pytest.approx(1.0 - 0.85 + 0.25)
    ip = step_reward(RewardConfig(use_env=False, use_speed=False), **kw)
    assert ip.total == pytest.approx(1.0) and ip.env == 0.0 and ip.speed == 0.0


def test_reward_config_rejects_bad_constants():
    with pytest.raises(ValueError, match="k1"):
        RewardConfig(k1=1.0)
    with pytest.raises(ValueError, match="beam range"):
        RewardConfig(cr_n1=5, cr_n2=3)


# --------------------------------------------------------------------------- observation
def test_min_pool_values():
    r = np.arange(1080, dtype=float)[::-1].copy()  # window i holds 1079-36i ... 1044-36i
    p = min_pool(r, 30)
    assert p.shape == (30,)
    np.testing.assert_array_equal(p, 1044 - 36 * np.arange(30))
    r2 = np.full(1080, 5.0)
    r2[36 * 7 + 35] = 0.3  # last beam of window 7
    assert min_pool(r2, 30)[7] == 0.3 and min_pool(r2, 30)[8] == 5.0
    with pytest.raises(ValueError, match="equal windows"):
        min_pool(np.ones(1000), 30)


def test_build_observation_layout():
    spec = ObsSpec()
    ranges = np.full(1080, 40.0)  # clipped at 30
    ranges[0] = 2.0
    o = build_observation(spec, ranges, np.array([3.0, 4.0]), np.array([0.25, -0.5]), 0.5, math.pi / 2)
    assert o.shape == (35,) and o.dtype == np.float32
    assert o[0] == 2.0 and o[1] == 30.0
    assert o[30] == pytest.approx(0.5)  # 5 m / 10
    assert o[31] == pytest.approx(math.atan2(4, 3) / math.pi)
    assert o[32] == pytest.approx(0.5) and o[33] == pytest.approx(-0.5 / (math.pi / 2))
    assert o[34] == pytest.approx(0.5)
    far = build_observation(spec, ranges, np.array([100.0, 0.0]), np.zeros(2), 1.0, 1.0)
    assert far[30] == pytest.approx(2.0)  # clipped
    bad = ranges.copy()
    bad[5] = np.nan
    with pytest.raises(ValueError, match="scan"):
        build_observation(spec, bad, np.ones(2), np.zeros(2), 0.5, 1.0)
    assert build_observation(spec, np.ones(720), np.ones(2), np.zeros(2), 0.5, 1.0).shape == (35,)
    with pytest.raises(ValueError, match="trained with 1080 beams.*at least 30 beams"):
        build_observation(spec, np.ones(29), np.ones(2), np.zeros(2), 0.5, 1.0)


def test_action_mapping():
    assert action_to_command(np.array([-1.0, 0.0]), 0.5, 1.5) == (0.0, 0.0)
    assert action_to_command(np.array([1.0, -1.0]), 0.5, 1.5) == (0.5, -1.5)
    v, w = action_to_command(np.array([0.0, 0.5]), 1.0, 2.0)
    assert v == pytest.approx(0.5) and w == pytest.approx(1.0)


# --------------------------------------------------------------------------- networks
def test_inverse_perception_values_and_gradient():
    torch = pytest.importorskip("torch")
    from planners.drl_nsuo.network import InversePerception

    ip = InversePerception(3, 0.2)
    assert torch.allclose(ip.beta, torch.full((3,), -0.2), atol=1e-6)
    obs = torch.tensor([[0.8, 0.0, 29.8, 7.0, -1.0]])
    out = ip(obs)
    assert out.shape == (1, 5)
    assert torch.allclose(out[0, :3], torch.tensor([1.0, 5.0, 1 / 30.0]), atol=1e-5)
    assert torch.equal(out[0, 3:], obs[0, 3:])  # the rest passes through
    out[0, :3].sum().backward()
    assert ip.raw.grad is not None and torch.all(ip.raw.grad < 0)  # larger offset -> smaller p
    with torch.no_grad():
        ip.raw.fill_(-30.0)  # softplus ~ 0: p = 1/d stays finite for d > 0 and beta < 0 always
    assert torch.all(ip.beta < 0)


def test_actor_shapes_logprob_and_eval_determinism():
    torch = pytest.importorskip("torch")
    from planners.drl_nsuo.network import Actor, NetSpec, TwinCritic

    torch.manual_seed(0)
    spec = NetSpec(hidden=32)
    actor, critic = Actor(spec), TwinCritic(spec)
    hidden = [m for m in actor.net.body if isinstance(m, torch.nn.Linear)]
    assert len(hidden) == 4  # four FC hidden layers
    obs = torch.rand(5, 35) * 3
    a, logp = actor.sample(obs)
    assert a.shape == (5, 2) and logp.shape == (5,) and torch.all(a.abs() < 1)
    # oracle: torch.distributions' tanh-transformed Normal
    actor.eval()
    mu, log_std = actor(obs)
    torch.manual_seed(1)
    a2, logp2 = actor.sample(obs)
    u = torch.atanh(a2.clamp(-1 + 1e-6, 1 - 1e-6))
    d = torch.distributions.Normal(mu, log_std.exp())
    ref = (d.log_prob(u) - torch.log(1 - torch.tanh(u) ** 2)).sum(-1)
    assert torch.allclose(logp2, ref, atol=1e-3)
    assert torch.equal(actor.mean_action(obs), actor.mean_action(obs))  # eval: no dropout
    q1, q2 = critic(obs, a)
    assert q1.shape == (5,) and q2.shape == (5,)


def test_mask_bank_dropout_rate():
    torch = pytest.importorskip("torch")
    from planners.drl_nsuo.network import MLP

    torch.manual_seed(0)
    m = MLP(4, 1, 64, 1, 0.25)
    drop = m.body[2]
    x = torch.ones(512, 64)
    y = drop(x)
    zeros = (y == 0).float().mean().item()
    assert 0.2 < zeros < 0.3
    assert torch.allclose(y[y != 0], torch.full_like(y[y != 0], 1 / 0.75))
    m.eval()
    assert torch.equal(drop(x), x)


# --------------------------------------------------------------------------- curriculum
def test_curriculum_scripted_sequence():
    cur = Curriculum(CurriculumConfig(window=10, rho_T=0.9, c_start=1.5, c_step=0.5, c_max=2.5))
    seq = [True] * 4 + [False] + [True] * 4  # 9 episodes: window not full yet
    assert all(cur.record(s) is None for s in seq) and cur.c == 1.5
    ev = cur.record(True)  # 10th: 9/10 = 0.9 >= rho_T -> switch
    assert ev is not None and (ev.episode, ev.c_before, ev.c_after, ev.completed) == (9, 1.5, 2.0, False)
    assert cur.c == 2.0 and len(cur.window) == 0  # the rate resets
    # now 2 failures in each window of 10 keep it below 0.9 ...
    for s in [False, False] + [True] * 8:
        assert cur.record(s) is None
    assert cur.rate == pytest.approx(0.8)
    # ... until the sliding window drops one failure: F T*8 T -> 0.9
    ev = cur.record(True)
    assert ev is not None and ev.c_before == 2.0 and ev.c_after == 2.5 and ev.episode == 20
    for _ in range(9):
        assert cur.record(True) is None
    ev = cur.record(True)
    assert ev.completed and ev.c_after == 2.5 and cur.completed
    assert cur.switches == 2
    # at c_max every further full window at >= rho_T is another completion event; c stays
    evs = [cur.record(i % 10 != 3) for i in range(30)]  # one failure per window: 0.9
    assert [i for i, e in enumerate(evs) if e is not None] == [9, 19, 29]
    assert all(e.completed and e.c_after == 2.5 for e in evs if e is not None)
    assert cur.c == 2.5 and cur.switches == 2
    for s in [False, False] + [True] * 8:
        assert cur.record(s) is None  # 0.8: no event


def test_curriculum_disabled_never_switches():
    cur = Curriculum(CurriculumConfig(enabled=False, window=5))
    assert all(cur.record(True) is None for _ in range(50))
    assert cur.c == 1.5 and cur.rate == 1.0
