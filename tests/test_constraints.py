"""explorer/constraints.py: the masks and reasons of Constraints.check on hand-made metrics (lengths in
mm, limits in units of the module m, strain dimensionless, stress in MPa), and validate's errors naming
the option."""
from __future__ import annotations

import math

import numpy as np
import pytest

from explorer.commands.options import CONSTRAINT_OPTIONS
from explorer.constraints import Constraints
from explorer.errors import UsageError

# five designs at m = 0.5 mm; lands and root thickness in mm (÷ 0.5 for units of m: exact in binary)
METRICS = {
    "tip_land_flex": np.array([0.25, 0.125, 0.0625, 0.25, -0.01]),       # 0.5, 0.25, 0.125, 0.5, −0.02 m
    "tip_land_circ": np.array([0.25, 0.25, 0.25, 0.0625, 0.25]),         # 0.5, 0.5, 0.5, 0.125, 0.5 m
    "root_thickness_flex": np.array([1.0, 1.0, 0.25, 1.0, 1.0]),         # 2, 2, 0.5, 2, 2 m
    "rim_strain": np.array([1e-3, 2e-3, 2.5e-3, 1e-3, 3e-3]),
    "rim_stress": np.array([206.0, 412.0, 515.0, 206.0, 618.0]),         # E = 206 GPa
}


def test_no_limits_accepts_everything():
    c = Constraints()
    assert not c.any
    ok, why = c.check(0.5, METRICS)
    assert ok.tolist() == [True] * 5 and why == [[]] * 5


def test_tip_land_limit_checks_both_teeth_and_a_limit_met_exactly_passes():
    c = Constraints(min_tip_land_m=0.25)
    assert c.any
    ok, why = c.check(0.5, METRICS)
    # design 1: flex land exactly 0.25 m (not below); 2: flex 0.125 m; 3: circ 0.125 m; 4: flex −0.02 m
    assert ok.tolist() == [True, True, False, False, False]
    assert why[0] == [] and why[1] == []
    assert why[2] == ["flexspline tip land 0.125 m < 0.25 m"]
    assert why[3] == ["circular spline tip land 0.125 m < 0.25 m"]
    assert why[4] == ["flexspline tip land -0.02 m < 0.25 m"]


def test_root_thickness_limit():
    ok, why = Constraints(min_root_thickness_m=1.0).check(0.5, METRICS)
    assert ok.tolist() == [True, True, False, True, True]
    assert why[2] == ["flexspline root thickness 0.5 m < 1 m"]


def test_rim_strain_and_stress_limits():
    ok, why = Constraints(max_rim_strain=2e-3).check(0.5, METRICS)
    assert ok.tolist() == [True, True, False, True, False]          # 2e-3 itself is allowed
    assert why[2] == ["rim strain 0.0025 > 0.002"] and why[4] == ["rim strain 0.003 > 0.002"]
    ok, why = Constraints(max_rim_stress_mpa=500.0).check(0.5, METRICS)
    assert ok.tolist() == [True, True, False, True, False]
    assert why[2] == ["rim stress 515 MPa > 500 MPa"] and why[4] == ["rim stress 618 MPa > 500 MPa"]


def test_every_violation_is_listed_in_order_and_the_mask_is_their_union():
    c = Constraints(min_tip_land_m=0.3, min_root_thickness_m=1.0, max_rim_strain=2e-3, max_rim_stress_mpa=500.0)
    ok, why = c.check(0.5, METRICS)
    assert why[2] == ["flexspline tip land 0.125 m < 0.3 m", "flexspline root thickness 0.5 m < 1 m",
                      "rim strain 0.0025 > 0.002", "rim stress 515 MPa > 500 MPa"]
    assert why[1] == ["flexspline tip land 0.25 m < 0.3 m"]
    assert why[3] == ["circular spline tip land 0.125 m < 0.3 m"]
    assert why[4] == ["flexspline tip land -0.02 m < 0.3 m", "rim strain 0.003 > 0.002",
                      "rim stress 618 MPa > 500 MPa"]
    assert why[0] == []
    # the mask: each limit alone, combined
    single = [Constraints(min_tip_land_m=0.3), Constraints(min_root_thickness_m=1.0),
              Constraints(max_rim_strain=2e-3), Constraints(max_rim_stress_mpa=500.0)]
    union = np.logical_and.reduce([s.check(0.5, METRICS)[0] for s in single])
    assert ok.tolist() == union.tolist() == [True, False, False, False, False]
    assert all((len(w) == 0) == o for w, o in zip(why, ok))


