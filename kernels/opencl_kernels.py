"""OpenCL twin of the float64 reference's sweep (kernels/reference.py, MODEL.md §2, §3).

``sweep(design, psi)`` gives (h_RG, h_GR, gap_c) [mm], shape (n, k), exactly what
``kernels.reference.Clearance(design).sweep(psi)`` gives: the candidate-point gap, without the
deepest-overlap search (where the bodies overlap gap_c may understate the depth; ``Clearance.gap``
adds that search on the host).

``evaluate(design, opts)`` is ``kernels.reference.evaluate`` in six launches (kernels
``evaluate_deep_kernel``, one work-item per (design, DEEP_STRIDE-th sample): the candidate gap there,
the overlapping samples listed; ``evaluate_ceiling_kernel``, one per design: the ceiling of its
deepest-overlap searches (reference.deep_ceiling); ``evaluate_overlap_kernel``, one per listed sample: the deepest
overlap there (``Clearance.deepen``); pruned, the deep kernel takes the coarse pass's level 2 and
``evaluate_skip_kernel`` (one per sample between two of level 2) and ``evaluate_odd_kernel`` (one per
sample it kept) the others (reference.pruned_sweep); for grouped rows ``evaluate_low_kernel`` (one per design: its
lowest coarse samples) and ``evaluate_group_kernel`` (one per run of a group: their least, which the
sweep prunes against, reference.pruned_sweep's ``group``);
``evaluate_sweep_kernel``, one work-item per design: the streamed sweep with the three best local
minima of each metric and the engaged teeth;
``evaluate_refine_kernel``, one work-item per (refinement task, design): golden section;
``evaluate_finish_kernel``, one per design: the gap at the corner minima's ψ, backlash, radial
clearances, feasible),
the same keys, shapes and units. ``sweep_minima(design, n_psi)`` gives the sampled minima only
(kernels ``sweep_min_kernel`` and ``sweep_tips_kernel``, for benchmarks). Both follow the Warp dialect
(kernels/warp/) function for function. Measured (first-order kinematics) by
tests/test_opencl_kernels.py against ``reference.evaluate`` (300 random valid designs per
precision, 181 ψ, PoCL 3.1 CPU): float64 max |error| 5.3e-14 mm on every length,
3.4e-11 on engaged teeth, 1.8e-7 rad on the ψ of the minima, feasible equal; float32 ≤ 0.015 µm on
the minima, ≤ 0.02 µm on backlash and the radial clearances, 0.009 on engaged teeth. The flank-only
backlash (``flank_side_gap``, model 1.1) in float32: max 0.0095 µm on 200 random designs (0.0037 µm for
r_G ≤ 50 mm), case C −177.8495 µm against −177.8505 µm (float64, and 2 m (ξ_G − ξ_R) sin α0). Time on PoCL
(2 CPU cores) for 1000 designs × 721 ψ (Z 200/202, m 0.2): about 12 s in either precision, half the
NumPy reference's.

The kernel source is the files of ``kernels/opencl/`` (SOURCES, in dependency order, joined into one
program): the reference's per-point functions under the same names, written once over a ``real``
type that is double with ``-DSWG_DOUBLE`` and float without. The host side shared with the Warp
kernels (option checks, launch parameters, result columns, blocks) is kernels.pipeline; this module
allocates, uploads, launches and reads.
The derived gear geometry (``kernels.model.geometry``) and the neutral radius are computed on the host
in float64 and passed per design (then rounded to float32 for a float32 build); the wave generator's
terms (``kernels.model.wave_harmonics``) are passed as shared orders and per-design a_n, b_n, which
first-order kinematics places the tooth by (``tooth_placement``). Exact kinematics (MODEL.md §2.1,
``Design.kinematics == "exact"``, the default) places it by ``exact_placement`` from the series of
kernels.inputs.kinematics_inputs: solved on the host in float64 once per distinct wave generator of
the launch (one row each, the designs' row indices beside it), uploaded once per launch (per block
of ``evaluate``); every kernel takes both and builds the design's ``Wave`` (placement.cl) from them.
The evaluation shares the kinematics of designs with one motion (kernels.pipeline.motions: a grid over
the profile shifts): placement_table_kernel computes each motion's placement at every sample of the
sweep once, and the deep samples and the sweep read it (sample_placement; the table rides in the Wave).
PoCL compiles that kernel apart from the others, so its float32 numbers may differ from those the
other kernels would compute inline in the last bits (measured on the 12 × 12 × 4 grid: min h_RG by
4e-8 mm, within the float32 bound; float64 equal to 1e-15 mm).
One launch covers a whole batch of designs × ψ samples (2-D NDRange).

Accuracy against the float64 reference, measured by tests/test_opencl_kernels.py (2000 random valid
designs of tests/test_reference.py's generator: Z_R 20…320, m 0.1…1 mm, so pitch radii up to 160 mm;
× 40 ψ each, the major and minor axis included; PoCL 3.1 CPU):

* float64: max |error| 6e-14 mm (6e-11 µm) on h_RG, h_GR and gap_c.
* float32: max |error| 0.021 µm (h_RG 0.0207, h_GR 0.0211, gap_c 0.0211 µm, at r_R ≈ 145–152 mm).
  The error scales with the gear's radius, about 1.4 float32 ulps of it: ≤ 0.004 µm for r_R < 32 mm,
  ≤ 0.008 µm below 64 mm, ≤ 0.0153 µm below 128 mm. About 0.013 µm of the worst case is only the
  rounding of the host's float64 geometry to float32 (a float64 kernel fed those rounded inputs shows
  it); the kernel's own arithmetic avoids cancelling large numbers (the placement is applied in the
  frame turned by θ, with ρ − r_m and d − ρ formed from small terms; τ(d) from t = tan α without the
  cancellation of √(1 − u²)/u − arccos u).

Exact kinematics against ``reference.evaluate`` (2 × 200 random designs of tests/designs.py, seeds 99
and 123, each as a cosine cam, the cosine cam with a b_3 sine term, the ellipse with cam_offset 0 and
0.8 mm, and the ellipse at 0.3 mm with b_3; 181 ψ; PoCL 3.1 CPU): float64 sweep ≤ 1.4e-14 mm, minima
of h_RG and h_GR ≤ 1.4e-14 mm, backlash ≤ 4.4e-15 mm, radial clearances equal, min_gap ≤ 7e-9 mm;
float32 the first-order figures (≤ 0.014 µm on the h_RG and h_GR minima, 0.017 µm on min_gap, 0.013
µm on backlash, 0.021 µm on the radial clearances). Not on full-turn cycles (period 2π): there the
refinement's bracket around a sample at ψ = ±π reaches past the cycle, where the reference's
functions are not 2π-periodic (the spaces −1, 0, +1 stay while Φ moves on), and rounding picks which
side a tie goes to: about one design in 200 ends µm apart, in either kinematics. Evaluating exact or
first-order kinematics takes the same time (the series cost one sine and cosine per ψ, as the
first-order cosine cam does).

Importing this module imports NumPy only; pyopencl is imported by the functions that need it.
"""
from __future__ import annotations

