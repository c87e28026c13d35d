"""explorer/montecarlo.py and ``swg mc`` / ``swg plot mc``.

Checked against: the nominal evaluation (zero tolerances), an analytic probability (one normal
tolerance with a locally linear effect: P = Φ(−g0 / (|k| σ)) with the slope k from a central finite
difference of the reference), the closed-form Wilson interval, another backend with the same seed,
an input with no effect at all (its Sobol' total index is 0), and the files written.
"""
import functools
import json
import math
import os
import subprocess
import sys

import h5py
import numpy as np
import pytest

from explorer import montecarlo as MC
from explorer.study import StudyError
from kernels import model as M
from kernels import reference as R
from kernels import teeth as T

UM = 1000.0
OPTS = R.Options(psi_samples=121)
GEAR = dict(z_flex=40, z_circ=42, module=0.5, w0=0.5)
ALL = {
    "x_flex": {"dist": "normal", "sigma": 0.01}, "x_circ": {"dist": "uniform", "half_width": 0.02},
    "w0_um": {"dist": "normal", "sigma": 3.0}, "wg_eccentricity_um": {"dist": "normal", "sigma": 3.0},
    "wg_harmonic3_um": {"dist": "uniform", "half_width": 2.0},
    "wg_harmonic4_um": {"dist": "uniform", "half_width": 2.0},
    "cs_eccentricity_um": {"dist": "normal", "sigma": 5.0}, "cs_pitch_um": {"dist": "normal", "sigma": 2.0},
    "temperature_K": {"dist": "uniform", "half_width": 30.0, "mean": 10.0},
}


def nominal(x_flex=0.3, x_circ=0.8):
    d = M.Design(**GEAR, x_flex=x_flex, x_circ=x_circ)
    M.validate(d)
    return d


def settings(**kw):
    return MC.parse_settings({"sensitivity": "none", **kw})


MC_MODELS = {"exact cosine": {}, "exact ellipse": {"cam": "ellipse", "cam_offset": 0.3},
             "first-order": {"kinematics": "first-order"}}


@pytest.mark.parametrize("model", MC_MODELS)
def test_zero_tolerances_reproduce_the_nominal(model):
    """Every tooth of every sample with zero tolerances equals the nominal design's one evaluation
    (kernels.reference.evaluate) to 1e-9 mm, in each kinematics model: the samples keep the model."""
    d = nominal().with_(**MC_MODELS[model])
    M.validate(d)
    s = settings(samples=5, tolerances={k: {**v, **({"sigma": 0.0} if "sigma" in v else {"half_width": 0.0}),
                                            "mean": 0.0} for k, v in ALL.items()})
    res = MC.run_design(d, s, None, OPTS)
    nom = R.evaluate(d, OPTS)
    for k in ("min_gap", "min_h_rg", "min_h_gr", "backlash"):
        assert np.allclose(res["metrics"][k], nom[k][0], atol=1e-9, rtol=0), k
    assert res["summary"]["p_interference"] == float(nom["min_gap"][0] < 0)


def test_shape_errors_of_zero_amplitude_under_exact_kinematics_are_the_nominal():
    """The wave-generator errors are harmonics of the Design (A cos(nψ − φ): a_n = A cos φ, b_n = A sin φ),
    which exact kinematics adds to the cam's polar radius: drawn with zero amplitude (random phases,
    the samples' shapes no longer mirror-symmetric in form) they leave every tooth at the nominal
    numbers to 1e-9 mm; drawn as they come they move the minima."""
    d = nominal().with_(cam="ellipse", cam_offset=0.3)
    s = settings(samples=4, tolerances={k: ALL[k] for k in MC.HARMONIC_ORDER})
    X = MC.draw(s, 42, 0, 4)
    design, errors = MC.gears(d, s, X)
    assert (design.kinematics, design.cam, design.cam_offset) == ("exact", "ellipse", 0.3)
    cols = MC.columns(s, 42)
    for name, n in MC.HARMONIC_ORDER.items():
        (k, a, b), = [h for h in design.harmonics if h[0] == n]
        amp = X[:, cols.index((name, "amplitude"))] / UM
        ph = X[:, cols.index((name, "phase"))]
        np.testing.assert_allclose(a, amp * np.cos(ph), rtol=0, atol=1e-15)
        np.testing.assert_allclose(b, amp * np.sin(ph), rtol=0, atol=1e-15)
    nom = R.evaluate(d, OPTS)
    zero = X.copy()
    zero[:, [i for i, c in enumerate(cols) if c[1] == "amplitude"]] = 0.0
    flat = T.evaluate_teeth(*MC.gears(d, s, zero), None, OPTS)
    moved = T.evaluate_teeth(design, errors, None, OPTS)
    for k in ("min_gap", "min_h_rg", "min_h_gr", "backlash"):
        assert np.allclose(flat[k], nom[k][0], atol=1e-9, rtol=0), k
    assert np.max(np.abs(moved["min_gap"] - nom["min_gap"][0])) > 1e-4     # µm-sized errors move it


def test_a_shape_error_that_breaks_the_cam_is_named():
    """Under exact kinematics a wave-generator error can leave no cam at all: an elliptical cam 0.8 mm
    in radius inside its 9.2 mm offset exists only for w0 < (π/2 − 1) · 0.8 mm = 0.457 mm (its perimeter
    must stay above four semi-axes), so w0 drawn up to 0.3 mm beyond the nominal 0.2 mm is refused, the
    w0 tolerance named as for any tolerance that leaves the model's range."""
    d = nominal().with_(w0=0.2, cam="ellipse", cam_offset=9.2)
    M.validate(d)
    s = settings(samples=50, tolerances={"w0_um": {"dist": "uniform", "half_width": 100.0, "mean": 200.0},
                                         "wg_harmonic3_um": {"dist": "normal", "sigma": 1.0}})
    X = MC.draw(s, 42, 0, 50)
    assert X[:, MC.columns(s, 42).index(("w0_um", "value"))].max() > (math.pi / 2 - 1) * 800 - 200
    with pytest.raises(StudyError) as e:
        MC.check_samples(d, s, X)
    assert e.value.key == "montecarlo.tolerances.w0_um" and "narrow the tolerance" in e.value.rule


