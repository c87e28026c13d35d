"""Study files (explorer.study): parsing, defaults, and the bad-study matrix, each problem one
StudyError naming the dotted key; through the CLI, exit code 2 and one line on stderr."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from explorer import study as S
from explorer.cli import main

ROOT = Path(__file__).resolve().parents[1]

GOOD = """
[gear]
z_flex = 200
module = 0.2
[grid]
x_flex = {start = 0.0, stop = 0.6, num = 4}
x_circ = {start = 0.4, stop = 1.0, num = 3}
w0_mm = {values = [0.19, 0.2]}
[psi]
samples = 32
[evaluation]
backend = "numpy"
chunk_designs = 5
engaged_thresholds_um = [5.0, 10.0]
margin_h_rg_um = 1.0
margin_h_gr_um = 1.0
margin_gap_um = 2.0
[output]
path = "tiny.h5"
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_good_study(tmp_path):
    s = S.load(write(tmp_path, GOOD))
    assert s.shape == (4, 3, 2) and s.n_designs == 24 and s.n_chunks == 5
    assert s.gear["z_circ"] == 202 and s.gear["pressure_angle_deg"] == 20.0
    assert s.margins_um == {"h_rg": 1.0, "h_gr": 1.0, "gap": 2.0}
    o = s.options()
    assert o.engaged_thresholds == (0.005, 0.01) and o.margin_gap == pytest.approx(0.002)
    d = s.design(5, 7)   # C order: index 5 = (0, 2, 1), 6 = (1, 0, 0)
    np.testing.assert_allclose(d.x_flex, [0.0, 0.2])
    np.testing.assert_allclose(d.x_circ, [1.0, 0.4])
    np.testing.assert_allclose(d.w0, [0.2, 0.19])
    assert abs(d.pressure_angle - np.radians(20)) < 1e-15
    assert s.output_path == str(tmp_path / "tiny.h5")
    assert len(s.sha256) == 64


