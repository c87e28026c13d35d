"""kernels/teeth.py: every tooth around the whole circumference.

Checked against: the nominal evaluation (zero errors give the same numbers: an identity of the
parameterisation), hand calculations (an eccentricity e along a space's axis lowers that space's
radial clearance at the major axis by exactly e; a pure rotation of the circular spline's spaces moves
both flanks of a space by r_bG δθ along their normals, so the sum of the side gaps is unchanged; a
rigid shift of e changes the gap between bodies that are apart by at most e, and by at least
e cos(π/Z_G) at the space best aligned with it), the brute-force polygon geometry of
tests/polygon_reference.py at a shifted placement, and the kernels (Warp CPU, PoCL) against the
reference.

Both kinematic models (MODEL.md §2): exact (the Design's default; the brute force places the tooth by
tests/polygon_kinematics.py) and first-order, each test run for both (``KIN``) where it is cheap; the
elliptical cam and a wave generator with odd harmonics (whose lobes differ, so that ψ_centre matters)
under exact kinematics.
"""
import math

import numpy as np
import pytest

from kernels import model as M
from kernels import reference as R
from kernels import teeth as T
from designs import perturbed_gears, random_designs

UM = 1000.0
OPTS = R.Options(psi_samples=121)
KIN = ("exact", "first-order")


def small_designs(seed, count, z_max=64, kinematics="exact"):
    """Random valid designs of the tests' generator with few teeth (Z_G · n_w rows each)."""
    out = []
    k = 0
    while len(out) < count:
        for _, d in random_designs(seed + k, 8, kinematics=kinematics):
            if int(d.z_flex) <= z_max and len(out) < count:
                out.append(d)
        k += 1
    return out


G40 = dict(z_flex=40, z_circ=42, module=0.5, x_flex=0.3, x_circ=0.6, w0=0.5)
ZERO_CASES = ([pytest.param(d, id=f"{kin}-{i}") for kin in KIN
               for i, d in enumerate(small_designs(11, 6, kinematics=kin))]
              + [pytest.param(M.Design(**G40, cam="ellipse", cam_offset=t), id=f"ellipse-{t}") for t in (0.0, 1.5)])
MODELS = {"exact": {}, "first-order": dict(kinematics="first-order"), "ellipse": dict(cam="ellipse", cam_offset=0.5)}


@pytest.mark.parametrize("d", ZERO_CASES)
def test_zero_errors_reproduce_the_nominal_evaluation(d):
    nom = R.evaluate(d, OPTS)
    per = T.evaluate_teeth(d, None, None, OPTS)
    for k in ("min_h_rg", "min_h_gr", "min_gap", "backlash", "radial_major_tip", "radial_minor_tip"):
        assert per[k][0] == pytest.approx(nom[k][0], abs=1e-9), k
    assert per["feasible"][0] == nom["feasible"][0]
    # the minimum's ψ is that of the nominal (± on a mirror-symmetric cycle), on one of the lobes
    lobe_psi = per["psi_gap"][0] - 2 * math.pi * per["lobe_gap"][0] / int(d.waves)
    lobe_psi = (lobe_psi + math.pi) % (2 * math.pi) - math.pi
    assert abs(abs(lobe_psi) - abs(nom["psi_gap"][0])) < 1e-6


