"""kernels/strength.py against values computed another way (issue 18, deliverable 2).

* tip lands: ISO 21771's tip thickness s_a (external and internal gear) over random designs, and the
  arc of the tip circle measured on the dense polygons of tests/polygon_reference.py;
* the flexspline's chordal root thickness: the distance between the two flank points at r_lo computed
  from the parametric involute (and the polygon's flank feet);
* rim strain: the hand derivation for the first-order cosine cam, −(w + w″)/r_m² with w″ by finite
  differences, and, under exact kinematics, the curvature of the neutral curve of the independent
  brute force tests/polygon_kinematics.py (circle through three points, Richardson-extrapolated), the
  ellipse's closed-form curvature at its axis ends, and a dense brute-force peak;
* backlash_arcmin: the identity and hand numbers;
* engaged_near_min: an exact measure (crossings of the dense gap located by bisection) with an error
  bound for the linear interpolation, the engaged_teeth count of ``evaluate``, other backends.

Lengths in mm, angles in rad, strains dimensionless.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import polygon_kinematics as PK
import polygon_reference as P
from kernels import model as M
from kernels import reference as R
from kernels import strength as S
from kernels.backends import BackendError, get_backend
from kernels.cycle import sweep_grid

ARCMIN_PER_RAD = 10800.0 / math.pi     # 60 · 180 / π, written again here


def _inv(a):
    return np.tan(a) - a


def _random_gears(seed, n):
    """n random gear pairs (two waves) as a batch Design: Z_R 20…400, m, α0 14.5…30°, ξ, h_a*, c*;
    kept where both tip circles lie outside their base circles (ISO's α_a exists)."""
    rng = np.random.default_rng(seed)
    zr = rng.integers(20, 401, 4 * n).astype(float)
    m = rng.choice([0.1, 0.2, 0.25, 0.5, 1.0, 2.5], 4 * n)
    a0 = np.radians(rng.uniform(14.5, 30.0, 4 * n))
    xr = rng.uniform(-0.5, 1.5, 4 * n)
    xg = xr + rng.uniform(-0.5, 1.0, 4 * n)
    har, hag = rng.uniform(0.6, 1.2, 4 * n), rng.uniform(0.6, 1.2, 4 * n)
    cr, cg = rng.uniform(0.15, 0.4, 4 * n), rng.uniform(0.15, 0.4, 4 * n)
    r_ar = m * zr / 2 + m * (xr + har)
    r_ag = m * (zr + 2) / 2 + m * (xg - hag)
    keep = np.flatnonzero((r_ar > m * zr / 2 * np.cos(a0)) & (r_ag > m * (zr + 2) / 2 * np.cos(a0)))[:n]
    f = lambda v: v[keep]
    return M.Design(z_flex=f(zr), z_circ=f(zr) + 2, module=f(m), pressure_angle=f(a0), x_flex=f(xr),
                    x_circ=f(xg), ha_flex=f(har), ha_circ=f(hag), c_flex=f(cr), c_circ=f(cg), w0=0.5 * f(m))


def _one(d, i):
    """Design i of a batch as the plain dict of tests/polygon_reference.py."""
    g = lambda name: float(np.atleast_1d(getattr(d, name))[i])
    return dict(z_flex=int(g("z_flex")), z_circ=int(g("z_circ")), module=g("module"),
                pressure_angle=g("pressure_angle"), x_flex=g("x_flex"), x_circ=g("x_circ"),
                ha_flex=g("ha_flex"), ha_circ=g("ha_circ"), c_flex=g("c_flex"), c_circ=g("c_circ"),
                w0=g("w0"), waves=2)


# ----------------------------------------------------------------------------------------- tip lands

def iso_tip_thickness(d):
    """ISO 21771 tip thickness s_a [mm] of the flexspline (external) and circular spline (internal)
    teeth: s_a = d_a (s/d + inv α − inv α_a) external, s_a = d_a (s/d − inv α + inv α_a) internal, with
    s the reference arc thickness (m (π/2 + 2ξ tan α) external; πm − m (π/2 + 2ξ_G tan α) internal: a
    positive ξ_G widens the spaces, MODEL.md §1), α_a = arccos(d_b / d_a), d_a the tip diameter (the
    internal gear's inner one)."""
    m, a = np.asarray(d.module, float), np.asarray(d.pressure_angle, float)
    out = []
    for z, x, ha, external in ((d.z_flex, d.x_flex, d.ha_flex, True), (d.z_circ, d.x_circ, d.ha_circ, False)):
        z, x, ha = (np.asarray(v, float) for v in (z, x, ha))
        dd = m * z
        d_b = dd * np.cos(a)
        s_ext = m * (math.pi / 2 + 2 * x * np.tan(a))
        if external:
            d_a = dd + 2 * m * (x + ha)
            a_a = np.arccos(d_b / d_a)
            out.append(d_a * (s_ext / dd + _inv(a) - _inv(a_a)))
        else:
            d_a = dd + 2 * m * (x - ha)
            a_a = np.arccos(d_b / d_a)
            out.append(d_a * ((math.pi * m - s_ext) / dd - _inv(a) + _inv(a_a)))
    return out


def test_tip_lands_are_iso_21771_tip_thicknesses():
    d = _random_gears(18, 400)
    flex, circ = S.tip_lands(d)
    iso_flex, iso_circ = iso_tip_thickness(d)
    assert flex.shape == circ.shape == (400,)
    assert np.max(np.abs(flex - iso_flex)) < 1e-9
    assert np.max(np.abs(circ - iso_circ)) < 1e-9
    # both signs occur (pointed teeth give s_a < 0 in both)
    assert (flex > 0).any() and (circ > 0).any()


def test_tip_lands_hand_number():
    # 200/202, m 0.2, ξ 0.3/0.7, α 20°: ISO by hand (the module docstring's numbers)
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2)
    a = math.radians(20.0)
    d_a = 40.0 + 2 * 0.2 * 1.3
    flex = d_a * ((math.pi / 2 + 0.6 * math.tan(a)) / 200 + _inv(a) - _inv(math.acos(40 * math.cos(a) / d_a)))
    d_a = 40.4 + 2 * 0.2 * (0.7 - 1.0)
    circ = d_a * ((math.pi / 2 - 1.4 * math.tan(a)) / 202 - _inv(a)
                  + _inv(math.acos(40.4 * math.cos(a) / d_a)))
    got = S.tip_lands(d)
    assert abs(got[0][0] - flex) < 1e-12 and abs(got[1][0] - circ) < 1e-12
    assert (round(flex, 6), round(circ, 6)) == (0.161755, 0.168564)


