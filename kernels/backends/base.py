"""The interface every backend implements, the precisions and their dtypes, and the backends' error.

A backend evaluates the model of MODEL.md on some device; the explorer sees only this interface:

    be.evaluate(design, options) -> dict     # same keys, units and shapes as reference.evaluate
    be.sweep(design, psi) -> (h_rg, h_gr, gap_c)   # (n, k) arrays, mm
    be.name, be.device, be.precision, be.describe()
"""
from __future__ import annotations

import numpy as np

from .. import model as M
from .. import reference as R
from ..cache import CacheDirError

PRECISIONS = ("float32", "float64")
DTYPES = {"float32": np.float32, "float64": np.float64}


class BackendError(RuntimeError):
    """A backend that cannot run here; the message is one line for the user."""


def cache_dir() -> str:
    """kernels.cache.cache_dir, its failure a :class:`BackendError`."""
    from ..cache import cache_dir as _cache_dir
    try:
        return _cache_dir()
    except CacheDirError as e:
        raise BackendError(str(e)) from None


class Backend:
    """The interface: ``name``, ``device``, ``precision``; :meth:`sweep`, :meth:`evaluate`."""
    name = "?"
    device = "?"
    precision = "float64"

    def sweep(self, design: M.Design, psi):  # pragma: no cover - interface
        raise NotImplementedError

    def evaluate(self, design: M.Design, opts: R.Options | None = None) -> dict:  # pragma: no cover
        raise NotImplementedError

    def describe(self) -> str:
        return f"{self.name} ({self.device}, {self.precision})"
