"""The kernels of both dialects against the float64 NumPy reference (kernels/reference.py), one test
body run on every engine: dialect (Warp: kernels/warp_kernels.py; OpenCL: kernels/opencl_kernels.py)
× device (Warp: "cpu" and every CUDA device Warp reports; OpenCL: every device
``opencl_kernels.devices()`` lists) × precision (float32, float64). In the manner of Warp's own tests
(one test body per device) and of CuPy's ``numpy_cupy_allclose`` (the same computation by the
reference and by the kernel, compared). An engine whose dialect does not import, or a float64
engine on a device without float64, is skipped with the reason.

The data sets are those of the two files this one replaces, and every engine runs on all of them:

* sweep: 240 random valid designs (tests/designs.py, seed 4242; cosine cam, some with an n = 4
  harmonic, some with a neutral radius) × 48 random ψ, against ``reference.Clearance(design).sweep``
  of each design alone; and 2000 designs (the same seed) × 40 ψ against the batch's reference.
* evaluate: the first 100 of those designs, each evaluated alone by ``reference.evaluate``; and 300
  designs (seed 99 for float64, 123 for float32) against the batch's ``reference.evaluate``.
* sweep_minima: the 240 designs at 61 ψ, and 100 designs (seed 555) at 121 ψ.

Bounds (mm; the same as before, none loosened): float64 1e-6 mm (1e-3 µm) on every length; float32
per quantity below (``sweep_bound32``, EVAL_TOL32 ...). Lengths in mm, angles in rad.

At the end: tests of one dialect only (class TestWarpDialect, TestOpenCLDialect), and the name map
of the two dialects' device functions against the reference (parsed from the sources, not imported).
"""
from __future__ import annotations

import ast
import math
import os
import re
import subprocess
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest

from kernels import model as M
from kernels import reference as R
from designs import mixed_symmetry_batch, random_designs, shared_motion_batch, to_design, two_eccentric_gears

ROOT = Path(__file__).resolve().parents[1]
UM = 1000.0                   # µm per mm
TOL64 = 1e-3 / UM             # float64, every length: 1e-3 µm (both former files)
TOL32 = 0.02 / UM             # float32 sweep of a single design, and of the harmonics test
EVAL_TOL32 = 0.03 / UM        # float32 evaluate and sweep_minima: 0.03 µm + 2.5e-7 r_G (both files)
EVAL_TOL32_PER_R = 2.5e-7
MIRROR_TOL32 = 0.05 / UM      # float32 whole sweep / asymmetric cycles (the OpenCL file's bound)
PSI_TOL64 = 1e-4              # rad: the ψ of a minimum, where it is unique
AMBIGUOUS = 0.05 / UM         # two minima within 0.05 µm: either ψ is right
HAND_TOL = 0.01 / UM          # flank backlash against 2 m (ξ_G − ξ_R) sin α0
LENGTH_KEYS = ("min_h_rg", "min_h_gr", "min_gap", "backlash", "radial_major_tip",
               "radial_major_root", "radial_minor_tip")
METRIC_KEYS = ("h_rg", "h_gr", "gap")
EVAL_OPTS = R.Options(psi_samples=181, engaged_thresholds=(0.005, 0.02))
STAGES = ["inputs", "upload", "kinematics", "deep", "sweep", "refine", "finish", "read"]


def checked_keys(engine) -> tuple:
    """The keys of evaluate held to the length bound: every length, and in float64 the engaged teeth
    too (to 1e-6, as both former files). Engaged teeth in float32 are a count of teeth, not a length,
    and neither former file bounded them in a test that ran (tests/test_opencl_kernels.py applied its
    float32 length bounds to them only on a device without float64; kernels/opencl_kernels.py gives
    0.009 teeth measured): float32 runs check their shape only."""
    return LENGTH_KEYS + ("engaged_teeth",) if engine.f64 else LENGTH_KEYS


def sweep_bound32(r_g, r_r, large_set):
    """The float32 bound [mm] of h_RG, h_GR and gap_c of ``sweep``, per design (r_G, r_R [mm]: the
    pitch radii), the same for both dialects (whose float32 errors agree: measured on PoCL 3.1 and
    Warp "cpu" alike). The two former files bound their own set each: tests/test_warp_kernels.py the
    240 designs, 0.01 µm where r_G ≤ 50 mm and 0.02 µm everywhere (measured 0.0049 and 0.0185 µm);
    tests/test_opencl_kernels.py the 2000 designs, 0.02 µm for r_R < 128 mm and 0.025 µm above
    (measured 0.0211 µm at r_R ≈ 145–153 mm, of which 0.013 µm is the rounding of the inputs to
    float32). Both dialects are held to both files' bounds on both sets, the tighter where they
    differ, except at r_R ≥ 128 mm on the 2000 designs (``large_set``), where the Warp file's 0.02 µm
    (never run there) does not hold in either dialect (0.0211 µm): there the OpenCL file's 0.025 µm."""
    top = np.where(r_r >= 128.0, 0.025 / UM, 0.02 / UM) if large_set else np.full(np.shape(r_g), 0.02 / UM)
    return np.where(r_g <= 50.0, 0.01 / UM, top)


def pitch_radii(design):
    """(r_G, r_R) [mm], arrays (n,), of a Design or a batch."""
    n = M.batch_size(design)
    m = np.broadcast_to(np.asarray(design.module, dtype=float), (n,))
    return (m * np.broadcast_to(np.asarray(design.z_circ, dtype=float), (n,)) / 2,
            m * np.broadcast_to(np.asarray(design.z_flex, dtype=float), (n,)) / 2)


# ----------------------------------------------------------------------------------------- engines

@dataclass(frozen=True)
class Engine:
    """One dialect on one device in one precision, with the public entry points of its module."""
    dialect: str          # "warp" or "opencl"
    module: object        # kernels.warp_kernels or kernels.opencl_kernels
    device: object        # Warp: a device alias ("cpu", "cuda:0"); OpenCL: a pyopencl Device
    device_name: str
    precision: str        # "float32" or "float64"

    @property
    def f64(self) -> bool:
        return self.precision == "float64"

    def at(self, precision: str) -> "Engine":
        return replace(self, precision=precision)

    def sweep(self, design, psi):
        return self.module.sweep(design, psi, device=self.device, precision=self.precision)

    def evaluate(self, design, opts=None, **kw):
        return self.module.evaluate(design, opts, device=self.device, precision=self.precision, **kw)

    def evaluate_launch(self, design, opts, stages=None):
        return self.module.evaluate_launch(design, opts, self.device, self.precision, stages)

    def evaluate_collect(self, handle):
        return self.module.evaluate_collect(handle)

    def sweep_minima(self, design, n_psi, with_gap=True):
        return self.module.sweep_minima(design, n_psi, device=self.device, precision=self.precision,
                                        with_gap=with_gap)


def _warp_devices():
    """(kernels.warp_kernels, its devices: "cpu" and every CUDA device Warp reports), or (None, why
    not)."""
    try:
        import warp as wp
        from kernels import warp_kernels as WK
    except Exception as exc:  # noqa: BLE001 - any failure to import is a skip
        return None, f"warp does not import ({type(exc).__name__}: {exc})"
    try:
        WK.build("float32")      # initialises Warp as the project does (kernel cache, quiet init)
        return WK, ["cpu"] + [d.alias for d in wp.get_cuda_devices()]
    except Exception as exc:  # noqa: BLE001
        return None, f"warp does not initialise ({type(exc).__name__}: {exc})"


