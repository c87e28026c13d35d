"""Host-side inputs of the Warp and OpenCL kernels, built once for both dialects.

    geo, rm, orders, a, b = kernel_inputs(design, np.float32, rm_column=False)

* ``geo`` (n, 27) — kernels.model.Geometry's fields in their order (mm, rad; tooth counts as reals),
  with a 28th column r_m when ``rm_column`` (the OpenCL kernels read r_m from there);
* ``rm`` (n,) — the neutral radius r_m [mm];
* ``orders`` (t,) int32 — the orders n of the wave-generator terms, the cam a_{n_w} = w0 first;
* ``a``, ``b`` (n, t) — their cosine and sine amplitudes [mm].

Where a batch's rows are runs of one gear's engagements (kernels.model.offset_runs: a Monte Carlo
batch, kernels.teeth), ``kernel_inputs(..., compact=True)`` returns them as a :class:`RowRuns`
instead: the arrays once a run and each row's place, which ``RowRuns.expand()`` makes into the tuple
above, bit for bit (a batch made ahead on another thread or process carries a ninth of the bytes).

The rest of the kernels' host side (option checks, launch parameters, result columns, blocks of a
batch and the join of their results) is kernels.pipeline.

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
from dataclasses import dataclass, field

import numpy as np

from . import model as M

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


@dataclass
class RowRuns:
    """:func:`kernel_inputs` of a batch of runs (kernels.model.offset_runs: designs that differ only in
    their place, OFFSET_FIELDS), kept once a run: ``geo`` (r, ncol), ``rm`` (r,), ``a``, ``b`` (r, t)
    the runs' rows (those of each run's first design), ``counts`` (r,) int64 the designs of each run
    (consecutive), ``places`` (n, 4) each design's OFFSET_FIELDS (Geometry's four columns before the
    optional r_m column), ``orders`` (t,) int32; all in the kernels' dtype."""
    geo: np.ndarray
    rm: np.ndarray
    orders: np.ndarray
    a: np.ndarray
    b: np.ndarray
    counts: np.ndarray
    places: np.ndarray
    _run: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def n(self) -> int:
        return self.places.shape[0]

    @property
    def run(self):
        """(n,) int32: each design's run (made once; np.take with it, unlike np.repeat, lets other
        threads run)."""
        if self._run is None:
            self._run = np.repeat(np.arange(self.counts.size, dtype=np.int32), self.counts)
        return self._run

    def rows(self, values):
        """A run's values (r, ...) given to each of its designs: (n, ...)."""
        return np.take(values, self.run, axis=0)

    def column(self, name: str):
        """Geometry column ``name`` (a kernels.model.Geometry field) of every design, (n,)."""
        j = M.Geometry._fields.index(name)
        last = len(M.Geometry._fields) - len(M.OFFSET_FIELDS)
        return self.places[:, j - last] if j >= last else self.rows(self.geo[:, j])

    def expand(self):
        """(geo, rm, orders, a, b) of every design: kernel_inputs(..., compact=False), bit for bit."""
        geo = self.rows(self.geo)
        last = len(M.Geometry._fields)
        geo[:, last - len(M.OFFSET_FIELDS):last] = self.places
        return geo, self.rows(self.rm), self.orders, self.rows(self.a), self.rows(self.b)


def expanded(host):
    """A host tuple (geo, rm, orders, a, b, …) whose first entry may be a :class:`RowRuns` standing
    for the first five (then followed by the rest): the tuple with them expanded."""
    return host[0].expand() + tuple(host[1:]) if isinstance(host[0], RowRuns) else host


