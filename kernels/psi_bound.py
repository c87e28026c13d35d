"""A ψ-Lipschitz bound of the clearances (issue 20): L [mm/rad] with |h(ψ₁) − h(ψ₂)| ≤ L |ψ₁ − ψ₂| for
h = h_RG, h_GR and gap of each design, valid over the whole sweep (any ψ, any ψ_centre offset).

Derivation (MODEL.md §2, §3).

1. Every clearance is a signed distance to a fixed rigid body, so it is 1-Lipschitz in the position of
   the point it is measured from: |sd(a) − sd(b)| ≤ |a − b|. A minimum over a ψ-independent set of
   such functions has the largest of their Lipschitz constants.
   * h_RG and the first half of gap: sd_circ (circular spline, fixed) of a point p of flexspline tooth 0
     given in its tooth frame; in the circular spline frame it is P(ψ) = R(ψ_t) p + O, moving at
     |P′| = |O′ + ψ_t′ J R(ψ_t) p| ≤ |O′| + |ψ_t′| |p|.
   * h_GR and the second half of gap: sd_flex (flexspline tooth 0 and its rim, fixed in its own frame) of
     a circular spline point q, which in the tooth frame is Q(ψ) = R(−ψ_t)(q − O), moving at
     |Q′| = |−R(−ψ_t) O′ − ψ_t′ J R(−ψ_t)(q − O)| ≤ |O′| + |ψ_t′| |q − O|.
   So L = max_ψ (|O′(ψ)| + D |ψ_t′(ψ)|) with D ≥ every |p| and every |q − O| the metrics use:
   * flexspline points (tip corners; outline out to ± half a pitch: flanks, tip land, root arcs) at
     gear-frame polar (r, φ), r ∈ [r_fR, r_aR], |φ| ≤ π/Z_R; in the tooth frame (origin on the neutral
     curve, gear centre at (0, −r_m)) |p|² = (r − r_m)² + 4 r r_m sin²(φ/2), convex in r: its largest
     value is at r = r_fR or r_aR with |φ| = π/Z_R (R_flex below);
   * circular spline points (tip corners around spaces −1, 0, +1; outline out to ± 1.5 pitches) at
     polar (r, α), r ∈ [r_aG, r_fG], |α| ≤ 1.5 p_G, against O at polar (ρ, θ):
     |q − O|² = (r − ρ)² + 4 r ρ sin²((α − θ)/2) ≤ max(r_fG − ρ_lo, ρ_hi − r_aG)²
     + 4 r_fG ρ_hi sin²(min(π, 1.5 p_G + θ_max)/2), with ρ ∈ [ρ_lo, ρ_hi] and |θ| ≤ θ_max over the
     sweep (Φ′ (|ψ_centre| + P/2) + the largest tilt + |cs_turn| + the shift's angle) (R_circ below).
   D = max(R_flex, R_circ). The constant engagement offsets (cs_turn, cs_shift: a rigid motion
   constant in ψ applied to the placement; ψ_centre: a shift of ψ) and scale_flex (a constant factor
   in the radii and w, already in the geometry and the wave terms) leave O′ and ψ_t′ unchanged.

2. O′ and ψ_t′ (Φ′ = (Z_G − Z_R)/Z_G):
   * exact kinematics (§2.1): ρ = r_m + R(ψ), θ = Φ + T(ψ), ψ_t = Φ + N(ψ) with the Fourier series of
     kernels.kinematics (frequencies ω_j = orders[j]): |O′|² = R′² + ρ² (Φ′ + T′)², ψ_t′ = Φ′ + N′.
   * first-order kinematics (§2.2): O is the point (r_m + w, v) (radial, tangential) of the frame
     turned by Φ, so in that frame O′ = (w′ − Φ′ v, Φ′ (r_m + w) − w) (v′ = −w); ψ_t′ = Φ′ + μ′ with
     μ = −atan u, u = (w′ − v)/r_m, μ′ = −u′/(1 + u²), u′ = (w″ + w)/r_m.

3. The maximum over ψ of F(ψ) = |O′| + D |ψ_t′| is taken on a dense periodic
   grid of G points over one period 2π/step (exact) or 2π (first order, integer orders), spacing h,
   and made rigorous by adding h/2 times a Lipschitz constant of the function (one with constant Λ
   on a periodic grid of spacing h exceeds its grid maximum by at most Λ h / 2). The constants are
   bounded term by term with |Σ a_k cos kψ + b_k sin kψ|^{(j)} ≤ Σ k^j √(a_k² + b_k²):
   * exact: |d|O′|/dψ| ≤ |(ρ″, (ρθ′)′)| ≤ |R″| + |R′| |θ′| + ρ |T″|; |d|ψ_t′|/dψ| ≤ |N″|;
   * first order: |d|O′|/dψ| ≤ |A′| + |B′| with A′ = w″ + Φ′ w, B′ = (Φ′ − 1) w′;
     |μ″| ≤ |u″| + u′² (u″ = (w‴ + w′)/r_m; 2|u|/(1 + u²) ≤ 1).
   With G = 2048 the added term is below 1 % of L on random designs (0.3 % exact, 0.6 % first order;
   :func:`motion_grid` takes 1024 for a batch of more than 256 motions, such as a GPU's block of a
   Monte Carlo batch: about 0.5 % exact, 1.3 % first order):
   the bound is the dense maximum to that, not a term-by-term sum of the series (which is looser,
   ≈ √(8/5) at w0 = m, because R′ and ρθ′ peak at different ψ).
   :func:`interval_lipschitz` gives a bound per interval of a sweep (F at its ends plus Λ); it is
   only a few per cent below L on most intervals (F varies little over a cycle), so the pruned
   sweeps of every backend use the one L per design. The speeds |O′|, |ψ_t′| depend on the motion
   alone (r_m, Φ′ and the wave generator): they are computed once per distinct motion of a batch, and
   max F, convex in D, is interpolated between NODES values of D where several designs share one.

Measured (tests/test_psi_bound.py, 20 001 ψ over the cycle): the largest |Δh|/Δψ of the three
metrics is 0.36 to 0.81 of L per design (typically 0.6); the factor left is the angle between the
point's velocity and the distance gradient (and D |ψ_t′| taken at its largest).

The bound is for the exact functions; computed values differ from them by rounding (~1e-13 mm) and,
for an overlapping gap, by the golden-section search of the deepest point: kernels.cycle.PRUNE_MARGIN
(1e-4 mm) covers both where the bound is used to skip samples (reference._evaluate_chunk, prune).
"""
from __future__ import annotations

