"""Every documented path runs: every file under ``studies/`` (scaled down) and every command the README
and the Makefile's ``demo`` target show, on small inputs.

The commands are extracted from README.md and the Makefile, never copied here by hand, so a command
added to the README is run by this file the day it is added. Each runs through ``explorer.cli.main`` in
a fresh folder holding a scaled-down copy of ``studies/`` (:func:`scale_study`: at most 5 values per
grid axis, 91 ψ samples, chunks of 32 designs, 8 Monte Carlo samples and 2 Sobol' base samples; every
other setting as shipped), after the commands that make the files it reads. A command passes when it
exits 0 and every number it prints is finite.

The studies run on the NumPy reference and on Warp's CPU device, and the two maps must agree within
the float32 bound the kernels state (0.05 µm here), feasibility included where the min gap is not
within that bound of 0: the same test on the reference and the kernel.
"""
from __future__ import annotations

import math
import os
import re
import shlex
import shutil
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest
import tomli_w

from explorer.cli import main

ROOT = Path(__file__).resolve().parents[1]
STUDIES = sorted((ROOT / "studies").glob("*.toml"))
PSI_SAMPLES = 91
MC_PSI_SAMPLES = 31
MAX_AXIS = 5
CHUNK = 32


# --------------------------------------------------------------------------- scaling a study down

def scale_study(data: dict, backend: str | None = None) -> dict:
    """A copy of a parsed study file with the same settings on a small problem (see module doc)."""
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for name, ax in dict(d.get("grid", {})).items():
        ax = dict(ax)
        if "values" in ax:
            ax["values"] = ax["values"][:MAX_AXIS]
        elif ax.get("num", 1) > MAX_AXIS:
            ax["num"] = MAX_AXIS
        d["grid"][name] = ax
    psi = PSI_SAMPLES if "montecarlo" not in d else MC_PSI_SAMPLES     # every tooth of a turn per MC sample
    d.setdefault("psi", {})["samples"] = min(d.get("psi", {}).get("samples", 721), psi)
    ev = d.setdefault("evaluation", {})
    ev["chunk_designs"] = min(ev.get("chunk_designs", 256), CHUNK)
    if backend is not None:
        ev["backend"] = backend
        if backend == "numpy":                   # the reference is float64 only
            ev["precision"] = "float64"
    if "montecarlo" in d:
        mc = d["montecarlo"] = dict(d["montecarlo"])
        mc["samples"] = min(mc.get("samples", 1000), 8)
        mc["max_samples"] = min(mc.get("max_samples", 100000), 16)
        mc["batch"] = min(mc.get("batch", 64), 4)
        mc["sensitivity_samples"] = 2
    return d


def scaled_copy(dest: Path, backend: str | None = None) -> Path:
    """``dest/studies/``: every shipped study scaled down (their outputs relative to it, as shipped)."""
    out = dest / "studies"
    out.mkdir(parents=True)
    for src in STUDIES:
        data = tomllib.loads(src.read_text(encoding="utf-8"))
        (out / src.name).write_text(tomli_w.dumps(scale_study(data, backend)), encoding="utf-8")
    return out


# --------------------------------------------------------------------------- the documented commands

def _sh_blocks(text: str):
    """The bodies of the ```sh fenced blocks of a Markdown text (transcripts are ```text blocks)."""
    for m in re.finditer(r"^[ \t]*```(\w*)\n(.*?)^[ \t]*```", text, re.S | re.M):
        if m.group(1) in ("sh", "bash"):
            yield m.group(2)


def _logical_lines(block: str):
    """Lines of a shell block with backslash continuations joined and comments dropped."""
    buf = ""
    for line in block.splitlines():
        if line.rstrip().endswith("\\"):
            buf += line.rstrip()[:-1] + " "
            continue
        yield buf + line
        buf = ""


def readme_commands() -> list[str]:
    """Every ``swg …`` command of the README's shell blocks, as typed (comments dropped)."""
    cmds = []
    for block in _sh_blocks((ROOT / "README.md").read_text(encoding="utf-8")):
        for line in _logical_lines(block):
            s = line.strip()
            if s.startswith("swg "):
                cmds.append(shlex.join(shlex.split(s, comments=True)))
    return cmds


