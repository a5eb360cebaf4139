"""Generator fidelity: two world sets compared statistic by statistic (``barn-eval worlds compare``).

Per statistic (the measured fill, the cylinder count, the reference path length
and the five difficulty metrics of :mod:`barn_eval.worlds.metrics`) the report gives
each set's mean and standard deviation and the two-sample Kolmogorov-Smirnov
statistic with its p-value, and draws both sets' histograms side by side.

The KS test is written out here (no scipy):

- ``D = max_x |F_A(x) - F_B(x)|`` over the pooled values, with tied values
  stepped together. With m and n values, ``m n D`` is an integer ``K`` and is
  computed exactly in integers.
- The exact p-value ``P(D >= d)`` under the null hypothesis (both samples from
  one continuous distribution): every arrangement of the pooled ranks is one
  monotone lattice path from (0, 0) to (m, n), all C(m + n, m) equally likely;
  ``D`` is the largest ``|i n - j m| / (m n)`` the path visits. The paths that
  keep ``|i n - j m| < K`` are counted by dynamic programming in exact
  integers, so the p-value is exact (then rounded to a float).
- The asymptotic p-value: Kolmogorov's limit ``Q(sqrt(m n / (m + n)) D)``,
  ``Q(x) = 2 sum_k (-1)^(k-1) exp(-2 k^2 x^2)`` (for small x the equivalent
  Jacobi-theta form, which converges there).

Fill and cylinder counts are discrete, so their values tie; both p-values are
those of continuous data (as scipy's ``ks_2samp`` reports them), which makes
the test conservative for tied data.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from barn_eval.worlds import metrics as M
from barn_eval.worlds.world import World, WorldError, _atomic_write_bytes

EXACT_MAX_CELLS = 1_000_000  # lattice cells (m + 1)(n + 1) up to which the exact p-value is computed

# (key, label, unit) of each statistic, in report order
STATISTICS = (
    ("fill", "fill (share of filled grid cells)", "fraction"),
    ("cylinders", "cylinder count (incl. the 96 of the box)", "count"),
    ("path_length", "reference path length", "m"),
    ("distance_to_closest_obstacle", "distance to closest obstacle", "cells"),
    ("average_visibility", "average visibility", "cells"),
    ("dispersion", "dispersion", "changes of 16 rays"),
    ("characteristic_dimension", "characteristic dimension", "cells"),
    ("tortuosity", "tortuosity", "arc / chord"),
)


# ----------------------------------------------------------------------------
# The two-sample KS test
# ----------------------------------------------------------------------------
def _as_sample(x, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float).ravel()
    if len(a) < 1:
        raise ValueError(f"{what}: empty sample")
    if not np.isfinite(a).all():
        raise ValueError(f"{what}: non-finite values")
    return a


def ks_k(a, b) -> int:
    """``K = m n D``: the KS statistic of samples ``a`` (m values) and ``b`` (n values), as an integer."""
    a, b = np.sort(_as_sample(a, "sample A")), np.sort(_as_sample(b, "sample B"))
    m, n = len(a), len(b)
    pooled = np.unique(np.concatenate([a, b]))
    i = np.searchsorted(a, pooled, side="right")  # values of a <= x, after every tied value
    j = np.searchsorted(b, pooled, side="right")
    return int(np.max(np.abs(i.astype(np.int64) * n - j.astype(np.int64) * m)))


def ks_statistic(a, b) -> float:
    """``D = max_x |F_a(x) - F_b(x)|``."""
    return ks_k(a, b) / (len(np.ravel(a)) * len(np.ravel(b)))


def ks_exact_fraction(m: int, n: int, k: int) -> Fraction:
    """``P(m n D >= k)`` under the null hypothesis, exactly (lattice paths counted in integers)."""
    if m < 1 or n < 1:
        raise ValueError(f"sample sizes must be >= 1, got {m}, {n}")
    if k <= 0:
        return Fraction(1)
    # row[j] = number of paths from (0, 0) to (i, j) that stayed inside |i n - j m| < k
    row = [0] * (n + 1)
    for i in range(m + 1):
        new = [0] * (n + 1)
        for j in range(n + 1):
            if abs(i * n - j * m) >= k:
                continue
            if i == 0 and j == 0:
                new[j] = 1
            else:
                new[j] = (row[j] if i > 0 else 0) + (new[j - 1] if j > 0 else 0)
        row = new
    total = math.comb(m + n, m)
    return Fraction(total - row[n], total)


def ks_pvalue_exact(m: int, n: int, d: float | None = None, *, k: int | None = None) -> float:
    """Exact two-sided p-value ``P(D >= d)`` for sample sizes m, n (give ``d`` or the integer ``k = m n d``)."""
    if k is None:
        if d is None:
            raise ValueError("give d or k")
        k = int(round(d * m * n))
    return float(ks_exact_fraction(m, n, k))


def kolmogorov_sf(x: float) -> float:
    """``Q(x) = P(sup |B(t)| > x)`` of the Brownian bridge: the limit of ``P(sqrt(en) D > x)``."""
    if x <= 0:
        return 1.0
    if x < 1.0:
        # K(x) = sqrt(2 pi) / x * sum_k exp(-(2k - 1)^2 pi^2 / (8 x^2)): fast for small x
        s = sum(math.exp(-((2 * k - 1) ** 2) * math.pi**2 / (8 * x * x)) for k in range(1, 20))
        return 1.0 - math.sqrt(2 * math.pi) / x * s
    s = sum((-1) ** (k - 1) * math.exp(-2 * k * k * x * x) for k in range(1, 101))
    return min(1.0, max(0.0, 2.0 * s))


def ks_pvalue_asymptotic(m: int, n: int, d: float) -> float:
    """Kolmogorov's limit ``Q(sqrt(m n / (m + n)) d)``."""
    return kolmogorov_sf(math.sqrt(m * n / (m + n)) * d)


