"""``swg check``: every metric of one design, as a table, as JSON, and optionally the curves as CSV.

User units: lengths in mm for geometry, clearances in µm, angles in degrees.
"""
from __future__ import annotations

import csv
import math
import os

import numpy as np

from kernels import model as M
from kernels import reference as R

UM = 1000.0  # µm per mm


class UsageError(ValueError):
    """A bad command-line value: ``param`` is the option's name as typed (``--psi-samples``)."""

    def __init__(self, param: str, rule: str):
        super().__init__(f"{param}: {rule}")
        self.param = param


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
    """The design described by the ``swg check`` options (degrees → radians; w0 defaults to m·n_w/2)."""
    w0 = a.w0 if a.w0 is not None else a.module * a.waves / 2
    return M.Design(
        z_flex=a.z_flex, z_circ=a.z_circ if a.z_circ is not None else a.z_flex + a.waves,
        module=a.module, pressure_angle=math.radians(a.pressure_angle),
        x_flex=a.x_flex, x_circ=a.x_circ, ha_flex=a.ha_flex, ha_circ=a.ha_circ,
        c_flex=a.c_flex, c_circ=a.c_circ, waves=a.waves, w0=w0,
        harmonics=tuple(parse_harmonic(h) for h in (a.harmonic or ())),
        neutral_radius=a.neutral_radius)


def options_from_args(a) -> R.Options:
    if a.psi_samples < 16:
        raise UsageError("--psi-samples", f"must be at least 16 (got {a.psi_samples})")
    th = a.engaged_threshold or [5.0]
    for t in th:
        if not (t > 0 and math.isfinite(t)):
            raise UsageError("--engaged-threshold", f"must be > 0 µm (got {t:g})")
    if not math.isfinite(a.margin):
        raise UsageError("--margin", "must be a finite number of µm")
    m = a.margin / UM
    return R.Options(psi_samples=a.psi_samples, engaged_thresholds=tuple(t / UM for t in th),
                     margin_h_rg=m, margin_h_gr=m, margin_gap=m)


def run_check(design: M.Design, opts: R.Options, backend=None) -> dict:
    """Validate, evaluate on ``backend`` (default: the NumPy reference) and return the JSON-ready
    result (µm, degrees, mm for radii)."""
    warnings = M.validate(design)
    if backend is None:
        from kernels.backends import get_backend
        backend = get_backend("numpy")
    res = {k: np.asarray(v)[0] for k, v in backend.evaluate(design, opts).items()}
    g = M.geometry(design)
    deg = math.degrees
    out = {
        "min_h_rg_um": float(res["min_h_rg"] * UM), "psi_h_rg_deg": deg(res["psi_h_rg"]),
        "min_h_gr_um": float(res["min_h_gr"] * UM), "psi_h_gr_deg": deg(res["psi_h_gr"]),
        "min_gap_um": float(res["min_gap"] * UM), "psi_gap_deg": deg(res["psi_gap"]),
        "backlash_um": float(res["backlash"] * UM),
        "engaged_teeth": float(res["engaged_teeth"][0]),
        "engaged": [{"threshold_um": t * UM, "teeth": float(v)}
                    for t, v in zip(opts.engaged_thresholds, res["engaged_teeth"])],
        "radial_major_tip_um": float(res["radial_major_tip"] * UM),
        "radial_major_root_um": float(res["radial_major_root"] * UM),
        "radial_minor_tip_um": float(res["radial_minor_tip"] * UM),
        "feasible": bool(res["feasible"]),
        "margin_um": opts.margin_gap * UM,
        "warnings": warnings,
        "radii_mm": {
            "flex_reference": float(g.r_r), "flex_base": float(g.r_br), "flex_tip": float(g.r_ar),
            "flex_root": float(g.r_fr), "circ_reference": float(g.r_g), "circ_base": float(g.r_bg),
            "circ_tip": float(g.r_ag), "circ_root": float(g.r_fg),
            "neutral": float(M.neutral_radius(design)),
        },
        "psi_range_deg": [-deg(M.cycle_period(design)) / 2, deg(M.cycle_period(design)) / 2],
        "psi_samples": opts.psi_samples,
        "backend": backend.name, "device": backend.device, "precision": backend.precision,
        "model_version": M.MODEL_VERSION,
    }
    return out


def write_curve(path: str, design: M.Design, opts: R.Options, overwrite: bool) -> None:
    """ψ [deg], h_RG, h_GR, gap [µm] over the sweep of one cycle, as CSV."""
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


def format_table(r: dict) -> str:
    """The readable report of ``swg check``."""
    rad = r["radii_mm"]
    lines = [
        "Clearance over one engagement (ψ from {:.1f}° to {:.1f}°, {} samples, refined to 1e-6 rad)".format(
            *r["psi_range_deg"], r["psi_samples"]),
        "",
        f"  {'metric':<40} {'value':>12}  {'at ψ':>10}",
        f"  {'min h_RG  flexspline tip → circ. spline':<40} {r['min_h_rg_um']:>9.3f} µm  {r['psi_h_rg_deg']:>9.3f}°",
        f"  {'min h_GR  circ. spline tip → flexspline':<40} {r['min_h_gr_um']:>9.3f} µm  {r['psi_h_gr_deg']:>9.3f}°",
        f"  {'min gap   whole outlines':<40} {r['min_gap_um']:>9.3f} µm  {r['psi_gap_deg']:>9.3f}°",
        f"  {'backlash at ψ = 0 (left + right flank)':<40} {r['backlash_um']:>9.3f} µm",
    ]
    for e in r["engaged"]:
        lines.append(f"  {'engaged teeth (gap < ' + format(e['threshold_um'], 'g') + ' µm)':<40} {e['teeth']:>12.2f}")
    lines += [
        f"  {'radial clearance, major axis, tip':<40} {r['radial_major_tip_um']:>9.3f} µm",
        f"  {'radial clearance, major axis, root':<40} {r['radial_major_root_um']:>9.3f} µm",
        f"  {'radial clearance, minor axis, tip':<40} {r['radial_minor_tip_um']:>9.3f} µm",
        "",
        "  verdict: " + ("FEASIBLE (no interference" + (f", margin {r['margin_um']:g} µm" if r['margin_um'] else "") + ")"
                         if r["feasible"] else "INTERFERES" + (f" (or within the {r['margin_um']:g} µm margin)" if r['margin_um'] else "")),
        "",
        "  radii [mm]      reference      base       tip      root",
        f"  flexspline   {rad['flex_reference']:>12.4f}{rad['flex_base']:>10.4f}{rad['flex_tip']:>10.4f}{rad['flex_root']:>10.4f}",
        f"  circ. spline {rad['circ_reference']:>12.4f}{rad['circ_base']:>10.4f}{rad['circ_tip']:>10.4f}{rad['circ_root']:>10.4f}",
        f"  neutral radius r_m = {rad['neutral']:.4f} mm",
        f"  computed by {r['backend']} ({r['device']}, {r['precision']})",
    ]
    for w in r["warnings"]:
        lines.append(f"  warning: {w}")
    return "\n".join(lines)
