"""The OpenCL kernel (kernels/clearance.cl via kernels/opencl_kernels.py) against the float64 NumPy
reference: h_RG, h_GR and the candidate gap gap_c of ``Clearance.sweep`` on random valid designs,
all designs of a run in one launch, in float64 and float32."""
from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from kernels import model as M
from kernels import reference as R

cl = pytest.importorskip("pyopencl")

from kernels import opencl_kernels as K  # noqa: E402
from designs import mixed_symmetry_batch, random_designs, to_design  # noqa: F401  (the seeded generator)

UM = 1000.0
TOL64 = 1e-3 / UM      # 1e-3 µm
TOL32 = 0.02 / UM      # 0.02 µm: met for pitch radii below 128 mm
TOL32_LARGE = 0.025 / UM   # r_R ≥ 128 mm: ≈ 1.6 float32 ulps of the radius (measured 0.021 µm), of
                           # which 0.013 µm is only the rounding of the inputs to float32


def _device():
    try:
        found = K.devices()
    except Exception as exc:  # no ICD loader, broken platform
        pytest.skip(f"no OpenCL platform: {exc}")
    if not found:
        pytest.skip("no OpenCL device")
    return found[0]


N_DESIGNS = 2000
N_PSI = 40


@pytest.fixture(scope="module")
def case():
    device = _device()
    designs = [d for _, d in random_designs(4242, N_DESIGNS)]
    batch = M.stack_designs(designs)
    psi = np.random.default_rng(7).uniform(-math.pi / 2, math.pi / 2, (len(designs), N_PSI))
    psi[:, 0] = 0.0                       # the major axis
    psi[:, 1] = math.pi / 2               # the minor axis
    ref = R.Clearance(batch).sweep(psi)
    return device, designs, batch, psi, ref


def test_the_random_set_has_both_regimes_and_both_wave_generators(case):
    _, designs, _, _, ref = case
    assert sum(bool(d.harmonics) for d in designs) > 0.2 * len(designs)
    assert sum(d.neutral_radius is not None for d in designs) > 0.1 * len(designs)
    gap = ref[2]
    assert np.all(np.isfinite(gap))
    assert (gap < 0).any() and (gap > 0).any()


def test_batch_equals_single_designs_in_the_reference(case):
    """stack_designs (merged harmonics, filled-in neutral radius) changes no design's values."""
    _, designs, batch, psi, ref = case
    for i in range(0, len(designs), 97):
        one = R.Clearance(designs[i]).sweep(psi[i:i + 1])
        for a, b in zip(one, ref):
            np.testing.assert_allclose(a[0], b[i], rtol=0, atol=1e-12)


@pytest.mark.parametrize("precision, tol", [("float64", TOL64), ("float32", TOL32)])
def test_kernel_matches_reference(case, precision, tol):
    device, designs, batch, psi, ref = case
    if precision == "float64" and not K.has_fp64(device):
        pytest.skip("device without cl_khr_fp64")
    out = K.sweep(batch, psi, device=device, precision=precision)
    r_r = (np.asarray(batch.module) * np.asarray(batch.z_flex) / 2)[:, None]
    limit = tol if precision == "float64" else np.where(r_r < 128.0, TOL32, TOL32_LARGE)
    worst = []
    for name, a, b in zip(("h_rg", "h_gr", "gap_c"), out, ref):
        assert a.shape == b.shape == psi.shape
        err = np.abs(a - b)
        i, j = np.unravel_index(np.argmax(err), err.shape)
        small = err[(r_r < 128.0)[:, 0]].max()
        worst.append(f"{name} {err.max() * UM:.3g} µm (r_R = {float(r_r[i, 0]):g} mm; "
                     f"{small * UM:.3g} µm for r_R < 128 mm)")
        bad = err > limit
        assert not bad.any(), (precision, name, err.max() * UM, i, psi[i, j])
    print(f"\n{precision} max |kernel − reference| over {psi.size} points: " + "; ".join(worst),
          file=sys.stderr)


def test_shared_psi_row_and_single_design():
    """psi of shape (k,) is used for every design; a plain single Design works."""
    device = _device()
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2)
    psi = np.linspace(-math.pi / 2, math.pi / 2, 181)
    ref = R.Clearance(d).sweep(psi[None, :])
    prec = "float64" if K.has_fp64(device) else "float32"
    out = K.sweep(d, psi, device=device, precision=prec)
    for a, b in zip(out, ref):
        assert a.shape == (1, 181)
        np.testing.assert_allclose(a, b, rtol=0, atol=TOL64 if prec == "float64" else TOL32)


