"""Tolerance Monte Carlo: how likely a design is to interfere once its parts carry their tolerances.

A sample is one gear as made: the nominal design with a deviation drawn for every tolerance of the
study's ``[montecarlo.tolerances]`` table, evaluated tooth by tooth around the whole circumference
(``kernels.teeth``: Z_G · n_w engagements per sample) by the study's backend, in batches.

Tolerances (study-file units; each ``{dist = "normal", sigma = …}`` or ``{dist = "uniform",
half_width = …}``, with an optional ``mean``):

* ``x_flex``, ``x_circ``: tooth thickness of the flexspline / circular spline as a profile-shift
  deviation Δξ (dimensionless; the tooth is cut as if with ξ + Δξ: its thickness at the reference
  circle changes by 2 m tan α0 Δξ, and its tip and root radii by m Δξ);
* ``w0_um``: the wave generator's radial deformation;
* ``wg_eccentricity_um``, ``wg_harmonic3_um``, ``wg_harmonic4_um``: wave-generator shape errors, terms
  A cos(n ψ − φ) of w(ψ) with n = 1, 3, 4, amplitude A from the distribution, phase φ uniform;
* ``cs_eccentricity_um``: the wave generator's axis off the circular spline's centre by A in a
  uniformly random direction (fixed to the circular spline);
* ``cs_pitch_um``: each circular-spline space off its place along the reference circle by an
  independent draw (Z_G draws per sample);
* ``temperature_K``: a temperature change ΔT of the whole gear from the reference temperature; each part
  grows by 1 + α ΔT with ``expansion_flex_per_K`` (flexspline and wave generator) and
  ``expansion_circ_per_K`` (circular spline).

Randomness: sample i of a run is drawn from ``numpy.random.default_rng([seed, i // 1024])`` block by
block, so the samples depend on the seed only (not on the batch size or the backend).

Outputs per nominal design: P(interference) = P(min gap < 0) and P(infeasible) (a margin of the study
not met) with Wilson score intervals (scipy), quantiles of min gap and backlash, and the sensitivity of
min gap to each tolerance as Sobol' indices (first order S1 and total ST, per tolerance as a group)
estimated by SALib from a Saltelli design of its own (``sensitivity_samples`` base samples). They are
written to and read from their HDF5 file by explorer.mcstore.

What the samples support (:func:`quantile_warning`, :func:`sobol_warning`): the q quantile counts as
resolved when about BEYOND = 10 samples lie beyond it, n ≥ 10 / min(q, 1 − q) (0.1 %: 10000, 1 %: 1000,
5 %: 200, the median: 20); an unresolved one is still computed but shown in parentheses and warned
about. Sobol' indices are warned about when an S1 lies below 0 or above its ST by more than their
bootstrap uncertainty, or a bootstrap half width exceeds 0.1, with a sensitivity_samples that would do.
"""
from __future__ import annotations

import itertools
import math
import os
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field

import numpy as np

from kernels import inputs as I
from kernels import model as M
from kernels import reference as R
from kernels import teeth as T
from kernels.backends.base import Done

from .schema import UM, StudyError, typed

BLOCK = 1024                    # samples per random-number block
TOLERANCES = {                  # name → (unit, factor to model units, description)
    "x_flex": ("", 1.0, "flexspline tooth thickness as profile-shift deviation Δξ_R"),
    "x_circ": ("", 1.0, "circular spline tooth thickness as profile-shift deviation Δξ_G"),
    "w0_um": ("µm", 1 / UM, "wave-generator radial deformation w0"),
    "wg_eccentricity_um": ("µm", 1 / UM, "wave-generator eccentricity (n = 1, random phase)"),
    "wg_harmonic3_um": ("µm", 1 / UM, "wave-generator shape error n = 3 (random phase)"),
    "wg_harmonic4_um": ("µm", 1 / UM, "wave-generator shape error n = 4 (random phase)"),
    "cs_eccentricity_um": ("µm", 1 / UM, "circular-spline eccentricity to the wave-generator axis"),
    "cs_pitch_um": ("µm", 1 / UM, "circular-spline space position error, each space"),
    "temperature_K": ("K", 1.0, "temperature change from the reference"),
}
PHASED = ("wg_eccentricity_um", "wg_harmonic3_um", "wg_harmonic4_um", "cs_eccentricity_um")
HARMONIC_ORDER = {"wg_eccentricity_um": 1, "wg_harmonic3_um": 3, "wg_harmonic4_um": 4}
QUANTILES = (0.001, 0.01, 0.05, 0.5, 0.95, 0.99)
SCHEMA = {
    "samples": ("int", 1000), "ci_width": ("float", None), "max_samples": ("int", 100000),
    "seed": ("int", 0), "batch": ("int", None), "confidence": ("float", 0.95),
    "sensitivity": ("str", "sobol"), "sensitivity_samples": ("int", 64),
    "expansion_flex_per_K": ("float", 11.5e-6), "expansion_circ_per_K": ("float", 11.5e-6),
    "output": ("str", None), "nominal": ("table", None), "tolerances": ("table", {}),
}


