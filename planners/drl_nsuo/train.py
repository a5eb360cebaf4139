"""Train DRL-NSUO or IPAPRec with soft actor-critic: the loop, read top to bottom (cleanrl style).

    barn-eval train drl_nsuo            # the shipped weights (planners/drl_nsuo/weights)
    barn-eval train ipaprec --steps 200000 --out /tmp/ipaprec --seed 0 --set sac.batch_size=128

What happens:
1. ``n_envs`` robots (train_env.make_env: barn_eval.training.vec_env.VecTrainEnv) act together: one batched forward
   pass of the actor per control step for all of them.
2. For the first ``learning_starts`` transitions actions are uniform random
   (Algorithm 1's "sample a random action"), then sampled from the policy.
3. After that, one SAC gradient update per ``update_every`` transitions (sac.SAC:
   twin clipped double-Q critics, a reparameterised squashed-Gaussian actor, the
   entropy temperature alpha tuned towards ``target_entropy``, Haarnoja et al. 2018)
   on batches of the replay buffer (barn_eval.training.replay).
4. Each finished episode goes to the curriculum (DRL-NSUO only): when the
   success rate of the window reaches rho_T, c rises and the network is saved;
   the shipped file is the network of the last switch (the paper's choice), or
   the final one if c never moved. IPAPRec ships its final network.
5. A CSV row every ``log_every`` transitions (``<agent>_log.csv``); at the end the weights
   file (barn_eval.training.harness.save_weights: actor + all configs + package versions),
   an events JSON and the curve PNG (``<agent>_curve.png``).

The configs: config.py; the learner: sac.py. Speed (issue 11, part 4): ``barn-eval bench trainer``
(results/bench_trainer.json); a full 200,000-step run took 752 s (results/bench_trainer_200k/). The
defaults stay 4 x 128 units and one update per 4 transitions (UTD 0.25): 48,752 updates in 200,000
steps.
"""

from __future__ import annotations

import json
import os
import time
from collections import deque
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from barn_eval.training.harness import Trainer, TrainLog, curve_path, log_path, read_log
from barn_eval.training.harness import save_weights as _save
from barn_eval.training.progress import TrainProgress
from barn_eval.training.replay import ReplayBuffer

from .config import AGENTS, TrainConfig, agent_config
from .curriculum import Curriculum
from .sac import SAC
from .train_env import make_env, set_c

WEIGHTS_FORMAT = "barn-eval-drl-nsuo-weights-v1"
DEFAULT_OUT = Path(__file__).resolve().parent / "weights"


def save_weights(path: Path, actor, cfg: TrainConfig, net_spec, meta: dict) -> None:
    """The actor with everything the planner checks (harness.save_weights: the one schema)."""
    _save(path, WEIGHTS_FORMAT, cfg, meta, agent=cfg.agent,
          actor={k: v.detach().clone() for k, v in actor.state_dict().items()},
          net=net_spec.to_dict(), obs=cfg.obs.to_dict(), speeds=[float(s) for s in cfg.env.speeds],
          wmax=float(cfg.env.wmax), control_rate=float(cfg.env.control_rate))


LOG_FIELDS = ("step", "episodes", "success_rate", "collision_rate", "timeout_rate",
              "success_room", "success_barn", "success_barn_start", "mean_return",
              "mean_length", "mean_v", "mean_change_rate", "c", "curriculum_rate", "alpha",
              "q_loss", "actor_loss", "entropy", "updates", "wall_s", "steps_per_s")


def _kind_rate(recent, pred) -> float:
    sel = [e for e in recent if pred(e)]
    return sum(e.status == "success" for e in sel) / len(sel) if sel else float("nan")


