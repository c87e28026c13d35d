"""Whole-gear tooth geometry of one design, for CAD export (``swg export``): the closed outline of every
tooth of the flexspline and of the circular spline in each gear's own frame, the flexspline placed by
the design's kinematics at a cycle position ψ, and the deformed neutral curve. No I/O.

Units and conventions (MODEL.md): lengths in mm, angles in rad; angles counter-clockwise from +y, a
point at polar (r, θ) is (x, y) = (−r sin θ, r cos θ). Tolerances are chord deviations in mm.

Outlines (MODEL.md §1; the same pieces as :meth:`kernels.reference.Clearance.outline_pieces`, each
involute point by :func:`kernels.reference.involute_polar` with β_b of :func:`kernels.model.geometry`):

* flexspline (external, Z_R teeth, tooth k's axis at θ = 2πk/Z_R, tooth 0 on +y): per tooth the
  radial line from r_fR up to r_bR where r_bR > r_fR, the right involute flank θ = c_k − τ_R(r) for
  r_lo ≤ r ≤ r_aR, the tip land arc r_aR, the left flank θ = c_k + τ_R(r) down to r_lo, the radial
  line, and the root arc r_fR to the next tooth;
* circular spline (internal, Z_G spaces, space j's axis at θ = 2πj/Z_G, space 0 on +y): per space the
  flank θ = c_j − τ_G(r) from r_aG out to r_fG, the root arc r_fG, the flank θ = c_j + τ_G(r) back
  to r_aG, and the tip land arc r_aG to the next space.

Each outline is an ordered list of pieces, running counter-clockwise about the gear's centre (θ
increasing), each piece starting where the one before it ends, the last ending where the first starts
(the flexspline starts at the foot of tooth 0's right flank, θ = −τ_R(r_lo); the circular spline at
the tip corner of space 0's right flank, θ = −τ_G(r_aG)):

* :class:`Line` ("line", points, role, r, a): a polyline of exact outline points, (n, 2) [mm], with
  their polar radius r and angle a; role "flank" (involute) or "radial" (below the base circle);
* :class:`Arc` ("arc", centre, radius, start, end, role): a circular arc about ``centre`` (the origin)
  from angle ``start`` to ``end`` > start (counter-clockwise, MODEL.md angles, unwrapped: the last root
  arc of the flexspline ends at 2π − τ_R(r_lo)); role "tip" or "root".

Involute spacing: the involute of roll t = tan α (r = r_b √(1 + t²)) has curvature radius ρ = r_b t
= √(r² − r_b²) and arc length ds = r_b t dt, so a chord spanning dt deviates from it by about
c²/(8ρ) = r_b t dt²/8. That is constant for points evenly spaced in q = t^{3/2} (dq = 1.5 √t dt:
deviation r_b dq²/18), also for the first chord from the cusp (exactly 4 r_b dq²/81 there); the points
are spaced so with a margin of 0.9 on dq. Arcs are sampled (:func:`sample`) into n equal steps with a
sagitta R (1 − cos(Δ/2n)) ≤ tolerance.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import model as M
from . import reference as R

DEFAULT_TOLERANCE = 1e-4     # mm: 0.1 µm chord deviation
DQ_MARGIN = 0.9              # the involute's spacing in t^{3/2}, times this (its deviation ×0.81)


class Line(NamedTuple):
    """A polyline of exact outline points: ``points`` (n, 2) [mm] and their polar radius ``r`` [mm] and
    angle ``a`` [rad]; ``role`` "flank" (an involute) or "radial" (a radial line below the base circle)."""
    kind: str
    points: np.ndarray
    role: str
    r: np.ndarray
    a: np.ndarray


class Arc(NamedTuple):
    """A circular arc about ``centre`` (x, y) [mm] of ``radius`` [mm] from angle ``start`` to ``end``
    [rad] (counter-clockwise, end > start, MODEL.md angles from +y); ``role`` "tip" or "root"."""
    kind: str
    centre: tuple
    radius: float
    start: float
    end: float
    role: str

    def point(self, angle):
        """The point(s) of the arc's circle at ``angle`` [rad], (..., 2) [mm]."""
        return cartesian(self.radius, np.asarray(angle, dtype=float)) + np.asarray(self.centre)


def cartesian(r, a) -> np.ndarray:
    """(x, y) = (−r sin a, r cos a), (..., 2) [mm]."""
    r, a = np.broadcast_arrays(np.asarray(r, dtype=float), np.asarray(a, dtype=float))
    return np.stack([-r * np.sin(a), r * np.cos(a)], axis=-1)


