/* kernels/opencl/deep.cl — the clearances at one ψ: h_RG, h_GR, the outline pieces and the
 * deepest-overlap search along them (reference.Clearance.deepest_overlap), the candidate minima
 * and the gap. Needs geometry.cl, placement.cl and candidates.cl. */

/* ------------------------------------------------------------------------ clearances at one ψ
 *
 * From here on the per-design evaluation of reference.evaluate (_evaluate_chunk), as the Warp
 * dialect (kernels/warp/) has it: the functions below carry the same names as the Warp ones. The
 * wave generator of one design is passed as a Wave (placement.cl, built by load_wave: its rows
 * already offset to the design's). DEEP_STRIDE, DEEP_ITERATIONS and PRUNE_MARGIN are reference's, given by
 * the host as -D defines (the defaults below are the reference's values). */

#ifndef DEEP_STRIDE
#define DEEP_STRIDE 6
#endif
#ifndef DEEP_ITERATIONS
#define DEEP_ITERATIONS 28
#endif
#ifndef PRUNE_MARGIN
#define PRUNE_MARGIN 1e-4
#endif
#define SWG_GOLDEN ((real)0.61803398874989484820)   /* (√5 − 1) / 2 */
#define SWG_PRUNE_MARGIN ((real)PRUNE_MARGIN)
#define N_PIECES 20

/* Clearance.h_rg: the flexspline tip corners to the circular spline. */
real h_rg(const Placement *pl, const Geometry *g, real r_m)
{
    return fmin(flex_points_sd(pl, g->r_ar, g->tau_ar, r_m, g),
                flex_points_sd(pl, g->r_ar, -g->tau_ar, r_m, g));
}

/* Clearance.h_gr: the circular spline tip corners of spaces −1, 0, +1 to tooth 0. */
real h_gr(const Placement *pl, const Geometry *g, real r_m)
{
    real v = SWG_INF;
    for (int jj = -1; jj <= 1; ++jj) {
        real off = (real)jj * g->pitch_g;
        v = fmin(v, circ_points_sd(pl, g->r_ag, off + g->tau_ag, r_m, g));
        v = fmin(v, circ_points_sd(pl, g->r_ag, off - g->tau_ag, r_m, g));
    }
    return v;
}

/* Clearance.outline_pieces: parameter range [*lo, *hi] of outline piece p (0–6 flexspline: flanks,
 * tip land, root arcs, radial lines; 7–19 circular spline: flanks of spaces −1, 0, +1, root arcs,
 * tip lands out to ± 1.5 pitches). */
void piece_range(int p, const Geometry *g, real *lo, real *hi)
{
    real pe = g->pitch_g;
    if (p < 2) {
        *lo = g->l_lo / g->r_br;  *hi = g->l_ar / g->r_br;
    } else if (p == 2) {
        *lo = -g->tau_ar;  *hi = g->tau_ar;
    } else if (p == 3) {
        *lo = g->tau_lo;  *hi = g->hp_r;
    } else if (p == 4) {
        *lo = -g->hp_r;  *hi = -g->tau_lo;
    } else if (p < 7) {
        *lo = g->r_fr;  *hi = fmax(g->r_br, g->r_fr);
    } else if (p < 13) {
        *lo = g->l_ag / g->r_bg;  *hi = g->l_fg / g->r_bg;
    } else if (p < 16) {
        real j = (real)(p - 14);
        *lo = j * pe - g->tau_fg;  *hi = j * pe + g->tau_fg;
    } else if (p == 16) {
        *lo = (real)-1.5 * pe;  *hi = -pe - g->tau_ag;
    } else if (p == 17) {
        *lo = -pe + g->tau_ag;  *hi = -g->tau_ag;
    } else if (p == 18) {
        *lo = g->tau_ag;  *hi = pe - g->tau_ag;
    } else {
        *lo = pe + g->tau_ag;  *hi = (real)1.5 * pe;
    }
}

/* Polar point (*r, *a) of piece p at parameter t (the `point` closures of deepest_overlap). */
void piece_point(int p, real t, const Geometry *g, real *r, real *a)
{
    real rr, hf;
    if (p < 2) {
        involute_polar(t, g->r_br, g->beta_br, &rr, &hf);
        *r = rr;
        *a = p == 0 ? hf : -hf;
    } else if (p == 2) {
        *r = g->r_ar;  *a = t;
    } else if (p < 5) {
        *r = g->r_fr;  *a = t;
    } else if (p < 7) {
        *r = t;  *a = p == 5 ? g->beta_br : -g->beta_br;
    } else if (p < 13) {
        int q = p - 7;
        real j = (real)(q / 2 - 1);
        involute_polar(t, g->r_bg, g->beta_bg, &rr, &hf);
        *r = rr;
        *a = j * g->pitch_g + (q % 2 == 0 ? hf : -hf);
    } else if (p < 16) {
        *r = g->r_fg;  *a = t;
    } else {
        *r = g->r_ag;  *a = t;
    }
}

