"""explorer.query (the safe expression language) and ``swg query``: masks against NumPy masks
computed directly from the h5py datasets, parser errors, exit codes through explorer.cli.main."""
from __future__ import annotations

import csv
import json

import h5py
import numpy as np
import pytest

from explorer import query as Q
from explorer import results
from explorer.cli import main
from test_results import make_store


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return make_store(tmp_path_factory)


@pytest.fixture(scope="module")
def raw(store):
    with h5py.File(store, "r") as f:
        d = {k: f[k][...] for k in f if k not in ("done", "chunk")}
    d["XF"], d["XC"], d["W0"] = np.meshgrid(d["x_flex"], d["x_circ"], d["w0"], indexing="ij")
    return d


CASES = [
    ("min_gap_um > 2 and backlash_um < 100", lambda d: (d["min_gap"] > 2) & (d["backlash"] < 100)),
    ("min_gap > 2 and backlash < 100", lambda d: (d["min_gap"] > 2) & (d["backlash"] < 100)),
    ("min_gap >= 2e1 or not (x_flex <= 0.3)", lambda d: (d["min_gap"] >= 20) | ~(d["XF"] <= 0.3)),
    ("feasible == 1", lambda d: d["feasible"] == 1),
    ("feasible != 1", lambda d: d["feasible"] != 1),
    ("x_circ > .5 and w0_mm == 0.22", lambda d: (d["XC"] > 0.5) & (d["W0"] == 0.22)),
    ("engaged_teeth[10] >= 1", lambda d: d["engaged_teeth"][..., 1] >= 1),
    ("engaged_teeth < 1", lambda d: d["engaged_teeth"][..., 0] < 1),
    ("min_h_rg_um - min_h_gr_um > -0.05", lambda d: d["min_h_rg"] - d["min_h_gr"] > -0.05),
    ("0 < min_gap < 50", lambda d: (0 < d["min_gap"]) & (d["min_gap"] < 50)),
    ("psi_gap_deg > 10 or min_gap < -100 and backlash > -1e3",
     lambda d: (d["psi_gap"] > 10) | ((d["min_gap"] < -100) & (d["backlash"] > -1e3))),
    ("not not feasible == 1", lambda d: d["feasible"] == 1),
    ("-min_gap > -2", lambda d: -d["min_gap"] > -2),
    ("", lambda d: np.ones(d["min_gap"].shape, bool)),
]


@pytest.mark.parametrize("text,ref", CASES)
def test_where_matches_numpy(store, raw, text, ref):
    with results.open(store) as r:
        m = Q.where(r, text)
    expect = ref(raw)
    assert m.shape == (5, 4, 2) and m.dtype == bool
    assert np.array_equal(m, expect)


def test_some_cases_select_something(store, raw):
    n = [int(ref(raw).sum()) for _, ref in CASES]
    assert any(0 < k < 40 for k in n)


def test_nan_satisfies_nothing(store):
    with results.open(store) as r:
        r._cache["min_gap"] = np.full(r.shape, np.nan)
        assert not Q.where(r, "min_gap > 0").any()
        assert not Q.where(r, "min_gap != 0").any()
        assert Q.where(r, "not min_gap > 0").all()


def test_tokens_and_ast():
    assert [t.kind for t in Q.tokenize("a<=1.5e-3 and (b)")] == ["name", "op", "num", "kw", "op", "name", "op", "end"]
    ast = Q.parse("a > 1 or b < 2 and not c == 3")
    assert ast[0] == "or" and ast[2][0] == "and" and ast[2][2][0] == "not"


@pytest.mark.parametrize("text,msg", [
    ("min_gap > ", "expected a number, a name or '(' at column 11, got end of expression"),
    ("min_gap > > 2", "column 11"),
    ("(min_gap > 2", "expected ')'"),
    ("min_gap > 2)", "expected an operator or the end"),
    ("min_gap $ 2", "unexpected character '$' at column 9"),
    ("min_gap 2", "column 9"),
    ("and", "column 1"),
    ("   ", None),
])
def test_syntax_errors(text, msg):
    if msg is None:
        return
    with pytest.raises(Q.QueryError) as e:
        Q.parse(text)
    assert msg in str(e.value) and "\n" not in str(e.value)