@dataclass(frozen=True)
class KSResult:
    d: float  # the KS statistic
    p_exact: float | None  # exact p-value (None when (m + 1)(n + 1) > EXACT_MAX_CELLS)
    p_asymptotic: float
    m: int
    n: int

    @property
    def p(self) -> float:
        """The exact p-value where computed, else the asymptotic one."""
        return self.p_exact if self.p_exact is not None else self.p_asymptotic


def ks_2samp(a, b) -> KSResult:
    a, b = _as_sample(a, "sample A"), _as_sample(b, "sample B")
    m, n = len(a), len(b)
    k = ks_k(a, b)
    d = k / (m * n)
    exact = ks_pvalue_exact(m, n, k=k) if (m + 1) * (n + 1) <= EXACT_MAX_CELLS else None
    return KSResult(d, exact, ks_pvalue_asymptotic(m, n, d), m, n)


# ----------------------------------------------------------------------------
# Comparing sets
# ----------------------------------------------------------------------------
def world_statistics(world: World) -> dict[str, float]:
    """The compared statistics of one world (WorldError if it is not a BARN-style world)."""
    if world.grid is None:
        raise WorldError(f"{world.name}: no occupancy grid; worlds compare needs BARN-style worlds")
    missing = [k for k in M.METRIC_NAMES if k not in world.metrics]
    if missing:
        raise WorldError(f"{world.name}: no difficulty metric {missing[0]!r}; regenerate or re-import the set")
    out = {"fill": M.grid_fill(world.grid), "cylinders": float(len(world.cylinders)),
           "path_length": float(world.path_length)}
    out.update({k: float(world.metrics[k]) for k in M.METRIC_NAMES})
    return out


@dataclass(frozen=True)
class StatRow:
    key: str
    label: str
    unit: str
    a: np.ndarray
    b: np.ndarray
    ks: KSResult


@dataclass(frozen=True)
class Comparison:
    name_a: str
    name_b: str
    hash_a: str
    hash_b: str
    rows: tuple[StatRow, ...]

    def row(self, key: str) -> StatRow:
        return next(r for r in self.rows if r.key == key)


