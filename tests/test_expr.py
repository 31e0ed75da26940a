"""hpsnet.core.expr: the expression language of model files -- no code runs when a model is read.

* a corpus of hostile expressions (code execution through __import__/eval/exec/open/getattr,
  attribute chains to object.__subclasses__, f-strings, lambdas, comprehensions, keywords,
  strings, subscripts, dunder names, sympy internals, resource exhaustion: 9**9**9, 10 000
  parentheses, huge texts, nested abs): each is a ModelError naming the construct, raised
  quickly, and a marker file the code would create never appears;
* the functions evaluate and differentiate correctly through the project's code generator
  (values against numpy, derivatives against finite differences; no re()/im() in the code);
* the former sympy-parse_expr parser and this one agree (==) on every expression of the
  bundled models;
* hypothesis: random texts and random syntax trees give a sympy expression or a ModelError;
* quantity strings (pint): no code runs either; pint's exact integer powers and quadratic
  preprocessing need the length / exponent guard expr.check_quantity_text.
"""
from __future__ import annotations

import ast
import builtins
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hpsnet.core import expr
from hpsnet.core.errors import ModelError

ROOT = Path(__file__).resolve().parents[1]
T = sp.Symbol("t")
NAMES = ("K", "K_B", "A_p", "cylinder.A", "cylinder.B", "valve.spool", "valve.sleeve", "rack", "rack.v",
         "tyre_L.patch", "tyre_L.patch.v", "pump.vanes", "pump.speed_rpm")
NS = {n: sp.Symbol(n) for n in NAMES}


class Hang(BaseException):
    """Raised by the alarm: a BaseException, so the code under test cannot swallow it."""


