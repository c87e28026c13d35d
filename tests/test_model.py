"""Input rules, warnings and gear geometry of kernels.model (MODEL.md §1).

Every rule is tested at its boundary where practical: the boundary value is found independently of
the product (by hand derivation, written in a comment, or by bisection on a half-angle written again
here with ``math``), then a value just inside must pass ``validate`` and one just outside must raise
``InputError`` naming the right parameter. Where two rules share a parameter the test also checks a
word of the rule text, so that it is the intended rule that fires.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from kernels.model import Design, InputError, geometry, half_angle, inv_arccos, validate

A20 = math.radians(20.0)
# the article's design with the corrected tooth counts (MODEL.md §3): r_R = 20 mm, r_G = 20.2 mm
BASE = Design(z_flex=200, z_circ=202, module=0.2, pressure_angle=A20, x_flex=0.0, x_circ=0.5, w0=0.2)
# a small gear, Z_R = 20 (the least allowed), m = 1: r_R = 10 mm, r_G = 11 mm, w0 < 1 mm
B20 = Design(z_flex=20, z_circ=22, module=1.0, pressure_angle=A20, x_flex=0.0, x_circ=0.5, w0=0.5)

EPS = 1e-6   # distance of the "just inside" / "just outside" values from a rule's boundary


# --------------------------------------------------------------------------- helpers

def passes(d: Design) -> list:
    """validate(d) must not raise; returns its warnings."""
    w = validate(d)
    assert isinstance(w, list)
    return w


def refused(d: Design, param: str, word: str | None = None) -> InputError:
    with pytest.raises(InputError) as ei:
        validate(d)
    assert ei.value.param == param, f"expected {param}, got {ei.value.param}: {ei.value.rule}"
    if word is not None:
        assert word in ei.value.rule, ei.value.rule
    return ei.value


def inv_deg(alpha: float) -> float:
    return math.tan(alpha) - alpha


def tau(r: float, r_b: float, beta_b: float) -> float:
    """Half angle of an involute tooth (or space) at radius r ≥ r_b, written again from MODEL.md §1:
    β_b − inv(φ) with cos φ = r_b / r."""
    phi = math.acos(r_b / r)
    return beta_b - (math.tan(phi) - phi)


def hand_gears(z_r, z_g, m, a0, xr, xg, ha_r=1.0, ha_g=1.0, c_r=0.25, c_g=0.25):
    """Radii and base half angles of MODEL.md §1's table, by hand (floats only)."""
    r_r, r_g = m * z_r / 2, m * z_g / 2
    return dict(
        r_r=r_r, r_br=r_r * math.cos(a0), r_ar=r_r + m * (xr + ha_r), r_fr=r_r - m * (ha_r + c_r - xr),
        beta_br=(math.pi + 4 * xr * math.tan(a0)) / (2 * z_r) + inv_deg(a0),
        r_g=r_g, r_bg=r_g * math.cos(a0), r_ag=r_g + m * (xg - ha_g), r_fg=r_g + m * (xg + ha_g + c_g),
        beta_bg=(math.pi + 4 * xg * math.tan(a0)) / (2 * z_g) + inv_deg(a0))


def hand(d: Design) -> dict:
    return hand_gears(d.z_flex, d.z_circ, d.module, d.pressure_angle, d.x_flex, d.x_circ,
                      d.ha_flex, d.ha_circ, d.c_flex, d.c_circ)


def bisect(f, lo, hi, iters=200):
    """Root of f in [lo, hi] (f(lo), f(hi) of opposite signs)."""
    flo = f(lo)
    assert (flo > 0) != (f(hi) > 0)
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if (f(mid) > 0) == (flo > 0):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# --------------------------------------------------------------------------- valid bases

def test_base_designs_are_valid_without_warnings():
    assert passes(BASE) == []
    assert passes(B20) == []


# --------------------------------------------------------------------------- simple range rules

def test_module_must_be_positive():
    refused(BASE.with_(module=0.0), "module")
    refused(BASE.with_(module=-0.2), "module")
    # just inside: a tiny module (w0 scaled with it so that w0 < 0.1 r_R still holds)
    passes(BASE.with_(module=1e-3, w0=1e-3))


def test_pressure_angle_strictly_between_0_and_45_degrees():
    refused(BASE.with_(pressure_angle=0.0), "pressure_angle")
    refused(BASE.with_(pressure_angle=-A20), "pressure_angle")
    refused(BASE.with_(pressure_angle=math.radians(45.0)), "pressure_angle")
    refused(BASE.with_(pressure_angle=math.radians(50.0)), "pressure_angle")
    # Just below 45°: the standard teeth would be pointed there (flexspline: to first order τ(r_aR) ≈
    # (π − 4 h_a* tan α0)/(2Z), > 0 only for h_a* < π/4), so shallow teeth are used; for the same
    # reason the circular spline space needs h_a* + c* < π/4 and the flexspline h_a* + c* < π/4.
    shallow = BASE.with_(ha_flex=0.5, c_flex=0.2, ha_circ=0.5, c_circ=0.2, x_circ=-0.7)
    passes(shallow.with_(pressure_angle=float(np.nextafter(math.radians(45.0), 0.0))))
    refused(shallow.with_(pressure_angle=math.radians(45.0)), "pressure_angle")
    # Just above 0: the base circle almost reaches the reference circle, so the circular spline tip
    # (r_G + m(ξ_G − 1)) needs ξ_G ≳ 1 to stay outside it (r_aG > r_bG).
    passes(BASE.with_(pressure_angle=1e-3, x_circ=1.0))
    refused(BASE.with_(pressure_angle=1e-3, x_circ=0.5), "x_circ", "base circle")


def test_z_flex_whole_and_at_least_20():
    passes(B20)                                                  # 20 is allowed
    refused(B20.with_(z_flex=19, z_circ=21), "z_flex")           # 19 is not
    refused(BASE.with_(z_flex=200.5, z_circ=202.5), "z_flex")    # not a whole number


def test_z_circ_must_be_z_flex_plus_waves():
    # the article's pair (the flexspline with MORE teeth) is refused, naming z_circ
    refused(BASE.with_(z_circ=198), "z_circ")
    for zg in (200, 201, 203, 204):
        refused(BASE.with_(z_circ=zg), "z_circ")
    refused(BASE.with_(z_circ=202.5), "z_circ")                  # not whole
    passes(BASE.with_(waves=3, z_circ=203))                      # Z_G − Z_R = n_w for 3 waves
    refused(BASE.with_(waves=3, z_circ=202), "z_circ")
    passes(BASE.with_(waves=1, z_circ=201))


