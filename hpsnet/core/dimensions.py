"""Dimensional analysis of the expression language (:mod:`hpsnet.core.expr`): is an expression's
dimension consistent, and does it fit the field it is written in?

The analysis walks the expression's syntax tree (the same tree :func:`hpsnet.core.expr.parse` checked;
nothing is evaluated), each name carrying the SI dimension of its unit (a pint dimensionality), ``t``
a time.  A model file's numbers carry no unit, so the rules say what a number is where it stands:

* in a product with a parameter, a number is a dimensionless factor (``T1*0.5`` is a torque, and so
  is ``T1*step(0.01)``: step's values 0 and 1 are numbers);
* in a sum (and among the values of ``abs``/``min``/``max``/``clip``/``ramp``/``step``), a number takes the
  dimension of the other terms (``T1 + 2``: 2 N*m);
* next to ``t`` alone, a number is the rate that goes with it (``sin(10*t)``: 10 is in 1/s; ``100*t`` as
  a force: 100 N/s) -- such a product counts as a number, like an expression of numbers only
  (``T1*sin(10*t)`` is a torque).  ``g*t`` with ``g`` in 1/s is dimensionless; ``T1*t`` is N*m*s.

Free as well (not checked): a ``[parameters]`` entry given as a bare number that no component binds
(its unit is unknown), and the names whose dimension the caller does not know (a DOF, a component
variable or a reaction in a signal).

What is refused, with a one-line error naming the expression and what does not agree:

* terms of a sum, or values of abs/min/max/clip/ramp/step, with different dimensions (``T1 + m.m``);
* a dimensioned argument of ``sin cos tan exp log tanh atan`` (``sin(T1)``, ``exp(t)``), a
  dimensioned exponent, a dimensioned base raised to a power that is not a constant;
* a time of ``ramp``/``step`` that is not a time (``step(T1)``);
* in a field with a unit (a torque source's ``tau`` in N*m): a dimensioned expression of another
  dimension (``m.m*step(0.01)``, a mass).  A free or dimensionless expression (a ratio of parameters, a
  coefficient, an angle in rad) fits any field: its numbers are in the field's SI unit.

Angles are dimensionless (pint: rad = 1), so N*m/rad times rad is N*m.
"""
from __future__ import annotations

import ast
import math
from collections.abc import Mapping

from .errors import ModelError
from .expr_walk import syntax_tree
from .units import unit_quantity

_ONE_ARG = ("sin", "cos", "tan", "exp", "log", "tanh", "atan")
_NUMBER, _FREE, _KNOWN = "number", "free", "known"


def dimension_of(unit: str | None):
    """The pint dimensionality of a unit string (``""``: dimensionless), ``None`` for no unit."""
    if unit is None:
        return None
    return unit_quantity(unit).dimensionality


def describe(dim) -> str:
    """A dimension as pint writes it (``[length] ** 2 * [mass] / [time] ** 2``), or ``dimensionless``."""
    return "dimensionless" if dim is None or not dim else str(dim)


class _Mismatch(Exception):
    def __init__(self, message: str):
        self.message = message


class _Dim:
    """The dimension of a sub-expression: a number (with its value when constant), free, or known."""

    __slots__ = ("kind", "dim", "value", "timed")

    def __init__(self, kind, dim=None, value=None, timed=False):
        self.kind, self.dim, self.value, self.timed = kind, dim, value, timed

    @property
    def dimensioned(self) -> bool:
        return self.kind == _KNOWN and bool(self.dim)


