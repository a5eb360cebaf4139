"""``barn-eval bench sim|planners|episode|memory|trainer``: speed benchmarks (not timed tests).

``bench sim`` is ``barn_eval.perf.sim`` (the simulator step and its parts, per profile).
``bench planners`` is ``barn_eval.perf.planners`` (its ``main(args)`` and ``add_arguments(parser)``).
``bench episode`` (``barn_eval.perf.episode``) splits an episode's CPU time by component.
``bench trainer`` (``planners.drl_nsuo.bench_trainer``) times the SAC trainer's update and a
short training, the legacy implementation against the fused one, in one process.
"""

from __future__ import annotations

from barn_eval.cli._args import positive_int


def _cmd_bench_trainer(args) -> int:
    from planners.drl_nsuo import bench_trainer

    return int(bench_trainer.main(args) or 0)


def add_commands(subparsers) -> None:
    p = subparsers.add_parser("bench", help="speed benchmarks of the simulator, the planners and the SAC trainer")
    sub = p.add_subparsers(dest="bench_command", metavar="WHAT")
    sub.required = True
    s = sub.add_parser("sim", help="median time of one simulation step and of each part")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    from barn_eval.perf import episode as episode_bench
    from barn_eval.perf import planners as planner_bench
    from barn_eval.perf import sim as sim_bench

    s.add_argument("--worlds", default="barn300", help="world set (name under worlds/ or a folder) (default: barn300)")
    s.add_argument("--n-worlds", type=positive_int, default=10, help="how many worlds of the set, challenge ids first (default: 10)")
    s.add_argument("--poses", type=positive_int, default=50, help="collision-free poses per world (default: 50)")
    s.add_argument("--repeats", type=positive_int, default=20, help="timed repeats per pose (default: 20)")
    s.set_defaults(func=sim_bench.main)

    q = sub.add_parser("planners", help="time per act() of each planner (barn_eval.perf.planners)")
    q.add_argument("--json", action="store_true", help="print one JSON object")
    planner_bench.add_arguments(q)
    q.set_defaults(func=planner_bench.main)
    e = sub.add_parser("episode", help="where an episode's CPU time goes, component by component "
                                       "(barn_eval.perf.episode)")
    e.add_argument("--json", action="store_true", help="print one JSON object")
    episode_bench.add_arguments(e)
    e.set_defaults(func=episode_bench.main)
    m = sub.add_parser("memory", help="resident memory of one worker over many episodes (growth, peak)")
    m.add_argument("--json", action="store_true", help="print one JSON object")
    episode_bench.add_memory_arguments(m)
    m.set_defaults(func=episode_bench.memory_main)
    t = sub.add_parser("trainer", help="the SAC trainer's update and training speed "
                                       "(planners.drl_nsuo.bench_trainer)")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.add_argument("--blocks", type=positive_int, default=20, help="timed blocks per implementation (default: 20)")
    t.add_argument("--block", type=positive_int, default=25, help="updates per block (default: 25)")
    t.add_argument("--steps", type=int, default=20_000,
                   help="transitions per timed training run, more than sac.learning_starts (5000); 0 = time "
                        "the updates only (default: 20000)")
    t.add_argument("--repeats", type=positive_int, default=2,
                   help="training runs per implementation, in ABBA order (default: 2)")
    t.add_argument("--out", default=None, help="also write the JSON here (e.g. results/bench_trainer.json)")
    t.set_defaults(func=_cmd_bench_trainer)
