"""Design inputs, input rules and gear geometry of the clearance model (MODEL.md §1, §2).

Units inside this module: lengths in mm, angles in radians. The user interface converts degrees and
micrometres; every rule error names the parameter the way the CLI and study files spell it
(``z_flex`` here is ``--z-flex`` on the command line).

Conventions (MODEL.md): angles are counter-clockwise from +y; a point at polar (r, θ) is
(x, y) = (−r sin θ, r cos θ). Flexspline = R (external, Z_R teeth), circular spline = G (internal,
Z_G = Z_R + n_w teeth). A positive internal-gear profile shift ξ_G moves the circular spline's profile
away from its centre (larger tip and root radii, wider spaces).
"""
from __future__ import annotations

import math
import os
import threading
from dataclasses import dataclass, field, fields, replace
from typing import NamedTuple

import numpy as np

from . import kinematics as K
from .errors import InputError

MODEL_VERSION = "2.0"   # 2.0: exact inextensible kinematics (MODEL.md §2.1), the default
MAX_MODULE = 100.0   # mm; larger values are typing errors, not gears
MIN_MODULE = 1e-3    # mm; a 1 µm module is no gear (and float32 kernels underflow far below it)
MAX_TEETH = 100_000  # Z_R, Z_G: no strain wave gear has more; bounds every later float conversion
MAX_ORDER = 64       # n_w and harmonic orders n of w(ψ): a wave generator has no finer shape features
MAX_SHIFT = 100.0    # |ξ|: profile shifts of real gears lie within about ±2; beyond 100 is a typing error
MAX_COEFF = 10.0     # h_a*, c*: tooth-height coefficients (1 and 0.25 typical)
MAX_W_FRACTION = 0.1  # |w(ψ)| < 0.1 r_R for every ψ (MODEL.md §1's w0 rule, for the whole shape)

# resource limits of one evaluation (estimate_resources): the sweep of one design, the grid of a study
MAX_PSI_SAMPLES = 1_000_000   # π / 1e6 rad = 3e-6 rad a step: finer than the refinement needs
MAX_GRID_DESIGNS = 10**9      # designs of one study grid
MEMORY_FRACTION = 0.5         # of the machine's physical memory, for one evaluation batch
REF_BYTES_PER_POINT = 4400    # NumPy reference, peak bytes per design·ψ point (measured 4.1 kB worst)
REF_CHUNK_POINTS = 1 << 17    # design·ψ points the reference evaluates at once (reference.evaluate)
KERNEL_BYTES_PER_POINT = 8    # Warp/OpenCL: deep-sample arrays, (4 reals + 1 index) / 6 samples
POINTS_PER_S = 5000           # conservative design·ψ points per second (NumPy on one CPU core)




@dataclass(frozen=True)
class Design:
    """One design, or a batch of designs when some fields are arrays (they broadcast together).

    z_flex, z_circ: tooth numbers; module [mm]; pressure_angle [rad]; x_*: profile shift coefficients;
    ha_*: addendum coefficients; c_*: tip-clearance coefficients (h_f* = h_a* + c*); waves: n_w;
    w0 [mm]: the cosine-cam amplitude a_{n_w}; harmonics: further terms of w(ψ) as (n, a_n, b_n) with
    a_n, b_n in mm; neutral_radius [mm] or None for r_R.

    kinematics: "exact" (MODEL.md §2.1, the default: the rim inextensible, teeth placed by arc length
    along the neutral curve) or "first-order" (§2.2, Ivanov's linearisation, the earlier results);
    cam: the neutral curve's shape under exact kinematics, "cosine" (ρ = r_m + c + a cos n_wφ) or
    "ellipse" (n_w = 2: the outward offset by cam_offset [mm] of an elliptical cam); w0 is always the
    radial displacement at the major axis. One kinematics, cam and cam_offset per batch.

    The remaining fields place one engagement of a made (not nominal) gear; their defaults give the
    nominal tooth 0 against space 0 (MODEL.md §2) and change nothing:
    scale_flex, scale_circ: linear thermal scale factors 1 + α ΔT of the flexspline (with its wave
    generator: radii, neutral radius and w(ψ)) and of the circular spline; psi_centre [rad]: the sweep
    runs over ψ_centre + ψ (the engagement under wave-generator lobe l has ψ_centre = 2πl/n_w);
    cs_turn [rad], cs_shift_x, cs_shift_y [mm]: the tooth frame is turned by cs_turn about the circular
    spline's centre, then moved by (cs_shift_x, cs_shift_y) in the circular spline frame (the frame of
    the space the tooth engages: its pitch error and the circular spline's eccentricity).
    """

    z_flex: object
    z_circ: object
    module: object
    pressure_angle: object = math.radians(20.0)
    x_flex: object = 0.0
    x_circ: object = 0.0
    ha_flex: object = 1.0
    ha_circ: object = 1.0
    c_flex: object = 0.25
    c_circ: object = 0.25
    waves: int = 2
    w0: object = 0.0
    harmonics: tuple = field(default_factory=tuple)
    neutral_radius: object = None
    scale_flex: object = 1.0
    scale_circ: object = 1.0
    psi_centre: object = 0.0
    cs_turn: object = 0.0
    cs_shift_x: object = 0.0
    cs_shift_y: object = 0.0
    kinematics: str = "exact"
    cam: str = "cosine"
    cam_offset: float = 0.0

    def with_(self, **kw) -> "Design":
        return replace(self, **kw)


