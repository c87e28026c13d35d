"""``swg mc``: the tolerance Monte Carlo of a study's nominal design, or of every design of a Pareto
set of a results file, into an HDF5 file and on screen (explorer.montecarlo does the work).

The file's HDF5 layout, its writing and reading: explorer.mcstore.

The nominal design is ``[montecarlo.nominal]``, else the study's grid when its [grid] table gives every
axis and they make one design (an axis left to its default, ξ = 0, is refused), else (RESULTS.h5
--pareto) every design of a Pareto set. The output is written to OUT.part and renamed over OUT once
complete; an existing OUT is replaced only with --overwrite and only when it is itself a swg mc file.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
import tomllib

import numpy as np

from kernels import model as M
from kernels.backends import PRECISIONS, BackendError, get_backend

from .. import mcstore as MS
from .. import montecarlo as MC
from .. import store as S
from ..errors import RunFailure, UsageError
from ..schema import MODEL_KEYS, describe_model
from ..study import KEY_OF_PARAM, UM, StudyError
from .common import check_new_file, where_mask
from .options import add_cluster_options, add_objective_options


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "mc", help="tolerance Monte Carlo: P(interference) of a design as made",
        description="Tolerance Monte Carlo of the nominal design of a study file ([montecarlo] table), "
        "or of every design of a Pareto set of a results file (RESULTS.h5 --pareto --max … --min …): "
        "every tooth around the whole circumference, P(interference) with a Wilson interval, "
        "quantiles of min gap and backlash, Sobol' sensitivity of min gap to each tolerance.")
    p.add_argument("source", metavar="STUDY.toml|RESULTS.h5", help="a study file, or a results file with --pareto")
    p.add_argument("-o", "--output", metavar="MC.h5", help="output file (default: montecarlo.output, "
                   "else the study's name with -mc.h5)")
    p.add_argument("--study", metavar="STUDY.toml", help="with RESULTS.h5: take the [montecarlo] table from "
                   "this file (default: the results file's own study)")
    p.add_argument("--pareto", action="store_true", help="with RESULTS.h5: every design of the Pareto set")
    add_objective_options(p)
    p.add_argument("--where", help="with --pareto: only designs satisfying this expression")
    p.add_argument("--limit", type=int, default=20, help="with --pareto: at most this many designs (20)")
    p.add_argument("--samples", type=int, help="override montecarlo.samples")
    p.add_argument("--seed", type=int, help="override montecarlo.seed")
    p.add_argument("--backend", help="override evaluation.backend")
    p.add_argument("--precision", choices=PRECISIONS, help="override evaluation.precision")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output file (only a swg mc file; "
                   "kept until the new one is complete)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summaries as one JSON object")
    add_cluster_options(p, "batches of samples")
    p.set_defaults(handler=_mc)


def _settings_override(settings: MC.Settings, args) -> MC.Settings:
    kw = {}
    if args.samples is not None:
        if args.samples < 1:
            raise UsageError("--samples", f"must be at least 1 (got {args.samples})")
        kw.update(samples=args.samples, ci_width=None, max_samples=max(settings.max_samples, args.samples))
    if args.seed is not None:
        if args.seed < 0:
            raise UsageError("--seed", f"must be ≥ 0 (got {args.seed})")
        kw["seed"] = args.seed
    return dataclasses.replace(settings, **kw) if kw else settings


def _nominal_of_study(study) -> list[dict]:
    """The nominal design of a study file: [montecarlo.nominal], else its grid when the [grid] table
    gives every axis (x_flex, x_circ, w0_mm) and they make one design; an axis left to its default
    (ξ = 0) is never taken for a nominal design."""
    s = study.montecarlo
    if s.nominal is not None:
        return [s.nominal.as_dict()]
    grid = tomllib.loads(study.text).get("grid", {}) if study.text else {}
    unset = [k for k in ("x_flex", "x_circ", "w0_mm") if k not in grid]
    if unset or study.n_designs != 1:
        why = (f"[grid] leaves {', '.join(unset)} to {'its' if len(unset) == 1 else 'their'} default"
               if unset else f"the grid holds {study.n_designs} designs")
        raise StudyError("montecarlo.nominal", f"missing ({why}); give the nominal design x_flex, x_circ, "
                         "w0_mm, or run on a RESULTS.h5 with --pareto")
    xf, xc, w0 = study.flat_axes(0, 1)
    return [{"x_flex": float(xf[0]), "x_circ": float(xc[0]), "w0": float(w0[0])}]


def _from_results(args):
    """(study, nominal designs) for RESULTS.h5 --pareto."""
    from ..pareto import front
    from ..results import open as open_results
    from ..study import parse, load
    if not args.pareto:
        raise UsageError("--pareto", f"{args.source} is a results file: give --pareto with --max/--min "
                         "objectives (or pass a study file)")
    if not args.objectives:
        raise UsageError("--max/--min", "give at least one objective for --pareto")
    if args.limit < 1:
        raise UsageError("--limit", f"must be at least 1 (got {args.limit})")
    try:
        r = open_results(args.source)
    except (OSError, KeyError) as e:
        raise UsageError(args.source, S.why_unreadable(e)) from None
    with r:
        text = str(r.attrs.get("study_text", ""))
        if not text:
            raise UsageError(args.source, "holds no study text (not written by swg run)")
        study_file = str(r.attrs.get("study_file", args.source))
        study = parse(tomllib.loads(text), text=text, path=study_file,
                      sha256=str(r.attrs.get("study_sha256", "")))
        # the designs' model is the one the file's results were computed with (a file written before
        # swg recorded it: first-order, cosine), whatever its study text reads as today
        model = S.model_of_attrs(r.attrs, args.source)
        study = dataclasses.replace(study, kinematics=model[0], cam=model[1], cam_offset_mm=model[2])
        for name, mx in args.objectives:
            if r.canonical(name) is None:
                raise UsageError("--max" if mx else "--min",
                                 f"unknown name {name!r}; valid names: " + ", ".join(r.names()))
        mask = where_mask(r, args.where)
        idx = front(r, args.objectives, mask, False)
        first, mx0 = args.objectives[0]
        key = r.resolve(first).reshape(-1)[idx]
        idx = idx[np.argsort(-key if mx0 else key, kind="stable")][:args.limit]
        table = r.design_table(idx)
    if args.study:
        other = load(args.study)
        if other.montecarlo is None:
            raise StudyError("montecarlo", f"{args.study} has no [montecarlo] table")
        if other.model_given and other.model != study.model:
            key = next(f"wave_generator.{k}" for k, a, b in zip(MODEL_KEYS, other.model, study.model) if a != b)
            raise StudyError(key, f"{args.study} asks for {describe_model(*other.model)}, but the designs of "
                             f"{args.source} were chosen with {describe_model(*study.model)}: the Monte Carlo "
                             "takes the results file's model (drop the key), or compute the map again with "
                             "the model you want")
        # the designs, their gear and kinematics model are the results file's; the [montecarlo] table
        # and the [evaluation] backend and precision are X's (--backend / --precision override them)
        study = dataclasses.replace(study, montecarlo=other.montecarlo, path=other.path,
                                    text=other.text, sha256=other.sha256, backend=other.backend,
                                    precision=other.precision)
    elif study.montecarlo is None:
        raise StudyError("montecarlo", f"the study of {args.source} has no [montecarlo] table; "
                         "give --study STUDY.toml with one")
    if not idx.size:
        raise UsageError("--pareto", "the Pareto set is empty (no design satisfies --where?)")
    nominals = [{"x_flex": float(table["x_flex"][i]), "x_circ": float(table["x_circ"][i]),
                 "w0": float(table["w0"][i]) if "w0" in table else float(table["w0_mm"][i])}
                for i in range(idx.size)]
    return study, nominals


def _check_output(out: str, args, inputs) -> None:
    """Before any work: the checks of every output file (common.check_new_file: not an input, not
    replaced without --overwrite, its folder there and writable, its name not too long), then those of
    an MC output: no dangling link, an existing file replaced only when it is a swg mc file, and the
    folder takes a file (probed with OUT.part, which the write uses)."""
    if os.path.lexists(out) and not os.path.exists(out):
        raise UsageError("--output", f"{out} is a symbolic link to a missing file; give another output")
    check_new_file(out, "--output", args.overwrite, [s for s in inputs if s])
    if os.path.exists(out) and not MS.is_mc_file(out):
        raise UsageError("--output", f"{out} exists and is not a swg mc file; refusing to replace it "
                         "(give another output)")
    tmp = out + ".part"
    try:
        with open(tmp, "wb"):
            pass
        os.remove(tmp)
    except OSError as e:
        raise UsageError("--output", f"cannot write {tmp} ({e.strerror or e})") from None


def _output_path(study, args) -> str:
    if args.output:
        return os.path.abspath(args.output)
    base = os.path.dirname(os.path.abspath(study.path))
    if study.montecarlo.output:
        return os.path.join(base, os.path.expanduser(study.montecarlo.output))
    stem = os.path.splitext(os.path.basename(study.path))[0]
    return os.path.join(base, stem + "-mc.h5")


def _nominal_design(study, nom: dict) -> M.Design:
    """The nominal design ``nom`` (x_flex, x_circ, w0 [mm]) with the study's gear, wave generator and
    kinematics model (kinematics, cam, cam_offset: the study's, or for --pareto the results file's)."""
    d = study.design(0, 1)
    one = M.take_designs(d, np.array([0]))
    scalar = lambda v: float(np.asarray(v).reshape(-1)[0]) if v is not None else None
    kw = {f: scalar(getattr(one, f)) for f in ("module", "pressure_angle", "ha_flex", "ha_circ", "c_flex", "c_circ")}
    return M.Design(z_flex=int(study.gear["z_flex"]), z_circ=int(study.gear["z_circ"]), waves=int(study.gear["waves"]),
                    x_flex=nom["x_flex"], x_circ=nom["x_circ"], w0=nom["w0"], harmonics=study.harmonics,
                    neutral_radius=study.neutral_radius_mm, kinematics=study.kinematics, cam=study.cam,
                    cam_offset=study.cam_offset_mm, **kw)


def _mc(args) -> int:
    from ..study import load
    if not os.path.exists(args.source):
        raise UsageError(args.source, "no such file")
    if MS.is_hdf5(args.source):
        study, nominals = _from_results(args)
    else:
        if args.pareto or args.objectives:
            raise UsageError("--pareto", "works on a results file (RESULTS.h5), not on a study file")
        study = load(args.source)
        if study.montecarlo is None:
            raise StudyError("montecarlo", f"{args.source} has no [montecarlo] table")
        nominals = _nominal_of_study(study)
    settings = _settings_override(study.montecarlo, args)
    out = _output_path(study, args)
    _check_output(out, args, (args.source, args.study))
    try:
        with S.RunLock(out):         # one writer per output, as for swg run: a second run is refused
            _check_output(out, args, (args.source, args.study))   # again: a run may have ended meanwhile
            return _mc_locked(args, study, nominals, settings, out)
    except S.StoreFailure as e:
        raise RunFailure(str(e)) from None


def _nominal_key(param: str) -> str:
    """The study key of a model parameter that a nominal design breaks: the nominal's own x_flex,
    x_circ, w0 (``montecarlo.nominal.*``), else the study's key (``wave_generator.cam``, ``gear.*``)."""
    own = {"x_flex": "x_flex", "x_circ": "x_circ", "w0": "w0_mm"}
    if param in own:
        return f"montecarlo.nominal.{own[param]}"
    return KEY_OF_PARAM.get(param, f"montecarlo.nominal.{param}")


