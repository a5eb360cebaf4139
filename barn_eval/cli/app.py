"""``barn-eval SUBCOMMAND``: one entry point; each verb is a module of this package.

Each module listed in ``_COMMAND_MODULES`` defines ``add_commands(subparsers)`` and sets ``func``
on its parsers; a function returns an exit status.

Errors (one taxonomy for every verb): bad input ends with one line on stderr and exit status 2.
That is every exception whose message is a complete explanation (``_USER_ERRORS``: WorldError,
ConfigError, BenchmarkError, ...), and every OSError (a file that cannot be read or written),
UnicodeDecodeError, OverflowError and ValueError escaping a command: these come from what the user
gave. Anything else is a bug and shows its traceback; ``BARN_EVAL_TRACEBACK=1`` shows it always.
``--verbose`` (before or after the verb) adds a second line when the error carries the underlying
library's full explanation (``detail``: e.g. torch's reason for refusing a weights file).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

_COMMAND_MODULES = [
    "barn_eval.cli.worlds",  # worlds generate|import|export|show|stats
    "barn_eval.cli.planners",  # planners
    "barn_eval.cli.run",  # run
    "barn_eval.cli.bench",  # bench sim|planners
    "barn_eval.cli.benchmark",  # benchmark
    "barn_eval.cli.report",  # report
    "barn_eval.cli.replay",  # replay
    "barn_eval.cli.train",  # train
    "barn_eval.cli.seeds",  # seeds
    "barn_eval.cli.calibrate",  # calibrate
]

# Exceptions whose message is a complete, user-facing explanation.
_USER_ERRORS = ("WorldError", "ConfigError", "KeyError", "BenchmarkError", "WeightsError", "UserError",
                "SimError", "BudgetExceeded", "ScenarioError", "RulesError",
                "SeedsError", "TrainError")
# Exception classes that, escaping a command, come from the user's input (files, numbers, text).
_INPUT_ERRORS = (OSError, UnicodeDecodeError, OverflowError, ValueError)


class _Parser(argparse.ArgumentParser):
    """argparse, with usage errors on one line (exit 2) instead of the full usage text."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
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
    parser.add_argument("--verbose", action="store_true", help=_VERBOSE_HELP)
    for leaf in _leaf_parsers(sub):  # 'barn-eval run ... --verbose' as well as 'barn-eval --verbose run ...'
        leaf.add_argument("--verbose", action="store_true", default=argparse.SUPPRESS, help=_VERBOSE_HELP)
    return parser


_VERBOSE_HELP = "on an error, also print the underlying library's full explanation (e.g. torch's) on a second line"


def _leaf_parsers(sub) -> list[argparse.ArgumentParser]:
    """The parsers of every verb (and of each ACTION under a verb such as 'worlds'), each once."""
    out, seen = [], set()
    todo = list(sub.choices.values())
    while todo:
        p = todo.pop(0)
        if id(p) in seen:
            continue
        seen.add(id(p))
        out.append(p)
        todo += [c for a in p._actions if isinstance(a, argparse._SubParsersAction) for c in a.choices.values()]
    return out


def error_text(e: BaseException) -> str:
    """The one line that explains ``e`` to a user."""
    if isinstance(e, KeyError) and e.args:
        msg = str(e.args[0])
    elif isinstance(e, OSError) and e.strerror:
        names = " -> ".join(str(n) for n in (e.filename, e.filename2) if n is not None)
        msg = f"{names}: {e.strerror}" if names else e.strerror
    elif isinstance(e, UnicodeDecodeError):
        msg = f"not UTF-8 text ({e.reason} at byte {e.start})"
    else:
        msg = str(e) or type(e).__name__
    if isinstance(e, OverflowError):
        msg = f"a number in the input is too large ({msg})"
    return " | ".join(part.strip() for part in msg.splitlines() if part.strip())


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt as e:  # a benchmark's says how many episodes are saved and how to continue
        detail = str(e.args[0]) if e.args and "episodes are saved" in str(e.args[0]) else ""
        print(f"barn-eval: interrupted{': ' + detail if detail else ''}", file=sys.stderr)
        return 130
    except Exception as e:
        user = type(e).__name__ in _USER_ERRORS or isinstance(e, _INPUT_ERRORS)
        if not user or os.environ.get("BARN_EVAL_TRACEBACK"):
            raise
        print(f"barn-eval: error: {error_text(e)}", file=sys.stderr)
        detail = getattr(e, "detail", "")
        if detail and getattr(args, "verbose", False):
            print(f"barn-eval: reason: {detail}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
