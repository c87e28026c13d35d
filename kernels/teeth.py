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
from dataclasses import dataclass, replace

import numpy as np

from . import model as M
from . import pipeline as P
from . import psi_bound as PB
from . import reference as R
from .backends.base import Done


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


def space_errors(design: M.Design, errors: CircularSplineErrors | None):
    """(δθ (n, Z_G) [rad], e_x (n,), e_y (n,) [mm]): each space's angular position error δ_j / r_G and
    the eccentricity of each gear of the batch ``design`` (zeros without ``errors``); ValueError for a
    ``position`` of the wrong shape."""
    n = M.batch_size(design)
    z_g = int(np.asarray(design.z_circ).flat[0])
    errors = errors or CircularSplineErrors.none(n)
    ex = np.broadcast_to(np.asarray(errors.ecc_x, dtype=float), (n,))
    ey = np.broadcast_to(np.asarray(errors.ecc_y, dtype=float), (n,))
    if errors.position is None:
        return np.zeros((n, z_g)), ex, ey
    pos = np.asarray(errors.position, dtype=float)
    if pos.shape != (n, z_g):
        raise ValueError(f"errors.position must have shape ({n}, {z_g}) (got {pos.shape})")
    r_g = np.broadcast_to(np.asarray(M.geometry(design).r_g, dtype=float), (n,))
    return pos / r_g[:, None], ex, ey


def turned(ex, ey, beta):
    """R(−β) e [mm] of eccentricities ``ex``, ``ey`` (n,) at angles ``beta`` (n, c): the eccentricity
    seen from a space at β, (x, y) each (n, c)."""
    cb, sb = np.cos(beta), np.sin(beta)
    return cb * ex[:, None] + sb * ey[:, None], cb * ey[:, None] - sb * ex[:, None]


def engagement_rows(design: M.Design, errors: CircularSplineErrors | None = None) -> M.Design:
    """The batch Design of every engagement of every gear: n · Z_G · n_w rows in the order (gear,
    space j, lobe l). ``design`` is a batch of n gears with one tooth count (fields (n,) or scalars)."""
    n = M.batch_size(design)
    z_g = np.unique(np.asarray(design.z_circ, dtype=float))
    if z_g.size != 1:
        raise ValueError("engagement_rows: every gear of a batch must have the same z_circ")
    z_g = int(z_g[0])
    nw = int(design.waves)
    dth, ex, ey = space_errors(design, errors)
    p = 2 * math.pi / z_g
    j = np.arange(z_g, dtype=float)
    lobes = np.arange(nw, dtype=float)
    shape = (n, z_g, nw)
    sx, sy = turned(ex, ey, j[None, :] * p + dth)                   # R(−β_j) e, (n, Z_G)
    turn = -(lobes[None, None, :] * p + dth[:, :, None])
    rows = lambda a: np.broadcast_to(a, shape).reshape(-1)
    idx = np.repeat(np.arange(n), z_g * nw)
    return M.take_designs(design, idx).with_(psi_centre=rows(2 * math.pi * lobes[None, None, :] / nw),
                      cs_turn=rows(turn), cs_shift_x=rows(sx[:, :, None]), cs_shift_y=rows(sy[:, :, None]))


def lobe_options(design: M.Design, opts: R.Options | None = None) -> R.Options:
    """The evaluation options of one engagement: the sweep spans one lobe window, 2π/n_w."""
    opts = opts or R.Options()
    return replace(opts, period=2 * math.pi / int(design.waves))


def gear_options(design: M.Design, opts: R.Options | None = None) -> R.Options:
    """The options with which :func:`evaluate_teeth` evaluates the engagements of its gears: those of
    :func:`lobe_options`, the Z_G · n_w rows of each gear one group (reference.Options.group_size:
    only each gear's least values are of use to :func:`reduce_rows`, so a row's refinements stop
    where they cannot go below its gear's bounds; the reduced results are those without, bit for bit)
    and no engaged-teeth thresholds (:func:`reduce_rows` keeps no engaged teeth; the sweep then skips
    more samples, the minima unchanged)."""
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


