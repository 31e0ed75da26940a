"""Time-domain simulation of the whole nonlinear network (SPEC §7, issue 4).

Residual generation
-------------------
Every component writes its ``equations`` (time domain: nothing frozen, friction
flows ``linear=False`` included).  From the same symbols as the other analyses:

1. **Mechanics.**  The ideal constraints are eliminated exactly as in
   :func:`hpsnet.mechanics.assemble` (it is called and its node coordinates
   reused): every mechanical node potential is ``x = T·u + x_p(t)``, its
   velocity ``T·u̇ + ẋ_p`` and acceleration ``T·ü + ẍ_p``; a prescribed motion
   (a ``SpeedSource``) lives in ``x_p(t)``.  The node balances (all flows,
   hydraulic forces and friction included) projected with ``Tᵀ`` give one
   equation per DOF.  The states are the DOF displacements ``u`` and
   velocities ``w = u̇``.  A massless node that ``assemble`` condenses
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
   capacitances, inductances) and ``g(t, y, z) = 0`` (the rest).  When there
   are no algebraic unknowns left this is the explicit ODE
   ``ẏ = f(t, y; p)``.  Otherwise (a junction without capacitance, e.g. a
   valve fed straight from a pump, thesis Fig. 3.10) the system is treated as
   a semi-explicit **index-1 DAE**: at every right-hand-side call ``g = 0`` is
   solved for ``z`` by Newton's method (analytic ``∂g/∂z``, warm-started,
   converged to round-off), and the outer solver gets the exact
   implicit-function Jacobian ``df/dy = −A⁻¹(b_y − b_z g_z⁻¹ g_y)``.
   A singular ``g_z`` (index > 1) is reported, not patched.

The right-hand side, the algebraic residual, their sparse Jacobian blocks
(scipy CSC, pattern from the symbols) and the output signals are generated
with common-subexpression elimination (:mod:`hpsnet.codegen`) and cached
(:mod:`hpsnet.cache`, keyed by the model text, the code version and the
scenario).  The framework never names a component.

Integration
-----------
Default ``Rodas``: hpsnet's own RODAS4 (Hairer-Wanner; linearly implicit, L-stable,
stiffly accurate, order 4(3), continuous extension of order 3), used when the system is
an explicit ODE with diagonal A (no algebraic unknowns) -- else it falls back to Radau.
It runs on the split ``f = L·y + r(t, y_S)`` (:func:`_fast_kernels`): the constant part of
the analytic Jacobian is the matrix L, the state-dependent remainder r touches a few
states only (hps_typical: 11 rows, 12 states), so an evaluation is one dense matvec and
one small plain-float kernel (≈ 15 µs vs 68 µs for the former numpy-scalar b(·) on this
machine).  The exact Jacobian (constant entries once, ≈ 20 varying ones per step) and
∂f/∂t are generated; the LU of (1/(hγ))·I − J is a LAPACK band factorisation in the
reverse-Cuthill-McKee order of the Jacobian pattern (half-bandwidths 10 for 105
states).  Dense output is evaluated once at the end for the whole sample grid.
Measured (hps_typical ``rate_3``, 2 s, 2-core machine): what limits the step is the
phase accuracy of the model's own lightly damped oscillations, not the kHz pipe modes
(L-stability damps them) nor the ripple.  With a speed STEP the undamped 137 Hz column
mode rang at ±3 rad/s for the whole run (99 % of the error estimate; 12.8k steps, ≈ 5 s);
with the scenarios' 0.1 s speed ramp it is not excited: 4.1k steps, ≈ 1.3 s at the
default rtol 1e-5 (≈ 300 µs per step).
The scipy solvers stay selectable (``method``): ``Radau`` with the sparse analytic
Jacobian (the former default: ≈ 49 s for the same run), ``BDF``, ``LSODA``.
Output is sampled on a uniform grid (``sample_rate``, default 20 kHz).

Scenarios (model file)
----------------------
``[scenarios.NAME]`` keys::

    t_end       = 2.0                          # s, > 0 (required)
    description = "..."
    set         = { "pump.speed_rpm" = "1200 rpm", "driver.tau" = "ramp(0, 0.8, 2, 4)",
                    "K_B" = "100 N*m/rad" }    # component.param or model parameter:
                                               # a quantity, a number (SI) or an expression of t
    outputs     = ["rack", "twist_angle"]      # columns of the result (default: all)
    rtol = 1e-5 ; atol = 1e-9                  # atol: one number for every state (default: rtol x per-state scales)
    sample_rate = 20000                        # Hz, output grid
    method      = "Rodas"                      # Rodas (default) | Radau | BDF | LSODA
    max_step    = 1e-3                         # s (default: none)
    start       = "steady"                     # "steady": hydraulic states at their steady state at t = 0
                                               # with the mechanics at rest; "rest": every state zero
    initial     = { "rack" = 0.001, "rack.v" = 0.0 }   # initial values of named states
    plot        = [["steering_wheel", "pinion"], ["twist_angle"]]   # panels of --plot

    [scenarios.NAME.replace.driver]            # swap a component for this scenario (same ports):
    type  = "rotational.SpeedSource"           # e.g. the driver's torque source for a speed input
    omega = "3"

Derived signals: ``[analysis.signals]`` (model-wide) and
``[scenarios.NAME.signals]`` (per scenario, adding to / replacing the
model-wide ones), ``name = "expression"``.  Names usable in an expression:
``t``; model parameters (``K_B``) and component parameters
(``cylinder.piston_area``); DOF names (``rack``, ``tyre_L.patch``) and their
velocities (``rack.v``); any port ``component.port`` (its node's angle,
displacement or pressure; ``component.port.v`` for a mechanical velocity);
hydraulic node ids; component variables (``tank.q``); reactions of
single-node constraints (``wheel_input.torque``, ``body.force``); signals
defined before.  Example (``hps_typical``)::

    [analysis.signals]
    twist_angle = "valve.spool - valve.sleeve"
    boost_force = "A_p*(cylinder.A - cylinder.B)"
    cylinder_pressure = "cylinder.A"
"""
from __future__ import annotations

import copy
import difflib
import hashlib
import json
import math
import re
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import cache
from .codegen import GeneratedFunctions
from .errors import ModelError

SCENARIO_KEYS = ("t_end", "description", "set", "replace", "outputs", "rtol", "atol", "sample_rate", "method", "max_step",
                 "start", "initial", "signals", "plot")
METHODS = ("BDF", "Radau", "LSODA")          # the scipy.integrate solvers
SOLVERS = ("Rodas",) + METHODS               # every accepted ``method`` (Rodas: hpsnet's own, the default)
DEFAULT_SAMPLE_RATE = 20000.0
DEFAULT_RTOL = 1e-5
#: typical magnitudes per state kind, used for the default absolute tolerances (atol_i = rtol·scale_i)
_KIND_SCALE = {"rot": 1e-2, "rot.v": 1e-1, "trans": 1e-4, "trans.v": 1e-3, "hyd": 1e5}


class IntegrationError(ModelError):
    """The integration failed (step size underflow, non-finite state, inner solve)."""

    def __init__(self, message, *, file=None, where=None, t_reached=None, state=None, partial=None):
        super().__init__(message, file=file, where=where)
        self.t_reached = t_reached
        self.state = state
        self.partial = partial


def _suggest(name, options):
    close = difflib.get_close_matches(name, list(options), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


# =========================================================================== scenarios
@dataclass
class Scenario:
    name: str
    t_end: float
    description: str = ""
    set: dict = field(default_factory=dict)
    outputs: list | None = None
    rtol: float = DEFAULT_RTOL
    atol: float | None = None
    sample_rate: float = DEFAULT_SAMPLE_RATE
    method: str = "Rodas"
    max_step: float = math.inf
    start: str = "steady"
    initial: dict = field(default_factory=dict)
    signals: dict = field(default_factory=dict)     # merged: model-wide then scenario
    plot: list | None = None
    replace: dict = field(default_factory=dict)     # component name -> replacement component table

    def structure_key(self) -> str:
        """What the derivation depends on (beyond the model text)."""
        d = {"set": self.set, "signals": self.signals, "outputs": self.outputs, "replace": self.replace}
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:12]


def _model_signals(raw) -> dict:
    out = {}
    an = raw.get("analysis", {})
    if isinstance(an, dict) and isinstance(an.get("signals"), dict):
        out.update(an["signals"])
    if isinstance(raw.get("signals"), dict):   # accepted too, should the loader allow a [signals] section
        out.update(raw["signals"])
    return out


