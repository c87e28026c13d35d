"""Figures of a study file and of one design (matplotlib, headless Agg; format from the file suffix).

* :func:`feasibility_figure`: min gap [µm] over (ξ_R, ξ_G) at one w0 slice (or small multiples over all
  slices), a diverging map centred on 0, the zero contour bold ("no interference boundary"), the
  interfering region hatched, an optional dashed margin contour and a marked design.
* :func:`clearance_figure`: h_RG, h_GR and gap [µm] of one design over one engagement.
* :func:`mesh_figure`: the flexspline tooth 0 at successive ψ inside the circular spline around space 0.
* :func:`pareto_figure`: the Pareto front over the cloud of designs that satisfy the constraints.
* :func:`mc_figure`: a tolerance Monte Carlo (``swg mc``): the histogram of min gap with the zero line
  and P(interference) with its interval, and the Sobol' indices of each tolerance as bars.

Every function returns (figure, info) where info holds the artists the tests look at.
"""
from __future__ import annotations

import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import TwoSlopeNorm  # noqa: E402

from kernels import model as M  # noqa: E402
from kernels import reference as R  # noqa: E402
from kernels.outline import outline_polylines  # noqa: E402

from .schema import DEFAULT_PSI_SAMPLES, describe_model  # noqa: E402

UM = 1000.0
FORMATS = (".png", ".svg", ".pdf")
LABEL_XR = "flexspline profile shift ξ_R [–]"
LABEL_XG = "circular spline profile shift ξ_G [–]"
ZERO_LABEL = "no interference boundary (gap = 0)"


class PlotInputError(ValueError):
    """Bad input for a plot: ``param`` names the option, ``rule`` what is wrong."""

    def __init__(self, param: str, rule: str):
        super().__init__(f"{param}: {rule}")
        self.param, self.rule = param, rule


# --------------------------------------------------------------------------- study files

def load_study(path: str) -> dict:
    """Axes, min_gap [µm] (x_flex, x_circ, w0) and the attributes of a study's HDF5 file."""
    from .store import DamagedData, Reader
    if not os.path.exists(path):
        raise PlotInputError(path, "no such file")
    try:
        with Reader(path) as f:
            attrs = f.attrs
            if _attr_text(attrs.get("kind")) == "swg montecarlo":
                raise PlotInputError(path, "is a swg mc file, not a study file (swg plot mc draws it)")
            missing = [k for k in STUDY_DATASETS if k not in f]
            if missing:
                raise PlotInputError(path, f"not a swg study file (no {', '.join(missing)} dataset)")
            out = {k: np.asarray(f.read(k), dtype=float) for k in STUDY_DATASETS}
            out["attrs"] = attrs
    except (OSError, KeyError, ValueError, TypeError) as e:
        if isinstance(e, (PlotInputError, DamagedData)):     # DamagedData names the dataset itself
            raise
        raise PlotInputError(path, f"not a swg study file ({e})".splitlines()[0]) from None
    out["path"] = str(path)
    return out


STUDY_DATASETS = ("x_flex", "x_circ", "w0", "min_gap")


def _attr_text(v):
    return v.decode() if isinstance(v, bytes) else v


def nearest_index(values, v: float, option: str) -> int:
    if not math.isfinite(v):
        raise PlotInputError(option, f"must be a finite number (got {v!r})")
    values = np.asarray(values, dtype=float)
    lo, hi = float(values.min()), float(values.max())
    span = max(hi - lo, abs(hi), 1e-12)
    if v < lo - 0.5 * span or v > hi + 0.5 * span:
        raise PlotInputError(option, f"{v:g} is far outside the file's range [{lo:g}, {hi:g}]")
    return int(np.argmin(np.abs(values - v)))


def gear_title(attrs: dict) -> str:
    """The gear and the kinematics model of a study file's attributes, for a title (KeyError,
    TypeError or ValueError when they are missing or malformed)."""
    from .store import model_of_attrs
    return (f"Z_R/Z_G = {int(attrs['gear_z_flex'])}/{int(attrs['gear_z_circ'])}, "
            f"m = {float(attrs['gear_module_mm']):g} mm, {describe_model(*model_of_attrs(attrs, 'FILE'))}")


def design_from_file(data: dict, i: int, j: int, k: int) -> M.Design:
    """The grid design (i, j, k) of a study file, the gear from the file attributes (a missing or
    malformed gear attribute: PlotInputError naming the file)."""
    try:
        return _design_from_attrs(data, i, j, k)
    except KeyError as e:
        raise PlotInputError(data.get("path", "FILE"), f"lacks the gear attribute {e}") from None
    except (TypeError, ValueError) as e:
        raise PlotInputError(data.get("path", "FILE"), f"has a malformed gear attribute ({e})"
                             .splitlines()[0]) from None


