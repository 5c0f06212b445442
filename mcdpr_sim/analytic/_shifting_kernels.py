"""Compiled kernels of ``aws_any``: the AWS of any cable count by hyperplane shifting over the
per-base tension polytopes (see that module's doc for the method and its exactness)."""

from __future__ import annotations

import math

import numba
import numpy as np

from mcdpr_sim.analytic import _polytope_kernels
from mcdpr_sim.analytic._tension_set_kernels import indices_of

#: Relative tolerances (of the configuration's wrench scale S or of a block's tension scale):
#: tight rows and duplicate vertices (1e-9), parallel edge images and flat faces (1e-9). Round-off
#: of the 3 x 3 .. 8 x 8 solves on tensions of ~100 N is ~1e-14 relative.
REL_TOL = 1e-9


@numba.njit(cache=True)
def _block(C, d, cab, rows, combos, n_combos, tol):  # pragma: no cover - compiled
    """Distinct vertices (V, k) of one block {C[rows][:, cab] x <= d[rows]} and their tight-row
    masks (V, len(rows)); combos (M, k) padded candidate row sets (n_combos used)."""
    k, mb = cab.shape[0], rows.shape[0]
    Cb = np.empty((1, mb, k))
    db = np.empty((1, mb))
    scale = 1.0
    for a in range(mb):
        db[0, a] = d[rows[a]]
        scale = max(scale, abs(d[rows[a]]))
        for c in range(k):
            Cb[0, a, c] = C[rows[a], cab[c]]
    x, ok = _polytope_kernels.enumerate_vertices(Cb, db, combos[:n_combos], 1e-10)
    V = np.empty((n_combos, k))
    T = np.zeros((n_combos, mb), np.bool_)
    nv = 0
    for t in range(n_combos):
        if not ok[0, t]:
            continue
        dup = False
        for v in range(nv):
            diff = 0.0
            for c in range(k):
                diff = max(diff, abs(V[v, c] - x[0, t, c]))
            if diff <= tol * scale:
                dup = True
                break
        if dup:
            continue
        for c in range(k):
            V[nv, c] = x[0, t, c]
        for a in range(mb):
            s = -db[0, a]
            for c in range(k):
                s += Cb[0, a, c] * x[0, t, c]
            T[nv, a] = abs(s) <= tol * scale
        nv += 1
    return V[:nv].copy(), T[:nv].copy()


@numba.njit(cache=True)
def _edge_images(V, T, W, cab, out, n_out, S):  # pragma: no cover - compiled
    """Append to out (., 3) the W-images of the block's edges (pairs of vertices whose common
    tight rows hold no third vertex: that face is the segment), skipping images parallel to
    one already there; returns the new count."""
    nv, mb = T.shape
    k = cab.shape[0]
    for u in range(nv):
        for v in range(u + 1, nv):
            edge = True
            for w in range(nv):
                if w == u or w == v:
                    continue
                inside = True
                for a in range(mb):
                    if T[u, a] and T[v, a] and not T[w, a]:
                        inside = False
                        break
                if inside:
                    edge = False
                    break
            if not edge:
                continue
            g = np.zeros(3)
            for r in range(3):
                for c in range(k):
                    g[r] += W[r, cab[c]] * (V[v, c] - V[u, c])
            ng = math.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])
            if not ng > REL_TOL * S:
                continue                             # W maps this edge to (almost) a point
            for r in range(3):
                g[r] /= ng
            parallel = False
            for e in range(n_out):
                cx = out[e, 1] * g[2] - out[e, 2] * g[1]
                cy = out[e, 2] * g[0] - out[e, 0] * g[2]
                cz = out[e, 0] * g[1] - out[e, 1] * g[0]
                if cx * cx + cy * cy + cz * cz <= REL_TOL * REL_TOL:
                    parallel = True
                    break
            if not parallel and n_out < out.shape[0]:
                for r in range(3):
                    out[n_out, r] = g[r]
                n_out += 1
    return n_out


