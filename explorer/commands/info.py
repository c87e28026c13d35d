"""``swg info``: what a study store holds (axes, metric ranges, the tooth-strength inputs and
constraints, feasible count, completion, provenance) or what a swg mc file holds (per design its nominal values and P(interference)). The files
are read through explorer.store and explorer.mcstore."""
from __future__ import annotations

import os

import numpy as np

from .. import mcstore as MS
from .. import store as S
from ..errors import UsageError
from ..schema import UNRECORDED_MODEL
from .common import unsigned_zero

AXIS_NAMES = ("x_flex", "x_circ", "w0", "threshold", "psi")


def add_parser(subparsers) -> None:
    """``swg info OUT.h5``."""
    i = subparsers.add_parser("info", help="what a study's HDF5 file holds", description="Axes, metric ranges, "
                              "feasible count, completion and provenance of a study's HDF5 file.")
    i.add_argument("file", metavar="OUT.h5")
    i.set_defaults(handler=_info)


def _info(args) -> int:
    """Print :func:`describe` of the file; a file that is no store of swg: one line naming it."""
    if not os.path.exists(args.file):
        raise UsageError(args.file, "no such file")
    try:
        text = describe(args.file)
    except (OSError, KeyError) as e:
        raise UsageError(args.file, S.why_unreadable(e)) from None
    print(text)                       # outside the try: a closed pipe is not a bad file
    return 0


def _s(v):
    return v.decode() if isinstance(v, bytes) else v


def describe_mc(path: str) -> str:
    """A ``swg mc`` file: per design its nominal values, samples and P(interference) with its interval."""
    try:
        a, designs = MS.read_summary(path)
    except MS.McFileError as e:
        raise UsageError(e.param, e.rule) from None
    lines = [f"{path}: tolerance Monte Carlo ({a['n_designs']} design{'s' if a['n_designs'] > 1 else ''}, "
             f"seed {a['seed']}, {a['confidence'] * 100:g} % Wilson intervals)"]
    lines += [line.replace("    ", "  ", 1) for line in model_lines(a)]
    for k, g in enumerate(designs):
        lines.append(f"  design_{k}: x_flex {g['x_flex']:.4g}, x_circ {g['x_circ']:.4g}, w0 {g['w0_mm']:.4g} mm; "
                     f"nominal min gap {g['nominal_min_gap']:.3f} µm; {g['samples']} samples: "
                     f"P(interference) {g['p_interference']:.4f} [{g['p_interference_low']:.4f}, "
                     f"{g['p_interference_high']:.4f}]")
    lines.append("\n  provenance")
    for key in ("backend", "precision", "model_version", "explorer_version", "created", "elapsed_s",
                "study_file", "study_sha256"):
        if key in a:
            v = a[key]
            lines.append(f"    {key:<17} {v:.3f}" if isinstance(v, float) else f"    {key:<17} {v}")
    return "\n".join(lines)


def _unit(f, name: str) -> str:
    """A dataset's units attribute as stored (um, degree, mm), but CF's "1" (dimensionless; kept so
    in the file) shown as "–"."""
    u = _s(f.units(name))
    return "–" if u == "1" else u


def _num(v, spec: str = "g") -> str:
    """A number formatted by ``spec`` without the sign of a zero; anything else as repr."""
    try:
        return unsigned_zero(format(float(v), spec))
    except (TypeError, ValueError):
        return repr(v)


def _attr(a: dict, key: str, spec: str = "g", unit: str = "") -> str:
    if key not in a:
        return "(not recorded)"
    v = a[key]
    try:
        return _num(float(v), spec) + (f" {unit}" if unit else "")
    except (TypeError, ValueError):
        return f"{v!r} (malformed)"


def model_lines(a: dict) -> list[str]:
    """The kinematics model of a file's attributes (MODEL.md §2): kinematics, cam, cam offset; a file
    written before swg recorded the model shows the model it was computed with (first-order, cosine),
    saying so, and a malformed attribute is shown as such."""
    if not S.model_recorded(a):
        kin, cam, _ = UNRECORDED_MODEL
        note = " (not recorded: a file written before swg recorded the model)"
        return [f"    {'kinematics':<26} {kin}{note}", f"    {'cam':<26} {cam}{note}"]
    text = lambda key: (repr(a[key]) + " (malformed)" if not isinstance(a.get(key), str) else a[key]) \
        if key in a else "(not recorded)"
    lines = [f"    {'kinematics':<26} {text('kinematics')}", f"    {'cam':<26} {text('cam')}"]
    if a.get("cam") == "ellipse" or _attr(a, "cam_offset_mm") not in ("0", "(not recorded)"):
        lines.append(f"    {'cam offset':<26} {_attr(a, 'cam_offset_mm', unit='mm')}")
    return lines