def test_the_module_scales_the_lengths():
    # the same lands in mm are 0.5 m at m = 0.5 and 0.25 m at m = 1: the latter fails a limit of 0.3 m
    m = {"tip_land_flex": np.array([0.25]), "tip_land_circ": np.array([0.25])}
    c = Constraints(min_tip_land_m=0.3)
    assert c.check(0.5, m)[0].tolist() == [True]
    ok, why = c.check(1.0, m)
    assert ok.tolist() == [False]
    assert why == [["flexspline tip land 0.25 m < 0.3 m", "circular spline tip land 0.25 m < 0.3 m"]]
    # a batch's module as an array (one module for the batch, as a study has)
    ok, _ = Constraints(min_tip_land_m=0.25).check(np.full(5, 0.5), METRICS)
    assert ok.tolist() == [True, True, False, False, False]


def test_scalar_metrics_are_one_design():
    ok, why = Constraints(max_rim_strain=1e-3).check(0.2, {"rim_strain": 1.5e-3})
    assert ok.tolist() == [False] and why == [["rim strain 0.0015 > 0.001"]]


@pytest.mark.parametrize("field", ["min_tip_land_m", "min_root_thickness_m", "max_rim_strain",
                                   "max_rim_stress_mpa"])
@pytest.mark.parametrize("bad", [0.0, -0.1, math.nan, math.inf, -math.inf, "0.2", None])
def test_validate_names_the_option_of_a_bad_limit(field, bad):
    c = Constraints(**{field: bad})
    if bad is None:                           # not given: not checked
        c.validate(CONSTRAINT_OPTIONS, rim_thickness=0.5, youngs_modulus_gpa=206.0)
        return
    with pytest.raises(UsageError) as e:
        c.validate(CONSTRAINT_OPTIONS, rim_thickness=0.5, youngs_modulus_gpa=206.0)
    assert e.value.param == CONSTRAINT_OPTIONS[field]
    assert str(e.value).startswith(CONSTRAINT_OPTIONS[field] + ": must be a number > 0")
    assert "\n" not in str(e.value)
    # without a name map, the field's own name (a study key)
    with pytest.raises(UsageError) as e:
        c.validate(None, rim_thickness=0.5, youngs_modulus_gpa=206.0)
    assert e.value.param == field


def test_validate_rim_limits_need_their_inputs():
    with pytest.raises(UsageError) as e:
        Constraints(max_rim_strain=2e-3).validate(CONSTRAINT_OPTIONS)
    assert e.value.param == "--max-rim-strain" and "rim thickness" in str(e.value)
    Constraints(max_rim_strain=2e-3).validate(CONSTRAINT_OPTIONS, rim_thickness=0.5)
    for t, e_gpa in ((None, None), (0.5, None), (None, 206.0)):
        with pytest.raises(UsageError) as e:
            Constraints(max_rim_stress_mpa=500.0).validate(CONSTRAINT_OPTIONS, t, e_gpa)
        assert e.value.param == "--max-rim-stress" and "Young's modulus" in str(e.value)
    Constraints(max_rim_stress_mpa=500.0).validate(CONSTRAINT_OPTIONS, 0.5, 206.0)
    # the geometric limits need nothing
    Constraints(min_tip_land_m=0.2, min_root_thickness_m=1.5).validate(CONSTRAINT_OPTIONS)
    # names of a study file: the key path the map gives
    with pytest.raises(UsageError) as e:
        Constraints(max_rim_strain=2e-3).validate({"max_rim_strain": "constraints.max_rim_strain"})
    assert e.value.param == "constraints.max_rim_strain"


def test_valid_limits_pass():
    Constraints(min_tip_land_m=0.25, min_root_thickness_m=1, max_rim_strain=np.float64(2e-3),
                max_rim_stress_mpa=500).validate(CONSTRAINT_OPTIONS, 0.5, 206.0)


@pytest.mark.parametrize("t, e, name, words", [
    (0.0, None, "T", "must be > 0 mm (got 0)"), (-0.5, None, "T", "must be > 0 mm (got -0.5)"),
    (0.5, 0.0, "E", "must be > 0 GPa (got 0)"), (None, 206.0, "E", "needs T (the strain it multiplies)")])
def test_the_rim_inputs_rules_name_the_callers_parameter(t, e, name, words):
    """One set of rules for the CLI options and the study keys (check_rim_inputs), each failure raised
    as the caller's exception naming the caller's name for the input."""
    from explorer.constraints import check_rim_inputs
    with pytest.raises(UsageError) as err:
        check_rim_inputs(t, e, ("T", "E"), UsageError)
    assert err.value.param == name and words in str(err.value)
    check_rim_inputs(0.5, 206.0, ("T", "E"), UsageError)
    check_rim_inputs(None, None, ("T", "E"), UsageError)
