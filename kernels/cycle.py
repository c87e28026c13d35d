"""Reductions over the cycle (MODEL.md §3), the one-dimensional half of the float64 reference: the ψ
sweep grid, golden-section refinement (plain and pruned by a Lipschitz bound), the local minima a sweep
hands to it, the mirror half of a symmetric cycle, and the measure of ψ where a clearance is below a
threshold. kernels.reference imports every name here, so each is also ``reference.<name>``, the name
the kernels' translations carry. ψ and the search variables in rad, clearances in mm.
"""
from __future__ import annotations

import math

import numpy as np

GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
INF = np.inf
HALF_ = 0.5
DEEP_STRIDE = 6        # where designs overlap, the deepest overlap is swept on every 6th ψ sample
PRUNE_MARGIN = 1e-4    # mm: a piece is searched unless its Lipschitz bound is this far above the best


def sweep_grid(period: float, samples: int) -> np.ndarray:
    """ψ samples over one engagement, [−P/2, P/2] inclusive."""
    return np.linspace(-period / 2, period / 2, samples)


def golden_section(f, lo, hi, tol=1e-7, iters=None, lip=None, best=None):
    """Minimise f elementwise over [lo, hi] (arrays) by golden-section search until the bracket is
    narrower than ``tol`` (or for ``iters`` steps); returns (x*, f(x*)).

    ``lip`` (broadcast against lo; None: plain calls f(x)): f is a gap and L-Lipschitz in x with
    L = ``lip``, and is called f(x, ceiling) with an upper bound of its value at x from the nearest
    point already evaluated, ceiling = f_k + L |x − x_k| + PRUNE_MARGIN (+inf for the first point;
    x_k the bracket's point that the step keeps, for the middle that of the last step), which a gap
    uses as the start of its deepest-overlap search (Clearance.gap): pieces whose bound is not below
    it are not searched. f_k is at least the gap at x_k, so the ceiling is at least the gap at x
    plus PRUNE_MARGIN, above the value found without it (the search's error is below the margin):
    every value, and so the search's path and result, is the one of calls f(x).

    ``best`` (with ``lip``; broadcast against lo): a value already reached elsewhere. After the
    evaluation of d and of every step's point, an element whose Lipschitz lower bound over its
    bracket [a, c, d, b] is not below best + PRUNE_MARGIN stops, and its f(x*) is +inf (its minimum
    is above best); an end a or b not yet evaluated (the first ones) bounds its piece of the bracket
    from the inner point alone (f_c − L (c − a)). The others run as without ``best``."""
    width = float(np.max(hi - lo))
    if iters is None:
        iters = max(1, int(math.ceil(math.log(max(width, tol) / tol) / math.log(1 / GOLDEN))))
    if lip is None:
        call = lambda x, x_k, f_k: f(x)
    else:
        call = lambda x, x_k, f_k: f(x, f_k + lip * np.abs(x - x_k) + PRUNE_MARGIN)
    a, b = lo.copy(), hi.copy()
    c = b - GOLDEN * (b - a)
    d = a + GOLDEN * (b - a)
    fc = call(c, c, np.full(np.shape(c), INF))
    fd = call(d, c, fc)
    pruned = best is not None
    if pruned:
        fa, fb = np.zeros_like(fc), np.zeros_like(fc)
        ka, kb = np.zeros(np.shape(fc), bool), np.zeros(np.shape(fc), bool)

        def below():
            """The bracket's Lipschitz lower bound below best + PRUNE_MARGIN."""
            lac = np.where(ka, HALF_ * (fa + fc - lip * (c - a)), fc - lip * (c - a))
            lcd = HALF_ * (fc + fd - lip * (d - c))
            ldb = np.where(kb, HALF_ * (fd + fb - lip * (b - d)), fd - lip * (b - d))
            return np.minimum(np.minimum(lac, lcd), ldb) < best + PRUNE_MARGIN

        alive = below()
    left = fc <= fd
    for step in range(iters):
        if pruned and not alive.any():
            break
        left_now = fc <= fd
        keep = alive if pruned else True      # a stopped element keeps its bracket and values
        left = np.where(keep, left_now, left)
        b_new = np.where(left_now, d, b)
        a_new = np.where(left_now, a, c)
        if pruned:
            fb = np.where(keep & left_now, fd, fb)
            fa = np.where(keep & ~left_now, fc, fa)
            kb = kb | (keep & left_now)
            ka = ka | (keep & ~left_now)
        if step == iters - 1:          # the last step's new point: nothing reads its value
            a, b = np.where(keep, a_new, a), np.where(keep, b_new, b)
            break
        d_new = np.where(left_now, c, a_new + GOLDEN * (b_new - a_new))
        c_new = np.where(left_now, b_new - GOLDEN * (b_new - a_new), d)
        fnew = call(np.where(left_now, c_new, d_new), np.where(left_now, d_new, c_new),
                    np.where(left_now, fc, fd))
        fc_new, fd_new = np.where(left_now, fnew, fd), np.where(left_now, fc, fnew)
        a, b = np.where(keep, a_new, a), np.where(keep, b_new, b)
        c, d = np.where(keep, c_new, c), np.where(keep, d_new, d)
        fc, fd = np.where(keep, fc_new, fc), np.where(keep, fd_new, fd)
        if pruned:
            alive = alive & below()
    x = 0.5 * (a + b)
    fx = call(x, np.where(left, c, d), np.where(left, fc, fd))
    return x, (np.where(alive, fx, INF) if pruned else fx)


