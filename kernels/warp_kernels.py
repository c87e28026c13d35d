"""NVIDIA Warp translation of the clearance reference (``kernels/reference.py``), one ``@wp.func`` per
reference function and with the same names, so that the two files read side by side.

One kernel, ``sweep_kernel``, evaluates for every (design, ψ) pair of a block the three values of
``reference.Clearance.sweep``: h_RG, h_GR and gap_c (the candidate-point gap, the minimum over every
candidate point of ``Clearance.gap_candidates``; the deepest-overlap search of ``Clearance.gap`` is not
part of it). :func:`sweep` is the host entry point. :func:`evaluate` is ``reference.evaluate`` in
five kernels: ``evaluate_deep_kernel`` (one thread per (design, DEEP_STRIDE-th sample): the candidates
there, the overlapping samples listed), ``evaluate_overlap_kernel`` (one thread per listed sample: the
deepest overlap there), ``evaluate_sweep_kernel`` (one thread per design: the streamed sweep, its
candidates, the engaged teeth), ``evaluate_refine_kernel`` (one thread per (refinement task, design)) and
``evaluate_finish_kernel`` (one per design: best candidates, backlash, radial clearances, feasible);
on a GPU a large batch in blocks queued on CUDA streams in turn (``evaluate_launch`` /
``evaluate_collect``), the host building one block's inputs while the GPU runs the others.

Inputs of the kernel. The derived geometry (``kernels.model.Geometry``, 27 fields, tooth counts
included as ``z_r``/``z_g``) is computed on the host in float64 by ``kernels.model.geometry`` and passed
as one (n_designs, 27) array in the kernel's precision; the kernel copies a row into a ``Geometry``
struct. So the tooth counts are per design. Also per design: the neutral radius r_m (n,), the
wave-generator harmonics as orders (n_terms,) int32 and a, b (n, n_terms); and ψ (n, k) (a shared
ψ of shape (k,) is broadcast by the host). Outputs: three (n, k) arrays.

Precision. The module is built once per scalar type (float32, float64) by a factory closed over that
type (Warp closures; every literal is cast to the scalar type). The float32 build keeps the
reference's cancellation-free forms (``point_distance``, ``flex_to_circ``'s r − r_m − 2 r sin²) and
takes the geometry from float64 on the host, but it carries ABSOLUTE polar radii (d, r_aG, ...) in
float32, where one step is 1.9 nm at 20 mm and 15 nm at 160 mm. Measured against the float64 NumPy reference (tests/test_warp_kernels.py: 240 random valid
designs of tests/test_reference.py's generator, m 0.1–1 mm, Z_R 23–319, r_G 2.1–158 mm, 48 random ψ
each, device "cpu"):

* float64: max |error| 1.4e-14 mm on h_RG, h_GR and gap_c (tolerance 1e-6 mm = 1e-3 µm);
* float32: max |error| 0.0185 µm over all (0.0049 µm over the designs with r_G ≤ 50 mm), with the
  transforms and the involute angle written without cancellation (reference.flex_to_circ,
  circ_to_flex, flex_centre, roll_involute); tested bound 0.02 µm for every design. The whole
  evaluation (refined minima, backlash) in float32: max 0.024 µm on 200 designs (bound tested:
  0.03 µm + 2.5e-7 r_G). The flank-only backlash (``side_gap``, model 1.1) in float32: max 0.0095 µm
  on 200 random designs (0.0034 µm for r_G ≤ 50 mm); case C −177.8495 µm against −177.8505 µm.

Warp is imported lazily (on the first call that needs it): importing this module imports NumPy
only. If WARP_CACHE_PATH is not set, the kernel cache goes to a per-user temporary directory.
"""
# (no ``from __future__ import annotations``: Warp evaluates the annotations of the closures below)
import math
import os
import tempfile

import numpy as np

from . import model as M
from . import reference as R
from .inputs import concat_results, deep_samples, design_blocks, kernel_inputs
from .stages import StageClock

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
    if not initialised:
        if not os.environ.get("SWG_VERBOSE"):              # no banner on stdout (JSON output)
            wp.config.log_level = wp.LOG_WARNING
        if "WARP_CACHE_PATH" not in os.environ and wp.config.kernel_cache_dir is None:
            try:
                from .cache import cache_dir
                path = os.path.join(cache_dir(), "warp")
            except Exception:  # noqa: BLE001 - fall back to the temporary directory
                path = os.path.join(tempfile.gettempdir(), f"swg-warp-{os.getuid()}")
            os.makedirs(path, exist_ok=True)
            wp.config.kernel_cache_dir = path
        _init_quietly(wp)
    return wp


def _init_quietly(wp):
    """wp.init() with the native library's 'no CUDA driver' notice (printed on a machine without a
    GPU, straight to file descriptor 2) kept off stderr; anything else it prints passes through."""
    import sys
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        wp.init()
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        sys.stderr.flush()
        saved = os.dup(fd)
        os.dup2(tmp.fileno(), fd)
        try:
            wp.init()
        finally:
            os.dup2(saved, fd)
            os.close(saved)
        tmp.seek(0)
        text = tmp.read().decode(errors="replace")
    rest = [ln for ln in text.splitlines() if "Could not find or load the NVIDIA CUDA driver" not in ln]
    if rest:
        print("\n".join(rest), file=sys.stderr)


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


# Register cap of the CUDA evaluation kernels, per precision (None: the compiler's choice, 255 on
# sm_90; CPU builds ignore it). float32: 128, measured on an H100 on 2026-12-14 (BENCHMARKS.md): the
# 201 x 201 x 13 grid in 1.20 s against 1.44 s uncapped, the same results; fewer registers let more
# threads share an SM than the few spills cost. float64: uncapped (not measured with a cap).
# SWG_WARP_MAX_REGISTERS=N overrides both (0: no cap), a knob for benchmarks.
EVAL_MAX_REGISTERS = {"float32": 128, "float64": None}


def _eval_max_registers(precision: str):
    env = os.environ.get("SWG_WARP_MAX_REGISTERS")
    if env:
        return int(env) or None
    return EVAL_MAX_REGISTERS[precision]


