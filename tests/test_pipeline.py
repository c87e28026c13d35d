"""kernels.pipeline, the kernels' host side written once: the option checks (both dialects go through
them), the launch plan against the reference's own formulas, the result columns against
reference.evaluate's keys, the block driver's order, and the OpenCL program's source files."""
import math
import re

import numpy as np
import pytest

from kernels import model as M
from kernels import opencl_kernels as CK
from kernels import pipeline as P
from kernels import reference as R
from kernels import warp_kernels as WK

from designs import mixed_symmetry_batch, shared_motion_batch


BAD_OPTIONS = [(dict(psi_samples=1), "psi_samples"), (dict(psi_samples=0), "psi_samples"),
               (dict(refine_candidates=0), "refine_candidates"), (dict(refine_candidates=4), "refine_candidates"),
               (dict(psi_tol=0.0), "psi_tol"), (dict(psi_tol=math.nan), "psi_tol"),
               (dict(group_size=0), "group_size"), (dict(group_size=2.5), "group_size"),
               (dict(group_size=True), "group_size")]


@pytest.mark.parametrize("kw, name", BAD_OPTIONS)
def test_check_options_names_the_option(kw, name):
    with pytest.raises(ValueError, match=name):
        P.check_options(R.Options(**kw))


@pytest.mark.parametrize("kw, name", BAD_OPTIONS)
@pytest.mark.parametrize("dialect", [WK, CK])
def test_both_dialects_check_the_options_before_any_work(dialect, kw, name):
    """evaluate of either dialect refuses the options before it builds or finds a device."""
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.75, w0=0.2)
    with pytest.raises(ValueError, match=name):
        dialect.evaluate(d, R.Options(**kw))


def test_check_options_defaults_and_the_psi_samples_rule():
    assert P.check_options(None) == R.Options()
    assert P.check_options(None).psi_samples == 721            # the one default: reference.Options
    assert P.check_psi_samples(P.MIN_PSI_SAMPLES) == 2
    with pytest.raises(ValueError, match="n_psi"):
        P.check_psi_samples(1, "n_psi")


def test_row_groups_and_their_runs_by_hand():
    """Groups of g consecutive rows (None for g = 1 or without pruning), and a block's runs of equal
    groups, also where wave order splits a group into several runs."""
    d = M.Design(z_flex=40, z_circ=42, module=0.5, x_flex=np.zeros(7), x_circ=0.5, w0=0.5)
    assert P.row_groups(d, R.Options()) is None
    assert P.row_groups(d, R.Options(group_size=3, prune=False)) is None
    np.testing.assert_array_equal(P.row_groups(d, R.Options(group_size=3)), [0, 0, 0, 1, 1, 1, 2])
    first, run = R.group_runs(np.array([0, 0, 1, 1, 1, 0]))
    np.testing.assert_array_equal(first, [0, 2, 5, 6])
    np.testing.assert_array_equal(run, [0, 0, 1, 1, 1, 2])
    assert first.dtype == run.dtype == np.int32
    assert R.group_runs(None) is None and R.group_runs(np.zeros(0, int)) is None
    assert P.block_runs(d, R.Options(group_size=3, prune=False)) is None
    np.testing.assert_array_equal(P.block_runs(d, R.Options(group_size=3))[1], [0, 0, 0, 1, 1, 1, 2])


def test_groups_of_given_sizes_and_a_blocks_own_groups_by_hand():
    """group_size as the sizes of consecutive groups (reference.group_labels), which must add up to
    the rows; block_options gives a block of rows the sizes of its runs of groups, so that a group
    the block cuts becomes its own part and no two groups join."""
    d = M.Design(z_flex=40, z_circ=42, module=0.5, x_flex=np.zeros(7), x_circ=0.5, w0=0.5)
    np.testing.assert_array_equal(P.row_groups(d, R.Options(group_size=(2, 4, 1))), [0, 0, 1, 1, 1, 1, 2])
    assert P.row_groups(d, R.Options(group_size=(1,) * 7)) is None
    with pytest.raises(ValueError, match="group_size"):
        P.row_groups(d, R.Options(group_size=(2, 4)))
    for bad in [(2, 0, 5), (2.5, 4.5), (), (True, 6)]:
        with pytest.raises(ValueError, match="group_size"):
            R.check_group_size(bad)
    o = R.Options(group_size=3)
    assert P.block_options(o, 7, slice(2, 7)).group_size == (1, 3, 1)
    assert P.block_options(R.Options(group_size=(2, 4, 1)), 7, slice(1, 4)).group_size == (1, 2)
    assert P.block_options(R.Options(), 7, slice(1, 4)) == R.Options()


