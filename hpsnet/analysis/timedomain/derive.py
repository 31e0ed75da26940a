"""Residual generation: the network's time-domain equations in symbols.

Every component writes its ``equations`` (time domain: nothing frozen, friction
flows ``linear=False`` included).  From the same symbols as the other analyses:

1. **Mechanics.**  The ideal constraints are eliminated exactly as in
   :func:`hpsnet.assembly.mechanics.assemble` (it is called and its node coordinates
   reused): every mechanical node potential is ``x = T·u + x_p(t)``, its
   velocity ``T·u̇ + ẋ_p`` and acceleration ``T·ü + ẍ_p``; a prescribed motion
   (a ``SpeedSource``) lives in ``x_p(t)``.  The node balances (all flows,
   hydraulic forces and friction included) projected with ``Tᵀ`` give one
   equation per DOF.  The states are the DOF displacements ``u`` and
   velocities ``w = u̇``.  With a configuration-dependent constraint (a
   variable-ratio gear) the exact coordinates ``X(u, t)`` of
   ``MechanicalSystem.node_coords_exact`` are used: ``v = J(u)·w + ∂X/∂t``,
   ``a = J·ü + (∂v/∂u)·w + ∂v/∂t`` (the velocity terms), projected with
   ``J(u)ᵀ``; the mass matrix then depends on ``u``.  A massless node that ``assemble`` condenses
   statically must carry stiffness only: a hydraulic force there is rejected.
2. **Hydraulics.**  Node pressures and component variables (``eq.variable``)
   are the candidate unknowns; the equations are the hydraulic node balances
   and the components' residuals.  An unknown whose time derivative appears
   (``eq.v`` of a hydraulic port, ``eq.der(var)``) is a *differential* state;
   the others are *algebraic*.
3. **Exact algebraic reductions** (no fudge volumes):

   * *pins*: an equation that involves a single unknown, linearly, and
     otherwise only t and parameters (a tank: ``p = 0``) is solved for it
     symbolically and substituted everywhere -- its derivative too, so a pipe
     end's capacitance at a tank is handled exactly;
   * *outputs*: an algebraic unknown that appears in exactly one (algebraic)
     equation, linearly (the tank's flow), influences nothing else; the
     equation is removed from the system and solved explicitly afterwards.

4. **Form.**  The remaining equations are ``A·ẏ_d + b(t, y, z) = 0`` (rows
   with a derivative, ``A`` must depend on parameters only: masses,
   capacitances, inductances -- except the mechanical block, which may depend
   on the DOF displacements: A(y)·ẏ = −b is then solved per call) and ``g(t, y, z) = 0`` (the rest).  When there
   are no algebraic unknowns left this is the explicit ODE
   ``ẏ = f(t, y; p)``.  Otherwise (a junction without capacitance, e.g. a
   valve fed straight from a pump, thesis Fig. 3.10) the system is treated as
   a semi-explicit **index-1 DAE**: at every right-hand-side call ``g = 0`` is
   solved for ``z`` by Newton's method (analytic ``∂g/∂z``, warm-started,
   converged to round-off), and the outer solver gets the exact
   implicit-function Jacobian ``df/dy = −A⁻¹(b_y − b_z g_z⁻¹ g_y)``
   (:class:`hpsnet.analysis.timedomain.problem.Problem`).
   A singular ``g_z`` (index > 1) is reported, not patched.

The result, :class:`TimeSymbolic`, also holds the namespace of the derived
signals (:mod:`hpsnet.analysis.timedomain.signals`).  The framework never names a component.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from hpsnet.core.errors import ModelError
from .signals import parse_signal

if TYPE_CHECKING:
    from .scenario import Scenario


def drop_delta(e):
    import sympy as sp

    if e.has(sp.DiracDelta):
        e = e.replace(sp.DiracDelta, lambda *a: sp.Integer(0))
    return e


@dataclass
class TimeSymbolic:
    """The network's time-domain equations in symbols (before code generation)."""

    params: list
    t: Any
    y: list                  # state symbols: u, w, differential hydraulic/variable states
    z: list                  # algebraic unknowns (inner Newton)
    n_mech: int
    dofs: list
    dof_kinds: list
    dsyms: list              # derivative symbols of y[n_mech:] (ü, ṗ, var')
    A: Any                   # sympy Matrix n_d x n_d (parameters only; or, for a configuration-dependent
                             # constraint, its mechanical block in the DOF displacements u)
    b: list                  # n_d expressions
    g: list                  # n_a expressions
    state_kinds: list        # per y: "rot", "rot.v", "trans", "trans.v", "hyd", "var:<prefix>"
    namespace: dict          # name -> expression in (t, p, y, z)
    columns: list            # default output column names
    outputs_only: dict       # solved algebraic unknowns -> explicit expression