def _make(wp, real):
    import types

    EVAL_REGISTERS = _eval_max_registers("float32" if real is wp.float32 else "float64")

    # Each kernel is a Warp module of its own (module="unique"), forward only (no adjoints, which would
    # double the generated code): the small sweep kernels then compile without the evaluation kernel,
    # and a kernel cache built ahead of time (benchmarks/aot_build.py) matches whatever a process builds.

    ZERO = real(0.0)
    ONE = real(1.0)
    TWO = real(2.0)
    FOUR = real(4.0)
    HALF = real(0.5)
    PI = real(math.pi)
    TWO_PI = real(2.0 * math.pi)
    INF = real(math.inf)
    TINY = real(1e-12)
    # 1/k of the series in roll_involute, made here: a literal inside a Warp function is a float32
    # constant even in the float64 build (measured: 5.5e-8 mm of error at r_b = 130 mm)
    INV29 = real(1.0 / 29.0)
    INV27 = real(1.0 / 27.0)
    INV25 = real(1.0 / 25.0)
    INV23 = real(1.0 / 23.0)
    INV21 = real(1.0 / 21.0)
    INV19 = real(1.0 / 19.0)
    INV17 = real(1.0 / 17.0)
    INV15 = real(1.0 / 15.0)
    INV13 = real(1.0 / 13.0)
    INV11 = real(1.0 / 11.0)
    INV9 = real(1.0 / 9.0)
    INV7 = real(1.0 / 7.0)
    INV5 = real(1.0 / 5.0)
    INV3 = real(1.0 / 3.0)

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
        psi_c: real     # where the engagement sits (kernels/teeth.py); zero: tooth 0, space 0
        turn: real
        sx: real
        sy: real

    @wp.struct
    class Placement:
        """reference.Placement: origin and frame rotation of tooth 0 in the circular spline frame,
        and ρ − r_m, θ, ψ_t − θ (with its cosine and sine) for the transforms without cancellation."""
        ox: real
        oy: real
        ct: real
        st: real
        psi_t: real
        rho_off: real
        th: real
        dl: real
        cd: real
        sd: real

    @wp.func
    def load_geometry(geo: wp.array2d(dtype=real), i: int):
        """Row i of the (n, 27) geometry array (columns in kernels.model.Geometry order)."""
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
        g.psi_c = geo[i, 23]
        g.turn = geo[i, 24]
        g.sx = geo[i, 25]
        g.sy = geo[i, 26]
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
    def roll_involute(d: real, r_b: real):
        """reference.roll_involute: inv(arccos(r_b/d)) = t − atan t without cancellation."""
        t = wp.sqrt(wp.max((d - r_b) * (d + r_b), ZERO)) / r_b
        q = ONE + wp.sqrt(ONE + t * t)
        u = t / q
        u2 = u * u
        ser = INV29
        ser = INV27 - u2 * ser
        ser = INV25 - u2 * ser
        ser = INV23 - u2 * ser
        ser = INV21 - u2 * ser
        ser = INV19 - u2 * ser
        ser = INV17 - u2 * ser
        ser = INV15 - u2 * ser
        ser = INV13 - u2 * ser
        ser = INV11 - u2 * ser
        ser = INV9 - u2 * ser
        ser = INV7 - u2 * ser
        ser = INV5 - u2 * ser
        ser = INV3 - u2 * ser
        return t * t * t / (q * q) + TWO * u * u2 * ser

    @wp.func
    def flank_distance(d: real, a: real, r_b: real, beta_b: real, l_lo: real, l_hi: real):
        """(normal distance to the flank or +inf off the flank, δ = a − τ(d))."""
        delta = a - (beta_b - roll_involute(d, r_b))
        l_d = wp.sqrt(wp.max((d - r_b) * (d + r_b), ZERO))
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
        # (its cosine and sine only where there is a line: most strain wave gears have none)
        if g.r_br > g.r_fr:
            along = d * wp.cos(a - g.beta_br)
            across = wp.abs(d * wp.sin(a - g.beta_br))
            dist = wp.min(dist, wp.where((along >= g.r_fr) and (along <= g.r_br), across, INF))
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
    def nominal_placement(psi: real, orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                        b_n: wp.array2d(dtype=real), i: int, r_m: real, z_r: real, z_g: real):
        """reference.tooth_placement: tooth frame of tooth 0 at cycle position ψ (circular spline fixed)."""
        w, v, dw = wave_displacement(psi, orders, a_n, b_n, i)
        phi = psi * (z_g - z_r) / z_g
        rad = r_m + w
        rho = wp.sqrt(rad * rad + v * v)
        tilt = wp.atan2(v, rad)
        th = phi + tilt
        mu = rim_rotation(dw, v, r_m)
        psi_t = phi + mu
        pl = Placement()
        pl.ox = -rho * wp.sin(th)
        pl.oy = rho * wp.cos(th)
        pl.ct = wp.cos(psi_t)
        pl.st = wp.sin(psi_t)
        pl.psi_t = psi_t
        pl.rho_off = w + v * v / (rho + rad)      # ρ − r_m without cancellation
        pl.th = th
        pl.dl = mu - tilt                         # ψ_t − θ
        pl.cd = wp.cos(pl.dl)
        pl.sd = wp.sin(pl.dl)
        return pl

    @wp.func
    def shift_placement(p0: Placement, turn: real, sx: real, sy: real, r_m: real):
        """reference.shift_placement: turned by ``turn`` about the circular spline's centre, then
        moved by (sx, sy) in the turned circular spline frame."""
        th = p0.th + turn
        psi_t = p0.psi_t + turn
        c = wp.cos(th)
        s = wp.sin(th)
        xt = c * sx + s * sy
        yt = c * sy - s * sx
        rho = r_m + p0.rho_off
        yy = rho + yt
        rho2 = wp.sqrt(xt * xt + yy * yy)
        dth = wp.atan2(-xt, yy)
        pl = Placement()
        pl.rho_off = p0.rho_off + (xt * xt + yt * (rho + yy)) / (rho2 + rho)
        pl.th = th + dth
        pl.dl = p0.dl - dth
        pl.ox = -rho2 * wp.sin(pl.th)
        pl.oy = rho2 * wp.cos(pl.th)
        pl.ct = wp.cos(psi_t)
        pl.st = wp.sin(psi_t)
        pl.psi_t = psi_t
        pl.cd = wp.cos(pl.dl)
        pl.sd = wp.sin(pl.dl)
        return pl

    @wp.func
    def tooth_placement(psi: real, orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                        b_n: wp.array2d(dtype=real), i: int, r_m: real, g: Geometry):
        """reference.Clearance.placement: the tooth frame at ψ_centre + ψ, turned and moved where the
        engagement is off its nominal place."""
        pl = nominal_placement(psi + g.psi_c, orders, a_n, b_n, i, r_m, g.z_r, g.z_g)
        if g.turn != ZERO or g.sx != ZERO or g.sy != ZERO:
            pl = shift_placement(pl, g.turn, g.sx, g.sy, r_m)
        return pl

    @wp.func
    def flex_to_circ(r: real, ang: real, pl: Placement, r_m: real):
        """Polar (r, ang) in the flexspline gear frame → polar (d, θ) in the circular spline frame,
        in the frame turned by θ, d − r_m formed from small terms only."""
        s = wp.sin(HALF * ang)
        xr = -r * wp.sin(ang)
        yr = (r - r_m) - TWO * r * s * s          # r cos(ang) − r_m without cancellation
        x = pl.cd * xr - pl.sd * yr               # in the frame turned by θ: (x, ρ + y)
        y = pl.sd * xr + pl.cd * yr
        rho = r_m + pl.rho_off
        yy = rho + y
        d0 = wp.sqrt(x * x + yy * yy)
        d = r_m + (pl.rho_off + (x * x + y * (rho + yy)) / (d0 + rho))
        return d, pl.th + wp.atan2(-x, yy)

    @wp.func
    def circ_to_flex(r: real, ang: real, pl: Placement, r_m: real):
        """Polar (r, ang) in the circular spline frame → polar (d, φ) in the flexspline gear frame
        (p_G − O in the frame turned by θ, no cancellation)."""
        bt = ang - pl.th
        s = wp.sin(HALF * bt)
        dx = -r * wp.sin(bt)
        dy = ((r - r_m) - pl.rho_off) - TWO * r * s * s
        xr = pl.cd * dx + pl.sd * dy
        yr = -pl.sd * dx + pl.cd * dy             # tooth frame; gear frame y = r_m + yr
        yy = r_m + yr
        d0 = wp.sqrt(xr * xr + yy * yy)
        return r_m + (xr * xr + yr * (r_m + yy)) / (d0 + r_m), wp.atan2(-xr, yy)

    @wp.func
    def flex_centre(pl: Placement, r_m: real):
        """Centre of the flexspline gear frame in the circular spline frame (turned frame)."""
        h = wp.sin(HALF * pl.dl)
        cx = r_m * pl.sd
        cy = pl.rho_off + TWO * r_m * h * h
        c = wp.cos(pl.th)
        sn = wp.sin(pl.th)
        return c * cx - sn * cy, sn * cx + c * cy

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

    # ------------------------------------------------------------------ clearances at one ψ

    GOLDEN = real((math.sqrt(5.0) - 1.0) / 2.0)
    DEEP_ITERATIONS = R.DEEP_ITERATIONS
    DEEP_STRIDE = R.DEEP_STRIDE
    PRUNE_MARGIN = real(R.PRUNE_MARGIN)

    @wp.func
    def h_rg(pl: Placement, g: Geometry, r_m: real):
        """Clearance.h_rg: the flexspline tip corners to the circular spline."""
        return wp.min(flex_points_sd(pl, g.r_ar, g.tau_ar, g, r_m),
                      flex_points_sd(pl, g.r_ar, -g.tau_ar, g, r_m))

    @wp.func
    def h_gr(pl: Placement, g: Geometry, r_m: real):
        """Clearance.h_gr: the circular spline tip corners of spaces −1, 0, +1 to tooth 0."""
        v = real(INF)
        for jj in range(-1, 2):
            off = real(float(jj)) * g.pitch_g
            v = wp.min(v, circ_points_sd(pl, g.r_ag, off + g.tau_ag, g, r_m))
            v = wp.min(v, circ_points_sd(pl, g.r_ag, off - g.tau_ag, g, r_m))
        return v

    @wp.func
    def piece_range(p: int, g: Geometry):
        """Clearance.outline_pieces: parameter range of outline piece p (0–6 flexspline: flanks,
        tip land, root arcs, radial lines; 7–19 circular spline: flanks of spaces −1, 0, +1, root
        arcs, tip lands out to ± 1.5 pitches)."""
        pe = g.pitch_g
        lo = real(ZERO)
        hi = real(ZERO)
        if p < 2:
            lo = g.l_lo / g.r_br
            hi = g.l_ar / g.r_br
        elif p == 2:
            lo = -g.tau_ar
            hi = g.tau_ar
        elif p == 3:
            lo = g.tau_lo
            hi = g.hp_r
        elif p == 4:
            lo = -g.hp_r
            hi = -g.tau_lo
        elif p < 7:
            lo = g.r_fr
            hi = wp.max(g.r_br, g.r_fr)
        elif p < 13:
            lo = g.l_ag / g.r_bg
            hi = g.l_fg / g.r_bg
        elif p < 16:
            j = real(float(p - 14))
            lo = j * pe - g.tau_fg
            hi = j * pe + g.tau_fg
        elif p == 16:
            lo = -real(1.5) * pe
            hi = -pe - g.tau_ag
        elif p == 17:
            lo = -pe + g.tau_ag
            hi = -g.tau_ag
        elif p == 18:
            lo = g.tau_ag
            hi = pe - g.tau_ag
        else:
            lo = pe + g.tau_ag
            hi = real(1.5) * pe
        return lo, hi

    @wp.func
    def piece_point(p: int, t: real, g: Geometry):
        """Polar point of piece p at parameter t (the ``point`` closures of deepest_overlap)."""
        r = real(ZERO)
        a = real(ZERO)
        if p < 2:
            rr, half = involute_polar(t, g.r_br, g.beta_br)
            r = rr
            a = wp.where(p == 0, half, -half)
        elif p == 2:
            r = g.r_ar
            a = t
        elif p < 5:
            r = g.r_fr
            a = t
        elif p < 7:
            r = t
            a = wp.where(p == 5, g.beta_br, -g.beta_br)
        elif p < 13:
            q = p - 7
            j = real(float(q // 2 - 1))
            rr, half = involute_polar(t, g.r_bg, g.beta_bg)
            r = rr
            a = j * g.pitch_g + wp.where(q % 2 == 0, half, -half)
        elif p < 16:
            r = g.r_fg
            a = t
        else:
            r = g.r_ag
            a = t
        return r, a

    @wp.func
    def piece_sd(p: int, t: real, pl: Placement, g: Geometry, r_m: real):
        """Signed distance of the point of piece p at t to the other body."""
        r, a = piece_point(p, t, g)
        v = ZERO
        if p < 7:
            v = flex_points_sd(pl, r, a, g, r_m)
        else:
            v = circ_points_sd(pl, r, a, g, r_m)
        return v

    @wp.func
    def piece_metric(p: int, g: Geometry):
        """Clearance.piece_metric: (scale, slope) of piece p; arc length between parameters x < y is
        (y − x)(scale + slope (x + y))."""
        scale = real(ZERO)
        slope = real(ZERO)
        if p < 2:
            slope = HALF * g.r_br
        elif p == 2:
            scale = g.r_ar
        elif p < 5:
            scale = g.r_fr
        elif p < 7:
            scale = ONE
        elif p < 13:
            slope = HALF * g.r_bg
        elif p < 16:
            scale = g.r_fg
        else:
            scale = g.r_ag
        return scale, slope

    @wp.func
    def lipschitz_bound(x: real, y: real, f_x: real, f_y: real, scale: real, slope: real):
        """reference.lipschitz_bound: no point of the piece between x and y is below this."""
        return HALF * (f_x + f_y - (y - x) * (scale + slope * (x + y)))

    @wp.func
    def deepest_overlap(pl: Placement, g: Geometry, r_m: real, start: real):
        """Clearance.deepest_overlap: min(start, each outline piece's minimum), each piece searched by
        golden section (DEEP_ITERATIONS steps over its whole length) and at its ends; a piece or a
        search whose Lipschitz bound is not below best + PRUNE_MARGIN stops (pruned_golden).

        Written as one loop over the evaluations of a piece (e = 0: lo, 1: hi, 2: c, 3: d, then the
        golden steps, the last of which only narrows the bracket, then the middle of the last
        bracket), so that piece_sd has one call site: the GPU compilers inline every call, and seven
        sites made the kernels seven times larger. (The last step's new point would only feed one
        more bound check, and a piece that check stops has its middle above best + PRUNE_MARGIN:
        the result is the same.)"""
        # Warp caches a constant such as real(INF) in one variable and binds the first name given it
        # to that variable; a loop that then changes the name writes the cached constant (warp-lang
        # 1.19). Binding each constant first to a name that never changes keeps the others copies.
        inf_ = real(INF)
        zero_ = real(ZERO)
        best = start
        last = DEEP_ITERATIONS + 3      # the last step's bracket, whose middle ends the piece
        for p in range(20):
            lo, hi = piece_range(p, g)
            scale, slope = piece_metric(p, g)
            a = lo
            b = hi
            c = b - GOLDEN * (b - a)
            d = a + GOLDEN * (b - a)
            fa = real(INF)
            fb = real(INF)
            fc = real(INF)
            fd = real(INF)
            left = bool(False)
            alive = bool(True)
            e = int(0)
            while alive:
                x = lo
                if e == 1:
                    x = hi
                elif e == 2:
                    x = c
                elif e == 3:
                    x = d
                else:
                    left = fc <= fd
                    if left:
                        b = d
                        fb = fd
                        d = c
                        fd = fc
                        c = b - GOLDEN * (b - a)
                        x = c
                    else:
                        a = c
                        fa = fc
                        c = d
                        fc = fd
                        d = a + GOLDEN * (b - a)
                        x = d
                    if e == last:
                        x = HALF * (a + b)
                fx = piece_sd(p, x, pl, g, r_m)
                if e == 0:
                    fa = fx
                elif e == 1:
                    fb = fx
                    best = wp.min(best, wp.min(fa, fb))
                    alive = lipschitz_bound(a, b, fa, fb, scale, slope) < best + PRUNE_MARGIN
                elif e == 2:
                    fc = fx
                elif e < last:
                    if e == 3:
                        fd = fx
                    elif left:
                        fc = fx
                    else:
                        fd = fx
                    low = wp.min(wp.min(lipschitz_bound(a, c, fa, fc, scale, slope),
                                        lipschitz_bound(c, d, fc, fd, scale, slope)),
                                 lipschitz_bound(d, b, fd, fb, scale, slope))
                    alive = low < best + PRUNE_MARGIN
                else:
                    best = wp.min(best, fx)
                    alive = False
                e = e + 1
        return best

    @wp.func
    def gap(pl: Placement, g: Geometry, r_m: real):
        """Clearance.gap: the candidate gap, deepened where the bodies overlap."""
        f_tip, c_tip, vf, vc = gap_candidates(pl, g, r_m)
        v = wp.min(vf, vc)
        if v < ZERO:
            v = deepest_overlap(pl, g, r_m, v)
        return v

    @wp.func
    def common_normal_gap(pl: Placement, g: Geometry, r_m: real, s: real):
        """reference.common_normal_gap: the separation of the two infinite involutes of side s along
        their common normal, where it exists with both feet on the flanks; +inf elsewhere."""
        best = real(INF)
        n1, n2, nok = common_tangents(pl, g, r_m)
        if nok:
            fx, fy = flex_centre(pl, r_m)
            for k in range(2):
                n = wp.where(k == 0, n1, n2)
                l_g = g.r_bg * wrap_angle(g.beta_bg - s * n)
                l_r = g.r_br * wrap_angle(g.beta_br - s * (n - pl.psi_t))
                if (l_g >= g.l_ag) and (l_g <= g.l_fg) and (l_r >= g.l_lo) and (l_r <= g.l_ar):
                    best = wp.min(best, l_g - l_r + s * (fx * wp.cos(n) + fy * wp.sin(n)))
        return best

    @wp.func
    def end_to_flank(d: real, a: real, r_b: real, beta_b: real, l_lo: real, l_hi: real, r_lo: real,
                     t_lo: real, r_hi: real, t_hi: real, outward: real):
        """reference.end_to_flank: (counted, signed) distance of a flank end point to the other
        gear's flank piece."""
        delta = a - (beta_b - roll_involute(d, r_b))
        normal = outward * r_b * delta
        l_d = wp.sqrt(wp.max((d - r_b) * (d + r_b), ZERO))
        l_foot = l_d - r_b * delta
        on = (d > r_b) and (l_foot >= l_lo) and (l_foot <= l_hi)
        low = l_foot < l_lo
        end = point_distance(d, a, wp.where(low, r_lo, r_hi), wp.where(low, t_lo, t_hi))
        air = normal >= ZERO
        return wp.where(on, normal, wp.where(air, end, INF)), wp.where(on, normal, wp.where(air, end, -end))

    @wp.func
    def side_gap(pl: Placement, g: Geometry, r_m: real, s: real):
        """reference.flank_side_gap (s = +1 left, −1 right): the signed distance between tooth 0's
        involute flank on that side (r_lo to r_aR) and space 0's (r_aG to r_fG), tip lands, root arcs
        and radial lines excluded: the smallest of (1) the separation along the common normal, where
        it exists with both feet on the flanks; (2) for each of the four flank end points, the signed
        normal distance r_b (|θ| − τ(d)) to the OTHER gear's flank where the normal's foot lies on that
        flank; (3) for an end point on the air side of the other infinite involute whose foot lies off
        the flank, its distance to that flank's nearer end. If none of these exists, the smallest end
        point distance signed by the side of the infinite involute."""
        inf_ = real(INF)            # bound first to a name that never changes (evaluate_finish_kernel)
        counted = common_normal_gap(pl, g, r_m, s)
        signed = real(INF)
        for q in range(2):                 # flexspline ends (tip corner, flank foot) → circular flank
            r = wp.where(q == 0, g.r_ar, g.r_lo)
            t = wp.where(q == 0, g.tau_ar, g.tau_lo)
            d, th = flex_to_circ(r, s * t, pl, r_m)
            c, e = end_to_flank(d, s * th, g.r_bg, g.beta_bg, g.l_ag, g.l_fg, g.r_ag, g.tau_ag,
                                g.r_fg, g.tau_fg, -ONE)
            counted = wp.min(counted, c)
            signed = wp.min(signed, e)
        for q in range(2):                 # circular ends (tip, root corner) → flexspline flank
            r = wp.where(q == 0, g.r_ag, g.r_fg)
            t = wp.where(q == 0, g.tau_ag, g.tau_fg)
            d, ph = circ_to_flex(r, s * t, pl, r_m)
            c, e = end_to_flank(d, s * ph, g.r_br, g.beta_br, g.l_lo, g.l_ar, g.r_lo, g.tau_lo,
                                g.r_ar, g.tau_ar, ONE)
            counted = wp.min(counted, c)
            signed = wp.min(signed, e)
        return wp.where(counted < inf_, counted, signed)

    @wp.func
    def metric_at(m: int, psi: real, orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                  b_n: wp.array2d(dtype=real), i: int, r_m: real, g: Geometry):
        """Clearance.metric(name)(ψ) for m = 0 (h_RG), 1 (h_GR), 2 (gap)."""
        pl = tooth_placement(psi, orders, a_n, b_n, i, r_m, g)
        v = ZERO
        if m == 0:
            v = h_rg(pl, g, r_m)
        elif m == 1:
            v = h_gr(pl, g, r_m)
        else:
            v = gap(pl, g, r_m)
        return v

    @wp.func
    def golden_section(m: int, lo: real, hi: real, iters: int, orders: wp.array(dtype=wp.int32),
                       a_n: wp.array2d(dtype=real), b_n: wp.array2d(dtype=real), i: int, r_m: real,
                       g: Geometry):
        """reference.golden_section of metric m over ψ ∈ [lo, hi] for ``iters`` steps: (ψ*, f(ψ*)).
        One loop over its iters + 2 evaluations (c, d, the steps but the last, whose point nothing
        reads, then the middle of the last bracket), so that metric_at has one call site."""
        # Warp caches a constant such as real(INF) in one variable and binds the first name given it
        # to that variable; a loop that then changes the name writes the cached constant (warp-lang
        # 1.19). Binding each constant first to a name that never changes keeps the others copies.
        inf_ = real(INF)
        zero_ = real(ZERO)
        a = lo
        b = hi
        c = b - GOLDEN * (b - a)
        d = a + GOLDEN * (b - a)
        fc = real(ZERO)
        fd = real(ZERO)
        x = c
        fx = real(ZERO)
        left = bool(False)
        for e in range(iters + 2):
            if e == 1:
                x = d
            elif e > 1:
                left = fc <= fd
                if left:
                    b = d
                    d = c
                    fd = fc
                    c = b - GOLDEN * (b - a)
                    x = c
                else:
                    a = c
                    c = d
                    fc = fd
                    d = a + GOLDEN * (b - a)
                    x = d
                if e == iters + 1:
                    x = HALF * (a + b)
            fx = metric_at(m, x, orders, a_n, b_n, i, r_m, g)
            if e == 0:
                fc = fx
            elif e == 1:
                fd = fx
            elif left:
                fc = fx
            else:
                fd = fx
        return x, fx

    @wp.func
    def insert3(v: real, k: int, v0: real, k0: int, v1: real, k1: int, v2: real, k2: int):
        """Keep the three smallest (value, index) pairs, earlier index first on ties (the stable
        argsort of refine_minimum)."""
        if v < v0:
            v2 = v1
            k2 = k1
            v1 = v0
            k1 = k0
            v0 = v
            k0 = k
        elif v < v1:
            v2 = v1
            k2 = k1
            v1 = v
            k1 = k
        elif v < v2:
            v2 = v
            k2 = k
        return v0, k0, v1, k1, v2, k2

    @wp.func
    def wrap_period(x: real, period: real):
        """wrap_angle_period: ψ reduced into [−P/2, P/2)."""
        y = x + HALF * period
        return y - period * wp.floor(y / period) - HALF * period

    @wp.func
    def report_psi(x: real, period: real, symmetric: bool):
        """ψ of a minimum as reported: wrapped into [−P/2, P/2), +|ψ| on a mirror-symmetric cycle."""
        y = wrap_period(x, period)
        if symmetric:
            y = wp.abs(y)
        return y

    @wp.func
    def sample_values(psi: real, s: int, orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                      b_n: wp.array2d(dtype=real), i: int, r_m: real, g: Geometry,
                      deep: wp.array3d(dtype=real)):
        """The sweep at one sample: (h_RG, h_GR, candidate gap, swept gap) where the swept gap on
        every DEEP_STRIDE-th sample is the deepened one of evaluate_deep_kernel (as _evaluate_chunk
        does); there all four come from evaluate_deep_kernel, which computed them at that ψ."""
        f_tip = real(ZERO)
        c_tip = real(ZERO)
        gc = real(ZERO)
        gs = real(ZERO)
        if s % DEEP_STRIDE == 0:
            j = s // DEEP_STRIDE
            gs = deep[i, j, 0]
            f_tip = deep[i, j, 1]
            c_tip = deep[i, j, 2]
            gc = deep[i, j, 3]
        else:
            pl = tooth_placement(psi, orders, a_n, b_n, i, r_m, g)
            f_tip, c_tip, vf, vc = gap_candidates(pl, g, r_m)
            gc = wp.min(vf, vc)
            gs = gc
        return f_tip, c_tip, gc, gs

    # ------------------------------------------------------------------ the kernels

    @wp.kernel(module="unique", enable_backward=False)
    def sweep_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                     orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                     b_n: wp.array2d(dtype=real), psi: wp.array2d(dtype=real),
                     h_rg: wp.array2d(dtype=real), h_gr: wp.array2d(dtype=real),
                     gap_c: wp.array2d(dtype=real)):
        """Clearance.sweep for design i at ψ[i, k]: h_RG, h_GR and the candidate gap [mm]."""
        i, k = wp.tid()
        g = load_geometry(geo, i)
        rm = r_m[i]
        pl = tooth_placement(psi[i, k], orders, a_n, b_n, i, rm, g)
        f_tip, c_tip, vf, vc = gap_candidates(pl, g, rm)
        h_rg[i, k] = f_tip
        h_gr[i, k] = c_tip
        gap_c[i, k] = wp.min(vf, vc)

    # The evaluation is five kernels, so that no one kernel holds the live state of every phase
    # (one kernel of all ran at the register cap with 1.6 KB of spilled stack per thread), and so
    # that the deepest-overlap searches at the deep samples run on threads of their own:
    # evaluate_deep_kernel (one thread per (design, DEEP_STRIDE-th sample): the candidates there,
    # the overlapping samples listed), evaluate_overlap_kernel (one thread per listed sample: its
    # deepest-overlap search), evaluate_sweep_kernel (one thread per design), evaluate_refine_kernel
    # (one thread per (refinement task, design)), evaluate_finish_kernel (one thread per design).
    # A GPU warp runs as long as its slowest thread: on the 201 x 201 x 13 grid 22 % of the deep
    # samples overlap, and 54 % of the warps of neighbouring samples held one; listed, the searches
    # fill warps of their own (H100: deep stage 0.249 -> 0.204 s). Where the list puts a sample
    # changes no result: each writes its own cell. (The refinement tasks of overlapping designs,
    # listed the same way, ran slower: 0.471 -> 0.538 s; a warp of neighbouring designs' tasks of one
    # candidate rank holds searches of like cost, a list in atomic order does not.)

    @wp.kernel(module="unique", enable_backward=False, cuda_max_registers=EVAL_REGISTERS)
    def evaluate_deep_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                             orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                             b_n: wp.array2d(dtype=real), mirrored: wp.array(dtype=wp.int32),
                             n_psi: int, period: real, deep: wp.array3d(dtype=real),
                             counts: wp.array(dtype=wp.int32), listed: wp.array(dtype=wp.int32)):
        """The candidates of Clearance.deepen on the sweep's every DEEP_STRIDE-th sample, one thread
        per (design i, column j: sample DEEP_STRIDE · j; the columns of one design side by side):
        deep[i, j, 1–3] are h_RG, h_GR and the candidate gap there, which the sweep reads instead of
        computing them again, deep[i, j, 0] the candidate gap, which evaluate_overlap_kernel lowers
        to the deepest overlap where it is negative: such a sample's i · cols + j is appended to
        ``listed`` (counts[0] of them). Columns before the first sample of a half sweep
        (mirrored[i] ≠ 0) are not written (the sweep does not read them)."""
        i, j = wp.tid()
        s = DEEP_STRIDE * j
        first = wp.where(mirrored[i] != 0, n_psi // 2, 0)
        if s >= first:
            g = load_geometry(geo, i)
            rm = r_m[i]
            step = period / real(float(n_psi - 1))
            pl = tooth_placement(-HALF * period + real(float(s)) * step, orders, a_n, b_n, i, rm, g)
            f_tip, c_tip, vf, vc = gap_candidates(pl, g, rm)
            gc = wp.min(vf, vc)
            deep[i, j, 0] = gc
            deep[i, j, 1] = f_tip
            deep[i, j, 2] = c_tip
            deep[i, j, 3] = gc
            if gc < ZERO:
                slot = wp.atomic_add(counts, 0, 1)
                listed[slot] = i * deep.shape[1] + j

    @wp.kernel(module="unique", enable_backward=False, cuda_max_registers=EVAL_REGISTERS)
    def evaluate_overlap_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                                orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                                b_n: wp.array2d(dtype=real), n_psi: int, period: real,
                                counts: wp.array(dtype=wp.int32), listed: wp.array(dtype=wp.int32),
                                deep: wp.array3d(dtype=real)):
        """Clearance.deepen at the overlapping deep samples that evaluate_deep_kernel listed, one
        thread per entry t < counts[0] (launched over an upper bound of the count, the host not
        waiting for it): deep[i, j, 0] = the deepest overlap, searched from the candidate gap."""
        t = wp.tid()
        if t < counts[0]:
            e = listed[t]
            i = e // deep.shape[1]
            j = e - i * deep.shape[1]
            g = load_geometry(geo, i)
            rm = r_m[i]
            step = period / real(float(n_psi - 1))
            pl = tooth_placement(-HALF * period + real(float(DEEP_STRIDE * j)) * step, orders, a_n, b_n,
                                 i, rm, g)
            deep[i, j, 0] = deepest_overlap(pl, g, rm, deep[i, j, 3])

    @wp.kernel(module="unique", enable_backward=False, cuda_max_registers=EVAL_REGISTERS)
    def evaluate_sweep_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                              orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                              b_n: wp.array2d(dtype=real), mirrored: wp.array(dtype=wp.int32),
                              deep: wp.array3d(dtype=real), thresholds: wp.array(dtype=real), n_psi: int,
                              period: real, cand_k: wp.array2d(dtype=wp.int32),
                              cand_v: wp.array2d(dtype=real), gmin_out: wp.array(dtype=real),
                              engaged: wp.array2d(dtype=real)):
        """The sweep of reference._evaluate_chunk for design i: streamed over ψ, the three best local
        minima (sample index, value) of h_RG, h_GR and the swept gap (cand_k, cand_v columns 0–2,
        3–5, 6–8; index −1 where fewer; the gap's, where the bodies overlap, those of the deepened
        coarse sequence, reference.refine_gap), the smallest candidate gap (gmin_out) and the
        engaged-teeth measure. mirrored[i] ≠ 0: a mirror-symmetric cycle swept over its half ψ ≥ 0 only
        (reference.mirror_half: from sample n_psi // 2, mirrored neighbours beyond its ends, the
        measure twice the half's)."""
        # Warp caches a constant such as real(INF) in one variable and binds the first name given it
        # to that variable; a loop that then changes the name writes the cached constant (warp-lang
        # 1.19). Binding each constant first to a name that never changes keeps the others copies.
        inf_ = real(INF)
        zero_ = real(ZERO)
        i = wp.tid()
        g = load_geometry(geo, i)
        rm = r_m[i]
        start = -HALF * period
        step = period / real(float(n_psi - 1))
        n_thr = thresholds.shape[0]
        for t in range(n_thr):
            engaged[i, t] = ZERO
        # three best local minima (value, sample index) of each metric
        a0 = real(INF)
        a1 = real(INF)
        a2 = real(INF)
        ka0 = int(-1)
        ka1 = int(-1)
        ka2 = int(-1)
        b0 = real(INF)
        b1 = real(INF)
        b2 = real(INF)
        kb0 = int(-1)
        kb1 = int(-1)
        kb2 = int(-1)
        c0 = real(INF)
        c1 = real(INF)
        c2 = real(INF)
        kc0 = int(-1)
        kc1 = int(-1)
        kc2 = int(-1)
        gmin = real(INF)
        low_gs = real(INF)
        low_k = int(-1)
        last = n_psi - 1
        # one sample_values call site. The whole sweep: samples in the order last, 0, 1, …, last − 1,
        # then the stored last and first again. The half (mirror_half): the mirror image of the
        # first's left neighbour, first, …, last, then last again (its own mirror on the right).
        # Sample s is taken with its neighbours at q = s − first + 2.
        halved = mirrored[i] != 0
        first = wp.where(halved, n_psi // 2, 0)
        left = wp.where(halved, first + n_psi % 2, last)
        wt = wp.where(halved, TWO, ONE)           # weight of an interval of the sweep
        h = n_psi - first
        l_rg = real(INF)
        l_gr = real(INF)
        l_gc = real(INF)
        l_gs = real(INF)
        f_rg = real(INF)
        f_gr = real(INF)
        f_gc = real(INF)
        f_gs = real(INF)
        p_rg = real(INF)
        p_gr = real(INF)
        p_gs = real(INF)
        c_rg = real(INF)
        c_gr = real(INF)
        c_gc = real(INF)
        c_gs = real(INF)
        n_rg = real(INF)
        n_gr = real(INF)
        n_gc = real(INF)
        n_gs = real(INF)
        for q in range(h + 2):
            v_rg = l_rg
            v_gr = l_gr
            v_gc = l_gc
            v_gs = l_gs
            if q == h + 1:
                v_rg = f_rg
                v_gr = f_gr
                v_gc = f_gc
                v_gs = f_gs
                if halved:
                    v_rg = n_rg
                    v_gr = n_gr
                    v_gc = n_gc
                    v_gs = n_gs
            elif (q < h) or halved:
                si = first + q - 1
                if q == 0:
                    si = left
                v_rg, v_gr, v_gc, v_gs = sample_values(start + real(float(si)) * step, si, orders,
                                                       a_n, b_n, i, rm, g, deep)
                if q == 0:
                    l_rg = v_rg
                    l_gr = v_gr
                    l_gc = v_gc
                    l_gs = v_gs
                elif q == 1:
                    f_rg = v_rg
                    f_gr = v_gr
                    f_gc = v_gc
                    f_gs = v_gs
            p_rg = c_rg
            p_gr = c_gr
            p_gs = c_gs
            c_rg = n_rg
            c_gr = n_gr
            c_gc = n_gc
            c_gs = n_gs
            n_rg = v_rg
            n_gr = v_gr
            n_gc = v_gc
            n_gs = v_gs
            if q >= 2:
                s = first + q - 2
                # local minima with periodic (or mirrored) neighbours
                if (c_rg <= p_rg) and (c_rg <= n_rg):
                    a0, ka0, a1, ka1, a2, ka2 = insert3(c_rg, s, a0, ka0, a1, ka1, a2, ka2)
                if (c_gr <= p_gr) and (c_gr <= n_gr):
                    b0, kb0, b1, kb1, b2, kb2 = insert3(c_gr, s, b0, kb0, b1, kb1, b2, kb2)
                if (c_gs <= p_gs) and (c_gs <= n_gs):
                    c0, kc0, c1, kc1, c2, kc2 = insert3(c_gs, s, c0, kc0, c1, kc1, c2, kc2)
                if c_gs < low_gs:                   # the first lowest swept gap (np.argmin)
                    low_gs = c_gs
                    low_k = s
                gmin = wp.min(gmin, c_gc)
                # engaged-teeth measure on the interval [s, s + 1] (engaged_measure), twice on a half
                # sweep, and there for an even count the interval across ψ = 0 (ends mirrored)
                if halved and (s == first) and (n_psi % 2 == 0):
                    for t in range(n_thr):
                        if c_gc < thresholds[t]:
                            engaged[i, t] = engaged[i, t] + step
                if s < last:
                    for t in range(n_thr):
                        eps = thresholds[t]
                        below0 = c_gc < eps
                        below1 = n_gc < eps
                        tt = wp.clamp((eps - c_gc) / (n_gc - c_gc), ZERO, ONE)
                        frac = real(ZERO)
                        if below0 and below1:
                            frac = ONE
                        elif below0:
                            frac = tt
                        elif below1:
                            frac = ONE - tt
                        engaged[i, t] = engaged[i, t] + wt * frac * step
        scale = g.z_r / period
        for t in range(n_thr):
            engaged[i, t] = engaged[i, t] * scale
        # reference.refine_gap: where the bodies overlap, the gap's candidates are the local minima
        # of the deepened coarse sequence deep[i, j0 …] (periodic neighbours; on a half sweep each
        # end its own neighbour) and the first lowest swept sample if it is below all of them, when
        # the sweep holds a deep sample
        cols = (n_psi - 1) // DEEP_STRIDE + 1
        j0 = (first + DEEP_STRIDE - 1) // DEEP_STRIDE
        if (gmin < ZERO) and (j0 < cols):
            c0 = inf_
            c1 = inf_
            c2 = inf_
            kc0 = int(-1)
            kc1 = int(-1)
            kc2 = int(-1)
            low_deep = inf_
            for j in range(j0, cols):
                jl = j - 1
                jr = j + 1
                if halved:
                    jl = wp.max(jl, j0)
                    jr = wp.min(jr, cols - 1)
                else:
                    if jl < 0:
                        jl = cols - 1
                    if jr >= cols:
                        jr = 0
                v = deep[i, j, 0]
                low_deep = wp.min(low_deep, v)
                if (v <= deep[i, jl, 0]) and (v <= deep[i, jr, 0]):
                    c0, kc0, c1, kc1, c2, kc2 = insert3(v, DEEP_STRIDE * j, c0, kc0, c1, kc1, c2, kc2)
            # a sample between the deep ones below all of them (a short overlap): a candidate too
            if low_gs < low_deep:
                c0, kc0, c1, kc1, c2, kc2 = insert3(low_gs, low_k, c0, kc0, c1, kc1, c2, kc2)
        cand_k[i, 0] = ka0
        cand_k[i, 1] = ka1
        cand_k[i, 2] = ka2
        cand_k[i, 3] = kb0
        cand_k[i, 4] = kb1
        cand_k[i, 5] = kb2
        cand_k[i, 6] = kc0
        cand_k[i, 7] = kc1
        cand_k[i, 8] = kc2
        cand_v[i, 0] = a0
        cand_v[i, 1] = a1
        cand_v[i, 2] = a2
        cand_v[i, 3] = b0
        cand_v[i, 4] = b1
        cand_v[i, 5] = b2
        cand_v[i, 6] = c0
        cand_v[i, 7] = c1
        cand_v[i, 8] = c2
        gmin_out[i] = gmin

    @wp.kernel(module="unique", enable_backward=False, cuda_max_registers=EVAL_REGISTERS)
    def evaluate_refine_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                               orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                               b_n: wp.array2d(dtype=real), cand_k: wp.array2d(dtype=wp.int32),
                               cand_v: wp.array2d(dtype=real), gmin: wp.array(dtype=real), n_psi: int,
                               period: real, iters: int, candidates: int,
                               ref_x: wp.array2d(dtype=real), ref_f: wp.array2d(dtype=real)):
        """One candidate of refine_minimum per thread, launched over (3 · candidates, designs):
        task q is candidate q % candidates of metric q // candidates (designs vary fastest, so a
        GPU warp holds one metric); golden section around its sample (± one step, ± DEEP_STRIDE
        steps for the gap of a design whose bodies overlap); a refined value never replaces a lower
        sample; no candidate is (0, +inf). Writes column 3 · metric + candidate of ref_x, ref_f."""
        # Warp caches a constant such as real(INF) in one variable and binds the first name given it
        # to that variable; a loop that then changes the name writes the cached constant (warp-lang
        # 1.19). Binding each constant first to a name that never changes keeps the others copies.
        inf_ = real(INF)
        zero_ = real(ZERO)
        q, i = wp.tid()
        g = load_geometry(geo, i)
        rm = r_m[i]
        start = -HALF * period
        step = period / real(float(n_psi - 1))
        m = int(2)
        if q < candidates:
            m = 0
        elif q < 2 * candidates:
            m = 1
        col = 3 * m + (q - m * candidates)
        k = cand_k[i, col]
        sampled = cand_v[i, col]
        hw = step
        if (m == 2) and (gmin[i] < ZERO):
            hw = real(float(DEEP_STRIDE)) * step
        x = real(ZERO)
        fx = real(INF)
        if k >= 0:
            centre = start + real(float(k)) * step
            xr, fr = golden_section(m, centre - hw, centre + hw, iters, orders, a_n, b_n, i, rm, g)
            if fr <= sampled:
                x = xr
                fx = fr
            else:
                x = centre
                fx = sampled
        ref_x[i, col] = x
        ref_f[i, col] = fx

    @wp.kernel(module="unique", enable_backward=False, cuda_max_registers=EVAL_REGISTERS)
    def evaluate_finish_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                               orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                               b_n: wp.array2d(dtype=real), symmetric: wp.array(dtype=wp.int32),
                               ref_x: wp.array2d(dtype=real), ref_f: wp.array2d(dtype=real),
                               period: real, candidates: int, margin_rg: real, margin_gr: real,
                               margin_gap: real, minor: real, out: wp.array2d(dtype=real)):
        """The rest of reference._evaluate_chunk for design i: the best refined candidate of each
        metric (the first wins ties, as np.argmin), the gap at the corner minima's ψ (gap ≤ h_RG and
        ≤ h_GR everywhere), backlash, radial clearances, feasible. ``out`` columns: min_h_rg,
        psi_h_rg, min_h_gr, psi_h_gr, min_gap, psi_gap, backlash, radial_major_tip,
        radial_major_root, radial_minor_tip, feasible."""
        # Warp caches a constant such as real(INF) in one variable and binds the first name given it
        # to that variable; a loop that then changes the name writes the cached constant (warp-lang
        # 1.19). Binding each constant first to a name that never changes keeps the others copies.
        inf_ = real(INF)
        zero_ = real(ZERO)
        i = wp.tid()
        g = load_geometry(geo, i)
        rm = r_m[i]
        x0 = ref_x[i, 0]
        f0 = ref_f[i, 0]
        x1 = ref_x[i, 3]
        f1 = ref_f[i, 3]
        x2 = ref_x[i, 6]
        f2 = ref_f[i, 6]
        for cq in range(1, candidates):
            if ref_f[i, cq] < f0:
                f0 = ref_f[i, cq]
                x0 = ref_x[i, cq]
            if ref_f[i, 3 + cq] < f1:
                f1 = ref_f[i, 3 + cq]
                x1 = ref_x[i, 3 + cq]
            if ref_f[i, 6 + cq] < f2:
                f2 = ref_f[i, 6 + cq]
                x2 = ref_x[i, 6 + cq]
        for e in range(candidates - candidates + 2):     # a loop (not unrolled): one call site
            xe = wp.where(e == 0, x0, x1)
            fo = metric_at(2, xe, orders, a_n, b_n, i, rm, g)
            if fo < f2:
                f2 = fo
                x2 = xe
        sym = symmetric[i] != 0
        out[i, 0] = f0
        out[i, 1] = report_psi(x0, period, sym)
        out[i, 2] = f1
        out[i, 3] = report_psi(x1, period, sym)
        out[i, 4] = f2
        out[i, 5] = report_psi(x2, period, sym)
        pl0 = tooth_placement(ZERO, orders, a_n, b_n, i, rm, g)
        backlash = real(ZERO)
        for q in range(candidates - candidates + 2):       # a loop (not unrolled): one call site
            backlash = backlash + side_gap(pl0, g, rm, ONE - TWO * real(float(q)))
        out[i, 6] = backlash
        d_tip, th_tip = flex_to_circ(g.r_ar, ZERO, pl0, rm)
        d_root, th_root = flex_to_circ(g.r_fr, ZERO, pl0, rm)
        pl1 = tooth_placement(minor, orders, a_n, b_n, i, rm, g)
        d_minor, th_minor = flex_to_circ(g.r_ar, ZERO, pl1, rm)
        out[i, 7] = g.r_fg - d_tip
        out[i, 8] = g.r_ag - d_root
        out[i, 9] = g.r_ag - d_minor
        feas = (f0 > margin_rg) and (f1 > margin_gr) and (f2 > margin_gap)
        out[i, 10] = wp.where(feas, ONE, ZERO)

    @wp.func
    def sweep_minima_row(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                         orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                         b_n: wp.array2d(dtype=real), n_psi: int, period: real, with_gap: int,
                         out: wp.array2d(dtype=real), i: int):
        """The sweep alone, reduced (benchmarks): for design i, the sampled minima of h_RG, h_GR and
        (with_gap ≠ 0) the candidate gap over n_psi samples into out[i] (column 2 +inf without the
        gap); no refinement. Each kernel below passes with_gap as a literal, so that the compiler drops
        the other branch and sizes the kernel's registers for its own."""
        g = load_geometry(geo, i)
        rm = r_m[i]
        start = -HALF * period
        step = period / real(float(n_psi - 1))
        inf_ = real(INF)            # bound first: see the note on Warp's cached constants above
        m_rg = inf_
        m_gr = inf_
        m_gap = inf_
        for s in range(n_psi):
            pl = tooth_placement(start + real(float(s)) * step, orders, a_n, b_n, i, rm, g)
            if with_gap != 0:
                f_tip, c_tip, vf, vc = gap_candidates(pl, g, rm)
                m_rg = wp.min(m_rg, f_tip)
                m_gr = wp.min(m_gr, c_tip)
                m_gap = wp.min(m_gap, wp.min(vf, vc))
            else:
                m_rg = wp.min(m_rg, h_rg(pl, g, rm))
                m_gr = wp.min(m_gr, h_gr(pl, g, rm))
        out[i, 0] = m_rg
        out[i, 1] = m_gr
        out[i, 2] = m_gap

    @wp.kernel(module="unique", enable_backward=False)
    def sweep_min_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                         orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                         b_n: wp.array2d(dtype=real), n_psi: int, period: real,
                         out: wp.array2d(dtype=real)):
        """sweep_minima_row with the gap, one thread per design."""
        sweep_minima_row(geo, r_m, orders, a_n, b_n, n_psi, period, 1, out, wp.tid())

    # the tip corners alone in a kernel of their own: registers sized for them, not for the gap
    @wp.kernel(module="unique", enable_backward=False)
    def sweep_tips_kernel(geo: wp.array2d(dtype=real), r_m: wp.array(dtype=real),
                          orders: wp.array(dtype=wp.int32), a_n: wp.array2d(dtype=real),
                          b_n: wp.array2d(dtype=real), n_psi: int, period: real,
                          out: wp.array2d(dtype=real)):
        """sweep_minima_row without the gap (column 2 +inf), one thread per design."""
        sweep_minima_row(geo, r_m, orders, a_n, b_n, n_psi, period, 0, out, wp.tid())

    return types.SimpleNamespace(**{k: v for k, v in locals().items() if not k.startswith("_")})


