"""Static equilibrium of the mobile bases (paper Eq. 5-7, 13-15), batched.

A base j stands while both its extreme ground contacts push (normal force >= 0).
Writing m_C for the moment about contact point C of the base's weight and of the
cable forces -tau_i u_i acting at its exit points (Eq. 7, counter-clockwise +):

    m_Cr = (g - c_r) x w_g + sum_i (c_r - a_i) x (tau_i u_i)   must be >= 0
    m_Cl = (g - c_l) x w_g + sum_i (c_l - a_i) x (tau_i u_i)   must be <= 0

and the normal forces are N_l = m_Cr / d, N_r = -m_Cl / d, d = x_r - x_l (moment
balance about each contact). Both are linear in tau, so base equilibrium is the
set of half-spaces G tau <= h in tension space; rows 2j (left) and 2j+1 (right)
belong to base j and involve only base j's cables. With more than two colinear
contacts, the extreme ones decide tipping; the interior contacts' share of the
load is statically indeterminate and is not reported.

Sliding (extends the paper's Eq. 13-15; the paper holds its bases rigidly along x). A base
with a friction coefficient mu_f (robot file ``friction``) stands without slipping while
the summed ground reaction (H, N) of all its feet stays in the friction cone, |H| <= mu_f N:

    H = m_b a_b + sum_i tau_i u_i,x        N = m_b g + sum_i tau_i u_i,y

(u_i the unit vector from the platform attachment to the exit: the cable pulls its base
along -u_i), two more half-spaces per such base, linear in tau like the tipping rows:

    sum_i tau_i (u_i,x - mu_f u_i,y) <= mu_f m_b g - m_b a_b     row "<base> slide -x"
    sum_i tau_i (-u_i,x - mu_f u_i,y) <= mu_f m_b g + m_b a_b    row "<base> slide +x"

(crossing "slide -x", H exceeds mu_f N: the cables drag the base toward -x). They follow
the 2p tipping rows, one pair per friction-held base in base order. A base without
``friction`` is held rigidly (no sliding rows: the paper's model).

Dynamic equilibrium: a base accelerating at a_b along +x (``base_accel``, m/s^2) adds the
d'Alembert force -m_b a_b at its centre of gravity (height y_g): its moment about a
ground contact is m_b a_b y_g (both contacts), and it enters H above. base_accel = 0 (the
default) is the paper's quasi-static model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcdpr_sim.analytic import geometry
from mcdpr_sim.analytic._tension_set_kernels import ACCEL_LIMIT  # noqa: F401  (m/s^2, re-exported)
from mcdpr_sim.analytic.geometry import TAU_LIMIT, CableGeometry, cable_geometry, cross2
from mcdpr_sim.analytic.inputs import AnalyticInputError
from mcdpr_sim.robot import Robot


@dataclass(frozen=True)
class TippingHalfSpaces:
    """Base equilibrium as G tau <= h.

    G [..., 2p, q] (m), h [..., 2p] (N m). Row 2j: -m_Cl >= 0 of base j written as
    m_Cl <= 0; row 2j+1: m_Cr >= 0 written as -m_Cr <= 0. ``h - G tau`` is the
    tipping-moment margin in N m of each contact (>= 0 when standing).
    """

    G: np.ndarray
    h: np.ndarray


def _contact_points(robot: Robot, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World x of the leftmost and rightmost contacts (..., p) each; contacts lie at y = 0."""
    cx = robot.arrays.contact_x
    return rho + cx[:, 0], rho + cx[:, 1]


def base_accelerations(robot: Robot, base_accel, batch: tuple[int, ...] = ()) -> np.ndarray:
    """Base accelerations (..., p) m/s^2 along +x, checked (finite, |a| <= ACCEL_LIMIT); None: zero."""
    if base_accel is None:
        return np.zeros(batch + (robot.n_bases,))
    return geometry.array_arg(base_accel, "base_accel", (robot.n_bases,), "base accelerations in m/s^2",
                              ACCEL_LIMIT)