def test_waves_whole_and_at_least_1():
    passes(BASE.with_(waves=1, z_circ=201))
    refused(BASE.with_(waves=0, z_circ=200), "waves")
    refused(BASE.with_(waves=-2, z_circ=198), "waves")
    refused(BASE.with_(waves=2.5), "waves")


@pytest.mark.parametrize("name", ["ha_flex", "ha_circ"])
def test_addendum_coefficients_positive(name):
    refused(BASE.with_(**{name: 0.0}), name)
    refused(BASE.with_(**{name: -0.5}), name)
    passes(BASE.with_(**{name: 1e-3}))


@pytest.mark.parametrize("name", ["c_flex", "c_circ"])
def test_tip_clearance_coefficients_non_negative(name):
    refused(BASE.with_(**{name: -1e-3}), name)
    passes(BASE.with_(**{name: 0.0}))


def test_w0_positive_and_below_a_tenth_of_r_R():
    refused(BASE.with_(w0=0.0), "w0")
    refused(BASE.with_(w0=-0.2), "w0")
    passes(BASE.with_(w0=1e-6))
    # 0.1 r_R = 0.1 · 0.2 · 200 / 2 = 2 mm (exact in binary floating point)
    refused(BASE.with_(w0=2.0), "w0")
    passes(BASE.with_(w0=float(np.nextafter(2.0, 0.0))))
    # Z 20, m 1: 0.1 r_R = 1 mm
    refused(B20.with_(w0=1.0), "w0")
    passes(B20.with_(w0=0.999))


# --------------------------------------------------------------------------- geometric rules

def test_circular_spline_tip_outside_its_base_circle():
    # r_aG = r_G + m(ξ_G − h_aG*) > r_bG = r_G cos α0  ⇔  ξ_G > h_aG* − Z_G (1 − cos α0) / 2.
    for d in (BASE, B20):
        x_star = d.ha_circ - d.z_circ * (1 - math.cos(d.pressure_angle)) / 2
        passes(d.with_(x_circ=x_star + EPS))
        refused(d.with_(x_circ=x_star - EPS), "x_circ", "base circle")
    # BASE: ξ* = 1 − 101 (1 − cos 20°) ≈ −5.091; far below it is refused too
    assert 1 - 101 * (1 - math.cos(A20)) == pytest.approx(-5.0910, abs=1e-4)
    refused(BASE.with_(x_circ=-20.0), "x_circ", "base circle")
    # the same circle, reached by a large addendum instead (ξ_G − h_aG* = 0.5 − 7 < −5.091)
    refused(BASE.with_(ha_circ=7.0), "x_circ", "base circle")


@pytest.mark.parametrize("d", [B20, BASE], ids=["Z20", "Z200"])
def test_flexspline_tooth_not_pointed(d):
    def tip_half_angle(x):
        h = hand(d.with_(x_flex=x))
        return tau(h["r_ar"], h["r_br"], h["beta_br"])

    x_star = bisect(tip_half_angle, 0.0, 8.0)
    # the product's own τ_R(r_aR) agrees with the hand formula at the boundary
    assert float(geometry(d.with_(x_flex=x_star)).tau_ar) == pytest.approx(0.0, abs=1e-12)
    w = passes(d.with_(x_flex=x_star - EPS))
    assert any("tip land" in s for s in w)          # nearly pointed: its land is tiny
    refused(d.with_(x_flex=x_star + EPS), "x_flex", "pointed")
    if d.z_flex == 20:
        assert x_star == pytest.approx(1.2223, abs=1e-3)
        refused(d.with_(x_flex=3.0), "x_flex", "pointed")
    else:
        assert x_star == pytest.approx(5.0439, abs=1e-3)
    # also a very tall addendum makes the tooth pointed
    refused(d.with_(ha_flex=4.0), "x_flex", "pointed")


def test_flexspline_spaces_not_closed_at_root():
    # With the standard addendum a flexspline tooth is pointed before its spaces close, so use a short,
    # deep tooth: Z 20, m 1, h_a* = 0.5, c* = 2. Its root r_fR = 10 − (2.5 − ξ) lies below the base
    # circle r_bR = 10 cos 20° = 9.397 for ξ < 1.897, so the tooth's foot is the radial line at
    # half angle β_bR. The spaces close when β_bR = π/Z:
    #     (π + 4 ξ tan α0)/(2Z) + inv α0 = π/Z  ⇔  ξ* = (π − 2 Z inv α0) / (4 tan α0) ≈ 1.7484.
    d = B20.with_(ha_flex=0.5, c_flex=2.0)
    x_star = (math.pi - 2 * 20 * inv_deg(A20)) / (4 * math.tan(A20))
    assert x_star == pytest.approx(1.7484, abs=1e-4)
    h = hand(d.with_(x_flex=x_star))
    assert h["r_fr"] < h["r_br"]                                  # the derivation's premise
    assert tau(h["r_ar"], h["r_br"], h["beta_br"]) > 0            # not pointed at ξ*
    passes(d.with_(x_flex=x_star - EPS))
    refused(d.with_(x_flex=x_star + EPS), "x_flex", "close")


def test_flexspline_root_radius_positive():
    # r_fR = r_R − m(h_a* + c* − ξ) = 10 − (1 + c*) for Z 20, m 1, ξ 0: zero at c* = 9
    passes(B20.with_(c_flex=9.0 - 1e-9))
    refused(B20.with_(c_flex=9.0), "x_flex", "root radius")


@pytest.mark.parametrize("d", [B20, BASE], ids=["Z20", "Z200"])
def test_circular_spline_space_not_pointed_below_root(d):
    # The space half angle at the root circle decreases with ξ_G: dτ_G(r_fG)/dξ_G = (2/Z_G)(tan α0 −
    # tan φ_f) < 0 since r_fG > r_G. So a large ξ_G closes the space before its root circle.
    def root_half_angle(x):
        h = hand(d.with_(x_circ=x))
        return tau(h["r_fg"], h["r_bg"], h["beta_bg"])

    x_star = bisect(root_half_angle, d.x_circ, 10.0)
    assert float(geometry(d.with_(x_circ=x_star)).tau_fg) == pytest.approx(0.0, abs=1e-12)
    passes(d.with_(x_circ=x_star - EPS))
    refused(d.with_(x_circ=x_star + EPS), "x_circ", "space is pointed")
    expected = 0.7499 if d.z_flex == 20 else 4.0774
    assert x_star == pytest.approx(expected, abs=1e-3)


