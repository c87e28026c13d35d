"""Where the deepest-overlap searches spend their point evaluations (an experiment, not a figure of
the table): every Clearance.deepest_overlap call of reference.evaluate on COUNT designs of the
201 x 201 x 13 benchmark grid is recorded (by stage: the sweep's deep samples, the gap's
refinement, the rest) and run again as the kernels run it (kernels/warp/deep.py: the 20 pieces in
turn, best lowered after each piece, pruned_golden's bounds), counting per piece how often it is
searched past its end-point bound, its evaluations, and how often it runs all DEEP_ITERATIONS steps.
The results equal Clearance.deepest_overlap's (printed: max |d|). Slow (pure NumPy, the pieces in
turn): about 2.5 s per design.

    .venv/bin/python benchmarks/deep_search_profile.py [COUNT]
"""
import collections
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
ORDER = ["flex_inv", "flex_arc", "flex_line", "circ_inv", "circ_arc"]
def tables(cl, psi):
    pl = cl.placement(psi)
    verts = cl.outline_vertices(pl)
    ang = R._outline_end_angles(cl.g)
    ends = cl._circ_points_sd(pl, np.broadcast_to(cl._ex(cl.g.r_ag), ang.shape), ang)
    table = np.concatenate([verts, ends], -1)[:, 0]
    groups = cl.outline_pieces()
    cols = dict(lo=[], hi=[], sc=[], sl=[], flo=[], fhi=[])
    spans = []
    k0 = 0
    for name in ORDER:
        grp = groups[name]
        lo = np.broadcast_to(grp["lo"], (cl.n, 1, grp["lo"].shape[-1]))[:, 0]
        hi = np.broadcast_to(grp["hi"], (cl.n, 1, grp["lo"].shape[-1]))[:, 0]
        sc, sl = cl.piece_metric(grp, name)
        i_lo, i_hi = R.VERTEX_ENDS[name]
        cols["lo"].append(lo); cols["hi"].append(hi)
        cols["sc"].append(np.broadcast_to(sc, (cl.n, 1, lo.shape[-1]))[:, 0]); cols["sl"].append(np.broadcast_to(sl, (cl.n, 1, lo.shape[-1]))[:, 0])
        cols["flo"].append(table[:, i_lo]); cols["fhi"].append(table[:, i_hi])
        spans.append((name, k0, k0 + lo.shape[-1])); k0 += lo.shape[-1]
    T = {k: np.concatenate(v, -1) for k, v in cols.items()}
    def ev(t):   # t (n, 20) -> sd (n, 20)
        out = np.empty_like(t)
        for name, a, b in spans:
            grp = {k: (v if np.ndim(v) < 3 else v) for k, v in groups[name].items()}
            sd = cl._flex_points_sd if name.startswith("flex") else cl._circ_points_sd
            r, ang = cl._piece_point(name, grp, t[:, None, a:b])
            out[:, a:b] = sd(pl, r, ang)[:, 0]
        return out
    return table, T, ev
