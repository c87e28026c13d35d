"""Correctness of a kernel backend on this machine's device against the float64 NumPy reference:
``evaluate`` on random valid designs (the generator of tests/test_reference.py), float64 and float32.

    python benchmarks/check_device.py [--backend warp:cuda:0] [--designs 200]
"""
import argparse
import os
import sys

import numpy as np

here = os.path.dirname(__file__)
sys.path.insert(0, os.path.join(here, ".."))
sys.path.insert(0, os.path.join(here, "..", "tests"))
from kernels import reference as R  # noqa: E402
from kernels.backends import BackendError, get_backend  # noqa: E402
from kernels.model import stack_designs  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--backend", default="warp:cuda:0")
    ap.add_argument("--designs", type=int, default=200)
    ap.add_argument("--precisions", default="float64,float32")
    a = ap.parse_args()
    from designs import random_designs          # the tests' seeded generator
    designs = random_designs(777, a.designs)
    batch = stack_designs([d for _, d in designs])
    opts = R.Options(psi_samples=361, engaged_thresholds=(0.005, 0.02))
    refs = [R.evaluate(d, opts) for _, d in designs]
    ref = {k: np.concatenate([np.asarray(r[k]) for r in refs]) for k in refs[0]}
    r_g = np.array([des["module"] * des["z_circ"] / 2 for des, _ in designs])
    for prec in a.precisions.split(","):
        try:
            be = get_backend(a.backend, prec)
        except BackendError as e:
            print(f"{a.backend} {prec}: skipped: {e}")
            continue
        out = be.evaluate(batch, opts)
        errs = {k: float(np.max(np.abs(out[k] - ref[k]))) * 1000 for k in
                ("min_h_rg", "min_h_gr", "min_gap", "backlash", "radial_major_tip", "radial_minor_tip")}
        scaled = max(float(np.max(np.abs(out[k] - ref[k]) / r_g)) for k in ("min_h_rg", "min_h_gr", "min_gap"))
        feas = int(np.sum(out["feasible"] != ref["feasible"]))
        print(f"{be.describe()} on {getattr(be, 'device_name', be.device)}: max |error| vs reference [µm] "
              + ", ".join(f"{k} {v:.2e}" for k, v in errs.items())
              + f"; max error / r_G {scaled:.2e}; feasible differs on {feas} of {len(designs)} designs")


if __name__ == "__main__":
    main()
