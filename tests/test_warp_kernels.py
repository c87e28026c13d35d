"""The Warp kernels (kernels/warp_kernels.py) against the float64 NumPy reference, on device "cpu".

Random valid designs (the generator of tests/test_reference.py: cosine cam, some with an n = 4
harmonic, some with a neutral radius) are batched into one Design with per-design tooth counts,
harmonic amplitudes (0 where a design has none) and neutral radii (r_R where a design gives none),
and swept at random ψ per design. Every design is compared with ``reference.Clearance(design).sweep``
of the design on its own: float64 to 1e-3 µm on h_RG, h_GR and gap_c; float32 to 0.02 µm where
r_G ≤ 50 mm and to 0.01 µm + 2.5e-7 r_G everywhere (see test_float32_matches_reference).
"""
import math
import os
import subprocess
import sys

import numpy as np
import pytest

wp = pytest.importorskip("warp")

from kernels import model as M  # noqa: E402
from kernels import reference as R  # noqa: E402
from kernels import warp_kernels as WK  # noqa: E402
from designs import mixed_symmetry_batch, random_designs, to_design  # noqa: F401  (the seeded generator)

UM = 1000.0
TOL64 = 1e-3 / UM      # 1e-3 µm
TOL32 = 0.02 / UM      # 0.02 µm
N_DESIGNS = 240
N_PSI = 48
R32_SMALL = 50.0     # mm: r_G up to which float32 is held to TOL32


def batch_design(dicts):
    """One Design over all the dicts (kernels.model.stack_designs)."""
    return M.stack_designs([to_design(d) for d in dicts])


@pytest.fixture(scope="module")
def case():
    designs = random_designs(4242, N_DESIGNS)
    batch = batch_design([des for des, _ in designs])
    M.validate(batch)
    psi = np.random.default_rng(99).uniform(-math.pi / 2, math.pi / 2, (N_DESIGNS, N_PSI))
    psi[:, 0] = 0.0                      # the major axis
    psi[:, 1] = math.pi / 2              # the minor axis
    ref = [np.concatenate([R.Clearance(d).sweep(psi[i:i + 1])[j] for i, (_, d) in enumerate(designs)])
           for j in range(3)]
    return designs, batch, psi, ref


def _max_errors(out, ref):
    return [float(np.max(np.abs(o - r))) for o, r in zip(out, ref)]


def test_random_designs_cover_both_regimes(case):
    """The set holds feasible and interfering designs, harmonics and neutral radii, many Z."""
    designs, _, _, ref = case
    gap_min = ref[2].min(axis=1)
    assert np.sum(gap_min > 0) >= 20 and np.sum(gap_min < -0.01) >= 20
    assert sum("harmonics" in des for des, _ in designs) >= 30
    assert sum("neutral_radius" in des for des, _ in designs) >= 20
    assert len({des["z_flex"] for des, _ in designs}) >= 100


def test_float64_matches_reference(case, record_property):
    _, batch, psi, ref = case
    out = WK.sweep(batch, psi, device="cpu", precision="float64")
    assert all(o.shape == (N_DESIGNS, N_PSI) and o.dtype == np.float64 for o in out)
    errs = _max_errors(out, ref)
    print(f"\nfloat64 max |error| [mm] h_RG, h_GR, gap_c: {errs}")
    record_property("float64_max_error_mm", max(errs))
    for name, e in zip(("h_rg", "h_gr", "gap_c"), errs):
        assert e <= TOL64, (name, e * UM)


def test_float32_matches_reference(case, record_property):
    """float32 within 0.02 µm of the float64 reference on every design (r_G up to 158 mm, where one
    float32 step is 15 nm), and within 0.01 µm on the designs with r_G ≤ R32_SMALL."""
    designs, batch, psi, ref = case
    out = WK.sweep(batch, psi, device="cpu", precision="float32")
    err = np.max([np.max(np.abs(o - r), axis=1) for o, r in zip(out, ref)], axis=0)   # per design
    r_g = np.array([des["module"] * des["z_circ"] / 2 for des, _ in designs])
    small = r_g <= R32_SMALL
    assert small.sum() >= 150
    print(f"\nfloat32 max |error| [µm] h_RG, h_GR, gap_c: {[e * UM for e in _max_errors(out, ref)]}; "
          f"r_G <= {R32_SMALL} mm: {err[small].max() * UM:.4f} µm ({small.sum()} designs); "
          f"all: {err.max() * UM:.4f} µm; max error / r_G: {np.max(err / r_g):.3g}")
    record_property("float32_max_error_um", err.max() * UM)
    record_property("float32_max_error_um_small", err[small].max() * UM)
    assert err[small].max() <= 0.01 / UM, err[small].max() * UM
    worst = int(np.argmax(err))
    assert err.max() <= TOL32, (designs[worst][0], err[worst] * UM)


