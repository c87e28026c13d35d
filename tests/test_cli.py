"""The ``swg check`` command: exit codes, one-line errors, table, JSON and CSV curve (explorer.cli).

Most runs go in-process through ``explorer.cli.main``; a few run the real program as a subprocess to
prove the exit code and that stderr is one line without a traceback. Numbers are checked against each
other (JSON vs CSV vs table), against the hand formulas of MODEL.md §1, and at one point against the
independent polygon geometry of tests/polygon_reference.py.
"""
from __future__ import annotations

import csv
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from explorer.cli import main

ROOT = Path(__file__).resolve().parents[1]
SWG = Path(sys.executable).with_name("swg")

# the article's design with corrected tooth counts: min gap ≈ 16.7 µm (MODEL.md §3)
BASE = ["check", "--z-flex", "200", "--module", "0.2", "--x-circ", "0.5", "--w0", "0.2"]
FIRST_ORDER = ["--kinematics", "first-order"]     # MODEL.md §2.2, for figures quoted in that model
# the article's case C (MODEL.md §5.4): interferes by about 0.2 mm
CASE_C = ["check", "--z-flex", "200", "--module", "0.2", "--x-flex", "1.0", "--x-circ", "-0.3", "--w0", "0.2"]
FAST = ["--psi-samples", "181"]

JSON_KEYS = {"min_h_rg_um", "psi_h_rg_deg", "min_h_gr_um", "psi_h_gr_deg", "min_gap_um", "psi_gap_deg",
             "backlash_um", "engaged_teeth", "feasible", "warnings", "radii_mm"}


# --------------------------------------------------------------------------- helpers

def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def run_json(capsys, *argv):
    rc, out, err = run(capsys, *argv, "--json")
    assert rc == 0, err
    assert err == ""
    obj = json.loads(out)             # the whole of stdout is one JSON document ...
    assert isinstance(obj, dict)      # ... and it is an object
    return obj


def names_option(line: str, option: str) -> bool:
    """``option`` appears as a whole option name (not as the prefix of a longer one)."""
    return re.search(r"(?<![\w-])" + re.escape(option) + r"(?![\w-])", line) is not None


def assert_one_line_error(err: str, option: str):
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert err.endswith("\n")
    assert lines[0].startswith("swg: error:"), lines[0]
    assert names_option(lines[0], option), lines[0]


def subprocess_swg(*argv, module=False):
    """The real program: the console script when installed beside this interpreter, else -m."""
    cmd = ([str(SWG)] if SWG.exists() and not module else [sys.executable, "-m", "explorer.cli"])
    return subprocess.run(cmd + list(argv), cwd=ROOT, capture_output=True, text=True, timeout=120)


def read_curve(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], [[float(v) for v in r] for r in rows[1:]]


def engaged_from_curve(rows, threshold_um, z_r=200, period_deg=180.0):
    """Engaged teeth (MODEL.md §3) from the sampled gap: Z_R / period × the measure of ψ where the
    piecewise-linear gap is below the threshold, written again here."""
    measure = 0.0
    for (p0, *_, g0), (p1, *_, g1) in zip(rows[:-1], rows[1:]):
        step = p1 - p0
        if g0 < threshold_um and g1 < threshold_um:
            measure += step
        elif g0 < threshold_um or g1 < threshold_um:
            cross = (threshold_um - g0) / (g1 - g0)       # where the segment meets the threshold
            measure += step * (cross if g0 < threshold_um else 1.0 - cross)
    return z_r * measure / period_deg


# --------------------------------------------------------------------------- valid designs

def test_table_for_a_valid_design(capsys):
    rc, out, err = run(capsys, *BASE)
    assert rc == 0 and err == ""
    assert "min gap" in out and "min h_RG" in out and "min h_GR" in out
    assert "FEASIBLE" in out
    # the table shows the JSON numbers
    r = run_json(capsys, *BASE)
    assert f"{r['min_gap_um']:.3f} µm" in out
    assert f"{r['backlash_um']:.3f} µm" in out
    assert f"{r['radii_mm']['circ_root']:.4f}" in out


def test_table_says_interference_for_article_case_c(capsys):
    rc, out, err = run(capsys, *CASE_C, *FAST)
    assert rc == 0 and err == ""
    assert "INTERFERES" in out and "FEASIBLE" not in out


def test_json_keys_and_consistency(capsys):
    xr, xg = 0.3, 0.5
    r = run_json(capsys, "check", "--z-flex", "200", "--module", "0.2", "--x-flex", str(xr),
                 "--x-circ", str(xg), "--w0", "0.2", *FAST)
    assert JSON_KEYS <= set(r)
    assert isinstance(r["warnings"], list)
    assert r["min_gap_um"] <= r["min_h_rg_um"] + 1e-6
    assert r["min_gap_um"] <= r["min_h_gr_um"] + 1e-6
    for k in ("psi_h_rg_deg", "psi_h_gr_deg", "psi_gap_deg"):
        assert abs(r[k]) <= 90.0                   # one engagement of two waves: [−90°, 90°]
    rad = r["radii_mm"]
    m, a0 = 0.2, math.radians(20.0)
    assert rad["flex_tip"] == pytest.approx(20 + m * (xr + 1), abs=1e-12)
    assert rad["flex_root"] == pytest.approx(20 - m * (1.25 - xr), abs=1e-12)
    assert rad["flex_reference"] == pytest.approx(20.0, abs=1e-12)
    assert rad["flex_base"] == pytest.approx(20 * math.cos(a0), abs=1e-12)
    assert rad["circ_reference"] == pytest.approx(20.2, abs=1e-12)
    assert rad["circ_base"] == pytest.approx(20.2 * math.cos(a0), abs=1e-12)
    assert rad["circ_tip"] == pytest.approx(20.2 + m * (xg - 1), abs=1e-12)
    assert rad["circ_root"] == pytest.approx(20.2 + m * (xg + 1.25), abs=1e-12)
    assert rad["neutral"] == pytest.approx(20.0, abs=1e-12)
    assert r["feasible"] == (min(r["min_h_rg_um"], r["min_h_gr_um"], r["min_gap_um"]) > 0)
    assert r["engaged_teeth"] == r["engaged"][0]["teeth"]
    assert r["engaged"][0]["threshold_um"] == 5.0           # the default threshold


def test_json_matches_the_independent_polygon_geometry(capsys):
    # the brute-force polygons of tests/polygon_reference.py at the ψ the CLI reports
    sys.path.insert(0, str(Path(__file__).parent))
    try:
        import polygon_reference as P
    finally:
        sys.path.pop(0)
    r = run_json(capsys, *BASE)
    des = dict(z_flex=200, z_circ=202, module=0.2, pressure_angle=math.radians(20.0), x_flex=0.0,
               x_circ=0.5, ha_flex=1.0, ha_circ=1.0, c_flex=0.25, c_circ=0.25, w0=0.2, waves=2)
    h_rg, _, _ = P.clearances(des, math.radians(r["psi_h_rg_deg"]))
    _, h_gr, _ = P.clearances(des, math.radians(r["psi_h_gr_deg"]))
    _, _, gap = P.clearances(des, math.radians(r["psi_gap_deg"]))
    assert r["min_h_rg_um"] == pytest.approx(h_rg * 1000, abs=0.05)
    assert r["min_h_gr_um"] == pytest.approx(h_gr * 1000, abs=0.05)
    assert r["min_gap_um"] == pytest.approx(gap * 1000, abs=0.05)
    assert 10.0 < r["min_gap_um"] < 25.0          # MODEL.md §3: "the real gap is over 10 µm"