def _opencl_devices():
    """(kernels.opencl_kernels, every device it lists), or (None, why not)."""
    try:
        import pyopencl  # noqa: F401
        from kernels import opencl_kernels as K
    except Exception as exc:  # noqa: BLE001
        return None, f"pyopencl does not import ({type(exc).__name__}: {exc})"
    try:
        found = K.devices()
    except Exception as exc:  # noqa: BLE001 - no ICD loader, broken platform
        return None, f"no OpenCL platform ({type(exc).__name__}: {exc})"
    if not found:
        return None, "no OpenCL device"
    return K, found


def _short(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name.strip())[:32]


def _collect():
    """pytest params: every engine (an unavailable dialect as one skipped param), and the OpenCL
    devices alone (for the tests of that dialect)."""
    engines, cl_devices = [], []
    WK, found = _warp_devices()
    if WK is None:
        engines.append(pytest.param(None, id="warp-unavailable", marks=pytest.mark.skip(reason=found)))
    else:
        for dev in found:
            for prec in ("float64", "float32"):     # Warp has float64 on every device it supports
                engines.append(pytest.param(Engine("warp", WK, dev, dev, prec), id=f"warp-{dev}-{prec}"))
    K, found = _opencl_devices()
    if K is None:
        engines.append(pytest.param(None, id="opencl-unavailable", marks=pytest.mark.skip(reason=found)))
        cl_devices.append(pytest.param(None, id="opencl-unavailable", marks=pytest.mark.skip(reason=found)))
    else:
        for i, dev in enumerate(found):
            name = f"{dev.name.strip()} ({dev.platform.name.strip()} {dev.platform.version.strip()})"
            tag = f"opencl{i}-{_short(dev.name)}"
            cl_devices.append(pytest.param(dev, id=tag))
            for prec in ("float64", "float32"):
                marks = ()
                if prec == "float64" and not K.has_fp64(dev):
                    marks = pytest.mark.skip(reason=f"OpenCL device {name} has no float64 (cl_khr_fp64)")
                engines.append(pytest.param(Engine("opencl", K, dev, name, prec), id=f"{tag}-{prec}",
                                            marks=marks))
    return engines, cl_devices


ENGINES, CL_DEVICES = _collect()


@pytest.fixture(scope="module", params=ENGINES)
def engine(request) -> Engine:
    return request.param


# ---------------------------------------------------------------- data sets and their references

@pytest.fixture(scope="module")
def designs4242():
    """2000 seeded random valid designs, (dict, Design) pairs; the first 240 are the smaller set."""
    return random_designs(4242, 2000)


@pytest.fixture(scope="module")
def sweep_sets(designs4242):
    """name -> (designs (dict, Design), batch, psi (n, k), reference (h_RG, h_GR, gap_c)), the major
    (ψ = 0) and minor (ψ = π/2) axes among the ψ of every design."""
    def make(count, seed, k):
        pairs = designs4242[:count]
        batch = M.stack_designs([d for _, d in pairs])
        M.validate(batch)
        psi = np.random.default_rng(seed).uniform(-math.pi / 2, math.pi / 2, (count, k))
        psi[:, 0] = 0.0
        psi[:, 1] = math.pi / 2
        return pairs, batch, psi
    pairs, batch, psi = make(240, 99, 48)
    ref = tuple(np.concatenate([R.Clearance(d).sweep(psi[i:i + 1])[j] for i, (_, d) in enumerate(pairs)])
                for j in range(3))                         # each design alone
    small = (pairs, batch, psi, ref)
    pairs, batch, psi = make(2000, 7, 40)
    large = (pairs, batch, psi, R.Clearance(batch).sweep(psi))   # the batch at once
    return {"240x48-each": small, "2000x40-batch": large}


def test_sweep_sets_cover_both_regimes(sweep_sets):
    """Both sets hold feasible and interfering designs, harmonics, neutral radii and many Z."""
    pairs, _, _, ref = sweep_sets["240x48-each"]
    gap_min = ref[2].min(axis=1)
    assert np.sum(gap_min > 0) >= 20 and np.sum(gap_min < -0.01) >= 20
    assert sum("harmonics" in des for des, _ in pairs) >= 30
    assert sum("neutral_radius" in des for des, _ in pairs) >= 20
    assert len({des["z_flex"] for des, _ in pairs}) >= 100
    r_g = np.array([des["module"] * des["z_circ"] / 2 for des, _ in pairs])
    assert (r_g <= 50.0).sum() >= 150               # the designs of the Warp float32 bound 0.01 µm
    pairs, _, _, ref = sweep_sets["2000x40-batch"]
    designs = [d for _, d in pairs]
    assert sum(bool(d.harmonics) for d in designs) > 0.2 * len(designs)
    assert sum(d.neutral_radius is not None for d in designs) > 0.1 * len(designs)
    assert np.all(np.isfinite(ref[2]))
    assert (ref[2] < 0).any() and (ref[2] > 0).any()


def test_batch_equals_single_designs_in_the_reference(sweep_sets):
    """stack_designs (merged harmonics, filled-in neutral radius) changes no design's values."""
    pairs, _, psi, ref = sweep_sets["2000x40-batch"]
    for i in range(0, len(pairs), 97):
        one = R.Clearance(pairs[i][1]).sweep(psi[i:i + 1])
        for a, b in zip(one, ref):
            np.testing.assert_allclose(a[0], b[i], rtol=0, atol=1e-12)


# ------------------------------------------------------------------------------------------ sweep

@pytest.mark.parametrize("set_name", ["240x48-each", "2000x40-batch"])
def test_sweep_matches_reference(engine, sweep_sets, set_name, record_property):
    """h_RG, h_GR, gap_c of every (design, ψ) of the set, one launch: float64 to 1e-3 µm; float32
    within sweep_bound32. Float64 arrays of the shape of ψ."""
    _, batch, psi, ref = sweep_sets[set_name]
    out = engine.sweep(batch, psi)
    assert all(o.shape == psi.shape and o.dtype == np.float64 for o in out)
    err = np.max([np.max(np.abs(o - r), axis=1) for o, r in zip(out, ref)], axis=0)   # per design
    r_g, r_r = pitch_radii(batch)
    worst = [float(np.max(np.abs(o - r))) * UM for o, r in zip(out, ref)]
    print(f"\n{engine.dialect} {engine.device_name} {engine.precision} sweep {set_name}: max |error| "
          f"[µm] h_RG, h_GR, gap_c {worst}; r_G <= 50 mm: {err[r_g <= 50].max() * UM:.4f}; "
          f"r_R < 128 mm: {err[r_r < 128].max() * UM:.4f}", file=sys.stderr)
    record_property("sweep_max_error_um", float(err.max() * UM))
    limit = TOL64 if engine.f64 else sweep_bound32(r_g, r_r, large_set=set_name == "2000x40-batch")
    bad = np.flatnonzero(err > limit)
    assert bad.size == 0, [(int(i), err[i] * UM, r_g[i]) for i in bad[:5]]


