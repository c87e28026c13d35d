/* kernels/opencl/sweep_kernels.cl — the kernels (1 of 2): sweep_kernel (reference.Clearance.sweep),
 * then reference.evaluate's evaluate_deep_kernel, evaluate_ceiling_kernel, evaluate_overlap_kernel,
 * evaluate_sweep_kernel (the coarse pass's others: coarse_kernels.cl). The host is kernels/opencl_kernels.py, its layout kernels/pipeline.py.
 * Needs every file before it. */

/* ------------------------------------------------------------------------ the kernels */

/* Clearance.sweep for every (design e, ψ sample i): 2-D NDRange, global id 0 = i < k, 1 = e < n.
 * geo: n rows of GEO_STRIDE (Geometry fields, r_m); wave generator (load_wave): nh terms, order[nh]
 * shared, wa_all / wb_all (n, nh), and the exact kinematics' exact, kin_step, kin_terms, kin_all,
 * wg; psi: row e at psi + e·psi_stride (psi_stride 0: one row for all designs); outputs (n, k)
 * row-major. */
__kernel void sweep_kernel(const int n, const int k, __global const real *geo,
                           const int nh, __global const int *order, __global const real *wa_all,
                           __global const real *wb_all, const int exact, const int kin_step, const int kin_terms, __global const real *kin_all, __global const int *wg,
                           const int table_stride, __global const real *table, __global const int *motion,
                           __global const real *psi, const int psi_stride,
                           __global real *h_rg, __global real *h_gr, __global real *gap_c)
{
    const int i = get_global_id(0);
    const int e = get_global_id(1);
    if (i >= k || e >= n)
        return;
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real r_m = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    const real ps = psi[(size_t)e * psi_stride + i];
    const Wave wv = load_wave(e, nh, order, wa_all, wb_all, exact, kin_step, kin_terms, kin_all, wg, table_stride, table,
                              motion);
    const Placement pl = placement(ps, &wv, r_m, &g);
    real hrg, hgr, gap;
    candidate_minima(&pl, &g, r_m, &hrg, &hgr, &gap);
    const size_t o = (size_t)e * k + i;
    h_rg[o] = hrg;
    h_gr[o] = hgr;
    gap_c[o] = gap;
}

/* reference.evaluate in six kernels, so that no one kernel holds the live state of every phase, and
 * so that the deepest-overlap searches at the deep samples run on work-items of their own (as in
 * the Warp dialect, kernels/warp/, which says what it measured): evaluate_deep_kernel (one work-item per
 * (design, DEEP_STRIDE-th sample): the candidates there, the overlapping samples listed),
 * evaluate_ceiling_kernel (one per design: the ceiling of its searches),
 * evaluate_overlap_kernel (one per listed sample: its deepest-overlap search), evaluate_sweep_kernel
 * (one per design), evaluate_refine_kernel (one per (refinement task, design)),
 * evaluate_finish_kernel (one per design). Where the list puts a sample changes no result (each
 * writes its own cell). Candidates: cand_k / cand_v (n, 9), columns 3·metric + candidate (metrics
 * h_RG, h_GR, swept gap), sample index −1 where fewer; refined: ref_x / ref_f (n, 9). counts[0]: the
 * overlapping deep samples listed. */
#define EVAL_COLUMNS 11
#define N_CAND 9

/* The shared kinematics of a launch (reference.Clearance.sample_placements), one work-item per
 * (sample s, motion m): 2-D NDRange, global id 0 = s < n_psi, 1 = m < u. out (u, n_psi,
 * PLACEMENT_VALUES): the unshifted placement (motion_placement) of design first[m], the first of motion
 * m (kernels.pipeline.motions), at the sweep's sample s, ψ formed as the evaluation kernels form it, so
 * that sample_placement reads the numbers they would compute. The Wave's own table is not read. */
