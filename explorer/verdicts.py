"""The words and digits of a clearance result (the dict of explorer.commands.check.run_check), shared
by ``swg check``'s table and the design report (explorer.report): numbers to fixed decimals without a
-0.000, the verdict line, the kinematics model in words, the strength verdict. Lengths in µm."""
from __future__ import annotations

from .schema import describe_model


def num(x: float, digits: int, width: int = 0) -> str:
    """``x`` to ``digits`` decimals, right-aligned in ``width``; a value that rounds to zero prints
    as 0.000, never -0.000."""
    text = f"{x:.{digits}f}"
    if float(text) == 0.0:
        text = text.lstrip("-")
    return text.rjust(width)


_METRIC_NAMES = {"h_rg": "min h_RG", "h_gr": "min h_GR", "gap": "min gap"}


def verdict_line(r: dict) -> str:
    """The table's verdict: INTERFERES / CLEAR BUT WITHIN THE MARGIN / FEASIBLE, with the reason."""
    mins = {k: r[f"min_{k}_um"] for k in _METRIC_NAMES}
    margins = r["margins_um"]
    if r["verdict"] == "interferes":
        k = min(mins, key=mins.get)
        return f"INTERFERES ({_METRIC_NAMES[k]} {num(mins[k], 3)} µm < 0)"
    if r["verdict"] == "within_margin":
        below = [f"{_METRIC_NAMES[k]} {_beside(mins[k], margins[k])} µm ≤ {margins[k]:g} µm"
                 for k in _METRIC_NAMES if not mins[k] > margins[k]]
        return "CLEAR BUT WITHIN THE MARGIN (no interference; " + ", ".join(below) + ")"
    margin = max(margins.values())
    return "FEASIBLE (no interference" + (f", every minimum above the {margin:g} µm margin" if margin else "") + ")"


def _beside(value: float, margin: float) -> str:
    """``value`` [µm] to 3 decimals, or to as many more (up to 9) as it takes not to read as equal
    to, or on the other side of, ``margin`` as printed with :g."""
    for digits in range(3, 10):
        text = num(value, digits)
        if float(text) != float(f"{margin:g}") and (float(text) < float(f"{margin:g}")) == (value < margin):
            return text
    return num(value, 9)


def model_words(r: dict) -> str:
    """The model of a result in words: ``exact, cosine cam``, ``exact, ellipse cam, offset 0.5 mm``,
    ``first-order, cosine cam``."""
    return describe_model(r["kinematics"], r["cam"], r["cam_offset_mm"]).replace(" kinematics", "", 1)


def strength_verdict_line(r: dict) -> str:
    """``strength: OK`` or ``strength: FAILS (reasons)`` for the constraints given."""
    v = r["constraints"]["violations"]
    return "  strength: " + ("OK" if not v else "FAILS (" + "; ".join(v) + ")")