import math

import numpy as np

from . import model as M

GRID = 2048      # dense grid points per period for the maximum of F ...
GRID_POINTS = 1 << 19    # ... halved (to GRID_LEAST at least) while the motions times it are above this
GRID_LEAST = 1024
BLAS_PRODUCT = 1 << 23   # multiply-adds above which _speeds' shared series go through BLAS


def _amp(a, b):
    return np.hypot(a, b)


def _flex_radius(cl):
    """R_flex (n,) [mm]: the largest distance from the tooth frame origin O to a flexspline point the
    metrics use (the module docstring, 1.)."""
    g = cl.g
    r_m = cl.r_m[:, 0]
    hp = g.hp_r[:, 0]
    return np.sqrt(np.maximum(
        (g.r_fr[:, 0] - r_m) ** 2 + 4 * g.r_fr[:, 0] * r_m * np.sin(hp / 2) ** 2,
        (g.r_ar[:, 0] - r_m) ** 2 + 4 * g.r_ar[:, 0] * r_m * np.sin(hp / 2) ** 2))


def _dist_bounds(cl, rho_lo, rho_hi, theta_max):
    """D (n,) [mm]: the largest distance from the tooth frame origin O to a point the metrics use."""
    g = cl.g
    r_flex = _flex_radius(cl)
    r_ag, r_fg, p = g.r_ag[:, 0], g.r_fg[:, 0], g.pitch_g[:, 0]
    dr = np.maximum(np.abs(r_fg - rho_lo), np.abs(rho_hi - r_ag))
    ang = np.minimum(math.pi, 1.5 * p + theta_max)
    r_circ = np.sqrt(dr * dr + 4 * r_fg * rho_hi * np.sin(ang / 2) ** 2)
    return np.maximum(r_flex, r_circ)


