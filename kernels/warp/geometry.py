"""Warp device code, geometry: the structs ``Geometry`` (kernels.model.Geometry of one design) and
``Placement`` (reference.Placement), the polar-distance helpers of the reference (wrap_angle,
point_distance, involute_polar, roll_involute, flank_distance, arc_distance) and the signed distances
to either body, ``sd_circ`` (circular spline, its own frame) and ``sd_flex`` (flexspline tooth 0, its
gear frame). Lengths in mm, angles in rad; a signed distance is negative inside the material."""
# (no ``from __future__ import annotations``: Warp evaluates the annotations of the closures below)


def make(wp, real, ns):
    """Build this module's structs and functions for the scalar type ``real``; ``ns``: the scalar
    constants (kernels.warp.scalars). Returns the locals (kernels.warp.make adds them to ``ns``)."""
    FOUR, HALF, INF, ONE, PI, TWO, TWO_PI = ns.FOUR, ns.HALF, ns.INF, ns.ONE, ns.PI, ns.TWO, ns.TWO_PI
    ZERO = ns.ZERO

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

    return locals()