def compare_worlds(worlds_a, worlds_b, name_a: str = "A", name_b: str = "B",
                   hash_a: str = "", hash_b: str = "") -> Comparison:
    """Compare two lists of worlds (each at least 2 worlds)."""
    worlds_a, worlds_b = list(worlds_a), list(worlds_b)
    for name, ws in ((name_a, worlds_a), (name_b, worlds_b)):
        if len(ws) < 2:
            raise WorldError(
                f"{name}: {len(ws)} world(s); worlds compare needs at least 2 worlds per set "
                "(a distribution, not a single world)"
            )
    sa = [world_statistics(w) for w in worlds_a]
    sb = [world_statistics(w) for w in worlds_b]
    rows = []
    for key, label, unit in STATISTICS:
        a = np.array([s[key] for s in sa])
        b = np.array([s[key] for s in sb])
        rows.append(StatRow(key, label, unit, a, b, ks_2samp(a, b)))
    return Comparison(name_a, name_b, hash_a, hash_b, tuple(rows))


def compare_sets(ws_a, ids_a, ws_b, ids_b, name_a: str | None = None, name_b: str | None = None) -> Comparison:
    """Compare worlds ``ids_a`` of set ``ws_a`` with ``ids_b`` of ``ws_b`` (WorldSet objects)."""
    return compare_worlds([ws_a.load(i) for i in ids_a], [ws_b.load(i) for i in ids_b],
                          name_a or ws_a.name, name_b or ws_b.name, ws_a.set_hash, ws_b.set_hash)


def _f(x: float) -> str:
    return f"{x:.4g}" if abs(x) < 1000 else f"{x:.0f}"


def _p(x: float | None) -> str:
    if x is None:
        return "--"
    return f"{x:.3f}" if x >= 0.001 else f"{x:.1e}"