def derive(model, sc: Scenario) -> TimeSymbolic:
    """The time-domain equations of ``model`` under scenario ``sc``, stage by stage (module docstring)."""
    import sympy as sp

    from hpsnet.assembly.flatten import flatten

    fl = flatten(model)
    eqs = _gather(fl)
    mech = [n for n in model.nodes if model.node_kind[n].mechanical]
    hyd = [n for n in model.nodes if not model.node_kind[n].mechanical]
    mc = _mechanical_coordinates(model, fl, mech) if mech else _MechCoords()
    _check_hydraulic_flows(model, fl, eqs, hyd)
    rows, row_names, n_mech_rows = _balance_rows(model, fl, eqs, mc, mech, hyd)
    der_of = {fl.node_syms[n][0]: fl.node_syms[n][1] for n in hyd}
    der_of.update({v: sp.Symbol(v.name + "'") for v in eqs.variables})
    unknowns = [fl.node_syms[n][0] for n in hyd] + eqs.variables
    pins, live = _pins(rows, n_mech_rows, der_of, set(fl.psym.values()) | {fl.t}, fl.t)
    unknowns = [u for u in unknowns if u not in pins]
    dset = {der_of[u] for u in unknowns}
    live_syms = set().union(*(rows[i].free_symbols for i in live))
    diff_states = [u for u in unknowns if der_of[u] in live_syms]
    alg = [u for u in unknowns if u not in set(diff_states)]
    a_set = set(mc.a_syms)
    drow = [i for i in live if rows[i].free_symbols & (dset | a_set)]
    arow = [i for i in live if i not in set(drow)]
    outputs_only, order = _explicit_outputs(rows, alg, drow, arow)
    _check_index_one(model, drow, arow, alg, len(mc.w_syms) + len(diff_states))
    dsyms = list(mc.a_syms) + [der_of[u] for u in diff_states]
    A, b, drow = _mass_form(model, fl.t, rows, row_names, drow, dsyms, mc, diff_states, alg, dset | a_set)
    resolve = _Resolver(pins, outputs_only, order)
    for z in list(outputs_only):
        outputs_only[z] = resolve(outputs_only[z])
    ns, columns = _namespace(model, fl, eqs, mc, mech, hyd, resolve, sc)
    skinds = list(mc.kinds) + [k + ".v" for k in mc.kinds] + [_state_kind(u, fl, hyd) for u in diff_states]
    return TimeSymbolic(params=[fl.psym[n] for n in model.symbols], t=fl.t,
                        y=list(mc.u_syms) + list(mc.w_syms) + list(diff_states), z=alg, n_mech=len(mc.u_syms),
                        dofs=mc.dofs, dof_kinds=mc.kinds, dsyms=dsyms, A=A, b=b, g=[rows[i] for i in arow],
                        state_kinds=skinds, namespace=ns, columns=columns, outputs_only=outputs_only)


# --------------------------------------------------------------------------- the stages of derive
@dataclass
class _Gathered:
    """What the components wrote in the time context: ``flows[node] = [(component, expr)]`` (friction
    included), ``residuals = [(component, expr)]``, the internal ``variables`` in file order and
    ``single_constraints = [(component, node)]`` (constraints on one mechanical node, whose reaction
    is an output signal)."""

    flows: dict
    residuals: list
    variables: list
    single_constraints: list


def _gather(fl) -> _Gathered:
    """The time-context equations of every component, from the flattening step."""
    model = fl.model
    out = _Gathered({nid: [] for nid in model.nodes}, [], [], [])
    for cname, rec in fl.context("time").items():
        for node, e, _linear in rec.flows:
            out.flows[node].append((cname, e))
        for r in rec.residuals:
            out.residuals.append((cname, r))
        out.variables.extend(rec.variables)
        for nodes in rec.constraint_nodes:
            if len(nodes) == 1:
                out.single_constraints.append((cname, nodes[0]))
    return out