BAD = [
    ("unknown key", ("[psi]\nsamples = 32", "[psi]\nsamples = 32\nsample = 3"), "psi.sample"),
    ("unknown table", ("[output]", "[outputs]\n[output]"), "outputs"),
    ("wrong type", ("z_flex = 200", 'z_flex = "200"'), "gear.z_flex"),
    ("wrong type float", ("module = 0.2", "module = true"), "gear.module"),
    ("empty range", ("num = 4", "num = 0"), "grid.x_flex.num"),
    ("reversed range", ("start = 0.0, stop = 0.6", "start = 0.7, stop = 0.6"), "grid.x_flex.stop"),
    ("unknown axis key", ("num = 4}", "num = 4, step = 1}"), "grid.x_flex.step"),
    ("empty values", ("values = [0.19, 0.2]", "values = []"), "grid.w0_mm.values"),
    ("invalid gear", ("z_flex = 200", "z_flex = 200\nz_circ = 198"), "gear.z_circ"),
    ("invalid w0 on grid", ("values = [0.19, 0.2]", "values = [0.19, 3.0]"), "grid.w0_mm"),
    ("bad precision", ('backend = "numpy"', 'backend = "numpy"\nprecision = "half"'), "evaluation.precision"),
    ("bad harmonic", ("[psi]", "[wave_generator]\nharmonics = [[4, 0.01]]\n[psi]"),
     "wave_generator.harmonics[0]"),
    # issue 17: the kinematics model
    ("unknown kinematics", ("[psi]", '[wave_generator]\nkinematics = "second-order"\n[psi]'),
     "wave_generator.kinematics"),
    ("kinematics not a string", ("[psi]", "[wave_generator]\nkinematics = 1\n[psi]"), "wave_generator.kinematics"),
    ("unknown cam", ("[psi]", '[wave_generator]\ncam = "oval"\n[psi]'), "wave_generator.cam"),
    ("ellipse with 3 waves", ("module = 0.2", 'module = 0.2\nwaves = 3\n[wave_generator]\ncam = "ellipse"'),
     "wave_generator.cam"),
    ("ellipse with first-order", ("[psi]", '[wave_generator]\ncam = "ellipse"\nkinematics = "first-order"\n[psi]'),
     "wave_generator.cam"),
    ("offset with the cosine cam", ("[psi]", "[wave_generator]\ncam_offset_mm = 0.5\n[psi]"),
     "wave_generator.cam_offset_mm"),
    ("offset 0 with the cosine cam", ("[psi]", "[wave_generator]\ncam_offset_mm = 0.0\n[psi]"),
     "wave_generator.cam_offset_mm"),
    ("negative offset", ("[psi]", '[wave_generator]\ncam = "ellipse"\ncam_offset_mm = -0.5\n[psi]'),
     "wave_generator.cam_offset_mm"),
    ("offset leaving no cam", ("[psi]", '[wave_generator]\ncam = "ellipse"\ncam_offset_mm = 25.0\n[psi]'),
     "wave_generator.cam_offset_mm"),
    ("no ellipse of the rim's length", ("[psi]", '[wave_generator]\ncam = "ellipse"\ncam_offset_mm = 19.7\n[psi]'),
     "wave_generator.cam_offset_mm"),
    # issue 18: tooth strength and constraints
    ("negative tip land limit", ("[output]", "[constraints]\nmin_tip_land_m = -0.2\n[output]"),
     "constraints.min_tip_land_m"),
    ("zero root thickness limit", ("[output]", "[constraints]\nmin_root_thickness_m = 0\n[output]"),
     "constraints.min_root_thickness_m"),
    ("limit not a number", ("[output]", '[constraints]\nmin_tip_land_m = "0.2"\n[output]'),
     "constraints.min_tip_land_m"),
    ("unknown constraint", ("[output]", "[constraints]\nmin_tip_land = 0.2\n[output]"), "constraints.min_tip_land"),
    ("rim strain limit without a rim", ("[output]", "[constraints]\nmax_rim_strain = 0.002\n[output]"),
     "constraints.max_rim_strain"),
    ("rim stress limit without E", ("[output]", "[strength]\nrim_thickness_mm = 0.5\n"
                                    "[constraints]\nmax_rim_stress_mpa = 400\n[output]"), "constraints.max_rim_stress_mpa"),
    ("zero rim thickness", ("[output]", "[strength]\nrim_thickness_mm = 0.0\n[output]"), "strength.rim_thickness_mm"),
    ("E without a rim", ("[output]", "[strength]\nyoungs_modulus_gpa = 206\n[output]"), "strength.youngs_modulus_gpa"),
    ("negative E", ("[output]", "[strength]\nrim_thickness_mm = 0.5\nyoungs_modulus_gpa = -1\n[output]"),
     "strength.youngs_modulus_gpa"),
    ("engaged_near_min not a bool", ('backend = "numpy"', 'backend = "numpy"\nengaged_near_min = 1'),
     "evaluation.engaged_near_min"),
]


@pytest.mark.parametrize("what, edit, key", BAD, ids=[b[0] for b in BAD])
def test_bad_study(tmp_path, capsys, what, edit, key):
    old, new = edit
    assert old in GOOD
    p = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(S.StudyError) as e:
        S.load(p)
    assert e.value.key == key
    rc = main(["run", str(p)])
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"swg: error: {key}: ")
    assert not (tmp_path / "tiny.h5").exists()     # refused before any work


