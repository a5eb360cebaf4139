"""The fast SAC trainer (issue 11, part 4) against the frozen reference it replaced (tests/legacy_sac.py):
the fused twin critic is two critics, one update is the old update, training stays seeded."""

import csv
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import legacy_sac as legacy  # noqa: E402 - tests/legacy_sac.py, the frozen reference

from barn_eval.training.replay import ReplayBuffer  # noqa: E402
from planners.drl_nsuo.config import SACConfig, agent_config  # noqa: E402
from planners.drl_nsuo.network import Actor, FusedTwinCritic, NetSpec, TwinCritic  # noqa: E402
from planners.drl_nsuo.sac import SAC, FlatAdam, FlatParams  # noqa: E402
from planners.drl_nsuo.train import train  # noqa: E402

WEIGHTS = Path(__file__).resolve().parent.parent / "planners" / "drl_nsuo" / "weights"


def _rel(a, b) -> float:
    a, b = a.detach(), b.detach()
    return float((a - b).abs().max() / b.abs().max().clamp_min(1e-12))


def test_fused_critic_equals_two_critics():
    """Same weights -> the same Q values and the same gradients (dropout included: the same masks
    for the same random state), to 1e-6."""
    torch.manual_seed(0)
    spec = NetSpec(hidden=32, critic_dropout=0.2)
    twin = TwinCritic(spec)
    fused = FusedTwinCritic(spec, twin)
    ref = legacy.TwinCritic(spec)  # the frozen pre-fusion network code, same weights
    ref.load_state_dict(twin.state_dict())
    obs, act = torch.rand(64, 35) * 3, torch.rand(64, 2) * 2 - 1
    for trial in range(3):  # the first call draws the mask banks, later ones only offsets
        torch.manual_seed(10 + trial)
        q1, q2 = ref(obs, act)
        torch.manual_seed(10 + trial)
        q = fused(obs, act)
        assert q.shape == (2, 64)
        assert _rel(q[0], q1) < 1e-6 and _rel(q[1], q2) < 1e-6
        (q1.square().sum() + 3 * q2.sum()).backward()
        (q[0].square().sum() + 3 * q[1].sum()).backward()
        for name, p in fused.named_parameters():
            ref_grad = _stack_grads(ref, name)  # the reference's gradients laid out as the fused ones
            assert _rel(p.grad, ref_grad) < 1e-6, name
        fused.zero_grad()
        ref.zero_grad()
    fused.eval()
    ref.eval()
    q1, q2 = ref(obs, act)
    assert torch.allclose(fused(obs, act), torch.stack([q1, q2]), rtol=1e-6, atol=1e-7)
    # and back: to_twin gives the two networks
    back = fused.to_twin()
    for (k, a), (_, b) in zip(back.state_dict().items(), twin.state_dict().items()):
        assert torch.equal(a, b), k


def _stack_grads(ref, name):
    """The gradient of the fused parameter ``name`` assembled from the two reference critics."""
    qs = (ref.q1, ref.q2)
    if name == "ip_raw":
        return torch.stack([q.ip.raw.grad for q in qs])
    kind, i = name.split(".")
    lins = [tuple(m for m in q.net.body if isinstance(m, torch.nn.Linear)) + (q.net.head,) for q in qs]
    if kind == "weights":
        return torch.stack([lin[int(i)].weight.grad.t() for lin in lins])
    return torch.stack([lin[int(i)].bias.grad for lin in lins]).unsqueeze(1)


def test_actor_is_the_reference_actor():
    """The faster MLP forward and sample() draw the same random numbers and give the same actions,
    log-probabilities and gradients as the frozen code; evaluation is bit for bit the same."""
    torch.manual_seed(1)
    spec = NetSpec(hidden=32)
    old = legacy.Actor(spec)
    new = Actor(spec)
    new.load_state_dict(old.state_dict())
    assert list(new.state_dict()) == list(old.state_dict())
    obs = torch.rand(64, 35) * 3
    for trial in range(3):
        torch.manual_seed(5 + trial)
        a1, l1 = old.sample(obs)
        torch.manual_seed(5 + trial)
        a2, l2 = new.sample(obs)
        assert _rel(a2, a1) < 1e-6 and _rel(l2, l1) < 1e-6
        (a1.sum() + l1.sum()).backward()
        (a2.sum() + l2.sum()).backward()
        for (k, p), q in zip(old.named_parameters(), new.parameters()):
            assert _rel(q.grad, p.grad) < 1e-5, k
        old.zero_grad()
        new.zero_grad()
    old.eval()
    new.eval()
    assert torch.equal(old.mean_action(obs), new.mean_action(obs))


