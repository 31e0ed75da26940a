"""Code generation: sympy expressions -> Python source of fast numeric functions.

Why not plain ``sympy.lambdify``: we need the *source text* to cache it (so a
second run neither re-derives nor imports sympy) and we want one common-
subexpression-eliminated body for many outputs at once (all of M, C, K and
their parameter derivatives).  The expressions themselves are printed by
sympy's own printers; only the function skeleton is written here.

A generated function takes the parameter vector ``p`` (and optionally extra
arguments such as ``s`` or ``t``) and returns a tuple of numpy arrays, one per
requested output, with the shapes of the sympy matrices given.
"""
from __future__ import annotations

import numpy as np

from .symbolic import nonzeros


def generate(name: str, params: list, outputs: list, *, extra_args: tuple = (), complex_out: bool = False,
             vectorised: str | None = None, scalar: bool = False) -> str:
    """Source of ``def name(p, *extra_args)`` returning the matrices ``outputs``.

    ``params``: sympy symbols bound, in order, to ``p[0], p[1], ...``.
    ``extra_args``: sympy symbols passed as further positional arguments.
    ``outputs``: sympy matrices (or lists of matrices, stacked on a leading axis).
    ``vectorised``: name of an extra argument that may be a 1-D array; outputs
    then get a leading axis of that length.
    """
    import sympy as sp

    printer = _scalar_printer() if scalar else _numpy_printer()
    shapes, entries = _nonzero_entries(outputs, _arg_symbols(params, extra_args))
    # plain CSE: the "basic" optimisations cost minutes on the hydraulic networks for little gain
    repl, reduced = sp.cse([e[4] for e in entries], symbols=sp.numbered_symbols("_x"))
    lines, lead = _function_head(name, len(params), extra_args, vectorised)
    lines += [f"    {sym} = {printer.doprint(e)}" for sym, e in repl]
    dtype = "numpy.complex128" if complex_out else "numpy.float64"
    for oi, (shape, stacked) in enumerate(shapes):
        lines.append(f"    _o{oi} = numpy.zeros(({lead}{', '.join(str(d) for d in shape)},), dtype={dtype})")
    for (oi, li, i, j, _), e in zip(entries, reduced):
        stacked = shapes[oi][1]
        idx = (f"{li}, " if stacked else "") + f"{i}, {j}"
        if vectorised is not None:
            idx = "..., " + idx
        lines.append(f"    _o{oi}[{idx}] = {printer.doprint(e)}")
    lines.append("    return (" + ", ".join(f"_o{oi}" for oi in range(len(outputs))) + ",)")
    return "\n".join(lines) + "\n"


def _arg_symbols(params: list, extra_args: tuple) -> dict:
    """{symbol: the generated code's name for it}: ``_p0, _p1, ...`` for ``params``, ``_a0, ...`` for ``extra_args``."""
    import sympy as sp

    argnames = {s: sp.Symbol(f"_p{i}") for i, s in enumerate(params)}
    argnames.update({s: sp.Symbol(f"_a{j}") for j, s in enumerate(extra_args)})
    return argnames


def _nonzero_entries(outputs: list, argnames: dict):
    """(shapes, entries) of :func:`generate`'s outputs: per output ``(shape, stacked)``, and every non-zero
    entry as ``(output index, layer, i, j, expr in the argument names)``, row-major per layer.

    Read from the matrices' sparse structure (:func:`nonzeros`): the cost is the number of non-zeros,
    never rows × columns (the parameter derivatives of an n-DOF chain are n² × parameters entries,
    almost all zero)."""
    import sympy as sp

    shapes, entries = [], []
    for oi, out in enumerate(outputs):
        layers = out if isinstance(out, (list, tuple)) else [out]
        stacked = isinstance(out, (list, tuple))
        shape = (len(layers),) + tuple(layers[0].shape) if stacked else tuple(layers[0].shape)
        shapes.append((shape, stacked))
        for li, mat in enumerate(layers):
            for (i, j), e in nonzeros(mat):
                entries.append((oi, li, i, j, sp.sympify(e).xreplace(argnames)))
    return shapes, entries


def _function_head(name: str, n_params: int, extra_args: tuple, vectorised: str | None):
    """(the first lines of a generated function -- signature, parameter unpacking, the vectorised
    argument's length --, the leading shape of its outputs: ``"_n, "`` when vectorised, else "")."""
    lines = [f"def {name}(p{''.join(', _a%d' % j for j in range(len(extra_args)))}):"]
    if n_params:
        lines.append("    " + ", ".join(f"_p{i}" for i in range(n_params)) + ", = p")
    if vectorised is None:
        return lines, ""
    vi = [s.name for s in extra_args].index(vectorised)
    lines.append(f"    _a{vi} = numpy.asarray(_a{vi})")
    lines.append(f"    _n = _a{vi}.shape[0]")
    return lines, "_n, "


