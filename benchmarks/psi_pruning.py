"""ψ-Lipschitz pruning of the reference sweep (issue 20): reference.evaluate with Options(prune=False)
against prune=True on random designs (tests/designs.py), psi_samples 721 (the reference setting).

Prints, per model and in total: max |Δ| [mm] of min_h_rg, min_h_gr, min_gap and how many designs
differ, whether engaged_teeth and feasible are identical, the fraction of fine ψ samples skipped per
metric (of the swept columns, coarse ones excluded, and of all swept columns), and the time ratio
(pruned / full; wall clock, one process, the same designs), of evaluate and of the sweep phase alone.

    .venv/bin/python benchmarks/psi_pruning.py [--count 10000] [--grid-count 2000] [--seed 5]
        [--backend numpy|warp:cpu|opencl] [--precision float64]

The designs: ``--count`` random ones (tests/designs.py; 60 % exact cosine, 20 % ellipse, 20 %
first-order) and ``--grid-count`` drawn from the benchmark grid of kernels_speed.py. ``--backend``
compares that backend's evaluate pruned against full (the skip fractions and the sweep phase are
the reference's, whatever the backend).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.dirname(__file__))

from designs import random_designs  # noqa: E402
from kernels import model as M, reference as R  # noqa: E402

MODELS = (("exact", "cosine", 0.6), ("exact", "ellipse", 0.2), ("first-order", "cosine", 0.2))


def swept_columns(batch, samples):
    """Swept and coarse columns per design (half sweep for mirror-symmetric cycles)."""
    cl = R.Clearance(batch)
    first, _ = R.mirror_half(samples)
    out = []
    for half in cl.symmetric:
        cols = np.arange(first if half else 0, samples)
        out.append((cols.size, int(np.count_nonzero(cols % R.DEEP_STRIDE == 0))))
    return np.array(out)


def sweep_only(batch, samples, thresholds=(0.005,), chunk=180):
    """Seconds of the sweep phase alone (Clearance.sweep over the swept columns and Clearance.deepen of
    the deep ones, against reference.pruned_sweep, which does both), in chunks of ``chunk`` designs of one half/whole kind."""
    whole = R.Clearance(batch)
    psi = R.sweep_grid(whole.period, samples)
    first, _ = R.mirror_half(samples)
    t_full = t_prune = 0.0
    counts = {m: 0 for m in R.METRICS}
    for half in (True, False):
        rows = np.flatnonzero(whole.symmetric == half)
        cols = np.arange(first if half else 0, samples)
        for start in range(0, rows.size, chunk):
            cl = whole.take(rows[start:start + chunk])
            t = time.perf_counter()
            grid = np.broadcast_to(psi[cols], (cl.n, cols.size))
            gap_c = cl.sweep(grid)[2]
            deep = np.flatnonzero(cols % R.DEEP_STRIDE == 0)
            cl.deepen(grid[:, deep], gap_c[:, deep])
            t_full += time.perf_counter() - t
            t = time.perf_counter()
            skipped = R.pruned_sweep(cl, psi[cols], cols, thresholds)[4]
            t_prune += time.perf_counter() - t
            for m in R.METRICS:
                counts[m] += int(skipped[m].sum())
    return t_full, t_prune, counts


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--samples", type=int, default=721)
    ap.add_argument("--grid-count", type=int, default=2000,
                    help="designs drawn from the 201 x 201 x 13 benchmark grid (half of them interfere)")
    ap.add_argument("--backend", default="numpy",
                    help="the backend whose evaluate is compared, pruned against full (numpy: the reference)")
    ap.add_argument("--precision", default="float64")
    a = ap.parse_args()
    from kernels.backends import get_backend
    be = get_backend(a.backend, a.precision)
    tot = dict(n=0, t_full=0.0, t_prune=0.0, swept=0, fine=0)
    skip = {m: 0 for m in R.METRICS}
    worst = {m: 0.0 for m in R.METRICS}
    ndiff = {m: 0 for m in R.METRICS}
    same_eng = same_feas = True
    for kin, cam, share in MODELS + (("grid", "cosine", None),):
        if kin == "grid":
            from kernels_speed import grid_design, subset
            n = a.grid_count
            pick = np.random.default_rng(a.seed).choice(201 * 201 * 13, n, replace=False)
            batch = subset(grid_design(201, 201, 13), np.sort(pick))
        else:
            n = int(round(a.count * share))
            batch = M.stack_designs([d for _, d in random_designs(a.seed, n, kinematics=kin, cam=cam)])
        if n == 0:
            continue
        opts = R.Options(psi_samples=a.samples, prune=False)
        t = time.perf_counter()
        full = be.evaluate(batch, opts)
        getattr(be, "synchronize", lambda: None)()
        t_full = time.perf_counter() - t
        t = time.perf_counter()
        pr = be.evaluate(batch, R.Options(psi_samples=a.samples, prune=True))
        getattr(be, "synchronize", lambda: None)()
        t_prune = time.perf_counter() - t
        sf, sp, counts = sweep_only(batch, a.samples)
        print(f"  sweep phase alone: full {sf:.1f} s, pruned {sp:.1f} s, ratio {sp / sf:.3f}")
        tot["s_full"] = tot.get("s_full", 0.0) + sf
        tot["s_prune"] = tot.get("s_prune", 0.0) + sp
        cols = swept_columns(batch, a.samples)
        swept, fine = cols[:, 0].sum(), (cols[:, 0] - cols[:, 1]).sum()
        print(f"{kin}/{cam}: {n} designs, full {t_full:.1f} s, pruned {t_prune:.1f} s, "
              f"ratio {t_prune / t_full:.3f}")
        for m in R.METRICS:
            d = np.abs(full[f"min_{m}"] - pr[f"min_{m}"])
            worst[m] = max(worst[m], float(d.max()))
            ndiff[m] += int((d > 0).sum())
            skip[m] += counts[m]
            print(f"  min_{m}: max |Δ| {d.max():.3e} mm, {(d > 0).sum()} differ; "
                  f"skipped {counts[m] / fine:.3f} of fine, "
                  f"{counts[m] / swept:.3f} of swept samples")
        eng = np.array_equal(full["engaged_teeth"], pr["engaged_teeth"])
        feas = np.array_equal(full["feasible"], pr["feasible"])
        other = [k for k in full if not np.array_equal(full[k], pr[k])]
        print(f"  engaged_teeth identical {eng}, feasible identical {feas}, keys that differ {other}")
        same_eng &= eng
        same_feas &= feas
        tot["n"] += n
        tot["t_full"] += t_full
        tot["t_prune"] += t_prune
        tot["swept"] += swept
        tot["fine"] += fine
    print(f"TOTAL {tot['n']} designs: time full {tot['t_full']:.1f} s, pruned {tot['t_prune']:.1f} s, "
          f"ratio {tot['t_prune'] / tot['t_full']:.3f}")
    print(f"  sweep phase alone: full {tot['s_full']:.1f} s, pruned {tot['s_prune']:.1f} s, "
          f"ratio {tot['s_prune'] / tot['s_full']:.3f}")
    for m in R.METRICS:
        print(f"  min_{m}: max |Δ| {worst[m]:.3e} mm, {ndiff[m]} differ; skipped "
              f"{skip[m] / tot['fine']:.3f} of fine, {skip[m] / tot['swept']:.3f} of swept samples")
    print(f"  engaged_teeth identical {same_eng}, feasible identical {same_feas}")


if __name__ == "__main__":
    main()
