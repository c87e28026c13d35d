"""Tooth-strength and contact metrics of a design (issue 18): tip lands, root thickness, rim strain,
backlash as lost motion, and the teeth near the closest approach.

Units: lengths in mm, strains dimensionless (1e-3 = 0.1 %), stresses in MPa, angles in rad unless a
name says ``_arcmin``. Every function takes a (batch) :class:`kernels.model.Design` and returns arrays
of shape (n,) (or (n, t) for thresholds), in float64.

The geometric metrics do not depend on ψ: they are closed forms of MODEL.md §1 (or of the wave
generator's neutral curve, §2), evaluated once per design on the host in float64 for every backend, as
the kinematics series are; only :func:`engaged_near_min` needs the clearance over the cycle, and takes
it from the backend's own ``sweep`` (so it runs on any engine).

Examples
--------
>>> from kernels import model as M
>>> from kernels import strength as S
>>> d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2)
>>> flex, circ = S.tip_lands(d)
>>> round(float(flex[0]), 6), round(float(circ[0]), 6)        # mm
(0.161755, 0.168564)
"""
from __future__ import annotations

import math

import numpy as np

from . import model as M
from .cycle import engaged_measure, sweep_grid

ARCMIN = 180.0 * 60.0 / math.pi      # arcmin per radian
STRAIN_SAMPLES = 8192                # ψ samples over a full turn for the rim strain's extremes


def tip_lands(d: M.Design):
    """(flexspline, circular spline) tip land widths [mm], (n,) each: the arc tooth thickness on the
    tip circle (ISO 21771's s_a), 2 r_aR τ_R(r_aR) for the flexspline tooth and 2 r_aG (π/Z_G −
    τ_G(r_aG)) for the circular spline tooth (its tip circle is its inner circle, where its teeth are
    thinnest). Zero or negative: a pointed tooth (the flanks meet below the tip circle)."""
    g = M.geometry(d)
    flex = 2.0 * g.r_ar * g.tau_ar
    circ = 2.0 * g.r_ag * (np.pi / g.z_g - g.tau_ag)
    return np.atleast_1d(flex), np.atleast_1d(circ)


def root_thickness_flex(d: M.Design):
    """Chordal thickness [mm], (n,), of the flexspline tooth at its root form circle r_lo =
    max(r_fR, r_bR) (where the involute starts, or the root circle where that lies above the base
    circle): 2 r_lo sin τ_R(r_lo). A bending-strength proxy (no fillet is modelled: MODEL.md §1)."""
    g = M.geometry(d)
    return np.atleast_1d(2.0 * g.r_lo * np.sin(g.tau_lo))


def root_form_radius_flex(d: M.Design):
    """r_lo = max(r_fR, r_bR) [mm], (n,): where :func:`root_thickness_flex` is measured."""
    return np.atleast_1d(M.geometry(d).r_lo)


def backlash_arcmin(d: M.Design, backlash):
    """Backlash [mm] (the sum of both flank gaps along the line of action, MODEL.md §3) as angular
    lost motion of the flexspline (the output, the circular spline fixed): backlash / r_bR rad, in
    arcmin."""
    g = M.geometry(d)
    return np.asarray(backlash, dtype=float) / g.r_br * ARCMIN