def test_float64_on_a_device_without_fp64_is_a_clear_error(monkeypatch):
    device = _device()
    monkeypatch.setattr(K, "has_fp64", lambda dev: False)
    d = M.Design(z_flex=200, z_circ=202, module=0.2, w0=0.2)
    with pytest.raises(RuntimeError, match="float64"):
        K.sweep(d, np.zeros(3), device=device, precision="float64")


def test_importing_the_module_does_not_import_pyopencl():
    import subprocess
    code = ("import sys; import kernels.opencl_kernels; "
            "sys.exit(1 if 'pyopencl' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_pocl_cache_dir_is_set():
    import os
    _device()
    d = M.Design(z_flex=100, z_circ=102, module=0.5, w0=0.5)
    K.sweep(d, np.zeros(2), precision="float32")
    assert os.environ.get("POCL_CACHE_DIR")


# ---------------------------------------------------------------------- evaluate and sweep_minima

EVAL_OPTS = R.Options(psi_samples=181, engaged_thresholds=(0.005, 0.02))
EVAL_SEEDS = {"float64": 99, "float32": 123}
EVAL_DESIGNS = {"float64": 300, "float32": 300}
LENGTH_KEYS = ("min_h_rg", "min_h_gr", "min_gap", "backlash", "radial_major_tip",
               "radial_major_root", "radial_minor_tip")
METRIC_KEYS = ("h_rg", "h_gr", "gap")
EVAL_TOL64 = 1e-6            # mm, every length; engaged teeth too (teeth)
PSI_TOL64 = 1e-4             # rad, where the minimum is unique
AMBIGUOUS = 0.05 / UM        # two minima within 0.05 µm: either ψ is right
EVAL_TOL32 = 0.03 / UM       # mm, plus 2.5e-7 r_G
EVAL_TOL32_PER_R = 2.5e-7


@pytest.fixture(scope="module", params=["float64", "float32"])
def evaluated(request):
    precision = request.param
    device = _device()
    if precision == "float64" and not K.has_fp64(device):
        pytest.skip("device without cl_khr_fp64")
    designs = [d for _, d in random_designs(EVAL_SEEDS[precision], EVAL_DESIGNS[precision])]
    batch = M.stack_designs(designs)
    ref = R.evaluate(batch, EVAL_OPTS)
    out = K.evaluate(batch, EVAL_OPTS, device=device, precision=precision)
    return precision, designs, batch, ref, out


def _metric_at(batch, name, psi):
    """The reference's metric ``name`` of every design at its own ψ (n,)."""
    return R.Clearance(batch).metric(name)(np.asarray(psi, dtype=float)[:, None])[:, 0]


def test_evaluate_has_the_reference_keys_shapes_and_types(evaluated):
    _, designs, _, ref, out = evaluated
    assert set(out) == set(ref)
    for k in ref:
        assert out[k].shape == ref[k].shape, k
        assert np.all(np.isfinite(out[k])), k
    assert out["engaged_teeth"].shape == (len(designs), 2)
    assert out["feasible"].dtype == bool


def test_evaluate_set_covers_feasible_and_overlapping_designs(evaluated):
    _, _, _, ref, _ = evaluated
    assert ref["feasible"].any() and not ref["feasible"].all()
    assert (ref["min_gap"] < 0).sum() > 10         # the deepest-overlap search is exercised
    assert (ref["min_gap"] > 0).sum() > 10


def test_evaluate_matches_reference(evaluated):
    precision, designs, batch, ref, out = evaluated
    r_g = np.asarray(batch.module) * np.asarray(batch.z_circ) / 2
    lines = []
    if precision == "float64":
        for k in LENGTH_KEYS + ("engaged_teeth",):
            err = np.abs(out[k] - ref[k]).max()
            lines.append(f"{k} {err:.2e}")
            assert err <= EVAL_TOL64, (k, err)
        np.testing.assert_array_equal(out["feasible"], ref["feasible"])
    else:
        limit = EVAL_TOL32 + EVAL_TOL32_PER_R * r_g
        for k in ("min_h_rg", "min_h_gr", "min_gap"):
            err = np.abs(out[k] - ref[k])
            lines.append(f"{k} {err.max() * UM:.3g} µm")
            assert not (err > limit).any(), (k, err.max() * UM, int(np.argmax(err - limit)))
        clear = np.ones(len(designs), bool)
        for k in ("min_h_rg", "min_h_gr", "min_gap"):
            clear &= np.abs(ref[k]) > limit
        np.testing.assert_array_equal(out["feasible"][clear], ref["feasible"][clear])
        for k in ("backlash", "radial_major_tip", "radial_major_root", "radial_minor_tip"):
            err = np.abs(out[k] - ref[k])
            lines.append(f"{k} {err.max() * UM:.3g} µm")
            assert not (err > limit).any(), (k, err.max() * UM)
    print(f"\n{precision} evaluate max |kernel − reference| over {len(designs)} designs: "
          + "; ".join(lines), file=sys.stderr)


def test_evaluate_minima_locations(evaluated):
    """The reference's metric at the kernel's ψ is the kernel's minimum; and where the reference's
    minimum is not ambiguous (no other ψ within 0.05 µm of it), the ψ agree to 1e-4 rad (float64)."""
    precision, designs, batch, ref, out = evaluated
    period = M.cycle_period(batch)
    r_g = np.asarray(batch.module) * np.asarray(batch.z_circ) / 2
    tol = EVAL_TOL64 if precision == "float64" else EVAL_TOL32 + EVAL_TOL32_PER_R * r_g
    far_total = 0
    for name in METRIC_KEYS:
        at_kernel = _metric_at(batch, name, out[f"psi_{name}"])
        err = np.abs(at_kernel - out[f"min_{name}"])
        assert not (err > tol).any(), (precision, name, err.max() * UM)
        if precision != "float64":
            continue
        d = out[f"psi_{name}"] - ref[f"psi_{name}"]
        d = np.abs(d - period * np.round(d / period))
        far = d > PSI_TOL64
        # a different ψ is only right where the reference's metric there is as low as its minimum
        assert np.all(np.abs(at_kernel[far] - ref[f"min_{name}"][far]) <= AMBIGUOUS), name
        far_total += int(far.sum())
    if precision == "float64":
        print(f"\nfloat64 evaluate: {far_total} of {3 * len(designs)} minima at another ψ than the "
              "reference's (ambiguous minima)", file=sys.stderr)
        assert far_total <= 0.1 * 3 * len(designs)


def test_evaluate_single_design_margins_and_thresholds():
    """A plain Design, margins that change feasible, three thresholds, a sine harmonic (not
    mirror-symmetric) and another wave count."""
    device = _device()
    prec = "float64" if K.has_fp64(device) else "float32"
    tol = EVAL_TOL64 if prec == "float64" else EVAL_TOL32 + EVAL_TOL32_PER_R * 40.0
    designs = [M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2),
               M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2,
                        harmonics=((4, 0.004, 0.003),)),
               M.Design(z_flex=150, z_circ=153, module=0.25, x_flex=0.5, x_circ=0.8, w0=0.35, waves=3)]
    for d in designs:
        ref0 = R.evaluate(d, R.Options(psi_samples=241))
        opts = R.Options(psi_samples=241, engaged_thresholds=(0.0, 0.01, 0.05),
                         margin_gap=float(ref0["min_gap"][0]) + 1e-4)
        ref = R.evaluate(d, opts)
        out = K.evaluate(d, opts, device=device, precision=prec)
        assert not out["feasible"][0] and not ref["feasible"][0]
        for k in LENGTH_KEYS + ("engaged_teeth",):
            assert out[k].shape == ref[k].shape
            np.testing.assert_allclose(out[k], ref[k], rtol=0, atol=tol, err_msg=k)
        for name in METRIC_KEYS:
            at = _metric_at(d, name, out[f"psi_{name}"])
            np.testing.assert_allclose(at, out[f"min_{name}"], rtol=0, atol=tol)


