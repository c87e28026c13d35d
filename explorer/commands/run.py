"""``swg run``: evaluate a study file's grid chunk by chunk into its HDF5 store (explorer.runner),
here or on a Dask cluster; an interrupted run of the same study is resumed."""
from __future__ import annotations

import os
import sys

from kernels.backends import PRECISIONS

from ..errors import RunFailure, UsageError
from .common import plural
from .options import add_cluster_options


def add_parser(subparsers) -> None:
    """``swg run STUDY.toml``."""
    r = subparsers.add_parser("run", help="evaluate a study file's grid into an HDF5 file (resumable)",
                              description="Evaluate the grid of a study file chunk by chunk into HDF5; an interrupted "
                              "run of the same study is resumed.")
    r.add_argument("study", metavar="STUDY.toml", help="the study file")
    r.add_argument("-o", "--output", metavar="OUT.h5", help="output file (default: the study's output.path)")
    r.add_argument("--backend", help="override evaluation.backend")
    r.add_argument("--precision", choices=PRECISIONS, help="override evaluation.precision")
    r.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cluster_options(r, "the chunks")
    r.set_defaults(handler=_run)


def _run(args) -> int:
    """Run (or resume) the study, print one line of what was done and one per cluster worker."""
    from .. import runner
    from ..store import NoSpace, StoreFailure
    from ..study import load
    study = runner.with_overrides(load(args.study), args.output, args.backend, args.precision)
    for w in study.warnings:
        print(f"swg: warning: {w}", file=sys.stderr)
    progress = False if args.no_progress else None
    try:
        if args.scheduler is None and args.local_cluster is None:
            s = runner.run(study, overwrite=args.overwrite, progress=progress)
        else:
            s = _run_on_cluster(runner, study, args, progress)
    except NoSpace as e:
        if e.abandoned:     # HDF5 failed mid-write: end as a kill would, without closing the file
            print(f"swg: error: {e}", file=sys.stderr, flush=True)
            sys.stdout.flush()
            os._exit(1)
        raise RunFailure(str(e)) from None
    except StoreFailure as e:    # the output busy (another run, a reader's lock): one line, exit 1
        raise RunFailure(str(e)) from None
    verb = "resumed" if s["mode"] == "resume" else "wrote"
    print(f"{verb} {s['path']}: {plural(s['designs'], 'design')} ({s['computed']} computed now, "
          f"{plural(s['chunks'], 'chunk')}) in {s['elapsed_s']:.1f} s on {s['backend']}; {s['feasible']} feasible")
    for name, w in sorted(s.get("workers", {}).items()):
        print(f"  worker {name} ({', '.join(w['addresses'])}): {plural(w['chunks'], 'chunk')}, "
              f"{plural(w['designs'], 'design')}, {w['compute_s']:.1f} s computing")
    return 0


def _run_on_cluster(runner, study, args, progress) -> dict:
    """``swg run --scheduler/--local-cluster``: Dask is imported only here."""
    opt = "--scheduler" if args.scheduler is not None else "--local-cluster"
    try:
        from .. import cluster as C
    except ImportError as e:
        raise UsageError(opt, f"needs dask and distributed ({e}); pip install 'distributed>=2024.1'") from None
    try:
        pool = C.Pool(scheduler=args.scheduler, local_workers=args.local_cluster)   # checks the values
        runner.plan(study, args.overwrite)      # a study that cannot run is refused before any cluster
        with pool:
            return runner.run(study, overwrite=args.overwrite, progress=progress, pool=pool)
    except C.ClusterError as e:
        raise UsageError(e.option, e.rule) from None
    except C.TaskError as e:
        raise RunFailure(str(e)) from None