def test_circular_spline_tooth_pointed_at_tip_is_refused():
    # Circular spline tooth pointed at its tip circle: τ_G(r_aG) ≥ π/Z_G (the space at the tip circle
    # is as wide as a pitch). As a function of ξ_G, τ_G(r_aG) is concave with its maximum where
    # r_aG = r_G (ξ_G = h_aG*): there it is (π + 4 h_aG* tan α0)/(2 Z_G). So a pointed tip needs
    # tan α0 ≥ π/(4 h_aG*); take α0 = 40°, h_aG* = 1.2, ξ_G = 1.2 (the flexspline kept short so that
    # its own rules pass: h_aR* = 0.7, c_R* = 0.05).
    # Note: in the same way τ_G(r_fG) ≤ (π − 4 (h_aG* + c_G*) tan α0)/(2 Z_G) ≤ 0 whenever the tip is
    # pointed, so such a design is always refused by the "space pointed below root" rule, which is
    # checked first; either way the parameter is x_circ.
    a0 = math.radians(40.0)
    d = BASE.with_(pressure_angle=a0, ha_flex=0.7, c_flex=0.05, ha_circ=1.2, x_circ=1.2)
    h = hand(d)
    assert h["r_ag"] == pytest.approx(h["r_g"])
    tau_tip = tau(h["r_ag"], h["r_bg"], h["beta_bg"])
    assert tau_tip == pytest.approx((math.pi + 4 * 1.2 * math.tan(a0)) / (2 * 202), rel=1e-9)
    assert tau_tip >= math.pi / 202                               # the tooth tip is pointed
    assert tau(h["r_fg"], h["r_bg"], h["beta_bg"]) <= 0           # (and the space bottom too)
    # the flexspline alone is fine: with a harmless circular spline the design passes
    passes(d.with_(ha_circ=0.3, c_circ=0.1, x_circ=-0.4))
    refused(d, "x_circ")
    # shifting the circular spline over its whole range never gives a pointed-tipped tooth that passes
    for x in np.linspace(-3.0, 4.0, 71):
        dx = d.with_(x_circ=float(x))
        hx = hand(dx)
        if hx["r_ag"] > hx["r_bg"] and tau(hx["r_ag"], hx["r_bg"], hx["beta_bg"]) >= math.pi / 202:
            refused(dx, "x_circ")


def test_neutral_radius_range():
    # 0.5 r_R < r_m ≤ r_aR: 10 < r_m ≤ 20.2 mm for BASE
    r_ar = float(geometry(BASE).r_ar)
    assert r_ar == pytest.approx(20.2)
    passes(BASE.with_(neutral_radius=None))
    refused(BASE.with_(neutral_radius=10.0), "neutral_radius")
    passes(BASE.with_(neutral_radius=float(np.nextafter(10.0, 11.0))))
    passes(BASE.with_(neutral_radius=r_ar))
    refused(BASE.with_(neutral_radius=float(np.nextafter(r_ar, 21.0))), "neutral_radius")
    refused(BASE.with_(neutral_radius=5.0), "neutral_radius")
    refused(BASE.with_(neutral_radius=25.0), "neutral_radius")
    # the bound follows the tip: with ξ_R = 0.5, r_aR = 20.3
    passes(BASE.with_(x_flex=0.5, neutral_radius=20.25))
    refused(BASE.with_(neutral_radius=20.25), "neutral_radius")


# --------------------------------------------------------------------------- non-finite values

