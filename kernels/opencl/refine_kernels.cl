/* kernels/opencl/refine_kernels.cl — the kernels (2 of 2): evaluate_refine_kernel and
 * evaluate_finish_kernel (the last two of reference.evaluate's five), then sweep_min_kernel and
 * sweep_tips_kernel (sampled minima, for benchmarks). Needs every file before it, sweep_kernels.cl's
 * EVAL_COLUMNS and N_CAND included. */

/* Candidate `rank` of refine_minimum of each metric, one work-item per (design e, metric m), 2-D
 * NDRange (global id 0 = design e < n, id 1 = m < 3, designs vary fastest so that a warp holds one
 * metric), enqueued once per rank in order: golden section (iters steps) around its sample (± one
 * step, ± DEEP_STRIDE steps for the gap of a design whose bodies overlap); a refined value never
 * replaces a lower sample; no candidate is (0, +inf). Writes column 3 · m + rank. prune ≠ 0
 * (reference.refine_candidates with ``lip``): a candidate after the first, against the best result
 * of the ranks before it, keeps its sample unrefined where its bound over its bracket,
 * sampled − L · half width (L = lip[e], the design's ψ-Lipschitz bound [mm/rad]), is not below
 * best + PRUNE_MARGIN, and the gap's search stops once its bracket's bound comes to that
 * (golden_section's best): such a candidate cannot be the best, and the results are those of
 * refining every candidate. The gap's searches start their deepest-overlap searches from ceilings.
 * grouped ≠ 0 (with prune; reference.refine_gap's group): the gap's best is also the bound of its
 * row's run (bound[3 run[e] + 2], evaluate_group_kernel), at every rank; a row out of play
 * (reference._evaluate_chunk: its bodies apart, its lowest gap sample − L · step / 2 not below the
 * gap's bound + PRUNE_MARGIN; written to out_of_play[e] for the finish) keeps its gap samples, and
 * its corner clearances' candidates are held to their bounds (bound[3 run[e] + m]) as the gap's. */
/* reference.group_bounds of each metric m (reference.Options.group_size), one work-item per run r
 * of rows of one group (rows run_first[r] … run_first[r + 1] − 1; 1-D NDRange of runs): bound[3 r + m]
 * = the least of values[i · width + stride · m + col] over its rows, and of bound[3 r + m] unless
 * first ≠ 0. Enqueued on the rows' lowest coarse samples (evaluate_low_kernel: width 3, stride 1,
 * col 0) for the sweep's pruning; on the rank-0 candidate samples (cand_v: width N_CAND, stride 3,
 * col 0) before the refinement (first ≠ 0), then on each rank's refined results (ref_f, col the
 * rank) before the next: each row's result is at most both, so a bound stays at least its group's
 * least result. */
__kernel void evaluate_group_kernel(const int runs, __global const int *run_first,
                                    __global const real *values, const int width, const int stride,
                                    const int col, const int first, __global real *bound)
{
    const int r = get_global_id(0);
    if (r >= runs)
        return;
    for (int m = 0; m < 3; ++m) {
        real b = first ? SWG_INF : bound[3 * r + m];
        for (int i = run_first[r]; i < run_first[r + 1]; ++i)
            b = fmin(b, values[(size_t)i * width + stride * m + col]);
        bound[3 * r + m] = b;
    }
}