class _Walk:
    """One pass over the syntax tree: the :class:`_Dim` of each node."""

    def __init__(self, text: str, dims: Mapping):
        self.text, self.dims = text, dims
        self.time = dimension_of("s")

    def src(self, node) -> str:
        s = ast.get_source_segment(self.text.strip(), node) or ast.unparse(node)
        return s if len(s) <= 50 else s[:47] + "..."

    def visit(self, node) -> _Dim:
        if isinstance(node, ast.Expression):
            return self.visit(node.body)
        if isinstance(node, ast.Constant):
            return _Dim(_NUMBER, value=float(node.value))
        if isinstance(node, (ast.Name, ast.Attribute)):
            return self.name(ast.unparse(node))
        if isinstance(node, ast.UnaryOp):
            d = self.visit(node.operand)
            neg = isinstance(node.op, ast.USub) and d.value is not None
            return _Dim(d.kind, d.dim, -d.value if neg else d.value, d.timed)
        if isinstance(node, ast.BinOp):
            return self.binop(node)
        if isinstance(node, ast.Call):
            return self.call(node)
        return _Dim(_FREE)         # not reached: the grammar has no other node

    def name(self, n: str) -> _Dim:
        if n == "t":
            return _Dim(_KNOWN, self.time, timed=True)
        if n in ("pi", "e") and n not in self.dims:
            return _Dim(_NUMBER, value=math.pi if n == "pi" else math.e)
        d = self.dims.get(n)
        return _Dim(_FREE) if d is None else _Dim(_KNOWN, d)

    def binop(self, node) -> _Dim:
        a, b = self.visit(node.left), self.visit(node.right)
        if isinstance(node.op, (ast.Add, ast.Sub)):
            return self.agree([(node.left, a), (node.right, b)], "the terms of a sum")
        if isinstance(node.op, ast.Pow):
            return self.power(node, a, b)
        if isinstance(node.op, ast.Div):
            b = _Dim(b.kind, b.dim ** -1 if b.dim else b.dim, 1.0 / b.value if b.value else None, b.timed)
        return self.product(a, b)

    def product(self, a: _Dim, b: _Dim) -> _Dim:
        if _FREE in (a.kind, b.kind):
            return _Dim(_FREE)
        if a.kind == b.kind == _NUMBER:
            return _Dim(_NUMBER, value=None if a.value is None or b.value is None else a.value * b.value)
        timed = (a.kind == _NUMBER or a.timed) and (b.kind == _NUMBER or b.timed)
        if timed and _NUMBER in (a.kind, b.kind):
            return _Dim(_NUMBER)   # a number next to t alone: the rate that goes with it (10*t is a number)
        if a.kind == _NUMBER:
            return _Dim(_KNOWN, b.dim, timed=b.timed)
        if b.kind == _NUMBER:
            return _Dim(_KNOWN, a.dim, timed=a.timed)
        return _Dim(_KNOWN, a.dim * b.dim, timed=a.timed and b.timed)

    def power(self, node, a: _Dim, b: _Dim) -> _Dim:
        if b.dimensioned:
            raise _Mismatch(f"an exponent must be dimensionless: {self.src(node.right)} is {describe(b.dim)}")
        if a.kind != _KNOWN:
            return _Dim(a.kind, value=None if a.value is None or b.value is None else _pow(a.value, b.value))
        if not a.dim:
            return a
        if b.kind == _NUMBER and b.value is not None:
            return _Dim(_KNOWN, a.dim ** b.value, timed=a.timed)
        raise _Mismatch(f"{self.src(node.left)} ({describe(a.dim)}) is raised to a power that is not a constant: "
                        f"{self.src(node.right)}")

    def agree(self, items, what: str) -> _Dim:
        """Terms that must have one dimension (numbers and free ones take it); the dimension they have."""
        known, first, out = None, None, _Dim(_NUMBER)
        for node, d in items:
            if d.kind == _FREE:
                out = _Dim(_FREE)
            if d.kind != _KNOWN:
                continue
            if known is None:
                known, first = d, node
            elif d.dim != known.dim:
                raise _Mismatch(f"{what} have different dimensions: {self.src(first)} is {describe(known.dim)}, "
                                f"{self.src(node)} is {describe(d.dim)}")
        if known is not None:
            return _Dim(_KNOWN, known.dim, timed=all(d.timed or d.kind != _KNOWN for _, d in items))
        return out

    def call(self, node) -> _Dim:
        fn = node.func.id
        args = list(node.args)
        kwargs = {k.arg: k.value for k in node.keywords}
        vals = [(a, self.visit(a)) for a in args] + [(v, self.visit(v)) for v in kwargs.values()]
        if fn in _ONE_ARG:
            (a, d), = vals
            if d.dimensioned:
                hint = f" (a number next to t is the rate that goes with it: {fn}(1*t))" if d.timed else ""
                raise _Mismatch(f"the argument of {fn}() must be dimensionless: {self.src(a)} is {describe(d.dim)}{hint}")
            return _Dim(d.kind, d.dim)
        if fn == "sign":
            d = vals[0][1]
            return _Dim(d.kind, d.dim ** 0 if d.kind == _KNOWN else None)
        if fn == "sqrt":
            (a, d), = vals
            return _Dim(d.kind, d.dim ** 0.5 if d.kind == _KNOWN else None)
        if fn == "abs":
            return vals[0][1]
        if fn in ("min", "max", "clip"):
            return self.agree(vals, f"the arguments of {fn}()")
        return self.timed_call(fn, node, args, kwargs)

    def timed_call(self, fn: str, node, args, kwargs) -> _Dim:
        """ramp(t0, t1, y0=0, y1=1) and step(t0, y0=0, y1=1): times compared with t, values that agree."""
        ntimes = 2 if fn == "ramp" else 1
        names = ("t0", "t1", "y0", "y1") if fn == "ramp" else ("t0", "y0", "y1")
        given = dict(zip(names, args))
        given.update(kwargs)
        for k in names[:ntimes]:
            d = self.visit(given[k])
            if d.dimensioned and d.dim != self.time:
                raise _Mismatch(f"{fn}()'s time {k} must be in s: {self.src(given[k])} is {describe(d.dim)}")
        values = [(given[k], self.visit(given[k])) for k in names[ntimes:] if k in given]
        return self.agree(values, f"the values of {fn}()") if values else _Dim(_NUMBER)


def _pow(a: float, b: float):
    try:
        return math.pow(a, b)
    except (OverflowError, ValueError, ZeroDivisionError):
        return None


def check(text: str, dims: Mapping, *, where: str, file: str | None = None, unit: str | None = None):
    """The dimension of the expression ``text`` (``None``: a number or free), its consistency checked;
    with ``unit`` (the field's unit), also that it fits the field.  ``dims``: name -> pint dimensionality,
    or ``None`` for a name whose dimension is not known.  ``text`` has passed :func:`hpsnet.core.expr.parse`.
    Raises a one-line :class:`ModelError` naming the expression and what does not agree."""
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        return None
    try:
        d = _Walk(text, dims).visit(syntax_tree(text, where=where, file=file))
    except _Mismatch as exc:
        raise ModelError(f"expression {_short(text)}: {exc.message}", file=file, where=where) from None
    if unit is not None and d.dimensioned:
        want = dimension_of(unit)
        if d.dim != want:
            raise ModelError(f"expression {_short(text)} has dimension {describe(d.dim)}; the field's unit is {unit!r} "
                             f"({describe(want)}) -- the numbers of an expression have no unit (a number next to t is the "
                             "rate that goes with it, 2*t; a constant with a unit is a [parameters] entry)",
                             file=file, where=where)
    return d.dim if d.kind == _KNOWN else None


def _short(text) -> str:
    r = repr(text)
    return r if len(r) <= 80 else r[:75] + "...'"