def test_tip_lands_scale_with_each_gear():
    d = _random_gears(5, 20)
    flex, circ = S.tip_lands(d)
    f2, c2 = S.tip_lands(d.with_(scale_flex=1.0012, scale_circ=0.9993))
    # to rounding of the radii (up to 500 mm): the lands are small differences of angles times them
    assert np.max(np.abs(f2 - 1.0012 * flex)) < 1e-11
    assert np.max(np.abs(c2 - 0.9993 * circ)) < 1e-11


def _polar(pts):
    return np.hypot(pts[:, 0], pts[:, 1]), np.arctan2(-pts[:, 0], pts[:, 1])


def polygon_tip_lands(des):
    """(flexspline, circular spline) tip land arcs [mm] measured on the dense outlines of
    tests/polygon_reference.py (Cartesian involutes): the angular extent of the outline's vertices that
    lie on the tip circle (tooth 0's tip; the circular spline tooth between spaces 0 and 1) × its
    radius."""
    g = P.gear(des)
    pts, _, own = P.flex_outline(des)
    r, th = _polar(pts[own])
    on = np.abs(r - g["r_ar"]) <= 1e-12 * g["r_ar"]
    flex = g["r_ar"] * (th[on].max() - th[on].min())
    cpts, _ = P.circ_outline(des, spaces=range(0, 2))
    r, th = _polar(cpts)
    on = (np.abs(r - g["r_ag"]) <= 1e-12 * g["r_ag"]) & (th > 0) & (th < g["p_g"])
    circ = g["r_ag"] * (th[on].max() - th[on].min())
    return flex, circ


