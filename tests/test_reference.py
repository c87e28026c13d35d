"""The float64 reference against an independent brute-force geometry, hand derivations and identities.

Both kinematic models (MODEL.md §2): exact inextensible kinematics (the Design's default; the brute
force places the teeth by tests/polygon_kinematics.py, dense sampling and quadrature of the neutral
curve) and first-order kinematics (the brute force's own linearisation, written again). A test that
compares the reference with the polygons runs for each model (``KIN``) where its cost allows.

Tolerances: 0.01 µm (TOL). The polygons' own error is far below it: every vertex lies on the true
outline and the largest distance of a true curve from its chords (polygon_reference.
discretisation_error), both outlines together, is below 4e-4 µm on every design here (asserted
where it is used, with the placement's 1e-6 mm, to be under TOL / 5), so a distance to the
polylines, and the distance between two of them (bodies apart), is within that of the distance
between the outlines; the brute-force exact placement is within 1e-6 mm of the exact curve
(tests/test_kinematics.py; here test_placement_matches_the_brute_force_kinematics). Where the bodies
overlap the brute force takes the deepest vertex, not the deepest point of a curve: 0.1 % where the
overlap exceeds 10 µm (``agree``).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from kernels import model as M
from kernels import reference as R

import polygon_reference as P
from designs import overlapping_states, random_designs, shared_motion_batch, to_design  # noqa: F401

UM = 1000.0
TOL = 0.01 / UM          # 0.01 µm
PLACE_TOL = 1e-6         # mm: the reference's tooth frame against the brute force's (origin, r_m × angle)
KIN = ("exact", "first-order")

# the same 50 seeded gears under each model (random_designs draws nothing for the model)
DESIGNS_BY = {kin: random_designs(2026, 50, kinematics=kin) for kin in KIN}
DESIGNS = DESIGNS_BY["exact"]
# elliptical neutral curves, t = 0 (the curve an ellipse) and offset cams
ELLIPSES = [x for t in (0.0, 0.5, 1.5) for x in random_designs(2027 + int(10 * t), 5, cam="ellipse",
                                                                  cam_offset=t)]


def agree(closed, brute):
    """0.01 µm, or 0.1 % where the bodies overlap by more than 10 µm (the brute force's vertices then
    stand for the deepest point of a curve)."""
    return abs(closed - brute) <= max(TOL, 1e-3 * abs(brute) if brute < -0.01 else 0.0)


def polygons_fine_enough(des):
    """The polygons' chord error (both outlines together) is far below TOL, so that TOL compares the
    reference with the true outlines (polygon_reference.discretisation_error)."""
    eps = sum(P.discretisation_error(des))
    assert eps + PLACE_TOL <= 0.2 * TOL, eps
    return eps


def test_the_polygons_are_fine_enough_for_0_01_um():
    for des, _ in DESIGNS + ELLIPSES:
        polygons_fine_enough(des)


def test_the_random_designs_are_the_same_gears_under_both_models():
    for (a, _), (b, _) in zip(*DESIGNS_BY.values()):
        assert {k: v for k, v in a.items() if k != "kinematics"} == \
            {k: v for k, v in b.items() if k != "kinematics"}


@pytest.mark.parametrize("kin", KIN)
@pytest.mark.parametrize("k", range(len(DESIGNS)))
def test_closed_form_matches_polygons_at_random_psi(k, kin):
    des, d = DESIGNS_BY[kin][k]
    _closed_form_at_random_psi(des, d, k)


@pytest.mark.parametrize("k", range(len(ELLIPSES)))
def test_closed_form_matches_polygons_at_random_psi_elliptical_cam(k):
    des, d = ELLIPSES[k]
    assert d.cam == "ellipse" and des["cam"] == "ellipse"
    _closed_form_at_random_psi(des, d, k)


def _closed_form_at_random_psi(des, d, k):
    brute = P.Brute(des)
    psi = np.random.default_rng(k).uniform(-math.pi / 2, math.pi / 2, 3)
    c = R.curves(d, psi)
    for i, p in enumerate(psi):
        b = brute.clearances(p)
        for name, bv in zip(R.METRICS, b):
            assert agree(c[name][0, i], bv), (name, math.degrees(p), c[name][0, i] * UM, bv * UM)


class _Minima(dict):
    """reference.evaluate of the 50 seeded designs (one batch), per model, computed when first asked."""

    def __missing__(self, kin):
        res = R.evaluate(M.stack_designs([d for _, d in DESIGNS_BY[kin]]), R.Options(psi_samples=721))
        self[kin] = [{k: np.asarray(v)[i] for k, v in res.items()} for i in range(len(DESIGNS))]
        return self[kin]


@pytest.fixture(scope="module")
def minima():
    return _Minima()


@pytest.mark.parametrize("kin", KIN)
def test_some_designs_interfere_and_some_do_not(minima, kin):
    """The random set exercises both regimes (otherwise the tests above prove less)."""
    feasible = sum(bool(r["feasible"]) for r in minima[kin])
    deep = sum(r["min_gap"] < -0.01 for r in minima[kin])
    assert 5 <= feasible <= 45 and deep >= 3


def test_one_batch_equals_each_design_alone(minima):
    """The minima fixture evaluates the seeded designs as one batch: a few of them alone agree."""
    for k in (0, 17, 33):
        one = R.evaluate(DESIGNS[k][1], R.Options(psi_samples=721))
        for key in ("min_h_rg", "min_h_gr", "min_gap", "backlash"):
            # one batch solves its wave generators' series on one grid (as in
            # test_mixed_batch_of_symmetric_and_asymmetric_cycles): within 1e-11 mm
            np.testing.assert_allclose(one[key][0], minima["exact"][k][key], rtol=0, atol=1e-11,
                                       err_msg=key)
        assert abs(one["psi_gap"][0] - minima["exact"][k]["psi_gap"]) <= 1e-6


@pytest.mark.parametrize("kin", KIN)
@pytest.mark.parametrize("k", range(len(DESIGNS)))
def test_refined_corner_minima_match_brute_force_minimisation(k, kin, minima):
    """min h_RG and min h_GR and their ψ against a dense brute-force sweep of the corners (1001 ψ)
    followed by a bounded scalar minimisation of the brute-force function."""
    des, d = DESIGNS_BY[kin][k]
    brute = P.Brute(des)
    res = minima[kin][k]
    grid = np.linspace(-math.pi / 2, math.pi / 2, 1001)
    sweeps = dict(h_rg=brute.h_rg_sweep, h_gr=brute.h_gr_sweep)
    for name, f in (("h_rg", brute.h_rg), ("h_gr", brute.h_gr)):
        vals = sweeps[name](grid)
        i = int(np.argmin(vals))
        opt = minimize_scalar(f, bounds=(grid[max(i - 1, 0)], grid[min(i + 1, 1000)]), method="bounded",
                              options={"xatol": 1e-8})
        bmin = min(opt.fun, vals[i])
        assert agree(res[f"min_{name}"], bmin), (name, res[f"min_{name}"] * UM, bmin * UM)
        # the brute force at the product's ψ gives the product's value
        assert agree(res[f"min_{name}"], f(res[f"psi_{name}"]))
        # the location, where the minimum is unique up to the mirror symmetry
        second = np.min(np.where(np.abs(np.abs(grid) - abs(opt.x)) > math.radians(2), vals, np.inf))
        if second - bmin > 0.05 / UM:
            assert abs(abs(res[f"psi_{name}"]) - abs(opt.x)) < math.radians(0.01), name


@pytest.mark.parametrize("kin, k", [("exact", k) for k in range(0, 50, 5)]
                         + [("first-order", k) for k in range(0, 50, 10)])
def test_refined_gap_minimum_matches_brute_force(k, kin, minima):
    """min gap: the brute force at the product's ψ gives its value, nothing in a brute-force sweep of
    the whole outlines (91 ψ) is lower, and a brute-force minimisation near ψ* agrees; and
    min gap ≤ min h_RG, min gap ≤ min h_GR."""
    des, d = DESIGNS_BY[kin][k]
    brute = P.Brute(des)
    res = minima[kin][k]
    assert res["min_gap"] <= min(res["min_h_rg"], res["min_h_gr"]) + 1e-12
    assert agree(res["min_gap"], brute.gap(res["psi_gap"]))
    grid = np.linspace(-math.pi / 2, math.pi / 2, 91)
    assert min(brute.gap(p) for p in grid) >= res["min_gap"] - TOL
    p0 = res["psi_gap"]
    opt = minimize_scalar(brute.gap, bounds=(p0 - 1e-3, p0 + 1e-3), method="bounded",
                          options={"xatol": 1e-8})
    assert agree(res["min_gap"], opt.fun)


@pytest.mark.parametrize("kin", KIN)
def test_article_case_c_interferes_deeply(kin):
    """MODEL.md §5.4: Z 200/202, m = 0.2, h_a* = 1, w0 = m, ξ_R = 1.0, ξ_G = −0.3 interferes by about
    0.2 mm (−211.27 µm in both models); the brute force agrees on the depth within 1 %."""
    des = dict(z_flex=200, z_circ=202, module=0.2, pressure_angle=math.radians(20), x_flex=1.0,
               x_circ=-0.3, w0=0.2, waves=2, kinematics=kin)
    d = to_design(des)
    res = {k: np.asarray(v)[0] for k, v in R.evaluate(d).items()}
    assert not res["feasible"]
    assert -0.3 < res["min_gap"] < -0.1
    assert abs(res["min_gap"] * UM + 211.27) < 0.01
    b = P.Brute(des).gap(res["psi_gap"])
    assert abs(res["min_gap"] - b) <= 0.01 * abs(b)


@pytest.mark.parametrize("kin, gap_um", [("first-order", 16.695), ("exact", 18.915)])
def test_corner_meets_corner_where_the_normal_line_fails(kin, gap_um):
    """MODEL.md §3: at m = 0.2, Z 200/202, ξ_R = 0, ξ_G = 0.5, w0 = 0.2 the minimum comes where tip
    corner meets tip corner, with a real gap over 10 µm: h_RG = h_GR = gap there, matching the
    distance between the two corners computed by hand from the placed outlines. (16.695 µm with
    first-order kinematics, as before; 18.915 µm exact: over 2 µm more, MODEL.md §2.2.)"""
    des = dict(z_flex=200, z_circ=202, module=0.2, pressure_angle=math.radians(20), x_flex=0.0,
               x_circ=0.5, w0=0.2, waves=2, kinematics=kin)
    res = {k: np.asarray(v)[0] for k, v in R.evaluate(to_design(des)).items()}
    assert res["min_gap"] > 0.010
    assert abs(res["min_gap"] * UM - gap_um) < 0.001
    assert abs(res["min_h_rg"] - res["min_gap"]) < 1e-9 and abs(res["min_h_gr"] - res["min_gap"]) < 1e-9
    brute = P.Brute(des)
    tips_f = P.place_flex(brute.f_tips, des, res["psi_gap"])
    corner_dist = np.min(np.hypot(*(tips_f[:, None, :] - brute.c_tips[None, :, :]).transpose(2, 0, 1)))
    assert abs(corner_dist - res["min_gap"]) < TOL


# ----------------------------------------------------------------------------- named cases

A20, A30 = math.radians(20.0), math.radians(30.0)
# designs near contact (min gap a few µm, or tens where noted) in the brute force's keys; "cam" and
# "cam_offset" as in kernels.model.Design. Periods: π, or 2π with odd harmonics, 2π/3 for three waves.
CASES = {
    "200/202 cosine (README)": dict(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2),
    "200/202 ellipse t=0": dict(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2,
                                cam="ellipse"),
    "200/202 ellipse t=0.5": dict(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2,
                                  cam="ellipse", cam_offset=0.5),
    "160/162 30deg ellipse t=1.5": dict(z_flex=160, z_circ=162, module=0.25, pressure_angle=A30,
                                        x_flex=0.4, x_circ=0.5, w0=0.25, cam="ellipse", cam_offset=1.5),
    "100/102 cosine sine terms": dict(z_flex=100, z_circ=102, module=0.5, x_flex=0.3, x_circ=0.65,
                                      w0=0.5, harmonics=[(2, 0.0, 0.01), (4, 0.01, 0.005)]),
    "100/102 30deg cosine odd terms": dict(z_flex=100, z_circ=102, module=0.5, pressure_angle=A30,
                                           x_flex=0.2, x_circ=0.3, w0=0.5,
                                           harmonics=[(3, 0.0, 0.006), (1, 0.004, -0.003)]),
    "200/202 r_m 19.7 ellipse t=0.5 odd terms": dict(z_flex=200, z_circ=202, module=0.2, x_flex=0.3,
                                                     x_circ=0.75, w0=0.2, neutral_radius=19.7,
                                                     cam="ellipse", cam_offset=0.5,
                                                     harmonics=[(4, 0.004, 0.0), (1, 0.0, 0.002)]),
    "201/204 three waves cosine": dict(z_flex=201, z_circ=204, module=0.2, waves=3, x_flex=0.3,
                                       x_circ=0.35, w0=0.3),
    "160/162 30deg cosine r_m 19.5": dict(z_flex=160, z_circ=162, module=0.25, pressure_angle=A30,
                                          x_flex=0.3, x_circ=0.4, w0=0.25, neutral_radius=19.5),
}
CASE_RUNS = [(n, "exact") for n in CASES] + [(n, "first-order") for n, c in CASES.items()
                                             if c.get("cam", "cosine") == "cosine"]


def named_case(name, kin):
    """(brute-force dict, Design) of a named case under one model."""
    des = {"waves": 2, "pressure_angle": A20, **CASES[name], "kinematics": kin}
    d = to_design(des)
    M.validate(d)
    return des, d


@pytest.fixture(scope="module")
def case_results():
    cache = {}

    def get(name, kin):
        if (name, kin) not in cache:
            _, d = named_case(name, kin)
            cache[name, kin] = {k: np.asarray(v)[0] for k, v in R.evaluate(d, R.Options(psi_samples=721)).items()}
        return cache[name, kin]
    return get


@pytest.mark.parametrize("name, kin", CASE_RUNS)
def test_placement_matches_the_brute_force_kinematics(name, kin):
    """reference.Clearance.placement (exact: the series of kernels.kinematics; first-order: the closed
    form) against polygon_reference.placements (the brute force of tests/polygon_kinematics.py; the
    first-order quadrature) over the whole cycle: the tooth origin within 1e-6 mm, r_m × ψ_t within
    1e-6 mm. The other model's brute force is more than 100 times that away (the test tells the
    models apart)."""
    des, d = named_case(name, kin)
    cl = R.Clearance(d)
    psi = np.linspace(-cl.period / 2, cl.period / 2, 241) + 0.0037
    pl = cl.placement(psi[None, :])
    o, rot, r_m = P.placements(des, psi)
    assert r_m == pytest.approx(float(cl.r_m[0, 0]), abs=1e-15)
    err = np.hypot(pl.ox[0] - o[:, 0], pl.oy[0] - o[:, 1])
    err_t = r_m * np.abs(R.wrap_angle(pl.psi_t[0] - rot))
    assert err.max() <= PLACE_TOL and err_t.max() <= PLACE_TOL, (err.max(), err_t.max())
    if des.get("cam", "cosine") == "cosine":
        other = {**des, "kinematics": "exact" if kin == "first-order" else "first-order"}
        o2, rot2, _ = P.placements(other, psi)
        assert max(np.hypot(*(o2 - o).T).max(), r_m * np.abs(rot2 - rot).max()) > 100 * PLACE_TOL


@pytest.mark.parametrize("name, kin", CASE_RUNS)
def test_refined_minima_of_named_cases_match_the_polygons(name, kin, case_results):
    """min h_RG, min h_GR (a brute-force sweep of the corners, 1441 ψ a period of π, then a bounded
    scalar minimisation of the brute-force function) and min gap (the brute force at the product's
    ψ, a brute-force minimisation near it, and nothing lower in a sweep of 61 ψ), to 0.01 µm; min gap
    ≤ min h_RG and ≤ min h_GR. Measured: within 1e-8 µm under exact kinematics, 4e-5 µm under
    first-order (the brute force's trapezoid v(ψ)). Two first-order runs overlap (100/102: −9.3 and
    −2.6 µm, where the exact model leaves +1.7 and +15.4 µm): there the brute force's deepest vertex
    agrees too."""
    des, d = named_case(name, kin)
    eps = polygons_fine_enough(des)
    res = case_results(name, kin)
    brute = P.Brute(des)
    period = M.cycle_period(d)
    n = int(round(1440 * period / math.pi)) + 1
    grid = np.linspace(-period / 2, period / 2, n)
    for metric, f, sweep in (("h_rg", brute.h_rg, brute.h_rg_sweep), ("h_gr", brute.h_gr, brute.h_gr_sweep)):
        vals = sweep(grid)
        i = int(np.argmin(vals))
        opt = minimize_scalar(f, bounds=(grid[max(i - 1, 0)], grid[min(i + 1, n - 1)]), method="bounded",
                              options={"xatol": 1e-9})
        bmin = min(opt.fun, vals[i])
        assert abs(res[f"min_{metric}"] - bmin) <= TOL, (metric, res[f"min_{metric}"] * UM, bmin * UM, eps)
        assert abs(res[f"min_{metric}"] - f(res[f"psi_{metric}"])) <= TOL, metric
    p0 = res["psi_gap"]
    g0 = brute.gap(p0)
    assert abs(res["min_gap"] - g0) <= TOL, (res["min_gap"] * UM, g0 * UM)
    opt = minimize_scalar(brute.gap, bounds=(p0 - 2e-3, p0 + 2e-3), method="bounded", options={"xatol": 1e-9})
    assert abs(res["min_gap"] - min(opt.fun, g0)) <= TOL, (res["min_gap"] * UM, opt.fun * UM)
    coarse = np.linspace(-period / 2, period / 2, 61)
    assert min(brute.gap(p) for p in coarse) >= res["min_gap"] - TOL
    assert res["min_gap"] <= res["min_h_rg"] + 1e-12 and res["min_gap"] <= res["min_h_gr"] + 1e-12


def test_the_named_cases_span_the_cams_and_the_models_differ(case_results):
    """The figures quoted in MODEL.md §2.2 for the README design (Z 200/202, m 0.2, ξ 0.3/0.7,
    w0 0.2): the minimum clearance 3.777 µm first-order, 6.161 µm exact with the cosine cam (over
    2 µm more), 5.146 µm with the elliptical neutral curve (about 1 µm from the cosine one)."""
    fo = case_results("200/202 cosine (README)", "first-order")["min_gap"] * UM
    ex = case_results("200/202 cosine (README)", "exact")["min_gap"] * UM
    el = case_results("200/202 ellipse t=0", "exact")["min_gap"] * UM
    assert abs(fo - 3.777) < 0.001 and abs(ex - 6.161) < 0.001 and abs(el - 5.146) < 0.001
    assert ex - fo > 2.0 and 0.5 < ex - el < 1.5


# ----------------------------------------------------------------------------- identities

@pytest.mark.parametrize("kin", KIN)
@pytest.mark.parametrize("k", range(0, 50, 7))
def test_mirror_symmetry_of_the_cycle(k, kin):
    """With w even in ψ (cosine terms only) the configuration at −ψ is the mirror image of that at ψ."""
    _, d = DESIGNS_BY[kin][k]
    psi = np.linspace(0.01, math.pi / 2, 37)
    a = R.curves(d, psi)
    b = R.curves(d, -psi)
    for name in R.METRICS:
        np.testing.assert_allclose(a[name], b[name], atol=1e-10)


@pytest.mark.parametrize("kin", KIN)
@pytest.mark.parametrize("samples", [181, 180])
def test_half_sweep_of_a_mirror_symmetric_cycle_equals_the_whole_sweep(samples, kin):
    """opts.mirror sweeps a mirror-symmetric cycle over ψ ≥ 0 only (mirror_half): every reduction
    equals that of the whole sweep (mirror=False) on the 50 seeded designs, odd and even counts (the
    ψ of a minimum within the golden tolerance scale, where flat minima move it most).

    One exception, min gap of an overlapping design with an even count: its candidates are the
    local minima of the deep samples (reference.refine_gap), every DEEP_STRIDE-th from ψ = −P/2,
    which for an even count are not mirror images of each other; the whole sweep's candidate in the
    valley at −ψ* then sits elsewhere than the half's at +ψ*, and the two golden sections end
    within their tolerance of one minimum (3.5e-10 mm measured): 1e-9 mm there. That figure scales
    with the golden tolerance (1.4e-8 mm with the default 1e-6 rad), so this test fixes ψ_tol at
    1e-7 rad. Measured (first-order / exact): 2.3e-10 / 7.7e-10 mm there.

    engaged_teeth (a sum over the samples, about Z_R here) is compared to 1e-12 absolute under
    first-order kinematics as before (9.9e-13 measured with 180 samples); under exact kinematics to
    its rounding, samples × ε relative (1.6e-14 relative measured, 4e-14 allowed)."""
    batch = M.stack_designs([d for _, d in DESIGNS_BY[kin]])
    assert M.symmetric_flags(batch, len(DESIGNS)).all()
    opts = dict(psi_samples=samples, engaged_thresholds=(0.005, 0.02), psi_tol=1e-7)
    half = R.evaluate(batch, R.Options(**opts))
    whole = R.evaluate(batch, R.Options(**opts, mirror=False))
    for k in ("min_h_rg", "min_h_gr", "min_gap", "backlash", "engaged_teeth", "radial_minor_tip"):
        tol = 1e-9 if (k == "min_gap" and samples % 2 == 0) else 1e-12
        rtol = samples * np.finfo(float).eps if (k == "engaged_teeth" and kin == "exact") else 0.0
        np.testing.assert_allclose(half[k], whole[k], rtol=rtol, atol=0.0 if rtol else tol, err_msg=k)
    np.testing.assert_array_equal(half["feasible"], whole["feasible"])
    for k in ("psi_h_rg", "psi_h_gr", "psi_gap"):
        assert np.max(np.abs(half[k] - whole[k])) < 1e-5, k


@pytest.mark.parametrize("kin", KIN)
def test_gap_candidates_of_an_overlap_come_from_its_deep_samples(kin):
    """refine_gap takes an overlapping design's gap candidates from the local minima of its deep
    samples; the rule it replaced, the best three local minima of the fine sequence (a comb there,
    low at every deep sample) each refined over ± DEEP_STRIDE steps, ends at the same minimum (within
    what ψ_tol = 1e-7 rad allows at a kinked minimum: 1.0e-8 mm measured with 181 samples, whose
    brackets are ± 0.1 rad wide; 1.3e-8 mm under exact kinematics), and no sample of the sweep is
    lower than the result."""
    batch = M.stack_designs([d for _, d in DESIGNS_BY[kin]])
    cl = R.Clearance(batch)
    psi = R.sweep_grid(cl.period, 181)
    grid = np.broadcast_to(psi, (cl.n, psi.size))
    _, _, gap_c = cl.sweep(grid)
    deep = np.flatnonzero(np.arange(psi.size) % R.DEEP_STRIDE == 0)
    gap_s = gap_c.copy()
    gap_s[:, deep] = cl.deepen(grid[:, deep], gap_c[:, deep])
    over = gap_c.min(axis=1) < 0
    assert 5 <= over.sum() < cl.n
    step = psi[1] - psi[0]
    iters = R.golden_iterations(step, 1e-7)
    x, fx = R.refine_gap(cl, psi, gap_s, deep, over, 3, iters, step)
    widths = np.where(over, R.DEEP_STRIDE, 1)[:, None] * step
    x_old, f_old = R.refine_minimum(cl.metric("gap"), psi, gap_s, 3, widths, iters)
    np.testing.assert_allclose(fx, f_old, rtol=0, atol=5e-8)
    assert np.all(fx <= gap_s.min(axis=1))
    np.testing.assert_allclose(cl.gap(x[:, None])[:, 0], fx, rtol=0, atol=1e-12)


def test_an_overlap_between_deep_samples_is_a_gap_candidate():
    """A short overlap that no deep sample falls in: the gap is positive at every deep sample and
    negative at one sample between them (by construction: a V-shaped dip of slope 3 and depth
    0.01 mm at ψ = 1/6, sample 35, on a parabola with its minimum 0.05 mm at ψ = 0). refine_gap makes
    that sample a candidate (it is below every deep sample), and the result is the dip's −0.01 mm at
    ψ = 1/6; the deep samples' own local minimum alone (ψ = 0, bracket ± 0.2 rad) ends on the
    parabola, +0.05 mm: the overlap would be missed and the design called free of interference."""
    psi0 = 1.0 / 6.0

    def gap(x):
        return np.minimum(0.05 + 0.1 * x * x, -0.01 + 3.0 * np.abs(x - psi0))

    class Fake:
        def take(self, rows):
            return self

        def metric(self, name):
            return gap

    psi = np.linspace(-1.0, 1.0, 61)                    # step 1/30: sample 35 is ψ = 1/6
    step = psi[1] - psi[0]
    deep = np.flatnonzero(np.arange(psi.size) % R.DEEP_STRIDE == 0)
    vals = gap(psi)[None, :]
    assert vals[0, deep].min() > 0 > vals.min() and int(np.argmin(vals)) == 35
    iters = R.golden_iterations(step, 1e-9)
    x, fx = R.refine_gap(Fake(), psi, vals, deep, np.array([True]), 3, iters, step)
    assert abs(x[0] - psi0) < 1e-8 and abs(fx[0] + 0.01) < 1e-8
    masked = R.local_minima(vals[:, deep])
    _, f0 = R.refine_candidates(gap, np.broadcast_to(psi[deep], masked.shape), masked, 3,
                                R.DEEP_STRIDE * step, iters)
    assert f0[0] > 0.049


def two_minima_valley():
    """A design of the benchmark grid (200/202, m 0.2, ξ_R 0.6522, ξ_G −0.1304, w0 = m; exact
    kinematics, cosine cam), interfering by 137 µm, whose gap(ψ) has two local minima one step and a
    half apart (ψ ≈ 1.348 and 1.3685 rad, −136.65 and −137.03 µm): the lowest swept sample
    (column 669, not deepened) and the lowest deep sample (column 678) lie on either side."""
    return M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=-0.2 + 1.4 * 14 / 23,
                    x_circ=-0.2 + 1.6 / 23, w0=0.2)


def test_a_valley_with_two_local_minima_is_refined_from_both_candidates():
    """refine_gap's candidates of an overlapping design are the deep sequence's local minima and the
    lowest swept sample; here the two lie in one valley with two local minima, and each bracket's
    golden section finds a different one: the reported minimum is the lower, equal to a brute force
    (the gap sampled every 1/16 step over both brackets, the lowest sample polished by bounded
    Brent) within L · psi_tol (the search's ψ tolerance times the gap's ψ-Lipschitz bound, 4.6e-4 µm;
    measured 1.2e-5 µm), and 0.3 µm below the lowest swept sample's bracket alone (so that refining
    only the best candidate of a valley would be wrong by that much)."""
    d = two_minima_valley()
    res = R.evaluate(d)
    cl = R.Clearance(M.stack_designs([d]))
    psi = R.sweep_grid(cl.period, 721)
    step = psi[1] - psi[0]
    x = psi[663] + np.arange(0, 21 * 16 + 1) * step / 16        # columns 663 … 684
    g = cl.gap(x[None, :])[0]
    j = int(np.argmin(g))
    polish = minimize_scalar(lambda t: float(cl.gap(np.array([[t]]))[0, 0]),
                             bounds=(x[j] - step / 16, x[j] + step / 16), method="bounded",
                             options=dict(xatol=1e-10))
    brute = min(float(g[j]), float(polish.fun))
    lip = R.psi_lipschitz(M.stack_designs([d])).reshape(-1, 1)
    tol = R.Options().psi_tol
    assert 0.0 <= float(res["min_gap"][0]) - brute < float(lip[0, 0]) * tol
    assert abs(float(res["psi_gap"][0]) - float(polish.x)) < 1e-5
    # the lowest swept sample's bracket (± DEEP_STRIDE steps about column 669) alone
    iters = R.golden_iterations(step, tol)
    _, alone = R.golden_section(cl.gap, np.array([[psi[669] - 6 * step]]), np.array([[psi[669] + 6 * step]]),
                                iters=iters, lip=lip)
    assert float(alone[0, 0]) - brute > 0.3 / 1000.0
    # and the two candidates are the ones named
    res_c = R.pruned_sweep(cl, psi[360:], np.arange(360, 721), (), None, step)
    assert int(np.argmin(res_c[3][0])) + 360 == 669
    deep = np.arange(360, 721, R.DEEP_STRIDE)
    assert deep[int(np.argmin(res_c[3][0, deep - 360]))] == 678


@pytest.mark.parametrize("kin", KIN)
@pytest.mark.parametrize("samples", [2, 3, 4, 5])
def test_half_sweep_with_the_fewest_samples(samples, kin):
    """The half sweep's ends with two to five samples (the half then holds one to three): the same
    reductions as the whole sweep, the engaged measure too (a threshold that most of the cycle is
    below)."""
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2, kinematics=kin)
    opts = dict(psi_samples=samples, engaged_thresholds=(0.03,))
    half = R.evaluate(d, R.Options(**opts))
    whole = R.evaluate(d, R.Options(**opts, mirror=False))
    for k in ("min_h_rg", "min_h_gr", "min_gap", "engaged_teeth"):
        np.testing.assert_allclose(half[k], whole[k], rtol=0, atol=1e-12, err_msg=k)


@pytest.mark.parametrize("kin", KIN)
def test_mixed_batch_of_symmetric_and_asymmetric_cycles(kin):
    """A batch with sine terms (no mirror symmetry) next to cosine-only designs: the asymmetric ones
    take the whole sweep (mirror makes no difference to them), and the batch equals each design alone
    (bit for bit under first-order kinematics; under exact kinematics a batch solves the series of its
    wave generators on one grid and keeps one set of orders, which moves each by less than the series'
    truncation, kinematics.SERIES_TOL = 1e-12 mm a coefficient: lengths to 1e-11 mm, 4e-15 mm
    measured; a minimum's ψ within the golden tolerance psi_tol = 1e-6 rad, 5e-8 rad measured)."""
    base = dict(z_flex=160, z_circ=162, module=0.25, x_flex=0.4, x_circ=0.9, w0=0.25, kinematics=kin)
    designs = [M.Design(**base), M.Design(**base, harmonics=((2, 0.0, 0.01),)),
               M.Design(**{**base, "x_circ": 1.2}), M.Design(**base, harmonics=((4, 0.01, 0.004),))]
    flags = [int(M.symmetric_flags(d, 1)[0]) for d in designs]
    assert flags == [1, 0, 1, 0]
    opts = R.Options(psi_samples=181)
    batch = R.evaluate(M.stack_designs(designs), opts)
    for i, d in enumerate(designs):
        one = R.evaluate(d, opts)
        for k in one:
            if kin == "first-order":
                np.testing.assert_array_equal(batch[k][i], one[k][0], err_msg=k)
            else:
                atol = 1e-6 if k.startswith("psi_") else 1e-11
                np.testing.assert_allclose(batch[k][i], one[k][0], rtol=0, atol=atol, err_msg=k)
        if not flags[i]:
            whole = R.evaluate(d, R.Options(psi_samples=181, mirror=False))
            for k in one:
                np.testing.assert_array_equal(whole[k], one[k], err_msg=k)


def _concentric(zr=200, m=0.2, xr=0.3, xg=0.6, a0=math.radians(20)):
    """Hand values for rigid concentric gears (w0 → 0): MODEL.md §1 written out."""
    inv = lambda a: math.tan(a) - a
    r_r, r_g = m * zr / 2, m * (zr + 2) / 2
    rbr, rbg = r_r * math.cos(a0), r_g * math.cos(a0)
    r_ar, r_ag = r_r + m * (xr + 1), r_g + m * (xg - 1)
    r_fr, r_fg = r_r - m * (1.25 - xr), r_g + m * (xg + 1.25)
    br = (math.pi + 4 * xr * math.tan(a0)) / (2 * zr) + inv(a0)
    bg = (math.pi + 4 * xg * math.tan(a0)) / (2 * (zr + 2)) + inv(a0)
    tau = lambda r, rb, b: b - inv(math.acos(rb / r))
    return dict(r_r=r_r, rbr=rbr, rbg=rbg, r_ar=r_ar, r_ag=r_ag, r_fr=r_fr, r_fg=r_fg, br=br, bg=bg,
                tau=tau, zg=zr + 2)


@pytest.mark.parametrize("kin", KIN)
def test_rigid_limit_against_concentric_gears_by_hand(kin):
    """w0 → 0: tooth 0 turns rigidly by Φ = 2ψ/Z_G about the common centre. The flexspline tip corner
    then lies on the circular spline's normal through it at r_bG (τ_G(r_aR) − τ_R(r_aR) − |Φ|), the
    circular spline tip corner at r_bR (τ_G(r_aG) − τ_R(r_aG) − |Φ|) from the flexspline flank, and the
    radial clearances are r_fG − r_aR and r_aG − r_fR."""
    h = _concentric()
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.6, w0=1e-7, kinematics=kin)
    M.validate(d)
    psi = np.array([0.0, 0.02, -0.05])
    phi = np.abs(psi) * 2 / h["zg"]
    c = R.curves(d, psi)
    rg = h["rbg"] * (h["tau"](h["r_ar"], h["rbg"], h["bg"]) - h["tau"](h["r_ar"], h["rbr"], h["br"]) - phi)
    gr = h["rbr"] * (h["tau"](h["r_ag"], h["rbg"], h["bg"]) - h["tau"](h["r_ag"], h["rbr"], h["br"]) - phi)
    np.testing.assert_allclose(c["h_rg"][0], rg, atol=2e-7)
    np.testing.assert_allclose(c["h_gr"][0], gr, atol=2e-7)
    res = {k: np.asarray(v)[0] for k, v in R.evaluate(d, R.Options(psi_samples=181)).items()}
    assert abs(res["radial_major_tip"] - (h["r_fg"] - h["r_ar"])) < 2e-7
    assert abs(res["radial_major_root"] - (h["r_ag"] - h["r_fr"])) < 2e-7
    assert abs(res["radial_minor_tip"] - (h["r_ag"] - h["r_ar"])) < 2e-7


