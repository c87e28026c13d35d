"""NVIDIA Warp translation of the clearance reference (``kernels/reference.py``), one ``@wp.func`` per
reference function and with the same names, so that the two files read side by side.

One kernel, ``sweep_kernel``, evaluates for every (design, ψ) pair of a block the three values of
``reference.Clearance.sweep``: h_RG, h_GR and gap_c (the candidate-point gap, the minimum over every
candidate point of ``Clearance.gap_candidates``; the deepest-overlap search of ``Clearance.gap`` is not
part of it). :func:`sweep` is the host entry point.

Inputs of the kernel. The derived geometry (``kernels.model.Geometry``, 23 fields, tooth counts
included as ``z_r``/``z_g``) is computed on the host in float64 by ``kernels.model.geometry`` and passed
as one (n_designs, 23) array in the kernel's precision; the kernel copies a row into a ``Geometry``
struct. So the tooth counts are per design. Also per design: the neutral radius r_m (n,), the
wave-generator harmonics as orders (n_terms,) int32 and a, b (n, n_terms); and ψ (n, k) (a shared
ψ of shape (k,) is broadcast by the host). Outputs: three (n, k) arrays.

Precision. The module is built once per scalar type (float32, float64) by a factory closed over that
type (Warp closures; every literal is cast to the scalar type). The float32 build keeps the
reference's cancellation-free forms (``point_distance``, ``flex_to_circ``'s r − r_m − 2 r sin²) and
takes the geometry from float64 on the host, but it carries ABSOLUTE polar radii (d, r_aG, ...) in
float32, so its error grows with the gear's size (one float32 step is 1.9 nm at 20 mm, 15 nm at
160 mm). Measured against the float64 NumPy reference (tests/test_warp_kernels.py: 240 random valid
designs of tests/test_reference.py's generator, m 0.1–1 mm, Z_R 23–319, r_G 2.1–158 mm, 48 random ψ
each, device "cpu"):

* float64: max |error| 3.2e-14 mm on h_RG, h_GR and gap_c (tolerance 1e-6 mm = 1e-3 µm);
* float32: max |error| 0.011 µm over the designs with r_G ≤ 50 mm (185 of 240), 0.020 µm up to
  r_G = 80 mm, 0.031 µm over all (worst: m = 1, Z_R = 285, r_G = 143 mm), i.e. about 5 float32 steps
  of r_G. Bound tested: 0.02 µm for r_G ≤ 50 mm; 0.01 µm + 2.5e-7 r_G for every design. Holding
  0.02 µm at r_G ≈ 150 mm would need the radii carried relative to a per-design reference radius
  (d − R0 through flex_to_circ / circ_to_flex and the sd_* functions, inv(α) as a difference).

Warp is imported lazily (on the first call that needs it): importing this module imports NumPy
only. If WARP_CACHE_PATH is not set, the kernel cache goes to a per-user temporary directory.
"""
# (no ``from __future__ import annotations``: Warp evaluates the annotations of the closures below)
import math
import os
import tempfile

import numpy as np

from . import model as M

__all__ = ["sweep", "build", "GEOMETRY_FIELDS"]

GEOMETRY_FIELDS = M.Geometry._fields
_BUILT: dict = {}


def _warp():
    """Import and initialise Warp (kernel cache in a writable per-user directory)."""
    import warp as wp

    try:
        from warp._src import context as _ctx
        initialised = _ctx.runtime is not None
    except Exception:  # pragma: no cover - private layout changed
        initialised = False
    if not initialised and "WARP_CACHE_PATH" not in os.environ and wp.config.kernel_cache_dir is None:
        path = os.path.join(tempfile.gettempdir(), f"swg-warp-{os.getuid()}")
        os.makedirs(path, exist_ok=True)
        wp.config.kernel_cache_dir = path
    wp.init()
    return wp


def build(precision: str = "float64"):
    """The Warp functions and the kernel for one scalar type, built on first use; returns a namespace
    (``types.SimpleNamespace``) holding every ``wp.func``, the structs and ``sweep_kernel``."""
    if precision in _BUILT:
        return _BUILT[precision]
    wp = _warp()
    if precision == "float64":
        real = wp.float64
    elif precision == "float32":
        real = wp.float32
    else:
        raise ValueError(f"precision must be 'float32' or 'float64' (got {precision!r})")
    ns = _make(wp, real)
    _BUILT[precision] = ns
    return ns