def model_title(design: M.Design) -> str:
    """The design's kinematics model in words, for a figure's title."""
    return describe_model(design.kinematics, design.cam, float(design.cam_offset))


def _design_from_attrs(data, i, j, k):
    a = data["attrs"]
    from .store import model_of_attrs
    kin, cam, offset = model_of_attrs(a, data.get("path", "FILE"))
    harm = np.asarray(a.get("harmonics_mm", np.zeros((0, 3))), dtype=float).reshape(-1, 3)
    nr = a.get("neutral_radius_mm")
    return M.Design(
        z_flex=int(a["gear_z_flex"]), z_circ=int(a["gear_z_circ"]), module=float(a["gear_module_mm"]),
        pressure_angle=math.radians(float(a["gear_pressure_angle_deg"])),
        x_flex=float(data["x_flex"][i]), x_circ=float(data["x_circ"][j]),
        ha_flex=float(a["gear_ha_flex"]), ha_circ=float(a["gear_ha_circ"]),
        c_flex=float(a["gear_c_flex"]), c_circ=float(a["gear_c_circ"]), waves=int(a["gear_waves"]),
        w0=float(data["w0"][k]), harmonics=tuple((int(n), float(x), float(y)) for n, x, y in harm),
        neutral_radius=None if nr is None else float(nr), kinematics=kin, cam=cam, cam_offset=offset)


# --------------------------------------------------------------------------- feasibility map

def _norm(z):
    finite = z[np.isfinite(z)]
    lo = float(finite.min()) if finite.size else -1.0
    hi = float(finite.max()) if finite.size else 1.0
    lo, hi = min(lo, -1e-3 * max(abs(hi), 1.0)), max(hi, 1e-3 * max(abs(lo), 1.0))
    return lo, hi


def _levels(lo, hi, n=9):
    """Round contour levels on either side of 0 (each side gets its own fine steps)."""
    from matplotlib.ticker import MaxNLocator
    neg = MaxNLocator(n).tick_values(lo, 0.0)
    pos = MaxNLocator(n).tick_values(0.0, hi)
    lv = np.unique(np.concatenate([neg[neg <= 0], pos[pos >= 0], [0.0]]))
    lv = lv[(lv >= lo - 1e-9) | (lv == lv.min())]
    if lv[0] > lo:
        lv = np.concatenate([[lo], lv])
    if lv[-1] < hi:
        lv = np.concatenate([lv, [hi]])
    return lv


def interpolate(xf, xc, z, x, y) -> float:
    """Bilinear value of z (len(xf), len(xc)) at (x, y), clamped to the grid."""
    xf, xc = np.asarray(xf, dtype=float), np.asarray(xc, dtype=float)
    col = np.array([np.interp(y, xc, z[i]) for i in range(len(xf))])
    return float(np.interp(x, xf, col))


def feasibility_axes(ax, xf, xc, gap2d, lo, hi, margin=0.0, mark=None, label_zero=True):
    """One map on ``ax``: gap2d [µm] shaped (len(xf), len(xc)). Returns the contour sets."""
    z = np.ma.masked_invalid(np.asarray(gap2d, dtype=float).T)     # rows: ξ_G, columns: ξ_R
    norm = TwoSlopeNorm(vmin=lo, vcenter=0.0, vmax=hi)
    filled = ax.contourf(xf, xc, z, levels=_levels(lo, hi), cmap="RdBu", norm=norm, extend="neither")
    info = {"filled": filled, "zero": None, "margin": None, "hatch": None}
    if np.nanmin(gap2d) < 0:
        info["hatch"] = ax.contourf(xf, xc, z, levels=[lo - 1.0, 0.0], colors="none", hatches=["///"])
        for c in getattr(info["hatch"], "collections", [info["hatch"]]):
            try:
                c.set_edgecolor((0.35, 0.0, 0.0, 0.55))
                c.set_linewidth(0.0)
            except AttributeError:
                pass
    if np.nanmin(gap2d) < 0 < np.nanmax(gap2d):
        info["zero"] = ax.contour(xf, xc, z, levels=[0.0], colors="k", linewidths=2.6)
        if label_zero:
            ax.clabel(info["zero"], fmt={0.0: "no interference"}, fontsize=8, inline=True)
    if margin and margin > 0 and np.nanmin(gap2d) < margin < np.nanmax(gap2d):
        info["margin"] = ax.contour(xf, xc, z, levels=[margin], colors="k", linewidths=1.4,
                                    linestyles="--")
        ax.clabel(info["margin"], fmt={margin: f"margin {margin:g} µm"}, fontsize=7, inline=True)
    if mark is not None:
        ax.plot([mark[0]], [mark[1]], marker="*", ms=15, mfc="gold", mec="k", mew=1.2, ls="none",
                zorder=5)
        v = interpolate(xf, xc, np.asarray(gap2d, dtype=float), *mark)
        ax.annotate(f"design ξ_R = {mark[0]:g}, ξ_G = {mark[1]:g}\nmin gap ≈ {v:.1f} µm", mark, xytext=(8, 8), textcoords="offset points",
                    fontsize=8, bbox=dict(boxstyle="round", fc="white", alpha=0.8))
    ax.set_xlim(xf[0], xf[-1])
    ax.set_ylim(xc[0], xc[-1])
    return info


