"""``swg run``: evaluate a study chunk by chunk into its HDF5 store, resuming an interrupted run.

A chunk is a block of ``chunk_designs`` consecutive designs of the flattened (x_flex, x_circ, w0) grid
(C order). Each chunk is written, flushed, then marked done and flushed again, so a run killed at any
moment resumes without recomputing finished chunks, and gives the same file as an uninterrupted run.
On a GPU, consecutive pending chunks are evaluated together, up to GPU_DESIGNS designs a backend call
(:func:`chunk_groups`), and written together (store.Writer.write: done once their data is flushed)
by a thread of their own while the next group computes (:class:`_WriteBehind`); a kernel backend on
the CPU gets them together too, up to CPU_DESIGNS a call (:func:`call_designs`); a design's result
does not depend on its batch.
"""
from __future__ import annotations

import dataclasses
import json
import os
import platform
import signal
import sys
import threading
import time

import numpy as np

from kernels import model as M
from kernels import reference as R
from kernels import strength as KS
from kernels.backends import BackendError, get_backend

from .version import __version__
from . import store as S
from .schema import describe_model
from .study import StudyError, Study, check_output_space


def _existing(path: str):
    """attrs of an existing store, None when there is no file, {} when it is no readable HDF5 file."""
    if not os.path.lexists(path):
        return None
    try:
        return S.read_attrs(path)
    except S.MarkedOpen:
        raise
    except OSError:
        return {}


def plan(study: Study, overwrite: bool) -> str:
    """'new', 'overwrite' or 'resume' for the study's output file; refuses (StudyError) what must not
    happen: an output that cannot be a file (S.check_output), a file swg did not write (never
    replaced, even with --overwrite), a complete file without --overwrite, a file begun from another
    study, precision or kinematics model (:func:`resume_study`). The backend is compared once it is
    known (:func:`check_backend`)."""
    path = S.check_output(study.output_path, study.path)
    check_output_space(study, path, "output.path")       # again: -o may have moved the output
    attrs = _existing(path)
    if attrs is None:
        return "new"
    ours = "study_sha256" in attrs or S.is_ours(path)
    if not ours:
        raise StudyError("output.path", f"{path} exists and is not a file swg wrote; swg does not replace it "
                         "(not even with --overwrite): remove it yourself or choose another output")
    if overwrite:
        return "overwrite"
    if "study_sha256" not in attrs:
        raise StudyError("output.path", f"{path} is a swg file of another kind, not a study store; "
                         "use --overwrite to replace it")
    if S.attr(attrs, "complete", int, path, 0) == 1:
        raise StudyError("output.path", f"{path} is complete; use --overwrite to compute it again")
    resume_study(attrs, study, path)        # before the text's hash: a refused model says why
    resume_datasets(attrs, S.dataset_names(path), study, path)     # and refused strength inputs too
    old = S.attr(attrs, "study_sha256", str, path)
    if old != study.sha256:
        raise StudyError("output.path", f"{path} was begun from a different study file (sha256 {old[:12]}… "
                         f"≠ {study.sha256[:12]}…); cannot resume, use --overwrite to start over")
    begun = S.attr(attrs, "precision", str, path)
    if begun != study.precision:
        raise StudyError("--precision", f"{path} was begun in precision {begun}, not {study.precision}; "
                         f"resume with --precision {begun} or use --overwrite to start over")
    return "resume"


