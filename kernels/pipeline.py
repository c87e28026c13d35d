"""The host side of the kernels, written once for both dialects (Warp: kernels/warp_kernels.py; OpenCL:
kernels/opencl_kernels.py with the sources of kernels/opencl/): what one evaluation asks of the kernels
and what it gets back. Each dialect keeps only its own allocate / upload / launch / read.

    plan = launch_plan(design, opts)        # options checked (ValueError naming the option), then
                                            # every launch parameter computed once
    ... allocate, upload kernels.inputs.kernel_inputs(design, dtype), launch with plan's values ...
    result = collect(out, engaged)          # the read-back arrays as reference.evaluate's dict
    evaluate_in_blocks(design, launch, collect_block, block, gpu, stages)   # a batch in blocks
    launch_in_blocks(...).result()          # the same, its reads left for later (the next batch queued first)

The layout the kernels write, shared by both dialects:

* ``out`` (n, len(RESULT_COLUMNS)): RESULT_COLUMNS in order (mm, rad; ``feasible`` 1 or 0);
* ``engaged`` (n, len(opts.engaged_thresholds)): reference.evaluate's ``engaged_teeth``;
* candidates and their refinements (n, CANDIDATE_SLOTS): column ``MAX_CANDIDATES · metric + c`` holds
  candidate c of metric ``reference.METRICS[metric]`` (h_RG, h_GR, the swept gap), its sample index
  −1 where there are fewer;
* the deep samples (n, deep_columns, DEEP_VALUES): the deepened gap, then h_RG, h_GR and the candidate
  gap at every reference.DEEP_STRIDE-th sample.

Rules on ψ samples, each defined once: the default (721) is ``reference.Options.psi_samples``; the
kernels need at least MIN_PSI_SAMPLES (:func:`check_psi_samples`; their step is P / (k − 1)); the
studies and the CLI ask for at least 16 and at most kernels.model.MAX_PSI_SAMPLES (explorer/).

Also here: the blocks of a batch (:func:`design_blocks`, :func:`even_blocks`), the join of their
results (:func:`concat_results`), the bound on the overlapping deep samples a block lists
(:func:`deep_samples`) and the stage timer of benchmarks (:class:`StageClock`). None of them ever makes
an empty block (the kernels' host code needs at least one design).

Imports NumPy and kernels.inputs / model / reference / backends.base only.
"""
from __future__ import annotations

import contextlib
import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields, replace

import numpy as np

from . import inputs as I
from . import model as M
from . import reference as R
from .backends.base import DTYPES

MIN_PSI_SAMPLES = 2        # the kernels' sweep steps by P / (k − 1)
MAX_CANDIDATES = 3         # the kernels keep the three best local minima of each metric
CANDIDATE_SLOTS = len(R.METRICS) * MAX_CANDIDATES      # 9: (n, 9) candidates and refinements
DEEP_VALUES = 4            # per deep sample: deepened gap, h_RG, h_GR, candidate gap
RESULT_COLUMNS = ("min_h_rg", "psi_h_rg", "min_h_gr", "psi_h_gr", "min_gap", "psi_gap", "backlash",
                  "radial_major_tip", "radial_major_root", "radial_minor_tip", "feasible")
PIPELINE_DESIGNS = 1 << 17     # designs per block of a pipelined evaluation on a GPU


def dtype(precision: str):
    """The NumPy scalar type of ``precision`` (kernels.backends.base.DTYPES); ValueError naming the
    precisions otherwise."""
    try:
        return DTYPES[precision]
    except (KeyError, TypeError):
        raise ValueError(f"precision must be one of {sorted(DTYPES)} (got {precision!r})") from None


def check_psi_samples(k, name: str = "psi_samples") -> int:
    """``k`` as an int, if the kernels can sweep that many ψ samples (at least MIN_PSI_SAMPLES);
    ValueError naming ``name`` otherwise."""
    k = int(k)
    if k < MIN_PSI_SAMPLES:
        raise ValueError(f"{name} must be at least {MIN_PSI_SAMPLES} (got {k})")
    return k


