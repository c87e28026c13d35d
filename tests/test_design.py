"""``swg design`` (explorer.design, explorer.commands.design) and ``swg plot design``: every root is
verified by an independent evaluation (``swg check``'s run_check, or the backend at the root), backlash
against the hand identity 2m(ξ_G − ξ_R) sin α0 at w0 = m (MODEL.md §3), traces for continuity and
their least-backlash point, a pair of roots hidden between scan samples, the range cut to the designs
the model accepts, and the command line's answers (no solution: one line, exit 0; bad input: one
line, exit 2; --json keys; --csv refusing to overwrite). Small ψ sample counts keep it fast."""
from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from explorer import design as D  # noqa: E402
from explorer.cli import main  # noqa: E402
from explorer.commands.check import run_check  # noqa: E402
from kernels import model as M  # noqa: E402
from kernels import reference as R  # noqa: E402
from kernels.backends import BackendError, get_backend  # noqa: E402
from cli_errors import one_line_error  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PSI = 181
OPTS = R.Options(psi_samples=PSI)
TOL_UM = 0.01                  # what the issue demands of min gap at a root
GEAR_A = ["--z-flex", "200", "--module", "0.2"]                                     # w0 = m = 0.2 mm
GEAR_B = ["--z-flex", "100", "--module", "0.5", "--pressure-angle", "25", "--ha-flex", "0.9",
          "--ha-circ", "0.9", "--kinematics", "first-order"]
FAST = ["--psi-samples", str(PSI), "--scan-points", "21"]


def design_of(gear_args, **kw) -> M.Design:
    """The design ``swg check`` would build from the gear options and these fields."""
    from explorer.cli import build_parser
    a = build_parser().parse_args(["check"] + gear_args)
    from explorer.commands.options import design_from_args
    return design_from_args(a).with_(**kw)


