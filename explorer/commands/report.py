"""``swg report DESIGN -o FILE.pdf|FILE.html``: the one-page A4 design report (explorer.report) of one
design, given by the ``swg check`` options or as ``RESULTS.h5 --at XR,XG,W0``; with ``--mc
RESULTS-mc.h5`` it adds P(interference) and the sensitivity of a ``swg mc`` run of the same design.

The output is checked before any work and never replaced without ``--overwrite``; bad input is one
line naming the option, exit 2.
"""
from __future__ import annotations

import math
import os

from kernels import model as M
from kernels.backends import PRECISIONS, BackendError, get_backend

from ..errors import UsageError
from ..schema import DEFAULT_PSI_SAMPLES
from .common import check_new_file, write_new_file
from .options import add_strength_options, number, strength_from_args
from .single import SINGLE_DESIGN_RULE, add_single_design_options, single_design

SUFFIXES = (".pdf", ".html")


def add_parser(subparsers) -> None:
    """``swg report``: the design (single.add_single_design_options), the evaluation of swg check,
    the strength options, --mc / --mc-design and the output."""
    p = subparsers.add_parser("report", help="a one-page A4 design report (PDF or HTML)",
                              description="One A4 page that a design review reads: every input, the verdict, "
                              "the table of swg check, the clearance curve over ψ, the mesh at the closest "
                              "approach, the tooth-strength checks and, with --mc, P(interference) and the "
                              "sensitivity of a swg mc run of the same design; the version and the date. "
                              + SINGLE_DESIGN_RULE)
    add_single_design_options(p)
    e = p.add_argument_group("evaluation")
    e.add_argument("--psi-samples", type=int, default=DEFAULT_PSI_SAMPLES,
                   help=f"ψ samples over one engagement ({DEFAULT_PSI_SAMPLES})")
    e.add_argument("--engaged-threshold", type=number, action="append", metavar="UM",
                   help="gap below which a tooth counts as engaged [µm] (5); repeatable (the first "
                   "shades the engagement zone of the curve)")
    e.add_argument("--margin", type=number, default=0.0, help="margin [µm] (≥ 0, default 0), as swg check")
    e.add_argument("--backend", default="numpy",
                   help="numpy (the float64 reference; default), warp[:cuda:N|:cpu], opencl[:P:D] or auto")
    e.add_argument("--precision", default="float64", choices=PRECISIONS, help="kernel precision (float64)")
    add_strength_options(p)
    m = p.add_argument_group("Monte Carlo")
    m.add_argument("--mc", metavar="RESULTS-mc.h5", help="a swg mc file of this design: adds P(interference) "
                   "with its interval and the sensitivity bars")
    m.add_argument("--mc-design", type=int, default=0, metavar="N", help="which design of the --mc file (0)")
    o = p.add_argument_group("output")
    o.add_argument("-o", "--output", required=True, metavar="FILE.pdf|FILE.html",
                   help="the report; PDF (one A4 page) or one self-contained HTML file, from the suffix")
    o.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    p.set_defaults(handler=_report)


def _output(args) -> tuple[str, str]:
    """(-o path, "pdf" or "html"), checked before any work (common.check_new_file)."""
    path = args.output
    ext = os.path.splitext(path)[1].lower()
    if ext not in SUFFIXES:
        raise UsageError("-o", f"the file name must end in .pdf or .html (got {path!r})")
    inputs = tuple(x for x in (getattr(args, "file", None), args.mc) if x)
    check_new_file(path, "-o", args.overwrite, inputs)
    return path, ext[1:]


def _load_mc(args):
    """The design --mc-design of the --mc file (explorer.mcstore.load_design), or None without --mc."""
    if args.mc is None:
        if args.mc_design != 0:
            raise UsageError("--mc-design", "needs --mc RESULTS-mc.h5")
        return None
    from .. import mcstore
    if not os.path.exists(args.mc):
        raise UsageError("--mc", f"{args.mc}: no such file")
    if args.mc_design < 0:
        raise UsageError("--mc-design", f"must be ≥ 0 (got {args.mc_design})")
    try:
        return mcstore.load_design(args.mc, args.mc_design, "--mc-design")
    except mcstore.McFileError as e:
        param = e.param if e.param == "--mc-design" else "--mc"
        rule = e.rule if e.param in ("--mc-design", "--mc") else f"{e.param}: {e.rule}"
        raise UsageError(param, rule) from None


