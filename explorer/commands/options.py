"""Command-line options that several subcommands share: the design of one gear (``swg check``,
``swg plot clearance|mesh``), the Dask cluster (``swg run``, ``swg mc``) and the objectives of a Pareto
front (``swg pareto``, ``swg plot pareto``, ``swg mc --pareto``)."""
from __future__ import annotations

import argparse
import math

from kernels import model as M

from ..errors import UsageError


def number(text: str) -> float:
    """A float option's value: any number, refused by argparse (naming the option) if not finite."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number (got {text!r})") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"must be a finite number (got {text!r})")
    return x


def add_design_options(p: argparse.ArgumentParser) -> None:
    """The gear and wave generator options of one design (read back by :func:`design_from_args`)."""
    g = p.add_argument_group("gears")
    g.add_argument("--z-flex", type=int, required=True, help="flexspline teeth Z_R (≥ 20)")
    g.add_argument("--z-circ", type=int, help="circular spline teeth Z_G (= Z_R + waves; default)")
    g.add_argument("--module", type=number, required=True, help="module m [mm]")
    g.add_argument("--pressure-angle", type=number, default=20.0, help="pressure angle α0 [deg] (20)")
    g.add_argument("--x-flex", type=number, default=0.0, help="flexspline profile shift ξ_R (0)")
    g.add_argument("--x-circ", type=number, default=0.0,
                   help="circular spline profile shift ξ_G (0); positive moves its profile away from its centre")
    g.add_argument("--ha-flex", type=number, default=1.0, help="flexspline addendum coefficient (1.0)")
    g.add_argument("--ha-circ", type=number, default=1.0, help="circular spline addendum coefficient (1.0)")
    g.add_argument("--c-flex", type=number, default=0.25, help="flexspline tip-clearance coefficient (0.25)")
    g.add_argument("--c-circ", type=number, default=0.25, help="circular spline tip-clearance coefficient (0.25)")
    w = p.add_argument_group("wave generator")
    w.add_argument("--waves", type=int, default=2, help="number of waves n_w (2)")
    w.add_argument("--w0", type=number, help="radial deformation w0 [mm]: the radial displacement of the "
                   "neutral curve at the major axis, for every cam (default m·n_w/2)")
    w.add_argument("--harmonic", action="append", metavar="N:A[:B]",
                   help="an extra term a_N cos N· + b_N sin N· [mm] of the wave generator's shape, in both "
                   "models (first-order: of w(ψ); exact: of the cam's polar radius, its length restored); "
                   "repeatable")
    w.add_argument("--neutral-radius", type=number, help="neutral radius r_m of the rim [mm] (default r_R)")
    w.add_argument("--kinematics", choices=M.KINEMATICS, default=M.KINEMATICS[0],
                   help="exact: the rim inextensible, teeth placed by arc length along the neutral curve "
                   "(MODEL.md §2.1; default); first-order: Ivanov's linearisation (§2.2), for the literature "
                   "and earlier results")
    w.add_argument("--cam", choices=M.CAMS, default=M.CAMS[0],
                   help="the neutral curve under exact kinematics: cosine (ρ = r_m + c + a cos n_wφ; default) "
                   "or ellipse (two waves: an elliptical cam, the neutral curve offset from it by --cam-offset)")
    w.add_argument("--cam-offset", type=number, metavar="MM",
                   help="ellipse only: the neutral curve's offset from the elliptical cam [mm], the bearing race "
                   "plus half the flexspline wall (default 0: the neutral curve itself an ellipse)")


def parse_harmonic(text: str):
    """``N:A:B`` (order, cosine and sine amplitudes in mm) → (N, A, B)."""
    parts = text.split(":")
    if len(parts) not in (2, 3):
        raise UsageError("--harmonic", f"must be N:A[:B] (order, cosine and sine amplitude in mm), got {text!r}")
    try:
        n = int(parts[0])
        a = float(parts[1])
        b = float(parts[2]) if len(parts) == 3 else 0.0
    except ValueError:
        raise UsageError("--harmonic", f"must be N:A[:B] with a whole order and numbers, got {text!r}") from None
    return n, a, b


def design_from_args(a) -> M.Design:
    """The design described by the ``swg check`` options (degrees → radians; w0 defaults to m·n_w/2;
    --cam-offset, given with a cam other than the ellipse, is refused even as 0)."""
    M.whole_number("waves", a.waves, 1, M.MAX_ORDER)     # before m·n_w/2 (a huge int overflows)
    if a.cam_offset is not None and a.cam != "ellipse":
        raise UsageError("--cam-offset", f"applies to the ellipse cam only (the {a.cam} cam is the neutral "
                         "curve itself): drop it, or give --cam ellipse")
    w0 = a.w0 if a.w0 is not None else a.module * a.waves / 2
    return M.Design(
        z_flex=a.z_flex, z_circ=a.z_circ if a.z_circ is not None else a.z_flex + a.waves,
        module=a.module, pressure_angle=math.radians(a.pressure_angle),
        x_flex=a.x_flex, x_circ=a.x_circ, ha_flex=a.ha_flex, ha_circ=a.ha_circ,
        c_flex=a.c_flex, c_circ=a.c_circ, waves=a.waves, w0=w0,
        harmonics=tuple(parse_harmonic(h) for h in (a.harmonic or ())),
        neutral_radius=a.neutral_radius, kinematics=a.kinematics, cam=a.cam,
        cam_offset=0.0 if a.cam_offset is None else a.cam_offset)


def add_cluster_options(p: argparse.ArgumentParser, tasks: str) -> None:
    """--scheduler / --local-cluster (explorer.cluster) for a command whose ``tasks`` run on Dask."""
    d = p.add_argument_group(f"on a Dask cluster ({tasks} as tasks; this process is the only writer)")
    dx = d.add_mutually_exclusive_group()
    dx.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on the Dask scheduler at this address")
    dx.add_argument("--local-cluster", metavar="N", type=int,
                    help="start a Dask cluster of N worker processes (one thread each) on this machine")


def add_objective_options(p) -> None:
    """--max NAME / --min NAME (repeatable, in order) into ``args.objectives`` as (name, maximise)."""
    p.add_argument("--max", dest="objectives", action="append", metavar="NAME", type=lambda s: (s, True),
                   help="an objective to maximise; repeatable, in order")
    p.add_argument("--min", dest="objectives", action="append", metavar="NAME", type=lambda s: (s, False),
                   help="an objective to minimise; repeatable, in order")


def add_strength_options(p: argparse.ArgumentParser, constraints: bool = True) -> None:
    """The rim's inputs of the tooth-strength metrics (kernels.strength) and, with ``constraints``,
    the limits that make a design infeasible (explorer.constraints); read back by
    :func:`strength_from_args`."""
    s = p.add_argument_group("strength")
    s.add_argument("--rim-thickness", type=number, metavar="MM",
                   help="flexspline rim (wall) thickness under the teeth [mm]: reports the rim's bending strain")
    s.add_argument("--youngs-modulus", type=number, metavar="GPA",
                   help="flexspline Young's modulus [GPa] (steel ≈ 206): reports the rim's bending stress too")
    if constraints:
        s.add_argument("--min-tip-land", type=number, metavar="M",
                       help="least tip land of either tooth, in units of the module (e.g. 0.2)")
        s.add_argument("--min-root-thickness", type=number, metavar="M",
                       help="least chordal root thickness of the flexspline tooth, in units of the module")
        s.add_argument("--max-rim-strain", type=number, metavar="EPS",
                       help="largest rim bending strain (e.g. 0.002; needs --rim-thickness)")
        s.add_argument("--max-rim-stress", type=number, metavar="MPA",
                       help="largest rim bending stress [MPa] (needs --rim-thickness and --youngs-modulus)")


CONSTRAINT_OPTIONS = {"min_tip_land_m": "--min-tip-land", "min_root_thickness_m": "--min-root-thickness",
                      "max_rim_strain": "--max-rim-strain", "max_rim_stress_mpa": "--max-rim-stress"}


def strength_from_args(a):
    """(rim_thickness_mm or None, youngs_modulus_gpa or None, explorer.constraints.Constraints) from
    the options of :func:`add_strength_options`; bad values are a UsageError naming the option."""
    from ..constraints import Constraints, check_rim_inputs
    t, e = getattr(a, "rim_thickness", None), getattr(a, "youngs_modulus", None)
    check_rim_inputs(t, e, ("--rim-thickness", "--youngs-modulus"), UsageError)
    c = Constraints(**{f: getattr(a, opt[2:].replace("-", "_"), None) for f, opt in CONSTRAINT_OPTIONS.items()})
    c.validate(CONSTRAINT_OPTIONS, t, e)
    return t, e, c
