"""``swg plot`` (explorer.plots, explorer.commands.plot), headless: every figure is written and not blank,
axis labels carry units, the zero contour exists where the min-gap map changes sign, an existing file
is kept without --overwrite, and bad input is one line with exit 2."""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from explorer import plots as P  # noqa: E402
from explorer.cli import main  # noqa: E402
from cli_errors import one_line_error  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ["--z-flex", "200", "--z-circ", "202", "--module", "0.2", "--x-flex", "0.3", "--x-circ", "0.7",
          "--w0", "0.2"]


@pytest.fixture(scope="session")
def study_file(tmp_path_factory):
    """A 9 × 9 × 2 quickstart study (91 ψ, numpy), computed once per test session."""
    from explorer import runner
    from explorer.study import load
    d = tmp_path_factory.mktemp("plotstudy")
    text = (ROOT / "studies" / "quickstart.toml").read_text()
    text = (text.replace("num = 13 }", "num = 9 }").replace("num = 15 }", "num = 9 }")
            .replace("num = 3 }", "num = 2 }").replace("samples = 361", "samples = 91"))
    (d / "q.toml").write_text(text)
    study = load(str(d / "q.toml"))
    runner.run(study, progress=False, log=open("/dev/null", "w"))
    return str(d / "quickstart.h5")


def not_blank_png(path):
    img = mpimg.imread(str(path))
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200
    assert float(np.var(img[..., :3])) > 1e-3     # not one flat colour
    return img


def has_zero_contour(cs):
    assert cs is not None
    assert list(cs.levels) == [0.0]
    paths = cs.get_paths()
    assert any(len(p.vertices) >= 2 for p in paths)


# --------------------------------------------------------------------------- feasibility

def test_feasibility_png(study_file, tmp_path, capsys):
    out = tmp_path / "f.png"
    rc = main(["plot", "feasibility", study_file, "--w0", "0.21", "--margin", "10", "--mark", "0.3,0.7",
               "-o", str(out)])
    assert rc == 0, capsys.readouterr().err
    assert "0.22" in capsys.readouterr().out         # the slice used is said
    not_blank_png(out)


def test_feasibility_function_zero_contour_labels_units(study_file):
    data = P.load_study(study_file)
    gap = data["min_gap"][:, :, 0]
    assert np.nanmin(gap) < 0 < np.nanmax(gap)       # the map changes sign: the boundary must show
    fig, info = P.feasibility_figure(data, 0.18, margin=10.0, mark=(0.3, 0.7))
    has_zero_contour(info["zero"])
    assert info["hatch"] is not None                  # the interfering region is hatched
    assert info["margin"] is not None and list(info["margin"].levels) == [10.0]
    ax = info["axes"][0]
    assert "ξ_R" in ax.get_xlabel() and "flexspline" in ax.get_xlabel() and "[" in ax.get_xlabel()
    assert "ξ_G" in ax.get_ylabel() and "circular spline" in ax.get_ylabel() and "[" in ax.get_ylabel()
    assert "w0 = 0.18 mm" in ax.get_title() and "200/202" in ax.get_title() and "m = 0.2 mm" in ax.get_title()
    cbar_labels = [a.get_ylabel() for a in fig.axes if a is not ax]
    assert any("min gap [µm]" in t for t in cbar_labels)
    assert info["w0_used"] == [pytest.approx(0.18)]
    P.save(fig, "/dev/null") if False else matplotlib.pyplot.close(fig)


def test_no_zero_contour_when_no_sign_change(study_file):
    data = P.load_study(study_file)
    data = dict(data, min_gap=np.abs(data["min_gap"]) + 1.0)
    fig, info = P.feasibility_figure(data, 0.2)
    assert info["zero"] is None and info["hatch"] is None
    matplotlib.pyplot.close(fig)


def test_feasibility_grid_svg(study_file, tmp_path, capsys):
    out = tmp_path / "g.svg"
    assert main(["plot", "feasibility", study_file, "--w0", "0.2", "--grid", "-o", str(out)]) == 0
    text = out.read_text()
    for s in ("flexspline profile shift ξ_R", "circular spline profile shift ξ_G", "min gap [µm]",
              "w0 = 0.18 mm", "w0 = 0.22 mm", "no interference boundary"):
        assert s in text, s
    data = P.load_study(study_file)
    fig, info = P.feasibility_figure(data, 0.2, grid=True)
    assert len(info["axes"]) == 2
    assert len([a for a in fig.axes if a.get_visible()]) == 3     # two maps, one shared colorbar
    for cs in info["zeros"]:
        has_zero_contour(cs)
    matplotlib.pyplot.close(fig)


