/* kernels/opencl/terms.cl — the term certificates of the deepest-overlap searches (kernels/term_bound.py,
 * term_bound.PieceCertificate), as kernels/warp/terms.py has them: a piece point's terms (struct
 * Terms, piece_terms), the holds checks, the curvature bounds and the two certificates (sub_bound,
 * clears_end; end_bound, pair_bound: PieceCertificate.end_lo / end_hi and bound). Needs geometry.cl
 * (sd_circ_terms, sd_flex_terms) and placement.cl. Lengths in mm, angles in rad. */

#define SWG_EIGHTH ((real)0.125)

/* term_bound.circ_sigma: σ of feature |code| of sd_circ at (d, its flank's δ and l_d) (returned)
 * and its aux (*aux: the flank's foot roll length, +inf otherwise). */
real circ_sigma(int code, real d, real delta, real l_d, const Geometry *g, real *aux)
{
    real s = (real)0.0;
    real x = SWG_INF;
    if (code == 1) {
        s = g->r_bg * delta;
        x = l_d - g->r_bg * delta;
    } else if (code == 2) {
        s = d - g->r_fg;
    } else {
        s = d - g->r_ag;
    }
    *aux = x;
    return s;
}

/* term_bound.flex_sigma: σ of feature |code| of sd_flex at (d, a = |φ|, its flank's δ and l_d)
 * (returned) and its aux (*aux: the flank's foot roll length, the radial line's distance along it,
 * +inf otherwise). */
real flex_sigma(int code, real d, real a, real delta, real l_d, const Geometry *g, real *aux)
{
    real s = (real)0.0;
    real x = SWG_INF;
    if (code == 1) {
        s = g->r_br * delta;
        x = l_d - g->r_br * delta;
    } else if (code == 2) {
        s = d - g->r_ar;
    } else if (code == 3) {
        s = d * sin(a - g->beta_br);
        x = d * cos(a - g->beta_br);
    } else {
        s = d - g->r_fr;
    }
    *aux = x;
    return s;
}

/* term_bound.circ_holds: whether feature code of sd_circ holds within h of (d, a) (returned), and
 * the bound of |Hess σ| there (*k). */
int circ_holds(int code, real d, real a, real aux, real h, const Geometry *g, real *k)
{
    real d_min = d - h;
    int ok = 0;
    real kk = SWG_INF;
    if ((code > 0) && (d_min > (real)0.0)) {
        real da = h / d_min;
        if (code == 1) {
            real l2 = (d_min - g->r_bg) * (d_min + g->r_bg);
            if ((d_min > g->r_bg) && (l2 > (real)0.0)) {
                real l_min = sqrt(l2);
                real dl = h * g->r_bg / l_min;
                ok = (a > da) && (a + da < (real)0.5 * g->pitch_g) && (aux - dl >= g->l_ag)
                     && (aux + dl <= g->l_fg);
                kk = (real)1.0 / l_min;
            }
        } else if (code == 2) {
            ok = a + da <= g->tau_fg;
            kk = (real)1.0 / d_min;
        } else {
            ok = a - da >= g->tau_ag;
            kk = (real)1.0 / d_min;
        }
    }
    *k = kk;
    return ok;
}

/* term_bound.flex_holds: whether feature code of sd_flex holds within h of (d, a = |φ|) (returned),
 * and the bound of |Hess σ| there (*k). */
int flex_holds(int code, real d, real a, real aux, real h, const Geometry *g, real *k)
{
    real d_min = d - h;
    int ok = 0;
    real kk = SWG_INF;
    if ((code > 0) && (d_min > (real)0.0)) {
        real da = h / d_min;
        if (code == 1) {
            real l2 = (d_min - g->r_br) * (d_min + g->r_br);
            if ((d_min > g->r_br) && (l2 > (real)0.0)) {
                real l_min = sqrt(l2);
                real dl = h * g->r_br / l_min;
                ok = (a > da) && (aux - dl >= g->l_lo) && (aux + dl <= g->l_ar);
                kk = (real)1.0 / l_min;
            }
        } else if (code == 2) {
            ok = a + da <= g->tau_ar;
            kk = (real)1.0 / d_min;
        } else if (code == 3) {
            ok = (g->r_br > g->r_fr) && (a > da) && (aux - h >= g->r_fr) && (aux + h <= g->r_br);
            kk = (real)0.0;
        } else {
            ok = a - da >= g->tau_lo;
            kk = (real)1.0 / d_min;
        }
    }
    *k = kk;
    return ok;
}

/* term_bound.sub_bound: −max(|σ_x|, |σ_y|) − K s² / 8 where the term holds, else −inf. */
real sub_bound(real s_x, real s_y, int ok, real k, real s)
{
    return ok ? -fmax(fabs(s_x), fabs(s_y)) - SWG_EIGHTH * k * s * s : -SWG_INF;
}

/* term_bound.clears_end: the stretch from an end vertex (σ_v = ± d0) to a point s away (σ_y) holds
 * no point below −d0. */
int clears_end(real s_v, real s_y, int ok, real k, real s)
{
    real d0 = fabs(s_v);
    real gy = s_v > (real)0.0 ? -s_y : s_y;
    return ok && (gy + d0 >= (real)0.5 * k * s * s) && (gy <= d0 - SWG_EIGHTH * k * s * s);
}