def test_draws_depend_on_the_seed_only():
    s = settings(seed=7, tolerances=ALL)
    whole = MC.draw(s, 42, 0, 2500)
    parts = np.concatenate([MC.draw(s, 42, 0, 1000), MC.draw(s, 42, 1000, 1100), MC.draw(s, 42, 1100, 2500)])
    assert np.array_equal(whole, parts)
    assert whole.shape == (2500, len(MC.columns(s, 42)))
    other = MC.draw(settings(seed=8, tolerances=ALL), 42, 0, 2500)
    assert not np.allclose(whole, other)
    # the distributions: a normal column's σ and a uniform column's range
    cols = MC.columns(s, 42)
    i = cols.index(("x_flex", "value"))
    assert np.std(whole[:, i]) == pytest.approx(0.01, rel=0.06)
    j = cols.index(("temperature_K", "value"))
    assert 10 - 30 <= whole[:, j].min() and whole[:, j].max() <= 10 + 30


def test_wilson_interval_closed_form():
    from scipy.stats import norm
    for k, n, c in ((0, 50, 0.95), (3, 200, 0.95), (97, 100, 0.99), (40, 80, 0.9)):
        z = norm.ppf(0.5 + c / 2)
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        lo, hi = MC.wilson(k, n, c)
        assert lo == pytest.approx(max(0.0, centre - half), abs=1e-12)
        assert hi == pytest.approx(min(1.0, centre + half), abs=1e-12)


@functools.lru_cache(maxsize=None)
def _design_with_gap(target_um):
    """x_circ (bisection on the reference) where the 40/42-tooth design's min gap is ``target_um``
    (found once per target: several tests start from it)."""
    lo, hi = 0.3, 1.2
    f = lambda xc: R.evaluate(nominal(0.3, xc), OPTS)["min_gap"][0] * UM - target_um
    assert f(lo) < 0 < f(hi)
    for _ in range(24):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    return nominal(0.3, 0.5 * (lo + hi))


def test_one_linear_normal_tolerance_gives_the_analytic_probability():
    from scipy.stats import norm
    from kernels.backends import get_backend
    d = _design_with_gap(2.0)
    g0 = R.evaluate(d, OPTS)["min_gap"][0]
    h = 2e-4
    gp = R.evaluate(d.with_(x_flex=d.x_flex + h), OPTS)["min_gap"][0]
    gm = R.evaluate(d.with_(x_flex=d.x_flex - h), OPTS)["min_gap"][0]
    k = (gp - gm) / (2 * h)                      # d(min gap)/dξ_R [mm]
    assert k < 0 and abs(gp - 2 * g0 + gm) < 1e-3 * abs(gp - gm)   # locally linear
    sigma = g0 / abs(k)                          # P = Φ(−1) ≈ 0.159
    s = settings(samples=300, seed=11, confidence=0.99, tolerances={"x_flex": {"dist": "normal", "sigma": sigma}})
    res = MC.run_design(d, s, _fast_backend(), OPTS)
    p_exact = norm.cdf(-g0 / (abs(k) * sigma))
    summ = res["summary"]
    assert summ["p_interference_low"] <= p_exact <= summ["p_interference_high"], (summ, p_exact)
    # and sample by sample: the interfering ones are those beyond the linear threshold
    dx = res["X"][:, 0]
    predicted = g0 + k * dx < 0
    clear_cut = np.abs(g0 + k * dx) > 0.02 / UM
    assert np.array_equal((res["metrics"]["min_gap"] < 0)[clear_cut], predicted[clear_cut])


def _has(mod):
    import importlib.util
    return importlib.util.find_spec(mod) is not None


@pytest.mark.parametrize("spec", ["warp:cpu", "opencl"])
def test_same_seed_same_numbers_on_every_backend(spec):
    from kernels.backends import BackendError, get_backend
    d = nominal()
    s = settings(samples=6, batch=4, seed=5, tolerances=ALL)
    ref = MC.run_design(d, s, None, OPTS)
    for prec, tol in (("float64", 1e-3 / UM), ("float32", 0.02 / UM)):
        try:
            be = get_backend(spec, prec)
        except BackendError as e:
            pytest.skip(str(e))
        out = MC.run_design(d, s, be, OPTS)
        assert np.array_equal(out["X"], ref["X"])
        for k in ("min_gap", "min_h_rg", "min_h_gr", "backlash"):
            assert np.max(np.abs(out["metrics"][k] - ref["metrics"][k])) < tol, (spec, prec, k)


def test_the_batch_is_the_backends_when_the_study_gives_none(monkeypatch):
    """No ``batch``: GPU_BATCH samples a call on a backend that runs on a GPU (a stand-in: the
    reference flagged ``gpu``), CPU_BATCH on a CPU backend and on a cluster; a given batch is kept.
    The numbers are the same for every batch size."""
    import dataclasses
    from kernels.backends import get_backend
    monkeypatch.setattr(MC, "GPU_BATCH", 4)
    monkeypatch.setattr(MC, "CPU_BATCH", 2)
    calls = []
    for name in ("evaluate_batch", "prepare_batch"):      # a batch here, or made ahead (a GPU's)
        real = getattr(MC, name)
        monkeypatch.setattr(MC, name, functools.partial(
            lambda real, kind, nom, st, a, b, *r: calls.append(b - a) or real(kind, nom, st, a, b, *r), real))
    cpu = get_backend("numpy")
    gpu = type("OnGpu", (type(cpu),), {"gpu": True})()
    assert not cpu.gpu and gpu.gpu
    d = nominal()
    auto = settings(samples=5, seed=3, tolerances={k: ALL[k] for k in ("x_flex", "cs_pitch_um")})
    assert auto.batch is None
    runs = {}
    for name, be, st in [("gpu", gpu, auto), ("cpu", cpu, auto), ("given", gpu, dataclasses.replace(auto, batch=3))]:
        calls.clear()
        runs[name] = MC.run_design(d, st, be, OPTS)
        runs[name]["calls"] = list(calls)
    assert runs["gpu"]["calls"] == [4, 1] and runs["cpu"]["calls"] == [2, 2, 1] and runs["given"]["calls"] == [3, 2]
    assert MC.batch_size(auto, gpu, cluster=object()) == 2 and MC.batch_size(auto, None) == 2
    for name in ("cpu", "given"):
        for k, v in runs["gpu"]["metrics"].items():
            assert np.array_equal(v, runs[name]["metrics"][k]), (name, k)


