"""Study files: a TOML description of a grid of designs over (x_flex, x_circ, w0), read into a
validated :class:`Study` before any work starts.

Units at the interface (the TOML file): mm for geometry (``module``, ``w0_mm``, harmonics,
``cam_offset_mm``), degrees for the pressure angle, µm for thresholds and margins. Inside
(:meth:`Study.design`, :meth:`Study.options`) lengths are in mm and angles in radians, as the kernels
expect.

One kinematics model per study (MODEL.md §2), in ``[wave_generator]``: ``kinematics`` ("exact", the
default, or "first-order"), ``cam`` ("cosine", the default, or "ellipse") and ``cam_offset_mm`` (the
ellipse only; default 0). :attr:`Study.model_given` says whether the file states any of them (a file
begun before the model was recorded resumes in its own model only for a study that states none:
explorer.runner.resume_study).

Tooth strength (issue 18, kernels.strength): ``[strength]`` gives the flexspline rim's
``rim_thickness_mm`` [mm] (adds the rim's bending strain) and ``youngs_modulus_gpa`` [GPa] (its stress,
needs the thickness); ``[constraints]`` the limits of explorer.constraints.Constraints
(``min_tip_land_m``, ``min_root_thickness_m`` in units of the module, ``max_rim_strain`` dimensionless,
``max_rim_stress_mpa`` [MPa]) that make a design infeasible; ``[evaluation] engaged_near_min`` whether
to count the teeth within each threshold of the design's closest approach (one more sweep per design).

Every problem is ONE :class:`StudyError` naming the dotted key (``grid.x_flex.stop``) and the rule.
"""
from __future__ import annotations

import hashlib
import math
import os
import shutil
import tomllib
from dataclasses import dataclass, field

import numpy as np

from kernels import model as M
from kernels import reference as R
from kernels.backends import PRECISIONS

from .constraints import Constraints, check_rim_inputs
from .errors import UsageError
from .schema import DEFAULT_PSI_SAMPLES, MODEL_KEYS, UM, StudyError, check_psi_samples, short, typed

AXES = ("x_flex", "x_circ", "w0")               # names inside (and in the HDF5 file)
AXIS_KEYS = {"x_flex": "x_flex", "x_circ": "x_circ", "w0": "w0_mm"}   # names in the study file
MAX_AXIS_VALUES = 10**7     # values of one grid axis (80 MB); the grid itself is bounded by the model


# key → (kind, default); kind: "int", "float", "str", "bool", "list"; default REQUIRED if required
REQUIRED = object()
SCHEMA = {
    "gear": {
        "z_flex": ("int", REQUIRED), "z_circ": ("int", None), "module": ("float", REQUIRED),
        "pressure_angle_deg": ("float", 20.0), "ha_flex": ("float", 1.0), "ha_circ": ("float", 1.0),
        "c_flex": ("float", 0.25), "c_circ": ("float", 0.25), "waves": ("int", 2),
    },
    "wave_generator": {"harmonics": ("list", []), "neutral_radius_mm": ("float", None),
                       "kinematics": ("str", M.KINEMATICS[0]), "cam": ("str", M.CAMS[0]),
                       "cam_offset_mm": ("float", None)},
    "grid": {"x_flex": ("axis", None), "x_circ": ("axis", None), "w0_mm": ("axis", None)},
    "psi": {"samples": ("int", DEFAULT_PSI_SAMPLES)},
    "evaluation": {
        "engaged_thresholds_um": ("list", [5.0]), "margin_um": ("float", 0.0),
        "margin_h_rg_um": ("float", None), "margin_h_gr_um": ("float", None),
        "margin_gap_um": ("float", None), "backend": ("str", "auto"), "precision": ("str", "float64"),
        "chunk_designs": ("int", 256), "engaged_near_min": ("bool", None),
    },
    "strength": {"rim_thickness_mm": ("float", None), "youngs_modulus_gpa": ("float", None)},
    "constraints": {"min_tip_land_m": ("float", None), "min_root_thickness_m": ("float", None),
                    "max_rim_strain": ("float", None), "max_rim_stress_mpa": ("float", None)},
    "output": {"path": ("str", None), "psi_resolved": ("bool", False)},
}
# [evaluation] engaged_near_min when the file does not say: off, since it costs one more sweep per
# design through the backend's sweep; measured on studies/quickstart.toml (585 designs, 2-core CPU,
# float64): +15 % of the evaluation with numpy (2.6 s on 16.7 s), +73 % with warp:cpu (0.78 s on 1.06 s)
ENGAGED_NEAR_MIN_DEFAULT = False
CONSTRAINT_KEYS = {f: f"constraints.{f}" for f in SCHEMA["constraints"]}   # Constraints field → study key