def readme_transcripts() -> list[tuple[str, str]]:
    """(command, what the README shows it printing) of every ``$ swg …`` line in a ```text block."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    out = []
    for m in re.finditer(r"^([ \t]*)```text\n(.*?)^[ \t]*```", text, re.S | re.M):
        indent, body = len(m.group(1)), m.group(2)
        lines = [ln[indent:] for ln in body.splitlines()]
        for i, ln in enumerate(lines):
            if ln.startswith("$ swg "):
                shown = []
                for nxt in lines[i + 1:]:
                    if nxt.startswith("$ "):
                        break
                    shown.append(nxt)
                out.append((ln[2:], "\n".join(shown).rstrip("\n")))
    return out


def makefile_demo() -> list[str]:
    """The ``swg`` commands of the Makefile's ``demo`` target."""
    lines, on = [], False
    for line in _logical_lines((ROOT / "Makefile").read_text(encoding="utf-8")):
        if re.match(r"^demo\s*:", line):
            on = True
            continue
        if on and not line.startswith("\t"):
            break
        if on:
            s = line.strip().replace("$(VENV)/bin/", "")
            if s.startswith("swg "):
                cmds_words = shlex.split(s, comments=True)
                lines.append(shlex.join(cmds_words))
    return lines


# what a command reads → the command that makes it (each made in the command's own folder first)
PRODUCERS = {
    "studies/quickstart.h5": "swg run studies/quickstart.toml",
    "studies/tolerance-mc-mc.h5": "swg mc studies/tolerance-mc.toml",
}
PLACEHOLDERS = ("HOST",)                      # commands about a cluster of machines the test has not
STUDY_PLACEHOLDER = "study.toml"              # "a study of yours": the quickstart stands in


def _runnable(cmd: str) -> bool:
    return not any(p in cmd for p in PLACEHOLDERS)


def _finite_numbers(text: str) -> bool:
    return not re.search(r"\b(nan|NaN|inf|Infinity)\b", text)


def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


_MADE: dict = {}        # file a command reads → a copy made once by its producer (in a folder of its own)


def _made(needed: str, producer: str, capsys, tmp_factory) -> Path:
    if needed not in _MADE:
        home = tmp_factory.mktemp("made")
        scaled_copy(home)
        cwd = os.getcwd()
        os.chdir(home)
        try:
            rc, out, err = _run(shlex.split(producer)[1:] + ["--no-progress"], capsys)
        finally:
            os.chdir(cwd)
        assert rc == 0, f"{producer}: {err}"
        _MADE[needed] = home / needed
    return _MADE[needed]


def _prepare(cmd: str, folder: Path, capsys, tmp_factory) -> list[str]:
    """The argv of ``cmd`` in ``folder`` after making the files it reads (each made once, then copied)."""
    words = shlex.split(cmd)[1:]
    words = ["studies/quickstart.toml" if w == STUDY_PLACEHOLDER else w for w in words]
    for needed, producer in PRODUCERS.items():
        if needed in words and producer != cmd and not (folder / needed).exists():
            shutil.copy(_made(needed, producer, capsys, tmp_factory), folder / needed)
    # scaled inputs: the design solver and its figure run on fewer ψ samples (the README's numbers are
    # those of the default 721; tests/test_design.py checks the solver at full size)
    if (words[:1] == ["design"] or words[:2] == ["plot", "design"]) and "--psi-samples" not in words:
        words += ["--psi-samples", "181"]
    return words


DOCUMENTED = [c for c in dict.fromkeys(readme_commands() + makefile_demo())]


def test_the_readme_documents_commands():
    """The extraction found the README's commands (else the test below would run nothing)."""
    assert len(readme_commands()) >= 10
    assert any(c.startswith("swg check") for c in readme_commands())
    assert makefile_demo() and makefile_demo()[0].startswith("swg run")


@pytest.mark.parametrize("cmd", [c for c in DOCUMENTED if _runnable(c)], ids=lambda c: c[:70])
def test_documented_command_runs(cmd, tmp_path, tmp_path_factory, capsys, monkeypatch):
    scaled_copy(tmp_path)
    monkeypatch.chdir(tmp_path)
    words = _prepare(cmd, tmp_path, capsys, tmp_path_factory)
    rc, out, err = _run(words, capsys)
    assert rc == 0, f"{cmd}\n{err}"
    assert "Traceback" not in err and "internal error" not in err
    assert _finite_numbers(out), out