@pytest.mark.parametrize("name", ["module", "pressure_angle", "x_flex", "x_circ", "ha_flex", "ha_circ",
                                  "c_flex", "c_circ", "w0", "z_flex", "z_circ", "neutral_radius"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
def test_non_finite_values_are_refused_naming_the_parameter(name, bad):
    refused(BASE.with_(**{name: bad}), name)


def test_non_finite_in_a_batch_names_the_parameter():
    refused(BASE.with_(x_flex=np.array([0.0, 0.1, math.nan])), "x_flex")
    refused(BASE.with_(w0=np.array([0.2, math.nan])), "w0")


def test_nan_waves_refused():
    refused(BASE.with_(waves=math.nan), "waves")


def test_infinite_waves_refused():
    refused(BASE.with_(waves=math.inf), "waves")


@pytest.mark.parametrize("amp", [(math.nan, 0.0), (0.0, math.nan), (math.inf, 0.0), (0.01, -math.inf)])
def test_non_finite_harmonic_amplitudes_refused(amp):
    refused(BASE.with_(harmonics=((4,) + amp,)), "harmonics")


@pytest.mark.parametrize("order", [math.nan, math.inf])
def test_non_finite_harmonic_order_refused(order):
    refused(BASE.with_(harmonics=((order, 0.01, 0.0),)), "harmonics")


# --------------------------------------------------------------------------- harmonics

@pytest.mark.parametrize("terms", [
    ((0, 0.01, 0.0),),            # order must be ≥ 1
    ((-2, 0.01, 0.0),),
    ((1.5, 0.01, 0.0),),          # and whole
    ((4, 0.01),),                 # (n, a, b) has three entries
    ((4, 0.01, 0.0, 0.0),),
    (4,),                         # not a term at all
    ((4, 0.01, 0.0), (0, 0.01, 0.0)),   # the second term is the bad one
])
def test_bad_harmonics_refused(terms):
    refused(BASE.with_(harmonics=terms), "harmonics")


def test_good_harmonics_pass():
    passes(BASE.with_(harmonics=((1, 0.01, 0.0),)))               # an eccentric term
    passes(BASE.with_(harmonics=((4, 0.02, -0.01), (6, 0.0, 0.005))))
    passes(BASE.with_(harmonics=((4.0, 0.02, 0.0),)))             # a whole-valued float order


# --------------------------------------------------------------------------- warnings

def only(warns, word):
    return [w for w in warns if word in w]


def test_tip_land_warning_at_0_2_m():
    # tip land = 2 r_aR τ_R(r_aR) (the arc length of the land), warned when < 0.2 m = 40 µm
    def land_minus_limit(x):
        h = hand(BASE.with_(x_flex=x))
        return 2 * h["r_ar"] * tau(h["r_ar"], h["r_br"], h["beta_br"]) - 0.2 * BASE.module

    x_star = bisect(land_minus_limit, 0.0, 5.0)
    assert passes(BASE.with_(x_flex=x_star - EPS)) == []
    w = passes(BASE.with_(x_flex=x_star + EPS))
    assert len(w) == 1 and only(w, "tip land")
    # the message quotes the land width in µm: 40 µm at the boundary
    assert "(40 µm)" in w[0]


@pytest.mark.parametrize("a_deg,ha,xg,threshold", [
    (20.0, 1.0, 0.5, 1 - 10 * math.sin(math.radians(20)) ** 2),     # ≈ −0.16978
    (20.0, 0.8, 0.5, 0.8 - 10 * math.sin(math.radians(20)) ** 2),   # ≈ −0.36978
    (30.0, 1.0, -0.4, -1.5),                                         # 1 − 20 · (1/2)² / 2
])
def test_undercut_warning_threshold_both_sides(a_deg, ha, xg, threshold):
    # undercut when ξ_R < h_aR* − Z_R sin²α0 / 2 (Z_R = 20; at 30° the circular spline needs a
    # smaller shift to keep its space open at the root)
    d = B20.with_(pressure_angle=math.radians(a_deg), ha_flex=ha, x_circ=xg)
    below = passes(d.with_(x_flex=threshold - EPS))
    above = passes(d.with_(x_flex=threshold + EPS))
    assert len(only(below, "undercut")) == 1
    assert only(above, "undercut") == []
    assert below == above + only(below, "undercut")               # nothing else changes


def test_no_undercut_warning_for_200_teeth():
    # threshold 1 − 100 sin²20° ≈ −10.7: far below any valid shift of BASE
    assert only(passes(BASE.with_(x_flex=-1.0)), "undercut") == []


def test_pitch_circle_warning():
    # deformed pitch circle at the major axis: r_R + w(0) vs r_G = r_R + m (2 waves), so the miss is
    # |w(0) − m|, warned above m: for w0 > 2m = 0.4 mm
    assert passes(BASE.with_(w0=0.399)) == []
    w = passes(BASE.with_(w0=0.401))
    assert len(w) == 1 and only(w, "pitch circle")
    assert passes(BASE.with_(w0=1e-6)) == []                       # miss just under m
    assert only(passes(BASE.with_(w0=1.5)), "pitch circle")       # w0 far from m
    # 3 waves: r_G − r_R = 1.5 m = 0.3 mm, warned for |w0 − 0.3| > 0.2, i.e. w0 < 0.1 or w0 > 0.5
    d3 = BASE.with_(waves=3, z_circ=203)
    assert only(passes(d3.with_(w0=0.09)), "pitch circle")
    assert passes(d3.with_(w0=0.11)) == []
    assert passes(d3.with_(w0=0.49)) == []
    assert only(passes(d3.with_(w0=0.51)), "pitch circle")


def test_pitch_circle_warning_counts_the_harmonics_at_the_major_axis():
    # w(0) = w0 + Σ a_n (the sine terms vanish at ψ = 0)
    assert only(passes(BASE.with_(harmonics=((4, 0.25, 0.0),))), "pitch circle")          # 0.45
    assert passes(BASE.with_(harmonics=((4, 0.25, 0.0), (6, -0.1, 0.9)))) == []          # 0.35
    assert passes(BASE.with_(harmonics=((4, 0.0, 0.9),))) == []                          # 0.2


# --------------------------------------------------------------------------- batches

def test_batch_with_one_bad_element_raises():
    refused(BASE.with_(x_flex=np.array([0.0, 0.5, 6.0])), "x_flex", "pointed")
    refused(BASE.with_(x_flex=np.array([0.0, 0.5, 6.0]), x_circ=np.array([0.5, 0.5, 0.5])),
            "x_flex", "pointed")
    refused(BASE.with_(module=np.array([0.2, 0.0])), "module")
    refused(BASE.with_(x_circ=np.array([0.5, 0.0, 5.0])), "x_circ")
    refused(BASE.with_(w0=np.array([0.2, 2.5])), "w0")
    refused(BASE.with_(neutral_radius=np.array([20.0, 9.0])), "neutral_radius")
    # every element valid: passes
    assert passes(BASE.with_(x_flex=np.array([0.0, 0.5, 1.0]))) == []


def test_batch_warnings_say_how_many_designs():
    w = passes(BASE.with_(x_flex=np.array([0.0, 0.5, 4.5])))      # only the last has a narrow land
    assert len(w) == 1 and "tip land" in w[0] and "(1 of 3 designs)" in w[0]


# --------------------------------------------------------------------------- geometry

@pytest.mark.parametrize("xr,xg,a_deg", [(0.0, 0.5, 20.0), (0.3, -0.2, 20.0), (-0.4, 0.8, 30.0)])
def test_geometry_radii_by_hand(xr, xg, a_deg):
    a0 = math.radians(a_deg)
    d = BASE.with_(x_flex=xr, x_circ=xg, pressure_angle=a0)
    g = geometry(d)
    m = 0.2
    assert float(g.z_r) == 200 and float(g.z_g) == 202
    assert float(g.r_r) == pytest.approx(20.0, abs=1e-12)
    assert float(g.r_br) == pytest.approx(20.0 * math.cos(a0), abs=1e-12)
    assert float(g.r_ar) == pytest.approx(20.0 + m * (xr + 1.0), abs=1e-12)
    assert float(g.r_fr) == pytest.approx(20.0 - m * (1.25 - xr), abs=1e-12)
    assert float(g.r_g) == pytest.approx(20.2, abs=1e-12)
    assert float(g.r_bg) == pytest.approx(20.2 * math.cos(a0), abs=1e-12)
    assert float(g.r_ag) == pytest.approx(20.2 + m * (xg - 1.0), abs=1e-12)
    assert float(g.r_fg) == pytest.approx(20.2 + m * (xg + 1.25), abs=1e-12)
    assert float(g.r_lo) == pytest.approx(max(20.0 - m * (1.25 - xr), 20.0 * math.cos(a0)), abs=1e-12)
    assert float(g.hp_r) == pytest.approx(math.pi / 200, rel=1e-14)
    assert float(g.pitch_g) == pytest.approx(2 * math.pi / 202, rel=1e-14)
    r_ar, r_br = 20.0 + m * (xr + 1.0), 20.0 * math.cos(a0)
    assert float(g.l_ar) == pytest.approx(math.sqrt(r_ar**2 - r_br**2), rel=1e-12)


def test_inv_20_degrees_hand_value():
    # inv 20° = tan 20° − 20° (rad) = 0.36397023426620234 − 0.3490658503988659
    assert inv_deg(A20) == pytest.approx(0.014904383867336446, rel=1e-12)


@pytest.mark.parametrize("xr,xg,a_deg", [(0.0, 0.5, 20.0), (0.3, -0.2, 20.0), (-0.4, 0.8, 30.0)])
def test_base_half_angles_and_tooth_thickness(xr, xg, a_deg):
    a0 = math.radians(a_deg)
    d = BASE.with_(x_flex=xr, x_circ=xg, pressure_angle=a0)
    g = geometry(d)
    t = math.tan(a0)
    beta_r = (math.pi + 4 * xr * t) / (2 * 200) + (t - a0)
    beta_g = (math.pi + 4 * xg * t) / (2 * 202) + (t - a0)
    assert float(g.beta_br) == pytest.approx(beta_r, rel=1e-13)
    assert float(g.beta_bg) == pytest.approx(beta_g, rel=1e-13)
    # At the reference circle the half angle is half the textbook tooth thickness (flexspline) or
    # space width (circular spline), s = m (π/2 + 2 ξ tan α0), divided by the radius.
    m = 0.2
    s_r = m * (math.pi / 2 + 2 * xr * t)
    e_g = m * (math.pi / 2 + 2 * xg * t)
    assert float(half_angle(g.r_r, g.r_br, g.beta_br)) == pytest.approx(s_r / (2 * 20.0), rel=1e-11)
    assert float(half_angle(g.r_g, g.r_bg, g.beta_bg)) == pytest.approx(e_g / (2 * 20.2), rel=1e-11)
    # and at the base circle it is β_b itself
    assert float(half_angle(g.r_br, g.r_br, g.beta_br)) == pytest.approx(beta_r, rel=1e-14)
    # the tip / root half angles of the product match the hand involute
    assert float(g.tau_ar) == pytest.approx(tau(float(g.r_ar), float(g.r_br), beta_r), abs=1e-13)
    assert float(g.tau_fg) == pytest.approx(tau(float(g.r_fg), float(g.r_bg), beta_g), abs=1e-13)
    assert float(g.tau_ag) == pytest.approx(tau(float(g.r_ag), float(g.r_bg), beta_g), abs=1e-13)


def test_inv_arccos_identity():
    for u in (0.3, 0.7, 0.9396926, 0.999999, 1.0):
        phi = math.acos(u)
        assert float(inv_arccos(u)) == pytest.approx(math.tan(phi) - phi, abs=1e-13)


def test_geometry_batch_broadcasts():
    xs = np.array([0.0, 0.25, 0.5])
    g = geometry(BASE.with_(x_flex=xs))
    assert np.shape(g.r_ar) == (3,) and np.shape(g.r_g) == (3,)
    np.testing.assert_allclose(g.r_ar, 20.0 + 0.2 * (xs + 1.0), atol=1e-12)
    np.testing.assert_allclose(g.r_g, 20.2, atol=1e-12)


def test_accepted_design_has_finite_geometry():
    d = B20.with_(x_flex=-1.7)
    h = hand(d)
    assert h["r_ar"] < h["r_br"]            # 9.3 < 9.397: tip inside the base circle
    with np.errstate(invalid="ignore"):
        try:
            validate(d)
        except InputError as e:
            assert e.param in ("x_flex", "ha_flex")
            return
        g = geometry(d)
    assert all(np.all(np.isfinite(f)) for f in g)


# --------------------------------------------------------------------------- issue 15: bounds before arithmetic

from kernels import model as M   # noqa: E402


def test_wave_shape_within_a_tenth_of_r_R_everywhere():
    # BASE: w0 = 0.2, 0.1 r_R = 2 mm. A cosine term peaks with the cam at ψ = 0, so max |w| is
    # w0 + a exactly there: the bound w0 + Σ √(a² + b²) is attained
    passes(BASE.with_(harmonics=((4, 1.79, 0.0),)))
    refused(BASE.with_(harmonics=((4, 1.81, 0.0),)), "harmonics", "0.1 r_R")
    # √(a² + b²) counts: (0.96, 1.28) has amplitude 1.6 → 1.8 < 2; (1.2, 1.6) has 2.0 → 2.2
    passes(BASE.with_(harmonics=((3, 0.96, 1.28),)))
    refused(BASE.with_(harmonics=((3, 1.2, 1.6),)), "harmonics")
    # the terms add: two of 0.9 each → 2.0 ≥ 2
    refused(BASE.with_(harmonics=((3, 0.9, 0.0), (5, 0.0, 0.9))), "harmonics")
    # the inputs, and amplitudes whose sum overflows
    refused(BASE.with_(harmonics=((1, 50.0, 0.0),)), "harmonics")
    refused(BASE.with_(harmonics=((2, 1e9, 0.0),)), "harmonics")
    refused(BASE.with_(harmonics=((2, 1.7e308, 1.7e308),)), "harmonics")
    # per design of a batch
    refused(BASE.with_(harmonics=((4, np.array([0.1, 1.9]), np.array([0.0, 0.0])),)), "harmonics")


def test_wave_shape_bound_is_an_upper_bound_of_the_sampled_shape():
    rng = np.random.default_rng(3)
    psi = np.linspace(-np.pi, np.pi, 20001)
    for _ in range(20):
        terms = tuple((int(rng.integers(1, 9)), float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.3, 0.3)))
                      for _ in range(3))
        d = BASE.with_(harmonics=terms)
        w = 0.2 * np.cos(2 * psi) + sum(a * np.cos(n * psi) + b * np.sin(n * psi) for n, a, b in terms)
        assert np.max(np.abs(w)) <= M.wave_shape_bound(d) + 1e-12