# ---------------------------------------------------------------------- host side

def design_arrays(design: M.Design, dtype=np.float64):
    """Per-design inputs of the kernels in ``dtype``: geometry (n, 27), r_m (n,), orders (t,), a, b
    (n, t) (kernels.inputs.kernel_inputs)."""
    return kernel_inputs(design, dtype)


def sweep(design: M.Design, psi: np.ndarray, device: str = "cpu", precision: str = "float64"):
    """(h_RG, h_GR, gap_c) [mm], float64 arrays of shape (n, k), of ``design`` (a batch when fields are
    arrays of shape (n,), tooth counts included) at ψ of shape (k,) (shared) or (n, k), computed by the
    Warp kernel in ``precision`` ("float32" or "float64") on ``device``. Same values as
    ``reference.Clearance(design).sweep(psi)``. Validate the design first (kernels.model.validate)."""
    ns = build(precision)
    wp = _warp()
    npt = np.float64 if precision == "float64" else np.float32
    geo, rm, orders, a, b = design_arrays(design, npt)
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


def _upload(host, wp, real, npt, device):
    """The host arrays (geo, rm, orders, a, b) of design_arrays as the kernels' first five inputs."""
    geo, rm, orders, a, b = host
    arr = lambda x: wp.array(np.ascontiguousarray(x, dtype=npt), dtype=real, device=device)
    return [arr(geo), arr(rm), wp.array(orders, dtype=wp.int32, device=device), arr(a), arr(b)]


