"""Design·ψ evaluations per second of every backend and precision on one fixed grid, against the NumPy
reference run in the same process, and against a ceiling kernel measured in the same run.

    python benchmarks/kernels_speed.py [--grid 24x24x2] [--psi 721] [--backends warp:cpu,opencl]
                                       [--kinematics exact|first-order] [--json-out FILE]

The grid: Z 200/202, m = 0.2 mm, α0 = 20°, ξ_R ∈ [−0.2, 1.2] × ξ_G ∈ [−0.2, 1.4] × w0 ∈ [0.8, 1.2] m,
ψ over one engagement; ``--kinematics`` exact (the default, MODEL.md §2.1) or first-order (§2.2).
Rows:

* sweep, tip corners: h_RG and h_GR at every sample, reduced to their minima inside the kernel
  (``sweep_tips_kernel``);
* sweep, + gap: the same with every candidate point of the whole-body gap (``sweep_min_kernel``);
* full: ``evaluate`` (sweep with streamed local minima, deepest overlap on every 6th sample where
  bodies overlap, golden-section refinement of each minimum, backlash, engaged teeth, radial
  clearances); "refinement" is full − (sweep + gap), reported as a time. Every design of the grid
  has a mirror-symmetric cycle, which ``evaluate`` sweeps over its half ψ ≥ 0 (``Options.mirror``):
  the rate counts the grid's design·ψ points (the map made per second), of which it evaluates about
  half; the time of the whole sweep (mirror off) is printed beside it, and on single-launch devices
  (not Warp's CPU, whose blocks run on threads) the seconds of each stage of one evaluation
  (host inputs and transfer, deepest overlap, sweep, refinement, finish, read back;
  kernels.pipeline.StageClock);
* ceiling: a kernel that runs, per design·ψ, the same special functions as one tip-corner
  evaluation (``SPECIAL``: 38 sin, 4 cos, 55 sqrt, 9 atan2, 1 atan, counted from the code; four
  independent chains, counts rounded down to multiples of four) on registers,
  with no memory traffic; "of ceiling" is the tip-corner sweep's rate over the ceiling's.

NumPy runs the reference on a subset of the designs (rates are per point). Each timing is the best
of ``--repeat`` runs after one warm-up (compilation excluded).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from kernels import model as M  # noqa: E402
from kernels import reference as R  # noqa: E402
from kernels.backends import BackendError, get_backend  # noqa: E402

# special functions of one tip-corner evaluation (h_RG + h_GR at one ψ, a cosine-cam design on its
# nominal place), counted from the kernels' code (recounted 2026-12-14; the counts before, sin 35,
# cos 9, sqrt 47, acos 8, were stale: no acos is left on this path since the involute angle became
# roll_involute's series):
#   placement: cos nψ, sin nψ, sqrt ρ, atan2 (tilt), atan (μ), sin/cos of θ, ψ_t, ψ_t − θ
#              → sin 4, cos 4, sqrt 1, atan2 1, atan 1;
#   2 flexspline tip corners: flex_to_circ (sqrt, atan2; its sin(ang/2), sin(ang) are per-design
#              constants, not counted), sd_circ (roll_involute 2 sqrt, flank 1 sqrt, 2 point
#              distances: sin + sqrt each) → sin 4, sqrt 12, atan2 2;
#   6 circular spline tip corners: circ_to_flex (2 sin, sqrt, atan2), sd_flex (3 sqrt of the flank,
#              3 point distances: sin + sqrt each) → sin 30, sqrt 42, atan2 6.
# sd_flex takes the cosine and sine of its radial line only where r_bR > r_fR, which no design of this
# grid has (Z 200, m 0.2: r_bR 18.79 mm, r_fR ≥ 19.71 mm). The ceiling runs them as four independent
# chains (the counts rounded down to multiples of 4).
SPECIAL = dict(sin=38, cos=4, sqrt=55, atan2=9, acos=0, atan=1)


def grid_design(nx, ny, nw, kinematics="exact"):
    xr, xg, w = np.meshgrid(np.linspace(-0.2, 1.2, nx), np.linspace(-0.2, 1.4, ny),
                            np.linspace(0.8, 1.2, nw) * 0.2, indexing="ij")
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=xr.ravel(), x_circ=xg.ravel(), w0=w.ravel(),
                 kinematics=kinematics)
    M.validate(d)
    return d


def subset(d: M.Design, idx):
    pick = lambda v: np.asarray(v)[idx] if np.ndim(v) else v
    return d.with_(x_flex=pick(d.x_flex), x_circ=pick(d.x_circ), w0=pick(d.w0))


def best_time(fn, repeat):
    fn()                                   # warm-up: compiles, caches
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


# ---------------------------------------------------------------------------- ceiling kernels

def warp_ceiling(n, n_psi, device, precision):
    from kernels import warp_kernels as W
    wp = W._warp()
    real = wp.float32 if precision == "float32" else wp.float64
    key = ("ceiling", precision)
    if key not in _CEIL:
        @wp.kernel
        def ceiling(n_psi: int, n_sin: int, n_cos: int, n_sqrt: int, n_atan2: int, n_acos: int,
                    n_atan: int, out: wp.array(dtype=real)):
            i = wp.tid()
            x0 = real(float(i)) * real(1e-7) + real(0.1)
            x1 = x0 + real(0.01)
            x2 = x0 + real(0.02)
            x3 = x0 + real(0.03)
            acc = real(0.0)
            # every chain keeps its argument near 1 (a chain that shrank towards 0, as atan2(x, 1.3)
            # alone did until 2026-12-14, runs into subnormal numbers, slow on CPUs)
            for s in range(n_psi):
                # four independent chains per function, as the real kernel has independent corners
                for j in range(n_sin // 4):
                    x0 = wp.sin(x0) + real(0.7)
                    x1 = wp.sin(x1) + real(0.7)
                    x2 = wp.sin(x2) + real(0.7)
                    x3 = wp.sin(x3) + real(0.7)
                for j in range(n_cos // 4):
                    x0 = wp.cos(x0) + real(0.1)
                    x1 = wp.cos(x1) + real(0.1)
                    x2 = wp.cos(x2) + real(0.1)
                    x3 = wp.cos(x3) + real(0.1)
                for j in range(n_sqrt // 4):
                    x0 = wp.sqrt(x0 + real(0.5))
                    x1 = wp.sqrt(x1 + real(0.5))
                    x2 = wp.sqrt(x2 + real(0.5))
                    x3 = wp.sqrt(x3 + real(0.5))
                for j in range(n_atan2 // 4):
                    x0 = wp.atan2(x0, real(1.3)) + real(0.5)
                    x1 = wp.atan2(x1, real(1.3)) + real(0.5)
                    x2 = wp.atan2(x2, real(1.3)) + real(0.5)
                    x3 = wp.atan2(x3, real(1.3)) + real(0.5)
                for j in range(n_acos // 4):
                    x0 = wp.acos(x0 * real(0.9))
                    x1 = wp.acos(x1 * real(0.9))
                    x2 = wp.acos(x2 * real(0.9))
                    x3 = wp.acos(x3 * real(0.9))
                for j in range(n_atan):
                    x0 = wp.atan(x0 + real(0.2))
                acc = acc + x0 + x1 + x2 + x3
            out[i] = acc
        _CEIL[key] = ceiling
    k = _CEIL[key]
    counts = [n_psi] + [SPECIAL[s] for s in ("sin", "cos", "sqrt", "atan2", "acos", "atan")]
    # on Warp's CPU device the backend runs one launch per core in threads: so does the ceiling
    threads = (os.cpu_count() or 1) if device == "cpu" else 1
    sizes = [len(b) for b in np.array_split(np.arange(n), threads)]
    outs = [wp.zeros(m, dtype=real, device=device) for m in sizes]

    def one(j):
        wp.launch(k, dim=sizes[j], inputs=counts, outputs=[outs[j]], device=device)
        wp.synchronize_device(device)

    def run():
        if threads == 1:
            one(0)
            return
        from concurrent.futures import ThreadPoolExecutor
        with ThreadPoolExecutor(threads) as ex:
            list(ex.map(one, range(threads)))
    return run


_CEIL: dict = {}

CL_CEILING = """
#ifdef SWG_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real;
#else
typedef float real;
#endif
__kernel void ceiling(int n_psi, int n_sin, int n_cos, int n_sqrt, int n_atan2, int n_acos, int n_atan,
                      __global real *out) {
    int i = get_global_id(0);
    real x0 = (real)i * (real)1e-7 + (real)0.1, x1 = x0 + (real)0.01, x2 = x0 + (real)0.02,
         x3 = x0 + (real)0.03, acc = 0;
    for (int s = 0; s < n_psi; ++s) {
        for (int j = 0; j < n_sin / 4; ++j) { x0 = sin(x0) + (real)0.7; x1 = sin(x1) + (real)0.7; x2 = sin(x2) + (real)0.7; x3 = sin(x3) + (real)0.7; }
        for (int j = 0; j < n_cos / 4; ++j) { x0 = cos(x0) + (real)0.1; x1 = cos(x1) + (real)0.1; x2 = cos(x2) + (real)0.1; x3 = cos(x3) + (real)0.1; }
        for (int j = 0; j < n_sqrt / 4; ++j) { x0 = sqrt(x0 + (real)0.5); x1 = sqrt(x1 + (real)0.5); x2 = sqrt(x2 + (real)0.5); x3 = sqrt(x3 + (real)0.5); }
        for (int j = 0; j < n_atan2 / 4; ++j) { x0 = atan2(x0, (real)1.3) + (real)0.5; x1 = atan2(x1, (real)1.3) + (real)0.5; x2 = atan2(x2, (real)1.3) + (real)0.5; x3 = atan2(x3, (real)1.3) + (real)0.5; }
        for (int j = 0; j < n_acos / 4; ++j) { x0 = acos(x0 * (real)0.9); x1 = acos(x1 * (real)0.9); x2 = acos(x2 * (real)0.9); x3 = acos(x3 * (real)0.9); }
        for (int j = 0; j < n_atan; ++j) x0 = atan(x0 + (real)0.2);
        acc += x0 + x1 + x2 + x3;
    }
    out[i] = acc;
}
"""


def opencl_ceiling(n, n_psi, backend, precision):
    import pyopencl as cl
    from kernels import opencl_kernels as K
    ctx, queue = K._queue(backend._device)
    prg = cl.Program(ctx, CL_CEILING).build(options=["-DSWG_DOUBLE"] if precision == "float64" else [])
    out = cl.Buffer(ctx, cl.mem_flags.WRITE_ONLY, n * (8 if precision == "float64" else 4))
    knl = prg.ceiling

    def run():
        knl(queue, (n,), None, *[np.int32(v) for v in [n_psi] + [SPECIAL[s] for s in
            ("sin", "cos", "sqrt", "atan2", "acos", "atan")]], out)
        queue.finish()
    return run


# ---------------------------------------------------------------------------- main

def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", default="24x24x2", help="ξ_R × ξ_G × w0 samples (24x24x2)")
    ap.add_argument("--psi", type=int, default=721, help="ψ samples per engagement (721)")
    ap.add_argument("--backends", default="warp:cpu,opencl", help="comma-separated backend specs")
    ap.add_argument("--precisions", default="float32,float64")
    ap.add_argument("--kinematics", default="exact", choices=M.KINEMATICS,
                    help="the grid's kinematics model (exact)")
    ap.add_argument("--numpy-designs", type=int, default=96, help="designs for the NumPy reference")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json-out", help="also write the figures as JSON")
    ap.add_argument("--no-whole", dest="whole", action="store_false",
                    help="skip the full evaluation with the whole sweep (Options.mirror off)")
    a = ap.parse_args()
    nx, ny, nw = (int(v) for v in a.grid.lower().split("x"))
    design = grid_design(nx, ny, nw, a.kinematics)
    n = nx * ny * nw
    pts = n * a.psi
    opts = R.Options(psi_samples=a.psi)
    whole = R.Options(psi_samples=a.psi, mirror=False)
    rows = []

    # the NumPy reference, same process, a subset of the same grid
    idx = np.linspace(0, n - 1, min(a.numpy_designs, n)).astype(int)
    sub = subset(design, idx)
    cl = R.Clearance(sub)
    psi = R.sweep_grid(cl.period, a.psi)
    grid = np.broadcast_to(psi, (cl.n, a.psi))
    t_np_corner = best_time(lambda: (cl.h_rg(grid), cl.h_gr(grid)), 1)
    t_np_gap = best_time(lambda: cl.sweep(grid), 1)
    t_np_full = best_time(lambda: R.evaluate(sub, opts), 1)
    np_pts = cl.n * a.psi
    ref = {"corner": np_pts / t_np_corner, "gap": np_pts / t_np_gap, "full": np_pts / t_np_full}
    rows.append(dict(backend="numpy", device="cpu", precision="float64", designs=cl.n,
                     corner_rate=ref["corner"], gap_rate=ref["gap"], full_rate=ref["full"],
                     refine_s=None, ceiling_rate=None))

    for spec in a.backends.split(","):
        for prec in a.precisions.split(","):
            try:
                be = get_backend(spec, prec)
            except BackendError as e:
                print(f"# skipped {spec} {prec}: {e}")
                continue
            sync = be.synchronize
            t_corner = best_time(lambda: (be.sweep_minima(design, a.psi, with_gap=False), sync()), a.repeat)
            t_gap = best_time(lambda: (be.sweep_minima(design, a.psi, with_gap=True), sync()), a.repeat)
            try:
                t_full = best_time(lambda: (be.evaluate(design, opts), sync()), a.repeat)
                # the same with the whole sweep of every cycle (no use of the mirror symmetry)
                t_whole = best_time(lambda: (be.evaluate(design, whole), sync()), 1) if a.whole else math.nan
            except BackendError as e:
                print(f"# {spec} {prec}: no full evaluation: {e}")
                t_full = t_whole = math.nan
            # the kernel alone (inputs prepared and on the device once): single-launch devices only
            t_kernel = math.nan
            if not (be.name == "warp" and be.device == "cpu"):
                if be.name == "warp":
                    from kernels import warp_kernels as WK
                    launch = WK.sweep_minima_launcher(design, a.psi, be.device, prec, with_gap=False)
                else:
                    from kernels import opencl_kernels as CK
                    launch = CK.sweep_minima_launcher(design, a.psi, be._device, prec, with_gap=False)
                t_kernel = best_time(launch, a.repeat)
            # the full evaluation's stages, the device synchronised between them (one run, warm)
            stages = {}
            if not (be.name == "warp" and be.device == "cpu") and math.isfinite(t_full):
                if be.name == "warp":
                    from kernels import warp_kernels as WK
                    WK.evaluate(design, opts, be.device, prec, stages=stages)
                else:
                    from kernels import opencl_kernels as CK
                    CK.evaluate(design, opts, be._device, prec, stages=stages)
            if be.name == "warp":
                ceil = warp_ceiling(n, a.psi, be.device, prec)
            else:
                ceil = opencl_ceiling(n, a.psi, be, prec)
            print(f"# {spec} {prec}: tip-corner sweep {t_corner:.3f} s (kernel alone {t_kernel:.3f} s), "
                  f"+ gap {t_gap:.3f} s, full {t_full:.3f} s (whole sweep, mirror off: {t_whole:.3f} s)",
                  flush=True)
            if stages:
                print(f"# {spec} {prec}: full evaluation by stage (synchronised; {sum(stages.values()):.3f} s): " +
                      ", ".join(f"{k} {v:.3f} s" for k, v in stages.items()), flush=True)
            t_ceil = best_time(ceil, a.repeat)
            rows.append(dict(backend=be.name, device=getattr(be, "device_name", be.device), precision=prec,
                             designs=n, corner_rate=pts / t_corner, gap_rate=pts / t_gap,
                             full_rate=pts / t_full, full_s=t_full, refine_s=t_full - t_gap,
                             full_whole_s=t_whole,
                             ceiling_rate=pts / t_ceil, kernel_corner_rate=pts / t_kernel,
                             stages_s=stages))

    info = dict(python=platform.python_version(), numpy=np.__version__, machine=platform.machine(),
                processor=platform.processor() or platform.machine(), cpus=os.cpu_count(),
                grid=a.grid, psi=a.psi, design_psi_points=pts, kinematics=a.kinematics)
    try:
        import warp
        info["warp"] = warp.config.version
    except ImportError:
        pass
    try:
        import pyopencl
        info["pyopencl"] = pyopencl.VERSION_TEXT
    except ImportError:
        pass
    print(f"grid {a.grid} = {n} designs × {a.psi} ψ = {pts:.3g} design·ψ points; " +
          ", ".join(f"{k} {v}" for k, v in info.items() if k not in ("grid", "psi", "design_psi_points")))
    hdr = (f"{'backend':<8} {'device':<34} {'prec':<8} {'tip-corner sweep /s':>20} {'×numpy':>8} "
           f"{'+gap sweep /s':>14} {'×numpy':>8} {'full /s':>10} {'×numpy':>8} {'refine s':>9} "
           f"{'ceiling /s':>11} {'of ceil':>8}")
    print(hdr)
    for r in rows:
        best = r["corner_rate"] if not (r.get("kernel_corner_rate", 0) > 0) else max(r["corner_rate"], r["kernel_corner_rate"])
        ceil = f"{r['ceiling_rate']:>11.3g} {best / r['ceiling_rate']:>8.0%}" if r["ceiling_rate"] else f"{'':>11} {'':>8}"
        ref_s = f"{r['refine_s']:>9.3f}" if r["refine_s"] is not None else f"{'':>9}"
        print(f"{r['backend']:<8} {str(r['device'])[:34]:<34} {r['precision']:<8} {r['corner_rate']:>20.3g} "
              f"{r['corner_rate'] / ref['corner']:>8.1f} {r['gap_rate']:>14.3g} {r['gap_rate'] / ref['gap']:>8.1f} "
              f"{r['full_rate']:>10.3g} {r['full_rate'] / ref['full']:>8.1f} {ref_s} {ceil}")
    for r in rows:
        if r.get("kernel_corner_rate", 0) > 0:
            print(f"# {r['backend']} {r['precision']}: tip-corner sweep kernel alone (inputs already on the device) "
                  f"{r['kernel_corner_rate']:.3g} /s = {r['kernel_corner_rate'] / r['ceiling_rate']:.0%} of the ceiling "
                  "(\"of ceil\" above uses the faster of the two)")
    if a.json_out:
        with open(a.json_out, "w") as fh:
            json.dump(dict(info=info, rows=rows), fh, indent=2)


if __name__ == "__main__":
    main()
