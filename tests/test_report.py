"""``swg report`` (explorer.report, explorer.commands.report): the PDF is exactly one A4 page that is not
blank; the page says the verdict, the min gap as ``swg check`` prints it, the version, the model
version, today's date and, with --mc, P(interference) as the swg mc file holds it; the HTML is one
self-contained file saying the same; an existing file is never replaced without --overwrite; bad input
is one line naming the option, exit 2; a study FILE --at works."""
from __future__ import annotations

import base64
import datetime
import html
import io
import re
import shutil
import subprocess

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from explorer import report as REP  # noqa: E402
from explorer.cli import main  # noqa: E402
from explorer.verdicts import num, verdict_line  # noqa: E402
from explorer.version import __version__  # noqa: E402
from kernels.model import MODEL_VERSION  # noqa: E402
from cli_errors import one_line_error  # noqa: E402

PSI = ["--psi-samples", "91"]
DESIGN = ["--z-flex", "40", "--z-circ", "42", "--module", "0.5", "--x-flex", "0.3", "--x-circ", "0.8",
          "--w0", "0.5"]
STUDY = """
[gear]
z_flex = 40
z_circ = 42
module = 0.5
[grid]
x_flex = { values = [0.3] }
x_circ = { values = [0.8] }
w0_mm = { values = [0.5] }
[psi]
samples = 91
[evaluation]
backend = "numpy"
[montecarlo]
samples = 8
seed = 2
sensitivity_samples = 2
[montecarlo.tolerances]
x_flex = { dist = "normal", sigma = 0.01 }
cs_eccentricity_um = { dist = "normal", sigma = 5.0 }
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """(study file, swg mc file) of the one design DESIGN: the study computed by swg run, the Monte
    Carlo (8 samples, Sobol' of 2 base samples) by swg mc."""
    d = tmp_path_factory.mktemp("report")
    st = d / "g.toml"
    st.write_text(STUDY)
    assert main(["run", str(st), "--no-progress"]) == 0
    assert main(["mc", str(st), "--no-progress", "-o", str(d / "g-mc.h5")]) == 0
    return str(d / "g.h5"), str(d / "g-mc.h5")


def pdf_pages(data: bytes) -> int:
    """The number of page objects of a PDF (``/Type /Page``, not ``/Pages``)."""
    return len(re.findall(rb"/Type\s*/Page(?![s\w])", data))


def not_blank(png: bytes, fraction=0.05):
    """A PNG that is not one flat colour: pixel variance and a share of non-white pixels."""
    img = mpimg.imread(io.BytesIO(png), format="png")
    rgb = img[..., :3]
    assert rgb.shape[0] > 200 and rgb.shape[1] > 100
    assert float(np.var(rgb)) > 1e-3
    ink = float(np.mean(np.any(rgb < 0.9, axis=-1)))
    assert ink > fraction, ink
    return img


def check_min_gap(capsys, *argv) -> str:
    """The min gap [µm] as ``swg check`` prints it for the same design and options."""
    assert main(["check", *argv]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.strip().startswith("min gap"))
    return re.search(r"(-?\d+\.\d{3}) µm", line).group(1)


@pytest.fixture
def captured(monkeypatch):
    """The figure and info that swg report draws (explorer.report.report_figure), kept for the test."""
    seen = {}
    real = REP.report_figure

    def keep(*a, **kw):
        fig, info = real(*a, **kw)
        seen.update(fig=fig, info=info)
        return fig, info
    monkeypatch.setattr(REP, "report_figure", keep)
    return seen


def test_pdf_is_one_a4_page_saying_verdict_gap_version_date_and_p(files, tmp_path, capsys, captured):
    _, mc = files
    out = tmp_path / "r.pdf"
    rc = main(["report", *DESIGN, *PSI, "--rim-thickness", "0.6", "--youngs-modulus", "206",
               "--min-tip-land", "0.2", "--mc", mc, "-o", str(out)])
    assert rc == 0, capsys.readouterr().err
    capsys.readouterr()
    data = out.read_bytes()
    assert data.startswith(b"%PDF")
    assert pdf_pages(data) == 1
    boxes = re.findall(rb"/MediaBox\s*\[\s*0\s+0\s+([\d.]+)\s+([\d.]+)\s*\]", data)
    assert len(boxes) == 1
    w, h = (float(x) for x in boxes[0])
    assert 595.0 <= w < 596.0 and 841.0 <= h < 842.0            # A4 portrait: 210 × 297 mm
    fig = captured["fig"]
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=60, facecolor="white")
    not_blank(buf.getvalue())
    if shutil.which("pdftoppm"):                                 # the PDF itself, rendered by poppler
        subprocess.run(["pdftoppm", "-png", "-r", "40", str(out), str(tmp_path / "page")], check=True)
        pages = sorted(tmp_path.glob("page*.png"))
        assert len(pages) == 1
        not_blank(pages[0].read_bytes())
    text = REP.page_texts(fig)
    gap = check_min_gap(capsys, *DESIGN, *PSI)
    from explorer.commands.check import options_from_args, run_check  # the result computed again
    from explorer.commands.options import design_from_args
    from explorer.cli import build_parser
    a = build_parser().parse_args(["check", *DESIGN, *PSI])
    r = run_check(design_from_args(a), options_from_args(a))
    assert num(r["min_gap_um"], 3) == gap
    assert f"{gap} µm" in text
    assert verdict_line(r) in text and "verdict: FEASIBLE" in text      # a 73 µm gap: no interference
    assert "strength: OK" in text                                       # tip lands ≥ 0.2 m
    assert f"swg {__version__}" in text and f"model {MODEL_VERSION}" in text
    assert datetime.date.today().isoformat() in text
    with h5py.File(mc, "r") as f:
        g = f["design_0"].attrs
        p = f"P(interference) = {g['p_interference']:.4f}  [{g['p_interference_low']:.4f}, {g['p_interference_high']:.4f}]"
        names = set(f["design_0/sensitivity/names"].asstr()[...])
    assert p in text
    from explorer.plots import tolerance_label                          # the sensitivity bars' labels, in words
    labels = {tolerance_label(n) for n in names}
    assert labels <= set(text.splitlines()) and not names & set(text.splitlines())
    # the page has the mesh and the clearance panels, and the strength rows
    assert "Mesh at the closest approach" in text and "Clearance over one engagement" in text
    assert "tip land, flexspline" in text and "rim bending stress (E = 206 GPa), peak" in text
    fig.savefig("/tmp/report_sample.png", dpi=110, facecolor="white")