def test_normal_distance_equals_distance_to_explicit_foot_point():
    """r_b |θ − τ(d)| is the distance to the involute along its normal: construct the foot point
    explicitly (tangent from the point to the base circle, then the involute point on that tangent)
    and check it lies on the involute, that its distance is r_b |δ|, and that no point of a dense
    involute is nearer."""
    r_b, beta = 18.79, 0.03
    rng = np.random.default_rng(7)
    for _ in range(20):
        d = rng.uniform(19.2, 20.6)
        a = beta - (math.tan(math.acos(r_b / d)) - math.acos(r_b / d)) + rng.uniform(-0.004, 0.004)
        dist, delta = R.flank_distance(np.array(d), np.array(a), r_b, beta, 0.0, 10.0)
        p = np.array([-d * math.sin(a), d * math.cos(a)])
        # tangent point T on the base circle seen from p, on the side toward smaller polar angle
        alpha = math.acos(r_b / d)
        th_t = a - alpha
        t = r_b * np.array([-math.sin(th_t), math.cos(th_t)])
        u = np.array([-math.cos(th_t), -math.sin(th_t)])       # CCW tangent at T
        roll_foot = beta - th_t                                # involute of base angle β through T's tangent
        foot = t + r_b * roll_foot * u
        r_foot = float(np.hypot(*foot))
        th_foot = math.atan2(-foot[0], foot[1])
        assert abs(th_foot - (beta - (math.tan(math.acos(r_b / r_foot)) - math.acos(r_b / r_foot)))) < 1e-12
        assert abs(float(np.hypot(*(p - foot))) - float(dist)) < 1e-9
        # nothing on the involute is nearer
        rr = np.linspace(r_b, 21.0, 200001)
        ang = beta - (np.sqrt(1 - (r_b / rr) ** 2) / (r_b / rr) - np.arccos(r_b / rr))
        pts = np.column_stack([-rr * np.sin(ang), rr * np.cos(ang)])
        assert np.min(np.hypot(*(pts - p).T)) >= float(dist) - 1e-9