import getpass
import os
import tempfile
from pathlib import Path

import numpy as np

from . import model as M
from . import pipeline as P
from . import reference as R
from . import inputs

SOURCE_DIR = Path(__file__).with_name("opencl")
# the program's source files, joined in this order (each uses only what the ones before it define)
SOURCES = ("geometry.cl", "placement.cl", "candidates.cl", "deep.cl", "evaluate.cl", "coarse_kernels.cl",
           "sweep_kernels.cl", "refine_kernels.cl")
GEO_FIELDS = len(M.Geometry._fields)   # 27, in the order of model.Geometry
GEO_STRIDE = GEO_FIELDS + 1            # then r_m

_contexts = {}   # device key -> (context, queue)
_programs = {}   # (device key, precision) -> built program


def kernel_source() -> str:
    """The OpenCL program: the files SOURCES of kernels/opencl/ joined in their order."""
    return "".join((SOURCE_DIR / name).read_text(encoding="utf-8") for name in SOURCES)


def build_options(precision: str) -> list[str]:
    """The compiler options of the program in ``precision``: the scalar type, and the reference's
    DEEP_STRIDE, DEEP_ITERATIONS and PRUNE_MARGIN as -D defines (the sources' defaults are the same)."""
    opts = ["-DSWG_DOUBLE"] if precision == "float64" else ["-cl-fp32-correctly-rounded-divide-sqrt"]
    opts += [f"-DDEEP_STRIDE={int(R.DEEP_STRIDE)}", f"-DDEEP_ITERATIONS={int(R.DEEP_ITERATIONS)}",
             f"-DPRUNE_MARGIN={float(R.PRUNE_MARGIN)!r}"]
    return opts


