"""kernels/term_bound.py and the certified deepest-overlap searches (term_bound.PieceCertificate): the
smooth terms are the signed distances' own terms, their curvature bounds hold on dense samples, every
stretch a certificate clears or bounds holds no point below its claim (dense samples along the
piece), and the certified searches give the Lipschitz searches' results bit for bit."""
from __future__ import annotations

import numpy as np

from kernels import cycle as C
from kernels import model as M
from kernels import reference as R
from kernels import term_bound as T

from designs import overlapping_states, random_designs

GRID = [M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=xr, x_circ=xg, w0=w)
        for xr, xg, w in ((0.7739, 0.0783, 0.1933), (0.5, 0.2, 0.24), (1.0, 0.4, 0.22), (0.2, -0.1, 0.2),
                          (-0.2 + 1.4 * 14 / 23, -0.2 + 1.6 / 23, 0.2))]


def _states(count, seed=5):
    """(Clearance, ψ (1, 1), candidate gap) where the bodies overlap: grid designs and random ones."""
    return overlapping_states(GRID + [d for _, d in random_designs(seed, 40)], count, seed, 8)


def _geometry(cl):
    return M.Geometry(*[x[..., None] for x in cl.g])


def test_a_features_sigma_is_the_term_of_the_signed_distance():
    """|σ| of the least smooth term (circ_feature / flex_feature) is the distance sd_circ / sd_flex
    report at every point whose least term it is (random points about the teeth of random designs)."""
    rng = np.random.default_rng(3)
    seen = {True: set(), False: set()}
    for _, d in random_designs(8, 12):
        g = _geometry(R.Clearance(d))
        n = 4000
        for circ in (True, False):
            lo, hi = (g.r_ag - 0.3 * (g.r_fg - g.r_ag), g.r_fg + 0.3 * (g.r_fg - g.r_ag)) if circ else \
                (g.r_fr - 0.3 * (g.r_ar - g.r_fr), g.r_ar + 0.3 * (g.r_ar - g.r_fr))
            dd = lo + (hi - lo) * rng.random((1, 1, n))
            if circ:
                th = rng.uniform(-1.5, 1.5, (1, 1, n)) * g.pitch_g
                sd, a = R.sd_circ(dd, th, g), T.circ_reduced(th, g)
                code = T.circ_feature(dd, a, g)
                sig, _ = T.circ_sigma(code, dd, a, g)
            else:
                ph = rng.uniform(-1.0, 1.0, (1, 1, n)) * g.hp_r
                sd, a = R.sd_flex(dd, ph, g), np.abs(ph)
                code = T.flex_feature(dd, a, g)
                sig, _ = T.flex_sigma(code, dd, a, g)
            m = code > 0
            np.testing.assert_allclose(np.abs(sig[m]), np.abs(sd[m]), rtol=0, atol=1e-12)
            seen[circ] |= set(np.unique(code).tolist())
    assert seen[True] >= {0, 1, 2, 3} and seen[False] >= {0, 1, 2, 4}


def test_the_curvature_bound_holds_along_random_segments():
    """|d²σ/ds²| ≤ K_σ along straight segments within h of a point where a term holds (second
    differences of σ on 41 points of random segments of length 2h), and the term holds (finite and
    equal to its σ's size) at every point within h."""
    rng = np.random.default_rng(4)
    checked = 0
    for _, d in random_designs(9, 10):
        g = _geometry(R.Clearance(d))
        for circ in (True, False):
            r_lo, r_hi = (g.r_ag, g.r_fg) if circ else (g.r_fr, g.r_ar)
            n = 3000
            d0 = r_lo - 0.2 * (r_hi - r_lo) + 1.4 * (r_hi - r_lo) * rng.random((1, 1, n))
            ang = rng.uniform(-1.0, 1.0, (1, 1, n)) * (g.pitch_g if circ else g.hp_r)
            h = 10.0 ** rng.uniform(-3, -0.5, (1, 1, n))
            phi = rng.uniform(0, 2 * np.pi, (1, 1, n))
            x0, y0 = -d0 * np.sin(ang), d0 * np.cos(ang)
            u = np.linspace(-1.0, 1.0, 41)[:, None, None, None]
            xs, ys = x0 + u * h * np.cos(phi), y0 + u * h * np.sin(phi)
            ds, ans = np.hypot(xs, ys), np.arctan2(-xs, ys)
            red = T.circ_reduced(ans, g) if circ else np.abs(ans)
            a0 = T.circ_reduced(ang, g) if circ else np.abs(ang)
            codes = T.CIRC_CODES if circ else T.FLEX_CODES
            for c in codes:
                code = np.full(d0.shape, c)
                sig0, aux0 = (T.circ_sigma if circ else T.flex_sigma)(code, d0, a0, g)
                ok, k = (T.circ_holds if circ else T.flex_holds)(code, d0, a0, aux0, h, g)
                if not ok.any():
                    continue
                sig, _ = (T.circ_sigma if circ else T.flex_sigma)(np.broadcast_to(code, ds.shape), ds, red, g)
                step = 2.0 * h / 40
                second = (sig[2:] - 2 * sig[1:-1] + sig[:-2]) / step ** 2
                noise = 64 * 2.2e-16 * (d0 + 1.0) / step ** 2
                bad = ok & (np.abs(second) > k * (1 + 1e-6) + noise).any(axis=0)
                assert not bad.any(), (circ, c, np.abs(second).max(axis=0)[bad][:3], k[bad][:3])
                # the term is the body's own at every point within h (its value where it is finite)
                if circ:
                    dist, _ = R.flank_distance(ds, red, g.r_bg, g.beta_bg, g.l_ag, g.l_fg) if c == 1 else (
                        R.arc_distance(ds, red, g.r_fg, 0.0, g.tau_fg) if c == 2 else
                        R.arc_distance(ds, red, g.r_ag, g.tau_ag, np.inf), None)
                else:
                    along = ds * np.cos(red - g.beta_br)
                    dist = (R.flank_distance(ds, red, g.r_br, g.beta_br, g.l_lo, g.l_ar)[0] if c == 1 else
                            R.arc_distance(ds, red, g.r_ar, 0.0, g.tau_ar) if c == 2 else
                            np.where((along >= g.r_fr) & (along <= g.r_br), np.abs(ds * np.sin(red - g.beta_br)),
                                     np.inf) if c == 3 else R.arc_distance(ds, red, g.r_fr, g.tau_lo, np.pi))
                dist = np.broadcast_to(dist, sig.shape)
                m = np.broadcast_to(ok, sig.shape)
                np.testing.assert_allclose(dist[m], np.abs(sig[m]), rtol=0, atol=1e-11)
                checked += int(ok.sum())
    assert checked > 2000


