"""Study files: a TOML description of a grid of designs over (x_flex, x_circ, w0), read into a
validated :class:`Study` before any work starts.

Units at the interface (the TOML file): mm for geometry (``module``, ``w0_mm``, harmonics), degrees for
the pressure angle, µm for thresholds and margins. Inside (:meth:`Study.design`, :meth:`Study.options`)
lengths are in mm and angles in radians, as the kernels expect.

Every problem is ONE :class:`StudyError` naming the dotted key (``grid.x_flex.stop``) and the rule.
"""
from __future__ import annotations

import hashlib
import math
import os
import tomllib
from dataclasses import dataclass, field

import numpy as np

from kernels import model as M
from kernels import reference as R

UM = 1000.0   # µm per mm
AXES = ("x_flex", "x_circ", "w0")               # names inside (and in the HDF5 file)
AXIS_KEYS = {"x_flex": "x_flex", "x_circ": "x_circ", "w0": "w0_mm"}   # names in the study file
PRECISIONS = ("float32", "float64")


class StudyError(ValueError):
    """A bad study file: ``key`` is the dotted key (``grid.x_flex.stop``), ``rule`` what is wrong."""

    def __init__(self, key: str, rule: str):
        super().__init__(f"{key}: {rule}")
        self.key = key
        self.rule = rule


# key → (kind, default); kind: "int", "float", "str", "bool", "list"; default REQUIRED if required
REQUIRED = object()
SCHEMA = {
    "gear": {
        "z_flex": ("int", REQUIRED), "z_circ": ("int", None), "module": ("float", REQUIRED),
        "pressure_angle_deg": ("float", 20.0), "ha_flex": ("float", 1.0), "ha_circ": ("float", 1.0),
        "c_flex": ("float", 0.25), "c_circ": ("float", 0.25), "waves": ("int", 2),
    },
    "wave_generator": {"harmonics": ("list", []), "neutral_radius_mm": ("float", None)},
    "grid": {"x_flex": ("axis", None), "x_circ": ("axis", None), "w0_mm": ("axis", None)},
    "psi": {"samples": ("int", 721)},
    "evaluation": {
        "engaged_thresholds_um": ("list", [5.0]), "margin_um": ("float", 0.0),
        "margin_h_rg_um": ("float", None), "margin_h_gr_um": ("float", None),
        "margin_gap_um": ("float", None), "backend": ("str", "auto"), "precision": ("str", "float64"),
        "chunk_designs": ("int", 256),
    },
    "output": {"path": ("str", None), "psi_resolved": ("bool", False)},
}

# InputError.param of kernels.model.validate → dotted key of the study file
_KEY_OF_PARAM = {
    "z_flex": "gear.z_flex", "z_circ": "gear.z_circ", "module": "gear.module",
    "pressure_angle": "gear.pressure_angle_deg", "ha_flex": "gear.ha_flex", "ha_circ": "gear.ha_circ",
    "c_flex": "gear.c_flex", "c_circ": "gear.c_circ", "waves": "gear.waves",
    "x_flex": "grid.x_flex", "x_circ": "grid.x_circ", "w0": "grid.w0_mm",
    "harmonics": "wave_generator.harmonics", "neutral_radius": "wave_generator.neutral_radius_mm",
}


def _typed(key: str, kind: str, v):
    if kind == "int":
        if isinstance(v, bool) or not isinstance(v, int):
            raise StudyError(key, f"must be a whole number (got {v!r})")
        return v
    if kind == "float":
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise StudyError(key, f"must be a number (got {v!r})")
        if not math.isfinite(v):
            raise StudyError(key, f"must be a finite number (got {v!r})")
        return float(v)
    if kind == "str":
        if not isinstance(v, str):
            raise StudyError(key, f"must be a string (got {v!r})")
        return v
    if kind == "bool":
        if not isinstance(v, bool):
            raise StudyError(key, f"must be true or false (got {v!r})")
        return v
    if kind == "list":
        if not isinstance(v, list):
            raise StudyError(key, f"must be a list (got {v!r})")
        return v
    raise AssertionError(kind)  # pragma: no cover