def test_orders_and_counts_bounded_before_float_conversion():
    huge = 10 ** 400                   # float(huge) raises OverflowError
    passes(BASE.with_(harmonics=((M.MAX_ORDER, 0.01, 0.0),)))
    refused(BASE.with_(harmonics=((M.MAX_ORDER + 1, 0.01, 0.0),)), "harmonics")
    refused(BASE.with_(harmonics=((huge, 0.01, 0.0),)), "harmonics")
    refused(BASE.with_(z_flex=huge, z_circ=huge + 2), "z_flex")
    refused(BASE.with_(z_flex=M.MAX_TEETH + 1, z_circ=M.MAX_TEETH + 3), "z_flex")
    passes(BASE.with_(z_flex=M.MAX_TEETH, z_circ=M.MAX_TEETH + 2))
    refused(BASE.with_(waves=huge, z_circ=200 + huge), "waves")
    refused(BASE.with_(waves=M.MAX_ORDER + 1, z_circ=200 + M.MAX_ORDER + 1), "waves")
    refused(BASE.with_(z_flex=np.array([200.0, 1e20]), z_circ=np.array([202.0, 1e20 + 2])), "z_flex")


def test_module_shift_and_coefficient_magnitudes():
    passes(BASE.with_(module=M.MIN_MODULE, w0=M.MIN_MODULE))
    refused(BASE.with_(module=M.MIN_MODULE * 0.999, w0=M.MIN_MODULE * 0.5), "module")
    refused(BASE.with_(module=1e-300, w0=1e-301), "module")
    refused(BASE.with_(x_flex=-M.MAX_SHIFT * 1.001), "x_flex", "profile shift")
    refused(BASE.with_(x_circ=1e300), "x_circ", "profile shift")
    refused(BASE.with_(ha_flex=M.MAX_COEFF * 1.001), "ha_flex")
    refused(BASE.with_(c_circ=M.MAX_COEFF * 1.001), "c_circ")
    with np.errstate(all="raise"):     # every rule fires before any arithmetic can overflow
        for kw in (dict(x_circ=1e300), dict(ha_circ=1e300), dict(c_flex=1e300), dict(module=1e-300, w0=1e-301)):
            with pytest.raises(InputError):
                validate(BASE.with_(**kw))


