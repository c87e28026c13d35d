"""One small interface over the ways to evaluate the model: ``numpy`` (the float64 reference), ``warp``
(NVIDIA Warp on ``cuda:N`` or ``cpu``) and ``opencl`` (any OpenCL device; PoCL on the CPU).

    be = get_backend("auto" | "numpy" | "warp" | "warp:cuda:0" | "warp:cpu" | "opencl" | "opencl:0:1",
                     precision="float64" | "float32")
    be.evaluate(design, options) -> dict     # same keys, units and shapes as reference.evaluate
    be.sweep(design, psi) -> (h_rg, h_gr, gap_c)   # (n, k) arrays, mm
    be.name, be.device, be.precision

Importing this module imports neither Warp nor PyOpenCL; a backend that is not installed, or has no
such device, or no float64 on its device, raises :class:`BackendError` with one line saying what is
missing and how to get it. ``auto`` is Warp on CUDA when a GPU is present, else whichever CPU backend
measured faster on this machine (measured once, remembered in the per-user cache).
"""
from __future__ import annotations

import json
import os
import tempfile
import time

import numpy as np

from . import model as M
from . import reference as R

PRECISIONS = ("float32", "float64")


class BackendError(RuntimeError):
    """A backend that cannot run here; the message is one line for the user."""


def cache_dir() -> str:
    """A writable per-user directory for kernel caches and the ``auto`` choice: $SWG_CACHE_DIR, else
    $XDG_CACHE_HOME/swg or ~/.cache/swg when writable, else the system temporary directory."""
    candidates = [os.environ.get("SWG_CACHE_DIR"),
                  os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "swg"),
                  os.path.join(tempfile.gettempdir(), f"swg-{os.getuid()}")]
    for c in candidates:
        if not c:
            continue
        try:
            os.makedirs(c, exist_ok=True)
            probe = os.path.join(c, ".write-probe")
            with open(probe, "w"):
                pass
            os.remove(probe)
            return c
        except OSError:
            continue
    raise BackendError("no writable cache directory (set SWG_CACHE_DIR)")


class Backend:
    name = "?"
    device = "?"
    precision = "float64"

    def sweep(self, design: M.Design, psi):  # pragma: no cover - interface
        raise NotImplementedError

    def evaluate(self, design: M.Design, opts: R.Options | None = None) -> dict:  # pragma: no cover
        raise NotImplementedError

    def describe(self) -> str:
        return f"{self.name} ({self.device}, {self.precision})"


class NumpyBackend(Backend):
    """The float64 NumPy reference."""
    name = "numpy"
    device = "cpu (NumPy)"

    def __init__(self, precision="float64"):
        if precision != "float64":
            raise BackendError("backend numpy: float64 only (it is the reference); use --precision float64")
        self.precision = precision

    def sweep(self, design, psi):
        cl = R.Clearance(design)
        return cl.sweep(np.broadcast_to(np.asarray(psi, dtype=float), (cl.n, np.shape(psi)[-1])))

    def evaluate(self, design, opts=None):
        return R.evaluate(design, opts)


def _parse(spec: str):
    """'warp:cuda:0' → ('warp', 'cuda:0'); 'opencl:0:1' → ('opencl', '0:1'); 'numpy' → ('numpy', None)."""
    name, _, dev = spec.partition(":")
    return name, (dev or None)


def get_backend(spec: str = "auto", precision: str = "float64") -> Backend:
    """The backend named by ``spec`` (see the module docstring) in the given precision."""
    if precision not in PRECISIONS:
        raise BackendError(f"precision must be one of {', '.join(PRECISIONS)} (got {precision!r})")
    name, dev = _parse(spec)
    if name == "auto":
        return _auto(precision)
    if name == "numpy":
        return NumpyBackend(precision)
    if name == "warp":
        from .warp_backend import WarpBackend
        return WarpBackend(dev, precision)
    if name == "opencl":
        from .opencl_backend import OpenCLBackend
        return OpenCLBackend(dev, precision)
    raise BackendError(f"unknown backend {spec!r}: choose auto, numpy, warp[:cuda:N|:cpu] or opencl[:P:D]")


def _auto(precision: str) -> Backend:
    try:
        from .warp_backend import WarpBackend, cuda_available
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


def _cpu_choice():
    """The faster CPU backend on this machine (opencl or warp:cpu), measured once on a small fixed grid
    and remembered in the cache directory; None if neither runs."""
    path = os.path.join(cache_dir(), "auto-backend.json")
    try:
        with open(path) as fh:
            return json.load(fh)["cpu_backend"]
    except (OSError, ValueError, KeyError):
        pass
    design = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=np.linspace(0.0, 1.0, 64),
                      x_circ=0.7, w0=0.2)
    psi = R.sweep_grid(M.cycle_period(design), 181)
    times = {}
    for spec in ("opencl", "warp:cpu"):
        try:
            be = get_backend(spec, "float32")
            be.sweep(design, psi)               # compile / warm up
            t = time.perf_counter()
            be.sweep(design, psi)
            times[spec] = time.perf_counter() - t
        except BackendError:
            continue
    if not times:
        return None
    best = min(times, key=times.get)
    try:
        with open(path, "w") as fh:
            json.dump({"cpu_backend": best, "seconds": times}, fh)
    except OSError:
        pass
    return best
