"""``swg export``: the tooth geometry of one design to CAD, as DXF or CSV (explorer.export,
kernels.profile): the flexspline and the circular spline as closed outlines of every tooth (exact
involute points to the chord tolerance, tip lands and root arcs as arcs), and with ``--deformed PSI_DEG``
the flexspline placed by the kinematics at that cycle position with its neutral curve.

The format comes from -o's suffix (.dxf, .csv); an existing file is only replaced with --overwrite.
User units: --tolerance in µm, --deformed in degrees; the files are in mm. Bad input is one line naming
the option, exit 2.
"""
from __future__ import annotations

import math
import os
import sys

from kernels import model as M
from kernels import profile as P

from ..errors import UsageError
from .common import check_new_file, plural, write_new_file
from .options import number
from .single import SINGLE_DESIGN_RULE, add_single_design_options, single_design

FORMATS = (".dxf", ".csv")
DEFAULT_TOLERANCE_UM = 0.1
MIN_TOLERANCE_UM = 0.001
MAX_TOLERANCE_UM = 1000.0
MAX_POINTS = 20_000_000       # vertices of both outlines: beyond this the file would run to gigabytes


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "export", help="the tooth geometry of one design to DXF or CSV (CAD, wire EDM)",
        description="The flexspline and the circular spline of one design as closed outlines of every "
        "tooth, in each gear's own frame (centre at the origin, tooth 0 / space 0 on +y; mm): exact "
        "involute points to the chord tolerance, tip lands and root arcs as arcs (DXF: one closed "
        "LWPOLYLINE per gear with bulges, layers FLEXSPLINE and CIRCULAR_SPLINE; CSV: outline,x_mm,y_mm "
        "with arcs sampled to the tolerance). --deformed PSI_DEG adds the flexspline placed by the "
        "kinematics with tooth 0 at that cycle position and the neutral curve, in the circular spline "
        "frame (layers FLEXSPLINE_DEFORMED, NEUTRAL_CURVE). Root fillets are not modelled. "
        + SINGLE_DESIGN_RULE)
    add_single_design_options(p)
    o = p.add_argument_group("output")
    o.add_argument("-o", "--output", required=True, metavar="FILE.dxf|FILE.csv",
                   help="the file to write; its suffix picks the format")
    o.add_argument("--tolerance", type=number, default=DEFAULT_TOLERANCE_UM, metavar="UM",
                   help=f"chord deviation of the involute points and sampled arcs from the true curves [µm] "
                   f"({DEFAULT_TOLERANCE_UM:g}; from {MIN_TOLERANCE_UM:g} to {MAX_TOLERANCE_UM:g})")
    o.add_argument("--deformed", type=number, metavar="PSI_DEG",
                   help="also write the flexspline placed by the kinematics with tooth 0 at this cycle "
                   "position ψ [deg] (0: tooth 0 centred in space 0) and the deformed neutral curve")
    o.add_argument("--overwrite", action="store_true", help="replace an existing -o file")
    p.set_defaults(handler=_export)


def _output(args) -> str:
    path = args.output
    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise UsageError("-o", f"the file name must end in {' or '.join(FORMATS)} (got {path!r})")
    inputs = (args.file,) if getattr(args, "file", None) else ()
    return check_new_file(path, "-o", args.overwrite, inputs)


def _tolerance_mm(um: float) -> float:
    if not MIN_TOLERANCE_UM <= um <= MAX_TOLERANCE_UM:
        raise UsageError("--tolerance", f"must lie between {MIN_TOLERANCE_UM:g} and {MAX_TOLERANCE_UM:g} µm "
                         f"(got {um:g})")
    return um / 1000.0


def _psi_rad(deg):
    if deg is None:
        return None
    if abs(deg) > 360.0:
        raise UsageError("--deformed", f"must lie within ±360 degrees (got {deg:g})")
    return math.radians(deg)


def _export(args) -> int:
    from .. import export as E
    from ..plots import PlotInputError
    out = _output(args)
    tol = _tolerance_mm(args.tolerance)
    psi = _psi_rad(args.deformed)
    try:
        design, extra = single_design(args, "export")
    except PlotInputError as e:
        raise UsageError(e.param, e.rule) from None
    for w in M.validate(design):            # InputError: one line naming the option (explorer.cli)
        print(f"swg: warning: {w}", file=sys.stderr)
    n = P.point_count(design, tol)
    if n > MAX_POINTS:
        raise UsageError("--tolerance", f"{args.tolerance:g} µm gives about {n} vertices for this gear "
                         f"(more than {MAX_POINTS}); raise it")
    dxf = os.path.splitext(out)[1].lower() == ".dxf"
    counts = {}

    def write(fh):
        counts.update((E.write_dxf if dxf else E.write_csv)(fh, design, tol, psi))

    write_new_file(out, "-o", args.overwrite, write)
    z_r, z_g = int(design.z_flex), int(design.z_circ)
    if dxf:
        parts = [f"FLEXSPLINE {z_r} teeth ({counts['FLEXSPLINE'][1]} vertices)",
                 f"CIRCULAR_SPLINE {z_g} spaces ({counts['CIRCULAR_SPLINE'][1]} vertices)"]
        if psi is not None:
            parts.append(f"FLEXSPLINE_DEFORMED {plural(counts['FLEXSPLINE_DEFORMED'][0], 'polyline')} "
                         f"({counts['FLEXSPLINE_DEFORMED'][1]} vertices)")
            parts.append(f"NEUTRAL_CURVE ({counts['NEUTRAL_CURVE'][1]} vertices)")
        entities = sum(c[0] for c in counts.values())
        what = f"{plural(entities, 'LWPOLYLINE')}: " + ", ".join(parts)
    else:
        parts = [f"flexspline {z_r} teeth", f"circular_spline {z_g} spaces"]
        if psi is not None:
            parts += ["flexspline_deformed", "neutral_curve"]
        what = f"{sum(counts.values())} points: " + ", ".join(
            f"{p} ({counts[p.split()[0]]})" for p in parts)
    at = f" at ψ = {args.deformed:g}°" if psi is not None else ""
    print(f"wrote {out}{extra}: {what}{at}; tolerance {args.tolerance:g} µm")
    return 0