# InputError.param of kernels.model.validate → dotted key of the study file
KEY_OF_PARAM = {
    "z_flex": "gear.z_flex", "z_circ": "gear.z_circ", "module": "gear.module",
    "pressure_angle": "gear.pressure_angle_deg", "ha_flex": "gear.ha_flex", "ha_circ": "gear.ha_circ",
    "c_flex": "gear.c_flex", "c_circ": "gear.c_circ", "waves": "gear.waves",
    "x_flex": "grid.x_flex", "x_circ": "grid.x_circ", "w0": "grid.w0_mm",
    "harmonics": "wave_generator.harmonics", "neutral_radius": "wave_generator.neutral_radius_mm",
    "psi_samples": "psi.samples", "chunk_designs": "evaluation.chunk_designs",
    "kinematics": "wave_generator.kinematics", "cam": "wave_generator.cam",
    "cam_offset": "wave_generator.cam_offset_mm",
}


def _axis(key: str, v, bound: float, what: str):
    """A grid axis {start, stop, num} or {values = [...]}: checked (every value within ±``bound``,
    ``what`` saying why, before any arithmetic on it), not yet built: returns (start, stop, num) of a
    linspace, or the array of the values."""
    if not isinstance(v, dict):
        raise StudyError(key, "must be a table {start, stop, num} or {values = [...]}")
    for k in v:
        if k not in ("start", "stop", "num", "values"):
            raise StudyError(f"{key}.{k}", "unknown key (use start, stop, num or values)")

    def bounded(k, x):
        x = typed(k, "float", x)
        if abs(x) > bound:
            raise StudyError(k, f"must lie within ±{bound:g} ({what}; got {x:g})")
        return x

    if "values" in v:
        for k in ("start", "stop", "num"):
            if k in v:
                raise StudyError(f"{key}.{k}", "give either values or start/stop/num, not both")
        vals = typed(f"{key}.values", "list", v["values"])
        if not vals:
            raise StudyError(f"{key}.values", "must not be empty")
        if len(vals) > MAX_AXIS_VALUES:
            raise StudyError(f"{key}.values", f"at most {MAX_AXIS_VALUES} values (got {len(vals)})")
        out = np.array([bounded(f"{key}.values", x) for x in vals])
        if out.size > 1 and np.any(np.diff(out) <= 0):
            raise StudyError(f"{key}.values", "must be strictly increasing")
        return out
    for k in ("start", "stop", "num"):
        if k not in v:
            raise StudyError(f"{key}.{k}", "missing (an axis is {start, stop, num} or {values = [...]})")
    start = bounded(f"{key}.start", v["start"])
    stop = bounded(f"{key}.stop", v["stop"])
    num = typed(f"{key}.num", "int", v["num"])
    if num < 1:
        raise StudyError(f"{key}.num", f"must be at least 1 (got {num}); the range is empty")
    if num > MAX_AXIS_VALUES:
        raise StudyError(f"{key}.num", f"must be at most {MAX_AXIS_VALUES} (got {num}: "
                         f"{8 * num / 1e9:.3g} GB for this axis alone)")
    if stop < start:
        raise StudyError(f"{key}.stop", f"must be ≥ start (got start = {start:g}, stop = {stop:g})")
    if num > 1 and stop == start:
        raise StudyError(f"{key}.stop", f"must be > start when num > 1 (got start = stop = {start:g})")
    if num == 1 and stop != start:
        raise StudyError(f"{key}.num", "must be > 1 when stop ≠ start (or use values = [...])")
    return (start, stop, num)


def _axis_size(spec) -> int:
    return spec[2] if isinstance(spec, tuple) else spec.size


def _axis_values(spec) -> np.ndarray:
    return np.linspace(*spec) if isinstance(spec, tuple) else spec


