"""The small-signal characteristic matrix T(s) of a whole network (SPEC §6, "network" form).

Unknowns (phasors): the mechanical DOFs U (from the constraint projection of
:func:`hpsnet.assembly.mechanics.assemble`), the pressures P of all hydraulic nodes and
the internal variables of the components.  Rows: the projected mechanical
balances, the hydraulic node balances (Σ flows into components = 0) and the
components' residuals.  For a component that defines ``frequency(self, eq)``
its small-signal flows/residuals are taken from there (exact, possibly
transcendental in s); for every other component ``equations`` are linearised
at the operating point (:mod:`hpsnet.assembly.operating`): ∂/∂x, s·∂/∂v, s²·∂/∂a,
∂/∂var, s·∂/∂var'; ``eq.frozen`` parts are constants; flows marked
``linear=False`` (friction) are left out, as in the mechanical analyses.
The mechanical rows are (M s² + C s + K)·U from the mechanical assembly plus
the projected hydraulic forces; mechanical potentials in hydraulic flows are
expressed in U through the same projection (homogeneous part).

Every entry is entire in s (the components are asked to state lines with an
internal unknown rather than as admittances), so det T(s) has no poles and
its zeros are the eigenvalues: suitable for the certified root search
:func:`hpsnet.analysis.roots.find_roots`.

Exact structural eliminations: a row with a single non-zero numeric constant
entry (a pinned potential, p_tank = 0; a pressure-source pump) removes that
row and column, and a column with a single non-zero numeric constant (the
tank's reaction flow) removes that column and row -- Laplace expansions, so
det changes by a constant factor only.  Then constant row/column scalings
(powers of two, from |T| sampled once on the imaginary axis) equilibrate the
matrix.

``subsystem="hydraulic"`` holds the mechanical DOFs fixed (U = 0, piston at
rest): the thesis's G(s) problem (Table 5.1).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hpsnet.core import cache
from .codegen import GeneratedFunctions
from .symbolic import columns, derivative_matrix, nonzeros, rows
from hpsnet.core.errors import ModelError


# --------------------------------------------------------------------------- symbolic assembly
@dataclass
class NetworkSymbolic:
    unknowns: list           # sympy symbols (phasors)
    rows: list               # row labels
    T: object                # sympy Matrix in s, params, op symbols
    s: object
    params: list             # model parameter symbols
    op_syms: list            # operating-point symbols that T depends on (unknown@op, input.*)
    kinds: list              # "mech"/"hyd"/"var" per unknown


def _op(sym):
    import sympy as sp

    return sp.Symbol(sym.name + "@op")


def assemble_network(model, col, prob, subsystem="coupled", exclude=(), eliminate=True) -> NetworkSymbolic:
    """The symbolic T(s) of ``model`` from its linearising-context equations ``col`` and steady problem ``prob``.

    ``exclude``: components left out entirely (their flows, residuals and variables) --
    used to cut a sub-network at its terminals (the thesis form's pump-to-cylinder chain);
    ``eliminate=False`` keeps every row and unknown (a cut network is driven at its
    terminals, so the singleton eliminations, valid for the homogeneous problem, are not)."""
    exclude = set(exclude)
    if subsystem not in ("coupled", "hydraulic"):
        raise ModelError(f"unknown subsystem {subsystem!r}; use 'coupled' or 'hydraulic'", file=model.file)
    mech = [n for n in model.nodes if model.node_kind[n].mechanical]
    U, Tm, mech_rows = _mechanical_side(model, col.s, subsystem, mech)
    lin = _Linearisation(model, col, prob, mech, U, Tm)
    variables = _network_variables(model, col, exclude)
    hyd_bal, mech_force, residual_rows, residual_names = _network_balances(model, col, prob, exclude, lin, mech, Tm)
    unknowns = list(U) + [col.node_syms[n][0] for n in prob.hyd_nodes] + variables
    kinds = ["mech"] * len(U) + ["hyd"] * len(prob.hyd_nodes) + ["var"] * len(variables)
    rows_expr = list(Tm.T * mech_force) if Tm is not None else []
    labels = [f"DOF {u.name}" for u in U]
    rows_expr += [hyd_bal[n] for n in prob.hyd_nodes] + residual_rows
    labels += [f"node {n}" for n in prob.hyd_nodes] + residual_names
    if len(rows_expr) != len(unknowns):
        raise model.error(f"the small-signal network has {len(rows_expr)} equations for {len(unknowns)} unknowns")
    from .symbolic import jacobian

    T = jacobian(rows_expr, unknowns)
    if Tm is not None:
        nU = len(U)
        T[:nU, :nU] = T[:nU, :nU] + mech_rows
    # ---- exact structural eliminations (singleton rows/columns with numeric constants)
    if eliminate:
        T, unknowns, kinds, labels = _eliminate_singletons(T, unknowns, kinds, labels)
    params = [col.psym[n] for n in model.symbols]
    pset = set(params) | {col.s}
    op_syms = sorted({x for _, e in nonzeros(T) for x in e.free_symbols if x not in pset}, key=lambda x: x.name)
    return NetworkSymbolic(unknowns, labels, T, col.s, params, op_syms, kinds)


def _mechanical_side(model, s, subsystem, mech):
    """(U, T_m, M s² + C s + K): the mechanical DOFs, the projection x_node = T_m·U of the mechanical
    node potentials and the DOFs' dynamic stiffness -- ``([], None, None)`` for the hydraulic subsystem
    (DOFs held fixed) or a model without mechanical nodes."""
    import sympy as sp

    if not (subsystem == "coupled" and mech):
        return [], None, None
    from .mechanics import assemble
    from .symbolic import jacobian

    sysm = assemble(model)
    U = list(sysm.u)
    xq = sp.Matrix([sysm.node_coords[n] for n in mech])
    return U, jacobian(list(xq), U), (sysm.M * s ** 2 + sysm.C * s + sysm.K)


def _network_variables(model, col, exclude) -> list:
    """The components' internal unknowns, in file order (a component with ``frequency`` gives its own)."""
    variables = []
    for cname in model.components:
        if cname in exclude:
            continue
        rec = col.freq[cname] if cname in col.freq else col.time[cname]
        variables.extend(rec.variables)
    return variables


class _Linearisation:
    """The small-signal forms of one network's expressions, in phasors.

    ``opsub``: the operating point -- t = 0, every velocity, acceleration and variable derivative 0,
    mechanical potentials at the values that realise the operating inputs, hydraulic potentials and
    variables at their ``@op`` symbols; ``xphas``: each mechanical node potential's phasor in the DOFs
    U (``T_m`` row · U; 0 when the DOFs are held fixed)."""

    def __init__(self, model, col, prob, mech, U, Tm):
        import sympy as sp

        self.model, self.col, self.s = model, col, col.s
        opsub = {col.t: 0}
        inp = {v: v for v in prob.inputs.values()}
        for n, (x, v, a) in col.node_syms.items():
            opsub[v] = 0
            opsub[a] = 0
            if model.node_kind[n].mechanical:
                opsub[x] = prob.mech_op.get(x, sp.Integer(0)).xreplace(inp) if x in prob.mech_op else sp.Integer(0)
            else:
                opsub[x] = _op(x)
        for rec in col.time.values():
            for var in rec.variables:
                opsub[var] = _op(var)
                opsub[sp.Symbol(var.name + "'")] = 0
        self.opsub = opsub
        if Tm is not None:          # the row of T_m times U, by its non-zeros
            Trows = rows(Tm)
            self.xphas = {col.node_syms[n][0]: sp.Add(*[c * U[a] for a, c in Trows.get(i, {}).items()])
                          for i, n in enumerate(mech)}
        else:
            self.xphas = {col.node_syms[n][0]: sp.Integer(0) for n in mech}
        self.xsyms = {}
        for nid, (x, v, a) in col.node_syms.items():
            self.xsyms[x] = (nid, 0)
            self.xsyms[v] = (nid, 1)
            self.xsyms[a] = (nid, 2)
        self.var_set, self.var_der = set(), {}
        for rec in col.time.values():
            for var in rec.variables:
                self.var_set.add(var)
                self.var_der[sp.Symbol(var.name + "'")] = var

    def small_signal(self, e):
        """Small-signal form of a time-domain expression, in phasors: ∂/∂x, s·∂/∂v, s²·∂/∂a, ∂/∂var,
        s·∂/∂var' at the operating point (``eq.frozen`` parts held there)."""
        import sympy as sp

        e = strip_frozen_op(e, self.opsub)
        out = sp.Integer(0)
        for sym in e.free_symbols:
            d = None
            if sym in self.xsyms:
                nid, k = self.xsyms[sym]
                base = self.col.node_syms[nid][0]
                phasor = self.xphas[base] if self.model.node_kind[nid].mechanical else base
                d = sp.diff(e, sym).xreplace(self.opsub) * phasor * self.s ** k
            elif sym in self.var_der:
                d = sp.diff(e, sym).xreplace(self.opsub) * self.var_der[sym] * self.s
            elif sym in self.var_set:
                d = sp.diff(e, sym).xreplace(self.opsub) * sym
            if d is not None:
                out += d
        return out

    def phasor(self, e):
        """A frequency() expression: mechanical potentials replaced by their projection."""
        return e.xreplace({x: self.xphas[x] for x in self.xphas})

    def mechanical_part_zero(self, e):
        """``e`` with every mechanical node symbol (x, v, a) set to 0: its coupling part."""
        return e.xreplace({x: 0 for x in self.xsyms if self.model.node_kind[self.xsyms[x][0]].mechanical})


def _network_balances(model, col, prob, exclude, lin: _Linearisation, mech, Tm):
    """The small-signal rows, by component: ``(hydraulic node balances {node: expr}, the coupling forces
    on the mechanical nodes (a column), component residual rows, their labels)``.  Flows marked
    ``linear=False`` (friction) are left out; a mechanical flow contributes only its terms in hydraulic
    potentials / internal variables (the rest is in M, C, K)."""
    import sympy as sp

    hyd_bal = {n: sp.Integer(0) for n in prob.hyd_nodes}
    mech_index = {n: i for i, n in enumerate(mech)}
    mech_force = sp.zeros(len(mech), 1)
    residual_rows, residual_names = [], []
    for cname in model.components:
        if cname in exclude:
            continue
        if cname in col.freq:
            rec = col.freq[cname]
            for node, e, _lin in rec.flows:
                if node in hyd_bal:
                    hyd_bal[node] += lin.phasor(e)
                elif any(e.free_symbols):
                    raise model.error("a component with frequency() may not write mechanical flows (not supported)", where=f"component {cname!r}")
            for k, r in enumerate(rec.residuals):
                residual_rows.append(lin.phasor(r))
                residual_names.append(f"{cname}: frequency residual #{k + 1}")
            continue
        rec = col.time[cname]
        for node, e, linear in rec.flows:
            if not linear:
                continue
            if node in hyd_bal:
                hyd_bal[node] += lin.small_signal(e)
            elif Tm is not None:
                coup = lin.mechanical_part_zero(e)
                if coup != 0:
                    mech_force[mech_index[node]] += lin.small_signal(coup)
        for k, r in enumerate(rec.residuals):
            residual_rows.append(lin.small_signal(r))
            residual_names.append(f"{cname}: residual #{k + 1}")
    return hyd_bal, mech_force, residual_rows, residual_names


def strip_frozen_op(e, opsub):
    from .operating import strip_frozen

    return strip_frozen(e, opsub)


def _eliminate_singletons(T, unknowns, kinds, labels):
    """Remove every row with a single non-zero, numeric entry with that entry's column, and every column
    with a single non-zero numeric entry with its row, until none is left (Laplace expansions: det changes
    by a constant factor).  Read from the non-zeros by row and by column, never the dense grid."""
    by_row, by_col = rows(T), columns(T)
    live_r, live_c = set(range(T.shape[0])), set(range(T.shape[1]))

    def single(line, live):
        nz = [k for k in line if k in live]
        return nz[0] if len(nz) == 1 and line[nz[0]].is_number and line[nz[0]] != 0 else None

    changed = True
    while changed:
        changed = False
        for i in sorted(live_r):
            j = single(by_row.get(i, {}), live_c)
            if j is not None:
                live_r.discard(i)
                live_c.discard(j)
                changed = True
        for j in sorted(live_c):
            i = single(by_col.get(j, {}), live_r)
            if i is not None:
                live_c.discard(j)
                live_r.discard(i)
                changed = True
    keep_r, keep_c = sorted(live_r), sorted(live_c)
    return (T.extract(keep_r, keep_c), [unknowns[j] for j in keep_c], [kinds[j] for j in keep_c], [labels[i] for i in keep_r])


# --------------------------------------------------------------------------- compiled
@dataclass
class CompiledNetwork(GeneratedFunctions):
    """T(s) of a network, compiled.  ``T(s_array) -> (k, n, n)`` complex (equilibrated)."""

    file: str
    subsystem: str
    unknowns: list[str]
    kinds: list[str]
    rows: list[str]
    names: list[str]                 # model parameter names
    values: np.ndarray               # their SI values
    op_names: list[str]              # operating-point quantities T depends on
    sources: dict
    steady: object                   # operating.CompiledSteady
    inputs: dict = field(default_factory=dict)
    op: object = None                # operating.OperatingPoint
    row_scale: np.ndarray | None = None
    col_scale: np.ndarray | None = None
    _fns: dict = field(default_factory=dict, repr=False, compare=False)
    #: how :func:`compile_network` assembled it (``exclude``, ``eliminate``): ∂T/∂q ("netdTq") is derived on
    #: first use of :meth:`dT_dp` (plain roots never need it), from the model :func:`network` attaches
    derivation: dict = field(default_factory=dict)
    _model: object = field(default=None, repr=False, compare=False)   # run-time only: not pickled

    def __getstate__(self):
        d = super().__getstate__()
        d["_model"] = None
        return d

    # -- operating point ---------------------------------------------------------------
    def _opvec(self):
        vals = []
        d = self.op.as_dict()
        for n in self.op_names:
            if n.startswith("input."):
                vals.append(self.op.inputs[n[len("input."):]])
            else:
                vals.append(d[n[: -len("@op")]])
        return np.array(vals, dtype=float)

    def set_operating_point(self, values=None, **inputs):
        """Re-solve the operating point (new parameter values and/or inputs such as ``twist``)."""
        from .operating import OperatingPoint, solve

        if values is not None:
            self.values = self._param_vector(values)
        if inputs:
            self.inputs = {**self.inputs, **{k: v for k, v in inputs.items() if v is not None}}
        if self.steady is None:      # no component needs an operating point
            self.op = OperatingPoint([], np.zeros(0), dict(self.inputs), np.zeros((0, len(self.names))))
        else:
            self.op = solve(self.steady, self.values, self.inputs, file=self.file, sensitivities=True)
        return self.op

    def _param_vector(self, values):
        if values is None:
            return self.values
        if isinstance(values, dict):
            p = self.values.copy()
            for k, v in values.items():
                if k not in self.names:
                    raise ModelError(f"unknown parameter {k!r}; parameters: {', '.join(self.names)}", file=self.file)
                p[self.names.index(k)] = v
            return p
        return np.asarray(values, float)

    def _args(self):
        return np.concatenate([self.values, self._opvec()])

    def _scale(self, A):
        if self.row_scale is None:
            return A
        return A * self.row_scale[:, None] * self.col_scale[None, :]

    # -- the matrix ----------------------------------------------------------------------
    def T_raw(self, s):
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        return self._fn("netT")(self._args(), s)[0]

    def T(self, s):
        """T(s) for an array of s: (k, n, n), equilibrated (constant scalings)."""
        return self._scale(self.T_raw(s))

    def dT(self, s):
        """dT/ds (k, n, n), with the same scalings as :meth:`T`."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        return self._scale(self._fn("netdT")(self._args(), s)[0])

    def _derive_dTq(self) -> None:
        """Generate ∂T/∂q (q: the parameters and the operating-point quantities) now, from the model
        (the assembly is repeated: the symbolic T is not stored), and store the network again in the
        cache with it, so that it is derived once per model and code version."""
        model = self._model
        if model is None:
            raise ModelError("∂T/∂p of this network is derived on first use and needs its model: build it with "
                             "hpsnet.assembly.frequency.network (or compile_network(..., derivatives=True))", file=self.file)
        from .operating import collect, steady_problem

        col = collect(model)
        prob = steady_problem(model, col, check=False)
        ns = assemble_network(model, col, prob, self.subsystem, exclude=tuple(self.derivation.get("exclude", ())),
                              eliminate=self.derivation.get("eliminate", True))
        if [u.name for u in ns.unknowns] != self.unknowns or [p.name for p in ns.params] != self.names \
                or [o.name for o in ns.op_syms] != self.op_names:     # pragma: no cover - the assembly is deterministic
            raise ModelError("the network's re-assembly differs from the stored one: clear the cache", file=self.file)
        self.sources = {**self.sources, "netdTq": _dTq_source(ns)}
        key = self.derivation.get("cache")
        if key is not None:
            import copy

            stored = copy.copy(self)          # as network() stores it: without the run-time operating point
            stored.op, stored.inputs, stored.row_scale, stored.col_scale = None, {}, None, None
            cache.put(key[0], key[1], stored)

    def dT_dp(self, s):
        """Total derivative of T w.r.t. the model parameters (k, n_params, n, n), operating point following."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        if "netdTq" not in self.sources:
            self._derive_dTq()
        D = self._fn("netdTq")(self._args(), s)[0]          # (k, n_params + n_op, n, n)
        npar = len(self.names)
        out = D[:, :npar].copy()
        if self.op_names and self.op.dz_dp is not None:
            idx = {n: i for i, n in enumerate(self.op.names)}
            G = np.zeros((len(self.op_names), npar))
            for a, n in enumerate(self.op_names):
                if not n.startswith("input."):
                    G[a] = self.op.dz_dp[idx[n[: -len("@op")]]]
            out += np.einsum("kaij,ap->kpij", D[:, npar:], G)
        if self.row_scale is not None:
            out = out * self.row_scale[None, None, :, None] * self.col_scale[None, None, None, :]
        return out

    def det(self, s):
        return np.linalg.det(self.T(s))

    def equilibrate(self, omegas=(10.0, 100.0, 1000.0, 5000.0)):
        """Compute the constant row/column scalings (powers of two) once from |T(jω)|."""
        self.row_scale = self.col_scale = None
        A = np.abs(self.T_raw(1j * np.asarray(omegas))).max(axis=0)
        A[~np.isfinite(A)] = 0
        r = A.max(axis=1)
        r[r == 0] = 1
        r = 2.0 ** -np.round(np.log2(r))
        c = (A * r[:, None]).max(axis=0)
        c[c == 0] = 1
        c = 2.0 ** -np.round(np.log2(c))
        self.row_scale, self.col_scale = r, c


def _dTq_source(ns) -> str:
    """The generated ``netdTq``: ∂T/∂q for q the parameters and the operating-point quantities."""
    from .codegen import generate
    from .symbolic import param_derivatives

    allq = ns.params + ns.op_syms
    dTq = param_derivatives(ns.T, allq) if allq else []
    if dTq:
        return generate("netdTq", allq, [dTq], extra_args=(ns.s,), complex_out=True, vectorised="s")
    n = ns.T.shape[0]
    return f"def netdTq(p, _a0):\n    import numpy\n    return (numpy.zeros((len(numpy.atleast_1d(_a0)), 0, {n}, {n}), dtype=complex),)\n"


def compile_network(model, subsystem="coupled", steady=None, exclude=(), eliminate=True,
                    derivatives=False) -> CompiledNetwork:
    """Derive and compile T(s) (and the steady-state solver, unless ``steady`` is given).

    ``derivatives``: generate ∂T/∂q now; by default :meth:`CompiledNetwork.dT_dp` derives it on first
    use (roots need only T and ∂T/∂s; sensitivities, shapes and sweeps ask for it)."""
    import sympy as sp

    from .codegen import generate
    from .operating import collect, compile_steady, steady_problem

    col = collect(model)
    prob = steady_problem(model, col, check=False)
    ns = assemble_network(model, col, prob, subsystem, exclude=exclude, eliminate=eliminate)
    if not exclude:
        # a hydraulic node without a path to a pressure reference is an error whether or not the
        # small-signal model needs an operating point (a cut chain is driven at its terminals)
        prob.check_structure(model, col)
    if ns.op_syms:
        cs = steady if steady is not None else compile_steady(model, col, prob)
    else:
        cs = None          # every component is linear in its small-signal form: no operating point needed
    allq = ns.params + ns.op_syms
    dTds = derivative_matrix(ns.T, ns.s)
    src = {
        "netT": generate("netT", allq, [ns.T], extra_args=(ns.s,), complex_out=True, vectorised="s"),
        "netdT": generate("netdT", allq, [dTds], extra_args=(ns.s,), complex_out=True, vectorised="s"),
    }
    if derivatives:
        src["netdTq"] = _dTq_source(ns)
    del sp
    return CompiledNetwork(
        file=model.file, subsystem=subsystem,
        unknowns=[u.name for u in ns.unknowns], kinds=list(ns.kinds), rows=list(ns.rows),
        names=[p.name for p in ns.params], values=np.array([model.symbols[p.name] for p in ns.params], float),
        op_names=[o.name for o in ns.op_syms], sources=src, steady=cs,
        derivation={"exclude": tuple(exclude), "eliminate": bool(eliminate)}, _model=model,
    )


def network(path, subsystem: str = "coupled", inputs: dict | None = None, *, use_cache: bool = True,
            reduction: str | None = None) -> CompiledNetwork:
    """The compiled small-signal network matrix of a model file (cached), at an operating point.

    ``subsystem``: ``"coupled"`` (mechanical DOFs + hydraulics) or ``"hydraulic"``
    (mechanical DOFs held fixed; the thesis's G(s)).  ``inputs``: ``{name: SI value}`` of the
    operating inputs components declare (:mod:`hpsnet.model.inputs`), which fix the operating point.
    ``reduction``: analyse the model as reduced by ``[analysis.reductions.NAME]``
    (:func:`hpsnet.model.model.reduced`), operating point included.
    """
    from hpsnet.model.model import as_model, reduced

    model = as_model(path)
    if subsystem not in ("coupled", "hydraulic"):
        raise ModelError(f"unknown subsystem {subsystem!r}; use 'coupled' or 'hydraulic'", file=model.file)
    if reduction:
        model = reduced(model, reduction)
    other_name = f"network-{'hydraulic' if subsystem == 'coupled' else 'coupled'}"

    def build():
        other = cache.lookup(model, other_name) if use_cache else None
        return compile_network(model, subsystem, steady=other.steady if other is not None else None)

    cn = cache.cached(model, f"network-{subsystem}", build, use_cache=use_cache)
    cn._model = model               # for ∂T/∂q, derived on first use (and stored again under this name)
    cn.derivation = {**cn.derivation, "cache": (cache.key_for_digest(model.digest, model.libraries), f"network-{subsystem}")
                     if use_cache else None}
    cn.file = model.file
    cn.values = np.array([model.symbols[n] for n in cn.names], float)
    cn.inputs = {k2: v for k2, v in (inputs or {}).items() if v is not None}
    cn.set_operating_point()
    cn.equilibrate()
    return cn
