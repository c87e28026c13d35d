"""``swg export`` (kernels.profile, explorer.export, explorer.commands.export): the files read back with
ezdxf (or as CSV) against the model, computed other ways:

* header units (mm), layer names, one closed LWPOLYLINE per gear;
* tooth count, tip and root radii and tip land widths from the bulge arcs (their radius and centre from
  chord and bulge) against kernels.model.geometry, kernels.strength.tip_lands and ISO 21771's
  s_a = d_a (s/d + inv α − inv α_a);
* every involute vertex on the involute by the unwinding-string identity (the base-circle tangent from
  the point is as long as the base arc it unwound: r_b (θ_T − θ_B) = √(r² − r_b²)), and every chord
  within the tolerance of the involute built by unwinding, densely sampled;
* the outlines closed and simple (shapely);
* the deformed flexspline's tooth 0 on kernels.outline's densely sampled tooth 0 at ψ, the neutral curve
  as long as the undeformed rim (inextensible) with its largest radius r_m + w0, and the tooth at the
  major axis symmetric about its radius;
* refusals: an existing file, a bad suffix or tolerance, a bad design, FILE --at with a gear option.

Lengths in mm, angles in rad; MODEL.md's (x, y) = (−r sin θ, r cos θ).
"""
from __future__ import annotations

import csv
import math
import time
from pathlib import Path

import ezdxf
import numpy as np
import pytest
import shapely

from explorer.cli import main
from kernels import model as M
from kernels import outline as O
from kernels import profile as P
from kernels import strength as S
from cli_errors import one_line_error

ROOT = Path(__file__).resolve().parents[1]
TOL_UM = 0.1
TOL = TOL_UM / 1000.0

SMALL = ["--z-flex", "40", "--module", "1", "--x-flex", "0.3", "--x-circ", "0.7", "--w0", "0.8"]
RADIAL = ["--z-flex", "40", "--module", "1", "--x-flex", "0", "--x-circ", "0.2", "--w0", "1"]   # r_bR > r_fR
BIG = ["--z-flex", "200", "--z-circ", "202", "--module", "0.2", "--x-flex", "0.3", "--x-circ", "0.7",
       "--w0", "0.2"]


def design_of(opts) -> M.Design:
    kw = dict(zip(opts[::2], opts[1::2]))
    d = M.Design(z_flex=int(kw["--z-flex"]), z_circ=int(kw["--z-flex"]) + 2, module=float(kw["--module"]),
                 x_flex=float(kw["--x-flex"]), x_circ=float(kw["--x-circ"]), w0=float(kw["--w0"]))
    M.validate(d)
    return d


# --------------------------------------------------------------------------- reading the DXF back

def polar(xy):
    xy = np.asarray(xy, dtype=float)
    return np.hypot(xy[..., 0], xy[..., 1]), np.arctan2(-xy[..., 0], xy[..., 1])


def lwpolylines(doc, layer):
    return [e for e in doc.modelspace().query("LWPOLYLINE") if e.dxf.layer == layer]


def bulge_arcs(verts):
    """(radius, centre (2,), included angle, start vertex index) of every bulge segment of a closed
    LWPOLYLINE (x, y, bulge) rows: from chord c and Δ = 4 atan b, R = c / (2 sin(Δ/2)), the centre
    R cos(Δ/2) to the left of the chord's middle (counter-clockwise for b > 0)."""
    v = np.asarray(verts, dtype=float)
    i = np.nonzero(v[:, 2] != 0)[0]
    p, q = v[i, :2], v[(i + 1) % len(v), :2]
    delta = 4.0 * np.arctan(v[i, 2])
    d = q - p
    c = np.hypot(d[:, 0], d[:, 1])
    radius = c / (2.0 * np.sin(0.5 * delta))
    left = np.stack([-d[:, 1], d[:, 0]], axis=1) / c[:, None]
    centre = 0.5 * (p + q) + left * (radius * np.cos(0.5 * delta))[:, None]
    return radius, centre, delta, i


