"""The ``warp`` backend: kernels/warp_kernels.py on ``cuda:N`` or ``cpu`` (Warp imported on first use)."""
from __future__ import annotations

from . import model as M
from . import reference as R
from .backends import Backend, BackendError

CHUNK_DESIGNS = 1 << 20   # designs per launch (one thread each)


def _wp():
    try:
        from . import warp_kernels as W
        wp = W._warp()
    except ImportError:
        raise BackendError("backend warp: warp-lang is not installed (pip install warp-lang)") from None
    return W, wp


def cuda_available() -> bool:
    """Whether Warp is installed and sees a CUDA device."""
    try:
        _, wp = _wp()
    except BackendError:
        return False
    return wp.get_cuda_device_count() > 0


class WarpBackend(Backend):
    name = "warp"

    def __init__(self, device: str | None = None, precision: str = "float64"):
        self._W, wp = _wp()
        if device is None:
            device = "cuda:0" if wp.get_cuda_device_count() > 0 else "cpu"
        names = [str(d) for d in wp.get_devices()]
        if device not in names:
            raise BackendError(f"backend warp: no device {device} here (Warp sees: {', '.join(names)})")
        self.device = device
        self.precision = precision
        self.device_name = wp.get_device(device).name

    def sweep(self, design: M.Design, psi):
        return self._W.sweep(design, psi, device=self.device, precision=self.precision)

    def evaluate(self, design: M.Design, opts: R.Options | None = None) -> dict:
        return self._W.evaluate(design, opts, device=self.device, precision=self.precision)

    def sweep_minima(self, design: M.Design, n_psi: int, with_gap: bool = True):
        return self._W.sweep_minima(design, n_psi, device=self.device, precision=self.precision,
                                    with_gap=with_gap)

    def synchronize(self):
        import warp as wp
        wp.synchronize_device(self.device)
