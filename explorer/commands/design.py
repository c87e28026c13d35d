"""``swg design``: solve the continuous model for a profile shift (or w0) at a target min gap or
backlash, or trace the boundary curve ξ_G(ξ_R) at that target (explorer.design does the solving).

User units: clearances and backlash in µm, w0 in mm, angles in degrees; tooth thicknesses in mm and in
units of the module. Exit 0 with one line when no solution lies in the range; 2 for bad input.
"""
from __future__ import annotations

import argparse
import csv
import json
import math

import numpy as np

from kernels import model as M
from kernels.backends import PRECISIONS, BackendError, get_backend

from .. import design as D
from ..errors import UsageError
from ..schema import DEFAULT_PSI_SAMPLES
from ..verdicts import num
from .check import echo, options_from_args
from .common import check_new_file, write_new_file
from .options import add_design_options, add_strength_options, design_from_args, number, strength_from_args

UM = 1000.0
SHIFT_OPTION = {"x_flex": "--x-flex", "x_circ": "--x-circ"}
MAX_TRACE_POINTS = 2001


def add_design_arguments(p) -> None:
    """Every ``swg check`` design option (with --x-flex/--x-circ taking X or START:STOP:NUM), the
    strength options, the target, what to solve, and the evaluation options: shared by ``swg design``
    and ``swg plot design``."""
    add_design_options(p)
    for a in p._actions:
        if a.dest in SHIFT_OPTION:
            a.type, a.default, a.metavar = str, None, "X|START:STOP:NUM"
            a.help = ({"x_flex": "flexspline profile shift ξ_R", "x_circ": "circular spline profile shift ξ_G"}
                      [a.dest] + ": a number (given; the other shift is solved) or START:STOP:NUM (a trace "
                      "over that many values, the other shift solved at each)")
    add_strength_options(p)
    t = p.add_argument_group("target and unknown")
    tx = t.add_mutually_exclusive_group(required=True)
    tx.add_argument("--target-gap", type=number, metavar="UM", help="the min gap to reach [µm]")
    tx.add_argument("--target-backlash", type=number, metavar="UM", help="the backlash to reach [µm]")
    t.add_argument("--solve", choices=("x_circ", "x_flex", "w0"),
                   help="the unknown (default: the shift not given); w0 needs both shifts")
    t.add_argument("--range", metavar="LO:HI", help="search range of the unknown (default: the solved "
                   "shift within [other shift − 1, other shift + 2]; w0 within "
                   "[0.5, 1.5] × m·n_w/2, below 0.1 r_R)")
    t.add_argument("--scan-points", type=int, default=D.DEFAULT_SCAN_POINTS,
                   help=f"designs of the first scan of the range ({D.DEFAULT_SCAN_POINTS}; at least 5)")
    e = p.add_argument_group("evaluation")
    e.add_argument("--psi-samples", type=int, default=DEFAULT_PSI_SAMPLES,
                   help=f"ψ samples over one engagement ({DEFAULT_PSI_SAMPLES})")
    e.add_argument("--engaged-threshold", type=number, action="append", metavar="UM",
                   help="gap below which a tooth counts as engaged [µm] (5); repeatable")
    e.add_argument("--margin", type=number, default=0.0,
                   help="margin [µm] (≥ 0, default 0): a solution with a minimum not above it is not feasible")
    e.add_argument("--backend", default="numpy",
                   help="numpy (the float64 reference; default), warp[:cuda:N|:cpu], opencl[:P:D] or auto")
    e.add_argument("--precision", default="float64", choices=PRECISIONS, help="kernel precision (float64)")


def add_parser(subparsers) -> None:
    c = subparsers.add_parser(
        "design", help="solve a profile shift or w0 for a target min gap or backlash; trace ξ_G(ξ_R)",
        description="Solve the continuous model (not a grid): the ξ_G (given --x-flex), ξ_R (given "
        "--x-circ) or w0 (--solve w0, both shifts given) at which min gap (or backlash) equals the target, "
        "to 0.0005 µm, every root in the range; or, with --x-flex START:STOP:NUM, trace the boundary curve "
        "with backlash, engaged teeth and tooth thicknesses along it, and name the feasible point of "
        "least backlash. Constraints make solutions infeasible, never move them.")
    add_design_arguments(c)
    o = c.add_argument_group("output")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    o.add_argument("--csv", metavar="FILE.csv", help="also write the solutions as CSV")
    o.add_argument("--overwrite", action="store_true", help="replace an existing --csv file")
    c.set_defaults(handler=_design)