@dataclass
class _MechCoords:
    """The mechanical states and node coordinates: DOF names and kinds, displacement ``u_syms``,
    velocity ``w_syms`` and acceleration ``a_syms`` symbols, ``Tfull`` = ∂x/∂u, ``sub`` {node x, v, a
    symbol: its expression in u, w, ü and t}, and each node's ``node_x`` / ``node_v`` (empty: no DOFs)."""

    sysm: Any = None
    dofs: list = field(default_factory=list)
    kinds: list = field(default_factory=list)
    u_syms: list = field(default_factory=list)
    w_syms: list = field(default_factory=list)
    a_syms: list = field(default_factory=list)
    Tfull: Any = None
    sub: dict = field(default_factory=dict)
    node_x: dict = field(default_factory=dict)
    node_v: dict = field(default_factory=dict)


def _mechanical_coordinates(model, fl, mech) -> _MechCoords:
    """Every mechanical node potential in the DOFs, from :func:`hpsnet.assembly.mechanics.assemble`:
    ``x = T·u + x_p(t)`` (or the exact ``X(u, t)`` of a configuration-dependent constraint), its velocity
    and acceleration (the velocity terms of an exact constraint included; Dirac deltas of a prescribed
    motion's derivatives dropped)."""
    import sympy as sp

    from hpsnet.assembly.mechanics import assemble
    from hpsnet.assembly.symbolic import jacobian

    t = fl.t
    sysm = assemble(model)
    u_syms = list(sysm.u)
    a_syms = list(sysm.udd)
    w_syms = [sp.Symbol(d + ".v") for d in sysm.dofs]
    if sysm.node_coords_exact is None:
        xq = sp.Matrix([sysm.node_coords[n] for n in mech])
        Tfull = jacobian(list(xq), u_syms)
        xp = xq - Tfull * sp.Matrix(u_syms)
        xpd = xp.diff(t).applyfunc(drop_delta)
        xpdd = xpd.diff(t).applyfunc(drop_delta)
        vq = Tfull * sp.Matrix(w_syms) + xpd
        aq = Tfull * sp.Matrix(a_syms) + xpdd
    else:
        # a configuration-dependent constraint: x = X(u, t), v = J(u)·w + ∂X/∂t,
        # a = J·a_u + (∂v/∂u)·w + ∂v/∂t (the velocity terms of the exact constraint)
        xq = sp.Matrix([sysm.node_coords_exact[n] for n in mech])
        Tfull = jacobian(list(xq), u_syms)
        vq = Tfull * sp.Matrix(w_syms) + xq.diff(t).applyfunc(drop_delta)
        aq = Tfull * sp.Matrix(a_syms) + jacobian(list(vq), u_syms) * sp.Matrix(w_syms) + vq.diff(t).applyfunc(drop_delta)
    mc = _MechCoords(sysm, list(sysm.dofs), list(sysm.kinds), u_syms, w_syms, a_syms, Tfull)
    for i, n in enumerate(mech):
        x, v, a = fl.node_syms[n]
        mc.sub[x], mc.sub[v], mc.sub[a] = xq[i], vq[i], aq[i]
        mc.node_x[n] = xq[i]
        mc.node_v[n] = vq[i]
    return mc


def _check_hydraulic_flows(model, fl, eqs: _Gathered, hyd) -> None:
    """A hydraulic flow may use a pressure and its rate, never its second derivative."""
    for n in hyd:
        a = fl.node_syms[n][2]
        for cname, e in eqs.flows[n]:
            if a in e.free_symbols:
                raise model.error("a hydraulic flow depends on the second derivative of a pressure", where=f"component {cname!r}")


def _balance_rows(model, fl, eqs: _Gathered, mc: _MechCoords, mech, hyd):
    """(rows, their labels, the number of mechanical rows): the node balances projected on the DOFs
    (Tᵀ·Σ flows, hydraulic forces and friction included), the hydraulic node balances and the components'
    residuals, each in the DOF coordinates.  A condensed massless node must carry no hydraulic force."""
    import sympy as sp

    from hpsnet.assembly.symbolic import project

    hyd_x = {fl.node_syms[n][0] for n in hyd}
    var_set = set(eqs.variables)
    R_rows = []
    if mech:
        mech_balance = {n: sum((e for (_, e) in eqs.flows[n]), sp.Integer(0)).xreplace(mc.sub) for n in mech}
        for cn in mc.sysm.condensed:
            if mech_balance[cn].free_symbols & (hyd_x | var_set):
                raise model.error(f"node {cn!r} has no inertia but carries a hydraulic force; add an Inertia/Mass there", where=f"node {cn!r}")
        R_rows = project(mc.Tfull, [mech_balance[n] for n in mech])
    H_rows = [sum((e for (_, e) in eqs.flows[n]), sp.Integer(0)).xreplace(mc.sub) for n in hyd]
    C_rows = [r.xreplace(mc.sub) for (_, r) in eqs.residuals]
    row_names = [f"DOF {d!r}: force balance" for d in mc.dofs] + [f"node {n!r}: flow balance" for n in hyd] + \
                [f"component {c!r}: residual" for (c, _) in eqs.residuals]
    return R_rows + H_rows + C_rows, row_names, len(R_rows)