def mc_nominal_design(path: str, index: int, point: dict) -> M.Design | None:
    """The nominal design of design ``index`` of a swg mc file: the gear and model of its study text
    (root attribute ``study_text``) at the design's ξ_R, ξ_G, w0 (``point``: its attributes); None
    when the file's study text cannot be read back."""
    import tomllib

    import h5py

    from ..study import parse
    try:
        with h5py.File(path, "r") as f:
            text = f.attrs["study_text"]
        text = text.decode() if isinstance(text, bytes) else str(text)
        s = parse(tomllib.loads(text), text=text)
    except Exception:          # noqa: BLE001 - an older or foreign file: the point is still compared
        return None
    g = s.gear
    return M.Design(z_flex=g["z_flex"], z_circ=g["z_circ"], module=g["module"],
                    pressure_angle=math.radians(g["pressure_angle_deg"]), x_flex=float(point["x_flex"]),
                    x_circ=float(point["x_circ"]), ha_flex=g["ha_flex"], ha_circ=g["ha_circ"],
                    c_flex=g["c_flex"], c_circ=g["c_circ"], waves=g["waves"], w0=float(point["w0_mm"]),
                    harmonics=s.harmonics, neutral_radius=s.neutral_radius_mm, kinematics=s.kinematics,
                    cam=s.cam, cam_offset=s.cam_offset_mm)


_COMPARED = ("z_flex", "z_circ", "module", "pressure_angle", "x_flex", "x_circ", "ha_flex", "ha_circ",
             "c_flex", "c_circ", "waves", "w0", "neutral_radius", "kinematics", "cam", "cam_offset")


def mc_mismatch(design: M.Design, path: str, index: int, mc: dict) -> str | None:
    """Why design ``index`` of the swg mc file is not ``design`` (the field that differs, in words),
    or None when it is the same design (numbers equal to 1e-9 relative)."""
    a = mc["attrs"]
    close = lambda x, y: (x is None and y is None) or (x is not None and y is not None and (
        x == y if isinstance(x, str) else math.isclose(float(x), float(y), rel_tol=1e-9, abs_tol=1e-12)))
    point = {"x_flex": design.x_flex, "x_circ": design.x_circ, "w0": design.w0}
    theirs = {"x_flex": a["x_flex"], "x_circ": a["x_circ"], "w0": a["w0_mm"]}
    for k in point:
        if not close(point[k], theirs[k]):
            return (f"design {index} of {path} is ξ_R {float(a['x_flex']):g}, ξ_G {float(a['x_circ']):g}, "
                    f"w0 {float(a['w0_mm']):g} mm, not this design's ξ_R {float(design.x_flex):g}, "
                    f"ξ_G {float(design.x_circ):g}, w0 {float(design.w0):g} mm (choose --mc-design, or the design)")
    nom = mc_nominal_design(path, index, a)
    if nom is None:
        return None
    for k in _COMPARED:
        if not close(getattr(design, k), getattr(nom, k)):
            return f"design {index} of {path} is of another gear or model ({k} {getattr(nom, k)} ≠ {getattr(design, k)})"
    if len(design.harmonics) != len(nom.harmonics) or not all(
            close(x, y) for h1, h2 in zip(design.harmonics, nom.harmonics) for x, y in zip(h1, h2)):
        return f"design {index} of {path} has other wave generator harmonics"
    return None


def _report(args) -> int:
    """Check the output and the inputs before any work, evaluate as swg check, draw the page, write it."""
    from .. import plots, report
    from .check import options_from_args, run_check
    path, fmt = _output(args)
    opts = options_from_args(args)
    try:
        M.check_resources(args.psi_samples, curves=True)     # the page draws the curves too
    except M.InputError as e:
        raise UsageError("--psi-samples", e.rule) from None
    rim, youngs, limits = strength_from_args(args)
    mc = _load_mc(args)
    try:
        design, _ = single_design(args, "report")
    except plots.PlotInputError as e:
        raise UsageError(e.param, e.rule) from None
    M.validate(design)
    source = "" if args.file is None else f"nearest grid design of {args.file} to --at {args.at}"
    if mc is not None:
        why = mc_mismatch(design, args.mc, args.mc_design, mc)
        if why:
            raise UsageError("--mc", why)
    try:
        backend = get_backend(args.backend, args.precision)
    except BackendError as e:
        raise UsageError("--backend", str(e)) from None
    result = run_check(design, opts, backend, rim, youngs, limits)
    fig, info = report.report_figure(design, opts, result, mc, args.mc or "", args.mc_design, source)
    write = (lambda fh: report.write_pdf(fig, fh)) if fmt == "pdf" else (lambda fh: report.write_html(fig, info, fh))
    write_new_file(path, "-o", args.overwrite, write, binary=True)
    print(f"wrote {path}")
    print(f"  {info['verdict']}")
    return 0
