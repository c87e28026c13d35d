/* kernels/opencl/evaluate.cl — the per-design evaluation's helpers: the flank-only backlash
 * (reference.common_normal_gap, end_to_flank, flank_side_gap), a metric at ψ, its golden-section
 * refinement, the three best minima, ψ as reported, and one sample of the streamed sweep. Needs the
 * files before it (deep.cl's DEEP_STRIDE included). */

/* reference.common_normal_gap: the separation of the two infinite involutes of side s (+1 left, −1
 * right) along their common normal, where it exists with both feet on the flanks; +inf elsewhere. */
real common_normal_gap(const Placement *pl, const Geometry *g, real r_m, real s)
{
    real nang[2];
    real best = SWG_INF;
    if (!common_tangents(pl, g, r_m, nang))
        return best;
    real fx, fy;
    flex_centre(pl, r_m, &fx, &fy);
    for (int k = 0; k < 2; ++k) {
        const real n = nang[k];
        const real l_g = g->r_bg * wrap_angle(g->beta_bg - s * n);
        const real l_r = g->r_br * wrap_angle(g->beta_br - s * (n - pl->psi_t));
        if (l_g >= g->l_ag && l_g <= g->l_fg && l_r >= g->l_lo && l_r <= g->l_ar)
            best = fmin(best, l_g - l_r + s * (fx * cos(n) + fy * sin(n)));
    }
    return best;
}

/* reference.end_to_flank: (*counted, *signed_) distance of a flank end point, polar (d, a) in the
 * other gear's frame (a = s θ), to that gear's flank piece. */
void end_to_flank(real d, real a, real r_b, real beta_b, real l_lo, real l_hi, real r_lo, real t_lo,
                  real r_hi, real t_hi, real outward, real *counted, real *signed_)
{
    const real delta = a - (beta_b - roll_involute(d, r_b));
    const real normal = outward * r_b * delta;
    const real l_d = sqrt(fmax((d - r_b) * (d + r_b), (real)0.0));
    const real l_foot = l_d - r_b * delta;
    const int on = d > r_b && l_foot >= l_lo && l_foot <= l_hi;
    const int low = l_foot < l_lo;
    const real end = point_distance(d, a, low ? r_lo : r_hi, low ? t_lo : t_hi);
    const int air = normal >= (real)0.0;
    *counted = on ? normal : (air ? end : SWG_INF);
    *signed_ = on ? normal : (air ? end : -end);
}

/* reference.flank_side_gap (s = +1 left, −1 right): the signed distance between tooth 0's involute
 * flank on that side (r_lo to r_aR) and space 0's (r_aG to r_fG), tip lands, root arcs and radial
 * lines excluded: the smallest of (1) the separation along the common normal, where it exists with
 * both feet on the flanks; (2) for each of the four flank end points, the signed normal distance
 * r_b (|θ| − τ(d)) to the OTHER gear's flank where the normal's foot lies on that flank; (3) for an
 * end point on the air side of the other infinite involute whose foot lies off the flank, its
 * distance to that flank's nearer end. If none of these exists, the smallest end point distance
 * signed by the side of the infinite involute. */
real flank_side_gap(const Placement *pl, const Geometry *g, real r_m, int sgn)
{
    const real s = (real)sgn;
    real counted = common_normal_gap(pl, g, r_m, s);
    real signed_ = SWG_INF;
    real c, e, d, th;
    for (int q = 0; q < 2; ++q) {          /* flexspline ends (tip corner, flank foot) → circular flank */
        flex_to_circ(q == 0 ? g->r_ar : g->r_lo, s * (q == 0 ? g->tau_ar : g->tau_lo), pl, r_m, &d, &th);
        end_to_flank(d, s * th, g->r_bg, g->beta_bg, g->l_ag, g->l_fg, g->r_ag, g->tau_ag, g->r_fg,
                     g->tau_fg, (real)-1.0, &c, &e);
        counted = fmin(counted, c);
        signed_ = fmin(signed_, e);
    }
    for (int q = 0; q < 2; ++q) {          /* circular ends (tip, root corner) → flexspline flank */
        circ_to_flex(q == 0 ? g->r_ag : g->r_fg, s * (q == 0 ? g->tau_ag : g->tau_fg), pl, r_m, &d, &th);
        end_to_flank(d, s * th, g->r_br, g->beta_br, g->l_lo, g->l_ar, g->r_lo, g->tau_lo, g->r_ar,
                     g->tau_ar, (real)1.0, &c, &e);
        counted = fmin(counted, c);
        signed_ = fmin(signed_, e);
    }
    return counted < SWG_INF ? counted : signed_;
}

