"""Warp device code, kinematics: the struct ``Wave`` (the wave generators of a launch), the wave
generator's radial displacement and rim rotation (first-order kinematics, MODEL.md §2.2), the tooth frame
of tooth 0 at cycle position ψ (``tooth_placement``: reference.tooth_placement, first-order;
``exact_placement``: reference.exact_placement, exact inextensible kinematics, MODEL.md §2.1, with the
series of kernels.kinematics.placement_terms; ``motion_placement``, ``shifted`` and ``placement``:
reference.Clearance's, which pick one of them and add the engagement's shift; ``sample_placement``: the
placement at a sample of the sweep, read from the launch's placement table where the designs share
motions, reference.Clearance.sample_placements), and the polar transforms between the flexspline gear frame
and the circular spline frame (flex_to_circ, circ_to_flex, flex_centre), written without cancellation as
in the reference. Lengths in mm, angles in rad."""
# (no ``from __future__ import annotations``: Warp evaluates the annotations of the closures below)


def make(wp, real, ns):
    """Build this module's functions for ``real``; ``ns``: the constants and kernels.warp.geometry.
    Returns the locals."""
    HALF, ONE, TWO, ZERO = ns.HALF, ns.ONE, ns.TWO, ns.ZERO
    Geometry, Placement = ns.Geometry, ns.Placement
    KIN_VALUES = 6      # kernels.inputs.KIN_VALUES: columns of ``kin`` per order of the series

    @wp.struct
    class Wave:
        """The wave generators of a launch (kernels.inputs): first-order kinematics reads the harmonics
        of kernels.inputs.kernel_inputs, ``orders`` (t,) and the amplitudes ``a_n``, ``b_n`` (n, t) [mm]
        of each design; exact kinematics (``exact`` ≠ 0) the series of kernels.inputs.kinematics_inputs,
        once per wave generator: orders step·j, j < ``terms``; row ``wg[i]`` of ``kin`` (u, terms · 6)
        holds design i's coefficients, column 6j + c the c-th of r_cos, r_sin [mm], t_cos, t_sin,
        n_cos, n_sin [rad] of order step·j. Shared kinematics (``tabled`` ≠ 0, issue 20): ``table``
        (u, n_psi, PLACEMENT_VALUES) holds the unshifted placement of each of the launch's u motions
        (kernels.pipeline.motions) at every sample of the sweep, written by placement_table_kernel,
        and ``motion[i]`` design i's row (sample_placement reads them)."""
        orders: wp.array(dtype=wp.int32)
        a_n: wp.array2d(dtype=real)
        b_n: wp.array2d(dtype=real)
        exact: int
        step: int
        terms: int
        kin: wp.array2d(dtype=real)
        wg: wp.array(dtype=wp.int32)
        tabled: int
        table: wp.array3d(dtype=real)
        motion: wp.array(dtype=wp.int32)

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
    def exact_placement(psi: real, wave: Wave, i: int, r_m: real, z_r: real, z_g: real):
        """reference.exact_placement: tooth frame of tooth 0 at cycle position ψ under exact
        inextensible kinematics, ρ = r_m + R(ψ), θ = Φ + T(ψ), ψ_t = Φ + N(ψ), the series of
        design i's wave generator evaluated as kernels.kinematics.placement_terms does (one cosine
        and sine of step·ψ, then the angle-addition recurrence; order 0 holds the constants)."""
        w = wave.wg[i]
        x = real(float(wave.step)) * psi
        c1 = wp.cos(x)
        s1 = wp.sin(x)
        r = wave.kin[w, 0]                        # R(ψ) = ρ − r_m
        t = wave.kin[w, 2]                        # T(ψ) = θ − Φ
        m = wave.kin[w, 4]                        # N(ψ) = ψ_t − Φ
        ck = c1
        sk = s1
        for j in range(1, wave.terms):
            col = KIN_VALUES * j
            r = r + wave.kin[w, col] * ck + wave.kin[w, col + 1] * sk
            t = t + wave.kin[w, col + 2] * ck + wave.kin[w, col + 3] * sk
            m = m + wave.kin[w, col + 4] * ck + wave.kin[w, col + 5] * sk
            cn = ck * c1 - sk * s1
            sk = sk * c1 + ck * s1
            ck = cn
        phi = psi * (z_g - z_r) / z_g
        rho = r_m + r
        th = phi + t
        psi_t = phi + m
        pl = Placement()
        pl.ox = -rho * wp.sin(th)
        pl.oy = rho * wp.cos(th)
        pl.ct = wp.cos(psi_t)
        pl.st = wp.sin(psi_t)
        pl.psi_t = psi_t
        pl.rho_off = r
        pl.th = th
        pl.dl = m - t                             # ψ_t − θ
        pl.cd = wp.cos(pl.dl)
        pl.sd = wp.sin(pl.dl)
        return pl

    @wp.func
    def motion_placement(psi: real, wave: Wave, i: int, r_m: real, g: Geometry):
        """reference.Clearance._motion_placement: the placement before the engagement's shift, at
        ψ_centre + ψ (exact_placement, or tooth_placement for first-order kinematics)."""
        pl = Placement()
        if wave.exact != 0:
            pl = exact_placement(psi + g.psi_c, wave, i, r_m, g.z_r, g.z_g)
        else:
            pl = tooth_placement(psi + g.psi_c, wave.orders, wave.a_n, wave.b_n, i, r_m, g.z_r, g.z_g)
        return pl

    @wp.func
    def shifted(p0: Placement, r_m: real, g: Geometry):
        """reference.Clearance._shifted: turned and moved where the engagement is off its place."""
        pl = p0
        if g.turn != ZERO or g.sx != ZERO or g.sy != ZERO:
            pl = shift_placement(p0, g.turn, g.sx, g.sy, r_m)
        return pl

    @wp.func
    def placement(psi: real, wave: Wave, i: int, r_m: real, g: Geometry):
        """reference.Clearance.placement: the tooth frame at ψ_centre + ψ (exact_placement, or
        tooth_placement for first-order kinematics), turned and moved where the engagement is off its
        nominal place."""
        return shifted(motion_placement(psi, wave, i, r_m, g), r_m, g)

    @wp.func
    def sample_placement(s: int, psi: real, wave: Wave, i: int, r_m: real, g: Geometry):
        """reference.Clearance.sample_placements at the sweep's sample s (ψ = −P/2 + s · P/(n_psi − 1),
        formed as the kernels form it): from the launch's placement table where it has one (the
        unshifted placement of design i's motion, computed once per motion and sample by
        placement_table_kernel with motion_placement: the same numbers), then the design's shift;
        else :func:`placement`."""
        pl = Placement()
        if wave.tabled != 0:
            m = wave.motion[i]
            pl.ox = wave.table[m, s, 0]
            pl.oy = wave.table[m, s, 1]
            pl.ct = wave.table[m, s, 2]
            pl.st = wave.table[m, s, 3]
            pl.psi_t = wave.table[m, s, 4]
            pl.rho_off = wave.table[m, s, 5]
            pl.th = wave.table[m, s, 6]
            pl.dl = wave.table[m, s, 7]
            pl.cd = wave.table[m, s, 8]
            pl.sd = wave.table[m, s, 9]
            pl = shifted(pl, r_m, g)
        else:
            pl = placement(psi, wave, i, r_m, g)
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

    return locals()
