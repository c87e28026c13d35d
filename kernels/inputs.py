"""Host-side inputs of the Warp and OpenCL kernels, built once for both dialects.

    geo, rm, orders, a, b = kernel_inputs(design, np.float32, rm_column=False)

* ``geo`` (n, 27) — kernels.model.Geometry's fields in their order (mm, rad; tooth counts as reals),
  with a 28th column r_m when ``rm_column`` (the OpenCL kernels read r_m from there);
* ``rm`` (n,) — the neutral radius r_m [mm];
* ``orders`` (t,) int32 — the orders n of the wave-generator terms, the cam a_{n_w} = w0 first;
* ``a``, ``b`` (n, t) — their cosine and sine amplitudes [mm].

``design_blocks`` and ``concat_results`` cut a batch into the blocks of a pipelined GPU evaluation
and join their results; ``even_blocks`` cuts it into the blocks handed to CPU threads; none of them
ever makes an empty block (the kernels' host code needs at least one design). ``deep_samples``
bounds the overlapping deep samples a block can list.

Everything is computed in float64 (kernels.model) and written once into arrays of ``dtype``, one
column at a time, with no float64 (n, 27) intermediate. A large batch is built in blocks of
BLOCK_DESIGNS, handed to a pool of threads (NumPy's ufuncs release the GIL): for the 525 213 designs
of a 201 × 201 × 13 grid on this project's 2-core machine, 0.07 s in blocks against 0.32–0.57 s in
one piece (the block's temporaries stay in cache). A block's rows are those of the whole batch
computed at once, so the result does not depend on the block size or the number of threads.
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import model as M
from . import reference as R

BLOCK_DESIGNS = 1 << 14     # designs per block (3.5 MB of float64 geometry: the block stays in cache)


def host_threads() -> int:
    """Threads for building inputs: $SWG_HOST_THREADS, else the CPUs this process may use (at most 16)."""
    env = os.environ.get("SWG_HOST_THREADS")
    if env:
        return max(1, int(env))
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:          # pragma: no cover - not Linux
        n = os.cpu_count() or 1
    return max(1, min(16, n))


def _fill(design: M.Design, geo, rm, a, b, rm_column: bool):
    g = M.geometry(design)
    for j, f in enumerate(g):
        geo[:, j] = f
    rm[:] = M.neutral_radius(design)
    if rm_column:
        geo[:, len(g)] = rm
    for j, (_, x, y) in enumerate(M.wave_harmonics(design)):
        a[:, j] = x
        b[:, j] = y


def kernel_inputs(design: M.Design, dtype=np.float64, rm_column: bool = False, threads: int | None = None):
    """(geo, rm, orders, a, b) of the batch ``design`` in ``dtype`` (see the module docstring)."""
    n = M.batch_size(design)
    terms = M.wave_harmonics(design)
    ncol = len(M.Geometry._fields) + int(rm_column)
    geo = np.empty((n, ncol), dtype=dtype)
    rm = np.empty(n, dtype=dtype)
    orders = np.array([int(k) for k, _, _ in terms], dtype=np.int32)
    a = np.empty((n, len(terms)), dtype=dtype)
    b = np.empty((n, len(terms)), dtype=dtype)
    threads = host_threads() if threads is None else max(1, int(threads))
    blocks = -(-n // BLOCK_DESIGNS)
    if blocks <= 1:
        _fill(design, geo, rm, a, b, rm_column)
        return geo, rm, orders, a, b

    def one(j):
        s = slice(j * BLOCK_DESIGNS, min(n, (j + 1) * BLOCK_DESIGNS))
        _fill(M.take_designs(design, s), geo[s], rm[s], a[s], b[s], rm_column)

    if threads == 1:
        for j in range(blocks):
            one(j)
    else:
        with ThreadPoolExecutor(min(threads, blocks)) as ex:
            list(ex.map(one, range(blocks)))
    return geo, rm, orders, a, b


def even_blocks(n: int, parts: int) -> list[slice]:
    """Consecutive slices covering designs 0..n: ``min(parts, n)`` of them, their sizes differing by at
    most one, none empty (n designs never make more than n blocks)."""
    n, parts = int(n), max(1, int(parts))
    if n < 1:
        raise ValueError(f"a batch of {n} designs has no block")
    k = min(parts, n)
    q, r = divmod(n, k)
    edges = [j * q + min(j, r) for j in range(k + 1)]
    return [slice(a, b) for a, b in zip(edges[:-1], edges[1:])]


def design_blocks(design: M.Design, block: int):
    """The batch ``design`` as consecutive sub-batches of at most ``block`` (≥ 1) designs (a pipelined
    evaluation's blocks, in order), none empty."""
    n = M.batch_size(design)
    block = int(block)
    if block < 1:
        raise ValueError(f"block must be ≥ 1 design (got {block})")
    for j in range(0, n, block):
        yield M.take_designs(design, slice(j, min(n, j + block)))


def concat_results(parts: list) -> dict | tuple | np.ndarray:
    """The results of consecutive blocks as the result of the whole batch: dicts of arrays key by key,
    tuples of arrays item by item, or arrays (concatenated along the designs)."""
    if not parts:
        raise ValueError("no block to join")
    if isinstance(parts[0], dict):
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    if isinstance(parts[0], tuple):
        return tuple(np.concatenate([p[j] for p in parts]) for j in range(len(parts[0])))
    return np.concatenate(parts)


def deep_samples(half, n_psi: int) -> int:
    """Deep samples (every reference.DEEP_STRIDE-th of ``n_psi``) that the kernels evaluate for
    designs whose flags ``half`` (n,) say which are swept over their half ψ ≥ 0 (from sample
    n_psi // 2): the size of the list of overlapping ones, and of the launch that searches them.
    One int32 index per sample: a block must hold fewer than 2^31 (ValueError otherwise)."""
    cols = (int(n_psi) - 1) // R.DEEP_STRIDE + 1
    j0 = (int(n_psi) // 2 + R.DEEP_STRIDE - 1) // R.DEEP_STRIDE     # a half sweep's first column
    half = np.asarray(half)
    n_half = int(np.count_nonzero(half))
    total = (half.size - n_half) * cols + n_half * max(0, cols - j0)
    if half.size * cols >= 1 << 31:
        raise ValueError(f"a block of {half.size} designs x {cols} deep samples is too large for int32 "
                         "indices; evaluate it in smaller blocks")
    return total
