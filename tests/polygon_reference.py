"""An independent brute-force clearance geometry for the tests: dense polygons of both outlines, built
from MODEL.md §1 with a Cartesian involute (not the closed-form half-angle of the product), placed by
the kinematics of §2 written again here, and signed point-to-polyline distances from shapely.

Nothing here imports ``kernels``; the design is a plain dict of floats (lengths mm, angles rad).
"""
from __future__ import annotations

import math

import numpy as np
import shapely

N_FLANK = 600   # vertices per involute flank
N_ARC = 240     # vertices per arc


def _inv(a):
    return math.tan(a) - a


def _involute_left(r_b, beta, r_from, r_to, n):
    """Left flank (θ > 0 side) of an external-tooth shape with base half angle β, as Cartesian points
    (our frame: angle from +y, x = −r sin θ) from r_from to r_to. Built as the mirrored standard involute
    (r_b (cos t + t sin t), r_b (sin t − t cos t)) rotated so that its base point sits at θ = β."""
    t0 = math.sqrt(max(r_from**2 / r_b**2 - 1, 0.0))
    t1 = math.sqrt(r_to**2 / r_b**2 - 1)
    # dense near the base circle (curvature), uniform in t² ~ arc length elsewhere
    s = np.linspace(0.0, 1.0, n)
    t = np.sqrt(t0**2 + (t1**2 - t0**2) * s)
    xs = r_b * (np.cos(t) + t * np.sin(t))
    ys = -r_b * (np.sin(t) - t * np.cos(t))
    rot = math.pi / 2 + beta          # math angle of the base point
    xm = xs * math.cos(rot) - ys * math.sin(rot)
    ym = xs * math.sin(rot) + ys * math.cos(rot)
    return np.column_stack([xm, ym])   # math x/y equal our x/y (θ from +y ⇔ math angle π/2 + θ)


def _arc(r, th0, th1, n):
    th = np.linspace(th0, th1, n)
    return np.column_stack([-r * np.sin(th), r * np.cos(th)])


def _mirror(pts):
    return pts * np.array([-1.0, 1.0])


def _rot(pts, a):
    c, s = math.cos(a), math.sin(a)
    return pts @ np.array([[c, s], [-s, c]])


def _angle(p):
    return math.atan2(-p[0], p[1])


def gear(des):
    """Radii and base half angles of both gears from MODEL.md §1."""
    m, a0 = des["module"], des["pressure_angle"]
    zr, zg = des["z_flex"], des["z_circ"]
    xr, xg = des["x_flex"], des["x_circ"]
    har, hag = des.get("ha_flex", 1.0), des.get("ha_circ", 1.0)
    cr, cg = des.get("c_flex", 0.25), des.get("c_circ", 0.25)
    g = dict(r_r=m * zr / 2, r_g=m * zg / 2)
    g["r_br"] = g["r_r"] * math.cos(a0)
    g["r_ar"] = g["r_r"] + m * (xr + har)
    g["r_fr"] = g["r_r"] - m * (har + cr - xr)
    g["b_r"] = (math.pi + 4 * xr * math.tan(a0)) / (2 * zr) + _inv(a0)
    g["r_bg"] = g["r_g"] * math.cos(a0)
    g["r_ag"] = g["r_g"] + m * (xg - hag)
    g["r_fg"] = g["r_g"] + m * (xg + hag + cg)
    g["b_g"] = (math.pi + 4 * xg * math.tan(a0)) / (2 * zg) + _inv(a0)
    g["hp"] = math.pi / zr
    g["p_g"] = 2 * math.pi / zg
    return g


def flex_outline(des):
    """Tooth 0 of the flexspline in its gear frame: (outline points from −half pitch to +half pitch,
    tip corners)."""
    g = gear(des)
    r_lo = max(g["r_fr"], g["r_br"])
    left = _involute_left(g["r_br"], g["b_r"], r_lo, g["r_ar"], N_FLANK)   # foot → tip
    tip_l = left[-1]
    foot_l = left[0]
    pieces = []
    # right side, from −half pitch: root arc, (radial line), flank up
    th_foot = _angle(foot_l)
    pieces.append(_arc(g["r_fr"], -g["hp"], -th_foot, N_ARC))
    if g["r_br"] > g["r_fr"]:
        pieces.append(_mirror(np.array([[-g["r_fr"] * math.sin(th_foot), g["r_fr"] * math.cos(th_foot)],
                                        foot_l])))
    pieces.append(_mirror(left))
    th_tip = _angle(tip_l)
    pieces.append(_arc(g["r_ar"], -th_tip, th_tip, N_ARC))
    pieces.append(left[::-1])
    if g["r_br"] > g["r_fr"]:
        pieces.append(np.array([foot_l, [-g["r_fr"] * math.sin(th_foot), g["r_fr"] * math.cos(th_foot)]]))
    pieces.append(_arc(g["r_fr"], th_foot, g["hp"], N_ARC))
    pts = np.concatenate(pieces)
    return pts, np.array([tip_l, _mirror(tip_l[None])[0]])