def test_roll_involute_is_the_involute_function():
    """roll_involute(r_b / cos α, r_b) = tan α − α (the involute function) for α up to 47° (the input
    rules' largest at a tip) against the same difference in extended precision (np.longdouble,
    64-bit mantissa on this machine) of the float64 radius's own α: to 1e-15 of its value up to 35°,
    1.5e-12 at 47° (the series' truncation, as its docstring states), and 0 at and below the base
    circle."""
    r_b = 18.79
    alpha = np.linspace(np.longdouble(1.0), np.longdouble(47.0), 4001) * (np.pi / np.longdouble(180.0))
    d = (r_b / np.cos(alpha)).astype(float)
    # the α of the rounded radius, and tan α from it, in extended precision
    dl = d.astype(np.longdouble)
    t = np.sqrt((dl - r_b) * (dl + r_b)) / np.longdouble(r_b)
    exact = t - np.arctan(t)
    rel = np.abs((R.roll_involute(d, r_b) - exact) / exact)
    low = alpha <= np.radians(np.longdouble(35.0))
    assert np.max(rel[low]) < 1e-15 * 4          # a few roundings of t in float64
    assert np.max(rel) < 1.5e-12
    assert np.all(R.roll_involute(np.array([r_b, r_b - 0.1, 1.0]), r_b) == 0.0)


