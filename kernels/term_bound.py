"""One smooth term of a body's signed distance as a lower bound of it: the certificates that stop a
deepest-overlap search along an outline piece whose lowest point is its end vertex, in the float64
NumPy reference (reference.Clearance.deepest_overlap with ``certify=PieceCertificate``). Not in the
kernels: a Warp and an OpenCL translation (df7dfc5, reverted) cut a refinement's point evaluations by
43 % but Warp's CPU time by 4 % only and made the GPU map 2.5× slower (BENCHMARKS.md, 2026-12-24
18:20–20:15); the results are the same to rounding.

Why. sd_circ and sd_flex are ± the least of a few distance terms T_k (the flank, the arcs, the
radial line, the corners), so at every point y and for every term

    sd(y) ≥ −T_k(y)                                                   (1)

(inside the body sd = −min T ≥ −T_k; outside sd ≥ 0 ≥ −T_k). A smooth term is T = |σ| with σ twice
differentiable wherever T is finite: the flank's σ = r_b δ (δ = a − τ(d), flank_distance; its level
sets are involutes of the base circle, so |∇σ| = 1 and the Hessian's norm is 1 / l_d with
l_d = √(d² − r_b²)), an arc's σ = d − r (Hessian 1 / d), the radial line's σ = d sin(a − β)
(linear). Along an outline piece y(s) of curvature ≤ κ_P (s its arc length), g(s) = σ(y(s)) then has
|g''| ≤ K = |Hess σ| + κ_P, and between two points s apart

    |g| ≤ max(|g_x|, |g_y|) + K s² / 8                                (2)

(the linear interpolant's largest |·| is at an end; the rest is at most K s² / 8). With (1) no point
of the piece between them is below −max(|g_x|, |g_y|) − K s² / 8: :func:`sub_bound`, a second lower
bound beside the 1-Lipschitz one, which is weak near a vertex.

Near a vertex. Where the search's best is its own end vertex v (f(v) = −d0 < 0, its least term the
smooth term σ, so d0 = |σ(v)|), the Lipschitz bound next to v never rises above f(v) and the golden
section ran all its steps. Let g̃ = −sign(σ(v)) σ, so g̃(v) = −d0, and g̃_y its value at a point y
of the piece s away. If g̃_y + d0 ≥ K s² / 2 and g̃_y ≤ d0 − K s² / 8, then −d0 ≤ g̃ ≤ d0 on the whole
stretch between v and y (below: the interpolant rises by (g̃_y + d0) t / s, the curvature takes at
most K t (s − t) / 2 ≤ (g̃_y + d0) t / s; above: (2)), so by (1) no point of it is below f(v), which
the search's best already holds: :func:`clears_end`. The search stops there as it stops on a bound
(the result is unchanged; in floating point the values the full search would have found there are
f(v) to rounding).

Where a term holds. T must stay finite and smooth over the stretch. Each end's conditions are
checked for every point within h = s / 2 of it (every point of the stretch is that close to one of
its ends), with Lipschitz constants: d (1), the reduced angle a (1 / d_min), the flank's foot roll
length l_foot = l_d − r_b δ (r_b / l_d,min). The cell of the reduced angle (a = |φ| for the
flexspline; |θ − p round(θ / p)| for the circular spline) must not change where σ depends on a:
a > Δa, and for the circular spline's flank a + Δa < p / 2 (Δa = h / d_min).

Features: on the circular spline (sd_circ, points of the flexspline) 1 flank, 2 root arc, 3 tip
land; on the flexspline (sd_flex, points of the circular spline) 1 flank, 2 tip land, 3 radial line,
4 root circle; 0 none (the least term a corner, or no vertex). Lengths in mm, angles in rad.
"""
from __future__ import annotations

import numpy as np

from . import model as M
from .reference import arc_distance, circ_to_flex, flank_distance, flex_to_circ, point_distance, roll_involute

INF = np.inf


def circ_reduced(theta, g):
    """The circular spline's reduced angle a = |θ − p round(θ / p)| (sd_circ)."""
    p = g.pitch_g
    return np.abs(theta - p * np.round(theta / p))