def test_html_is_self_contained_and_says_the_same(files, tmp_path, capsys):
    _, mc = files
    out = tmp_path / "r.html"
    assert main(["report", *DESIGN, *PSI, "--mc", mc, "-o", str(out)]) == 0, capsys.readouterr().err
    capsys.readouterr()
    page = out.read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>") and "</html>" in page
    assert "src=\"http" not in page and "<link" not in page and "<script" not in page   # nothing fetched
    png = base64.b64decode(re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page).group(1))
    not_blank(png)
    gap = check_min_gap(capsys, *DESIGN, *PSI)
    assert f"{gap} µm" in page
    assert html.escape("verdict: FEASIBLE") in page
    assert f"swg {__version__}" in page and f"model {MODEL_VERSION}" in page
    assert datetime.date.today().isoformat() in page
    with h5py.File(mc, "r") as f:
        assert f"{f['design_0'].attrs['p_interference']:.4f}" in page


def test_a_study_file_at_a_point(files, tmp_path, capsys, captured):
    study, mc = files
    out = tmp_path / "r.pdf"
    rc = main(["report", study, "--at", "0.31,0.79,0.5", *PSI, "--mc", mc, "--mc-design", "0", "-o", str(out)])
    assert rc == 0, capsys.readouterr().err
    capsys.readouterr()
    assert pdf_pages(out.read_bytes()) == 1
    text = REP.page_texts(captured["fig"])
    assert f"nearest grid design of {study}" in text
    assert f"{check_min_gap(capsys, *DESIGN, *PSI)} µm" in text         # the file's grid design 0.3, 0.8, 0.5
    rc = main(["report", study, "--at", "0.3,0.8,0.5", "--module", "0.5", "-o", str(tmp_path / "x.pdf")])
    one_line_error(capsys, rc, "--module")


def test_never_overwrites_without_asking(tmp_path, capsys):
    out = tmp_path / "r.pdf"
    out.write_bytes(b"keep me")
    rc = main(["report", *DESIGN, *PSI, "-o", str(out)])
    one_line_error(capsys, rc, "-o", "--overwrite")
    assert out.read_bytes() == b"keep me"
    assert main(["report", *DESIGN, *PSI, "-o", str(out), "--overwrite"]) == 0
    capsys.readouterr()
    assert pdf_pages(out.read_bytes()) == 1


@pytest.mark.parametrize("extra, words", [
    (["-o", "{tmp}/r.png"], ["-o", ".pdf or .html"]),
    (["-o", "{tmp}/no/r.pdf"], ["-o", "does not exist"]),
    (["--psi-samples", "1", "-o", "{tmp}/r.pdf"], ["--psi-samples"]),
    (["--margin", "-1", "-o", "{tmp}/r.pdf"], ["--margin"]),
    (["--engaged-threshold", "0", "-o", "{tmp}/r.pdf"], ["--engaged-threshold"]),
    (["--rim-thickness", "-1", "-o", "{tmp}/r.pdf"], ["--rim-thickness"]),
    (["--youngs-modulus", "206", "-o", "{tmp}/r.pdf"], ["--youngs-modulus"]),
    (["--backend", "nonesuch", "-o", "{tmp}/r.pdf"], ["--backend"]),
    (["--mc", "{tmp}/missing.h5", "-o", "{tmp}/r.pdf"], ["--mc", "no such file"]),
    (["--mc", "{mc}", "--mc-design", "3", "-o", "{tmp}/r.pdf"], ["--mc-design", "0..0"]),
    (["--mc-design", "1", "-o", "{tmp}/r.pdf"], ["--mc-design", "needs --mc"]),
    (["--mc", "{study}", "-o", "{tmp}/r.pdf"], ["--mc", "not a swg mc file"]),
])
def test_bad_input_is_one_line_naming_the_option(files, tmp_path, capsys, extra, words):
    study, mc = files
    argv = [x.format(tmp=tmp_path, mc=mc, study=study) for x in extra]
    one_line_error(capsys, main(["report", *DESIGN, *PSI, *argv]), *words)
    assert not list(tmp_path.glob("r.*"))


def test_an_mc_file_of_another_design_is_refused(files, tmp_path, capsys):
    _, mc = files
    other = [x if x != "0.8" else "0.7" for x in DESIGN]                 # ξ_G 0.7, not the file's 0.8
    one_line_error(capsys, main(["report", *other, *PSI, "--mc", mc, "-o", str(tmp_path / "r.pdf")]),
                   "--mc", "ξ_G 0.8")
    gear = list(DESIGN)
    gear[gear.index("--module") + 1] = "0.45"                           # another module, same point
    one_line_error(capsys, main(["report", *gear, *PSI, "--mc", mc, "-o", str(tmp_path / "r.pdf")]),
                   "--mc", "module")
    assert not (tmp_path / "r.pdf").exists()


def test_report_is_listed_in_help(capsys):
    assert main(["--help"]) == 0
    assert "report" in capsys.readouterr().out