@pytest.mark.parametrize("processes", [0, 2])
def test_batches_prepared_ahead_on_a_gpu_give_the_same_numbers(processes, monkeypatch):
    """On a GPU backend (a stand-in: Warp's CPU device flagged ``gpu``, preparing as on a GPU,
    kernels.warp_kernels.prepare) the batches' host side is made ahead (explorer.montecarlo._ahead),
    on threads of this process (in blocks of 100 rows) or in 2 worker processes (the backend's
    ``preparer``: kernels.backends.warp.prepare_cuda, sent back without the rows), and every
    batch is evaluated from it; every per-sample number equals Warp's CPU backend's batch after
    batch; each batch's kernels are queued (the backend's ``submit``) before the one before it is
    read. kernels.teeth.prepare_teeth makes nothing for the reference or a CPU backend."""
    import threading
    pytest.importorskip("warp")
    from kernels import warp_kernels as WK
    from kernels.backends import get_backend
    from kernels.backends import warp as BW
    cpu = get_backend("warp:cpu", "float64")
    seen = {"threads": set(), "prepared": 0, "calls": 0, "rows": 0}
    monkeypatch.setattr(MC, "PREPARE_PROCESSES", processes)

    class OnGpu:
        gpu, name, device, precision = True, "warp", "cpu", "float64"

        def prepare(self, design, opts=None):
            seen["threads"].add(threading.current_thread().name)
            return WK.prepare(design, opts, "float64", cuda=True, block=100)

        def preparer(self):
            return functools.partial(BW.prepare_cuda, precision="float64")

        def evaluate(self, design, opts=None, prepared=None):
            seen["calls"] += 1
            seen["prepared"] += prepared is not None
            seen["rows"] += design is not None
            return WK.evaluate(design, opts, device="cpu", precision="float64", prepared=prepared)

        def submit(self, design, opts=None, prepared=None):
            """As WarpBackend.submit on a GPU: queued (kernels.warp_kernels.evaluate_submit), read later."""
            seen["calls"] += 1
            seen["prepared"] += prepared is not None
            k = sum(1 for what, _ in seen["order"] if what == "queued")
            seen["order"].append(("queued", k))
            got = WK.evaluate_submit(design, opts, device="cpu", precision="float64", prepared=prepared,
                                     lane=k % 2)

            class Read:
                def result(self):
                    seen["order"].append(("read", k))
                    return got.result()
            return Read()

    seen["order"] = []
    d = nominal()
    s = settings(samples=10, batch=4, seed=11, tolerances=ALL)
    want = MC.run_design(d, s, cpu, OPTS)
    got = MC.run_design(d, s, OnGpu(), OPTS)
    assert np.array_equal(got["X"], want["X"])
    for k, v in want["metrics"].items():
        assert np.array_equal(got["metrics"][k], v, equal_nan=True), k
    assert seen["prepared"] == 3 and seen["calls"] == 4      # 3 batches ahead; the nominal in place
    # each batch queued before the one before it is read (QUEUE_AHEAD 1), read in order
    assert seen["order"] == [("queued", 0), ("queued", 1), ("read", 0), ("queued", 2), ("read", 1), ("read", 2)]
    if processes:
        assert not seen["threads"] and seen["rows"] == 1      # made elsewhere, sent without rows
    else:
        assert seen["threads"] and all(t.startswith("swg-mc-prepare") for t in seen["threads"])
    gear, err = MC.gears(d, s, MC.rows("mc", s, 42, 0, 4))
    assert T.prepare_teeth(gear, err, None, OPTS) is None and T.prepare_teeth(gear, err, cpu, OPTS) is None
    assert cpu.preparer() is None
    monkeypatch.setattr(MC, "QUEUE_AHEAD", 0)                 # each batch read before the next is queued
    seen["order"] = []
    again = MC.run_design(d, s, OnGpu(), OPTS)
    assert seen["order"] == [(a, k) for k in range(3) for a in ("queued", "read")]
    for k, v in want["metrics"].items():
        assert np.array_equal(again["metrics"][k], v, equal_nan=True), k
    monkeypatch.setattr(MC, "PREPARE_AHEAD", 0)               # none ahead: batch after batch
    seen["prepared"] = 0
    again = MC.run_design(d, s, OnGpu(), OPTS)
    assert seen["prepared"] == 0
    for k, v in want["metrics"].items():
        assert np.array_equal(again["metrics"][k], v, equal_nan=True), k


def _die_in_worker(design, opts):
    """A preparer whose worker process dies (test_a_dead_preparing_process_...)."""
    os._exit(3)


def test_a_dead_preparing_process_leaves_the_run_to_this_one(monkeypatch):
    """A worker process that makes batches ahead dies (here: its preparer exits): the batches are
    evaluated in this process instead, with the same numbers as a CPU backend's; the broken pool is
    dropped (the next run starts a new one)."""
    pytest.importorskip("warp")
    from kernels.backends import get_backend
    cpu = get_backend("warp:cpu", "float64")
    monkeypatch.setattr(MC, "PREPARE_PROCESSES", 3)

    class OnGpu:
        gpu, name, device, precision = True, "warp", "cpu", "float64"

        def prepare(self, design, opts=None):
            return None

        def preparer(self):
            return _die_in_worker

        def evaluate(self, design, opts=None, prepared=None):
            assert prepared is None
            return cpu.evaluate(design, opts)

    d = nominal()
    s = settings(samples=10, batch=4, seed=12, tolerances=ALL)
    want = MC.run_design(d, s, cpu, OPTS)
    got = MC.run_design(d, s, OnGpu(), OPTS)
    for k, v in want["metrics"].items():
        assert np.array_equal(got["metrics"][k], v, equal_nan=True), k
    assert 3 not in MC._workers