@dataclass(frozen=True)
class Study:
    """A validated study (:func:`load` reads one from a TOML file). Geometry in mm, angles in degrees
    where the name says ``_deg``; the wave generator's model (kinematics, cam, offset) as written.

    Examples
    --------
    >>> import pathlib, explorer
    >>> from explorer.study import load
    >>> s = load(pathlib.Path(explorer.__file__).parents[1] / "studies" / "quickstart.toml")
    >>> s.gear["z_flex"], s.gear["z_circ"], s.backend, s.kinematics, s.cam
    (200, 202, 'numpy', 'exact', 'cosine')
    """

    path: str
    text: str
    sha256: str
    gear: dict                      # z_flex, z_circ, module, pressure_angle_deg, ha_*, c_*, waves
    harmonics: tuple                # ((n, a_mm, b_mm), ...)
    neutral_radius_mm: float | None
    kinematics: str                 # MODEL.md §2: "exact" (§2.1) or "first-order" (§2.2)
    cam: str                        # "cosine" or "ellipse" (exact kinematics only)
    cam_offset_mm: float            # the ellipse cam's offset to the neutral curve [mm]; 0 otherwise
    model_given: bool               # whether the file states kinematics, cam or cam_offset_mm itself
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
    rim_thickness_mm: float | None = None       # [strength]: the flexspline rim's thickness [mm]
    youngs_modulus_gpa: float | None = None     # [strength]: its Young's modulus [GPa]
    constraints: Constraints = Constraints()    # [constraints] (none by default)
    engaged_near_min: bool = ENGAGED_NEAR_MIN_DEFAULT   # [evaluation]: compute engaged_near_min
    engaged_near_min_given: bool = False        # whether the file states engaged_near_min itself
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
            waves=g["waves"], w0=w0, harmonics=self.harmonics, neutral_radius=self.neutral_radius_mm,
            kinematics=self.kinematics, cam=self.cam, cam_offset=self.cam_offset_mm)

    @property
    def model(self) -> tuple:
        """(kinematics, cam, cam_offset_mm): the one kinematics model of every design of the study."""
        return (self.kinematics, self.cam, self.cam_offset_mm)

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
    except RecursionError:
        raise StudyError(str(path), "not a valid study file (values nested too deeply)") from None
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
                v[key] = given[k]              # checked below, once the gear's size is known
            else:
                v[key] = typed(key, kind, given[k])

    gear = {k: v[f"gear.{k}"] for k in SCHEMA["gear"]}
    try:       # the counts and the module bound every later number (before any arithmetic on them)
        M.whole_number("waves", gear["waves"], 1, M.MAX_ORDER)
        M.whole_number("z_flex", gear["z_flex"], 20, M.MAX_TEETH, "teeth")
        if gear["z_circ"] is not None:
            M.whole_number("z_circ", gear["z_circ"], 20, M.MAX_TEETH + M.MAX_ORDER, "teeth")
        if not M.MIN_MODULE <= gear["module"] <= M.MAX_MODULE:
            raise M.InputError("module", f"must lie between {M.MIN_MODULE:g} mm and {M.MAX_MODULE:g} mm")
    except M.InputError as e:
        raise StudyError(KEY_OF_PARAM[e.param], e.rule) from None
    if gear["z_circ"] is None:
        gear["z_circ"] = gear["z_flex"] + gear["waves"]

    harmonics = []
    for i, h in enumerate(v["wave_generator.harmonics"]):
        key = f"wave_generator.harmonics[{i}]"
        if not isinstance(h, list) or len(h) != 3:
            raise StudyError(key, f"must be [n, a_mm, b_mm] (got {short(h)})")
        n = typed(key, "int", h[0])
        if not 1 <= n <= M.MAX_ORDER:
            raise StudyError(key, f"order n must be from 1 to {M.MAX_ORDER} (got {short(n)})")
        harmonics.append((n, typed(key, "float", h[1]), typed(key, "float", h[2])))
    model = _model(v, data.get("wave_generator", {}), gear)

    # magnitudes only (so that building an axis cannot overflow); the model's rules follow
    r_r = gear["module"] * gear["z_flex"] / 2
    specs = {
        "x_flex": (v["grid.x_flex"], "grid.x_flex", M.MAX_SHIFT, "a profile shift"),
        "x_circ": (v["grid.x_circ"], "grid.x_circ", M.MAX_SHIFT, "a profile shift"),
        "w0": (v["grid.w0_mm"], "grid.w0_mm", r_r, f"mm; w0 must be < 0.1 r_R = {0.1 * r_r:g} mm"),
    }
    default = {"x_flex": np.array([0.0]), "x_circ": np.array([0.0]),
               "w0": np.array([gear["module"] * gear["waves"] / 2])}
    axes = {a: default[a] if raw is None else _axis(key, raw, bound, what)
            for a, (raw, key, bound, what) in specs.items()}

    check_psi_samples(v["psi.samples"], "psi.samples")
    th = v["evaluation.engaged_thresholds_um"]
    if not th:
        raise StudyError("evaluation.engaged_thresholds_um", "must not be empty")
    th = tuple(typed("evaluation.engaged_thresholds_um", "float", t) for t in th)
    if any(t <= 0 for t in th):
        raise StudyError("evaluation.engaged_thresholds_um", "every threshold must be > 0 µm")
    if any(np.diff(th) <= 0):
        raise StudyError("evaluation.engaged_thresholds_um", "must be strictly increasing")
    margins = _margins(v, data.get("evaluation", {}))
    if v["evaluation.precision"] not in PRECISIONS:
        raise StudyError("evaluation.precision", f"must be float32 or float64 (got {short(v['evaluation.precision'])})")
    if v["evaluation.chunk_designs"] < 1:
        raise StudyError("evaluation.chunk_designs", f"must be at least 1 (got {v['evaluation.chunk_designs']})")
    if not v["evaluation.backend"]:
        raise StudyError("evaluation.backend", "must not be empty")

    # resources, before any array of the grid is built: the grid's size, one chunk's memory
    n_designs = math.prod(_axis_size(a) for a in axes.values())
    try:
        M.check_resources(v["psi.samples"], n_designs, v["evaluation.chunk_designs"],
                          curves=v["output.psi_resolved"])
    except M.InputError as e:
        raise StudyError(KEY_OF_PARAM.get(e.param, e.param), e.rule) from None
    axes = {a: _axis_values(spec) for a, spec in axes.items()}

    out = v["output.path"]
    base = os.path.dirname(os.path.abspath(path)) if path != "<study>" else os.getcwd()
    if out is None:
        stem = os.path.splitext(os.path.basename(path))[0] if path != "<study>" else "study"
        out = stem + ".h5"
    if not out:
        raise StudyError("output.path", "must not be empty")
    out = os.path.join(base, os.path.expanduser(out))

    rim, youngs, constraints = _strength(v)
    near = v["evaluation.engaged_near_min"]
    study = Study(path=path, text=text, sha256=sha256, gear=gear, harmonics=tuple(harmonics),
                  neutral_radius_mm=v["wave_generator.neutral_radius_mm"], kinematics=model[0],
                  cam=model[1], cam_offset_mm=model[2],
                  model_given=any(k in data.get("wave_generator", {}) for k in MODEL_KEYS), axes=axes,
                  psi_samples=v["psi.samples"], engaged_thresholds_um=th, margins_um=margins,
                  backend=v["evaluation.backend"], precision=v["evaluation.precision"],
                  chunk_designs=v["evaluation.chunk_designs"], output_path=out,
                  psi_resolved=v["output.psi_resolved"], rim_thickness_mm=rim, youngs_modulus_gpa=youngs,
                  constraints=constraints,
                  engaged_near_min=ENGAGED_NEAR_MIN_DEFAULT if near is None else near,
                  engaged_near_min_given=near is not None)
    if mc_table is not None:
        from .montecarlo import parse_settings
        object.__setattr__(study, "montecarlo", parse_settings(mc_table))
    try:
        warns = validate_grid(study)
    except M.InputError as e:
        raise StudyError(KEY_OF_PARAM.get(e.param, e.param), e.rule) from None
    study.warnings.extend(warns)
    check_output_space(study, out, "output.path")
    return study