def train(cfg: TrainConfig, out_dir: str | os.PathLike = DEFAULT_OUT, *, barn_worlds=None,
          quiet: bool = False) -> dict:
    """Run one training; write ``<agent>.pt``, ``<agent>_log.csv``, ``<agent>_events.json``,
    ``<agent>_curve.png`` and ``<agent>_config.json`` into out_dir (created; existing files replaced:
    the CLI's trainer refuses existing weights first). Returns a summary dict."""
    import torch

    from barn_eval.versions import package_versions

    from .network import NetSpec

    torch.set_num_threads(cfg.threads)
    torch.set_flush_denormal(True)
    torch.manual_seed(cfg.seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sac = cfg.sac
    progress = TrainProgress(cfg.agent, sac.total_steps, enabled=not quiet)

    # ---- environment, networks, optimisers ------------------------------------------------
    env = make_env(cfg.env, cfg.obs, cfg.reward, sac.n_envs, cfg.seed, barn_worlds=barn_worlds)
    net_spec = NetSpec(obs_dim=cfg.obs.dim, n_sectors=cfg.obs.n_sectors, hidden=cfg.hidden,
                       n_layers=cfg.n_layers, actor_dropout=cfg.actor_dropout,
                       critic_dropout=cfg.critic_dropout)
    learner = SAC(net_spec, sac)
    actor = learner.actor
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 0xB0FF]))
    buf = ReplayBuffer(sac.buffer_size, cfg.obs.dim, 2, rng)
    act_rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 0xAC7]))

    cur = Curriculum(cfg.curriculum)
    set_c(env, cur.c, cfg.curriculum.c_start)

    # ---- bookkeeping -------------------------------------------------------------------------
    agent = cfg.agent
    log_csv, ev_path = log_path(out, agent), out / f"{agent}_events.json"
    (out / f"{agent}_config.json").write_text(
        json.dumps({"train_config": cfg.to_dict(), "net": net_spec.to_dict(),
                    "versions": package_versions()}, indent=1, sort_keys=True) + "\n")
    log = TrainLog(log_csv, LOG_FIELDS, float_format=".6g")
    recent: deque = deque(maxlen=cfg.stats_window or None)  # the last stats_window finished episodes
    events: list[dict] = []
    last_switch_saved = False
    updates = 0
    update_s = 0.0  # wall seconds in SAC updates (sampling included)
    t_start = time.perf_counter()

    def episode_meta(step):
        return {"step": step, "episodes": cur.episodes, "c": cur.c, "curriculum": cur.state(),
                "updates": updates, "wall_s": time.perf_counter() - t_start}

    obs, _ = env.reset()
    step = 0
    stop = False
    while step < sac.total_steps and not stop:
        # ---- act --------------------------------------------------------------------------
        if step < sac.learning_starts:
            actions = act_rng.uniform(-1.0, 1.0, (env.num_envs, 2)).astype(np.float32)
        else:
            actions = learner.act(obs)
        obs_after, rew, term, _trunc, info = env.step(actions)
        buf.add(obs, actions, rew, info["next_obs"], term)
        obs = obs_after
        prev_step, step = step, step + env.num_envs

        # ---- episodes and the curriculum ----------------------------------------------------
        for st in info["episodes"]:
            recent.append(st)
            ev = cur.record(st.status == "success")
            if ev is not None:
                events.append({"step": step, **asdict(ev)})
                progress.note(f"[{agent}] step {step:,}: curriculum {'completed' if ev.completed else 'switch'} "
                              f"c {ev.c_before} -> {ev.c_after} at success rate {ev.rate:.2f}")
                # the network at this switch: the paper ships the last one
                save_weights(out / f"{agent}.pt", actor, cfg, net_spec,
                             {**episode_meta(step), "selected": "last curriculum switch"})
                save_weights(out / f"{agent}_c{ev.c_before:g}.pt", actor, cfg, net_spec,
                             {**episode_meta(step), "selected": f"end of stage c={ev.c_before:g}"})
                last_switch_saved = True
                set_c(env, cur.c, cfg.curriculum.c_start)
                if ev.completed and cfg.stop_when_complete:
                    stop = True

        # ---- learn --------------------------------------------------------------------------
        if step >= sac.learning_starts:
            n_upd = step // sac.update_every - prev_step // sac.update_every
            t_upd = time.perf_counter()
            for _ in range(n_upd):
                learner.update(buf.sample(sac.batch_size))
            update_s += time.perf_counter() - t_upd
            updates += n_upd

        # ---- log --------------------------------------------------------------------------------
        if step // cfg.log_every > prev_step // cfg.log_every or stop or step >= sac.total_steps:
            wall = time.perf_counter() - t_start
            q_loss, a_loss, entropy = learner.stats()
            n = len(recent)
            rates = {s: (sum(e.status == s for e in recent) / n if n else float("nan"))
                     for s in ("success", "collision", "timeout")}
            row = {
                "success_room": _kind_rate(recent, lambda e: e.kind == "room"),
                "success_barn": _kind_rate(recent, lambda e: e.kind == "barn"),
                "success_barn_start": _kind_rate(recent, lambda e: e.kind == "barn" and e.from_start),
                "step": step, "episodes": cur.episodes, "success_rate": rates["success"],
                "collision_rate": rates["collision"], "timeout_rate": rates["timeout"],
                "mean_return": np.mean([e.ret for e in recent]) if n else float("nan"),
                "mean_length": np.mean([e.length for e in recent]) if n else float("nan"),
                "mean_v": (np.sum([e.v_sum for e in recent]) / max(1, np.sum([e.length for e in recent])))
                if n else float("nan"),
                "mean_change_rate": (np.sum([e.extra["v_c_sum"] for e in recent])
                                     / max(1, np.sum([e.extra["v_c_n"] for e in recent]))) if n else float("nan"),
                "c": cur.c, "curriculum_rate": cur.rate, "alpha": learner.alpha,
                "q_loss": q_loss, "actor_loss": a_loss, "entropy": entropy, "updates": updates,
                "wall_s": wall, "steps_per_s": step / wall if wall > 0 else float("nan"),
            }
            log.write(row)
            progress.log(step, f"SR {row['success_rate']:.2f} CR {row['collision_rate']:.2f} "
                               f"ret {row['mean_return']:.1f}"
                               + (f" c {cur.c:.1f}" if cfg.curriculum.enabled else "")
                               + (f" alpha {row['alpha']:.3f} q {q_loss:.3f}" if updates else " warming up"))
        else:
            progress.update(step)
        if step % 20_000 < env.num_envs and step >= sac.learning_starts:
            save_weights(out / f"{agent}_latest.pt", actor, cfg, net_spec,
                         {**episode_meta(step), "selected": "latest checkpoint"})

    log.close()
    progress.close()
    final_meta = {**episode_meta(step), "selected": "final network"}
    save_weights(out / f"{agent}_final.pt", actor, cfg, net_spec, final_meta)
    if not last_switch_saved:  # c never moved (or IPAPRec): ship the final network
        save_weights(out / f"{agent}.pt", actor, cfg, net_spec, final_meta)
    latest = out / f"{agent}_latest.pt"
    if latest.exists():
        latest.unlink()
    ev_path.write_text(json.dumps({"events": events, "curriculum": cur.state(),
                                   "steps": step, "updates": updates,
                                   "wall_s": time.perf_counter() - t_start}, indent=1) + "\n")
    try:
        plot_curve(log_csv, curve_path(out, agent), events, agent)
    except ImportError:
        pass
    return {"steps": step, "updates": updates, "events": events, "curriculum": cur.state(),
            "wall_s": time.perf_counter() - t_start, "update_s": update_s,
            "weights": str(out / f"{agent}.pt")}



