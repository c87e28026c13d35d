/* kernels/opencl/coarse_kernels.cl — reference.pruned_sweep's coarse pass beyond its first level:
 * deep_sample (one deep sample, which evaluate_deep_kernel calls too), evaluate_low_kernel (a design's
 * lowest coarse samples), evaluate_skip_kernel and evaluate_odd_kernel (the deep samples between two of
 * level 2). Follows kernels/warp/evaluate.py function for function. Needs the files before it. */

/* Design e's candidates at sample DEEP_STRIDE·j: deep[e, j] = (the candidate gap, which
 * evaluate_overlap_kernel lowers to the deepest overlap where it is negative: such a sample's
 * e·cols + j is appended to `listed`, counts[0] of them; h_RG; h_GR; the candidate gap). */
void deep_sample(int e, int j, __global const real *geo, const int nh, __global const int *order,
                 __global const real *wa_all, __global const real *wb_all, const int exact,
                 const int kin_step, const int kin_terms, __global const real *kin_all,
                 __global const int *wg, const int table_stride, __global const real *table,
                 __global const int *motion, const int n_psi, const real period, const int cols,
                 __global real *deep, __global int *counts, __global int *listed)
{
    const int s = DEEP_STRIDE * j;
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real rm = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    const Wave wv = load_wave(e, nh, order, wa_all, wb_all, exact, kin_step, kin_terms, kin_all, wg, table_stride, table,
                              motion);
    const real step = period / (real)(n_psi - 1);
    const Placement pl = sample_placement(s, (real)-0.5 * period + (real)s * step, &wv, rm, &g);
    real f_tip, c_tip, gc;
    candidate_minima(&pl, &g, rm, &f_tip, &c_tip, &gc);
    __global real *d = deep + ((size_t)e * cols + j) * 4;
    d[0] = gc;
    d[1] = f_tip;
    d[2] = c_tip;
    d[3] = gc;
    if (gc < (real)0.0)
        listed[atomic_inc(&counts[0])] = e * cols + j;
}

/* The lowest coarse h_RG, h_GR and gap of design e (1-D NDRange, e < n): low[3 e + 0 … 2]. level 0:
 * the least of deep[e, j, 1], deep[e, j, 2] and the deepened gap deep[e, j, 0] over the columns its
 * sweep has, which evaluate_group_kernel makes its group's for the sweep's pruning
 * (reference.pruned_sweep's ``group``; enqueued after evaluate_overlap_kernel). level 2: over the
 * columns of level 2 (evaluate_deep_kernel) with the candidate gap deep[e, j, 3], for
 * evaluate_skip_kernel (enqueued before it). */
__kernel void evaluate_low_kernel(const int n, __global const int *mirrored,
                                  __global const real *deep_all, const int cols, const int n_psi,
                                  const int level, __global real *low)
{
    const int e = get_global_id(0);
    if (e >= n)
        return;
    const int first = mirrored[e] != 0 ? n_psi / 2 : 0;
    const int j0 = (first + DEEP_STRIDE - 1) / DEEP_STRIDE;
    __global const real *deep = deep_all + (size_t)e * cols * 4;
    real lo_rg = SWG_INF, lo_gr = SWG_INF, lo_g = SWG_INF;
    for (int j = j0; j < cols; ++j) {
        if (level != 0 && (j - j0) % 2 != 0 && j != cols - 1)
            continue;
        lo_g = fmin(lo_g, deep[4 * j + (level == 0 ? 0 : 3)]);
        lo_rg = fmin(lo_rg, deep[4 * j + 1]);
        lo_gr = fmin(lo_gr, deep[4 * j + 2]);
    }
    low[3 * e] = lo_rg;
    low[3 * e + 1] = lo_gr;
    low[3 * e + 2] = lo_g;
}

/* reference.pruned_sweep's second level, one work-item per (design e, q): 2-D NDRange, global id 0 =
 * q < halves, 1 = e < n. The deep sample at position p = 2 q + 1 < D − 1 from the first column j0
 * (column j = j0 + p, between the level-2 columns j ± 1) is skipped (SWG_INF in deep[e, j, 0 … 3])
 * where the lower bound (f(j − 1) + f(j + 1) − L · 2 DEEP_STRIDE steps)/2 of h_RG, h_GR and the
 * candidate gap is at least the lowest level-2 value + PRUNE_MARGIN (low[3 e + m], evaluate_low_kernel
 * of level 2; with grouped ≠ 0 its run's, group_low[3 run[e] + m]), the gap's at least the largest
 * threshold, and the candidate gap at j ± 1 is not negative; else its e·cols + j is appended to
 * `todo` (todo_count[0] of them) for evaluate_odd_kernel. */
__kernel void evaluate_skip_kernel(const int n, __global const int *mirrored, __global const real *lip,
                                   const int n_thr, __global const real *thresholds, const int n_psi,
                                   const real period, const int cols, const int halves,
                                   const int grouped, __global const int *run,
                                   __global const real *low, __global const real *group_low,
                                   __global real *deep_all, __global int *todo_count, __global int *todo)
{
    const int q = get_global_id(0);
    const int e = get_global_id(1);
    if (q >= halves || e >= n)
        return;
    const int first = mirrored[e] != 0 ? n_psi / 2 : 0;
    const int j0 = (first + DEEP_STRIDE - 1) / DEEP_STRIDE;
    const int p = 2 * q + 1;
    if (p >= cols - j0 - 1)
        return;
    const int j = j0 + p;
    const real step = period / (real)(n_psi - 1);
    const real width = lip[e] * ((real)(2 * DEEP_STRIDE) * step);
    __global const real *lo = grouped != 0 ? group_low + 3 * run[e] : low + 3 * e;
    real thr_max = -SWG_INF;
    for (int t = 0; t < n_thr; ++t)
        thr_max = fmax(thr_max, thresholds[t]);
    __global real *d = deep_all + ((size_t)e * cols + j) * 4;
    __global const real *da = d - 4;
    __global const real *db = d + 4;
    const real lb = (real)0.5 * (da[3] + db[3] - width);
    const int keep = (real)0.5 * (da[1] + db[1] - width) < lo[0] + SWG_PRUNE_MARGIN
                     || (real)0.5 * (da[2] + db[2] - width) < lo[1] + SWG_PRUNE_MARGIN
                     || lb < lo[2] + SWG_PRUNE_MARGIN || lb < thr_max || da[3] < (real)0.0
                     || db[3] < (real)0.0;
    if (keep) {
        todo[atomic_inc(&todo_count[0])] = e * cols + j;
    } else {
        for (int v = 0; v < 4; ++v)
            d[v] = SWG_INF;
    }
}

/* deep_sample at the deep samples evaluate_skip_kernel kept, one work-item per entry t <
 * todo_count[0] (1-D NDRange over an upper bound of the count, the host not waiting for it). */
__kernel void evaluate_odd_kernel(__global const real *geo, const int nh,
                                  __global const int *order, __global const real *wa_all,
                                  __global const real *wb_all, const int exact, const int kin_step, const int kin_terms, __global const real *kin_all, __global const int *wg,
                                  const int table_stride, __global const real *table, __global const int *motion,
                                  const int n_psi, const real period, const int cols,
                                  __global const int *todo_count, __global const int *todo,
                                  __global real *deep, __global int *counts, __global int *listed)
{
    const int t = get_global_id(0);
    if (t >= todo_count[0])
        return;
    const int e = todo[t];
    deep_sample(e / cols, e % cols, geo, nh, order, wa_all, wb_all, exact, kin_step, kin_terms, kin_all, wg,
                table_stride, table, motion, n_psi, period, cols, deep, counts, listed);
}
