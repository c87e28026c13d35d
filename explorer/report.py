"""The one-page design report of ``swg report``: a matplotlib Figure of an A4 portrait page
(8.27 × 11.69 in) that a design review reads, written as PDF (matplotlib's PDF backend) or as one
self-contained HTML file (the page as an embedded PNG plus its tables as HTML text).

The page, top to bottom: the title (the gear, :func:`explorer.plots.gear_words`, and the verdict of
``swg check``); every input (gear, wave generator and kinematics, cam, evaluation margins and
thresholds, rim thickness and Young's modulus, constraints) beside the table of ``swg check`` (the
minima with their ψ, backlash in µm and arcmin, engaged teeth, radial clearances, radii); the
clearance curve over ψ (:func:`explorer.plots.clearance_axes`); the mesh picture at the closest
approach (:func:`explorer.plots.mesh_axes`); the tooth-strength checks (tip lands, root thickness,
rim strain and stress, each limit met or not) beside, with a ``swg mc`` file, P(interference) with its
interval and the Sobol' sensitivity bars; the footer with the program's version, the model version,
the date (ISO) and the backend.

Units as in ``swg check``: clearances and backlash in µm, angles in degrees, radii, tip lands and
thicknesses in mm (and in units of the module, ``m``), stress in MPa. Every number is printed with the
digits ``swg check`` prints (:func:`explorer.verdicts.num`).
"""
from __future__ import annotations

import base64
import datetime
import html
import io
import math

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from kernels import model as M  # noqa: E402

from . import plots  # noqa: E402
from .verdicts import model_words, num, strength_verdict_line, verdict_line  # noqa: E402
from .version import __version__  # noqa: E402

A4_IN = (8.27, 11.69)           # A4 portrait [in]
FONT = 6.6                      # table text [pt]
VERDICT_COLOURS = {"interferes": "#b00020", "within_margin": "#b86e00", "clear": "#1b7a2e"}


# --------------------------------------------------------------------------- the tables (rows of text)

def _g(x) -> str:
    return format(float(x), "g")


def input_rows(design: M.Design, opts, result: dict, source: str = "") -> list:
    """Every input of the report as (section, name, value) rows: lengths in mm, angles in degrees,
    margins and thresholds in µm. ``source`` says where the design came from (empty: the options)."""
    d = design
    r_m = M.neutral_radius(d)
    harm = ", ".join(f"{int(n)}: {_g(a)} / {_g(b)} mm" for n, a, b in d.harmonics) or "none"
    rows = [
        ("gear", "teeth Z_R / Z_G", f"{int(d.z_flex)} / {int(d.z_circ)}"),
        ("gear", "module m", f"{_g(d.module)} mm"),
        ("gear", "pressure angle α0", f"{math.degrees(float(d.pressure_angle)):.6g}°"),
        ("gear", "profile shift ξ_R / ξ_G", f"{_g(d.x_flex)} / {_g(d.x_circ)}"),
        ("gear", "addendum h_a* (flex / circ)", f"{_g(d.ha_flex)} / {_g(d.ha_circ)}"),
        ("gear", "tip clearance c* (flex / circ)", f"{_g(d.c_flex)} / {_g(d.c_circ)}"),
        ("wave generator", "waves n_w", f"{int(d.waves)}"),
        ("wave generator", "radial deformation w0", f"{float(d.w0):.6g} mm"),
        ("wave generator", "harmonics N: a / b", harm),
        ("wave generator", "neutral radius r_m", f"{float(r_m):.4f} mm" + (" (r_R)" if d.neutral_radius is None else "")),
        ("wave generator", "kinematics, cam", model_words(result)),
        ("evaluation", "ψ samples", f"{result['psi_samples']} over [{result['psi_range_deg'][0]:.1f}°, "
                                    f"{result['psi_range_deg'][1]:.1f}°]"),
        ("evaluation", "margin (h_RG, h_GR, gap)", f"{_g(result['margin_um'])} µm"),
        ("evaluation", "engaged thresholds", ", ".join(f"{_g(e['threshold_um'])}" for e in result["engaged"]) + " µm"),
        ("evaluation", "backend", f"{result['backend']} ({result['device']}, {result['precision']})"),
        ("strength", "rim thickness t", "not given" if result["rim_thickness_mm"] is None
         else f"{_g(result['rim_thickness_mm'])} mm"),
        ("strength", "Young's modulus E", "not given" if result["youngs_modulus_gpa"] is None
         else f"{_g(result['youngs_modulus_gpa'])} GPa"),
    ]
    c = result["constraints"]
    limits = [("min tip land", "min_tip_land_m", " m"), ("min root thickness", "min_root_thickness_m", " m"),
              ("max rim strain", "max_rim_strain", ""), ("max rim stress", "max_rim_stress_mpa", " MPa")]
    given = [(w, f"{_g(c[k])}{u}") for w, k, u in limits if k in c]
    rows += [("constraints", w, v) for w, v in given] or [("constraints", "limits", "none given")]
    if source:
        rows.append(("design", "taken from", source))
    return rows


