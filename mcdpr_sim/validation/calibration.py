"""Calibration statistics of binary events against a predicted margin (pure functions, numpy + scipy).

* ``clopper_pearson(k, n, confidence)``: the exact two-sided binomial interval of a rate with k events
  in n trials; ``upper_bound``: the one-sided upper bound (with k = 0: 1 - (1 - confidence)^(1/n),
  the "rule of three": 299 trials without an event bound the rate by 1 % at 95 %).
* ``calibration(margin, event, bins)``: the event rate per bin of margin (equal-count bins by default,
  a point mass of margins in a bin of its own: ``equal_count_edges``)
  with its Clopper-Pearson band; ``monotone_within_band``: whether a non-increasing curve (the rate
  falling as the margin grows) fits in every band.
* ``margin_for_risk(margin, event, risk)``: the smallest margin m such that among the samples with
  margin >= m the upper bound of the event rate is <= risk.

Shapes: margin, event (N,); a Calibration's arrays (B,) per non-empty bin, edges (B + 1,).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np


def clopper_pearson(k, n, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided Clopper-Pearson interval (lo, hi) of a binomial rate with k events in n trials
    (arrays broadcast); n = 0 gives (0, 1)."""
    from scipy.stats import beta
    k, n = np.asarray(k, float), np.asarray(n, float)
    a = 1.0 - confidence
    with np.errstate(invalid="ignore", divide="ignore"):
        lo = np.where(k > 0, beta.ppf(a / 2, np.maximum(k, 1e-12), n - k + 1), 0.0)
        hi = np.where(k < n, beta.ppf(1 - a / 2, k + 1, np.maximum(n - k, 1e-12)), 1.0)
    return np.nan_to_num(lo, nan=0.0), np.nan_to_num(hi, nan=1.0)


def upper_bound(k, n, confidence: float = 0.95) -> np.ndarray:
    """One-sided upper Clopper-Pearson bound of a binomial rate (k events in n; n = 0 gives 1)."""
    from scipy.stats import beta
    k, n = np.asarray(k, float), np.asarray(n, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        hi = np.where(k < n, beta.ppf(confidence, k + 1, np.maximum(n - k, 1e-12)), 1.0)
    return np.nan_to_num(hi, nan=1.0)


@dataclass(frozen=True)
class Calibration:
    """Event rate per bin of predicted margin: edges (B + 1,), n, k, rate (B,), band lo / hi (B,),
    centre (B,) the mean margin in the bin; confidence of the band."""

    edges: np.ndarray
    centre: np.ndarray
    n: np.ndarray
    k: np.ndarray
    rate: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    confidence: float

    def as_dict(self) -> dict:
        return {f.name: (getattr(self, f.name).tolist() if isinstance(getattr(self, f.name), np.ndarray)
                         else getattr(self, f.name)) for f in dataclasses.fields(self)}


#: Decimals a margin is rounded to before binning: values equal up to round-off (a distribution on its
#: 5 % tipping target reads 0.049999999999999864 or 0.05) are one value.
TIE_DECIMALS = 12


def equal_count_edges(margin, bins: int) -> np.ndarray:
    """Bin edges (B + 1,) for ``bins`` bins of about equal count over ``margin`` (N,). A value held by
    at least half a bin's share of the samples (a point mass: e.g. the distribution's tipping target)
    gets a bin of its own, [a, nextafter(a)); the other values share the remaining bins by quantiles."""
    m = np.round(np.asarray(margin, float), TIE_DECIMALS)
    if not m.size:
        return np.array([0.0, 1.0])
    vals, counts = np.unique(m, return_counts=True)
    atoms = vals[counts >= max(m.size / bins / 2.0, 2)]
    rest = m[~np.isin(m, atoms)]
    n_rest = max(bins - atoms.size, 1)
    edges = [m.min(), m.max()]
    if rest.size:
        edges += list(np.quantile(rest, np.linspace(0, 1, n_rest + 1)))
    for a in atoms:
        edges += [a, np.nextafter(a, np.inf)]
    edges = np.unique(edges)
    return edges if edges.size >= 2 else np.array([edges[0], np.nextafter(edges[0], np.inf)])


def calibration(margin, event, bins: int = 8, confidence: float = 0.95, edges=None) -> Calibration:
    """Calibration curve of binary ``event`` (N,) against predicted ``margin`` (N,): ``bins`` bins of
    about equal count (``equal_count_edges``), or the given ``edges``; empty bins are dropped. A bin
    holds lo <= margin < hi (the last one also its upper edge)."""
    m, e = np.round(np.asarray(margin, float), TIE_DECIMALS), np.asarray(event, bool)
    edges = equal_count_edges(m, bins) if edges is None else np.asarray(edges, float)
    idx = np.clip(np.searchsorted(edges, m, side="right") - 1, 0, edges.size - 2)
    B = edges.size - 1
    n = np.bincount(idx, minlength=B)
    k = np.bincount(idx, weights=e, minlength=B).astype(int)
    s = np.bincount(idx, weights=m, minlength=B)
    keep = n > 0
    lo, hi = clopper_pearson(k[keep], n[keep], confidence)
    ed = np.concatenate([edges[:-1][keep], [edges[1:][keep][-1]]]) if keep.any() else edges
    return Calibration(ed, s[keep] / n[keep], n[keep], k[keep], k[keep] / n[keep], lo, hi, confidence)


def monotone_within_band(cal: Calibration) -> bool:
    """True when a non-increasing curve (event rate falling with margin) fits in every bin's band:
    no bin's lower bound exceeds an earlier (lower margin) bin's upper bound."""
    return all(cal.lo[j] <= cal.hi[: j + 1].min() + 1e-12 for j in range(len(cal.n)))


def margin_for_risk(margin, event, risk: float = 0.01, confidence: float = 0.95) -> dict:
    """The smallest predicted margin m such that among the cases with margin >= m the one-sided upper
    Clopper-Pearson bound of the event rate is <= ``risk`` (module doc); with the tail's n, k, bound.
    ``margin`` None when no threshold shows the risk."""
    m, e = np.asarray(margin, float), np.asarray(event, bool)
    order = np.argsort(m, kind="stable")
    m, e = m[order], e[order]
    n_tail = m.size - np.arange(m.size)                   # cases with margin >= m[i]
    k_tail = np.cumsum(e[::-1])[::-1]
    first = np.r_[True, m[1:] != m[:-1]]                  # thresholds at distinct margins only
    ub = upper_bound(k_tail, n_tail, confidence)
    ok = np.flatnonzero(first & (ub <= risk))
    need = math.ceil(math.log(1 - confidence) / math.log(1 - risk)) if 0 < risk < 1 else None
    if ok.size == 0:
        return {"risk": risk, "confidence": confidence, "margin": None, "n": 0, "k": 0, "upper": None,
                "n_needed_zero_events": need}
    i = int(ok[0])
    return {"risk": risk, "confidence": confidence, "margin": float(m[i]), "n": int(n_tail[i]), "k": int(k_tail[i]),
            "upper": float(ub[i]), "n_needed_zero_events": need}


# --------------------------------------------------------------------------- the study
