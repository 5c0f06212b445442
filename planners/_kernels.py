"""Compiled inner loops (numba) of the planner.

Each kernel computes exactly what a documented numpy function defines, without
the large temporaries; ``tests/planners/test_planner_kernels.py`` compares them:

* ``fold_lines``      = ``planners.maps.lines_reference`` (fold half-spaces into
  margin lines in x, the feasible interval, the exact two-stage pruning); its per-configuration
  parts ``add_line`` and ``prune_row`` are shared with ``planners._fused_kernels``;
* ``segment_pass``    = ``planners.timesets.segment_values_reference`` (stage
  values from the lines, the speed-bounded window max, one pass per segment time);
* ``segment_pass_live`` = ``segment_pass`` on each row's live (finite) cell range only, rows over
  threads (work grows with the reachable cells, not with every cell at every time);
* ``pair_max_live``   = ``pair_max`` over the overlap of the rows' finite ranges;
* ``evaluate_lines``  = ``planners.maps.MarginLines.evaluate_reference`` (margins of given
  points at given times from their lines);
* ``window_max_rows`` = ``planners.dp.window_max`` (van Herk / Gil-Werman, O(N) per row);
* ``pair_max``        = ``max_r (V1[i, r] + U2[j, r])`` over all (i, j);
* ``accel_segment_pass`` = ``planners.accel.segment_values_accel_reference`` (the
  acceleration-bounded pass over (cell, speed level) states, rows in parallel; tested in
  ``tests/planners/test_accel_bound.py``);
* ``accel_path``      = the same recursion over one full path with back-pointers (its value
  equals a brute-force enumeration, same test file).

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
    la, lb, f, edges, s1 = fold_scratch(L, pieces)
    for n in range(C):
        count[n], x_lo_out[n], x_hi_out[n] = fold_row(normals[n], offsets[n], ok[n], c[n], e[n], box, xr0, xr1,
                                                      power, pieces, rtol, la, lb, f, edges, s1, a_out[n], b_out[n])
    return a_out, b_out, count, x_lo_out, x_hi_out


@numba.njit(cache=True)
def fold_scratch(L, pieces):  # pragma: no cover - compiled
    """Scratch arrays of ``fold_row`` for L half-space slots."""
    return np.empty(L), np.empty(L), np.empty((pieces + 1, L)), np.empty(pieces + 1), np.empty(L, np.int64)


@numba.njit(cache=True)
def fold_row(normals, offsets, ok, c, e, box, xr0, xr1, power, pieces, rtol, la, lb, f, edges, s1,
             a_out, b_out):  # pragma: no cover - compiled
    """One configuration of ``fold_lines``: half-spaces normals (L, 3), offsets (L,), ok, c, e (3,);
    scratch from ``fold_scratch``; writes the kept lines to a_out, b_out (L,) (left as the caller
    set them beyond the count). Returns (count, x_lo, x_hi)."""
    L = offsets.shape[0]
    nl = 0
    x_lo, x_hi = -np.inf, np.inf
    bad = not ok
    for l in range(L):
        o = offsets[l]
        if not np.isfinite(o):
            continue
        nl, x_lo, x_hi, bad = add_line(o, normals[l, 0], normals[l, 1], normals[l, 2], c, e, box, la, lb, nl,
                                       x_lo, x_hi, bad)
    return prune_row(la, lb, nl, x_lo, x_hi, bad, xr0, xr1, power, pieces, rtol, f, edges, s1, a_out, b_out)


@numba.njit(cache=True, inline="always")
def add_line(o, n0, n1, n2, c, e, box, la, lb, nl, x_lo, x_hi, bad):  # pragma: no cover - compiled
    """Fold half-space (n, o) into line nl: a = o - |n| . box - n . c, b = n . e (three-term sums left
    to right), and narrow the feasible interval. Returns (nl + 1, x_lo, x_hi, bad). Shared by
    ``fold_row`` and the fused map kernel (``planners._fused_kernels``): the same operations."""
    a = (o - (abs(n0) * box[0] + abs(n1) * box[1] + abs(n2) * box[2])
         - (n0 * c[0] + n1 * c[1] + n2 * c[2]))
    b = n0 * e[0] + n1 * e[1] + n2 * e[2]
    la[nl], lb[nl] = a, b
    if b > 0:
        x_hi = min(x_hi, a / b)
    elif b < 0:
        x_lo = max(x_lo, a / b)
    elif a < 0:
        bad = True
    return nl + 1, x_lo, x_hi, bad


@numba.njit(cache=True)
def prune_row(la, lb, nl, x_lo, x_hi, bad, xr0, xr1, power, pieces, rtol, f, edges, s1,
              a_out, b_out):  # pragma: no cover - compiled
    """The two pruning stages of ``fold_lines`` on lines la, lb [:nl] with feasible interval
    [x_lo, x_hi] (bad: empty); writes the kept lines to a_out, b_out. Returns (count, x_lo, x_hi)
    (inf, -inf when empty on the grid's range)."""
    if bad:
        x_lo, x_hi = np.inf, -np.inf
    u0, u1 = max(xr0, x_lo), min(xr1, x_hi)
    if u0 > u1:
        return 0, np.inf, -np.inf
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
            a_out[cnt], b_out[cnt] = la[l], lb[l]
            cnt += 1
    return cnt, x_lo, x_hi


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
            for r in range(R):
                v = -np.inf
                if W[r, j] > -np.inf:
                    m = _stage_margin(a_mu, b_mu, lo_mu, hi_mu, nm, a_nu, b_nu, lo_nu, hi_nu, nn, k, j, x_mu[r], x_nu[r])
                    if m > -np.inf:
                        v = wk * m if i == 0 else wk * m + W[r, j]
                V[r, j] = v
    return V


@numba.njit(cache=True)
def _segment_rows(rows, a_mu, b_mu, lo_mu, hi_mu, nl_mu, a_nu, b_nu, lo_nu, hi_nu, nl_nu, n_comp, weight,
                  order, x_mu, x_nu, w, start, need_lo, need_hi, V):  # pragma: no cover - compiled
    """``segment_pass`` for the rows ``rows`` of V (R, N), which enters all -inf, over live ranges.

    Each row keeps the range [lo, hi] of its finite values (outside it V is -inf); the next point
    can be finite only on [lo - w, hi + w] clipped to the computed cells, so the window max and the
    stage values are taken there only (the window max of the clipped piece is the whole row's:
    the cells left out are -inf), and a row with no finite value is done (stage values are never
    +inf). Only cells that can still reach [need_lo, need_hi] at the last point are computed (a
    cell at point i reaches at most the sum of the later windows away), so V is exact there and
    -inf or exact elsewhere. Same operations as ``segment_pass`` on every cell it computes.
    """
    nr = rows.shape[0]
    N = a_mu.shape[1]
    W = np.empty((nr, N))
    lo = np.zeros(nr, np.int64)
    hi = np.full(nr, -1, np.int64)
    c0 = np.zeros(nr, np.int64)                  # cells [c0, c1) computed at this point
    c1 = np.zeros(nr, np.int64)
    reach = np.zeros(nr, np.int64)               # sum of the windows into the points after this one
    for q in range(nr):
        for i in range(1, w.shape[0]):
            reach[q] += min(w[i, rows[q]], N)
    wm = 0
    for i in range(w.shape[0]):
        for q in range(nr):
            wm = max(wm, min(w[i, rows[q]], N))
    buf_g = np.empty(N + 4 * wm + 2)
    buf_h = np.empty(N + 4 * wm + 2)
    buf_p = np.empty(N + 4 * wm + 2)
    for i in range(order.shape[0]):
        k = order[i]
        nc = n_comp[k]
        jmin, jmax = N, 0
        for q in range(nr):
            r = rows[q]
            if i == 0:
                a, b = 0, min(nc, 1) if start else nc
                for j in range(a, b):
                    W[q, j] = 0.0
            elif lo[q] > hi[q]:
                a, b = 0, 0                      # no finite value left: the row stays -inf
            else:
                ww = min(w[i, r], N)
                reach[q] -= ww
                a, b = max(0, lo[q] - ww), min(N, hi[q] + ww + 1)
                _window_max_row(V[r, a:b], ww, W[q, a:b], buf_g, buf_h, buf_p)
                b = min(b, nc)
            a, b = max(a, need_lo - reach[q]), min(b, need_hi + reach[q] + 1)
            for j in range(lo[q], hi[q] + 1):
                if j < a or j >= b:
                    V[r, j] = -np.inf            # live cells left out of this point's range
            a = min(a, b)
            c0[q], c1[q] = a, b
            lo[q], hi[q] = N, -1
            if a < b:
                jmin, jmax = min(jmin, a), max(jmax, b)
        nm, nn, wk = nl_mu[k], nl_nu[k], weight[k]
        for j in range(jmin, jmax):
            for q in range(nr):
                if j < c0[q] or j >= c1[q]:
                    continue
                r = rows[q]
                v = -np.inf
                if W[q, j] > -np.inf:
                    m = _stage_margin(a_mu, b_mu, lo_mu, hi_mu, nm, a_nu, b_nu, lo_nu, hi_nu, nn, k, j, x_mu[r], x_nu[r])
                    if m > -np.inf:
                        v = wk * m if i == 0 else wk * m + W[q, j]
                V[r, j] = v
                if v > -np.inf:
                    lo[q], hi[q] = min(lo[q], j), max(hi[q], j)


@numba.njit(cache=True, parallel=True)
def segment_pass_live(a_mu, b_mu, lo_mu, hi_mu, nl_mu, a_nu, b_nu, lo_nu, hi_nu, nl_nu, n_comp, weight,
                      order, x_mu, x_nu, w, start, need_lo, need_hi, groups):  # pragma: no cover - compiled
    """``segment_pass`` over each row's live range (``_segment_rows``): bit-identical on the cells
    [need_lo, need_hi] (all cells: 0, N - 1), -inf or identical elsewhere; the rows interleaved
    over ``groups`` threads (rows die early at short times: interleaving shares them)."""
    R = x_mu.shape[0]
    N = a_mu.shape[1]
    V = np.full((R, N), -np.inf)
    G = max(1, min(groups, R))
    for g in numba.prange(G):
        rows = np.arange(g, R, G)
        _segment_rows(rows, a_mu, b_mu, lo_mu, hi_mu, nl_mu, a_nu, b_nu, lo_nu, hi_nu, nl_nu, n_comp, weight,
                      order, x_mu, x_nu, w, start, need_lo, need_hi, V)
    return V


@numba.njit(cache=True)
def _finite_range(V):  # pragma: no cover - compiled
    """First and last column (R,), (R,) of each row's finite values (lo > hi: none)."""
    R, N = V.shape
    lo = np.full(R, N, np.int64)
    hi = np.full(R, -1, np.int64)
    for i in range(R):
        for r in range(N):
            if V[i, r] > -np.inf:
                lo[i] = r
                break
        for r in range(N - 1, -1, -1):
            if V[i, r] > -np.inf:
                hi[i] = r
                break
    return lo, hi


@numba.njit(cache=True, parallel=True)
def pair_max_live(V1, U2):  # pragma: no cover - compiled
    """``pair_max`` (bit-identical) over the overlap of the rows' finite ranges: a column where
    V1[i] or U2[j] is -inf adds -inf (no +inf: values are finite or -inf). Rows in parallel."""
    n1 = V1.shape[0]
    n2 = U2.shape[0]
    lo1, hi1 = _finite_range(V1)
    lo2, hi2 = _finite_range(U2)
    out = np.full((n1, n2), -np.inf)
    for i in numba.prange(n1):
        for j in range(n2):
            best = -np.inf
            for r in range(max(lo1[i], lo2[j]), min(hi1[i], hi2[j]) + 1):
                best = max(best, V1[i, r] + U2[j, r])
            out[i, j] = best
    return out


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


# --------------------------------------------------------------------------- acceleration-bounded DP
# State (cell i, speed level j) stored in diagonal coordinates E[s + JM, j + JM], s = i + j: the
# predecessors of (i', j') are (s - j, j) on the one diagonal s = i' - j' (``planners.accel``),
# so each step reads one contiguous row of E per diagonal and takes a window max along it.


@numba.njit(cache=True)
def _accel_step(E, slo, shi, jmp, jmn, ca, gpad, cnt, ni, En, JM, P, G, H, IG, IH,
                back, boff, bslo, track):  # pragma: no cover - compiled
    """One step of the (cell, speed level) DP: E (point p-1, |j| <= jmp, live diagonals in
    [slo, shi]) -> En (point p, |j| <= jmn, jmn <= jmp + ca).

    gpad[i + JM] = stage value of cell i (-inf: forbidden or i outside [0, ni)); cnt[i] = number
    of finite stage values below cell i. Every entry (s', j'), |j'| <= jmn, of every diagonal s'
    the next step may read is written (the -inf of a dead predecessor too), so En needs no
    clearing. With ``track``, writes the predecessor level j + JM of each state to
    back[boff + (s' - bslo) J + j' + JM]. Returns the new diagonal range (lo, hi), lo > hi: none.
    The window max along a diagonal is van Herk / Gil-Werman over blocks of 2 ca + 1 (exact; the
    earliest block entry wins ties), or the whole diagonal when ca >= jmp + jmn.
    """
    J = 2 * JM + 1
    L = min(JM, jmp + ca)
    n = 2 * L + 1
    full = ca >= jmp + jmn                       # every window [j' - ca, j' + ca] holds [-jmp, jmp]
    w = ca
    sb = 2 * w + 1
    Mlen = n if full else ((n + 2 * w + sb - 1) // sb) * sb
    base = L if full else w + L                  # P index of level 0
    for q in range(Mlen):
        P[q] = -np.inf
    nlo, nhi = shi + 2 * jmn + 1, slo - 2 * jmn - 1
    # The next step reads rows s' in [slo - 2 jmn, shi + 2 jmn] at |j'| <= jmn; entry (s', j') comes
    # from diagonal s' - 2 j': visit every such diagonal (dead ones write -inf).
    lo_all = max(slo - 4 * jmn, -JM - 2 * jmn)
    hi_all = min(shi + 4 * jmn, E.shape[0] - 1 + JM)
    for s in range(lo_all, hi_all + 1):
        live = False
        mx, imx = -np.inf, 0
        if slo <= s <= shi:
            for jp in range(-jmp, jmp + 1):
                x = E[s + JM, jp + JM]
                P[base + jp] = x
                if x > mx:
                    mx, imx = x, jp
            if mx > -np.inf:
                a, b = max(s - jmn, 0), min(s + jmn, ni - 1)
                live = a <= b and cnt[b + 1] > cnt[a]
        if not live:
            for jn in range(-jmn, jmn + 1):
                r = s + 2 * jn + JM
                if 0 <= r < E.shape[0]:
                    En[r, jn + JM] = -np.inf
            continue
        nlo, nhi = min(nlo, s - 2 * jmn), max(nhi, s + 2 * jmn)
        if full:
            for jn in range(-jmn, jmn + 1):
                r = s + 2 * jn + JM
                if 0 <= r < E.shape[0]:
                    v = gpad[s + jn + JM] + mx
                    En[r, jn + JM] = v
                    # Live states only: their cells lie in the block the caller sized (reach bounds).
                    if track and v > -np.inf:
                        back[boff + (s + 2 * jn - bslo) * J + jn + JM] = imx + JM
            continue
        for b0 in range(0, Mlen, sb):            # prefix (G) and suffix (H) max per block
            m, im = P[b0], b0
            G[b0], IG[b0] = m, im
            for q in range(b0 + 1, b0 + sb):
                if P[q] > m:
                    m, im = P[q], q
                G[q], IG[q] = m, im
            m, im = P[b0 + sb - 1], b0 + sb - 1
            H[b0 + sb - 1], IH[b0 + sb - 1] = m, im
            for q in range(b0 + sb - 2, b0 - 1, -1):
                if P[q] >= m:
                    m, im = P[q], q
                H[q], IH[q] = m, im
        for jn in range(-jmn, jmn + 1):
            t = jn + L                           # window P[t .. t + 2w]
            hv, gv = H[t], G[t + sb - 1]
            r = s + 2 * jn + JM
            if 0 <= r < E.shape[0]:
                v = gpad[s + jn + JM] + (hv if hv >= gv else gv)
                En[r, jn + JM] = v
                if track and v > -np.inf:
                    q = IH[t] if hv >= gv else IG[t + sb - 1]
                    back[boff + (s + 2 * jn - bslo) * J + jn + JM] = q - base + JM
    return max(nlo, -JM), min(nhi, ni - 1 + JM)


@numba.njit(cache=True)
def _stage_row(a_mu, b_mu, lo_mu, hi_mu, nm, a_nu, b_nu, lo_nu, hi_nu, nn, k, wk, x, y, i0, i1, g, off):  # pragma: no cover
    """g[i + off] = wk mu_k(i) for i in [i0, i1] where mu >= 0 and nu >= 0, else -inf
    (``segment_pass``'s stage value, same operations)."""
    for j in range(i0, i1 + 1):
        v = -np.inf
        if x >= lo_mu[k, j] and x <= hi_mu[k, j]:
            m = np.inf
            for l in range(nm):
                m = min(m, a_mu[k, j, l] - b_mu[k, j, l] * x)
            if m >= 0 and y >= lo_nu[k, j] and y <= hi_nu[k, j]:
                q = np.inf
                for l in range(nn):
                    q = min(q, a_nu[k, j, l] - b_nu[k, j, l] * y)
                if q >= 0:
                    v = wk * m
        g[j + off] = v


@numba.njit(cache=True)
def _count_finite(gpad, JM, N, cnt):  # pragma: no cover - compiled
    c = 0
    for i in range(N):
        cnt[i] = c
        if gpad[i + JM] > -np.inf:
            c += 1
    cnt[N] = c


#: Diagonals per tile of the row-wise window max (``_accel_rows_step``): its prefix and suffix
#: buffers (rows x TILE doubles) stay in the core's cache.
ACCEL_TILE = 64


@numba.njit(cache=True, inline="always")
def _fmax(a, b):  # pragma: no cover - compiled
    return a if a > b else b                     # no NaN here: a select the compiler vectorises


@numba.njit(cache=True)
def _accel_rows_step(E, slo, shi, jmp, jmn, ca, gpad, En, JM, G, H, Mf):  # pragma: no cover - compiled
    """``_accel_step`` with the state stored by level rows, E[j + JM, s + JM] (s = i + j), so the
    window max over levels is a max of contiguous row pieces (vectorised), diagonals in tiles of
    ACCEL_TILE. gpad[i + 2 JM] = stage value of cell i (-inf outside [0, ni)). Writes every entry
    (j', s'), |j'| <= jmn, s' in the returned range. Values are those of ``_accel_step``.
    """
    S = E.shape[1]
    nlo, nhi = max(slo - 2 * jmn, -JM), min(shi + 2 * jmn, S - 1 - JM)
    for jn in range(-jmn, jmn + 1):              # entries no diagonal of [slo, shi] produces
        for s2 in range(nlo, min(slo + 2 * jn - 1, nhi) + 1):
            En[jn + JM, s2 + JM] = -np.inf
        for s2 in range(max(shi + 2 * jn + 1, nlo), nhi + 1):
            En[jn + JM, s2 + JM] = -np.inf
    full = ca >= jmp + jmn
    bl = 2 * ca + 1
    off = jmn + ca                               # padded row t = jp + off; level jn's window starts at jn + jmn
    Mlen = ((2 * jmn + bl + bl - 1) // bl) * bl
    for s0 in range(slo, shi + 1, ACCEL_TILE):
        wd = min(ACCEL_TILE, shi + 1 - s0)
        c0 = s0 + JM
        if full:
            for x in range(wd):
                Mf[x] = -np.inf
            for jp in range(-jmp, jmp + 1):
                row = E[jp + JM]
                for x in range(wd):
                    Mf[x] = _fmax(Mf[x], row[c0 + x])
            for jn in range(-jmn, jmn + 1):
                out = En[jn + JM]
                o, q = c0 + 2 * jn, s0 + jn + 2 * JM
                # Columns outside [0, S) are diagonals of cells outside the grid: dropped.
                for x in range(max(0, -o), min(wd, S - o)):
                    out[o + x] = gpad[q + x] + Mf[x]
            continue
        # van Herk over padded rows t = jp + off (rows outside [-jmp, jmp] are -inf):
        # output level jn takes rows t in [jn + jmn, jn + jmn + 2 ca], one block length.
        for t in range(Mlen):
            jp = t - off
            inside = -jmp <= jp <= jmp
            if t % bl == 0:
                for x in range(wd):
                    G[t, x] = E[jp + JM, c0 + x] if inside else -np.inf
            else:
                if inside:
                    row = E[jp + JM]
                    for x in range(wd):
                        G[t, x] = _fmax(G[t - 1, x], row[c0 + x])
                else:
                    for x in range(wd):
                        G[t, x] = G[t - 1, x]
        for t in range(Mlen - 1, -1, -1):
            jp = t - off
            inside = -jmp <= jp <= jmp
            if t % bl == bl - 1:
                for x in range(wd):
                    H[t, x] = E[jp + JM, c0 + x] if inside else -np.inf
            else:
                if inside:
                    row = E[jp + JM]
                    for x in range(wd):
                        H[t, x] = _fmax(H[t + 1, x], row[c0 + x])
                else:
                    for x in range(wd):
                        H[t, x] = H[t + 1, x]
        for jn in range(-jmn, jmn + 1):
            t0 = jn + jmn
            out = En[jn + JM]
            o, q = c0 + 2 * jn, s0 + jn + 2 * JM
            for x in range(max(0, -o), min(wd, S - o)):
                out[o + x] = gpad[q + x] + _fmax(H[t0, x], G[t0 + bl - 1, x])
    return nlo, nhi


@numba.njit(cache=True, parallel=True)
def accel_segment_pass(a_mu, b_mu, lo_mu, hi_mu, nl_mu, a_nu, b_nu, lo_nu, hi_nu, nl_nu, n_comp, weight,
                       order, x_mu, x_nu, cv, ca, start, need_lo, need_hi):  # pragma: no cover - compiled
    """``planners.accel.segment_values_accel_reference``, one row per segment time (rows in parallel).

    As ``segment_pass`` but over states (cell i, speed level j), |j| <= cv[r], |j' - j| <= ca[r],
    position step j + j' cells, at rest (j = 0) at the first and last point of ``order``; start:
    the first point allows cell 0 only. Returns V (R, N): the value at the last point, at rest,
    exact for cells in [need_lo, need_hi] (states that cannot reach them are dropped; cells
    outside are -inf or exact).
    """
    R = x_mu.shape[0]
    N = a_mu.shape[1]
    n = order.shape[0]
    out = np.full((R, N), -np.inf)
    # Work grows with the levels cv: interleave the rows so both threads get a share of each size.
    perm = np.empty(R, np.int64)
    h = (R + 1) // 2
    for i in range(R):
        perm[i] = 2 * i if i < h else 2 * (i - h) + 1
    for pi in numba.prange(R):
        r = perm[pi]
        JM = cv[r]
        J = 2 * JM + 1
        S = N + 2 * JM
        E = np.full((J, S), -np.inf)
        En = np.full((J, S), -np.inf)
        gpad = np.full(N + 4 * JM, -np.inf)
        c = ca[r]
        bl = 2 * c + 1
        Mmax = ((2 * JM + 2 * bl) // bl + 1) * bl     # >= Mlen of every step (jmn <= JM)
        G = np.empty((Mmax, ACCEL_TILE))
        H = np.empty((Mmax, ACCEL_TILE))
        Mf = np.empty(ACCEL_TILE)
        jm = np.empty(n, np.int64)
        for p in range(n):
            jm[p] = min(JM, c * p, c * (n - 1 - p))
        reach = np.zeros(n, np.int64)            # largest displacement (cells) from point p to the last
        for p in range(n - 2, -1, -1):
            reach[p] = reach[p + 1] + jm[p] + jm[p + 1]
        k = order[0]
        ni = min(n_comp[k], 1) if start else n_comp[k]
        _stage_row(a_mu, b_mu, lo_mu, hi_mu, nl_mu[k], a_nu, b_nu, lo_nu, hi_nu, nl_nu[k], k, weight[k],
                   x_mu[r], x_nu[r], 0, ni - 1, gpad, 2 * JM)
        slo, shi = N, -1
        for i in range(max(0, need_lo - reach[0]), min(ni - 1, need_hi + reach[0]) + 1):
            if gpad[i + 2 * JM] > -np.inf:
                E[JM, i + JM] = gpad[i + 2 * JM]
                slo, shi = min(slo, i), max(shi, i)
        jmp = 0
        for p in range(1, n):
            if slo > shi:
                break
            k = order[p]
            jmn = jm[p]
            ni = n_comp[k]
            # Cells read this step: i' = s + j' with s in [slo, shi], |j'| <= jmn.
            i0, i1 = max(slo - jmn, 0), min(shi + jmn, ni - 1)
            for i in range(max(slo - jmn, -2 * JM), min(shi + jmn, N - 1 + 2 * JM) + 1):
                gpad[i + 2 * JM] = -np.inf
            _stage_row(a_mu, b_mu, lo_mu, hi_mu, nl_mu[k], a_nu, b_nu, lo_nu, hi_nu, nl_nu[k], k, weight[k],
                       x_mu[r], x_nu[r], i0, i1, gpad, 2 * JM)
            slo, shi = _accel_rows_step(E, slo, shi, jmp, jmn, c, gpad, En, JM, G, H, Mf)
            E, En = En, E
            jmp = jmn
            # Exact pruning: a state at cell i can still end in [need_lo, need_hi] only if
            # need_lo - reach <= i <= need_hi + reach; its diagonal s = i + j lies within jmn of i.
            slo = max(slo, need_lo - reach[p] - jmn)
            shi = min(shi, need_hi + reach[p] + jmn)
            # Shrink to the live diagonals (dead ends of the range cost work, not results).
            while slo <= shi:
                live = False
                for jj in range(-jmn, jmn + 1):
                    if E[jj + JM, slo + JM] > -np.inf:
                        live = True
                        break
                if live:
                    break
                slo += 1
            while shi >= slo:
                live = False
                for jj in range(-jmn, jmn + 1):
                    if E[jj + JM, shi + JM] > -np.inf:
                        live = True
                        break
                if live:
                    break
                shi -= 1
        if slo <= shi and jmp == 0:
            for i in range(max(slo, 0), min(shi, N - 1) + 1):
                out[r, i] = E[JM, i + JM]
    return out


@numba.njit(cache=True)
def accel_path(g, jm, ca, rest_in, start, JM, back, boff, bslo):  # pragma: no cover - compiled
    """Best (cell, speed level) path over all K points of one problem, with back-pointers.

    g (K, N) stage values (-inf: forbidden); jm (K,) largest |level| at each point (0 at rest);
    ca (K,) largest level change into point p; rest_in (K,) the interval into p is a rest
    (junction or dwell: same cell, level 0 on both sides); start: the cell of point 0 (-1: free).
    back: predecessor levels (int buffer), point p's block at boff[p] covering diagonals from
    bslo[p] (sized by the caller from the reach bounds). Returns (value, cells (K,), levels (K,),
    dead, lo (K,), hi (K,)): value -inf and cells -1 if no path; dead the first point with no
    live state (-1 if none); [lo, hi] the cells of live states at each point (lo > hi: none).
    """
    K, N = g.shape
    J = 2 * JM + 1
    E = np.full((N + 2 * JM, J), -np.inf)
    En = np.full((N + 2 * JM, J), -np.inf)
    gpad = np.full(N + 2 * JM, -np.inf)
    cnt = np.zeros(N + 1, np.int64)
    nb = 6 * J + 8
    P, G, H = np.empty(nb), np.empty(nb), np.empty(nb)
    IG, IH = np.empty(nb, np.int64), np.empty(nb, np.int64)
    cells = np.full(K, -1, np.int64)
    levels = np.zeros(K, np.int64)
    alo, ahi = np.full(K, N, np.int64), np.full(K, -1, np.int64)
    slo, shi = N, -1
    for i in range(N):
        if (start < 0 or i == start) and g[0, i] > -np.inf:
            E[i + JM, JM] = g[0, i]
            slo, shi = min(slo, i), max(shi, i)
    alo[0], ahi[0] = slo, shi
    jmp = 0
    dead = 0 if slo > shi else -1
    for p in range(1, K):
        if slo > shi:
            if dead < 0:
                dead = p - 1
            break
        if rest_in[p]:                              # same cell, at rest: V_p(i, 0) = g_p(i) + V_{p-1}(i, 0)
            nlo, nhi = N, -1
            for i in range(max(slo, 0), min(shi, N - 1) + 1):
                v = E[i + JM, JM]
                for c in range(J):
                    En[i + JM, c] = -np.inf
                if v > -np.inf and g[p, i] > -np.inf:
                    En[i + JM, JM] = g[p, i] + v
                    back[boff[p] + (i - bslo[p]) * J + JM] = JM
                    nlo, nhi = min(nlo, i), max(nhi, i)
            slo, shi = nlo, nhi
            E, En = En, E
            jmp = 0
            alo[p], ahi[p] = slo, shi
            continue
        jmn = jm[p]
        for i in range(N):
            gpad[i + JM] = g[p, i]
        _count_finite(gpad, JM, N, cnt)
        slo, shi = _accel_step(E, slo, shi, jmp, jmn, ca[p], gpad, cnt, N, En, JM, P, G, H, IG, IH,
                               back, boff[p], bslo[p], True)
        E, En = En, E
        jmp = jmn
        nlo, nhi = N, -1
        for s in range(slo, shi + 1):               # live states and their cells i = s - j
            for j in range(-jmn, jmn + 1):
                if E[s + JM, j + JM] > -np.inf:
                    alo[p], ahi[p] = min(alo[p], s - j), max(ahi[p], s - j)
                    nlo, nhi = min(nlo, s), max(nhi, s)
        slo, shi = nlo, nhi
    if slo > shi and dead < 0:
        dead = K - 1
    if dead >= 0:
        return -np.inf, cells, levels, dead, alo, ahi
    best, bi = -np.inf, -1
    for i in range(max(slo, 0), min(shi, N - 1) + 1):
        v = E[i + JM, JM]
        if v > best:
            best, bi = v, i
    if bi < 0:
        return -np.inf, cells, levels, K - 1, alo, ahi
    i, j = bi, 0
    for p in range(K - 1, -1, -1):
        cells[p], levels[p] = i, j
        if p == 0:
            break
        s2 = i + j
        jp = back[boff[p] + (s2 - bslo[p]) * J + j + JM] - JM
        i, j = i - j - jp, jp
    return best, cells, levels, -1, alo, ahi


# --------------------------------------------------------------------------- one scheme (window DP)


@numba.njit(cache=True, inline="always")
def _margin(a, b, lo, hi, nl, k, j, x):  # pragma: no cover - compiled
    """``evaluate_lines`` at one cell (k, j) and one x: min_l (a - b x) if x in [lo, hi] and >= 0, else -inf."""
    if not (x >= lo[k, j] and x <= hi[k, j]):
        return -np.inf
    q = np.inf
    for l in range(nl):
        q = min(q, a[k, j, l] - b[k, j, l] * x)
    return q if q >= 0 else -np.inf


@numba.njit(cache=True, inline="always")
def _stage_margin(a_mu, b_mu, lo_mu, hi_mu, nm, a_nu, b_nu, lo_nu, hi_nu, nn, k, j, x, y):  # pragma: no cover
    """The stage value's margin at cell (k, j): mu at x where mu >= 0 and nu >= 0 at y, else -inf (nu
    only evaluated where mu is feasible). Every pass of the window DP evaluates its cells with it."""
    mu = _margin(a_mu, b_mu, lo_mu, hi_mu, nm, k, j, x)
    if mu > -np.inf and _margin(a_nu, b_nu, lo_nu, hi_nu, nn, k, j, y) > -np.inf:
        return mu
    return -np.inf


@numba.njit(cache=True)
def window_scheme(a_mu, b_mu, lo_mu, hi_mu, nl_mu, a_nu, b_nu, lo_nu, hi_nu, nl_nu, n_comp, x_mu, x_nu, weight, w,
                  start):  # pragma: no cover - compiled
    """``planners.dp.optimal_path`` on the stage values of ``planners.dp.solve`` (bit-identical):
    g[k, j] = weight[k] mu[k, j] where nu[k, j] >= 0, else -inf, mu and nu as ``MarginLines.evaluate``
    gives them at x_mu[k], x_nu[k] (each point's time variables); V_0 = g_0 at cell ``start`` only,
    V_k = g_k + windowmax(V_{k-1}, w[k]); the path back from the first best cell, ties in a window
    to the cell nearest the next one (the lower one of two). Returns (best, path (K,), mu, nu (K,)
    along it); best -inf (path -1, margins nan) when no scheme exists.

    The stage value is evaluated only where it can matter: with weights > 0 (the caller's check)
    g is finite or -inf, so a cell whose window max is -inf, or beyond the computed cells n_comp[k]
    (lines +inf, interval empty: g = -inf), has V = -inf whatever g is."""
    K, N = a_mu.shape[0], a_mu.shape[1]
    V = np.empty((K, N))
    path = np.full(K, -1, np.int64)
    mu_p = np.full(K, np.nan)
    nu_p = np.full(K, np.nan)
    wm = 0
    for k in range(K):
        wm = max(wm, min(w[k], N))
    buf_g = np.empty(N + 4 * wm + 2)
    buf_h = np.empty(N + 4 * wm + 2)
    buf_p = np.empty(N + 4 * wm + 2)
    for k in range(K):
        wk, xm, xn, nm, nn = weight[k], x_mu[k], x_nu[k], nl_mu[k], nl_nu[k]
        if k == 0:
            for j in range(N):
                V[0, j] = 0.0 if j == start else -np.inf
        else:
            _window_max_row(V[k - 1], min(w[k], N), V[k], buf_g, buf_h, buf_p)
        live = False
        nc = min(n_comp[k], N)
        for j in range(nc):
            if V[k, j] > -np.inf:
                mu = _stage_margin(a_mu, b_mu, lo_mu, hi_mu, nm, a_nu, b_nu, lo_nu, hi_nu, nn, k, j, xm, xn)
                g = wk * mu if mu > -np.inf else -np.inf
                V[k, j] = g if k == 0 else g + V[k, j]
                live = live or V[k, j] > -np.inf
        for j in range(nc, N):
            V[k, j] = -np.inf
        if not live:                             # no scheme reaches point k: none exists
            return -np.inf, path, mu_p, nu_p
    best, r = V[K - 1, 0], 0
    for j in range(1, N):
        if V[K - 1, j] > best:
            best, r = V[K - 1, j], j
    if not best > -np.inf or not best < np.inf:
        return -np.inf, path, mu_p, nu_p
    path[K - 1] = r
    for k in range(K - 1, 0, -1):
        r = path[k]
        lo, hi = max(0, r - w[k]), min(N, r + w[k] + 1)
        m = V[k - 1, lo]
        for j in range(lo + 1, hi):
            m = max(m, V[k - 1, j])
        c, dist = -1, N + 1
        for j in range(lo, hi):
            if V[k - 1, j] == m and abs(j - r) < dist:
                c, dist = j, abs(j - r)
        path[k - 1] = c
    for k in range(K):
        mu_p[k] = _margin(a_mu, b_mu, lo_mu, hi_mu, nl_mu[k], k, path[k], x_mu[k])
        nu_p[k] = _margin(a_nu, b_nu, lo_nu, hi_nu, nl_nu[k], k, path[k], x_nu[k])
    return best, path, mu_p, nu_p