def test_article_case_c_reported_as_interfering(capsys):
    r = run_json(capsys, *CASE_C, *FAST)
    assert r["feasible"] is False
    assert r["min_gap_um"] < -100.0              # about 0.2 mm of interference (MODEL.md §5.4)
    assert r["min_gap_um"] <= min(r["min_h_rg_um"], r["min_h_gr_um"]) + 1e-6


def test_defaults_for_w0_and_z_circ(capsys):
    # w0 defaults to m·n_w/2 and z_circ to z_flex + waves
    explicit = run_json(capsys, "check", "--z-flex", "200", "--z-circ", "202", "--module", "0.2",
                        "--x-circ", "0.5", "--w0", "0.2", *FAST)
    default = run_json(capsys, "check", "--z-flex", "200", "--module", "0.2", "--x-circ", "0.5", *FAST)
    assert default == explicit
    three = run_json(capsys, "check", "--z-flex", "200", "--module", "0.2", "--x-circ", "0.5",
                     "--waves", "3", *FAST)
    assert three["radii_mm"]["circ_reference"] == pytest.approx(0.2 * 203 / 2)
    assert three["psi_range_deg"] == pytest.approx([-60.0, 60.0])
    for k in ("psi_h_rg_deg", "psi_h_gr_deg", "psi_gap_deg"):
        assert abs(three[k]) <= 60.0


# --------------------------------------------------------------------------- bad input

def test_article_tooth_pair_refused(capsys):
    rc, out, err = run(capsys, "check", "--z-flex", "200", "--z-circ", "198", "--module", "0.2")
    assert rc == 2 and out == ""
    assert_one_line_error(err, "--z-circ")


BAD = [
    (["--module", "0"], "--module"),
    (["--module", "abc"], "--module"),
    (["--module", "nan"], "--module"),
    (["--pressure-angle", "50"], "--pressure-angle"),
    (["--pressure-angle", "0"], "--pressure-angle"),
    (["--psi-samples", "3"], "--psi-samples"),
    (["--psi-samples", "many"], "--psi-samples"),
    (["--engaged-threshold", "-1"], "--engaged-threshold"),
    (["--engaged-threshold", "0"], "--engaged-threshold"),
    (["--engaged-threshold", "5", "--engaged-threshold", "nan"], "--engaged-threshold"),
    (["--harmonic", "x"], "--harmonic"),
    (["--harmonic", "4:a"], "--harmonic"),
    (["--harmonic", "4:0.1:0:1"], "--harmonic"),
    (["--w0", "0"], "--w0"),
    (["--w0", "5"], "--w0"),
    (["--w0", "2"], "--w0"),                       # = 0.1 r_R, the bound itself
    (["--z-flex", "19"], "--z-flex"),
    (["--z-flex", "20.5"], "--z-flex"),
    (["--z-circ", "201"], "--z-circ"),
    (["--waves", "0"], "--waves"),
    (["--x-flex", "6"], "--x-flex"),
    (["--x-circ", "-6"], "--x-circ"),
    (["--ha-flex", "0"], "--ha-flex"),
    (["--c-circ", "-0.1"], "--c-circ"),
    (["--neutral-radius", "5"], "--neutral-radius"),
    (["--neutral-radius", "20.3"], "--neutral-radius"),
    (["--margin", "nan"], "--margin"),
]


@pytest.mark.parametrize("extra,option", BAD, ids=[" ".join(e) for e, _ in BAD])
def test_bad_value_exits_2_with_one_line_naming_the_option(capsys, extra, option):
    # later options override the base ones (argparse keeps the last value)
    rc, out, err = run(capsys, *BASE, *FAST, *extra)
    assert rc == 2, (out, err)
    assert out == ""
    assert_one_line_error(err, option)


def test_missing_z_flex(capsys):
    rc, out, err = run(capsys, "check", "--module", "0.2")
    assert rc == 2 and out == ""
    assert_one_line_error(err, "--z-flex")


@pytest.mark.parametrize("value", ["0:0.1", "2:nan"])
def test_harmonic_refused_by_the_model_names_the_real_option(capsys, value):
    rc, out, err = run(capsys, *BASE, *FAST, "--harmonic", value)
    assert rc == 2 and out == ""
    assert_one_line_error(err, "--harmonic")


# --------------------------------------------------------------------------- the real program

def test_subprocess_valid_design():
    p = subprocess_swg(*BASE, *FAST, "--json")
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""
    r = json.loads(p.stdout)
    assert JSON_KEYS <= set(r)
    assert r["feasible"] is True


@pytest.mark.parametrize("module", [False, True], ids=["script", "python-m"])
def test_subprocess_article_pair_exit_2_one_line(module):
    p = subprocess_swg("check", "--z-flex", "200", "--z-circ", "198", "--module", "0.2", module=module)
    assert p.returncode == 2
    assert p.stdout == ""
    assert_one_line_error(p.stderr, "--z-circ")


def test_subprocess_usage_error_exit_2_one_line():
    p = subprocess_swg("check", "--z-flex", "200", "--module", "abc", module=True)
    assert p.returncode == 2 and p.stdout == ""
    assert_one_line_error(p.stderr, "--module")


def test_subprocess_far_out_shift_still_one_line():
    p = subprocess_swg(*BASE, "--x-flex", "-100")
    assert p.returncode == 2 and p.stdout == ""
    assert_one_line_error(p.stderr, "--x-flex")


def test_subprocess_unwritable_curve_is_one_line(tmp_path):
    p = subprocess_swg(*BASE, *FAST, "--curve", str(tmp_path / "no-such-dir" / "c.csv"))
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    assert len(p.stderr.splitlines()) == 1


# --------------------------------------------------------------------------- curve file

@pytest.mark.parametrize("design", [BASE, CASE_C], ids=["feasible", "case-C"])
def test_curve_csv(capsys, tmp_path, design):
    path = tmp_path / "curve.csv"
    r = run_json(capsys, *design, *FAST, "--curve", str(path))
    assert r["curve_file"] == str(path)
    header, rows = read_curve(path)
    assert header == ["psi_deg", "h_rg_um", "h_gr_um", "gap_um"]
    assert len(rows) == 181
    psi = [row[0] for row in rows]
    assert psi[0] == pytest.approx(-90.0, abs=1e-9) and psi[-1] == pytest.approx(90.0, abs=1e-9)
    assert all(b - a == pytest.approx(1.0, abs=1e-5) for a, b in zip(psi[:-1], psi[1:]))
    for _, h_rg, h_gr, gap in rows:
        assert gap <= min(h_rg, h_gr)          # rounding to 1e-6 µm is monotone, so exact
    # the refined minima lie below every sample (values written to 1e-6 µm)
    assert min(row[3] for row in rows) >= r["min_gap_um"] - 1e-6
    assert min(row[1] for row in rows) >= r["min_h_rg_um"] - 1e-6
    assert min(row[2] for row in rows) >= r["min_h_gr_um"] - 1e-6
    # ... and not far below them: the refinement is local (one sample step of 1° around a minimum)
    assert min(row[3] for row in rows) - r["min_gap_um"] < 20.0


