"""Warp device code, backlash: the flank side gaps of tooth 0 against space 0 (reference.flank_side_gap,
common_normal_gap, end_to_flank), flanks only (model 1.1): the separation along the common normal of
the involutes where it exists with both feet on the flanks, else the flank end points' distances to the
other flank. Lengths in mm, angles in rad."""
# (no ``from __future__ import annotations``: Warp evaluates the annotations of the closures below)


def make(wp, real, ns):
    """Build this module's functions for ``real``; ``ns``: the constants, kernels.warp.geometry,
    placement and distances. Returns the locals."""
    INF, ONE, ZERO = ns.INF, ns.ONE, ns.ZERO
    Geometry, Placement = ns.Geometry, ns.Placement
    circ_to_flex, common_tangents, flex_centre = ns.circ_to_flex, ns.common_tangents, ns.flex_centre
    flex_to_circ, point_distance, roll_involute = ns.flex_to_circ, ns.point_distance, ns.roll_involute
    wrap_angle = ns.wrap_angle

    @wp.func
    def common_normal_gap(pl: Placement, g: Geometry, r_m: real, s: real):
        """reference.common_normal_gap: the separation of the two infinite involutes of side s along
        their common normal, where it exists with both feet on the flanks; +inf elsewhere."""
        best = real(INF)
        n1, n2, nok = common_tangents(pl, g, r_m)
        if nok:
            fx, fy = flex_centre(pl, r_m)
            for k in range(2):
                n = wp.where(k == 0, n1, n2)
                l_g = g.r_bg * wrap_angle(g.beta_bg - s * n)
                l_r = g.r_br * wrap_angle(g.beta_br - s * (n - pl.psi_t))
                if (l_g >= g.l_ag) and (l_g <= g.l_fg) and (l_r >= g.l_lo) and (l_r <= g.l_ar):
                    best = wp.min(best, l_g - l_r + s * (fx * wp.cos(n) + fy * wp.sin(n)))
        return best

    @wp.func
    def end_to_flank(d: real, a: real, r_b: real, beta_b: real, l_lo: real, l_hi: real, r_lo: real,
                     t_lo: real, r_hi: real, t_hi: real, outward: real):
        """reference.end_to_flank: (counted, signed) distance of a flank end point to the other
        gear's flank piece."""
        delta = a - (beta_b - roll_involute(d, r_b))
        normal = outward * r_b * delta
        l_d = wp.sqrt(wp.max((d - r_b) * (d + r_b), ZERO))
        l_foot = l_d - r_b * delta
        on = (d > r_b) and (l_foot >= l_lo) and (l_foot <= l_hi)
        low = l_foot < l_lo
        end = point_distance(d, a, wp.where(low, r_lo, r_hi), wp.where(low, t_lo, t_hi))
        air = normal >= ZERO
        return wp.where(on, normal, wp.where(air, end, INF)), wp.where(on, normal, wp.where(air, end, -end))

    @wp.func
    def flank_side_gap(pl: Placement, g: Geometry, r_m: real, s: real):
        """reference.flank_side_gap (s = +1 left, −1 right): the signed distance between tooth 0's
        involute flank on that side (r_lo to r_aR) and space 0's (r_aG to r_fG), tip lands, root arcs
        and radial lines excluded: the smallest of (1) the separation along the common normal, where
        it exists with both feet on the flanks; (2) for each of the four flank end points, the signed
        normal distance r_b (|θ| − τ(d)) to the OTHER gear's flank where the normal's foot lies on that
        flank; (3) for an end point on the air side of the other infinite involute whose foot lies off
        the flank, its distance to that flank's nearer end. If none of these exists, the smallest end
        point distance signed by the side of the infinite involute."""
        inf_ = real(INF)            # bound first to a name that never changes (evaluate_finish_kernel)
        counted = common_normal_gap(pl, g, r_m, s)
        signed = real(INF)
        for q in range(2):                 # flexspline ends (tip corner, flank foot) → circular flank
            r = wp.where(q == 0, g.r_ar, g.r_lo)
            t = wp.where(q == 0, g.tau_ar, g.tau_lo)
            d, th = flex_to_circ(r, s * t, pl, r_m)
            c, e = end_to_flank(d, s * th, g.r_bg, g.beta_bg, g.l_ag, g.l_fg, g.r_ag, g.tau_ag,
                                g.r_fg, g.tau_fg, -ONE)
            counted = wp.min(counted, c)
            signed = wp.min(signed, e)
        for q in range(2):                 # circular ends (tip, root corner) → flexspline flank
            r = wp.where(q == 0, g.r_ag, g.r_fg)
            t = wp.where(q == 0, g.tau_ag, g.tau_fg)
            d, ph = circ_to_flex(r, s * t, pl, r_m)
            c, e = end_to_flank(d, s * ph, g.r_br, g.beta_br, g.l_lo, g.l_ar, g.r_lo, g.tau_lo,
                                g.r_ar, g.tau_ar, ONE)
            counted = wp.min(counted, c)
            signed = wp.min(signed, e)
        return wp.where(counted < inf_, counted, signed)

    return locals()
