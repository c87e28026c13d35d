"""An independent brute-force clearance geometry for the tests: dense polygons of both outlines, built
from MODEL.md §1 with a Cartesian involute (not the closed-form half-angle of the product), placed by
the kinematics of §2 written again here (first-order, §2.2) or by the brute-force exact kinematics of
tests/polygon_kinematics.py (§2.1), and signed point-to-polyline distances from shapely.

Nothing here imports ``kernels``; the design is a plain dict of floats (lengths mm, angles rad), with
the model under the keys of kernels.model.Design: "kinematics" ("exact", the default, or
"first-order"), "cam" ("cosine", the default, or "ellipse") and "cam_offset" [mm] (ellipse only).
"""
from __future__ import annotations

import functools
import math

import numpy as np
import shapely
from scipy.spatial import cKDTree

import polygon_kinematics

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


def _involute_chord_error(r_b, r_from, r_to, n, sub=16):
    """Largest distance [mm] of the true involute from the chords of :func:`_involute_left`'s polyline
    (the same vertices; ``sub`` points of the curve inside each chord)."""
    t0 = math.sqrt(max(r_from**2 / r_b**2 - 1, 0.0))
    t1 = math.sqrt(r_to**2 / r_b**2 - 1)
    s = np.linspace(0.0, 1.0, n)
    t = np.sqrt(t0**2 + (t1**2 - t0**2) * s)
    f = np.linspace(0.0, 1.0, sub + 2)[1:-1]
    tt = t[:-1, None] + (t[1:] - t[:-1])[:, None] * f[None, :]
    pt = lambda u: np.stack([r_b * (np.cos(u) + u * np.sin(u)), r_b * (np.sin(u) - u * np.cos(u))], -1)
    a, b, c = pt(t[:-1])[:, None, :], pt(t[1:])[:, None, :], pt(tt)
    ab = b - a
    cross = ab[..., 0] * (c - a)[..., 1] - ab[..., 1] * (c - a)[..., 0]
    return float(np.max(np.abs(cross) / np.hypot(ab[..., 0], ab[..., 1])))


def _arc_chord_error(r, span, n):
    """Sagitta [mm] of the chords of an arc of radius r over ``span`` rad with n vertices."""
    return r * (1.0 - math.cos(abs(span) / (2 * (n - 1))))