def resume_study(attrs: dict, study: Study, path: str, log=None) -> Study:
    """The study that resumes ``path``, whose kinematics model is the one the file's finished chunks
    were computed with, so that one file never holds two models (MODEL.md §2). The file's model is its
    attributes' (store.model_of_attrs: first-order kinematics, cosine cam for a file written before swg
    recorded the model). A study file that states no model (no kinematics, cam or cam_offset_mm in
    [wave_generator]) resumes with the file's: the same text (the file's sha256 says so) meant that
    model when the file was begun, and a default that changed since must not change its results
    halfway (``log`` then gets a warning line saying so). A study file that states another model is
    refused: StudyError naming the key that differs."""
    was = S.model_of_attrs(attrs, path)
    if was == study.model:
        return study
    old = "" if S.model_recorded(attrs) else " (written before swg recorded the model)"
    if not study.model_given:
        if log is not None:
            print(f"swg: warning: {path} was begun with {describe_model(*was)}{old}; resuming it keeps that "
                  f"model, so that the file holds one model (--overwrite computes it again with "
                  f"{describe_model(*study.model)}, the default now)", file=log)
        return dataclasses.replace(study, kinematics=was[0], cam=was[1], cam_offset_mm=was[2])
    key = next(f"wave_generator.{k}" for k, a, b in zip(("kinematics", "cam", "cam_offset_mm"), was, study.model)
               if a != b)
    raise StudyError(key, f"{path} was begun with {describe_model(*was)}{old}; this study asks for "
                     f"{describe_model(*study.model)}, and one file never holds two models: use --overwrite "
                     "to compute it again with the study's model, or write to another output.path")


def resume_datasets(attrs: dict, names, study: Study, path: str) -> Study:
    """The study that resumes ``path`` as far as the tooth-strength datasets go (store.study_datasets):
    a file's chunks all hold the same datasets, so a study asking for one the file lacks (a rim
    thickness, Young's modulus or constraints against a file begun without them, e.g. written before
    swg computed them) is refused, StudyError naming the study key, as is one whose strength inputs or
    limits differ from those the file records (``attrs``), or that omits them. A file without any of
    the strength datasets is resumed writing only the datasets it has (store.Writer). A study that
    does not state ``evaluation.engaged_near_min`` resumes with the file's choice (``names``: the
    file's datasets); one that states another is refused."""
    names = set(names)
    old = ("" if "tip_land_flex" in names else
           " (written before swg computed the tooth-strength metrics)")
    tail = ("; one file's chunks all hold the same datasets: use --overwrite to compute it again with "
            "this study, or write to another output.path")

    def same(key, attr_name, want, dataset, what):
        have = S.attr(attrs, attr_name, float, path)
        if want is None and have is None:
            return
        if want is not None and dataset not in names:
            raise StudyError(key, f"{path} was begun without {what}{old}; this study asks for it{tail}")
        if have is None or want is None or have != want:
            was = "none" if have is None else f"{have:g}"
            now = "none" if want is None else f"{want:g}"
            raise StudyError(key, f"{path} was begun with {key} = {was}; this study gives {now}{tail}")

    same("strength.rim_thickness_mm", S.STRENGTH_ATTRS["rim_thickness_mm"], study.rim_thickness_mm,
         "rim_strain", "the rim strain")
    same("strength.youngs_modulus_gpa", S.STRENGTH_ATTRS["youngs_modulus_gpa"], study.youngs_modulus_gpa,
         "rim_stress", "the rim stress")
    for f, attr_name in S.CONSTRAINT_ATTRS.items():
        same(f"constraints.{f}", attr_name, getattr(study.constraints, f), S.CONSTRAINTS_MET, "constraints")
    has = S.NEAR_MIN in names
    if study.engaged_near_min == has:
        return study
    if study.engaged_near_min_given:
        raise StudyError("evaluation.engaged_near_min", f"{path} was begun {'with' if has else 'without'} "
                         f"engaged_near_min{old if not has else ''}; this study sets it to "
                         f"{str(study.engaged_near_min).lower()}{tail}")
    return dataclasses.replace(study, engaged_near_min=has)


def _spec_for(backend: str, device: str, fallback: str) -> str:
    """A --backend value that selects the resolved ``backend`` on ``device`` (a file's attributes)."""
    if backend == "numpy":
        return "numpy"
    if backend == "warp" and device and ";" not in device:
        return f"warp:{device}"
    if backend == "opencl" and device and ";" not in device:
        return "opencl:" + device.split()[0]
    return fallback


