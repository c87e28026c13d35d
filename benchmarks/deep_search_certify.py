"""What the term certificates (kernels/term_bound.PieceCertificate) save in the
deepest-overlap searches (an experiment, not a figure of the table): every Clearance.deepest_overlap
call of reference.evaluate on COUNT designs of the 201 x 201 x 13 benchmark grid (deep_search_record)
is run again without and with certify=term_bound.PieceCertificate, counting each element's point evaluations while it
is searched (c and d, every golden step's point, the middle of the last bracket: a copy of
cycle.pruned_golden's source with counters added), and the end vertices inside the other body of the
pieces that pass their whole-piece bound (where a kernel without the vertices' feature codes would
evaluate the terms once more). Prints the counts per stage and the largest difference of the results
(0 expected). Slow (pure NumPy): about 5 s per design.

    .venv/bin/python benchmarks/deep_search_certify.py [COUNT]
"""
import collections
import inspect
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [HERE, os.path.join(HERE, "..")]

import numpy as np                                   # noqa: E402
from kernels import cycle as C                       # noqa: E402
from kernels import reference as R                  # noqa: E402
from kernels import term_bound as T                 # noqa: E402
from deep_search_record import record               # noqa: E402


def counted_golden():
    """(pruned_golden with counters, counts): counts["points"] the evaluations of searched elements,
    counts["ends"] the end vertices below zero of pieces passing the whole-piece bound."""
    counts = collections.Counter()
    src = inspect.getsource(C.pruned_golden)
    edits = [("    fc, fd = f(c), f(d)\n",
              "    fc, fd = f(c), f(d)\n"
              "    whole = (lipschitz_bound(lo, hi, f_lo, f_hi, scale, slope) < best + PRUNE_MARGIN) & (hi > lo)\n"
              "    COUNTS['points'] += 2 * int(whole.sum())\n"
              "    COUNTS['ends'] += int((whole & (f_lo < 0)).sum() + (whole & (f_hi < 0)).sum())\n"),
             ("        fnew = f(x_new)\n", "        fnew = f(x_new)\n        COUNTS['points'] += int(alive.sum())\n"),
             ("    return np.where(alive, f(0.5 * (a + b)), INF)",
              "    COUNTS['points'] += int(alive.sum())\n    return np.where(alive, f(0.5 * (a + b)), INF)")]
    for old, new in edits:
        assert old in src, old
        src = src.replace(old, new)
    ns = dict(C.__dict__, COUNTS=counts)
    exec(src, ns)
    return ns["pruned_golden"], counts


def main(count):
    batch, calls = record(count)
    golden, counts = counted_golden()
    R.pruned_golden = golden
    table = collections.defaultdict(collections.Counter)
    worst = 0.0
    for stage, cl, psi, start in calls:
        out = []
        for certify in (False, True):
            counts.clear()
            out.append(cl.deepest_overlap(psi, start, certify=T.PieceCertificate if certify else None))
            table[stage]["points", certify] += counts["points"]
            table[stage]["ends", certify] += counts["ends"]
        table[stage]["calls"] += int(np.sum(out[0] < 0.0))
        diff = np.abs(out[0] - out[1])[np.isfinite(out[0])]
        worst = max(worst, float(diff.max(initial=0.0)))
    print(f"{count} designs of the benchmark grid, {len(calls)} calls")
    for stage, t in table.items():
        n = max(t["calls"], 1)
        plain, cert, ends = t["points", False] / n, t["points", True] / n, t["ends", True] / n
        print(f"{stage:7s} {t['calls']:6d} overlapping rows: point evaluations a row {plain:6.1f} -> {cert:6.1f} "
              f"({cert / plain:.3f}); end vertices to evaluate without codes {ends:5.1f} a row")
    print(f"largest |difference| of the results: {worst:.3g} mm")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 12)