def test_tip_lands_against_the_dense_polygons():
    d = _random_gears(7, 400)
    flex, circ = S.tip_lands(d)
    done, worst = 0, 0.0
    for i in range(400):
        des = _one(d, i)
        if not (flex[i] > 0 and circ[i] > 0):
            continue
        try:
            M.validate(M.take_designs(d, [i]))
        except M.InputError:
            continue
        pf, pc = polygon_tip_lands(des)
        worst = max(worst, abs(pf - flex[i]), abs(pc - circ[i]))
        done += 1
        if done == 25:
            break
    assert done == 25
    assert worst < 1e-6, worst


# ----------------------------------------------------------------------------------- root thickness

def _flank_points(r_b, beta_b, r):
    """The two flank points [mm] (x, y) of an external tooth (axis +y, base half angle β_b) at radius
    r ≥ r_b, from the parametric involute: unrolled by t = √(r²/r_b² − 1) from its base point on +y,
    P(t) = r_b (∓(sin t − t cos t), cos t + t sin t), then turned by ∓β_b (the base point to
    ±β_b off the axis, the flank running towards the axis as r grows)."""
    t = math.sqrt(max(r * r / (r_b * r_b) - 1.0, 0.0))
    u, v = r_b * (math.sin(t) - t * math.cos(t)), r_b * (math.cos(t) + t * math.sin(t))
    out = []
    for side in (1.0, -1.0):                   # right (x > 0), left
        x, y = -side * u, v                   # towards the axis from the base point
        c, s = math.cos(side * beta_b), math.sin(side * beta_b)
        out.append(np.array([x * c + y * s, -x * s + y * c]))   # turned by β_b towards x side
    return out


@pytest.mark.parametrize("z, x, a0, above", [
    (200, 0.3, 20.0, True), (100, -0.2, 25.0, True), (60, 0.9, 14.5, True),
    (24, 0.0, 20.0, False), (40, 0.2, 14.5, False), (30, -0.3, 20.0, False), (20, 0.5, 30.0, True)])
def test_root_thickness_is_the_chord_between_the_flank_feet(z, x, a0, above):
    a = math.radians(a0)
    d = M.Design(z_flex=z, z_circ=z + 2, module=0.5, pressure_angle=a, x_flex=x, x_circ=x + 0.4, w0=0.5)
    r_r, m = 0.25 * z, 0.5
    r_b, r_f = r_r * math.cos(a), r_r - m * (1.25 - x)
    assert (r_f > r_b) == above                 # both cases: the involute starts on the root circle or not
    r_lo = max(r_f, r_b)
    beta = (math.pi + 4 * x * math.tan(a)) / (2 * z) + math.tan(a) - a
    right, left = _flank_points(r_b, beta, r_lo)
    assert abs(np.hypot(*right) - r_lo) < 1e-12 and abs(np.hypot(*left) - r_lo) < 1e-12
    chord = float(np.hypot(*(right - left)))
    got = S.root_thickness_flex(d)[0]
    assert abs(got - chord) < 1e-12, (got, chord)
    assert abs(S.root_form_radius_flex(d)[0] - r_lo) < 1e-12
    # the polygon's flank foot (tests/polygon_reference.py's Cartesian involute, mirrored for the
    # other flank: the outline is symmetric about the tooth axis x = 0)
    foot = P._involute_left(r_b, beta, r_lo, r_r + m * (x + 1.0), 2)[0]
    assert abs(2 * abs(foot[0]) - got) < 1e-12
    assert abs(np.hypot(*foot) - r_lo) < 1e-12


# --------------------------------------------------------------------------------------- rim strain

def _w_terms(d):
    return [(int(d.waves), float(d.w0), 0.0)] + [(int(k), float(a), float(b)) for k, a, b in d.harmonics]