def _shared_speeds(kin, om, x, n, r_m, dp):
    """_speeds of exact kinematics at points ``x`` (c,) shared by every design: the four series
    (ρ, ρ′, θ′ and the normal's angle′, each Σ a cos ωψ + b sin ωψ or its derivative) in one product
    of the (4n, 2t) coefficients with the (2t, c) table of cos ωx, sin ωx (by einsum where each of
    the four is small: OpenBLAS's own threads inside the host threads of psi_bounds oversubscribe
    the cores; by BLAS where there are many motions), then the speeds in place."""
    arg = np.outer(om, x)
    table = np.concatenate([np.cos(arg), np.sin(arg)])                         # (2t, c)
    coef = np.concatenate([np.hstack([kin.r_cos, kin.r_sin]),                  # ρ − r_m
                           np.hstack([kin.r_sin * om, -kin.r_cos * om]),       # ρ′
                           np.hstack([kin.t_sin * om, -kin.t_cos * om]),       # θ′ − dp
                           np.hstack([kin.n_sin * om, -kin.n_cos * om])])      # the normal's angle′ − dp
    if coef.size * table.shape[1] > 8 * BLAS_PRODUCT:
        v = coef @ table
    else:
        v = np.einsum("nt,tc->nc", coef, table)
    rho, d_r, th1, n1 = v[:n], v[n:2 * n], v[2 * n:3 * n], v[3 * n:]
    rho += r_m
    th1 += dp
    rho *= th1
    rho *= rho
    d_r *= d_r
    rho += d_r
    np.sqrt(rho, out=rho)
    n1 += dp
    np.abs(n1, out=n1)
    return rho, n1


def _speeds(cl, x):
    """(|O′|, |ψ_t′|) (n, c) of the designs of ``cl`` at the placement arguments ``x`` [rad] (ψ +
    ψ_centre): (n, c), or (c,) the same points for every design."""
    g = cl.g
    n = cl.n
    r_m = cl.r_m
    dp = (g.z_g - g.z_r) / g.z_g
    x = np.asarray(x, dtype=float)
    shared = x.ndim == 1                    # the same points for every design: (t, c) trig tables
    if not shared:
        x = np.broadcast_to(x, (n, x.shape[-1]))
    if cl.kin is not None:
        kin = cl.kin
        om = np.asarray(kin.orders, dtype=float)
        if shared:
            return _shared_speeds(kin, om, x, n, r_m, dp)
        c, s = np.cos(om[:, None] * x[:, None, :]), np.sin(om[:, None] * x[:, None, :])  # (n, t, c)
        mul = lambda a, t: np.einsum("nt,ntc->nc", a, t)

        def deriv(a, b, j):
            # j-th derivative of Σ a cos ωψ + b sin ωψ at the points
            ca, sb = a * om ** j, b * om ** j
            if j % 2 == 0:
                v = mul(ca, c) + mul(sb, s)
            else:
                v = mul(sb, c) - mul(ca, s)
            return v if j % 4 < 2 else -v

        rho = r_m + deriv(kin.r_cos, kin.r_sin, 0)
        d_r = deriv(kin.r_cos, kin.r_sin, 1)
        th1 = dp + deriv(kin.t_cos, kin.t_sin, 1)
        return np.sqrt(d_r ** 2 + (rho * th1) ** 2), np.abs(dp + deriv(kin.n_cos, kin.n_sin, 1))
    if shared:
        x = x[None, :]
    w = [np.zeros((n, x.shape[-1])) for _ in range(3)]                # w, w′, w″
    v = np.zeros((n, x.shape[-1]))
    for k, a, b in cl.terms:
        a = np.broadcast_to(a, (n, 1))
        b = np.broadcast_to(b, (n, 1))
        ck, sk = np.cos(k * x), np.sin(k * x)
        w[0] = w[0] + a * ck + b * sk
        w[1] = w[1] + k * (b * ck - a * sk)
        w[2] = w[2] - k * k * (a * ck + b * sk)
        v = v - (a * sk + b * (1.0 - ck)) / k
    o1 = np.hypot(w[1] - dp * v, dp * (r_m + w[0]) - w[0])
    u = (w[1] - v) / r_m
    du = (w[2] + w[0]) / r_m
    return o1, np.abs(dp - du / (1.0 + u * u))


