"""Compiled exact tension distribution for any number of cables (numba): the QP of
``tension`` (min |tau - tau_ref|^2, W tau = w, C tau <= d) by enumeration of active sets in
the kernel of W.

With W = U S V^T (rank 3), every solution is tau = tau0 + N lam, tau0 = W^+ w, N (q, r) an
orthonormal basis of ker W (r = q - 3). Because tau0 is orthogonal to ker W, the objective
is |lam - lam*|^2 + const with lam* = N^T (tau_ref - tau0): the distribution is the Euclidean
projection of lam* on the polytope {A lam <= b}, A = C N, b = d - C tau0, in r dimensions.

The projection is found exactly by its KKT conditions: for active sets S of 0, 1, ..., r
linearly independent rows (in that order), lam = lam* - A_S^T mu with A_S A_S^T mu = A_S lam* -
b_S; the first S with mu >= 0 whose lam meets every row is the optimum (it is unique: the
objective is strictly convex, and a KKT point of a convex problem is optimal). At most
sum_k C(m, k), k <= r, small solves: for q = 6 (r = 3) and m = 16 rows, 697, each a 3 x 3
system; an unconstrained optimum (the usual case inside the AWS) is the first one tried.
No set passing means the polytope is empty: the caller runs the infeasible fallback.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mcdpr_sim.analytic._tension_set_kernels import config_rows, n_base_rows


@numba.njit(cache=True)
def _solve_small(M, y, k):  # pragma: no cover - compiled
    """Solve M[:k, :k] x = y[:k] by Gaussian elimination with partial pivoting; (x, ok).
    ok is False for a pivot below 1e-12 of the largest diagonal entry (dependent rows)."""
    A = M[:k, :k].copy()
    x = y[:k].copy()
    scale = 0.0
    for i in range(k):
        scale = max(scale, abs(A[i, i]))
    tol = 1e-12 * max(scale, 1e-300)
    for c in range(k):
        p = c
        for r in range(c + 1, k):
            if abs(A[r, c]) > abs(A[p, c]):
                p = r
        if not abs(A[p, c]) > tol:
            return x, False
        if p != c:
            for j in range(k):
                A[c, j], A[p, j] = A[p, j], A[c, j]
            x[c], x[p] = x[p], x[c]
        for r in range(c + 1, k):
            f = A[r, c] / A[c, c]
            for j in range(c, k):
                A[r, j] -= f * A[c, j]
            x[r] -= f * x[c]
    for c in range(k - 1, -1, -1):
        acc = x[c]
        for j in range(c + 1, k):
            acc -= A[c, j] * x[j]
        x[c] = acc / A[c, c]
    return x, True


@numba.njit(cache=True)
def project(A, b, lam_star, feas_tol, out):  # pragma: no cover - compiled
    """The point of {A lam <= b} (A (m, r)) nearest lam_star (r,), written to out (r,).
    Returns False when no active set satisfies the KKT conditions (an empty polytope)."""
    m, r = A.shape
    idx = np.zeros(r + 1, np.int64)
    G = np.empty((r, r))
    y = np.empty(r)
    lam = np.empty(r)
    mu = np.zeros(r)
    for k in range(r + 1):
        # Lexicographic k-subsets idx[0] < ... < idx[k-1] of range(m).
        for i in range(k):
            idx[i] = i
        if k > m:
            break
        while True:
            ok = True
            if k > 0:
                for i in range(k):
                    ai = idx[i]
                    acc = b[ai]
                    for c in range(r):
                        acc -= A[ai, c] * lam_star[c]
                    y[i] = -acc                             # A_S lam* - b_S
                    for j in range(k):
                        aj = idx[j]
                        g = 0.0
                        for c in range(r):
                            g += A[ai, c] * A[aj, c]
                        G[i, j] = g
                mu, ok = _solve_small(G, y, k)
                if ok:
                    for i in range(k):
                        if mu[i] < -feas_tol:
                            ok = False
                            break
            if ok:
                for c in range(r):
                    acc = lam_star[c]
                    for i in range(k):
                        acc -= A[idx[i], c] * mu[i]
                    lam[c] = acc
                for i in range(m):
                    acc = 0.0
                    for c in range(r):
                        acc += A[i, c] * lam[c]
                    if acc - b[i] > feas_tol:
                        ok = False
                        break
                if ok:
                    for c in range(r):
                        out[c] = lam[c]
                    return True
            if k == 0 or not _next_subset(idx, k, m):
                break
    return False


@numba.njit(cache=True)
def _next_subset(idx, k, m):  # pragma: no cover - compiled
    """Advance idx[:k] to the next k-subset of range(m) in lexicographic order; False after the last."""
    i = k - 1
    while i >= 0 and idx[i] == m - k + i:
        i -= 1
    if i < 0:
        return False
    idx[i] += 1
    for j in range(i + 1, k):
        idx[j] = idx[j - 1] + 1
    return True


@numba.njit(cache=True)
def max_margin(A, b, cw, margin, feas_tol):  # pragma: no cover - compiled
    """max s in [0, margin] with some lam meeting A lam + s cw <= b: the LP's optimum by its
    vertices in (lam, s) (every r + 1 tight rows of the m + 2, exact); -1 if the set is empty."""
    m, r = A.shape
    n = r + 1
    M = np.empty((m + 2, n))
    e = np.empty(m + 2)
    for i in range(m):
        for c in range(r):
            M[i, c] = A[i, c]
        M[i, r] = cw[i]
        e[i] = b[i]
    for c in range(r):
        M[m, c] = 0.0
        M[m + 1, c] = 0.0
    M[m, r], e[m] = 1.0, margin
    M[m + 1, r], e[m + 1] = -1.0, 0.0
    idx = np.arange(n)
    K = np.empty((n, n))
    y = np.empty(n)
    best = -1.0
    while True:
        for i in range(n):
            for c in range(n):
                K[i, c] = M[idx[i], c]
            y[i] = e[idx[i]]
        z, ok = _solve_small(K, y, n)
        if ok and z[r] > best:
            for i in range(m + 2):
                acc = 0.0
                for c in range(n):
                    acc += M[i, c] * z[c]
                if acc - e[i] > feas_tol:
                    ok = False
                    break
            if ok:
                best = z[r]
        if not _next_subset(idx, n, m + 2):
            break
    return best


@numba.njit(cache=True)
def reduce(W, C, d, w, ref, singular_tol):  # pragma: no cover - compiled
    """tau0 (q,), N (q, r), A (m, r), b (m,), lam* (r,) of the module doc, and a singular flag
    (smallest singular value of W below singular_tol of the largest)."""
    q = W.shape[1]
    U, S, Vt = np.linalg.svd(W)
    singular = not S[2] > singular_tol * max(S[0], 1e-300)
    tau0 = np.zeros(q)
    if not singular:
        for i in range(3):
            coef = 0.0
            for a in range(3):
                coef += U[a, i] * w[a]
            coef /= S[i]
            for j in range(q):
                tau0[j] += Vt[i, j] * coef
    r = q - 3
    N = np.empty((q, r))
    for c in range(r):
        for j in range(q):
            N[j, c] = Vt[3 + c, j]
    m = C.shape[0]
    A = np.empty((m, r))
    b = np.empty(m)
    for i in range(m):
        acc = d[i]
        for j in range(q):
            acc -= C[i, j] * tau0[j]
        b[i] = acc
        for c in range(r):
            s = 0.0
            for j in range(q):
                s += C[i, j] * N[j, c]
            A[i, c] = s
    lam_star = np.empty(r)
    for c in range(r):
        s = 0.0
        for j in range(q):
            s += N[j, c] * (ref[j] - tau0[j])
        lam_star[c] = s
    return tau0, N, A, b, lam_star, singular


@numba.njit(cache=True)
def distribute_one(W, C, d, w, ref, cw, margin, singular_tol, feas_tol, margin_rtol, margin_slack,
                   tau):  # pragma: no cover - compiled
    """One distribution: writes tau (q,) and returns 0 (feasible), 1 (infeasible: tau undefined,
    the caller runs the fallback) or 2 (W singular: the caller's general path).

    cw (m,) the margin weights (``TensionProblem.margin_weight``), margin the tipping margin:
    with margin > 0 the rows are tightened to C tau <= d - s cw with s the largest value in
    [0, margin] that keeps the set non-empty (``max_margin``, exact; the full margin when s is
    within margin_rtol of it), then widened by margin_slack N when s < margin (``tension``
    module doc, "Tipping margin", as the QP path).
    """
    q = W.shape[1]
    tau0, N, A, b, lam_star, singular = reduce(W, C, d, w, ref, singular_tol)
    if singular:
        return 2
    r = q - 3
    lam = np.empty(r)
    if not project(A, b, lam_star, feas_tol, lam):
        return 1
    any_w = False
    for i in range(cw.shape[0]):
        any_w = any_w or cw[i] > 0.0
    if margin > 0.0 and any_w:
        if not project(A, b - margin * cw, lam_star, feas_tol, lam):
            s = max_margin(A, b, cw, margin, feas_tol)
            bt = b - margin * cw if s >= margin * (1.0 - margin_rtol) else b - s * cw + margin_slack
            if s <= 0.0 or not project(A, bt, lam_star, feas_tol, lam):
                project(A, b, lam_star, feas_tol, lam)
    for j in range(q):
        acc = tau0[j]
        for c in range(r):
            acc += N[j, c] * lam[c]
        tau[j] = acc
    return 0


@numba.njit(cache=True)
def distribute_config(rho, pose, accel, w, ref, exit_local, attach_local, cable_base, base_c, tau_min, tau_max,
                      tipping, margin, min_length, singular_tol, feas_tol, margin_rtol, margin_slack,
                      out):  # pragma: no cover - compiled
    """One configuration end to end (``tension.GeneralDistributor``): W and the unit base rows by
    ``config_rows`` (as ``aws.tension_set``), C = [I; -I; G], d = [tau_max; -tau_min; h], then
    ``distribute_one``. Writes out = [tau (q), W tau (3), d - C tau (m)] and returns (status,
    residual |W tau - w|, violation): status 0 feasible, 1 infeasible, 2 singular, -1 a zero-length
    cable or a non-finite input (1, 2, -1: out undefined, the caller's general path)."""
    q = exit_local.shape[0]
    fin = 0.0
    for v in (rho, pose, accel, w, ref):
        for i in range(v.shape[0]):
            fin += v[i] * 0.0
    if fin != 0.0:
        return -1, 0.0, 0.0
    t = n_base_rows(base_c, tipping)
    m = 2 * q + t
    W = np.empty((3, q))
    G = np.zeros((t, q))
    h = np.empty(t)
    ex0, ex1, u0, u1 = np.empty(q), np.empty(q), np.empty(q), np.empty(q)
    if config_rows(rho, pose, accel, exit_local, attach_local, cable_base, base_c, tipping, min_length,
                   W, G, h, ex0, ex1, u0, u1):
        return -1, 0.0, 0.0
    C = np.zeros((m, q))
    d = np.empty(m)
    cw = np.zeros(m)
    for i in range(q):
        C[i, i] = 1.0
        C[q + i, i] = -1.0
        d[i] = tau_max[i]
        d[q + i] = -tau_min[i]
    for r in range(t):
        for i in range(q):
            C[2 * q + r, i] = G[r, i]
        d[2 * q + r] = h[r]
        cw[2 * q + r] = abs(h[r])
    tau = out[:q]
    st = distribute_one(W, C, d, w, ref, cw, margin, singular_tol, feas_tol, margin_rtol, margin_slack, tau)
    if st != 0:
        return st, 0.0, 0.0
    res = 0.0
    for a in range(3):
        acc = 0.0
        for i in range(q):
            acc += W[a, i] * tau[i]
        out[q + a] = acc
        res += (acc - w[a]) ** 2
    viol = 0.0
    for r in range(m):
        acc = d[r]
        for i in range(q):
            acc -= C[r, i] * tau[i]
        out[q + 3 + r] = acc
        viol = max(viol, -acc)
    return 0, math.sqrt(res), viol