def check_backend(attrs: dict, study: Study, meta: dict, path: str) -> None:
    """Refuse (StudyError) to resume ``path`` with a backend other than the one its finished chunks
    were computed with: what is compared is the backend that ran (name and device, stored as the
    ``backend`` and ``device`` attributes), not the --backend text, so a file begun with ``auto`` is
    resumed by ``auto`` or by the backend auto chose. Other backends agree with it only within the
    stated tolerances, and a resumed file is to equal an uninterrupted run bit for bit."""
    was = (S.attr(attrs, "backend", str, path, ""), S.attr(attrs, "device", str, path, ""))
    now = (str(meta["backend"]), str(meta["device"]))
    if was == now:
        return
    spec = S.attr(attrs, "backend_spec", str, path, "?")
    use = _spec_for(*was, fallback=spec)
    raise StudyError("--backend", f"{path} was begun with backend {spec} ({was[0]} on {was[1]}); this run's "
                     f"is {study.backend} ({now[0]} on {now[1]}); resume with --backend {use} (the same "
                     "numbers) or use --overwrite to start over")


def _resumable(path: str, study: Study, meta: dict) -> bool:
    """Whether ``path`` (an --overwrite run's sidecar) holds an unfinished run of this very study,
    precision and backend."""
    attrs = _existing(path)
    if not attrs:
        return False
    try:
        return (S.attr(attrs, "study_sha256", str, path) == study.sha256
                and S.attr(attrs, "precision", str, path) == study.precision
                and check_backend(attrs, study, meta, path) is None
                and resume_study(attrs, study, path) is not None
                and resume_datasets(attrs, S.dataset_names(path), study, path) is not None)
    except StudyError:
        return False


class Interrupted(KeyboardInterrupt):
    """The run stopped at the user's Ctrl-C, between two chunks; the file is resumable."""


class _StopOnSigint:
    """While a run lasts (in the main thread): the first SIGINT (Ctrl-C) asks it to stop once the
    chunk being computed is written (``requested``); a second one ends the process at once, as a kill
    would (the file stays resumable). No KeyboardInterrupt is raised at a random point, where Python
    may swallow it (inside a weakref callback or __del__)."""

    def __enter__(self):
        self.requested = False
        self.prev = None
        if threading.current_thread() is threading.main_thread():
            self.prev = signal.signal(signal.SIGINT, self._handler)
        return self

    def _handler(self, signum, frame):
        self.requested = True
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        try:
            os.write(2, b"\nswg: stopping after the chunk being computed (Ctrl-C again: at once)\n")
        except OSError:
            pass

    def __exit__(self, *exc):
        if self.prev is not None:
            signal.signal(signal.SIGINT, self.prev)


def chunk_bounds(study: Study, k: int) -> tuple[int, int]:
    """Flat design indices a..b of chunk k."""
    a = k * study.chunk_designs
    return a, min(a + study.chunk_designs, study.n_designs)


