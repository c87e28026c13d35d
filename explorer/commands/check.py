"""``swg check``: every metric of one design, as a table, as JSON, and optionally the curves as CSV.

User units: lengths in mm for geometry, clearances in µm, angles in degrees.
"""
from __future__ import annotations

import csv
import json
import math
import os

import numpy as np

from kernels import model as M
from kernels import reference as R
from kernels import strength as S
from kernels.backends import PRECISIONS, BackendError, get_backend

from ..errors import UsageError
from ..schema import DEFAULT_PSI_SAMPLES, check_psi_samples
from ..verdicts import model_words, num, strength_verdict_line, verdict_line
from .options import add_design_options, add_strength_options, design_from_args, number, strength_from_args

UM = 1000.0  # µm per mm


def add_parser(subparsers) -> None:
    """``swg check``: the design options, the evaluation and the output."""
    c = subparsers.add_parser("check", help="every clearance metric of one design",
                              description="Clearance of one design over one wave-generator cycle.")
    add_design_options(c)
    e = c.add_argument_group("evaluation")
    e.add_argument("--psi-samples", type=int, default=DEFAULT_PSI_SAMPLES,
                   help=f"ψ samples over one engagement ({DEFAULT_PSI_SAMPLES})")
    e.add_argument("--engaged-threshold", type=number, action="append", metavar="UM",
                   help="gap below which a tooth counts as engaged [µm] (5); repeatable")
    e.add_argument("--margin", type=number, default=0.0,
                   help="margin [µm] (≥ 0, default 0): a design whose minima are all ≥ 0 but one is below "
                   "the margin is reported as clear but within the margin, not feasible")
    e.add_argument("--backend", default="numpy",
                   help="numpy (the float64 reference; default), warp[:cuda:N|:cpu], opencl[:P:D] or auto")
    e.add_argument("--precision", default="float64", choices=PRECISIONS,
                   help="kernel precision (float64)")
    add_strength_options(c)
    o = c.add_argument_group("output")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    o.add_argument("--curve", metavar="FILE.csv", help="also write ψ, h_RG, h_GR, gap over the cycle")
    o.add_argument("--overwrite", action="store_true", help="replace an existing --curve file")
    c.set_defaults(handler=_check)


def _check(args) -> int:
    """Validate, evaluate on the chosen backend, print the table or JSON, write the curve if asked."""
    design = design_from_args(args)
    opts = options_from_args(args)
    rim, youngs, limits = strength_from_args(args)
    M.validate(design)                      # bad input is refused before any backend starts
    try:
        backend = get_backend(args.backend, args.precision)
    except BackendError as e:
        raise UsageError("--backend", str(e)) from None
    result = run_check(design, opts, backend, rim, youngs, limits)
    if args.curve is not None:
        write_curve(args.curve, design, opts, args.overwrite)
        result["curve_file"] = args.curve
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(format_table(result))
        if args.curve is not None:
            print(f"\n  curve written to {args.curve}")
    return 0


def options_from_args(a) -> R.Options:
    """The evaluation options of ``swg check`` (µm → mm); refuses a sweep that would not fit in
    memory (kernels.model.check_resources) before any work."""
    check_psi_samples(a.psi_samples, "--psi-samples", UsageError)
    M.check_resources(a.psi_samples)
    th = a.engaged_threshold or [5.0]
    for t in th:
        if not (t > 0 and math.isfinite(t)):
            raise UsageError("--engaged-threshold", f"must be > 0 µm (got {t:g})")
    if not math.isfinite(a.margin):
        raise UsageError("--margin", "must be a finite number of µm")
    if a.margin < 0:
        raise UsageError("--margin", f"must be ≥ 0 µm (got {a.margin:g}); a margin cannot allow interference")
    m = a.margin / UM
    return R.Options(psi_samples=a.psi_samples, engaged_thresholds=tuple(t / UM for t in th),
                     margin_h_rg=m, margin_h_gr=m, margin_gap=m)


class NonFiniteResult(RuntimeError):
    """A metric came out NaN or infinite for a design the input rules accepted: an internal error
    (a rule is missing), never printed as a number."""


def echo(x: float) -> float:
    """An input echoed back in the JSON (a margin, a threshold): rounded to 12 significant digits, so
    that 0.9 µm read as 0.0009 mm comes back as 0.9, not 0.8999999999999999. Computed values keep
    full precision."""
    return float(f"{x:.12g}")


