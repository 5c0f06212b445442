"""Fused efficiency-map lines of 4-cable robots (numba): configurations -> margin lines, one pass.

The staged path of ``planners.maps`` (``_aws_halfspaces`` + ``_lines``, then ``analytic.ats`` +
``_lines``) builds (C, 156, 3) AWS and (C, 100, 3) ATS half-space arrays per batch and folds them
into lines. ``map_lines`` computes the same per configuration, in blocks of BLOCK configurations
(``planners.maps`` runs batches in worker processes), with the same IEEE operations in the same
order:

* AWS: ``_tension_set_kernels.config_rows`` (W, unit base rows; at +A and at -A for a finite
  accel_max) and ``lifted_rows`` on the block, then ``_eliminate_fold``: the slots of
  ``_polytope_kernels.eliminate_scalar``, each half-space handed to ``_kernels.add_line`` as it is
  formed, with offset min(o(+A), o(-A)) for a finite accel_max (``maps._aws_halfspaces``: the
  normals do not depend on a_b);
* ATS where the wrench is feasible at some grid time: the rows of ``analytic.ats._lifted``
  (W^T, the active base's column, the speed bound, unit rows as ``polytope.normalise_rows``),
  then ``_eliminate_fold``;
* both pruned by ``_kernels.prune_row`` (the stages of ``fold_lines``).

The ATS geometry starts from the attachment vectors r (K, q, 2) of numpy's
``geometry.cable_geometry`` (passed in: numpy's cos / sin may differ in the last bit from the
compiled ones, and the staged ATS is numpy's); the AWS uses ``config_rows``'s own, as
``analytic.aws`` does. Results are bit-identical to the staged path
(tests/planners/test_fused_maps.py: default, friction with accel_max, asymmetric robots).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mcdpr_sim.analytic import _polytope_kernels as _pk
from mcdpr_sim.analytic import _tension_set_kernels as _tk

from . import _kernels as _k

#: Configurations per block: its scratch (~BLOCK x 156 x 3 doubles) stays in the core's cache.
BLOCK = 128


@numba.njit(cache=True)
def _ats_rows(W, u0, r, pose, rho, exit_local, cable_base, j, speed_max, v_max, min_length, zero_tol,
              A, b, d):  # pragma: no cover - compiled
    """Unit ATS rows A (m, 3) t + b (m,) lam <= d (m,), m = 2 q + 2, of one configuration, in place
    (``analytic.ats._lifted`` with one active base j, then ``polytope.normalise_rows``). r (q, 2) the
    attachment vectors of numpy's cable geometry. Returns True if a cable is degenerate.

    W and u0 are scratch (3, q), (q,): overwritten with the numpy geometry's W and u_x."""
    q = exit_local.shape[0]
    degenerate = False
    for i in range(q):                           # geometry.cable_geometry, wrench_matrix_from
        r0, r1 = r[i, 0], r[i, 1]
        v0 = (exit_local[i, 0] + rho[cable_base[i]]) - (pose[0] + r0)
        v1 = exit_local[i, 1] - (pose[1] + r1)
        length = math.sqrt(v0 * v0 + v1 * v1)
        if length < min_length:
            degenerate = True
            ux, uy = 0.0, 0.0
        else:
            ux, uy = v0 / length, v1 / length
        W[0, i], W[1, i], W[2, i] = ux, uy, r0 * uy - r1 * ux
        u0[i] = ux
    m = 2 * q + 2
    for i in range(q):                           # [-W^T, e], [W^T, -e], e = u_x on base j's cables
        ei = u0[i] * (1.0 if cable_base[i] == j else 0.0)
        for c in range(3):
            A[i, c] = -W[c, i]
            A[q + i, c] = W[c, i]
        b[i], b[q + i] = ei, -ei
        d[i], d[q + i] = speed_max[i], speed_max[i]
    for c in range(3):
        A[2 * q, c] = 0.0
        A[2 * q + 1, c] = 0.0
    b[2 * q], b[2 * q + 1] = 1.0, -1.0
    d[2 * q], d[2 * q + 1] = v_max, v_max
    for i in range(m):                           # normalise_rows: numpy sums the 4 squares left to right
        nrm = math.sqrt(A[i, 0] * A[i, 0] + A[i, 1] * A[i, 1] + A[i, 2] * A[i, 2] + b[i] * b[i])
        s = 1.0 if nrm <= zero_tol * max(1.0, abs(d[i])) else nrm
        for c in range(3):
            A[i, c] = A[i, c] / s
        b[i] = b[i] / s
        d[i] = d[i] / s
    return degenerate


