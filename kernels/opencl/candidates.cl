/* kernels/opencl/candidates.cl — the candidate points of the gap (reference.Clearance.gap_candidates):
 * the common tangents of the base circles, the flank points on them, the line of centres, and the
 * signed distance of either body's points to the other (flex_points_sd, circ_points_sd). Needs
 * geometry.cl and placement.cl. */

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
real flex_points_sd(const Placement *pl, real r, real a, real r_m, const Geometry *g)
{
    real d, th;
    flex_to_circ(r, a, pl, r_m, &d, &th);
    return sd_circ(d, th, g);
}

/* sd_flex of a circular spline point given polar in its frame (Clearance._circ_points_sd). */
real circ_points_sd(const Placement *pl, real r, real a, real r_m, const Geometry *g)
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
/* Clearance.outline_vertices: v[0-7] the flexspline outline corners (flex_outline_corners), v[8-19]
 * the circular spline corners (circ_outline_corners: j, then side, then (tip, root)). */
void outline_vertices(const Placement *pl, const Geometry *g, real r_m, real v[N_VERTICES])
{
    int q;
    const real cr_[8] = {g->r_ar, g->r_ar, g->r_lo, g->r_lo, g->r_fr, g->r_fr, g->r_fr, g->r_fr};
    const real ca_[8] = {g->tau_ar, -g->tau_ar, g->tau_lo, -g->tau_lo, g->tau_lo, -g->tau_lo,
                         g->hp_r, -g->hp_r};
    for (q = 0; q < 8; ++q)
        v[q] = flex_points_sd(pl, cr_[q], ca_[q], r_m, g);
    q = 8;
    for (int jj = -1; jj <= 1; ++jj)
        for (int side = 0; side < 2; ++side) {
            real sgn = side == 0 ? (real)1.0 : (real)-1.0;
            v[q++] = circ_points_sd(pl, g->r_ag, (real)jj * g->pitch_g + sgn * g->tau_ag, r_m, g);
            v[q++] = circ_points_sd(pl, g->r_fg, (real)jj * g->pitch_g + sgn * g->tau_fg, r_m, g);
        }
}

/* gap_candidates with the outline vertices given (v, outline_vertices: the first 8 of vf, 12 of vc). */
void gap_candidates(const Placement *pl, const Geometry *g, real r_m, const real v[N_VERTICES],
                    real vf[N_FLEX_CANDIDATES], real vc[N_CIRC_CANDIDATES])
{
    int q;
    for (q = 0; q < 8; ++q)
        vf[q] = v[q];
    for (q = 0; q < 12; ++q)
        vc[q] = v[8 + q];

    /* flank against flank: common tangents of the base circles */
    real nang[2];
    int nok = common_tangents(pl, g, r_m, nang);
    real r4[12], a4[12], j4[12];
    int ok4[12];
    real th_f[2] = {nang[0] - pl->psi_t, nang[1] - pl->psi_t};
    flank_points_on_lines(th_f, g->r_br, g->beta_br, g->l_lo, g->l_ar, 0, (real)0.0, r4, a4, ok4, j4);
    for (q = 0; q < 4; ++q)
        vf[8 + q] = (ok4[q] && nok) ? flex_points_sd(pl, r4[q], a4[q], r_m, g) : SWG_INF;
    flank_points_on_lines(nang, g->r_bg, g->beta_bg, g->l_ag, g->l_fg, 1, g->pitch_g, r4, a4, ok4, j4);
    for (q = 0; q < 12; ++q)
        vc[12 + q] = (ok4[q] && nok) ? circ_points_sd(pl, r4[q], a4[q], r_m, g) : SWG_INF;

    /* arc against arc: the line of centres, both directions */
    real th_u;
    int uok = line_of_centres(pl, r_m, &th_u);
    real th_dir[2] = {th_u, wrap_angle(th_u + SWG_PI)};  /* circular spline frame */
    real p = g->pitch_g;
    for (int t = 0; t < 2; ++t) {
        real ph_dir = wrap_angle(th_dir[t] - pl->psi_t);    /* flexspline frame */
        real aph = fabs(ph_dir);
        vf[12 + t] = (aph <= g->tau_ar && uok) ? flex_points_sd(pl, g->r_ar, ph_dir, r_m, g) : SWG_INF;
        vf[14 + t] = (aph >= g->tau_lo && aph <= g->hp_r && uok)
                     ? flex_points_sd(pl, g->r_fr, ph_dir, r_m, g) : SWG_INF;
        real jj = rint(th_dir[t] / p);
        real red = fabs(th_dir[t] - jj * p);
        int near_ = (fabs(jj) <= (real)1.0) && uok;
        vc[24 + t] = (near_ && red <= g->tau_fg) ? circ_points_sd(pl, g->r_fg, th_dir[t], r_m, g) : SWG_INF;
        vc[26 + t] = (near_ && red >= g->tau_ag) ? circ_points_sd(pl, g->r_ag, th_dir[t], r_m, g) : SWG_INF;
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
            vf[16 + 2 * side + t] = ok ? flex_points_sd(pl, s_len[t], sgn * g->beta_br, r_m, g) : SWG_INF;
        }
    }
}