def test_single_design_and_shared_psi(engine):
    """A scalar Design at a shared ψ of shape (k,): the MODEL.md §3 corner-meets-corner design over a
    full turn, and another design over half a turn; results (1, k); gap_c never exceeds either corner
    clearance. float64 to 1e-3 µm, float32 to 0.02 µm."""
    tol = TOL64 if engine.f64 else TOL32
    cases = [(M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.0, x_circ=0.5, w0=0.2),
              np.linspace(-math.pi, math.pi, 241)),
             (M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2),
              np.linspace(-math.pi / 2, math.pi / 2, 181))]
    for d, psi in cases:
        M.validate(d)
        ref = R.Clearance(d).sweep(psi[None, :])
        out = engine.sweep(d, psi)
        for a, b in zip(out, ref):
            assert a.shape == (1, psi.size)
            np.testing.assert_allclose(a, b, rtol=0, atol=tol)
        h_rg, h_gr, gap = out
        assert np.all(gap <= h_rg) and np.all(gap <= h_gr)


def test_eccentric_and_sine_harmonics(engine):
    """Odd and sine terms of w(ψ) (an n = 1 eccentricity, a b_3 term) over a full turn."""
    d = M.Design(z_flex=np.array([160.0, 100.0]), z_circ=np.array([162.0, 102.0]), module=0.25,
                 x_flex=np.array([0.2, 0.5]), x_circ=np.array([0.6, 0.9]), w0=0.25,
                 harmonics=((1, np.array([0.01, -0.02]), np.array([0.005, 0.0])),
                            (3, 0.0, np.array([0.004, -0.003]))))
    M.validate(d)
    psi = np.linspace(-math.pi, math.pi, 121)
    ref = R.Clearance(d).sweep(np.broadcast_to(psi, (2, psi.size)))
    err = max(float(np.max(np.abs(o - r))) for o, r in zip(engine.sweep(d, psi), ref))
    assert err <= (TOL64 if engine.f64 else TOL32), err * UM


def test_bad_arguments(engine):
    """An unknown precision and a ψ of three dimensions are refused, naming the argument."""
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.0, x_circ=0.5, w0=0.2)
    bad = engine.at("float16")
    with pytest.raises(ValueError, match="precision"):
        bad.sweep(d, np.zeros(3))
    with pytest.raises(ValueError, match="precision"):
        bad.evaluate(d)
    with pytest.raises(ValueError, match="precision"):
        bad.sweep_minima(d, 5)
    with pytest.raises(ValueError, match="psi"):
        engine.sweep(d, np.zeros((2, 2, 2)))


def test_too_few_samples_are_refused(engine):
    """One ψ sample is no sweep: evaluate and sweep_minima refuse it (ValueError)."""
    d = M.Design(z_flex=200, z_circ=202, module=0.2, w0=0.2)
    with pytest.raises(ValueError):
        engine.evaluate(d, R.Options(psi_samples=1))
    with pytest.raises(ValueError):
        engine.sweep_minima(d, 1)


def test_refine_candidates_beyond_three_is_refused(engine):
    """The kernels keep the three best local minima of each metric: more candidates is an error, not a
    silently wrong refinement."""
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.75, w0=0.2)
    with pytest.raises(ValueError, match="refine_candidates"):
        engine.evaluate(d, R.Options(psi_samples=31, refine_candidates=4))


# --------------------------------------------------------------------------------------- evaluate

EVAL_SEEDS = {"float64": 99, "float32": 123}


@pytest.fixture(scope="module")
def eval_refs(designs4242):
    """(name, precision) -> (designs, batch, reference.evaluate, designs alone or None), cached:
    "100-each" the first 100 of the 4242 designs, each evaluated alone (the reference's own
    batching), for both precisions; "300-batch" 300 designs of the precision's seed as one batch."""
    cache = {}

    def get(name, precision):
        key = (name, precision if name == "300-batch" else None)
        if key not in cache:
            if name == "100-each":
                designs = [d for _, d in designs4242[:100]]
                refs = [R.evaluate(d, EVAL_OPTS) for d in designs]
                ref = {k: np.concatenate([np.asarray(r[k]) for r in refs]) for k in refs[0]}
                cache[key] = designs, M.stack_designs(designs), ref, designs
            else:
                designs = [d for _, d in random_designs(EVAL_SEEDS[precision], 300)]
                batch = M.stack_designs(designs)
                cache[key] = designs, batch, R.evaluate(batch, EVAL_OPTS), None
        return cache[key]
    return get


def test_evaluate_sets_cover_feasible_and_overlapping_designs(eval_refs):
    for precision in ("float64", "float32"):
        ref = eval_refs("300-batch", precision)[2]
        assert ref["feasible"].any() and not ref["feasible"].all()
        assert (ref["min_gap"] < 0).sum() > 10         # the deepest-overlap search is exercised
        assert (ref["min_gap"] > 0).sum() > 10


@dataclass
class Evaluated:
    name: str
    designs: list
    batch: M.Design
    ref: dict
    alone: list | None       # the designs, where the reference evaluated each alone
    out: dict
    limit: np.ndarray        # the bound [mm] of every length, per design


@pytest.fixture(scope="module", params=["100-each", "300-batch"])
def evaluated(request, engine, eval_refs):
    designs, batch, ref, alone = eval_refs(request.param, engine.precision)
    out = engine.evaluate(batch, EVAL_OPTS)
    r_g, _ = pitch_radii(batch)
    limit = np.full(len(designs), TOL64) if engine.f64 else EVAL_TOL32 + EVAL_TOL32_PER_R * r_g
    return Evaluated(request.param, designs, batch, ref, alone, out, limit)


def test_evaluate_has_the_reference_keys_shapes_and_types(evaluated):
    out, ref = evaluated.out, evaluated.ref
    assert set(out) == set(ref)
    for k in ref:
        assert out[k].shape == ref[k].shape, k
        assert np.all(np.isfinite(out[k])), k
    assert out["engaged_teeth"].shape == (len(evaluated.designs), 2)
    assert out["feasible"].dtype == bool


def test_evaluate_matches_reference(engine, evaluated):
    """Every reduction of the kernels (streamed sweep, deepest overlap, refinement, backlash, engaged
    teeth, radial clearances, feasible) against the reference: float64 every length and the engaged
    teeth to 1e-6 mm and feasible equal; float32 every length to 0.03 µm + 2.5e-7 r_G (measured 0.024
    µm), feasible equal wherever the reference's min_gap is farther from 0 than that (as gap ≤ h_RG,
    h_GR, this includes every design whose three minima are all that far, the OpenCL file's set)."""
    out, ref, limit = evaluated.out, evaluated.ref, evaluated.limit
    lines = []
    for k in checked_keys(engine):
        err = np.abs(out[k] - ref[k])
        lim = limit[:, None] if err.ndim == 2 else limit
        lines.append(f"{k} {err.max() * UM:.3g} µm")
        worst = int(np.argmax((err - lim).reshape(len(limit), -1).max(axis=1)))    # design index
        assert not (err > lim).any(), (k, err.max() * UM, worst)
    if engine.f64:
        np.testing.assert_array_equal(out["feasible"], ref["feasible"])
    else:
        clear = np.abs(ref["min_gap"]) > limit
        np.testing.assert_array_equal(out["feasible"][clear], ref["feasible"][clear])
    print(f"\n{engine.dialect} {engine.device_name} {engine.precision} evaluate {evaluated.name}: "
          "max |kernel − reference| " + "; ".join(lines), file=sys.stderr)