@numba.njit(cache=True)
def _eliminate_fold(A, b, d, d2, two, pairs, cw, ew, box, la, lb):  # pragma: no cover - compiled
    """Fourier-Motzkin half-spaces of rows A (m, 3) w + b (m,) lam <= d (m,) folded into lines,
    without forming them: ``_polytope_kernels.eliminate_scalar``'s slots in its order, with its
    operations (unit normal x / |x|, offset o / |x|, the degenerate-normal and empty tests), each
    used slot passed on to ``_kernels.add_line`` with w = cw + ew x. With ``two``, the offset is
    min(o(d), o(d2)) (the worst case over +-A: the normals do not depend on d) and either offset
    vector can make the set empty. Returns (lines nl in la, lb, x_lo, x_hi, bad)."""
    m = A.shape[0]
    nl = 0
    x_lo, x_hi = -np.inf, np.inf
    bad = False
    for r in range(m + pairs.shape[0]):
        if r < m:
            if abs(b[r]) > _pk.ZERO_TOL:
                continue
            x0, x1, x2 = A[r, 0], A[r, 1], A[r, 2]
            off, off2, scale, off_scale, off_scale2 = d[r], d2[r], 1.0, 1.0, 1.0
        else:
            i, j = pairs[r - m, 0], pairs[r - m, 1]
            bi, bj = b[i], b[j]
            if not (bi > _pk.ZERO_TOL and bj < -_pk.ZERO_TOL):
                continue
            s2 = 0.0
            y, z = -bj * A[i, 0], bi * A[j, 0]
            x0 = y + z
            s2 += y * y + z * z
            y, z = -bj * A[i, 1], bi * A[j, 1]
            x1 = y + z
            s2 += y * y + z * z
            y, z = -bj * A[i, 2], bi * A[j, 2]
            x2 = y + z
            s2 += y * y + z * z
            off, scale = -bj * d[i] + bi * d[j], math.sqrt(s2)
            off_scale = abs(bj * d[i]) + abs(bi * d[j])
            off2 = -bj * d2[i] + bi * d2[j]
            off_scale2 = abs(bj * d2[i]) + abs(bi * d2[j])
        nrm = 0.0
        nrm += x0 * x0
        nrm += x1 * x1
        nrm += x2 * x2
        nrm = math.sqrt(nrm)
        if nrm <= _pk.DEGENERATE_NORMAL * scale:     # 0 <= off: dropped, or the set is empty
            if off < -_pk.ZERO_TOL * off_scale or (two and off2 < -_pk.ZERO_TOL * off_scale2):
                bad = True
            continue
        o = off / nrm
        if two:
            o = min(o, off2 / nrm)
        nl, x_lo, x_hi, bad = _k.add_line(o, x0 / nrm, x1 / nrm, x2 / nrm, cw, ew, box, la, lb, nl, x_lo, x_hi,
                                          bad)
    return nl, x_lo, x_hi, bad


