"""How many gap evaluations the gap's refinement needs (an experiment, not a figure of the table): on
COUNT interfering designs drawn (seed 2) from the 24 x 24 x 13 benchmark grid, the reference's
gap(ψ) (Clearance.gap, deepened) minimised over ± DEEP_STRIDE steps about the design's reported ψ of
min gap by

* golden section to 1e-6 rad (kernels.cycle.golden_section, what every backend runs: 24 evaluations);
* scipy's bounded Brent (``minimize_scalar(method="bounded", xatol=1e-6)``);
* a V-secant: after golden section's first two points, the step of whichever model fits the three
  points around the best one (two secant lines meeting at a kink, else a parabola), a golden step
  where neither falls inside, until the best point's neighbours are 2e-6 rad apart;

each against a tight local golden section (± 3e-5 rad about the reported ψ, to 1e-11 rad). Also the
kind of minimum: a kink where the one-sided slopes at ± 1e-5 rad differ by more than 10 %.
``--coarse``: each bracket centred instead on the deep sample (every DEEP_STRIDE-th ψ sample) nearest
the reported ψ, as the refinement's coarse candidates are (the minimum off the bracket's centre).

``--evaluate``: instead, reference.evaluate of COUNT random designs (tests/designs.py, seed 77,
engaged-teeth thresholds 5 and 20 µm) as it is, and again with every refinement search (kernels.cycle.
refine_candidates: every candidate of every metric) replaced by :func:`v_secant_batch`, the
V-secant vectorised as a kernel would run it (a five-point window, stopped where the best point's
neighbours are 2e-6 rad apart, at most 2 (iters + 2) evaluations); prints the evaluations per search
of each kind (golden section: iters + 2 each; only candidates that exist, as the kernels search
them) and how far the results moved. ``--grid`` (with ``--evaluate``): COUNT designs drawn (seed 2)
from the 24 x 24 x 13 benchmark grid instead.

    .venv/bin/python benchmarks/refine_search.py [COUNT] [--coarse | --evaluate [--grid]]
"""
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [HERE, os.path.join(HERE, "..")]

import numpy as np                                     # noqa: E402
from scipy.optimize import minimize_scalar             # noqa: E402

from kernels import reference as R                    # noqa: E402
from kernels.cycle import GOLDEN, golden_section      # noqa: E402
from kernels_speed import grid_design, subset         # noqa: E402

TOL = 1e-6


def v_secant(f, a, b, tol=TOL, cap=40):
    """(min value, evaluations) of the V-secant search of f over (a, b); the ends are evaluated (and
    counted) for the models but are no candidates (as golden section's)."""
    pts = {a: f(a), b: f(b)}
    for x in (b - GOLDEN * (b - a), a + GOLDEN * (b - a)):
        pts[x] = f(x)
    n = 2
    widths = []
    while n < cap:
        xs = sorted(pts)
        fs = [pts[x] for x in xs]
        m = int(np.argmin([v if x not in (a, b) else np.inf for x, v in zip(xs, fs)]))
        lo, hi = xs[max(m - 1, 0)], xs[min(m + 1, len(xs) - 1)]
        if hi - lo < 2 * tol:
            break

        def meet(i, j, k, l):
            s1 = (fs[j] - fs[i]) / (xs[j] - xs[i])
            s2 = (fs[l] - fs[k]) / (xs[l] - xs[k])
            return None if not s1 < 0 < s2 else (fs[k] - fs[i] + s1 * xs[i] - s2 * xs[k]) / (s1 - s2)
        cand = []
        if m >= 2 and m + 1 < len(xs):
            x = meet(m - 2, m - 1, m, m + 1)
            if x is not None and xs[m - 1] < x < xs[m]:
                cand.append(x)
        if m >= 1 and m + 2 < len(xs):
            x = meet(m - 1, m, m + 1, m + 2)
            if x is not None and xs[m] < x < xs[m + 1]:
                cand.append(x)
        if not cand and 0 < m < len(xs) - 1:
            x1, x2, x3 = xs[m - 1], xs[m], xs[m + 1]
            f1, f2, f3 = fs[m - 1], fs[m], fs[m + 1]
            den = (x2 - x1) * (f2 - f3) - (x2 - x3) * (f2 - f1)
            if den != 0:
                xp = x2 - 0.5 * ((x2 - x1) ** 2 * (f2 - f3) - (x2 - x3) ** 2 * (f2 - f1)) / den
                if lo < xp < hi:
                    cand.append(xp)
        x = None
        width = hi - lo
        shrunk = len(widths) < 2 or width < 0.5 * widths[-2]
        widths.append(width)
        if not shrunk:
            cand = []            # the bracket did not halve in two steps: a golden step instead
        if cand:
            xm = xs[m]
            x = cand[0]
            if abs(x - xm) < tol:
                x = xm + (tol if x >= xm else -tol)
            x = min(max(x, lo + tol / 2), hi - tol / 2)
        if x is None or x in pts:
            xm = xs[m]
            x = xm + (1 - GOLDEN) * (hi - xm) if hi - xm > xm - lo else xm - (1 - GOLDEN) * (xm - lo)
        pts[x] = f(x)
        n += 1
    return min(v for x, v in pts.items() if x not in (a, b)), n + 2


