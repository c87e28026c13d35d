"""OpenCL twin of the float64 reference's sweep (kernels/reference.py, MODEL.md §2, §3).

``sweep(design, psi)`` gives (h_RG, h_GR, gap_c) [mm], shape (n, k), exactly what
``kernels.reference.Clearance(design).sweep(psi)`` gives: the candidate-point gap, without the
deepest-overlap search (where the bodies overlap gap_c may understate the depth; ``Clearance.gap``
adds that search on the host).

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
import os
import tempfile
from pathlib import Path

import numpy as np

from . import model as M

KERNEL_SOURCE = Path(__file__).with_name("clearance.cl")
GEO_FIELDS = len(M.Geometry._fields)   # 23, in the order of model.Geometry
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
        _programs[k] = cl.Program(ctx, KERNEL_SOURCE.read_text(encoding="utf-8")).build(options=opts)
    return _programs[k]


def kernel_inputs(design: M.Design, dtype=np.float64):
    """Host arrays of one batch: geo (n, GEO_STRIDE) = Geometry fields then r_m; order (nh,) int32;
    a, b (n, nh) in mm."""
    g = M.geometry(design)
    n = max(int(np.size(f)) for f in g)
    cols = [np.broadcast_to(np.asarray(f, dtype=float), (n,)) for f in g]
    cols.append(np.broadcast_to(np.asarray(M.neutral_radius(design), dtype=float), (n,)))
    geo = np.ascontiguousarray(np.stack(cols, axis=1), dtype=dtype)
    terms = M.wave_harmonics(design)
    order = np.array([t[0] for t in terms], dtype=np.int32)
    a = np.ascontiguousarray(np.stack([np.broadcast_to(np.asarray(t[1], dtype=float), (n,)) for t in terms], 1),
                             dtype=dtype)
    b = np.ascontiguousarray(np.stack([np.broadcast_to(np.asarray(t[2], dtype=float), (n,)) for t in terms], 1),
                             dtype=dtype)
    return geo, order, a, b


def sweep(design: M.Design, psi: np.ndarray, device=None, precision: str = "float64"):
    """(h_RG, h_GR, gap_c) [mm] of every design of the batch at the ψ [rad] given, as
    ``reference.Clearance(design).sweep(psi)``: ``psi`` of shape (k,) (the same samples for every
    design), (1, k) or (n, k); results (n, k). ``device``: a pyopencl Device (None: the first one
    found). ``precision``: "float64" (needs cl_khr_fp64) or "float32"."""
    import pyopencl as cl
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {sorted(PRECISIONS)} (got {precision!r})")
    dtype = PRECISIONS[precision]
    device = default_device() if device is None else device
    if precision == "float64" and not has_fp64(device):
        raise RuntimeError(f"OpenCL device {device.name.strip()!r} has no float64 support "
                           "(cl_khr_fp64); use precision='float32'")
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


def stack_designs(designs) -> M.Design:
    """One batch Design (fields of shape (n,)) from single designs with the same number of waves:
    harmonics are merged by order (a_n = b_n = 0 where a design lacks a term), a missing neutral radius
    becomes r_R. The reference and :func:`sweep` give each design's own values on the batch."""
    designs = list(designs)
    if not designs:
        raise ValueError("no designs")
    waves = {int(d.waves) for d in designs}
    if len(waves) != 1:
        raise ValueError("designs of one batch must have the same number of waves")
    names = ("z_flex", "z_circ", "module", "pressure_angle", "x_flex", "x_circ", "ha_flex", "ha_circ",
             "c_flex", "c_circ", "w0")
    kw = {f: np.array([float(getattr(d, f)) for d in designs]) for f in names}
    orders = sorted({int(h[0]) for d in designs for h in d.harmonics})
    harmonics = []
    for o in orders:
        a = np.zeros(len(designs))
        b = np.zeros(len(designs))
        for i, d in enumerate(designs):
            for n_, an, bn in d.harmonics:
                if int(n_) == o:
                    a[i] += float(an)
                    b[i] += float(bn)
        harmonics.append((o, a, b))
    rm = None
    if any(d.neutral_radius is not None for d in designs):
        rm = np.array([float(M.neutral_radius(d)) for d in designs])
    return M.Design(**kw, waves=waves.pop(), harmonics=tuple(harmonics), neutral_radius=rm)