def check_options(opts: R.Options | None) -> R.Options:
    """``opts`` (None: reference.Options()) if the kernels can evaluate with it, else ValueError naming
    the option: ``psi_samples`` at least MIN_PSI_SAMPLES, ``refine_candidates`` 1 … MAX_CANDIDATES,
    ``psi_tol`` [rad] positive and finite, ``group_size`` a whole number ≥ 1 or a sequence of such."""
    opts = opts or R.Options()
    check_psi_samples(opts.psi_samples)
    cand = int(opts.refine_candidates)
    if not 1 <= cand <= MAX_CANDIDATES:
        raise ValueError(f"refine_candidates must be 1, 2 or 3 for the kernels (got {cand})")
    tol = float(opts.psi_tol)
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"psi_tol must be a positive number of radians (got {opts.psi_tol!r})")
    R.check_group_size(opts.group_size)
    return opts


def same_options(a: R.Options, b: R.Options) -> bool:
    """Whether two reference.Options ask for the same evaluation (field by field; arrays by value)."""
    if a is b:
        return True
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not np.array_equal(np.asarray(x), np.asarray(y)):
                return False
        elif x != y:
            return False
    return True


@dataclass(frozen=True)
class LaunchPlan:
    """The parameters of one block's kernels, from (design, opts). Angles in rad, lengths in mm.

    n: designs; n_psi: ψ samples over [−period/2, period/2]; step: period / (n_psi − 1);
    iters: golden-section steps of the refinement (reference.golden_iterations); thresholds (t,)
    float64: the engaged-teeth thresholds; candidates: refined candidates per metric;
    symmetric (n,) int32: mirror-symmetric cycles (kernels.model.symmetric_flags: minima reported
    at +|ψ|); half (n,) int32: those swept over their half ψ ≥ 0 (symmetric and opts.mirror);
    deep_columns: the deep samples of a design (every reference.DEEP_STRIDE-th); deep_active: the
    upper bound on the overlapping ones listed (:func:`deep_samples`); minor: ψ of the minor axis
    (π / waves); margins: (h_RG, h_GR, gap) of feasibility."""
    n: int
    n_psi: int
    period: float
    step: float
    iters: int
    thresholds: np.ndarray
    candidates: int
    symmetric: np.ndarray
    half: np.ndarray
    deep_columns: int
    deep_active: int
    minor: float
    margins: tuple


def launch_plan(design: M.Design, opts: R.Options | None) -> LaunchPlan:
    """The :class:`LaunchPlan` of the batch ``design`` under ``opts`` (checked: :func:`check_options`)."""
    opts = check_options(opts)
    n = M.batch_size(design)
    k = int(opts.psi_samples)
    period = float(M.cycle_period(design) if opts.period is None else opts.period)
    step = period / (k - 1)
    symmetric = M.symmetric_flags(design, n) if n else np.zeros(0, dtype=np.int32)
    half = np.ascontiguousarray(symmetric * np.int32(bool(opts.mirror)))
    return LaunchPlan(
        n=n, n_psi=k, period=period, step=step, iters=R.golden_iterations(step, opts.psi_tol),
        thresholds=np.asarray(opts.engaged_thresholds, dtype=float).reshape(-1),
        candidates=int(opts.refine_candidates), symmetric=symmetric, half=half,
        deep_columns=(k - 1) // R.DEEP_STRIDE + 1, deep_active=deep_samples(half, k),
        minor=math.pi / int(design.waves),
        margins=(opts.margin_h_rg, opts.margin_h_gr, opts.margin_gap))