def _geometry(design: M.Design):
    g = M.geometry(design)
    if M.batch_size(design) != 1 or np.ndim(g.r_r) != 0:
        raise ValueError(f"the profile is drawn for one design (got a batch of {M.batch_size(design)})")
    return M.Geometry(*[float(f) for f in g])


def _check_tolerance(tolerance: float) -> float:
    tol = float(tolerance)
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"tolerance must be a positive number of mm (got {tolerance!r})")
    return tol


def involute_rolls(r_b: float, t_lo: float, t_hi: float, tolerance: float) -> np.ndarray:
    """Roll parameters t from t_lo to t_hi (both included) evenly spaced in t^{3/2}, so that each chord
    between neighbouring involute points deviates from the involute by at most ``tolerance`` [mm]
    (module docstring)."""
    q_lo, q_hi = t_lo ** 1.5, t_hi ** 1.5
    dq = DQ_MARGIN * math.sqrt(18.0 * tolerance / r_b)
    n = max(1, math.ceil((q_hi - q_lo) / dq))
    t = np.linspace(q_lo, q_hi, n + 1) ** (2.0 / 3.0)
    t[0], t[-1] = t_lo, t_hi
    return t


def arc_steps(radius: float, sweep: float, tolerance: float) -> int:
    """Equal steps of an arc of ``radius`` [mm] over ``sweep`` [rad] whose chords deviate from it by at
    most ``tolerance`` [mm] (sagitta R (1 − cos(δ/2)) ≤ tolerance)."""
    u = 1.0 - tolerance / radius
    step = 2.0 * math.acos(u) if u > -1.0 else 2.0 * math.pi
    step = min(step, math.pi / 2)            # at least four chords a full turn
    return max(1, math.ceil(abs(sweep) / step))


def _flank_polar(r_b, beta_b, t_lo, t_hi, tolerance):
    """(r, half angle) of the involute points of one flank from t_lo to t_hi."""
    t = involute_rolls(r_b, t_lo, t_hi, tolerance)
    return R.involute_polar(t, r_b, beta_b)


def _line(r, a, role) -> Line:
    r = np.asarray(r, dtype=float)
    a = np.asarray(a, dtype=float)
    return Line("line", cartesian(r, a), role, r, a)


def _arc(radius, start, end, role) -> Arc:
    return Arc("arc", (0.0, 0.0), float(radius), float(start), float(end), role)


def _flex_tooth(g, centre: float, tolerance: float, rf, af):
    """The pieces of flexspline tooth at axis angle ``centre`` from the foot of its right flank to the
    foot of its left flank (radial lines included), its flank polar points (rf, af) precomputed."""
    out = []
    radial = g.r_br > g.r_fr
    if radial:
        out.append(_line([g.r_fr, g.r_br], [centre - g.beta_br] * 2, "radial"))
    out.append(_line(rf, centre - af, "flank"))
    out.append(_arc(g.r_ar, centre - g.tau_ar, centre + g.tau_ar, "tip"))
    out.append(_line(rf[::-1], centre + af[::-1], "flank"))
    if radial:
        out.append(_line([g.r_br, g.r_fr], [centre + g.beta_br] * 2, "radial"))
    return out


def flexspline_outline(design: M.Design, tolerance: float = DEFAULT_TOLERANCE) -> list:
    """The closed outline of every tooth of the flexspline of one design in its gear frame (centre at
    the origin, tooth 0 on +y): a list of :class:`Line` and :class:`Arc` pieces (module docstring),
    Z_R teeth × (2 flanks, tip land, root arc, and 2 radial lines where r_bR > r_fR)."""
    g = _geometry(design)
    tol = _check_tolerance(tolerance)
    rf, af = _flank_polar(g.r_br, g.beta_br, g.l_lo / g.r_br, g.l_ar / g.r_br, tol)
    z = int(round(g.z_r))
    pitch = 2.0 * math.pi / z
    pieces = []
    for k in range(z):
        c = k * pitch
        pieces += _flex_tooth(g, c, tol, rf, af)
        pieces.append(_arc(g.r_fr, c + g.tau_lo, c + pitch - g.tau_lo, "root"))
    return pieces


