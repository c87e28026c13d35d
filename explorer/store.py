"""The HDF5 store of a study: one dataset per metric over (x_flex, x_circ, w0) with HDF5 dimension
scales (readable by ``xarray.open_dataset(path, engine="h5netcdf")``), NaN until computed, and a
per-chunk ``done`` mask for resuming.

Clearances are stored in µm, ψ in degrees, the axes in mm (x_* dimensionless), thresholds in µm.
The kinematics model of every result is in the attributes ``kinematics``, ``cam``, ``cam_offset_mm``
[mm]; a file without them was written before swg recorded the model and holds first-order results
with the cosine cam (:func:`model_of_attrs`).
While a run writes, the file is in SWMR mode so that a killed writer leaves a readable file; a file
whose writer was killed is rebuilt (copied) on resume, since HDF5 refuses to reopen it for writing.
Every dataset carries a Fletcher-32 checksum, so a damaged chunk is named on reading (:func:`read`).

The tooth-strength datasets (issue 18, :func:`study_datasets`): ``tip_land_flex``, ``tip_land_circ``,
``root_thickness_flex`` [mm], ``backlash_arcmin``, with a rim thickness ``rim_strain`` [1] and with a
Young's modulus ``rim_stress`` [MPa], ``engaged_near_min`` (per threshold, when the study computes it)
and ``constraints_met`` (int8 like ``feasible``, when the study has constraints; ``feasible`` is then
the clearance verdict AND ``constraints_met``). The strength inputs and the limits are attributes
(``strength_*``, ``constraints_*``). A file written before has none of them: it is read as it is and
resumed writing only the datasets it has (:class:`Writer`, :func:`recover`).

Every HDF5 file of a study is opened here: written by :func:`create`, :class:`Writer`, :func:`finish`
and :func:`recover`; read through :class:`Reader` (arrays and attributes out, never an h5py object;
explorer.results builds the query API on it), :func:`read_attrs` and :func:`read_datasets`. The Monte
Carlo file has its own module, explorer.mcstore; no other module of the explorer imports h5py.

Files beside the output ``OUT.h5`` (sidecars, :func:`sidecar`):

* ``OUT.h5.lock`` — held (``fcntl.flock``) by the one run writing OUT.h5, for the whole run; a second
  run on the same output is refused (:class:`OutputBusy`). Removed when the run ends.
* ``OUT.h5.creating`` — a new store while it is created; renamed to its name only once complete, so
  a partial file never carries the output's name. One left by a killed run is removed by the next.
* ``OUT.h5.overwrite`` — the new run of ``swg run --overwrite``; it replaces OUT.h5 only once complete
  (the old file stays until then). The same ``--overwrite`` command resumes it; one begun from another
  study, backend or precision is started over.
* ``OUT.h5.recover`` — the copy made by :func:`recover`, renamed over OUT.h5 when complete.
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import math
import os
import resource
import time

import h5py
import numpy as np

from kernels.model import CAMS, KINEMATICS, format_bytes

from .schema import MODEL_KEYS, UNRECORDED_MODEL
from .study import AXES, UM, Study, StudyError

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
DATASETS = tuple(METRICS) + ("engaged_teeth", "feasible")       # in every store
# the tooth-strength metrics of kernels.strength.metrics: metric → (unit, long name, factor from the
# kernels' units); each present in a store only as study_datasets says
STRENGTH = {
    "tip_land_flex": ("mm", "tip land width of the flexspline tooth (arc thickness on its tip circle, "
                      "ISO 21771 s_a; <= 0: pointed)", 1.0),
    "tip_land_circ": ("mm", "tip land width of the circular spline tooth (arc thickness on its tip circle, "
                      "ISO 21771 s_a; <= 0: pointed)", 1.0),
    "root_thickness_flex": ("mm", "chordal thickness of the flexspline tooth at its root form circle "
                            "max(r_fR, r_bR)", 1.0),
    "backlash_arcmin": ("arcmin", "backlash at psi = 0 as angular lost motion of the flexspline "
                        "(backlash / r_bR)", 1.0),
    "rim_strain": ("1", "peak bending strain of the flexspline rim over a turn, (t_rim/2)|kappa - 1/r_m| "
                   "(rim thickness: attribute strength_rim_thickness_mm)", 1.0),
    "rim_stress": ("MPa", "peak bending stress of the flexspline rim, E rim_strain (E: attribute "
                   "strength_youngs_modulus_gpa)", 1.0),
}
NEAR_MIN = "engaged_near_min"
CONSTRAINTS_MET = "constraints_met"
ALL_DATASETS = DATASETS + tuple(STRENGTH) + (NEAR_MIN, CONSTRAINTS_MET)   # every per-design dataset, in order
STRENGTH_ATTRS = {"rim_thickness_mm": "strength_rim_thickness_mm",
                  "youngs_modulus_gpa": "strength_youngs_modulus_gpa"}   # Study field → attribute
CONSTRAINT_ATTRS = {f: f"constraints_{f}" for f in ("min_tip_land_m", "min_root_thickness_m",
                                                    "max_rim_strain", "max_rim_stress_mpa")}


def study_datasets(study: Study) -> tuple:
    """The per-design datasets a new store of ``study`` holds (ψ-resolved curves aside), in
    ALL_DATASETS order: DATASETS, the tip lands, root thickness and backlash in arcmin always,
    ``rim_strain`` with a rim thickness, ``rim_stress`` with a Young's modulus too,
    ``engaged_near_min`` when the study computes it, ``constraints_met`` when it has constraints."""
    out = list(DATASETS) + ["tip_land_flex", "tip_land_circ", "root_thickness_flex", "backlash_arcmin"]
    if study.rim_thickness_mm is not None:
        out.append("rim_strain")
        if study.youngs_modulus_gpa is not None:
            out.append("rim_stress")
    if study.engaged_near_min:
        out.append(NEAR_MIN)
    if study.constraints.any:
        out.append(CONSTRAINTS_MET)
    return tuple(out)


def constraints_text(study: Study) -> str:
    """The study's constraints as ``min_tip_land_m = 0.25, max_rim_strain = 0.002`` ("" for none)."""
    return ", ".join(f"{f} = {getattr(study.constraints, f):g}" for f in CONSTRAINT_ATTRS
                     if getattr(study.constraints, f) is not None)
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
    a.update(zip(MODEL_KEYS, study.model))          # kinematics, cam, cam_offset_mm (MODEL.md §2)
    a.update(psi_samples=study.psi_samples, engaged_thresholds_um=np.array(study.engaged_thresholds_um),
             margin_h_rg_um=study.margins_um["h_rg"], margin_h_gr_um=study.margins_um["h_gr"],
             margin_gap_um=study.margins_um["gap"], backend_spec=study.backend,
             precision=study.precision, chunk_designs=study.chunk_designs, n_chunks=study.n_chunks,
             n_designs=study.n_designs, psi_resolved=int(study.psi_resolved),
             study_file=os.path.abspath(study.path), study_text=study.text, study_sha256=study.sha256)
    for f, name in STRENGTH_ATTRS.items():          # the strength inputs and the limits, when given
        if getattr(study, f) is not None:
            a[name] = float(getattr(study, f))
    for f, name in CONSTRAINT_ATTRS.items():
        if getattr(study.constraints, f) is not None:
            a[name] = float(getattr(study.constraints, f))
    return a


