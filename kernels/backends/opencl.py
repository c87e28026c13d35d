"""The ``opencl`` backend: the kernels of kernels/opencl/ (kernels.opencl_kernels) through PyOpenCL on
any OpenCL device (PoCL on the CPU). Device spec ``P:D`` picks device D of platform P; default: the
first GPU, else the first device."""
from __future__ import annotations

from .. import model as M
from .. import reference as R
from .base import Backend, BackendError


def _cl():
    try:
        import pyopencl as cl
        from .. import opencl_kernels as K
    except ImportError:
        raise BackendError("backend opencl: pyopencl is not installed (pip install pyopencl)") from None
    return cl, K


class OpenCLBackend(Backend):
    name = "opencl"
    call_overhead = True

    def __init__(self, device: str | None = None, precision: str = "float64"):
        cl, self._K = _cl()
        try:
            platforms = cl.get_platforms()
        except cl.Error:
            platforms = []
        found = [(pi, di, d) for pi, p in enumerate(platforms) for di, d in enumerate(p.get_devices())]
        if not found:
            raise BackendError("backend opencl: no OpenCL device found (install an OpenCL driver, e.g. "
                               "Debian's pocl-opencl-icd for the CPU)")
        if device is None:
            gpus = [f for f in found if f[2].type & cl.device_type.GPU]
            pick = (gpus or found)[0]
        else:
            try:
                pi, di = (int(x) for x in device.split(":"))
                pick = next(f for f in found if f[0] == pi and f[1] == di)
            except (ValueError, StopIteration):
                have = ", ".join(f"{a}:{b} {d.name.strip()}" for a, b, d in found)
                raise BackendError(f"backend opencl: no device {device!r} (have {have})") from None
        self._device = pick[2]
        self.device = f"{pick[0]}:{pick[1]} {pick[2].name.strip()}"
        self.device_name = pick[2].name.strip()
        self.gpu = not (pick[2].type & cl.device_type.CPU)      # as kernels.opencl_kernels decides
        if precision == "float64" and not self._K.has_fp64(pick[2]):
            raise BackendError(f"backend opencl: device {self.device_name!r} has no float64; "
                               "use --precision float32")
        self.precision = precision

    def sweep(self, design: M.Design, psi):
        return self._K.sweep(design, psi, device=self._device, precision=self.precision)

    def evaluate(self, design: M.Design, opts: R.Options | None = None, prepared=None) -> dict:
        # prepare() makes nothing here (base.Backend): prepared is None
        return self._K.evaluate(design, opts, device=self._device, precision=self.precision)

    def sweep_minima(self, design: M.Design, n_psi: int, with_gap: bool = True):
        return self._K.sweep_minima(design, n_psi, device=self._device, precision=self.precision,
                                    with_gap=with_gap)

    def synchronize(self):
        pass
