"""Warp device code, the evaluation kernels but the sweep's (kernels.warp.evaluate_sweep):
``evaluate_deep_kernel``, ``evaluate_overlap_kernel``, ``evaluate_refine_kernel`` and
``evaluate_finish_kernel`` of kernels.warp_kernels.evaluate (reference.evaluate). Lengths in mm,
angles in rad."""
# (no ``from __future__ import annotations``: Warp evaluates the annotations of the closures below)


def make(wp, real, ns):
    """Build these kernels for ``real``; ``ns``: the constants (EVAL_REGISTERS: the CUDA register cap,
    None for the compiler's choice) and the modules before this. Returns the locals."""
    DEEP_STRIDE, EVAL_REGISTERS, HALF, INF, ONE = ns.DEEP_STRIDE, ns.EVAL_REGISTERS, ns.HALF, ns.INF, ns.ONE
    PRUNE_MARGIN, TWO, ZERO = ns.PRUNE_MARGIN, ns.TWO, ns.ZERO
    deepest_overlap, flank_side_gap, flex_to_circ = ns.deepest_overlap, ns.flank_side_gap, ns.flex_to_circ
    gap_candidates, golden_section, load_geometry = ns.gap_candidates, ns.golden_section, ns.load_geometry
    metric_at, placement, report_psi, Wave = ns.metric_at, ns.placement, ns.report_psi, ns.Wave
    motion_placement, sample_placement = ns.motion_placement, ns.sample_placement
    outline_vertices = ns.outline_vertices

    # The evaluation is six kernels, so that no one kernel holds the live state of every phase
    # (one kernel of all ran at the register cap with 1.6 KB of spilled stack per thread), and so
    # that the deepest-overlap searches at the deep samples run on threads of their own:
    # evaluate_deep_kernel (one thread per (design, DEEP_STRIDE-th sample): the candidates there,
    # the overlapping samples listed; pruned, those of the coarse pass's level 2, then
    # evaluate_low_kernel, evaluate_skip_kernel (one thread per sample between two of level 2: skipped
    # or listed) and evaluate_odd_kernel (one thread per listed one)), evaluate_ceiling_kernel (one thread per design: the ceiling of
    # its searches), evaluate_overlap_kernel (one thread per listed sample: its deepest-overlap
    # search), for grouped rows evaluate_low_kernel (one thread per design: its lowest coarse
    # samples) and evaluate_group_kernel (one thread per run of a group: their least, which the
    # sweep prunes against), evaluate_sweep_kernel (one thread per design), evaluate_refine_kernel
    # (one thread per (refinement task, design)), evaluate_finish_kernel (one thread per design).
    # A GPU warp runs as long as its slowest thread: on the 201 x 201 x 13 grid 22 % of the deep
    # samples overlap, and 54 % of the warps of neighbouring samples held one; listed, the searches
    # fill warps of their own (H100: deep stage 0.249 -> 0.204 s). Where the list puts a sample
    # changes no result: each writes its own cell. (The refinement tasks of overlapping designs,
    # listed the same way, ran slower: 0.471 -> 0.538 s; a warp of neighbouring designs' tasks of one
    # candidate rank holds searches of like cost, a list in atomic order does not.)

    @wp.kernel(module="unique", enable_backward=False)
    def placement_table_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real), wave: Wave,
                               first: wp.array(dtype=wp.int32), n_psi: int, period: real,
                               table: wp.array3d(dtype=real)):
        """The shared kinematics of a launch (reference.Clearance.sample_placements), one thread per
        (motion m, sample s): table[m, s] = the unshifted placement (motion_placement) of design
        first[m], the first of motion m (kernels.pipeline.motions), at the sweep's sample s, ψ formed
        as the evaluation kernels form it, so that sample_placement reads the numbers they would
        compute."""
        m, s = wp.tid()
        i = first[m]
        g = load_geometry(geo, i)
        step = period / real(float(n_psi - 1))
        pl = motion_placement(-HALF * period + real(float(s)) * step, wave, i, r_m[i], g)
        table[m, s, 0] = pl.ox
        table[m, s, 1] = pl.oy
        table[m, s, 2] = pl.ct
        table[m, s, 3] = pl.st
        table[m, s, 4] = pl.psi_t
        table[m, s, 5] = pl.rho_off
        table[m, s, 6] = pl.th
        table[m, s, 7] = pl.dl
        table[m, s, 8] = pl.cd
        table[m, s, 9] = pl.sd

    @wp.func
    def deep_sample(i: int, j: int, geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real), wave: Wave,
                    n_psi: int, period: real, deep: wp.array3d(dtype=real),
                    counts: wp.array(dtype=wp.int32), listed: wp.array(dtype=wp.int32)):
        """Design i's candidates at sample DEEP_STRIDE · j (evaluate_deep_kernel): deep[i, j, 1–3]
        h_RG, h_GR and the candidate gap, deep[i, j, 0] the candidate gap, which
        evaluate_overlap_kernel lowers to the deepest overlap where it is negative: such a sample's
        i · cols + j is appended to ``listed`` (counts[0] of them)."""
        s = DEEP_STRIDE * j
        g = load_geometry(geo, i)
        rm = r_m[i]
        step = period / real(float(n_psi - 1))
        pl = sample_placement(s, -HALF * period + real(float(s)) * step, wave, i, rm, g)
        f_tip, c_tip, vf, vc = gap_candidates(pl, g, rm)
        gc = wp.min(vf, vc)
        deep[i, j, 0] = gc
        deep[i, j, 1] = f_tip
        deep[i, j, 2] = c_tip
        deep[i, j, 3] = gc
        if gc < ZERO:
            slot = wp.atomic_add(counts, 0, 1)
            listed[slot] = i * deep.shape[1] + j

    @wp.kernel(module="unique", enable_backward=False, cuda_max_registers=EVAL_REGISTERS)
    def evaluate_deep_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                             wave: Wave, mirrored: wp.array(dtype=wp.int32),
                             n_psi: int, period: real, level: int, deep: wp.array3d(dtype=real),
                             counts: wp.array(dtype=wp.int32), listed: wp.array(dtype=wp.int32)):
        """The candidates of Clearance.deepen on the sweep's every DEEP_STRIDE-th sample (deep_sample),
        one thread per (design i, k; the columns of one design side by side). ``level`` 0: k is the
        column j (sample DEEP_STRIDE · j; columns before the first sample of a half sweep,
        mirrored[i] ≠ 0, are not written: the sweep does not read them). ``level`` 2: the columns of
        level 2 of reference.pruned_sweep's coarse pass (reference.coarse_levels), k < D // 2 + 1 of
        the design's D columns from its first, j0: position min(2 k, D − 1), column j0 + that; the
        others are evaluate_skip_kernel's and evaluate_odd_kernel's."""
        i, k = wp.tid()
        cols = deep.shape[1]
        first = wp.where(mirrored[i] != 0, n_psi // 2, 0)
        j0 = (first + DEEP_STRIDE - 1) // DEEP_STRIDE
        j = k
        go = DEEP_STRIDE * k >= first
        if level != 0:
            d = cols - j0
            j = j0 + wp.min(2 * k, d - 1)
            go = k <= d // 2
        if go:
            deep_sample(i, j, geo, r_m, wave, n_psi, period, deep, counts, listed)

    @wp.kernel(module="unique", enable_backward=False)
    def evaluate_skip_kernel(mirrored: wp.array(dtype=wp.int32), lip: wp.array(dtype=real),
                             thresholds: wp.array(dtype=real), n_psi: int, period: real, grouped: int,
                             run: wp.array(dtype=wp.int32), low: wp.array2d(dtype=real),
                             group_low: wp.array2d(dtype=real), deep: wp.array3d(dtype=real),
                             todo_count: wp.array(dtype=wp.int32), todo: wp.array(dtype=wp.int32)):
        """reference.pruned_sweep's second level, one thread per (design i, q): the deep sample at
        position p = 2 q + 1 < D − 1 from the first column j0 (column j = j0 + p, between the level-2
        columns j ± 1, evaluate_deep_kernel's) is skipped (+inf in deep[i, j, 0 … 3]) where the lower
        bound (f(j − 1) + f(j + 1) − L · 2 DEEP_STRIDE steps)/2 of h_RG, h_GR and the candidate gap is
        at least the lowest level-2 value + PRUNE_MARGIN (low[i], evaluate_low_kernel of level 2; with
        grouped ≠ 0 its run's, group_low[run[i]]), the gap's at least the largest threshold, and the
        candidate gap at j ± 1 is not negative; else its i · cols + j is appended to ``todo``
        (todo_count[0] of them) for evaluate_odd_kernel."""
        i, q = wp.tid()
        cols = deep.shape[1]
        first = wp.where(mirrored[i] != 0, n_psi // 2, 0)
        j0 = (first + DEEP_STRIDE - 1) // DEEP_STRIDE
        p = 2 * q + 1
        if p < cols - j0 - 1:
            j = j0 + p
            step = period / real(float(n_psi - 1))
            width = lip[i] * (real(float(2 * DEEP_STRIDE)) * step)
            lo_rg = low[i, 0]
            lo_gr = low[i, 1]
            lo_g = low[i, 2]
            if grouped != 0:
                r = run[i]
                lo_rg = group_low[r, 0]
                lo_gr = group_low[r, 1]
                lo_g = group_low[r, 2]
            thr_max = real(-INF)
            for t in range(thresholds.shape[0]):
                thr_max = wp.max(thr_max, thresholds[t])
            ga = deep[i, j - 1, 3]
            gb = deep[i, j + 1, 3]
            lb = HALF * (ga + gb - width)
            keep = ((HALF * (deep[i, j - 1, 1] + deep[i, j + 1, 1] - width) < lo_rg + PRUNE_MARGIN)
                    or (HALF * (deep[i, j - 1, 2] + deep[i, j + 1, 2] - width) < lo_gr + PRUNE_MARGIN)
                    or (lb < lo_g + PRUNE_MARGIN) or (lb < thr_max) or (ga < ZERO) or (gb < ZERO))
            if keep:
                slot = wp.atomic_add(todo_count, 0, 1)
                todo[slot] = i * cols + j
            else:
                for v in range(4):
                    deep[i, j, v] = real(INF)

    @wp.kernel(module="unique", enable_backward=False, cuda_max_registers=EVAL_REGISTERS)
    def evaluate_odd_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real), wave: Wave,
                            n_psi: int, period: real, todo_count: wp.array(dtype=wp.int32),
                            todo: wp.array(dtype=wp.int32), deep: wp.array3d(dtype=real),
                            counts: wp.array(dtype=wp.int32), listed: wp.array(dtype=wp.int32)):
        """deep_sample at the deep samples evaluate_skip_kernel kept, one thread per entry t <
        todo_count[0] (launched over an upper bound of the count, the host not waiting for it)."""
        t = wp.tid()
        if t < todo_count[0]:
            e = todo[t]
            cols = deep.shape[1]
            deep_sample(e // cols, e % cols, geo, r_m, wave, n_psi, period, deep, counts, listed)

    @wp.kernel(module="unique", enable_backward=False, cuda_max_registers=EVAL_REGISTERS)
    def evaluate_ceiling_kernel(mirrored: wp.array(dtype=wp.int32), deep: wp.array3d(dtype=real),
                                lip: wp.array(dtype=real), prune: int, n_psi: int, period: real,
                                ceiling: wp.array(dtype=real)):
        """reference.deep_ceiling of design i (one thread each): min of its deep samples' candidate
        gaps (deep[i, j, 3], the columns its sweep has) + PRUNE_MARGIN + lip[i] · DEEP_STRIDE steps,
        which its deepest-overlap searches at those samples start from (reference.pruned_sweep);
        +inf where the pruning is off."""
        inf_ = real(INF)
        i = wp.tid()
        first = wp.where(mirrored[i] != 0, n_psi // 2, 0)
        cols = deep.shape[1]
        j0 = (first + DEEP_STRIDE - 1) // DEEP_STRIDE
        low = real(INF)
        for j in range(j0, cols):
            low = wp.min(low, deep[i, j, 3])
        c = real(INF)
        if prune != 0:
            step = period / real(float(n_psi - 1))
            c = low + PRUNE_MARGIN + lip[i] * (real(float(DEEP_STRIDE)) * step)
        ceiling[i] = c

    @wp.kernel(module="unique", enable_backward=False, cuda_max_registers=EVAL_REGISTERS)
    def evaluate_overlap_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                                wave: Wave, n_psi: int, period: real,
                                counts: wp.array(dtype=wp.int32), listed: wp.array(dtype=wp.int32),
                                ceiling: wp.array(dtype=real), deep: wp.array3d(dtype=real)):
        """Clearance.deepen at the overlapping deep samples that evaluate_deep_kernel listed, one
        thread per entry t < counts[0] (launched over an upper bound of the count, the host not
        waiting for it): deep[i, j, 0] = the deepest overlap, searched from min(candidate gap,
        ceiling[i]) (evaluate_ceiling_kernel)."""
        t = wp.tid()
        if t < counts[0]:
            e = listed[t]
            i = e // deep.shape[1]
            j = e - i * deep.shape[1]
            g = load_geometry(geo, i)
            rm = r_m[i]
            step = period / real(float(n_psi - 1))
            s = DEEP_STRIDE * j
            pl = sample_placement(s, -HALF * period + real(float(s)) * step, wave, i, rm, g)
            deep[i, j, 0] = deepest_overlap(pl, g, rm, wp.min(deep[i, j, 3], ceiling[i]),
                                            outline_vertices(pl, g, rm))


    @wp.kernel(module="unique", enable_backward=False)
    def evaluate_low_kernel(mirrored: wp.array(dtype=wp.int32), deep: wp.array3d(dtype=real), n_psi: int,
                            level: int, low: wp.array2d(dtype=real)):
        """The lowest coarse h_RG, h_GR and gap of design i (one thread each; low[i, 0 … 2]). ``level``
        0: the least of deep[i, j, 1], deep[i, j, 2] and the deepened gap deep[i, j, 0] over the
        columns its sweep has, which evaluate_group_kernel makes its group's for the sweep's pruning
        (reference.pruned_sweep's ``group``; launched after evaluate_overlap_kernel). ``level`` 2:
        over the columns of level 2 (evaluate_deep_kernel) with the candidate gap deep[i, j, 3], for
        evaluate_skip_kernel (launched before it)."""
        i = wp.tid()
        cols = deep.shape[1]
        first = wp.where(mirrored[i] != 0, n_psi // 2, 0)
        j0 = (first + DEEP_STRIDE - 1) // DEEP_STRIDE
        lo_rg = real(INF)
        lo_gr = real(INF)
        lo_g = real(INF)
        for j in range(j0, cols):
            p = j - j0
            if (level == 0) or (p % 2 == 0) or (j == cols - 1):
                lo_g = wp.min(lo_g, deep[i, j, wp.where(level == 0, 0, 3)])
                lo_rg = wp.min(lo_rg, deep[i, j, 1])
                lo_gr = wp.min(lo_gr, deep[i, j, 2])
        low[i, 0] = lo_rg
        low[i, 1] = lo_gr
        low[i, 2] = lo_g

    @wp.kernel(module="unique", enable_backward=False)
    def evaluate_group_kernel(run_first: wp.array(dtype=wp.int32), values: wp.array2d(dtype=real),
                              stride: int, col: int, first: int, bound: wp.array2d(dtype=real)):
        """reference.group_bounds of each metric m (reference.Options.group_size), one thread per run r
        of rows of one group (rows run_first[r] … run_first[r + 1] − 1): bound[r, m] = the least of
        values[i, stride · m + col] over its rows, and of bound[r, m] unless ``first`` ≠ 0. Launched on
        the rows' lowest coarse samples (evaluate_low_kernel, stride 1, col 0) for the sweep's pruning;
        on the rank-0 candidate samples (cand_v, stride 3, col 0) before the refinement (first ≠ 0),
        then on each rank's refined results (ref_f, col the rank) before the next: each row's result
        is at most both, so a bound stays at least its group's least result."""
        inf_ = real(INF)
        r = wp.tid()
        for m in range(3):
            b = real(INF)
            if first == 0:
                b = bound[r, m]
            for i in range(run_first[r], run_first[r + 1]):
                b = wp.min(b, values[i, stride * m + col])
            bound[r, m] = b

    @wp.kernel(module="unique", enable_backward=False, cuda_max_registers=EVAL_REGISTERS)
    def evaluate_refine_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                               wave: Wave, cand_k: wp.array2d(dtype=wp.int32),
                               cand_v: wp.array2d(dtype=real), gmin: wp.array(dtype=real),
                               lip: wp.array(dtype=real), prune: int, n_psi: int,
                               period: real, iters: int, rank: int, grouped: int,
                               run: wp.array(dtype=wp.int32), bound: wp.array2d(dtype=real),
                               ref_x: wp.array2d(dtype=real), ref_f: wp.array2d(dtype=real),
                               out_of_play: wp.array(dtype=wp.int32)):
        """Candidate ``rank`` of refine_minimum of each metric, one thread per (metric m, design i),
        launched once per rank in order (designs vary fastest, so a GPU warp holds one metric):
        golden section around its sample (± one step, ± DEEP_STRIDE steps for the gap of a design
        whose bodies overlap); a refined value never replaces a lower sample; no candidate is
        (0, +inf). Writes column 3 · m + rank of ref_x, ref_f. prune ≠ 0 (reference.refine_candidates
        with ``lip``): a candidate after the first, against the best result of the ranks before it
        (ref_f), keeps its sample unrefined where its bound over its bracket, sampled − L · half
        width (L = lip[i], the design's ψ-Lipschitz bound), is not below best + PRUNE_MARGIN, and the
        gap's search stops once its bracket's bound comes to that (golden_section's ``best``): such
        a candidate cannot be the best, and the results are those of refining every candidate. The
        gap's searches start their deepest-overlap searches from ceilings (golden_section's lip).
        grouped ≠ 0 (with prune; reference.refine_gap's ``group``): the gap's best is also the bound
        of its row's run (bound[run[i], 2], evaluate_group_kernel), at every rank; a row out of play
        (reference._evaluate_chunk: its bodies apart, its lowest gap sample − L · step / 2 not below
        the gap's bound + PRUNE_MARGIN; written to out_of_play[i] for the finish) keeps its gap
        samples, and its corner clearances' candidates are held to their bounds (bound[run[i], m]) as
        the gap's."""
        # Warp caches a constant such as real(INF) in one variable and binds the first name given it
        # to that variable; a loop that then changes the name writes the cached constant (warp-lang
        # 1.19). Binding each constant first to a name that never changes keeps the others copies.
        inf_ = real(INF)
        zero_ = real(ZERO)
        m, i = wp.tid()
        g = load_geometry(geo, i)
        rm = r_m[i]
        start = -HALF * period
        step = period / real(float(n_psi - 1))
        col = 3 * m + rank
        k = cand_k[i, col]
        sampled = cand_v[i, col]
        hw = step
        if (m == 2) and (gmin[i] < ZERO):
            hw = real(float(DEEP_STRIDE)) * step
        best = real(INF)                       # the best result of the ranks before
        for r in range(rank):
            best = wp.min(best, ref_f[i, 3 * m + r])
        bounded = bool(False)
        away = bool(False)                     # the row out of play
        if (prune != 0) and (grouped != 0):
            away = (gmin[i] >= ZERO) and (cand_v[i, 6] - HALF * lip[i] * step >= bound[run[i], 2] + PRUNE_MARGIN)
            bounded = (m == 2) or away
            if m == 2:
                out_of_play[i] = wp.where(away, 1, 0)
        if bounded:
            best = wp.min(best, bound[run[i], m])
        x = real(ZERO)
        fx = real(INF)
        skip = bool(False)
        if (prune != 0) and ((rank > 0) or bounded):
            skip = sampled - lip[i] * hw >= best + PRUNE_MARGIN
        if away and (m == 2):
            skip = bool(True)
        if (k >= 0) and skip:
            x = start + real(float(k)) * step
            fx = sampled
        elif k >= 0:
            centre = start + real(float(k)) * step
            glip = real(-1.0)                 # the gap's searches: ceilings and the stop (pruned)
            gbest = real(INF)
            if (prune != 0) and (m == 2):
                glip = lip[i]
                gbest = best
            xr, fr = golden_section(m, centre - hw, centre + hw, iters, wave, i, rm, g, glip, gbest)
            if fr <= sampled:
                x = xr
                fx = fr
            else:
                x = centre
                fx = sampled
        ref_x[i, col] = x
        ref_f[i, col] = fx

    @wp.kernel(module="unique", enable_backward=False, cuda_max_registers=EVAL_REGISTERS)
    def evaluate_finish_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                               wave: Wave, symmetric: wp.array(dtype=wp.int32),
                               ref_x: wp.array2d(dtype=real), ref_f: wp.array2d(dtype=real),
                               period: real, candidates: int, margin_rg: real, margin_gr: real,
                               margin_gap: real, minor: real, prune: int, grouped: int,
                               out_of_play: wp.array(dtype=wp.int32), out: wp.array2d(dtype=real)):
        """The rest of reference._evaluate_chunk for design i: the best refined candidate of each
        metric (the first wins ties, as np.argmin), the gap at the corner minima's ψ (gap ≤ h_RG and
        ≤ h_GR everywhere; prune ≠ 0: searched from the best gap + PRUNE_MARGIN, as
        reference._evaluate_chunk), backlash, radial clearances, feasible. ``out`` columns: min_h_rg,
        psi_h_rg, min_h_gr, psi_h_gr, min_gap, psi_gap, backlash, radial_major_tip,
        radial_major_root, radial_minor_tip, feasible. grouped ≠ 0: a row out of play
        (out_of_play[i], evaluate_refine_kernel) has no gap search at the corner minima's ψ."""
        # Warp caches a constant such as real(INF) in one variable and binds the first name given it
        # to that variable; a loop that then changes the name writes the cached constant (warp-lang
        # 1.19). Binding each constant first to a name that never changes keeps the others copies.
        inf_ = real(INF)
        zero_ = real(ZERO)
        i = wp.tid()
        g = load_geometry(geo, i)
        rm = r_m[i]
        x0 = ref_x[i, 0]
        f0 = ref_f[i, 0]
        x1 = ref_x[i, 3]
        f1 = ref_f[i, 3]
        x2 = ref_x[i, 6]
        f2 = ref_f[i, 6]
        for cq in range(1, candidates):
            if ref_f[i, cq] < f0:
                f0 = ref_f[i, cq]
                x0 = ref_x[i, cq]
            if ref_f[i, 3 + cq] < f1:
                f1 = ref_f[i, 3 + cq]
                x1 = ref_x[i, 3 + cq]
            if ref_f[i, 6 + cq] < f2:
                f2 = ref_f[i, 6 + cq]
                x2 = ref_x[i, 6 + cq]
        corners = 2
        if (grouped != 0) and (out_of_play[i] != 0):
            corners = 0
        for e in range(corners):                        # a loop (not unrolled): one call site
            xe = wp.where(e == 0, x0, x1)
            ceil = real(INF)
            if prune != 0:
                ceil = f2 + PRUNE_MARGIN
            fo = metric_at(2, xe, wave, i, rm, g, ceil)
            if fo < f2:
                f2 = fo
                x2 = xe
        sym = symmetric[i] != 0
        out[i, 0] = f0
        out[i, 1] = report_psi(x0, period, sym)
        out[i, 2] = f1
        out[i, 3] = report_psi(x1, period, sym)
        out[i, 4] = f2
        out[i, 5] = report_psi(x2, period, sym)
        pl0 = placement(ZERO, wave, i, rm, g)
        backlash = real(ZERO)
        for q in range(candidates - candidates + 2):       # a loop (not unrolled): one call site
            backlash = backlash + flank_side_gap(pl0, g, rm, ONE - TWO * real(float(q)))
        out[i, 6] = backlash
        d_tip, th_tip = flex_to_circ(g.r_ar, ZERO, pl0, rm)
        d_root, th_root = flex_to_circ(g.r_fr, ZERO, pl0, rm)
        pl1 = placement(minor, wave, i, rm, g)
        d_minor, th_minor = flex_to_circ(g.r_ar, ZERO, pl1, rm)
        out[i, 7] = g.r_fg - d_tip
        out[i, 8] = g.r_ag - d_root
        out[i, 9] = g.r_ag - d_minor
        feas = (f0 > margin_rg) and (f1 > margin_gr) and (f2 > margin_gap)
        out[i, 10] = wp.where(feas, ONE, ZERO)

    return locals()