def parse_values(text: str, option: str):
    """``X`` → (X, None); ``START:STOP:NUM`` → (None, NUM values from START to STOP)."""
    parts = text.split(":")
    try:
        if len(parts) == 1:
            x = float(parts[0])
            if not math.isfinite(x):
                raise ValueError
            return x, None
        if len(parts) == 3:
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
            if not (math.isfinite(a) and math.isfinite(b)):
                raise ValueError
        else:
            raise ValueError
    except ValueError:
        raise UsageError(option, f"must be a number X or a trace START:STOP:NUM (numbers and a whole "
                         f"count), got {text!r}") from None
    if n < 2 or n > MAX_TRACE_POINTS:
        raise UsageError(option, f"a trace needs NUM from 2 to {MAX_TRACE_POINTS} (got {n})")
    if not a < b:
        raise UsageError(option, f"a trace needs START < STOP (got {a:g}:{b:g})")
    return None, np.linspace(a, b, n)


def parse_range(text: str):
    parts = text.split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        lo, hi = float(parts[0]), float(parts[1])
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError
    except ValueError:
        raise UsageError("--range", f"must be LO:HI (two finite numbers), got {text!r}") from None
    if not lo < hi:
        raise UsageError("--range", f"needs LO < HI (got {lo:g}:{hi:g})")
    return lo, hi


def setup(args) -> dict:
    """Everything a solve needs from the options, each refused (one line naming the option) before any
    work: base design, unknown, given field and values, range, target, options, backend, strength."""
    given = {}
    for dest, opt in SHIFT_OPTION.items():
        text = getattr(args, dest)
        if text is not None:
            given[dest] = (opt,) + parse_values(text, opt)
    traces = [d for d, (_, x, vals) in given.items() if vals is not None]
    if len(traces) > 1:
        raise UsageError("--x-circ", "only one shift may be traced (START:STOP:NUM); give the other as a number")
    variable = args.solve
    if variable is None:
        if len(given) != 1:
            raise UsageError("--x-flex" if not given else "--solve",
                             "give one of --x-flex (ξ_G is solved) or --x-circ (ξ_R is solved)"
                             if not given else "both shifts given: pass --solve w0, or drop one shift to solve it")
        variable = "x_circ" if "x_flex" in given else "x_flex"
    if variable == "w0":
        for dest, opt in SHIFT_OPTION.items():
            if dest not in given:
                raise UsageError(opt, "--solve w0 needs both shifts (--x-flex and --x-circ)")
        if args.w0 is not None:
            raise UsageError("--w0", "is the unknown of --solve w0; drop it (use --range for its search range)")
    else:
        if variable in given:
            raise UsageError(SHIFT_OPTION[variable], f"is the unknown of --solve {variable}; drop it")
        other = "x_flex" if variable == "x_circ" else "x_circ"
        if other not in given:
            raise UsageError(SHIFT_OPTION[other], "needs a value: the other shift is solved from it")
    if args.scan_points < 5 or args.scan_points > 10_000:
        raise UsageError("--scan-points", f"must be from 5 to 10000 (got {args.scan_points})")
    ns = argparse.Namespace(**vars(args))
    for dest in SHIFT_OPTION:
        g = given.get(dest)
        setattr(ns, dest, 0.0 if g is None else (g[1] if g[1] is not None else float(g[2][0])))
    base = design_from_args(ns)
    opts = options_from_args(args)
    rim, e_mod, constraints = strength_from_args(args)
    value_range = parse_range(args.range) if args.range is not None else None
    if args.target_gap is not None:
        metric, target = "min_gap", args.target_gap
    else:
        metric, target = "backlash", args.target_backlash
    given_field = traces[0] if traces else None
    given_values = given[given_field][2] if given_field else None
    # the design apart from the unknown (and the traced values) must be one the model accepts
    probe = base.with_(**{variable: _probe_value(base, variable, value_range)})
    try:
        M.validate(probe)
    except M.InputError as e:
        if e.param != variable and e.param != given_field:
            raise
    try:
        backend = get_backend(args.backend, args.precision)
    except BackendError as e:
        raise UsageError("--backend", str(e)) from None
    return dict(base=base, variable=variable, metric=metric, target_um=float(target), opts=opts,
                backend=backend, given=given_field, given_values=given_values, value_range=value_range,
                scan_points=args.scan_points, rim_thickness=rim, youngs_modulus_gpa=e_mod,
                constraints=constraints)


def _probe_value(base, variable, value_range):
    lo, hi = value_range if value_range is not None else D.default_range(base, variable)
    return 0.5 * (lo + hi)