class Geometry(NamedTuple):
    """Derived constants of both gears (arrays broadcast over the design batch); lengths in mm."""

    z_r: np.ndarray
    z_g: np.ndarray
    r_r: np.ndarray      # flexspline reference radius
    r_br: np.ndarray     # base radius
    r_ar: np.ndarray     # tip radius
    r_fr: np.ndarray     # root radius
    beta_br: np.ndarray  # half angle of a tooth at the base circle
    r_lo: np.ndarray     # foot of the involute flank: max(r_fR, r_bR)
    tau_ar: np.ndarray   # half angle of the tooth at its tip
    tau_lo: np.ndarray   # half angle of the tooth at r_lo (= β_bR where a radial line runs to the root)
    l_ar: np.ndarray     # roll length sqrt(r² − r_b²) at the tip
    l_lo: np.ndarray     # roll length at r_lo
    hp_r: np.ndarray     # half pitch angle π / Z_R
    r_g: np.ndarray      # circular spline reference radius
    r_bg: np.ndarray
    r_ag: np.ndarray     # tip radius (inner)
    r_fg: np.ndarray     # root radius (outer)
    beta_bg: np.ndarray  # half angle of a tooth SPACE at the base circle
    tau_ag: np.ndarray   # half angle of the space at the circular spline's tip circle
    tau_fg: np.ndarray   # half angle of the space at its root circle
    l_ag: np.ndarray
    l_fg: np.ndarray
    pitch_g: np.ndarray  # angular pitch 2π / Z_G
    psi_c: np.ndarray    # the engagement's ψ_centre [rad] (Design.psi_centre)
    turn: np.ndarray     # Design.cs_turn [rad]
    sx: np.ndarray       # Design.cs_shift_x [mm]
    sy: np.ndarray       # Design.cs_shift_y [mm]


def inv(alpha):
    """The involute function inv α = tan α − α."""
    return np.tan(alpha) - alpha


def inv_arccos(u):
    """inv(arccos u) = √(1 − u²)/u − arccos u, for 0 < u ≤ 1 (no tangent needed)."""
    return np.sqrt(np.maximum(1.0 - u * u, 0.0)) / u - np.arccos(np.minimum(u, 1.0))


def half_angle(r, r_b, beta_b):
    """τ(r) = β_b − inv(arccos(r_b / r)): half angle of the tooth (flexspline) or space (circular
    spline) at radius r ≥ r_b."""
    return beta_b - inv_arccos(np.minimum(r_b / r, 1.0))


def geometry(d: Design) -> Geometry:
    """Gear geometry of MODEL.md §1 (no checks; call :func:`validate` first)."""
    m = np.asarray(d.module, dtype=float)
    a0 = np.asarray(d.pressure_angle, dtype=float)
    z_r = np.asarray(d.z_flex, dtype=float)
    z_g = np.asarray(d.z_circ, dtype=float)
    xr = np.asarray(d.x_flex, dtype=float)
    xg = np.asarray(d.x_circ, dtype=float)
    ha_r = np.asarray(d.ha_flex, dtype=float)
    ha_g = np.asarray(d.ha_circ, dtype=float)
    c_r = np.asarray(d.c_flex, dtype=float)
    c_g = np.asarray(d.c_circ, dtype=float)
    ca, ta, inv0 = np.cos(a0), np.tan(a0), inv(a0)

    s_r = np.asarray(d.scale_flex, dtype=float)
    s_g = np.asarray(d.scale_circ, dtype=float)
    m_r, m_g = m * s_r, m * s_g            # thermal expansion scales every length of a gear

    r_r = m_r * z_r / 2
    r_br = r_r * ca
    r_ar = r_r + m_r * (xr + ha_r)
    r_fr = r_r - m_r * (ha_r + c_r - xr)
    beta_br = (np.pi + 4 * xr * ta) / (2 * z_r) + inv0
    r_lo = np.maximum(r_fr, r_br)
    tau_ar = half_angle(r_ar, r_br, beta_br)
    tau_lo = half_angle(r_lo, r_br, beta_br)
    l_ar = np.sqrt(r_ar**2 - r_br**2)
    l_lo = np.sqrt(np.maximum(r_lo**2 - r_br**2, 0.0))

    r_g = m_g * z_g / 2
    r_bg = r_g * ca
    r_ag = r_g + m_g * (xg - ha_g)
    r_fg = r_g + m_g * (xg + ha_g + c_g)
    beta_bg = (np.pi + 4 * xg * ta) / (2 * z_g) + inv0
    tau_ag = half_angle(r_ag, r_bg, beta_bg)
    tau_fg = half_angle(r_fg, r_bg, beta_bg)
    l_ag = np.sqrt(np.maximum(r_ag**2 - r_bg**2, 0.0))
    l_fg = np.sqrt(np.maximum(r_fg**2 - r_bg**2, 0.0))

    arrs = np.broadcast_arrays(z_r, z_g, r_r, r_br, r_ar, r_fr, beta_br, r_lo, tau_ar, tau_lo, l_ar,
                               l_lo, np.pi / z_r, r_g, r_bg, r_ag, r_fg, beta_bg, tau_ag, tau_fg, l_ag,
                               l_fg, 2 * np.pi / z_g, d.psi_centre, d.cs_turn, d.cs_shift_x, d.cs_shift_y)
    return Geometry(*[np.array(a, dtype=float) for a in arrs])


