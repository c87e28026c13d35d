"""One small interface over the ways to evaluate the model, in the manner of xarray's backends: ``base``
(the interface, the precisions, the error), one module per engine — ``numpy`` (the float64
reference), ``warp`` (NVIDIA Warp on ``cuda:N`` or ``cpu``), ``opencl`` (any OpenCL device; PoCL on
the CPU) — and ``registry``, which turns a spec into a backend and resolves ``auto``.

    be = get_backend("auto" | "numpy" | "warp" | "warp:cuda:0" | "warp:cpu" | "opencl" | "opencl:0:1",
                     precision="float64" | "float32")
    be.evaluate(design, options) -> dict     # same keys, units and shapes as reference.evaluate
    be.sweep(design, psi) -> (h_rg, h_gr, gap_c)   # (n, k) arrays, mm
    be.name, be.device, be.precision

Importing this package imports neither Warp nor PyOpenCL; a backend that is not installed, or has no
such device, or no float64 on its device, raises :class:`BackendError` with one line saying what is
missing and how to get it. ``auto`` is Warp on CUDA when a GPU is present, else whichever CPU backend
measured faster on this machine (measured once, remembered in the per-user cache).

Example
-------
>>> import math
>>> from kernels import model as M, reference as R
>>> from kernels.backends import get_backend
>>> be = get_backend("numpy")
>>> d = M.Design(z_flex=200, z_circ=202, module=0.2, pressure_angle=math.radians(20), x_flex=0.3,
...              x_circ=0.7, w0=0.2)
>>> round(float(be.evaluate(d, R.Options(psi_samples=181))["backlash"][0]) * 1000, 2)   # µm
54.72
"""
from .base import DTYPES, PRECISIONS, Backend, BackendError, cache_dir
from .registry import SPECS, get_backend

__all__ = ["Backend", "BackendError", "DTYPES", "PRECISIONS", "SPECS", "cache_dir", "get_backend"]