def test_semantic_errors(store):
    with results.open(store) as r:
        with pytest.raises(Q.QueryError) as e:
            Q.where(r, "min_gapp > 2")
        s = str(e.value)
        assert "unknown name 'min_gapp'" in s and "min_gap_um" in s and "engaged_teeth[10]" in s
        assert "x_flex" in s and "\n" not in s
        with pytest.raises(Q.QueryError, match="unknown name 'engaged_teeth\\[7\\]'"):
            Q.where(r, "engaged_teeth[7] > 1")
        with pytest.raises(Q.QueryError, match="not a condition"):
            Q.where(r, "min_gap + 1")
        with pytest.raises(Q.QueryError, match="needs conditions"):
            Q.where(r, "min_gap and feasible == 1")
        with pytest.raises(Q.QueryError, match="comparison needs numbers"):
            Q.where(r, "(min_gap > 1) > 0")


def test_extent(store, raw):
    with results.open(store) as r:
        m = Q.where(r, "min_gap > 2")
        ext = Q.extent(r, m)
    assert len(ext) == 2
    for k, e in enumerate(ext):
        s = raw["min_gap"][:, :, k] > 2
        assert e["count"] == int(s.sum()) and e["fraction"] == pytest.approx(s.mean())
        if s.any():
            assert e["x_flex_min"] == raw["XF"][:, :, k][s].min()
            assert e["x_flex_max"] == raw["XF"][:, :, k][s].max()
            assert e["x_circ_min"] == raw["XC"][:, :, k][s].min()
            assert e["x_circ_max"] == raw["XC"][:, :, k][s].max()
        else:
            assert e["x_flex_min"] is None


def test_cli_query(store, raw, tmp_path, capsys):
    expect = (raw["min_gap"] > 2) & (raw["backlash"] < 300)
    assert main(["query", str(store), "--where", "min_gap_um > 2 and backlash < 300", "--limit", "3"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{int(expect.sum())} of 40 designs satisfy")
    assert "extent per w0 slice" in out and "more (--limit 0" in out
    csvf = tmp_path / "q.csv"
    assert main(["query", str(store), "--where", "min_gap_um > 2 and backlash < 300", "--json",
                 "--csv", str(csvf), "--limit", "0"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["count"] == int(expect.sum()) == j["shown"]
    assert [d["index"] for d in j["designs"]] == list(np.flatnonzero(expect.reshape(-1)))
    assert [e["count"] for e in j["extent"]] == [int(expect[:, :, k].sum()) for k in range(2)]
    rows = list(csv.DictReader(csvf.open()))
    assert len(rows) == int(expect.sum())
    assert np.allclose([float(x["min_gap_um"]) for x in rows], raw["min_gap"][expect])
    # existing CSV refused without --overwrite
    assert main(["query", str(store), "--csv", str(csvf)]) == 2
    assert main(["query", str(store), "--csv", str(csvf), "--overwrite"]) == 0
    capsys.readouterr()


@pytest.mark.parametrize("args,msg", [
    (["--where", "nope > 1"], "swg: error: --where: unknown name 'nope'"),
    (["--where", "min_gap >"], "swg: error: --where: expected"),
    (["--limit", "-1"], "swg: error: --limit"),
])
def test_cli_errors(store, capsys, args, msg):
    assert main(["query", str(store), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(msg) and err.count("\n") == 1


def test_cli_missing_file(tmp_path, capsys):
    assert main(["query", str(tmp_path / "none.h5")]) == 2
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    assert main(["query", str(bad)]) == 2
    assert "not a swg study file" in capsys.readouterr().err