def _mc_locked(args, study, nominals, settings, out) -> int:
    """The Monte Carlo of ``_mc`` once the output's lock is held."""
    designs = []
    for k, nom in enumerate(nominals):
        d = _nominal_design(study, nom)
        try:
            with np.errstate(all="ignore"):
                M.validate(d)
        except M.InputError as e:
            raise StudyError(_nominal_key(e.param), e.rule) from None
        designs.append(d)
    backend_spec = args.backend or study.backend
    precision = args.precision or study.precision
    on_cluster = args.scheduler is not None or args.local_cluster is not None
    try:
        # on a cluster the workers evaluate; this process only draws, checks and writes
        backend = get_backend("numpy" if on_cluster else backend_spec, "float64" if on_cluster else precision)
    except BackendError as e:
        raise StudyError("evaluation.backend", str(e)) from None
    opts = study.options()
    # every draw is checked against the model's rules before any evaluation
    for d in designs:
        n0 = settings.samples if settings.ci_width is None else min(settings.max_samples, 256)
        MC.check_samples(d, settings, MC.draw(settings, int(d.z_circ), 0, n0))

    progress = (not args.no_progress) and sys.stderr.isatty()
    t0 = time.perf_counter()
    if on_cluster:
        results, described, workers = _on_cluster(args, study, settings, designs, opts, backend_spec, precision, progress)
    else:
        results = _run_designs(settings, designs, opts, backend, progress, None)
        described, workers = backend.describe(), {}
    results = [(nominals[k], res) for k, res in enumerate(results)]
    elapsed = time.perf_counter() - t0
    warnings = support_warnings(results, settings)
    try:
        MS.write(out, study, settings, results, backend, precision, elapsed, overwrite=args.overwrite,
                 described=described, workers=workers, warnings=warnings)
    except OSError as e:
            raise RunFailure(f"{out}: cannot write ({e}); an existing file there is kept") from None
    if args.json:
        print(json.dumps({"file": out, "backend": described, "workers": workers, "warnings": warnings,
                          "designs": [_summary_json(nom, res) for nom, res in results]}, indent=2))
    else:
        for k, (nom, res) in enumerate(results):
            print(format_summary(k, nom, res, settings, described))
        print(f"wrote {out} ({len(results)} design{'s' if len(results) != 1 else ''}, {elapsed:.1f} s)")
        for line in worker_lines(workers):
            print(line)
    sys.stdout.flush()                      # the warnings follow the summaries they refer to
    for w in warnings:
        print(f"swg: warning: {w}", file=sys.stderr)
    return 0