def _make(wp, real):
    import types

    ZERO = real(0.0)
    ONE = real(1.0)
    TWO = real(2.0)
    FOUR = real(4.0)
    HALF = real(0.5)
    PI = real(math.pi)
    TWO_PI = real(2.0 * math.pi)
    INF = real(math.inf)
    TINY = real(1e-12)

    # ------------------------------------------------------------------ structs

    @wp.struct
    class Geometry:
        """kernels.model.Geometry of one design."""
        z_r: real
        z_g: real
        r_r: real
        r_br: real
        r_ar: real
        r_fr: real
        beta_br: real
        r_lo: real
        tau_ar: real
        tau_lo: real
        l_ar: real
        l_lo: real
        hp_r: real
        r_g: real
        r_bg: real
        r_ag: real
        r_fg: real
        beta_bg: real
        tau_ag: real
        tau_fg: real
        l_ag: real
        l_fg: real
        pitch_g: real

    @wp.struct
    class Placement:
        """reference.Placement: origin and frame rotation of tooth 0 in the circular spline frame."""
        ox: real
        oy: real
        ct: real
        st: real
        psi_t: real

    @wp.func
    def load_geometry(geo: wp.array2d(dtype=real), i: int):
        """Row i of the (n, 23) geometry array (columns in kernels.model.Geometry order)."""
        g = Geometry()
        g.z_r = geo[i, 0]
        g.z_g = geo[i, 1]
        g.r_r = geo[i, 2]
        g.r_br = geo[i, 3]
        g.r_ar = geo[i, 4]
        g.r_fr = geo[i, 5]
        g.beta_br = geo[i, 6]
        g.r_lo = geo[i, 7]
        g.tau_ar = geo[i, 8]
        g.tau_lo = geo[i, 9]
        g.l_ar = geo[i, 10]
        g.l_lo = geo[i, 11]
        g.hp_r = geo[i, 12]
        g.r_g = geo[i, 13]
        g.r_bg = geo[i, 14]
        g.r_ag = geo[i, 15]
        g.r_fg = geo[i, 16]
        g.beta_bg = geo[i, 17]
        g.tau_ag = geo[i, 18]
        g.tau_fg = geo[i, 19]
        g.l_ag = geo[i, 20]
        g.l_fg = geo[i, 21]
        g.pitch_g = geo[i, 22]
        return g

    # ------------------------------------------------------------------ model.py helpers

    @wp.func
    def inv_arccos(u: real):
        """model.inv_arccos: √(1 − u²)/u − arccos u for 0 < u ≤ 1."""
        return wp.sqrt(wp.max(ONE - u * u, ZERO)) / u - wp.acos(wp.min(u, ONE))

    # ------------------------------------------------------------------ small geometry helpers

    @wp.func
    def wrap_angle(a: real):
        """Angle reduced to [−π, π] (rint: round half to even, like np.round)."""
        return a - TWO_PI * wp.rint(a / TWO_PI)

    @wp.func
    def point_distance(d: real, a: real, r: real, t: real):
        """√((d − r)² + 4 d r sin²((a − t)/2)): no cancellation when d ≈ r."""
        s = wp.sin(HALF * (a - t))
        return wp.sqrt((d - r) * (d - r) + FOUR * d * r * s * s)

    @wp.func
    def involute_polar(roll: real, r_b: real, beta_b: real):
        """Polar (r, half angle) of the involute point of roll angle ``roll``."""
        return r_b * wp.sqrt(ONE + roll * roll), beta_b - (roll - wp.atan(roll))

    @wp.func
    def flank_distance(d: real, a: real, r_b: real, beta_b: real, l_lo: real, l_hi: real):
        """(normal distance to the flank or +inf off the flank, δ = a − τ(d))."""
        u = wp.min(r_b / d, ONE)
        delta = a - (beta_b - inv_arccos(u))
        l_d = wp.sqrt(wp.max(d * d - r_b * r_b, ZERO))
        l_foot = l_d - r_b * delta
        ok = (d > r_b) and (l_foot >= l_lo) and (l_foot <= l_hi)
        return wp.where(ok, r_b * wp.abs(delta), INF), delta

    @wp.func
    def arc_distance(d: real, a: real, r: real, a_lo: real, a_hi: real):
        """|d − r| when a_lo ≤ a ≤ a_hi, else +inf."""
        return wp.where((a >= a_lo) and (a <= a_hi), wp.abs(d - r), INF)

    # ------------------------------------------------------------------ signed distances

    @wp.func
    def sd_circ(d: real, theta: real, g: Geometry):
        """Signed distance from (d, θ) (circular spline frame) to the circular spline's material."""
        p = g.pitch_g
        a = wp.abs(theta - p * wp.rint(theta / p))
        dist, delta = flank_distance(d, a, g.r_bg, g.beta_bg, g.l_ag, g.l_fg)
        dist = wp.min(dist, point_distance(d, a, g.r_ag, g.tau_ag))   # tip corner
        dist = wp.min(dist, point_distance(d, a, g.r_fg, g.tau_fg))   # root corner
        dist = wp.min(dist, arc_distance(d, a, g.r_fg, ZERO, g.tau_fg))   # root arc
        dist = wp.min(dist, arc_distance(d, a, g.r_ag, g.tau_ag, INF))    # tip land
        inside = (d >= g.r_fg) or ((d >= g.r_ag) and (delta >= ZERO))
        return wp.where(inside, -dist, dist)

    @wp.func
    def sd_flex(d: real, phi: real, g: Geometry):
        """Signed distance from (d, φ) (flexspline gear frame) to flexspline tooth 0 on its rim."""
        a = wp.abs(phi)
        dist, delta = flank_distance(d, a, g.r_br, g.beta_br, g.l_lo, g.l_ar)
        dist = wp.min(dist, point_distance(d, a, g.r_ar, g.tau_ar))   # tip corner
        dist = wp.min(dist, point_distance(d, a, g.r_lo, g.tau_lo))   # foot of the involute
        dist = wp.min(dist, arc_distance(d, a, g.r_ar, ZERO, g.tau_ar))   # tip land
        # radial line at angle β_bR from r_fR up to r_bR (only where r_bR > r_fR)
        has_line = g.r_br > g.r_fr
        along = d * wp.cos(a - g.beta_br)
        across = wp.abs(d * wp.sin(a - g.beta_br))
        dist = wp.min(dist, wp.where(has_line and (along >= g.r_fr) and (along <= g.r_br), across, INF))
        dist = wp.min(dist, point_distance(d, a, g.r_fr, g.tau_lo))   # root corner
        dist = wp.min(dist, arc_distance(d, a, g.r_fr, g.tau_lo, PI))     # root circle (the rim)
        inside = (d < g.r_fr) or ((d <= g.r_ar) and wp.where(d > g.r_br, delta <= ZERO, a <= g.beta_br))
        return wp.where(inside, -dist, dist)

    # ------------------------------------------------------------------ kinematics

    @wp.func
    def wave_displacement(psi: real, orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                          b_n: wp.array2d(dtype=real), i: int):
        """(w, v, w') of design i for w(ψ) = Σ a_n cos nψ + b_n sin nψ (terms: orders[t], a_n[i, t],
        b_n[i, t])."""
        w = ZERO
        v = ZERO
        dw = ZERO
        for t in range(orders.shape[0]):
            n = real(orders[t])
            a = a_n[i, t]
            b = b_n[i, t]
            c = wp.cos(n * psi)
            s = wp.sin(n * psi)
            w = w + a * c + b * s
            v = v - (a * s + b * (ONE - c)) / n
            dw = dw + n * (b * c - a * s)
        return w, v, dw

    @wp.func
    def rim_rotation(dw: real, v: real, r_m: real):
        """μ(ψ) = −atan((w' − v) / r_m)."""
        return -wp.atan((dw - v) / r_m)

    @wp.func
    def tooth_placement(psi: real, orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                        b_n: wp.array2d(dtype=real), i: int, r_m: real, z_r: real, z_g: real):
        """Tooth frame of tooth 0 at cycle position ψ (circular spline fixed)."""
        w, v, dw = wave_displacement(psi, orders, a_n, b_n, i)
        phi = psi * (z_g - z_r) / z_g
        rad = r_m + w
        rho = wp.sqrt(rad * rad + v * v)
        th = phi + wp.atan2(v, rad)
        psi_t = phi + rim_rotation(dw, v, r_m)
        pl = Placement()
        pl.ox = -rho * wp.sin(th)
        pl.oy = rho * wp.cos(th)
        pl.ct = wp.cos(psi_t)
        pl.st = wp.sin(psi_t)
        pl.psi_t = psi_t
        return pl

    @wp.func
    def flex_to_circ(r: real, ang: real, pl: Placement, r_m: real):
        """Polar (r, ang) in the flexspline gear frame → polar (d, θ) in the circular spline frame."""
        s = wp.sin(HALF * ang)
        xr = -r * wp.sin(ang)
        yr = (r - r_m) - TWO * r * s * s          # r cos(ang) − r_m without cancellation
        x = pl.ct * xr - pl.st * yr + pl.ox
        y = pl.st * xr + pl.ct * yr + pl.oy
        return wp.sqrt(x * x + y * y), wp.atan2(-x, y)

    @wp.func
    def circ_to_flex(r: real, ang: real, pl: Placement, r_m: real):
        """Polar (r, ang) in the circular spline frame → polar (d, φ) in the flexspline gear frame."""
        dx = -r * wp.sin(ang) - pl.ox
        dy = r * wp.cos(ang) - pl.oy
        xr = pl.ct * dx + pl.st * dy
        yr = -pl.st * dx + pl.ct * dy + r_m
        return wp.sqrt(xr * xr + yr * yr), wp.atan2(-xr, yr)

    @wp.func
    def flex_centre(pl: Placement, r_m: real):
        """Centre of the flexspline gear frame in the circular spline frame."""
        return pl.ox + r_m * pl.st, pl.oy - r_m * pl.ct

    # ------------------------------------------------------------------ candidate points

    @wp.func
    def common_tangents(pl: Placement, g: Geometry, r_m: real):
        """Normal angles (circular spline frame) of the two external common tangents of the base
        circles, and whether they exist: (angle_1, angle_2, ok)."""
        fx, fy = flex_centre(pl, r_m)
        dist = wp.sqrt(fx * fx + fy * fy)
        k = g.r_bg - g.r_br
        ok = dist > k
        cos_g = wp.where(ok, k / wp.where(ok, dist, ONE), ONE)
        gam = wp.acos(wp.min(cos_g, ONE))
        base = wp.atan2(-fx, fy)                       # polar angle of O_F
        return base + gam, base - gam, ok

    @wp.func
    def flank_points_on_lines(theta_t: real, sgn: real, offset: real, r_b: real, beta_b: real,
                              l_lo: real, l_hi: real):
        """The reference's function for ONE tangent angle θ_T, ONE flank side (sgn = +1 left, −1
        right) and ONE tooth or space centred at half angle ``offset`` (j·pitch; 0 for the flexspline);
        the reference stacks sides × spaces × tangents. Returns (r, angle, valid)."""
        # left flank of space j: roll = β_b + j p − θ_T;  right flank: roll = β_b − j p + θ_T
        roll = wrap_angle(beta_b + sgn * (offset - theta_t))
        length = r_b * roll
        ok = (length >= l_lo) and (length <= l_hi)
        rr, half = involute_polar(wp.where(ok, roll, l_lo / r_b), r_b, beta_b)
        return rr, offset + sgn * half, ok

    @wp.func
    def line_of_centres(pl: Placement, r_m: real):
        """Polar angle of the direction circular spline centre → flexspline centre, and whether
        it is defined."""
        fx, fy = flex_centre(pl, r_m)
        return wp.atan2(-fx, fy), wp.sqrt(fx * fx + fy * fy) > TINY

    @wp.func
    def flex_points_sd(pl: Placement, r: real, a: real, g: Geometry, r_m: real):
        """Clearance._flex_points_sd: sd_circ of a flexspline point given polar in its gear frame."""
        d, th = flex_to_circ(r, a, pl, r_m)
        return sd_circ(d, th, g)

    @wp.func
    def circ_points_sd(pl: Placement, r: real, a: real, g: Geometry, r_m: real):
        """Clearance._circ_points_sd: sd_flex of a circular spline point given polar in its frame."""
        d, ph = circ_to_flex(r, a, pl, r_m)
        return sd_flex(d, ph, g)

    @wp.func
    def gap_candidates(pl: Placement, g: Geometry, r_m: real):
        """The candidate-point logic of Clearance.gap_candidates, reduced on the fly: returns
        (min over the flexspline tip corners, min over the circular spline tip corners, min over all
        flexspline candidates, min over all circular spline candidates); invalid candidates count
        as +inf, as in the reference."""
        # flexspline points: corners (tip corners first: FLEX_TIP_CANDIDATES)
        f_tip = wp.min(flex_points_sd(pl, g.r_ar, g.tau_ar, g, r_m),
                       flex_points_sd(pl, g.r_ar, -g.tau_ar, g, r_m))
        vf = f_tip
        vf = wp.min(vf, flex_points_sd(pl, g.r_lo, g.tau_lo, g, r_m))
        vf = wp.min(vf, flex_points_sd(pl, g.r_lo, -g.tau_lo, g, r_m))
        vf = wp.min(vf, flex_points_sd(pl, g.r_fr, g.tau_lo, g, r_m))
        vf = wp.min(vf, flex_points_sd(pl, g.r_fr, -g.tau_lo, g, r_m))
        vf = wp.min(vf, flex_points_sd(pl, g.r_fr, g.hp_r, g, r_m))
        vf = wp.min(vf, flex_points_sd(pl, g.r_fr, -g.hp_r, g, r_m))
        # circular spline points: tip and root corners around spaces −1, 0, +1
        c_tip = INF
        vc = INF
        for jj in range(-1, 2):
            off = real(float(jj)) * g.pitch_g
            for q in range(2):
                sg = ONE - TWO * real(float(q))
                tip = circ_points_sd(pl, g.r_ag, off + sg * g.tau_ag, g, r_m)
                c_tip = wp.min(c_tip, tip)
                vc = wp.min(vc, tip)
                vc = wp.min(vc, circ_points_sd(pl, g.r_fg, off + sg * g.tau_fg, g, r_m))

        # flank against flank: common tangents of the base circles
        n1, n2, nok = common_tangents(pl, g, r_m)
        if nok:
            for q in range(2):
                sgn = ONE - TWO * real(float(q))
                for t in range(2):
                    nang = wp.where(t == 0, n1, n2)
                    r_, a_, ok_ = flank_points_on_lines(nang - pl.psi_t, sgn, ZERO, g.r_br, g.beta_br,
                                                        g.l_lo, g.l_ar)
                    if ok_:
                        vf = wp.min(vf, flex_points_sd(pl, r_, a_, g, r_m))
                    for jj in range(-1, 2):
                        r_, a_, ok_ = flank_points_on_lines(nang, sgn, real(float(jj)) * g.pitch_g,
                                                            g.r_bg, g.beta_bg, g.l_ag, g.l_fg)
                        if ok_:
                            vc = wp.min(vc, circ_points_sd(pl, r_, a_, g, r_m))

        # arc against arc: the line of centres, both directions
        th_u, uok = line_of_centres(pl, r_m)
        if uok:
            p = g.pitch_g
            for t in range(2):
                th_dir = wrap_angle(th_u + real(float(t)) * PI)    # circular spline frame
                ph_dir = wrap_angle(th_dir - pl.psi_t)              # flexspline frame
                aph = wp.abs(ph_dir)
                if aph <= g.tau_ar:
                    vf = wp.min(vf, flex_points_sd(pl, g.r_ar, ph_dir, g, r_m))
                if (aph >= g.tau_lo) and (aph <= g.hp_r):
                    vf = wp.min(vf, flex_points_sd(pl, g.r_fr, ph_dir, g, r_m))
                jn = wp.rint(th_dir / p)
                red = wp.abs(th_dir - jn * p)
                if wp.abs(jn) <= ONE:
                    if red <= g.tau_fg:
                        vc = wp.min(vc, circ_points_sd(pl, g.r_fg, th_dir, g, r_m))
                    if red >= g.tau_ag:
                        vc = wp.min(vc, circ_points_sd(pl, g.r_ag, th_dir, g, r_m))

        # radial line below the flexspline base circle against a circular spline flank
        if g.r_br > g.r_fr:
            fx, fy = flex_centre(pl, r_m)
            for q in range(2):
                sgn = ONE - TWO * real(float(q))
                ang = sgn * g.beta_br + pl.psi_t
                proj = -fx * wp.sin(ang) + fy * wp.cos(ang)
                for t in range(2):
                    s_len = wp.where(t == 0, g.r_bg - proj, -g.r_bg - proj)
                    if (s_len >= g.r_fr) and (s_len <= g.r_br):
                        vf = wp.min(vf, flex_points_sd(pl, s_len, sgn * g.beta_br, g, r_m))
        return f_tip, c_tip, vf, vc

    # ------------------------------------------------------------------ the kernel

    @wp.kernel
    def sweep_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                     orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                     b_n: wp.array2d(dtype=real), psi: wp.array2d(dtype=real),
                     h_rg: wp.array2d(dtype=real), h_gr: wp.array2d(dtype=real),
                     gap_c: wp.array2d(dtype=real)):
        """Clearance.sweep for design i at ψ[i, k]: h_RG, h_GR and the candidate gap [mm]."""
        i, k = wp.tid()
        g = load_geometry(geo, i)
        rm = r_m[i]
        pl = tooth_placement(psi[i, k], orders, a_n, b_n, i, rm, g.z_r, g.z_g)
        f_tip, c_tip, vf, vc = gap_candidates(pl, g, rm)
        h_rg[i, k] = f_tip
        h_gr[i, k] = c_tip
        gap_c[i, k] = wp.min(vf, vc)

    return types.SimpleNamespace(**{k: v for k, v in locals().items() if not k.startswith("_")})


