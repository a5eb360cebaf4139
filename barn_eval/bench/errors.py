"""The benchmark's one error type (re-exported by :mod:`barn_eval.bench.config`, where callers import it)."""

from __future__ import annotations


class BenchmarkError(ValueError):
    """A benchmark that cannot run or resume as asked; the message names the fix."""