def circ_outline(des, spaces=range(-2, 3)):
    """The circular spline's boundary around the given spaces, in its frame, as one polyline from the
    middle of the tooth before the first space to the middle of the tooth after the last; and the tip
    corners of spaces −1, 0, +1."""
    g = gear(des)
    left = _involute_left(g["r_bg"], g["b_g"], g["r_ag"], g["r_fg"], N_FLANK)  # tip corner → root
    t_ag = _angle(left[0])
    t_fg = _angle(left[-1])
    p = g["p_g"]
    pieces, corners = [], []
    for j in spaces:
        off = j * p
        pieces.append(_arc(g["r_ag"], off - p / 2, off - t_ag, N_ARC // 2))
        pieces.append(_rot(_mirror(left), off))
        pieces.append(_arc(g["r_fg"], off - t_fg, off + t_fg, N_ARC))
        pieces.append(_rot(left[::-1], off))
        pieces.append(_arc(g["r_ag"], off + t_ag, off + p / 2, N_ARC // 2))
        if -1 <= j <= 1:
            corners += [_rot(left[:1], off)[0], _rot(_mirror(left[:1]), off)[0]]
    return np.concatenate(pieces), np.array(corners)


def placement(des, psi):
    """Origin and rotation of the tooth frame of tooth 0 in the circular spline frame (MODEL.md §2),
    for the cosine cam plus optional harmonics (n, a, b)."""
    terms = [(des["waves"], des["w0"], 0.0)] + list(des.get("harmonics", ()))
    r_m = des.get("neutral_radius") or des["module"] * des["z_flex"] / 2
    w = sum(a * math.cos(n * psi) + b * math.sin(n * psi) for n, a, b in terms)
    dw = sum(n * (-a * math.sin(n * psi) + b * math.cos(n * psi)) for n, a, b in terms)
    # v = −∫₀^ψ w, by quadrature (independent of the closed form)
    xs = np.linspace(0.0, psi, 2001)
    wv = sum(a * np.cos(n * xs) + b * np.sin(n * xs) for n, a, b in terms)
    v = -np.trapezoid(wv, xs) if psi != 0 else 0.0
    mu = -math.atan((dw - v) / r_m)
    phi = psi * (des["z_circ"] - des["z_flex"]) / des["z_circ"]
    rho = math.hypot(r_m + w, v)
    th = phi + math.atan2(v, r_m + w)
    return np.array([-rho * math.sin(th), rho * math.cos(th)]), phi + mu, r_m


def place_flex(pts_gear, des, psi):
    """Flexspline gear-frame points → circular spline frame."""
    o, rot, r_m = placement(des, psi)
    return _rot(pts_gear - np.array([0.0, r_m]), rot) + o


def clearances(des, psi, corners_only=False):
    """Brute-force h_RG, h_GR and gap [mm] at one ψ."""
    f_pts, f_tips = flex_outline(des)
    c_pts, c_tips = circ_outline(des)
    g = gear(des)
    o, rot, r_m = placement(des, psi)
    centre = _rot(np.array([[0.0, -r_m]]), rot)[0] + o
    f_cs = place_flex(f_pts, des, psi)
    tips_cs = place_flex(f_tips, des, psi)
    f_line = shapely.LineString(f_cs)
    # flexspline body: the tooth closed through its centre, plus the rim disc below the root circle
    f_wedge = shapely.Polygon(np.vstack([f_cs, centre[None]]))
    f_body = (f_wedge, centre, g["r_fr"])
    c_line = shapely.LineString(c_pts)
    th0, th1 = -2.5 * g["p_g"], 2.5 * g["p_g"]
    outer = _arc(g["r_fg"] + 20 * des["module"], th1, th0, 400)
    c_body = shapely.Polygon(np.vstack([c_pts, outer]))

    def sd(points, line, body):
        d = shapely.distance(shapely.points(points), line)
        if isinstance(body, tuple):
            wedge, c0, r_root = body
            inside = shapely.contains_xy(wedge, points[:, 0], points[:, 1]) | (
                np.hypot(*(points - c0).T) < r_root)
        else:
            inside = shapely.contains_xy(body, points[:, 0], points[:, 1])
        return np.where(inside, -d, d)

    h_rg = sd(tips_cs, c_line, c_body).min()
    h_gr = sd(c_tips, f_line, f_body).min()
    if corners_only:
        return h_rg, h_gr, None
    # whole outlines; only the part of the circular spline near the tooth can matter
    c_near, _ = circ_outline(des, spaces=range(-1, 2))
    gap = min(sd(f_cs, c_line, c_body).min(), sd(c_near, f_line, f_body).min())
    return h_rg, h_gr, gap
