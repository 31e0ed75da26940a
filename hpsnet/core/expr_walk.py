"""The walker of :mod:`hpsnet.core.expr`: Python's syntax tree of an expression, checked node by node
against a whitelist and turned into sympy (nothing is compiled or evaluated), with the resource
bounds and the function table."""
from __future__ import annotations

import ast
import difflib
import math
import re
import warnings
from collections.abc import Mapping
from typing import Any

from .errors import ModelError

MAX_LENGTH = 2000          # characters of an expression
MAX_DEPTH = 100            # nesting of the syntax tree
MAX_EXPONENT = 1000        # |n| of a numeric exponent
MAX_SIZE = 5000            # nodes of the resulting sympy tree (namespace values count as one)
MAX_ARGS = 6               # arguments of min / max (a decision tree of 2**(n-1) leaves)
MAX_CONDITION_PIECES = 6   # pieces of the non-smooth functions inside one condition (abs(abs(t)+abs(t-1)): 4)
MAX_CONDITION_BUDGET = 24  # ... summed over the conditions of the expression
_CAP = 10 ** 6
_FLOAT_MAX = 1.7976931348623157e308

#: the functions an expression may call: name -> one-line documentation (signature first)
FUNCTIONS: dict[str, str] = {
    "sin": "sin(x): sine (x in rad)",
    "cos": "cos(x): cosine (x in rad)",
    "tan": "tan(x): tangent (x in rad)",
    "exp": "exp(x): exponential",
    "log": "log(x): natural logarithm",
    "sqrt": "sqrt(x): square root",
    "tanh": "tanh(x): hyperbolic tangent (a smooth sign: tanh(beta*x))",
    "atan": "atan(x): arc tangent [rad]",
    "abs": "abs(x): absolute value, Piecewise((-x, x < 0), (x, True))",
    "sign": "sign(x): -1, 0 or 1, Piecewise((-1, x < 0), (1, x > 0), (0, True))",
    "min": "min(a, b, ...): smallest argument (2 to 6 arguments)",
    "max": "max(a, b, ...): largest argument (2 to 6 arguments)",
    "clip": "clip(x, lo, hi): x limited to [lo, hi]",
    "ramp": "ramp(t0, t1, y0=0, y1=1): y0 until t0, linear to y1 at t1, y1 after (t1 > t0)",
    "step": "step(t0, y0=0, y1=1): y0 before t0, y1 from t0 on",
}
#: constants: name -> documentation
CONSTANTS: dict[str, str] = {"pi": "pi = 3.14159...", "e": "e = 2.71828... (e**x is exp(x))"}

# name -> (positional parameter names, defaults for the trailing ones, keyword-capable names, variadic)
_SIGNATURES: dict[str, tuple[tuple[str, ...], tuple, frozenset, bool]] = {
    **{f: (("x",), (), frozenset(), False) for f in ("sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "atan",
                                                     "abs", "sign")},
    "min": (("a", "b"), (), frozenset(), True),
    "max": (("a", "b"), (), frozenset(), True),
    "clip": (("x", "lo", "hi"), (), frozenset(), False),
    "ramp": (("t0", "t1", "y0", "y1"), (0, 1), frozenset({"y0", "y1"}), False),
    "step": (("t0", "y0", "y1"), (0, 1), frozenset({"y0", "y1"}), False),
}
# the Piecewise-valued functions: indices of the arguments that enter their conditions
_PIECEWISE = {"abs": (0,), "sign": (0,), "min": None, "max": None, "clip": (0, 1, 2), "ramp": (0, 1), "step": (0,)}
_BRANCHES = {"abs": 2, "sign": 3, "min": 2, "max": 2, "clip": 3, "ramp": 3, "step": 2}
_CONDITIONS = {"abs": 1, "sign": 2, "clip": 2, "ramp": 2, "step": 1}