def test_refined_minimum_does_not_depend_on_the_sampling(capsys):
    # MODEL.md §3: sweep, then refine to 1e-6 rad; the minimum found is the same for coarse and
    # fine sweeps (a plain sweep would differ between them by micrometres)
    runs = [run_json(capsys, *BASE, "--psi-samples", str(n)) for n in (181, 721, 1001)]
    for r in runs[1:]:
        for k in ("min_h_rg_um", "min_h_gr_um", "min_gap_um"):
            assert r[k] == pytest.approx(runs[0][k], abs=1e-4)
        for k in ("psi_h_rg_deg", "psi_h_gr_deg", "psi_gap_deg"):
            assert r[k] == pytest.approx(runs[0][k], abs=1e-3)


def test_curve_written_in_table_mode(capsys, tmp_path):
    path = tmp_path / "t.csv"
    rc, out, err = run(capsys, *BASE, "--psi-samples", "37", "--curve", str(path))
    assert rc == 0 and err == ""
    assert f"curve written to {path}" in out
    _, rows = read_curve(path)
    assert len(rows) == 37


def test_existing_curve_not_overwritten_without_flag(capsys, tmp_path):
    path = tmp_path / "curve.csv"
    path.write_text("keep me\n")
    rc, out, err = run(capsys, *BASE, *FAST, "--curve", str(path))
    assert rc == 2 and out == ""
    assert_one_line_error(err, "--curve")
    assert path.read_text() == "keep me\n"
    rc, out, err = run(capsys, *BASE, *FAST, "--curve", str(path), "--overwrite")
    assert rc == 0 and err == ""
    header, rows = read_curve(path)
    assert header == ["psi_deg", "h_rg_um", "h_gr_um", "gap_um"] and len(rows) == 181


# --------------------------------------------------------------------------- engaged teeth, margin

def test_engaged_thresholds_in_order_and_growing(capsys, tmp_path):
    thresholds = [50.0, 5.0, 20.0, 30.0]       # deliberately unsorted
    path = tmp_path / "e.csv"
    args = []
    for t in thresholds:
        args += ["--engaged-threshold", f"{t:g}"]
    r = run_json(capsys, *BASE, *FAST, *args, "--curve", str(path))
    assert [e["threshold_um"] for e in r["engaged"]] == thresholds
    assert r["engaged_teeth"] == r["engaged"][0]["teeth"]
    by_threshold = sorted((e["threshold_um"], e["teeth"]) for e in r["engaged"])
    teeth = [n for _, n in by_threshold]
    assert all(a <= b for a, b in zip(teeth[:-1], teeth[1:]))
    # min gap ≈ 16.7 µm: nothing is engaged below it, something is above it
    assert dict(by_threshold)[5.0] == 0.0
    assert 0.0 < dict(by_threshold)[20.0] < dict(by_threshold)[50.0] < 200.0
    # the same counts from the written curve, by a separate implementation of MODEL.md §3
    _, rows = read_curve(path)
    for e in r["engaged"]:
        assert e["teeth"] == pytest.approx(engaged_from_curve(rows, e["threshold_um"]), abs=1e-3)


def test_table_lists_every_threshold(capsys):
    rc, out, _ = run(capsys, *BASE, *FAST, "--engaged-threshold", "5", "--engaged-threshold", "20")
    assert rc == 0
    assert "gap < 5 µm" in out and "gap < 20 µm" in out


def test_margin_only_turns_feasible_into_infeasible(capsys):
    results = [run_json(capsys, *BASE, *FAST, *FIRST_ORDER, "--margin", f"{mg:g}")
               for mg in (0.0, 10.0, 16.0, 17.0, 30.0)]
    feasible = [r["feasible"] for r in results]
    assert feasible == [True, True, True, False, False]        # min gap ≈ 16.695 µm (first-order)
    for mg, r in zip((0.0, 10.0, 16.0, 17.0, 30.0), results):
        assert r["margin_um"] == mg
        assert r["feasible"] == (min(r["min_h_rg_um"], r["min_h_gr_um"], r["min_gap_um"]) > mg)
        # the margin changes the verdict only, not the clearances
        assert r["min_gap_um"] == results[0]["min_gap_um"]
    # an interfering design stays infeasible under any larger margin
    assert not any(run_json(capsys, *CASE_C, *FAST, "--margin", m)["feasible"] for m in ("0", "50"))


# --------------------------------------------------------------------------- issue 15: hardening

# under first-order kinematics (the figures these verdict tests were written around): the ξ 0.3/0.7
# example clear by about 3.8 µm; ξ 0.3/0.66 interfering by about 1.7 µm
CLEAR_38 = ["check", "--z-flex", "200", "--module", "0.2", "--x-flex", "0.3", "--x-circ", "0.7", "--w0", "0.2",
            *FIRST_ORDER]
INTERFERES_17 = ["check", "--z-flex", "200", "--module", "0.2", "--x-flex", "0.3", "--x-circ", "0.66",
                 "--w0", "0.2", *FIRST_ORDER]


@pytest.mark.parametrize("harmonic", ["1:50", "2:1e9", "3:1.81", "3:0:1.81", "5:1:1.6"])
def test_wave_shape_beyond_a_tenth_of_r_R_is_refused(capsys, harmonic):
    # 0.1 r_R = 2 mm and w0 = 0.2: the shape w0 + Σ √(a² + b²) must stay below 2 mm
    # (these gave engaged_teeth NaN before: the rim r_m + w went through the centre)
    rc, out, err = run(capsys, *BASE, *FAST, "--harmonic", harmonic)
    assert rc == 2 and out == ""
    assert_one_line_error(err, "--harmonic")


def test_wave_shape_just_inside_the_bound_is_finite(capsys):
    # a cosine term peaks with the cam at ψ = 0: max |w| = 0.2 + 1.79 = 1.99 mm < 2 mm, accepted
    r = run_json(capsys, *BASE, *FAST, "--harmonic", "2:1.79")
    assert all(math.isfinite(v) for v in r.values() if isinstance(v, float))
    assert r["radii_mm"]["neutral"] == 20.0


def test_nan_from_a_backend_is_an_internal_error_naming_the_metric(capsys, monkeypatch):
    import numpy as np
    from explorer.commands import check as C
    from kernels.backends import get_backend
    real = get_backend("numpy")

    class NanBackend:
        name, device, precision = real.name, real.device, real.precision

        def evaluate(self, design, opts):
            res = real.evaluate(design, opts)
            res["engaged_teeth"] = np.full_like(res["engaged_teeth"], np.nan)
            return res

        def sweep(self, design, psi):           # the backend interface (kernels.strength.engaged_near_min)
            return real.sweep(design, psi)

    monkeypatch.setattr(C, "get_backend", lambda *a, **k: NanBackend())
    rc, out, err = run(capsys, *BASE, *FAST, "--json")
    assert rc == 1 and out == ""
    assert len(err.splitlines()) == 1 and "internal error" in err and "engaged_teeth" in err
    assert "NaN" not in out


