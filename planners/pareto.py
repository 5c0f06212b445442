"""Pareto front of (minimise f1 = t1 + t2, maximise f2) and three selected solutions (paper Fig. 5).

Selection, in the manner of the paper's P1, P2, P3:

* P1 "fastest": the front point of least f1 (on ties, the larger f2);
* P3 "most robust": the front point of largest f2 (on ties, the smaller f1);
* P2 "knee": the front point farthest from the straight line P1-P3 in the
  (f1, f2) plane normalised by the front's ranges (the best trade-off).

f1 is compared in whole grid steps (k1 + k2, times t = k * t_step): as float sums,
equal totals can differ in the last bit (0.1 * 53 + 0.1 * 9 > 0.1 * 52 + 0.1 * 10),
which let a point dominate another of the same total time, or made a spurious front point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .timesets import TimeSets


@dataclass(frozen=True)
class Solution:
    """One (t1, t2) choice: times in s, f1 in s, f2 (Eq. 35, kg N), grid indices.

    t1, t2 are the grid times the time sets were computed at (``TimeSets.t1[i1]``, with their
    float noise, so a scheme solved at them reproduces f2); f1 is rounded to the grid.
    """

    label: str
    t1: float
    t2: float
    f1: float
    f2: float
    i1: int
    i2: int


@dataclass(frozen=True)
class Front:
    """All feasible points and the Pareto-optimal ones.

    f1, f2, i1, i2 : [M] of every feasible pair; pareto : [M] bool;
    order : indices of the Pareto points by increasing f1;
    k : [M] int, f1 in grid steps (f1 = k t_step, rounded to 1e-9 s): what f1 comparisons use.
    """

    f1: np.ndarray
    f2: np.ndarray
    i1: np.ndarray
    i2: np.ndarray
    pareto: np.ndarray
    order: np.ndarray
    k: np.ndarray


def pareto_mask(f1: np.ndarray, f2: np.ndarray) -> np.ndarray:
    """[M] bool: no other point has f1' <= f1 and f2' >= f2 with one strict (f1 min, f2 max).

    Ties are exact comparisons: give f1 as integers (grid steps, as ``front`` does), not float sums.
    """
    f1, f2 = np.asarray(f1, float), np.asarray(f2, float)
    order = np.lexsort((-f2, f1))                     # by f1, then best f2 first
    mask = np.zeros(len(f1), bool)
    best = -np.inf
    for i in order:
        if f2[i] > best:
            mask[i] = True
            best = f2[i]
    # Equal (f1, f2) duplicates of a Pareto point are Pareto too.
    if mask.any():
        keys = set(zip(f1[mask], f2[mask]))
        mask |= np.array([(a, b) in keys for a, b in zip(f1, f2)])
    return mask


def front(ts: TimeSets) -> Front:
    """Feasible points of a TimeSets and their Pareto front (empty arrays if none is feasible)."""
    i1, i2 = np.nonzero(ts.feasible)
    k = ts.k1[i1] + ts.k2[i2]                         # integers: equal totals compare equal
    f1 = np.round(k * ts.t_step, 9)                   # s, without the noise of k * t_step
    f2 = ts.f2[i1, i2]
    mask = pareto_mask(k, f2) if len(k) else np.zeros(0, bool)
    idx = np.flatnonzero(mask)
    order = idx[np.lexsort((-f2[idx], k[idx]))]
    return Front(f1=f1, f2=f2, i1=i1, i2=i2, pareto=mask, order=order, k=k)


def select(ts: TimeSets, fr: Front | None = None) -> list[Solution]:
    """P1 (fastest), P2 (knee), P3 (most robust) on the Pareto front (see module docstring)."""
    fr = front(ts) if fr is None else fr
    if fr.order.size == 0:
        return []
    o = fr.order
    p1 = o[0]
    p3 = o[np.lexsort((fr.k[o], -fr.f2[o]))[0]]
    x = (fr.f1[o] - fr.f1[p1]) / max(np.ptp(fr.f1[o]), 1e-12)
    y = (fr.f2[o] - fr.f2[p1]) / max(np.ptp(fr.f2[o]), 1e-12)
    x3, y3 = (fr.f1[p3] - fr.f1[p1]) / max(np.ptp(fr.f1[o]), 1e-12), (fr.f2[p3] - fr.f2[p1]) / max(np.ptp(fr.f2[o]), 1e-12)
    n = np.hypot(x3, y3)
    dist = np.abs(x * y3 - y * x3) / n if n > 0 else np.zeros_like(x)
    inner = [i for i in range(len(o)) if o[i] not in (p1, p3)]
    p2 = o[max(inner, key=lambda i: dist[i])] if inner else p1
    out = []
    for label, i in (("P1", p1), ("P2", p2), ("P3", p3)):
        out.append(Solution(label, float(ts.t1[fr.i1[i]]), float(ts.t2[fr.i2[i]]), float(fr.f1[i]),
                            float(fr.f2[i]), int(fr.i1[i]), int(fr.i2[i])))
    return out