def arc_sampled(verts, step=2e-3):
    """The closed outline of an LWPOLYLINE with its bulge arcs sampled (about ``step`` rad), first point
    repeated at the end (for shapely)."""
    v = np.asarray(verts, dtype=float)
    out = []
    for k in range(len(v)):
        p, q, b = v[k, :2], v[(k + 1) % len(v), :2], v[k, 2]
        out.append(p)
        if b:
            radius, centre, delta, _ = bulge_arcs(np.array([[*p, b], [*q, 0.0]]))
            a0 = math.atan2(-(p - centre[0])[0], (p - centre[0])[1])
            n = max(2, int(abs(delta[0]) / step))
            a = a0 + delta[0] * np.arange(1, n) / n
            out.extend(np.stack([centre[0][0] - radius[0] * np.sin(a), centre[0][1] + radius[0] * np.cos(a)], 1))
    out.append(v[0, :2])
    return np.array(out)


# --------------------------------------------------------------------------- involutes, built independently

def tooth_of(theta, pitch):
    """(index, angle relative to that tooth's or space's axis) of polar angles θ."""
    k = np.round(theta / pitch)
    return k, theta - k * pitch


def unwinding_residual(r, theta, pitch, r_b, beta_b):
    """r_b (θ_T − θ_B) − √(r² − r_b²) [mm] of points (r, θ) on the flanks |θ − c_k| = τ(r): T the tangent
    point on the base circle (θ_T = θ ± α, α = atan(l / r_b), on the axis side), B the flank's base
    point c_k ∓ β_b; the distance of the point from the involute along its normal."""
    _, rel = tooth_of(theta, pitch)
    l = np.sqrt(np.maximum((r - r_b) * (r + r_b), 0.0))
    alpha = np.arctan2(l, r_b)
    return r_b * (alpha + beta_b - np.abs(rel)) - l


def unwound(phi, side, centre, r_b, beta_b):
    """Involute points by unwinding a string from the base point B = c + side·β_b (side −1: the flank
    at c − τ): the tangent point T at θ_B − side·φ, the point T + r_b φ along the tangent away from the
    axis; (..., 2)."""
    th_t = centre + side * beta_b - side * phi
    t_pt = np.stack([-r_b * np.sin(th_t), r_b * np.cos(th_t)], -1)
    tangent = -side[..., None] * np.stack([np.cos(th_t), np.sin(th_t)], -1)     # back toward B
    return t_pt + (r_b * phi)[..., None] * tangent


def chord_deviation_of_flanks(xy, pitch, r_b, beta_b, r_lo, dense=24):
    """Largest distance [mm] of the densely sampled involute (built by unwinding) between consecutive
    flank points of one polyline from their chord."""
    r, th = polar(xy)
    k, rel = tooth_of(th, pitch)
    side = np.sign(rel)
    on = r >= r_lo * (1 - 1e-12)
    pair = on[:-1] & on[1:] & (k[:-1] == k[1:]) & (side[:-1] == side[1:])
    i = np.nonzero(pair)[0]
    phi0 = np.sqrt(np.maximum((r[i] - r_b) * (r[i] + r_b), 0.0)) / r_b
    phi1 = np.sqrt(np.maximum((r[i + 1] - r_b) * (r[i + 1] + r_b), 0.0)) / r_b
    f = np.linspace(0.0, 1.0, dense + 2)[1:-1]
    phi = phi0[:, None] + (phi1 - phi0)[:, None] * f[None, :]
    pts = unwound(phi, np.broadcast_to(side[i][:, None], phi.shape), (k[i] * pitch)[:, None], r_b, beta_b)
    p0, p1 = xy[i][:, None, :], xy[i + 1][:, None, :]
    d = p1 - p0
    t = np.clip(np.sum((pts - p0) * d, -1) / np.sum(d * d, -1), 0.0, 1.0)
    dev = np.linalg.norm(pts - p0 - t[..., None] * d, axis=-1)
    return float(dev.max()), len(i)


def test_unwinding_builds_the_model_involute():
    """The unwinding construction of the tests meets the model's τ(r) (a check of the check)."""
    d = design_of(SMALL)
    g = M.geometry(d)
    r_b, beta = float(g.r_br), float(g.beta_br)
    phi = np.linspace(0.0, float(g.l_ar) / r_b, 7)
    for side in (-1.0, 1.0):
        pts = unwound(phi, np.full_like(phi, side), 0.0, r_b, beta)
        r, th = polar(pts)
        np.testing.assert_allclose(th, side * M.half_angle(r, r_b, beta), atol=1e-13)