def _metric_at(design, name, psi):
    """The reference's metric ``name`` of every design at its own ψ (n,)."""
    return R.Clearance(design).metric(name)(np.asarray(psi, dtype=float)[:, None])[:, 0]


def test_evaluate_minima_locations(engine, evaluated):
    """The reference's metric at the kernel's ψ is the kernel's minimum (a location check that holds
    where two minima tie too), to the bound of the lengths. float64: where the ψ differ by more than
    1e-4 rad the reference's metric there is within 0.05 µm of its minimum (an ambiguous minimum), at
    most 10 % of the minima are such; and |ψ| of the h_RG minimum agrees to 1e-4 rad for more than
    95 % of the designs. Where the reference evaluated each design alone, every tenth design's metric
    is also evaluated alone."""
    out, ref, batch, tol = evaluated.out, evaluated.ref, evaluated.batch, evaluated.limit
    period = M.cycle_period(batch)
    far_total = 0
    for name in METRIC_KEYS:
        at_kernel = _metric_at(batch, name, out[f"psi_{name}"])
        err = np.abs(at_kernel - out[f"min_{name}"])
        assert not (err > tol).any(), (name, err.max() * UM)
        if evaluated.alone is not None:
            for i in range(0, len(evaluated.alone), 10):
                at = _metric_at(evaluated.alone[i], name, out[f"psi_{name}"][i:i + 1])[0]
                assert abs(at - out[f"min_{name}"][i]) <= tol[i], (i, name)
        if not engine.f64:
            continue
        d = out[f"psi_{name}"] - ref[f"psi_{name}"]
        d = np.abs(d - period * np.round(d / period))
        far = d > PSI_TOL64
        # a different ψ is only right where the reference's metric there is as low as its minimum
        assert np.all(np.abs(at_kernel[far] - ref[f"min_{name}"][far]) <= AMBIGUOUS), name
        far_total += int(far.sum())
    if engine.f64:
        assert far_total <= 0.1 * 3 * len(evaluated.designs), far_total
        close = np.abs(np.abs(out["psi_h_rg"]) - np.abs(ref["psi_h_rg"])) < PSI_TOL64
        assert close.mean() > 0.95, close.mean()


@pytest.fixture(scope="module")
def margin_cases():
    """(design, options, reference.evaluate): a plain Design, one with a sine harmonic (not
    mirror-symmetric), one of three waves; three thresholds and a gap margin just above the design's
    minimum gap, so that it is not feasible."""
    designs = [M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2),
               M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2,
                        harmonics=((4, 0.004, 0.003),)),
               M.Design(z_flex=150, z_circ=153, module=0.25, x_flex=0.5, x_circ=0.8, w0=0.35, waves=3)]
    cases = []
    for d in designs:
        ref0 = R.evaluate(d, R.Options(psi_samples=241))
        opts = R.Options(psi_samples=241, engaged_thresholds=(0.0, 0.01, 0.05),
                         margin_gap=float(ref0["min_gap"][0]) + 1e-4)
        cases.append((d, opts, R.evaluate(d, opts)))
    return cases


def test_evaluate_single_design_margins_and_thresholds(engine, margin_cases):
    """A plain Design, margins that change feasible, three thresholds, a sine harmonic (not
    mirror-symmetric) and another wave count."""
    tol = TOL64 if engine.f64 else EVAL_TOL32 + EVAL_TOL32_PER_R * 40.0
    for d, opts, ref in margin_cases:
        out = engine.evaluate(d, opts)
        assert not out["feasible"][0] and not ref["feasible"][0]
        assert out["engaged_teeth"].shape == ref["engaged_teeth"].shape == (1, 3)
        for k in checked_keys(engine):
            assert out[k].shape == ref[k].shape
            np.testing.assert_allclose(out[k], ref[k], rtol=0, atol=tol, err_msg=k)
        for name in METRIC_KEYS:
            at = _metric_at(d, name, out[f"psi_{name}"])
            np.testing.assert_allclose(at, out[f"min_{name}"], rtol=0, atol=tol)


@pytest.fixture(scope="module")
def mixed_symmetry():
    """The batch of tests/designs.mixed_symmetry_batch and its reference.evaluate, mirror off and on."""
    batch = mixed_symmetry_batch()
    runs = {}
    for mirror in (False, True):
        opts = R.Options(psi_samples=121, engaged_thresholds=(0.005,), mirror=mirror)
        runs[mirror] = opts, R.evaluate(batch, opts)
    return batch, runs


def test_whole_sweep_and_asymmetric_cycles_match_reference(engine, mixed_symmetry):
    """The whole sweep (opts.mirror off, and designs whose cycle has no mirror symmetry: sine terms)
    against the reference: the default runs above take the half sweep of every design of the seeded
    sets, which are all mirror-symmetric. float64 to 1e-6 mm; float32 to 0.05 µm."""
    tol = TOL64 if engine.f64 else MIRROR_TOL32
    keys = checked_keys(engine)
    batch, runs = mixed_symmetry
    for mirror, (opts, ref) in runs.items():
        out = engine.evaluate(batch, opts)
        for k in keys:
            assert np.abs(out[k] - ref[k]).max() <= tol, (mirror, k, np.abs(out[k] - ref[k]).max() * UM)


def test_pruned_evaluation_equals_the_full_sweep(engine):
    """Options.prune (the default: the samples reference.pruned_sweep skips, and no refinement of a
    candidate that cannot be the best) gives the engine's own full-sweep results, on designs with and
    without overlap (w0 raised by 15 % on half of them), two thresholds: float64 every length and
    the engaged teeth to 1e-9 mm, float32 to its evaluate bound; feasible equal."""
    designs = [d for _, d in random_designs(4343, 40)]
    designs += [d.with_(w0=1.15 * float(d.w0)) for d in designs[:20]]
    batch = M.stack_designs(designs)
    thr = (0.005, 0.02)
    full = engine.evaluate(batch, R.Options(engaged_thresholds=thr, prune=False))
    pr = engine.evaluate(batch, R.Options(engaged_thresholds=thr, prune=True))
    r_g, _ = pitch_radii(batch)
    limit = np.full(len(designs), 1e-9) if engine.f64 else EVAL_TOL32 + EVAL_TOL32_PER_R * r_g
    assert (full["min_gap"] < 0).sum() > 10 and (full["min_gap"] > 0).sum() > 10
    for k in checked_keys(engine):
        err = np.abs(pr[k] - full[k])
        lim = limit[:, None] if err.ndim == 2 else limit
        assert not (err > lim).any(), (k, err.max() * UM)
    np.testing.assert_array_equal(pr["feasible"], full["feasible"])


