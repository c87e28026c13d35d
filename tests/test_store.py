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
        # byte shuffle before gzip level 1 (store.COMPRESSION): every HDF5 library has both filters
        assert f["min_gap"].shuffle and f["min_gap"].compression_opts == 1 and f["feasible"].shuffle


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


_KILLED_AT = """
import os, signal, sys
from explorer import runner, store as S
from explorer.study import load
die = lambda *a: os.kill(os.getpid(), signal.SIGKILL)
if sys.argv[2] == "opened":
    real_open = S.open_write
    def open_and_die(path, mode="r+"):
        f = real_open(path, mode)
        if mode == "r+":
            die()
        return f
    S.open_write = open_and_die
else:
    real_finish = S.finish
    def finish_and_die(*a, **k):
        S.h5py.File.close = die
        real_finish(*a, **k)
    S.finish = finish_and_die
runner.run(load(sys.argv[1]), progress=False)
"""


@pytest.mark.parametrize("moment", ["opened", "finish"])
def test_a_writer_killed_just_after_opening_leaves_a_readable_resumable_store(tmp_path, moment):
    """SIGKILL of a run right after it opens its store for writing (the moment a CI run of a039331
    once hit: h5py's "r+" then swmr_mode left a file HDF5 would not open at all, SWMR included), and
    inside finish once the attributes are written: the file still opens for reading, and the same
    run resumes it to the uninterrupted run's results."""
    import signal
    import subprocess
    import sys
    from explorer import runner
    from test_runner import SMALL, assert_same
    p = tmp_path / "s.toml"
    p.write_text(SMALL)
    study = load(p)
    out = study.output_path
    child = subprocess.run([sys.executable, "-c", _KILLED_AT, str(p), moment], timeout=300)
    assert child.returncode == -signal.SIGKILL
    with S.Reader(out) as r:
        assert r.attrs["study_sha256"] == study.sha256 and "done" in r
        assert (moment == "finish") == bool(np.all(r.read("done") == 1))
    assert runner.plan(study, False) == "resume"
    runner.run(study, progress=False)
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


def test_a_file_left_marked_open_for_plain_writing_is_named_in_one_line(tmp_path, capsys):
    """A store whose plain (not SWMR) writer was killed, as another program or an earlier swg left
    one: HDF5 opens it in no mode; swg info, query, plot and run say so in one line naming the file
    and h5clear (exit 2, and 1 for the run: nothing wrong with the input), never a traceback, and the
    run neither calls it foreign nor touches it."""
    import signal
    import subprocess
    import sys
    import h5py
    from explorer.cli import main
    p = tmp_path / "s.toml"
    p.write_text(GOOD)
    study = load(p)
    run(study, progress=False)
    out = study.output_path
    child = subprocess.run([sys.executable, "-c", "import h5py, os, signal, sys; "
                            "f = h5py.File(sys.argv[1], 'r+', libver='latest'); f.attrs['x'] = 1; f.flush(); "
                            "os.kill(os.getpid(), signal.SIGKILL)", out], timeout=120)
    assert child.returncode == -signal.SIGKILL
    before = open(out, "rb").read()
    with pytest.raises(OSError):
        h5py.File(out, "r", swmr=True)          # what HDF5 itself does with it
    with pytest.raises(S.MarkedOpen, match="h5clear"):
        S.Reader(out)
    w0 = float(study.axes["w0"][0])
    capsys.readouterr()
    for argv, code in [(["info", out], 2), (["query", out, "--where", "min_gap > 0"], 2),
                       (["plot", "feasibility", out, "--w0", str(w0), "-o", str(tmp_path / "f.png")], 2),
                       (["run", str(p), "--overwrite"], 1)]:
        assert main(argv) == code, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "open for writing" in err and "h5clear -s" in err, (argv, err)
        assert "not a swg study file" not in err and "not a file swg wrote" not in err, err
    assert open(out, "rb").read() == before


