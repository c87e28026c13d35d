"""The ψ-Lipschitz bound (kernels.psi_bound) against dense samples of the clearances, and the pruned sweep
(reference.Options(prune=True), reference.pruned_sweep) against the full sweep (issue 20)."""
from __future__ import annotations

import numpy as np
import pytest

from kernels import model as M
from kernels import psi_bound as PB
from kernels import reference as R

from designs import mixed_symmetry_batch, random_designs, to_design


def three_wave_designs(seed, count):
    """Valid random 3-wave designs (cosine cam, Z_G = Z_R + 3), drawn like tests/designs.py."""
    out = []
    for des, _ in random_designs(seed, 4 * count):
        des = dict(des, waves=3, z_circ=des["z_flex"] + 3, harmonics=[])
        des.pop("neutral_radius", None)
        d = to_design(des)
        try:
            M.validate(d)
        except M.InputError:
            continue
        out.append(d)
        if len(out) == count:
            break
    assert len(out) == count
    return out


def cases():
    """(name, batch) of a few designs per model: exact cosine (with harmonics), exact ellipse,
    first-order, asymmetric (a sine term, full-turn cycle), 3 waves, an engagement off its place."""
    pick = lambda ds, idx: [ds[i] for i in idx]
    exact = [d for _, d in random_designs(21, 40)]
    harm = [d for d in exact if d.harmonics][:2] + [d for d in exact if not d.harmonics][:2]
    ell = [d for _, d in random_designs(22, 4, cam="ellipse", cam_offset=0.3)]
    fo = [d for _, d in random_designs(23, 40, kinematics="first-order")]
    fo = [d for d in fo if d.harmonics][:2] + [d for d in fo if not d.harmonics][:2]
    asym = [d.with_(harmonics=tuple(d.harmonics) + ((1, 0.0, 0.01 * float(d.module)),
                                                    (3, 0.02 * float(d.module), 0.0)))
            for d in pick(exact, (0, 1, 2))]
    fo_asym = [d.with_(harmonics=((3, 0.0, 0.03 * float(d.module)),)) for d in fo[:2]]
    shifted = [d.with_(psi_centre=0.3, cs_turn=1e-4, cs_shift_x=0.002, cs_shift_y=-0.003)
               for d in pick(exact, (3, 4))]
    return [("exact", harm), ("ellipse", ell), ("first-order", fo), ("asymmetric", asym),
            ("first-order-asymmetric", fo_asym), ("three-waves", three_wave_designs(24, 3)),
            ("shifted", shifted)]


@pytest.mark.parametrize("name,designs", cases(), ids=[c[0] for c in cases()])
def test_bound_holds_on_dense_samples(name, designs):
    """|Δh|/Δψ between neighbouring samples of 20 000 ψ over the cycle never exceeds L (global) nor
    the local constant of the interval (interval_lipschitz), for h_RG, h_GR and gap; and the bound is not
    loose by more than a factor 3 on the fastest metric of a design (the ratio is printed)."""
    batch = M.stack_designs(designs)
    period = M.cycle_period(batch)
    psi = np.linspace(-period / 2, period / 2, 20001)
    cur = R.curves(batch, psi)
    L = R.psi_lipschitz(batch)
    local = PB.interval_lipschitz(R.Clearance(batch), psi)
    dpsi = np.diff(psi)
    ratios = []
    for metric, vals in cur.items():
        rate = np.abs(np.diff(vals, axis=1)) / dpsi
        assert np.all(rate <= L[:, None] + 1e-9), (metric, (rate.max(axis=1) / L))
        assert np.all(rate <= local + 1e-9), (metric, (rate / local).max(axis=1))
        ratios.append(rate.max(axis=1) / L)
    worst = np.max(ratios, axis=0)
    print(name, "max observed / L per design:", np.round(worst, 3),
          "local/L median", np.round(np.median(local / L[:, None]), 3))
    assert np.all(worst > 1 / 3), worst