def compute(args, s: dict | None = None) -> tuple[dict, dict]:
    """(setup, result) for the options (or the ``setup`` already made of them): the JSON-ready result
    of explorer.design.run_design with the inputs echoed."""
    s = setup(args) if s is None else s
    try:
        r = D.run_design(s["base"], s["variable"], s["metric"], s["target_um"], s["backend"], s["opts"],
                         s["given"], s["given_values"], s["value_range"], s["scan_points"],
                         s["rim_thickness"], s["youngs_modulus_gpa"], s["constraints"])
    except D.DesignInputError as e:
        raise UsageError({"range": "--range"}.get(e.param, e.param), e.rule) from None
    r = {"inputs": inputs_echo(s), **r}
    if not r["solutions"]:
        r["message"] = format_table(r).splitlines()[0]
    return s, r


def inputs_echo(s) -> dict:
    d, o, be = s["base"], s["opts"], s["backend"]
    c = s["constraints"]
    return {
        "solve": s["variable"], "metric": s["metric"], "target_um": echo(s["target_um"]),
        "given": s["given"], "given_values": None if s["given_values"] is None else [echo(v) for v in s["given_values"]],
        "range": None if s["value_range"] is None else [echo(v) for v in s["value_range"]],
        "z_flex": int(d.z_flex), "z_circ": int(d.z_circ), "module_mm": echo(float(d.module)),
        "pressure_angle_deg": echo(math.degrees(float(d.pressure_angle))),
        "x_flex": None if s["variable"] == "x_flex" or s["given"] == "x_flex" else echo(float(d.x_flex)),
        "x_circ": None if s["variable"] == "x_circ" or s["given"] == "x_circ" else echo(float(d.x_circ)),
        "w0_mm": None if s["variable"] == "w0" else echo(float(d.w0)),
        "ha_flex": echo(float(d.ha_flex)), "ha_circ": echo(float(d.ha_circ)),
        "c_flex": echo(float(d.c_flex)), "c_circ": echo(float(d.c_circ)), "waves": int(d.waves),
        "harmonics": [[int(n), echo(float(a)), echo(float(b))] for n, a, b in d.harmonics],
        "neutral_radius_mm": None if d.neutral_radius is None else echo(float(d.neutral_radius)),
        "kinematics": d.kinematics, "cam": d.cam, "cam_offset_mm": echo(float(d.cam_offset)),
        "psi_samples": o.psi_samples, "engaged_thresholds_um": [echo(t * UM) for t in o.engaged_thresholds],
        "margin_um": echo(o.margin_gap * UM), "scan_points": s["scan_points"],
        "tolerance_um": echo(D.F_TOL * UM),
        "rim_thickness_mm": s["rim_thickness"], "youngs_modulus_gpa": s["youngs_modulus_gpa"],
        "constraints": {"min_tip_land_m": c.min_tip_land_m, "min_root_thickness_m": c.min_root_thickness_m,
                        "max_rim_strain": c.max_rim_strain, "max_rim_stress_mpa": c.max_rim_stress_mpa},
        "backend": be.name, "device": be.device, "precision": be.precision, "model_version": M.MODEL_VERSION,
    }


def _design(args) -> int:
    if args.csv is not None:
        check_new_file(args.csv, "--csv", args.overwrite)        # before any work
    s, r = compute(args)
    if args.csv is not None:
        write_csv(args.csv, r, args.overwrite)
    if args.json:
        print(json.dumps(r, indent=2))
    else:
        print(format_table(r))
        if args.csv is not None:
            print(f"\n  solutions written to {args.csv}")
    return 0


CSV_KEYS = ("point", "given", "branch", "x_flex", "x_circ", "w0_mm", "min_gap_um", "psi_gap_deg",
            "min_h_rg_um", "min_h_gr_um", "backlash_um", "backlash_arcmin", "tip_land_flex_mm",
            "tip_land_circ_mm", "tip_land_flex_m", "tip_land_circ_m", "root_thickness_flex_mm",
            "root_thickness_flex_m", "rim_strain", "rim_stress_mpa", "residual_um", "touching", "feasible")


def write_csv(path: str, r: dict, overwrite: bool) -> None:
    th = r["inputs"]["engaged_thresholds_um"]
    head = list(CSV_KEYS) + [f"engaged_teeth_{t:g}um" for t in th] + [f"engaged_near_min_{t:g}um" for t in th] \
        + ["least_backlash", "violations"]

    def write(fh):
        w = csv.writer(fh)
        w.writerow(head)
        for i, s in enumerate(r["solutions"]):
            row = ["" if s[k] is None else (repr(s[k]) if isinstance(s[k], float) else s[k]) for k in CSV_KEYS]
            row += [repr(v) for v in s["engaged_teeth"]] + [repr(v) for v in s["engaged_near_min"]]
            row += [i == r["least_backlash"], "; ".join(s["violations"])]
            w.writerow(row)
    write_new_file(path, "--csv", overwrite, write)