def kernel_inputs(design: M.Design, dtype=np.float64, rm_column: bool = False, threads: int | None = None,
                  compact: bool = False):
    """(geo, rm, orders, a, b) of the batch ``design`` in ``dtype`` (see the module docstring);
    ``compact``: a :class:`RowRuns` instead where the batch is runs of one gear's engagements."""
    n = M.batch_size(design)
    runs = M.offset_runs(design)
    if runs is not None:
        # the engagements of one gear (kernels.teeth): its geometry, r_m and wave generator once a
        # run, the engagement's place (Geometry's last four fields, M.OFFSET_FIELDS) row by row
        heads, _ = runs
        g, r, orders, x, y = kernel_inputs(M.take_designs(design, heads), dtype, rm_column, threads)
        places = np.empty((n, len(M.OFFSET_FIELDS)), dtype=dtype)
        for j, name in enumerate(M.OFFSET_FIELDS):
            places[:, j] = np.broadcast_to(np.asarray(getattr(design, name), dtype=float), (n,))
        counts = np.diff(np.append(heads, n))
        found = RowRuns(g, r, orders, x, y, counts, places)
        return found if compact else found.expand()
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


KIN_VALUES = 6     # per order of a wave generator's series: R cos, R sin, T cos, T sin, N cos, N sin


def solve_kinematics(design: M.Design):
    """The batch's exact kinematics solved in float64 once per distinct wave generator: (kin, index) of
    kernels.model.exact_kinematics_unique; None for first-order kinematics. The host side solves them
    once and hands them to :func:`kinematics_inputs` and kernels.pipeline.psi_bounds."""
    return M.exact_kinematics_unique(design) if design.kinematics == "exact" else None


def kinematics_inputs(design: M.Design, dtype=np.float64, solved=None):
    """The exact kinematics (MODEL.md §2.1) of the batch for the kernels, once per wave generator:
    (exact, step, terms, kin, wg).

    * ``exact`` 1 for exact kinematics, 0 for first-order (the kernels then place teeth by the
      harmonics of :func:`kernel_inputs` and read nothing below);
    * ``step``, ``terms``: the series' orders are step·j, j = 0 … terms − 1
      (kernels.kinematics.ExactKinematics.orders);
    * ``kin`` (u, terms · KIN_VALUES) in ``dtype``: row w holds wave generator w's coefficients, column
      KIN_VALUES · j + c the c-th of r_cos, r_sin [mm], t_cos, t_sin, n_cos, n_sin [rad] of order step·j;
    * ``wg`` (n,) int32: each design's wave generator (a row of ``kin``).

    The u distinct wave generators of the batch are solved once each (kernels.model.exact_kinematics_unique):
    a grid over the profile shifts has one. ``solved``: :func:`solve_kinematics` of this batch, if
    already made."""
    n = M.batch_size(design)
    if design.kinematics != "exact":
        return 0, 1, 1, np.zeros((1, KIN_VALUES), dtype=dtype), np.zeros(n, dtype=np.int32)
    kin, index = M.exact_kinematics_unique(design) if solved is None else solved
    table = np.stack([kin.r_cos, kin.r_sin, kin.t_cos, kin.t_sin, kin.n_cos, kin.n_sin], axis=2)
    table = np.ascontiguousarray(table.reshape(kin.n, -1), dtype=dtype)
    return 1, int(kin.step), len(kin.orders), table, np.ascontiguousarray(index, dtype=np.int32)


def kinematics_rows(kinematics, rows: slice):
    """A batch's :func:`kinematics_inputs` cut to its designs ``rows`` (a block of it): only the rows
    of ``kin`` those designs use, ``wg`` renumbered into them, the coefficients unchanged. Both
    dialects' blocked evaluations use it so that the series are solved once per batch, not per block
    (a wave generator's series do not depend on its batch: kernels.kinematics.solve)."""
    exact, step, terms, table, wg = kinematics
    if not exact:
        return exact, step, terms, table, np.ascontiguousarray(wg[rows])
    used, local = np.unique(wg[rows], return_inverse=True)
    return exact, step, terms, np.ascontiguousarray(table[used]), np.ascontiguousarray(
        local.reshape(-1), dtype=np.int32)


def solved_rows(solved, rows):
    """A batch's :func:`solve_kinematics` for its designs ``rows`` (a slice, or indices): the same
    series (every wave generator of the batch), each design's index into them; None stays None."""
    if solved is None:
        return None
    kin, index = solved
    return kin, np.asarray(index)[rows]