def test_single_design_and_shared_psi():
    """A scalar Design (the MODEL.md §3 corner-meets-corner design) at a shared ψ of shape (k,), over
    a full turn, against the reference; gap_c never exceeds either corner clearance."""
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.0, x_circ=0.5, w0=0.2)
    M.validate(d)
    psi = np.linspace(-math.pi, math.pi, 241)
    ref = R.Clearance(d).sweep(psi[None, :])
    out = WK.sweep(d, psi)
    assert all(o.shape == (1, psi.size) for o in out)
    assert max(_max_errors(out, ref)) <= TOL64
    h_rg, h_gr, gap = out
    assert np.all(gap <= h_rg) and np.all(gap <= h_gr)


def test_eccentric_and_sine_harmonics():
    """Odd and sine terms of w(ψ) (an n = 1 eccentricity, a b_3 term) over a full turn."""
    d = M.Design(z_flex=np.array([160.0, 100.0]), z_circ=np.array([162.0, 102.0]), module=0.25,
                 x_flex=np.array([0.2, 0.5]), x_circ=np.array([0.6, 0.9]), w0=0.25,
                 harmonics=((1, np.array([0.01, -0.02]), np.array([0.005, 0.0])),
                            (3, 0.0, np.array([0.004, -0.003]))))
    M.validate(d)
    psi = np.linspace(-math.pi, math.pi, 121)
    ref = R.Clearance(d).sweep(np.broadcast_to(psi, (2, psi.size)))
    assert max(_max_errors(WK.sweep(d, psi), ref)) <= TOL64
    assert max(_max_errors(WK.sweep(d, psi, precision="float32"), ref)) <= TOL32


def test_bad_arguments():
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.0, x_circ=0.5, w0=0.2)
    with pytest.raises(ValueError, match="precision"):
        WK.sweep(d, np.zeros(3), precision="float16")
    with pytest.raises(ValueError, match="psi"):
        WK.sweep(d, np.zeros((2, 2, 2)))


def test_import_does_not_import_warp():
    code = "import sys, kernels.warp_kernels; assert 'warp' not in sys.modules, 'warp imported'"
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root)
    assert res.returncode == 0, res.stderr


# ----------------------------------------------------------------------------- the whole evaluation

EVAL_OPTS = R.Options(psi_samples=181, engaged_thresholds=(0.005, 0.02))
N_EVAL = 200


@pytest.fixture(scope="module")
def evaluated(case):
    """reference.evaluate of the first N_EVAL designs, each alone (the reference's own batching)."""
    designs = case[0][:N_EVAL]
    refs = [R.evaluate(d, EVAL_OPTS) for _, d in designs]
    ref = {k: np.concatenate([np.asarray(r[k]) for r in refs]) for k in refs[0]}
    return designs, batch_design([des for des, _ in designs]), ref


def _reference_metric_at(design, name, psi):
    return float(R.Clearance(design).metric(name)(np.array([[psi]]))[0, 0])


def test_evaluate_float64_matches_reference(evaluated):
    """Every reduction of the kernel (one thread per design: streamed sweep, refinement, backlash,
    engaged teeth, radial clearances, feasible) against the reference, float64, 200 designs: values
    to 1e-6 mm, and the reference's metric at the kernel's ψ equals the kernel's minimum (a location
    check that holds where two minima tie too)."""
    designs, batch, ref = evaluated
    out = WK.evaluate(batch, EVAL_OPTS, device="cpu", precision="float64")
    for k in ("min_h_rg", "min_h_gr", "min_gap", "backlash", "radial_major_tip", "radial_major_root",
              "radial_minor_tip", "engaged_teeth"):
        err = np.max(np.abs(out[k] - ref[k]))
        assert err <= TOL64, (k, err)
    np.testing.assert_array_equal(out["feasible"], ref["feasible"])
    for i in range(0, N_EVAL, 10):
        _, d = designs[i]
        for name in ("h_rg", "h_gr", "gap"):
            at = _reference_metric_at(d, name, out[f"psi_{name}"][i])
            assert abs(at - out[f"min_{name}"][i]) <= TOL64, (i, name)
    # where the minimum is unique the two ψ agree
    close = np.abs(np.abs(out["psi_h_rg"]) - np.abs(ref["psi_h_rg"])) < 1e-4
    assert close.mean() > 0.95