def test_signed_distance_signs_on_hand_points():
    """Points on the axis of space 0: below the tip circle and inside the space are air (+), beyond
    the root circle is material (−) by exactly the radial distance; the tooth centre beyond the tip
    circle is material."""
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.6, w0=0.2)
    g = M.geometry(d)
    r_fg, r_ag = float(g.r_fg), float(g.r_ag)
    assert abs(float(R.sd_circ(np.array(r_fg + 0.01), 0.0, g)) + 0.01) < 1e-12
    assert abs(float(R.sd_circ(np.array(r_fg - 0.01), 0.0, g)) - 0.01) < 1e-12
    assert float(R.sd_circ(np.array(r_ag + 0.02), float(g.pitch_g) / 2, g)) < 0
    # the flexspline: tip land from above, rim from below
    r_ar, r_fr = float(g.r_ar), float(g.r_fr)
    assert abs(float(R.sd_flex(np.array(r_ar + 0.003), 0.0, g)) - 0.003) < 1e-12
    assert abs(float(R.sd_flex(np.array(r_fr - 0.5), float(g.hp_r), g)) + 0.5) < 1e-12


@pytest.mark.parametrize("kin", KIN)
def test_engaged_teeth_counts_the_measure_below_threshold(kin):
    """Z_R/(2π) times the measure of ψ in [−π, π) with gap < ε: against a fine direct count."""
    des, d = next((x for x in DESIGNS_BY[kin] if "harmonics" not in x[0]), DESIGNS_BY[kin][0])
    res = R.evaluate(d, R.Options(psi_samples=721, engaged_thresholds=(0.005, 0.02)))
    psi = np.linspace(-math.pi / 2, math.pi / 2, 20001)
    gap = R.curves(d, psi)["gap"][0]
    for j, eps in enumerate((0.005, 0.02)):
        frac = np.mean(gap[:-1] < eps)
        expect = des["z_flex"] * frac   # Z_R/(2π) · 2 · (π · frac)
        assert abs(res["engaged_teeth"][0, j] - expect) < 0.01 * des["z_flex"] * 0.01 + 0.05


