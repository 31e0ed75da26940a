"""Compiled form: the generated right-hand side, Jacobian blocks and outputs, cached.

A mass matrix that depends on the DOF displacements (a configuration-dependent constraint) is
generated as a function of the state, with ∂(A·ẏ_d)/∂y (``td_Ay``) for the exact Jacobian; such a
system takes the general path (no fast kernels).
The right-hand side, the algebraic residual, their sparse Jacobian blocks
(scipy CSC, pattern from the symbols) and the output signals are generated
with common-subexpression elimination (:mod:`hpsnet.assembly.codegen`) and cached
(:mod:`hpsnet.core.cache`, keyed by the model text, the code version and the
scenario).  For an explicit ODE with diagonal A (no algebraic unknowns) the
kernels of the split ``f = L·y + r(t, y_S)`` are generated too
(:func:`_fast_kernels`): the constant part of the analytic Jacobian is the
matrix L, the state-dependent remainder r touches a few states only
(hps_typical: 11 rows, 12 states), so an evaluation is one dense matvec and
one small plain-float kernel (≈ 15 µs vs 68 µs for the former numpy-scalar
b(·) on this machine).  The exact Jacobian (constant entries once, ≈ 20 varying
ones per step) and ∂f/∂t are generated as well.

:func:`compiled` is the entry point: a model (file) under a scenario, with the
scenario's ``replace`` and ``set`` applied (:func:`scenario_model`), derived
(:mod:`hpsnet.analysis.timedomain.derive`) and compiled (:func:`compile_time`) -- or taken
from the cache.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hpsnet.core import cache
from hpsnet.assembly.codegen import GeneratedFunctions
from hpsnet.assembly.symbolic import nonzeros
from hpsnet.core.errors import ModelError
from hpsnet.core.names import suggest
from .derive import TimeSymbolic, derive, drop_delta
from .problem import Problem
from .scenario import Scenario, read_scenario, scenario_model  # noqa: F401  (scenario_model: re-exported)
from .validate import check_plot, output_expressions


def _sparse_entries(rows_exprs, syms):
    """[(i, j, ∂row_i/∂sym_j)] of the structurally non-zero entries."""
    from hpsnet.assembly.symbolic import derivative

    idx = {s: j for j, s in enumerate(syms)}
    out = []
    for i, e in enumerate(rows_exprs):
        for s in sorted(e.free_symbols & set(idx), key=lambda s: idx[s]):
            d = derivative(e, s)
            if d != 0:
                out.append((i, idx[s], d))
    return out


@dataclass
class CompiledTime(GeneratedFunctions):
    file: str
    model_name: str
    scenario: Scenario
    params: list[str]
    values: np.ndarray
    states: list[str]
    algebraic: list[str]
    n_mech: int
    dofs: list[str]
    state_kinds: list[str]
    columns: list[str]
    sources: dict
    patterns: dict                 # name -> (rows, cols, shape)
    a_diagonal: bool = False
    a_state: bool = False          # A depends on the DOF displacements (configuration-dependent constraint)
    _fns: dict = field(default_factory=dict, repr=False, compare=False)

    def param_vector(self, values: dict | None = None) -> np.ndarray:
        p = self.values.copy()
        for k, v in (values or {}).items():
            try:
                p[self.params.index(k)] = float(v)
            except ValueError:
                raise ModelError(f"unknown parameter {k!r}{suggest(k, self.params)}", file=self.file) from None
        return p

    def fast_order(self) -> np.ndarray:
        """The reverse Cuthill-McKee order of the fast path's Jacobian pattern (symmetrised, diagonal
        included), in which :class:`~hpsnet.analysis.timedomain.problem.FastODE` integrates.  It depends on the
        pattern only: computed once, at compilation, and cached with the compiled system, so a warm
        run does not import scipy.sparse."""
        perm = getattr(self, "_fast_order", None)
        if perm is None:
            import scipy.sparse as sps
            from scipy.sparse.csgraph import reverse_cuthill_mckee

            n = len(self.states)
            rows = np.concatenate([self.patterns["f_y_const"][0], self.patterns["f_y_var"][0]]).astype(np.int64)
            cols = np.concatenate([self.patterns["f_y_const"][1], self.patterns["f_y_var"][1]]).astype(np.int64)
            pat = sps.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n)).tocsr()
            pat = (pat + pat.T + sps.identity(n, format="csr")).tocsr()
            perm = self._fast_order = np.asarray(reverse_cuthill_mckee(pat, symmetric_mode=True), dtype=np.int64)
        return perm

    def dense(self, name, data) -> np.ndarray:
        """The dense matrix of generated non-zero values (pattern fixed at derivation), no scipy."""
        flat = self._fns.get(("dense", name))
        if flat is None:
            rows, cols, shape = self.patterns[name]
            flat = self._fns[("dense", name)] = (np.asarray(rows, np.int64) * shape[1] + np.asarray(cols, np.int64), shape)
        idx, shape = flat
        # bincount sums repeated entries, as the CSC constructor does
        return np.bincount(idx, weights=np.asarray(data, float).ravel(), minlength=shape[0] * shape[1]).reshape(shape)

    def _sparse(self, name, data):
        """CSC matrix from the generated non-zero values (pattern fixed at derivation)."""
        import scipy.sparse as sps

        csc = self._fns.get(("csc", name))
        if csc is None:
            rows, cols, shape = self.patterns[name]
            order = np.lexsort((rows, cols))
            indptr = np.searchsorted(cols[order], np.arange(shape[1] + 1))
            csc = self._fns[("csc", name)] = (order, rows[order].astype(np.int32), indptr.astype(np.int32), shape)
        order, indices, indptr, shape = csc
        return sps.csc_matrix((np.asarray(data).ravel()[order], indices, indptr), shape=shape)

    def problem(self, p=None) -> Problem:
        return Problem(self, self.values if p is None else np.asarray(p, float))


def compile_time(model, sc: Scenario, ts: TimeSymbolic | None = None) -> CompiledTime:
    """The compiled system of ``model`` under ``sc``: derived (unless ``ts`` is given), the mass
    matrix's pattern, the residuals' sources and their sparse Jacobian blocks, the fast path's
    kernels where it applies, and the output signals."""
    ts = derive(model, sc) if ts is None else ts
    patterns: dict = {}
    A_e, a_diag, a_state = _mass_pattern(ts, patterns)
    src, by = _residual_sources(ts, A_e, a_state, patterns)
    if a_diag and not len(ts.g):
        _fast_kernels(ts, A_e, by, src, patterns)
    names, exprs = output_expressions(ts, sc, model.file)
    # vectorised over samples: every argument row is an array of samples; t the vectorised extra argument
    src["td_out"] = _generate_outputs("td_out", list(ts.params) + list(ts.y) + list(ts.z), exprs, ts.t)
    ct = CompiledTime(
        file=model.file, model_name=model.name, scenario=sc, params=[p.name for p in ts.params],
        values=np.array([model.symbols[p.name] for p in ts.params], float), states=[s.name for s in ts.y],
        algebraic=[s.name for s in ts.z], n_mech=ts.n_mech, dofs=list(ts.dofs), state_kinds=list(ts.state_kinds),
        columns=list(names), sources=src, patterns=patterns, a_diagonal=a_diag, a_state=a_state)
    if "td_fk" in src:
        ct.fast_order()        # computed now, cached with the system: a warm run needs no scipy.sparse
    return ct


def _pattern(patterns, name, entries, shape):
    patterns[name] = (np.array([i for (i, _, _) in entries], dtype=np.int64), np.array([j for (_, j, _) in entries], dtype=np.int64), shape)


def _column(entries):
    import sympy as sp

    return sp.Matrix([[e] for (_, _, e) in entries]) if entries else sp.zeros(0, 1)


def _mass_pattern(ts: TimeSymbolic, patterns: dict):
    """The non-zero entries of A, and whether A is diagonal (and constant) or depends on the state."""
    nd = len(ts.b)
    A_e = [(i, j, e) for (i, j), e in nonzeros(ts.A)]           # row-major, from the sparse structure
    _pattern(patterns, "A", A_e, (nd, nd))
    ystate = set(ts.y)
    a_state = any(e.free_symbols & ystate for (_, _, e) in A_e)
    a_diag = all(i == j for (i, j, _) in A_e) and len(A_e) == nd and not a_state
    return A_e, a_diag, a_state


def _residual_sources(ts: TimeSymbolic, A_e, a_state: bool, patterns: dict):
    """The sources of A (``td_A``, with ``td_Ay`` when it depends on the state), b (``td_b``), the
    Jacobian blocks (``td_jac``) and g (``td_g``); and ∂b/∂y's entries (for the fast kernels)."""
    import sympy as sp

    from hpsnet.assembly.codegen import generate

    head = list(ts.params) + [ts.t]
    allv = head + list(ts.y) + list(ts.z)
    nd, na, ny = len(ts.b), len(ts.g), len(ts.y)
    by = _sparse_entries(ts.b, ts.y)
    bz = _sparse_entries(ts.b, ts.z)
    gy = _sparse_entries(ts.g, ts.y)
    gz = _sparse_entries(ts.g, ts.z)
    _pattern(patterns, "b_y", by, (nd, ny))
    _pattern(patterns, "b_z", bz, (nd, na))
    _pattern(patterns, "g_y", gy, (na, ny))
    _pattern(patterns, "g_z", gz, (na, na))
    if a_state:
        # configuration-dependent inertia: A(y) per call and ∂(A·ẏ_d)/∂y for the Jacobian (ẏ_d = the dsyms)
        Ad = ts.A * sp.Matrix(ts.dsyms)
        ay = _sparse_entries(list(Ad), ts.y)
        _pattern(patterns, "A_y", ay, (nd, ny))
        a_src = {"td_A": generate("td_A", allv, [_column(A_e)], scalar=True),
                 "td_Ay": generate("td_Ay", allv + list(ts.dsyms), [_column(ay)], scalar=True)}
    else:
        a_src = {"td_A": generate("td_A", list(ts.params), [_column(A_e)], scalar=True)}
    src = {
        **a_src,
        "td_b": generate("td_b", allv, [sp.Matrix([[e] for e in ts.b]) if ts.b else sp.zeros(0, 1)], scalar=True),
        "td_jac": generate("td_jac", allv, [_column(by), _column(bz), _column(gy), _column(gz)], scalar=True),
    }
    if na:
        src["td_g"] = generate("td_g", allv, [sp.Matrix([[e] for e in ts.g]), _column(gz)], scalar=True)
    return src, by