def _scalar_printer():
    """sympy's plain-Python printer (``math.*``): scalar code for plain floats."""
    from sympy.printing.pycode import PythonCodePrinter

    return PythonCodePrinter({"fully_qualified_modules": True, "allow_unknown_functions": False})


_TABLE_REF = None


def table_keys(source: str) -> list[str]:
    """The keys of the lookup tables (:mod:`hpsnet.core.tables`) a generated source calls."""
    import re

    global _TABLE_REF
    if _TABLE_REF is None:
        _TABLE_REF = re.compile(r"_tables\[('[^'\\]*')\]")
    if "_tables[" not in source:
        return []
    import ast

    return list(dict.fromkeys(ast.literal_eval(m) for m in _TABLE_REF.findall(source)))


def _numpy_printer():
    """sympy's NumPyPrinter with ``And``/``Or`` printed pairwise: sympy prints them as
    ``numpy.logical_and.reduce((a, b, ...))``, which stacks its arguments, and an array condition
    (on t or a state) cannot be stacked with a scalar one (on parameters only)."""
    from sympy.printing.numpy import NumPyPrinter

    class Printer(NumPyPrinter):
        def _pairwise(self, fn, args):
            out = self._print(args[0])
            for a in args[1:]:
                out = f"{fn}({out}, {self._print(a)})"
            return out

        def _print_And(self, expr):
            return self._pairwise("numpy.logical_and", expr.args)

        def _print_Or(self, expr):
            return self._pairwise("numpy.logical_or", expr.args)

    return Printer({"fully_qualified_modules": True, "allow_unknown_functions": False})


def compile_source(source: str, name: str, tables=None):
    """Turn generated source into a function (no sympy needed).

    ``tables``: the lookup tables the source calls (``{key: Table}``, e.g. a model's
    ``Model.tables`` values or a compiled form's own), resolved by their key; a key not given is
    looked up among the tables loaded in this process (:func:`hpsnet.core.tables.registered`).
    """
    import functools
    import math

    import numpy  # noqa: F401  (the generated code refers to numpy.*)

    namespace = {"numpy": np, "math": math, "functools": functools}   # sympy prints Min/Max via functools.reduce
    keys = table_keys(source)
    if keys:
        namespace["_tables"] = resolve_tables(keys, tables, name)
    exec(_code_object(source, f"<hpsnet-generated {name}>"), namespace)
    return namespace[name]


def _code_object(source: str, filename: str):
    """``compile(source, filename, "exec")``, through the cache: the code object is kept as marshal
    bytes keyed on the source, the name and this Python's bytecode version (like a ``.pyc``), so
    a warm run does not recompile the generated kernels (~10 ms of a warm ``simulate``)."""
    import hashlib
    import importlib.util
    import marshal

    from hpsnet.core import cache

    if not cache.enabled():
        return compile(source, filename, "exec")
    h = hashlib.sha256(f"{filename}\0{source}".encode()).hexdigest()[:32]
    f = cache.cache_dir() / "bytecode" / f"{h}-{importlib.util.MAGIC_NUMBER.hex()}.bin"
    try:
        return marshal.loads(f.read_bytes())
    except (OSError, ValueError, EOFError, TypeError):
        pass
    code = compile(source, filename, "exec")
    cache.put_bytes(f, marshal.dumps(code))
    return code


def resolve_tables(keys, tables=None, what: str = "generated code") -> dict:
    """``{key: Table}`` for ``keys``, from ``tables`` (a dict by key or by parameter, or an
    iterable of tables) or else the tables loaded in this process."""
    from hpsnet.core.errors import ModelError
    from hpsnet.core.tables import registered

    given = {}
    if tables:
        vals = tables.values() if isinstance(tables, dict) else tables
        for t in vals:
            given[t.key] = t
    out = {}
    for k in keys:
        t = given.get(k) or registered(k)
        if t is None:
            raise ModelError(f"{what}: the lookup table {k.split('#')[0]!r} ({k}) is not loaded; load its model first")
        out[k] = t
    return out


# =========================================================================== kernels
def _hoist_constants(e, pset, table, sp):
    """``e`` with its maximal parameter-only sub-expressions replaced by symbols from ``table``.

    An ``Add``/``Mul`` with some parameter-only terms/factors has them grouped into one
    constant (``k·x`` instead of ``p1·p2·x``), so the per-call work is only what depends on
    the variables.
    """
    if not e.args:
        return e
    if not isinstance(e, sp.Expr):           # relations, Piecewise conditions: recurse only
        return e.func(*[_hoist_constants(a, pset, table, sp) for a in e.args])
    fs = e.free_symbols
    if fs <= pset:
        return table(e)
    if e.is_Add or e.is_Mul:
        const = [a for a in e.args if a.free_symbols <= pset]
        var = [_hoist_constants(a, pset, table, sp) for a in e.args if not a.free_symbols <= pset]
        if const:
            c = e.func(*const)
            if c.args:
                c = table(c)
            return e.func(c, *var)
        return e.func(*var)
    return e.func(*[_hoist_constants(a, pset, table, sp) for a in e.args])