def psi_bounds(design: M.Design, opts: R.Options, dtype=np.float64, solved=None) -> np.ndarray:
    """The ψ-Lipschitz bound L [mm/rad] (n,) of each design for a pruned sweep (reference.psi_lipschitz,
    computed in float64 and rounded up into ``dtype``, so that a float32 L is never below it); zeros
    when ``opts.prune`` is off (the kernels then read none). ``solved``: the batch's exact kinematics
    (kernels.inputs.solve_kinematics), if already solved (None: solved here).

    The engagements of one gear (kernels.model.offset_runs: designs that differ only in their place)
    with one ψ_centre share one L, that of the gear at the largest |cs_turn| and |cs_shift| of
    them (:func:`worst_places`): L depends on the place through those two and |ψ_centre| alone, and
    grows with each (kernels.psi_bound, D), so it bounds every one of them."""
    n = M.batch_size(design)
    if not opts.prune or n == 0:
        return np.zeros(n, dtype=dtype)
    if solved is None:
        solved = I.solve_kinematics(design)
    worst = worst_places(design)
    if worst is not None:
        rep, first, label = worst
        lip = _lipschitz(rep, opts.period, I.solved_rows(solved, first))[label]
    else:
        lip = _lipschitz(design, opts.period, solved)
    out = lip.astype(dtype)
    low = out.astype(np.float64) < lip
    out[low] = np.nextafter(out[low], dtype(np.inf))
    return np.ascontiguousarray(out)