@pytest.mark.parametrize("waves, z, w0, r_m", [(2, 200, 0.2, None), (3, 150, 0.3, 28.5), (2, 80, 0.5, 19.0)])
def test_first_order_cosine_rim_strain_by_hand(waves, z, w0, r_m):
    """w = w0 cos n_wψ: κ − 1/r_m = −(w + w″)/r_m² = (n_w² − 1) w0 cos(n_wψ)/r_m², so the outer fibre's
    ε = (t/2)(κ − 1/r_m) peaks at t w0 (n_w² − 1)/(2 r_m²) on the major axis and is −that on the minor."""
    d = M.Design(z_flex=z, z_circ=z + waves, module=0.25, waves=waves, w0=w0, neutral_radius=r_m,
                 kinematics="first-order")
    rm = r_m if r_m is not None else 0.25 * z / 2
    t = 0.6
    hand = t * w0 * (waves**2 - 1) / (2 * rm**2)
    peak, emax, pmax, emin, pmin = S.rim_strain(d, t)
    assert abs(emax[0] - hand) < 1e-12 * hand and abs(emin[0] + hand) < 1e-12 * hand
    assert abs(peak[0] - hand) < 1e-12 * hand
    assert abs(pmax[0]) < 1e-9                                         # the major axis
    assert abs(math.cos(waves * pmin[0]) + 1.0) < 1e-12               # a minor axis
    assert -math.pi <= pmin[0] < math.pi


def test_first_order_curvature_change_is_w_plus_w2_by_finite_differences():
    d = M.Design(z_flex=200, z_circ=202, module=0.2, w0=0.2, kinematics="first-order", neutral_radius=19.5,
                 harmonics=((3, 0.012, -0.004), (4, -0.01, 0.0), (1, 0.003, 0.002)))
    terms = _w_terms(d)
    w = lambda p: sum(a * np.cos(k * p) + b * np.sin(k * p) for k, a, b in terms)
    psi = np.linspace(-math.pi, math.pi, 97)
    h = 3e-3        # five-point w″: truncation h⁴ k⁶ |a_k| / 90 ≈ 1e-13 mm, rounding ≈ 1e-11 mm
    w2 = (-w(psi + 2 * h) + 16 * w(psi + h) - 30 * w(psi) + 16 * w(psi - h) - w(psi - 2 * h)) / (12 * h * h)
    fd = -(w(psi) + w2) / 19.5**2
    got = S.curvature_change(d, psi)[0]
    assert np.max(np.abs(got - fd)) < 1e-9 * np.max(np.abs(fd))


def _brute_curvature(brute, r_m, psi, h=4e-3):
    """κ [1/mm] of the neutral curve at material angles ψ from the independent brute force: its points
    (ρ, φ_P = ψ + (φ_P − ψ)) at ψ − h, ψ, ψ + h, the circle through them (κ = 4·area/(abc)), and
    Richardson's extrapolation from h and 2h (the three-point curvature's error is O(h²))."""
    def points(p):
        rho_off, tilt, _ = brute.placement_terms(p)
        rho, phi = r_m + rho_off, p + tilt
        return rho * np.cos(phi), rho * np.sin(phi)

    def three(step):
        (x0, y0), (x1, y1), (x2, y2) = points(psi - step), points(psi), points(psi + step)
        a, b, c = np.hypot(x1 - x0, y1 - y0), np.hypot(x2 - x1, y2 - y1), np.hypot(x2 - x0, y2 - y0)
        return 2.0 * ((x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)) / (a * b * c)

    return (4.0 * three(h) - three(2 * h)) / 3.0


EXACT_WGS = [   # (cam, waves, w0, r_m or None, cam_offset, harmonics), module 0.2, Z_R = 200
    ("cosine", 2, 0.2, None, 0.0, ()),
    ("cosine", 3, 0.25, 19.0, 0.0, ()),
    ("cosine", 2, 0.2, None, 0.0, ((3, 0.01, 0.004), (4, -0.006, 0.002))),
    ("ellipse", 2, 0.2, None, 0.0, ()),
    ("ellipse", 2, 0.3, 19.6, 1.5, ()),
    ("ellipse", 2, 0.2, None, 0.8, ((3, 0.01, 0.004),)),
]