def _legend(fig_or_ax, margin, any_neg, mark):
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    h = [Line2D([], [], color="k", lw=2.6, label=ZERO_LABEL)]
    if any_neg:
        h.append(Patch(facecolor="none", edgecolor=(0.35, 0, 0), hatch="///", label="interference (gap < 0)"))
    if margin and margin > 0:
        h.append(Line2D([], [], color="k", lw=1.4, ls="--", label=f"margin contour ({margin:g} µm)"))
    if mark is not None:
        h.append(Line2D([], [], marker="*", ms=12, mfc="gold", mec="k", ls="none", label="chosen design"))
    return h


def feasibility_figure(data: dict, w0: float, margin: float = 0.0, mark=None, grid: bool = False):
    """Filled contours of min gap over (ξ_R, ξ_G) at the w0 slice nearest ``w0`` (or all slices)."""
    xf, xc, ws, gap = data["x_flex"], data["x_circ"], data["w0"], data["min_gap"]
    path = data.get("path", "FILE")
    if len(xf) < 2 or len(xc) < 2:
        raise PlotInputError(path, f"has {len(xf)} x_flex × {len(xc)} x_circ values; a map needs at "
                             "least 2 of each")
    if not np.isfinite(gap).any():
        raise PlotInputError(path, "holds no computed designs yet")
    if margin is None or not math.isfinite(margin) or margin < 0:
        raise PlotInputError("--margin", f"must be a finite number ≥ 0 µm (got {margin!r})")
    k0 = nearest_index(ws, w0, "--w0")
    try:
        title = f"Min gap over profile shifts — {gear_title(data['attrs'])}"
    except (KeyError, TypeError, ValueError):          # the map needs no gear: drawn without it
        title = "Min gap over profile shifts"
    if not grid:
        fig, ax = plt.subplots(figsize=(8.0, 6.4), layout="constrained")
        lo, hi = _norm(gap[:, :, k0])
        info = feasibility_axes(ax, xf, xc, gap[:, :, k0], lo, hi, margin, mark)
        req = "" if np.isclose(ws[k0], w0) else f" (nearest grid slice to requested {w0:g} mm)"
        ax.set_title(f"{title}\nw0 = {ws[k0]:.4g} mm{req}", fontsize=11)
        ax.set_xlabel(LABEL_XR)
        ax.set_ylabel(LABEL_XG)
        cb = fig.colorbar(info["filled"], ax=ax)
        cb.set_label("min gap [µm]  (< 0: interference)")
        cb.ax.axhline(0.0, color="k", lw=2.5)
        ax.legend(handles=_legend(ax, margin, np.nanmin(gap[:, :, k0]) < 0, mark), loc="upper left",
                  fontsize=8, framealpha=0.85)
        ax.grid(True, ls=":", lw=0.5, alpha=0.6)
        info.update(axes=[ax], w0_used=[float(ws[k0])], zeros=[info["zero"]])
        return fig, info
    n = len(ws)
    ncol = int(math.ceil(math.sqrt(n)))
    nrow = int(math.ceil(n / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol + 1.5, 3.2 * nrow + 1.0), squeeze=False,
                             sharex=True, sharey=True, layout="constrained")
    lo, hi = _norm(gap)
    zeros, last = [], None
    for k in range(nrow * ncol):
        ax = axes.flat[k]
        if k >= n:
            ax.set_visible(False)
            continue
        inf = feasibility_axes(ax, xf, xc, gap[:, :, k], lo, hi, margin, mark, label_zero=False)
        zeros.append(inf["zero"])
        last = inf
        ax.set_title(f"w0 = {ws[k]:.4g} mm" + (" ◀" if k == k0 and mark is not None else ""), fontsize=9)
        if k % ncol == 0:
            ax.set_ylabel(LABEL_XG, fontsize=8)
        if k // ncol == nrow - 1 or k + ncol >= n:
            ax.set_xlabel(LABEL_XR, fontsize=8)
    cb = fig.colorbar(last["filled"], ax=[a for a in axes.flat if a.get_visible()])
    cb.set_label("min gap [µm]  (< 0: interference)")
    cb.ax.axhline(0.0, color="k", lw=2.5)
    fig.suptitle(f"{title}, all w0 slices", fontsize=11)
    fig.legend(handles=_legend(fig, margin, np.nanmin(gap) < 0, mark), loc="outside lower center",
               ncol=4, fontsize=8)
    return fig, {"axes": list(axes.flat[:n]), "zeros": zeros, "zero": next((z for z in zeros if z), None),
                 "w0_used": [float(w) for w in ws], "filled": last["filled"]}


