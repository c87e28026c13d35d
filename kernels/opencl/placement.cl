/* kernels/opencl/placement.cl — the wave generator and the tooth frame: the Wave a kernel hands the
 * placement, w, v, w' of the wave, the rim's rotation, the placement of flexspline tooth 0 at ψ
 * (exact or first-order kinematics, MODEL.md §2.1 / §2.2; then turned and moved), and the transforms
 * between the flexspline gear frame and the circular spline frame (reference.wave_displacement …
 * flex_centre). Needs geometry.cl. */

/* ------------------------------------------------------------------------ kinematics */

#define PLACEMENT_VALUES 10  /* kernels.pipeline.PLACEMENT_VALUES: a placement table entry, Placement's fields */
#define KIN_VALUES 6      /* kernels.inputs.KIN_VALUES: per order r_cos, r_sin, t_cos, t_sin, n_cos, n_sin */

/* The wave generator of one design, built at the top of each kernel by load_wave from the kernel's
 * arguments (pointers may sit in a private struct, not in a kernel's struct argument) and passed by
 * pointer to everything that places the tooth. First-order kinematics (exact = 0): the nh terms
 * (order[h], wa[h], wb[h]) of w(ψ) [mm], wa, wb this design's row. Exact kinematics (exact = 1): the
 * series of order step·j, j < terms, of this design's wave generator: kin[KIN_VALUES·j + c] the c-th
 * of r_cos, r_sin [mm], t_cos, t_sin, n_cos, n_sin [rad] (kernels.inputs.kinematics_inputs, one row
 * per wave generator, the design's row wg[e]). Shared kinematics (issue 20; tabled ≠ 0): table points
 * at the design's motion in the launch's placement table (kernels.pipeline.motions), n_psi entries of
 * PLACEMENT_VALUES (the unshifted placement at each sample of the sweep, placement_table_kernel),
 * which sample_placement reads. */
typedef struct {
    int nh;
    __global const int *order;
    __global const real *wa;
    __global const real *wb;
    int exact, step, terms;
    __global const real *kin;
    int tabled;
    __global const real *table;
} Wave;

/* The Wave of design e from a kernel's arguments: order (nh,) shared, wa_all / wb_all (n, nh); exact,
 * step, terms, kin_all (u, terms·KIN_VALUES) and wg (n,) of kernels.inputs.kinematics_inputs (wg is
 * read only for exact kinematics); table_stride (n_psi · PLACEMENT_VALUES, 0 for no table), the
 * placement table (u, n_psi, PLACEMENT_VALUES) and motion (n,) (read only with a table). */
Wave load_wave(int e, int nh, __global const int *order, __global const real *wa_all,
               __global const real *wb_all, int exact, int step, int terms,
               __global const real *kin_all, __global const int *wg, int table_stride,
               __global const real *table, __global const int *motion)
{
    Wave wv;
    wv.nh = nh;
    wv.order = order;
    wv.wa = wa_all + (size_t)e * nh;
    wv.wb = wb_all + (size_t)e * nh;
    wv.exact = exact;
    wv.step = step;
    wv.terms = terms;
    wv.kin = kin_all + (exact ? (size_t)wg[e] * (size_t)(terms * KIN_VALUES) : (size_t)0);
    wv.tabled = table_stride != 0;
    wv.table = table + (table_stride != 0 ? (size_t)motion[e] * (size_t)table_stride : (size_t)0);
    return wv;
}

/* w(ψ), v(ψ) = −∫₀^ψ w dψ and w'(ψ) for w = Σ a_n cos nψ + b_n sin nψ; the nh terms are
 * (order[h], a[h], b[h]). */
void wave_displacement(real psi, int nh, __global const int *order, __global const real *a,
                       __global const real *b, real *w, real *v, real *dw)
{
    real w_ = (real)0.0, v_ = (real)0.0, dw_ = (real)0.0;
    for (int h = 0; h < nh; ++h) {
        real n = (real)order[h];
        real c = cos(n * psi), s = sin(n * psi);
        w_ = w_ + a[h] * c + b[h] * s;
        v_ = v_ - (a[h] * s + b[h] * ((real)1.0 - c)) / n;
        dw_ = dw_ + n * (b[h] * c - a[h] * s);
    }
    *w = w_; *v = v_; *dw = dw_;
}

/* μ(ψ) = −atan((w' − v) / r_m). */
real rim_rotation(real dw, real v, real r_m)
{
    return -atan((dw - v) / r_m);
}

/* reference.tooth_placement: tooth frame of tooth 0 at cycle position ψ (circular spline fixed),
 * first-order kinematics (MODEL.md §2.2) from the wave's nh terms. */
