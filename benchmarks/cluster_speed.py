"""Speed-up of ``swg run --local-cluster N`` over one worker, on this machine.

    python benchmarks/cluster_speed.py                      # numpy reference, 1 and 2 workers
    python benchmarks/cluster_speed.py --backend warp:cpu --workers 1 2 --repeat 2

One study (the quickstart's gear; 13 x 15 x 3 = 585 designs, 361 psi, chunks of 16: 37 chunks, about
20-40 s serially with the NumPy reference on a 2-core machine) is run as a real ``swg`` command, first
in one process (no cluster), then on a LocalCluster of each worker count. Each run writes its own
file; every file must equal the single-process one bit for bit (checked). Printed per run: the wall
time of the whole command (cluster start included), the run time (from the first chunk submitted to
the file finished: what the cluster speeds up), designs/s over the run time, and the speed-up over
one worker. A control without Dask follows: two single-process runs of the study at once, whose
throughput over one alone is what this machine gives two processes (the ceiling of the speed-up;
below 2 where the cores are shared with other work or are hyperthreads of one core).
"""
from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]

STUDY = """
[gear]
z_flex = 200
z_circ = 202
module = 0.2
[grid]
x_flex = {{ start = 0.0, stop = 1.2, num = 13 }}
x_circ = {{ start = 0.0, stop = 1.4, num = 15 }}
w0_mm = {{ start = 0.18, stop = 0.22, num = 3 }}
[psi]
samples = 361
[evaluation]
engaged_thresholds_um = [5.0, 10.0]
backend = "{backend}"
precision = "{precision}"
chunk_designs = {chunk}
"""


def run(study: Path, out: Path, extra: list[str]) -> tuple[float, float, int]:
    """(wall s, run s, designs) of one ``swg run``."""
    cmd = [sys.executable, "-m", "explorer.cli", "run", str(study), "-o", str(out), "--overwrite",
           "--no-progress", *extra]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{r.stderr}")
    for line in r.stdout.splitlines()[1:]:
        print("      " + line.strip())
    with h5py.File(out, "r") as f:
        return wall, float(f.attrs["elapsed_s"]), int(f.attrs["n_designs"])


def pair(study: Path, tmp: Path) -> float:
    """Wall time of two single-process runs started together (no Dask)."""
    t0 = time.perf_counter()
    ps = [subprocess.Popen([sys.executable, "-m", "explorer.cli", "run", str(study), "-o", str(tmp / f"pair{i}.h5"),
                            "--overwrite", "--no-progress"], cwd=ROOT, stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True) for i in range(2)]
    for p in ps:
        if p.wait() != 0:
            sys.exit(f"failed: {p.stderr.read()}")
    return time.perf_counter() - t0


def same(a: Path, b: Path) -> bool:
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        names = [k for k in fa if isinstance(fa[k], h5py.Dataset)]
        return all(np.array_equal(fa[k][...], fb[k][...], equal_nan=fa[k].dtype.kind == "f") for k in names)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", default="numpy")
    ap.add_argument("--precision", default="float64")
    ap.add_argument("--chunk", type=int, default=16, help="designs per chunk (16)")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=1, help="runs of each configuration (best kept)")
    args = ap.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python "
          f"{platform.python_version()}, load average {os.getloadavg()[0]:.2f} at start")
    import dask
    import distributed
    print(f"numpy {np.__version__}, dask {dask.__version__}, distributed {distributed.__version__}; "
          f"backend {args.backend} {args.precision}, chunks of {args.chunk}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        study = tmp / "bench.toml"
        study.write_text(STUDY.format(backend=args.backend, precision=args.precision, chunk=args.chunk))
        configs = [("single process", [])]
        configs += [(f"--local-cluster {n}", ["--local-cluster", str(n)]) for n in args.workers]
        if args.backend != "numpy":        # compile or load the kernels once into every worker's cache
            for _, extra in configs:
                run(study, tmp / "warm.h5", extra)
        results = {}
        for name, extra in configs:
            best = None
            for i in range(args.repeat):
                out = tmp / f"{name.replace(' ', '_')}.h5"
                wall, elapsed, n = run(study, out, extra)
                print(f"  {name:<18} run {i + 1}: wall {wall:6.1f} s, run {elapsed:6.1f} s, "
                      f"{n / elapsed:7.1f} designs/s")
                if best is None or elapsed < best[1]:
                    best = (wall, elapsed, n)
                if name != "single process":
                    assert same(tmp / "single_process.h5", out), f"{name}: file differs from the serial run"
            results[name] = best
        print("\n| run | wall s | run s | designs/s | × 1 worker |\n|---|---|---|---|---|")
        base = results.get(f"--local-cluster {args.workers[0]}")
        for name, (wall, elapsed, n) in results.items():
            ratio = f"{base[1] / elapsed:.2f}" if base and name.startswith("--local") else ""
            print(f"| {name} | {wall:.1f} | {elapsed:.1f} | {n / elapsed:.1f} | {ratio} |")
        alone = results["single process"][0]
        both = min(pair(study, tmp) for _ in range(args.repeat))
        print(f"\ncontrol without Dask: two single-process runs at once: {both:.1f} s wall for 2 x {n} designs "
              f"({2 * n / both:.1f} designs/s), {2 * alone / both:.2f} x one alone ({alone:.1f} s wall)")
        print(f"load average {os.getloadavg()[0]:.2f} at the end; every cluster file equals the "
              "single-process file bit for bit")


if __name__ == "__main__":
    main()