@pytest.mark.parametrize("model", list(MODELS))
def test_zero_errors_with_lobes_that_differ(model):
    """Odd harmonics (n = 1, 3) make the two lobes of a turn differ (the cycle is the full turn and has
    no mirror symmetry). With zero errors the engagements of lobe l are the nominal placement at
    ψ_centre = πl + ψ: the per-tooth minima are the nominal minima over the full turn (the nominal swept
    on the same ψ grid: 241 samples over 2π against 121 over each lobe's π), the backlash is the
    smaller of the nominal flank-gap sums at ψ = 0 and ψ = π, the radial clearance at the major axis
    the smaller of the nominal ones there, and the minor-axis one the smaller at ψ = ±π/2."""
    d = M.Design(**G40, harmonics=((1, 0.004, -0.003), (3, 0.0, 0.003)), **MODELS[model])
    M.validate(d)
    assert M.cycle_period(d) == 2 * math.pi and not M.symmetric_flags(d, 1)[0]
    nom = R.evaluate(d, R.Options(psi_samples=241))
    per = T.evaluate_teeth(d, None, None, OPTS)
    for k in ("min_h_rg", "min_h_gr", "min_gap"):
        assert per[k][0] == pytest.approx(nom[k][0], abs=1e-9), k
    assert abs(R.wrap_angle(per["psi_gap"][0] - nom["psi_gap"][0])) < 1e-6
    cl = R.Clearance(d)
    lobes = np.array([[0.0, math.pi]])
    left, right = cl.side_gaps(lobes)
    assert per["backlash"][0] == pytest.approx((left + right).min(), abs=1e-12)
    assert (left + right)[0, 0] != pytest.approx((left + right)[0, 1], abs=1e-6)      # the lobes differ
    major = (cl.g.r_fg - cl.tip_radius(lobes, cl.g.r_ar)).min()
    minor = (cl.g.r_ag - cl.tip_radius(lobes + math.pi / 2, cl.g.r_ar)).min()
    assert per["radial_major_tip"][0] == pytest.approx(major, abs=1e-12)
    assert per["radial_minor_tip"][0] == pytest.approx(minor, abs=1e-12)


@pytest.mark.parametrize("model", list(MODELS))
def test_rows_cover_every_space_and_lobe_once(model):
    d = M.Design(z_flex=40, z_circ=42, module=0.5, x_flex=0.3, x_circ=0.5, w0=0.5, **MODELS[model])
    rows = T.engagement_rows(d)
    assert M.batch_size(rows) == 42 * 2
    turn = np.asarray(rows.cs_turn).reshape(42, 2)
    centre = np.asarray(rows.psi_centre).reshape(42, 2)
    p = 2 * math.pi / 42
    assert np.allclose(turn, -np.array([0.0, p])[None, :])          # lobe l sits at space l of P(ψ)
    assert np.allclose(centre, np.array([0.0, math.pi])[None, :])
    # the tooth of lobe l at ψ = 2πl/n_w is in the middle of its space (θ of the placement ≈ 0)
    cl = R.Clearance(rows)
    assert np.max(np.abs(cl.placement(np.zeros((84, 1))).th)) < 1e-12


@pytest.mark.parametrize("model", list(MODELS))
def test_eccentricity_lowers_the_radial_clearance_by_e_at_its_space(model):
    d = M.Design(z_flex=40, z_circ=42, module=0.5, x_flex=0.3, x_circ=0.5, w0=0.5, **MODELS[model])
    nom = R.evaluate(d, OPTS)
    e, j = 0.004, 7
    beta = 2 * math.pi * j / 42
    err = T.CircularSplineErrors(np.array([-e * math.sin(beta)]), np.array([e * math.cos(beta)]))
    out = T.evaluate_teeth(d, err, None, OPTS)
    assert out["radial_major_tip"][0] == pytest.approx(nom["radial_major_tip"][0] - e, abs=1e-9)
    # per engagement: space j (both lobes) loses e, the opposite space gains e
    rows = R.evaluate(T.engagement_rows(d, err), T.lobe_options(d, OPTS))
    rad = rows["radial_major_tip"].reshape(42, 2)
    assert np.allclose(rad[j], nom["radial_major_tip"][0] - e, atol=1e-9)
    assert np.allclose(rad[(j + 21) % 42], nom["radial_major_tip"][0] + e, atol=1e-9)


@pytest.mark.parametrize("kin", KIN)
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_eccentricity_changes_the_worst_tooth_gap_by_e(seed, kin):
    """Bodies apart: a rigid shift |e| changes the gap by at most e; the space whose axis is best
    aligned with the contact normal sees e cos(δ) with δ ≤ π/Z_G."""
    rng = np.random.default_rng(seed)
    for d in small_designs(100 + seed, 20, kinematics=kin):
        nom = R.evaluate(d, OPTS)
        if nom["min_gap"][0] > 0.01:          # a clear design (10 µm)
            break
    else:
        pytest.fail("no clear design among the random ones")
    e = 0.002
    ang = rng.uniform(0, 2 * math.pi)
    err = T.CircularSplineErrors(np.array([e * math.cos(ang)]), np.array([e * math.sin(ang)]))
    out = T.evaluate_teeth(d, err, None, OPTS)
    change = out["min_gap"][0] - nom["min_gap"][0]
    z_g = int(d.z_circ)
    assert -e - 1e-9 <= change <= -e * math.cos(math.pi / z_g) + 2e-7, (change, e)


