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
    """Tooth 0 of the flexspline in its gear frame: (outline points from −3 to +3 pitches, the root
    circle continuing beyond ± half a pitch; tip corners; the slice of the points of tooth 0's own
    outline, ± half a pitch)."""
    g = gear(des)
    r_lo = max(g["r_fr"], g["r_br"])
    left = _involute_left(g["r_br"], g["b_r"], r_lo, g["r_ar"], N_FLANK)   # foot → tip
    tip_l = left[-1]
    foot_l = left[0]
    pieces = []
    # right side, from −half pitch: root arc, (radial line), flank up
    th_foot = _angle(foot_l)
    # the root circle runs on beyond ± half a pitch (the rim; 3 pitches each way cover every point of
    # the circular spline that the clearances look at)
    pieces.append(_arc(g["r_fr"], -6 * g["hp"], -g["hp"], 6 * N_ARC))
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
    n_tooth = sum(len(x) for x in pieces) - 6 * N_ARC
    pieces.append(_arc(g["r_fr"], g["hp"], 6 * g["hp"], 6 * N_ARC))
    pts = np.concatenate(pieces)
    return pts, np.array([tip_l, _mirror(tip_l[None])[0]]), slice(6 * N_ARC, 6 * N_ARC + n_tooth)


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
    o, rot = np.array([-rho * math.sin(th), rho * math.cos(th)]), phi + mu
    # an engagement off its nominal place: turned about the circular spline's centre, then moved
    turn = des.get("cs_turn", 0.0)
    if turn or des.get("cs_shift", (0.0, 0.0)) != (0.0, 0.0):
        o = _rot(o[None], turn)[0] + np.asarray(des.get("cs_shift", (0.0, 0.0)), dtype=float)
        rot = rot + turn
    return o, rot, r_m


def place_flex(pts_gear, des, psi):
    """Flexspline gear-frame points → circular spline frame."""
    o, rot, r_m = placement(des, psi)
    return _rot(pts_gear - np.array([0.0, r_m]), rot) + o


def unplace_flex(pts_circ, des, psi):
    """Circular spline frame points → flexspline gear frame."""
    o, rot, r_m = placement(des, psi)
    return _rot(pts_circ - o, -rot) + np.array([0.0, r_m])


def _segments(pts):
    return shapely.linestrings(np.stack([pts[:-1], pts[1:]], axis=1))


def _nearest(tree, pts):
    _, dist = tree.query_nearest(shapely.points(pts), return_distance=True, all_matches=False)
    return dist


class Brute:
    """The polygons of one design, built once in their own gear frames; clearances at any ψ by moving
    points only (flexspline points into the circular spline frame and back)."""

    def __init__(self, des):
        self.des = des
        g = self.g = gear(des)
        self.f_pts, self.f_tips, own = flex_outline(des)
        self.f_own = self.f_pts[own]
        c_all, self.c_tips = circ_outline(des)
        self.c_near, _ = circ_outline(des, spaces=range(-1, 2))
        self.f_line = shapely.LineString(self.f_pts)
        self.f_wedge = shapely.Polygon(np.vstack([self.f_own, [[0.0, 0.0]]]))
        self.c_line = shapely.LineString(c_all)
        outer = _arc(g["r_fg"] + 20 * des["module"], 2.5 * g["p_g"], -2.5 * g["p_g"], 400)
        self.c_body = shapely.Polygon(np.vstack([c_all, outer]))
        for geom in (self.f_wedge, self.c_body):
            shapely.prepare(geom)
        # exact point-to-polyline distance through a search tree over the polyline's segments
        self.f_tree = shapely.STRtree(_segments(self.f_pts))
        self.c_tree = shapely.STRtree(_segments(c_all))

    def sd_circ(self, pts):
        """Signed distance of circular-spline-frame points to the circular spline's material."""
        d = _nearest(self.c_tree, pts)
        return np.where(shapely.contains_xy(self.c_body, pts[:, 0], pts[:, 1]), -d, d)

    def sd_flex(self, pts):
        """Signed distance of flexspline-gear-frame points to tooth 0's outline (inside: the tooth and
        the rim disc below the root circle)."""
        d = _nearest(self.f_tree, pts)
        inside = shapely.contains_xy(self.f_wedge, pts[:, 0], pts[:, 1]) | (
            np.hypot(pts[:, 0], pts[:, 1]) < self.g["r_fr"])
        return np.where(inside, -d, d)

    def h_rg(self, psi):
        return self.sd_circ(place_flex(self.f_tips, self.des, psi)).min()

    def h_gr(self, psi):
        return self.sd_flex(unplace_flex(self.c_tips, self.des, psi)).min()

    def gap(self, psi):
        return min(self.sd_circ(place_flex(self.f_own, self.des, psi)).min(),
                   self.sd_flex(unplace_flex(self.c_near, self.des, psi)).min(),
                   self.h_gr(psi))

    def clearances(self, psi):
        return self.h_rg(psi), self.h_gr(psi), self.gap(psi)


