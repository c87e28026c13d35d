"""What every file-reading part of the explorer shares: the one-line error of a bad study file,
the typed readers of its values and the interface's units. Nothing here imports the rest of the
explorer, so that the study file (explorer.study) and its [montecarlo] table (explorer.montecarlo)
both build on it without importing each other."""
from __future__ import annotations

import math

UM = 1000.0   # µm per mm


class StudyError(ValueError):
    """A bad study file: ``key`` is the dotted key (``grid.x_flex.stop``), ``rule`` what is wrong."""

    def __init__(self, key: str, rule: str):
        super().__init__(f"{key}: {rule}")
        self.key = key
        self.rule = rule


def short(v) -> str:
    """repr of a value for an error line, cut to 60 characters (a value may be a long or deep list)."""
    r = repr(v)
    return r if len(r) <= 60 else r[:57] + "..."


def typed(key: str, kind: str, v):
    """``v`` as ``kind`` ("int", "float" (finite), "str", "bool", "list"), or StudyError naming ``key``."""
    if kind == "int":
        if isinstance(v, bool) or not isinstance(v, int):
            raise StudyError(key, f"must be a whole number (got {short(v)})")
        return v
    if kind == "float":
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise StudyError(key, f"must be a number (got {short(v)})")
        if not math.isfinite(v):
            raise StudyError(key, f"must be a finite number (got {v!r})")
        return float(v)
    if kind == "str":
        if not isinstance(v, str):
            raise StudyError(key, f"must be a string (got {short(v)})")
        return v
    if kind == "bool":
        if not isinstance(v, bool):
            raise StudyError(key, f"must be true or false (got {short(v)})")
        return v
    if kind == "list":
        if not isinstance(v, list):
            raise StudyError(key, f"must be a list (got {short(v)})")
        return v
    raise AssertionError(kind)  # pragma: no cover