@pytest.mark.parametrize("model", list(MODELS))
def test_a_common_rotation_of_every_space_keeps_the_backlash(model):
    d = M.Design(z_flex=40, z_circ=42, module=0.5, x_flex=0.3, x_circ=0.5, w0=0.5, **MODELS[model])
    nom = R.evaluate(d, OPTS)
    err = T.CircularSplineErrors(np.zeros(1), np.zeros(1), np.full((1, 42), 0.003))
    out = T.evaluate_teeth(d, err, None, OPTS)
    assert out["backlash"][0] == pytest.approx(nom["backlash"][0], abs=1e-9)
    # one side gap grows and the other shrinks by r_bG δθ (involutes move along their normals)
    g = M.geometry(d)
    rows = T.engagement_rows(d, err)
    cl = R.Clearance(M.take_designs(rows, np.array([0])))
    left, right = cl.side_gaps(np.zeros((1, 1)))
    l0, r0 = R.Clearance(d).side_gaps(np.zeros((1, 1)))
    shift = float(g.r_bg) * 0.003 / float(g.r_g)
    assert abs(left[0, 0] - l0[0, 0]) == pytest.approx(shift, abs=1e-9)
    assert (left - l0)[0, 0] == pytest.approx(-(right - r0)[0, 0], abs=1e-9)


@pytest.mark.parametrize("model", list(MODELS))
def test_shifted_placement_against_the_brute_force(model):
    """The gap at a turned and moved placement against the polygon geometry moved the same way (the
    brute force placed by the same kinematic model: polygon_reference.placement), within the bound of
    polygon_reference.clearance_bound: the polygons' chord errors (5.1e-7 mm for this 40-tooth,
    m 0.5 gear, most of it the flexspline flank's chords near its foot) plus the difference of the
    two placements (a few 1e-8 mm from the brute force's quadratures) times its lever."""
    shapely = pytest.importorskip("shapely")
    import polygon_reference as P
    d = M.Design(z_flex=40, z_circ=42, module=0.5, x_flex=0.3, x_circ=0.5, w0=0.5, **MODELS[model])
    des = dict(z_flex=40, z_circ=42, module=0.5, x_flex=0.3, x_circ=0.5, w0=0.5, waves=2,
               pressure_angle=math.radians(20.0), **MODELS[model])
    turn, sx, sy = -0.004, 0.003, -0.002
    row = d.with_(cs_turn=turn, cs_shift_x=sx, cs_shift_y=sy)
    cl = R.Clearance(row)
    for psi in (-0.9, -0.3, 0.0, 0.5, 1.1):
        ours = cl.gap(np.array([[psi]]))[0, 0]
        brute = P.gap_shifted(des, psi, turn, sx, sy)
        assert ours == pytest.approx(brute, abs=_bound(cl, des, psi, 0.0, turn, sx, sy)), psi


