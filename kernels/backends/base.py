"""The interface every backend implements, the precisions and their dtypes, and the backends' error.

A backend evaluates the model of MODEL.md on some device; the explorer sees only this interface:

    be.evaluate(design, options) -> dict     # same keys, units and shapes as reference.evaluate
    be.prepare(design, options) -> object | None   # its host side made ahead (None: nothing to make)
    be.evaluate(design, options, prepared=p)        # ... then the same results
    be.submit(design, options, prepared=p).result()  # the same, its kernels queued first (result waits)
    be.preparer() -> f | None                       # f(design, options): prepare in another process
    be.sweep(design, psi) -> (h_rg, h_gr, gap_c)   # (n, k) arrays, mm
    be.name, be.device, be.precision, be.gpu, be.call_overhead, be.describe()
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


class Done:
    """A result already made, as :meth:`Backend.submit` returns it: ``result()`` gives it."""

    def __init__(self, value):
        self._value = value

    def result(self):
        return self._value


class Backend:
    """The interface: ``name``, ``device``, ``precision``, ``gpu`` (whether it runs on a GPU: callers
    size their batches by it), ``call_overhead`` (whether a call costs host preparation and launches
    beside its designs, as the kernels' do: callers on a CPU then give it several chunks at once);
    :meth:`sweep`, :meth:`evaluate`."""
    name = "?"
    device = "?"
    precision = "float64"
    gpu = False
    call_overhead = False

    def sweep(self, design: M.Design, psi):  # pragma: no cover - interface
        raise NotImplementedError

    def evaluate(self, design: M.Design, opts: R.Options | None = None, prepared=None) -> dict:  # pragma: no cover
        """Every metric of MODEL.md §3 for a design or a batch, as ``kernels.reference.evaluate``.

        Parameters
        ----------
        design : kernels.model.Design
            One design, or a batch (fields of shape (n,)); validated first (kernels.model.validate).
        opts : kernels.reference.Options, optional
            ψ samples, refinement, margins [mm], engaged-teeth thresholds [mm].
        prepared : object, optional
            What :meth:`prepare` returned for this design and opts (None: made here if needed).

        Returns
        -------
        dict
            ``min_h_rg``, ``min_h_gr``, ``min_gap``, ``backlash``, ``radial_*`` [mm] and ``psi_*``
            [rad], shape (n,); ``engaged_teeth`` (n, thresholds); ``feasible`` (n,) bool.

        Examples
        --------
        >>> from kernels import model as M
        >>> from kernels.backends import get_backend
        >>> d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2,
        ...              kinematics="first-order")
        >>> round(float(get_backend("numpy").evaluate(d)["min_gap"][0]) * 1000, 3)    # µm
        3.777
        """
        raise NotImplementedError

    def prepare(self, design: M.Design, opts: R.Options | None = None):
        """The host side of ``evaluate(design, opts)`` made now, on the calling thread (any thread: it
        touches no device), for ``evaluate(design, opts, prepared=...)``, which then gives the same
        results without making it again; None where a backend has nothing worth making ahead (the
        default: every backend but Warp on a GPU). A caller on a GPU makes the next batch's while the
        device runs this one's (explorer.montecarlo)."""
        return None

    def submit(self, design: M.Design, opts: R.Options | None = None, prepared=None):
        """``evaluate(design, opts, prepared)`` queued on the device: an object whose ``result()`` is
        evaluate's dict (waiting for the device then), so that a caller can queue the next batch
        before it reads this one (explorer.montecarlo on a GPU). The default evaluates now
        (:class:`Done`); Warp on a GPU queues the kernels and returns."""
        return Done(self.evaluate(design, opts, prepared=prepared))

    def preparer(self):
        """A picklable function ``f(design, opts)`` that makes what :meth:`prepare` makes, in another
        process (without the designs: only what evaluate reads, to send back), or None where prepare
        makes nothing (the default)."""
        return None

    def describe(self) -> str:
        return f"{self.name} ({self.device}, {self.precision})"