def curvature_change(d: M.Design, psi):
    """κ(ψ) − 1/r_m [1/mm] of the deformed neutral curve at material angle ψ [rad] ((k,) or (n, k)),
    (n, k), under the design's kinematics (MODEL.md §2):

    * exact (§2.1): the rim is inextensible, so ds = r_m dψ and κ = dφ_N/ds = (1 + N′(ψ))/r_m with
      N = φ_N − ψ the normal's series of :mod:`kernels.kinematics`, differentiated term by term;
    * first-order (§2.2): the classical thin-ring result κ − 1/r_m = −(w + w″)/r_m², w(ψ) =
      Σ a_k cos kψ + b_k sin kψ (the cam's w0 cos n_wψ and the harmonics).
    """
    psi = np.asarray(psi, dtype=float)
    n = M.batch_size(d)
    grid = np.broadcast_to(psi, (n, psi.shape[-1]))
    r_m = np.broadcast_to(np.asarray(M.neutral_radius(d), dtype=float), (n,))[:, None]
    if d.kinematics == "first-order":
        acc = np.zeros_like(grid)
        for k, a, b in M.wave_harmonics(d):
            a = np.broadcast_to(np.asarray(a, dtype=float), (n,))[:, None]
            b = np.broadcast_to(np.asarray(b, dtype=float), (n,))[:, None]
            acc = acc + (1.0 - k * k) * (a * np.cos(k * grid) + b * np.sin(k * grid))
        return -acc / r_m ** 2
    kin, index = M.exact_kinematics_unique(d)
    out = np.empty_like(grid)
    for u in range(kin.n):
        rows = np.flatnonzero(index == u)
        x = grid[rows][..., None] * kin.orders                       # (r, k, t)
        dn = (-kin.n_cos[u] * np.sin(x) + kin.n_sin[u] * np.cos(x)) @ kin.orders.astype(float)
        out[rows] = dn / kin.r_m[u]
    return out


def rim_strain(d: M.Design, rim_thickness):
    """Bending strain of the flexspline rim [1] at its extremes over a turn, ε = (t_rim/2)(κ − 1/r_m)
    at the outer fibre (the inner fibre carries −ε): returns (peak, eps_max, psi_max, eps_min,
    psi_min), each (n,): ``peak`` = max |ε| over ψ and both fibres, ``eps_max``/``eps_min`` the
    outer fibre's largest (tension, at the major axis for the usual cams) and smallest values and the ψ
    [rad] where they occur (in [−π, π); of equal extremes the first from ψ = 0 on). The extremes of :func:`curvature_change` over STRAIN_SAMPLES samples of a
    full turn, refined by a parabola through the best sample and its neighbours."""
    t = np.asarray(rim_thickness, dtype=float)
    if not (np.all(np.isfinite(t)) and np.all(t > 0)):
        raise M.InputError("rim_thickness", "must be > 0 mm")
    psi = np.linspace(0.0, 2.0 * math.pi, STRAIN_SAMPLES, endpoint=False)     # the first of ties: ψ ≥ 0
    dk = curvature_change(d, psi)
    n = dk.shape[0]
    h = psi[1] - psi[0]
    res = []
    for sign in (1.0, -1.0):
        f = sign * dk
        j = np.argmax(f, axis=1)
        rows = np.arange(n)
        f0, fm, fp = f[rows, j], f[rows, (j - 1) % f.shape[1]], f[rows, (j + 1) % f.shape[1]]
        den = fm - 2.0 * f0 + fp
        with np.errstate(divide="ignore", invalid="ignore"):
            off = np.where(den < 0, 0.5 * (fm - fp) / den, 0.0)
        off = np.clip(off, -0.5, 0.5)
        fx = f0 - 0.25 * (fm - fp) * off
        res.append((sign * fx, (psi[j] + off * h + math.pi) % (2.0 * math.pi) - math.pi))
    half = 0.5 * np.broadcast_to(t, (n,))
    (kmax, pmax), (kmin, pmin) = res
    eps_max, eps_min = half * kmax, half * kmin
    peak = np.maximum(np.abs(eps_max), np.abs(eps_min))
    return peak, eps_max, pmax, eps_min, pmin