def _set_pocl_cache():
    """PoCL writes compiled kernels to a cache; put it in a per-user temp dir unless the user chose."""
    if not os.environ.get("POCL_CACHE_DIR"):
        try:
            user = getpass.getuser()
        except Exception:  # no user name (some containers)
            user = str(os.getuid()) if hasattr(os, "getuid") else "user"
        path = os.path.join(tempfile.gettempdir(), f"pocl-cache-{user}")
        os.makedirs(path, exist_ok=True)
        os.environ["POCL_CACHE_DIR"] = path


def devices():
    """Every OpenCL device of every platform (empty when there is none or no ICD loader works)."""
    import pyopencl as cl
    out = []
    try:
        platforms = cl.get_platforms()
    except cl.Error:
        return out
    for p in platforms:
        try:
            out.extend(p.get_devices())
        except cl.Error:
            continue
    return out


def default_device():
    """The first OpenCL device found (on a machine with only PoCL: its CPU device)."""
    found = devices()
    if not found:
        raise RuntimeError("no OpenCL device found (no platform, or a platform without devices)")
    return found[0]


def has_fp64(device) -> bool:
    return "cl_khr_fp64" in device.extensions.split() or bool(getattr(device, "double_fp_config", 0))


def _key(device):
    return device.int_ptr


def _queue(device):
    import pyopencl as cl
    k = _key(device)
    if k not in _contexts:
        _set_pocl_cache()
        ctx = cl.Context([device])
        _contexts[k] = (ctx, cl.CommandQueue(ctx))
    return _contexts[k]


def _program(device, precision):
    import pyopencl as cl
    ctx, _ = _queue(device)
    k = (_key(device), precision)
    if k not in _programs:
        _programs[k] = cl.Program(ctx, kernel_source()).build(options=build_options(precision))
    return _programs[k]


def kernel_inputs(design: M.Design, dtype=np.float64):
    """Host arrays of one batch: geo (n, GEO_STRIDE) = Geometry fields then r_m; order (nh,) int32;
    a, b (n, nh) in mm (kernels.inputs.kernel_inputs)."""
    geo, _, order, a, b = inputs.kernel_inputs(design, dtype, rm_column=True)
    return geo, order, a, b


def wave_inputs(design: M.Design, dtype=np.float64, kinematics=None, solved=None):
    """Every host array of one batch's wave generators and geometry, in the order the kernels take
    them: (geo, order, a, b) of :func:`kernel_inputs`, then (exact, step, terms, kin, wg) of
    kernels.inputs.kinematics_inputs (the exact kinematics' series, one row of ``kin`` per distinct
    wave generator, ``wg`` (n,) each design's row; for first-order kinematics exact = 0 and dummies),
    or ``kinematics`` where given (kernels.inputs.kinematics_rows of a larger batch's); ``solved``: the
    float64 series (kernels.inputs.solve_kinematics), if made."""
    kin = inputs.kinematics_inputs(design, dtype, solved) if kinematics is None else kinematics
    return kernel_inputs(design, dtype) + tuple(kin)


def _prepare(device, precision):
    """(device, dtype) after checking the precision and the device's float64 support."""
    dtype = P.dtype(precision)
    device = default_device() if device is None else device
    if precision == "float64" and not has_fp64(device):
        raise RuntimeError(f"OpenCL device {device.name.strip()!r} has no float64 support "
                           "(cl_khr_fp64); use precision='float32'")
    return device, dtype


def _wave_args(ctx, geo, order, a, b, exact, step, terms, kin, wg):
    """The kernels' first arguments after n (geo, nh, order, wa, wb, exact, kin_step, kin_terms, kin,
    wg: load_wave's), their arrays uploaded once into read-only buffers; returns (arguments, buffers)."""
    import pyopencl as cl
    ro = cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR
    # an empty array cannot back a buffer: pad to one element (never read when nh = 0)
    pad = lambda x: x if x.size else np.zeros(1, dtype=x.dtype)
    bufs = [cl.Buffer(ctx, ro, hostbuf=pad(np.ascontiguousarray(x))) for x in (geo, order, a, b, kin, wg)]
    # no placement table (evaluate_launch makes one where it pays: placement_table)
    none = cl.Buffer(ctx, ro, hostbuf=np.zeros(1, dtype=kin.dtype))
    bufs.append(none)
    args = (bufs[0], np.int32(order.size), bufs[1], bufs[2], bufs[3],
            np.int32(exact), np.int32(step), np.int32(terms), bufs[4], bufs[5], np.int32(0), none, none)
    return args, bufs


