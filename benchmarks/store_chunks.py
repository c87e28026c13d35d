"""The HDF5 store's chunk shape (explorer.store.chunk_shape) against h5py's own (``chunks=True``, the
store before 2026-12-23): the results of the exhaustive map's grid (studies/exhaustive-map.toml,
201 x 201 x 13, its datasets) written through store.Writer as a run writes them, CHUNK_DESIGNS
designs a chunk, GROUP chunks a write (1: a CPU run; a GPU run groups up to 2^20 designs), then the
seconds of the writes and the file's size. The values are random (normal, float32): they compress
less than real results, so the files are larger than a run's, alike for both shapes.

    .venv/bin/python benchmarks/store_chunks.py [CHUNK_DESIGNS [GROUP]]     (default 256 1)
"""
import dataclasses
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))

import numpy as np                                     # noqa: E402

from explorer import store                             # noqa: E402
from explorer.study import load                        # noqa: E402


class Results(dict):
    """The results of designs a..b, any dataset the writer asks for drawn once for the whole grid."""

    def __init__(self, full, rng, n, t, a, b):
        super().__init__()
        self.full, self.rng, self.n, self.t, self.a, self.b = full, rng, n, t, a, b

    def __missing__(self, name):
        if name not in self.full:
            shape = (self.n, self.t) if name in ("engaged_teeth", store.NEAR_MIN) else (self.n,)
            self.full[name] = self.rng.normal(size=shape).astype(np.float32) * 0.01
        return self.full[name][self.a:self.b]


def write_all(study, path, group, own_chunks):
    """Seconds of writing every chunk of ``study`` into a new store at ``path``, ``group`` a write."""
    real = store.chunk_shape
    if own_chunks:
        store.chunk_shape = lambda *a, **k: True
    try:
        store.create(path, study, {})
    finally:
        store.chunk_shape = real
    w = store.Writer(path, study)
    full, rng, n = {}, np.random.default_rng(0), study.n_designs
    seconds = 0.0
    for g in range(0, study.n_chunks, group):
        ks = list(range(g, min(g + group, study.n_chunks)))
        res = Results(full, rng, n, len(study.engaged_thresholds_um), ks[0] * study.chunk_designs, min((ks[-1] + 1) * study.chunk_designs, n))
        t = time.perf_counter()
        w.write(ks if len(ks) > 1 else ks[0], res)
        seconds += time.perf_counter() - t
    chunks = w.ds["min_gap"].chunks
    w.close()
    return seconds, os.path.getsize(path), chunks


def main():
    args = sys.argv[1:]
    designs = int(args[0]) if args else 256
    group = int(args[1]) if len(args) > 1 else 1
    study = dataclasses.replace(load(os.path.join(HERE, "..", "studies", "exhaustive-map.toml")),
                                chunk_designs=designs)
    print(f"grid {study.shape}, {study.n_designs} designs, chunk_designs {designs}, {group} chunks a write "
          f"({-(-study.n_chunks // group)} writes)")
    with tempfile.TemporaryDirectory() as tmp:
        for name, own in (("h5py's own chunks", True), ("store.chunk_shape", False)):
            s, size, chunks = write_all(study, os.path.join(tmp, f"{own}.h5"), group, own)
            print(f"  {name:18s} chunk {chunks}: writes {s:6.2f} s, file {size / 1e6:7.1f} MB")


if __name__ == "__main__":
    main()