@pytest.mark.parametrize("kin", KIN)
def test_backlash_is_sum_of_side_gaps_and_symmetric(kin):
    """At ψ = 0 the cosine-cam setup is symmetric: both side gaps equal, and each is at least the gap."""
    _, d = DESIGNS_BY[kin][3]
    cl = R.Clearance(d)
    left, right = cl.side_gaps(np.zeros((1, 1)))
    assert abs(left[0, 0] - right[0, 0]) < 1e-12
    assert left[0, 0] >= cl.gap(np.zeros((1, 1)))[0, 0] - 1e-12
    res = R.evaluate(d, R.Options(psi_samples=181))
    assert abs(res["backlash"][0] - 2 * left[0, 0]) < 1e-12


@pytest.mark.parametrize("kin", KIN)
def test_gap_never_exceeds_the_corner_clearances(kin):
    _, d = DESIGNS_BY[kin][11]
    psi = np.linspace(-math.pi / 2, math.pi / 2, 361)
    c = R.curves(d, psi)
    assert np.all(c["gap"] <= c["h_rg"] + 1e-12)
    assert np.all(c["gap"] <= c["h_gr"] + 1e-12)


@pytest.mark.parametrize("model", [dict(kinematics="first-order"), dict(), dict(cam="ellipse", cam_offset=0.5)],
                         ids=["first-order", "exact", "ellipse"])