__kernel void placement_table_kernel(const int u, __global const real *geo, const int nh,
                                     __global const int *order, __global const real *wa_all,
                                     __global const real *wb_all, const int exact, const int kin_step, const int kin_terms, __global const real *kin_all, __global const int *wg,
                                     const int table_stride, __global const real *table, __global const int *motion,
                                     __global const int *first, const int n_psi, const real period,
                                     __global real *out)
{
    const int s = get_global_id(0);
    const int m = get_global_id(1);
    if (s >= n_psi || m >= u)
        return;
    const int e = first[m];
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real rm = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    const Wave wv = load_wave(e, nh, order, wa_all, wb_all, exact, kin_step, kin_terms, kin_all, wg, 0, table,
                              motion);
    const real step = period / (real)(n_psi - 1);
    const Placement pl = motion_placement((real)-0.5 * period + (real)s * step, &wv, rm, &g);
    __global real *q = out + ((size_t)m * n_psi + s) * PLACEMENT_VALUES;
    q[0] = pl.ox;
    q[1] = pl.oy;
    q[2] = pl.ct;
    q[3] = pl.st;
    q[4] = pl.psi_t;
    q[5] = pl.rho_off;
    q[6] = pl.th;
    q[7] = pl.dl;
    q[8] = pl.cd;
    q[9] = pl.sd;
}

/* The candidates of Clearance.deepen on the sweep's every DEEP_STRIDE-th sample (deep_sample), one
 * work-item per (design e, k): 2-D NDRange, global id 0 = k (the columns of one design side by side),
 * 1 = e < n. level 0: k is the column j < cols (sample DEEP_STRIDE·j); columns before the first sample
 * of a half sweep (mirrored[e] ≠ 0) are not written. level 2: the columns of level 2 of
 * reference.pruned_sweep's coarse pass (reference.coarse_levels), k < D / 2 + 1 of the design's D
 * columns from its first, j0: position min(2 k, D − 1), column j0 + that (the others:
 * evaluate_skip_kernel, evaluate_odd_kernel). */
__kernel void evaluate_deep_kernel(const int n, __global const real *geo, const int nh,
                                   __global const int *order, __global const real *wa_all,
                                   __global const real *wb_all, const int exact, const int kin_step, const int kin_terms, __global const real *kin_all, __global const int *wg,
                                   const int table_stride, __global const real *table, __global const int *motion,
                                   __global const int *mirrored,
                                   const int n_psi, const real period, const int cols, const int level,
                                   __global real *deep, __global int *counts, __global int *listed)
{
    const int k = get_global_id(0);
    const int e = get_global_id(1);
    if (e >= n)
        return;
    const int first = mirrored[e] != 0 ? n_psi / 2 : 0;
    const int j0 = (first + DEEP_STRIDE - 1) / DEEP_STRIDE;
    int j = k;
    int go = k < cols && DEEP_STRIDE * k >= first;
    if (level != 0) {
        const int d = cols - j0;
        j = j0 + min(2 * k, d - 1);
        go = k <= d / 2;
    }
    if (go)
        deep_sample(e, j, geo, nh, order, wa_all, wb_all, exact, kin_step, kin_terms, kin_all, wg,
                    table_stride, table, motion, n_psi, period, cols, deep, counts, listed);
}

/* reference.deep_ceiling of design e (1-D NDRange, e < n): min of its deep samples' candidate gaps
 * (deep[e, j, 3], the columns its sweep has) + PRUNE_MARGIN + lip[e] · DEEP_STRIDE steps, which its
 * deepest-overlap searches at those samples start from (reference.pruned_sweep); SWG_INF where the
 * pruning is off. */
__kernel void evaluate_ceiling_kernel(const int n, __global const int *mirrored,
                                      __global const real *deep, const int cols,
                                      __global const real *lip, const int prune, const int n_psi,
                                      const real period, __global real *ceiling)
{
    const int e = get_global_id(0);
    if (e >= n)
        return;
    const int first = mirrored[e] != 0 ? n_psi / 2 : 0;
    real low = SWG_INF;
    for (int j = (first + DEEP_STRIDE - 1) / DEEP_STRIDE; j < cols; ++j)
        low = fmin(low, deep[((size_t)e * cols + j) * 4 + 3]);
    const real step = period / (real)(n_psi - 1);
    ceiling[e] = prune != 0 ? low + SWG_PRUNE_MARGIN + lip[e] * ((real)DEEP_STRIDE * step) : SWG_INF;
}