def test_evaluate_float32_within_bound(evaluated):
    designs, batch, ref = evaluated
    out = WK.evaluate(batch, EVAL_OPTS, device="cpu", precision="float32")
    r_g = np.array([des["module"] * des["z_circ"] / 2 for des, _ in designs])
    bound = 0.03 / UM + 2.5e-7 * r_g
    worst = 0.0
    for k in ("min_h_rg", "min_h_gr", "min_gap", "backlash"):
        err = np.abs(out[k] - ref[k])
        worst = max(worst, float(np.max(err)))
        assert np.all(err <= bound), (k, float(np.max(err - bound)) * UM)
    print(f"\nevaluate float32 max |error| {worst * UM:.4f} µm")
    clear = np.abs(ref["min_gap"]) > bound
    np.testing.assert_array_equal(out["feasible"][clear], ref["feasible"][clear])


def test_refine_candidates_beyond_three_is_refused():
    """The kernels keep the three best local minima of each metric: more candidates is an error, not a
    silently wrong refinement."""
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.75, w0=0.2)
    with pytest.raises(ValueError, match="refine_candidates"):
        WK.evaluate(d, R.Options(psi_samples=31, refine_candidates=4), device="cpu", precision="float32")


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_sweep_minima_matches_reference_sampled_minima(case, precision):
    """sweep_min_kernel (with the gap) and sweep_tips_kernel (tip corners alone) against the minima of
    the reference's sweep over the same samples."""
    designs, batch, _, _ = case
    n_psi = 61
    psi = R.sweep_grid(M.cycle_period(batch), n_psi)
    ref = np.stack([v.min(axis=1) for v in R.Clearance(batch).sweep(np.broadcast_to(psi, (N_DESIGNS, n_psi)))],
                   axis=1)
    r_g = np.array([des["module"] * des["z_circ"] / 2 for des, _ in designs])[:, None]
    tol = TOL64 if precision == "float64" else 0.03 / UM + 2.5e-7 * r_g
    out = WK.sweep_minima(batch, n_psi, device="cpu", precision=precision)
    assert out.shape == (N_DESIGNS, 3)
    assert np.all(np.abs(out - ref) <= tol), np.abs(out - ref).max() * UM
    tips = WK.sweep_minima(batch, n_psi, device="cpu", precision=precision, with_gap=False)
    assert np.all(np.abs(tips[:, :2] - ref[:, :2]) <= tol)
    assert np.all(np.isinf(tips[:, 2]))


def test_whole_sweep_and_asymmetric_cycles_match_reference():
    """The whole sweep (opts.mirror off, and designs whose cycle has no mirror symmetry: sine terms)
    against the reference, float64: the default runs above take the half sweep of every design of
    the seeded set, which is all mirror-symmetric."""
    batch = mixed_symmetry_batch()
    for mirror in (False, True):
        opts = R.Options(psi_samples=121, engaged_thresholds=(0.005,), mirror=mirror)
        ref = R.evaluate(batch, opts)
        out = WK.evaluate(batch, opts, device="cpu", precision="float64")
        for k in ("min_h_rg", "min_h_gr", "min_gap", "backlash", "radial_minor_tip", "engaged_teeth"):
            assert np.abs(out[k] - ref[k]).max() <= TOL64, (mirror, k, np.abs(out[k] - ref[k]).max() * UM)


def test_evaluate_in_pipelined_blocks_equals_one_launch():
    """A batch evaluated in blocks whose launches are queued one after the other (as on a GPU) gives
    every design the result of one launch, bit for bit; the stages of a one-block evaluation are
    timed (kernels.stages) without changing it."""
    designs = [d for _, d in random_designs(4242, 23)]
    batch = M.stack_designs(designs)
    opts = R.Options(psi_samples=121, engaged_thresholds=(0.005, 0.02))
    one = WK.evaluate(batch, opts, device="cpu", precision="float32")
    blocks = WK.evaluate(batch, opts, device="cpu", precision="float32", block=5)
    stages = {}
    timed = WK.evaluate(batch, opts, device="cpu", precision="float32", stages=stages)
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
    pairs = P.hand_pairs()
    batch = M.stack_designs([to_design(des) for des, _ in pairs])
    out = WK.evaluate(batch, R.Options(psi_samples=31), device="cpu", precision=precision)
    np.testing.assert_allclose(out["backlash"], [h for _, h in pairs], rtol=0, atol=0.01 / UM)
