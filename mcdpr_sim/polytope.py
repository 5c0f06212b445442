"""Batched H-polytopes: one-variable Fourier-Motzkin projection, vertex
enumeration, facet pruning and the capacity margin (paper Eq. 23, 33).

A half-space set is ``{x : normals @ x <= offsets}`` with unit normals; unused
slots (padding) carry a zero normal and an offset of +inf, so a margin never
sees them. All functions take leading batch axes ``...``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

#: Relative tolerance for "this coefficient is zero" after row normalisation.
ZERO_TOL = 1e-12


@dataclass(frozen=True)
class HalfSpaces:
    """{x : normals x <= offsets}; normals (..., L, n) unit or 0, offsets (..., L) (+inf = unused).

    ``infeasible`` (...) flags a contradiction found while projecting (0 <= negative).
    """

    normals: np.ndarray
    offsets: np.ndarray
    infeasible: np.ndarray

    @property
    def used(self) -> np.ndarray:
        """(..., L) bool: slots that hold a real half-space."""
        return np.isfinite(self.offsets)

    def margin(self, points: np.ndarray) -> np.ndarray:
        """Min over points (..., V, n) and half-spaces of the signed distance (...).

        Positive inside. With every half-space of the set this is exact for
        points inside and a lower bound outside (see ``facet_mask`` for exact
        exterior values). A set with no half-space gives +inf.
        """
        s = self.offsets[..., None, :] - np.einsum("...ln,...vn->...vl", self.normals, points)
        return s.min(axis=(-1, -2))

    def select(self, mask: np.ndarray) -> "HalfSpaces":
        """Keep only the half-spaces where mask (..., L) is true (others become padding)."""
        return HalfSpaces(np.where(mask[..., None], self.normals, 0.0),
                          np.where(mask, self.offsets, np.inf), self.infeasible)


def normalise_rows(A: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scale rows of A x <= d to unit norm. Returns (A, d, zero) with zero (..., m)
    the rows whose normal vanishes (kept as 0 x <= d)."""
    norm = np.linalg.norm(A, axis=-1)
    zero = norm <= ZERO_TOL * np.maximum(1.0, np.abs(d))
    s = np.where(zero, 1.0, norm)
    return A / s[..., None], d / s, zero


def eliminate_scalar(A: np.ndarray, b: np.ndarray, d: np.ndarray) -> HalfSpaces:
    """Project {(x, lam) : A x + b lam <= d} onto x (Fourier-Motzkin, one variable).

    Parameters
    ----------
    A : (..., m, n), b : (..., m), d : (..., m). Rows should be pre-scaled so that
        |[A_i, b_i]| = 1 (``normalise_rows`` on the stacked row does that).

    Returns
    -------
    HalfSpaces with m + m*m slots: row i itself where b_i = 0, and for every
    pair (i, j) with b_i > 0 > b_j the combination (-b_j) row_i + b_i row_j,
    which is free of lam. Together they describe the projection exactly; many
    are redundant (see ``facet_mask``).
    """
    m = A.shape[-2]
    zero = np.abs(b) <= ZERO_TOL
    pos, neg = (b > ZERO_TOL), (b < -ZERO_TOL)
    # Pair (i, j): alpha = -b_j > 0 on row i (b_i > 0), beta = b_i > 0 on row j (b_j < 0).
    alpha = -b[..., None, :]                                  # (..., 1, m) indexed [i, j] -> -b_j
    beta = b[..., :, None]                                    # (..., m, 1) -> b_i
    N = alpha[..., None] * A[..., :, None, :] + beta[..., None] * A[..., None, :, :]   # (..., m, m, n)
    o = alpha * d[..., :, None] + beta * d[..., None, :]                              # (..., m, m)
    valid = pos[..., :, None] & neg[..., None, :]
    batch = A.shape[:-2]
    N = np.concatenate([A, N.reshape(batch + (m * m, A.shape[-1]))], axis=-2)
    o = np.concatenate([d, o.reshape(batch + (m * m,))], axis=-1)
    valid = np.concatenate([zero, valid.reshape(batch + (m * m,))], axis=-1)
    N, o, degenerate = normalise_rows(N, o)
    # A vanishing normal is the statement 0 <= o: drop it, or flag the set empty.
    infeasible = (valid & degenerate & (o < -1e-9)).any(axis=-1)
    keep = valid & ~degenerate
    return HalfSpaces(np.where(keep[..., None], N, 0.0), np.where(keep, o, np.inf), infeasible)


