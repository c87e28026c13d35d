"""NVIDIA Warp translation of the clearance reference (``kernels/reference.py``), host side: the device
code (one ``@wp.func`` per reference function, with the same names, so that the two read side by side)
is the package ``kernels/warp/``, built once per precision by :func:`build`.

One kernel, ``sweep_kernel``, evaluates for every (design, ψ) pair of a block the three values of
``reference.Clearance.sweep``: h_RG, h_GR and gap_c (the candidate-point gap, the minimum over every
candidate point of ``Clearance.gap_candidates``; the deepest-overlap search of ``Clearance.gap`` is not
part of it). :func:`sweep` is the host entry point. :func:`evaluate` is ``reference.evaluate`` in
six kernels: ``evaluate_deep_kernel`` (one thread per (design, DEEP_STRIDE-th sample): the candidates
there, the overlapping samples listed), ``evaluate_ceiling_kernel`` (one per design: the ceiling its
deepest-overlap searches start from, reference.deep_ceiling), ``evaluate_overlap_kernel`` (one thread
per listed sample: the deepest overlap there), ``evaluate_sweep_kernel`` (one thread per design: the streamed sweep, its
candidates, the engaged teeth), ``evaluate_refine_kernel`` (one thread per (refinement task, design)) and
``evaluate_finish_kernel`` (one per design: best candidates, backlash, radial clearances, feasible);
with ``Options.prune`` (the default) the sweep kernel skips the fine samples reference.pruned_sweep
skips and the refinement kernel leaves unrefined a candidate that cannot be the best, both from the
per-design ψ-Lipschitz bound of kernels.pipeline.psi_bounds;
on a GPU a large batch in blocks queued on CUDA streams in turn (``evaluate_launch`` /
``evaluate_collect``), the host building one block's inputs while the GPU runs the others.

Inputs of the kernel. The derived geometry (``kernels.model.Geometry``, 27 fields, tooth counts
included as ``z_r``/``z_g``) is computed on the host in float64 by ``kernels.model.geometry`` and passed
as one (n_designs, 27) array in the kernel's precision; the kernel copies a row into a ``Geometry``
struct. So the tooth counts are per design. Also per design: the neutral radius r_m (n,); and ψ
(n, k) (a shared ψ of shape (k,) is broadcast by the host). The wave generators come in one ``Wave``
struct (kernels/warp/placement.py): for first-order kinematics the harmonics, orders (n_terms,) int32
and a, b (n, n_terms); for exact kinematics (the default, MODEL.md §2.1) the Fourier series of
kernels.inputs.kinematics_inputs, solved on the host once per distinct wave generator of the launch
(one for a grid over the profile shifts) and indexed per design. Outputs: three (n, k) arrays. The
evaluation shares the kinematics of designs with one motion (kernels.pipeline.motions: the same wave
generator, r_m, tooth counts and ψ_centre; a grid over the profile shifts): placement_table_kernel
computes each motion's placement at every sample of the sweep once, and the deep samples and the sweep
read it (sample_placement), each design adding its own shift.

Precision. The device code is built once per scalar type (float32, float64) by factories closed over
that type (Warp closures; every literal is cast to the scalar type). The float32 build keeps the
reference's cancellation-free forms (``point_distance``, ``flex_to_circ``'s r − r_m − 2 r sin², the
involute angle of ``roll_involute``) and takes the geometry from float64 on the host, but it carries
ABSOLUTE polar radii (d, r_aG, ...) in float32, where one step is 1.9 nm at 20 mm and 15 nm at 160 mm.
Against the float64 NumPy reference (tests/test_warp_kernels.py, device "cpu"), float64 agrees to about
1e-14 mm and float32 to a few hundredths of a µm (tested bounds: 0.02 µm on the sweep, 0.03 µm +
2.5e-7 r_G on the whole evaluation); the measured figures are in BENCHMARKS.md, "Warp kernel accuracy
(moved from warp_kernels.py)".

Warp is imported lazily (on the first call that needs it): importing this module imports NumPy
only. If WARP_CACHE_PATH is not set, the kernel cache goes to the project's cache directory
(kernels.cache), else to a per-user temporary directory.
"""
# (no ``from __future__ import annotations``: Warp evaluates the annotations of the closures below)
import contextlib
import os
import tempfile
from dataclasses import dataclass

import numpy as np

from . import model as M
from .inputs import (RowRuns, expanded, kernel_inputs, kinematics_inputs, kinematics_rows, solve_kinematics,
                     solved_rows)
from .warp_uploads import Uploads

__all__ = ["sweep", "build", "GEOMETRY_FIELDS"]

GEOMETRY_FIELDS = M.Geometry._fields
_BUILT: dict = {}