def strength_of_chunk(study: Study, backend, design: M.Design, res: dict) -> dict:
    """The tooth-strength metrics of a chunk's designs whose clearance ``res`` (``backend.evaluate``)
    is known, by kernels.strength.metrics (kernel units: mm, MPa): ``tip_land_flex``,
    ``tip_land_circ``, ``root_thickness_flex``, ``backlash_arcmin``; ``rim_strain`` with the study's
    rim thickness and ``rim_stress`` with its Young's modulus; ``engaged_near_min`` (n, t) when the
    study computes it (one more sweep per design, on ``backend``); ``constraints_met`` (bool) when the
    study has constraints. The rim strain depends on the wave generator alone, which in a study varies
    with w0 only (harmonics, neutral radius and model are the study's): it is computed once per distinct
    w0 of the chunk (kernels.strength.metrics on one design of each) and spread to its designs."""
    near = study.engaged_near_min
    st = KS.metrics(design, res, backend if near else None, study.options().engaged_thresholds if near else None,
                    study.psi_samples)
    keep = ["tip_land_flex", "tip_land_circ", "root_thickness_flex", "backlash_arcmin"]
    if near:
        keep.append(S.NEAR_MIN)
    if study.rim_thickness_mm is not None:
        n = M.batch_size(design)
        w0 = np.broadcast_to(np.asarray(design.w0, dtype=float), (n,))
        _, first, inverse = np.unique(w0, return_index=True, return_inverse=True)
        one = M.take_designs(design, first) if n > 1 else design
        rim = KS.metrics(one, {"backlash": np.broadcast_to(np.asarray(res["backlash"]), (n,))[first]},
                         rim_thickness=study.rim_thickness_mm, youngs_modulus_gpa=study.youngs_modulus_gpa)
        for name in ("rim_strain", "rim_stress"):
            if name in rim:
                st[name] = rim[name][np.asarray(inverse).reshape(-1)]
                keep.append(name)
    out = {name: st[name] for name in keep}
    if study.constraints.any:
        ok = study.constraints.met(study.gear["module"], st)
        out[S.CONSTRAINTS_MET] = ok
    return out


GPU_DESIGNS = 1 << 20    # designs a backend call on a GPU: several of the GPU pipeline's blocks
#                          (kernels.pipeline.PIPELINE_DESIGNS, 2^17), so that the host prepares one
#                          block while the GPU runs another


CPU_DESIGNS = 4096       # designs a call of a kernel backend on the CPU (Warp, OpenCL): each call costs
#                          its host preparation and launches, ≈ 10 ms a block (BENCHMARKS.md); a
#                          group takes a few seconds, so Ctrl-C still stops soon
WRITE_BEHIND = True      # on a GPU, write a group while the next one computes (_WriteBehind)


class _WriteBehind:
    """The writes of a run on a GPU, each in a thread of its own while the main thread computes the
    next group, so that the HDF5 store's compression overlaps the GPU's work (h5py releases the GIL
    while it writes a dataset).
    One write at a time, in the order given, with the same sequence as a write in the main thread
    (data, flush, done marks, flush: a kill leaves every chunk done with its data or not done); only
    the write's thread touches the file while it runs. :meth:`wait` returns what the last write was
    given once it is written, and raises its error (store.NoSpace, …) there."""

    def __init__(self, writer):
        self.writer = writer
        self.thread = None
        self.item = None
        self.error = None

    def start(self, ks, res, curves, extra) -> None:
        """Write chunks ``ks`` (Writer.write) in a new thread; the previous write must be waited for."""
        assert self.thread is None
        self.item = (ks, extra)
        self.thread = threading.Thread(target=self._write, args=(ks, res, curves), name="swg-write",
                                       daemon=True)
        self.thread.start()

    def _write(self, ks, res, curves) -> None:
        try:
            self.writer.write(ks, res, curves)
        except BaseException as e:      # noqa: BLE001 — raised in the main thread by wait()
            self.error = e

    def wait(self):
        """(ks, extra) of the write in flight once it is written; None when there is none."""
        if self.thread is None:
            return None
        self.thread.join()
        self.thread = None
        item, self.item = self.item, None
        if self.error is not None:
            e, self.error = self.error, None
            raise e
        return item


def group_designs(study: Study) -> int:
    """The most designs :func:`chunk_groups` puts in one backend call on a GPU: GPU_DESIGNS, halved
    while one call's memory (kernels.model.estimate_resources) would exceed half of what a chunk may
    take (MEMORY_FRACTION of the physical memory); one chunk (no grouping) for a study that stores
    the curves over ψ (they are computed by the reference, (n, ψ samples) arrays each)."""
    if study.psi_resolved:
        return study.chunk_designs
    limit = GPU_DESIGNS
    phys = M.physical_memory()
    while phys is not None and limit > study.chunk_designs and \
            M.estimate_resources(study.psi_samples, study.n_designs, limit)[0] > M.MEMORY_FRACTION * phys / 2:
        limit //= 2
    return limit


