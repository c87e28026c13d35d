"""``swg run`` on a Dask cluster (explorer.cluster): a LocalCluster of two processes writes the same file
as a single-process run, bit for bit; a worker killed mid-run has its chunks rerun and the file is
still complete and identical; a partial file is resumed on the cluster; an unreachable scheduler and
bad option values are one line on stderr, exit 2; plain ``swg run`` never imports Dask."""
from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time

import h5py
import pytest

distributed = pytest.importorskip("distributed")

from explorer import store as S                                    # noqa: E402
from explorer.cli import main                                       # noqa: E402
from test_runner import ROOT, TINY, assert_same, done_count        # noqa: E402

CLUSTER_ATTRS = ("cluster_scheduler", "cluster_workers", "cluster_chunks")
N_CHUNKS = 8            # TINY: 24 designs in chunks of 3 (about 0.6 s each with the NumPy reference)


def swg(*args, timeout=180):
    return subprocess.run([sys.executable, "-m", "explorer.cli", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def strip_cluster_attrs(path):
    """A copy of the file's cluster attributes, removed from the file (for assert_same)."""
    with h5py.File(path, "r+") as f:
        out = {k: f.attrs[k] for k in CLUSTER_ATTRS if k in f.attrs}
        for k in out:
            del f.attrs[k]
    return out


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    p = tmp_path_factory.mktemp("cluster") / "tiny.toml"
    p.write_text(TINY)
    return p


@pytest.fixture(scope="module")
def serial(study):
    """The single-process run of the study (the reference every cluster run must equal)."""
    out = study.with_name("serial.h5")
    assert main(["run", str(study), "-o", str(out), "--no-progress"]) == 0
    return out


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of two worker processes in this process (its scheduler serves --scheduler)."""
    lc = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=logging.ERROR)
    client = distributed.Client(lc)
    try:
        yield lc, client
    finally:
        client.close()
        lc.close()


def test_local_cluster_equals_single_process(study, serial, tmp_path):
    out = tmp_path / "lc.h5"
    r = swg("run", study, "-o", out, "--local-cluster", "2")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("wrote") and "24 designs" in r.stdout and "2 workers" in r.stdout
    workers = [line for line in r.stdout.splitlines() if line.startswith("  worker ")]
    assert len(workers) == 2, r.stdout                            # which worker did what
    assert sum(int(line.split(": ")[1].split(" chunks")[0]) for line in workers) == N_CHUNKS
    attrs = strip_cluster_attrs(out)
    assert attrs["cluster_workers"] == 2 and "LocalCluster" in str(attrs["cluster_scheduler"])
    assert sum(json.loads(attrs["cluster_chunks"]).values()) == N_CHUNKS
    assert_same(serial, out)


def test_killed_worker_chunks_are_rerun(study, serial, cluster, tmp_path):
    lc, client = cluster
    pids = client.run(os.getpid)                                  # worker address → process id
    out = tmp_path / "killed.h5"
    p = subprocess.Popen([sys.executable, "-m", "explorer.cli", "run", str(study), "-o", str(out),
                          "--scheduler", lc.scheduler_address], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    victim = None
    t0 = time.time()
    while victim is None and p.poll() is None and time.time() - t0 < 120:
        if done_count(out) >= 1:                                  # a first result is written ...
            busy = {a: keys for a, keys in client.processing().items() if keys and a in pids}
            if busy:                                              # ... and a worker has chunks
                victim = sorted(busy)[0]
                os.kill(pids[victim], signal.SIGKILL)
                break
        time.sleep(0.02)
    stdout, stderr = p.communicate(timeout=180)
    assert victim is not None, f"the run ended before a worker could be killed: {stdout} {stderr}"
    assert p.returncode == 0, stderr
    assert done_count(out) == N_CHUNKS
    with h5py.File(out, "r") as f:
        assert int(f.attrs["complete"]) == 1
    strip_cluster_attrs(out)
    assert_same(serial, out)


def test_partial_file_resumed_on_cluster(study, serial, cluster, tmp_path, capsys):
    lc, _ = cluster
    out = tmp_path / "partial.h5"
    out.write_bytes(serial.read_bytes())
    redo = [1, 4, 5, 7]
    with h5py.File(out, "r+") as f:                               # chunks not done hold garbage
        for k in redo:
            f["done"][k] = 0
            a, b = 3 * k, 3 * k + 3
            for name in ("min_gap", "h_rg"):
                flat = f[name][...].reshape((24,) + f[name].shape[3:])
                flat[a:b] = -1.0
                f[name][...] = flat.reshape(f[name].shape)
        f.attrs["complete"] = 0
    assert main(["run", str(study), "-o", str(out), "--scheduler", lc.scheduler_address, "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("resumed") and f"{len(redo) * 3} computed now, {len(redo)} chunks" in text
    strip_cluster_attrs(out)
    assert_same(serial, out)


def test_backend_the_workers_cannot_run_is_one_line(study, cluster, tmp_path, capsys):
    lc, _ = cluster
    out = tmp_path / "x.h5"
    assert main(["run", str(study), "-o", str(out), "--scheduler", lc.scheduler_address,
                 "--precision", "float32"]) == 2          # the NumPy reference is float64 only
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("swg: error: evaluation.backend: worker ") \
        and "float64 only" in err, err
    assert not out.exists()


def test_failing_task_is_one_error(cluster):
    import math
    from explorer import cluster as C
    lc, _ = cluster
    with C.Pool(scheduler=lc.scheduler_address) as pool:
        got = sorted(item for item, done in pool.imap_unordered(math.sqrt, [4.0, 9.0], retries=0))
        assert got == [4.0, 9.0]
        with pytest.raises(C.TaskError, match="task -1.0 failed on the cluster: ValueError"):
            list(pool.imap_unordered(math.sqrt, [1.0, -1.0], retries=1))


def test_unreachable_scheduler_is_one_line(study, tmp_path):
    import socket
    with socket.socket() as s:                                    # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.time()
    r = swg("run", study, "-o", tmp_path / "x.h5", "--scheduler", f"tcp://127.0.0.1:{port}")
    elapsed = time.time() - t0
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.startswith(f"swg: error: --scheduler: cannot reach tcp://127.0.0.1:{port}"), r.stderr
    assert elapsed < 60                                           # seconds, not the default 30 s retries
    assert not (tmp_path / "x.h5").exists()


def test_ctrl_c_of_a_local_cluster_run_ends_it_in_one_line_and_it_resumes(study, serial, tmp_path):
    """Ctrl-C in a terminal reaches the whole process group: the workers (started ignoring SIGINT)
    carry on with their chunks, swg stops between chunks with exit 130 and one line, the file
    resumes to the single-process result."""
    import signal
    out = tmp_path / "c.h5"
    p = subprocess.Popen([sys.executable, "-m", "explorer.cli", "run", str(study), "-o", str(out),
                          "--local-cluster", "2", "--no-progress"], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    t0 = time.time()
    while done_count(out) < 1 and p.poll() is None and time.time() - t0 < 120:
        time.sleep(0.02)
    assert p.poll() is None, "the run ended before Ctrl-C"
    os.killpg(p.pid, signal.SIGINT)
    try:
        _, err = p.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        raise AssertionError("the run went on after Ctrl-C")
    assert p.returncode == 130, err
    lines = [x for x in err.splitlines() if x.strip() and not x.startswith("swg: warning:")]
    assert "Traceback" not in err and len(lines) <= 2, err
    assert lines[-1].startswith("swg: interrupted"), err
    r = swg("run", study, "-o", out, "--no-progress")
    assert r.returncode == 0 and r.stdout.startswith("resumed"), r.stderr
    strip_cluster_attrs(out)
    assert_same(serial, out)


def test_local_cluster_beside_another_dask_is_silent(study, tmp_path):
    """Port 8787 taken (another Dask's HTTP server, the README's `dask scheduler`): --local-cluster
    runs with nothing on stderr (distributed's four-line "Port 8787 is already in use" warning gone)."""
    import socket
    with socket.socket() as s:
        try:
            s.bind(("0.0.0.0", 8787))
        except OSError:
            pass                                                  # already taken: the case itself
        else:
            s.listen()
        r = swg("run", study, "-o", tmp_path / "x.h5", "--local-cluster", "1", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert r.stderr == "", r.stderr


@pytest.mark.parametrize("argv, option", [
    (["--local-cluster", "0"], "--local-cluster"),
    (["--local-cluster", "-3"], "--local-cluster"),
    (["--local-cluster", "two"], "--local-cluster"),
    (["--scheduler", "localhost"], "--scheduler"),
    (["--scheduler", "tcp://localhost"], "--scheduler"),
    (["--scheduler", "tcp://localhost:99999"], "--scheduler"),
    (["--scheduler", "http://localhost:8786"], "--scheduler"),
    (["--scheduler", "tcp://127.0.0.1:8786", "--local-cluster", "2"], "--local-cluster"),
])
def test_bad_cluster_options_are_one_line(study, tmp_path, capsys, argv, option):
    t0 = time.time()
    assert main(["run", str(study), "-o", str(tmp_path / "x.h5"), *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("swg: error:") and option in err, err
    assert time.time() - t0 < 5                                   # refused before any connection
    assert not (tmp_path / "x.h5").exists()


def test_plain_run_does_not_import_dask(study, tmp_path):
    out = tmp_path / "one.h5"
    code = ("import sys; from explorer.cli import main; "
            f"rc = main(['run', {str(study)!r}, '-o', {str(out)!r}, '--no-progress']); "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')]; "
            "print(rc, bad); sys.exit(rc or bool(bad))")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stdout + r.stderr
    with S.open_read(out) as f:
        assert not any(k in f.attrs for k in CLUSTER_ATTRS)


def test_local_cluster_beyond_the_cpus_warns_and_far_beyond_is_refused(monkeypatch, capsys, tmp_path):
    """--local-cluster N: more workers than CPUs get a one-line warning when they start; more than
    MAX_LOCAL_WORKERS_PER_CPU per CPU are refused before anything starts (exit 2, one line)."""
    from explorer import cluster as C
    limit = C.MAX_LOCAL_WORKERS_PER_CPU * C.cpus()
    with pytest.raises(C.ClusterError, match="--local-cluster"):
        C.Pool(local_workers=limit + 1)
    p = tmp_path / "s.toml"
    p.write_text(TINY)
    assert main(["run", str(p), "-o", str(tmp_path / "x.h5"), "--local-cluster", str(limit + 1)]) == 2
    err = [x for x in capsys.readouterr().err.splitlines() if not x.startswith("swg: warning:")]  # the study's
    assert len(err) == 1 and "--local-cluster" in err[0] and not (tmp_path / "x.h5").exists()

    def no_cluster(*a, **kw):
        raise RuntimeError("not started in this test")
    monkeypatch.setattr(C, "LocalCluster", no_cluster)
    monkeypatch.setattr(C, "cpus", lambda: 1)
    with pytest.raises(RuntimeError, match="not started"):
        with C.Pool(local_workers=2):
            pass
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("swg: warning: --local-cluster: 2 workers on 1 CPU")