def test_resource_limits():
    M.check_resources(M.MAX_PSI_SAMPLES)
    with pytest.raises(InputError) as e:
        M.check_resources(M.MAX_PSI_SAMPLES + 1)
    assert e.value.param == "psi_samples" and "GB of memory" in e.value.rule
    with pytest.raises(InputError) as e:
        M.check_resources(721, M.MAX_GRID_DESIGNS + 1, 256)
    assert e.value.param == "grid"
    # the memory estimate: 4.4 kB a point for the reference's sweep of one design at least
    mem, secs = M.estimate_resources(100_000)
    assert mem == M.REF_BYTES_PER_POINT * 100_000 * 1.0 and secs == 100_000 / M.POINTS_PER_S
    # a chunk of designs: the kernels' 8 B a point for every point of the chunk, the reference's chunk
    mem, _ = M.estimate_resources(721, 10**6, 10**6)
    assert mem == max(M.REF_BYTES_PER_POINT * M.REF_CHUNK_POINTS, M.KERNEL_BYTES_PER_POINT * 721e6)


def test_memory_beyond_the_machine_refused(monkeypatch):
    monkeypatch.setattr(M, "physical_memory", lambda: 1 << 30)          # a 1 GiB machine
    M.check_resources(100_000)                                           # 0.44 GB < 0.54 GB
    with pytest.raises(InputError) as e:
        M.check_resources(200_000)                                       # 0.88 GB
    assert e.value.param == "psi_samples"
    with pytest.raises(InputError) as e:
        M.check_resources(721, 10**6, 10**6)                             # the kernels' 5.8 GB chunk
    assert e.value.param == "chunk_designs"


# --------------------------------------------------------------------------- issue 17: the kinematics model

def test_the_default_model_is_exact_kinematics_with_the_cosine_cam():
    assert (BASE.kinematics, BASE.cam, BASE.cam_offset) == ("exact", "cosine", 0.0)
    passes(BASE.with_(kinematics="first-order"))
    passes(BASE.with_(cam="ellipse"))
    passes(BASE.with_(cam="ellipse", cam_offset=1.5))
    passes(BASE.with_(waves=3, z_circ=203))                       # the cosine cam takes any n_w


@pytest.mark.parametrize("value", ["second-order", "Exact", "", None, 1])
def test_unknown_kinematics_refused(value):
    refused(BASE.with_(kinematics=value), "kinematics", "must be one of")


@pytest.mark.parametrize("value", ["square", "Ellipse", "", None, 2])
def test_unknown_cam_refused(value):
    refused(BASE.with_(cam=value), "cam", "must be one of")


def test_ellipse_needs_two_waves():
    refused(BASE.with_(cam="ellipse", waves=3, z_circ=203), "cam", "two-wave")
    refused(BASE.with_(cam="ellipse", waves=1, z_circ=201), "cam", "two-wave")


def test_ellipse_needs_exact_kinematics():
    refused(BASE.with_(cam="ellipse", kinematics="first-order"), "cam", "exact kinematics")
    refused(BASE.with_(cam="ellipse", kinematics="first-order", cam_offset=0.5), "cam", "exact kinematics")


@pytest.mark.parametrize("value", [-0.1, -1e-12, math.nan, math.inf, -math.inf])
def test_cam_offset_negative_or_not_finite_refused(value):
    refused(BASE.with_(cam="ellipse", cam_offset=value), "cam_offset")


def test_cam_offset_is_one_number_per_batch():
    refused(BASE.with_(cam="ellipse", cam_offset=np.array([0.1, 0.2])), "cam_offset", "one number")


def test_cam_offset_only_on_the_elliptical_cam():
    refused(BASE.with_(cam_offset=0.5), "cam_offset", "ellipse cam only")
    refused(BASE.with_(kinematics="first-order", cam_offset=0.5), "cam_offset", "ellipse cam only")
    passes(BASE.with_(cam_offset=0.0))


