"""explorer.results: the lazy view of a study file against the h5py datasets read directly.

``tiny_store`` (used by test_query and test_pareto too) runs a copy of studies/quickstart.toml on a
5 × 4 × 2 grid with 61 ψ samples in two chunks of 20 designs (NumPy backend) once per test session;
``make_unfinished`` makes of it the file a run leaves after its first chunks."""
from __future__ import annotations

import re
from pathlib import Path

import h5py
import numpy as np
import pytest

from explorer import results
from explorer.cli import main

ROOT = Path(__file__).resolve().parents[1]
_STORE: dict = {}


def make_store(tmp_path_factory, strength: bool = True) -> Path:
    """A tiny store from the quickstart study (scaled down), made once per session; ``strength``
    False: without the study's [strength] table (rim thickness, Young's modulus)."""
    key = "path" if strength else "path_no_strength"
    if key not in _STORE:
        text = (ROOT / "studies" / "quickstart.toml").read_text()
        if not strength:
            text = re.sub(r"(?m)^\[strength\]\n|^(rim_thickness_mm|youngs_modulus_gpa) = .*\n", "", text)
            assert "rim_thickness_mm" not in text.split("[grid]")[0].replace("# ", "#")
        text = text.replace("num = 13", "num = 5").replace("num = 15", "num = 4") \
            .replace("num = 3", "num = 2").replace("samples = 361", "samples = 61") \
            .replace('path = "quickstart.h5"', 'path = "tiny.h5"').replace("chunk_designs = 64", "chunk_designs = 20")
        d = tmp_path_factory.mktemp("store")
        (d / "tiny.toml").write_text(text)
        assert main(["run", str(d / "tiny.toml"), "--no-progress"]) == 0
        _STORE[key] = d / "tiny.h5"
    return _STORE[key]


@pytest.fixture(scope="session")
def tiny_store(tmp_path_factory):
    return make_store(tmp_path_factory)


def test_axes_metrics_units(tiny_store):
    with results.open(tiny_store) as r, h5py.File(tiny_store, "r") as f:
        assert list(r.axes) == ["x_flex", "x_circ", "w0"]
        assert r.shape == (5, 4, 2)
        for n, v in r.axes.items():
            assert np.array_equal(v, f[n][...])
        assert "min_gap" in r.metrics and "engaged_teeth" in r.metrics and "feasible" in r.metrics
        assert r.units("min_gap") == "um" and r.units("psi_gap") == "degree" and r.units("w0") == "mm"
        assert np.array_equal(r.thresholds, [5.0, 10.0])
        for n in r.metrics:
            assert np.array_equal(r.array(n), f[n][...], equal_nan=True), n
            assert np.array_equal(r.flat(n), f[n][...].reshape((40,) + f[n].shape[3:]), equal_nan=True), n
        assert r.array("feasible").dtype == np.int8
        assert r.array("engaged_teeth").shape == (5, 4, 2, 2)
        with pytest.raises(KeyError, match="valid"):
            r.array("nope")


def test_lazy_and_close(tiny_store):
    r = results.open(tiny_store)
    assert r._cache == {}
    r.array("backlash")
    assert list(r._cache) == ["backlash"]
    r.close()
    r.close()   # twice is fine


def test_aliases(tiny_store):
    with results.open(tiny_store) as r, h5py.File(tiny_store, "r") as f:
        assert np.array_equal(r.resolve("min_gap_um"), f["min_gap"][...], equal_nan=True)
        assert np.array_equal(r.resolve("psi_gap_deg"), f["psi_gap"][...], equal_nan=True)
        assert np.array_equal(r.resolve("engaged_teeth"), f["engaged_teeth"][..., 0], equal_nan=True)
        assert np.array_equal(r.resolve("engaged_teeth[10]"), f["engaged_teeth"][..., 1], equal_nan=True)
        xf = np.broadcast_to(f["x_flex"][...][:, None, None], (5, 4, 2))
        assert np.array_equal(r.resolve("x_flex"), xf)
        assert np.array_equal(r.resolve("w0_mm"), np.broadcast_to(f["w0"][...], (5, 4, 2)))
        assert r.canonical("engaged_teeth[7]") is None
        assert r.canonical("min_gap_deg") is None
        assert r.label("min_gap") == "min_gap_um" and r.label("engaged_teeth") == "engaged_teeth[5]"


