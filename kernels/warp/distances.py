"""Warp device code, candidate points: the points of either outline where a local minimum of the
signed distance to the other body can sit (tip and root corners, flank points on the common tangents
of the base circles, arc points on the line of centres, radial-line points), their signed distances
(``flex_points_sd``, ``circ_points_sd``: reference.Clearance._flex_points_sd, _circ_points_sd), the
candidate-point reduction ``gap_candidates`` and the corner clearances ``h_rg``, ``h_gr`` of
reference.Clearance. Lengths in mm, angles in rad."""
# (no ``from __future__ import annotations``: Warp evaluates the annotations of the closures below)


def make(wp, real, ns):
    """Build this module's functions for ``real``; ``ns``: the constants, kernels.warp.geometry and
    kernels.warp.placement. Returns the locals."""
    INF, ONE, PI, TINY, TWO, ZERO = ns.INF, ns.ONE, ns.PI, ns.TINY, ns.TWO, ns.ZERO
    Geometry, Placement = ns.Geometry, ns.Placement
    circ_to_flex, flex_centre, flex_to_circ = ns.circ_to_flex, ns.flex_centre, ns.flex_to_circ
    involute_polar, sd_circ, sd_flex, wrap_angle = ns.involute_polar, ns.sd_circ, ns.sd_flex, ns.wrap_angle

    # ------------------------------------------------------------------ candidate points

    @wp.func
    def common_tangents(pl: Placement, g: Geometry, r_m: real):
        """Normal angles (circular spline frame) of the two external common tangents of the base
        circles, and whether they exist: (angle_1, angle_2, ok)."""
        fx, fy = flex_centre(pl, r_m)
        dist = wp.sqrt(fx * fx + fy * fy)
        k = g.r_bg - g.r_br
        ok = dist > k
        cos_g = wp.where(ok, k / wp.where(ok, dist, ONE), ONE)
        gam = wp.acos(wp.min(cos_g, ONE))
        base = wp.atan2(-fx, fy)                       # polar angle of O_F
        return base + gam, base - gam, ok

    @wp.func
    def flank_points_on_lines(theta_t: real, sgn: real, offset: real, r_b: real, beta_b: real,
                              l_lo: real, l_hi: real):
        """The reference's function for ONE tangent angle θ_T, ONE flank side (sgn = +1 left, −1
        right) and ONE tooth or space centred at half angle ``offset`` (j·pitch; 0 for the flexspline);
        the reference stacks sides × spaces × tangents. Returns (r, angle, valid)."""
        # left flank of space j: roll = β_b + j p − θ_T;  right flank: roll = β_b − j p + θ_T
        roll = wrap_angle(beta_b + sgn * (offset - theta_t))
        length = r_b * roll
        ok = (length >= l_lo) and (length <= l_hi)
        rr, half = involute_polar(wp.where(ok, roll, l_lo / r_b), r_b, beta_b)
        return rr, offset + sgn * half, ok

    @wp.func
    def line_of_centres(pl: Placement, r_m: real):
        """Polar angle of the direction circular spline centre → flexspline centre, and whether
        it is defined."""
        fx, fy = flex_centre(pl, r_m)
        return wp.atan2(-fx, fy), wp.sqrt(fx * fx + fy * fy) > TINY

    @wp.func
    def flex_points_sd(pl: Placement, r: real, a: real, g: Geometry, r_m: real):
        """Clearance._flex_points_sd: sd_circ of a flexspline point given polar in its gear frame."""
        d, th = flex_to_circ(r, a, pl, r_m)
        return sd_circ(d, th, g)

    @wp.func
    def circ_points_sd(pl: Placement, r: real, a: real, g: Geometry, r_m: real):
        """Clearance._circ_points_sd: sd_flex of a circular spline point given polar in its frame."""
        d, ph = circ_to_flex(r, a, pl, r_m)
        return sd_flex(d, ph, g)

    # the outline vertices (reference.Clearance.outline_vertices): 0–7 the flexspline's corners,
    # 8 + 4 (j + 1) + 2 side + (0 tip, 1 root) the circular spline's around space j
    Vertices = wp.types.vector(length=20, dtype=real)

    @wp.func
    def outline_vertices(pl: Placement, g: Geometry, r_m: real):
        """Clearance.outline_vertices: the signed distances at the 8 flexspline outline corners
        (flex_outline_corners) and the 12 circular spline corners (circ_outline_corners)."""
        v = Vertices()
        v[0] = flex_points_sd(pl, g.r_ar, g.tau_ar, g, r_m)
        v[1] = flex_points_sd(pl, g.r_ar, -g.tau_ar, g, r_m)
        v[2] = flex_points_sd(pl, g.r_lo, g.tau_lo, g, r_m)
        v[3] = flex_points_sd(pl, g.r_lo, -g.tau_lo, g, r_m)
        v[4] = flex_points_sd(pl, g.r_fr, g.tau_lo, g, r_m)
        v[5] = flex_points_sd(pl, g.r_fr, -g.tau_lo, g, r_m)
        v[6] = flex_points_sd(pl, g.r_fr, g.hp_r, g, r_m)
        v[7] = flex_points_sd(pl, g.r_fr, -g.hp_r, g, r_m)
        for jj in range(-1, 2):
            off = real(float(jj)) * g.pitch_g
            for q in range(2):
                sg = ONE - TWO * real(float(q))
                k = 8 + 4 * (jj + 1) + 2 * q
                v[k] = circ_points_sd(pl, g.r_ag, off + sg * g.tau_ag, g, r_m)
                v[k + 1] = circ_points_sd(pl, g.r_fg, off + sg * g.tau_fg, g, r_m)
        return v

    @wp.func
    def gap_candidates_from(pl: Placement, g: Geometry, r_m: real, v: Vertices):
        """The candidate-point logic of Clearance.gap_candidates, reduced on the fly, the outline
        vertices given (``v``, :func:`outline_vertices`): returns (min over the flexspline tip
        corners, min over the circular spline tip corners, min over all flexspline candidates, min
        over all circular spline candidates); invalid candidates count as +inf, as in the reference."""
        # flexspline points: corners (tip corners first: FLEX_TIP_CANDIDATES)
        f_tip = wp.min(v[0], v[1])
        vf = f_tip
        for k in range(2, 8):
            vf = wp.min(vf, v[k])
        # circular spline points: tip and root corners around spaces −1, 0, +1
        c_tip = INF
        vc = INF
        for k in range(8, 20, 2):
            c_tip = wp.min(c_tip, v[k])
            vc = wp.min(vc, wp.min(v[k], v[k + 1]))

        # flank against flank: common tangents of the base circles
        n1, n2, nok = common_tangents(pl, g, r_m)
        if nok:
            for q in range(2):
                sgn = ONE - TWO * real(float(q))
                for t in range(2):
                    nang = wp.where(t == 0, n1, n2)
                    r_, a_, ok_ = flank_points_on_lines(nang - pl.psi_t, sgn, ZERO, g.r_br, g.beta_br,
                                                        g.l_lo, g.l_ar)
                    if ok_:
                        vf = wp.min(vf, flex_points_sd(pl, r_, a_, g, r_m))
                    for jj in range(-1, 2):
                        r_, a_, ok_ = flank_points_on_lines(nang, sgn, real(float(jj)) * g.pitch_g,
                                                            g.r_bg, g.beta_bg, g.l_ag, g.l_fg)
                        if ok_:
                            vc = wp.min(vc, circ_points_sd(pl, r_, a_, g, r_m))

        # arc against arc: the line of centres, both directions
        th_u, uok = line_of_centres(pl, r_m)
        if uok:
            p = g.pitch_g
            for t in range(2):
                th_dir = wrap_angle(th_u + real(float(t)) * PI)    # circular spline frame
                ph_dir = wrap_angle(th_dir - pl.psi_t)              # flexspline frame
                aph = wp.abs(ph_dir)
                if aph <= g.tau_ar:
                    vf = wp.min(vf, flex_points_sd(pl, g.r_ar, ph_dir, g, r_m))
                if (aph >= g.tau_lo) and (aph <= g.hp_r):
                    vf = wp.min(vf, flex_points_sd(pl, g.r_fr, ph_dir, g, r_m))
                jn = wp.rint(th_dir / p)
                red = wp.abs(th_dir - jn * p)
                if wp.abs(jn) <= ONE:
                    if red <= g.tau_fg:
                        vc = wp.min(vc, circ_points_sd(pl, g.r_fg, th_dir, g, r_m))
                    if red >= g.tau_ag:
                        vc = wp.min(vc, circ_points_sd(pl, g.r_ag, th_dir, g, r_m))

        # radial line below the flexspline base circle against a circular spline flank
        if g.r_br > g.r_fr:
            fx, fy = flex_centre(pl, r_m)
            for q in range(2):
                sgn = ONE - TWO * real(float(q))
                ang = sgn * g.beta_br + pl.psi_t
                proj = -fx * wp.sin(ang) + fy * wp.cos(ang)
                for t in range(2):
                    s_len = wp.where(t == 0, g.r_bg - proj, -g.r_bg - proj)
                    if (s_len >= g.r_fr) and (s_len <= g.r_br):
                        vf = wp.min(vf, flex_points_sd(pl, s_len, sgn * g.beta_br, g, r_m))
        return f_tip, c_tip, vf, vc

    @wp.func
    def gap_candidates(pl: Placement, g: Geometry, r_m: real):
        """gap_candidates_from at the outline vertices computed here."""
        return gap_candidates_from(pl, g, r_m, outline_vertices(pl, g, r_m))

    @wp.func
    def h_rg(pl: Placement, g: Geometry, r_m: real):
        """Clearance.h_rg: the flexspline tip corners to the circular spline."""
        return wp.min(flex_points_sd(pl, g.r_ar, g.tau_ar, g, r_m),
                      flex_points_sd(pl, g.r_ar, -g.tau_ar, g, r_m))

    @wp.func
    def h_gr(pl: Placement, g: Geometry, r_m: real):
        """Clearance.h_gr: the circular spline tip corners of spaces −1, 0, +1 to tooth 0."""
        v = real(INF)
        for jj in range(-1, 2):
            off = real(float(jj)) * g.pitch_g
            v = wp.min(v, circ_points_sd(pl, g.r_ag, off + g.tau_ag, g, r_m))
            v = wp.min(v, circ_points_sd(pl, g.r_ag, off - g.tau_ag, g, r_m))
        return v

    return locals()