def _recording(monkeypatch):
    """Record every claim of PieceCertificate.end_lo, end_hi and bound: (cert, x, y, kind, claim)."""
    log = []
    P = T.PieceCertificate
    end_lo, end_hi, bound = P.end_lo, P.end_hi, P.bound

    def rec_lo(self, q, y):
        clear, bnd = end_lo(self, q, y)
        log.append((self, self.lo, y, np.where(clear, -np.abs(self.v_lo), bnd)))
        return clear, bnd

    def rec_hi(self, p, x):
        clear, bnd = end_hi(self, p, x)
        log.append((self, x, self.hi, np.where(clear, -np.abs(self.v_hi), bnd)))
        return clear, bnd

    def rec_bound(self, p, q, x, y):
        out = bound(self, p, q, x, y)
        log.append((self, x, y, out))
        return out

    monkeypatch.setattr(P, "end_lo", rec_lo)
    monkeypatch.setattr(P, "end_hi", rec_hi)
    monkeypatch.setattr(P, "bound", rec_bound)
    return log


def test_every_certified_stretch_holds_no_point_below_its_claim(monkeypatch):
    """Each stretch a certificate cleared (no point below its vertex's value) or bounded (no point
    below the bound) during deepest_overlap, sampled at 65 points along the piece: none is below the
    claim (1e-12 mm). Both kinds of claim are made, and finite ones often."""
    log = _recording(monkeypatch)
    for cl, psi, gc in _states(40):
        cl.deepest_overlap(psi, gc, certify=T.PieceCertificate)
    bounded = 0
    for cert, x, y, claim in log:
        sd = cert.cl._flex_points_sd if cert.flex else cert.cl._circ_points_sd
        x, y = np.broadcast_to(x, claim.shape), np.broadcast_to(y, claim.shape)
        low = np.full(claim.shape, np.inf)
        for u in np.linspace(0.0, 1.0, 65):
            t = x + u * (y - x)
            low = np.minimum(low, sd(cert.pl, *cert.cl._piece_point(cert.name, cert.grp, t)))
        finite = np.isfinite(claim)
        assert not (finite & (low < claim - 1e-12)).any(), (cert.name, (claim - low)[finite].max())
        bounded += int(finite.sum())
    assert bounded > 1000


def test_certified_searches_give_the_lipschitz_searches_results():
    """deepest_overlap with the certificates equals it without, bit for bit, on overlapping states of
    grid and random designs and on a vectorised batch of the grid designs at many ψ; the certificates
    stop searches the Lipschitz bounds alone do not (fewer point evaluations)."""
    count = {}
    orig = C.pruned_golden

    def counted(f, *args, **kw):
        key = kw.get("cert", args[-1] if len(args) > 8 else None) is not None
        def g(t):
            count[key] = count.get(key, 0) + 1
            return f(t)
        return orig(g, *args, **kw)

    R.pruned_golden = counted
    try:
        for cl, psi, gc in _states(60, seed=6):
            a = cl.deepest_overlap(psi, gc, certify=None)
            b = cl.deepest_overlap(psi, gc, certify=T.PieceCertificate)
            assert np.array_equal(a, b), (a, b)
        cl = R.Clearance(M.stack_designs(GRID))
        psi = np.linspace(-0.6, 0.6, 25)[None, :]
        _, _, gc = cl.sweep(np.broadcast_to(psi, (cl.n, psi.shape[1])))
        a = cl.deepest_overlap(psi, gc, certify=None)
        b = cl.deepest_overlap(psi, gc, certify=T.PieceCertificate)
        assert (gc < 0).sum() > 40
        np.testing.assert_array_equal(a, b)
    finally:
        R.pruned_golden = orig
    assert count[True] < 0.9 * count[False], count
