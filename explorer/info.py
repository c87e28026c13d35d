"""``swg info``: what a study store holds: axes, metric ranges, feasible count, completion, provenance."""
from __future__ import annotations

import numpy as np

from . import store as S

AXIS_NAMES = ("x_flex", "x_circ", "w0", "threshold", "psi")


def _s(v):
    return v.decode() if isinstance(v, bytes) else v


def describe_mc(f, path: str) -> str:
    """A ``swg mc`` file: per design its nominal values, samples and P(interference) with its interval."""
    a = {k: _s(v) for k, v in f.attrs.items()}
    lines = [f"{path}: tolerance Monte Carlo ({a['n_designs']} design{'s' if a['n_designs'] > 1 else ''}, "
             f"seed {a['seed']}, {a['confidence'] * 100:g} % Wilson intervals)"]
    for k in range(int(a["n_designs"])):
        g = f[f"design_{k}"].attrs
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


def describe(path: str) -> str:
    with S.open_read(path) as f:
        a = {k: _s(v) for k, v in f.attrs.items()}
        if a.get("kind") == "swg montecarlo":
            return describe_mc(f, path)
        lines = [f"{path}"]
        lines.append("\n  axes")
        for name in AXIS_NAMES:
            if name in f:
                v = f[name][...]
                lines.append(f"    {name:<10} {v.size:>6}   {v.min():.6g} .. {v.max():.6g}  "
                             f"{_s(f[name].attrs.get('units', ''))}")
        lines.append("\n  metrics (over the computed designs)")
        for name in S.METRICS:
            v = f[name][...]
            units = _s(f[name].attrs.get("units", ""))
            if np.all(np.isnan(v)):
                lines.append(f"    {name:<18} (not computed)")
            else:
                lines.append(f"    {name:<18} {np.nanmin(v):12.4f} .. {np.nanmax(v):12.4f}  {units}")
        fe = f["feasible"][...]
        done = f["done"][...]
        computed = int(np.sum(fe >= 0))
        lines.append(f"\n  feasible designs: {int(np.sum(fe == 1))} of {computed} computed ({fe.size} in the grid)")
        lines.append(f"  completion: {int(done.sum())} / {done.size} chunks done"
                     f"{'' if int(a.get('complete', 0)) else ' (incomplete)'}")
        lines.append("\n  provenance")
        for key in ("backend", "device", "precision", "model_version", "explorer_version", "created",
                    "finished", "compute_s", "cluster_scheduler", "cluster_workers", "cluster_chunks",
                    "study_file", "study_sha256"):
            if key in a:
                v = a[key]
                lines.append(f"    {key:<17} {v:.3f}" if isinstance(v, float) else f"    {key:<17} {v}")
    return "\n".join(lines)
