"""What several subcommands share: output files checked before any work and written without ever
leaving a partial file (:func:`check_new_file`, :func:`write_new_file`), a study store opened for a
query with ``--where`` (:func:`open_results`, :func:`where_mask`), and the wording of counts and numbers
(:func:`plural`, :func:`unsigned_zero`, :func:`echo`, :func:`computed_note`)."""
from __future__ import annotations

import os
import sys
import tempfile

import numpy as np

from ..errors import UsageError


def plural(n: int, noun: str) -> str:
    """``1 design``, ``2 designs``."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def unsigned_zero(text: str) -> str:
    """A formatted number without the sign of a zero (``-0.000`` → ``0.000``; padding kept)."""
    t = text.strip()
    if t.startswith("-"):
        try:
            if float(t) == 0.0:
                return t[1:] if t == text else text.replace("-", " ", 1)
        except ValueError:
            pass
    return text


def check_new_file(path: str, option: str, overwrite: bool, inputs=()) -> str:
    """Refuse, before any work, an output file that cannot or must not be written: an existing file
    (or link) without --overwrite, a folder, a missing or unwritable folder, a name too long, or one
    of the ``inputs``. One line naming ``option``."""
    if not path:
        raise UsageError(option, "needs a file name")
    if os.path.isdir(path):
        raise UsageError(option, f"{path} is a directory")
    if os.path.lexists(path):
        for src in inputs:
            try:
                if os.path.exists(path) and os.path.samefile(path, src):
                    raise UsageError(option, f"{path} is the input file {src}; choose another name")
            except OSError:
                pass
        if not overwrite:
            raise UsageError(option, f"{path} exists; pass --overwrite to replace it")
    parent = os.path.dirname(os.path.abspath(path))
    if os.path.exists(parent) and not os.path.isdir(parent):
        raise UsageError(option, f"{parent} is not a directory")
    if not os.path.isdir(parent):
        raise UsageError(option, f"folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(option, f"cannot write in {parent} (permission denied)")
    try:
        name_max = os.pathconf(parent, "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    if len(os.fsencode(os.path.basename(path))) > name_max:
        raise UsageError(option, f"the file name is longer than {name_max} bytes")
    return path


def _new_file_mode(path: str) -> int:
    """The permissions of the file a replacement takes: the old file's, else the umask's default."""
    try:
        return os.stat(path).st_mode & 0o7777
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def write_new_file(path: str, option: str, overwrite: bool, write, binary: bool = False) -> None:
    """Write a file by ``write(fh)``: without ``overwrite`` created exclusively (an existing file is
    never replaced), with it written beside and renamed over the old one (which is kept if the
    writing fails; a link is replaced, not its target). OSError → one line naming ``option``."""
    mode, kw = ("b", {}) if binary else ("", {"newline": ""})
    tmp = None
    try:
        if overwrite:
            fd, tmp = tempfile.mkstemp(prefix=".swg-", suffix=".tmp", dir=os.path.dirname(os.path.abspath(path)))
            with os.fdopen(fd, "w" + mode, **kw) as fh:
                write(fh)
            os.chmod(tmp, _new_file_mode(path))
            os.replace(tmp, path)
        else:
            with open(path, "x" + mode, **kw) as fh:
                tmp = path                      # ours: removed if the writing fails
                write(fh)
        tmp = None
    except FileExistsError:
        raise UsageError(option, f"{path} exists; pass --overwrite to replace it") from None
    except OSError as e:
        raise UsageError(option, f"cannot write {path}: {e.strerror or e}".splitlines()[0]) from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def open_results(args):
    """The study store ``args.file`` opened for a query (explorer.results), after the checks of
    ``--limit`` and ``--csv`` (refused before any work); one line naming the file when it is missing
    or no study store."""
    from .. import results
    from ..store import why_unreadable
    if args.limit < 0:
        raise UsageError("--limit", f"must be ≥ 0, got {args.limit}")
    if args.csv:
        check_new_file(args.csv, "--csv", args.overwrite, inputs=(args.file,))
    if not os.path.exists(args.file):
        raise UsageError(args.file, "no such file")
    try:
        return results.open(args.file)
    except KeyError as e:                   # explorer.results: what the file lacks, in words
        raise UsageError(args.file, str(e.args[0] if e.args else e).splitlines()[0]) from None
    except OSError as e:
        raise UsageError(args.file, why_unreadable(e)) from None


def _select(r, text):
    """The Selection of --where (explorer.query.select); a warning line on stderr when some
    computed designs met a non-finite value (a division by zero) in a comparison."""
    from ..query import QueryError, select
    if text and not text.strip():
        raise UsageError("--where", "is blank (leave it out to take every computed design)")
    try:
        sel = select(r, text)
    except QueryError as e:
        raise UsageError("--where", str(e)) from None
    n = int(np.count_nonzero(sel.nonfinite))
    if n:
        print(f"swg: warning: --where: {plural(n, 'design')} gave a non-finite value (division by zero?) "
              "in a comparison, which is false for them", file=sys.stderr)
    return sel


def where_mask(r, text):
    """The mask of --where over the grid (computed designs only)."""
    return _select(r, text).mask


def computed_note(r) -> str:
    """`` (K not computed yet)`` for an unfinished file, else empty."""
    k = r.n_designs - r.n_computed
    return f" ({k} not computed yet)" if k else ""


def echo(where_text: str, width: int = 200) -> str:
    """--where as echoed in a headline: ``(everything)`` if empty, cut to ``width`` characters."""
    if not where_text:
        return "(everything)"
    return where_text if len(where_text) <= width else where_text[:width - 1] + "…"