@pytest.mark.parametrize("kinematics", ["exact", "first-order"])
def test_shared_kinematics_change_no_result(engine, kinematics, monkeypatch):
    """Shared kinematics (issue 20): on tests/designs.shared_motion_batch (4 motions, 80 designs, one
    group shifted off its motion's placement) every block the engine evaluates makes a placement table
    (kernels.pipeline.motions: at most 4 rows; in blocks of 20, four tables of 1 or 2 and the same
    results bit for bit), and its results equal those with every design placing its own teeth
    (SHARE_KINEMATICS off) and the reference: float64 to 1e-9 mm, float32 to its evaluate bound;
    feasible equal."""
    batch = shared_motion_batch(kinematics)
    opts = R.Options(psi_samples=181, engaged_thresholds=(0.005, 0.02))
    from kernels import pipeline as P
    found = []
    real = P.motions
    monkeypatch.setattr(P, "motions", lambda *a, **k: found.append(real(*a, **k)) or found[-1])
    shared = engine.evaluate(batch, opts)
    assert found and all(f is not None and f[0].size <= 4 for f in found), found
    # in blocks of 20 (each with its rows of the batch's series and its own table of 1 or 2 motions)
    found.clear()
    blocks = engine.evaluate(batch, opts, block=20)
    assert len(found) == 4 and all(f is not None and f[0].size <= 2 for f in found), found
    for k in shared:
        np.testing.assert_array_equal(blocks[k], shared[k], err_msg=k)
    monkeypatch.setattr(P, "SHARE_KINEMATICS", False)
    own = engine.evaluate(batch, opts)
    ref = R.evaluate(batch, opts)
    r_g, _ = pitch_radii(batch)
    limit = np.full(r_g.size, 1e-9) if engine.f64 else EVAL_TOL32 + EVAL_TOL32_PER_R * r_g
    assert (ref["min_gap"] < 0).sum() > 5 and (ref["min_gap"] > 0).sum() > 5
    for other in (own, ref):
        for k in checked_keys(engine):
            err = np.abs(shared[k] - other[k])
            lim = limit[:, None] if err.ndim == 2 else limit
            assert not (err > lim).any(), (k, err.max() * UM)
        np.testing.assert_array_equal(shared["feasible"], other["feasible"])


def test_designs_grouped_by_wave_generator_give_the_same_results(engine, monkeypatch):
    """kernels.pipeline.wave_order (on a GPU by default: a warp holds designs of one wave
    generator), made to run on this engine: a grid of 5 × 4 profile shifts × 3 w0 in a study's C order
    (w0 fastest) evaluated grouped equals the batch evaluated as given, bit for bit in every key, in
    one block and in blocks of 7; the grouped batch itself, given as it is, the same rows."""
    from kernels import pipeline as P
    xr, xg, w = np.meshgrid(np.linspace(-0.2, 1.2, 5), np.linspace(-0.2, 1.4, 4), [0.17, 0.2, 0.23],
                            indexing="ij")
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=xr.ravel(), x_circ=xg.ravel(), w0=w.ravel())
    opts = R.Options(psi_samples=121, engaged_thresholds=(0.005,))
    monkeypatch.setattr(P, "GROUP_WAVES", False)
    plain = engine.evaluate(d, opts)
    monkeypatch.setattr(P, "GROUP_WAVES", True)
    seen = []
    real = P.in_order
    monkeypatch.setattr(P, "in_order", lambda r, o: seen.append(o) or real(r, o))
    for block in (None, 7):
        grouped = engine.evaluate(d, opts) if block is None else engine.evaluate(d, opts, block=block)
        assert len(seen) == 1 and seen.pop() is not None
        assert (plain["min_gap"] < 0).any() and (plain["min_gap"] > 0).any()
        for k in plain:
            np.testing.assert_array_equal(grouped[k], plain[k], err_msg=k)
    # a batch already in that order is evaluated as it is (its series solved once, handed on)
    order = P.wave_order(d)
    ordered = engine.evaluate(M.take_designs(d, order), opts)
    assert not seen
    for k in plain:
        np.testing.assert_array_equal(ordered[k], plain[k][order], err_msg=k)


def test_a_valley_with_two_local_minima_is_refined_from_both_candidates(engine):
    """The design of tests/test_reference.py's test of that name (200/202, m 0.2, ξ_R 0.6522,
    ξ_G −0.1304, w0 = m; two local minima of gap(ψ) in one valley, −136.65 and −137.03 µm, found from
    different candidates): the engine reports the lower one, as the reference (float64 within TOL64,
    float32 within its evaluate bound), 0.3 µm below the other, and its ψ within 1e-4 rad."""
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=-0.2 + 1.4 * 14 / 23,
                 x_circ=-0.2 + 1.6 / 23, w0=0.2)
    ref = R.evaluate(d)
    got = engine.evaluate(M.stack_designs([d]), R.Options())
    r_g, _ = pitch_radii(M.stack_designs([d]))
    bound = TOL64 if engine.f64 else EVAL_TOL32 + EVAL_TOL32_PER_R * float(r_g[0])
    assert abs(float(got["min_gap"][0]) - float(ref["min_gap"][0])) < bound
    assert float(got["min_gap"][0]) < -0.13665 - 0.3 / UM
    assert abs(float(got["psi_gap"][0]) - float(ref["psi_gap"][0])) < 1e-4


def test_deepest_overlap_searches_every_piece_whole(engine):
    """The deepest overlap at single ψ (a sweep 1e-9 rad wide centred there: psi_centre and
    Options.period) against the reference's Clearance.deepen, on interfering designs of the
    benchmark grid (Z 200/202, m 0.2) at 24 ψ each: float64 to 1e-6 mm, float32 to its evaluate
    bound. Among them one whose deepest point lies in the outer part of the flexspline tip land
    (ξ_R 0.774, ξ_G 0.078, w0 0.1933 mm, ψ 81°: −131.04 µm; the dense polygons give −130.85 µm):
    the kernels' search took a golden step before its first evaluation and so searched only the first
    62 % of every piece, and returned the candidate gap there (−114.72 µm)."""
    psi0 = [1.413716694115407] + list(np.linspace(0.05, 1.55, 23))
    picks = [(0.7739130434782608, 0.07826086956521738, 0.19333333333333336),
             (0.5, 0.2, 0.24), (1.0, 0.4, 0.22), (0.2, -0.1, 0.2)]
    designs = [M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=xr, x_circ=xg, w0=w, psi_centre=p)
               for xr, xg, w in picks for p in psi0]
    batch = M.stack_designs(designs)
    opts = R.Options(period=1e-9, psi_samples=7, engaged_thresholds=(0.005,))
    ref = R.evaluate(batch, opts)
    out = engine.evaluate(batch, opts)
    assert ref["min_gap"][0] < -0.131 and (ref["min_gap"] < 0).sum() > 40
    r_g, _ = pitch_radii(batch)
    limit = np.full(len(designs), TOL64) if engine.f64 else EVAL_TOL32 + EVAL_TOL32_PER_R * r_g
    err = np.abs(out["min_gap"] - ref["min_gap"])
    assert not (err > limit).any(), (err.max() * UM, int(np.argmax(err)))


def test_evaluate_in_pipelined_blocks_equals_one_launch(engine):
    """A batch evaluated in blocks queued one after the other (as on a GPU), and by evaluate_launch
    then evaluate_collect, gives every design the result of one launch, bit for bit; the stages of a
    one-block evaluation are timed (kernels.stages) without changing it."""
    batch = M.stack_designs([d for _, d in random_designs(4242, 23)])
    opts = R.Options(psi_samples=121, engaged_thresholds=(0.005, 0.02))
    one = engine.evaluate(batch, opts)
    blocks = engine.evaluate(batch, opts, block=5)
    stages = {}
    timed = engine.evaluate(batch, opts, stages=stages)
    pair = engine.evaluate_collect(engine.evaluate_launch(batch, opts))
    assert set(pair) == set(one)
    for k in one:
        np.testing.assert_array_equal(blocks[k], one[k], err_msg=k)
        np.testing.assert_array_equal(timed[k], one[k], err_msg=k)
        np.testing.assert_array_equal(pair[k], one[k], err_msg=k)
    assert list(stages) == STAGES
    assert all(v >= 0 for v in stages.values())