def v_secant_batch(f, lo, hi, tol, cap, lip=None):
    """:func:`v_secant` elementwise over arrays lo, hi (one shape), as a kernel would run it: a window
    of five points (the best interior one x2 and the two nearest on each side; the search reads no
    other point), f called f(x, ceiling) with the ceiling min_k f_k + L |x − x_k| + PRUNE_MARGIN over
    the window (``lip`` L; +inf without), −inf where the element's search has ended (its value not
    read). Returns (x2, f(x2), evaluations per element)."""
    shape = np.shape(lo)
    inf = np.full(shape, np.inf)
    nan = np.full(shape, np.nan)
    X = np.full(shape + (5,), np.nan)
    F = np.full(shape + (5,), np.inf)
    lipa = None if lip is None else np.broadcast_to(lip, shape)
    live = np.ones(shape, bool)

    def ceiling(x):
        if lipa is None:
            c = inf
        else:
            with np.errstate(invalid="ignore"):
                c = np.where(np.isnan(X), np.inf, F + lipa[..., None] * np.abs(x[..., None] - X)).min(-1)
            c = c + R.PRUNE_MARGIN
        return np.where(live, c, -np.inf)

    a, b = lo, hi
    c, d = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
    fc = f(c, np.where(live, np.inf, -np.inf))
    X[..., 2], F[..., 2] = c, fc
    fd = f(d, ceiling(d))
    X[..., 3], F[..., 3] = d, fd
    fa = f(a, ceiling(a))
    X[..., 1], F[..., 1] = a, fa
    fb = f(b, ceiling(b))
    left = (fc <= fd)[..., None]
    X = np.where(left, np.stack([nan, a, c, d, b], -1), np.stack([a, c, d, b, nan], -1))
    F = np.where(left, np.stack([inf, fa, fc, fd, fb], -1), np.stack([fa, fc, fd, fb, inf], -1))
    count = np.full(shape, 4)
    w1, w2 = inf.copy(), inf.copy()
    while True:
        x0, x1, x2, x3, x4 = (X[..., j] for j in range(5))
        f0, f1, f2, f3, f4 = (F[..., j] for j in range(5))
        width = x3 - x1
        live = (width >= 2 * tol) & (count < cap)
        if not live.any():
            break
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            s1, s2 = (f1 - f0) / (x1 - x0), (f3 - f2) / (x3 - x2)
            xl = (f2 - f0 + s1 * x0 - s2 * x2) / (s1 - s2)
            okl = ~np.isnan(x0) & (s1 < 0) & (s2 > 0) & (xl > x1) & (xl < x2)
            s1, s2 = (f2 - f1) / (x2 - x1), (f4 - f3) / (x4 - x3)
            xr = (f3 - f1 + s1 * x1 - s2 * x3) / (s1 - s2)
            okr = ~np.isnan(x4) & (s1 < 0) & (s2 > 0) & (xr > x2) & (xr < x3)
            den = (x2 - x1) * (f2 - f3) - (x2 - x3) * (f2 - f1)
            xp = x2 - 0.5 * ((x2 - x1) ** 2 * (f2 - f3) - (x2 - x3) ** 2 * (f2 - f1)) / den
            okp = (den != 0) & (xp > x1) & (xp < x3)
        model = (width < 0.5 * w2) & (okl | okr | okp)
        x = np.where(okl, xl, np.where(okr, xr, xp))
        x = np.where(np.abs(x - x2) < tol, np.where(x >= x2, x2 + tol, x2 - tol), x)
        x = np.minimum(np.maximum(x, x1 + tol / 2), x3 - tol / 2)
        model &= x != x2
        golden = np.where(x3 - x2 > x2 - x1, x2 + (1 - GOLDEN) * (x3 - x2), x2 - (1 - GOLDEN) * (x2 - x1))
        x = np.where(live, np.where(model, x, golden), x2)
        fx = f(x, ceiling(x))
        count += live
        w2, w1 = np.where(live, w1, w2), np.where(live, width, w1)
        lft = x < x2
        win = np.where(lft, fx <= f2, fx < f2)
        pick = lambda p, q, r, t: np.where((lft & win)[..., None], p, np.where(lft[..., None], q,
                                           np.where(win[..., None], r, t)))
        nx = pick(np.stack([x0, x1, x, x2, x3], -1), np.stack([x1, x, x2, x3, x4], -1),
                  np.stack([x1, x2, x, x3, x4], -1), np.stack([x0, x1, x2, x, x3], -1))
        nf = pick(np.stack([f0, f1, fx, f2, f3], -1), np.stack([f1, fx, f2, f3, f4], -1),
                  np.stack([f1, f2, fx, f3, f4], -1), np.stack([f0, f1, f2, fx, f3], -1))
        X, F = np.where(live[..., None], nx, X), np.where(live[..., None], nf, F)
    return X[..., 2], F[..., 2], count


