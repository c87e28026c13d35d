"""One design named on the command line: by the ``swg check`` options, or as the grid design of a
study's results file nearest to a point (``FILE.h5 --at XR,XG,W0``, with the file's gear and
kinematics model). Shared by ``swg plot clearance|mesh``, ``swg export`` and ``swg report``."""
from __future__ import annotations

import argparse
import math

from ..errors import UsageError
from .options import add_design_options, design_from_args


def parse_point(text: str, option: str, n: int):
    """``n`` finite numbers separated by commas (XR,XG or XR,XG,W0), or a UsageError naming ``option``."""
    parts = text.split(",")
    what = "XR,XG" if n == 2 else "XR,XG,W0"
    if len(parts) != n:
        raise UsageError(option, f"must be {what} ({n} numbers separated by commas), got {text!r}")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        raise UsageError(option, f"must be {what} (numbers), got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise UsageError(option, f"must be finite numbers, got {text!r}")
    return vals


_DESIGN_DEFAULTS: dict = {}

SINGLE_DESIGN_RULE = ("The design is either FILE --at XR,XG,W0 (the study file's grid design nearest to "
                      "the point, with the file's gear and kinematics model) or the gear and wave generator "
                      "options of swg check, not both: a gear or model option given with FILE is refused (the "
                      "file's results hold for the file's gear and model only).")


def add_single_design_options(p) -> None:
    """FILE.h5 [--at XR,XG,W0] or the swg check design options (read back by :func:`single_design`)."""
    p.add_argument("file", nargs="?", metavar="FILE.h5", help="a study file (with --at); else the "
                   "swg check design options")
    p.add_argument("--at", metavar="XR,XG,W0", help="the grid design of FILE nearest to ξ_R, ξ_G, w0 [mm]")
    before = set(map(id, p._actions))
    add_design_options(p)
    for a in p._actions:
        if id(a) in before:
            continue
        _DESIGN_DEFAULTS[a.dest] = (a.option_strings[0], a.default)
        a.default = argparse.SUPPRESS
        a.required = False          # --z-flex/--module: required only without a study FILE (_design)


def single_design(args, cmd: str):
    """The design of ``clearance``/``mesh``: FILE --at XR,XG,W0 (the nearest grid design, with the
    file's gear and kinematics model) or the ``swg check`` options; a gear or model option given with
    FILE is refused."""
    from .. import plots
    given = [opt for dest, (opt, _) in _DESIGN_DEFAULTS.items() if hasattr(args, dest)]
    if args.file is not None:
        if given:
            raise UsageError(given[0], f"cannot be combined with a study FILE: swg {cmd} FILE --at "
                             "takes the gear and the design from the file (drop FILE --at to give the "
                             "design by the gear options)")
        if args.at is None:
            raise UsageError("--at", f"with a study file, swg {cmd} needs --at XR,XG,W0")
        xr, xg, w0 = parse_point(args.at, "--at", 3)
        data = plots.load_study(args.file)
        i = plots.nearest_index(data["x_flex"], xr, "--at")
        j = plots.nearest_index(data["x_circ"], xg, "--at")
        k = plots.nearest_index(data["w0"], w0, "--at")
        d = plots.design_from_file(data, i, j, k)
        return d, " (nearest grid design of the study file)"
    if args.at is not None:
        raise UsageError("--at", "needs a study FILE")
    for dest, (opt, default) in _DESIGN_DEFAULTS.items():
        if not hasattr(args, dest):
            setattr(args, dest, default)
    for opt, v in (("--z-flex", args.z_flex), ("--module", args.module)):
        if v is None:
            raise UsageError(opt, "is required without a study FILE")
    return design_from_args(args), ""
