"""OpenCL twin of the float64 reference's sweep (kernels/reference.py, MODEL.md §2, §3).

``sweep(design, psi)`` gives (h_RG, h_GR, gap_c) [mm], shape (n, k), exactly what
``kernels.reference.Clearance(design).sweep(psi)`` gives: the candidate-point gap, without the
deepest-overlap search (where the bodies overlap gap_c may understate the depth; ``Clearance.gap``
adds that search on the host).

``evaluate(design, opts)`` is ``kernels.reference.evaluate`` in five launches (kernels
``evaluate_deep_kernel``, one work-item per (design, DEEP_STRIDE-th sample): the candidate gap there,
the overlapping samples listed; ``evaluate_overlap_kernel``, one per listed sample: the deepest
overlap there (``Clearance.deepen``);
``evaluate_sweep_kernel``, one work-item per design: the streamed sweep with the three best local
minima of each metric and the engaged teeth;
``evaluate_refine_kernel``, one work-item per (refinement task, design): golden section;
``evaluate_finish_kernel``, one per design: the gap at the corner minima's ψ, backlash, radial
clearances, feasible),
the same keys, shapes and units. ``sweep_minima(design, n_psi)`` gives the sampled minima only
(kernels ``sweep_min_kernel`` and ``sweep_tips_kernel``, for benchmarks). Both follow kernels/warp_kernels.py function for
function. Measured by tests/test_opencl_kernels.py against ``reference.evaluate`` (300 random valid
designs per precision, 181 ψ, PoCL 3.1 CPU): float64 max |error| 5.3e-14 mm on every length,
3.4e-11 on engaged teeth, 1.8e-7 rad on the ψ of the minima, feasible equal; float32 ≤ 0.015 µm on
the minima, ≤ 0.02 µm on backlash and the radial clearances, 0.009 on engaged teeth. The flank-only
backlash (``side_gap``, model 1.1) in float32: max 0.0095 µm on 200 random designs (0.0037 µm for
r_G ≤ 50 mm), case C −177.8495 µm against −177.8505 µm (float64, and 2 m (ξ_G − ξ_R) sin α0). Time on PoCL
(2 CPU cores) for 1000 designs × 721 ψ (Z 200/202, m 0.2): about 12 s in either precision, half the
NumPy reference's.

The kernel source is ``kernels/clearance.cl``: the reference's per-point functions under the same
names, written once over a ``real`` type that is double with ``-DSWG_DOUBLE`` and float without.
The derived gear geometry (``kernels.model.geometry``) and the neutral radius are computed on the host
in float64 and passed per design (then rounded to float32 for a float32 build); the wave generator's
terms (``kernels.model.wave_harmonics``) are passed as shared orders and per-design a_n, b_n. One
launch covers a whole batch of designs × ψ samples (2-D NDRange).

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

Importing this module imports NumPy only; pyopencl is imported by the functions that need it.
"""
from __future__ import annotations

import getpass
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from . import model as M
from . import reference as R
from . import inputs
from .stages import StageClock

KERNEL_SOURCE = Path(__file__).with_name("clearance.cl")
GEO_FIELDS = len(M.Geometry._fields)   # 27, in the order of model.Geometry
GEO_STRIDE = GEO_FIELDS + 1            # then r_m
PRECISIONS = {"float64": np.float64, "float32": np.float32}

_contexts = {}   # device key -> (context, queue)
_programs = {}   # (device key, precision) -> built program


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
        opts = ["-DSWG_DOUBLE"] if precision == "float64" else ["-cl-fp32-correctly-rounded-divide-sqrt"]
        opts += [f"-DDEEP_STRIDE={int(R.DEEP_STRIDE)}", f"-DDEEP_ITERATIONS={int(R.DEEP_ITERATIONS)}",
                 f"-DPRUNE_MARGIN={float(R.PRUNE_MARGIN)!r}"]
        _programs[k] = cl.Program(ctx, KERNEL_SOURCE.read_text(encoding="utf-8")).build(options=opts)
    return _programs[k]