def test_consecutive_chunks_written_together_equal_one_by_one(tmp_path, monkeypatch):
    """Writer.write of a list of consecutive chunks (what a GPU run writes) gives the file that
    writing them one by one gives, every chunk done; when the group might not fit (ensure_room) it
    writes them one by one, each checked on its own."""
    from explorer import runner
    from kernels.backends import get_backend
    from test_runner import SMALL, assert_same
    p = tmp_path / "s.toml"
    p.write_text(SMALL)
    study = load(p)
    ks = list(range(study.n_chunks))
    res, curves = runner.evaluate_chunk(study, get_backend("numpy"), ks)
    files = {}
    checked = []
    real = S.Writer.ensure_room

    def ensure_room(self, k, last=None):
        checked.append((k, last))
        if last is not None and last != k:
            raise S.NoSpace("no room for the group")
        return real(self, k, last)
    for how in ("together", "one by one", "no room for the group"):
        out = str(tmp_path / f"{how}.h5")
        S.create(out, study, {})
        w = S.Writer(out, study)
        if how == "one by one":
            for k in ks:
                a, b = runner.chunk_bounds(study, k)
                w.write(k, {n: v[a:b] for n, v in res.items()}, {n: v[a:b] for n, v in curves.items()})
        else:
            if how == "no room for the group":
                monkeypatch.setattr(S.Writer, "ensure_room", ensure_room)
            w.write(ks, res, curves)
        assert w.pending() == []
        w.close()
        files[how] = out
    assert checked == [(0, ks[-1])] + [(k, None) for k in ks]
    assert_same(files["one by one"], files["together"])
    assert_same(files["one by one"], files["no room for the group"])


def test_sidecar_names_fit_the_folder(tmp_path):
    long = tmp_path / ("b" * 250 + ".h5")
    side = S.sidecar(str(long), ".overwrite")
    assert os.path.dirname(side) == str(tmp_path) and len(os.path.basename(side)) <= 255
    assert S.sidecar(str(tmp_path / "o.h5"), ".lock") == str(tmp_path / "o.h5.lock")


# ------------------------------------------------------------------ issue 17: the model in the file

SMALL_GRID = GOOD.replace("num = 4}", "num = 2}").replace("chunk_designs = 5", "chunk_designs = 2")  # 12 designs
MODEL_ATTRS = ("kinematics", "cam", "cam_offset_mm")


def _as_old_file(src, dst, first_pending):
    """``dst``: the file ``src`` as a swg that did not record the model would have left it, killed
    before chunk ``first_pending``: no model attributes, no tooth-strength datasets (issue 18), the
    later chunks not done and their values as a new file holds them (NaN, feasible −1)."""
    import shutil
    import h5py
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:
        for k in MODEL_ATTRS:
            del f.attrs[k]
        for name in list(S.STRENGTH) + [S.NEAR_MIN, S.CONSTRAINTS_MET]:
            if name in f:
                del f[name]
        n = int(f.attrs["chunk_designs"]) * first_pending
        for name in list(S.METRICS) + ["engaged_teeth", "feasible"]:
            v = f[name][...]
            flat = v.reshape((-1,) + v.shape[3:])
            flat[n:] = -1 if name == "feasible" else np.nan
            f[name][...] = flat.reshape(v.shape)
        f["done"][first_pending:] = 0
        f.attrs["complete"] = 0


def _metrics(path):
    import h5py
    with h5py.File(path, "r") as f:
        return {name: f[name][...] for name in list(S.METRICS) + ["engaged_teeth", "feasible"]}


def test_the_store_records_the_model(tmp_path):
    import h5py
    p = tmp_path / "s.toml"
    p.write_text(SMALL_GRID.replace("[psi]", '[wave_generator]\ncam = "ellipse"\ncam_offset_mm = 0.5\n[psi]'))
    study = load(p)
    S.create(study.output_path, study, {})
    with h5py.File(study.output_path, "r") as f:
        assert (f.attrs["kinematics"], f.attrs["cam"], f.attrs["cam_offset_mm"]) == ("exact", "ellipse", 0.5)
        assert S.model_of_attrs(f.attrs, "x") == ("exact", "ellipse", 0.5) and S.model_recorded(f.attrs)
    assert S.model_of_attrs({}, "x") == ("first-order", "cosine", 0.0) and not S.model_recorded({})
    with pytest.raises(S.StudyError) as e:
        S.model_of_attrs({"kinematics": "second-order"}, "x.h5")
    assert e.value.key == "output.path" and "x.h5" in e.value.rule


@pytest.fixture(scope="module")
def first_order_run(tmp_path_factory):
    """The small study (it states no model) and a complete file of it computed with first-order
    kinematics: what a swg before exact kinematics wrote (its model attributes aside)."""
    import dataclasses
    d = tmp_path_factory.mktemp("old")
    p = d / "s.toml"
    p.write_text(SMALL_GRID)
    study = load(p)
    assert study.model == ("exact", "cosine", 0.0) and not study.model_given
    ref = d / "first-order.h5"
    run(dataclasses.replace(study, kinematics="first-order", output_path=str(ref)), progress=False)
    return p, ref