@contextmanager
def deadline(seconds: float):
    def on_alarm(signum, frame):
        raise Hang(f"took more than {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


# =========================================================================== the hostile corpus
# (text, a word the message must contain, grammar-only: free_names (no namespace, no sympy) rejects it too)
# MARKER is replaced by a path in tmp_path: the code would create that file.
_DEEP_PARENS = "(" * 10000 + "t" + ")" * 10000
HOSTILE = [
    # --- code execution
    ("__import__('pathlib').Path('MARKER').touch() or 0", "dunder", True),
    ("__import__('os').system('touch MARKER')", "dunder", True),
    ("eval(\"__import__('os').system('touch MARKER')\")", "unknown function 'eval'", True),
    ("exec(\"open('MARKER', 'w')\")", "unknown function 'exec'", True),
    ("open('MARKER', 'w')", "unknown function 'open'", True),
    ("open('MARKER', 'w').close() or 1", "boolean operator", True),
    ("open('MARKER', 'w').close()", "attribute access '.close' on a call", True),
    ("getattr(__builtins__, 'open')('MARKER', 'w')", "dunder name '__builtins__'", True),
    ("getattr(t, 'x')('MARKER', 'w')", "call of a non-name", True),
    ("getattr(t, 'x')", "unknown function 'getattr'", True),
    ("(lambda: open('MARKER', 'w'))()", "call of a non-name", True),
    ("lambda: 1", "lambda", True),
    ("().__class__.__bases__[0].__subclasses__()", "dunder", True),
    ("().__class__", "dunder name '__class__'", True),
    ("().real", "attribute access '.real' on an expression", True),
    ("t.__class__", "dunder", True),
    ("cylinder.A.__class__.__mro__", "dunder", True),
    ("[c for c in ().__class__.__base__.__subclasses__()]", "dunder", True),
    ("[c for c in (1, 2)]", "comprehension", True),
    ("f'{open(\"MARKER\", \"w\")}'", "f-string", True),
    ("(x := 1)", "walrus", True),
    ("[x for x in t]", "comprehension", True),
    ("{x for x in t}", "comprehension", True),
    ("{x: 1 for x in t}", "comprehension", True),
    ("sin(x for x in t)", "comprehension", True),
    ("sin(*t)", "starred", True),
    ("sin(**{'x': t})", "unpacking", True),
    ("sin(x=t)", "keyword argument 'x'", True),
    ("ramp(0, 1, y2=3)", "keyword argument 'y2'", True),
    ("ramp(0, 1, __class__=3)", "dunder", True),
    ("step(0, y0=1, y0=2)", "given twice", True),
    ("'abc'", "string", True),
    ("b'abc'", "bytes", True),
    ("t[0]", "subscript", True),
    ("t[0:1]", "subscript", True),
    ("__builtins__", "dunder", True),
    ("__import__", "dunder", True),
    ("__name__", "dunder", True),
    ("__debug__", "dunder", True),
    ("sin(t).real", "attribute access", True),
    ("(1).real", "attribute access", True),
    ("t.real", "unknown name 't.real'", False),
    ("cylinder.A.B", "unknown name 'cylinder.A.B'", False),
    ("a.b(1)", "call of 'a.b'", True),
    ("cylinder.A(1)", "call of 'cylinder.A'", True),
    ("sin(t)(t)", "call of a non-name", True),
    ("ramp(0, 1)(t)", "call of a non-name", True),
    ("import os", "syntax error", True),
    ("t; import os", "syntax error", True),
    ("t\nimport os", "syntax error", True),
    ("globals()", "unknown function", True),
    ("vars()", "unknown function", True),
    ("print(1)", "unknown function", True),
    ("breakpoint()", "unknown function", True),
    ("input()", "unknown function", True),
    ("compile('1', '', 'eval')", "unknown function", True),
    ("type(t)", "unknown function", True),
    ("await t", "await", True),
    # --- sympy internals and functions outside the list
    ("sinh(t)", "unknown function 'sinh'", True),
    ("diff(t, t)", "unknown function 'diff'", True),
    ("gamma(t)", "unknown function 'gamma'", True),
    ("Function('f')(t)", "call of a non-name", True),
    ("Symbol('x')", "unknown function 'symbol'", True),
    ("sympify('t')", "unknown function 'sympify'", True),
    ("S(1)", "unknown function 's'", True),
    ("foo(t)", "unknown function 'foo'", True),
    ("Abs(t)", "write abs", True),
    ("Heaviside(t)", "write step", True),
    ("Piecewise((1, t < 0), (0, True))", "unknown function 'piecewise'", True),
    ("floor(t)", "unknown function 'floor'", True),
    ("K(t)", "is a name, not a function", False),
    ("sin", "without calling it", False),
    ("sin(t, t)", "at most 1", True),
    ("ramp(0)", "missing", True),
    ("min(t)", "at least 2", True),
    ("min(" + ", ".join(["t"] * 7) + ")", "at most 6", True),
    # --- resources
    (_DEEP_PARENS, "too long", True),
    ("(" * 150 + "sin(t)" + ")" * 150, "", True),                 # fine for the grammar? see test below
    ("sin(" * 150 + "t" + ")" * 150, "too deeply nested", True),
    ("-" * 1500 + "t", "too deeply nested", True),
    ("(" * 300 + "t" + ")" * 300, "too many nested parentheses", True),
    ("9**9**9", "too large", True),
    ("9**9**9**9", "too large", True),
    ("10**10**10", "too large", True),
    ("2**100000", "too large", True),
    ("(t + 1)**100000", "too large", True),
    ("10**309", "overflow", True),
    ("2**1000*2**1000", "overflow", True),
    ("exp(exp(exp(100)))", "overflow", True),
    ("exp(1000)", "overflow", True),
    ("x" * 3000, "too long", True),
    ("t+" * 5000 + "t", "too long", True),
    ("abs(" * 40 + "t" + ")" * 40, "nested too deeply", True),
    ("abs(" + "+".join(f"abs(t-{i})" for i in range(10)) + ")", "nested too deeply", True),
    ("max(" + ", ".join(f"abs(t-{i})" for i in range(6)) + ")", "non-smooth", True),
    ("abs(abs(t-1)+abs(t-2)+abs(t-3))", "nested too deeply", True),
    ("+".join("abs(abs(t-1)+abs(t-2))" for _ in range(7)), "too many non-smooth", True),
    # --- numbers
    ("1e400", "out of range", True),
    ("-1e400", "out of range", True),
    ("1e-400", "underflows", True),
    ("1" * 400, "too large", True),
    ("inf", "unknown name 'inf'", False),
    ("nan", "unknown name 'nan'", False),
    ("float('inf')", "unknown function", True),
    ("1/0", "division by zero", True),
    ("t/0", "division by zero", True),
    ("0**-1", "division by zero", True),
    ("log(0)", "log", True),
    ("sqrt(-1)", "sqrt of a negative", True),
    ("(-8)**(1/3)", "complex", True),
    ("tan(pi/2)", "not finite", False),
    ("atan2(t, 1)", "unknown function 'atan2'", True),
    ("1/step(1) + abs(1/step(2))", "not a finite real", False),
    ("1/(t - t)", "not finite", False),
    ("1j", "complex", True),
    ("True", "boolean", True),
    ("False", "boolean", True),
    ("None", "constant none", True),
    ("...", "ellipsis", True),
    ("ramp(1, 1)", "t1 > t0", True),
    ("clip(t, 1, 0)", "lo <= hi", True),
    # --- operators outside the grammar
    ("t < 1", "comparison", True),
    ("0 < t < 1", "chained", True),
    ("t == 1", "comparison", True),
    ("t is t", "comparison", True),
    ("t in t", "comparison", True),
    ("t and 1", "boolean operator", True),
    ("t or 1", "boolean operator", True),
    ("not t", "boolean operator", True),
    ("t | 1", "bitwise", True),
    ("t & 1", "bitwise", True),
    ("t ^ 2", "write '**'", True),
    ("~t", "bitwise", True),
    ("t << 2", "bitwise", True),
    ("t >> 2", "bitwise", True),
    ("t @ t", "matrix multiplication", True),
    ("t % 2", "modulo", True),
    ("t // 2", "floor division", True),
    ("t if t else 1", "conditional expression", True),
    ("(t, 1)", "tuple", True),
    ("t, 1", "tuple", True),
    ("[t]", "list", True),
    ("{t}", "set", True),
    ("{'a': t}", "dict", True),
    ("2t", "syntax error", True),
    ("3!", "syntax error", True),
    # --- characters
    ("ｓｉｎ(ｔ)", "non-ascii", True),                  # NFKC would make this sin(t)
    ("__ｉｍｐｏｒｔ__('os')", "non-ascii", True),
    ("\u0455in(t)", "non-ascii", True),                # Cyrillic dze
    ("sin(t)\u200b", "non-ascii", True),               # zero-width space
    ("t\x00", "control character", True),
    ("t\x1b[2J", "control character", True),
    ("", "empty", True),
    ("   ", "empty", True),
]
# the 150 parentheses around sin(t) are legal: parentheses are not nesting in the syntax tree
HOSTILE = [h for h in HOSTILE if h[0] != "(" * 150 + "sin(t)" + ")" * 150]


def test_corpus_is_large():
    assert len(HOSTILE) >= 50


@pytest.mark.parametrize("text,word,grammar", HOSTILE, ids=[f"h{i:03d}" for i in range(len(HOSTILE))])
def test_hostile_expression_is_a_model_error(text, word, grammar, tmp_path):
    marker = tmp_path / "pwned"
    text = text.replace("MARKER", str(marker))
    t0 = time.perf_counter()
    with deadline(30):
        with pytest.raises(ModelError) as info:
            expr.parse(text, NS, where="component 'drv': parameter 'tau'", file="m.toml")
    assert time.perf_counter() - t0 < 5.0
    msg = str(info.value)
    assert msg.startswith("m.toml: component 'drv': parameter 'tau': "), msg
    assert word.lower() in msg.lower(), msg
    assert len(msg) < 700
    # free_names validates the grammar without sympy
    with deadline(30):
        if grammar:
            with pytest.raises(ModelError):
                expr.free_names(text)
        else:
            try:
                expr.free_names(text)
            except ModelError:
                pass
    assert not marker.exists()


def test_parentheses_are_not_nesting():
    assert expr.parse("(" * 150 + "sin(t)" + ")" * 150, {}, where="x") == sp.sin(T)
    assert expr.parse("t+" * 900 + "t", {}, where="x") == 901 * T        # a long sum is not deep
    assert expr.parse("*".join(["t"] * 500), {}, where="x") == T ** 500


def test_parsing_runs_no_code(monkeypatch):
    """While parsing, eval/exec never see source text and compile is only ever asked for a tree
    (ast.parse); executing module code objects (lazy imports inside sympy) is allowed."""
    corpus = ["ramp(0, 0.1, 0, 3)", "abs(abs(t) - 1) + min(t, 1, 2) + clip(t, 0, 1) + sign(t)",
              "sqrt(t) + atan(t/2) + 2**0.5 + 1/3 + 1.5e-3 + K*cylinder.A", "max(abs(t - 1), abs(t - 2))"]
    for c in corpus:                     # warm up: sympy's lazy imports
        expr.parse(c, NS, where="x")
    calls = []
    real_eval, real_exec, real_compile = builtins.eval, builtins.exec, builtins.compile

    def fake_eval(src, *a, **k):
        calls.append(("eval", src))
        if isinstance(src, str):
            raise AssertionError("eval of source text")
        return real_eval(src, *a, **k)

    def fake_exec(src, *a, **k):
        if isinstance(src, str):
            calls.append(("exec", src))
            raise AssertionError("exec of source text")
        return real_exec(src, *a, **k)

    def fake_compile(src, filename, mode, flags=0, *a, **k):
        if not flags & ast.PyCF_ONLY_AST:
            calls.append(("compile", src))
            raise AssertionError("compile to code")
        return real_compile(src, filename, mode, flags, *a, **k)

    monkeypatch.setattr(builtins, "eval", fake_eval)
    monkeypatch.setattr(builtins, "exec", fake_exec)
    monkeypatch.setattr(builtins, "compile", fake_compile)
    for c in corpus:
        expr.parse(c, NS, where="x")
        expr.free_names(c)
    for text, _, _ in HOSTILE[:60]:
        with pytest.raises(ModelError):
            expr.parse(text.replace("MARKER", "/nonexistent/x"), NS, where="x")
    monkeypatch.undo()
    assert not [c for c in calls if isinstance(c[1], str)], calls


# =========================================================================== the functions
# (text, numpy reference, kinks to stay away from)
FUNCS = [
    ("abs(t - 0.05)", lambda t: np.abs(t - 0.05)),
    ("sign(t - 0.05)", lambda t: np.sign(t - 0.05)),
    ("min(t, 0.5)", lambda t: np.minimum(t, 0.5)),
    ("max(t, 0.5)", lambda t: np.maximum(t, 0.5)),
    ("min(t, 0.5, 2*t - 0.3)", lambda t: np.minimum(np.minimum(t, 0.5), 2 * t - 0.3)),
    ("max(t**2, 0.5, -t)", lambda t: np.maximum(np.maximum(t ** 2, 0.5), -t)),
    ("clip(3*t, -1, 1)", lambda t: np.clip(3 * t, -1, 1)),
    ("ramp(0, 0.5, 1, 3)", lambda t: np.where(t < 0, 1, np.where(t < 0.5, 1 + 4 * t, 3))),
    ("ramp(0.2, 1)", lambda t: np.where(t < 0.2, 0, np.where(t < 1, (t - 0.2) / 0.8, 1))),
    ("ramp(0, 1, y1=2)", lambda t: np.where(t < 0, 0, np.where(t < 1, 2 * t, 2))),
    ("ramp(-1, 1, y0=-2, y1=2)", lambda t: np.where(t < -1, -2, np.where(t < 1, 2 * t, 2))),
    ("step(0.5)", lambda t: np.where(t < 0.5, 0, 1)),
    ("step(0.5, -1, 2)", lambda t: np.where(t < 0.5, -1, 2)),
    ("step(0.5, y0=2)", lambda t: np.where(t < 0.5, 2, 1)),
    ("sin(3*t) + cos(2*t) - tan(t/2)", lambda t: np.sin(3 * t) + np.cos(2 * t) - np.tan(t / 2)),
    ("exp(-t)*log(2 + t)", lambda t: np.exp(-t) * np.log(2 + t)),
    ("sqrt(t + 2)", lambda t: np.sqrt(t + 2)),
    ("tanh(5*t)", lambda t: np.tanh(5 * t)),
    ("atan(t)", lambda t: np.arctan(t)),
    ("pi*e**t", lambda t: np.pi * np.exp(t)),
    ("2**t", lambda t: 2.0 ** t),
    ("t**3 - 1/2*t + 1.5e-3*t**2", lambda t: t ** 3 - 0.5 * t + 1.5e-3 * t ** 2),
    ("abs(abs(t) - 0.5)", lambda t: np.abs(np.abs(t) - 0.5)),
    ("sign(sin(5*t))", lambda t: np.sign(np.sin(5 * t))),
    ("max(abs(t), 0.3)", lambda t: np.maximum(np.abs(t), 0.3)),
    ("clip(abs(t - 1), 0.2, 0.9)", lambda t: np.clip(np.abs(t - 1), 0.2, 0.9)),
    ("max(abs(t - 1), abs(t + 1), 1.5)", lambda t: np.maximum(np.maximum(np.abs(t - 1), np.abs(t + 1)), 1.5)),
    ("min(ramp(0, 1, 0, 2), step(0.5, 0, 1.5))",
     lambda t: np.minimum(np.where(t < 0, 0, np.where(t < 1, 2 * t, 2)), np.where(t < 0.5, 0, 1.5))),
]
POINTS = np.array([-1.37, -0.61, 0.013, 0.29, 0.71, 1.23, 1.87])
_BAD_CODE = re.compile(r"\b(re|im|Derivative|Heaviside|DiracDelta|Abs|sign|Subs)\(")


def _compiled(e, d, scalar):
    from hpsnet.assembly.codegen import compile_source, generate

    src = generate("f", [], [sp.Matrix([[e, d]])], extra_args=(T,), scalar=scalar,
                   vectorised=None if scalar else "t")
    assert not _BAD_CODE.search(src), src
    return compile_source(src, "f"), src


@pytest.mark.parametrize("text,ref", FUNCS, ids=[f[0] for f in FUNCS])
def test_function_values_and_derivatives(text, ref):
    e = expr.parse(text, {}, where="x")
    assert e.free_symbols <= {T}
    assert not e.has(sp.Abs, sp.sign, sp.Min, sp.Max, sp.Heaviside)
    d = sp.diff(e, T)
    assert not d.has(sp.re, sp.im, sp.Derivative, sp.DiracDelta, sp.Heaviside), d
    h = 1e-6
    fd = (ref(POINTS + h) - ref(POINTS - h)) / (2 * h)
    # scalar code (PythonCodePrinter) point by point
    f, _ = _compiled(e, d, scalar=True)
    for x, y, dy in zip(POINTS, ref(POINTS), fd):
        val, = f([], float(x))
        assert val[0, 0] == pytest.approx(y, rel=1e-12, abs=1e-12), (x, val)
        assert val[0, 1] == pytest.approx(dy, rel=1e-5, abs=1e-5), (x, val)
    # numpy code, vectorised over t
    g, _ = _compiled(e, d, scalar=False)
    out, = g([], POINTS)
    np.testing.assert_allclose(out[:, 0, 0], ref(POINTS), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out[:, 0, 1], fd, rtol=1e-5, atol=1e-5)
    # the time-domain kernel generator
    from hpsnet.assembly.codegen import compile_source, generate_kernel

    src = generate_kernel("k", [], [T], [[e, d]])
    assert not _BAD_CODE.search(src), src
    kernel = compile_source(src, "k")([])
    for x, y, dy in zip(POINTS, ref(POINTS), fd):
        (v,) = kernel([float(x)])
        assert v[0] == pytest.approx(y, rel=1e-12, abs=1e-12) and v[1] == pytest.approx(dy, rel=1e-5, abs=1e-5)


def test_values_at_the_kinks():
    f = {s: sp.lambdify(T, expr.parse(s, {}, where="x"), "math") for s in
         ("sign(t - 0.05)", "abs(t - 0.05)", "step(0.5)", "ramp(0, 0.5, 1, 3)", "clip(t, -1, 1)", "min(t, 0.5)")}
    assert f["sign(t - 0.05)"](0.05) == 0 and f["sign(t - 0.05)"](0.0) == -1 and f["sign(t - 0.05)"](1.0) == 1
    assert f["abs(t - 0.05)"](0.05) == 0
    assert f["step(0.5)"](0.5) == 1 and f["step(0.5)"](0.4999) == 0
    assert f["ramp(0, 0.5, 1, 3)"](0.0) == 1 and f["ramp(0, 0.5, 1, 3)"](0.5) == 3
    assert f["clip(t, -1, 1)"](-1.0) == -1 and f["clip(t, -1, 1)"](1.0) == 1
    assert f["min(t, 0.5)"](0.5) == 0.5


def test_non_smooth_functions_are_piecewise_whatever_the_assumptions():
    """abs/sign/min/max/clip do not rely on real symbols: the same derivative with t real or not."""
    tr = sp.Symbol("t", real=True)
    for s in ("abs(t - 0.05)", "sign(t)", "min(t, 1)", "max(t, 1, 2*t)", "clip(t, 0, 1)"):
        a = sp.diff(expr.parse(s, {}, where="x"), T)
        b = sp.diff(expr.parse(s, {}, where="x", t=tr), tr)
        assert a.xreplace({T: tr}) == b


def test_exact_sympy_forms():
    x = T - sp.Float("0.05")
    P = sp.Piecewise
    assert expr.parse("abs(t - 0.05)", {}, where="x") == P((-x, x < 0), (x, True))
    assert expr.parse("sign(t - 0.05)", {}, where="x") == P((-1, x < 0), (1, x > 0), (0, True))
    assert expr.parse("min(t, 1)", {}, where="x") == P((T, T - 1 <= 0), (1, True))
    assert expr.parse("max(t, 1, 2)", {}, where="x") == P((P((T, T - 2 >= 0), (2, True)), T - 1 >= 0), (2, True))
    a, b, c = sp.symbols("a b c")
    assert expr.parse("min(a, b, c)", {"a": a, "b": b, "c": c}, where="x") == \
        P((P((a, a - c <= 0), (c, True)), a - b <= 0), (P((b, b - c <= 0), (c, True)), True))
    assert expr.parse("clip(t, -1, 1)", {}, where="x") == P((-1, T + 1 < 0), (1, T - 1 > 0), (T, True))
    r = sp.Symbol("zz")               # sympy's a <= b oscillates for these (RecursionError); a - b <= 0 does not
    assert expr.parse("max(t - zz, e - zz, t)", {"zz": r}, where="x").has(sp.Piecewise)
    t0, t1, y0, y1 = sp.symbols("t0 t1 y0 y1")
    ns = {"t0": t0, "t1": t1, "y0": y0, "y1": y1}
    assert expr.parse("ramp(t0, t1, y0, y1)", ns, where="x") == \
        P((y0, T < t0), (y0 + (y1 - y0) * (T - t0) / (t1 - t0), T < t1), (y1, True))
    assert expr.parse("step(t0, y0, y1)", ns, where="x") == P((y0, T < t0), (y1, True))
    assert expr.parse("ramp(t0, t1)", ns, where="x") == P((0, T < t0), ((T - t0) / (t1 - t0), T < t1), (1, True))
    assert expr.parse("step(t0)", ns, where="x") == P((0, T < t0), (1, True))


# =========================================================================== names, API
def test_dotted_names_and_substitution():
    u1, u2 = sp.symbols("u1 u2")
    ns = {"rack.v": u1 + 2 * u2, "tyre_L.patch.v": u2, "A_p": sp.Symbol("A_p")}
    e = expr.parse("A_p*rack.v - tyre_L.patch.v", ns, where="x")
    assert e == ns["A_p"] * (u1 + 2 * u2) - u2
    assert expr.free_names("A_p*rack.v - tyre_L.patch.v + sin(t)*pi") == {"A_p", "rack.v", "tyre_L.patch.v", "t", "pi"}
    assert expr.free_names("ramp(0, 1, y1=K)") == {"K"}
    with pytest.raises(ModelError, match=r"unknown name 'rack.w'; did you mean 'rack.v'\?"):
        expr.parse("rack.w", ns, where="x")
    with pytest.raises(ModelError, match="names: t, parameters"):
        expr.parse("foo", ns, where="x", hint="names: t, parameters")


def test_time_symbol_and_constants():
    tr = sp.Symbol("t", real=True)
    assert expr.parse("t", {}, where="x", t=tr) is tr
    assert expr.parse("t", {"t": tr}, where="x") is tr
    assert expr.parse("t", {}, where="x") == sp.Symbol("t")
    assert expr.parse("pi + e", {}, where="x") == sp.pi + sp.E
    e_sym = sp.Symbol("e")
    assert expr.parse("2*e", {"e": e_sym}, where="x") == 2 * e_sym      # the namespace wins
    assert expr.parse(2.5, {}, where="x") == sp.Float(2.5) and expr.parse(3, {}, where="x") == 3
    for bad in (True, None, ["t"], b"t"):
        with pytest.raises(ModelError, match="expected an expression"):
            expr.parse(bad, {}, where="x")


def test_numbers_like_parse_expr():
    assert expr.parse("1/2", {}, where="x") == sp.Rational(1, 2)
    assert isinstance(expr.parse("3", {}, where="x"), sp.Integer)
    f = expr.parse("0.1000000000000000055511151231257827", {}, where="x")
    assert isinstance(f, sp.Float) and f._prec > 53
    assert expr.parse("1_000.5", {}, where="x") == sp.Float("1000.5")
    assert expr.parse("1e-4*t", {}, where="x") == sp.Float("1e-4") * T


def test_messages_name_file_where_and_column():
    with pytest.raises(ModelError) as info:
        expr.parse("2 + sinh(t)", NS, where="[scenarios.run] set 'drv.tau'", file="m.toml")
    msg = str(info.value)
    assert msg.startswith("m.toml: [scenarios.run] set 'drv.tau': expression '2 + sinh(t)': unknown function 'sinh'")
    assert "allowed: " + ", ".join(expr.FUNCTIONS) in msg and "column 5" in msg
    with pytest.raises(ModelError, match="cannot parse expression '10\\*sin\\(30\\*t': syntax error"):
        expr.parse("10*sin(30*t", NS, where="x")
    with pytest.raises(ModelError, match="unknown name 'omega'"):
        expr.parse("10*omega", NS, where="x")


def test_functions_are_documented():
    assert set(expr.FUNCTIONS) == {"sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "atan", "abs", "sign",
                                   "min", "max", "clip", "ramp", "step"}
    for name, doc in expr.FUNCTIONS.items():
        assert doc.startswith(name + "(") and "\n" not in doc
    text = expr.describe()
    assert all(f"`{doc.split(':')[0]}`" in text for doc in expr.FUNCTIONS.values())


# =========================================================================== the former parser
def _former_parse(text: str, allowed: dict):
    """hpsnet.assembly.mechanics._parse_expression as it was (sympy parse_expr, which eval()s): run only on
    the repository's own model expressions."""
    from sympy.parsing.sympy_parser import parse_expr, standard_transformations

    local = dict(allowed)
    for fn in ("sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "Abs", "Min", "Max", "Piecewise", "pi", "Heaviside"):
        local[fn] = getattr(sp, fn)
    local["abs"], local["min"], local["max"] = sp.Abs, sp.Min, sp.Max
    t = allowed["t"]
    local["ramp"] = lambda t0, t1, y0=0, y1=1: sp.Piecewise((y0, t < t0), (y0 + (y1 - y0) * (t - t0) / (t1 - t0), t < t1),
                                                            (y1, True))
    local["step"] = lambda t0, y0=0, y1=1: sp.Piecewise((y0, t < t0), (y1, True))
    return parse_expr(text, local_dict=local, transformations=standard_transformations, evaluate=True)


def _former_signal(text: str, names: set):
    """hpsnet.analysis.timedomain.parse_signal as it was: dotted names replaced by placeholders first."""
    dotted = re.compile(r"(?<![\w.])([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)+)")
    holders = {}
    t2 = dotted.sub(lambda m: holders.setdefault(m.group(1), f"__n{len(holders)}"), text)
    allowed = {"t": T, **{h: sp.Symbol(h) for h in holders.values()}, **{n: sp.Symbol(n) for n in names if "." not in n}}
    e = _former_parse(t2, allowed)
    return e.xreplace({sp.Symbol(h): sp.Symbol(n) for n, h in holders.items()})


def _model_expressions() -> list[str]:
    from hpsnet.model.library import resolve

    found = set()

    def expression_fields(table):
        if not isinstance(table, dict) or "type" not in table:
            return
        try:
            params = resolve(table["type"]).parameters
        except Exception:
            return
        for k, v in table.items():
            if k in params and params[k].expression:
                found.add(str(v))
        for k, p in params.items():
            if p.expression and p.default is not None:
                found.add(str(p.default))

    for path in sorted((ROOT / "models").glob("*.toml")):
        raw = tomllib.loads(path.read_text())
        for comp in raw.get("components", {}).values():
            expression_fields(comp)
        found.update(map(str, raw.get("analysis", {}).get("signals", {}).values()))
        for sc in raw.get("scenarios", {}).values():
            found.update(map(str, sc.get("signals", {}).values()))
            for comp in sc.get("replace", {}).values():
                expression_fields(comp)
            for k, v in sc.get("set", {}).items():        # "component.param": an expression parameter?
                cname, _, pname = str(k).partition(".")
                ctype = raw.get("components", {}).get(cname, {}).get("type")
                if isinstance(v, str) and ctype and pname in resolve(ctype).parameters \
                        and resolve(ctype).parameters[pname].expression:
                    found.add(v)
    return sorted(found)


MODEL_EXPRESSIONS = _model_expressions()
# expressions of the test suite's own models, and the README's --frequency example
EXTRA_EXPRESSIONS = ["10*sin(3*t)", "10*sin(40*t)", "1.5*sin(30*t)", "1/(0.3 - t)**3", "ramp(0, 0.2, 0, 3)",
                     "ramp(0, 0.05, 0, 2)", "spring.k*mass + spring.d*mass.v", "pump.vanes*pump.speed_rpm/60", "10",
                     "ramp(0, 1)", "step(0.5)", "ramp(0, 1, y1=2)", "step(0.5, y0=2)", "2*pi*t", "-t + 3",
                     "exp(-t/0.1)*sqrt(2)", "1e-4*t**2", "0.0"]


def test_the_models_have_expressions():
    for needed in ("ramp(0, 0.1, 0, 3)", "ramp(0, 0.8, 2, 4)", "A_p*(cylinder.A - cylinder.B)",
                   "valve.spool - valve.sleeve", "cylinder.A"):
        assert needed in MODEL_EXPRESSIONS, MODEL_EXPRESSIONS


@pytest.mark.parametrize("text", MODEL_EXPRESSIONS + EXTRA_EXPRESSIONS)
def test_same_result_as_the_former_parser(text):
    names = expr.free_names(text) - {"t", "pi", "e"}
    new = expr.parse(text, {n: sp.Symbol(n) for n in names}, where="x")
    old = _former_signal(text, names)
    assert new == old, (new, old)
    assert sp.srepr(new) == sp.srepr(old)


# =========================================================================== fuzzing
_MARKER_DIR = Path(tempfile.mkdtemp(prefix="hpsnet-expr-fuzz-"))
_MARKER = _MARKER_DIR / "pwned"
_ATOMS = ["t", "1", "0", "2.5", "1e-3", "1e308", "K", "cylinder.A", "rack.v", "pi", "e", "inf", "nan", "True", "None",
          "''", "b''", "...", "__import__", "__class__", "foo", "cylinder", "x", "1j", "-1", "9", "1000"]
_FUNCS = list(expr.FUNCTIONS) + ["sinh", "eval", "open", "getattr", "Abs", "Symbol", "__import__", "lambda"]
_TOKENS = _ATOMS + _FUNCS + ["(", ")", ",", "+", "-", "*", "/", "**", "^", "%", "//", "@", "<", "==", " and ", " or ",
                             " not ", ".", "[", "]", "{", "}", ":", "=", " if ", " else ", " for ", " in ", "'", '"',
                             "f'{", "}'", "*", "**", "__", "\\", "#", ";", "\n", " ", "\x00", "é",
                             f"__import__('pathlib').Path('{_MARKER}').touch()", f"open('{_MARKER}', 'w')",
                             "().__class__.__bases__[0].__subclasses__()", "y0=", "y1=", "x="]


@st.composite
def _trees(draw, depth=0):
    """Strings from a small grammar: mostly valid expressions, with hostile constructs mixed in."""
    if depth > 4 or draw(st.integers(0, 3)) == 0:
        return draw(st.sampled_from(_ATOMS))
    kind = draw(st.integers(0, 9))
    sub = lambda: draw(_trees(depth + 1))  # noqa: E731
    if kind <= 3:
        return f"({sub()} {draw(st.sampled_from(['+', '-', '*', '/', '**', '^', '%', '<', '@']))} {sub()})"
    if kind <= 6:
        fn = draw(st.sampled_from(_FUNCS))
        args = [sub() for _ in range(draw(st.integers(0, 4)))]
        if draw(st.booleans()):
            args.append(f"{draw(st.sampled_from(['y0', 'y1', 'x', '__class__']))}={sub()}")
        return f"{fn}({', '.join(args)})"
    if kind == 7:
        return f"{draw(st.sampled_from(['-', '+', 'not ', '~']))}{sub()}"
    if kind == 8:
        return f"{sub()}.{draw(st.sampled_from(['A', 'v', '__class__', 'real', 'patch']))}"
    return draw(st.sampled_from([f"[{sub()}]", f"{sub()}[0]", f"lambda: {sub()}", f"({sub()} if {sub()} else 1)",
                                 f"[x for x in {sub()}]", f"f'{{{sub()}}}'", f"(y := {sub()})"]))


def _check(text):
    with deadline(60):
        try:
            e = expr.parse(text, NS, where="fuzz")
        except ModelError:
            e = None
        if e is not None:
            assert isinstance(e, sp.Expr)
            assert e.free_symbols <= set(NS.values()) | {T}
            assert expr.free_names(text) <= set(NS) | {"t", "pi", "e"}
    assert not _MARKER.exists()


_FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@_FUZZ
@given(st.text(alphabet=st.sampled_from(list("tKe1029.+-*/()[]{},:=<>'\"_ abcdfijlmnoprsuvxyz@%^~!#;\\\n\x00é")),
               max_size=50))
def test_fuzz_random_text(text):
    _check(text)


@_FUZZ
@given(st.lists(st.sampled_from(_TOKENS), max_size=20).map("".join))
def test_fuzz_token_soup(text):
    _check(text)


@_FUZZ
@given(_trees())
def test_fuzz_random_trees(text):
    _check(text)


def test_fuzz_left_no_marker():
    assert not _MARKER.exists()


# =========================================================================== quantities (pint)
_PINT_CODE = [
    "__import__('os').system('touch MARKER') m",
    "__import__('pathlib').Path('MARKER').touch() or 1 m",
    "1 m * ().__class__",
    "(lambda: open('MARKER', 'w'))() m",
    "open('MARKER', 'w') m",
    "eval('1') m",
    "1 m; import os",
    "1 m if 1 else 2",
    "[1][0] m",
    "f'{1}' m",
]


def test_pint_evaluator_has_no_eval():
    """pint (>= 0.10) reads quantities with its own tokenizer and evaluator, never eval()."""
    import inspect

    import pint.pint_eval
    import pint.util
    from pint.facets.plain import registry as plain_registry

    for mod in (pint.pint_eval, pint.util, plain_registry):
        src = inspect.getsource(mod)
        assert not re.search(r"(?<![\w.])(eval|exec|compile)\s*\(", src), mod.__name__


@pytest.mark.parametrize("text", _PINT_CODE)
def test_to_si_runs_no_code(text, tmp_path):
    """Unguarded pint: no code runs; it rejects these or (brackets, quotes: its tokenizer drops them)
    returns a number -- which the guard refuses."""
    from hpsnet.core.units import to_si

    marker = tmp_path / "pwned"
    text = text.replace("MARKER", str(marker))
    with deadline(30):
        try:
            value = to_si(text, "m", what="x")
        except ModelError:
            value = None
    assert value is None or isinstance(value, float)
    assert not marker.exists()
    if value is not None:
        with pytest.raises(ModelError, match="as a quantity"):
            expr.check_quantity_text(text, what="x")


def _model_quantities() -> list[str]:
    out = set()

    def walk(v):
        if isinstance(v, dict):
            for x in v.values():
                walk(x)
        elif isinstance(v, list):
            for x in v:
                walk(x)
        elif isinstance(v, str) and re.match(r"\s*[-+]?(\d|\.\d)", v):
            out.add(v)

    for path in (ROOT / "models").glob("*.toml"):
        walk(tomllib.loads(path.read_text()))
    return sorted(out)


@pytest.mark.parametrize("text", _model_quantities() + ["0.03 kg*m^2", "1.04e-4 m/deg", "1200 rpm", "1e5 N/m",
                                                         "1 s**-1", "2 m**(1/2)", "3 m²", "1 N·m", "2 m^-2",
                                                         "1.5e-6 m^3/(s*Pa^0.5)", "4 kg*m**2/s**2", "1 (kg*m)^2",
                                                         "5 %", "1,200 rpm"])
def test_quantity_guard_accepts_ordinary_quantities(text):
    expr.check_quantity_text(text, what="x")


@pytest.mark.parametrize("text,word", [
    ("9**9**9 m", "chained"),
    ("9**9**9**9 m", "chained"),
    ("1 m^9^9^9", "chained"),
    ("1 m**9**9**9", "chained"),
    ("(2**999)**999 m", "group"),
    ("((9*9)**99)**99 m", "group"),
    ("9²²²²²²²²² m", "too large"),
    ("2**10000000 m", "too large"),
    ("1 m**(2**1000)", "plain number"),
    ("1 m**1e10", "plain number"),
    ("1" * 10 ** 6 + " m", "too long"),
    ("1 " + " " * 10 ** 6 + "m", "too long"),
    ("(" * 10 ** 5 + "1 m" + ")" * 10 ** 5, "too long"),
    ("1 \x00 m", "control character"),
    ("[1][0] m", "character '\\['"),
    ("f'{1}' m", "character"),
    ("1 m; import os", "character ';'"),
])
def test_quantity_guard_rejects(text, word):
    t0 = time.perf_counter()
    with pytest.raises(ModelError, match=word):
        expr.check_quantity_text(text, what="component 'p': parameter 'speed'")
    assert time.perf_counter() - t0 < 1.0


_TO_SI_PROBE = r"""
import json, sys
from hpsnet.core.units import to_si
from hpsnet.core.errors import ModelError
out = []
for text in json.loads(sys.stdin.read()):
    try:
        out.append(["value", repr(to_si(text, "m", what="x"))])
    except ModelError as exc:
        out.append(["ModelError", str(exc)[:100]])
    except Exception as exc:
        out.append([type(exc).__name__, str(exc)[:100]])
print(json.dumps(out))
"""


def test_to_si_is_bounded_and_finite():
    """Through hpsnet.core.units.to_si: pint alone hangs on these ('9**9**9 m' is an exact integer power,
    a 10**6-digit number meets a quadratic regular expression) or returns inf/nan or raises
    OverflowError.  units.to_si calls expr.check_quantity_text first and rejects non-finite results:
    every text is a ModelError, in a subprocess with a timeout (a hang fails the test, never waits)."""
    texts = ["10**400 m", "1e400 m", "inf m", "nan m", "-inf m",
             "9**9**9 m", "1" * 10 ** 6 + " m", "(2**999)**999 m"]
    env = dict(os.environ)
    try:
        proc = subprocess.run([sys.executable, "-c", _TO_SI_PROBE], input=json.dumps(texts), capture_output=True,
                              text=True, timeout=20, env=env, cwd=str(ROOT))
        results = json.loads(proc.stdout) if proc.returncode == 0 else proc.stderr[-2000:]
    except subprocess.TimeoutExpired:
        results = "timed out after 20 s (to_si is not bounded)"
    assert isinstance(results, list) and len(results) == len(texts), results
    assert all(r[0] == "ModelError" for r in results), results


@st.composite
def _valid(draw, depth=0):
    """Expressions inside the grammar (with names of NS, all functions, keywords)."""
    if depth > 3 or draw(st.integers(0, 2)) == 0:
        return draw(st.sampled_from(["t", "K", "cylinder.A", "rack.v", "pi", "e", "0.5", "2", "1e-3", "-1", "3.25"]))
    sub = lambda: draw(_valid(depth + 1))  # noqa: E731
    kind = draw(st.integers(0, 3))
    if kind == 0:
        return f"({sub()} {draw(st.sampled_from(['+', '-', '*', '/', '**']))} {sub()})"
    if kind == 1:
        return f"-{sub()}"
    fn = draw(st.sampled_from(list(expr.FUNCTIONS)))
    n = {"min": draw(st.integers(2, 4)), "max": draw(st.integers(2, 4)), "clip": 3,
         "ramp": draw(st.integers(2, 4)), "step": draw(st.integers(1, 3))}.get(fn, 1)
    return f"{fn}({', '.join(sub() for _ in range(n))})"


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_valid())
def test_fuzz_valid_expressions_differentiate_and_print(text):
    """Inside the grammar: a sympy expression (or a ModelError for a numeric problem: 0**-1,
    log(-1), ramp(2, 1), a pole), whose derivatives print to numpy and math code without re/im."""
    from hpsnet.assembly.codegen import generate, generate_kernel

    with deadline(60):
        try:
            e = expr.parse(text, NS, where="fuzz")
        except ModelError as exc:
            assert any(w in str(exc) for w in ("division by zero", "complex", "needs", "not finite", "log", "sqrt",
                                               "overflow", "too large", "pieces", "non-smooth", "nodes",
                                               "not a finite real")), str(exc)
            return
        syms = sorted(e.free_symbols - {T}, key=str)
        assert not e.has(sp.zoo, sp.nan, sp.oo, -sp.oo, sp.I)
        out = sp.Matrix([[e] + [sp.diff(e, s) for s in [T] + syms]])
        if out.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
            return   # a derivative singular at a point (d/dt log(t*sign(t))): codegen's printers refuse zoo
        vec = generate("f", syms, [out], extra_args=(T,), vectorised="t")
        for src in (vec, generate("f", syms, [out], extra_args=(T,), scalar=True),
                    generate_kernel("k", syms, [T], [list(out)])):
            assert not _BAD_CODE.search(src), src
        from hpsnet.assembly.codegen import compile_source

        scalar = compile_source(generate("f", syms, [out], extra_args=(T,), scalar=True), "f")
        for x in POINTS:                           # nan/inf/domain errors are the expression's business
            try:
                scalar([0.7] * len(syms), float(x))
            except (ZeroDivisionError, OverflowError):
                pass
            except ValueError as exc:
                assert "math domain error" in str(exc), exc
            except TypeError as exc:               # a negative float to a fractional power is complex in Python
                assert "complex" in str(exc), exc
        if not syms:   # with parameters see test_vectorised_code_with_parameter_only_conditions
            with np.errstate(all="ignore"):
                compile_source(vec, "f")([], POINTS)


def test_vectorised_code_with_parameter_only_conditions():
    """A nested min/max/abs/clip/step with parameters folds into conditions mixing t-dependent and
    parameter-only comparisons: the vectorised numpy code prints And/Or pairwise, so an array
    condition and a scalar one combine (sympy's logical_and.reduce stacked them and failed)."""
    from hpsnet.assembly.codegen import compile_source, generate

    K, A = NS["K"], NS["cylinder.A"]
    e = expr.parse("max(min(t, K), cylinder.A)", NS, where="x")
    out = sp.Matrix([[e, sp.diff(e, T), sp.diff(e, K), sp.diff(e, A)]])
    scalar = compile_source(generate("f", [K, A], [out], extra_args=(T,), scalar=True), "f")
    ref = np.maximum(np.minimum(POINTS, 0.5), 0.2)
    assert [scalar([0.5, 0.2], float(x))[0][0, 0] for x in POINTS] == pytest.approx(ref)
    f = compile_source(generate("f", [K, A], [out], extra_args=(T,), vectorised="t"), "f")
    res, = f([0.5, 0.2], POINTS)
    np.testing.assert_allclose(res[:, 0, 0], ref)
