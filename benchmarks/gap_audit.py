"""Accuracy audit (an experiment, not a figure of the table): reference.evaluate's refined min_gap
against a dense brute force of the same design. Every coarse interval (DEEP_STRIDE steps) whose
Lipschitz lower bound (kernels.psi_bound) is below the reported minimum, and the swept ends beyond
the first and last deep sample, are sampled every 1/8 step with the true gap (Clearance.gap, the
deepest overlap included); the lowest dense sample is polished by golden section over ± 1/8 step.
Prints reported − brute [µm] for the interfering and the clear designs (≥ 0 up to the searches'
tolerances: the reported minimum is a value of the gap).

    .venv/bin/python benchmarks/gap_audit.py COUNT grid|random [SEED]
        (grid: COUNT designs drawn from the 201 x 201 x 13 benchmark grid; random: tests/designs.py)
"""
import os
import sys
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [HERE, os.path.join(HERE, ".."), os.path.join(HERE, "..", "tests")]
import numpy as np
from kernels import reference as R
from kernels.psi_bound import lipschitz_of
from kernels_speed import grid_design, subset
from designs import random_designs
rng = np.random.default_rng(int(sys.argv[3]) if len(sys.argv) > 3 else 4)
n = int(sys.argv[1]); kind = sys.argv[2]
if kind == "grid":
    batch = subset(grid_design(201, 201, 13), np.sort(rng.choice(201*201*13, n, replace=False)))
else:
    from kernels import model as M
    batch = M.stack_designs([d for _, d in random_designs(int(sys.argv[3]) if len(sys.argv) > 3 else 4, n)])
res = R.evaluate(batch)
full = R.Clearance(batch)
psi = R.sweep_grid(full.period, 721); step = psi[1] - psi[0]
SUB = 8
out = np.zeros(full.n)
for i in range(full.n):
    cl = full.take(np.array([i]))
    half = bool(cl.symmetric[0])
    first = R.mirror_half(721)[0] if half else 0
    cols = np.arange(first, 721)
    deep = cols[cols % R.DEEP_STRIDE == 0]
    L = lipschitz_of(cl)
    g = cl.gap(psi[deep][None, :])[0]
    rep = res["min_gap"][i]
    lb = 0.5 * (g[:-1] + g[1:] - L[0] * (psi[deep[1]] - psi[deep[0]]))
    qs = np.flatnonzero(lb < rep + 1e-9)
    xs = np.concatenate([np.linspace(psi[deep[q]], psi[deep[q + 1]], R.DEEP_STRIDE * SUB + 1) for q in qs])
    # the ends of the swept range beyond the first/last deep sample
    xs = np.concatenate([xs, np.linspace(psi[cols[0]], psi[deep[0]], 8 * SUB + 1), np.linspace(psi[deep[-1]], psi[cols[-1]], 8 * SUB + 1)])
    gv = cl.gap(xs[None, :])[0]
    j = np.argmin(gv)
    h = step / SUB
    x, fx = R.golden_section(lambda t: cl.gap(t), np.array([[xs[j] - h]]), np.array([[xs[j] + h]]), tol=1e-8)
    out[i] = min(gv[j], fx[0, 0])
d = (res["min_gap"] - out) * 1e3
ov = res["min_gap"] < 0
print(kind, n, "interfering", ov.sum())
for name, m in (("interfering", ov), ("clear", ~ov)):
    if m.any():
        print(f"{name:12s} reported - brute [um]: max {d[m].max():.4g}  min {d[m].min():.3g}  >0.01um {np.sum(d[m] > 0.01)}  >0.1um {np.sum(d[m] > 0.1)}  of {m.sum()}")
near = np.abs(res["min_gap"]) < 0.005
print("designs with |min gap| < 5 um:", near.sum(), "max err there", d[near].max() if near.any() else None)