__kernel void evaluate_refine_kernel(const int n, __global const real *geo, const int nh,
                                     __global const int *order, __global const real *wa_all,
                                     __global const real *wb_all, const int exact, const int kin_step, const int kin_terms, __global const real *kin_all, __global const int *wg,
                                     const int table_stride, __global const real *table, __global const int *motion,
                                     __global const int *cand_k,
                                     __global const real *cand_v, __global const real *gmin,
                                     __global const real *lip, const int prune, const int n_psi, const real period, const int iters,
                                     const int rank, const int grouped, __global const int *run,
                                     __global const real *bound, __global real *ref_x,
                                     __global real *ref_f, __global int *out_of_play)
{
    const int e = get_global_id(0);
    const int m = get_global_id(1);
    if (e >= n || m >= 3)
        return;
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real rm = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    const Wave wv = load_wave(e, nh, order, wa_all, wb_all, exact, kin_step, kin_terms, kin_all, wg, table_stride, table,
                              motion);
    const real start = (real)-0.5 * period;
    const real step = period / (real)(n_psi - 1);
    const int col = 3 * m + rank;
    const int k = cand_k[(size_t)e * N_CAND + col];
    const real sampled = cand_v[(size_t)e * N_CAND + col];
    const real hw = (m == 2 && gmin[e] < (real)0.0) ? (real)DEEP_STRIDE * step : step;
    real best = SWG_INF;                            /* the best result of the ranks before */
    for (int r = 0; r < rank; ++r)
        best = fmin(best, ref_f[(size_t)e * N_CAND + 3 * m + r]);
    int bounded = 0, away = 0;                      /* away: the row out of play */
    if (prune != 0 && grouped != 0) {
        away = gmin[e] >= (real)0.0
               && cand_v[(size_t)e * N_CAND + 6] - (real)0.5 * lip[e] * step >= bound[3 * run[e] + 2] + SWG_PRUNE_MARGIN;
        bounded = m == 2 || away;
        if (m == 2)
            out_of_play[e] = away;
    }
    if (bounded)
        best = fmin(best, bound[3 * run[e] + m]);
    real x = (real)0.0, fx = SWG_INF;
    int skip = 0;
    if (prune != 0 && (rank > 0 || bounded))
        skip = sampled - lip[e] * hw >= best + SWG_PRUNE_MARGIN;
    if (away && m == 2)
        skip = 1;
    if (k >= 0 && skip) {
        x = start + (real)k * step;
        fx = sampled;
    } else if (k >= 0) {
        const real centre = start + (real)k * step;
        real xr;
        /* the gap's searches: ceilings and the stop (pruned) */
        const real glip = (prune != 0 && m == 2) ? lip[e] : (real)-1.0;
        const real gbest = (prune != 0 && m == 2) ? best : SWG_INF;
        const real fr = golden_section(m, centre - hw, centre + hw, iters, &wv, rm, &g, glip, gbest, &xr);
        if (fr <= sampled) {
            x = xr;
            fx = fr;
        } else {
            x = centre;
            fx = sampled;
        }
    }
    ref_x[(size_t)e * N_CAND + col] = x;
    ref_f[(size_t)e * N_CAND + col] = fx;
}

/* The rest of reference._evaluate_chunk for design e (1-D NDRange): the best refined candidate of
 * each metric (the first wins ties, as np.argmin), the gap at the corner minima's ψ (gap ≤ h_RG and
 * ≤ h_GR everywhere; prune ≠ 0: searched from the best gap + PRUNE_MARGIN, as
 * reference._evaluate_chunk), backlash, radial clearances, feasible. symmetric[e] ≠ 0: mirror-symmetric
 * cycle (report +|ψ|). minor: ψ of the minor axis (π / waves). out (n, EVAL_COLUMNS): min_h_rg,
 * psi_h_rg, min_h_gr, psi_h_gr, min_gap, psi_gap, backlash, radial_major_tip, radial_major_root,
 * radial_minor_tip, feasible (1 or 0). grouped ≠ 0: a row out of play (out_of_play[e],
 * evaluate_refine_kernel) has no gap search at the corner minima's ψ. */
__kernel void evaluate_finish_kernel(const int n, __global const real *geo, const int nh,
                                     __global const int *order, __global const real *wa_all,
                                     __global const real *wb_all, const int exact, const int kin_step, const int kin_terms, __global const real *kin_all, __global const int *wg,
                                     const int table_stride, __global const real *table, __global const int *motion,
                                     __global const int *symmetric,
                                     __global const real *ref_x, __global const real *ref_f,
                                     const real period, const int candidates, const real margin_rg,
                                     const real margin_gr, const real margin_gap, const real minor,
                                     const int prune, const int grouped, __global const int *out_of_play,
                                     __global real *out)
{
    const int e = get_global_id(0);
    if (e >= n)
        return;
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real rm = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    const Wave wv = load_wave(e, nh, order, wa_all, wb_all, exact, kin_step, kin_terms, kin_all, wg, table_stride, table,
                              motion);
    __global const real *rx = ref_x + (size_t)e * N_CAND;
    __global const real *rf = ref_f + (size_t)e * N_CAND;
    real x0 = rx[0], f0 = rf[0], x1 = rx[3], f1 = rf[3], x2 = rx[6], f2 = rf[6];
    for (int cq = 1; cq < candidates; ++cq) {
        if (rf[cq] < f0) {
            f0 = rf[cq];
            x0 = rx[cq];
        }
        if (rf[3 + cq] < f1) {
            f1 = rf[3 + cq];
            x1 = rx[3 + cq];
        }
        if (rf[6 + cq] < f2) {
            f2 = rf[6 + cq];
            x2 = rx[6 + cq];
        }
    }
    const int corners = (grouped != 0 && out_of_play[e] != 0) ? 0 : 2;  /* none on a row out of play */
#pragma unroll 1
    for (int q = 0; q < corners; ++q) {             /* a loop (not unrolled): one call site */
        const real xe = q == 0 ? x0 : x1;
        const real fo = metric_at(2, xe, &wv, rm, &g, prune != 0 ? f2 + SWG_PRUNE_MARGIN : SWG_INF);
        if (fo < f2) {
            f2 = fo;
            x2 = xe;
        }
    }
    const int sym = symmetric[e] != 0;
    __global real *o = out + (size_t)e * EVAL_COLUMNS;
    o[0] = f0;
    o[1] = report_psi(x0, period, sym);
    o[2] = f1;
    o[3] = report_psi(x1, period, sym);
    o[4] = f2;
    o[5] = report_psi(x2, period, sym);
    const Placement pl0 = placement((real)0.0, &wv, rm, &g);
    real backlash = (real)0.0;
#pragma unroll 1
    for (int q = 0; q < 2; ++q)                     /* a loop (not unrolled): one call site */
        backlash += flank_side_gap(&pl0, &g, rm, 1 - 2 * q);
    o[6] = backlash;
    real d_tip, th_tip, d_root, th_root, d_minor, th_minor;
    flex_to_circ(g.r_ar, (real)0.0, &pl0, rm, &d_tip, &th_tip);
    flex_to_circ(g.r_fr, (real)0.0, &pl0, rm, &d_root, &th_root);
    const Placement pl1 = placement(minor, &wv, rm, &g);
    flex_to_circ(g.r_ar, (real)0.0, &pl1, rm, &d_minor, &th_minor);
    o[7] = g.r_fg - d_tip;
    o[8] = g.r_ag - d_root;
    o[9] = g.r_ag - d_minor;
    o[10] = (f0 > margin_rg && f1 > margin_gr && f2 > margin_gap) ? (real)1.0 : (real)0.0;
}