def placement_table(ctx, queue, prg, host, wave, n_psi: int, period):
    """Shared kinematics (issue 20): where the block's designs share motions (kernels.pipeline.motions),
    the placement table made on the device (placement_table_kernel) and the kernels' wave arguments
    with it; returns (arguments, buffers to keep alive): ``wave`` and none where no table is made (or
    kernels.pipeline.SHARE_KINEMATICS is off)."""
    import pyopencl as cl
    geo, _, a, b, *kinematics = host
    found = None
    if P.SHARE_KINEMATICS:
        rm = geo[:, len(M.Geometry._fields)]
        found = P.motions(geo, rm, a, b, tuple(kinematics), n_psi, geo.dtype.itemsize)
    if found is None:
        return wave, []
    first, index = found
    mf = cl.mem_flags
    ro = mf.READ_ONLY | mf.COPY_HOST_PTR
    first_b = cl.Buffer(ctx, ro, hostbuf=first)
    motion_b = cl.Buffer(ctx, ro, hostbuf=index)
    stride = n_psi * P.PLACEMENT_VALUES
    table = cl.Buffer(ctx, mf.READ_WRITE, first.size * stride * geo.dtype.itemsize)
    knl = cl.Kernel(prg, "placement_table_kernel")
    knl.set_args(np.int32(first.size), *wave, first_b, np.int32(n_psi), period, table)
    cl.enqueue_nd_range_kernel(queue, knl, (n_psi, first.size), None)
    return wave[:10] + (np.int32(stride), table, motion_b), [first_b, motion_b, table]


def sweep(design: M.Design, psi: np.ndarray, device=None, precision: str = "float64"):
    """(h_RG, h_GR, gap_c) [mm] of every design of the batch at the ψ [rad] given, as
    ``reference.Clearance(design).sweep(psi)``: ``psi`` of shape (k,) (the same samples for every
    design), (1, k) or (n, k); results (n, k). ``device``: a pyopencl Device (None: the first one
    found). ``precision``: "float64" (needs cl_khr_fp64) or "float32"."""
    import pyopencl as cl
    device, dtype = _prepare(device, precision)
    host = wave_inputs(design, dtype)
    n = host[0].shape[0]
    psi = P.psi_rows(psi, n)
    k = psi.shape[1]
    stride = 0 if psi.shape[0] == 1 else k
    psi_h = np.ascontiguousarray(psi, dtype=dtype)
    if n == 0 or k == 0:
        empty = np.zeros((n, k))
        return empty, empty.copy(), empty.copy()

    ctx, queue = _queue(device)
    prg = _program(device, precision)
    mf = cl.mem_flags
    wave, bufs = _wave_args(ctx, *host)
    pbuf = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=psi_h)
    outs = [np.empty((n, k), dtype=dtype) for _ in range(3)]
    obufs = [cl.Buffer(ctx, mf.WRITE_ONLY, x.nbytes) for x in outs]
    knl = cl.Kernel(prg, "sweep_kernel")
    knl.set_args(np.int32(n), np.int32(k), *wave, pbuf, np.int32(stride), *obufs)
    cl.enqueue_nd_range_kernel(queue, knl, (k, n), None)
    for out_h, buf in zip(outs, obufs):
        cl.enqueue_copy(queue, out_h, buf)
    queue.finish()
    return tuple(x.astype(np.float64) for x in outs)


def _design_local_size(device):
    """Work-group size of the one-work-item-per-design kernels: 1 on a CPU device (PoCL otherwise
    packs many designs into a work-group, and their cost differs enough, overlapping against
    clear, that the threads end unevenly: about 2× slower measured on 2 cores), the driver's choice
    elsewhere."""
    import pyopencl as cl
    return (1,) if device.type & cl.device_type.CPU else None


