"""``swg info`` (explorer.commands.info) through explorer.cli.main: the gear, wave generator and
margins of a study file as its attributes hold them, ξ without the CF unit "1", no "-0.0000", and a
closed pipe ending quietly (issue 15.12/15.13)."""
from __future__ import annotations

import os
import re
import shutil
import sys

import h5py
import numpy as np
import pytest

from explorer.cli import main
from test_results import make_store


@pytest.fixture(scope="module")
def doctored(tmp_path_factory):
    """The tiny store with a wave-generator harmonic, a neutral radius, distinct margins, and a metric
    whose least value is a negative zero after rounding."""
    src = make_store(tmp_path_factory)
    dst = tmp_path_factory.mktemp("info") / "d.h5"
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:
        f.attrs["harmonics_mm"] = np.array([[4.0, 0.002, -0.001]])
        f.attrs["neutral_radius_mm"] = 19.9
        f.attrs["margin_h_rg_um"], f.attrs["margin_h_gr_um"], f.attrs["margin_gap_um"] = 1.5, 2.0, 2.5
        v = f["radial_minor_tip"][...]
        f["radial_minor_tip"][...] = np.linspace(-1e-6, 0.5, v.size).reshape(v.shape)
    return dst


def _info(capsys, path):
    assert main(["info", str(path)]) == 0
    return capsys.readouterr().out


def _value(text, label):
    """The rest of the line that starts with ``label`` (after the padding)."""
    m = re.search(rf"^\s+{re.escape(label)}\s+(.*)$", text, re.M)
    assert m, label
    return m.group(1)


def test_gear_wave_generator_and_margins(doctored, capsys):
    out = _info(capsys, doctored)
    with h5py.File(doctored, "r") as f:
        a = dict(f.attrs)
    assert _value(out, "teeth Z_R / Z_G") == f"{int(a['gear_z_flex'])} / {int(a['gear_z_circ'])}"
    assert _value(out, "module m") == f"{float(a['gear_module_mm']):g} mm"
    assert _value(out, "pressure angle α0") == f"{float(a['gear_pressure_angle_deg']):g} deg"
    assert _value(out, "addendum h_a* R / G") == f"{float(a['gear_ha_flex']):g} / {float(a['gear_ha_circ']):g}"
    assert _value(out, "tip clearance c* R / G") == f"{float(a['gear_c_flex']):g} / {float(a['gear_c_circ']):g}"
    assert _value(out, "waves n_w") == f"{int(a['gear_waves'])}"
    assert _value(out, "extra harmonics") == "n = 4: a 0.002 mm, b -0.001 mm"
    assert _value(out, "neutral radius r_m") == "19.9 mm"
    assert _value(out, "margins h_RG / h_GR / gap") == "1.5 / 2 / 2.5 µm"
    assert _value(out, "ψ samples") == f"{int(a['psi_samples'])}"


def test_default_neutral_radius_is_r_R(tmp_path_factory, capsys):
    src = make_store(tmp_path_factory)
    out = _info(capsys, src)
    with h5py.File(src, "r") as f:
        r_r = float(f.attrs["gear_module_mm"]) * int(f.attrs["gear_z_flex"]) / 2     # r_R = m Z_R / 2
        assert "neutral_radius_mm" not in f.attrs
    assert _value(out, "neutral radius r_m") == f"r_R = {r_r:g} mm (default)"
    assert _value(out, "extra harmonics") == "none"


def test_dimensionless_axes_show_no_unit_one(doctored, capsys):
    out = _info(capsys, doctored)
    with h5py.File(doctored, "r") as f:
        assert f["x_flex"].attrs["units"] == "1"           # the file keeps the CF convention
        assert f["engaged_teeth"].attrs["units"] == "1"
    for name in ("x_flex", "x_circ"):
        line = _value(out, name)
        assert line.endswith("–") and not line.endswith(" 1"), line
    assert _value(out, "w0").endswith("mm")


def test_no_negative_zero(doctored, capsys):
    out = _info(capsys, doctored)
    with h5py.File(doctored, "r") as f:
        lo = float(f["radial_minor_tip"][...].min())
    assert lo < 0 and f"{lo:.4f}" == "-0.0000"             # what the old format printed
    line = _value(out, "radial_minor_tip")
    assert line.split()[0] == "0.0000", line
    assert "-0.0000" not in out