def check_rows(r: dict) -> list:
    """The table of ``swg check`` as (metric, value, at ψ) rows (µm, arcmin, degrees, mm)."""
    um = lambda k: num(r[k], 3) + " µm"
    deg = lambda k: num(r[k], 3) + "°"
    rows = [
        ("min h_RG  flexspline tip → circ. spline", um("min_h_rg_um"), deg("psi_h_rg_deg")),
        ("min h_GR  circ. spline tip → flexspline", um("min_h_gr_um"), deg("psi_h_gr_deg")),
        ("min gap   whole outlines", um("min_gap_um"), deg("psi_gap_deg")),
        ("backlash at ψ = 0 (left + right flank)", um("backlash_um"), ""),
        ("  as output rotation", num(r["backlash_arcmin"], 3) + " arcmin", ""),
    ]
    rows += [(f"engaged teeth (gap < {_g(e['threshold_um'])} µm)", num(e["teeth"], 2), "")
             for e in r["engaged"]]
    rows += [
        ("radial clearance, major axis, tip", um("radial_major_tip_um"), ""),
        ("radial clearance, major axis, root", um("radial_major_root_um"), ""),
        ("radial clearance, minor axis, tip", um("radial_minor_tip_um"), ""),
    ]
    rad = r["radii_mm"]
    rows += [
        ("radii flexspline: ref. / tip / root", f"{rad['flex_reference']:.4f} / {rad['flex_tip']:.4f} / "
                                                f"{rad['flex_root']:.4f} mm", ""),
        ("radii circ. spline: ref. / tip / root", f"{rad['circ_reference']:.4f} / {rad['circ_tip']:.4f} / "
                                                  f"{rad['circ_root']:.4f} mm", ""),
    ]
    return rows


def strength_rows(r: dict) -> list:
    """The tooth-strength checks as (check, value, limit, status) rows; status ``met`` / ``NOT MET``
    when a limit is given (the comparison of :class:`explorer.constraints.Constraints`: a lower limit
    is met when value ≥ limit, an upper one when value ≤ limit), ``–`` otherwise."""
    c = r["constraints"]

    def status(v, key, lower):
        if key not in c:
            return "", "–"
        ok = (v >= c[key]) if lower else (v <= c[key])
        return ("≥ " if lower else "≤ ") + _g(c[key]), ("met" if ok else "NOT MET")

    rows = []
    for who, k in (("tip land, flexspline", "tip_land_flex"), ("tip land, circular spline", "tip_land_circ")):
        lim, st = status(r[f"{k}_m"], "min_tip_land_m", True)
        rows.append((who, f"{num(r[f'{k}_mm'], 4)} mm = {num(r[f'{k}_m'], 3)} m", lim + (" m" if lim else ""), st))
    lim, st = status(r["root_thickness_flex_m"], "min_root_thickness_m", True)
    rows.append(("root thickness, flexspline (chordal)",
                 f"{num(r['root_thickness_flex_mm'], 4)} mm = {num(r['root_thickness_flex_m'], 3)} m",
                 lim + (" m" if lim else ""), st))
    if r["rim_strain"] is not None:
        lim, st = status(r["rim_strain"], "max_rim_strain", False)
        rows.append((f"rim bending strain (t = {_g(r['rim_thickness_mm'])} mm), peak", num(r["rim_strain"], 6), lim, st))
        rows.append((f"  outer fibre, largest (at ψ {num(r['psi_rim_strain_max_deg'], 1)}°)", num(r["rim_strain_max"], 6), "", ""))
        rows.append((f"  outer fibre, smallest (at ψ {num(r['psi_rim_strain_min_deg'], 1)}°)", num(r["rim_strain_min"], 6), "", ""))
    else:
        rows.append(("rim bending strain", "needs --rim-thickness", "", "–"))
    if r["rim_stress_mpa"] is not None:
        lim, st = status(r["rim_stress_mpa"], "max_rim_stress_mpa", False)
        rows.append((f"rim bending stress (E = {_g(r['youngs_modulus_gpa'])} GPa), peak",
                     f"{num(r['rim_stress_mpa'], 2)} MPa", lim + (" MPa" if lim else ""), st))
    else:
        rows.append(("rim bending stress", "needs --youngs-modulus", "", "–"))
    for e in r["engaged_near_min_list"]:
        rows.append((f"teeth within {_g(e['threshold_um'])} µm of closest approach", num(e["teeth"], 2), "", ""))
    return rows


