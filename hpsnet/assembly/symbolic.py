"""Symbolic helpers shared by the assemblies: sparse Jacobians and parameter derivatives."""
from __future__ import annotations


def jacobian(vec, syms):
    """Sparse Jacobian: differentiate each entry only by the symbols it contains."""
    import sympy as sp

    index = {s: j for j, s in enumerate(syms)}
    J = sp.zeros(len(vec), len(syms))
    for i, e in enumerate(vec):
        for s in e.free_symbols:
            j = index.get(s)
            if j is not None:
                J[i, j] = sp.diff(e, s)
    return J


def param_derivatives(mat, params):
    """[∂mat/∂p for p in params], differentiating only non-zero entries by their own symbols."""
    import sympy as sp

    out = [sp.zeros(*mat.shape) for _ in params]
    index = {p: j for j, p in enumerate(params)}
    for (i, k), e in mat.todok().items():
        for s in e.free_symbols:
            j = index.get(s)
            if j is not None:
                out[j][i, k] = sp.diff(e, s)
    return out
