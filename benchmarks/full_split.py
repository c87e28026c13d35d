"""Where the full evaluation's time goes on one device (an experiment, not a figure of the table):
the full grid as the benchmark runs it, stage by stage (kernels.stages), the refinement's time by
metric (Warp only), then with fewer refinement steps or candidates, then the interfering and the
clear designs apart and sorted, so that divergence between designs of one GPU warp shows.

    python benchmarks/full_split.py [--grid 201x201x13] [--backend warp:cuda:0] [--precision float32]
        [--quick]    (stages, the refinement by metric and the pipeline's block sizes only)
"""
import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from kernels import backends as B          # noqa: E402
from kernels import reference as R         # noqa: E402
from benchmarks.kernels_speed import grid_design, subset   # noqa: E402


def timed(fn):
    fn()
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def stage_line(be, d, opts):
    """The stages of one warm evaluation, as one line."""
    st = {}
    if be.name == "warp":
        from kernels import warp_kernels as WK
        WK.evaluate(d, opts, be.device, be.precision, stages=st)
    else:
        from kernels import opencl_kernels as CK
        CK.evaluate(d, opts, be._device, be.precision, stages=st)
    return f"{sum(st.values()):.3f} s = " + ", ".join(f"{k} {v:.3f}" for k, v in st.items())


def refine_by_metric(be, d, opts):
    """Seconds of evaluate_refine_kernel with the candidates of one metric only (the others' tasks
    given no candidate), relaunched on the arrays of one evaluation (Warp)."""
    from kernels import warp_kernels as WK
    wp = WK._warp()
    ns = WK.build(be.precision)
    dev = be.device
    _, _, _, h = WK.evaluate_launch(d, opts, dev, be.precision)
    n = h["gmin"].shape[0]
    ck = h["cand_k"].numpy()
    out = []
    for name, cols_ in (("all", range(9)), ("h_rg", range(0, 3)), ("h_gr", range(3, 6)), ("gap", range(6, 9))):
        c2 = np.full_like(ck, -1)
        c2[:, list(cols_)] = ck[:, list(cols_)]
        cw = wp.array(c2, dtype=wp.int32, device=dev)

        def run():
            for rank in range(3):
                wp.launch(ns.evaluate_refine_kernel, dim=(3, n),
                          inputs=h["inputs"] + [cw, h["cand_v"], h["gmin"], h["lip"], int(bool(opts.prune)),
                                                h["n_psi"], ns.real(h["period"]), h["iters"], rank,
                                                h["grouped"], h["run"], h["bound"]],
                          outputs=[h["ref_x"], h["ref_f"], h["away"]], device=dev)
            wp.synchronize_device(dev)
        out.append(f"{name} {timed(run)[0]:.3f}")
    return ", ".join(out)


def pipeline_configs(be, d, opts):
    """The full evaluation's time with the batch in one block, and in blocks of 2^16 to 2^18
    designs on one or two CUDA streams (warp_kernels.evaluate's block and streams)."""
    from kernels import warp_kernels as WK
    n = d.x_flex.size
    out = []
    for block, streams in ((n, 1), (1 << 17, 1), (1 << 16, 2), (1 << 17, 2), (1 << 18, 2), (1 << 17, 3)):
        run = lambda: (WK.evaluate(d, opts, be.device, be.precision, block=block, streams=streams),
                       be.synchronize())
        t = min(timed(run)[0] for _ in range(2))
        out.append(f"({block}, {streams}) {t:.3f}")
    return ", ".join(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", default="201x201x13")
    ap.add_argument("--backend", default="warp:cuda:0")
    ap.add_argument("--precision", default="float32")
    ap.add_argument("--psi", type=int, default=721)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    nx, ny, nw = (int(v) for v in a.grid.split("x"))
    d = grid_design(nx, ny, nw)
    be = B.get_backend(a.backend, a.precision)
    opts = R.Options(psi_samples=a.psi)
    print(f"grid {a.grid}, {a.psi} ψ, {a.backend} {a.precision}", flush=True)
    print(f"stages, half sweep:  {stage_line(be, d, opts)}", flush=True)
    print(f"stages, whole sweep: {stage_line(be, d, R.Options(psi_samples=a.psi, mirror=False))}", flush=True)
    tight = R.Options(psi_samples=a.psi, psi_tol=1e-7)
    print(f"stages, psi_tol 1e-7 (the default before 2026-12-14, 5 more golden steps): "
          f"{stage_line(be, d, tight)}", flush=True)
    if be.name == "warp":
        print(f"refinement kernel by metric [s]: {refine_by_metric(be, d, opts)}", flush=True)
        print(f"pipeline (designs per block, streams) [s]: {pipeline_configs(be, d, opts)}", flush=True)
    if a.quick:
        return
    run = lambda des, o=None: be.evaluate(des, o or opts)
    t0, res = timed(lambda: run(d))
    n = res["min_gap"].size
    inter = np.nonzero(res["min_gap"] < 0)[0]
    clear = np.nonzero(res["min_gap"] >= 0)[0]
    print(f"grid {a.grid}: {n} designs, {inter.size} interfering; {a.backend} {a.precision}")
    print(f"full, default options            {t0:7.3f} s")
    t, _ = timed(lambda: run(d, R.Options(psi_samples=a.psi, refine_candidates=1)))
    print(f"full, 1 refinement candidate     {t:7.3f} s")
    t, _ = timed(lambda: run(d, R.Options(psi_samples=a.psi, psi_tol=1.0)))
    print(f"full, 1 golden step              {t:7.3f} s")
    t, _ = timed(lambda: run(d, R.Options(psi_samples=a.psi, psi_tol=1.0, refine_candidates=1)))
    print(f"full, 1 candidate, 1 step        {t:7.3f} s")
    ti, _ = timed(lambda: run(subset(d, inter)))
    tc, _ = timed(lambda: run(subset(d, clear)))
    print(f"interfering designs alone        {ti:7.3f} s  ({inter.size})")
    print(f"clear designs alone              {tc:7.3f} s  ({clear.size})")
    order = np.concatenate([inter, clear])
    ts, out = timed(lambda: run(subset(d, order)))
    same = np.array_equal(out["min_gap"], res["min_gap"][order])
    print(f"all, interfering first           {ts:7.3f} s  (same minima: {same})")
    # warps of 32 consecutive designs that mix interfering and clear ones, in the grid's order
    flag = (res["min_gap"] < 0)[: n // 32 * 32].reshape(-1, 32)
    mixed = np.mean(flag.any(axis=1) & ~flag.all(axis=1))
    print(f"warps of 32 mixing both kinds in grid order: {mixed:.1%}")


if __name__ == "__main__":
    main()
