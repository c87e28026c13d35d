"""Figures of a study file and of one design (matplotlib, headless Agg; format from the file suffix).

* :func:`feasibility_figure`: min gap [µm] over (ξ_R, ξ_G) at one w0 slice (or small multiples over all
  slices), a diverging map centred on 0, the zero contour bold ("no interference boundary"), the
  interfering region hatched, an optional dashed margin contour and a marked design.
* :func:`clearance_figure` (:func:`clearance_axes`): h_RG, h_GR and gap [µm] of one design over one engagement.
* :func:`mesh_figure` (:func:`mesh_axes`): flexspline tooth 0 in circular spline space 0 at a few cycle
  positions, bodies filled, interference shaded, the closest approach marked, zoomed to the teeth.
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
from kernels.outline import Sampling, flex_outline, outline_polylines  # noqa: E402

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
    from .store import DamagedData, Reader, why_unreadable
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
        raise PlotInputError(path, why_unreadable(e)) from None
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


def gear_words(design) -> str:
    """The gear and the kinematics model of one design in words, for a figure's title:
    ``Z_R/Z_G = 200/202, m = 0.2 mm, α0 = 20°, h_a* = 1/1, exact kinematics, cosine cam`` (an ellipse
    cam with its offset: ``…, ellipse cam, offset 0.5 mm``). α0 is the pressure angle [deg], h_a* the
    addendum coefficients of the flexspline / circular spline."""
    return _gear_words(int(design.z_flex), int(design.z_circ), float(design.module),
                       math.degrees(float(design.pressure_angle)), float(design.ha_flex), float(design.ha_circ),
                       describe_model(design.kinematics, design.cam, float(design.cam_offset)))


def _gear_words(z_flex, z_circ, module, alpha_deg, ha_flex, ha_circ, model) -> str:
    return (f"Z_R/Z_G = {z_flex}/{z_circ}, m = {module:g} mm, α0 = {alpha_deg:g}°, "
            f"h_a* = {ha_flex:g}/{ha_circ:g}, {model}")


def gear_words_attrs(attrs: dict) -> str:
    """:func:`gear_words` of a study file's attributes (KeyError, TypeError or ValueError when they are
    missing or malformed)."""
    from .store import model_of_attrs
    return _gear_words(int(attrs["gear_z_flex"]), int(attrs["gear_z_circ"]), float(attrs["gear_module_mm"]),
                       float(attrs["gear_pressure_angle_deg"]), float(attrs["gear_ha_flex"]),
                       float(attrs["gear_ha_circ"]), describe_model(*model_of_attrs(attrs, "FILE")))


def gear_title(attrs: dict) -> str:
    """The gear and the kinematics model of a study file's attributes, for a title: the same words as
    :func:`gear_words_attrs` (KeyError, TypeError or ValueError when they are missing or malformed)."""
    return gear_words_attrs(attrs)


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
        gear = "\n" + gear_title(data["attrs"])
    except (KeyError, TypeError, ValueError):          # the map needs no gear: drawn without it
        gear = ""
    title = "Min gap over profile shifts" + gear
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
    fig.suptitle(f"Min gap over profile shifts, all w0 slices{gear}", fontsize=11)
    fig.legend(handles=_legend(fig, margin, np.nanmin(gap) < 0, mark), loc="outside lower center",
               ncol=4, fontsize=8)
    return fig, {"axes": list(axes.flat[:n]), "zeros": zeros, "zero": next((z for z in zeros if z), None),
                 "w0_used": [float(w) for w in ws], "filled": last["filled"]}


# --------------------------------------------------------------------------- clearance curves

def _refined_minimum(design, name, psi, v_um):
    """(ψ [deg], value [µm]) of the least sample, refined by a dense local resampling (1/400 step); of a
    mirror-symmetric cycle's two equal minima the one at ψ ≥ 0, as swg check reports it."""
    v_um = np.asarray(v_um)
    if M.symmetric_flags(design, 1)[0]:
        i = len(v_um) - 1 - int(np.argmin(v_um[::-1]))
    else:
        i = int(np.argmin(v_um))
    lo, hi = psi[max(i - 1, 0)], psi[min(i + 1, len(psi) - 1)]
    fine = np.linspace(lo, hi, 801)
    vf = R.curves(design, fine)[name][0] * UM
    j = int(np.argmin(vf))
    if vf[j] < v_um[i]:
        return float(np.degrees(fine[j])), float(vf[j])
    return float(np.degrees(psi[i])), float(v_um[i])


