"""``swg run``: evaluate a study chunk by chunk into its HDF5 store, resuming an interrupted run.

A chunk is a block of ``chunk_designs`` consecutive designs of the flattened (x_flex, x_circ, w0) grid
(C order). Each chunk is written, flushed, then marked done and flushed again, so a run killed at any
moment resumes without recomputing finished chunks, and gives the same file as an uninterrupted run.
"""
from __future__ import annotations

import dataclasses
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


def run(study: Study, overwrite: bool = False, progress: bool | None = None, log=sys.stderr) -> dict:
    """Evaluate every pending chunk of ``study`` into ``study.output_path``; returns a summary."""
    t_start = time.perf_counter()
    mode = plan(study, overwrite)
    try:
        backend = get_backend(study.backend, study.precision)
    except BackendError as e:
        raise StudyError("evaluation.backend", str(e)) from None
    path = study.output_path
    if mode == "overwrite":
        os.remove(path)
        mode = "new"
    if mode == "new":
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        S.create(path, study, {
            "backend": backend.name, "device": str(backend.device), "backend_precision": backend.precision,
            "model_version": M.MODEL_VERSION, "explorer_version": __version__,
            "numpy_version": np.__version__, "h5py_version": h5py.__version__,
            "hdf5_version": h5py.version.hdf5_version, "python_version": platform.python_version(),
            "curves_backend": "numpy (kernels.reference.curves)" if study.psi_resolved else None,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        })
    w = S.Writer(path, study)
    pending = w.pending()
    opts = study.options()
    psi = study.psi_grid() if study.psi_resolved else None
    done_designs = study.n_designs - sum(
        min(study.chunk_designs, study.n_designs - k * study.chunk_designs) for k in pending)
    if progress is None:
        progress = log.isatty() if hasattr(log, "isatty") else False
    from tqdm import tqdm
    bar = tqdm(total=study.n_designs, initial=done_designs, unit="design", unit_scale=True,
               disable=not progress, file=log, dynamic_ncols=True, smoothing=0.1)
    compute = 0.0
    try:
        for k in pending:
            a = k * study.chunk_designs
            b = min(a + study.chunk_designs, study.n_designs)
            design = study.design(a, b)
            t0 = time.perf_counter()
            with np.errstate(all="ignore"):
                res = backend.evaluate(design, opts)
                curves = R.curves(design, psi) if psi is not None else None
            compute += time.perf_counter() - t0
            w.write(k, res, curves)
            bar.update(b - a)
    finally:
        bar.close()
        w.close()
    elapsed = time.perf_counter() - t_start
    S.finish(path, {"compute_s": compute, "elapsed_s": elapsed})
    with h5py.File(path, "r") as f:
        feasible = int(np.sum(f["feasible"][...] == 1))
    return {"path": path, "mode": mode, "chunks": len(pending), "designs": study.n_designs,
            "computed": study.n_designs - done_designs, "elapsed_s": elapsed, "feasible": feasible,
            "backend": backend.describe()}


def with_overrides(study: Study, output=None, backend=None, precision=None) -> Study:
    kw = {}
    if output:
        kw["output_path"] = os.path.abspath(output)
    if backend:
        kw["backend"] = backend
    if precision:
        kw["precision"] = precision
    return dataclasses.replace(study, **kw) if kw else study
