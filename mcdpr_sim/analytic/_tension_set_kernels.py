"""Compiled tension-set rows (numba): W, its kernel and the unit tipping rows per configuration.

The numpy definitions are ``geometry.cable_geometry``, ``geometry.wrench_matrix`` and
``statics.tipping_halfspaces``; the tests compare the two. Used by the AWS (``aws``)
and the scalar tension distribution (``control.tension``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mcdpr_sim.analytic import _polytope_kernels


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
    b, d (B, 8 + t), singular (B,) (|k| <= singular_tol |W|_F^3: rank W < 3) and the
    unit kernel vectors K (B, 4) whose signs fixed that order (zero where singular).
    """
    B = W.shape[0]
    t = G.shape[1]
    m = 8 + t
    A = np.zeros((B, m, 3))
    b = np.zeros((B, m))
    d = np.zeros((B, m))
    singular = np.zeros(B, np.bool_)
    K = np.zeros((B, 4))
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
            K[n, i] = k[i]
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
    return A, b, d, singular, K


#: m/s^2, ``statics.ACCEL_LIMIT`` (numba freezes it at compile time).
ACCEL_LIMIT = 1e3

#: Columns of the per-base constants ``base_c`` (p, 7) of the kernels (``aws.base_constants``):
#: left and right contact x (base-local, m), cog x and y (base-local, m), weight (N), mass (kg),
#: friction coefficient mu_f (0: held rigidly, no sliding rows).
BC_CL, BC_CR, BC_GX, BC_GY, BC_WEIGHT, BC_MASS, BC_MU = range(7)


@numba.njit(cache=True)
def n_base_rows(base_c, tipping):  # pragma: no cover - compiled
    """Rows of base equilibrium: 2 tipping rows per base, 2 sliding rows per friction-held base."""
    if not tipping:
        return 0
    t = 2 * base_c.shape[0]
    for j in range(base_c.shape[0]):
        if base_c[j, BC_MU] > 0.0:
            t += 2
    return t


