"""The HDF5 store of a study: one dataset per metric over (x_flex, x_circ, w0) with HDF5 dimension
scales (readable by ``xarray.open_dataset(path, engine="h5netcdf")``), NaN until computed, and a
per-chunk ``done`` mask for resuming.

Clearances are stored in µm, ψ in degrees, the axes in mm (x_* dimensionless), thresholds in µm.
While a run writes, the file is in SWMR mode so that a killed writer leaves a readable file; a file
whose writer was killed is rebuilt (copied) on resume, since HDF5 refuses to reopen it for writing.
"""
from __future__ import annotations

import math
import os
import time

import h5py
import numpy as np

from .study import AXES, UM, Study

# metric → (unit in the file, long name, factor from the kernels' units)
METRICS = {
    "min_h_rg": ("um", "minimum clearance flexspline tip corners to circular spline (h_RG)", UM),
    "psi_h_rg": ("degree", "wave generator angle of min h_RG", math.degrees(1.0)),
    "min_h_gr": ("um", "minimum clearance circular spline tip corners to flexspline (h_GR)", UM),
    "psi_h_gr": ("degree", "wave generator angle of min h_GR", math.degrees(1.0)),
    "min_gap": ("um", "minimum gap between the whole outlines", UM),
    "psi_gap": ("degree", "wave generator angle of min gap", math.degrees(1.0)),
    "backlash": ("um", "backlash at psi = 0 (left + right flank)", UM),
    "radial_major_tip": ("um", "radial clearance at the major axis, flexspline tip", UM),
    "radial_major_root": ("um", "radial clearance at the major axis, flexspline root", UM),
    "radial_minor_tip": ("um", "radial clearance at the minor axis, flexspline tip", UM),
}
CURVES = {"h_rg": "clearance h_RG over the cycle", "h_gr": "clearance h_GR over the cycle",
          "gap": "gap between the whole outlines over the cycle"}
DATASETS = tuple(METRICS) + ("engaged_teeth", "feasible")
TIMING_ATTRS = ("created", "finished", "elapsed_s", "compute_s", "sessions", "designs_per_s")


def slabs(shape, a, b):
    """Rectangular hyperslabs (tuples of slices) covering flat C-order indices a..b of ``shape``."""
    if a >= b:
        return
    if len(shape) == 1:
        yield (slice(a, b),)
        return
    inner = int(np.prod(shape[1:]))
    i0, r0 = divmod(a, inner)
    i1, r1 = divmod(b, inner)
    if i0 == i1:
        for s in slabs(shape[1:], r0, r1):
            yield (slice(i0, i0 + 1),) + s
        return
    if r0:
        for s in slabs(shape[1:], r0, inner):
            yield (slice(i0, i0 + 1),) + s
        i0 += 1
    if i1 > i0:
        yield (slice(i0, i1),) + tuple(slice(0, n) for n in shape[1:])
    if r1:
        for s in slabs(shape[1:], 0, r1):
            yield (slice(i1, i1 + 1),) + s


def study_attrs(study: Study) -> dict:
    g = study.gear
    a = {f"gear_{k}": v for k, v in g.items()}
    a["gear_module_mm"] = a.pop("gear_module")
    a["harmonics_mm"] = (np.array(study.harmonics, dtype=float).reshape(-1, 3))
    if study.neutral_radius_mm is not None:
        a["neutral_radius_mm"] = study.neutral_radius_mm
    a.update(psi_samples=study.psi_samples, engaged_thresholds_um=np.array(study.engaged_thresholds_um),
             margin_h_rg_um=study.margins_um["h_rg"], margin_h_gr_um=study.margins_um["h_gr"],
             margin_gap_um=study.margins_um["gap"], backend_spec=study.backend,
             precision=study.precision, chunk_designs=study.chunk_designs, n_chunks=study.n_chunks,
             n_designs=study.n_designs, psi_resolved=int(study.psi_resolved),
             study_file=os.path.abspath(study.path), study_text=study.text, study_sha256=study.sha256)
    return a


LOCK_WAIT_S = 10.0     # how long a writer waits for a reader's HDF5 file lock to go


class StoreLocked(OSError):
    """The store stays locked by another process (a reader holding it open) past LOCK_WAIT_S."""


def open_write(path: str, mode: str = "r+") -> h5py.File:
    """h5py.File(path, mode, libver="latest"), waiting up to LOCK_WAIT_S while another process holds
    the file's HDF5 lock (a reader such as `swg info` or a progress poller opening it at that
    moment); then StoreLocked, one line naming the file."""
    deadline = time.monotonic() + LOCK_WAIT_S
    while True:
        try:
            return h5py.File(path, mode, libver="latest")
        except OSError as e:
            if "unable to lock file" not in str(e):
                raise
            if time.monotonic() > deadline:
                raise StoreLocked(f"{path}: held open by another program (HDF5 file lock) for "
                                  f"{LOCK_WAIT_S:.0f} s; close it and run again") from None
            time.sleep(0.05)


def open_read(path: str) -> h5py.File:
    """Open a store for reading, also one whose writer was killed."""
    try:
        return h5py.File(path, "r")
    except OSError as e:
        if "already open for write" not in str(e):
            raise
        return h5py.File(path, "r", swmr=True)