# --------------------------------------------------------------------------- the exports

def export(tmp_path, opts, name, *extra):
    out = tmp_path / name
    t = time.perf_counter()
    rc = main(["export", *opts, "-o", str(out), "--tolerance", str(TOL_UM), *extra])
    assert rc == 0
    return out, time.perf_counter() - t


def check_gear_outlines(doc, d):
    """Everything a DXF's two gear outlines must satisfy; returns the measured figures."""
    g = M.geometry(d)
    z_r, z_g = int(d.z_flex), int(d.z_circ)
    flex_land, circ_land = (float(x[0]) for x in S.tip_lands(d))
    figures = {}
    for layer, z, r_tip, r_root, land, r_b, beta, r_lo, r_hi in (
            ("FLEXSPLINE", z_r, g.r_ar, g.r_fr, flex_land, g.r_br, g.beta_br, g.r_lo, g.r_ar),
            ("CIRCULAR_SPLINE", z_g, g.r_ag, g.r_fg, circ_land, g.r_bg, g.beta_bg, g.r_ag, g.r_fg)):
        ents = lwpolylines(doc, layer)
        assert len(ents) == 1 and ents[0].closed, layer
        verts = np.array(list(ents[0].get_points("xyb")), dtype=float)
        radius, centre, delta, _ = bulge_arcs(verts)
        assert np.all(delta > 0)                                        # counter-clockwise arcs
        np.testing.assert_allclose(centre, 0.0, atol=1e-9)              # about the gear's centre
        tip = np.abs(radius - r_tip) < 1e-6
        root = np.abs(radius - r_root) < 1e-6
        assert tip.sum() == z and root.sum() == z and (tip | root).all(), layer   # tooth count
        assert np.max(np.abs(radius[tip] - r_tip)) <= 1e-9
        assert np.max(np.abs(radius[root] - r_root)) <= 1e-9
        np.testing.assert_allclose(radius[tip] * delta[tip], land, rtol=0, atol=1e-6)   # tip land width
        # every vertex on an involute flank (or the radial line's foot on the root circle)
        r, th = polar(verts[:, :2])
        pitch = 2 * math.pi / z
        flank = r >= r_lo * (1 - 1e-13)
        res = unwinding_residual(r[flank], th[flank], pitch, float(r_b), float(beta))
        assert np.max(np.abs(res)) <= 1e-9, layer
        assert np.all((r >= min(r_root, r_tip) - 1e-9) & (r <= max(r_root, r_tip) + 1e-9))
        feet = ~flank
        if feet.any():                                                  # flexspline, r_bR > r_fR
            assert layer == "FLEXSPLINE" and feet.sum() == 2 * z
            np.testing.assert_allclose(r[feet], r_root, atol=1e-12)
            np.testing.assert_allclose(np.abs(tooth_of(th[feet], pitch)[1]), beta, atol=1e-12)
        dev, n = chord_deviation_of_flanks(verts[:, :2], pitch, float(r_b), float(beta), float(r_lo))
        assert n >= 2 * z * 2 and dev <= TOL, (layer, dev)
        figures[layer] = dict(vertices=len(verts), chord_dev_mm=dev)
        # closed and simple
        ring = arc_sampled(verts)
        assert np.array_equal(ring[0], ring[-1])
        assert shapely.Polygon(ring).is_valid and shapely.LinearRing(ring).is_simple, layer
        assert shapely.Polygon(ring).area > 0.9 * math.pi * min(r_tip, r_root) ** 2
    return figures


def iso_tip_land(m, z, alpha, x, d_a, internal=False):
    """ISO 21771 tip tooth thickness s_a = d_a (s/d + inv α − inv α_a), s = m(π/2 + 2x tan α); for the
    internal circular spline (x the shift of its spaces, MODEL.md §1) the tooth is what the space
    leaves: s = m(π/2 − 2x tan α) and s_a = d_a (s/d − inv α + inv α_a)."""
    d = m * z
    inv = lambda a: math.tan(a) - a
    a_a = math.acos(d * math.cos(alpha) / d_a)
    if internal:
        return d_a * (m * (math.pi / 2 - 2 * x * math.tan(alpha)) / d - inv(alpha) + inv(a_a))
    return d_a * (m * (math.pi / 2 + 2 * x * math.tan(alpha)) / d + inv(alpha) - inv(a_a))


