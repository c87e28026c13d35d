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
from dataclasses import dataclass, field, fields, replace
from typing import NamedTuple

import numpy as np

MODEL_VERSION = "1.0"
MAX_MODULE = 100.0   # mm; larger values are typing errors, not gears


class InputError(ValueError):
    """A design input that breaks a rule of the model. ``param`` is the parameter's name."""

    def __init__(self, param: str, rule: str):
        super().__init__(f"{param}: {rule}")
        self.param = param
        self.rule = rule


@dataclass(frozen=True)
class Design:
    """One design, or a batch of designs when some fields are arrays (they broadcast together).

    z_flex, z_circ: tooth numbers; module [mm]; pressure_angle [rad]; x_*: profile shift coefficients;
    ha_*: addendum coefficients; c_*: tip-clearance coefficients (h_f* = h_a* + c*); waves: n_w;
    w0 [mm]: the cosine-cam amplitude a_{n_w}; harmonics: further terms of w(ψ) as (n, a_n, b_n) with
    a_n, b_n in mm; neutral_radius [mm] or None for r_R.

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


def validate(d: Design) -> list[str]:
    """Check every input rule of MODEL.md §1 (and those the geometry needs to exist); raise
    :class:`InputError` naming the first parameter that breaks a rule. Return the warnings."""
    def finite(name, value):
        a = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(a)):
            raise InputError(name, "must be a finite number")
        return a

    for f in fields(d):
        if f.name in ("harmonics", "neutral_radius", "waves", "z_flex", "z_circ"):
            continue
        finite(f.name, getattr(d, f.name))
    try:
        nw = int(d.waves)
    except (TypeError, ValueError, OverflowError):
        raise InputError("waves", "must be a whole number ≥ 1") from None
    if nw != d.waves or nw < 1:
        raise InputError("waves", f"must be a whole number ≥ 1 (got {d.waves})")
    zr = np.asarray(d.z_flex, dtype=float)
    zg = np.asarray(d.z_circ, dtype=float)
    if not np.all(np.isfinite(zr)) or _bad(zr != np.round(zr)):
        raise InputError("z_flex", "must be a whole number of teeth")
    if not np.all(np.isfinite(zg)) or _bad(zg != np.round(zg)):
        raise InputError("z_circ", "must be a whole number of teeth")
    if _bad(zr < 20):
        raise InputError("z_flex", f"must be at least 20 teeth (got {_fmt(_first(zr, zr < 20))})")
    if _bad(zg - zr != nw):
        bad = zg - zr != nw
        raise InputError(
            "z_circ",
            f"must equal z_flex + {nw} (the circular spline has {nw} more teeth than the flexspline for "
            f"{nw} waves); got z_flex = {_fmt(_first(zr, bad))}, z_circ = {_fmt(_first(zg, bad))}")
    m = np.asarray(d.module, dtype=float)
    if _bad((m <= 0) | (m > MAX_MODULE)):
        raise InputError("module", f"must be > 0 mm and ≤ {MAX_MODULE:g} mm")
    a0 = np.asarray(d.pressure_angle, dtype=float)
    if _bad((a0 <= 0) | (a0 >= math.radians(45))):
        raise InputError("pressure_angle", "must lie strictly between 0 and 45 degrees")
    for name in ("ha_flex", "ha_circ"):
        if _bad(np.asarray(getattr(d, name), dtype=float) <= 0):
            raise InputError(name, "must be > 0")
    for name in ("c_flex", "c_circ"):
        if _bad(np.asarray(getattr(d, name), dtype=float) < 0):
            raise InputError(name, "must be ≥ 0")

    for name in ("scale_flex", "scale_circ"):
        if _bad(np.abs(np.asarray(getattr(d, name), dtype=float) - 1.0) > 0.01):
            raise InputError(name, "thermal scale factor 1 + α ΔT must lie within 1 ± 0.01")
    if _bad(np.abs(np.asarray(d.cs_turn, dtype=float)) > math.pi):
        raise InputError("cs_turn", "must lie within ± π rad")
    r_r = m * zr / 2
    w0 = np.asarray(d.w0, dtype=float)
    if _bad(w0 <= 0):
        raise InputError("w0", "must be > 0 mm (the wave generator's radial deformation)")
    if _bad(w0 >= 0.1 * r_r):
        raise InputError("w0", f"must be < 0.1 r_R = {_fmt(_first(0.1 * r_r, w0 >= 0.1 * r_r))} mm")
    for i, h in enumerate(d.harmonics):
        try:
            n, a, b = h
        except (TypeError, ValueError):
            raise InputError("harmonics", "each term must be (n, a_n, b_n)") from None
        try:
            whole = int(n) == n
        except (TypeError, ValueError, OverflowError):
            whole = False
        if not whole or n < 1:
            raise InputError("harmonics", f"order n must be a whole number ≥ 1 (got {n})")
        finite("harmonics", a)
        finite("harmonics", b)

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
                         "(teeth touch at the root): lower x_flex")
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
    return warnings(d, g)


def warnings(d: Design, g: Geometry | None = None) -> list[str]:
    """Non-fatal remarks of MODEL.md §1 (for a batch: how many designs each applies to)."""
    g = geometry(d) if g is None else g
    m = np.asarray(d.module, dtype=float)
    out = []

    def add(mask, text):
        mask = np.asarray(mask)
        if mask.ndim == 0:
            if mask:
                out.append(text)
        elif mask.any():
            out.append(f"{text} ({int(mask.sum())} of {mask.size} designs)")

    land = 2 * g.tau_ar * g.r_ar
    add(land < 0.2 * m, "flexspline tip land narrower than 0.2 m "
        f"({_fmt(float(np.min(land)) * 1000)} µm)")
    a0 = np.asarray(d.pressure_angle, dtype=float)
    x_min = np.asarray(d.ha_flex, dtype=float) - g.z_r * np.sin(a0) ** 2 / 2
    add(np.asarray(d.x_flex, dtype=float) < x_min, "flexspline undercut: x_flex below "
        f"ha_flex − Z_R sin²α0 / 2 = {_fmt(float(np.max(x_min)))}")
    # pitch circle of the deformed flexspline at the major axis (ψ = 0)
    w_major = sum(a for _, a, _ in wave_harmonics(d))
    miss = np.abs(g.r_r + w_major - g.r_g)
    add(miss > m, "deformed flexspline pitch circle at the major axis misses r_G by more than m "
        f"({_fmt(float(np.max(miss)))} mm)")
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
    return Design(**kw, waves=waves.pop(), harmonics=tuple(harmonics), neutral_radius=rm)


def batch_size(d: Design) -> int:
    """Number of designs in a batch (1 for a single design)."""
    sizes = [np.size(getattr(d, f.name)) for f in fields(d) if f.name not in ("harmonics", "waves")]
    sizes += [max(np.size(a), np.size(b)) for _, a, b in d.harmonics]
    return int(max(sizes))


def take_designs(d: Design, idx) -> Design:
    """The designs ``idx`` (indices into the batch) of a batch Design; scalar fields stay scalar."""
    n = batch_size(d)
    pick = lambda v: v if v is None or np.ndim(v) == 0 else np.broadcast_to(np.asarray(v), (n,))[idx]
    kw = {f.name: pick(getattr(d, f.name)) for f in fields(d)
          if f.name not in ("harmonics", "waves")}
    kw["harmonics"] = tuple((k, pick(a), pick(b)) for k, a, b in d.harmonics)
    return replace(d, **kw)