@numba.njit(cache=True)
def _block(n0, nb, out, dst, kk, rr, grid, rho_fixed, j, pose, r_np, c, e, v, rws_box, rts_box, x_mu, x_nu, accel_max,
           exit_local, attach_local, cable_base, base_c, tau_min, tau_max, min_length, singular_tol, aws_pairs,
           speed_max, v_max, ats_pairs, zero_tol, pieces, rtol):  # pragma: no cover - compiled
    """Configurations n0 .. n0 + nb - 1 of ``map_lines``, written into rows dst[n] of its outputs ``out``
    (the kept lines through scratch rows: a row of ``out`` may be narrower than the slots, its count
    is recorded all the same; ``map_lines_into`` checks it against the width)."""
    a_mu, b_mu, n_mu, lo_mu, hi_mu, a_nu, b_nu, n_nu, lo_nu, hi_nu = out
    q = exit_local.shape[0]
    p = rho_fixed.shape[0]
    t = _tk.n_base_rows(base_c, True)
    S_mu = 8 + t + aws_pairs.shape[0]            # the slots (map_lines' widths; out's rows may be narrower)
    S_nu = 2 * q + 2 + ats_pairs.shape[0]
    m_ats = 2 * q + 2
    worst = not math.isinf(accel_max)
    W = np.empty((nb, 3, q))
    G = np.zeros((nb, t, q))
    h = np.zeros((nb, t))
    h_lo = np.zeros((nb, t))
    G_lo = np.zeros((t, q))
    W_lo = np.empty((3, q))
    degenerate = np.zeros(nb, np.bool_)
    tmin = np.empty((nb, q))
    tmax = np.empty((nb, q))
    ex0, ex1, u0, u1 = np.empty(q), np.empty(q), np.empty(q), np.empty(q)
    rho = np.empty(p)
    acc = np.zeros(p)
    acc_lo = np.zeros(p)
    if worst:
        acc[j] = accel_max
        for i in range(p):
            acc_lo[i] = -acc[i]                  # numpy's -acc: -0.0 on the other bases
    for i in range(nb):
        n = n0 + i
        for a_ in range(p):
            rho[a_] = rho_fixed[a_]
        rho[j] = grid[rr[n]]
        ps = pose[kk[n]]
        degenerate[i] = _tk.config_rows(rho, ps, acc, exit_local, attach_local, cable_base, base_c, True,
                                        min_length, W[i], G[i], h[i], ex0, ex1, u0, u1)
        if worst:                                # W and G do not depend on a_b: only h is kept
            G_lo[:, :] = 0.0
            _tk.config_rows(rho, ps, acc_lo, exit_local, attach_local, cable_base, base_c, True, min_length,
                            W_lo, G_lo, h_lo[i], ex0, ex1, u0, u1)
        for a_ in range(q):
            tmin[i, a_], tmax[i, a_] = tau_min[a_], tau_max[a_]
    A, bb, d, singular, _ = _tk.lifted_rows(W, G, h, tmin, tmax, singular_tol)
    d_lo = d
    if worst:
        d_lo = d.copy()
        for i in range(nb):
            if not singular[i]:
                for r_ in range(t):
                    d_lo[i, 4 + r_] = h_lo[i, r_]          # lifted_rows: the base rows' offsets are h
    la, lb, f, edges, s1 = _k.fold_scratch(max(S_mu, S_nu), pieces)
    sa, sb = np.empty(max(S_mu, S_nu)), np.empty(max(S_mu, S_nu))
    w_mu, w_nu = a_mu.shape[1], a_nu.shape[1]
    At = np.empty((m_ats, 3))
    bt = np.empty(m_ats)
    dt = np.empty(m_ats)
    Wt = np.empty((3, q))
    ut = np.empty(q)
    zero3 = np.zeros(3)
    for i in range(nb):
        n = n0 + i
        k = kk[n]
        nl, x_lo, x_hi, bad = _eliminate_fold(A[i], bb[i], d[i], d_lo[i], worst, aws_pairs, c[k], e[k], rws_box,
                                              la, lb)
        bad = bad or singular[i] or degenerate[i]
        o = dst[n]
        cnt, lo_mu[o], hi_mu[o] = _k.prune_row(la, lb, nl, x_lo, x_hi, bad, x_mu[0], x_mu[1], 2, pieces, rtol,
                                               f, edges, s1, sa, sb)
        n_mu[o] = cnt
        for l in range(min(cnt, w_mu)):
            a_mu[o, l], b_mu[o, l] = sa[l], sb[l]
        # nu only matters where the wrench is feasible at some grid time (maps._work).
        if not lo_mu[o] <= hi_mu[o]:
            n_nu[o], lo_nu[o], hi_nu[o] = 0, np.inf, -np.inf
            continue
        for a_ in range(p):
            rho[a_] = rho_fixed[a_]
        rho[j] = grid[rr[n]]
        deg = _ats_rows(Wt, ut, r_np[k], pose[k], rho, exit_local, cable_base, j, speed_max, v_max, min_length,
                        zero_tol, At, bt, dt)
        nl, x_lo, x_hi, bad = _eliminate_fold(At, bt, dt, dt, False, ats_pairs, zero3, v[k], rts_box, la, lb)
        cnt, lo_nu[o], hi_nu[o] = _k.prune_row(la, lb, nl, x_lo, x_hi, bad or deg, x_nu[0], x_nu[1], 1, pieces,
                                               rtol, f, edges, s1, sa, sb)
        n_nu[o] = cnt
        for l in range(min(cnt, w_nu)):
            a_nu[o, l], b_nu[o, l] = sa[l], sb[l]


@numba.njit(cache=True)
def _outputs(C, S_mu, S_nu):  # pragma: no cover - compiled
    """``map_lines``'s outputs, initialised as ``_lines`` pads (a +inf, b 0; nu empty where not computed)."""
    return (np.full((C, S_mu), np.inf), np.zeros((C, S_mu)), np.zeros(C, np.int64), np.empty(C), np.empty(C),
            np.full((C, S_nu), np.inf), np.zeros((C, S_nu)), np.zeros(C, np.int64), np.full(C, np.inf),
            np.full(C, -np.inf))


