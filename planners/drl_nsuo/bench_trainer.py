"""``barn-eval bench trainer``: the SAC trainer's speed, in one process.

1. **Updates**: the trainer's update (sac.SAC: fused twin critic, flat parameters) on a replay buffer
   of random transitions, timed in blocks: wall and CPU (process) time per update.
2. **Training**: ``train()`` for ``--steps`` transitions with the default configuration (DRL-NSUO,
   4 x 128, batch 256, UTD 0.25), ``--repeats`` times after a short warm-up run that compiles the
   simulator's kernels. Each run's wall time is split into the SAC updates (timed inside train) and
   the rest (simulation, policy calls, bookkeeping), and projected to the 200,000 steps of the shipped
   weights; and that projection times the share of a core the run got: the time with one core to itself.

The update it replaced (issue 11, part 4) is frozen in tests/legacy_sac.py, which
tests/test_drl_nsuo_fast.py checks the trainer against; results/bench_trainer.json keeps the timing of
both from when the two were compared. The machine is shared: absolute times move with its load (recorded).
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

FULL_STEPS = 200_000


def _fill(buf, n: int, obs_dim: int, seed: int = 7) -> None:
    """n random transitions (observations in the range of the real ones), 8 at a time like the trainer."""
    r = np.random.default_rng(seed)
    for _ in range(n // 8):
        buf.add((r.random((8, obs_dim)) * 3).astype(np.float32), r.uniform(-1, 1, (8, 2)).astype(np.float32),
                r.normal(size=8).astype(np.float32), (r.random((8, obs_dim)) * 3).astype(np.float32),
                r.random(8) < 0.02)


def bench_updates(blocks: int = 20, block: int = 25, warmup: int = 20, seed: int = 0) -> dict:
    """Time per SAC update of the trainer, in blocks of ``block`` updates."""
    import torch

    from barn_eval.training.replay import ReplayBuffer

    from .config import TrainConfig
    from .network import NetSpec
    from .sac import SAC

    cfg = TrainConfig()
    torch.set_num_threads(cfg.threads)
    torch.set_flush_denormal(True)
    spec = NetSpec(obs_dim=cfg.obs.dim, n_sectors=cfg.obs.n_sectors, hidden=cfg.hidden, n_layers=cfg.n_layers,
                   actor_dropout=cfg.actor_dropout, critic_dropout=cfg.critic_dropout)
    runs = {}
    for name, learner_cls, buf_cls in (("fused", SAC, ReplayBuffer),):
        torch.manual_seed(seed)
        learner = learner_cls(spec, cfg.sac)
        buf = buf_cls(cfg.sac.buffer_size, cfg.obs.dim, 2, np.random.default_rng(seed))
        _fill(buf, 20_000, cfg.obs.dim)
        for _ in range(warmup):
            learner.update(buf.sample(cfg.sac.batch_size))
        runs[name] = (learner, buf, [], [])
    for _ in range(blocks):
        for learner, buf, wall, cpu in runs.values():
            w0, c0 = time.perf_counter(), time.process_time()
            for _ in range(block):
                learner.update(buf.sample(cfg.sac.batch_size))
            wall.append((time.perf_counter() - w0) / block * 1e3)
            cpu.append((time.process_time() - c0) / block * 1e3)
    out = {}
    for name, (_, _, wall, cpu) in runs.items():
        out[name] = {"median_ms": statistics.median(wall), "mean_ms": statistics.fmean(wall), "min_ms": min(wall),
                     "cpu_median_ms": statistics.median(cpu), "block_ms": [round(x, 3) for x in wall]}
    out["config"] = {"blocks": blocks, "updates_per_block": block, "warmup": warmup,
                     "hidden": cfg.hidden, "n_layers": cfg.n_layers, "batch_size": cfg.sac.batch_size,
                     "threads": cfg.threads}
    return out


def updates_in(cfg, steps: int) -> int:
    """The SAC updates of a run of ``steps`` transitions (as train() counts them)."""
    sac = cfg.sac
    n, step, total = sac.n_envs, 0, 0
    while step < steps:
        prev, step = step, step + n
        if step >= sac.learning_starts:
            total += step // sac.update_every - prev // sac.update_every
    return total


def _train_once(cfg, out: Path) -> dict:
    from .train import train

    c0 = time.process_time()
    s = train(cfg, out, quiet=True)
    cpu = time.process_time() - c0
    with open(out / f"{cfg.agent}_log.csv") as f:
        import csv

        rows = list(csv.DictReader(f))
    rest = s["wall_s"] - s["update_s"]
    return {"impl": "fused", "steps": s["steps"], "updates": s["updates"],
            "wall_s": round(s["wall_s"], 2), "cpu_s": round(cpu, 2), "update_s": round(s["update_s"], 2),
            "rest_s": round(rest, 2), "ms_per_update": s["update_s"] / max(1, s["updates"]) * 1e3,
            "rest_ms_per_step": rest / s["steps"] * 1e3,
            "curve": [{"step": int(r["step"]), "success_rate": float(r["success_rate"]),
                       "mean_return": float(r["mean_return"]), "q_loss": float(r["q_loss"])} for r in rows]}


def bench_training(steps: int = 20_000, repeats: int = 2, agent: str = "drl_nsuo", say=print) -> dict:
    """train() for ``steps`` transitions ``repeats`` times, and the 200k-step projection."""
    from .config import agent_config

    cfg = agent_config(agent)
    cfg = replace(cfg, sac=replace(cfg.sac, total_steps=steps))
    runs = []
    with tempfile.TemporaryDirectory(prefix="bench_trainer_") as tmp:
        warm = replace(cfg, sac=replace(cfg.sac, total_steps=400, learning_starts=200))
        _train_once(warm, Path(tmp) / "warm")  # the simulator's numba kernels
        for i in range(repeats):
            say(f"bench trainer: {steps:,} steps ({i + 1}/{repeats})")
            runs.append(_train_once(cfg, Path(tmp) / f"run{i}"))
            r = runs[-1]
            say(f"  {r['wall_s']:.1f} s: updates {r['update_s']:.1f} s ({r['ms_per_update']:.2f} ms each), "
                f"the rest {r['rest_s']:.1f} s ({r['rest_ms_per_step']:.3f} ms per step)")
    n_full = updates_in(cfg, FULL_STEPS)
    summary = {}
    for impl in ("fused",):
        rs = [r for r in runs if r["impl"] == impl]
        ms_upd = statistics.fmean(r["ms_per_update"] for r in rs)
        ms_rest = statistics.fmean(r["rest_ms_per_step"] for r in rs)
        projected = (ms_rest * FULL_STEPS + ms_upd * n_full) / 1e3
        cpu_share = statistics.fmean(r["cpu_s"] / r["wall_s"] for r in rs)  # of one core, while sharing it
        summary[impl] = {"wall_s_mean": statistics.fmean(r["wall_s"] for r in rs),
                         "ms_per_update": ms_upd, "rest_ms_per_step": ms_rest,
                         "projected_200k_s": projected,
                         "projected_200k_update_s": ms_upd * n_full / 1e3,
                         "cpu_share": cpu_share,
                         # the same work given one core to itself: the CPU seconds it took
                         "projected_200k_cpu_s": projected * cpu_share}
    return {"agent": agent, "steps": steps, "updates_per_run": updates_in(cfg, steps),
            "updates_200k": n_full, "repeats": repeats,
            "runs": runs, "summary": summary}


def run(args) -> dict:
    say = (lambda *a: None) if args.json else (lambda *a: print(*a, flush=True))
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    say(f"bench trainer: {args.blocks} blocks of {args.block} SAC updates")
    upd = bench_updates(args.blocks, args.block)
    say(f"  {upd['fused']['median_ms']:.2f} ms per update (median of blocks)")
    training = bench_training(args.steps, args.repeats) if args.steps > 0 else None
    import torch

    return {
        "command": "barn-eval bench trainer " + " ".join(sys.argv[3:] if sys.argv[1:3] == ["bench", "trainer"]
                                                           else []),
        "updates": upd, "training": training,
        "machine": {"python": platform.python_version(), "torch": torch.__version__, "cpus": os.cpu_count(),
                    "torch_threads": torch.get_num_threads(), "loadavg_start": [round(x, 2) for x in load0],
                    "loadavg_end": [round(x, 2) for x in os.getloadavg()],
                    "note": "shared machine: absolute times move with its load; compare the ratios"},
        "bench_wall_s": round(time.perf_counter() - t0, 1),
    }


def report(out: dict) -> str:
    u = out["updates"]
    lines = [f"SAC update (4 x 128, batch 256, one thread): {u['fused']['median_ms']:.2f} ms "
             f"(median; CPU {u['fused']['cpu_median_ms']:.2f} ms)"]
    t = out["training"]
    if t:
        s = t["summary"]
        lines.append(f"train() {t['steps']:,} steps ({t['updates_per_run']:,} updates), {t['repeats']} runs: "
                     f"{s['fused']['wall_s_mean']:.1f} s")
        for impl in ("fused",):
            p = s[impl]
            lines.append(f"  {impl:6s}: {p['ms_per_update']:.2f} ms per update, {p['rest_ms_per_step']:.3f} ms per "
                         f"step besides -> 200,000 steps ({t['updates_200k']:,} updates) ~ "
                         f"{p['projected_200k_s'] / 60:.1f} min wall at {p['cpu_share']:.0%} of a core, "
                         f"{p['projected_200k_cpu_s'] / 60:.1f} min of CPU")
    m = out["machine"]
    lines.append(f"load average {m['loadavg_start'][0]:.2f} at the start, {m['loadavg_end'][0]:.2f} at the end "
                 f"({m['cpus']} CPUs, shared); {out['bench_wall_s']:.0f} s in all")
    return "\n".join(lines)


def main(args) -> int:
    """``barn-eval bench trainer`` (its options: barn_eval/cli/bench.py)."""
    from .config import TrainConfig

    start = TrainConfig().sac.learning_starts
    if args.steps != 0 and args.steps <= start:
        print(f"barn-eval: error: --steps must be 0 (updates only) or more than sac.learning_starts ({start}), "
              f"got {args.steps}", file=sys.stderr)
        return 2
    out = run(args)
    text = json.dumps(out, indent=1)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text + "\n")
    print(text if args.json else report(out))
    return 0
