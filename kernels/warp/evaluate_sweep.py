"""Warp device code, ``evaluate_sweep_kernel``: the streamed sweep of reference._evaluate_chunk for one
design per thread (the three best local minima of each metric, the smallest candidate gap, the
engaged-teeth measure), its state in structs: three Best3 (kernels.warp.minima) and a window of
five Samples. Lengths in mm, angles in rad."""
# (no ``from __future__ import annotations``: Warp evaluates the annotations of the closures below)


def make(wp, real, ns):
    """Build the kernel for ``real``; ``ns``: the constants (EVAL_REGISTERS) and the modules before
    this. Returns the locals."""
    DEEP_STRIDE, EVAL_REGISTERS, HALF, INF, ONE = ns.DEEP_STRIDE, ns.EVAL_REGISTERS, ns.HALF, ns.INF, ns.ONE
    TWO, ZERO = ns.TWO, ns.ZERO
    Best3, Wave = ns.Best3, ns.Wave
    insert3, load_geometry, no_best3 = ns.insert3, ns.load_geometry, ns.no_best3
    prune_flags, sample_of, sample_values = ns.prune_flags, ns.sample_of, ns.sample_values

    @wp.func
    def store_best3(b: Best3, i: int, col: int, cand_k: wp.array2d(dtype=wp.int32),
                    cand_v: wp.array2d(dtype=real)):
        """``b`` into columns col, col + 1, col + 2 of row i: indices in cand_k, values in cand_v."""
        cand_k[i, col] = b.k0
        cand_k[i, col + 1] = b.k1
        cand_k[i, col + 2] = b.k2
        cand_v[i, col] = b.v0
        cand_v[i, col + 1] = b.v1
        cand_v[i, col + 2] = b.v2

    @wp.kernel(module="unique", enable_backward=False, cuda_max_registers=EVAL_REGISTERS)
    def evaluate_sweep_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                              wave: Wave, mirrored: wp.array(dtype=wp.int32),
                              deep: wp.array3d(dtype=real), thresholds: wp.array(dtype=real),
                              lip: wp.array(dtype=real), prune: int, n_psi: int,
                              period: real, grouped: int, run: wp.array(dtype=wp.int32),
                              group_low: wp.array2d(dtype=real), cand_k: wp.array2d(dtype=wp.int32),
                              cand_v: wp.array2d(dtype=real), gmin_out: wp.array(dtype=real),
                              engaged: wp.array2d(dtype=real)):
        """The sweep of reference._evaluate_chunk for design i: streamed over ψ, the three best local
        minima (sample index, value) of h_RG, h_GR and the swept gap (cand_k, cand_v columns 0–2,
        3–5, 6–8; index −1 where fewer; the gap's, where the bodies overlap, those of the deepened
        coarse sequence, reference.refine_gap), the smallest candidate gap (gmin_out) and the
        engaged-teeth measure. mirrored[i] ≠ 0: a mirror-symmetric cycle swept over its half ψ ≥ 0 only
        (reference.mirror_half: from sample n_psi // 2, mirrored neighbours beyond its ends, the
        measure twice the half's). prune ≠ 0: the samples reference.pruned_sweep skips are skipped
        (prune_flags, with lip[i] the design's ψ-Lipschitz bound L [mm/rad]); grouped ≠ 0: the
        lowest coarse h_RG, h_GR and gap they compare with are those of the row's run of its group,
        group_low[run[i]] (evaluate_low_kernel, evaluate_group_kernel; pruned_sweep's ``group``)."""
        # Warp caches a constant such as real(INF) in one variable and binds the first name given it
        # to that variable; a loop that then changes the name writes the cached constant (warp-lang
        # 1.19). Binding each constant first to a name that never changes keeps the others copies.
        inf_ = real(INF)
        zero_ = real(ZERO)
        ninf_ = real(-INF)
        neg_one_ = real(-1.0)
        i = wp.tid()
        g = load_geometry(geo, i)
        rm = r_m[i]
        start = -HALF * period
        step = period / real(float(n_psi - 1))
        n_thr = thresholds.shape[0]
        for t in range(n_thr):
            engaged[i, t] = ZERO
        # three best local minima (value, sample index) of each metric
        best_rg = no_best3()
        best_gr = no_best3()
        best_gs = no_best3()
        gmin = real(INF)
        low_gs = real(INF)
        low_k = int(-1)
        last = n_psi - 1
        # one sample_values call site. The whole sweep: samples in the order last, 0, 1, …, last − 1,
        # then the stored last and first again. The half (mirror_half): the mirror image of the
        # first's left neighbour, first, …, last, then last again (its own mirror on the right).
        # Sample s (cur) is taken with its neighbours (prev, nxt) at q = s − first + 2; at_left and
        # at_first: the samples of q = 0 and 1, kept for the end.
        halved = mirrored[i] != 0
        first = wp.where(halved, n_psi // 2, 0)
        # reference.pruned_sweep's coarse pass: the deep samples of the sweep (columns j0 … cols − 1)
        cols = (n_psi - 1) // DEEP_STRIDE + 1
        j0 = (first + DEEP_STRIDE - 1) // DEEP_STRIDE
        width = real(-1.0)                       # L Δψ of a coarse interval; < 0: no pruning
        lo_rg = real(INF)
        lo_gr = real(INF)
        lo_g = real(INF)
        lo_gc = real(INF)
        thr_min = real(INF)
        thr_max = real(-INF)
        for t in range(n_thr):
            thr_min = wp.min(thr_min, thresholds[t])
            thr_max = wp.max(thr_max, thresholds[t])
        if (prune != 0) and (j0 + 1 < cols):
            width = lip[i] * (real(float(DEEP_STRIDE)) * step)
            for j in range(j0, cols):
                lo_g = wp.min(lo_g, deep[i, j, 0])
                lo_rg = wp.min(lo_rg, deep[i, j, 1])
                lo_gr = wp.min(lo_gr, deep[i, j, 2])
                lo_gc = wp.min(lo_gc, deep[i, j, 3])
            if grouped != 0:
                r = run[i]
                lo_rg = group_low[r, 0]
                lo_gr = group_low[r, 1]
                lo_g = group_low[r, 2]
        overlap = lo_gc < zero_
        left = wp.where(halved, first + n_psi % 2, last)
        wt = wp.where(halved, TWO, ONE)           # weight of an interval of the sweep
        h = n_psi - first
        at_left = sample_of(inf_, inf_, inf_, inf_)
        at_first = sample_of(inf_, inf_, inf_, inf_)
        prev = sample_of(inf_, inf_, inf_, inf_)
        cur = sample_of(inf_, inf_, inf_, inf_)
        nxt = sample_of(inf_, inf_, inf_, inf_)
        for q in range(h + 2):
            val = at_left
            if q == h + 1:
                val = at_first
                if halved:
                    val = nxt
            elif (q < h) or halved:
                si = first + q - 1
                if q == 0:
                    si = left
                flags = prune_flags(si, i, deep, j0, cols, width, lo_rg, lo_gr, lo_g, overlap, thr_min,
                                    thr_max)
                val = sample_values(start + real(float(si)) * step, si, wave, i, rm, g, deep, flags)
                if q == 0:
                    at_left = val
                elif q == 1:
                    at_first = val
            prev = cur
            cur = nxt
            nxt = val
            if q >= 2:
                s = first + q - 2
                # local minima with periodic (or mirrored) neighbours
                if (cur.rg <= prev.rg) and (cur.rg <= nxt.rg):
                    best_rg = insert3(best_rg, cur.rg, s)
                if (cur.gr <= prev.gr) and (cur.gr <= nxt.gr):
                    best_gr = insert3(best_gr, cur.gr, s)
                if (cur.gs <= prev.gs) and (cur.gs <= nxt.gs):
                    best_gs = insert3(best_gs, cur.gs, s)
                if cur.gs < low_gs:                  # the first lowest swept gap (np.argmin)
                    low_gs = cur.gs
                    low_k = s
                gmin = wp.min(gmin, cur.gc)
                # engaged-teeth measure on the interval [s, s + 1] (engaged_measure), twice on a half
                # sweep, and there for an even count the interval across ψ = 0 (ends mirrored)
                if halved and (s == first) and (n_psi % 2 == 0):
                    for t in range(n_thr):
                        if cur.gc < thresholds[t]:
                            engaged[i, t] = engaged[i, t] + step
                if s < last:
                    for t in range(n_thr):
                        eps = thresholds[t]
                        below0 = cur.gc < eps
                        below1 = nxt.gc < eps
                        tt = wp.clamp((eps - cur.gc) / (nxt.gc - cur.gc), ZERO, ONE)
                        frac = real(ZERO)
                        if below0 and below1:
                            frac = ONE
                        elif below0:
                            frac = tt
                        elif below1:
                            frac = ONE - tt
                        engaged[i, t] = engaged[i, t] + wt * frac * step
        scale = g.z_r / period
        for t in range(n_thr):
            engaged[i, t] = engaged[i, t] * scale
        # reference.refine_gap: where the bodies overlap, the gap's candidates are the local minima
        # of the deepened coarse sequence deep[i, j0 …] (periodic neighbours; on a half sweep each
        # end its own neighbour) and the first lowest swept sample if it is below all of them, when
        # the sweep holds a deep sample
        if (gmin < ZERO) and (j0 < cols):
            best_gs = no_best3()
            low_deep = inf_
            for j in range(j0, cols):
                jl = j - 1
                jr = j + 1
                if halved:
                    jl = wp.max(jl, j0)
                    jr = wp.min(jr, cols - 1)
                else:
                    if jl < 0:
                        jl = cols - 1
                    if jr >= cols:
                        jr = 0
                v = deep[i, j, 0]
                low_deep = wp.min(low_deep, v)
                if (v <= deep[i, jl, 0]) and (v <= deep[i, jr, 0]):
                    best_gs = insert3(best_gs, v, DEEP_STRIDE * j)
            # a sample between the deep ones below all of them (a short overlap): a candidate too
            if low_gs < low_deep:
                best_gs = insert3(best_gs, low_gs, low_k)
        store_best3(best_rg, i, 0, cand_k, cand_v)
        store_best3(best_gr, i, 3, cand_k, cand_v)
        store_best3(best_gs, i, 6, cand_k, cand_v)
        gmin_out[i] = gmin

    return locals()
