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


def side_by_side(a, fns, names):
    """Each backend of ``a`` (mc_parser's arguments and --repeat): the batches of a.samples evaluated
    by ``fns`` (before, after: (design, errors, backend, opts) → reduced dict) alternating, their
    samples/s, the ratio and how many of each reduced key differ and by how much."""
    settings = MC.parse_settings({"samples": a.samples, "batch": a.batch, "tolerances": TOLERANCES,
                                  "sensitivity": "none"})
    opts = R.Options(psi_samples=a.psi)
    batches = [MC.gears(NOMINAL, settings, MC.rows("mc", settings, 202, s, min(s + a.batch, a.samples)))
               for s in range(0, a.samples, a.batch)]
    print(f"# {platform.node()}, Python {platform.python_version()}, NumPy {np.__version__}; 200/202, nine "
          f"tolerances, {a.samples} samples in batches of {a.batch}, {a.psi} ψ per lobe", flush=True)
    for be in each_backend(a.backends, a.precisions):
        for fn in fns:
            fn(*batches[0], be, opts)                    # warm-up (builds, caches)
        times = {k: [] for k in names}
        for _ in range(a.repeat):
            for fn, k in zip(fns, names):
                dt, out = run(fn, batches, be, opts)
                times[k].append(dt)
                if k == names[0]:
                    old = out
                else:
                    new = out
        rate = {k: ", ".join(f"{a.samples / t:.4g}" for t in v) for k, v in times.items()}
        ratio = min(times[names[0]]) / min(times[names[1]])
        print(f"{be.describe()}: samples/s {names[0]} {rate[names[0]]}; {names[1]} {rate[names[1]]}; "
              f"{ratio:.2f}x", flush=True)
        for k in old:
            x, y = np.asarray(old[k], dtype=float), np.asarray(new[k], dtype=float)
            differ = int(np.sum(x != y))
            delta = float(np.max(np.abs(x - y))) if differ else 0.0
            unit = 1000.0 if k.startswith(("min_", "backlash", "radial")) else 1.0
            print(f"  {k:<18} samples differing {differ:>6} of {x.size}, max |Δ| {delta * unit:.3g}"
                  f"{' µm' if unit != 1.0 else ''}")


def main():
    ap = mc_parser("warp:cpu", 256, 64)
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args()
    grouped = lambda d, e, be, opts: T.evaluate_teeth(d, e, be, opts, rigid=False)
    side_by_side(a, (before, grouped), ("before", "groups"))


if __name__ == "__main__":
    main()