def _exact_design(cam, waves, w0, r_m, t, harm):
    return M.Design(z_flex=200, z_circ=200 + waves, module=0.2, waves=waves, w0=w0, neutral_radius=r_m,
                    cam=cam, cam_offset=t, harmonics=harm)


@pytest.mark.parametrize("cam, waves, w0, r_m, t, harm", EXACT_WGS)
def test_exact_curvature_change_is_the_brute_force_neutral_curves(cam, waves, w0, r_m, t, harm):
    d = _exact_design(cam, waves, w0, r_m, t, harm)
    rm = 20.0 if r_m is None else r_m
    brute = PK.Brute(dict(cam=cam, waves=waves, w0=w0, r_m=rm, cam_offset=t, harmonics=list(harm)))
    psi = np.linspace(-math.pi, math.pi, 41)[:-1] + 0.0123
    got = S.curvature_change(d, psi)[0]
    ref = _brute_curvature(brute, rm, psi) - 1.0 / rm
    err = np.max(np.abs(got - ref)) / np.max(np.abs(ref))
    assert err < 1e-7, err


@pytest.mark.parametrize("w0, r_m, t", [(0.2, None, 0.0), (0.5, 24.0, 0.0), (0.2, None, 1.2), (0.35, 19.0, 2.0)])
def test_ellipse_curvature_at_its_axis_ends(w0, r_m, t):
    """The neutral curve is the ellipse (a, b) offset by t: its radius of curvature at the end of the
    major axis is b²/a + t, at the end of the minor a²/b + t (a/b² and b/a² for t = 0); the material
    points ψ = 0 and π/2 lie there (the quarter arcs are equal by symmetry)."""
    d = M.Design(z_flex=200, z_circ=202, module=0.2, w0=w0, neutral_radius=r_m, cam="ellipse", cam_offset=t)
    rm = 20.0 if r_m is None else r_m
    kin = M.exact_kinematics(d)
    a, b = float(kin.a_c[0]), float(kin.b_c[0])
    assert abs(a - (rm + w0 - t)) < 1e-12
    brute = PK.Brute(dict(cam="ellipse", waves=2, w0=w0, r_m=rm, cam_offset=t))
    assert abs(b - brute.b) < 1e-9                       # the semi-axis from the length, two ways
    got = S.curvature_change(d, np.array([0.0, math.pi / 2, -math.pi / 2, math.pi]))[0] + 1.0 / rm
    major, minor = 1.0 / (b * b / a + t), 1.0 / (a * a / b + t)
    if t == 0.0:
        major, minor = a / b**2, b / a**2
    assert np.allclose(got, [major, minor, minor, major], rtol=1e-11, atol=0), (got, major, minor)


@pytest.mark.parametrize("kinematics, cam, harm", [
    ("first-order", "cosine", ((3, 0.012, 0.005), (4, -0.01, 0.0))),
    ("exact", "cosine", ()),
    ("exact", "cosine", ((3, 0.01, 0.004), (5, 0.003, -0.002))),
    ("exact", "ellipse", ((4, 0.008, 0.003),))])