def call_designs(study: Study, backend) -> int:
    """The most designs :func:`chunk_groups` puts in one call of ``backend``: on a GPU
    :func:`group_designs`; on the CPU, a backend whose call has a cost of its own (``call_overhead``:
    the kernels) at most CPU_DESIGNS of those, the reference 0 (one chunk a call, as Ctrl-C finds it)."""
    if backend.gpu:
        return group_designs(study)
    if not backend.call_overhead:
        return 0
    return min(CPU_DESIGNS, group_designs(study))


def chunk_groups(study: Study, pending, limit: int) -> list:
    """The pending chunks (ascending) as the lists evaluated in one backend call each: runs of
    consecutive chunks of at most ``limit`` designs in all (:func:`call_designs`; at least one chunk:
    a chunk larger than that is one call; 0: one chunk a call)."""
    groups = []
    for k in pending:
        if groups and limit > 0:
            last = groups[-1]
            if k == last[-1] + 1 and chunk_bounds(study, k)[1] - chunk_bounds(study, last[0])[0] <= limit:
                last.append(k)
                continue
        groups.append([k])
    return groups


def group_bounds(study: Study, ks) -> tuple[int, int]:
    """Flat design indices a..b of chunk ``ks`` (an int) or of the consecutive chunks ``ks``."""
    ks = [ks] if isinstance(ks, (int, np.integer)) else ks
    return chunk_bounds(study, ks[0])[0], chunk_bounds(study, ks[-1])[1]


def evaluate_chunk(study: Study, backend, ks):
    """(results, curves or None) of chunk ``ks`` (an int), or of the consecutive chunks ``ks`` (a
    group of :func:`chunk_groups`) in one backend call: the one computation of chunks, serial or on a
    worker. The results are ``backend.evaluate``'s with the tooth-strength metrics of
    :func:`strength_of_chunk` added; with constraints, ``feasible`` is the clearance verdict AND
    ``constraints_met``."""
    a, b = group_bounds(study, ks)
    design = study.design(a, b)
    with np.errstate(all="ignore"):
        res = backend.evaluate(design, study.options())
        res.update(strength_of_chunk(study, backend, design, res))
        if S.CONSTRAINTS_MET in res:
            res["feasible"] = np.asarray(res["feasible"], dtype=bool) & res[S.CONSTRAINTS_MET]
        curves = R.curves(design, study.psi_grid()) if study.psi_resolved else None
    return res, curves


def chunk_task(k: int, study: Study):
    """The task of chunk k on a cluster worker, with that worker's backend (explorer.cluster)."""
    from .cluster import worker_backend
    return evaluate_chunk(study, worker_backend(study.backend, study.precision), k)


class _Serial:
    """Chunks evaluated one after the other in this process."""

    def __init__(self, study: Study):
        self.study = study
        try:
            self.backend = get_backend(study.backend, study.precision)
        except BackendError as e:
            raise StudyError("evaluation.backend", str(e)) from None
        self.meta = {"backend": self.backend.name, "device": str(self.backend.device),
                     "backend_precision": self.backend.precision}
        self.describe = self.backend.describe()

    def chunks(self, pending):
        """(chunks, results, curves, None, seconds) of each backend call (:func:`chunk_groups`)."""
        for ks in chunk_groups(self.study, sorted(pending), call_designs(self.study, self.backend)):
            t0 = time.perf_counter()
            res, curves = evaluate_chunk(self.study, self.backend, ks)
            yield ks, res, curves, None, time.perf_counter() - t0


