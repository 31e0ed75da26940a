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
from dataclasses import dataclass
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
    import sympy as sp

    from hpsnet.assembly.flatten import flatten
    from hpsnet.assembly.symbolic import jacobian

    fl = flatten(model)
    t, psym, node_syms = fl.t, fl.psym, fl.node_syms
    flows = {nid: [] for nid in model.nodes}
    residuals, variables, var_owner = [], [], {}
    single_constraints = []   # (component, node) of constraints on one mechanical node
    for cname, rec in fl.context("time").items():
        for node, e, _linear in rec.flows:
            flows[node].append((cname, e))
        for r in rec.residuals:
            residuals.append((cname, r))
        for v in rec.variables:
            variables.append(v)
            var_owner[v] = cname
        for nodes in rec.constraint_nodes:
            if len(nodes) == 1:
                single_constraints.append((cname, nodes[0]))

    mech = [n for n in model.nodes if model.node_kind[n].mechanical]
    hyd = [n for n in model.nodes if not model.node_kind[n].mechanical]
    sub = {}
    u_syms, w_syms, a_syms, dofs, kinds = [], [], [], [], []
    R_rows = []
    node_x, node_v = {}, {}
    if mech:
        from hpsnet.assembly.mechanics import assemble

        sysm = assemble(model)
        dofs = list(sysm.dofs)
        kinds = list(sysm.kinds)
        u_syms = list(sysm.u)
        a_syms = list(sysm.udd)
        w_syms = [sp.Symbol(d + ".v") for d in dofs]
        ud_to_w = dict(zip(sysm.ud, w_syms))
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
        for i, n in enumerate(mech):
            sub[node_syms[n][0]] = xq[i]
            sub[node_syms[n][1]] = vq[i]
            sub[node_syms[n][2]] = aq[i]
            node_x[n] = xq[i]
            node_v[n] = vq[i]
        del ud_to_w
    hyd_x = {node_syms[n][0] for n in hyd}
    var_set = set(variables)
    for n in hyd:
        a = node_syms[n][2]
        for cname, e in flows[n]:
            if a in e.free_symbols:
                raise model.error("a hydraulic flow depends on the second derivative of a pressure", where=f"component {cname!r}")
    # mechanical rows
    mech_balance = {}
    for n in mech:
        mech_balance[n] = sum((e for (_, e) in flows[n]), sp.Integer(0)).xreplace(sub)
    if mech:
        for cn in sysm.condensed:
            if mech_balance[cn].free_symbols & (hyd_x | var_set):
                raise model.error(f"node {cn!r} has no inertia but carries a hydraulic force; add an Inertia/Mass there", where=f"node {cn!r}")
        rvec = sp.Matrix([mech_balance[n] for n in mech])
        R = Tfull.T * rvec
        R_rows = [R[i] for i in range(R.shape[0])]
    # hydraulic rows
    H_rows = [sum((e for (_, e) in flows[n]), sp.Integer(0)).xreplace(sub) for n in hyd]
    C_rows = [r.xreplace(sub) for (_, r) in residuals]
    rows = R_rows + H_rows + C_rows
    row_names = [f"DOF {d!r}: force balance" for d in dofs] + [f"node {n!r}: flow balance" for n in hyd] + \
                [f"component {c!r}: residual" for (c, _) in residuals]

    unknowns = [node_syms[n][0] for n in hyd] + variables
    der_of = {}
    for n in hyd:
        der_of[node_syms[n][0]] = node_syms[n][1]
    for v in variables:
        der_of[v] = sp.Symbol(v.name + "'")
    pset = set(psym.values()) | {t}

    # ---- pins: single-unknown linear equations in t and parameters only
    pins = {}
    changed = True
    live = list(range(len(rows)))
    while changed:
        changed = False
        for i in list(live):
            if i < len(R_rows):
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
    unknowns = [u for u in unknowns if u not in pins]
    dset = {der_of[u] for u in unknowns}
    diff_states = [u for u in unknowns if any(der_of[u] in rows[i].free_symbols for i in live)]
    alg = [u for u in unknowns if u not in set(diff_states)]
    a_set = set(a_syms)
    drow = [i for i in live if rows[i].free_symbols & (dset | a_set)]
    arow = [i for i in live if i not in set(drow)]
    # ---- outputs: algebraic unknowns in exactly one algebraic equation, linearly
    outputs_only = {}
    order = []
    changed = True
    while changed:
        changed = False
        for z in list(alg):
            where_ = [i for i in drow + arow if z in rows[i].free_symbols]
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
            changed = True
    n_d = len(w_syms) + len(diff_states)
    if len(drow) != n_d or len(arow) != len(alg):
        raise model.error(
            f"the time-domain equations are not of index 1: {len(drow)} equation(s) with a time derivative for {n_d} "
            f"differential state(s), {len(arow)} algebraic equation(s) for {len(alg)} algebraic unknown(s) "
            f"({', '.join(str(a) for a in alg) or 'none'}); check for a node whose pressure is fixed twice or not at all")
    dsyms = list(a_syms) + [der_of[u] for u in diff_states]
    Erows = [rows[i] for i in drow]
    A = jacobian(Erows, dsyms)
    # order the rows so that a (permuted) diagonal A becomes diagonal: row k holds the derivative of state k
    nz = [[j for j in range(A.shape[1]) if A[i, j] != 0] for i in range(A.shape[0])]
    if all(len(c) == 1 for c in nz) and sorted(c[0] for c in nz) == list(range(len(nz))):
        perm = sorted(range(len(nz)), key=lambda i: nz[i][0])
        Erows = [Erows[i] for i in perm]
        drow = [drow[i] for i in perm]
        A = jacobian(Erows, dsyms)
    zero_d = {d: 0 for d in dsyms}
    b = [e.xreplace(zero_d) for e in Erows]
    states = set(u_syms) | set(w_syms) | set(diff_states) | set(alg) | {t}
    mech_states = set(u_syms)
    for i, e in enumerate(A.tolist()):
        for j, aij in enumerate(e):
            dep = aij.free_symbols & states
            # a configuration-dependent inertia (rows and columns of the DOF accelerations, depending on the
            # displacements u only) is solved per call: A(y)·ẏ = −b (Problem)
            if dep and not (dep <= mech_states and i < len(w_syms) and j < len(w_syms)):
                raise model.error("a mass, capacitance or inductance depends on the state or on time: not supported by the time-domain solver")
    for i, e in enumerate(b):
        if e.free_symbols & (dset | a_set):
            raise model.error(f"{row_names[drow[i]]}: the equation is not linear in the time derivatives")
    g = [rows[i] for i in arow]

    # ---- output namespace
    def full(e):
        e = e.xreplace(pins)
        # outputs may reference each other: substitute until none left
        for _ in range(len(order) + 1):
            if not (e.free_symbols & set(outputs_only)):
                break
            e = e.xreplace(outputs_only)
        return e

    for z in list(outputs_only):
        outputs_only[z] = full(outputs_only[z])
    # every parameter name (hpsnet.model.names: [parameters], component.param, a source's expression)
    ns = fl.allowed.as_dict()
    ns.pop("t", None)
    node_expr = {}
    for n in mech:
        node_expr[n] = node_x[n]
    for n in hyd:
        node_expr[n] = full(node_syms[n][0])
    for n in model.nodes:
        ns[n] = node_expr[n]
        if n in node_v:
            ns[n + ".v"] = node_v[n]
    for (c, p), n in model.port_node.items():
        ns[f"{c}.{p}"] = node_expr[n]
        if n in node_v:
            ns[f"{c}.{p}.v"] = node_v[n]
    for v in variables:
        ns[v.name] = full(v)
    for d, u, w in zip(dofs, u_syms, w_syms):
        ns[d] = u
        ns[d + ".v"] = w
    reactions = []
    for cname, n in single_constraints:
        kind = model.node_kind[n]
        others = [e for (c, e) in flows[n] if c != cname]
        react = sum(others, sp.Integer(0)).xreplace(sub)
        react = full(react)
        rname = f"{cname}.{kind.flow}"
        if react.free_symbols & a_set:
            # the reaction needs the accelerations: leave it out rather than lag it
            continue
        ns[rname] = react
        reactions.append(rname)
    columns = list(dofs) + [d + ".v" for d in dofs] + list(hyd) + reactions
    for sname, text in sc.signals.items():
        where = f"signals {sname!r}"
        try:
            ns[sname] = parse_signal(text, ns, where)
        except ModelError as exc:
            raise exc.located(file=model.file)
        columns.append(sname)
    y = list(u_syms) + list(w_syms) + list(diff_states)
    skinds = [k for k in kinds] + [k + ".v" for k in kinds]
    for u in diff_states:
        if u in hyd_x:
            skinds.append("hyd")
        else:
            local = u.name.split(".", 1)[1] if "." in u.name else u.name
            skinds.append("var:" + re.sub(r"[^A-Za-z_]", "", local))
    return TimeSymbolic(params=[psym[n] for n in model.symbols], t=t, y=y, z=alg, n_mech=len(u_syms), dofs=dofs,
                        dof_kinds=kinds, dsyms=dsyms, A=A, b=b, g=g, state_kinds=skinds, namespace=ns, columns=columns,
                        outputs_only=outputs_only)