@pytest.mark.parametrize("mirror", [True, False])
@pytest.mark.parametrize("n_psi, period", [(721, None), (64, None), (7, 1.25)])
def test_launch_plan_against_the_reference(mirror, n_psi, period):
    d = mixed_symmetry_batch()                                  # 30 symmetric cycles, then 10 not
    n = M.batch_size(d)
    opts = R.Options(psi_samples=n_psi, period=period, mirror=mirror, refine_candidates=2,
                     engaged_thresholds=(0.002, 0.01), margin_gap=0.001)
    plan = P.launch_plan(d, opts)
    psi = R.sweep_grid(M.cycle_period(d) if period is None else period, n_psi)
    assert plan.n == n and plan.n_psi == n_psi
    assert plan.period == pytest.approx(psi[-1] - psi[0], rel=1e-15)
    assert plan.step == pytest.approx(psi[1] - psi[0], rel=1e-12)
    assert plan.iters == R.golden_iterations(psi[1] - psi[0], opts.psi_tol)
    sym = R.Clearance(d).symmetric
    np.testing.assert_array_equal(plan.symmetric, sym)
    np.testing.assert_array_equal(plan.half, sym & mirror)
    assert plan.deep_columns == len(range(0, n_psi, R.DEEP_STRIDE))
    # every deep sample inside each design's sweep (the half from mirror_half's first sample)
    first = [R.mirror_half(n_psi)[0] if h else 0 for h in plan.half]
    assert plan.deep_active == sum(1 for f in first for s in range(0, n_psi, R.DEEP_STRIDE) if s >= f)
    assert plan.minor == math.pi / int(d.waves)
    assert plan.candidates == 2
    assert plan.thresholds.tolist() == [0.002, 0.01] and plan.margins == (0.0, 0.0, 0.001)


def test_launch_plan_of_an_empty_batch():
    d = M.take_designs(mixed_symmetry_batch(), slice(0, 0))
    plan = P.launch_plan(d, R.Options(psi_samples=31))
    assert plan.n == 0 and plan.symmetric.shape == (0,) and plan.deep_active == 0


def test_collect_round_trips_reference_evaluate():
    """RESULT_COLUMNS are reference.evaluate's keys but engaged_teeth: its result written into the
    kernels' layout and collected is itself."""
    d = M.take_designs(mixed_symmetry_batch(), slice(28, 33))
    ref = R.evaluate(d, R.Options(psi_samples=61, engaged_thresholds=(0.002, 0.01)))
    assert set(ref) == set(P.RESULT_COLUMNS) | {"engaged_teeth"}
    out = np.stack([ref[c].astype(float) for c in P.RESULT_COLUMNS], axis=1).astype(np.float32)
    got = P.collect(out, ref["engaged_teeth"].astype(np.float32))
    assert list(got) == [c for c in P.RESULT_COLUMNS if c != "feasible"] + ["engaged_teeth", "feasible"]
    for k, v in ref.items():
        assert got[k].dtype == (bool if k == "feasible" else np.float64)
        np.testing.assert_array_equal(got[k], v.astype(np.float32).astype(v.dtype) if k != "feasible" else v)


def test_psi_rows_shapes():
    assert P.psi_rows(np.zeros(5), 3).shape == (1, 5)
    assert P.psi_rows(np.zeros((1, 5)), 3).shape == (1, 5)
    assert P.psi_rows(np.zeros((3, 5)), 3).shape == (3, 5)
    for bad in (np.zeros((2, 5)), np.zeros((3, 5, 1)), np.float64(0.0)):
        with pytest.raises(ValueError, match="psi"):
            P.psi_rows(bad, 3)


