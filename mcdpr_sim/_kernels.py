"""Compiled inner loops (numba): AWS, tension set rows, scalar tension distribution.

Each kernel documents the function whose definition it computes. Where that
definition also exists in numpy (geometry, statics, the batched closed form) the
tests compare the two; the polytope kernels (Fourier-Motzkin elimination, vertex
enumeration, facet search) are checked against the independent generic projection
(vertex enumeration + Qhull) and against LPs.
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


@numba.njit(cache=True)
def _is_facet(n0, n1, n2, o, verts, vmask, tol):  # pragma: no cover - compiled
    """``facet_mask`` for one half-space: three non-collinear vertices on its plane.

    verts (V, 3) already centred as in facet_mask (the offset o likewise)."""
    V = verts.shape[0]
    cnt = 0.0
    s = np.zeros(3)
    S = np.zeros((3, 3))
    for v in range(V):
        if not vmask[v]:
            continue
        dist = o - n0 * verts[v, 0] - n1 * verts[v, 1] - n2 * verts[v, 2]
        if abs(dist) > tol:
            continue
        cnt += 1.0
        for a in range(3):
            s[a] += verts[v, a]
            for c in range(3):
                S[a, c] += verts[v, a] * verts[v, c]
    if cnt < 3:
        return False
    for a in range(3):
        for c in range(3):
            S[a, c] -= s[a] * s[c] / cnt
    e2 = (S[0, 0] * S[1, 1] - S[0, 1] ** 2 + S[0, 0] * S[2, 2] - S[0, 2] ** 2
          + S[1, 1] * S[2, 2] - S[1, 2] ** 2)
    tr = S[0, 0] + S[1, 1] + S[2, 2]
    return e2 > (1e3 * tol) ** 2 * max(tr, tol * tol)


@numba.njit(cache=True)
def exact_fm_margin(A, b, d, pairs, rws, verts, vmask, tol):  # pragma: no cover - compiled
    """Exact capacity margin: min over facets only, on a batch of polytopes.

    A, b, d, pairs as for ``eliminate_scalar``; rws (B, V, 3); verts (B, K, 3) the
    polytope's vertex candidates with mask (B, K); tol (B,) plane-incidence
    tolerance. Half-spaces are tried in order of their signed distance; the first
    that is a facet (``facet_mask``'s test) gives the margin. Returns (B,).
    """
    B, m, _ = A.shape
    P = pairs.shape[0]
    V = rws.shape[1]
    K = verts.shape[1]
    out = np.empty(B)
    N = np.empty((m + P, 3))
    off = np.empty(m + P)
    dist = np.empty(m + P)
    cv = np.empty((K, 3))
    for n in range(B):
        # Centre the vertices (as facet_mask does) so the scatter does not cancel.
        c = np.zeros(3)
        cnt = 0.0
        for k in range(K):
            if vmask[n, k]:
                cnt += 1.0
                for a in range(3):
                    c[a] += verts[n, k, a]
        for a in range(3):
            c[a] /= max(cnt, 1.0)
        for k in range(K):
            for a in range(3):
                cv[k, a] = verts[n, k, a] - c[a]
        L = 0
        for r in range(m + P):
            if r < m:
                if abs(b[n, r]) > ZERO_TOL:
                    continue
                x0, x1, x2, o, scale = A[n, r, 0], A[n, r, 1], A[n, r, 2], d[n, r], 1.0
            else:
                i, j = pairs[r - m, 0], pairs[r - m, 1]
                bi, bj = b[n, i], b[n, j]
                if not (bi > ZERO_TOL and bj < -ZERO_TOL):
                    continue
                y0, y1, y2 = -bj * A[n, i, 0], -bj * A[n, i, 1], -bj * A[n, i, 2]
                z0, z1, z2 = bi * A[n, j, 0], bi * A[n, j, 1], bi * A[n, j, 2]
                x0, x1, x2 = y0 + z0, y1 + z1, y2 + z2
                o = -bj * d[n, i] + bi * d[n, j]
                scale = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2 + z0 * z0 + z1 * z1 + z2 * z2)
            nrm = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
            if nrm <= DEGENERATE_NORMAL * scale:
                continue                         # empty sets were flagged by the caller's status
            N[L, 0], N[L, 1], N[L, 2], off[L] = x0 / nrm, x1 / nrm, x2 / nrm, o / nrm
            best = np.inf
            for v in range(V):
                best = min(best, off[L] - N[L, 0] * rws[n, v, 0] - N[L, 1] * rws[n, v, 1]
                           - N[L, 2] * rws[n, v, 2])
            dist[L] = best
            L += 1
        order = np.argsort(dist[:L])
        out[n] = np.inf
        for t in range(L):
            l = order[t]
            oc = off[l] - N[l, 0] * c[0] - N[l, 1] * c[1] - N[l, 2] * c[2]
            if _is_facet(N[l, 0], N[l, 1], N[l, 2], oc, cv, vmask[n], tol[n]):
                out[n] = dist[l]
                break
    return out


@numba.njit(cache=True)
def enumerate_vertices(C, d, combos, tol):  # pragma: no cover - compiled
    """Vertices of {x : C x <= d} from every set of k tight rows (``polytope.enumerate_vertices``).

    C (B, m, k), d (B, m), combos (M, k) row indices. Returns x (B, M, k) and ok (B, M):
    the k x k system is non-singular (|det| > 1e-12 prod |rows|, Gaussian elimination
    with partial pivoting) and the solution meets every row within tol of its scale.
    """
    B, m, k = C.shape
    M = combos.shape[0]
    x = np.zeros((B, M, k))
    ok = np.zeros((B, M), np.bool_)
    Ms = np.empty((k, k))
    rhs = np.empty(k)
    for n in range(B):
        for t in range(M):
            scale = 1.0
            for r in range(k):
                row = combos[t, r]
                nr = 0.0
                for c in range(k):
                    Ms[r, c] = C[n, row, c]
                    nr += C[n, row, c] ** 2
                scale *= math.sqrt(nr)
                rhs[r] = d[n, row]
            det = 1.0
            for c in range(k):                      # elimination with partial pivoting
                p = c
                for r in range(c + 1, k):
                    if abs(Ms[r, c]) > abs(Ms[p, c]):
                        p = r
                if p != c:
                    for cc in range(k):
                        Ms[c, cc], Ms[p, cc] = Ms[p, cc], Ms[c, cc]
                    rhs[c], rhs[p] = rhs[p], rhs[c]
                    det = -det
                det *= Ms[c, c]
                if Ms[c, c] == 0.0:
                    break
                for r in range(c + 1, k):
                    f = Ms[r, c] / Ms[c, c]
                    for cc in range(c, k):
                        Ms[r, cc] -= f * Ms[c, cc]
                    rhs[r] -= f * rhs[c]
            if not abs(det) > 1e-12 * max(scale, 1e-300):
                continue
            xmax = 1.0
            for r in range(k - 1, -1, -1):
                s = rhs[r]
                for cc in range(r + 1, k):
                    s -= Ms[r, cc] * x[n, t, cc]
                x[n, t, r] = s / Ms[r, r]
                xmax = max(xmax, abs(x[n, t, r]))
            feasible = True
            for row in range(m):
                s = -d[n, row]
                nr = 0.0
                for c in range(k):
                    s += C[n, row, c] * x[n, t, c]
                    nr += C[n, row, c] ** 2
                if s > tol * max(math.sqrt(nr) * xmax, abs(d[n, row]) + 1.0):
                    feasible = False
                    break
            ok[n, t] = feasible
    return x, ok


@numba.njit(cache=True)
def _det3(a00, a01, a02, a10, a11, a12, a20, a21, a22):  # pragma: no cover - compiled
    return a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20) + a02 * (a10 * a21 - a11 * a20)


@numba.njit(cache=True)
def lifted_rows(W, G, h, tau_min, tau_max, singular_tol):  # pragma: no cover - compiled
    """Tension set of a 4-cable robot as rows A w + b lam <= d (see ``aws._lift``).

    W (B, 3, 4), G (B, t, 4) unit tipping rows with offsets h (B, t), tension limits
    (B, 4). tau = W^+ w + lam k with k the unit kernel vector by cofactors and
    W^+ = W^T (W W^T)^-1. Row order: the box row of each cable with c k = +|k_i|,
    the tipping rows, then the box twins (c k = -|k_i|). Returns A (B, 8 + t, 3),
    b, d (B, 8 + t) and singular (B,) (|k| <= singular_tol |W|_F^3: rank W < 3).
    """
    B = W.shape[0]
    t = G.shape[1]
    m = 8 + t
    A = np.zeros((B, m, 3))
    b = np.zeros((B, m))
    d = np.zeros((B, m))
    singular = np.zeros(B, np.bool_)
    k = np.empty(4)
    Wp = np.empty((4, 3))
    for n in range(B):
        w = W[n]
        k[0] = _det3(w[0, 1], w[0, 2], w[0, 3], w[1, 1], w[1, 2], w[1, 3], w[2, 1], w[2, 2], w[2, 3])
        k[1] = -_det3(w[0, 0], w[0, 2], w[0, 3], w[1, 0], w[1, 2], w[1, 3], w[2, 0], w[2, 2], w[2, 3])
        k[2] = _det3(w[0, 0], w[0, 1], w[0, 3], w[1, 0], w[1, 1], w[1, 3], w[2, 0], w[2, 1], w[2, 3])
        k[3] = -_det3(w[0, 0], w[0, 1], w[0, 2], w[1, 0], w[1, 1], w[1, 2], w[2, 0], w[2, 1], w[2, 2])
        nk = math.sqrt(k[0] ** 2 + k[1] ** 2 + k[2] ** 2 + k[3] ** 2)
        fro = 0.0
        for i in range(3):
            for j in range(4):
                fro += w[i, j] ** 2
        fro = math.sqrt(fro)
        if nk <= singular_tol * max(fro, 1e-300) ** 3:
            singular[n] = True
            continue
        for i in range(4):
            k[i] /= nk
        # Gram matrix M = W W^T and its inverse by the adjugate.
        M = np.zeros((3, 3))
        for i in range(3):
            for j in range(3):
                for c in range(4):
                    M[i, j] += w[i, c] * w[j, c]
        a_, b_, c_, e_, f_, i_ = M[0, 0], M[0, 1], M[0, 2], M[1, 1], M[1, 2], M[2, 2]
        A0, B0, C0 = e_ * i_ - f_ * f_, c_ * f_ - b_ * i_, b_ * f_ - c_ * e_
        E0, F0, I0 = a_ * i_ - c_ * c_, b_ * c_ - a_ * f_, a_ * e_ - b_ * b_
        det = a_ * A0 + b_ * B0 + c_ * C0
        inv = np.array([[A0, B0, C0], [B0, E0, F0], [C0, F0, I0]]) / det
        for c in range(4):
            for j in range(3):
                Wp[c, j] = w[0, c] * inv[0, j] + w[1, c] * inv[1, j] + w[2, c] * inv[2, j]
        for c in range(4):
            s = 1.0 if k[c] >= 0 else -1.0
            for j in range(3):
                A[n, c, j] = s * Wp[c, j]
                A[n, 4 + t + c, j] = -s * Wp[c, j]
            b[n, c], b[n, 4 + t + c] = abs(k[c]), -abs(k[c])
            d[n, c] = tau_max[n, c] if s > 0 else -tau_min[n, c]
            d[n, 4 + t + c] = -tau_min[n, c] if s > 0 else tau_max[n, c]
        for r in range(t):
            for j in range(3):
                acc = 0.0
                for c in range(4):
                    acc += G[n, r, c] * Wp[c, j]
                A[n, 4 + r, j] = acc
            acc = 0.0
            for c in range(4):
                acc += G[n, r, c] * k[c]
            b[n, 4 + r] = acc
            d[n, 4 + r] = h[n, r]
    return A, b, d, singular


@numba.njit(cache=True)
def eliminate_scalar(A, b, d, pairs):  # pragma: no cover - compiled
    """Fourier-Motzkin elimination of one variable (``polytope.eliminate_scalar``).

    A (B, m, n), b, d (B, m), pairs (P, 2). Slots: the m rows (used where b = 0),
    then the P pairs (used where b_i > 0 > b_j). Unused slots: zero normal, +inf
    offset. Returns unit normals (B, m + P, n), offsets (B, m + P), infeasible (B,).
    """
    B, m, nd = A.shape
    P = pairs.shape[0]
    N = np.zeros((B, m + P, nd))
    o = np.full((B, m + P), np.inf)
    infeasible = np.zeros(B, np.bool_)
    x = np.empty(nd)
    for n in range(B):
        for r in range(m + P):
            if r < m:
                if abs(b[n, r]) > ZERO_TOL:
                    continue
                for c in range(nd):
                    x[c] = A[n, r, c]
                off, scale = d[n, r], 1.0
            else:
                i, j = pairs[r - m, 0], pairs[r - m, 1]
                bi, bj = b[n, i], b[n, j]
                if not (bi > ZERO_TOL and bj < -ZERO_TOL):
                    continue
                s2 = 0.0
                for c in range(nd):
                    y, z = -bj * A[n, i, c], bi * A[n, j, c]
                    x[c] = y + z
                    s2 += y * y + z * z
                off, scale = -bj * d[n, i] + bi * d[n, j], math.sqrt(s2)
            nrm = 0.0
            for c in range(nd):
                nrm += x[c] * x[c]
            nrm = math.sqrt(nrm)
            if nrm <= DEGENERATE_NORMAL * scale:     # 0 <= off: drop it, or the set is empty
                if off < -ZERO_TOL:
                    infeasible[n] = True
                continue
            for c in range(nd):
                N[n, r, c] = x[c] / nrm
            o[n, r] = off / nrm
    return N, o, infeasible


@numba.njit(cache=True)
def config_rows(rho, pose, exit_local, attach_local, cable_base, contact_x, cog_x, weight, tipping, min_length,
                W, G, h, ex0, ex1, u0, u1):  # pragma: no cover - compiled
    """W, unit tipping rows G tau <= h of one configuration (``aws.tension_set``), in place.

    Same order of operations as ``geometry.cable_geometry``, ``wrench_matrix_from`` and
    ``statics.tipping_halfspaces_from``. W (3, q), G (2p, q) zeroed by the caller (or
    (0, q) without tipping), h (2p,), scratch ex0, ex1, u0, u1 (q,): world exit points
    and unit vectors (zero for a degenerate cable). Returns True if a cable is
    shorter than min_length (its direction is then zero).
    """
    q = exit_local.shape[0]
    p = rho.shape[0]
    c = np.cos(pose[2])
    s = np.sin(pose[2])
    degenerate = False
    for i in range(q):                           # geometry.cable_geometry, wrench_matrix_from
        a0, a1 = attach_local[i, 0], attach_local[i, 1]
        r0 = c * a0 + (-s) * a1
        r1 = s * a0 + c * a1
        ex0[i] = exit_local[i, 0] + rho[cable_base[i]]
        ex1[i] = exit_local[i, 1]
        v0 = ex0[i] - (pose[0] + r0)
        v1 = ex1[i] - (pose[1] + r1)
        length = math.sqrt(v0 * v0 + v1 * v1)
        if length < min_length:
            degenerate = True
            u0[i] = 0.0
            u1[i] = 0.0
        else:
            u0[i] = v0 / length
            u1[i] = v1 / length
        W[0, i] = u0[i]
        W[1, i] = u1[i]
        W[2, i] = r0 * u1[i] - r1 * u0[i]
    if tipping:                                  # statics.tipping_halfspaces_from, unit rows
        for j in range(p):
            cl = rho[j] + contact_x[j, 0]
            cr = rho[j] + contact_x[j, 1]
            gx = rho[j] + cog_x[j]
            h[2 * j] = -(-(gx - cl) * weight[j])
            h[2 * j + 1] = -(gx - cr) * weight[j]
            for i in range(q):
                if cable_base[i] == j:
                    G[2 * j, i] = (cl - ex0[i]) * u1[i] - (-ex1[i]) * u0[i]
                    G[2 * j + 1, i] = -((cr - ex0[i]) * u1[i] - (-ex1[i]) * u0[i])
        for r in range(2 * p):
            nr = 0.0
            for i in range(q):
                nr += G[r, i] * G[r, i]
            nr = math.sqrt(nr)
            sc = 1.0 / (nr if nr > 0 else 1.0)
            for i in range(q):
                G[r, i] = G[r, i] * sc
            h[r] = h[r] * sc
    return degenerate


@numba.njit(cache=True)
def tension_rows(rho, pose, exit_local, attach_local, cable_base, contact_x, cog_x, weight, tipping,
                 min_length):  # pragma: no cover - compiled
    """``config_rows`` over a batch: rho (B, p), pose (B, 3) -> W (B, 3, q), G (B, 2p or 0, q),
    h (B, 2p or 0), degenerate (B,)."""
    B, p = rho.shape
    q = exit_local.shape[0]
    t = 2 * p if tipping else 0
    W = np.empty((B, 3, q))
    G = np.zeros((B, t, q))
    h = np.zeros((B, t))
    degenerate = np.zeros(B, np.bool_)
    ex0, ex1, u0, u1 = np.empty(q), np.empty(q), np.empty(q), np.empty(q)
    for n in range(B):
        degenerate[n] = config_rows(rho[n], pose[n], exit_local, attach_local, cable_base, contact_x, cog_x,
                                    weight, tipping, min_length, W[n], G[n], h[n], ex0, ex1, u0, u1)
    return W, G, h, degenerate


@numba.njit(cache=True)
def closed_form_config(rho, pose, w, ref, exit_local, attach_local, cable_base, contact_x, cog_x, weight,
                       tau_min, tau_max, tipping, margin, min_length, singular_tol, parallel_tol, active_tol,
                       out):  # pragma: no cover - compiled
    """One 4-cable distribution, feasible case (``tension.tension_problem`` + ``_closed_form_fast``).

    rho (p,), pose (3,), w (3,), ref (4,); robot constants as in ``RobotArrays``
    (cog_x (p,) = cog_local[:, 0], weight (p,) = base_mass * gravity); tipping: add
    the 2p unit tipping rows (``aws.tension_set``); margin: the tipping margin
    (``tension.TIPPING_MARGIN``, ``tension._graded``: the largest s <= margin for which
    the rows tightened to G tau <= h - s |h| leave a non-empty interval; used when
    s > 0). Geometry, W, C, d and the
    closed form are computed in the same order of operations as the numpy
    functions. Writes out = [tau (4), W tau (3), d - C tau (m)] and returns
    (ok, residual |W tau - w|, violation, bitmask of the rows with slack <= active_tol).
    ok is False (out undefined) for a non-finite input, a zero-length cable, a
    singular W, a row parallel to the solution line with a negative offset or an
    empty lambda interval: the caller then takes the numpy path (tolerant interval,
    fallback).
    """
    p = rho.shape[0]
    fin = 0.0
    for v in (rho, pose, w, ref):
        for i in range(v.shape[0]):
            fin += v[i] * 0.0
    if fin != 0.0:                               # NaN (from a NaN or an inf) somewhere
        return False, 0.0, 0.0, 0
    t = 2 * p if tipping else 0
    m = 8 + t
    W = np.empty((3, 4))
    ex0 = np.empty(4)
    ex1 = np.empty(4)
    u0 = np.empty(4)
    u1 = np.empty(4)
    G = np.zeros((t, 4))
    h = np.empty(t)
    if config_rows(rho, pose, exit_local, attach_local, cable_base, contact_x, cog_x, weight, tipping, min_length,
                   W, G, h, ex0, ex1, u0, u1):
        return False, 0.0, 0.0, 0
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
        return False, 0.0, 0.0, 0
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
    lo, hi = -np.inf, np.inf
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
        elif b < 0.0:
            return False, 0.0, 0.0, 0
    if not lo <= hi:
        return False, 0.0, 0.0, 0
    if t > 0 and margin > 0.0:                   # tipping margin (tension._graded)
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
    return True, math.sqrt(e2), max(0.0, -smin), mask