@numba.njit(cache=True)
def facets_one(W, C, d, cable_base, row_block, combos, n_combos, p):  # pragma: no cover - compiled
    """The AWS facets of one configuration: unit normals N (F, 3), offsets h (F,) (n . w <= h),
    the rows tight on the whole face each facet is the image of, R (F, m), and the status: 0 OK,
    1 EMPTY, 4 FLAT (SINGULAR is the caller's SVD). W (3, q), C (m, q) unit rows, d (m,),
    cable_base (q,), row_block (m,) the block (base) of each row, combos (p, M, kmax) and
    n_combos (p,) each block's candidate vertex row sets (``aws_any._block_combos``).
    A facet may be listed more than once (from several edge pairs)."""
    q, m = W.shape[1], C.shape[0]
    S = 0.0                                          # wrench scale, as aws._scale
    for i in range(q):
        ni = math.sqrt(W[0, i] ** 2 + W[1, i] ** 2 + W[2, i] ** 2)
        S = max(S, ni * max(abs(d[i]), abs(d[q + i])))
    S = max(S, 1e-300)
    verts = []
    tights = []
    cabs = []
    rowss = []
    n_edges = 0
    E = np.empty((4096, 3))
    empty_n = np.empty((0, 3))
    empty_h = np.empty(0)
    empty_r = np.zeros((0, m), np.bool_)
    for j in range(p):
        cab = indices_of(cable_base, j)
        nc = cab.shape[0]
        rows = indices_of(row_block, j)
        V, T = _block(C, d, cab, rows, combos[j, :, :nc], n_combos[j], REL_TOL)
        if V.shape[0] == 0:
            return empty_n, empty_h, empty_r, 1
        n_edges = _edge_images(V, T, W, cab, E, n_edges, S)
        verts.append(V)
        tights.append(T)
        cabs.append(cab)
        rowss.append(rows)
    # Full-dimensional image iff the edge images span 3-D.
    full = False
    for a in range(n_edges):
        for b in range(a + 1, n_edges):
            for c in range(b + 1, n_edges):
                det = (E[a, 0] * (E[b, 1] * E[c, 2] - E[b, 2] * E[c, 1])
                       - E[a, 1] * (E[b, 0] * E[c, 2] - E[b, 2] * E[c, 0])
                       + E[a, 2] * (E[b, 0] * E[c, 1] - E[b, 1] * E[c, 0]))
                if abs(det) > REL_TOL:
                    full = True
                    break
            if full:
                break
        if full:
            break
    if not full:
        return empty_n, empty_h, empty_r, 4
    cap = max(n_edges * (n_edges - 1), 1)
    N = np.empty((cap, 3))
    H = np.empty(cap)
    R = np.zeros((cap, m), np.bool_)
    F = 0
    n = np.empty(3)
    ftol = REL_TOL * S
    total = 0
    for j in range(p):
        total += verts[j].shape[0]
    D = np.empty((total, 3))                         # image directions of the exposed face
    cj = np.empty(q)
    on = np.zeros(total, np.bool_)
    for a in range(n_edges):
        for b in range(a + 1, n_edges):
            n[0] = E[a, 1] * E[b, 2] - E[a, 2] * E[b, 1]
            n[1] = E[a, 2] * E[b, 0] - E[a, 0] * E[b, 2]
            n[2] = E[a, 0] * E[b, 1] - E[a, 1] * E[b, 0]
            nn = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
            if not nn > REL_TOL:
                continue
            for r in range(3):
                n[r] /= nn
            for sign in (1.0, -1.0):
                # Support h = max over P of (W^T n) . tau, block by block; the face it exposes
                # is, per block, the vertices within ftol of the block's maximum.
                h = 0.0
                count = 0
                base = 0
                for j in range(p):
                    V, cab = verts[j], cabs[j]
                    k = cab.shape[0]
                    for c in range(k):
                        cj[c] = sign * (W[0, cab[c]] * n[0] + W[1, cab[c]] * n[1] + W[2, cab[c]] * n[2])
                    top = -np.inf
                    for v in range(V.shape[0]):
                        val = 0.0
                        for c in range(k):
                            val += V[v, c] * cj[c]
                        top = max(top, val)
                    h += top
                    first = -1
                    for v in range(V.shape[0]):
                        val = 0.0
                        for c in range(k):
                            val += V[v, c] * cj[c]
                        on[base + v] = val >= top - ftol
                        if not on[base + v]:
                            continue
                        if first < 0:
                            first = v
                            continue
                        for r in range(3):
                            acc = 0.0
                            for c in range(k):
                                acc += W[r, cab[c]] * (V[v, c] - V[first, c])
                            D[count, r] = acc
                        count += 1
                    base += V.shape[0]
                # A facet iff those directions span 2-D.
                ia, best_len = -1, 0.0
                for e in range(count):
                    ln = math.sqrt(D[e, 0] ** 2 + D[e, 1] ** 2 + D[e, 2] ** 2)
                    if ln > best_len:
                        best_len, ia = ln, e
                if ia < 0 or not best_len > ftol:
                    continue
                facet = False
                for e in range(count):
                    cx = D[ia, 1] * D[e, 2] - D[ia, 2] * D[e, 1]
                    cy = D[ia, 2] * D[e, 0] - D[ia, 0] * D[e, 2]
                    cz = D[ia, 0] * D[e, 1] - D[ia, 1] * D[e, 0]
                    if math.sqrt(cx * cx + cy * cy + cz * cz) > ftol * best_len:
                        facet = True
                        break
                if not facet:
                    continue
                for r in range(3):
                    N[F, r] = sign * n[r]
                H[F] = h
                base = 0
                for j in range(p):                   # rows tight at every vertex of the face
                    T, rows = tights[j], rowss[j]
                    for a2 in range(rows.shape[0]):
                        all_tight = True
                        for v in range(T.shape[0]):
                            if on[base + v] and not T[v, a2]:
                                all_tight = False
                                break
                        R[F, rows[a2]] = all_tight
                    base += T.shape[0]
                F += 1
    if F == 0:
        return empty_n, empty_h, empty_r, 4
    return N[:F].copy(), H[:F].copy(), R[:F].copy(), 0