def test_evaluate_in_blocks_launches_every_block_before_reading_any():
    d = mixed_symmetry_batch()                                  # 40 designs
    calls = []

    def launch(part, stages):
        calls.append(("launch", M.batch_size(part), stages))
        return np.broadcast_to(part.x_flex, (M.batch_size(part),)).copy()

    def collect_block(h):
        calls.append(("collect", h.size, None))
        return {"x": h}

    scopes = []

    class Scope:
        def __init__(self, q):
            self.q = q

        def __enter__(self):
            scopes.append(self.q)

        def __exit__(self, *exc):
            return False

    whole = np.broadcast_to(d.x_flex, (40,))
    got = P.evaluate_in_blocks(d, launch, collect_block, block=7, scope=Scope)
    np.testing.assert_array_equal(got["x"], whole)
    assert [c[:2] for c in calls] == [("launch", s) for s in (7,) * 5 + (5,)] + \
        [("collect", s) for s in (7,) * 5 + (5,)]
    assert scopes == list(range(6)) * 2
    # launch_in_blocks: every block queued, nothing read until result() (once), then the same join
    calls.clear()
    scopes.clear()
    later = P.launch_in_blocks(d, launch, collect_block, block=7, scope=Scope, join=lambda r: r["x"].sum())
    assert [c[0] for c in calls] == ["launch"] * 6 and scopes == list(range(6))
    assert later.result() == whole.sum() and [c[0] for c in calls] == ["launch"] * 6 + ["collect"] * 6
    with pytest.raises(RuntimeError, match="already read"):
        later.result()
    # one block: the stages are timed, no scope; on a GPU the default block is PIPELINE_DESIGNS
    for kw in (dict(block=40), dict(block=None, gpu=True), dict(block=None, gpu=False)):
        calls.clear()
        scopes.clear()
        stages = {}
        P.evaluate_in_blocks(d, launch, collect_block, stages=stages, scope=Scope, **kw)
        assert calls == [("launch", 40, stages), ("collect", 40, None)] and scopes == []


def test_opencl_program_is_its_listed_files():
    """Every file of kernels/opencl/ is in SOURCES once, each readable at one sitting; the program
    defines every kernel the host launches, and its layout constants are the host's."""
    files = sorted(p.name for p in CK.SOURCE_DIR.glob("*.cl"))
    assert sorted(CK.SOURCES) == files and len(set(CK.SOURCES)) == len(CK.SOURCES)
    for name in files:
        assert len((CK.SOURCE_DIR / name).read_text(encoding="utf-8").splitlines()) < 400, name
    src = CK.kernel_source()
    kernels = set(re.findall(r"__kernel void (\w+)\(", src))
    assert kernels == {"sweep_kernel", "evaluate_deep_kernel", "evaluate_ceiling_kernel", "evaluate_overlap_kernel",
                       "evaluate_sweep_kernel", "evaluate_refine_kernel", "evaluate_finish_kernel",
                       "sweep_min_kernel", "sweep_tips_kernel", "placement_table_kernel", "evaluate_group_kernel",
                       "evaluate_low_kernel", "evaluate_skip_kernel", "evaluate_odd_kernel"}
    define = lambda name: int(re.search(rf"#define {name} (\d+)", src).group(1))
    assert define("EVAL_COLUMNS") == len(P.RESULT_COLUMNS)
    assert define("N_CAND") == P.CANDIDATE_SLOTS
    assert define("PLACEMENT_VALUES") == P.PLACEMENT_VALUES == len(R.Placement.__dataclass_fields__)
    assert define("GEO_FIELDS") == len(M.Geometry._fields) and define("GEO_STRIDE") == CK.GEO_STRIDE