def scenario_names(raw) -> list[str]:
    sc = raw.get("scenarios", {})
    return [k for k, v in sc.items() if isinstance(v, dict)] if isinstance(sc, dict) else []


def read_scenario(raw: dict, name: str | None, file: str | None = None, *, t_end: float | None = None) -> Scenario:
    """Validate ``[scenarios.NAME]`` (``name=None``: an empty default scenario, t_end required)."""
    names = scenario_names(raw)
    if name is None:
        tab = {}
        name = "default"
        where = "simulation"
    else:
        if name not in names:
            hint = _suggest(name, names)
            raise ModelError(f"unknown scenario {name!r}{hint}; scenarios: {', '.join(names) or 'none (add [scenarios.NAME])'}",
                             file=file, where="--scenario")
        tab = raw["scenarios"][name]
        where = f"[scenarios.{name}]"
    for k in tab:
        if k not in SCENARIO_KEYS:
            raise ModelError(f"unknown key {k!r}{_suggest(k, SCENARIO_KEYS)}; keys: {', '.join(SCENARIO_KEYS)}", file=file, where=where)

    def num(key, default, *, positive=True):
        v = tab.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ModelError(f"{key} must be a number, got {v!r}", file=file, where=f"{where} {key}")
        v = float(v)
        if positive and not v > 0:
            raise ModelError(f"{key} must be > 0, got {v:g}", file=file, where=f"{where} {key}")
        return v

    if t_end is None:
        if "t_end" not in tab:
            raise ModelError("t_end is missing (the simulated time in s)", file=file, where=where)
        te = num("t_end", None)
    else:
        if not (isinstance(t_end, (int, float)) and t_end > 0):
            raise ModelError(f"t_end must be > 0, got {t_end:g}", file=file, where="--t-end")
        te = float(t_end)
        if "t_end" in tab:
            num("t_end", None)
    sc = Scenario(name=name, t_end=te, description=str(tab.get("description", "")))
    sset = tab.get("set", {})
    if not isinstance(sset, dict):
        raise ModelError("set must be a table { \"component.param\" = value, ... }", file=file, where=f"{where} set")
    sc.set = dict(sset)
    rep = tab.get("replace", {})
    if not isinstance(rep, dict) or not all(isinstance(v, dict) and "type" in v for v in rep.values()):
        raise ModelError("replace must be a table of component tables: [scenarios.NAME.replace.COMPONENT] type = ...",
                         file=file, where=f"{where} replace")
    for cname in rep:
        if cname not in (raw.get("components") or {}):
            raise ModelError(f"replace: no component {cname!r} in the model{_suggest(cname, list(raw.get('components') or {}))}",
                             file=file, where=f"{where} replace")
    sc.replace = {k: dict(v) for k, v in rep.items()}
    outs = tab.get("outputs")
    if outs is not None:
        if not isinstance(outs, list) or not all(isinstance(o, str) for o in outs):
            raise ModelError("outputs must be a list of signal names", file=file, where=f"{where} outputs")
        sc.outputs = list(outs)
    sc.rtol = num("rtol", DEFAULT_RTOL)
    if "atol" in tab:
        sc.atol = num("atol", None)
    sc.sample_rate = num("sample_rate", DEFAULT_SAMPLE_RATE)
    sc.max_step = num("max_step", math.inf)
    m = tab.get("method", "Rodas")
    if m not in SOLVERS:
        raise ModelError(f"method must be one of {', '.join(SOLVERS)}, got {m!r}", file=file, where=f"{where} method")
    sc.method = m
    st = tab.get("start", "steady")
    if st not in ("steady", "rest"):
        raise ModelError(f"start must be 'steady' or 'rest', got {st!r}", file=file, where=f"{where} start")
    sc.start = st
    ini = tab.get("initial", {})
    if not isinstance(ini, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in ini.values()):
        raise ModelError("initial must be a table { \"state\" = number (SI), ... }", file=file, where=f"{where} initial")
    sc.initial = {k: float(v) for k, v in ini.items()}
    sigs = _model_signals(raw)
    own = tab.get("signals", {})
    if not isinstance(own, dict):
        raise ModelError("signals must be a table { name = \"expression\" }", file=file, where=f"{where} signals")
    sigs.update(own)
    for k, v in sigs.items():
        if not isinstance(v, str):
            raise ModelError(f"signal {k!r} must be an expression (a string), got {v!r}", file=file, where=f"signals {k!r}")
        if not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", k):
            raise ModelError(f"signal name {k!r} is not an identifier", file=file, where=f"signals {k!r}")
    sc.signals = sigs
    plot = tab.get("plot")
    if plot is not None:
        if not (isinstance(plot, list) and all(isinstance(p, list) and all(isinstance(s, str) for s in p) for p in plot)):
            raise ModelError("plot must be a list of panels, each a list of signal names", file=file, where=f"{where} plot")
        sc.plot = plot
    return sc


def apply_set(model, sc: Scenario):
    """A copy of ``model`` with the scenario's ``set`` overrides applied (validated)."""
    from .model import ParamValue
    from .units import to_si

    m = copy.copy(model)
    m.components = {k: copy.copy(c) for k, c in model.components.items()}
    for c in m.components.values():
        c.values = dict(c.values)
    m.params = {k: dict(v) for k, v in model.params.items()}
    m.symbols = dict(model.symbols)
    m.symbol_units = dict(model.symbol_units)
    base = f"[scenarios.{sc.name}] set"
    allowed_expr = None
    for key, val in sc.set.items():
        where = f"{base} {key!r}"
        if isinstance(val, bool) or not isinstance(val, (int, float, str)):
            raise ModelError(f"expected a quantity, a number (SI) or an expression of t, got {val!r}", file=model.file, where=where)
        if "." not in key:
            if key not in m.symbols:
                raise ModelError(f"unknown parameter {key!r}{_suggest(key, m.symbols)}; give component.param or a model parameter",
                                 file=model.file, where=where)
            unit = m.symbol_units.get(key, "")
            v = float(val) if not isinstance(val, str) else to_si(val, unit, what=where)
            m.symbols[key] = v
            for cname, pvs in m.params.items():
                for pname, pv in pvs.items():
                    if pv.symbol == key:
                        m.components[cname].values[pname] = v
            continue
        cname, _, pname = key.partition(".")
        if cname not in m.components:
            raise ModelError(f"unknown component {cname!r}{_suggest(cname, m.components)}", file=model.file, where=where)
        comp = m.components[cname]
        spec = comp.parameters.get(pname)
        if spec is None:
            raise ModelError(f"component {cname!r} ({comp.type_name()}) has no parameter {pname!r}{_suggest(pname, comp.parameters)}; "
                             f"parameters: {', '.join(comp.parameters) or 'none'}", file=model.file, where=where)
        value = None
        if isinstance(val, (int, float)):
            value = float(val)
        elif not spec.expression:
            try:
                value = to_si(val, spec.unit, what=where)
            except ModelError:
                value = None   # not a quantity: an expression of t
        if value is not None and not spec.expression:
            if spec.positive and not value > 0:
                raise ModelError(f"must be positive, got {value:g} {spec.unit}", file=model.file, where=where)
            if spec.nonnegative and value < 0:
                raise ModelError(f"must not be negative, got {value:g} {spec.unit}", file=model.file, where=where)
            sym = f"{cname}.{pname}"
            m.symbols[sym] = value
            m.symbol_units[sym] = spec.unit
            m.params[cname][pname] = ParamValue(sym, value)
            comp.values[pname] = value
            for bad, msg in type(comp).validate({k: v for k, v in comp.values.items()}):
                raise ModelError(msg, file=model.file, where=f"{where} (component {cname!r}: parameter {bad!r})")
            continue
        text = repr(value) if value is not None else str(val)
        if allowed_expr is None:
            import sympy as sp

            allowed_expr = {n: sp.Symbol(n) for n in m.symbols}
            allowed_expr["t"] = sp.Symbol("t")
        from .mechanics import _parse_expression

        _parse_expression(text, allowed_expr, where).__class__  # validate now, with the scenario named
        m.params[cname][pname] = ParamValue(None, None, text)
        comp.values[pname] = None
    return m


# =========================================================================== symbolic derivation
_DOTTED = re.compile(r"(?<![\w.])([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)+)")