def test_batch_equals_one_by_one(model):
    """Vectorising over designs changes nothing (one wave generator: one series for the batch)."""
    xr = np.array([0.0, 0.4, 0.8])
    xg = np.array([0.5, 0.9, 1.3])
    batch = R.evaluate(M.Design(z_flex=160, z_circ=162, module=0.25, x_flex=xr, x_circ=xg, w0=0.25, **model),
                       R.Options(psi_samples=181))
    for i in range(3):
        one = R.evaluate(M.Design(z_flex=160, z_circ=162, module=0.25, x_flex=xr[i], x_circ=xg[i], w0=0.25,
                                  **model), R.Options(psi_samples=181))
        for k in one:
            np.testing.assert_array_equal(batch[k][i], one[k][0])


def _overlapping_states(count, seed=11):
    """(Clearance of one design, ψ (1, 1), candidate gap) at states where the bodies overlap."""
    return overlapping_states((d for _, d in DESIGNS), count, seed, 6)


def test_signed_distance_is_1_lipschitz_along_every_outline_piece():
    """The pruning of deepest_overlap rests on it: between two points of a piece its signed distance
    to the other body changes by at most the arc length between them (dense samples, the arc length
    summed from the polar points themselves, not from piece_metric's closed form)."""
    for cl, psi, _ in _overlapping_states(40):
        pl = cl.placement(psi)
        for name, grp in cl.outline_pieces().items():
            t = np.linspace(0.0, 1.0, 801)
            lo, hi = grp["lo"][0, 0], grp["hi"][0, 0]
            ts = lo[None, :] + t[:, None] * (hi - lo)[None, :]          # (801, pieces)
            r, a = cl._piece_point(name, grp, ts[None, :, :])
            sd = cl._flex_points_sd if name.startswith("flex") else cl._circ_points_sd
            f = sd(pl, r, a)[0]
            x, y = -r[0] * np.sin(a[0]), r[0] * np.cos(a[0])
            step = np.hypot(np.diff(x, axis=0), np.diff(y, axis=0))
            assert np.all(np.abs(np.diff(f, axis=0)) <= step * (1 + 1e-9) + 1e-12), name
            # and piece_metric gives the same lengths (to the chords' error)
            scale, slope = cl.piece_metric(grp, name)
            length = (hi - lo) * (scale[0, 0] + slope[0, 0] * (hi + lo))
            np.testing.assert_allclose(step.sum(axis=0), length, rtol=1e-5, atol=1e-12)


def test_pruned_deepest_overlap_equals_searching_every_piece():
    """deepest_overlap with its Lipschitz pruning gives the value of a golden-section search of every
    piece of non-zero length over its whole length, with the outline vertices and the circular
    spline outline's two ends (the search before pruning, written here again)."""
    deeper = 0
    for cl, psi, gc in _overlapping_states(60):
        pl = cl.placement(psi)
        ends = cl._circ_points_sd(pl, np.full((1, 1, 2), cl.g.r_ag[0, 0]),
                                  np.array([-1.5, 1.5])[None, None, :] * cl.g.pitch_g[0, 0])
        full = np.minimum(gc, np.minimum(cl.outline_vertices(pl).min(axis=-1), ends.min(axis=-1)))
        for name, grp in cl.outline_pieces().items():
            sd = cl._flex_points_sd if name.startswith("flex") else cl._circ_points_sd
            f = lambda t, grp=grp, name=name, sd=sd: sd(pl, *cl._piece_point(name, grp, t))
            lo, hi = grp["lo"].copy(), grp["hi"].copy()
            _, val = R.golden_section(f, lo, hi, iters=R.DEEP_ITERATIONS)
            full = np.minimum(full, np.where(hi > lo, val, np.inf).min(axis=-1))
        pruned = cl.deepest_overlap(psi, gc)
        assert pruned[0, 0] == full[0, 0], (pruned, full)
        deeper += full[0, 0] < gc[0, 0]
    assert deeper >= 5            # the searches do find points deeper than the candidates


def test_every_piece_ends_at_outline_vertices():
    """reference.VERTEX_ENDS: the two ends of every outline piece of non-zero length are outline
    vertices (Clearance.outline_vertices, to 1e-12 mm: the flanks' ends are computed from their roll)
    or the circular spline outline's ends at ± 1.5 pitches, and the vertices are the first
    candidates of gap_candidates bit for bit; the radial lines have zero length exactly where
    r_fR ≥ r_bR (there (r_fR, ± β_bR) is no outline point: the flank starts from the root circle at
    τ_lo, and β_bR is often beyond half a pitch, under the next tooth). On the designs of
    _overlapping_states and on designs with the base circle outside the root circle."""
    states = [(cl, psi) for cl, psi, _ in _overlapping_states(20)]
    low = [d.with_(x_flex=-0.5) for _, d in random_designs(91, 30)]
    low = [d for d in low if R.Clearance(d).g.r_br[0, 0] > R.Clearance(d).g.r_fr[0, 0]][:5]
    assert low, "no design with r_bR > r_fR"
    states += [(R.Clearance(d), np.array([[0.03]])) for d in low]
    lines = 0
    for cl, psi in states:
        pl = cl.placement(psi)
        vf, _, vc, _ = cl.gap_candidates(psi)
        verts = cl.outline_vertices(pl)
        assert np.array_equal(verts[..., :8], vf[..., :8]) and np.array_equal(verts[..., 8:], vc[..., :12])
        ends = cl._circ_points_sd(pl, np.full((1, 1, 2), cl.g.r_ag[0, 0]),
                                  np.array([-1.5, 1.5])[None, None, :] * cl.g.pitch_g[0, 0])
        table = np.concatenate([verts, ends], axis=-1)
        for name, grp in cl.outline_pieces().items():
            sd = cl._flex_points_sd if name.startswith("flex") else cl._circ_points_sd
            i_lo, i_hi = R.VERTEX_ENDS[name]
            nonzero = (grp["hi"] > grp["lo"])[0, 0]
            for t, idx in ((grp["lo"], i_lo), (grp["hi"], i_hi)):
                own = sd(pl, *cl._piece_point(name, grp, t))[0, 0]
                np.testing.assert_allclose(own[nonzero], table[0, 0, idx][nonzero], rtol=0, atol=1e-12)
            if name == "flex_line":
                lines += int(nonzero.sum())
                # a radial line has zero length exactly where the base circle is inside the root circle
                assert np.all(nonzero == (cl.g.r_br[0, 0] > cl.g.r_fr[0, 0]))
    assert lines >= 2


# ----------------------------------------------------------------------------- the two models