def swg_json(capsys, args):
    rc = main(["design"] + args + ["--json"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    return json.loads(out.out)


def verify(gear_args, sol, target_um, tol=TOL_UM):
    """run_check (an independent evaluation) at the solution's design: min gap within tol of the target."""
    d = design_of(gear_args, x_flex=sol["x_flex"], x_circ=sol["x_circ"], w0=sol["w0_mm"])
    r = run_check(d, OPTS)
    assert abs(r["min_gap_um"] - target_um) <= tol, (sol, r["min_gap_um"])
    return r


# --------------------------------------------------------------------------- solves

@pytest.mark.parametrize("gear, given, target", [(GEAR_A, "0.3", 2.0), (GEAR_B, "0.5", 3.5)])
def test_target_gap_root_verifies_with_check(capsys, gear, given, target):
    r = swg_json(capsys, gear + FAST + ["--x-flex", given, "--target-gap", str(target)])
    assert r["solutions"], r
    for s in r["solutions"]:
        assert s["x_flex"] == float(given)
        c = verify(gear, s, target)
        assert abs(s["min_gap_um"] - target) <= D.F_TOL * 1000 + 1e-9     # the solver's own tolerance
        assert abs(c["backlash_um"] - s["backlash_um"]) < 1e-6
    for k in ("x_flex", "x_circ", "w0_mm", "min_gap_um", "psi_gap_deg", "backlash_um", "backlash_arcmin",
              "engaged_teeth", "engaged_near_min", "tip_land_flex_mm", "tip_land_circ_mm", "tip_land_flex_m",
              "tip_land_circ_m", "root_thickness_flex_mm", "rim_strain", "rim_stress_mpa", "feasible",
              "violations", "branch"):
        assert k in r["solutions"][0], k
    assert r["solutions"][0]["rim_strain"] is None and r["solutions"][0]["rim_stress_mpa"] is None
    assert r["inputs"]["solve"] == "x_circ" and r["inputs"]["target_um"] == target
    assert r["evaluations"]["designs"] < 60          # a scan of 21 (+ 2) and a few root-finder batches


def test_target_backlash_against_hand_identity(capsys):
    """Backlash roots at w0 = m: verified by the backend, and their spacing by 2m(ξ_G − ξ_R) sin α0."""
    m, a0, xr = 0.2, math.radians(20.0), 0.3
    roots = {}
    be = get_backend("numpy")
    for target in (20.0, 40.0):
        r = swg_json(capsys, GEAR_A + FAST + ["--scan-points", "9", "--range", "0.3:1.0",
                                              "--x-flex", str(xr), "--target-backlash", str(target),
                                              "--rim-thickness", "0.4", "--youngs-modulus", "206"])
        assert len(r["solutions"]) == 1
        s = r["solutions"][0]
        d = design_of(GEAR_A, x_flex=xr, x_circ=s["x_circ"])
        assert abs(be.evaluate(d, OPTS)["backlash"][0] * 1000 - target) <= TOL_UM
        hand = 2 * m * (s["x_circ"] - xr) * math.sin(a0) * 1000
        assert abs(hand - target) < 0.02 * target, (hand, target)
        assert s["rim_strain"] > 0 and s["rim_stress_mpa"] == pytest.approx(s["rim_strain"] * 206e3)
        roots[target] = s["x_circ"]
    slope = (roots[40.0] - roots[20.0]) / (20e-3 / (2 * m * math.sin(a0)))
    assert slope == pytest.approx(1.0, rel=0.02)


def test_w0_has_two_roots_each_verifies(capsys):
    """min gap over w0 rises then falls (tips at the minor axis, then roots at the major one): two roots."""
    r = swg_json(capsys, GEAR_A + FAST + ["--x-flex", "0.3", "--x-circ", "0.7", "--solve", "w0",
                                          "--target-gap", "2"])
    assert len(r["solutions"]) == 2
    w = [s["w0_mm"] for s in r["solutions"]]
    assert 0.1 <= w[0] < w[1] <= 0.3 and w[1] - w[0] > 0.03
    for s in r["solutions"]:
        verify(GEAR_A, s, 2.0)


def test_a_pair_of_roots_between_samples_is_found():
    """Target above every scan sample but below the true peak of min gap(w0): only the extremum search
    can find the two roots, and both verify."""
    base = design_of(GEAR_A, x_flex=0.3, x_circ=0.7)
    be = get_backend("numpy")
    n = 5
    lo, hi = D.default_range(base, "w0")
    x, _ = D._scan_points([(lo, hi)], n)
    samples = be.evaluate(base.with_(w0=x), OPTS)["min_gap"] * 1000
    target = float(np.max(samples)) + 0.2
    r = D.run_design(base, "w0", "min_gap", target, be, OPTS, scan_points=n)
    assert len(r["solutions"]) == 2, (samples, r["points"])
    assert r["points"][0]["metric_span_um"][1] > target > np.max(samples)
    for s in r["solutions"]:
        verify(GEAR_A, s, target)


class _Fake:
    """A backend whose min gap is a V-shaped function of ξ_G with its kink between scan samples."""
    name, device, precision = "fake", "cpu", "float64"

    def __init__(self, kink):
        self.kink = kink

    def evaluate(self, d, opts):
        x = np.atleast_1d(np.asarray(d.x_circ, dtype=float))
        return {"min_gap": 0.001 * (np.abs(x - self.kink) * 50 - 1.0)}


def test_synthetic_kink_roots_and_no_monotonic_assumption():
    base = design_of(GEAR_A, x_flex=0.3)
    kink = 0.8123                         # not a sample of [0, 1] by 11 points
    prob = D.Problem(fields={}, lo=0.0, hi=1.0)
    D.solve_problems(base, "x_circ", [prob], "min_gap", 0.0, _Fake(kink), OPTS, scan_points=11)
    roots = [x for x, _ in prob.roots]
    assert roots == pytest.approx([kink - 0.02, kink + 0.02], abs=1e-7)


def test_trace_continuous_verifies_and_least_backlash(capsys):
    r = swg_json(capsys, GEAR_A + FAST + ["--x-flex", "0:1:5", "--target-gap", "2", "--min-tip-land", "0.81"])
    sols = r["solutions"]
    assert [s["x_flex"] for s in sols] == pytest.approx(np.linspace(0, 1, 5).tolist())
    assert len({s["branch"] for s in sols}) == 1
    xg = np.array([s["x_circ"] for s in sols])
    assert np.all(np.abs(np.diff(xg) - 0.25) < 0.05)      # continuous: ξ_G follows ξ_R with slope ≈ 1
    for s in sols:
        verify(GEAR_A, s, 2.0)
    feas = [i for i, s in enumerate(sols) if s["feasible"]]
    assert 0 < len(feas) < len(sols)                     # the tip-land limit cuts some, moves none
    for s in sols:
        if not s["feasible"]:
            assert any("tip land" in v for v in s["violations"])
    assert r["least_backlash"] == min(feas, key=lambda i: sols[i]["backlash_um"])


def test_range_cut_to_valid_designs(capsys):
    r = swg_json(capsys, GEAR_A + FAST + ["--x-circ", "1.5", "--target-gap", "2", "--range", "-1:6"])
    p = r["points"][0]
    assert p["restricted"] and p["valid_ranges"][0][1] < 6
    assert any("pointed" in n for n in r["notes"])
    hi = p["valid_ranges"][0][1]
    M.validate(design_of(GEAR_A, x_flex=hi, x_circ=1.5))            # the edge itself is accepted
    with pytest.raises(M.InputError):
        M.validate(design_of(GEAR_A, x_flex=hi + 1e-6, x_circ=1.5))
    assert len(r["solutions"]) == 1
    verify(GEAR_A, r["solutions"][0], 2.0)


# --------------------------------------------------------------------------- the command line

def test_no_solution_is_one_line_exit_0(capsys):
    rc = main(["design"] + GEAR_A + FAST + ["--x-flex", "0.3", "--target-gap", "500"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    lines = out.out.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("no ξ_G in [-0.7, 2.3] gives min gap 500 µm"), out.out


@pytest.mark.parametrize("args, words", [
    (["--x-flex", "0.3", "--target-gap", "2", "--range", "1:0"], ["--range"]),
    (["--x-flex", "0.3", "--target-gap", "2", "--range", "a:1"], ["--range"]),
    (["--x-flex", "0:1:1", "--target-gap", "2"], ["--x-flex", "NUM"]),
    (["--x-flex", "abc", "--target-gap", "2"], ["--x-flex"]),
    (["--x-flex", "0.3"], ["--target"]),
    (["--x-flex", "0.3", "--target-gap", "2", "--target-backlash", "5"], ["--target"]),
    (["--x-flex", "0.3", "--solve", "w0", "--target-gap", "2"], ["--x-circ"]),
    (["--x-flex", "9", "--target-gap", "2"], ["--x-flex", "pointed"]),
    (["--x-flex", "0.3", "--target-gap", "2", "--max-rim-strain", "0.002"], ["--max-rim-strain"]),
])
def test_bad_input_is_one_line_exit_2(capsys, args, words):
    one_line_error(capsys, main(["design"] + GEAR_A + FAST + args), *words)


def test_csv_refuses_overwrite(capsys, tmp_path):
    out = tmp_path / "s.csv"
    out.write_text("keep")
    args = ["design"] + GEAR_A + FAST + ["--x-flex", "0.3", "--target-gap", "2", "--csv", str(out)]
    one_line_error(capsys, main(args), "--csv", "--overwrite")
    assert out.read_text() == "keep"
    assert main(args + ["--overwrite"]) == 0
    text = out.read_text().splitlines()
    assert text[0].startswith("point,given,branch,x_flex,x_circ") and len(text) == 2
    assert "solutions written to" in capsys.readouterr().out


def _warp_cpu():
    try:
        get_backend("warp:cpu", "float64")
        return True
    except BackendError:
        return False


@pytest.mark.skipif(not _warp_cpu(), reason="Warp CPU device not available")
def test_warp_cpu_agrees_with_numpy(capsys):
    args = GEAR_A + FAST + ["--x-flex", "0.3", "--target-gap", "2"]
    a = swg_json(capsys, args)["solutions"]
    b = swg_json(capsys, args + ["--backend", "warp:cpu"])["solutions"]
    assert len(a) == len(b) == 1
    assert abs(a[0]["x_circ"] - b[0]["x_circ"]) < 1e-6
    assert abs(b[0]["min_gap_um"] - 2.0) <= TOL_UM
    verify(GEAR_A, b[0], 2.0)            # the warp root checked by the numpy reference
    rc = main(["design"] + args + ["--backend", "warp:cpu", "--precision", "float32", "--json"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    r32 = json.loads(out.out)
    assert any("float32 bound" in n for n in r32["notes"])
    verify(GEAR_A, r32["solutions"][0], 2.0, tol=D.FLOAT32_BOUND_UM + D.F_TOL * 1000)


# --------------------------------------------------------------------------- swg plot design

@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    """A 7 × 7 × 2 quickstart study (61 ψ, numpy)."""
    from explorer import runner
    from explorer.study import load
    d = tmp_path_factory.mktemp("designstudy")
    text = (ROOT / "studies" / "quickstart.toml").read_text()
    text = (text.replace("num = 13 }", "num = 7 }").replace("num = 15 }", "num = 7 }")
            .replace("num = 3 }", "num = 2 }").replace("samples = 361", "samples = 61"))
    (d / "q.toml").write_text(text)
    runner.run(load(str(d / "q.toml")), progress=False, log=open("/dev/null", "w"))
    return str(d / "quickstart.h5")


def _png(path):
    img = mpimg.imread(str(path))
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200
    assert float(np.var(img[..., :3])) > 1e-3


@pytest.mark.parametrize("with_study", [False, True])
def test_plot_design_png(capsys, tmp_path, small_study, with_study):
    out = tmp_path / "d.png"
    args = ["plot", "design"] + GEAR_A + FAST + ["--x-flex", "0:1.2:4", "--target-gap", "2", "-o", str(out)]
    if with_study:
        args += ["--results", small_study]
    rc = main(args)
    text = capsys.readouterr()
    assert rc == 0, text.err
    assert "least backlash" in text.out and ("map:" in text.out) == with_study
    _png(out)


def test_plot_design_needs_a_trace_and_the_same_gear(capsys, tmp_path, small_study):
    out = tmp_path / "d.png"
    one_line_error(capsys, main(["plot", "design"] + GEAR_A + FAST + ["--x-flex", "0.3", "--target-gap", "2",
                                                                     "-o", str(out)]), "--x-flex", "START:STOP:NUM")
    one_line_error(capsys, main(["plot", "design"] + GEAR_B + FAST + ["--x-flex", "0:1:3", "--target-gap", "3",
                                                                     "--results", small_study, "-o", str(out)]),
                   "--results", "another gear")
    assert not out.exists()