def test_design_table(tiny_store):
    with results.open(tiny_store) as r, h5py.File(tiny_store, "r") as f:
        mask = f["min_gap"][...] > 2
        t = r.design_table(mask)
        idx = np.flatnonzero(mask.reshape(-1))
        assert np.array_equal(t["index"], idx)
        i, j, k = np.nonzero(mask)
        assert np.array_equal(t["x_flex"], f["x_flex"][...][i])
        assert np.array_equal(t["x_circ"], f["x_circ"][...][j])
        assert np.array_equal(t["w0_mm"], f["w0"][...][k])
        assert np.array_equal(t["min_gap_um"], f["min_gap"][...][mask])
        assert np.array_equal(t["engaged_teeth[10]"], f["engaged_teeth"][...][mask][:, 1])
        assert np.array_equal(t["feasible"], f["feasible"][...][mask])
        assert list(t)[1:] == r.columns()
        # flat mask and index array give the same
        assert np.array_equal(r.design_table(mask.reshape(-1))["backlash_um"], t["backlash_um"])
        assert np.array_equal(r.design_table(idx)["backlash_um"], t["backlash_um"])
        assert len(r.design_table()["index"]) == 40
        with pytest.raises(ValueError):
            r.design_table(np.ones(3, bool))


def test_not_a_store(tmp_path):
    p = tmp_path / "x.h5"
    with h5py.File(p, "w") as f:
        f["a"] = 1
    with pytest.raises(KeyError):
        results.open(p)


def test_package_level_open_is_the_results_object(tmp_path_factory):
    import explorer
    path = make_store(tmp_path_factory)
    with explorer.open(path) as r:
        assert r.n_designs > 0 and "min_gap" in r.metrics


def make_unfinished(src, dst, keep_chunks: int):
    """A copy of the study file ``src`` as a run leaves it after its first ``keep_chunks`` chunks:
    the later designs NaN (feasible −1), their chunks not done, ``complete`` 0."""
    import shutil
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:
        shape = f["min_gap"].shape
        n = int(np.prod(shape))
        later = (np.arange(n) >= keep_chunks * int(f.attrs["chunk_designs"])).reshape(shape)
        for name in [k for k in f if f[k].shape[:3] == shape]:
            a = f[name][...]
            a[later] = -1 if a.dtype.kind == "i" else np.nan       # feasible, constraints_met: −1
            f[name][...] = a
        f["done"][keep_chunks:] = 0
        f.attrs["complete"] = 0
    return dst


def test_computed_mask_of_an_unfinished_file(tiny_store, tmp_path):
    """computed() is feasible ≥ 0, read directly; on a complete file every design."""
    u = make_unfinished(tiny_store, tmp_path / "u.h5", 1)
    with h5py.File(u, "r") as f:
        fe = f["feasible"][...]
        chunk = int(f.attrs["chunk_designs"])
    with results.open(u) as r:
        assert np.array_equal(r.computed(), fe >= 0)
        assert r.n_computed == chunk == int(np.count_nonzero(np.isfinite(r.array("min_gap"))))
    with results.open(tiny_store) as r:
        assert r.computed().all() and r.n_computed == r.n_designs


# --------------------------------------------------------------------------- issue 18: tooth strength

STRENGTH_STUDY = """
[gear]
z_flex = 200
module = 0.2
[grid]
x_flex = {values = [0.0, 0.3, 0.6]}
x_circ = {values = [0.6, 0.9, 1.2]}
w0_mm = {values = [0.19, 0.2]}
[psi]
samples = 16
[evaluation]
backend = "numpy"
chunk_designs = 5
engaged_thresholds_um = [5.0, 10.0]
engaged_near_min = true
[strength]
rim_thickness_mm = 0.5
youngs_modulus_gpa = 206.0
[constraints]
min_tip_land_m = 0.8
[output]
path = "strength.h5"
"""
_STRENGTH: dict = {}


