"""Compiled inner loops (numba) of the fast AWS method.

Each kernel computes exactly what a vectorised function in ``polytope.py`` /
``aws.py`` defines, without the temporaries; tests compare them.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .polytope import DEGENERATE_NORMAL, ZERO_TOL


@numba.njit(cache=True, fastmath=False)
def fm_margin(A, b, d, rws, allowed, q0):  # pragma: no cover - compiled
    """Min signed distance of RWS vertices to all Fourier-Motzkin half-spaces.

    A (B, m, 3), b (B, m), d (B, m): rows A w + b lam <= d; rws (B, V, 3);
    allowed (npos, m - q0) bool: pair (a, q0 + c) is a candidate. Same half-spaces
    as ``eliminate_scalar(A, b, d, pairs)``: a vanishing normal with a negative
    offset (empty set) gives -inf. Returns (B,).
    """
    B, m, _ = A.shape
    V = rws.shape[1]
    npos = allowed.shape[0]
    out = np.empty(B)
    for n in range(B):
        best = np.inf
        for a in range(m):                       # rows free of lam pass through
            if abs(b[n, a]) <= ZERO_TOL:
                nrm = math.sqrt(A[n, a, 0] ** 2 + A[n, a, 1] ** 2 + A[n, a, 2] ** 2)
                if nrm <= DEGENERATE_NORMAL:
                    if d[n, a] < -ZERO_TOL:
                        best = -np.inf
                    continue
                for v in range(V):
                    s = (d[n, a] - A[n, a, 0] * rws[n, v, 0] - A[n, a, 1] * rws[n, v, 1]
                         - A[n, a, 2] * rws[n, v, 2]) / nrm
                    best = min(best, s)
        for a in range(npos):
            bi = b[n, a]
            if bi <= ZERO_TOL:
                continue
            for c in range(m - q0):
                j = q0 + c
                bj = b[n, j]
                if not allowed[a, c] or bj >= -ZERO_TOL:
                    continue
                x0, x1, x2 = -bj * A[n, a, 0], -bj * A[n, a, 1], -bj * A[n, a, 2]
                y0, y1, y2 = bi * A[n, j, 0], bi * A[n, j, 1], bi * A[n, j, 2]
                n0, n1, n2 = x0 + y0, x1 + y1, x2 + y2
                nrm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
                scale = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2 + y0 * y0 + y1 * y1 + y2 * y2)
                o = -bj * d[n, a] + bi * d[n, j]
                if nrm <= DEGENERATE_NORMAL * scale:
                    if o < -ZERO_TOL:
                        best = -np.inf
                    continue
                for v in range(V):
                    s = (o - n0 * rws[n, v, 0] - n1 * rws[n, v, 1] - n2 * rws[n, v, 2]) / nrm
                    best = min(best, s)
        out[n] = best
    return out