def _pins(rows: list, n_mech_rows: int, der_of: dict, pset: set, t):
    """Exact reduction 1 (*pins*): an equation in a single unknown, linearly, and otherwise t and parameters
    only (a tank: p = 0) is solved for it and substituted everywhere, its derivative too.  ``rows`` is
    updated in place; returns ({unknown: its value}, the indices of the rows left)."""
    import sympy as sp

    pins = {}
    changed = True
    live = list(range(len(rows)))
    while changed:
        changed = False
        for i in list(live):
            if i < n_mech_rows:
                continue
            fs = rows[i].free_symbols
            us = [s for s in fs if s in der_of and s not in pins]
            if len(us) != 1 or not (fs - {us[0]}) <= pset:
                continue
            x = us[0]
            c1 = sp.diff(rows[i], x)
            if c1.free_symbols & {x} or c1 == 0:
                continue
            val = sp.simplify(-rows[i].xreplace({x: 0}) / c1)
            pins[x] = val
            dsub = {x: val, der_of[x]: drop_delta(sp.diff(val, t))}
            live.remove(i)
            for j in live:
                if rows[j].has(x) or rows[j].has(der_of[x]):
                    rows[j] = rows[j].xreplace(dsub)
            changed = True
    return pins, live


def _explicit_outputs(rows: list, alg: list, drow: list, arow: list):
    """Exact reduction 2 (*outputs*): an algebraic unknown in exactly one algebraic equation, linearly
    (a tank's flow), influences nothing else: that equation leaves the system (``alg`` and ``arow`` are
    updated in place) and gives it explicitly.  Returns ({unknown: expression}, the order found)."""
    import sympy as sp

    outputs_only = {}
    order = []
    occurs: dict = {}                         # unknown -> the rows it appears in (rows do not change here)
    for i in drow + arow:
        for x in rows[i].free_symbols:
            occurs.setdefault(x, []).append(i)
    live = set(drow + arow)
    changed = True
    while changed:
        changed = False
        for z in list(alg):
            where_ = [i for i in occurs.get(z, []) if i in live]
            if len(where_) != 1 or where_[0] not in arow:
                continue
            i = where_[0]
            c1 = sp.diff(rows[i], z)
            if c1 == 0 or z in c1.free_symbols:
                continue
            outputs_only[z] = -rows[i].xreplace({z: 0}) / c1
            order.append(z)
            alg.remove(z)
            arow.remove(i)
            live.discard(i)
            changed = True
    return outputs_only, order


def _check_index_one(model, drow, arow, alg, n_d) -> None:
    """As many equations with a time derivative as differential states, as many algebraic ones as algebraic unknowns."""
    if len(drow) != n_d or len(arow) != len(alg):
        raise model.error(
            f"the time-domain equations are not of index 1: {len(drow)} equation(s) with a time derivative for {n_d} "
            f"differential state(s), {len(arow)} algebraic equation(s) for {len(alg)} algebraic unknown(s) "
            f"({', '.join(str(a) for a in alg) or 'none'}); check for a node whose pressure is fixed twice or not at all")