def parse_signal(text: str, namespace: dict, where: str):
    """Parse ``text`` with names from ``namespace`` (name -> sympy expression)."""
    import sympy as sp

    from .mechanics import _parse_expression

    holders, back = {}, {}

    def rep(mo):
        name = mo.group(1)
        if name not in holders:
            holders[name] = f"__n{len(holders)}"
            back[holders[name]] = name
        return holders[name]

    if not isinstance(text, str):
        raise ModelError(f"expected an expression (string), got {text!r}", where=where)
    t2 = _DOTTED.sub(rep, text)
    plain = set(re.findall(r"(?<![\w.])([A-Za-z_]\w*)", t2))
    allowed = {"t": sp.Symbol("t")}
    for h in holders.values():
        allowed[h] = sp.Symbol(h)
    for n in plain:
        if n in namespace:
            allowed[n] = sp.Symbol(n)
    try:
        expr = _parse_expression(t2, allowed, where)
    except ModelError as exc:
        msg = exc.message
        for h, n in back.items():
            msg = msg.replace(h, n)
        mo = re.search(r"unknown name\(s\) ([^;]+)", msg)
        if mo:
            first = mo.group(1).split(",")[0].strip()
            msg = msg.replace(mo.group(0), mo.group(0) + _suggest(first, namespace), 1)
        msg = re.sub(r"; allowed: t and the model parameters", "; names: t, parameters, DOFs (and NAME.v), ports (component.port), "
                     "node ids, component variables, reactions, earlier signals", msg)
        raise ModelError(msg.replace(t2, text), where=where) from None
    unknown = [back.get(s.name, s.name) for s in expr.free_symbols if back.get(s.name, s.name) not in namespace and s.name != "t"]
    if unknown:
        close = "".join(_suggest(u, namespace) for u in unknown[:1])
        raise ModelError(f"expression {text!r} uses unknown name(s) {', '.join(sorted(unknown))}{close}", where=where)
    sub = {}
    for s in expr.free_symbols:
        n = back.get(s.name, s.name)
        if n != "t":
            sub[s] = namespace[n]
    return expr.xreplace(sub)


def _drop_delta(e):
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
    A: Any                   # sympy Matrix n_d x n_d (parameters only)
    b: list                  # n_d expressions
    g: list                  # n_a expressions
    state_kinds: list        # per y: "rot", "rot.v", "trans", "trans.v", "hyd", "var:<prefix>"
    namespace: dict          # name -> expression in (t, p, y, z)
    columns: list            # default output column names
    outputs_only: dict       # solved algebraic unknowns -> explicit expression


def derive(model, sc: Scenario) -> TimeSymbolic:
    import sympy as sp

    from .mechanics import jacobian, run_equations

    t = sp.Symbol("t")
    psym = {name: sp.Symbol(name) for name in model.symbols}
    allowed = dict(psym)
    allowed["t"] = t
    node_syms = {nid: (sp.Symbol(nid), sp.Symbol(nid + "'"), sp.Symbol(nid + "''")) for nid in model.nodes}
    flows = {nid: [] for nid in model.nodes}
    residuals, variables, var_owner = [], [], {}
    single_constraints = []   # (component, node) of constraints on one mechanical node
    for cname, comp in model.components.items():
        eq = run_equations(model, cname, psym, allowed, node_syms, t)
        for ft in eq.flows:
            flows[ft.node].append((cname, sp.sympify(ft.expr)))
        for r in eq.residuals:
            residuals.append((cname, sp.sympify(r)))
        for v in eq.variables:
            variables.append(v)
            var_owner[v] = cname
        if len(eq.residuals) != len(eq.variables):
            raise model.error(f"equations declare {len(eq.variables)} internal variable(s) but {len(eq.residuals)} residual(s)",
                              where=f"component {cname!r}")
        for c in eq.constraints:
            ns = [n for n in set(eq.nodes.values()) if node_syms[n][0] in sp.sympify(c).free_symbols]
            if len(ns) == 1:
                single_constraints.append((cname, ns[0]))

    mech = [n for n in model.nodes if model.node_kind[n].mechanical]
    hyd = [n for n in model.nodes if not model.node_kind[n].mechanical]
    sub = {}
    u_syms, w_syms, a_syms, dofs, kinds = [], [], [], [], []
    R_rows = []
    node_x, node_v = {}, {}
    if mech:
        from .mechanics import assemble

        sysm = assemble(model)
        dofs = list(sysm.dofs)
        kinds = list(sysm.kinds)
        u_syms = list(sysm.u)
        a_syms = list(sysm.udd)
        w_syms = [sp.Symbol(d + ".v") for d in dofs]
        ud_to_w = dict(zip(sysm.ud, w_syms))
        xq = sp.Matrix([sysm.node_coords[n] for n in mech])
        Tfull = jacobian(list(xq), u_syms)
        xp = xq - Tfull * sp.Matrix(u_syms)
        xpd = xp.diff(t).applyfunc(_drop_delta)
        xpdd = xpd.diff(t).applyfunc(_drop_delta)
        vq = Tfull * sp.Matrix(w_syms) + xpd
        aq = Tfull * sp.Matrix(a_syms) + xpdd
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
            dsub = {x: val, der_of[x]: _drop_delta(sp.diff(val, t))}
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
    for e in A:
        if e.free_symbols & states:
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
    ns = {}
    for name, p in psym.items():
        ns[name] = p
    for cname, pvs in model.params.items():
        for pname, pv in pvs.items():
            key = f"{cname}.{pname}"
            if pv.symbol is not None:
                ns.setdefault(key, psym[pv.symbol])
            elif pv.value is not None:
                ns.setdefault(key, sp.Float(pv.value))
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


# =========================================================================== compiled form
def _sparse_entries(rows_exprs, syms):
    """[(i, j, ∂row_i/∂sym_j)] of the structurally non-zero entries."""
    import sympy as sp

    idx = {s: j for j, s in enumerate(syms)}
    out = []
    for i, e in enumerate(rows_exprs):
        for s in sorted(e.free_symbols & set(idx), key=lambda s: idx[s]):
            d = sp.diff(e, s)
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
    _fns: dict = field(default_factory=dict, repr=False, compare=False)

    def param_vector(self, values: dict | None = None) -> np.ndarray:
        p = self.values.copy()
        for k, v in (values or {}).items():
            try:
                p[self.params.index(k)] = float(v)
            except ValueError:
                raise ModelError(f"unknown parameter {k!r}{_suggest(k, self.params)}", file=self.file) from None
        return p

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

    def problem(self, p=None) -> "Problem":
        return Problem(self, self.values if p is None else np.asarray(p, float))