def mc_rows(mc: dict, path: str, index: int) -> list:
    """A ``swg mc`` design (explorer.mcstore.load_design) as (name, value) rows: P(interference) with
    its Wilson interval, samples, nominal min gap [µm], P(infeasible)."""
    a = mc["attrs"]
    conf = f"{mc['confidence'] * 100:g} %"
    rows = [
        ("P(interference)", f"{float(a['p_interference']):.4f}  [{float(a['p_interference_low']):.4f}, "
                            f"{float(a['p_interference_high']):.4f}] ({conf} Wilson)"),
        ("samples (interfering)", f"{int(a['samples'])} ({int(a.get('interfering', round(float(a['p_interference']) * int(a['samples']))))})"),
        ("nominal min gap", f"{float(a['nominal_min_gap']):.3f} µm"),
    ]
    if "p_infeasible" in a:
        rows.append(("P(infeasible: margin or limits)",
                     f"{float(a['p_infeasible']):.4f}  [{float(a.get('p_infeasible_low', math.nan)):.4f}, "
                     f"{float(a.get('p_infeasible_high', math.nan)):.4f}]"))
    rows.append(("file, design", f"{path}, design {index} (ξ_R {float(a['x_flex']):.4g}, ξ_G {float(a['x_circ']):.4g}, "
                                 f"w0 {float(a['w0_mm']):.4g} mm)"))
    return rows


def verdict_text(r: dict) -> str:
    """The verdict of ``swg check`` (:func:`explorer.verdicts.verdict_line`) and, when some
    limit is given, its strength verdict."""
    text = "verdict: " + verdict_line(r)
    if len(r.get("constraints", {})) > 2:
        text += "   ·  " + strength_verdict_line(r).strip()
    return text


def footer_text(r: dict, today: str) -> str:
    """The program's version, the model version, the date and the backend."""
    return (f"swg {__version__} · model {M.MODEL_VERSION} · {today} · computed by {r['backend']} "
            f"({r['device']}, {r['precision']}); clearance curve and mesh by the float64 NumPy reference")


# --------------------------------------------------------------------------- drawing

def _table(ax, rows, cols, header=None, fontsize=FONT, section=None, colour=None, min_lines=0):
    """Rows of text on ``ax`` (its axes hidden): ``cols`` the x of each column (axes fraction; a
    negative x aligns the column right at -x). ``section``: index of a column whose change starts a
    bold section line (drawn once, not repeated). ``colour(row) -> colour or None`` per row. The
    lines share the axes' height, ``min_lines`` lines at least. Returns the lines drawn."""
    ax.set_axis_off()
    lines = []
    if header:
        lines.append(("header", header))
    last = None
    for row in rows:
        if section is not None and row[section] != last:
            lines.append(("section", row[section]))
            last = row[section]
        lines.append(("row", [x for i, x in enumerate(row) if i != section]))
    h = 1.0 / max(len(lines), min_lines, 1)
    for n, (kind, content) in enumerate(lines):
        y = 1.0 - (n + 0.5) * h
        if kind == "section":
            ax.text(0.0, y, content, fontsize=fontsize, fontweight="bold", va="center", transform=ax.transAxes)
            continue
        if kind == "row" and n % 2 == 0:
            ax.axhspan(y - h / 2, y + h / 2, xmin=0, xmax=1, color="0.94", lw=0, zorder=0)
        c = colour(content) if (colour and kind == "row") else None
        for x, text in zip(cols, content):
            ax.text(abs(x), y, text, fontsize=fontsize, va="center", ha="right" if x < 0 else "left",
                    transform=ax.transAxes, fontweight="bold" if kind == "header" else "normal",
                    color=c or "k")
    ax.set_ylim(0, 1)
    return lines