/* Clearance.metric(name)(ψ) for m = 0 (h_RG), 1 (h_GR), 2 (gap: Clearance.gap(ψ, ceiling), SWG_INF for
 * none). */
real metric_at(int m, real psi, const Wave *wv, real r_m, const Geometry *g, real ceiling)
{
    const Placement pl = placement(psi, wv, r_m, g);
    if (m == 0)
        return h_rg(&pl, g, r_m);
    if (m == 1)
        return h_gr(&pl, g, r_m);
    return gap(&pl, g, r_m, ceiling);
}

/* reference.golden_section of metric m over ψ ∈ [lo, hi] for `iters` steps: returns f(ψ*),
 * *x = ψ*. One loop over its iters + 2 evaluations (c, d, the steps but the last, whose point
 * nothing reads, then the middle of the last bracket), so that metric_at has one call site. lip ≥ 0
 * (the gap only): each point's ceiling f_k + lip |x − x_k| + PRUNE_MARGIN from the point the step
 * keeps (reference.golden_section's ``lip``); lip < 0: none. best < SWG_INF (with lip ≥ 0): the
 * search stops, f(ψ*) = +inf, once its bracket's Lipschitz bound is not below best + PRUNE_MARGIN
 * (checked after d and after every step's point; an end not yet evaluated bounds its piece from
 * the inner point alone). */
real golden_section(int m, real lo, real hi, int iters, const Wave *wv, real r_m, const Geometry *g,
                    real lip, real best, real *x)
{
    real a = lo, b = hi;
    real c = b - SWG_GOLDEN * (b - a);
    real d = a + SWG_GOLDEN * (b - a);
    real fa = (real)0.0, fb = (real)0.0;
    int ka = 0, kb = 0;
    real fc = (real)0.0, fd = (real)0.0, fx = (real)0.0, xe = c;
    int left = 0;
    const int pruned = lip >= (real)0.0 && best < SWG_INF;
#pragma unroll 1
    for (int e = 0; e < iters + 2; ++e) {
        real ceiling = SWG_INF;
        if (e == 1) {
            xe = d;
            if (lip >= (real)0.0)
                ceiling = fc + lip * fabs(xe - c) + SWG_PRUNE_MARGIN;
        } else if (e > 1) {
            left = fc <= fd;
            if (left) {
                b = d;  fb = fd;  kb = 1;  d = c;  fd = fc;
                c = b - SWG_GOLDEN * (b - a);
                xe = c;
            } else {
                a = c;  fa = fc;  ka = 1;  c = d;  fc = fd;
                d = a + SWG_GOLDEN * (b - a);
                xe = d;
            }
            if (e == iters + 1)
                xe = (real)0.5 * (a + b);
            /* the point the step keeps: d (left) or c, its value already shifted there */
            if (lip >= (real)0.0)
                ceiling = left ? fd + lip * fabs(xe - d) + SWG_PRUNE_MARGIN
                               : fc + lip * fabs(xe - c) + SWG_PRUNE_MARGIN;
        }
        fx = metric_at(m, xe, wv, r_m, g, ceiling);
        if (e == 0)
            fc = fx;
        else if (e == 1)
            fd = fx;
        else if (left)
            fc = fx;
        else
            fd = fx;
        if (pruned && e >= 1 && e <= iters) {
            const real lac = ka ? (real)0.5 * (fa + fc - lip * (c - a)) : fc - lip * (c - a);
            const real ldb = kb ? (real)0.5 * (fd + fb - lip * (b - d)) : fd - lip * (b - d);
            const real low = fmin(fmin(lac, (real)0.5 * (fc + fd - lip * (d - c))), ldb);
            if (low >= best + SWG_PRUNE_MARGIN) {
                fx = SWG_INF;
                break;
            }
        }
    }
    *x = xe;
    return fx;
}

/* Keep the three smallest (value, index) pairs, earlier index first on ties (the stable argsort of
 * refine_minimum). */
void insert3(real v, int k, real *v0, int *k0, real *v1, int *k1, real *v2, int *k2)
{
    if (v < *v0) {
        *v2 = *v1;  *k2 = *k1;
        *v1 = *v0;  *k1 = *k0;
        *v0 = v;    *k0 = k;
    } else if (v < *v1) {
        *v2 = *v1;  *k2 = *k1;
        *v1 = v;    *k1 = k;
    } else if (v < *v2) {
        *v2 = v;    *k2 = k;
    }
}