def verdict(mins_um: dict, feasible: bool) -> str:
    """``interferes`` (some minimum < 0), ``clear`` (the backend's ``feasible``: every minimum above its
    margin, strictly, as in every kernel) or ``within_margin`` (no interference, but some minimum not
    above its margin); mins keyed h_rg, h_gr, gap [µm]."""
    if any(v < 0 for v in mins_um.values()):
        return "interferes"
    return "clear" if feasible else "within_margin"


def _finite_or_fail(obj, path=""):
    """Raise NonFiniteResult naming the first metric of ``obj`` (nested dicts/lists) that is NaN or ±inf."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            _finite_or_fail(v, f"{path}.{k}" if path else k)
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            _finite_or_fail(v, f"{path}[{i}]")
    elif isinstance(obj, float) and not math.isfinite(obj):
        raise NonFiniteResult(f"the model computed {path} = {obj} for a design its input rules accept; "
                              "please report this design")


def run_check(design: M.Design, opts: R.Options, backend=None, rim_thickness=None, youngs_modulus_gpa=None,
              constraints=None) -> dict:
    """Validate, evaluate on ``backend`` (default: the NumPy reference) and return the JSON-ready
    result (µm, degrees, mm for radii and tooth thicknesses, ``_m`` in units of the module).

    The tooth-strength and contact metrics come from :func:`kernels.strength.metrics`:
    ``rim_thickness`` [mm] adds the rim's bending strain (null without), ``youngs_modulus_gpa`` [GPa]
    its stress [MPa] (null without); ``constraints`` (:class:`explorer.constraints.Constraints`, or
    None for none) are checked against them: ``constraints`` echoes the limits given with ``met`` and
    the ``violations``, ``strength_ok`` is ``met``. The clearance ``verdict`` does not depend on them."""
    from ..constraints import Constraints
    warnings = M.validate(design)
    constraints = Constraints() if constraints is None else constraints
    constraints.validate(None, rim_thickness, youngs_modulus_gpa)
    if backend is None:
        from kernels.backends import get_backend
        backend = get_backend("numpy")
    raw = backend.evaluate(design, opts)
    res = {k: np.asarray(v)[0] for k, v in raw.items()}
    st = S.metrics(design, raw, backend, opts.engaged_thresholds, opts.psi_samples, rim_thickness,
                   youngs_modulus_gpa)
    met, why = constraints.check(design.module, st)
    one = lambda k: float(st[k][0]) if k in st else None
    m = float(design.module)
    near = [float(x) for x in st["engaged_near_min"][0]]
    psi_deg = lambda k: math.degrees(float(st[k][0])) if k in st else None
    limits = {f: echo(float(getattr(constraints, f))) for f in ("min_tip_land_m", "min_root_thickness_m",
                                                                 "max_rim_strain", "max_rim_stress_mpa")
              if getattr(constraints, f) is not None}
    g = M.geometry(design)
    deg = math.degrees
    mins = {k: float(res[f"min_{k}"] * UM) for k in ("h_rg", "h_gr", "gap")}
    margins = {"h_rg": opts.margin_h_rg * UM, "h_gr": opts.margin_h_gr * UM, "gap": opts.margin_gap * UM}
    v = verdict(mins, bool(res["feasible"]))
    out = {
        "min_h_rg_um": float(res["min_h_rg"] * UM), "psi_h_rg_deg": deg(res["psi_h_rg"]),
        "min_h_gr_um": float(res["min_h_gr"] * UM), "psi_h_gr_deg": deg(res["psi_h_gr"]),
        "min_gap_um": float(res["min_gap"] * UM), "psi_gap_deg": deg(res["psi_gap"]),
        "backlash_um": float(res["backlash"] * UM),
        # MODEL.md §3: backlash / r_bR radians of flexspline (output) rotation, in arcmin
        "backlash_arcmin": one("backlash_arcmin"),
        "engaged_teeth": float(res["engaged_teeth"][0]),
        "engaged": [{"threshold_um": echo(t * UM), "teeth": float(n)}
                    for t, n in zip(opts.engaged_thresholds, res["engaged_teeth"])],
        # teeth with gap < max(min gap, 0) + threshold: the contact that does not vanish with the margin
        "engaged_near_min": near[0],
        "engaged_near_min_list": [{"threshold_um": echo(t * UM), "teeth": n}
                                  for t, n in zip(opts.engaged_thresholds, near)],
        "tip_land_flex_mm": one("tip_land_flex"), "tip_land_circ_mm": one("tip_land_circ"),
        "tip_land_flex_m": one("tip_land_flex") / m, "tip_land_circ_m": one("tip_land_circ") / m,
        "root_thickness_flex_mm": one("root_thickness_flex"),
        "root_thickness_flex_m": one("root_thickness_flex") / m,
        "root_form_radius_flex_mm": one("root_form_radius_flex"),
        "rim_thickness_mm": None if rim_thickness is None else echo(float(rim_thickness)),
        "youngs_modulus_gpa": None if youngs_modulus_gpa is None else echo(float(youngs_modulus_gpa)),
        "rim_strain": one("rim_strain"),
        "rim_strain_max": one("rim_strain_max"), "psi_rim_strain_max_deg": psi_deg("psi_rim_strain_max"),
        "rim_strain_min": one("rim_strain_min"), "psi_rim_strain_min_deg": psi_deg("psi_rim_strain_min"),
        "rim_stress_mpa": one("rim_stress"),
        "constraints": {**limits, "met": bool(met[0]), "violations": list(why[0])},
        "strength_ok": bool(met[0]),
        "radial_major_tip_um": float(res["radial_major_tip"] * UM),
        "radial_major_root_um": float(res["radial_major_root"] * UM),
        "radial_minor_tip_um": float(res["radial_minor_tip"] * UM),
        "verdict": v,
        "feasible": bool(res["feasible"]),
        "margin_um": echo(margins["gap"]),
        "margins_um": {k: echo(x) for k, x in margins.items()},
        "warnings": warnings,
        "radii_mm": {
            "flex_reference": float(g.r_r), "flex_base": float(g.r_br), "flex_tip": float(g.r_ar),
            "flex_root": float(g.r_fr), "circ_reference": float(g.r_g), "circ_base": float(g.r_bg),
            "circ_tip": float(g.r_ag), "circ_root": float(g.r_fg),
            "neutral": float(M.neutral_radius(design)),
        },
        "psi_range_deg": [-deg(M.cycle_period(design)) / 2, deg(M.cycle_period(design)) / 2],
        "psi_samples": opts.psi_samples,
        "kinematics": design.kinematics, "cam": design.cam, "cam_offset_mm": echo(float(design.cam_offset)),
        "backend": backend.name, "device": backend.device, "precision": backend.precision,
        "model_version": M.MODEL_VERSION,
    }
    _finite_or_fail(out)             # a NaN is an internal error naming the metric, never a number
    return _unsigned_zeros(out)


def _unsigned_zeros(obj):
    """``obj`` (nested dicts/lists) with every -0.0 made 0.0: JSON shows no "-0.0" backlash."""
    if isinstance(obj, dict):
        return {k: _unsigned_zeros(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_unsigned_zeros(v) for v in obj]
    return 0.0 if isinstance(obj, float) and obj == 0.0 else obj


def write_curve(path: str, design: M.Design, opts: R.Options, overwrite: bool) -> None:
    """ψ [deg], h_RG, h_GR, gap [µm] over the sweep of one cycle, as CSV."""
    if not path.strip():
        raise UsageError("--curve", "must name a file (got an empty name)")
    if os.path.exists(path) and not overwrite:
        raise UsageError("--curve", f"{path} exists; pass --overwrite to replace it")
    psi = R.sweep_grid(M.cycle_period(design), opts.psi_samples)
    c = R.curves(design, psi)
    try:
        fh = open(path, "w", newline="")
    except OSError as e:
        raise UsageError("--curve", f"cannot write {path}: {e.strerror}") from None
    with fh:
        w = csv.writer(fh)
        w.writerow(["psi_deg", "h_rg_um", "h_gr_um", "gap_um"])
        for i, p in enumerate(psi):
            w.writerow([f"{math.degrees(p):.6f}"] + [f"{c[k][0, i] * UM:.6f}" for k in R.METRICS])


def strength_lines(r: dict) -> list:
    """The table's tooth strength and contact block: tip lands and root thickness (mm and units of m),
    the rim's bending strain (peak, outer-fibre extremes and their ψ) and stress when their inputs
    were given, and the teeth within each threshold of the closest approach; none for a result
    without them (a dict made before issue 18)."""
    if "tip_land_flex_mm" not in r:
        return []
    mm = lambda k: num(r[k], 4, 9) + " mm"
    lines = [
        "  tooth strength and contact",
        f"  {'tip land, flexspline':<40} {mm('tip_land_flex_mm')}  {num(r['tip_land_flex_m'], 3, 7)} m",
        f"  {'tip land, circular spline':<40} {mm('tip_land_circ_mm')}  {num(r['tip_land_circ_m'], 3, 7)} m",
        f"  {'root thickness, flexspline (chordal)':<40} {mm('root_thickness_flex_mm')}  "
        f"{num(r['root_thickness_flex_m'], 3, 7)} m   at r = {r['root_form_radius_flex_mm']:.4f} mm",
    ]
    if r["rim_strain"] is not None:
        lines += [
            f"  {'rim bending strain (t = ' + format(r['rim_thickness_mm'], 'g') + ' mm), peak':<40} "
            f"{num(r['rim_strain'], 6, 12)}",
            f"  {'  outer fibre, largest':<40} {num(r['rim_strain_max'], 6, 12)}  {num(r['psi_rim_strain_max_deg'], 3, 9)}°",
            f"  {'  outer fibre, smallest':<40} {num(r['rim_strain_min'], 6, 12)}  {num(r['psi_rim_strain_min_deg'], 3, 9)}°",
        ]
    if r["rim_stress_mpa"] is not None:
        lines.append(f"  {'rim bending stress (E = ' + format(r['youngs_modulus_gpa'], 'g') + ' GPa), peak':<40} "
                     f"{num(r['rim_stress_mpa'], 2, 9)} MPa")
    for e in r["engaged_near_min_list"]:
        lines.append(f"  {'teeth within ' + format(e['threshold_um'], 'g') + ' µm of the closest approach':<40} "
                     f"{num(e['teeth'], 2, 12)}")
    return lines


def format_table(r: dict) -> str:
    """The readable report of ``swg check``."""
    rad = r["radii_mm"]
    um = lambda k: num(r[k], 3, 9) + " µm"
    deg = lambda k: num(r[k], 3, 9) + "°"
    lines = [
        "Clearance over one engagement (ψ from {:.1f}° to {:.1f}°, {} samples, refined to 1e-6 rad)".format(
            *r["psi_range_deg"], r["psi_samples"]),
        "",
        f"  {'metric':<40} {'value':>12}  {'at ψ':>10}",
        f"  {'min h_RG  flexspline tip → circ. spline':<40} {um('min_h_rg_um')}  {deg('psi_h_rg_deg')}",
        f"  {'min h_GR  circ. spline tip → flexspline':<40} {um('min_h_gr_um')}  {deg('psi_h_gr_deg')}",
        f"  {'min gap   whole outlines':<40} {um('min_gap_um')}  {deg('psi_gap_deg')}",
        f"  {'backlash at ψ = 0 (left + right flank)':<40} {um('backlash_um')}",
        f"  {'  as output rotation':<40} {num(r['backlash_arcmin'], 3, 9)} arcmin",
    ]
    for e in r["engaged"]:
        lines.append(f"  {'engaged teeth (gap < ' + format(e['threshold_um'], 'g') + ' µm)':<40} "
                     f"{num(e['teeth'], 2, 12)}")
    lines += [
        f"  {'radial clearance, major axis, tip':<40} {um('radial_major_tip_um')}",
        f"  {'radial clearance, major axis, root':<40} {um('radial_major_root_um')}",
        f"  {'radial clearance, minor axis, tip':<40} {um('radial_minor_tip_um')}",
        "",
        *strength_lines(r), *([""] if "tip_land_flex_mm" in r else []),
        "  verdict: " + verdict_line(r),
        *([strength_verdict_line(r)] if len(r.get("constraints", {})) > 2 else []),   # some limit given
        "",
        "  radii [mm]      reference      base       tip      root",
        f"  flexspline   {rad['flex_reference']:>12.4f}{rad['flex_base']:>10.4f}{rad['flex_tip']:>10.4f}{rad['flex_root']:>10.4f}",
        f"  circ. spline {rad['circ_reference']:>12.4f}{rad['circ_base']:>10.4f}{rad['circ_tip']:>10.4f}{rad['circ_root']:>10.4f}",
        f"  neutral radius r_m = {rad['neutral']:.4f} mm",
        f"  kinematics: {model_words(r)}",
        f"  computed by {r['backend']} ({r['device']}, {r['precision']})",
    ]
    for w in r["warnings"]:
        lines.append(f"  warning: {w}")
    return "\n".join(lines)