CURVE_DPI = 150


def curve_events(events: list[dict]) -> dict:
    """The curriculum events by kind: ``raises`` (c changed), ``first_completion`` (rho_T first reached at
    c_max, or None) and ``repeats`` (rho_T reached again later: the checkpoints, the last one shipped)."""
    raises = [e for e in events if not e.get("completed") and e["c_after"] != e["c_before"]]
    done = [e for e in events if e.get("completed")]
    return {"raises": raises, "first_completion": done[0] if done else None, "repeats": done[1:]}


def plot_curve(log_csv: Path, png: Path, events: list[dict], agent: str) -> None:
    """Success / collision rate, episode return and c over training steps, the curriculum's events labelled:
    each raise of c and the first time rho_T was reached at c_max as labelled lines, later completions
    (each saves a checkpoint; the last is shipped) as ticks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_log(log_csv)
    if not rows:
        return
    col = {k: np.array([float(r[k]) for r in rows]) for k in ("step", "success_rate", "collision_rate",
                                                               "mean_return", "c")}
    ev = curve_events(events)
    fig, ax = plt.subplots(3, 1, figsize=(7, 6), sharex=True, layout="constrained",
                           gridspec_kw={"height_ratios": [1.4, 1, 0.8]})
    ax[0].plot(col["step"], col["success_rate"], color="#2e7d32", lw=1.2, label="success")
    ax[0].plot(col["step"], col["collision_rate"], color="#c62828", lw=1.2, label="collision")
    ax[0].set_ylabel("rate (last episodes)")
    ax[0].set_ylim(0, 1.02)
    ax[1].plot(col["step"], col["mean_return"], color="#37474f", lw=1.0)
    ax[1].set_ylabel("episode return")
    if ev["raises"]:  # c exactly as the curriculum moved it (the log samples it every log_every steps)
        xs = [0] + [e["step"] for e in ev["raises"]] + [col["step"][-1]]
        cs = [ev["raises"][0]["c_before"]] + [e["c_after"] for e in ev["raises"]]
        ax[2].stairs(cs, xs, color="#37474f", lw=1.2, baseline=None)
    else:
        ax[2].step(col["step"], col["c"], where="post", color="#37474f", lw=1.2)
    ax[2].set_ylabel("curriculum c")
    ax[2].set_xlabel("training steps")
    marks = [(e, "#1565c0", (0, (4, 2)), f"c {e['c_before']:.1f} → {e['c_after']:.1f} at step {e['step']:,} "
              f"(window success {e['rate']:.2f})") for e in ev["raises"]]
    styles = [(0, (4, 2)), (0, (1, 1.5)), (0, (6, 2, 1, 2))]
    marks = [(e, c, styles[i % len(styles)], lab) for i, (e, c, _s, lab) in enumerate(marks)]
    if ev["first_completion"] is not None:
        e = ev["first_completion"]
        marks.append((e, "#6a1b9a", "-", f"$\\rho_T$ first reached at c = {e['c_after']:.1f}: step {e['step']:,} "
                      f"({e['rate']:.2f})"))
    for e, color, ls, label in marks:
        for i, a in enumerate(ax):
            a.axvline(e["step"], color=color, lw=1.0, ls=ls, label=label if i == 0 else None)
    if ev["repeats"]:
        steps = [e["step"] for e in ev["repeats"]]
        ax[0].plot(steps, np.full(len(steps), 1.0), "|", color="#6a1b9a", ms=7, mew=0.9, clip_on=False,
                   label=f"$\\rho_T$ reached again ({len(steps)}x, a checkpoint each; the last, "
                         f"step {steps[-1]:,}, shipped)")
    ax[0].legend(loc="lower right", fontsize=7, framealpha=0.9)
    for a in ax:
        a.grid(alpha=0.3)
        a.tick_params(labelsize=8)
    title = f"{agent} training"
    if not events:
        title += f" (no curriculum: c stays at {col['c'][0]:g})"
    fig.suptitle(title, fontsize=10)
    fig.savefig(png, dpi=CURVE_DPI, metadata={"Software": None})
    plt.close(fig)



def train_report(summary: dict, cfg: TrainConfig) -> dict:
    """The closing JSON of a SAC training: no 'updates: 0' when it ended before learning started."""
    out = {"weights": summary["weights"], "steps": summary["steps"]}
    if summary["updates"]:
        out["updates"] = summary["updates"]
    else:
        out["note"] = (f"warming up: stopped after {summary['steps']} steps, before learning starts "
                       f"(sac.learning_starts = {cfg.sac.learning_starts}); the weights are the untrained network")
    out.update({"wall_s": round(summary["wall_s"], 1), "curriculum": summary["curriculum"]["events"]})
    return out


class SACTrainer(Trainer):
    """``barn-eval train drl_nsuo`` / ``ipaprec`` (barn_eval.training.trainers)."""

    Config = TrainConfig
    default_out = DEFAULT_OUT
    steps_section = "sac"

    def __init__(self, agent: str):
        if agent not in AGENTS:
            raise ValueError(f"unknown agent {agent!r}; valid agents: {', '.join(AGENTS)}")
        self.name = agent
        self.summary = {"drl_nsuo": "DRL-NSUO: SAC with r_env, r_speed and the curriculum, 200,000 steps",
                        "ipaprec": "IPAPRec: DRL-NSUO without r_env, r_speed and the curriculum"}[agent]

    def config(self, *, profile: str = "ideal", speeds=None) -> TrainConfig:
        """The agent's preset (the shipped weights'); under another profile its robot and LiDAR."""
        cfg = agent_config(self.name)
        if profile != "ideal":
            from barn_eval.sim.specs import lidar_preset
            from barn_eval.training.sim import profile_lidar

            lidar = profile_lidar(profile)
            cfg = replace(cfg, env=replace(cfg.env, profile=profile, lidar=lidar),
                          obs=replace(cfg.obs, n_beams=lidar_preset(lidar).n_beams))
        if speeds:
            cfg = replace(cfg, env=replace(cfg.env, speeds=tuple(speeds)))
        return cfg

    def run(self, cfg: TrainConfig, out, *, quiet: bool) -> dict:
        return train(cfg, out, quiet=quiet)

    def report(self, summary: dict, cfg: TrainConfig, out) -> dict:
        return train_report(summary, cfg)


DRL_NSUO = SACTrainer("drl_nsuo")
IPAPREC = SACTrainer("ipaprec")
