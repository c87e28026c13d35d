"""explorer.query (the safe expression language) and ``swg query``: masks against NumPy masks
computed directly from the h5py datasets, parser errors, exit codes through explorer.cli.main."""
from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import h5py
import numpy as np
import pytest

from explorer import query as Q
from explorer import results
from explorer.cli import main
from explorer.commands.common import plural, unsigned_zero
from explorer.commands.query import format_rows
from test_results import make_store, make_unfinished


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
    # a bare flag where a condition is expected means flag == 1 (issue 15.13)
    ("feasible", lambda d: d["feasible"] == 1),
    ("not feasible", lambda d: d["feasible"] == 0),
    ("feasible and min_gap > 20 or x_flex == 0", lambda d: (d["feasible"] == 1) & (d["min_gap"] > 20) | (d["XF"] == 0)),
    ("feasible + 1 > 1", lambda d: d["feasible"] + 1 > 1),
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
    (["--where", "  "], "swg: error: --where: is blank"),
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


def one_line(capsys, rc, *words):
    """rc 2 and one stderr line starting 'swg: error:' that holds every word; returns stdout."""
    cap = capsys.readouterr()
    assert rc == 2, cap.err
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("swg: error:"), cap.err
    for w in words:
        assert w in lines[0], lines[0]
    return cap.out


# --------------------------------------------------------------------------- issue 15: --csv paths

def test_csv_in_a_missing_or_bad_folder_is_one_line(store, tmp_path, capsys):
    """Issue 15.11: --csv /nonexistent/q.csv was an internal FileNotFoundError."""
    (tmp_path / "plain").write_text("x")
    for path in ("/nonexistent/q.csv", str(tmp_path / "plain" / "q.csv"), str(tmp_path),
                 str(tmp_path / ("a" * 300 + ".csv"))):
        one_line(capsys, main(["query", str(store), "--csv", path]), "--csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plain"]


def test_csv_in_a_read_only_folder_is_one_line(store, tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):            # root writes anyway: use a folder the kernel refuses
            ro = Path("/sys")
            if not ro.is_dir():
                pytest.skip("no read-only folder for this user")
        one_line(capsys, main(["query", str(store), "--csv", str(ro / "q.csv")]), "--csv", str(ro))
    finally:
        (tmp_path / "ro").chmod(0o700)
    assert not (ro / "q.csv").exists()


def test_csv_never_replaces_without_overwrite(store, tmp_path, capsys):
    """An existing CSV, a dangling link and the study file itself are kept; --overwrite replaces a
    CSV (or the link itself, not its target), never the input file."""
    old = tmp_path / "old.csv"
    old.write_text("keep me")
    one_line(capsys, main(["query", str(store), "--csv", str(old)]), "--csv", "--overwrite")
    assert old.read_text() == "keep me"
    link = tmp_path / "link.csv"
    link.symlink_to(tmp_path / "missing" / "t.csv")
    one_line(capsys, main(["query", str(store), "--csv", str(link)]), "--csv", "--overwrite")
    assert link.is_symlink() and not (tmp_path / "missing").exists()
    assert main(["query", str(store), "--csv", str(link), "--overwrite"]) == 0
    assert not link.is_symlink() and link.read_text().startswith("index,")
    before = Path(store).read_bytes()
    one_line(capsys, main(["query", str(store), "--csv", str(store), "--overwrite"]), "--csv", "input")
    assert Path(store).read_bytes() == before
    assert main(["query", str(store), "--csv", str(old), "--overwrite"]) == 0
    rows = list(csv.DictReader(old.open()))
    with results.open(store) as r:
        assert len(rows) == r.n_designs
    capsys.readouterr()


def test_csv_replacement_keeps_the_mode(store, tmp_path, capsys):
    out = tmp_path / "m.csv"
    out.write_text("old")
    out.chmod(0o640)
    assert main(["query", str(store), "--csv", str(out), "--overwrite"]) == 0
    assert out.stat().st_mode & 0o777 == 0o640 and out.read_text().startswith("index,")
    capsys.readouterr()


# --------------------------------------------------------------------------- issue 15: --where limits

def test_deep_nesting_is_refused_with_the_limit(store, capsys):
    """Issue 15.11: 200 parentheses were a RecursionError."""
    for text in ("(" * 200 + "min_gap > 0" + ")" * 200, "not " * 200 + "min_gap > 0",
                 "- " * 200 + "min_gap > 0"):
        with pytest.raises(Q.QueryError, match=f"limit is {Q.MAX_DEPTH}"):
            Q.parse(text)
        one_line(capsys, main(["query", str(store), "--where", text]), "--where", str(Q.MAX_DEPTH))
    ok = "(" * Q.MAX_DEPTH + "min_gap > 0" + ")" * Q.MAX_DEPTH    # at the limit: fine
    with results.open(store) as r:
        assert np.array_equal(Q.where(r, ok), r.array("min_gap") > 0)