def evaluate_mode(count):
    """--evaluate: reference.evaluate with golden section, then with v_secant_batch in every search."""
    import time
    from kernels import cycle as C
    sys.path.insert(0, os.path.join(HERE, "..", "tests"))
    from designs import random_designs
    from kernels import model as M
    if "--grid" in sys.argv:
        d = grid_design(24, 24, 13)
        ds = subset(d, np.random.default_rng(2).choice(d.x_flex.size, count, replace=False))
    else:
        ds = M.stack_designs([d for _, d in random_designs(77, count)])
    opts = R.Options(engaged_thresholds=(0.005, 0.02))
    t = time.perf_counter()
    old = R.evaluate(ds, opts)
    t_old = time.perf_counter() - t
    kinds = {}
    plain_hw = [np.inf]

    def refine_candidates(f, psi, masked, candidates, half_width, iters, lip=None, best=None):
        # ``best`` (a group's bound: reference.Options.group_size > 1) is not read: these designs
        # are not grouped, so cycle.refine_candidates gets None for it too
        n = masked.shape[0]
        kk = min(candidates, masked.shape[1])
        idx = np.argsort(masked, axis=1, kind="stable")[:, :kk]
        centre = np.take_along_axis(psi, idx, axis=1)
        sampled = np.take_along_axis(masked, idx, axis=1)
        g = (lambda x, c: f(x)) if lip is None else f
        x, fx, evals = v_secant_batch(g, centre - half_width, centre + half_width, opts.psi_tol,
                                      2 * (iters + 2),
                                      None if lip is None else np.asarray(lip, float).reshape(-1, 1))
        hw = float(np.max(half_width))
        if lip is None:
            kind, plain_hw[0] = "h_RG, h_GR", hw
        else:
            kind = "gap, overlapping" if hw > 2 * plain_hw[0] else "gap, bodies apart"
        it, evs = kinds.setdefault(kind, (iters, []))
        evs.append((evals, np.isfinite(sampled)))   # the kernels search no missing candidate
        better = (fx <= sampled) & np.isfinite(sampled)
        x, fx = np.where(better, x, centre), np.where(better, fx, sampled)
        best = np.argmin(fx, axis=1)
        return x[np.arange(n), best], fx[np.arange(n), best]

    C.refine_candidates = refine_candidates
    t = time.perf_counter()
    new = R.evaluate(ds, opts)
    t_new = time.perf_counter() - t
    print(f"{count} designs, {int((old['min_gap'] < 0).sum())} interfering; reference.evaluate "
          f"{t_old:.1f} s golden, {t_new:.1f} s V-secant (this machine, one process)")
    for name, (it, evs) in kinds.items():
        ev = np.concatenate([e[ok] for e, ok in evs])
        # a GPU warp: 32 consecutive designs of one rank run as long as the longest of them
        warps = [np.where(ok, e, 0)[j:j + 32, r].max() for e, ok in evs for r in range(e.shape[1])
                 for j in range(0, e.shape[0], 32) if ok[j:j + 32, r].any()]
        print(f"  {name:20s} {ev.size:6d} searches: golden {it + 2} evaluations each, V-secant mean "
              f"{ev.mean():.1f}, median {np.median(ev):.0f}, max {ev.max()}; the longest of 32 "
              f"consecutive designs (a GPU warp) {np.mean(warps):.1f} on average")
    for k in ("min_h_rg", "min_h_gr", "min_gap"):
        dv = (new[k] - old[k]) * 1e3
        print(f"  {k:9s} new − old [µm]: max {dv.max():+.1e}, min {dv.min():+.1e}, "
              f"|Δ| > 1e-4 µm on {int((np.abs(dv) > 1e-4).sum())}")
    for k in ("engaged_teeth", "feasible"):
        print(f"  {k}: {'equal' if np.array_equal(old[k], new[k]) else 'DIFFERENT'}")