def gear_lines(a: dict) -> list[str]:
    """The gear, wave generator and evaluation settings of a study store's attributes."""
    def pair(k1, k2, unit=""):
        return f"{_attr(a, k1)} / {_attr(a, k2)}" + (f" {unit}" if unit else "")
    lines = ["\n  gear (flexspline R / circular spline G)",
             f"    {'teeth Z_R / Z_G':<26} {pair('gear_z_flex', 'gear_z_circ')}",
             f"    {'module m':<26} {_attr(a, 'gear_module_mm', unit='mm')}",
             f"    {'pressure angle α0':<26} {_attr(a, 'gear_pressure_angle_deg', unit='deg')}",
             f"    {'addendum h_a* R / G':<26} {pair('gear_ha_flex', 'gear_ha_circ')}",
             f"    {'tip clearance c* R / G':<26} {pair('gear_c_flex', 'gear_c_circ')}",
             "\n  wave generator",
             f"    {'waves n_w':<26} {_attr(a, 'gear_waves')}"]
    try:
        h = np.asarray(a.get("harmonics_mm", np.zeros((0, 3))), dtype=float).reshape(-1, 3)
        harm = "; ".join(f"n = {int(n)}: a {_num(x)} mm, b {_num(y)} mm" for n, x, y in h) or "none"
    except (TypeError, ValueError):
        harm = f"{a.get('harmonics_mm')!r} (malformed)"
    lines.append(f"    {'extra harmonics':<26} {harm}")
    if "neutral_radius_mm" in a:
        nr = _attr(a, "neutral_radius_mm", unit="mm")
    else:
        try:
            nr = f"r_R = {_num(float(a['gear_module_mm']) * float(a['gear_z_flex']) / 2)} mm (default)"
        except (KeyError, TypeError, ValueError):
            nr = "r_R (default)"
    lines.append(f"    {'neutral radius r_m':<26} {nr}")
    lines += model_lines(a)
    th = a.get("engaged_thresholds_um")
    try:
        ths = ", ".join(_num(t) for t in np.atleast_1d(np.asarray(th, dtype=float))) + " µm"
    except (TypeError, ValueError):
        ths = f"{th!r} (malformed)"
    lines += ["\n  evaluation",
              f"    {'ψ samples':<26} {_attr(a, 'psi_samples')}",
              f"    {'engaged thresholds':<26} {ths}",
              f"    {'margins h_RG / h_GR / gap':<26} {_attr(a, 'margin_h_rg_um')} / {_attr(a, 'margin_h_gr_um')} "
              f"/ {_attr(a, 'margin_gap_um')} µm"]
    return lines


def strength_lines(a: dict, names) -> list[str]:
    """The tooth-strength inputs and constraints of a study store's attributes (issue 18); nothing for
    a file written before swg computed the strength metrics (no such datasets nor attributes)."""
    keys = list(S.STRENGTH_ATTRS.values()) + list(S.CONSTRAINT_ATTRS.values())
    if "tip_land_flex" not in names and not any(k in a for k in keys):
        return []
    rim, e = S.STRENGTH_ATTRS["rim_thickness_mm"], S.STRENGTH_ATTRS["youngs_modulus_gpa"]
    lines = ["\n  strength",
             f"    {'rim thickness':<26} " + (_attr(a, rim, unit="mm") if rim in a else "none (no rim strain)"),
             f"    {'Young modulus':<26} " + (_attr(a, e, unit="GPa") if e in a else "none (no rim stress)"),
             f"    {'engaged_near_min':<26} " + ("computed" if S.NEAR_MIN in names else "not computed")]
    labels = {"min_tip_land_m": ("min tip land (× m)", ""), "min_root_thickness_m": ("min root thickness (× m)", ""),
              "max_rim_strain": ("max rim strain", ""), "max_rim_stress_mpa": ("max rim stress", "MPa")}
    given = [(f, k) for f, k in S.CONSTRAINT_ATTRS.items() if k in a]
    if not given:
        lines.append(f"    {'constraints':<26} none (feasible: clearances only)")
    else:
        lines.append(f"    {'constraints':<26} (feasible = clearances and constraints_met)")
        for f, k in given:
            label, unit = labels[f]
            lines.append(f"      {label:<24} {_attr(a, k, unit=unit)}")
    return lines