@numba.njit(cache=True)
def map_lines(kk, rr, grid, rho_fixed, j, pose, r_np, c, e, v, rws_box, rts_box, x_mu, x_nu, accel_max,
              exit_local, attach_local, cable_base, base_c, tau_min, tau_max, min_length, singular_tol,
              aws_pairs, speed_max, v_max, ats_pairs, zero_tol, pieces, rtol):  # pragma: no cover - compiled
    """mu and nu lines of configurations (k = kk[n], rho_2 = grid[rr[n]]) of a 4-cable robot.

    rho_fixed (p,) m the other bases, j the active base; pose (K, 3), r_np (K, q, 2) numpy's
    attachment vectors per path point; c, e (K, 3) and v (K, 3) the required wrench c + e x and
    twist v y; boxes (3,); x_mu, x_nu (2,) the x ranges of the time grid; accel_max m/s^2 (inf:
    quasi-static); the robot constants as for ``config_rows``; aws_pairs, ats_pairs the
    elimination pairs; zero_tol ``polytope.ZERO_TOL``; pieces, rtol the pruning parameters.
    Returns (a, b, count, x_lo, x_hi) for mu (width: the AWS slots) and for nu (the ATS slots),
    as ``_lines`` gives them before trimming; nu is empty (count 0, lo inf, hi -inf) where mu is.
    """
    C = kk.shape[0]
    out = _outputs(C, 8 + _tk.n_base_rows(base_c, True) + aws_pairs.shape[0],
                   2 * exit_local.shape[0] + 2 + ats_pairs.shape[0])
    dst = np.arange(C)
    for n0 in range(0, C, BLOCK):
        _block(n0, min(BLOCK, C - n0), out, dst, kk, rr, grid, rho_fixed, j, pose, r_np, c, e, v, rws_box, rts_box,
               x_mu, x_nu, accel_max, exit_local, attach_local, cable_base, base_c, tau_min, tau_max, min_length,
               singular_tol, aws_pairs, speed_max, v_max, ats_pairs, zero_tol, pieces, rtol)
    return out


@numba.njit(cache=True)
def map_lines_into(out, N, kk, rr, grid, rho_fixed, j, pose, r_np, c, e, v, rws_box, rts_box, x_mu, x_nu, accel_max,
                   exit_local, attach_local, cable_base, base_c, tau_min, tau_max, min_length, singular_tol,
                   aws_pairs, speed_max, v_max, ats_pairs, zero_tol, pieces, rtol):  # pragma: no cover - compiled
    """``map_lines`` written straight into the cells' rows of the maps' layout: configuration n goes
    to row kk[n] N + rr[n] of ``out`` = (a_mu (K N, L_mu), b_mu, count_mu (K N,), lo_mu, hi_mu, and the
    same for nu), the first min(count, L) kept lines of each row (the slots beyond are left as they
    are: ``compact_lines`` pads them). Used by ``planners.maps`` with ``out`` in memory shared by the
    worker processes. Returns the largest counts (mu, nu) of these configurations: beyond L, the
    caller recomputes another way."""
    C = kk.shape[0]
    dst = np.empty(C, np.int64)
    for n in range(C):
        dst[n] = kk[n] * N + rr[n]
    for n0 in range(0, C, BLOCK):
        _block(n0, min(BLOCK, C - n0), out, dst, kk, rr, grid, rho_fixed, j, pose, r_np, c, e, v, rws_box, rts_box,
               x_mu, x_nu, accel_max, exit_local, attach_local, cable_base, base_c, tau_min, tau_max, min_length,
               singular_tol, aws_pairs, speed_max, v_max, ats_pairs, zero_tol, pieces, rtol)
    m_mu, m_nu = 0, 0
    for n in range(C):
        m_mu = max(m_mu, out[2][dst[n]])
        m_nu = max(m_nu, out[7][dst[n]])
    return m_mu, m_nu


@numba.njit(cache=True)
def compact_lines(a, b, count, lo, hi, n_comp, N, W, L, n_lines):  # pragma: no cover - compiled
    """Rows of width W (flat a, b (K N W,)) -> rows of width L <= W in place, as ``build_maps`` assembles
    them: a cell r < n_comp[k] keeps its count[k N + r] lines, then +inf / 0; a cell beyond the reach is
    all +inf / 0 with lo +inf, hi -inf. Row i moves from i W to i L <= i W, in increasing i: nothing is
    overwritten before it is read. n_lines (K,) gets each point's largest count of finite a."""
    K = n_comp.shape[0]
    for k in range(K):
        m = 0
        for r in range(N):
            i = k * N + r
            s, d = i * W, i * L
            if r < n_comp[k]:
                cnt = count[i]
                fin = 0
                for l in range(cnt):
                    a[d + l], b[d + l] = a[s + l], b[s + l]
                    fin += 1 if math.isfinite(a[d + l]) else 0
                m = max(m, fin)                  # build_maps counts the finite a of each cell
                for l in range(cnt, L):
                    a[d + l], b[d + l] = np.inf, 0.0
            else:
                for l in range(L):
                    a[d + l], b[d + l] = np.inf, 0.0
                lo[i], hi[i] = np.inf, -np.inf
        n_lines[k] = m