# --------------------------------------------------------------------------- clearance curves

def _refined_minimum(design, name, psi, v_um):
    """(ψ [deg], value [µm]) of the least sample, refined by a dense local resampling (1/400 step)."""
    i = int(np.argmin(v_um))
    lo, hi = psi[max(i - 1, 0)], psi[min(i + 1, len(psi) - 1)]
    fine = np.linspace(lo, hi, 801)
    vf = R.curves(design, fine)[name][0] * UM
    j = int(np.argmin(vf))
    if vf[j] < v_um[i]:
        return float(np.degrees(fine[j])), float(vf[j])
    return float(np.degrees(psi[i])), float(v_um[i])


def clearance_figure(design: M.Design, psi_samples: int = DEFAULT_PSI_SAMPLES, threshold_um: float = 5.0,
                     title_extra=""):
    """h_RG, h_GR and gap [µm] over one engagement of one design (its kinematics model in the title)."""
    M.validate(design)
    period = M.cycle_period(design)
    psi = R.sweep_grid(period, psi_samples)
    c = R.curves(design, psi)
    deg = np.degrees(psi)
    fig, ax = plt.subplots(figsize=(9.0, 5.4), layout="constrained")
    styles = {"h_rg": ("h_RG  flexspline tip → circ. spline", "tab:blue", "-", 1.4),
              "h_gr": ("h_GR  circ. spline tip → flexspline", "tab:orange", "-", 1.4),
              "gap": ("gap  whole outlines", "k", "-", 2.2)}
    info = {"psi_deg": deg, "curves_um": {}, "minima": {}}
    allv = []
    for name, (lab, col, ls, lw) in styles.items():
        v = c[name][0] * UM
        info["curves_um"][name] = v
        allv.append(v)
        ax.plot(deg, v, color=col, ls=ls, lw=lw, label=lab)
        info["minima"][name] = _refined_minimum(design, name, psi, v)
    # minima; h_RG and h_GR often coincide with the gap's: one label for those that coincide
    names = {"h_rg": "h_RG", "h_gr": "h_GR", "gap": "gap"}
    groups = []
    for name in ("gap", "h_rg", "h_gr"):
        p, v = info["minima"][name]
        for grp in groups:
            if abs(grp[1] - v) < 5e-3 and abs(abs(grp[0]) - abs(p)) < 0.5:
                grp[2].append(name)
                break
        else:
            groups.append([p, v, [name]])
    for n_, (p, v, members) in enumerate(groups):
        col = styles[members[0]][1]
        ax.plot([p], [v], "o", ms=8, mfc="white", mec=col, mew=2, zorder=5)
        lab = " = ".join(f"min {names[m]}" for m in members)
        ax.annotate(f"{lab} = {v:.2f} µm\nat ψ = {p:.1f}°", (p, v), xytext=(14, 18 + 34 * n_),
                    textcoords="offset points", fontsize=8, color=col,
                    arrowprops=dict(arrowstyle="-", color=col, lw=0.8),
                    bbox=dict(boxstyle="round", fc="white", ec=col, alpha=0.9), zorder=6)
    info["minimum_labels"] = groups
    gap = info["curves_um"]["gap"]
    zone = gap < threshold_um
    info["zone"] = ax.fill_between(deg, 0, 1, where=zone, transform=ax.get_xaxis_transform(),
                                   color="tab:green", alpha=0.15, lw=0,
                                   label=f"engagement zone (gap < {threshold_um:g} µm)")
    ax.axhline(0.0, color="crimson", lw=1.2, ls="--", label="zero clearance (contact)")
    hi = float(np.nanmax(np.concatenate(allv)))
    lo = min(float(np.nanmin(np.concatenate(allv))), 0.0)
    ax.set_ylim(lo - 0.08 * (hi - lo + 1), hi + 0.15 * (hi - lo + 1))
    ax.set_xlim(deg[0], deg[-1])
    ax.set_xlabel("wave generator angle ψ [deg]")
    ax.set_ylabel("clearance [µm]")
    g = f"Z_R/Z_G = {int(design.z_flex)}/{int(design.z_circ)}, m = {float(design.module):g} mm"
    ax.set_title(f"Clearance over one engagement — {g}\nξ_R = {float(design.x_flex):g}, "
                 f"ξ_G = {float(design.x_circ):g}, w0 = {float(design.w0):.4g} mm, "
                 f"{model_title(design)}{title_extra}", fontsize=11)
    ax.grid(True, ls=":", lw=0.5)
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    return fig, info