# ---------------------------------------------------------------------- host side

def design_arrays(design: M.Design):
    """Per-design float64 inputs of the kernel: geometry (n, 23), r_m (n,), orders (t,), a, b (n, t)."""
    g = M.geometry(design)
    terms = M.wave_harmonics(design)
    r_m = M.neutral_radius(design)
    n = max([np.size(f) for f in g] + [np.size(r_m)] + [max(np.size(a), np.size(b)) for _, a, b in terms])
    geo = np.stack([np.broadcast_to(np.asarray(f, dtype=float), (n,)) for f in g], axis=1)
    rm = np.broadcast_to(np.asarray(r_m, dtype=float), (n,)).copy()
    orders = np.array([int(k) for k, _, _ in terms], dtype=np.int32)
    a = np.stack([np.broadcast_to(np.asarray(x, dtype=float), (n,)) for _, x, _ in terms], axis=1)
    b = np.stack([np.broadcast_to(np.asarray(x, dtype=float), (n,)) for _, _, x in terms], axis=1)
    return geo, rm, orders, a, b


def sweep(design: M.Design, psi: np.ndarray, device: str = "cpu", precision: str = "float64"):
    """(h_RG, h_GR, gap_c) [mm], float64 arrays of shape (n, k), of ``design`` (a batch when fields are
    arrays of shape (n,), tooth counts included) at ψ of shape (k,) (shared) or (n, k), computed by the
    Warp kernel in ``precision`` ("float32" or "float64") on ``device``. Same values as
    ``reference.Clearance(design).sweep(psi)``. Validate the design first (kernels.model.validate)."""
    ns = build(precision)
    wp = _warp()
    npt = np.float64 if precision == "float64" else np.float32
    geo, rm, orders, a, b = design_arrays(design)
    n = geo.shape[0]
    psi = np.asarray(psi, dtype=float)
    if psi.ndim == 1:
        psi = np.broadcast_to(psi, (n, psi.size))
    elif psi.ndim != 2 or psi.shape[0] not in (1, n):
        raise ValueError(f"psi must have shape (k,) or ({n}, k) (got {psi.shape})")
    psi = np.broadcast_to(psi, (n, psi.shape[1]))
    k = psi.shape[1]
    real = ns.real
    arr = lambda x: wp.array(np.ascontiguousarray(x, dtype=npt), dtype=real, device=device)
    outs = [wp.zeros((n, k), dtype=real, device=device) for _ in range(3)]
    if n and k:
        wp.launch(ns.sweep_kernel, dim=(n, k),
                  inputs=[arr(geo), arr(rm), wp.array(orders, dtype=wp.int32, device=device), arr(a),
                          arr(b), arr(psi)],
                  outputs=outs, device=device)
    return tuple(o.numpy().astype(np.float64) for o in outs)
