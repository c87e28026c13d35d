"""Where the full evaluation's time goes on one device (an experiment, not a figure of the table):
the full grid as the benchmark runs it, then with fewer refinement steps or candidates, then the
interfering and the clear designs apart and sorted, so that divergence between designs of one GPU
warp shows.

    python benchmarks/full_split.py [--grid 201x201x13] [--backend warp:cuda:0] [--precision float32]
"""
import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from kernels import backends as B          # noqa: E402
from kernels import reference as R         # noqa: E402
from benchmarks.kernels_speed import grid_design, subset   # noqa: E402


def timed(fn):
    fn()
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", default="201x201x13")
    ap.add_argument("--backend", default="warp:cuda:0")
    ap.add_argument("--precision", default="float32")
    a = ap.parse_args()
    nx, ny, nw = (int(v) for v in a.grid.split("x"))
    d = grid_design(nx, ny, nw)
    be = B.get_backend(a.backend, a.precision)
    run = lambda des, opts=None: be.evaluate(des, opts or R.Options())
    t0, res = timed(lambda: run(d))
    n = res["min_gap"].size
    inter = np.nonzero(res["min_gap"] < 0)[0]
    clear = np.nonzero(res["min_gap"] >= 0)[0]
    print(f"grid {a.grid}: {n} designs, {inter.size} interfering; {a.backend} {a.precision}")
    print(f"full, default options            {t0:7.3f} s")
    t, _ = timed(lambda: run(d, R.Options(refine_candidates=1)))
    print(f"full, 1 refinement candidate     {t:7.3f} s")
    t, _ = timed(lambda: run(d, R.Options(psi_tol=1.0)))
    print(f"full, 1 golden step              {t:7.3f} s")
    t, _ = timed(lambda: run(d, R.Options(psi_tol=1.0, refine_candidates=1)))
    print(f"full, 1 candidate, 1 step        {t:7.3f} s")
    ti, _ = timed(lambda: run(subset(d, inter)))
    tc, _ = timed(lambda: run(subset(d, clear)))
    print(f"interfering designs alone        {ti:7.3f} s  ({inter.size})")
    print(f"clear designs alone              {tc:7.3f} s  ({clear.size})")
    order = np.concatenate([inter, clear])
    ts, out = timed(lambda: run(subset(d, order)))
    same = np.array_equal(out["min_gap"], res["min_gap"][order])
    print(f"all, interfering first           {ts:7.3f} s  (same minima: {same})")
    # warps of 32 consecutive designs that mix interfering and clear ones, in the grid's order
    flag = (res["min_gap"] < 0)[: n // 32 * 32].reshape(-1, 32)
    mixed = np.mean(flag.any(axis=1) & ~flag.all(axis=1))
    print(f"warps of 32 mixing both kinds in grid order: {mixed:.1%}")


if __name__ == "__main__":
    main()