# --------------------------------------------------------------------------- mesh

def mesh_figure(design: M.Design, steps: int = 13, psi_samples: int = DEFAULT_PSI_SAMPLES):
    """Tooth 0 of the flexspline at ``steps`` positions over one engagement, inside the circular
    spline around space 0; the position of the least gap drawn bold with its closest approach."""
    M.validate(design)
    g = M.geometry(design)
    period = M.cycle_period(design)
    psi = R.sweep_grid(period, psi_samples)
    gap = R.curves(design, psi)["gap"][0] * UM
    p_deg, gap_min = _refined_minimum(design, "gap", psi, gap)
    psi_min = math.radians(p_deg)
    r_g = float(g.r_g)
    shown = np.linspace(-period / 2, period / 2, steps)
    lines = outline_polylines(design, np.append(shown, psi_min))   # the outlines the reference measures
    circ = lines["circ"]
    fig, ax = plt.subplots(figsize=(10.0, 5.2), layout="constrained")
    ax.fill(np.concatenate([circ[:, 0], [circ[-1, 0], circ[0, 0]]]),
            np.concatenate([circ[:, 1], [r_g + 4 * float(design.module)] * 2]) - r_g,
            color="0.8", ec="0.25", lw=1.5, label="circular spline (spaces −1, 0, +1)")
    cmap = plt.get_cmap("viridis")
    for n_, q in enumerate(lines["flex"][:-1]):
        ax.plot(q[:, 0], q[:, 1] - r_g, color=cmap(n_ / max(steps - 1, 1)), lw=0.9, alpha=0.85)
    q = lines["flex"][-1]
    ax.plot(q[:, 0], q[:, 1] - r_g, color="crimson", lw=2.2, label=f"tooth 0 at min gap (ψ = {math.degrees(psi_min):.1f}°)")
    # closest approach between the dense outlines
    info = {"psi_min_deg": math.degrees(psi_min), "gap_min_um": gap_min}
    d = np.hypot(q[:, None, 0] - circ[None, :, 0], q[:, None, 1] - circ[None, :, 1])
    a, b = np.unravel_index(int(np.argmin(d)), d.shape)
    ax.plot([q[a, 0], circ[b, 0]], [q[a, 1] - r_g, circ[b, 1] - r_g], "o-", color="crimson", ms=4)
    ax.annotate(f"closest approach\ngap = {gap_min:.2f} µm", (q[a, 0], q[a, 1] - r_g), xytext=(30, -40),
                textcoords="offset points", fontsize=9, color="crimson",
                arrowprops=dict(arrowstyle="->", color="crimson"),
                bbox=dict(boxstyle="round", fc="white", ec="crimson"))
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(math.degrees(shown[0]), math.degrees(shown[-1])))
    fig.colorbar(sm, ax=ax, shrink=0.6, label="wave generator angle ψ of the outline [deg]")
    m = float(design.module)
    ax.set_xlim(-2.2 * math.pi * m, 2.2 * math.pi * m)
    w_max = float(sum(abs(np.asarray(a)) + abs(np.asarray(b)) for _, a, b in M.wave_harmonics(design)))
    ax.set_ylim(float(g.r_fr) - r_g - w_max - 0.3 * m, float(g.r_fg) - r_g + 0.8 * m)
    ax.set_aspect("equal")
    ax.set_xlabel("tangential position x [mm] (circular spline frame)")
    ax.set_ylabel("radial position y − r_G [mm]")
    ax.set_title(f"Flexspline tooth 0 passing circular spline space 0 — Z_R/Z_G = {int(design.z_flex)}/"
                 f"{int(design.z_circ)}, m = {m:g} mm\nξ_R = {float(design.x_flex):g}, ξ_G = "
                 f"{float(design.x_circ):g}, w0 = {float(design.w0):.4g} mm, {model_title(design)}", fontsize=10)
    ax.legend(loc="lower left", fontsize=8)
    return fig, info


