"""A safe expression language over a study's designs (no ``eval``).

Grammar (recursive descent; ``and`` binds tighter than ``or``, ``not`` tighter than ``and``)::

    expr  := and ("or" and)*
    and   := not ("and" not)*
    not   := "not" not | cmp
    cmp   := sum (("<" | "<=" | ">" | ">=" | "==" | "!=") sum)*      # chained: a < b < c
    sum   := term (("+" | "-") term)*
    term  := unary (("*" | "/") unary)*
    unary := "-" unary | atom
    atom  := NUMBER | NAME | NAME "[" NUMBER "]" | "(" expr ")"

NUMBER: ``12``, ``1.5``, ``.5``, ``2e-3`` (finite). NAME: a metric or axis as stored, or with its unit
suffix (``min_gap`` or ``min_gap_um``, ``psi_gap_deg``, ``w0_mm``, ``tip_land_flex_mm``,
``rim_stress_mpa``; ``backlash_arcmin`` and ``rim_strain`` as they are), ``engaged_teeth[T]`` and
``engaged_near_min[T]`` for threshold T µm (explorer.results). A bare flag where a condition is
expected (``feasible``, ``not feasible``, ``constraints_met``) means ``FLAG == 1``.

Semantics: a design that is not computed yet satisfies no expression (not even ``not …``). A comparison
with a non-finite operand (NaN, or ±inf from a division by zero) is false; :func:`select` counts the
computed designs where that happened so that the caller can say so.

Limits (each a one-line QueryError): at most MAX_LENGTH characters, and at most MAX_DEPTH nested
parentheses / ``not`` / unary ``-``. Chains (``a and b and …``, ``a + b + …``) are flat, so a long
expression costs no recursion depth.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

CMP = ("<=", ">=", "==", "!=", "<", ">")
KEYWORDS = ("and", "or", "not")
FLAGS = ("feasible", "constraints_met")   # a bare flag as a condition means FLAG == 1
MAX_DEPTH = 50                 # nested parentheses, 'not' and unary '-'
MAX_LENGTH = 100_000           # characters


class QueryError(ValueError):
    """A bad expression: one line, with the position (1-based column) where it applies."""


_TOKEN = re.compile(r"""
    (?P<ws>\s+)
  | (?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)
  | (?P<name>[A-Za-z_][A-Za-z_0-9]*)
  | (?P<op><=|>=|==|!=|<|>|\(|\)|\[|\]|\+|-|\*|/)