@pytest.mark.parametrize("cmd,shown", readme_transcripts(), ids=lambda c: c[:70])
def test_readme_transcript(cmd, shown, tmp_path, tmp_path_factory, capsys, monkeypatch):
    """A ``$ swg …`` transcript of the README: the command runs (scaled inputs, as above) with the exit
    code it shows (2 for a shown error); a ``swg check`` transcript, which reads no file and shows no
    time, is exactly what the command prints today at full size."""
    if cmd.startswith("swg check"):
        rc, out, err = _run(shlex.split(cmd)[1:], capsys)
        assert (out + err).rstrip("\n") == shown, f"the README's transcript of {cmd!r} is stale"
        assert rc == (2 if shown.startswith("swg: error") else 0)
        return
    scaled_copy(tmp_path)
    monkeypatch.chdir(tmp_path)
    rc, out, err = _run(_prepare(cmd, tmp_path, capsys, tmp_path_factory), capsys)
    assert rc == (2 if shown.startswith("swg: error") else 0), err
    assert (out + err).split()[:1] == shown.split()[:1]


def test_the_readme_has_transcripts():
    assert sum(c.startswith("swg check") for c, _ in readme_transcripts()) >= 2


# --------------------------------------------------------------------------- every study, two backends

def _backend_available(spec: str) -> bool:
    from kernels.backends import BackendError, get_backend
    try:
        get_backend(spec, "float32")
        return True
    except BackendError:
        return False


BACKENDS = ["numpy", pytest.param("warp:cpu", marks=pytest.mark.skipif(
    not _backend_available("warp:cpu"), reason="Warp CPU device not available"))]


@pytest.fixture(scope="module")
def study_runs(tmp_path_factory):
    """Output folders of the scaled studies per backend, filled by test_study_runs."""
    return {}


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("study", [p.name for p in STUDIES])
def test_study_runs(study, backend, tmp_path, capsys, monkeypatch, study_runs):
    folder = scaled_copy(tmp_path, backend)
    monkeypatch.chdir(tmp_path)
    path = folder / study
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    if "grid" in data or "montecarlo" not in data:
        rc, out, err = _run(["run", str(path), "--no-progress"], capsys)
        assert rc == 0, err
        assert _finite_numbers(out)
        from explorer.study import load
        h5 = load(str(path)).output_path
        rc, out, err = _run(["info", h5], capsys)
        assert rc == 0, err
        with h5py.File(h5, "r") as f:
            assert int(f.attrs["complete"]) == 1
            res = {k: f[k][...] for k in ("min_gap", "min_h_rg", "min_h_gr", "backlash", "feasible")}
        assert np.all(res["feasible"] >= 0)
        for k in ("min_gap", "min_h_rg", "min_h_gr", "backlash"):
            assert np.all(np.isfinite(res[k])), k
        study_runs[(study, backend)] = res
    if "montecarlo" in data:
        out_mc = tmp_path / "mc.h5"
        rc, out, err = _run(["mc", str(path), "-o", str(out_mc), "--no-progress"], capsys)
        assert rc == 0, err
        assert _finite_numbers(out), out
        rc, out, err = _run(["plot", "mc", str(out_mc), "-o", str(tmp_path / "mc.png")], capsys)
        assert rc == 0, err
        assert (tmp_path / "mc.png").stat().st_size > 0


@pytest.mark.parametrize("study", [p.name for p in STUDIES])
def test_study_backends_agree(study, study_runs):
    """The Warp CPU map of each scaled study equals the NumPy reference's within the float32 bound."""
    ref, kern = study_runs.get((study, "numpy")), study_runs.get((study, "warp:cpu"))
    if ref is None or kern is None:
        pytest.skip("needs both runs of test_study_runs (a grid study, Warp CPU present)")
    for k in ("min_gap", "min_h_rg", "min_h_gr", "backlash"):
        np.testing.assert_allclose(kern[k], ref[k], atol=0.05, rtol=0, err_msg=k)
    decided = np.abs(ref["min_gap"]) > 0.05
    assert np.array_equal(kern["feasible"][decided], ref["feasible"][decided])