def test_pdf(study_file, tmp_path):
    out = tmp_path / "f.pdf"
    assert main(["plot", "feasibility", study_file, "--w0", "0.2", "-o", str(out)]) == 0
    assert out.read_bytes()[:5] == b"%PDF-"


def test_refuses_to_overwrite(study_file, tmp_path, capsys):
    out = tmp_path / "f.png"
    out.write_bytes(b"keep me")
    rc = main(["plot", "feasibility", study_file, "--w0", "0.2", "-o", str(out)])
    one_line_error(capsys, rc, "--overwrite")
    assert out.read_bytes() == b"keep me"
    rc = main(["plot", "clearance", *DESIGN, "-o", str(out)])
    one_line_error(capsys, rc, "--overwrite")
    assert out.read_bytes() == b"keep me"
    assert main(["plot", "feasibility", study_file, "--w0", "0.2", "-o", str(out), "--overwrite"]) == 0
    not_blank_png(out)


@pytest.mark.parametrize("args,words", [
    (["--w0", "5"], ["--w0", "range"]),
    (["--w0", "nan"], ["--w0"]),
    (["--w0", "abc"], ["--w0"]),
    (["--w0", "0.2", "--mark", "0.3"], ["--mark"]),
    (["--w0", "0.2", "--margin", "-1"], ["--margin"]),
])
def test_feasibility_bad_options(study_file, tmp_path, capsys, args, words):
    out = tmp_path / "x.png"
    rc = main(["plot", "feasibility", study_file, *args, "-o", str(out)])
    one_line_error(capsys, rc, *words)
    assert not out.exists()


def test_bad_files_and_suffix(study_file, tmp_path, capsys):
    out = tmp_path / "x.png"
    rc = main(["plot", "feasibility", str(tmp_path / "missing.h5"), "--w0", "0.2", "-o", str(out)])
    one_line_error(capsys, rc, "no such file")
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    rc = main(["plot", "feasibility", str(junk), "--w0", "0.2", "-o", str(out)])
    one_line_error(capsys, rc, "not a swg study file")
    rc = main(["plot", "feasibility", study_file, "--w0", "0.2", "-o", str(tmp_path / "x.jpg")])
    one_line_error(capsys, rc, "-o", ".png")
    rc = main(["plot", "feasibility", study_file, "--w0", "0.2", "-o", str(tmp_path / "no" / "x.png")])
    one_line_error(capsys, rc, "-o")
    assert not out.exists()


# --------------------------------------------------------------------------- clearance

def test_clearance_from_options_png(tmp_path, capsys):
    out = tmp_path / "c.png"
    assert main(["plot", "clearance", *DESIGN, "--psi-samples", "181", "-o", str(out)]) == 0
    not_blank_png(out)


@pytest.mark.parametrize("kinematics, cam", [("exact", "cosine"), ("first-order", "cosine"), ("exact", "ellipse")])
def test_clearance_function_minima_and_labels(kinematics, cam):
    """The README's swg check example in each model: the marked minimum of the gap lies at engagement
    entry (|ψ| ≈ 63.6°) and equals the independent polygon geometry placed by the same kinematics
    (tests/polygon_reference.py) there, to its stated 0.05 µm, and no brute-force sample 0.5° to
    either side is lower; the title names the model."""
    import sys
    from kernels import model as M
    sys.path.insert(0, str(Path(__file__).parent))
    try:
        import polygon_reference as PR
    finally:
        sys.path.pop(0)
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2, kinematics=kinematics,
                 cam=cam)
    fig, info = P.clearance_figure(d, 361, 5.0)
    ax = fig.axes[0]
    assert "ψ [deg]" in ax.get_xlabel() and "[µm]" in ax.get_ylabel()
    assert f"{kinematics} kinematics, {cam} cam" in ax.get_title()
    p, v = info["minima"]["gap"]
    assert abs(abs(p) - 63.65) < 0.5
    brute = PR.Brute(dict(z_flex=200, z_circ=202, module=0.2, pressure_angle=math.radians(20.0), x_flex=0.3,
                          x_circ=0.7, ha_flex=1.0, ha_circ=1.0, c_flex=0.25, c_circ=0.25, w0=0.2, waves=2,
                          kinematics=kinematics, cam=cam))
    assert v == pytest.approx(brute.gap(math.radians(p)) * 1000, abs=0.05)
    for side in (-0.5, 0.5):
        assert brute.gap(math.radians(p + side)) * 1000 > v - 0.05
    if kinematics == "first-order":
        assert abs(v - 3.777) < 0.01      # the README's figure of this model
    texts = " ".join(t.get_text() for t in ax.texts)
    assert "min gap" in texts and "µm" in texts
    assert info["zone"] is not None
    matplotlib.pyplot.close(fig)