def test_long_chains_need_no_recursion(store, raw, capsys):
    """Issue 15.11: 3000 terms were a RecursionError; chains are flat now."""
    xs = raw["x_flex"]
    long_or = " or ".join(f"x_flex == {float(xs[k % xs.size])!r}" for k in range(3000))
    long_and = " and ".join(["min_gap > 2"] * 3000)
    long_sum = "min_gap" + " + 0 - 0" * 1500 + " > 2"
    long_prod = "min_gap" + " * 1 / 1" * 1500 + " > 2"
    with results.open(store) as r:
        assert Q.where(r, long_or).all()
        for text in (long_and, long_sum, long_prod):
            assert np.array_equal(Q.where(r, text), raw["min_gap"] > 2)
    assert main(["query", str(store), "--where", long_and, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["count"] == int((raw["min_gap"] > 2).sum())
    one_line(capsys, main(["query", str(store), "--where", "min_gap > 0 " * (Q.MAX_LENGTH // 10)]),
             "--where", str(Q.MAX_LENGTH))


# --------------------------------------------------------------------------- issue 15: non-finite values

def test_division_by_zero_selects_nothing_and_warns(store, raw, capsys):
    """Issue 15.12: `min_gap / 0 > 1` selected every design of positive gap (inf > 1)."""
    assert main(["query", str(store), "--where", "min_gap / 0 > 1", "--json"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["count"] == 0
    warn = cap.err.strip().splitlines()
    assert len(warn) == 1 and warn[0].startswith("swg: warning: --where:")
    assert f"{raw['min_gap'].size} designs" in warn[0] and "non-finite" in warn[0]
    # a divisor zero for some designs only: those designs satisfy no comparison, the others do
    with np.errstate(divide="ignore", invalid="ignore"):
        v = raw["min_gap"] / (raw["XF"] - raw["x_flex"][1])
    bad = ~np.isfinite(v)
    assert 0 < bad.sum() < bad.size
    expect = np.isfinite(v) & (v > 0)
    with results.open(store) as r:
        text = f"min_gap / (x_flex - {float(raw['x_flex'][1])!r}) > 0"
        sel = Q.select(r, text)
        assert np.array_equal(sel.mask, expect) and np.array_equal(sel.nonfinite, bad)
        assert np.array_equal(Q.where(r, f"not ({text})"), ~expect)   # 'not' complements, as for NaN
    assert main(["query", str(store), "--where", text, "--json"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["count"] == int(expect.sum())
    assert f"{plural(int(bad.sum()), 'design')} gave a non-finite value" in cap.err
    one_line(capsys, main(["query", str(store), "--where", "min_gap < 1e999"]), "--where", "1e999")


# --------------------------------------------------------------------------- issue 15: unfinished files

def test_unfinished_file_counts_the_computed_designs(store, tmp_path, capsys):
    """Issue 15.12: an unfinished file said "0 of 585 satisfy" without saying none are computed."""
    u = make_unfinished(store, tmp_path / "u.h5", 1)
    with h5py.File(u, "r") as f:
        gap, fe = f["min_gap"][...], f["feasible"][...]
    computed = fe >= 0
    m, k = int(computed.sum()), int((~computed).sum())
    assert m > 0 and k > 0
    for text, ref in (("min_gap > 0", gap > 0), ("not min_gap > 0", computed & ~(gap > 0)),
                      ("", computed), ("not feasible", fe == 0)):
        n = int(ref.sum())
        assert main(["query", str(u), "--where", text]) == 0
        first = capsys.readouterr().out.splitlines()[0]
        verb = "satisfies" if n == 1 else "satisfy"
        assert first.startswith(f"{n} of {m} computed designs {verb} ({k} not computed yet)"), first
        assert main(["query", str(u), "--where", text, "--json"]) == 0
        j = json.loads(capsys.readouterr().out)
        assert j["count"] == n and j["computed"] == m and j["designs_in_grid"] == m + k
        assert all(d["feasible"] >= 0 for d in j["designs"])
    # the complete file says no such thing
    assert main(["query", str(store)]) == 0
    assert "not computed" not in capsys.readouterr().out


# --------------------------------------------------------------------------- issue 15: small things

def test_no_negative_zero_and_singular_forms(store, raw, tmp_path, capsys):
    assert unsigned_zero("-0.000") == "0.000" and unsigned_zero("  -0.0000") == "   0.0000"
    assert unsigned_zero("-0.001") == "-0.001" and unsigned_zero("-12") == "-12"
    table = format_rows([{"a": -0.0, "b": -1e-9, "c": -2.5}], ["a", "b", "c"])
    cells = table.splitlines()[1].split()
    assert cells[0] == "0" and float(cells[1]) == -1e-9 and cells[2] == "-2.5"
    assert plural(1, "design") == "1 design" and plural(0, "design") == "0 designs"
    # a --where that selects exactly one design (counted with numpy)
    text = f"x_flex == 0 and x_circ == 0 and w0 == {float(raw['w0'][0])!r}"
    ref = (raw["XF"] == 0) & (raw["XC"] == 0) & (raw["W0"] == raw["w0"][0])
    assert ref.sum() == 1
    out = tmp_path / "one.csv"
    assert main(["query", str(store), "--where", text, "--csv", str(out)]) == 0
    text_out = capsys.readouterr().out
    assert text_out.startswith(f"1 of {raw['min_gap'].size} designs satisfies")
    assert "1 design written" in text_out and "1 designs" not in text_out


# --------------------------------------------------------------------------- issue 18: tooth strength

@pytest.fixture(scope="module")
def strength_raw(tmp_path_factory):
    from test_results import make_strength_store
    p = make_strength_store(tmp_path_factory)
    with h5py.File(p, "r") as f:
        d = {k: f[k][...] for k in f if k not in ("done", "chunk")}
    d["XF"], d["XC"], d["W0"] = np.meshgrid(d["x_flex"], d["x_circ"], d["w0"], indexing="ij")
    return p, d


STRENGTH_CASES = [
    ("tip_land_flex_mm > 0.16", lambda d: d["tip_land_flex"] > 0.16),
    ("tip_land_flex > 0.16 and tip_land_circ_mm < 0.169", lambda d: (d["tip_land_flex"] > 0.16) & (d["tip_land_circ"] < 0.169)),
    ("root_thickness_flex_mm >= 0.485", lambda d: d["root_thickness_flex"] >= 0.485),
    ("backlash_arcmin < 10 and min_gap > 0", lambda d: (d["backlash_arcmin"] < 10) & (d["min_gap"] > 0)),
    ("rim_strain < 0.00037", lambda d: d["rim_strain"] < 0.00037),
    ("rim_stress_mpa > 77 or rim_stress < 0", lambda d: (d["rim_stress"] > 77) | (d["rim_stress"] < 0)),
    ("engaged_near_min[5] > 2", lambda d: d["engaged_near_min"][..., 0] > 2),
    ("engaged_near_min[10] - engaged_near_min > 1", lambda d: d["engaged_near_min"][..., 1] - d["engaged_near_min"][..., 0] > 1),
    ("constraints_met", lambda d: d["constraints_met"] == 1),
    ("not constraints_met and min_gap > 0", lambda d: (d["constraints_met"] == 0) & (d["min_gap"] > 0)),
    ("feasible and backlash_arcmin > 5", lambda d: (d["feasible"] == 1) & (d["backlash_arcmin"] > 5)),
]


@pytest.mark.parametrize("text,ref", STRENGTH_CASES, ids=[c[0] for c in STRENGTH_CASES])
def test_where_on_the_strength_names(strength_raw, text, ref):
    p, d = strength_raw
    with results.open(p) as r:
        m = Q.where(r, text)
    assert np.array_equal(m, ref(d))


def test_strength_cases_select_something(strength_raw):
    _, d = strength_raw
    n = [int(ref(d).sum()) for _, ref in STRENGTH_CASES]
    assert sum(0 < k < 18 for k in n) >= 8, n


def test_cli_query_on_the_strength_names(strength_raw, tmp_path, capsys):
    p, d = strength_raw
    expect = (d["tip_land_flex"] > 0.16) & (d["engaged_near_min"][..., 0] > 2)
    capsys.readouterr()
    assert main(["query", str(p), "--where", "tip_land_flex_mm > 0.16 and engaged_near_min[5] > 2", "--json",
                 "--limit", "0"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["count"] == int(expect.sum()) > 0
    row = j["designs"][0]
    for c in ("tip_land_flex_mm", "backlash_arcmin", "rim_strain", "rim_stress_mpa", "engaged_near_min[5]",
              "constraints_met"):
        assert c in row, c
    assert main(["query", str(p), "--where", "engaged_near_min[7] > 1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("swg: error: --where: unknown name 'engaged_near_min[7]'") and "engaged_near_min[5]" in err