def test_series_and_first_order_speed_match_the_placement():
    """The |O′| and |ψ_t′| maxima the bound uses equal the finite-difference speeds of the placement
    (kernels.reference.Clearance.placement) to 1e-4, for both kinematics."""
    for kin in ("exact", "first-order"):
        batch = M.stack_designs([d for _, d in random_designs(31, 6, kinematics=kin)])
        cl = R.Clearance(batch)
        _, parts = PB.lipschitz_of(cl, parts=True)
        psi = np.linspace(-np.pi, np.pi, 40001)
        pl = cl.placement(np.broadcast_to(psi, (cl.n, psi.size)))
        speed = np.hypot(np.diff(pl.ox, axis=1), np.diff(pl.oy, axis=1)) / np.diff(psi)
        turn = np.abs(np.diff(pl.psi_t, axis=1)) / np.diff(psi)
        np.testing.assert_allclose(speed.max(axis=1), parts["o1"], rtol=1e-4)
        np.testing.assert_allclose(turn.max(axis=1), parts["pt1"], rtol=1e-4)


def test_speeds_at_shared_points_equal_those_at_each_designs_points(monkeypatch):
    """_speeds at points shared by every design (the four series in one stacked product,
    _shared_speeds) against the same points given per design ((n, c): each series by its own
    einsum), exact kinematics of perturbed gears with harmonics (every series with cosine and sine
    parts) and of random designs with elliptical cams: equal to 1e-13
    relative, by einsum and (BLAS_PRODUCT lowered) by BLAS."""
    from designs import perturbed_gears
    x = np.linspace(0.0, 2 * np.pi, 301)
    gears, _ = perturbed_gears(63, n=8)          # harmonics of orders 1 and 3: every series has both parts
    for batch in (gears, M.stack_designs([d for _, d in random_designs(62, 8, cam="ellipse")])):
        cl = R.Clearance(batch)
        assert cl.kin is not None
        want = PB._speeds(cl, np.broadcast_to(x, (cl.n, x.size)))
        for blas in (PB.BLAS_PRODUCT, 1):
            monkeypatch.setattr(PB, "BLAS_PRODUCT", blas)
            got = PB._speeds(cl, x)
            for g, w in zip(got, want):
                assert g.shape == w.shape == (cl.n, x.size)
                np.testing.assert_allclose(g, w, rtol=1e-13, atol=1e-13 * np.abs(w).max())


def prune_batches():
    # a few hundred designs of every model over both thresholds (benchmarks/psi_pruning.py: 10 000)
    return [M.stack_designs([d for _, d in random_designs(41, 70)]),
            M.stack_designs([d for _, d in random_designs(42, 25, cam="ellipse")]),
            M.stack_designs([d for _, d in random_designs(43, 25, kinematics="first-order")]),
            mixed_symmetry_batch(),
            M.stack_designs(three_wave_designs(44, 10))]


@pytest.mark.parametrize("thresholds", [(0.005,), (0.002, 0.02)])
def test_prune_equals_full_sweep(thresholds):
    """prune=True gives the same refined minima (to 1e-12 mm), ψ of the minima, engaged teeth and
    feasibility as prune=False, on a few hundred random designs of every model (and mirror halves,
    full-turn cycles, 3 waves)."""
    for batch in prune_batches():
        full = R.evaluate(batch, R.Options(engaged_thresholds=thresholds, prune=False))
        pr = R.evaluate(batch, R.Options(engaged_thresholds=thresholds, prune=True))
        for m in R.METRICS:
            np.testing.assert_allclose(pr[f"min_{m}"], full[f"min_{m}"], rtol=0, atol=1e-12)
        for k in full:
            if not k.startswith("min_"):
                assert np.array_equal(pr[k], full[k]), k
    cl = R.Clearance(batch)
    psi = R.sweep_grid(cl.period, 721)
    skipped = R.pruned_sweep(cl, psi, np.arange(721), thresholds)[4]
    assert all(skipped[m].mean() > 0.3 for m in R.METRICS), {m: skipped[m].mean() for m in skipped}
    deep = np.arange(0, 721, R.DEEP_STRIDE)
    assert skipped["gap"][:, deep[R.coarse_levels(deep.size)[1]]].mean() > 0.05   # deep samples too


