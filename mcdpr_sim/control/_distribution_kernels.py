"""Compiled scalar tension distribution (numba): the closed form of ``tension.solve_closed_form``
for one configuration, checked against the batched numpy closed form and the QP in the tests.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mcdpr_sim.analytic._tension_set_kernels import _det3, config_rows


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