def _warp():
    """Import and initialise Warp (kernel cache in a writable per-user directory)."""
    import warp as wp

    try:
        from warp._src import context as _ctx
        initialised = _ctx.runtime is not None
    except Exception:  # pragma: no cover - private layout changed
        initialised = False
    if not initialised:
        if not os.environ.get("SWG_VERBOSE"):              # no banner on stdout (JSON output)
            wp.config.log_level = wp.LOG_WARNING
        if "WARP_CACHE_PATH" not in os.environ and wp.config.kernel_cache_dir is None:
            try:
                from .cache import cache_dir
                path = os.path.join(cache_dir(), "warp")
            except Exception:  # noqa: BLE001 - fall back to the temporary directory
                path = os.path.join(tempfile.gettempdir(), f"swg-warp-{os.getuid()}")
            os.makedirs(path, exist_ok=True)
            wp.config.kernel_cache_dir = path
        _init_quietly(wp)
    return wp


def _init_quietly(wp):
    """wp.init() with the native library's 'no CUDA driver' notice (printed on a machine without a
    GPU, straight to file descriptor 2) kept off stderr; anything else it prints passes through."""
    import sys
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        wp.init()
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        sys.stderr.flush()
        saved = os.dup(fd)
        os.dup2(tmp.fileno(), fd)
        try:
            wp.init()
        finally:
            os.dup2(saved, fd)
            os.close(saved)
        tmp.seek(0)
        text = tmp.read().decode(errors="replace")
    rest = [ln for ln in text.splitlines() if "Could not find or load the NVIDIA CUDA driver" not in ln]
    if rest:
        print("\n".join(rest), file=sys.stderr)


def build(precision: str = "float64"):
    """The Warp device code for one scalar type, built on first use (kernels.warp.make); returns a
    namespace (``types.SimpleNamespace``) holding every ``wp.func``, the structs, the kernels
    (``sweep_kernel``, ``evaluate_*_kernel``, ...) and ``real``, the scalar type."""
    if precision in _BUILT:
        return _BUILT[precision]
    wp = _warp()
    if precision == "float64":
        real = wp.float64
    elif precision == "float32":
        real = wp.float32
    else:
        raise ValueError(f"precision must be 'float32' or 'float64' (got {precision!r})")
    ns = _make(wp, real)
    if os.environ.get("SWG_WARP_FAST_MATH") == "1":
        # a knob for benchmarks: CUDA's fast math (approximate sin, cos, division and square root,
        # denormals flushed) in every kernel; Warp hashes the option, so its cache keeps both builds
        # (set_module_options drops the module's hash computed when the kernel was made; an option
        # written into the module's dict alone left the default build running, measured 2026-12-23)
        for name, obj in vars(ns).items():
            if name.endswith("_kernel"):
                wp.set_module_options({"fast_math": True}, module=obj.module)
    _BUILT[precision] = ns
    return ns


# Register cap of the CUDA evaluation kernels, per precision (None: the compiler's choice, 255 on
# sm_90; CPU builds ignore it). float32: 128, measured on an H100 on 2026-12-14 (BENCHMARKS.md): the
# 201 x 201 x 13 grid in 1.20 s against 1.44 s uncapped, the same results; fewer registers let more
# threads share an SM than the few spills cost. float64: uncapped (not measured with a cap).
# SWG_WARP_MAX_REGISTERS=N overrides both (0: no cap), a knob for benchmarks.
EVAL_MAX_REGISTERS = {"float32": 128, "float64": None}


def _eval_max_registers(precision: str):
    env = os.environ.get("SWG_WARP_MAX_REGISTERS")
    if env:
        return int(env) or None
    return EVAL_MAX_REGISTERS[precision]


def _make(wp, real):
    """The device code (the package kernels.warp) built for the scalar type ``real``, with this
    module's register cap for the CUDA evaluation kernels."""
    from .warp import make
    return make(wp, real, _eval_max_registers("float32" if real is wp.float32 else "float64"))


# ---------------------------------------------------------------------- host side

from . import pipeline as P  # noqa: E402  (the host side shared with the OpenCL kernels)


def design_arrays(design: M.Design, dtype=np.float64, solved=None, compact: bool = False, kinematics=None):
    """The inputs of the kernels in ``dtype``: geometry (n, 27), r_m (n,), orders (t,), a, b (n, t)
    (kernels.inputs.kernel_inputs), and the kinematics (exact, step, terms, kin, wg) of the wave
    generators (kernels.inputs.kinematics_inputs: the series once per wave generator, exact kinematics;
    first-order reads orders, a, b only; ``solved``: kernels.inputs.solve_kinematics, if made;
    ``kinematics``: that tuple, if made). ``compact``: (RowRuns, kinematics) instead where the batch
    is runs of one gear's engagements (kernels.inputs.RowRuns; kernels.inputs.expanded makes the six)."""
    kin = kinematics_inputs(design, dtype, solved) if kinematics is None else kinematics
    found = kernel_inputs(design, dtype, compact=compact)
    return (found, kin) if isinstance(found, RowRuns) else found + (kin,)