def evaluate(design: M.Design, opts=None, device=None, precision: str = "float64",
             stages: dict | None = None, block: int | None = None) -> dict:
    """``kernels.reference.evaluate`` computed by six OpenCL kernels: ``evaluate_deep_kernel`` (one
    work-item per (design, DEEP_STRIDE-th sample): the candidates there, the overlapping ones listed),
    ``evaluate_ceiling_kernel`` (one per design: reference.deep_ceiling),
    ``evaluate_overlap_kernel`` (one per listed sample: Clearance.deepen), for grouped rows
    ``evaluate_low_kernel`` and ``evaluate_group_kernel`` (each run's lowest coarse samples, which the
    sweep prunes against), ``evaluate_sweep_kernel``
    (one work-item per design: the sweep over ``opts.psi_samples`` ψ, its three best local minima of
    each metric, engaged teeth), ``evaluate_refine_kernel`` (one work-item per refinement task and
    design) and ``evaluate_finish_kernel`` (the best candidates, the gap at the corner minima's ψ,
    backlash,
    radial clearances, feasible). Same keys, shapes and units (mm, rad): float64 arrays of shape (n,),
    ``engaged_teeth`` (n, len(opts.engaged_thresholds)), ``feasible`` bool. ``device``: a pyopencl
    Device (None: the first one found); ``precision``: "float64" (needs cl_khr_fp64) or "float32".
    ``opts`` is checked by kernels.pipeline.check_options (ValueError naming the option).

    On a GPU a batch larger than ``block`` designs (default kernels.pipeline.PIPELINE_DESIGNS) is
    evaluated in blocks queued one after the other, so that the host builds a block's inputs while
    the device runs the one before; a design's result does not depend on its block (the exact
    kinematics' series are solved once for the batch: kernels.inputs.kinematics_rows). ``stages``: a
    dict to receive the seconds of each stage of a one-block evaluation (kernels.pipeline.StageClock;
    the queue is then finished between them). On a GPU the designs of one wave generator are evaluated
    side by side (kernels.pipeline.wave_order; the results in the batch's order)."""
    import pyopencl as cl
    opts = P.check_options(opts)
    device, dtype = _prepare(device, precision)
    gpu = not (device.type & cl.device_type.CPU)
    first = order = None
    group = P.row_groups(design, opts)
    if P.group_waves(gpu):        # designs of one wave generator side by side (pipeline.wave_order)
        first = inputs.solve_kinematics(design)
        order = P.wave_order(design, first)
        if order is not None:
            design, first = M.take_designs(design, order), inputs.solved_rows(first, order)
            group = None if group is None else group[order]
    n = M.batch_size(design)
    whole, start = [], [0]

    def launch(part, st):
        # blocks come in order; one of several gets its rows of the whole batch's series, solved once
        rows = slice(start[0], start[0] + M.batch_size(part))
        start[0] = rows.stop
        kin = solved = lip = None
        if rows != slice(0, n) or first is not None:
            if not whole:
                s = inputs.solve_kinematics(design) if first is None else first
                whole.append((inputs.kinematics_inputs(design, dtype, s), s,
                              P.psi_bounds(design, opts, dtype, s) if opts.minima else None))
            kin = inputs.kinematics_rows(whole[0][0], rows)
            solved = inputs.solved_rows(whole[0][1], rows)
            lip = None if whole[0][2] is None else whole[0][2][rows]
        return evaluate_launch(part, opts, device, precision, st, kin, solved,
                               None if group is None else group[rows], lip)

    res = P.evaluate_in_blocks(design, launch, evaluate_collect, block, gpu, stages)
    return res if order is None else P.in_order(res, order)


