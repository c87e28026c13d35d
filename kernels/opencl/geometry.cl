/* OpenCL C twin of kernels/reference.py (MODEL.md §2, §3): the per-point functions, one for one and
 * under the same names, and one kernel `sweep_kernel` that gives (h_RG, h_GR, gap_c) of
 * reference.Clearance.sweep for every (design, ψ) pair of a block. Then, function for function as
 * the Warp dialect (kernels/warp/) translates it, the whole of reference.evaluate in six kernels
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
 * harmonics (kernels.model.wave_harmonics), which first-order kinematics places the tooth by; and
 * for exact kinematics the series of the design's wave generator, row wg[e] of kin
 * (kernels.inputs.kinematics_inputs; the Wave struct of placement.cl). The geometry and the series
 * are computed on the host in float64.
 *
 * One program in seven files of kernels/opencl/, joined by the host in this order (its SOURCES), each
 * using only what the ones before it define: geometry.cl (this one: the scalar type, the Geometry and
 * Placement structs, the polar helpers and the signed distances to either outline), placement.cl,
 * candidates.cl, deep.cl, evaluate.cl, sweep_kernels.cl, refine_kernels.cl.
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
#define N_VERTICES 20          /* outline_vertices: 8 flexspline, 12 circular spline corners */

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
 * series u³/3 − u⁵/5 + … converges (terms to u²⁹; those left out are below 1e-15 of the value up to
 * α = 35°, 1.4e-12 at α = 47°, the largest the input rules allow at a tip). Zero for d ≤ r_b. */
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
