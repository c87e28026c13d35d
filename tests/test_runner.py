"""``swg run`` / ``swg info`` (explorer.runner, explorer.commands.info): a real subprocess killed with
SIGKILL mid-run and resumed equals an uninterrupted run bit for bit; a changed study is refused on
resume; a complete file needs --overwrite; ``swg info`` reports axes, metrics, completion and
provenance."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from explorer import store as S
from explorer.cli import main
from explorer.study import load
from kernels import model as M
from test_study import GOOD

ROOT = Path(__file__).resolve().parents[1]
TINY = GOOD.replace("samples = 32", "samples = 16").replace("chunk_designs = 5", "chunk_designs = 3") \
    .replace("[output]", "[output]\npsi_resolved = true")
VOLATILE = set(S.TIMING_ATTRS) | {"study_file"}


def swg(*args, **kw):
    return subprocess.run([sys.executable, "-m", "explorer.cli", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, **kw)


def contents(path):
    with h5py.File(path, "r") as f:
        data = {k: f[k][...] for k in f}
        attrs = {k: v for k, v in f.attrs.items() if k not in VOLATILE}
    return data, attrs


def assert_same(a, b):
    (da, aa), (db, ab) = contents(a), contents(b)
    assert da.keys() == db.keys()
    for k in da:
        assert da[k].dtype == db[k].dtype, k
        assert np.array_equal(da[k], db[k], equal_nan=da[k].dtype.kind == "f"), k
    assert aa.keys() == ab.keys()
    for k in aa:
        assert np.array_equal(aa[k], ab[k]), k


@pytest.fixture
def study(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    return p


def done_count(path):
    try:
        with S.open_read(path) as f:
            return int(f["done"][...].sum())
    except (OSError, KeyError):
        return 0


def test_kill_and_resume_equals_uninterrupted(study, tmp_path):
    full = tmp_path / "full.h5"
    r = swg("run", study, "-o", full)
    assert r.returncode == 0, r.stderr
    assert "24 designs" in r.stdout

    part = tmp_path / "part.h5"
    p = subprocess.Popen([sys.executable, "-m", "explorer.cli", "run", str(study), "-o", str(part)],
                         cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while done_count(part) < 2 and p.poll() is None and time.time() - t0 < 60:
        time.sleep(0.02)
    time.sleep(np.random.default_rng().uniform(0.0, 0.3))
    p.send_signal(signal.SIGKILL)
    p.wait()
    n_before = done_count(part)
    assert 2 <= n_before < 8, "the run was not killed mid-way"
    r = swg("run", study, "-o", part)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("resumed")
    assert f"{(8 - n_before)} chunks" in r.stdout or n_before == 8
    assert_same(full, part)


def test_changed_study_refused_on_resume(study, tmp_path):
    out = tmp_path / "o.h5"
    p = subprocess.Popen([sys.executable, "-m", "explorer.cli", "run", str(study), "-o", str(out)],
                         cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while done_count(out) < 1 and p.poll() is None and time.time() - t0 < 60:
        time.sleep(0.02)
    p.send_signal(signal.SIGKILL)
    p.wait()
    changed = TINY.replace("samples = 16", "samples = 18")
    assert changed != TINY
    study.write_text(changed)
    r = swg("run", study, "-o", out)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "different study file" in r.stderr and "sha256" in r.stderr
    # a backend or precision other than the one the file was begun with is refused too
    study.write_text(TINY)
    rc = main(["run", str(study), "-o", str(out), "--precision", "float32"])
    assert rc == 2


def test_complete_file_needs_overwrite(study, tmp_path, capsys):
    out = tmp_path / "o.h5"
    assert main(["run", str(study), "-o", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    before = out.stat().st_mtime_ns
    assert main(["run", str(study), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "complete" in err and "--overwrite" in err
    assert out.stat().st_mtime_ns == before
    assert main(["run", str(study), "-o", str(out), "--overwrite"]) == 0
    assert "wrote" in capsys.readouterr().out
    # swg info
    assert main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    for word in ("x_flex", "x_circ", "w0", "threshold", "min_gap", "um", "degree", "feasible designs",
                 "8 / 8 chunks done", "numpy", "float64", "model_version", "study_sha256"):
        assert word in text, word
    assert main(["info", str(tmp_path / "missing.h5")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_unknown_backend_is_one_line(study, tmp_path):
    r = swg("run", study, "-o", tmp_path / "x.h5", "--backend", "cuda-magic")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "evaluation.backend" in r.stderr


# ------------------------------------------------------------------ issue 15: hardening of swg run

def one_line(err: str) -> bool:
    """stderr is one line (besides the study's warnings, which precede it)."""
    lines = [x for x in err.splitlines() if not x.startswith("swg: warning:")]
    return len(lines) == 1 and err.endswith("\n")


def _wait_done(path, n, proc, limit=60):
    t0 = time.time()
    while done_count(path) < n and proc.poll() is None and time.time() - t0 < limit:
        time.sleep(0.02)


def _popen(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "explorer.cli", *map(str, args)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


SMALL = TINY.replace("x_flex = {start = 0.0, stop = 0.6, num = 4}", "x_flex = {values = [0.0, 0.4]}") \
    .replace("x_circ = {start = 0.4, stop = 1.0, num = 3}", "x_circ = {values = [0.6, 1.0]}") \
    .replace("chunk_designs = 3", "chunk_designs = 1")       # 2 x 2 x 2 = 8 designs, 8 chunks


@pytest.fixture
def small(tmp_path):
    p = tmp_path / "small.toml"
    p.write_text(SMALL)
    return p


@pytest.fixture
def full(small, tmp_path):
    """The uninterrupted run of the tiny study (in this process)."""
    out = tmp_path / "full.h5"
    assert main(["run", str(small), "-o", str(out), "--no-progress"]) == 0
    return out


def test_warp_cpu_runs_every_chunk_size_and_agrees_with_numpy(tmp_path, monkeypatch):
    """Chunks of 1..20 designs on Warp's CPU device (split over 2 threads: 16 blocks asked for, fewer
    designs than that in many chunks) give every design, equal to the NumPy reference's within the
    backends' stated tolerance (1e-6 µm values; ψ to the refinement's 1e-6 rad)."""
    from kernels.backends import BackendError, get_backend
    try:
        get_backend("warp:cpu")
    except BackendError:
        pytest.skip("warp:cpu not available")
    monkeypatch.setattr(os, "cpu_count", lambda: 2)       # the 2-core machine of the issue, anywhere
    text = GOOD.replace("samples = 32", "samples = 16").replace('backend = "numpy"', 'backend = "warp:cpu"') \
        .replace("num = 4}", "num = 5}").replace("num = 3}", "num = 2}")     # 5 x 2 x 2 = 20 designs
    ref_study = tmp_path / "ref.toml"
    ref_study.write_text(text.replace('backend = "warp:cpu"', 'backend = "numpy"').replace("chunk_designs = 5",
                                                                                       "chunk_designs = 20"))
    assert main(["run", str(ref_study), "-o", str(tmp_path / "ref.h5"), "--no-progress"]) == 0
    ref, _ = contents(tmp_path / "ref.h5")
    for size in range(1, 21):
        p = tmp_path / f"c{size}.toml"
        p.write_text(text.replace("chunk_designs = 5", f"chunk_designs = {size}"))
        assert main(["run", str(p), "-o", str(tmp_path / f"c{size}.h5"), "--no-progress"]) == 0, size
        got, _ = contents(tmp_path / f"c{size}.h5")
        assert (got["done"] == 1).all() and (got["feasible"] >= 0).all(), size
        for name in S.METRICS:
            tol = 1e-6 * 180 / np.pi if name.startswith("psi_") else 1e-6
            np.testing.assert_allclose(got[name], ref[name], rtol=0, atol=tol, err_msg=f"{name} chunk {size}")
        np.testing.assert_array_equal(got["feasible"], ref["feasible"])


def _reopen_last_chunk(path):
    """The file as a run killed before its last chunk leaves it (that chunk pending, not complete)."""
    with h5py.File(path, "r+") as f:
        f["done"][-1] = 0
        f.attrs["complete"] = 0


def test_resume_compares_the_backend_that_ran(small, tmp_path, capsys):
    """A file begun with `auto` resumes with auto or with the backend auto chose (the same numbers);
    another backend is refused in one line that says which --backend resumes it."""
    from kernels.backends import get_backend
    be = get_backend("auto")
    spec = {"numpy": "numpy", "warp": f"warp:{be.device}"}.get(be.name)
    if spec is None:
        pytest.skip(f"auto is {be.name} here")
    out = tmp_path / "auto.h5"
    assert main(["run", str(small), "-o", str(out), "--backend", "auto", "--no-progress"]) == 0
    whole, _ = contents(out)
    _reopen_last_chunk(out)
    capsys.readouterr()
    assert main(["run", str(small), "-o", str(out), "--backend", spec, "--no-progress"]) == 0
    assert "resumed" in capsys.readouterr().out
    for k, v in contents(out)[0].items():
        np.testing.assert_array_equal(v, whole[k], err_msg=k)
    _reopen_last_chunk(out)
    other = "warp:cpu" if be.name == "numpy" else "numpy"
    try:
        get_backend(other)
    except Exception:       # noqa: BLE001
        pytest.skip(f"{other} not available")
    assert main(["run", str(small), "-o", str(out), "--backend", other]) == 2
    err = capsys.readouterr().err
    assert one_line(err) and "--backend" in err and f"--backend {spec}" in err


def test_second_run_on_one_output_is_refused_and_the_first_finishes(small, tmp_path, full):
    out = tmp_path / "o.h5"
    first = _popen("run", small, "-o", out, "--no-progress")
    _wait_done(out, 1, first)
    second = subprocess.run([sys.executable, "-m", "explorer.cli", "run", str(small), "-o", str(out)],
                            cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert first.poll() is None, "the first run ended before the second started"
    assert second.returncode == 1, second.stderr
    assert one_line(second.stderr) and "a run is writing this file" in second.stderr
    assert first.wait(timeout=120) == 0, first.stderr.read()
    assert_same(full, out)
    assert not os.path.exists(str(out) + ".lock")


def _standin(calls, hook=None, **flags):
    """The numpy backend with the class attributes ``flags`` (gpu=True: on a GPU, explorer.runner then
    groups chunks and writes behind; call_overhead=True: a kernel backend on the CPU, which gets groups),
    each evaluation's batch size appended to ``calls``; ``hook(call number)`` runs before each."""
    from kernels.backends import get_backend
    cpu = get_backend("numpy")

    class StandIn(type(cpu)):
        def evaluate(self, design, opts=None):
            calls.append(M.batch_size(design))
            if hook is not None:
                hook(len(calls))
            return super().evaluate(design, opts)
    for k, v in flags.items():
        setattr(StandIn, k, v)
    return StandIn()


def _gpu_standin(calls, hook=None):
    """:func:`_standin` flagged ``gpu``."""
    return _standin(calls, hook, gpu=True)


def test_on_a_gpu_consecutive_chunks_are_one_call_and_the_file_is_the_same(tmp_path, monkeypatch):
    """A backend on a GPU (a stand-in: the reference flagged ``gpu``) gets runs of consecutive
    pending chunks, at most group_designs designs a call; the file equals the run of one chunk a
    call on the CPU backend. A resumed run groups only chunks that follow each other; the reference
    gets one chunk a call, and so does a study that stores the curves over ψ."""
    from explorer import runner
    from kernels.backends import get_backend
    cpu = get_backend("numpy")
    calls = []
    on_gpu = _gpu_standin(calls)
    p = tmp_path / "s.toml"
    p.write_text(SMALL.replace("psi_resolved = true", "psi_resolved = false"))
    study = load(p)
    assert not study.psi_resolved and study.n_chunks == 8
    one = tmp_path / "one.h5"
    runner.run(runner.with_overrides(study, output=str(one)), progress=False)
    monkeypatch.setattr(runner, "get_backend", lambda *a: on_gpu)
    monkeypatch.setattr(runner, "GPU_DESIGNS", 3)
    out = tmp_path / "gpu.h5"
    runner.run(runner.with_overrides(study, output=str(out)), progress=False)
    assert calls == [3, 3, 2]          # 8 chunks of one design
    assert_same(one, out)
    gpu = runner.call_designs(study, on_gpu)
    assert gpu == 3 and runner.call_designs(study, cpu) == 0
    assert runner.chunk_groups(study, [0, 1, 2, 4, 5, 7], gpu) == [[0, 1, 2], [4, 5], [7]]
    assert runner.chunk_groups(study, [0, 1, 2, 4], 0) == [[0], [1], [2], [4]]
    curves = load_text(tmp_path, SMALL)
    assert runner.chunk_groups(curves, [0, 1, 2], runner.call_designs(curves, on_gpu)) == [[0], [1], [2]]
    monkeypatch.setattr(runner, "GPU_DESIGNS", 0)     # a chunk larger than the limit: one call
    assert runner.chunk_groups(study, [3, 4], runner.call_designs(study, on_gpu)) == [[3], [4]]
    monkeypatch.setattr(runner, "GPU_DESIGNS", 64)    # the memory caps a call, down to one chunk
    monkeypatch.setattr(M, "physical_memory", lambda: None)
    assert runner.group_designs(study) == 64
    monkeypatch.setattr(M, "physical_memory", lambda: 1)
    assert runner.group_designs(study) == study.chunk_designs == 1


def test_a_kernel_backend_on_the_cpu_gets_consecutive_chunks_together(tmp_path, monkeypatch):
    """A kernel backend on the CPU (a stand-in: the reference flagged ``call_overhead``) gets runs of consecutive
    pending chunks, at most CPU_DESIGNS designs a call (nor more than group_designs), written with
    the file of one chunk a call; the reference itself one chunk a call."""
    from explorer import runner
    from kernels.backends import get_backend
    cpu = get_backend("numpy")
    calls = []
    kernels_on_cpu = _standin(calls, call_overhead=True)
    p = tmp_path / "s.toml"
    p.write_text(SMALL.replace("psi_resolved = true", "psi_resolved = false"))
    study = load(p)
    one = tmp_path / "one.h5"
    monkeypatch.setattr(runner, "get_backend", lambda *a: kernels_on_cpu)
    monkeypatch.setattr(runner, "CPU_DESIGNS", 0)        # one chunk a call
    runner.run(runner.with_overrides(study, output=str(one)), progress=False)
    assert calls == [1] * 8
    calls.clear()
    monkeypatch.setattr(runner, "CPU_DESIGNS", 3)
    out = tmp_path / "grouped.h5"
    runner.run(runner.with_overrides(study, output=str(out)), progress=False)
    assert calls == [3, 3, 2]
    assert_same(one, out)
    monkeypatch.setattr(runner, "GPU_DESIGNS", 2)        # group_designs caps it too
    assert runner.call_designs(study, kernels_on_cpu) == 2
    assert runner.call_designs(study, cpu) == 0


def test_on_a_gpu_a_group_is_written_while_the_next_computes(tmp_path, monkeypatch):
    """runner._WriteBehind: the write of a group is still running when the next group's evaluation
    starts (the write waits, up to 60 s, for that evaluation to begin: without the overlap it would
    time out); the file equals the one written in the main thread (WRITE_BEHIND off)."""
    import threading
    from explorer import runner
    p = tmp_path / "s.toml"
    p.write_text(SMALL.replace("psi_resolved = true", "psi_resolved = false"))
    study = load(p)
    calls, began, overlapped = [], threading.Event(), []
    monkeypatch.setattr(runner, "get_backend", lambda *a: _gpu_standin(calls, lambda n: n == 2 and began.set()))
    monkeypatch.setattr(runner, "GPU_DESIGNS", 4)
    write = S.Writer.write

    def slow_write(self, ks, res, curves=None):
        if ks[0] == 0:
            overlapped.append(threading.current_thread() is not threading.main_thread() and began.wait(60))
        return write(self, ks, res, curves)
    monkeypatch.setattr(S.Writer, "write", slow_write)
    out = tmp_path / "behind.h5"
    runner.run(runner.with_overrides(study, output=str(out)), progress=False)
    assert calls == [4, 4] and overlapped == [True]
    monkeypatch.setattr(runner, "WRITE_BEHIND", False)
    plain = tmp_path / "plain.h5"
    runner.run(runner.with_overrides(study, output=str(plain)), progress=False)
    assert_same(plain, out)


def test_on_a_gpu_a_failed_write_or_a_ctrl_c_keeps_the_file_resumable(tmp_path, monkeypatch):
    """A write that fails in its thread (here: no room for the second group) is raised by the run,
    and a Ctrl-C during the second group's evaluation stops once that group is written; each file
    resumes to the uninterrupted run's."""
    from explorer import runner
    p = tmp_path / "s.toml"
    p.write_text(SMALL.replace("psi_resolved = true", "psi_resolved = false"))
    study = load(p)
    whole = tmp_path / "whole.h5"
    runner.run(runner.with_overrides(study, output=str(whole)), progress=False)
    monkeypatch.setattr(runner, "GPU_DESIGNS", 3)
    calls = []
    monkeypatch.setattr(runner, "get_backend", lambda *a: _gpu_standin(calls))
    room = S.Writer.ensure_room

    def full_at_3(self, k, last=None):
        if k == 3:
            raise S.NoSpace("no room for chunk 3")
        return room(self, k, last)
    monkeypatch.setattr(S.Writer, "ensure_room", full_at_3)
    out = tmp_path / "full.h5"
    with pytest.raises(S.NoSpace, match="chunk 3"):
        runner.run(runner.with_overrides(study, output=str(out)), progress=False)
    assert done_count(out) == 3
    monkeypatch.setattr(S.Writer, "ensure_room", room)
    runner.run(runner.with_overrides(study, output=str(out)), progress=False)
    assert_same(whole, out)
    calls.clear()
    monkeypatch.setattr(runner, "get_backend",
                        lambda *a: _gpu_standin(calls, lambda n: n == 2 and os.kill(os.getpid(), signal.SIGINT)))
    out = tmp_path / "stopped.h5"
    with pytest.raises(runner.Interrupted, match="2 of 8 chunks"):
        runner.run(runner.with_overrides(study, output=str(out)), progress=False)
    assert calls == [3, 3] and done_count(out) == 6
    runner.run(runner.with_overrides(study, output=str(out)), progress=False)
    assert_same(whole, out)


def load_text(tmp_path, text):
    p = tmp_path / "other.toml"
    p.write_text(text)
    return load(p)


def test_ctrl_c_ends_the_run_with_130_and_the_file_resumes(small, tmp_path, full):
    out = tmp_path / "o.h5"
    p = _popen("run", small, "-o", out, "--no-progress")
    _wait_done(out, 1, p)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    lines = [x for x in err.splitlines() if x.strip() and not x.startswith("swg: warning:")]
    assert lines[-1].startswith("swg: interrupted") and "resume" in lines[-1], err
    assert "Traceback" not in err and len(lines) <= 2     # the notice at the first Ctrl-C, the last line
    assert 1 <= done_count(out) < 8
    r = swg("run", small, "-o", out)
    assert r.returncode == 0 and r.stdout.startswith("resumed"), r.stderr
    assert_same(full, out)


def _limited(limit):
    import resource

    def pre():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return pre


def test_full_disk_is_one_line_and_keeps_what_was_written(small, tmp_path, full):
    """A file size limit (ulimit -f, as a full disk) reached mid-run: one line, exit 1, the chunks
    written kept and resumed to the uninterrupted run; an --overwrite that meets it keeps the old file."""
    out = tmp_path / "o.h5"
    empty = tmp_path / "empty.h5"
    S.create(str(empty), load_tiny(small), {})
    limit = empty.stat().st_size + (full.stat().st_size - empty.stat().st_size) // 2
    r = swg("run", small, "-o", out, "--no-progress", preexec_fn=_limited(limit))
    assert r.returncode == 1, r.stderr
    assert one_line(r.stderr) and "file size limit" in r.stderr and str(out) in r.stderr
    assert done_count(out) < 8
    r = swg("run", small, "-o", out)
    assert r.returncode == 0, r.stderr
    assert_same(full, out)
    before = out.read_bytes()
    r = swg("run", small, "-o", out, "--overwrite", preexec_fn=_limited(limit))
    assert r.returncode == 1 and one_line(r.stderr), r.stderr
    assert out.read_bytes() == before                  # the good file is kept
    r = swg("run", small, "-o", out, "--overwrite")    # the same command resumes the new run, then replaces
    assert r.returncode == 0, r.stderr
    assert_same(full, out)
    assert not os.path.exists(str(out) + ".overwrite")


def load_tiny(path):
    from explorer.study import load
    return load(path)


def test_overwrite_replaces_only_when_complete_and_only_swg_files(small, tmp_path, full, capsys):
    out = tmp_path / "o.h5"
    assert main(["run", str(small), "-o", str(out), "--no-progress"]) == 0
    # an interrupted overwrite (killed) keeps the old file; the same command finishes it
    before = out.read_bytes()
    p = _popen("run", small, "-o", out, "--overwrite", "--no-progress")
    side = str(out) + ".overwrite"
    _wait_done(side, 2, p)
    p.kill()
    p.wait()
    assert out.read_bytes() == before and 2 <= done_count(side) < 8
    capsys.readouterr()
    assert main(["run", str(small), "-o", str(out), "--overwrite", "--no-progress"]) == 0
    assert capsys.readouterr().out.startswith("resumed")
    assert_same(full, out)
    # the study file itself, and a file swg did not write, are never replaced
    text = small.read_text()
    for target in (small, tmp_path / "notes.txt"):
        if target != small:
            target.write_text("mine")
        keep = target.read_bytes()
        assert main(["run", str(small), "-o", str(target), "--overwrite"]) == 2
        err = capsys.readouterr().err
        assert one_line(err) and "output.path" in err
        assert target.read_bytes() == keep
    assert small.read_text() == text


def test_bad_outputs_are_one_line_exit_2(small, tmp_path, capsys):
    dangling = tmp_path / "link.h5"
    dangling.symlink_to(tmp_path / "nowhere" / "x.h5")
    cases = {tmp_path / "missing" / "x.h5": "does not exist",
             dangling: "symbolic link",
             tmp_path / ("a" * 300 + ".h5"): "file name",
             tmp_path: "folder",
             "/proc/swg-test.h5": "cannot create"}
    for out, words in cases.items():
        assert main(["run", str(small), "-o", str(out)]) == 2, out
        err = capsys.readouterr().err
        assert one_line(err) and "output.path" in err and words in err, (out, err)
    assert not (tmp_path / "missing").exists() and not (tmp_path / "nowhere").exists()
    # a study whose output.path is in a folder that does not exist: the folder is not created
    s = tmp_path / "s.toml"
    s.write_text(TINY.replace('path = "tiny.h5"', f'path = "{tmp_path}/none/x.h5"'))
    assert main(["run", str(s)]) == 2 and not (tmp_path / "none").exists()
    assert one_line(capsys.readouterr().err)


def test_attribute_of_the_wrong_type_is_one_line(small, tmp_path, capsys):
    out = tmp_path / "o.h5"
    assert main(["run", str(small), "-o", str(out), "--no-progress"]) == 0
    with h5py.File(out, "r+") as f:
        f.attrs["complete"] = "yes"
    capsys.readouterr()
    assert main(["run", str(small), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert one_line(err) and "complete" in err and "'yes'" in err


def test_summary_says_one_design_one_chunk(tmp_path, capsys):
    p = tmp_path / "one.toml"
    p.write_text(GOOD.replace("x_flex = {start = 0.0, stop = 0.6, num = 4}", "x_flex = {values = [0.2]}")
                 .replace("x_circ = {start = 0.4, stop = 1.0, num = 3}", "x_circ = {values = [0.6]}")
                 .replace("values = [0.19, 0.2]", "values = [0.2]"))
    assert main(["run", str(p), "-o", str(tmp_path / "one.h5"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert ": 1 design (1 computed now, 1 chunk) in" in out, out


# --------------------------------------------------------------------------- issue 18: tooth strength

def _iso_tip_lands(f):
    """ISO 21771 tip thickness s_a = d_a (s/d + inv α − inv α_a), s = m(π/2 + 2ξ tan α), cos α_a =
    d_b/d_a, over the store's grid [mm], from its attributes and axes alone: the flexspline tooth on
    its tip circle d_a = d + 2m(ξ_R + h_a*), and the circular spline's tooth as the circular pitch on
    its tip circle d_a = d + 2m(ξ_G − h_a*) less the space there (an internal gear's space is an
    external tooth: e_a by the same formula with ξ_G)."""
    a = f.attrs
    m, alpha = float(a["gear_module_mm"]), np.radians(float(a["gear_pressure_angle_deg"]))
    inv = lambda x: np.tan(x) - x
    xf = f["x_flex"][...][:, None, None] + 0 * f["x_circ"][...][None, :, None] + 0 * f["w0"][...]
    xc = 0 * f["x_flex"][...][:, None, None] + f["x_circ"][...][None, :, None] + 0 * f["w0"][...]

    def s_a(z, x, d_a):
        d = m * z
        s = m * (np.pi / 2 + 2 * x * np.tan(alpha))
        return d_a * (s / d + inv(alpha) - inv(np.arccos(d * np.cos(alpha) / d_a)))

    zr, zg = int(a["gear_z_flex"]), int(a["gear_z_circ"])
    da_r = m * zr + 2 * m * (xf + float(a["gear_ha_flex"]))
    da_g = m * zg + 2 * m * (xc - float(a["gear_ha_circ"]))
    return s_a(zr, xf, da_r), np.pi * da_g / zg - s_a(zg, xc, da_g)


def test_strength_datasets_are_the_kernels_and_iso(tmp_path_factory):
    """The strength datasets of a run equal kernels.strength.metrics on the same designs (the file's
    clearances as its input), and the tip lands equal ISO 21771's formula to 1e-9 mm; the backlash in
    arcmin is backlash / r_bR (r_bR = m Z_R cos α0 / 2) in arcmin; the strength inputs and limits are
    attributes."""
    from kernels import strength as KS
    from kernels.backends import get_backend
    from explorer.study import load
    from test_results import make_strength_store
    p = make_strength_store(tmp_path_factory)
    study = load(p.parent / "strength.toml")
    with h5py.File(p, "r") as f:
        got = {k: f[k][...] for k in f}
        iso_flex, iso_circ = _iso_tip_lands(f)
        attrs = dict(f.attrs)
        r_b = float(attrs["gear_module_mm"]) * int(attrs["gear_z_flex"]) / 2 * np.cos(
            np.radians(float(attrs["gear_pressure_angle_deg"])))
    n = study.n_designs
    flat = lambda k: got[k].reshape((n,) + got[k].shape[3:])
    want = KS.metrics(study.design(), {"backlash": flat("backlash") / 1000, "min_gap": flat("min_gap") / 1000},
                      get_backend("numpy"), study.options().engaged_thresholds, study.psi_samples,
                      study.rim_thickness_mm, study.youngs_modulus_gpa)
    for k in ("tip_land_flex", "tip_land_circ", "root_thickness_flex"):
        assert np.array_equal(flat(k), want[k]), k
    for k in ("backlash_arcmin", "rim_strain", "rim_stress"):
        np.testing.assert_allclose(flat(k), want[k], rtol=1e-12, atol=0, err_msg=k)
    np.testing.assert_allclose(flat("engaged_near_min"), want["engaged_near_min"], rtol=0, atol=1e-9)
    assert np.ptp(flat("rim_strain")) > 0 and flat("engaged_near_min").max() > 0
    np.testing.assert_allclose(got["tip_land_flex"], iso_flex, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got["tip_land_circ"], iso_circ, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got["backlash_arcmin"], got["backlash"] / 1000 / r_b * 180 * 60 / np.pi,
                               rtol=1e-12, atol=1e-12)
    assert attrs["strength_rim_thickness_mm"] == 0.5 and attrs["strength_youngs_modulus_gpa"] == 206.0
    assert attrs["constraints_min_tip_land_m"] == 0.8 and "constraints_max_rim_strain" not in attrs


def test_a_constraint_makes_infeasible_exactly_where_it_is_violated(tmp_path_factory):
    """``feasible`` = the clearance verdict (every minimum above its margin, here 0, read from the
    file's minima) AND the tip lands ≥ 0.8 m (ISO 21771, both teeth), which ``constraints_met`` holds;
    the grid has clearance-feasible designs on both sides of the limit."""
    from test_results import make_strength_store
    p = make_strength_store(tmp_path_factory)
    with h5py.File(p, "r") as f:
        iso_flex, iso_circ = _iso_tip_lands(f)
        m = float(f.attrs["gear_module_mm"])
        clear = (f["min_h_rg"][...] > 0) & (f["min_h_gr"][...] > 0) & (f["min_gap"][...] > 0)
        feasible, met = f["feasible"][...], f["constraints_met"][...]
        assert "constraints_met" in f["feasible"].attrs["long_name"]
        assert f["feasible"].attrs["constraints"] == "min_tip_land_m = 0.8"
    ok = (np.minimum(iso_flex, iso_circ) / m >= 0.8)
    assert (clear & ~ok).any() and (clear & ok).any() and (~clear).any()
    assert np.array_equal(met, ok.astype(np.int8))
    assert np.array_equal(feasible, (clear & ok).astype(np.int8))


def test_a_run_with_the_strength_datasets_resumes_to_the_same_file(tmp_path_factory, tmp_path, capsys):
    """The strength store left after its first chunk resumes (the same study) to the uninterrupted file,
    every dataset bit for bit."""
    from test_results import make_strength_store, make_unfinished
    p = make_strength_store(tmp_path_factory)
    u = make_unfinished(p, tmp_path / "u.h5", 2)
    with h5py.File(u, "r") as f:
        assert np.isnan(f["rim_strain"][...]).any() and (f["constraints_met"][...] == -1).any()
    capsys.readouterr()
    assert main(["run", str(p.parent / "strength.toml"), "-o", str(u), "--no-progress"]) == 0
    assert capsys.readouterr().out.startswith("resumed")
    (a, _), (b, _) = contents(p), contents(u)
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), k