def _launch_inputs(design: M.Design, wp, real, npt, device):
    host = design_arrays(design, npt)
    return host[0].shape[0], _upload(host, wp, real, npt, device)


EVAL_NAMES = ("min_h_rg", "psi_h_rg", "min_h_gr", "psi_h_gr", "min_gap", "psi_gap", "backlash",
              "radial_major_tip", "radial_major_root", "radial_minor_tip")
PIPELINE_DESIGNS = 1 << 17     # designs per block of a pipelined evaluation on a GPU
PIPELINE_STREAMS = 2           # CUDA streams the blocks take turns on
_streams: dict = {}


def _pipeline_streams(wp, device: str, count: int):
    """``count`` CUDA streams of ``device``: its current stream, then streams made once per process."""
    extra = _streams.setdefault(device, [])
    while len(extra) < count - 1:
        extra.append(wp.Stream(device))
    return [wp.get_stream(device)] + extra[:count - 1]


def evaluate(design: M.Design, opts=None, device: str = "cpu", precision: str = "float64",
             stages: dict | None = None, block: int | None = None, streams: int | None = None) -> dict:
    """reference.evaluate computed by five kernels: ``evaluate_deep_kernel`` (one thread per (design,
    DEEP_STRIDE-th sample): the candidates there, the overlapping ones listed),
    ``evaluate_overlap_kernel`` (one thread per listed sample: Clearance.deepen, so that a GPU warp
    holds searches only), ``evaluate_sweep_kernel`` (one thread per design: the sweep, its candidates,
    engaged teeth), ``evaluate_refine_kernel`` (one thread per refinement task and design) and
    ``evaluate_finish_kernel`` (best candidates, backlash, radial clearances, feasible). Same keys,
    units (mm, rad) and shapes.

    On a GPU a batch larger than ``block`` designs (default PIPELINE_DESIGNS) is evaluated in blocks
    queued on ``streams`` CUDA streams in turn (default PIPELINE_STREAMS): the host builds a block's
    inputs while the GPU runs the blocks before, and one block's kernels fill the SMs that another's
    last threads leave idle. A design's result does not depend on its block. ``stages``: a dict to
    receive the seconds of each stage of a one-block evaluation (kernels.stages; the device is then
    synchronised between them)."""
    opts = opts or R.Options()
    n = M.batch_size(design)
    cuda = str(device).startswith("cuda")
    if block is None:
        block = PIPELINE_DESIGNS if (cuda and stages is None) else n
    block = max(1, int(block))
    if n <= block:
        return evaluate_collect(evaluate_launch(design, opts, device, precision, stages))
    wp = _warp()
    queues = _pipeline_streams(wp, device, PIPELINE_STREAMS if streams is None else max(1, int(streams))) \
        if cuda else [None]
    pending = []
    for q, part in enumerate(design_blocks(design, block)):
        stream = queues[q % len(queues)]
        if stream is None:
            pending.append((None, evaluate_launch(part, opts, device, precision)))
        else:
            with wp.ScopedStream(stream, sync_enter=False):
                pending.append((stream, evaluate_launch(part, opts, device, precision)))
    parts = []
    for stream, h in pending:
        if stream is None:
            parts.append(evaluate_collect(h))
        else:
            with wp.ScopedStream(stream, sync_enter=False):
                parts.append(evaluate_collect(h))
    return concat_results(parts)