@numba.njit(cache=True)
def config_rows(rho, pose, accel, exit_local, attach_local, cable_base, base_c, tipping, min_length,
                W, G, h, ex0, ex1, u0, u1):  # pragma: no cover - compiled
    """W and the unit base rows G tau <= h of one configuration (``aws.tension_set``), in place.

    Same order of operations as ``geometry.cable_geometry``, ``wrench_matrix_from`` and
    ``statics.base_halfspaces_from``. accel (p,) base accelerations m/s^2 (+x); base_c (p, 7)
    the base constants (``BC_*``). W (3, q), G (t, q) zeroed by the caller (t =
    ``n_base_rows``: 2p tipping rows, then 2 sliding rows per friction-held base; (0, q)
    without tipping), h (t,), scratch ex0, ex1, u0, u1 (q,): world exit points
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
    if tipping:                                  # statics.base_halfspaces_from, unit rows
        k = 2 * p                                # next sliding row
        for j in range(p):
            cl = rho[j] + base_c[j, BC_CL]
            cr = rho[j] + base_c[j, BC_CR]
            gx = rho[j] + base_c[j, BC_GX]
            weight = base_c[j, BC_WEIGHT]
            inertial = base_c[j, BC_MASS] * accel[j] * base_c[j, BC_GY]
            h[2 * j] = -(-(gx - cl) * weight + inertial)
            h[2 * j + 1] = -(gx - cr) * weight + inertial
            for i in range(q):
                if cable_base[i] == j:
                    G[2 * j, i] = (cl - ex0[i]) * u1[i] - (-ex1[i]) * u0[i]
                    G[2 * j + 1, i] = -((cr - ex0[i]) * u1[i] - (-ex1[i]) * u0[i])
            mu = base_c[j, BC_MU]
            if mu > 0.0:
                m = base_c[j, BC_MASS]
                for i in range(q):
                    if cable_base[i] == j:
                        G[k, i] = u0[i] - mu * u1[i]
                        G[k + 1, i] = -u0[i] - mu * u1[i]
                h[k] = mu * weight - m * accel[j]
                h[k + 1] = mu * weight + m * accel[j]
                k += 2
        for r in range(G.shape[0]):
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
def tension_rows(rho, pose, accel, exit_local, attach_local, cable_base, base_c, tipping,
                 min_length):  # pragma: no cover - compiled
    """``config_rows`` over a batch: rho (B, p), pose (B, 3), accel (B, p) -> W (B, 3, q),
    G (B, t, q), h (B, t), degenerate (B,) (t = ``n_base_rows``)."""
    B, p = rho.shape
    q = exit_local.shape[0]
    t = n_base_rows(base_c, tipping)
    W = np.empty((B, 3, q))
    G = np.zeros((B, t, q))
    h = np.zeros((B, t))
    degenerate = np.zeros(B, np.bool_)
    ex0, ex1, u0, u1 = np.empty(q), np.empty(q), np.empty(q), np.empty(q)
    for n in range(B):
        degenerate[n] = config_rows(rho[n], pose[n], accel[n], exit_local, attach_local, cable_base, base_c,
                                    tipping, min_length, W[n], G[n], h[n], ex0, ex1, u0, u1)
    return W, G, h, degenerate


@numba.njit(cache=True)
def base_row_index(base_c, j, r):  # pragma: no cover - compiled
    """Index in G of the r-th base-equilibrium row of base j (r = 0, 1 tipping; 2, 3 sliding)."""
    if r < 2:
        return 2 * j + r
    k = 2 * base_c.shape[0]
    for i in range(j):
        if base_c[i, BC_MU] > 0.0:
            k += 2
    return k + r - 2



# --- One configuration, end to end (``aws.capacity_margin``'s scalar path) -------------------------

#: Status codes of ``margin_one``, as ``aws.Status`` (OK ... FLAT); BAD_INPUT: an argument
#: outside the accepted range, for the caller's checked path to name.
_OK, _EMPTY, _SINGULAR, _DEGENERATE_CABLE, _FLAT, BAD_INPUT = 0, 1, 2, 3, 4, -1


@numba.njit(cache=True)
def _inputs_ok(rho, pose, rws, position_limit, vector_limit):  # pragma: no cover - compiled
    """The range checks of ``geometry.configuration`` and ``aws._wrenches`` (NaN fails)."""
    for j in range(rho.shape[0]):
        if not abs(rho[j]) <= position_limit:
            return False
    if not (abs(pose[0]) <= position_limit and abs(pose[1]) <= position_limit and math.isfinite(pose[2])):
        return False
    for v in range(rws.shape[0]):
        for a in range(3):
            if not abs(rws[v, a]) <= vector_limit:
                return False
    return True


@numba.njit(cache=True)
def indices_of(values, j):  # pragma: no cover - compiled
    """The indices i (ascending, int64) where values[i] == j: a base's cables or rows."""
    n = 0
    for i in range(values.shape[0]):
        if values[i] == j:
            n += 1
    out = np.empty(n, np.int64)
    n = 0
    for i in range(values.shape[0]):
        if values[i] == j:
            out[n] = i
            n += 1
    return out


@numba.njit(cache=True)
def _tension_vertices_one(G, h, tau_min, tau_max, cable_base, base_c, tipping, combos, n_combos):  # pragma: no cover
    """``aws._tension_vertices`` for a batch of one: vertices (1, V, q) and mask (1, V), the
    product of the per-base polygons in the same order (true candidates first, as ``_compact``).

    combos (p, M, k) padded row sets of each base's block, n_combos (p,) how many are used."""
    q = tau_min.shape[0]
    p = base_c.shape[0]
    verts = np.zeros((1, 1, q))
    mask = np.ones((1, 1), np.bool_)
    for j in range(p):
        cab = indices_of(cable_base, j)
        nc = cab.shape[0]
        nt = 0
        if tipping:
            nt = 4 if base_c[j, BC_MU] > 0.0 else 2
        nr = 2 * nc + nt
        C = np.zeros((1, nr, nc))
        d = np.empty((1, nr))
        for a in range(nc):
            C[0, a, a] = 1.0
            d[0, a] = tau_max[cab[a]]
            C[0, nc + a, a] = -1.0
            d[0, nc + a] = -tau_min[cab[a]]
            for r in range(nt):
                C[0, 2 * nc + r, a] = G[0, base_row_index(base_c, j, r), cab[a]]
        for r in range(nt):
            d[0, 2 * nc + r] = h[0, base_row_index(base_c, j, r)]
        M = n_combos[j]
        cmb = np.empty((M, nc), np.int64)
        for t in range(M):
            for a in range(nc):
                cmb[t, a] = combos[j, t, a]
        x, ok = _polytope_kernels.enumerate_vertices(C, d, cmb, 1e-9)
        K = 0
        for t in range(M):
            if ok[0, t]:
                K += 1
        order = np.empty(max(K, 1), np.int64)    # _compact: true candidates first (stable)
        c = 0
        for t in range(M):
            if ok[0, t]:
                order[c] = t
                c += 1
        if K == 0:
            order[0] = 0
            K = 1
        V = verts.shape[1]
        nv = np.empty((1, V * K, q))
        nm = np.empty((1, V * K), np.bool_)
        for v in range(V):
            for t in range(K):
                for i in range(q):
                    nv[0, v * K + t, i] = verts[0, v, i]
                for a in range(nc):
                    nv[0, v * K + t, cab[a]] = x[0, order[t], a]
                nm[0, v * K + t] = mask[0, v] and ok[0, order[t]]
        verts, mask = nv, nm
    return verts, mask


