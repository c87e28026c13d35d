"""``swg plot``: figures of a study file (``feasibility``) and of one design (``clearance``, ``mesh``).

The format comes from the output file's suffix (.png, .svg, .pdf); an existing file is only replaced
with ``--overwrite``. Bad input is one line naming the option, exit 2.
"""
from __future__ import annotations

import math
import os

from kernels import model as M

from ..errors import UsageError
from ..schema import DEFAULT_PSI_SAMPLES, check_psi_samples
from .common import check_new_file, echo, open_results, plural, where_mask, write_new_file
from .options import add_design_options, add_objective_options, design_from_args
from .single import add_single_design_options as _single_design_options
from .single import parse_point as _pair
from .single import SINGLE_DESIGN_RULE
from .single import single_design as _design


def _output(args) -> str:
    """-o checked before any work: a known suffix, and a file that may be written (common.check_new_file:
    not existing without --overwrite, not the input file, in a writable folder)."""
    path = args.output
    ext = os.path.splitext(path)[1].lower()
    from ..plots import FORMATS
    if ext not in FORMATS:
        raise UsageError("-o", f"the file name must end in {', '.join(FORMATS)} (got {path!r})")
    inputs = (args.file,) if getattr(args, "file", None) else ()
    return check_new_file(path, "-o", args.overwrite, inputs)


def _save(fig, path: str, overwrite: bool) -> None:
    """Write the figure: a new file created exclusively, or (--overwrite) written beside the old one
    and renamed over it; one line naming -o if that fails."""
    from ..plots import close, save
    fmt = os.path.splitext(path)[1].lower()[1:]
    try:
        write_new_file(path, "-o", overwrite, lambda fh: save(fig, fh, fmt), binary=True)
    finally:
        close(fig)
    print(f"wrote {path}")


def _wrap(fn):
    """PlotInputError → UsageError (one line, exit 2)."""
    def handler(args):
        from ..plots import PlotInputError
        try:
            return fn(args)
        except PlotInputError as e:
            raise UsageError(e.param, e.rule) from None
    return handler


def _feasibility(args) -> int:
    from .. import plots
    out = _output(args)
    mark = _pair(args.mark, "--mark", 2) if args.mark else None
    data = plots.load_study(args.file)
    fig, info = plots.feasibility_figure(data, args.w0, margin=args.margin, mark=mark, grid=args.grid)
    _save(fig, out, args.overwrite)
    if not args.grid:
        print(f"  w0 slice used: {info['w0_used'][0]:.6g} mm")
    return 0


def _clearance(args) -> int:
    from .. import plots
    out = _output(args)
    check_psi_samples(args.psi_samples, "--psi-samples", UsageError)
    try:
        M.check_resources(args.psi_samples, curves=True)     # as swg check: refused before any work
    except M.InputError as e:
        raise UsageError("--psi-samples", e.rule) from None
    if not (args.engaged_threshold > 0 and math.isfinite(args.engaged_threshold)):
        raise UsageError("--engaged-threshold", f"must be > 0 µm (got {args.engaged_threshold:g})")
    d, extra = _design(args, "plot clearance")
    fig, info = plots.clearance_figure(d, args.psi_samples, args.engaged_threshold, extra)
    _save(fig, out, args.overwrite)
    return 0


