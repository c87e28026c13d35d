/* OpenCL C twin of kernels/reference.py (MODEL.md §2, §3): the per-point functions, one for one and
 * under the same names, and one kernel `sweep` that gives (h_RG, h_GR, gap_c) of
 * reference.Clearance.sweep for every (design, ψ) pair of a block.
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
 * Host layout (kernels/opencl_kernels.py): per design one row of GEO_STRIDE reals, the 23 fields of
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

#define GEO_FIELDS 23
#define GEO_STRIDE 24          /* Geometry fields, then r_m */
#define N_FLEX_CANDIDATES 20
#define N_CIRC_CANDIDATES 28

typedef struct {
    real z_r, z_g;
    real r_r, r_br, r_ar, r_fr, beta_br, r_lo, tau_ar, tau_lo, l_ar, l_lo, hp_r;
    real r_g, r_bg, r_ag, r_fg, beta_bg, tau_ag, tau_fg, l_ag, l_fg, pitch_g;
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
    int has_line = g->r_br > g->r_fr;
    real along = d * cos(a - g->beta_br);
    real across = fabs(d * sin(a - g->beta_br));
    dist = fmin(dist, (has_line && along >= g->r_fr && along <= g->r_br) ? across : SWG_INF);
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
Placement tooth_placement(real psi, int nh, __global const int *order, __global const real *a,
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

/* ------------------------------------------------------------------------ the kernel */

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
                                         r_m, g.z_r, g.z_g);
    real vf[N_FLEX_CANDIDATES], vc[N_CIRC_CANDIDATES];
    gap_candidates(&pl, &g, r_m, vf, vc);

    real hrg = fmin(vf[0], vf[1]);                              /* FLEX_TIP_CANDIDATES */
    real hgr = vc[0];                                           /* CIRC_TIP_CANDIDATES */
    for (int q = 2; q < 12; q += 2)
        hgr = fmin(hgr, vc[q]);
    real gap = SWG_INF;
    for (int q = 0; q < N_FLEX_CANDIDATES; ++q)
        gap = fmin(gap, vf[q]);
    for (int q = 0; q < N_CIRC_CANDIDATES; ++q)
        gap = fmin(gap, vc[q]);
    const size_t o = (size_t)e * k + i;
    h_rg[o] = hrg;
    h_gr[o] = hgr;
    gap_c[o] = gap;
}