def sweep(design: M.Design, psi: np.ndarray, device: str = "cpu", precision: str = "float64"):
    """(h_RG, h_GR, gap_c) [mm], float64 arrays of shape (n, k), of ``design`` (a batch when fields are
    arrays of shape (n,), tooth counts included) at ψ of shape (k,) (shared) or (n, k), computed by the
    Warp kernel in ``precision`` ("float32" or "float64") on ``device``. Same values as
    ``reference.Clearance(design).sweep(psi)``. Validate the design first (kernels.model.validate)."""
    ns = build(precision)
    wp = _warp()
    npt = P.dtype(precision)
    host = design_arrays(design, npt)
    n = host[0].shape[0]
    psi = P.psi_rows(psi, n)
    psi = np.broadcast_to(psi, (n, psi.shape[1]))
    k = psi.shape[1]
    real = ns.real
    outs = [wp.zeros((n, k), dtype=real, device=device) for _ in range(3)]
    if n and k:
        psi_w = wp.array(np.ascontiguousarray(psi, dtype=npt), dtype=real, device=device)
        wp.launch(ns.sweep_kernel, dim=(n, k), inputs=_upload(host, wp, ns, npt, device) + [psi_w],
                  outputs=outs, device=device)
    return tuple(o.numpy().astype(np.float64) for o in outs)


GATHER_ROWS = "cuda"     # where a compact block is expanded on the device: "cuda", True (every device), False


def _upload(host, wp, ns, npt, device, gather=None, keep=None, up=None):
    """The host arrays of design_arrays as the kernels' first three inputs: geometry, r_m and the
    wave generators (a ``Wave`` struct of kernels.warp.placement holding the device arrays). A compact
    host tuple (kernels.inputs.RowRuns) is expanded on the device where ``gather`` (default: GATHER_ROWS,
    on a CUDA device; :func:`_gathered`; ``keep``: a list to hold the uploaded runs until the caller's kernels
    have run), else on the host (kernels.inputs.expanded): the same arrays. ``up``: the block's
    kernels.warp_uploads.Uploads, which holds its pinned buffers until the block is read (None:
    copies from pageable memory, ``wp.array``'s: a pinned buffer that nothing held could be freed
    before its copy ran)."""
    up = Uploads(wp, device, staged=False) if up is None else up
    arr = lambda x: up.array(x, ns.real, npt)
    if gather is None:
        gather = GATHER_ROWS is True or (GATHER_ROWS == "cuda" and str(device).startswith("cuda"))
    if gather and isinstance(host[0], RowRuns):
        rr, (exact, step, terms, kin, wg) = host
        orders = rr.orders
        geo_w, rm_w, a_w, b_w = _gathered(rr, up, wp, ns, npt, device, keep)
    else:
        geo, rm, orders, a, b, (exact, step, terms, kin, wg) = expanded(host)
        geo_w, rm_w, a_w, b_w = arr(geo), arr(rm), arr(a), arr(b)
    wave = ns.Wave()
    wave.orders = up.array(orders, wp.int32, np.int32)
    wave.a_n = a_w
    wave.b_n = b_w
    wave.exact = int(exact)
    wave.step = int(step)
    wave.terms = int(terms)
    wave.kin = arr(kin)
    wave.wg = up.array(wg, wp.int32, np.int32)
    wave.tabled = 0             # no placement table (evaluate_launch makes one where it pays)
    wave.table = wp.zeros((1, 1, P.PLACEMENT_VALUES), dtype=ns.real, device=device)
    wave.motion = wp.zeros(1, dtype=wp.int32, device=device)
    return [geo_w, rm_w, wave]


def _gathered(rr: RowRuns, up: Uploads, wp, ns, npt, device, keep=None):
    """(geo, r_m, a, b) device arrays of every row of ``rr``: the runs' rows and the rows' places
    uploaded through ``up`` (_upload's kernels.warp_uploads.Uploads), the rows made by
    expand_rows_kernel on the current stream (kernels.warp.rows). The uploaded arrays go into
    ``keep`` (Warp frees device memory on the null stream, not ordered after kernels queued on
    another); without it the stream is synchronised here."""
    n = rr.n
    arr = lambda x: up.array(x, ns.real, npt)
    run = up.array(rr.run, wp.int32, np.int32)
    last = len(M.Geometry._fields)
    out, temps = [], [run]
    none = np.zeros((1, 0))                      # no place columns
    for heads, places, first in ((rr.geo, rr.places, last - rr.places.shape[1]),
                                 (rr.rm[:, None], none, 0), (rr.a, none, 0), (rr.b, none, 0)):
        rows = wp.empty((n, heads.shape[1]), dtype=ns.real, device=device)
        if n and heads.shape[1]:
            launched = [arr(heads), arr(places)]
            wp.launch(ns.expand_rows_kernel, dim=(n, heads.shape[1]),
                      inputs=[launched[0], run, launched[1], int(first)],
                      outputs=[rows], device=device)
            temps.append(launched)
        out.append(rows)
    if keep is None:
        wp.synchronize_stream(wp.get_stream(device))
    else:
        keep.extend(temps)
    geo, rm, a, b = out
    return geo, rm.reshape((n,)), a, b