@pytest.mark.parametrize("opts", [SMALL, RADIAL], ids=["small", "radial-line"])
def test_dxf_small_gear(tmp_path, opts):
    d = design_of(opts)
    out, _ = export(tmp_path, opts, "g.dxf")
    doc = ezdxf.readfile(str(out))
    assert doc.header["$INSUNITS"] == 4 and doc.header["$MEASUREMENT"] == 1
    names = {layer.dxf.name for layer in doc.layers}
    assert {"FLEXSPLINE", "CIRCULAR_SPLINE"} <= names and "FLEXSPLINE_DEFORMED" not in names
    check_gear_outlines(doc, d)
    # ISO 21771 tip land widths from the file
    g = M.geometry(d)
    for layer, z, x, r_a, internal in (("FLEXSPLINE", 40, d.x_flex, g.r_ar, False),
                                       ("CIRCULAR_SPLINE", 42, d.x_circ, g.r_ag, True)):
        verts = np.array(list(lwpolylines(doc, layer)[0].get_points("xyb")))
        radius, _, delta, _ = bulge_arcs(verts)
        tip = np.abs(radius - r_a) < 1e-6
        iso = iso_tip_land(1.0, z, d.pressure_angle, x, 2 * float(r_a), internal)
        np.testing.assert_allclose(radius[tip] * delta[tip], iso, atol=1e-9)


def test_dxf_200_202(tmp_path, capsys):
    d = design_of(BIG)
    out, secs = export(tmp_path, BIG, "big.dxf")
    line = capsys.readouterr().out.strip()
    assert line.startswith(f"wrote {out}") and "200 teeth" in line and "202 spaces" in line
    doc = ezdxf.readfile(str(out))
    assert not doc.audit().has_errors
    figures = check_gear_outlines(doc, d)
    assert secs < 20
    print(f"200/202 DXF: {out.stat().st_size} bytes, {secs:.2f} s, {figures}")


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["outline", "x_mm", "y_mm"]
    out = {}
    for name, x, y in rows[1:]:
        out.setdefault(name, []).append((float(x), float(y)))
    return {k: np.array(v) for k, v in out.items()}


def runs(mask):
    """Number of runs of True in a cyclic boolean sequence."""
    m = np.asarray(mask, dtype=bool)
    return int(np.count_nonzero(m & ~np.roll(m, 1)))


def test_csv_matches_dxf(tmp_path, capsys):
    d = design_of(SMALL)
    g = M.geometry(d)
    dxf, _ = export(tmp_path, SMALL, "g.dxf")
    out, _ = export(tmp_path, SMALL, "g.csv")
    line = capsys.readouterr().out.strip().splitlines()[-1]
    data = read_csv(out)
    assert set(data) == {"flexspline", "circular_spline"}
    assert f"{len(data['flexspline']) + len(data['circular_spline'])} points" in line
    doc = ezdxf.readfile(str(dxf))
    for name, layer, z, r_tip, r_root in (("flexspline", "FLEXSPLINE", 40, g.r_ar, g.r_fr),
                                          ("circular_spline", "CIRCULAR_SPLINE", 42, g.r_ag, g.r_fg)):
        pts = data[name]
        assert np.array_equal(pts[0], pts[-1])                          # closed
        assert shapely.Polygon(pts).is_valid and shapely.LinearRing(pts).is_simple
        r, _ = polar(pts[:-1])
        assert runs(np.abs(r - r_tip) < 1e-9) == z and runs(np.abs(r - r_root) < 1e-9) == z
        # arcs sampled to the tolerance: every chord on a tip or root circle within it
        on = (np.abs(r - r_tip) < 1e-9) | (np.abs(r - r_root) < 1e-9)
        both = on & np.roll(on, -1) & (np.abs(r - np.roll(r, -1)) < 1e-9)
        chord = np.linalg.norm(np.roll(pts[:-1], -1, 0) - pts[:-1], axis=1)[both]
        sag = r[both] - np.sqrt(r[both] ** 2 - chord ** 2 / 4)
        assert sag.max() <= TOL
        # every DXF vertex is a CSV point (the CSV adds the arcs' inner points)
        verts = np.array(list(lwpolylines(doc, layer)[0].get_points("xy")))
        dist = np.min(np.linalg.norm(verts[:, None, :] - pts[None, :, :], axis=-1), axis=1)
        assert dist.max() <= 1e-12


