"""``barn-eval train drl_nsuo|ipaprec|e2e|drl_vo``: train a learned planner with the project's own trainer.

The defaults reproduce the shipped weights (``planners/*/weights/``); ``make
train`` runs all four. ``e2e`` and ``drl_vo`` have trainers of their own
(``planners/e2e/train.py``, ``planners/drl_vo/train.py``): ``--steps``, ``--seed``,
``--out``, ``--force`` and ``--quiet`` are passed to them (their other options: ``python -m planners.e2e.train
--help``). torch is imported only when the command runs.
"""

from __future__ import annotations

import json

from barn_eval.cli._args import positive_int


class UserError(ValueError):
    """Bad command-line input (one-line message)."""


TRAINABLE = ("drl_nsuo", "ipaprec")
# agent -> the module whose main(argv) trains it (--steps, --seed, --out are forwarded)
FORWARDED = {"e2e": "planners.e2e.train", "drl_vo": "planners.drl_vo.train"}


def add_commands(subparsers) -> None:
    p = subparsers.add_parser(
        "train", help="train a learned planner (drl_nsuo, ipaprec, e2e, drl_vo) and write its weights",
        description="Train DRL-NSUO or its distance-only ablation IPAPRec with SAC. The defaults "
                    "reproduce the shipped weights: 200,000 steps (e2e 70,000, drl_vo 100,352), one policy conditioned on the "
                    "maximal speed (0.5 and 1.0 m/s), half the episodes in the paper's 10 x 10 m "
                    "room and half in worlds/train. 'e2e' (TD3) and 'drl_vo' (PPO) run their own "
                    "trainers (TD3 and PPO on worlds/train); --steps, --seed and --out are passed "
                    "to them, their other options are in 'python -m planners.e2e.train --help' "
                    "and 'python -m planners.drl_vo.train --help'.")
    p.add_argument("agent", choices=TRAINABLE + tuple(FORWARDED))
    p.add_argument("--speed", action="append", default=None, metavar="M/S",
                   help="maximal speed(s) to train for (repeat or comma-separate; default 0.5,1.0: "
                        "one policy conditioned on the speed)")
    p.add_argument("--steps", type=positive_int, default=None,
                   help="training transitions (default: each agent's own, those of its shipped weights: "
                        "drl_nsuo and ipaprec 200,000, e2e 70,000, drl_vo 100,352)")
    p.add_argument("--out", default=None,
                   help="output folder (default: the agent's shipped weights folder: planners/drl_nsuo/weights "
                        "for drl_nsuo and ipaprec, planners/e2e/weights, planners/drl_vo/weights); a folder "
                        "that already holds AGENT.pt is refused unless --force")
    p.add_argument("--force", action="store_true",
                   help="replace the weights in --out (e.g. retrain the shipped ones)")
    p.add_argument("--seed", type=int, default=0, help="training seed (default: 0)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override any config field, e.g. env.barn_fraction=0.3, sac.batch_size=128, "
                        "reward.k1=2.0, curriculum.c_max=3.0, hidden=256")
    p.add_argument("--profile", default="ideal",
                   help="simulator profile of the training robots: ideal (the shipped weights) or gazebo "
                        "(the calibrated Jackal: body, drive, odometry, UST-10 LiDAR; the policy sees the odom "
                        "estimate). Sets env.profile, and the profile's LiDAR (env.lidar, obs.n_beams) (default: ideal)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress output (default: a progress bar on stderr when it is a terminal, else a "
                        "line per logged row; the same format for all four trainers)")
    p.set_defaults(func=_cmd_train)


def _parse_speeds(items) -> tuple[float, ...]:
    out = []
    for item in items:
        for s in str(item).split(","):
            if not s.strip():
                continue
            try:
                v = float(s)
            except ValueError:
                raise UserError(f"--speed {s!r} is not a number of m/s") from None
            if not v > 0:
                raise UserError(f"--speed must be positive, got {v}")
            out.append(v)
    if not out:
        raise UserError("--speed given without a value")
    return tuple(sorted(set(out)))


