"""Compiled closed-loop step (numba): state checks, computed-torque PD, tension distribution and
actuator commands of one control step in one call, and the record of what the step applied
(``sim.runner``'s fused loop).

The same operations, in the same order, as the per-step Python path (``sim.runner`` with
``SimOptions(fused=False)``: ``Controller.wrench``, ``FastDistributor``, ``frames.tension_to_ctrl``,
``controller.drive_command``, ``_FootForces``, ``mj_geomDistance``'s plane-sphere distance), so the
two give bit-identical logs (``tests/sim/test_fused_loop.py``).

A numba call costs about 0.1-0.2 us per argument (typing and unboxing each array), more than the
arithmetic of a step: the constants are therefore packed into one int64 and one float64 array
(``pack_constants``, the layout in ``H_*``), and the per-step logs into three matrices:

* ``S`` (N, nq + nv): the measured state, qpos then qvel, copied at each step (the log's qpos and
  state columns come from it).
* ``R`` (N, 11 + 3 p + 9) references per step: pose_ref (3), twist_ref (3), w_ff (3), mass,
  inertia, rho_ref (p), rho_dot_ref (p), base_accel (p; the distribution's, zeros when
  quasi-static), xfrc_applied row (6; the scenario's external load in MuJoCo's frame), the
  platform's reference acceleration (3; the winch controller's feedforward).
* ``rec`` (N, 9 + q + 3 p) the step's outputs: w_cmd (3), w_dist (3), residual, tau (q), status,
  active bitmask (bit i: row i of ``tension.row_names``; exact in a float64 for m <= 53 rows), and
  per base the wheel drive's applied force, traction limit and whether it bound (friction-held
  active bases; ``sim.runner._Wheels.command``), and per cable (elastic cables) the winch
  controller's drum torque, its drum speed reference, the cable's 1 / free length (its spring's
  ctrl) and whether the drive's speed limit cut the torque (``WinchDrive.step``).
* ``meas`` (N, 2 q + 3 F) what the step applied: tensions (q), lengths (q), foot normal forces
  (F), foot clearances (F), foot tangential forces (F; with wheels).
"""

# The explicit comparisons (``a if a > b else b``) are the Python loop's, kept instead of min / max
# so that ties and NaN go the same way in both loops.
# ruff: noqa: FURB136, PLR1730

from __future__ import annotations

import math

import numba
import numpy as np

from mcdpr_sim.control._distribution_kernels import closed_form_config

#: Return codes of ``control_step`` (the runner turns 1-4 and 6 into a ``Stop``, 5 into the numpy path).
OK, NON_FINITE, DIVERGING, FALLEN, BAD_WRENCH, DECLINED, WARNING = 0, 1, 2, 3, 4, 5, 6

#: Column offsets of ``R`` and ``rec`` (module doc; rec's status and mask at REC_TAU + q, + q + 1).
R_POSE, R_TWIST, R_WFF, R_MASS, R_INERTIA, R_RHO = 0, 3, 6, 9, 10, 11
REC_WCMD, REC_WDIST, REC_RES, REC_TAU = 0, 3, 6, 7

#: Header slots of the int constants ``Ci``: counts and flags, then offsets (into Ci for index
#: arrays, into Cf for float arrays).
(H_BODY, H_FEXT, H_CTRL, H_ND, H_Q, H_P, H_M, H_TIP, H_F, H_FLOOR, H_CLEAR, H_FORCES, H_PYR,
 H_PQ, H_PV, H_BX, H_BT, H_ACT, H_DJ, H_DA, H_TEN, H_FEET, H_CB, H_COMBOS, H_NCOMBOS, H_CBOX, H_NCBOX,
 H_FOOTOF, H_DR, H_EXIT, H_ATT, H_BASEC, H_TMIN, H_TMAX, H_REF, H_FR, H_NW, H_BV, H_WI, H_WF, H_N0,
 H_WINCH, H_STRETCH, H_FFC, H_FFI, H_WROWS, H_CKJ, H_CKF, H_WCF, H_WDF) = range(50)