def evaluate_launch(design: M.Design, opts, device, precision: str, stages: dict | None = None,
                    kinematics=None, solved=None, group=None, lip=None):
    """One block's inputs built and its buffers made, its six kernels and the reads of its results
    queued without waiting (see :func:`evaluate`); returns the handle that :func:`evaluate_collect`
    finishes. ``kinematics``: the block's kernels.inputs.kinematics_inputs (kinematics_rows of the
    whole batch's); None: solved here for ``design``. ``group``: the block's rows' groups (rows of
    kernels.pipeline.row_groups of the whole batch; None: row_groups of ``design`` as a batch of its
    own, which is None for opts.group_size 1); ``lip``: the block's rows of kernels.pipeline.psi_bounds
    of the whole batch (None: computed for ``design``)."""
    import pyopencl as cl
    device, dtype = _prepare(device, precision)
    clock = P.StageClock(stages, lambda: _queue(device)[1].finish())
    plan = P.launch_plan(design, opts)
    if kinematics is None:
        solved = inputs.solve_kinematics(design)
    host = wave_inputs(design, dtype, kinematics, solved)   # geometry, harmonics, the exact kinematics' series
    clock("inputs")
    n, k, cand, cols = plan.n, plan.n_psi, plan.candidates, plan.deep_columns
    period = dtype(plan.period)
    thr = np.ascontiguousarray(plan.thresholds, dtype=dtype)
    out = np.zeros((n, len(P.RESULT_COLUMNS)), dtype=dtype)
    eng = np.zeros((n, thr.size), dtype=dtype)
    events, keep = [], []
    if n and not opts.minima:
        # no sweep (reference.Options.minima): the finish kernel alone, on no candidate (+inf at ψ 0)
        # and every row out of play (no gap at the corner minima's ψ)
        ctx, queue = _queue(device)
        prg = _program(device, precision)
        mf = cl.mem_flags
        ro = mf.READ_ONLY | mf.COPY_HOST_PTR
        wave, bufs = _wave_args(ctx, *host)
        sym = cl.Buffer(ctx, ro, hostbuf=plan.symmetric)
        rx = cl.Buffer(ctx, ro, hostbuf=np.zeros(n * P.CANDIDATE_SLOTS, dtype=dtype))
        rf = cl.Buffer(ctx, ro, hostbuf=np.full(n * P.CANDIDATE_SLOTS, np.inf, dtype=dtype))
        away = cl.Buffer(ctx, ro, hostbuf=np.ones(n, dtype=np.int32))
        obuf = cl.Buffer(ctx, mf.WRITE_ONLY, out.nbytes)
        clock("upload")
        knl = cl.Kernel(prg, "evaluate_finish_kernel")
        knl.set_args(np.int32(n), *wave, sym, rx, rf, period, np.int32(cand),
                     *(dtype(m) for m in plan.margins), dtype(plan.minor), np.int32(bool(opts.prune)),
                     np.int32(1), away, obuf)
        cl.enqueue_nd_range_kernel(queue, knl, (n,), _design_local_size(device))
        clock("finish")
        events.append(cl.enqueue_copy(queue, out, obuf, is_blocking=False))
        keep = [bufs, sym, rx, rf, away, obuf]
    elif n:
        ctx, queue = _queue(device)
        prg = _program(device, precision)
        mf = cl.mem_flags
        ro = mf.READ_ONLY | mf.COPY_HOST_PTR
        item = np.dtype(dtype).itemsize
        wave, bufs = _wave_args(ctx, *host)    # geo, nh, order, a, b, exact, step, terms, kin, wg
        sym = cl.Buffer(ctx, ro, hostbuf=plan.symmetric)
        # a mirror-symmetric cycle swept over its half ψ ≥ 0 (reference.mirror_half)
        half = cl.Buffer(ctx, ro, hostbuf=plan.half)
        tbuf = cl.Buffer(ctx, ro, hostbuf=thr if thr.size else np.zeros(1, dtype=dtype))
        obuf = cl.Buffer(ctx, mf.WRITE_ONLY, out.nbytes)
        ebuf = cl.Buffer(ctx, mf.WRITE_ONLY, max(eng.nbytes, 8))
        slots = n * P.CANDIDATE_SLOTS
        ck = cl.Buffer(ctx, mf.READ_WRITE, slots * 4)
        cv = cl.Buffer(ctx, mf.READ_WRITE, slots * item)
        gm = cl.Buffer(ctx, mf.READ_WRITE, n * item)
        rx = cl.Buffer(ctx, mf.READ_WRITE, slots * item)
        rf = cl.Buffer(ctx, mf.READ_WRITE, slots * item)
        local = _design_local_size(device)
        # the deepest-overlap search on every DEEP_STRIDE-th sample, its own launch (Clearance.deepen)
        deep = cl.Buffer(ctx, mf.READ_WRITE, n * cols * P.DEEP_VALUES * item)   # (n, cols, DEEP_VALUES)
        # the overlapping deep samples listed (their count, their indices)
        counts = cl.Buffer(ctx, mf.READ_WRITE | mf.COPY_HOST_PTR, hostbuf=np.zeros(1, dtype=np.int32))
        active = plan.deep_active
        listed = cl.Buffer(ctx, mf.READ_WRITE, max(1, active) * 4)
        # the ψ-Lipschitz bound of each design for the pruned sweep and refinement (zeros, unread,
        # when opts.prune is off)
        lip = cl.Buffer(ctx, ro, hostbuf=P.psi_bounds(design, opts, dtype, solved) if lip is None else
                        np.ascontiguousarray(lip))
        prune = np.int32(bool(opts.prune))
        ceiling = cl.Buffer(ctx, mf.READ_WRITE, n * item)   # the deep searches' ceilings
        # the gap's group bounds (evaluate_group_kernel)
        runs = P.block_runs(design, opts, group)
        grouped = np.int32(runs is not None)
        run_first = cl.Buffer(ctx, ro, hostbuf=runs[0] if grouped else np.zeros(2, np.int32))
        run = cl.Buffer(ctx, ro, hostbuf=runs[1] if grouped else np.zeros(1, np.int32))
        n_runs = runs[0].size - 1 if grouped else 1
        bound = cl.Buffer(ctx, mf.READ_WRITE, 3 * n_runs * item)       # per run and metric
        away = cl.Buffer(ctx, mf.READ_WRITE, (n if grouped else 1) * 4)  # rows out of play
        pruned = bool(grouped) and bool(opts.prune)   # the sweep's pruning against each run's lows
        low = cl.Buffer(ctx, mf.READ_WRITE, 3 * (n if opts.prune else 1) * item)         # per row
        group_low = cl.Buffer(ctx, mf.READ_WRITE, 3 * (n_runs if pruned else 1) * item)  # per run
        halves = cols // 2          # the coarse pass's second level: deep samples between two of level 2
        todo_count = cl.Buffer(ctx, mf.READ_WRITE | mf.COPY_HOST_PTR, hostbuf=np.zeros(1, dtype=np.int32))
        todo = cl.Buffer(ctx, mf.READ_WRITE, max(1, n * halves if opts.prune else 1) * 4)
        clock("upload")
        wave, shared = placement_table(ctx, queue, prg, host, wave, k, period)
        clock("kinematics")
        grp = cl.Kernel(prg, "evaluate_group_kernel")
        knl = cl.Kernel(prg, "evaluate_deep_kernel")
        if opts.prune:                  # reference.pruned_sweep's coarse pass in two levels
            knl.set_args(np.int32(n), *wave, half, np.int32(k), period, np.int32(cols), np.int32(2), deep,
                         counts, listed)
            cl.enqueue_nd_range_kernel(queue, knl, (halves + 1, n), None)
            knl = cl.Kernel(prg, "evaluate_low_kernel")
            knl.set_args(np.int32(n), half, deep, np.int32(cols), np.int32(k), np.int32(2), low)
            cl.enqueue_nd_range_kernel(queue, knl, (n,), local)
            if pruned:
                grp.set_args(np.int32(n_runs), run_first, low, np.int32(3), np.int32(1), np.int32(0),
                             np.int32(1), group_low)
                cl.enqueue_nd_range_kernel(queue, grp, (n_runs,), None)
            if halves:
                knl = cl.Kernel(prg, "evaluate_skip_kernel")
                knl.set_args(np.int32(n), half, lip, np.int32(thr.size), tbuf, np.int32(k), period,
                             np.int32(cols), np.int32(halves), np.int32(pruned), run, low, group_low, deep,
                             todo_count, todo)
                cl.enqueue_nd_range_kernel(queue, knl, (halves, n), None)
                knl = cl.Kernel(prg, "evaluate_odd_kernel")
                knl.set_args(*wave, np.int32(k), period, np.int32(cols), todo_count, todo, deep, counts, listed)
                cl.enqueue_nd_range_kernel(queue, knl, (n * halves,), None)
        else:
            knl.set_args(np.int32(n), *wave, half, np.int32(k), period, np.int32(cols), np.int32(0), deep,
                         counts, listed)
            cl.enqueue_nd_range_kernel(queue, knl, (cols, n), None)
        if active:
            knl = cl.Kernel(prg, "evaluate_ceiling_kernel")
            knl.set_args(np.int32(n), half, deep, np.int32(cols), lip, prune, np.int32(k), period, ceiling)
            cl.enqueue_nd_range_kernel(queue, knl, (n,), local)
            knl = cl.Kernel(prg, "evaluate_overlap_kernel")
            knl.set_args(*wave, np.int32(k), period, np.int32(cols), counts, listed, ceiling, deep)
            cl.enqueue_nd_range_kernel(queue, knl, (active,), None)
        if pruned:                      # each run's lowest coarse samples (pruned_sweep's group)
            knl = cl.Kernel(prg, "evaluate_low_kernel")
            knl.set_args(np.int32(n), half, deep, np.int32(cols), np.int32(k), np.int32(0), low)
            cl.enqueue_nd_range_kernel(queue, knl, (n,), local)
            grp.set_args(np.int32(n_runs), run_first, low, np.int32(3), np.int32(1), np.int32(0), np.int32(1),
                         group_low)
            cl.enqueue_nd_range_kernel(queue, grp, (n_runs,), None)
        clock("deep")
        knl = cl.Kernel(prg, "evaluate_sweep_kernel")
        knl.set_args(np.int32(n), *wave, half, deep, np.int32(cols), np.int32(thr.size), tbuf, lip, prune,
                     np.int32(k), period, np.int32(pruned), run, group_low, ck, cv, gm, ebuf)
        cl.enqueue_nd_range_kernel(queue, knl, (n,), local)
        clock("sweep")
        knl = cl.Kernel(prg, "evaluate_refine_kernel")
        for rank in range(cand):        # in order: each rank's pruning reads the results before it
            if grouped:                 # the group bounds: the rank-0 samples, then each rank's results
                values, col = (rf, rank - 1) if rank else (cv, 0)
                grp.set_args(np.int32(n_runs), run_first, values, np.int32(P.CANDIDATE_SLOTS), np.int32(3),
                             np.int32(col), np.int32(rank == 0), bound)
                cl.enqueue_nd_range_kernel(queue, grp, (n_runs,), None)
            knl.set_args(np.int32(n), *wave, ck, cv, gm, lip, prune, np.int32(k), period,
                         np.int32(plan.iters), np.int32(rank), grouped, run, bound, rx, rf, away)
            cl.enqueue_nd_range_kernel(queue, knl, (n, 3), None if local is None else (1, 1))
        clock("refine")
        knl = cl.Kernel(prg, "evaluate_finish_kernel")
        knl.set_args(np.int32(n), *wave, sym, rx, rf, period, np.int32(cand),
                     *(dtype(m) for m in plan.margins), dtype(plan.minor), prune, grouped, away, obuf)
        cl.enqueue_nd_range_kernel(queue, knl, (n,), local)
        clock("finish")
        events.append(cl.enqueue_copy(queue, out, obuf, is_blocking=False))
        if eng.size:
            events.append(cl.enqueue_copy(queue, eng, ebuf, is_blocking=False))
        keep = [bufs, sym, half, tbuf, obuf, ebuf, ck, cv, gm, rx, rf, deep, counts, listed,
                lip, ceiling, shared, run_first, run, bound, away, low, group_low, todo_count, todo]   # alive until read
    return out, eng, events, clock, keep


