"""The HDF5 store (explorer.store): hyperslab decomposition of chunks, NaN fill, dimension scales
and the xarray round trip."""
from __future__ import annotations

import itertools
import os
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


# ------------------------------------------------------------------ issue 15: creation, checksums

def test_a_kill_during_creation_never_leaves_a_partial_file(tmp_path):
    """SIGKILL at many moments of a run's first milliseconds (the store's creation): the output is
    either absent or a whole new store that the same run resumes; the rerun equals an uninterrupted run."""
    import os
    import signal
    import h5py
    from explorer import runner
    from test_runner import SMALL, assert_same
    p = tmp_path / "s.toml"
    p.write_text(SMALL)
    study = load(p)
    out = study.output_path
    t0 = time.perf_counter()
    S.create(str(tmp_path / "probe.h5"), study, {})
    took = time.perf_counter() - t0
    for delay in np.linspace(0.0, 2.5 * took, 12):
        pid = os.fork()
        if pid == 0:            # the child: the run, killed by its parent
            try:
                runner.run(study, progress=False)
            finally:
                os._exit(0)
        time.sleep(delay)
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        if os.path.exists(out):
            with h5py.File(out, "r", swmr=True) as f:       # a whole store, resumable
                assert f.attrs["study_sha256"] == study.sha256 and "done" in f
            assert runner.plan(study, False) == "resume"
            os.remove(out)
        else:
            assert runner.plan(study, False) == "new"
    runner.run(study, progress=False)       # the same command after the last kill
    assert not os.path.exists(S.sidecar(out, ".creating")) and not os.path.exists(S.sidecar(out, ".lock"))
    full = tmp_path / "full.h5"
    runner.run(runner.with_overrides(study, output=str(full)), progress=False)
    assert_same(full, out)


def test_a_damaged_chunk_is_named_in_one_line(tmp_path, capsys):
    """Bytes flipped inside one stored chunk of min_gap: the Fletcher-32 checksum fails on reading
    and swg query / results.open name the dataset, one line, exit 2; other datasets still read."""
    import h5py
    from explorer import results
    from explorer.cli import main
    p = tmp_path / "s.toml"
    p.write_text(GOOD)
    study = load(p)
    run(study, progress=False)
    with h5py.File(study.output_path, "r") as f:
        ds = f["min_gap"]
        assert ds.fletcher32 and f["done"].fletcher32
        info = ds.id.get_chunk_info(0)
    with open(study.output_path, "r+b") as fh:
        fh.seek(info.byte_offset + info.size // 2)
        b = fh.read(1)
        fh.seek(info.byte_offset + info.size // 2)
        fh.write(bytes([b[0] ^ 0xFF]))
    with results.open(study.output_path) as r:
        assert np.isfinite(r.array("backlash")).all()
        with pytest.raises(S.DamagedData, match="dataset min_gap is damaged"):
            r.array("min_gap")
    capsys.readouterr()
    assert main(["query", study.output_path, "--where", "min_gap > 0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "min_gap" in err and "damaged" in err, err
    assert main(["info", study.output_path]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "dataset min_gap is damaged" in err, err
    w0 = float(study.axes["w0"][0])
    assert main(["plot", "feasibility", study.output_path, "--w0", str(w0), "-o", str(tmp_path / "f.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "dataset min_gap is damaged" in err, err


def test_sidecar_names_fit_the_folder(tmp_path):
    long = tmp_path / ("b" * 250 + ".h5")
    side = S.sidecar(str(long), ".overwrite")
    assert os.path.dirname(side) == str(tmp_path) and len(os.path.basename(side)) <= 255
    assert S.sidecar(str(tmp_path / "o.h5"), ".lock") == str(tmp_path / "o.h5.lock")
