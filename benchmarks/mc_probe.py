"""Where a GPU Monte Carlo's main thread spends a batch: explorer.montecarlo.evaluate_rows on the gear
and nine tolerances of benchmarks/mc_speed.py, its calls of kernels.teeth.submit_teeth (the batch's
uploads and launches queued) and of each submitted batch's result() (the read, join and reduction)
timed, and of result() the blocks' reads (kernels.warp_kernels._read: the wait for the GPU); the
rest of the wall time is the wait for the batches made ahead (and the loop). With made-ahead threads
(--procs 0) also each batch's host side on its thread (explorer.montecarlo.prepare_batch: wall
seconds, the interpreter lock shared). Two batches first (kernels loaded, threads or workers started).

    python benchmarks/mc_probe.py [--backend warp:cuda:0] [--samples 16384] [--batch 2048] [--psi 361]
        [--queue 1] [--procs 0] [--ahead 4] [--staged cuda|on|off] [--alone 3]

``--alone N``: instead, one batch made ahead (explorer.montecarlo.prepare_batch) evaluated N times
from its prepared host side alone (kernels.warp_kernels.evaluate: uploads, kernels, read; no host
work beside it), the wall time of each, then once with the stage clock (kernels.pipeline.StageClock,
the device synchronised after each stage: the GPU's time by stage, summed over the blocks).

``--made``: every batch's host side made first (one after another), then only the loop of
submit_teeth and result() timed (QUEUE_AHEAD --queue): the GPU's pace with no host work beside it.
"""
import argparse
from collections import deque
import os
import sys
import time

sys.path.insert(0, os.getcwd())
sys.path.insert(1, os.path.join(os.getcwd(), "benchmarks"))

