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
    from sympy.printing.numpy import NumPyPrinter

    if scalar:
        from sympy.printing.pycode import PythonCodePrinter

        printer = PythonCodePrinter({"fully_qualified_modules": True, "allow_unknown_functions": False})
    else:
        printer = NumPyPrinter({"fully_qualified_modules": True, "allow_unknown_functions": False})
    argnames = {}
    for i, s in enumerate(params):
        argnames[s] = sp.Symbol(f"_p{i}")
    for j, s in enumerate(extra_args):
        argnames[s] = sp.Symbol(f"_a{j}")

    # flatten outputs into (output index, layer, i, j, expr) of non-zeros
    shapes, entries = [], []
    for oi, out in enumerate(outputs):
        layers = out if isinstance(out, (list, tuple)) else [out]
        stacked = isinstance(out, (list, tuple))
        shape = (len(layers),) + tuple(layers[0].shape) if stacked else tuple(layers[0].shape)
        shapes.append((shape, stacked))
        for li, mat in enumerate(layers):
            for i in range(mat.shape[0]):
                for j in range(mat.shape[1]):
                    e = mat[i, j]
                    if e != 0:
                        entries.append((oi, li, i, j, sp.sympify(e).xreplace(argnames)))
    # plain CSE: the "basic" optimisations cost minutes on the hydraulic networks for little gain
    repl, reduced = sp.cse([e[4] for e in entries], symbols=sp.numbered_symbols("_x"))
    dtype = "numpy.complex128" if complex_out else "numpy.float64"
    lines = [f"def {name}(p{''.join(', _a%d' % j for j in range(len(extra_args)))}):"]
    if params:
        lines.append("    " + ", ".join(f"_p{i}" for i in range(len(params))) + ", = p")
    lead = ""
    if vectorised is not None:
        vi = [s.name for s in extra_args].index(vectorised)
        lines.append(f"    _a{vi} = numpy.asarray(_a{vi})")
        lines.append(f"    _n = _a{vi}.shape[0]")
        lead = "_n, "
    for sym, e in repl:
        lines.append(f"    {sym} = {printer.doprint(e)}")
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


def compile_source(source: str, name: str):
    """Turn generated source into a function (no sympy needed)."""
    import math

    import numpy  # noqa: F401  (the generated code refers to numpy.*)

    namespace = {"numpy": np, "math": math}
    code = compile(source, f"<hpsnet-generated {name}>", "exec")
    exec(code, namespace)
    return namespace[name]
