"""The ``swg`` command line: the argument parser and the dispatch to the subcommands
(explorer.commands, one module each). Exit codes: 0 success, 2 bad input (one line on stderr naming
the parameter), 1 an unexpected failure (one line, never a traceback)."""
from __future__ import annotations

import argparse
import os
import re
import sys

from kernels.backends import BackendError
from kernels.model import InputError

from .commands import check, design, export, info, mc, plot, query, report, run
from .errors import RunFailure, UsageError
from .study import StudyError
from .version import __version__

# the modules of the subcommands, in the order of ``swg --help`` (explorer.commands)
COMMANDS = (check, design, run, info, query, plot, mc, report, export)


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit code 2, and a value that reads as a negative
    number (-5, -1e300, -.5, -inf, -nan) is a value, not an option (argparse knows only -5 and -.5)."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self._negative_number_matcher = re.compile(
            r"^-(\d+\.?\d*|\.\d+)(e[+-]?\d+)?(:[-+.\deE]*)*$|^-(inf|infinity|nan)$", re.IGNORECASE)

    def error(self, message):
        raise UsageError(self.prog, message)


def build_parser() -> argparse.ArgumentParser:
    """``swg`` and every subcommand (each module of COMMANDS adds its own)."""
    p = _Parser(prog="swg", description="Strain wave gear tooth clearance explorer.")
    p.add_argument("--version", action="version", version=f"swg {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, required=True)
    for mod in COMMANDS:
        mod.add_parser(sub)
    return p


_OPTION_OF_PARAM = {"harmonics": "--harmonic"}


def _option_name(param: str) -> str:
    """The command-line option of a model parameter (``z_flex`` → ``--z-flex``)."""
    return _OPTION_OF_PARAM.get(param, "--" + param.replace("_", "-"))


def main(argv=None) -> int:
    """Run ``swg`` with ``argv`` (default: sys.argv[1:]); the exit code."""
    try:
        args = build_parser().parse_args(argv)
        return args.handler(args)
    except StudyError as e:
        print(f"swg: error: {e.key}: {e.rule}".splitlines()[0], file=sys.stderr)
        return 2
    except InputError as e:           # of one design (swg check, swg plot): no batch to speak of
        rule = e.rule.replace(" (design 0 of the batch)", "").replace(", design 0 of the batch)", ")")
        print(f"swg: error: {_option_name(e.param)}: {rule}", file=sys.stderr)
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