def _fast_kernels(ts: TimeSymbolic, A_e, by, src: dict, patterns: dict) -> None:
    """Kernels of the explicit ODE ``ẏ = f(t, y)`` (diagonal A, no algebraic unknowns).

    Split ``f(t, y) = L·y + r(t, y_S)``: an entry ``∂f_i/∂y_j`` that depends on
    parameters only makes ``f_i`` affine in ``y_j`` with no cross term, so those entries
    *are* the constant matrix ``L`` (springs, line constants, the ``u̇ = w`` block, 1/m
    and 1/C already applied) and ``r_i = f_i|_{y_j = 0}`` holds the rest -- sources of t
    and the nonlinear terms (orifices, friction), non-zero in a few rows only, depending
    on a few states ``y_S``.  Per call: one dense ``L @ y`` and one plain-float kernel over
    ``y_S`` (instead of ~100 scalar expressions).  Generated factories
    (:func:`hpsnet.assembly.codegen.generate_kernel`, parameter-only sub-expressions hoisted):

    * ``td_jc``: the entries of ``L`` (evaluated once per parameter vector);
    * ``td_fk``: the non-zero ``r_i``;
    * ``td_jk``: the state-dependent entries of ``∂f/∂y`` and the non-zero ``∂f/∂t``.
    """
    import sympy as sp

    from hpsnet.assembly.codegen import generate_kernel

    nm = ts.n_mech
    params = list(ts.params)
    pset = set(params)
    inv = {i: sp.Integer(-1) / e for (i, _, e) in A_e}
    f = list(ts.y[nm:2 * nm]) + [inv[i] * b for i, b in enumerate(ts.b)]
    const, vary = [], []
    for i in range(nm):
        const.append((i, nm + i, sp.Integer(1)))
    for (i, j, d) in by:
        e = inv[i] * d
        (const if e.free_symbols <= pset else vary).append((nm + i, j, e))
    lin_of = {}
    for (i, j, _) in const:
        lin_of.setdefault(i, []).append(ts.y[j])
    r = []
    for i, fi in enumerate(f):
        ri = fi.xreplace({yj: 0 for yj in lin_of.get(i, [])}) if i in lin_of else fi
        if ri != 0:
            r.append((i, ri))
    ft = []
    for i, fi in r:
        if ts.t in fi.free_symbols:
            d = drop_delta(sp.diff(fi, ts.t))
            if d != 0:
                ft.append((i, d))
    used = set()
    for e in [e for (_, e) in r] + [e for (_, _, e) in vary] + [e for (_, e) in ft]:
        used |= e.free_symbols
    S = [j for j, yj in enumerate(ts.y) if yj in used]
    var = [ts.t] + [ts.y[j] for j in S]
    src["td_jc"] = generate_kernel("td_jc", params, [], [[e for (_, _, e) in const]])
    src["td_fk"] = generate_kernel("td_fk", params, var, [[e for (_, e) in r]])
    src["td_jk"] = generate_kernel("td_jk", params, var, [[e for (_, _, e) in vary], [e for (_, e) in ft]])
    patterns["f_y_const"] = (np.array([i for (i, _, _) in const], np.int64), np.array([j for (_, j, _) in const], np.int64))
    patterns["f_y_var"] = (np.array([i for (i, _, _) in vary], np.int64), np.array([j for (_, j, _) in vary], np.int64))
    patterns["f_r"] = np.array([i for (i, _) in r], np.int64)
    patterns["f_t"] = np.array([i for (i, _) in ft], np.int64)
    patterns["f_S"] = np.array(S, np.int64)