def circular_spline_outline(design: M.Design, tolerance: float = DEFAULT_TOLERANCE) -> list:
    """The closed outline of every tooth space of the circular spline of one design in its frame
    (centre at the origin, space 0 on +y): a list of :class:`Line` and :class:`Arc` pieces (module
    docstring), Z_G spaces × (2 flanks, root arc, tip land)."""
    g = _geometry(design)
    tol = _check_tolerance(tolerance)
    rf, af = _flank_polar(g.r_bg, g.beta_bg, g.l_ag / g.r_bg, g.l_fg / g.r_bg, tol)
    z = int(round(g.z_g))
    pitch = 2.0 * math.pi / z
    pieces = []
    for j in range(z):
        c = j * pitch
        pieces.append(_line(rf, c - af, "flank"))
        pieces.append(_arc(g.r_fg, c - g.tau_fg, c + g.tau_fg, "root"))
        pieces.append(_line(rf[::-1], c + af[::-1], "flank"))
        pieces.append(_arc(g.r_ag, c + g.tau_ag, c + pitch - g.tau_ag, "tip"))
    return pieces


def _arc_angles(p: Arc, tolerance: float) -> np.ndarray:
    return np.linspace(p.start, p.end, arc_steps(p.radius, p.end - p.start, tolerance) + 1)


def sample_polar(pieces, tolerance: float = DEFAULT_TOLERANCE, closed: bool = True):
    """(r, a) [mm, rad] of the points of an outline about the origin: line points as they are, arcs in
    equal steps to ``tolerance`` [mm]; each piece's first point left out where it continues the one
    before. ``closed``: the last point is the first one again (exactly)."""
    rs, angs = [], []
    for i, p in enumerate(pieces):
        if p.kind == "line":
            r, a = p.r, p.a
        else:
            a = _arc_angles(p, tolerance)
            r = np.full_like(a, p.radius)
        s = 1 if i else 0
        rs.append(r[s:])
        angs.append(a[s:])
    r, a = np.concatenate(rs), np.concatenate(angs)
    if closed:
        r[-1], a[-1] = r[0], a[0]
    return r, a


def sample(pieces, tolerance: float = DEFAULT_TOLERANCE, closed: bool = True) -> np.ndarray:
    """The outline's points (n, 2) [mm] (:func:`sample_polar`); a closed outline ends on its first
    point."""
    r, a = sample_polar(pieces, tolerance, closed)
    pts = cartesian(r, a)
    if closed:
        pts[-1] = pts[0]
    return pts


def flex_tooth0_pieces(design: M.Design, tolerance: float = DEFAULT_TOLERANCE) -> list:
    """Flexspline tooth 0 in its gear frame with its root arcs out to ± half a pitch (the outline the
    reference measures, kernels.outline.flex_outline): root arc from −π/Z_R, the tooth, root arc to
    +π/Z_R."""
    g = _geometry(design)
    tol = _check_tolerance(tolerance)
    rf, af = _flank_polar(g.r_br, g.beta_br, g.l_lo / g.r_br, g.l_ar / g.r_br, tol)
    return ([_arc(g.r_fr, -g.hp_r, -g.tau_lo, "root")] + _flex_tooth(g, 0.0, tol, rf, af)
            + [_arc(g.r_fr, g.tau_lo, g.hp_r, "root")])


def deformed_flexspline(design: M.Design, psi: float, tolerance: float = DEFAULT_TOLERANCE) -> np.ndarray:
    """Every flexspline tooth placed by the design's kinematics with tooth 0 at cycle position ψ [rad],
    in the circular spline frame: (Z_R, n, 2) [mm], tooth k's polyline from −π/Z_R to +π/Z_R about its
    axis (:func:`flex_tooth0_pieces`, arcs sampled to ``tolerance`` [mm]).

    Tooth k sits 2πk/Z_R counter-clockwise of tooth 0 on the rim, so its cycle position is
    ψ_k = ψ + 2πk/Z_R; the reference places a tooth at ψ_k against space 0
    (:meth:`kernels.reference.Clearance.placement`, :func:`kernels.reference.flex_to_circ`), and tooth k
    meets space k, 2πk/Z_G further on: its points are those of tooth 0 placed at ψ_k, turned by 2πk/Z_G
    (θ_k = θ(ψ_k) + 2πk/Z_G, the same for ψ_t; tooth Z_R is tooth 0 again since
    θ(ψ + 2π) = θ(ψ) + 2π − 2πZ_R/Z_G). Tooth 0 is exactly the outline the clearances of ψ are measured
    between (kernels.outline.outline_polylines)."""
    cl = R.Clearance(design)
    g = _geometry(design)
    r, a = sample_polar(flex_tooth0_pieces(design, tolerance), tolerance, closed=False)
    z_r, z_g = int(round(g.z_r)), int(round(g.z_g))
    k = np.arange(z_r, dtype=float)
    psi_k = (float(psi) + 2.0 * math.pi * k / z_r).reshape(1, -1)
    d, th = R.flex_to_circ(r.reshape(1, 1, -1), a.reshape(1, 1, -1), cl.placement(psi_k).expand(),
                           cl.r_m[..., None])
    th = th + (2.0 * math.pi * k / z_g)[None, :, None]
    return cartesian(d[0], th[0])