class Problem:
    """The numeric right-hand side and Jacobian at one parameter vector."""

    def __init__(self, ct: CompiledTime, p: np.ndarray):
        import scipy.sparse as sps

        self.ct = ct
        self.p = p
        self.n = len(ct.states)
        self.nm = ct.n_mech
        self.na = len(ct.algebraic)
        self._b = ct._fn("td_b")
        self._jac = ct._fn("td_jac")
        if self.na:
            self._g = ct._fn("td_g")
        self._pl = [float(v) for v in p]
        A = ct._sparse("A", ct._fn("td_A")(self._pl)[0])
        nd = self.n - self.nm
        if A.shape != (nd, nd):  # pragma: no cover - guarded at derivation
            raise ModelError("internal: A has the wrong shape")
        if ct.a_diagonal:
            dg = A.diagonal()
            if np.any(dg == 0):
                raise ModelError("a zero mass, capacitance or inductance at these parameter values", file=ct.file)
            self.Ainv = sps.diags(1.0 / dg).tocsc()
            self._dinv = 1.0 / dg
        else:
            Ad = A.toarray()
            if np.linalg.matrix_rank(Ad) < nd:
                raise ModelError("the mass/capacitance matrix is singular at these parameter values", file=ct.file)
            Ai = np.linalg.inv(Ad)
            Ai[np.abs(Ai) < 1e-300] = 0.0
            self.Ainv = sps.csc_matrix(Ai)
            self._dinv = None
        self.z = np.zeros(self.na)
        self.nfev = 0
        self.njev = 0
        self.nnewton = 0
        top = sps.hstack([sps.csc_matrix((self.nm, self.nm)), sps.identity(self.nm, format="csc"),
                          sps.csc_matrix((self.nm, self.n - 2 * self.nm))]) if self.nm else None
        self._top = top
        # fast path (explicit ODE, diagonal A): hoisted plain-float kernels, see _fast_kernels
        self.fast = "td_fk" in ct.sources and not self.na
        if self.fast:
            pt = ct.patterns
            self._fk = ct._fn("td_fk")(self._pl)
            self._jk = ct._fn("td_jk")(self._pl)
            self._jc = ct._fn("td_jc")(self._pl)(())[0]
            self._jrows = np.concatenate([pt["f_y_const"][0], pt["f_y_var"][0]])
            self._jcols = np.concatenate([pt["f_y_const"][1], pt["f_y_var"][1]])
            self._L = np.zeros((self.n, self.n))
            self._L[pt["f_y_const"]] = self._jc
            self._rrows = pt["f_r"]
            self._ftrows = pt["f_t"]
            self._S = pt["f_S"]

    # -- fast path: f = L·y + r(t, y_S), its Jacobian entries and ∂f/∂t --------------------
    def f_fast(self, t, y):
        """f(t, y) (NaNs outside a function's domain)."""
        self.nfev += 1
        f = self._L @ y
        try:
            r = self._fk([float(t)] + y[self._S].tolist())[0]
        except (ValueError, OverflowError, ZeroDivisionError):
            return np.full(self.n, np.nan)
        f[self._rrows] += r
        return f

    def jac_entries(self, t, y):
        """(values aligned with ``(_jrows, _jcols)``, ∂f/∂t as a dense vector)."""
        self.njev += 1
        jv, ftv = self._jk([float(t)] + y[self._S].tolist())
        ft = np.zeros(self.n)
        ft[self._ftrows] = ftv
        return np.concatenate([self._jc, jv]), ft

    # -- the algebraic part -------------------------------------------------------
    def solve_z(self, t, y, z0=None):
        if not self.na:
            return self.z
        z = (self.z if z0 is None else z0).copy()
        args_head = self._pl + [float(t)] + y.tolist()
        for it in range(50):
            g, gz = self._g(args_head + z.tolist())
            g = g[:, 0]
            Gz = self.ct._sparse("g_z", gz).toarray()
            self.nnewton += 1
            try:
                dz = np.linalg.solve(Gz, -g)
            except np.linalg.LinAlgError:
                raise _InnerFailure(t, "the algebraic equations are singular (index > 1) at this state") from None
            lam = 1.0
            g0 = np.linalg.norm(g)
            while True:
                zn = z + lam * dz
                try:
                    gn = self._g(args_head + zn.tolist())[0][:, 0]
                except (ValueError, OverflowError, ZeroDivisionError):
                    gn = np.full(self.na, np.nan)
                if np.all(np.isfinite(gn)) and (np.linalg.norm(gn) <= (1 - 1e-4 * lam) * g0 or lam < 1e-3):
                    break
                lam *= 0.5
                if lam < 1e-8:
                    break
            z = zn
            if np.all(np.abs(lam * dz) <= 1e-12 * np.maximum(np.abs(z), 1.0) + 1e-300) or np.linalg.norm(gn) == 0:
                self.z = z
                return z
        if np.all(np.isfinite(z)) and np.linalg.norm(gn) <= 1e-9 * max(1.0, g0):
            self.z = z
            return z
        raise _InnerFailure(t, f"the algebraic equations did not converge (unknowns {', '.join(self.ct.algebraic)})")

    # -- f and its Jacobian ---------------------------------------------------------
    def rhs(self, t, y):
        if self.fast:
            return self.f_fast(t, y)
        self.nfev += 1
        try:
            z = self.solve_z(t, y)
            b = self._b(self._pl + [float(t)] + y.tolist() + z.tolist())[0][:, 0]
        except (ValueError, OverflowError, ZeroDivisionError):
            return np.full(self.n, np.nan)   # outside the domain of a function: the solver retries a smaller step
        if self._dinv is not None:
            fd = -self._dinv * b
        else:
            fd = -(self.Ainv @ b)
        return np.concatenate([y[self.nm:2 * self.nm], fd])

    def jac(self, t, y):
        import scipy.sparse as sps

        self.njev += 1
        z = self.solve_z(t, y)
        by, bz, gy, gz = self._jac(self._pl + [float(t)] + y.tolist() + z.tolist())
        Jb = self.ct._sparse("b_y", by)
        if self.na:
            Bz = self.ct._sparse("b_z", bz)
            Gy = self.ct._sparse("g_y", gy)
            Gz = self.ct._sparse("g_z", gz).toarray()
            dzdy = -np.linalg.solve(Gz, Gy.toarray())
            Jb = Jb + sps.csc_matrix(Bz @ dzdy)
        bottom = -(self.Ainv @ Jb)
        if self._top is not None:
            return sps.vstack([self._top, bottom]).tocsc()
        return sps.csc_matrix(bottom)

    def outputs(self, t, Y, Z=None):
        """Columns at sample times ``t`` (1-D) for states ``Y`` (n_states, n_t)."""
        t = np.atleast_1d(np.asarray(t, float))
        nt = t.shape[0]
        Z = np.zeros((self.na, nt)) if Z is None else Z
        args = np.vstack([np.repeat(self.p[:, None], nt, axis=1), Y, Z]) if (len(self.p) + len(Y) + len(Z)) else np.zeros((0, nt))
        out = self.ct._fn("td_out")(args, t)[0]
        return out.reshape(nt, -1).T


# =========================================================================== Rosenbrock integrator
# RODAS4 (Hairer & Wanner, Solving ODEs II, sec. VI.4; coefficients of their rodas.f, METH = 1):
# 6 stages, order 4 with an embedded order-3 solution, stiffly accurate and L-stable, with
# a continuous extension of order 3.  Linearly implicit: one LU of (1/(hγ))·I − J per step,
# no Newton iteration -- which suits a system whose Jacobian is exact and cheap.
_RO_G = 0.25
_RO_C = (0.0, 0.386, 0.21, 0.63, 1.0, 1.0)
_RO_D = (0.25, -0.1043, 0.1035, -0.3620000000000023e-01)
_RO_A = ((), (1.544,), (0.9466785280815826, 0.2557011698983284),
         (3.314825187068521, 2.896124015972201, 0.9986419139977817),
         (1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950))
_RO_CC = ((), (-5.6688,), (-2.430093356833875, -0.2063599157091915),
          (-0.1073529058151375, -9.594562251023355, -20.47028614809616),
          (7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160),
          (8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136, -6.058818238834054))
_RO_D2 = (10.12623508344586, -7.487995877610167, -34.80091861555747, -7.992771707568823, 1.025137723295662)
_RO_D3 = (-0.6762803392801253, 6.087714651680015, 16.43084320892478, 24.76722511418386, -6.594389125716872)