def test_clearance_and_mesh_take_the_model_options(tmp_path, capsys):
    out = tmp_path / "c.svg"
    assert main(["plot", "clearance", *DESIGN, "--cam", "ellipse", "--cam-offset", "0.5", "--psi-samples", "91",
                 "-o", str(out)]) == 0
    assert "exact kinematics, ellipse cam, offset 0.5 mm" in out.read_text()
    out = tmp_path / "m.svg"
    assert main(["plot", "mesh", *DESIGN, "--kinematics", "first-order", "--steps", "3", "-o", str(out)]) == 0
    assert "first-order kinematics, cosine cam" in out.read_text()
    capsys.readouterr()
    for kind in ("clearance", "mesh"):
        for extra, option in ((["--cam-offset", "0.5"], "--cam-offset"), (["--cam", "ellipse", "--waves", "3"], "--cam"),
                              (["--kinematics", "first-order", "--cam", "ellipse"], "--cam")):
            rc = main(["plot", kind, *DESIGN, *extra, "-o", str(tmp_path / "x.png")])
            one_line_error(capsys, rc, option)
    assert not (tmp_path / "x.png").exists()


def test_a_file_design_has_the_file_model(study_file, tmp_path, capsys):
    """FILE --at takes the model with the gear from the file (a model option beside it is refused), and a
    file that records no model (written before swg recorded it) is first-order, cosine."""
    import shutil
    import h5py
    data = P.load_study(study_file)
    d = P.design_from_file(data, 0, 0, 0)
    assert (d.kinematics, d.cam, float(d.cam_offset)) == ("exact", "cosine", 0.0)
    rc = main(["plot", "clearance", study_file, "--at", "0.3,0.7,0.2", "--kinematics", "first-order",
               "-o", str(tmp_path / "c.png")])
    one_line_error(capsys, rc, "--kinematics", "study FILE")
    old = tmp_path / "old.h5"
    shutil.copy(study_file, old)
    with h5py.File(old, "r+") as f:
        for k in ("kinematics", "cam", "cam_offset_mm"):
            del f.attrs[k]
    d = P.design_from_file(P.load_study(str(old)), 0, 0, 0)
    assert (d.kinematics, d.cam, float(d.cam_offset)) == ("first-order", "cosine", 0.0)
    out = tmp_path / "c.svg"
    assert main(["plot", "clearance", str(old), "--at", "0.3,0.7,0.2", "--psi-samples", "31", "-o", str(out)]) == 0
    assert "first-order kinematics, cosine cam" in out.read_text()


def test_clearance_from_file_svg(study_file, tmp_path, capsys):
    out = tmp_path / "c.svg"
    assert main(["plot", "clearance", study_file, "--at", "0.31,0.69,0.19", "--psi-samples", "91",
                 "-o", str(out)]) == 0
    text = out.read_text()
    for s in ("ψ [deg]", "clearance [µm]", "ξ_R = 0.3", "ξ_G = 0.7", "w0 = 0.18 mm", "nearest grid design"):
        assert s in text, s


@pytest.mark.parametrize("at,words", [
    ("0.3,0.7", ["--at", "XR,XG,W0"]),
    ("a,b,c", ["--at"]),
    ("0.3,0.7,9", ["--at", "range"]),
    ("0.3,nan,0.2", ["--at"]),
])
def test_clearance_bad_at(study_file, tmp_path, capsys, at, words):
    rc = main(["plot", "clearance", study_file, "--at", at, "-o", str(tmp_path / "c.png")])
    one_line_error(capsys, rc, *words)


