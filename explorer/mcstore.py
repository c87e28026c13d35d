"""The HDF5 file of a tolerance Monte Carlo (``swg mc``): written here (:func:`write`), read here
(:func:`read_summary` for ``swg info``, :func:`load_design` for ``swg plot mc``), its layout checked
here (:func:`file_problem`). The runs themselves: explorer.montecarlo.

HDF5 layout (lengths in µm, angles in degrees): root attributes (kind = "swg montecarlo", the study
text and its sha256, the settings as JSON, seed, backend, precision, device, versions, created);
one group ``design_K`` per nominal design with its attributes (x_flex, x_circ, w0_mm, nominal metrics,
P(interference) and P(infeasible) with their Wilson bounds, samples, timing), ``inputs`` (samples ×
raw variables, the column names in attribute ``columns``, units in ``units``), one dataset per
per-sample metric, ``quantiles`` / ``min_gap_quantiles`` / ``backlash_quantiles`` and, when computed, a
``sensitivity`` group (names, S1, S1_conf, ST, ST_conf). The ``quantiles`` dataset's attribute
``min_samples`` is the sample count that resolves each quantile; the root attribute ``warnings`` (JSON)
holds the warnings of the run (statistics the samples do not support), as printed on stderr.

The file is written to PATH.part and renamed over PATH once complete (a failure leaves an existing
PATH as it was).
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import platform
import time

import h5py
import numpy as np

from kernels import model as M

from . import montecarlo as MC
from .schema import UM
from .store import COMPRESSION, HDF5_SIGNATURE, open_read
from .version import __version__

KIND = "swg montecarlo"         # the root attribute ``kind`` of every file written here
LENGTHS = ("min_h_rg", "min_h_gr", "min_gap", "backlash", "radial_major_tip", "radial_major_root",
           "radial_minor_tip")
ANGLES = ("psi_h_rg", "psi_h_gr", "psi_gap")


class McFileError(ValueError):
    """A file that the readers here cannot take: ``param`` names what is wrong (the file, or the option
    that chose a design), ``rule`` says what (one line)."""

    def __init__(self, param: str, rule: str):
        super().__init__(f"{param}: {rule}")
        self.param, self.rule = param, rule


def is_hdf5(path: str) -> bool:
    """Whether ``path`` starts with the HDF5 signature (a study store or a swg mc file, or another)."""
    try:
        with open(path, "rb") as f:
            return f.read(8) == HDF5_SIGNATURE
    except OSError:
        return False


def is_mc_file(path: str) -> bool:
    """Whether ``path`` is a file written by swg mc (HDF5 with kind = "swg montecarlo")."""
    if not is_hdf5(path):
        return False
    try:
        with h5py.File(path, "r") as f:
            kind = f.attrs.get("kind", "")
            return (kind.decode() if isinstance(kind, bytes) else str(kind)) == KIND
    except OSError:
        return False


def write(path, study, settings, results, backend, precision, elapsed, overwrite=False, described=None,
          workers=None, warnings=()):
    """The HDF5 file of a Monte Carlo run, written to PATH.part and renamed over PATH only once
    complete: a failure removes the .part and leaves an existing PATH as it was."""
    tmp = path + ".part"
    if os.path.lexists(tmp):
        os.remove(tmp)
    try:
        _write(tmp, study, settings, results, backend, precision, elapsed, described, workers, warnings)
        os.replace(tmp, path)
    except BaseException:
        if os.path.lexists(tmp):
            os.remove(tmp)
        raise


def _write(tmp, study, settings, results, backend, precision, elapsed, described, workers, warnings):
    """The file's contents (the layout above) into ``tmp``."""
    settings_json = json.dumps({**{k: v for k, v in dataclasses.asdict(settings).items() if k != "tolerances"},
                                "tolerances": [dataclasses.asdict(t) for t in settings.tolerances]})
    with h5py.File(tmp, "w") as f:
        a = f.attrs
        a.update(kind=KIND, study_file=os.path.abspath(study.path), study_text=study.text,
                 study_sha256=study.sha256, settings=settings_json, seed=settings.seed,
                 kinematics=study.kinematics, cam=study.cam, cam_offset_mm=study.cam_offset_mm,
                 confidence=settings.confidence, backend=described or backend.describe(),
                 backend_spec=str(backend.name) if not workers else "cluster",
                 device=str(getattr(backend, "device_name", backend.device)) if not workers else described,
                 precision=precision, cluster_tasks=json.dumps(workers or {}),
                 model_version=M.MODEL_VERSION, explorer_version=__version__, numpy_version=np.__version__,
                 h5py_version=h5py.__version__, python_version=platform.python_version(),
                 created=time.strftime("%Y-%m-%dT%H:%M:%S%z"), elapsed_s=elapsed, n_designs=len(results),
                 units="lengths in um, angles in degree", warnings=json.dumps(list(warnings)))
        for k, (nom, res) in enumerate(results):
            g = f.create_group(f"design_{k}")
            s = res["summary"]
            g.attrs.update(x_flex=nom["x_flex"], x_circ=nom["x_circ"], w0_mm=nom["w0"],
                           samples=s["samples"], interfering=s["interfering"],
                           p_interference=s["p_interference"], p_interference_low=s["p_interference_low"],
                           p_interference_high=s["p_interference_high"], infeasible=s["infeasible"],
                           p_infeasible=s["p_infeasible"], p_infeasible_low=s["p_infeasible_low"],
                           p_infeasible_high=s["p_infeasible_high"], mc_s=res["mc_s"],
                           sensitivity_s=res["sensitivity_s"])
            for key, v in res["nominal"].items():
                scale = UM if key in LENGTHS else (math.degrees(1.0) if key in ANGLES else 1.0)
                g.attrs[f"nominal_{key}"] = v * scale
            cols = MC.columns(settings, int(study.gear["z_circ"]))
            ds = g.create_dataset("inputs", data=res["X"], **COMPRESSION)
            ds.attrs["columns"] = json.dumps([f"{n}.{v}" for n, v in cols])
            ds.attrs["units"] = json.dumps([("rad" if v == "phase" else MC.TOLERANCES[n][0] or "1") for n, v in cols])
            for key, v in res["metrics"].items():
                v = np.asarray(v)
                if key in LENGTHS:
                    d = g.create_dataset(key, data=v * UM, **COMPRESSION); d.attrs["units"] = "um"
                elif key in ANGLES:
                    d = g.create_dataset(key, data=np.degrees(v), **COMPRESSION); d.attrs["units"] = "degree"
                else:
                    g.create_dataset(key, data=v.astype(np.int32) if v.dtype == bool else v, **COMPRESSION)
            q = g.create_dataset("quantiles", data=s["quantiles"])
            q.attrs["min_samples"] = s["quantile_min_samples"]     # resolved when samples ≥ this
            g.create_dataset("min_gap_quantiles", data=s["min_gap_quantiles"] * UM).attrs["units"] = "um"
            g.create_dataset("backlash_quantiles", data=s["backlash_quantiles"] * UM).attrs["units"] = "um"
            sens = res["sensitivity"]
            if sens is not None:
                h = g.create_group("sensitivity")
                h.attrs.update(method="Sobol' (SALib, Saltelli design, tolerances as groups)",
                               base_samples=settings.sensitivity_samples, evaluations=sens["evaluations"],
                               variance_um2=sens["variance_um2"])
                h.create_dataset("names", data=np.array(sens["names"], dtype=h5py.string_dtype()))
                for key in ("S1", "S1_conf", "ST", "ST_conf"):
                    h.create_dataset(key, data=sens[key])