def _verdict(capsys, design, margin):
    r = run_json(capsys, *design, *FAST, "--margin", repr(margin))
    rc, out, _ = run(capsys, *design, *FAST, "--margin", repr(margin))
    assert rc == 0
    line = next(x for x in out.splitlines() if "verdict:" in x)
    return r, line


def test_verdict_three_way_around_the_reported_min_gap(capsys):
    base = run_json(capsys, *CLEAR_38, *FAST)
    least = min(base["min_h_rg_um"], base["min_h_gr_um"], base["min_gap_um"])
    assert 3.0 < least < 4.5                                  # nothing interferes
    r, line = _verdict(capsys, CLEAR_38, least + 0.01)        # a margin just above the least minimum
    assert r["verdict"] == "within_margin" and r["feasible"] is False
    assert "CLEAR BUT WITHIN THE MARGIN" in line and "INTERFERES" not in line
    r, line = _verdict(capsys, CLEAR_38, least - 0.01)        # just below it
    assert r["verdict"] == "clear" and r["feasible"] is True
    assert "FEASIBLE" in line
    r, line = _verdict(capsys, CLEAR_38, 5.0)                 # the case
    assert r["verdict"] == "within_margin" and "INTERFERES" not in line


def test_verdict_interferes_under_any_margin(capsys):
    for margin in (0.0, 5.0):
        r, line = _verdict(capsys, INTERFERES_17, margin)
        assert r["min_gap_um"] < 0
        assert r["verdict"] == "interferes" and r["feasible"] is False
        assert "INTERFERES" in line and "FEASIBLE" not in line


@pytest.mark.parametrize("margin", ["-5", "-0.001", "-1e300", "-inf"])
def test_negative_margin_refused(capsys, margin):
    rc, out, err = run(capsys, *INTERFERES_17, *FAST, "--margin", margin)
    assert rc == 2 and out == ""
    assert_one_line_error(err, "--margin")


def test_backlash_in_arcmin_of_output_rotation(capsys):
    # MODEL.md §3: backlash / r_bR radians, r_bR = 20 cos 20° mm
    r = run_json(capsys, *CLEAR_38, *FAST)
    r_b = 20.0 * math.cos(math.radians(20.0))
    assert r["backlash_arcmin"] == pytest.approx(r["backlash_um"] / 1000 / r_b * 180 / math.pi * 60, rel=1e-12)
    rc, out, _ = run(capsys, *CLEAR_38, *FAST)
    assert f"{r['backlash_arcmin']:.3f} arcmin" in out


def test_inputs_echoed_as_given(capsys):
    # 3.97 µm → 0.00397 mm → 3.9699999999999998 µm without rounding the echo
    assert 3.97 / 1000 * 1000 != 3.97
    r = run_json(capsys, *CLEAR_38, *FAST, "--margin", "3.97", "--engaged-threshold", "3.97")
    assert r["margin_um"] == 3.97 and r["margins_um"] == {"h_rg": 3.97, "h_gr": 3.97, "gap": 3.97}
    assert r["engaged"][0]["threshold_um"] == 3.97


def test_no_negative_zero_in_the_table():
    from explorer.commands.check import format_table
    from explorer.verdicts import num
    assert num(-0.0004, 3) == "0.000" and num(-0.0, 3, 9) == "    0.000" and num(-0.0006, 3) == "-0.001"
    r = {"min_h_rg_um": -1e-5, "psi_h_rg_deg": -1e-7, "min_h_gr_um": 2.0, "psi_h_gr_deg": 1.0,
         "min_gap_um": -1e-5, "psi_gap_deg": -1e-7, "backlash_um": -1e-9, "backlash_arcmin": -1e-9,
         "engaged": [{"threshold_um": 5.0, "teeth": -1e-9}], "radial_major_tip_um": -1e-6,
         "radial_major_root_um": 1.0, "radial_minor_tip_um": 1.0, "verdict": "interferes",
         "margins_um": {"h_rg": 0.0, "h_gr": 0.0, "gap": 0.0}, "warnings": [],
         "radii_mm": {k: 1.0 for k in ("flex_reference", "flex_base", "flex_tip", "flex_root", "circ_reference",
                                       "circ_base", "circ_tip", "circ_root", "neutral")},
         "psi_range_deg": [-90.0, 90.0], "psi_samples": 31, "backend": "numpy", "device": "cpu",
         "precision": "float64", "kinematics": "exact", "cam": "cosine", "cam_offset_mm": 0.0}
    text = format_table(r)
    assert "-0.00" not in text and "0.000 µm" in text
    # issue 18's block too: values that round to zero print unsigned
    r.update(tip_land_flex_mm=-1e-9, tip_land_circ_mm=-1e-9, tip_land_flex_m=-1e-9, tip_land_circ_m=-1e-9,
             root_thickness_flex_mm=1.0, root_thickness_flex_m=5.0, root_form_radius_flex_mm=19.81,
             rim_thickness_mm=0.5, youngs_modulus_gpa=206.0, rim_strain=1e-4, rim_strain_max=1e-4,
             psi_rim_strain_max_deg=-1e-9, rim_strain_min=-1e-9, psi_rim_strain_min_deg=90.0,
             rim_stress_mpa=20.6, engaged_near_min_list=[{"threshold_um": 5.0, "teeth": -1e-9}],
             constraints={"min_tip_land_m": 0.2, "met": False, "violations": ["flexspline tip land -5e-09 m < 0.2 m"]})
    text = format_table(r)
    assert "-0.00" not in text and "tooth strength and contact" in text and "strength: FAILS" in text


FLOAT_OPTIONS = ["--module", "--pressure-angle", "--x-flex", "--x-circ", "--ha-flex", "--ha-circ", "--c-flex",
                 "--c-circ", "--w0", "--neutral-radius", "--engaged-threshold", "--margin", "--cam-offset"]


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "-nan", "Infinity"])
@pytest.mark.parametrize("option", FLOAT_OPTIONS)
def test_every_float_option_refuses_non_finite_values_by_name(capsys, option, value):
    rc, out, err = run(capsys, *BASE, *FAST, option, value)
    assert rc == 2 and out == ""
    assert_one_line_error(err, option)
    assert "expected one argument" not in err


@pytest.mark.parametrize("option, value", [("--x-flex", "-1e300"), ("--x-circ", "-1E+3"), ("--w0", "-.5"),
                                           ("--margin", "-5e-1")])
def test_negative_numbers_in_exponent_form_are_values(capsys, option, value):
    rc, out, err = run(capsys, *BASE, *FAST, option, value)
    assert rc == 2 and out == ""
    assert_one_line_error(err, option)
    assert "expected one argument" not in err
    assert run(capsys, *BASE, *FAST, "--x-flex", "-1e-1", "--json")[0] == 0


def test_psi_samples_beyond_the_limit_refused_before_any_work(capsys):
    import time
    t0 = time.perf_counter()
    rc, out, err = run(capsys, *BASE, "--psi-samples", "100000000")
    assert time.perf_counter() - t0 < 5.0               # no sweep was started (it would take hours)
    assert rc == 2 and out == ""
    assert_one_line_error(err, "--psi-samples")
    assert "GB of memory" in err                         # the estimate: 1e8 samples × 4.4 kB


