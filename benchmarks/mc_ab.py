"""The tolerance Monte Carlo of two checkouts side by side (this one and ``--other``, e.g. an earlier
commit unpacked beside it): samples per second of kernels.teeth.evaluate_teeth on the gear and nine
tolerances of benchmarks/mc_speed.py, each checkout in its own process, alternating ``--repeat``
times, and whether every reduced result of every sample is the same, bit for bit.

    python benchmarks/mc_ab.py [--other ../old] [--backend warp:cuda:0] [--precision float32]
        [--samples 8192] [--batch 2048] [--psi 361] [--rigid auto] [--repeat 2] [--via rows]
        [--ahead N] [--procs N] [--queue N]      (no --other: this checkout alone)

``--rigid``: auto (evaluate_teeth's default), on or off (its ``rigid`` argument). A run's first batch
is evaluated once more before the clock starts (kernels loaded, caches warm; via rows, the first
two batches, so that the processes that make batches ahead are started). ``--via rows``: the
batches as ``swg mc`` runs them (explorer.montecarlo.evaluate_rows: the samples drawn inside the
clock; on a GPU the next batches' host side made ahead where the checkout does so; rigid auto only)
instead of evaluate_teeth on batches drawn before the clock.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time


def worker(a):
    sys.path.insert(0, os.getcwd())
    sys.path.insert(1, os.path.join(os.getcwd(), "benchmarks"))
    import numpy as np
    from explorer import montecarlo as MC
    from kernels import reference as R
    from kernels import teeth as T
    from kernels.backends import get_backend
    from mc_speed import NOMINAL, TOLERANCES
    be = get_backend(a.backend, a.precision)
    settings = MC.parse_settings({"samples": a.samples, "batch": a.batch, "tolerances": TOLERANCES,
                                  "sensitivity": "none"})
    opts = R.Options(psi_samples=a.psi)
    rigid = {"auto": None, "on": True, "off": False}[a.rigid]
    z_g = int(NOMINAL.z_circ)
    batches = [MC.gears(NOMINAL, settings, MC.rows("mc", settings, z_g, j, min(j + a.batch, a.samples)))
               for j in range(0, a.samples, a.batch)]
    if a.ahead is not None and hasattr(MC, "PREPARE_AHEAD"):
        MC.PREPARE_AHEAD = a.ahead
    if a.procs is not None and hasattr(MC, "PREPARE_PROCESSES"):
        MC.PREPARE_PROCESSES = None if a.procs < 0 else a.procs
    if a.queue is not None and hasattr(MC, "QUEUE_AHEAD"):
        MC.QUEUE_AHEAD = a.queue
    T.evaluate_teeth(*batches[0], be, opts, rigid=rigid)
    if a.via == "rows":          # two batches: also the worker processes that make batches ahead started
        MC.evaluate_rows("mc", NOMINAL, settings, 0, min(2 * a.batch, a.samples), be, opts)
    out = []
    t = time.perf_counter()
    if a.via == "rows":
        out.append(MC.evaluate_rows("mc", NOMINAL, settings, 0, a.samples, be, opts))
    else:
        for design, errors in batches:
            out.append(T.evaluate_teeth(design, errors, be, opts, rigid=rigid))
    dt = time.perf_counter() - t
    np.savez(a.dump, **{k: np.concatenate([o[k] for o in out]) for k in out[0]})
    print(json.dumps({"tree": os.getcwd(), "seconds": dt, "samples_per_s": a.samples / dt}), flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--other", help="the other checkout's root")
    ap.add_argument("--backend", default="warp:cuda:0")
    ap.add_argument("--precision", default="float32")
    ap.add_argument("--samples", type=int, default=8192)
    ap.add_argument("--batch", type=int, default=2048)
    ap.add_argument("--psi", type=int, default=361)
    ap.add_argument("--rigid", choices=("auto", "on", "off"), default="auto")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--via", choices=("teeth", "rows"), default="teeth")
    ap.add_argument("--ahead", type=int, help="explorer.montecarlo.PREPARE_AHEAD (--via rows; where it exists)")
    ap.add_argument("--procs", type=int, help="explorer.montecarlo.PREPARE_PROCESSES (--via rows; where it exists; -1: automatic)")
    ap.add_argument("--queue", type=int, help="explorer.montecarlo.QUEUE_AHEAD (--via rows; where it exists)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--dump", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        return worker(a)
    import numpy as np
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    trees = {"this": here, "other": os.path.abspath(a.other)} if a.other else {"this": here}
    tmp = tempfile.mkdtemp()
    rates = {name: [] for name in trees}
    args = [f"--{k}={getattr(a, k)}" for k in ("backend", "precision", "samples", "batch", "psi", "rigid", "via")]
    args += [f"--{k}={getattr(a, k)}" for k in ("ahead", "procs", "queue") if getattr(a, k) is not None]
    for _ in range(a.repeat):
        for name, tree in trees.items():
            dump = os.path.join(tmp, f"{name}.npz")
            p = subprocess.run([sys.executable, os.path.abspath(__file__), "--worker", f"--dump={dump}", *args],
                               cwd=tree, capture_output=True, text=True)
            if p.returncode:
                sys.exit(f"{name} ({tree}) failed:\n{p.stderr[-3000:]}")
            rates[name].append(json.loads(p.stdout.strip().splitlines()[-1])["samples_per_s"])
    print(f"{a.backend} {a.precision}, {a.samples} samples in batches of {a.batch}, {a.psi} ψ, rigid {a.rigid}, "
          f"via {a.via}" + "".join(f", {k} {getattr(a, k)}" for k in ("ahead", "procs", "queue") if getattr(a, k) is not None)
          + ":")
    for name in trees:
        print(f"  {name:5s} {trees[name]}: " + ", ".join(f"{r:.0f}" for r in rates[name]) + " samples/s")
    if "other" in trees:
        x, y = np.load(os.path.join(tmp, "this.npz")), np.load(os.path.join(tmp, "other.npz"))
        differ = {k: int(np.count_nonzero(x[k] != y[k])) for k in x.files if k in y.files}
        print(f"  ratio this/other (best of each): {max(rates['this']) / max(rates['other']):.2f}; samples "
              f"differing per key: {sum(differ.values())} in all" + ("" if not any(differ.values()) else f" {differ}"))


if __name__ == "__main__":
    main()