def _axis(key: str, v) -> np.ndarray:
    if not isinstance(v, dict):
        raise StudyError(key, "must be a table {start, stop, num} or {values = [...]}")
    for k in v:
        if k not in ("start", "stop", "num", "values"):
            raise StudyError(f"{key}.{k}", "unknown key (use start, stop, num or values)")
    if "values" in v:
        for k in ("start", "stop", "num"):
            if k in v:
                raise StudyError(f"{key}.{k}", "give either values or start/stop/num, not both")
        vals = _typed(f"{key}.values", "list", v["values"])
        if not vals:
            raise StudyError(f"{key}.values", "must not be empty")
        out = np.array([_typed(f"{key}.values", "float", x) for x in vals])
        if out.size > 1 and np.any(np.diff(out) <= 0):
            raise StudyError(f"{key}.values", "must be strictly increasing")
        return out
    for k in ("start", "stop", "num"):
        if k not in v:
            raise StudyError(f"{key}.{k}", "missing (an axis is {start, stop, num} or {values = [...]})")
    start = _typed(f"{key}.start", "float", v["start"])
    stop = _typed(f"{key}.stop", "float", v["stop"])
    num = _typed(f"{key}.num", "int", v["num"])
    if num < 1:
        raise StudyError(f"{key}.num", f"must be at least 1 (got {num}); the range is empty")
    if stop < start:
        raise StudyError(f"{key}.stop", f"must be ≥ start (got start = {start:g}, stop = {stop:g})")
    if num > 1 and stop == start:
        raise StudyError(f"{key}.stop", f"must be > start when num > 1 (got start = stop = {start:g})")
    if num == 1 and stop != start:
        raise StudyError(f"{key}.num", "must be > 1 when stop ≠ start (or use values = [...])")
    return np.linspace(start, stop, num)


