"""Every tooth around the whole circumference (MODEL.md §2): the per-tooth, full-turn evaluation of a
gear as made, when something fixed to the circular spline (its eccentricity to the wave generator's
axis, the pitch errors of its spaces) makes the teeth differ.

Engagements. As the wave generator turns once, every space j = 0 … Z_G − 1 of the circular spline is
passed by each of the n_w lobes l = 0 … n_w − 1, and the flexspline tooth that meets space j under lobe
l runs through ψ ∈ 2πl/n_w ± π/n_w (ψ: its place relative to the wave generator's major axis, as in
MODEL.md §2). These Z_G · n_w engagements cover every state of a whole turn exactly once (the
flexspline's teeth are alike; its turning relative to the circular spline is Φ(ψ)). Seen from space j,
the tooth of engagement (j, l) sits at

    R(−l·p − δθ_j) P(ψ) + R(−β_j) e,      p = 2π/Z_G,  β_j = j·p + δθ_j,

where P(ψ) is tooth_placement (which puts the tooth at space l of a perfect circular spline centred on
the wave generator's axis), δθ_j = δ_j / r_G is the angular position error of space j (δ_j [mm] along
the reference circle, counter-clockwise positive) and e = (e_x, e_y) [mm] is the wave generator's axis
relative to the circular spline's centre, in the circular spline frame (+y through the middle of
space 0). Each engagement is one row of a batch Design (fields psi_centre, cs_turn, cs_shift_x,
cs_shift_y) evaluated by any backend over its lobe window; the reductions below take the minimum over
the rows of a gear.

Approximation (stated): within one engagement the spaces next to space j are taken at space j's
position error. The flanks and tip corners of space j itself are exact, and they carry every minimum
of an engagement except near the minor axis, where the tooth is far below the circular spline's teeth.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import model as M
from . import reference as R


@dataclass(frozen=True)
class CircularSplineErrors:
    """Errors fixed to the circular spline, per gear of a batch of n: ``ecc_x``, ``ecc_y`` (n,) [mm]
    (the wave generator's axis relative to the circular spline's centre, circular spline frame) and
    ``position`` (n, Z_G) [mm] (each space's position deviation along the reference circle) or None."""
    ecc_x: np.ndarray
    ecc_y: np.ndarray
    position: np.ndarray | None = None

    @staticmethod
    def none(n: int) -> "CircularSplineErrors":
        return CircularSplineErrors(np.zeros(n), np.zeros(n), None)


def engagement_rows(design: M.Design, errors: CircularSplineErrors | None = None) -> M.Design:
    """The batch Design of every engagement of every gear: n · Z_G · n_w rows in the order (gear,
    space j, lobe l). ``design`` is a batch of n gears with one tooth count (fields (n,) or scalars)."""
    n = M.batch_size(design)
    z_g = np.unique(np.asarray(design.z_circ, dtype=float))
    if z_g.size != 1:
        raise ValueError("engagement_rows: every gear of a batch must have the same z_circ")
    z_g = int(z_g[0])
    nw = int(design.waves)
    errors = errors or CircularSplineErrors.none(n)
    ex = np.broadcast_to(np.asarray(errors.ecc_x, dtype=float), (n,))
    ey = np.broadcast_to(np.asarray(errors.ecc_y, dtype=float), (n,))
    g = M.geometry(design)
    r_g = np.broadcast_to(g.r_g, (n,))
    if errors.position is None:
        dth = np.zeros((n, z_g))
    else:
        pos = np.asarray(errors.position, dtype=float)
        if pos.shape != (n, z_g):
            raise ValueError(f"errors.position must have shape ({n}, {z_g}) (got {pos.shape})")
        dth = pos / r_g[:, None]
    p = 2 * math.pi / z_g
    j = np.arange(z_g, dtype=float)
    lobes = np.arange(nw, dtype=float)
    shape = (n, z_g, nw)
    beta = j[None, :] * p + dth                                     # (n, Z_G)
    cb, sb = np.cos(beta), np.sin(beta)
    sx = cb * ex[:, None] + sb * ey[:, None]                        # R(−β_j) e
    sy = cb * ey[:, None] - sb * ex[:, None]
    turn = -(lobes[None, None, :] * p + dth[:, :, None])
    rows = lambda a: np.broadcast_to(a, shape).reshape(-1)
    idx = np.repeat(np.arange(n), z_g * nw)
    return M.take_designs(design, idx).with_(psi_centre=rows(2 * math.pi * lobes[None, None, :] / nw),
                      cs_turn=rows(turn), cs_shift_x=rows(sx[:, :, None]), cs_shift_y=rows(sy[:, :, None]))


def lobe_options(design: M.Design, opts: R.Options | None = None) -> R.Options:
    """The evaluation options of one engagement: the sweep spans one lobe window, 2π/n_w."""
    from dataclasses import replace
    opts = opts or R.Options()
    return replace(opts, period=2 * math.pi / int(design.waves))


def gear_options(design: M.Design, opts: R.Options | None = None) -> R.Options:
    """The options with which :func:`evaluate_teeth` evaluates the engagements of its gears: those of
    :func:`lobe_options`, the Z_G · n_w rows of each gear one group (reference.Options.group_size:
    only each gear's least values are of use to :func:`reduce_rows`, so a row's refinements stop
    where they cannot go below its gear's bounds; the reduced results are those without, bit for bit)
    and no engaged-teeth thresholds (:func:`reduce_rows` keeps no engaged teeth; the sweep then skips
    more samples, the minima unchanged)."""
    from dataclasses import replace
    z_g = int(np.asarray(design.z_circ).flat[0])
    return replace(lobe_options(design, opts), group_size=z_g * int(design.waves), engaged_thresholds=())


REDUCED = ("min_h_rg", "min_h_gr", "min_gap")


def reduce_rows(res: dict, n: int, z_g: int, waves: int) -> dict:
    """Per gear, from the per-engagement results of :func:`engagement_rows`: each minimum over every
    engagement with its space, lobe and ψ (absolute: 2πl/n_w + ψ in the lobe window, wrapped into
    [−π, π)); backlash = the smallest sum of the two flank gaps at a lobe's centre (the nominal
    definition of MODEL.md §3, flanks only: reference.flank_side_gap, tooth by tooth); the radial clearances' minima; feasible = every engagement feasible."""
    shape = (n, z_g * waves)
    out = {}
    for name in REDUCED:
        metric = name[4:]
        v = np.asarray(res[name], dtype=float).reshape(shape)
        k = np.argmin(v, axis=1)
        out[name] = v[np.arange(n), k]
        space, lobe = np.divmod(k, waves)
        psi = np.asarray(res[f"psi_{metric}"], dtype=float).reshape(shape)[np.arange(n), k]
        out[f"psi_{metric}"] = R.wrap_angle_period(psi + 2 * math.pi * lobe / waves, 2 * math.pi, math.pi)
        out[f"space_{metric}"] = space.astype(np.int32)
        out[f"lobe_{metric}"] = lobe.astype(np.int32)
    for name in ("backlash", "radial_major_tip", "radial_major_root", "radial_minor_tip"):
        out[name] = np.asarray(res[name], dtype=float).reshape(shape).min(axis=1)
    out["feasible"] = np.asarray(res["feasible"]).reshape(shape).all(axis=1)
    return out


def evaluate_teeth(design: M.Design, errors: CircularSplineErrors | None = None, backend=None,
                   opts: R.Options | None = None) -> dict:
    """Every engagement of every gear of ``design`` (a batch of n gears as made) evaluated by
    ``backend`` (a kernels.backends backend; None: the NumPy reference), reduced per gear by
    :func:`reduce_rows`, evaluated with :func:`gear_options`. Lengths in mm, angles in rad."""
    n = M.batch_size(design)
    rows = engagement_rows(design, errors)
    o = gear_options(design, opts)
    with np.errstate(all="ignore"):
        res = R.evaluate(rows, o) if backend is None else backend.evaluate(rows, o)
    z_g = int(np.asarray(design.z_circ).flat[0])
    return reduce_rows(res, n, z_g, int(design.waves))
