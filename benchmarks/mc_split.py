"""Where one Monte Carlo batch's time goes on one device (an experiment): the engagement rows of a batch
of samples (benchmarks/mc_speed.py's gear and nine tolerances), their host side (kernels.teeth rows,
the ψ-Lipschitz bounds) and the Warp evaluation stage by stage (kernels.pipeline.StageClock,
synchronised), then unsynchronised as the Monte Carlo runs it.

    python benchmarks/mc_split.py [--device cuda:0] [--batch 256] [--psi 361] [--precision float32] [--before]

The batch is evaluated with kernels.teeth.gear_options (as the Monte Carlo runs it), with --before
with kernels.teeth.lobe_options and the default options (every engagement refined).
"""
import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.dirname(__file__))

from explorer import montecarlo as MC       # noqa: E402
from kernels import inputs as I             # noqa: E402
from kernels import model as M              # noqa: E402
from kernels import pipeline as P           # noqa: E402
from kernels import reference as R          # noqa: E402
from kernels import teeth as T              # noqa: E402
from kernels import warp_kernels as WK      # noqa: E402
from mc_speed import NOMINAL, TOLERANCES             # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--psi", type=int, default=361)
    ap.add_argument("--precision", default="float32")
    ap.add_argument("--before", action="store_true",
                    help="the options before gear groups (kernels.teeth.lobe_options: every row refined)")
    a = ap.parse_args()
    nominal = NOMINAL
    settings = MC.parse_settings({"samples": a.batch, "batch": a.batch, "tolerances": TOLERANCES,
                                  "sensitivity": "none"})
    opts = R.Options(psi_samples=a.psi)
    t = time.perf_counter()
    design, errors = MC.gears(nominal, settings, MC.rows("mc", settings, 202, 0, a.batch))
    rows = T.engagement_rows(design, errors)
    o = T.lobe_options(design, opts) if a.before else T.gear_options(design, opts)
    t_rows = time.perf_counter() - t
    n = M.batch_size(rows)
    t = time.perf_counter()
    solved = I.solve_kinematics(rows)
    t_kin = time.perf_counter() - t
    t = time.perf_counter()
    P.psi_bounds(rows, o, P.dtype(a.precision), solved)
    t_lip = time.perf_counter() - t
    print(f"{a.batch} samples = {n} engagements × {o.psi_samples} ψ on {a.device} {a.precision}: "
          f"rows {t_rows:.3f} s, exact kinematics {t_kin:.3f} s, psi_bounds {t_lip:.3f} s", flush=True)
    WK.evaluate(rows, o, a.device, a.precision)                       # warm-up (kernels loaded)
    for _ in range(2):
        st = {}
        WK.evaluate(rows, o, a.device, a.precision, stages=st)
        print("stages: " + ", ".join(f"{k} {v:.3f}" for k, v in st.items()) + f" (sum {sum(st.values()):.3f} s)",
              flush=True)
    wp = WK._warp()
    t = time.perf_counter()
    WK.evaluate(rows, o, a.device, a.precision)
    wp.synchronize_device(a.device)
    print(f"unsynchronised: {time.perf_counter() - t:.3f} s = {a.batch / (time.perf_counter() - t):.0f} samples/s",
          flush=True)


if __name__ == "__main__":
    main()