def worker_lines(workers: dict) -> list[str]:
    """"  worker NAME: N tasks" per cluster worker, by name ("1 task")."""
    return [f"  worker {name}: {n} task{'s' if n != 1 else ''}" for name, n in sorted(workers.items())]


def support_warnings(results, settings: MC.Settings) -> list[str]:
    """One line per design and statistic that its samples do not support (montecarlo.quantile_warning,
    montecarlo.sobol_warning), prefixed with the design when there are several."""
    out = []
    for k, (_, res) in enumerate(results):
        pre = f"design {k}: " if len(results) > 1 else ""
        s = res["summary"]
        w = MC.quantile_warning(s["samples"], s["quantiles"])
        if w:
            out.append(pre + w)
        if res["sensitivity"] is not None:
            w = MC.sobol_warning(res["sensitivity"], settings.sensitivity_samples)
            if w:
                out.append(pre + w)
    return out


def _run_designs(settings, designs, opts, backend, progress, cluster):
    from tqdm import tqdm
    results = []
    for k, d in enumerate(designs):
        total = settings.samples if settings.ci_width is None else None
        with tqdm(total=total, unit="sample", disable=not progress, file=sys.stderr, dynamic_ncols=True,
                  desc=f"design {k}" if len(designs) > 1 else None) as bar:
            results.append(MC.run_design(d, settings, backend, opts, progress=bar.update, cluster=cluster))
    return results