def _motion_key(cl):
    """(n,) labels of the designs of ``cl`` whose placement moves alike (the same r_m, Φ′ and wave
    generator series or harmonics): |O′| and |ψ_t′| are computed once per label."""
    g = cl.g
    cols = [cl.r_m, (g.z_g - g.z_r) / g.z_g]
    if cl.wg is not None:
        cols.append(cl.wg[:, None])            # its distinct wave generator (the same series)
    else:
        cols += [np.broadcast_to(a, (cl.n, 1)) for _, a, _ in cl.terms]
        cols += [np.broadcast_to(b, (cl.n, 1)) for _, _, b in cl.terms]
    key = np.concatenate([np.broadcast_to(c, (cl.n, np.shape(c)[-1])) for c in cols], axis=1)
    return M.unique_rows(key)


def _amplitudes(cl, period):
    """Per design (n,): ρ_lo, ρ_hi, θ_max of the tooth frame origin over the sweep, and the Lipschitz
    constants Λ_O of |O′| and Λ_t of |ψ_t′| (term by term, the module docstring, 3.)."""
    g = cl.g
    n = cl.n
    r_m = cl.r_m[:, 0]
    dphi = ((g.z_g - g.z_r) / g.z_g)[:, 0]
    psi_c = np.abs(g.psi_c[:, 0])
    shift = np.hypot(g.sx[:, 0], g.sy[:, 0])
    if cl.wg is not None:
        # the series' amplitudes once per distinct wave generator (row by row: the same numbers)
        wgs, inv = np.unique(cl.wg, return_inverse=True)
        kin = cl.kin_unique.take(wgs)
        om = np.asarray(kin.orders, dtype=float)
        amp = lambda a, b, j: (_amp(a, b) * om ** j).sum(axis=1)[inv]
        rc, rs, tc, ts, nc, ns = kin.r_cos, kin.r_sin, kin.t_cos, kin.t_sin, kin.n_cos, kin.n_sin
        r_amp0 = _amp(rc[:, 1:], rs[:, 1:]).sum(axis=1)[inv]
        rc0 = rc[inv, 0]
        rho_lo = r_m + rc0 - r_amp0 - shift
        rho_hi = r_m + rc0 + r_amp0 + shift
        tilt_max = amp(tc, ts, 0)
        rho_max = r_m + amp(rc, rs, 0)
        lip_o = amp(rc, rs, 2) + amp(rc, rs, 1) * (dphi + amp(tc, ts, 1)) + rho_max * amp(tc, ts, 2)
        lip_t = amp(nc, ns, 2)
    else:
        wa = [np.zeros(n) for _ in range(4)]                            # Σ k^j √(a² + b²)
        v_max = np.zeros(n)
        for k, a, b in cl.terms:
            a = np.broadcast_to(a[:, 0], (n,))
            b = np.broadcast_to(b[:, 0], (n,))
            for j in range(4):
                wa[j] = wa[j] + float(k) ** j * _amp(a, b)
            v_max = v_max + (np.abs(a) + 2 * np.abs(b)) / k
        rho_lo = r_m - wa[0] - shift
        rho_hi = np.hypot(r_m + wa[0], v_max) + shift
        tilt_max = np.arctan(v_max / np.maximum(r_m - wa[0], 1e-300))
        lip_o = wa[2] + dphi * wa[0] + np.abs(dphi - 1.0) * wa[1]
        lip_t = (wa[3] + wa[1]) / r_m + ((wa[2] + wa[0]) / r_m) ** 2
    theta_max = (dphi * (psi_c + period / 2) + tilt_max + np.abs(g.turn[:, 0])
                 + 0.5 * math.pi * shift / np.maximum(rho_lo, 1e-300))
    return rho_lo, rho_hi, theta_max, lip_o, lip_t


NODES = 33       # values of D at which max_ψ F is computed for a motion shared by several designs