def deep_ceiling(gap_c, lip, width):
    """(n,) [mm]: the ceiling T = min gap_c + PRUNE_MARGIN + L · width of a design's deepened coarse
    samples, from its candidate gaps ``gap_c`` (n, c) there, its ψ-Lipschitz bound L = ``lip`` (n,)
    and ``width`` [rad] (DEEP_STRIDE steps, the half width of an overlapping design's gap
    refinement, refine_gap). A deep sample whose deepened gap g is at least T can be deepened to
    min(g, T) instead (Clearance.deepen's ceiling: pruned_sweep): it cannot give the gap's minimum.
    (min gap_c is at least the lowest deepened gap, so T ≥ that + PRUNE_MARGIN + L · width; a
    candidate of value at least T refines to at least T − L · width, above the lowest sample, and the
    best refined candidate is at most the lowest sample. Every sample below T is kept exact, so is
    every comparison that decides the candidates below T: refine_gap returns what it returns
    without the ceiling.)"""
    return gap_c.min(axis=1) + PRUNE_MARGIN + lip * width


def lipschitz_bound(x, y, f_x, f_y, scale, slope):
    """Lower bound of a 1-Lipschitz function (in arc length) between parameters x < y of an outline
    piece, from its values there: (f_x + f_y − s)/2 with s = (y − x)(scale + slope (x + y))."""
    return HALF_ * (f_x + f_y - (y - x) * (scale + slope * (x + y)))