/* Clearance.deepen at the overlapping deep samples that evaluate_deep_kernel listed, one work-item
 * per entry t < counts[0] (1-D NDRange over an upper bound of the count, the host not waiting for
 * it): deep[e, j, 0] = the deepest overlap, searched from min(candidate gap, ceiling[e])
 * (evaluate_ceiling_kernel). */
__kernel void evaluate_overlap_kernel(__global const real *geo, const int nh,
                                      __global const int *order, __global const real *wa_all,
                                      __global const real *wb_all, const int exact, const int kin_step, const int kin_terms, __global const real *kin_all, __global const int *wg,
                                      const int table_stride, __global const real *table, __global const int *motion,
                                      const int n_psi, const real period,
                                      const int cols, __global const int *counts,
                                      __global const int *listed, __global const real *ceiling,
                                      __global real *deep)
{
    const int t = get_global_id(0);
    if (t >= counts[0])
        return;
    const int idx = listed[t];
    const int e = idx / cols;
    const int j = idx - e * cols;
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real rm = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    const Wave wv = load_wave(e, nh, order, wa_all, wb_all, exact, kin_step, kin_terms, kin_all, wg, table_stride, table,
                              motion);
    const real step = period / (real)(n_psi - 1);
    const int s = DEEP_STRIDE * j;
    const Placement pl = sample_placement(s, (real)-0.5 * period + (real)s * step, &wv, rm, &g);
    __global real *d = deep + ((size_t)e * cols + j) * 4;
    real verts[N_VERTICES];
    outline_vertices(&pl, &g, rm, verts);
    d[0] = deepest_overlap(&pl, &g, rm, fmin(d[3], ceiling[e]), verts);
}

/* The sweep of reference._evaluate_chunk for design e (1-D NDRange, global id 0 = e < n): streamed
 * over n_psi samples of [−P/2, P/2], the three best local minima of each metric with periodic
 * neighbours (the gap's, where the bodies overlap, those of the deepened coarse sequence:
 * reference.refine_gap), the smallest candidate gap (gmin_out) and the engaged-teeth measure
 * (engaged (n, n_thr), thresholds [mm]). prune ≠ 0: the samples reference.pruned_sweep skips are
 * skipped (prune_flags, with lip[e] the design's ψ-Lipschitz bound L [mm/rad]); grouped ≠ 0: the
 * lowest coarse h_RG, h_GR and gap they compare with are those of the row's run of its group,
 * group_low[3 run[e] + 0 … 2] (evaluate_low_kernel, evaluate_group_kernel; pruned_sweep's group). */