def _tournament(sp, args, first_wins):
    """min/max of ``args`` as a decision tree whose conditions are single comparisons of the
    arguments themselves: min(a, b, c) = Piecewise((min(a, c), a - b <= 0), (min(b, c), True)).
    (An ``And`` of comparisons per piece is smaller, but NumPy code cannot mix array and scalar
    terms in it.)"""
    if len(args) == 1:
        return args[0]
    a, b, rest = args[0], args[1], list(args[2:])
    return sp.Piecewise((_tournament(sp, [a] + rest, first_wins), first_wins(a, b)),
                        (_tournament(sp, [b] + rest, first_wins), True))


def _prod(xs) -> int:
    out = 1
    for x in xs:
        out = min(out * x, _CAP)
    return out


# former (sympy) spellings and look-alikes -> what to write instead
_HINTS = {"Abs": "abs", "Min": "min", "Max": "max", "Heaviside": "step", "Piecewise": "step, ramp, clip, min or max",
          "arctan": "atan", "arctan2": "atan(y/x)", "atan2": "atan(y/x) (sympy's atan2 evaluates into re()/nan pieces)",
          "ln": "log", "pow": "'**'", "fabs": "abs", "sgn": "sign",
          "minimum": "min", "maximum": "max", "if_": "step, ramp, clip, min or max", "where": "step, ramp, clip, min or max"}

_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_CHAIN = (ast.Add, ast.Sub, ast.Mult, ast.Div)
_REJECTED_BINOPS = {
    ast.BitXor: "bitwise operator '^' ('^' is not a power here: write '**')",
    ast.BitAnd: "bitwise operator '&'",
    ast.BitOr: "bitwise operator '|'",
    ast.LShift: "bitwise operator '<<'",
    ast.RShift: "bitwise operator '>>'",
    ast.MatMult: "matrix multiplication '@'",
    ast.Mod: "modulo operator '%'",
    ast.FloorDiv: "floor division '//'",
}
_CMP = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!=", ast.Is: "is",
        ast.IsNot: "is not", ast.In: "in", ast.NotIn: "not in"}
_REJECTED_NODES = {
    ast.Lambda: "lambda",
    ast.NamedExpr: "walrus (assignment expression ':=')",
    ast.Subscript: "subscript '[...]'",
    ast.Slice: "slice",
    ast.JoinedStr: "f-string",
    ast.FormattedValue: "f-string",
    ast.ListComp: "comprehension",
    ast.SetComp: "comprehension",
    ast.DictComp: "comprehension",
    ast.GeneratorExp: "comprehension (generator expression)",
    ast.Tuple: "tuple (a comma outside a function call)",
    ast.List: "list '[...]'",
    ast.Set: "set '{...}'",
    ast.Dict: "dict '{...}'",
    ast.Starred: "starred '*'",
    ast.Await: "await",
    ast.Yield: "yield",
    ast.YieldFrom: "yield",
    ast.IfExp: "conditional expression 'a if c else b' (use step, ramp, clip, min or max)",
}


def _show(text: str, n: int = 80) -> str:
    r = repr(text)
    return r if len(r) <= n else r[: n - 5] + "...'" + f" ({len(text)} characters)"