def describe(path: str) -> str:
    """The text of ``swg info`` for a study store or a swg mc file. OSError/KeyError for a file that
    is neither."""
    with S.Reader(path) as f:
        a = {k: _s(v) for k, v in f.attrs.items()}
        if a.get("kind") == MS.KIND:
            f.close()
            return describe_mc(path)
        missing = [n for n in ("x_flex", "x_circ", "w0", "feasible", "done") if n not in f]
        if missing:
            raise KeyError(f"no {', '.join(missing)} dataset")
        lines = [f"{path}"]
        lines += gear_lines(a)
        present = {n for n in S.ALL_DATASETS if n in f}
        lines += strength_lines(a, present)
        lines.append("\n  axes")
        for name in AXIS_NAMES:
            if name in f:
                v = f.read(name)
                lines.append(f"    {name:<10} {v.size:>6}   {_num(v.min(), '.6g')} .. {_num(v.max(), '.6g')}  "
                             f"{_unit(f, name)}".rstrip())
        lines.append("\n  metrics (over the computed designs)")
        names = [n for n in tuple(S.METRICS) + tuple(S.STRENGTH) if n in f]
        th = f.read("threshold") if "threshold" in f else np.array([])
        per_names = [f"{p}[{_num(t)}]" for p in ("engaged_teeth", S.NEAR_MIN) if p in f for t in th]
        w = max([18] + [len(n) for n in names + per_names])     # 18: the width before the strength metrics
        for name in names:
            v = f.read(name)
            if np.all(np.isnan(v)):
                lines.append(f"    {name:<{w}} (not computed)")
            else:
                spec = "12.6f" if name == "rim_strain" else "12.4f"     # a strain is ~1e-3
                lines.append(f"    {name:<{w}} {_num(np.nanmin(v), spec)} .. {_num(np.nanmax(v), spec)}  "
                             f"{_unit(f, name)}".rstrip())
        for per in ("engaged_teeth", S.NEAR_MIN):
            if per not in f or "threshold" not in f:
                continue
            et, th = f.read(per), f.read("threshold")
            for k, t in enumerate(th):
                v = et[..., k]
                label = f"{per}[{_num(t)}]"
                if np.all(np.isnan(v)):
                    lines.append(f"    {label:<{w}} (not computed)")
                else:
                    lines.append(f"    {label:<{w}} {_num(np.nanmin(v), '12.4f')} .. "
                                 f"{_num(np.nanmax(v), '12.4f')}  {_unit(f, per)}".rstrip())
        fe = f.read("feasible")
        done = f.read("done")
        computed = int(np.sum(fe >= 0))
        lines.append(f"\n  feasible designs: {int(np.sum(fe == 1))} of {computed} computed "
                     f"({fe.size} in the grid)")
        if S.CONSTRAINTS_MET in f:
            cm = f.read(S.CONSTRAINTS_MET)
            lines.append(f"  constraints met: {int(np.sum(cm == 1))} of {int(np.sum(cm >= 0))} computed "
                         "(feasible needs them too)")
        try:
            complete = int(a.get("complete", 0)) == 1
            note = "" if complete else " (incomplete)"
        except (TypeError, ValueError):
            note = f" (attribute complete = {a.get('complete')!r} is malformed)"
        lines.append(f"  completion: {int(done.sum())} / {done.size} chunks done{note}")
        lines.append("\n  provenance")
        for key in ("backend", "device", "precision", "model_version", "explorer_version", "created",
                    "finished", "compute_s", "cluster_scheduler", "cluster_workers", "cluster_chunks",
                    "study_file", "study_sha256"):
            if key in a:
                v = a[key]
                lines.append(f"    {key:<17} {v:.3f}" if isinstance(v, float) else f"    {key:<17} {v}")
    return "\n".join(lines)