def _weight_moments(robot: Robot, rho: np.ndarray, accel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Moments about the left and right contacts (..., p), N m, of the weight and of the
    d'Alembert force -m a (along x) at the cog: (g - c) x (-m a, -W) = -(g_x - c_x) W + m a g_y."""
    a = robot.arrays
    w = a.base_mass * a.gravity                   # weight magnitude (p,), N, along -y
    gx = rho + a.cog_local[:, 0]
    cl, cr = _contact_points(robot, rho)
    inertial = a.base_mass * accel * a.cog_local[:, 1]
    return -(gx - cl) * w + inertial, -(gx - cr) * w + inertial


def _base_args(robot: Robot, rho, geo: CableGeometry, base_accel) -> tuple[np.ndarray, np.ndarray]:
    """rho and base_accel (..., p) checked and broadcast to the cable geometry's batch."""
    p = robot.n_bases
    rho = geometry.array_arg(rho, "rho", (p,), "base positions in m", geometry.POSITION_LIMIT)
    acc = base_accelerations(robot, base_accel)
    if geometry.batch_shape(("rho", rho, 1), ("base_accel", acc, 1), ("geo", geo.length, 1)) != geo.length.shape[:-1]:
        raise AnalyticInputError(f"rho, base_accel: batch axes {rho.shape[:-1]}, {acc.shape[:-1]} exceed those of "
                                 f"the cable geometry {geo.length.shape[:-1]}")
    batch = geo.length.shape[:-1] + (p,)
    return np.broadcast_to(rho, batch), np.broadcast_to(acc, batch)


def tipping_halfspaces_from(robot: Robot, rho: np.ndarray, geo: CableGeometry,
                            base_accel=None) -> TippingHalfSpaces:
    """Tipping half-spaces from a precomputed cable geometry (see TippingHalfSpaces);
    base_accel (..., p) m/s^2 or None (quasi-static)."""
    a = robot.arrays
    p, q = robot.n_bases, robot.n_cables
    rho, acc = _base_args(robot, rho, geo, base_accel)
    cl, cr = _contact_points(robot, rho)          # (..., p)
    ml_w, mr_w = _weight_moments(robot, rho, acc)
    jb = a.cable_base
    # Moment arm of cable i about its base's contact: (c - a_i) x u_i; contacts at y = 0.
    def arm(cx):
        c = np.stack([cx[..., jb], np.zeros_like(cx[..., jb])], -1)   # (..., q, 2)
        return cross2(c - geo.exits, geo.u)                           # (..., q)
    arm_l, arm_r = arm(cl), arm(cr)
    onehot = (jb[None, :] == np.arange(p)[:, None]).astype(float)     # (p, q)
    G = np.zeros(geo.length.shape[:-1] + (2 * p, q))
    G[..., 0::2, :] = arm_l[..., None, :] * onehot                    # m_Cl = ml_w + G_l tau <= 0
    G[..., 1::2, :] = -arm_r[..., None, :] * onehot                   # -m_Cr = -mr_w - arm_r tau <= 0
    h = np.empty(geo.length.shape[:-1] + (2 * p,))
    h[..., 0::2] = -ml_w
    h[..., 1::2] = mr_w
    return TippingHalfSpaces(G=G, h=h)


def tipping_halfspaces(robot: Robot, rho: np.ndarray, pose: np.ndarray, base_accel=None) -> TippingHalfSpaces:
    """Base tipping half-spaces G tau <= h at configurations (rho, pose)."""
    return tipping_halfspaces_from(robot, rho, cable_geometry(robot, rho, pose), base_accel)


def sliding_halfspaces_from(robot: Robot, rho: np.ndarray, geo: CableGeometry, base_accel=None) -> TippingHalfSpaces:
    """No-slip half-spaces G (..., 2s, q), h (..., 2s) N of the s friction-held bases (module
    doc), rows "<base> slide -x", "<base> slide +x" per base in base order; not normalised."""
    a = robot.arrays
    rho, acc = _base_args(robot, rho, geo, base_accel)
    jb = a.cable_base
    batch = geo.length.shape[:-1]
    sl = np.flatnonzero(a.slides)
    G = np.zeros(batch + (2 * sl.size, robot.n_cables))
    h = np.empty(batch + (2 * sl.size,))
    ux, uy = geo.u[..., 0], geo.u[..., 1]
    for k, j in enumerate(sl):
        mu, m = a.friction[j], a.base_mass[j]
        own = jb == j
        G[..., 2 * k, own] = (ux - mu * uy)[..., own]
        G[..., 2 * k + 1, own] = (-ux - mu * uy)[..., own]
        h[..., 2 * k] = mu * m * a.gravity - m * acc[..., j]
        h[..., 2 * k + 1] = mu * m * a.gravity + m * acc[..., j]
    return TippingHalfSpaces(G=G, h=h)


def base_halfspaces_from(robot: Robot, rho: np.ndarray, geo: CableGeometry, base_accel=None) -> TippingHalfSpaces:
    """All base-equilibrium rows: the 2p tipping rows, then the sliding rows (``base_row_names``)."""
    t = tipping_halfspaces_from(robot, rho, geo, base_accel)
    if not robot.arrays.slides.any():
        return t
    s = sliding_halfspaces_from(robot, rho, geo, base_accel)
    return TippingHalfSpaces(G=np.concatenate([t.G, s.G], -2), h=np.concatenate([t.h, s.h], -1))


def base_halfspaces(robot: Robot, rho: np.ndarray, pose: np.ndarray, base_accel=None) -> TippingHalfSpaces:
    """Tipping and sliding half-spaces G tau <= h at configurations (rho, pose) (``base_row_names``)."""
    return base_halfspaces_from(robot, rho, cable_geometry(robot, rho, pose), base_accel)


def tipping_moments(robot: Robot, rho: np.ndarray, pose: np.ndarray, tau: np.ndarray,
                    base_accel=None) -> tuple[np.ndarray, np.ndarray]:
    """Tipping moments (m_Cl, m_Cr), each (..., p) in N m, for tensions tau (..., q) in N.

    Base j stands iff m_Cl[j] <= 0 and m_Cr[j] >= 0 (Eq. 15). tau finite with
    |tau| <= TAU_LIMIT, batch axes broadcasting with the configuration's.
    """
    tau = _tensions(robot, tau)
    ths = tipping_halfspaces(robot, rho, pose, base_accel)
    geometry.batch_shape(("rho, pose", ths.h, 1), ("tau", tau, 1))
    return _moments(ths, tau)


def _tensions(robot: Robot, tau) -> np.ndarray:
    """Tensions (..., q) in N: finite, |tau| <= TAU_LIMIT (else AnalyticInputError naming tau)."""
    return geometry.array_arg(tau, "tau", (robot.n_cables,), "cable tensions in N", TAU_LIMIT)


def _moments(ths: TippingHalfSpaces, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(m_Cl, m_Cr) (..., p) from the half-spaces: G tau - h is (m_Cl, -m_Cr) per base."""
    g = np.einsum("...kq,...q->...k", ths.G, tau) - ths.h   # <= 0 when standing
    return g[..., 0::2], -g[..., 1::2]


@dataclass(frozen=True)
class GroundReactions:
    """Ground reactions on each base (..., p): normal forces at the left and right
    contacts (N, >= 0 while standing, a negative value is the pull a glued foot
    would need), and the horizontal force (N, +x) friction or the brake must supply."""

    normal_left: np.ndarray
    normal_right: np.ndarray
    horizontal: np.ndarray


def ground_reactions(robot: Robot, rho: np.ndarray, pose: np.ndarray, tau: np.ndarray,
                     base_accel=None) -> GroundReactions:
    """Ground reactions for tensions tau (..., q) in N and base accelerations base_accel
    (..., p) m/s^2 along +x (None: at rest, the quasi-static model); see GroundReactions.
    The horizontal force is then H = m_b a_b + sum tau u_x (module doc)."""
    a = robot.arrays
    tau = _tensions(robot, tau)
    geo = cable_geometry(robot, rho, pose)
    geometry.batch_shape(("rho, pose", geo.length, 1), ("tau", tau, 1))
    m_l, m_r = _moments(tipping_halfspaces_from(robot, rho, geo, base_accel), tau)
    d = a.contact_x[:, 1] - a.contact_x[:, 0]
    onehot = (a.cable_base[None, :] == np.arange(robot.n_bases)[:, None]).astype(float)
    # Cable force on base: -tau u; its x-sum per base; the ground balances it and drives m a.
    fx = -np.einsum("pq,...q->...p", onehot, tau * geo.u[..., 0])
    acc = base_accelerations(robot, base_accel)
    return GroundReactions(normal_left=m_r / d, normal_right=-m_l / d, horizontal=a.base_mass * acc - fx)


def tipping_row_name(base: str, contact: str) -> str:
    """Name of a base-equilibrium row: the moment about that base's ``contact`` ('left' or
    'right') must keep its sign, e.g. 'mb2 left tipping'. Crossing it pivots the base on
    that contact, so the *other* foot lifts (``OTHER_FOOT``)."""
    return f"{base} {contact} tipping"


def sliding_row_name(base: str, direction: str) -> str:
    """Name of a no-slip row: crossing it the base slides toward ``direction`` ('+x' or '-x'),
    e.g. 'mb2 slide +x'."""
    return f"{base} slide {direction}"


def base_row_names(robot: Robot) -> tuple[str, ...]:
    """Names of the base-equilibrium rows in ``base_halfspaces`` order."""
    names = []
    for b in robot.bases:
        names += [tipping_row_name(b.name, "left"), tipping_row_name(b.name, "right")]
    for b in robot.bases:
        if b.slides:
            names += [sliding_row_name(b.name, "-x"), sliding_row_name(b.name, "+x")]
    return tuple(names)


#: The foot that lifts when a base tips about a contact, and back.
OTHER_FOOT = {"left": "right", "right": "left"}