def _flank_sigma(d, a, r_b, beta_b):
    """σ = r_b δ of flank_distance (δ = a − (β_b − roll_involute(d, r_b))), l_d = √(d² − r_b²), and the
    foot's roll length l_d − r_b δ."""
    delta = a - (beta_b - roll_involute(d, r_b))
    l_d = np.sqrt(np.maximum((d - r_b) * (d + r_b), 0.0))
    return r_b * delta, l_d, l_d - r_b * delta


def circ_feature(d, a, g):
    """Feature code (1 flank, 2 root arc, 3 tip land; 0: a corner) of the least term of sd_circ at the
    circular spline point (d, a) (a reduced): the smooth term equal to the least of all terms, in this
    order."""
    flank, _ = flank_distance(d, a, g.r_bg, g.beta_bg, g.l_ag, g.l_fg)
    root = arc_distance(d, a, g.r_fg, 0.0, g.tau_fg)
    tip = arc_distance(d, a, g.r_ag, g.tau_ag, INF)
    corner = np.minimum(point_distance(d, a, g.r_ag, g.tau_ag), point_distance(d, a, g.r_fg, g.tau_fg))
    least = np.minimum(np.minimum(np.minimum(flank, root), tip), corner)
    return np.where(flank <= least, 1, np.where(root <= least, 2, np.where(tip <= least, 3, 0)))


def flex_feature(d, a, g):
    """Feature code (1 flank, 2 tip land, 3 radial line, 4 root circle; 0: a corner) of the least term
    of sd_flex at the flexspline gear-frame point (d, a = |φ|), in this order."""
    flank, _ = flank_distance(d, a, g.r_br, g.beta_br, g.l_lo, g.l_ar)
    tip = arc_distance(d, a, g.r_ar, 0.0, g.tau_ar)
    along = d * np.cos(a - g.beta_br)
    line = np.where((g.r_br > g.r_fr) & (along >= g.r_fr) & (along <= g.r_br),
                    np.abs(d * np.sin(a - g.beta_br)), INF)
    root = arc_distance(d, a, g.r_fr, g.tau_lo, np.pi)
    corner = np.minimum(np.minimum(point_distance(d, a, g.r_ar, g.tau_ar), point_distance(d, a, g.r_lo, g.tau_lo)),
                        point_distance(d, a, g.r_fr, g.tau_lo))
    least = np.minimum(np.minimum(np.minimum(np.minimum(flank, tip), line), root), corner)
    return np.where(flank <= least, 1, np.where(tip <= least, 2, np.where(line <= least, 3,
                                                                         np.where(root <= least, 4, 0))))


def circ_sigma(code, d, a, g):
    """(σ, aux) of feature ``code`` of sd_circ at (d, a): σ the smooth signed term (|σ| the term where it
    holds), aux the flank's foot roll length (+inf otherwise)."""
    sf, _, lf = _flank_sigma(d, a, g.r_bg, g.beta_bg)
    sigma = np.where(code == 1, sf, np.where(code == 2, d - g.r_fg, d - g.r_ag))
    return sigma, np.where(code == 1, lf, INF)


def flex_sigma(code, d, a, g):
    """(σ, aux) of feature ``code`` of sd_flex at (d, a = |φ|): aux the flank's foot roll length, the
    radial line's distance along it (d cos(a − β_bR)), +inf otherwise."""
    sf, _, lf = _flank_sigma(d, a, g.r_br, g.beta_br)
    sl = d * np.sin(a - g.beta_br)
    sigma = np.where(code == 1, sf, np.where(code == 2, d - g.r_ar, np.where(code == 3, sl, d - g.r_fr)))
    aux = np.where(code == 1, lf, np.where(code == 3, d * np.cos(a - g.beta_br), INF))
    return sigma, aux


