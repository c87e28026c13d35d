/* OpenCL C twin of kernels/reference.py (MODEL.md §2, §3): the per-point functions, one for one and
 * under the same names, and one kernel `sweep` that gives (h_RG, h_GR, gap_c) of
 * reference.Clearance.sweep for every (design, ψ) pair of a block. Then, function for function as
 * kernels/warp_kernels.py translates it, the whole of reference.evaluate in five kernels
 * (`evaluate_deep_kernel`, `evaluate_overlap_kernel`, `evaluate_sweep_kernel`,
 * `evaluate_refine_kernel`, `evaluate_finish_kernel`), and
 * `sweep_min_kernel` / `sweep_tips_kernel` (sampled minima only, for benchmarks).
 *
 * Build with -DSWG_DOUBLE for float64 (needs cl_khr_fp64); without it everything is float32.
 * Lengths in mm, angles in rad. Angles are counter-clockwise from +y: polar (r, θ) is
 * (x, y) = (−r sin θ, r cos θ).
 *
 * Differences in form from reference.py (never in value):
 *  - NumPy broadcasting over candidate points becomes explicit loops / fixed-size private arrays;
 *    functions returning tuples write through pointers.
 *  - np.round (halves to even) is rint() here (OpenCL's round() sends halves away from zero).
 *  - names that are OpenCL built-ins or types are avoided: `half` -> `ang`, `length` -> `len_`,
 *    `sign`/`step` are not used as identifiers.
 *  - flank_distance's roll length uses (d − r_b)(d + r_b) instead of d² − r_b² (same value; it does
 *    not cancel in float32). It only decides whether the normal's foot lies on the flank.
 *
 * Host layout (kernels/opencl_kernels.py): per design one row of GEO_STRIDE reals, the 27 fields of
 * kernels.model.Geometry in their order, then the neutral radius r_m. The wave generator is nh terms
 * (order[h], a[e·nh + h], b[e·nh + h]): the cosine cam a_{n_w} = w0 first, then the design's
 * harmonics (kernels.model.wave_harmonics). The geometry is computed on the host in float64.
 */
#ifdef SWG_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real;
#else
typedef float real;
#endif

#define SWG_PI ((real)3.14159265358979323846)
#define SWG_TWO_PI ((real)6.28318530717958647692)
#define SWG_INF ((real)INFINITY)

#define GEO_FIELDS 27
#define GEO_STRIDE 28          /* Geometry fields, then r_m */
#define N_FLEX_CANDIDATES 20
#define N_CIRC_CANDIDATES 28

typedef struct {
    real z_r, z_g;
    real r_r, r_br, r_ar, r_fr, beta_br, r_lo, tau_ar, tau_lo, l_ar, l_lo, hp_r;
    real r_g, r_bg, r_ag, r_fg, beta_bg, tau_ag, tau_fg, l_ag, l_fg, pitch_g;
    real psi_c, turn, sx, sy;  /* where the engagement sits (kernels/teeth.py); zero: tooth 0, space 0 */
} Geometry;

/* ox, oy, ct, st, psi_t as reference.Placement; the rest are the same placement split so that
 * float32 does not cancel: rho_off = ρ − r_m, th = θ, dl = ψ_t − θ (small), cd / sd its cos / sin. */
typedef struct {
    real ox, oy, ct, st, psi_t;
    real rho_off, th, dl, cd, sd;
} Placement;

Geometry load_geometry(__global const real *row)
{
    Geometry g;
    g.z_r = row[0];  g.z_g = row[1];
    g.r_r = row[2];  g.r_br = row[3];  g.r_ar = row[4];  g.r_fr = row[5];  g.beta_br = row[6];
    g.r_lo = row[7]; g.tau_ar = row[8]; g.tau_lo = row[9]; g.l_ar = row[10]; g.l_lo = row[11];
    g.hp_r = row[12];
    g.r_g = row[13]; g.r_bg = row[14]; g.r_ag = row[15]; g.r_fg = row[16]; g.beta_bg = row[17];
    g.tau_ag = row[18]; g.tau_fg = row[19]; g.l_ag = row[20]; g.l_fg = row[21]; g.pitch_g = row[22];
    g.psi_c = row[23]; g.turn = row[24]; g.sx = row[25]; g.sy = row[26];
    return g;
}

/* ------------------------------------------------------------------------ small geometry helpers */

/* Angle reduced to [−π, π]. */
real wrap_angle(real a)
{
    return a - SWG_TWO_PI * rint(a / SWG_TWO_PI);
}

/* Distance between polar points (d, a) and (r, t) about the same centre, without cancellation
 * when d ≈ r: √((d − r)² + 4 d r sin²((a − t)/2)). */
real point_distance(real d, real a, real r, real t)
{
    real s = sin((real)0.5 * (a - t));
    real dr = d - r;
    return sqrt(dr * dr + (real)4.0 * d * r * s * s);
}

/* model.inv_arccos: inv(arccos u) = √(1 − u²)/u − arccos u, for 0 < u ≤ 1. */
real inv_arccos(real u)
{
    return sqrt(fmax((real)1.0 - u * u, (real)0.0)) / u - acos(fmin(u, (real)1.0));
}

/* Polar (r, half angle) of the involute point of roll angle `roll` whose base point is at half
 * angle β_b: r = r_b √(1 + roll²), angle = β_b − (roll − atan roll). */
void involute_polar(real roll, real r_b, real beta_b, real *r, real *ang)
{
    *r = r_b * sqrt((real)1.0 + roll * roll);
    *ang = beta_b - (roll - atan(roll));
}

/* inv(arccos(r_b/d)) = t − atan t with t = tan α = √((d − r_b)(d + r_b)) / r_b: the same value as
 * inv_arccos(r_b / d) for d ≥ r_b, without its cancellation. With u = tan(α/2) = t / (1 + √(1 + t²)):
 * t − atan t = t³ / (1 + √(1 + t²))² + 2 (u − atan u), and u ≤ tan 22.5° for α ≤ 45°, where the
 * series u³/3 − u⁵/5 + … converges (terms to u²⁹; the first left out is below 1e-13 of the sum at
 * α = 47°, the largest the input rules allow at a tip). Zero for d ≤ r_b. */
real roll_involute(real d, real r_b)
{
    real t = sqrt(fmax((d - r_b) * (d + r_b), (real)0.0)) / r_b;
    real q = (real)1.0 + sqrt((real)1.0 + t * t);
    real u = t / q, u2 = u * u;
    real ser = (real)(1.0 / 29.0);
    ser = (real)(1.0 / 27.0) - u2 * ser;
    ser = (real)(1.0 / 25.0) - u2 * ser;
    ser = (real)(1.0 / 23.0) - u2 * ser;
    ser = (real)(1.0 / 21.0) - u2 * ser;
    ser = (real)(1.0 / 19.0) - u2 * ser;
    ser = (real)(1.0 / 17.0) - u2 * ser;
    ser = (real)(1.0 / 15.0) - u2 * ser;
    ser = (real)(1.0 / 13.0) - u2 * ser;
    ser = (real)(1.0 / 11.0) - u2 * ser;
    ser = (real)(1.0 / 9.0) - u2 * ser;
    ser = (real)(1.0 / 7.0) - u2 * ser;
    ser = (real)(1.0 / 5.0) - u2 * ser;
    ser = (real)(1.0 / 3.0) - u2 * ser;              /* (u − atan u) / u³ */
    return t * t * t / (q * q) + (real)2.0 * u * u2 * ser;
}

/* Distance from the polar point (d, a ≥ 0) to an involute flank |θ| = τ(r) with roll lengths in
 * [l_lo, l_hi] along the flank's normal: r_b |a − τ(d)|, or +inf where the normal's foot falls off
 * the flank. *delta = a − τ(d) (> 0 outside the external-tooth shape). τ(d) = β_b − inv_arccos(u),
 * u = min(r_b/d, 1), evaluated as β_b − roll_involute(d, r_b) (same value, no cancellation). */
