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

    .venv/bin/python benchmarks/refine_search.py [COUNT] [--coarse]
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


def main():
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
