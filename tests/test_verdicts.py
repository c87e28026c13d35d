"""explorer.verdicts: the words and digits of a check result, on hand-made results."""
from __future__ import annotations

from explorer.verdicts import model_words, num, strength_verdict_line, verdict_line

MARGINS = {"h_rg": 3.0, "h_gr": 3.0, "gap": 3.0}


def result(h_rg, h_gr, gap, verdict, margins=MARGINS):
    return {"min_h_rg_um": h_rg, "min_h_gr_um": h_gr, "min_gap_um": gap, "verdict": verdict,
            "margins_um": margins}


def test_num_never_prints_a_negative_zero():
    assert num(-0.0004, 3) == "0.000" and num(-0.0, 3, 9) == "    0.000" and num(-0.0006, 3) == "-0.001"
    assert num(2.5, 1, 6) == "   2.5"


def test_verdict_lines_name_the_reason():
    assert verdict_line(result(4.0, 5.0, -1.2344, "interferes")) == "INTERFERES (min gap -1.234 µm < 0)"
    # 2.9996 µm printed to 3 decimals would read as the margin itself: one more decimal
    line = verdict_line(result(2.9996, 5.0, 2.9996, "within_margin"))
    assert line == ("CLEAR BUT WITHIN THE MARGIN (no interference; min h_RG 2.9996 µm ≤ 3 µm, "
                    "min gap 2.9996 µm ≤ 3 µm)")
    assert verdict_line(result(4.0, 5.0, 3.5, "feasible")) == \
        "FEASIBLE (no interference, every minimum above the 3 µm margin)"
    assert verdict_line(result(4.0, 5.0, 3.5, "feasible", {k: 0.0 for k in MARGINS})) == "FEASIBLE (no interference)"


def test_model_and_strength_words():
    assert model_words({"kinematics": "exact", "cam": "cosine", "cam_offset_mm": 0.0}) == "exact, cosine cam"
    assert model_words({"kinematics": "exact", "cam": "ellipse", "cam_offset_mm": 0.5}) == \
        "exact, ellipse cam, offset 0.5 mm"
    assert strength_verdict_line({"constraints": {"violations": []}}) == "  strength: OK"
    assert strength_verdict_line({"constraints": {"violations": ["a", "b"]}}) == "  strength: FAILS (a; b)"