@numba.njit(cache=True)
def margin_one(rho, pose, accel, rws, exit_local, attach_local, cable_base, base_c, tau_min, tau_max,
               tipping, min_length, singular_tol, snap_rel, position_limit, vector_limit, allowed, pairs, combos,
               n_combos):  # pragma: no cover - compiled
    """``aws.capacity_margin`` at one configuration: (mu, status), status BAD_INPUT (mu NaN) for an
    input outside the accepted range.

    rho (p,) m, pose (3,), accel (p,) m/s^2, rws (V, 3) N / N m; the robot constants as for ``tension_rows``;
    tau_min, tau_max (4,) N; allowed, pairs as ``aws._pair_block_mask``, ``aws._fm_pairs`` for
    this row count; combos, n_combos as for ``_tension_vertices_one``. The same kernels as the
    batched path on a batch of one, in the same order: the results are bit-identical.
    """
    if not _inputs_ok(rho, pose, rws, position_limit, vector_limit):
        return np.nan, BAD_INPUT
    for j in range(accel.shape[0]):
        if not abs(accel[j]) <= ACCEL_LIMIT:
            return np.nan, BAD_INPUT
    q = tau_min.shape[0]
    p = rho.shape[0]
    W, G, h, degenerate = tension_rows(rho.reshape((1, p)), pose.reshape((1, 3)), accel.reshape((1, p)),
                                       exit_local, attach_local, cable_base, base_c, tipping, min_length)
    tmin, tmax = tau_min.reshape((1, q)), tau_max.reshape((1, q))
    A, b, d, singular, K = lifted_rows(W, G, h, tmin, tmax, singular_tol)
    if degenerate[0]:
        return -np.inf, _DEGENERATE_CABLE
    if singular[0]:
        return -np.inf, _SINGULAR
    pts = rws.reshape((1, rws.shape[0], 3))
    mu = _polytope_kernels.fm_margin(A, b, d, pts, allowed, q)[0]
    scale = 0.0                                  # aws._scale
    for i in range(q):
        s2 = W[0, 0, i] * W[0, 0, i] + W[0, 1, i] * W[0, 1, i] + W[0, 2, i] * W[0, 2, i]
        scale = max(scale, math.sqrt(s2) * max(abs(tau_max[i]), abs(tau_min[i])))
    if not mu <= 1e-9 * scale:
        return mu, _OK
    # The exact exterior pass (aws._exact_margin on a batch of one).
    tv, tmask = _tension_vertices_one(G, h, tau_min, tau_max, cable_base, base_c, tipping, combos, n_combos)
    ext, fixed = _polytope_kernels.tension_extents(tv, tmask, snap_rel)
    full = _polytope_kernels.full_dimensional(tv, tmask, W, fixed)[0]
    t = G.shape[1]
    m = 2 * q + t
    T = np.zeros((1, m, q))                      # aws._lifted_tension_rows
    e = np.empty((1, m))
    for i in range(q):
        pos = K[0, i] >= 0
        sg = 1.0 if pos else -1.0
        T[0, i, i] = sg
        T[0, q + t + i, i] = -sg
        e[0, i] = tau_max[i] if pos else -tau_min[i]
        e[0, q + t + i] = -tau_min[i] if pos else tau_max[i]
    for r in range(t):
        for i in range(q):
            T[0, q + r, i] = G[0, r, i]
        e[0, q + r] = h[0, r]
    any_v = False
    for v in range(tmask.shape[1]):
        any_v = any_v or tmask[0, v]
    st = _OK if full else _FLAT
    if not any_v:
        st = _EMPTY
    mu = _polytope_kernels.exact_fm_margin(A, b, d, pairs, pts, T, e, tv, tmask, W, fixed, ext)[0]
    if st == _OK and not math.isfinite(mu):
        st = _FLAT
    if st != _OK:
        mu = -np.inf
    return mu, st
