"""Warp device code, minima over ψ: one metric at one ψ (``metric_at``: reference.Clearance.metric),
its golden-section refinement (reference.golden_section), the three best local minima kept in order
(struct ``Best3``, ``insert3``), ψ as reported (wrap_angle_period, report_psi) and the values of one
sweep sample (struct ``Sample``, ``sample_values``; the pruning decision ``prune_flags``). Lengths in mm, angles in rad."""
# (no ``from __future__ import annotations``: Warp evaluates the annotations of the closures below)


def make(wp, real, ns):
    """Build this module's functions for ``real``; ``ns``: the constants and the modules before this
    (kernels.warp.make). Returns the locals."""
    DEEP_STRIDE, GOLDEN, HALF, INF, ZERO = ns.DEEP_STRIDE, ns.GOLDEN, ns.HALF, ns.INF, ns.ZERO
    PRUNE_MARGIN = ns.PRUNE_MARGIN
    Geometry, Wave = ns.Geometry, ns.Wave
    gap, gap_candidates, h_gr, h_rg, placement = ns.gap, ns.gap_candidates, ns.h_gr, ns.h_rg, ns.placement
    sample_placement = ns.sample_placement

    @wp.func
    def metric_at(m: int, psi: real, wave: Wave, i: int, r_m: real, g: Geometry, ceiling: real):
        """Clearance.metric(name)(ψ) for m = 0 (h_RG), 1 (h_GR), 2 (gap: Clearance.gap(ψ, ceiling),
        +inf for none)."""
        pl = placement(psi, wave, i, r_m, g)
        v = ZERO
        if m == 0:
            v = h_rg(pl, g, r_m)
        elif m == 1:
            v = h_gr(pl, g, r_m)
        else:
            v = gap(pl, g, r_m, ceiling)
        return v

    @wp.func
    def golden_section(m: int, lo: real, hi: real, iters: int, wave: Wave, i: int, r_m: real, g: Geometry,
                       lip: real, best: real):
        """reference.golden_section of metric m over ψ ∈ [lo, hi] for ``iters`` steps: (ψ*, f(ψ*)).
        One loop over its iters + 2 evaluations (c, d, the steps but the last, whose point nothing
        reads, then the middle of the last bracket), so that metric_at has one call site. lip ≥ 0
        (the gap only): each point's ceiling f_k + lip |x − x_k| + PRUNE_MARGIN from the point the
        step keeps (reference.golden_section's ``lip``); lip < 0: none. best < +inf (with lip ≥ 0):
        the search stops, f(ψ*) = +inf, once its bracket's Lipschitz bound is not below
        best + PRUNE_MARGIN (checked after d and after every step's point; an end not yet
        evaluated bounds its piece from the inner point alone)."""
        # Warp caches a constant such as real(INF) in one variable and binds the first name given it
        # to that variable; a loop that then changes the name writes the cached constant (warp-lang
        # 1.19). Binding each constant first to a name that never changes keeps the others copies.
        inf_ = real(INF)
        zero_ = real(ZERO)
        a = lo
        b = hi
        c = b - GOLDEN * (b - a)
        d = a + GOLDEN * (b - a)
        fa = real(ZERO)
        fb = real(ZERO)
        ka = bool(False)
        kb = bool(False)
        fc = real(ZERO)
        fd = real(ZERO)
        x = c
        fx = real(ZERO)
        left = bool(False)
        pruned = (lip >= zero_) and (best < inf_)
        for e in range(iters + 2):
            ceiling = real(INF)
            if e == 1:
                x = d
                if lip >= zero_:
                    ceiling = fc + lip * wp.abs(x - c) + PRUNE_MARGIN
            elif e > 1:
                left = fc <= fd
                if left:
                    b = d
                    fb = fd
                    kb = True
                    d = c
                    fd = fc
                    c = b - GOLDEN * (b - a)
                    x = c
                else:
                    a = c
                    fa = fc
                    ka = True
                    c = d
                    fc = fd
                    d = a + GOLDEN * (b - a)
                    x = d
                if e == iters + 1:
                    x = HALF * (a + b)
                if lip >= zero_:
                    # the point the step keeps: d (left) or c, its value already shifted there
                    if left:
                        ceiling = fd + lip * wp.abs(x - d) + PRUNE_MARGIN
                    else:
                        ceiling = fc + lip * wp.abs(x - c) + PRUNE_MARGIN
            fx = metric_at(m, x, wave, i, r_m, g, ceiling)
            if e == 0:
                fc = fx
            elif e == 1:
                fd = fx
            elif left:
                fc = fx
            else:
                fd = fx
            if pruned and (e >= 1) and (e <= iters):
                lac = fc - lip * (c - a)
                if ka:
                    lac = HALF * (fa + fc - lip * (c - a))
                ldb = fd - lip * (b - d)
                if kb:
                    ldb = HALF * (fd + fb - lip * (b - d))
                low = wp.min(wp.min(lac, HALF * (fc + fd - lip * (d - c))), ldb)
                if low >= best + PRUNE_MARGIN:
                    fx = real(INF)
                    break
        return x, fx

    @wp.struct
    class Best3:
        """The three smallest (value, sample index) pairs of a metric so far, smallest first, the
        earlier index first on ties (the stable argsort of refine_minimum); +inf and −1 where fewer."""
        v0: real
        k0: int
        v1: real
        k1: int
        v2: real
        k2: int

    @wp.func
    def no_best3():
        """A Best3 of no pair yet: values +inf, indices −1."""
        b = Best3()
        b.v0 = real(INF)
        b.k0 = int(-1)
        b.v1 = real(INF)
        b.k1 = int(-1)
        b.v2 = real(INF)
        b.k2 = int(-1)
        return b

    @wp.func
    def insert3(b: Best3, v: real, k: int):
        """``b`` with (v, k) inserted where it ranks among the three smallest (the largest dropped)."""
        r = b                   # a copy: Warp copies a value assigned from a name
        if v < b.v0:
            r.v2 = b.v1
            r.k2 = b.k1
            r.v1 = b.v0
            r.k1 = b.k0
            r.v0 = v
            r.k0 = k
        elif v < b.v1:
            r.v2 = b.v1
            r.k2 = b.k1
            r.v1 = v
            r.k1 = k
        elif v < b.v2:
            r.v2 = v
            r.k2 = k
        return r

    @wp.func
    def wrap_angle_period(x: real, period: real):
        """reference.wrap_angle_period with half = P/2: ψ reduced into [−P/2, P/2)."""
        y = x + HALF * period
        return y - period * wp.floor(y / period) - HALF * period

    @wp.func
    def report_psi(x: real, period: real, symmetric: bool):
        """ψ of a minimum as reported: wrapped into [−P/2, P/2), +|ψ| on a mirror-symmetric cycle."""
        y = wrap_angle_period(x, period)
        if symmetric:
            y = wp.abs(y)
        return y

    @wp.struct
    class Sample:
        """The sweep at one sample [mm]: h_RG, h_GR, the candidate gap and the swept gap."""
        rg: real
        gr: real
        gc: real
        gs: real

    @wp.func
    def sample_of(rg: real, gr: real, gc: real, gs: real):
        """A Sample of these four values."""
        v = Sample()
        v.rg = rg
        v.gr = gr
        v.gc = gc
        v.gs = gs
        return v

    @wp.func
    def prune_flags(s: int, i: int, deep: wp.array3d(dtype=real), j0: int, cols: int, width: real,
                    lo_rg: real, lo_gr: real, lo_g: real, overlap: bool, thr_min: real, thr_max: real):
        """reference.pruned_sweep's decision for sample s of design i (0 where the pruning is off:
        ``width`` < 0): a vec3i of (h_RG needed, h_GR needed, gap mode: 0 needed, 1 skipped above,
        2 skipped below). ``width`` = L Δψ of a coarse interval; lo_*: the lowest coarse h_RG, h_GR
        and deepened gap; ``overlap``: a coarse gap_c below 0. Samples outside a coarse interval
        (between deep samples j and j + 1 of the sweep) are needed."""
        j = s // DEEP_STRIDE
        flags = wp.vec3i(1, 1, 0)
        if (width >= ZERO) and (s % DEEP_STRIDE != 0) and (j >= j0) and (j + 1 < cols):
            if HALF * (deep[i, j, 1] + deep[i, j + 1, 1] - width) >= lo_rg + PRUNE_MARGIN:
                flags[0] = 0
            if HALF * (deep[i, j, 2] + deep[i, j + 1, 2] - width) >= lo_gr + PRUNE_MARGIN:
                flags[1] = 0
            lb = HALF * (deep[i, j, 0] + deep[i, j + 1, 0] - width)
            ga = deep[i, j, 3]
            gb = deep[i, j + 1, 3]
            if lb >= wp.max(lo_g + PRUNE_MARGIN, thr_max):
                flags[2] = 1
            elif (overlap and (thr_min >= ZERO) and (wp.max(ga, gb) < thr_min)
                  and (HALF * (ga + gb + width) + PRUNE_MARGIN < thr_min)
                  and (lb >= lo_g + PRUNE_MARGIN)):
                flags[2] = 2
        return flags

    @wp.func
    def sample_values(psi: real, s: int, wave: Wave, i: int, r_m: real, g: Geometry,
                      deep: wp.array3d(dtype=real), flags: wp.vec3i):
        """The sweep at one sample, a Sample (h_RG, h_GR, candidate gap, swept gap), where the swept
        gap on every DEEP_STRIDE-th sample is the deepened one of evaluate_deep_kernel (as
        _evaluate_chunk does); there all four come from evaluate_deep_kernel, which computed them at
        that ψ. Elsewhere, as reference.pruned_sweep under ``flags`` (prune_flags): everything where
        the gap is needed, else h_RG and h_GR where each is (the others +inf; a gap skipped below
        −inf as the candidate gap, +inf as the swept one)."""
        inf_ = real(INF)
        f_tip = real(INF)
        c_tip = real(INF)
        gc = real(INF)
        gs = real(INF)
        if s % DEEP_STRIDE == 0:
            j = s // DEEP_STRIDE
            gs = deep[i, j, 0]
            f_tip = deep[i, j, 1]
            c_tip = deep[i, j, 2]
            gc = deep[i, j, 3]
        elif (flags[2] == 0) or (flags[0] != 0) or (flags[1] != 0):
            pl = sample_placement(s, psi, wave, i, r_m, g)
            if flags[2] == 0:
                f_tip, c_tip, vf, vc = gap_candidates(pl, g, r_m)
                gc = wp.min(vf, vc)
                gs = gc
            else:
                if flags[0] != 0:
                    f_tip = h_rg(pl, g, r_m)
                if flags[1] != 0:
                    c_tip = h_gr(pl, g, r_m)
                if flags[2] == 2:
                    gc = -inf_
        elif flags[2] == 2:
            gc = -inf_
        return sample_of(f_tip, c_tip, gc, gs)

    return locals()
