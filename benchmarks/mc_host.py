"""The host's share of one Monte Carlo batch on a GPU, without the GPU: what kernels.warp_kernels.evaluate
does on the host for a batch of ``--batch`` samples of benchmarks/mc_speed.py's gear and nine
tolerances (every engagement, explorer.montecarlo's gear groups), stage by stage: the samples, their
engagement rows, the exact kinematics and wave order, then per block of kernels.pipeline.PIPELINE_DESIGNS
rows the launch plan and kernel inputs, the ψ-Lipschitz bounds (once for the batch where the
checkout's evaluate does so, else per block), the groups' runs and the motions. A second batch is
timed after a first (caches warm), as the Monte Carlo runs them. Run in a checkout's root to time
that checkout (an earlier commit unpacked beside this one: ``cd ../old && python ../main/benchmarks/mc_host.py``).

    python benchmarks/mc_host.py [--batch 2048] [--psi 361] [--precision float32]
"""
import argparse
import inspect
import os
import sys
import time

sys.path.insert(0, os.getcwd())
sys.path.insert(1, os.path.join(os.getcwd(), "benchmarks"))

import numpy as np  # noqa: E402

from explorer import montecarlo as MC       # noqa: E402
from kernels import inputs as I             # noqa: E402
from kernels import model as M              # noqa: E402
from kernels import pipeline as P           # noqa: E402
from kernels import reference as R          # noqa: E402
from kernels import teeth as T              # noqa: E402
from kernels import warp_kernels as WK      # noqa: E402
from mc_speed import NOMINAL, TOLERANCES    # noqa: E402


def batch(settings, j, size, opts, dtype, whole_lip):
    out = {}
    clock = [time.perf_counter()]

    def mark(name):
        t = time.perf_counter()
        out[name] = out.get(name, 0.0) + t - clock[0]
        clock[0] = t

    design, errors = MC.gears(NOMINAL, settings, MC.rows("mc", settings, int(NOMINAL.z_circ), j, j + size))
    mark("samples")
    rows = T.engagement_rows(design, errors)
    o = T.gear_options(design, opts)
    mark("engagement rows")
    solved = I.solve_kinematics(rows)
    P.wave_order(rows, solved)
    group = P.row_groups(rows, o)
    kin = I.kinematics_inputs(rows, dtype, solved)
    mark("kinematics, wave order")
    lip = P.psi_bounds(rows, o, dtype, solved) if whole_lip else None
    mark("psi bounds")
    n = M.batch_size(rows)
    for s in range(0, n, P.PIPELINE_DESIGNS):
        sl = slice(s, min(n, s + P.PIPELINE_DESIGNS))
        part = M.take_designs(rows, sl)
        P.launch_plan(part, o)
        kr = I.kinematics_rows(kin, sl)
        host = I.kernel_inputs(part, dtype)
        mark("plan, inputs")
        if lip is None:
            P.psi_bounds(part, o, dtype, I.solved_rows(solved, sl))
        mark("psi bounds")
        P.block_runs(part, o, group[sl])
        P.motions(host[0], host[1], host[3], host[4], kr, o.psi_samples, np.dtype(dtype).itemsize)
        mark("runs, motions")
    return n, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=2048)
    ap.add_argument("--psi", type=int, default=361)
    ap.add_argument("--precision", default="float32")
    a = ap.parse_args()
    settings = MC.parse_settings({"samples": 2 * a.batch, "batch": a.batch, "tolerances": TOLERANCES,
                                  "sensitivity": "none"})
    opts = R.Options(psi_samples=a.psi)
    dtype = P.dtype(a.precision)
    whole_lip = "lip" in inspect.signature(WK.evaluate_launch).parameters
    batch(settings, 0, a.batch, opts, dtype, whole_lip)
    n, out = batch(settings, a.batch, a.batch, opts, dtype, whole_lip)
    total = sum(out.values())
    print(f"{os.getcwd()}: {a.batch} samples = {n} engagements, host {total:.3f} s "
          f"({a.batch / total:.0f} samples/s of host work): " + ", ".join(f"{k} {v:.3f}" for k, v in out.items()))


if __name__ == "__main__":
    main()