def neutral_radius(d: Design):
    """r_m: the given neutral radius, or r_R by default (the article's choice); times scale_flex."""
    s = np.asarray(d.scale_flex, dtype=float)
    r_r = np.asarray(d.module, dtype=float) * s * np.asarray(d.z_flex, dtype=float) / 2
    return r_r if d.neutral_radius is None else np.asarray(d.neutral_radius, dtype=float) * s + 0 * r_r


def wave_harmonics(d: Design):
    """All terms of w(ψ) as a list of (n, a_n, b_n): the cosine cam a_{n_w} = w0 first, then the
    extra harmonics of the design. a_n, b_n are in mm (scalars or arrays), times scale_flex (the
    wave generator expands with the flexspline)."""
    s = np.asarray(d.scale_flex, dtype=float)
    terms = [(int(d.waves), np.asarray(d.w0, dtype=float) * s, np.asarray(0.0))]
    for n, a, b in d.harmonics:
        terms.append((int(n), np.asarray(a, dtype=float) * s, np.asarray(b, dtype=float) * s))
    return terms


def unique_rows(table):
    """The distinct rows of a 2-D array ``table`` (n, c): (first, index), ``first`` (u,) the first row
    of each distinct one, in the lexicographic order of their values (that of np.unique(axis=0)),
    ``index`` (n,) each row's. Rows are equal where every column compares equal (so 0.0 and −0.0 are
    one value). Column by column: a constant column costs one comparison, another one np.unique of its
    values, the codes combined in mixed radix and made dense again: on 131 072 designs of a grid,
    milliseconds where np.unique(axis=0) took 0.2–0.3 s (issue 20: the host side of a GPU evaluation).
    Where most rows repeat the one before, only the first row of each run is sorted."""
    table = np.asarray(table)
    n = table.shape[0]
    if n > 2 and table.ndim == 2:
        # runs of equal consecutive rows (a Monte Carlo batch: each sample's engagements) are found
        # by one comparison and sorted once, by their first rows
        new = np.ones(n, dtype=bool)
        new[1:] = (table[1:] != table[:-1]).any(axis=1)
        heads = np.flatnonzero(new)
        if 2 * heads.size <= n:
            first, index = unique_rows(table[heads])
            return heads[first], index[np.cumsum(new) - 1]
    varying = [j for j in range(table.shape[1] if table.ndim == 2 else 0)
               if n and not bool((table[:, j] == table[0, j]).all())]
    if len(varying) == 1:                       # one column's values are the rows' order
        _, first, index = np.unique(table[:, varying[0]], return_index=True, return_inverse=True)
        return first, np.asarray(index).reshape(-1)
    code = np.zeros(n, dtype=np.int64)
    size = 1                                    # the codes are < size
    for j in varying:                           # a constant column adds nothing to the codes
        values, inv = np.unique(table[:, j], return_inverse=True)
        if size * values.size >= 1 << 62:       # keep the mixed radix inside int64: make it dense
            _, code = np.unique(code, return_inverse=True)
            size = int(code.max()) + 1
        code = code * values.size + inv.reshape(-1)
        size *= values.size
    _, first, index = np.unique(code, return_index=True, return_inverse=True)
    return first, np.asarray(index).reshape(-1)


def exact_kinematics_unique(d: Design, cam=None, cam_offset=None, tol=K.SERIES_TOL):
    """kernels.kinematics.solve for the distinct wave generators of a (batch) ``model.Design``, with which of them
    each design has: returns (kin, index), ``kin`` of the u distinct wave generators (the kinematics do
    not depend on the profile shifts or tooth shapes, so a grid over ξ has one), ``index`` (n,) int
    into it. w0 and the harmonics come from ``model.wave_harmonics`` (its first term, the cam's
    w0 cos n_wψ, separated from the extra harmonics), r_m from ``model.neutral_radius``, the cam and its
    offset from the design (or the arguments); every length times scale_flex (the wave generator
    expands with the flexspline), the offset included."""
    runs = offset_runs(d)
    if runs is not None:        # one wave generator a run (a gear's engagements): compared once
        kin, index = exact_kinematics_unique(take_designs(d, runs[0]), cam, cam_offset, tol)
        return kin, index[runs[1]]
    cam = getattr(d, "cam", "cosine") if cam is None else cam
    t = getattr(d, "cam_offset", 0.0) if cam_offset is None else cam_offset
    n = batch_size(d)
    terms = wave_harmonics(d)
    vec = lambda x: np.array(np.broadcast_to(np.asarray(x, dtype=float), (n,)))
    s = vec(d.scale_flex)
    cols = [vec(terms[0][1]), vec(neutral_radius(d)), vec(t) * s]
    cols += [vec(a) for _, a, _ in terms[1:]] + [vec(b) for _, _, b in terms[1:]]
    table = np.stack(cols, axis=1)
    first, index = unique_rows(table)
    uniq = table[first]
    h = len(terms) - 1
    harm = None
    if h:
        orders = np.array([k for k, _, _ in terms[1:]], dtype=int)
        harm = (orders, uniq[:, 3:3 + h], uniq[:, 3 + h:])
    key = (cam, int(d.waves), float(tol), tuple(int(k) for k, _, _ in terms[1:]))
    kin = _solved(key, uniq)
    if kin is None:
        kin = K.solve(cam, int(d.waves), uniq[:, 0], uniq[:, 1], harm, uniq[:, 2], tol=tol)
        _keep_solved(key, uniq, kin)
    return kin, index


KIN_CACHE_BATCHES = 4      # batches of solved wave generators kept (a Monte Carlo batch's: ≈ 4 MB each) ...
KIN_CACHE_ROWS = 8192      # ... of at most this many wave generators each
_kin_cache: list = []      # (key, {row bytes: index}, kin, last term of each), the newest last
_kin_lock = threading.Lock()