def _generate_outputs(name, syms, exprs, t):
    """Source of ``name(P, t)``: P (n_syms, n) sample rows, t (n,) -> (n, n_out) via codegen's vectorised mode."""
    import sympy as sp

    from hpsnet.assembly.codegen import generate

    out = sp.Matrix([[e] for e in exprs]) if exprs else sp.zeros(0, 1)
    src = generate(name, syms, [out], extra_args=(t,), vectorised=t.name)
    return src


def compiled(path_or_model, scenario: str | None, *, t_end: float | None = None, use_cache: bool = True) -> CompiledTime:
    """The compiled time-domain system of a model (a loaded Model or a file path) under
    ``scenario`` (cached under the scenario model's digest)."""
    from hpsnet.model.model import as_model

    model = as_model(path_or_model)
    sc = read_scenario(model.raw, scenario, model.file, t_end=t_end)
    run = scenario_model(model, sc)
    ct = cache.cached(run, f"time-{sc.name}-{sc.structure_key()}", lambda: compile_time(run, sc), use_cache=use_cache)
    ct.file = model.file
    ct.scenario = sc
    ct.values = np.array([run.symbols[n] for n in ct.params], float)
    check_plot(sc, ct.columns, model.file)          # the file's panels, whether this run draws them or not
    return ct