# ------------------------------------------------------------------ engagements bounded by a rigid motion

RIGID_DENSITY = 8       # the nominal engagement's samples per step of the engagements' sweep
RIGID_ANCHORS = 6       # engagements of each gear evaluated first, whose least values bound the gear's
RIGID_GUESSES = 64      # engagements of each gear (the lowest bounds) sampled once to choose the anchors
RIGID_MIN_ROWS = 4096   # engagements of a batch from which evaluate_teeth bounds them (its extra calls' cost)
RIGID_BLOCKS = 8        # blocks of spaces whose perfect engagement is moved by the eccentricity (valleys)
SWEEP_VALUES = 1 << 20  # nominal samples (rows × ψ) a sweep call takes at most


def nominal_rows(design: M.Design) -> M.Design:
    """The engagements of a perfect circular spline (no errors) of each gear and lobe: n · n_w rows in
    the order (gear, lobe), each as :func:`engagement_rows` gives space 0 of that lobe without errors."""
    n = M.batch_size(design)
    nw = int(design.waves)
    z_g = int(np.asarray(design.z_circ).flat[0])
    lobes = np.tile(np.arange(nw, dtype=float), n)
    return M.take_designs(design, np.repeat(np.arange(n), nw)).with_(
        psi_centre=2 * math.pi * lobes / nw, cs_turn=-lobes * (2 * math.pi / z_g),
        cs_shift_x=np.zeros(n * nw), cs_shift_y=np.zeros(n * nw))


def rigid_offsets(design: M.Design, errors: CircularSplineErrors, r_max) -> np.ndarray:
    """ε (n · Z_G · n_w,) [mm], in the order of :func:`engagement_rows`: how far the circular spline's
    errors move, against the engagement of a perfect circular spline of the same lobe
    (:func:`nominal_rows`), any point the metrics use; ``r_max`` (n · n_w,): kernels.psi_bound.
    point_radius of the nominal rows.

    Engagement (j, l) places the tooth by G_j(x) = R(−l p − δθ_j) x + R(−β_j) e, the perfect one by
    G_0(x) = R(−l p) x (x = P(ψ) of a point of the tooth: the same for both). So a flexspline point
    moves by |G_j(x) − G_0(x)| ≤ |δθ_j| |x| + |e|, and a circular spline point q seen from the tooth
    by |G_j⁻¹(q) − G_0⁻¹(q)| = |R(δθ_j)(q − R(−β_j) e) − q| ≤ |δθ_j| |q| + |e|; |x|, |q| ≤ r_max at
    every ψ.
    Each metric is a signed distance of moved points to a fixed body (or the least of such), so it
    is 1-Lipschitz in their displacement: |h_jl(ψ) − h_0l(ψ)| ≤ ε_jl at every ψ. (With a margin for
    rounding: ε (1 + 1e-9) + 1e-12.)"""
    n = M.batch_size(design)
    nw = int(design.waves)
    dth, ex, ey = space_errors(design, errors)
    e = np.hypot(ex, ey)
    r = np.asarray(r_max, dtype=float).reshape(n, 1, nw)
    eps = np.abs(dth)[:, :, None] * r + e[:, None, None]
    return (eps * (1 + 1e-9) + 1e-12).reshape(-1)


def _sweep(backend, design: M.Design, psi):
    """(h_RG, h_GR, gap_c) [mm] (n, k) float64 at ``psi``, by ``backend`` (None: the NumPy reference)."""
    if backend is None:
        cl = R.Clearance(design)
        psi = np.asarray(psi, dtype=float)
        return cl.sweep(np.broadcast_to(psi, (cl.n, psi.shape[-1])))
    return tuple(np.asarray(v, dtype=float) for v in backend.sweep(design, psi))


