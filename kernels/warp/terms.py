"""Warp device code, the term certificates of the deepest-overlap searches (kernels/term_bound.py,
term_bound.PieceCertificate): a piece point's terms (struct ``Terms``, ``piece_terms``), the holds
checks, the curvature bounds and the two certificates (``sub_bound``, ``clears_end``; ``end_bound``,
``pair_bound``: PieceCertificate.end_lo / end_hi and bound). Lengths in mm, angles in rad."""
# (no ``from __future__ import annotations``: Warp evaluates the annotations of the closures below)


def make(wp, real, ns):
    """Build this module's structs and functions for ``real``; ``ns``: the constants, geometry,
    placement. Returns the locals."""
    HALF, INF, ONE, ZERO = ns.HALF, ns.INF, ns.ONE, ns.ZERO
    Geometry, Placement = ns.Geometry, ns.Placement
    sd_circ_terms, sd_flex_terms = ns.sd_circ_terms, ns.sd_flex_terms
    flex_to_circ, circ_to_flex = ns.flex_to_circ, ns.circ_to_flex
    EIGHTH = real(0.125)

    @wp.func
    def circ_sigma(code: int, d: real, delta: real, l_d: real, g: Geometry):
        """term_bound.circ_sigma: (σ, aux) of feature |code| of sd_circ at (d, its flank's δ and l_d)."""
        s = real(ZERO)
        aux = real(INF)
        if code == 1:
            s = g.r_bg * delta
            aux = l_d - g.r_bg * delta
        elif code == 2:
            s = d - g.r_fg
        else:
            s = d - g.r_ag
        return s, aux

    @wp.func
    def flex_sigma(code: int, d: real, a: real, delta: real, l_d: real, g: Geometry):
        """term_bound.flex_sigma: (σ, aux) of feature |code| of sd_flex at (d, a = |φ|, its flank's δ
        and l_d)."""
        s = real(ZERO)
        aux = real(INF)
        if code == 1:
            s = g.r_br * delta
            aux = l_d - g.r_br * delta
        elif code == 2:
            s = d - g.r_ar
        elif code == 3:
            s = d * wp.sin(a - g.beta_br)
            aux = d * wp.cos(a - g.beta_br)
        else:
            s = d - g.r_fr
        return s, aux

    @wp.func
    def circ_holds(code: int, d: real, a: real, aux: real, h: real, g: Geometry):
        """term_bound.circ_holds: (holds within h of (d, a), K_σ)."""
        d_min = d - h
        ok = bool(False)
        k = real(INF)
        if (code > 0) and (d_min > ZERO):
            da = h / d_min
            if code == 1:
                l2 = (d_min - g.r_bg) * (d_min + g.r_bg)
                if (d_min > g.r_bg) and (l2 > ZERO):
                    l_min = wp.sqrt(l2)
                    dl = h * g.r_bg / l_min
                    ok = (a > da) and (a + da < HALF * g.pitch_g) and (aux - dl >= g.l_ag) and (aux + dl <= g.l_fg)
                    k = ONE / l_min
            elif code == 2:
                ok = a + da <= g.tau_fg
                k = ONE / d_min
            else:
                ok = a - da >= g.tau_ag
                k = ONE / d_min
        return ok, k

    @wp.func
    def flex_holds(code: int, d: real, a: real, aux: real, h: real, g: Geometry):
        """term_bound.flex_holds: (holds within h of (d, a = |φ|), K_σ)."""
        d_min = d - h
        ok = bool(False)
        k = real(INF)
        if (code > 0) and (d_min > ZERO):
            da = h / d_min
            if code == 1:
                l2 = (d_min - g.r_br) * (d_min + g.r_br)
                if (d_min > g.r_br) and (l2 > ZERO):
                    l_min = wp.sqrt(l2)
                    dl = h * g.r_br / l_min
                    ok = (a > da) and (aux - dl >= g.l_lo) and (aux + dl <= g.l_ar)
                    k = ONE / l_min
            elif code == 2:
                ok = a + da <= g.tau_ar
                k = ONE / d_min
            elif code == 3:
                ok = (g.r_br > g.r_fr) and (a > da) and (aux - h >= g.r_fr) and (aux + h <= g.r_br)
                k = ZERO
            else:
                ok = a - da >= g.tau_lo
                k = ONE / d_min
        return ok, k

    @wp.func
    def sub_bound(s_x: real, s_y: real, ok: bool, k: real, s: real):
        """term_bound.sub_bound: −max(|σ_x|, |σ_y|) − K s² / 8 where the term holds, else −inf."""
        return wp.where(ok, -wp.max(wp.abs(s_x), wp.abs(s_y)) - EIGHTH * k * s * s, -INF)

    @wp.func
    def clears_end(s_v: real, s_y: real, ok: bool, k: real, s: real):
        """term_bound.clears_end: the stretch from an end vertex (σ_v = ± d0) to a point s away (σ_y)
        holds no point below −d0."""
        d0 = wp.abs(s_v)
        gy = wp.where(s_v > ZERO, -s_y, s_y)
        return ok and (gy + d0 >= HALF * k * s * s) and (gy <= d0 - EIGHTH * k * s * s)

    VertexCodes = wp.types.vector(length=20, dtype=int)    # the codes of the 20 outline vertices

    @wp.struct
    class Terms:
        """A piece point's terms (PieceCertificate.at): the point (d, a) in the other body's frame, σ
        and aux of the lower and the upper end's feature."""
        d: real
        a: real
        s_lo: real
        x_lo: real
        s_hi: real
        x_hi: real

    @wp.func
    def piece_curvature(p: int, x: real, g: Geometry):
        """PieceCertificate._curvature of piece p from parameter x up (involutes 1 / (r_b t), arcs
        1 / r, radial lines 0)."""
        k = real(ZERO)
        if p < 2:
            k = wp.where(x > ZERO, ONE / (g.r_br * wp.max(x, ZERO)), INF)
        elif p == 2:
            k = ONE / g.r_ar
        elif p < 5:
            k = ONE / g.r_fr
        elif p < 7:
            k = ZERO
        elif p < 13:
            k = wp.where(x > ZERO, ONE / (g.r_bg * wp.max(x, ZERO)), INF)
        elif p < 16:
            k = ONE / g.r_fg
        else:
            k = ONE / g.r_ag
        return k

    @wp.func
    def piece_terms(p: int, r: real, ang: real, pl: Placement, g: Geometry, r_m: real, code_lo: int,
                    code_hi: int):
        """(signed distance, the code of its least term (sd_circ_terms, sd_flex_terms), Terms) of the
        point (r, ang) of piece p (its own body's polar frame) to the other body: piece_sd,
        PieceCertificate._vertex's code and PieceCertificate.at in one, the terms from the signed
        distance's own."""
        t = Terms()
        f = real(ZERO)
        code = int(0)
        if p < 7:
            d, th = flex_to_circ(r, ang, pl, r_m)
            f, code, a, delta, l_d = sd_circ_terms(d, th, g)
            t.d = d
            t.a = a
            if code_lo > 0:
                s_, x_ = circ_sigma(code_lo, d, delta, l_d, g)
                t.s_lo = s_
                t.x_lo = x_
            if code_hi > 0:
                s_, x_ = circ_sigma(code_hi, d, delta, l_d, g)
                t.s_hi = s_
                t.x_hi = x_
        else:
            d, ph = circ_to_flex(r, ang, pl, r_m)
            f, code, a, delta, l_d = sd_flex_terms(d, ph, g)
            t.d = d
            t.a = a
            if code_lo > 0:
                s_, x_ = flex_sigma(code_lo, d, a, delta, l_d, g)
                t.s_lo = s_
                t.x_lo = x_
            if code_hi > 0:
                s_, x_ = flex_sigma(code_hi, d, a, delta, l_d, g)
                t.s_hi = s_
                t.x_hi = x_
        return f, code, t

    @wp.func
    def term_holds(p: int, code: int, d: real, a: real, aux: real, h: real, g: Geometry):
        """circ_holds for a flexspline piece's point, flex_holds for a circular spline piece's."""
        ok = bool(False)
        k = real(INF)
        if p < 7:
            ok, k = circ_holds(code, d, a, aux, h, g)
        else:
            ok, k = flex_holds(code, d, a, aux, h, g)
        return ok, k

    @wp.func
    def pair_bound(p: int, tx: Terms, ty: Terms, x: real, s: real, code_lo: int, code_hi: int, g: Geometry):
        """PieceCertificate.bound: the higher sub_bound of the two ends' features between the evaluated
        points tx (parameter x, the lower) and ty, s apart."""
        curv = piece_curvature(p, x, g)
        h = HALF * s
        out = real(-INF)
        if code_lo > 0:
            ok_x, k_x = term_holds(p, code_lo, tx.d, tx.a, tx.x_lo, h, g)
            ok_y, k_y = term_holds(p, code_lo, ty.d, ty.a, ty.x_lo, h, g)
            out = sub_bound(tx.s_lo, ty.s_lo, ok_x and ok_y, wp.max(k_x, k_y) + curv, s)
        if code_hi > 0:
            ok_x, k_x = term_holds(p, code_hi, tx.d, tx.a, tx.x_hi, h, g)
            ok_y, k_y = term_holds(p, code_hi, ty.d, ty.a, ty.x_hi, h, g)
            out = wp.max(out, sub_bound(tx.s_hi, ty.s_hi, ok_x and ok_y, wp.max(k_x, k_y) + curv, s))
        return out

    @wp.func
    def end_bound(p: int, code: int, s_v: real, s_y: real, d: real, a: real, aux: real, s: real, curv: real,
                  g: Geometry):
        """PieceCertificate.end_lo / end_hi: (clears, bound) of the stretch s long from an end vertex
        (σ_v) to an evaluated point (d, a, σ_y, aux), checked within s of that point; ``curv`` the
        piece's curvature bound over the stretch."""
        ok, k = term_holds(p, code, d, a, aux, s, g)
        k = k + curv
        return clears_end(s_v, s_y, ok, k, s), sub_bound(s_v, s_y, ok, k, s)

    return locals()