def placement_table(found, inputs, n_psi: int, period: float, wp, ns, device, up=None):
    """Shared kinematics (issue 20): where the block's designs share motions (``found``: the block's
    kernels.pipeline.motions, made by host_block; None where no table pays or
    kernels.pipeline.SHARE_KINEMATICS is off), the placement table of ``inputs``' Wave made on the
    device (placement_table_kernel) and switched on; returns the arrays to keep alive (none without
    a table). ``up``: the block's kernels.warp_uploads.Uploads (None: ``wp.array``'s copies, as
    :func:`_upload`'s)."""
    if found is None:
        return {}
    up = Uploads(wp, device, staged=False) if up is None else up
    first, index = found
    wave = inputs[2]
    first_w = up.array(first, wp.int32, np.int32)
    wave.table = wp.empty((first.size, n_psi, P.PLACEMENT_VALUES), dtype=ns.real, device=device)
    wave.motion = up.array(index, wp.int32, np.int32)
    wp.launch(ns.placement_table_kernel, dim=(first.size, n_psi),
              inputs=[inputs[0], inputs[1], wave, first_w, n_psi, ns.real(period)],
              outputs=[wave.table], device=device)
    wave.tabled = 1
    return dict(first=first_w, table=wave.table, motion=wave.motion)


def _launch_inputs(design: M.Design, wp, ns, npt, device):
    host = design_arrays(design, npt)
    return host[0].shape[0], _upload(host, wp, ns, npt, device)


PIPELINE_STREAMS = 2           # CUDA streams the blocks take turns on
_streams: dict = {}


def _pipeline_streams(wp, device: str, count: int, lane: int = 0):
    """``count`` CUDA streams of ``device`` for lane ``lane``: lane 0 its current stream, then streams
    made once per process; another lane ``count`` streams of its own, made once per process (the
    batches of two lanes never wait on one another's streams: :func:`evaluate_submit`)."""
    extra = _streams.setdefault((device, lane), [])
    need = count - 1 if lane == 0 else count
    while len(extra) < need:
        extra.append(wp.Stream(device))
    return ([wp.get_stream(device)] if lane == 0 else []) + extra[:need]


@dataclass
class HostBlock:
    """The host side of one block of :func:`evaluate`, made before its launches (by :func:`host_block`;
    ahead of time by :func:`prepare`, on any thread: NumPy only, no device): ``plan`` its
    kernels.pipeline.LaunchPlan, ``host`` its design_arrays tuple (compact: runs of one gear's
    engagements as a kernels.inputs.RowRuns, expanded at the upload), ``lip`` its ψ-Lipschitz bounds
    (kernels.pipeline.psi_bounds in the kernels' dtype; None at fixed ψ), ``runs`` its groups' runs
    (kernels.pipeline.block_runs) and ``motions`` its placement table's motions
    (kernels.pipeline.motions; None: no table)."""
    plan: object
    host: tuple
    lip: object
    runs: object
    motions: object


def host_block(design: M.Design, opts, precision: str, kinematics=None, solved=None, group=None,
               lip=None) -> HostBlock:
    """The :class:`HostBlock` of ``design`` evaluated as one block (the arguments as
    :func:`evaluate_launch`'s)."""
    npt = P.dtype(precision)
    plan = P.launch_plan(design, opts)
    if kinematics is None:
        solved = solve_kinematics(design)
    host = design_arrays(design, npt, solved, compact=True, kinematics=kinematics)
    runs = found = None
    if plan.n and opts.minima:
        if lip is None:
            lip = P.psi_bounds(design, opts, npt, solved)
        runs = P.block_runs(design, opts, group)
        if P.SHARE_KINEMATICS:
            found = P.host_motions(host, plan.n_psi, np.dtype(npt).itemsize)
    return HostBlock(plan, host, lip, runs, found)


@dataclass
class Prepared:
    """The host side of a whole :func:`evaluate` of a batch, made ahead (:func:`prepare`): ``order``
    the permutation the batch is evaluated in (None: its own), every block's :class:`HostBlock`
    (``blocks``), and the options, precision and batch size it was made for. No design in it: it
    pickles as its arrays."""
    order: object
    blocks: list
    opts: object
    precision: str
    n: int


def _host_side(design: M.Design, opts, precision: str, cuda: bool, block, stages):
    """(design in evaluation order, order, block, a function part -> HostBlock for the blocks in turn):
    the host side of :func:`evaluate`, shared by it and :func:`prepare`."""
    npt = P.dtype(precision)
    solved = order = None
    group = P.row_groups(design, opts)
    if P.group_waves(cuda):       # designs of one wave generator side by side (pipeline.wave_order)
        solved = solve_kinematics(design)
        order = P.wave_order(design, solved)
        if order is not None:
            design, solved = M.take_designs(design, order), solved_rows(solved, order)
            group = None if group is None else group[order]
    n = M.batch_size(design)
    if block is None:
        block = P.PIPELINE_DESIGNS if (cuda and stages is None) else n
    block = max(1, int(block))
    kin = []            # the batch's kinematics, solved on the first of several blocks
    done = [0]          # designs made so far (the blocks come in order, consecutive)

    def make(part):
        m = M.batch_size(part)
        if m == n and solved is None:   # one block: solved in host_block
            return host_block(part, opts, precision, group=group)
        if not kin:
            whole = solve_kinematics(design) if solved is None else solved
            kin.append((kinematics_inputs(design, npt, whole), whole,
                        P.psi_bounds(design, opts, npt, whole) if opts.minima else None))
        rows = slice(done[0], done[0] + m)
        done[0] += m
        return host_block(part, opts, precision, kinematics_rows(kin[0][0], rows),
                          solved_rows(kin[0][1], rows), None if group is None else group[rows],
                          None if kin[0][2] is None else kin[0][2][rows])

    return design, order, block, make


