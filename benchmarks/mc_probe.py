"""Where a GPU Monte Carlo's main thread spends a batch: explorer.montecarlo.evaluate_rows on the gear
and nine tolerances of benchmarks/mc_speed.py, its calls of kernels.teeth.submit_teeth (the batch's
uploads and launches queued) and of each submitted batch's result() (the read, join and reduction)
timed; the rest of the wall time is the wait for the batches made ahead (and the loop). Two batches
first (kernels loaded, made-ahead threads or workers started).

    python benchmarks/mc_probe.py [--backend warp:cuda:0] [--samples 16384] [--batch 2048] [--psi 361]
        [--queue 1] [--procs 0] [--ahead 2] [--staged cuda|on|off]
"""
import argparse
import os
import sys
import time

sys.path.insert(0, os.getcwd())
sys.path.insert(1, os.path.join(os.getcwd(), "benchmarks"))

from explorer import montecarlo as MC      # noqa: E402
from kernels import reference as R         # noqa: E402
from kernels import teeth as T             # noqa: E402
from kernels.backends import get_backend   # noqa: E402
from mc_speed import NOMINAL, TOLERANCES   # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--backend", default="warp:cuda:0")
    ap.add_argument("--precision", default="float32")
    ap.add_argument("--samples", type=int, default=16384)
    ap.add_argument("--batch", type=int, default=2048)
    ap.add_argument("--psi", type=int, default=361)
    ap.add_argument("--queue", type=int, default=1)
    ap.add_argument("--procs", type=int, default=0)
    ap.add_argument("--ahead", type=int, default=2)
    ap.add_argument("--staged", choices=("cuda", "on", "off"), default="cuda")
    a = ap.parse_args()
    from kernels import warp_uploads as U
    U.STAGED = {"cuda": "cuda", "on": True, "off": False}[a.staged]
    MC.QUEUE_AHEAD, MC.PREPARE_PROCESSES, MC.PREPARE_AHEAD = a.queue, a.procs, a.ahead
    be = get_backend(a.backend, a.precision)
    settings = MC.parse_settings({"samples": a.samples, "batch": a.batch, "tolerances": TOLERANCES,
                                  "sensitivity": "none"})
    opts = R.Options(psi_samples=a.psi)
    spent = {"submit": 0.0, "result": 0.0}
    submit = T.submit_teeth

    class Timed:
        def __init__(self, job):
            self.job = job

        def result(self):
            t = time.perf_counter()
            try:
                return self.job.result()
            finally:
                spent["result"] += time.perf_counter() - t

    def timed_submit(*args, **kw):
        t = time.perf_counter()
        try:
            return Timed(submit(*args, **kw))
        finally:
            spent["submit"] += time.perf_counter() - t

    MC.evaluate_rows("mc", NOMINAL, settings, 0, min(2 * a.batch, a.samples), be, opts)
    MC.T.submit_teeth = timed_submit
    t = time.perf_counter()
    MC.evaluate_rows("mc", NOMINAL, settings, 0, a.samples, be, opts)
    wall = time.perf_counter() - t
    nb = -(-a.samples // a.batch)
    rest = wall - spent["submit"] - spent["result"]
    print(f"{a.backend} {a.precision} staged {a.staged} queue {a.queue} procs {a.procs} ahead {a.ahead}: "
          f"{a.samples / wall:.0f} samples/s; a batch of {a.batch}: {wall / nb:.3f} s, submit "
          f"{spent['submit'] / nb:.3f}, result {spent['result'] / nb:.3f}, rest (waits for batches made "
          f"ahead, loop) {rest / nb:.3f} s", flush=True)


if __name__ == "__main__":
    main()
