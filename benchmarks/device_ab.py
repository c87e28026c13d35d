"""A lean GPU run for a short device lease: the tip-corner sweep kernel alone and its ceiling, then the
full evaluation of the 201 × 201 × 13 grid with 721 ψ (half sweep of the mirror-symmetric cycles, then
the whole sweep), Warp float32 on cuda:0, for this checkout and for every other checkout named (an A/B
of two commits in one lease; each in its own process, its kernels from its own source).

    python benchmarks/device_ab.py [OTHER_CHECKOUT ...]

On the device machine, after the unpacking that benchmarks/device_run.sh does (PYTHONPATH with Warp,
WARP_CACHE_PATH with the cubins of every checkout, built here by each one's aot_build.py).
"""
import os
import subprocess
import sys

CODE = r'''
import sys, time
sys.path.insert(0, sys.argv[1])
from benchmarks import kernels_speed as KS
from kernels import backends as B, reference as R
nx, ny, nw, npsi = 201, 201, 13, 721
d = KS.grid_design(nx, ny, nw)
n = nx * ny * nw
pts = n * npsi
label = sys.argv[2]
if sys.argv[3] == "1":
    from kernels import warp_kernels as WK
    t = KS.best_time(WK.sweep_minima_launcher(d, npsi, "cuda:0", "float32", with_gap=False), 2)
    tc = KS.best_time(KS.warp_ceiling(n, npsi, "cuda:0", "float32"), 2)
    print(f"{label}: tip-corner kernel alone {pts / t:.3g} /s, ceiling {pts / tc:.3g} /s, {tc / t:.0%} of it",
          flush=True)
be = B.get_backend("warp:cuda:0", "float32")
for mirror in (True, False):
    opts = R.Options(psi_samples=npsi, mirror=mirror)
    be.evaluate(d, opts); be.synchronize()
    t0 = time.perf_counter(); r = be.evaluate(d, opts); be.synchronize(); dt = time.perf_counter() - t0
    print(f"{label}: full grid, {'half' if mirror else 'whole'} sweep {dt:.3f} s "
          f"(sum of min gap {float(r['min_gap'].sum()):.6f} mm)", flush=True)
'''


def main():
    here = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
    for k, root in enumerate([here] + [os.path.abspath(p) for p in sys.argv[1:]]):
        subprocess.run([sys.executable, "-c", CODE, root, os.path.basename(root) or root, "1" if k == 0 else "0"],
                       timeout=150, check=False)


if __name__ == "__main__":
    main()
