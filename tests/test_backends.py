"""The backend interface: choice, errors, caches, and that every backend gives the reference's
answers for one design through `swg check`."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from explorer.cli import main
from kernels import model as M
from kernels import reference as R
from kernels.backends import BackendError, cache_dir, get_backend

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DESIGN = ["check", "--z-flex", "200", "--module", "0.2", "--x-flex", "0.3", "--x-circ", "0.7",
          "--w0", "0.2", "--psi-samples", "181", "--json"]


def _available(spec, precision="float64"):
    try:
        get_backend(spec, precision)
        return True
    except BackendError:
        return False


def test_importing_the_packages_imports_no_kernel_framework():
    code = ("import sys, kernels, kernels.backends, kernels.reference, explorer.cli; "
            "print(any(m in sys.modules for m in ('warp', 'pyopencl')))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("spec, precision, words", [
    ("numpy", "float32", ["numpy", "float64"]),
    ("nope", "float64", ["unknown backend"]),
    ("warp:cuda:7", "float64", ["warp", "cuda:7"]),
    ("opencl:9:9", "float64", ["opencl"]),
    ("numpy", "float16", ["precision"]),
])
def test_a_backend_that_cannot_run_is_one_line(spec, precision, words):
    with pytest.raises(BackendError) as e:
        get_backend(spec, precision)
    msg = str(e.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_cache_dir_falls_back_when_home_is_not_writable(monkeypatch):
    monkeypatch.delenv("SWG_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", "/dev/null/not-a-dir")
    path = cache_dir()
    assert not path.startswith("/dev/null") and os.access(path, os.W_OK)


def test_auto_gives_a_working_backend():
    be = get_backend("auto", "float64")
    assert be.name in ("warp", "opencl", "numpy")


@pytest.mark.parametrize("spec", ["warp:cpu", "opencl"])
@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_swg_check_agrees_across_backends(capsys, spec, precision):
    if not _available(spec, precision):
        pytest.skip(f"{spec} {precision} not available here")
    assert main(DESIGN) == 0
    ref = json.loads(capsys.readouterr().out)
    assert main(DESIGN + ["--backend", spec, "--precision", precision]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["backend"] == spec.split(":")[0] and got["precision"] == precision
    tol = 1e-6 if precision == "float64" else 0.03      # µm
    for k in ("min_h_rg_um", "min_h_gr_um", "min_gap_um", "backlash_um", "radial_major_tip_um",
              "radial_minor_tip_um"):
        assert abs(got[k] - ref[k]) <= tol, (k, got[k], ref[k])
    for k in ("psi_h_rg_deg", "psi_h_gr_deg", "psi_gap_deg"):
        assert abs(got[k] - ref[k]) <= 0.01, k
    assert got["feasible"] == ref["feasible"]
    assert abs(got["engaged_teeth"] - ref["engaged_teeth"]) < 0.01


def test_auto_times_whole_evaluations_and_remeasures_another_probes_choice(tmp_path, monkeypatch):
    """auto's CPU choice (registry._cpu_choice) times backend.evaluate, not the sweep: stand-ins
    whose sweeps rank one way and evaluations the other give the evaluation's winner; a choice
    remembered by another probe (the sweep's, before 2026-12-23) is measured again, and this
    probe's remembered choice is used without measuring."""
    import json
    import time as _time
    from kernels.backends import registry

    class Stand:
        def __init__(self, sweep_s, evaluate_s):
            self.sweep_s, self.evaluate_s = sweep_s, evaluate_s

        def sweep(self, design, psi):
            _time.sleep(self.sweep_s)

        def evaluate(self, design, opts=None):
            assert M.batch_size(design) == 512 and opts.psi_samples == 181
            _time.sleep(self.evaluate_s)
    made = []

    def stand_in(spec, precision):
        made.append(spec)
        return {"opencl": Stand(0.0, 0.06), "warp:cpu": Stand(0.06, 0.01)}[spec]
    monkeypatch.setattr(registry, "cache_dir", lambda: str(tmp_path))
    monkeypatch.setattr(registry, "get_backend", stand_in)
    path = tmp_path / "auto-backend.json"
    path.write_text(json.dumps({"cpu_backend": "opencl", "seconds": {"opencl": 0.03, "warp:cpu": 0.04}}))
    assert registry._cpu_choice() == "warp:cpu" and made == ["opencl", "warp:cpu"]
    saved = json.loads(path.read_text())
    assert saved["probe"] == registry.CPU_PROBE and saved["seconds"]["warp:cpu"] < saved["seconds"]["opencl"]
    made.clear()
    assert registry._cpu_choice() == "warp:cpu" and made == []


@pytest.mark.parametrize("spec", ["warp:cpu", "opencl"])
def test_a_cpu_device_is_no_gpu(spec):
    """Backend.gpu (what swg mc sizes its batches by) is False on the CPU devices here."""
    from kernels.backends import BackendError, get_backend
    try:
        be = get_backend(spec, "float32")
    except BackendError as e:
        pytest.skip(str(e))
    assert be.gpu is False, be.describe()


def test_swg_check_bad_backend_exit_2_one_line(capsys):
    assert main(DESIGN + ["--backend", "numpy", "--precision", "float32"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--backend" in err


def test_backend_evaluate_equals_reference_on_a_batch():
    spec = "warp:cpu" if _available("warp:cpu") else "opencl"
    if not _available(spec):
        pytest.skip("no kernel backend here")
    d = M.Design(z_flex=120, z_circ=122, module=0.5, x_flex=np.array([0.0, 0.5, 1.0]),
                 x_circ=np.array([0.6, 0.9, -0.2]), w0=0.5)
    opts = R.Options(psi_samples=181)
    got = get_backend(spec).evaluate(d, opts)
    ref = R.evaluate(d, opts)
    for k in ref:   # values to 1e-9 mm; ψ to 1e-6 rad (the refinement's bracket)
        tol = 1e-6 if k.startswith("psi_") else 1e-9
        np.testing.assert_allclose(np.asarray(got[k], float), np.asarray(ref[k], float), rtol=0, atol=tol,
                                   err_msg=k)


@pytest.mark.parametrize("block_designs", [None, 1])
def test_warp_cpu_blocks_on_threads_equal_one_launch(block_designs, monkeypatch):
    """On Warp's CPU device the backend hands blocks of designs to one thread per core (at least one
    block per core, of at least CPU_BLOCK_DESIGNS designs, at most CPU_BLOCKS_PER_THREAD per core:
    here 2, and with CPU_BLOCK_DESIGNS = 1 as many as allowed; one per core for sweeps and
    evaluations at fixed ψ); every value equals the single launch's, bit for bit."""
    if not _available("warp:cpu"):
        pytest.skip("warp not available")
    from kernels import warp_kernels as W
    from kernels.backends import warp as WB
    if block_designs is not None:
        monkeypatch.setattr(WB, "CPU_BLOCK_DESIGNS", block_designs)
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=np.linspace(0.0, 1.2, 40),
                 x_circ=np.linspace(1.0, 0.2, 40), w0=0.2)
    opts = R.Options(psi_samples=121)
    be = get_backend("warp:cpu", "float64")
    blocks = []
    real = WB.even_blocks
    monkeypatch.setattr(WB, "even_blocks", lambda n, parts: blocks.append(real(n, parts)) or blocks[-1])
    one = W.evaluate(d, opts, device="cpu", precision="float64")
    split = be.evaluate(d, opts)
    threads = be._threads(40)
    if threads > 1:
        want = min(WB.CPU_BLOCKS_PER_THREAD * threads, max(threads, 40 // WB.CPU_BLOCK_DESIGNS))
        assert len(blocks[-1]) == want, (len(blocks[-1]), want)
    for k in one:
        np.testing.assert_array_equal(split[k], one[k], err_msg=k)
    np.testing.assert_array_equal(be.sweep_minima(d, 121), W.sweep_minima(d, 121, precision="float64"))
    psi = np.linspace(-1.0, 1.0, 7)
    for a, b in zip(be.sweep(d, psi), W.sweep(d, psi, precision="float64")):
        np.testing.assert_array_equal(a, b)
    # where every design costs alike (a sweep, its ψ shared or a row per design; an evaluation at
    # fixed ψ only): a block a core
    rows = np.random.default_rng(3).uniform(-1.0, 1.0, (40, 5))
    for a, b in zip(be.sweep(d, rows), W.sweep(d, rows, precision="float64")):
        np.testing.assert_array_equal(a, b)
    if threads > 1:
        assert len(blocks[-1]) == threads
    from dataclasses import replace
    fixed = replace(opts, minima=False)
    one = W.evaluate(d, fixed, device="cpu", precision="float64")
    split = be.evaluate(d, fixed)
    if threads > 1:
        assert len(blocks[-1]) == threads
    for k in one:
        np.testing.assert_array_equal(split[k], one[k], err_msg=k)


# ------------------------------------------------------------------ every backend against the polygons

HELD_OUT = None


def _held_out():
    """Seeded random designs that no other test uses, with their brute-force (dense polygon)
    minima: min h_RG and min h_GR from a 721-ψ sweep of the corners then a bounded minimisation
    of the brute-force function around the best sample, min gap as the brute force at a ψ."""
    global HELD_OUT
    if HELD_OUT is None:
        from scipy.optimize import minimize_scalar
        import polygon_reference as P
        from designs import random_designs
        import math
        out = []
        for des, d in random_designs(90210, 6):
            brute = P.Brute(des)
            grid = np.linspace(-math.pi / 2, math.pi / 2, 721)
            mins = {}
            for name, f in (("h_rg", brute.h_rg), ("h_gr", brute.h_gr)):
                vals = np.array([f(p) for p in grid])
                i = int(np.argmin(vals))
                opt = minimize_scalar(f, bounds=(grid[max(i - 1, 0)], grid[min(i + 1, 720)]),
                                      method="bounded", options={"xatol": 1e-9})
                mins[name] = min(opt.fun, vals[i])
            out.append((des, d, brute, mins))
        HELD_OUT = out
    return HELD_OUT


BACKENDS = [("numpy", "float64"), ("warp:cpu", "float64"), ("warp:cpu", "float32"),
            ("opencl", "float64"), ("opencl", "float32")]


@pytest.mark.parametrize("spec, precision", BACKENDS)
def test_every_backend_agrees_with_the_polygons(spec, precision):
    """On designs held back from every other test, each backend and precision against an
    independent dense-polygon computation: min h_RG and min h_GR against the brute force's own
    minimisation, min gap against the brute force at the ψ the backend reports (and no lower
    than the brute force's corners allow). 0.01 µm in float64, 0.05 µm in float32 (the issue's
    bound for float32 against polygons), or 0.1 % where the bodies overlap by more than 10 µm (the
    polygons' vertices then stand for the deepest point of a curve)."""
    if not _available(spec, precision):
        pytest.skip(f"{spec} {precision} not available here")
    be = get_backend(spec, precision)
    cases = _held_out()
    batch = M.stack_designs([d for _, d, _, _ in cases])
    res = be.evaluate(batch, R.Options(psi_samples=721))
    assert 0 < int(np.sum(res["min_gap"] < -0.01)) < len(cases)   # deep overlaps and clear designs
    tol = (0.01 if precision == "float64" else 0.05) / 1000.0
    agree = lambda v, b: abs(v - b) <= max(tol, 1e-3 * abs(b) if b < -0.01 else 0.0)
    for i, (des, d, brute, mins) in enumerate(cases):
        for name in ("h_rg", "h_gr"):
            got = float(res[f"min_{name}"][i])
            assert agree(got, mins[name]), (i, name, got * 1000, mins[name] * 1000)
        g = float(res["min_gap"][i])
        assert agree(g, brute.gap(float(res["psi_gap"][i]))), (i, "gap", g * 1000)
        assert g <= min(mins["h_rg"], mins["h_gr"]) + tol


CASE_C = ["check", "--z-flex", "200", "--module", "0.2", "--x-flex", "1.0", "--x-circ", "-0.3",
          "--w0", "0.2", "--psi-samples", "61", "--json"]


@pytest.mark.parametrize("spec, precision", [("numpy", "float64"), ("warp:cpu", "float64"),
                                             ("warp:cpu", "float32"), ("opencl", "float64"),
                                             ("opencl", "float32")])
def test_case_c_backlash_is_from_the_flanks_only(capsys, spec, precision):
    """Issue 15 item 8: `swg check` of the article's case C gives the flank backlash
    2 m (ξ_G − ξ_R) sin α0 = −177.85 µm (MODEL.md §3) on every backend, not twice the tip depth."""
    if not _available(spec, precision):
        pytest.skip(f"{spec} {precision} not available here")
    assert main(CASE_C + ["--backend", spec, "--precision", precision]) == 0
    got = json.loads(capsys.readouterr().out)
    hand = 2 * 0.2 * (-0.3 - 1.0) * np.sin(np.radians(20.0)) * 1000.0
    assert abs(got["backlash_um"] - hand) <= 0.01, got["backlash_um"]