@pytest.mark.parametrize("cam, offset", [("cosine", 0.0), ("ellipse", 0.0), ("ellipse", 0.5), ("ellipse", 1.5)])
def test_both_models_place_the_tooth_alike_at_the_major_axis(cam, offset):
    """MODEL.md §2: at ψ = 0 on a nominal cam (no harmonics) the material point is the major-axis
    point, |C(0)| = r_m + w0, and the normal is radial: ρ = r_m + w0, θ = ψ_t = 0 under exact
    kinematics as under first-order (w(0) = w0, v(0) = w'(0) = 0). So the placement, the clearances
    there, both side gaps (the backlash) and the radial clearances at the major axis agree; away from
    it the models differ (by about a µm at ψ = 1)."""
    base = dict(z_flex=200, z_circ=202, module=0.2, x_flex=np.array([0.3, 1.0, 0.0]),
                x_circ=np.array([0.7, -0.3, 0.5]), w0=np.array([0.2, 0.2, 0.15]))
    exact = M.Design(**base, cam=cam, cam_offset=offset)
    first = M.Design(**base, kinematics="first-order")
    for d in (exact, first):
        M.validate(d)
    zero = np.zeros((3, 1))
    a, b = R.Clearance(exact).placement(zero), R.Clearance(first).placement(zero)
    for f in ("ox", "oy", "psi_t", "th", "rho_off"):
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-12, err_msg=f)
    np.testing.assert_allclose(a.oy[:, 0], 20.0 + base["w0"], rtol=0, atol=1e-12)
    ca, cb = R.curves(exact, [0.0]), R.curves(first, [0.0])
    for k in R.METRICS:
        np.testing.assert_allclose(ca[k], cb[k], rtol=0, atol=1e-12, err_msg=k)
    ce, cf = R.Clearance(exact), R.Clearance(first)
    for side_e, side_f in zip(ce.side_gaps(zero), cf.side_gaps(zero)):       # backlash = their sum
        np.testing.assert_allclose(side_e, side_f, rtol=0, atol=1e-12)
    for r in (ce.g.r_ar, ce.g.r_fr):                                          # radial, major axis
        np.testing.assert_allclose(ce.tip_radius(zero, r), cf.tip_radius(zero, r), rtol=0, atol=1e-12)
    one = np.ones((3, 1))
    a, b = R.Clearance(exact).placement(one), R.Clearance(first).placement(one)
    assert np.all(np.hypot(a.ox - b.ox, a.oy - b.oy) > 1e-4)


POLE_CASES = [  # (Z_R, n_w, module, cam, cam offset [mm], neutral radius [mm] or None)
    (200, 2, 0.2, "cosine", 0.0, None), (200, 2, 0.2, "ellipse", 0.0, None),
    (200, 2, 0.2, "ellipse", 1.5, None), (100, 2, 0.5, "cosine", 0.0, 24.5),
    (160, 2, 0.25, "ellipse", 0.5, 19.6), (201, 3, 0.2, "cosine", 0.0, None)]


@pytest.mark.parametrize("z_r, waves, m, cam, offset, r_m", POLE_CASES)
def test_pole_condition_through_the_reference(z_r, waves, m, cam, offset, r_m):
    """With w0 = r_m (Z_G − Z_R)/Z_R the tooth origin is stationary at ψ = 0 under exact kinematics:
    dO/dψ = ((n_w/Z_G)(r_m + w0) − w0) e_θ there (ρ′(0) = 0 by symmetry, the tangent perpendicular to
    the radius, so dθ/dψ = Φ′ + r_m/(r_m + w0) − 1), zero at that w0 and only there. Central
    differences (h = 1e-5 rad) of Clearance.placement's origin (ox, oy), the circular spline frame."""
    z_g = z_r + waves
    rm = m * z_r / 2 if r_m is None else r_m
    pole = rm * (z_g - z_r) / z_r
    w0 = pole * np.array([1.0, 0.9, 1.1, 0.5])
    # (x_flex as an array too: reference.Clearance takes the batch size from the gear geometry)
    d = M.Design(z_flex=z_r, z_circ=z_g, module=m, waves=waves, x_flex=np.full(4, 0.3), x_circ=0.6, w0=w0,
                 cam=cam, cam_offset=offset, neutral_radius=r_m)
    M.validate(d)
    cl = R.Clearance(d)
    h = 1e-5
    p, q = cl.placement(np.full((4, 1), h)), cl.placement(np.full((4, 1), -h))
    vx, vy = ((p.ox - q.ox) / (2 * h))[:, 0], ((p.oy - q.oy) / (2 * h))[:, 0]
    expect = waves / z_g * (rm + w0) - w0
    assert np.all(np.abs(vy) <= 1e-8)                 # e_θ = (−1, 0) at θ = 0: no radial component
    np.testing.assert_allclose(-vx, expect, rtol=0, atol=1e-8)
    assert math.hypot(vx[0], vy[0]) <= 1e-8 and np.all(np.abs(vx[1:]) > 1e-3)


@pytest.mark.parametrize("cam", ["cosine", "ellipse"])
def test_the_models_converge_as_w0_squared(cam):
    """First-order kinematics is the first order of the exact (MODEL.md §2.2): max over the cycle of
    |Δ origin| and r_m |Δψ_t| between Clearance.placement under the two models falls as w0²
    (exponent fitted over w0 = 0.4, 0.2, 0.1, 0.05 mm: 2 ± 0.1; Z 200/202, m 0.2, r_m = 20 mm)."""
    w0 = np.array([0.4, 0.2, 0.1, 0.05])
    base = dict(z_flex=200, z_circ=202, module=0.2, x_flex=np.full(4, 0.3), x_circ=0.7, w0=w0)
    exact, first = M.Design(**base, cam=cam), M.Design(**base, kinematics="first-order")
    psi = np.linspace(-math.pi / 2, math.pi / 2, 1441)[None, :]
    a, b = R.Clearance(exact).placement(psi), R.Clearance(first).placement(psi)
    d_o = np.max(np.hypot(a.ox - b.ox, a.oy - b.oy), axis=1)
    d_t = 20.0 * np.max(np.abs(a.psi_t - b.psi_t), axis=1)
    for diff in (d_o, d_t):
        slope = np.polyfit(np.log(w0), np.log(diff), 1)[0]
        assert abs(slope - 2.0) <= 0.1, (slope, diff)


# ----------------------------------------------------------------------------- backlash (flanks only)

def hand_pair_designs(kin="exact"):
    """polygon_reference.hand_pairs as one batch Design, with the hand values [mm]."""
    pairs = P.hand_pairs()
    return (M.stack_designs([to_design({**des, "kinematics": kin}) for des, _ in pairs]),
            np.array([h for _, h in pairs]))


@pytest.mark.parametrize("kin", KIN)
def test_flank_backlash_at_w0_equal_m_by_hand(kin):
    """Case C (Z 200/202, m 0.2, ξ 1.0/−0.3, w0 = m): −177.85 µm = 2 m (ξ_G − ξ_R) sin α0, not twice
    the tip-corner depth (−422.4 µm, the radially embedded tip counted again); the same formula for
    the other pairs, both signs, α0 20° and 30°, to 0.01 µm."""
    batch, hand = hand_pair_designs(kin)
    res = R.evaluate(batch, R.Options(psi_samples=31))
    assert abs(hand[0] * UM - (-177.85)) < 0.005
    np.testing.assert_allclose(res["backlash"], hand, rtol=0, atol=TOL)
    assert res["radial_major_tip"][0] < -0.2        # case C's tip is embedded radially, not counted


@pytest.mark.parametrize("kin", KIN)
@pytest.mark.parametrize("xr, xg", [(1.0, -0.3), (0.3, 0.7)])
def test_flank_backlash_along_the_common_normal_by_hand(xr, xg, kin):
    """Away from w0 = m: r_bG β_bG − r_bR β_bR − (r_bG − r_bR) inv γ per side, cos γ = (r_bG − r_bR)/w0
    (polygon_reference.backlash_hand), wherever the common normal meets both flanks (a band of w0
    about 3 µm wide around m: the tangent turns fast as w0 nears r_bG − r_bR)."""
    w0s = np.linspace(0.19, 0.21, 201)
    des = [dict(z_flex=200, z_circ=202, module=0.2, pressure_angle=math.radians(20), x_flex=xr,
                x_circ=xg, w0=float(w), waves=2, kinematics=kin) for w in w0s]
    hand = [P.backlash_hand(x) for x in des]
    on = np.array([h is not None for h in hand])
    assert on.sum() >= 20 and not on.all()
    res = R.evaluate(M.stack_designs([to_design(x) for x in des]), R.Options(psi_samples=31))
    np.testing.assert_allclose(res["backlash"][on], np.array([h for h in hand if h is not None]),
                               rtol=0, atol=TOL)


