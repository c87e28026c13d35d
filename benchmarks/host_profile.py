"""Where the host's time goes in one evaluation of the 201 × 201 × 13 grid (an experiment, not a figure of
the table): the host steps of one pipelined block timed alone (kernel inputs, the exact kinematics,
the ψ-Lipschitz bounds, the launch plan, the placement table's motions), then the whole warm
evaluation under cProfile, its functions by their own time, so that a GPU run shows whether the
host or the device sets its pace.

    python benchmarks/host_profile.py [--device cuda:0] [--grid 201x201x13] [--psi 721] [--top 18]
"""
import argparse
import cProfile
import io
import os
import pstats
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from benchmarks.kernels_speed import grid_design    # noqa: E402
from kernels import inputs as I                      # noqa: E402
from kernels import model as M                       # noqa: E402
from kernels import pipeline as P                    # noqa: E402
from kernels import reference as R                   # noqa: E402
from kernels import warp_kernels as WK               # noqa: E402


def best(fn, repeat=3):
    """The least seconds of ``repeat`` calls of fn."""
    t_min = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        t_min = min(t_min, time.perf_counter() - t)
    return t_min


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--grid", default="201x201x13")
    ap.add_argument("--psi", type=int, default=721)
    ap.add_argument("--top", type=int, default=18)
    a = ap.parse_args()
    nx, ny, nw = (int(v) for v in a.grid.split("x"))
    d = grid_design(nx, ny, nw)
    opts = R.Options(psi_samples=a.psi)
    n = M.batch_size(d)
    part = M.take_designs(d, slice(0, min(n, P.PIPELINE_DESIGNS)))
    npt = np.float32
    solved = I.solve_kinematics(part)
    host = WK.design_arrays(part, npt, solved)
    geo, rm, _, ha, hb, kin = host
    steps = {"kernel inputs": lambda: I.kernel_inputs(part, npt),
             "kinematics": lambda: I.kinematics_inputs(part, npt, I.solve_kinematics(part)),
             "psi bounds": lambda: P.psi_bounds(part, opts, npt, solved),
             "launch plan": lambda: P.launch_plan(part, opts),
             "motions": lambda: P.motions(geo, rm, ha, hb, kin, a.psi, 4)}
    print(f"host threads {I.host_threads()}; one block of {M.batch_size(part)} designs: " + ", ".join(
        f"{k} {best(f):.3f} s" for k, f in steps.items()), flush=True)
    wp = WK._warp()
    run = lambda: (WK.evaluate(d, opts, a.device, "float32"), wp.synchronize_device(a.device))
    run()
    print(f"whole grid ({n} designs, {a.psi} ψ): {best(run, 2):.3f} s warm", flush=True)
    prof = cProfile.Profile()
    prof.enable()
    run()
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(a.top)
    print("\n".join(line for line in out.getvalue().splitlines() if line.strip()))


if __name__ == "__main__":
    main()