/* A piece point's terms (PieceCertificate.at): the point (d, a) in the other body's frame, σ and aux
 * of the lower and the upper end's feature. */
typedef struct {
    real d, a, s_lo, x_lo, s_hi, x_hi;
} Terms;

/* PieceCertificate._curvature of piece p from parameter x up (involutes 1 / (r_b t), arcs 1 / r,
 * radial lines 0). */
real piece_curvature(int p, real x, const Geometry *g)
{
    real k = (real)0.0;
    if (p < 2)
        k = x > (real)0.0 ? (real)1.0 / (g->r_br * fmax(x, (real)0.0)) : SWG_INF;
    else if (p == 2)
        k = (real)1.0 / g->r_ar;
    else if (p < 5)
        k = (real)1.0 / g->r_fr;
    else if (p < 7)
        k = (real)0.0;
    else if (p < 13)
        k = x > (real)0.0 ? (real)1.0 / (g->r_bg * fmax(x, (real)0.0)) : SWG_INF;
    else if (p < 16)
        k = (real)1.0 / g->r_fg;
    else
        k = (real)1.0 / g->r_ag;
    return k;
}

/* The signed distance of the point (r, ang) of piece p (its own body's polar frame) to the other body
 * (returned), the code of its least term (*code: sd_circ_terms, sd_flex_terms) and its Terms (*t):
 * piece_sd, PieceCertificate._vertex's code and PieceCertificate.at in one, the terms from the
 * signed distance's own. */
real piece_terms(int p, real r, real ang, const Placement *pl, const Geometry *g, real r_m, int code_lo,
                 int code_hi, int *code, Terms *t)
{
    Terms u = {(real)0.0, (real)0.0, (real)0.0, (real)0.0, (real)0.0, (real)0.0};
    real f = (real)0.0;
    int c = 0;
    real a, delta, l_d, x_;
    if (p < 7) {
        real d, th;
        flex_to_circ(r, ang, pl, r_m, &d, &th);
        f = sd_circ_terms(d, th, g, &c, &a, &delta, &l_d);
        u.d = d;
        u.a = a;
        if (code_lo > 0) {
            u.s_lo = circ_sigma(code_lo, d, delta, l_d, g, &x_);
            u.x_lo = x_;
        }
        if (code_hi > 0) {
            u.s_hi = circ_sigma(code_hi, d, delta, l_d, g, &x_);
            u.x_hi = x_;
        }
    } else {
        real d, ph;
        circ_to_flex(r, ang, pl, r_m, &d, &ph);
        f = sd_flex_terms(d, ph, g, &c, &a, &delta, &l_d);
        u.d = d;
        u.a = a;
        if (code_lo > 0) {
            u.s_lo = flex_sigma(code_lo, d, a, delta, l_d, g, &x_);
            u.x_lo = x_;
        }
        if (code_hi > 0) {
            u.s_hi = flex_sigma(code_hi, d, a, delta, l_d, g, &x_);
            u.x_hi = x_;
        }
    }
    *code = c;
    *t = u;
    return f;
}

/* circ_holds for a flexspline piece's point, flex_holds for a circular spline piece's. */
int term_holds(int p, int code, real d, real a, real aux, real h, const Geometry *g, real *k)
{
    return p < 7 ? circ_holds(code, d, a, aux, h, g, k) : flex_holds(code, d, a, aux, h, g, k);
}

/* PieceCertificate.bound: the higher sub_bound of the two ends' features between the evaluated points
 * tx (parameter x, the lower) and ty, s apart. */
real pair_bound(int p, const Terms *tx, const Terms *ty, real x, real s, int code_lo, int code_hi,
                const Geometry *g)
{
    real curv = piece_curvature(p, x, g);
    real h = (real)0.5 * s;
    real out = -SWG_INF;
    if (code_lo > 0) {
        real k_x, k_y;
        int ok_x = term_holds(p, code_lo, tx->d, tx->a, tx->x_lo, h, g, &k_x);
        int ok_y = term_holds(p, code_lo, ty->d, ty->a, ty->x_lo, h, g, &k_y);
        out = sub_bound(tx->s_lo, ty->s_lo, ok_x && ok_y, fmax(k_x, k_y) + curv, s);
    }
    if (code_hi > 0) {
        real k_x, k_y;
        int ok_x = term_holds(p, code_hi, tx->d, tx->a, tx->x_hi, h, g, &k_x);
        int ok_y = term_holds(p, code_hi, ty->d, ty->a, ty->x_hi, h, g, &k_y);
        out = fmax(out, sub_bound(tx->s_hi, ty->s_hi, ok_x && ok_y, fmax(k_x, k_y) + curv, s));
    }
    return out;
}

/* PieceCertificate.end_lo / end_hi: whether the stretch s long from an end vertex (σ_v) to an
 * evaluated point (d, a, σ_y, aux) is cleared (returned) and its bound (*bound), checked within s of
 * that point; curv the piece's curvature bound over the stretch. */
int end_bound(int p, int code, real s_v, real s_y, real d, real a, real aux, real s, real curv,
              const Geometry *g, real *bound)
{
    real k;
    int ok = term_holds(p, code, d, a, aux, s, g, &k);
    k = k + curv;
    *bound = sub_bound(s_v, s_y, ok, k, s);
    return clears_end(s_v, s_y, ok, k, s);
}
