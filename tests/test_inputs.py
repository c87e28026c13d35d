"""kernels.inputs: the kernels' host arrays, built in blocks on threads, against the model's own
geometry computed in one piece; and kernels.pipeline's blocks of a batch (design_blocks, even_blocks,
concat_results, deep_samples)."""
import numpy as np
import pytest

from kernels import inputs as I
from kernels import model as M
from kernels import pipeline as P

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


@pytest.mark.parametrize("n_psi", [721, 720, 181, 7, 6, 2])
def test_deep_samples_counts_the_deep_columns_each_design_evaluates(n_psi):
    """deep_samples is the number of (design, column j) with sample DEEP_STRIDE · j inside the
    design's sweep: all columns for a whole sweep, those from sample n_psi // 2 for a half sweep
    (counted one by one here, as the deep kernel tests them)."""
    from kernels import reference as R
    half = np.random.default_rng(5).integers(0, 2, 37).astype(np.int32)
    cols = (n_psi - 1) // R.DEEP_STRIDE + 1
    want = sum(1 for h in half for j in range(cols) if R.DEEP_STRIDE * j >= (n_psi // 2 if h else 0))
    assert P.deep_samples(half, n_psi) == want
    assert P.deep_samples(np.zeros(0, np.int32), n_psi) == 0


def test_deep_samples_refuses_a_block_beyond_int32_indices():
    with pytest.raises(ValueError, match="too large for int32"):
        P.deep_samples(np.zeros((1 << 31) // 121 + 1, np.int8), 721)


@pytest.mark.parametrize("n", range(1, 41))
def test_even_blocks_are_never_empty_and_cover_the_batch(n):
    """even_blocks(n, parts): consecutive slices covering 0..n exactly once, min(parts, n) of them,
    none empty, sizes within one of each other (checked against the flat index list)."""
    for parts in (1, 2, 7, 16, 64):
        blocks = P.even_blocks(n, parts)
        assert len(blocks) == min(parts, n)
        sizes = [s.stop - s.start for s in blocks]
        assert min(sizes) >= 1 and max(sizes) - min(sizes) <= 1
        assert [i for s in blocks for i in range(s.start, s.stop)] == list(range(n))


def test_design_blocks_and_concat_results_round_trip():
    d = _batch()                                     # 40 designs
    for block in (1, 3, 40, 41):
        parts = list(P.design_blocks(d, block))
        assert all(M.batch_size(p) >= 1 for p in parts)
        x = P.concat_results([{"x": np.broadcast_to(p.x_flex, (M.batch_size(p),))} for p in parts])["x"]
        np.testing.assert_array_equal(x, np.broadcast_to(d.x_flex, (40,)))
    with pytest.raises(ValueError):
        list(P.design_blocks(d, 0))


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_a_gears_engagements_get_the_model_geometry_row_by_row(dtype):
    """kernel_inputs of engagement rows (kernels.teeth.engagement_rows: the geometry once a gear, its
    rows' places written row by row) = kernels.model's geometry, r_m and wave terms of every row
    computed in one piece, in ``dtype``, bit for bit."""
    from kernels import teeth as T
    from designs import perturbed_gears
    d, err = perturbed_gears(7, n=4)
    rows = T.engagement_rows(d, err)
    assert M.offset_runs(rows) is not None
    n = M.batch_size(rows)
    geo, rm, _, a, b = I.kernel_inputs(rows, dtype, rm_column=True)
    for j, f in enumerate(M.geometry(rows)):
        np.testing.assert_array_equal(geo[:, j], np.broadcast_to(f, (n,)).astype(dtype))
    r_m = np.broadcast_to(M.neutral_radius(rows), (n,)).astype(dtype)
    np.testing.assert_array_equal(rm, r_m)
    np.testing.assert_array_equal(geo[:, -1], r_m)
    for j, (_, x, y) in enumerate(M.wave_harmonics(rows)):
        np.testing.assert_array_equal(a[:, j], np.broadcast_to(x, (n,)).astype(dtype))
        np.testing.assert_array_equal(b[:, j], np.broadcast_to(y, (n,)).astype(dtype))
