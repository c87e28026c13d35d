"""The outlines of the two gears as polylines, for figures: flexspline tooth 0 with its root arcs out to
± half a pitch, placed in the circular spline frame at ψ, and the circular spline around spaces
−1, 0, +1 (out to ± 1.5 pitches).

They are built from the outline pieces whose distances the reference computes
(:meth:`kernels.reference.Clearance.outline_pieces`, each point by the reference's own map from a
piece's parameter to a point) and tooth 0 is placed as the reference places it
(:meth:`kernels.reference.Clearance.placement`, :func:`kernels.reference.flex_to_circ`), so a figure
shows the very outlines between which the clearances are measured.

Frames and units: lengths in mm; x tangential, y radial: a polar point (r, θ) with θ from +y is
(x, y) = (−r sin θ, r cos θ). The flexspline gear frame has the flexspline's (virtual) centre at the
origin and tooth 0 along +y; the circular spline frame is fixed, its centre at the origin, space 0
along +y. ψ [rad] is the wave generator angle.

Sampling (:class:`Sampling`): involute flanks evenly in radius, arcs evenly in angle, radial lines
(flexspline, where the base circle lies above the root circle) by their two ends; pieces of zero
length are left out, and consecutive pieces share their common end point once.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import reference as R


@dataclass(frozen=True)
class Sampling:
    """Points per outline piece. ``flank``: each involute flank (evenly in radius); ``flex_tip``: the
    flexspline's tip land; ``flex_root``: each root arc of tooth 0 (flank foot to ± half a pitch);
    ``circ_root``: each root arc of the circular spline; ``circ_tip``: half a tip land of the circular
    spline (a land between two spaces gets 2·circ_tip − 1 points, the two outer half lands circ_tip)."""
    flank: int = 60
    flex_tip: int = 20
    flex_root: int = 30
    circ_root: int = 20
    circ_tip: int = 15


# The pieces along each outline in order of increasing polar angle, as (group of
# Clearance.outline_pieces, index in the group, reversed: the parameter runs from hi to lo, count).
# Flexspline (right side θ < 0 first): root arc, radial line, flank foot → tip, tip land, flank
# tip → foot, radial line, root arc.
_FLEX = (("flex_arc", 2, False, "flex_root"), ("flex_line", 1, False, None), ("flex_inv", 1, False, "flank"),
         ("flex_arc", 0, False, "flex_tip"), ("flex_inv", 0, True, "flank"), ("flex_line", 0, True, None),
         ("flex_arc", 1, False, "flex_root"))


def _circ_order():
    """Circular spline from −1.5 pitches: the outer half tip land, then per space j = −1, 0, +1 the
    flank at j·p − τ (tip → root), the root arc, the flank at j·p + τ (root → tip) and the tip land
    after it (the last one the outer half land)."""
    out = [("circ_arc", 3, False, "circ_tip")]
    for k in range(3):                       # circ_inv: (sign +1, sign −1) per space j = k − 1
        land = "circ_tip" if k == 2 else "circ_land"
        out += [("circ_inv", 2 * k + 1, False, "flank"), ("circ_arc", k, False, "circ_root"),
                ("circ_inv", 2 * k, True, "flank"), ("circ_arc", 4 + k, False, land)]
    return tuple(out)


_CIRC = _circ_order()


def _clearance(design) -> R.Clearance:
    cl = R.Clearance(design)
    if cl.n != 1:
        raise ValueError(f"an outline is drawn for one design (got a batch of {cl.n})")
    return cl


def _count(sampling: Sampling, key) -> int | None:
    if key is None:
        return None                          # a radial line: its two ends
    if key == "circ_land":
        return 2 * sampling.circ_tip - 1
    return getattr(sampling, key)


def _parameters(cl: R.Clearance, name: str, lo: float, hi: float, n: int | None) -> np.ndarray:
    """The parameters of ``n`` points of one piece from lo to hi: an involute's roll t (evenly in the
    radius r_b √(1 + t²)), an arc's angle, a radial line's radius (its two ends)."""
    if n is None:
        return np.array([lo, hi])
    if not name.endswith("inv"):
        return np.linspace(lo, hi, n)
    r_b = float((cl.g.r_br if name.startswith("flex") else cl.g.r_bg)[0, 0])
    radius = np.linspace(r_b * np.sqrt(1.0 + lo * lo), r_b * np.sqrt(1.0 + hi * hi), n)
    return np.sqrt(np.maximum((radius - r_b) * (radius + r_b), 0.0)) / r_b


def _polar(cl: R.Clearance, order, sampling: Sampling):
    """(r, θ) [mm, rad] of the points of one outline (:data:`_FLEX` or :data:`_CIRC`) in its own frame."""
    groups = cl.outline_pieces()
    rs, angs = [], []
    for name, i, backwards, key in order:
        grp = groups[name]
        lo, hi = float(grp["lo"][0, 0, i]), float(grp["hi"][0, 0, i])
        if hi == lo:
            continue                         # a radial line where the base circle is below the root
        t = _parameters(cl, name, lo, hi, _count(sampling, key))
        if backwards:
            t = t[::-1]
        t = t.reshape(1, 1, -1)              # (design, ψ, points), as the reference's pieces
        r, a = cl._piece_point(name, {k: v[..., i:i + 1] for k, v in grp.items()}, t)
        r, a = np.broadcast_to(r, t.shape).reshape(-1), np.broadcast_to(a, t.shape).reshape(-1)
        start = 1 if rs else 0               # the previous piece ends where this one starts
        rs.append(r[start:])
        angs.append(a[start:])
    return np.concatenate(rs), np.concatenate(angs)


def _cartesian(r, a) -> np.ndarray:
    return np.stack([-r * np.sin(a), r * np.cos(a)], axis=-1)


def flex_outline(design, sampling: Sampling = Sampling()) -> np.ndarray:
    """Flexspline tooth 0 of one design in its gear frame, (points, 2) [mm], from −half a pitch
    (right root arc) over the tooth to +half a pitch."""
    return _cartesian(*_polar(_clearance(design), _FLEX, sampling))


def circ_outline(design, sampling: Sampling = Sampling()) -> np.ndarray:
    """The circular spline of one design around spaces −1, 0, +1 in its frame, (points, 2) [mm], from
    −1.5 to +1.5 pitches (the middles of the teeth beyond spaces −1 and +1)."""
    return _cartesian(*_polar(_clearance(design), _CIRC, sampling))


def outline_polylines(design, psi, sampling: Sampling = Sampling()) -> dict:
    """Both outlines of one design in the circular spline frame [mm]: ``flex`` (len(ψ), points, 2),
    tooth 0 (:func:`flex_outline`) placed at each ψ [rad] as the reference places it, and ``circ``
    (points, 2), the circular spline (:func:`circ_outline`)."""
    cl = _clearance(design)
    psi = np.atleast_1d(np.asarray(psi, dtype=float)).reshape(1, -1)
    r, a = _polar(cl, _FLEX, sampling)
    d, th = R.flex_to_circ(r, a, cl.placement(psi).expand(), cl.r_m[..., None])
    return {"flex": _cartesian(d[0], th[0]), "circ": _cartesian(*_polar(cl, _CIRC, sampling))}