@pytest.mark.parametrize("model", list(MODELS))
def test_engagement_rows_against_the_brute_force(model):
    """Rows of kernels.teeth.engagement_rows (space j, lobe l: ψ_centre = πl, the turn and shift of
    the space's position error and the eccentricity) on a wave generator whose lobes differ (odd
    harmonics): each row's gap at a few ψ against the polygon geometry placed at ψ_centre + ψ, then
    turned and moved by the row's cs_turn and (cs_shift_x, cs_shift_y), within the bound of
    polygon_reference.clearance_bound (as in test_shifted_placement_against_the_brute_force; the
    first-order brute force's trapezoid v(ψ) = −∫₀^ψ w is 7e-8 mm off at |ψ| ≈ 3 rad)."""
    pytest.importorskip("shapely")
    import polygon_reference as P
    harm = ((1, 0.004, -0.003), (3, 0.0, 0.003))
    d = M.Design(z_flex=40, z_circ=42, module=0.5, x_flex=0.3, x_circ=0.5, w0=0.5, harmonics=harm,
                 **MODELS[model])
    des = dict(z_flex=40, z_circ=42, module=0.5, x_flex=0.3, x_circ=0.5, w0=0.5, waves=2,
               pressure_angle=math.radians(20.0), harmonics=list(harm), **MODELS[model])
    rng = np.random.default_rng(8)
    err = T.CircularSplineErrors(np.array([0.003]), np.array([-0.002]), 0.004 * rng.standard_normal((1, 42)))
    rows = T.engagement_rows(d, err)
    for j, lobe in ((0, 1), (7, 0), (30, 1)):
        row = M.take_designs(rows, np.array([2 * j + lobe]))
        psi_c, turn = float(row.psi_centre[0]), float(row.cs_turn[0])
        sx, sy = float(row.cs_shift_x[0]), float(row.cs_shift_y[0])
        assert psi_c == pytest.approx(math.pi * lobe, abs=1e-15)
        cl = R.Clearance(row)
        for psi in (-0.8, -0.2, 0.0, 0.6, 1.2):
            ours = cl.gap(np.array([[psi]]))[0, 0]
            brute = P.gap_shifted(des, psi_c + psi, turn, sx, sy)
            tol = _bound(cl, des, psi, psi_c, turn, sx, sy)
            assert ours == pytest.approx(brute, abs=tol), (j, lobe, psi, ours, brute, tol)


def _bound(cl, des, psi, psi_c, turn, sx, sy):
    """polygon_reference.clearance_bound of the brute force at ψ_centre + ψ (turned and moved) against
    reference.Clearance ``cl``'s own placement at ψ."""
    import polygon_reference as P
    pl = cl.placement(np.array([[psi]]))
    return P.clearance_bound({**des, "cs_turn": turn, "cs_shift": (sx, sy)}, psi_c + psi,
                             (pl.ox[0, 0], pl.oy[0, 0]), pl.psi_t[0, 0])


@pytest.mark.parametrize("kin", KIN)
@pytest.mark.parametrize("spec", ["warp:cpu", "opencl"])
def test_kernels_match_the_reference_tooth_by_tooth(spec, kin):
    from kernels.backends import BackendError, get_backend
    d, err = perturbed_gears(5, kin)
    ref = T.evaluate_teeth(d, err, None, OPTS)
    for prec, tol in (("float64", 1e-3 / UM), ("float32", 0.02 / UM)):
        try:
            be = get_backend(spec, prec)
        except BackendError as e:
            pytest.skip(str(e))
        out = T.evaluate_teeth(d, err, be, OPTS)
        for k in ("min_h_rg", "min_h_gr", "min_gap", "backlash", "radial_major_tip", "radial_minor_tip"):
            assert np.max(np.abs(out[k] - ref[k])) < tol, (spec, prec, k)


@pytest.mark.parametrize("model", list(MODELS))
@pytest.mark.parametrize("xr, xg", [(1.0, -0.3), (0.3, 0.7)])
def test_every_engagement_has_the_flank_backlash_by_hand(xr, xg, model):
    """Zero errors: every engagement (space j, lobe l: a turned placement at ψ_centre = 2πl/n_w) has
    the flank backlash 2 m (ξ_G − ξ_R) sin α0 of w0 = m (MODEL.md §3), and so has the gear: at a
    lobe's centre every model puts the tooth at ρ = r_m + w0 on the space's axis."""
    m = 0.5
    d = M.Design(z_flex=40, z_circ=42, module=m, x_flex=xr, x_circ=xg, w0=m, **MODELS[model])
    hand = 2 * m * (xg - xr) * math.sin(math.radians(20.0))
    rows = T.engagement_rows(d)
    cl = R.Clearance(rows)
    left, right = cl.side_gaps(np.zeros((cl.n, 1)))
    np.testing.assert_allclose((left + right)[:, 0], hand, rtol=0, atol=1e-8)
    assert T.evaluate_teeth(d, None, None, R.Options(psi_samples=31))["backlash"][0] == pytest.approx(hand, abs=1e-8)