def _neutral_points(cl: R.Clearance, psi: float, u, z_r: float, z_g: float) -> np.ndarray:
    """Points of the deformed neutral curve at material angles u [rad] ahead of tooth 0 (which is at
    ψ): the tooth-frame origin of a tooth at ψ + u, turned by u Z_R/Z_G (see deformed_flexspline)."""
    pl = cl.placement((float(psi) + np.asarray(u, dtype=float)).reshape(1, -1))
    turn = np.asarray(u, dtype=float) * z_r / z_g
    c, s = np.cos(turn), np.sin(turn)
    ox, oy = np.asarray(pl.ox, dtype=float)[0], np.asarray(pl.oy, dtype=float)[0]
    return np.stack([c * ox - s * oy, s * ox + c * oy], axis=-1)


def _chord_deviation(p0, p1, q) -> np.ndarray:
    """Distance of each point q from the chord p0–p1 (row by row), (n,) [mm]."""
    d = p1 - p0
    L2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    t = np.clip(np.einsum("ij,ij->i", q - p0, d) / L2, 0.0, 1.0)
    return np.hypot(*(q - p0 - t[:, None] * d).T)


def neutral_curve(design: M.Design, psi: float, tolerance: float = DEFAULT_TOLERANCE) -> np.ndarray:
    """The deformed neutral curve of the flexspline rim, tooth 0 at cycle position ψ [rad], in the
    circular spline frame: a closed polyline (n, 2) [mm] (last point = first) through the tooth-frame
    origins of material points at u ∈ [0, 2π] ahead of tooth 0 (polar (ρ, θ) of the placement at ψ + u,
    turned by u Z_R/Z_G, as :func:`deformed_flexspline` places the teeth: tooth k's origin is the point
    u = 2πk/Z_R). Equal steps in u (equal arc length under exact kinematics), refined until every
    chord's midpoint deviation from the curve is at most ``tolerance`` [mm]."""
    cl = R.Clearance(design)
    g = _geometry(design)
    tol = _check_tolerance(tolerance)
    r_m = float(cl.r_m[0, 0])
    n = max(arc_steps(0.5 * r_m, 2.0 * math.pi, tol), int(g.z_r))
    for _ in range(20):
        u = np.linspace(0.0, 2.0 * math.pi, n + 1)
        pts = _neutral_points(cl, psi, u, g.z_r, g.z_g)
        mid = _neutral_points(cl, psi, 0.5 * (u[1:] + u[:-1]), g.z_r, g.z_g)
        dev = float(np.max(_chord_deviation(pts[:-1], pts[1:], mid)))
        if dev <= tol:
            pts[-1] = pts[0]
            return pts
        n = math.ceil(n * min(4.0, 1.05 * math.sqrt(dev / tol)))
    raise RuntimeError("the neutral curve did not reach its tolerance")      # pragma: no cover


def point_count(design: M.Design, tolerance: float = DEFAULT_TOLERANCE) -> int:
    """Vertices of both gears' outlines (involute points, arcs as one vertex each) at ``tolerance``
    [mm], without building them: for refusing an export too large before any work."""
    g = _geometry(design)
    tol = _check_tolerance(tolerance)

    def flank(r_b, t_lo, t_hi):
        return max(1, math.ceil((t_hi ** 1.5 - t_lo ** 1.5) / (DQ_MARGIN * math.sqrt(18.0 * tol / r_b))))
    fr = 2 * flank(g.r_br, g.l_lo / g.r_br, g.l_ar / g.r_br) + 2 + (2 if g.r_br > g.r_fr else 0)
    fg = 2 * flank(g.r_bg, g.l_ag / g.r_bg, g.l_fg / g.r_bg) + 2
    return int(g.z_r) * fr + int(g.z_g) * fg
