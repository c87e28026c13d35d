"""Where the refinement's time goes (an experiment, not a figure of the table): the interfering
designs of a benchmark grid evaluated by Warp, every kernel launch synchronised and timed (the
refinement kernel per candidate rank), then the candidates each rank refined: per metric the
finite candidates and those whose refined value is below their sample, for the gap the share of
designs whose best candidate is the lowest swept sample (not a deep one), the distance between the
first two candidates, and how often the second finds the lower value (a second local minimum).

    .venv/bin/python benchmarks/refine_ranks.py [--grid 24x24x13] [--device cpu] [--precision float32]
"""
import argparse
import collections
import os
import sys
import time
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [HERE, os.path.join(HERE, "..")]
import numpy as np
import warp as wp
from kernels import backends as B, reference as R
from kernels import warp_kernels as WK
from kernels_speed import grid_design, subset
ap = argparse.ArgumentParser()
ap.add_argument("--grid", default="24x24x13")
ap.add_argument("--device", default="cpu")
ap.add_argument("--precision", default="float32")
a = ap.parse_args()
d = grid_design(*(int(v) for v in a.grid.split("x")))
be = B.get_backend(f"warp:{a.device}", a.precision)
res = be.evaluate(d, R.Options(psi_samples=721))
inter = np.flatnonzero(res["min_gap"] < 0)
dd = subset(d, inter)
orig = wp.launch
times = collections.defaultdict(float)
captured = {}
def launch(kernel, dim, inputs=(), outputs=(), **kw):
    t = time.perf_counter()
    r = orig(kernel, dim=dim, inputs=inputs, outputs=outputs, **kw)
    wp.synchronize()
    key = kernel.key
    if "refine" in key:
        key += f" rank {inputs[-1]}"
        captured["cand_v"] = inputs[-8]; captured["cand_k"] = inputs[-9]; captured["ref"] = outputs; captured["gmin"]=inputs[-7]; captured["lip"] = inputs[-6]
    times[key] += time.perf_counter() - t
    return r
wp.launch = launch
opts = R.Options(psi_samples=721)
WK.evaluate(dd, opts, be.device, be.precision)
times.clear()
WK.evaluate(dd, opts, be.device, be.precision)
for k, v in times.items(): print(f"{k:40s} {v:.3f}")
cv = captured["cand_v"].numpy(); ck = captured["cand_k"].numpy(); rf = captured["ref"][1].numpy(); lip = captured["lip"].numpy()
g = cv[:, 6:9]; f = rf[:, 6:9]
print("interfering designs", inter.size)
print("gap: rank 1 sample - rank 0 result [um], 10/50/90 %:",
      np.nanpercentile(np.where(np.isfinite(g[:, 1]), (g[:, 1] - f[:, 0]) * 1e3, np.nan), [10, 50, 90]))
print("psi-Lipschitz bound, median [mm/rad]", np.median(lip))
rx = captured["ref"][0].numpy()
for m in range(3):
    gv = cv[:, 3*m:3*m+3]; fv = rf[:, 3*m:3*m+3]
    print("metric", m, "finite per rank", np.isfinite(gv).sum(0), "refined (f<sample) per rank", (fv < gv).sum(0))
k0, k1 = ck[:, 6], ck[:, 7]
both = (k0 >= 0) & (k1 >= 0)
dk = np.abs(k0 - k1)[both]
print("rank 0 the lowest swept sample (no deep one):", np.mean(k0[both] % 6 != 0), "rank 1:", np.mean(k1[both] % 6 != 0))
print("|column 0 - column 1| 10/25/50/75/90 %:", np.percentile(dk, [10, 25, 50, 75, 90]), "share within 6:", np.mean(dk <= 6))
ref1 = (rf[:, 7] < cv[:, 7])
print("rank 1 refined below its sample:", ref1.sum(), "of which within 6 columns of rank 0:", np.sum(ref1 & (np.abs(k0 - k1) < 6) & (k0 >= 0) & (k1 >= 0)))
print("rank 1 result below rank 0 result:", np.sum(rf[:, 7] < rf[:, 6]), "designs, by up to [um]", np.max(np.where(rf[:, 7] < rf[:, 6], (rf[:, 6] - rf[:, 7]) * 1e3, 0)))
bad = np.argsort(-(np.where(rf[:, 7] < rf[:, 6], rf[:, 6] - rf[:, 7], 0)))[:3]
for b in bad:
    print("grid design", inter[b], "candidate columns", ck[b, 6:9], "samples", cv[b, 6:9], "refined", rf[b, 6:9],
          "psi", rx[b, 6:9])