def _grouped_pair(spec, prec, kin, x_circ):
    """The engagement rows of a perturbed batch (its circular splines' shifts about ``x_circ``: 0.8
    clear, 0.5 interfering by 25–45 µm) evaluated by ``spec`` without groups and with gear_options'
    (each gear's rows one group, no engaged-teeth thresholds in both)."""
    from dataclasses import replace
    from kernels.backends import BackendError, get_backend
    n = 3 if spec == "numpy" else 6         # the reference is slow
    d, err = perturbed_gears(6, kin, n=n)
    d = d.with_(x_circ=np.asarray(d.x_circ) - 0.8 + x_circ)
    rows = T.engagement_rows(d, err)
    grouped = T.gear_options(d, R.Options(psi_samples=121))
    assert grouped.group_size == 42 * 2 and grouped.engaged_thresholds == ()
    if spec == "numpy":
        ev = R.evaluate
    else:
        try:
            ev = get_backend(spec, prec).evaluate
        except BackendError as e:
            pytest.skip(str(e))
    plain = ev(rows, replace(grouped, group_size=1))
    # a gap margin between the gears' least gaps, so that some gears are feasible and some are not
    least = plain["min_gap"].reshape(n, -1).min(axis=1)
    margin = float(np.median(least))
    with_margin = lambda o: replace(o, margin_gap=margin, margin_h_rg=-1.0, margin_h_gr=-1.0)
    return (ev(rows, with_margin(replace(grouped, group_size=1))), ev(rows, with_margin(grouped)), n, 84)


GROUP_CASES = ([("numpy", "float64", kin, 0.8) for kin in KIN] + [("numpy", "float64", "exact", 0.5)]
               + [(spec, prec, kin, x) for spec in ("warp:cpu", "opencl") for prec in ("float64", "float32")
                  for kin in KIN for x in (0.8, 0.5)])


@pytest.mark.parametrize("spec, prec, kin, x_circ", GROUP_CASES)
def test_gear_groups_keep_each_gears_least_values_and_their_place(spec, prec, kin, x_circ):
    """Each gear's rows one group (reference.Options.group_size): per gear each metric's least value,
    the ψ, space and lobe of its first row holding it, and whether every row is feasible are those of
    the evaluation without groups, bit for bit, on every backend; backlash, the radial clearances and
    engaged teeth of every row too; a row's value of each metric is never below its gear's least, and
    above it before that first row. The bounds act: rows keep samples above their refined values."""
    plain, grouped, n, per = _grouped_pair(spec, prec, kin, x_circ)
    a, b = T.reduce_rows(plain, n, 42, 2), T.reduce_rows(grouped, n, 42, 2)
    assert set(a) == set(b)
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    assert 0 < a["feasible"].sum() < n              # the margin splits the gears
    assert set(plain) == set(grouped)
    for k in ("backlash", "radial_major_tip", "radial_major_root", "radial_minor_tip", "engaged_teeth"):
        assert np.array_equal(plain[k], grouped[k]), k
    acted = False
    for k in ("min_h_rg", "min_h_gr", "min_gap"):
        v0, v1 = plain[k].reshape(n, per), grouped[k].reshape(n, per)
        least, first = v0.min(axis=1), np.argmin(v0, axis=1)
        assert np.all(v1 >= least[:, None]), k
        for i in range(n):
            assert np.all(v1[i, :first[i]] > least[i]), k
        acted |= bool(np.any(v1 > v0))
    assert acted
    if x_circ < 0.8:
        assert a["min_gap"].max() < 0
    assert np.all(np.asarray(grouped["feasible"]).reshape(n, per).all(axis=1) == a["feasible"])


def _counting(ev, log):
    """``ev`` (an evaluate) that appends (rows, opts.minima) of each call to ``log``."""
    def call(d, o):
        log.append((M.batch_size(d), o.minima))
        return ev(d, o)
    return call