def _on_cluster(args, study, settings, designs, opts, spec, precision, progress):
    """``swg mc --scheduler/--local-cluster``: batches of samples as tasks (explorer.cluster); the
    batches and so the numbers are those of a run here. Dask is imported only here."""
    opt = "--scheduler" if args.scheduler is not None else "--local-cluster"
    try:
        from .. import cluster as C
        from ..runner import Distributed
    except ImportError as e:
        raise UsageError(opt, f"needs dask and distributed ({e}); pip install 'distributed>=2024.1'") from None
    try:
        with C.Pool(scheduler=args.scheduler, local_workers=args.local_cluster) as pool:
            ev = Distributed(dataclasses.replace(study, backend=spec, precision=precision), pool, sys.stderr)
            results = _run_designs(settings, designs, opts, None, progress, (pool, spec, precision, ev.resources))
            return results, f"{ev.describe} via {ev.meta['cluster_scheduler']}", dict(pool.counts)
    except C.ClusterError as e:
        raise UsageError(e.option, e.rule) from None
    except C.TaskError as e:
        raise RunFailure(str(e)) from None


def _summary_json(nom, res) -> dict:
    s = res["summary"]
    out = {"x_flex": nom["x_flex"], "x_circ": nom["x_circ"], "w0_mm": nom["w0"],
           "nominal_min_gap_um": res["nominal"]["min_gap"] * UM, "samples": s["samples"],
           "p_interference": s["p_interference"],
           "p_interference_interval": [s["p_interference_low"], s["p_interference_high"]],
           "p_infeasible": s["p_infeasible"], "p_infeasible_interval": [s["p_infeasible_low"], s["p_infeasible_high"]],
           "quantiles": list(map(float, s["quantiles"])),
           "min_gap_quantiles_um": [float(v) * UM for v in s["min_gap_quantiles"]],
           "backlash_quantiles_um": [float(v) * UM for v in s["backlash_quantiles"]],
           "quantiles_resolved": [bool(s["samples"] >= m) for m in s["quantile_min_samples"]],
           "samples_per_s": s["samples"] / res["mc_s"] if res["mc_s"] > 0 else None}
    sens = res["sensitivity"]
    if sens is not None:
        fin = lambda v: float(v) if math.isfinite(v) else None
        out["sensitivity"] = {n: {k: fin(sens[k][i]) for k in ("S1", "S1_conf", "ST", "ST_conf")}
                              for i, n in enumerate(sens["names"])}
    return out