def parse_positions(text: str, option: str = "--positions") -> list:
    """DEG,DEG,... → the ψ values [deg] (finite numbers); UsageError naming ``option`` otherwise."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise UsageError(option, f"must be DEG,DEG,... (wave generator angles ψ in degrees), got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise UsageError(option, f"must be finite angles in degrees, got {text!r}")
    return vals


def _mesh(args) -> int:
    from .. import plots
    out = _output(args)
    if args.steps is not None and args.positions is not None:
        raise UsageError("--steps", "give --steps or --positions, not both")
    if args.steps is not None and not 2 <= args.steps <= plots.MAX_POSITIONS:
        raise UsageError("--steps", f"must be between 2 and {plots.MAX_POSITIONS} (got {args.steps})")
    positions = parse_positions(args.positions) if args.positions is not None else None
    d, extra = _design(args, "plot mesh")
    if positions is not None:
        plots.check_positions(d, positions)            # before any work: PlotInputError → one line
    fig, info = plots.mesh_figure(d, steps=args.steps, positions=positions, title_extra=extra)
    _save(fig, out, args.overwrite)
    print(f"  closest approach: gap {info['gap_min_um']:.3f} µm at ψ = {info['psi_min_deg']:.2f}°")
    return 0


def _pareto(args) -> int:
    import numpy as np
    from .. import plots
    from ..pareto import front
    out = _output(args)
    objectives = args.objectives or []
    if not 2 <= len(objectives) <= 3:
        raise UsageError("--max/--min", f"give two or three objectives (got {len(objectives)})")
    args.limit, args.csv = 0, None            # what open_results checks for swg query
    with open_results(args) as r:
        for name, mx in objectives:
            if r.canonical(name) is None:
                raise UsageError("--max" if mx else "--min",
                                 f"unknown name {name!r}; valid names: " + ", ".join(r.names()))
        if r.n_computed == 0:
            raise UsageError(args.file, "holds no computed designs yet")
        mask = where_mask(r, args.where)
        n = int(np.count_nonzero(mask))
        if n < 2:
            what = "no design" if n == 0 else "only 1 design"
            if args.where:
                raise UsageError("--where", f"selects {what} of the {plural(r.n_computed, 'computed design')}; "
                                 "a Pareto plot needs at least 2")
            raise UsageError(args.file, f"holds {what} computed; a Pareto plot needs at least 2")
        idx = front(r, objectives, mask)
        extra = f"\nconstraints: {echo(args.where, 120)}" if args.where else ""   # the gear: pareto_figure
        fig, _ = plots.pareto_figure(r, objectives, mask, idx, extra)
        _save(fig, out, args.overwrite)
        print(f"  {plural(int(idx.size), 'design')} on the front of {n} satisfying the constraints")
    return 0


def _out_options(p) -> None:
    o = p.add_argument_group("output")
    o.add_argument("-o", "--output", required=True, metavar="F.png|.svg|.pdf",
                   help="the figure file; the format follows the suffix")
    o.add_argument("--overwrite", action="store_true", help="replace an existing output file")


# the design options of clearance/mesh (from options.add_design_options): dest → (option,
# default). Their parser default is SUPPRESS, so that _design sees which were given.
def _mc(args) -> int:
    from ..plots import load_mc, mc_figure
    if not os.path.exists(args.file):
        raise UsageError(args.file, "no such file")
    path = _output(args)
    fig, _ = mc_figure(load_mc(args.file, args.design))
    _save(fig, path, args.overwrite)
    return 0


def _design_curve(args) -> int:
    """``swg plot design``: solve the trace (explorer.commands.design) and draw it, over a study's map
    with --results."""
    from .. import plots
    from .design import compute, inputs_echo, setup
    out = _output(args)
    if args.results is not None and not os.path.exists(args.results):
        raise UsageError("--results", f"{args.results}: no such file")
    traced = [opt for dest, opt in (("x_flex", "--x-flex"), ("x_circ", "--x-circ"))
              if getattr(args, dest) is not None and ":" in getattr(args, dest)]
    if not traced:
        raise UsageError("--x-flex", "swg plot design draws a trace: give --x-flex (or --x-circ) as START:STOP:NUM")
    if args.solve == "w0":
        raise UsageError("--solve", "swg plot design draws ξ_G(ξ_R); w0 cannot be the unknown here")
    s = setup(args)
    data = None
    if args.results is not None:                 # a study of another gear is refused before any solving
        data = plots.load_study(args.results)
        plots._study_matches(data["attrs"], inputs_echo(s), data.get("path", args.results))
    _, result = compute(args, s)
    fig, info = plots.design_figure(result, data)
    _save(fig, out, args.overwrite)
    if result["least_backlash"] is not None:
        s = result["solutions"][result["least_backlash"]]
        print(f"  least backlash: ξ_R = {s['x_flex']:.6g}, ξ_G = {s['x_circ']:.6g}, backlash {s['backlash_um']:.3f} µm")
    if info["w0_used"] is not None:
        print(f"  map: the study's w0 slice {info['w0_used']:.6g} mm")
    return 0


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("plot", help="figures: feasibility map, clearance curves, mesh, Pareto front, "
                              "Monte Carlo", description="Figures of a study file, of one design or of a "
                              "swg mc file (PNG, SVG or PDF). KIND is one of: feasibility, clearance, mesh, "
                              "pareto, mc, design.")
    sub = p.add_subparsers(dest="plot_command", required=True, metavar="KIND")

    f = sub.add_parser("feasibility", help="min gap over the profile shifts at one w0",
                       description="Filled contours of the min gap [µm] over ξ_R × ξ_G for the w0 slice "
                       "nearest --w0, the no-interference boundary bold, the interfering region hatched.")
    f.add_argument("file", metavar="FILE.h5", help="a study file (swg run)")
    f.add_argument("--w0", type=float, required=True, help="wave generator deformation [mm]; the nearest "
                   "slice is drawn")
    f.add_argument("--margin", type=float, default=0.0, help="also draw this gap contour dashed [µm] (0)")
    f.add_argument("--mark", metavar="XR,XG", help="mark a chosen design")
    f.add_argument("--grid", action="store_true", help="small multiples over every w0 slice")
    _out_options(f)
    f.set_defaults(handler=_wrap(_feasibility))

    c = sub.add_parser("clearance", help="h_RG, h_GR and gap of one design over ψ",
                       description="h_RG, h_GR and gap [µm] against ψ over one engagement of one design. "
                       + SINGLE_DESIGN_RULE)
    _single_design_options(c)
    e = c.add_argument_group("evaluation")
    e.add_argument("--psi-samples", type=int, default=DEFAULT_PSI_SAMPLES,
                   help=f"ψ samples over one engagement ({DEFAULT_PSI_SAMPLES})")
    e.add_argument("--engaged-threshold", type=float, default=5.0, metavar="UM",
                   help="shade the engagement zone where gap is below this [µm] (5)")
    _out_options(c)
    c.set_defaults(handler=_wrap(_clearance))

    m = sub.add_parser("mesh", help="flexspline tooth 0 in the circular spline at a few cycle positions",
                       description="Flexspline tooth 0 inside the circular spline around space 0 at a few "
                       "cycle positions ψ: the circular spline body filled, the flexspline body at the closest "
                       "approach filled down to its root circle with the rim's neutral curve dashed, the other "
                       "positions as outlines, interference (the bodies overlapping) shaded red, the closest "
                       "approach marked with its value (and magnified in an inset), the view zoomed to the "
                       "teeth shown. Default positions: ψ = 0, half way to the closest approach ψ*, ψ*, and "
                       "half way from ψ* to the end of the cycle. " + SINGLE_DESIGN_RULE)
    _single_design_options(m)
    m.add_argument("--positions", metavar="DEG,DEG,...", default=None,
                   help="the cycle positions ψ [deg] to draw, within one engagement cycle (the closest "
                   "approach is always drawn too)")
    m.add_argument("--steps", type=int, default=None, help="instead of --positions: this many positions "
                   "evenly over one engagement cycle, −period/2 … +period/2")
    _out_options(m)
    m.set_defaults(handler=_wrap(_mesh))

    q = sub.add_parser("pareto", help="the Pareto front over the cloud of designs of a study file",
                       description="Non-dominated designs over two or three objectives (--max/--min in "
                       "order: the first two are the axes, a third colours the front), after --where. It needs at least "
                       "2 computed designs satisfying --where, and refuses an objective that is constant over "
                       "them.")
    q.add_argument("file", metavar="FILE.h5")
    add_objective_options(q)
    q.add_argument("--where", default=None, help='constraints, e.g. "min_gap_um > 0"')
    _out_options(q)
    q.set_defaults(handler=_wrap(_pareto))

    k = sub.add_parser("mc", help="a tolerance Monte Carlo: min gap histogram and sensitivity bars",
                       description="The histogram of min gap of a swg mc file with the zero line and "
                       "P(interference) with its interval, and the Sobol' indices of each tolerance.")
    k.add_argument("file", metavar="MC.h5", help="a file written by swg mc")
    k.add_argument("--design", type=int, default=0, help="which design of the file (0)")
    _out_options(k)
    k.set_defaults(handler=_wrap(_mc))

    from .design import add_design_arguments
    g = sub.add_parser("design", help="the traced design curve ξ_G(ξ_R) of swg design, over a study's map",
                       description="Solve the trace of swg design (the same options; --x-flex or --x-circ as "
                       "START:STOP:NUM) and draw ξ_G(ξ_R) at the target, the feasible point of least backlash "
                       "starred; with --results, over the min-gap map of that study at its w0 slice nearest "
                       "the design's w0 (the study must be of the same gear and model).")
    add_design_arguments(g)
    g.add_argument("--results", metavar="RESULTS.h5", help="a study file (swg run) whose feasibility map is drawn under the curve")
    _out_options(g)
    g.set_defaults(handler=_wrap(_design_curve))
