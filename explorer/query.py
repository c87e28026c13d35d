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

NUMBER: ``12``, ``1.5``, ``.5``, ``2e-3``. NAME: a metric or axis as stored, or with its unit suffix
(``min_gap`` or ``min_gap_um``, ``psi_gap_deg``, ``w0_mm``), ``engaged_teeth[T]`` for threshold T µm.
Comparisons involving NaN (not computed) are false.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

CMP = ("<=", ">=", "==", "!=", "<", ">")
KEYWORDS = ("and", "or", "not")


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


# AST nodes: tuples ("num", value), ("name", text, pos), ("not", x), ("and"|"or", a, b),
# ("cmp", [ops], [operands]), ("bin", op, a, b), ("neg", x)
class _Parser:
    def __init__(self, text):
        self.text = text
        self.toks = tokenize(text)
        self.i = 0

    def peek(self):
        return self.toks[self.i]

    def take(self):
        t = self.toks[self.i]
        self.i += 1
        return t

    def fail(self, what, t=None):
        t = t or self.peek()
        got = "end of expression" if t.kind == "end" else repr(t.text)
        raise QueryError(f"expected {what} at column {t.pos + 1}, got {got}")

    def parse(self):
        if self.peek().kind == "end":
            raise QueryError("empty expression")
        node = self.expr()
        if self.peek().kind != "end":
            self.fail("an operator or the end")
        return node

    def expr(self):
        node = self.and_()
        while self.peek().kind == "kw" and self.peek().text == "or":
            self.take()
            node = ("or", node, self.and_())
        return node

    def and_(self):
        node = self.not_()
        while self.peek().kind == "kw" and self.peek().text == "and":
            self.take()
            node = ("and", node, self.not_())
        return node

    def not_(self):
        if self.peek().kind == "kw" and self.peek().text == "not":
            self.take()
            return ("not", self.not_())
        return self.cmp()

    def cmp(self):
        first = self.sum()
        ops, operands = [], [first]
        while self.peek().kind == "op" and self.peek().text in CMP:
            ops.append(self.take().text)
            operands.append(self.sum())
        return ("cmp", ops, operands) if ops else first

    def sum(self):
        node = self.term()
        while self.peek().kind == "op" and self.peek().text in "+-":
            op = self.take().text
            node = ("bin", op, node, self.term())
        return node

    def term(self):
        node = self.unary()
        while self.peek().kind == "op" and self.peek().text in "*/":
            op = self.take().text
            node = ("bin", op, node, self.unary())
        return node

    def unary(self):
        if self.peek().kind == "op" and self.peek().text == "-":
            self.take()
            return ("neg", self.unary())
        return self.atom()

    def atom(self):
        t = self.peek()
        if t.kind == "num":
            self.take()
            return ("num", float(t.text))
        if t.kind == "name":
            self.take()
            name = t.text
            if self.peek().kind == "op" and self.peek().text == "[":
                self.take()
                n = self.peek()
                neg = ""
                if n.kind == "op" and n.text == "-":
                    self.take()
                    neg, n = "-", self.peek()
                if n.kind != "num":
                    self.fail("a threshold number inside [ ]")
                self.take()
                if not (self.peek().kind == "op" and self.peek().text == "]"):
                    self.fail("']'")
                self.take()
                name = f"{name}[{neg}{n.text}]"
            return ("name", name, t.pos)
        if t.kind == "op" and t.text == "(":
            self.take()
            node = self.expr()
            if not (self.peek().kind == "op" and self.peek().text == ")"):
                self.fail("')'")
            self.take()
            return node
        self.fail("a number, a name or '('")


def parse(text: str):
    """The AST of an expression; QueryError (one line) on a syntax error."""
    return _Parser(text).parse()


def names_in(node) -> list[tuple[str, int]]:
    """Every (name, position) the AST refers to."""
    kind = node[0]
    if kind == "name":
        return [(node[1], node[2])]
    if kind == "num":
        return []
    if kind == "cmp":
        return [n for o in node[2] for n in names_in(o)]
    if kind == "bin":
        return names_in(node[2]) + names_in(node[3])
    if kind in ("and", "or"):
        return names_in(node[1]) + names_in(node[2])
    return names_in(node[1])


def _is_bool(v):
    return isinstance(v, np.ndarray) and v.dtype == bool or isinstance(v, (bool, np.bool_))


def evaluate(node, lookup):
    """Evaluate an AST; ``lookup(name)`` gives a NumPy array (or number) for a name."""
    kind = node[0]
    if kind == "num":
        return node[1]
    if kind == "name":
        return lookup(node[1])
    if kind == "neg":
        v = evaluate(node[1], lookup)
        if _is_bool(v):
            raise QueryError("'-' needs a number, got a condition")
        return -v
    if kind == "bin":
        a, b = evaluate(node[2], lookup), evaluate(node[3], lookup)
        if _is_bool(a) or _is_bool(b):
            raise QueryError(f"'{node[1]}' needs numbers, got a condition")
        with np.errstate(divide="ignore", invalid="ignore"):
            return {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide}[node[1]](a, b)
    if kind == "cmp":
        vals = [evaluate(o, lookup) for o in node[2]]
        if any(_is_bool(v) for v in vals):
            raise QueryError("a comparison needs numbers on both sides, got a condition "
                             "(use 'and' / 'or' to combine conditions)")
        out = True
        fn = {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
              "==": np.equal, "!=": np.not_equal}
        with np.errstate(invalid="ignore"):
            for op, a, b in zip(node[1], vals, vals[1:]):
                r = fn[op](a, b)
                if op == "!=":   # NaN (not computed) satisfies no condition
                    r = r & ~np.isnan(a) & ~np.isnan(b)
                out = np.logical_and(out, r)
        return out
    if kind in ("and", "or", "not"):
        vals = [evaluate(o, lookup) for o in node[1:]]
        if not all(_is_bool(v) for v in vals):
            raise QueryError(f"'{kind}' needs conditions (comparisons), got a number")
        if kind == "not":
            return np.logical_not(vals[0])
        return (np.logical_and if kind == "and" else np.logical_or)(*vals)
    raise AssertionError(kind)


def where(results, text: str) -> np.ndarray:
    """Boolean mask over the grid (x_flex, x_circ, w0) of the designs satisfying ``text``.
    An unknown name is a QueryError listing the valid names. Empty text selects all designs."""
    if text is None or not text.strip():
        return np.ones(results.shape, dtype=bool)
    ast = parse(text)
    for name, pos in names_in(ast):
        if results.canonical(name) is None:
            raise QueryError(f"unknown name {name!r} at column {pos + 1}; valid names: "
                             + ", ".join(results.names()))
    v = evaluate(ast, results.resolve)
    if not _is_bool(v):
        raise QueryError("the expression is a number, not a condition (add a comparison such as '> 0')")
    return np.broadcast_to(np.asarray(v, dtype=bool), results.shape).copy()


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