def _f3(v: float) -> str:
    """v to 3 decimals, a zero without its sign (never "-0.000"), "n/a" when not finite."""
    if not math.isfinite(v):
        return "n/a"
    t = f"{v:.3f}"
    return t[1:] if t.startswith("-") and float(t) == 0.0 else t


def _um(v: float) -> str:
    """A length [mm] in µm (:func:`_f3`)."""
    return _f3(v * UM)


def format_summary(k: int, nom: dict, res: dict, settings: MC.Settings, backend: str) -> str:
    s = res["summary"]
    n = s["samples"]
    conf = f"{settings.confidence * 100:g} %"
    lines = [f"design {k}: x_flex {nom['x_flex']:.4g}, x_circ {nom['x_circ']:.4g}, w0 {nom['w0']:.4g} mm; "
             f"nominal min gap {_um(res['nominal']['min_gap'])} µm, backlash {_um(res['nominal']['backlash'])} µm",
             f"  {n} samples (seed {settings.seed}) on {backend}: {res['mc_s']:.1f} s, "
             f"{n / max(res['mc_s'], 1e-9):.3g} samples/s (each every tooth over a whole turn)",
             f"  P(interference) = {s['p_interference']:.4f}  [{s['p_interference_low']:.4f}, "
             f"{s['p_interference_high']:.4f}]  ({conf} Wilson; {s['interfering']} of {n} samples with min gap < 0)"]
    if s["margin_gap"] > 0 or s["p_infeasible"] != s["p_interference"]:
        lines.append(f"  P(infeasible)   = {s['p_infeasible']:.4f}  [{s['p_infeasible_low']:.4f}, "
                     f"{s['p_infeasible_high']:.4f}]  (a margin of the study not met)")
    # a quantile that fewer than MC.BEYOND samples lie beyond is shown in parentheses
    resolved = [n >= m for m in s["quantile_min_samples"]]
    qs = "".join(f"{q * 100:>9g}%" for q in s["quantiles"])
    lines.append(f"  quantile          {qs}")
    for name, key in (("min gap [µm]", "min_gap_quantiles"), ("backlash [µm]", "backlash_quantiles")):
        lines.append(f"  {name:<18}" + "".join(f"{(_um(v) if ok else f'({_um(v)})'):>10}"
                                              for v, ok in zip(s[key], resolved)))
    if not all(resolved):
        lines.append(f"  (…): fewer than {MC.BEYOND} of the {n} samples beyond the quantile: not resolved")
    sens = res["sensitivity"]
    if sens is not None:
        lines.append(f"  sensitivity of min gap (Sobol' indices, SALib, {settings.sensitivity_samples} base samples, "
                     f"{sens['evaluations']} evaluations; ± {conf} bootstrap):")
        lines.append(f"    {'tolerance':<22}{'distribution':<28}{'S1':>14}{'ST':>16}")
        tol = {t.name: t for t in settings.tolerances}
        for i, name in enumerate(sens["names"]):
            lines.append(f"    {name:<22}{tol[name].describe():<28}{_f3(sens['S1'][i]):>7} ± {_f3(sens['S1_conf'][i]):<5}"
                         f"{_f3(sens['ST'][i]):>9} ± {_f3(sens['ST_conf'][i]):<5}")
    elif len(settings.active()) < 2:
        lines.append("  sensitivity: not computed (fewer than two tolerances vary)")
    return "\n".join(lines)