@pytest.mark.parametrize("path", sorted(WEIGHTS.glob("*.pt")), ids=lambda p: p.name)
def test_shipped_weights_give_the_same_actions(path):
    blob = torch.load(path, weights_only=True)
    spec = NetSpec(**blob["net"])
    old, new = legacy.Actor(spec), Actor(spec)
    old.load_state_dict(blob["actor"])
    new.load_state_dict(blob["actor"])
    old.eval()
    new.eval()
    g = torch.Generator().manual_seed(0)
    obs = torch.rand(200, spec.obs_dim, generator=g) * 4
    assert torch.equal(old.mean_action(obs), new.mean_action(obs))
    assert torch.equal(old.mean_action(obs[0]), new.mean_action(obs[0]))  # the planner's batch of one


@pytest.mark.slow
def test_flat_adam_is_torch_adam():
    g = torch.Generator().manual_seed(0)
    p1 = torch.randn(1000, generator=g)
    p2 = p1.clone().requires_grad_(True)
    grad = torch.zeros_like(p1)
    opt = FlatAdam(p1, grad, lr=3e-3)
    ref = torch.optim.Adam([p2], lr=3e-3, foreach=False)
    for _ in range(20):
        gr = torch.randn(1000, generator=g)
        grad.copy_(gr)
        p2.grad = gr.clone()
        opt.step()
        ref.step()
        assert torch.equal(p1, p2.detach())


def test_flat_params_keep_the_module_and_collect_its_gradients():
    torch.manual_seed(0)
    spec = NetSpec(hidden=16)
    actor = Actor(spec)
    keys = list(actor.state_dict())
    before = {k: v.clone() for k, v in actor.state_dict().items()}
    flat = FlatParams(actor)
    assert list(actor.state_dict()) == keys
    assert all(torch.equal(before[k], v) for k, v in actor.state_dict().items())
    actor.eval()
    actor(torch.rand(4, 35))[0].sum().backward()
    assert flat.grad.abs().sum() > 0
    assert torch.equal(flat.grad[: actor.ip.raw.numel()], actor.ip.raw.grad)
    flat.data.add_(1.0)  # the optimiser's in-place step reaches the module
    assert torch.equal(actor.ip.raw.detach(), before["ip.raw"] + 1.0)
    flat.clip_grad_norm_(1e-3)
    assert float(torch.linalg.vector_norm(flat.grad)) == pytest.approx(1e-3, rel=1e-4)


def _transitions(n_calls, n=8, seed=7):
    r = np.random.default_rng(seed)
    for _ in range(n_calls):
        yield ((r.random((n, 35)) * 3).astype(np.float32), r.uniform(-1, 1, (n, 2)).astype(np.float32),
               r.normal(size=n).astype(np.float32), (r.random((n, 35)) * 3).astype(np.float32),
               r.random(n) < 0.1)


def test_replay_buffer_samples_what_the_legacy_buffer_samples():
    old = legacy.LegacyReplayBuffer(100, 35, 2, np.random.default_rng(1))
    new = ReplayBuffer(100, 35, 2, np.random.default_rng(1))
    for k, tr in enumerate(_transitions(30, n=7)):  # 210 rows into 100: wraps around, twice
        old.add(*tr)
        new.add(*tr)
        assert len(old) == len(new) and old.ptr == new.ptr
        if k % 4 == 3:
            for a, b in zip(old.sample(32), new.sample(32)):
                assert torch.equal(a, b)