from explorer import montecarlo as MC      # noqa: E402
from kernels import pipeline as P          # noqa: E402
from kernels import reference as R         # noqa: E402
from kernels import teeth as T             # noqa: E402
from kernels import warp_kernels as W      # noqa: E402
from kernels import warp_uploads as U      # noqa: E402
from kernels.backends import get_backend   # noqa: E402
from kernels.backends import warp as BW    # noqa: E402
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
    ap.add_argument("--ahead", type=int, default=MC.PREPARE_AHEAD)
    ap.add_argument("--staged", choices=("cuda", "on", "off"), default="cuda")
    ap.add_argument("--alone", type=int, default=0)
    ap.add_argument("--made", action="store_true")
    ap.add_argument("--lanes", type=int, help="kernels.backends.warp.SUBMIT_LANES")
    ap.add_argument("--streams", type=int, help="kernels.warp_kernels.PIPELINE_STREAMS")
    ap.add_argument("--blockrows", type=int,
                    help="rows a GPU block: kernels.warp_kernels.PREPARED_DESIGNS (a batch made ahead) and "
                         "kernels.pipeline.PIPELINE_DESIGNS")
    a = ap.parse_args()
    U.STAGED = {"cuda": "cuda", "on": True, "off": False}[a.staged]
    if a.lanes:
        BW.SUBMIT_LANES = a.lanes
    if a.streams:
        W.PIPELINE_STREAMS = a.streams
    if a.blockrows:
        W.PREPARED_DESIGNS = P.PIPELINE_DESIGNS = a.blockrows
    MC.QUEUE_AHEAD, MC.PREPARE_PROCESSES, MC.PREPARE_AHEAD = a.queue, a.procs, a.ahead
    be = get_backend(a.backend, a.precision)
    settings = MC.parse_settings({"samples": a.samples, "batch": a.batch, "tolerances": TOLERANCES,
                                  "sensitivity": "none"})
    opts = R.Options(psi_samples=a.psi)
    if a.alone:
        return alone(a, be, settings, opts)
    if a.made:
        return made_first(a, be, settings, opts)
    spent = {"submit": 0.0, "result": 0.0, "read": 0.0, "prepare": 0.0, "prepared": 0}
    submit, read, prepare = T.submit_teeth, W._read, MC.prepare_batch

    def timed_read(handle):
        t = time.perf_counter()
        try:
            return read(handle)
        finally:
            spent["read"] += time.perf_counter() - t

    def timed_prepare(*args, **kw):
        t = time.perf_counter()
        try:
            return prepare(*args, **kw)
        finally:
            spent["prepare"] += time.perf_counter() - t
            spent["prepared"] += 1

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
    W._read = timed_read
    MC.prepare_batch = timed_prepare
    t = time.perf_counter()
    MC.evaluate_rows("mc", NOMINAL, settings, 0, a.samples, be, opts)
    wall = time.perf_counter() - t
    nb = -(-a.samples // a.batch)
    rest = wall - spent["submit"] - spent["result"]
    print(f"{a.backend} {a.precision} staged {a.staged} queue {a.queue} procs {a.procs} ahead {a.ahead}: "
          f"{a.samples / wall:.0f} samples/s; a batch of {a.batch}: {wall / nb:.3f} s, submit "
          f"{spent['submit'] / nb:.3f}, result {spent['result'] / nb:.3f} (of it the reads "
          f"{spent['read'] / nb:.3f}), rest (waits for batches made ahead, loop) {rest / nb:.3f} s; "
          + (f"a batch's host side on its thread {spent['prepare'] / spent['prepared']:.3f} s"
             if spent["prepared"] else "no batch made ahead on a thread"), flush=True)


def made_first(a, be, settings, opts):
    made = [MC.prepare_batch("mc", NOMINAL, settings, j, min(j + a.batch, a.samples), be, opts)
            for j in range(0, a.samples, a.batch)]
    T.submit_teeth(made[0][0], be, made[0][2]).result()
    waits = 0.0
    t = time.perf_counter()
    queued = deque()
    for design, _, prep in made:
        queued.append(T.submit_teeth(design, be, prep))
        while len(queued) > a.queue:
            w = time.perf_counter()
            queued.popleft().result()
            waits += time.perf_counter() - w
    while queued:
        w = time.perf_counter()
        queued.popleft().result()
        waits += time.perf_counter() - w
    wall = time.perf_counter() - t
    print(f"{a.backend} {a.precision} queue {a.queue}, {len(made)} batches made first: {a.samples / wall:.0f} "
          f"samples/s, a batch {wall / len(made):.3f} s (of it in result() {waits / len(made):.3f} s)", flush=True)


def alone(a, be, settings, opts):
    design, errors = MC.gears(NOMINAL, settings, MC.rows("mc", settings, int(NOMINAL.z_circ), 0,
                                                         min(a.batch, a.samples)))
    o = T.gear_options(design, opts)
    prep = W.prepare(T.engagement_rows(design, errors), o, be.precision, cuda=True)   # as on a GPU
    run = lambda stages=None: W.evaluate(None, o, device=be.device, precision=be.precision,
                                         stages=stages, prepared=prep)
    run()
    walls = []
    for _ in range(a.alone):
        t = time.perf_counter()
        run()
        walls.append(time.perf_counter() - t)
    stages = {}
    t = time.perf_counter()
    for hb in prep.blocks:
        one = W.Prepared(order=None, blocks=[hb], opts=prep.opts, precision=prep.precision, n=hb.plan.n)
        W.evaluate(None, o, device=be.device, precision=be.precision, stages=stages, prepared=one)
    clocked = time.perf_counter() - t
    rows = prep.n
    print(f"{a.backend} {a.precision}: one batch of {a.batch} gears ({rows} engagements, "
          f"{len(prep.blocks)} blocks) from its prepared host side: "
          + ", ".join(f"{w:.3f}" for w in walls) + f" s; clocked {clocked:.3f} s: "
          + ", ".join(f"{k} {v:.3f}" for k, v in stages.items()), flush=True)


if __name__ == "__main__":
    main()