def test_clearance_needs_design_or_at(study_file, tmp_path, capsys):
    rc = main(["plot", "clearance", "-o", str(tmp_path / "c.png")])
    one_line_error(capsys, rc, "--z-flex")
    rc = main(["plot", "clearance", study_file, "-o", str(tmp_path / "c.png")])
    one_line_error(capsys, rc, "--at")
    rc = main(["plot", "clearance", "--z-flex", "200", "--z-circ", "198", "--module", "0.2",
               "-o", str(tmp_path / "c.png")])
    one_line_error(capsys, rc, "--z-circ")
    assert not (tmp_path / "c.png").exists()


# --------------------------------------------------------------------------- mesh

def test_mesh_png(tmp_path, capsys):
    out = tmp_path / "m.png"
    assert main(["plot", "mesh", *DESIGN, "--steps", "7", "-o", str(out)]) == 0
    assert "closest approach" in capsys.readouterr().out
    not_blank_png(out)


def test_mesh_outlines_match_geometry():
    """The figure draws kernels.outline's polylines (tests/test_outline.py checks them against the
    independent polygons): the tooth between its root and tip circles, the circular spline between its
    tip and root circles, and at ψ = 0 tooth 0 w0 out on the major axis, mirror-symmetric in space 0."""
    from kernels import model as M
    from kernels import outline as O
    d = M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=0.7, w0=0.2)
    g = M.geometry(d)
    t = O.flex_outline(d)
    r = np.hypot(t[:, 0], t[:, 1])
    assert r.max() == pytest.approx(float(g.r_ar)) and r.min() == pytest.approx(float(g.r_fr))
    c = O.circ_outline(d)
    rc = np.hypot(c[:, 0], c[:, 1])
    assert rc.min() == pytest.approx(float(g.r_ag)) and rc.max() == pytest.approx(float(g.r_fg))
    q = O.outline_polylines(d, [0.0])["flex"][0]
    assert np.abs(q - (t + [0.0, 0.2])).max() < 1e-9
    assert np.abs(q[::-1] * [-1.0, 1.0] - q).max() < 1e-9
    fig, info = P.mesh_figure(d, steps=5, psi_samples=181)
    assert "[mm]" in fig.axes[0].get_xlabel() and "[mm]" in fig.axes[0].get_ylabel()
    assert math.isfinite(info["gap_min_um"])
    drawn = [line.get_xydata() for line in fig.axes[0].lines]
    shown = info["positions_deg"]            # --steps 5 over the cycle, and the closest approach ψ*
    star = shown.index(info["psi_min_deg"])
    assert len(shown) == 6 and np.allclose(shown[:star] + shown[star + 1:], np.linspace(-90, 90, 5))
    placed = O.outline_polylines(d, np.radians(shown), P.MESH_SAMPLING)["flex"]
    for k in range(len(shown)):             # the outlines drawn are kernels.outline's, y − r_G
        want = placed[k] - [0.0, float(g.r_g)]
        assert any(q.shape == want.shape and np.abs(q - want).max() < 1e-12 for q in drawn), shown[k]
    matplotlib.pyplot.close(fig)


# --------------------------------------------------------------------------- pareto

def test_pareto_png_front_matches_the_pareto_module(study_file, tmp_path, capsys):
    """The plotted front is the set explorer.pareto.front gives, and the figure is drawn."""
    from explorer import plots, results
    from explorer.pareto import front
    from explorer.query import where
    out = tmp_path / "p.png"
    rc = main(["plot", "pareto", study_file, "--max", "min_gap_um", "--min", "backlash_um",
               "--max", "engaged_teeth[10]", "--where", "min_gap > 0", "-o", str(out)])
    assert rc == 0, capsys.readouterr().err
    not_blank_png(out)
    objs = [("min_gap_um", True), ("backlash_um", False)]
    with results.open(study_file) as r:
        mask = where(r, "min_gap > 0")
        idx = front(r, objs, mask)
        fig, info = plots.pareto_figure(r, objs, mask, idx)
        fx, fy = info["front"]
        assert sorted(fx) == sorted(r.resolve("min_gap_um").reshape(-1)[idx])
        assert "µm" in info["ax"].get_xlabel() or "_um" in info["ax"].get_xlabel()


@pytest.mark.parametrize("objs", [["--max", "min_gap_um"], ["--max", "nope", "--min", "backlash_um"]])
def test_pareto_bad_objectives(study_file, tmp_path, capsys, objs):
    rc = main(["plot", "pareto", study_file, *objs, "-o", str(tmp_path / "x.png")])
    one_line_error(capsys, rc, "--m")