def test_skipped_intervals_hold_no_minimum_nor_engaged_instant():
    """Where pruned_sweep skipped samples, dense samples (8 per step) of the true clearances over each
    skipped coarse interval, and the full sweep's values there, are above the reported minimum of that
    metric by PRUNE_MARGIN and, for a gap skipped as "above", at least the largest threshold; a gap
    skipped as "below" is below the smallest threshold there (full sweep and dense) and above the
    reported minimum gap; the evaluated samples are bit-identical to the full sweep's. Designs with
    and without overlap (w0 raised to make some interfere), mirror halves, full turns, 3 waves."""
    thresholds = (0.005, 0.012)
    designs = [d for _, d in random_designs(51, 6)] + three_wave_designs(52, 2)
    designs += [d.with_(harmonics=((1, 0.0, 0.01 * float(d.module)),)) for d in designs[:2]]
    designs += [d.with_(w0=1.15 * float(d.w0)) for d in designs[:4]]
    seen = dict(above=0, below=0, tips=0)
    for model in ("exact", "first-order"):
        ds = designs if model == "exact" else [d.with_(kinematics=model) for d in designs]
        for d in ds:
            cl = R.Clearance(d)
            res = R.evaluate(d, R.Options(engaged_thresholds=thresholds, prune=False))
            psi = R.sweep_grid(cl.period, 721)
            first = R.mirror_half(721)[0] if cl.symmetric[0] else 0
            cols = np.arange(first, 721)
            h_rg, h_gr, gap_c, gap_s, skipped = R.pruned_sweep(cl, psi[cols], cols, thresholds)
            vals = dict(h_rg=h_rg, h_gr=h_gr, gap=gap_c)
            full = dict(zip(R.METRICS, cl.sweep(psi[cols][None, :])))
            step = psi[1] - psi[0]
            dense = psi[cols][0] + step * np.arange(8 * (cols.size - 1) + 1) / 8
            cur = R.curves(d, dense)
            deep = np.flatnonzero(cols % R.DEEP_STRIDE == 0)
            # the coarse interval of every dense ψ strictly inside one (−1 elsewhere)
            at = np.arange(dense.size) / 8.0
            q = np.searchsorted(deep, at, side="right") - 1
            inside = (q >= 0) & (q < deep.size - 1) & ~np.isin(at, deep)
            for m in R.METRICS:
                skip = skipped[m][0]
                ok = ~skip
                assert np.array_equal(vals[m][0][ok], full[m][0][ok]), m
                floor = res[f"min_{m}"][0] + R.PRUNE_MARGIN
                kinds = [("above", vals[m][0] == np.inf)]
                if m == "gap":
                    kinds.append(("below", vals[m][0] == -np.inf))
                for kind, mask in kinds:
                    # the intervals whose fine samples were skipped this way
                    gone_iv = np.unique(np.searchsorted(deep, np.flatnonzero(mask), side="right") - 1)
                    dense_in = inside & np.isin(q, gone_iv)
                    seen[kind if m == "gap" else "tips"] += int(mask.sum())
                    if kind == "above":
                        lim = max(floor, max(thresholds)) if m == "gap" else floor
                        assert np.all(full[m][0][mask] >= lim - 1e-12), m
                        assert np.all(cur[m][0][dense_in] >= lim - 1e-12), (m, cur[m][0][dense_in].min(), lim)
                    else:
                        assert np.all(full[m][0][mask] < min(thresholds)), m
                        assert np.all(cur[m][0][dense_in] < min(thresholds)), m
                        assert np.all(cur[m][0][dense_in] >= floor - 1e-12), (cur[m][0][dense_in].min(), floor)
    print(seen)
    assert min(seen.values()) > 0, seen


def test_shared_motion_bound_is_the_per_design_bound_or_above_by_little():
    """lipschitz_of computes the speeds once per distinct motion and, where designs share one,
    interpolates max F between NODES values of D (a maximum of lines in D, convex: the chord is above
    it): on a grid over the profile shifts at three w0 (three motions, 75 designs each) L is never
    below the bound of each design computed alone (its own motion, exact max F) and at most 0.5 %
    above it."""
    xr, xg, w = np.meshgrid(np.linspace(-0.2, 1.2, 5), np.linspace(-0.2, 1.4, 5), [0.17, 0.2, 0.23],
                            indexing="ij")
    for kin in ("exact", "first-order"):
        batch = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=np.repeat(xr.ravel(), 3),
                         x_circ=np.repeat(xg.ravel(), 3), w0=np.repeat(w.ravel(), 3), kinematics=kin)
        shared = PB.lipschitz_of(R.Clearance(batch))
        alone = np.array([PB.lipschitz_of(R.Clearance(M.take_designs(batch, slice(i, i + 1))))[0]
                          for i in range(0, M.batch_size(batch), 7)])
        ratio = shared[::7] / alone
        assert np.all(ratio >= 1 - 1e-12) and np.all(ratio <= 1.005), (kin, ratio.min(), ratio.max())


