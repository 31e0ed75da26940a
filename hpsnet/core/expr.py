"""hpsnet's expression language: expressions in model files, read without running code.

Model files are data people exchange: opening one must never execute anything.
Every expression field (a source's ``tau`` / ``F`` / ``omega``, a scenario's
``set`` values, ``[analysis.signals]``, a scenario's ``signals``) is read by
:func:`parse`.  The text is parsed with :func:`ast.parse` (``mode="eval"``:
parsing only -- nothing is compiled or evaluated) and the syntax tree is turned
into sympy by walking a whitelist of node types.  Anything else is a
:class:`~hpsnet.core.errors.ModelError` naming the construct.

Grammar
-------
::

    expr     := expr ("+" | "-" | "*" | "/" | "**") expr  |  ("-" | "+") expr  |  "(" expr ")"
              | number | name | call
    number   := an int or float literal (1, 0.5, 1e-4, 1_000); finite, |x| <= 1.8e308
    name     := identifier ("." identifier)*      # ONE dotted name: cylinder.A, rack.v, tyre_L.patch.v
    call     := function "(" expr ("," expr)* ["," keyword]* ")"      # functions: FUNCTIONS
    keyword  := ("y0" | "y1") "=" expr            # only ramp and step take keywords

* names: ``t`` (time), the names of the namespace given to :func:`parse`
  (model parameters, DOFs, ports, signals ...; a dotted name is looked up as a
  whole -- it is not attribute access) and the constants ``pi`` and ``e``
  (a namespace name of the same spelling wins over a constant).
* operators: ``**`` is the power (``^`` is rejected with a hint), ``/`` true division.
* no strings, comparisons, boolean or bitwise operators, conditional expressions,
  subscripts, lambdas, comprehensions, keyword arguments other than ``y0``/``y1``,
  starred arguments, attribute access on anything but a name, calls of anything but
  a listed function, names starting with ``__``, non-ASCII or control characters.

Functions (:data:`FUNCTIONS`) and their sympy forms
---------------------------------------------------
``sin cos tan exp log sqrt tanh atan`` (one argument) map to the sympy functions
of the same meaning (``log``: natural logarithm; no ``atan2``: sympy evaluates it
into ``re()``/``nan`` pieces).  The
non-smooth ones are built as ``Piecewise`` -- robust by construction: their
derivatives are ``Piecewise`` again and print to plain numpy/math code whatever
the assumptions on the symbols (``sympy.Abs``/``sign`` of a symbol not declared
real differentiate into ``re``/``im``/``Derivative`` terms, and ``Min``/``Max``
into ``Heaviside``; the project's symbols are not declared real)::

    abs(x)              Piecewise((-x, x < 0), (x, True))
    sign(x)             Piecewise((-1, x < 0), (1, x > 0), (0, True))
    min(a, b)           Piecewise((a, a - b <= 0), (b, True))
    min(a, b, c, ...)   Piecewise((min(a, c, ...), a - b <= 0), (min(b, c, ...), True))   (2 to 6 arguments)
    max(...)            the same with >=
    clip(x, lo, hi)     Piecewise((lo, x - lo < 0), (hi, x - hi > 0), (x, True))
    ramp(t0, t1, y0=0, y1=1)
                        Piecewise((y0, t < t0), (y0 + (y1 - y0)*(t - t0)/(t1 - t0), t < t1), (y1, True))
    step(t0, y0=0, y1=1)
                        Piecewise((y0, t < t0), (y1, True))

``ramp`` and ``step`` are exactly the constructions of the former parser, so the
code generated for existing models is unchanged.  min/max/clip compare with zero
(``a - b <= 0``): sympy's canonical form of ``a <= b`` can oscillate without end
(RecursionError) when a and b share terms (``t - r <= e - r``).  min/max are a
decision tree of single comparisons, not an ``And`` per piece: the numpy code of an
``And`` cannot mix an array term (on t) with a scalar one (on parameters).

Numbers follow sympy's ``parse_expr`` (``evaluate=True``): an int literal is a
``sympy.Integer``, a float literal ``sympy.Float(literal text)``; operators are
applied with Python's operators on the sympy objects, so ``1/2`` is
``Rational(1, 2)``.

Resource bounds
---------------
Text length <= :data:`MAX_LENGTH` characters, nesting depth <=
:data:`MAX_DEPTH`, a numeric exponent |n| <= :data:`MAX_EXPONENT`, every
constant sub-expression finite as a float (checked in floating point *before*
sympy sees it, so ``9**9**9`` or ``exp(exp(1000))`` are rejected at once instead
of being evaluated exactly), and the expression tree (namespace values counted as
one node) at most :data:`MAX_SIZE` nodes.  A non-smooth function inside the
argument of another one that enters a condition (``abs(abs(t) - 1)``) costs
sympy a fold of the inner Piecewise into the condition (``piecewise_fold`` with
``simplify``), exponential in the number of pieces: ``abs(abs(t-1) + ... +
abs(t-10))`` never finishes.  So the pieces inside one condition are at most
:data:`MAX_CONDITION_PIECES` and their sum over the expression at most
:data:`MAX_CONDITION_BUDGET` (a few seconds in the worst case).  Division by zero,
``sqrt``/``log`` of a negative constant, ``zoo``, ``nan``, ``oo`` and ``I`` in the
result are errors.

:func:`check_quantity_text` is the matching guard for quantity strings
(``"1200 rpm"``) before pint reads them: pint's own evaluator runs no code, but
computes ``9**9**9`` exactly and its regular expressions are quadratic in the
length of the text.
"""
from __future__ import annotations
from collections.abc import Mapping
from typing import Any