def _model(v: dict, given: dict, gear: dict) -> tuple:
    """(kinematics, cam, cam_offset_mm) of [wave_generator] (MODEL.md §2), checked before any grid is
    built: a known model and cam, the ellipse with exact kinematics and two waves, cam_offset_mm only
    with the ellipse (given with another cam it is refused, even as 0) and ≥ 0. Whether the cam's curve
    exists for the grid's w0 is checked with the grid (:func:`validate_grid`)."""
    kin, cam = v["wave_generator.kinematics"], v["wave_generator.cam"]
    offset = v["wave_generator.cam_offset_mm"]
    if offset is not None and cam != "ellipse":
        raise StudyError("wave_generator.cam_offset_mm", f"applies to the ellipse cam only (this study's cam is "
                         f"{short(cam)}, the neutral curve itself): drop it, or set cam = \"ellipse\"")
    t = 0.0 if offset is None else offset
    try:
        M.check_kinematics(M.Design(z_flex=gear["z_flex"], z_circ=gear["z_circ"], module=gear["module"],
                                    waves=gear["waves"], kinematics=kin, cam=cam, cam_offset=t))
    except M.InputError as e:
        raise StudyError(KEY_OF_PARAM[e.param], e.rule) from None
    return (kin, cam, t)


def _strength(v: dict) -> tuple:
    """(rim_thickness_mm, youngs_modulus_gpa, Constraints) of [strength] and [constraints]: the rim's
    inputs > 0 (Young's modulus only with a thickness, the strain it multiplies), each limit a number
    > 0 and a rim limit only with the inputs it needs (Constraints.validate, naming the study key)."""
    t, e = v["strength.rim_thickness_mm"], v["strength.youngs_modulus_gpa"]
    check_rim_inputs(t, e, ("strength.rim_thickness_mm", "strength.youngs_modulus_gpa"), StudyError)
    c = Constraints(**{f: v[key] for f, key in CONSTRAINT_KEYS.items()})
    try:
        c.validate(CONSTRAINT_KEYS, t, e)
    except UsageError as err:
        raise StudyError(err.param, str(err)[len(err.param) + 2:]) from None
    return t, e, c