@pytest.mark.parametrize("kinematics", ["exact", "first-order"])
def test_a_coarser_grid_still_bounds_the_dense_maximum(kinematics):
    """motion_grid by hand (2048 points up to 256 motions, then halved to 1024 at least); and L on
    that coarsest grid (1024 points, the rigour term h/2 · Λ larger) is still at least the maximum
    of F on a grid 32 times finer, on random designs, and at most 2 % above it (about 0.5 % under
    exact kinematics, 1.3 % under first-order)."""
    assert [PB.motion_grid(u) for u in (1, 256, 257, 2048, 100000)] == [2048, 2048, 1024, 1024, 1024]
    d = M.stack_designs([x for _, x in random_designs(17, 12, kinematics=kinematics)])
    cl = R.Clearance(d)
    coarse = PB.lipschitz_of(cl, grid=1024)
    fine, parts = PB.lipschitz_of(cl, grid=32768, parts=True)
    dense_max = fine - parts["extra"]
    assert np.all(coarse >= dense_max) and np.all(coarse <= 1.02 * dense_max), (coarse / dense_max)


def test_max_speed_is_each_motions_chord_of_the_envelope():
    """_max_speed, vectorised over the motions (the lines that can be largest kept, np.interp
    written out), against the plain formulation it replaces (per motion: np.linspace nodes, max over
    every line, np.interp; a motion of at most EXACT_SHARED designs: each one's max F exactly): equal
    bit for bit on random speeds with motions of one design, of a few, of equal D, of narrow and of
    wide D ranges; and never below the exact max F of a design (to rounding)."""
    rng = np.random.default_rng(7)
    u, grid = 30, 512
    psi = np.linspace(0, 2 * np.pi, grid, endpoint=False)
    o1 = 1 + 0.3 * rng.random((u, 1)) * np.cos(psi + rng.random((u, 1)) * 6) + 0.01 * rng.random((u, grid))
    pt1 = 0.02 + 0.01 * rng.random((u, 1)) * np.sin(2 * psi + rng.random((u, 1)) * 6)
    label = np.concatenate([rng.integers(0, u - 4, 2000), [u - 3, u - 2, u - 2, u - 1, u - 1, u - 1],
                            np.full(PB.EXACT_SHARED, u - 4)])
    dist = 40 + rng.random(label.size) * np.where(label % 3 == 0, 20.0, 0.2)    # wide and narrow ranges
    dist[label == u - 1] = 41.5                                                   # one D for the motion
    plain = np.empty(label.size)
    for m in range(u):
        rows = np.flatnonzero(label == m)
        if rows.size <= PB.EXACT_SHARED:
            plain[rows] = (o1[m] + dist[rows, None] * pt1[m]).max(axis=1)
        elif rows.size:
            nodes = np.linspace(dist[rows].min(), dist[rows].max(), PB.NODES)
            f = (o1[m][None, :] + nodes[:, None] * pt1[m][None, :]).max(axis=1)
            plain[rows] = np.interp(dist[rows], nodes, f)
    fast = PB._max_speed(o1, pt1, label, dist)
    assert np.array_equal(fast, plain), np.abs(fast - plain).max()
    exact = (o1[label] + dist[:, None] * pt1[label]).max(axis=1)
    assert np.all(fast >= exact * (1 - 1e-15))
    o_k, p_k = PB._envelope_lines(o1, pt1, np.full(u, 40.0), np.full(u, 40.2))
    assert o_k.shape[1] < grid


def interfering_designs(seed, count):
    """Random exact-kinematics designs with w0 raised by 15 % (most of them interfere over part of
    their cycle)."""
    return [d.with_(w0=1.15 * float(d.w0)) for _, d in random_designs(seed, count)]


