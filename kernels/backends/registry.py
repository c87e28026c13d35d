"""The registry of backends: a spec (``auto``, ``numpy``, ``warp[:DEVICE]``, ``opencl[:P:D]``) to a
backend, each engine's module imported only when asked for; ``auto`` resolved to the fastest here."""
from __future__ import annotations

import json
import os
import time

import numpy as np

from .. import model as M
from .. import reference as R
from .base import PRECISIONS, Backend, BackendError, cache_dir
from .numpy import NumpyBackend

SPECS = "auto, numpy, warp[:cuda:N|:cpu] or opencl[:P:D]"


def _parse(spec: str):
    """'warp:cuda:0' → ('warp', 'cuda:0'); 'opencl:0:1' → ('opencl', '0:1'); 'numpy' → ('numpy', None)."""
    name, _, dev = spec.partition(":")
    return name, (dev or None)


def get_backend(spec: str = "auto", precision: str = "float64") -> Backend:
    """The backend named by ``spec``, ready to evaluate designs.

    Parameters
    ----------
    spec : str
        ``auto`` (Warp on CUDA when a GPU is present, else the faster CPU backend here, measured
        once), ``numpy`` (the float64 reference), ``warp[:cuda:N|:cpu]`` or ``opencl[:P:D]``
        (platform P, device D).
    precision : {"float64", "float32"}
        The kernels' scalar type (the NumPy reference is float64 always).

    Returns
    -------
    Backend
        With ``name``, ``device``, ``precision``, ``evaluate(design, options)`` (the dict of
        ``kernels.reference.evaluate``: lengths in mm, angles in rad, one row per design) and
        ``sweep(design, psi)`` ((h_RG, h_GR, gap_c) in mm, shape (n, k)).

    Raises
    ------
    BackendError
        One line saying what is missing (the package, the device, float64 on the device).

    Examples
    --------
    >>> from kernels import model as M, reference as R
    >>> from kernels.backends import get_backend
    >>> be = get_backend("numpy")
    >>> d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2)
    >>> res = be.evaluate(d, R.Options(psi_samples=181))
    >>> round(float(res["min_gap"][0]) * 1000, 1), bool(res["feasible"][0])     # µm, exact kinematics
    (6.2, True)
    """
    if precision not in PRECISIONS:
        raise BackendError(f"precision must be one of {', '.join(PRECISIONS)} (got {precision!r})")
    name, dev = _parse(spec)
    if name == "auto":
        return _auto(precision)
    if name == "numpy":
        return NumpyBackend(precision)
    if name == "warp":
        from .warp import WarpBackend
        return WarpBackend(dev, precision)
    if name == "opencl":
        from .opencl import OpenCLBackend
        return OpenCLBackend(dev, precision)
    raise BackendError(f"unknown backend {spec!r}: choose {SPECS}")


def _auto(precision: str) -> Backend:
    try:
        from .warp import WarpBackend, cuda_available
        if cuda_available():
            return WarpBackend("cuda:0", precision)
    except BackendError:
        pass
    choice = _cpu_choice()
    for spec in ([choice] if choice else []) + ["opencl", "warp:cpu", "numpy"]:
        try:
            be = get_backend(spec, precision if spec != "numpy" else "float64")
            return be
        except BackendError:
            continue
    raise BackendError("no backend can run here")  # pragma: no cover - numpy always can


CPU_PROBE = "evaluate: 512 designs x 181 psi, float32"   # what _cpu_choice times (a remembered choice
#                                                         made by another probe is measured again)


def _cpu_choice():
    """The faster CPU backend on this machine (opencl or warp:cpu), measured once and remembered in
    the cache directory; None if neither runs. What is timed is the whole evaluation that studies and
    the Monte Carlo run, on a batch as large as theirs (CPU_PROBE: 512 designs of the 200/202 gear
    across ξ_R, some interfering, so that the refinement and the deepest-overlap searches count;
    a study chunk is 256 designs by default, a Monte Carlo batch 64 × 404 engagements), the best of
    two runs after a warm-up. The two rank differently on small batches and on sweeps alone than on
    such evaluations (BENCHMARKS.md, 2026-12-23 18:40), hence a probe of batch size."""
    path = os.path.join(cache_dir(), "auto-backend.json")
    try:
        with open(path) as fh:
            saved = json.load(fh)
        if saved.get("probe") == CPU_PROBE:
            return saved["cpu_backend"]
    except (OSError, ValueError, KeyError, AttributeError):
        pass
    design = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=np.linspace(0.0, 1.0, 512),
                      x_circ=0.7, w0=0.2)
    opts = R.Options(psi_samples=181)
    times = {}
    for spec in ("opencl", "warp:cpu"):
        try:
            be = get_backend(spec, "float32")
            be.evaluate(design, opts)           # compile / warm up
            runs = []
            for _ in range(2):
                t = time.perf_counter()
                be.evaluate(design, opts)
                runs.append(time.perf_counter() - t)
            times[spec] = min(runs)
        except BackendError:
            continue
    if not times:
        return None
    best = min(times, key=times.get)
    try:
        with open(path, "w") as fh:
            json.dump({"cpu_backend": best, "probe": CPU_PROBE, "seconds": times}, fh)
    except OSError:
        pass
    return best