def pareto_figure(results, objectives, candidates, front_idx, title_extra=""):
    """The Pareto front over the cloud of candidate designs. ``objectives``: [(name, maximise)], two or
    three; the first two are the axes, a third colours the front. ``candidates``: boolean mask over the
    designs (the --where constraints); ``front_idx``: flat indices of the non-dominated designs."""
    if not 2 <= len(objectives) <= 3:
        raise PlotInputError("--max/--min", f"give two or three objectives (got {len(objectives)})")
    cols = [results.resolve(n).reshape(-1) for n, _ in objectives]
    labels = [f"{results.label(n)} ({'max' if mx else 'min'})" for n, mx in objectives]
    ok = np.asarray(candidates).reshape(-1) & np.all([np.isfinite(c) for c in cols], axis=0)
    cand = np.flatnonzero(ok)
    if cand.size < 2:
        raise PlotInputError("--where", f"{'no design' if cand.size == 0 else 'only 1 design'} with "
                             "computed objectives satisfies the constraints; a Pareto plot needs at least 2")
    for (name, mx), c in zip(objectives, cols):
        v = c[cand]
        if np.all(v == v[0]):
            raise PlotInputError("--max" if mx else "--min",
                                 f"{results.label(name)} is {float(v[0]):g} for all {cand.size} designs "
                                 "satisfying the constraints: a constant objective decides nothing and "
                                 "cannot be an axis (drop it or widen --where)")
    fig, ax = plt.subplots(figsize=(8.5, 6.2), constrained_layout=True)
    ax.scatter(cols[0][cand], cols[1][cand], s=8, c="0.75", label=f"designs satisfying the constraints ({cand.size})")
    order = np.argsort(cols[0][front_idx])
    fx, fy = cols[0][front_idx][order], cols[1][front_idx][order]
    if len(objectives) == 3:
        sc = ax.scatter(fx, fy, s=36, c=cols[2][front_idx][order], cmap="viridis", edgecolor="k",
                        linewidth=0.5, zorder=3, label=f"Pareto front ({front_idx.size})")
        fig.colorbar(sc, ax=ax, label=labels[2])
    else:
        ax.plot(fx, fy, "-o", color="tab:red", ms=5, zorder=3, label=f"Pareto front ({front_idx.size})")
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.grid(True, ls=":", lw=0.6)
    ax.legend(loc="best", fontsize=9)
    ax.set_title(f"Non-dominated designs{title_extra}")
    return fig, {"ax": ax, "front": (fx, fy)}


def load_mc(path: str, design: int = 0) -> dict:
    """One design of a ``swg mc`` file (explorer.mcstore.load_design): min gap samples [µm], summary
    attributes, sensitivity; PlotInputError naming the file or --design."""
    from . import mcstore
    try:
        return mcstore.load_design(path, design, "--design")
    except mcstore.McFileError as e:
        raise PlotInputError(e.param, e.rule) from None