def pruned_golden(f, lo, hi, f_lo, f_hi, best, scale, slope, iters, cert=None):
    """Golden-section search of f over [lo, hi] (elementwise, ``iters`` steps, the steps of
    :func:`golden_section`), given f at the ends; an element whose Lipschitz bound over its bracket
    [a, c, d, b] is not below ``best`` + PRUNE_MARGIN stops there. Returns f at the middle of the last
    bracket for the elements that ran every step, +inf for those that stopped (their minimum is
    above ``best``). The last step narrows the bracket without evaluating its new point.

    ``cert`` (None: the Lipschitz bounds alone): a piece's term certificates (kernels/term_bound.py,
    term_bound.PieceCertificate): ``cert.at(t)`` the term values at parameters t, ``cert.bound(p, q,
    x, y)`` a second lower bound between x < y, taken where higher; ``cert.end_lo(q, y)`` /
    ``cert.end_hi(p, x)``: for the stretch from the lower end vertex to y (x to the upper one),
    whether it holds no point below that vertex's value (at least ``best``: that part of the bracket,
    while its end is the piece's own, cannot lower the result and is left out of the bound) and its
    bound from the vertex's term."""
    a, b, fa, fb = lo.copy(), hi.copy(), f_lo.copy(), f_hi.copy()
    c = b - GOLDEN * (b - a)
    d = a + GOLDEN * (b - a)
    fc, fd = f(c), f(d)
    if cert is not None:
        pa, pb, pc, pd = cert.at(lo), cert.at(hi), cert.at(c), cert.at(d)   # (pa, pb read where not at an end)
        at_lo = np.ones(np.shape(lo), bool)          # a is still the piece's lower end (b its upper)
        at_hi = at_lo.copy()

    def alive_now():
        l_ac = lipschitz_bound(a, c, fa, fc, scale, slope)
        l_cd = lipschitz_bound(c, d, fc, fd, scale, slope)
        l_db = lipschitz_bound(d, b, fd, fb, scale, slope)
        if cert is not None:
            # a stretch with an end vertex: cleared, or the vertex term's bound; else both points'
            clear, bnd = cert.end_lo(pc, c)
            bnd = np.where(at_lo, bnd, cert.bound(pa, pc, a, c))
            l_ac = np.where(at_lo & clear, INF, np.maximum(l_ac, bnd))
            l_cd = np.maximum(l_cd, cert.bound(pc, pd, c, d))
            clear, bnd = cert.end_hi(pd, d)
            bnd = np.where(at_hi, bnd, cert.bound(pd, pb, d, b))
            l_db = np.where(at_hi & clear, INF, np.maximum(l_db, bnd))
        return np.minimum(np.minimum(l_ac, l_cd), l_db) < best + PRUNE_MARGIN

    alive = (lipschitz_bound(lo, hi, f_lo, f_hi, scale, slope) < best + PRUNE_MARGIN) & alive_now()
    for step in range(iters):
        if not alive.any():
            break
        left = fc <= fd
        b_new = np.where(left, d, b)
        a_new = np.where(left, a, c)
        if step == iters - 1:
            # the last step only narrows the bracket: its new point would feed one more bound check,
            # and an element that check stops has f at the middle above best + PRUNE_MARGIN
            a, b = np.where(alive, a_new, a), np.where(alive, b_new, b)
            break
        fb = np.where(alive & left, fd, fb)
        fa = np.where(alive & ~left, fc, fa)
        d_new = np.where(left, c, a_new + GOLDEN * (b_new - a_new))
        c_new = np.where(left, b_new - GOLDEN * (b_new - a_new), d)
        x_new = np.where(left, c_new, d_new)
        fnew = f(x_new)
        fc_new, fd_new = np.where(left, fnew, fd), np.where(left, fc, fnew)
        if cert is not None:
            pnew = cert.at(x_new)
            pick = lambda m, p, q: {k: np.where(m, p[k], q[k]) for k in p}
            pb = pick(alive & left, pd, pb)
            pa = pick(alive & ~left, pc, pa)
            pc, pd = pick(alive, pick(left, pnew, pd), pc), pick(alive, pick(left, pc, pnew), pd)
            at_lo = at_lo & ~(alive & ~left)
            at_hi = at_hi & ~(alive & left)
        a, b = np.where(alive, a_new, a), np.where(alive, b_new, b)
        c, d = np.where(alive, c_new, c), np.where(alive, d_new, d)
        fc, fd = np.where(alive, fc_new, fc), np.where(alive, fd_new, fd)
        alive = alive & alive_now()
    return np.where(alive, f(0.5 * (a + b)), INF)