@pytest.mark.parametrize("option, value", [("--z-flex", "1" + "0" * 400), ("--waves", "1" + "0" * 400),
                                           ("--harmonic", "1" + "0" * 400 + ":0.001"),
                                           ("--z-flex", "100001"), ("--waves", "65"), ("--harmonic", "65:0.001"),
                                           ("--module", "1e-9"), ("--module", "1e-300"), ("--ha-flex", "1e300"),
                                           ("--c-circ", "11"), ("--x-circ", "1e300")])
def test_out_of_range_magnitudes_are_one_line(capsys, option, value):
    rc, out, err = run(capsys, *BASE, *FAST, option, value)
    assert rc == 2 and out == ""
    assert_one_line_error(err, option)
    assert "internal error" not in err


# --------------------------------------------------------------------------- fuzzing swg check

def _fuzz_values():
    from hypothesis import strategies as st
    special = st.sampled_from(["nan", "inf", "-inf", "0", "-0", "1e-300", "1e300", "-1e300", "5e-324",
                               "1e308", "abc", ""])
    finite = st.floats(allow_nan=False, allow_infinity=False, width=64).map(repr)
    small = st.floats(-3, 3).map(lambda x: f"{x:.4g}")
    return st.one_of(special, finite, small)


_FUZZ_RC = []     # exit codes of the fuzzed runs


def test_fuzz_check_options_exit_0_finite_or_exit_2_one_line(capsys):
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st
    val = _fuzz_values()
    whole = st.one_of(st.integers(-5, 300).map(str), st.sampled_from(["1" + "0" * 30, "-1", "2.5", "x"]))
    option = st.one_of(
        st.tuples(st.sampled_from(FLOAT_OPTIONS), val),
        st.tuples(st.just("--harmonic"),
                  st.tuples(whole, val, val).map(lambda t: ":".join(t))),
        st.tuples(st.sampled_from(["--waves", "--z-circ", "--z-flex"]), whole),
        st.tuples(st.just("--harmonic"), st.tuples(st.integers(1, 8), st.floats(-0.3, 0.3))
                  .map(lambda t: f"{t[0]}:{t[1]:.3g}")),
        st.tuples(st.just("--harmonic"), st.tuples(st.integers(1, 8), st.floats(-60, 60))   # 1:50 was NaN
                  .map(lambda t: f"{t[0]}:{t[1]:.3g}")),
        st.tuples(st.sampled_from(["--x-flex", "--x-circ"]), st.floats(-1, 1.5).map(lambda x: f"{x:.3g}")),
        st.tuples(st.just("--kinematics"), st.sampled_from(["exact", "first-order", "second-order", ""])),
        st.tuples(st.just("--cam"), st.sampled_from(["cosine", "ellipse", "oval"])),
        st.tuples(st.just("--cam-offset"), st.one_of(val, st.floats(0, 25).map(lambda x: f"{x:.3g}"))),
    )

    @settings(max_examples=250, deadline=None, suppress_health_check=list(HealthCheck), database=None)
    @given(st.lists(option, min_size=1, max_size=4))
    def check(opts):
        argv = ["check", "--z-flex", "200", "--module", "0.2", "--psi-samples", "31", "--backend", "numpy"]
        for o, v in opts:
            argv += [o, v]
        rc = main(argv + ["--json"])
        _FUZZ_RC.append(rc)
        out, err = capsys.readouterr()
        assert "Traceback" not in err and "NaN" not in out and "Infinity" not in out
        assert "internal error" not in err and "Warning" not in err, err
        if rc == 0:
            assert err == ""
            r = json.loads(out)
            nums = [v for v in r.values() if isinstance(v, float)]
            nums += [e["teeth"] for e in r["engaged"]] + list(r["radii_mm"].values())
            assert all(math.isfinite(v) for v in nums)
            assert r["verdict"] in ("interferes", "within_margin", "clear")
        else:
            assert rc == 2, err
            assert out == "" and len(err.splitlines()) == 1 and err.startswith("swg: error:")

    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")       # a NumPy RuntimeWarning on the way is a failure too
        check()
    assert _FUZZ_RC.count(0) >= 30, "too few examples reached an evaluation to mean anything"


# --------------------------------------------------------------------------- issue 17: the kinematics model

EXAMPLE = ["check", "--z-flex", "200", "--z-circ", "202", "--module", "0.2", "--x-flex", "0.3", "--x-circ", "0.7",
           "--w0", "0.2"]
MODELS = {                       # options → (kinematics, cam, cam_offset_mm) as JSON echoes them
    "exact cosine": ([], ("exact", "cosine", 0.0)),
    "first-order": (FIRST_ORDER, ("first-order", "cosine", 0.0)),
    "exact ellipse": (["--cam", "ellipse"], ("exact", "ellipse", 0.0)),
    "ellipse with offset": (["--cam", "ellipse", "--cam-offset", "0.5"], ("exact", "ellipse", 0.5)),
}


def _cam_constant(cam, w0, r_m, t=0.0):
    """The length-fixing constant of a two-wave cam by plain quadrature and root finding (MODEL.md
    §2.1), independent of kernels.kinematics: the cosine cam's c (ρ = r_m + c + (w0 − c) cos 2φ has the
    length 2π r_m) or the ellipse's minor semi-axis b_c (the ellipse a_c = r_m + w0 − t, b_c has the
    perimeter 2π (r_m − t), its offset by t the length 2π r_m)."""
    from scipy.integrate import quad
    from scipy.optimize import brentq
    if cam == "cosine":
        def excess(c):
            a = w0 - c
            return quad(lambda p: math.hypot(r_m + c + a * math.cos(2 * p), 2 * a * math.sin(2 * p)),
                        0, 2 * math.pi, epsabs=1e-13, epsrel=1e-13, limit=200)[0] - 2 * math.pi * r_m
        return brentq(excess, -10 * w0 * w0 / r_m, 0.0, xtol=1e-15)
    a_c = r_m + w0 - t

    def excess(b):
        return quad(lambda u: math.hypot(a_c * math.sin(u), b * math.cos(u)), 0, 2 * math.pi,
                    epsabs=1e-13, epsrel=1e-13, limit=200)[0] - 2 * math.pi * (r_m - t)
    return brentq(excess, 0.5 * a_c, a_c, xtol=1e-15)