def evaluate_collect(handle) -> dict:
    """The results of an :func:`evaluate_launch` (waits for its reads)."""
    out, eng, events, clock, _ = handle
    for ev in events:
        ev.wait()
    res = P.collect(out, eng)
    clock("read")
    return res


def _sweep_minima_kernel(design: M.Design, n_psi: int, device, precision: str, with_gap: bool):
    """(device, queue, kernel with its arguments set, n, out, buffers) of :func:`sweep_minima`."""
    import pyopencl as cl
    device, dtype = _prepare(device, precision)
    n_psi = P.check_psi_samples(n_psi, "n_psi")
    host = wave_inputs(design, dtype)
    n = host[0].shape[0]
    out = np.zeros((n, 3), dtype=dtype)
    if not n:
        return device, None, None, n, out, ()
    ctx, queue = _queue(device)
    prg = _program(device, precision)
    wave, bufs = _wave_args(ctx, *host)
    obuf = cl.Buffer(ctx, cl.mem_flags.WRITE_ONLY, out.nbytes)
    knl = cl.Kernel(prg, "sweep_min_kernel" if with_gap else "sweep_tips_kernel")
    knl.set_args(np.int32(n), *wave, np.int32(n_psi), dtype(M.cycle_period(design)), obuf)
    return device, queue, knl, n, out, (bufs, obuf)