@numba.njit(cache=True)
def margin_one(W, C, d, rws, cable_base, row_block, combos, n_combos, p):  # pragma: no cover - compiled
    """(mu, status) of one configuration: min over RWS vertices rws (V, 3) and ``facets_one``'s
    facets of h - n . w (-inf unless status 0)."""
    N, H, R, st = facets_one(W, C, d, cable_base, row_block, combos, n_combos, p)
    if st != 0:
        return -np.inf, st
    mu = np.inf
    for f in range(H.shape[0]):
        for v in range(rws.shape[0]):
            dist = H[f] - (N[f, 0] * rws[v, 0] + N[f, 1] * rws[v, 1] + N[f, 2] * rws[v, 2])
            if dist < mu:
                mu = dist
    return mu, 0


#: Two listed facets are one (the same plane reached from several edge pairs) when their unit
#: normals agree to DUP_TOL and their offsets to DUP_TOL of the wrench scale S: round-off of the
#: cross products is ~1e-15, so this merges only copies, and keeping the smaller offset moves mu
#: by at most DUP_TOL * (S + |w|).
DUP_TOL = 1e-12


@numba.njit(cache=True)
def facets_batch(W, C, d, skip, cable_base, row_block, combos, n_combos, p):  # pragma: no cover - compiled
    """``facets_one`` over a batch, duplicates merged, padded to the batch's most facets L:
    normals (n, L, 3) (0 in padding), offsets (n, L) (+inf in padding), status (n,) int8 (0 OK,
    1 EMPTY, 4 FLAT; configurations flagged in skip (n,) are left to the caller: no facet, status 0).
    W (n, 3, q), C (n, m, q), d (n, m); the other arguments as ``facets_one``."""
    n, q = W.shape[0], W.shape[2]
    Ns = []
    Hs = []
    status = np.zeros(n, np.int8)
    L = 1
    for i in range(n):
        if skip[i]:
            Ns.append(np.empty((0, 3)))
            Hs.append(np.empty(0))
            continue
        N, H, R, st = facets_one(W[i], C[i], d[i], cable_base, row_block, combos, n_combos, p)
        status[i] = st
        S = 0.0                                      # wrench scale, as facets_one
        for c in range(q):
            nc = math.sqrt(W[i, 0, c] ** 2 + W[i, 1, c] ** 2 + W[i, 2, c] ** 2)
            S = max(S, nc * max(abs(d[i, c]), abs(d[i, q + c])))
        keep = np.ones(H.shape[0], np.bool_)
        for f in range(H.shape[0]):
            for g in range(f):
                if not keep[g]:
                    continue
                if (abs(N[f, 0] - N[g, 0]) <= DUP_TOL and abs(N[f, 1] - N[g, 1]) <= DUP_TOL
                        and abs(N[f, 2] - N[g, 2]) <= DUP_TOL and abs(H[f] - H[g]) <= DUP_TOL * max(S, 1e-300)):
                    H[g] = min(H[g], H[f])
                    keep[f] = False
                    break
        Ns.append(N[keep])
        Hs.append(H[keep])
        L = max(L, int(keep.sum()))
    normals = np.zeros((n, L, 3))
    offsets = np.full((n, L), np.inf)
    for i in range(n):
        F = Hs[i].shape[0]
        normals[i, :F] = Ns[i]
        offsets[i, :F] = Hs[i]
    return normals, offsets, status