def refine_minimum(f, psi, values, candidates=3, half_width=None, iters=None, mirror=None, lip=None,
                   best=None):
    """From a sweep ``values`` (n, k) over ``psi`` (k,), refine the best ``candidates`` local minima of
    each row (periodic neighbours) by golden section over ± ``half_width`` (default one sample step;
    may be per row, (n, 1)) for ``iters`` steps; returns (ψ_min, f_min) per row. A refined value never
    replaces a lower sample. ``mirror`` (a column index; None: periodic): the sweep is the half ψ ≥ 0
    of a mirror-symmetric one (:func:`mirror_half`), whose neighbours beyond its ends are their mirror
    images: column ``mirror`` left of the first, the last itself right of the last. ``lip``: as
    :func:`golden_section` (f a gap called with ceilings); ``best``: as :func:`refine_candidates`."""
    step = psi[1] - psi[0] if half_width is None else half_width
    masked = local_minima(values, mirror)
    return refine_candidates(f, np.broadcast_to(psi, values.shape), masked, candidates, step, iters, lip,
                             best)


def local_minima(values, mirror=None):
    """``values`` (n, k) where a sample is a local minimum of its row (≤ both neighbours: periodic,
    or as :func:`refine_minimum`'s ``mirror``), +inf elsewhere."""
    if mirror is None:
        left = np.roll(values, 1, axis=1)
        right = np.roll(values, -1, axis=1)
    else:
        left = np.concatenate([values[:, mirror:mirror + 1], values[:, :-1]], axis=1)
        right = np.concatenate([values[:, 1:], values[:, -1:]], axis=1)
    return np.where((values <= left) & (values <= right), values, INF)


def refine_candidates(f, psi, masked, candidates, half_width, iters, lip=None, best=None):
    """The best ``candidates`` finite entries of each row of ``masked`` (n, c) (earlier column first on
    ties), at ψ ``psi`` (n, c), refined by golden section over ± ``half_width``; a refined value never
    replaces a lower sample. (ψ_min, f_min) per row. ``lip`` (n,) or None: :func:`golden_section`'s
    (f a gap called with ceilings). ``best`` (n,) or None (with ``lip``): a value each row's result
    need not go below to be of use (its group's bound, :func:`group_bounds`): a candidate whose
    search's bracket bound is not below best + PRUNE_MARGIN stops and keeps its sample
    (golden_section's ``best``).

    Every candidate is refined here. The kernels refine a metric's candidates in turn and stop a later
    one that cannot be the best (its bound over its bracket, sample − L · half width, or its search's
    bracket bound, golden_section's ``best``, not below the best result so far + PRUNE_MARGIN: its
    result would be at least that bound); the result is the one of refining every candidate, with
    the first of equal results chosen, as here."""
    n = masked.shape[0]
    kk = min(candidates, masked.shape[1])
    idx = np.argsort(masked, axis=1, kind="stable")[:, :kk]
    centre = np.take_along_axis(psi, idx, axis=1)
    sampled = np.take_along_axis(masked, idx, axis=1)
    x, fx = golden_section(f, centre - half_width, centre + half_width, iters=iters,
                           lip=None if lip is None else np.asarray(lip, dtype=float).reshape(-1, 1),
                           best=None if (best is None or lip is None)
                           else np.asarray(best, dtype=float).reshape(-1, 1))
    better = (fx <= sampled) & np.isfinite(sampled)
    x = np.where(better, x, centre)
    fx = np.where(better, fx, sampled)
    pick = np.argmin(fx, axis=1)
    return x[np.arange(n), pick], fx[np.arange(n), pick]


def group_runs(group):
    """The runs of equal consecutive entries of ``group`` (n,) (None: no groups): (run_first (r + 1,)
    int32, the first row of each run then n; run (n,) int32, each row's run); None for None or n = 0.
    The kernels' evaluate_group_kernel and evaluate_refine_kernel read them."""
    if group is None or np.size(group) == 0:
        return None
    group = np.asarray(group).reshape(-1)
    new_run = np.concatenate([[True], group[1:] != group[:-1]])
    run_first = np.append(np.flatnonzero(new_run), group.size).astype(np.int32)
    return run_first, (np.cumsum(new_run) - 1).astype(np.int32)