def _suggest(name: str, options) -> str:
    close = difflib.get_close_matches(name, list(options), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def fail_at(text, msg, *, where, file, node=None):
    col = getattr(node, "col_offset", None)
    at = f" (at column {col + 1})" if col is not None and "\n" not in text else ""
    return ModelError(f"expression {_show(text)}: {msg}{at}", file=file, where=where)


# =========================================================================== syntax
def syntax_tree(text, *, where, file) -> ast.Expression:
    """Check the raw text and parse it (parsing only) into an ``ast.Expression``."""
    if isinstance(text, bool) or not isinstance(text, str):
        raise ModelError(f"expected an expression (a string), got {type(text).__name__} {text!r}"[:200],
                         file=file, where=where)
    if len(text) > MAX_LENGTH:
        raise ModelError(f"expression too long: {len(text)} characters (at most {MAX_LENGTH})", file=file, where=where)
    for i, ch in enumerate(text):
        o = ord(ch)
        if o > 126:
            raise fail_at(text, f"non-ASCII character {ch!r} (U+{o:04X}) at position {i + 1}: expressions are plain ASCII",
                        where=where, file=file)
        if (o < 32 and ch not in "\t\n\r") or o == 127:
            raise fail_at(text, f"control character U+{o:04X} at position {i + 1}", where=where, file=file)
    if not text.strip():
        raise ModelError("empty expression", file=file, where=where)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        col = f" at column {exc.offset}" if exc.offset else ""
        raise ModelError(f"cannot parse expression {_show(text)}: syntax error{col}: {exc.msg}", file=file,
                         where=where) from None
    except (RecursionError, MemoryError):
        raise fail_at(text, f"too deeply nested (at most {MAX_DEPTH} levels)", where=where, file=file) from None
    except (ValueError, OverflowError) as exc:
        raise fail_at(text, f"cannot parse: {exc}", where=where, file=file) from None
    return tree


def _dotted(node, fail):
    """``a.b.c`` (an Attribute chain on a Name) -> "a.b.c"; anything else is an error."""
    parts = []
    cur = node
    while isinstance(cur, ast.Attribute):
        parts.append(cur.attr)
        cur = cur.value
    if not isinstance(cur, ast.Name):
        what = {ast.Constant: "a constant", ast.Call: "a call"}.get(type(cur), "an expression")
        raise fail(f"attribute access '.{parts[-1]}' on {what} (dotted names are written name.name)", node)
    parts.append(cur.id)
    parts.reverse()
    for p in parts:
        if p.startswith("__"):
            raise fail(f"dunder name {p!r}", node)
    return ".".join(parts)


# =========================================================================== the walk
class Walker:
    """One pass over the syntax tree.  ``build``: make the sympy expression (else only
    validate and collect names).  Every value is a triple (sympy expression or None,
    float value if the sub-tree is a constant else None, pieces: see :meth:`conditions`)."""

    def __init__(self, text, names, t, *, build, where, file, hint):
        self.text, self.names, self.build, self.where, self.file, self.hint = text, names, build, where, file, hint
        self.used: dict[str, Any] = {}      # dotted name -> placeholder
        self.seen: set[str] = set()         # every value name read
        self.t = t
        self._size_memo: dict = {}
        self.budget = 0                     # pieces of Piecewise inside conditions, summed
        self._pieces: dict[str, int] = {}   # namespace name -> pieces of its value
        if build:
            import sympy as sp

            self.sp = sp

    def fail(self, msg, node=None):
        return fail_at(self.text, msg, where=self.where, file=self.file, node=node)

    # ------------------------------------------------------------------ helpers
    def size(self, e) -> int:
        memo = self._size_memo
        n = memo.get(e)
        if n is None:
            n = 1 + sum(self.size(a) for a in e.args)
            memo[e] = n
        return n

    def value_pieces(self, n) -> int:
        """Pieces of a namespace value (product over the Piecewise in it, shared parts once)."""
        if not self.build:
            return 1
        sp = self.sp
        seen = set()

        def walk(e):
            if e in seen or not isinstance(e, sp.Basic):
                return 1
            seen.add(e)
            out = len(e.args) if isinstance(e, sp.Piecewise) else 1
            for a in e.args:
                out = min(out * walk(a), _CAP)
            return out

        if n not in self._pieces:
            v = self.names[n]
            self._pieces[n] = walk(v) if isinstance(v, sp.Basic) and v.args else 1
        return self._pieces[n]

    def checked(self, e, node):
        if self.build and e is not None and self.size(e) > MAX_SIZE:
            raise self.fail(f"expression too large (more than {MAX_SIZE} nodes once expanded; "
                            "nested abs/min/max/clip double at every level)", node)
        return e

    def number(self, v, node, what="value"):
        if v is None:
            return None
        if isinstance(v, complex) or not math.isfinite(v) or abs(v) > _FLOAT_MAX:
            raise self.fail(f"numeric overflow: a constant {what} is not a finite number", node)
        return v

    # ------------------------------------------------------------------ nodes
    def dunders(self, tree):
        """Report a dunder name anywhere first (``__import__(...) or 0`` names ``__import__``)."""
        for node in ast.walk(tree):
            n = node.id if isinstance(node, ast.Name) else node.attr if isinstance(node, ast.Attribute) else \
                node.arg if isinstance(node, ast.keyword) else None
            if n and n.startswith("__"):
                raise self.fail(f"dunder name {n!r}", node if hasattr(node, "col_offset") else None)

    def visit(self, node, depth=0):
        if depth > MAX_DEPTH:
            raise self.fail(f"too deeply nested (at most {MAX_DEPTH} levels)", node)
        kind = type(node)
        if kind is ast.Expression:
            return self.visit(node.body, depth + 1)
        if kind is ast.Constant:
            return self.constant(node)
        if kind is ast.Name:
            return self.name(node.id, node)
        if kind is ast.Attribute:
            return self.name(_dotted(node, self.fail), node, dotted=True)
        if kind is ast.BinOp:
            return self.binop(node, depth)
        if kind is ast.UnaryOp:
            return self.unary(node, depth)
        if kind is ast.Call:
            return self.call(node, depth)
        if kind is ast.Compare:
            ops = " ".join(_CMP.get(type(o), "?") for o in node.ops)
            chained = " (chained)" if len(node.ops) > 1 else ""
            raise self.fail(f"comparison '{ops}'{chained} (use step, ramp, clip, min or max)", node)
        if kind is ast.BoolOp:
            raise self.fail(f"boolean operator '{'and' if isinstance(node.op, ast.And) else 'or'}'", node)
        if kind in _REJECTED_NODES:
            raise self.fail(_REJECTED_NODES[kind], node)
        raise self.fail(f"unsupported construct ({kind.__name__})", node)

    def constant(self, node):
        v = node.value
        if isinstance(v, bool) or v is None:
            raise self.fail(f"{'boolean constant' if isinstance(v, bool) else 'constant'} {v!r}", node)
        if isinstance(v, str):
            raise self.fail("string", node)
        if isinstance(v, bytes):
            raise self.fail("bytes", node)
        if isinstance(v, complex):
            raise self.fail("complex number", node)
        if v is Ellipsis:
            raise self.fail("'...' (Ellipsis)", node)
        if isinstance(v, int):
            if abs(v) > _FLOAT_MAX:
                raise self.fail("number too large (at most 1.8e308)", node)
            return (self.sp.Integer(v) if self.build else None), float(v), 1
        if isinstance(v, float):
            seg = ast.get_source_segment(self.text.strip(), node) or repr(v)
            if not math.isfinite(v):
                raise self.fail(f"number {seg} out of range (not a finite float)", node)
            if v == 0.0 and re.search(r"[1-9]", seg.lower().split("e")[0]):
                raise self.fail(f"number {seg} too small (underflows to 0)", node)
            return (self.sp.Float(seg.replace("_", "")) if self.build else None), v, 1
        raise self.fail(f"constant of type {type(v).__name__}", node)

    def name(self, n, node, dotted=False):
        if not dotted and n.startswith("__"):
            raise self.fail(f"dunder name {n!r}", node)
        self.seen.add(n)
        if n == "t":
            return self.t, None, 1
        if self.names is None:              # free_names: any name is fine
            return None, None, 1
        if n in self.names:
            ph = self.used.get(n)
            if ph is None and self.build:
                ph = self.used[n] = self.sp.Dummy(n.replace(".", "_"))
            return ph, None, self.value_pieces(n)
        if n == "pi":
            return (self.sp.pi if self.build else None), math.pi, 1
        if n == "e":
            return (self.sp.E if self.build else None), math.e, 1
        if n in FUNCTIONS:
            raise self.fail(f"function {n!r} used without calling it ({FUNCTIONS[n]})", node)
        hint = f"; {self.hint}" if self.hint else ""
        raise self.fail(f"unknown name {n!r}{_suggest(n, list(self.names) + ['t', 'pi', 'e'])}{hint}", node)

    def binop(self, node, depth):
        # a left-deep chain of + - * / (a long sum) is walked iteratively: it is not nesting
        spine = []
        cur = node
        while isinstance(cur, ast.BinOp) and type(cur.op) in _CHAIN:
            spine.append(cur)
            cur = cur.left
        if spine:
            val = self.visit(cur, depth + 1)
            for n in reversed(spine):
                val = self.combine(n, val, self.visit(n.right, depth + 1))
            return val
        op = type(node.op)
        if op not in _BINOPS:
            raise self.fail(_REJECTED_BINOPS.get(op, f"operator {op.__name__}"), node)
        return self.combine(node, self.visit(node.left, depth + 1), self.visit(node.right, depth + 1))

    def combine(self, node, left, right):
        op = type(node.op)
        (a, fa, pa), (b, fb, pb) = left, right
        pd = _prod((pa, pb))
        f = None
        if op is ast.Pow:
            if fb is not None and abs(fb) > MAX_EXPONENT:
                raise self.fail(f"exponent {fb:g} too large (|exponent| <= {MAX_EXPONENT})", node)
            if fa is not None and fb is not None:
                try:
                    f = math.pow(fa, fb)
                except OverflowError:
                    raise self.fail("numeric overflow in '**'", node) from None
                except (ValueError, ZeroDivisionError):
                    msg = "division by zero (0 to a negative power)" if fa == 0 else \
                        "complex result (a negative number to a fractional power)"
                    raise self.fail(msg, node) from None
        elif op is ast.Div and fb == 0:
            raise self.fail("division by zero", node)
        elif fa is not None and fb is not None:
            f = fa + fb if op is ast.Add else fa - fb if op is ast.Sub else fa * fb if op is ast.Mult else fa / fb
        self.number(f, node, "result")
        if not self.build:
            return None, f, pd
        if op is ast.Add:
            e = a + b
        elif op is ast.Sub:
            e = a - b
        elif op is ast.Mult:
            e = a * b
        elif op is ast.Div:
            e = a / b
        else:
            e = a ** b
        return self.checked(e, node), f, pd

    def unary(self, node, depth):
        if isinstance(node.op, ast.Not):
            raise self.fail("boolean operator 'not'", node)
        if isinstance(node.op, ast.Invert):
            raise self.fail("bitwise operator '~'", node)
        a, fa, pd = self.visit(node.operand, depth + 1)
        neg = isinstance(node.op, ast.USub)
        f = None if fa is None else (-fa if neg else fa)
        if not self.build:
            return None, f, pd
        return (-a if neg else +a), f, pd

    def call(self, node, depth):
        func = node.func
        if isinstance(func, ast.Attribute):
            dn = _dotted(func, self.fail)       # names the attribute access / dunder if that is the problem
            raise self.fail(f"call of {dn!r}: attribute access / method call (functions: {', '.join(FUNCTIONS)})", node)
        if not isinstance(func, ast.Name):
            raise self.fail(f"call of a non-name ({type(func).__name__.lower()}); only functions {', '.join(FUNCTIONS)} "
                            "can be called", node)
        fn = func.id
        if fn.startswith("__"):
            raise self.fail(f"dunder name {fn!r}", node)
        if fn not in FUNCTIONS:
            if self.names is not None and fn in self.names:
                raise self.fail(f"{fn!r} is a name, not a function (functions: {', '.join(FUNCTIONS)})", node)
            hint = _HINTS.get(fn)
            extra = f"; write {hint}" if hint else _suggest(fn, FUNCTIONS)
            raise self.fail(f"unknown function {fn!r} (allowed: {', '.join(FUNCTIONS)}){extra}", node)
        params, defaults, kw_ok, variadic = _SIGNATURES[fn]
        for a in node.args:
            if isinstance(a, ast.Starred):
                raise self.fail(f"starred argument '*' in {fn}()", a)
        bound: dict[str, Any] = {}
        for kw in node.keywords:
            if kw.arg is None:
                raise self.fail(f"keyword argument unpacking '**' in {fn}()", kw.value)
            if kw.arg.startswith("__"):
                raise self.fail(f"dunder name {kw.arg!r}", kw.value)
            if kw.arg not in kw_ok:
                if kw_ok:
                    raise self.fail(f"keyword argument {kw.arg!r}: {fn} takes the keywords {', '.join(sorted(kw_ok))} "
                                    f"({FUNCTIONS[fn]})", kw.value)
                raise self.fail(f"keyword argument {kw.arg!r}: {fn} takes positional arguments only ({FUNCTIONS[fn]})",
                                kw.value)
            if kw.arg in bound:
                raise self.fail(f"keyword argument {kw.arg!r} given twice", kw.value)
            bound[kw.arg] = kw.value
        npos = len(node.args)
        nreq = len(params) - len(defaults)
        if variadic:
            if npos < len(params):
                raise self.fail(f"{fn}() needs at least {len(params)} arguments, got {npos} ({FUNCTIONS[fn]})", node)
            if npos > MAX_ARGS:
                raise self.fail(f"{fn}() takes at most {MAX_ARGS} arguments, got {npos}", node)
        elif npos > len(params):
            raise self.fail(f"{fn}() takes at most {len(params)} arguments, got {npos} ({FUNCTIONS[fn]})", node)
        for i, a in enumerate(node.args[: len(params)] if not variadic else []):
            if params[i] in bound:
                raise self.fail(f"{fn}() got two values for {params[i]!r}", node)
        if not variadic:
            missing = [p for p in params[:nreq] if p not in bound and params.index(p) >= npos]
            if missing:
                raise self.fail(f"{fn}() is missing argument(s) {', '.join(missing)} ({FUNCTIONS[fn]})", node)
        args = [self.visit(a, depth + 1) for a in node.args]
        kwargs = {k: self.visit(v, depth + 1) for k, v in bound.items()}
        if variadic:
            vals = args
        else:
            vals = []
            for i, p in enumerate(params):
                if i < npos:
                    vals.append(args[i])
                elif p in kwargs:
                    vals.append(kwargs[p])
                else:
                    d = defaults[i - nreq]
                    vals.append((d, float(d), 1))   # the former parser's Python int defaults
        return self.apply(fn, vals, node)

    # ------------------------------------------------------------------ functions
    def conditions(self, fn, vals, node):
        """Bound sympy's work on Piecewise inside conditions; the pieces of the result.

        ``pieces`` (third element of a value) estimates the number of regions of a
        sub-expression: 1 for a smooth one, the product over its Piecewise.  sympy folds a
        Piecewise that appears in a condition (``ExprCondPair`` -> ``piecewise_fold`` with
        ``simplify``) at a cost that grows with that number: ``abs(abs(t-1) + ... + abs(t-10))``
        does not finish.  So the pieces in the arguments of one condition are at most
        MAX_CONDITION_PIECES, and their sum over the expression at most MAX_CONDITION_BUDGET.
        """
        cond = _PIECEWISE[fn] or range(len(vals))
        p = [v[2] for v in vals]

        def spend(n, conditions=1):
            if n <= 1:
                return
            if n > MAX_CONDITION_PIECES:
                raise self.fail(f"non-smooth functions ({', '.join(_PIECEWISE)}) nested too deeply: an argument of "
                                f"{fn}() has about {n} pieces (at most {MAX_CONDITION_PIECES})", node)
            self.budget += n * conditions
            if self.budget > MAX_CONDITION_BUDGET:
                raise self.fail(f"too many non-smooth functions ({', '.join(_PIECEWISE)}) nested in the arguments of "
                                f"others (about {self.budget} pieces in conditions, at most {MAX_CONDITION_BUDGET})",
                                node)

        if fn in ("min", "max"):        # the decision tree of _tournament: one comparison per inner node
            def tree(first, rest):
                if not rest:
                    return
                spend(first * rest[0])
                tree(first, rest[1:])
                tree(rest[0], rest[1:])

            tree(p[0], p[1:])
            return min(2 ** (len(p) - 1) * _prod(p), _CAP)
        spend(_prod(p[i] for i in cond), _CONDITIONS[fn])
        return min(_BRANCHES[fn] * _prod(p), _CAP)

    def apply(self, fn, vals, node):
        exprs = [v[0] for v in vals]
        nums = [v[1] for v in vals]
        known = all(x is not None for x in nums)
        pd = _prod(v[2] for v in vals)
        if fn in _PIECEWISE:
            pd = self.conditions(fn, vals, node)
        f = None
        if fn == "ramp":
            t0, t1 = nums[0], nums[1]
            if t0 is not None and t1 is not None and not t1 > t0:
                raise self.fail(f"ramp(t0, t1, ...) needs t1 > t0, got t0 = {t0:g}, t1 = {t1:g}", node)
        elif fn == "clip":
            if nums[1] is not None and nums[2] is not None and nums[1] > nums[2]:
                raise self.fail(f"clip(x, lo, hi) needs lo <= hi, got lo = {nums[1]:g}, hi = {nums[2]:g}", node)
        if known and fn not in ("ramp", "step"):
            f = self.numeric(fn, nums, node)
        self.number(f, node, f"{fn}()")
        if not self.build:
            return None, f, pd
        sp = self.sp
        t = self.t
        if fn in ("sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "atan"):
            e = getattr(sp, fn)(exprs[0])
        elif fn == "abs":
            x = exprs[0]
            e = sp.Piecewise((-x, x < 0), (x, True))
        elif fn == "sign":
            x = exprs[0]
            e = sp.Piecewise((-1, x < 0), (1, x > 0), (0, True))
        elif fn in ("min", "max"):
            e = _tournament(sp, exprs, (lambda a, b: a - b <= 0) if fn == "min" else (lambda a, b: a - b >= 0))
        elif fn == "clip":
            x, lo, hi = exprs
            e = sp.Piecewise((lo, x - lo < 0), (hi, x - hi > 0), (x, True))
        elif fn == "ramp":
            t0, t1, y0, y1 = exprs
            e = sp.Piecewise((y0, t < t0), (y0 + (y1 - y0) * (t - t0) / (t1 - t0), t < t1), (y1, True))
        elif fn == "step":
            t0, y0, y1 = exprs
            e = sp.Piecewise((y0, t < t0), (y1, True))
        else:  # pragma: no cover - FUNCTIONS and this table are kept together
            raise self.fail(f"function {fn!r} has no sympy form", node)
        return self.checked(e, node), f, pd

    def numeric(self, fn, x, node):
        try:
            if fn == "sqrt":
                if x[0] < 0:
                    raise self.fail("sqrt of a negative number", node)
                return math.sqrt(x[0])
            if fn == "log":
                if x[0] <= 0:
                    raise self.fail("log of a number <= 0", node)
                return math.log(x[0])
            if fn in ("sin", "cos", "tan", "exp", "tanh", "atan"):
                return getattr(math, fn)(x[0])
            if fn == "abs":
                return abs(x[0])
            if fn == "sign":
                return float((x[0] > 0) - (x[0] < 0))
            if fn == "min":
                return min(x)
            if fn == "max":
                return max(x)
            if fn == "clip":
                return min(max(x[0], x[1]), x[2])
        except ModelError:
            raise
        except OverflowError:
            raise self.fail(f"numeric overflow in {fn}()", node) from None
        except ValueError as exc:
            raise self.fail(f"{fn}() of {', '.join(f'{v:g}' for v in x)}: {exc}", node) from None
        return None


# =========================================================================== API
