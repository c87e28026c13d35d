"""Writers of ``swg export``: the tooth geometry of one design (kernels.profile) as DXF (through ezdxf)
or CSV. Lengths in mm; the drawing's frame is each gear's own (centre at the origin, flexspline tooth 0
and circular spline space 0 on +y, x to the right: MODEL.md's (x, y) = (−r sin θ, r cos θ)); the
deformed flexspline and the neutral curve are in the circular spline frame.

DXF (R2010, header $INSUNITS = 4 (millimetres), $MEASUREMENT = 1 (metric)), layers:

* ``FLEXSPLINE``, ``CIRCULAR_SPLINE``: each gear's whole outline as ONE closed LWPOLYLINE whose
  vertices are the exact involute points (to the chord tolerance) and whose tip lands and root arcs
  are bulge segments (bulge = tan(Δ/4), Δ the arc's included angle, counter-clockwise positive): the
  arcs stay true arcs of the model's radii, the outline is closed by construction (no end points to
  join), and CAD offsets, hatches and wire-EDM paths take it as one profile. (LINE/ARC entities joined
  would need their end points matched by the reader.)
* with a cycle position: ``FLEXSPLINE_DEFORMED``, one open LWPOLYLINE per flexspline tooth (from −π/Z_R
  to +π/Z_R about its axis, arcs sampled to the tolerance: each tooth is placed rigidly by the
  kinematics, and neighbouring teeth need not meet exactly at the root), and ``NEUTRAL_CURVE``, the
  deformed neutral curve as one closed LWPOLYLINE.

CSV: header ``outline,x_mm,y_mm``; ``outline`` is ``flexspline``, ``circular_spline`` (closed outlines,
arcs sampled to the tolerance, the last point the first again), ``flexspline_deformed`` (the Z_R teeth
in order k = 0 … Z_R − 1, each the same number of points, so tooth k is the k-th run of them) and
``neutral_curve`` (closed). Numbers are written with the shortest repr that reads back exactly.
"""
from __future__ import annotations

import csv
import math

import numpy as np

from kernels import profile as P

LAYERS = {"FLEXSPLINE": 5, "CIRCULAR_SPLINE": 1, "FLEXSPLINE_DEFORMED": 3, "NEUTRAL_CURVE": 8}  # ACI colours
CSV_HEADER = ("outline", "x_mm", "y_mm")


def bulge_vertices(pieces) -> list:
    """The vertices (x, y, bulge) of a closed outline (kernels.profile pieces, each starting where the
    one before it ends, the last ending at the first's start): every line point once, and each arc as
    the bulge tan(Δ/4) of the vertex it starts at (Δ = end − start > 0, counter-clockwise). The closing
    segment runs from the last vertex to the first (DXF's closed flag), so the first point is not
    repeated."""
    out = []
    prev = None
    for p in pieces:
        if p.kind == "line":
            pts = p.points[1:] if prev == "line" else p.points
            out.extend([float(x), float(y), 0.0] for x, y in pts)
        else:
            if not out or prev == "arc":
                x, y = p.point(p.start)
                out.append([float(x), float(y), 0.0])
            out[-1][2] = math.tan(0.25 * (p.end - p.start))
        prev = p.kind
    if prev == "line":
        out.pop()                    # the last line ends on the first vertex
    return [tuple(v) for v in out]


def geometry(design, tolerance: float, psi=None) -> dict:
    """Everything an export writes, from kernels.profile: ``flexspline``, ``circular_spline`` (piece
    lists), and with ``psi`` [rad] ``flexspline_deformed`` ((Z_R, n, 2) [mm]) and ``neutral_curve``
    ((n, 2), closed)."""
    out = {"flexspline": P.flexspline_outline(design, tolerance),
           "circular_spline": P.circular_spline_outline(design, tolerance)}
    if psi is not None:
        out["flexspline_deformed"] = P.deformed_flexspline(design, psi, tolerance)
        out["neutral_curve"] = P.neutral_curve(design, psi, tolerance)
    return out


def _lwpolyline(msp, xy, bulge, closed: bool, layer: str):
    """One LWPOLYLINE of vertices ``xy`` (n, 2) [mm] with bulges ``bulge`` (n,) (or None). The vertex
    array is set at once (ezdxf 1.4's add_lwpolyline appends vertex by vertex, a copy each: quadratic)."""
    e = msp.add_lwpolyline([], close=closed, dxfattribs={"layer": layer})
    arr = np.zeros((len(xy), 5))             # x, y, start width, end width, bulge
    arr[:, :2] = xy
    if bulge is not None:
        arr[:, 4] = bulge
    e.lwpoints.set(arr)
    return e


def dxf_document(design, tolerance: float, psi=None):
    """(ezdxf document, counts): the layers of the module docstring; counts per layer of entities and
    vertices."""
    import ezdxf
    geo = geometry(design, tolerance, psi)
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = 4          # millimetres
    doc.header["$MEASUREMENT"] = 1       # metric
    msp = doc.modelspace()
    counts = {}
    for name, colour in LAYERS.items():
        if name in ("FLEXSPLINE_DEFORMED", "NEUTRAL_CURVE") and psi is None:
            continue
        doc.layers.add(name, color=colour)
    for layer, key in (("FLEXSPLINE", "flexspline"), ("CIRCULAR_SPLINE", "circular_spline")):
        verts = np.array(bulge_vertices(geo[key]), dtype=float)
        _lwpolyline(msp, verts[:, :2], verts[:, 2], True, layer)
        counts[layer] = (1, len(verts))
    if psi is not None:
        teeth = geo["flexspline_deformed"]
        for tooth in teeth:
            _lwpolyline(msp, tooth, None, False, "FLEXSPLINE_DEFORMED")
        counts["FLEXSPLINE_DEFORMED"] = (len(teeth), int(teeth.shape[0] * teeth.shape[1]))
        nc = geo["neutral_curve"][:-1]       # closed flag: the first point not repeated
        _lwpolyline(msp, nc, None, True, "NEUTRAL_CURVE")
        counts["NEUTRAL_CURVE"] = (1, len(nc))
    return doc, counts


def write_dxf(fh, design, tolerance: float, psi=None) -> dict:
    """Write the DXF of the module docstring to the text stream ``fh``; the counts per layer
    (entities, vertices)."""
    doc, counts = dxf_document(design, tolerance, psi)
    doc.write(fh)
    return counts


def csv_rows(design, tolerance: float, psi=None):
    """(outline, points (n, 2) [mm]) of the CSV, in file order."""
    geo = geometry(design, tolerance, psi)
    yield "flexspline", P.sample(geo["flexspline"], tolerance)
    yield "circular_spline", P.sample(geo["circular_spline"], tolerance)
    if psi is not None:
        teeth = geo["flexspline_deformed"]
        yield "flexspline_deformed", teeth.reshape(-1, 2)
        yield "neutral_curve", geo["neutral_curve"]


def write_csv(fh, design, tolerance: float, psi=None) -> dict:
    """Write the CSV of the module docstring to the text stream ``fh``; points per outline."""
    w = csv.writer(fh, lineterminator="\n")
    w.writerow(CSV_HEADER)
    counts = {}
    for name, pts in csv_rows(design, tolerance, psi):
        w.writerows((name, repr(float(x)), repr(float(y))) for x, y in pts)
        counts[name] = len(pts)
    return counts
