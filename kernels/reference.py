"""Float64 NumPy reference of the clearance model (MODEL.md §2, §3), vectorised over designs and ψ.

Every function here is small and named so that the Warp and OpenCL kernels translate it one for one.
Per-design quantities are arrays of shape (n, 1); ψ arrays are (n, k) or (1, k); candidate points add
a trailing axis. Lengths in mm, angles in rad.

Clearances are signed Euclidean distances: positive is a gap, negative is interference (minus the
depth of the point below the boundary of the body it is inside).

* ``sd_circ``: signed distance from a point (polar, circular spline frame) to the circular spline's
  material; ``sd_flex``: from a point (polar, flexspline gear frame) to flexspline tooth 0 on its rim
  (flanks, tip land, root circle; within ± half a pitch this is tooth 0's outline with its root arcs).
* h_RG(ψ) = min of ``sd_circ`` over the flexspline tooth's two tip corners.
* h_GR(ψ) = min of ``sd_flex`` over the six tip corners of the circular spline around spaces −1, 0, +1.
* gap(ψ) = min( min over tooth 0's outline (± half a pitch) of ``sd_circ``, min over the circular
  spline's outline around spaces −1, 0, +1 (± 1.5 pitches) of ``sd_flex`` ): for disjoint bodies the distance between them, for overlapping ones minus the deepest
  penetration of either outline into the other body. It is found exactly (for disjoint bodies) from a
  finite set of candidate points: every end of every piece of both outlines, the points where a common
  normal of two pieces meets them (common tangents of the two base circles for flank against flank;
  the line of centres for arc against arc; a radial line below the base circle against a flank). No
  other pair of pieces can have a common normal (MODEL.md §3 and the README's note on the model).
* backlash = left + right flank gap at ψ = 0 (``flank_side_gap``): each the signed distance between
  the two involute flank pieces of that side only (common normal, flank end points), so that a tip
  embedded radially in the other rim is not counted again (MODEL.md §3).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import kinematics as K
from . import model as M
# the reductions over the cycle (kernels/cycle.py), reference names too
from .cycle import (DEEP_STRIDE, GOLDEN, HALF_, INF, PRUNE_MARGIN, engaged_measure,  # noqa: F401
                    deep_ceiling, golden_iterations, golden_section, group_bounds, group_runs,
                    lipschitz_bound, local_minima, mirror_half, pruned_golden, refine_candidates,
                    refine_gap, refine_minimum, sweep_grid, wrap_angle_period)
from .cycle import interval_bounds  # noqa: F401

TWO_PI = 2.0 * math.pi
DEEP_ITERATIONS = 28   # golden-section steps along an outline piece (bracket shrinks to 1.4e-6 of it)


# --------------------------------------------------------------------------- small geometry helpers

def wrap_angle(a):
    """Angle reduced to [−π, π]."""
    return a - TWO_PI * np.round(a / TWO_PI)


def point_distance(d, a, r, t):
    """Distance between polar points (d, a) and (r, t) about the same centre, written so that it does
    not cancel when d ≈ r: √((d − r)² + 4 d r sin²((a − t)/2))."""
    s = np.sin(0.5 * (a - t))
    return np.sqrt((d - r) ** 2 + 4.0 * d * r * s * s)


def involute_polar(roll, r_b, beta_b):
    """Polar (r, half angle) of the involute point of roll angle ``roll`` (= tan α) whose base point is
    at half angle β_b: r = r_b √(1 + roll²), angle = β_b − (roll − atan roll)."""
    return r_b * np.sqrt(1.0 + roll * roll), beta_b - (roll - np.arctan(roll))


def roll_involute(d, r_b):
    """inv(arccos(r_b / d)) = t − atan t with t = tan α = √((d − r_b)(d + r_b)) / r_b, for d ≥ r_b
    (0 below): the value of model.inv_arccos(r_b / d), written without its cancellation (float32
    kernels translate this line for line). With u = tan(α/2) = t / (1 + √(1 + t²)):
    t − atan t = t³ / (1 + √(1 + t²))² + 2 (u − atan u), and (u − atan u)/u³ is the series
    1/3 − u²/5 + u⁴/7 − … (terms to u²⁶; u ≤ tan 23.5° where the input rules allow α ≤ 47°; the terms left
    out are below 1e-15 of the value up to α = 35°, 1.4e-12 at 47°: tests/test_reference.py)."""
    t = np.sqrt(np.maximum((d - r_b) * (d + r_b), 0.0)) / r_b
    q = 1.0 + np.sqrt(1.0 + t * t)
    u = t / q
    u2 = u * u
    ser = 1.0 / 29.0
    for k in range(27, 1, -2):          # Horner: 1/27 − u² (1/29), …, down to 1/3
        ser = 1.0 / k - u2 * ser
    return t * t * t / (q * q) + 2.0 * u * u2 * ser


def flank_distance(d, a, r_b, beta_b, l_lo, l_hi):
    """Distance from the polar point (d, a ≥ 0) to an involute flank |θ| = τ(r) whose roll lengths run
    over [l_lo, l_hi], along the flank's normal (tangent to the base circle): r_b |a − τ(d)|. Returns
    (distance or +inf where the normal's foot falls off the flank, δ = a − τ(d)); δ > 0 is outside the
    external-tooth shape. τ(d) = β_b − roll_involute(d, r_b)."""
    delta = a - (beta_b - roll_involute(d, r_b))
    l_d = np.sqrt(np.maximum((d - r_b) * (d + r_b), 0.0))
    l_foot = l_d - r_b * delta
    ok = (d > r_b) & (l_foot >= l_lo) & (l_foot <= l_hi)
    return np.where(ok, r_b * np.abs(delta), INF), delta


def arc_distance(d, a, r, a_lo, a_hi):
    """Distance from (d, a) to the arc of radius r over half angles [a_lo, a_hi] when a lies in that
    range (|d − r|), else +inf (its ends are counted as corners)."""
    return np.where((a >= a_lo) & (a <= a_hi), np.abs(d - r), INF)


# --------------------------------------------------------------------------- signed distances

def sd_circ(d, theta, g):
    """Signed distance [mm] from the point at polar (d, θ) in the circular spline frame to the circular
    spline's material: > 0 in the air (inside a tooth space or inside the tip circle), < 0 inside.
    θ is reduced to the nearest space, and by the mirror symmetries of the gear the nearest boundary
    point lies in the half space 0 ≤ θ' ≤ π/Z_G."""
    p = g.pitch_g
    a = np.abs(theta - p * np.round(theta / p))
    dist, delta = flank_distance(d, a, g.r_bg, g.beta_bg, g.l_ag, g.l_fg)
    dist = np.minimum(dist, point_distance(d, a, g.r_ag, g.tau_ag))   # tip corner
    dist = np.minimum(dist, point_distance(d, a, g.r_fg, g.tau_fg))   # root corner
    dist = np.minimum(dist, arc_distance(d, a, g.r_fg, 0.0, g.tau_fg))    # root arc
    dist = np.minimum(dist, arc_distance(d, a, g.r_ag, g.tau_ag, INF))    # tip land
    inside = (d >= g.r_fg) | ((d >= g.r_ag) & (delta >= 0.0))
    return np.where(inside, -dist, dist)


def sd_flex(d, phi, g):
    """Signed distance [mm] from the point at polar (d, φ) in the flexspline gear frame (centre at the
    origin, tooth 0 along +y) to flexspline tooth 0 on its rim: the body is the tooth (flanks, tip land,
    radial lines below the base circle where the base circle lies above the root circle) and the disc
    inside the root circle; > 0 outside. Within ± half a pitch of the tooth axis this is the distance to
    the outline with root arcs out to ± π/Z_R; beyond, the root circle continues (a sign rule that
    stays continuous: a point can only change sign by crossing the boundary)."""
    a = np.abs(phi)
    dist, delta = flank_distance(d, a, g.r_br, g.beta_br, g.l_lo, g.l_ar)
    dist = np.minimum(dist, point_distance(d, a, g.r_ar, g.tau_ar))   # tip corner
    dist = np.minimum(dist, point_distance(d, a, g.r_lo, g.tau_lo))   # foot of the involute
    dist = np.minimum(dist, arc_distance(d, a, g.r_ar, 0.0, g.tau_ar))    # tip land
    # radial line at angle β_bR from r_fR up to r_bR (only where r_bR > r_fR)
    has_line = g.r_br > g.r_fr
    along = d * np.cos(a - g.beta_br)
    across = np.abs(d * np.sin(a - g.beta_br))
    dist = np.minimum(dist, np.where(has_line & (along >= g.r_fr) & (along <= g.r_br), across, INF))
    dist = np.minimum(dist, point_distance(d, a, g.r_fr, g.tau_lo))   # root corner
    dist = np.minimum(dist, arc_distance(d, a, g.r_fr, g.tau_lo, np.pi))  # root circle (the rim)
    inside = (d < g.r_fr) | ((d <= g.r_ar) & np.where(d > g.r_br, delta <= 0.0, a <= g.beta_br))
    return np.where(inside, -dist, dist)


# --------------------------------------------------------------------------- kinematics

def wave_displacement(psi, terms):
    """Radial displacement w(ψ), tangential displacement v(ψ) = −∫₀^ψ w dψ and w'(ψ) [mm] of the
    neutral curve for w(ψ) = Σ a_n cos nψ + b_n sin nψ."""
    w = v = dw = 0.0
    for n, a, b in terms:
        c, s = np.cos(n * psi), np.sin(n * psi)
        w = w + a * c + b * s
        v = v - (a * s + b * (1.0 - c)) / n
        dw = dw + n * (b * c - a * s)
    return w, v, dw


def rim_rotation(dw, v, r_m):
    """μ(ψ) = −atan((w' − v) / r_m): rotation of the rim normal from the radius (inextensible rim)."""
    return -np.arctan((dw - v) / r_m)


@dataclass
class Placement:
    """Where the tooth frame of tooth 0 sits in the circular spline frame: origin (ox, oy) at polar
    (ρ, θ), frame rotation ψ_t (cosine ct, sine st); and, for transforms without cancellation,
    rho_off = ρ − r_m, th = θ, dl = ψ_t − θ with its cosine cd and sine sd."""
    ox: np.ndarray
    oy: np.ndarray
    ct: np.ndarray
    st: np.ndarray
    psi_t: np.ndarray
    rho_off: np.ndarray
    th: np.ndarray
    dl: np.ndarray
    cd: np.ndarray
    sd: np.ndarray

    def expand(self) -> "Placement":
        """The same placement with a trailing axis (for candidate points)."""
        return Placement(*[np.asarray(getattr(self, f))[..., None] for f in self.__dataclass_fields__])

    def take(self, idx) -> "Placement":
        """The placement of the entries ``idx`` (any NumPy index of its arrays)."""
        return Placement(*[np.asarray(getattr(self, f))[idx] for f in self.__dataclass_fields__])


def tooth_placement(psi, terms, r_m, z_r, z_g):
    """Tooth frame of tooth 0 at cycle position ψ (circular spline fixed): ρ, θ and ψ_t of MODEL.md §2."""
    w, v, dw = wave_displacement(psi, terms)
    phi = psi * (z_g - z_r) / z_g
    rad = r_m + w
    rho = np.sqrt(rad * rad + v * v)
    tilt = np.arctan2(v, rad)
    th = phi + tilt
    mu = rim_rotation(dw, v, r_m)
    psi_t = phi + mu
    dl = mu - tilt                                  # ψ_t − θ
    return Placement(-rho * np.sin(th), rho * np.cos(th), np.cos(psi_t), np.sin(psi_t), psi_t,
                     w + v * v / (rho + rad),       # ρ − r_m without cancellation
                     th, dl, np.cos(dl), np.sin(dl))


def exact_placement(psi, kin, r_m, z_r, z_g):
    """Tooth frame of tooth 0 at cycle position ψ under exact inextensible kinematics (MODEL.md §2.1):
    ρ = r_m + R(ψ), θ = Φ + T(ψ), ψ_t = Φ + N(ψ) from the wave generator's series ``kin``
    (kernels.kinematics.ExactKinematics of the batch; :func:`kernels.kinematics.placement_terms`)."""
    rho_off, tilt, mu = K.placement_terms(kin, psi)
    phi = psi * (z_g - z_r) / z_g
    rho = r_m + rho_off
    th = phi + tilt
    psi_t = phi + mu
    dl = mu - tilt                                  # ψ_t − θ
    return Placement(-rho * np.sin(th), rho * np.cos(th), np.cos(psi_t), np.sin(psi_t), psi_t,
                     rho_off, th, dl, np.cos(dl), np.sin(dl))


def shift_placement(pl, turn, sx, sy, r_m):
    """The placement turned by ``turn`` [rad] about the circular spline's centre, then moved by
    (sx, sy) [mm] in the (turned) circular spline frame: the tooth of one engagement seen from the space
    it engages when that space is off its nominal place (pitch error) and the circular spline's centre is
    off the wave generator's axis (eccentricity). Formed in the frame turned by θ, where the origin is
    (0, ρ), without cancellation; zero turn and shift give back the same numbers."""
    th = pl.th + turn
    psi_t = pl.psi_t + turn
    c, s = np.cos(th), np.sin(th)
    xt = c * sx + s * sy                      # the shift in the frame turned by θ
    yt = c * sy - s * sx
    rho = r_m + pl.rho_off
    yy = rho + yt
    rho2 = np.hypot(xt, yy)
    rho_off = pl.rho_off + (xt * xt + yt * (rho + yy)) / (rho2 + rho)
    dth = np.arctan2(-xt, yy)
    th2 = th + dth
    dl = pl.dl - dth
    return Placement(-rho2 * np.sin(th2), rho2 * np.cos(th2), np.cos(psi_t), np.sin(psi_t), psi_t,
                     rho_off, th2, dl, np.cos(dl), np.sin(dl))


def flex_to_circ(r, ang, pl, r_m):
    """Polar (r, ang) in the flexspline gear frame → polar (d, θ) in the circular spline frame:
    p_G = R(ψ_t) p_R + O, evaluated in the frame turned by θ (where O is (0, ρ) and the tooth frame is
    turned by ψ_t − θ), with d = r_m + (d − r_m) formed from small terms only."""
    s = np.sin(0.5 * ang)
    xr = -r * np.sin(ang)
    yr = (r - r_m) - 2.0 * r * s * s          # r cos(ang) − r_m without cancellation
    x = pl.cd * xr - pl.sd * yr               # in the frame turned by θ: (x, ρ + y)
    y = pl.sd * xr + pl.cd * yr
    rho = r_m + pl.rho_off
    yy = rho + y
    d0 = np.hypot(x, yy)
    d = r_m + (pl.rho_off + (x * x + y * (rho + yy)) / (d0 + rho))   # d − ρ = (x² + y(2ρ + y))/(d + ρ)
    return d, pl.th + np.arctan2(-x, yy)


def circ_to_flex(r, ang, pl, r_m):
    """Polar (r, ang) in the circular spline frame → polar (d, φ) in the flexspline gear frame:
    R(−ψ_t)(p_G − O) + (0, r_m), formed without cancellation (p_G − O in the frame turned by θ)."""
    bt = ang - pl.th
    s = np.sin(0.5 * bt)
    dx = -r * np.sin(bt)
    dy = ((r - r_m) - pl.rho_off) - 2.0 * r * s * s
    xr = pl.cd * dx + pl.sd * dy
    yr = -pl.sd * dx + pl.cd * dy              # tooth frame; gear frame y = r_m + yr
    yy = r_m + yr
    d0 = np.hypot(xr, yy)
    return r_m + (xr * xr + yr * (r_m + yy)) / (d0 + r_m), np.arctan2(-xr, yy)


def flex_centre(pl, r_m):
    """Centre of the flexspline gear frame (the virtual centre of tooth 0) in the circular spline
    frame: O + r_m (sin ψ_t, −cos ψ_t), formed in the frame turned by θ."""
    h = np.sin(0.5 * pl.dl)
    cx = r_m * pl.sd                           # turned frame: (r_m sin δ, ρ − r_m cos δ)
    cy = pl.rho_off + 2.0 * r_m * h * h
    c, sn = np.cos(pl.th), np.sin(pl.th)
    return c * cx - sn * cy, sn * cx + c * cy


# --------------------------------------------------------------------------- candidate points

def _stack(*cols):
    return np.stack(np.broadcast_arrays(*cols), axis=-1)


def flex_tip_corners(g):
    """The two tip corners of the flexspline tooth, polar in its gear frame, with their side (+1 left)."""
    return _stack(g.r_ar, g.r_ar), _stack(g.tau_ar, -g.tau_ar), np.array([1, -1])


def circ_tip_corners(g):
    """The six tip corners of the circular spline around spaces −1, 0, +1 (polar, its frame)."""
    rs, angs, side = [], [], []
    for j in (-1, 0, 1):
        for sgn in (1, -1):
            rs.append(g.r_ag)
            angs.append(j * g.pitch_g + sgn * g.tau_ag)
            side.append(sgn if j == 0 else 0)
    return _stack(*rs), _stack(*angs), np.array(side)


FLEX_TIP_CANDIDATES = [0, 1]                 # positions of the tip corners among the candidates
CIRC_TIP_CANDIDATES = [0, 2, 4, 6, 8, 10]


def flex_outline_corners(g):
    """Every end of every piece of the flexspline outline: tip corners, feet of the involutes, root
    corners, ends of the root arcs (polar, gear frame) and their sides."""
    r = _stack(g.r_ar, g.r_ar, g.r_lo, g.r_lo, g.r_fr, g.r_fr, g.r_fr, g.r_fr)
    a = _stack(g.tau_ar, -g.tau_ar, g.tau_lo, -g.tau_lo, g.tau_lo, -g.tau_lo, g.hp_r, -g.hp_r)
    return r, a, np.array([1, -1, 1, -1, 1, -1, 0, 0])


def circ_outline_corners(g):
    """Tip and root corners of the circular spline around spaces −1, 0, +1 (polar, its frame)."""
    rs, angs, side = [], [], []
    for j in (-1, 0, 1):
        for sgn in (1, -1):
            for r, t in ((g.r_ag, g.tau_ag), (g.r_fg, g.tau_fg)):
                rs.append(r)
                angs.append(j * g.pitch_g + sgn * t)
                side.append(sgn if j == 0 else 0)
    return _stack(*rs), _stack(*angs), np.array(side)


# Outline vertices (Clearance.outline_vertices: 0–7 flex_outline_corners, 8–19 circ_outline_corners,
# 8 + 4 (j + 1) + 2 (0 for the + side, 1 for −) + (0 tip, 1 root) for space j) and the circular spline
# outline's two ends (20: −1.5 pitches, 21: +1.5), indexed by the lower and the upper end of every
# piece of Clearance.outline_pieces, group by group, in its order.
VERTEX_ENDS = {
    "flex_inv": ([2, 3], [0, 1]),                   # flank feet (r_lo, ± τ_lo) to tip corners
    "flex_arc": ([1, 4, 7], [0, 6, 5]),             # tip land; root arcs τ_lo … hp, −hp … −τ_lo
    "flex_line": ([4, 5], [2, 3]),                  # radial lines r_fR … r_bR at ± β_bR = ± τ_lo
    "circ_inv": ([8, 10, 12, 14, 16, 18], [9, 11, 13, 15, 17, 19]),      # tip corner to root corner
    "circ_arc": ([11, 15, 19, 20, 8, 12, 16], [9, 13, 17, 10, 14, 18, 21]),  # root arcs, tip lands
}

def _outline_end_angles(g):
    """Angles [rad] of the circular spline outline's ends, (n, 1, 2): ∓ 1.5 pitches (outline_pieces)."""
    pe = g.pitch_g
    return _stack(-1.5 * pe + 0 * g.tau_ag, 1.5 * pe + 0 * g.tau_ag)


def common_tangents(pl, g, r_m):
    """The two external common tangents of the base circles (flexspline about its centre, circular
    spline about the origin): the only lines that can be normal to a flank of each gear at once.
    Returns the angles of the lines' normals in the circular spline frame, shape (..., 2), and a mask
    of where they exist (|O_F| > r_bG − r_bR)."""
    fx, fy = flex_centre(pl, r_m)
    dist = np.hypot(fx, fy)
    k = g.r_bg - g.r_br
    ok = dist > k
    cos_g = np.where(ok, k / np.where(ok, dist, 1.0), 1.0)
    gam = np.arccos(np.minimum(cos_g, 1.0))
    base = np.arctan2(-fx, fy)                       # polar angle of O_F
    angles = _stack(base + gam, base - gam)
    return angles, ok[..., None]


def flank_points_on_lines(theta_t, r_b, beta_b, l_lo, l_hi, pitch=None):
    """Points of the involute flanks whose normal touches the base circle at polar angle ``theta_t``.
    Without ``pitch``: both flanks of the tooth centred on the axis (flexspline). With ``pitch``: the
    flanks of the tooth spaces j = −1, 0, +1 centred at j·pitch (circular spline; one normal can meet
    the flanks of several spaces, since a flank's roll range can exceed the angular pitch). Returns
    (r, angle, valid, j), the left flanks then the right flanks, stacked on the last axis."""
    spaces = (0.0,) if pitch is None else (-1.0, 0.0, 1.0)
    out = ([], [], [], [])
    for sgn in (1.0, -1.0):
        for j in spaces:
            # left flank of space j: roll = β_b + j p − θ_T;  right flank: roll = β_b − j p + θ_T
            offset = 0.0 if pitch is None else j * pitch
            roll = wrap_angle(beta_b + sgn * (offset - theta_t))
            length = r_b * roll
            ok = (length >= l_lo) & (length <= l_hi)
            rr, half = involute_polar(np.where(ok, roll, l_lo / r_b), r_b, beta_b)
            for lst, val in zip(out, (rr, offset + sgn * half, ok, np.full(np.shape(ok), j))):
                lst.append(val)
    return tuple(np.concatenate(x, axis=-1) for x in out)


def line_of_centres(pl, r_m):
    """Unit direction from the circular spline centre to the flexspline centre: its polar angle in the
    circular spline frame and whether it is defined."""
    fx, fy = flex_centre(pl, r_m)
    return np.arctan2(-fx, fy), np.hypot(fx, fy) > 1e-12


# --------------------------------------------------------------------------- flank gaps (backlash)

def common_normal_gap(pl, g, r_m, s):
    """Signed separation [mm] of the two INFINITE involutes of side s (+1 left, −1 right; tooth 0's
    flank against space 0's) along their common normal, a common tangent of the two base circles
    (:func:`common_tangents`), where that tangent exists and its involute points lie within BOTH
    flanks' ranges; +inf elsewhere. With normal angle n (circular spline frame), rolls
    t_G = β_bG − s n and t_R = β_bR − s (n − ψ_t), and the flexspline centre F:
    r_bG t_G − r_bR t_R + s (F_x cos n + F_y sin n), the same for every point of the line (the
    difference of the two points' positions along it); negative where the flanks overlap."""
    nang, nok = common_tangents(pl, g, r_m)
    fx, fy = flex_centre(pl, r_m)
    best = np.full(np.shape(nang)[:-1], INF)
    for k in range(2):
        n = nang[..., k]
        t_g = wrap_angle(g.beta_bg - s * n)
        t_r = wrap_angle(g.beta_br - s * (n - pl.psi_t))
        l_g, l_r = g.r_bg * t_g, g.r_br * t_r
        ok = nok[..., 0] & (l_g >= g.l_ag) & (l_g <= g.l_fg) & (l_r >= g.l_lo) & (l_r <= g.l_ar)
        sep = l_g - l_r + s * (fx * np.cos(n) + fy * np.sin(n))
        best = np.minimum(best, np.where(ok, sep, INF))
    return best


def end_to_flank(d, a, r_b, beta_b, l_lo, l_hi, r_lo, t_lo, r_hi, t_hi, outward):
    """Signed distance [mm] from a flank end point, polar (d, a) in the other gear's frame with a its
    half angle on the flank's side (a = s θ), to that gear's flank piece |θ| = τ(r) with roll lengths
    [l_lo, l_hi] and ends (r_lo, t_lo), (r_hi, t_hi). ``outward`` = +1 where δ = a − τ(d) > 0 is air
    (flexspline tooth), −1 where it is material (circular spline space). Returns (counted, signed):
    where the normal's foot lies on the piece, both are the closed form outward·r_b·δ; elsewhere
    ``signed`` is the distance to the piece's nearer end, signed by the side of the infinite involute,
    and ``counted`` is that distance where the point is on the air side, +inf where it is not."""
    delta = a - (beta_b - roll_involute(d, r_b))
    normal = outward * r_b * delta
    l_d = np.sqrt(np.maximum((d - r_b) * (d + r_b), 0.0))
    l_foot = l_d - r_b * delta
    on = (d > r_b) & (l_foot >= l_lo) & (l_foot <= l_hi)
    low = l_foot < l_lo
    end = point_distance(d, a, np.where(low, r_lo, r_hi), np.where(low, t_lo, t_hi))
    air = normal >= 0.0
    return np.where(on, normal, np.where(air, end, INF)), np.where(on, normal, np.where(air, end, -end))


def flank_side_gap(pl, g, r_m, s):
    """The flank gap [mm] of side s (+1 left, −1 right) at placement ``pl``: the signed distance
    between tooth 0's involute flank on that side (r_lo = max(r_fR, r_bR) to r_aR) and space 0's
    (r_aG to r_fG), tip lands, root arcs and radial lines excluded. It is the smallest of
    (1) the separation along the common normal (:func:`common_normal_gap`), where it exists with both
    feet on the flanks; (2) for each of the four flank end points (the flexspline's tip corner and
    flank foot, the circular spline's tip and root corners), the signed normal distance
    r_b (|θ| − τ(d)) to the OTHER gear's flank where the normal's foot lies on that flank;
    (3) for an end point on the air side of the other infinite involute whose foot lies off the
    flank, its distance to that flank's nearer end. If none of these exists (the flanks do not face
    each other), the smallest end point distance of (2)/(3) signed by the side of the infinite
    involute. For flanks apart this is the Euclidean distance between the two pieces; for overlapping
    flanks it is minus the normal overlap of the parts that face each other (the common normal's at
    w0 = m: 2 m (ξ_G − ξ_R) sin α0 for both sides together), so a tip embedded radially in the other
    rim is not counted (it is in the radial clearances and the gap). Continuous in every parameter."""
    counted = common_normal_gap(pl, g, r_m, s)
    signed = np.full(np.shape(counted), INF)
    for r, t in ((g.r_ar, g.tau_ar), (g.r_lo, g.tau_lo)):         # flexspline ends → circular flank
        d, th = flex_to_circ(r, s * t, pl, r_m)
        c, e = end_to_flank(d, s * th, g.r_bg, g.beta_bg, g.l_ag, g.l_fg, g.r_ag, g.tau_ag, g.r_fg,
                            g.tau_fg, -1.0)
        counted, signed = np.minimum(counted, c), np.minimum(signed, e)
    for r, t in ((g.r_ag, g.tau_ag), (g.r_fg, g.tau_fg)):         # circular ends → flexspline flank
        d, ph = circ_to_flex(r, s * t, pl, r_m)
        c, e = end_to_flank(d, s * ph, g.r_br, g.beta_br, g.l_lo, g.l_ar, g.r_lo, g.tau_lo, g.r_ar,
                            g.tau_ar, 1.0)
        counted, signed = np.minimum(counted, c), np.minimum(signed, e)
    return np.where(counted < INF, counted, signed)


# --------------------------------------------------------------------------- clearances over ψ

class Clearance:
    """The clearance functions of one batch of designs. Per-design arrays have shape (n, 1)."""

    def __init__(self, design: M.Design, kinematics=None):
        """``kinematics``: (kin, index) of kernels.model.exact_kinematics_unique for these designs, if
        already solved (``kin`` may hold more wave generators than they use; exact kinematics only)."""
        col = lambda x: np.asarray(x, dtype=float).reshape(-1, 1)
        g = M.geometry(design)
        n = M.batch_size(design)
        self.g = M.Geometry(*[col(np.broadcast_to(f, (n,))) for f in g])
        self.n = n
        self.r_m = col(np.broadcast_to(M.neutral_radius(design), (n,)))
        self.terms = [(k, col(np.broadcast_to(a, (n,))), col(np.broadcast_to(b, (n,))))
                      for k, a, b in M.wave_harmonics(design)]
        # exact kinematics (MODEL.md §2.1): the series of the batch's distinct wave generators, solved once
        # each (``kin_unique``), and each design's (``wg``); ``kin``, each design's row, is made when first
        # asked for
        self.kin_unique = self.wg = self._kin = None
        if design.kinematics == "exact":
            self.kin_unique, self.wg = M.exact_kinematics_unique(design) if kinematics is None else kinematics
            self.wg = np.asarray(self.wg).reshape(-1)
        self.period = M.cycle_period(design)
        self.waves = int(design.waves)
        # an engagement off the nominal place (kernels.teeth): its tooth frame is turned and moved
        self.shifted = bool(np.any(self.g.turn != 0) or np.any(self.g.sx != 0) or np.any(self.g.sy != 0))
        # w even in ψ (no sine terms) makes the cycle mirror-symmetric: gap(−ψ) = gap(ψ)
        self.symmetric = M.symmetric_flags(design, n).astype(bool)

    def take(self, idx) -> "Clearance":
        """The same functions for a subset of the designs."""
        new = object.__new__(Clearance)
        new.g = M.Geometry(*[f[idx] for f in self.g])
        new.n = len(new.g.r_r)
        new.r_m = self.r_m[idx]
        new.terms = [(k, a[idx], b[idx]) for k, a, b in self.terms]
        new.kin_unique, new._kin = self.kin_unique, None
        new.wg = None if self.wg is None else np.atleast_1d(self.wg[idx])
        new.period, new.waves, new.shifted = self.period, self.waves, self.shifted
        new.symmetric = self.symmetric[idx]
        return new

    @property
    def kin(self):
        """The exact kinematics' series of each design (kernels.kinematics.ExactKinematics, n rows; the
        rows of ``kin_unique`` by ``wg``), None for first-order kinematics."""
        if self._kin is None and self.kin_unique is not None:
            self._kin = self.kin_unique.take(self.wg)
        return self._kin

    def placement(self, psi):
        """Tooth frame at ψ: exact_placement (or, for first-order kinematics, tooth_placement) at
        ψ_centre + ψ, turned and moved where the design's engagement is off its nominal place
        (MODEL.md §2; kernels.model.Design)."""
        return self._shifted(self._motion_placement(psi, self.kin, self.terms, self.r_m, self.g))

    @staticmethod
    def _motion_placement(psi, kin, terms, r_m, g):
        """The placement before the engagement's shift: what a design's motion fixes."""
        if kin is not None:
            return exact_placement(psi + g.psi_c, kin, r_m, g.z_r, g.z_g)
        return tooth_placement(psi + g.psi_c, terms, r_m, g.z_r, g.z_g)

    def _shifted(self, pl):
        g = self.g
        return shift_placement(pl, g.turn, g.sx, g.sy, self.r_m) if self.shifted else pl

    def motions(self):
        """The distinct motions of the batch: (first, index), ``first`` (u,) the first design of each,
        ``index`` (n,) each design's motion. A motion is what the unshifted placement depends on: the
        wave generator (its exact series, or the harmonics of first-order kinematics), r_m, Z_R, Z_G and
        ψ_centre, never the profile shifts nor the tooth shapes (issue 20: a grid over (ξ_R, ξ_G) with 13
        wave generators has 13). Designs of one motion have bit-identical unshifted placements."""
        g = self.g
        cols = [self.r_m, g.z_r, g.z_g, g.psi_c]
        if self.wg is not None:
            cols.append(self.wg[:, None])      # the batch's distinct wave generators (exact_kinematics_unique)
        else:
            cols += [x for _, a, b in self.terms for x in (a, b)]
        key = np.concatenate([np.broadcast_to(c, (self.n, np.shape(c)[-1])) for c in cols], axis=1)
        return M.unique_rows(key)

    def sample_placements(self, psi):
        """Placements at the ψ samples ``psi`` (k,) [rad] that every design shares (the sweep's), shape
        (n, k): the unshifted placement computed once per motion (:meth:`motions`) and sample, then
        each design's shift. Equal to :meth:`placement` on the broadcast grid (the same arithmetic on
        the same numbers); the kernels' placement tables are this (issue 20, shared kinematics)."""
        psi = np.asarray(psi, dtype=float).reshape(1, -1)
        first, index = self.motions()
        rep = self.take(first)
        base = self._motion_placement(psi, rep.kin, rep.terms, rep.r_m, rep.g)
        base = Placement(*[np.broadcast_to(getattr(base, f), (first.size, psi.shape[1]))
                           for f in base.__dataclass_fields__])
        return self._shifted(base.take(index))

    @staticmethod
    def _ex(x):
        return x[..., None]

    def _flex_points_sd(self, pl, r, a):
        """sd_circ of flexspline points given polar in the gear frame; shapes (..., c)."""
        d, th = flex_to_circ(r, a, pl.expand(), self._ex(self.r_m))
        return sd_circ(d, th, M.Geometry(*[self._ex(f) for f in self.g]))

    def _circ_points_sd(self, pl, r, a):
        """sd_flex of circular spline points given polar in its frame; shapes (..., c)."""
        d, ph = circ_to_flex(r, a, pl.expand(), self._ex(self.r_m))
        return sd_flex(d, ph, M.Geometry(*[self._ex(f) for f in self.g]))

    def h_rg(self, psi, pl=None):
        """h_RG(ψ) [mm]: flexspline tip corners to the circular spline (``pl``: the placement at ψ,
        if known; every method taking ψ takes it)."""
        pl = self.placement(psi) if pl is None else pl
        r, a, _ = flex_tip_corners(self.g)
        return self._flex_points_sd(pl, r, a).min(axis=-1)

    def h_gr(self, psi, pl=None):
        """h_GR(ψ) [mm]: circular spline tip corners (spaces −1, 0, +1) to flexspline tooth 0."""
        pl = self.placement(psi) if pl is None else pl
        r, a, _ = circ_tip_corners(self.g)
        return self._circ_points_sd(pl, r, a).min(axis=-1)

    def gap_candidates(self, psi, pl=None):
        """Signed distances at every candidate point of both outlines, with sides: returns
        (values_flex, side_flex, values_circ, side_circ); invalid candidates are +inf."""
        g, pl = self.g, (self.placement(psi) if pl is None else pl)
        shape = np.broadcast_shapes(np.shape(psi), (self.n, 1))
        ex = self._ex
        # flexspline points: corners
        r0, a0, s0 = flex_outline_corners(g)
        fr, fa = [np.broadcast_to(r0, shape + (8,))], [np.broadcast_to(a0, shape + (8,))]
        fok, fside = [np.ones(shape + (8,), bool)], [s0]
        cr0, ca0, cs0 = circ_outline_corners(g)
        cr, ca = [np.broadcast_to(cr0, shape + (12,))], [np.broadcast_to(ca0, shape + (12,))]
        cok, cside = [np.ones(shape + (12,), bool)], [cs0]

        # flank against flank: common tangents of the base circles
        nang, nok = common_tangents(pl, g, self.r_m)         # (n, k, 2)
        r_, a_, ok_, _ = flank_points_on_lines(nang - ex(pl.psi_t), ex(g.r_br), ex(g.beta_br),
                                               ex(g.l_lo), ex(g.l_ar))
        fr.append(r_); fa.append(a_); fok.append(ok_ & nok)
        fside.append(np.array([1, 1, -1, -1]))
        r_, a_, ok_, j_ = flank_points_on_lines(nang, ex(g.r_bg), ex(g.beta_bg), ex(g.l_ag), ex(g.l_fg),
                                                ex(g.pitch_g))
        cr.append(r_); ca.append(a_); cok.append(ok_ & nok)
        cside.append(np.where(j_ == 0, np.repeat([1, -1], 6), 0))

        # arc against arc: the line of centres, both directions
        th_u, uok = line_of_centres(pl, self.r_m)
        th_dir = _stack(th_u, wrap_angle(th_u + math.pi))      # circular spline frame
        ph_dir = wrap_angle(th_dir - ex(pl.psi_t))            # flexspline frame
        aph = np.abs(ph_dir)
        fr += [np.broadcast_to(ex(g.r_ar), ph_dir.shape), np.broadcast_to(ex(g.r_fr), ph_dir.shape)]
        fa += [ph_dir, ph_dir]
        fok += [(aph <= ex(g.tau_ar)) & ex(uok), (aph >= ex(g.tau_lo)) & (aph <= ex(g.hp_r)) & ex(uok)]
        fside += [np.zeros(2, int), np.zeros(2, int)]
        p = ex(g.pitch_g)
        jj = np.round(th_dir / p)
        red = np.abs(th_dir - jj * p)
        near = (np.abs(jj) <= 1) & ex(uok)
        cr += [np.broadcast_to(ex(g.r_fg), th_dir.shape), np.broadcast_to(ex(g.r_ag), th_dir.shape)]
        ca += [th_dir, th_dir]
        cok += [near & (red <= ex(g.tau_fg)), near & (red >= ex(g.tau_ag))]
        cside += [np.zeros(2, int), np.zeros(2, int)]

        # radial line below the flexspline base circle against a circular spline flank
        fx, fy = flex_centre(pl, self.r_m)
        for sgn in (1.0, -1.0):
            ang = ex(sgn * g.beta_br + pl.psi_t)
            proj = -fx[..., None] * np.sin(ang) + fy[..., None] * np.cos(ang)
            s_len = _stack(g.r_bg - proj[..., 0], -g.r_bg - proj[..., 0])
            ok = (ex(g.r_br > g.r_fr)) & (s_len >= ex(g.r_fr)) & (s_len <= ex(g.r_br))
            fr.append(np.where(ok, s_len, ex(g.r_fr)))
            fa.append(np.broadcast_to(ex(sgn * g.beta_br), s_len.shape))
            fok.append(ok)
            fside.append(np.array([int(sgn), int(sgn)]))

        fr, fa, fok = (np.concatenate(x, -1) for x in (fr, fa, fok))
        cr, ca, cok = (np.concatenate(x, -1) for x in (cr, ca, cok))
        vf = np.where(fok, self._flex_points_sd(pl, fr, fa), INF)
        vc = np.where(cok, self._circ_points_sd(pl, cr, ca), INF)
        full = lambda parts: np.concatenate([np.broadcast_to(x, shape + (np.shape(x)[-1],)) for x in parts], -1)
        return vf, full(fside), vc, full(cside)

    def sweep(self, psi, pl=None):
        """(h_RG, h_GR, gap_c) [mm] from one evaluation of every candidate point. gap_c is exact where
        the bodies are apart and negative where they overlap, but there it may understate the depth:
        :meth:`gap` adds the search for the deepest point."""
        vf, _, vc, _ = self.gap_candidates(psi, pl)
        h_rg = vf[..., FLEX_TIP_CANDIDATES].min(axis=-1)
        h_gr = vc[..., CIRC_TIP_CANDIDATES].min(axis=-1)
        return h_rg, h_gr, np.minimum(vf.min(axis=-1), vc.min(axis=-1))

    def deepen(self, psi, val, ceiling=None, pl=None):
        """Where ``val`` (a candidate gap at ``psi``) is negative, lower it to the deepest overlap.

        ``ceiling`` (broadcast against ``val``; None: +inf): the search starts from min(val,
        ceiling) instead of val, so that it returns min(deepened value, ceiling) (deepest_overlap
        returns min(start, the deepest overlap) exactly), its pieces pruned against the lower start.
        Where the deepened value is below the ceiling it is the one found without a ceiling."""
        psi_b = np.broadcast_to(psi, val.shape)
        rows, cols = np.nonzero(val < 0.0)
        if rows.size:
            start = val if ceiling is None else np.minimum(val, np.broadcast_to(ceiling, val.shape))
            sub_pl = None if pl is None else Placement(
                *[np.broadcast_to(getattr(pl, f), val.shape)[rows, cols][:, None] for f in pl.__dataclass_fields__])
            deep = self.take(rows).deepest_overlap(psi_b[rows, cols][:, None], start[rows, cols][:, None],
                                                   sub_pl)
            val = val.copy()
            val[rows, cols] = deep[:, 0]
        return val

    def gap(self, psi, ceiling=None, pl=None):
        """gap(ψ) [mm]: signed distance between the two bodies over their whole outlines. Where the
        bodies overlap, the deepest point of each outline piece is also searched for (it can lie where
        the nearest boundary of the other body switches from one piece to another). ``ceiling``: as
        :meth:`deepen` (min(gap, ceiling) where the bodies overlap; None: the gap)."""
        vf, _, vc, _ = self.gap_candidates(psi, pl)
        return self.deepen(psi, np.minimum(vf.min(axis=-1), vc.min(axis=-1)), ceiling, pl)

    def outline_pieces(self):
        """Parameter ranges of every piece of both outlines (flexspline tooth 0 out to ± half a pitch;
        circular spline around spaces −1, 0, +1 out to ± 1.5 pitches), shape (n, 1, pieces), grouped by
        the way a parameter maps to a point."""
        g = self.g
        hp, p = g.hp_r, g.pitch_g
        groups = {}
        # flexspline: involute flanks (parameter: roll), arcs and radial lines (angle or radius)
        groups["flex_inv"] = dict(lo=_stack(g.l_lo / g.r_br, g.l_lo / g.r_br), hi=_stack(g.l_ar / g.r_br, g.l_ar / g.r_br),
                                  sign=np.array([1.0, -1.0]), offset=np.array([0.0, 0.0]))
        groups["flex_arc"] = dict(lo=_stack(-g.tau_ar, g.tau_lo, -hp), hi=_stack(g.tau_ar, hp, -g.tau_lo),
                                  radius=_stack(g.r_ar, g.r_fr, g.r_fr))
        groups["flex_line"] = dict(lo=_stack(g.r_fr, g.r_fr), hi=_stack(np.maximum(g.r_br, g.r_fr), np.maximum(g.r_br, g.r_fr)),
                                   angle=_stack(g.beta_br, -g.beta_br))
        js = np.array([-1.0, -1.0, 0.0, 0.0, 1.0, 1.0])
        groups["circ_inv"] = dict(lo=np.broadcast_to((g.l_ag / g.r_bg)[..., None], g.l_ag.shape + (6,)),
                                  hi=np.broadcast_to((g.l_fg / g.r_bg)[..., None], g.l_fg.shape + (6,)),
                                  sign=np.array([1.0, -1.0] * 3), offset=js * p[..., None])
        # root arcs of spaces −1, 0, +1; tip lands between them and out to the middle of the teeth
        # beyond (the circular spline outline runs from −1.5 to +1.5 pitches)
        jr = np.array([-1.0, 0.0, 1.0])
        pe, te = p[..., None], g.tau_ag[..., None]
        groups["circ_arc"] = dict(
            lo=np.concatenate([jr * pe - g.tau_fg[..., None], -1.5 * pe + 0 * te, -pe + te, te, pe + te], -1),
            hi=np.concatenate([jr * pe + g.tau_fg[..., None], -pe - te, -te, pe - te, 1.5 * pe + 0 * te], -1),
            radius=np.concatenate([np.broadcast_to(g.r_fg[..., None], g.r_fg.shape + (3,)),
                                   np.broadcast_to(g.r_ag[..., None], g.r_ag.shape + (4,))], -1))
        return groups

    def piece_metric(self, grp, name):
        """(scale, slope) of one group of :meth:`outline_pieces`: the arc length [mm] between the
        parameters x < y of a piece is (y − x)(scale + slope (x + y)). An involute of roll t is
        r_b t²/2 long from its base point (scale 0, slope r_b/2); an arc r (y − x) (scale r); a
        radial line y − x (scale 1)."""
        g, ex = self.g, self._ex
        zero = np.zeros_like(grp["lo"])
        if name.endswith("inv"):
            r_b = ex(g.r_br) if name.startswith("flex") else ex(g.r_bg)
            return zero, zero + HALF_ * r_b
        if name.endswith("arc"):
            return zero + grp["radius"], zero
        return zero + 1.0, zero

    def outline_vertices(self, pl):
        """Signed distances [mm] at the vertices of both outlines at placement ``pl``, shape
        (..., 20): the 8 flexspline outline corners (flex_outline_corners, to the circular spline)
        then the 12 circular spline corners (circ_outline_corners, to the flexspline): the first
        candidates of gap_candidates, the same values. Every end of every outline piece is one of
        them, but the circular spline outline's two ends at ± 1.5 pitches (VERTEX_ENDS)."""
        g = self.g
        vf = self._flex_points_sd(pl, *flex_outline_corners(g)[:2])
        vc = self._circ_points_sd(pl, *circ_outline_corners(g)[:2])
        return np.concatenate([vf, vc], axis=-1)

    def deepest_overlap(self, psi, best=None, pl=None, certify=None):
        """min(``best``, min over every outline piece of the signed distance of its points to the
        other body), each piece searched by golden section over its whole length (used where the
        bodies overlap); ``best`` (default +inf) is a value already reached at ψ (the candidate gap).

        The ends of the pieces are the outline vertices (:meth:`outline_vertices`, VERTEX_ENDS),
        each evaluated once, and the circular spline outline's two ends; the search starts from the
        lowest of them. A piece of zero length (the radial lines where the base circle is inside the
        root circle) is not searched: its point (r_fR, ± β_bR) is then no outline point (the flank
        starts from the root circle at ± τ_lo; β_bR is often beyond half a pitch, under the next
        tooth).
        A signed distance is 1-Lipschitz along a piece's arc length, so between two points of a piece
        s apart with values f_x, f_y no point is below (f_x + f_y − s)/2 (:func:`lipschitz_bound`).
        A piece whose bound over its whole length, and a search whose bound over its current bracket,
        is not below ``best`` + PRUNE_MARGIN (which covers rounding) cannot lower the result and
        stops (:func:`pruned_golden`): the result equals that of searching every piece to the end.
        ``certify`` (None: the Lipschitz bounds alone): the class of the pieces' term certificates
        (kernels.term_bound.PieceCertificate), which bound the stretches of a piece by the smooth term
        of the other body least at its end vertices as well and so stop a search whose lowest point
        is such a vertex: the same result, to rounding (in NumPy slower, as every element runs the
        loop's steps anyway, so the reference leaves it out; nor do the kernels: term_bound's note)."""
        pl = self.placement(psi) if pl is None else pl
        shape = np.broadcast_shapes(np.shape(psi), (self.n, 1))
        best = np.full(shape, INF) if best is None else np.broadcast_to(best, shape).astype(float)
        verts = np.broadcast_to(self.outline_vertices(pl), shape + (20,))
        ang = _outline_end_angles(self.g)
        ends = np.broadcast_to(self._circ_points_sd(pl, np.broadcast_to(self._ex(self.g.r_ag), ang.shape), ang),
                               shape + (2,))
        table = np.concatenate([verts, ends], axis=-1)          # VERTEX_ENDS' indices 0–21
        best = np.minimum(best, table.min(axis=-1))
        for name, grp in self.outline_pieces().items():
            sd = self._flex_points_sd if name.startswith("flex") else self._circ_points_sd
            lo = np.broadcast_to(grp["lo"], shape + (grp["lo"].shape[-1],)).copy()
            hi = np.broadcast_to(grp["hi"], lo.shape).copy()
            i_lo, i_hi = VERTEX_ENDS[name]
            f_lo, f_hi = table[..., i_lo], table[..., i_hi]
            scale, slope = self.piece_metric(grp, name)
            search = (lipschitz_bound(lo, hi, f_lo, f_hi, scale, slope) < best[..., None] + PRUNE_MARGIN) & (hi > lo)
            rows, cols = np.nonzero(search.any(axis=-1))
            if rows.size == 0:
                continue
            # the rows with a piece of this group to search (the others of the group are searched
            # too, and stop at their first bound)
            sub = self.take(rows)
            sub_pl = Placement(*[np.broadcast_to(getattr(pl, f), shape)[rows, cols][:, None]
                                 for f in pl.__dataclass_fields__])
            sub_grp = {k: (v[rows] if np.ndim(v) == 3 else v) for k, v in grp.items()}
            sub_sd = sub._flex_points_sd if name.startswith("flex") else sub._circ_points_sd
            f = lambda t: sub_sd(sub_pl, *sub._piece_point(name, sub_grp, t))
            sc, sl = sub.piece_metric(sub_grp, name)
            # a piece of zero length starts stopped (its bound set to +inf)
            flo = np.where((hi > lo)[rows, cols][:, None], f_lo[rows, cols][:, None], INF)
            s_lo, s_hi = lo[rows, cols][:, None], hi[rows, cols][:, None]
            cert = (None if certify is None else
                    certify(sub, name, sub_grp, sub_pl, s_lo, s_hi,
                            np.where(np.asarray(i_lo) < 20, f_lo[rows, cols][:, None], INF),
                            np.where(np.asarray(i_hi) < 20, f_hi[rows, cols][:, None], INF), sc, sl))
            val = pruned_golden(f, s_lo, s_hi, flo, f_hi[rows, cols][:, None],
                                best[rows, cols][:, None, None], sc, sl, DEEP_ITERATIONS, cert)
            best[rows, cols] = np.minimum(best[rows, cols], val.min(axis=-1)[:, 0])
        return best

    def _piece_point(self, name, grp, t):
        """Polar point (radius, angle) of the pieces of group ``name`` at parameters t, shape (..., c)."""
        g, ex = self.g, self._ex
        if name.endswith("inv"):
            r_b, beta = (ex(g.r_br), ex(g.beta_br)) if name.startswith("flex") else (ex(g.r_bg), ex(g.beta_bg))
            r, half = involute_polar(t, r_b, beta)
            return r, grp["offset"] + grp["sign"] * half
        if name.endswith("arc"):
            return np.broadcast_to(grp["radius"], t.shape), t
        return t, np.broadcast_to(grp["angle"], t.shape)

    def side_gaps(self, psi):
        """(left, right) flank gaps [mm] of tooth 0 against space 0 (MODEL.md §3, backlash): each the
        signed distance between the two involute flank pieces of that side only (flexspline flank from
        r_lo = max(r_fR, r_bR) to r_aR, circular spline flank from r_aG to r_fG); tip lands, root arcs
        and radial lines never count. See :func:`flank_side_gap`."""
        g, pl = self.g, self.placement(psi)
        return [flank_side_gap(pl, g, self.r_m, s) for s in (1.0, -1.0)]

    def tip_radius(self, psi, r):
        """Radius in the circular spline frame of the point on tooth 0's axis at gear-frame radius r."""
        d, _ = flex_to_circ(np.asarray(r), 0.0, self.placement(psi), self.r_m)
        return d

    def metric(self, name):
        return {"h_rg": self.h_rg, "h_gr": self.h_gr, "gap": self.gap}[name]


# --------------------------------------------------------------------------- reductions over the cycle

METRICS = ("h_rg", "h_gr", "gap")


@dataclass
class Options:
    """Reduction settings. Thresholds and margins in mm."""
    psi_samples: int = 721
    engaged_thresholds: tuple = (0.005,)
    margin_h_rg: float = 0.0
    margin_h_gr: float = 0.0
    margin_gap: float = 0.0
    refine_candidates: int = 3
    psi_tol: float = 1e-6           # [rad] the refinement's bracket (MODEL.md §3: ψ found to 1e-6 rad)
    period: float | None = None     # ψ span of the sweep [rad]; None: kernels.model.cycle_period
    mirror: bool = True             # sweep a mirror-symmetric cycle over its half ψ ≥ 0 only
    prune: bool = True              # skip the fine ψ samples a Lipschitz bound shows cannot change a
                                    # result (pruned_sweep; every backend); False: sweep every sample
    group_size: int | tuple = 1     # the rows come in groups of this many consecutive rows (or of these
                                    # sizes), of which only each group's least values are of use (with
                                    # prune; evaluate, group_labels)
    minima: bool = True             # False: only the metrics at fixed ψ (backlash, radial clearances);
                                    # min_* +inf, psi_* 0, feasible True, engaged teeth 0 (evaluate)


def check_group_size(k):
    """``k`` as an int if it is a whole number ≥ 1, or as a tuple of ints if it is a sequence of such
    (the sizes of consecutive groups), else ValueError naming ``group_size``."""
    seq = isinstance(k, (tuple, list, np.ndarray))
    items = (list(k) if isinstance(k, (tuple, list)) else list(np.asarray(k).reshape(-1))) if seq else [k]
    try:
        ok = bool(items) and all(int(v) == v and int(v) >= 1 and not isinstance(v, (bool, np.bool_))
                                 for v in items)
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ValueError("group_size must be a whole number of rows, at least 1, or a sequence of such "
                         f"(got {k!r})")
    return tuple(int(v) for v in items) if seq else int(items[0])


def group_labels(group_size, n: int):
    """The group of each of ``n`` rows (n,) int64 under ``group_size`` (:func:`check_group_size`): g
    consecutive rows a group for an int g (the last group may be shorter), consecutive groups of the
    given sizes for a sequence (ValueError naming ``group_size`` unless they add up to n); None for 1."""
    size = check_group_size(group_size)
    if isinstance(size, tuple):
        if sum(size) != n:
            raise ValueError(f"group_size: the group sizes must add up to the rows, {n} (got {sum(size)})")
        return None if all(v == 1 for v in size) else np.repeat(np.arange(len(size)), size)
    return None if size == 1 else np.arange(n) // size


def evaluate(design: M.Design, opts: Options | None = None, chunk_points: int = 1 << 17) -> dict:
    """Every metric of MODEL.md §3 for a design or a batch (arrays of shape (n,)); lengths in mm,
    angles in rad. Designs are processed in chunks of about ``chunk_points`` design·ψ points. A
    mirror-symmetric cycle (``Clearance.symmetric``) is swept over its half ψ ≥ 0 only
    (``opts.mirror``): the other half holds the same values at −ψ.

    ``opts.group_size`` g > 1 (with ``opts.prune``): the batch is groups of g consecutive rows of
    which only each group's least values are of use (the engagements of one gear, kernels.teeth). The
    gap's refinement of a row then stops where it cannot go below its group's bound (refine_gap's
    ``group``), and on a row whose gap cannot be its group's least at any ψ ("out of play",
    _evaluate_chunk) the corner clearances' refinements stop likewise and the gap at their minima's
    ψ is not searched: per group, each metric's least value (min_h_rg, min_h_gr, min_gap), the ψ of
    the first row holding it and whether every row is feasible are those of g = 1; every other row's
    value is at least that least one (above it before that first row); backlash, the radial
    clearances and engaged teeth are those of g = 1. ``opts.group_size`` may also be the sizes of
    consecutive groups (:func:`group_labels`). The pruned sweep then skips the samples that cannot
    hold a group's least value (:func:`pruned_sweep`'s ``group``), which moves only rows that are not
    their group's least, to values at least that least.

    ``opts.minima`` False: no sweep; only the metrics at fixed ψ (backlash, the radial clearances,
    the same numbers as the full evaluation's), min_* +inf at ψ 0, feasible True, no engaged teeth
    (kernels.teeth's engagements whose minima cannot be their gear's least)."""
    opts = opts or Options()
    full = Clearance(design)
    group = group_labels(opts.group_size, full.n)
    if opts.period is not None:
        full.period = float(opts.period)
    if not opts.minima:
        return _fixed_only(full, opts)
    psi = sweep_grid(full.period, opts.psi_samples)
    per = max(1, chunk_points // opts.psi_samples)
    half = full.symmetric & bool(opts.mirror)
    out = None
    for rows in (np.flatnonzero(half), np.flatnonzero(~half)):
        parts = [_evaluate_chunk(full.take(rows[start:start + per]), psi, opts, bool(half[rows[0]]),
                                 None if group is None else group[rows[start:start + per]])
                 for start in range(0, rows.size, per)]
        if not parts:
            continue
        res = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        if out is None:
            out = {k: np.zeros((full.n,) + v.shape[1:], dtype=v.dtype) for k, v in res.items()}
        for k, v in res.items():
            out[k][rows] = v
    return out


def _evaluate_chunk(cl: Clearance, psi, opts: Options, half: bool = False, group=None) -> dict:
    """evaluate for designs of one kind: ``half`` (mirror-symmetric cycles swept over ψ ≥ 0,
    mirror_half) or not (the whole sweep, periodic neighbours); ``group``: the rows' groups
    (increasing; None: each row its own), of which evaluate's group_size speaks."""
    out = {}
    step = psi[1] - psi[0]
    first, left = mirror_half(psi.size) if half else (0, None)
    cols = np.arange(first, psi.size)
    grid = np.broadcast_to(psi[cols], (cl.n, cols.size))
    # the deepest overlap (slow) only on every DEEP_STRIDE-th sample, and only where bodies overlap
    deep = np.flatnonzero(cols % DEEP_STRIDE == 0)
    lip = None
    if opts.prune:
        from .psi_bound import lipschitz_of
        lip = lipschitz_of(cl)
        h_rg, h_gr, gap_c, gap_s, _ = pruned_sweep(cl, psi[cols], cols, opts.engaged_thresholds, lip, step,
                                                   group)
    else:
        table = cl.sample_placements(psi[cols])
        h_rg, h_gr, gap_c = cl.sweep(grid, table)
        gap_s = gap_c.copy()
        gap_s[:, deep] = cl.deepen(grid[:, deep], gap_c[:, deep], pl=table.take((slice(None), deep)))
    overlapping = gap_c.min(axis=1) < 0.0
    iters = golden_iterations(step, opts.psi_tol)
    bounds, out_of_play = None, np.zeros(cl.n, bool)
    if group is not None and lip is not None:
        # groups (evaluate's group_size): each metric's group bound, the least lowest swept sample of
        # the group's rows (each row's result is at most its own: an upper bound of the group's least);
        # a row is out of play where its bodies never overlap and every Lipschitz bound of its gap
        # between swept samples, at least its lowest sample − L · step / 2 (pruned samples: at least
        # the lowest coarse one + PRUNE_MARGIN), is not below the gap's bound + PRUNE_MARGIN: no gap of
        # the row, at any ψ, can be its group's least
        bounds = {name: group_bounds(v.min(axis=1), group)
                  for name, v in (("h_rg", h_rg), ("h_gr", h_gr), ("gap", gap_s))}
        out_of_play = ~overlapping & (gap_s.min(axis=1) - HALF_ * lip * step >= bounds["gap"] + PRUNE_MARGIN)
    for name, vals in (("h_rg", h_rg), ("h_gr", h_gr), ("gap", gap_s)):
        if name != "gap" and bounds is None:
            x, fx = refine_minimum(cl.metric(name), psi[cols], vals, opts.refine_candidates, step, iters,
                                   left)
        elif name != "gap":
            # a row out of play: its corner clearance's refinement stops where it cannot go below the
            # group's bound (golden_section's best; the row that holds the group's least value never
            # stops), as no gap at its corner minima's ψ can be the group's least gap; the others as
            # without groups (best +inf)
            f = cl.metric(name)
            x, fx = refine_minimum(lambda x, ceiling: f(x), psi[cols], vals, opts.refine_candidates, step,
                                   iters, left, lip, np.where(out_of_play, bounds[name], INF))
        else:
            x, fx = refine_gap(cl, psi[cols], gap_s, deep, overlapping, opts.refine_candidates, iters,
                               step, left, lip, None if bounds is None else bounds["gap"])
            # gap ≤ h_RG and ≤ h_GR everywhere: the corner minima's ψ are candidates too (pruned: their
            # deepest-overlap searches start from fx + PRUNE_MARGIN, so that a gap not below fx stays
            # not below it and one below it is found whole: the same comparison)
            # (not on a row out of play)
            play = np.flatnonzero(~out_of_play)
            sub = cl.take(play) if play.size < cl.n else cl
            for other in ("h_rg", "h_gr"):
                xo = out[f"psi_{other}"]
                fo = np.full(cl.n, INF)
                fo[play] = sub.gap(xo[play, None],
                                   None if lip is None else (fx[play] + PRUNE_MARGIN)[:, None])[:, 0]
                lower = fo < fx
                x, fx = np.where(lower, xo, x), np.where(lower, fo, fx)
        x = wrap_angle_period(x, cl.period, cl.period / 2)
        # a mirror-symmetric cycle has each minimum at ±ψ: report +|ψ|
        out[f"psi_{name}"] = np.where(cl.symmetric, np.abs(x), x)
        out[f"min_{name}"] = fx
    # gap_c < ε ⇔ gap < ε for every ε ≥ 0 (gap_c is exact where ≥ 0 and negative where gap is)
    scale = cl.g.z_r[:, 0] / cl.period
    engaged = np.stack([scale * engaged_measure(gap_c, psi[cols], t, half)
                        for t in opts.engaged_thresholds] or [np.zeros((cl.n, 0))], axis=-1).reshape(cl.n, -1)
    return _fixed_metrics(cl, out, opts, engaged)


def _fixed_metrics(cl: Clearance, out: dict, opts: Options, engaged) -> dict:
    """``out`` (min_* set) with the metrics at fixed ψ added: backlash at ψ = 0, ``engaged`` (the
    engaged teeth, (n, thresholds)), the radial clearances at the major (ψ = 0) and minor (ψ = π / n_w)
    axes, and feasible from the minima."""
    zero = np.zeros((cl.n, 1))
    left_gap, right_gap = cl.side_gaps(zero)
    out["backlash"] = (left_gap + right_gap)[:, 0]
    out["engaged_teeth"] = engaged
    minor = np.full((cl.n, 1), math.pi / cl.waves)
    out["radial_major_tip"] = (cl.g.r_fg - cl.tip_radius(zero, cl.g.r_ar))[:, 0]
    out["radial_major_root"] = (cl.g.r_ag - cl.tip_radius(zero, cl.g.r_fr))[:, 0]
    out["radial_minor_tip"] = (cl.g.r_ag - cl.tip_radius(minor, cl.g.r_ar))[:, 0]
    out["feasible"] = ((out["min_h_rg"] > opts.margin_h_rg) & (out["min_h_gr"] > opts.margin_h_gr)
                       & (out["min_gap"] > opts.margin_gap))
    return out


def _fixed_only(cl: Clearance, opts: Options) -> dict:
    """evaluate with ``opts.minima`` False: no sweep; min_* +inf at psi_* 0 (so feasible True), engaged
    teeth 0; backlash and the radial clearances as evaluate computes them (:func:`_fixed_metrics`)."""
    out = {}
    for name in METRICS:
        out[f"psi_{name}"] = np.zeros(cl.n)
        out[f"min_{name}"] = np.full(cl.n, INF)
    return _fixed_metrics(cl, out, opts, np.zeros((cl.n, np.size(opts.engaged_thresholds))))


def pruned_sweep(cl: Clearance, psi, cols, thresholds=(), lip=None, step=None, group=None):
    """Clearance.sweep over the columns ``cols`` (absolute sample indices, increasing) at ``psi`` (k,)
    [rad] with the deep samples deepened (Clearance.deepen), skipping the fine samples that can hold
    neither a minimum nor an engaged instant that the full sweep would count (issue 20). Every
    backend's pruned sweep is this one.

    The coarse pass is the deep samples (the columns that are multiples of DEEP_STRIDE): h_RG, h_GR,
    gap_c there and the deepened gap g (= gap_c where gap_c ≥ 0). A coarse interval joins two
    consecutive ones (Δψ = DEEP_STRIDE steps); every swept sample outside such an interval (before
    the first deep sample, after the last) is evaluated. Each metric f is L-Lipschitz in ψ (``lip``
    [mm/rad], (n,), default psi_lipschitz; kernels.psi_bound), so over an interval [a, b] its values
    are at least lb = (f_a + f_b − L Δψ)/2 (:func:`interval_bounds`; g for the gap) and the true gap
    at most ub = (gc_a + gc_b + L Δψ)/2 (gap ≤ gap_c everywhere). With M = PRUNE_MARGIN (which
    covers rounding and the deepest-overlap search), per interval:

    * h_RG, h_GR: needed unless lb ≥ the lowest coarse value + M (no sample there can be a chosen
      minimum: the reported minimum is at most the lowest sample);
    * gap, "above": lb ≥ max(lowest coarse g + M, largest threshold): no minimum, never engaged;
    * gap, "below": the design overlaps at a coarse sample (so its gap candidates are the deep
      sequence's and the lowest swept sample only where below all of it, refine_gap), every threshold
      ≥ 0, both ends' gap_c below the smallest threshold and ub + M below it too, and lb ≥ the lowest
      coarse g + M: every sample inside is below every threshold (gap_c < ε ⇔ gap < ε for ε ≥ 0), so
      it counts whole in the engaged measure whatever its value, and none is the lowest one.
    * the gap is needed unless above or below.

    ``group`` (n,): the rows' groups (evaluate's group_size; None: each row its own): "the lowest
    coarse value" of each metric is then the least over the run of consecutive rows of the row's
    group (:func:`group_bounds`; for the gap the lowest coarse g, for "below" too). A group's least
    result is at most every lowest coarse sample of its rows (a refined value never replaces a lower
    sample), so a skipped sample, at least that least coarse sample + M, is above the group's least
    and holds no minimum evaluate reports for the group; a row that is not its group's least may then
    refine to a higher minimum than alone (evaluate's group_size allows it: its value stays at least
    the group's least). The engaged instants are the same (the thresholds are the row's own).

    Where the gap is needed a sample is evaluated whole (Clearance.sweep: all three metrics); else
    h_RG and h_GR each where needed (Clearance.h_rg, h_gr). A skipped h_RG, h_GR is +inf; a skipped
    gap is +inf in gap_c ("above") or −inf ("below": counted engaged by engaged_measure's linear
    interpolation between neighbours both below), +inf in the swept gap. The evaluated samples are
    bit-identical to the full sweep's (elementwise arithmetic). Returns (h_rg, h_gr, gap_c, gap_s,
    skipped): the values (n, k), gap_s the swept gap (gap_c, deepened at the deep samples), and
    ``skipped`` a dict of (n, k) masks of the samples skipped per metric ("h_rg", "h_gr", "gap").

    The deep samples are deepened from the ceiling :func:`deep_ceiling` (``step`` [rad]: the sweep's
    ψ step, default psi[1] − psi[0]; none for a single column): a deepened gap g at least that
    ceiling T is min(g, T) ≤ g, which cannot be the gap's minimum nor change which samples below T
    refine_gap takes as candidates, and which the bounds above use as a lower bound, as they may.

    The coarse pass itself runs in two levels (:func:`coarse_levels`): the deep samples of level 2
    (every other one from the first, and the last) first; a deep sample between two of them, 2 ·
    DEEP_STRIDE steps apart, is skipped (+inf in every value, as a fine sample skipped "above") where
    that interval's lower bound (f_a + f_b − L Δψ₂)/2 of every metric is at least its lowest level-2
    value + M (h_RG, h_GR, and gap_c for the gap, at least the gap's least as the gap is at most
    gap_c; the least over the row's run of its group with ``group``), the gap's also at least the
    largest threshold, and gap_c ≥ 0 at both ends (there the gap is gap_c, so the bound holds for the
    gap): no sample of the interval holds a minimum the full sweep would report (of the row, or of
    its group with ``group``), an engaged instant, or an overlap of a row whose bodies are apart at
    every level-2 sample. The fine samples beside it are then skipped too (their interval bounds are
    +inf).

    The placements at the samples are computed once per motion (Clearance.sample_placements: the
    kinematics depend on the wave generator and ψ, not on the profile shifts), as in the kernels."""
    from .psi_bound import lipschitz_of
    n, k = cl.n, len(cols)
    cols = np.asarray(cols)
    thr = np.asarray(thresholds, dtype=float).reshape(-1)
    thr_max = thr.max() if thr.size else -INF
    thr_min = thr.min() if thr.size else -INF
    L = lipschitz_of(cl) if lip is None else np.asarray(lip, dtype=float)
    out = [np.full((n, k), INF) for _ in range(3)]
    gap_s = np.full((n, k), INF)
    deep = np.flatnonzero(cols % DEEP_STRIDE == 0)
    need = {name: np.ones((n, k), bool) for name in METRICS}
    below = np.zeros((n, k), bool)
    # the placements at every sample, once per motion (shared kinematics)
    table = cl.sample_placements(psi)
    if deep.size:
        grid = np.broadcast_to(psi[deep], (n, deep.size))
        table_d = table.take((slice(None), deep))
        # the coarse pass in two levels (coarse_levels): the deep samples of level 2 first, then
        # the others where their level-2 interval can hold a value that counts
        two, odd = coarse_levels(deep.size)
        for o, v in zip(out, cl.sweep(grid[:, two], table_d.take((slice(None), two)))):
            o[:, deep[two]] = v
        lows2 = [group_bounds(o[:, deep[two]].min(axis=1), group) for o in out]   # of level 2
        if odd.size:
            ends = lambda o: (o[:, deep[odd - 1]], o[:, deep[odd + 1]])
            width2 = L[:, None] * (psi[deep[odd + 1]] - psi[deep[odd - 1]])
            keep = np.zeros((n, odd.size), bool)
            for o, low in zip(out, lows2):
                fa, fb = ends(o)
                keep |= HALF_ * (fa + fb - width2) < (low + PRUNE_MARGIN)[:, None]
            ga, gb = ends(out[2])
            keep |= (HALF_ * (ga + gb - width2) < thr_max) | (ga < 0.0) | (gb < 0.0)
            rows, pp = np.nonzero(keep)
            if rows.size:
                at = deep[odd[pp]]
                for o, v in zip(out, cl.take(rows).sweep(psi[at][:, None], table.take((rows, at)).expand())):
                    o[rows, at] = v[:, 0]
        if step is None and k >= 2:
            step = psi[1] - psi[0]
        ceiling = None if step is None else deep_ceiling(out[2][:, deep], L, DEEP_STRIDE * step)[:, None]
        gap_s[:, deep] = cl.deepen(grid, out[2][:, deep], ceiling, table_d)
    if deep.size >= 2:
        width = L[:, None] * (psi[deep[1]] - psi[deep[0]])            # L Δψ of every interval
        inner = np.zeros(k, int) - 1                                    # the interval of a column
        for q in range(deep.size - 1):
            inner[deep[q] + 1:deep[q + 1]] = q
        fine = inner >= 0
        vals = dict(h_rg=out[0][:, deep], h_gr=out[1][:, deep], gap=gap_s[:, deep])
        # the lowest coarse value of each metric: the row's, or its group's (run of rows) least
        lows = {name: group_bounds(v.min(axis=1), group) for name, v in vals.items()}
        iv = {}
        for name in METRICS[:2]:
            f = vals[name]
            iv[name] = interval_bounds(f, psi[deep], L) < (lows[name] + PRUNE_MARGIN)[:, None]
        g, gc = vals["gap"], out[2][:, deep]
        low = lows["gap"]
        lb = interval_bounds(g, psi[deep], L)
        above = lb >= np.maximum(low + PRUNE_MARGIN, thr_max)[:, None]
        if thr_min >= 0.0:
            ub = HALF_ * (gc[:, :-1] + gc[:, 1:] + width)
            inside = ((gc.min(axis=1) < 0.0)[:, None] & (np.maximum(gc[:, :-1], gc[:, 1:]) < thr_min)
                      & (ub + PRUNE_MARGIN < thr_min) & (lb >= (low + PRUNE_MARGIN)[:, None]))
        else:
            inside = np.zeros_like(above)
        iv["gap"] = ~(above | inside)
        for name in METRICS:
            need[name][:, fine] = iv[name][:, inner[fine]]
        below[:, fine] = inside[:, inner[fine]]
    for name in METRICS:
        need[name][:, deep] = False                  # the coarse pass has them
    rows, cc = np.nonzero(need["gap"])
    if rows.size:
        vals3 = cl.take(rows).sweep(psi[cc][:, None], table.take((rows, cc)).expand())
        for o, v in zip(out, vals3):
            o[rows, cc] = v[:, 0]
        gap_s[rows, cc] = vals3[2][:, 0]
    for o, name in zip(out[:2], METRICS[:2]):
        rows, cc = np.nonzero(need[name] & ~need["gap"])
        if rows.size:
            o[rows, cc] = cl.take(rows).metric(name)(psi[cc][:, None], pl=table.take((rows, cc)).expand())[:, 0]
    out[2][below] = -INF
    skipped = {name: ~np.isfinite(o) for o, name in zip(out, METRICS)}
    return out[0], out[1], out[2], gap_s, skipped


def coarse_levels(count: int):
    """The deep samples 0 … count − 1 of a sweep in :func:`pruned_sweep`'s two levels: (two, odd),
    the positions of level 2 (the even ones and the last) and the others (each between two of level
    2, its neighbours), int arrays."""
    pos = np.arange(count)
    two = (pos % 2 == 0) | (pos == count - 1)
    return pos[two], pos[~two]


def psi_lipschitz(design: M.Design, period=None, kinematics=None) -> np.ndarray:
    """(n,) [mm/rad]: an upper bound L of |d gap/dψ|, |d h_RG/dψ| and |d h_GR/dψ| for each design of a
    (batch) Design (kernels.psi_bound.lipschitz_of, whose module docstring derives it). ``period``: the
    sweep's ψ span [rad] (default kernels.model.cycle_period); ``kinematics``: as :class:`Clearance`."""
    from .psi_bound import lipschitz_of
    return lipschitz_of(Clearance(design, kinematics), period)


def curves(design: M.Design, psi) -> dict:
    """h_RG, h_GR and gap [mm] of each design at the ψ values given (shape (k,) or (n, k))."""
    cl = Clearance(design)
    grid = np.broadcast_to(np.asarray(psi, dtype=float), (cl.n, np.shape(psi)[-1]))
    return {name: cl.metric(name)(grid) for name in METRICS}
