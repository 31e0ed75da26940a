"""Symbolic assembly of the mechanical network: M, C, K and the load vector.

From a loaded :class:`~hpsnet.model.model.Model`:

1. every component writes its equations (port flows, ideal constraints) in
   node symbols (x, v, a per node);
2. the node balances r(x, v, a, t) = Σ flows into components = 0 give the
   node-space matrices M_q = ∂r/∂a, C_q = ∂r/∂v, K_q = ∂r/∂x and the load
   F_q = −r(0, 0, 0, t) (flows marked ``linear=False`` -- friction -- are kept
   apart for the time domain);
3. ideal constraints (transformers, grounds, prescribed motion) G·x = g(t) are
   solved for as many node coordinates as they fix, preferring nodes without
   inertia (row reduction with massless columns first): x = T·u + x_p(t).
   Projecting with Tᵀ (d'Alembert: reactions do no virtual work) gives
   M = TᵀM_qT, C = TᵀC_qT, K = TᵀK_qT, F = Tᵀ(F_q − K_q x_p − C_q ẋ_p − M_q ẍ_p);
   A constraint that is NONLINEAR in the node potentials (a configuration-dependent transformer, e.g. a
   variable-ratio gear φ − G(x) = 0) is allowed when it is explicit in one node, ``a·x_j − f(others) = 0``
   with ``a`` free of potentials and ``x_j`` not in ``f``: ``x_j = f/a`` is substituted first (nodes
   without inertia preferred), then the linear path runs with that constraint linearised at x = 0 (node
   j pivoted first), and the exact ``x_j = f(X(u))/a`` replaces the linearisation in
   ``node_coords_exact`` (the time domain: velocities J(u)·u̇, accelerations J·ü + J̇·u̇).  M, C, K,
   ``node_coords`` and the contributions are then the linearisation at u = 0 (unloaded), so every linear
   analysis runs unchanged there; ``configuration`` holds the symbols of the linearisation about any
   static configuration (:func:`_configuration`, used by ``hpsnet modal --at``).  Models whose
   constraints are all linear take exactly the former path;
4. a remaining coordinate with no inertia (e.g. a node between two springs in
   series) is **condensed statically** when it carries only stiffness -- exact,
   since such a node has no dynamics of its own; if it carries damping,
   friction or a load it is **rejected** with a message naming the node,
   because condensing it would need a frequency-dependent element (the user
   should add a small inertia or remove the damper).

The remaining coordinates are the DOFs, each named after the inertia/mass
component on its node (``wheel``) or ``component.internal`` for an internal
node (``tyre_L.patch``), ordered as those components appear in the file.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hpsnet.core.errors import ModelError
from .flatten import flatten
from hpsnet.model.model import Model
from .symbolic import columns, jacobian, nonzeros, rows


@dataclass
class MechanicalSystem:
    model_name: str
    dofs: list[str]
    kinds: list[str]                 # "rot" / "trans" per DOF
    u: Any                           # sympy column of DOF coordinates
    ud: Any
    udd: Any
    M: Any
    C: Any
    K: Any
    F: Any                           # load vector (in t and parameters)
    params: list[Any]                # parameter symbols, in model order
    values: dict[str, float]         # parameter name -> SI value
    t: Any
    node_coords: dict[str, Any]      # node id -> expression in u (and t)
    contributions: dict[str, list[tuple[str, Any]]] = field(default_factory=dict)  # dof -> [(component, flow expr)]
    nonlinear: Any = None            # projected nonlinear flow vector (friction), in u, ud, t
    condensed: list[str] = field(default_factory=list)
    #: exact node coordinates X(u, t) when a configuration-dependent constraint was eliminated (else None:
    #: ``node_coords`` is exact); ``node_coords``, M, C, K are then the linearisation at u = 0 (unloaded)
    node_coords_exact: dict[str, Any] | None = None
    #: the symbols of the linearisation about a static configuration (see :func:`_configuration`), or None
    configuration: dict | None = None

    @property
    def configuration_dependent(self) -> bool:
        """True when a constraint is nonlinear in the node potentials (M, C, K depend on the configuration)."""
        return self.node_coords_exact is not None

    def symbol(self, name: str):
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)


def collect(model: Model):
    """The raw node-space data of the time-domain equations (from the flattening step):
    ``(t, psym, node_syms, flows, constraints)`` with ``flows[node] = [(component, expr, linear)]``
    and ``constraints = [(component, expr)]``."""
    fl = flatten(model)
    flows: dict[str, list] = {nid: [] for nid in model.nodes}
    constraints: list[tuple[str, Any]] = []
    for cname, rec in fl.context("time").items():
        for node, e, lin in rec.flows:
            flows[node].append((cname, e, lin))
        for c in rec.constraints:
            constraints.append((cname, c))
    return fl.t, fl.psym, fl.node_syms, flows, constraints


def assemble(model: Model) -> MechanicalSystem:
    """The mechanical system of ``model`` (derived once per model object)."""
    return flatten(model).memo("mechanics", lambda: _assemble(model))


def _assemble(model: Model) -> MechanicalSystem:
    """The pipeline from the flattened equations to the DOF matrices, stage by stage (module docstring)."""
    ns = _node_space(model)
    carrier = _inertia_carriers(model, ns)
    red = _eliminate_constraints(model, ns, carrier)
    Mu, Cu, Ku, Fu = _project(ns, red)
    names, mass_idx, cond_idx = _coordinate_names(model, ns, carrier, red.free)
    dof_order = sorted(mass_idx, key=lambda k: (ns.comp_order[carrier[ns.mech[red.free[k]]]], names[k]))
    u, ud, udd = (_dof_column(names, dof_order, tick) for tick in ("", "'", "''"))
    if cond_idx:
        _check_condensable(model, red, Mu, Cu, Fu, red.T.T * ns.nonlin_q, names, cond_idx)
        Mm, Cm, Kmm, Fm, Tfull = _condense(model, red, Mu, Cu, Ku, Fu, names, dof_order, cond_idx)
    else:
        Mm, Cm, Kmm = (X.extract(dof_order, dof_order) for X in (Mu, Cu, Ku))
        Fm = Fu.extract(dof_order, [0])
        Tfull = red.T * _selection(len(red.free), dof_order)
    sub, xq = _node_substitution(ns, Tfull, red, u, ud, udd)
    node_coords_exact, configuration = None, None
    if red.explicit:
        for k in cond_idx:
            _check_condensed_exact(model, ns.mech[red.free[k]], ns.mech, ns.X, red.explicit, ns.flows, ns.node_syms)
        node_coords_exact, configuration = _configuration(
            model, ns.mech, ns.X, ns.V, ns.A, ns.t, ns.r, ns.Mq, ns.Cq, ns.Kq, red.explicit, red.offsets, list(u), xq,
            Tfull * u + red.xp_static)
    return MechanicalSystem(
        model_name=model.name,
        dofs=[s.name for s in u],
        kinds=[model.node_kind[ns.mech[red.free[k]]].name for k in dof_order],
        u=u, ud=ud, udd=udd,
        M=Mm, C=Cm, K=Kmm, F=Fm,
        params=[ns.psym[n] for n in model.symbols],
        values=dict(model.symbols),
        t=ns.t,
        node_coords={n: xq[i] for i, n in enumerate(ns.mech)},
        contributions=_contributions(ns, Tfull, sub, u),
        nonlinear=Tfull.T * ns.nonlin_q.xreplace(sub),
        condensed=[names[k] for k in cond_idx],
        node_coords_exact=node_coords_exact,
        configuration=configuration,
    )


# --------------------------------------------------------------------------- the stages of _assemble
@dataclass
class _NodeSpace:
    """The mechanical node-space equations: node potentials X, V, A (one per mechanical node, in model
    order), the balances r of the linear flows, M_q = ∂r/∂A, C_q = ∂r/∂V, K_q = ∂r/∂X at rest, the load
    F_q = −r(0), the nonlinear (friction) flows, and the raw flows and constraints they came from."""

    t: Any
    psym: dict
    node_syms: dict
    flows: dict              # node -> [(component, expr, linear)]
    constraints: list        # [(component, expr)]
    mech: list               # mechanical node ids
    X: Any
    V: Any
    A: Any
    r: Any
    Mq: Any
    Cq: Any
    Kq: Any
    Fq: Any
    nonlin_q: Any
    comp_order: dict         # component -> its position in the file


def _node_space(model: Model) -> _NodeSpace:
    """The node balances of the mechanical subsystem alone, from the flattening step (:func:`collect`):
    non-mechanical potentials (pressures) and component internal variables are set to zero -- the
    hydraulic forces are external loads (thesis 4.2)."""
    import sympy as sp

    t, psym, node_syms, flows, constraints = collect(model)
    mech = [nid for nid in model.nodes if model.node_kind[nid].mechanical]
    if not mech:
        raise model.error("the model has no mechanical node, hence no degree of freedom")
    X = sp.Matrix([node_syms[n][0] for n in mech])
    V = sp.Matrix([node_syms[n][1] for n in mech])
    A = sp.Matrix([node_syms[n][2] for n in mech])
    zero = {s: 0 for s in list(X) + list(V) + list(A)}
    mech_set = set(X) | set(V) | set(A) | set(psym.values()) | {t}
    r = sp.Matrix([sum((e for (_, e, lin) in flows[n] if lin), sp.Integer(0)) for n in mech])
    others = {s: 0 for e in r for s in e.free_symbols if s not in mech_set}
    if others:
        r = r.xreplace(others)
    nonlin_q = sp.Matrix([sum((e for (_, e, lin) in flows[n] if not lin), sp.Integer(0)) for n in mech])
    return _NodeSpace(t, psym, node_syms, flows, constraints, mech, X, V, A, r,
                      Mq=jacobian(r, list(A)).xreplace(zero), Cq=jacobian(r, list(V)).xreplace(zero),
                      Kq=jacobian(r, list(X)).xreplace(zero), Fq=-r.xreplace(zero), nonlin_q=nonlin_q,
                      comp_order={c: i for i, c in enumerate(model.components)})


def _inertia_carriers(model: Model, ns: _NodeSpace) -> dict[str, str]:
    """{node: the component that gives it inertia} (the first linear flow in its acceleration)."""
    import sympy as sp

    carrier: dict[str, str] = {}
    for i, n in enumerate(ns.mech):
        if ns.Mq[i, i] != 0:
            for cname, e, lin in ns.flows[n]:
                if lin and sp.diff(e, ns.node_syms[n][2]) != 0:
                    carrier[n] = cname
                    break
    if not carrier:
        raise model.error("the model has no inertia or mass, hence no degree of freedom")
    return carrier


@dataclass
class _Reduction:
    """The constraint elimination x = T·u + x_p(t): ``free`` the node indices kept as coordinates (their
    order is the columns of T), ``xp`` the prescribed part (``xp_static`` with the prescribed motions'
    offsets left free), ``xpd`` its time derivative, ``offsets`` / ``explicit`` the data of the
    configuration-dependent constraints (empty when all are linear)."""

    T: Any
    xp: Any
    xp_static: Any
    xpd: Any
    free: list
    offsets: list
    explicit: list


def _eliminate_constraints(model: Model, ns: _NodeSpace, carrier: dict) -> _Reduction:
    """Solve the ideal constraints among mechanical nodes for as many node coordinates as they fix:
    configuration-dependent ones explicit in one node first (:func:`_explicit_eliminations`, ``carrier``
    updated), then row reduction of the linear (or linearised) system with massless nodes pivoted first."""
    cons = [(c, e) for (c, e) in ns.constraints if e.free_symbols & set(ns.X)]
    for c, e in ns.constraints:
        if not (e.free_symbols & set(ns.X)):
            raise model.error(f"a constraint of component {c!r} involves no mechanical node: {e}")
    # configuration-dependent (nonlinear) constraints explicit in one node, a*x_j - f(others) = 0:
    # x_j = f/a is substituted first; their linearisation at x = 0 takes part in the linear path below
    # (node j pivoted first), and x_j = f(x(u))/a exactly replaces it in the node coordinates afterwards
    offsets: list = []
    explicit: list = []
    if any(_is_nonlinear(e, ns.X) for (_, e) in cons):
        cons, offsets = _offset_prescribed(cons, ns.t)
        cons, explicit = _explicit_eliminations(model, cons, ns.X, ns.mech, carrier, ns.t)
    perm = _pivot_order(ns, carrier, explicit)
    R, piv, pivots = _row_reduce(model, ns, cons, perm, explicit) if cons else (None, (), [])
    free = sorted(i for i in perm if i not in pivots)
    T, xp = _coordinate_map(len(ns.mech), free, perm, R, piv)
    xp_static = xp
    if offsets:          # the prescribed motions' offsets exist for the static configuration only (see _configuration)
        xp = xp.xreplace({o: 0 for o in offsets})
    return _Reduction(T, xp, xp_static, xp.diff(ns.t), free, offsets, explicit)


def _pivot_order(ns: _NodeSpace, carrier: dict, explicit: list) -> list[int]:
    """The column order of the row reduction: nodes eliminated by a configuration-dependent constraint,
    then massless nodes, then nodes with inertia (the last component in the file first)."""
    massless = [i for i, n in enumerate(ns.mech) if n not in carrier]
    massive = sorted((i for i, n in enumerate(ns.mech) if n in carrier), key=lambda i: -ns.comp_order[carrier[ns.mech[i]]])
    perm = massless + massive
    if explicit:
        first = [j for (_, j, _) in explicit]
        perm = first + [i for i in perm if i not in first]
    return perm


def _row_reduce(model: Model, ns: _NodeSpace, cons: list, perm: list, explicit: list):
    """Reduced row echelon form of [G | g0] (G = ∂constraints/∂X, columns in ``perm`` order, g0 the
    inhomogeneous part): ``(R, pivot columns, pivot node indices)``; contradictory constraints are an error."""
    import sympy as sp

    X = ns.X
    G = jacobian([e for (_, e) in cons], list(X))
    if any(g.free_symbols & (set(X) | set(ns.V) | set(ns.A)) for _, g in nonzeros(G)):
        raise model.error("nonlinear constraints are not supported in linear analysis")
    g0 = sp.Matrix([-e.xreplace({s: 0 for s in X}) for (_, e) in cons])
    aug = G[:, perm].row_join(g0)
    # entries are parameter products (1, -N, -l): no simplification needed, and it is the slow part
    R, piv = aug.rref(simplify=False, iszerofunc=lambda e: e == 0 if not e.is_number else bool(e.is_zero))
    R = R.applyfunc(sp.cancel)
    if len(perm) in piv:
        raise model.error("the constraints (grounds, transformers, prescribed motions) contradict each other")
    pivots = [perm[p] for p in piv]
    if explicit and any(perm.index(j) not in piv for (_, j, _) in explicit):  # pragma: no cover - j is pivoted first
        raise model.error("internal: a node eliminated by a configuration-dependent constraint is no pivot")
    return R, piv, pivots


def _coordinate_map(n_all: int, free: list, perm: list, R, piv):
    """(T, x_p) of x = T·u + x_p: a free node is its own coordinate, a pivot node follows from its row of R
    (read by its non-zeros)."""
    import sympy as sp

    T = sp.zeros(n_all, len(free))
    xp = sp.zeros(n_all, 1)
    for k, i in enumerate(free):
        T[i, k] = 1
    if not piv:
        return T, xp
    col_of = {j: k for k, j in enumerate(free)}         # free node -> its column of T
    Rrows = rows(R)
    for row, pcol in enumerate(piv):
        i = perm[pcol]
        for c, coef in Rrows.get(row, {}).items():
            k = col_of.get(perm[c]) if c < len(perm) else None
            if k is not None:
                T[i, k] = -coef
        xp[i] = R[row, len(perm)]
    return T, xp


def _project(ns: _NodeSpace, red: _Reduction):
    """(M_u, C_u, K_u, F_u) on the free coordinates: Tᵀ(·)T, and the load with the prescribed motion's
    reactions F_u = Tᵀ(F_q − K_q x_p − C_q ẋ_p − M_q ẍ_p) (d'Alembert)."""
    T, xp, xpd = red.T, red.xp, red.xpd
    Fu = T.T * (ns.Fq - ns.Kq * xp - ns.Cq * xpd - ns.Mq * xpd.diff(ns.t))
    return T.T * ns.Mq * T, T.T * ns.Cq * T, T.T * ns.Kq * T, Fu


def _coordinate_names(model: Model, ns: _NodeSpace, carrier: dict, free: list):
    """(names, indices with inertia, massless indices to condense) of the free coordinates: a coordinate
    is named after the inertia/mass on its node (``component.internal`` for an internal node), else the node."""
    names, mass_idx, cond_idx = [], [], []
    for k, i in enumerate(free):
        n = ns.mech[i]
        if n in carrier:
            cname = carrier[n]
            comp = model.components[cname]
            internal = [iname for iname in comp.internal if model.port_node[(cname, iname)] == n]
            names.append(f"{cname}.{internal[0]}" if internal else cname)
            mass_idx.append(k)
        else:
            names.append(n)
            cond_idx.append(k)
    if not mass_idx:
        raise model.error("every inertia is fixed by constraints: the model has no degree of freedom")
    return names, mass_idx, cond_idx


def _dof_column(names: list, dof_order: list, tick: str):
    """The sympy column of DOF symbols (``tick``: "" for u, "'" for u̇, "''" for ü)."""
    import sympy as sp

    return sp.Matrix([sp.Symbol(names[k] + tick) for k in dof_order])


def _selection(n_free: int, m_sel: list):
    """The 0/1 matrix that takes the DOFs ``m_sel`` into the free coordinates."""
    import sympy as sp

    Ts = sp.zeros(n_free, len(m_sel))
    for a, k in enumerate(m_sel):
        Ts[k, a] = 1
    return Ts


def _check_condensable(model: Model, red: _Reduction, Mu, Cu, Fu, Tn, names: list, cond_idx: list) -> None:
    """A massless coordinate may be condensed only when it carries stiffness alone: inertial coupling,
    damping, a load or friction (``Tn`` = the projected nonlinear flows) on it is an error naming the node."""
    m_rows, m_cols, c_rows = rows(Mu), columns(Mu), rows(Cu)
    for k in cond_idx:
        if m_rows.get(k) or m_cols.get(k):
            raise model.error(f"node {names[k]!r} has no inertia of its own but is coupled inertially", where=f"node {names[k]!r}")
        if c_rows.get(k):
            raise model.error(
                f"node {names[k]!r} (ports {_ports_text(model, names[k])}) has no inertia but carries damping; "
                "hpsnet condenses massless nodes only when they carry stiffness alone -- add an Inertia/Mass there or remove the damper",
                where=f"node {names[k]!r}",
            )
        if Fu[k] != 0:
            raise model.error(f"node {names[k]!r} (ports {_ports_text(model, names[k])}) has no inertia but carries a load; put the source on a node with inertia", where=f"node {names[k]!r}")
    for k in cond_idx:
        if Tn[k] != 0:
            raise model.error(f"node {names[k]!r} (ports {_ports_text(model, names[k])}) has no inertia but carries friction; add an Inertia/Mass there", where=f"node {names[k]!r}")


def _condense(model: Model, red: _Reduction, Mu, Cu, Ku, Fu, names: list, m_sel: list, s: list):
    """Static condensation of the massless coordinates ``s`` (stiffness only, exact):
    K = K_mm − K_ms K_ss⁻¹ K_sm and u_s = −K_ss⁻¹ K_sm u_m.  Returns (M, C, K, F, T_full) on the DOFs
    ``m_sel``, T_full mapping the DOFs to every node coordinate."""
    import sympy as sp

    Kss = Ku.extract(s, s)
    if Kss.det() == 0:
        raise model.error(f"node(s) {', '.join(repr(names[k]) for k in s)} have no inertia and are held by no stiffness (floating)", where=f"node {names[s[0]]!r}")
    Kms = Ku.extract(m_sel, s)
    Ksm = Ku.extract(s, m_sel)
    Kss_inv = Kss.inv()
    Kmm = Ku.extract(m_sel, m_sel) - Kms * Kss_inv * Ksm
    Mm = Mu.extract(m_sel, m_sel)
    Cm = Cu.extract(m_sel, m_sel)
    Fm = Fu.extract(m_sel, [0])
    Ts = _selection(len(red.free), m_sel)
    cond = -Kss_inv * Ksm
    for (a, b), e in nonzeros(cond):
        Ts[s[a], b] = e
    Tfull = red.T * Ts
    return Mm, Cm, Kmm.applyfunc(sp.cancel), Fm, Tfull


def _node_substitution(ns: _NodeSpace, Tfull, red: _Reduction, u, ud, udd):
    """({node x, v, a symbol: its expression in the DOFs and t}, the node coordinates x_q = T_full·u + x_p)."""
    xq = Tfull * u + red.xp
    vq = Tfull * ud + red.xpd
    aq = Tfull * udd + red.xpd.diff(ns.t)
    sub = {}
    for i, n in enumerate(ns.mech):
        sub[ns.node_syms[n][0]] = xq[i]
        sub[ns.node_syms[n][1]] = vq[i]
        sub[ns.node_syms[n][2]] = aq[i]
    return sub, xq


def _contributions(ns: _NodeSpace, Tfull, sub: dict, u) -> dict[str, list]:
    """{DOF: [(component, its projected flow expression)]}: each component's flows, in the DOFs,
    projected with T_fullᵀ by the non-zeros of T_full's rows (a component touches a few nodes)."""
    import sympy as sp

    contributions: dict[str, list] = {nm.name: [] for nm in u}
    per_comp: dict[str, dict] = {}
    for i, n in enumerate(ns.mech):
        for cname, e, lin in ns.flows[n]:
            vec = per_comp.setdefault(cname, {})
            vec[i] = vec.get(i, sp.Integer(0)) + e
    Trows = rows(Tfull)
    for cname, vec in per_comp.items():
        terms: dict[int, list] = {}
        for i, e in vec.items():
            ei = e.xreplace(sub)
            for a, coef in Trows.get(i, {}).items():
                terms.setdefault(a, []).append(coef * ei)
        for a in sorted(terms):
            pa = sp.Add(*terms[a])
            if pa != 0:
                contributions[u[a].name].append((cname, pa))
    return contributions


def _ports_text(model: Model, nid: str) -> str:
    return ", ".join(f"{c}.{p}" for c, p in model.nodes.get(nid, []))


# --------------------------------------------------------------------------- configuration-dependent constraints
def _is_nonlinear(e, X) -> bool:
    """True when the constraint expression ``e`` is nonlinear in the node potentials ``X``."""
    import sympy as sp

    xs = set(X)
    return any(sp.diff(e, x).free_symbols & xs for x in e.free_symbols & xs)


def _offset_prescribed(cons, t):
    """Each time-dependent constraint (a prescribed motion) gets an offset symbol ``e + s_k``: the offsets
    are free in the static configuration (the source takes up the position that relaxes its springs) and zero
    everywhere else."""
    import sympy as sp

    out, offsets = [], []
    for c, e in cons:
        if t in e.free_symbols:
            o = sp.Symbol(f"{c}@offset{len(offsets)}")
            offsets.append(o)
            e = e + o
        out.append((c, e))
    return out, offsets


def _explicit_eliminations(model, cons, X, mech, carrier, t):
    """Eliminate the nonlinear constraints that are explicit in one node, ``a·x_j − f(others) = 0`` (``a``
    free of node potentials, ``x_j`` not in ``f``), preferring nodes without inertia.  Returns the remaining
    constraints -- the linear ones, with ``x_j`` substituted, plus each eliminated constraint linearised at
    x = 0 -- and ``[(component, j, f_j)]`` with ``x_j = f_j`` exactly (``f_j`` free of eliminated nodes)."""
    import sympy as sp

    xs = list(X)
    done: list = []
    cons = list(cons)
    while True:
        k = next((k for k, (_, e) in enumerate(cons) if _is_nonlinear(e, xs)), None)
        if k is None:
            break
        cname, e = cons.pop(k)
        cand = []
        for j, xj in enumerate(xs):
            if xj not in e.free_symbols:
                continue
            a = sp.diff(e, xj)
            if a == 0 or a.free_symbols & set(xs):
                continue
            cand.append((mech[j] in carrier, j, a))
        if not cand:
            raise model.error(
                f"the constraint of component {cname!r} is nonlinear in the node potentials and explicit in no node "
                "(a*x_j - f(other potentials) = 0 with a constant): not supported", where=f"component {cname!r}")
        cand.sort(key=lambda c: (c[0], c[1]))
        _, j, a = cand[0]
        fj = -e.xreplace({xs[j]: 0}) / a
        sub = {xs[j]: fj}
        cons = [(c, ee.xreplace(sub)) for (c, ee) in cons]
        done = [(c, jj, ff.xreplace(sub)) for (c, jj, ff) in done]
        done.append((cname, j, fj))
        # inertia on the eliminated node is carried by the nodes it follows: name their DOFs after it
        if mech[j] in carrier:
            for i, xi in enumerate(xs):
                if xi in fj.free_symbols and mech[i] not in carrier:
                    carrier[mech[i]] = carrier[mech[j]]
    zero = {x: 0 for x in xs}
    lin = []
    for cname, j, fj in done:
        f0 = fj.xreplace(zero)
        if f0 != 0 and not (f0.free_symbols - {t}):      # a numeric offset (G(0) of a table is 0): drop an exact 0
            try:
                if float(f0.evalf()) == 0.0:
                    f0 = sp.Integer(0)
            except (TypeError, ValueError):
                pass
        row = xs[j] - f0
        for x in fj.free_symbols & set(xs):
            row -= sp.diff(fj, x).xreplace(zero) * x
        lin.append((cname, row))
    return cons + lin, done


def _check_condensed_exact(model, node, mech, X, explicit, flows, node_syms):
    """A massless node condensed statically must not take part in a configuration-dependent constraint
    (its condensation, linear, would not be exact)."""
    xk = node_syms[node][0]
    elim = {X[j] for (_, j, _) in explicit}
    for cname, j, fj in explicit:
        touches = xk in fj.free_symbols or any(e.free_symbols & elim for (_, e, _) in flows[node])
        if touches:
            raise model.error(
                f"node {node!r} (ports {_ports_text(model, node)}) has no inertia and is coupled to the configuration-"
                f"dependent constraint of component {cname!r}; add an Inertia/Mass there", where=f"node {node!r}")


def _configuration(model, mech, X, V, A, t, r, Mq, Cq, Kq, explicit, offsets, u, xq, xq_static):
    """Exact node coordinates and the symbols of the linearisation about a static configuration.

    ``X(u)``: the linear path's coordinates with each eliminated node replaced by ``f_j(X(u))``.  With the
    prescribed motions' offsets ``s`` free, the static node forces ``ρ = r(X(u, s), 0, 0, t=0)`` (linear flows,
    loads at t = 0) and ``J = ∂X/∂u``: the static equations are ``Jᵀρ = 0`` (one per DOF) and
    ``(∂X/∂s)ᵀρ = 0`` (the sources relax their springs); about a static point, ``M = JᵀM_qJ``,
    ``C = JᵀC_qJ`` and ``K = ∂(Jᵀρ)/∂u = JᵀK_qJ + Σ_k (∂J/∂u_k)ᵀρ`` -- the last term is the geometric
    stiffness of the static load (``K_el = JᵀK_qJ`` is kept to report it)."""
    import sympy as sp

    idx = {j: f for (_, j, f) in explicit}
    elim = {X[j] for j in idx}

    def exact(xv):
        lin = {X[i]: xv[i] for i in range(len(mech)) if X[i] not in elim}
        out = list(xv)
        for j, f in idx.items():
            out[j] = f.xreplace(lin)
        return sp.Matrix(out)

    Xe = exact(xq)
    Xs = exact(xq_static)
    node_coords_exact = {n: Xe[i] for i, n in enumerate(mech)}
    J = jacobian(list(Xs), u)
    Js = jacobian(list(Xs), offsets) if offsets else sp.zeros(len(mech), 0)
    sub = {X[i]: Xs[i] for i in range(len(mech))}
    sub.update({v: 0 for v in V})
    sub.update({a: 0 for a in A})
    sub[t] = 0
    rho = r.xreplace(sub)
    R = J.T * rho
    static = list(R) + list(Js.T * rho)
    q = list(u) + list(offsets)
    cfg = {
        "u": list(u), "offsets": list(offsets), "q": q,
        "static": sp.Matrix(static), "static_jac": jacobian(static, q),
        "M": J.T * Mq * J, "C": J.T * Cq * J, "K": jacobian(list(R), list(u)), "K_el": J.T * Kq * J,
        "X": Xs, "components": [c for (c, _, _) in explicit],
    }
    return node_coords_exact, cfg
