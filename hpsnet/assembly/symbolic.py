"""Symbolic helpers shared by the assemblies: sparse Jacobians, parameter derivatives, non-zero entries.

sympy keeps its matrices sparse inside (a dictionary of keys per row); reading one entry by entry
costs rows × columns calls, which made code generation O(N³) in the size of a model.  Everything
here iterates over non-zeros only (:func:`nonzeros`, :func:`rows`).
"""
from __future__ import annotations


def nonzeros(mat) -> list:
    """``[((i, j), entry)]`` of the non-zero entries of a sympy matrix, row-major (its dictionary of keys)."""
    dok = mat.todok()
    return [(k, dok[k]) for k in sorted(dok) if dok[k] != 0]


def rows(mat) -> dict:
    """``{i: {j: entry}}`` of the non-zero entries of a sympy matrix, by row (columns in order)."""
    out: dict = {}
    for (i, j), e in nonzeros(mat):
        out.setdefault(i, {})[j] = e
    return out


def columns(mat) -> dict:
    """``{j: {i: entry}}`` of the non-zero entries of a sympy matrix, by column (rows in order)."""
    out: dict = {}
    for (i, j), e in nonzeros(mat):
        out.setdefault(j, {})[i] = e
    return out


def derivative(e, s):
    """∂e/∂s for a symbol s: exactly sympy's ``diff(e, s)`` -- the same expression, built the same way --
    for sums and products, recursively: a sum's is the ``Add`` of its terms' derivatives, a product with
    one factor in s is (Leibniz, as sympy's ``Mul._eval_derivative_n_times``) the ``Mul`` of its factors
    with that one differentiated; anything else (powers and functions of s, products with several factors
    in s) is sympy's.  Written because sympy's ``Derivative`` machinery costs ~0.3-1 ms a call (argument
    checks, assumptions) whatever the term, which was most of the assembly of a large model; checked
    equal to ``sympy.diff`` entry by entry (tests/test_scaling.py)."""
    import sympy as sp

    return _derivative(e, s, sp)


def _derivative(e, s, sp):
    if e == s:
        return sp.S.One
    if s not in e.free_symbols:
        return sp.S.Zero
    if e.is_Add:
        return sp.Add(*[_derivative(a, s, sp) for a in e.args])
    if e.is_Mul:
        hit = [i for i, f in enumerate(e.args) if s in f.free_symbols]
        if len(hit) == 1:
            k = hit[0]
            return sp.Mul(*[_derivative(f, s, sp) if i == k else f for i, f in enumerate(e.args)])
    return sp.diff(e, s)


def project(T, vec) -> list:
    """Tᵀ·vec as a list, built as sympy's sparse product builds it -- entry a is the ``Add`` of the products
    T[k, a]·vec[k] over the non-zeros of column a of T -- without converting to and from its matrix domain
    (one product of a 160-DOF chain's node balances took ~2 s that way)."""
    import sympy as sp

    by_col = columns(T)
    out = []
    for a in range(T.shape[1]):
        terms = [c * vec[k] for k, c in by_col.get(a, {}).items() if vec[k] != 0]
        out.append(sp.Add(*terms) if terms else sp.S.Zero)
    return out


def derivative_matrix(mat, s):
    """∂mat/∂s entry by entry (``Matrix.diff(s)``), over the non-zero entries that contain s."""
    import sympy as sp

    out = sp.zeros(*mat.shape)
    for (i, j), e in nonzeros(mat):
        if s in e.free_symbols:
            out[i, j] = derivative(e, s)
    return out


def jacobian(vec, syms):
    """Sparse Jacobian: differentiate each entry only by the symbols it contains."""
    import sympy as sp

    index = {s: j for j, s in enumerate(syms)}
    J = sp.zeros(len(vec), len(syms))
    for i, e in enumerate(vec):
        for s in e.free_symbols:
            j = index.get(s)
            if j is not None:
                J[i, j] = derivative(e, s)
    return J


def param_derivatives(mat, params):
    """[∂mat/∂p for p in params], differentiating only non-zero entries by their own symbols
    (sympy matrices, sparse inside: P zero matrices cost nothing until written)."""
    import sympy as sp

    out = [sp.zeros(*mat.shape) for _ in params]
    index = {p: j for j, p in enumerate(params)}
    for (i, k), e in mat.todok().items():
        for s in e.free_symbols:
            j = index.get(s)
            if j is not None:
                out[j][i, k] = derivative(e, s)
    return out