def sweep_minima(design: M.Design, n_psi: int, device=None, precision: str = "float32",
                 with_gap: bool = True) -> np.ndarray:
    """Sampled minima (n, 3) [mm] of h_RG, h_GR and (``with_gap``) the candidate gap over ``n_psi``
    (at least 2) samples of one engagement [−P/2, P/2], reduced in the kernel ``sweep_min_kernel``
    (``sweep_tips_kernel`` without the gap); no refinement (for benchmarks). Without the gap, column 2
    is +inf. float64 array."""
    import pyopencl as cl
    device, queue, knl, n, out, keep = _sweep_minima_kernel(design, n_psi, device, precision, with_gap)
    if n:
        cl.enqueue_nd_range_kernel(queue, knl, (n,), _design_local_size(device))
        cl.enqueue_copy(queue, out, keep[1])
        queue.finish()
    return out.astype(np.float64)


def sweep_minima_launcher(design: M.Design, n_psi: int, device=None, precision: str = "float32",
                          with_gap: bool = True):
    """For benchmarks: the buffers of :func:`sweep_minima` made once; returns a function that enqueues
    ``sweep_min_kernel`` (``sweep_tips_kernel`` without the gap) and waits for it (the kernel's own time)."""
    import pyopencl as cl
    device, queue, knl, n, _, keep = _sweep_minima_kernel(design, n_psi, device, precision, with_gap)

    def run():
        assert keep                          # the kernel's arguments live as long as the launcher
        cl.enqueue_nd_range_kernel(queue, knl, (n,), _design_local_size(device))
        queue.finish()
    return run