@dataclass(frozen=True)
class Tolerance:
    """One tolerance: ``dist`` "normal" (``scale`` = σ) or "uniform" (``scale`` = half width), ``mean``;
    in the study file's unit of ``name``."""
    name: str
    dist: str
    scale: float
    mean: float = 0.0

    def draw(self, rng, shape) -> np.ndarray:
        if self.dist == "normal":
            return self.mean + self.scale * rng.standard_normal(shape)
        return self.mean + self.scale * (2.0 * rng.random(shape) - 1.0)

    def describe(self) -> str:
        unit = TOLERANCES[self.name][0]
        what = f"σ = {self.scale:g}" if self.dist == "normal" else f"± {self.scale:g}"
        mean = f", mean {self.mean:g}" if self.mean else ""
        return f"{self.dist} {what}{(' ' + unit) if unit else ''}{mean}"


@dataclass(frozen=True)
class Nominal:
    """The nominal design of ``[montecarlo.nominal]``: profile shifts (dimensionless), w0 [mm]."""
    x_flex: float
    x_circ: float
    w0: float

    def as_dict(self) -> dict:
        return {"x_flex": self.x_flex, "x_circ": self.x_circ, "w0": self.w0}


@dataclass(frozen=True)
class Settings:
    """The ``[montecarlo]`` table, validated; frozen and hashable by value (every field is)."""
    samples: int
    ci_width: float | None
    max_samples: int
    seed: int
    batch: int | None          # None: the backend's (batch_size)
    confidence: float
    sensitivity: str
    sensitivity_samples: int
    expansion_flex: float
    expansion_circ: float
    output: str | None
    nominal: Nominal | None
    tolerances: tuple = field(default_factory=tuple)

    def active(self) -> tuple:
        """The tolerances that vary (scale ≠ 0); a mean alone shifts every sample the same way."""
        return tuple(t for t in self.tolerances if t.scale != 0.0)


def parse_settings(table) -> Settings:
    """The [montecarlo] table of a study file → :class:`Settings` (StudyError naming the dotted key)."""
    if not isinstance(table, dict):
        raise StudyError("montecarlo", "must be a table [montecarlo]")
    for k in table:
        if k not in SCHEMA:
            raise StudyError(f"montecarlo.{k}", f"unknown key (known: {', '.join(SCHEMA)})")
    v = {}
    for k, (kind, default) in SCHEMA.items():
        key = f"montecarlo.{k}"
        if k not in table:
            v[k] = default
        elif kind == "table":
            if not isinstance(table[k], dict):
                raise StudyError(key, f"must be a table [{key}]")
            v[k] = table[k]
        else:
            v[k] = typed(key, kind, table[k])
    if v["samples"] < 1:
        raise StudyError("montecarlo.samples", f"must be at least 1 (got {v['samples']})")
    if v["ci_width"] is not None and not 0 < v["ci_width"] < 1:
        raise StudyError("montecarlo.ci_width", f"must lie strictly between 0 and 1 (got {v['ci_width']:g})")
    if v["max_samples"] < 1:
        raise StudyError("montecarlo.max_samples", f"must be at least 1 (got {v['max_samples']})")
    if v["ci_width"] is None and v["samples"] > v["max_samples"]:
        raise StudyError("montecarlo.samples", f"must be ≤ max_samples = {v['max_samples']}")
    if v["seed"] < 0:
        raise StudyError("montecarlo.seed", f"must be ≥ 0 (got {v['seed']})")
    if v["batch"] is not None and v["batch"] < 1:
        raise StudyError("montecarlo.batch", f"must be at least 1 (got {v['batch']})")
    if not 0.5 <= v["confidence"] < 1:
        raise StudyError("montecarlo.confidence", f"must lie in [0.5, 1) (got {v['confidence']:g})")
    if v["sensitivity"] not in ("sobol", "none"):
        raise StudyError("montecarlo.sensitivity", f"must be \"sobol\" or \"none\" (got {v['sensitivity']!r})")
    n_s = v["sensitivity_samples"]
    if n_s < 2 or n_s & (n_s - 1):
        raise StudyError("montecarlo.sensitivity_samples", f"must be a power of 2, at least 2 (got {n_s})")
    for k in ("expansion_flex_per_K", "expansion_circ_per_K"):
        if not 0 <= v[k] < 1e-3:
            raise StudyError(f"montecarlo.{k}", f"must lie in [0, 1e-3) per K (got {v[k]:g})")
    if v["output"] is not None and not v["output"]:
        raise StudyError("montecarlo.output", "must not be empty")

    nominal = None
    if v["nominal"] is not None:
        keys = {"x_flex": 1.0, "x_circ": 1.0, "w0_mm": 1.0}
        for k in v["nominal"]:
            if k not in keys:
                raise StudyError(f"montecarlo.nominal.{k}", f"unknown key (known: {', '.join(keys)})")
        nominal = {}
        for k in keys:
            if k not in v["nominal"]:
                raise StudyError(f"montecarlo.nominal.{k}", "missing (the nominal design needs x_flex, x_circ, w0_mm)")
            nominal[k.replace("_mm", "")] = typed(f"montecarlo.nominal.{k}", "float", v["nominal"][k])
        nominal = Nominal(**nominal)

    tols = []
    for name, spec in v["tolerances"].items():
        key = f"montecarlo.tolerances.{name}"
        if name not in TOLERANCES:
            raise StudyError(key, f"unknown tolerance (known: {', '.join(TOLERANCES)})")
        if not isinstance(spec, dict):
            raise StudyError(key, 'must be a table {dist = "normal", sigma = …} or {dist = "uniform", half_width = …}')
        dist = spec.get("dist")
        if dist not in ("normal", "uniform"):
            raise StudyError(f"{key}.dist", f"must be \"normal\" or \"uniform\" (got {dist!r})")
        scale_key = "sigma" if dist == "normal" else "half_width"
        for k in spec:
            if k not in ("dist", scale_key, "mean"):
                raise StudyError(f"{key}.{k}", f"unknown key for a {dist} distribution (use dist, {scale_key}, mean)")
        if scale_key not in spec:
            raise StudyError(f"{key}.{scale_key}", f"missing (a {dist} distribution needs {scale_key})")
        scale = typed(f"{key}.{scale_key}", "float", spec[scale_key])
        if scale < 0:
            raise StudyError(f"{key}.{scale_key}", f"must be ≥ 0 (got {scale:g})")
        mean = typed(f"{key}.mean", "float", spec.get("mean", 0.0))
        if name in PHASED and mean:
            raise StudyError(f"{key}.mean", "must be 0 for an error of random phase (give the amplitude's spread)")
        if name == "cs_pitch_um" and mean:
            raise StudyError(f"{key}.mean", "must be 0 (a common shift of every space only turns the circular spline)")
        tols.append(Tolerance(name, dist, scale, mean))
    return Settings(samples=v["samples"], ci_width=v["ci_width"], max_samples=v["max_samples"],
                    seed=v["seed"], batch=v["batch"], confidence=v["confidence"],
                    sensitivity=v["sensitivity"], sensitivity_samples=n_s,
                    expansion_flex=v["expansion_flex_per_K"], expansion_circ=v["expansion_circ_per_K"],
                    output=v["output"], nominal=nominal, tolerances=tuple(tols))