def clearance_axes(ax, design: M.Design, psi_samples: int = DEFAULT_PSI_SAMPLES, threshold_um: float = 5.0) -> dict:
    """h_RG, h_GR and gap [µm] over one engagement of one design (ψ [deg] from −period/2 to +period/2)
    drawn into ``ax``: the three curves, their minima refined by a dense local resampling and labelled,
    the engagement zone (gap < ``threshold_um``) shaded, the zero line, axis labels and a legend; no
    title (``info["title"]`` suggests one: the gear in words). Returns info: psi_deg, curves_um,
    minima {name: (ψ [deg], value [µm])}, minimum_labels, zone, title."""
    M.validate(design)
    period = M.cycle_period(design)
    psi = R.sweep_grid(period, psi_samples)
    c = R.curves(design, psi)
    deg = np.degrees(psi)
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
    ax.grid(True, ls=":", lw=0.5)
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    info["title"] = (f"Clearance over one engagement — {gear_words(design)}\nξ_R = {float(design.x_flex):g}, "
                     f"ξ_G = {float(design.x_circ):g}, w0 = {float(design.w0):.4g} mm")
    return info


def clearance_figure(design: M.Design, psi_samples: int = DEFAULT_PSI_SAMPLES, threshold_um: float = 5.0,
                     title_extra=""):
    """h_RG, h_GR and gap [µm] over one engagement of one design (:func:`clearance_axes`), the gear and
    its kinematics model in the title. Returns (figure, info)."""
    fig, ax = plt.subplots(figsize=(9.0, 5.4), layout="constrained")
    info = clearance_axes(ax, design, psi_samples, threshold_um)
    ax.set_title(info["title"] + title_extra, fontsize=10.5)
    return fig, info


# --------------------------------------------------------------------------- mesh

MESH_SAMPLING = Sampling(flank=400, flex_tip=80, flex_root=150, circ_root=100, circ_tip=80)
MAX_POSITIONS = 24
_POSITION_COLORS = ("tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:olive", "tab:cyan",
                    "tab:pink")


def default_positions(design: M.Design, psi_min_deg: float) -> list:
    """The cycle positions ψ [deg] the mesh picture shows by default: ψ = 0 (the tooth deepest in
    space 0 for a cam of two waves), half way to the closest approach, the closest approach ψ*, and
    half way from ψ* to the end of the engagement cycle (the tooth leaving), all on the side of ψ*;
    positions closer than 1 % of the cycle to one kept are left out."""
    half = math.degrees(M.cycle_period(design)) / 2
    s = 1.0 if psi_min_deg >= 0 else -1.0
    pm = abs(psi_min_deg)
    cand = [psi_min_deg, 0.0, s * pm / 2, s * (pm + (half - pm) / 2)]
    if pm < 0.05 * half:                      # the closest approach at ψ ≈ 0: both sides of it
        cand += [half / 2, -half / 2]
    out = []
    for p in cand:
        if all(abs(p - q) > 0.02 * half for q in out):
            out.append(p)
    return sorted(out)


def check_positions(design: M.Design, positions, option: str = "--positions") -> list:
    """ψ [deg] values of a mesh picture: finite, within one engagement cycle [−period/2, +period/2],
    at most MAX_POSITIONS; PlotInputError naming ``option`` otherwise."""
    half = math.degrees(M.cycle_period(design)) / 2
    vals = [float(p) for p in positions]
    if not vals:
        raise PlotInputError(option, "give at least one position ψ [deg]")
    if len(vals) > MAX_POSITIONS:
        raise PlotInputError(option, f"at most {MAX_POSITIONS} positions (got {len(vals)})")
    for v in vals:
        if not math.isfinite(v) or abs(v) > half * (1 + 1e-12):
            raise PlotInputError(option, f"each position must be a finite ψ in [{-half:g}, {half:g}] deg, one "
                                 f"engagement cycle (got {v!r})")
    return vals