def model_of_attrs(attrs, path: str) -> tuple:
    """(kinematics, cam, cam_offset_mm) that the results of a store were computed with, from its
    attributes; a file written before swg recorded the model (none of the attributes) was computed with
    UNRECORDED_MODEL (first-order kinematics, cosine cam: MODEL.md §2.2). StudyError (output.path)
    when the attributes are of the wrong type or name no model."""
    if not any(k in attrs for k in MODEL_KEYS):
        return UNRECORDED_MODEL
    kin = attr(attrs, "kinematics", str, path, UNRECORDED_MODEL[0])
    cam = attr(attrs, "cam", str, path, UNRECORDED_MODEL[1])
    offset = attr(attrs, "cam_offset_mm", float, path, 0.0)
    if kin not in KINEMATICS or cam not in CAMS:
        raise StudyError("output.path", f"{path}: attributes kinematics = {kin!r}, cam = {cam!r} name no model "
                         "of this swg (changed by another program?); use --overwrite to compute the file again")
    return (kin, cam, offset)


def model_recorded(attrs) -> bool:
    """Whether a store's attributes record its kinematics model (files written before do not)."""
    return any(k in attrs for k in MODEL_KEYS)


LOCK_WAIT_S = 10.0     # how long a writer waits for a reader's HDF5 file lock to go
METADATA_ROOM = 16384  # bytes a chunk's write may add to the file besides its data chunks (index, flushes)
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
# the filters of every result dataset: HDF5's byte shuffle, then gzip at level 1 (both built into every
# HDF5 library: any reader opens the file without a plugin; faster and smaller than plain gzip at level
# 4, BENCHMARKS.md); a file written before keeps its own filters when resumed.
COMPRESSION = dict(compression="gzip", compression_opts=1, shuffle=True)
CHUNK_VALUES = 1 << 18        # values of one HDF5 chunk at most (1 MB of float32)
MIN_CHUNK_DESIGNS = 1024      # designs of one HDF5 chunk at least (where the values allow)