/* Signed distance of the point of piece p at t to the other body. */
real piece_sd(int p, real t, const Placement *pl, const Geometry *g, real r_m)
{
    real r, a;
    piece_point(p, t, g, &r, &a);
    return p < 7 ? flex_points_sd(pl, r, a, r_m, g) : circ_points_sd(pl, r, a, r_m, g);
}

/* Clearance.piece_metric: (*scale, *slope) of piece p; the arc length between parameters x < y is
 * (y − x)(scale + slope (x + y)). */
void piece_metric(int p, const Geometry *g, real *scale, real *slope)
{
    *scale = (real)0.0;
    *slope = (real)0.0;
    if (p < 2)
        *slope = (real)0.5 * g->r_br;
    else if (p == 2)
        *scale = g->r_ar;
    else if (p < 5)
        *scale = g->r_fr;
    else if (p < 7)
        *scale = (real)1.0;
    else if (p < 13)
        *slope = (real)0.5 * g->r_bg;
    else if (p < 16)
        *scale = g->r_fg;
    else
        *scale = g->r_ag;
}

/* reference.lipschitz_bound: no point of the piece between x and y is below this. */
real lipschitz_bound(real x, real y, real f_x, real f_y, real scale, real slope)
{
    return (real)0.5 * (f_x + f_y - (y - x) * (scale + slope * (x + y)));
}

/* reference.VERTEX_ENDS of piece p: the indices of its lower (*lo) and upper (*hi) end among the
 * outline vertices (outline_vertices); −1: an end of the circular spline outline (± 1.5 pitches). */
void piece_ends(int p, int *lo, int *hi)
{
    if (p < 2) {                    /* flanks: foot (r_lo, ± τ_lo) to tip corner */
        *lo = 2 + p;  *hi = p;
    } else if (p == 2) {            /* tip land */
        *lo = 1;  *hi = 0;
    } else if (p == 3) {            /* root arcs */
        *lo = 4;  *hi = 6;
    } else if (p == 4) {
        *lo = 7;  *hi = 5;
    } else if (p < 7) {             /* radial lines r_fR … r_bR at ± β_bR (= ± τ_lo there) */
        *lo = p - 1;  *hi = p - 3;
    } else if (p < 13) {            /* circular spline flanks: tip corner to root corner */
        *lo = 8 + 2 * (p - 7);  *hi = *lo + 1;
    } else if (p < 16) {            /* root arcs of spaces −1, 0, +1 */
        *lo = 11 + 4 * (p - 13);  *hi = 9 + 4 * (p - 13);
    } else if (p == 16) {           /* tip lands */
        *lo = -1;  *hi = 10;
    } else if (p == 17) {
        *lo = 8;  *hi = 14;
    } else if (p == 18) {
        *lo = 12;  *hi = 18;
    } else {
        *lo = 16;  *hi = -1;
    }
}

/* Clearance.deepest_overlap: min(best, each outline piece's minimum), each piece searched by golden
 * section (DEEP_ITERATIONS steps over its whole length) between its ends, the outline vertices v
 * (outline_vertices; the circular spline outline's two ends are evaluated here), the search
 * starting from the lowest vertex; a piece or a search whose Lipschitz bound is not below
 * best + PRUNE_MARGIN stops (pruned_golden); a piece of zero length is not searched. One loop over
 * the evaluations of a piece (e = 0: lo, 1: hi, each taken from the vertices but the outline's
 * ends, 2: c, 3: d, the golden steps, the last of which only narrows the bracket, the middle of the
 * last bracket), so that piece_sd has one call site: GPU compilers inline every call. */