def test_rim_strain_extremes_are_a_dense_brute_force_maximum(kinematics, cam, harm):
    d = M.Design(z_flex=200, z_circ=202, module=0.2, w0=0.2, kinematics=kinematics, cam=cam, harmonics=harm)
    t = 0.5
    peak, emax, pmax, emin, pmin = (v[0] for v in S.rim_strain(d, t))
    psi = np.linspace(-math.pi, math.pi, 1 << 17, endpoint=False)
    eps = 0.5 * t * S.curvature_change(d, psi)[0]
    # the dense maximum, then polished by golden section on the curvature itself
    from scipy.optimize import minimize_scalar
    step = psi[1] - psi[0]
    out = {}
    for sign in (1.0, -1.0):
        j = int(np.argmax(sign * eps))
        f = lambda p: -sign * 0.5 * t * S.curvature_change(d, np.array([p]))[0, 0]
        r = minimize_scalar(f, bounds=(psi[j] - step, psi[j] + step), method="bounded",
                            options={"xatol": 1e-10})
        out[sign] = (-sign * r.fun, r.x)
    (bmax, bpmax), (bmin, bpmin) = out[1.0], out[-1.0]
    scale = max(abs(bmax), abs(bmin))
    assert abs(emax - bmax) < 1e-9 * scale and abs(emin - bmin) < 1e-9 * scale
    assert abs(peak - max(abs(bmax), abs(bmin))) < 1e-9 * scale
    # where: to the sampling step, modulo the shape's rotational symmetry (2π/gcd of its orders; the
    # extremes repeat there, and either copy may be the sampled best)
    sym = 2 * math.pi / math.gcd(2, *[k for k, _, _ in harm])
    wrap = lambda x: abs(math.remainder(x, sym))
    assert wrap(pmax - bpmax) < 2e-4 and wrap(pmin - bpmin) < 2e-4
    assert -math.pi <= pmax < math.pi and -math.pi <= pmin < math.pi
    # the reported ψ carry the reported values
    at = 0.5 * t * S.curvature_change(d, np.array([pmax, pmin]))[0]
    assert abs(at[0] - emax) < 1e-9 * scale and abs(at[1] - emin) < 1e-9 * scale


def test_rim_strain_inputs_and_stress():
    d = M.Design(z_flex=200, z_circ=202, module=0.2, w0=0.2, kinematics="first-order")
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(M.InputError) as e:
            S.rim_strain(d, bad)
        assert e.value.param == "rim_thickness"
    res = R.evaluate(d, R.Options(psi_samples=181))
    st = S.metrics(d, res, rim_thickness=0.6, youngs_modulus_gpa=206.0)
    hand = 0.6 * 0.2 * 3 / (2 * 20.0**2)                       # 4.5e-4
    assert abs(st["rim_strain"][0] - hand) < 1e-15
    assert abs(st["rim_stress"][0] - 206e3 * hand) < 1e-9      # 92.7 MPa
    assert abs(st["rim_stress"][0] - 92.7) < 1e-9
    with pytest.raises(M.InputError) as e:
        S.metrics(d, res, youngs_modulus_gpa=206.0)
    assert e.value.param == "youngs_modulus_gpa"
    with pytest.raises(M.InputError) as e:
        S.metrics(d, res, rim_thickness=0.6, youngs_modulus_gpa=-3.0)
    assert e.value.param == "youngs_modulus_gpa"
    assert "rim_strain" not in S.metrics(d, res)


# ------------------------------------------------------------------------------------------ backlash

def test_backlash_arcmin_identity_and_hand_numbers():
    d = M.Design(z_flex=200, z_circ=202, module=0.2, w0=0.2)
    # r_bR = 20 cos 20° = 18.79385241571817 mm; 0.01 mm / r_bR = 5.32088886237956e-4 rad;
    # × 3437.7467707849 arcmin/rad = 1.829186850435 arcmin
    assert abs(S.backlash_arcmin(d, 0.01)[()] - 1.829186850435) < 1e-11
    b = np.array([0.0, 0.003, -0.002, 0.05])
    dd = M.Design(z_flex=np.array([200, 100, 160, 320]), z_circ=np.array([202, 102, 162, 322]),
                  module=np.array([0.2, 0.5, 0.25, 0.1]), pressure_angle=np.radians([20, 25, 30, 14.5]), w0=0.2)
    r_b = dd.module * dd.z_flex / 2 * np.cos(dd.pressure_angle)
    assert np.allclose(S.backlash_arcmin(dd, b), b / r_b * ARCMIN_PER_RAD, rtol=1e-14, atol=0)
    assert np.allclose(S.backlash_arcmin(dd, b), np.degrees(b / r_b) * 60, rtol=1e-14, atol=0)