@dataclass(frozen=True)
class Study:
    """A validated study. Geometry in mm, angles in degrees where the name says ``_deg``."""

    path: str
    text: str
    sha256: str
    gear: dict                      # z_flex, z_circ, module, pressure_angle_deg, ha_*, c_*, waves
    harmonics: tuple                # ((n, a_mm, b_mm), ...)
    neutral_radius_mm: float | None
    axes: dict                      # x_flex, x_circ, w0 [mm] → 1-D arrays
    psi_samples: int
    engaged_thresholds_um: tuple
    margins_um: dict                # h_rg, h_gr, gap
    backend: str
    precision: str
    chunk_designs: int
    output_path: str
    psi_resolved: bool
    montecarlo: object = None       # explorer.montecarlo.Settings of a [montecarlo] table, or None
    warnings: list = field(default_factory=list)

    @property
    def shape(self) -> tuple:
        return tuple(self.axes[a].size for a in AXES)

    @property
    def n_designs(self) -> int:
        return int(np.prod(self.shape))

    @property
    def n_chunks(self) -> int:
        return -(-self.n_designs // self.chunk_designs)

    def flat_axes(self, start: int = 0, stop: int | None = None):
        """x_flex, x_circ, w0 [mm] of the flattened grid (C order), designs start..stop."""
        idx = np.arange(start, self.n_designs if stop is None else stop)
        ii = np.unravel_index(idx, self.shape)
        return tuple(self.axes[a][i] for a, i in zip(AXES, ii))

    def design(self, start: int = 0, stop: int | None = None) -> M.Design:
        """The batch Design of designs start..stop of the flattened grid (mm, rad)."""
        xf, xc, w0 = self.flat_axes(start, stop)
        g = self.gear
        return M.Design(
            z_flex=g["z_flex"], z_circ=g["z_circ"], module=g["module"],
            pressure_angle=math.radians(g["pressure_angle_deg"]), x_flex=xf, x_circ=xc,
            ha_flex=g["ha_flex"], ha_circ=g["ha_circ"], c_flex=g["c_flex"], c_circ=g["c_circ"],
            waves=g["waves"], w0=w0, harmonics=self.harmonics, neutral_radius=self.neutral_radius_mm)

    def options(self) -> R.Options:
        m = self.margins_um
        return R.Options(psi_samples=self.psi_samples,
                         engaged_thresholds=tuple(t / UM for t in self.engaged_thresholds_um),
                         margin_h_rg=m["h_rg"] / UM, margin_h_gr=m["h_gr"] / UM, margin_gap=m["gap"] / UM)

    def psi_grid(self) -> np.ndarray:
        """The ψ samples of the sweep [rad]."""
        return R.sweep_grid(M.cycle_period(self.design(0, 1)), self.psi_samples)


def load(path: str) -> Study:
    """Read and validate a study file; raise :class:`StudyError` on the first problem."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as e:
        raise StudyError(str(path), f"cannot read the study file ({e.strerror or e})") from None
    try:
        text = raw.decode("utf-8")
        data = tomllib.loads(text)
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise StudyError(str(path), f"not a valid TOML file ({e})") from None
    return parse(data, text=text, path=str(path), sha256=hashlib.sha256(raw).hexdigest())


def parse(data: dict, text: str = "", path: str = "<study>", sha256: str = "") -> Study:
    mc_table = data.get("montecarlo")
    data = {k: t for k, t in data.items() if k != "montecarlo"}
    for table in data:
        if table not in SCHEMA:
            raise StudyError(table, f"unknown table or key (known: {', '.join(SCHEMA)}, montecarlo)")
        if not isinstance(data[table], dict):
            raise StudyError(table, "must be a table [" + table + "]")
    if "gear" not in data:
        raise StudyError("gear", "missing table [gear]")
    v = {}
    for table, keys in SCHEMA.items():
        given = data.get(table, {})
        for k in given:
            if k not in keys:
                raise StudyError(f"{table}.{k}", f"unknown key (known: {', '.join(keys)})")
        for k, (kind, default) in keys.items():
            key = f"{table}.{k}"
            if k not in given:
                if default is REQUIRED:
                    raise StudyError(key, "missing (required)")
                v[key] = default
            elif kind == "axis":
                v[key] = _axis(key, given[k])
            else:
                v[key] = _typed(key, kind, given[k])

    gear = {k: v[f"gear.{k}"] for k in SCHEMA["gear"]}
    if gear["z_circ"] is None:
        gear["z_circ"] = gear["z_flex"] + gear["waves"]

    harmonics = []
    for i, h in enumerate(v["wave_generator.harmonics"]):
        key = f"wave_generator.harmonics[{i}]"
        if not isinstance(h, list) or len(h) != 3:
            raise StudyError(key, f"must be [n, a_mm, b_mm] (got {h!r})")
        n = _typed(key, "int", h[0])
        if n < 1:
            raise StudyError(key, f"order n must be ≥ 1 (got {n})")
        harmonics.append((n, _typed(key, "float", h[1]), _typed(key, "float", h[2])))

    axes = {"x_flex": v["grid.x_flex"], "x_circ": v["grid.x_circ"], "w0": v["grid.w0_mm"]}
    if axes["x_flex"] is None:
        axes["x_flex"] = np.array([0.0])
    if axes["x_circ"] is None:
        axes["x_circ"] = np.array([0.0])
    if axes["w0"] is None:
        axes["w0"] = np.array([gear["module"] * gear["waves"] / 2])

    if v["psi.samples"] < 16:
        raise StudyError("psi.samples", f"must be at least 16 (got {v['psi.samples']})")
    th = v["evaluation.engaged_thresholds_um"]
    if not th:
        raise StudyError("evaluation.engaged_thresholds_um", "must not be empty")
    th = tuple(_typed("evaluation.engaged_thresholds_um", "float", t) for t in th)
    if any(t <= 0 for t in th):
        raise StudyError("evaluation.engaged_thresholds_um", "every threshold must be > 0 µm")
    if any(np.diff(th) <= 0):
        raise StudyError("evaluation.engaged_thresholds_um", "must be strictly increasing")
    margin = v["evaluation.margin_um"]
    margins = {m: (margin if v[f"evaluation.margin_{m}_um"] is None else v[f"evaluation.margin_{m}_um"])
               for m in ("h_rg", "h_gr", "gap")}
    if v["evaluation.precision"] not in PRECISIONS:
        raise StudyError("evaluation.precision", f"must be float32 or float64 (got {v['evaluation.precision']!r})")
    if v["evaluation.chunk_designs"] < 1:
        raise StudyError("evaluation.chunk_designs", f"must be at least 1 (got {v['evaluation.chunk_designs']})")
    if not v["evaluation.backend"]:
        raise StudyError("evaluation.backend", "must not be empty")

    out = v["output.path"]
    base = os.path.dirname(os.path.abspath(path)) if path != "<study>" else os.getcwd()
    if out is None:
        stem = os.path.splitext(os.path.basename(path))[0] if path != "<study>" else "study"
        out = stem + ".h5"
    if not out:
        raise StudyError("output.path", "must not be empty")
    out = os.path.join(base, os.path.expanduser(out))

    study = Study(path=path, text=text, sha256=sha256, gear=gear, harmonics=tuple(harmonics),
                  neutral_radius_mm=v["wave_generator.neutral_radius_mm"], axes=axes,
                  psi_samples=v["psi.samples"], engaged_thresholds_um=th, margins_um=margins,
                  backend=v["evaluation.backend"], precision=v["evaluation.precision"],
                  chunk_designs=v["evaluation.chunk_designs"], output_path=out,
                  psi_resolved=v["output.psi_resolved"])
    if mc_table is not None:
        from .montecarlo import parse_settings
        object.__setattr__(study, "montecarlo", parse_settings(mc_table))
    try:
        with np.errstate(all="ignore"):
            warns = M.validate(study.design())      # the whole grid as one batch
    except M.InputError as e:
        raise StudyError(_KEY_OF_PARAM.get(e.param, e.param), e.rule) from None
    study.warnings.extend(warns)
    return study
