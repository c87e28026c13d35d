"""The Monte Carlo's engagements evaluated as each gear's group (kernels.teeth.gear_options: a row's gap
refinement stops where it cannot go below its gear's bound; no engaged-teeth thresholds) against the
evaluation before (kernels.teeth.lobe_options with the study's options: every row refined, the
default 5 µm threshold), side by side in one process, alternating: samples per second of each and,
over every sample, how many of each reduced key (kernels.teeth.reduce_rows) differ and by how much.
The gear and tolerances of benchmarks/mc_speed.py.

    python benchmarks/mc_groups.py [--backends warp:cpu] [--precisions float32,float64]
        [--samples 256] [--batch 64] [--psi 361] [--repeat 2]
"""
import os
import platform
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.dirname(__file__))

import numpy as np                            # noqa: E402

from explorer import montecarlo as MC        # noqa: E402
from kernels import model as M               # noqa: E402
from kernels import reference as R           # noqa: E402
from kernels import teeth as T               # noqa: E402
from mc_speed import NOMINAL, TOLERANCES, each_backend, mc_parser   # noqa: E402


def before(design, errors, backend, opts):
    """kernels.teeth.evaluate_teeth as it was: every engagement refined, the study's thresholds."""
    n = M.batch_size(design)
    res = backend.evaluate(T.engagement_rows(design, errors), T.lobe_options(design, opts))
    return T.reduce_rows(res, n, int(np.asarray(design.z_circ).flat[0]), int(design.waves))


def run(fn, batches, backend, opts):
    t = time.perf_counter()
    parts = [fn(d, e, backend, opts) for d, e in batches]
    dt = time.perf_counter() - t
    return dt, {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def main():
    ap = mc_parser("warp:cpu", 256, 64)
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args()
    nominal = NOMINAL
    settings = MC.parse_settings({"samples": a.samples, "batch": a.batch, "tolerances": TOLERANCES,
                                  "sensitivity": "none"})
    opts = R.Options(psi_samples=a.psi)
    batches = [MC.gears(nominal, settings, MC.rows("mc", settings, 202, s, min(s + a.batch, a.samples)))
               for s in range(0, a.samples, a.batch)]
    print(f"# {platform.node()}, Python {platform.python_version()}, NumPy {np.__version__}; 200/202, nine "
          f"tolerances, {a.samples} samples in batches of {a.batch}, {a.psi} ψ per lobe", flush=True)
    for be in each_backend(a.backends, a.precisions):
        T.evaluate_teeth(*batches[0], be, opts)          # warm-up (builds, caches)
        before(*batches[0], be, opts)
        times = {"before": [], "groups": []}
        for _ in range(a.repeat):
            dt, old = run(before, batches, be, opts)
            times["before"].append(dt)
            dt, new = run(T.evaluate_teeth, batches, be, opts)
            times["groups"].append(dt)
        rate = {k: ", ".join(f"{a.samples / t:.4g}" for t in v) for k, v in times.items()}
        ratio = min(times["before"]) / min(times["groups"])
        print(f"{be.describe()}: samples/s before {rate['before']}; groups {rate['groups']}; "
              f"{ratio:.2f}x", flush=True)
        for k in old:
            x, y = np.asarray(old[k], dtype=float), np.asarray(new[k], dtype=float)
            differ = int(np.sum(x != y))
            delta = float(np.max(np.abs(x - y))) if differ else 0.0
            unit = 1000.0 if k.startswith(("min_", "backlash", "radial")) else 1.0
            print(f"  {k:<18} samples differing {differ:>6} of {x.size}, max |Δ| {delta * unit:.3g}"
                  f"{' µm' if unit != 1.0 else ''}")


if __name__ == "__main__":
    main()