@pytest.mark.parametrize("name", MODELS)
def test_the_model_is_echoed_named_and_placed_as_an_independent_computation(capsys, name):
    """JSON and table name the model; the radial clearances of the axes follow from the cam's own
    geometry: at the major axis every model puts the neutral curve w0 out (r_m + w0), at the minor axis
    first-order puts it at r_m − w0, the exact cosine cam at r_m + 2c − w0 and the ellipse at b_c + t
    (the symmetry of the curve puts the quarter-length material point ψ = 90° on the minor axis, its
    normal radial); the flexspline tip sits r_aR − r_m beyond it, the circular spline's tip at r_aG."""
    opts, model = MODELS[name]
    r = run_json(capsys, *EXAMPLE, *FAST, *opts)
    assert (r["kinematics"], r["cam"], r["cam_offset_mm"]) == model
    rc, out, _ = run(capsys, *EXAMPLE, *FAST, *opts)
    assert rc == 0
    words = f"{model[0]}, {model[1]} cam" + (f", offset {model[2]:g} mm" if model[1] == "ellipse" else "")
    assert [ln.strip() for ln in out.splitlines() if "kinematics:" in ln] == [f"kinematics: {words}"]
    rad = r["radii_mm"]
    r_m, w0 = 20.0, 0.2
    tip_out = rad["flex_tip"] - r_m                                # r_aR − r_m
    assert r["radial_major_tip_um"] == pytest.approx((rad["circ_root"] - (r_m + w0 + tip_out)) * 1000, abs=1e-6)
    if model[0] == "first-order":
        rho = r_m - w0
    elif model[1] == "cosine":
        rho = r_m + 2 * _cam_constant("cosine", w0, r_m) - w0
    else:
        rho = _cam_constant("ellipse", w0, r_m, model[2]) + model[2]
    assert r["radial_minor_tip_um"] == pytest.approx((rad["circ_tip"] - (rho + tip_out)) * 1000, abs=1e-6)


def test_the_models_agree_at_the_major_axis_and_part_between_it_and_the_minor(capsys):
    """MODEL.md §2: at ψ = 0 every model places the tooth alike, so the backlash (measured there) is one
    number; the minima (near ±63.6°, engagement entry) differ by the order w0²/r_m (2 µm), the exact
    cosine cam above first-order (MODEL.md §2.2: over 2 µm larger), the ellipse about 1 µm from it."""
    r = {name: run_json(capsys, *EXAMPLE, *opts) for name, (opts, _) in MODELS.items()}
    for name in r:
        assert r[name]["backlash_um"] == pytest.approx(r["exact cosine"]["backlash_um"], abs=1e-6), name
    assert r["exact cosine"]["min_gap_um"] - r["first-order"]["min_gap_um"] > 2.0
    assert 0.5 < abs(r["exact cosine"]["min_gap_um"] - r["exact ellipse"]["min_gap_um"]) < 1.5


def test_the_default_model_is_exact_cosine(capsys):
    assert run_json(capsys, *EXAMPLE, *FAST) == run_json(capsys, *EXAMPLE, *FAST, "--kinematics", "exact",
                                                         "--cam", "cosine")


@pytest.mark.parametrize("name", ["exact cosine", "first-order", "ellipse with offset"])
def test_the_models_match_the_independent_polygon_geometry(capsys, name):
    """Each model's minima, at the ψ the CLI reports, against the brute-force polygons placed by their
    own kinematics (tests/polygon_reference.py, its exact kinematics from tests/polygon_kinematics.py),
    with a harmonic of the wave generator too (in every model a term of the shape)."""
    sys.path.insert(0, str(Path(__file__).parent))
    try:
        import polygon_reference as P
    finally:
        sys.path.pop(0)
    opts, (kin, cam, t) = MODELS[name]
    r = run_json(capsys, *EXAMPLE, *opts, "--harmonic", "4:0.004:-0.002")
    des = dict(z_flex=200, z_circ=202, module=0.2, pressure_angle=math.radians(20.0), x_flex=0.3,
               x_circ=0.7, ha_flex=1.0, ha_circ=1.0, c_flex=0.25, c_circ=0.25, w0=0.2, waves=2,
               harmonics=[(4, 0.004, -0.002)], kinematics=kin, cam=cam, cam_offset=t)
    brute = P.Brute(des)
    for k in ("h_rg", "h_gr", "gap"):
        psi = math.radians(r[f"psi_{k}_deg"])
        assert r[f"min_{k}_um"] == pytest.approx(getattr(brute, k)(psi) * 1000, abs=0.05), k


def test_harmonics_work_in_both_models(capsys):
    for opts in ([], FIRST_ORDER):
        plain = run_json(capsys, *EXAMPLE, *FAST, *opts)
        shaped = run_json(capsys, *EXAMPLE, *FAST, *opts, "--harmonic", "4:0.01")
        assert shaped["kinematics"] == plain["kinematics"]
        assert abs(shaped["min_gap_um"] - plain["min_gap_um"]) > 0.1      # the term changes the shape
        assert shaped["psi_range_deg"] == [-90.0, 90.0]                  # n = 4: still two-fold


MODEL_BAD = [
    (["--cam", "ellipse", "--waves", "3"], "--cam"),                        # the ellipse is a two-wave cam
    (["--cam", "ellipse", "--cam-offset", "25"], "--cam-offset"),           # r_m = 20 mm: no cam left
    (["--cam", "ellipse", "--cam-offset", "19.9"], "--cam-offset"),         # no ellipse of that length
    (["--cam", "ellipse", "--cam-offset", "-0.1"], "--cam-offset"),
    (["--kinematics", "second-order"], "--kinematics"),
    (["--kinematics", ""], "--kinematics"),
    (["--cam", "oval"], "--cam"),
    (["--cam-offset", "0.5"], "--cam-offset"),                              # the cosine cam has none
    (["--cam-offset", "0"], "--cam-offset"),                                # ... not even 0
    (["--kinematics", "first-order", "--cam", "ellipse"], "--cam"),
    (["--kinematics", "first-order", "--cam-offset", "0.5"], "--cam-offset"),
]


@pytest.mark.parametrize("extra,option", MODEL_BAD, ids=[" ".join(e) for e, _ in MODEL_BAD])
def test_bad_model_input_is_one_line_naming_the_option_before_any_work(capsys, monkeypatch, extra, option):
    from explorer.commands import check as C

    def no_backend(*a, **k):
        raise AssertionError("a backend was started for bad input")
    monkeypatch.setattr(C, "get_backend", no_backend)
    rc, out, err = run(capsys, *EXAMPLE, *FAST, *extra)
    assert rc == 2 and out == ""
    assert_one_line_error(err, option)
    assert "design 0 of the batch" not in err


def test_bad_model_input_subprocess_one_line():
    r = subprocess_swg(*EXAMPLE, "--cam", "ellipse", "--waves", "3")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr == "swg: error: --cam: ellipse is a two-wave cam (got waves = 3)\n"


# --------------------------------------------------------------------------- issue 18: tooth strength in swg check

STRENGTH_KEYS = {"tip_land_flex_mm", "tip_land_circ_mm", "tip_land_flex_m", "tip_land_circ_m",
                 "root_thickness_flex_mm", "root_thickness_flex_m", "root_form_radius_flex_mm",
                 "rim_thickness_mm", "youngs_modulus_gpa", "rim_strain", "rim_strain_max",
                 "psi_rim_strain_max_deg", "rim_strain_min", "psi_rim_strain_min_deg", "rim_stress_mpa",
                 "engaged_near_min", "engaged_near_min_list", "backlash_arcmin", "constraints", "strength_ok"}
RIM_KEYS = ("rim_strain", "rim_strain_max", "psi_rim_strain_max_deg", "rim_strain_min", "psi_rim_strain_min_deg")


def _inv(a):
    return math.tan(a) - a