PREPARED_DESIGNS = 1 << 20     # designs (rows) per block of a batch made ahead for a CUDA device


def prepare(design: M.Design, opts=None, precision: str = "float64", cuda: bool = True,
            block: int | None = None) -> Prepared:
    """The host side of ``evaluate(design, opts, device, precision, block=block)`` on a CUDA device
    (``cuda``) or the CPU, made now, on this thread (NumPy only: a caller may make the next batch's
    while the device runs this one's; kernels.backends.warp's ``prepare``). Pass it as
    ``evaluate(design, opts, device, precision, prepared=...)``: the same results bit for bit,
    the host side not made again. ``opts`` checked (kernels.pipeline.check_options).
    ``block``: None, on a CUDA device PREPARED_DESIGNS (blocks of a batch made ahead need not
    overlap their host side with the GPU, as evaluate's pipeline does, and fewer blocks launch
    fewer refinement kernels: a Monte Carlo batch of the 200/202 gear, 827 392 engagements, in one
    block, about 1.2 GB of device memory), else the whole batch."""
    opts = P.check_options(opts)
    P.dtype(precision)
    n = M.batch_size(design)
    if block is None and cuda:
        block = PREPARED_DESIGNS
    ordered, order, block, make = _host_side(design, opts, precision, cuda, block, None)
    blocks = [make(part) for part in P.design_blocks(ordered, block)] if n else [make(ordered)]
    return Prepared(order, blocks, opts, precision, n)


def evaluate(design: M.Design, opts=None, device: str = "cpu", precision: str = "float64",
             stages: dict | None = None, block: int | None = None, streams: int | None = None,
             prepared: Prepared | None = None) -> dict:
    """reference.evaluate computed by six kernels: ``evaluate_deep_kernel`` (one thread per (design,
    DEEP_STRIDE-th sample): the candidates there, the overlapping ones listed),
    ``evaluate_ceiling_kernel`` (one per design: reference.deep_ceiling), ``evaluate_overlap_kernel`` (one thread per listed sample: Clearance.deepen, so that a GPU warp
    holds searches only), ``evaluate_sweep_kernel`` (one thread per design: the sweep, its candidates,
    engaged teeth), ``evaluate_refine_kernel`` (one thread per refinement task and design) and
    ``evaluate_finish_kernel`` (best candidates, backlash, radial clearances, feasible). Same keys,
    units (mm, rad) and shapes. ``opts`` is checked by kernels.pipeline.check_options (ValueError
    naming the option).

    On a GPU a batch larger than ``block`` designs (default kernels.pipeline.PIPELINE_DESIGNS) is
    evaluated in blocks queued on ``streams`` CUDA streams in turn (default PIPELINE_STREAMS): the
    host builds a block's inputs while the GPU runs the blocks before, and one block's kernels fill
    the SMs that another's last threads leave idle. ``stages``: a dict to receive the seconds of
    each stage of a one-block evaluation (kernels.pipeline.StageClock; the device is then
    synchronised between them). ``prepared``: :func:`prepare` of this design, opts and precision
    (its blocks taken; ``design`` may then be None; ValueError if made for another batch size,
    precision or options).

    Exact kinematics and the ψ-Lipschitz bounds are computed once for the whole batch, and each block
    gets its designs' rows of them (kernels.inputs.kinematics_rows). On a GPU the designs of one wave
    generator are evaluated side by side (kernels.pipeline.wave_order; the results in the batch's
    order)."""
    return evaluate_submit(design, opts, device, precision, stages, block, streams, prepared).result()


