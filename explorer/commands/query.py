"""``swg query`` (designs satisfying an expression, and the region's extent per w0 slice) and
``swg pareto`` (the non-dominated designs over chosen objectives, after ``--where`` constraints)."""
from __future__ import annotations

import csv
import json
import math

import numpy as np

from ..errors import UsageError
from .common import computed_note, echo, open_results, plural, unsigned_zero, where_mask, write_new_file
from .options import add_objective_options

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


def _common(p) -> None:
    p.add_argument("--where", metavar="EXPR", default="",
                   help="constraints (default: every computed design); a bare 'feasible' means feasible == 1; "
                   "a comparison with a non-finite value (a division by zero) is false, with a warning")
    p.add_argument("--limit", type=int, default=20, metavar="N",
                   help="rows in the printed table and JSON (20; 0 = all)")
    p.add_argument("--csv", metavar="FILE.csv", help="write every selected design (all columns) as CSV")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --csv file")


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


def _query(args) -> int:
    from ..query import extent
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
    from ..pareto import front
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
