"""kernels.inputs: the kernels' host arrays, built in blocks on threads, against the model's own
geometry computed in one piece."""
import numpy as np
import pytest

from kernels import inputs as I
from kernels import model as M

from designs import random_designs


def _batch(n_copies=1):
    designs = [d for _, d in random_designs(31, 40)]
    return M.stack_designs(designs * n_copies)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_columns_are_the_model_geometry(dtype):
    d = _batch()
    geo, rm, orders, a, b = I.kernel_inputs(d, dtype, rm_column=True)
    g = M.geometry(d)
    assert geo.shape == (40, len(g) + 1) and geo.dtype == dtype
    for j, f in enumerate(g):
        np.testing.assert_array_equal(geo[:, j], np.broadcast_to(f, (40,)).astype(dtype))
    np.testing.assert_array_equal(geo[:, -1], rm)
    np.testing.assert_array_equal(rm, np.broadcast_to(M.neutral_radius(d), (40,)).astype(dtype))
    terms = M.wave_harmonics(d)
    assert orders.tolist() == [k for k, _, _ in terms]
    for j, (_, x, y) in enumerate(terms):
        np.testing.assert_array_equal(a[:, j], np.broadcast_to(x, (40,)).astype(dtype))
        np.testing.assert_array_equal(b[:, j], np.broadcast_to(y, (40,)).astype(dtype))


def test_blocks_and_threads_do_not_change_a_value(monkeypatch):
    d = _batch(25)                                  # 1000 designs
    one = I.kernel_inputs(d, np.float32, threads=1)
    monkeypatch.setattr(I, "BLOCK_DESIGNS", 64)     # 16 blocks, the last one short
    for threads in (1, 3):
        many = I.kernel_inputs(d, np.float32, threads=threads)
        for x, y in zip(one, many):
            np.testing.assert_array_equal(x, y)


def test_host_threads_from_the_environment(monkeypatch):
    monkeypatch.setenv("SWG_HOST_THREADS", "3")
    assert I.host_threads() == 3
    monkeypatch.delenv("SWG_HOST_THREADS")
    assert 1 <= I.host_threads() <= 16
