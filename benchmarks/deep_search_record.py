"""The deepest-overlap calls of one reference.evaluate, recorded for the experiments that replay them
(benchmarks/deep_search_profile.py, deep_search_witness.py): COUNT designs drawn (seed 1) from the
201 x 201 x 13 benchmark grid, and every Clearance.deepest_overlap call with its stage ("sweep": the
deep samples of pruned_sweep, "refine": the gap's refinement, "other"), the Clearance, ψ (n, 1) and
the start value (n, 1) or None. The placement a call is given is not kept (it equals
Clearance.placement(ψ), which the replays compute)."""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [HERE, os.path.join(HERE, "..")]

import numpy as np                                   # noqa: E402
from kernels import reference as R                  # noqa: E402
from kernels_speed import grid_design, subset       # noqa: E402


def record(count: int):
    """(batch, calls): the designs and the list of (stage, Clearance, psi, start) of their evaluation."""
    rng = np.random.default_rng(1)
    batch = subset(grid_design(201, 201, 13), np.sort(rng.choice(201 * 201 * 13, count, replace=False)))
    calls, stage = [], ["other"]
    f0 = R.Clearance.deepest_overlap

    def recorded(self, psi, best=None, pl=None):
        calls.append((stage[0], self, np.broadcast_to(psi, (self.n, 1)).copy(),
                      None if best is None else np.broadcast_to(best, (self.n, 1)).copy()))
        return f0(self, psi, best, pl)

    def tagged(name, label):
        f = getattr(R, name)

        def g(*a, **k):
            old = stage[0]
            stage[0] = label
            try:
                return f(*a, **k)
            finally:
                stage[0] = old
        return f, g

    saved = {name: tagged(name, label) for name, label in (("refine_gap", "refine"), ("pruned_sweep", "sweep"))}
    R.Clearance.deepest_overlap = recorded
    for name, (_, g) in saved.items():
        setattr(R, name, g)
    try:
        R.evaluate(batch)
    finally:
        R.Clearance.deepest_overlap = f0
        for name, (f, _) in saved.items():
            setattr(R, name, f)
    return batch, calls