/* wrap_angle_period: ψ reduced into [−P/2, P/2) (floor-based like Python's %, not fmod). */
real wrap_angle_period(real x, real period)
{
    real y = x + (real)0.5 * period;
    return y - period * floor(y / period) - (real)0.5 * period;
}

/* ψ of a minimum as reported: wrapped into [−P/2, P/2), +|ψ| on a mirror-symmetric cycle. */
real report_psi(real x, real period, int symmetric)
{
    real y = wrap_angle_period(x, period);
    return symmetric ? fabs(y) : y;
}

/* reference.pruned_sweep's decision for sample s of the design (0 where the pruning is off:
 * `width` < 0): an int3 of (h_RG needed, h_GR needed, gap mode: 0 needed, 1 skipped above, 2 skipped
 * below). `width` = L Δψ of a coarse interval; lo_*: the lowest coarse h_RG, h_GR and deepened gap;
 * `overlap`: a coarse gap_c below 0. Samples outside a coarse interval (between deep samples j and
 * j + 1 of the sweep, j0 ≤ j, j + 1 < cols) are needed. deep: this design's (cols, 4) row. */
int3 prune_flags(int s, __global const real *deep, int j0, int cols, real width, real lo_rg,
                 real lo_gr, real lo_g, int overlap, real thr_min, real thr_max)
{
    const int j = s / DEEP_STRIDE;
    int3 flags = (int3)(1, 1, 0);
    if (width >= (real)0.0 && s % DEEP_STRIDE != 0 && j >= j0 && j + 1 < cols) {
        __global const real *da = deep + (size_t)4 * j;
        __global const real *db = da + 4;
        if ((real)0.5 * (da[1] + db[1] - width) >= lo_rg + SWG_PRUNE_MARGIN)
            flags.x = 0;
        if ((real)0.5 * (da[2] + db[2] - width) >= lo_gr + SWG_PRUNE_MARGIN)
            flags.y = 0;
        const real lb = (real)0.5 * (da[0] + db[0] - width);
        const real ga = da[3];
        const real gb = db[3];
        if (lb >= fmax(lo_g + SWG_PRUNE_MARGIN, thr_max))
            flags.z = 1;
        else if (overlap && thr_min >= (real)0.0 && fmax(ga, gb) < thr_min
                 && (real)0.5 * (ga + gb + width) + SWG_PRUNE_MARGIN < thr_min
                 && lb >= lo_g + SWG_PRUNE_MARGIN)
            flags.z = 2;
    }
    return flags;
}

/* The sweep at sample s (ψ = psi): h_RG, h_GR, the candidate gap and the swept gap, deepened on
 * every DEEP_STRIDE-th sample where negative (as _evaluate_chunk does); there all four come from
 * evaluate_deep_kernel, which computed them at that ψ (deep: this design's (cols, 4) row).
 * Elsewhere, as reference.pruned_sweep under `flags` (prune_flags): everything where the gap is
 * needed, else h_RG and h_GR where each is (the others +inf; a gap skipped below −inf as the
 * candidate gap, +inf as the swept one). */
void sample_values(real psi, int s, const Wave *wv, real r_m, const Geometry *g,
                   __global const real *deep, int3 flags, real *f_tip, real *c_tip, real *gc,
                   real *gs)
{
    *f_tip = SWG_INF;
    *c_tip = SWG_INF;
    *gc = SWG_INF;
    *gs = SWG_INF;
    if (s % DEEP_STRIDE == 0) {
        __global const real *d = deep + (size_t)4 * (s / DEEP_STRIDE);
        *gs = d[0];
        *f_tip = d[1];
        *c_tip = d[2];
        *gc = d[3];
    } else if (flags.z == 0 || flags.x != 0 || flags.y != 0) {
        const Placement pl = sample_placement(s, psi, wv, r_m, g);
        if (flags.z == 0) {
            candidate_minima(&pl, g, r_m, f_tip, c_tip, gc);
            *gs = *gc;
        } else {
            if (flags.x != 0)
                *f_tip = h_rg(&pl, g, r_m);
            if (flags.y != 0)
                *c_tip = h_gr(&pl, g, r_m);
            if (flags.z == 2)
                *gc = -SWG_INF;
        }
    } else if (flags.z == 2) {
        *gc = -SWG_INF;
    }
}