def _to_polar(xy):
    """Cartesian (x, y) [mm] → polar (r, θ) with θ from +y (x = −r sin θ, y = r cos θ)."""
    return np.hypot(xy[..., 0], xy[..., 1]), np.arctan2(-xy[..., 0], xy[..., 1])


def _flex_body(cl: R.Clearance, design: M.Design, psi: float, extend: float, depth: float) -> np.ndarray:
    """The flexspline body around tooth 0 at ψ [rad] in the circular spline frame [mm], as a closed
    polygon: tooth 0 (kernels.outline, MESH_SAMPLING), the root circle continued ``extend`` [rad] beyond
    ± half a pitch (as the model's sd_flex continues it), closed ``depth`` [mm] below the root circle."""
    g = cl.g
    tooth = flex_outline(design, MESH_SAMPLING)
    r, a = _to_polar(tooth)
    hp, r_f = float(g.hp_r[0, 0]), float(g.r_fr[0, 0])
    right = np.linspace(-hp - extend, -hp, 60)[:-1]
    left = np.linspace(hp, hp + extend, 60)[1:]
    low = np.linspace(hp + extend, -hp - extend, 120)
    r_all = np.concatenate([np.full(right.size, r_f), r, np.full(left.size, r_f), np.full(low.size, r_f - depth)])
    a_all = np.concatenate([right, a, left, low])
    return _place(cl, r_all, a_all, psi)


def _place(cl: R.Clearance, r, a, psi: float) -> np.ndarray:
    """Points given polar in the flexspline gear frame, placed at ψ [rad] as the reference places tooth
    0 (:meth:`kernels.reference.Clearance.placement`), Cartesian in the circular spline frame [mm]."""
    pl = cl.placement(np.array([[float(psi)]]))
    d, th = R.flex_to_circ(np.asarray(r, float)[None, None, :], np.asarray(a, float)[None, None, :],
                           pl.expand(), cl.r_m[..., None])
    return np.stack([-d[0, 0] * np.sin(th[0, 0]), d[0, 0] * np.cos(th[0, 0])], axis=-1)


def _signed(cl: R.Clearance, psi: float, flex_xy=None, circ_xy=None):
    """The model's signed distances [mm] at ψ [rad]: of points in the circular spline frame to the
    circular spline's material (``flex_xy`` → sd_circ) and to the flexspline tooth 0 on its rim
    (``circ_xy`` → sd_flex); < 0 inside that body."""
    pl = cl.placement(np.array([[float(psi)]]))
    geo = M.Geometry(*[f[..., None] for f in cl.g])
    out = []
    if flex_xy is not None:
        d, th = _to_polar(np.asarray(flex_xy, float))
        out.append(R.sd_circ(d[None, None, :], th[None, None, :], geo)[0, 0])
    if circ_xy is not None:
        d, th = _to_polar(np.asarray(circ_xy, float))
        out.append(cl._circ_points_sd(pl, d[None, None, :], th[None, None, :])[0, 0])
    return out


def _nearest_on_polyline(p, line):
    """The point of polyline ``line`` (n, 2) nearest to point p (2,), by point-to-segment distances."""
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
    foot = a + t[:, None] * ab
    k = int(np.argmin(np.hypot(*(foot - p).T)))
    return foot[k]


def _closest_pair(cl, psi, flex, circ):
    """(point, point, signed distance [mm]) of the closest approach at ψ: the outline point of either
    gear with the least signed distance to the other body (the model's sd_circ / sd_flex: the gap where
    the bodies are apart, the deepest point where they overlap) and its nearest point on the other
    outline."""
    sf, sc = _signed(cl, psi, flex, circ)
    i, j = int(np.argmin(sf)), int(np.argmin(sc))
    if sf[i] <= sc[j]:
        return flex[i], _nearest_on_polyline(flex[i], circ), float(sf[i])
    return _nearest_on_polyline(circ[j], flex), circ[j], float(sc[j])