class _FastODE:
    """``f = L·y + r(t, y_S)`` of a :class:`Problem` in a bandwidth-reducing state order.

    The order is the reverse Cuthill-McKee permutation of the Jacobian pattern (fixed at
    derivation); the integrator works in it throughout, so the LU of ``(1/(hγ))·I − J``
    is a LAPACK band factorisation (hps_typical: 105 states, half-bandwidths ≈ 10) and no
    per-solve permutation is needed.  Dense LU when the band would not pay.
    """

    def __init__(self, prob: "Problem"):
        import scipy.sparse as sps
        from scipy.linalg import lapack
        from scipy.sparse.csgraph import reverse_cuthill_mckee

        n = prob.n
        self.prob, self.n = prob, n
        rows, cols = prob._jrows, prob._jcols
        pat = sps.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n)).tocsr()
        pat = (pat + pat.T + sps.identity(n, format="csr")).tocsr()
        perm = np.asarray(reverse_cuthill_mckee(pat, symmetric_mode=True), dtype=np.int64)
        ip = np.empty(n, np.int64)
        ip[perm] = np.arange(n)
        self.perm, self.iperm = perm, ip
        self.L = np.ascontiguousarray(prob._L[np.ix_(perm, perm)])
        self.S = ip[prob._S]
        self.rrows = ip[prob._rrows]
        self.ftrows = ip[prob._ftrows]
        pr, pc = ip[rows], ip[cols]
        kl = int(max(0, np.max(pr - pc))) if rows.size else 0
        ku = int(max(0, np.max(pc - pr))) if rows.size else 0
        self.banded = (2 * kl + ku + 1) * 2 < n
        self._jc = prob._jc
        self._fk, self._jk = prob._fk, prob._jk
        if self.banded:
            ld = 2 * kl + ku + 1
            self.kl, self.ku, self.ld = kl, ku, ld
            self.pos = (kl + ku + pr - pc) + pc * ld          # flat index in the column-major (ld, n) band array
            self._diag = slice(kl + ku, None, ld)               # the diagonal's flat positions
            self._trf, self._trs = lapack.dgbtrf, lapack.dgbtrs
        else:
            self.pos = pc * n + pr                              # column-major dense
            self._diag = slice(None, None, n + 1)
            self._trf, self._trs = lapack.dgetrf, lapack.dgetrs
        nc = self._jc.size
        self._pos_c, self._pos_v = self.pos[:nc], self.pos[nc:]
        self._template = np.zeros((self.ld if self.banded else n) * n)
        self._template[self._pos_c] = -self._jc
        self._njv = None

    def f(self, t, y, out=None):
        """f(t, y), into ``out`` (a contiguous float vector) when given; NaNs outside a function's domain."""
        self.prob.nfev += 1
        out = np.dot(self.L, y, out=out)
        try:
            r = self._fk([float(t)] + y[self.S].tolist())[0]
        except (ValueError, OverflowError, ZeroDivisionError):
            out.fill(np.nan)
            return out
        out[self.rrows] += r
        return out

    def jac(self, t, y):
        """Store J(t, y) (entries) and return ∂f/∂t."""
        self.prob.njev += 1
        try:
            jv, ftv = self._jk([float(t)] + y[self.S].tolist())
        except (ValueError, OverflowError, ZeroDivisionError):
            jv = np.full(self.prob._jrows.size - self._jc.size, np.nan)
            ftv = np.full(self.ftrows.size, np.nan)
        self._njv = -jv
        ft = np.zeros(self.n)
        ft[self.ftrows] = ftv
        return ft

    def factor(self, fac):
        """LU of fac·I − J; False if singular."""
        n = self.n
        buf = self._template.copy()
        buf[self._pos_v] = self._njv
        buf[self._diag] += fac
        if self.banded:
            lu, piv, info = self._trf(buf.reshape(n, self.ld).T, self.kl, self.ku, overwrite_ab=1)
        else:
            lu, piv, info = self._trf(buf.reshape(n, n).T, overwrite_a=1)
        self._lu, self._piv = lu, piv
        return info == 0

    def solve(self, b):
        """x with (fac·I − J)·x = b, overwriting ``b`` (a contiguous float vector) and returning it."""
        if self.banded:     # positional (trans, n, ldab, ldb, overwrite_b): cheaper than keywords
            x = self._trs(self._lu, self.kl, self.ku, b, self._piv, 0, self.n, self.ld, self.n, 1)[0]
        else:
            x = self._trs(self._lu, self._piv, b, overwrite_b=1)[0]
        if x is not b:            # LAPACK wrote a copy (not expected for a contiguous float vector)
            b[...] = x
        return b


def _rodas_coefficients():
    """RODAS4's tables as arrays, for one small matrix product per stage combination.

    ``a[i]``: the weights of K_0..K_{i-1} in stage i's argument;
    ``CC7`` (6, 7) and ``D7`` (6, 7): stage i (1..3) adds ``(CC7[i]/h + h·D7[i]) @ K`` to
    its right-hand side, K being (7, n) with the stages in rows 0..5 and ∂f/∂t in row 6 (the
    weights of K_i..K_5 are zero); stages 4 and 5 add ``(CC7[i, :i]/h) @ K[:i]``;
    ``d23`` (2, 5): the dense-output coefficients d2, d3 of K_0..K_4.
    """
    a = [np.array(r) for r in _RO_A]
    CC7 = np.zeros((6, 7))
    D7 = np.zeros((6, 7))
    for i in range(1, 6):
        CC7[i, :i] = _RO_CC[i]
    D7[:4, 6] = _RO_D
    return a, CC7, D7, np.array([_RO_D2, _RO_D3])


class _SegmentStore:
    """The accepted steps of :func:`_rodas` in arrays that grow by doubling.

    ``Y`` holds the states at the step boundaries (row 0 the initial state), so step k runs
    from ``Y[k]`` to ``Y[k + 1]``; ``D`` holds its dense-output vectors (d2, d3).
    """

    def __init__(self, y0, cap=256):
        n = y0.size
        cap = max(1, int(cap))
        self.k = 0
        self.T = np.empty(cap)
        self.H = np.empty(cap)
        self.Y = np.empty((cap + 1, n))
        self.D = np.empty((cap, 2, n))
        self.Y[0] = y0

    def next_d(self):
        """The (2, n) row for the next step's (d2, d3), doubling the arrays when full."""
        k = self.k
        if k == self.T.size:
            for name in ("T", "H", "Y", "D"):
                old = getattr(self, name)
                new = np.empty((old.shape[0] + k,) + old.shape[1:])
                new[:old.shape[0]] = old
                setattr(self, name, new)
        return self.D[k]

    def push(self, t, h, ynew):
        """Record step k = (t, h, Y[k] -> ynew), after its ``next_d()`` row is filled."""
        k = self.k
        self.T[k] = t
        self.H[k] = h
        self.Y[k + 1] = ynew
        self.k = k + 1

    def segments(self):
        """(t_old, h, y_old, y_new, d2, d3), one row per accepted step."""
        k = self.k
        return self.T[:k], self.H[:k], self.Y[:k], self.Y[1:k + 1], self.D[:k, 0], self.D[:k, 1]


def _rodas(ode: _FastODE, y0, t_end, rtol, atol, max_step, progress=None, wall0=None):
    """Integrate with RODAS4 on [0, t_end]; returns (steps, failure, t_last, y_last, segments).

    ``segments``: arrays with one row per accepted step (t_old, h, y_old, y_new, d2, d3) for
    the continuous extension y(t_old + s·h) = y_old·(1−s) + s·(y_new + (1−s)·(d2 + s·d3)).
    Step control as rodas.f: error = RMS of the embedded difference over
    atol + rtol·max(|y|, |y_new|), h_new = h/max(1/6, min(5, err^¼/0.9)), with
    Gustafsson's predictive controller; a non-finite stage rejects the step (h/5).

    ``ode`` needs ``n``, ``f(t, y, out)``, ``jac(t, y)`` (-> ∂f/∂t), ``factor(fac)`` and an
    in-place ``solve(b)`` (see :class:`_FastODE`).  Each stage is evaluated into its row of
    ``K`` with preallocated work vectors.
    """
    n = ode.n
    y = np.array(y0, float)
    atol = np.ascontiguousarray(atol, float)
    rtol = np.array(float(rtol))          # 0-d: an array operand is cheaper than a Python float
    t = 0.0
    C, D = _RO_C, _RO_D
    a, CC7, D7, d23 = _rodas_coefficients()
    CI = np.empty((6, 7))
    hmax = min(max_step, t_end)
    h = min(1e-5, hmax)
    K = np.zeros((7, n))                  # stages 0..5, ∂f/∂t in row 6
    Kst = K[:6]
    K0, K4, K5 = K[0], K[4], K[5]
    ya = np.empty(n)                      # a stage's argument
    tmp = np.empty(n)
    absy, absn = np.abs(y), np.empty(n)   # |y| and |y_new|
    sk = np.empty(n)
    store = _SegmentStore(y)
    steps = 0
    failure = None
    reject = False
    h_acc, err_acc, n_acc = h, 1.0, 0
    next_report = 0.1
    wall0 = _time.perf_counter() if wall0 is None else wall0
    f0 = ode.f(t, y)
    ft = ode.jac(t, y)
    last = False
    while True:
        if not reject:
            if t + 1.0001 * h >= t_end:
                h = t_end - t
                last = True
        if h <= 1e-14 * max(t, 1e-3):
            failure = (t, f"step size underflow (h = {h:.3g} s)", y)
            break
        if not ode.factor(1.0 / (h * _RO_G)):
            h *= 0.5
            reject, last = True, False
            continue
        ih = 1.0 / h
        K[6] = ft
        np.multiply(CC7, ih, out=CI)
        CI += h * D7
        np.multiply(ft, h * D[0], out=K0)
        K0 += f0
        ode.solve(K0)
        for i in (1, 2, 3):
            np.dot(a[i], K[:i], out=ya)
            ya += y
            Ki = ode.f(t + C[i] * h, ya, out=K[i])
            Ki += np.dot(CI[i], K, out=tmp)      # rows i..5 weigh 0 (and hold no NaN: see below)
            ode.solve(Ki)
        y56 = np.dot(a[4], K[:4], out=ya)
        y56 += y                          # y5
        ode.f(t + h, y56, out=K4)
        K4 += np.dot(CI[4, :4], K[:4], out=tmp)
        ode.solve(K4)
        y56 += K4                         # y6 = y5 + K4
        ode.f(t + h, y56, out=K5)
        K5 += np.dot(CI[5, :5], K[:5], out=tmp)
        ode.solve(K5)
        ynew = y56 + K5
        np.abs(ynew, out=absn)
        np.maximum(absy, absn, out=sk)
        sk *= rtol
        sk += atol
        np.divide(K5, sk, out=sk)
        err = math.sqrt(float(sk @ sk) / n)
        if not math.isfinite(err):
            Kst.fill(0.0)                 # no NaN left in rows that the retry weighs by 0 (0·NaN = NaN)
            h *= 0.2
            reject, last = True, False
            continue
        fac = max(1.0 / 6.0, min(5.0, err ** 0.25 / 0.9))
        hnew = h / fac
        if err <= 1.0:
            n_acc += 1
            if n_acc > 1:
                fg = (h_acc / h) * (err * err / err_acc) ** 0.25 / 0.9
                fg = max(1.0 / 6.0, min(5.0, fg))
                fac = max(fac, fg)
                hnew = h / fac
            h_acc, err_acc = h, max(1e-2, err)
            np.dot(d23, K[:5], out=store.next_d())
            store.push(t, h, ynew)
            steps += 1
            t = t_end if last else t + h
            y = ynew
            absy, absn = absn, absy
            if last:
                break
            hnew = min(hnew, hmax)
            if reject:
                hnew = min(hnew, h)
            reject = False
            h = hnew
            f0 = ode.f(t, y, out=f0)
            if not math.isfinite(f0.sum()) and not np.isfinite(f0).all():
                failure = (t, "the right-hand side became non-finite", y)
                break
            ft = ode.jac(t, y)
            if progress is not None and t >= next_report * t_end - 1e-15 and _time.perf_counter() - wall0 > 1.0:
                while next_report * t_end <= t + 1e-15 and next_report <= 1.0 + 1e-9:
                    next_report += 0.1
                progress(f"t = {t:.4g} s of {t_end:g} s ({100 * t / t_end:.0f} %), {steps} steps, "
                         f"{_time.perf_counter() - wall0:.1f} s")
        else:
            reject, last = True, False
            h = hnew
    return steps, failure, t, y, store.segments()


