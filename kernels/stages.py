"""Wall-clock seconds of the stages of one kernel evaluation, for benchmarks.

    stages = {}
    warp_kernels.evaluate(design, opts, device, precision, stages=stages)
    # stages == {"inputs": s, "upload": s, "deep": s, "sweep": s, "refine": s, "finish": s, "read": s}

With ``into`` None (the default everywhere) a :class:`StageClock` does nothing and the launches stay
asynchronous; with a dict, each mark waits for the device (``sync``) and adds the seconds since the
previous mark under its name, so the stages add up to the evaluation's time (plus the waits' cost).
"""
from __future__ import annotations

import time


class StageClock:
    def __init__(self, into: dict | None, sync):
        self.into = into
        self.sync = sync
        self.t = time.perf_counter()

    def __call__(self, name: str):
        if self.into is None:
            return
        self.sync()
        t = time.perf_counter()
        self.into[name] = self.into.get(name, 0.0) + (t - self.t)
        self.t = t