def evaluate_submit(design: M.Design, opts=None, device: str = "cpu", precision: str = "float64",
                    stages: dict | None = None, block: int | None = None, streams: int | None = None,
                    prepared: Prepared | None = None, lane: int = 0):
    """:func:`evaluate`'s launches queued, its reads left for later: returns a handle whose
    ``result()`` (once) is evaluate's dict (a kernels.pipeline.Launched read under the lane's first
    stream; it waits for the kernels).
    ``lane``: the set of CUDA streams the batch's blocks take (0: the device's current stream and
    PIPELINE_STREAMS − 1 more, as :func:`evaluate`; another: streams of its own), so that a batch
    queued on one lane while another lane's is still running is read without waiting for it (a Monte
    Carlo's batches alternate between lanes 0 and 1: explorer.montecarlo). On the CPU the kernels
    run at their launch; ``lane`` is then not read."""
    opts = P.check_options(opts)
    cuda = str(device).startswith("cuda")
    parts = None
    if prepared is None:
        design, order, block, make = _host_side(design, opts, precision, cuda, block, stages)
    else:
        if ((design is not None and prepared.n != M.batch_size(design)) or prepared.precision != precision
                or not P.same_options(prepared.opts, opts)):
            raise ValueError("prepared: made for another batch, precision or options than this evaluate")
        order, parts, make = prepared.order, prepared.blocks, (lambda hb: hb)
    queues = []
    if cuda:
        wp = _warp()
        queues.extend(_pipeline_streams(wp, device, PIPELINE_STREAMS if streams is None
                                        else max(1, int(streams)), int(lane)))

    def on_stream(q):
        """Block q's launches and reads on the lane's CUDA stream q mod streams."""
        return _warp().ScopedStream(queues[q % len(queues)], sync_enter=False)

    def launch(part, st):
        clock = P.StageClock(st, lambda: _warp().synchronize_device(device))
        hb = make(part)
        clock("inputs")
        return launch_block(hb, opts, device, precision, clock)

    def join(arrays):
        res = P.collect(*arrays)
        return res if order is None else P.in_order(res, order)

    # a one-block batch is launched and read on the lane's first stream (the caller's, on lane 0)
    lane_scope = (lambda: on_stream(0)) if cuda else contextlib.nullcontext
    with lane_scope():
        launched = P.launch_in_blocks(design, launch, _read, block, cuda, stages,
                                      on_stream if cuda else None, parts=parts, join=join)
    return _OnLane(launched, lane_scope)


class _OnLane:
    """A kernels.pipeline.Launched read under its lane's first stream (:func:`evaluate_submit`)."""

    def __init__(self, launched, scope):
        self._launched, self._scope = launched, scope

    def result(self) -> dict:
        with self._scope():
            return self._launched.result()


def evaluate_launch(design: M.Design, opts, device: str, precision: str, stages: dict | None = None,
                    kinematics=None, solved=None, group=None, lip=None):
    """The inputs of one block built and uploaded and its six kernels queued (see :func:`evaluate`);
    returns the handle (out, eng, clock, keep) that :func:`evaluate_collect` reads back. ``keep``
    names every device array of the block (alive until it is read; benchmarks relaunch a kernel on
    them) and the launch parameters n_psi, period, iters. ``kinematics``: the block's
    kernels.inputs.kinematics_inputs tuple in the kernels' dtype, if already solved (None: solved
    here for ``design``); ``solved``: the float64 series they came from (kernels.inputs.solve_kinematics,
    the rows of this block), which the ψ-Lipschitz bounds read (None: solved again for them);
    ``group``: the block's rows' groups (rows of kernels.pipeline.row_groups of the whole batch; None:
    row_groups of ``design`` as a batch of its own, which is None for opts.group_size 1); ``lip``: the
    block's rows of kernels.pipeline.psi_bounds of the whole batch (None: computed for ``design``)."""
    clock = P.StageClock(stages, lambda: _warp().synchronize_device(device))
    hb = host_block(design, opts, precision, kinematics, solved, group, lip)
    clock("inputs")
    return launch_block(hb, opts, device, precision, clock)


