"""Prototype of a certificate for the deepest-overlap searches (an experiment, not product code):
every Clearance.deepest_overlap call of reference.evaluate on COUNT designs of the 201 x 201 x 13
benchmark grid is recorded and replayed row by row as the kernels search (the 20 pieces in turn,
pruned_golden), counting point evaluations, then replayed with a covering walk in front of each
piece's search.

The certificate: for any point q on the boundary of the other body and every point y,
sd(y) ≥ −|y − q| (inside, sd = −dist(y, boundary) ≥ −|y − q|; outside, sd ≥ 0). A point of a piece
inside the other body, with its witness q (the foot of the nearest feature of sd_circ / sd_flex:
flank normal, corner, arc), certifies f ≥ best over the part of the piece inside the disk
|y − q| ≤ −best (found along the tangent, shrunk by the piece's curvature κ s²/2); a point outside
certifies f − best of arc length (Lipschitz). The walk goes from the piece's lower end, one point
per step, and drops the piece when it reaches the other end (or the rest's Lipschitz bound is ≥
best); a point below best, or CAP points, gives up, and the piece is searched whole as now (so the
result is the kernels' search's, but where a dropped piece's golden result would have been below
best by rounding). Prints point evaluations per call (now, with the walk), the walk's geometry
points (frame transforms, witnesses, tangents: in a kernel they would come with the evaluation),
and the largest difference from Clearance.deepest_overlap.

    .venv/bin/python benchmarks/deep_search_witness.py [COUNT] [CAP]
"""
import collections
import math
import os
import sys
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [HERE, os.path.join(HERE, "..")]
import numpy as np
from kernels import reference as R
from deep_search_record import record
n = int(sys.argv[1]) if len(sys.argv) > 1 else 40
batch, rec = record(n)
f0 = R.Clearance.deepest_overlap
M = R.PRUNE_MARGIN
CAP = int(sys.argv[2]) if len(sys.argv) > 2 else 24
ORDER = ["flex_inv", "flex_arc", "flex_line", "circ_inv", "circ_arc"]

def witness_circ(d, th, g):
    """A boundary point of the circular spline (polar, its frame) nearest to (d, th): sd_circ's feature."""
    p = g["pitch_g"]; j = round(th / p); s = 1.0 if th - p * j >= 0 else -1.0
    a = abs(th - p * j)
    cands = []
    dist, delta = R.flank_distance(np.array(d), np.array(a), g["r_bg"], g["beta_bg"], g["l_ag"], g["l_fg"])
    if np.isfinite(dist):
        l_d = math.sqrt(max((d - g["r_bg"]) * (d + g["r_bg"]), 0.0))
        l_foot = l_d - g["r_bg"] * float(delta)
        rr, half = R.involute_polar(np.array(l_foot / g["r_bg"]), g["r_bg"], g["beta_bg"])
        cands.append((float(dist), float(rr), float(half)))
    cands.append((float(R.point_distance(d, a, g["r_ag"], g["tau_ag"])), g["r_ag"], g["tau_ag"]))
    cands.append((float(R.point_distance(d, a, g["r_fg"], g["tau_fg"])), g["r_fg"], g["tau_fg"]))
    if a <= g["tau_fg"]: cands.append((abs(d - g["r_fg"]), g["r_fg"], a))
    if a >= g["tau_ag"]: cands.append((abs(d - g["r_ag"]), g["r_ag"], a))
    dist, r, ang = min(cands)
    return r, p * j + s * ang, dist

def witness_flex(d, ph, g):
    s = 1.0 if ph >= 0 else -1.0
    a = abs(ph)
    cands = []
    dist, delta = R.flank_distance(np.array(d), np.array(a), g["r_br"], g["beta_br"], g["l_lo"], g["l_ar"])
    if np.isfinite(dist):
        l_d = math.sqrt(max((d - g["r_br"]) * (d + g["r_br"]), 0.0))
        l_foot = l_d - g["r_br"] * float(delta)
        rr, half = R.involute_polar(np.array(l_foot / g["r_br"]), g["r_br"], g["beta_br"])
        cands.append((float(dist), float(rr), float(half)))
    cands.append((float(R.point_distance(d, a, g["r_ar"], g["tau_ar"])), g["r_ar"], g["tau_ar"]))
    cands.append((float(R.point_distance(d, a, g["r_lo"], g["tau_lo"])), g["r_lo"], g["tau_lo"]))
    if a <= g["tau_ar"]: cands.append((abs(d - g["r_ar"]), g["r_ar"], a))
    if g["r_br"] > g["r_fr"]:
        along = d * math.cos(a - g["beta_br"]); across = abs(d * math.sin(a - g["beta_br"]))
        if g["r_fr"] <= along <= g["r_br"]:
            cands.append((across, math.hypot(along, 0.0), g["beta_br"]))
    cands.append((float(R.point_distance(d, a, g["r_fr"], g["tau_lo"])), g["r_fr"], g["tau_lo"]))
    if a >= g["tau_lo"]: cands.append((abs(d - g["r_fr"]), g["r_fr"], a))
    dist, r, ang = min(cands)
    return r, s * ang, dist

