"""``swg query`` (designs satisfying an expression, and the region's extent per w0 slice) and
``swg pareto`` (the non-dominated designs over chosen objectives, after ``--where`` constraints)."""
from __future__ import annotations

import csv
import json
import math
import os

import numpy as np

from .check import UsageError

KEY_COLUMNS = ("x_flex", "x_circ", "w0_mm", "min_h_rg_um", "min_h_gr_um", "min_gap_um", "backlash_um")


def add_parser(subparsers) -> None:
    q = subparsers.add_parser("query", help="designs of a study file satisfying an expression",
                              description="Designs satisfying --where (metrics and axes, comparisons, and/or/not, "
                              "parentheses; e.g. \"min_gap_um > 2 and backlash_um < 10\"), and the region's "
                              "extent per w0 slice.")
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
    p.add_argument("--where", metavar="EXPR", default="", help="constraints (default: every computed design)")
    p.add_argument("--limit", type=int, default=20, metavar="N",
                   help="rows in the printed table and JSON (20; 0 = all)")
    p.add_argument("--csv", metavar="FILE.csv", help="write every selected design (all columns) as CSV")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --csv file")


def _open(args):
    from . import results
    if args.limit < 0:
        raise UsageError("--limit", f"must be ≥ 0, got {args.limit}")
    if args.csv and os.path.exists(args.csv) and not args.overwrite:
        raise UsageError("--csv", f"{args.csv} exists (use --overwrite)")
    if not os.path.exists(args.file):
        raise UsageError(args.file, "no such file")
    try:
        return results.open(args.file)
    except (OSError, KeyError) as e:
        raise UsageError(args.file, f"not a swg study file ({e})".splitlines()[0]) from None


def _where(r, text):
    from .query import QueryError, where
    try:
        return where(r, text)
    except QueryError as e:
        raise UsageError("--where", str(e)) from None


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
        return f"{v:.4g}" if abs(v) < 1e-3 and v != 0 else f"{v:.4f}".rstrip("0").rstrip(".") if abs(v) < 10 else f"{v:.3f}"
    return str(v)


def format_rows(rows, cols) -> str:
    if not rows:
        return "  (none)"
    cells = [[_fmt(r[c]) for c in cols] for r in rows]
    w = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
    out = ["  " + "  ".join(c.rjust(w[i]) for i, c in enumerate(cols))]
    out += ["  " + "  ".join(x.rjust(w[i]) for i, x in enumerate(row)) for row in cells]
    return "\n".join(out)


def _write_csv(path, cols, rows):
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for row in rows:
            w.writerow({c: "nan" if row[c] is None else row[c] for c in cols})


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


def _query(args) -> int:
    from .query import extent
    with _open(args) as r:
        mask = _where(r, args.where)
        idx = np.flatnonzero(mask.reshape(-1))
        table = r.design_table(idx)
        cols, rows = _rows(table, range(idx.size))
        ext = extent(r, mask)
        shown = rows if args.limit == 0 else rows[:args.limit]
        if args.csv:
            _write_csv(args.csv, cols, rows)
        if args.json:
            print(json.dumps({"file": args.file, "where": args.where, "count": int(idx.size),
                              "designs_in_grid": r.n_designs, "extent": ext, "designs": shown,
                              "shown": len(shown), "csv": args.csv}, indent=2))
            return 0
        show = _show_cols(r)
        print(f"{idx.size} of {r.n_designs} designs satisfy: {args.where or '(everything)'}")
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
            print(f"\n  {len(rows)} designs written to {args.csv}")
    return 0


def _pareto(args) -> int:
    from .pareto import front
    if not args.objectives:
        raise UsageError("--max/--min", "give at least one objective")
    with _open(args) as r:
        for name, mx in args.objectives:
            if r.canonical(name) is None:
                raise UsageError("--max" if mx else "--min",
                                 f"unknown name {name!r}; valid names: " + ", ".join(r.names()))
        mask = _where(r, args.where)
        idx = front(r, args.objectives, mask, args.keep_duplicates)
        first, mx0 = args.objectives[0]
        key = r.resolve(first).reshape(-1)[idx]
        idx = idx[np.argsort(-key if mx0 else key, kind="stable")]
        table = r.design_table(idx)
        cols, rows = _rows(table, range(idx.size))
        shown = rows if args.limit == 0 else rows[:args.limit]
        objs = [{"name": r.label(n), "sense": "max" if m else "min"} for n, m in args.objectives]
        if args.csv:
            _write_csv(args.csv, cols, rows)
        if args.json:
            print(json.dumps({"file": args.file, "where": args.where, "objectives": objs,
                              "candidates": int(mask.sum()), "count": int(idx.size),
                              "designs": shown, "shown": len(shown), "csv": args.csv}, indent=2))
            return 0
        desc = ", ".join(f"{o['sense']} {o['name']}" for o in objs)
        print(f"Pareto front ({desc}): {idx.size} designs of {int(mask.sum())} satisfying "
              f"{args.where or '(everything)'}")
        print()
        print(format_rows(shown, _show_cols(r, [o["name"] for o in objs])))
        if len(shown) < len(rows):
            print(f"  … {len(rows) - len(shown)} more (--limit 0 for all, --csv for every column)")
        if args.csv:
            print(f"\n  {len(rows)} designs written to {args.csv}")
    return 0