def group_bounds(values, group):
    """Each row's group bound (n,): the least of ``values`` (n,) over the run of consecutive rows of
    equal ``group`` (n,) that holds the row (:func:`group_runs`). A run is a group or a part of one
    (wave order may split a group), so its least is over rows of the row's group: wherever ``values``
    bounds each row's result from above, the bound is at least the group's least result."""
    values = np.asarray(values, dtype=float).reshape(-1)
    runs = group_runs(group)
    if runs is None:
        return values.copy()
    return np.minimum.reduceat(values, runs[0][:-1])[runs[1]]


def refine_gap(cl: "Clearance", psi, gap_s, deep, overlapping, candidates, iters, step, mirror=None,
               lip=None, bound=None):
    """refine_minimum of the swept gap ``gap_s`` (n, k) over ``psi`` (k,), samples ``step`` apart:
    (ψ_min, gap_min) per row.

    A design whose bodies never overlap has its exact gap at every sample: the local minima of the
    whole sweep are refined over ± one step. A design whose bodies overlap (``overlapping``) has the
    deepened gap only at the columns ``deep`` (every DEEP_STRIDE-th sample; the others understate
    the depth): its candidates are the local minima of that coarse sequence, neighbour to neighbour,
    refined over ± DEEP_STRIDE steps. (The fine sequence there is a comb, low at every deep sample,
    and its best three local minima were neighbouring deep samples of one valley, refined three
    times to one minimum; a coarse local minimum's bracket holds the bottom of its valley.) Where a
    sample between the deep ones is below all of them (an overlap too short for a deep sample to
    fall in it), the first such lowest sample is a candidate too, after the coarse ones on ties.
    On a half sweep (``mirror`` not None) the coarse sequence's first sample is its own left
    neighbour (the mirror image of the one before it is no deep sample for an even count; for an odd
    count the test is the same), its last its own right neighbour. A sweep with no deep sample (2 to
    5 samples) refines every row's fine sequence, overlapping rows over ± DEEP_STRIDE steps.
    ``lip`` (n,) [mm/rad] or None: the designs' ψ-Lipschitz bounds, with which each golden-section
    search starts its deepest-overlap searches from a ceiling (:func:`golden_section`; the same
    results).

    ``bound`` (n,) or None (with ``lip``): each row's group bound where the rows come in groups
    (reference.Options.group_size) of which only each group's least gap is of use: the least of the
    lowest swept gap of the group's rows (:func:`group_bounds`; each row's result is at most its
    lowest sample, so the group's least result is at most the bound). Every row's refinement then
    stops where it cannot go below it:
    a candidate whose search's bracket bound is not below bound + PRUNE_MARGIN keeps its sample
    (refine_candidates' ``best``). The row that holds its group's least result and every candidate
    that gives it are never stopped (their bracket bound is at most that result), so the group's
    least gap and the ψ of its first row holding it are those without groups; every other row's
    result is its own or a sample above the bound + PRUNE_MARGIN, so it stays above (or, after the
    first such row, at least) the group's least."""
    n = gap_s.shape[0]
    sub = lambda rows: None if lip is None else np.asarray(lip, dtype=float).reshape(-1)[rows]
    bound = None if lip is None else bound
    part = lambda rows: None if bound is None else bound[rows]
    if np.size(deep) == 0:
        width = np.where(overlapping, DEEP_STRIDE, 1)[:, None] * step
        return refine_minimum(_gap_of(cl, lip), psi, gap_s, candidates, width, iters, mirror, lip, bound)
    x = np.zeros(n)
    fx = np.full(n, INF)
    rows = np.flatnonzero(~overlapping)
    if rows.size:
        x[rows], fx[rows] = refine_minimum(_gap_of(cl.take(rows), lip), psi, gap_s[rows], candidates,
                                           step, iters, mirror, sub(rows), part(rows))
    rows = np.flatnonzero(overlapping)
    if rows.size:
        vals = gap_s[rows]
        coarse = vals[:, deep]
        masked = local_minima(coarse, None if mirror is None else 0)
        lowest = np.argmin(vals, axis=1)
        low = vals[np.arange(rows.size), lowest]
        extra = np.where(low < coarse.min(axis=1), low, INF)
        masked = np.concatenate([masked, extra[:, None]], axis=1)
        at = np.concatenate([np.broadcast_to(psi[deep], coarse.shape), psi[lowest][:, None]], axis=1)
        x[rows], fx[rows] = refine_candidates(_gap_of(cl.take(rows), lip), at, masked, candidates,
                                              DEEP_STRIDE * step, iters, sub(rows), part(rows))
    return x, fx