real flank_distance(real d, real a, real r_b, real beta_b, real l_lo, real l_hi, real *delta)
{
    real dl = a - (beta_b - roll_involute(d, r_b));
    real l_d = sqrt(fmax((d - r_b) * (d + r_b), (real)0.0));
    real l_foot = l_d - r_b * dl;
    int ok = (d > r_b) && (l_foot >= l_lo) && (l_foot <= l_hi);
    *delta = dl;
    return ok ? r_b * fabs(dl) : SWG_INF;
}

/* Distance from (d, a) to the arc of radius r over half angles [a_lo, a_hi] when a lies in that
 * range (|d − r|), else +inf. */
real arc_distance(real d, real a, real r, real a_lo, real a_hi)
{
    return (a >= a_lo && a <= a_hi) ? fabs(d - r) : SWG_INF;
}

/* ------------------------------------------------------------------------ signed distances */

/* Signed distance from (d, θ) in the circular spline frame to the circular spline's material. */
real sd_circ(real d, real theta, const Geometry *g)
{
    real p = g->pitch_g;
    real a = fabs(theta - p * rint(theta / p));
    real delta;
    real dist = flank_distance(d, a, g->r_bg, g->beta_bg, g->l_ag, g->l_fg, &delta);
    dist = fmin(dist, point_distance(d, a, g->r_ag, g->tau_ag));       /* tip corner */
    dist = fmin(dist, point_distance(d, a, g->r_fg, g->tau_fg));       /* root corner */
    dist = fmin(dist, arc_distance(d, a, g->r_fg, (real)0.0, g->tau_fg));  /* root arc */
    dist = fmin(dist, arc_distance(d, a, g->r_ag, g->tau_ag, SWG_INF));    /* tip land */
    int inside = (d >= g->r_fg) || ((d >= g->r_ag) && (delta >= (real)0.0));
    return inside ? -dist : dist;
}

/* Signed distance from (d, φ) in the flexspline gear frame to flexspline tooth 0 on its rim. */
real sd_flex(real d, real phi, const Geometry *g)
{
    real a = fabs(phi);
    real delta;
    real dist = flank_distance(d, a, g->r_br, g->beta_br, g->l_lo, g->l_ar, &delta);
    dist = fmin(dist, point_distance(d, a, g->r_ar, g->tau_ar));       /* tip corner */
    dist = fmin(dist, point_distance(d, a, g->r_lo, g->tau_lo));       /* foot of the involute */
    dist = fmin(dist, arc_distance(d, a, g->r_ar, (real)0.0, g->tau_ar));  /* tip land */
    /* radial line at angle β_bR from r_fR up to r_bR (only where r_bR > r_fR) */
    if (g->r_br > g->r_fr) {        /* (its cosine and sine only where there is a line) */
        real along = d * cos(a - g->beta_br);
        real across = fabs(d * sin(a - g->beta_br));
        dist = fmin(dist, (along >= g->r_fr && along <= g->r_br) ? across : SWG_INF);
    }
    dist = fmin(dist, point_distance(d, a, g->r_fr, g->tau_lo));       /* root corner */
    dist = fmin(dist, arc_distance(d, a, g->r_fr, g->tau_lo, SWG_PI)); /* root circle (the rim) */
    int inside = (d < g->r_fr)
        || ((d <= g->r_ar) && ((d > g->r_br) ? (delta <= (real)0.0) : (a <= g->beta_br)));
    return inside ? -dist : dist;
}

/* ------------------------------------------------------------------------ kinematics */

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