PSI_DEG = 3.0


def test_deformed_dxf_and_csv(tmp_path):
    d = design_of(SMALL)
    psi = math.radians(PSI_DEG)
    out, _ = export(tmp_path, SMALL, "def.dxf", "--deformed", str(PSI_DEG))
    doc = ezdxf.readfile(str(out))
    names = {layer.dxf.name for layer in doc.layers}
    assert {"FLEXSPLINE", "CIRCULAR_SPLINE", "FLEXSPLINE_DEFORMED", "NEUTRAL_CURVE"} <= names
    teeth = lwpolylines(doc, "FLEXSPLINE_DEFORMED")
    assert len(teeth) == 40 and not any(t.closed for t in teeth)
    tooth0 = np.array(list(teeth[0].get_points("xy")))
    # tooth 0 on kernels.outline's tooth 0 at ψ, sampled densely (its chords within ~1e-10 mm)
    n = 100_000
    ref = O.outline_polylines(d, psi, O.Sampling(flank=n, flex_tip=n // 10, flex_root=n // 10))["flex"][0]
    a, b = ref[:-1], ref[1:]
    dmin = np.full(len(tooth0), np.inf)
    for i, p in enumerate(tooth0):
        e = b - a
        t = np.clip(np.einsum("ij,ij->i", p - a, e) / np.einsum("ij,ij->i", e, e), 0, 1)
        dmin[i] = np.min(np.linalg.norm(p - a - t[:, None] * e, axis=1))
    assert dmin.max() <= 1e-9, dmin.max()
    np.testing.assert_allclose(tooth0[[0, -1]], ref[[0, -1]], atol=1e-12)      # the same ends
    # rigid teeth: tooth k has the shape of tooth 0 (distances between its points kept)
    pk = np.array(list(teeth[17].get_points("xy")))
    np.testing.assert_allclose(np.linalg.norm(pk - pk[0], axis=1), np.linalg.norm(tooth0 - tooth0[0], axis=1),
                               atol=1e-12)
    # the neutral curve: closed, as long as the undeformed rim (inextensible), largest radius r_m + w0
    nc_ent = lwpolylines(doc, "NEUTRAL_CURVE")
    assert len(nc_ent) == 1 and nc_ent[0].closed
    nc = np.array(list(nc_ent[0].get_points("xy")))
    ring = np.vstack([nc, nc[:1]])
    assert shapely.LinearRing(ring).is_simple
    c = np.linalg.norm(np.diff(ring, axis=0), axis=1)
    r_m = float(M.neutral_radius(d))
    short = 2 * math.pi * r_m - c.sum()
    assert 0 < short <= np.sum(8 * TOL ** 2 / (3 * c)) + 1e-9    # arc − chord ≤ 8 s²/(3c) per chord
    r, _ = polar(nc)
    step = 2 * math.pi / len(nc)
    assert r.max() <= r_m + d.w0 + 1e-9 and r.max() >= r_m + d.w0 - 4 * d.w0 * step ** 2
    # the CSV holds the same outlines
    csv_out, _ = export(tmp_path, SMALL, "def.csv", "--deformed", str(PSI_DEG))
    data = read_csv(csv_out)
    assert set(data) == {"flexspline", "circular_spline", "flexspline_deformed", "neutral_curve"}
    np.testing.assert_allclose(data["flexspline_deformed"].reshape(40, -1, 2)[0], tooth0, atol=1e-12)
    assert len(data["neutral_curve"]) == len(nc) + 1
    np.testing.assert_array_equal(data["neutral_curve"][0], data["neutral_curve"][-1])


@pytest.mark.parametrize("model", [["--kinematics", "first-order"], ["--cam", "ellipse", "--cam-offset", "0.5"]],
                         ids=["first-order", "ellipse"])
def test_deformed_other_kinematics(tmp_path, model):
    """Tooth 0 is placed as the reference places it under every kinematics model: its two ends (the root
    arcs at ± half a pitch) are kernels.outline's."""
    d = M.Design(z_flex=40, z_circ=42, module=1.0, x_flex=0.3, x_circ=0.7, w0=0.8,
                 kinematics="first-order" if "first-order" in model else "exact",
                 cam="ellipse" if "ellipse" in model else "cosine", cam_offset=0.5 if "ellipse" in model else 0.0)
    out, _ = export(tmp_path, SMALL + model, "m.dxf", "--deformed", "-4")
    doc = ezdxf.readfile(str(out))
    tooth0 = np.array(list(lwpolylines(doc, "FLEXSPLINE_DEFORMED")[0].get_points("xy")))
    ref = O.outline_polylines(d, math.radians(-4.0))["flex"][0]
    np.testing.assert_allclose(tooth0[[0, -1]], ref[[0, -1]], atol=1e-12)
    assert len(lwpolylines(doc, "NEUTRAL_CURVE")) == 1


def test_tooth_at_the_major_axis():
    """With ψ = −2π·3/Z_R, tooth 3 is at the wave generator's major axis (its cycle position ψ + 2π·3/Z_R
    is 0): its origin at r_m + w0 and its two tip corners equally far from the centre (the tooth axis
    radial there). A wrong sign of the teeth's cycle positions would put tooth 37 there."""
    d = design_of(SMALL)
    z = 40
    teeth = P.deformed_flexspline(d, -2 * math.pi * 3 / z, TOL)
    g = M.geometry(d)
    pieces = P.flex_tooth0_pieces(d, TOL)
    r0, a0 = P.sample_polar(pieces, TOL, closed=False)
    corners = np.nonzero((np.abs(r0 - g.r_ar) < 1e-12))[0][[0, -1]]
    r_m = float(M.neutral_radius(d))
    top = polar(teeth[:, corners].mean(axis=1))[0]              # the tip land's chord middle, per tooth
    rk, _ = polar(teeth[3][corners])
    assert abs(rk[0] - rk[1]) < 1e-9
    assert abs(top[3] - (r_m + d.w0 + g.r_ar * math.cos(g.tau_ar) - r_m)) < 1e-9
    assert abs(top[23] - top[3]) < 1e-9                         # the other major axis (two waves)
    assert np.argmax(top) in (3, 23) and top[3] - top[37] > 1e-3
    # the major axis in the circular spline frame: the flexspline has turned by Φ(ψ) = ψ (Z_G − Z_R)/Z_G
    # and tooth 0 is ψ ahead of the major axis, which is at Φ − ψ = −ψ Z_R/Z_G (MODEL.md §2)
    psi = -2 * math.pi * 3 / z
    _, ang = polar(teeth[3][corners].mean(axis=0))
    assert abs(ang - (-psi * z / (z + 2))) < 1e-12


def test_teeth_stand_normal_on_the_neutral_curve():
    """Every deformed tooth's origin (on its axis, r_m − r_aR cos τ_R(r_aR) below the middle of its tip
    chord) lies on the neutral curve, and its axis is the curve's normal there (exact kinematics: plane
    sections stay normal to the neutral curve, MODEL.md §2.1)."""
    d = design_of(SMALL)
    g = M.geometry(d)
    psi = math.radians(7.0)
    teeth = P.deformed_flexspline(d, psi, TOL)
    nc = P.neutral_curve(d, psi, TOL)
    r0, _ = P.sample_polar(P.flex_tooth0_pieces(d, TOL), TOL, closed=False)
    i, j = np.nonzero(np.abs(r0 - g.r_ar) < 1e-12)[0][[0, -1]]
    chord = teeth[:, j] - teeth[:, i]                       # right tip corner → left: −x of the tooth
    axis = np.stack([chord[:, 1], -chord[:, 0]], 1) / np.linalg.norm(chord, axis=1)[:, None]
    r_m = float(M.neutral_radius(d))
    origin = 0.5 * (teeth[:, i] + teeth[:, j]) - axis * (float(g.r_ar) * math.cos(float(g.tau_ar)) - r_m)
    a, e = nc[:-1], np.diff(nc, axis=0)
    ring = nc[:-1]
    vt = np.roll(ring, -1, 0) - np.roll(ring, 1, 0)              # the curve's tangent at each vertex
    vt /= np.linalg.norm(vt, axis=1)[:, None]
    worst_d = worst_a = 0.0
    for o, n in zip(origin, axis):
        t = np.clip(np.einsum("ij,ij->i", o - a, e) / np.einsum("ij,ij->i", e, e), 0, 1)
        dist = np.linalg.norm(o - a - t[:, None] * e, axis=1)
        k = int(np.argmin(dist))
        worst_d = max(worst_d, dist[k])
        tangent = (1 - t[k]) * vt[k] + t[k] * vt[(k + 1) % len(vt)]     # interpolated along the chord
        worst_a = max(worst_a, abs(float(np.dot(tangent, n))) / np.linalg.norm(tangent))
    assert worst_d <= TOL and worst_a < 1e-4, (worst_d, worst_a)


def test_refusals(tmp_path, capsys):
    out = tmp_path / "g.dxf"
    assert main(["export", *SMALL, "-o", str(out)]) == 0
    capsys.readouterr()
    before = out.read_bytes()
    one_line_error(capsys, main(["export", *SMALL, "-o", str(out)]), "-o", "--overwrite")
    assert out.read_bytes() == before
    assert main(["export", *SMALL, "--x-flex", "0.4", "-o", str(out), "--overwrite"]) == 0
    capsys.readouterr()
    assert out.read_bytes() != before
    one_line_error(capsys, main(["export", *SMALL, "-o", str(tmp_path / "g.svg")]), "-o", ".dxf")
    for bad in ("0", "-1", "0.0005", "nan", "5000"):
        one_line_error(capsys, main(["export", *SMALL, "-o", str(tmp_path / "t.csv"), "--tolerance", bad]),
                       "--tolerance")
    one_line_error(capsys, main(["export", *SMALL, "-o", str(tmp_path / "t.csv"), "--deformed", "400"]),
                   "--deformed")
    one_line_error(capsys, main(["export", "--z-flex", "10", "--module", "1", "-o", str(tmp_path / "t.csv")]),
                   "--z-flex")
    one_line_error(capsys, main(["export", *SMALL, "--x-flex", "3", "-o", str(tmp_path / "t.csv")]), "--x-flex")
    one_line_error(capsys, main(["export", "--module", "1", "-o", str(tmp_path / "t.csv")]), "--z-flex")
    assert not (tmp_path / "t.csv").exists()


@pytest.fixture(scope="module")
def study_file(tmp_path_factory):
    """A 2 × 2 × 1 quickstart study (31 ψ, numpy): ξ_R ∈ {0.3, 0.6}, ξ_G ∈ {0.7, 1.0}, w0 = 0.18 mm."""
    from explorer import runner
    from explorer.study import load
    d = tmp_path_factory.mktemp("exportstudy")
    text = (ROOT / "studies" / "quickstart.toml").read_text()
    text = (text.replace("x_flex = { start = 0.0, stop = 1.2, num = 13 }", "x_flex = { start = 0.3, stop = 0.6, num = 2 }")
            .replace("x_circ = { start = 0.0, stop = 1.4, num = 15 }", "x_circ = { start = 0.7, stop = 1.0, num = 2 }")
            .replace("w0_mm = { start = 0.18, stop = 0.22, num = 3 }", "w0_mm = { values = [0.18] }")
            .replace("samples = 361", "samples = 31"))
    assert "num = 13" not in text and "num = 15" not in text and "num = 3" not in text
    (d / "q.toml").write_text(text)
    runner.run(load(str(d / "q.toml")), progress=False, log=open("/dev/null", "w"))
    return str(d / "quickstart.h5")


def test_file_at(tmp_path, capsys, study_file):
    out = tmp_path / "at.dxf"
    assert main(["export", study_file, "--at", "0.58,0.72,0.2", "-o", str(out)]) == 0
    assert "nearest grid design" in capsys.readouterr().out
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.6, x_circ=0.7, w0=0.18)   # the nearest
    check_gear_outlines(ezdxf.readfile(str(out)), d)
    one_line_error(capsys, main(["export", study_file, "--at", "0.58,0.72,0.2", "--z-flex", "100",
                                 "-o", str(tmp_path / "x.dxf")]), "--z-flex")
    one_line_error(capsys, main(["export", study_file, "-o", str(tmp_path / "x.dxf")]), "--at")
    one_line_error(capsys, main(["export", study_file, "--at", "0.58,0.72,0.2", "-o", study_file,
                                 "--overwrite"]), "-o")
