"""Design by solving the continuous model (issue 18): the profile shift or wave-generator deformation
at which a clearance metric equals a target, and the boundary curve ξ_G(ξ_R) traced at that target.

The equation is f(v) = metric(v) − target = 0, where ``metric`` is the backend's refined minimum
``min_gap`` or its ``backlash`` (mm; MODEL.md §3) and ``v`` one of ``x_circ`` (ξ_G, the other shift
given), ``x_flex`` (ξ_R) or ``w0`` [mm] (both shifts given). The minimum over ψ is continuous in ``v`` but
has kinks where the critical place changes, and need not be monotonic, so nothing here assumes it is:

1. the range is scanned with ``scan_points`` designs in one backend batch (points the model refuses,
   kernels.model.validate, are left out: the range is cut to its valid part, its edges found by
   bisection on the input rules, and the cut is reported);
2. every pair of neighbouring samples whose f changes sign is a bracket; every local extremum of the
   samples that stays on one side of the target (a kink or a bump between samples could hide a pair of
   roots there) is refined by a batched bracketing minimisation (Chandrupatla,
   ``scipy.optimize.elementwise.find_minimum``) and, where it crosses the target, split into two
   brackets (an extremum within the tolerance of the target is a touching root);
3. every bracket is solved at once by ``scipy.optimize.elementwise.find_root`` (Chandrupatla's
   method): each iteration is one backend batch of the brackets not yet converged, until
   |metric − target| ≤ F_TOL (0.0005 µm, a twentieth of the 0.01 µm asked for).

Every root in the range is reported. A trace solves many problems (one per value of the given shift)
in the same batches and links the roots of consecutive points into branches.

Units: shifts dimensionless, lengths mm, inside this module; :func:`run_design` returns the JSON-ready
result in user units (µm for clearances, degrees, mm for w0 and tooth thicknesses, and thicknesses in
units of the module as ``*_m``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from kernels import model as M
from kernels import reference as R
from kernels import strength as S

UM = 1000.0
F_TOL = 5e-7                 # mm: |metric − target| the root finder reaches (0.0005 µm: the table shows the target)
X_TOL = 1e-12                # absolute tolerance on the variable (shifts, mm) where f cannot get closer
EDGE_TOL = 1e-9              # the validity edge of a range, found to this (relative to the range width)
DEFAULT_SCAN_POINTS = 41
VARIABLES = ("x_circ", "x_flex", "w0")
METRICS = ("min_gap", "backlash")
SYMBOL = {"x_circ": "ξ_G", "x_flex": "ξ_R", "w0": "w0"}
METRIC_WORDS = {"min_gap": "min gap", "backlash": "backlash"}
FLOAT32_BOUND_UM = 0.025     # README: float32 kernels' refined minima and backlash against float64


class DesignInputError(ValueError):
    """Bad input to the solver: ``param`` names it (a variable, a range), ``rule`` says what is wrong."""

    def __init__(self, param: str, rule: str):
        super().__init__(f"{param}: {rule}")
        self.param, self.rule = param, rule


def default_range(design: M.Design, variable: str):
    """The default search range of ``variable`` for a (scalar) design: a shift within [other − 1,
    other + 2] (ξ_G from ξ_R, ξ_R from ξ_G: issue 18), w0 within [0.5, 1.5] × m·n_w/2, clipped below 0.1 r_R
    (MODEL.md §1's w0 rule)."""
    if variable == "x_circ":
        x = float(design.x_flex)
        return x - 1.0, x + 2.0
    if variable == "x_flex":
        x = float(design.x_circ)
        return x - 1.0, x + 2.0
    if variable == "w0":
        w = float(design.module) * int(design.waves) / 2.0
        cap = M.MAX_W_FRACTION * float(design.module) * float(design.z_flex) / 2.0
        return 0.5 * w, min(1.5 * w, cap * (1.0 - 1e-9))
    raise DesignInputError("variable", f"must be one of {', '.join(VARIABLES)} (got {variable!r})")


# --------------------------------------------------------------------------- counting evaluations

@dataclass
class Counter:
    """Backend calls and designs evaluated (the cost of a solve)."""
    calls: int = 0
    designs: int = 0


@dataclass
class Problem:
    """One equation f(v) = 0 over [lo, hi]: the design ``fields`` besides the solved variable (the given
    shift of a trace point), the range, and what the scan found."""
    fields: dict
    lo: float
    hi: float
    valid: list = field(default_factory=list)      # valid sub-ranges [(a, b)]
    cut: list = field(default_factory=list)        # why the range was cut: InputError texts
    invalid_error: object = None                   # the InputError where no point is valid
    scan_x: np.ndarray | None = None
    scan_f: np.ndarray | None = None
    roots: list = field(default_factory=list)      # (x, touching)
    span: tuple | None = None                      # (least, largest) metric seen [mm]


def _batch(base: M.Design, variable: str, x, fields_list):
    """One batch Design: ``base`` with ``variable`` = x (n,) and each row's ``fields`` (dicts)."""
    kw = {variable: np.asarray(x, dtype=float)}
    for name in {k for f in fields_list for k in f}:
        kw[name] = np.array([float(f.get(name, getattr(base, name))) for f in fields_list])
    return base.with_(**kw)


def _valid(base: M.Design, variable: str, x: float, fields: dict):
    """None if the design is accepted by kernels.model.validate, else its InputError."""
    try:
        M.validate(base.with_(**{variable: float(x)}, **fields))
        return None
    except M.InputError as e:
        return e


class _Evaluator:
    """f for many problems at once: one backend call per batch; values of (problem, x) already
    computed (the scan's bracket ends) are not computed again."""

    def __init__(self, base, variable, metric, target, backend, opts, problems, counter):
        self.base, self.variable, self.metric, self.target = base, variable, metric, target
        self.backend, self.opts, self.problems, self.counter = backend, opts, problems, counter
        self.cache = {}

    def __call__(self, x, pidx):
        x = np.asarray(x, dtype=float)
        shape = x.shape
        xs = x.reshape(-1)
        ps = np.broadcast_to(np.asarray(pidx), shape).reshape(-1).astype(int)
        out = np.empty(xs.size)
        todo = []
        for i, (p, v) in enumerate(zip(ps, xs)):
            key = (int(p), float(v))
            if key in self.cache:
                out[i] = self.cache[key]
            else:
                todo.append(i)
        if todo:
            vals = self.metric_of(xs[todo], ps[todo]) - self.target
            for i, fv in zip(todo, vals):
                out[i] = fv
                self.cache[(int(ps[i]), float(xs[i]))] = float(fv)
        return out.reshape(shape)

    def metric_of(self, xs, ps):
        """The metric [mm] of the designs (problem ps[i], variable xs[i]); NaN where the model refuses one."""
        xs, ps = np.asarray(xs, dtype=float), np.asarray(ps, dtype=int)
        out = np.full(xs.size, np.nan)
        fl = [self.problems[p].fields for p in ps]
        ok = np.ones(xs.size, dtype=bool)
        try:
            M.validate(_batch(self.base, self.variable, xs, fl))
        except M.InputError:
            ok = np.array([_valid(self.base, self.variable, v, f) is None for v, f in zip(xs, fl)])
        idx = np.flatnonzero(ok)
        if idx.size:
            d = _batch(self.base, self.variable, xs[idx], [fl[i] for i in idx])
            self.counter.calls += 1
            self.counter.designs += int(idx.size)
            res = self.backend.evaluate(d, self.opts)
            out[idx] = np.asarray(res[self.metric], dtype=float)
        return out


def _valid_parts(base, variable, prob: Problem, n: int):
    """Cut [lo, hi] of ``prob`` to the parts the model accepts: n probe points, and each edge between an
    accepted and a refused probe found by bisection on the input rules. Sets prob.valid, prob.cut and
    prob.invalid_error."""
    xs = np.linspace(prob.lo, prob.hi, n)
    errs = [_valid(base, variable, x, prob.fields) for x in xs]
    good = [e is None for e in errs]
    if not any(good):
        prob.invalid_error = errs[n // 2]
        prob.cut = sorted({f"{e.param}: {e.rule}" for e in errs if e is not None})
        return
    tol = EDGE_TOL * (prob.hi - prob.lo)

    def edge(a, b):               # a valid, b refused: the last valid point towards b
        while abs(b - a) > tol:
            mid = 0.5 * (a + b)
            e = _valid(base, variable, mid, prob.fields)
            if e is None:
                a = mid
            else:
                b = mid
        return a

    parts = []
    i = 0
    while i < n:
        if not good[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and good[j + 1]:
            j += 1
        a = xs[i] if i == 0 else edge(xs[i], xs[i - 1])
        b = xs[j] if j == n - 1 else edge(xs[j], xs[j + 1])
        parts.append((float(a), float(b)))
        i = j + 1
    prob.valid = parts
    prob.cut = sorted({f"{e.param}: {e.rule}" for e in errs if e is not None})


def _scan_points(parts, n: int):
    """About n sample points over the valid parts (each gets its share of n by length, at least 5),
    plus a point halfway into each part's first and last interval (an extremum between the end
    samples would else be invisible). Returns (x, part index) arrays."""
    total = sum(b - a for a, b in parts) or 1.0
    xs, ids = [], []
    for k, (a, b) in enumerate(parts):
        if b <= a:
            xs.append(np.array([a]))
            ids.append(np.full(1, k))
            continue
        m = max(5, int(round(n * (b - a) / total)))
        x = np.linspace(a, b, m)
        h = x[1] - x[0]
        x = np.sort(np.concatenate([x, [a + 0.5 * h, b - 0.5 * h]]))
        xs.append(x)
        ids.append(np.full(x.size, k))
    return np.concatenate(xs), np.concatenate(ids)


def solve_problems(base: M.Design, variable: str, problems: list, metric: str, target: float, backend,
                   opts: R.Options, scan_points: int = DEFAULT_SCAN_POINTS, counter: Counter | None = None):
    """Every root of metric(v) = target [mm] in each problem's range (see the module's doc), in place
    (``Problem.roots`` as (v, touching)); all problems share the backend batches. Returns the Counter."""
    from scipy.optimize import elementwise as E
    if variable not in VARIABLES:
        raise DesignInputError("variable", f"must be one of {', '.join(VARIABLES)} (got {variable!r})")
    if metric not in METRICS:
        raise DesignInputError("metric", f"must be one of {', '.join(METRICS)} (got {metric!r})")
    counter = counter or Counter()
    ev = _Evaluator(base, variable, metric, float(target), backend, opts, problems, counter)
    # 1. the valid parts and the scan, one batch for every problem
    sx, sp, sk = [], [], []
    for p, prob in enumerate(problems):
        _valid_parts(base, variable, prob, scan_points)
        if not prob.valid:
            continue
        x, k = _scan_points(prob.valid, scan_points)
        sx.append(x)
        sk.append(k)
        sp.append(np.full(x.size, p))
    if not sx:
        return counter
    x_all, p_all, k_all = np.concatenate(sx), np.concatenate(sp), np.concatenate(sk)
    f_all = ev(x_all, p_all)
    # 2. brackets and extrema to refine
    br_a, br_b, br_p = [], [], []
    tri, tri_p, tri_s = [], [], []
    for p, prob in enumerate(problems):
        sel = p_all == p
        if not sel.any():
            continue
        x, f, k = x_all[sel], f_all[sel], k_all[sel]
        prob.scan_x, prob.scan_f = x, f
        fin = np.isfinite(f)
        if fin.any():
            prob.span = (float(np.min(f[fin])) + target, float(np.max(f[fin])) + target)
        for part in np.unique(k):
            idx = np.flatnonzero((k == part) & fin)
            xx, ff = x[idx], f[idx]
            for i in range(len(xx)):
                if abs(ff[i]) <= F_TOL:
                    prob.roots.append((float(xx[i]), False))        # a sample on the target
            for i in range(len(xx) - 1):
                if ff[i] * ff[i + 1] < 0 and abs(ff[i]) > F_TOL and abs(ff[i + 1]) > F_TOL:
                    br_a.append(xx[i]), br_b.append(xx[i + 1]), br_p.append(p)
            for i in range(1, len(xx) - 1):
                lo_ = ff[i - 1] >= ff[i] <= ff[i + 1] and (ff[i - 1] > ff[i] or ff[i + 1] > ff[i])
                hi_ = ff[i - 1] <= ff[i] >= ff[i + 1] and (ff[i - 1] < ff[i] or ff[i + 1] < ff[i])
                if lo_ and ff[i] > F_TOL:
                    tri.append((xx[i - 1], xx[i], xx[i + 1])), tri_p.append(p), tri_s.append(1.0)
                elif hi_ and ff[i] < -F_TOL:
                    tri.append((xx[i - 1], xx[i], xx[i + 1])), tri_p.append(p), tri_s.append(-1.0)
    if tri:
        t = np.array(tri)
        tp, ts = np.array(tri_p, dtype=float), np.array(tri_s)
        res = E.find_minimum(lambda x, p, s: s * ev(x, p), (t[:, 0], t[:, 1], t[:, 2]), args=(tp, ts),
                             tolerances=dict(xatol=X_TOL, fatol=F_TOL / 10))
        for (a, _, b), p, s, xe in zip(t, tp.astype(int), ts, np.asarray(res.x)):
            fe = float(ev(np.array([xe]), np.array([p]))[0])
            if not math.isfinite(fe):
                continue
            prob = problems[p]
            prob.span = (min(prob.span[0], fe + target), max(prob.span[1], fe + target))
            if abs(fe) <= F_TOL:
                prob.roots.append((float(xe), True))          # touches the target: a double root
            elif s * fe < 0:                                 # crosses: a pair of roots between samples
                br_a += [a, xe]
                br_b += [xe, b]
                br_p += [p, p]
    # 3. every bracket at once
    if br_a:
        a, b, pp = np.array(br_a), np.array(br_b), np.array(br_p, dtype=float)
        res = E.find_root(ev, (a, b), args=(pp,), tolerances=dict(xatol=X_TOL, xrtol=0.0, fatol=F_TOL,
                                                                    frtol=0.0), maxiter=200)
        for xr, p, st in zip(np.asarray(res.x), pp.astype(int), np.asarray(res.status)):
            if math.isfinite(xr) and st in (0, -2):
                problems[p].roots.append((float(xr), False))
    for prob in problems:
        prob.roots.sort()
        keep = []
        for r in prob.roots:
            if keep and abs(r[0] - keep[-1][0]) <= 1e-12 * max(1.0, abs(r[0])):
                continue
            keep.append(r)
        prob.roots = keep
    return counter


# --------------------------------------------------------------------------- the solutions

def _branches(points, widths):
    """Branch index of every root: ``points`` a list (per trace point, in order) of sorted root values,
    ``widths`` each point's range width. A root continues the branch of the nearest unclaimed root of
    the previous point within a fifth of the range; otherwise it opens a new branch."""
    out, prev, nxt = [], [], 0
    for roots, w in zip(points, widths):
        ids = [None] * len(roots)
        pairs = sorted((abs(r - q), i, j) for i, r in enumerate(roots) for j, (q, _) in enumerate(prev))
        used = set()
        for dist, i, j in pairs:
            if ids[i] is None and j not in used and dist <= 0.2 * w:
                ids[i] = prev[j][1]
                used.add(j)
        for i in range(len(roots)):
            if ids[i] is None:
                ids[i] = nxt
                nxt += 1
        out.append(ids)
        prev = list(zip(roots, ids))
    return out


def _num(x):
    x = float(x)
    return 0.0 if x == 0.0 else x


def evaluate_solutions(designs: M.Design, backend, opts: R.Options, rim_thickness=None,
                       youngs_modulus_gpa=None, constraints=None, counter: Counter | None = None) -> list:
    """The JSON-ready record of each design of a batch (the roots): clearances, backlash, engaged teeth,
    tooth-strength metrics (kernels.strength.metrics), feasibility (every minimum above its margin, and
    the constraints) with the violations in words."""
    res = backend.evaluate(designs, opts)
    if counter is not None:
        counter.calls += 1
        counter.designs += M.batch_size(designs)
    st = S.metrics(designs, res, backend, opts.engaged_thresholds, opts.psi_samples, rim_thickness,
                   youngs_modulus_gpa)
    n = M.batch_size(designs)
    if constraints is not None and constraints.any:
        ok_c, why = constraints.check(designs.module, st)
    else:
        ok_c, why = np.ones(n, dtype=bool), [[] for _ in range(n)]
    bc = lambda v: np.broadcast_to(np.asarray(v, dtype=float), (n,))
    xf, xc, w0, m = bc(designs.x_flex), bc(designs.x_circ), bc(designs.w0), bc(designs.module)
    margins = {"h_rg": opts.margin_h_rg, "h_gr": opts.margin_h_gr, "gap": opts.margin_gap}
    words = {"h_rg": "min h_RG", "h_gr": "min h_GR", "gap": "min gap"}
    out = []
    for i in range(n):
        viol = []
        for k, lim in margins.items():
            v = float(res[f"min_{k}"][i])
            if not v > lim:
                viol.append(f"{words[k]} {v * UM:.4f} µm ≤ margin {lim * UM:g} µm" if lim > 0 or v >= 0
                            else f"{words[k]} {v * UM:.4f} µm < 0 (interference)")
        viol += list(why[i])
        rim = st.get("rim_strain")
        stress = st.get("rim_stress")
        out.append({
            "x_flex": _num(xf[i]), "x_circ": _num(xc[i]), "w0_mm": _num(w0[i]),
            "min_gap_um": _num(res["min_gap"][i] * UM), "psi_gap_deg": _num(math.degrees(res["psi_gap"][i])),
            "min_h_rg_um": _num(res["min_h_rg"][i] * UM), "min_h_gr_um": _num(res["min_h_gr"][i] * UM),
            "backlash_um": _num(res["backlash"][i] * UM), "backlash_arcmin": _num(st["backlash_arcmin"][i]),
            "engaged_teeth": [_num(v) for v in np.atleast_2d(res["engaged_teeth"])[i]],
            "engaged_near_min": [_num(v) for v in st["engaged_near_min"][i]],
            "tip_land_flex_mm": _num(st["tip_land_flex"][i]), "tip_land_circ_mm": _num(st["tip_land_circ"][i]),
            "tip_land_flex_m": _num(st["tip_land_flex"][i] / m[i]),
            "tip_land_circ_m": _num(st["tip_land_circ"][i] / m[i]),
            "root_thickness_flex_mm": _num(st["root_thickness_flex"][i]),
            "root_thickness_flex_m": _num(st["root_thickness_flex"][i] / m[i]),
            "rim_strain": None if rim is None else _num(rim[i]),
            "rim_stress_mpa": None if stress is None else _num(stress[i]),
            "feasible": bool(res["feasible"][i]) and bool(ok_c[i]),
            "violations": viol,
        })
    return out


def run_design(base: M.Design, variable: str, metric: str, target_um: float, backend, opts: R.Options,
               given: str | None = None, given_values=None, value_range=None,
               scan_points: int = DEFAULT_SCAN_POINTS, rim_thickness=None, youngs_modulus_gpa=None,
               constraints=None) -> dict:
    """Solve metric(``variable``) = ``target_um`` [µm] for the design ``base`` (its ``variable`` ignored),
    at each of ``given_values`` of the field ``given`` (a trace; None: one problem at base's values),
    over ``value_range`` (lo, hi) or the default range of each problem. Returns the JSON-ready result:
    ``solutions`` (every root of every point, with ``point``, ``given``, ``branch``, ``touching``,
    ``residual_um`` and the metrics of :func:`evaluate_solutions`), ``points`` (per problem: its range,
    valid parts, what cut it, the metric's span, the number of roots), ``least_backlash`` (index into
    solutions of the feasible solution of least backlash, or None), ``evaluations`` (backend calls and
    designs) and ``notes``."""
    if not math.isfinite(target_um):
        raise DesignInputError("target", "must be a finite number of µm")
    if value_range is not None:
        lo, hi = (float(v) for v in value_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise DesignInputError("range", f"must be LO:HI with LO < HI (got {lo:g}:{hi:g})")
    if given is not None and given == variable:
        raise DesignInputError(given, "is the solved variable; it cannot be given too")
    target = target_um / UM
    values = [None] if given is None else [float(v) for v in given_values]
    problems = []
    for v in values:
        fields = {} if v is None else {given: v}
        d = base.with_(**fields)
        lo, hi = value_range if value_range is not None else default_range(d, variable)
        problems.append(Problem(fields=fields, lo=float(lo), hi=float(hi)))
    counter = Counter()
    solve_problems(base, variable, problems, metric, target, backend, opts, scan_points, counter)
    refused = [p for p in problems if not p.valid]
    if refused and len(refused) == len(problems):
        e = refused[0].invalid_error
        if e is not None and e.param != variable:
            raise e                                # the given values themselves are refused: bad input
    rows = [(k, r, t) for k, p in enumerate(problems) for r, t in p.roots]
    branch = _branches([[r for r, _ in p.roots] for p in problems], [p.hi - p.lo for p in problems])
    sols = []
    if rows:
        fl = [problems[k].fields for k, _, _ in rows]
        d = _batch(base, variable, np.array([r for _, r, _ in rows]), fl)
        sols = evaluate_solutions(d, backend, opts, rim_thickness, youngs_modulus_gpa, constraints, counter)
        seen = {}
        for s, (k, r, t) in zip(sols, rows):
            j = seen.get(k, 0)
            seen[k] = j + 1
            value = s[{"min_gap": "min_gap_um", "backlash": "backlash_um"}[metric]]
            s.update(point=k, given=None if given is None else _num(values[k]), branch=branch[k][j],
                     touching=bool(t), residual_um=_num(value - target_um))
    feas = [i for i, s in enumerate(sols) if s["feasible"]]
    least = min(feas, key=lambda i: sols[i]["backlash_um"]) if feas else None
    notes = []
    if backend.precision == "float32":
        notes.append(f"float32: the solver's accuracy is limited by the float32 bound (metrics within about "
                     f"{FLOAT32_BOUND_UM:g} µm of float64), not by its {F_TOL * UM:g} µm tolerance")
    if metric == "min_gap" and abs(target - opts.margin_gap) <= F_TOL:
        notes.append("the target gap equals the margin: whether a solution is above the margin is decided "
                     f"by the solver's {F_TOL * UM:g} µm tolerance")
    pts = []
    for k, p in enumerate(problems):
        pts.append({
            "given": None if given is None else _num(values[k]), "range": [_num(p.lo), _num(p.hi)],
            "valid_ranges": [[_num(a), _num(b)] for a, b in p.valid],
            "restricted": bool(p.cut), "restricted_by": p.cut,
            "metric_span_um": None if p.span is None else [_num(p.span[0] * UM), _num(p.span[1] * UM)],
            "roots": len(p.roots)})
        if p.cut and p.valid:
            parts = ", ".join(f"[{a:.6g}, {b:.6g}]" for a, b in p.valid)
            at = "" if given is None else f" at {SYMBOL[given]} = {values[k]:g}"
            notes.append(f"{SYMBOL[variable]} range{at} cut to {parts}, where the model accepts the design "
                         f"({'; '.join(p.cut)})")
    return {"solutions": sols, "points": pts, "least_backlash": least,
            "evaluations": {"backend_calls": counter.calls, "designs": counter.designs}, "notes": notes}


def no_solution_line(result: dict, variable: str, metric: str, target_um: float, k: int = 0) -> str:
    """One line saying why point ``k`` of ``result`` has no root: its (valid) range and the metric's span."""
    p = result["points"][k]
    sym, what = SYMBOL[variable], METRIC_WORDS[metric]
    unit = " mm" if variable == "w0" else ""
    lo, hi = p["range"]
    at = "" if p["given"] is None else f" (at the given {p['given']:g})"
    if not p["valid_ranges"]:
        why = "; ".join(p["restricted_by"]) or "the model refuses every design there"
        return f"no {sym} in [{lo:.6g}, {hi:.6g}]{unit}{at} gives a design the model accepts ({why})"
    a, b = p["metric_span_um"]
    where = f"[{lo:.6g}, {hi:.6g}]{unit}"
    if p["restricted"]:
        parts = " ∪ ".join(f"[{x:.6g}, {y:.6g}]" for x, y in p["valid_ranges"])
        where = f"{parts}{unit} (the part of [{lo:.6g}, {hi:.6g}] the model accepts)"
    return (f"no {sym} in {where}{at} gives {what} {target_um:g} µm: {what} runs from "
            f"{a:.3f} to {b:.3f} µm there")


__all__ = ["F_TOL", "DEFAULT_SCAN_POINTS", "VARIABLES", "METRICS", "SYMBOL", "DesignInputError",
           "default_range", "Problem", "Counter", "solve_problems", "evaluate_solutions", "run_design",
           "no_solution_line"]
