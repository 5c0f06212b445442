"""Compiled loops of the two-active-base DP (``planners.two_bases``).

Values live on the (rho_1, rho_2) grid of one path point, V [N1, N2]; -inf marks a forbidden
cell. The speed bounds |d rho_j| <= w_j cells are independent per base, so the set a cell can be
reached from is a rectangle and its window maximum is separable: a 1-D sliding maximum along
rho_2 (half-width w2), then one along rho_1 (half-width w1) of that. Each 1-D pass is the naive
O(N w) scan: the windows are a few dozen cells on the coarse grids this planner runs on, and the
scan is the obvious definition (``window_max_2d_reference`` in numpy checks it).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def window_max_2d(V, w1, w2, out, tmp):  # pragma: no cover - compiled
    """out[i, c] = max V[i - w1 : i + w1 + 1, c - w2 : c + w2 + 1] (clipped); tmp: scratch (N1, N2)."""
    N1, N2 = V.shape
    for i in range(N1):
        for c in range(N2):
            lo, hi = max(0, c - w2), min(N2, c + w2 + 1)
            m = -np.inf
            for x in range(lo, hi):
                if V[i, x] > m:
                    m = V[i, x]
            tmp[i, c] = m
    for c in range(N2):
        for i in range(N1):
            lo, hi = max(0, i - w1), min(N1, i + w1 + 1)
            m = -np.inf
            for x in range(lo, hi):
                if tmp[x, c] > m:
                    m = tmp[x, c]
            out[i, c] = m


@numba.njit(cache=True)
def forward_2d(g, w1, w2, s1, s2):  # pragma: no cover - compiled
    """Value at the last point [R, N1, N2] of R problems g [R, n, N1, N2] (stage values, -inf
    forbidden), windows w1, w2 [R, n] into each point (column 0 unused): V_0 = g_0 restricted to
    the start cell (s1, s2) (s1 < 0: free start), V_k = g_k + windowmax(V_{k-1}, w_k)."""
    R, n, N1, N2 = g.shape
    out = np.empty((R, N1, N2))
    V = np.empty((N1, N2))
    W = np.empty((N1, N2))
    tmp = np.empty((N1, N2))
    for r in range(R):
        for i in range(N1):
            for c in range(N2):
                if s1 < 0 or (i == s1 and c == s2):
                    V[i, c] = g[r, 0, i, c]
                else:
                    V[i, c] = -np.inf
        for k in range(1, n):
            window_max_2d(V, w1[r, k], w2[r, k], W, tmp)
            for i in range(N1):
                for c in range(N2):
                    V[i, c] = g[r, k, i, c] + W[i, c]
        out[r] = V
    return out


@numba.njit(cache=True)
def backward_2d(g, w1, w2):  # pragma: no cover - compiled
    """Value at the first point [R, N1, N2] of free-end problems: U_{n-1} = g_{n-1},
    U_k = g_k + windowmax(U_{k+1}, w_{k+1}) (windows as in ``forward_2d``)."""
    R, n, N1, N2 = g.shape
    out = np.empty((R, N1, N2))
    U = np.empty((N1, N2))
    W = np.empty((N1, N2))
    tmp = np.empty((N1, N2))
    for r in range(R):
        U[:, :] = g[r, n - 1]
        for k in range(n - 2, -1, -1):
            window_max_2d(U, w1[r, k + 1], w2[r, k + 1], W, tmp)
            for i in range(N1):
                for c in range(N2):
                    U[i, c] = g[r, k, i, c] + W[i, c]
        out[r] = U
    return out


@numba.njit(cache=True)
def value_table(g, w1, w2, s1, s2):  # pragma: no cover - compiled
    """Every V_k [K, N1, N2] of one problem g [K, N1, N2], windows w1, w2 [K] (``forward_2d``)."""
    K, N1, N2 = g.shape
    V = np.empty((K, N1, N2))
    W = np.empty((N1, N2))
    tmp = np.empty((N1, N2))
    for i in range(N1):
        for c in range(N2):
            V[0, i, c] = g[0, i, c] if (s1 < 0 or (i == s1 and c == s2)) else -np.inf
    for k in range(1, K):
        window_max_2d(V[k - 1], w1[k], w2[k], W, tmp)
        for i in range(N1):
            for c in range(N2):
                V[k, i, c] = g[k, i, c] + W[i, c]
    return V


@numba.njit(cache=True)
def pair_max(V1, U2):  # pragma: no cover - compiled
    """f[i, j] = max_c V1[i, c] + U2[j, c] over flattened cells c (V1 [n1, C], U2 [n2, C])."""
    n1, C = V1.shape
    n2 = U2.shape[0]
    f = np.full((n1, n2), -np.inf)
    for i in range(n1):
        for j in range(n2):
            m = -np.inf
            for c in range(C):
                x = V1[i, c] + U2[j, c]
                if x > m:
                    m = x
            f[i, j] = m
    return f


def window_max_2d_reference(V: np.ndarray, w1: int, w2: int) -> np.ndarray:
    """``window_max_2d`` in numpy (the definition: max over the clipped rectangle)."""
    N1, N2 = V.shape
    out = np.empty_like(V)
    for i in range(N1):
        for c in range(N2):
            out[i, c] = V[max(0, i - w1): i + w1 + 1, max(0, c - w2): c + w2 + 1].max()
    return out