def main():
    if "--evaluate" in sys.argv:
        args = [a for a in sys.argv[1:] if not a.startswith("--")]
        return evaluate_mode(int(args[0]) if args else 120)
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    count = int(args[0]) if args else 120
    coarse = "--coarse" in sys.argv
    d = grid_design(24, 24, 13)
    ds = subset(d, np.random.default_rng(2).choice(d.x_flex.size, count, replace=False))
    out = R.evaluate(ds)
    cl = R.Clearance(ds)
    grid = R.sweep_grid(R.M.cycle_period(ds), R.Options().psi_samples)
    step = float(grid[1] - grid[0])
    rows = []
    for i in np.flatnonzero(out["min_gap"] < 0):
        c = cl.take(np.array([i]))
        p = float(out["psi_gap"][i])
        f = lambda x: float(c.gap(np.array([[x]]))[0, 0])
        centre = p
        if coarse:
            col = int(np.argmin(np.abs(grid - p)))
            centre = float(grid[min(R.DEEP_STRIDE * round(col / R.DEEP_STRIDE), grid.size - 1)])
        lo, hi = centre - R.DEEP_STRIDE * step, centre + R.DEEP_STRIDE * step
        _, vg = golden_section(lambda x: c.gap(x), np.array([[lo]]), np.array([[hi]]), tol=TOL)
        br = minimize_scalar(f, bounds=(lo, hi), method="bounded", options=dict(xatol=TOL))
        vv, nv = v_secant(f, lo, hi)
        _, vt = golden_section(lambda x: c.gap(x), np.array([[p - 3e-5]]), np.array([[p + 3e-5]]), tol=1e-11)
        ref = min(float(vt[0, 0]), float(vg[0, 0]), br.fun, vv)
        h = 1e-5
        sl, sr = (f(p) - f(p - h)) / h, (f(p + h) - f(p)) / h
        kink = abs(sr - sl) > 0.1 * max(abs(sl), abs(sr)) and abs(sl) > 1e-4
        rows.append((float(vg[0, 0]) - ref, br.fun - ref, br.nfev, vv - ref, nv, kink))
    r = np.array(rows)
    print(f"{len(r)} interfering designs of {count}; minima with a kink {int(r[:, 5].sum())}, smooth {int((1 - r[:, 5]).sum())}")
    golden_n = 2 + R.golden_iterations(step, TOL)
    for name, e, n in (("golden section", r[:, 0], np.full(len(r), golden_n)), ("bounded Brent", r[:, 1], r[:, 2]),
                       ("V-secant", r[:, 3], r[:, 4])):
        um = e * 1e3
        print(f"{name:15s} evaluations mean {n.mean():5.1f} max {int(n.max()):3d}   error [µm] median {np.median(um):.1e}"
              f"  max {um.max():.1e}  above 1e-4 µm: {int((um > 1e-4).sum())}")


if __name__ == "__main__":
    main()