def launch_block(hb: HostBlock, opts, device: str, precision: str, clock):
    """The device side of one block: :func:`host_block`'s arrays uploaded and the six kernels queued;
    the handle of :func:`evaluate_launch`. ``clock``: its kernels.pipeline.StageClock."""
    ns = build(precision)
    wp = _warp()
    npt = P.dtype(precision)
    plan, host, lip, runs = hb.plan, hb.host, hb.lip, hb.runs
    n, k, cand, cols, period, iters = plan.n, plan.n_psi, plan.candidates, plan.deep_columns, \
        plan.period, plan.iters
    uploaded = []           # a compact block's runs, uploaded for the device to expand (_gathered)
    up = Uploads(wp, device)     # its host-to-device copies (pinned on a GPU; given back at _read)
    inputs = _upload(host, wp, ns, npt, device, keep=uploaded, up=up)
    thr = plan.thresholds.astype(npt)
    out = wp.zeros((n, len(P.RESULT_COLUMNS)), dtype=ns.real, device=device)
    eng = wp.zeros((n, thr.size), dtype=ns.real, device=device)
    if n and not opts.minima:
        # no sweep (reference.Options.minima): the finish kernel alone, on no candidate (+inf at ψ 0)
        # and every row out of play (no gap at the corner minima's ψ)
        slots = (n, P.CANDIDATE_SLOTS)
        ref_x = wp.zeros(slots, dtype=ns.real, device=device)
        ref_f = wp.full(slots, value=float("inf"), dtype=ns.real, device=device)
        sym_w = up.array(plan.symmetric, wp.int32, np.int32)
        away = wp.full(n, value=1, dtype=wp.int32, device=device)
        clock("upload")
        wp.launch(ns.evaluate_finish_kernel, dim=n,
                  inputs=inputs + [sym_w, ref_x, ref_f, ns.real(period), cand,
                                   *(ns.real(m) for m in plan.margins), ns.real(plan.minor),
                                   int(bool(opts.prune)), 1, away],
                  outputs=[out], device=device)
        clock("finish")
        return out, eng, clock, dict(inputs=inputs, uploaded=uploaded, staged=up, ref_x=ref_x, ref_f=ref_f,
                                     symmetric=sym_w, away=away, n_psi=k, period=period, iters=iters)
    if n:
        slots = (n, P.CANDIDATE_SLOTS)
        cand_k = wp.empty(slots, dtype=wp.int32, device=device)
        cand_v = wp.empty(slots, dtype=ns.real, device=device)
        gmin = wp.empty(n, dtype=ns.real, device=device)
        ref_x = wp.empty(slots, dtype=ns.real, device=device)
        ref_f = wp.empty(slots, dtype=ns.real, device=device)
        half_w = up.array(plan.half, wp.int32, np.int32)
        deep = wp.empty((n, cols, P.DEEP_VALUES), dtype=ns.real, device=device)
        thr_w = up.array(thr, ns.real, npt)
        sym_w = up.array(plan.symmetric, wp.int32, np.int32)
        counts = wp.zeros(1, dtype=wp.int32, device=device)    # overlapping deep samples listed
        active = plan.deep_active
        listed = wp.empty(max(1, active), dtype=wp.int32, device=device)
        lip_w = up.array(lip, ns.real, npt)
        ceiling = wp.empty(n, dtype=ns.real, device=device)
        grouped = runs is not None
        run_first = up.array(runs[0] if grouped else np.zeros(2, np.int32), wp.int32, np.int32)
        run_w = up.array(runs[1] if grouped else np.zeros(1, np.int32), wp.int32, np.int32)
        bound = wp.empty((run_first.shape[0] - 1, 3), dtype=ns.real, device=device)   # per run and metric
        prune = bool(opts.prune)
        pruned = grouped and prune          # the sweep's pruning against each run's lows
        low = wp.empty((n, 3) if prune else (1, 3), dtype=ns.real, device=device)      # per row
        group_low = wp.empty(bound.shape if pruned else (1, 3), dtype=ns.real, device=device)
        halves = cols // 2                  # the coarse pass's second level: deep samples between two of level 2
        todo_count = wp.zeros(1, dtype=wp.int32, device=device)
        todo = wp.empty(max(1, n * halves) if prune else 1, dtype=wp.int32, device=device)
        away = wp.zeros(n if grouped else 1, dtype=wp.int32, device=device)            # rows out of play
        clock("upload")
        shared = placement_table(hb.motions, inputs, k, period, wp, ns, device, up)
        clock("kinematics")
        if prune:                       # reference.pruned_sweep's coarse pass in two levels
            wp.launch(ns.evaluate_deep_kernel, dim=(n, halves + 1), inputs=inputs + [half_w, k, ns.real(period), 2],
                      outputs=[deep, counts, listed], device=device)
            wp.launch(ns.evaluate_low_kernel, dim=n, inputs=[half_w, deep, k, 2], outputs=[low], device=device)
            if pruned:
                wp.launch(ns.evaluate_group_kernel, dim=bound.shape[0], inputs=[run_first, low, 1, 0, 1],
                          outputs=[group_low], device=device)
            if halves:
                wp.launch(ns.evaluate_skip_kernel, dim=(n, halves),
                          inputs=[half_w, lip_w, thr_w, k, ns.real(period), int(pruned), run_w, low, group_low],
                          outputs=[deep, todo_count, todo], device=device)
                wp.launch(ns.evaluate_odd_kernel, dim=n * halves,
                          inputs=inputs + [k, ns.real(period), todo_count, todo],
                          outputs=[deep, counts, listed], device=device)
        else:
            wp.launch(ns.evaluate_deep_kernel, dim=(n, cols), inputs=inputs + [half_w, k, ns.real(period), 0],
                      outputs=[deep, counts, listed], device=device)
        wp.launch(ns.evaluate_ceiling_kernel, dim=n,
                  inputs=[half_w, deep, lip_w, int(prune), k, ns.real(period)],
                  outputs=[ceiling], device=device)
        wp.launch(ns.evaluate_overlap_kernel, dim=active,
                  inputs=inputs + [k, ns.real(period), counts, listed, ceiling], outputs=[deep], device=device)
        if pruned:                      # each run's lowest coarse samples (pruned_sweep's group)
            wp.launch(ns.evaluate_low_kernel, dim=n, inputs=[half_w, deep, k, 0], outputs=[low], device=device)
            wp.launch(ns.evaluate_group_kernel, dim=bound.shape[0], inputs=[run_first, low, 1, 0, 1],
                      outputs=[group_low], device=device)
        clock("deep")
        wp.launch(ns.evaluate_sweep_kernel, dim=n,
                  inputs=inputs + [half_w, deep, thr_w, lip_w, int(prune), k, ns.real(period),
                                   int(pruned), run_w, group_low],
                  outputs=[cand_k, cand_v, gmin, eng], device=device)
        clock("sweep")
        for rank in range(cand):        # in order: each rank's pruning reads the results before it
            if grouped:                 # the group bounds: the rank-0 samples, then each rank's results
                values, col = (ref_f, rank - 1) if rank else (cand_v, 0)
                wp.launch(ns.evaluate_group_kernel, dim=bound.shape[0],
                          inputs=[run_first, values, 3, col, int(rank == 0)], outputs=[bound], device=device)
            wp.launch(ns.evaluate_refine_kernel, dim=(3, n),
                      inputs=inputs + [cand_k, cand_v, gmin, lip_w, int(prune), k, ns.real(period),
                                       iters, rank, int(grouped), run_w, bound],
                      outputs=[ref_x, ref_f, away], device=device)
        clock("refine")
        wp.launch(ns.evaluate_finish_kernel, dim=n,
                  inputs=inputs + [sym_w, ref_x, ref_f, ns.real(period), cand,
                                   *(ns.real(m) for m in plan.margins), ns.real(plan.minor),
                                   int(prune), int(grouped), away],
                  outputs=[out], device=device)
        clock("finish")
        # every array lives until the results are read: Warp frees device memory on the null
        # stream, which is not ordered after kernels queued on another stream
        keep = dict(inputs=inputs, uploaded=uploaded, staged=up, cand_k=cand_k, cand_v=cand_v, gmin=gmin, ref_x=ref_x, ref_f=ref_f,
                    half=half_w, deep=deep, thresholds=thr_w, lip=lip_w, symmetric=sym_w, counts=counts, listed=listed, ceiling=ceiling,
                    run_first=run_first, run=run_w, bound=bound, grouped=int(grouped), away=away,
                    low=low, group_low=group_low, todo_count=todo_count, todo=todo,
                    n_psi=k, period=period, iters=iters, **shared)
    else:
        keep = dict(inputs=inputs, uploaded=uploaded, staged=up)
    return out, eng, clock, keep