def _solved(key, uniq):
    """The kinematics of the wave generators ``uniq`` (u, c) (exact_kinematics_unique's table rows under
    ``key``: cam, n_w, tolerance, harmonic orders) if a batch solved lately holds every one of them:
    its rows taken and cut to their own last term (each wave generator's series are its own, zero
    above its last term: kernels.kinematics.solve; so these are the numbers a solve of ``uniq`` gives,
    ``grid`` that of the batch they came from); else None. A Monte Carlo batch's wave generators are
    asked for by every backend call of kernels.teeth.evaluate_teeth, each a part of the batch."""
    rows = [r.tobytes() for r in np.ascontiguousarray(uniq)]
    with _kin_lock:
        for k, where, kin, last in reversed(_kin_cache):
            if k == key and all(r in where for r in rows):
                idx = np.array([where[r] for r in rows], dtype=np.int64)
                break
        else:
            return None
    top = int(last[idx].max()) if idx.size else 0
    part = kin.take(idx)
    cut = {name: getattr(part, name)[:, :top + 1] for name in K.SERIES_FIELDS}
    return replace(part, orders=part.orders[:top + 1], **cut)


def _keep_solved(key, uniq, kin):
    """Keep the solved batch for :func:`_solved` (the last KIN_CACHE_BATCHES batches of at most
    KIN_CACHE_ROWS wave generators)."""
    if kin.n > KIN_CACHE_ROWS:
        return
    for name in K.SERIES_FIELDS + ("r_m", "w0", "cam_offset", "h_a", "h_b", "c", "a_c", "b_c", "delta",
                                   "length_error"):
        getattr(kin, name).flags.writeable = False      # kept: never changed in place by a caller
    nonzero = np.zeros(kin.r_cos.shape, dtype=bool)
    for name in K.SERIES_FIELDS:
        nonzero |= getattr(kin, name) != 0
    last = nonzero.shape[1] - 1 - np.argmax(nonzero[:, ::-1], axis=1)
    last[~nonzero.any(axis=1)] = 0
    where = {r.tobytes(): i for i, r in enumerate(np.ascontiguousarray(uniq))}
    with _kin_lock:
        _kin_cache.append((key, where, kin, last))
        del _kin_cache[:-KIN_CACHE_BATCHES]


def exact_kinematics(d: Design, cam=None, cam_offset=None, tol=K.SERIES_TOL) -> K.ExactKinematics:
    """kernels.kinematics.solve for every design of a (batch) ``model.Design`` (n wave generators, one per design,
    each distinct one solved once: :func:`exact_kinematics_unique`)."""
    kin, index = exact_kinematics_unique(d, cam, cam_offset, tol)
    return kin.take(index)


def symmetric_flags(d: Design, n: int) -> np.ndarray:
    """1 where the cycle is mirror-symmetric (w even in ψ: no sine terms), per design (int32, (n,));
    each minimum then occurs at ±ψ and is reported at +|ψ|."""
    flags = np.ones(n, dtype=bool)
    for _, _, b in wave_harmonics(d):
        flags &= np.broadcast_to(np.asarray(b, dtype=float) == 0, (n,))
    # an engagement turned or moved off the nominal (circular spline errors) has no mirror symmetry;
    # one centred on another lobe keeps it only if every harmonic repeats from lobe to lobe
    for f in ("cs_turn", "cs_shift_x", "cs_shift_y"):
        flags &= np.broadcast_to(np.asarray(getattr(d, f), dtype=float) == 0, (n,))
    if any(int(k) % int(d.waves) for k, _, _ in d.harmonics):
        flags &= np.broadcast_to(np.asarray(d.psi_centre, dtype=float) == 0, (n,))
    return flags.astype(np.int32)


def cycle_period(d: Design) -> float:
    """Length of ψ over which tooth 0 passes one engagement and every tooth is represented:
    2π/n_w when every harmonic of w is a multiple of n_w (MODEL.md §2), else the full turn 2π."""
    nw = int(d.waves)
    if all(int(n) % nw == 0 for n, _, _ in d.harmonics):
        return 2 * math.pi / nw
    return 2 * math.pi


def _bad(mask) -> bool:
    return bool(np.any(mask))


def _first(value, mask):
    v = np.broadcast_to(np.asarray(value, dtype=float), np.shape(mask)) if np.ndim(mask) else value
    if np.ndim(mask):
        return float(np.asarray(v)[np.asarray(mask)].flat[0])
    return float(v)


def _fmt(x) -> str:
    return f"{x:.6g}"


def whole_number(name: str, value, lo: int, hi: int, what: str = "") -> None:
    """Refuse a count (teeth, waves, a harmonic's order) that is not a whole number in [lo, hi],
    before any float arithmetic on it (a Python int of 400 digits does not convert to float).
    ``value`` is a number or an array of them; ``what`` names the unit in the rule (\"teeth\")."""
    unit = f" {what}" if what else ""
    arr = np.asarray(value) if not isinstance(value, int) else None
    if arr is not None and arr.dtype.kind in "iuf":
        if arr.dtype.kind == "f":
            frac = ~np.isfinite(arr) | (arr != np.round(arr))
            if _bad(frac):
                raise InputError(name, f"must be a whole number{unit} (got {_fmt(_first(arr, frac))})")
        out = (arr < lo) | (arr > hi)
        if _bad(out):
            raise InputError(name, f"must be a whole number{unit} from {lo} to {hi} (got {_fmt(_first(arr, out))})")
        return
    for v in np.ravel(np.asarray(value, dtype=object)):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise InputError(name, f"must be a whole number{unit} (got {v!r})")
        if isinstance(v, (float, np.floating)) and not (math.isfinite(v) and v == int(v)):
            raise InputError(name, f"must be a whole number{unit} (got {v!r})")
        if not lo <= v <= hi:
            got = str(v) if len(str(v)) <= 20 else f"a number of {len(str(v))} digits"
            raise InputError(name, f"must be a whole number{unit} from {lo} to {hi} (got {got})")