__kernel void evaluate_sweep_kernel(const int n, __global const real *geo, const int nh,
                                    __global const int *order, __global const real *wa_all,
                                    __global const real *wb_all, const int exact, const int kin_step, const int kin_terms, __global const real *kin_all, __global const int *wg,
                                    const int table_stride, __global const real *table, __global const int *motion,
                                    __global const int *mirrored,
                                    __global const real *deep_all, const int cols,
                                    const int n_thr, __global const real *thresholds,
                                    __global const real *lip, const int prune,
                                    const int n_psi, const real period, const int grouped,
                                    __global const int *run, __global const real *group_low,
                                    __global int *cand_k, __global real *cand_v,
                                    __global real *gmin_out, __global real *engaged)
{
    const int e = get_global_id(0);
    if (e >= n)
        return;
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real rm = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    const Wave wv = load_wave(e, nh, order, wa_all, wb_all, exact, kin_step, kin_terms, kin_all, wg, table_stride, table,
                              motion);
    __global const real *deep = deep_all + (size_t)e * cols * 4;
    __global real *eng = engaged + (size_t)e * n_thr;
    const real start = (real)-0.5 * period;
    const real step = period / (real)(n_psi - 1);
    for (int t = 0; t < n_thr; ++t)
        eng[t] = (real)0.0;
    /* three best local minima (value, sample index) of each metric */
    real a0 = SWG_INF, a1 = SWG_INF, a2 = SWG_INF;
    int ka0 = -1, ka1 = -1, ka2 = -1;
    real b0 = SWG_INF, b1 = SWG_INF, b2 = SWG_INF;
    int kb0 = -1, kb1 = -1, kb2 = -1;
    real c0 = SWG_INF, c1 = SWG_INF, c2 = SWG_INF;
    int kc0 = -1, kc1 = -1, kc2 = -1;
    real gmin = SWG_INF, low_gs = SWG_INF;
    int low_k = -1;
    const int last = n_psi - 1;
    /* one sample_values call site. The whole sweep: samples in the order last, 0, 1, …, last − 1,
     * then the stored last and first again. The half (mirror_half): the mirror image of the first's
     * left neighbour, first, …, last, then last again (its own mirror on the right). Sample s is
     * taken with its neighbours at q = s − first + 2. */
    const int halved = mirrored[e] != 0;
    const int first = halved ? n_psi / 2 : 0;
    /* reference.pruned_sweep's coarse pass: the deep samples of the sweep (columns j0 … cols − 1) */
    const int j0 = (first + DEEP_STRIDE - 1) / DEEP_STRIDE;
    real width = (real)-1.0;                 /* L Δψ of a coarse interval; < 0: no pruning */
    real lo_rg = SWG_INF, lo_gr = SWG_INF, lo_g = SWG_INF, lo_gc = SWG_INF;
    real thr_min = SWG_INF, thr_max = -SWG_INF;
    for (int t = 0; t < n_thr; ++t) {
        thr_min = fmin(thr_min, thresholds[t]);
        thr_max = fmax(thr_max, thresholds[t]);
    }
    if (prune != 0 && j0 + 1 < cols) {
        width = lip[e] * ((real)DEEP_STRIDE * step);
#pragma unroll 1
        for (int j = j0; j < cols; ++j) {
            lo_g = fmin(lo_g, deep[4 * j]);
            lo_rg = fmin(lo_rg, deep[4 * j + 1]);
            lo_gr = fmin(lo_gr, deep[4 * j + 2]);
            lo_gc = fmin(lo_gc, deep[4 * j + 3]);
        }
        if (grouped != 0) {
            const int r = run[e];
            lo_rg = group_low[3 * r];
            lo_gr = group_low[3 * r + 1];
            lo_g = group_low[3 * r + 2];
        }
    }
    const int overlap = lo_gc < (real)0.0;
    const int left = halved ? first + n_psi % 2 : last;
    const real wt = halved ? (real)2.0 : (real)1.0;        /* weight of an interval of the sweep */
    const int h = n_psi - first;
    real l_rg = SWG_INF, l_gr = SWG_INF, l_gc = SWG_INF, l_gs = SWG_INF;
    real f_rg = SWG_INF, f_gr = SWG_INF, f_gc = SWG_INF, f_gs = SWG_INF;
    real p_rg = SWG_INF, p_gr = SWG_INF, p_gs = SWG_INF;                   /* previous (periodic) */
    real c_rg = SWG_INF, c_gr = SWG_INF, c_gc = SWG_INF, c_gs = SWG_INF;   /* current */
    real n_rg = SWG_INF, n_gr = SWG_INF, n_gc = SWG_INF, n_gs = SWG_INF;   /* next (periodic) */
#pragma unroll 1
    for (int q = 0; q < h + 2; ++q) {
        real v_rg = l_rg, v_gr = l_gr, v_gc = l_gc, v_gs = l_gs;
        if (q == h + 1) {
            v_rg = f_rg;  v_gr = f_gr;  v_gc = f_gc;  v_gs = f_gs;
            if (halved) {
                v_rg = n_rg;  v_gr = n_gr;  v_gc = n_gc;  v_gs = n_gs;
            }
        } else if (q < h || halved) {
            const int si = q == 0 ? left : first + q - 1;
            const int3 flags = prune_flags(si, deep, j0, cols, width, lo_rg, lo_gr, lo_g, overlap,
                                           thr_min, thr_max);
            sample_values(start + (real)si * step, si, &wv, rm, &g, deep, flags, &v_rg, &v_gr, &v_gc,
                          &v_gs);
            if (q == 0) {
                l_rg = v_rg;  l_gr = v_gr;  l_gc = v_gc;  l_gs = v_gs;
            } else if (q == 1) {
                f_rg = v_rg;  f_gr = v_gr;  f_gc = v_gc;  f_gs = v_gs;
            }
        }
        p_rg = c_rg;  p_gr = c_gr;  p_gs = c_gs;
        c_rg = n_rg;  c_gr = n_gr;  c_gc = n_gc;  c_gs = n_gs;
        n_rg = v_rg;  n_gr = v_gr;  n_gc = v_gc;  n_gs = v_gs;
        if (q < 2)
            continue;
        const int s = first + q - 2;
        /* local minima with periodic (or mirrored) neighbours */
        if (c_rg <= p_rg && c_rg <= n_rg)
            insert3(c_rg, s, &a0, &ka0, &a1, &ka1, &a2, &ka2);
        if (c_gr <= p_gr && c_gr <= n_gr)
            insert3(c_gr, s, &b0, &kb0, &b1, &kb1, &b2, &kb2);
        if (c_gs <= p_gs && c_gs <= n_gs)
            insert3(c_gs, s, &c0, &kc0, &c1, &kc1, &c2, &kc2);
        if (c_gs < low_gs) {                    /* the first lowest swept gap (np.argmin) */
            low_gs = c_gs;
            low_k = s;
        }
        gmin = fmin(gmin, c_gc);
        /* engaged-teeth measure on the interval [s, s + 1] (engaged_measure), twice on a half sweep,
         * and there for an even count the interval across ψ = 0 (its ends mirrored) */
        if (halved && s == first && n_psi % 2 == 0) {
            for (int t = 0; t < n_thr; ++t)
                if (c_gc < thresholds[t])
                    eng[t] += step;
        }
        if (s < last) {
            for (int t = 0; t < n_thr; ++t) {
                real eps = thresholds[t];
                int below0 = c_gc < eps, below1 = n_gc < eps;
                real frac = (real)0.0;
                if (below0 && below1)
                    frac = (real)1.0;
                else if (below0)
                    frac = clamp((eps - c_gc) / (n_gc - c_gc), (real)0.0, (real)1.0);
                else if (below1)
                    frac = (real)1.0 - clamp((eps - c_gc) / (n_gc - c_gc), (real)0.0, (real)1.0);
                eng[t] += wt * frac * step;
            }
        }
    }
    const real scale = g.z_r / period;
    for (int t = 0; t < n_thr; ++t)
        eng[t] *= scale;
    /* reference.refine_gap: where the bodies overlap, the gap's candidates are the local minima of
     * the deepened coarse sequence deep[j0 …] (periodic neighbours; on a half sweep each end its own
     * neighbour) and the first lowest swept sample if it is below all of them, when the sweep holds
     * a deep sample */
    if (gmin < (real)0.0 && j0 < cols) {
        c0 = SWG_INF;  c1 = SWG_INF;  c2 = SWG_INF;
        kc0 = -1;  kc1 = -1;  kc2 = -1;
        real low_deep = SWG_INF;
#pragma unroll 1
        for (int j = j0; j < cols; ++j) {
            int jl = j - 1, jr = j + 1;
            if (halved) {
                jl = max(jl, j0);
                jr = min(jr, cols - 1);
            } else {
                if (jl < 0)
                    jl = cols - 1;
                if (jr >= cols)
                    jr = 0;
            }
            const real v = deep[4 * j];
            low_deep = fmin(low_deep, v);
            if (v <= deep[4 * jl] && v <= deep[4 * jr])
                insert3(v, DEEP_STRIDE * j, &c0, &kc0, &c1, &kc1, &c2, &kc2);
        }
        /* a sample between the deep ones below all of them (a short overlap): a candidate too */
        if (low_gs < low_deep)
            insert3(low_gs, low_k, &c0, &kc0, &c1, &kc1, &c2, &kc2);
    }

    __global int *ck = cand_k + (size_t)e * N_CAND;
    __global real *cv = cand_v + (size_t)e * N_CAND;
    ck[0] = ka0;  ck[1] = ka1;  ck[2] = ka2;  ck[3] = kb0;  ck[4] = kb1;  ck[5] = kb2;
    ck[6] = kc0;  ck[7] = kc1;  ck[8] = kc2;
    cv[0] = a0;  cv[1] = a1;  cv[2] = a2;  cv[3] = b0;  cv[4] = b1;  cv[5] = b2;
    cv[6] = c0;  cv[7] = c1;  cv[8] = c2;
    gmin_out[e] = gmin;
}