def _margins(v: dict, given: dict) -> dict:
    """The margins [µm] per metric: margin_um for all three, or the per-metric keys (missing ones 0);
    never both kinds, and never negative (a margin cannot allow interference)."""
    per = [f"margin_{m}_um" for m in ("h_rg", "h_gr", "gap")]
    both = [k for k in per if k in given]
    if "margin_um" in given and both:
        raise StudyError(f"evaluation.{both[0]}", "give margin_um or the per-metric margins "
                         "(margin_h_rg_um, margin_h_gr_um, margin_gap_um), not both")
    for k in ["margin_um"] + per:
        x = v[f"evaluation.{k}"]
        if x is not None and x < 0:
            raise StudyError(f"evaluation.{k}", f"must be ≥ 0 µm (got {x:g}); a margin cannot allow interference")
    margin = v["evaluation.margin_um"]
    return {m: (margin if v[f"evaluation.margin_{m}_um"] is None else v[f"evaluation.margin_{m}_um"])
            for m in ("h_rg", "h_gr", "gap")}


def validate_grid(study: Study) -> list[str]:
    """kernels.model.validate for every design of the grid, without building the grid: each input
    rule of the model and each warning depends on one axis only (the flexspline's on x_flex, the
    circular spline's on x_circ, the wave generator's on w0), so three batches, each one axis with the
    other two at their first values, decide every design. A warning's count is that axis's count
    times the other axes' sizes (tests/test_study.py checks both against the whole grid)."""
    ax = study.axes
    first = {a: ax[a][:1] for a in AXES}
    sizes = {a: ax[a].size for a in AXES}
    out = []
    for a in AXES:
        kw = {b: (ax[b] if b == a else first[b]) for b in AXES}
        d = study.design(0, 1).with_(x_flex=kw["x_flex"], x_circ=kw["x_circ"], w0=kw["w0"])
        with np.errstate(all="ignore"):
            M.validate(d)
            items = M.warning_items(d)
        others = study.n_designs // sizes[a]
        for axis, mask, text in items:
            if axis == a and np.any(mask):
                out.append(M.counted(text, int(np.count_nonzero(mask)) * others, study.n_designs))
    return out


def results_file_bytes(study: Study) -> int:
    """An upper bound of the results file's size [bytes]: every dataset uncompressed (gzip makes it
    smaller), the axes and the chunk table."""
    item = 8 if study.precision == "float64" else 4
    per = (10 + len(study.engaged_thresholds_um)) * item + 1
    # the tooth-strength datasets (explorer.store.study_datasets): tip lands, root thickness, backlash
    # in arcmin, the rim's strain and stress when asked, engaged_near_min, constraints_met (int8)
    per += (4 + (study.rim_thickness_mm is not None) + (study.youngs_modulus_gpa is not None)
            + (len(study.engaged_thresholds_um) if study.engaged_near_min else 0)) * item
    per += 1 if study.constraints.any else 0
    if study.psi_resolved:
        per += 3 * study.psi_samples * item
    return study.n_designs * per + 8 * (sum(study.shape) + study.n_chunks) + (1 << 20)


def check_output_space(study: Study, path: str, key: str) -> None:
    """Refuse (StudyError naming ``key``) a study whose results file, at its largest, would not fit in
    the free space of the file system that is to hold ``path`` (an existing file's own size counts as
    free: a resume or an overwrite replaces it)."""
    need = results_file_bytes(study)
    folder = os.path.dirname(os.path.abspath(path))
    while folder and not os.path.isdir(folder):
        parent = os.path.dirname(folder)
        if parent == folder:
            return
        folder = parent
    try:
        free = shutil.disk_usage(folder).free
        if os.path.isfile(path):
            free += os.path.getsize(path)
    except OSError:
        return
    if need > free:
        raise StudyError(key, f"the results file may take up to {M.format_bytes(need)} (uncompressed), more than "
                         f"the {M.format_bytes(free)} free in {folder}")