def test_group_bounds_in_blocks_and_in_wave_order_keep_each_groups_least_gap(engine):
    """Groups of rows (reference.Options.group_size: kernels.teeth's gears) split across blocks, and
    on a GPU in wave order: each block's bounds are over its part of a group, so each group's least
    values, the ψ of their first rows and the other keys are those without groups, bit for bit (two
    interfering gears with eccentric circular splines, 84 rows each, in blocks of 50; the engaged
    teeth at 0.5 µm)."""
    from kernels import teeth as T
    rows, grouped = two_eccentric_gears(77)
    grouped = replace(grouped, engaged_thresholds=(0.0005,))
    plain = engine.evaluate(rows, replace(grouped, group_size=1))
    reduce = lambda res: T.reduce_rows(res, 2, 42, 2)
    want = reduce(plain)
    assert want["min_gap"].max() < 0
    for got in (engine.evaluate(rows, grouped, block=50), engine.evaluate(rows, grouped)):
        red = reduce(got)
        for k in want:
            np.testing.assert_array_equal(red[k], want[k], err_msg=k)
        for k in ("backlash", "radial_major_tip", "radial_major_root", "radial_minor_tip", "engaged_teeth"):
            np.testing.assert_array_equal(got[k], plain[k], err_msg=k)
        for k in ("min_h_rg", "min_h_gr", "min_gap"):
            assert np.all(got[k].reshape(2, -1) >= want[k][:, None]), k


def test_grouped_rows_are_the_references_row_by_row(engine, monkeypatch):
    """The sweep's pruning against each group's lowest coarse samples (reference.pruned_sweep's
    ``group``; evaluate_low_kernel and evaluate_group_kernel before the sweep): 60 random designs
    (20 with w0 raised 15 %: interfering) in groups of 4, 361 ψ, one block, have the reference's
    grouped min_h_rg, min_h_gr and min_gap row by row to TOL64 (float64 engines: float32 may decide
    a sample near a bound otherwise, which moves a row that is not its group's least), where the
    reference pruning each row against its own samples differs from that by micrometres on some
    rows: the engine prunes as the group rule does."""
    if not engine.f64:
        pytest.skip("float32 rounding moves the rows that are not their group's least (the group "
                    "results: test_group_bounds_in_blocks_and_in_wave_order_keep_each_groups_least_gap)")
    designs = [d for _, d in random_designs(4343, 40)]
    designs += [d.with_(w0=1.15 * float(d.w0)) for d in designs[:20]]
    batch = M.stack_designs(designs)
    grouped = R.Options(group_size=4, psi_samples=361)
    want = R.evaluate(batch, grouped)
    got = engine.evaluate(batch, grouped)
    keys = ("min_h_rg", "min_h_gr", "min_gap")
    for k in keys:
        assert np.abs(got[k] - want[k]).max() <= TOL64, (k, np.abs(got[k] - want[k]).max() * UM)
    sweep = R.pruned_sweep
    monkeypatch.setattr(R, "pruned_sweep", lambda cl, psi, cols, thresholds=(), lip=None, step=None,
                        group=None: sweep(cl, psi, cols, thresholds, lip, step))
    alone = R.evaluate(batch, grouped)
    assert min(np.abs(alone[k] - want[k]).max() for k in keys) > 1e-3, \
        {k: np.abs(alone[k] - want[k]).max() for k in keys}


def test_flank_backlash_by_hand(engine):
    """Backlash from the flanks only (MODEL.md §3): 2 m (ξ_G − ξ_R) sin α0 at w0 = m, case C
    (−177.85 µm) and the other pairs of polygon_reference.hand_pairs, to 0.01 µm."""
    import polygon_reference as P
    pairs = P.hand_pairs()
    batch = M.stack_designs([to_design(des) for des, _ in pairs])
    out = engine.evaluate(batch, R.Options(psi_samples=31))
    np.testing.assert_allclose(out["backlash"], [h for _, h in pairs], rtol=0, atol=HAND_TOL)


# ----------------------------------------------------------------------------------- sweep_minima

@pytest.fixture(scope="module")
def minima_sets(designs4242):
    """name -> (batch, n_psi, reference minima (n, 3) of h_RG, h_GR, gap_c over the same samples)."""
    out = {}
    for name, designs, n_psi in (("240x61", [d for _, d in designs4242[:240]], 61),
                                 ("100x121", [d for _, d in random_designs(555, 100)], 121)):
        batch = M.stack_designs(designs)
        psi = R.sweep_grid(M.cycle_period(batch), n_psi)
        swept = R.Clearance(batch).sweep(np.broadcast_to(psi, (len(designs), n_psi)))
        out[name] = batch, n_psi, np.stack([v.min(axis=1) for v in swept], axis=1)
    return out


@pytest.mark.parametrize("set_name", ["240x61", "100x121"])
def test_sweep_minima_matches_reference_sampled_minima(engine, minima_sets, set_name):
    """sweep_min_kernel (with the gap) and sweep_tips_kernel (tip corners alone, column 2 +inf)
    against the minima of the reference's sweep over the same samples: float64 to 1e-6 mm, float32
    to 0.03 µm + 2.5e-7 r_G."""
    batch, n_psi, ref = minima_sets[set_name]
    r_g, _ = pitch_radii(batch)
    tol = TOL64 if engine.f64 else (EVAL_TOL32 + EVAL_TOL32_PER_R * r_g)[:, None]
    out = engine.sweep_minima(batch, n_psi)
    assert out.shape == ref.shape
    assert np.all(np.abs(out - ref) <= tol), np.abs(out - ref).max() * UM
    tips = engine.sweep_minima(batch, n_psi, with_gap=False)
    assert np.all(np.abs(tips[:, :2] - ref[:, :2]) <= tol)
    assert np.all(np.isinf(tips[:, 2]))


def test_sweep_minima_returns_float64(engine, minima_sets):
    """sweep_minima's array is float64 whatever the kernel's precision (like sweep and evaluate)."""
    batch, n_psi, _ = minima_sets["100x121"]
    assert engine.sweep_minima(batch, n_psi).dtype == np.float64


# -------------------------------------------------------------------------------- one dialect only

DEFAULT_DESIGN = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.0, x_circ=0.5, w0=0.2)


def _same_results(a, b):
    """Bit for bit: tuples / dicts of arrays, or arrays."""
    if isinstance(a, dict):
        assert set(a) == set(b)
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    else:
        for x, y in zip(a, b) if isinstance(a, tuple) else [(a, b)]:
            np.testing.assert_array_equal(x, y)