def test_deep_ceiling_keeps_every_deepened_sample_below_it():
    """pruned_sweep's deepened coarse samples (searched from reference.deep_ceiling's T) are the
    deepened samples of the full sweep wherever those are below T or the bodies are apart, and T
    elsewhere (min(deepened, T)), but for those its second level skips (+inf: their full values at
    least the lowest + PRUNE_MARGIN): the lowest of them and every comparison among the samples below
    T are the full sweep's."""
    batch = M.stack_designs(interfering_designs(61, 24))
    cl = R.Clearance(batch)
    psi = R.sweep_grid(cl.period, 721)
    first = R.mirror_half(721)[0]
    assert cl.symmetric.all()
    cols = np.arange(first, 721)
    deep = cols[cols % R.DEEP_STRIDE == 0]
    grid = np.broadcast_to(psi[deep], (cl.n, deep.size))
    gap_c = cl.sweep(grid)[2]
    full = cl.deepen(grid, gap_c)
    lip = PB.lipschitz_of(cl)
    step = psi[1] - psi[0]
    ceiling = gap_c.min(axis=1) + R.PRUNE_MARGIN + lip * R.DEEP_STRIDE * step
    pruned = R.pruned_sweep(cl, psi[cols], cols, (0.005,), lip, step)[3][:, deep - first]
    # the deep samples the coarse pass's second level skipped (+inf) are above the lowest one
    skipped = np.isinf(pruned)
    assert np.all(full[skipped] >= (full.min(axis=1) + R.PRUNE_MARGIN)[:, None].repeat(deep.size, 1)[skipped])
    below = full < ceiling[:, None]
    clipped = ~below & (gap_c < 0) & ~skipped       # searched: the samples where the bodies overlap
    kept = ~clipped & ~skipped
    assert np.array_equal(pruned[kept], full[kept])
    assert np.array_equal(pruned[clipped], np.broadcast_to(ceiling[:, None], full.shape)[clipped])
    assert np.array_equal(pruned.min(axis=1), full.min(axis=1))
    assert clipped.sum() > 0.3 * (gap_c < 0).sum(), (clipped.sum(), (gap_c < 0).sum())


def test_golden_section_ceilings_and_stop_change_no_value():
    """reference.golden_section of the gap with ``lip`` (each deepest-overlap search started from a
    ceiling) gives bit for bit the result of plain calls; with ``best`` too, an element runs to the
    same result or stops (+inf), and where it stops dense samples (400 per bracket) of the gap over
    its bracket are not below best + PRUNE_MARGIN (to the search's error, 1e-9 mm)."""
    batch = M.stack_designs(interfering_designs(62, 12))
    cl = R.Clearance(batch)
    lip = PB.lipschitz_of(cl)[:, None]
    psi = R.sweep_grid(cl.period, 721)
    hw = R.DEEP_STRIDE * (psi[1] - psi[0])
    centre = psi[360 + R.DEEP_STRIDE * np.arange(0, 60, 3)][None, :] + 0 * lip     # (n, 20)
    iters = R.golden_iterations(psi[1] - psi[0], 1e-6)
    x0, f0 = R.golden_section(cl.metric("gap"), centre - hw, centre + hw, iters=iters)
    x1, f1 = R.golden_section(cl.gap, centre - hw, centre + hw, iters=iters, lip=lip)
    assert np.array_equal(x0, x1) and np.array_equal(f0, f1)
    # best: the lowest result of each design, raised by 0, 2 and 20 µm in turn
    stops = 0
    for raise_ in (0.0, 0.002, 0.02):
        best = f0.min(axis=1, keepdims=True) + raise_
        x2, f2 = R.golden_section(cl.gap, centre - hw, centre + hw, iters=iters, lip=lip, best=best)
        ran = np.isfinite(f2)
        assert np.array_equal(x2[ran], x0[ran]) and np.array_equal(f2[ran], f0[ran])
        rows, cc = np.nonzero(~ran)
        stops += rows.size
        t = np.linspace(-1.0, 1.0, 400)
        dense = cl.take(rows).gap(centre[rows, cc][:, None] + hw * t[None, :])
        assert np.all(dense.min(axis=1) >= best[rows, 0] + R.PRUNE_MARGIN - 1e-9)
        assert ran.sum() > 0
    assert stops > 20, stops