real deepest_overlap(const Placement *pl, const Geometry *g, real r_m, real best, const real v[N_VERTICES])
{
    const int last = DEEP_ITERATIONS + 3;   /* the last step's bracket, whose middle ends the piece */
    for (int q = 0; q < N_VERTICES; ++q)
        best = fmin(best, v[q]);
#pragma unroll 1
    for (int p = 0; p < N_PIECES; ++p) {
        real lo, hi, scale, slope;
        int i_lo, i_hi;
        piece_range(p, g, &lo, &hi);
        piece_metric(p, g, &scale, &slope);
        piece_ends(p, &i_lo, &i_hi);
        real a = lo, b = hi;
        real c = b - SWG_GOLDEN * (b - a);
        real d = a + SWG_GOLDEN * (b - a);
        real fa = SWG_INF, fb = SWG_INF, fc = SWG_INF, fd = SWG_INF;
        int left = 0, alive = hi > lo;      /* a radial line of zero length (r_fR ≥ r_bR): no piece */
#pragma unroll 1
        for (int e = 0; alive; ++e) {
            real x = lo;
            int here = 1;                   /* evaluated here (not a vertex) */
            if (e == 0) {
                here = i_lo < 0;
            } else if (e == 1) {
                x = hi;
                here = i_hi < 0;
            } else if (e == 2) {
                x = c;
            } else if (e == 3) {
                x = d;
            } else {                        /* a golden step */
                left = fc <= fd;
                if (left) {
                    b = d;  fb = fd;  d = c;  fd = fc;
                    c = b - SWG_GOLDEN * (b - a);
                    x = c;
                } else {
                    a = c;  fa = fc;  c = d;  fc = fd;
                    d = a + SWG_GOLDEN * (b - a);
                    x = d;
                }
                if (e == last)
                    x = (real)0.5 * (a + b);
            }
            const real fx = here ? piece_sd(p, x, pl, g, r_m) : SWG_INF;
            if (e == 0) {
                fa = i_lo >= 0 ? v[i_lo] : fx;
            } else if (e == 1) {
                fb = i_hi >= 0 ? v[i_hi] : fx;
                best = fmin(best, fmin(fa, fb));
                alive = lipschitz_bound(a, b, fa, fb, scale, slope) < best + SWG_PRUNE_MARGIN;
            } else if (e == 2) {
                fc = fx;
            } else if (e < last) {
                if (e == 3)
                    fd = fx;
                else if (left)
                    fc = fx;
                else
                    fd = fx;
                real low = fmin(fmin(lipschitz_bound(a, c, fa, fc, scale, slope),
                                     lipschitz_bound(c, d, fc, fd, scale, slope)),
                                lipschitz_bound(d, b, fd, fb, scale, slope));
                alive = low < best + SWG_PRUNE_MARGIN;
            } else {
                best = fmin(best, fx);
                alive = 0;
            }
        }
    }
    return best;
}

/* Reductions of gap_candidates, the outline vertices given (v: outline_vertices): min over the
 * flexspline tip corners (*f_tip), the circular spline tip corners (*c_tip) and every candidate
 * (*gc, the candidate gap of Clearance.sweep). (verts: v is the name of the reduction below.) */
void candidate_minima_from(const Placement *pl, const Geometry *g, real r_m, const real verts[N_VERTICES],
                           real *f_tip, real *c_tip, real *gc)
{
    real vf[N_FLEX_CANDIDATES], vc[N_CIRC_CANDIDATES];
    gap_candidates(pl, g, r_m, verts, vf, vc);
    real hrg = fmin(vf[0], vf[1]);                              /* FLEX_TIP_CANDIDATES */
    real hgr = vc[0];                                           /* CIRC_TIP_CANDIDATES */
    for (int q = 2; q < 12; q += 2)
        hgr = fmin(hgr, vc[q]);
    real v = SWG_INF;
    for (int q = 0; q < N_FLEX_CANDIDATES; ++q)
        v = fmin(v, vf[q]);
    for (int q = 0; q < N_CIRC_CANDIDATES; ++q)
        v = fmin(v, vc[q]);
    *f_tip = hrg;
    *c_tip = hgr;
    *gc = v;
}

/* candidate_minima_from at the outline vertices computed here. */
void candidate_minima(const Placement *pl, const Geometry *g, real r_m, real *f_tip, real *c_tip,
                      real *gc)
{
    real v[N_VERTICES];
    outline_vertices(pl, g, r_m, v);
    candidate_minima_from(pl, g, r_m, v, f_tip, c_tip, gc);
}

/* Clearance.gap(ψ, ceiling): the candidate gap, deepened where the bodies overlap, the search
 * started from min(candidate gap, ceiling) (SWG_INF: none). */
real gap(const Placement *pl, const Geometry *g, real r_m, real ceiling)
{
    real f_tip, c_tip, gc, verts[N_VERTICES];
    outline_vertices(pl, g, r_m, verts);
    candidate_minima_from(pl, g, r_m, verts, &f_tip, &c_tip, &gc);
    if (gc < (real)0.0)
        gc = deepest_overlap(pl, g, r_m, fmin(gc, ceiling), verts);
    return gc;
}