def _rodas_dense(segs, grid, n, rows=None, out=None, block=512):
    """The continuous extension of the accepted steps at the sample times ``grid``: (n, len(grid)).

    Row r of the result is the integrator's state ``rows[r]`` (all states in order when
    ``rows`` is None); written into ``out`` when given.  Evaluated in blocks of ``block``
    samples, whose temporaries stay in cache.
    """
    st, sh, Y0, Y1, D2, D3 = segs
    Y0, Y1, D2, D3 = np.asarray(Y0), np.asarray(Y1), np.asarray(D2), np.asarray(D3)
    ng = grid.size
    if out is None:
        out = np.empty((n, ng))
    if not st.size or not ng:
        out[...] = 0.0
        return out
    ends = st + sh
    k = np.minimum(np.searchsorted(ends, grid - 1e-15 * np.maximum(1.0, np.abs(grid)), side="left"), st.size - 1)
    s = np.clip((grid - st[k]) / sh[k], 0.0, 1.0)
    s1 = 1.0 - s
    for j0 in range(0, ng, block):
        j1 = min(j0 + block, ng)
        kb, sb, s1b = k[j0:j1], s[j0:j1, None], s1[j0:j1, None]
        w = D3[kb]                 # y_old·(1−s) + s·(y_new + (1−s)·(d2 + s·d3)), in place
        w *= sb
        w += D2[kb]
        w *= s1b
        w += Y1[kb]
        w *= sb
        v = Y0[kb]
        v *= s1b
        v += w
        out[:, j0:j1] = (v if rows is None else v[:, rows]).T
    return out


class _InnerFailure(Exception):
    def __init__(self, t, msg):
        super().__init__(msg)
        self.t = t


def compile_time(model, sc: Scenario, ts: TimeSymbolic | None = None) -> CompiledTime:
    import sympy as sp

    from .codegen import generate

    ts = derive(model, sc) if ts is None else ts
    head = list(ts.params) + [ts.t]
    allv = head + list(ts.y) + list(ts.z)
    nd = len(ts.b)
    na = len(ts.g)
    ny = len(ts.y)
    patterns = {}

    def col(entries):
        return sp.Matrix([[e] for (_, _, e) in entries]) if entries else sp.zeros(0, 1)

    def pat(name, entries, shape):
        patterns[name] = (np.array([i for (i, _, _) in entries], dtype=np.int64), np.array([j for (_, j, _) in entries], dtype=np.int64), shape)

    A_e = [(i, j, ts.A[i, j]) for i in range(ts.A.shape[0]) for j in range(ts.A.shape[1]) if ts.A[i, j] != 0]
    pat("A", A_e, (nd, nd))
    a_diag = all(i == j for (i, j, _) in A_e) and len(A_e) == nd
    by = _sparse_entries(ts.b, ts.y)
    bz = _sparse_entries(ts.b, ts.z)
    gy = _sparse_entries(ts.g, ts.y)
    gz = _sparse_entries(ts.g, ts.z)
    pat("b_y", by, (nd, ny))
    pat("b_z", bz, (nd, na))
    pat("g_y", gy, (na, ny))
    pat("g_z", gz, (na, na))
    src = {
        "td_A": generate("td_A", list(ts.params), [col(A_e)], scalar=True),
        "td_b": generate("td_b", allv, [sp.Matrix([[e] for e in ts.b]) if ts.b else sp.zeros(0, 1)], scalar=True),
        "td_jac": generate("td_jac", allv, [col(by), col(bz), col(gy), col(gz)], scalar=True),
    }
    if na:
        src["td_g"] = generate("td_g", allv, [sp.Matrix([[e] for e in ts.g]), col(gz)], scalar=True)
    if a_diag and not na:
        _fast_kernels(ts, A_e, by, src, patterns)
    names = sc.outputs if sc.outputs is not None else ts.columns
    exprs = []
    for nme in names:
        if nme not in ts.namespace:
            raise ModelError(f"unknown signal {nme!r}{_suggest(nme, ts.namespace)}; signals: {', '.join(ts.columns)}",
                             file=model.file, where=f"[scenarios.{sc.name}] outputs")
        exprs.append(ts.namespace[nme])
    known = set(ts.params) | set(ts.y) | set(ts.z) | {ts.t}
    for nme, e in zip(names, exprs):
        extra = sp.sympify(e).free_symbols - known
        if extra:
            raise ModelError(f"signal {nme!r} depends on {', '.join(sorted(str(x) for x in extra))}, which is not a state "
                             "(a time derivative or an eliminated quantity)", file=model.file, where=f"signal {nme!r}")
    # vectorised over samples: every argument row is an array of samples; t the vectorised extra argument
    src["td_out"] = _generate_outputs("td_out", list(ts.params) + list(ts.y) + list(ts.z), exprs, ts.t)
    return CompiledTime(
        file=model.file, model_name=model.name, scenario=sc, params=[p.name for p in ts.params],
        values=np.array([model.symbols[p.name] for p in ts.params], float), states=[s.name for s in ts.y],
        algebraic=[s.name for s in ts.z], n_mech=ts.n_mech, dofs=list(ts.dofs), state_kinds=list(ts.state_kinds),
        columns=list(names), sources=src, patterns=patterns, a_diagonal=a_diag)


