"""``swg run``'s wall time with small chunks: one chunk a backend call against consecutive chunks
grouped up to ``explorer.runner.GPU_DESIGNS`` designs a call (what a GPU backend gets), in the same
process on the same backend, alternating; then the two files compared dataset by dataset.

    python benchmarks/run_chunks.py [--grid 201x201x1] [--chunk 256] [--backend auto] [--repeat 2]
                                    [--limits 0,1048576]

``--limits``: the values of runner.GPU_DESIGNS to compare (0: one chunk a call; default 0 and the
current value).

The study: studies/exhaustive-map.toml with its grid cut to ``--grid`` (x_flex × x_circ × w0 points
over the same ranges; one w0 = 0.2 mm) and ``chunk_designs = --chunk``, HDF5 writing included.
"""
from __future__ import annotations

import argparse
import os
import platform
import re
import sys
import tempfile
import time

import h5py
import numpy as np

ROOT = os.path.join(os.path.dirname(__file__), "..")
sys.path.insert(0, ROOT)
from explorer import runner  # noqa: E402
from explorer.study import load  # noqa: E402


def study_text(grid: str, chunk: int, backend: str, precision: str) -> str:
    nx, ny, nw = (int(v) for v in grid.split("x"))
    text = open(os.path.join(ROOT, "studies", "exhaustive-map.toml")).read()
    w0 = "{ values = [0.2] }" if nw == 1 else f"{{ start = 0.17, stop = 0.23, num = {nw} }}"
    text = re.sub(r"x_flex = \{.*\}", f"x_flex = {{ start = 0.0, stop = 1.2, num = {nx} }}", text)
    text = re.sub(r"x_circ = \{.*\}", f"x_circ = {{ start = 0.0, stop = 1.4, num = {ny} }}", text)
    text = re.sub(r"w0_mm = \{.*\}", f"w0_mm = {w0}", text)
    text = re.sub(r"chunk_designs = \d+", f"chunk_designs = {chunk}", text)
    text = text.replace('backend = "auto"', f'backend = "{backend}"')
    return text.replace('precision = "float32"', f'precision = "{precision}"')


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", default="201x201x1")
    ap.add_argument("--chunk", type=int, default=256)
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--precision", default="float32")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--limits", default=f"0,{runner.GPU_DESIGNS}")
    a = ap.parse_args()
    grouped = runner.GPU_DESIGNS
    limits = [int(v) for v in a.limits.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "s.toml")
        with open(path, "w") as f:
            f.write(study_text(a.grid, a.chunk, a.backend, a.precision))
        study = load(path)
        runner.run(runner.with_overrides(study, output=os.path.join(tmp, "warm.h5")), progress=False)
        times = {(limit, "one chunk a call" if limit == 0 else f"grouped (≤ {limit} designs a call)"): []
                 for limit in limits}
        for r in range(a.repeat):
            for (limit, name) in times:
                runner.GPU_DESIGNS = limit
                out = os.path.join(tmp, f"{limit}-{r}.h5")
                t = time.perf_counter()
                s = runner.run(runner.with_overrides(study, output=out), progress=False)
                times[(limit, name)].append(time.perf_counter() - t)
        runner.GPU_DESIGNS = grouped
        print(f"# {platform.node()}, {s['backend']}: {study.n_designs} designs in {study.n_chunks} chunks of "
              f"{a.chunk}, {study.psi_samples} ψ")
        for (limit, name), ts in times.items():
            print(f"{name:<40} " + "  ".join(f"{t:.2f} s" for t in ts))
        with h5py.File(os.path.join(tmp, f"{limits[0]}-0.h5"), "r") as f:
            for limit in limits[1:]:
                with h5py.File(os.path.join(tmp, f"{limit}-0.h5"), "r") as g:
                    same = all(np.array_equal(f[k][...], g[k][...], equal_nan=f[k].dtype.kind == "f") for k in f)
                print(f"files of {limits[0]} and {limit} equal dataset by dataset:", same)


if __name__ == "__main__":
    main()
