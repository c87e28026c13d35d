"""Warp device code, the deepest overlap: the outline pieces of both bodies (``piece_range``,
``piece_point``: reference.Clearance.outline_pieces, _piece_point; ``piece_metric``), the Lipschitz
bound of the signed distance along a piece, the pruned golden-section search of every piece
(``deepest_overlap``: reference.Clearance.deepest_overlap) and the gap (reference.Clearance.gap: the
candidate gap, deepened where the bodies overlap). Lengths in mm, angles in rad."""
# (no ``from __future__ import annotations``: Warp evaluates the annotations of the closures below)
import math

from .. import reference as R


def make(wp, real, ns):
    """Build this module's functions for ``real``; ``ns``: the constants, kernels.warp.geometry,
    kernels.warp.distances. Returns the locals (GOLDEN, DEEP_ITERATIONS, DEEP_STRIDE and PRUNE_MARGIN
    among them: the reference's search constants, in ``real`` where they are lengths)."""
    HALF, INF, ONE, ZERO = ns.HALF, ns.INF, ns.ONE, ns.ZERO
    Geometry, Placement = ns.Geometry, ns.Placement
    circ_points_sd, flex_points_sd, gap_candidates = ns.circ_points_sd, ns.flex_points_sd, ns.gap_candidates
    gap_candidates_from, outline_vertices, Vertices = ns.gap_candidates_from, ns.outline_vertices, ns.Vertices
    involute_polar = ns.involute_polar

    # ------------------------------------------------------------------ clearances at one ψ

    GOLDEN = real((math.sqrt(5.0) - 1.0) / 2.0)
    DEEP_ITERATIONS = R.DEEP_ITERATIONS
    DEEP_STRIDE = R.DEEP_STRIDE
    PRUNE_MARGIN = real(R.PRUNE_MARGIN)

    @wp.func
    def piece_range(p: int, g: Geometry):
        """Clearance.outline_pieces: parameter range of outline piece p (0–6 flexspline: flanks,
        tip land, root arcs, radial lines; 7–19 circular spline: flanks of spaces −1, 0, +1, root
        arcs, tip lands out to ± 1.5 pitches)."""
        pe = g.pitch_g
        lo = real(ZERO)
        hi = real(ZERO)
        if p < 2:
            lo = g.l_lo / g.r_br
            hi = g.l_ar / g.r_br
        elif p == 2:
            lo = -g.tau_ar
            hi = g.tau_ar
        elif p == 3:
            lo = g.tau_lo
            hi = g.hp_r
        elif p == 4:
            lo = -g.hp_r
            hi = -g.tau_lo
        elif p < 7:
            lo = g.r_fr
            hi = wp.max(g.r_br, g.r_fr)
        elif p < 13:
            lo = g.l_ag / g.r_bg
            hi = g.l_fg / g.r_bg
        elif p < 16:
            j = real(float(p - 14))
            lo = j * pe - g.tau_fg
            hi = j * pe + g.tau_fg
        elif p == 16:
            lo = -real(1.5) * pe
            hi = -pe - g.tau_ag
        elif p == 17:
            lo = -pe + g.tau_ag
            hi = -g.tau_ag
        elif p == 18:
            lo = g.tau_ag
            hi = pe - g.tau_ag
        else:
            lo = pe + g.tau_ag
            hi = real(1.5) * pe
        return lo, hi

    @wp.func
    def piece_ends(p: int):
        """reference.VERTEX_ENDS of piece p: the indices of its lower and upper end among the outline
        vertices (outline_vertices); −1: an end of the circular spline outline (± 1.5 pitches), no
        vertex."""
        lo = int(0)
        hi = int(0)
        if p < 2:                        # flanks: foot (r_lo, ± τ_lo) to tip corner
            lo = 2 + p
            hi = p
        elif p == 2:                     # tip land
            lo = 1
            hi = 0
        elif p == 3:                     # root arcs
            lo = 4
            hi = 6
        elif p == 4:
            lo = 7
            hi = 5
        elif p < 7:                      # radial lines r_fR … r_bR at ± β_bR (= ± τ_lo there)
            lo = p - 1
            hi = p - 3
        elif p < 13:                     # circular spline flanks: tip corner to root corner
            lo = 8 + 2 * (p - 7)
            hi = lo + 1
        elif p < 16:                     # root arcs of spaces −1, 0, +1
            lo = 11 + 4 * (p - 13)
            hi = 9 + 4 * (p - 13)
        elif p == 16:                    # tip lands
            lo = -1
            hi = 10
        elif p == 17:
            lo = 8
            hi = 14
        elif p == 18:
            lo = 12
            hi = 18
        else:
            lo = 16
            hi = -1
        return lo, hi

    @wp.func
    def piece_point(p: int, t: real, g: Geometry):
        """Polar point of piece p at parameter t (the ``point`` closures of deepest_overlap)."""
        r = real(ZERO)
        a = real(ZERO)
        if p < 2:
            rr, half = involute_polar(t, g.r_br, g.beta_br)
            r = rr
            a = wp.where(p == 0, half, -half)
        elif p == 2:
            r = g.r_ar
            a = t
        elif p < 5:
            r = g.r_fr
            a = t
        elif p < 7:
            r = t
            a = wp.where(p == 5, g.beta_br, -g.beta_br)
        elif p < 13:
            q = p - 7
            j = real(float(q // 2 - 1))
            rr, half = involute_polar(t, g.r_bg, g.beta_bg)
            r = rr
            a = j * g.pitch_g + wp.where(q % 2 == 0, half, -half)
        elif p < 16:
            r = g.r_fg
            a = t
        else:
            r = g.r_ag
            a = t
        return r, a

    @wp.func
    def piece_sd(p: int, t: real, pl: Placement, g: Geometry, r_m: real):
        """Signed distance of the point of piece p at t to the other body."""
        r, a = piece_point(p, t, g)
        v = ZERO
        if p < 7:
            v = flex_points_sd(pl, r, a, g, r_m)
        else:
            v = circ_points_sd(pl, r, a, g, r_m)
        return v

    @wp.func
    def piece_metric(p: int, g: Geometry):
        """Clearance.piece_metric: (scale, slope) of piece p; arc length between parameters x < y is
        (y − x)(scale + slope (x + y))."""
        scale = real(ZERO)
        slope = real(ZERO)
        if p < 2:
            slope = HALF * g.r_br
        elif p == 2:
            scale = g.r_ar
        elif p < 5:
            scale = g.r_fr
        elif p < 7:
            scale = ONE
        elif p < 13:
            slope = HALF * g.r_bg
        elif p < 16:
            scale = g.r_fg
        else:
            scale = g.r_ag
        return scale, slope

    @wp.func
    def lipschitz_bound(x: real, y: real, f_x: real, f_y: real, scale: real, slope: real):
        """reference.lipschitz_bound: no point of the piece between x and y is below this."""
        return HALF * (f_x + f_y - (y - x) * (scale + slope * (x + y)))

    @wp.func
    def deepest_overlap(pl: Placement, g: Geometry, r_m: real, start: real, v: Vertices):
        """Clearance.deepest_overlap: min(start, each outline piece's minimum), each piece searched by
        golden section (DEEP_ITERATIONS steps over its whole length) between its ends, the outline
        vertices ``v`` (outline_vertices; the circular spline outline's two ends are evaluated
        here), the search starting from the lowest vertex; a piece or a search whose Lipschitz bound
        is not below best + PRUNE_MARGIN stops (pruned_golden); a piece of zero length is not
        searched.

        Written as one loop over the evaluations of a piece (e = 0: lo, 1: hi, each taken from the
        vertices but the outline's ends, 2: c, 3: d, then the golden steps, the last of which only
        narrows the bracket, then the middle of the last bracket), so that piece_sd has one call
        site: the GPU compilers inline every call, and seven sites made the kernels seven times
        larger. (The last step's new point would only feed one more bound check, and a piece that
        check stops has its middle above best + PRUNE_MARGIN: the result is the same.)"""
        # Warp caches a constant such as real(INF) in one variable and binds the first name given it
        # to that variable; a loop that then changes the name writes the cached constant (warp-lang
        # 1.19). Binding each constant first to a name that never changes keeps the others copies.
        inf_ = real(INF)
        zero_ = real(ZERO)
        best = start
        for q in range(20):
            best = wp.min(best, v[q])
        last = DEEP_ITERATIONS + 3      # the last step's bracket, whose middle ends the piece
        for p in range(20):
            lo, hi = piece_range(p, g)
            scale, slope = piece_metric(p, g)
            i_lo, i_hi = piece_ends(p)
            a = lo
            b = hi
            c = b - GOLDEN * (b - a)
            d = a + GOLDEN * (b - a)
            fa = real(INF)
            fb = real(INF)
            fc = real(INF)
            fd = real(INF)
            left = bool(False)
            alive = hi > lo                  # a radial line of zero length (r_fR ≥ r_bR): no piece
            e = int(0)
            while alive:
                x = lo
                here = bool(True)               # evaluated here (not a vertex)
                if e == 0:
                    here = i_lo < 0
                elif e == 1:
                    x = hi
                    here = i_hi < 0
                elif e == 2:
                    x = c
                elif e == 3:
                    x = d
                else:                           # a golden step
                    left = fc <= fd
                    if left:
                        b = d
                        fb = fd
                        d = c
                        fd = fc
                        c = b - GOLDEN * (b - a)
                        x = c
                    else:
                        a = c
                        fa = fc
                        c = d
                        fc = fd
                        d = a + GOLDEN * (b - a)
                        x = d
                    if e == last:
                        x = HALF * (a + b)
                fx = real(INF)
                if here:
                    fx = piece_sd(p, x, pl, g, r_m)
                if e == 0:
                    fa = fx
                    if i_lo >= 0:
                        fa = v[i_lo]
                elif e == 1:
                    fb = fx
                    if i_hi >= 0:
                        fb = v[i_hi]
                    best = wp.min(best, wp.min(fa, fb))
                    alive = lipschitz_bound(a, b, fa, fb, scale, slope) < best + PRUNE_MARGIN
                elif e == 2:
                    fc = fx
                elif e < last:
                    if e == 3:
                        fd = fx
                    elif left:
                        fc = fx
                    else:
                        fd = fx
                    low = wp.min(wp.min(lipschitz_bound(a, c, fa, fc, scale, slope),
                                        lipschitz_bound(c, d, fc, fd, scale, slope)),
                                 lipschitz_bound(d, b, fd, fb, scale, slope))
                    alive = low < best + PRUNE_MARGIN
                else:
                    best = wp.min(best, fx)
                    alive = False
                e = e + 1
        return best

    @wp.func
    def gap(pl: Placement, g: Geometry, r_m: real, ceiling: real):
        """Clearance.gap(ψ, ceiling): the candidate gap, deepened where the bodies overlap, the search
        started from min(candidate gap, ceiling) (+inf: none)."""
        verts = outline_vertices(pl, g, r_m)
        f_tip, c_tip, vf, vc = gap_candidates_from(pl, g, r_m, verts)
        v = wp.min(vf, vc)
        if v < ZERO:
            v = deepest_overlap(pl, g, r_m, wp.min(v, ceiling), verts)
        return v

    return locals()
