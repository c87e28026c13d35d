"""Property-based fuzzing of study files (hypothesis): whatever a user writes into a study file,
``swg run`` either exits 0 with a complete file of finite numbers or exits 2 with exactly one line on
stderr naming a key; never a traceback, an internal error, a NaN in a computed design, or a hang.

Studies are the quickstart's, with keys replaced by values of every kind (wrong types, non-finite,
huge, negative, empty, nested) and small grids so that an accepted study runs in a fraction of a
second on the NumPy reference.
"""
from __future__ import annotations

import math
import tomllib

import h5py
import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from explorer.cli import main

BASE = {
    "gear": {"z_flex": 200, "z_circ": 202, "module": 0.2, "pressure_angle_deg": 20.0, "waves": 2},
    "grid": {"x_flex": {"start": 0.2, "stop": 0.4, "num": 2}, "x_circ": {"start": 0.6, "stop": 0.8, "num": 2},
             "w0_mm": {"values": [0.2]}},
    "psi": {"samples": 31},
    "evaluation": {"engaged_thresholds_um": [5.0], "margin_um": 0.0, "backend": "numpy",
                   "precision": "float64", "chunk_designs": 2},
}

scalars = st.one_of(
    st.integers(min_value=-10**12, max_value=10**12),
    st.sampled_from([0, 1, -1, 2, 3, 16, 20, 199, 200, 201, 202, 10**9]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e308, -1e308, 0.2, 0.02, 2.0, 45.0, 89.9, 1e-9]),
    st.booleans(),
    st.text(max_size=8),
)
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                        st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                      max_leaves=6)
KEYS = [("gear", k) for k in ("z_flex", "z_circ", "module", "pressure_angle_deg", "ha_flex", "ha_circ",
                              "c_flex", "c_circ", "waves")] + \
       [("wave_generator", "harmonics"), ("wave_generator", "neutral_radius_mm"), ("psi", "samples")] + \
       [("wave_generator", k) for k in ("kinematics", "cam", "cam_offset_mm")] + \
       [("evaluation", k) for k in ("engaged_thresholds_um", "margin_um", "margin_gap_um", "precision",
                                    "chunk_designs", "backend")] + \
       [("grid", "x_flex"), ("grid", "x_circ"), ("grid", "w0_mm"), ("output", "psi_resolved"),
        ("gear", "unknown_key"), ("nonsense", "key")]
# typed near-misses: the values a careless user does write
near = {
    ("grid", "x_flex"): st.fixed_dictionaries({"start": scalars, "stop": scalars, "num": st.integers(-2, 4)}),
    ("wave_generator", "harmonics"): st.lists(st.lists(scalars, min_size=3, max_size=3), max_size=2),
    ("wave_generator", "kinematics"): st.sampled_from(["exact", "first-order", "Exact", ""]),
    ("wave_generator", "cam"): st.sampled_from(["cosine", "ellipse", "oval"]),
    ("wave_generator", "cam_offset_mm"): st.one_of(st.floats(-1, 25), st.sampled_from([0.0, 0.5, 19.9, 20.0])),
}


@st.composite
def studies(draw):
    d = {t: {k: (dict(v) if isinstance(v, dict) else v) for k, v in tab.items()} for t, tab in BASE.items()}
    for _ in range(draw(st.integers(1, 3))):
        table, key = draw(st.sampled_from(KEYS))
        strat = near.get((table, key), values)
        d.setdefault(table, {})[key] = draw(st.one_of(strat, values))
    return d


def _finite_store(path) -> bool:
    with h5py.File(path, "r") as f:
        if int(f.attrs["complete"]) != 1:
            return False
        for name in ("min_h_rg", "min_h_gr", "min_gap", "backlash", "radial_major_tip", "radial_minor_tip",
                     "engaged_teeth"):
            if not np.all(np.isfinite(f[name][...])):
                return False
    return True


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(study=studies())
def test_any_study_file_is_run_or_refused_in_one_line(study, tmp_path_factory, capsys):
    folder = tmp_path_factory.mktemp("fuzz")
    try:
        text = tomli_w.dumps(study)
    except (TypeError, ValueError):
        return                                   # not representable in TOML at all (e.g. mixed arrays)
    tomllib.loads(text)
    path = folder / "s.toml"
    path.write_text(text, encoding="utf-8")
    rc = main(["run", str(path), "-o", str(folder / "out.h5"), "--no-progress"])
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "internal error" not in err, err
    if rc == 0:
        assert _finite_store(folder / "out.h5"), (text, out)
    else:
        assert rc == 2, (text, err)
        assert len(err.strip().splitlines()) == 1, err
        assert err.startswith("swg: error: ")


@pytest.mark.parametrize("depth", [50, 500])
def test_deeply_nested_toml_is_one_line(tmp_path, capsys, depth):
    """TOML that nests arrays ``depth`` deep (tomllib recurses): refused in one line, exit 2."""
    path = tmp_path / "s.toml"
    path.write_text("[gear]\nz_flex = " + "[" * depth + "1" + "]" * depth + "\nmodule = 0.2\n", encoding="utf-8")
    rc = main(["run", str(path), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert "gear.z_flex" in err or "s.toml" in err, err