def test_backlash_arcmin_of_the_hand_pairs():
    """At w0 = m the flank backlash is 2m(ξ_G − ξ_R) sin α0 (tests/polygon_reference.hand_pairs), in
    arcmin 2m(ξ_G − ξ_R) sin α0 / (r_R cos α0) · 10800/π."""
    pairs = P.hand_pairs()
    d = M.stack_designs([M.Design(z_flex=des["z_flex"], z_circ=des["z_circ"], module=des["module"],
                                  pressure_angle=des["pressure_angle"], x_flex=des["x_flex"],
                                  x_circ=des["x_circ"], w0=des["w0"]) for des, _ in pairs])
    st = S.metrics(d, R.evaluate(d, R.Options(psi_samples=181)))
    for i, (des, hand) in enumerate(pairs):
        arcmin = hand / (des["module"] * des["z_flex"] / 2 * math.cos(des["pressure_angle"])) * ARCMIN_PER_RAD
        assert abs(st["backlash_arcmin"][i] - arcmin) < 1e-6 * max(1.0, abs(arcmin)), (des, arcmin)


# ------------------------------------------------------------------------------------- engaged near min

NEAR_DESIGNS = [
    M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2),          # gap ≈ 6 µm
    M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.0, x_circ=0.0, w0=0.2),          # interferes
    M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.5, w0=0.2),          # interferes
    M.Design(z_flex=100, z_circ=102, module=0.5, x_flex=0.5, x_circ=1.0, w0=0.45,
             harmonics=((2, 0.0, 0.01),)),                                                 # no mirror
    M.Design(z_flex=100, z_circ=102, module=0.5, x_flex=0.2, x_circ=0.4, w0=0.45,
             harmonics=((2, 0.0, 0.01),)),                                                 # no mirror, interferes
    M.Design(z_flex=160, z_circ=162, module=0.25, x_flex=0.4, x_circ=0.8, w0=0.25, kinematics="first-order"),
]
NEAR_THRESHOLDS = (0.002, 0.005, 0.02)
DENSE = 20


