"""``barn-eval train NAME``: run a trainer registered under entry-point group ``barn_eval.trainers``.

The built-in trainers (drl_nsuo, ipaprec: SAC; e2e: TD3; drl_vo: PPO) are registered in pyproject.toml
exactly as a plugin's would be (barn_eval.training.trainers). Every trainer gets the same options; the
defaults reproduce its shipped weights (``make train`` runs all four). torch is imported only when the
command runs.
"""

from __future__ import annotations

import json

from barn_eval.cli._args import positive_int


class UserError(ValueError):
    """Bad command-line input (one-line message)."""


def add_commands(subparsers) -> None:
    p = subparsers.add_parser(
        "train", help="train a learned planner (drl_nsuo, ipaprec, e2e, drl_vo, or a plugin's) and write its weights",
        description="Train a learned planner with its trainer (entry-point group barn_eval.trainers: the "
                    "built-in drl_nsuo and ipaprec (SAC), e2e (TD3), drl_vo (PPO), and any plugin's). The "
                    "defaults reproduce the shipped weights. Every trainer takes the same options; --set "
                    "changes any field of its config.")
    p.add_argument("trainer", metavar="NAME", help="the trainer (barn-eval train --list shows them)",
                   nargs="?")
    p.add_argument("--list", action="store_true", help="list the registered trainers and exit")
    p.add_argument("--speed", action="append", default=None, metavar="M/S",
                   help="maximal speed(s) to train for (repeat or comma-separate; default: the trainer's own, "
                        "0.5,1.0 for the built-in ones: one policy conditioned on the speed)")
    p.add_argument("--steps", type=positive_int, default=None,
                   help="training transitions (default: the trainer's own, those of its shipped weights: "
                        "drl_nsuo and ipaprec 200,000, e2e 70,000, drl_vo 100,352)")
    p.add_argument("--out", default=None,
                   help="output folder (default: the trainer's shipped weights folder, e.g. planners/e2e/weights); "
                        "a folder that already holds NAME.pt is refused unless --force")
    p.add_argument("--force", action="store_true",
                   help="replace the weights in --out (e.g. retrain the shipped ones)")
    p.add_argument("--seed", type=int, default=0, help="training seed (default: 0)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override any config field, e.g. sac.batch_size=128 (drl_nsuo), td3.n_envs=4 (e2e), "
                        "reward.heading_penalty_only=false (drl_vo), worlds.world_set=train, hidden=256")
    p.add_argument("--profile", default="ideal",
                   help="simulator profile of the training robots: ideal (the shipped weights) or gazebo "
                        "(the calibrated Jackal: body, drive, odometry, UST-10 LiDAR; the policy sees the odom "
                        "estimate); sets the profile's LiDAR too (default: ideal)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress output (default: a progress bar on stderr when it is a terminal, else a "
                        "line per logged row; the same format for every trainer)")
    p.set_defaults(func=_cmd_train)


def parse_speeds(items) -> tuple[float, ...]:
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


def build_config(trainer, *, speeds=None, sets=(), profile: str = "ideal"):
    """The trainer's config of the command line: its preset for ``profile`` and ``speeds``, then the
    ``--set`` overrides built strictly."""
    from barn_eval.sim.specs import PROFILES
    from barn_eval.training.trainers import apply_sets

    if profile not in PROFILES:
        raise UserError(f"unknown --profile {profile!r}; valid profiles: {', '.join(PROFILES)}")
    cfg = trainer.config(profile=profile, speeds=parse_speeds(speeds) if speeds else None)
    return apply_sets(cfg, sets)


def _cmd_train(args) -> int:
    from barn_eval.training import trainers

    if args.list:
        for name, e in trainers.entries().items():
            print(f"{name}  {e.target}  [{e.source}]")
        return 0
    if not args.trainer:
        raise UserError(f"name a trainer: barn-eval train NAME; trainers: {', '.join(trainers.names())}")
    if args.seed < 0:
        raise UserError(f"--seed must be a non-negative integer, got {args.seed}")
    trainer = trainers.get(args.trainer)
    cfg = build_config(trainer, speeds=args.speed, sets=args.set, profile=args.profile)
    out = args.out if args.out is not None else getattr(trainer, "default_out", None)
    if out is None:
        raise UserError(f"trainer {args.trainer!r} has no default output folder; pass --out DIR")
    summary = trainer.train(cfg, out, seed=args.seed, steps=args.steps, force=args.force, quiet=args.quiet)
    print(json.dumps(summary, indent=1, default=str))
    return 0