Placement tooth_placement(real psi, const Wave *wv, real r_m, real z_r, real z_g)
{
    real w, v, dw;
    wave_displacement(psi, wv->nh, wv->order, wv->wa, wv->wb, &w, &v, &dw);
    real phi = psi * (z_g - z_r) / z_g;
    real rad = r_m + w;
    real rho = sqrt(rad * rad + v * v);
    real tilt = atan2(v, rad);
    real th = phi + tilt;
    real mu = rim_rotation(dw, v, r_m);
    real psi_t = phi + mu;
    Placement pl;
    pl.ox = -rho * sin(th);
    pl.oy = rho * cos(th);
    pl.ct = cos(psi_t);
    pl.st = sin(psi_t);
    pl.psi_t = psi_t;
    pl.rho_off = w + v * v / (rho + rad);          /* ρ − r_m without cancellation */
    pl.th = th;
    pl.dl = mu - tilt;                             /* ψ_t − θ */
    pl.cd = cos(pl.dl);
    pl.sd = sin(pl.dl);
    return pl;
}

/* reference.exact_placement: tooth frame of tooth 0 at cycle position ψ under exact inextensible
 * kinematics (MODEL.md §2.1): ρ = r_m + R(ψ), θ = Φ + T(ψ), ψ_t = Φ + N(ψ). R, T, N are the wave's
 * series, evaluated as kernels.kinematics.placement_terms does (the same operations in the same
 * order): one cosine and sine of step·ψ, the multiples by the angle-addition recurrence, column 0
 * the constants. */
Placement exact_placement(real psi, const Wave *wv, real r_m, real z_r, real z_g)
{
    __global const real *kin = wv->kin;
    const real x = (real)wv->step * psi;
    const real c1 = cos(x), s1 = sin(x);
    real rho_off = kin[0], tilt = kin[2], mu = kin[4];     /* order 0: the constants */
    real ck = c1, sk = s1;
    for (int j = 1; j < wv->terms; ++j) {
        __global const real *q = kin + KIN_VALUES * j;
        rho_off = rho_off + q[0] * ck + q[1] * sk;
        tilt = tilt + q[2] * ck + q[3] * sk;
        mu = mu + q[4] * ck + q[5] * sk;
        const real cn = ck * c1 - sk * s1;
        sk = sk * c1 + ck * s1;
        ck = cn;
    }
    real phi = psi * (z_g - z_r) / z_g;
    real rho = r_m + rho_off;
    real th = phi + tilt;
    real psi_t = phi + mu;
    Placement pl;
    pl.ox = -rho * sin(th);
    pl.oy = rho * cos(th);
    pl.ct = cos(psi_t);
    pl.st = sin(psi_t);
    pl.psi_t = psi_t;
    pl.rho_off = rho_off;
    pl.th = th;
    pl.dl = mu - tilt;                             /* ψ_t − θ */
    pl.cd = cos(pl.dl);
    pl.sd = sin(pl.dl);
    return pl;
}

/* The placement turned by `turn` about the circular spline's centre, then moved by (sx, sy) in the
 * turned circular spline frame (reference.shift_placement). */
Placement shift_placement(const Placement *p0, real turn, real sx, real sy, real r_m)
{
    real th = p0->th + turn;
    real psi_t = p0->psi_t + turn;
    real c = cos(th), s = sin(th);
    real xt = c * sx + s * sy;                     /* the shift in the frame turned by θ */
    real yt = c * sy - s * sx;
    real rho = r_m + p0->rho_off;
    real yy = rho + yt;
    real rho2 = hypot(xt, yy);
    real dth = atan2(-xt, yy);
    Placement pl;
    pl.rho_off = p0->rho_off + (xt * xt + yt * (rho + yy)) / (rho2 + rho);
    pl.th = th + dth;
    pl.dl = p0->dl - dth;
    pl.ox = -rho2 * sin(pl.th);
    pl.oy = rho2 * cos(pl.th);
    pl.ct = cos(psi_t);
    pl.st = sin(psi_t);
    pl.psi_t = psi_t;
    pl.cd = cos(pl.dl);
    pl.sd = sin(pl.dl);
    return pl;
}

/* reference.Clearance._motion_placement: the placement before the engagement's shift, at ψ_centre + ψ
 * by exact_placement (or, for first-order kinematics, tooth_placement). */
Placement motion_placement(real psi, const Wave *wv, real r_m, const Geometry *g)
{
    return wv->exact ? exact_placement(psi + g->psi_c, wv, r_m, g->z_r, g->z_g)
                     : tooth_placement(psi + g->psi_c, wv, r_m, g->z_r, g->z_g);
}