def generate_kernel(name: str, const_syms: list, var_syms: list, outputs: list) -> str:
    """Source of a *factory* ``def name(p)`` returning a fast scalar kernel ``f(v)``.

    For many evaluations at fixed parameters (a time integration).  ``const_syms``
    are bound, in order, to ``p`` once: every parameter-only sub-expression
    (maximal sub-trees, and the parameter-only factors/terms of a product/sum) is
    evaluated in the factory and reaches the kernel as a closure constant.
    ``var_syms`` are bound, in order, to the kernel's sequence argument ``v``
    (a list of Python floats: plain-float arithmetic with :mod:`math`, no numpy
    scalar overhead).  ``outputs``: a list of flat lists of expressions; the
    kernel returns a tuple with one 1-D float64 numpy array per output.  One
    common-subexpression-eliminated body serves all outputs (plain CSE, as in
    :func:`generate`).
    """
    import sympy as sp

    printer = _scalar_printer()
    flat, sizes, cexprs = _hoisted_outputs(const_syms, var_syms, outputs)
    repl, reduced = sp.cse(flat, symbols=sp.numbered_symbols("_x")) if flat else ([], [])
    # constants: their own CSE (they run once)
    crepl, creduced = sp.cse(cexprs, symbols=sp.numbered_symbols("_c")) if cexprs else ([], [])
    lines = [f"def {name}(p):"]
    if const_syms:
        lines.append("    " + ", ".join(f"_p{i}" for i in range(len(const_syms))) + ", = p")
    lines += [f"    {sym} = {printer.doprint(e)}" for sym, e in crepl]
    lines += [f"    _k{i} = float({printer.doprint(e)})" for i, e in enumerate(creduced)]
    lines.append("    _array = numpy.array")
    lines.append("    def kernel(v):")
    if var_syms:
        lines.append("        " + ", ".join(f"_v{j}" for j in range(len(var_syms))) + ", = v")
    lines += [f"        {sym} = {printer.doprint(e)}" for sym, e in repl]
    lines.append("        return (" + ", ".join(_kernel_returns(printer, reduced, sizes)) + ",)")
    lines.append("    return kernel")
    return "\n".join(lines) + "\n"


def _hoisted_outputs(const_syms: list, var_syms: list, outputs: list):
    """(flat expressions in ``_p``/``_v`` names with their parameter-only parts hoisted to ``_k`` symbols,
    the size of each output, the hoisted constants' expressions, in ``_k`` order)."""
    import sympy as sp

    pnames = {s: sp.Symbol(f"_p{i}") for i, s in enumerate(const_syms)}
    vnames = {s: sp.Symbol(f"_v{j}") for j, s in enumerate(var_syms)}
    pset = set(pnames.values())
    consts: dict = {}
    cexprs: list = []

    def table(e):
        k = consts.get(e)
        if k is None:
            k = consts[e] = sp.Symbol(f"_k{len(cexprs)}")
            cexprs.append(e)
        return k

    flat, sizes = [], []
    for out in outputs:
        sizes.append(len(out))
        for e in out:
            e = sp.sympify(e).xreplace(pnames).xreplace(vnames)
            flat.append(_hoist_constants(e, pset, table, sp) if e.free_symbols else e)
    return flat, sizes, cexprs


def _kernel_returns(printer, reduced: list, sizes: list) -> list[str]:
    """The kernel's returned arrays: one ``_array([...], dtype=float)`` per output (numbers as float literals)."""
    outs, pos = [], 0
    for n in sizes:
        items = ", ".join(printer.doprint(e) if not e.is_Number else repr(float(e)) for e in reduced[pos:pos + n])
        outs.append(f"_array([{items}], dtype=float)" if n else "numpy.zeros(0)")
        pos += n
    return outs


class GeneratedFunctions:
    """Mixin for the compiled (cached) forms: ``sources`` holds generated code by name and
    ``_fn(name)`` compiles it once per process; the compiled functions are not pickled.  The
    lookup tables the sources call (:mod:`hpsnet.core.tables`) are pickled with the form and given to
    :func:`compile_source`."""

    def __getstate__(self):
        d = dict(self.__dict__)
        d["_fns"] = {}
        # the lookup tables the sources call travel with them (a cached form compiles without its model)
        keys = [k for src in (self.sources or {}).values() for k in table_keys(src)]
        if keys:
            d["_tables"] = resolve_tables(list(dict.fromkeys(keys)), d.get("_tables"), type(self).__name__)
        return d

    def __setstate__(self, d):
        self.__dict__.update(d)        # unpickling the tables registers them

    def _fn(self, name):
        f = self._fns.get(name)
        if f is None:
            f = self._fns[name] = compile_source(self.sources[name], name, self.__dict__.get("_tables"))
        return f

