"""The DRL-NSUO environment change rate between two consecutive scans (one home).

    v_c = (S_{t+1} / S_t - c1) * c2 + c1,

with S the sum of the ranges over beams n1..n2 (inclusive), each clipped at
``range_max`` when given. v_c = c1 when the scan did not change; v_c > c1 when
the free space grew, < c1 when it shrank (obstacles closing in).
"""

from __future__ import annotations

import math

import numpy as np


def scan_sum(ranges, *, n1: int = 0, n2: int | None = None, range_max: float | None = None) -> float:
    """S: sum of |ranges[n1:n2+1]| clipped at range_max (n2 None = last beam)."""
    r = np.asarray(ranges, dtype=np.float64)
    if r.ndim != 1 or r.size == 0:
        raise ValueError(f"ranges must be a non-empty 1-D array, got shape {r.shape}")
    n = r.size
    last = n - 1 if n2 is None else int(n2)
    if not (0 <= int(n1) <= last < n):
        raise ValueError(f"beam index range n1={n1}, n2={n2} must satisfy 0 <= n1 <= n2 < {n}")
    seg = np.abs(r[int(n1): last + 1])
    if range_max is not None:
        seg = np.minimum(seg, float(range_max))
    return float(seg.sum())


def change_rate(prev_ranges, ranges, *, c1: float = 1.0, c2: float = 10.0, n1: int = 0,
                n2: int | None = None, range_max: float | None = None) -> float:
    """v_c between the previous scan and this one.

    If S_t is 0 (every beam at zero range) the ratio is taken as 1 when S_{t+1}
    is also 0, else it is infinite (v_c = +inf).
    """
    p = np.asarray(prev_ranges)
    q = np.asarray(ranges)
    if p.shape != q.shape:
        raise ValueError(f"scans of different shapes {p.shape} and {q.shape}")
    s0 = scan_sum(p, n1=n1, n2=n2, range_max=range_max)
    s1 = scan_sum(q, n1=n1, n2=n2, range_max=range_max)
    return change_rate_from_sums(s0, s1, c1=c1, c2=c2)


def change_rate_from_sums(s0: float, s1: float, *, c1: float = 1.0, c2: float = 10.0) -> float:
    """v_c from the two scan sums S_t = s0 and S_{t+1} = s1 (see :func:`scan_sum`)."""
    if s0 == 0.0:
        ratio = 1.0 if s1 == 0.0 else math.inf
    else:
        ratio = s1 / s0
    return (ratio - c1) * c2 + c1


def change_rates(scans, **kw) -> np.ndarray:
    """v_c for each consecutive pair of rows of a (k, n) array of scans -> (k-1,)."""
    scans = np.asarray(scans, dtype=np.float64)
    if scans.ndim != 2:
        raise ValueError(f"scans must be a (k, n) array, got shape {scans.shape}")
    return np.array([change_rate(scans[i], scans[i + 1], **kw) for i in range(len(scans) - 1)])