def make_strength_store(tmp_path_factory) -> Path:
    """A complete store (3 × 3 × 2 designs, 16 ψ samples, 4 chunks, NumPy) of a study with every
    tooth-strength dataset: a rim thickness and Young's modulus, engaged_near_min, and a tip-land
    constraint of 0.8 m that the flexspline tooth of ξ_R = 0.6 (0.79 m) violates; once per session.
    Returns the store (its study file beside it, ``strength.toml``)."""
    if "path" not in _STRENGTH:
        d = tmp_path_factory.mktemp("strength")
        (d / "strength.toml").write_text(STRENGTH_STUDY)
        assert main(["run", str(d / "strength.toml"), "--no-progress"]) == 0
        _STRENGTH["path"] = d / "strength.h5"
    return _STRENGTH["path"]


def strip_strength(src, dst):
    """A copy of the store ``src`` as a swg before issue 18 wrote it: no tooth-strength datasets, no
    strength or constraint attributes."""
    import shutil
    from explorer import store as S
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:
        for name in list(S.STRENGTH) + [S.NEAR_MIN, S.CONSTRAINTS_MET]:
            if name in f:
                del f[name]
        for k in list(S.STRENGTH_ATTRS.values()) + list(S.CONSTRAINT_ATTRS.values()):
            if k in f.attrs:
                del f.attrs[k]
    return dst


def test_strength_datasets_are_metrics_with_units(tmp_path_factory):
    """The strength datasets as metrics of the view, with their units, the unit-suffixed names, the
    per-threshold engaged_near_min[T] and the table's columns; read back as h5py holds them."""
    p = make_strength_store(tmp_path_factory)
    with results.open(p) as r, h5py.File(p, "r") as f:
        for n in ("tip_land_flex", "tip_land_circ", "root_thickness_flex", "backlash_arcmin", "rim_strain",
                  "rim_stress", "engaged_near_min", "constraints_met"):
            assert n in r.metrics, n
            assert np.array_equal(r.array(n), f[n][...], equal_nan=True), n
        assert r.units("tip_land_flex") == "mm" and r.units("backlash_arcmin") == "arcmin"
        assert r.units("rim_strain") == "1" and r.units("rim_stress") == "MPa"
        assert r.array("constraints_met").dtype == np.int8
        assert np.array_equal(r.resolve("tip_land_flex_mm"), f["tip_land_flex"][...])
        assert np.array_equal(r.resolve("rim_stress_mpa"), f["rim_stress"][...])
        assert np.array_equal(r.resolve("engaged_near_min[10]"), f["engaged_near_min"][..., 1])
        assert np.array_equal(r.resolve("engaged_near_min"), f["engaged_near_min"][..., 0])
        assert r.label("engaged_near_min") == "engaged_near_min[5]" and r.label("rim_stress") == "rim_stress_mpa"
        assert r.label("backlash_arcmin") == "backlash_arcmin" and r.canonical("backlash_arcmin_arcmin") is None
        cols = r.columns()
        for c in ("tip_land_flex_mm", "root_thickness_flex_mm", "backlash_arcmin", "rim_strain", "rim_stress_mpa",
                  "engaged_near_min[5]", "engaged_near_min[10]", "constraints_met"):
            assert c in cols and c in r.names(), c
        t = r.design_table()
        assert list(t)[1:] == cols
        assert np.array_equal(t["engaged_near_min[10]"], f["engaged_near_min"][...].reshape(18, 2)[:, 1])


def test_a_file_without_the_strength_datasets_opens(tmp_path_factory, tmp_path):
    old = strip_strength(make_store(tmp_path_factory), tmp_path / "old.h5")
    with results.open(old) as r:
        assert "tip_land_flex" not in r.metrics and "min_gap" in r.metrics
        assert r.canonical("tip_land_flex_mm") is None and r.canonical("engaged_near_min[5]") is None
        assert "backlash_arcmin" not in r.columns() and r.n_computed == r.n_designs