@pytest.mark.parametrize("kinematics", ["exact", "first-order"])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_motions_from_the_kernel_inputs_are_the_references(kinematics, dtype, monkeypatch):
    """kernels.pipeline.motions, from the kernels' inputs, groups the designs of
    tests/designs.shared_motion_batch as reference.Clearance.motions does from the Design (4 motions);
    it makes no table where each design has its own motion (the Monte Carlo's engagements: ψ_centre
    differs) nor where the table would pass TABLE_BYTES."""
    from kernels import inputs as I
    batch = shared_motion_batch(kinematics)
    geo, rm, _, a, b = I.kernel_inputs(batch, dtype)
    kin = I.kinematics_inputs(batch, dtype)
    first, index = P.motions(geo, rm, a, b, kin, 181, np.dtype(dtype).itemsize)
    r_first, r_index = R.Clearance(batch).motions()
    assert first.size == r_first.size == 4
    np.testing.assert_array_equal(first[index], r_first[r_index])     # the same partition
    # every design its own ψ_centre: no sharing
    alone = batch.with_(psi_centre=np.linspace(0.0, 0.1, M.batch_size(batch)))
    geo2, rm2, _, a2, b2 = I.kernel_inputs(alone, dtype)
    assert P.motions(geo2, rm2, a2, b2, I.kinematics_inputs(alone, dtype), 181, 8) is None
    monkeypatch.setattr(P, "TABLE_BYTES", 4 * 181 * P.PLACEMENT_VALUES * 8 - 1)
    assert P.motions(geo, rm, a, b, kin, 181, 8) is None


def test_psi_bounds_in_threaded_blocks_bound_each_design(monkeypatch):
    """kernels.pipeline.psi_bounds of a batch of several host blocks (BLOCK_DESIGNS made small), on
    two threads: every L is at least the design's own (reference.psi_lipschitz of the design alone,
    its exact maximum speed, no interpolation between designs; to 1e-12 relative, rounding) and within
    5 % of it, rounded up into float32 where asked."""
    from kernels import inputs as I
    xr, xg, w = np.meshgrid(np.linspace(-0.2, 1.2, 12), np.linspace(-0.2, 1.4, 10), [0.16, 0.2, 0.24],
                            indexing="ij")
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=xr.ravel(), x_circ=xg.ravel(), w0=w.ravel())
    n = M.batch_size(d)
    monkeypatch.setattr(I, "BLOCK_DESIGNS", 50)
    monkeypatch.setenv("SWG_HOST_THREADS", "2")
    opts = R.Options()
    lip64 = P.psi_bounds(d, opts, np.float64)
    lip32 = P.psi_bounds(d, opts, np.float32)
    assert lip64.shape == lip32.shape == (n,)
    assert (lip32.astype(np.float64) >= lip64).all()
    for i in range(0, n, 7):
        alone = R.psi_lipschitz(M.take_designs(d, slice(i, i + 1)))[0]
        # the chord of a convex function is above it; at a node they agree up to rounding
        assert alone * (1 - 1e-12) <= lip64[i] <= 1.05 * alone, (i, lip64[i], alone)


@pytest.mark.parametrize("kinematics", ["exact", "first-order"])
def test_psi_bounds_of_a_gears_engagements_bound_each_engagement(kinematics):
    """psi_bounds of engagement rows (one L a gear and ψ_centre, at their largest |cs_turn| and
    |cs_shift|: pipeline.worst_places) is at least each engagement's own (reference.psi_lipschitz of
    the row alone) and within 0.5 % of it (the pitch errors turn the spaces by ≈ 1e-4 rad), the
    gear's two lobes each their own; and each gear's motion (pipeline.motions) one per lobe."""
    from kernels import inputs as I
    from kernels import teeth as T
    from designs import perturbed_gears
    d, err = perturbed_gears(9, kinematics, n=3)
    rows = T.engagement_rows(d, err)
    o = T.gear_options(d, R.Options(psi_samples=61))
    rep, heads, label = P.worst_places(rows)
    assert M.batch_size(rep) == 6 and heads.tolist() == [0, 1, 84, 85, 168, 169] and label.tolist() == [0, 1] * 42 + [2, 3] * 42 + [4, 5] * 42
    lip = P.psi_bounds(rows, o, np.float64)
    for i in range(0, M.batch_size(rows), 5):
        alone = R.psi_lipschitz(M.take_designs(rows, slice(i, i + 1)), o.period)[0]
        assert alone * (1 - 1e-12) <= lip[i] <= 1.005 * alone, (i, lip[i], alone)
    assert lip[0] != lip[1]
    geo, rm, _, a, b = I.kernel_inputs(rows, np.float32)
    first, index = P.motions(geo, rm, a, b, I.kinematics_inputs(rows, np.float32), 61, 4)
    assert first.size == 6
    np.testing.assert_array_equal(first[index], heads[label])     # the first design of each


