"""The ``barn-eval`` command line: :mod:`barn_eval.cli.app` dispatches to one module per verb
(worlds, planners, run, bench, benchmark, report, train)."""

from barn_eval.cli.app import build_parser, main

__all__ = ["build_parser", "main"]
