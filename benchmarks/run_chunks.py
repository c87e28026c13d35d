"""``swg run``'s wall time with small chunks: one chunk a backend call against consecutive chunks
grouped up to ``explorer.runner.GPU_DESIGNS`` designs a call (what a GPU backend gets), in the same
process on the same backend, alternating; then the two files compared dataset by dataset.

    python benchmarks/run_chunks.py [--grid 201x201x1] [--chunk 256] [--backend auto] [--repeat 2]
                                    [--limits 0,1048576] [--filters gzip4,current]
                                    [--write-behind on,off]

``--limits``: the values of runner.GPU_DESIGNS to compare (0: one chunk a call; default 0 and the
current value). ``--filters``: the HDF5 filters of the result datasets to compare (store.COMPRESSION;
``current``: the store's, ``gzip4``: gzip at h5py's default level 4 without shuffle, the store's
before 2026-12-23, ``gzip1``, ``shuffle-gzip4``, ``none``). ``--write-behind``: runner.WRITE_BEHIND
(on a GPU, a group written by a thread while the next computes; default: as it is). Every
combination of the three runs, in turn, ``--repeat`` times.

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
from explorer import store  # noqa: E402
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


FILTERS = {"current": dict(store.COMPRESSION), "gzip4": dict(compression="gzip"),
           "gzip1": dict(compression="gzip", compression_opts=1),
           "shuffle-gzip4": dict(compression="gzip", shuffle=True), "none": {}}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", default="201x201x1")
    ap.add_argument("--chunk", type=int, default=256)
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--precision", default="float32")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--limits", default=f"0,{runner.GPU_DESIGNS}")
    ap.add_argument("--filters", default="current")
    ap.add_argument("--write-behind", default="on" if runner.WRITE_BEHIND else "off")
    a = ap.parse_args()
    behind = runner.WRITE_BEHIND
    modes = a.write_behind.split(",")
    if any(m not in ("on", "off") for m in modes):
        ap.error("--write-behind: a list of on and off")
    grouped = runner.GPU_DESIGNS
    limits = [int(v) for v in a.limits.split(",")]
    filters = a.filters.split(",")
    unknown = [v for v in filters if v not in FILTERS]
    if unknown:
        ap.error(f"--filters: {unknown[0]} is none of {', '.join(FILTERS)}")
    current = dict(store.COMPRESSION)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "s.toml")
        with open(path, "w") as f:
            f.write(study_text(a.grid, a.chunk, a.backend, a.precision))
        study = load(path)
        runner.run(runner.with_overrides(study, output=os.path.join(tmp, "warm.h5")), progress=False)
        times = {(limit, flt, mode, ("one chunk a call" if limit == 0 else f"grouped (≤ {limit} designs a call)")
                  + ("" if len(filters) == 1 else f", {flt}") + ("" if len(modes) == 1 else f", write-behind {mode}")): []
                 for limit in limits for flt in filters for mode in modes}
        sizes = {}
        try:
            for r in range(a.repeat):
                for (limit, flt, mode, name) in times:
                    runner.GPU_DESIGNS = limit
                    runner.WRITE_BEHIND = mode == "on"
                    store.COMPRESSION.clear()
                    store.COMPRESSION.update(FILTERS[flt])
                    out = os.path.join(tmp, f"{limit}-{flt}-{mode}-{r}.h5")
                    t = time.perf_counter()
                    s = runner.run(runner.with_overrides(study, output=out), progress=False)
                    times[(limit, flt, mode, name)].append(time.perf_counter() - t)
                    sizes[name] = os.path.getsize(out)
        finally:
            runner.GPU_DESIGNS = grouped
            runner.WRITE_BEHIND = behind
            store.COMPRESSION.clear()
            store.COMPRESSION.update(current)
        print(f"# {platform.node()}, {s['backend']}: {study.n_designs} designs in {study.n_chunks} chunks of "
              f"{a.chunk}, {study.psi_samples} ψ")
        for (limit, flt, mode, name), ts in times.items():
            print(f"{name:<56} " + "  ".join(f"{t:.2f} s" for t in ts) + f"  ({sizes[name] / 1e6:.1f} MB)")
        first = f"{limits[0]}-{filters[0]}-{modes[0]}"
        with h5py.File(os.path.join(tmp, f"{first}-0.h5"), "r") as f:
            for limit, flt, mode, _ in list(times)[1:]:
                with h5py.File(os.path.join(tmp, f"{limit}-{flt}-{mode}-0.h5"), "r") as g:
                    same = all(np.array_equal(f[k][...], g[k][...], equal_nan=f[k].dtype.kind == "f") for k in f)
                print(f"files of {first} and {limit}-{flt}-{mode} equal dataset by dataset:", same)


if __name__ == "__main__":
    main()
