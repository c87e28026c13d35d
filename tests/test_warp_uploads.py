"""kernels/warp_uploads.py: a block's host-to-device copies through reused host buffers (pinned on a
CUDA device). Here on Warp's CPU device with STAGED on, the same code path but ordinary buffers: the
device arrays are those of ``wp.array`` bit for bit, a block's buffers stay taken until it is read and
are then reused, and evaluate / evaluate_submit give the same results staged or not."""
import numpy as np
import pytest

from designs import two_eccentric_gears
from kernels import warp_uploads as U


def _warp():
    try:
        import warp as wp
        from kernels import warp_kernels as WK
        WK.build("float64")
    except Exception as exc:  # noqa: BLE001 - any failure to import or initialise is a skip
        pytest.skip(f"warp does not initialise ({type(exc).__name__}: {exc})")
    return wp, WK


def _same(a, b):
    assert set(a) == set(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_size_classes_are_powers_of_two_at_least_the_minimum():
    assert U._bucket(0) == U.MIN_BYTES and U._bucket(1) == U.MIN_BYTES
    assert U._bucket(U.MIN_BYTES) == U.MIN_BYTES and U._bucket(U.MIN_BYTES + 1) == 2 * U.MIN_BYTES
    assert U._bucket(3_000_000) == 1 << 22


def test_a_staged_upload_is_the_array_bit_for_bit_and_its_buffer_is_reused_after_release():
    """float32, float64 and int32 arrays of several shapes (one empty) through a pool: the device
    arrays equal ``wp.array``'s; the buffers are held until release, then the next block takes them
    instead of making new ones; beyond KEEP_BYTES free a buffer is dropped."""
    wp, _ = _warp()
    rng = np.random.default_rng(3)
    xs = [(rng.standard_normal((50, 27)), wp.float64, np.float64),
          (rng.standard_normal(300), wp.float32, np.float32),
          (rng.integers(-5, 9, size=(7, 3)), wp.int32, np.int32),
          (np.zeros((0, 4)), wp.float64, np.float64)]
    pool = U.Pool()
    up = U.Uploads(wp, "cpu", staged=True, pool=pool)
    for x, wt, nt in xs:
        got = up.array(x, wt, nt).numpy()
        np.testing.assert_array_equal(got, wp.array(np.asarray(x, nt), dtype=wt, device="cpu").numpy())
        assert got.dtype == nt and got.shape == x.shape
    assert pool.made == 3 and len(up.held) == 3 and pool.free_count() == 0
    up.release()
    assert pool.free_count() == 3 and up.held == []
    again = U.Uploads(wp, "cpu", staged=True, pool=pool)
    for x, wt, nt in xs:
        np.testing.assert_array_equal(again.array(x, wt, nt).numpy(), np.asarray(x, nt))
    assert pool.made == 3 and pool.free_count() == 0          # every buffer taken again, none made
    keep = U.KEEP_BYTES
    try:
        U.KEEP_BYTES = U.MIN_BYTES            # room for the one smallest buffer only
        again.release()
        assert pool.free_count() == 1
    finally:
        U.KEEP_BYTES = keep
    off = U.Uploads(wp, "cpu", staged=False, pool=pool)
    np.testing.assert_array_equal(off.array(xs[0][0], wp.float64).numpy(), xs[0][0])
    assert off.held == [] and pool.made == 3


def test_only_a_cuda_device_is_staged_by_default_and_pinned():
    wp, _ = _warp()
    assert U.STAGED == "cuda"
    assert not U.Uploads(wp, "cpu").staged and U.Uploads(wp, "cuda:0").staged
    assert U.Uploads(wp, "cuda:0").pinned and not U.Uploads(wp, "cpu", staged=True).pinned


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_an_evaluation_staged_equals_one_unstaged_and_gives_its_buffers_back_when_read(monkeypatch, precision):
    """evaluate in blocks of 50 (two gears cut by the blocks, grouped; the rows made on the device from
    their runs) and evaluate_submit from a prepared batch: staged, every result equals the unstaged
    evaluation bit for bit; a submitted batch holds its blocks' buffers until result() reads them,
    (and reads through buffers of the same pool), then they are free; a second batch makes no new
    buffer."""
    wp, WK = _warp()
    rows, grouped = two_eccentric_gears(11)
    monkeypatch.setattr(WK, "GATHER_ROWS", True)
    monkeypatch.setattr(U, "STAGED", False)
    want = WK.evaluate(rows, grouped, device="cpu", precision=precision, block=50)
    pool = U.Pool()
    monkeypatch.setattr(U, "POOL", pool)
    monkeypatch.setattr(U, "STAGED", True)
    _same(WK.evaluate(rows, grouped, device="cpu", precision=precision, block=50), want)
    made = pool.made
    assert made > 0 and pool.free_count() == made
    prep = WK.prepare(rows, grouped, precision, cuda=True, block=50)
    sub = WK.evaluate_submit(None, grouped, device="cpu", precision=precision, prepared=prep, lane=1)
    assert pool.free_count() < made and pool.made == made     # the queued blocks' uploads held, none new
    _same(sub.result(), want)
    assert pool.free_count() == made and pool.made == made


def test_a_staged_read_is_the_arrays_bit_for_bit_and_gives_its_buffers_back():
    """Uploads.read of device arrays (float32 2-d, int32, an empty one): their ``numpy()`` bit for
    bit, copies (not views of the pool's buffers, which are free again after the read)."""
    wp, _ = _warp()
    rng = np.random.default_rng(5)
    arrs = [wp.array(rng.standard_normal((40, 9)).astype(np.float32), dtype=wp.float32, device="cpu"),
            wp.array(rng.integers(0, 7, 33).astype(np.int32), dtype=wp.int32, device="cpu"),
            wp.empty((0, 3), dtype=wp.float64, device="cpu")]
    pool = U.Pool()
    up = U.Uploads(wp, "cpu", staged=True, pool=pool)
    got = up.read(*arrs)
    for g, a in zip(got, arrs):
        np.testing.assert_array_equal(g, a.numpy())
        assert g.dtype == a.numpy().dtype and g.shape == a.shape
    assert pool.made == 2 and pool.free_count() == 2
    again = up.read(arrs[0])[0]
    assert pool.made == 2
    up.read(arrs[1])         # takes the buffer ``again`` was read through and writes it
    np.testing.assert_array_equal(again, arrs[0].numpy())


def test_where_no_pinned_buffer_can_be_had_the_copies_go_from_pageable_memory():
    """Pinned buffers asked for (as on a CUDA device) where the driver refuses them (Warp without a
    CUDA driver: "Failed to allocate ... on device 'cpu'"): the uploads and reads equal ``wp.array``'s
    and ``numpy()``, no buffer is held, and the pool asks no more (with a CUDA driver the buffers are
    pinned and the same holds)."""
    wp, _ = _warp()
    rng = np.random.default_rng(9)
    x = rng.standard_normal((30, 5))
    pool = U.Pool()
    up = U.Uploads(wp, "cpu", staged=True, pool=pool, pinned=True)
    got = up.array(x, wp.float64, np.float64)
    np.testing.assert_array_equal(got.numpy(), x)
    np.testing.assert_array_equal(up.read(got)[0], x)
    if wp.get_cuda_device_count() == 0:
        assert pool.refused and pool.made == 0 and up.held == []
        np.testing.assert_array_equal(up.array(x[:3], wp.float64).numpy(), x[:3])
        assert pool.made == 0
    else:
        assert not pool.refused and pool.made >= 1
    up.release()


def test_copies_no_block_keeps_take_no_pool_buffer(monkeypatch):
    """sweep and sweep_minima upload through warp_kernels._upload with no Uploads of a block to hold
    the buffers until the kernels have run: their copies go from pageable memory (a pinned buffer
    freed with its Uploads could be freed before its copy ran), so the pool is not touched even
    with STAGED on; the values are those with STAGED off."""
    wp, WK = _warp()
    from kernels import model as M
    d = M.Design(z_flex=40, z_circ=42, module=0.5, x_flex=np.array([0.2, 0.3]), x_circ=np.array([0.5, 0.6]),
                 w0=0.5)
    psi = np.linspace(-0.5, 0.5, 21)
    monkeypatch.setattr(U, "STAGED", False)
    want = WK.sweep(d, psi, device="cpu"), WK.sweep_minima(d, 21, device="cpu")
    pool = U.Pool()
    monkeypatch.setattr(U, "POOL", pool)
    monkeypatch.setattr(U, "STAGED", True)
    got = WK.sweep(d, psi, device="cpu"), WK.sweep_minima(d, 21, device="cpu")
    for g, w in zip(got[0], want[0]):
        np.testing.assert_array_equal(g, w)
    np.testing.assert_array_equal(got[1], want[1])
    assert pool.made == 0


def test_a_block_dropped_unread_keeps_its_buffers_until_the_pool_takes_again():
    """Uploads collected with its buffers still held (a block dropped between submit and read): the
    buffers are neither freed nor free at once (its copies may still be queued), and the pool's next
    take gives them back after waiting for the device: the same buffer, none made anew."""
    import gc
    wp, _ = _warp()
    pool = U.Pool()
    up = U.Uploads(wp, "cpu", staged=True, pool=pool, pinned=False)
    x = np.arange(3000, dtype=np.float64)
    np.testing.assert_array_equal(up.array(x, wp.float64).numpy(), x)
    ptr = up.held[0][0].ptr
    assert pool.made == 1 and pool.free_count() == 0
    del up
    gc.collect()
    assert pool.free_count() == 0 and len(pool._dropped) == 1        # kept, not yet free
    buf = pool.take(wp, x.nbytes, False)
    assert buf[0].ptr == ptr and pool.made == 1 and not pool._dropped
    released = U.Uploads(wp, "cpu", staged=True, pool=pool, pinned=False)
    released.array(x, wp.float64)
    released.release()
    del released
    gc.collect()
    assert not pool._dropped and pool.free_count() == 1              # read and released: free


def test_a_finaliser_inside_a_locked_section_of_the_pool_does_not_block():
    """Uploads.__del__ may run where a collection starts, inside the pool's own locked section of the
    same thread: its quarantine must not wait for that lock (a plain lock would deadlock)."""
    import threading
    pool = U.Pool()
    done = []

    def locked_then_quarantine():
        with pool._lock:
            pool.quarantine([], False, "cpu")
            done.append(True)

    t = threading.Thread(target=locked_then_quarantine, daemon=True)
    t.start()
    t.join(10)
    assert done and len(pool._dropped) == 1