def _iso_tip_thickness(z, m, x, ha, alpha, internal=False):
    """ISO 21771 arc tooth thickness on the tip circle [mm], written here from the standard: external
    s_a = d_a (s/d + inv α − inv α_a), s = m(π/2 + 2ξ tan α); internal (the circular spline, whose tip
    circle is its inner circle; MODEL.md §1: positive ξ_G widens its spaces) s_a = d_a (s/d − inv α +
    inv α_a) with the tooth thickness s = πm − m(π/2 + 2ξ_G tan α); α_a = arccos(d_b / d_a)."""
    d, d_b = z * m, z * m * math.cos(alpha)
    if internal:
        d_a = d + 2 * m * (x - ha)
        s = math.pi * m - m * (math.pi / 2 + 2 * x * math.tan(alpha))
        return d_a * (s / d - _inv(alpha) + _inv(math.acos(d_b / d_a)))
    d_a = d + 2 * m * (x + ha)
    s = m * (math.pi / 2 + 2 * x * math.tan(alpha))
    return d_a * (s / d + _inv(alpha) - _inv(math.acos(d_b / d_a)))


def test_check_strength_json_keys_and_null_rules(capsys):
    plain = run_json(capsys, *EXAMPLE, *FAST)
    assert STRENGTH_KEYS <= set(plain)
    for k in RIM_KEYS + ("rim_stress_mpa", "rim_thickness_mm", "youngs_modulus_gpa"):
        assert plain[k] is None, k
    assert plain["constraints"] == {"met": True, "violations": []} and plain["strength_ok"] is True
    assert plain["engaged_near_min"] == plain["engaged_near_min_list"][0]["teeth"]
    assert [e["threshold_um"] for e in plain["engaged_near_min_list"]] == [e["threshold_um"] for e in plain["engaged"]]
    rim = run_json(capsys, *EXAMPLE, *FAST, "--rim-thickness", "0.5")
    assert rim["rim_thickness_mm"] == 0.5 and rim["youngs_modulus_gpa"] is None and rim["rim_stress_mpa"] is None
    assert all(isinstance(rim[k], float) for k in RIM_KEYS)
    both = run_json(capsys, *EXAMPLE, *FAST, "--rim-thickness", "0.5", "--youngs-modulus", "206")
    assert both["youngs_modulus_gpa"] == 206.0
    assert both["rim_stress_mpa"] == pytest.approx(206e3 * both["rim_strain"], rel=1e-14)   # σ = E ε, GPa → MPa
    # the rim's inputs change nothing else
    drop = set(STRENGTH_KEYS) - {"backlash_arcmin", "engaged_near_min", "engaged_near_min_list"}
    for r in (rim, both):
        assert {k: v for k, v in r.items() if k not in drop} == {k: v for k, v in plain.items() if k not in drop}


def test_check_strength_values_are_kernels_strength(capsys):
    """Plumbing: the JSON carries kernels.strength.metrics' numbers for the same design and backend."""
    from kernels import model as M
    from kernels import reference as R
    from kernels import strength as S
    from kernels.backends import get_backend
    r = run_json(capsys, *EXAMPLE, *FAST, "--rim-thickness", "0.5", "--youngs-modulus", "206",
                 "--engaged-threshold", "5", "--engaged-threshold", "20")
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2)
    be = get_backend("numpy")
    opts = R.Options(psi_samples=181, engaged_thresholds=(0.005, 0.020))
    st = S.metrics(d, be.evaluate(d, opts), be, opts.engaged_thresholds, 181, 0.5, 206.0)
    for key, k in [("tip_land_flex_mm", "tip_land_flex"), ("tip_land_circ_mm", "tip_land_circ"),
                   ("root_thickness_flex_mm", "root_thickness_flex"), ("root_form_radius_flex_mm", "root_form_radius_flex"),
                   ("rim_strain", "rim_strain"), ("rim_strain_max", "rim_strain_max"),
                   ("rim_strain_min", "rim_strain_min"), ("rim_stress_mpa", "rim_stress"),
                   ("backlash_arcmin", "backlash_arcmin")]:
        assert r[key] == float(st[k][0]), key
    assert r["psi_rim_strain_max_deg"] == math.degrees(st["psi_rim_strain_max"][0])
    assert r["psi_rim_strain_min_deg"] == math.degrees(st["psi_rim_strain_min"][0])
    assert [e["teeth"] for e in r["engaged_near_min_list"]] == st["engaged_near_min"][0].tolist()
    assert r["engaged_near_min"] == r["engaged_near_min_list"][0]["teeth"]
    for k in ("tip_land_flex", "tip_land_circ", "root_thickness_flex"):
        assert r[f"{k}_m"] == pytest.approx(r[f"{k}_mm"] / 0.2, rel=1e-15)


@pytest.mark.parametrize("xr,xg,alpha", [(0.3, 0.7, 20.0), (0.0, 0.5, 20.0), (1.0, -0.3, 25.0), (0.6, 1.1, 18.0)])
def test_check_tip_lands_match_iso_21771(capsys, xr, xg, alpha):
    r = run_json(capsys, "check", "--z-flex", "200", "--module", "0.2", "--x-flex", str(xr), "--x-circ", str(xg),
                 "--pressure-angle", str(alpha), "--w0", "0.2", *FAST)
    a = math.radians(alpha)
    flex = _iso_tip_thickness(200, 0.2, xr, 1.0, a)
    circ = _iso_tip_thickness(202, 0.2, xg, 1.0, a, internal=True)
    assert r["tip_land_flex_mm"] == pytest.approx(flex, abs=1e-9)
    assert r["tip_land_circ_mm"] == pytest.approx(circ, abs=1e-9)
    assert r["tip_land_flex_m"] == pytest.approx(flex / 0.2, abs=1e-8)
    assert r["tip_land_circ_m"] == pytest.approx(circ / 0.2, abs=1e-8)


@pytest.mark.parametrize("waves", [2, 3])
def test_check_rim_strain_first_order_is_the_thin_ring_formula(capsys, waves):
    """First-order kinematics, the cosine cam w = w0 cos n_wψ: κ − 1/r_m = −(w + w″)/r_m² =
    (n_w² − 1) w0 cos n_wψ / r_m², so the outer fibre's ε = (t/2)(κ − 1/r_m) peaks at
    t w0 (n_w² − 1)/(2 r_m²) on the major axis (ψ = 0) and is as negative at ψ = 180°/n_w."""
    t, w0, r_m = 0.5, 0.2, 20.0
    r = run_json(capsys, "check", "--z-flex", "200", "--module", "0.2", "--x-flex", "0.3", "--x-circ", "0.7",
                 "--w0", str(w0), "--waves", str(waves), *FIRST_ORDER, *FAST, "--rim-thickness", str(t),
                 "--youngs-modulus", "200")
    peak = t * w0 * (waves ** 2 - 1) / (2 * r_m ** 2)
    assert r["rim_strain"] == pytest.approx(peak, rel=1e-9)
    assert r["rim_strain_max"] == pytest.approx(peak, rel=1e-9)
    assert r["rim_strain_min"] == pytest.approx(-peak, rel=1e-9)
    assert r["psi_rim_strain_max_deg"] == pytest.approx(0.0, abs=1e-6)
    # ε_min where cos n_wψ = −1: ψ = 180°/n_w + k·360°/n_w (the sampling picks one of them)
    k = (r["psi_rim_strain_min_deg"] - 180.0 / waves) / (360.0 / waves)
    assert k == pytest.approx(round(k), abs=1e-8)
    assert r["rim_stress_mpa"] == pytest.approx(200e3 * peak, rel=1e-9)