GEO = ["r_bg", "beta_bg", "l_ag", "l_fg", "r_ag", "tau_ag", "r_fg", "tau_fg", "pitch_g",
       "r_br", "beta_br", "l_lo", "l_ar", "r_ar", "tau_ar", "r_lo", "tau_lo", "r_fr"]

def run_row(cl, psi, start, certify):
    """One row (cl.n == 1): (result, sd evaluations, geometry points)."""
    pl = cl.placement(psi)
    verts = cl.outline_vertices(pl)
    ang = R._outline_end_angles(cl.g)
    ends = cl._circ_points_sd(pl, np.broadcast_to(cl._ex(cl.g.r_ag), ang.shape), ang)
    table = np.concatenate([verts, ends], -1)[0, 0]
    g = {k: float(np.ravel(getattr(cl.g, k))[0]) for k in GEO}
    best = min(float(start) if start is not None else math.inf, float(table.min()))
    groups = cl.outline_pieces()
    fr, fa = R.flex_outline_corners(cl.g)[:2]
    cr, ca = R.circ_outline_corners(cl.g)[:2]
    vpol = [(float(np.ravel(fr)[k]), float(np.ravel(fa)[k])) for k in range(8)] + \
           [(float(np.ravel(cr)[k]), float(np.ravel(ca)[k])) for k in range(12)]
    wit = {}
    if certify:
        for k in range(20):
            if table[k] < 0.0:
                if k < 8:
                    d, th = R.flex_to_circ(np.array(vpol[k][0]), np.array(vpol[k][1]), pl, cl.r_m)
                    wit[k] = witness_circ(float(np.ravel(d)[0]), float(np.ravel(th)[0]), g)
                else:
                    d, th = R.circ_to_flex(np.array(vpol[k][0]), np.array(vpol[k][1]), pl, cl.r_m)
                    wit[k] = witness_flex(float(np.ravel(d)[0]), float(np.ravel(th)[0]), g)
    evals = 0; geo = 0
    for name in ORDER:
        grp = groups[name]
        lo_all = np.ravel(np.broadcast_to(grp["lo"], (1, 1, grp["lo"].shape[-1])))
        hi_all = np.ravel(np.broadcast_to(grp["hi"], (1, 1, grp["lo"].shape[-1])))
        sc_all, sl_all = cl.piece_metric(grp, name)
        sc_all = np.ravel(np.broadcast_to(sc_all, (1, 1, lo_all.size))); sl_all = np.ravel(np.broadcast_to(sl_all, (1, 1, lo_all.size)))
        i_lo, i_hi = R.VERTEX_ENDS[name]
        flex = name.startswith("flex")
        sd = cl._flex_points_sd if flex else cl._circ_points_sd
        for c in range(lo_all.size):
            lo, hi, sc, sl = float(lo_all[c]), float(hi_all[c]), float(sc_all[c]), float(sl_all[c])
            if not hi > lo:
                continue
            fa_, fb_ = float(table[i_lo[c]]), float(table[i_hi[c]])
            sub = {k: (np.ravel(np.broadcast_to(v, (1, 1, lo_all.size)))[c:c + 1].reshape(1, 1, 1) if np.ndim(v) == 3 else (np.ravel(v)[c:c + 1] if np.ndim(v) else v)) for k, v in grp.items()}
            def point(t):
                return cl._piece_point(name, sub, np.array([[[t]]]))
            def f(t):
                r, a = point(t)
                return float(sd(pl, r, a)[0, 0, 0])
            if R.lipschitz_bound(lo, hi, fa_, fb_, sc, sl) >= best + M:
                continue
            if certify and best < 0.0:
                # the covering walk from the lower end: each point certifies (f >= best) the part of
                # the piece inside the disk |y - q| <= -best about its witness q (inside the other
                # body) or within f - best of it (outside); a point below best, or 12 points, give up
                R_ = -best
                def frame_xy(t):
                    r, a = point(t)
                    if flex:
                        d, th = R.flex_to_circ(r, a, pl, cl.r_m)
                    else:
                        d, th = R.circ_to_flex(r, a, pl, cl.r_m)
                    d, th = float(np.ravel(d)[0]), float(np.ravel(th)[0])
                    return d, th, np.array([-d * math.sin(th), d * math.cos(th)])
                def wit_of(d, th):
                    return witness_circ(d, th, g) if flex else witness_flex(d, th, g)
                def dsdt(t):
                    return sc + 2.0 * sl * t
                def kappa(t0, t1):
                    if name.endswith("inv"):
                        rb = g["r_br"] if flex else g["r_bg"]
                        return 1.0 / (rb * max(min(t0, t1), 1e-12))
                    if name.endswith("arc"):
                        return 1.0 / sc
                    return 0.0
                t_c, f_c = lo, fa_
                ok = False
                for it in range(CAP):
                    if f_c < best:
                        break
                    if R.lipschitz_bound(t_c, hi, f_c, fb_, sc, sl) >= best:
                        ok = True; break
                    d, th, P = frame_xy(t_c); geo += 1
                    step_s = f_c - best                           # Lipschitz: within f_c - best
                    if f_c < 0.0:
                        wr, wa, _ = wit_of(d, th)
                        Q = np.array([-wr * math.sin(wa), wr * math.cos(wa)])
                        eps = 1e-7 * (hi - lo)
                        _, _, P2 = frame_xy(min(t_c + eps, hi)); geo += 1
                        T = (P2 - P) / np.linalg.norm(P2 - P)
                        bb = float((P - Q) @ T); cc2 = float((P - Q) @ (P - Q))
                        disc = bb * bb + R_ * R_ - cc2
                        if disc > 0:
                            sdisk = -bb + math.sqrt(disc)
                            for _ in range(3):                     # curvature: R - kappa s^2 / 2
                                dt = sdisk / dsdt(t_c)
                                k_ = kappa(t_c, min(t_c + dt, hi))
                                Rk = R_ - 0.5 * k_ * sdisk * sdisk
                                disc2 = bb * bb + Rk * Rk - cc2
                                sdisk = (-bb + math.sqrt(disc2)) if disc2 > 0 and Rk > 0 else 0.0
                            step_s = max(step_s, sdisk)
                    # arc length -> parameter (ds/dt grows with t for an involute: the far end's rate)
                    dt = step_s / dsdt(t_c)
                    dt = step_s / max(dsdt(t_c), dsdt(min(t_c + dt, hi)))
                    t_n = t_c + dt
                    if t_n >= hi:
                        ok = True; break
                    f_n = f(t_n); evals += 1
                    t_c, f_c = t_n, f_n
                if ok:
                    continue
            # the original search of the whole piece
            a, b, fa, fb = lo, hi, fa_, fb_
            cc = b - R.GOLDEN * (b - a); d_ = a + R.GOLDEN * (b - a)
            fc, fd = f(cc), f(d_); evals += 2
            def low():
                return min(R.lipschitz_bound(a, cc, fa, fc, sc, sl), R.lipschitz_bound(cc, d_, fc, fd, sc, sl),
                           R.lipschitz_bound(d_, b, fd, fb, sc, sl))
            alive = low() < best + M
            for step in range(R.DEEP_ITERATIONS):
                if not alive: break
                left = fc <= fd
                if step == R.DEEP_ITERATIONS - 1:
                    if left: b = d_
                    else: a = cc
                    break
                if left:
                    b, fb = d_, fd; d_, fd = cc, fc; cc = b - R.GOLDEN * (b - a); fc = f(cc)
                else:
                    a, fa = cc, fc; cc, fc = d_, fd; d_ = a + R.GOLDEN * (b - a); fd = f(d_)
                evals += 1
                alive = low() < best + M
            if alive:
                best = min(best, f(0.5 * (a + b))); evals += 1
    return best, evals, geo

stats = collections.defaultdict(lambda: np.zeros(6))
worst = collections.defaultdict(float)
for st, cl, psi, start in rec:
    for i in range(cl.n):
        c1 = cl.take(np.array([i]))
        s = None if start is None else start[i, 0]
        ref = float(f0(c1, psi[i:i + 1], None if s is None else np.array([[s]]))[0, 0])
        b0, e0, _ = run_row(c1, psi[i:i + 1], s, False)
        b1, e1, g1 = run_row(c1, psi[i:i + 1], s, True)
        stats[st] += [1, e0, e1, g1, b0 == ref, 0]
        worst[st] = max(worst[st], abs(b1 - ref))
for st, v in stats.items():
    print(f"{st:7s} calls {int(v[0]):6d}  evals/call now {v[1] / v[0]:6.1f}  certified {v[2] / v[0]:6.1f}  geometry points/call {v[3] / v[0]:6.1f}"
          f"  replay = reference {int(v[4])}/{int(v[0])}  max |certified - reference| {worst[st]:.2e} mm")