def test_cam_offset_that_leaves_no_cam_refused():
    # r_m = r_R = 20 mm: an offset of r_m or more leaves no cam (a_c = r_m + w0 − t, the cam's length
    # 2π (r_m − t) ≤ 0). Just below r_m the cam is a sliver of length 2π (r_m − t) = 0.63 mm, shorter
    # than four times its semi-axis a_c = r_m − t + w0 = 0.3 mm (an ellipse's perimeter lies between
    # 4 a_c and 2π a_c), so no b_c exists either: refused naming cam_offset.
    refused(BASE.with_(cam="ellipse", cam_offset=20.0), "cam_offset", "less than r_m")
    refused(BASE.with_(cam="ellipse", cam_offset=25.0), "cam_offset", "less than r_m")
    refused(BASE.with_(cam="ellipse", cam_offset=19.9), "cam_offset")
    # the neutral radius is r_m: with r_m = 15 mm an offset of 15 mm leaves no cam, 12 mm does
    refused(BASE.with_(cam="ellipse", neutral_radius=15.0, cam_offset=15.0), "cam_offset", "less than r_m")
    passes(BASE.with_(cam="ellipse", neutral_radius=15.0, cam_offset=12.0))
    # the perimeter bound by hand: an ellipse with a_c = r_m − t + w0 and b_c ≤ a_c exists iff
    # 4 a_c < 2π (r_m − t) (the length of a degenerate b_c = 0 ellipse is 4 a_c), i.e.
    # t < r_m − 2 w0 / (π − 2) = 20 − 0.4 / 1.1416 = 19.6496 mm for w0 = 0.2
    # (just inside, 19.6 ≤ t < t*, the cam is so flat, b_c ≤ 0.12 mm, that kernels.kinematics.solve
    # gives up on its series, naming harmonics; 19.5 mm, b_c = 0.24 mm, is solved)
    t_star = 20.0 - 2 * 0.2 / (math.pi - 2)
    refused(BASE.with_(cam="ellipse", cam_offset=t_star + 1e-3), "cam_offset")
    refused(BASE.with_(cam="ellipse", cam_offset=t_star + 1e-6), "cam_offset")
    passes(BASE.with_(cam="ellipse", cam_offset=19.5))


def test_harmonics_that_leave_no_star_shaped_curve_refused():
    # ρ(φ) = ρ0(φ) + 15 cos 3φ + δ on r_m = 20 mm (with the cam's w0 = 0.2): a curve through or around
    # the centre has no star-shaped neutral curve of length 2π r_m. validate refuses it by the
    # shape bound of MODEL.md §1 (|w| < 0.1 r_R keeps ρ > 0.4 r_R, so no star-shaped rule can fail
    # after it); the exact kinematics refuse it by itself, naming the same parameter.
    for cam in ("cosine", "ellipse"):
        d = BASE.with_(cam=cam, harmonics=((3, 15.0, 0.0),))
        refused(d, "harmonics", "0.1 r_R")
        with pytest.raises(InputError) as e:
            M.check_cam_curve(d)
        assert e.value.param == "harmonics"
    with pytest.raises(InputError) as e:
        M.check_cam_curve(BASE.with_(harmonics=((2, 0.0, 19.0),)))
    assert e.value.param == "harmonics"
    # the first-order model has no curve to solve
    M.check_cam_curve(BASE.with_(kinematics="first-order", harmonics=((3, 15.0, 0.0),)))


def test_model_rules_in_a_batch():
    xs = np.array([0.0, 0.2, 0.4])
    passes(BASE.with_(x_flex=xs, cam="ellipse", cam_offset=0.5))
    # one design of the batch with no elliptical cam: its w0 too large for the offset
    refused(BASE.with_(x_flex=xs, w0=np.array([0.2, 0.2, 1.0]), cam="ellipse", cam_offset=19.3), "cam_offset")


def test_stack_designs_refuses_mixed_models():
    a = BASE.with_(x_flex=0.1)
    for other in (a.with_(kinematics="first-order"), a.with_(cam="ellipse"),
                  a.with_(cam="ellipse", cam_offset=0.5)):
        with pytest.raises(ValueError, match="kinematics, cam and cam_offset"):
            M.stack_designs([a, other])
    with pytest.raises(ValueError, match="kinematics, cam and cam_offset"):
        M.stack_designs([a.with_(cam="ellipse", cam_offset=0.5), a.with_(cam="ellipse", cam_offset=1.5)])


@pytest.mark.parametrize("model", [dict(kinematics="first-order"), dict(), dict(cam="ellipse", cam_offset=0.5)],
                         ids=["first-order", "exact", "ellipse"])
def test_stack_take_and_batch_size_keep_the_model(model):
    designs = [BASE.with_(x_flex=x, w0=w, **model) for x, w in ((0.0, 0.2), (0.3, 0.18), (0.6, 0.22))]
    batch = M.stack_designs(designs)
    assert (batch.kinematics, batch.cam, batch.cam_offset) == (designs[0].kinematics, designs[0].cam,
                                                              designs[0].cam_offset)
    assert M.batch_size(batch) == 3                  # the model fields are one per batch, not designs
    assert M.batch_size(designs[0]) == 1
    passes(batch)
    sub = M.take_designs(batch, np.array([2, 0]))
    assert M.batch_size(sub) == 2
    assert (sub.kinematics, sub.cam, sub.cam_offset) == (batch.kinematics, batch.cam, batch.cam_offset)
    np.testing.assert_array_equal(sub.x_flex, [0.6, 0.0])
    np.testing.assert_array_equal(sub.w0, [0.22, 0.2])
    passes(sub)
    # the wave generators of the subset are those of its designs (exact kinematics: one per w0)
    if batch.kinematics == "exact":
        kin, index = M.exact_kinematics_unique(sub)
        assert kin.n == 2 and sorted(kin.w0) == [0.2, 0.22] and list(kin.w0[index]) == [0.22, 0.2]
        assert np.all(kin.cam_offset == batch.cam_offset)