def wave_shape_bound(d: Design):
    """An upper bound of max over ψ of |w(ψ)| [mm] for w(ψ) = w0 cos n_w ψ + Σ (a_n cos nψ + b_n sin nψ):
    w0 + Σ √(a_n² + b_n²) (the triangle inequality; equal to the maximum when every term peaks at one ψ,
    as cosine terms do at ψ = 0). Per design of a batch; call after the amplitudes are found finite."""
    bound = np.abs(np.asarray(d.w0, dtype=float))
    for _, a, b in d.harmonics:
        bound = bound + np.hypot(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return bound


KINEMATICS = ("exact", "first-order")   # MODEL.md §2.1, §2.2; the first is the default
CAMS = ("cosine", "ellipse")            # the cam shapes of exact kinematics; the first is the default
MODEL_FIELDS = ("harmonics", "waves", "kinematics", "cam", "cam_offset")   # one per batch, not per design


def check_kinematics(d: Design) -> None:
    """The kinematics model's own rules (MODEL.md §2): a known model and cam, ``ellipse`` only with
    exact kinematics and two waves, a finite cam offset ≥ 0 only for ``ellipse``. Whether the cam's
    curve exists and keeps its length is checked where it is solved (kernels.kinematics)."""
    if d.kinematics not in KINEMATICS:
        raise InputError("kinematics", f"must be one of {', '.join(KINEMATICS)} (got {str(d.kinematics)[:40]!r})")
    if d.cam not in CAMS:
        raise InputError("cam", f"must be one of {', '.join(CAMS)} (got {str(d.cam)[:40]!r})")
    if d.cam == "ellipse" and d.kinematics != "exact":
        raise InputError("cam", "ellipse needs exact kinematics (first-order kinematics takes the cosine cam only)")
    if d.cam == "ellipse" and int(d.waves) != 2:
        raise InputError("cam", f"ellipse is a two-wave cam (got waves = {int(d.waves)})")
    try:
        t = float(d.cam_offset)
    except (TypeError, ValueError):
        raise InputError("cam_offset", "must be one number in mm") from None
    if not math.isfinite(t) or t < 0:
        raise InputError("cam_offset", "must be a finite number ≥ 0 mm")
    if t != 0 and d.cam != "ellipse":
        raise InputError("cam_offset", "applies to the ellipse cam only (the cosine cam is the neutral curve itself)")


def check_cam_curve(d: Design) -> None:
    """Under exact kinematics, that the cam's neutral curve exists, is star-shaped and keeps the rim's
    length (kernels.kinematics.solve on the batch's distinct wave generators; InputError naming the
    parameter otherwise)."""
    if d.kinematics == "exact":
        exact_kinematics_unique(d)


def validate(d: Design) -> list[str]:
    """Check every input rule of MODEL.md §1 (and those the geometry needs to exist); raise
    :class:`InputError` naming the first parameter that breaks a rule. Return the warnings.

    Besides MODEL.md's rules, every input is bounded before any arithmetic on it, so that nothing
    overflows or becomes NaN: MIN_MODULE ≤ m ≤ MAX_MODULE, Z ≤ MAX_TEETH, n_w and harmonic orders
    ≤ MAX_ORDER, |ξ| ≤ MAX_SHIFT, h_a*, c* ≤ MAX_COEFF, and the whole wave-generator shape within
    |w(ψ)| < 0.1 r_R (bounded by :func:`wave_shape_bound`), which keeps the deformed rim r_m + w > 0.4 r_R
    (r_m > 0.5 r_R) a curve the kinematics of MODEL.md §2 hold for."""
    def finite(name, value):
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError(name, "must be a number") from None
        if not np.all(np.isfinite(a)):
            raise InputError(name, "must be a finite number")
        return a

    for f in fields(d):
        if f.name in ("harmonics", "neutral_radius", "waves", "z_flex", "z_circ", "kinematics", "cam"):
            continue
        finite(f.name, getattr(d, f.name))
    whole_number("waves", d.waves, 1, MAX_ORDER)
    nw = int(d.waves)
    check_kinematics(d)
    whole_number("z_flex", d.z_flex, 20, MAX_TEETH, "teeth")
    whole_number("z_circ", d.z_circ, 20, MAX_TEETH + MAX_ORDER, "teeth")
    zr = np.asarray(d.z_flex, dtype=float)
    zg = np.asarray(d.z_circ, dtype=float)
    if _bad(zg - zr != nw):
        bad = zg - zr != nw
        raise InputError(
            "z_circ",
            f"must equal z_flex + {nw} (the circular spline has {nw} more teeth than the flexspline for "
            f"{nw} waves); got z_flex = {_fmt(_first(zr, bad))}, z_circ = {_fmt(_first(zg, bad))}")
    m = np.asarray(d.module, dtype=float)
    if _bad((m < MIN_MODULE) | (m > MAX_MODULE)):
        raise InputError("module", f"must lie between {MIN_MODULE:g} mm and {MAX_MODULE:g} mm")
    a0 = np.asarray(d.pressure_angle, dtype=float)
    if _bad((a0 <= 0) | (a0 >= math.radians(45))):
        raise InputError("pressure_angle", "must lie strictly between 0 and 45 degrees")
    for name in ("x_flex", "x_circ"):
        if _bad(np.abs(np.asarray(getattr(d, name), dtype=float)) > MAX_SHIFT):
            raise InputError(name, f"profile shift must lie within ±{MAX_SHIFT:g}")
    for name in ("ha_flex", "ha_circ"):
        h = np.asarray(getattr(d, name), dtype=float)
        if _bad((h <= 0) | (h > MAX_COEFF)):
            raise InputError(name, f"must be > 0 and ≤ {MAX_COEFF:g}")
    for name in ("c_flex", "c_circ"):
        c = np.asarray(getattr(d, name), dtype=float)
        if _bad((c < 0) | (c > MAX_COEFF)):
            raise InputError(name, f"must be ≥ 0 and ≤ {MAX_COEFF:g}")

    for name in ("scale_flex", "scale_circ"):
        if _bad(np.abs(np.asarray(getattr(d, name), dtype=float) - 1.0) > 0.01):
            raise InputError(name, "thermal scale factor 1 + α ΔT must lie within 1 ± 0.01")
    if _bad(np.abs(np.asarray(d.cs_turn, dtype=float)) > math.pi):
        raise InputError("cs_turn", "must lie within ± π rad")
    r_r = m * zr / 2
    w0 = np.asarray(d.w0, dtype=float)
    if _bad(w0 <= 0):
        raise InputError("w0", "must be > 0 mm (the wave generator's radial deformation)")
    if _bad(w0 >= MAX_W_FRACTION * r_r):
        bad = w0 >= MAX_W_FRACTION * r_r
        raise InputError("w0", f"must be < 0.1 r_R = {_fmt(_first(MAX_W_FRACTION * r_r, bad))} mm")
    for i, h in enumerate(d.harmonics):
        try:
            n, a, b = h
        except (TypeError, ValueError):
            raise InputError("harmonics", "each term must be (n, a_n, b_n)") from None
        try:
            whole_number("harmonics", n, 1, MAX_ORDER)
        except InputError:
            raise InputError("harmonics", f"order n must be a whole number from 1 to {MAX_ORDER} "
                             f"(got {n if len(str(n)) <= 20 else 'a number of %d digits' % len(str(n))})") from None
        finite("harmonics", a)
        finite("harmonics", b)
    if d.harmonics:
        with np.errstate(over="ignore"):        # a sum beyond float range is refused as inf
            wmax = wave_shape_bound(d)
        bad = wmax >= MAX_W_FRACTION * r_r
        if _bad(bad):
            raise InputError("harmonics", "the wave generator's shape must keep |w(ψ)| < 0.1 r_R = "
                             f"{_fmt(_first(MAX_W_FRACTION * r_r, bad))} mm everywhere: w0 + Σ √(a_n² + b_n²) "
                             f"= {_fmt(_first(wmax, bad))} mm")

    with np.errstate(all="ignore"):
        g = geometry(d)
    if _bad(g.r_fr <= 0):
        raise InputError("x_flex", "flexspline root radius must be > 0 (raise x_flex or lower "
                         "ha_flex + c_flex)")
    if _bad(g.r_ar <= g.r_br):
        raise InputError("x_flex", "flexspline tip radius must lie outside its base circle "
                         "(r_aR > r_bR): raise x_flex or ha_flex")
    if _bad(g.r_ag <= g.r_bg):
        raise InputError("x_circ", "circular spline tip radius must lie outside its base circle "
                         "(r_aG > r_bG): raise x_circ or lower ha_circ")
    if _bad(g.tau_ar <= 0):
        raise InputError("x_flex", "flexspline tooth is pointed (zero tip thickness): "
                         "lower x_flex or ha_flex")
    if _bad(g.tau_lo >= g.hp_r):
        raise InputError("x_flex", "flexspline tooth spaces close above the root circle "
                         "(teeth touch at the root): lower x_flex, or the root depth ha_flex + c_flex")
    if _bad(g.tau_fg <= 0):
        raise InputError("x_circ", "circular spline tooth space is pointed below its root circle: "
                         "lower x_circ or ha_circ + c_circ")
    if _bad(g.tau_ag >= g.pitch_g / 2):
        raise InputError("x_circ", "circular spline tooth is pointed (zero tip thickness): "
                         "change x_circ or lower ha_circ")
    if not all(np.all(np.isfinite(f)) for f in g):
        raise InputError("module", "the gear geometry is out of floating-point range")

    if d.neutral_radius is not None:
        rm = finite("neutral_radius", d.neutral_radius)
        if _bad((rm <= 0.5 * g.r_r) | (rm > g.r_ar)):
            raise InputError("neutral_radius", "must satisfy 0.5 r_R < r_m ≤ r_aR "
                             f"({_fmt(float(np.min(0.5 * g.r_r)))} < r_m ≤ {_fmt(float(np.min(g.r_ar)))} mm)")
    check_cam_curve(d)
    return warnings(d, g)


def warning_items(d: Design, g: Geometry | None = None) -> list[tuple[str, np.ndarray, str]]:
    """The non-fatal remarks of MODEL.md §1 as (axis, mask, text): ``mask`` says which designs of the
    batch each applies to, ``axis`` the one input it depends on besides the gear (x_flex or w0, a study
    grid's axis names), ``text`` the remark (its figure the worst over the batch)."""
    g = geometry(d) if g is None else g
    m = np.asarray(d.module, dtype=float)
    land = 2 * g.tau_ar * g.r_ar
    a0 = np.asarray(d.pressure_angle, dtype=float)
    x_min = np.asarray(d.ha_flex, dtype=float) - g.z_r * np.sin(a0) ** 2 / 2
    # pitch circle of the deformed flexspline at the major axis (ψ = 0)
    w_major = sum(a for _, a, _ in wave_harmonics(d))
    miss = np.abs(g.r_r + w_major - g.r_g)
    return [
        ("x_flex", np.asarray(land < 0.2 * m),
         f"flexspline tip land narrower than 0.2 m ({_fmt(float(np.min(land)) * 1000)} µm)"),
        ("x_flex", np.asarray(np.asarray(d.x_flex, dtype=float) < x_min),
         f"flexspline undercut: x_flex below ha_flex − Z_R sin²α0 / 2 = {_fmt(float(np.max(x_min)))}"),
        ("w0", np.asarray(miss > m),
         "deformed flexspline pitch circle at the major axis misses r_G by more than m "
         f"({_fmt(float(np.max(miss)))} mm)"),
    ]


def counted(text: str, count: int, total: int) -> str:
    """``text (count of total designs)``."""
    return f"{text} ({count} of {total} design{'' if total == 1 else 's'})"


def warnings(d: Design, g: Geometry | None = None) -> list[str]:
    """Non-fatal remarks of MODEL.md §1 (for a batch: how many designs each applies to)."""
    out = []
    for _, mask, text in warning_items(d, g):
        if mask.ndim == 0:
            if mask:
                out.append(text)
        elif mask.any():
            out.append(counted(text, int(mask.sum()), mask.size))
    return out


def stack_designs(designs) -> Design:
    """One batch Design (fields of shape (n,)) from single designs with the same number of waves:
    harmonics merged by order (a_n = b_n = 0 where a design lacks a term), a missing neutral radius
    becomes r_R. Every backend gives each design its own values on the batch."""
    designs = list(designs)
    if not designs:
        raise ValueError("no designs")
    waves = {int(d.waves) for d in designs}
    if len(waves) != 1:
        raise ValueError("designs of one batch must have the same number of waves")
    model = {(d.kinematics, d.cam, float(d.cam_offset)) for d in designs}
    if len(model) != 1:
        raise ValueError("designs of one batch must have the same kinematics, cam and cam_offset")
    kinematics, cam, cam_offset = model.pop()
    names = ("z_flex", "z_circ", "module", "pressure_angle", "x_flex", "x_circ", "ha_flex", "ha_circ",
             "c_flex", "c_circ", "w0", "scale_flex", "scale_circ", "psi_centre", "cs_turn", "cs_shift_x",
             "cs_shift_y")
    kw = {f: np.array([float(getattr(d, f)) for d in designs]) for f in names}
    orders = sorted({int(h[0]) for d in designs for h in d.harmonics})
    harmonics = []
    for o in orders:
        a = np.zeros(len(designs))
        b = np.zeros(len(designs))
        for i, d in enumerate(designs):
            for n_, an, bn in d.harmonics:
                if int(n_) == o:
                    a[i] += float(an)
                    b[i] += float(bn)
        harmonics.append((o, a, b))
    rm = None
    if any(d.neutral_radius is not None for d in designs):
        rm = np.array([float(neutral_radius(d)) for d in designs])
    return Design(**kw, waves=waves.pop(), harmonics=tuple(harmonics), neutral_radius=rm,
                  kinematics=kinematics, cam=cam, cam_offset=cam_offset)


def batch_size(d: Design) -> int:
    """Number of designs in a batch (1 for a single design)."""
    sizes = [np.size(getattr(d, f.name)) for f in fields(d) if f.name not in MODEL_FIELDS]
    sizes += [max(np.size(a), np.size(b)) for _, a, b in d.harmonics]
    return int(max(sizes))


def take_designs(d: Design, idx) -> Design:
    """The designs ``idx`` (indices into the batch) of a batch Design; scalar fields stay scalar."""
    n = batch_size(d)
    pick = lambda v: v if v is None or np.ndim(v) == 0 else np.broadcast_to(np.asarray(v), (n,))[idx]
    kw = {f.name: pick(getattr(d, f.name)) for f in fields(d)
          if f.name not in MODEL_FIELDS}
    kw["harmonics"] = tuple((k, pick(a), pick(b)) for k, a, b in d.harmonics)
    return replace(d, **kw)


OFFSET_FIELDS = ("psi_centre", "cs_turn", "cs_shift_x", "cs_shift_y")   # where one engagement sits


def offset_runs(d: Design):
    """The runs of consecutive designs of a batch that differ at most in OFFSET_FIELDS (the place of
    one engagement: a Monte Carlo batch's Z_G · n_w engagements of one gear, kernels.teeth): (heads,
    run), ``heads`` (r,) the first design of each run, ``run`` (n,) int64 each design's run; None where
    that saves little (more than half the designs start a run, or fewer than four designs). Designs of
    one run have, bit for bit, the same geometry but its last four fields (Geometry: psi_c … sy), r_m,
    wave generator and kinematics, so the host side computes those once per run. Fields compare as
    float64 values (a NaN starts a run of its own)."""
    n = batch_size(d)
    if n < 4:
        return None
    new = np.zeros(n, dtype=bool)
    new[0] = True
    values = [getattr(d, f.name) for f in fields(d) if f.name not in MODEL_FIELDS + OFFSET_FIELDS]
    values += [v for _, a, b in d.harmonics for v in (a, b)]
    for v in values:
        if v is None or np.ndim(v) == 0:
            continue
        v = np.broadcast_to(np.asarray(v), (n,))
        new[1:] |= v[1:] != v[:-1]
    heads = np.flatnonzero(new)
    if 2 * heads.size > n:
        return None
    return heads, np.cumsum(new) - 1


def run_labels(run, values):
    """(first, label): the distinct pairs (run, value) of ``run`` (n,) ints in 0 … r − 1 (offset_runs)
    and ``values`` (n,) floats, densely numbered: ``label`` (n,) int64 each design's pair, in the order
    of (run, value's rank), ``first`` the first design of each. Linear in n where ``values`` take few
    values (one ψ_centre per lobe), else one sort."""
    run = np.asarray(run, dtype=np.int64)
    values = np.asarray(values, dtype=float)
    n = run.size
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    distinct = np.unique(values[:4096])
    code = np.searchsorted(distinct, values)
    code = np.minimum(code, distinct.size - 1)
    if not bool((distinct[code] == values).all()):
        distinct, code = np.unique(values, return_inverse=True)
        code = np.asarray(code).reshape(-1)
    label = run * distinct.size + code
    present = np.zeros((int(run.max()) + 1) * distinct.size, dtype=bool)
    present[label] = True
    label = (np.cumsum(present) - 1)[label]
    first = np.empty(int(present.sum()), dtype=np.int64)
    first[label[::-1]] = np.arange(n - 1, -1, -1)
    return first, label


# --------------------------------------------------------------------------- resource estimates

def physical_memory() -> int | None:
    """Bytes of physical memory of this machine, or None where the OS does not say."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return None


def format_bytes(b: float) -> str:
    """Bytes for a message, 3 significant digits in the largest unit under their size (``4.42 GB``)."""
    for unit, f in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if b >= f:
            return f"{b / f:.3g} {unit}"
    return f"{b / 1e3:.3g} kB"


def _duration(s: float) -> str:
    for unit, f in (("days", 86400), ("h", 3600), ("min", 60)):
        if s >= f:
            return f"{s / f:.3g} {unit}"
    return f"{s:.2g} s"


def estimate_resources(psi_samples: int, n_designs: int = 1, batch_designs: int = 1,
                       curves: bool = False) -> tuple[float, float]:
    """(peak bytes of one evaluation batch, seconds for all designs) of sweeping ``n_designs`` designs
    over ``psi_samples`` ψ samples, ``batch_designs`` at a time, on the slowest backend and the most
    memory-hungry one: the NumPy reference holds about REF_BYTES_PER_POINT per design·ψ point for
    REF_CHUNK_POINTS points at once (but a whole sweep of one design at least), the kernels
    KERNEL_BYTES_PER_POINT for every point of the batch; ``curves`` adds the three float64 curves of
    each design of the batch (a psi-resolved study). Time from POINTS_PER_S (conservative)."""
    k = int(psi_samples)
    batch = max(1, min(int(batch_designs), int(n_designs)))
    points = float(batch) * k
    ref = REF_BYTES_PER_POINT * min(points, max(k, REF_CHUNK_POINTS))
    kern = KERNEL_BYTES_PER_POINT * points
    mem = max(ref, kern) + (3 * 8 * points if curves else 0.0)
    return mem, float(n_designs) * k / POINTS_PER_S


def check_resources(psi_samples: int, n_designs: int = 1, batch_designs: int = 1,
                    curves: bool = False) -> tuple[float, float]:
    """Refuse, before any work, a sweep beyond MAX_PSI_SAMPLES, a grid beyond MAX_GRID_DESIGNS, or
    one evaluation batch whose memory (:func:`estimate_resources`) exceeds MEMORY_FRACTION of this
    machine's physical memory: an InputError naming ``psi_samples``, ``grid`` or ``chunk_designs``,
    with the estimate. Returns the estimate (bytes, seconds)."""
    mem, secs = estimate_resources(psi_samples, n_designs, batch_designs, curves)
    what = f"about {format_bytes(mem)} of memory and {_duration(secs)}"
    if psi_samples > MAX_PSI_SAMPLES:
        raise InputError("psi_samples", f"must be at most {MAX_PSI_SAMPLES} (got {psi_samples}: {what}; "
                         f"{MAX_PSI_SAMPLES} samples already step by {math.pi / MAX_PSI_SAMPLES:.1e} rad, close to "
                         "the 1e-6 rad the minima are refined to)")
    if n_designs > MAX_GRID_DESIGNS:
        raise InputError("grid", f"{n_designs} designs exceed the limit of {MAX_GRID_DESIGNS} "
                         f"(about {_duration(secs)} of computing); split the study")
    phys = physical_memory()
    if phys is not None and mem > MEMORY_FRACTION * phys:
        param = "psi_samples" if batch_designs <= 1 or n_designs <= 1 else "chunk_designs"
        raise InputError(param, f"one evaluation batch needs {what}, more than "
                         f"{MEMORY_FRACTION:g} of this machine's {format_bytes(phys)} of memory: use fewer "
                         + ("ψ samples" if param == "psi_samples" else "designs per chunk or ψ samples"))
    return mem, secs
