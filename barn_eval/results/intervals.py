"""Confidence intervals and tests of the scorer: Wilson intervals of rates, percentile-bootstrap
intervals of mean scores over worlds (fixed random state), the exact McNemar test and the world-level
effective sample size of repeated runs. Pure numpy; :mod:`barn_eval.results.scoring` re-exports them."""

from __future__ import annotations

import math

import numpy as np

Z95 = 1.959963984540054  # two-sided 95 % normal quantile
BOOTSTRAP_SEED = 0  # the fixed random state of every bootstrap interval
N_BOOTSTRAP = 10_000  # resamples per interval


# ----------------------------------------------------------------------------
def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion k/n (nan, nan when n == 0)."""
    if n <= 0:
        return float("nan"), float("nan")
    if not 0 <= k <= n:
        raise ValueError(f"wilson: need 0 <= k <= n, got k={k}, n={n}")
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    center = (p + z2 / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    lo, hi = center - half, center + half
    # exact at the edges (avoid -1e-17)
    return (0.0 if k == 0 else max(0.0, lo)), (1.0 if k == n else min(1.0, hi))


def bootstrap_ci(matrix, *, n_boot: int = N_BOOTSTRAP, level: float = 0.95,
                 seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of a (runs x worlds) score matrix.

    Worlds (columns) are resampled with replacement, all runs of a drawn world kept
    (the rliable way: the worlds are the random sample). A 1-D input is one run.
    The random state is fixed, so the interval is reproducible.
    """
    m = np.asarray(matrix, dtype=float)
    if m.ndim == 1:
        m = m[None, :]
    if m.size == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    col_means = m.mean(axis=0)  # equal runs per world: mean of the matrix = mean of column means
    idx = rng.integers(0, m.shape[1], size=(n_boot, m.shape[1]))
    boot = col_means[idx].mean(axis=1)
    a = (1.0 - level) / 2
    lo, hi = np.quantile(boot, [a, 1.0 - a])
    return float(lo), float(hi)


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value from the discordant counts b and c."""
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(b, c) + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def effective_n(flags: np.ndarray) -> float:
    """World-level effective sample size of a (runs x worlds) 0/1 matrix: n / design effect, where
    the design effect is the variance of the mean over worlds (clusters) relative to the variance
    the same rate would have with independent episodes (at least 1: never more than n)."""
    m = np.asarray(flags, dtype=float)
    n = m.size
    p = float(m.mean())
    if m.shape[0] <= 1 or p in (0.0, 1.0):
        return float(n)
    var_cluster = float(np.var(m.mean(axis=0))) / m.shape[1]
    var_indep = p * (1.0 - p) / n
    return float(n / max(1.0, var_cluster / var_indep))