def gap_shifted(des, psi, turn, sx, sy):
    """Brute-force gap [mm] at one ψ with the tooth frame turned by ``turn`` about the circular
    spline's centre and moved by (sx, sy)."""
    return Brute({**des, "cs_turn": turn, "cs_shift": (sx, sy)}).gap(psi)


def clearances(des, psi):
    """Brute-force h_RG, h_GR and gap [mm] at one ψ."""
    return Brute(des).clearances(psi)


# ----------------------------------------------------------------------------- flank gaps (backlash)

N_FLANK_GAP = 4000   # vertices per flank for the flank-to-flank distance


def flank_lines(des, psi=0.0, n=N_FLANK_GAP):
    """The involute flank pieces of each side, (left, right), as pairs of dense polylines in the
    circular spline frame: flexspline tooth 0's flank from max(r_fR, r_bR) to r_aR (placed at ψ) and
    space 0's flank from r_aG to r_fG. Tip lands, root arcs and radial lines are left out."""
    g = gear(des)
    flex = _involute_left(g["r_br"], g["b_r"], max(g["r_fr"], g["r_br"]), g["r_ar"], n)
    circ = _involute_left(g["r_bg"], g["b_g"], g["r_ag"], g["r_fg"], n)
    return [(place_flex(flex, des, psi), circ),
            (place_flex(_mirror(flex), des, psi), _mirror(circ))]


def flank_gaps(des, psi=0.0):
    """(left, right) Euclidean distances [mm] between the two flank polylines of each side
    (:func:`flank_lines`), and whether the polylines of any side cross (then the distance is 0 and
    says nothing of the overlap)."""
    out, cross = [], False
    for f, c in flank_lines(des, psi):
        a, b = shapely.LineString(f), shapely.LineString(c)
        cross |= bool(a.intersects(b))
        out.append(float(a.distance(b)))
    return out, cross


def backlash_hand(des):
    """Flank backlash [mm] at ψ = 0 for a wave generator symmetric about its major axis: there the
    flexspline is a rigid gear whose centre lies w0 from the circular spline's on the tooth axis.
    Along the common normal of each side (a common tangent of the base circles, at γ from the tooth
    axis, cos γ = (r_bG − r_bR) / w0) the flanks lie r_bG β_bG − r_bR β_bR − (r_bG − r_bR) inv γ
    apart: the gear pair's normal backlash; twice that for both sides (2 m (ξ_G − ξ_R) sin α0 at
    w0 = m with Z_G − Z_R = 2). None where that line does not meet both flanks within their radial
    ranges (the line touches the base circles at rolls β_b + γ of each flank)."""
    g = gear(des)
    k = g["r_bg"] - g["r_br"]
    if k >= des["w0"]:
        return None
    gam = math.acos(k / des["w0"])
    roll_len = lambda r, r_b: math.sqrt(max(r * r - r_b * r_b, 0.0))
    l_g, l_r = g["r_bg"] * (g["b_g"] + gam), g["r_br"] * (g["b_r"] + gam)
    if not (roll_len(g["r_ag"], g["r_bg"]) <= l_g <= roll_len(g["r_fg"], g["r_bg"])
            and roll_len(max(g["r_fr"], g["r_br"]), g["r_br"]) <= l_r <= roll_len(g["r_ar"], g["r_br"])):
        return None
    return 2.0 * (g["r_bg"] * g["b_g"] - g["r_br"] * g["b_r"] - k * _inv(gam))


# (ξ_R, ξ_G, α0 [deg], Z_R): both signs of ξ_G − ξ_R, the article's case C first
HAND_PAIRS = [(1.0, -0.3, 20, 200), (0.3, 0.7, 20, 200), (0.5, 0.2, 20, 200), (0.0, 0.5, 20, 100),
              (0.8, 0.1, 20, 100), (1.0, -0.3, 30, 200), (0.3, 0.7, 30, 200), (0.8, 0.1, 30, 100)]


def hand_pairs(m=0.2):
    """The HAND_PAIRS as designs at w0 = m (dicts), each with 2 m (ξ_G − ξ_R) sin α0 [mm]: the flank
    backlash of MODEL.md §3 there (the normal backlash of the equivalent rigid gear pair at its
    standard centre distance; :func:`backlash_hand` with γ = α0)."""
    out = []
    for xr, xg, a0, z in HAND_PAIRS:
        des = dict(z_flex=z, z_circ=z + 2, module=m, pressure_angle=math.radians(a0), x_flex=xr,
                   x_circ=xg, w0=m, waves=2)
        out.append((des, 2 * m * (xg - xr) * math.sin(math.radians(a0))))
    return out