def test_an_input_without_effect_has_no_sobol_index():
    d = nominal()
    s = MC.parse_settings({"samples": 4, "sensitivity_samples": 16, "expansion_flex_per_K": 0.0,
                           "expansion_circ_per_K": 0.0,
                           "tolerances": {"x_flex": {"dist": "normal", "sigma": 0.01},
                                          "temperature_K": {"dist": "normal", "sigma": 20.0}}})
    sens = MC.sensitivity(d, s, _fast_backend(), OPTS)
    i = sens["names"].index("temperature_K")
    assert sens["ST"][i] == 0.0 and sens["S1"][i] == 0.0
    j = sens["names"].index("x_flex")
    # all the variance is x_flex's (estimates from 16 base samples: within their intervals)
    assert abs(sens["ST"][j] - 1.0) <= sens["ST_conf"][j] + 0.05
    assert abs(sens["S1"][j] - 1.0) <= sens["S1_conf"][j] + 0.05


@pytest.mark.parametrize("table, key", [
    ({"tolerances": {"x_flux": {"dist": "normal", "sigma": 1}}}, "montecarlo.tolerances.x_flux"),
    ({"tolerances": {"x_flex": {"dist": "gauss", "sigma": 1}}}, "montecarlo.tolerances.x_flex.dist"),
    ({"tolerances": {"x_flex": {"dist": "normal", "sigma": -1}}}, "montecarlo.tolerances.x_flex.sigma"),
    ({"tolerances": {"x_flex": {"dist": "normal", "half_width": 1}}}, "montecarlo.tolerances.x_flex.half_width"),
    ({"tolerances": {"x_flex": {"dist": "uniform"}}}, "montecarlo.tolerances.x_flex.half_width"),
    ({"tolerances": {"cs_eccentricity_um": {"dist": "normal", "sigma": 1, "mean": 2}}},
     "montecarlo.tolerances.cs_eccentricity_um.mean"),
    ({"samples": 0}, "montecarlo.samples"),
    ({"ci_width": 1.5}, "montecarlo.ci_width"),
    ({"confidence": 1.0}, "montecarlo.confidence"),
    ({"sensitivity_samples": 12}, "montecarlo.sensitivity_samples"),
    ({"sensitivity": "morris"}, "montecarlo.sensitivity"),
    ({"nominal": {"x_flex": 0.1, "x_circ": 0.2}}, "montecarlo.nominal.w0_mm"),
    ({"seeds": 1}, "montecarlo.seeds"),
])
def test_bad_settings_name_the_key(table, key):
    with pytest.raises(StudyError) as e:
        MC.parse_settings(table)
    assert e.value.key == key


def test_a_tolerance_that_breaks_the_model_is_refused():
    s = settings(samples=50, tolerances={"w0_um": {"dist": "normal", "sigma": 400.0}})
    with pytest.raises(StudyError) as e:
        MC.check_samples(nominal(), s, MC.draw(s, 42, 0, 50))
    assert e.value.key == "montecarlo.tolerances.w0_um"


@pytest.mark.parametrize("big", ["wg_harmonic3_um", "wg_eccentricity_um", "wg_harmonic4_um"])
def test_a_shape_tolerance_past_the_bound_is_named(big):
    """The wave generator's shape bound (w0 + Σ|harmonic| < 0.1 r_R) broken by one of several shape
    tolerances, with the pitch errors drawn too: the error names the one drawn far too wide."""
    tols = {name: {"dist": "normal", "sigma": 3.0} for name in ("wg_eccentricity_um", "wg_harmonic3_um",
                                                                 "wg_harmonic4_um", "cs_pitch_um")}
    tols[big] = {"dist": "uniform", "half_width": 5000.0}          # 5 mm against 0.1 r_R = 1 mm
    s = settings(samples=50, tolerances=tols)
    with pytest.raises(StudyError) as e:
        MC.check_samples(nominal(), s, MC.draw(s, 42, 0, 50))
    assert e.value.key == f"montecarlo.tolerances.{big}"


def test_ci_width_target_stops_when_reached():
    d = _design_with_gap(2.0)
    s = MC.parse_settings({"ci_width": 0.1, "max_samples": 4000, "batch": 128, "sensitivity": "none",
                           "tolerances": {"x_flex": {"dist": "normal", "sigma": 0.01}}})
    res = MC.run_design(d, s, _fast_backend(), R.Options(psi_samples=61))     # scaled: any ψ grid will do
    summ = res["summary"]
    assert summ["p_interference_high"] - summ["p_interference_low"] <= 0.1
    assert summ["samples"] % 256 == 0 and 256 < summ["samples"] < 4000
    # one block fewer would not have been enough
    n = summ["samples"] - 256
    lo, hi = MC.wilson(int(np.sum(res["metrics"]["min_gap"][:n] < 0)), n, s.confidence)
    assert hi - lo > 0.1


def _fast_backend():
    """Warp's CPU backend in float64 where it is installed (the numbers are the reference's to 1e-3
    µm), else the reference."""
    if not _has("warp"):
        return None
    from kernels.backends import get_backend
    return get_backend("warp:cpu", "float64")


# --------------------------------------------------------------------------- the command line

STUDY = """
[gear]
z_flex = 40
z_circ = 42
module = 0.5
[grid]
x_flex = {{ values = [0.3] }}
x_circ = {{ values = [0.8] }}
w0_mm = {{ values = [0.5] }}
[psi]
samples = 61
[evaluation]
backend = "numpy"
[montecarlo]
samples = {samples}
seed = 2
sensitivity_samples = 2
[montecarlo.tolerances]
x_flex = {{ dist = "normal", sigma = 0.01 }}
cs_eccentricity_um = {{ dist = "normal", sigma = 5.0 }}
"""


STUDY_OPTS = R.Options(psi_samples=61)     # STUDY's ψ grid (scaled down: these tests are of the command line)


def swg(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "explorer.cli", *args], capture_output=True, text=True,
                          cwd=cwd, env={**os.environ, "PYTHONPATH": os.getcwd()})