def build_config(agent: str, *, speeds=None, steps=None, seed=0, sets=(), profile: str = "ideal"):
    """The TrainConfig of the command line (dotted --set overrides built strictly)."""
    from dataclasses import fields, replace

    from barn_eval.config import ConfigError, build
    from planners.drl_nsuo.train import agent_config

    if seed is None or seed < 0:
        raise UserError(f"--seed must be a non-negative integer, got {seed}")
    cfg = agent_config(agent, seed=seed)
    if profile != "ideal":  # the profile's robot and LiDAR first, so that --set can still change them
        from barn_eval.sim.specs import PROFILES, lidar_preset
        from barn_eval.training.sim import profile_lidar

        if profile not in PROFILES:
            raise UserError(f"unknown --profile {profile!r}; valid profiles: {', '.join(PROFILES)}")
        lidar = profile_lidar(profile)
        cfg = replace(cfg, env=replace(cfg.env, profile=profile, lidar=lidar),
                      obs=replace(cfg.obs, n_beams=lidar_preset(lidar).n_beams))
    sections = {f.name for f in fields(cfg) if f.name in ("sac", "env", "obs", "reward", "curriculum")}
    grouped: dict[str, dict] = {}
    top: dict = {}
    for item in sets:
        if "=" not in item:
            raise UserError(f"bad --set {item!r}; write SECTION.KEY=VALUE or KEY=VALUE")
        key, value = (s.strip() for s in item.split("=", 1))
        if "." in key:
            sec, k = key.split(".", 1)
            if sec not in sections:
                raise UserError(f"--set {key}: unknown section {sec!r}; sections: {', '.join(sorted(sections))}")
            grouped.setdefault(sec, {})[k] = value
        else:
            top[key] = value
    for sec, vals in grouped.items():
        cur = getattr(cfg, sec)
        merged = {f.name: getattr(cur, f.name) for f in fields(cur)}
        for k in vals:
            if k not in merged:
                raise ConfigError(f"{type(cur).__name__}: unknown key {k!r}; valid keys: {', '.join(merged)}")
        merged.update(vals)
        cfg = replace(cfg, **{sec: build(type(cur), merged)})
    if top:
        from planners.drl_nsuo.train import TrainConfig

        merged = {f.name: getattr(cfg, f.name) for f in fields(cfg)}
        for k in top:
            if k not in merged or k in sections:
                raise ConfigError(f"TrainConfig: unknown key {k!r}; valid keys: "
                                  f"{', '.join(k2 for k2 in merged if k2 not in sections)}, "
                                  f"{', '.join(sorted(s2 + '.KEY' for s2 in sections))}")
        merged.update(top)
        cfg = build(TrainConfig, merged)  # sub-configs pass through unchanged
    if speeds:
        cfg = replace(cfg, env=replace(cfg.env, speeds=_parse_speeds(speeds)))
    if steps is not None:
        if steps < 1:
            raise UserError(f"--steps must be >= 1, got {steps}")
        cfg = replace(cfg, sac=replace(cfg.sac, total_steps=steps))
    return cfg


def default_out(agent: str):
    """The folder of the agent's shipped weights (its trainer's default --out)."""
    import importlib

    module = FORWARDED.get(agent, "planners.drl_nsuo.train")
    return importlib.import_module(module).DEFAULT_OUT


def check_out(agent: str, out, force: bool) -> None:
    """One output-exists rule: weights already in ``out`` (the shipped ones by default) need --force."""
    from pathlib import Path

    target = Path(out if out is not None else default_out(agent)) / f"{agent}.pt"
    if target.exists() and not force:
        shipped = " (the shipped weights)" if out is None else ""
        raise UserError(f"{target} exists{shipped}; pass --force to replace it, or --out DIR to train elsewhere")


def _forward(args) -> int:
    """Train e2e / drl_vo with their own trainer's main(argv)."""
    import importlib

    for flag, given in (("--speed", args.speed), ("--set", args.set)):
        if given:
            raise UserError(f"{flag} is for drl_nsuo and ipaprec; the {args.agent} trainer's options are in "
                            f"'python -m {FORWARDED[args.agent]} --help'")
    check_out(args.agent, args.out, args.force)
    argv = ["--seed", str(args.seed)]
    if args.steps is not None:
        argv += ["--steps", str(args.steps)]
    if args.out is not None:
        argv += ["--out", args.out]
    if args.force:
        argv += ["--force"]
    if args.profile != "ideal":
        argv += ["--profile", args.profile]
    if args.quiet:
        argv += ["--quiet"]
    return int(importlib.import_module(FORWARDED[args.agent]).main(argv) or 0)


def train_report(summary: dict, cfg) -> dict:
    """The closing JSON of a SAC training: no 'updates: 0' when it ended before learning started."""
    out = {"weights": summary["weights"], "steps": summary["steps"]}
    if summary["updates"]:
        out["updates"] = summary["updates"]
    else:
        out["note"] = (f"warming up: stopped after {summary['steps']} steps, before learning starts "
                       f"(sac.learning_starts = {cfg.sac.learning_starts}); the weights are the untrained network")
    out.update({"wall_s": round(summary["wall_s"], 1), "curriculum": summary["curriculum"]["events"]})
    return out


def _cmd_train(args) -> int:
    if args.agent in FORWARDED:
        return _forward(args)
    cfg = build_config(args.agent, speeds=args.speed, steps=args.steps, seed=args.seed,
                       sets=args.set, profile=args.profile)
    check_out(args.agent, args.out, args.force)
    from planners.drl_nsuo.train import DEFAULT_OUT, train

    out = args.out or str(DEFAULT_OUT)
    summary = train(cfg, out, quiet=args.quiet)
    print(json.dumps(train_report(summary, cfg), indent=1))
    return 0