def test_bad_study_subprocess(tmp_path):
    p = write(tmp_path, GOOD.replace("z_flex = 200", "z_flex = 200\nz_circ = 198"))
    r = subprocess.run([sys.executable, "-m", "explorer.cli", "run", str(p)], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "gear.z_circ" in r.stderr and "Traceback" not in r.stderr


def test_not_toml_and_missing(tmp_path, capsys):
    p = write(tmp_path, "[gear\nz_flex = 1")
    assert main(["run", str(p)]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "nope.toml" in capsys.readouterr().err


def test_shipped_studies_parse():
    for name in ("quickstart.toml", "exhaustive-map.toml"):
        s = S.load(ROOT / "studies" / name)
        assert s.n_designs > 0
    ex = S.load(ROOT / "studies" / "exhaustive-map.toml")
    assert ex.shape == (201, 201, 13) and ex.psi_samples == 721 and ex.precision == "float32"


# --------------------------------------------------------------------------- issue 15: bad input, resources

def refused_key(tmp_path, capsys, text, key, word=None):
    """The study is refused naming ``key``: StudyError, and one line with exit 2 through the CLI."""
    p = write(tmp_path, text)
    with pytest.raises(S.StudyError) as e:
        S.load(p)
    assert e.value.key == key, e.value
    if word:
        assert word in e.value.rule, e.value.rule
    rc = main(["run", str(p), "--no-progress"])
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and err.count("\n") == 1 and err.startswith(f"swg: error: {key}: ")
    assert not (tmp_path / "tiny.h5").exists()


def test_margin_um_with_per_metric_margins_refused(tmp_path, capsys):
    text = GOOD.replace("margin_h_rg_um = 1.0\n", "margin_um = 1.0\n", 1)
    refused_key(tmp_path, capsys, text, "evaluation.margin_h_gr_um", "not both")


@pytest.mark.parametrize("key", ["margin_h_rg_um", "margin_gap_um"])
def test_negative_margins_refused(tmp_path, capsys, key):
    refused_key(tmp_path, capsys, GOOD.replace(f"{key} = ", f"{key} = -", 1), f"evaluation.{key}", "≥ 0")


def test_negative_margin_um_refused(tmp_path, capsys):
    text = GOOD.replace("margin_h_rg_um = 1.0\nmargin_h_gr_um = 1.0\nmargin_gap_um = 2.0\n", "margin_um = -5.0\n")
    refused_key(tmp_path, capsys, text, "evaluation.margin_um", "≥ 0")


def test_huge_shift_range_refused_without_warnings(tmp_path, capsys):
    import warnings
    text = GOOD.replace("x_circ = {start = 0.4, stop = 1.0, num = 3}",
                        "x_circ = {start = -1e308, stop = 1e308, num = 3}")
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # a NumPy overflow warning fails the test
        refused_key(tmp_path, capsys, text, "grid.x_circ.start", "profile shift")


def test_deeply_nested_values_are_one_line(tmp_path, capsys):
    nested = "[" * 500 + "]" * 500
    refused_key(tmp_path, capsys, GOOD.replace("[psi]", f"[wave_generator]\nharmonics = {nested}\n[psi]"),
                str(tmp_path / "s.toml"), "nested")
    shallow = "[" * 200 + "]" * 200             # tomllib reads it: the harmonic is refused, in one short line
    refused_key(tmp_path, capsys, GOOD.replace("[psi]", f"[wave_generator]\nharmonics = {shallow}\n[psi]"),
                "wave_generator.harmonics[0]")


@pytest.mark.parametrize("edit, key", [
    (("num = 4}", "num = 1000000000}"), "grid.x_flex.num"),                    # 8 GB for the axis alone
    (("samples = 32", "samples = 1000000000"), "psi.samples"),
    (("num = 4}", "num = 10000000}"), "grid"),            # 1e7 × 3 × 2 = 6e7 designs
])
def test_resource_limits_before_any_array(tmp_path, capsys, edit, key, monkeypatch):
    import time
    text = GOOD.replace(*edit, 1)
    if key == "grid":       # 1e7 × 3 × 2 = 6e7 designs: refused here by a lowered grid limit
        monkeypatch.setattr(S.M, "MAX_GRID_DESIGNS", 10**7)
    t0 = time.perf_counter()
    refused_key(tmp_path, capsys, text, key)
    assert time.perf_counter() - t0 < 10.0


def test_results_file_larger_than_the_free_disk_refused(tmp_path, capsys, monkeypatch):
    import shutil
    from collections import namedtuple
    s = S.load(write(tmp_path, GOOD))
    need = S.results_file_bytes(s)
    # 24 designs, float64, 2 thresholds: (10 + 2) × 8 + 1 bytes each, and the tip lands, root thickness
    # and backlash in arcmin 4 × 8 more (issue 18), plus the axes and 1 MiB of headers
    assert need == 24 * (97 + 32) + 8 * (4 + 3 + 2 + 5) + (1 << 20)
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(need, 0, need - 1))
    refused_key(tmp_path, capsys, GOOD, "output.path", "free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(need, 0, need))
    S.load(write(tmp_path, GOOD))


@pytest.mark.parametrize("grid", [
    "x_flex = {start = 0.0, stop = 4.6, num = 6}\nx_circ = {values = [0.4, 1.0]}\nw0_mm = {values = [0.19, 0.45]}",
    "x_flex = {values = [-3.0, 0.0]}\nx_circ = {values = [0.5]}\nw0_mm = {start = 0.1, stop = 0.5, num = 5}",
    "x_flex = {values = [0.0, 6.0]}\nx_circ = {values = [0.5]}",                # a pointed tooth
    "x_flex = {values = [0.0]}\nx_circ = {values = [-6.0, 0.5, 1.0]}",         # circular spline tip
    "x_flex = {values = [0.0]}\nx_circ = {values = [0.5]}\nw0_mm = {values = [0.2, 2.5]}",
])
def test_grid_validation_by_axes_equals_the_whole_grid(tmp_path, grid):
    # every design at once (the grid as one batch, as before) against the axis-by-axis validation
    text = GOOD.replace(GOOD[GOOD.index("x_flex ="):GOOD.index("[psi]")], grid + "\n")
    data = __import__("tomllib").loads(text)
    try:
        study = S.load(write(tmp_path, text))
    except S.StudyError as e:
        with pytest.raises(S.M.InputError) as full:
            lazy = S.parse({**data, "grid": {}})            # the gear alone, then the whole grid
            axes = {a: S._axis_values(S._axis(f"grid.{S.AXIS_KEYS[a]}", data["grid"][S.AXIS_KEYS[a]], 1e9, ""))
                    for a in S.AXES if S.AXIS_KEYS[a] in data["grid"]}
            d = lazy.design(0, 1)
            mesh = np.meshgrid(*[axes.get(a, np.array([getattr(d, a)[0]])) for a in S.AXES], indexing="ij")
            S.M.validate(d.with_(x_flex=mesh[0].ravel(), x_circ=mesh[1].ravel(), w0=mesh[2].ravel()))
        assert S.KEY_OF_PARAM[full.value.param] == e.key
        return
    full = S.M.validate(study.design())
    assert sorted(study.warnings) == sorted(full)
    if "4.6" in grid:          # narrow tip lands and a pitch-circle miss: the counts were compared
        assert len(full) == 2


# --------------------------------------------------------------------------- issue 17: the kinematics model

def test_the_model_defaults_to_exact_cosine_and_reaches_every_design(tmp_path):
    s = S.load(write(tmp_path, GOOD))
    assert s.model == ("exact", "cosine", 0.0) and not s.model_given
    d = s.design(0, 7)
    assert (d.kinematics, d.cam, d.cam_offset) == ("exact", "cosine", 0.0)
    text = GOOD.replace("[psi]", '[wave_generator]\ncam = "ellipse"\ncam_offset_mm = 0.5\n[psi]')
    e = S.load(write(tmp_path, text, "e.toml"))
    assert e.model == ("exact", "ellipse", 0.5) and e.model_given
    d = e.design(3, 9)
    assert (d.kinematics, d.cam, d.cam_offset) == ("exact", "ellipse", 0.5)
    f = S.load(write(tmp_path, GOOD.replace("[psi]", '[wave_generator]\nkinematics = "first-order"\n[psi]'),
                     "f.toml"))
    assert f.model == ("first-order", "cosine", 0.0) and f.model_given
    # the defaults written out are the same study (another text, so another hash)
    same = S.load(write(tmp_path, GOOD.replace("[psi]", '[wave_generator]\nkinematics = "exact"\ncam = "cosine"'
                                                        '\n[psi]'), "x.toml"))
    assert same.model == s.model and same.model_given and same.sha256 != s.sha256


def test_the_shipped_studies_use_the_default_model_and_show_its_keys():
    """make demo and studies/*.toml run the default (exact) model, with the keys written out, commented,
    so that a user sees them."""
    import tomllib
    for path in sorted((ROOT / "studies").glob("*.toml")):
        s = S.load(path)
        assert s.model == ("exact", "cosine", 0.0), path.name
        assert "kinematics" not in tomllib.loads(path.read_text()).get("wave_generator", {})
        text = path.read_text()
        for key in ("# kinematics = ", "# cam = ", "# cam_offset_mm = "):
            assert key in text, (path.name, key)


def test_psi_samples_rules_are_defined_once():
    """The default is kernels.reference.Options'; the least (16) and the most (kernels.model's) are one
    function's, for the study file and the commands alike."""
    from explorer import schema
    from explorer.errors import UsageError
    from kernels import model as M
    from kernels import reference as R
    assert schema.DEFAULT_PSI_SAMPLES == R.Options().psi_samples == S.SCHEMA["psi"]["samples"][1]
    assert schema.check_psi_samples(schema.MIN_PSI_SAMPLES, "k") == 16
    assert schema.check_psi_samples(M.MAX_PSI_SAMPLES, "k") == M.MAX_PSI_SAMPLES
    for k in (schema.MIN_PSI_SAMPLES - 1, M.MAX_PSI_SAMPLES + 1):
        with pytest.raises(S.StudyError) as e:
            schema.check_psi_samples(k, "psi.samples")
        assert e.value.key == "psi.samples"
        with pytest.raises(UsageError) as u:
            schema.check_psi_samples(k, "--psi-samples", UsageError)
        assert u.value.param == "--psi-samples"
    from explorer.commands import check, plot  # noqa: F401  the parsers take the one default
    from explorer.cli import build_parser
    p = build_parser()
    assert p.parse_args(["check", "--z-flex", "200", "--module", "0.2"]).psi_samples == schema.DEFAULT_PSI_SAMPLES
    assert p.parse_args(["plot", "clearance", "-o", "x.png"]).psi_samples == schema.DEFAULT_PSI_SAMPLES
    import inspect
    from explorer import plots
    for fn in (plots.clearance_figure, plots.mesh_figure):
        assert inspect.signature(fn).parameters["psi_samples"].default == schema.DEFAULT_PSI_SAMPLES


# --------------------------------------------------------------------------- issue 18: tooth strength

def test_strength_and_constraints_tables(tmp_path):
    """[strength] and [constraints] read into the study (mm, GPa, limits as given); without them no
    rim inputs, no constraints, and engaged_near_min off unless the file turns it on."""
    s = S.load(write(tmp_path, GOOD))
    assert s.rim_thickness_mm is None and s.youngs_modulus_gpa is None and not s.constraints.any
    assert s.engaged_near_min is S.ENGAGED_NEAR_MIN_DEFAULT is False and not s.engaged_near_min_given
    text = GOOD.replace('backend = "numpy"', 'backend = "numpy"\nengaged_near_min = true').replace(
        "[output]", "[strength]\nrim_thickness_mm = 0.6\nyoungs_modulus_gpa = 206\n[constraints]\n"
        "min_tip_land_m = 0.25\nmin_root_thickness_m = 1.5\nmax_rim_strain = 0.002\nmax_rim_stress_mpa = 450\n[output]")
    s = S.load(write(tmp_path, text))
    assert (s.rim_thickness_mm, s.youngs_modulus_gpa) == (0.6, 206.0)
    c = s.constraints
    assert (c.min_tip_land_m, c.min_root_thickness_m, c.max_rim_strain, c.max_rim_stress_mpa) == (0.25, 1.5, 0.002, 450.0)
    assert s.engaged_near_min and s.engaged_near_min_given