def engaged_near_min(backend, d: M.Design, min_gap, thresholds, psi_samples: int = 721,
                     period: float | None = None, block: int = 4096):
    """Teeth within ε of the closest approach, (n, t): Z_R/P times the measure of the ψ in the sweep
    where gap(ψ) < max(min gap, 0) + ε (MODEL.md §3's engaged-teeth count with its threshold raised by
    the design's own minimum, so it does not vanish when the margin exceeds ε; an interfering design
    counts its teeth within ε of contact). ``min_gap`` [mm] (n,): the design's refined minimum (the
    backend's ``evaluate``); ``thresholds`` ε [mm]; the gap from ``backend.sweep`` over the same
    ``psi_samples`` samples of the period P, measured as ``engaged_teeth`` is (linear interpolation).
    Each design is measured over its own full sweep (a mirror-symmetric cycle's halves measure alike).
    """
    n = M.batch_size(d)
    period = M.cycle_period(d) if period is None else float(period)
    psi = sweep_grid(period, psi_samples)
    floor = np.maximum(np.broadcast_to(np.asarray(min_gap, dtype=float), (n,)), 0.0)
    z_r = np.broadcast_to(np.asarray(d.z_flex, dtype=float), (n,))
    th = np.atleast_1d(np.asarray(thresholds, dtype=float))
    out = np.empty((n, th.size))
    for a in range(0, n, block):
        rows = np.arange(a, min(a + block, n))
        sub = M.take_designs(d, rows) if n > 1 else d
        gap = np.asarray(backend.sweep(sub, psi)[2], dtype=float)
        for j, e in enumerate(th):
            out[rows, j] = z_r[rows] / period * engaged_measure(gap, psi, (floor[rows] + e)[:, None])
    return out


def metrics(d: M.Design, result: dict, backend=None, thresholds=None, psi_samples: int = 721,
            rim_thickness=None, youngs_modulus_gpa=None, period: float | None = None) -> dict:
    """Every metric of this module for a batch whose clearance ``result`` (a backend's ``evaluate``)
    is known, as arrays (n,) (``engaged_near_min`` (n, t)); kernel units (mm, rad, MPa):
    ``tip_land_flex``, ``tip_land_circ``, ``root_thickness_flex``, ``root_form_radius_flex``,
    ``backlash_arcmin``; with ``rim_thickness`` [mm] ``rim_strain`` (the peak |ε|), ``rim_strain_max``,
    ``psi_rim_strain_max``, ``rim_strain_min``, ``psi_rim_strain_min`` and, with
    ``youngs_modulus_gpa``, ``rim_stress`` = E·peak [MPa]; with a ``backend`` and ``thresholds`` [mm]
    ``engaged_near_min`` (:func:`engaged_near_min` over ``psi_samples`` samples)."""
    flex, circ = tip_lands(d)
    out = {"tip_land_flex": flex, "tip_land_circ": circ, "root_thickness_flex": root_thickness_flex(d),
           "root_form_radius_flex": root_form_radius_flex(d),
           "backlash_arcmin": np.atleast_1d(backlash_arcmin(d, result["backlash"]))}
    if rim_thickness is not None:
        peak, emax, pmax, emin, pmin = rim_strain(d, rim_thickness)
        out.update(rim_strain=peak, rim_strain_max=emax, psi_rim_strain_max=pmax, rim_strain_min=emin,
                   psi_rim_strain_min=pmin)
        if youngs_modulus_gpa is not None:
            e = float(youngs_modulus_gpa)
            if not (math.isfinite(e) and e > 0):
                raise M.InputError("youngs_modulus_gpa", "must be > 0 GPa")
            out["rim_stress"] = peak * e * 1000.0
    elif youngs_modulus_gpa is not None:
        raise M.InputError("youngs_modulus_gpa", "needs a rim thickness (the strain it multiplies)")
    if backend is not None and thresholds is not None:
        out["engaged_near_min"] = engaged_near_min(backend, d, result["min_gap"], thresholds, psi_samples,
                                                   period)
    n = M.batch_size(d)
    return {k: np.array(np.broadcast_to(v, (n,) + np.shape(v)[1:])) for k, v in out.items()}


__all__ = ["ARCMIN", "tip_lands", "root_thickness_flex", "root_form_radius_flex", "backlash_arcmin",
           "curvature_change", "rim_strain", "engaged_near_min", "metrics"]