def nominal_bounds(nominal: M.Design, opts: R.Options, backend=None, intervals: bool = False):
    """Lower bounds (m, 3) [mm] of h_RG, h_GR and gap of each nominal row (:func:`nominal_rows`) at
    every ψ that an evaluation of its lobe's engagements with ``opts`` (its period P, k samples of
    step s) reads: [−P/2 − DEEP_STRIDE s, P/2 + DEEP_STRIDE s] (its sweep and its refinements' brackets,
    at most ± DEEP_STRIDE steps about a sample); and the ψ (m,) of the lowest sampled gap.

    Each metric is L-Lipschitz in ψ (L: kernels.pipeline.psi_bounds, valid at any ψ), so over an
    interval between samples a, b it is at least (f_a + f_b − L |b − a|)/2. The rows are sampled by
    ``backend``'s sweep at step s over that span, then RIGID_DENSITY times finer in every interval
    whose bound is below the metric's lowest sample (the others' bounds are not below it); the
    bound is the least over the intervals, less PRUNE_MARGIN for the samples' rounding. The gap is
    bounded so only where no sample's bodies overlap (there gap_c is the gap); elsewhere −inf.
    ``intervals``: also the ψ samples (k,) and every interval's bound (m, k − 1, 3), PRUNE_MARGIN
    subtracted, the gap's −inf where the row's is."""
    period = float(opts.period)
    step = period / (int(opts.psi_samples) - 1)
    reach = R.DEEP_STRIDE * step
    k = int(opts.psi_samples) + 2 * R.DEEP_STRIDE
    psi = np.linspace(-period / 2 - reach, period / 2 + reach, k)
    h = psi[1] - psi[0]
    lip = P.psi_bounds(nominal, opts, np.float64)[:, None]
    vals = np.stack(_sweep(backend, nominal, psi), axis=-1)                    # (m, k, 3)
    bound = 0.5 * (vals[:, :-1] + vals[:, 1:] - (lip * h)[..., None])          # (m, k − 1, 3)
    low = vals.min(axis=1)                                                     # (m, 3)
    at = psi[np.argmin(vals[:, :, 2], axis=1)]
    apart = low[:, 2] >= 0.0
    fine = (bound < low[:, None, :]).any(axis=2)                               # intervals to sample finer
    rows, iv = np.nonzero(fine)
    if rows.size:
        d = RIGID_DENSITY
        t = np.arange(1, d) / d
        sub_psi = psi[iv][:, None] + h * t[None, :]                            # (p, d − 1)
        sub = np.empty((rows.size, d - 1, 3))
        per = max(1, SWEEP_VALUES // (d - 1))
        for start in range(0, rows.size, per):
            q = slice(start, start + per)
            sub[q] = np.stack(_sweep(backend, M.take_designs(nominal, rows[q]), sub_psi[q]), axis=-1)
        pts = np.concatenate([vals[rows, iv][:, None], sub, vals[rows, iv + 1][:, None]], axis=1)
        refined = (0.5 * (pts[:, :-1] + pts[:, 1:] - (lip[rows] * (h / d))[:, :, None])).min(axis=1)
        bound[rows, iv] = np.maximum(bound[rows, iv], refined)   # both are bounds: the finer is higher
        # the finer samples' gaps: the ψ of the lowest, and bodies overlapping there
        j = np.argmin(sub[:, :, 2], axis=1)
        cand = sub[np.arange(rows.size), j, 2]
        least = low[:, 2].copy()
        np.minimum.at(least, rows, cand)
        pick = (cand < low[rows, 2]) & (cand == least[rows])
        at[rows[pick]] = sub_psi[pick, j[pick]]
        apart &= least >= 0.0
    bound -= R.PRUNE_MARGIN
    bound[:, :, 2] = np.where(apart[:, None], bound[:, :, 2], -np.inf)
    out = bound.min(axis=1)
    return (out, at, psi, bound) if intervals else (out, at)


def _interval_bounds(backend, design: M.Design, rows, psi, iv, lip):
    """Lower bounds (p, 3) [mm] of h_RG, h_GR and gap of the rows ``rows`` (p,) of ``design`` over the
    intervals [psi[iv], psi[iv + 1]] (p,), from RIGID_DENSITY + 1 samples of each by ``backend``'s
    sweep and their ψ-Lipschitz bounds ``lip`` (p,), less PRUNE_MARGIN; the gap's −inf where a
    sample's bodies overlap."""
    d = RIGID_DENSITY
    h = psi[1] - psi[0]
    pts = psi[iv][:, None] + h * (np.arange(d + 1) / d)[None, :]
    vals = np.empty((rows.size, d + 1, 3))
    per = max(1, SWEEP_VALUES // (d + 1))
    for start in range(0, rows.size, per):
        q = slice(start, start + per)
        vals[q] = np.stack(_sweep(backend, M.take_designs(design, rows[q]), pts[q]), axis=-1)
    out = (0.5 * (vals[:, :-1] + vals[:, 1:] - (lip * (h / d))[:, None, None])).min(axis=1) - R.PRUNE_MARGIN
    out[:, 2] = np.where(vals[:, :, 2].min(axis=1) >= 0.0, out[:, 2], -np.inf)
    return out


def moved_bounds(design, errors, backend, opts, eps, r_max, upper, bound0, psi, iv_bound):
    """A second lower bound of every engagement (evaluate_teeth, step 2), over the valley of its
    perfect engagement: (low (n, Z_G, n_w, 3) [mm], valley (n · n_w, k − 1) bool, apart (n · n_w,)).

    The valley of a perfect engagement (its intervals of ``psi`` whose bound ``iv_bound`` is below
    ``upper`` (U, per gear) + PRUNE_MARGIN + the largest ε_jl (``eps``) of its gear and lobe) is where
    an engagement's first bound can be below U + PRUNE_MARGIN: elsewhere each one's values are at
    least iv_bound − ε_jl, above it. There the perfect engagement moved by the eccentricity as seen
    from the middle of each of RIGID_BLOCKS blocks of spaces, s_b = R(−β̄_b) e, is bounded like the
    perfect one (:func:`_interval_bounds`); engagement j of block b differs from it by
    |G_j(x) − G_b(x)| ≤ |δθ_j| |x| + |s_j − s_b| at a flexspline point x and by
    |R(δθ_j)(q − s_j) − (q − s_b)| ≤ |δθ_j| (|q| + |e|) + |s_j − s_b| at a circular spline point q
    (s_j = R(−β_j) e; |x|, |q| ≤ ``r_max``), far below |e| for spaces of one block. So over the valley
    engagement j's metrics are at least ``low`` (+inf where the valley is empty). Gears whose perfect
    engagement overlaps (``apart`` False) get no valley; their engagements are all needed."""
    n, z_g, nw = eps.shape
    K = min(RIGID_BLOCKS, z_g)
    p = 2 * math.pi / z_g
    dth, ex, ey = space_errors(design, errors)
    e = np.hypot(ex, ey)
    emax = eps.max(axis=1).reshape(-1)                                        # (n · n_w,)
    thr = np.repeat(upper, nw, axis=0) + R.PRUNE_MARGIN + emax[:, None]
    apart = np.isfinite(bound0[:, 2])
    valley = (iv_bound < thr[:, None, :]).any(axis=2) & apart[:, None]     # (n · n_w, k − 1)
    if not valley.any():
        return np.full((n, z_g, nw, 3), np.inf), valley, apart
    block = (np.arange(z_g) * K) // z_g
    centre = np.array([np.flatnonzero(block == b).mean() for b in range(K)]) * p
    sx_b, sy_b = turned(ex, ey, np.broadcast_to(centre, (n, K)))                # (n, K)
    lobes = np.arange(nw, dtype=float)
    refs = M.take_designs(design, np.repeat(np.arange(n), K * nw)).with_(
        psi_centre=np.tile(2 * math.pi * lobes / nw, n * K), cs_turn=np.tile(-lobes * p, n * K),
        cs_shift_x=np.repeat(sx_b.reshape(-1), nw), cs_shift_y=np.repeat(sy_b.reshape(-1), nw))
    of_ref = (np.repeat(np.arange(n), K * nw) * nw + np.tile(np.arange(nw), n * K))  # its perfect row
    rows, iv = np.nonzero(valley[of_ref])
    lip = P.psi_bounds(refs, opts, np.float64)
    vb = np.full((n * K * nw, 3), np.inf)
    np.minimum.at(vb, rows, _interval_bounds(backend, refs, rows, psi, iv, lip[rows]))
    vb = vb.reshape(n, K, nw, 3)
    # each engagement against its block's moved perfect one
    sx_j, sy_j = turned(ex, ey, np.arange(z_g)[None, :] * p + dth)           # as engagement_rows
    off = np.hypot(sx_j - sx_b[:, block], sy_j - sy_b[:, block])           # (n, Z_G)
    r = np.asarray(r_max, dtype=float).reshape(n, 1, nw)
    eps_b = (np.abs(dth)[:, :, None] * (r + e[:, None, None]) + off[:, :, None]) * (1 + 1e-9) + 1e-12
    return vb[:, block] - eps_b[..., None], valley, apart                   # (n, Z_G, n_w, 3)


def _one_call(design: M.Design, errors, backend, o: R.Options, rigid) -> bool:
    """Whether :func:`evaluate_teeth` evaluates every engagement in one backend call (no rigid
    bounds: ``rigid`` off or not asked for, no circular spline errors, no pruning, few engagements)."""
    n = M.batch_size(design)
    per_gear = int(np.asarray(design.z_circ).flat[0]) * int(design.waves)
    if rigid is None:
        rigid = n * per_gear >= RIGID_MIN_ROWS and not getattr(backend, "gpu", False)
    moved = errors is not None and (errors.position is not None and np.any(errors.position)
                                    or np.any(errors.ecc_x) or np.any(errors.ecc_y))
    return not (rigid and moved and o.prune and per_gear > RIGID_ANCHORS and n)


@dataclass
class PreparedTeeth:
    """:func:`prepare_teeth`'s result: the engagement rows' options and the backend's prepared host
    side of them (kernels.backends.base.Backend.prepare; the rows themselves are not kept)."""
    opts: R.Options
    backend: object


def prepare_teeth(design: M.Design, errors: CircularSplineErrors | None = None, backend=None,
                  opts: R.Options | None = None, rigid: bool | None = None) -> PreparedTeeth | None:
    """The host side of ``evaluate_teeth(design, errors, backend, opts, rigid)`` made now, on the
    calling thread (NumPy only; explorer.montecarlo makes the next batch's while a GPU runs this
    one's): the backend's ``prepare`` of the engagement rows, where evaluate_teeth makes one
    backend call and the backend has something to make ahead (Warp on a GPU); else None. Pass it as
    ``evaluate_teeth(design, errors, backend, opts, rigid, prepared=...)``: the same results."""
    ahead = getattr(backend, "prepare", None)
    o = gear_options(design, opts)
    if ahead is None or not _one_call(design, errors, backend, o, rigid):
        return None
    with np.errstate(all="ignore"):
        made = ahead(engagement_rows(design, errors), o)
    return None if made is None else PreparedTeeth(o, made)


class SubmittedTeeth:
    """:func:`submit_teeth`'s handle: ``result()`` waits for the backend's kernels and reduces their
    rows per gear (:func:`reduce_rows`), as evaluate_teeth returns them."""

    def __init__(self, submitted, n: int, z_g: int, nw: int):
        self._submitted, self._shape = submitted, (n, z_g, nw)

    def result(self) -> dict:
        with np.errstate(all="ignore"):
            res = self._submitted.result()
        return reduce_rows(res, *self._shape)


def submit_teeth(design: M.Design, backend, prepared: PreparedTeeth) -> SubmittedTeeth:
    """``evaluate_teeth(design, ..., prepared=prepared)`` with the backend's kernels queued only
    (kernels.backends.base.Backend.submit): its ``result()`` is evaluate_teeth's dict, so that a
    caller can queue the next batch before it reads this one (explorer.montecarlo on a GPU). A
    backend without ``submit`` is evaluated now."""
    submit = getattr(backend, "submit", None)
    with np.errstate(all="ignore"):
        submitted = (Done(backend.evaluate(None, prepared.opts, prepared=prepared.backend)) if submit is None
                     else submit(None, prepared.opts, prepared=prepared.backend))
    return SubmittedTeeth(submitted, M.batch_size(design), int(np.asarray(design.z_circ).flat[0]),
                          int(design.waves))


def evaluate_teeth(design: M.Design, errors: CircularSplineErrors | None = None, backend=None,
                   opts: R.Options | None = None, rigid: bool | None = None,
                   prepared: PreparedTeeth | None = None) -> dict:
    """Every engagement of every gear of ``design`` (a batch of n gears as made) evaluated by
    ``backend`` (a kernels.backends backend; None: the NumPy reference), reduced per gear by
    :func:`reduce_rows`, evaluated with :func:`gear_options`. Lengths in mm, angles in rad.

    ``rigid`` (with circular spline errors and opts.prune; None: off on a GPU, whose Monte Carlo the
    host's work per call sets the pace of (the extra calls cost more than they save there), else for
    batches of RIGID_MIN_ROWS engagements or more): an engagement whose minima cannot be its gear's least is
    evaluated at its fixed ψ only (backlash, radial clearances; reference.Options.minima False). Its
    circular spline errors are a rigid motion of the perfect engagement of its lobe (nominal_rows),
    which moves no point the metrics use farther than ε_jl (:func:`rigid_offsets`), so each of its
    metrics is at least the perfect one's lower bound (:func:`nominal_bounds`) − ε_jl at every ψ it
    reads.

    1. RIGID_ANCHORS engagements of each gear are evaluated, as one group (of its RIGID_GUESSES
       engagements of the lowest bounds, those lowest in any metric at the ψ of the perfect
       engagement's lowest gap, sampled by the backend's sweep: a guess, which only the speed
       depends on): U, each metric's least result of them, is at least the
       gear's least.
    2. Every other engagement whose bound is below U + PRUNE_MARGIN in some metric, and also its
       second bound where the perfect engagement's can be that low (:func:`moved_bounds`: the
       perfect engagement moved by the eccentricity as seen from its block of spaces), is evaluated,
       each gear's one group led by the anchors that hold U (evaluated again, their results dropped:
       the group's bounds are then at most U).
    3. The rest have every minimum above U + PRUNE_MARGIN, so above the gear's least (a float32
       result is within PRUNE_MARGIN of the exact value): they are evaluated at fixed ψ only.

    So per gear every result of reduce_rows, the least values with their ψ, space and lobe, backlash,
    the radial clearances and feasible, is that of evaluating every engagement. A gear whose perfect
    engagement's bodies overlap at some sample has every engagement evaluated.

    ``prepared``: :func:`prepare_teeth` of the same arguments (the backend's host side taken, not
    made again; the backend is called with no design, its prepared blocks holding every input)."""
    n = M.batch_size(design)
    z_g = int(np.asarray(design.z_circ).flat[0])
    nw = int(design.waves)
    if prepared is not None:
        return submit_teeth(design, backend, prepared).result()
    rows = engagement_rows(design, errors)
    o = gear_options(design, opts)
    call = (lambda d, oo: R.evaluate(d, oo)) if backend is None else (lambda d, oo: backend.evaluate(d, oo))
    per_gear = z_g * nw
    if _one_call(design, errors, backend, o, rigid):
        with np.errstate(all="ignore"):
            res = call(rows, o)
        return reduce_rows(res, n, z_g, nw)
    with np.errstate(all="ignore"):
        nominal = nominal_rows(design)
        bound0, at, psi_n, iv_bound = nominal_bounds(nominal, o, backend, intervals=True)  # (n · n_w, 3)
        r_max = PB.point_radius(R.Clearance(nominal), o.period)
        eps = rigid_offsets(design, errors, r_max).reshape(n, z_g, nw)
        low = bound0.reshape(n, 1, nw, 3) - eps[..., None]           # each row's lower bounds
        low = low.reshape(n, per_gear, 3)
        # the anchors: of the RIGID_GUESSES engagements of each gear lowest in their bounds, the lowest
        # of each metric at the perfect engagement's lowest gap's ψ, ranks merged
        g_count = min(RIGID_GUESSES, per_gear)
        cand = np.sort(np.argsort(low.min(axis=2), axis=1, kind="stable")[:, :g_count], axis=1)   # (n, G)
        picked = (cand + per_gear * np.arange(n)[:, None]).reshape(-1)
        lobe = picked % nw
        gear = picked // per_gear
        guess = _sweep(backend, M.take_designs(rows, picked), at.reshape(n, nw)[gear, lobe][:, None])
        score = np.stack([v[:, 0] for v in guess], axis=-1).reshape(n, g_count, 3)
        rank = np.argsort(np.argsort(score, axis=1, kind="stable"), axis=1, kind="stable").min(axis=2)
        anchor = np.sort(np.take_along_axis(cand, np.argsort(rank, axis=1, kind="stable")[:, :RIGID_ANCHORS],
                                            axis=1), axis=1)
        first = (anchor + per_gear * np.arange(n)[:, None]).reshape(-1)
        res1 = call(M.take_designs(rows, first), replace(o, group_size=RIGID_ANCHORS))
        mins = np.stack([np.asarray(res1[f"min_{m}"], dtype=float).reshape(n, RIGID_ANCHORS)
                         for m in R.METRICS], axis=-1)                        # (n, A, 3)
        upper = mins.min(axis=1)                                              # (n, 3)
        need = (low < upper[:, None, :] + R.PRUNE_MARGIN).any(axis=2).reshape(-1)
        # and the second bound, of the perfect engagement moved by the eccentricity, in its valley
        low2, _, apart = moved_bounds(design, errors, backend, o, eps, r_max, upper, bound0, psi_n, iv_bound)
        need &= ((low2 < upper[:, None, None, :] + R.PRUNE_MARGIN).any(axis=-1)
                 | ~apart.reshape(n, 1, nw)).reshape(-1)
        need[first] = False
        rest = ~need
        rest[first] = False
        third = np.flatnonzero(rest)
        parts = [(first, res1)]
        counts = need.reshape(n, per_gear).sum(axis=1)
        if counts.any():
            # each gear's needed rows one group, after its anchors that hold a least value (evaluated
            # again, their results dropped): the group's bounds are then at most the anchors' least
            holders = np.argmin(mins, axis=1)                                 # (n, 3) anchor of each least
            order, sizes, keep = [], [], []
            for q in np.flatnonzero(counts):
                lead = first[q * RIGID_ANCHORS + np.unique(holders[q])]
                body = q * per_gear + np.flatnonzero(need[q * per_gear:(q + 1) * per_gear])
                order += [lead, body]
                keep.append(np.concatenate([np.zeros(lead.size, bool), np.ones(body.size, bool)]))
                sizes.append(lead.size + body.size)
            order = np.concatenate(order)
            keep = np.concatenate(keep)
            res2 = call(M.take_designs(rows, order), replace(o, group_size=tuple(sizes)))
            parts.append((order[keep], {k_: np.asarray(v)[keep] for k_, v in res2.items()}))
        if third.size:
            parts.append((third, call(M.take_designs(rows, third), replace(o, minima=False))))
    res = {}
    for idx, part in parts:
        for key, v in part.items():
            v = np.asarray(v)
            if key not in res:
                res[key] = np.zeros((n * per_gear,) + v.shape[1:], dtype=v.dtype)
            res[key][idx] = v
    return reduce_rows(res, n, z_g, nw)