def _gap_of(cl: "Clearance", lip):
    """The gap of ``cl`` as refine_gap's golden sections call it: f(ψ), or f(ψ, ceiling) with ``lip``."""
    return cl.metric("gap") if lip is None else cl.gap


def mirror_half(samples: int) -> tuple[int, int]:
    """The half sweep ψ ≥ 0 of a mirror-symmetric cycle whose sweep has ``samples`` samples over
    [−P/2, P/2] (sample j the mirror image of sample samples − 1 − j): (index of its first sample,
    column of the half whose value the sample left of that first one has). Odd ``samples``: the first
    is ψ = 0 and its left neighbour mirrors column 1; even: the first is the first ψ > 0 and its left
    neighbour is its own mirror image (column 0). The half holds every value of the sweep."""
    return samples // 2, samples % 2


def golden_iterations(psi_step: float, tol: float) -> int:
    """Golden-section steps that shrink the widest refinement bracket (± DEEP_STRIDE samples) below
    ``tol``; one fixed count for every design, so results do not depend on how designs are batched."""
    width = 2 * DEEP_STRIDE * psi_step
    return max(1, int(math.ceil(math.log(width / tol) / math.log(1 / GOLDEN))))


def engaged_measure(values, psi, threshold, mirror=False):
    """Measure [rad] of the ψ in the sweep where the linear interpolant of ``values`` is below
    ``threshold`` (a number, or a column (n, 1) of one per design). ``mirror``: the sweep is the half
    ψ ≥ 0 (:func:`mirror_half`) of a mirror-symmetric one, whose measure is twice the half's, plus, for an even count, the interval across ψ = 0 (its
    ends are mirror images: both below or neither)."""
    g0, g1 = values[:, :-1], values[:, 1:]
    dpsi = np.diff(psi)
    below0, below1 = g0 < threshold, g1 < threshold
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):   # t is clipped to [0, 1]
        t = np.clip((threshold - g0) / (g1 - g0), 0.0, 1.0)
    frac = np.where(below0 & below1, 1.0, np.where(below0, t, np.where(below1, 1.0 - t, 0.0)))
    total = (frac * dpsi).sum(axis=1)
    if mirror:
        # the interval (−ψ₀, ψ₀) of an even count (ψ₀ = half a step; an odd count starts at ψ = 0, to
        # rounding)
        across = 2.0 * psi[0] if psi[0] > 1e-9 * abs(psi[-1]) else 0.0
        total = 2.0 * total + np.where(values[:, 0] < np.ravel(threshold), across, 0.0)
    return total


def wrap_angle_period(x, period, half):
    """ψ reduced into [−P/2, P/2)."""
    return (x + half) % period - half


# --------------------------------------------------------------------------- ψ-Lipschitz pruning (issue 20)

def interval_bounds(f, psi, lip):
    """Lower bound [mm] of an L-Lipschitz function (in ψ) over each interval between consecutive coarse
    samples, from its values there: (f_a + f_b − L (ψ_b − ψ_a))/2; ``f`` (n, c) at ``psi`` (c,),
    ``lip`` [mm/rad] (n,) (one per design) or (n, c − 1) (one per interval); returns (n, c − 1)."""
    lip = np.asarray(lip, dtype=float)
    lip = lip[:, None] if lip.ndim == 1 else lip
    return HALF_ * (f[:, :-1] + f[:, 1:] - lip * np.diff(psi))
