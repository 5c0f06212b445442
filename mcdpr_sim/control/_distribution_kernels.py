"""Compiled scalar tension distribution (numba): the closed form of ``tension.solve_closed_form``
for one configuration, checked against the batched numpy closed form and the QP in the tests.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mcdpr_sim.analytic._tension_set_kernels import _det3, config_rows, n_base_rows


@numba.njit(cache=True)
def closed_form_config(rho, pose, accel, w, ref, exit_local, attach_local, cable_base, base_c,
                       tau_min, tau_max, tipping, margin, min_length, singular_tol, parallel_tol, active_tol,
                       feas_tol, combos, combos_box, out):  # pragma: no cover - compiled
    """One 4-cable distribution (``tension.tension_problem`` + ``_closed_form_fast``, and for an
    empty lambda interval ``_closed_form_one``'s tolerant interval and ``fallback``).

    rho (p,), pose (3,), accel (p,) base accelerations m/s^2, w (3,), ref (4,); robot constants
    as in ``RobotArrays``, base_c (p, 7) as ``aws.base_constants``; tipping: add the unit
    base rows (tipping and sliding, ``aws.tension_set``); margin: the tipping margin
    (``tension.TIPPING_MARGIN``, ``tension._graded``: the largest s <= margin for which
    the rows tightened to G tau <= h - s |h| leave a non-empty interval; used when
    s > 0). Geometry, W, C, d and the
    closed form are computed in the same order of operations as the numpy
    functions. Writes out = [tau (4), W tau (3), d - C tau (m)] and returns
    (status, residual |W tau - w|, violation, bitmask of the rows with slack <= active_tol).
    status is ``tension.Status`` FEASIBLE (0; also an empty interval that is non-empty
    within feas_tol, as ``tension._pick``) or INFEASIBLE (1; the fallback, combos / combos_box
    = ``tension._vertex_combos(m, 4)`` / ``_vertex_combos(8, 4)``), or -1 (out undefined) for a non-finite
    input, a zero-length cable or a singular W: the caller then takes the numpy path.
    """
    fin = 0.0
    for v in (rho, pose, accel, w, ref):
        for i in range(v.shape[0]):
            fin += v[i] * 0.0
    if fin != 0.0:                               # NaN (from a NaN or an inf) somewhere
        return -1, 0.0, 0.0, 0
    t = n_base_rows(base_c, tipping)
    m = 8 + t
    W = np.empty((3, 4))
    ex0 = np.empty(4)
    ex1 = np.empty(4)
    u0 = np.empty(4)
    u1 = np.empty(4)
    G = np.zeros((t, 4))
    h = np.empty(t)
    if config_rows(rho, pose, accel, exit_local, attach_local, cable_base, base_c, tipping, min_length,
                   W, G, h, ex0, ex1, u0, u1):
        return -1, 0.0, 0.0, 0
    # Closed form (tension._closed_form_fast): kernel by cofactors, particular solution by Cramer.
    kk = np.empty(4)
    kk[0] = _det3(W[0, 1], W[1, 1], W[2, 1], W[0, 2], W[1, 2], W[2, 2], W[0, 3], W[1, 3], W[2, 3])
    kk[1] = -_det3(W[0, 0], W[1, 0], W[2, 0], W[0, 2], W[1, 2], W[2, 2], W[0, 3], W[1, 3], W[2, 3])
    kk[2] = _det3(W[0, 0], W[1, 0], W[2, 0], W[0, 1], W[1, 1], W[2, 1], W[0, 3], W[1, 3], W[2, 3])
    kk[3] = -_det3(W[0, 0], W[1, 0], W[2, 0], W[0, 1], W[1, 1], W[2, 1], W[0, 2], W[1, 2], W[2, 2])
    nk = math.sqrt(kk[0] * kk[0] + kk[1] * kk[1] + kk[2] * kk[2] + kk[3] * kk[3])
    fro = 0.0
    for i in range(4):
        for r in range(3):
            fro += W[r, i] * W[r, i]
    fro = math.sqrt(fro)
    if nk <= singular_tol * max(fro, 1e-300) ** 3:
        return -1, 0.0, 0.0, 0
    i0 = 0
    for i in range(1, 4):
        if abs(kk[i]) > abs(kk[i0]):
            i0 = i
    cols = np.empty(3, np.int64)
    n = 0
    for i in range(4):
        if i != i0:
            cols[n] = i
            n += 1
    M = np.empty((3, 3))                         # M[c] = column cols[c] of W
    for a in range(3):
        for r in range(3):
            M[a, r] = W[r, cols[a]]
    det = _det3(M[0, 0], M[0, 1], M[0, 2], M[1, 0], M[1, 1], M[1, 2], M[2, 0], M[2, 1], M[2, 2])
    x0 = _det3(w[0], w[1], w[2], M[1, 0], M[1, 1], M[1, 2], M[2, 0], M[2, 1], M[2, 2]) / det
    x1 = _det3(M[0, 0], M[0, 1], M[0, 2], w[0], w[1], w[2], M[2, 0], M[2, 1], M[2, 2]) / det
    x2 = _det3(M[0, 0], M[0, 1], M[0, 2], M[1, 0], M[1, 1], M[1, 2], w[0], w[1], w[2]) / det
    tau0 = np.zeros(4)
    tau0[cols[0]], tau0[cols[1]], tau0[cols[2]] = x0, x1, x2
    k = np.empty(4)
    for i in range(4):
        k[i] = kk[i] / nk
    lo, hi, par = -np.inf, np.inf, np.inf
    av = np.empty(m)
    bv = np.empty(m)
    cv = np.zeros(m)
    for r in range(8 + t):
        if r < 4:
            a, b = k[r], tau_max[r] - tau0[r]
        elif r < 8:
            a, b = -k[r - 4], -tau_min[r - 4] + tau0[r - 4]
        else:
            g = G[r - 8]
            a = g[0] * k[0] + g[1] * k[1] + g[2] * k[2] + g[3] * k[3]
            b = h[r - 8] - (g[0] * tau0[0] + g[1] * tau0[1] + g[2] * tau0[2] + g[3] * tau0[3])
            cv[r] = abs(h[r - 8])
        av[r], bv[r] = a, b
        if a > parallel_tol:
            hi = min(hi, b / a)
        elif a < -parallel_tol:
            lo = max(lo, b / a)
        else:
            par = min(par, b)
    status = 0
    if not (lo <= hi and par >= 0.0):
        status = _infeasible(av, bv, lo, hi, tau0, k, W, G, h, w, ref, tau_min, tau_max, parallel_tol, feas_tol,
                             combos, combos_box, out)
    elif t > 0 and margin > 0.0:                 # tipping margin (tension._graded)
        s = margin
        for i in range(m):
            if av[i] > parallel_tol:
                for j in range(m):
                    if av[j] < -parallel_tol:
                        e = cv[i] / av[i] - cv[j] / av[j]
                        if e > 0.0:
                            s = min(s, (bv[i] / av[i] - bv[j] / av[j]) / e)
            elif not av[i] < -parallel_tol and cv[i] > 0.0:
                s = min(s, bv[i] / cv[i])
        if s > 0.0:
            lo, hi = -np.inf, np.inf
            for r in range(m):
                if av[r] > parallel_tol:
                    hi = min(hi, (bv[r] - s * cv[r]) / av[r])
                elif av[r] < -parallel_tol:
                    lo = max(lo, (bv[r] - s * cv[r]) / av[r])
            hi = max(hi, lo)
    if status == 0 and lo <= hi and par >= 0.0:
        lam = 0.0
        for i in range(4):
            lam += k[i] * (ref[i] - tau0[i])
        lam = min(max(lam, lo), hi)
        for i in range(4):
            out[i] = tau0[i] + lam * k[i]
    # tension._finish: W tau, d - C tau, residual, violation, active rows.
    e2 = 0.0
    for r in range(3):
        acc = 0.0
        for i in range(4):
            acc += W[r, i] * out[i]
        out[4 + r] = acc
        e2 += (acc - w[r]) * (acc - w[r])
    smin = np.inf
    mask = 0
    for r in range(m):
        if r < 4:
            sl = tau_max[r] - out[r]
        elif r < 8:
            sl = -tau_min[r - 4] + out[r - 4]
        else:
            acc = 0.0
            for i in range(4):
                acc += G[r - 8, i] * out[i]
            sl = h[r - 8] - acc
        out[7 + r] = sl
        smin = min(smin, sl)
        if sl <= active_tol:
            mask |= 1 << r
    return status, math.sqrt(e2), max(0.0, -smin), mask


@numba.njit(cache=True)
def _infeasible(av, bv, lo, hi, tau0, k, W, G, h, w, ref, tau_min, tau_max, parallel_tol, feas_tol, combos,
                combos_box, out):  # pragma: no cover - compiled
    """The exact lambda interval (rows a lam <= b, exact [lo, hi]) is empty: ``tension._pick``'s
    tolerant interval (rows relaxed by feas_tol; lam = the exact midpoint clipped to it), else
    the fallback on C = [I; -I; G], d = [tau_max; -tau_min; h]. Writes out[:4]; returns 0
    (FEASIBLE) or 1 (INFEASIBLE). lo and hi are finite here: every k has a box row not
    parallel to it."""
    m = av.shape[0]
    lo_t, hi_t, par_t = -np.inf, np.inf, np.inf
    for r in range(m):
        b = bv[r] + feas_tol
        if av[r] > parallel_tol:
            hi_t = min(hi_t, b / av[r])
        elif av[r] < -parallel_tol:
            lo_t = max(lo_t, b / av[r])
        else:
            par_t = min(par_t, b)
    if lo_t <= hi_t and par_t >= 0.0:
        lam = min(max(0.5 * (lo + hi), lo_t), max(hi_t, lo_t))
        if not math.isfinite(lam):
            lam = 0.0
        for i in range(4):
            out[i] = tau0[i] + lam * k[i]
        return 0
    C = np.zeros((m, 4))
    d = np.empty(m)
    for i in range(4):
        C[i, i] = 1.0
        C[4 + i, i] = -1.0
        d[i] = tau_max[i]
        d[4 + i] = -tau_min[i]
    for r in range(m - 8):
        for i in range(4):
            C[8 + r, i] = G[r, i]
        d[8 + r] = h[r]
    tau = np.empty(4)
    fallback(W, C, d, w, ref, k, True, 8, combos, combos_box, parallel_tol, tau)
    for i in range(4):
        out[i] = tau[i]
    return 1



# --------------------------------------------------------------------------- infeasible fallback
# The compiled twin of tension._fallback_reference (vertices of C tau <= d, Wolfe's
# minimum-norm point on their wrench images, tie-break along the kernel), same steps and
# tolerances in the same order; tested against it to 1e-9 N (tests/control/test_fallback.py).


@numba.njit(cache=True)
def _lu_det_solve(A, b, x):  # pragma: no cover - compiled
    """det(A) by LU with partial pivoting (as LAPACK getrf) and, if it is not 0, x = A^-1 b.
    A (q, q) and b (q,) are overwritten."""
    q = A.shape[0]
    det = 1.0
    for c in range(q):
        piv = c
        for r in range(c + 1, q):
            if abs(A[r, c]) > abs(A[piv, c]):
                piv = r
        if piv != c:
            det = -det
            for j in range(q):
                A[c, j], A[piv, j] = A[piv, j], A[c, j]
            b[c], b[piv] = b[piv], b[c]
        det *= A[c, c]
        if A[c, c] == 0.0:
            return 0.0
        for r in range(c + 1, q):
            f = A[r, c] / A[c, c]
            for j in range(c + 1, q):
                A[r, j] -= f * A[c, j]
            b[r] -= f * b[c]
    for c in range(q - 1, -1, -1):
        acc = b[c]
        for j in range(c + 1, q):
            acc -= A[c, j] * x[j]
        x[c] = acc / A[c, c]
    return det


@numba.njit(cache=True)
def _row_less(X, i, j):  # pragma: no cover - compiled
    for c in range(X.shape[1]):
        if X[i, c] < X[j, c]:
            return True
        if X[i, c] > X[j, c]:
            return False
    return False


@numba.njit(cache=True)
def vertices(C, d, combos):  # pragma: no cover - compiled
    """tension._vertices: the distinct vertices (V, q) of {C tau <= d}, every q tight rows
    (combos (n, q): ``tension._vertex_combos``, the candidate row sets), rounded to 1e-10 and sorted
    lexicographically as np.unique(..., axis=0)."""
    m, q = C.shape
    nc = combos.shape[0]
    dmax = 1.0
    for i in range(m):
        dmax = max(dmax, abs(d[i]))
    tol = 1e-9 * dmax
    X = np.empty((nc, q))
    A = np.empty((q, q))
    b = np.empty(q)
    x = np.empty(q)
    n = 0
    for c in range(nc):
        for r in range(q):
            for j in range(q):
                A[r, j] = C[combos[c, r], j]
            b[r] = d[combos[c, r]]
        det = _lu_det_solve(A, b, x)
        if not abs(det) > 1e-10:
            continue
        ok = True
        for i in range(m):
            acc = 0.0
            for j in range(q):
                acc += x[j] * C[i, j]
            if not acc - d[i] <= tol:
                ok = False
                break
        if ok:
            for j in range(q):
                X[n, j] = np.rint(x[j] * 1e10) / 1e10
            n += 1
    order = np.arange(n)
    for i in range(1, n):                       # insertion sort, lexicographic
        v = order[i]
        k = i - 1
        while k >= 0 and _row_less(X, v, order[k]):
            order[k + 1] = order[k]
            k -= 1
        order[k + 1] = v
    V = np.empty((n, q))
    nv = 0
    for i in range(n):
        o = order[i]
        if nv > 0:
            same = True
            for j in range(q):
                if X[o, j] != V[nv - 1, j]:
                    same = False
                    break
            if same:
                continue
        for j in range(q):
            V[nv, j] = X[o, j]
        nv += 1
    return V[:nv]


@numba.njit(cache=True)
def min_norm_point(P, max_iter):  # pragma: no cover - compiled
    """tension._min_norm_point_reference (Wolfe 1976): corral indices S and weights lam of
    the point of conv(P) (P (n, 3)) nearest the origin, same scaling, tolerances and
    least-squares minor step (LAPACK gelsd, numpy's rcond)."""
    n = P.shape[0]
    big = 0.0
    for i in range(n):
        big = max(big, P[i, 0] * P[i, 0] + P[i, 1] * P[i, 1] + P[i, 2] * P[i, 2])
    P = P / max(1.0, math.sqrt(big))
    eps = 1e-12
    S = np.empty(n + 1, np.int64)
    lam = np.empty(n + 1)
    s0 = 0
    best = np.inf
    for i in range(n):
        v = P[i, 0] * P[i, 0] + P[i, 1] * P[i, 1] + P[i, 2] * P[i, 2]
        if v < best:
            best, s0 = v, i
    S[0], lam[0] = s0, 1.0
    ns = 1
    x = np.empty(3)
    for _ in range(max_iter):
        for r in range(3):
            acc = 0.0
            for a in range(ns):
                acc += lam[a] * P[S[a], r]
            x[r] = acc
        j = 0
        best = np.inf
        for i in range(n):
            v = P[i, 0] * x[0] + P[i, 1] * x[1] + P[i, 2] * x[2]
            if v < best:
                best, j = v, i
        inS = False
        for a in range(ns):
            if S[a] == j:
                inS = True
        if (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]) - best <= eps or inS:
            break
        S[ns], lam[ns] = j, 0.0
        ns += 1
        for _ in range(n + 1):                    # minor cycles
            K = np.zeros((ns + 1, ns + 1))
            for a in range(ns):
                for c in range(ns):
                    K[a, c] = P[S[a], 0] * P[S[c], 0] + P[S[a], 1] * P[S[c], 1] + P[S[a], 2] * P[S[c], 2]
                K[a, ns] = 1.0
                K[ns, a] = 1.0
            rhs = np.zeros(ns + 1)
            rhs[ns] = 1.0
            alpha = np.linalg.lstsq(K, rhs, np.finfo(np.float64).eps * (ns + 1))[0][:ns]
            allpos = True
            for a in range(ns):
                if not alpha[a] > 1e-14:
                    allpos = False
            if allpos:
                for a in range(ns):
                    lam[a] = alpha[a]
                break
            theta = np.inf
            for a in range(ns):
                if alpha[a] < lam[a]:
                    theta = min(theta, lam[a] / (lam[a] - alpha[a]))
            theta = min(1.0, theta)
            imax = 0
            for a in range(ns):
                lam[a] = lam[a] + theta * (alpha[a] - lam[a])
                if lam[a] > lam[imax]:
                    imax = a
            tot = 0.0
            nk = 0
            for a in range(ns):
                if lam[a] > 1e-14 or a == imax:
                    S[nk], lam[nk] = S[a], lam[a]
                    tot += lam[a]
                    nk += 1
            ns = nk
            for a in range(ns):
                lam[a] = lam[a] / tot
    return S[:ns].copy(), lam[:ns].copy()


@numba.njit(cache=True)
def fallback(W, C, d, w, ref, k, use_k, n_box, combos, combos_box, parallel_tol, tau):  # pragma: no cover - compiled
    """tension._fallback_reference: writes the closest feasible tensions into tau (q,) and
    returns ``empty`` (C tau <= d had no point; only the first n_box rows were kept)."""
    q = C.shape[1]
    V = vertices(C, d, combos)
    empty = V.shape[0] == 0
    if empty:
        C, d = C[:n_box], d[:n_box]
        V = vertices(C, d, combos_box)
    nv = V.shape[0]
    P = np.empty((nv, 3))
    for i in range(nv):
        for r in range(3):
            acc = 0.0
            for j in range(q):
                acc += V[i, j] * W[r, j]
            P[i, r] = acc - w[r]
    S, lam = min_norm_point(P, 1000)
    for j in range(q):
        acc = 0.0
        for a in range(S.shape[0]):
            acc += lam[a] * V[S[a], j]
        tau[j] = acc
    if use_k:                                   # tie-break along the fibre W tau = const
        lo, hi = -np.inf, np.inf
        for i in range(C.shape[0]):
            a = 0.0
            ct = 0.0
            for j in range(q):
                a += C[i, j] * k[j]
                ct += C[i, j] * tau[j]
            b = max(d[i] - ct, 0.0)
            if a > parallel_tol:
                hi = min(hi, b / a)
            elif a < -parallel_tol:
                lo = max(lo, b / a)
        if lo <= hi:
            mu = 0.0
            for j in range(q):
                mu += k[j] * (ref[j] - tau[j])
            mu = min(max(mu, min(lo, 0.0)), max(hi, 0.0))
            for j in range(q):
                tau[j] = tau[j] + mu * k[j]
    return empty