/* reference.Clearance._shifted: turned and moved where the engagement is off its nominal place. */
Placement shifted(const Placement *p0, real r_m, const Geometry *g)
{
    if (g->turn != (real)0.0 || g->sx != (real)0.0 || g->sy != (real)0.0)
        return shift_placement(p0, g->turn, g->sx, g->sy, r_m);
    return *p0;
}

/* reference.Clearance.placement: the tooth frame at ψ_centre + ψ, turned and moved where the
 * engagement is off its nominal place. */
Placement placement(real psi, const Wave *wv, real r_m, const Geometry *g)
{
    const Placement pl = motion_placement(psi, wv, r_m, g);
    return shifted(&pl, r_m, g);
}

/* reference.Clearance.sample_placements at the sweep's sample s (ψ = −P/2 + s · P/(n_psi − 1), formed as
 * the kernels form it): from the placement table where the launch has one (the unshifted placement of
 * the design's motion, computed once per motion and sample by placement_table_kernel with
 * motion_placement: the same numbers), then the design's shift; else placement(). */
Placement sample_placement(int s, real psi, const Wave *wv, real r_m, const Geometry *g)
{
    if (!wv->tabled)
        return placement(psi, wv, r_m, g);
    __global const real *q = wv->table + (size_t)PLACEMENT_VALUES * s;
    Placement pl;
    pl.ox = q[0];
    pl.oy = q[1];
    pl.ct = q[2];
    pl.st = q[3];
    pl.psi_t = q[4];
    pl.rho_off = q[5];
    pl.th = q[6];
    pl.dl = q[7];
    pl.cd = q[8];
    pl.sd = q[9];
    return shifted(&pl, r_m, g);
}

/* Polar (r, ang) in the flexspline gear frame -> polar (*d, *theta) in the circular spline frame.
 * Same value as the reference's p_G = R(ψ_t) p_R + O, evaluated in the frame turned by θ (where O is
 * (0, ρ) and the tooth frame is turned by ψ_t − θ), and d = r_m + (d − r_m) formed from small terms
 * only, so that float32 keeps the position to one rounding of d. */
void flex_to_circ(real r, real ang, const Placement *pl, real r_m, real *d, real *theta)
{
    real s = sin((real)0.5 * ang);
    real xr = -r * sin(ang);
    real yr = (r - r_m) - (real)2.0 * r * s * s;     /* r cos(ang) − r_m without cancellation */
    real x = pl->cd * xr - pl->sd * yr;              /* in the frame turned by θ: (x, ρ + y) */
    real y = pl->sd * xr + pl->cd * yr;
    real rho = r_m + pl->rho_off;
    real yy = rho + y;
    real d0 = hypot(x, yy);
    /* d − ρ = (x² + y (2ρ + y)) / (d + ρ) */
    *d = r_m + (pl->rho_off + (x * x + y * (rho + yy)) / (d0 + rho));
    *theta = pl->th + atan2(-x, yy);
}

/* Polar (r, ang) in the circular spline frame -> polar (*d, *phi) in the flexspline gear frame
 * (the same value as the reference's R(−ψ_t)(p_G − O) + (0, r_m), formed without cancellation). */
void circ_to_flex(real r, real ang, const Placement *pl, real r_m, real *d, real *phi)
{
    real bt = ang - pl->th;                          /* angle from the tooth origin's direction */
    real s = sin((real)0.5 * bt);
    real dx = -r * sin(bt);                          /* p_G − O in the frame turned by θ */
    real dy = ((r - r_m) - pl->rho_off) - (real)2.0 * r * s * s;
    real xr = pl->cd * dx + pl->sd * dy;
    real yr = -pl->sd * dx + pl->cd * dy;            /* tooth frame; gear frame y = r_m + yr */
    real yy = r_m + yr;
    real d0 = hypot(xr, yy);
    *d = r_m + (xr * xr + yr * (r_m + yy)) / (d0 + r_m);
    *phi = atan2(-xr, yy);
}

/* Centre of the flexspline gear frame (virtual centre of tooth 0) in the circular spline frame:
 * O + r_m (sin ψ_t, −cos ψ_t), formed in the frame turned by θ (no cancellation). */
void flex_centre(const Placement *pl, real r_m, real *fx, real *fy)
{
    real h = sin((real)0.5 * pl->dl);
    real cx = r_m * pl->sd;                          /* turned frame: (r_m sin δ, ρ − r_m cos δ) */
    real cy = pl->rho_off + (real)2.0 * r_m * h * h;
    real c = cos(pl->th), sn = sin(pl->th);
    *fx = c * cx - sn * cy;
    *fy = sn * cx + c * cy;
}