def mc_figure(data: dict, title_extra: str = ""):
    """Histogram of min gap over the samples with the zero line and the nominal value, P(interference)
    with its Wilson interval in the legend; beside it the Sobol' indices S1 and ST of min gap for each
    tolerance (error bars: their bootstrap confidence half widths)."""
    a = data["attrs"]
    gap = np.asarray(data["min_gap"], dtype=float)
    sens = data["sensitivity"]
    ncols = 2 if sens is not None else 1
    fig, axes = plt.subplots(1, ncols, figsize=(7.5 * ncols, 5.4), constrained_layout=True, squeeze=False)
    ax = axes[0, 0]
    bins = max(10, min(80, int(np.sqrt(gap.size) * 2)))
    lo, hi = min(gap.min(), 0.0), max(gap.max(), 0.0)
    span = hi - lo or 1.0
    edges = np.linspace(lo - 0.02 * span, hi + 0.02 * span, bins + 1)
    ax.hist(gap[gap >= 0], bins=edges, color="tab:blue", alpha=0.8, label="samples free of interference")
    ax.hist(gap[gap < 0], bins=edges, color="tab:red", alpha=0.85, hatch="//", label="samples interfering")
    conf = f"{data['confidence'] * 100:g} %"
    p, pl, ph = a["p_interference"], a["p_interference_low"], a["p_interference_high"]
    ax.axvline(0.0, color="k", lw=2.0, label=f"gap = 0: P(interference) = {p:.4f}\n[{pl:.4f}, {ph:.4f}] ({conf} Wilson)")
    ax.axvline(float(a["nominal_min_gap"]), color="tab:green", ls="--", lw=1.5,
               label=f"nominal design: {float(a['nominal_min_gap']):.3f} µm")
    ax.set_xlabel("min gap over every tooth and the whole turn [µm]")
    ax.set_ylabel(f"samples (of {gap.size})")
    ax.grid(True, ls=":", lw=0.6)
    ax.legend(loc="best", fontsize=8.5)
    ax.set_title(f"Tolerance Monte Carlo: ξ_R {float(a['x_flex']):.4g}, ξ_G {float(a['x_circ']):.4g}, "
                 f"w0 {float(a['w0_mm']):.4g} mm{title_extra}", fontsize=10)
    info = {"ax": ax, "zero_line": 0.0}
    if sens is not None:
        bx = axes[0, 1]
        names = sens["names"]
        y = np.arange(len(names))
        bx.barh(y - 0.2, sens["S1"], height=0.38, xerr=sens["S1_conf"], color="tab:orange",
                label="first order S1", capsize=2)
        bx.barh(y + 0.2, sens["ST"], height=0.38, xerr=sens["ST_conf"], color="tab:purple",
                label="total ST", capsize=2)
        bx.set_yticks(y, names)
        bx.invert_yaxis()
        bx.axvline(0.0, color="k", lw=0.8)
        bx.set_xlabel("Sobol' index of min gap [–] (share of its variance)")
        bx.grid(True, axis="x", ls=":", lw=0.6)
        bx.legend(loc="lower right", fontsize=8.5)
        bx.set_title(f"Sensitivity (SALib, {sens['base_samples']} base samples, ± {conf})", fontsize=10)
        info["bars"] = bx
    return fig, info


def save(fig, target, fmt: str | None = None) -> None:
    """Write the figure to a path (format from the suffix) or a binary file object (``fmt``: png,
    svg or pdf); SVG keeps its text as text. A path: the figure is closed after."""
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        fig.savefig(target, dpi=130, format=fmt)
    if isinstance(target, (str, os.PathLike)):
        plt.close(fig)


def close(fig) -> None:
    plt.close(fig)


# --------------------------------------------------------------------------- design (swg design trace)

def design_title(inputs: dict) -> str:
    """The gear of a ``swg design`` result's inputs, for a title: Z_R/Z_G, m, α0, h_a*, kinematics, cam."""
    cam = inputs["cam"] + (f" (offset {inputs['cam_offset_mm']:g} mm)" if inputs["cam"] == "ellipse"
                           and inputs["cam_offset_mm"] else "")
    return (f"Z_R/Z_G = {inputs['z_flex']}/{inputs['z_circ']}, m = {inputs['module_mm']:g} mm, "
            f"α0 = {inputs['pressure_angle_deg']:g}°, h_a* = {inputs['ha_flex']:g}/{inputs['ha_circ']:g}, "
            f"{inputs['kinematics']} kinematics, {cam} cam")


def _study_matches(attrs, inputs, path):
    """PlotInputError naming --results when the study's gear or model is not the design's."""
    from .store import model_of_attrs
    try:
        mine = (int(attrs["gear_z_flex"]), int(attrs["gear_z_circ"]), float(attrs["gear_module_mm"]),
                float(attrs["gear_pressure_angle_deg"]), float(attrs["gear_ha_flex"]), float(attrs["gear_ha_circ"]),
                int(attrs["gear_waves"]))
        kin, cam, _ = model_of_attrs(attrs, path)
    except (KeyError, TypeError, ValueError):
        raise PlotInputError("--results", f"{path} lacks the gear attributes to compare with the design") from None
    want = (inputs["z_flex"], inputs["z_circ"], inputs["module_mm"], inputs["pressure_angle_deg"],
            inputs["ha_flex"], inputs["ha_circ"], inputs["waves"])
    same = all(math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12) for a, b in zip(mine, want))
    if not same or kin != inputs["kinematics"] or cam != inputs["cam"]:
        raise PlotInputError("--results", f"{path} is a study of another gear or model ({gear_title(attrs)}); "
                             "its feasibility map does not hold for this design")


