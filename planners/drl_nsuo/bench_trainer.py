"""``barn-eval bench trainer``: the SAC trainer's speed before and after issue 11 (part 4), in one process.

1. **Updates**: the legacy update (legacy_sac.LegacySAC: two critics, torch.optim.Adam per
   parameter tensor, numpy replay) and the trainer's (train.SAC: fused twin critic, flat
   parameters) built from the same seed, each with a replay buffer of the same transitions, timed
   in alternating blocks (legacy, fused, legacy, ...) so that a change in the machine's load hits
   both alike. Wall and CPU (process) time per update.
2. **Training**: ``train()`` for ``--steps`` transitions with the default configuration (DRL-NSUO,
   4 x 128, batch 256, UTD 0.25), legacy and fused alternately (ABBA for two repeats), after a
   short warm-up run that compiles the simulator's kernels. Each run's wall time is split into the
   SAC updates (timed inside train) and the rest (simulation, policy calls, bookkeeping), and
   projected to the 200,000 steps of the shipped weights: rest per step x 200,000 + time per update
   x the updates of a 200,000-step run; and that projection times the share of a core the run got
   (its CPU seconds / wall seconds): the time with one core to itself.

The machine is shared: absolute times move with its load (recorded, os.getloadavg); the ratios
are what the benchmark is for.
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
    """Time per SAC update, legacy and fused, in alternating blocks of ``block`` updates."""
    import torch

    from .legacy_sac import LegacyReplayBuffer, LegacySAC
    from .network import NetSpec
    from .train import SAC, ReplayBuffer, TrainConfig

    cfg = TrainConfig()
    torch.set_num_threads(cfg.threads)
    torch.set_flush_denormal(True)
    spec = NetSpec(obs_dim=cfg.obs.dim, n_sectors=cfg.obs.n_sectors, hidden=cfg.hidden, n_layers=cfg.n_layers,
                   actor_dropout=cfg.actor_dropout, critic_dropout=cfg.critic_dropout)
    runs = {}
    for name, learner_cls, buf_cls in (("legacy", LegacySAC, LegacyReplayBuffer), ("fused", SAC, ReplayBuffer)):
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
    out["speedup_median"] = out["legacy"]["median_ms"] / out["fused"]["median_ms"]
    out["speedup_cpu_median"] = out["legacy"]["cpu_median_ms"] / out["fused"]["cpu_median_ms"]
    # the same blocks paired: legacy block k / fused block k (both ran within seconds of each other)
    ratios = [a / b for a, b in zip(runs["legacy"][2], runs["fused"][2])]
    out["speedup_paired_median"] = statistics.median(ratios)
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


def _train_once(cfg, legacy: bool, out: Path) -> dict:
    from .train import train

    c0 = time.process_time()
    s = train(cfg, out, quiet=True, legacy=legacy)
    cpu = time.process_time() - c0
    with open(out / f"{cfg.agent}_log.csv") as f:
        import csv

        rows = list(csv.DictReader(f))
    rest = s["wall_s"] - s["update_s"]
    return {"impl": "legacy" if legacy else "fused", "steps": s["steps"], "updates": s["updates"],
            "wall_s": round(s["wall_s"], 2), "cpu_s": round(cpu, 2), "update_s": round(s["update_s"], 2),
            "rest_s": round(rest, 2), "ms_per_update": s["update_s"] / max(1, s["updates"]) * 1e3,
            "rest_ms_per_step": rest / s["steps"] * 1e3,
            "curve": [{"step": int(r["step"]), "success_rate": float(r["success_rate"]),
                       "mean_return": float(r["mean_return"]), "q_loss": float(r["q_loss"])} for r in rows]}


def bench_training(steps: int = 20_000, repeats: int = 2, agent: str = "drl_nsuo", say=print) -> dict:
    """train() for ``steps`` transitions, legacy and fused alternately, and the 200k-step projection."""
    from .train import agent_config

    cfg = agent_config(agent)
    cfg = replace(cfg, sac=replace(cfg.sac, total_steps=steps))
    order = []
    for k in range(repeats):  # ABBA...: a drift in the load hits both alike
        order += [True, False] if k % 2 == 0 else [False, True]
    runs = []
    with tempfile.TemporaryDirectory(prefix="bench_trainer_") as tmp:
        warm = replace(cfg, sac=replace(cfg.sac, total_steps=400, learning_starts=200))
        _train_once(warm, True, Path(tmp) / "warm_legacy")  # the simulator's numba kernels, both learners
        _train_once(warm, False, Path(tmp) / "warm_fused")
        for i, legacy in enumerate(order):
            say(f"bench trainer: {steps:,} steps, {'legacy' if legacy else 'fused'} ({i + 1}/{len(order)})")
            runs.append(_train_once(cfg, legacy, Path(tmp) / f"run{i}"))
            r = runs[-1]
            say(f"  {r['wall_s']:.1f} s: updates {r['update_s']:.1f} s ({r['ms_per_update']:.2f} ms each), "
                f"the rest {r['rest_s']:.1f} s ({r['rest_ms_per_step']:.3f} ms per step)")
    n_full = updates_in(cfg, FULL_STEPS)
    summary = {}
    for impl in ("legacy", "fused"):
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
    summary["speedup_wall"] = summary["legacy"]["wall_s_mean"] / summary["fused"]["wall_s_mean"]
    summary["speedup_update"] = summary["legacy"]["ms_per_update"] / summary["fused"]["ms_per_update"]
    summary["speedup_projected_200k"] = (summary["legacy"]["projected_200k_s"]
                                         / summary["fused"]["projected_200k_s"])
    return {"agent": agent, "steps": steps, "updates_per_run": updates_in(cfg, steps),
            "updates_200k": n_full, "order": ["legacy" if x else "fused" for x in order],
            "runs": runs, "summary": summary}


def run(args) -> dict:
    say = (lambda *a: None) if args.json else (lambda *a: print(*a, flush=True))
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    say(f"bench trainer: {args.blocks} x 2 blocks of {args.block} SAC updates (legacy, fused alternately)")
    upd = bench_updates(args.blocks, args.block)
    say(f"  legacy {upd['legacy']['median_ms']:.2f} ms, fused {upd['fused']['median_ms']:.2f} ms per update "
        f"(median of blocks; x{upd['speedup_paired_median']:.2f} paired)")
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
    lines = [f"SAC update (4 x 128, batch 256, one thread): legacy {u['legacy']['median_ms']:.2f} ms, "
             f"fused {u['fused']['median_ms']:.2f} ms (median; CPU {u['legacy']['cpu_median_ms']:.2f} / "
             f"{u['fused']['cpu_median_ms']:.2f} ms): x{u['speedup_paired_median']:.2f} (paired blocks)"]
    t = out["training"]
    if t:
        s = t["summary"]
        lines.append(f"train() {t['steps']:,} steps ({t['updates_per_run']:,} updates), order {'/'.join(t['order'])}: "
                     f"legacy {s['legacy']['wall_s_mean']:.1f} s, fused {s['fused']['wall_s_mean']:.1f} s "
                     f"(x{s['speedup_wall']:.2f})")
        for impl in ("legacy", "fused"):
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
    from .train import TrainConfig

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
