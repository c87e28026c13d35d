"""``swg query`` (designs satisfying an expression, and the region's extent per w0 slice) and
``swg pareto`` (the non-dominated designs over chosen objectives, after ``--where`` constraints)."""
from __future__ import annotations

import csv
import json
import math
import os
import sys
import tempfile

import numpy as np

from .check import UsageError

KEY_COLUMNS = ("x_flex", "x_circ", "w0_mm", "min_h_rg_um", "min_h_gr_um", "min_gap_um", "backlash_um")


def add_parser(subparsers) -> None:
    q = subparsers.add_parser("query", help="designs of a study file satisfying an expression",
                              description="Designs satisfying --where (metrics and axes, comparisons, and/or/not, "
                              "parentheses; e.g. \"min_gap_um > 2 and backlash_um < 10\", \"feasible and "
                              "x_flex < 0.5\"), and the region's extent per w0 slice. Only computed designs "
                              "are counted (an unfinished file says how many are not computed yet).")
    q.add_argument("file", metavar="OUT.h5")
    _common(q)
    q.set_defaults(handler=_query)
    p = subparsers.add_parser("pareto", help="non-dominated designs over chosen objectives",
                              description="The Pareto front of the designs satisfying --where over the "
                              "objectives given by --max/--min (in order; engaged_teeth is the first threshold, "
                              "engaged_teeth[T] another).")
    p.add_argument("file", metavar="OUT.h5")
    add_objective_options(p)
    p.add_argument("--keep-duplicates", action="store_true",
                   help="keep every copy of duplicated front points (default: the first only)")
    _common(p)
    p.set_defaults(handler=_pareto)


def add_objective_options(p) -> None:
    """--max NAME / --min NAME (repeatable, in order) into ``args.objectives`` as (name, maximise)."""
    p.add_argument("--max", dest="objectives", action="append", metavar="NAME", type=lambda s: (s, True),
                   help="an objective to maximise; repeatable, in order")
    p.add_argument("--min", dest="objectives", action="append", metavar="NAME", type=lambda s: (s, False),
                   help="an objective to minimise; repeatable, in order")


def _common(p) -> None:
    p.add_argument("--where", metavar="EXPR", default="",
                   help="constraints (default: every computed design); a bare 'feasible' means feasible == 1; "
                   "a comparison with a non-finite value (a division by zero) is false, with a warning")
    p.add_argument("--limit", type=int, default=20, metavar="N",
                   help="rows in the printed table and JSON (20; 0 = all)")
    p.add_argument("--csv", metavar="FILE.csv", help="write every selected design (all columns) as CSV")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --csv file")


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
    from . import results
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
        raise UsageError(args.file, f"not a swg study file ({e})".splitlines()[0]) from None


def _select(r, text):
    """The Selection of --where (explorer.query.select); a warning line on stderr when some
    computed designs met a non-finite value (a division by zero) in a comparison."""
    from .query import QueryError, select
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


def _clean(v):
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return None if math.isnan(v) else v
    if isinstance(v, np.integer):
        return int(v)
    return v


def _rows(table, order):
    cols = list(table)
    return cols, [{c: _clean(table[c][i]) for c in cols} for i in order]


def _fmt(v):
    if v is None:
        return "nan"
    if isinstance(v, float):
        if v == 0:
            return "0"
        if abs(v) < 1e-3:
            return f"{v:.4g}"
        if abs(v) < 10:
            return unsigned_zero(f"{v:.4f}".rstrip("0").rstrip("."))
        return f"{v:.3f}"
    return str(v)


def format_rows(rows, cols) -> str:
    if not rows:
        return "  (none)"
    cells = [[_fmt(r[c]) for c in cols] for r in rows]
    w = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
    out = ["  " + "  ".join(c.rjust(w[i]) for i, c in enumerate(cols))]
    out += ["  " + "  ".join(x.rjust(w[i]) for i, x in enumerate(row)) for row in cells]
    return "\n".join(out)


def _write_csv(path, cols, rows, overwrite):
    def write(fh):
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for row in rows:
            w.writerow({c: "nan" if row[c] is None else row[c] for c in cols})
    write_new_file(path, "--csv", overwrite, write)


def _show_cols(r, extra=()):
    table_cols = r.columns()
    cols = ["index"] + [c for c in KEY_COLUMNS if c in table_cols]
    if len(r.thresholds):
        cols.append(f"engaged_teeth[{r.thresholds[0]:g}]")
    cols.append("feasible")
    for e in extra:
        if e not in cols:
            cols.append(e)
    return [c for c in cols if c == "index" or c in table_cols]