def _read(handle):
    """The arrays (out, eng) an :func:`evaluate_launch` wrote, read back (waits for its kernels, on
    the current stream): a batch's blocks are joined as these, then made a dict once. Read through
    the block's kernels.warp_uploads.Uploads (pinned buffers on a GPU: only this stream waited for);
    its upload buffers then go back to their pool (every copy queued on this stream before its
    kernels has run)."""
    out, eng, clock, keep = handle
    arrays = keep["staged"].read(out, eng)
    keep["staged"].release()
    clock("read")
    return arrays


def evaluate_collect(handle) -> dict:
    """The results of an :func:`evaluate_launch` (waits for its kernels, on the current stream)."""
    return P.collect(*_read(handle))


def sweep_minima(design: M.Design, n_psi: int, device: str = "cpu", precision: str = "float32",
                 with_gap: bool = True):
    """Sampled minima (n, 3) of h_RG, h_GR and the candidate gap over ``n_psi`` samples of one
    engagement (at least 2), reduced in the kernel (``sweep_min_kernel``; ``sweep_tips_kernel``
    without the gap, column 2 +inf); for benchmarks. Returns a float64 copy after synchronising
    (as sweep and evaluate)."""
    ns = build(precision)
    wp = _warp()
    npt = P.dtype(precision)
    n_psi = P.check_psi_samples(n_psi, "n_psi")
    n, inputs = _launch_inputs(design, wp, ns, npt, device)
    out = wp.zeros((n, 3), dtype=ns.real, device=device)
    wp.launch(ns.sweep_min_kernel if with_gap else ns.sweep_tips_kernel, dim=n,
              inputs=inputs + [n_psi, ns.real(M.cycle_period(design))],
              outputs=[out], device=device)
    return out.numpy().astype(np.float64)


def sweep_minima_launcher(design: M.Design, n_psi: int, device: str = "cpu", precision: str = "float32",
                          with_gap: bool = True):
    """For benchmarks: the inputs of :func:`sweep_minima` prepared and on the device once; returns a
    function that launches ``sweep_min_kernel`` (or ``sweep_tips_kernel``) and waits for it (the kernel's own time)."""
    ns = build(precision)
    wp = _warp()
    npt = P.dtype(precision)
    n_psi = P.check_psi_samples(n_psi, "n_psi")
    n, inputs = _launch_inputs(design, wp, ns, npt, device)
    out = wp.zeros((n, 3), dtype=ns.real, device=device)
    args = inputs + [n_psi, ns.real(M.cycle_period(design))]
    kernel = ns.sweep_min_kernel if with_gap else ns.sweep_tips_kernel

    def run():
        wp.launch(kernel, dim=n, inputs=args, outputs=[out], device=device)
        wp.synchronize_device(device)
    return run