""", re.X)


@dataclass
class Tok:
    kind: str   # num, name, kw, op, end
    text: str
    pos: int


def tokenize(text: str) -> list[Tok]:
    if len(text) > MAX_LENGTH:
        raise QueryError(f"is {len(text)} characters long; the limit is {MAX_LENGTH}")
    out, i = [], 0
    while i < len(text):
        m = _TOKEN.match(text, i)
        if not m:
            raise QueryError(f"unexpected character {text[i]!r} at column {i + 1}")
        kind = m.lastgroup
        if kind != "ws":
            t = m.group()
            if kind == "name" and t in KEYWORDS:
                kind = "kw"
            out.append(Tok(kind, t, i))
        i = m.end()
    out.append(Tok("end", "", len(text)))
    return out


# AST nodes: tuples ("num", value), ("name", text, pos), ("not", x), ("and"|"or", x1, x2, …),
# ("cmp", [ops], [operands]), ("arith", [ops], [operands]) (left to right), ("neg", x)
class _Parser:
    def __init__(self, text):
        self.text = text
        self.toks = tokenize(text)
        self.i = 0
        self.depth = 0

    def peek(self):
        return self.toks[self.i]

    def take(self):
        t = self.toks[self.i]
        self.i += 1
        return t

    def is_(self, kind, *texts):
        t = self.toks[self.i]
        return t.kind == kind and t.text in texts

    def fail(self, what, t=None):
        t = t or self.peek()
        got = "end of expression" if t.kind == "end" else repr(t.text)
        raise QueryError(f"expected {what} at column {t.pos + 1}, got {got}")

    def nest(self, t):
        """Enter one level of nesting ('(' / 'not' / '-' at token t), within MAX_DEPTH."""
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise QueryError(f"nested more than {MAX_DEPTH} levels deep (parentheses, 'not', '-') "
                             f"at column {t.pos + 1}; the limit is {MAX_DEPTH}")

    def parse(self):
        if self.peek().kind == "end":
            raise QueryError("empty expression")
        node = self.expr()
        if self.peek().kind != "end":
            self.fail("an operator or the end")
        return node

    def _chain(self, kind, kw, sub):
        items = [sub()]
        while self.is_("kw", kw):
            self.take()
            items.append(sub())
        return items[0] if len(items) == 1 else (kind, *items)

    def expr(self):
        return self._chain("or", "or", self.and_)

    def and_(self):
        return self._chain("and", "and", self.not_)

    def not_(self):
        if self.is_("kw", "not"):
            self.nest(self.take())
            node = ("not", self.not_())
            self.depth -= 1
            return node
        return self.cmp()

    def cmp(self):
        first = self.sum()
        ops, operands = [], [first]
        while self.is_("op", *CMP):
            ops.append(self.take().text)
            operands.append(self.sum())
        return ("cmp", ops, operands) if ops else first

    def _arith(self, symbols, sub):
        ops, operands = [], [sub()]
        while self.is_("op", *symbols):
            ops.append(self.take().text)
            operands.append(sub())
        return ("arith", ops, operands) if ops else operands[0]

    def sum(self):
        return self._arith(("+", "-"), self.term)

    def term(self):
        return self._arith(("*", "/"), self.unary)

    def unary(self):
        if self.is_("op", "-"):
            self.nest(self.take())
            node = ("neg", self.unary())
            self.depth -= 1
            return node
        return self.atom()

    def number(self, t):
        v = float(t.text)
        if not math.isfinite(v):
            raise QueryError(f"number {t.text} at column {t.pos + 1} is out of range")
        return v

    def atom(self):
        t = self.peek()
        if t.kind == "num":
            self.take()
            return ("num", self.number(t))
        if t.kind == "name":
            self.take()
            name = t.text
            if self.is_("op", "["):
                self.take()
                n = self.peek()
                neg = ""
                if self.is_("op", "-"):
                    self.take()
                    neg, n = "-", self.peek()
                if n.kind != "num":
                    self.fail("a threshold number inside [ ]")
                self.take()
                if not self.is_("op", "]"):
                    self.fail("']'")
                self.take()
                name = f"{name}[{neg}{n.text}]"
            return ("name", name, t.pos)
        if self.is_("op", "("):
            self.nest(self.take())
            node = self.expr()
            if not self.is_("op", ")"):
                self.fail("')'")
            self.take()
            self.depth -= 1
            return node
        self.fail("a number, a name or '('")


def parse(text: str):
    """The AST of an expression; QueryError (one line) on a syntax error or past a limit."""
    return _Parser(text).parse()


def names_in(node) -> list[tuple[str, int]]:
    """Every (name, position) the AST refers to."""
    kind = node[0]
    if kind == "name":
        return [(node[1], node[2])]
    if kind == "num":
        return []
    if kind in ("cmp", "arith"):
        return [n for o in node[2] for n in names_in(o)]
    return [n for o in node[1:] for n in names_in(o)]      # and, or, not, neg


def _is_bool(v):
    return isinstance(v, np.ndarray) and v.dtype == bool or isinstance(v, (bool, np.bool_))


_ARITH = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide}
_CMPF = {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
         "==": np.equal, "!=": np.not_equal}


def _condition(node, lookup, nonfinite):
    """``node`` where a condition is expected: a bare flag name (``feasible``) means flag == 1."""
    if node[0] == "name" and node[1] in FLAGS:
        return np.asarray(lookup(node[1])) == 1
    return evaluate(node, lookup, nonfinite)


def evaluate(node, lookup, nonfinite: list | None = None):
    """Evaluate an AST; ``lookup(name)`` gives a NumPy array (or number) for a name.
    ``nonfinite``, if a list: it ends holding one mask, True where some comparison met a non-finite
    operand (empty if there was no comparison)."""
    kind = node[0]
    if kind == "num":
        return node[1]
    if kind == "name":
        return lookup(node[1])
    if kind == "neg":
        v = evaluate(node[1], lookup, nonfinite)
        if _is_bool(v):
            raise QueryError("'-' needs a number, got a condition")
        return -v
    if kind == "arith":
        vals = [evaluate(o, lookup, nonfinite) for o in node[2]]
        for k, v in enumerate(vals):
            if _is_bool(v):
                raise QueryError(f"'{node[1][max(k - 1, 0)]}' needs numbers, got a condition")
        out = vals[0]
        with np.errstate(all="ignore"):
            for op, v in zip(node[1], vals[1:]):
                out = _ARITH[op](out, v)
        return out
    if kind == "cmp":
        vals = [evaluate(o, lookup, nonfinite) for o in node[2]]
        if any(_is_bool(v) for v in vals):
            raise QueryError("a comparison needs numbers on both sides, got a condition "
                             "(use 'and' / 'or' to combine conditions)")
        out = True
        with np.errstate(invalid="ignore"):
            for op, a, b in zip(node[1], vals, vals[1:]):
                finite = np.isfinite(a) & np.isfinite(b)    # NaN or ±inf satisfies no comparison
                out = np.logical_and(out, _CMPF[op](a, b) & finite)
                if nonfinite is not None:    # one accumulated mask, not one per comparison
                    nonfinite[:] = [~finite | nonfinite[0]] if nonfinite else [~finite]
        return out
    if kind in ("and", "or", "not"):
        vals = [_condition(o, lookup, nonfinite) for o in node[1:]]
        if not all(_is_bool(v) for v in vals):
            raise QueryError(f"'{kind}' needs conditions (comparisons), got a number")
        if kind == "not":
            return np.logical_not(vals[0])
        fn = np.logical_and if kind == "and" else np.logical_or
        out = vals[0]
        for v in vals[1:]:               # pairwise: no stack of every operand in memory
            out = fn(out, v)
        return out
    raise AssertionError(kind)


@dataclass
class Selection:
    """The designs satisfying an expression. Masks over the grid (x_flex, x_circ, w0):
    ``mask`` the designs selected (computed ones only), ``computed`` the computed designs,
    ``nonfinite`` the computed designs for which some comparison met a non-finite operand."""
    mask: np.ndarray
    computed: np.ndarray
    nonfinite: np.ndarray


def select(results, text: str) -> Selection:
    """The designs of ``results`` satisfying ``text`` (empty: every computed design). An unknown name
    is a QueryError listing the valid names."""
    computed = results.computed()
    if text is None or not text.strip():
        return Selection(computed.copy(), computed, np.zeros(results.shape, bool))
    ast = parse(text)
    for name, pos in names_in(ast):
        if results.canonical(name) is None:
            raise QueryError(f"unknown name {name!r} at column {pos + 1}; valid names: "
                             + ", ".join(results.names()))
    acc: list = []
    v = _condition(ast, results.resolve, acc)
    if not _is_bool(v):
        raise QueryError("the expression is a number, not a condition (add a comparison such as '> 0')")
    mask = np.broadcast_to(np.asarray(v, dtype=bool), results.shape) & computed
    nonfinite = np.broadcast_to(acc[0], results.shape) if acc else np.zeros(results.shape, bool)
    return Selection(mask, computed, nonfinite & computed)


def where(results, text: str) -> np.ndarray:
    """Boolean mask over the grid (x_flex, x_circ, w0) of the computed designs satisfying ``text``
    (see :func:`select`). Empty text selects every computed design."""
    return select(results, text).mask


def extent(results, mask) -> list[dict]:
    """Per w0 slice: count, fraction of the slice in ``mask`` and the bounding box in x_flex, x_circ."""
    xf, xc, w0 = results.axes["x_flex"], results.axes["x_circ"], results.axes["w0"]
    out = []
    for k, w in enumerate(w0):
        m = mask[:, :, k]
        n = int(m.sum())
        row = {"w0_mm": float(w), "count": n, "fraction": n / m.size,
               "x_flex_min": None, "x_flex_max": None, "x_circ_min": None, "x_circ_max": None}
        if n:
            i = np.flatnonzero(m.any(axis=1))
            j = np.flatnonzero(m.any(axis=0))
            row.update(x_flex_min=float(xf[i[0]]), x_flex_max=float(xf[i[-1]]),
                       x_circ_min=float(xc[j[0]]), x_circ_max=float(xc[j[-1]]))
        out.append(row)
    return out