def evaluate_launch(design: M.Design, opts, device: str, precision: str, stages: dict | None = None):
    """The inputs of one block built and uploaded and its five kernels queued (see :func:`evaluate`);
    returns the handle (out, eng, clock, keep) that :func:`evaluate_collect` reads back. ``keep``
    names every device array of the block (alive until it is read; benchmarks relaunch a kernel on
    them) and the launch parameters n_psi, period, iters."""
    ns = build(precision)
    wp = _warp()
    clock = StageClock(stages, lambda: wp.synchronize_device(device))
    npt = np.float64 if precision == "float64" else np.float32
    host = design_arrays(design, npt)
    n = host[0].shape[0]
    sym = M.symmetric_flags(design, n)
    clock("inputs")
    inputs = _upload(host, wp, ns.real, npt, device)
    period = M.cycle_period(design) if opts.period is None else float(opts.period)
    k = int(opts.psi_samples)
    step = period / (k - 1)
    iters = R.golden_iterations(step, opts.psi_tol)
    thr = np.asarray(opts.engaged_thresholds, dtype=npt)
    cand = int(opts.refine_candidates)
    if not 1 <= cand <= 3:                # the kernels keep the three best local minima of each metric
        raise ValueError(f"refine_candidates must be 1, 2 or 3 for the kernels (got {cand})")
    out = wp.zeros((n, 11), dtype=ns.real, device=device)
    eng = wp.zeros((n, thr.size), dtype=ns.real, device=device)
    if n:
        cand_k = wp.empty((n, 9), dtype=wp.int32, device=device)
        cand_v = wp.empty((n, 9), dtype=ns.real, device=device)
        gmin = wp.empty(n, dtype=ns.real, device=device)
        ref_x = wp.empty((n, 9), dtype=ns.real, device=device)
        ref_f = wp.empty((n, 9), dtype=ns.real, device=device)
        half = sym * np.int32(bool(opts.mirror))
        half_w = wp.array(half, dtype=wp.int32, device=device)
        cols = (k - 1) // R.DEEP_STRIDE + 1
        deep = wp.empty((n, cols, 4), dtype=ns.real, device=device)
        thr_w = wp.array(thr, dtype=ns.real, device=device)
        sym_w = wp.array(sym, dtype=wp.int32, device=device)
        counts = wp.zeros(1, dtype=wp.int32, device=device)    # overlapping deep samples listed
        active = deep_samples(half, k)
        listed = wp.empty(max(1, active), dtype=wp.int32, device=device)
        clock("upload")
        wp.launch(ns.evaluate_deep_kernel, dim=(n, cols), inputs=inputs + [half_w, k, ns.real(period)],
                  outputs=[deep, counts, listed], device=device)
        wp.launch(ns.evaluate_overlap_kernel, dim=active,
                  inputs=inputs + [k, ns.real(period), counts, listed], outputs=[deep], device=device)
        clock("deep")
        wp.launch(ns.evaluate_sweep_kernel, dim=n,
                  inputs=inputs + [half_w, deep, thr_w, k, ns.real(period)],
                  outputs=[cand_k, cand_v, gmin, eng], device=device)
        clock("sweep")
        wp.launch(ns.evaluate_refine_kernel, dim=(3 * cand, n),
                  inputs=inputs + [cand_k, cand_v, gmin, k, ns.real(period), iters, cand],
                  outputs=[ref_x, ref_f], device=device)
        clock("refine")
        wp.launch(ns.evaluate_finish_kernel, dim=n,
                  inputs=inputs + [sym_w, ref_x, ref_f, ns.real(period), cand, ns.real(opts.margin_h_rg),
                                   ns.real(opts.margin_h_gr), ns.real(opts.margin_gap),
                                   ns.real(math.pi / int(design.waves))],
                  outputs=[out], device=device)
        clock("finish")
        # every array lives until the results are read: Warp frees device memory on the null
        # stream, which is not ordered after kernels queued on another stream
        keep = dict(inputs=inputs, cand_k=cand_k, cand_v=cand_v, gmin=gmin, ref_x=ref_x, ref_f=ref_f,
                    half=half_w, deep=deep, thresholds=thr_w, symmetric=sym_w, counts=counts, listed=listed,
                    n_psi=k, period=period, iters=iters)
    else:
        keep = dict(inputs=inputs)
    return out, eng, clock, keep