/* The sweep alone, reduced (benchmarks): for design e, the sampled minima of h_RG, h_GR and
 * (with_gap ≠ 0) the candidate gap over n_psi samples of [−P/2, P/2] into out row e (n, 3; column 2
 * +inf without the gap); no refinement. Each kernel below passes with_gap as a literal, so that the
 * compiler drops the other branch and sizes the kernel's registers for its own. */
void sweep_minima_row(const int e, __global const real *geo, const Wave *wv, const int n_psi,
                      const real period, const int with_gap, __global real *out)
{
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real rm = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    const real start = (real)-0.5 * period;
    const real step = period / (real)(n_psi - 1);
    real m_rg = SWG_INF, m_gr = SWG_INF, m_gap = SWG_INF;
    for (int s = 0; s < n_psi; ++s) {
        const Placement pl = placement(start + (real)s * step, wv, rm, &g);
        if (with_gap != 0) {
            real f_tip, c_tip, gc;
            candidate_minima(&pl, &g, rm, &f_tip, &c_tip, &gc);
            m_rg = fmin(m_rg, f_tip);
            m_gr = fmin(m_gr, c_tip);
            m_gap = fmin(m_gap, gc);
        } else {
            m_rg = fmin(m_rg, h_rg(&pl, &g, rm));
            m_gr = fmin(m_gr, h_gr(&pl, &g, rm));
        }
    }
    __global real *o = out + (size_t)e * 3;
    o[0] = m_rg;
    o[1] = m_gr;
    o[2] = m_gap;
}

/* sweep_minima_row with the gap, one work-item per design (1-D NDRange). */
__kernel void sweep_min_kernel(const int n, __global const real *geo, const int nh,
                               __global const int *order, __global const real *wa_all,
                               __global const real *wb_all, const int exact, const int kin_step, const int kin_terms, __global const real *kin_all, __global const int *wg,
                               const int table_stride, __global const real *table, __global const int *motion,
                               const int n_psi, const real period, __global real *out)
{
    const int e = get_global_id(0);
    if (e < n) {
        const Wave wv = load_wave(e, nh, order, wa_all, wb_all, exact, kin_step, kin_terms, kin_all, wg, table_stride, table,
                                  motion);
        sweep_minima_row(e, geo, &wv, n_psi, period, 1, out);
    }
}

/* sweep_minima_row without the gap (column 2 +inf), a kernel of its own: registers sized for the tip
 * corners. */
__kernel void sweep_tips_kernel(const int n, __global const real *geo, const int nh,
                                __global const int *order, __global const real *wa_all,
                                __global const real *wb_all, const int exact, const int kin_step, const int kin_terms, __global const real *kin_all, __global const int *wg,
                                const int table_stride, __global const real *table, __global const int *motion,
                                const int n_psi, const real period, __global real *out)
{
    const int e = get_global_id(0);
    if (e < n) {
        const Wave wv = load_wave(e, nh, order, wa_all, wb_all, exact, kin_step, kin_terms, kin_all, wg, table_stride, table,
                                  motion);
        sweep_minima_row(e, geo, &wv, n_psi, period, 0, out);
    }
}