def test_an_old_file_resumes_with_its_first_order_model(first_order_run, tmp_path, capsys):
    """A file written before swg recorded the model reads as first-order / cosine, and a study file
    that states no model resumes it in that model (one warning line saying so), never mixing exact
    chunks into it: the result equals the whole first-order run, and differs from the exact one."""
    from explorer.cli import main
    from kernels import model as M
    from kernels import reference as R
    study_path, ref = first_order_run
    old = tmp_path / "old.h5"
    _as_old_file(ref, old, 2)
    assert S.model_of_attrs(S.read_attrs(old), str(old)) == ("first-order", "cosine", 0.0)
    capsys.readouterr()
    assert main(["run", str(study_path), "-o", str(old), "--no-progress"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("resumed") and "(8 computed now, 4 chunks)" in out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("swg: warning:") and "first-order kinematics" in lines[0]
    assert "keeps that model" in lines[0] and "--overwrite" in lines[0]
    got, want = _metrics(old), _metrics(ref)
    for name in want:
        assert np.array_equal(got[name], want[name], equal_nan=True), name
    attrs = S.read_attrs(old)
    assert not S.model_recorded(attrs) and int(attrs["complete"]) == 1
    assert not S.dataset_names(old) & set(S.STRENGTH)        # resumed without the strength datasets
    # the recomputed chunks are first-order, not exact: the last design under each model
    study = load(study_path)
    d = study.design(study.n_designs - 1)
    exact = R.evaluate(d, study.options())["min_gap"][0] * 1000
    first = R.evaluate(d.with_(kinematics="first-order"), study.options())["min_gap"][0] * 1000
    assert abs(exact - first) > 0.01
    assert got["min_gap"][-1, -1, -1] == first


def test_an_old_file_is_refused_to_a_study_that_states_another_model(first_order_run, tmp_path, capsys):
    """A study file that says exact (explicitly) must not resume a first-order file: one line naming
    the key, exit 2, the file left as it was; --overwrite computes the file again, in exact kinematics."""
    from explorer.cli import main
    from kernels import reference as R
    study_path, ref = first_order_run
    old = tmp_path / "old.h5"
    _as_old_file(ref, old, 2)
    before = _metrics(old)
    exact = tmp_path / "exact.toml"
    exact.write_text(study_path.read_text().replace("[psi]", '[wave_generator]\nkinematics = "exact"\n[psi]'))
    capsys.readouterr()
    assert main(["run", str(exact), "-o", str(old), "--no-progress"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert err.startswith("swg: error: wave_generator.kinematics: ") and "first-order kinematics" in err
    assert "exact kinematics" in err and "--overwrite" in err and "two models" in err
    for name, v in _metrics(old).items():
        assert np.array_equal(v, before[name], equal_nan=True), name
    assert main(["run", str(exact), "-o", str(old), "--overwrite", "--no-progress"]) == 0
    attrs = S.read_attrs(old)
    assert S.model_of_attrs(attrs, str(old)) == ("exact", "cosine", 0.0)
    study = load(exact)
    d = study.design(study.n_designs - 1)
    assert _metrics(old)["min_gap"][-1, -1, -1] == R.evaluate(d, study.options())["min_gap"][0] * 1000


def test_a_file_resumes_in_the_model_it_records(first_order_run, tmp_path, capsys):
    """A file that records its model resumes with a study that states the same (no warning), and a
    stated model other than the recorded one is refused naming the key that differs."""
    from explorer.cli import main
    study_path, _ = first_order_run
    ell = tmp_path / "e.toml"
    ell.write_text(study_path.read_text().replace("[psi]", '[wave_generator]\ncam = "ellipse"\n[psi]')
                   .replace('path = "tiny.h5"', 'path = "e.h5"'))
    out = tmp_path / "e.h5"
    assert main(["run", str(ell), "--no-progress"]) == 0
    whole = _metrics(out)
    import h5py
    with h5py.File(out, "r+") as f:
        f["done"][-1] = 0
        f.attrs["complete"] = 0
    capsys.readouterr()
    assert main(["run", str(ell), "--no-progress"]) == 0
    o, err = capsys.readouterr()
    assert o.startswith("resumed") and err == ""
    for name, v in _metrics(out).items():
        assert np.array_equal(v, whole[name], equal_nan=True), name
    with h5py.File(out, "r+") as f:
        f["done"][-1] = 0
        f.attrs["complete"] = 0
    offset = tmp_path / "o.toml"
    offset.write_text(ell.read_text().replace('cam = "ellipse"', 'cam = "ellipse"\ncam_offset_mm = 0.5'))
    assert main(["run", str(offset), "-o", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("swg: error: wave_generator.cam_offset_mm: ")


# ------------------------------------------------------------------ issue 18: the strength datasets

def test_an_old_file_without_the_strength_datasets_opens_queries_and_is_shown(first_order_run, tmp_path, capsys):
    """A file written before the tooth-strength datasets reads, queries (their names unknown, the
    others as before) and shows in swg info without a strength section."""
    from explorer import query as Q
    from explorer import results
    from explorer.cli import main
    _, ref = first_order_run
    old = tmp_path / "old.h5"
    _as_old_file(ref, old, 6)                       # every chunk done: a complete old file
    with results.open(old) as r:
        assert "tip_land_flex" not in r.metrics
        want = _metrics(ref)["min_gap"] > 0
        assert np.array_equal(Q.where(r, "min_gap_um > 0"), want)
        with pytest.raises(Q.QueryError, match="unknown name 'tip_land_flex_mm'"):
            Q.where(r, "tip_land_flex_mm > 0")
    capsys.readouterr()
    assert main(["info", str(old)]) == 0
    out = capsys.readouterr().out
    assert "min_gap" in out and "tip_land_flex" not in out and "\n  strength" not in out
    assert main(["query", str(old), "--where", "min_gap > 0 and feasible"]) == 0


@pytest.mark.parametrize("table, key", [
    ("[strength]\nrim_thickness_mm = 0.5\n", "strength.rim_thickness_mm"),
    ("[constraints]\nmin_tip_land_m = 0.3\n", "constraints.min_tip_land_m"),
    ("[evaluation]\nengaged_near_min = true\n", "evaluation.engaged_near_min"),
])
def test_an_old_file_is_refused_to_a_study_asking_for_strength(first_order_run, tmp_path, capsys, table, key):
    """A study asking for a dataset the old file lacks (rim strain, constraints, engaged_near_min) is
    refused naming the key, exit 2, one line, the file left as it was."""
    from explorer.cli import main
    study_path, ref = first_order_run
    old = tmp_path / "old.h5"
    _as_old_file(ref, old, 2)
    before = _metrics(old)
    text = study_path.read_text()
    if table.startswith("[evaluation]"):
        text = text.replace("[evaluation]\n", table)
    else:
        text = text.replace("[output]", table + "[output]")
    st = tmp_path / "st.toml"
    st.write_text(text)
    capsys.readouterr()
    assert main(["run", str(st), "-o", str(old), "--no-progress"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and err.startswith(f"swg: error: {key}: ")
    assert "before swg computed the tooth-strength metrics" in err and "--overwrite" in err
    for name, v in _metrics(old).items():
        assert np.array_equal(v, before[name], equal_nan=True), name


def test_recover_keeps_the_datasets_and_attributes_of_the_file(first_order_run, tmp_path):
    """store.recover (the rebuild of a file whose writer was killed) of an old file: the same datasets
    (no strength ones added) with the same values, the same attributes."""
    import h5py
    study_path, ref = first_order_run
    old = tmp_path / "old.h5"
    _as_old_file(ref, old, 2)
    names, attrs, before = S.dataset_names(old), S.read_attrs(old), _metrics(old)
    S.recover(str(old), load(study_path))
    assert S.dataset_names(old) == names
    after = S.read_attrs(old)
    assert after.keys() == attrs.keys() and all(np.array_equal(after[k], attrs[k]) for k in attrs)
    for name, v in _metrics(old).items():
        assert np.array_equal(v, before[name], equal_nan=True), name
    with h5py.File(old, "r") as f:
        assert (f["done"][...] == [1, 1, 0, 0, 0, 0]).all()


# --------------------------------------------------------------------------- the HDF5 chunk shape

GRID_STUDY = GOOD.replace("x_flex = {start = 0.0, stop = 0.6, num = 4}", "x_flex = {start = 0.0, stop = 0.6, num = 201}") \
    .replace("x_circ = {start = 0.4, stop = 1.0, num = 3}", "x_circ = {start = 0.4, stop = 1.0, num = 201}") \
    .replace("w0_mm = {values = [0.19, 0.2]}", "w0_mm = {start = 0.16, stop = 0.24, num = 13}") \
    .replace("chunk_designs = 5", "chunk_designs = 256")


def _chunk_touches(shape, chunk, chunk_designs):
    """How many of the runner's chunks (chunk_designs consecutive designs of the flattened C order)
    touch each HDF5 chunk of shape ``chunk`` over the grid ``shape``: counted design by design."""
    n = int(np.prod(shape))
    grid = np.array(shape[:3]) // np.array(chunk[:3]) + (np.array(shape[:3]) % np.array(chunk[:3]) > 0)
    idx = np.array(np.unravel_index(np.arange(n), shape[:3]))
    hdf5 = np.ravel_multi_index(tuple(idx // np.array(chunk[:3])[:, None]), tuple(grid))
    pairs = np.unique(np.stack([hdf5, np.arange(n) // chunk_designs]), axis=1)
    return np.bincount(pairs[0])


@pytest.mark.parametrize("shape,designs,extra", [((201, 201, 13), 256, ()), ((201, 201, 13), 131072, ()),
                                                ((201, 201, 13), 256, (721,)), ((7, 5, 3), 2, (2,)),
                                                ((3, 40, 1), 100000, ()), ((1, 1, 1), 256, ())])
def test_an_hdf5_chunk_is_a_block_of_consecutive_designs(shape, designs, extra):
    """store.chunk_shape: the designs of an HDF5 chunk are consecutive in the flattened C order (the
    first chunk's flat indices are 0 … c − 1), about chunk_designs of them (at least
    MIN_CHUNK_DESIGNS or the whole grid, at most CHUNK_VALUES values, extra dimensions whole)."""
    c = S.chunk_shape(shape, designs, extra)
    assert len(c) == len(shape) + len(extra) and c[len(shape):] == extra
    assert all(1 <= ci <= n for ci, n in zip(c, shape))
    idx = np.indices(c[:3]).reshape(3, -1)
    flat = np.sort(np.ravel_multi_index(tuple(idx), shape))
    per_chunk = int(np.prod(c[:3]))
    assert np.array_equal(flat, np.arange(per_chunk))
    n = int(np.prod(shape))
    values = per_chunk * int(np.prod(extra))
    assert values <= S.CHUNK_VALUES
    want = min(max(designs, S.MIN_CHUNK_DESIGNS), n, S.CHUNK_VALUES // int(np.prod(extra)))
    assert want / 2 < per_chunk <= want or per_chunk == int(np.prod(shape[1:])) * c[0] >= want / 2


def test_writing_chunk_by_chunk_rewrites_no_hdf5_chunk_often(tmp_path):
    """A 201 × 201 × 13 study written chunk by chunk (256 designs, what a CPU run writes): every result
    dataset's HDF5 chunk is touched by at most 1 + its designs / 256 of the runner's chunks (h5py's
    own chunk shape: by tens; each touch compresses and writes the whole chunk again, and in SWMR
    mode the old copy stays in the file)."""
    import h5py
    study = load(write_study(tmp_path, GRID_STUDY))
    S.create(study.output_path, study, {})
    with h5py.File(study.output_path, "r") as f:
        names = [n for n in S.DATASETS if n in f]
        assert len(names) >= 10
        for name in names:
            c = f[name].chunks
            touches = _chunk_touches(study.shape, c, study.chunk_designs)
            assert touches.max() <= 1 + -(-int(np.prod(c[:3])) // study.chunk_designs), (name, c, touches.max())


def test_a_file_written_chunk_by_chunk_is_not_much_larger(tmp_path):
    """The same results written chunk by chunk (256 designs a write, what a CPU run writes, 82 writes)
    and in one write: each HDF5 chunk is written at most 1 + ⌈520 / 256⌉ = 4 times (an HDF5 chunk is
    a 1 × 40 × 13 block), so the first file is at most 4 times the second's size (h5py's own chunk
    shape: more than 10 times; measured 2.1 and 10.7)."""
    text = GRID_STUDY.replace("num = 201}", "num = 40}")
    study = load(write_study(tmp_path, text))
    n = study.n_designs
    rng = np.random.default_rng(3)
    res = {name: rng.normal(size=n) * 0.01 for name in list(S.METRICS) + list(S.STRENGTH)}
    res["engaged_teeth"] = rng.integers(0, 9, size=(n, 2)).astype(float)
    res[S.NEAR_MIN] = rng.integers(0, 9, size=(n, 2)).astype(float)
    res[S.CONSTRAINTS_MET] = rng.integers(0, 2, size=n).astype(bool)
    res["feasible"] = rng.integers(0, 2, size=n).astype(bool)
    sizes = {}
    for how in ("one write", "chunk by chunk"):
        out = str(tmp_path / f"{how}.h5")
        S.create(out, study, {})
        w = S.Writer(out, study)
        if how == "one write":
            w.write(list(range(study.n_chunks)), res)
        else:
            for k in range(study.n_chunks):
                a, b = k * study.chunk_designs, min((k + 1) * study.chunk_designs, n)
                w.write(k, {name: v[a:b] for name, v in res.items()})
        assert w.pending() == []
        w.close()
        sizes[how] = os.path.getsize(out)
    assert sizes["chunk by chunk"] <= 4 * sizes["one write"], sizes


def write_study(tmp_path, text):
    p = tmp_path / "grid.toml"
    p.write_text(text)
    return p