def test_unique_rows_is_numpys_unique_over_rows():
    """model.unique_rows (column codes in mixed radix) groups and orders rows as np.unique(axis=0):
    random rows with repeats, constant columns among them, many columns of many values (the radix made
    dense on the way), one column, no rows; and runs of equal consecutive rows (a Monte Carlo batch's
    engagements of one sample: only the runs' first rows are sorted), a value coming back in a later
    run, one run."""
    rng = np.random.default_rng(5)
    runs = np.repeat(rng.integers(0, 5, (40, 3)).astype(float), rng.integers(1, 9, 40), axis=0)
    cases = [runs, np.repeat(rng.normal(size=(1, 4)), 30, axis=0), runs[::-1],
             rng.integers(0, 3, (500, 6)).astype(float),
             np.column_stack([np.full(400, 2.5), rng.integers(0, 4, 400) * 0.1, np.zeros(400)]),
             rng.integers(0, 400, (400, 12)).astype(float)[rng.integers(0, 40, 400)],
             rng.normal(size=(50, 1))[rng.integers(0, 10, 300)],
             np.zeros((0, 3))]
    for table in cases:
        first, index = M.unique_rows(table)
        values, r_first, r_index = np.unique(table, axis=0, return_index=True, return_inverse=True)
        np.testing.assert_array_equal(first, r_first)
        np.testing.assert_array_equal(index, np.asarray(r_index).reshape(-1))
        np.testing.assert_array_equal(table[first], values)


def test_offset_runs_of_a_gears_engagements_and_their_labels_by_hand():
    """model.offset_runs: the engagements of each gear (kernels.teeth.engagement_rows: 42 · 2 rows a
    gear, differing only in psi_centre, cs_turn, cs_shift_*) are one run each, a gear repeated next to
    itself joins its run, a NaN starts runs of its own; a grid (every design differs) has none.
    run_labels: the distinct (run, value) pairs, numbered as np.unique orders them, each with its
    first design, where the values are few and where they are many (the sort)."""
    from kernels import teeth as T
    from designs import perturbed_gears
    d, err = perturbed_gears(3, n=3)
    rows = T.engagement_rows(d, err)
    heads, run = M.offset_runs(rows)
    np.testing.assert_array_equal(heads, [0, 84, 168])
    np.testing.assert_array_equal(run, np.repeat([0, 1, 2], 84))
    twice = T.engagement_rows(M.take_designs(d, [0, 0, 1]), None)
    np.testing.assert_array_equal(M.offset_runs(twice)[0], [0, 168])
    x = np.asarray(rows.x_flex, dtype=float).copy()
    x[100:110] = np.nan
    heads, _ = M.offset_runs(rows.with_(x_flex=x))
    assert heads.tolist() == [0, 84, 100] + list(range(101, 110)) + [110, 168]
    grid = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=np.linspace(0, 1, 50), x_circ=0.5, w0=0.2)
    assert M.offset_runs(grid) is None and M.offset_runs(M.take_designs(rows, slice(0, 3))) is None
    rng = np.random.default_rng(2)
    run = np.repeat(np.arange(30), rng.integers(1, 20, 30))
    for values in (rng.integers(0, 3, run.size) * 0.5, rng.normal(size=run.size)):
        first, label = M.run_labels(run, values)
        pairs, r_first, r_label = np.unique(np.column_stack([run, values]), axis=0, return_index=True,
                                            return_inverse=True)
        np.testing.assert_array_equal(label, np.asarray(r_label).reshape(-1))
        np.testing.assert_array_equal(first, r_first)


@pytest.mark.parametrize("cam", ["cosine", "ellipse"])
def test_exact_kinematics_of_a_gears_engagements_are_those_of_each_row(cam, monkeypatch):
    """exact_kinematics_unique of engagement rows (a wave generator a run of model.offset_runs, compared
    once) = the same solved with every row compared (offset_runs off): the same series, bit for bit,
    and the same index."""
    from kernels import teeth as T
    from designs import perturbed_gears
    d, err = perturbed_gears(4, n=3)
    if cam == "ellipse":
        d = d.with_(cam="ellipse", cam_offset=0.4, harmonics=())
    rows = T.engagement_rows(d, err)
    kin, index = M.exact_kinematics_unique(rows)
    monkeypatch.setattr(M, "offset_runs", lambda design: None)
    r_kin, r_index = M.exact_kinematics_unique(rows)
    assert kin.n == r_kin.n == 3
    np.testing.assert_array_equal(index, r_index)
    for name in ("r_cos", "r_sin", "t_cos", "t_sin", "n_cos", "n_sin"):
        np.testing.assert_array_equal(getattr(kin, name), getattr(r_kin, name))


@pytest.mark.parametrize("cam", ["cosine", "ellipse"])
def test_wave_generators_solved_lately_are_taken_not_solved_again(cam, monkeypatch):
    """exact_kinematics_unique of some of the wave generators of a batch solved before (a Monte Carlo
    batch's later backend calls) takes them from that solve, without solving (kinematics.solve not
    called): the same numbers, bit for bit (NaN where NaN), and the same series orders, as solving
    them alone; a wave generator not among them is solved."""
    from dataclasses import fields
    from kernels import kinematics as K
    from kernels.kinematics import ExactKinematics
    rng = np.random.default_rng(8)
    n = 40
    h = () if cam == "ellipse" else ((4, 0.004 * rng.standard_normal(n), 0.002 * rng.standard_normal(n)),)
    d = M.Design(z_flex=200, z_circ=202, module=0.2, w0=0.2 + 0.01 * rng.standard_normal(n), harmonics=h,
                 cam=cam, cam_offset=0.3 if cam == "ellipse" else 0.0)
    M._kin_cache.clear()
    M.exact_kinematics_unique(d)
    part = M.take_designs(d, np.arange(3, 40, 4))
    monkeypatch.setattr(M, "_kin_cache", [])
    alone, alone_index = M.exact_kinematics_unique(part)          # solved, with nothing kept
    monkeypatch.undo()

    def solve_again(*args, **kw):
        raise AssertionError("solved again")

    monkeypatch.setattr(K, "solve", solve_again)
    kin, index = M.exact_kinematics_unique(part)
    np.testing.assert_array_equal(index, alone_index)
    np.testing.assert_array_equal(kin.orders, alone.orders)
    for f in fields(ExactKinematics):
        if f.name != "grid":
            np.testing.assert_array_equal(getattr(kin, f.name), getattr(alone, f.name), err_msg=f.name)
    with pytest.raises(AssertionError, match="solved again"):        # a new one is solved
        M.exact_kinematics_unique(part.with_(w0=0.25))
