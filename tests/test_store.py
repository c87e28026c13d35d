"""The HDF5 store (explorer.store): hyperslab decomposition of chunks, NaN fill, dimension scales
and the xarray round trip."""
from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

from explorer import store as S
from explorer.runner import run
from explorer.study import load

from test_study import GOOD


@pytest.mark.parametrize("shape", [(4, 3, 2), (1, 5, 7), (3, 1, 1), (2, 2, 2)])
def test_slabs_cover_exactly(shape):
    n = int(np.prod(shape))
    for a, b in itertools.combinations(range(n + 1), 2):
        hit = np.zeros(shape, dtype=int)
        flat = []
        for sl in S.slabs(shape, a, b):
            hit[sl] += 1
            idx = np.indices([x.stop - x.start for x in sl]).reshape(len(sl), -1)
            idx += np.array([[x.start] for x in sl])
            flat.extend(np.ravel_multi_index(tuple(idx), shape).tolist())
        want = np.zeros(n, dtype=int)
        want[a:b] = 1
        assert np.array_equal(hit.ravel(), want)
        assert flat == list(range(a, b))       # slabs come in C order


def test_xarray_round_trip(tmp_path):
    xr = pytest.importorskip("xarray")
    p = tmp_path / "s.toml"
    p.write_text(GOOD.replace("[output]", "[output]\npsi_resolved = true"))
    study = load(p)
    run(study, progress=False)
    with xr.open_dataset(study.output_path, engine="h5netcdf") as ds:
        for ax in ("x_flex", "x_circ", "w0"):
            np.testing.assert_array_equal(ds[ax].values, study.axes[ax])
        assert ds["min_gap"].dims == ("x_flex", "x_circ", "w0")
        assert ds["engaged_teeth"].dims == ("x_flex", "x_circ", "w0", "threshold")
        assert ds["gap"].dims == ("x_flex", "x_circ", "w0", "psi")
        np.testing.assert_array_equal(ds["threshold"].values, [5.0, 10.0])
        assert ds["min_gap"].attrs["units"] == "um" and ds["psi_gap"].attrs["units"] == "degree"
        assert ds["w0"].attrs["units"] == "mm" and ds["threshold"].attrs["units"] == "um"
        assert int(ds.attrs["complete"]) == 1 and ds.attrs["study_sha256"] == study.sha256
        assert not np.isnan(ds["min_gap"].values).any()
        # one design against the backend directly (mm → µm)
        from kernels.backends import get_backend
        i, j, k = 2, 1, 0
        d = study.design(int(np.ravel_multi_index((i, j, k), study.shape)), None)
        d = d.with_(x_flex=d.x_flex[:1], x_circ=d.x_circ[:1], w0=d.w0[:1])
        ref = get_backend("numpy").evaluate(d, study.options())
        assert ds["min_gap"].values[i, j, k] == ref["min_gap"][0] * 1000.0
        assert ds["feasible"].values[i, j, k] == int(ref["feasible"][0])
        # ψ-resolved gap ≥ refined minimum
        assert np.nanmin(ds["gap"].values[i, j, k]) >= ds["min_gap"].values[i, j, k] - 1e-9


def test_new_file_is_nan_filled(tmp_path):
    import h5py
    p = tmp_path / "s.toml"
    p.write_text(GOOD)
    study = load(p)
    S.create(study.output_path, study, {"backend": "numpy"})
    with h5py.File(study.output_path, "r") as f:
        assert np.isnan(f["min_gap"][...]).all() and (f["feasible"][...] == -1).all()
        assert f["done"][...].sum() == 0 and f.attrs["complete"] == 0
        assert f["min_gap"].compression == "gzip" and f["min_gap"].chunks is not None


def test_writer_waits_for_a_reader_holding_the_file_lock(tmp_path, monkeypatch):
    """A reader in another process that holds the HDF5 lock while a run opens its store (a poller,
    `swg info`) delays the writer instead of failing it; one that keeps it past LOCK_WAIT_S gives
    StoreLocked (one line naming the file)."""
    import subprocess
    import sys
    import h5py
    from explorer import store as S
    path = str(tmp_path / "locked.h5")
    with h5py.File(path, "w") as f:
        f.attrs["x"] = 1

    def hold(seconds):
        p = subprocess.Popen([sys.executable, "-c", "import h5py, sys, time; f = h5py.File(sys.argv[1], 'r'); "
                              "print('open', flush=True); time.sleep(float(sys.argv[2]))", path, str(seconds)],
                             stdout=subprocess.PIPE, text=True)
        assert p.stdout.readline().strip() == "open"
        return p

    p = hold(1.0)
    t0 = time.monotonic()
    with S.open_write(path) as f:                 # waits for the reader to go, then opens
        f.attrs["x"] = 2
    waited = time.monotonic() - t0
    p.wait()
    assert 0.3 < waited < S.LOCK_WAIT_S, waited
    with h5py.File(path, "r") as f:
        assert f.attrs["x"] == 2
    monkeypatch.setattr(S, "LOCK_WAIT_S", 0.3)
    p = hold(3.0)
    with pytest.raises(S.StoreLocked, match="held open by another program"):
        S.open_write(path)
    p.kill()
    p.wait()