def test_update_is_the_legacy_update():
    """The same initial networks, batches and random draws: after 30 updates the actor, both critics,
    the target critics and alpha agree with the pre-fusion update (float64, so rounding cannot grow
    through Adam's normalisation into a visible difference)."""
    prev = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    try:
        spec, cfg = NetSpec(hidden=32), SACConfig()
        g = torch.Generator().manual_seed(5)
        batches = [(torch.rand(64, 35, generator=g) * 3, torch.rand(64, 2, generator=g) * 2 - 1,
                    torch.randn(64, generator=g), torch.rand(64, 35, generator=g) * 3,
                    (torch.rand(64, generator=g) < 0.1).double()) for _ in range(30)]
        torch.manual_seed(0)
        old = legacy.LegacySAC(spec, cfg)
        torch.manual_seed(0)
        new = SAC(spec, cfg)
        for learner in (old, new):
            torch.manual_seed(3)
            for b in batches:
                learner.update(b)
        so, sn = old.actor.state_dict(), new.actor.state_dict()
        assert max(float((so[k] - sn[k]).abs().max()) for k in so) < 1e-12
        for o_net, n_net in ((old.critic, new.critic), (old.critic_t, new.critic_t)):
            for a, b in zip(o_net.parameters(), n_net.to_twin().parameters()):
                assert float((a - b).detach().abs().max()) < 1e-12
        assert new.alpha == pytest.approx(old.alpha, abs=1e-14)
        assert np.allclose(new.stats(), old.stats(), rtol=1e-12, atol=0)
    finally:
        torch.set_default_dtype(prev)


def _tiny_cfg(steps=600):
    cfg = agent_config("drl_nsuo", seed=2)
    env = replace(cfg.env, barn_fraction=0.0, n_maps=2, map_size=4.0, n_cylinders=(0, 1), n_boxes=(0, 1),
                  max_steps=40, min_goal_dist=1.5)
    return replace(cfg, env=env, hidden=16, log_every=100,
                   sac=replace(cfg.sac, total_steps=steps, n_envs=4, learning_starts=200, batch_size=32,
                               buffer_size=5000))


TIMING_COLUMNS = ("wall_s", "steps_per_s")


def _run(tmp_path, name, **kw):
    out = tmp_path / name
    train(_tiny_cfg(), out, quiet=True, **kw)
    actor = torch.load(out / "drl_nsuo_final.pt", weights_only=True)["actor"]
    with open(out / "drl_nsuo_log.csv", newline="") as f:
        rows = [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(f)]
    return out, actor, rows


@pytest.mark.slow
def test_seeded_short_trainings_are_identical(tmp_path):
    """Two seeded runs of 600 steps (learning from 200): byte-identical networks, log (but for its
    wall-clock columns), config and curriculum events."""
    a, wa, la = _run(tmp_path, "a")
    b, wb, lb = _run(tmp_path, "b")
    assert wa.keys() == wb.keys()
    for k in wa:
        assert wa[k].numpy().tobytes() == wb[k].numpy().tobytes(), k
    assert la == lb and len(la) == 6 and float(la[-1]["updates"]) > 0
    assert (a / "drl_nsuo_config.json").read_bytes() == (b / "drl_nsuo_config.json").read_bytes()
    ea, eb = (json.loads((d / "drl_nsuo_events.json").read_text()) for d in (a, b))
    assert ea["events"] == eb["events"] and ea["updates"] == eb["updates"]


def test_bench_trainer_updates_only(capsys, tmp_path):
    from barn_eval.cli import main

    out = tmp_path / "bench_trainer.json"
    assert main(["bench", "trainer", "--blocks", "2", "--block", "2", "--steps", "0", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "SAC update (4 x 128, batch 256, one thread): " in text and "load average" in text
    rec = json.loads(out.read_text())
    assert rec["training"] is None and len(rec["updates"]["fused"]["block_ms"]) == 2
    assert rec["updates"]["fused"]["median_ms"] > 0 and rec["machine"]["torch_threads"] == 1
    assert main(["bench", "trainer", "--steps", "100"]) == 2  # not past learning_starts: nothing to time
    assert "more than sac.learning_starts (5000)" in capsys.readouterr().err


def test_updates_in_counts_like_the_trainer():
    from planners.drl_nsuo.bench_trainer import updates_in

    cfg = agent_config("drl_nsuo")
    assert updates_in(cfg, 200_000) == 48_752  # the shipped runs' count (README)
    assert updates_in(cfg, 5_000) == 2 and updates_in(cfg, 4_992) == 0
