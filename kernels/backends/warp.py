"""The ``warp`` backend: kernels/warp_kernels.py on ``cuda:N`` or ``cpu`` (Warp imported on first use)."""
from __future__ import annotations

import functools
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .. import model as M
from .. import reference as R
from ..pipeline import block_options, concat_results, even_blocks
from .base import Backend, BackendError, Done

CHUNK_DESIGNS = 1 << 20   # designs per launch (one thread each)
CPU_BLOCKS_PER_THREAD = 8  # on the CPU, up to this many blocks of designs per core (load balance) ...
CPU_BLOCK_DESIGNS = 256    # ... of at least this many designs each (a block's launches cost ~10 ms)
SUBMIT_LANES = 2          # on a GPU, the lanes of CUDA streams that submitted batches take in turn


def _wp():
    try:
        from .. import warp_kernels as W
        wp = W._warp()
    except ImportError:
        raise BackendError("backend warp: warp-lang is not installed (pip install warp-lang)") from None
    return W, wp


def prepare_cuda(design: M.Design, opts: R.Options, precision: str):
    """kernels.warp_kernels.prepare for a CUDA device: what WarpBackend.preparer's function does in
    another process (imports NumPy and the host side only; the result holds no design)."""
    from .. import warp_kernels as W
    return W.prepare(design, opts, precision, cuda=True)


def cuda_available() -> bool:
    """Whether Warp is installed and sees a CUDA device."""
    try:
        _, wp = _wp()
    except BackendError:
        return False
    return wp.get_cuda_device_count() > 0


class WarpBackend(Backend):
    name = "warp"
    call_overhead = True

    def __init__(self, device: str | None = None, precision: str = "float64"):
        self._W, wp = _wp()
        if device is None:
            device = "cuda:0" if wp.get_cuda_device_count() > 0 else "cpu"
        names = [str(d) for d in wp.get_devices()]
        if device not in names:
            raise BackendError(f"backend warp: no device {device} here (Warp sees: {', '.join(names)})")
        self.device = device
        self.gpu = device.startswith("cuda")
        self.precision = precision
        self.device_name = wp.get_device(device).name
        self._loaded = set()
        self._pool = None           # (threads, executor): the CPU blocks' threads, started once
        self._lane = 1              # the lane of CUDA streams the last submit took (submit alternates)

    def _threads(self, n: int) -> int:
        threads = os.cpu_count() or 1
        return threads if (self.device == "cpu" and threads > 1 and n >= 4 * threads) else 1

    def _split(self, fn, design: M.Design, kind: str, opts: R.Options | None = None, even: bool = False,
               sliced: bool = False):
        """fn(design) on one launch, or — on Warp's CPU device, whose launches run on one thread and
        release the GIL — on blocks of designs handed out to one Python thread per core (up to
        CPU_BLOCKS_PER_THREAD a core, for designs whose searches differ in length; one a core where
        each costs alike, ``even``: a block's launches cost ≈ 10 ms). A design's result does not
        depend on its block, so the answer is the same as one launch. With ``opts``, fn(design, opts)
        with each block's own (kernels.pipeline.block_options: the groups of its rows); ``sliced``:
        fn(design, rows), the block's slice of the batch (per-design inputs cut alike)."""
        n = M.batch_size(design)
        threads = self._threads(n)
        if opts is not None:
            call = lambda d, s: fn(d, opts if s is None else block_options(opts, n, s))
        elif sliced:
            call = lambda d, s: fn(d, slice(0, n) if s is None else s)
        else:
            call = lambda d, s: fn(d)
        if threads == 1:
            return call(design, None)
        per_thread = 1 if even else CPU_BLOCKS_PER_THREAD
        blocks = even_blocks(n, max(threads, min(per_thread * threads,
                                                 n // CPU_BLOCK_DESIGNS)))   # never an empty block
        one = lambda s: call(M.take_designs(design, s), s)
        if kind not in self._loaded:                    # load each kernel's module once, before threads
            one(slice(0, 1))
            self._loaded.add(kind)
        if self._pool is None or self._pool[0] != threads:
            self._pool = (threads, ThreadPoolExecutor(threads, thread_name_prefix="swg-warp-cpu"))
        return concat_results(list(self._pool[1].map(one, blocks)))

    def sweep(self, design: M.Design, psi):
        psi = np.asarray(psi, dtype=float)
        if psi.ndim == 2 and psi.shape[0] > 1:       # per-design ψ rows: each block its own
            return self._split(lambda d, s: self._W.sweep(d, psi[s], device=self.device, precision=self.precision),
                               design, "sweep", even=True, sliced=True)
        return self._split(lambda d: self._W.sweep(d, psi, device=self.device, precision=self.precision),
                           design, "sweep", even=True)

    def prepare(self, design: M.Design, opts: R.Options | None = None):
        """On a GPU, the host side of ``evaluate(design, opts)`` made now (kernels.warp_kernels.prepare;
        NumPy only, so another thread may make the next batch's while the GPU runs this one's); None
        on the CPU (its blocks run on the cores already)."""
        if not self.gpu:
            return None
        return self._W.prepare(design, opts or R.Options(), self.precision, cuda=True)

    def preparer(self):
        """On a GPU, :func:`prepare_cuda` for this precision (picklable: made in another process
        and sent back); None on the CPU."""
        if not self.gpu:
            return None
        return functools.partial(prepare_cuda, precision=self.precision)

    def evaluate(self, design: M.Design, opts: R.Options | None = None, prepared=None) -> dict:
        opts = opts or R.Options()
        if prepared is not None:
            return self._W.evaluate(design, opts, device=self.device, precision=self.precision,
                                    prepared=prepared)
        return self._split(lambda d, o: self._W.evaluate(d, o, device=self.device, precision=self.precision),
                           design, "evaluate", opts, even=not opts.minima)   # at fixed ψ: alike

    def submit(self, design: M.Design, opts: R.Options | None = None, prepared=None):
        """On a GPU with ``prepared``: the kernels queued on the next of SUBMIT_LANES lanes of CUDA
        streams (kernels.warp_kernels.evaluate_submit; two batches in turn never wait on each other's
        streams; one lane measured as fast on an H100), ``result()`` reading them; else evaluated
        now (kernels.backends.base.Done)."""
        if not (self.gpu and prepared is not None):
            return Done(self.evaluate(design, opts, prepared))
        self._lane = (self._lane + 1) % SUBMIT_LANES
        return self._W.evaluate_submit(design, opts or R.Options(), device=self.device, precision=self.precision,
                                       prepared=prepared, lane=self._lane)

    def sweep_minima(self, design: M.Design, n_psi: int, with_gap: bool = True):
        return self._split(lambda d: self._W.sweep_minima(d, n_psi, device=self.device,
                                                          precision=self.precision, with_gap=with_gap),
                           design, "sweep_minima")

    def synchronize(self):
        import warp as wp
        wp.synchronize_device(self.device)
