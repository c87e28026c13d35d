"""The ``numpy`` backend: the float64 NumPy reference (kernels/reference.py)."""
from __future__ import annotations

import numpy as np

from .. import reference as R
from .base import Backend, BackendError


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

    def evaluate(self, design, opts=None, prepared=None):
        return R.evaluate(design, opts)        # prepare() makes nothing here: prepared is None
