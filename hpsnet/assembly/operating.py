"""The steady operating point of the nonlinear hydraulic network.

For the model's sources (pump mean flow; time-dependent sources are taken
at t = 0, where a vane ripple vanishes) and given *operating inputs* --
differences of mechanical port potentials that components declare in
``operating_inputs`` (the valve's ``twist`` = spool − sleeve) -- the
mechanical coordinates are frozen (all zero except as needed to realise the
inputs), every velocity and time derivative is zero, and the unknowns are the
pressures of all hydraulic nodes and the internal variables of all
components' time-domain ``equations``.  The equations are the hydraulic node
balances and the components' residuals; they are solved by Newton's method
with the analytic (sympy) Jacobian, generated into fast code and cached.

Before solving, a structural check (networkx) finds hydraulic nodes without a
conductive path to a pressure reference (a residual that pins one pressure,
e.g. a tank): only couplings that persist in steady state count (a volume or
a cylinder chamber conducts nothing at rest).

The framework never names a component: it reads ports, variables, residuals
and flows.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .codegen import GeneratedFunctions
from hpsnet.core.errors import ModelError
from .flatten import flatten


# --------------------------------------------------------------------------- collection
@dataclass
class CompRecord:
    name: str
    flows: list            # [(node id, expr, linear)]
    residuals: list
    variables: list
    constraints: list


@dataclass
class Collected:
    t: Any
    s: Any
    psym: dict             # parameter name -> Symbol
    node_syms: dict        # node id -> (x, v, a)
    time: dict             # component -> CompRecord (equations, linearising context)
    freq: dict             # component -> CompRecord (frequency(), where defined)


def collect(model) -> Collected:
    """The linearising-context ``equations`` and the ``frequency`` forms of every component
    (from the flattening step, :mod:`hpsnet.assembly.flatten`)."""
    fl = flatten(model)

    def records(ctx):
        return {c: CompRecord(c, list(r.flows), list(r.residuals), list(r.variables), list(r.constraints))
                for c, r in fl.context(ctx).items()}

    return Collected(fl.t, fl.s, fl.psym, fl.node_syms, records("linear"), records("freq"))


def strip_frozen(expr, sub=None):
    """Replace ``frozen(e)`` by ``e`` (``sub`` applied to ``e`` when given)."""
    import sympy as sp

    fr = [a for a in expr.atoms(sp.Function) if a.func.__name__ == "frozen"]
    if not fr:
        return expr
    rep = {}
    for a in fr:
        inner = strip_frozen(a.args[0], sub)
        rep[a] = inner.xreplace(sub) if sub else inner
    return expr.xreplace(rep)


# --------------------------------------------------------------------------- problem
@dataclass
class SteadyProblem:
    """The steady-state equations in symbols, before code generation."""

    unknowns: list          # sympy symbols: hydraulic node potentials, then variables
    equations: list         # sympy expressions (= 0)
    inputs: dict            # input name -> Symbol (operating inputs, e.g. twist)
    mech_op: dict           # mechanical node potential symbol -> expression of input symbols
    hyd_nodes: list
    eq_names: list
    check_components: list  # component names with check_operating
    structure: tuple = ()   # data of the structural check (see check_structure)

    def check_structure(self, model, col):
        """Raise if a hydraulic node has no conductive path to a pressure reference."""
        per_term, residuals = self.structure
        _structural_check(model, self.hyd_nodes, col, self.unknowns, per_term, residuals)


def _inputs(model, col):
    """Operating inputs declared by the components -> {input name: symbol}, {mech x symbol: expr}."""
    import sympy as sp

    inputs, mech_op = {}, {}
    for cname, comp in model.components.items():
        for iname, (pa, pb) in getattr(comp, "operating_inputs", {}).items():
            sym = inputs.setdefault(iname, sp.Symbol(f"input.{iname}"))
            na, nb = model.port_node[(cname, pa)], model.port_node[(cname, pb)]
            xa, xb = col.node_syms[na][0], col.node_syms[nb][0]
            if na == nb:
                continue
            prev_a, prev_b = mech_op.get(xa), mech_op.get(xb)
            if prev_b is None:
                mech_op[xb] = sp.Integer(0)
                prev_b = 0
            if prev_a is None:
                mech_op[xa] = prev_b + sym
    return inputs, mech_op


def steady_problem(model, col: Collected, *, check: bool = True) -> SteadyProblem:
    import sympy as sp

    hyd = [n for n in model.nodes if not model.node_kind[n].mechanical]
    if not hyd:
        raise model.error("the model has no hydraulic node")
    inputs, mech_op = _inputs(model, col)
    zero = {col.t: 0}
    for n, (x, v, a) in col.node_syms.items():
        zero[v] = 0
        zero[a] = 0
        if model.node_kind[n].mechanical:
            zero[x] = mech_op.get(x, sp.Integer(0))
    variables = []
    for rec in col.time.values():
        for var in rec.variables:
            variables.append(var)
            zero[sp.Symbol(var.name + "'")] = 0
    bal = {n: sp.Integer(0) for n in hyd}
    per_term = []   # (node, steady expr) for the structural check
    residuals, rnames = [], []
    checks = []
    for cname, rec in col.time.items():
        if callable(getattr(model.components[cname], "check_operating", None)):
            checks.append(cname)
        for node, e, _lin in rec.flows:
            if node in bal:
                es = strip_frozen(e).xreplace(zero)
                bal[node] += es
                per_term.append((node, es))
        for k, r in enumerate(rec.residuals):
            residuals.append(strip_frozen(r).xreplace(zero))
            rnames.append(f"component {cname!r}: residual #{k + 1}")
    unknowns = [col.node_syms[n][0] for n in hyd] + variables
    eqs = [bal[n] for n in hyd] + residuals
    names = [f"node {n!r}: flow balance" for n in hyd] + rnames
    prob = SteadyProblem(unknowns, eqs, inputs, mech_op, hyd, names, checks, (per_term, residuals))
    if check:
        prob.check_structure(model, col)
    return prob


def _structural_check(model, hyd, col, unknowns, per_term, residuals):
    import networkx as nx

    uset = set(unknowns)
    g = nx.Graph()
    g.add_nodes_from(unknowns)
    for node, e in per_term:
        p = col.node_syms[node][0]
        for u in e.free_symbols & uset:
            g.add_edge(p, u)
    pinned = set()
    for r in residuals:
        us = r.free_symbols & uset
        syms = list(us)
        for a, b in zip(syms, syms[1:]):
            g.add_edge(a, b)
        if len(us) == 1:
            pinned |= us
    pot = {col.node_syms[n][0]: n for n in hyd}
    for cc in nx.connected_components(g):
        if cc & pinned:
            continue
        bad = [pot[u] for u in cc if u in pot]
        if not bad:
            continue
        ports = "; ".join(", ".join(f"{c}.{p}" for c, p in model.nodes[n]) for n in bad)
        raise model.error(
            f"hydraulic node(s) {', '.join(repr(n) for n in bad)} (ports {ports}) have no path to a pressure reference "
            "(a tank or pressure source): their steady pressure is undetermined",
            where=f"node {bad[0]!r}",
        )


# --------------------------------------------------------------------------- compiled solver
@dataclass
class CompiledSteady(GeneratedFunctions):
    params: list[str]              # model parameter names (order of the p vector)
    inputs: list[str]              # operating input names
    unknowns: list[str]
    eq_names: list[str]
    n_hyd: int
    sources: dict
    checks: dict = field(default_factory=dict)   # component -> source of its check expr
    _fns: dict = field(default_factory=dict, repr=False, compare=False)
    #: what the last solve pinned and how it converged (:class:`hpsnet.assembly.steady.SteadyReport` as a dict)
    last_report: dict | None = field(default=None, repr=False, compare=False)

    def residual(self, p, u, z):
        return self._fn("steady_F")(np.concatenate([p, u, z]))[0][:, 0]

    def jacobian(self, p, u, z):
        return self._fn("steady_J")(np.concatenate([p, u, z]))[0]

    def dparams(self, p, u, z):
        """∂F/∂p (n_eq, n_params)."""
        return self._fn("steady_Fp")(np.concatenate([p, u, z]))[0]

    def solve(self, p, u, *, file=None, z0=None, tol=1e-11, maxiter=200):
        """The operating point: :func:`hpsnet.assembly.steady.solve` on the generated equations (an unknown
        without a restoring equation at rest, a friction bristle's state, is pinned to zero and
        listed in ``self.last_report``)."""
        from .steady import SteadyStateError, solve

        n = len(self.unknowns)
        z = np.zeros(n) if z0 is None else np.array(z0, dtype=float)
        probe = z + np.where(np.arange(n) < self.n_hyd, 0.37e5, 0.37e-3)
        try:
            x, report = solve(lambda zz: self.residual(p, u, zz), lambda zz: self.jacobian(p, u, zz), z,
                              names=list(self.unknowns), eq_names=list(self.eq_names), probe=probe, tol=tol, maxiter=maxiter)
        except SteadyStateError as exc:
            raise ModelError(
                f"the hydraulic network has no steady state at these inputs ({exc}). "
                "Check for a closed flow path (all valve orifices shut) or a flow source without a return to the tank",
                file=file,
            ) from None
        self.last_report = report.as_dict()
        return x


def compile_steady(model, col: Collected, prob: SteadyProblem) -> CompiledSteady:
    import sympy as sp

    from .codegen import generate
    from .symbolic import jacobian, param_derivatives

    params = [col.psym[n] for n in model.symbols]
    inputs = list(prob.inputs.values())
    allsyms = params + inputs + list(prob.unknowns)
    F = sp.Matrix(prob.equations)
    J = jacobian(list(F), list(prob.unknowns))
    Fp = jacobian(list(F), params)
    src = {
        "steady_F": generate("steady_F", allsyms, [F]),
        "steady_J": generate("steady_J", allsyms, [J]),
        "steady_Fp": generate("steady_Fp", allsyms, [Fp]) if params else "def steady_Fp(p):\n    import numpy\n    return (numpy.zeros((%d, 0)),)\n" % len(F),
    }
    del param_derivatives
    checks = {}
    return CompiledSteady([p.name for p in params], list(prob.inputs), [u.name for u in prob.unknowns], prob.eq_names,
                          len(prob.hyd_nodes), src, checks)


@dataclass
class OperatingPoint:
    names: list[str]          # unknown names (hydraulic node ids, component variables)
    values: np.ndarray
    inputs: dict[str, float]
    dz_dp: np.ndarray | None = None     # (n_unknowns, n_params): sensitivities of the operating point

    def __getitem__(self, name):
        try:
            return float(self.values[self.names.index(name)])
        except ValueError:
            raise KeyError(name) from None

    def as_dict(self):
        return dict(zip(self.names, (float(v) for v in self.values)))


def _input_vector(cs: CompiledSteady, given: dict, file=None):
    u = np.zeros(len(cs.inputs))
    for k, v in (given or {}).items():
        if v is None:
            continue
        if k not in cs.inputs:
            raise ModelError(f"unknown operating input {k!r}; the model's components declare: {', '.join(cs.inputs) or 'none'}", file=file)
        u[cs.inputs.index(k)] = float(v)
    return u


def solve(cs: CompiledSteady, p, inputs: dict | None = None, *, file=None, sensitivities=False) -> OperatingPoint:
    u = _input_vector(cs, inputs or {}, file)
    z = cs.solve(np.asarray(p, float), u, file=file)
    op = OperatingPoint(list(cs.unknowns), z, dict(zip(cs.inputs, map(float, u))))
    if sensitivities and len(p):
        # on the square system the solve used: a pinned unknown does not move with the parameters
        rep = cs.last_report or {}
        pinned = {cs.unknowns.index(n) for n in rep.get("pinned", [])}
        dropped = {cs.eq_names.index(n) for n in rep.get("dropped_equations", [])}
        rows = [i for i in range(len(cs.eq_names)) if i not in dropped]
        cols = [j for j in range(len(cs.unknowns)) if j not in pinned]
        J = cs.jacobian(p, u, z)[np.ix_(rows, cols)]
        dz = np.zeros((len(cs.unknowns), len(p)))
        dz[cols] = -np.linalg.solve(J, cs.dparams(p, u, z)[rows])
        op.dz_dp = dz
    return op


def operating_point(path_or_model, **inputs) -> OperatingPoint:
    """Steady operating point of a model (file path or loaded Model), e.g. ``operating_point(path, twist=0.01)``."""
    from hpsnet.model.model import Model, load

    model = path_or_model if isinstance(path_or_model, Model) else load(path_or_model)
    col = collect(model)
    prob = steady_problem(model, col)
    cs = compile_steady(model, col, prob)
    p = np.array([model.symbols[n] for n in cs.params], float)
    op = solve(cs, p, inputs, file=model.file)
    check_operating(model, col, prob, op)
    return op


def check_operating(model, col, prob, op: OperatingPoint):
    """Components' own checks of the solution (``check_operating(self, value)``)."""
    import sympy as sp

    sub = {sp.Symbol(n): v for n, v in zip(op.names, op.values)}
    sub.update({col.psym[n]: v for n, v in model.symbols.items()})
    inp = {sp.Symbol(f"input.{k}"): v for k, v in op.inputs.items()}
    for x, e in prob.mech_op.items():
        sub[x] = float(sp.sympify(e).xreplace(inp))
    for cname in prob.check_components:
        comp = model.components[cname]

        def value(expr, _sub=sub):
            e = sp.sympify(expr).xreplace({k: sp.Float(v) for k, v in _sub.items()})
            return complex(sp.sympify(e).xreplace({col.t: 0}).evalf()).real

        msg = comp.check_operating(value)
        if msg:
            raise model.error(msg, where=f"component {cname!r} ({comp.type_name()})")