class Distributed:
    """Chunks evaluated as tasks on a Dask cluster (explorer.cluster.Pool), results as they complete."""

    def __init__(self, study: Study, pool, log):
        from . import cluster as C
        self.study, self.pool = study, pool
        pool.register(C.BackendPlugin())
        probes = pool.on_each_worker(C.probe_backend, study.backend, study.precision)
        if not probes:
            raise C.ClusterError("--scheduler", f"no worker at {pool.address}")
        for addr, p in sorted(probes.items()):
            if "error" in p:
                raise StudyError("evaluation.backend", f"worker {p.get('name', addr)} ({addr}"
                                 f"{', host ' + p['host'] if 'host' in p else ''}): {p['error']}")
            for key, mine in (("explorer_version", __version__), ("model_version", M.MODEL_VERSION)):
                if p[key] != mine:
                    raise C.ClusterError("--scheduler", f"worker {p['name']} ({addr}) has {key} {p[key]}, this "
                                         f"client {mine}; install the same version everywhere")
        self.probes = probes
        devices = sorted({p["device"] for p in probes.values()})
        names = sorted({p["backend"] for p in probes.values()})
        self.resources = None
        if any(C.is_cuda(d) for d in devices):
            workers = pool.workers()
            if all(w["resources"].get("GPU", 0) >= 1 for w in workers.values()):
                self.resources = {"GPU": 1}
            else:
                print("swg: warning: --scheduler: some workers run CUDA but were started without "
                      "--resources GPU=1; tasks are not held to one per GPU", file=log)
        self.meta = {"backend": ", ".join(names), "device": "; ".join(devices),
                     "backend_precision": study.precision,
                     "cluster_scheduler": pool.scheduler or f"LocalCluster ({pool.address})",
                     "cluster_workers": len(probes)}
        kinds = sorted({p["describe"] for p in probes.values()})
        self.describe = f"{len(probes)} worker{'s' if len(probes) != 1 else ''} ({'; '.join(kinds)})"

    def chunks(self, pending):
        """([chunk], results, curves, the task, seconds) of each task as it completes."""
        for k, done in self.pool.imap_unordered(chunk_task, pending, args=(self.study,),
                                                resources=self.resources, prefix="swg-chunk"):
            res, curves = done.result
            yield [k], res, curves, done, done.seconds