@pytest.mark.parametrize("kin", KIN)
def test_rigid_bounds_hold_on_dense_samples(kin):
    """Each engagement's lower bounds (kernels.teeth.nominal_bounds of its lobe's perfect engagement
    − rigid_offsets) are below every value of its h_RG, h_GR and gap, sampled by the reference four
    times per step over the whole span its evaluation reads (the sweep ± DEEP_STRIDE steps), on
    another grid than the bound's; and they are no looser than the sum of their parts."""
    d, err = perturbed_gears(8, kin, n=1)
    o = T.gear_options(d, R.Options(psi_samples=61))
    nominal = T.nominal_rows(d)
    bound0, _ = T.nominal_bounds(nominal, o, None)
    import kernels.psi_bound as PB
    eps = T.rigid_offsets(d, err, PB.point_radius(R.Clearance(nominal), o.period)).reshape(42, 2)
    assert np.isfinite(bound0).all()                     # the perfect engagement's bodies are apart
    rows = T.engagement_rows(d, err)
    cl = R.Clearance(rows)
    step = o.period / (o.psi_samples - 1)
    reach = R.DEEP_STRIDE * step
    psi = np.linspace(-o.period / 2 - reach + step / 7, o.period / 2 + reach - step / 7, 4 * 72 + 1)
    grid = np.broadcast_to(psi, (cl.n, psi.size))
    dense = np.stack([cl.h_rg(grid).min(axis=1), cl.h_gr(grid).min(axis=1), cl.gap(grid).min(axis=1)], axis=-1)
    low = (bound0[None, :, :] - eps[:, :, None]).reshape(-1, 3)
    assert np.all(dense >= low), (dense - low).min()
    # and no looser than its parts: the two engagements differ by at most ε each way, the nominal's
    # bound is at most L Δ / 2 + PRUNE_MARGIN below its minimum (Δ its finest spacing), the dense
    # samples at most L δ / 2 above the engagement's
    from kernels import pipeline as P
    lip = P.psi_bounds(nominal, o, np.float64)[None, :, None]
    slack = (2 * eps[:, :, None] + 0.5 * lip * (step / T.RIGID_DENSITY + (psi[1] - psi[0]))
             + R.PRUNE_MARGIN).reshape(-1, 1)
    assert np.all(dense - low <= slack + 1e-12)


@pytest.mark.parametrize("kin", KIN)
def test_moved_bounds_hold_on_dense_samples_in_their_valleys(kin):
    """Over every interval of its perfect engagement's sweep each engagement's values are at least
    that interval's bound − ε (so outside the valley at least U + PRUNE_MARGIN), and over the valley
    at least its second bound (kernels.teeth.moved_bounds: the perfect engagement moved by the
    eccentricity of its block of spaces), sampled by the reference four times per step on another
    grid; the second bound is tighter than the first for most engagements (a larger eccentricity than
    pitch error here, as in the Monte Carlo study)."""
    import kernels.psi_bound as PB
    d, err = perturbed_gears(9, kin, n=1)
    err = T.CircularSplineErrors(np.array([0.02]), np.array([-0.012]), err.position / 3)
    o = T.gear_options(d, R.Options(psi_samples=241))
    nominal = T.nominal_rows(d)
    bound0, _, psi, iv = T.nominal_bounds(nominal, o, None, intervals=True)
    r_max = PB.point_radius(R.Clearance(nominal), o.period)
    eps = T.rigid_offsets(d, err, r_max).reshape(1, 42, 2)
    rows = T.engagement_rows(d, err)
    cl = R.Clearance(rows)
    dense = np.linspace(psi[0] + (psi[1] - psi[0]) / 9, psi[-1] - (psi[1] - psi[0]) / 9, 4 * (psi.size - 1) + 1)
    grid = np.broadcast_to(dense, (cl.n, dense.size))
    vals = np.stack([cl.h_rg(grid), cl.h_gr(grid), cl.gap(grid)], axis=-1).reshape(42, 2, dense.size, 3)
    at = np.clip(np.searchsorted(psi, dense) - 1, 0, psi.size - 2)                # each sample's interval
    for lobe in range(2):
        first = iv[lobe][at][None, :, :] - eps[0, :, lobe][:, None, None]
        assert np.all(vals[:, lobe] >= first), (vals[:, lobe] - first).min()
    upper = vals.min(axis=(0, 1, 2))[None, :] + 0.002                            # a U above the least
    low2, valley, apart = T.moved_bounds(d, err, None, o, eps, r_max, upper, bound0, psi, iv)
    assert apart.all() and valley.any() and not valley.all()
    tighter = 0
    for lobe in range(2):
        inside = valley[lobe][at]
        sub = vals[:, lobe][:, inside]                                            # (42, samples, 3)
        assert np.all(sub >= low2[0, :, lobe][:, None, :]), (sub - low2[0, :, lobe][:, None, :]).min()
        tighter += int(np.sum(low2[0, :, lobe, 2] > bound0[lobe, 2] - eps[0, :, lobe]))
    assert tighter > 42