@lru_cache(maxsize=None)
def _combinations(m: int, k: int) -> np.ndarray:
    return np.array(list(itertools.combinations(range(m), k)), dtype=int).reshape(-1, k)


def enumerate_vertices(C: np.ndarray, d: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Vertices of {x : C x <= d} by trying every set of k tight rows (k = dim x).

    C : (..., m, k), d : (..., m). Returns candidates (..., M, k) and a mask (..., M)
    of those that are true vertices (unique solution, all rows satisfied within
    ``tol`` times the row scale). Duplicates (degenerate vertices) may appear.
    Cost grows as binomial(m, k): meant for small blocks.
    """
    m, k = C.shape[-2:]
    combos = _combinations(m, k)                               # (M, k)
    Cs = C[..., combos, :]                                     # (..., M, k, k)
    ds = d[..., combos]                                        # (..., M, k)
    det = np.linalg.det(Cs)
    scale = np.prod(np.linalg.norm(Cs, axis=-1), axis=-1)
    ok = np.abs(det) > 1e-12 * np.maximum(scale, 1e-300)
    eye = np.eye(k)
    Cs = np.where(ok[..., None, None], Cs, eye)
    x = np.linalg.solve(Cs, ds[..., None])[..., 0]
    resid = np.einsum("...mk,...Mk->...Mm", C, x) - d[..., None, :]
    row_scale = np.linalg.norm(C, axis=-1)[..., None, :] * np.maximum(1.0, np.abs(x)).max(-1, keepdims=True)
    feasible = (resid <= tol * np.maximum(row_scale, np.abs(d)[..., None, :] + 1.0)).all(-1)
    return x, ok & feasible


def facet_mask(hs: HalfSpaces, vertices: np.ndarray, vmask: np.ndarray, tol: float) -> np.ndarray:
    """Which half-spaces are facets of a full-dimensional 3-D polytope.

    A valid half-space is a facet iff its plane holds three non-collinear
    vertices of the polytope. vertices (..., V, 3) with mask (..., V); ``tol`` (...)
    is the plane-incidence tolerance in the units of x. Returns (..., L) bool.
    """
    tol = np.asarray(tol, float)[..., None]
    dist = hs.offsets[..., :, None] - np.einsum("...ln,...vn->...lv", hs.normals, vertices)
    on = (np.abs(dist) <= tol[..., None]) & vmask[..., None, :] & hs.used[..., :, None]     # (..., L, V)
    w = on.astype(float)
    cnt = w.sum(-1)
    mean = np.einsum("...lv,...vn->...ln", w, vertices) / np.maximum(cnt, 1.0)[..., None]
    dev = vertices[..., None, :, :] - mean[..., :, None, :]                       # (..., L, V, n)
    S = np.einsum("...lv,...lvi,...lvj->...lij", w, dev, dev)                     # scatter (..., L, 3, 3)
    # Second invariant (sum of principal 2x2 minors) ~ lambda1 lambda2 on a plane:
    # zero iff the on-plane vertices are collinear.
    e2 = (S[..., 0, 0] * S[..., 1, 1] - S[..., 0, 1] ** 2 + S[..., 0, 0] * S[..., 2, 2] - S[..., 0, 2] ** 2
          + S[..., 1, 1] * S[..., 2, 2] - S[..., 1, 2] ** 2)
    tr = S[..., 0, 0] + S[..., 1, 1] + S[..., 2, 2]
    return (cnt >= 3) & (e2 > (10 * tol) ** 2 * np.maximum(tr, tol ** 2))


def is_flat(vertices: np.ndarray, vmask: np.ndarray, tol: float) -> np.ndarray:
    """(...) bool: the masked points (..., V, 3) span less than 3 dimensions (within tol)."""
    w = vmask.astype(float)
    cnt = w.sum(-1)
    mean = np.einsum("...v,...vn->...n", w, vertices) / np.maximum(cnt, 1.0)[..., None]
    dev = (vertices - mean[..., None, :]) * np.sqrt(w)[..., None]
    sv = np.linalg.svd(dev, compute_uv=False)                                     # (..., 3)
    return (cnt < 4) | (sv[..., -1] <= 10 * tol * np.sqrt(np.maximum(cnt, 1.0)))
