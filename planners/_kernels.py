"""Compiled inner loops (numba) of the planner.

Each kernel computes exactly what a documented numpy function defines, without
the large temporaries; ``tests/planners/test_planner_kernels.py`` compares them:

* ``fold_lines``      = ``planners.maps.lines_reference`` (fold half-spaces into
  margin lines in x, the feasible interval, the exact two-stage pruning);
* ``segment_pass``    = ``planners.timesets.segment_values_reference`` (stage
  values from the lines, the speed-bounded window max, one pass per segment time);
* ``evaluate_lines``  = ``planners.maps.MarginLines.evaluate_reference`` (margins of given
  points at given times from their lines);
* ``window_max_rows`` = ``planners.dp.window_max`` (van Herk / Gil-Werman, O(N) per row);
* ``pair_max``        = ``max_r (V1[i, r] + U2[j, r])`` over all (i, j).

Floating point: every kernel performs the same IEEE operations in the same order
as its numpy reference (sums of three terms left to right, no fused multiply-add:
numba does not contract without fastmath), and min / max are exact, so the
results are bit-identical.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _t_of_x(x, power):  # pragma: no cover - compiled
    """Segment time T (s) of x = T^-power (power 1 or 2)."""
    return 1.0 / math.sqrt(x) if power == 2 else 1.0 / x


@numba.njit(cache=True, inline="always")
def _x_of_t(T, power):  # pragma: no cover - compiled
    return 1.0 / (T * T) if power == 2 else 1.0 / T


@numba.njit(cache=True)
def fold_lines(normals, offsets, ok, c, e, box, xr0, xr1, power, pieces, rtol):  # pragma: no cover - compiled
    """Margin lines per configuration; see ``planners.maps.lines_reference``.

    normals (C, L, 3), offsets (C, L) (+inf = unused slot), ok (C,) bool (status OK),
    c, e (C, 3) the affine required set w = c + e x, box (3,) half-widths,
    [xr0, xr1] the x range of the time grid, power 1 or 2, pieces and rtol the
    pruning parameters. Returns a (C, L), b (C, L) (kept lines first, padding
    +inf / 0), count (C,) kept lines, x_lo (C,), x_hi (C,).
    """
    C, L, _ = normals.shape
    a_out = np.full((C, L), np.inf)
    b_out = np.zeros((C, L))
    count = np.zeros(C, np.int64)
    x_lo_out = np.empty(C)
    x_hi_out = np.empty(C)
    la = np.empty(L)
    lb = np.empty(L)
    f = np.empty((pieces + 1, L))
    edges = np.empty(pieces + 1)
    s1 = np.empty(L, np.int64)
    for n in range(C):
        nl = 0
        x_lo, x_hi = -np.inf, np.inf
        bad = not ok[n]
        for l in range(L):
            o = offsets[n, l]
            if not np.isfinite(o):
                continue
            n0, n1, n2 = normals[n, l, 0], normals[n, l, 1], normals[n, l, 2]
            a = (o - (abs(n0) * box[0] + abs(n1) * box[1] + abs(n2) * box[2])
                 - (n0 * c[n, 0] + n1 * c[n, 1] + n2 * c[n, 2]))
            b = n0 * e[n, 0] + n1 * e[n, 1] + n2 * e[n, 2]
            la[nl], lb[nl] = a, b
            nl += 1
            if b > 0:
                x_hi = min(x_hi, a / b)
            elif b < 0:
                x_lo = max(x_lo, a / b)
            elif a < 0:
                bad = True
        if bad:
            x_lo, x_hi = np.inf, -np.inf
        u0, u1 = max(xr0, x_lo), min(xr1, x_hi)
        if u0 > u1:
            x_lo_out[n], x_hi_out[n] = np.inf, -np.inf
            continue
        x_lo_out[n], x_hi_out[n] = x_lo, x_hi
        # Stage 1: piecewise bound on the envelope (pieces uniform in T between the clipped ends).
        T0 = _t_of_x(u1, power)
        T1 = _t_of_x(u0 if u0 > 0 else 1e-300, power)
        if xr0 > 0:
            T1 = min(T1, _t_of_x(xr0, power))
        for i in range(1, pieces):
            edges[i] = _x_of_t(T0 + (T1 - T0) * (i / pieces), power)
        edges[0], edges[pieces] = u1, u0
        for i in range(pieces + 1):
            for l in range(nl):
                f[i, l] = la[l] - lb[l] * edges[i]
        n1s = 0
        for l in range(nl):
            s1[l] = 0
        for p in range(pieces):
            U = np.inf
            for l in range(nl):
                U = min(U, max(f[p + 1, l], f[p, l]))
            thr = U + rtol * (abs(U) + 1.0)
            for l in range(nl):
                if min(f[p + 1, l], f[p, l]) <= thr:
                    s1[l] = 1
        for l in range(nl):
            if s1[l]:
                la[n1s], lb[n1s] = la[l], lb[l]
                n1s += 1
        # Stage 2: exact envelope test on the survivors.
        cnt = 0
        for l in range(n1s):
            lo, hi = -np.inf, np.inf
            never = False
            for m in range(n1s):
                da = la[l] - la[m]
                db = lb[l] - lb[m]
                d = da - rtol * (abs(la[l]) + abs(la[m]) + 1.0)
                if db > 0:
                    lo = max(lo, d / db)
                elif db < 0:
                    hi = min(hi, d / db)
                elif d > 0:
                    never = True
            if not never and max(lo, u0) <= min(hi, u1):
                a_out[n, cnt], b_out[n, cnt] = la[l], lb[l]
                cnt += 1
        count[n] = cnt
    return a_out, b_out, count, x_lo_out, x_hi_out


@numba.njit(cache=True)
def _window_max_row(src, w, out, buf_g, buf_h, buf_p):  # pragma: no cover - compiled
    """out[i] = max src[max(0, i - w) : i + w + 1] (exact; van Herk / Gil-Werman, O(N)).

    Buffers of at least N + 4 w + 2 floats each."""
    N = src.shape[0]
    if w <= 2:                                     # direct: at most 5 values
        for i in range(N):
            m = src[i]
            for d in range(1, w + 1):
                if i - d >= 0:
                    m = max(m, src[i - d])
                if i + d < N:
                    m = max(m, src[i + d])
            out[i] = m
        return
    s = 2 * w + 1
    M = ((N + 2 * w + s - 1) // s) * s             # padded length, whole blocks
    for j in range(w):                             # p[j] = src[j - w] inside, -inf in the padding
        buf_p[j] = -np.inf
    for j in range(N):
        buf_p[w + j] = src[j]
    for j in range(w + N, M):
        buf_p[j] = -np.inf
    for b0 in range(0, M, s):                      # prefix max (g) and suffix max (h) per block
        m = buf_p[b0]
        buf_g[b0] = m
        for j in range(b0 + 1, b0 + s):
            m = max(m, buf_p[j])
            buf_g[j] = m
        m = buf_p[b0 + s - 1]
        buf_h[b0 + s - 1] = m
        for j in range(b0 + s - 2, b0 - 1, -1):
            m = max(m, buf_p[j])
            buf_h[j] = m
    for i in range(N):                             # window p[i .. i + 2w] spans two blocks at most
        out[i] = max(buf_h[i], buf_g[i + s - 1])


@numba.njit(cache=True)
def window_max_rows(V, w):  # pragma: no cover - compiled
    """``planners.dp.window_max``: out[r, i] = max V[r, i - w_r : i + w_r + 1] (clipped)."""
    R, N = V.shape
    out = np.empty_like(V)
    wm = 0
    for r in range(R):
        wm = max(wm, min(w[r], N))
    buf_g = np.empty(N + 4 * wm + 2)
    buf_h = np.empty(N + 4 * wm + 2)
    buf_p = np.empty(N + 4 * wm + 2)
    for r in range(R):
        _window_max_row(V[r], min(w[r], N), out[r], buf_g, buf_h, buf_p)
    return out


@numba.njit(cache=True)
def segment_pass(a_mu, b_mu, lo_mu, hi_mu, nl_mu, a_nu, b_nu, lo_nu, hi_nu, nl_nu, n_comp, weight,
                 order, x_mu, x_nu, w, start):  # pragma: no cover - compiled
    """``planners.timesets.segment_values_reference``, one row per segment time.

    Lines (K, N, L), intervals (K, N), line counts nl (K,), computed cells n_comp (K,),
    stage weights (K,); order (n,) the points in pass order; x_mu, x_nu (R,) the time
    variables per row; w (n, R) int the window into order[i] (row 0 unused); start:
    the first point allows cell 0 only. Returns V (R, N).

    Cells whose incoming window max is -inf stay -inf without evaluating their lines
    (the stage value there is finite or -inf, never +inf, so the sum is -inf anyway);
    a margin is -inf outside its interval whatever the lines give, so the interval is
    tested first. The loop runs cell by cell over all rows (a cell's lines stay in cache).
    """
    R = x_mu.shape[0]
    N = a_mu.shape[1]
    V = np.full((R, N), -np.inf)
    W = np.empty((R, N))
    wm = 0
    for i in range(w.shape[0]):
        for r in range(R):
            wm = max(wm, min(w[i, r], N))
    buf_g = np.empty(N + 4 * wm + 2)
    buf_h = np.empty(N + 4 * wm + 2)
    buf_p = np.empty(N + 4 * wm + 2)
    for i in range(order.shape[0]):
        k = order[i]
        nc = n_comp[k]
        if i == 0:
            W[:, :] = 0.0
            if start:
                nc = min(nc, 1)
        else:
            for r in range(R):
                _window_max_row(V[r], min(w[i, r], N), W[r], buf_g, buf_h, buf_p)
        nm, nn, wk = nl_mu[k], nl_nu[k], weight[k]
        for j in range(N):
            if j >= nc:
                for r in range(R):
                    V[r, j] = -np.inf
                continue
            lm, hm, ln, hn = lo_mu[k, j], hi_mu[k, j], lo_nu[k, j], hi_nu[k, j]
            for r in range(R):
                v = -np.inf
                x = x_mu[r]
                if W[r, j] > -np.inf and x >= lm and x <= hm:
                    m = np.inf
                    for l in range(nm):
                        m = min(m, a_mu[k, j, l] - b_mu[k, j, l] * x)
                    y = x_nu[r]
                    if m >= 0 and y >= ln and y <= hn:
                        q = np.inf
                        for l in range(nn):
                            q = min(q, a_nu[k, j, l] - b_nu[k, j, l] * y)
                        if q >= 0:
                            v = wk * m if i == 0 else wk * m + W[r, j]
                V[r, j] = v
    return V


@numba.njit(cache=True)
def pair_max(V1, U2):  # pragma: no cover - compiled
    """out[i, j] = max_r (V1[i, r] + U2[j, r]) for V1 (n1, N), U2 (n2, N)."""
    n1, N = V1.shape
    n2 = U2.shape[0]
    out = np.empty((n1, n2))
    for i in range(n1):
        for j in range(n2):
            best = -np.inf
            for r in range(N):
                best = max(best, V1[i, r] + U2[j, r])
            out[i, j] = best
    return out


@numba.njit(cache=True)
def evaluate_lines(a, b, lo, hi, nl, k, x, n_cols):  # pragma: no cover - compiled
    """``MarginLines.evaluate_reference``: out[t, i, j] = min_l (a - b x_t) at cell (k_i, j) if
    x_t in [lo, hi] and the minimum is >= 0, else -inf; cells j >= n_cols are -inf.

    a, b (K, N, L), lo, hi (K, N), nl (K,) lines in use per point, k (n,), x (m,).
    """
    m_, n = x.shape[0], k.shape[0]
    N = a.shape[1]
    out = np.full((m_, n, N), -np.inf)
    for i in range(n):
        kk = k[i]
        for j in range(n_cols):
            for t in range(m_):
                xt = x[t]
                q = np.inf
                for l in range(nl[kk]):
                    q = min(q, a[kk, j, l] - b[kk, j, l] * xt)
                if xt >= lo[kk, j] and xt <= hi[kk, j] and q >= 0:
                    out[t, i, j] = q
    return out