def _mass_form(model, t, rows, row_names, drow, dsyms, mc: _MechCoords, diff_states, alg, dsym_set):
    """(A, b, drow) of the rows with a derivative, A·ẏ_d + b = 0: A = ∂rows/∂ẏ_d (rows ordered so that a
    permuted diagonal A becomes diagonal), b = rows at ẏ_d = 0.  A may depend on parameters only, or, in its
    DOF block, on the DOF displacements (a configuration-dependent inertia); b must be free of derivatives."""
    from hpsnet.assembly.symbolic import jacobian, nonzeros, rows as by_row

    Erows = [rows[i] for i in drow]
    A = jacobian(Erows, dsyms)
    # order the rows so that a (permuted) diagonal A becomes diagonal: row k holds the derivative of state k
    Arows = by_row(A)
    nz = [sorted(Arows.get(i, {})) for i in range(A.shape[0])]
    if all(len(c) == 1 for c in nz) and sorted(c[0] for c in nz) == list(range(len(nz))):
        perm = sorted(range(len(nz)), key=lambda i: nz[i][0])
        Erows = [Erows[i] for i in perm]
        drow = [drow[i] for i in perm]
        A = jacobian(Erows, dsyms)
    zero_d = {d: 0 for d in dsyms}
    b = [e.xreplace(zero_d) for e in Erows]
    states = set(mc.u_syms) | set(mc.w_syms) | set(diff_states) | set(alg) | {t}
    mech_states = set(mc.u_syms)
    n_w = len(mc.w_syms)
    for (i, j), aij in nonzeros(A):
        dep = aij.free_symbols & states
        # a configuration-dependent inertia (rows and columns of the DOF accelerations, depending on the
        # displacements u only) is solved per call: A(y)·ẏ = −b (Problem)
        if dep and not (dep <= mech_states and i < n_w and j < n_w):
            raise model.error("a mass, capacitance or inductance depends on the state or on time: not supported by the time-domain solver")
    for i, e in enumerate(b):
        if e.free_symbols & dsym_set:
            raise model.error(f"{row_names[drow[i]]}: the equation is not linear in the time derivatives")
    return A, b, drow


class _Resolver:
    """An expression with the pinned unknowns and the explicit outputs substituted (outputs may
    reference each other: substituted until none is left)."""

    def __init__(self, pins, outputs_only, order):
        self.pins, self.outputs_only, self.order = pins, outputs_only, order

    def __call__(self, e):
        e = e.xreplace(self.pins)
        for _ in range(len(self.order) + 1):
            if not (e.free_symbols & set(self.outputs_only)):
                break
            e = e.xreplace(self.outputs_only)
        return e


def _namespace(model, fl, eqs: _Gathered, mc: _MechCoords, mech, hyd, resolve: _Resolver, sc):
    """(namespace, default columns) of the derived signals: parameters (``[parameters]`` names and
    ``component.param``), node and port potentials and velocities, variables, DOFs and their velocities,
    the reactions of single-node constraints (unless they need accelerations) and the scenario's signals."""
    # every parameter name (hpsnet.model.names: [parameters], component.param, a source's expression)
    ns = fl.allowed.as_dict()
    ns.pop("t", None)
    node_expr = {n: mc.node_x[n] for n in mech}
    for n in hyd:
        node_expr[n] = resolve(fl.node_syms[n][0])
    for n in model.nodes:
        ns[n] = node_expr[n]
        if n in mc.node_v:
            ns[n + ".v"] = mc.node_v[n]
    for (c, p), n in model.port_node.items():
        ns[f"{c}.{p}"] = node_expr[n]
        if n in mc.node_v:
            ns[f"{c}.{p}.v"] = mc.node_v[n]
    for v in eqs.variables:
        ns[v.name] = resolve(v)
    for d, u, w in zip(mc.dofs, mc.u_syms, mc.w_syms):
        ns[d] = u
        ns[d + ".v"] = w
    reactions = _reactions(model, eqs, mc, resolve, ns)
    columns = list(mc.dofs) + [d + ".v" for d in mc.dofs] + list(hyd) + reactions
    for sname, text in sc.signals.items():
        try:
            ns[sname] = parse_signal(text, ns, f"signals {sname!r}")
        except ModelError as exc:
            raise exc.located(file=model.file)
        columns.append(sname)
    return ns, columns


def _reactions(model, eqs: _Gathered, mc: _MechCoords, resolve: _Resolver, ns: dict) -> list:
    """The reaction flow of each single-node constraint (``component.torque`` / ``.force``: the other
    flows into its node), added to ``ns``; one that needs the accelerations is left out rather than lagged."""
    import sympy as sp

    a_set = set(mc.a_syms)
    reactions = []
    for cname, n in eqs.single_constraints:
        kind = model.node_kind[n]
        others = [e for (c, e) in eqs.flows[n] if c != cname]
        react = resolve(sum(others, sp.Integer(0)).xreplace(mc.sub))
        rname = f"{cname}.{kind.flow}"
        if react.free_symbols & a_set:
            continue
        ns[rname] = react
        reactions.append(rname)
    return reactions


def _state_kind(u, fl, hyd) -> str:
    """The kind of a differential hydraulic/variable state: ``hyd`` or ``var:<local name's letters>``."""
    if u in {fl.node_syms[n][0] for n in hyd}:
        return "hyd"
    local = u.name.split(".", 1)[1] if "." in u.name else u.name
    return "var:" + re.sub(r"[^A-Za-z_]", "", local)
