"""``swg run``: evaluate a study chunk by chunk into its HDF5 store, resuming an interrupted run.

A chunk is a block of ``chunk_designs`` consecutive designs of the flattened (x_flex, x_circ, w0) grid
(C order). Each chunk is written, flushed, then marked done and flushed again, so a run killed at any
moment resumes without recomputing finished chunks, and gives the same file as an uninterrupted run.
"""
from __future__ import annotations

import dataclasses
import json
import os
import platform
import sys
import time

import h5py
import numpy as np

from kernels import model as M
from kernels import reference as R
from kernels.backends import BackendError, get_backend

from . import __version__
from . import store as S
from .study import StudyError, Study


def _existing(path: str):
    """attrs of an existing store, or None when there is no file; raises StudyError if unreadable."""
    if not os.path.exists(path):
        return None
    try:
        with S.open_read(path) as f:
            return dict(f.attrs)
    except OSError:
        return {}


def plan(study: Study, overwrite: bool) -> str:
    """'new', 'overwrite' or 'resume' for the study's output file; refuses (StudyError) what must not happen."""
    path = study.output_path
    attrs = _existing(path)
    if attrs is None:
        return "new"
    if overwrite:
        return "overwrite"
    if "study_sha256" not in attrs:
        raise StudyError("output.path", f"{path} exists and is not a swg study file; use --overwrite to replace it")
    if int(attrs.get("complete", 0)) == 1:
        raise StudyError("output.path", f"{path} is complete; use --overwrite to compute it again")
    old = str(attrs["study_sha256"])
    if old != study.sha256:
        raise StudyError("output.path", f"{path} was begun from a different study file (sha256 {old[:12]}… "
                         f"≠ {study.sha256[:12]}…); cannot resume, use --overwrite to start over")
    for key in ("backend_spec", "precision"):
        if str(attrs.get(key)) != str(getattr(study, key.replace("_spec", ""))):
            raise StudyError("--" + key.replace("_spec", ""),
                             f"{path} was begun with {key.replace('_spec', '')} {attrs.get(key)}, not "
                             f"{getattr(study, key.replace('_spec', ''))}; resume with the same one or use --overwrite")
    return "resume"


def chunk_bounds(study: Study, k: int) -> tuple[int, int]:
    """Flat design indices a..b of chunk k."""
    a = k * study.chunk_designs
    return a, min(a + study.chunk_designs, study.n_designs)


def evaluate_chunk(study: Study, backend, k: int):
    """(results, curves or None) of chunk k: the one computation of a chunk, serial or on a worker."""
    a, b = chunk_bounds(study, k)
    design = study.design(a, b)
    with np.errstate(all="ignore"):
        res = backend.evaluate(design, study.options())
        curves = R.curves(design, study.psi_grid()) if study.psi_resolved else None
    return res, curves


def chunk_task(k: int, study: Study):
    """The task of chunk k on a cluster worker, with that worker's backend (explorer.cluster)."""
    from .cluster import worker_backend
    return evaluate_chunk(study, worker_backend(study.backend, study.precision), k)


class _Serial:
    """Chunks evaluated one after the other in this process."""

    def __init__(self, study: Study):
        self.study = study
        try:
            self.backend = get_backend(study.backend, study.precision)
        except BackendError as e:
            raise StudyError("evaluation.backend", str(e)) from None
        self.meta = {"backend": self.backend.name, "device": str(self.backend.device),
                     "backend_precision": self.backend.precision}
        self.describe = self.backend.describe()

    def chunks(self, pending):
        for k in pending:
            t0 = time.perf_counter()
            res, curves = evaluate_chunk(self.study, self.backend, k)
            yield k, res, curves, None, time.perf_counter() - t0