from .errors import ModelError  # noqa: F401  (raised by parse, documented there)
from .expr_walk import CONSTANTS, FUNCTIONS, MAX_ARGS, MAX_CONDITION_BUDGET, MAX_CONDITION_PIECES, MAX_DEPTH, MAX_EXPONENT, MAX_LENGTH, MAX_SIZE, Walker, fail_at, syntax_tree
from .quantity_text import MAX_QUANTITY_LENGTH, check_quantity_text  # noqa: F401  (the guard for quantity strings)


def parse(text: str, names: Mapping[str, Any], *, where: str, file: str | None = None, t=None,
          hint: str | None = None):
    """The sympy expression of ``text``.

    ``names``: namespace, name -> sympy expression (dotted names allowed: ``"cylinder.A"``).
    ``t``: the sympy symbol of time (default ``names["t"]`` if present, else ``sympy.Symbol("t")``).
    ``where`` / ``file``: what the error messages name.  ``hint``: appended to an
    unknown-name message (e.g. which kinds of names are usable there).

    No code of the text is executed.  Raises :class:`ModelError` for anything outside the
    grammar of this module's docstring, naming the construct.  The namespace values are
    substituted at the end (the parse itself sees one placeholder per name, so its
    resource bounds do not depend on how large those values are); symbols need no
    assumptions (abs/sign/min/max/clip are Piecewise).
    """
    import sympy as sp
    from sympy.logic.boolalg import ITE

    if isinstance(text, (int, float)) and not isinstance(text, bool):
        text = repr(text)
    tree = syntax_tree(text, where=where, file=file)
    if t is None:
        t = names.get("t") if "t" in names else sp.Symbol("t")
    w = Walker(text, names, t, build=True, where=where, file=file, hint=hint)
    w.dunders(tree)
    try:
        e, _, _ = w.visit(tree)
        if w.used:
            e = e.xreplace({ph: sp.sympify(names[n], strict=True) for n, ph in w.used.items()})
        if isinstance(e, sp.Basic) and e.has(ITE):
            # sympy folds a Piecewise inside a condition into ITE(a, b, c); NumPyPrinter prints that as a
            # float numpy.select, which numpy then refuses as a condition: write it (a | c) & (~a | b)
            e = e.replace(lambda x: isinstance(x, ITE), lambda x: x.to_nnf(simplify=False))
    except ModelError:
        raise
    except RecursionError:
        raise fail_at(text, "sympy cannot build this expression (its Piecewise simplification does not terminate); "
                    "write it differently, e.g. split a min/max", where=where, file=file) from None
    except TypeError as exc:  # sympy refusing a comparison (of zoo, nan, a complex value) inside a Piecewise
        if "comparison" in str(exc):
            raise fail_at(text, "a condition of abs/sign/min/max/clip/ramp/step compares a value that is not a finite "
                        f"real number (a division by zero?): {exc}"[:300], where=where, file=file) from None
        raise fail_at(text, f"cannot build the expression: TypeError: {exc}"[:300], where=where, file=file) from None
    except Exception as exc:  # anything else sympy refuses
        raise fail_at(text, f"cannot build the expression: {exc.__class__.__name__}: {exc}"[:300],
                    where=where, file=file) from None
    if isinstance(e, (int, float)):
        e = sp.sympify(e)
    if not isinstance(e, sp.Expr):
        raise fail_at(text, "not a scalar expression", where=where, file=file)
    if e.has(sp.zoo, sp.oo, sp.S.NegativeInfinity, sp.nan):
        raise fail_at(text, "not finite (a division by zero, or a function at a pole)", where=where, file=file)
    if e.has(sp.I):
        raise fail_at(text, "complex-valued (e.g. sqrt or log of a negative number)", where=where, file=file)
    return e


def free_names(text: str, *, where: str = "expression", file: str | None = None) -> set[str]:
    """The names ``text`` reads as values (dotted names whole; ``t``, ``pi``, ``e`` included,
    function names not), without sympy and without evaluating anything.  The text is
    validated against the grammar (a :class:`ModelError` as :func:`parse` would raise,
    except for unknown names, which need the namespace)."""
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        text = repr(text)
    tree = syntax_tree(text, where=where, file=file)
    w = Walker(text, None, None, build=False, where=where, file=file, hint=None)
    w.dunders(tree)
    w.visit(tree)
    return set(w.seen)


def describe() -> str:
    """The functions and constants as Markdown list items (for the README and --help)."""
    lines = [f"- `{doc.split(':', 1)[0]}`:{doc.split(':', 1)[1]}" for doc in FUNCTIONS.values()]
    lines += [f"- `{k}`: {v}" for k, v in CONSTANTS.items()]
    return "\n".join(lines)
