"""Non-dominated designs over chosen objectives (each maximised or minimised).

Library choice, measured here (2-core CPU, 1e6 uniform random points, 3 objectives max/min/max,
front of 92 points, /tmp benchmark script, best of 3 calls in one process; two runs):

* ``moocore.is_nondominated`` 0.3.2: 0.51 s / 0.24 s per call; first call in a process the same;
  ``import moocore`` 0.02 s.
* ``paretoset.paretoset`` 1.2.5 (numba): 0.037 s / 0.058 s per call once compiled, but the first call in
  each process costs 4.0–4.6 s (numba JIT, not cached); 1.16 s with ``use_numba=False``;
  ``import paretoset`` 0.5 s.

``swg pareto`` computes one front per process, so the first-call cost is what a user pays:
moocore (≈0.3 s) is the faster here and is used. paretoset is the fallback if moocore is missing.

Ties follow the libraries (which agree): a point is dominated if another is no worse in every
objective and better in one; of exactly duplicated non-dominated points only the first is kept
(``keep_duplicates=True`` keeps them all: moocore ``keep_weakly=True``, paretoset ``distinct=False``).
Designs with NaN in an objective (not computed) are never on the front.
"""
from __future__ import annotations

import numpy as np


def nondominated(points, maximise, keep_duplicates: bool = False) -> np.ndarray:
    """Boolean mask of the non-dominated rows of ``points`` (n × k); ``maximise``: k booleans."""
    X = np.asarray(points, dtype=float)
    if X.ndim != 2:
        raise ValueError("points must be 2-D (n × objectives)")
    n, k = X.shape
    maximise = [bool(m) for m in np.broadcast_to(np.asarray(maximise, dtype=bool), (k,))]
    out = np.zeros(n, dtype=bool)
    ok = ~np.isnan(X).any(axis=1)
    if not ok.any():
        return out
    Y = X[ok]
    try:
        import moocore
        m = moocore.is_nondominated(Y, maximise=maximise, keep_weakly=keep_duplicates)
    except ImportError:   # pragma: no cover - fallback
        import paretoset
        m = paretoset.paretoset(Y, sense=["max" if s else "min" for s in maximise],
                                distinct=not keep_duplicates)
    out[np.flatnonzero(ok)] = np.asarray(m, dtype=bool)
    return out


def brute_force(points, maximise, keep_duplicates: bool = False) -> np.ndarray:
    """O(n²) reference of :func:`nondominated` (for tests)."""
    X = np.asarray(points, dtype=float).copy()
    sign = np.where(np.asarray(maximise, dtype=bool), -1.0, 1.0)
    X = X * sign                        # all minimised
    n = len(X)
    out = np.zeros(n, dtype=bool)
    for i in range(n):
        if np.isnan(X[i]).any():
            continue
        dominated = False
        for j in range(n):
            if j == i or np.isnan(X[j]).any():
                continue
            if np.all(X[j] <= X[i]) and np.any(X[j] < X[i]):
                dominated = True
                break
            if not keep_duplicates and j < i and np.all(X[j] == X[i]):
                dominated = True       # a later duplicate of a kept point
                break
        out[i] = not dominated
    return out


def front(results, objectives, mask=None, keep_duplicates: bool = False) -> np.ndarray:
    """Flat design indices on the front. ``objectives``: [(query name, maximise)];
    ``mask``: designs allowed (boolean over the grid), e.g. from :func:`explorer.query.where`."""
    cols = np.stack([results.resolve(name).reshape(-1).astype(float) for name, _ in objectives], axis=1)
    allowed = np.ones(results.n_designs, bool) if mask is None else np.asarray(mask).reshape(-1)
    idx = np.flatnonzero(allowed)
    m = nondominated(cols[idx], [mx for _, mx in objectives], keep_duplicates)
    return idx[m]