def _fit(fig, text, width: float, smallest: float) -> bool:
    """Shrink ``text`` (a figure text) in 0.2 pt steps down to ``smallest`` pt until it is no wider
    than ``width`` (a fraction of the page width); whether it fits."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    canvas = fig.canvas if hasattr(fig.canvas, "get_renderer") else FigureCanvasAgg(fig)
    renderer = canvas.get_renderer()
    limit = width * fig.bbox.width
    while text.get_window_extent(renderer).width > limit:
        if text.get_fontsize() - 0.2 < smallest:
            return False
        text.set_fontsize(text.get_fontsize() - 0.2)
    return True


def _heading(fig, x, y, text):
    fig.text(x, y, text, fontsize=8.5, fontweight="bold", va="bottom", color="0.15")


def report_figure(design: M.Design, opts, result: dict, mc: dict | None = None, mc_path: str = "",
                  mc_index: int = 0, source: str = "", today: str | None = None):
    """The A4 page (a matplotlib Figure, 8.27 × 11.69 in) of one design: ``result`` is
    :func:`explorer.commands.check.run_check` of ``design`` with ``opts``; ``mc`` a design of a swg mc
    file (explorer.mcstore.load_design) or None. Returns (figure, info): info holds ``tables`` (name →
    rows, the HTML's text), ``title``, ``verdict``, ``footer``, ``today`` and what the clearance and
    mesh helpers returned."""
    today = today or datetime.date.today().isoformat()
    fig = Figure(figsize=A4_IN)
    gear = plots.gear_words(design)
    verdict = verdict_text(result)
    title = "Strain wave gear design report"
    fig.text(0.04, 0.975, title, fontsize=13, fontweight="bold", va="top")
    fig.text(0.96, 0.975, today, fontsize=8, va="top", ha="right", color="0.3")
    _fit(fig, fig.text(0.04, 0.952, gear, fontsize=7.6, va="top"), 0.92, 5.0)
    _fit(fig, fig.text(0.04, 0.933, f"ξ_R = {_g(design.x_flex)}, ξ_G = {_g(design.x_circ)}, "
                       f"w0 = {float(design.w0):.6g} mm" + (f"  —  {source}" if source else ""), fontsize=7.6,
                       va="top"), 0.92, 5.0)
    _fit(fig, fig.text(0.04, 0.913, "verdict: " + verdict_line(result), fontsize=8.4, fontweight="bold",
                       va="top", color=VERDICT_COLOURS.get(result["verdict"], "k")), 0.92, 5.5)
    if len(result.get("constraints", {})) > 2:          # some limit given: the strength verdict under it
        v = result["constraints"]["violations"]
        t = fig.text(0.04, 0.897, strength_verdict_line(result).strip(), fontsize=7.6, fontweight="bold",
                     va="top", color=VERDICT_COLOURS["interferes" if v else "clear"])
        if not _fit(fig, t, 0.92, 6.0):                 # the reasons are in the strength table too
            t.set_text(f"strength: FAILS ({len(v)} limits not met: see Tooth strength)")
            _fit(fig, t, 0.92, 6.0)

    # inputs | swg check
    tables = {"inputs": input_rows(design, opts, result, source), "check": check_rows(result),
              "strength": strength_rows(result)}
    _heading(fig, 0.04, 0.874, "Inputs")
    ax_in = fig.add_axes([0.04, 0.662, 0.40, 0.21])
    n_in = len(_table(ax_in, tables["inputs"], [0.03, 0.50], section=0))
    _heading(fig, 0.47, 0.874, "Clearance (swg check)")
    ax_ck = fig.add_axes([0.47, 0.662, 0.49, 0.21])
    _table(ax_ck, tables["check"], [0.0, -0.80, -1.0], header=("metric", "value", "at ψ"), min_lines=n_in)

    # clearance curve over ψ
    threshold = float(result["engaged"][0]["threshold_um"])
    ax_c = fig.add_axes([0.09, 0.475, 0.87, 0.155])
    clear_info = plots.clearance_axes(ax_c, design, result["psi_samples"], threshold)
    ax_c.set_title("Clearance over one engagement", fontsize=8.5, loc="left", fontweight="bold")
    _small(ax_c)

    # mesh picture at the closest approach (left) | tooth strength, Monte Carlo (right)
    ax_m = fig.add_axes([0.09, 0.16, 0.36, 0.255])
    mesh_info = plots.mesh_axes(ax_m, design, None, result["psi_samples"])
    ax_m.set_title("Mesh at the closest approach", fontsize=8.5, loc="left", fontweight="bold", pad=14)
    leg = ax_m.get_legend()
    if leg is not None:                 # under the picture, one column
        handles = getattr(leg, "legend_handles", None) or getattr(leg, "legendHandles", [])
        ax_m.legend(handles, [t.get_text() for t in leg.get_texts()], loc="upper left",
                    bbox_to_anchor=(-0.2, -0.13), fontsize=5.4, framealpha=0.9, ncol=1)
    _small(ax_m)
    for t in ax_m.texts:
        t.set_fontsize(6.5)
    inset = mesh_info.get("inset")
    if inset is not None:
        inset.title.set_fontsize(5.5)
        inset.tick_params(labelsize=5)

    _heading(fig, 0.52, 0.415, "Tooth strength")
    ax_s = fig.add_axes([0.52, 0.255, 0.44, 0.158])
    st_colour = lambda row: "#b00020" if row[-1] == "NOT MET" else ("#1b7a2e" if row[-1] == "met" else None)
    _table(ax_s, tables["strength"], [0.0, -0.76, 0.785, 0.935], header=("check", "value", "limit", ""),
           fontsize=6.0, colour=st_colour)
    _heading(fig, 0.52, 0.225, "Tolerance Monte Carlo")
    mc_info = None
    if mc is None:
        fig.text(0.52, 0.215, "not given (swg report … --mc RESULTS-mc.h5)", fontsize=FONT, va="top", color="0.35")
    else:
        tables["mc"] = mc_rows(mc, mc_path, mc_index)
        a = mc["attrs"]
        conf = f"{mc['confidence'] * 100:g} %"
        p_text = (f"P(interference) = {float(a['p_interference']):.4f}  [{float(a['p_interference_low']):.4f}, "
                  f"{float(a['p_interference_high']):.4f}] ({conf} Wilson)")
        fig.text(0.52, 0.215, p_text, fontsize=7.0, va="top", fontweight="bold")
        fig.text(0.52, 0.200, f"{int(a['samples'])} samples, {int(a.get('interfering', 0))} interfering; "
                 f"nominal min gap {float(a['nominal_min_gap']):.3f} µm", fontsize=FONT, va="top")
        fig.text(0.52, 0.187, f"{mc_path}, design {mc_index}", fontsize=5.6, va="top", color="0.35")
        sens = mc["sensitivity"]
        if sens is not None:
            bx = fig.add_axes([0.67, 0.06, 0.29, 0.095])
            y = np.arange(len(sens["names"]))
            bx.barh(y - 0.2, sens["S1"], height=0.38, xerr=sens["S1_conf"], color="tab:orange",
                    label="first order S1", capsize=1.5, error_kw={"lw": 0.6})
            bx.barh(y + 0.2, sens["ST"], height=0.38, xerr=sens["ST_conf"], color="tab:purple",
                    label="total ST", capsize=1.5, error_kw={"lw": 0.6})
            bx.set_yticks(y, [plots.tolerance_label(n) for n in sens["names"]], fontsize=5)
            bx.invert_yaxis()
            bx.axvline(0.0, color="k", lw=0.6)
            bx.set_xlabel("Sobol' index of min gap [–]", fontsize=6)
            bx.legend(fontsize=5.5, loc="lower right")
            bx.set_title(f"sensitivity of min gap ({sens['base_samples']} base samples, ± {conf})", fontsize=6.2)
            bx.grid(True, axis="x", ls=":", lw=0.5)
            _small(bx, 5.5)
            tables["sensitivity"] = [(n, f"{s1:.3f} ± {c1:.3f}", f"{s_t:.3f} ± {ct:.3f}") for n, s1, c1, s_t, ct in
                                     zip(sens["names"], sens["S1"], sens["S1_conf"], sens["ST"], sens["ST_conf"])]
            mc_info = bx
        else:
            fig.text(0.52, 0.17, "no sensitivity in the file", fontsize=FONT, va="top", color="0.35")
    footer = footer_text(result, today)
    fig.text(0.04, 0.018, footer, fontsize=6.0, va="bottom", color="0.3")
    fig.text(0.96, 0.018, "page 1 of 1", fontsize=6.0, va="bottom", ha="right", color="0.3")
    info = {"tables": tables, "title": title, "gear": gear, "verdict": verdict, "footer": footer,
            "today": today, "clearance": clear_info, "mesh": mesh_info, "sensitivity": mc_info}
    return fig, info


def _small(ax, size=6.5):
    """Tick labels, axis labels and legend of a panel at report size."""
    ax.tick_params(labelsize=size)
    ax.xaxis.label.set_size(size + 0.5)
    ax.yaxis.label.set_size(size + 0.5)
    leg = ax.get_legend()
    if leg is not None:
        for t in leg.get_texts():
            t.set_fontsize(size - 0.5)


def page_texts(fig) -> str:
    """Every text of the figure (titles, tables, labels, legends), one per line: what the page says."""
    from matplotlib.text import Text
    return "\n".join(t.get_text() for t in fig.findobj(Text) if t.get_text())


# --------------------------------------------------------------------------- writing

def write_pdf(fig, fh) -> None:
    """The page as a one-page PDF (matplotlib's PDF backend) into the binary file ``fh``."""
    fig.savefig(fh, format="pdf")


def png_bytes(fig, dpi: int = 150) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, facecolor="white")
    return buf.getvalue()


def _html_table(rows, header=None) -> str:
    e = lambda x: html.escape(str(x))
    out = ["<table>"]
    if header:
        out.append("<tr>" + "".join(f"<th>{e(h)}</th>" for h in header) + "</tr>")
    for row in rows:
        out.append("<tr>" + "".join(f"<td>{e(x)}</td>" for x in row) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


_HEADERS = {"inputs": ("section", "input", "value"), "check": ("metric", "value", "at ψ"),
            "strength": ("check", "value", "limit", "status"), "mc": ("Monte Carlo", "value"),
            "sensitivity": ("tolerance", "S1", "ST")}
_NAMES = {"inputs": "Inputs", "check": "Clearance (swg check)", "strength": "Tooth strength",
          "mc": "Tolerance Monte Carlo", "sensitivity": "Sensitivity (Sobol' indices of min gap)"}


def write_html(fig, info: dict, fh) -> None:
    """One self-contained HTML file into the binary file ``fh``: the page as a PNG in base64 and its
    tables, verdict and footer as HTML text (UTF-8)."""
    e = html.escape
    img = base64.b64encode(png_bytes(fig)).decode("ascii")
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{e(info['title'])} — {e(info['gear'])}</title>",
        "<style>body{font-family:sans-serif;max-width:60em;margin:1em auto;color:#111}"
        "table{border-collapse:collapse;margin:.4em 0 1.2em}td,th{border:1px solid #ccc;padding:2px 8px;"
        "text-align:left;font-size:90%}th{background:#eee}img{width:100%;border:1px solid #ccc}"
        ".v{font-weight:bold}</style></head><body>",
        f"<h1>{e(info['title'])}</h1>", f"<p>{e(info['gear'])}</p>",
        f"<p class=\"v\">{e(info['verdict'])}</p>",
        f'<img alt="the report page" src="data:image/png;base64,{img}">',
    ]
    for key in ("inputs", "check", "strength", "mc", "sensitivity"):
        if key in info["tables"]:
            parts += [f"<h2>{_NAMES[key]}</h2>", _html_table(info["tables"][key], _HEADERS[key])]
    parts += [f"<p><small>{e(info['footer'])}</small></p>", "</body></html>", ""]
    fh.write("\n".join(parts).encode("utf-8"))