class TestWarpDialect:
    """kernels/warp_kernels.py alone."""

    def test_defaults(self):
        """Without device and precision: device "cpu", float64 for sweep and evaluate, float32 for
        sweep_minima (the single-design test of the former file called sweep so)."""
        WK, why = _warp_devices()
        if WK is None:
            pytest.skip(why)
        d, psi, opts = DEFAULT_DESIGN, np.linspace(-math.pi, math.pi, 61), R.Options(psi_samples=61)
        _same_results(WK.sweep(d, psi), WK.sweep(d, psi, device="cpu", precision="float64"))
        _same_results(WK.evaluate(d, opts), WK.evaluate(d, opts, device="cpu", precision="float64"))
        _same_results(WK.sweep_minima(d, 61), WK.sweep_minima(d, 61, device="cpu", precision="float32"))

    @pytest.mark.parametrize("precision", ["float32", "float64"])
    def test_a_batch_prepared_ahead_gives_the_same_results(self, precision):
        """warp_kernels.prepare (the host side made ahead, as on a GPU: wave order, blocks, the batch's
        kinematics and ψ bounds; here on the CPU device in blocks of 50) then evaluate(prepared=):
        every result equal bit for bit to evaluate's own in the same blocks (gear groups, which the
        blocks cut: two eccentric gears, 84 rows each; without groups, their rows interleaved so
        that the wave order moves them; at fixed ψ only); prepared for other options, precision or
        batch size is refused (ValueError)."""
        WK, why = _warp_devices()
        if WK is None:
            pytest.skip(why)
        rows, grouped = two_eccentric_gears(78)
        mixed = M.take_designs(rows, np.arange(168).reshape(2, 84).T.reshape(-1))   # gears alternate
        for batch, opts in ((rows, grouped), (mixed, R.Options(psi_samples=121)),
                            (rows, replace(grouped, minima=False))):
            want = WK.evaluate(batch, opts, device="cpu", precision=precision, block=50)
            prep = WK.prepare(batch, opts, precision, cuda=True, block=50)
            assert len(prep.blocks) == 4
            if batch is mixed:
                assert prep.order is not None
            got = WK.evaluate(batch, opts, device="cpu", precision=precision, prepared=prep)
            _same_results(got, want)
        prep = WK.prepare(rows, grouped, precision, cuda=True, block=50)
        other = "float64" if precision == "float32" else "float32"
        for args in ((rows, replace(grouped, psi_samples=61), precision), (rows, grouped, other),
                     (M.take_designs(rows, slice(0, 84)), grouped, precision)):
            with pytest.raises(ValueError, match="prepared"):
                WK.evaluate(args[0], args[1], device="cpu", precision=args[2], prepared=prep)

    @pytest.mark.parametrize("precision", ["float32", "float64"])
    def test_a_gears_engagements_expanded_on_the_device_are_those_of_the_host(self, precision, monkeypatch):
        """A compact block (kernels.inputs.RowRuns: two eccentric gears' engagements, 84 rows each) made
        into its rows by expand_rows_kernel (warp_kernels._gathered, as on a GPU; here on the CPU
        device): geometry, r_m and harmonics equal bit for bit to RowRuns.expand on the host; and the
        evaluation in blocks of 50 (gears cut by them) so gives every result of the host's rows."""
        WK, why = _warp_devices()
        if WK is None:
            pytest.skip(why)
        from kernels import inputs as I
        rows, grouped = two_eccentric_gears(78)
        npt = np.float32 if precision == "float32" else np.float64
        host = WK.design_arrays(rows, npt, compact=True)
        assert isinstance(host[0], I.RowRuns) and host[0].geo.shape[0] == 2
        ns, wp = WK.build(precision), WK._warp()
        keep = []
        got = WK._upload(host, wp, ns, npt, "cpu", gather=True, keep=keep)
        assert keep
        geo, rm, _, a, b, _ = I.expanded(host)
        for dev, want in ((got[0], geo), (got[1], rm), (got[2].a_n, a), (got[2].b_n, b)):
            np.testing.assert_array_equal(dev.numpy(), want)
        np.testing.assert_array_equal(geo, I.kernel_inputs(rows, npt)[0])
        monkeypatch.setattr(WK, "GATHER_ROWS", False)
        want = WK.evaluate(rows, grouped, device="cpu", precision=precision, block=50)
        monkeypatch.setattr(WK, "GATHER_ROWS", True)
        _same_results(WK.evaluate(rows, grouped, device="cpu", precision=precision, block=50), want)

    def test_a_submitted_evaluation_is_read_later_with_the_same_results(self):
        """evaluate_submit queues a batch (here on the CPU device, whose kernels run at their launch)
        and its result() reads it: evaluate's results bit for bit, on either lane of streams, in one
        block or several, from a prepared batch too; read once."""
        WK, why = _warp_devices()
        if WK is None:
            pytest.skip(why)
        rows, grouped = two_eccentric_gears(40)
        for lane, block in ((0, None), (1, None), (0, 30), (1, 30)):
            want = WK.evaluate(rows, grouped, device="cpu", precision="float64", block=block)
            got = WK.evaluate_submit(rows, grouped, device="cpu", precision="float64", block=block, lane=lane)
            _same_results(got.result(), want)
        prep = WK.prepare(rows, grouped, "float64", cuda=True, block=30)
        want = WK.evaluate(None, grouped, device="cpu", precision="float64", prepared=prep)
        got = WK.evaluate_submit(None, grouped, device="cpu", precision="float64", prepared=prep, lane=1)
        _same_results(got.result(), want)
        with pytest.raises(RuntimeError, match="already read"):
            got.result()

    def test_import_does_not_import_warp(self):
        code = "import sys, kernels.warp_kernels; assert 'warp' not in sys.modules, 'warp imported'"
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
        assert res.returncode == 0, res.stderr


class TestOpenCLDialect:
    """kernels/opencl_kernels.py alone."""

    def test_defaults(self):
        """Without device and precision: the first device found, float64 for sweep and evaluate
        (where it has float64), float32 for sweep_minima; the PoCL cache directory is set then too."""
        K, found = _opencl_devices()
        if K is None:
            pytest.skip(found)
        if not K.has_fp64(found[0]):
            pytest.skip("the default OpenCL device has no float64")
        d, psi, opts = DEFAULT_DESIGN, np.linspace(-math.pi, math.pi, 61), R.Options(psi_samples=61)
        _same_results(K.sweep(d, psi), K.sweep(d, psi, device=found[0], precision="float64"))
        assert os.environ.get("POCL_CACHE_DIR")
        _same_results(K.evaluate(d, opts), K.evaluate(d, opts, device=found[0], precision="float64"))
        _same_results(K.sweep_minima(d, 61), K.sweep_minima(d, 61, device=found[0], precision="float32"))

    def test_import_does_not_import_pyopencl(self):
        code = ("import sys; import kernels.opencl_kernels; "
                "sys.exit(1 if 'pyopencl' in sys.modules else 0)")
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
        assert res.returncode == 0, res.stderr

    @pytest.mark.parametrize("cl_device", CL_DEVICES)
    def test_pocl_cache_dir_is_set(self, cl_device):
        from kernels import opencl_kernels as K
        d = M.Design(z_flex=100, z_circ=102, module=0.5, w0=0.5)
        K.sweep(d, np.zeros(2), device=cl_device, precision="float32")
        assert os.environ.get("POCL_CACHE_DIR")

    @pytest.mark.parametrize("cl_device", CL_DEVICES)
    def test_float64_on_a_device_without_fp64_is_a_clear_error(self, cl_device, monkeypatch):
        from kernels import opencl_kernels as K
        monkeypatch.setattr(K, "has_fp64", lambda dev: False)
        d = M.Design(z_flex=200, z_circ=202, module=0.2, w0=0.2)
        with pytest.raises(RuntimeError, match="float64"):
            K.sweep(d, np.zeros(3), device=cl_device, precision="float64")