# --------------------------------------------------------------------------- the file's layout

ROOT_ATTRS = ("n_designs", "seed", "confidence", "backend")
DESIGN_ATTRS = ("x_flex", "x_circ", "w0_mm", "samples", "p_interference", "p_interference_low",
                "p_interference_high", "nominal_min_gap")
DESIGN_DATA = ("min_gap",)


def file_problem(f) -> str | None:
    """What an open file of kind "swg montecarlo" lacks of the layout that the readers (swg plot mc,
    swg info) use, in words ("design_0: missing group"), or None when it is all there."""
    number = lambda v: isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) \
        and math.isfinite(float(v))
    for key in ROOT_ATTRS:
        if key not in f.attrs:
            return f"missing root attribute {key}"
    if not number(f.attrs["confidence"]) or not 0 < f.attrs["confidence"] < 1:
        return f"root attribute confidence must be a number in (0, 1) (got {f.attrs['confidence']!r})"
    n = f.attrs["n_designs"]
    if not isinstance(n, (int, np.integer)) or n < 1:
        return f"root attribute n_designs must be a whole number ≥ 1 (got {n!r})"
    for k in range(int(n)):
        name = f"design_{k}"
        g = f.get(name)
        if not isinstance(g, h5py.Group):
            return f"{name}: missing group (n_designs = {int(n)}; a truncated file?)"
        for key in DESIGN_ATTRS:
            if key not in g.attrs:
                return f"{name}: missing attribute {key}"
            if not number(g.attrs[key]):
                return f"{name}: attribute {key} must be a finite number (got {g.attrs[key]!r})"
        for key in DESIGN_DATA:
            d = g.get(key)
            if not isinstance(d, h5py.Dataset) or d.ndim != 1 or d.size < 1 or d.dtype.kind not in "fiu":
                return f"{name}: missing dataset {key} (numbers, one per sample)"
    return None


