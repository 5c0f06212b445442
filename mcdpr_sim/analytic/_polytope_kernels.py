"""Compiled polytope loops (numba): Fourier-Motzkin elimination, vertex enumeration,
facet search and the AWS margin over them.

Each kernel documents the function whose definition it computes; they are checked
against the independent generic projection (vertex enumeration + Qhull) and LPs.
The tolerances live here (the lowest layer) and ``polytope`` re-exports them.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: Relative tolerance for "this coefficient is zero" after row normalisation.
ZERO_TOL = 1e-12
#: A Fourier-Motzkin combination whose normal is this small relative to its parts'
#: (rows opposite to 1e-9 rad) is a slab of zero width: kept as the test 0 <= offset.
DEGENERATE_NORMAL = 1e-9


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


