"""kernels.outline: the outlines that ``swg plot mesh`` draws are the reference's, checked against
computations made another way.

* The shapes (gear frames): tests/polygon_reference.py's dense polygons (MODEL.md §1 with a Cartesian
  involute; it imports nothing of ``kernels``): every vertex of ours lies on them, theirs lie within our
  chord error of ours, and both run between the same end points.
* The placement (circular spline frame): at ψ = 0 tooth 0 stands on the major axis, w0 out from its
  place on the undeformed rim (MODEL.md §2, by hand); at every ψ where the bodies are apart, the
  distance between the two placed polylines (shapely) is the gap the reference computes.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

import polygon_reference as P
from kernels import model as M
from kernels import outline as O
from kernels import reference as R

# (z_flex, z_circ, module, pressure angle [deg], ξ_R, ξ_G, w0 [mm]): the README's example; a small
# tooth count whose base circle lies above the root circle (radial lines below the flanks); 25°
# with negative profile shifts; three waves
CASES = [(200, 202, 0.2, 20.0, 0.3, 0.7, 0.2), (36, 38, 1.0, 20.0, 0.0, 0.3, 1.0),
         (100, 102, 0.5, 25.0, -0.2, -0.1, 0.45), (120, 123, 0.3, 20.0, 0.5, 0.9, 0.45)]
DENSE = O.Sampling(flank=1000, flex_tip=300, flex_root=500, circ_root=300, circ_tip=300)   # chords < 1e-7 mm


def _design(case):
    zr, zg, m, a0, xr, xg, w0 = case
    return M.Design(z_flex=zr, z_circ=zg, module=m, pressure_angle=math.radians(a0), x_flex=xr,
                    x_circ=xg, w0=w0, waves=zg - zr)


def _des(case):
    zr, zg, m, a0, xr, xg, w0 = case
    return dict(z_flex=zr, z_circ=zg, module=m, pressure_angle=math.radians(a0), x_flex=xr, x_circ=xg,
                w0=w0, waves=zg - zr)


def _distances(points, polyline):
    """Distance [mm] of each point to a polyline (shapely, through a search tree over its segments)."""
    tree = shapely.STRtree(shapely.linestrings(np.stack([polyline[:-1], polyline[1:]], axis=1)))
    _, dist = tree.query_nearest(shapely.points(points), return_distance=True, all_matches=False)
    return dist


@pytest.mark.parametrize("case", CASES)
def test_shapes_are_those_of_the_independent_polygons(case, monkeypatch):
    monkeypatch.setattr(P, "N_FLANK", 20000)          # denser than its clearances need: chords < 1e-8 mm
    monkeypatch.setattr(P, "N_ARC", 4000)
    ours_f, ours_c = O.flex_outline(_design(case)), O.circ_outline(_design(case))
    pts, _, own = P.flex_outline(_des(case))
    ref_f = pts[own]                                 # tooth 0, root arcs out to ± half a pitch
    ref_c, _ = P.circ_outline(_des(case), spaces=range(-1, 2))
    for ours, ref in ((ours_f, ref_f), (ours_c, ref_c)):
        assert np.abs(ours[0] - ref[0]).max() < 1e-9 and np.abs(ours[-1] - ref[-1]).max() < 1e-9
        assert _distances(ours, ref).max() < 1e-8       # our vertices on the dense outline
        assert _distances(ref, ours).max() < 1e-3       # and theirs within our chord error
        assert np.all(np.hypot(*np.diff(ours, axis=0).T) > 0)     # no point twice in a row
    g = M.geometry(_design(case))
    r = np.hypot(*ours_f.T)
    assert r.max() == pytest.approx(float(g.r_ar), abs=1e-12) and r.min() == pytest.approx(float(g.r_fr), abs=1e-12)


@pytest.mark.parametrize("case", CASES)
def test_at_psi_zero_tooth_0_stands_w0_out_on_the_major_axis(case):
    d = _design(case)
    placed = O.outline_polylines(d, [0.0])["flex"][0]
    assert np.abs(placed - (O.flex_outline(d) + [0.0, case[6]])).max() < 1e-9


@pytest.mark.parametrize("case", CASES)
def test_the_placed_outlines_are_the_reference_gap_apart(case):
    d = _design(case)
    psi = np.linspace(-0.4, 0.4, 7) * M.cycle_period(d)
    lines = O.outline_polylines(d, psi, DENSE)
    gap = R.curves(d, psi)["gap"][0]
    circ = lines["circ"]
    apart = 0
    for q, v in zip(lines["flex"], gap):
        if v > 1e-6:                                 # apart (an overlap has no distance to compare)
            # two polylines apart: their closest pair of points has a vertex of one of them
            dist = min(_distances(q, circ).min(), _distances(circ, q).min())
            assert dist == pytest.approx(v, abs=2e-7)
            apart += 1
    assert apart >= 3


def test_one_design_only():
    d = M.stack_designs([_design(CASES[0]), _design(CASES[0]).with_(x_flex=0.4)])
    with pytest.raises(ValueError, match="one design"):
        O.flex_outline(d)