def kernel_inputs(design: M.Design, dtype=np.float64):
    """Host arrays of one batch: geo (n, GEO_STRIDE) = Geometry fields then r_m; order (nh,) int32;
    a, b (n, nh) in mm (kernels.inputs.kernel_inputs)."""
    geo, _, order, a, b = inputs.kernel_inputs(design, dtype, rm_column=True)
    return geo, order, a, b


def _prepare(device, precision):
    """(device, dtype) after checking the precision and the device's float64 support."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {sorted(PRECISIONS)} (got {precision!r})")
    device = default_device() if device is None else device
    if precision == "float64" and not has_fp64(device):
        raise RuntimeError(f"OpenCL device {device.name.strip()!r} has no float64 support "
                           "(cl_khr_fp64); use precision='float32'")
    return device, PRECISIONS[precision]


def sweep(design: M.Design, psi: np.ndarray, device=None, precision: str = "float64"):
    """(h_RG, h_GR, gap_c) [mm] of every design of the batch at the ψ [rad] given, as
    ``reference.Clearance(design).sweep(psi)``: ``psi`` of shape (k,) (the same samples for every
    design), (1, k) or (n, k); results (n, k). ``device``: a pyopencl Device (None: the first one
    found). ``precision``: "float64" (needs cl_khr_fp64) or "float32"."""
    import pyopencl as cl
    device, dtype = _prepare(device, precision)
    geo, order, a, b = kernel_inputs(design, dtype)
    n = geo.shape[0]
    psi = np.asarray(psi, dtype=float)
    if psi.ndim == 1:
        psi = psi[None, :]
    if psi.ndim != 2 or psi.shape[0] not in (1, n):
        raise ValueError(f"psi must have shape (k,), (1, k) or ({n}, k); got {psi.shape}")
    k = psi.shape[1]
    stride = 0 if psi.shape[0] == 1 else k
    psi_h = np.ascontiguousarray(psi, dtype=dtype)
    if n == 0 or k == 0:
        empty = np.zeros((n, k))
        return empty, empty.copy(), empty.copy()

    ctx, queue = _queue(device)
    prg = _program(device, precision)
    mf = cl.mem_flags
    ro = mf.READ_ONLY | mf.COPY_HOST_PTR
    bufs = [cl.Buffer(ctx, ro, hostbuf=x) for x in (geo, order, a, b, psi_h)]
    outs = [np.empty((n, k), dtype=dtype) for _ in range(3)]
    obufs = [cl.Buffer(ctx, mf.WRITE_ONLY, x.nbytes) for x in outs]
    knl = cl.Kernel(prg, "sweep")
    knl.set_args(np.int32(n), np.int32(k), bufs[0], np.int32(order.size), bufs[1], bufs[2], bufs[3],
                 bufs[4], np.int32(stride), *obufs)
    cl.enqueue_nd_range_kernel(queue, knl, (k, n), None)
    for host, buf in zip(outs, obufs):
        cl.enqueue_copy(queue, host, buf)
    queue.finish()
    return tuple(x.astype(np.float64) for x in outs)


def _design_local_size(device):
    """Work-group size of the one-work-item-per-design kernels: 1 on a CPU device (PoCL otherwise
    packs many designs into a work-group, and their cost differs enough, overlapping against
    clear, that the threads end unevenly: about 2× slower measured on 2 cores), the driver's choice
    elsewhere."""
    import pyopencl as cl
    return (1,) if device.type & cl.device_type.CPU else None




EVAL_COLUMNS = ("min_h_rg", "psi_h_rg", "min_h_gr", "psi_h_gr", "min_gap", "psi_gap", "backlash",
                "radial_major_tip", "radial_major_root", "radial_minor_tip", "feasible")


def _wave_buffers(ctx, geo, order, a, b):
    import pyopencl as cl
    ro = cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR
    # an empty array cannot back a buffer: pad to one element (never read when nh = 0)
    pad = lambda x: x if x.size else np.zeros(1, dtype=x.dtype)
    return [cl.Buffer(ctx, ro, hostbuf=pad(x)) for x in (geo, order, a, b)]


PIPELINE_DESIGNS = 1 << 17     # designs per block of a pipelined evaluation on a GPU


def evaluate(design: M.Design, opts=None, device=None, precision: str = "float64",
             stages: dict | None = None, block: int | None = None) -> dict:
    """``kernels.reference.evaluate`` computed by five OpenCL kernels: ``evaluate_deep_kernel`` (one
    work-item per (design, DEEP_STRIDE-th sample): the candidates there, the overlapping ones listed),
    ``evaluate_overlap_kernel`` (one per listed sample: Clearance.deepen), ``evaluate_sweep_kernel``
    (one work-item per design: the sweep over ``opts.psi_samples`` ψ, its three best local minima of
    each metric, engaged teeth), ``evaluate_refine_kernel`` (one work-item per refinement task and
    design) and ``evaluate_finish_kernel`` (the best candidates, the gap at the corner minima's ψ,
    backlash,
    radial clearances, feasible). Same keys, shapes and units (mm, rad): float64 arrays of shape (n,),
    ``engaged_teeth`` (n, len(opts.engaged_thresholds)), ``feasible`` bool. ``device``: a pyopencl
    Device (None: the first one found); ``precision``: "float64" (needs cl_khr_fp64) or "float32".

    On a GPU a batch larger than ``block`` designs (default PIPELINE_DESIGNS) is evaluated in blocks
    queued one after the other, so that the host builds a block's inputs while the device runs the
    one before; a design's result does not depend on its block. ``stages``: a dict to receive the
    seconds of each stage of a one-block evaluation (kernels.stages; the queue is then finished
    between them)."""
    import pyopencl as cl
    opts = opts or R.Options()
    device, dtype = _prepare(device, precision)
    n = M.batch_size(design)
    if block is None:
        gpu = not (device.type & cl.device_type.CPU)
        block = PIPELINE_DESIGNS if (gpu and stages is None) else n
    block = max(1, int(block))
    if n <= block:
        return evaluate_collect(evaluate_launch(design, opts, device, precision, stages))
    pending = [evaluate_launch(part, opts, device, precision) for part in inputs.design_blocks(design, block)]
    return inputs.concat_results([evaluate_collect(h) for h in pending])


def evaluate_launch(design: M.Design, opts, device, precision: str, stages: dict | None = None):
    """One block's inputs built and its buffers made, its five kernels and the reads of its results
    queued without waiting (see :func:`evaluate`); returns the handle that :func:`evaluate_collect`
    finishes."""
    import pyopencl as cl
    device, dtype = _prepare(device, precision)
    clock = StageClock(stages, lambda: _queue(device)[1].finish())
    geo, order, a, b = kernel_inputs(design, dtype)
    n = geo.shape[0]
    flags = M.symmetric_flags(design, n) if n else np.zeros(0, dtype=np.int32)
    clock("inputs")
    k = int(opts.psi_samples)
    if k < 2:
        raise ValueError(f"psi_samples must be at least 2 (got {k})")
    period = float(M.cycle_period(design) if opts.period is None else opts.period)
    iters = R.golden_iterations(period / (k - 1), opts.psi_tol)
    thr = np.ascontiguousarray(np.asarray(opts.engaged_thresholds, dtype=float).reshape(-1), dtype=dtype)
    out = np.zeros((n, len(EVAL_COLUMNS)), dtype=dtype)
    eng = np.zeros((n, thr.size), dtype=dtype)
    events, keep = [], []
    if n:
        ctx, queue = _queue(device)
        prg = _program(device, precision)
        mf = cl.mem_flags
        ro = mf.READ_ONLY | mf.COPY_HOST_PTR
        bufs = _wave_buffers(ctx, geo, order, a, b)
        sym = cl.Buffer(ctx, ro, hostbuf=flags)
        # a mirror-symmetric cycle swept over its half ψ ≥ 0 (reference.mirror_half)
        half = cl.Buffer(ctx, ro, hostbuf=np.ascontiguousarray(flags * np.int32(bool(opts.mirror))))
        tbuf = cl.Buffer(ctx, ro, hostbuf=thr if thr.size else np.zeros(1, dtype=dtype))
        obuf = cl.Buffer(ctx, mf.WRITE_ONLY, out.nbytes)
        ebuf = cl.Buffer(ctx, mf.WRITE_ONLY, max(eng.nbytes, 8))
        cand = int(opts.refine_candidates)
        if not 1 <= cand <= 3:                # the kernels keep the three best local minima of each metric
            raise ValueError(f"refine_candidates must be 1, 2 or 3 for the kernels (got {cand})")
        ck = cl.Buffer(ctx, mf.READ_WRITE, n * 9 * 4)
        cv = cl.Buffer(ctx, mf.READ_WRITE, n * 9 * np.dtype(dtype).itemsize)
        gm = cl.Buffer(ctx, mf.READ_WRITE, n * np.dtype(dtype).itemsize)
        rx = cl.Buffer(ctx, mf.READ_WRITE, n * 9 * np.dtype(dtype).itemsize)
        rf = cl.Buffer(ctx, mf.READ_WRITE, n * 9 * np.dtype(dtype).itemsize)
        local = _design_local_size(device)
        # the deepest-overlap search on every DEEP_STRIDE-th sample, its own launch (Clearance.deepen)
        cols = (k - 1) // R.DEEP_STRIDE + 1
        deep = cl.Buffer(ctx, mf.READ_WRITE, n * cols * 4 * np.dtype(dtype).itemsize)   # (n, cols, 4)
        # the overlapping deep samples listed (their count, their indices)
        counts = cl.Buffer(ctx, mf.READ_WRITE | mf.COPY_HOST_PTR, hostbuf=np.zeros(1, dtype=np.int32))
        active = inputs.deep_samples(flags * np.int32(bool(opts.mirror)), k)
        listed = cl.Buffer(ctx, mf.READ_WRITE, max(1, active) * 4)
        clock("upload")
        knl = cl.Kernel(prg, "evaluate_deep_kernel")
        knl.set_args(np.int32(n), bufs[0], np.int32(order.size), bufs[1], bufs[2], bufs[3], half,
                     np.int32(k), dtype(period), np.int32(cols), deep, counts, listed)
        cl.enqueue_nd_range_kernel(queue, knl, (cols, n), None)
        if active:
            knl = cl.Kernel(prg, "evaluate_overlap_kernel")
            knl.set_args(bufs[0], np.int32(order.size), bufs[1], bufs[2], bufs[3], np.int32(k), dtype(period),
                         np.int32(cols), counts, listed, deep)
            cl.enqueue_nd_range_kernel(queue, knl, (active,), None)
        clock("deep")
        knl = cl.Kernel(prg, "evaluate_sweep_kernel")
        knl.set_args(np.int32(n), bufs[0], np.int32(order.size), bufs[1], bufs[2], bufs[3], half, deep,
                     np.int32(cols), np.int32(thr.size), tbuf, np.int32(k), dtype(period), ck, cv, gm, ebuf)
        cl.enqueue_nd_range_kernel(queue, knl, (n,), local)
        clock("sweep")
        knl = cl.Kernel(prg, "evaluate_refine_kernel")
        knl.set_args(np.int32(n), bufs[0], np.int32(order.size), bufs[1], bufs[2], bufs[3], ck, cv, gm,
                     np.int32(k), dtype(period), np.int32(iters), np.int32(cand), rx, rf)
        cl.enqueue_nd_range_kernel(queue, knl, (n, 3 * cand), None if local is None else (1, 1))
        clock("refine")
        knl = cl.Kernel(prg, "evaluate_finish_kernel")
        knl.set_args(np.int32(n), bufs[0], np.int32(order.size), bufs[1], bufs[2], bufs[3], sym, rx, rf,
                     dtype(period), np.int32(cand), dtype(opts.margin_h_rg), dtype(opts.margin_h_gr),
                     dtype(opts.margin_gap), dtype(math.pi / int(design.waves)), obuf)
        cl.enqueue_nd_range_kernel(queue, knl, (n,), local)
        clock("finish")
        events.append(cl.enqueue_copy(queue, out, obuf, is_blocking=False))
        if eng.size:
            events.append(cl.enqueue_copy(queue, eng, ebuf, is_blocking=False))
        keep = [bufs, sym, half, tbuf, obuf, ebuf, ck, cv, gm, rx, rf, deep, counts, listed]   # alive until read
    return out, eng, events, clock, keep


def evaluate_collect(handle) -> dict:
    """The results of an :func:`evaluate_launch` (waits for its reads)."""
    out, eng, events, clock, _ = handle
    for ev in events:
        ev.wait()
    o = out.astype(np.float64)
    res = {name: o[:, j] for j, name in enumerate(EVAL_COLUMNS[:-1])}
    res["engaged_teeth"] = eng.astype(np.float64)
    res["feasible"] = o[:, -1] > 0.5
    clock("read")
    return res


def sweep_minima(design: M.Design, n_psi: int, device=None, precision: str = "float32",
                 with_gap: bool = True) -> np.ndarray:
    """Sampled minima (n, 3) [mm] of h_RG, h_GR and (``with_gap``) the candidate gap over ``n_psi``
    samples of one engagement [−P/2, P/2], reduced in the kernel ``sweep_min_kernel``
    (``sweep_tips_kernel`` without the gap); no refinement
    (for benchmarks). Without the gap, column 2 is +inf. float64 array."""
    import pyopencl as cl
    device, dtype = _prepare(device, precision)
    n_psi = int(n_psi)
    if n_psi < 2:
        raise ValueError(f"n_psi must be at least 2 (got {n_psi})")
    geo, order, a, b = kernel_inputs(design, dtype)
    n = geo.shape[0]
    out = np.zeros((n, 3), dtype=dtype)
    if n:
        ctx, queue = _queue(device)
        prg = _program(device, precision)
        bufs = _wave_buffers(ctx, geo, order, a, b)
        obuf = cl.Buffer(ctx, cl.mem_flags.WRITE_ONLY, out.nbytes)
        knl = cl.Kernel(prg, "sweep_min_kernel" if with_gap else "sweep_tips_kernel")
        knl.set_args(np.int32(n), bufs[0], np.int32(order.size), bufs[1], bufs[2], bufs[3],
                     np.int32(n_psi), dtype(M.cycle_period(design)), obuf)
        cl.enqueue_nd_range_kernel(queue, knl, (n,), _design_local_size(device))
        cl.enqueue_copy(queue, out, obuf)
        queue.finish()
    return out.astype(np.float64)




def sweep_minima_launcher(design: M.Design, n_psi: int, device=None, precision: str = "float32",
                          with_gap: bool = True):
    """For benchmarks: the buffers of :func:`sweep_minima` made once; returns a function that enqueues
    ``sweep_min_kernel`` (``sweep_tips_kernel`` without the gap) and waits for it (the kernel's own time)."""
    import pyopencl as cl
    device, dtype = _prepare(device, precision)
    geo, order, a, b = kernel_inputs(design, dtype)
    n = geo.shape[0]
    ctx, queue = _queue(device)
    prg = _program(device, precision)
    bufs = _wave_buffers(ctx, geo, order, a, b)
    obuf = cl.Buffer(ctx, cl.mem_flags.WRITE_ONLY, n * 3 * np.dtype(dtype).itemsize)
    knl = cl.Kernel(prg, "sweep_min_kernel" if with_gap else "sweep_tips_kernel")
    knl.set_args(np.int32(n), bufs[0], np.int32(order.size), bufs[1], bufs[2], bufs[3],
                 np.int32(int(n_psi)), dtype(M.cycle_period(design)), obuf)

    keep = (bufs, obuf)                      # the kernel's arguments live as long as the launcher

    def run():
        assert keep
        cl.enqueue_nd_range_kernel(queue, knl, (n,), _design_local_size(device))
        queue.finish()
    return run