def run(study: Study, overwrite: bool = False, progress: bool | None = None, log=None,
        pool=None) -> dict:
    """Evaluate every pending chunk of ``study`` into ``study.output_path``; returns a summary.
    ``pool``: an open explorer.cluster.Pool to run the chunks on (else they run here, in order).

    The output's lock (store.RunLock) is held throughout: a second run on it is refused. With
    ``overwrite`` the new run goes to the ``.overwrite`` sidecar, which replaces the output only once
    complete; the same call resumes that sidecar when it holds this study's unfinished run. Ctrl-C
    stops between chunks (Interrupted); a full disk raises store.NoSpace. ``log``: where warnings and
    the progress bar go (sys.stderr as it is at the call, by default)."""
    log = sys.stderr if log is None else log
    t_start = time.perf_counter()
    path = S.check_output(study.output_path, study.path)
    with S.RunLock(path), _StopOnSigint() as stop:
        S.remove_stale(path)
        mode = plan(study, overwrite)
        ev = _Serial(study) if pool is None else Distributed(study, pool, log)
        target = path
        if mode == "resume":
            check_backend(_existing(path), study, ev.meta, path)
            study = ev.study = resume_study(_existing(path), study, path, log)
            study = ev.study = resume_datasets(_existing(path), S.dataset_names(path), study, path)
        elif mode == "overwrite":
            target = S.sidecar(path, ".overwrite")
            if _resumable(target, study, ev.meta):
                mode = "resume"
                study = ev.study = resume_study(_existing(target), study, path, log)
                study = ev.study = resume_datasets(_existing(target), S.dataset_names(target), study, path)
            else:
                if os.path.lexists(target):
                    os.remove(target)
                mode = "new"
        elif os.path.lexists(S.sidecar(path, ".overwrite")):
            print(f"swg: warning: {S.sidecar(path, '.overwrite')} holds an unfinished --overwrite run; "
                  "the same command with --overwrite resumes it", file=log)
        if mode == "new":
            S.create(target, study, {
                **ev.meta,
                "model_version": M.MODEL_VERSION, "explorer_version": __version__,
                "numpy_version": np.__version__, **S.library_versions(),
                "python_version": platform.python_version(),
                "curves_backend": "numpy (kernels.reference.curves)" if study.psi_resolved else None,
                "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            })
        w = S.Writer(target, study)
        pending = w.pending()
        done_designs = study.n_designs - sum(b - a for a, b in (chunk_bounds(study, k) for k in pending))
        if progress is None:
            progress = log.isatty() if hasattr(log, "isatty") else False
        from tqdm import tqdm
        bar = tqdm(total=study.n_designs, initial=done_designs, unit="design", unit_scale=True,
                   disable=not progress, file=log, dynamic_ncols=True, smoothing=0.1)
        compute = 0.0
        workers = {}
        written = 0

        def interrupted():
            left = len(pending) - written
            return Interrupted(f"interrupted; {left} of {study.n_chunks} chunk{'s' if study.n_chunks != 1 else ''} "
                               f"of {target} left to compute: run the same command to resume")
        behind = _WriteBehind(w) if WRITE_BEHIND and pool is None and ev.backend.gpu else None

        def account(ks, done, seconds):
            nonlocal written, compute
            written += len(ks)
            a, b = group_bounds(study, ks)
            bar.update(b - a)
            compute += seconds
            if done is not None:
                s = workers.setdefault(done.worker, {"chunks": 0, "designs": 0, "compute_s": 0.0,
                                                     "addresses": []})
                s["chunks"] += 1
                s["designs"] += b - a
                s["compute_s"] += seconds
                if done.address not in s["addresses"]:
                    s["addresses"].append(done.address)

        def written_behind():
            """Wait for the write in flight (if any) and count it."""
            item = behind.wait()
            if item is not None:
                account(item[0], *item[1])
        try:
            if stop.requested:
                raise interrupted()
            for ks, res, curves, done, seconds in ev.chunks(pending):
                if behind is None:
                    w.write(ks, res, curves)
                    account(ks, done, seconds)
                else:
                    written_behind()
                    behind.start(ks, res, curves, (done, seconds))
                    if stop.requested:
                        written_behind()
                if stop.requested and written < len(pending):
                    raise interrupted()
            if behind is not None:
                written_behind()
        except Exception:
            if stop.requested:          # a Ctrl-C also reached the cluster's workers: say why
                raise interrupted() from None
            raise
        finally:
            if behind is not None and behind.thread is not None:
                behind.thread.join()    # the write in flight ends first (its own error gives way)
            bar.close()
            w.close()
        elapsed = time.perf_counter() - t_start
        session = {"compute_s": compute, "elapsed_s": elapsed}
        if pool is not None:
            session["attrs"] = {"cluster_scheduler": ev.meta["cluster_scheduler"],
                                "cluster_workers": ev.meta["cluster_workers"],
                                "cluster_chunks": json.dumps(
                                    {name: s["chunks"] for name, s in sorted(workers.items())})}
        S.finish(target, session, name=path)
        if target != path:
            os.replace(target, path)
        feasible = int(np.sum(S.read_datasets(path, ("feasible",))["feasible"] == 1))
    return {"path": path, "mode": mode, "chunks": len(pending), "designs": study.n_designs,
            "computed": study.n_designs - done_designs, "elapsed_s": elapsed, "feasible": feasible,
            "backend": ev.describe, "workers": workers}


def with_overrides(study: Study, output=None, backend=None, precision=None) -> Study:
    kw = {}
    if output:
        kw["output_path"] = os.path.abspath(output)
    if backend:
        kw["backend"] = backend
    if precision:
        kw["precision"] = precision
    return dataclasses.replace(study, **kw) if kw else study