@pytest.mark.parametrize("thresholds", [(), (0.0005,)])
def test_group_pruning_skips_only_what_no_groups_least_needs(thresholds):
    """pruned_sweep with ``group`` (the engagements of two interfering gears, 84 rows each, 241 ψ):
    it skips every sample the per-row rule skips and more; the samples it evaluates are the full
    sweep's bit for bit; dense samples (8 per step) of the true clearances over each interval whose
    fine samples only the group rule skips are above the group's least reported value of that metric
    by PRUNE_MARGIN (and a gap skipped "above" at least the largest threshold, one skipped "below"
    below the smallest); evaluate's per-group least values, their ψ and every row's engaged teeth are
    those of group_size 1; the coarse pass's second level skips deep samples, more of them grouped.
    (No threshold, as kernels.teeth.gear_options, and one of 0.5 µm.)"""
    from dataclasses import replace

    from kernels import teeth as T
    from designs import two_eccentric_gears
    rows, opts = two_eccentric_gears(77)
    opts = replace(opts, psi_samples=241, engaged_thresholds=thresholds)
    cl = R.Clearance(rows)
    assert not cl.symmetric.any()             # the whole sweep (eccentric splines): one kind of row
    psi = R.sweep_grid(cl.period, opts.psi_samples)
    cols = np.arange(psi.size)
    group = R.group_labels(opts.group_size, cl.n)
    alone = R.pruned_sweep(cl, psi, cols, thresholds)
    grouped = R.pruned_sweep(cl, psi, cols, thresholds, group=group)
    full = dict(zip(R.METRICS, cl.sweep(psi[None, :])))
    res = R.evaluate(rows, opts)
    plain = R.evaluate(rows, replace(opts, group_size=1))
    reduce = lambda out: T.reduce_rows(out, 2, 42, 2)
    want, got = reduce(plain), reduce(res)
    for k in want:
        np.testing.assert_array_equal(got[k], want[k], err_msg=k)
    np.testing.assert_array_equal(res["engaged_teeth"], plain["engaged_teeth"])
    step = psi[1] - psi[0]
    dense = psi[0] + step * np.arange(8 * (psi.size - 1) + 1) / 8
    cur = R.curves(rows, dense)
    deep = np.flatnonzero(cols % R.DEEP_STRIDE == 0)
    at = np.arange(dense.size) / 8.0
    q = np.searchsorted(deep, at, side="right") - 1                 # the coarse interval of a dense ψ
    inside = (q >= 0) & (q < deep.size - 1) & ~np.isin(at, deep)
    extra = 0
    for i, m in enumerate(R.METRICS):
        vals, skip, skip_alone = grouped[i], grouped[4][m], alone[4][m]
        assert np.all(skip >= skip_alone), m
        ok = ~skip
        assert np.array_equal(vals[ok], full[m][ok]), m
        least = want[f"min_{m}"].repeat(84)                             # each row's group's least
        floor = least + R.PRUNE_MARGIN
        only = skip & ~skip_alone
        extra += int(only.sum())
        for r in np.flatnonzero(only.any(axis=1)):
            for sign in (np.inf, -np.inf):
                mask = only[r] & (vals[r] == sign)
                if not mask.any():
                    continue
                gone = np.unique(np.searchsorted(deep, np.flatnonzero(mask), side="right") - 1)
                d = cur[m][r][inside & np.isin(q, gone)]
                assert np.all(full[m][r][mask] >= floor[r] - 1e-12), (m, r)
                assert np.all(d >= floor[r] - 1e-12), (m, r, d.min(), floor[r])
                if m == "gap" and sign > 0 and thresholds:
                    assert np.all(d >= max(thresholds) - 1e-12), (r, d.min())
                if sign < 0:
                    assert np.all(d < min(thresholds)), (r, d.max())
    # (a threshold keeps most gap samples below it: the corner clearances' few then)
    assert extra > (0.01 * cl.n * psi.size if not thresholds else 20), extra
    # the coarse pass's second level skips deep samples too (coarse_levels), the group's more
    if not thresholds:
        odd = deep[R.coarse_levels(deep.size)[1]]
        d_alone, d_group = alone[4]["h_rg"][:, odd], grouped[4]["h_rg"][:, odd]
        assert np.all(d_group >= d_alone) and d_group.sum() > d_alone.sum() > 0, (d_alone.sum(), d_group.sum())