def _text(v):
    return v.decode() if isinstance(v, bytes) else v


def read_summary(path: str) -> tuple[dict, list[dict]]:
    """What ``swg info`` shows of a swg mc file: its root attributes (text decoded) and the attributes
    of each design group, in order. Opened as a study store is (explorer.store.open_read); McFileError
    (the file) when its layout is incomplete (:func:`file_problem`), OSError when it is no HDF5 file."""
    with open_read(path) as f:
        problem = file_problem(f)
        if problem:
            raise McFileError(path, f"incomplete swg mc file: {problem}")
        attrs = {k: _text(v) for k, v in f.attrs.items()}
        designs = [dict(f[f"design_{k}"].attrs) for k in range(int(attrs["n_designs"]))]
    return attrs, designs


def load_design(path: str, design: int = 0, option: str = "--design") -> dict:
    """One design of a swg mc file, as ``swg plot mc`` draws it: ``attrs`` (the design group's
    attributes: summary and nominal values, lengths in µm), ``min_gap`` [µm] per sample,
    ``confidence``, ``backend`` (root attributes) and ``sensitivity`` (names, S1, S1_conf, ST, ST_conf,
    base_samples; None when not computed). McFileError naming the file when it is no HDF5 file, no swg
    mc file or an incomplete one, naming ``option`` when the file holds no design ``design``."""
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise McFileError(path, f"not an HDF5 file ({e})".splitlines()[0]) from None
    with f:
        if f.attrs.get("kind") != KIND:
            raise McFileError(path, "not a swg mc file (written by swg mc)")
        problem = file_problem(f)
        if problem:
            raise McFileError(path, f"incomplete swg mc file: {problem}")
        n = int(f.attrs["n_designs"])
        if not 0 <= design < n:
            raise McFileError(option, f"must lie in 0..{n - 1} (the file holds {n} designs)")
        g = f[f"design_{design}"]
        out = {"attrs": dict(g.attrs), "min_gap": g["min_gap"][...], "confidence": float(f.attrs["confidence"]),
               "backend": str(f.attrs["backend"]), "sensitivity": None}
        if "sensitivity" in g:
            h = g["sensitivity"]
            out["sensitivity"] = {"names": [x.decode() if isinstance(x, bytes) else str(x) for x in h["names"][...]],
                                  **{k: h[k][...] for k in ("S1", "S1_conf", "ST", "ST_conf")},
                                  "base_samples": int(h.attrs["base_samples"])}
    return out