N_HEADER = 50
#: ``forces`` modes of ``record_step``: none (the caller's), normal forces, normal and tangential.
FORCES_NONE, FORCES_NORMAL, FORCES_TANGENTIAL = 0, 1, 2
#: Scalar slots of the float constants ``Cf``.
C_KP, C_KD, C_MAX_SPEED, C_MAX_SPEED2, C_STOP_TILT, C_MARGIN, C_MIN_LENGTH, C_SINGULAR, C_PARALLEL, C_ACTIVE, \
    C_FEAS = 0, 3, 6, 7, 8, 9, 10, 11, 12, 13, 14
N_SCALARS = 15


def ref_columns(p: int) -> int:
    """Columns of ``R`` for p bases."""
    return 11 + 3 * p + 9


def rec_columns(q: int, p: int) -> int:
    """Columns of ``rec`` for q cables and p bases."""
    return REC_TAU + q + 2 + 3 * p + 4 * q


def pack_constants(counts: dict, index: dict, scalars: list, floats: dict) -> tuple[np.ndarray, np.ndarray]:
    """(Ci int64, Cf float64) of the layout above.

    counts : body, has_fext, write_ctrl, n_drives, q, p, m, tipping, F, floor, clearance, forces,
        pyramidal, n_wheels (ints or bools); index : pq, pv, bx, bt, act, drive_base,
        drive_actuator, ten, feet, cable_base, combos, combos_box, foot_of, bv, wheels (int
        arrays; wheels: per wheel drive [base, actuator, n_cables, n_feet, cables, exit sites,
        attachment sites, feet]); scalars : the N_SCALARS floats (kp (3), kd (3), max_speed,
        max_speed ** 2, stop_tilt, margin, min_length, singular_tol, parallel_tol, active_tol,
        feas_tol); floats : drive_ratio, exit_local, attach_local, base_c, tau_min, tau_max, ref,
        foot_radius, wheels (per wheel drive [mass, kp, kv, force_max, mu_f]), normal0 (the
        feet's normal forces at the initial state) (float arrays). Elastic cables (``winch``
        = 1) add the counts stretch, friction_ff, inertia_ff (``WinchGains``), the index
        winch_rows (per cable [spring actuator, motor actuator, drum qpos, drum dof]) and
        cable_j (the cables' bases), and the floats kinematics (``CableKinematics._cables``' ex,
        ey, bx, by), winch_controller (``WinchController._cables``) and winch_drive
        (``WinchDrive._consts``), per cable.
    """
    head = np.zeros(N_HEADER, np.int64)
    for slot, key in ((H_BODY, "body"), (H_FEXT, "has_fext"), (H_CTRL, "write_ctrl"), (H_ND, "n_drives"),
                      (H_Q, "q"), (H_P, "p"), (H_M, "m"), (H_TIP, "tipping"), (H_F, "F"), (H_FLOOR, "floor"),
                      (H_CLEAR, "clearance"), (H_FORCES, "forces"), (H_PYR, "pyramidal")):
        head[slot] = int(counts[key])
    ints, at = [head], N_HEADER
    for slot, key in ((H_PQ, "pq"), (H_PV, "pv"), (H_BX, "bx"), (H_BT, "bt"), (H_ACT, "act"), (H_DJ, "drive_base"),
                      (H_DA, "drive_actuator"), (H_TEN, "ten"), (H_FEET, "feet"), (H_CB, "cable_base"),
                      (H_COMBOS, "combos"), (H_CBOX, "combos_box"), (H_FOOTOF, "foot_of"), (H_BV, "bv"),
                      (H_WI, "wheels"), (H_WROWS, "winch_rows"), (H_CKJ, "cable_j")):
        a = np.asarray(index.get(key, ()), np.int64)
        head[slot] = at
        ints.append(a.reshape(-1))
        at += a.size
    head[H_NCOMBOS], head[H_NCBOX] = len(index["combos"]), len(index["combos_box"])
    head[H_NW] = int(counts["n_wheels"])
    for slot, key in ((H_WINCH, "winch"), (H_STRETCH, "stretch"), (H_FFC, "friction_ff"), (H_FFI, "inertia_ff")):
        head[slot] = int(counts.get(key, 0))
    fl, at = [np.asarray(scalars, float)], N_SCALARS
    assert len(scalars) == N_SCALARS
    for slot, key in ((H_DR, "drive_ratio"), (H_EXIT, "exit_local"), (H_ATT, "attach_local"), (H_BASEC, "base_c"),
                      (H_TMIN, "tau_min"), (H_TMAX, "tau_max"), (H_REF, "ref"), (H_FR, "foot_radius"),
                      (H_WF, "wheels"), (H_N0, "normal0"), (H_CKF, "kinematics"), (H_WCF, "winch_controller"),
                      (H_WDF, "winch_drive")):
        a = np.asarray(floats.get(key, ()), float)
        head[slot] = at
        fl.append(a.reshape(-1))
        at += a.size
    return np.ascontiguousarray(np.concatenate(ints)), np.ascontiguousarray(np.concatenate(fl))