def exact_measures_and_bounds(d, levels, samples):
    """For each level: the measure [rad] of {ψ ∈ [−P/2, P/2] : gap(ψ) < level} from the gap
    (kernels.reference.curves) on DENSE× the sweep's samples, each crossing of the level then located
    by bisection to 1e-15 rad (so no interpolation enters); a bound [rad] on the error of the sweep's
    linear interpolation: at a crossing in a sweep interval of length h the interpolant is within
    h²·M₂/8 of the gap (M₂ = max |gap″| over the interval, from the dense second differences: a kink
    counts as its slope jump over the dense step, an over-estimate), so its crossing moves by at most
    that over its slope |Δgap|/h; the number of crossings and how many of them the sweep sees (it must
    see all: the bound assumes no dip falls between two samples). Returns a list of those 4-tuples."""
    period = M.cycle_period(d)
    coarse = sweep_grid(period, samples)
    psi = sweep_grid(period, DENSE * (samples - 1) + 1)
    gap = lambda p: R.curves(d, p)["gap"][0]
    g = gap(psi)
    g2 = np.abs(np.diff(g, 2)) / (psi[1] - psi[0]) ** 2
    h = coarse[1] - coarse[0]
    out = []
    for level in levels:
        v = g - level
        cross = np.flatnonzero(np.sign(v[1:]) != np.sign(v[:-1]))
        lo, hi, flo = psi[cross].copy(), psi[cross + 1].copy(), v[cross]
        for _ in range(40):                                  # 1e-4 rad / 2⁴⁰ ≈ 1e-16 rad
            mid = 0.5 * (lo + hi)
            fm = gap(mid) - level
            same = np.sign(fm) == np.sign(flo)
            lo, hi, flo = np.where(same, mid, lo), np.where(same, hi, mid), np.where(same, fm, flo)
        roots = 0.5 * (lo + hi)
        edges = np.concatenate([[psi[0]], roots, [psi[-1]]])
        lengths = np.diff(edges)
        measure = float(lengths[0 if v[0] < 0 else 1::2].sum())
        vc = v[::DENSE]
        bound = 0.0
        for rt in roots:
            j = min(int((rt - coarse[0]) // h), samples - 2)
            m2 = g2[max(DENSE * j - 1, 0):DENSE * (j + 1)].max()
            bound += h * h * m2 / (8 * abs(vc[j + 1] - vc[j]) / h)
        seen = int(np.count_nonzero(np.sign(vc[1:]) != np.sign(vc[:-1])))
        out.append((measure, bound, roots.size, seen))
    return out


@pytest.fixture(scope="module")
def numpy_near():
    """(design, evaluate result, engaged_near_min) on the numpy backend for NEAR_DESIGNS."""
    be = get_backend("numpy")
    out = []
    for d in NEAR_DESIGNS:
        res = be.evaluate(d, R.Options(engaged_thresholds=NEAR_THRESHOLDS))
        out.append((d, res, S.engaged_near_min(be, d, res["min_gap"], NEAR_THRESHOLDS)))
    return out


def test_engaged_near_min_against_the_exact_measure(numpy_near):
    worst = 0.0
    for d, res, near in numpy_near:
        assert near.shape == (1, len(NEAR_THRESHOLDS))
        floor = max(float(res["min_gap"][0]), 0.0)
        period = M.cycle_period(d)
        exact = exact_measures_and_bounds(d, [floor + e for e in NEAR_THRESHOLDS], 721)
        for j, (e, (measure, bound, n_roots, seen)) in enumerate(zip(NEAR_THRESHOLDS, exact)):
            assert seen == n_roots                        # the sweep sees every crossing
            teeth = d.z_flex / period * measure
            tol = d.z_flex / period * bound + 1e-9
            assert abs(near[0, j] - teeth) <= tol, (d, e, near[0, j], teeth, tol)
            worst = max(worst, abs(near[0, j] - teeth))
    assert worst > 0                                      # the comparison is not vacuous


def test_engaged_near_min_is_engaged_teeth_where_the_bodies_touch(numpy_near):
    touching = 0
    for d, res, near in numpy_near:
        if res["min_gap"][0] <= 0:
            touching += 1
            assert np.allclose(near[0], res["engaged_teeth"][0], rtol=1e-12, atol=1e-12), (d, near, res)
        else:
            # the threshold is raised by the design's own minimum: never fewer, and some teeth always
            assert np.all(near[0] >= res["engaged_teeth"][0] - 1e-12) and np.all(near[0] > 0)
    assert touching >= 3


def test_engaged_near_min_is_monotone_in_the_threshold_and_blockwise(numpy_near):
    be = get_backend("numpy")
    batch = M.stack_designs([d for d, _, _ in numpy_near[:3]])
    mins = np.array([res["min_gap"][0] for _, res, _ in numpy_near[:3]])
    whole = S.engaged_near_min(be, batch, mins, NEAR_THRESHOLDS)
    blocks = S.engaged_near_min(be, batch, mins, NEAR_THRESHOLDS, block=2)
    assert np.array_equal(whole, blocks)
    for i, (_, _, near) in enumerate(numpy_near[:3]):
        assert np.allclose(whole[i], near[0], rtol=1e-13, atol=1e-13)
    assert np.all(np.diff(whole, axis=1) >= 0)


@pytest.mark.parametrize("spec", ["opencl", "warp:cpu"])
def test_engaged_near_min_on_other_backends(numpy_near, spec):
    try:
        be = get_backend(spec, "float64")
    except BackendError:
        pytest.skip(f"{spec} float64 not available here")
    for d, res, near in numpy_near:
        got = S.engaged_near_min(be, d, res["min_gap"], NEAR_THRESHOLDS)
        assert np.allclose(got, near, rtol=0, atol=1e-9), (spec, d, got, near)