def test_cli_writes_hdf5_and_plot(tmp_path):
    st = tmp_path / "mc.toml"
    st.write_text(STUDY.format(samples=8))
    r = swg("mc", str(st), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    path = out["file"]
    assert path == str(tmp_path / "mc-mc.h5")
    d0 = out["designs"][0]
    with h5py.File(path, "r") as f:
        assert f.attrs["kind"] == "swg montecarlo" and f.attrs["seed"] == 2
        g = f["design_0"]
        assert g["min_gap"].shape == (8,) and g["inputs"].shape == (8, 3)
        assert json.loads(g["inputs"].attrs["columns"])[0] == "x_flex.value"
        gap = g["min_gap"][...]
        assert g.attrs["p_interference"] == pytest.approx(np.mean(gap < 0))
        assert d0["p_interference"] == g.attrs["p_interference"]
        assert set(g["sensitivity"]["names"].asstr()[...]) == {"x_flex", "cs_eccentricity_um"}
        assert f.attrs["study_text"] == st.read_text()
    # never overwritten without asking
    r = swg("mc", str(st))
    assert r.returncode == 2 and "--overwrite" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = swg("info", path)
    assert r.returncode == 0 and f"P(interference) {d0['p_interference']:.4f}" in r.stdout
    png = tmp_path / "mc.png"
    r = swg("plot", "mc", path, "-o", str(png))
    assert r.returncode == 0, r.stderr
    assert png.stat().st_size > 10000


def test_cli_text_output_and_errors(tmp_path):
    st = tmp_path / "mc.toml"
    st.write_text(STUDY.format(samples=4))
    r = swg("mc", str(st), "-o", str(tmp_path / "a.h5"))
    assert r.returncode == 0, r.stderr
    assert "P(interference) =" in r.stdout and "Wilson" in r.stdout and "Sobol" in r.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text(STUDY.format(samples=4).replace('sigma = 5.0', 'sigma = -5.0'))
    r = swg("mc", str(bad))
    assert r.returncode == 2 and r.stderr.strip() == \
        "swg: error: montecarlo.tolerances.cs_eccentricity_um.sigma: must be ≥ 0 (got -5)"
    none = tmp_path / "none.toml"
    none.write_text(STUDY.format(samples=4).split("[montecarlo]")[0])
    r = swg("mc", str(none))
    assert r.returncode == 2 and "montecarlo" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = swg("plot", "mc", str(none), "-o", str(tmp_path / "x.png"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


def test_cli_pareto_set_of_a_results_file(tmp_path):
    st = tmp_path / "grid.toml"
    st.write_text(STUDY.format(samples=3).replace("x_circ = { values = [0.8] }",
                                                  "x_circ = { values = [0.7, 0.8, 0.9] }")
                  .replace("sensitivity_samples = 2", 'sensitivity = "none"'))
    r = swg("run", str(st), "--no-progress")
    assert r.returncode == 0, r.stderr
    res = str(tmp_path / "grid.h5")
    r = swg("mc", res, "--pareto", "--max", "min_gap", "--min", "backlash", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    from explorer.pareto import nondominated
    with h5py.File(res, "r") as f:
        gap, bl = f["min_gap"][...].reshape(-1), f["backlash"][...].reshape(-1)
    n_front = int(nondominated(np.column_stack([gap, bl]), [True, False]).sum())
    assert len(out["designs"]) == n_front
    with h5py.File(out["file"], "r") as f:
        assert f.attrs["n_designs"] == n_front and "design_0" in f
    r = swg("mc", res)
    assert r.returncode == 2 and "--pareto" in r.stderr


def test_cli_on_a_local_cluster_equals_the_run_here(tmp_path):
    """Batches of samples as tasks on two worker processes: the same file, dataset for dataset."""
    pytest.importorskip("distributed")
    st = tmp_path / "mc.toml"
    st.write_text(STUDY.format(samples=6).replace("[montecarlo]\n", "[montecarlo]\nbatch = 2\n"))
    here, there = str(tmp_path / "here.h5"), str(tmp_path / "there.h5")
    r = swg("mc", str(st), "-o", here)
    assert r.returncode == 0, r.stderr
    r = swg("mc", str(st), "-o", there, "--local-cluster", "2")
    assert r.returncode == 0, r.stderr
    assert "worker" in r.stdout
    with h5py.File(here, "r") as a, h5py.File(there, "r") as b:
        names = []
        a.visit(lambda n: names.append(n) if isinstance(a[n], h5py.Dataset) else None)
        assert len(names) > 10
        for n in names:
            x, y = a[n][...], b[n][...]
            assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), n
        assert json.loads(b.attrs["cluster_tasks"])
    r = swg("mc", str(st), "-o", str(tmp_path / "x.h5"), "--scheduler", "tcp://127.0.0.1:9")
    assert r.returncode == 2 and r.stderr.startswith("swg: error: --scheduler: cannot reach")
    assert len(r.stderr.strip().splitlines()) == 1


# --------------------------------------------------------------------------- issue 15: in-process CLI

NOMINAL_STUDY = """
[gear]
z_flex = 40
z_circ = 42
module = 0.5
[psi]
samples = 121
[evaluation]
backend = "{backend}"
precision = "{precision}"
[montecarlo]
nominal = {{ x_flex = 0.3, x_circ = 0.8, w0_mm = 0.5 }}
samples = {samples}
seed = 3
sensitivity = "sobol"
sensitivity_samples = 2
[montecarlo.tolerances]
x_flex = {{ dist = "normal", sigma = 0.01 }}
cs_eccentricity_um = {{ dist = "normal", sigma = 5.0 }}
"""


def cli(capsys, *argv):
    """``swg ARGV`` in this process: (exit code, stdout, stderr lines)."""
    from explorer.cli import main
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err.strip().splitlines()


def nominal_study(tmp_path, samples=4, backend=None, precision="float64", name="nom.toml"):
    """The 40/42 gear with a [montecarlo.nominal]; on Warp CPU where installed (fast), else NumPy."""
    backend = backend or ("warp:cpu" if _has("warp") else "numpy")
    p = tmp_path / name
    p.write_text(NOMINAL_STUDY.format(samples=samples, backend=backend, precision=precision))
    return p


def test_settings_with_a_nominal_are_hashable_by_value():
    table = {"nominal": {"x_flex": 0.3, "x_circ": 0.8, "w0_mm": 0.5}, "tolerances": ALL}
    a, b = MC.parse_settings(table), MC.parse_settings(table)
    assert hash(a) == hash(b) and a == b
    assert a.nominal.as_dict() == {"x_flex": 0.3, "x_circ": 0.8, "w0": 0.5}
    # the Saltelli design is the same array for settings that differ only in what it does not use
    import dataclasses
    assert MC.saltelli(a, 42) is MC.saltelli(dataclasses.replace(a, samples=7, batch=3), 42)


def test_cli_nominal_with_sobol_writes_the_file(tmp_path, capsys):
    """Issue 15.1: montecarlo.nominal with sensitivity = "sobol" ended in "unhashable type: 'dict'"."""
    st = nominal_study(tmp_path)
    out = tmp_path / "nom-mc.h5"
    rc, _, err = cli(capsys, "mc", st, "--no-progress", "--json")
    assert rc == 0, err
    d = M.Design(**{**GEAR, "w0": 0.5}, x_flex=0.3, x_circ=0.8)
    g0 = R.evaluate(d, OPTS)["min_gap"][0] * UM
    with h5py.File(out, "r") as f:
        g = f["design_0"]
        assert (g.attrs["x_flex"], g.attrs["x_circ"], g.attrs["w0_mm"]) == (0.3, 0.8, 0.5)
        assert g.attrs["nominal_min_gap"] == pytest.approx(g0, abs=1e-6)
        assert set(g["sensitivity"]["names"].asstr()[...]) == {"x_flex", "cs_eccentricity_um"}
        assert json.loads(f.attrs["settings"])["nominal"] == {"x_flex": 0.3, "x_circ": 0.8, "w0": 0.5}


def test_cli_pareto_with_another_study_takes_its_backend_and_precision(tmp_path, capsys):
    """Issue 15.1: RESULTS.h5 --pareto --study X failed like the above and ignored X's [evaluation]."""
    pytest.importorskip("warp")
    grid = tmp_path / "grid.toml"
    grid.write_text(STUDY.format(samples=3).replace("x_circ = { values = [0.8] }",
                                                    "x_circ = { values = [0.7, 0.8, 0.9] }")
                    .replace("sensitivity_samples = 2", 'sensitivity = "none"')
                    .replace('backend = "numpy"', 'backend = "numpy"\nprecision = "float64"'))
    rc, _, err = cli(capsys, "run", grid, "--no-progress")
    assert rc == 0, err
    x = nominal_study(tmp_path, backend="warp:cpu", precision="float32", name="x.toml")
    res = tmp_path / "grid.h5"
    for extra, precision in (((), "float32"), (("--precision", "float64"), "float64")):
        out = tmp_path / f"p-{precision}.h5"
        rc, _, err = cli(capsys, "mc", res, "--pareto", "--max", "min_gap", "--limit", "1", "--study", x,
                         "-o", out, "--no-progress", *extra)
        assert rc == 0, err
        with h5py.File(out, "r") as f:
            assert f.attrs["backend_spec"] == "warp" and f.attrs["precision"] == precision
            assert "sensitivity" in f["design_0"]
            assert f.attrs["study_text"] == x.read_text()


def test_quantile_support_rule():
    """n = quantile_min_samples(q) is the smallest n with about BEYOND samples beyond the q quantile:
    n · min(q, 1 − q) ≥ 10 > (n − 1) · min(q, 1 − q)."""
    for q in MC.QUANTILES + (0.25, 0.999):
        n, t = MC.quantile_min_samples(q), min(q, 1 - q)
        assert n * t >= MC.BEYOND - 1e-9 and (n - 1) * t < MC.BEYOND, q
    assert MC.quantile_warning(10**6, MC.QUANTILES) is None
    w = MC.quantile_warning(250, MC.QUANTILES)          # 5 % and 95 % need 200, 1 % and 99 % 1000
    assert "0.1 %, 1 %, 99 %" in w and "5 %" not in w and "samples ≥ 10000" in w


def test_sobol_support_rule():
    ok = {"names": ["a", "b"], "S1": [0.6, 0.3], "S1_conf": [0.05, 0.04], "ST": [0.65, 0.35],
          "ST_conf": [0.03, 0.02]}
    assert MC.sobol_warning(ok, 256) is None
    neg = {**ok, "S1": [0.6, -0.1]}                           # below 0 by more than its ± 0.04
    w = MC.sobol_warning(neg, 256)
    assert "b: S1 -0.100 < 0" in w and "sensitivity_samples = 1024" in w     # 4 × 256
    above = {**ok, "S1": [0.8, 0.3]}                          # 0.8 − 0.65 > hypot(0.05, 0.03)
    assert "a: S1 0.800 > ST 0.650" in MC.sobol_warning(above, 256)
    wide = {**ok, "ST_conf": [0.4, 0.02]}                     # ± 0.4: (0.4 / 0.1)² = 16 × 8 = 128
    w = MC.sobol_warning(wide, 8)
    assert "± up to 0.4 > 0.1" in w and "sensitivity_samples = 128" in w
    assert "not finite" in MC.sobol_warning({**ok, "S1": [float("nan"), 0.3]}, 8)


def test_cli_warns_of_unsupported_statistics(tmp_path, capsys):
    """Issue 15.9: quantiles and Sobol' indices that the samples cannot support are marked and warned
    about, one line each, on stderr and in the JSON."""
    st = nominal_study(tmp_path, samples=20)
    rc, out, err = cli(capsys, "mc", st, "--no-progress", "--json", "-o", tmp_path / "a.h5")
    assert rc == 0, err
    doc = json.loads(out)
    assert [f"swg: warning: {w}" for w in doc["warnings"]] == err
    assert len(err) == 2 and "quantiles 0.1 %, 1 %, 5 %, 95 %, 99 %" in err[0] and "10000" in err[0]
    assert "Sobol' indices from 2 base samples" in err[1] and "sensitivity_samples = " in err[1]
    d0 = doc["designs"][0]
    assert d0["quantiles_resolved"] == [20 * min(q, 1 - q) >= 10 for q in d0["quantiles"]]
    rc, out, err = cli(capsys, "mc", st, "--no-progress", "-o", tmp_path / "b.h5")
    assert rc == 0 and len(err) == 2
    row = next(line for line in out.splitlines() if line.strip().startswith("min gap [µm]")).split()[3:]
    assert [c.startswith("(") for c in row] == [not ok for ok in d0["quantiles_resolved"]]
    with h5py.File(tmp_path / "b.h5", "r") as f:
        assert json.loads(f.attrs["warnings"]) == doc["warnings"]
        assert list(f["design_0/quantiles"].attrs["min_samples"]) == [10000, 1000, 200, 20, 200, 1000]


def test_cli_mc_file_without_its_groups_is_one_line(tmp_path, capsys):
    """Issue 15.11: KeyError design_0 in swg plot mc and swg info."""
    bad = tmp_path / "bad-mc.h5"
    with h5py.File(bad, "w") as f:
        f.attrs.update(kind="swg montecarlo", n_designs=1, seed=0, confidence=0.95, backend="numpy")
    for argv in (("plot", "mc", bad, "-o", tmp_path / "x.png"), ("info", bad)):
        rc, _, err = cli(capsys, *argv)
        assert rc == 2 and len(err) == 1, err
        assert err[0] == f"swg: error: {bad}: incomplete swg mc file: design_0: missing group (n_designs = 1; a truncated file?)"
    with h5py.File(bad, "a") as f:
        f.create_group("design_0").attrs.update(x_flex=0.3)
    rc, _, err = cli(capsys, "plot", "mc", bad, "-o", tmp_path / "x.png")
    assert rc == 2 and err == [f"swg: error: {bad}: incomplete swg mc file: design_0: missing attribute x_circ"]
    with h5py.File(bad, "a") as f:          # attributes of the wrong type, no samples
        f["design_0"].attrs.update(x_flex="yes", x_circ=0.8, w0_mm=0.5, samples=4, p_interference=0.0,
                                   p_interference_low=0.0, p_interference_high=0.5, nominal_min_gap=1.0)
    rc, _, err = cli(capsys, "info", bad)
    assert rc == 2 and err == [f"swg: error: {bad}: incomplete swg mc file: design_0: attribute x_flex must "
                               "be a finite number (got 'yes')"]
    with h5py.File(bad, "a") as f:
        f["design_0"].attrs["x_flex"] = 0.3
    rc, _, err = cli(capsys, "plot", "mc", bad, "-o", tmp_path / "x.png")
    assert rc == 2 and err == [f"swg: error: {bad}: incomplete swg mc file: design_0: missing dataset min_gap "
                               "(numbers, one per sample)"]
    data = bad.read_bytes()
    bad.write_bytes(data[:len(data) // 2])                     # a truncated file
    for argv in (("plot", "mc", bad, "-o", tmp_path / "x.png"), ("info", bad)):
        rc, _, err = cli(capsys, *argv)
        assert rc == 2 and len(err) == 1 and err[0].startswith(f"swg: error: {bad}: "), err
    assert not (tmp_path / "x.png").exists()


def test_cli_refuses_a_study_without_a_nominal_design(tmp_path, capsys):
    """Issue 15.12: no [montecarlo.nominal] and no [grid] used ξ = 0; a grid of several designs is
    refused too; a [grid] giving each axis as one value serves as the nominal (test_cli_writes_hdf5_and_plot)."""
    text = NOMINAL_STUDY.format(samples=4, backend="numpy", precision="float64")
    text = text.replace("nominal = { x_flex = 0.3, x_circ = 0.8, w0_mm = 0.5 }\n", "")
    cases = {"": "[grid] leaves x_flex, x_circ, w0_mm to their default",
             "[grid]\nx_flex = { values = [0.3] }\nx_circ = { values = [0.8] }\n": "[grid] leaves w0_mm to its default",
             "[grid]\nx_flex = { values = [0.3] }\nx_circ = { values = [0.7, 0.8] }\nw0_mm = { values = [0.5] }\n":
             "the grid holds 2 designs"}
    for grid, why in cases.items():
        st = tmp_path / "s.toml"
        st.write_text(text.replace("[psi]", grid + "[psi]"))
        rc, _, err = cli(capsys, "mc", st, "--no-progress")
        assert rc == 2 and err == [f"swg: error: montecarlo.nominal: missing ({why}); give the nominal design "
                                   "x_flex, x_circ, w0_mm, or run on a RESULTS.h5 with --pareto"]
        assert not (tmp_path / "s-mc.h5").exists()


def test_cli_output_never_replaces_a_file_that_is_not_an_mc_file(tmp_path, capsys):
    st = nominal_study(tmp_path)
    before = st.read_bytes()
    rc, _, err = cli(capsys, "mc", st, "-o", st, "--overwrite", "--no-progress")
    assert rc == 2 and len(err) == 1 and err[0].startswith("swg: error: --output:") and "input file" in err[0]
    store = tmp_path / "store.h5"                     # an HDF5 file of another kind (a grid store)
    with h5py.File(store, "w") as f:
        f.attrs["kind"] = "swg study"
    store_bytes = store.read_bytes()
    rc, _, err = cli(capsys, "mc", st, "-o", store, "--overwrite", "--no-progress")
    assert rc == 2 and err == [f"swg: error: --output: {store} exists and is not a swg mc file; refusing to "
                               "replace it (give another output)"]
    rc, _, err = cli(capsys, "mc", st, "-o", tmp_path / "no" / "x.h5", "--no-progress")
    assert rc == 2 and err == [f"swg: error: --output: folder {tmp_path / 'no'} does not exist"]
    assert not (tmp_path / "no").exists()
    assert st.read_bytes() == before and store.read_bytes() == store_bytes


def test_cli_overwrite_keeps_the_old_file_when_writing_fails(tmp_path, capsys, monkeypatch):
    from explorer import mcstore
    st = nominal_study(tmp_path)
    out = tmp_path / "nom-mc.h5"
    rc, _, err = cli(capsys, "mc", st, "--no-progress")
    assert rc == 0, err
    good = out.read_bytes()

    def full_disk(tmp, *a):
        with open(tmp, "wb") as f:
            f.write(b"\x89HDF\r\n\x1a\n partial")
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(mcstore, "_write", full_disk)
    rc, _, err = cli(capsys, "mc", st, "--no-progress", "--overwrite", "--seed", "9")
    assert rc == 1 and len(err) == 1 and "No space left on device" in err[0] and str(out) in err[0]
    assert out.read_bytes() == good and not os.path.exists(str(out) + ".part")


def test_worker_task_counts_are_singular_for_one():
    from explorer.commands.mc import worker_lines
    assert worker_lines({"b": 2, "a": 1}) == ["  worker a: 1 task", "  worker b: 2 tasks"]


def test_a_second_mc_on_one_output_is_refused_and_the_first_finishes(tmp_path):
    """Two `swg mc` on one output (as two `swg run`): the second is one line, exit 1, while the first
    holds OUT.lock; the first writes its own samples, and no lock file is left."""
    import time
    study = nominal_study(tmp_path, samples=24, backend="numpy")
    out = tmp_path / "o.h5"
    first = subprocess.Popen([sys.executable, "-m", "explorer.cli", "mc", str(study), "-o", str(out),
                              "--no-progress"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": os.getcwd()})
    lock = str(out) + ".lock"
    deadline = time.time() + 60
    while not os.path.exists(lock) and first.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    second = swg("mc", study, "-o", out, "--samples", "4", "--no-progress")
    assert first.poll() is None, "the first run ended before the second started"
    assert second.returncode == 1, second.stderr
    assert second.stderr.count("\n") == 1 and "a run is writing this file" in second.stderr, second.stderr
    _, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    with h5py.File(out, "r") as f:
        assert int(f["design_0"].attrs["samples"]) == 24
    assert not os.path.exists(lock)


# --------------------------------------------------------------------------- issue 17: the model of an MC

def test_cli_mc_takes_the_study_model(tmp_path, capsys):
    """[wave_generator] cam = "ellipse" reaches the nominal design of swg mc: its nominal min gap is the
    ellipse design's (kernels.reference), not the cosine one's, and the file and swg info say so."""
    st = tmp_path / "ell.toml"
    st.write_text(NOMINAL_STUDY.format(samples=3, backend="numpy", precision="float64")
                  .replace("[psi]", '[wave_generator]\ncam = "ellipse"\ncam_offset_mm = 0.3\n[psi]')
                  .replace('sensitivity = "sobol"', 'sensitivity = "none"'))
    out = tmp_path / "ell-mc.h5"
    rc, _, err = cli(capsys, "mc", st, "--no-progress", "--json")
    assert rc == 0, err
    d = M.Design(**GEAR, x_flex=0.3, x_circ=0.8, cam="ellipse", cam_offset=0.3)
    g_ell = R.evaluate(d, OPTS)["min_gap"][0] * UM
    g_cos = R.evaluate(d.with_(cam="cosine", cam_offset=0.0), OPTS)["min_gap"][0] * UM
    assert abs(g_ell - g_cos) > 0.01
    with h5py.File(out, "r") as f:
        assert (f.attrs["kinematics"], f.attrs["cam"], f.attrs["cam_offset_mm"]) == ("exact", "ellipse", 0.3)
        assert f["design_0"].attrs["nominal_min_gap"] == pytest.approx(g_ell, abs=1e-6)
    rc, text, err = cli(capsys, "info", out)
    assert rc == 0 and "  kinematics                 exact" in text and "cam offset                 0.3 mm" in text
    bad = tmp_path / "bad.toml"
    bad.write_text(st.read_text().replace("z_circ = 42", "z_circ = 43\nwaves = 3"))
    rc, _, err = cli(capsys, "mc", bad, "--no-progress")
    assert rc == 2 and len(err) == 1 and err[0].startswith("swg: error: wave_generator.cam: ")


def test_cli_pareto_takes_the_results_file_model(tmp_path, capsys):
    """RESULTS.h5 --pareto: the designs' model is the results file's, here a file that records none
    (written before swg recorded the model: first-order); a --study X that states another model is
    refused in one line naming the key, one that states none runs the file's model."""
    grid = tmp_path / "grid.toml"
    grid.write_text(STUDY.format(samples=2).replace("x_circ = { values = [0.8] }", "x_circ = { values = [0.7, 0.8] }")
                    .replace("sensitivity_samples = 2", 'sensitivity = "none"'))
    rc, _, err = cli(capsys, "run", grid, "--no-progress")
    assert rc == 0, err
    res = tmp_path / "grid.h5"
    with h5py.File(res, "r+") as f:
        for k in ("kinematics", "cam", "cam_offset_mm"):
            del f.attrs[k]
    rc, out, err = cli(capsys, "mc", res, "--pareto", "--max", "min_gap", "--limit", "1", "--json",
                       "-o", tmp_path / "p.h5", "--no-progress")
    assert rc == 0, err
    d0 = json.loads(out)["designs"][0]
    d = M.Design(**GEAR, x_flex=d0["x_flex"], x_circ=d0["x_circ"], kinematics="first-order")
    assert d0["nominal_min_gap_um"] == pytest.approx(R.evaluate(d, STUDY_OPTS)["min_gap"][0] * UM, abs=1e-6)
    with h5py.File(tmp_path / "p.h5", "r") as f:
        assert f.attrs["kinematics"] == "first-order"
    x = tmp_path / "x.toml"
    x.write_text(NOMINAL_STUDY.format(samples=2, backend="numpy", precision="float64")
                 .replace("[psi]", '[wave_generator]\nkinematics = "exact"\n[psi]'))
    rc, _, err = cli(capsys, "mc", res, "--pareto", "--max", "min_gap", "--limit", "1", "--study", x,
                     "-o", tmp_path / "q.h5", "--no-progress")
    assert rc == 2 and len(err) == 1 and err[0].startswith("swg: error: wave_generator.kinematics: ")
    assert "first-order" in err[0] and not (tmp_path / "q.h5").exists()
