"""Warp device code, the sweep kernels: ``sweep_kernel`` (reference.Clearance.sweep: h_RG, h_GR and the
candidate gap at every (design, ψ) of a block) and, for benchmarks, the sampled minima of one
engagement reduced in the kernel (``sweep_min_kernel``, ``sweep_tips_kernel`` without the gap).
Lengths in mm, angles in rad."""
# (no ``from __future__ import annotations``: Warp evaluates the annotations of the closures below)


def make(wp, real, ns):
    """Build the sweep kernels for ``real``; ``ns``: the constants and the modules before this. Returns
    the locals."""
    HALF, INF = ns.HALF, ns.INF
    gap_candidates, h_gr, h_rg, load_geometry = ns.gap_candidates, ns.h_gr, ns.h_rg, ns.load_geometry
    Wave, placement = ns.Wave, ns.placement

    # ------------------------------------------------------------------ the kernels

    @wp.kernel(module="unique", enable_backward=False)
    def sweep_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                     wave: Wave, psi: wp.array2d(dtype=real),
                     h_rg: wp.array2d(dtype=real), h_gr: wp.array2d(dtype=real),
                     gap_c: wp.array2d(dtype=real)):
        """Clearance.sweep for design i at ψ[i, k]: h_RG, h_GR and the candidate gap [mm]."""
        i, k = wp.tid()
        g = load_geometry(geo, i)
        rm = r_m[i]
        pl = placement(psi[i, k], wave, i, rm, g)
        f_tip, c_tip, vf, vc = gap_candidates(pl, g, rm)
        h_rg[i, k] = f_tip
        h_gr[i, k] = c_tip
        gap_c[i, k] = wp.min(vf, vc)


    @wp.func
    def sweep_minima_row(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                         wave: Wave, n_psi: int, period: real, with_gap: int,
                         out: wp.array2d(dtype=real), i: int):
        """The sweep alone, reduced (benchmarks): for design i, the sampled minima of h_RG, h_GR and
        (with_gap ≠ 0) the candidate gap over n_psi samples into out[i] (column 2 +inf without the
        gap); no refinement. Each kernel below passes with_gap as a literal, so that the compiler drops
        the other branch and sizes the kernel's registers for its own."""
        g = load_geometry(geo, i)
        rm = r_m[i]
        start = -HALF * period
        step = period / real(float(n_psi - 1))
        inf_ = real(INF)            # bound first: see deep.deepest_overlap's note on Warp's cached constants
        m_rg = inf_
        m_gr = inf_
        m_gap = inf_
        for s in range(n_psi):
            pl = placement(start + real(float(s)) * step, wave, i, rm, g)
            if with_gap != 0:
                f_tip, c_tip, vf, vc = gap_candidates(pl, g, rm)
                m_rg = wp.min(m_rg, f_tip)
                m_gr = wp.min(m_gr, c_tip)
                m_gap = wp.min(m_gap, wp.min(vf, vc))
            else:
                m_rg = wp.min(m_rg, h_rg(pl, g, rm))
                m_gr = wp.min(m_gr, h_gr(pl, g, rm))
        out[i, 0] = m_rg
        out[i, 1] = m_gr
        out[i, 2] = m_gap

    @wp.kernel(module="unique", enable_backward=False)
    def sweep_min_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                         wave: Wave, n_psi: int, period: real,
                         out: wp.array2d(dtype=real)):
        """sweep_minima_row with the gap, one thread per design."""
        sweep_minima_row(geo, r_m, wave, n_psi, period, 1, out, wp.tid())

    # the tip corners alone in a kernel of their own: registers sized for them, not for the gap
    @wp.kernel(module="unique", enable_backward=False)
    def sweep_tips_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                          wave: Wave, n_psi: int, period: real,
                          out: wp.array2d(dtype=real)):
        """sweep_minima_row without the gap (column 2 +inf), one thread per design."""
        sweep_minima_row(geo, r_m, wave, n_psi, period, 0, out, wp.tid())

    return locals()