# --------------------------------------------------------------------------- issue 15

def test_help_lists_every_kind(capsys):
    """Issue 15.13: `swg plot --help` named three of its five kinds."""
    from explorer.cli import build_parser
    top = build_parser()
    plot = next(a for a in top._subparsers._group_actions[0].choices.items() if a[0] == "plot")[1]
    kinds = list(plot._subparsers._group_actions[0].choices)
    assert len(kinds) >= 5
    assert main(["plot", "--help"]) == 0
    head = capsys.readouterr().out.split("positional arguments")[0]     # usage and description
    for k in kinds:
        assert k in head, k
    assert main(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    summary = text[text.index(" plot figures:"):][:120]               # the top-level line of plot
    assert "Pareto" in summary and "Monte Carlo" in summary


@pytest.mark.parametrize("kind,extra", [("clearance", ["--z-flex", "160"]), ("clearance", ["--module", "0.25"]),
                                        ("mesh", ["--pressure-angle", "20"]), ("mesh", ["--harmonic", "4:0.01"])])
def test_file_with_gear_options_is_refused(study_file, tmp_path, capsys, kind, extra):
    """Issue 15.12: FILE --at with --z-flex 160 silently used the file's gear. The gear of FILE --at is
    the file's; a gear option beside it (even one equal to its default) is refused, naming it."""
    out = tmp_path / "c.png"
    rc = main(["plot", kind, study_file, "--at", "0.3,0.7,0.2", *extra, "-o", str(out)])
    one_line_error(capsys, rc, extra[0], "FILE")
    assert not out.exists()
    assert main(["plot", kind, "--help"]) == 0
    assert "not both" in " ".join(capsys.readouterr().out.split())


def test_feasibility_of_a_file_with_nothing_computed_names_it(study_file, tmp_path, capsys):
    """Issue 15.12: the error read "FILE: holds no computed designs yet"."""
    from test_results import make_unfinished
    u = str(make_unfinished(study_file, tmp_path / "none.h5", 0))
    rc = main(["plot", "feasibility", u, "--w0", "0.2", "-o", str(tmp_path / "f.png")])
    line = one_line_error(capsys, rc, u, "no computed designs")
    assert "FILE" not in line
    rc = main(["plot", "pareto", u, "--max", "min_gap", "--min", "backlash", "-o", str(tmp_path / "p.png")])
    one_line_error(capsys, rc, u, "no computed designs")
    assert not list(tmp_path.glob("*.png"))


def test_pareto_with_no_designs_or_a_constant_objective(study_file, tmp_path, capsys):
    """Issue 15.12: no designs (or one) drew empty axes and exited 0; a constant objective is refused."""
    import h5py
    with h5py.File(study_file, "r") as f:
        gap, fe = f["min_gap"][...], f["feasible"][...]
        xf, xc, w0 = f["x_flex"][...], f["x_circ"][...], f["w0"][...]
    out = tmp_path / "p.png"
    base = ["plot", "pareto", study_file, "--max", "min_gap", "--min", "backlash", "-o", str(out)]
    big = float(np.nanmax(gap)) + 1.0
    rc = main(base + ["--where", f"min_gap > {big!r}"])
    one_line_error(capsys, rc, "--where", "no design")
    one = f"x_flex == {float(xf[0])!r} and x_circ == {float(xc[0])!r} and w0 == {float(w0[0])!r}"
    rc = main(base + ["--where", one])
    one_line_error(capsys, rc, "--where", "1 design")
    assert (fe == 1).sum() >= 2
    rc = main(["plot", "pareto", study_file, "--max", "min_gap", "--min", "feasible", "--where", "feasible",
               "-o", str(out)])
    one_line_error(capsys, rc, "--min", "feasible", "constant", f"{int((fe == 1).sum())} designs")
    assert not out.exists()


def _bare_files(study_file, tmp_path):
    """An HDF5 file with nothing swg wrote, a study file without its gear attributes, a swg mc file's
    top level (no study datasets)."""
    import shutil
    import h5py
    empty = tmp_path / "empty.h5"
    with h5py.File(empty, "w") as f:
        f["a"] = 1
    nogear = tmp_path / "nogear.h5"
    shutil.copy(study_file, nogear)
    with h5py.File(nogear, "r+") as f:
        del f.attrs["gear_z_flex"]
        f.attrs["gear_module_mm"] = "a lot"
    mc = tmp_path / "mc.h5"
    with h5py.File(mc, "w") as f:
        f.attrs.update(kind="swg montecarlo", n_designs=1)
    return empty, nogear, mc


@pytest.mark.parametrize("kind", ["feasibility", "clearance", "mesh", "pareto", "mc"])
def test_every_kind_on_files_lacking_what_it_needs(study_file, tmp_path, capsys, kind):
    """Each kind on a file without what it needs: one line naming the file, exit 2, nothing written."""
    empty, nogear, mc = _bare_files(study_file, tmp_path)
    out = tmp_path / "x.png"
    opts = {"feasibility": ["--w0", "0.2"], "clearance": ["--at", "0.3,0.7,0.2", "--psi-samples", "31"],
            "mesh": ["--at", "0.3,0.7,0.2", "--steps", "3"], "pareto": ["--max", "min_gap", "--min", "backlash"],
            "mc": []}[kind]
    files = [empty, mc] + ([nogear] if kind in ("clearance", "mesh", "mc") else []) + \
        ([study_file] if kind == "mc" else [])
    for path in files:
        rc = main(["plot", kind, str(path), *opts, "-o", str(out)])
        one_line_error(capsys, rc, str(path))
        assert not out.exists()
    if kind in ("feasibility", "pareto"):          # they need no gear: drawn, the title without it
        assert main(["plot", kind, str(nogear), *opts, "-o", str(out)]) == 0, capsys.readouterr().err
        not_blank_png(out)


def test_output_paths_are_checked_before_drawing(study_file, tmp_path, capsys):
    """Issue 15.11: a dangling link, a folder that is a file, the study file itself: one line naming -o."""
    link = tmp_path / "l.png"
    link.symlink_to(tmp_path / "gone" / "t.png")
    (tmp_path / "plain").write_text("x")
    for path, word in ((link, "--overwrite"), (tmp_path / "plain" / "x.png", "not a directory"),
                       (tmp_path / ("a" * 300 + ".png"), "longer")):
        rc = main(["plot", "feasibility", study_file, "--w0", "0.2", "-o", str(path)])
        one_line_error(capsys, rc, "-o", word)
    assert link.is_symlink() and not (tmp_path / "gone").exists()
    assert main(["plot", "feasibility", study_file, "--w0", "0.2", "-o", str(link), "--overwrite"]) == 0
    assert not link.is_symlink()
    not_blank_png(link)


# --------------------------------------------------------------------------- issue 19: titles, labels, mesh

GEAR_WORDS = ("Z_R/Z_G = 200/202", "m = 0.2 mm", "α0 = 20°", "h_a* = 1/1", "exact kinematics", "cosine cam")
MC_STUDY = """
[gear]
z_flex = 200
z_circ = 202
module = 0.2
pressure_angle_deg = 20.0
[grid]
x_flex = { values = [0.3] }
x_circ = { values = [0.7] }
w0_mm = { values = [0.2] }
[psi]
samples = 31
[evaluation]
backend = "numpy"
[montecarlo]
samples = 3
seed = 2
sensitivity_samples = 2
[montecarlo.tolerances]
x_flex = { dist = "normal", sigma = 0.01 }
cs_eccentricity_um = { dist = "normal", sigma = 5.0 }
"""


def _titles(fig):
    t = [a.get_title() for a in fig.axes]
    if fig._suptitle is not None:
        t.append(fig._suptitle.get_text())
    return " | ".join(t)


def _design(x_circ=0.7):
    from kernels import model as M
    return M.Design(z_flex=200, z_circ=202, module=0.2, x_flex=0.3, x_circ=x_circ, w0=0.2)


@pytest.fixture(scope="module")
def mc_file(tmp_path_factory):
    """A 3-sample swg mc file of the quickstart gear (numpy, 31 ψ, Sobol' with 2 base samples)."""
    d = tmp_path_factory.mktemp("plotmc")
    (d / "t.toml").write_text(MC_STUDY)
    assert main(["mc", str(d / "t.toml"), "--no-progress"]) == 0
    return str(d / "t-mc.h5")


def test_gear_words():
    from kernels import model as M
    assert P.gear_words(_design()) == ", ".join(GEAR_WORDS)
    e = M.Design(z_flex=160, z_circ=162, module=0.25, pressure_angle=math.radians(30.0), x_flex=0.3, x_circ=0.7,
                 ha_flex=0.8, ha_circ=0.9, w0=0.25, cam="ellipse", cam_offset=0.5)
    assert P.gear_words(e) == ("Z_R/Z_G = 160/162, m = 0.25 mm, α0 = 30°, h_a* = 0.8/0.9, exact kinematics, "
                               "ellipse cam, offset 0.5 mm")


def test_every_figure_title_names_the_gear(study_file, mc_file, tmp_path):
    """Feasibility (single and grid), clearance, mesh, Pareto, Monte Carlo and design figures all name
    Z_R/Z_G, m, α0, h_a*, kinematics and cam in their titles."""
    from explorer import results
    from explorer.pareto import front
    data = P.load_study(study_file)
    assert P.gear_words_attrs(data["attrs"]) == P.gear_title(data["attrs"]) == ", ".join(GEAR_WORDS)
    figs = [P.feasibility_figure(data, 0.2)[0], P.feasibility_figure(data, 0.2, grid=True)[0],
            P.clearance_figure(_design(), 91)[0], P.mesh_figure(_design(), psi_samples=91)[0],
            P.mc_figure(P.load_mc(mc_file))[0]]
    objs = [("min_gap_um", True), ("backlash_um", False)]
    with results.open(study_file) as r:
        mask = r.computed() & (r.resolve("min_gap") > 0)
        figs.append(P.pareto_figure(r, objs, mask, front(r, objs, mask))[0])
    inputs = dict(z_flex=200, z_circ=202, module_mm=0.2, pressure_angle_deg=20.0, ha_flex=1.0, ha_circ=1.0,
                  kinematics="exact", cam="cosine", cam_offset_mm=0.0, metric="min_gap", target_um=2.0)
    sols = [dict(branch=0, x_flex=x, x_circ=0.5 + x, feasible=True, w0_mm=0.2) for x in (0.1, 0.2, 0.3)]
    figs.append(P.design_figure({"inputs": inputs, "solutions": sols, "least_backlash": None})[0])
    for fig in figs:
        text = _titles(fig)
        for w in GEAR_WORDS:
            assert w in text, (w, text)
        matplotlib.pyplot.close(fig)


def test_pareto_and_mc_axes_read_as_words_with_units(study_file, mc_file):
    from explorer import results
    from explorer.pareto import front
    objs = [("min_gap_um", True), ("backlash", False), ("engaged_teeth[10]", True)]
    with results.open(study_file) as r:
        mask = r.computed()
        fig, info = P.pareto_figure(r, objs, mask, front(r, objs, mask))
    ax = info["ax"]
    assert ax.get_xlabel().startswith("min gap [µm]") and ax.get_ylabel().startswith("backlash [µm]")
    cbar = [a.get_ylabel() for a in fig.axes if a is not ax]
    assert any(t.startswith("engaged teeth (gap < 10 µm)") for t in cbar), cbar
    for t in [ax.get_xlabel(), ax.get_ylabel()] + cbar:
        assert not any(raw in t for raw in ("min_gap", "backlash_um", "engaged_teeth", "_um")), t
    matplotlib.pyplot.close(fig)
    assert P.axis_label("min_gap_um") == "min gap [µm]" and P.axis_label("psi_gap_deg") == "ψ of min gap [deg]"
    assert P.axis_label("engaged_teeth[5]") == "engaged teeth (gap < 5 µm) [–]"
    fig, info = P.mc_figure(P.load_mc(mc_file))
    names = [t.get_text() for t in info["bars"].get_yticklabels()]
    assert names == ["flexspline tooth thickness Δξ_R [–]", "circular spline eccentricity [µm]"]
    legend = " ".join(t.get_text() for t in info["ax"].get_legend().get_texts())
    assert "P(interference)" in legend and "[µm]" in info["ax"].get_xlabel()
    matplotlib.pyplot.close(fig)


def test_mesh_marks_the_refined_min_gap_and_zooms_to_the_teeth():
    """The marked closest approach is the reference's min gap over the cycle, minimised here by
    scipy's bounded search (independent of the figure's resampling) to 0.01 µm; the drawn line between
    the two nearest outline points is that long (to 0.05 µm); the view holds every tooth shown and is
    under half the old fixed ±2.2πm width."""
    from scipy.optimize import minimize_scalar
    from kernels import reference as R
    d = _design()
    fig, info = P.mesh_figure(d, psi_samples=181)
    ax = fig.axes[0]
    p = math.radians(info["psi_min_deg"])
    res = minimize_scalar(lambda t: R.curves(d, [t])["gap"][0, 0], bounds=(p - 0.02, p + 0.02), method="bounded",
                          options={"xatol": 1e-9})
    assert info["gap_min_um"] == pytest.approx(res.fun * 1000, abs=0.01)
    assert any(f"min gap = {res.fun * 1000:.2f} µm" in t.get_text() for t in ax.texts)
    a, b = info["closest"]
    assert math.hypot(*(a - b)) * 1000 == pytest.approx(abs(res.fun) * 1000, abs=0.05)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    for q in info["outlines"].values():
        assert x0 < q[:, 0].min() and q[:, 0].max() < x1 and y0 < q[:, 1].min() and q[:, 1].max() < y1
    assert (x1 - x0) < 0.5 * 4.4 * math.pi * 0.2
    assert len(info["positions_deg"]) == 4 and 0.0 in info["positions_deg"]
    assert not info["interference"]
    matplotlib.pyplot.close(fig)


def test_mesh_shades_interference_only_where_the_bodies_overlap():
    """ξ_G = 0.55 interferes (min gap < 0): a red patch is drawn, and its points lie inside both bodies
    by the model's signed distances; ξ_G = 0.7 does not interfere: no patch."""
    from kernels import reference as R
    fig, info = P.mesh_figure(_design(0.55), psi_samples=181)
    assert info["gap_min_um"] < 0 and info["interference"]
    p, cs = info["interference"][0]
    verts = np.concatenate([v.vertices for v in cs.get_paths() if len(v.vertices)])
    assert len(verts) > 3
    cl = R.Clearance(_design(0.55))
    sf, sc = P._signed(cl, math.radians(p), verts + [0.0, float(R.M.geometry(_design(0.55)).r_g)],
                       verts + [0.0, float(R.M.geometry(_design(0.55)).r_g)])
    assert np.all(np.maximum(sf, sc) < 2e-4)        # on or inside both bodies, to the grid's step
    matplotlib.pyplot.close(fig)
    fig, info = P.mesh_figure(_design(0.7), psi_samples=91)
    assert info["interference"] == []
    matplotlib.pyplot.close(fig)


def test_axes_functions_draw_into_a_given_axes():
    fig, (a1, a2) = matplotlib.pyplot.subplots(1, 2, figsize=(10, 4))
    ci = P.clearance_axes(a1, _design(), 91)
    mi = P.mesh_axes(a2, _design(), positions=[0.0, 40.0], psi_samples=91)
    assert len(a1.lines) >= 3 and "gap" in ci["minima"] and "Z_R/Z_G" in ci["title"]
    assert mi["positions_deg"] == sorted(mi["positions_deg"]) or len(mi["positions_deg"]) == 3
    assert 0.0 in mi["positions_deg"] and 40.0 in mi["positions_deg"] and mi["psi_min_deg"] > 0
    assert len(a2.lines) >= 3 and mi["inset"] in a2.child_axes
    assert a1.get_title() == "" and a2.get_title() == ""          # the caller titles them
    matplotlib.pyplot.close(fig)


@pytest.mark.parametrize("extra,option", [(["--positions", "0,abc"], "--positions"),
                                          (["--positions", "0,200"], "--positions"),
                                          (["--positions", "nan"], "--positions"),
                                          (["--positions", "0", "--steps", "3"], "--steps")])
def test_mesh_positions_bad(tmp_path, capsys, extra, option):
    out = tmp_path / "m.png"
    rc = main(["plot", "mesh", *DESIGN, *extra, "-o", str(out)])
    one_line_error(capsys, rc, option)
    assert not out.exists()


def test_mesh_positions_drawn(tmp_path, capsys):
    out = tmp_path / "m.svg"
    assert main(["plot", "mesh", *DESIGN, "--positions", "0,30,50", "-o", str(out)]) == 0
    text = out.read_text()
    for s in ("ψ = 0.0°", "ψ = 30.0°", "ψ = 50.0°", "ψ* = 63.6°", "α0 = 20°"):
        assert s in text, s