def design_figure(result: dict, data: dict | None = None):
    """The traced boundary curve(s) ξ_G(ξ_R) of a ``swg design`` result (one line per branch, infeasible
    points hollow) with the feasible point of least backlash starred; with ``data`` (load_study) drawn
    over the study's min-gap map at its w0 slice nearest the design's w0."""
    inp = result["inputs"]
    sols = result["solutions"]
    if not sols:
        raise PlotInputError("--target-gap" if inp["metric"] == "min_gap" else "--target-backlash",
                             "no point of the trace has a solution in range: nothing to draw")
    fig, ax = plt.subplots(figsize=(8.0, 6.4), layout="constrained")
    info = {"ax": ax, "branches": {}, "map": None, "w0_used": None, "least": None}
    w0 = float(np.median([s["w0_mm"] for s in sols]))
    target = f"{'min gap' if inp['metric'] == 'min_gap' else 'backlash'} = {inp['target_um']:g} µm"
    sub = f"w0 = {w0:.4g} mm"
    if data is not None:
        _study_matches(data["attrs"], inp, data.get("path", "FILE"))
        xf, xc, ws, gap = data["x_flex"], data["x_circ"], data["w0"], data["min_gap"]
        if len(xf) < 2 or len(xc) < 2 or not np.isfinite(gap).any():
            raise PlotInputError("--results", "needs a study with at least 2 × 2 computed designs for its map")
        k0 = int(np.argmin(np.abs(np.asarray(ws, dtype=float) - w0)))
        lo, hi = _norm(gap[:, :, k0])
        info["map"] = feasibility_axes(ax, xf, xc, gap[:, :, k0], lo, hi, inp.get("margin_um", 0.0))
        cb = fig.colorbar(info["map"]["filled"], ax=ax)
        cb.set_label("study min gap [µm]  (< 0: interference)")
        info["w0_used"] = float(ws[k0])
        sub += f"; map: {os.path.basename(data.get('path', 'study'))} at w0 = {ws[k0]:.4g} mm"
    colors = plt.get_cmap("tab10")
    for b in sorted({s["branch"] for s in sols}):
        pts = sorted((s for s in sols if s["branch"] == b), key=lambda s: (s["x_flex"], s["x_circ"]))
        x = np.array([s["x_flex"] for s in pts])
        y = np.array([s["x_circ"] for s in pts])
        ok = np.array([s["feasible"] for s in pts])
        col = colors(b % 10)
        line, = ax.plot(x, y, "-", color=col, lw=2.0, zorder=4, label=f"ξ_G(ξ_R) at {target}"
                        + (f", branch {b}" if len({s['branch'] for s in sols}) > 1 else ""))
        ax.plot(x[ok], y[ok], "o", color=col, ms=4, zorder=5)
        if (~ok).any():
            ax.plot(x[~ok], y[~ok], "o", mfc="white", mec=col, ms=5, zorder=5)
        info["branches"][b] = (x, y)
    if (~np.array([s["feasible"] for s in sols])).any():
        ax.plot([], [], "o", mfc="white", mec="0.3", ls="none", label="infeasible (margin or constraint)")
    if result.get("least_backlash") is not None:
        s = sols[result["least_backlash"]]
        ax.plot([s["x_flex"]], [s["x_circ"]], marker="*", ms=16, mfc="gold", mec="k", mew=1.2, ls="none",
                zorder=6, label="least backlash (feasible)")
        xs_all = [q["x_flex"] for q in sols]
        # the box off the curve (it rises with ξ_R): below right, or above left near the right end
        right = s["x_flex"] > min(xs_all) + 0.75 * (max(xs_all) - min(xs_all))
        ax.annotate(f"ξ_R = {s['x_flex']:.4g}, ξ_G = {s['x_circ']:.4g}\nbacklash {s['backlash_um']:.2f} µm "
                    f"({s['backlash_arcmin']:.2f} arcmin)", (s["x_flex"], s["x_circ"]),
                    xytext=(-14, 22) if right else (14, -30), ha="right" if right else "left",
                    textcoords="offset points", fontsize=8, bbox=dict(boxstyle="round", fc="white", alpha=0.85))
        info["least"] = (s["x_flex"], s["x_circ"])
    if data is None:
        allx = [s["x_flex"] for s in sols]
        ally = [s["x_circ"] for s in sols]
        pad = lambda v: 0.05 * (max(v) - min(v)) + 1e-3
        ax.set_xlim(min(allx) - pad(allx), max(allx) + pad(allx))
        ax.set_ylim(min(ally) - pad(ally), max(ally) + pad(ally))
    ax.set_xlabel(LABEL_XR)
    ax.set_ylabel(LABEL_XG)
    ax.set_title(f"Design curve ξ_G(ξ_R) at {target}\n{design_title(inp)}\n{sub}", fontsize=9.5)
    ax.grid(True, ls=":", lw=0.5, alpha=0.6)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    return fig, info
