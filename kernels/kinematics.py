"""Exact inextensible kinematics of the flexspline rim (MODEL.md §2.1), float64 NumPy, per wave generator.

The deformed neutral curve C of the rim lies in the wave generator's frame (angles counter-clockwise from
the major axis, which is where the curve meets polar angle 0). It keeps the rim's length 2π r_m. The
material point ψ (the undeformed angle of a tooth, from the major axis) lies where the arc length along C
from the major-axis point is s = r_m ψ. There, ρ is its distance from the centre, φ_P its polar angle and
φ_N the angle of the curve's outward normal. The tooth frame is then placed by (MODEL.md §2)

    ρ = r_m + R(ψ),   θ = Φ + T(ψ),   ψ_t = Φ + N(ψ),   Φ = ψ (Z_G − Z_R) / Z_G,

with three smooth periodic functions R(ψ) = ρ − r_m [mm], T(ψ) = φ_P − ψ [rad], N(ψ) = φ_N − ψ [rad].
:func:`solve` computes them once per wave generator as short real Fourier series in ψ, to about 1e-12 mm
(R, r_m·T, r_m·N); :func:`placement_terms` evaluates them at any ψ (cheap: one sine and cosine per point,
then a recurrence), :func:`exact_point` directly (Newton on the arc length, for checks).

Cam shapes (the nominal curve; w0 is always the radial displacement at the major axis, |C(0)| = r_m + w0):

* ``cosine``: ρ(φ) = r_m + c + a cos(n_w φ), a + c = w0; c [mm] from the length 2π r_m. To leading
  order c = −n_w² w0² / (4 r_m) (1 + n_w² w0 / (2 r_m) + O((w0/r_m)²)), i.e. c ≈ −w0²/r_m (1 + 2 w0/r_m)
  for two waves: the length is ∮√(ρ² + ρ′²) dφ = 2π (r_m + c) + π n_w² a² / (2 (r_m + c)) + O(a⁴/r_m³).
* ``ellipse`` (n_w = 2): an elliptical cam with semi-axes a_c = r_m + w0 − t (on the major axis) and b_c
  (from the length), t = cam_offset ≥ 0; the neutral curve is its outward offset by t: the point
  E(u) + t n(u) with E(u) = (a_c cos u, b_c sin u), n the ellipse's outward unit normal (also the offset
  curve's), u the ellipse parameter. Its length is the ellipse's plus 2π t, its speed
  |E′|(1 + t κ) = |E′| + t a_c b_c / |E′|². An outward offset of a convex curve is smooth for every
  t ≥ 0 (its radius of curvature is the ellipse's plus t), and star-shaped about the centre
  (dφ_P/du ∝ a_c b_c / |E′| + t > 0), so t is refused only where no cam is left (r_m − t ≤ 0).
* harmonics (the study's extra terms of w and the Monte Carlo's wave-generator errors): Σ (a_k cos kφ +
  b_k sin kφ) added to the nominal curve's polar radius ρ0(φ) (for the ellipse ρ0 at a polar angle φ is
  found by Newton on the parametric angle), and the length restored by a constant radial shift δ [mm]:
  ρ(φ) = ρ0(φ) + Σ (a_k cos kφ + b_k sin kφ) + δ. The nominal cam keeps its constants (c or b_c).

Method (spectrally accurate): the curve is sampled on a uniform grid of its parameter u (φ for a polar
curve, the ellipse parameter otherwise) over one period 2π/p of its rotational symmetry (p = gcd of n_w and
the harmonic orders); the length conditions are solved by safeguarded Newton on the trapezoid length
(spectral for periodic integrands) to 2e-14 relative; the cumulative arc length s(u) by FFT; ψ(u) = s(u)/r_m;
and the Fourier coefficients in ψ by the change of variables c_k = (1/2π) ∮ f(ψ(u)) e^{−ikψ(u)} ψ′(u) du,
again by the trapezoid rule on the uniform u grid. The grid is doubled until it has GRID_FACTOR = 4 points
per kept term (the two coefficients after the last kept one below the tolerance), so that aliasing
stays far below it.

Everything is vectorised over a batch of n wave generators (arrays (n,)); the series orders are chosen
once for the batch: ``orders = step · arange(t)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from .errors import InputError

CAMS = ("cosine", "ellipse")
SERIES_TOL = 1e-12      # mm: the series keep every coefficient above this (R; r_m × the angle ones)
LENGTH_TOL = 2e-14      # relative: the length conditions are solved to this
GRID_MIN = 64           # grid points per symmetry period, at least
GRID_FACTOR = 4         # grid points per series term, at least (aliasing stays far below the tolerance)
GRID_MAX = 1 << 15
CHUNK_BYTES = 1 << 25   # working memory of one chunk of the coefficient sums
MAX_HARMONIC = 64       # model.MAX_ORDER


@dataclass(frozen=True)
class ExactKinematics:
    """Exact kinematics of a batch of n wave generators (MODEL.md §2.1).

    Inputs (kept for :func:`exact_point`): ``cam`` ("cosine" or "ellipse"), ``waves`` n_w, ``r_m`` [mm]
    (n,), ``w0`` [mm] (n,), ``cam_offset`` t [mm] (n,), ``h_orders`` (h,) int and ``h_a``, ``h_b`` [mm]
    (n, h) of the harmonics.
    Length-fixing constants [mm], (n,): ``c`` (cosine cam; NaN for the ellipse), ``a_c``, ``b_c`` (the
    ellipse cam's semi-axes; NaN for the cosine), ``delta`` (the radial shift restoring the length with
    harmonics; 0 without). ``length_error`` (n,): the curve's length / (2π r_m) − 1 on the final grid.
    Series: ``orders`` (t,) int, multiples of ``step``; ``r_cos``, ``r_sin`` [mm], ``t_cos``, ``t_sin``,
    ``n_cos``, ``n_sin`` [rad], each (n, t): R(ψ) = Σ_j r_cos[:, j] cos(orders[j] ψ) + r_sin[:, j]
    sin(orders[j] ψ), the same for T and N (orders[0] = 0 carries the constant terms; the sine column of
    order 0 is zero). For a mirror-symmetric shape (no sine harmonics) R is even and T, N odd: their
    other columns are exactly zero. ``grid``: points per symmetry period the series were computed on.
    """

    cam: str
    waves: int
    r_m: np.ndarray
    w0: np.ndarray
    cam_offset: np.ndarray
    h_orders: np.ndarray
    h_a: np.ndarray
    h_b: np.ndarray
    c: np.ndarray
    a_c: np.ndarray
    b_c: np.ndarray
    delta: np.ndarray
    length_error: np.ndarray
    step: int
    orders: np.ndarray
    r_cos: np.ndarray
    r_sin: np.ndarray
    t_cos: np.ndarray
    t_sin: np.ndarray
    n_cos: np.ndarray
    n_sin: np.ndarray
    grid: int

    @property
    def n(self) -> int:
        return len(self.r_m)

    @property
    def polar(self) -> bool:
        """Whether the curve is handled as a polar curve ρ(φ) (cosine cam, or any cam with harmonics)."""
        return self.cam == "cosine" or self.h_orders.size > 0

    def take(self, idx) -> "ExactKinematics":
        """The same kinematics for a subset ``idx`` (indices or a mask) of the batch; the series orders
        stay those of the whole batch."""
        idx = np.atleast_1d(np.arange(self.n)[idx])
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        for name in _PER_DESIGN:
            kw[name] = kw[name][idx]
        return ExactKinematics(**kw)


SERIES_FIELDS = ("r_cos", "r_sin", "t_cos", "t_sin", "n_cos", "n_sin")   # (n, t) each, orders[j] per column
_PER_DESIGN = ("r_m", "w0", "cam_offset", "h_a", "h_b", "c", "a_c", "b_c", "delta", "length_error",
               "r_cos", "r_sin", "t_cos", "t_sin", "n_cos", "n_sin")

# --------------------------------------------------------------------------- the curve

class _Shape:
    """Per-design curve parameters as arrays (n,), reshaped to (n, 1, ...) against a parameter array."""

    def __init__(self, cam, waves, r_m, w0, t, h_orders, h_a, h_b, c=None, a_c=None, b_c=None, delta=None):
        self.cam, self.waves = cam, int(waves)
        self.r_m, self.w0, self.t = r_m, w0, t
        self.h_orders, self.h_a, self.h_b = h_orders, h_a, h_b
        nan = np.full_like(r_m, np.nan)
        self.c = nan if c is None else c
        self.a_c = r_m + w0 - t if a_c is None else a_c
        self.b_c = nan if b_c is None else b_c
        self.delta = np.zeros_like(r_m) if delta is None else delta
        self.polar = cam == "cosine" or h_orders.size > 0

    @staticmethod
    def col(x, nd):
        return x.reshape(x.shape[:1] + (1,) * (nd - 1))


def _harmonics(sh, phi):
    """Σ (a_k cos kφ + b_k sin kφ) [mm] and its φ-derivative."""
    h = dh = 0.0
    for j, k in enumerate(sh.h_orders):
        a, b = sh.col(sh.h_a[:, j], phi.ndim), sh.col(sh.h_b[:, j], phi.ndim)
        ck, sk = np.cos(k * phi), np.sin(k * phi)
        h = h + a * ck + b * sk
        dh = dh + k * (b * ck - a * sk)
    return h, dh


def _ellipse_offset(a, b, t, u):
    """The offset ellipse at parameter u: (P·e_u, P·e_u⊥, φ_N − u, |P′(u)|), with e_u = (cos u, sin u):
    the point's components along and across the direction u [mm], its normal's angle from u [rad] and the
    speed [mm/rad]."""
    cu, su = np.cos(u), np.sin(u)
    se = np.sqrt((a * su) ** 2 + (b * cu) ** 2)          # |E′(u)| = |(b cos u, a sin u)|
    along = a * cu * cu + b * su * su + t * (b * cu * cu + a * su * su) / se
    across = (a - b) * su * cu * (t / se - 1.0)
    d_n = np.arctan2((a - b) * su * cu, b * cu * cu + a * su * su)
    return along, across, d_n, se + t * a * b / (se * se)


def _ellipse_parameter(a, b, t, phi, iters=40):
    """The ellipse parameter u whose offset point has polar angle φ (Newton from the t = 0 solution,
    u = atan2(a sin φ, b cos φ) taken on the branch near φ)."""
    cp, sp = np.cos(phi), np.sin(phi)
    u = phi + np.arctan2((a - b) * sp * cp, b * cp * cp + a * sp * sp)
    for _ in range(iters):
        cu, su = np.cos(u), np.sin(u)
        se = np.sqrt((a * su) ** 2 + (b * cu) ** 2)
        along = a * cu * cu + b * su * su + t * (b * cu * cu + a * su * su) / se
        across = (a - b) * su * cu * (t / se - 1.0)
        # dφ_P/du = |P′| (P·n) / ρ², |P′| = se + t ab/se², P·n = ab/se + t
        dg = (se + t * a * b / (se * se)) * (a * b / se + t) / (along * along + across * across)
        du = (u + np.arctan2(across, along) - phi) / dg
        u = u - du
        if np.all(np.abs(du) <= 1e-15 * (1.0 + np.abs(u))):
            break
    return u


def _nominal_polar(sh, phi):
    """ρ0 − r_m [mm] and ρ0′ = dρ0/dφ [mm/rad] of the nominal cam curve at polar angle φ."""
    nd = phi.ndim
    if sh.cam == "cosine":
        c = sh.col(sh.c, nd)
        amp = sh.col(sh.w0, nd) - c
        n = sh.waves
        return c + amp * np.cos(n * phi), -n * amp * np.sin(n * phi)
    a, b, t = (sh.col(x, nd) for x in (sh.a_c, sh.b_c, sh.t))
    u = _ellipse_parameter(a, b, t, phi)
    along, across, d_n, _ = _ellipse_offset(a, b, t, u)
    rho = np.hypot(along, across)
    d_p = np.arctan2(across, along)
    return rho - sh.col(sh.r_m, nd), rho * np.tan(d_p - d_n)       # ρ′/ρ = tan(φ_P − φ_N)


def _curve(sh, u):
    """At parameter u (φ for a polar curve, else the ellipse parameter): speed |C′(u)| [mm/rad],
    ρ − r_m [mm], φ_P − u and φ_N − u [rad]."""
    nd = u.ndim
    if sh.polar:
        ro, dr = _nominal_polar(sh, u)
        if sh.h_orders.size:
            h, dh = _harmonics(sh, u)
            ro, dr = ro + h + sh.col(sh.delta, nd), dr + dh
        rho = sh.col(sh.r_m, nd) + ro
        return np.hypot(rho, dr), ro, np.zeros_like(ro), np.arctan2(-dr, rho)
    a, b, t = (sh.col(x, nd) for x in (sh.a_c, sh.b_c, sh.t))
    along, across, d_n, speed = _ellipse_offset(a, b, t, u)
    return speed, np.hypot(along, across) - sh.col(sh.r_m, nd), np.arctan2(across, along), d_n


# --------------------------------------------------------------------------- length conditions

def _root(fun, lo, hi, x0, scale, param, rule):
    """x in [lo, hi] with fun(x)[0] = 0 to LENGTH_TOL × scale, where fun(lo) ≤ 0 ≤ fun(hi); fun returns
    (F, dF/dx), vectorised over the batch. Newton, bisecting where a step leaves the bracket. Refuses
    (InputError ``param``) a batch member without a sign change (no solution) or without convergence."""
    tol = LENGTH_TOL * scale
    with np.errstate(all="ignore"):
        f_lo, f_hi = fun(lo)[0], fun(hi)[0]
    ok = (lo <= hi) & (f_lo <= tol) & (f_hi >= -tol)
    if not np.all(ok):
        i = int(np.argmin(ok))
        raise InputError(param, rule + f" (design {i} of the batch)")
    x = np.clip(x0, lo, hi)
    for _ in range(200):
        with np.errstate(all="ignore"):
            f, df = fun(x)
        done = np.abs(f) <= tol
        if np.all(done):
            with np.errstate(all="ignore"):
                xn = x - f / df                            # one more step: to rounding
            return np.where((xn >= lo) & (xn <= hi), xn, x)
        lo = np.where(f < 0, x, lo)
        hi = np.where(f > 0, x, hi)
        with np.errstate(all="ignore"):
            xn = x - f / df
        out = ~((xn > lo) & (xn < hi))
        xn = np.where(out, 0.5 * (lo + hi), xn)
        x = np.where(done, x, xn)
    i = int(np.argmin(done))
    raise InputError(param, rule + f" (no convergence, design {i} of the batch)")


def _solve_constants(sh, u):
    """The length constants c / b_c and δ of the batch on the grid u (1, M): a new _Shape."""
    r_m, w0, t = sh.r_m, sh.w0, sh.t
    n_w = sh.waves
    c = b_c = None
    if sh.cam == "cosine":
        cn, sn = np.cos(n_w * u), np.sin(n_w * u)

        def length(cc):
            cc = cc[:, None]
            amp = w0[:, None] - cc
            rho = r_m[:, None] + cc + amp * cn
            dr = -n_w * amp * sn
            sig = np.hypot(rho, dr)
            return sig.mean(1) - r_m, ((rho * (1.0 - cn) + dr * n_w * sn) / sig).mean(1)

        if np.any(w0 >= r_m):
            raise InputError("w0", "the cosine cam needs w0 < r_m (its curve must stay star-shaped)")
        # L(c) = 2π (r_m + c) + π n_w² a² / (2 (r_m + c)) + …: the root near c0 = −n_w² w0² / (4 r_m),
        # the one closest to c = 0 (L(0) ≥ 2π r_m); bracketed from below by doubling 1.5 c0, but not
        # beyond the limit where the curve reaches the centre (L need not be monotone far from c0)
        c0 = -n_w**2 * w0**2 / (4.0 * r_m)
        limit = 0.5 * (w0 - r_m) * (1.0 - 1e-12)
        lo = np.maximum(1.5 * c0, limit)
        for _ in range(64):
            with np.errstate(all="ignore"):
                high = length(lo)[0] > LENGTH_TOL * r_m
            if not np.any(high & (lo > limit)):
                break
            lo = np.where(high, np.maximum(2.0 * lo, limit), lo)
        c = _root(length, lo, np.zeros_like(r_m), c0, r_m, "w0",
                  "no cosine cam ρ = r_m + c + a cos(n_w φ) with a + c = w0 has the length 2π r_m")
    else:
        if np.any(r_m - t <= 0):
            raise InputError("cam_offset", "must be less than r_m (the offset leaves no cam)")
        a = r_m + w0 - t
        su2, cu2 = np.sin(u) ** 2, np.cos(u) ** 2

        def length(bb):
            sig = np.sqrt(a[:, None] ** 2 * su2 + bb[:, None] ** 2 * cu2)
            return sig.mean(1) - (r_m - t), (bb[:, None] * cu2 / sig).mean(1)

        param = "cam_offset" if np.any(t > 0) else "w0"
        b_c = _root(length, np.zeros_like(a), a, 2.0 * (r_m - t) - a, r_m, param,
                    "no elliptical cam with a_c = r_m + w0 − cam_offset has the length 2π (r_m − cam_offset) "
                    "(w0 + cam_offset too large)")
        if np.any(b_c <= 0):
            raise InputError(param, "the elliptical cam's minor semi-axis b_c would be ≤ 0")
    new = _Shape(sh.cam, n_w, r_m, w0, t, sh.h_orders, sh.h_a, sh.h_b, c=c, b_c=b_c)
    if sh.h_orders.size == 0:
        return new
    ro, dr = _nominal_polar(new, u)
    h, dh = _harmonics(new, u)
    rho_b = r_m[:, None] + ro + h
    drb = dr + dh

    def length(dd):
        rho = rho_b + dd[:, None]
        sig = np.hypot(rho, drb)
        return sig.mean(1) - r_m, (rho / sig).mean(1)

    lo = -rho_b.min(1) * (1.0 - 1e-12)
    hi = r_m - rho_b.mean(1)
    delta = _root(length, lo, np.maximum(hi, lo), np.clip(np.zeros_like(r_m), lo, hi), r_m, "harmonics",
                  "the neutral curve's length 2π r_m cannot be restored by a radial shift of the "
                  "cam with its harmonics")
    new.delta = delta
    if np.any(rho_b + delta[:, None] <= 0):
        raise InputError("harmonics", "the neutral curve with its harmonics is not star-shaped "
                         "(ρ ≤ 0 somewhere)")
    return new


# --------------------------------------------------------------------------- the series

def _series_on_grid(sh, m, p):
    """Fourier coefficients (n, 3, J+1) complex (c_k of R, T, N at k = p j, j ≤ J = m/4) and the length
    ratio L / (2π r_m), from the curve sampled at m points of one symmetry period."""
    u = (2.0 * math.pi / (p * m)) * np.arange(m)[None, :]
    speed, ro, d_p, d_n = _curve(sh, u)
    n = speed.shape[0]
    sig = np.fft.rfft(speed, axis=1) / m                  # speed = Σ sig_k e^{i p k u}
    mean = sig[:, 0].real                                  # L / 2π
    k = np.arange(1, sig.shape[1])
    per = np.zeros_like(sig)
    per[:, 1:] = sig[:, 1:] / (1j * p * k)
    if m % 2 == 0:
        per[:, -1] = 0.0                                   # the Nyquist term has no integral on the grid
    pint = np.fft.irfft(per * m, n=m, axis=1)
    d_psi = (pint - pint[:, :1]) / mean[:, None]           # ψ(u) − u, with ψ = 2π s / L
    psi = u + d_psi
    w = speed / (mean[:, None] * m)                        # ψ′(u) du / 2π  ×  p (one period of p)
    g = np.stack([ro, d_p - d_psi, d_n - d_psi], axis=1) * w[:, None, :]
    jmax = m // GRID_FACTOR + 1
    out = np.empty((n, 3, jmax + 1), dtype=complex)
    rows = max(1, int(CHUNK_BYTES // (16 * m * (jmax + 1))))
    for s in range(0, n, rows):
        z = np.exp(-1j * p * psi[s:s + rows])              # (b, m)
        zz = np.empty(z.shape + (jmax + 1,), dtype=complex)
        zz[..., 0] = 1.0
        zz[..., 1:] = z[..., None]
        np.cumprod(zz, axis=-1, out=zz)                    # e^{−i p j ψ}
        out[s:s + rows] = np.matmul(g[s:s + rows], zz)
    return out, mean / sh.r_m


def _check_inputs(cam, waves, w0, r_m, harmonics, cam_offset):
    if cam not in CAMS:
        raise InputError("cam", f"must be one of {', '.join(CAMS)} (got {str(cam)[:40]!r})")
    try:
        whole = not isinstance(waves, (bool, np.bool_)) and int(waves) == waves and 1 <= int(waves) <= MAX_HARMONIC
    except (TypeError, ValueError, OverflowError):
        whole = False
    if not whole:
        raise InputError("waves", f"must be a whole number from 1 to {MAX_HARMONIC}")
    waves = int(waves)
    if cam == "ellipse" and waves != 2:
        raise InputError("cam", f"ellipse is a two-wave cam (got waves = {waves})")
    arrs = {}
    for name, v in (("w0", w0), ("neutral_radius", r_m), ("cam_offset", cam_offset)):
        a = np.asarray(v, dtype=float)
        if a.ndim > 1:
            raise InputError(name, "must be a number or an array (n,) over the batch")
        if not np.all(np.isfinite(a)):
            raise InputError(name, "must be a finite number")
        arrs[name] = a
    if harmonics is None:
        orders, ha, hb = np.zeros(0, dtype=int), np.zeros((1, 0)), np.zeros((1, 0))
    else:
        try:
            orders, ha, hb = harmonics
        except (TypeError, ValueError):
            raise InputError("harmonics", "must be (orders, a, b)") from None
        o = np.atleast_1d(np.asarray(orders))
        if o.ndim != 1 or o.dtype.kind not in "iuf" or np.any(o != np.round(o)) or np.any(o < 1) \
                or np.any(o > MAX_HARMONIC):
            raise InputError("harmonics", f"orders must be whole numbers from 1 to {MAX_HARMONIC}")
        orders = o.astype(int)
        ha, hb = (np.asarray(x, dtype=float) for x in (ha, hb))
        ha, hb = (x.reshape(1, -1) if x.ndim <= 1 else x for x in (ha, hb))
        if ha.shape[-1] != orders.size or hb.shape[-1] != orders.size or ha.ndim != 2 or hb.ndim != 2:
            raise InputError("harmonics", "a and b must have one column per order: shapes (h,) or (n, h)")
        if not (np.all(np.isfinite(ha)) and np.all(np.isfinite(hb))):
            raise InputError("harmonics", "amplitudes must be finite numbers")
    sizes = {k: np.size(a) for k, a in arrs.items()} | {"harmonics": max(ha.shape[0], hb.shape[0])}
    n = max(sizes.values())
    for k, size in sizes.items():
        if size not in (1, n) or (k == "harmonics" and min(ha.shape[0], hb.shape[0]) not in (1, n)):
            raise InputError(k, f"has {size} values for a batch of {n} wave generators")
    w0, r_m, t = (np.array(np.broadcast_to(arrs[k], (n,)), dtype=float)
                  for k in ("w0", "neutral_radius", "cam_offset"))
    ha = np.array(np.broadcast_to(ha, (n, orders.size)), dtype=float)
    hb = np.array(np.broadcast_to(hb, (n, orders.size)), dtype=float)
    if np.any(r_m <= 0):
        raise InputError("neutral_radius", "r_m must be > 0 mm")
    if np.any(w0 < 0):
        raise InputError("w0", "must be ≥ 0 mm (the radial displacement at the major axis)")
    if np.any(t < 0):
        raise InputError("cam_offset", "must be ≥ 0 mm")
    if cam != "ellipse" and np.any(t != 0):
        raise InputError("cam_offset", "applies to the ellipse cam only (the cosine cam is the neutral "
                         "curve itself)")
    return waves, w0, r_m, t, orders, ha, hb


def solve(cam, waves, w0, r_m, harmonics=None, cam_offset=0.0, tol=SERIES_TOL) -> ExactKinematics:
    """Exact kinematics of a batch of wave generators (MODEL.md §2.1).

    cam: "cosine" or "ellipse" (one per batch); waves: n_w; w0 [mm] ≥ 0, the radial displacement at the
    major axis; r_m [mm] > 0, the neutral radius; harmonics: None or (orders (h,) ints, a, b [mm] of
    shapes (h,) or (n, h)), the terms Σ a_k cos kφ + b_k sin kφ added to the nominal curve's polar radius
    (NOT including the cam's own w0 cos n_wφ term of ``model.wave_harmonics``); cam_offset t [mm] ≥ 0,
    for the ellipse only. w0, r_m and cam_offset are numbers or arrays (n,). tol [mm]: series truncation
    (coefficients of R, and of T, N times r_m, below it are dropped; the batch shares one set of orders).

    Raises InputError (a ValueError) naming the parameter: ``cam`` (unknown, or ellipse without two
    waves), ``cam_offset`` (< 0, on a cosine cam, or leaving no cam), ``w0`` (< 0, or no cam of the
    length 2π r_m), ``neutral_radius`` (r_m ≤ 0), ``harmonics`` (bad orders, or a curve that is not
    star-shaped or whose length cannot be restored).
    """
    waves, w0, r_m, t, orders, ha, hb = _check_inputs(cam, waves, w0, r_m, harmonics, cam_offset)
    n = r_m.size
    p = math.gcd(waves, *[int(k) for k in orders]) if orders.size else waves
    kmax = int(orders.max()) if orders.size else waves
    m = GRID_MIN
    while m < GRID_FACTOR * (kmax // p + 8):
        m *= 2
    # each wave generator on its own grid and with its own truncation (zeros above its last term), so
    # that its series do not depend on the others of the batch (a design's result is the same in any
    # block of designs); the doubling stops per wave generator
    coef = np.zeros((n, 3, m // GRID_FACTOR + 2), dtype=complex)
    ratio = np.zeros(n)
    consts = {name: np.full(n, np.nan) for name in ("c", "a_c", "b_c")}
    consts["delta"] = np.zeros(n)
    tops = np.zeros(n, dtype=int)
    grid = np.zeros(n, dtype=int)
    left = np.arange(n)
    scale = np.stack([np.ones(n), r_m, r_m], axis=1)[:, :, None]
    while left.size:
        u = (2.0 * math.pi / (p * m)) * np.arange(m)[None, :]
        sh0 = _Shape(cam, waves, r_m[left], w0[left], t[left], orders, ha[left], hb[left])
        sh = _solve_constants(sh0, u)
        cf, rt = _series_on_grid(sh, m, p)
        mag = np.abs(cf) * scale[left]
        mag[:, :, 1:] *= 2.0                                     # real amplitudes are 2 |c_k|
        above = mag.max(axis=1) > tol                            # (rows, terms)
        top = np.where(above.any(axis=1), above.shape[1] - 1 - np.argmax(above[:, ::-1], axis=1), 0)
        fine = top < m // GRID_FACTOR          # the last two computed coefficients are below tol
        if not np.all(fine) and m >= GRID_MAX:
            culprit = "harmonics" if orders.size else ("cam_offset" if np.any(t > 0) else "w0")
            raise InputError(culprit, f"the neutral curve needs more than {m // GRID_FACTOR} Fourier terms "
                             "(a shape this rough or flat is outside the model)")
        rows = left[fine]
        if coef.shape[2] < cf.shape[2]:
            coef = np.concatenate([coef, np.zeros((n, 3, cf.shape[2] - coef.shape[2]), complex)], axis=2)
        cf_f, top_f = cf[fine], top[fine]
        keep = np.arange(cf.shape[2])[None, None, :] <= top_f[:, None, None]   # each its own terms
        coef[rows, :, :cf.shape[2]] = np.where(keep, cf_f, 0.0)
        ratio[rows] = rt[fine]
        for name in consts:
            consts[name][rows] = getattr(sh, name)[fine]
        tops[rows] = top[fine]
        grid[rows] = m
        left = left[~fine]
        m *= 2
    top = int(tops.max()) if n else 0
    coef = coef[:, :, :top + 1]
    a = 2.0 * coef.real
    a[:, :, 0] *= 0.5
    b = -2.0 * coef.imag
    b[:, :, 0] = 0.0
    sym = np.all(hb == 0, axis=1)                       # mirror-symmetric: R even, T and N odd
    b[sym, 0, :] = 0.0
    a[sym, 1:, :] = 0.0
    sh = _Shape(cam, waves, r_m, w0, t, orders, ha, hb, c=consts["c"], a_c=consts["a_c"], b_c=consts["b_c"],
                delta=consts["delta"])
    m = int(grid.max()) if n else m
    return ExactKinematics(
        cam=cam, waves=waves, r_m=r_m, w0=w0, cam_offset=t, h_orders=orders, h_a=ha, h_b=hb,
        c=sh.c, a_c=sh.a_c if cam == "ellipse" else np.full(n, np.nan), b_c=sh.b_c, delta=sh.delta,
        length_error=ratio - 1.0, step=p, orders=p * np.arange(top + 1),
        r_cos=a[:, 0], r_sin=b[:, 0], t_cos=a[:, 1], t_sin=b[:, 1], n_cos=a[:, 2], n_sin=b[:, 2], grid=m)


# --------------------------------------------------------------------------- evaluation

def _column(x, j, shape_nd):
    return x[:, j].reshape((-1,) + (1,) * max(shape_nd - 1, 1))


def placement_terms(kin: ExactKinematics, psi):
    """(rho_off, tilt, mu) = (R, T, N)(ψ) from the series: ρ − r_m [mm], θ − Φ = φ_P − ψ [rad] and
    ψ_t − Φ = φ_N − ψ [rad] at ψ [rad]: an array (n, ...) or (1, ...) with the batch on its first axis,
    or (k,) (then the result is (n, k)); per-design coefficients are (n, 1, ...) columns. The angle
    multiples come from one cosine and sine of step·ψ by the addition recurrence. The reference places
    the tooth by ρ = r_m + rho_off, θ = Φ + tilt, ψ_t = Φ + mu."""
    psi = np.asarray(psi, dtype=float)
    nd = max(psi.ndim, 2)
    x = kin.step * psi
    c1, s1 = np.cos(x), np.sin(x)
    r = _column(kin.r_cos, 0, nd) + 0.0 * c1
    t = _column(kin.t_cos, 0, nd) + 0.0 * c1
    m = _column(kin.n_cos, 0, nd) + 0.0 * c1
    ck, sk = c1, s1
    for j in range(1, len(kin.orders)):
        r = r + _column(kin.r_cos, j, nd) * ck + _column(kin.r_sin, j, nd) * sk
        t = t + _column(kin.t_cos, j, nd) * ck + _column(kin.t_sin, j, nd) * sk
        m = m + _column(kin.n_cos, j, nd) * ck + _column(kin.n_sin, j, nd) * sk
        ck, sk = ck * c1 - sk * s1, sk * c1 + ck * s1
    return r, t, m


_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(16)
_PANELS = 16


def _arc_length(sh, u):
    """s(u) = ∫₀^u |C′| [mm] by composite Gauss–Legendre (16 panels of 16 nodes)."""
    frac = (np.arange(_PANELS)[:, None] + 0.5 * (_GL_NODES[None, :] + 1.0)) / _PANELS
    uq = u[..., None] * frac.ravel()
    speed = _curve(sh, uq)[0]
    return u / (2 * _PANELS) * (speed @ np.tile(_GL_WEIGHTS, _PANELS))


def exact_point(kin: ExactKinematics, psi, iters=40):
    """(rho_off, tilt, mu) as :func:`placement_terms`, computed directly (no series): the curve parameter
    u with arc length s(u) = r_m ψ by Newton (s by Gauss–Legendre quadrature), then the point's ρ, φ_P and
    normal φ_N. ψ [rad] broadcasts with (n, 1). Slow; for checks."""
    sh = _Shape(kin.cam, kin.waves, kin.r_m, kin.w0, kin.cam_offset, kin.h_orders, kin.h_a, kin.h_b,
                c=kin.c, a_c=kin.a_c, b_c=kin.b_c, delta=kin.delta)
    psi = np.asarray(psi, dtype=float)
    psi = np.array(np.broadcast_to(psi, np.broadcast_shapes(psi.shape, (kin.n, 1))))
    pr = psi - 2.0 * math.pi * np.round(psi / (2.0 * math.pi))     # T, N, R are 2π-periodic
    target = sh.col(kin.r_m, pr.ndim) * pr
    u = pr.copy()
    for _ in range(iters):
        res = _arc_length(sh, u) - target
        u = u - res / _curve(sh, u)[0]
        if np.all(np.abs(res) <= 1e-13 * sh.col(kin.r_m, pr.ndim)):
            break
    _, ro, d_p, d_n = _curve(sh, u)
    return ro, d_p + (u - pr), d_n + (u - pr)