def _clear_flank_designs(kin="exact"):
    """Random designs whose flank polylines at ψ = 0 neither cross nor lie on the wrong side, with
    and without an asymmetric wave generator (a sine term) and a turned and moved placement."""
    out = []
    rng = np.random.default_rng(5)
    for des, d in random_designs(5, 40, kinematics=kin):
        if rng.random() < 0.4:
            des = {**des, "harmonics": list(des.get("harmonics", ())) + [(3, 0.0, 0.02 * des["module"])]}
        if rng.random() < 0.4:
            des = {**des, "cs_turn": float(rng.uniform(-2e-3, 2e-3)),
                   "cs_shift": (float(rng.uniform(-0.01, 0.01)), float(rng.uniform(-0.01, 0.01)))}
        out.append(des)
    return out


@pytest.mark.parametrize("kin", KIN)
def test_flank_gaps_of_clear_flanks_match_dense_polylines(kin):
    """Where the two flanks of a side are apart (on the air side of each other), each side gap is the
    Euclidean distance between the two flank pieces: against the distance between dense polylines
    of the flanks alone (polygon_reference.flank_gaps), to 1e-5 mm."""
    checked = 0
    for des in _clear_flank_designs(kin):
        cl = R.Clearance(to_design(des))
        sides = [float(v[0, 0]) for v in cl.side_gaps(np.zeros((1, 1)))]
        brute, cross = P.flank_gaps(des)
        if cross or min(sides) <= 0.0:
            continue
        checked += 1
        np.testing.assert_allclose(sides, brute, rtol=0, atol=1e-5, err_msg=str(des))
    assert checked >= 15


def _scan(base, key, values):
    """Backlash and whether both common normals meet both flanks, over one parameter."""
    batch = M.stack_designs([base.with_(**{key: float(v)}) for v in values])
    M.validate(batch)
    cl = R.Clearance(batch)
    pl = cl.placement(np.zeros((cl.n, 1)))
    cn = np.isfinite(R.common_normal_gap(pl, cl.g, cl.r_m, 1.0)[:, 0])
    left, right = cl.side_gaps(np.zeros((cl.n, 1)))
    return (left + right)[:, 0], cn


@pytest.mark.parametrize("key, lo, hi, w0", [("w0", 0.16, 0.24, 0.2), ("x_circ", -0.5, 0.9, 0.2015),
                                           ("x_flex", -0.2, 1.2, 0.2015)])
@pytest.mark.parametrize("xr, xg", [(1.0, -0.3), (0.3, 0.7)])
def test_flank_backlash_is_continuous_across_the_common_normal_switch(key, lo, hi, w0, xr, xg):
    """Scans across the designs where the common normal stops meeting both flanks (the value then
    comes from the flank end points): no step larger than 3 times its neighbours' (a jump; the old
    definition jumped by 247 µm on case C's w0 scan)."""
    base = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=xr, x_circ=xg, w0=w0)
    values = np.linspace(lo, hi, 1601)
    if key == "x_flex":
        values = values[values < 1.0 + 0.9 * (xg + 0.3)]     # keep the flexspline tooth valid
    bl, cn = _scan(base, key, values)
    assert cn.any() and not cn.all()                          # the scan crosses the switch
    step = np.abs(np.diff(bl))
    neighbour = np.maximum(np.r_[step[1:], 0.0], np.r_[0.0, step[:-1]])
    assert np.all(step <= 3.0 * neighbour + 1e-7), (step.max() * UM, values[np.argmax(step - 3 * neighbour)])


def test_no_engaged_threshold_gives_an_empty_column_and_the_same_minima():
    """engaged_thresholds=() (the kernels accept it) gives engaged_teeth of shape (n, 0) and every
    other result as with a threshold (it feeds only the engaged measure and the pruning's gap
    ceiling, which then is the lowest sample's alone)."""
    batch = M.stack_designs([d for _, d in random_designs(61, 12)])
    none = R.evaluate(batch, R.Options(engaged_thresholds=(), psi_samples=181))
    one = R.evaluate(batch, R.Options(engaged_thresholds=(0.005,), psi_samples=181))
    assert none["engaged_teeth"].shape == (12, 0)
    for k in one:
        if k != "engaged_teeth":
            np.testing.assert_array_equal(none[k], one[k], err_msg=k)


@pytest.mark.parametrize("kinematics", ["exact", "first-order"])
def test_sample_placements_are_each_designs_own(kinematics):
    """Shared kinematics (issue 20): Clearance.motions finds the 4 motions of
    tests/designs.shared_motion_batch (counted by hand: the wave generator, r_m, Z_R, Z_G and ψ_centre,
    not the profile shifts nor the engagement's shift), and sample_placements (one placement per motion
    and sample, then each design's shift) equals every design's own placement on the broadcast grid bit
    for bit, shifted group included."""
    batch = shared_motion_batch(kinematics)
    cl = R.Clearance(batch)
    first, index = cl.motions()
    assert first.size == 4
    groups = index.reshape(5, 16)
    assert (groups == groups[:, :1]).all()                 # one motion per group of profile shifts
    assert len(set(groups[:4, 0])) == 4 and groups[4, 0] == groups[0, 0]
    psi = R.sweep_grid(cl.period, 37)
    shared = cl.sample_placements(psi)
    own = cl.placement(np.broadcast_to(psi, (cl.n, psi.size)))
    for f in R.Placement.__dataclass_fields__:
        np.testing.assert_array_equal(np.broadcast_to(getattr(shared, f), (cl.n, psi.size)),
                                      np.broadcast_to(getattr(own, f), (cl.n, psi.size)), err_msg=f)
    # the shifted group: its motion's frame turned by cs_turn = 2e-4 rad (shift_placement)
    np.testing.assert_allclose(shared.psi_t[64:80] - shared.psi_t[0:16], 2e-4, rtol=0, atol=1e-15)


def test_group_bounds_by_hand():
    """The least value of each run of equal groups; a group split into runs (wave order) gets the
    least over each run, still at least the group's least."""
    from kernels import cycle as C
    np.testing.assert_array_equal(C.group_bounds([3.0, 1.0, 2.0, 5.0, 4.0], [0, 0, 0, 1, 1]),
                                  [1.0, 1.0, 1.0, 4.0, 4.0])
    np.testing.assert_array_equal(C.group_bounds([5.0, 1.0, 7.0, 2.0], [0, 1, 1, 0]), [5.0, 1.0, 1.0, 2.0])
    assert C.group_bounds([], []).size == 0


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "84", None])
def test_a_bad_group_size_is_named(bad):
    d = M.Design(z_flex=40, z_circ=42, module=0.5, x_flex=0.3, x_circ=0.6, w0=0.5)
    with pytest.raises(ValueError, match="group_size"):
        R.evaluate(d, R.Options(psi_samples=31, group_size=bad))


def test_fixed_psi_only_evaluation_is_the_full_ones_at_fixed_psi():
    """Options.minima False: backlash and the radial clearances of the full evaluation, bit for bit,
    the same keys in the same order, min_* +inf at ψ 0, feasible, no engaged teeth."""
    from dataclasses import replace
    from designs import mixed_symmetry_batch
    d = mixed_symmetry_batch()
    full = R.evaluate(d, R.Options(psi_samples=61))
    fixed = R.evaluate(d, replace(R.Options(psi_samples=61), minima=False))
    assert list(fixed) == list(full)
    for k in ("backlash", "radial_major_tip", "radial_major_root", "radial_minor_tip"):
        np.testing.assert_array_equal(fixed[k], full[k], err_msg=k)
    for m in R.METRICS:
        assert np.all(np.isinf(fixed[f"min_{m}"])) and np.all(fixed[f"psi_{m}"] == 0.0), m
    assert fixed["feasible"].all() and fixed["engaged_teeth"].shape == full["engaged_teeth"].shape
    assert not np.any(fixed["engaged_teeth"])