def _fast_kernels(ts: TimeSymbolic, A_e, by, src: dict, patterns: dict) -> None:
    """Kernels of the explicit ODE ``ẏ = f(t, y)`` (diagonal A, no algebraic unknowns).

    Split ``f(t, y) = L·y + r(t, y_S)``: an entry ``∂f_i/∂y_j`` that depends on
    parameters only makes ``f_i`` affine in ``y_j`` with no cross term, so those entries
    *are* the constant matrix ``L`` (springs, line constants, the ``u̇ = w`` block, 1/m
    and 1/C already applied) and ``r_i = f_i|_{y_j = 0}`` holds the rest -- sources of t
    and the nonlinear terms (orifices, friction), non-zero in a few rows only, depending
    on a few states ``y_S``.  Per call: one dense ``L @ y`` and one plain-float kernel over
    ``y_S`` (instead of ~100 scalar expressions).  Generated factories
    (:func:`hpsnet.codegen.generate_kernel`, parameter-only sub-expressions hoisted):

    * ``td_jc``: the entries of ``L`` (evaluated once per parameter vector);
    * ``td_fk``: the non-zero ``r_i``;
    * ``td_jk``: the state-dependent entries of ``∂f/∂y`` and the non-zero ``∂f/∂t``.
    """
    import sympy as sp

    from .codegen import generate_kernel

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
            d = _drop_delta(sp.diff(fi, ts.t))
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

    from .codegen import generate

    out = sp.Matrix([[e] for e in exprs]) if exprs else sp.zeros(0, 1)
    src = generate(name, syms, [out], extra_args=(t,), vectorised=t.name)
    return src


# =========================================================================== top level
def _read(path) -> bytes:
    from .model import source_bytes

    return source_bytes(path)


def compiled(path, scenario: str | None, *, t_end: float | None = None, use_cache: bool = True) -> CompiledTime:
    """The compiled time-domain system of ``path`` under ``scenario`` (cached)."""

    from .model import _read_text, _resolve

    text = _read(path)
    try:
        raw, _ = _resolve(Path(path), _read_text(Path(path)))
    except ModelError:
        raw = None        # the loader below reports it properly
    if raw is not None:
        sc = read_scenario(raw, scenario, str(path), t_end=t_end)
        k = cache.key(text)
        cname = f"time-{sc.name}-{sc.structure_key()}"
        if use_cache:
            hit = cache.get(k, cname)
            if hit is not None:
                hit.file = str(path)
                hit.scenario = sc
                return hit
    from .model import load

    model = load(path)
    sc = read_scenario(model.raw, scenario, model.file, t_end=t_end)
    if sc.replace:
        model = _with_replacements(model, sc, text)
    m2 = apply_set(model, sc)
    ct = compile_time(m2, sc)
    if use_cache:
        cache.put(cache.key(text), f"time-{sc.name}-{sc.structure_key()}", ct)
    return ct


def _with_replacements(model, sc: Scenario, text: bytes):
    """The model with components swapped as the scenario says (e.g. the driver's torque source
    for a speed source); connections are kept, so the replacement must have the same ports."""
    import copy

    from .model import _build

    raw = copy.deepcopy(model.raw)
    for cname, table in sc.replace.items():
        raw["components"][cname] = table
    try:
        return _build(raw, model.file, text.decode("utf-8", errors="replace"))
    except ModelError as exc:
        raise exc.located(file=model.file, where=f"[scenarios.{sc.name}.replace]")


@dataclass
class Result:
    """A simulation result: ``t`` (n,), ``columns`` names, ``data`` (n_columns, n)."""

    t: np.ndarray
    columns: list[str]
    data: np.ndarray
    complete: bool = True
    stats: dict = field(default_factory=dict)
    t_reached: float | None = None

    def __getitem__(self, name):
        try:
            return self.data[self.columns.index(name)]
        except ValueError:
            raise KeyError(f"no signal {name!r}; signals: {', '.join(self.columns)}") from None

    def csv_text(self) -> str:
        import io

        buf = io.StringIO()
        buf.write(",".join(["t"] + self.columns) + "\n")
        arr = np.vstack([self.t[None, :], self.data]).T
        np.savetxt(buf, arr, fmt="%.9g", delimiter=",")
        return buf.getvalue()

    def write(self, path: str) -> None:
        from .report import atomic_write

        if str(path).endswith(".npz"):
            import io

            buf = io.BytesIO()
            np.savez_compressed(buf, t=self.t, data=self.data, columns=np.array(self.columns), complete=self.complete)
            atomic_write(path, buf.getvalue())
        else:
            atomic_write(path, self.csv_text())

    def summary(self, signals: list[str] | None = None) -> dict:
        out = {"final": {c: float(self.data[i, -1]) for i, c in enumerate(self.columns)} if self.t.size else {}}
        ext = {}
        for c in (signals or []):
            if c in self.columns and self.t.size:
                v = self[c]
                ext[c] = {"min": float(np.min(v)), "max": float(np.max(v))}
        out["extrema"] = ext
        return out


def partial_path(path: str) -> str:
    base, ext = (path[:-4], path[-4:]) if path.endswith((".csv", ".npz")) else (path, ".csv")
    return f"{base}.partial{ext}"


def _scales(ct: CompiledTime, y0: np.ndarray) -> np.ndarray:
    n = len(y0)
    s = np.ones(n)
    groups = {}
    for i, k in enumerate(ct.state_kinds):
        groups.setdefault(k, []).append(i)
    for k, idx in groups.items():
        mx = float(np.max(np.abs(y0[idx]))) if idx else 0.0
        base = _KIND_SCALE.get(k)
        if base is None:        # component variables: the group's own magnitude at the start
            base = mx if mx > 0 else 1.0
        if k == "hyd":
            base = max(base, 0.1 * mx)
        for i in idx:
            s[i] = max(abs(y0[i]), base)
    return s


def initial_state(prob: Problem, sc: Scenario) -> np.ndarray:
    ct = prob.ct
    n = len(ct.states)
    y0 = np.zeros(n)
    ns = {nm: i for i, nm in enumerate(ct.states)}
    for k, v in sc.initial.items():
        if k not in ns:
            raise ModelError(f"unknown state {k!r}{_suggest(k, ns)}; states: {', '.join(ct.states)}", file=ct.file,
                             where=f"[scenarios.{sc.name}] initial")
        y0[ns[k]] = v
    hidx = np.arange(2 * ct.n_mech, n)
    if sc.start == "steady" and hidx.size:
        y0 = _steady_hydraulics(prob, y0, hidx)
        for k, v in sc.initial.items():
            y0[ns[k]] = v
    return y0


def _steady_hydraulics(prob: Problem, y0, hidx):
    """Hydraulic/variable states at rest at t = 0 (mechanics held): b_h(y) = 0, g(y, z) = 0."""
    nm = prob.nm
    rows = np.arange(nm, len(prob.ct.states) - nm)   # rows of b that belong to the non-mechanical states
    bidx = rows
    na = prob.na

    def F(x):
        y = y0.copy()
        y[hidx] = x[: hidx.size]
        z = x[hidx.size:]
        args = prob._pl + [0.0] + y.tolist() + z.tolist()
        b = prob._b(args)[0][:, 0]
        out = [b[bidx]]
        if na:
            out.append(prob._g(args)[0][:, 0])
        return np.concatenate(out)

    def J(x):
        y = y0.copy()
        y[hidx] = x[: hidx.size]
        z = x[hidx.size:]
        by, bz, gy, gz = prob._jac(prob._pl + [0.0] + y.tolist() + z.tolist())
        Jby = prob.ct._sparse("b_y", by).toarray()[np.ix_(bidx, hidx)]
        top = [Jby]
        if na:
            top.append(prob.ct._sparse("b_z", bz).toarray()[bidx])
        rows_ = [np.hstack(top)]
        if na:
            rows_.append(np.hstack([prob.ct._sparse("g_y", gy).toarray()[:, hidx], prob.ct._sparse("g_z", gz).toarray()]))
        return np.vstack(rows_)

    x = np.concatenate([y0[hidx], prob.z])
    Fx = F(x)
    Jx = J(x)
    rs = np.max(np.abs(Jx), axis=1)
    rs[rs == 0] = 1.0
    rs = 1.0 / rs
    merit = np.linalg.norm(rs * Fx)
    for _ in range(200):
        try:
            dx = np.linalg.solve(Jx, -Fx)
        except np.linalg.LinAlgError:
            dx = np.linalg.lstsq(Jx, -Fx, rcond=None)[0]
        lam = 1.0
        while lam > 1e-8:
            xn = x + lam * dx
            Fn = F(xn)
            mn = np.linalg.norm(rs * Fn)
            if np.all(np.isfinite(Fn)) and mn <= (1 - 1e-4 * lam) * merit:
                break
            lam /= 2
        x, Fx, merit = xn, Fn, mn
        if np.all(np.abs(lam * dx) <= 1e-12 * np.maximum(np.abs(x), 1e-300) + 1e-300) or merit == 0:
            break
        Jx = J(x)
    else:
        from scipy.optimize import root

        sol = root(lambda xx: rs * F(xx), x, jac=lambda xx: rs[:, None] * J(xx), method="hybr")
        if not sol.success:
            raise ModelError("no steady hydraulic state at t = 0 to start from (use start = \"rest\")", file=prob.ct.file)
        x = sol.x
    y = y0.copy()
    y[hidx] = x[: hidx.size]
    prob.z = x[hidx.size:].copy()
    return y