def test_closed_pipe_ends_quietly(doctored, capsys, monkeypatch):
    """Issue 15.12: `swg info F | head` said "not a swg study file (Broken pipe)"."""
    r, w = os.pipe()
    os.close(r)                                          # the reader has left
    stdout = os.fdopen(w, "w", buffering=1)              # each line written at once
    monkeypatch.setattr(sys, "stdout", stdout)
    try:
        assert main(["info", str(doctored)]) == 0
    finally:
        monkeypatch.undo()
        try:
            stdout.close()
        except OSError:
            pass
    assert capsys.readouterr().err == ""


def test_malformed_complete_attribute_is_shown_not_a_crash(doctored, tmp_path, capsys):
    p = tmp_path / "c.h5"
    shutil.copy(doctored, p)
    with h5py.File(p, "r+") as f:
        f.attrs["complete"] = "yes"
    out = _info(capsys, p)
    assert "complete = 'yes' is malformed" in out


# --------------------------------------------------------------------------- issue 17: the model

def test_the_model_is_shown(tmp_path_factory, tmp_path, capsys):
    """kinematics and cam as the file records them (the quickstart: exact, cosine; an ellipse with its
    offset), and a file that records none as the first-order cosine model it was computed with, saying so."""
    src = make_store(tmp_path_factory)
    out = _info(capsys, src)
    assert _value(out, "kinematics") == "exact" and _value(out, "cam") == "cosine"
    assert "cam offset" not in out
    ell = tmp_path / "e.h5"
    shutil.copy(src, ell)
    with h5py.File(ell, "r+") as f:
        f.attrs["cam"], f.attrs["cam_offset_mm"] = "ellipse", 0.35
    out = _info(capsys, ell)
    assert _value(out, "cam") == "ellipse" and _value(out, "cam offset") == "0.35 mm"
    old = tmp_path / "old.h5"
    shutil.copy(src, old)
    with h5py.File(old, "r+") as f:
        for k in ("kinematics", "cam", "cam_offset_mm"):
            del f.attrs[k]
    out = _info(capsys, old)
    assert _value(out, "kinematics").startswith("first-order (not recorded")
    assert _value(out, "cam").startswith("cosine (not recorded")
    with h5py.File(old, "r+") as f:
        f.attrs["kinematics"] = 7
    out = _info(capsys, old)
    bad = _value(out, "kinematics")
    assert "7" in bad and bad.endswith(" (malformed)") and _value(out, "cam") == "(not recorded)"


# --------------------------------------------------------------------------- issue 18: tooth strength

def test_the_strength_inputs_constraints_and_metrics_are_shown(tmp_path_factory, capsys):
    """The rim thickness, Young's modulus and constraints as the attributes hold them, the strength
    metrics' ranges (read from the datasets), engaged_near_min per threshold and the count of designs
    meeting the constraints."""
    from test_results import make_strength_store
    p = make_strength_store(tmp_path_factory)
    out = _info(capsys, p)
    assert _value(out, "rim thickness") == "0.5 mm" and _value(out, "Young modulus") == "206 GPa"
    assert _value(out, "engaged_near_min") == "computed"
    assert _value(out, "min tip land (× m)") == "0.8"
    assert "feasible = clearances and constraints_met" in out
    with h5py.File(p, "r") as f:
        d = {k: f[k][...] for k in ("tip_land_flex", "rim_stress", "engaged_near_min", "constraints_met")}
    lo, hi = _value(out, "tip_land_flex").split(" .. ")
    assert float(lo) == round(float(d["tip_land_flex"].min()), 4) and hi.split()[1] == "mm"
    assert _value(out, "rim_stress").endswith("MPa")
    assert float(_value(out, "engaged_near_min[10]").split(" .. ")[1].split()[0]) == round(
        float(d["engaged_near_min"][..., 1].max()), 4)
    met = d["constraints_met"]
    assert f"constraints met: {int((met == 1).sum())} of 18 computed" in out


def test_a_study_without_strength_inputs_shows_none(tmp_path_factory, capsys):
    out = _info(capsys, make_store(tmp_path_factory, strength=False))
    assert _value(out, "rim thickness").startswith("none") and _value(out, "constraints").startswith("none")
    assert _value(out, "engaged_near_min") == "not computed" and "constraints met:" not in out
    assert "tip_land_flex" in out and "rim_strain" not in out