@numba.njit(cache=True)
def _wrap(a):  # pragma: no cover - compiled
    """``controller.wrap_angle``: (a + pi) % (2 pi) - pi, Python's float modulo."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True)
def control_step(n, qpos, qvel, ctrl, xfrc, warn, sxpos, S, R, rec, meas, Ci, Cf):  # pragma: no cover
    """Step n of the loop, up to (not including) ``mj_step``; returns a code (module constants).

    First the MuJoCo warnings of the previous step (``warn``, data.warning.number: WARNING),
    then the measured state is copied into S[n] and checked (NON_FINITE, DIVERGING, FALLEN; the
    same tests as the Python loop), then the commanded wrench (``Controller.wrench``: BAD_WRENCH
    when not finite), the drives' ctrl, the external load, the distribution
    (``closed_form_config``; DECLINED: the caller takes the numpy path and sets the tension ctrl)
    and the tension ctrl (unless the header says the winch controller takes the tensions), then
    the wheel drives (``wheel_drives``).
    """
    for i in range(warn.shape[0]):
        if warn[i] != 0:
            return WARNING
    nq, nv = qpos.shape[0], qvel.shape[0]
    row = S[n]
    sq, s2 = 0.0, 0.0
    for i in range(nq):
        row[i] = qpos[i]
        sq += qpos[i] * qpos[i]
    for i in range(nv):
        row[nq + i] = qvel[i]
        s2 += qvel[i] * qvel[i]
    if not math.isfinite(sq + s2):
        for i in range(nq + nv):
            if not math.isfinite(row[i]):
                return NON_FINITE
    if s2 > Cf[C_MAX_SPEED2] * 0.999:
        vmax = 0.0
        for i in range(nv):
            vmax = max(vmax, abs(row[nq + i]))
        if vmax > Cf[C_MAX_SPEED]:
            return DIVERGING
    q, p, nd, m_rows = Ci[H_Q], Ci[H_P], Ci[H_ND], Ci[H_M]
    tilt = 0.0
    for j in range(p):
        tilt = max(tilt, abs(row[Ci[Ci[H_BT] + j]]))
    if tilt > Cf[C_STOP_TILT]:
        return FALLEN
    r = R[n]
    pose = np.empty(3)
    twist = np.empty(3)
    for i in range(3):
        pose[i] = row[Ci[Ci[H_PQ] + i]]
        twist[i] = row[nq + Ci[Ci[H_PV] + i]]
    rho = np.empty(p)
    accel = np.empty(p)
    for j in range(p):
        rho[j] = row[Ci[Ci[H_BX] + j]]
        accel[j] = r[R_RHO + 2 * p + j]
    # Controller.wrench, element by element in the same order.
    m, inertia = r[R_MASS], r[R_INERTIA]
    e0 = r[R_POSE] - pose[0]
    e1 = r[R_POSE + 1] - pose[1]
    e2 = _wrap(r[R_POSE + 2] - pose[2])
    a0 = Cf[C_KP] * e0 + Cf[C_KD] * (r[R_TWIST] - twist[0])
    a1 = Cf[C_KP + 1] * e1 + Cf[C_KD + 1] * (r[R_TWIST + 1] - twist[1])
    a2 = Cf[C_KP + 2] * e2 + Cf[C_KD + 2] * (r[R_TWIST + 2] - twist[2])
    w = np.empty(3)
    w[0] = r[R_WFF] + m * a0
    w[1] = r[R_WFF + 1] + m * a1
    w[2] = r[R_WFF + 2] + inertia * a2
    rc = rec[n]
    for i in range(3):
        rc[REC_WCMD + i] = w[i]
    if not (math.isfinite(w[0]) and math.isfinite(w[1]) and math.isfinite(w[2])):
        return BAD_WRENCH
    for d in range(nd):                                # controller.drive_command
        j = Ci[Ci[H_DJ] + d]
        ctrl[Ci[Ci[H_DA] + d]] = r[R_RHO + j] + Cf[Ci[H_DR] + d] * r[R_RHO + p + j]
    if Ci[H_FEXT]:
        o = R_RHO + 3 * p
        for i in range(6):
            xfrc[Ci[H_BODY], i] = r[o + i]
    o = Ci[H_EXIT]
    exit_local = Cf[o:o + 2 * q].reshape((q, 2))
    o = Ci[H_ATT]
    attach_local = Cf[o:o + 2 * q].reshape((q, 2))
    o = Ci[H_BASEC]
    base_c = Cf[o:o + 7 * p].reshape((p, 7))
    o = Ci[H_COMBOS]
    combos = Ci[o:o + 4 * Ci[H_NCOMBOS]].reshape((Ci[H_NCOMBOS], 4))
    o = Ci[H_CBOX]
    combos_box = Ci[o:o + 4 * Ci[H_NCBOX]].reshape((Ci[H_NCBOX], 4))
    out = np.empty(7 + m_rows)
    st, res, _, msk = closed_form_config(rho, pose, accel, w, Cf[Ci[H_REF]:Ci[H_REF] + q], exit_local, attach_local,
                                         Ci[Ci[H_CB]:Ci[H_CB] + q], base_c, Cf[Ci[H_TMIN]:Ci[H_TMIN] + q],
                                         Cf[Ci[H_TMAX]:Ci[H_TMAX] + q], Ci[H_TIP] != 0, Cf[C_MARGIN],
                                         Cf[C_MIN_LENGTH], Cf[C_SINGULAR], Cf[C_PARALLEL], Cf[C_ACTIVE], Cf[C_FEAS],
                                         combos, combos_box, out)
    if st < 0:
        return DECLINED
    for i in range(3):
        rc[REC_WDIST + i] = out[4 + i]
    rc[REC_RES] = res
    for i in range(q):
        rc[REC_TAU + i] = out[i]
    rc[REC_TAU + q] = st
    rc[REC_TAU + q + 1] = msk
    if Ci[H_CTRL]:
        for i in range(q):                             # frames.tension_to_ctrl: the identity
            ctrl[Ci[Ci[H_ACT] + i]] = out[i]
    if Ci[H_NW]:
        wheel_drives(n, row, nq, r, rc, out, ctrl, sxpos, meas, Ci, Cf)
    if Ci[H_WINCH]:
        winch_control(row, nq, r, rc, out, ctrl, Ci, Cf)
    return OK


@numba.njit(cache=True)
def _mul(x, y):  # pragma: no cover - compiled
    """x y as an exact (hi, lo) pair (Dekker's product: Veltkamp splitting, no fma)."""
    z = x * y
    t = 134217729.0 * x
    xh = t - (t - x)
    xl = x - xh
    t = 134217729.0 * y
    yh = t - (t - y)
    yl = y - yh
    return z, (((xh * yh - z) + xh * yl) + xl * yh) + xl * yl


@numba.njit(cache=True)
def py_hypot(a, b):  # pragma: no cover - compiled
    """CPython's ``math.hypot(a, b)`` (``vector_norm`` in mathmodule.c: correctly rounded, not libm's
    ``hypot``, which differs in the last bit for about 0.6 % of arguments): the same algorithm, so
    the compiled cable lengths equal ``CableKinematics.lists``' bit for bit (tested on 5 million
    random pairs over 600 decades and in the fused-loop tests)."""
    a, b = abs(a), abs(b)
    mx = 0.0
    if a > mx:
        mx = a
    if b > mx:
        mx = b
    if math.isinf(mx):
        return mx
    if math.isnan(a) or math.isnan(b):
        return math.nan
    if mx == 0.0:
        return mx
    _, e = math.frexp(mx)
    if e < -1023:
        tiny = 2.2250738585072014e-308                 # DBL_MIN: subnormals to normals
        return tiny * py_hypot(a / tiny, b / tiny)
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for x in (a, b):
        x *= scale
        hi, lo = _mul(x, x)
        sm = csum + hi
        frac2 += (csum - sm) + hi
        csum = sm
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _mul(-h, h)
    sm = csum + hi
    frac2 += (csum - sm) + hi
    csum = sm
    frac1 += lo
    x = csum - 1.0 + (frac1 + frac2)
    h += x / (2.0 * h)
    return h / scale


@numba.njit(cache=True)
def winch_control(row, nq, r, rc, tau, ctrl, Ci, Cf):  # pragma: no cover - compiled
    """Elastic cables, the same operations as the Python loop's ``CableKinematics.lists`` (planned
    cable lengths, rates and accelerations at the measured base positions, the reference pose,
    twist, base speeds and acceleration, no base acceleration), ``_Winches.angles_speeds`` and
    ``WinchController.torque_lists`` (drum torques and speed references for the tensions tau),
    and the first part of ``WinchDrive.step`` (the cables' ctrl 1 / L from the drums' qpos);
    torques, speed references and 1 / L written to rc."""
    q, p = Ci[H_Q], Ci[H_P]
    o_w = REC_TAU + q + 2 + 3 * p
    x, y, phi = r[R_POSE], r[R_POSE + 1], r[R_POSE + 2]
    vx, vy, w = r[R_TWIST], r[R_TWIST + 1], r[R_TWIST + 2]
    oa = R_RHO + 3 * p + 6
    ax, ay, al = r[oa], r[oa + 1], r[oa + 2]
    c, s = math.cos(phi), math.sin(phi)
    stretch, ff_c, ff_i = Ci[H_STRETCH] != 0, Ci[H_FFC] != 0, Ci[H_FFI] != 0
    for i in range(q):
        k = Ci[H_CKF] + 4 * i
        ex, ey, bx, by = Cf[k], Cf[k + 1], Cf[k + 2], Cf[k + 3]
        j = Ci[Ci[H_CKJ] + i]
        rho_j, rho_dot_j = row[Ci[Ci[H_BX] + j]], r[R_RHO + p + j]
        # CableKinematics.lists
        rx, ry = c * bx - s * by, s * bx + c * by
        dx, dy = ex + rho_j - x - rx, ey - y - ry
        ln = py_hypot(dx, dy)
        if ln == 0.0:
            L, Ld, Ldd = 0.0, 0.0, 0.0
        else:
            ux, uy = dx / ln, dy / ln
            wx, wy = rho_dot_j - (vx - w * ry), -(vy + w * rx)
            gx = 0.0 - (ax - al * ry - w * w * rx)
            gy = -(ay + al * rx - w * w * ry)
            uv = ux * wx + uy * wy
            L, Ld, Ldd = ln, uv, ux * gx + uy * gy + (wx * wx + wy * wy - uv * uv) / ln
        # _Winches.angles_speeds (the drum's qpos and qvel over the controller's radius)
        kw = Ci[H_WROWS] + 4 * i
        kc = Ci[H_WCF] + 10 * i
        rr, L0, EA, inertia, cf, tmax = Cf[kc], Cf[kc + 1], Cf[kc + 2], Cf[kc + 3], Cf[kc + 4], Cf[kc + 5]
        kd_num, kp_num, cap = Cf[kc + 7], Cf[kc + 8], Cf[kc + 9]
        kd_ = Ci[H_WDF] + 8 * i
        r_drum = Cf[kd_]
        th = row[Ci[kw + 2]] / r_drum
        om = row[nq + Ci[kw + 3]] / r_drum
        # WinchController._loop
        t_i = tau[i] if tau[i] > 0.0 else 0.0
        sc = EA / (EA + t_i) if stretch else 1.0
        L_ref = sc * L
        th_ref = (L0 - L_ref) / rr
        w_ref = -sc * Ld / rr
        kd = kd_num / math.sqrt(L_ref) - cf
        kd = 0.0 if kd < 0.0 else (cap if kd > cap else kd)
        t = rr * t_i + kd * (w_ref - om) + kp_num / L_ref * (th_ref - th) - inertia * (Ldd if ff_i else 0.0) / rr
        if ff_c:
            t += cf * w_ref
        rc[o_w + i] = tmax if t > tmax else (-tmax if t < -tmax else t)
        rc[o_w + q + i] = w_ref
        # WinchDrive.step, first loop: the cable's ctrl 1 / L
        inv_L = 1.0 / (Cf[kd_ + 1] - row[Ci[kw + 2]])
        ctrl[Ci[kw]] = inv_L
        rc[o_w + 2 * q + i] = inv_L


@numba.njit(cache=True)
def winch_limits(ctrl, force, qvel, rc, Ci, Cf):  # pragma: no cover - compiled
    """``WinchDrive.step`` between ``mj_step1`` + ``mj_fwdActuation`` and ``mj_step2``: the drive's
    speed limit, then the motor's torque limit, on the torques in rc (the same operations); the
    motors' ctrl set and whether the speed limit cut each torque written to rc."""
    q, p = Ci[H_Q], Ci[H_P]
    o_w = REC_TAU + q + 2 + 3 * p
    for i in range(q):
        kw = Ci[H_WROWS] + 4 * i
        sa, ma, da = Ci[kw], Ci[kw + 1], Ci[kw + 3]
        kd_ = Ci[H_WDF] + 8 * i
        r, m_dt, cs, b_L, vmax, tmax, brk = (Cf[kd_], Cf[kd_ + 2], Cf[kd_ + 3], Cf[kd_ + 4], Cf[kd_ + 5],
                                             Cf[kd_ + 6], Cf[kd_ + 7])
        T, v = force[sa], qvel[da]
        damp = b_L * rc[o_w + 2 * q + i] if 0.0 < T < brk else 0.0
        gain = m_dt + cs + damp
        load = T + cs * v
        hi = r * (load + gain * (vmax - v))
        lo = r * (load + gain * (-vmax - v))
        t = rc[o_w + i]
        tl = hi if t > hi else (lo if t < lo else t)
        rc[o_w + 3 * q + i] = 1.0 if tl != t else 0.0
        ctrl[ma] = tmax if tl > tmax else (-tmax if tl < -tmax else tl)


@numba.njit(cache=True)
def wheel_drives(n, row, nq, r, rc, tau, ctrl, sxpos, meas, Ci, Cf):  # pragma: no cover - compiled
    """``sim.runner._Wheels.command`` (with ``WheelDrive.force``) for step n, the same operations:
    the drive force from the PD, the reference acceleration and the cables' horizontal pull
    (tensions tau, MuJoCo's site positions), clamped to force_max, then to the traction limit
    mu_f N (N: the base's foot normal forces of the previous step, meas[n - 1], or the initial
    state's); ctrl set, applied force, limit and whether it bound written to rc. Python's
    min / max semantics (the first argument on ties) kept by the explicit comparisons."""
    q, p = Ci[H_Q], Ci[H_P]
    o_df = REC_TAU + q + 2
    ip, fp = Ci[H_WI], Ci[H_WF]
    for _ in range(Ci[H_NW]):
        j, act, ncab, nfeet = Ci[ip], Ci[ip + 1], Ci[ip + 2], Ci[ip + 3]
        mass, kp, kv, fmax, mu = Cf[fp], Cf[fp + 1], Cf[fp + 2], Cf[fp + 3], Cf[fp + 4]
        pull = 0.0
        for c in range(ncab):
            i, e, a = Ci[ip + 4 + c], Ci[ip + 4 + ncab + c], Ci[ip + 4 + 2 * ncab + c]
            v0, v1, v2 = sxpos[e, 0] - sxpos[a, 0], sxpos[e, 1] - sxpos[a, 1], sxpos[e, 2] - sxpos[a, 2]
            pull += tau[i] * v0 / math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        rho, rho_dot = row[Ci[Ci[H_BX] + j]], row[nq + Ci[Ci[H_BV] + j]]
        f = pull + mass * (r[R_RHO + 2 * p + j] + kv * (r[R_RHO + p + j] - rho_dot) + kp * (r[R_RHO + j] - rho))
        f = -fmax if -fmax > f else f                  # min(max(f, -fmax), fmax)
        f = fmax if fmax < f else f
        s = 0.0
        for k in range(nfeet):
            g = Ci[ip + 4 + 3 * ncab + k]
            s += meas[n - 1, 2 * q + g] if n > 0 else Cf[Ci[H_N0] + g]
        limit = mu * (0.0 if 0.0 > s else s)           # mu * max(s, 0.0)
        applied = -limit if -limit > f else f
        applied = limit if limit < applied else applied
        ctrl[act] = applied
        rc[o_df + j], rc[o_df + p + j], rc[o_df + 2 * p + j] = applied, limit, 1.0 if abs(f) > limit else 0.0
        ip += 4 + 3 * ncab + nfeet
        fp += 5


@numba.njit(cache=True)
def record_step(n, af, tlen, xpos, xmat, geom, efc_address, dim, frame, efc_force, Ci, Cf, meas):  # pragma: no cover
    """What step n applied, read after ``mj_step`` (MuJoCo leaves it at the pre-integration state),
    into meas[n] (module doc): tensions actuator_force[act] (``frames.tension_from_actuator_force``:
    the identity), lengths ten_length[ten]; with the header's ``clearance`` the sphere feet's
    distances to the floor plane (``mj_geomDistance``'s plane-sphere distance,
    ``(x_foot - x_floor) . z_floor - r``, capped at its distmax 1 m: the operations of MuJoCo's
    ``mjc_PlaneSphere``); with ``forces`` FORCES_NORMAL the feet's normal forces
    (``sim.runner._FootForces.__call__``: per foot its contacts in contact order; geom (ncon, 2),
    efc_address, dim (ncon,), frame (ncon, 9) the contact list's columns, efc_force MuJoCo's), with
    FORCES_TANGENTIAL also their tangential forces along +x (``_FootForces.with_tangential``,
    elliptic or frictionless cones)."""
    q, F = Ci[H_Q], Ci[H_F]
    row = meas[n]
    for i in range(q):
        row[i] = af[Ci[Ci[H_ACT] + i]]
        row[q + i] = tlen[Ci[Ci[H_TEN] + i]]
    if Ci[H_CLEAR]:
        fl = Ci[H_FLOOR]
        p0, p1, p2 = xpos[fl, 0], xpos[fl, 1], xpos[fl, 2]
        z0, z1, z2 = xmat[fl, 2], xmat[fl, 5], xmat[fl, 8]
        for k in range(F):
            g = Ci[Ci[H_FEET] + k]
            d = ((xpos[g, 0] - p0) * z0 + (xpos[g, 1] - p1) * z1 + (xpos[g, 2] - p2) * z2) - Cf[Ci[H_FR] + k]
            row[2 * q + F + k] = d if d < 1.0 else 1.0     # NaN gives 1.0, as min(1.0, d)
    if Ci[H_FORCES] == FORCES_TANGENTIAL:
        o, ot = 2 * q, 2 * q + 2 * F
        for k in range(F):
            row[o + k] = 0.0
            row[ot + k] = 0.0
        foot_of = Ci[H_FOOTOF]
        for i in range(geom.shape[0]):
            k2 = Ci[foot_of + geom[i, 1]]
            k = Ci[foot_of + geom[i, 0]] if k2 < 0 else k2
            a = efc_address[i]
            if k < 0 or a < 0:
                continue
            fn = efc_force[a]
            row[o + k] += fn
            if dim[i] >= 3:
                fx = fn * frame[i, 0] + efc_force[a + 1] * frame[i, 3] + efc_force[a + 2] * frame[i, 6]
                row[ot + k] += fx if k2 >= 0 else -fx     # the force on geom2; a geom1 foot feels -f
    elif Ci[H_FORCES] == FORCES_NORMAL:
        o = 2 * q
        for k in range(F):
            row[o + k] = 0.0
        foot_of = Ci[H_FOOTOF]
        pyramidal = Ci[H_PYR] != 0
        for i in range(geom.shape[0]):
            k = Ci[foot_of + geom[i, 0]]
            if k < 0:
                k = Ci[foot_of + geom[i, 1]]
            a = efc_address[i]
            if k < 0 or a < 0:
                continue
            if not pyramidal or dim[i] == 1:
                f = efc_force[a]
            else:
                f = 0.0
                for e in range(a, a + 2 * (dim[i] - 1)):
                    f += efc_force[e]
            row[o + k] += f