/* Tooth frame of tooth 0 at cycle position ψ (circular spline fixed). */
Placement nominal_placement(real psi, int nh, __global const int *order, __global const real *a,
                            __global const real *b, real r_m, real z_r, real z_g)
{
    real w, v, dw;
    wave_displacement(psi, nh, order, a, b, &w, &v, &dw);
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

/* reference.Clearance.placement: the tooth frame at ψ_centre + ψ, turned and moved where the
 * engagement is off its nominal place. */
Placement tooth_placement(real psi, int nh, __global const int *order, __global const real *a,
                          __global const real *b, real r_m, const Geometry *g)
{
    Placement pl = nominal_placement(psi + g->psi_c, nh, order, a, b, r_m, g->z_r, g->z_g);
    if (g->turn != (real)0.0 || g->sx != (real)0.0 || g->sy != (real)0.0)
        pl = shift_placement(&pl, g->turn, g->sx, g->sy, r_m);
    return pl;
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

/* ------------------------------------------------------------------------ candidate points */

/* The two external common tangents of the base circles: angles of their normals in the circular
 * spline frame (ang[0] = base + γ, ang[1] = base − γ); returns whether they exist. */
int common_tangents(const Placement *pl, const Geometry *g, real r_m, real ang[2])
{
    real fx, fy;
    flex_centre(pl, r_m, &fx, &fy);
    real dist = hypot(fx, fy);
    real k = g->r_bg - g->r_br;
    int ok = dist > k;
    real cos_g = ok ? k / dist : (real)1.0;
    real gam = acos(fmin(cos_g, (real)1.0));
    real base = atan2(-fx, fy);                      /* polar angle of O_F */
    ang[0] = base + gam;
    ang[1] = base - gam;
    return ok;
}

/* Points of the involute flanks whose normal touches the base circle at polar angle theta_t[t]
 * (t = 0, 1). has_pitch = 0: both flanks of the tooth on the axis (flexspline), j = 0, 4 outputs;
 * otherwise the flanks of spaces j = −1, 0, +1 (circular spline), 12 outputs. Output index =
 * (side · nj + space) · 2 + t: left flanks then right flanks, as the reference stacks them. */
void flank_points_on_lines(const real theta_t[2], real r_b, real beta_b, real l_lo, real l_hi,
                           int has_pitch, real pitch, real r[12], real ang[12], int ok[12], real j[12])
{
    int nj = has_pitch ? 3 : 1;
    for (int side = 0; side < 2; ++side) {
        real sgn = side == 0 ? (real)1.0 : (real)-1.0;
        for (int sp = 0; sp < nj; ++sp) {
            real jj = has_pitch ? (real)(sp - 1) : (real)0.0;
            real offset = has_pitch ? jj * pitch : (real)0.0;
            for (int t = 0; t < 2; ++t) {
                int q = (side * nj + sp) * 2 + t;
                /* left flank of space j: roll = β_b + j p − θ_T;  right flank: roll = β_b − j p + θ_T */
                real roll = wrap_angle(beta_b + sgn * (offset - theta_t[t]));
                real len_ = r_b * roll;
                ok[q] = (len_ >= l_lo) && (len_ <= l_hi);
                real rr, hf;
                involute_polar(ok[q] ? roll : l_lo / r_b, r_b, beta_b, &rr, &hf);
                r[q] = rr;
                ang[q] = offset + sgn * hf;
                j[q] = jj;
            }
        }
    }
}

/* Polar angle (circular spline frame) of the direction from the circular spline centre to the
 * flexspline centre; returns whether it is defined. */
int line_of_centres(const Placement *pl, real r_m, real *theta)
{
    real fx, fy;
    flex_centre(pl, r_m, &fx, &fy);
    *theta = atan2(-fx, fy);
    return hypot(fx, fy) > (real)1e-12;
}

/* sd_circ of a flexspline point given polar in its gear frame (Clearance._flex_points_sd). */
real flex_point_sd(const Placement *pl, real r, real a, real r_m, const Geometry *g)
{
    real d, th;
    flex_to_circ(r, a, pl, r_m, &d, &th);
    return sd_circ(d, th, g);
}

/* sd_flex of a circular spline point given polar in its frame (Clearance._circ_points_sd). */
real circ_point_sd(const Placement *pl, real r, real a, real r_m, const Geometry *g)
{
    real d, ph;
    circ_to_flex(r, a, pl, r_m, &d, &ph);
    return sd_flex(d, ph, g);
}

/* Clearance.gap_candidates: signed distances at every candidate point of both outlines, +inf
 * where a candidate is invalid, in the reference's order.
 * vf[20]: 0-7 outline corners (0, 1 the tip corners), 8-11 flank points on the common tangents,
 *         12-13 tip land on the line of centres (both directions), 14-15 root arc on it,
 *         16-17 radial line +β_bR (two tangents to the circular base circle), 18-19 radial line −β_bR.
 * vc[28]: 0-11 outline corners (even: the six tip corners), 12-23 flank points on the tangents
 *         (spaces −1, 0, +1), 24-25 root arcs on the line of centres, 26-27 tip lands on it. */
void gap_candidates(const Placement *pl, const Geometry *g, real r_m,
                    real vf[N_FLEX_CANDIDATES], real vc[N_CIRC_CANDIDATES])
{
    int q;
    /* flexspline outline corners (flex_outline_corners) */
    const real cr_[8] = {g->r_ar, g->r_ar, g->r_lo, g->r_lo, g->r_fr, g->r_fr, g->r_fr, g->r_fr};
    const real ca_[8] = {g->tau_ar, -g->tau_ar, g->tau_lo, -g->tau_lo, g->tau_lo, -g->tau_lo,
                         g->hp_r, -g->hp_r};
    for (q = 0; q < 8; ++q)
        vf[q] = flex_point_sd(pl, cr_[q], ca_[q], r_m, g);
    /* circular spline outline corners (circ_outline_corners): j, then side, then (tip, root) */
    q = 0;
    for (int jj = -1; jj <= 1; ++jj)
        for (int side = 0; side < 2; ++side) {
            real sgn = side == 0 ? (real)1.0 : (real)-1.0;
            vc[q++] = circ_point_sd(pl, g->r_ag, (real)jj * g->pitch_g + sgn * g->tau_ag, r_m, g);
            vc[q++] = circ_point_sd(pl, g->r_fg, (real)jj * g->pitch_g + sgn * g->tau_fg, r_m, g);
        }

    /* flank against flank: common tangents of the base circles */
    real nang[2];
    int nok = common_tangents(pl, g, r_m, nang);
    real r4[12], a4[12], j4[12];
    int ok4[12];
    real th_f[2] = {nang[0] - pl->psi_t, nang[1] - pl->psi_t};
    flank_points_on_lines(th_f, g->r_br, g->beta_br, g->l_lo, g->l_ar, 0, (real)0.0, r4, a4, ok4, j4);
    for (q = 0; q < 4; ++q)
        vf[8 + q] = (ok4[q] && nok) ? flex_point_sd(pl, r4[q], a4[q], r_m, g) : SWG_INF;
    flank_points_on_lines(nang, g->r_bg, g->beta_bg, g->l_ag, g->l_fg, 1, g->pitch_g, r4, a4, ok4, j4);
    for (q = 0; q < 12; ++q)
        vc[12 + q] = (ok4[q] && nok) ? circ_point_sd(pl, r4[q], a4[q], r_m, g) : SWG_INF;

    /* arc against arc: the line of centres, both directions */
    real th_u;
    int uok = line_of_centres(pl, r_m, &th_u);
    real th_dir[2] = {th_u, wrap_angle(th_u + SWG_PI)};  /* circular spline frame */
    real p = g->pitch_g;
    for (int t = 0; t < 2; ++t) {
        real ph_dir = wrap_angle(th_dir[t] - pl->psi_t);    /* flexspline frame */
        real aph = fabs(ph_dir);
        vf[12 + t] = (aph <= g->tau_ar && uok) ? flex_point_sd(pl, g->r_ar, ph_dir, r_m, g) : SWG_INF;
        vf[14 + t] = (aph >= g->tau_lo && aph <= g->hp_r && uok)
                     ? flex_point_sd(pl, g->r_fr, ph_dir, r_m, g) : SWG_INF;
        real jj = rint(th_dir[t] / p);
        real red = fabs(th_dir[t] - jj * p);
        int near_ = (fabs(jj) <= (real)1.0) && uok;
        vc[24 + t] = (near_ && red <= g->tau_fg) ? circ_point_sd(pl, g->r_fg, th_dir[t], r_m, g) : SWG_INF;
        vc[26 + t] = (near_ && red >= g->tau_ag) ? circ_point_sd(pl, g->r_ag, th_dir[t], r_m, g) : SWG_INF;
    }

    /* radial line below the flexspline base circle against a circular spline flank */
    real fx, fy;
    flex_centre(pl, r_m, &fx, &fy);
    for (int side = 0; side < 2; ++side) {
        real sgn = side == 0 ? (real)1.0 : (real)-1.0;
        real ang = sgn * g->beta_br + pl->psi_t;
        real proj = -fx * sin(ang) + fy * cos(ang);
        real s_len[2] = {g->r_bg - proj, -g->r_bg - proj};
        for (int t = 0; t < 2; ++t) {
            int ok = (g->r_br > g->r_fr) && (s_len[t] >= g->r_fr) && (s_len[t] <= g->r_br);
            vf[16 + 2 * side + t] = ok ? flex_point_sd(pl, s_len[t], sgn * g->beta_br, r_m, g) : SWG_INF;
        }
    }
}

/* ------------------------------------------------------------------------ clearances at one ψ
 *
 * From here on the per-design evaluation of reference.evaluate (_evaluate_chunk), as
 * kernels/warp_kernels.py has it: the functions below carry the same names as the Warp ones. The
 * wave generator of one design is passed as (nh, order, wa, wb) with wa, wb already offset to the
 * design's row. DEEP_STRIDE, DEEP_ITERATIONS and PRUNE_MARGIN are reference's, given by
 * the host as -D defines (the defaults below are the reference's values). */

#ifndef DEEP_STRIDE
#define DEEP_STRIDE 6
#endif
#ifndef DEEP_ITERATIONS
#define DEEP_ITERATIONS 28
#endif
#ifndef PRUNE_MARGIN
#define PRUNE_MARGIN 1e-4
#endif
#define SWG_GOLDEN ((real)0.61803398874989484820)   /* (√5 − 1) / 2 */
#define SWG_PRUNE_MARGIN ((real)PRUNE_MARGIN)
#define N_PIECES 20

/* Clearance.h_rg: the flexspline tip corners to the circular spline. */
real h_rg(const Placement *pl, const Geometry *g, real r_m)
{
    return fmin(flex_point_sd(pl, g->r_ar, g->tau_ar, r_m, g),
                flex_point_sd(pl, g->r_ar, -g->tau_ar, r_m, g));
}

/* Clearance.h_gr: the circular spline tip corners of spaces −1, 0, +1 to tooth 0. */
real h_gr(const Placement *pl, const Geometry *g, real r_m)
{
    real v = SWG_INF;
    for (int jj = -1; jj <= 1; ++jj) {
        real off = (real)jj * g->pitch_g;
        v = fmin(v, circ_point_sd(pl, g->r_ag, off + g->tau_ag, r_m, g));
        v = fmin(v, circ_point_sd(pl, g->r_ag, off - g->tau_ag, r_m, g));
    }
    return v;
}

/* Clearance.outline_pieces: parameter range [*lo, *hi] of outline piece p (0–6 flexspline: flanks,
 * tip land, root arcs, radial lines; 7–19 circular spline: flanks of spaces −1, 0, +1, root arcs,
 * tip lands out to ± 1.5 pitches). */
void piece_range(int p, const Geometry *g, real *lo, real *hi)
{
    real pe = g->pitch_g;
    if (p < 2) {
        *lo = g->l_lo / g->r_br;  *hi = g->l_ar / g->r_br;
    } else if (p == 2) {
        *lo = -g->tau_ar;  *hi = g->tau_ar;
    } else if (p == 3) {
        *lo = g->tau_lo;  *hi = g->hp_r;
    } else if (p == 4) {
        *lo = -g->hp_r;  *hi = -g->tau_lo;
    } else if (p < 7) {
        *lo = g->r_fr;  *hi = fmax(g->r_br, g->r_fr);
    } else if (p < 13) {
        *lo = g->l_ag / g->r_bg;  *hi = g->l_fg / g->r_bg;
    } else if (p < 16) {
        real j = (real)(p - 14);
        *lo = j * pe - g->tau_fg;  *hi = j * pe + g->tau_fg;
    } else if (p == 16) {
        *lo = (real)-1.5 * pe;  *hi = -pe - g->tau_ag;
    } else if (p == 17) {
        *lo = -pe + g->tau_ag;  *hi = -g->tau_ag;
    } else if (p == 18) {
        *lo = g->tau_ag;  *hi = pe - g->tau_ag;
    } else {
        *lo = pe + g->tau_ag;  *hi = (real)1.5 * pe;
    }
}

/* Polar point (*r, *a) of piece p at parameter t (the `point` closures of deepest_overlap). */
void piece_point(int p, real t, const Geometry *g, real *r, real *a)
{
    real rr, hf;
    if (p < 2) {
        involute_polar(t, g->r_br, g->beta_br, &rr, &hf);
        *r = rr;
        *a = p == 0 ? hf : -hf;
    } else if (p == 2) {
        *r = g->r_ar;  *a = t;
    } else if (p < 5) {
        *r = g->r_fr;  *a = t;
    } else if (p < 7) {
        *r = t;  *a = p == 5 ? g->beta_br : -g->beta_br;
    } else if (p < 13) {
        int q = p - 7;
        real j = (real)(q / 2 - 1);
        involute_polar(t, g->r_bg, g->beta_bg, &rr, &hf);
        *r = rr;
        *a = j * g->pitch_g + (q % 2 == 0 ? hf : -hf);
    } else if (p < 16) {
        *r = g->r_fg;  *a = t;
    } else {
        *r = g->r_ag;  *a = t;
    }
}

/* Signed distance of the point of piece p at t to the other body. */
real piece_sd(int p, real t, const Placement *pl, const Geometry *g, real r_m)
{
    real r, a;
    piece_point(p, t, g, &r, &a);
    return p < 7 ? flex_point_sd(pl, r, a, r_m, g) : circ_point_sd(pl, r, a, r_m, g);
}

/* Clearance.piece_metric: (*scale, *slope) of piece p; the arc length between parameters x < y is
 * (y − x)(scale + slope (x + y)). */
void piece_metric(int p, const Geometry *g, real *scale, real *slope)
{
    *scale = (real)0.0;
    *slope = (real)0.0;
    if (p < 2)
        *slope = (real)0.5 * g->r_br;
    else if (p == 2)
        *scale = g->r_ar;
    else if (p < 5)
        *scale = g->r_fr;
    else if (p < 7)
        *scale = (real)1.0;
    else if (p < 13)
        *slope = (real)0.5 * g->r_bg;
    else if (p < 16)
        *scale = g->r_fg;
    else
        *scale = g->r_ag;
}

/* reference.lipschitz_bound: no point of the piece between x and y is below this. */
real lipschitz_bound(real x, real y, real f_x, real f_y, real scale, real slope)
{
    return (real)0.5 * (f_x + f_y - (y - x) * (scale + slope * (x + y)));
}

/* Clearance.deepest_overlap: min(best, each outline piece's minimum), each piece searched by golden
 * section (DEEP_ITERATIONS steps over its whole length) and at its ends; a piece or a search whose
 * Lipschitz bound is not below best + PRUNE_MARGIN stops (pruned_golden). One loop over the
 * evaluations of a piece (e = 0: lo, 1: hi, 2: c, 3: d, the golden steps, the last of which only
 * narrows the bracket, the middle of the last bracket), so that piece_sd has one call site: GPU
 * compilers inline every call. */
real deepest_overlap(const Placement *pl, const Geometry *g, real r_m, real best)
{
    const int last = DEEP_ITERATIONS + 3;   /* the last step's bracket, whose middle ends the piece */
#pragma unroll 1
    for (int p = 0; p < N_PIECES; ++p) {
        real lo, hi, scale, slope;
        piece_range(p, g, &lo, &hi);
        piece_metric(p, g, &scale, &slope);
        real a = lo, b = hi;
        real c = b - SWG_GOLDEN * (b - a);
        real d = a + SWG_GOLDEN * (b - a);
        real fa = SWG_INF, fb = SWG_INF, fc = SWG_INF, fd = SWG_INF;
        int left = 0, alive = 1;
#pragma unroll 1
        for (int e = 0; alive; ++e) {
            real x = lo;
            if (e == 1) {
                x = hi;
            } else if (e == 2) {
                x = c;
            } else if (e == 3) {
                x = d;
            } else {
                left = fc <= fd;
                if (left) {
                    b = d;  fb = fd;  d = c;  fd = fc;
                    c = b - SWG_GOLDEN * (b - a);
                    x = c;
                } else {
                    a = c;  fa = fc;  c = d;  fc = fd;
                    d = a + SWG_GOLDEN * (b - a);
                    x = d;
                }
                if (e == last)
                    x = (real)0.5 * (a + b);
            }
            const real fx = piece_sd(p, x, pl, g, r_m);
            if (e == 0) {
                fa = fx;
            } else if (e == 1) {
                fb = fx;
                best = fmin(best, fmin(fa, fb));
                alive = lipschitz_bound(a, b, fa, fb, scale, slope) < best + SWG_PRUNE_MARGIN;
            } else if (e == 2) {
                fc = fx;
            } else if (e < last) {
                if (e == 3)
                    fd = fx;
                else if (left)
                    fc = fx;
                else
                    fd = fx;
                real low = fmin(fmin(lipschitz_bound(a, c, fa, fc, scale, slope),
                                     lipschitz_bound(c, d, fc, fd, scale, slope)),
                                lipschitz_bound(d, b, fd, fb, scale, slope));
                alive = low < best + SWG_PRUNE_MARGIN;
            } else {
                best = fmin(best, fx);
                alive = 0;
            }
        }
    }
    return best;
}

/* Reductions of gap_candidates: min over the flexspline tip corners (*f_tip), the circular spline
 * tip corners (*c_tip) and every candidate (*gc, the candidate gap of Clearance.sweep). */
void candidate_minima(const Placement *pl, const Geometry *g, real r_m, real *f_tip, real *c_tip,
                      real *gc)
{
    real vf[N_FLEX_CANDIDATES], vc[N_CIRC_CANDIDATES];
    gap_candidates(pl, g, r_m, vf, vc);
    real hrg = fmin(vf[0], vf[1]);                              /* FLEX_TIP_CANDIDATES */
    real hgr = vc[0];                                           /* CIRC_TIP_CANDIDATES */
    for (int q = 2; q < 12; q += 2)
        hgr = fmin(hgr, vc[q]);
    real v = SWG_INF;
    for (int q = 0; q < N_FLEX_CANDIDATES; ++q)
        v = fmin(v, vf[q]);
    for (int q = 0; q < N_CIRC_CANDIDATES; ++q)
        v = fmin(v, vc[q]);
    *f_tip = hrg;
    *c_tip = hgr;
    *gc = v;
}

/* Clearance.gap: the candidate gap, deepened where the bodies overlap. */
real gap(const Placement *pl, const Geometry *g, real r_m)
{
    real f_tip, c_tip, v;
    candidate_minima(pl, g, r_m, &f_tip, &c_tip, &v);
    if (v < (real)0.0)
        v = deepest_overlap(pl, g, r_m, v);
    return v;
}

/* reference.common_normal_gap: the separation of the two infinite involutes of side s (+1 left, −1
 * right) along their common normal, where it exists with both feet on the flanks; +inf elsewhere. */
real common_normal_gap(const Placement *pl, const Geometry *g, real r_m, real s)
{
    real nang[2];
    real best = SWG_INF;
    if (!common_tangents(pl, g, r_m, nang))
        return best;
    real fx, fy;
    flex_centre(pl, r_m, &fx, &fy);
    for (int k = 0; k < 2; ++k) {
        const real n = nang[k];
        const real l_g = g->r_bg * wrap_angle(g->beta_bg - s * n);
        const real l_r = g->r_br * wrap_angle(g->beta_br - s * (n - pl->psi_t));
        if (l_g >= g->l_ag && l_g <= g->l_fg && l_r >= g->l_lo && l_r <= g->l_ar)
            best = fmin(best, l_g - l_r + s * (fx * cos(n) + fy * sin(n)));
    }
    return best;
}

/* reference.end_to_flank: (*counted, *signed_) distance of a flank end point, polar (d, a) in the
 * other gear's frame (a = s θ), to that gear's flank piece. */
void end_to_flank(real d, real a, real r_b, real beta_b, real l_lo, real l_hi, real r_lo, real t_lo,
                  real r_hi, real t_hi, real outward, real *counted, real *signed_)
{
    const real delta = a - (beta_b - roll_involute(d, r_b));
    const real normal = outward * r_b * delta;
    const real l_d = sqrt(fmax((d - r_b) * (d + r_b), (real)0.0));
    const real l_foot = l_d - r_b * delta;
    const int on = d > r_b && l_foot >= l_lo && l_foot <= l_hi;
    const int low = l_foot < l_lo;
    const real end = point_distance(d, a, low ? r_lo : r_hi, low ? t_lo : t_hi);
    const int air = normal >= (real)0.0;
    *counted = on ? normal : (air ? end : SWG_INF);
    *signed_ = on ? normal : (air ? end : -end);
}

/* reference.flank_side_gap (s = +1 left, −1 right): the signed distance between tooth 0's involute
 * flank on that side (r_lo to r_aR) and space 0's (r_aG to r_fG), tip lands, root arcs and radial
 * lines excluded: the smallest of (1) the separation along the common normal, where it exists with
 * both feet on the flanks; (2) for each of the four flank end points, the signed normal distance
 * r_b (|θ| − τ(d)) to the OTHER gear's flank where the normal's foot lies on that flank; (3) for an
 * end point on the air side of the other infinite involute whose foot lies off the flank, its
 * distance to that flank's nearer end. If none of these exists, the smallest end point distance
 * signed by the side of the infinite involute. */
real side_gap(const Placement *pl, const Geometry *g, real r_m, int sgn)
{
    const real s = (real)sgn;
    real counted = common_normal_gap(pl, g, r_m, s);
    real signed_ = SWG_INF;
    real c, e, d, th;
    for (int q = 0; q < 2; ++q) {          /* flexspline ends (tip corner, flank foot) → circular flank */
        flex_to_circ(q == 0 ? g->r_ar : g->r_lo, s * (q == 0 ? g->tau_ar : g->tau_lo), pl, r_m, &d, &th);
        end_to_flank(d, s * th, g->r_bg, g->beta_bg, g->l_ag, g->l_fg, g->r_ag, g->tau_ag, g->r_fg,
                     g->tau_fg, (real)-1.0, &c, &e);
        counted = fmin(counted, c);
        signed_ = fmin(signed_, e);
    }
    for (int q = 0; q < 2; ++q) {          /* circular ends (tip, root corner) → flexspline flank */
        circ_to_flex(q == 0 ? g->r_ag : g->r_fg, s * (q == 0 ? g->tau_ag : g->tau_fg), pl, r_m, &d, &th);
        end_to_flank(d, s * th, g->r_br, g->beta_br, g->l_lo, g->l_ar, g->r_lo, g->tau_lo, g->r_ar,
                     g->tau_ar, (real)1.0, &c, &e);
        counted = fmin(counted, c);
        signed_ = fmin(signed_, e);
    }
    return counted < SWG_INF ? counted : signed_;
}

/* Clearance.metric(name)(ψ) for m = 0 (h_RG), 1 (h_GR), 2 (gap). */
real metric_at(int m, real psi, int nh, __global const int *order, __global const real *wa,
               __global const real *wb, real r_m, const Geometry *g)
{
    const Placement pl = tooth_placement(psi, nh, order, wa, wb, r_m, g);
    if (m == 0)
        return h_rg(&pl, g, r_m);
    if (m == 1)
        return h_gr(&pl, g, r_m);
    return gap(&pl, g, r_m);
}

/* reference.golden_section of metric m over ψ ∈ [lo, hi] for `iters` steps: returns f(ψ*),
 * *x = ψ*. One loop over its iters + 2 evaluations (c, d, the steps but the last, whose point
 * nothing reads, then the middle of the last bracket), so that metric_at has one call site. */
real golden_section(int m, real lo, real hi, int iters, int nh, __global const int *order,
                    __global const real *wa, __global const real *wb, real r_m, const Geometry *g,
                    real *x)
{
    real a = lo, b = hi;
    real c = b - SWG_GOLDEN * (b - a);
    real d = a + SWG_GOLDEN * (b - a);
    real fc = (real)0.0, fd = (real)0.0, fx = (real)0.0, xe = c;
    int left = 0;
#pragma unroll 1
    for (int e = 0; e < iters + 2; ++e) {
        if (e == 1) {
            xe = d;
        } else if (e > 1) {
            left = fc <= fd;
            if (left) {
                b = d;  d = c;  fd = fc;
                c = b - SWG_GOLDEN * (b - a);
                xe = c;
            } else {
                a = c;  c = d;  fc = fd;
                d = a + SWG_GOLDEN * (b - a);
                xe = d;
            }
            if (e == iters + 1)
                xe = (real)0.5 * (a + b);
        }
        fx = metric_at(m, xe, nh, order, wa, wb, r_m, g);
        if (e == 0)
            fc = fx;
        else if (e == 1)
            fd = fx;
        else if (left)
            fc = fx;
        else
            fd = fx;
    }
    *x = xe;
    return fx;
}

/* Keep the three smallest (value, index) pairs, earlier index first on ties (the stable argsort of
 * refine_minimum). */
void insert3(real v, int k, real *v0, int *k0, real *v1, int *k1, real *v2, int *k2)
{
    if (v < *v0) {
        *v2 = *v1;  *k2 = *k1;
        *v1 = *v0;  *k1 = *k0;
        *v0 = v;    *k0 = k;
    } else if (v < *v1) {
        *v2 = *v1;  *k2 = *k1;
        *v1 = v;    *k1 = k;
    } else if (v < *v2) {
        *v2 = v;    *k2 = k;
    }
}

/* wrap_angle_period: ψ reduced into [−P/2, P/2) (floor-based like Python's %, not fmod). */
real wrap_period(real x, real period)
{
    real y = x + (real)0.5 * period;
    return y - period * floor(y / period) - (real)0.5 * period;
}

/* ψ of a minimum as reported: wrapped into [−P/2, P/2), +|ψ| on a mirror-symmetric cycle. */
real report_psi(real x, real period, int symmetric)
{
    real y = wrap_period(x, period);
    return symmetric ? fabs(y) : y;
}

/* The sweep at sample s (ψ = psi): h_RG, h_GR, the candidate gap and the swept gap, deepened on
 * every DEEP_STRIDE-th sample where negative (as _evaluate_chunk does); there all four come from
 * evaluate_deep_kernel, which computed them at that ψ (deep: this design's (cols, 4) row). */
void sample_values(real psi, int s, int nh, __global const int *order, __global const real *wa,
                   __global const real *wb, real r_m, const Geometry *g, __global const real *deep,
                   real *f_tip, real *c_tip, real *gc, real *gs)
{
    if (s % DEEP_STRIDE == 0) {
        __global const real *d = deep + (size_t)4 * (s / DEEP_STRIDE);
        *gs = d[0];
        *f_tip = d[1];
        *c_tip = d[2];
        *gc = d[3];
        return;
    }
    const Placement pl = tooth_placement(psi, nh, order, wa, wb, r_m, g);
    candidate_minima(&pl, g, r_m, f_tip, c_tip, gc);
    *gs = *gc;
}

/* ------------------------------------------------------------------------ the kernels */

/* Clearance.sweep for every (design e, ψ sample i): 2-D NDRange, global id 0 = i < k, 1 = e < n.
 * geo: n rows of GEO_STRIDE (Geometry fields, r_m); wave generator: nh terms, order[nh] shared,
 * wa / wb (n, nh); psi: row e at psi + e·psi_stride (psi_stride 0: one row for all designs);
 * outputs (n, k) row-major. */
__kernel void sweep(const int n, const int k, __global const real *geo,
                    const int nh, __global const int *order, __global const real *wa,
                    __global const real *wb, __global const real *psi, const int psi_stride,
                    __global real *h_rg, __global real *h_gr, __global real *gap_c)
{
    const int i = get_global_id(0);
    const int e = get_global_id(1);
    if (i >= k || e >= n)
        return;
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real r_m = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    const real ps = psi[(size_t)e * psi_stride + i];
    const Placement pl = tooth_placement(ps, nh, order, wa + (size_t)e * nh, wb + (size_t)e * nh,
                                         r_m, &g);
    real hrg, hgr, gap;
    candidate_minima(&pl, &g, r_m, &hrg, &hgr, &gap);
    const size_t o = (size_t)e * k + i;
    h_rg[o] = hrg;
    h_gr[o] = hgr;
    gap_c[o] = gap;
}

/* reference.evaluate in five kernels, so that no one kernel holds the live state of every phase, and
 * so that the deepest-overlap searches at the deep samples run on work-items of their own (as in
 * kernels/warp_kernels.py, which says what it measured): evaluate_deep_kernel (one work-item per
 * (design, DEEP_STRIDE-th sample): the candidates there, the overlapping samples listed),
 * evaluate_overlap_kernel (one per listed sample: its deepest-overlap search), evaluate_sweep_kernel
 * (one per design), evaluate_refine_kernel (one per (refinement task, design)),
 * evaluate_finish_kernel (one per design). Where the list puts a sample changes no result (each
 * writes its own cell). Candidates: cand_k / cand_v (n, 9), columns 3·metric + candidate (metrics
 * h_RG, h_GR, swept gap), sample index −1 where fewer; refined: ref_x / ref_f (n, 9). counts[0]: the
 * overlapping deep samples listed. */
#define EVAL_COLUMNS 11
#define N_CAND 9

/* The candidates of Clearance.deepen on the sweep's every DEEP_STRIDE-th sample, one work-item per
 * (design e, column j: sample DEEP_STRIDE·j): 2-D NDRange, global id 0 = j < cols (the columns of
 * one design side by side), 1 = e < n. deep (n, cols, 4): the candidate gap (which
 * evaluate_overlap_kernel lowers to the deepest overlap where it is negative: such a sample's
 * e·cols + j is appended to `listed`, counts[0] of them), then h_RG, h_GR and the candidate gap there
 * (the sweep reads them instead of computing them again); columns before the first sample of a half
 * sweep (mirrored[e] ≠ 0) are not written. */
__kernel void evaluate_deep_kernel(const int n, __global const real *geo, const int nh,
                                   __global const int *order, __global const real *wa_all,
                                   __global const real *wb_all, __global const int *mirrored,
                                   const int n_psi, const real period, const int cols,
                                   __global real *deep, __global int *counts, __global int *listed)
{
    const int j = get_global_id(0);
    const int e = get_global_id(1);
    if (j >= cols || e >= n)
        return;
    const int s = DEEP_STRIDE * j;
    const int first = mirrored[e] != 0 ? n_psi / 2 : 0;
    if (s < first)
        return;
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real rm = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    __global const real *wa = wa_all + (size_t)e * nh;
    __global const real *wb = wb_all + (size_t)e * nh;
    const real step = period / (real)(n_psi - 1);
    const Placement pl = tooth_placement((real)-0.5 * period + (real)s * step, nh, order, wa, wb, rm, &g);
    real f_tip, c_tip, gc;
    candidate_minima(&pl, &g, rm, &f_tip, &c_tip, &gc);
    __global real *d = deep + ((size_t)e * cols + j) * 4;
    d[0] = gc;
    d[1] = f_tip;
    d[2] = c_tip;
    d[3] = gc;
    if (gc < (real)0.0)
        listed[atomic_inc(&counts[0])] = e * cols + j;
}

/* Clearance.deepen at the overlapping deep samples that evaluate_deep_kernel listed, one work-item
 * per entry t < counts[0] (1-D NDRange over an upper bound of the count, the host not waiting for
 * it): deep[e, j, 0] = the deepest overlap, searched from the candidate gap. */
__kernel void evaluate_overlap_kernel(__global const real *geo, const int nh,
                                      __global const int *order, __global const real *wa_all,
                                      __global const real *wb_all, const int n_psi, const real period,
                                      const int cols, __global const int *counts,
                                      __global const int *listed, __global real *deep)
{
    const int t = get_global_id(0);
    if (t >= counts[0])
        return;
    const int idx = listed[t];
    const int e = idx / cols;
    const int j = idx - e * cols;
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real rm = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    __global const real *wa = wa_all + (size_t)e * nh;
    __global const real *wb = wb_all + (size_t)e * nh;
    const real step = period / (real)(n_psi - 1);
    const Placement pl = tooth_placement((real)-0.5 * period + (real)(DEEP_STRIDE * j) * step, nh, order,
                                         wa, wb, rm, &g);
    __global real *d = deep + ((size_t)e * cols + j) * 4;
    d[0] = deepest_overlap(&pl, &g, rm, d[3]);
}

/* The sweep of reference._evaluate_chunk for design e (1-D NDRange, global id 0 = e < n): streamed
 * over n_psi samples of [−P/2, P/2], the three best local minima of each metric with periodic
 * neighbours (the gap's, where the bodies overlap, those of the deepened coarse sequence:
 * reference.refine_gap), the smallest candidate gap (gmin_out) and the engaged-teeth measure
 * (engaged (n, n_thr), thresholds [mm]). */
__kernel void evaluate_sweep_kernel(const int n, __global const real *geo, const int nh,
                                    __global const int *order, __global const real *wa_all,
                                    __global const real *wb_all, __global const int *mirrored,
                                    __global const real *deep_all, const int cols,
                                    const int n_thr, __global const real *thresholds,
                                    const int n_psi, const real period, __global int *cand_k,
                                    __global real *cand_v,
                                    __global real *gmin_out, __global real *engaged)
{
    const int e = get_global_id(0);
    if (e >= n)
        return;
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real rm = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    __global const real *wa = wa_all + (size_t)e * nh;
    __global const real *wb = wb_all + (size_t)e * nh;
    __global const real *deep = deep_all + (size_t)e * cols * 4;
    __global real *eng = engaged + (size_t)e * n_thr;
    const real start = (real)-0.5 * period;
    const real step = period / (real)(n_psi - 1);
    for (int t = 0; t < n_thr; ++t)
        eng[t] = (real)0.0;
    /* three best local minima (value, sample index) of each metric */
    real a0 = SWG_INF, a1 = SWG_INF, a2 = SWG_INF;
    int ka0 = -1, ka1 = -1, ka2 = -1;
    real b0 = SWG_INF, b1 = SWG_INF, b2 = SWG_INF;
    int kb0 = -1, kb1 = -1, kb2 = -1;
    real c0 = SWG_INF, c1 = SWG_INF, c2 = SWG_INF;
    int kc0 = -1, kc1 = -1, kc2 = -1;
    real gmin = SWG_INF, low_gs = SWG_INF;
    int low_k = -1;
    const int last = n_psi - 1;
    /* one sample_values call site. The whole sweep: samples in the order last, 0, 1, …, last − 1,
     * then the stored last and first again. The half (mirror_half): the mirror image of the first's
     * left neighbour, first, …, last, then last again (its own mirror on the right). Sample s is
     * taken with its neighbours at q = s − first + 2. */
    const int halved = mirrored[e] != 0;
    const int first = halved ? n_psi / 2 : 0;
    const int left = halved ? first + n_psi % 2 : last;
    const real wt = halved ? (real)2.0 : (real)1.0;        /* weight of an interval of the sweep */
    const int h = n_psi - first;
    real l_rg = SWG_INF, l_gr = SWG_INF, l_gc = SWG_INF, l_gs = SWG_INF;
    real f_rg = SWG_INF, f_gr = SWG_INF, f_gc = SWG_INF, f_gs = SWG_INF;
    real p_rg = SWG_INF, p_gr = SWG_INF, p_gs = SWG_INF;                   /* previous (periodic) */
    real c_rg = SWG_INF, c_gr = SWG_INF, c_gc = SWG_INF, c_gs = SWG_INF;   /* current */
    real n_rg = SWG_INF, n_gr = SWG_INF, n_gc = SWG_INF, n_gs = SWG_INF;   /* next (periodic) */
#pragma unroll 1
    for (int q = 0; q < h + 2; ++q) {
        real v_rg = l_rg, v_gr = l_gr, v_gc = l_gc, v_gs = l_gs;
        if (q == h + 1) {
            v_rg = f_rg;  v_gr = f_gr;  v_gc = f_gc;  v_gs = f_gs;
            if (halved) {
                v_rg = n_rg;  v_gr = n_gr;  v_gc = n_gc;  v_gs = n_gs;
            }
        } else if (q < h || halved) {
            const int si = q == 0 ? left : first + q - 1;
            sample_values(start + (real)si * step, si, nh, order, wa, wb, rm, &g, deep,
                          &v_rg, &v_gr, &v_gc, &v_gs);
            if (q == 0) {
                l_rg = v_rg;  l_gr = v_gr;  l_gc = v_gc;  l_gs = v_gs;
            } else if (q == 1) {
                f_rg = v_rg;  f_gr = v_gr;  f_gc = v_gc;  f_gs = v_gs;
            }
        }
        p_rg = c_rg;  p_gr = c_gr;  p_gs = c_gs;
        c_rg = n_rg;  c_gr = n_gr;  c_gc = n_gc;  c_gs = n_gs;
        n_rg = v_rg;  n_gr = v_gr;  n_gc = v_gc;  n_gs = v_gs;
        if (q < 2)
            continue;
        const int s = first + q - 2;
        /* local minima with periodic (or mirrored) neighbours */
        if (c_rg <= p_rg && c_rg <= n_rg)
            insert3(c_rg, s, &a0, &ka0, &a1, &ka1, &a2, &ka2);
        if (c_gr <= p_gr && c_gr <= n_gr)
            insert3(c_gr, s, &b0, &kb0, &b1, &kb1, &b2, &kb2);
        if (c_gs <= p_gs && c_gs <= n_gs)
            insert3(c_gs, s, &c0, &kc0, &c1, &kc1, &c2, &kc2);
        if (c_gs < low_gs) {                    /* the first lowest swept gap (np.argmin) */
            low_gs = c_gs;
            low_k = s;
        }
        gmin = fmin(gmin, c_gc);
        /* engaged-teeth measure on the interval [s, s + 1] (engaged_measure), twice on a half sweep,
         * and there for an even count the interval across ψ = 0 (its ends mirrored) */
        if (halved && s == first && n_psi % 2 == 0) {
            for (int t = 0; t < n_thr; ++t)
                if (c_gc < thresholds[t])
                    eng[t] += step;
        }
        if (s < last) {
            for (int t = 0; t < n_thr; ++t) {
                real eps = thresholds[t];
                int below0 = c_gc < eps, below1 = n_gc < eps;
                real frac = (real)0.0;
                if (below0 && below1)
                    frac = (real)1.0;
                else if (below0)
                    frac = clamp((eps - c_gc) / (n_gc - c_gc), (real)0.0, (real)1.0);
                else if (below1)
                    frac = (real)1.0 - clamp((eps - c_gc) / (n_gc - c_gc), (real)0.0, (real)1.0);
                eng[t] += wt * frac * step;
            }
        }
    }
    const real scale = g.z_r / period;
    for (int t = 0; t < n_thr; ++t)
        eng[t] *= scale;
    /* reference.refine_gap: where the bodies overlap, the gap's candidates are the local minima of
     * the deepened coarse sequence deep[j0 …] (periodic neighbours; on a half sweep each end its own
     * neighbour) and the first lowest swept sample if it is below all of them, when the sweep holds
     * a deep sample */
    const int j0 = (first + DEEP_STRIDE - 1) / DEEP_STRIDE;
    if (gmin < (real)0.0 && j0 < cols) {
        c0 = SWG_INF;  c1 = SWG_INF;  c2 = SWG_INF;
        kc0 = -1;  kc1 = -1;  kc2 = -1;
        real low_deep = SWG_INF;
#pragma unroll 1
        for (int j = j0; j < cols; ++j) {
            int jl = j - 1, jr = j + 1;
            if (halved) {
                jl = max(jl, j0);
                jr = min(jr, cols - 1);
            } else {
                if (jl < 0)
                    jl = cols - 1;
                if (jr >= cols)
                    jr = 0;
            }
            const real v = deep[4 * j];
            low_deep = fmin(low_deep, v);
            if (v <= deep[4 * jl] && v <= deep[4 * jr])
                insert3(v, DEEP_STRIDE * j, &c0, &kc0, &c1, &kc1, &c2, &kc2);
        }
        /* a sample between the deep ones below all of them (a short overlap): a candidate too */
        if (low_gs < low_deep)
            insert3(low_gs, low_k, &c0, &kc0, &c1, &kc1, &c2, &kc2);
    }

    __global int *ck = cand_k + (size_t)e * N_CAND;
    __global real *cv = cand_v + (size_t)e * N_CAND;
    ck[0] = ka0;  ck[1] = ka1;  ck[2] = ka2;  ck[3] = kb0;  ck[4] = kb1;  ck[5] = kb2;
    ck[6] = kc0;  ck[7] = kc1;  ck[8] = kc2;
    cv[0] = a0;  cv[1] = a1;  cv[2] = a2;  cv[3] = b0;  cv[4] = b1;  cv[5] = b2;
    cv[6] = c0;  cv[7] = c1;  cv[8] = c2;
    gmin_out[e] = gmin;
}

/* One candidate of refine_minimum per work-item, 2-D NDRange (global id 0 = design e < n, id 1 = task
 * q < 3·candidates, designs vary fastest so that a warp holds one metric): task q is candidate
 * q % candidates of metric q / candidates; golden section (iters steps) around its sample (± one
 * step, ± DEEP_STRIDE steps for the gap of a design whose bodies overlap); a refined value never
 * replaces a lower sample; no candidate is (0, +inf). */
__kernel void evaluate_refine_kernel(const int n, __global const real *geo, const int nh,
                                     __global const int *order, __global const real *wa_all,
                                     __global const real *wb_all, __global const int *cand_k,
                                     __global const real *cand_v, __global const real *gmin,
                                     const int n_psi, const real period, const int iters,
                                     const int candidates, __global real *ref_x,
                                     __global real *ref_f)
{
    const int e = get_global_id(0);
    const int q = get_global_id(1);
    if (e >= n || q >= 3 * candidates)
        return;
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real rm = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    __global const real *wa = wa_all + (size_t)e * nh;
    __global const real *wb = wb_all + (size_t)e * nh;
    const real start = (real)-0.5 * period;
    const real step = period / (real)(n_psi - 1);
    const int m = q < candidates ? 0 : (q < 2 * candidates ? 1 : 2);
    const int col = 3 * m + (q - m * candidates);
    const int k = cand_k[(size_t)e * N_CAND + col];
    const real sampled = cand_v[(size_t)e * N_CAND + col];
    const real hw = (m == 2 && gmin[e] < (real)0.0) ? (real)DEEP_STRIDE * step : step;
    real x = (real)0.0, fx = SWG_INF;
    if (k >= 0) {
        const real centre = start + (real)k * step;
        real xr;
        const real fr = golden_section(m, centre - hw, centre + hw, iters, nh, order, wa, wb, rm, &g,
                                       &xr);
        if (fr <= sampled) {
            x = xr;
            fx = fr;
        } else {
            x = centre;
            fx = sampled;
        }
    }
    ref_x[(size_t)e * N_CAND + col] = x;
    ref_f[(size_t)e * N_CAND + col] = fx;
}

/* The rest of reference._evaluate_chunk for design e (1-D NDRange): the best refined candidate of
 * each metric (the first wins ties, as np.argmin), the gap at the corner minima's ψ (gap ≤ h_RG and
 * ≤ h_GR everywhere), backlash, radial clearances, feasible. symmetric[e] ≠ 0: mirror-symmetric
 * cycle (report +|ψ|). minor: ψ of the minor axis (π / waves). out (n, EVAL_COLUMNS): min_h_rg,
 * psi_h_rg, min_h_gr, psi_h_gr, min_gap, psi_gap, backlash, radial_major_tip, radial_major_root,
 * radial_minor_tip, feasible (1 or 0). */
__kernel void evaluate_finish_kernel(const int n, __global const real *geo, const int nh,
                                     __global const int *order, __global const real *wa_all,
                                     __global const real *wb_all, __global const int *symmetric,
                                     __global const real *ref_x, __global const real *ref_f,
                                     const real period, const int candidates, const real margin_rg,
                                     const real margin_gr, const real margin_gap, const real minor,
                                     __global real *out)
{
    const int e = get_global_id(0);
    if (e >= n)
        return;
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real rm = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    __global const real *wa = wa_all + (size_t)e * nh;
    __global const real *wb = wb_all + (size_t)e * nh;
    __global const real *rx = ref_x + (size_t)e * N_CAND;
    __global const real *rf = ref_f + (size_t)e * N_CAND;
    real x0 = rx[0], f0 = rf[0], x1 = rx[3], f1 = rf[3], x2 = rx[6], f2 = rf[6];
    for (int cq = 1; cq < candidates; ++cq) {
        if (rf[cq] < f0) {
            f0 = rf[cq];
            x0 = rx[cq];
        }
        if (rf[3 + cq] < f1) {
            f1 = rf[3 + cq];
            x1 = rx[3 + cq];
        }
        if (rf[6 + cq] < f2) {
            f2 = rf[6 + cq];
            x2 = rx[6 + cq];
        }
    }
#pragma unroll 1
    for (int q = 0; q < 2; ++q) {                   /* a loop (not unrolled): one call site */
        const real xe = q == 0 ? x0 : x1;
        const real fo = metric_at(2, xe, nh, order, wa, wb, rm, &g);
        if (fo < f2) {
            f2 = fo;
            x2 = xe;
        }
    }
    const int sym = symmetric[e] != 0;
    __global real *o = out + (size_t)e * EVAL_COLUMNS;
    o[0] = f0;
    o[1] = report_psi(x0, period, sym);
    o[2] = f1;
    o[3] = report_psi(x1, period, sym);
    o[4] = f2;
    o[5] = report_psi(x2, period, sym);
    const Placement pl0 = tooth_placement((real)0.0, nh, order, wa, wb, rm, &g);
    real backlash = (real)0.0;
#pragma unroll 1
    for (int q = 0; q < 2; ++q)                     /* a loop (not unrolled): one call site */
        backlash += side_gap(&pl0, &g, rm, 1 - 2 * q);
    o[6] = backlash;
    real d_tip, th_tip, d_root, th_root, d_minor, th_minor;
    flex_to_circ(g.r_ar, (real)0.0, &pl0, rm, &d_tip, &th_tip);
    flex_to_circ(g.r_fr, (real)0.0, &pl0, rm, &d_root, &th_root);
    const Placement pl1 = tooth_placement(minor, nh, order, wa, wb, rm, &g);
    flex_to_circ(g.r_ar, (real)0.0, &pl1, rm, &d_minor, &th_minor);
    o[7] = g.r_fg - d_tip;
    o[8] = g.r_ag - d_root;
    o[9] = g.r_ag - d_minor;
    o[10] = (f0 > margin_rg && f1 > margin_gr && f2 > margin_gap) ? (real)1.0 : (real)0.0;
}

/* The sweep alone, reduced (benchmarks): for design e, the sampled minima of h_RG, h_GR and
 * (with_gap ≠ 0) the candidate gap over n_psi samples of [−P/2, P/2] into out row e (n, 3; column 2
 * +inf without the gap); no refinement. Each kernel below passes with_gap as a literal, so that the
 * compiler drops the other branch and sizes the kernel's registers for its own. */
void sweep_minima_row(const int e, __global const real *geo, const int nh, __global const int *order,
                      __global const real *wa_all, __global const real *wb_all, const int n_psi,
                      const real period, const int with_gap, __global real *out)
{
    const Geometry g = load_geometry(geo + (size_t)e * GEO_STRIDE);
    const real rm = geo[(size_t)e * GEO_STRIDE + GEO_FIELDS];
    __global const real *wa = wa_all + (size_t)e * nh;
    __global const real *wb = wb_all + (size_t)e * nh;
    const real start = (real)-0.5 * period;
    const real step = period / (real)(n_psi - 1);
    real m_rg = SWG_INF, m_gr = SWG_INF, m_gap = SWG_INF;
    for (int s = 0; s < n_psi; ++s) {
        const Placement pl = tooth_placement(start + (real)s * step, nh, order, wa, wb, rm, &g);
        if (with_gap != 0) {
            real f_tip, c_tip, gc;
            candidate_minima(&pl, &g, rm, &f_tip, &c_tip, &gc);
            m_rg = fmin(m_rg, f_tip);
            m_gr = fmin(m_gr, c_tip);
            m_gap = fmin(m_gap, gc);
        } else {
            m_rg = fmin(m_rg, h_rg(&pl, &g, rm));
            m_gr = fmin(m_gr, h_gr(&pl, &g, rm));
        }
    }
    __global real *o = out + (size_t)e * 3;
    o[0] = m_rg;
    o[1] = m_gr;
    o[2] = m_gap;
}

/* sweep_minima_row with the gap, one work-item per design (1-D NDRange). */
__kernel void sweep_min_kernel(const int n, __global const real *geo, const int nh,
                               __global const int *order, __global const real *wa_all,
                               __global const real *wb_all, const int n_psi, const real period,
                               __global real *out)
{
    const int e = get_global_id(0);
    if (e < n)
        sweep_minima_row(e, geo, nh, order, wa_all, wb_all, n_psi, period, 1, out);
}

/* sweep_minima_row without the gap (column 2 +inf), a kernel of its own: registers sized for the tip
 * corners. */
__kernel void sweep_tips_kernel(const int n, __global const real *geo, const int nh,
                                __global const int *order, __global const real *wa_all,
                                __global const real *wb_all, const int n_psi, const real period,
                                __global real *out)
{
    const int e = get_global_id(0);
    if (e < n)
        sweep_minima_row(e, geo, nh, order, wa_all, wb_all, n_psi, period, 0, out);
}
