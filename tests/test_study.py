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
margin_um = 1.0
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
