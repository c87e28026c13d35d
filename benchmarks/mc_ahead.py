"""A GPU Monte Carlo's batches made ahead, measured without a GPU: a stand-in backend does the host
side as Warp on a GPU does (kernels.warp_kernels.prepare, cuda=True) and replaces the kernels by a
sleep of ``--gpu-s`` seconds a batch (a sleep releases the interpreter lock, as a wait for a GPU
does; 0.39 s is the kernels' time of a 2048 batch on an H200: BENCHMARKS.md 2026-12-24). Batches of
benchmarks/mc_speed.py's gear and nine tolerances through explorer.montecarlo.evaluate_rows, for
each mode: ``seq`` (PREPARE_AHEAD 0: one batch after another), ``0`` (made ahead on threads, the
default) or a number of worker processes (PREPARE_PROCESSES). Two batches first (workers started).

    python benchmarks/mc_ahead.py [--batches 6] [--batch 2048] [--gpu-s 0.39] [--calls 700] [--ahead 2] seq 0 2
"""
import argparse
import functools
import os
import sys
import time

sys.path.insert(0, os.getcwd())
sys.path.insert(1, os.path.join(os.getcwd(), "benchmarks"))

import numpy as np  # noqa: E402

from explorer import montecarlo as MC            # noqa: E402
from kernels import pipeline as P                # noqa: E402
from kernels import reference as R               # noqa: E402
from kernels import warp_kernels as W            # noqa: E402
from kernels.backends import warp as BW          # noqa: E402
from mc_speed import NOMINAL, TOLERANCES         # noqa: E402


class StandIn:
    """A GPU stand-in: Warp's host side, the kernels a sleep (results zeros: timing only)."""
    gpu, name, device, precision = True, "stand-in", "none", "float32"

    def __init__(self, gpu_s, calls):
        self.gpu_s, self.calls = gpu_s, calls

    def prepare(self, design, opts=None):
        return W.prepare(design, opts, self.precision, cuda=True)

    def preparer(self):
        return functools.partial(BW.prepare_cuda, precision=self.precision)

    def evaluate(self, design, opts=None, prepared=None):
        if prepared is None:
            prepared = self.prepare(design, opts)
        for _ in range(self.calls):        # the launches' calls into the driver: each gives the lock up
            time.sleep(0)                  # and takes it back (ctypes), behind any thread holding it
        time.sleep(self.gpu_s)
        n = prepared.n
        res = {k: np.zeros(n) for k in P.RESULT_COLUMNS[:-1]}
        return res | {"engaged_teeth": np.zeros((n, 1)), "feasible": np.ones(n, bool)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("modes", nargs="+", help="seq, 0 (threads) or a number of processes")
    ap.add_argument("--batches", type=int, default=6)
    ap.add_argument("--batch", type=int, default=2048)
    ap.add_argument("--psi", type=int, default=361)
    ap.add_argument("--gpu-s", type=float, default=0.39)
    ap.add_argument("--ahead", type=int, default=2, help="PREPARE_AHEAD where not seq (threads)")
    ap.add_argument("--switch", type=float, help="sys.setswitchinterval [s] for the run (default Python's)")
    ap.add_argument("--calls", type=int, default=0, help="calls that give the interpreter lock up and take "
                    "it back, a batch, before the sleep (a batch's launches and uploads: ≈ 700)")
    a = ap.parse_args()
    n = a.batches * a.batch
    settings = MC.parse_settings({"samples": n, "batch": a.batch, "tolerances": TOLERANCES,
                                  "sensitivity": "none"})
    opts = R.Options(psi_samples=a.psi)
    be = StandIn(a.gpu_s, a.calls)
    if a.switch:
        sys.setswitchinterval(a.switch)
    for mode in a.modes:
        MC.PREPARE_AHEAD = 0 if mode == "seq" else a.ahead
        MC.PREPARE_PROCESSES = 0 if mode == "seq" else int(mode)
        MC.evaluate_rows("mc", NOMINAL, settings, 0, 2 * a.batch, be, opts)
        t = time.perf_counter()
        MC.evaluate_rows("mc", NOMINAL, settings, 0, n, be, opts)
        dt = time.perf_counter() - t
        print(f"{mode}: {dt / a.batches:.3f} s a batch, {n / dt:.0f} samples/s "
              f"(kernels a sleep of {a.gpu_s} s a batch after {a.calls} calls; ahead {a.ahead})", flush=True)


if __name__ == "__main__":
    main()