def create(path: str, study: Study, meta: dict) -> None:
    """A new store, every dataset NaN-filled, no chunk done. ``meta``: provenance attributes."""
    dtype = np.float64 if study.precision == "float64" else np.float32
    shape = study.shape
    with open_write(path, "w") as f:
        coords = {}
        for name in AXES:
            c = f.create_dataset(name, data=study.axes[name])
            c.attrs["units"] = "mm" if name == "w0" else "1"
            c.attrs["long_name"] = {"x_flex": "flexspline profile shift coefficient",
                                    "x_circ": "circular spline profile shift coefficient",
                                    "w0": "wave generator radial deformation"}[name]
            c.make_scale(name)
            coords[name] = c
        t = f.create_dataset("threshold", data=np.array(study.engaged_thresholds_um))
        t.attrs.update(units="um", long_name="engaged-teeth gap threshold")
        t.make_scale("threshold")
        ch = f.create_dataset("chunk", data=np.arange(study.n_chunks, dtype=np.int64))
        ch.attrs.update(long_name="chunk of the flattened (x_flex, x_circ, w0) grid, C order")
        ch.make_scale("chunk")

        def make(name, extra_shape=(), extra_dims=(), dt=dtype, fill=np.nan):
            d = f.create_dataset(name, shape=shape + extra_shape, dtype=dt, chunks=True,
                                 compression="gzip", fillvalue=fill)
            for i, ax in enumerate(AXES):
                d.dims[i].attach_scale(coords[ax])
            for j, sc in enumerate(extra_dims):
                d.dims[3 + j].attach_scale(sc)
            return d

        for name, (units, long_name, _) in METRICS.items():
            make(name).attrs.update(units=units, long_name=long_name)
        make("engaged_teeth", (len(study.engaged_thresholds_um),), (t,)).attrs.update(
            units="1", long_name="number of teeth with gap below the threshold (mean over the cycle)")
        make("feasible", dt=np.int8, fill=-1).attrs.update(
            units="1", long_name="feasible (no interference, every minimum above its margin)",
            flag_values=np.array([-1, 0, 1], dtype=np.int8),
            flag_meanings="not_computed infeasible feasible")
        if study.psi_resolved:
            psi = f.create_dataset("psi", data=np.degrees(study.psi_grid()))
            psi.attrs.update(units="degree", long_name="wave generator angle")
            psi.make_scale("psi")
            for name, long_name in CURVES.items():
                make(name, (study.psi_samples,), (psi,)).attrs.update(units="um", long_name=long_name)
        done = f.create_dataset("done", shape=(study.n_chunks,), dtype=np.uint8, fillvalue=0)
        done.dims[0].attach_scale(ch)
        done.attrs["long_name"] = "1 where the chunk's designs are written"
        f.attrs.update(study_attrs(study))
        f.attrs.update({k: v for k, v in meta.items() if v is not None})
        f.attrs["complete"] = 0


def recover(path: str, study: Study) -> None:
    """Rebuild a store whose writer was killed (HDF5 will not reopen it for writing): a fresh file
    with the same attributes and every dataset copied, then renamed over the old one."""
    tmp = path + ".recover"
    with open_read(path) as src:
        meta = {k: v for k, v in src.attrs.items()}
        create(tmp, study, meta)
        with open_write(tmp) as dst:
            dst.attrs.update(meta)
            names = list(DATASETS) + (list(CURVES) if study.psi_resolved else [])
            for name in names:
                for i in range(study.shape[0]):
                    dst[name][i] = src[name][i]
            dst["done"][...] = src["done"][...]
    os.replace(tmp, path)


class Writer:
    """Writes chunks into an existing store (SWMR mode while open)."""

    def __init__(self, path: str, study: Study):
        self.study = study
        try:
            self.f = open_write(path)
        except OSError as e:
            if "already open for write" not in str(e):
                raise
            recover(path, study)
            self.f = open_write(path)
        self.f.swmr_mode = True
        self.done = self.f["done"]

    def pending(self) -> list[int]:
        return [int(k) for k in np.flatnonzero(self.done[...] == 0)]

    def write(self, k: int, res: dict, curves: dict | None = None) -> None:
        """Chunk k's results (kernel units: mm, rad), then flush, then mark it done, flush."""
        s = self.study
        a = k * s.chunk_designs
        b = min(a + s.chunk_designs, s.n_designs)
        arrays = {name: np.asarray(res[name], dtype=float) * fac for name, (_, _, fac) in METRICS.items()}
        arrays["engaged_teeth"] = np.asarray(res["engaged_teeth"], dtype=float)
        arrays["feasible"] = np.asarray(res["feasible"]).astype(np.int8)
        if curves:
            arrays.update({name: np.asarray(v, dtype=float) * UM for name, v in curves.items()})
        for sl in slabs(s.shape, a, b):
            lo = int(np.ravel_multi_index(tuple(x.start for x in sl), s.shape)) - a
            n = int(np.prod([x.stop - x.start for x in sl]))
            blk = tuple(x.stop - x.start for x in sl)
            for name, v in arrays.items():
                ds = self.f[name]
                ds[sl] = v[lo:lo + n].reshape(blk + v.shape[1:]).astype(ds.dtype)
        self.f.flush()
        self.done[k] = 1
        self.f.flush()

    def close(self) -> None:
        self.f.close()


def finish(path: str, session: dict) -> None:
    """Mark a store complete (and add this session's timing) once every chunk is done.
    ``session["attrs"]``, if given: attributes of this session that replace earlier ones (the cluster)."""
    with open_write(path) as f:
        f.attrs.update(session.get("attrs") or {})
        prev = float(f.attrs.get("compute_s", 0.0))
        f.attrs["compute_s"] = prev + session["compute_s"]
        f.attrs["elapsed_s"] = float(f.attrs.get("elapsed_s", 0.0)) + session["elapsed_s"]
        f.attrs["sessions"] = int(f.attrs.get("sessions", 0)) + 1
        f.attrs["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        total = float(f.attrs["compute_s"])
        f.attrs["designs_per_s"] = f.attrs["n_designs"] / total if total > 0 else 0.0
        f.attrs["complete"] = int(bool(np.all(f["done"][...] == 1)))