def simulate(cl, psi, start, mode):
    table, T, ev = tables(cl, psi)
    nn = cl.n
    best = np.minimum(start[:, 0] if start is not None else np.inf, table.min(-1))
    best0 = best.copy()
    lb0 = R.lipschitz_bound(T["lo"], T["hi"], T["flo"], T["fhi"], T["sc"], T["sl"])
    order = np.argsort(lb0, axis=1, kind="stable") if mode.startswith("sorted") else np.tile(np.arange(20), (nn, 1))
    upd = mode.endswith("+all")
    count = np.zeros(nn); pieces = np.zeros(nn)
    per = np.zeros((20, 2))
    res_min = best.copy()
    I = np.arange(nn)
    for r in range(20):
        p = order[:, r]
        lo, hi, sc, sl, fa, fb = (T[k][I, p] for k in ("lo", "hi", "sc", "sl", "flo", "fhi"))
        def f(t):
            tt = np.zeros((nn, 20)); tt[I, p] = t
            return ev(tt)[I, p]
        M = R.PRUNE_MARGIN
        alive = (hi > lo) & (R.lipschitz_bound(lo, hi, fa, fb, sc, sl) < best + M)
        pieces += alive
        c0 = count.copy()
        a, b = lo.copy(), hi.copy()
        c = b - R.GOLDEN * (b - a); d = a + R.GOLDEN * (b - a)
        fc, fd = f(c), f(d); count += 2 * alive
        if upd: best = np.where(alive, np.minimum(best, np.minimum(fc, fd)), best)
        def low():
            return np.minimum(np.minimum(R.lipschitz_bound(a, c, fa, fc, sc, sl), R.lipschitz_bound(c, d, fc, fd, sc, sl)), R.lipschitz_bound(d, b, fd, fb, sc, sl))
        alive &= low() < best + M
        for step in range(R.DEEP_ITERATIONS):
            left = fc <= fd
            b_new = np.where(left, d, b); a_new = np.where(left, a, c)
            if step == R.DEEP_ITERATIONS - 1:
                a, b = np.where(alive, a_new, a), np.where(alive, b_new, b); break
            fb = np.where(alive & left, fd, fb); fa = np.where(alive & ~left, fc, fa)
            d_new = np.where(left, c, a_new + R.GOLDEN * (b_new - a_new)); c_new = np.where(left, b_new - R.GOLDEN * (b_new - a_new), d)
            fnew = f(np.where(left, c_new, d_new)); count += alive
            if upd: best = np.where(alive, np.minimum(best, fnew), best)
            fc_new, fd_new = np.where(left, fnew, fd), np.where(left, fc, fnew)
            a, b = np.where(alive, a_new, a), np.where(alive, b_new, b)
            c, d = np.where(alive, c_new, c), np.where(alive, d_new, d)
            fc, fd = np.where(alive, fc_new, fc), np.where(alive, fd_new, fd)
            alive &= low() < best + M
        fm = f(0.5 * (a + b)); count += alive
        best = np.where(alive, np.minimum(best, fm), best)
        if mode == 'kernel' and r == 19:
            LOWER[st_now[0]].append(best < best0)
        if mode == 'kernel':
            PER[st_now[0]][r, 0] += np.sum(count > c0); PER[st_now[0]][r, 1] += np.sum(count - c0); PER[st_now[0]][r, 2] += np.sum(alive)
    return best, count, pieces
PER = collections.defaultdict(lambda: np.zeros((20, 3)))
st_now = ['']
LOWER = collections.defaultdict(list)
stats = collections.defaultdict(lambda: collections.defaultdict(list))
for st, cl, psi, start in rec:
    if cl.n == 0: continue
    st_now[0] = st
    base = f0(cl, psi, start)[:, 0]          # Clearance.deepest_overlap itself
    for mode in ("kernel", "sorted"):        # sorted: the pieces in order of their end-point bound
        b, c, p = simulate(cl, psi, start, mode)
        stats[st][mode].append((c, p, np.abs(b - base)))
for st, d in stats.items():
    for mode, lst in d.items():
        c = np.concatenate([x[0] for x in lst]); p = np.concatenate([x[1] for x in lst]); e = np.concatenate([x[2] for x in lst])
        print(f"{st:8s} {mode:11s} calls {c.size:7d} evals/call {c.mean():6.1f} pieces/call {p.mean():5.2f} max|d| {e.max():.2e}")

names = ["fl+", "fl-", "ftip", "froot+", "froot-", "fline+", "fline-"] + [f"cfl{j}{s}" for j in (-1, 0, 1) for s in "+-"] + ["croot-1", "croot0", "croot1", "ctip-1.5", "ctip-.5", "ctip+.5", "ctip+1.5"]
for st, P in PER.items():
    calls = sum(len(x[0]) for x in stats[st]["kernel"])
    low = np.concatenate(LOWER[st])
    print(st, "calls", calls, f"; result below the start and every vertex in {low.mean():.1%} of them")
    for p in range(20):
        print(f"  {names[p]:9s} searched {P[p,0]/calls:5.2f} evals/call {P[p,1]/calls:6.2f}  ran to the end {P[p,2]/calls:5.2f}")