def report_md(c: Comparison, command: str = "", png_name: str = "") -> str:
    ra = c.rows[0]
    out = [
        f"# World sets compared: `{c.name_a}` against `{c.name_b}`",
        "",
        f"- `{c.name_a}`: {ra.ks.m} worlds" + (f", set hash `{c.hash_a[:16]}`" if c.hash_a else ""),
        f"- `{c.name_b}`: {ra.ks.n} worlds" + (f", set hash `{c.hash_b[:16]}`" if c.hash_b else ""),
    ]
    if command:
        out.append(f"- made with `{command}`")
    out += [
        "",
        "Per statistic: mean and standard deviation (population) of each set; the two-sample "
        "Kolmogorov-Smirnov statistic D (largest gap between the two empirical distribution functions) "
        "and its p-value, exact (lattice paths counted in integers) and asymptotic (Kolmogorov's limit). "
        "A small p says the two sets' distributions differ; a large p says this many worlds cannot tell "
        "them apart (not that they are equal). Fill and cylinder counts are discrete: the p-values are "
        "those of continuous data, conservative under ties. The test compares the sets as wholes; it "
        "says nothing about world i of one set against world i of the other.",
        "",
        f"| statistic | unit | mean {c.name_a} | std {c.name_a} | mean {c.name_b} | std {c.name_b} | "
        "KS D | p (exact) | p (asymptotic) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in c.rows:
        out.append(
            f"| {r.label} | {r.unit or '--'} | {_f(r.a.mean())} | {_f(r.a.std())} | {_f(r.b.mean())} | "
            f"{_f(r.b.std())} | {r.ks.d:.4f} | {_p(r.ks.p_exact)} | {_p(r.ks.p_asymptotic)} |"
        )
    ps = [r.ks.p for r in c.rows]
    out += ["", f"p-values range from {min(ps):.3f} to {max(ps):.3f} over the {len(ps)} statistics."]
    if png_name:
        out += ["", f"Histograms, side by side: `{png_name}`.", "", f"![histograms]({png_name})"]
    return "\n".join(out) + "\n"


def save_png(c: Comparison, path: str | Path) -> Path:
    """Both sets' histograms of every statistic side by side, one panel per statistic."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    n = len(c.rows)
    cols = 4
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    colours = ("#1f77b4", "#d62728")
    for ax, r in zip(axes.ravel(), c.rows):
        both = np.concatenate([r.a, r.b])
        lo, hi = float(both.min()), float(both.max())
        if r.key == "cylinders":  # integer data: bins on integer edges
            width = max(1, int(math.ceil((hi - lo + 1) / 15)))
            edges = np.arange(math.floor(lo), math.ceil(hi) + width + 1, width) - 0.5
        else:
            edges = np.linspace(lo, hi if hi > lo else lo + 1.0, 16)
        ca, _ = np.histogram(r.a, edges)
        cb, _ = np.histogram(r.b, edges)
        fa, fb = ca / len(r.a), cb / len(r.b)  # shares, so sets of different sizes compare
        centres = (edges[:-1] + edges[1:]) / 2
        w = np.diff(edges) * 0.42
        ax.bar(centres - w / 2, fa, width=w, color=colours[0], label=f"{c.name_a} (n={len(r.a)})")
        ax.bar(centres + w / 2, fb, width=w, color=colours[1], label=f"{c.name_b} (n={len(r.b)})")
        ax.set_title(f"{r.label}\nKS D = {r.ks.d:.3f}, p = {_p(r.ks.p)}", fontsize=9)
        ax.set_xlabel(r.unit or "value", fontsize=8)
        ax.set_ylabel("share of worlds", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=2, fontsize=10, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    _atomic_write_bytes(path, buf.getvalue())
    return path


# ----------------------------------------------------------------------------
# ``barn-eval worlds compare A B``
# ----------------------------------------------------------------------------
def add_command(sub) -> None:
    """Add ``compare`` to the ``worlds`` subparsers."""
    c = sub.add_parser(
        "compare",
        help="generator fidelity: two sets' statistics, KS tests and histograms",
        description="Compare two world sets statistic by statistic (fill, cylinder count, reference path "
        "length, the five difficulty metrics): means, standard deviations, the two-sample "
        "Kolmogorov-Smirnov statistic and its p-value (exact and asymptotic), and histograms side by side. "
        "Prints the Markdown report; --out also writes it and the PNG.",
    )
    c.add_argument("a", help="first set: SET or SET:IDS, e.g. barn_real")
    c.add_argument("b", help="second set: SET or SET:IDS, e.g. barn300")
    c.add_argument("--out", default=None, metavar="FILE.md",
                   help="write the report to FILE.md and the histograms to FILE.png (default: print only)")
    c.add_argument("--force", action="store_true", help="replace --out and its PNG if they exist")
    c.set_defaults(func=cmd_compare)


def _resolve(ref: str):
    from barn_eval.worlds.world import parse_world_ref, resolve_world_set

    name, ids = parse_world_ref(ref)
    ws = resolve_world_set(name)
    ids = ws.ids if ids is None else ids
    known = set(ws.ids)
    for i in ids:
        if i not in known:
            ws.load(i)  # raises the WorldError naming the set and its ids
    return ws, list(dict.fromkeys(ids))


def cmd_compare(args) -> int:
    ws_a, ids_a = _resolve(args.a)
    ws_b, ids_b = _resolve(args.b)
    md_path = png_path = None
    if args.out is not None:
        md_path = Path(args.out)
        if md_path.suffix.lower() != ".md":
            raise WorldError(f"--out {md_path}: give a .md file (the PNG is written beside it)")
        png_path = md_path.with_suffix(".png")
        for t in (md_path, png_path):
            if t.exists() and not args.force:
                raise WorldError(f"{t}: file exists; use --force to replace it or choose another --out")
    name_a = args.a if ":" in args.a else ws_a.name
    name_b = args.b if ":" in args.b else ws_b.name
    c = compare_sets(ws_a, ids_a, ws_b, ids_b, name_a, name_b)
    command = f"barn-eval worlds compare {args.a} {args.b}" + (f" --out {args.out}" if args.out else "")
    text = report_md(c, command, png_path.name if png_path else "")
    if md_path is not None:
        save_png(c, png_path)
        _atomic_write_bytes(md_path, text.encode())
    print(text, end="")
    return 0
