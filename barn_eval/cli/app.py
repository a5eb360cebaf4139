"""``barn-eval SUBCOMMAND``: one entry point; each area adds its own subcommands.

Each module listed in ``_COMMAND_MODULES`` defines ``add_commands(subparsers)``
and sets ``func`` on its parsers; a function returns an exit status. Errors a
user can fix (bad input) are raised as ``UserError``-like exceptions with a
one-line message and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

_COMMAND_MODULES = [
    "barn_eval.worlds_cli",  # worlds generate|import|export|show|stats
    "barn_eval.run_cli",  # planners, run
    "barn_eval.bench_cli",  # bench sim|planners
    "barn_eval.benchmark_cli",  # benchmark, report
    "barn_eval.train_cli",  # train
]

# Exceptions whose message is a complete, user-facing explanation.
_USER_ERRORS = ("WorldError", "ConfigError", "KeyError", "BenchmarkError", "WeightsError", "UserError",
                "SimError")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="barn-eval",
        description="BARN-style navigation benchmark: worlds, simulator, planners, scorer.",
    )
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND")
    sub.required = True
    for mod_name in _COMMAND_MODULES:
        try:
            mod = importlib.import_module(mod_name)
        except ModuleNotFoundError as e:
            if e.name == mod_name:
                continue  # that area is not built yet
            raise
        mod.add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("barn-eval: interrupted", file=sys.stderr)
        return 130
    except Exception as e:
        if type(e).__name__ in _USER_ERRORS:
            msg = e.args[0] if isinstance(e, KeyError) and e.args else str(e)
            print(f"barn-eval: error: {msg}", file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    sys.exit(main())