def _overlap_field(cl, psi, flex, circ, n=321):
    """Where the two bodies overlap at ψ [rad]: (X, Y, Z) on a grid over the overlap's bounding box
    [mm], Z = max(sd_circ, sd_flex) (the model's signed distances to each body; Z < 0 inside both), or
    None when no outline point lies inside the other body."""
    sf, sc = _signed(cl, psi, flex, circ)
    inside = np.concatenate([flex[sf < 0], circ[sc < 0]])
    if inside.shape[0] == 0:
        return None
    lo, hi = inside.min(axis=0), inside.max(axis=0)
    pad = 0.15 * float(np.max(hi - lo)) + 1e-4
    X, Y = np.meshgrid(np.linspace(lo[0] - pad, hi[0] + pad, n), np.linspace(lo[1] - pad, hi[1] + pad, n))
    pts = np.stack([X.ravel(), Y.ravel()], axis=-1)
    a, b = _signed(cl, psi, pts, pts)
    return X, Y, np.maximum(a, b).reshape(X.shape)


def mesh_axes(ax, design: M.Design, positions=None, psi_samples: int = DEFAULT_PSI_SAMPLES) -> dict:
    """The mesh of one design drawn into ``ax`` (circular spline frame, x tangential [mm], y − r_G
    radial [mm], equal scale): the circular spline body around spaces −1, 0, +1 filled; the flexspline
    tooth 0 at the closest approach ψ* filled with its body down to the root circle continued (the rim
    as the model sees it: tooth 0 on the disc inside its root circle) and the rim's neutral curve at r_m
    drawn dashed; tooth 0 at the other ``positions`` (ψ [deg]; default :func:`default_positions`) as
    outlines; where the bodies overlap at a shown position, the overlap shaded red (the region where
    both of the model's signed distances are < 0); the closest approach marked by a line between the
    two nearest points with the refined min gap [µm], repeated magnified in an inset; the view zoomed
    to the teeth at the shown positions. No title (``info["title"]`` suggests one).

    Returns info: psi_min_deg, gap_min_um (the refined min gap of the reference over the cycle),
    positions_deg (every position drawn, ψ* included), outlines {ψ [deg]: (n, 2) tooth 0 as drawn,
    y − r_G}, closest (p_flex, p_circ) [mm, y − r_G], closest_um (the signed distance of that pair by
    the model's sd), interference [(ψ [deg], contour set)], limits ((x0, x1), (y0, y1)), inset, title."""
    M.validate(design)
    g = M.geometry(design)
    m = float(design.module)
    period = M.cycle_period(design)
    psi = R.sweep_grid(period, psi_samples)
    gap = R.curves(design, psi)["gap"][0] * UM
    p_deg, gap_min = _refined_minimum(design, "gap", psi, gap)
    if positions is not None:
        positions = check_positions(design, positions)
    if bool(M.symmetric_flags(design, 1)[0]):  # gap(−ψ) = gap(ψ): ψ* at +|ψ| (as swg check reports it), or
        side = -1.0 if positions is not None and sum(np.sign(positions)) < 0 else 1.0   # the positions' side
        p_deg = side * abs(p_deg)
    shown = default_positions(design, p_deg) if positions is None else list(positions)
    if all(abs(p - p_deg) > 1e-9 for p in shown):
        shown = sorted(list(shown) + [p_deg])
    r_g = float(g.r_g)
    off = np.array([0.0, r_g])
    cl = R.Clearance(design)
    lines = outline_polylines(design, np.radians(shown), MESH_SAMPLING)
    circ = lines["circ"]
    pitch = 2 * math.pi / float(design.z_flex)
    # the circular spline body: its outline closed 3 m beyond the root circle
    r_out = float(g.r_fg) + 3 * m
    _, a_first = _to_polar(circ[0])
    _, a_last = _to_polar(circ[-1])
    cap = np.linspace(a_last, a_first, 60)
    cs_body = np.concatenate([circ, np.stack([-r_out * np.sin(cap), r_out * np.cos(cap)], axis=-1)])
    ax.fill(*(cs_body - off).T, color="0.80", ec="none", zorder=1, label="circular spline (spaces −1, 0, +1)")
    ax.plot(*(circ - off).T, color="0.25", lw=1.2, zorder=2)
    info = {"psi_min_deg": p_deg, "gap_min_um": gap_min, "positions_deg": list(shown), "outlines": {},
            "interference": []}
    fields = {}
    k_min = int(np.argmin([abs(p - p_deg) for p in shown]))
    for k, p in enumerate(shown):
        q = lines["flex"][k]
        info["outlines"][p] = q - off
        if k == k_min:
            body = _flex_body(cl, design, math.radians(p), 2.0 * pitch, 3.0 * m)
            ax.fill(*(body - off).T, color="#9ec3e6", ec="none", alpha=0.85, zorder=3,
                    label=f"flexspline tooth 0 and rim at the closest approach (ψ* = {p:.1f}°)")
            ax.plot(*(q - off).T, color="crimson", lw=1.8, zorder=5)
            arc = np.linspace(-1.5 * pitch, 1.5 * pitch, 200)
            nc = _place(cl, np.full(arc.size, float(M.neutral_radius(design))), arc, math.radians(p))
            ax.plot(*(nc - off).T, color="navy", lw=0.9, ls="--", zorder=4,
                    label=f"rim neutral curve r_m = {float(M.neutral_radius(design)):.4g} mm (at ψ*)")
        else:
            col = _POSITION_COLORS[(k - (k > k_min)) % len(_POSITION_COLORS)]
            ax.plot(*(q - off).T, color=col, lw=1.1, zorder=4, label=f"tooth 0 at ψ = {p:.1f}°")
        field = _overlap_field(cl, math.radians(p), q, circ)
        if field is not None:
            X, Y, Z = field
            cs = ax.contourf(X, Y - r_g, Z, levels=[float(Z.min()) - 1.0, 0.0], colors=["red"], alpha=0.75, zorder=6)
            info["interference"].append((p, cs))
            fields[p] = field
    # closest approach at ψ*
    q = lines["flex"][k_min]
    a, b, sd = _closest_pair(cl, math.radians(shown[k_min]), q, circ)
    info["closest"] = (a - off, b - off)
    info["closest_um"] = sd * UM
    ax.plot([a[0], b[0]], [a[1] - r_g, b[1] - r_g], "o-", color="crimson", ms=3.5, lw=1.2, zorder=7)
    word = "min gap" if gap_min >= 0 else "interference, min gap"
    # the view: the teeth at the shown positions and the circular spline's space 0 around them
    teeth = np.concatenate(list(info["outlines"].values()))
    x0, x1 = float(teeth[:, 0].min()), float(teeth[:, 0].max())
    y0 = float(teeth[:, 1].min())
    near = (circ[:, 0] >= x0) & (circ[:, 0] <= x1)
    y1 = max(float((circ[near, 1] - r_g).max()) if near.any() else float(g.r_fg) - r_g, float(teeth[:, 1].max()))
    px, py = 0.06 * (x1 - x0) + 0.1 * m, 0.08 * (y1 - y0) + 0.1 * m
    info["limits"] = ((x0 - px, x1 + px), (y0 - py, y1 + py))
    ax.set_xlim(*info["limits"][0])
    ax.set_ylim(*info["limits"][1])
    ax.set_aspect("equal")
    ax.annotate(f"closest approach\n{word} = {gap_min:.2f} µm\nat ψ* = {p_deg:.1f}°", (a[0], a[1] - r_g),
                xytext=(0.02, 0.97), textcoords="axes fraction", va="top", fontsize=8.5, color="crimson",
                arrowprops=dict(arrowstyle="->", color="crimson", lw=0.8),
                bbox=dict(boxstyle="round", fc="white", ec="crimson", alpha=0.92), zorder=9)
    # inset: the closest approach magnified
    mid = 0.5 * (a + b) - off
    half = max(4.0 * abs(sd), 0.02 * m, 2e-3)
    ins = ax.inset_axes([0.66, 0.56, 0.33, 0.36])
    ins.fill(*(cs_body - off).T, color="0.80", ec="none")
    ins.plot(*(circ - off).T, color="0.25", lw=1.0)
    body = _flex_body(cl, design, math.radians(shown[k_min]), 2.0 * pitch, 3.0 * m)
    ins.fill(*(body - off).T, color="#9ec3e6", ec="none", alpha=0.85)
    ins.plot(*(q - off).T, color="crimson", lw=1.2)
    if shown[k_min] in fields:
        X, Y, Z = fields[shown[k_min]]
        ins.contourf(X, Y - r_g, Z, levels=[float(Z.min()) - 1.0, 0.0], colors=["red"], alpha=0.75)
    ins.plot([a[0], b[0]], [a[1] - r_g, b[1] - r_g], "o-", color="crimson", ms=3, lw=1.0)
    ins.set_xlim(mid[0] - half, mid[0] + half)
    ins.set_ylim(mid[1] - half, mid[1] + half)
    ins.set_aspect("equal")
    ins.tick_params(labelsize=6)
    ins.set_title(f"closest approach ×{(x1 - x0 + 2 * px) / (2 * half):.0f}: {'gap' if sd >= 0 else 'overlap'} "
                  f"{abs(sd) * UM:.2f} µm", fontsize=7, color="crimson")
    info["inset"] = ins
    ax.set_xlabel("tangential position x [mm] (circular spline frame)")
    ax.set_ylabel("radial position y − r_G [mm]")
    handles, _ = ax.get_legend_handles_labels()
    if info["interference"]:
        from matplotlib.patches import Patch
        handles.append(Patch(color="red", alpha=0.75, label="interference: the bodies overlap (both signed "
                             "distances < 0)"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2, fontsize=7.5,
              framealpha=0.9)
    info["title"] = (f"Flexspline tooth 0 in circular spline space 0\n{gear_words(design)}\nξ_R = "
                     f"{float(design.x_flex):g}, ξ_G = {float(design.x_circ):g}, w0 = {float(design.w0):.4g} mm")
    return info


def mesh_figure(design: M.Design, steps: int | None = None, psi_samples: int = DEFAULT_PSI_SAMPLES,
                positions=None, title_extra: str = ""):
    """The mesh picture of one design (:func:`mesh_axes`) with the gear in the title. ``positions``:
    ψ [deg] to show; ``steps``: instead, that many positions evenly over one engagement cycle
    (−period/2 … +period/2); neither: :func:`default_positions`. Returns (figure, info)."""
    if steps is not None:
        if positions is not None:
            raise PlotInputError("--steps", "give --steps or --positions, not both")
        half = math.degrees(M.cycle_period(design)) / 2
        positions = list(np.linspace(-half, half, int(steps)))
    fig, ax = plt.subplots(figsize=(9.0, 7.0), layout="constrained")
    info = mesh_axes(ax, design, positions, psi_samples)
    ax.set_title(info["title"] + title_extra, fontsize=10)
    return fig, info


# --------------------------------------------------------------------------- readable labels

# a study dataset or axis (explorer.store / explorer.study names) → its axis label with the unit;
# "{t}" takes the threshold [µm] of the per-threshold datasets
LABELS = {
    "x_flex": "flexspline profile shift ξ_R [–]",
    "x_circ": "circular spline profile shift ξ_G [–]",
    "w0": "wave generator deformation w0 [mm]",
    "min_h_rg": "min h_RG, flexspline tip → circular spline [µm]",
    "psi_h_rg": "ψ of min h_RG [deg]",
    "min_h_gr": "min h_GR, circular spline tip → flexspline [µm]",
    "psi_h_gr": "ψ of min h_GR [deg]",
    "min_gap": "min gap [µm]",
    "psi_gap": "ψ of min gap [deg]",
    "backlash": "backlash [µm]",
    "radial_major_tip": "radial clearance at the major axis, flexspline tip [µm]",
    "radial_major_root": "radial clearance at the major axis, flexspline root [µm]",
    "radial_minor_tip": "radial clearance at the minor axis, flexspline tip [µm]",
    "engaged_teeth": "engaged teeth (gap < {t} µm) [–]",
    "feasible": "feasible (1 yes, 0 no)",
    "tip_land_flex": "flexspline tip land [mm]",
    "tip_land_circ": "circular spline tip land [mm]",
    "root_thickness_flex": "flexspline root thickness [mm]",
    "backlash_arcmin": "backlash [arcmin]",
    "rim_strain": "peak rim bending strain [–]",
    "rim_stress": "peak rim bending stress [MPa]",
    "engaged_near_min": "teeth near the min gap (within {t} µm) [–]",
    "constraints_met": "constraints met (1 yes, 0 no)",
    # swg mc: the sample statistics and the tolerances (explorer.montecarlo.TOLERANCES)
    "p_interference": "P(interference) [–]",
    "p_infeasible": "P(infeasible) [–]",
    "w0_um": "wave generator deformation w0 [µm]",
    "wg_eccentricity_um": "wave generator eccentricity [µm]",
    "wg_harmonic3_um": "wave generator shape error n = 3 [µm]",
    "wg_harmonic4_um": "wave generator shape error n = 4 [µm]",
    "cs_eccentricity_um": "circular spline eccentricity [µm]",
    "cs_pitch_um": "circular spline space position error [µm]",
    "temperature_K": "temperature change [K]",
}
_MC_TOLERANCE_LABELS = {"x_flex": "flexspline tooth thickness Δξ_R [–]",
                        "x_circ": "circular spline tooth thickness Δξ_G [–]"}
_UNIT_SUFFIXES = ("_um", "_deg", "_mm", "_mpa")


def axis_label(name: str, results=None) -> str:
    """The readable axis label with its unit of a dataset or query name (``min_gap_um`` → ``min gap
    [µm]``, ``engaged_teeth[10]`` → ``engaged teeth (gap < 10 µm) [–]``); with ``results``
    (explorer.results.Results) the name is resolved as swg query resolves it (the first threshold of a
    per-threshold name without one). A name with no label is returned as given."""
    import re
    base, t = name.strip(), None
    if results is not None:
        c = results.canonical(base)
        if c is not None:
            base, k = c
            if k is not None:
                t = float(results.thresholds[k])
    else:
        m = re.match(r"^(\w+)\[\s*([^\]]+)\]$", base)
        if m:
            base, t = m.group(1), float(m.group(2))
        elif base not in LABELS:
            for suf in _UNIT_SUFFIXES:
                if base.endswith(suf) and base[:-len(suf)] in LABELS:
                    base = base[:-len(suf)]
                    break
    label = LABELS.get(base)
    if label is None:
        return name
    if "{t}" in label:
        return label.replace("{t}", f"{t:g}" if t is not None else "the first threshold")
    return label


def tolerance_label(name: str) -> str:
    """The readable label of a swg mc tolerance (explorer.montecarlo.TOLERANCES names)."""
    return _MC_TOLERANCE_LABELS.get(name) or LABELS.get(name, name)


def pareto_figure(results, objectives, candidates, front_idx, title_extra=""):
    """The Pareto front over the cloud of candidate designs, the gear of the file in the title (where
    its attributes hold it) and readable axis labels (:func:`axis_label`). ``objectives``: [(name, maximise)], two or
    three; the first two are the axes, a third colours the front. ``candidates``: boolean mask over the
    designs (the --where constraints); ``front_idx``: flat indices of the non-dominated designs."""
    if not 2 <= len(objectives) <= 3:
        raise PlotInputError("--max/--min", f"give two or three objectives (got {len(objectives)})")
    cols = [results.resolve(n).reshape(-1) for n, _ in objectives]
    labels = [f"{axis_label(n, results)}, {'maximised' if mx else 'minimised'}" for n, mx in objectives]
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
    try:
        gear = f"\n{gear_words_attrs(results.attrs)}"
    except (KeyError, TypeError, ValueError):          # a file without its gear: drawn without it
        gear = ""
    ax.set_title(f"Non-dominated designs{gear}{title_extra}", fontsize=10)
    return fig, {"ax": ax, "front": (fx, fy)}


def load_mc(path: str, design: int = 0) -> dict:
    """One design of a ``swg mc`` file (explorer.mcstore.load_design): min gap samples [µm], summary
    attributes, sensitivity; PlotInputError naming the file or --design."""
    from . import mcstore
    try:
        out = mcstore.load_design(path, design, "--design")
    except mcstore.McFileError as e:
        raise PlotInputError(e.param, e.rule) from None
    out["gear"] = mc_gear_words(path)
    return out


def mc_gear_words(path: str):
    """:func:`gear_words` of the design of a swg mc file: the gear from the study text it records
    (attribute study_text), the model from its kinematics, cam and cam_offset_mm attributes; None when
    the file does not hold them readably."""
    import tomllib
    import h5py
    from .study import parse
    try:
        with h5py.File(path, "r") as f:
            a = {k: _attr_text(f.attrs[k]) for k in ("study_text", "kinematics", "cam", "cam_offset_mm")}
        s = parse(tomllib.loads(a["study_text"]), a["study_text"])
        gr = s.gear
        return _gear_words(int(gr["z_flex"]), int(gr["z_circ"]), float(gr["module"]),
                           float(gr["pressure_angle_deg"]), float(gr["ha_flex"]), float(gr["ha_circ"]),
                           describe_model(str(a["kinematics"]), str(a["cam"]), float(a["cam_offset_mm"])))
    except Exception:                      # noqa: BLE001  a title without the gear rather than no figure
        return None


def mc_figure(data: dict, title_extra: str = ""):
    """Histogram of min gap over the samples with the zero line and the nominal value, P(interference)
    with its Wilson interval in the legend; beside it the Sobol' indices S1 and ST of min gap for each
    tolerance (error bars: their bootstrap confidence half widths), labelled in words with units
    (:func:`tolerance_label`); ``data["gear"]`` (load_mc: the gear in words), where present, is the
    figure's suptitle."""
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
    ax.set_xlabel("min gap over every tooth and the whole turn [µm]  (< 0: interference)")
    ax.set_ylabel(f"samples (of {gap.size})")
    ax.grid(True, ls=":", lw=0.6)
    ax.legend(loc="best", fontsize=8.5)
    gear = data.get("gear")
    ax.set_title(f"Tolerance Monte Carlo: ξ_R = {float(a['x_flex']):.4g}, ξ_G = {float(a['x_circ']):.4g}, "
                 f"w0 = {float(a['w0_mm']):.4g} mm{title_extra}", fontsize=10)
    if gear:
        fig.suptitle(gear, fontsize=10.5)
    info = {"ax": ax, "zero_line": 0.0}
    if sens is not None:
        bx = axes[0, 1]
        names = sens["names"]
        y = np.arange(len(names))
        bx.barh(y - 0.2, sens["S1"], height=0.38, xerr=sens["S1_conf"], color="tab:orange",
                label="first order S1", capsize=2)
        bx.barh(y + 0.2, sens["ST"], height=0.38, xerr=sens["ST_conf"], color="tab:purple",
                label="total ST", capsize=2)
        bx.set_yticks(y, [tolerance_label(n) for n in names])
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
    return _gear_words(inputs["z_flex"], inputs["z_circ"], float(inputs["module_mm"]),
                       float(inputs["pressure_angle_deg"]), float(inputs["ha_flex"]), float(inputs["ha_circ"]),
                       describe_model(inputs["kinematics"], inputs["cam"], float(inputs["cam_offset_mm"] or 0.0)))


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
