"""Exact inextensible kinematics (kernels.kinematics, MODEL.md §2.1): the Fourier series against the
direct Newton evaluator, against an independent brute force (tests/polygon_kinematics.py), and against
identities and hand derivations (inextensibility, the first-order theory at ψ = 0 and as w0 → 0, the
pole condition, the cosine cam's constant)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from kernels import kinematics as K
from kernels import model as M
from kernels import reference as R

import polygon_kinematics as P

TWO_PI = 2.0 * math.pi


def harm(terms):
    """[(k, a, b)] → the (orders, a, b) of kinematics.solve."""
    if not terms:
        return None
    return (np.array([k for k, _, _ in terms]), np.array([a for _, a, _ in terms]),
            np.array([b for _, _, b in terms]))


def solve_des(des):
    return K.solve(des["cam"], des["waves"], des["w0"], des["r_m"], harm(des.get("harmonics")),
                   des.get("cam_offset", 0.0))


def worst(kin, a, b):
    """max |ΔR| and r_m max |ΔT|, r_m max |ΔN| [mm] between two (R, T, N) triples."""
    rm = kin.r_m[:, None]
    return (float(np.max(np.abs(a[0] - b[0]))), float(np.max(rm * np.abs(a[1] - b[1]))),
            float(np.max(rm * np.abs(a[2] - b[2]))))


# --------------------------------------------------------------------------- series vs Newton

SHAPES = {
    "cosine 2": dict(cam="cosine", waves=2),
    "cosine 3": dict(cam="cosine", waves=3),
    "ellipse": dict(cam="ellipse", waves=2),
    "ellipse offset": dict(cam="ellipse", waves=2, offset=0.06),
    "cosine 2 harmonics": dict(cam="cosine", waves=2, harm=[(4, 0.03, 0.0), (6, -0.01, 0.0)]),
    "cosine 3 sine terms": dict(cam="cosine", waves=3, harm=[(1, 0.0, 0.02), (2, 0.01, -0.01), (6, 0.0, 0.005)]),
    "ellipse offset harmonics": dict(cam="ellipse", waves=2, offset=0.04,
                                     harm=[(1, 0.01, -0.02), (3, 0.0, 0.01), (4, 0.02, 0.0)]),
}


@pytest.mark.parametrize("name", list(SHAPES))
def test_series_reproduce_the_direct_evaluation(name):
    """One batch over w0/r_m = 0.001 … 0.1 (harmonic amplitudes and cam offset scale with w0, the offset
    as a fraction of r_m): the series within 1e-9 mm of Newton on the arc length, over dense ψ."""
    s = SHAPES[name]
    r_m = np.array([20.0, 20.0, 20.0, 12.5])
    eps = np.array([0.001, 0.01, 0.1, 0.05])
    w0 = eps * r_m
    h = None
    if "harm" in s:
        h = (np.array([k for k, _, _ in s["harm"]]), np.array([a for _, a, _ in s["harm"]])[None, :] * w0[:, None],
             np.array([b for _, _, b in s["harm"]])[None, :] * w0[:, None])
    kin = K.solve(s["cam"], s["waves"], w0, r_m, h, s.get("offset", 0.0) * r_m)
    psi = np.linspace(-math.pi, math.pi, 157)[None, :] + 0.0123
    err = worst(kin, K.placement_terms(kin, psi), K.exact_point(kin, psi))
    assert max(err) <= 1e-9, err
    assert np.all(np.abs(kin.length_error) <= 1e-13)
    if "sine" not in name and "offset harmonics" not in name:      # mirror-symmetric: R even, T, N odd
        assert not kin.r_sin.any() and not kin.t_cos.any() and not kin.n_cos.any()


# --------------------------------------------------------------------------- series vs brute force

BRUTE = [
    dict(cam="cosine", waves=2, w0=0.2, r_m=20.0),
    dict(cam="cosine", waves=3, w0=1.0, r_m=20.0),
    dict(cam="ellipse", waves=2, w0=0.2, r_m=20.0),
    dict(cam="ellipse", waves=2, w0=1.5, r_m=20.0, cam_offset=1.2),
    dict(cam="cosine", waves=2, w0=0.5, r_m=20.0, harmonics=[(2, 0.0, 0.02), (3, 0.01, 0.01), (1, 0.0, 0.01)]),
    dict(cam="ellipse", waves=2, w0=0.5, r_m=20.0, cam_offset=0.8, harmonics=[(4, 0.02, 0.0), (1, 0.005, -0.01)]),
]


@pytest.mark.parametrize("k", range(len(BRUTE)))
def test_series_match_the_brute_force(k):
    """Placement within 1e-6 mm (ρ, and r_m × the angles) of dense sampling + quadrature; the length
    constants (c, b_c, δ) within 1e-9 mm."""
    des = BRUTE[k]
    kin = solve_des(des)
    b = P.Brute(des)
    psi = np.linspace(-math.pi, math.pi, 181) + 0.01
    err = worst(kin, [x[0] for x in K.placement_terms(kin, psi[None, :])], b.placement_terms(psi))
    assert max(err) <= 1e-6, err
    for mine, theirs in ((kin.c[0], b.c), (kin.b_c[0], b.b), (kin.delta[0], b.delta)):
        assert (math.isnan(mine) and math.isnan(theirs)) or abs(mine - theirs) <= 1e-9


def test_design_with_its_own_neutral_radius_matches_the_brute_force():
    """model.exact_kinematics: the cam's w0 term of model.wave_harmonics kept apart from the extra harmonics,
    r_m ≠ r_R from the design, every length times scale_flex."""
    s = 1.0005
    d = M.Design(z_flex=200, z_circ=202, module=0.2, w0=0.25, neutral_radius=19.6, scale_flex=s,
                 harmonics=((4, 0.01, 0.0), (2, 0.0, 0.004)))
    kin = M.exact_kinematics(d)
    assert kin.r_m[0] == pytest.approx(19.6 * s, abs=1e-15) and kin.w0[0] == pytest.approx(0.25 * s, abs=1e-15)
    b = P.Brute(dict(cam="cosine", waves=2, w0=0.25 * s, r_m=19.6 * s,
                     harmonics=[(4, 0.01 * s, 0.0), (2, 0.0, 0.004 * s)]))
    psi = np.linspace(-math.pi, math.pi, 91)
    err = worst(kin, [x[0] for x in K.placement_terms(kin, psi[None, :])], b.placement_terms(psi))
    assert max(err) <= 1e-6, err


# --------------------------------------------------------------------------- identities

def series_derivative(kin, coef_cos, coef_sin, psi):
    o = kin.orders[None, :, None]
    return np.sum(o * (coef_sin[:, :, None] * np.cos(o * psi) - coef_cos[:, :, None] * np.sin(o * psi)), axis=1)


@pytest.mark.parametrize("des", [BRUTE[0], BRUTE[1], BRUTE[3], BRUTE[5]])
def test_the_rim_does_not_stretch_and_the_normal_is_normal(des):
    """The neutral curve X(ψ) = ρ(ψ) e(φ_P(ψ)) from the series: |dX/dψ| = r_m at every ψ (arc length
    r_m ψ), so its length is 2π r_m (to 1e-10 relative), and the tangent is φ_N + π/2."""
    kin = solve_des(des)
    psi = np.linspace(-math.pi, math.pi, 2048, endpoint=False)[None, :]
    r, t, n = K.placement_terms(kin, psi)
    dr = series_derivative(kin, kin.r_cos, kin.r_sin, psi)
    dt = series_derivative(kin, kin.t_cos, kin.t_sin, psi)
    rho = kin.r_m[:, None] + r
    speed = np.hypot(dr, rho * (1.0 + dt))        # X′ = ρ′ e_r + ρ φ_P′ e_φ, φ_P′ = 1 + T′
    assert np.max(np.abs(speed / kin.r_m[:, None] - 1.0)) <= 1e-12
    length = speed.mean(axis=1) * TWO_PI           # periodic trapezoid
    assert np.all(np.abs(length / (TWO_PI * kin.r_m) - 1.0) <= 1e-10)
    tangent = (psi + t) + np.arctan2(rho * (1.0 + dt), dr)     # polar angle + direction from e_r
    assert np.max(np.abs(np.angle(np.exp(1j * (tangent - (psi + n) - math.pi / 2))))) * kin.r_m[0] <= 1e-10


@pytest.mark.parametrize("cam,offset", [("cosine", 0.0), ("ellipse", 0.0), ("ellipse", 1.5)])
def test_both_models_place_the_tooth_alike_at_the_major_axis(cam, offset):
    """ψ = 0 on a mirror-symmetric nominal cam: |C(0)| = r_m + w0, θ = ψ_t = 0 in both models."""
    w0 = np.array([0.05, 0.2, 1.0])
    kin = K.solve(cam, 2, w0, 20.0, cam_offset=offset)
    r, t, n = (x[:, 0] for x in K.placement_terms(kin, np.zeros((1, 1))))
    pl = R.tooth_placement(np.zeros((3, 1)), [(2, w0[:, None], 0.0)], 20.0, 200.0, 202.0)
    assert np.allclose(r, pl.rho_off[:, 0], rtol=0, atol=1e-12)
    assert np.all(t == 0) and np.all(n == 0) and np.all(pl.th == 0) and np.all(pl.psi_t == 0)


def test_harmonics_move_the_major_axis_point_by_the_length_shift():
    """With cosine harmonics the major-axis radius is r_m + w0 + Σ a_k + δ: the first-order model's
    w(0) = w0 + Σ a_k plus the length-restoring shift δ (second order, here a fraction of a µm)."""
    kin = K.solve("cosine", 2, 0.2, 20.0, harm([(4, 0.01, 0.0), (3, -0.004, 0.0)]))
    r = K.placement_terms(kin, np.zeros((1, 1)))[0][0, 0]
    assert r == pytest.approx(0.2 + 0.01 - 0.004 + kin.delta[0], abs=1e-12)
    assert 0 < abs(kin.delta[0]) < 1e-3


def tooth_origin(kin, psi, z_r, z_g):
    """O(ψ) in the circular spline frame (MODEL.md §2: (−ρ sin θ, ρ cos θ), θ = Φ + T)."""
    r, t, _ = K.placement_terms(kin, psi)
    th = psi * (z_g - z_r) / z_g + t
    rho = kin.r_m[:, None] + r
    return -rho * np.sin(th), rho * np.cos(th)


@pytest.mark.parametrize("cam,offset,z_r,waves", [("cosine", 0.0, 200, 2), ("cosine", 0.0, 40, 2),
                                                  ("cosine", 0.0, 90, 3), ("ellipse", 0.0, 200, 2),
                                                  ("ellipse", 2.0, 40, 2)])
def test_pole_condition(cam, offset, z_r, waves):
    """Velocity of the tooth origin at ψ = 0 (circular spline frame, Φ included). By symmetry ρ′(0) = 0
    and at the major axis the tangent is perpendicular to the radius, so dφ_P/ds = 1/ρ(0) and
    dθ/dψ = Φ′ + r_m/(r_m + w0) − 1: dO/dψ = ((n_w/Z_G)(r_m + w0) − w0) e_θ, zero exactly at the pole
    w0 = r_m (Z_G − Z_R)/Z_R, where the tooth is stationary. Finite differences of the placement."""
    r_m = 20.0
    z_g = z_r + waves
    pole = r_m * (z_g - z_r) / z_r
    w0 = pole * np.array([1.0, 0.9, 1.1, 0.5])
    kin = K.solve(cam, waves, w0, r_m, cam_offset=offset)
    h = 1e-5
    xp, yp = tooth_origin(kin, np.full((1, 1), h), z_r, z_g)
    xm, ym = tooth_origin(kin, np.full((1, 1), -h), z_r, z_g)
    vx, vy = ((xp - xm) / (2 * h))[:, 0], ((yp - ym) / (2 * h))[:, 0]
    expect = waves / z_g * (r_m + w0) - w0
    assert np.all(np.abs(vy) <= 1e-8)                       # no radial component (e_θ = (−1, 0) at θ = 0)
    assert np.allclose(-vx, expect, rtol=0, atol=1e-8)
    assert abs(vx[0]) <= 1e-8 and np.all(np.abs(vx[1:]) > 1e-3)


@pytest.mark.parametrize("cam", ["cosine", "ellipse"])
def test_first_order_kinematics_is_the_first_order_of_the_exact(cam):
    """max over the cycle of |Δρ|, r_m |Δθ| and r_m |Δψ_t| between first-order (reference.tooth_placement)
    and exact kinematics falls as w0² (fitted exponent 2 ± 0.1 over w0 = 0.4 … 0.05 mm, r_m = 20)."""
    w0 = np.array([0.4, 0.2, 0.1, 0.05])
    r_m, z_r, z_g = 20.0, 200.0, 202.0
    kin = K.solve(cam, 2, w0, r_m)
    psi = np.linspace(-math.pi / 2, math.pi / 2, 1441)[None, :]
    r, t, n = K.placement_terms(kin, psi)
    pl = R.tooth_placement(psi, [(2, w0[:, None], 0.0)], r_m, z_r, z_g)
    phi = psi * (z_g - z_r) / z_g
    for d in (pl.rho_off - r, r_m * (pl.th - phi - t), r_m * (pl.psi_t - phi - n)):
        slope = np.polyfit(np.log(w0), np.log(np.max(np.abs(d), axis=1)), 1)[0]
        assert abs(slope - 2.0) <= 0.1, slope


@pytest.mark.parametrize("waves", [2, 3])
def test_cosine_cam_constant(waves):
    """c of ρ = r_m + c + a cos(nφ), a + c = w0, from the length: ∮√(ρ² + ρ′²) dφ / 2π = R0 + n²a²/(4R0)
    + n²a⁴/(16R0³) − 3n⁴a⁴/(64R0³) + O(a⁶), R0 = r_m + c, gives with ε = w0/r_m
    c r_m / w0² = γ2 + γ3 ε + γ4 ε² + O(ε³), γ2 = −n²/4, γ3 = −n⁴/8,
    γ4 = −(n²/4)(−2γ3 + γ2² − γ2) − n²/16 + 3n⁴/64 (−11/2 for two waves): c ≈ −w0²/r_m."""
    n = waves
    g2, g3 = -n**2 / 4, -n**4 / 8
    g4 = -(n**2 / 4) * (-2 * g3 + g2**2 - g2) - n**2 / 16 + 3 * n**4 / 64
    if n == 2:
        assert g4 == -5.5
    eps = np.array([3e-3, 1e-2, 3e-2])
    r_m = 20.0
    kin = K.solve("cosine", n, eps * r_m, r_m)
    k = kin.c * r_m / (eps * r_m) ** 2
    bound = 30.0 if n == 2 else 500.0                        # |γ5| measured: about 17 and 400
    assert np.all(np.abs(k - (g2 + g3 * eps + g4 * eps**2)) <= bound * eps**3)
    assert K.solve("cosine", 2, 0.2, 20.0).c[0] == pytest.approx(-0.002041, abs=1e-6)    # MODEL.md: ≈ −2 µm


def test_batch_members_and_take_equal_single_solves():
    """A batch (one set of series orders) gives each member what it gets alone; take() picks members."""
    w0 = np.array([0.02, 0.3, 1.2])
    a = np.array([[0.0, 0.001], [0.01, 0.0], [0.02, -0.03]])
    b = np.array([[0.0, 0.0], [0.0, 0.005], [0.01, 0.0]])
    orders = np.array([1, 4])
    kin = K.solve("ellipse", 2, w0, 20.0, (orders, a, b), cam_offset=0.5)
    psi = np.linspace(-3.0, 3.0, 61)[None, :]
    whole = K.placement_terms(kin, psi)
    for i in range(3):
        one = K.solve("ellipse", 2, w0[i], 20.0, (orders, a[i], b[i]), cam_offset=0.5)
        sub = kin.take([i])
        assert max(worst(one, K.placement_terms(one, psi), [x[i:i + 1] for x in whole])) <= 2e-12
        assert max(worst(sub, K.placement_terms(sub, psi), [x[i:i + 1] for x in whole])) == 0.0


# --------------------------------------------------------------------------- errors

@pytest.mark.parametrize("kw,param", [
    (dict(cam="square"), "cam"),
    (dict(cam="ellipse", waves=3), "cam"),
    (dict(waves=0), "waves"),
    (dict(cam_offset=0.5), "cam_offset"),                            # on a cosine cam
    (dict(cam="ellipse", cam_offset=-0.1), "cam_offset"),
    (dict(cam="ellipse", cam_offset=20.0), "cam_offset"),            # no cam left
    (dict(cam="ellipse", w0=12.0), "w0"),                            # 4 a_c > 2π r_m: no b_c
    (dict(cam="ellipse", w0=10.0, cam_offset=4.0), "cam_offset"),
    (dict(w0=-0.1), "w0"),
    (dict(w0=20.0), "w0"),                                           # cosine cam through the centre
    (dict(w0=float("nan")), "w0"),
    (dict(r_m=0.0), "neutral_radius"),
    (dict(harmonics=(np.array([0]), np.array([0.1]), np.array([0.0]))), "harmonics"),
    (dict(harmonics=(np.array([3]), np.array([15.0]), np.array([0.0]))), "harmonics"),   # ρ < 0 needed
    (dict(harmonics=(np.array([3, 4]), np.array([0.1]), np.array([0.0]))), "harmonics"),
])
def test_errors_name_the_parameter(kw, param):
    args = dict(cam="cosine", waves=2, w0=0.2, r_m=20.0)
    args.update(kw)
    with pytest.raises(ValueError) as e:
        K.solve(**args)
    assert isinstance(e.value, M.InputError) and e.value.param == param, str(e.value)


@pytest.mark.parametrize("cam", ["cosine", "ellipse"])
def test_a_wave_generator_series_do_not_depend_on_its_batch(cam):
    """Each wave generator is solved on its own grid with its own truncation (zeros beyond its last
    term): alone or in a batch of very different ones, its coefficients and constants are the same
    bit for bit, so a design's result does not depend on the block of designs it is evaluated in."""
    rng = np.random.default_rng(5)
    w0 = np.array([0.05, 0.2, 0.8, 1.9])
    r_m = np.full(4, 20.0)
    harm = (np.array([1, 3, 4]), rng.normal(0, 0.003, (4, 3)), rng.normal(0, 0.003, (4, 3)))
    batch = K.solve(cam, 2, w0, r_m, harm)
    for i in range(4):
        one = K.solve(cam, 2, w0[i:i + 1], r_m[i:i + 1], (harm[0], harm[1][i:i + 1], harm[2][i:i + 1]))
        t = one.r_cos.shape[1]
        assert t < batch.r_cos.shape[1] or i == 3
        for f in ("r_cos", "r_sin", "t_cos", "t_sin", "n_cos", "n_sin"):
            assert np.array_equal(getattr(batch, f)[i, :t], getattr(one, f)[0]), f
            assert not np.any(getattr(batch, f)[i, t:]), f
        for f in ("c", "b_c", "delta"):
            assert np.array_equal(getattr(batch, f)[i], getattr(one, f)[0], equal_nan=True), f