@pytest.mark.parametrize("spec, prec", [("numpy", "float64"), ("warp:cpu", "float64"), ("warp:cpu", "float32"),
                                        ("opencl", "float64"), ("opencl", "float32")])
@pytest.mark.parametrize("x_circ", [0.8, 0.5])
def test_rigid_bounds_keep_every_reduced_result(spec, prec, x_circ):
    """evaluate_teeth with the engagements bounded by the rigid motion of their circular spline's
    errors (``rigid``) gives every reduced result of evaluating every engagement, bit for bit, on
    every backend: clear gears (0.8), of which some engagements are evaluated at their fixed ψ only
    (fails where none is), and interfering ones (0.5, the perfect engagement's bodies overlap: every
    engagement evaluated)."""
    from kernels.backends import BackendError, get_backend
    n = 2 if spec == "numpy" else 6
    d, err = perturbed_gears(6, "exact", n=n)
    d = d.with_(x_circ=np.asarray(d.x_circ) - 0.8 + x_circ)
    opts = R.Options(psi_samples=121)
    backend, owner = None, R                    # the reference's evaluate is counted on its module
    if spec != "numpy":
        try:
            backend = owner = get_backend(spec, prec)
        except BackendError as e:
            pytest.skip(str(e))
    log = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(owner, "evaluate", _counting(owner.evaluate, log))
        got = T.evaluate_teeth(d, err, backend, opts, rigid=True)
    want = T.evaluate_teeth(d, err, backend, opts, rigid=False)
    assert set(got) == set(want)
    for k in want:
        assert np.array_equal(got[k], want[k]), k
    fixed_only = sum(rows for rows, minima in log if not minima)
    # without circular spline errors every engagement of a lobe is alike: one evaluation of them all
    none = T.CircularSplineErrors.none(n)
    with pytest.MonkeyPatch.context() as mp:
        calls = []
        mp.setattr(owner, "evaluate", _counting(owner.evaluate, calls))
        T.evaluate_teeth(d, none, backend, opts, rigid=True)
    assert calls == [(n * 84, True)]
    if x_circ == 0.8:
        assert 0 < fixed_only < n * 84
        assert sum(rows for rows, minima in log if minima) < n * 84
    else:
        assert want["min_gap"].max() < 0 and fixed_only == 0


def test_gear_groups_in_the_warp_backends_cpu_blocks():
    """The Warp backend on the CPU hands blocks of rows to its threads; a block that cuts a gear's
    rows (here 3 gears of 84 rows in 2 blocks of 126) keeps each gear's groups apart
    (kernels.pipeline.block_options): the reduced results equal those without groups, bit for bit.
    (Each block numbering its rows' groups from its own first row joined the end of one gear and the
    start of the next, so that one gear's least values stopped another's refinements.)"""
    import os
    from dataclasses import replace
    from kernels.backends import BackendError, get_backend
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one core: the Warp backend makes one block")
    try:
        be = get_backend("warp:cpu", "float32")
    except BackendError as e:
        pytest.skip(str(e))
    d, err = perturbed_gears(6, "exact", n=3)
    # the middle gear clear by more than the last, its worst spaces in its second half of rows
    d = d.with_(x_circ=np.asarray(d.x_circ) + np.array([0.0, 0.2, -0.2]))
    pos = err.position.copy()
    pos[1, 25:35] += 0.01 * np.hanning(10)
    err = T.CircularSplineErrors(err.ecc_x, err.ecc_y, pos)
    rows = T.engagement_rows(d, err)
    grouped = T.gear_options(d, R.Options(psi_samples=121))
    assert be._threads(M.batch_size(rows)) >= 2
    a = T.reduce_rows(be.evaluate(rows, grouped), 3, 42, 2)
    b = T.reduce_rows(be.evaluate(rows, replace(grouped, group_size=1)), 3, 42, 2)
    for k in b:
        assert np.array_equal(a[k], b[k]), k