def format_table(r: dict) -> str:
    """The readable answer of ``swg design``: one line per solution, the least-backlash one marked, or
    the one line saying why there is none."""
    inp = r["inputs"]
    var, metric = inp["solve"], inp["metric"]
    sols = r["solutions"]
    lines = []
    if not sols:
        pts = r["points"]
        if len(pts) == 1:
            lines.append(D.no_solution_line(r, var, metric, inp["target_um"]))
        else:
            lines.append(f"no {D.SYMBOL[var]} gives {D.METRIC_WORDS[metric]} {inp['target_um']:g} µm at any of "
                         f"the {len(pts)} traced values: e.g. " + D.no_solution_line(r, var, metric, inp["target_um"]))
        lines += [f"  note: {n}" for n in r["notes"]]
        return "\n".join(lines)
    th = inp["engaged_thresholds_um"]
    trace = inp["given"] is not None
    what = f"{D.METRIC_WORDS[metric]} = {inp['target_um']:g} µm"
    gear = (f"Z_R/Z_G = {inp['z_flex']}/{inp['z_circ']}, m = {inp['module_mm']:g} mm, α0 = "
            f"{inp['pressure_angle_deg']:g}°, {inp['kinematics']} kinematics, {inp['cam']} cam")
    lines.append(f"{D.SYMBOL[var]} at {what} ({gear}); {len(sols)} solution{'s' if len(sols) != 1 else ''}, "
                 f"solved to {inp['tolerance_um']:g} µm")
    lines.append("")
    head = (f"  {'':1}{'br':>3} {'ξ_R':>9} {'ξ_G':>9} {'w0 mm':>8} {'gap µm':>9} {'ψ_gap°':>8} {'backlash µm':>12}"
            f" {'arcmin':>7} {'eng.' + format(th[0], 'g'):>7} {'near':>6} {'land_R m':>8} {'land_G m':>8}"
            f" {'root_R m':>8} {'rim ε':>8}  feasible")
    lines.append(head)
    for i, s in enumerate(sols):
        mark = "*" if i == r["least_backlash"] else " "
        rim = "—" if s["rim_strain"] is None else f"{s['rim_strain']:.5f}"
        feas = "yes" if s["feasible"] else "no: " + "; ".join(s["violations"])
        lines.append(
            f"  {mark}{s['branch'] if trace or len(sols) > 1 else '':>3} {num(s['x_flex'], 5, 9)} {num(s['x_circ'], 5, 9)}"
            f" {num(s['w0_mm'], 5, 8)} {num(s['min_gap_um'], 3, 9)} {num(s['psi_gap_deg'], 2, 8)}"
            f" {num(s['backlash_um'], 3, 12)} {num(s['backlash_arcmin'], 3, 7)} {num(s['engaged_teeth'][0], 2, 7)}"
            f" {num(s['engaged_near_min'][0], 2, 6)} {num(s['tip_land_flex_m'], 3, 8)} {num(s['tip_land_circ_m'], 3, 8)}"
            f" {num(s['root_thickness_flex_m'], 3, 8)} {rim:>8}  {feas}")
    lines.append("")
    if r["least_backlash"] is not None:
        s = sols[r["least_backlash"]]
        lines.append(f"  * least backlash of the feasible solutions: ξ_R = {s['x_flex']:.6g}, ξ_G = {s['x_circ']:.6g}, "
                     f"w0 = {s['w0_mm']:.6g} mm: backlash {s['backlash_um']:.3f} µm ({s['backlash_arcmin']:.3f} arcmin)")
    else:
        lines.append("  no solution is feasible (see the reasons)")
    if trace:
        empty = [p for p in r["points"] if p["roots"] == 0]
        if empty:
            lines.append(f"  {len(empty)} of the {len(r['points'])} traced values have no solution in range")
    lines.append(f"  engaged teeth at gap < {th[0]:g} µm; 'near': within {th[0]:g} µm above the min gap; "
                 "tip lands and root thickness in units of m")
    ev = r["evaluations"]
    lines.append(f"  {ev['designs']} designs evaluated in {ev['backend_calls']} backend calls on "
                 f"{inp['backend']} ({inp['device']}, {inp['precision']}), {inp['psi_samples']} ψ samples")
    lines += [f"  note: {n}" for n in r["notes"]]
    return "\n".join(lines)