class _Distributed:
    """Chunks evaluated as tasks on a Dask cluster (explorer.cluster.Pool), results as they complete."""

    def __init__(self, study: Study, pool, log):
        from . import cluster as C
        self.study, self.pool = study, pool
        pool.register(C.BackendPlugin())
        probes = pool.on_each_worker(C.probe_backend, study.backend, study.precision)
        if not probes:
            raise C.ClusterError("--scheduler", f"no worker at {pool.address}")
        for addr, p in sorted(probes.items()):
            if "error" in p:
                raise StudyError("evaluation.backend", f"worker {p.get('name', addr)} ({addr}"
                                 f"{', host ' + p['host'] if 'host' in p else ''}): {p['error']}")
            for key, mine in (("explorer_version", __version__), ("model_version", M.MODEL_VERSION)):
                if p[key] != mine:
                    raise C.ClusterError("--scheduler", f"worker {p['name']} ({addr}) has {key} {p[key]}, this "
                                         f"client {mine}; install the same version everywhere")
        self.probes = probes
        devices = sorted({p["device"] for p in probes.values()})
        names = sorted({p["backend"] for p in probes.values()})
        self.resources = None
        if any(C.is_cuda(d) for d in devices):
            workers = pool.workers()
            if all(w["resources"].get("GPU", 0) >= 1 for w in workers.values()):
                self.resources = {"GPU": 1}
            else:
                print("swg: warning: --scheduler: some workers run CUDA but were started without "
                      "--resources GPU=1; tasks are not held to one per GPU", file=log)
        self.meta = {"backend": ", ".join(names), "device": "; ".join(devices),
                     "backend_precision": study.precision,
                     "cluster_scheduler": pool.scheduler or f"LocalCluster ({pool.address})",
                     "cluster_workers": len(probes)}
        kinds = sorted({p["describe"] for p in probes.values()})
        self.describe = f"{len(probes)} worker{'s' if len(probes) != 1 else ''} ({'; '.join(kinds)})"

    def chunks(self, pending):
        for k, done in self.pool.imap_unordered(chunk_task, pending, args=(self.study,),
                                                resources=self.resources, prefix="swg-chunk"):
            res, curves = done.result
            yield k, res, curves, done, done.seconds


def run(study: Study, overwrite: bool = False, progress: bool | None = None, log=sys.stderr,
        pool=None) -> dict:
    """Evaluate every pending chunk of ``study`` into ``study.output_path``; returns a summary.
    ``pool``: an open explorer.cluster.Pool to run the chunks on (else they run here, in order)."""
    t_start = time.perf_counter()
    mode = plan(study, overwrite)
    ev = _Serial(study) if pool is None else _Distributed(study, pool, log)
    path = study.output_path
    if mode == "overwrite":
        os.remove(path)
        mode = "new"
    if mode == "new":
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        S.create(path, study, {
            **ev.meta,
            "model_version": M.MODEL_VERSION, "explorer_version": __version__,
            "numpy_version": np.__version__, "h5py_version": h5py.__version__,
            "hdf5_version": h5py.version.hdf5_version, "python_version": platform.python_version(),
            "curves_backend": "numpy (kernels.reference.curves)" if study.psi_resolved else None,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        })
    w = S.Writer(path, study)
    pending = w.pending()
    done_designs = study.n_designs - sum(b - a for a, b in (chunk_bounds(study, k) for k in pending))
    if progress is None:
        progress = log.isatty() if hasattr(log, "isatty") else False
    from tqdm import tqdm
    bar = tqdm(total=study.n_designs, initial=done_designs, unit="design", unit_scale=True,
               disable=not progress, file=log, dynamic_ncols=True, smoothing=0.1)
    compute = 0.0
    workers = {}
    try:
        for k, res, curves, done, seconds in ev.chunks(pending):
            w.write(k, res, curves)
            a, b = chunk_bounds(study, k)
            bar.update(b - a)
            compute += seconds
            if done is not None:
                s = workers.setdefault(done.worker, {"chunks": 0, "designs": 0, "compute_s": 0.0,
                                                     "addresses": []})
                s["chunks"] += 1
                s["designs"] += b - a
                s["compute_s"] += seconds
                if done.address not in s["addresses"]:
                    s["addresses"].append(done.address)
    finally:
        bar.close()
        w.close()
    elapsed = time.perf_counter() - t_start
    session = {"compute_s": compute, "elapsed_s": elapsed}
    if pool is not None:
        session["attrs"] = {"cluster_scheduler": ev.meta["cluster_scheduler"],
                            "cluster_workers": ev.meta["cluster_workers"],
                            "cluster_chunks": json.dumps(
                                {name: s["chunks"] for name, s in sorted(workers.items())})}
    S.finish(path, session)
    with h5py.File(path, "r") as f:
        feasible = int(np.sum(f["feasible"][...] == 1))
    return {"path": path, "mode": mode, "chunks": len(pending), "designs": study.n_designs,
            "computed": study.n_designs - done_designs, "elapsed_s": elapsed, "feasible": feasible,
            "backend": ev.describe, "workers": workers}


def with_overrides(study: Study, output=None, backend=None, precision=None) -> Study:
    kw = {}
    if output:
        kw["output_path"] = os.path.abspath(output)
    if backend:
        kw["backend"] = backend
    if precision:
        kw["precision"] = precision
    return dataclasses.replace(study, **kw) if kw else study
