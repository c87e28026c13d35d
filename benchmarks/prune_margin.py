"""How many outline-piece points the deepest-overlap searches evaluate at another PRUNE_MARGIN (an
experiment, not a figure of the table): reference.evaluate of COUNT designs drawn (seed 2) from the
24 x 24 x 13 benchmark grid, with kernels.cycle.PRUNE_MARGIN (and every module's copy of it) set to
each MARGIN [mm] in turn, counting the piece points as the kernels evaluate them (reference.
pruned_golden: both inner points of a piece whose whole-piece bound is below best + margin, then one
point per step while the piece is alive, then the middle of its last bracket); prints the count and
whether every result equals the first margin's, bit for bit.

    .venv/bin/python benchmarks/prune_margin.py [COUNT] [MARGIN ...]     (default 60 1e-4 1e-5 2e-6)
"""
import inspect
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [HERE, os.path.join(HERE, "..")]

import numpy as np                                     # noqa: E402

from kernels import cycle as C                         # noqa: E402
from kernels import psi_bound as PB                    # noqa: E402
from kernels import reference as R                     # noqa: E402
from kernels_speed import grid_design, subset          # noqa: E402


def counting_pruned_golden(counter):
    """reference.pruned_golden with the points the kernels would evaluate added to counter[0]."""
    src = inspect.getsource(C.pruned_golden)
    steps = [("    fc, fd = f(c), f(d)\n",
              "    fc, fd = f(c), f(d)\n    COUNT[0] += 2 * int(np.sum(lipschitz_bound(lo, hi, f_lo, f_hi, "
              "scale, slope) < best + PRUNE_MARGIN))\n"),
             ("        fnew = f(np.where(left, c_new, d_new))\n",
              "        COUNT[0] += int(alive.sum())\n        fnew = f(np.where(left, c_new, d_new))\n"),
             ("    return np.where(alive, f(0.5 * (a + b)), INF)",
              "    COUNT[0] += int(alive.sum())\n    return np.where(alive, f(0.5 * (a + b)), INF)")]
    for old, new in steps:
        assert old in src, "kernels.cycle.pruned_golden changed: update this benchmark"
        src = src.replace(old, new)
    ns = dict(C.__dict__, COUNT=counter)
    exec(src, ns)
    return ns["pruned_golden"]


def main():
    args = sys.argv[1:]
    count = int(args[0]) if args else 60
    margins = [float(a) for a in args[1:]] or [1e-4, 1e-5, 2e-6]
    d = grid_design(24, 24, 13)
    ds = subset(d, np.random.default_rng(2).choice(d.x_flex.size, count, replace=False))
    first = None
    for margin in margins:
        for mod in (R, C, PB):
            if hasattr(mod, "PRUNE_MARGIN"):
                mod.PRUNE_MARGIN = margin
        counter = [0]
        R.pruned_golden = counting_pruned_golden(counter)
        out = R.evaluate(ds)
        same = "" if first is None else (
            "results equal bit for bit" if all(np.array_equal(first[k], out[k]) for k in out)
            else "RESULTS DIFFER")
        first = out if first is None else first
        print(f"PRUNE_MARGIN {margin:.0e} mm: {counter[0]} piece points  {same}")


if __name__ == "__main__":
    main()