def integrate(prob: Problem, sc: Scenario, *, y0=None, progress=None, method: str | None = None, rk4_step: float | None = None) -> Result:
    """Integrate ``prob`` over [0, sc.t_end]; raises :class:`IntegrationError` (with ``partial``) on failure."""
    from scipy import integrate as si

    ct = prob.ct
    method = method or sc.method
    y0 = initial_state(prob, sc) if y0 is None else np.asarray(y0, float)
    n = len(y0)
    t_end = sc.t_end
    dt = 1.0 / sc.sample_rate
    ngrid = int(math.floor(t_end / dt + 1e-9)) + 1
    grid = np.arange(ngrid) * dt
    if grid[-1] < t_end - 1e-12 * t_end:
        grid = np.append(grid, t_end)
    scale = _scales(ct, y0)
    atol = (sc.atol if sc.atol is not None else None)
    atol_v = np.full(n, atol) if atol is not None else sc.rtol * scale
    Ys = np.empty((n, grid.size))
    Zs = np.empty((prob.na, grid.size))
    filled = 0
    wall0 = _time.perf_counter()
    steps = 0
    next_report = 0.1
    failure = None
    t_last = 0.0

    def fill_upto(tt, dense_fn):
        nonlocal filled
        j1 = int(np.searchsorted(grid, tt, side="right"))
        if j1 > filled:
            ts = grid[filled:j1]
            Y = dense_fn(ts)
            Ys[:, filled:j1] = Y.reshape(n, -1)
            if prob.na:
                for k, tk in enumerate(ts):
                    Zs[:, filled + k] = prob.solve_z(tk, Ys[:, filled + k])
            filled = j1

    if rk4_step is not None:
        # fixed-step classical RK4 (reference / benchmark)
        h = rk4_step
        y = y0.copy()
        tt = 0.0
        Ys[:, 0] = y
        if prob.na:
            Zs[:, 0] = prob.solve_z(0.0, y)
        filled = 1
        try:
            while tt < t_end - 1e-15:
                hh = min(h, t_end - tt)
                k1 = prob.rhs(tt, y)
                k2 = prob.rhs(tt + hh / 2, y + hh / 2 * k1)
                k3 = prob.rhs(tt + hh / 2, y + hh / 2 * k2)
                k4 = prob.rhs(tt + hh, y + hh * k3)
                yn = y + hh / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
                t0, y0s = tt, y
                tt, y = tt + hh, yn
                steps += 1
                if not np.all(np.isfinite(y)):
                    failure = (tt, "a state became non-finite", y)
                    break
                fill_upto(tt, lambda ts, t0=t0, y0s=y0s, y1=y, hh=hh: y0s[:, None] + (y1 - y0s)[:, None] * ((ts - t0) / hh)[None, :])
                t_last = tt
        except _InnerFailure as exc:
            failure = (exc.t, str(exc), y)
    elif method == "Rodas" and prob.fast:
        ode = _FastODE(prob)
        Ys[:, 0] = y0
        filled = 1
        yp0 = y0[ode.perm]
        steps, fail, t_last, y_last, segs = _rodas(ode, yp0, t_end, sc.rtol, atol_v[ode.perm], sc.max_step,
                                                   progress=progress, wall0=wall0)
        j1 = int(np.searchsorted(grid, t_last + 1e-12 * max(1.0, t_last), side="right"))
        _rodas_dense(segs, grid[:j1], n, rows=ode.iperm, out=Ys[:, :j1])
        filled = j1
        if fail is not None:
            failure = (fail[0], fail[1], np.asarray(fail[2])[ode.iperm])
    else:
        if method == "Rodas":          # an index-1 DAE or a non-diagonal A: the scipy solver
            method = "Radau"
        cls = {"BDF": si.BDF, "Radau": si.Radau, "LSODA": si.LSODA}[method]
        jac = prob.jac if method != "LSODA" else (lambda t, y: prob.jac(t, y).toarray())
        kw = dict(rtol=sc.rtol, atol=atol_v, jac=jac)
        if math.isfinite(sc.max_step):
            kw["max_step"] = sc.max_step
        if method == "LSODA":
            kw.pop("jac")
            kw["jac"] = jac
        solver = None
        try:
            solver = cls(prob.rhs, 0.0, y0, t_end, **kw)
            Ys[:, 0] = y0
            if prob.na:
                Zs[:, 0] = prob.solve_z(0.0, y0)
            filled = 1
            while solver.status == "running":
                msg = solver.step()
                if solver.status == "failed":
                    failure = (solver.t, msg or "step failed", solver.y)
                    break
                steps += 1
                if not np.all(np.isfinite(solver.y)):
                    failure = (solver.t, "a state became non-finite", solver.y)
                    break
                fill_upto(solver.t, solver.dense_output())
                t_last = solver.t
                if progress is not None and solver.t >= next_report * t_end - 1e-15 and _time.perf_counter() - wall0 > 1.0:
                    while next_report * t_end <= solver.t + 1e-15 and next_report <= 1.0 + 1e-9:
                        next_report += 0.1
                    progress(f"t = {solver.t:.4g} s of {t_end:g} s ({100 * solver.t / t_end:.0f} %), {steps} steps, "
                             f"{_time.perf_counter() - wall0:.1f} s")
        except _InnerFailure as exc:
            failure = (exc.t, str(exc), solver.y if solver is not None else y0)
        except (ValueError, ZeroDivisionError, FloatingPointError, np.linalg.LinAlgError) as exc:
            failure = (t_last, f"{exc.__class__.__name__}: {exc}", solver.y if solver is not None else y0)
    wall = _time.perf_counter() - wall0
    stats = {"wall_s": wall, "steps": steps, "nfev": prob.nfev, "njev": prob.njev, "newton_iterations": prob.nnewton,
             "method": "RK4" if rk4_step is not None else method, "rtol": sc.rtol, "n_states": n, "n_algebraic": prob.na}
    Yk, Zk, tk = Ys[:, :filled], Zs[:, :filled], grid[:filled]
    data = prob.outputs(tk, Yk, Zk) if filled else np.zeros((len(ct.columns), 0))
    res = Result(tk, list(ct.columns), data, complete=failure is None, stats=stats, t_reached=t_last if failure else t_end)
    if failure is not None:
        tf, msg, yf = failure
        culprit = _culprit(prob, tf, np.asarray(yf, float), scale)
        raise IntegrationError(
            f"integration failed at t = {tf:.6g} s of {t_end:g} s: {msg}; {culprit}",
            file=ct.file, where=f"scenario {sc.name!r}", t_reached=float(tf), state=culprit, partial=res)
    return res


def _culprit(prob, t, y, scale) -> str:
    names = prob.ct.states
    bad = [names[i] for i in range(len(y)) if not np.isfinite(y[i])]
    if bad:
        return f"non-finite state(s): {', '.join(bad[:5])}"
    try:
        with np.errstate(all="ignore"):
            f = prob.rhs(t, y)
    except Exception:  # noqa: BLE001 - diagnostics only
        f = None
    if f is not None:
        badf = [names[i] for i in range(len(f)) if not np.isfinite(f[i])]
        if badf:
            return f"non-finite derivative of: {', '.join(badf[:5])}"
    i = int(np.argmax(np.abs(y) / scale))
    msg = f"largest state relative to its scale: {names[i]} = {y[i]:.4g}"
    if f is not None:
        j = int(np.argmax(np.abs(f) / scale))
        msg += f"; fastest-changing: {names[j]} (d/dt = {f[j]:.4g})"
    return msg


def simulate(path, scenario: str | None = None, *, t_end: float | None = None, values: dict | None = None,
             use_cache: bool = True, progress=None, method: str | None = None, rk4_step: float | None = None) -> Result:
    """Simulate a model file under a scenario.  ``values``: parameter overrides (by symbol name) on top of the file."""
    ct = compiled(path, scenario, t_end=t_end, use_cache=use_cache)
    prob = ct.problem(ct.param_vector(values))
    return integrate(prob, ct.scenario, progress=progress, method=method, rk4_step=rk4_step)
