"""Host-to-device copies of one Warp block's inputs (issue 20): on a CUDA device through page-locked
(pinned) host buffers that a process keeps and reuses, so that a copy is queued on the block's stream
and the host goes on at once.

Why: ``wp.array(numpy_array, device="cuda:0")`` copies from pageable memory, which the CUDA driver
stages through a small buffer of its own; a copy of more than that buffer waits until the GPU has run
every kernel queued before it, on other streams too (measured on an H200: a 2 MB upload 0.23 ms on an
idle GPU, 0.23 s behind a queued batch; BENCHMARKS.md). A copy from pinned memory is a DMA that the
stream orders after its earlier work: the host returns in microseconds. The pinned buffer must then
stay untouched until the copy has run, so a block's buffers go back to the pool only once the block
has been read (:meth:`Uploads.release`, called by kernels.warp_kernels._read after the results came
back on the same stream: every copy queued on it before its kernels has run). The results come back
the same way (:meth:`Uploads.read`): a copy into pageable memory waits for the whole device, so a
batch read while the next one is queued would wait for both.

A block dropped unread (an exception between its submit and its read) may still have copies queued
from its buffers: its :class:`Uploads`, collected, hands them to the pool's quarantine instead of
letting Warp free them (cudaFreeHost under a pending DMA), and the pool's next :meth:`Pool.take`
waits for the device once before it reuses them.

A pinned allocation is dear (about 2.6 ms a 2 MB buffer on the H200's host), hence the pool: buffers
in power-of-two sizes (at least MIN_BYTES), reused across blocks and batches, at most KEEP_BYTES kept
free. ``STAGED`` says where uploads are staged: ``"cuda"`` (on a CUDA device, the default), ``True``
(every device: on the CPU through ordinary host buffers, the same code path, which the tests run),
``False`` (never: ``wp.array`` as before). The arrays on the device are the same bit for bit either
way.
"""
from __future__ import annotations

import threading

import numpy as np

STAGED = "cuda"
MIN_BYTES = 4096
KEEP_BYTES = 1 << 30        # free pinned memory a process keeps for later blocks


def _bucket(nbytes: int) -> int:
    """The pool's size class of an upload of ``nbytes`` bytes: the power of two ≥ max(nbytes, MIN_BYTES)."""
    return 1 << (max(int(nbytes), MIN_BYTES) - 1).bit_length()


class Pool:
    """Host buffers (pinned or not) kept for reuse, by size class; thread safe. ``made`` counts the
    buffers allocated (the tests read it)."""

    def __init__(self):
        self._free: dict = {}
        self._free_bytes = 0
        # re-entrant: a finaliser (Uploads.__del__ -> quarantine) may run inside a locked section of
        # the same thread, when a collection starts there
        self._lock = threading.RLock()
        self._dropped: list = []    # (bufs, pinned, device) of blocks collected unread
        self.made = 0
        self.refused = False        # a pinned allocation failed: none is tried again

    def take(self, wp, nbytes: int, pinned: bool):
        """A (warp uint8 array on the CPU, its NumPy view) of at least ``nbytes`` bytes, free or new;
        None where a pinned buffer cannot be allocated (the driver refuses: the caller copies from
        pageable memory instead; after one refusal the pool asks no more). Buffers of blocks dropped
        unread (:meth:`quarantine`) come back first, once their devices have run every queued copy."""
        if self._dropped:
            self._recover(wp)
        size = _bucket(nbytes)
        with self._lock:
            free = self._free.get((size, pinned))
            if free:
                self._free_bytes -= size
                return free.pop()
            if pinned and self.refused:
                return None
        try:
            buf = wp.empty(size, dtype=wp.uint8, device="cpu", pinned=pinned)
        except RuntimeError:            # Warp: "Failed to allocate ... bytes on device 'cpu'"
            if not pinned:
                raise
            with self._lock:
                self.refused = True
            return None
        with self._lock:
            self.made += 1
        return buf, buf.numpy()

    def give(self, bufs, pinned: bool):
        """``bufs`` (taken by :meth:`take`) free again; beyond KEEP_BYTES free they are dropped."""
        with self._lock:
            for buf in bufs:
                size = buf[1].nbytes
                if self._free_bytes + size > KEEP_BYTES:
                    continue
                self._free.setdefault((size, pinned), []).append(buf)
                self._free_bytes += size

    def quarantine(self, bufs, pinned: bool, device):
        """``bufs`` of a block collected unread, whose copies may still be queued on ``device``: kept
        (not freed) until :meth:`take` has waited for that device. Makes no CUDA call (it runs in
        a finaliser)."""
        with self._lock:
            self._dropped.append((bufs, pinned, device))

    def _recover(self, wp):
        with self._lock:
            dropped, self._dropped = self._dropped, []
        for device in {str(d) for _, _, d in dropped if str(d).startswith("cuda")}:
            wp.synchronize_device(device)       # every copy queued from those buffers has run
        for bufs, pinned, _ in dropped:
            self.give(bufs, pinned)

    def free_count(self) -> int:
        with self._lock:
            return sum(len(v) for v in self._free.values())