def discretisation_error(des):
    """(ε_flex, ε_circ) [mm]: the largest distance of either outline's true curves (MODEL.md §1) from
    the chords of its polyline (:func:`flex_outline`, :func:`circ_outline`). Every vertex lies on the
    true curve, so the polyline and the curve are within ε of each other (Hausdorff): a distance from a
    point to the polyline differs from the distance to the true outline by at most ε of that outline.
    Hence h_RG (exact corners to the circular spline) is within ε_circ, h_GR within ε_flex, and the
    distance between bodies that are apart (the distance between two polylines is attained at a vertex
    of one of them, which is what :meth:`Brute.gap` takes) within ε_flex + ε_circ, placement aside."""
    g = gear(des)
    r_lo = max(g["r_fr"], g["r_br"])
    tip_l = _involute_left(g["r_br"], g["b_r"], r_lo, g["r_ar"], 2)
    th_tip, th_foot = _angle(tip_l[-1]), _angle(tip_l[0])
    e_flex = max(_involute_chord_error(g["r_br"], r_lo, g["r_ar"], N_FLANK),
                 _arc_chord_error(g["r_ar"], 2 * th_tip, N_ARC),
                 _arc_chord_error(g["r_fr"], g["hp"] - th_foot, N_ARC),
                 _arc_chord_error(g["r_fr"], 5 * g["hp"], 6 * N_ARC))
    left = _involute_left(g["r_bg"], g["b_g"], g["r_ag"], g["r_fg"], 2)
    t_ag, t_fg = _angle(left[0]), _angle(left[-1])
    e_circ = max(_involute_chord_error(g["r_bg"], g["r_ag"], g["r_fg"], N_FLANK),
                 _arc_chord_error(g["r_ag"], g["p_g"] / 2 - t_ag, N_ARC // 2),
                 _arc_chord_error(g["r_fg"], 2 * t_fg, N_ARC))
    return e_flex, e_circ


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


KINEMATICS = ("exact", "first-order")


@functools.lru_cache(maxsize=256)
def _exact_brute(cam, waves, w0, r_m, cam_offset, harmonics):
    """The brute-force exact kinematics of one wave generator (built once: about 0.2 s)."""
    return polygon_kinematics.Brute(dict(cam=cam, waves=waves, w0=w0, r_m=r_m, cam_offset=cam_offset,
                                         harmonics=list(harmonics)))


def wave_generator(des):
    """The brute force of tests/polygon_kinematics.py for the design's wave generator (exact
    kinematics): cam, n_w, w0, r_m, cam offset and the extra harmonics (n, a_n, b_n) added to the
    nominal curve's polar radius; cached per wave generator."""
    r_m = des.get("neutral_radius") or des["module"] * des["z_flex"] / 2
    harm = tuple((int(n), float(a), float(b)) for n, a, b in des.get("harmonics", ()))
    return _exact_brute(des.get("cam", "cosine"), int(des["waves"]), float(des["w0"]), float(r_m),
                        float(des.get("cam_offset", 0.0)), harm)


def placement(des, psi):
    """Origin and rotation of the tooth frame of tooth 0 in the circular spline frame (MODEL.md §2):
    (origin (2,) [mm], rotation ψ_t [rad], r_m [mm]).

    des["kinematics"] "exact" (the default): the origin on the deformed neutral curve at the material
    point ψ, ρ = r_m + (ρ − r_m), θ = Φ + (φ_P − ψ), ψ_t = Φ + (φ_N − ψ) (§2.1) with the three terms
    from the brute force (:func:`wave_generator`), for des["cam"] and des["cam_offset"].
    "first-order": Ivanov's linearisation (§2.2) for the cosine cam plus optional harmonics (n, a, b)."""
    kin = des.get("kinematics", "exact")
    if kin not in KINEMATICS:
        raise ValueError(f"unknown kinematics {kin!r}")
    if kin == "exact":
        r_m = des.get("neutral_radius") or des["module"] * des["z_flex"] / 2
        rho_off, tilt, mu = (float(x) for x in wave_generator(des).placement_terms(float(psi)))
        phi = psi * (des["z_circ"] - des["z_flex"]) / des["z_circ"]
        rho, th = r_m + rho_off, phi + tilt
        o, rot = np.array([-rho * math.sin(th), rho * math.cos(th)]), phi + mu
    else:
        if des.get("cam", "cosine") != "cosine" or des.get("cam_offset", 0.0):
            raise ValueError("first-order kinematics takes the cosine cam only")
        o, rot, r_m = _first_order(des, psi)
    return _shift(des, o, rot) + (r_m,)


def _shift(des, o, rot):
    """An engagement off its nominal place: turned about the circular spline's centre, then moved."""
    turn = des.get("cs_turn", 0.0)
    if turn or des.get("cs_shift", (0.0, 0.0)) != (0.0, 0.0):
        o = _rot(o[None], turn)[0] + np.asarray(des.get("cs_shift", (0.0, 0.0)), dtype=float)
        rot = rot + turn
    return o, rot


def _first_order(des, psi):
    """First-order placement (MODEL.md §2.2): (origin, rotation, r_m) before any shift."""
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


def placements(des, psi):
    """:func:`placement` at each ψ of a 1-d array: (origins (k, 2) [mm], rotations (k,) [rad], r_m);
    exact kinematics evaluates the brute force once for the whole array."""
    psi = np.atleast_1d(np.asarray(psi, dtype=float))
    if des.get("kinematics", "exact") != "exact":
        out = [placement(des, float(p)) for p in psi]
        return np.array([o for o, _, _ in out]), np.array([r for _, r, _ in out]), out[0][2]
    r_m = des.get("neutral_radius") or des["module"] * des["z_flex"] / 2
    rho_off, tilt, mu = (np.asarray(x, dtype=float) for x in wave_generator(des).placement_terms(psi))
    phi = psi * (des["z_circ"] - des["z_flex"]) / des["z_circ"]
    rho, th = r_m + rho_off, phi + tilt
    o, rot = np.column_stack([-rho * np.sin(th), rho * np.cos(th)]), phi + mu
    turn = des.get("cs_turn", 0.0)
    if turn or des.get("cs_shift", (0.0, 0.0)) != (0.0, 0.0):
        o = _rot(o, turn) + np.asarray(des.get("cs_shift", (0.0, 0.0)), dtype=float)
        rot = rot + turn
    return o, rot, r_m


def _rot_each(pts, a):
    """pts (p, 2) or (k, p, 2) turned by each angle of a (k,): (k, p, 2) (the rotation of
    :func:`_rot`, the k-th set by a[k])."""
    pts = np.broadcast_to(pts, (len(a),) + np.shape(pts)[-2:])
    c, s = np.cos(a)[:, None], np.sin(a)[:, None]
    x, y = pts[..., 0], pts[..., 1]
    return np.stack([x * c - y * s, x * s + y * c], axis=-1)


def place_flex(pts_gear, des, psi, where=None):
    """Flexspline gear-frame points → circular spline frame (``where``: a placement already made)."""
    o, rot, r_m = placement(des, psi) if where is None else where
    return _rot(pts_gear - np.array([0.0, r_m]), rot) + o


def unplace_flex(pts_circ, des, psi, where=None):
    """Circular spline frame points → flexspline gear frame (``where``: a placement already made)."""
    o, rot, r_m = placement(des, psi) if where is None else where
    return _rot(pts_circ - o, -rot) + np.array([0.0, r_m])


def _segments(pts):
    return shapely.linestrings(np.stack([pts[:-1], pts[1:]], axis=1))


def _nearest(tree, pts):
    _, dist = tree.query_nearest(shapely.points(pts), return_distance=True, all_matches=False)
    return dist


class _Polyline:
    """A polyline's segment tree (exact point-to-polyline distances) with a k-d tree of its vertices
    and its longest segment s: the distance d to the polyline and the distance d_v to the nearest
    vertex satisfy d_v − s/2 ≤ d ≤ d_v (the nearest point of a segment lies within s/2 of one of
    its ends). :meth:`min_signed` uses it to query only the points that can hold the minimum."""

    def __init__(self, pts):
        self.tree = shapely.STRtree(_segments(pts))
        self.kd = cKDTree(pts)
        self.s = float(np.max(np.hypot(*np.diff(pts, axis=0).T)))

    def distance(self, pts):
        return _nearest(self.tree, pts)

    def min_signed(self, pts, inside):
        """min over the points of the signed distance (−d inside, +d outside): the same value as
        taking every point's exact d (a point left out has a lower bound above some point's upper
        bound, so it cannot be the minimum). An upper bound U of the minimum from every 16th point
        (exact) limits the vertex search of the points outside: one whose d_v exceeds U + s/2 is out."""
        sub = slice(None, None, 16)
        d_sub = self.distance(pts[sub])
        upper = float(np.min(np.where(inside[sub], -d_sub, d_sub)))
        dv = np.empty(len(pts))
        dv[inside] = self.kd.query(pts[inside])[0]
        dv[~inside] = self.kd.query(pts[~inside], distance_upper_bound=max(upper, 0.0) + 0.5 * self.s)[0]
        near = np.maximum(dv - 0.5 * self.s, 0.0)
        lo = np.where(inside, -dv, near)
        hi = np.where(inside, -near, dv)
        cand = lo <= hi.min()
        d = self.distance(pts[cand])
        return float(np.min(np.where(inside[cand], -d, d)))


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
        self.f_poly = _Polyline(self.f_pts)
        self.c_poly = _Polyline(c_all)
        self.f_tree, self.c_tree = self.f_poly.tree, self.c_poly.tree

    def _in_circ(self, pts):
        return shapely.contains_xy(self.c_body, pts[:, 0], pts[:, 1])

    def _in_flex(self, pts):
        return shapely.contains_xy(self.f_wedge, pts[:, 0], pts[:, 1]) | (
            np.hypot(pts[:, 0], pts[:, 1]) < self.g["r_fr"])

    def sd_circ(self, pts):
        """Signed distance of circular-spline-frame points to the circular spline's material."""
        d = _nearest(self.c_tree, pts)
        return np.where(self._in_circ(pts), -d, d)

    def sd_flex(self, pts):
        """Signed distance of flexspline-gear-frame points to tooth 0's outline (inside: the tooth and
        the rim disc below the root circle)."""
        d = _nearest(self.f_tree, pts)
        return np.where(self._in_flex(pts), -d, d)

    def h_rg(self, psi):
        return self.sd_circ(place_flex(self.f_tips, self.des, psi)).min()

    def h_gr(self, psi):
        return self.sd_flex(unplace_flex(self.c_tips, self.des, psi)).min()

    def h_rg_sweep(self, psi):
        """h_RG [mm] at each ψ of a 1-d array (one placement and one query for all)."""
        o, rot, r_m = placements(self.des, psi)
        pts = (_rot_each(self.f_tips - np.array([0.0, r_m]), rot) + o[:, None, :]).reshape(-1, 2)
        return self.sd_circ(pts).reshape(len(rot), -1).min(axis=1)

    def h_gr_sweep(self, psi):
        """h_GR [mm] at each ψ of a 1-d array."""
        o, rot, r_m = placements(self.des, psi)
        pts = (_rot_each(self.c_tips[None] - o[:, None, :], -rot) + np.array([0.0, r_m])).reshape(-1, 2)
        return self.sd_flex(pts).reshape(len(rot), -1).min(axis=1)

    def gap(self, psi):
        where = placement(self.des, psi)
        fp = place_flex(self.f_own, self.des, psi, where)
        cp = unplace_flex(self.c_near, self.des, psi, where)
        return min(self.c_poly.min_signed(fp, self._in_circ(fp)),
                   self.f_poly.min_signed(cp, self._in_flex(cp)),
                   self.sd_flex(unplace_flex(self.c_tips, self.des, psi, where)).min())

    def clearances(self, psi):
        return self.h_rg(psi), self.h_gr(psi), self.gap(psi)


def clearance_bound(des, psi, origin, rotation):
    """Bound [mm] on the difference between a brute-force clearance at ψ and the exact clearance of
    the same outlines placed at ``origin`` (2,) [mm] and ``rotation`` [rad] (another program's
    placement): the chord errors ε_flex + ε_circ (:func:`discretisation_error`) plus the largest
    relative move of the bodies, |ΔO| + L |Δψ_t|, where L is the largest distance from the tooth
    frame's origin of a vertex either body uses (tooth 0 within ± half a pitch, the circular spline
    around spaces −1 … +1, as placed by :func:`placement` at ψ)."""
    o, rot, r_m = placement(des, psi)
    flex, _, own = flex_outline(des)
    near, _ = circ_outline(des, spaces=range(-1, 2))
    lever = max(np.hypot(*(flex[own] - np.array([0.0, r_m])).T).max(), np.hypot(*(near - o).T).max())
    d_rot = abs(math.remainder(rotation - rot, 2 * math.pi))
    return sum(discretisation_error(des)) + float(np.hypot(*(np.asarray(origin) - o))) + lever * d_rot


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
