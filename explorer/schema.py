"""What every file-reading part of the explorer shares: the one-line error of a bad study file,
the typed readers of its values, the interface's units, the rules on ψ samples (each defined once:
DEFAULT_PSI_SAMPLES, MIN_PSI_SAMPLES, :func:`check_psi_samples`) and the names of the kinematics model
(MODEL.md §2: MODEL_KEYS, UNRECORDED_MODEL, :func:`describe_model`). Nothing here imports the rest of
the explorer, so that the study file (explorer.study), its [montecarlo] table (explorer.montecarlo),
the store and the commands all build on it without importing each other."""
from __future__ import annotations

import math

from kernels import model as M
from kernels.reference import Options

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


# --------------------------------------------------------------------------- ψ samples, defined once

DEFAULT_PSI_SAMPLES = Options.psi_samples   # the one default, kernels.reference.Options (721)
MIN_PSI_SAMPLES = 16     # over one engagement: fewer cannot resolve an engagement's minima


def check_psi_samples(k: int, name: str, error=StudyError) -> int:
    """``k`` ψ samples over one engagement if a study or a command may ask for that many: at least
    MIN_PSI_SAMPLES and at most kernels.model.MAX_PSI_SAMPLES; else ``error(name, rule)`` (StudyError
    naming a study-file key, or explorer.errors.UsageError naming an option). The memory a sweep
    needs is checked apart (kernels.model.check_resources)."""
    if k < MIN_PSI_SAMPLES:
        raise error(name, f"must be at least {MIN_PSI_SAMPLES} (got {k})")
    if k > M.MAX_PSI_SAMPLES:
        try:
            M.check_resources(k)            # its rule, with the estimate of what k samples would take
        except M.InputError as e:
            raise error(name, e.rule) from None
        raise AssertionError("check_resources accepted more than MAX_PSI_SAMPLES")  # pragma: no cover
    return k


# --------------------------------------------------------------------------- the kinematics model

MODEL_KEYS = ("kinematics", "cam", "cam_offset_mm")   # how a study file and a results file name them
# the model of a results file that records none (written before swg recorded it): MODEL.md §2.2
UNRECORDED_MODEL = ("first-order", "cosine", 0.0)


def describe_model(kinematics: str, cam: str, cam_offset_mm: float) -> str:
    """``exact kinematics, cosine cam`` / ``exact kinematics, ellipse cam, offset 0.5 mm`` /
    ``first-order kinematics, cosine cam``: the model in words."""
    text = f"{kinematics} kinematics, {cam} cam"
    if cam == "ellipse":
        text += f", offset {cam_offset_mm:g} mm"
    return text
