"""A lean GPU run for a short device lease: the tip-corner sweep kernel alone and its ceiling, then the
full evaluation of the 201 × 201 × 13 grid with 721 ψ (half sweep of the mirror-symmetric cycles, then
the whole sweep), Warp float32 on cuda:0, for this checkout and for every other checkout named (an A/B
of two commits in one lease; each in its own process, its kernels from its own source).

    python benchmarks/device_ab.py [OTHER_CHECKOUT ...]
    SWG_WARP_FAST_MATH=1 python benchmarks/device_ab.py     (this checkout with CUDA's fast math)
    AB_PIPELINE_DESIGNS=524288 python benchmarks/device_ab.py   (kernels.pipeline.PIPELINE_DESIGNS set so)
    python benchmarks/device_ab.py --compare     (every run's results in $OUT against this checkout's)

Each run's half-sweep results go to $OUT/ab_<k>_<label>.npz; the runs of one call are compared at its
end, --compare compares those of earlier calls (max |difference| per key).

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
import os
if os.environ.get("AB_PIPELINE_DESIGNS"):
    from kernels import pipeline as P
    P.PIPELINE_DESIGNS = int(os.environ["AB_PIPELINE_DESIGNS"])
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
    if mirror and len(sys.argv) > 4:
        import numpy as np
        np.savez(sys.argv[4], **{k: np.asarray(v) for k, v in r.items()})
'''


def compare(base, others):
    """The largest |difference| per key of every (label, path) in ``others`` against ``base``."""
    import numpy as np
    first = np.load(base[1])
    for label, path in others:
        if os.path.exists(path):
            other = np.load(path)
            diff = {k: float(np.max(np.abs(first[k].astype(float) - other[k].astype(float))))
                    for k in first.files if k in other.files}
            print(f"{base[0]} vs {label}: max |diff| " + ", ".join(f"{k} {v:.3g}" for k, v in diff.items()),
                  flush=True)


def main():
    here = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
    out = os.environ.get("OUT", "/tmp/out")
    os.makedirs(out, exist_ok=True)
    if sys.argv[1:] == ["--compare"]:
        import glob
        runs = [(os.path.basename(p)[:-4], p) for p in sorted(glob.glob(os.path.join(out, "ab_*.npz")))]
        base = [r for r in runs if r[0] == "ab_0_" + os.path.basename(here)]
        if base:
            compare(base[0], [r for r in runs if r != base[0]])
        return
    tag = "fast-math " if os.environ.get("SWG_WARP_FAST_MATH") == "1" else ""
    if os.environ.get("AB_PIPELINE_DESIGNS"):
        tag += f"blocks-{os.environ['AB_PIPELINE_DESIGNS']} "
    saved = []
    for k, root in enumerate([here] + [os.path.abspath(p) for p in sys.argv[1:]]):
        label = tag + (os.path.basename(root) or root)
        path = os.path.join(out, f"ab_{len(saved)}_{label.replace(' ', '_')}.npz")
        subprocess.run([sys.executable, "-c", CODE, root, label, "1" if k == 0 else "0", path],
                       timeout=150, check=False)
        saved.append((label, path))
    # every checkout's half-sweep results against the first's: the largest difference per key
    if os.path.exists(saved[0][1]):
        compare(saved[0], saved[1:])


if __name__ == "__main__":
    main()