def circ_holds(code, d, a, aux, h, g):
    """(holds, K_σ): feature ``code`` of sd_circ finite and smooth at every point within h of (d, a)
    (foot roll length ``aux``), and the bound of |Hess σ| there."""
    d_min = d - h
    l_min = np.sqrt(np.maximum((d_min - g.r_bg) * (d_min + g.r_bg), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        da = h / d_min
        dl = h * g.r_bg / l_min
        flank = ((d_min > g.r_bg) & (l_min > 0.0) & (a > da) & (a + da < 0.5 * g.pitch_g)
                 & (aux - dl >= g.l_ag) & (aux + dl <= g.l_fg))
        k = np.where(code == 1, 1.0 / l_min, 1.0 / d_min)
    ok = np.where(code == 1, flank, np.where(code == 2, a + da <= g.tau_fg, a - da >= g.tau_ag))
    return ok & (code > 0) & (d_min > 0.0), k


def flex_holds(code, d, a, aux, h, g):
    """(holds, K_σ) of feature ``code`` of sd_flex within h of (d, a = |φ|) (``aux``: flex_sigma's)."""
    d_min = d - h
    l_min = np.sqrt(np.maximum((d_min - g.r_br) * (d_min + g.r_br), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        da = h / d_min
        dl = h * g.r_br / l_min
        flank = ((d_min > g.r_br) & (l_min > 0.0) & (a > da)
                 & (aux - dl >= g.l_lo) & (aux + dl <= g.l_ar))
        k = np.where(code == 1, 1.0 / l_min, np.where(code == 3, 0.0, 1.0 / d_min))
    line = (g.r_br > g.r_fr) & (a > da) & (aux - h >= g.r_fr) & (aux + h <= g.r_br)
    ok = np.where(code == 1, flank, np.where(code == 2, a + da <= g.tau_ar,
                                             np.where(code == 3, line, a - da >= g.tau_lo)))
    return ok & (code > 0) & (d_min > 0.0), k


def sub_bound(s_x, s_y, ok, k, s):
    """(2): the lower bound −max(|σ_x|, |σ_y|) − K s² / 8 of the signed distance between two points s
    apart where the term holds (``ok``, both ends), −inf elsewhere."""
    return np.where(ok, -np.maximum(np.abs(s_x), np.abs(s_y)) - 0.125 * k * s * s, -INF)


def clears_end(s_v, s_y, ok, k, s):
    """The stretch between an end vertex v (term σ_v = ± d0, its least) and a point y s away holds no
    point below −d0 (the conditions above; ``ok`` and K for the stretch)."""
    d0 = np.abs(s_v)
    gy = np.where(s_v > 0.0, -s_y, s_y)
    return ok & (gy + d0 >= 0.5 * k * s * s) & (gy <= d0 - 0.125 * k * s * s)


CIRC_CODES = (1, 2, 3)
FLEX_CODES = (1, 2, 3, 4)


class PieceCertificate:
    """The term certificates of one group of outline pieces for cycle.pruned_golden, given to
    reference.Clearance.deepest_overlap as ``certify``, as the kernels ran them (df7dfc5): each end
    vertex inside the other body (f < 0; the circular spline outline's two ends, no vertices, come
    as +inf) names the smooth term least there (circ_feature / flex_feature: its code, and the sign of its σ,
    whose size is −f there); the piece's points are located in the other body's frame and both ends'
    terms evaluated there. A stretch with an end vertex is checked at its other end alone, for every
    point within its whole length s of it; a stretch between two evaluated points at both, within
    s / 2. The piece's curvature bound: an involute of roll t 1 / (r_b t), an arc 1 / r, a radial line
    0. Arrays (m, 1, c) as pruned_golden's."""

    def __init__(self, cl, name, grp, pl, lo, hi, f_lo, f_hi, scale, slope):
        self.cl, self.name, self.grp, self.pl = cl, name, grp, pl
        self.flex = name.startswith("flex")       # points of the flexspline: sd_circ's terms
        self.scale, self.slope, self.lo, self.hi = scale, slope, lo, hi
        self.g = M.Geometry(*[cl._ex(x) for x in cl.g])
        self.code_lo, self.v_lo = self._vertex(lo, f_lo)
        self.code_hi, self.v_hi = self._vertex(hi, f_hi)

    def _vertex(self, t, f):
        """(code, σ) of an end vertex at parameter t with value f: the least term's code where f < 0
        (else 0), σ = ± (−f) with that term's sign."""
        d, a = self._polar(t)
        if self.flex:
            code = circ_feature(d, a, self.g)
            sig, _ = circ_sigma(code, d, a, self.g)
        else:
            code = flex_feature(d, a, self.g)
            sig, _ = flex_sigma(code, d, a, self.g)
        code = np.where(f < 0.0, code, 0)
        return code, np.where(sig > 0.0, -f, f)

    def _polar(self, t):
        """(d, a): the piece points at t in the other body's polar frame, a its reduced angle."""
        r, ang = self.cl._piece_point(self.name, self.grp, t)
        if self.flex:
            d, th = flex_to_circ(r, ang, self.pl.expand(), self.cl._ex(self.cl.r_m))
            return d, circ_reduced(th, self.g)
        d, ph = circ_to_flex(r, ang, self.pl.expand(), self.cl._ex(self.cl.r_m))
        return d, np.abs(ph)

    def at(self, t):
        """The terms at parameters t: the point (d, a) and, for the lower and the upper end's feature,
        σ and its auxiliary value (circ_sigma / flex_sigma)."""
        d, a = self._polar(t)
        sig = circ_sigma if self.flex else flex_sigma
        s_lo, x_lo = sig(self.code_lo, d, a, self.g)
        s_hi, x_hi = sig(self.code_hi, d, a, self.g)
        return dict(d=d, a=a, s_lo=s_lo, x_lo=x_lo, s_hi=s_hi, x_hi=x_hi)

    def _length(self, x, y):
        return (y - x) * (self.scale + self.slope * (x + y))

    def _curvature(self, x):
        """Bound of the pieces' curvature from parameter x up (x the lower)."""
        g = self.g
        with np.errstate(divide="ignore"):
            if self.name.endswith("inv"):
                r_b = g.r_br if self.flex else g.r_bg
                return np.where(x > 0.0, 1.0 / (r_b * np.maximum(x, 0.0)), INF)
            if self.name.endswith("arc"):
                return 1.0 / self.grp["radius"] + 0.0 * x
        return 0.0 * x

    def _holds(self, code, p, side, h):
        """circ_holds / flex_holds of ``code`` at the point p (its auxiliary value of
        ``side``) within h."""
        hold = circ_holds if self.flex else flex_holds
        return hold(code, p["d"], p["a"], p["x_" + side], h, self.g)

    def bound(self, p, q, x, y):
        """sub_bound between parameters x < y (evaluated points p, q), the higher of the
        two ends' features."""
        s = self._length(x, y)
        out = -INF
        for code, side in ((self.code_lo, "lo"), (self.code_hi, "hi")):
            ok_p, k_p = self._holds(code, p, side, 0.5 * s)
            ok_q, k_q = self._holds(code, q, side, 0.5 * s)
            k = np.maximum(k_p, k_q) + self._curvature(x)
            out = np.maximum(out, sub_bound(p["s_" + side], q["s_" + side], ok_p & ok_q, k, s))
        return out

    def end_lo(self, q, y):
        """(clears, bound) of the stretch from the lower end vertex to parameter y (its point q):
        clears_end, and sub_bound with the vertex's term."""
        s = self._length(self.lo, y)
        ok, k = self._holds(self.code_lo, q, "lo", s)
        k = k + self._curvature(self.lo)
        return (clears_end(self.v_lo, q["s_lo"], ok, k, s),
                sub_bound(self.v_lo, q["s_lo"], ok, k, s))

    def end_hi(self, p, x):
        """(clears, bound) of the stretch from parameter x (its point p) to the upper end vertex."""
        s = self._length(x, self.hi)
        ok, k = self._holds(self.code_hi, p, "hi", s)
        k = k + self._curvature(x)
        return (clears_end(self.v_hi, p["s_hi"], ok, k, s),
                sub_bound(self.v_hi, p["s_hi"], ok, k, s))