def chunk_shape(shape, chunk_designs: int, extra=()) -> tuple:
    """The HDF5 chunk shape of a result dataset over the grid ``shape`` (x_flex, x_circ, w0) with
    trailing dimensions ``extra`` (thresholds, ψ samples), whole in every chunk: a block of
    consecutive designs of the flattened C order, (c, n_circ, n_w0), (1, c, n_w0) or (1, 1, c), of
    about ``chunk_designs`` designs (at least MIN_CHUNK_DESIGNS, at most CHUNK_VALUES values).

    The runner writes a chunk of the study (chunk_designs consecutive designs) at a time and flushes
    it; an HDF5 chunk is compressed and written whole each time a write touches it, and in SWMR mode
    the old copy's space is never reused. A block of consecutive designs is touched by the writes of
    its own designs only (those of about 1 + its size / chunk_designs writes), where h5py's own
    chunk shape, a box across the grid, is touched by many more (BENCHMARKS.md: tens of rewrites of
    each chunk, a file many times its size). MIN_CHUNK_DESIGNS keeps a study's one large write (a
    GPU's group) from paying for many small chunks."""
    want = max(1, min(max(int(chunk_designs), MIN_CHUNK_DESIGNS), CHUNK_VALUES // int(np.prod(extra))))
    c = [1] * len(shape)
    for i in reversed(range(len(shape))):       # whole trailing axes, then part of one
        c[i] = min(want, int(shape[i]))
        if want < shape[i]:
            break
        want //= int(shape[i])
    return tuple(c) + tuple(int(e) for e in extra)


class StoreFailure(OSError):
    """A run that cannot go on for a reason outside the input (exit code 1, one line naming the file)."""


class MarkedOpen(StoreFailure):
    """An HDF5 file that its header marks as open for plain (not SWMR) writing, by a program that
    was killed or still runs without SWMR: HDF5 opens it in no mode. swg's own writers open in SWMR
    mode (:func:`open_write`), so only another program or a swg before 2026-12-23 leaves one.
    ``reason``: the message without the file's name."""

    def __init__(self, path: str):
        self.reason = ("HDF5 marks it open for writing by a program that did not close it (killed, or "
                       "still running); once none writes it, clear the mark with `h5clear -s FILE` "
                       "(HDF5's tools) and run again")
        super().__init__(f"{path}: {self.reason}")


def why_unreadable(e: BaseException) -> str:
    """The one-line reason an HDF5 file ``e`` was raised for cannot be read as a swg file."""
    if isinstance(e, MarkedOpen):
        return e.reason
    return f"not a swg study file ({e})".splitlines()[0]


class StoreLocked(StoreFailure):
    """The store stays locked by another process (a reader holding it open) past LOCK_WAIT_S."""


class OutputBusy(StoreFailure):
    """Another run holds the output's lock file: it is writing this file."""


class NoSpace(StoreFailure):
    """A write failed for want of room (full disk, quota, file size limit). ``abandoned``: the HDF5
    file failed mid-write and must not be closed (HDF5 would retry its writes); the process should end
    without closing it, which leaves it as a kill would: every chunk marked done is kept."""

    def __init__(self, message: str, abandoned: bool = False):
        super().__init__(message)
        self.abandoned = abandoned


class DamagedData(StudyError):
    """A dataset of a store that fails its checksum (or another HDF5 filter) on reading."""


def _room_errno(e: BaseException) -> int | None:
    """ENOSPC, EFBIG or EDQUOT when ``e`` (an OSError, or an h5py error quoting the C library's
    errno) says a write found no room; else None."""
    codes = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)
    if isinstance(e, OSError) and e.errno in codes:
        return e.errno
    text = str(e)
    for c in codes:
        if f"errno = {c}," in text:
            return c
    return None


def no_space(path: str, e: BaseException, abandoned: bool = False, doing: str = "writing") -> NoSpace | None:
    """The NoSpace error of a write of ``path`` that failed with ``e``, or None for another failure."""
    code = _room_errno(e)
    if code is None:
        return None
    why = {errno.ENOSPC: "no space left on device", errno.EDQUOT: "disk quota exceeded",
           errno.EFBIG: "file size limit reached (ulimit -f)"}[code]
    tail = ("; the chunks written so far are kept: make room and run the same command to resume"
            if doing == "writing" else "; make room and run again")
    return NoSpace(f"{why} {doing} {path}{tail}", abandoned)


def sidecar(path: str, suffix: str) -> str:
    """``path + suffix`` in the same folder, or, when that name is longer than the folder allows,
    a shorter one made from a hash of the output's name (``.swg-<sha1>`` + suffix)."""
    folder, base = os.path.split(os.path.abspath(path))
    name = base + suffix
    try:
        limit = os.pathconf(folder or "/", "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    if len(os.fsencode(name)) > limit:
        name = ".swg-" + hashlib.sha1(os.fsencode(base)).hexdigest()[:20] + suffix
    return os.path.join(folder, name)


SIDECARS = (".lock", ".creating", ".overwrite", ".recover")


def remove_stale(path: str) -> None:
    """Remove what killed runs left beside ``path`` (``.creating``, ``.recover``); call with the lock
    held, when no run can be writing them."""
    for suffix in (".creating", ".recover"):
        try:
            os.remove(sidecar(path, suffix))
        except FileNotFoundError:
            pass


class RunLock:
    """The lock of one run on an output: ``fcntl.flock`` (exclusive, not waiting) on ``OUT.h5.lock``
    for as long as the run lasts; the kernel drops it when the process ends, even by SIGKILL, so a
    stale lock file is simply locked again. A second run meets :class:`OutputBusy`."""

    def __init__(self, path: str):
        self.path = path
        self.lock_path = sidecar(path, ".lock")
        self.fd = None

    def __enter__(self) -> "RunLock":
        while True:
            try:
                fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as e:
                raise StudyError("output.path", f"{self.path}: cannot create files in "
                                 f"{os.path.dirname(self.lock_path)} ({e.strerror or e})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                try:
                    pid = os.read(fd, 32).decode(errors="replace").strip()
                except OSError:
                    pid = ""
                os.close(fd)
                raise OutputBusy(f"{self.path}: a run is writing this file{f' (pid {pid})' if pid else ''}; "
                                 "wait for it to end, or write to another output") from None
            # the file may have been removed by the run that held it just before: lock the one in place
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.lock_path))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self.fd = fd
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            try:
                os.remove(self.lock_path)       # still locked: no other run holds this file now
            except OSError:
                pass
            os.close(self.fd)
            self.fd = None


def is_ours(path: str) -> bool:
    """Whether ``path`` is an HDF5 file written by swg (a study store or a Monte Carlo file): what
    ``--overwrite`` may replace."""
    try:
        with open(path, "rb") as fh:
            if fh.read(8) != HDF5_SIGNATURE:
                return False
        with open_read(path) as f:
            a = f.attrs
            return "study_sha256" in a or "explorer_version" in a or str(a.get("kind", "")) == "swg montecarlo"
    except (OSError, KeyError, ValueError):
        return False


def check_output(path: str, study_path: str | None = None) -> str:
    """The real path of a run's output ``path`` (a symbolic link to a file is followed), after the
    checks that need no writing: its folder exists and is a folder, its name fits the file system, it
    is not a folder, a dangling link or the study file itself. StudyError (output.path) otherwise."""
    key = "output.path"
    if os.path.islink(path) and not os.path.exists(path):
        raise StudyError(key, f"{path} is a symbolic link to {os.readlink(path)}, which does not exist; "
                         "remove the link or choose another output")
    real = os.path.realpath(path)
    folder, base = os.path.split(real)
    if not base:
        raise StudyError(key, f"{path} names a folder, not a file")
    if not os.path.isdir(folder):
        what = "is not a folder" if os.path.exists(folder) else "does not exist"
        raise StudyError(key, f"the folder {folder} {what} (swg creates the file, not its folder)")
    try:
        limit = os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    if len(os.fsencode(base)) > limit:
        raise StudyError(key, f"the file name is {len(os.fsencode(base))} bytes long; this file system "
                         f"allows at most {limit}")
    if len(os.fsencode(real)) >= 4096:
        raise StudyError(key, f"the path is {len(os.fsencode(real))} bytes long; at most 4095")
    if os.path.isdir(real):
        raise StudyError(key, f"{path} is a folder")
    if study_path and os.path.exists(real) and os.path.exists(study_path) and os.path.samefile(real, study_path):
        raise StudyError(key, f"{path} is the study file itself; choose another output")
    return real


def read(f: h5py.File, name: str, sel=Ellipsis) -> np.ndarray:
    """``f[name][sel]``, naming the dataset (DamagedData, one line) when HDF5 cannot read it: a
    Fletcher-32 checksum that fails, or another filter (gzip) that fails on a damaged chunk."""
    try:
        return f[name][sel]
    except OSError as e:
        text = str(e)
        if any(w in text.lower() for w in ("filter returned failure", "checksum", "can't read data",
                                           "can't synchronously read data", "read failed")):
            raise DamagedData(f.filename, f"dataset {name} is damaged (HDF5: "
                              f"{text.splitlines()[0][:120]}); compute the file again with "
                              "swg run --overwrite") from None
        raise


def attr(attrs, name: str, kind, path: str, default=None):
    """Attribute ``name`` as ``kind`` (int, float or str), or ``default`` when absent; StudyError
    (output.path) when another program wrote it as something else (``complete = "yes"``)."""
    if name not in attrs:
        return default
    v = attrs[name]
    if isinstance(v, bytes):
        v = v.decode(errors="replace")
    try:
        if kind is str:
            if not isinstance(v, str):
                raise TypeError
            return v
        if isinstance(v, (str, bool)) or np.ndim(v) != 0:
            raise TypeError
        out = kind(v)
        if kind is int and out != v:
            raise TypeError
        return out
    except (TypeError, ValueError):
        raise StudyError("output.path", f"{path}: attribute {name} is {v!r}, not {kind.__name__} "
                         "(changed by another program?); use --overwrite to compute the file again") from None


def _open_swmr_write(path: str) -> h5py.File:
    """An existing file opened read-write in SWMR mode from its first instant (libver latest).
    h5py's File(path, "r+") followed by ``swmr_mode = True`` marks the file open for plain writing in
    between: a kill there (or while attributes are written) leaves a file HDF5 refuses to open at
    all, SWMR reading included ("file is not already open for SWMR writing")."""
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_libver_bounds(h5py.h5f.LIBVER_LATEST, h5py.h5f.LIBVER_LATEST)
    fid = h5py.h5f.open(os.fsencode(path), h5py.h5f.ACC_RDWR | h5py.h5f.ACC_SWMR_WRITE, fapl=fapl)
    return h5py.File(fid)


def open_write(path: str, mode: str = "r+") -> h5py.File:
    """h5py.File(path, mode, libver="latest"), waiting up to LOCK_WAIT_S while another process holds
    the file's HDF5 lock (a reader such as `swg info` or a progress poller opening it at that
    moment); then StoreLocked, one line naming the file. Mode "r+" opens the file in SWMR mode
    (:func:`_open_swmr_write`), so that a writer killed at any moment leaves a file that SWMR
    readers open and :func:`recover` rebuilds (a file whose superblock predates SWMR, which swg never
    writes, is opened plainly); mode "w" creates a file (a sidecar, renamed only once closed)."""
    deadline = time.monotonic() + LOCK_WAIT_S
    while True:
        try:
            if mode == "r+":
                try:
                    return _open_swmr_write(path)
                except OSError as e:      # a file made without libver latest: SWMR impossible
                    if "superblock version for SWMR" not in str(e):
                        raise
            return h5py.File(path, mode, libver="latest")
        except OSError as e:
            if "unable to lock file" not in str(e):
                raise
            if time.monotonic() > deadline:
                raise StoreLocked(f"{path}: held open by another program (HDF5 file lock) for "
                                  f"{LOCK_WAIT_S:.0f} s; close it and run again") from None
            time.sleep(0.05)


def open_read(path: str) -> h5py.File:
    """Open a store for reading, also one whose writer was killed (SWMR); MarkedOpen for a file
    marked open for plain writing."""
    try:
        return h5py.File(path, "r")
    except OSError as e:
        if "already open for write" not in str(e):
            raise
    try:
        return h5py.File(path, "r", swmr=True)
    except OSError as e:
        if "not already open for SWMR writing" in str(e):
            raise MarkedOpen(path) from None
        raise


class Reader:
    """An HDF5 file of swg (a study store, or any other) open for reading through :func:`open_read`,
    handing out NumPy arrays and plain values only: ``attrs`` (the root attributes as stored),
    ``name in reader``, :meth:`read` (a dataset, DamagedData naming a damaged one), :meth:`units`.
    A context manager; :meth:`close` closes the file."""

    def __init__(self, path: str):
        self.path = str(path)
        self._f = open_read(self.path)

    def __enter__(self) -> "Reader":
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        if self._f:
            self._f.close()
            self._f = None

    def __contains__(self, name: str) -> bool:
        return name in self._f

    @property
    def attrs(self) -> dict:
        """The root attributes, as h5py gives them (text may be bytes)."""
        return dict(self._f.attrs.items())

    def read(self, name: str, sel=Ellipsis) -> np.ndarray:
        """Dataset ``name`` (or a selection of it) as an array: :func:`read`."""
        return read(self._f, name, sel)

    def units(self, name: str):
        """The ``units`` attribute of dataset ``name`` as stored ("" when it has none); KeyError
        when there is no such dataset."""
        return self._f[name].attrs.get("units", "")


def read_attrs(path: str) -> dict:
    """The root attributes of an HDF5 file, as h5py gives them (OSError when it is no HDF5 file)."""
    with open_read(path) as f:
        return dict(f.attrs)


def dataset_names(path: str) -> set:
    """The names of the root datasets of an HDF5 file (OSError when it is no HDF5 file)."""
    with open_read(path) as f:
        return set(f.keys())


def read_datasets(path: str, names) -> dict:
    """Whole datasets of a store by name (:func:`read`: DamagedData naming a damaged one)."""
    with open_read(path) as f:
        return {name: read(f, name) for name in names}


def library_versions() -> dict:
    """The versions of h5py and of the HDF5 library it writes with (provenance attributes)."""
    return {"h5py_version": h5py.__version__, "hdf5_version": h5py.version.hdf5_version}


_ABANDONED = []    # HDF5 files whose writes failed: kept referenced so that nothing closes them


def _abandon(f: h5py.File) -> None:
    _ABANDONED.append(f)


@contextlib.contextmanager
def _closed_or_abandoned(f: h5py.File, path: str, doing: str):
    """Close ``f`` after the block; when the block fails for want of room, abandon ``f`` instead
    (closing it makes HDF5 flush into the full disk: tracebacks, then a segfault) and raise NoSpace."""
    try:
        yield f
    except BaseException as e:
        err = no_space(path, e, abandoned=True, doing=doing)
        if err is None:
            f.close()
            raise
        _abandon(f)
        raise err from None
    f.close()


def create(path: str, study: Study, meta: dict, datasets=None) -> None:
    """A new store, every dataset NaN-filled, no chunk done. ``meta``: provenance attributes;
    ``datasets``: the per-design datasets to make (default :func:`study_datasets`; :func:`recover`
    passes those of the file it rebuilds).
    Written as ``path.creating`` and renamed to ``path`` once complete (atomic: a kill leaves either
    no ``path`` or the whole new store); NoSpace when the disk is full."""
    tmp = sidecar(path, ".creating")
    try:
        os.remove(tmp)
    except FileNotFoundError:
        pass
    try:
        f = open_write(tmp, "w")
    except OSError as e:
        raise no_space(path, e, doing="creating") or e
    try:
        with _closed_or_abandoned(f, path, "creating"):
            _build(f, study, meta, datasets)
    except NoSpace:
        try:
            os.remove(tmp)
        except OSError:
            pass
        raise
    os.replace(tmp, path)


def _build(f: h5py.File, study: Study, meta: dict, datasets=None) -> None:
    datasets = study_datasets(study) if datasets is None else tuple(datasets)
    dtype = np.float64 if study.precision == "float64" else np.float32
    shape = study.shape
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
        d = f.create_dataset(name, shape=shape + extra_shape, dtype=dt,
                             chunks=chunk_shape(shape, study.chunk_designs, extra_shape),
                             fletcher32=True, fillvalue=fill, **COMPRESSION)
        for i, ax in enumerate(AXES):
            d.dims[i].attach_scale(coords[ax])
        for j, sc in enumerate(extra_dims):
            d.dims[3 + j].attach_scale(sc)
        return d

    for name, (units, long_name, _) in METRICS.items():
        make(name).attrs.update(units=units, long_name=long_name)
    make("engaged_teeth", (len(study.engaged_thresholds_um),), (t,)).attrs.update(
        units="1", long_name="number of teeth with gap below the threshold (mean over the cycle)")
    limits = constraints_text(study)
    fe = make("feasible", dt=np.int8, fill=-1)
    fe.attrs.update(
        units="1", long_name="feasible (no interference, every minimum above its margin"
        + (", and constraints_met: the tooth-strength constraints)" if limits and CONSTRAINTS_MET in datasets
           else ")"),
        flag_values=np.array([-1, 0, 1], dtype=np.int8),
        flag_meanings="not_computed infeasible feasible")
    if limits and CONSTRAINTS_MET in datasets:
        fe.attrs["constraints"] = limits
    for name, (units, long_name, _) in STRENGTH.items():
        if name in datasets:
            make(name).attrs.update(units=units, long_name=long_name)
    if NEAR_MIN in datasets:
        make(NEAR_MIN, (len(study.engaged_thresholds_um),), (t,)).attrs.update(
            units="1", long_name="number of teeth with gap below the design's minimum gap (at least 0) plus "
            "the threshold (mean over the cycle)")
    if CONSTRAINTS_MET in datasets:
        make(CONSTRAINTS_MET, dt=np.int8, fill=-1).attrs.update(
            units="1", long_name="every tooth-strength constraint met (" + limits + ")", constraints=limits,
            flag_values=np.array([-1, 0, 1], dtype=np.int8), flag_meanings="not_computed violated met")
    if study.psi_resolved:
        psi = f.create_dataset("psi", data=np.degrees(study.psi_grid()))
        psi.attrs.update(units="degree", long_name="wave generator angle")
        psi.make_scale("psi")
        for name, long_name in CURVES.items():
            make(name, (study.psi_samples,), (psi,)).attrs.update(units="um", long_name=long_name)
    done = f.create_dataset("done", shape=(study.n_chunks,), dtype=np.uint8, fillvalue=0,
                            chunks=True, fletcher32=True)
    done.dims[0].attach_scale(ch)
    done.attrs["long_name"] = "1 where the chunk's designs are written"
    f.attrs.update(study_attrs(study))
    f.attrs.update({k: v for k, v in meta.items() if v is not None})
    f.attrs["complete"] = 0


def recover(path: str, study: Study) -> None:
    """Rebuild a store whose writer was killed (HDF5 will not reopen it for writing): a fresh file
    with the same attributes and every dataset copied, then renamed over the old one. Call it with
    the output's RunLock held (no writer alive). The copy holds the datasets and attributes of the old
    file, no more (a file written before the tooth-strength datasets stays without them)."""
    tmp = sidecar(path, ".recover")
    with open_read(path) as src:
        meta = {k: v for k, v in src.attrs.items()}
        have = [n for n in ALL_DATASETS if n in src]
        create(tmp, study, meta, have)
        dst = open_write(tmp)
        with _closed_or_abandoned(dst, path, "recovering"):
            for k in [k for k in dst.attrs if k not in meta]:
                del dst.attrs[k]
            dst.attrs.update(meta)
            names = have + (list(CURVES) if study.psi_resolved else [])
            for name in names:
                for i in range(study.shape[0]):
                    dst[name][i] = read(src, name, i)
            dst["done"][...] = read(src, "done")
    os.replace(tmp, path)


class Writer:
    """Writes chunks into an existing store (SWMR mode while open). A write that finds no room
    raises NoSpace(abandoned=True) and leaves the file as a kill would (the process must then end
    without closing it: HDF5 would retry the failed writes on closing)."""

    def __init__(self, path: str, study: Study):
        self.study = study
        self.path = path
        self.abandoned = False
        try:
            self.f = open_write(path)
        except OSError as e:
            if "already open for write" not in str(e):
                raise
            recover(path, study)
            self.f = open_write(path)       # in SWMR mode (open_write)
        self.done = self.f["done"]
        # opened once and kept: a dataset closed after a failed write would retry it (and print);
        # DATASETS are in every store, the strength datasets only where the file has them (a file
        # written before them is resumed without them)
        self.ds = {name: self.f[name] for name in DATASETS + (tuple(CURVES) if study.psi_resolved else ())}
        self.ds.update({name: self.f[name] for name in ALL_DATASETS if name not in self.ds and name in self.f})

    def _span(self, k: int, last: int | None = None) -> tuple[int, int]:
        """Flat design indices a..b of chunks k..last (default: chunk k alone)."""
        s = self.study
        last = k if last is None else last
        return k * s.chunk_designs, min((last + 1) * s.chunk_designs, s.n_designs)

    def room_needed(self, k: int, last: int | None = None) -> int:
        """An upper bound [bytes] of what writing chunks k..last (default: chunk k) can add to the
        file: every HDF5 chunk they touch, raw (a rewritten chunk moves to the end of the file; gzip
        never grows it by more than the allowance), and METADATA_ROOM for the index and the flushes."""
        s = self.study
        a, b = self._span(k, last)
        total = METADATA_ROOM
        for ds in self.ds.values():
            c = ds.chunks
            per_chunk = int(np.prod(c)) * ds.dtype.itemsize
            for sl in slabs(s.shape, a, b):
                n = 1
                for x, ci in zip(sl, c):
                    n *= -(-x.stop // ci) - x.start // ci
                total += n * (per_chunk + per_chunk // 100 + 64)
        return total

    def ensure_room(self, k: int, last: int | None = None) -> None:
        """NoSpace (the file left as it is, closed normally) when writing chunks k..last (default:
        chunk k) might not fit: the free space of the file system or the process's file size limit
        (ulimit -f). A write that then fails anyway (another program filled the disk) gives
        NoSpace(abandoned=True)."""
        need = self.room_needed(k, last)
        try:
            size = os.path.getsize(self.path)
            st = os.statvfs(os.path.dirname(os.path.abspath(self.path)))
            free = st.f_bavail * st.f_frsize
        except OSError:
            return
        soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
        why = None
        if soft != resource.RLIM_INFINITY and size + need > soft:
            why = f"the file size limit (ulimit -f, {format_bytes(soft)}) may not hold the next chunk"
        elif need > free:
            why = f"the {format_bytes(free)} free may not hold the next chunk"
        if why is not None:
            raise NoSpace(f"{why} of {self.path} (up to {format_bytes(need)} by a cautious estimate); the chunks "
                          "written so far are kept: make room and run the same command to resume")

    def pending(self) -> list[int]:
        return [int(k) for k in np.flatnonzero(read(self.f, "done") == 0)]

    def write(self, ks, res: dict, curves: dict | None = None) -> None:
        """The results of chunk ``ks`` (an int) or of the consecutive chunks ``ks`` (a list; ``res``
        and ``curves`` then hold their designs in order): kernel units, mm, rad, the strength metrics as
        kernels.strength.metrics gives them, ``constraints_met`` bool. Written, then flushed, then
        marked done, flushed: a kill leaves every chunk either done with its data or not done. Chunks
        that together might not fit (:meth:`ensure_room`) are written one by one. Only the datasets
        of the file are written (KeyError when ``res`` lacks one of them)."""
        ks = [ks] if isinstance(ks, (int, np.integer)) else [int(k) for k in ks]
        try:
            self.ensure_room(ks[0], ks[-1] if len(ks) > 1 else None)
        except NoSpace:
            if len(ks) == 1:
                raise
            a0 = self._span(ks[0])[0]
            for k in ks:
                a, b = self._span(k)
                cut = lambda d: None if d is None else {name: v[a - a0:b - a0] for name, v in d.items()}
                self.write(k, cut(res), cut(curves))
            return
        s = self.study
        a, b = self._span(ks[0], ks[-1])
        arrays = {name: np.asarray(res[name], dtype=float) * fac for name, (_, _, fac) in METRICS.items()}
        arrays["engaged_teeth"] = np.asarray(res["engaged_teeth"], dtype=float)
        arrays["feasible"] = np.asarray(res["feasible"]).astype(np.int8)
        for name, (_, _, fac) in STRENGTH.items():
            if name in self.ds:
                arrays[name] = np.asarray(res[name], dtype=float) * fac
        if NEAR_MIN in self.ds:
            arrays[NEAR_MIN] = np.asarray(res[NEAR_MIN], dtype=float)
        if CONSTRAINTS_MET in self.ds:
            arrays[CONSTRAINTS_MET] = np.asarray(res[CONSTRAINTS_MET]).astype(np.int8)
        if curves:
            arrays.update({name: np.asarray(v, dtype=float) * UM for name, v in curves.items()})
        try:
            for sl in slabs(s.shape, a, b):
                lo = int(np.ravel_multi_index(tuple(x.start for x in sl), s.shape)) - a
                n = int(np.prod([x.stop - x.start for x in sl]))
                blk = tuple(x.stop - x.start for x in sl)
                for name, v in arrays.items():
                    ds = self.ds[name]
                    ds[sl] = v[lo:lo + n].reshape(blk + v.shape[1:]).astype(ds.dtype)
            self.f.flush()
            self.done[ks[0]:ks[-1] + 1] = 1
            self.f.flush()
        except (OSError, RuntimeError) as e:
            err = no_space(self.path, e, abandoned=True)
            if err is None:
                raise
            self.abandoned = True
            _abandon(self)
            raise err from None

    def close(self) -> None:
        if not self.abandoned:
            self.f.close()


def finish(path: str, session: dict, name: str | None = None) -> None:
    """Mark a store complete (and add this session's timing) once every chunk is done.
    ``session["attrs"]``, if given: attributes of this session that replace earlier ones (the cluster).
    ``name``: the output's name in messages (``path`` may be its ``.overwrite`` sidecar)."""
    name = name or path
    f = open_write(path)
    try:
        a = f.attrs
        a.update(session.get("attrs") or {})
        a["compute_s"] = attr(a, "compute_s", float, name, 0.0) + session["compute_s"]
        a["elapsed_s"] = attr(a, "elapsed_s", float, name, 0.0) + session["elapsed_s"]
        a["sessions"] = attr(a, "sessions", int, name, 0) + 1
        a["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        total = float(a["compute_s"])
        a["designs_per_s"] = attr(a, "n_designs", int, name, 0) / total if total > 0 else 0.0
        a["complete"] = int(bool(np.all(read(f, "done") == 1)))
        f.close()
    except BaseException as e:
        err = no_space(name, e, abandoned=True)
        if err is None:
            f.close()
            raise
        _abandon(f)
        raise err from None