def _max_speed(o1, pt1, label, dist):
    """(n,): an upper bound of max over the grid of F = |O′| + D |ψ_t′| for each design, from the
    speeds (u, G) of its motion ``label`` and its D ``dist``. max_g (o1_g + D pt1_g) is convex in D
    (a maximum of lines), so between nodes its chord bounds it from above: a motion shared by more
    than EXACT_SHARED designs gets it at NODES values of D over their range (np.linspace),
    interpolated (np.interp). The maximum at the nodes runs over the
    lines that can be the largest somewhere in the motion's range of D (:func:`_envelope_lines`: the
    same maximum), a few where the range is narrow. A motion of at most EXACT_SHARED designs (a
    Monte Carlo batch's gear, one design a lobe: kernels.pipeline.worst_places) gets each exactly."""
    u = o1.shape[0]
    counts = np.bincount(label, minlength=u)
    out = np.empty(dist.shape)
    few = np.flatnonzero(counts[label] <= EXACT_SHARED)
    chunk = max(1, MAX_SPEED_ELEMENTS // o1.shape[1])
    for j in range(0, few.size, chunk):
        q = few[j:j + chunk]
        out[q] = (o1[label[q]] + dist[q, None] * pt1[label[q]]).max(axis=1)
    many = counts[label] > EXACT_SHARED
    if not many.any():
        return out
    lab, d = label[many], dist[many]
    lo = np.full(u, np.inf)
    hi = np.full(u, -np.inf)
    np.minimum.at(lo, lab, d)
    np.maximum.at(hi, lab, d)
    shared = np.flatnonzero(counts > EXACT_SHARED)
    nodes = np.linspace(lo[shared], hi[shared], NODES, axis=1)              # (c, NODES)
    o_k, p_k = _envelope_lines(o1[shared], pt1[shared], lo[shared], hi[shared])
    f = np.empty(nodes.shape)
    chunk = max(1, MAX_SPEED_ELEMENTS // (NODES * o_k.shape[1]))
    for j in range(0, shared.size, chunk):
        q = slice(j, j + chunk)
        f[q] = (o_k[q, None, :] + nodes[q, :, None] * p_k[q, None, :]).max(axis=2)
    row = np.empty(u, dtype=np.int64)
    row[shared] = np.arange(shared.size)
    # np.interp per motion, its designs taken together by one stable sort
    order = np.argsort(lab, kind="stable")
    vals = np.empty(lab.size)
    for rows in np.split(order, np.flatnonzero(np.diff(lab[order])) + 1):
        q = row[lab[rows[0]]]
        vals[rows] = np.interp(d[rows], nodes[q], f[q])
    out[many] = vals
    return out


EXACT_SHARED = 8     # a motion of at most this many designs gets max F of each exactly (cheaper than NODES)
MAX_SPEED_ELEMENTS = 1 << 16     # values of o1 + D pt1 formed at once in _max_speed (they stay in cache)


def _envelope_lines(o1, pt1, lo, hi):
    """(o1, pt1) (c, K) of the lines g (value o1_g + D pt1_g; (c, G) per motion) that can be the largest
    at some D ∈ [lo, hi] (c,), K ≤ G. Line g can be the largest at D only if it is there at least the
    line g_lo largest at lo and the line g_hi largest at hi; a line gains on another over the range at
    most (hi − lo) times their difference in slope, so it is kept where
    g(lo) + (hi − lo)(pt1_g − pt1_{g_lo}) ≥ F(lo) and g(hi) + (hi − lo)(pt1_{g_hi} − pt1_g) ≥ F(hi),
    with a slack of 1e-9 F for rounding; every motion keeps its K largest at lo by that test's
    order (kept ones first), K the most any motion needs (the others' extra lines change no
    maximum)."""
    at_lo = o1 + lo[:, None] * pt1
    at_hi = o1 + hi[:, None] * pt1
    rows = np.arange(o1.shape[0])
    g_lo, g_hi = at_lo.argmax(axis=1), at_hi.argmax(axis=1)
    f_lo, f_hi = at_lo[rows, g_lo], at_hi[rows, g_hi]
    span = (hi - lo)[:, None]
    keep = ((at_lo + span * (pt1 - pt1[rows, g_lo][:, None]) >= (f_lo - 1e-9 * np.abs(f_lo))[:, None])
            & (at_hi + span * (pt1[rows, g_hi][:, None] - pt1) >= (f_hi - 1e-9 * np.abs(f_hi))[:, None]))
    k = int(keep.sum(axis=1).max())
    if k >= o1.shape[1]:
        return o1, pt1
    idx = np.argpartition(~keep, k - 1, axis=1)[:, :k]
    return np.take_along_axis(o1, idx, axis=1), np.take_along_axis(pt1, idx, axis=1)


def motion_grid(motions: int) -> int:
    """The grid points per period for ``motions`` distinct motions: GRID, halved while motions × grid
    is above GRID_POINTS, down to GRID_LEAST: more than 256 motions (a GPU's block of a Monte Carlo
    batch, one motion a gear) get 1024 points, the rigour term then ≈ 0.5 % of L instead of ≈ 0.2 %
    (exact kinematics), the speeds 2 to 4 times faster."""
    grid = GRID
    while grid > GRID_LEAST and motions * grid > GRID_POINTS:
        grid //= 2
    return grid


def lipschitz_of(cl, period=None, grid=None, parts=False, at=None):
    """psi_lipschitz for a kernels.reference.Clearance ``cl`` (n designs): (n,) [mm/rad],
    L = max F + (Λ_O + D Λ_t) h/2 with F = |O′| + D |ψ_t′| on a periodic grid of ``grid`` points (None:
    :func:`motion_grid` of the batch's motions; spacing
    h), the speeds computed once per distinct motion of the batch (a grid over the profile shifts has
    one per wave generator; :func:`_max_speed`). ``period``: the sweep's ψ span [rad] (default cl.period).
    ``parts``: also return a dict of the pieces (max |O′|, max |ψ_t′|, D, the rigour term). ``at``
    (n, c) [rad, sweep ψ]: instead return (F, Λ): the speed bound F = |O′| + D |ψ_t′| at those ψ (n, c)
    and a Lipschitz constant Λ (n,) of F, for a local bound (:func:`interval_lipschitz`)."""
    g = cl.g
    period = cl.period if period is None else float(period)
    rho_lo, rho_hi, theta_max, lip_o, lip_t = _amplitudes(cl, period)
    dist = _dist_bounds(cl, rho_lo, rho_hi, theta_max)
    if at is not None:
        o1, pt1 = _speeds(cl, np.asarray(at, dtype=float) + g.psi_c)
        return o1 + dist[:, None] * pt1, lip_o + dist * lip_t
    span = 2 * math.pi / cl.kin_unique.step if cl.wg is not None else 2 * math.pi
    first, label = _motion_key(cl)
    x = np.linspace(0.0, span, motion_grid(first.size) if grid is None else int(grid), endpoint=False)
    h = x[1] - x[0]
    o1, pt1 = _speeds(cl.take(first), x)                   # (u, G): once per distinct motion
    top = _max_speed(o1, pt1, label, dist)
    extra = 0.5 * h * (lip_o + dist * lip_t)
    L = top + extra
    o1, pt1 = o1.max(axis=1)[label], pt1.max(axis=1)[label]
    if parts:
        return L, dict(o1=o1, pt1=pt1, dist=dist, extra=extra)
    return L


def interval_lipschitz(cl, psi, period=None):
    """(n, c − 1) [mm/rad]: a Lipschitz constant of every clearance over each interval [ψ_a, ψ_b]
    between consecutive sweep points ``psi`` (c,) [rad]: F = |O′| + D |ψ_t′| (the speed bound of the
    module docstring) is Λ-Lipschitz, so on the interval F ≤ min(F_a + Λ (ψ − ψ_a), F_b + Λ (ψ_b − ψ))
    ≤ (F_a + F_b + Λ (ψ_b − ψ_a))/2. Never above lipschitz_of's global L by more than Λ Δψ / 2, and
    far below it away from the ψ of the fastest motion."""
    psi = np.asarray(psi, dtype=float)
    f, lam = lipschitz_of(cl, period, at=np.broadcast_to(psi, (cl.n, psi.size)))
    return 0.5 * (f[:, :-1] + f[:, 1:] + lam[:, None] * np.diff(psi))


def point_radius(cl, period=None):
    """(n,) [mm]: an upper bound of the distance from the circular spline's centre, at any ψ, of every
    point the metrics use in the circular spline frame: a flexspline point lies within R_flex of the
    tooth frame origin O, which is at most ρ_hi from the centre (:func:`_amplitudes`, over every ψ);
    a circular spline point is at a radius of at most r_fG. (kernels.teeth bounds by it how far a
    rigid motion of the circular spline moves these points.)"""
    _, rho_hi, _, _, _ = _amplitudes(cl, cl.period if period is None else float(period))
    return np.maximum(rho_hi + _flex_radius(cl), cl.g.r_fg[:, 0])
