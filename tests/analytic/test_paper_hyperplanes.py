"""The AWS against the seed paper's own base-equilibrium hyperplanes (Rasheed et al.
2018, Sec. 3.1-3.2, Eq. 7, 13-22), built here from the printed formulas and
independently of ``mcdpr_sim.analytic.statics`` / ``aws``.

Only ``geometry.cable_geometry`` is borrowed (u_ij, r_ij, attachment and exit
points). Every tipping moment, tipping coefficient and hyperplane below is computed
in this file from the paper's equations; the AWS vertices used to decide validity
and facet-ness come from a tension polytope built here too (box limits plus the
paper's Eq. 10 tipping rows), cross-checked against the generic projection
(``projection.aws_generic_one``).

Conventions (paper = ours)
--------------------------
x^T E^T y with E = [[0, -1], [1, 0]] is the 2-D cross product x x y. The paper's
u_ij is the direction of the cable tension on the platform (Eq. 3) and -tau_ij u_ij
acts on the base (Eq. 5), i.e. u_ij points from the platform attachment B_ij to the
exit, exactly as in ``geometry.py``; f, m is the cables' wrench on the platform
(Eq. 12), our w = W tau. No sign change was needed. In Eq. 7 the moment of the
cable force about C is taken at b_ij, the platform attachment (Eq. 8 says
b_ij = p + r_ij); that is the same moment as at the exit point, since both lie on
the cable's line of action (checked below against the exit-point form).

Where the printed equations were used as printed
------------------------------------------------
* Eq. 7, 10, 13, 14 (tipping moments), Eq. 19 (c_ij), Eq. 22a/b (n_rj1, n_rj2).
* Eq. 17 (tau_1o from platform equilibrium).
* The normal (left-hand side) of Eq. 20 and of Eq. 21, and the whole of Eq. 21.
* The normalisation by the norm of the normal (unit normals, as our facets).

Where they were corrected, and why
----------------------------------
* Eq. 18, denominator: the printed ``c_1i`` is read as ``c_1j`` (there is no index
  i there); with it Eq. 18 is the exact solution of platform equilibrium.
* Eq. 22c/d: the stray transposes in ``u^T E^T u^T`` are dropped (the printed
  product is not defined); with them dropped, d_rj1 (d_rj2) is the printed
  denominator of Eq. 17 (corrected Eq. 18).
* Eq. 20, right-hand side: the term ``c_1j u_2o^T E^T u_2j`` must be
  ``c_1j u_2j^T E^T u_2o`` (sign). Substituting Eq. 17 into Eq. 13 gives
  n_rj1 / d_rj1 times the numerator coefficient of tau_2o of Eq. 17, whose c_1j term
  is ``c_1j u_2j^T E^T u_2o``; Eq. 21, its mirror image, has the matching term right.
  ``test_printed_formulas_against_platform_and_base_equilibrium`` checks that the
  printed form fails the identity and the corrected one satisfies it.
* Left contacts: the paper only says "similarly ... Eq. 14". The same substitution
  in Eq. 14 gives the Eq. 20/21 expressions with c_rj -> c_lj; since the condition
  there is m_Clj <= 0 instead of m_Crj >= 0, both sides change sign.
* Which limit: the paper puts the remaining tension of the other base "at its
  limit" without saying which. Written as N w <= h0 + kappa tau_ko, only the limit
  maximising kappa tau_ko gives a half-space that contains the AWS (tau_ko <=
  tau_max, tau_ko >= tau_min); that limit is used (tau_max if kappa > 0).
  This gives 2 bases x 2 contacts x 2 kept tensions = 8 paper hyperplanes.

What the paper's list does not cover
------------------------------------
A facet of the AWS is the image of a face of the tension polytope on which (for
this 4-cable robot, generically) two constraints are tight; we read them off at the
midpoint of the tension segment over the facet's centroid. With a tipping row of
base j tight, the second tight row is one of:

* a limit of a cable of the other base o: the paper's Eq. 20-21 facets; each must
  equal the paper hyperplane of that (base, contact, kept cable, limit);
* a limit of one of base j's own cables: base j's two tensions are then both fixed
  and the facet is parallel to base o's two wrench columns (a tension-limit facet
  of [6] shifted by tipping);
* a tipping row of base o: both bases tip, every tension is inside its limits.

The last two kinds are real facets (about 390 and 8 of the ~1550 facets over the
150 light-base configurations below) that none of the paper's hyperplanes
reproduces: the paper only eliminates tau_1j, tau_2j and one tension of the other
base. So the requested check "every non-tension-limit facet is a paper
hyperplane" cannot hold as stated (and under the literal definition "some cable
sits at a limit over the facet", even the Eq. 20-21 facets are tension-limit
facets, since the kept tension sits at its limit). The test therefore asserts:
paper-type facets equal the paper's hyperplanes; the other two kinds match no paper
hyperplane and equal the plane obtained by the same elimination (platform
equilibrium + their two tight equations); facets with no tipping row tight (the
tension-limit facets of [6]) are checked the same way.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from support import sample_configs, variant

from mcdpr_sim.analytic import statics
from mcdpr_sim.analytic.aws import Status, aws
from mcdpr_sim.analytic.geometry import cable_geometry
from mcdpr_sim.analytic.projection import aws_generic_one

E = np.array([[0.0, -1.0], [1.0, 0.0]])

# Facet equality (brief): unit normals to 1e-7 and offsets to 1e-7 N. Both sides are
# exact formulas evaluated in double precision on wrenches of ~100 N, so they agree
# to ~1e-12; the margin covers the divisions by d_rj (|d_rj| down to ~2e-3 here; observed
# differences are below 1e-13).
FACET_TOL = 1e-7
# A vertex lies on a plane: |offset - n.v| below this (N). Vertices are ~100 N, their
# round-off ~1e-13 N, while a vertex off a facet is typically >= 1e-3 N away.
INCIDENCE_TOL = 1e-7
# On-plane vertices span a 2-D set (facet) when their second singular value exceeds
# this (N): well above round-off, far below facet sizes (~1-100 N).
SPREAD_TOL = 1e-6
# A tension-polytope row is tight (N, or N m for tipping rows) at the midpoint of the
# tension segment over a facet centroid; inactive rows have slacks >= ~1e-3 there.
ACTIVE_TOL = 1e-6
# Identities between formulas (relative): round-off only.
IDENTITY_RTOL = 1e-9

ROBOTS = {
    "light": lambda: variant(base_mass=8.0),                                 # tau in [0, 45] N
    "pretension": lambda: variant(base_mass=12.0, tau_min=5.0, tau_max=60.0),
}
N_CONFIGS = 150


def xEy(x, y):
    """x^T E^T y (the paper's notation; = x cross y)."""
    return float(np.asarray(x) @ E.T @ np.asarray(y))


def xE(x):
    """Row vector x^T E^T (2,)."""
    return np.asarray(x) @ E.T


# --------------------------------------------------------------------------- the paper's quantities


class Config:
    """One configuration with the paper's symbols. Cable k of base j is tau_kj (k = 1, 2)."""

    def __init__(self, robot, rho, pose):
        self.robot, self.rho, self.pose = robot, np.asarray(rho, float), np.asarray(pose, float)
        geo = cable_geometry(robot, self.rho, self.pose)
        a = robot.arrays
        self.u, self.r, self.b, self.exits = geo.u, geo.r, geo.attachments, geo.exits
        self.p = self.pose[:2]
        self.c = np.array([xEy(self.r[i], self.u[i]) for i in range(4)])         # Eq. 19
        self.W = np.vstack([self.u.T, self.c])                                    # Eq. 3
        self.cables = [list(np.flatnonzero(a.cable_base == j)) for j in range(2)]  # [1j, 2j]
        self.tau_min, self.tau_max = a.tau_min, a.tau_max

    def base(self, j):
        a = self.robot.arrays
        g = np.array([self.rho[j] + a.cog_local[j, 0], a.cog_local[j, 1]])
        wg = np.array([0.0, -a.base_mass[j] * a.gravity])
        cl = np.array([self.rho[j] + a.contact_x[j, 0], 0.0])
        cr = np.array([self.rho[j] + a.contact_x[j, 1], 0.0])
        return g, wg, {"l": cl, "r": cr}

    def m_eq7(self, j, side, tau, at_exit=False):
        """Eq. 7 (Eq. 14 analogue for 'l'): moment about C of weight and cable forces."""
        g, wg, C = self.base(j)
        c = C[side]
        pts = self.exits if at_exit else self.b
        return xEy(g - c, wg) + sum(xEy(c - pts[i], tau[i] * self.u[i]) for i in self.cables[j])

    def m_eq13(self, j, side, f, m, tau):
        """Eq. 13 / 14: the same moment from the wrench (f, m) and the other base's tensions."""
        g, wg, C = self.base(j)
        c = C[side]
        o = 1 - j
        row = np.concatenate([xE(self.p - c), [1.0]])
        return (-row @ np.concatenate([f, [m]]) + xEy(g - c, wg)
                + sum(xEy(self.p - c, tau[i] * self.u[i]) for i in self.cables[o])
                + sum(xEy(self.r[i], tau[i] * self.u[i]) for i in self.cables[o]))

    def sym(self, j):
        """u_1j, u_2j, u_1o, u_2o, c_1j, c_2j, c_1o, c_2o, r_1o, r_2o."""
        (i1, i2), (k1, k2) = self.cables[j], self.cables[1 - j]
        u, c, r = self.u, self.c, self.r
        return u[i1], u[i2], u[k1], u[k2], c[i1], c[i2], c[k1], c[k2], r[k1], r[k2]

    def eq17(self, j, f, m, tau2o):
        """Eq. 17 as printed: tau_1o from (f, m) and tau_2o."""
        u1j, u2j, u1o, u2o, c1j, c2j, c1o, c2o, _, _ = self.sym(j)
        num = (-c2j * xEy(f, u1j) + c1j * xEy(f, u2j) + c2o * tau2o * xEy(u1j, u2j) - m * xEy(u1j, u2j)
               + c2j * tau2o * xEy(u2o, u1j) + c1j * tau2o * xEy(u2j, u2o))
        den = c2j * xEy(u1j, u1o) + c1o * xEy(u2j, u1j) + c1j * xEy(u1o, u2j)
        return num / den

    def eq18(self, j, f, m, tau1o):
        """Eq. 18 with the denominator's c_1i read as c_1j: tau_2o from (f, m) and tau_1o."""
        u1j, u2j, u1o, u2o, c1j, c2j, c1o, c2o, _, _ = self.sym(j)
        num = (-c2j * xEy(f, u1j) + c1j * xEy(f, u2j) + c1o * tau1o * xEy(u1j, u2j) - m * xEy(u1j, u2j)
               + c2j * tau1o * xEy(u1o, u1j) + c1j * tau1o * xEy(u2j, u1o))
        den = c2o * xEy(u2j, u1j) + c2j * xEy(u1j, u2o) + c1j * xEy(u2o, u2j)
        return num / den

    def plane(self, j, side, kept, printed_eq20=False):
        """Eq. 20 (kept = 2: tau_1o eliminated by Eq. 17, tau_2o kept) or Eq. 21 (kept = 1:
        tau_2o eliminated by Eq. 18, tau_1o kept), contact C_rj (or C_lj with c_rj -> c_lj),
        before normalisation: returns (N (3,), h0, kappa) with
        m_C = h0 + kappa tau_kept - N [f; m] for every tension set in platform equilibrium.
        """
        u1j, u2j, u1o, u2o, c1j, c2j, c1o, c2o, r1o, r2o = self.sym(j)
        g, wg, C = self.base(j)
        c = C[side]
        n1 = xEy(self.p - c, u1o) + xEy(r1o, u1o)                                 # Eq. 22a
        n2 = xEy(self.p - c, u2o) + xEy(r2o, u2o)                                 # Eq. 22b
        d1 = c1o * xEy(u2j, u1j) + c1j * xEy(u1o, u2j) + c2j * xEy(u1j, u1o)      # Eq. 22c
        d2 = c2o * xEy(u2j, u1j) + c2j * xEy(u1j, u2o) + c1j * xEy(u2o, u2j)      # Eq. 22d
        nd = n1 / d1 if kept == 2 else n2 / d2
        N = np.concatenate([((self.p - c) - nd * (c2j * u1j - c1j * u2j)) @ E.T, [1.0 + nd * xEy(u1j, u2j)]])
        h0 = xEy(g - c, wg)
        if kept == 2:                                                              # Eq. 20
            bracket = (c2o * xEy(u1j, u2j) + c1j * (xEy(u2o, u2j) if printed_eq20 else xEy(u2j, u2o))
                       + c2j * xEy(u2o, u1j))
            kappa = (xEy(self.p - c, u2o) + xEy(r2o, u2o)) + nd * bracket
        else:                                                                      # Eq. 21
            bracket = c2j * xEy(u1o, u1j) + c1o * xEy(u1j, u2j) + c1j * xEy(u2j, u1o)
            kappa = (xEy(self.p - c, u1o) + xEy(r1o, u1o)) + nd * bracket
        return N, h0, kappa

    def paper_hyperplanes(self):
        """The 8 paper half-spaces n w <= o (unit n, outward), tipping of base j at contact
        `side`, other base's cable `kept` (index into the 4 cables) at limit `limit`."""
        out = []
        for j, side, kept in itertools.product((0, 1), ("l", "r"), (1, 2)):
            N, h0, kappa = self.plane(j, side, kept)
            if side == "l":          # m_Cl <= 0: -N w <= -h0 - kappa tau
                N, h0, kappa = -N, -h0, -kappa
            k = self.cables[1 - j][kept - 1]
            limit = "max" if kappa > 0 else "min"
            tau = self.tau_max[k] if kappa > 0 else self.tau_min[k]
            s = np.linalg.norm(N)
            out.append(dict(j=j, side=side, cable=k, limit=limit, normal=N / s, offset=(h0 + kappa * tau) / s))
        return out

    # ----------------------------------------------------------------- tension polytope (independent)

    def tension_rows(self):
        """C tau <= d: 8 box rows then 4 tipping rows (Eq. 10 in own tensions), with names."""
        rows, d, names = [], [], []
        for i in range(4):
            e = np.eye(4)[i]
            rows += [e, -e]
            d += [self.tau_max[i], -self.tau_min[i]]
            names += [("max", i), ("min", i)]
        for j in (0, 1):
            g, wg, C = self.base(j)
            for side in ("l", "r"):
                c = C[side]
                coef = np.zeros(4)
                for i in self.cables[j]:
                    coef[i] = -xEy(self.p - c, self.u[i]) - xEy(self.r[i], self.u[i])     # Eq. 10
                h0 = xEy(g - c, wg)
                if side == "r":      # m_Cr = h0 + coef tau >= 0
                    rows.append(-coef); d.append(h0)
                else:                # m_Cl = h0 + coef tau <= 0
                    rows.append(coef); d.append(-h0)
                names.append(("tip", j, side))
        return np.array(rows), np.array(d), names

    def aws_vertices(self):
        """Images W tau of the tension polytope's vertices (V, 3): the product of the two
        bases' polygons (each base's rows involve only its own two cables)."""
        C, d, names = self.tension_rows()
        polys = []
        for j in (0, 1):
            cab = self.cables[j]
            idx = [k for k, nm in enumerate(names)
                   if (nm[0] == "tip" and nm[1] == j) or (nm[0] != "tip" and nm[1] in cab)]
            Cj, dj = C[idx][:, cab], d[idx]
            pts = []
            for a_, b_ in itertools.combinations(range(len(idx)), 2):
                M = Cj[[a_, b_]]
                if abs(np.linalg.det(M)) < 1e-12 * np.linalg.norm(M[0]) * np.linalg.norm(M[1]):
                    continue
                x = np.linalg.solve(M, dj[[a_, b_]])
                if np.all(Cj @ x <= dj + 1e-9 * (1.0 + np.abs(dj))):
                    pts.append(x)
            polys.append(pts)
        taus = []
        for x0, x1 in itertools.product(*polys):
            t = np.zeros(4)
            t[self.cables[0]], t[self.cables[1]] = x0, x1
            taus.append(t)
        return np.array(taus).reshape(-1, 4) @ self.W.T

    def active_rows(self, w):
        """Rows of C tau <= d tight at the midpoint of the tension segment {tau : W tau = w}."""
        C, d, names = self.tension_rows()
        t0 = np.linalg.lstsq(self.W, w, rcond=None)[0]
        k = np.linalg.svd(self.W)[2][-1]
        ck, slack = C @ k, d - C @ t0
        lo = max(slack[i] / ck[i] for i in range(len(d)) if ck[i] < -1e-12)
        hi = min(slack[i] / ck[i] for i in range(len(d)) if ck[i] > 1e-12)
        assert lo <= hi + 1e-9, "facet centroid has no feasible tensions"
        t = t0 + 0.5 * (lo + hi) * k
        return [(names[i], C[i], d[i]) for i in range(len(d)) if abs(C[i] @ t - d[i]) <= ACTIVE_TOL]


def eliminated_plane(W, row1, d1, row2, d2):
    """Both orientations (unit normal, offset) of the plane of wrenches w = W tau with
    row1 tau = d1 and row2 tau = d2: the left null vector y of [W; row1; row2] gives
    y_w w + y_1 d1 + y_2 d2 = 0 (platform equilibrium and the two tight equations,
    tensions eliminated)."""
    y = np.linalg.svd(np.vstack([W, row1, row2]).T)[2][-1]
    s = np.linalg.norm(y[:3])
    n, o = y[:3] / s, -(y[3] * d1 + y[4] * d2) / s
    return [(n, o), (-n, -o)]


def on_plane(verts, n, o):
    dist = o - verts @ n
    return dist, np.abs(dist) <= INCIDENCE_TOL


def is_facet(verts, n, o):
    """Valid half-space whose plane holds a 2-D set of AWS vertices."""
    dist, on = on_plane(verts, n, o)
    if dist.min() < -INCIDENCE_TOL or on.sum() < 3:
        return False
    pts = verts[on] - verts[on].mean(0)
    return np.linalg.svd(pts, compute_uv=False)[1] > SPREAD_TOL


def matches(n, o, normals, offsets):
    if len(offsets) == 0:
        return False
    return bool(((np.abs(normals - n).max(-1) <= FACET_TOL) & (np.abs(offsets - o) <= FACET_TOL)).any())


# --------------------------------------------------------------------------- tests


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_printed_formulas_against_platform_and_base_equilibrium(name):
    """Eq. 7 = its exit-point form = Eq. 13/14 = our statics; Eq. 17 and (corrected) Eq. 18
    solve platform equilibrium; Eq. 21 and corrected Eq. 20 give m_C exactly, printed Eq. 20
    does not."""
    robot = ROBOTS[name]()
    rng = np.random.default_rng(20)
    rho, pose = sample_configs(rng, 50)
    printed_eq20_errors = []
    for n in range(len(rho)):
        cfg = Config(robot, rho[n], pose[n])
        tau = rng.uniform(cfg.tau_min, cfg.tau_max)
        w = cfg.W @ tau
        f, m = w[:2], w[2]
        ours_l, ours_r = statics.tipping_moments(robot, rho[n], pose[n], tau)
        for j, side in itertools.product((0, 1), ("l", "r")):
            m7 = cfg.m_eq7(j, side, tau)
            scale = 1.0 + abs(m7)
            assert abs(cfg.m_eq7(j, side, tau, at_exit=True) - m7) <= IDENTITY_RTOL * scale
            assert abs(cfg.m_eq13(j, side, f, m, tau) - m7) <= IDENTITY_RTOL * scale
            assert abs((ours_l if side == "l" else ours_r)[j] - m7) <= IDENTITY_RTOL * scale
            (k1, k2) = cfg.cables[1 - j]
            if side == "l":
                assert abs(cfg.eq17(j, f, m, tau[k2]) - tau[k1]) <= IDENTITY_RTOL * 100
                assert abs(cfg.eq18(j, f, m, tau[k1]) - tau[k2]) <= IDENTITY_RTOL * 100
            for kept, k in ((1, k1), (2, k2)):
                N, h0, kappa = cfg.plane(j, side, kept)
                assert abs(h0 + kappa * tau[k] - N @ w - m7) <= IDENTITY_RTOL * (scale + np.abs(N).sum() * 100)
            N, h0, kappa = cfg.plane(j, side, 2, printed_eq20=True)
            printed_eq20_errors.append(abs(h0 + kappa * tau[k2] - N @ w - m7) / scale)
    # The printed Eq. 20 is off by 2 (n_rj1/d_rj1) c_1j (u_2j x u_2o) tau_2o, not round-off.
    assert np.median(printed_eq20_errors) > 1e-3


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_aws_facets_against_paper_hyperplanes(name):
    robot = ROBOTS[name]()
    rng = np.random.default_rng(21)
    rho, pose = sample_configs(rng, N_CONFIGS)
    ours = aws(robot, rho, pose, exact=True)
    ok = ours.status == Status.OK
    assert ok.mean() > 0.9
    counts = dict(configs=0, paper_planes=0, paper_facets=0, facets=0, tension_limit=0,
                  paper_type=0, own_cable_type=0, two_base_type=0)
    for n in np.flatnonzero(ok):
        counts["configs"] += 1
        cfg = Config(robot, rho[n], pose[n])
        verts = cfg.aws_vertices()
        used = np.isfinite(ours.halfspaces.offsets[n])
        normals, offsets = ours.halfspaces.normals[n][used], ours.halfspaces.offsets[n][used]
        gen = aws_generic_one(robot, rho[n], pose[n])
        assert gen.status == Status.OK
        paper = cfg.paper_hyperplanes()

        # (3) Every paper hyperplane contains the AWS (independent vertices).
        for hp in paper:
            counts["paper_planes"] += 1
            dist, _ = on_plane(verts, hp["normal"], hp["offset"])
            assert dist.min() >= -INCIDENCE_TOL, f"config {n}: paper plane {hp} cuts the AWS by {-dist.min()}"

        # (1) A paper hyperplane that is a facet (own vertices; confirmed by the generic
        # projection) is one of our facets.
        for hp in paper:
            if is_facet(verts, hp["normal"], hp["offset"]):
                counts["paper_facets"] += 1
                assert matches(hp["normal"], hp["offset"], gen.halfspaces.normals, gen.halfspaces.offsets), \
                    f"config {n}: independent vertices and the generic projection disagree on {hp}"
                assert matches(hp["normal"], hp["offset"], normals, offsets), \
                    f"config {n}: paper facet {hp} missing from the AWS facets"

        # (2) Every facet of ours: a true facet of the independent polytope, classified by
        # the rows tight over it; tipping facets against the paper's hyperplanes.
        for fn, fo in zip(normals, offsets):
            counts["facets"] += 1
            assert is_facet(verts, fn, fo), f"config {n}: our facet {fn, fo} is not a facet"
            _, on = on_plane(verts, fn, fo)
            act = cfg.active_rows(verts[on].mean(0))
            tips = [a for a in act if a[0][0] == "tip"]
            boxes = [a for a in act if a[0][0] != "tip"]
            in_paper = any(np.abs(hp["normal"] - fn).max() <= FACET_TOL and abs(hp["offset"] - fo) <= FACET_TOL
                           for hp in paper)
            assert len(act) == 2, f"config {n}: facet {fn, fo} with tight rows {[a[0] for a in act]}"
            if len(tips) == 1 and len(boxes) == 1 and cfg.robot.arrays.cable_base[boxes[0][0][1]] != tips[0][0][1]:
                # Paper type: base j tips, a cable of the other base at a limit (Eq. 20/21).
                counts["paper_type"] += 1
                (_, j, side), (limit, cable) = tips[0][0], boxes[0][0]
                hit = [hp for hp in paper if (hp["j"], hp["side"], hp["cable"], hp["limit"]) == (j, side, cable, limit)]
                assert len(hit) == 1, f"config {n}: paper plane for {(j, side, cable, limit)} has the other limit"
                hp = hit[0]
                assert np.abs(hp["normal"] - fn).max() <= FACET_TOL and abs(hp["offset"] - fo) <= FACET_TOL, \
                    f"config {n}: facet {fn, fo} vs paper Eq. 20/21 {hp}"
                continue
            # Not produced by the paper's construction: check by the same elimination.
            assert any(np.abs(cn - fn).max() <= FACET_TOL and abs(co - fo) <= FACET_TOL
                       for cn, co in eliminated_plane(cfg.W, act[0][1], act[0][2], act[1][1], act[1][2])), \
                f"config {n}: facet {fn, fo} is not the plane of its tight rows {[a[0] for a in act]}"
            if not tips:
                counts["tension_limit"] += 1
                continue
            assert not in_paper, f"config {n}: a paper plane matches a facet with tight rows {[a[0] for a in act]}"
            if len(tips) == 1:
                counts["own_cable_type"] += 1
                # Base j's tensions are fixed on it: the facet is parallel to base o's columns.
                o = 1 - tips[0][0][1]
                assert np.abs(fn @ cfg.W[:, cfg.cables[o]]).max() <= FACET_TOL, f"config {n}: {fn, fo}"
            else:
                assert tips[0][0][1] != tips[1][0][1], f"config {n}: one base tips at both contacts"
                counts["two_base_type"] += 1
        assert len(gen.halfspaces.offsets) == len(offsets), f"config {n}: facet counts differ from the generic projection"

    print(name, counts)
    # Tipping really binds for these robots: many facets come from the paper's construction.
    assert counts["paper_type"] > counts["configs"]
    assert counts["paper_facets"] == counts["paper_type"]
