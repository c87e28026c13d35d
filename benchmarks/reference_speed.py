"""How fast the float64 NumPy reference evaluates design·ψ points on this machine.

Prints, for a grid of ξ_R × ξ_G designs (Z 200/202, m = 0.2, w0 = 0.2) over 721 ψ samples, the sweep
(h_RG, h_GR and the candidate gap from one pass) and the full reduction (sweep, deepest overlap where
the bodies overlap, refinement of the three minima, backlash, engaged teeth), in seconds and in
design·ψ evaluations per second.

    python benchmarks/reference_speed.py [--side 37]
"""
import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from kernels import model as M, reference as R  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--side", type=int, default=37, help="ξ_R and ξ_G samples (side² designs)")
    ap.add_argument("--psi-samples", type=int, default=721)
    a = ap.parse_args()
    xr, xg = np.meshgrid(np.linspace(-0.2, 1.2, a.side), np.linspace(-0.2, 1.2, a.side), indexing="ij")
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=xr.ravel(), x_circ=xg.ravel(), w0=0.2)
    M.validate(d)
    n, k = xr.size, a.psi_samples
    cl = R.Clearance(d)
    psi = R.sweep_grid(cl.period, k)
    per = max(1, (1 << 17) // k)
    t = time.perf_counter()
    neg = 0
    for s in range(0, n, per):
        sub = cl.take(slice(s, s + per))
        _, _, gc = sub.sweep(np.broadcast_to(psi, (sub.n, k)))
        neg += int((gc < 0).sum())
    t_sweep = time.perf_counter() - t
    t = time.perf_counter()
    res = R.evaluate(d, R.Options(psi_samples=k))
    t_full = time.perf_counter() - t
    pts = n * k
    print(f"designs {n}, psi samples {k}, design·psi points {pts:.3g}; overlapping points {neg / pts:.0%}; "
          f"feasible designs {int(res['feasible'].sum())}")
    print(f"sweep (h_RG, h_GR, candidate gap)  {t_sweep:8.2f} s  {pts / t_sweep:10.3g} points/s")
    print(f"full reduction (refined minima)    {t_full:8.2f} s  {pts / t_full:10.3g} points/s")


if __name__ == "__main__":
    main()