def evaluate_collect(handle) -> dict:
    """The results of an :func:`evaluate_launch` (waits for its kernels, on the current stream)."""
    out, eng, clock, _ = handle
    o = out.numpy().astype(np.float64)
    res = {name: o[:, j] for j, name in enumerate(EVAL_NAMES)}
    res["engaged_teeth"] = eng.numpy().astype(np.float64)
    res["feasible"] = o[:, 10] > 0.5
    clock("read")
    return res


def sweep_minima(design: M.Design, n_psi: int, device: str = "cpu", precision: str = "float32",
                 with_gap: bool = True):
    """Sampled minima (n, 3) of h_RG, h_GR and the candidate gap over ``n_psi`` samples of one
    engagement, reduced in the kernel (``sweep_min_kernel``; ``sweep_tips_kernel`` without the gap,
    column 2 +inf); for benchmarks. Returns the Warp
    array's numpy copy after synchronising."""
    ns = build(precision)
    wp = _warp()
    npt = np.float64 if precision == "float64" else np.float32
    n, inputs = _launch_inputs(design, wp, ns.real, npt, device)
    out = wp.zeros((n, 3), dtype=ns.real, device=device)
    wp.launch(ns.sweep_min_kernel if with_gap else ns.sweep_tips_kernel, dim=n,
              inputs=inputs + [int(n_psi), ns.real(M.cycle_period(design))],
              outputs=[out], device=device)
    return out.numpy()


def sweep_minima_launcher(design: M.Design, n_psi: int, device: str = "cpu", precision: str = "float32",
                          with_gap: bool = True):
    """For benchmarks: the inputs of :func:`sweep_minima` prepared and on the device once; returns a
    function that launches ``sweep_min_kernel`` (or ``sweep_tips_kernel``) and waits for it (the kernel's own time)."""
    ns = build(precision)
    wp = _warp()
    npt = np.float64 if precision == "float64" else np.float32
    n, inputs = _launch_inputs(design, wp, ns.real, npt, device)
    out = wp.zeros((n, 3), dtype=ns.real, device=device)
    args = inputs + [int(n_psi), ns.real(M.cycle_period(design))]
    kernel = ns.sweep_min_kernel if with_gap else ns.sweep_tips_kernel

    def run():
        wp.launch(kernel, dim=n, inputs=args, outputs=[out], device=device)
        wp.synchronize_device(device)
    return run