def test_check_engaged_near_min_against_the_curve(capsys, tmp_path):
    """Teeth within ε of the closest approach: never fewer than the absolute count at ε, the same
    where the design touches or interferes (min gap ≤ 0), and the curve's own measure below
    max(min gap, 0) + ε (engaged_from_curve, written again in this file)."""
    for design, touches in ((CLEAR_38, False), (INTERFERES_17, True), (EXAMPLE, False)):
        path = tmp_path / "c.csv"
        th = ("--engaged-threshold", "5", "--engaged-threshold", "12.5")
        r = run_json(capsys, *design, *FAST, *th, "--curve", str(path), "--overwrite")
        assert (r["min_gap_um"] <= 0) == touches
        _, rows = read_curve(path)
        for e, near in zip(r["engaged"], r["engaged_near_min_list"]):
            assert near["threshold_um"] == e["threshold_um"]
            # the same measure, but evaluate sums a mirror-symmetric cycle's halves: equal to rounding
            assert near["teeth"] >= e["teeth"] * (1 - 1e-12)
            if touches:
                assert near["teeth"] == pytest.approx(e["teeth"], rel=1e-12)
            else:
                assert near["teeth"] > e["teeth"]          # it does not vanish with the margin
            level = max(r["min_gap_um"], 0.0) + e["threshold_um"]
            assert near["teeth"] == pytest.approx(engaged_from_curve(rows, level), abs=1e-3)


STRENGTH_BAD = [
    (["--rim-thickness", "0"], "--rim-thickness"),
    (["--rim-thickness", "-0.5"], "--rim-thickness"),
    (["--youngs-modulus", "206"], "--youngs-modulus"),
    (["--rim-thickness", "0.5", "--youngs-modulus", "0"], "--youngs-modulus"),
    (["--max-rim-strain", "0.002"], "--max-rim-strain"),
    (["--rim-thickness", "0.5", "--max-rim-stress", "300"], "--max-rim-stress"),
    (["--min-tip-land", "-1"], "--min-tip-land"),
    (["--min-tip-land", "0"], "--min-tip-land"),
    (["--min-root-thickness", "-0.1"], "--min-root-thickness"),
    (["--rim-thickness", "inf"], "--rim-thickness"),
]


@pytest.mark.parametrize("extra,option", STRENGTH_BAD, ids=[" ".join(e) for e, _ in STRENGTH_BAD])
def test_check_bad_strength_input_is_one_line_naming_the_option(capsys, monkeypatch, extra, option):
    from explorer.commands import check as C

    def no_backend(*a, **k):
        raise AssertionError("a backend was started for bad input")
    monkeypatch.setattr(C, "get_backend", no_backend)
    rc, out, err = run(capsys, *EXAMPLE, *FAST, *extra)
    assert rc == 2 and out == ""
    assert_one_line_error(err, option)


def test_check_violated_constraint_in_json_and_table(capsys):
    """The example's tip lands are 0.809 m and 0.843 m: --min-tip-land 0.9 fails both, 0.82 the
    flexspline's only, 0.5 neither; the clearance verdict stays as it is."""
    plain = run_json(capsys, *EXAMPLE, *FAST)
    r = run_json(capsys, *EXAMPLE, *FAST, "--min-tip-land", "0.9")
    assert r["verdict"] == plain["verdict"] == "clear" and r["feasible"] is True
    assert r["strength_ok"] is False
    c = r["constraints"]
    assert c["min_tip_land_m"] == 0.9 and c["met"] is False and len(c["violations"]) == 2
    assert "flexspline tip land" in c["violations"][0] and "circular spline tip land" in c["violations"][1]
    one = run_json(capsys, *EXAMPLE, *FAST, "--min-tip-land", "0.82")
    assert one["constraints"]["violations"] == [f"flexspline tip land {one['tip_land_flex_m']:.4g} m < 0.82 m"]
    rc, out, _ = run(capsys, *EXAMPLE, *FAST, "--min-tip-land", "0.9")
    lines = out.splitlines()
    i = next(n for n, ln in enumerate(lines) if ln.strip().startswith("verdict:"))
    assert lines[i].strip().startswith("verdict: FEASIBLE")
    assert lines[i + 1].strip() == "strength: FAILS (" + "; ".join(c["violations"]) + ")"
    ok = run_json(capsys, *EXAMPLE, *FAST, "--min-tip-land", "0.5")
    assert ok["strength_ok"] is True and ok["constraints"] == {"min_tip_land_m": 0.5, "met": True, "violations": []}
    rc, out, _ = run(capsys, *EXAMPLE, *FAST, "--min-tip-land", "0.5")
    assert "strength: OK" in out
    rc, out, _ = run(capsys, *EXAMPLE, *FAST)                   # no limit given: no strength verdict
    assert "strength:" not in out


def test_check_strength_block_in_the_table(capsys):
    argv = (*EXAMPLE, *FAST, "--rim-thickness", "0.5", "--youngs-modulus", "206", "--engaged-threshold", "5",
            "--engaged-threshold", "10")
    r = run_json(capsys, *argv)
    rc, out, err = run(capsys, *argv)
    assert rc == 0 and err == ""
    assert "tooth strength and contact" in out
    line = lambda start: next(ln for ln in out.splitlines() if ln.strip().startswith(start))
    assert f"{r['tip_land_flex_mm']:.4f} mm" in line("tip land, flexspline")
    assert f"{r['tip_land_flex_m']:.3f} m" in line("tip land, flexspline")
    assert f"{r['tip_land_circ_mm']:.4f} mm" in line("tip land, circular spline")
    assert f"{r['root_thickness_flex_mm']:.4f} mm" in line("root thickness")
    assert f"{r['rim_strain']:.6f}" in line("rim bending strain")
    assert f"{r['psi_rim_strain_min_deg']:.3f}°" in line("outer fibre, smallest")
    assert f"{r['rim_stress_mpa']:.2f} MPa" in line("rim bending stress")
    for e in r["engaged_near_min_list"]:
        assert f"{e['teeth']:.2f}" in line(f"teeth within {e['threshold_um']:g} µm")
    rc, out, _ = run(capsys, *EXAMPLE, *FAST)
    assert "rim bending" not in out and "tip land, flexspline" in out


def test_check_tip_land_warning_stays(capsys):
    # a long addendum on a large shift: the flexspline tip land 0.183 m, below the 0.2 m of the model's
    # warning (kernels.model.warning_items), which is still there, its figure the JSON's
    r = run_json(capsys, "check", "--z-flex", "200", "--module", "0.2", "--x-flex", "2.0", "--x-circ", "2.4",
                 "--ha-flex", "1.5", "--w0", "0.2", *FAST)
    assert r["tip_land_flex_m"] == pytest.approx(_iso_tip_thickness(200, 0.2, 2.0, 1.5, math.radians(20)) / 0.2,
                                                 abs=1e-8)
    assert r["tip_land_flex_m"] < 0.2
    assert [w for w in r["warnings"] if "tip land" in w] == [
        f"flexspline tip land narrower than 0.2 m ({r['tip_land_flex_mm'] * 1000:.6g} µm)"]