def _lipschitz(design: M.Design, period, solved) -> np.ndarray:
    """reference.psi_lipschitz (n,) float64 of a batch, in blocks on the host's cores (NumPy releases
    the GIL; the host side of a GPU evaluation): each L is an upper bound whichever designs share
    its block, and no result depends on it."""
    n = M.batch_size(design)
    blocks = even_blocks(n, -(-n // I.BLOCK_DESIGNS))
    threads = min(I.host_threads(), len(blocks))
    one = lambda s: R.psi_lipschitz(M.take_designs(design, s), period, I.solved_rows(solved, s))
    if threads > 1:
        with ThreadPoolExecutor(threads) as ex:
            return np.concatenate(list(ex.map(one, blocks)))
    return R.psi_lipschitz(design, period, solved)


def worst_places(design: M.Design):
    """(rep, first, label): one design per (run of kernels.model.offset_runs, ψ_centre) of the batch,
    ``rep`` (u designs: the first of each, ``first`` (u,), its cs_turn the largest |cs_turn| and its
    cs_shift_x the largest |(cs_shift_x, cs_shift_y)| of the pair's designs, cs_shift_y 0), ``label``
    (n,) each design's; None where the batch has no such runs or that would not halve it."""
    runs = M.offset_runs(design)
    if runs is None:
        return None
    n = M.batch_size(design)
    vec = lambda name: np.broadcast_to(np.asarray(getattr(design, name), dtype=float), (n,))
    first, label = M.run_labels(runs[1], vec("psi_centre"))
    u = first.size
    if 2 * u > n:
        return None
    turn = np.zeros(u)
    np.maximum.at(turn, label, np.abs(vec("cs_turn")))
    shift = np.zeros(u)
    np.maximum.at(shift, label, np.hypot(vec("cs_shift_x"), vec("cs_shift_y")))
    rep = M.take_designs(design, first).with_(cs_turn=turn, cs_shift_x=shift, cs_shift_y=np.zeros(u))
    return rep, first, label


def psi_rows(psi, n: int) -> np.ndarray:
    """ψ [rad] of a sweep of ``n`` designs as a float64 array (1, k) (the same samples for every design:
    ``psi`` of shape (k,) or (1, k)) or (n, k) (a row per design); ValueError otherwise."""
    psi = np.asarray(psi, dtype=float)
    if psi.ndim == 1:
        psi = psi[None, :]
    if psi.ndim != 2 or psi.shape[0] not in (1, n):
        raise ValueError(f"psi must have shape (k,), (1, k) or ({n}, k) (got {psi.shape})")
    return psi


def collect(out: np.ndarray, engaged: np.ndarray) -> dict:
    """reference.evaluate's dict from the arrays the kernels wrote: ``out`` (n, len(RESULT_COLUMNS))
    and ``engaged`` (n, t), any float dtype; float64 arrays, ``feasible`` bool."""
    o = np.asarray(out).astype(np.float64)
    res = {name: o[:, j] for j, name in enumerate(RESULT_COLUMNS[:-1])}
    res["engaged_teeth"] = np.asarray(engaged).astype(np.float64)
    res["feasible"] = o[:, len(RESULT_COLUMNS) - 1] > 0.5
    return res


class Launched:
    """A batch's blocks queued by :func:`launch_in_blocks`, not yet read: :meth:`result` reads them
    back in order (waits for each, under its scope) and joins them. Read once."""

    def __init__(self, pending, collect_block, within=None, join=None):
        self._pending, self._collect, self._within, self._join = pending, collect_block, within, join

    def result(self):
        """The batch's results: ``collect_block`` of each block, joined (:func:`concat_results`; then
        ``join`` of that, if given)."""
        if self._pending is None:
            raise RuntimeError("Launched.result: already read")
        pending, self._pending = self._pending, None
        if self._within is None:                 # one block: on the caller's stream
            got = self._collect(pending[0])
        else:
            got = []
            for q, h in enumerate(pending):
                with self._within(q):
                    got.append(self._collect(h))
            got = concat_results(got)
        return got if self._join is None else self._join(got)


def launch_in_blocks(design: M.Design, launch, collect_block, block: int | None = None,
                     gpu: bool = False, stages: dict | None = None, scope=None, parts=None,
                     join=None) -> Launched:
    """:func:`evaluate_in_blocks`' launches only: every block queued, nothing read; the
    :class:`Launched` whose ``result()`` reads them (so that a caller can queue the next batch
    first: explorer.montecarlo). ``join``: a function of the joined results that ``result()``
    returns instead (kernels.pipeline.collect of the arrays, say)."""
    if parts is None:
        n = M.batch_size(design)
        if block is None:
            block = PIPELINE_DESIGNS if (gpu and stages is None) else n
        block = max(1, int(block))
        if n <= block:
            return Launched([launch(design, stages)], collect_block, join=join)
        parts = design_blocks(design, block)
    elif len(parts) == 1:
        return Launched([launch(parts[0], stages)], collect_block, join=join)
    within = scope or (lambda q: contextlib.nullcontext())
    pending = []
    for q, part in enumerate(parts):
        with within(q):
            pending.append(launch(part, None))
    return Launched(pending, collect_block, within, join)


def evaluate_in_blocks(design: M.Design, launch, collect_block, block: int | None = None,
                       gpu: bool = False, stages: dict | None = None, scope=None, parts=None) -> dict:
    """reference.evaluate's dict of the batch ``design``, from a dialect's ``launch(part, stages)`` (one
    block's work queued; returns a handle) and ``collect_block(handle)`` (waits for it; its dict, or
    a tuple of arrays, joined item by item: :func:`concat_results`).

    A batch larger than ``block`` designs (None: PIPELINE_DESIGNS on a GPU unless ``stages`` are
    timed, else the whole batch) is launched block after block, then collected in order, so that
    the host builds a block's inputs while the device runs the ones before; a design's result does
    not depend on its block. ``stages`` (a dict, kernels.pipeline.StageClock) is timed on a one-block
    evaluation only. ``scope``: None, or a function q → context manager under which block q is
    launched and collected (Warp's CUDA streams), called only when there are several blocks.
    ``parts``: the blocks already made (a list; each handed to ``launch`` in turn), instead of
    ``design``'s blocks of ``block`` designs (``design`` and ``block`` are then not read).
    :func:`launch_in_blocks` then ``result()``."""
    return launch_in_blocks(design, launch, collect_block, block, gpu, stages, scope, parts).result()


# ---------------------------------------------------------------------- blocks of a batch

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


# ---------------------------------------------------------------------- shared kinematics

PLACEMENT_VALUES = 10      # a placement table entry: reference.Placement's fields in their order
SHARE_KINEMATICS = True    # False: every design places its own teeth at every sample (for comparisons)
TABLE_BYTES = 1 << 26      # the largest placement table a block makes (else each design places its own)


def host_motions(host, n_psi: int, itemsize: int):
    """:func:`motions` of a block's host tuple (geo, rm, orders, a, b, kinematics), or of
    (kernels.inputs.RowRuns, kinematics): the same motions, from the runs' columns (the geometry of
    every row not made)."""
    if not isinstance(host[0], I.RowRuns):
        geo, rm, _, a, b, kin = host
        return motions(geo, rm, a, b, kin, n_psi, itemsize)
    rr, kin = host
    ab = (None, None) if kin[0] else (rr.rows(rr.a), rr.rows(rr.b))
    return _motions(rr.column("z_r"), rr.column("z_g"), rr.column("psi_c"), rr.rows(rr.rm), *ab, kin,
                    n_psi, itemsize)


def motions(geo, rm, a, b, kinematics, n_psi: int, itemsize: int):
    """The motions of a block for the kernels' placement table (issue 20, shared kinematics): what
    reference.Clearance.motions finds, from the kernels' own inputs (kernels.inputs: ``geo`` (n, ≥ 27),
    ``rm`` (n,), the harmonics ``a``, ``b`` (n, t), the ``kinematics`` tuple of kinematics_inputs):
    designs with the same wave generator (its row of the series, exact kinematics; its harmonics,
    first-order), r_m, Z_R, Z_G and ψ_centre place their teeth alike at every ψ. Compared in the
    kernels' dtype, so designs of one motion have the same inputs to the placement, bit for bit.

    Returns (first, index): ``first`` (u,) int32 the first design of each motion, ``index`` (n,) int32
    each design's motion; or None where a table would not pay: fewer than two designs a motion on
    average (a batch of random designs; a Monte Carlo batch has two motions a sample, one per lobe,
    for its Z_G · n_w engagements), or a table of u × n_psi × PLACEMENT_VALUES entries of
    ``itemsize`` bytes over TABLE_BYTES."""
    f = M.Geometry._fields
    return _motions(geo[:, f.index("z_r")], geo[:, f.index("z_g")], geo[:, f.index("psi_c")], rm, a, b,
                    kinematics, n_psi, itemsize)


def _motions(z_r, z_g, psi_c, rm, a, b, kinematics, n_psi: int, itemsize: int):
    """:func:`motions` from the geometry's columns z_r, z_g, psi_c (n,) (a, b unread for exact kinematics)."""
    n = z_r.shape[0]
    exact, _, _, _, wg = kinematics
    key = np.column_stack([z_r, z_g, rm] + ([wg.astype(z_r.dtype)] if exact else [a, b]))
    new = np.ones(n, dtype=bool)
    new[1:] = (key[1:] != key[:-1]).any(axis=1)
    if n > 3 and 2 * np.count_nonzero(new) <= n:
        # runs of one gear's engagements (a Monte Carlo batch): the pairs (run, ψ_centre), then
        # those of equal keys as one motion
        pair_first, pair = M.run_labels(np.cumsum(new) - 1, psi_c)
        same, pair_motion = M.unique_rows(np.column_stack([key[pair_first], psi_c[pair_first]]))
        first = np.full(same.size, n, dtype=np.int64)
        np.minimum.at(first, pair_motion, pair_first)
        index = pair_motion[pair]
    else:
        first, index = M.unique_rows(np.column_stack([key, psi_c]))
    u = first.size
    if 2 * u > n or u * int(n_psi) * PLACEMENT_VALUES * int(itemsize) > TABLE_BYTES:
        return None
    return first.astype(np.int32), np.asarray(index, dtype=np.int32).reshape(-1)


# ---------------------------------------------------------------------- designs of one wave generator side by side

GROUP_WAVES = "gpu"      # "gpu": a GPU evaluates a batch in wave_order; True: every device; False: none


def group_waves(gpu: bool) -> bool:
    """Whether a dialect's evaluate puts the batch in :func:`wave_order` first (GROUP_WAVES)."""
    return GROUP_WAVES is True or (GROUP_WAVES == "gpu" and bool(gpu))


def row_groups(design: M.Design, opts: R.Options):
    """The group of each row of the batch (n,) int64 under ``opts.group_size`` (reference.group_labels:
    g consecutive rows a group, or groups of the sizes given), None for groups of one or without
    ``opts.prune`` (no group bounds). ValueError naming ``group_size`` for a bad one."""
    group = R.group_labels(opts.group_size, M.batch_size(design))
    return group if opts.prune else None


def block_options(opts: R.Options, n: int, rows: slice) -> R.Options:
    """The options for the rows ``rows`` (a slice) of a batch of ``n`` evaluated as a batch of their
    own: ``opts`` with its group_size (reference.group_labels of the batch) given as the sizes of
    the runs of groups among those rows, so that a block never joins rows of two groups (a group that
    the block cuts is two groups, each part's bounds valid for it); ``opts`` itself without groups."""
    group = R.group_labels(opts.group_size, n)
    runs = None if group is None else R.group_runs(group[rows])
    return opts if runs is None else replace(opts, group_size=tuple(int(v) for v in np.diff(runs[0])))


def block_runs(design: M.Design, opts: R.Options, group=None):
    """The runs of a block's groups (reference.group_runs: (run_first, run), or None without groups):
    ``group`` the block's rows of :func:`row_groups` of the whole batch, None for the block taken as
    a batch of its own (``design`` under ``opts``)."""
    return R.group_runs(row_groups(design, opts) if group is None else group)


def wave_order(design: M.Design, solved=None):
    """A permutation (n,) of the batch that puts the designs of each wave generator next to each
    other (exact kinematics: the batch's kernels.inputs.solve_kinematics ``solved``, its index; else
    r_m and the harmonics of kernels.model.wave_harmonics), the wave generators in the order of their
    first design and the designs of one in their order; None where they already are so (a grid whose
    w0 varies slowest; a Monte Carlo batch, each sample's engagements one after the other) or n < 3.

    A GPU runs 32 neighbouring designs in lockstep, as long as the slowest: a study's grid in C order
    has w0 varying fastest, so each warp mixed every wave generator (and their different overlaps,
    prunings and searches); grouped, a warp holds neighbouring profile shifts of one wave generator.
    No result depends on the order (each design's evaluation is its own; the motions' tables, the
    ψ-Lipschitz bounds and the listed searches are upper bounds or cells of their own). (Grouping a
    Monte Carlo batch's engagements by lobe as well ran 10 % slower on an H200: its host work.)"""
    n = M.batch_size(design)
    if n < 3:
        return None
    if solved is not None:
        index = np.asarray(solved[1]).reshape(-1)
        first = np.full(int(index.max()) + 1, n)
        np.minimum.at(first, index, np.arange(n))
        index = np.cumsum(first < n)[index] - 1           # the wave generators present, densely
        first = first[first < n]
    else:
        vec = lambda x: np.broadcast_to(np.asarray(x, dtype=float), (n,))
        cols = [vec(M.neutral_radius(design))]
        for _, a, b in M.wave_harmonics(design):
            cols += [vec(a), vec(b)]
        first, index = M.unique_rows(np.column_stack(cols))
    if first.size < 2:
        return None
    rank = np.empty(first.size, dtype=np.int64)
    rank[np.argsort(first)] = np.arange(first.size)
    label = rank[index]
    if bool((np.diff(label) >= 0).all()):
        return None
    small = np.int16 if first.size < 1 << 15 else np.int64     # a stable sort of int16 is a radix sort
    return np.argsort(label.astype(small), kind="stable")


def in_order(result: dict, order) -> dict:
    """The results of the batch taken in ``order`` (:func:`wave_order`), put back in the batch's order."""
    out = {}
    for k, v in result.items():
        w = np.empty_like(v)
        w[order] = v
        out[k] = w
    return out


# ---------------------------------------------------------------------- stage timer

class StageClock:
    """Wall-clock seconds of the stages of one kernel evaluation, for benchmarks.

        stages = {}
        warp_kernels.evaluate(design, opts, device, precision, stages=stages)
        # stages == {"inputs": s, "upload": s, "kinematics": s, "deep": s, "sweep": s, "refine": s,
        #            "finish": s, "read": s}        ("kinematics": the placement table, if any)

    With ``into`` None (the default everywhere) the clock does nothing and the launches stay
    asynchronous; with a dict, each mark waits for the device (``sync``) and adds the seconds since
    the previous mark under its name, so the stages add up to the evaluation's time (plus the waits'
    cost)."""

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