def test_psi_bounds_from_the_kinematics_already_solved_are_the_same():
    """psi_bounds given the batch's solved series (kernels.inputs.solve_kinematics, as the kernels'
    host side passes them: each block its rows of the whole batch's, solved_rows) = psi_bounds solving
    them itself, bit for bit, in one block and in threaded blocks; first-order kinematics pass None."""
    from kernels import inputs as I
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=np.linspace(-0.2, 1.2, 90),
                 x_circ=np.linspace(1.4, -0.2, 90), w0=np.repeat([0.17, 0.2, 0.23], 30))
    opts = R.Options()
    solved = I.solve_kinematics(d)
    assert solved[0].n == 3 and solved[1].shape == (90,)
    alone = P.psi_bounds(d, opts, np.float64)
    assert np.array_equal(P.psi_bounds(d, opts, np.float64, solved), alone)
    rows = slice(30, 75)
    part = M.take_designs(d, rows)
    assert np.array_equal(P.psi_bounds(part, opts, np.float64, I.solved_rows(solved, rows)),
                          P.psi_bounds(part, opts, np.float64))
    first = d.with_(kinematics="first-order")
    assert I.solve_kinematics(first) is None and I.solved_rows(None, rows) is None
    assert np.array_equal(P.psi_bounds(first, opts, np.float32, None), P.psi_bounds(first, opts, np.float32))


def test_wave_order_groups_each_wave_generator_in_the_order_of_its_first_design():
    """wave_order of a grid in C order whose w0 varies fastest (as a study's): the designs of each
    w0 together, the groups in the order of their first design, each group's designs in their order;
    in_order puts results back (the inverse permutation); the same from the solved wave generators
    (exact kinematics) as from the harmonics (first order). None for the grouped batch itself, for
    runs of one wave generator each, whatever their ψ_centre (a Monte Carlo batch's lobes), for one
    wave generator and for 2 designs."""
    xr, xg, w = np.meshgrid([0.1, 0.3, 0.5], [0.2, 0.6], [0.22, 0.18, 0.2], indexing="ij")
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=xr.ravel(), x_circ=xg.ravel(), w0=w.ravel())
    from kernels import inputs as I
    order = P.wave_order(d)
    np.testing.assert_array_equal(P.wave_order(d, I.solve_kinematics(d)), order)
    np.testing.assert_array_equal(P.wave_order(d.with_(kinematics="first-order")), order)
    w0 = np.asarray(d.w0)[order]
    assert w0.tolist() == [0.22] * 6 + [0.18] * 6 + [0.2] * 6
    assert all(np.all(np.diff(order[k:k + 6]) > 0) for k in (0, 6, 12))
    grouped = M.take_designs(d, order)
    assert P.wave_order(grouped) is None
    res = {"x": np.asarray(grouped.x_flex) * 10, "y": np.asarray(grouped.w0)[:, None] * [1, 2]}
    back = P.in_order(res, order)
    np.testing.assert_array_equal(back["x"], np.asarray(d.x_flex) * 10)
    np.testing.assert_array_equal(back["y"], np.asarray(d.w0)[:, None] * [1, 2])
    runs = d.with_(w0=np.repeat([0.2, 0.18, 0.2], 6))       # a later run repeats the first one
    expect = np.r_[0:6, 12:18, 6:12]
    np.testing.assert_array_equal(P.wave_order(runs), expect)
    np.testing.assert_array_equal(P.wave_order(runs, I.solve_kinematics(runs)), expect)
    lobes = d.with_(w0=np.repeat([0.2, 0.18, 0.22], 6), psi_centre=np.tile([0.0, np.pi], 9))
    assert P.wave_order(lobes) is None and P.wave_order(lobes, I.solve_kinematics(lobes)) is None
    assert P.wave_order(d.with_(w0=0.2)) is None
    assert P.wave_order(M.take_designs(d, slice(0, 2))) is None