def satisfy_line(r, n: int, where_text: str) -> str:
    """``N of M designs satisfy: EXPR``; on an unfinished file ``N of M computed designs satisfy
    (K not computed yet): EXPR``."""
    m = r.n_computed
    what = "designs" if m == r.n_designs else "computed designs"
    if m == 1:
        what = what[:-1]
    verb = "satisfies" if n == 1 else "satisfy"
    return f"{n} of {m} {what} {verb}{computed_note(r)}: {echo(where_text)}"


def echo(where_text: str, width: int = 200) -> str:
    """--where as echoed in a headline: ``(everything)`` if empty, cut to ``width`` characters."""
    if not where_text:
        return "(everything)"
    return where_text if len(where_text) <= width else where_text[:width - 1] + "…"


def _query(args) -> int:
    from .query import extent
    with open_results(args) as r:
        mask = where_mask(r, args.where)
        idx = np.flatnonzero(mask.reshape(-1))
        table = r.design_table(idx)
        cols, rows = _rows(table, range(idx.size))
        ext = extent(r, mask)
        shown = rows if args.limit == 0 else rows[:args.limit]
        if args.csv:
            _write_csv(args.csv, cols, rows, args.overwrite)
        if args.json:
            print(json.dumps({"file": args.file, "where": args.where, "count": int(idx.size),
                              "computed": r.n_computed, "designs_in_grid": r.n_designs, "extent": ext,
                              "designs": shown, "shown": len(shown), "csv": args.csv}, indent=2))
            return 0
        show = _show_cols(r)
        print(satisfy_line(r, int(idx.size), args.where))
        print()
        print(format_rows(shown, show))
        if len(shown) < len(rows):
            print(f"  … {len(rows) - len(shown)} more (--limit 0 for all, --csv for every column)")
        print("\n  extent per w0 slice")
        print(f"  {'w0 [mm]':>10} {'count':>7} {'fraction':>9}  {'x_flex':>17}  {'x_circ':>17}")
        for e in ext:
            if e["count"]:
                bx = f"{e['x_flex_min']:.4g} .. {e['x_flex_max']:.4g}"
                by = f"{e['x_circ_min']:.4g} .. {e['x_circ_max']:.4g}"
            else:
                bx = by = "-"
            print(f"  {e['w0_mm']:>10.4g} {e['count']:>7} {e['fraction']:>9.3f}  {bx:>17}  {by:>17}")
        if args.csv:
            print(f"\n  {plural(len(rows), 'design')} written to {args.csv}")
    return 0


def _pareto(args) -> int:
    from .pareto import front
    if not args.objectives:
        raise UsageError("--max/--min", "give at least one objective")
    with open_results(args) as r:
        for name, mx in args.objectives:
            if r.canonical(name) is None:
                raise UsageError("--max" if mx else "--min",
                                 f"unknown name {name!r}; valid names: " + ", ".join(r.names()))
        mask = where_mask(r, args.where)
        idx = front(r, args.objectives, mask, args.keep_duplicates)
        first, mx0 = args.objectives[0]
        key = r.resolve(first).reshape(-1)[idx]
        idx = idx[np.argsort(-key if mx0 else key, kind="stable")]
        table = r.design_table(idx)
        cols, rows = _rows(table, range(idx.size))
        shown = rows if args.limit == 0 else rows[:args.limit]
        objs = [{"name": r.label(n), "sense": "max" if m else "min"} for n, m in args.objectives]
        if args.csv:
            _write_csv(args.csv, cols, rows, args.overwrite)
        n_cand = int(mask.sum())
        if args.json:
            print(json.dumps({"file": args.file, "where": args.where, "objectives": objs,
                              "candidates": n_cand, "computed": r.n_computed, "designs_in_grid": r.n_designs,
                              "count": int(idx.size), "designs": shown, "shown": len(shown),
                              "csv": args.csv}, indent=2))
            return 0
        desc = ", ".join(f"{o['sense']} {o['name']}" for o in objs)
        print(f"Pareto front ({desc}): {plural(int(idx.size), 'design')} of {n_cand} satisfying "
              f"{echo(args.where)}{computed_note(r)}")
        print()
        print(format_rows(shown, _show_cols(r, [o["name"] for o in objs])))
        if len(shown) < len(rows):
            print(f"  … {len(rows) - len(shown)} more (--limit 0 for all, --csv for every column)")
        if args.csv:
            print(f"\n  {plural(len(rows), 'design')} written to {args.csv}")
    return 0