def test_evaluate_bad_arguments():
    d = M.Design(z_flex=200, z_circ=202, module=0.2, w0=0.2)
    with pytest.raises(ValueError):
        K.evaluate(d, precision="float16")
    with pytest.raises(ValueError):
        K.evaluate(d, R.Options(psi_samples=1))
    with pytest.raises(ValueError):
        K.sweep_minima(d, 1)


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_sweep_minima_matches_reference_sampled_minima(precision):
    device = _device()
    if precision == "float64" and not K.has_fp64(device):
        pytest.skip("device without cl_khr_fp64")
    designs = [d for _, d in random_designs(555, 100)]
    batch = M.stack_designs(designs)
    n_psi = 121
    psi = R.sweep_grid(M.cycle_period(batch), n_psi)
    ref = np.stack([v.min(axis=1) for v in R.Clearance(batch).sweep(np.broadcast_to(psi, (100, n_psi)))],
                   axis=1)
    out = K.sweep_minima(batch, n_psi, device=device, precision=precision)
    assert out.shape == (100, 3) and out.dtype == np.float64
    r_g = (np.asarray(batch.module) * np.asarray(batch.z_circ) / 2)[:, None]
    tol = EVAL_TOL64 if precision == "float64" else EVAL_TOL32 + EVAL_TOL32_PER_R * r_g
    assert np.all(np.abs(out - ref) <= tol), np.abs(out - ref).max() * UM
    no_gap = K.sweep_minima(batch, n_psi, device=device, precision=precision, with_gap=False)
    assert np.all(np.abs(no_gap[:, :2] - ref[:, :2]) <= tol)
    assert np.all(np.isinf(no_gap[:, 2]))


