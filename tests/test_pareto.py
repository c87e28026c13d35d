"""explorer.pareto against a brute-force O(n²) dominance check (random sets with duplicated points
and ties, mixed senses, NaN), and ``swg pareto`` through explorer.cli.main."""
from __future__ import annotations

import csv
import json

import h5py
import numpy as np
import pytest

from explorer import pareto as P
from explorer import results
from explorer.cli import main
from test_results import make_store


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return make_store(tmp_path_factory)


def _random_set(rng, n, k, levels):
    X = rng.integers(0, levels, size=(n, k)).astype(float) if levels else rng.random((n, k))
    dup = rng.integers(0, n, size=n // 5)
    X[rng.integers(0, n, size=dup.size)] = X[dup]        # exact duplicates
    return X


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("keep", [False, True])
def test_against_brute_force(seed, keep):
    rng = np.random.default_rng(seed)
    n, k = int(rng.integers(1, 120)), int(rng.integers(1, 5))
    X = _random_set(rng, n, k, levels=[0, 3, 5, 20][seed % 4])   # few levels → many ties
    mx = rng.random(k) < 0.5
    got = P.nondominated(X, mx, keep_duplicates=keep)
    assert np.array_equal(got, P.brute_force(X, mx, keep_duplicates=keep))


def test_duplicates_and_ties_explicit():
    X = np.array([[1, 1], [0, 0], [1, 1], [0.5, 2], [0.5, 2], [1, 0.5]])
    # maximise both: (1,1) twice and (0.5,2) twice are the front; (1,0.5) is dominated by (1,1)
    assert P.nondominated(X, [True, True]).tolist() == [True, False, False, True, False, False]
    assert P.nondominated(X, [True, True], keep_duplicates=True).tolist() == [True, False, True, True, True, False]
    assert P.nondominated(X, [False, False]).tolist() == [False, True, False, False, False, False]


def test_nan_never_on_front():
    X = np.array([[np.nan, 5.0], [1.0, 1.0], [2.0, np.nan]])
    assert P.nondominated(X, [True, True]).tolist() == [False, True, False]
    assert P.brute_force(X, [True, True]).tolist() == [False, True, False]
    assert not P.nondominated(np.full((3, 2), np.nan), True).any()


def test_front_of_store_and_cli(store, tmp_path, capsys):
    with h5py.File(store, "r") as f:
        g, b, e, fe = (f["min_gap"][...].reshape(-1), f["backlash"][...].reshape(-1),
                       f["engaged_teeth"][..., 0].reshape(-1), f["feasible"][...].reshape(-1))
    ok = np.flatnonzero(fe == 1)
    ref = ok[P.brute_force(np.stack([g[ok], b[ok], e[ok]], 1), [True, False, True])]
    with results.open(store) as r:
        from explorer.query import where
        idx = P.front(r, [("min_gap_um", True), ("backlash_um", False), ("engaged_teeth", True)],
                      where(r, "feasible == 1"))
    assert sorted(idx) == sorted(ref) and len(ref) > 1

    argv = ["pareto", str(store), "--max", "min_gap_um", "--min", "backlash_um", "--max", "engaged_teeth",
            "--where", "feasible == 1"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"Pareto front (max min_gap_um, min backlash_um, max engaged_teeth[5]): {len(ref)} designs")
    csvf = tmp_path / "p.csv"
    assert main(argv + ["--json", "--csv", str(csvf)]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["count"] == len(ref) and j["candidates"] == ok.size
    got = [d["index"] for d in j["designs"]]
    assert sorted(got) == sorted(ref)
    gaps = [d["min_gap_um"] for d in j["designs"]]
    assert gaps == sorted(gaps, reverse=True)            # sorted by the first objective, best first
    rows = list(csv.DictReader(csvf.open()))
    assert sorted(int(r_["index"]) for r_ in rows) == sorted(ref)

    assert main(["pareto", str(store), "--min", "engaged_teeth[10]", "--max", "min_gap", "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    with h5py.File(store, "r") as f:
        f_e10 = f["engaged_teeth"][..., 1].reshape(-1)
    ref2 = np.flatnonzero(P.brute_force(np.stack([f_e10, g], 1), [False, True]))
    assert sorted(d["index"] for d in j["designs"]) == sorted(ref2)


@pytest.mark.parametrize("args,msg", [
    ([], "swg: error: --max/--min: give at least one objective"),
    (["--max", "nope"], "swg: error: --max: unknown name 'nope'; valid names:"),
    (["--min", "engaged_teeth[3]"], "swg: error: --min: unknown name"),
    (["--max", "min_gap", "--where", "min_gap >"], "swg: error: --where: expected"),
])
def test_cli_errors(store, capsys, args, msg):
    assert main(["pareto", str(store), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(msg) and err.count("\n") == 1


def test_cli_on_an_unfinished_file(store, tmp_path, capsys):
    """Issue 15.12: the counts say how many designs are not computed yet; the front is the brute-force
    front of the computed designs only."""
    from test_results import make_unfinished
    u = make_unfinished(store, tmp_path / "u.h5", 1)
    with h5py.File(u, "r") as f:
        g, b, fe = f["min_gap"][...].reshape(-1), f["backlash"][...].reshape(-1), f["feasible"][...].reshape(-1)
    ok = np.flatnonzero(fe >= 0)
    ref = ok[P.brute_force(np.stack([g[ok], b[ok]], 1), [True, False])]
    k = int((fe < 0).sum())
    assert main(["pareto", str(u), "--max", "min_gap", "--min", "backlash"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    noun = "design" if len(ref) == 1 else "designs"
    assert first == (f"Pareto front (max min_gap_um, min backlash_um): {len(ref)} {noun} of {ok.size} "
                     f"satisfying (everything) ({k} not computed yet)")
    assert main(["pareto", str(u), "--max", "min_gap", "--min", "backlash", "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert sorted(d["index"] for d in j["designs"]) == sorted(ref)
    assert j["candidates"] == j["computed"] == ok.size and j["designs_in_grid"] == fe.size


def test_cli_singular(store, capsys):
    """Issue 15.13: "1 designs". A --where that leaves one design: its front is that design."""
    with h5py.File(store, "r") as f:
        xf, xc, w0 = f["x_flex"][...], f["x_circ"][...], f["w0"][...]
    text = f"x_flex == {float(xf[1])!r} and x_circ == {float(xc[2])!r} and w0 == {float(w0[0])!r}"
    assert main(["pareto", str(store), "--max", "min_gap", "--where", text]) == 0
    out = capsys.readouterr().out
    assert out.startswith("Pareto front (max min_gap_um): 1 design of 1 satisfying") and "1 designs" not in out