# ------------------------------------------------------------------------------------- name map

KERNELS = ROOT / "kernels"
# Device functions of one dialect only, allowed to have no twin in the other: never a reference
# name (those must exist in both). A new function in one dialect only fails the test until listed.
DIALECT_ONLY = {
    "warp": {
        "no_best3", "store_best3",   # the Best3 struct (three best local minima) made empty / stored;
                                     # OpenCL keeps them in scalars updated by insert3
        "sample_of",                 # the Sample struct's constructor (C initialises it in place)
        "gap_candidates_from",       # gap_candidates with the outline vertices given (C: its
                                     # vertices argument, and candidate_minima_from)
        "expand_rows_kernel",        # a batch of one gear's engagements made into its rows on a CUDA
                                     # device (kernels.warp.rows); the OpenCL host uploads the rows
    },
    "opencl": {
        "candidate_minima",          # gap_candidates' reductions (tip corners, every candidate) of
                                     # Warp's gap_candidates, split out of it in C
        "candidate_minima_from",     # the same, the outline vertices given (Warp: gap_candidates_from)
        "load_wave",                 # a design's Wave (harmonics, kinematics) from the kernel's
                                     # arguments; Warp passes the arrays to each function
    },
}
C_KEYWORDS = {"if", "for", "while", "switch", "return", "sizeof", "do", "else"}


REFERENCE_FILES = ("reference.py", "cycle.py")   # the reference and its reductions over the cycle


def reference_names() -> set:
    """Top-level functions and Clearance methods of kernels/reference.py and kernels/cycle.py,
    leading underscores stripped (dunder methods left out)."""
    names = set()
    for node in [n for f in REFERENCE_FILES
                 for n in ast.parse((KERNELS / f).read_text(encoding="utf-8")).body]:
        if isinstance(node, ast.FunctionDef):
            names.add(node.name.lstrip("_"))
        elif isinstance(node, ast.ClassDef) and node.name == "Clearance":
            names |= {f.name.lstrip("_") for f in node.body if isinstance(f, ast.FunctionDef)
                      and not (f.name.startswith("__") and f.name.endswith("__"))}
    return names


def _is_warp_decorator(dec) -> bool:
    """``@wp.func`` or ``@wp.kernel``, called with arguments or not."""
    dec = dec.func if isinstance(dec, ast.Call) else dec
    return (isinstance(dec, ast.Attribute) and dec.attr in ("func", "kernel")
            and isinstance(dec.value, ast.Name) and dec.value.id == "wp")


def warp_sources() -> list:
    return [p for p in [KERNELS / "warp_kernels.py", *sorted((KERNELS / "warp").rglob("*.py"))]
            if p.is_file()]


def warp_names() -> set:
    """Every function decorated @wp.func / @wp.kernel (at any depth: the closures of the builders) in
    kernels/warp_kernels.py and kernels/warp/**.py."""
    names = set()
    for path in warp_sources():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef) and any(map(_is_warp_decorator, node.decorator_list)):
                names.add(node.name)
    return names


def opencl_sources() -> list:
    return [p for p in [KERNELS / "clearance.cl", *sorted((KERNELS / "opencl").glob("*.cl"))] if p.is_file()]


C_DEFINITION = re.compile(r"^(?:__kernel\s+|kernel\s+)?(?:(?:static|inline)\s+)*[A-Za-z_]\w*[\s*]+"
                          r"([A-Za-z_]\w*)\s*\([^;{}]*?\)\s*\{", re.MULTILINE)


def opencl_names() -> set:
    """Every C function defined (a body, not a prototype) at the start of a line in
    kernels/clearance.cl and kernels/opencl/*.cl, comments removed."""
    names = set()
    for path in opencl_sources():
        text = path.read_text(encoding="utf-8")
        text = re.sub(r"/\*.*?\*/", " ", text, flags=re.DOTALL)
        text = re.sub(r"//[^\n]*", "", text)
        names |= set(C_DEFINITION.findall(text)) - C_KEYWORDS
    return names


def test_kernel_function_names_match_across_dialects():
    """Every kernel function named after a reference function exists in both dialects (and in the
    reference); every other function of one dialect is listed in DIALECT_ONLY; every name listed
    there is in that dialect only."""
    ref, warp, opencl = reference_names(), warp_names(), opencl_names()
    assert warp_sources() and opencl_sources()
    assert len(ref & warp & opencl) >= 25, sorted(ref & warp & opencl)   # the parsers found them
    assert sorted((warp & ref) - opencl) == [], "reference-named Warp functions missing in OpenCL"
    assert sorted((opencl & ref) - warp) == [], "reference-named OpenCL functions missing in Warp"
    assert sorted(warp - opencl - DIALECT_ONLY["warp"]) == [], "Warp-only functions not in DIALECT_ONLY"
    assert sorted(opencl - warp - DIALECT_ONLY["opencl"]) == [], "OpenCL-only functions not in DIALECT_ONLY"
    for dialect, own, other in (("warp", warp, opencl), ("opencl", opencl, warp)):
        listed = DIALECT_ONLY[dialect]
        assert sorted(listed & ref) == [], f"{dialect}: reference names cannot be dialect-only"
        assert sorted(listed - own) == [], f"{dialect}: DIALECT_ONLY names no longer defined there"
        assert sorted(listed & other) == [], f"{dialect}: DIALECT_ONLY names now in both dialects"


def test_fixed_psi_only_evaluation_gives_the_full_evaluations_fixed_metrics(engine):
    """reference.Options.minima False (kernels.teeth's engagements whose minima cannot matter): the
    finish alone, whose backlash and radial clearances are the full evaluation's bit for bit (and
    the reference's to its tolerance), min_* +inf, psi_* 0, feasible, engaged teeth 0."""
    from designs import mixed_symmetry_batch
    d = mixed_symmetry_batch()
    full = engine.evaluate(d, R.Options(psi_samples=61))
    fixed = engine.evaluate(d, replace(R.Options(psi_samples=61), minima=False))
    ref = R.evaluate(d, replace(R.Options(psi_samples=61), minima=False))
    assert list(fixed) == list(full) and set(ref) == set(full)
    tol = TOL64 if engine.f64 else 0.05 / 1000
    for k in ("backlash", "radial_major_tip", "radial_major_root", "radial_minor_tip"):
        np.testing.assert_array_equal(fixed[k], full[k], err_msg=k)
        np.testing.assert_allclose(fixed[k], ref[k], rtol=0, atol=tol, err_msg=k)
    for m in R.METRICS:
        assert np.all(np.isinf(fixed[f"min_{m}"])) and np.all(fixed[f"psi_{m}"] == 0.0), m
    assert fixed["feasible"].all() and not np.any(fixed["engaged_teeth"])
    assert fixed["engaged_teeth"].shape == full["engaged_teeth"].shape