def test_refine_candidates_beyond_three_is_refused():
    """The kernels keep the three best local minima of each metric: more candidates is an error, not a
    silently wrong refinement."""
    device = _device()
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.75, w0=0.2)
    with pytest.raises(ValueError, match="refine_candidates"):
        K.evaluate(d, R.Options(psi_samples=31, refine_candidates=4), device=device, precision="float32")


def test_whole_sweep_and_asymmetric_cycles_match_reference():
    """The whole sweep (opts.mirror off, and designs whose cycle has no mirror symmetry: sine terms)
    against the reference, float64 where the device has it: the default runs above take the half
    sweep of every design of the seeded set, which is all mirror-symmetric."""
    device = _device()
    precision = "float64" if K.has_fp64(device) else "float32"
    tol = EVAL_TOL64 if precision == "float64" else 0.05 / UM
    batch = mixed_symmetry_batch()
    for mirror in (False, True):
        opts = R.Options(psi_samples=121, engaged_thresholds=(0.005,), mirror=mirror)
        ref = R.evaluate(batch, opts)
        out = K.evaluate(batch, opts, device=device, precision=precision)
        for k in LENGTH_KEYS + ("engaged_teeth",):
            assert np.abs(out[k] - ref[k]).max() <= tol, (mirror, k, np.abs(out[k] - ref[k]).max() * UM)


def test_evaluate_in_pipelined_blocks_equals_one_launch():
    """A batch evaluated in blocks queued one after the other, their reads not waited for until
    the end (as on a GPU), gives every design the result of one launch, bit for bit; the stages of
    a one-block evaluation are timed (kernels.stages) without changing it."""
    device = _device()
    designs = [d for _, d in random_designs(4242, 23)]
    batch = M.stack_designs(designs)
    opts = R.Options(psi_samples=121, engaged_thresholds=(0.005, 0.02))
    one = K.evaluate(batch, opts, device=device, precision="float32")
    blocks = K.evaluate(batch, opts, device=device, precision="float32", block=5)
    stages = {}
    timed = K.evaluate(batch, opts, device=device, precision="float32", stages=stages)
    for k in one:
        np.testing.assert_array_equal(blocks[k], one[k], err_msg=k)
        np.testing.assert_array_equal(timed[k], one[k], err_msg=k)
    assert list(stages) == ["inputs", "upload", "deep", "sweep", "refine", "finish", "read"]
    assert all(v >= 0 for v in stages.values())


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_flank_backlash_by_hand(precision):
    """Backlash from the flanks only (MODEL.md §3): 2 m (ξ_G − ξ_R) sin α0 at w0 = m, case C
    (−177.85 µm) and the other pairs of polygon_reference.hand_pairs, both precisions, to 0.01 µm."""
    import polygon_reference as P
    device = _device()
    if precision == "float64" and not K.has_fp64(device):
        pytest.skip("device without cl_khr_fp64")
    pairs = P.hand_pairs()
    batch = M.stack_designs([to_design(des) for des, _ in pairs])
    out = K.evaluate(batch, R.Options(psi_samples=31), device=device, precision=precision)
    np.testing.assert_allclose(out["backlash"], [h for _, h in pairs], rtol=0, atol=0.01 / UM)