# --------------------------------------------------------------------------- the random variables

def columns(settings: Settings, z_circ: int) -> list[tuple[str, str]]:
    """The raw random variables of one sample as (tolerance, variable) pairs, in their column order:
    one per tolerance, an amplitude and a phase for the phased ones, Z_G for the pitch errors."""
    cols = []
    for t in settings.active():
        if t.name == "cs_pitch_um":
            cols += [(t.name, f"space_{j}") for j in range(z_circ)]
        elif t.name in PHASED:
            cols += [(t.name, "amplitude"), (t.name, "phase")]
        else:
            cols.append((t.name, "value"))
    return cols


def draw(settings: Settings, z_circ: int, start: int, stop: int) -> np.ndarray:
    """Raw variables (stop − start, columns) of samples start..stop (study-file units, phases in rad),
    block by block from default_rng([seed, block])."""
    cols = columns(settings, z_circ)
    out = np.empty((stop - start, len(cols)))
    for b in range(start // BLOCK, (stop - 1) // BLOCK + 1 if stop > start else 0):
        rng = np.random.default_rng([settings.seed, b])
        block = np.empty((BLOCK, len(cols)))
        c = 0
        for t in settings.active():                 # a fixed order of draws per block
            if t.name == "cs_pitch_um":
                block[:, c:c + z_circ] = t.draw(rng, (BLOCK, z_circ))
                c += z_circ
            elif t.name in PHASED:
                block[:, c] = t.draw(rng, BLOCK)
                block[:, c + 1] = 2 * math.pi * rng.random(BLOCK)
                c += 2
            else:
                block[:, c] = t.draw(rng, BLOCK)
                c += 1
        lo, hi = max(start, b * BLOCK), min(stop, (b + 1) * BLOCK)
        out[lo - start:hi - start] = block[lo - b * BLOCK:hi - b * BLOCK]
    return out


def gears(nominal: M.Design, settings: Settings, X: np.ndarray):
    """The gears as made for raw variables X (n, columns): a batch Design and the circular spline's
    errors (kernels.teeth.CircularSplineErrors). ``nominal`` is one design (scalar fields); the gears
    keep its kinematics model (kinematics, cam, cam_offset: MODEL.md §2), so that under exact
    kinematics the wave-generator errors, harmonics of the Design, perturb the cam's polar shape with
    its length restored (§2.1, last bullet)."""
    n = X.shape[0]
    z_g = int(nominal.z_circ)
    cols = columns(settings, z_g)
    get = {}
    for c, (name, var) in enumerate(cols):
        get.setdefault(name, {})[var] = X[:, c]
    factor = lambda name: TOLERANCES[name][1]
    mean_of = {t.name: t.mean for t in settings.tolerances}
    value = lambda name: (get[name]["value"] if name in get else np.full(n, mean_of.get(name, 0.0))) * factor(name)
    kw = dict(x_flex=nominal.x_flex + value("x_flex"), x_circ=nominal.x_circ + value("x_circ"),
              w0=nominal.w0 + value("w0_um"))
    d_t = value("temperature_K")
    kw["scale_flex"] = 1.0 + settings.expansion_flex * d_t
    kw["scale_circ"] = 1.0 + settings.expansion_circ * d_t
    harmonics = [(k, np.broadcast_to(np.asarray(a, float), (n,)), np.broadcast_to(np.asarray(b, float), (n,)))
                 for k, a, b in nominal.harmonics]
    for name, order in HARMONIC_ORDER.items():
        if name in get:
            amp = get[name]["amplitude"] * factor(name)
            ph = get[name]["phase"]
            harmonics.append((order, amp * np.cos(ph), amp * np.sin(ph)))   # A cos(nψ − φ)
    kw["harmonics"] = tuple(harmonics)
    design = M.Design(**{**{f: getattr(nominal, f) for f in ("z_flex", "z_circ", "module", "pressure_angle",
                                                             "ha_flex", "ha_circ", "c_flex", "c_circ",
                                                             "waves", "neutral_radius", "kinematics", "cam",
                                                             "cam_offset")}, **kw})
    if "cs_eccentricity_um" in get:
        amp = get["cs_eccentricity_um"]["amplitude"] * factor("cs_eccentricity_um")
        ph = get["cs_eccentricity_um"]["phase"]
        ex, ey = amp * np.cos(ph), amp * np.sin(ph)
    else:
        ex = ey = np.zeros(n)
    pos = None
    if "cs_pitch_um" in get:
        pos = np.stack([get["cs_pitch_um"][f"space_{j}"] for j in range(z_g)], axis=1) * factor("cs_pitch_um")
    return design, T.CircularSplineErrors(ex, ey, pos)


KEY_OF_PARAM = {"x_flex": "x_flex", "x_circ": "x_circ", "w0": "w0_um", "scale_flex": "temperature_K",
                "scale_circ": "temperature_K", "harmonics": "wg_eccentricity_um"}


def _shape_culprit(settings: Settings, z_circ: int, X: np.ndarray) -> str:
    """The tolerance of the wave generator's shape (w0_um or a phased harmonic) whose largest drawn
    amplitude in X is largest [mm]: the one that pushed the shape past its bound (MODEL.md §1)."""
    cols = columns(settings, z_circ)
    amp = {}
    for c, (name, var) in enumerate(cols):
        if (name in HARMONIC_ORDER and var == "amplitude") or (name == "w0_um" and var == "value"):
            amp[name] = float(np.max(np.abs(X[:, c]))) * TOLERANCES[name][1]
    return max(amp, key=amp.get) if amp else KEY_OF_PARAM["harmonics"]


def check_samples(nominal: M.Design, settings: Settings, X: np.ndarray):
    """Validate the gears of X; a sample that breaks a rule of the model is an error of the tolerance
    that made it (one StudyError), a wave-generator shape error that breaks the cam (under exact
    kinematics: a curve whose length cannot be restored, an ellipse that no longer exists) included."""
    design, _ = gears(nominal, settings, X)
    try:
        with np.errstate(all="ignore"):
            M.validate(design)
    except M.InputError as e:
        # the cam's shape (its harmonics, or an ellipse whose offset leaves no cam of the rim's length
        # once w0 moves): the shape tolerance drawn widest; the offset itself never varies
        shape = e.param in ("harmonics", "cam_offset")
        name = _shape_culprit(settings, int(nominal.z_circ), X) if shape else KEY_OF_PARAM.get(e.param, e.param)
        raise StudyError(f"montecarlo.tolerances.{name}",
                         f"samples leave the valid range of the model ({e.param}: {e.rule}); narrow the tolerance") from None


# --------------------------------------------------------------------------- statistics

def wilson(k: int, n: int, confidence: float) -> tuple[float, float]:
    """Wilson score interval of a proportion k / n (scipy.stats.binomtest)."""
    from scipy.stats import binomtest
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def summary(metrics: dict, margin_gap: float, confidence: float) -> dict:
    """P(interference), P(infeasible) with Wilson intervals; quantiles of min gap and backlash [mm]
    and the sample count that resolves each quantile (:func:`quantile_min_samples`)."""
    gap = np.asarray(metrics["min_gap"])
    n = gap.size
    k = int(np.sum(gap < 0.0))
    lo, hi = wilson(k, n, confidence)
    out = {"samples": n, "interfering": k, "p_interference": k / n, "p_interference_low": lo,
           "p_interference_high": hi}
    k2 = int(np.sum(~np.asarray(metrics["feasible"], dtype=bool)))
    lo2, hi2 = wilson(k2, n, confidence)
    out.update(infeasible=k2, p_infeasible=k2 / n, p_infeasible_low=lo2, p_infeasible_high=hi2)
    out["quantiles"] = np.array(QUANTILES)
    out["quantile_min_samples"] = np.array([quantile_min_samples(q) for q in QUANTILES])   # resolved if n ≥
    out["min_gap_quantiles"] = np.quantile(gap, QUANTILES)
    out["backlash_quantiles"] = np.quantile(np.asarray(metrics["backlash"]), QUANTILES)
    out["margin_gap"] = margin_gap
    return out


# --------------------------------------------------------------------------- what the samples support

BEYOND = 10                     # samples wanted beyond a quantile for it to count as resolved
SOBOL_CONF_MAX = 0.1            # largest bootstrap half width (± as printed) of a resolved Sobol' index


def quantile_min_samples(q: float) -> int:
    """The sample count that resolves the q quantile: about BEYOND samples beyond it,
    n ≥ BEYOND / min(q, 1 − q) (q = 0.001 → 10000, 0.01 → 1000, 0.05 → 200, 0.5 → 20)."""
    return math.ceil(round(BEYOND / min(q, 1.0 - q), 6))


def quantile_warning(n: int, quantiles) -> str | None:
    """One line naming the quantiles that n samples do not resolve and the n that would; None if all are."""
    short = [q for q in quantiles if n < quantile_min_samples(q)]
    if not short:
        return None
    need = max(quantile_min_samples(q) for q in short)
    return (f"quantiles {', '.join(f'{q * 100:g} %' for q in short)} rest on fewer than {BEYOND} of the "
            f"{n} samples beyond them (shown in parentheses); samples ≥ {need} resolve them "
            f"(n ≥ {BEYOND}/min(q, 1 − q))")


def sobol_warning(sens: dict, base_samples: int) -> str | None:
    """One line when the Sobol' estimates are not resolved by ``base_samples`` base samples: an S1
    below 0 or above ST by more than its uncertainty (−S1_conf, hypot(S1_conf, ST_conf)), a bootstrap
    half width above SOBOL_CONF_MAX, or a value that is not finite; it suggests a sensitivity_samples
    (a power of 2) that shrinks the half widths below SOBOL_CONF_MAX (they go as 1/√N), at least 4 × N
    when the estimates contradict each other. None if none of these."""
    s1, c1, st, ct = (np.asarray(sens[k], float) for k in ("S1", "S1_conf", "ST", "ST_conf"))
    names = sens["names"]
    bad = []
    if not np.all(np.isfinite(np.concatenate([s1, c1, st, ct]))):
        bad.append("indices not finite")
    for i, name in enumerate(names):
        if s1[i] < -c1[i]:
            bad.append(f"{name}: S1 {s1[i]:.3f} < 0")
        elif s1[i] - st[i] > math.hypot(c1[i], ct[i]):
            bad.append(f"{name}: S1 {s1[i]:.3f} > ST {st[i]:.3f}")
    worst = float(np.nanmax(np.concatenate([c1, ct]))) if np.any(np.isfinite(c1)) else math.inf
    factor = 4.0 if bad else 1.0
    if worst > SOBOL_CONF_MAX:
        bad.append(f"± up to {worst:.3g} > {SOBOL_CONF_MAX:g}")
        factor = max(factor, (worst / SOBOL_CONF_MAX) ** 2 if math.isfinite(worst) else 64.0)
    if not bad:
        return None
    suggest = 2 ** math.ceil(math.log2(base_samples * max(factor, 2.0)))
    return (f"Sobol' indices from {base_samples} base samples are not resolved ({'; '.join(bad)}); "
            f"use sensitivity_samples = {suggest} or more")


# --------------------------------------------------------------------------- the runs

def rows(kind: str, settings: Settings, z_circ: int, start: int, stop: int) -> np.ndarray:
    """Raw variables of rows start..stop: of the plain Monte Carlo (kind "mc", :func:`draw`) or of the
    Saltelli design of the sensitivity (kind "sobol"); both depend on the seed only, so a cluster
    worker makes the same rows as this process."""
    if kind == "mc":
        return draw(settings, z_circ, start, stop)
    return saltelli(settings, z_circ)[start:stop]


_SALTELLI: dict = {}


def saltelli(settings: Settings, z_circ: int) -> np.ndarray:
    """SALib's Saltelli design (sensitivity_samples base samples, no second order), kept per process
    under what it depends on: the active tolerances, the base samples, the seed and Z_G."""
    key = (settings.active(), settings.sensitivity_samples, settings.seed, z_circ)
    if key not in _SALTELLI:
        import warnings
        from SALib.sample import sobol as sobol_sample
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _SALTELLI.clear()
            _SALTELLI[key] = sobol_sample.sample(sobol_problem(settings, z_circ), settings.sensitivity_samples,
                                                 calc_second_order=False, seed=settings.seed)
    return _SALTELLI[key]


CPU_BATCH = 64       # samples a backend call when the study gives no batch: a CPU backend, or a cluster
GPU_BATCH = 2048     # a GPU backend here (each sample Z_G · n_w engagements: ≈ 800 000 designs a call)


def batch_size(settings: Settings, backend, cluster=None) -> int:
    """Samples per backend call: the study's ``batch``, else GPU_BATCH where this process's backend
    runs on a GPU (``backend.gpu``; a smaller batch leaves most of the GPU idle: BENCHMARKS.md), else
    CPU_BATCH (also on a cluster, whose workers choose their own backends: give ``batch`` there).
    The samples and every number do not depend on it."""
    if settings.batch is not None:
        return settings.batch
    return GPU_BATCH if cluster is None and getattr(backend, "gpu", False) else CPU_BATCH


def evaluate_batch(kind: str, nominal: M.Design, settings: Settings, start: int, stop: int, backend,
                   opts: R.Options) -> dict:
    """Per-sample metrics (kernels.teeth.reduce_rows keys) of rows start..stop, in one backend call."""
    design, errors = gears(nominal, settings, rows(kind, settings, int(nominal.z_circ), start, stop))
    return T.evaluate_teeth(design, errors, backend, opts)


PREPARE_AHEAD = 4         # on a GPU, batches whose host side is made meanwhile, at least (0: none)
PREPARE_PROCESSES = 0     # ... by this many worker processes (0: threads of this one; None: automatic)
QUEUE_AHEAD = 1           # batches whose kernels are queued before the one before them is read (0: none)


def prepare_processes() -> int:
    """Processes that make a GPU Monte Carlo's batches ahead: PREPARE_PROCESSES, or where that is
    None a quarter of the host's CPUs, at most 4 (0 below 8 CPUs). 0 (the default): threads of this
    process, whose NumPy shares one interpreter lock. Workers are spawned, and a spawned worker
    imports the main script again: a script that sets this needs the ``if __name__ == "__main__":``
    guard (Python's multiprocessing); should a worker die, this process evaluates the rest."""
    if PREPARE_PROCESSES is not None:
        return int(PREPARE_PROCESSES)
    return min(4, I.host_threads() // 4) if I.host_threads() >= 8 else 0


def prepare_batch(kind: str, nominal: M.Design, settings: Settings, start: int, stop: int, backend,
                  opts: R.Options):
    """(design, errors, prepared) of rows start..stop: the gears and kernels.teeth.prepare_teeth's host
    side of their evaluation (None where the backend makes nothing ahead); NumPy only, any thread."""
    design, errors = gears(nominal, settings, rows(kind, settings, int(nominal.z_circ), start, stop))
    return design, errors, T.prepare_teeth(design, errors, backend, opts)


class _Preparing:
    """A backend's stand-in in a worker process: ``gpu`` and ``prepare`` (its preparer), all that
    kernels.teeth.prepare_teeth reads."""
    gpu = True

    def __init__(self, make):
        self.prepare = make


def prepare_elsewhere(kind: str, nominal: M.Design, settings: Settings, start: int, stop: int, make,
                      opts: R.Options):
    """:func:`prepare_batch` in a worker process, with the backend's ``preparer()`` function ``make``."""
    return prepare_batch(kind, nominal, settings, start, stop, _Preparing(make), opts)


_workers: dict = {}       # processes -> ProcessPoolExecutor, started once per process


def _stop_workers():
    """At exit: the workers stopped and dropped while the interpreter is whole (an executor collected
    during its teardown reports an ignored AttributeError)."""
    while _workers:
        _, pool = _workers.popitem()
        pool.shutdown(wait=True, cancel_futures=True)


def _worker_start(threads: int):
    os.environ["SWG_HOST_THREADS"] = str(threads)


def _process_pool(count: int):
    """A ProcessPoolExecutor of ``count`` spawned workers (no CUDA context or thread is forked), kept
    for later runs of this process; each builds inputs on its share of the host's cores."""
    if count not in _workers:
        import atexit
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        if not _workers:
            atexit.register(_stop_workers)
        _workers[count] = ProcessPoolExecutor(count, mp_context=multiprocessing.get_context("spawn"),
                                              initializer=_worker_start,
                                              initargs=(max(1, I.host_threads() // (count + 1)),))
    return _workers[count]


def _ahead(kind, nominal, settings, starts, size, stop, backend, opts):
    """(start, metrics) of each batch in order, the host side of the next batches made meanwhile, so
    that a GPU's kernels of one batch run while the host makes the next ones' inputs: by
    :func:`prepare_processes` worker processes (the backend's ``preparer``), else on PREPARE_AHEAD
    threads of this process (NumPy releases the interpreter lock in its loops, not between them).
    Each batch's kernels are queued (kernels.teeth.submit_teeth) before the one before it is read
    (QUEUE_AHEAD), so that the GPU runs them while the host reads and reduces the results before.
    The same numbers as :func:`evaluate_batch` one after another (kernels.backends.base.Backend.prepare).
    Should a worker process die, the rest is evaluated here, batch after batch (the next run starts
    new workers)."""
    make = getattr(backend, "preparer", lambda: None)()
    count = prepare_processes() if make is not None else 0
    if count > 0:
        pool, local, depth = _process_pool(count), None, max(PREPARE_AHEAD, count + 1)
        task = lambda a: pool.submit(prepare_elsewhere, kind, nominal, settings, a, min(a + size, stop), make, opts)
    else:
        local = pool = ThreadPoolExecutor(PREPARE_AHEAD, thread_name_prefix="swg-mc-prepare")
        depth = PREPARE_AHEAD
        task = lambda a: pool.submit(prepare_batch, kind, nominal, settings, a, min(a + size, stop), backend, opts)
    todo = iter(starts)
    queue = deque()
    queued = deque()            # batches whose kernels are queued, not yet read (QUEUE_AHEAD at most)
    broken = False
    try:
        for a in itertools.islice(todo, depth):
            queue.append((a, task(a)))
        while queue:
            a, fut = queue.popleft()
            made = None
            if not broken:
                try:
                    made = fut.result()
                except BrokenProcessPool:       # a worker died (killed, out of memory): the rest here
                    broken = True
                    _workers.pop(count, None)
                    for _, f in queue:
                        f.cancel()
            if not broken:
                for b in itertools.islice(todo, 1):
                    queue.append((b, task(b)))
            elif not queue:
                queue.extend((b, None) for b in itertools.islice(todo, 1))
            if made is None:
                job = Done(evaluate_batch(kind, nominal, settings, a, min(a + size, stop), backend, opts))
            elif made[2] is None:
                job = Done(T.evaluate_teeth(made[0], made[1], backend, opts))
            else:
                job = T.submit_teeth(made[0], backend, made[2])
            queued.append((a, job))
            while len(queued) > QUEUE_AHEAD:
                b, job = queued.popleft()
                yield b, job.result()
        while queued:
            b, job = queued.popleft()
            yield b, job.result()
    finally:
        for _, fut in queue:
            if fut is not None:
                fut.cancel()
        if local is not None:
            local.shutdown(wait=True, cancel_futures=True)


def batch_task(start: int, job: dict) -> dict:
    """One batch on a Dask worker (explorer.cluster), with that worker's backend."""
    from .cluster import worker_backend
    backend = worker_backend(job["backend"], job["precision"])
    stop = min(start + job["batch"], job["stop"])
    return evaluate_batch(job["kind"], job["nominal"], job["settings"], start, stop, backend, job["opts"])


def nominal_task(_, job: dict) -> dict:
    """The nominal design, every tooth, on a Dask worker with that worker's backend."""
    from .cluster import worker_backend
    return T.evaluate_teeth(job["nominal"], None, worker_backend(job["backend"], job["precision"]), job["opts"])


def evaluate_rows(kind: str, nominal: M.Design, settings: Settings, start: int, stop: int, backend,
                  opts: R.Options, on_batch=None, cluster=None) -> dict:
    """Per-sample metrics of rows start..stop in batches of :func:`batch_size`: here, or as tasks on a
    cluster (``cluster``: (explorer.cluster.Pool, backend spec, precision, resources)); the numbers
    are the same either way and for every batch size."""
    size = batch_size(settings, backend, cluster)
    starts = list(range(start, stop, size))
    parts = {}
    if cluster is None and getattr(backend, "gpu", False) and len(starts) > 1 and PREPARE_AHEAD > 0:
        for a, part in _ahead(kind, nominal, settings, starts, size, stop, backend, opts):
            parts[a] = part
            if on_batch:
                on_batch(min(size, stop - a))
    elif cluster is None:
        for a in starts:
            parts[a] = evaluate_batch(kind, nominal, settings, a, min(a + size, stop), backend, opts)
            if on_batch:
                on_batch(min(size, stop - a))
    else:
        pool, spec, precision, resources = cluster
        job = {"kind": kind, "nominal": nominal, "settings": settings, "stop": stop, "opts": opts,
               "backend": spec, "precision": precision, "batch": size}
        for a, done in pool.imap_unordered(batch_task, starts, args=(job,), resources=resources,
                                           prefix=f"swg-mc-{kind}"):
            parts[a] = done.result
            if on_batch:
                on_batch(min(size, stop - a))
    return {k: np.concatenate([parts[a][k] for a in starts]) for k in parts[starts[0]]}


def sample_count_done(settings: Settings, n: int, k: int) -> bool:
    """Whether n samples with k interfering are enough: the fixed count, or the target interval width
    (at most max_samples)."""
    if settings.ci_width is None:
        return n >= settings.samples
    if n >= settings.max_samples:
        return True
    lo, hi = wilson(k, n, settings.confidence)
    return n >= 16 and (hi - lo) <= settings.ci_width


def sobol_problem(settings: Settings, z_circ: int) -> dict:
    """SALib problem: every raw variable with its distribution, grouped by tolerance."""
    names, bounds, dists, groups = [], [], [], []
    by_name = {t.name: t for t in settings.active()}
    for name, var in columns(settings, z_circ):
        t = by_name[name]
        names.append(f"{name}.{var}")
        groups.append(name)
        if var == "phase":
            bounds.append([0.0, 2 * math.pi]); dists.append("unif")
        elif t.dist == "normal":
            bounds.append([t.mean, t.scale]); dists.append("norm")
        else:
            bounds.append([t.mean - t.scale, t.mean + t.scale]); dists.append("unif")
    return {"num_vars": len(names), "names": names, "bounds": bounds, "dists": dists, "groups": groups}


def sensitivity(nominal: M.Design, settings: Settings, backend, opts: R.Options, on_batch=None,
                cluster=None) -> dict | None:
    """Sobol' indices (S1, ST and their confidence half widths) of min gap for each active tolerance,
    from SALib's Saltelli design with ``sensitivity_samples`` base samples; None when fewer than two
    tolerances vary or sensitivity = "none"."""
    act = settings.active()
    if settings.sensitivity == "none" or len(act) < 2:
        return None
    import warnings
    from SALib.analyze import sobol as sobol_analyze
    problem = sobol_problem(settings, int(nominal.z_circ))
    X = saltelli(settings, int(nominal.z_circ))
    check_samples(nominal, settings, X)
    y = evaluate_rows("sobol", nominal, settings, 0, X.shape[0], backend, opts, on_batch, cluster)["min_gap"] * UM
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        si = sobol_analyze.analyze(problem, y, calc_second_order=False, seed=settings.seed,
                                   conf_level=settings.confidence)
    names = [t.name for t in act]
    return {"names": names, "S1": np.asarray(si["S1"], float), "S1_conf": np.asarray(si["S1_conf"], float),
            "ST": np.asarray(si["ST"], float), "ST_conf": np.asarray(si["ST_conf"], float),
            "evaluations": int(X.shape[0]), "variance_um2": float(np.var(y))}


def run_design(nominal: M.Design, settings: Settings, backend, opts: R.Options, progress=None,
               cluster=None) -> dict:
    """The Monte Carlo of one nominal design: samples (raw variables X, per-sample metrics), their
    summary and the sensitivity. ``progress(n)`` is called after each batch; ``cluster``: see
    :func:`evaluate_rows` (the same numbers as here)."""
    z_g = int(nominal.z_circ)
    t0 = time.perf_counter()
    parts_x, parts_m = [], []
    n = k = 0
    step = settings.samples if settings.ci_width is None else max(settings.batch or CPU_BATCH, 256)
    while True:
        stop = min(n + step, settings.samples if settings.ci_width is None else settings.max_samples)
        X = draw(settings, z_g, n, stop)
        check_samples(nominal, settings, X)
        m = evaluate_rows("mc", nominal, settings, n, stop, backend, opts, progress, cluster)
        parts_x.append(X)
        parts_m.append(m)
        n = stop
        k += int(np.sum(m["min_gap"] < 0))
        if sample_count_done(settings, n, k):
            break
    X = np.concatenate(parts_x)
    metrics = {key: np.concatenate([p[key] for p in parts_m]) for key in parts_m[0]}
    t_mc = time.perf_counter() - t0
    out = {"X": X, "metrics": metrics, "summary": summary(metrics, opts.margin_gap, settings.confidence),
           "mc_s": t_mc}
    t1 = time.perf_counter()
    out["sensitivity"] = sensitivity(nominal, settings, backend, opts, progress, cluster)
    out["sensitivity_s"] = time.perf_counter() - t1
    if cluster is None:
        nom = T.evaluate_teeth(nominal, None, backend, opts)
    else:
        pool, spec, precision, resources = cluster
        job = {"nominal": nominal, "opts": opts, "backend": spec, "precision": precision}
        nom = next(iter(pool.imap_unordered(nominal_task, [0], args=(job,), resources=resources,
                                            prefix="swg-mc-nominal")))[1].result
    out["nominal"] = {key: float(np.asarray(v).reshape(-1)[0]) for key, v in nom.items()}
    return out
