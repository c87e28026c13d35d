"""The ``swg`` command line. Exit codes: 0 success, 2 bad input (one line on stderr naming the
parameter), 1 an unexpected failure (one line, never a traceback)."""
from __future__ import annotations

import argparse
import os
import importlib
import importlib.util
import json
import math
import re
import sys

from kernels import model as M
from kernels.backends import PRECISIONS, BackendError, get_backend
from kernels.model import InputError

from .errors import RunFailure
from .version import __version__
from .study import StudyError
from .check import UsageError, design_from_args, format_table, options_from_args, run_check, write_curve


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit code 2, and a value that reads as a negative
    number (-5, -1e300, -.5, -inf, -nan) is a value, not an option (argparse knows only -5 and -.5)."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self._negative_number_matcher = re.compile(
            r"^-(\d+\.?\d*|\.\d+)(e[+-]?\d+)?(:[-+.\deE]*)*$|^-(inf|infinity|nan)$", re.IGNORECASE)

    def error(self, message):
        raise UsageError(self.prog, message)


def _number(text: str) -> float:
    """A float option's value: any number, refused by argparse (naming the option) if not finite."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number (got {text!r})") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"must be a finite number (got {text!r})")
    return x


def _add_design_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("gears")
    g.add_argument("--z-flex", type=int, required=True, help="flexspline teeth Z_R (≥ 20)")
    g.add_argument("--z-circ", type=int, help="circular spline teeth Z_G (= Z_R + waves; default)")
    g.add_argument("--module", type=_number, required=True, help="module m [mm]")
    g.add_argument("--pressure-angle", type=_number, default=20.0, help="pressure angle α0 [deg] (20)")
    g.add_argument("--x-flex", type=_number, default=0.0, help="flexspline profile shift ξ_R (0)")
    g.add_argument("--x-circ", type=_number, default=0.0,
                   help="circular spline profile shift ξ_G (0); positive moves its profile away from its centre")
    g.add_argument("--ha-flex", type=_number, default=1.0, help="flexspline addendum coefficient (1.0)")
    g.add_argument("--ha-circ", type=_number, default=1.0, help="circular spline addendum coefficient (1.0)")
    g.add_argument("--c-flex", type=_number, default=0.25, help="flexspline tip-clearance coefficient (0.25)")
    g.add_argument("--c-circ", type=_number, default=0.25, help="circular spline tip-clearance coefficient (0.25)")
    w = p.add_argument_group("wave generator")
    w.add_argument("--waves", type=int, default=2, help="number of waves n_w (2)")
    w.add_argument("--w0", type=_number, help="radial deformation w0 [mm], the cosine cam's amplitude "
                   "(default m·n_w/2)")
    w.add_argument("--harmonic", action="append", metavar="N:A[:B]",
                   help="an extra term a_N cos Nψ + b_N sin Nψ of w(ψ) [mm]; repeatable")
    w.add_argument("--neutral-radius", type=_number, help="neutral radius r_m of the rim [mm] (default r_R)")


def add_cluster_options(p: argparse.ArgumentParser, tasks: str) -> None:
    """--scheduler / --local-cluster (explorer.cluster) for a command whose ``tasks`` run on Dask."""
    d = p.add_argument_group(f"on a Dask cluster ({tasks} as tasks; this process is the only writer)")
    dx = d.add_mutually_exclusive_group()
    dx.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on the Dask scheduler at this address")
    dx.add_argument("--local-cluster", metavar="N", type=int,
                    help="start a Dask cluster of N worker processes (one thread each) on this machine")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="swg", description="Strain wave gear tooth clearance explorer.")
    p.add_argument("--version", action="version", version=f"swg {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, required=True)
    c = sub.add_parser("check", help="every clearance metric of one design",
                       description="Clearance of one design over one wave-generator cycle.")
    _add_design_options(c)
    e = c.add_argument_group("evaluation")
    e.add_argument("--psi-samples", type=int, default=721, help="ψ samples over one engagement (721)")
    e.add_argument("--engaged-threshold", type=_number, action="append", metavar="UM",
                   help="gap below which a tooth counts as engaged [µm] (5); repeatable")
    e.add_argument("--margin", type=_number, default=0.0,
                   help="margin [µm] (≥ 0, default 0): a design whose minima are all ≥ 0 but one is below "
                   "the margin is reported as clear but within the margin, not feasible")
    e.add_argument("--backend", default="numpy",
                   help="numpy (the float64 reference; default), warp[:cuda:N|:cpu], opencl[:P:D] or auto")
    e.add_argument("--precision", default="float64", choices=PRECISIONS,
                   help="kernel precision (float64)")
    o = c.add_argument_group("output")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    o.add_argument("--curve", metavar="FILE.csv", help="also write ψ, h_RG, h_GR, gap over the cycle")
    o.add_argument("--overwrite", action="store_true", help="replace an existing --curve file")
    r = sub.add_parser("run", help="evaluate a study file's grid into an HDF5 file (resumable)",
                       description="Evaluate the grid of a study file chunk by chunk into HDF5; an interrupted "
                       "run of the same study is resumed.")
    r.add_argument("study", metavar="STUDY.toml", help="the study file")
    r.add_argument("-o", "--output", metavar="OUT.h5", help="output file (default: the study's output.path)")
    r.add_argument("--backend", help="override evaluation.backend")
    r.add_argument("--precision", choices=PRECISIONS, help="override evaluation.precision")
    r.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cluster_options(r, "the chunks")
    i = sub.add_parser("info", help="what a study's HDF5 file holds", description="Axes, metric ranges, "
                       "feasible count, completion and provenance of a study's HDF5 file.")
    i.add_argument("file", metavar="OUT.h5")
    for name in COMMAND_MODULES:     # further subcommands, each in a module of its own
        mod = importlib.import_module(f"explorer.{name}")
        mod.add_parser(sub)
    return p


# modules that each add subcommands: ``add_parser(subparsers)`` registers them with
# ``set_defaults(handler=...)``; ``handler(args) -> int``. Raise UsageError/StudyError for bad input.
COMMAND_MODULES = [m for m in ("cmd_query", "cmd_plot", "cmd_mc")
                   if importlib.util.find_spec(f"explorer.{m}") is not None]


_OPTION_OF_PARAM = {"harmonics": "--harmonic"}


def _option_name(param: str) -> str:
    """The command-line option of a model parameter (``z_flex`` → ``--z-flex``)."""
    return _OPTION_OF_PARAM.get(param, "--" + param.replace("_", "-"))


def _check(args) -> int:
    design = design_from_args(args)
    opts = options_from_args(args)
    M.validate(design)                      # bad input is refused before any backend starts
    try:
        backend = get_backend(args.backend, args.precision)
    except BackendError as e:
        raise UsageError("--backend", str(e)) from None
    result = run_check(design, opts, backend)
    if args.curve is not None:
        write_curve(args.curve, design, opts, args.overwrite)
        result["curve_file"] = args.curve
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(format_table(result))
        if args.curve is not None:
            print(f"\n  curve written to {args.curve}")
    return 0


def _n(count: int, word: str) -> str:
    """``1 design``, ``2 designs``."""
    return f"{count} {word}{'' if count == 1 else 's'}"


def _run(args) -> int:
    from . import runner
    from .store import NoSpace, StoreFailure
    from .study import load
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
    print(f"{verb} {s['path']}: {_n(s['designs'], 'design')} ({s['computed']} computed now, "
          f"{_n(s['chunks'], 'chunk')}) in {s['elapsed_s']:.1f} s on {s['backend']}; {s['feasible']} feasible")
    for name, w in sorted(s.get("workers", {}).items()):
        print(f"  worker {name} ({', '.join(w['addresses'])}): {_n(w['chunks'], 'chunk')}, "
              f"{_n(w['designs'], 'design')}, {w['compute_s']:.1f} s computing")
    return 0


def _run_on_cluster(runner, study, args, progress) -> dict:
    """``swg run --scheduler/--local-cluster``: Dask is imported only here."""
    opt = "--scheduler" if args.scheduler is not None else "--local-cluster"
    try:
        from . import cluster as C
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


def _info(args) -> int:
    import os
    from .info import describe
    if not os.path.exists(args.file):
        raise UsageError(args.file, "no such file")
    try:
        text = describe(args.file)
    except (OSError, KeyError) as e:
        raise UsageError(args.file, f"not a swg study file ({e})".splitlines()[0]) from None
    print(text)                       # outside the try: a closed pipe is not a bad file
    return 0


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        builtin = {"check": _check, "run": _run, "info": _info}
        if args.command in builtin:
            return builtin[args.command](args)
        return args.handler(args)
    except StudyError as e:
        print(f"swg: error: {e.key}: {e.rule}".splitlines()[0], file=sys.stderr)
        return 2
    except InputError as e:
        print(f"swg: error: {_option_name(e.param)}: {e.rule}", file=sys.stderr)
        return 2
    except UsageError as e:
        print(f"swg: error: {e}", file=sys.stderr)
        return 2
    except BackendError as e:
        print(f"swg: error: {e}", file=sys.stderr)
        return 2
    except RunFailure as e:
        print(f"swg: error: {e}".splitlines()[0], file=sys.stderr)
        return 1
    except SystemExit as e:   # --help / --version
        return int(e.code or 0)
    except BrokenPipeError:           # `swg query … | head`: the reader left; say nothing more
        try:                          # what is still buffered goes to /dev/null at exit, unreported
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
        except (OSError, ValueError, AttributeError):
            pass
        return 0
    except KeyboardInterrupt as e:     # Ctrl-C (a run stops between chunks: runner.Interrupted says so)
        print(f"swg: {e}" if str(e) else "swg: interrupted", file=sys.stderr)
        return 130
    except Exception as e:    # noqa: BLE001 - the user never sees a traceback
        print(f"swg: internal error: {type(e).__name__}: {e}".splitlines()[0], file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