POOL = Pool()


def staged_on(device) -> bool:
    """Whether uploads to ``device`` go through the pool (STAGED)."""
    return STAGED is True or (STAGED == "cuda" and str(device).startswith("cuda"))


class Uploads:
    """The host-to-device copies of one block: :meth:`array` uploads, :meth:`release` gives the
    block's host buffers back once its results have been read (on the stream its copies were queued
    on). ``staged``: None, :func:`staged_on` the device; ``pool``: None, the process's POOL;
    ``pinned``: None, on a CUDA device. Where no pinned buffer can be had (Pool.take), a copy goes
    from pageable memory as ``wp.array``'s. The arrays are those of ``wp.array`` either way."""

    def __init__(self, wp, device, staged=None, pool: Pool | None = None, pinned=None):
        self.wp, self.device = wp, device
        self.staged = staged_on(device) if staged is None else bool(staged)
        self.cuda = str(device).startswith("cuda")
        self.pinned = self.cuda if pinned is None else bool(pinned)
        self.pool = POOL if pool is None else pool
        self.held: list = []

    def array(self, x, dtype, npt=None):
        """``x`` (array-like; cast to the NumPy type ``npt`` if given) as a device array of Warp type
        ``dtype`` and x's shape, its copy queued on the current stream."""
        wp = self.wp
        x = np.ascontiguousarray(x, dtype=npt)
        if not self.staged or x.size == 0:
            return wp.array(x, dtype=dtype, device=self.device)
        buf = self.pool.take(wp, x.nbytes, self.pinned)
        if buf is None:
            return wp.array(x, dtype=dtype, device=self.device)
        self.held.append(buf)
        view = buf[1][:x.nbytes].view(x.dtype).reshape(x.shape)
        np.copyto(view, x)
        src = wp.array(ptr=buf[0].ptr, dtype=dtype, shape=x.shape, device="cpu", copy=False)
        dst = wp.empty(x.shape, dtype=dtype, device=self.device)
        wp.copy(dst, src)
        return dst

    def read(self, *arrays):
        """Device arrays read back as NumPy arrays (copies), through pool buffers where staged: the
        copies queued on the current stream, then that stream alone waited for (a copy into
        pageable memory waits for the whole device instead: every batch queued behind this one too,
        measured on an H100). Unstaged: ``a.numpy()`` of each."""
        wp = self.wp
        if not self.staged:
            return tuple(a.numpy() for a in arrays)
        taken, views = [], []
        for a in arrays:
            npt = np.dtype(wp.dtype_to_numpy(a.dtype))
            nbytes = a.size * npt.itemsize
            if nbytes == 0:
                views.append(np.zeros(a.shape, npt))
                continue
            buf = self.pool.take(wp, nbytes, self.pinned)
            if buf is None:
                views.append(a.numpy())
                continue
            taken.append(buf)
            dst = wp.array(ptr=buf[0].ptr, dtype=a.dtype, shape=a.shape, device="cpu", copy=False)
            wp.copy(dst, a)
            views.append(buf[1][:nbytes].view(npt).reshape(a.shape))
        if taken and self.cuda:
            wp.synchronize_stream(wp.get_stream(self.device))
        got = tuple(v.copy() for v in views)
        if taken:
            self.pool.give(taken, self.pinned)
        return got

    def release(self):
        """The block's host buffers back to the pool (call once its results are read)."""
        held, self.held = self.held, []
        if held:
            self.pool.give(held, self.pinned)

    def __del__(self):
        # collected unread: its copies may still be queued, so its buffers wait in the pool's
        # quarantine for the device instead of being freed now
        held, self.held = getattr(self, "held", None), []
        if held:
            try:
                self.pool.quarantine(held, self.pinned, self.device)
            except Exception:  # noqa: BLE001 - at interpreter exit the pool may be gone; nothing to keep
                pass
