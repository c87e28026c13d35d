"""``swg run`` / ``swg info`` (explorer.runner, explorer.info): a real subprocess killed with SIGKILL
mid-run and resumed equals an uninterrupted run bit for bit; a changed study is refused on resume; a
complete file needs --overwrite; ``swg info`` reports axes, metrics, completion and provenance."""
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
    study.write_text(TINY.replace("margin_um = 1.0", "margin_um = 1.5"))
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
