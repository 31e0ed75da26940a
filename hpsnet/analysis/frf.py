"""Frequency responses H(jω) from a source's value to a signal (issue 13, SPEC 9 "Interop").

The input is a component parameter ``component.param`` -- a source's value (``driver.tau``, a force
source's ``F``) or any parameter that enters the equations as a forcing (a pump's mean ``flow``: its
ripple is a flow at the pump outlet).  The model is copied with that parameter bound to
``(value) + component.param.input`` (:func:`hpsnet.analysis.linearise.input_model`), so the input is a plain
symbol of every derivation.

* **Exact** (default): from the network form (:mod:`hpsnet.assembly.frequency`) at the operating point,
  distributed lines included.  The small-signal equations are ``T(s)·X + F·u = 0`` with ``T`` the
  network matrix (all rows and unknowns kept: no singleton elimination, so a forcing on any row is
  kept) and ``F = ∂(rows)/∂u`` from the same flattened equations (the node balances, the projected
  mechanical balances ``Tmᵀ·∂f/∂u`` and the components' residuals); the response of the output
  ``y = c(s)·X`` is ``H(s) = −c(s)·T(s)⁻¹·F``.  The output row ``c(s) = c₀ + s·c₁`` is a DOF, a
  ``DOF.v``, a node (pressure or potential), a ``component.port``, a component variable or an
  ``[analysis.signals]`` name, linearised at the operating point (mechanical positions at the
  operating inputs, pressures and variables at the steady state).
* **Lumped** (``lumped=True``): from the linearised time-domain model
  (:func:`hpsnet.analysis.linearise.linearise`): ``C(jωI − A)⁻¹B + D``, lines in their lumped segments; at a
  static point or, with ``scenario`` and ``at``, at the simulated state at time ``at``.

``frf(model, input, output, freq_hz, *, lumped=False, scenario=None, at=None) -> FRFResult``.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field

import numpy as np

from hpsnet.core import cache
from hpsnet.core.errors import ModelError
from .linearise import INPUT_SUFFIX, check_inputs_enter, input_model
from hpsnet.core.names import suggest


@dataclass
class FRFResult:
    """A frequency response: ``response[k]`` = output/input at ``frequency_hz[k]`` (SI units of both)."""

    model: str
    input: str
    output: str
    frequency_hz: np.ndarray
    response: np.ndarray
    method: str                                   # "network" (exact) or "lumped"
    where: str = ""
    input_unit: str = ""
    info: dict = field(default_factory=dict)

    @property
    def re(self):
        return self.response.real

    @property
    def im(self):
        return self.response.imag

    @property
    def magnitude(self):
        return np.abs(self.response)

    @property
    def phase_deg(self):
        return np.degrees(np.unwrap(np.angle(self.response)))

    def peak(self) -> dict:
        """The largest magnitude on the grid, refined by a parabola in (f, log|H|) through its neighbours."""
        mag = self.magnitude
        k = int(np.argmax(mag))
        out = {"frequency_hz": float(self.frequency_hz[k]), "magnitude": float(mag[k]),
               "at_edge": k in (0, len(mag) - 1)}
        if 0 < k < len(mag) - 1 and np.all(mag[k - 1:k + 2] > 0):
            f = self.frequency_hz[k - 1:k + 2]
            lm = np.log(mag[k - 1:k + 2])
            a, b, c = np.polyfit(f, lm, 2)
            if a < 0:
                fp = -b / (2 * a)
                if f[0] <= fp <= f[2]:
                    out["interpolated_hz"] = float(fp)
                    out["interpolated_magnitude"] = float(np.exp(np.polyval([a, b, c], fp)))
        return out

    def as_json(self) -> dict:
        return {"model": self.model, "input": self.input, "output": self.output, "method": self.method,
                "at": self.where, "frequency_hz": self.frequency_hz.tolist(), "re": self.re.tolist(),
                "im": self.im.tolist(), "magnitude": self.magnitude.tolist(), "phase_deg": self.phase_deg.tolist(),
                "peak": self.peak()}


def parse_freq(text: str) -> np.ndarray:
    """``LO:HI:N`` -> N frequencies [Hz] spaced logarithmically from LO to HI (LO > 0);
    ``lin:LO:HI:N`` spaces them linearly (LO >= 0)."""
    where = "--freq"
    parts = str(text).split(":")
    linear = parts[0].strip().lower() == "lin"
    if linear:
        parts = parts[1:]
    try:
        if len(parts) != 3:
            raise ValueError
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ModelError(f"must be LO:HI:N (log-spaced, Hz) or lin:LO:HI:N, N an integer, got {text!r}", where=where) from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ModelError(f"the frequencies must be finite, got {text!r}", where=where)
    if n < 1 or n > 1_000_000:
        raise ModelError(f"N must be between 1 and 1000000, got {n}", where=where)
    if not hi >= lo:
        raise ModelError(f"HI must be >= LO, got {text!r}", where=where)
    if linear:
        if lo < 0:
            raise ModelError(f"frequencies must be >= 0 Hz, got {text!r}", where=where)
        return np.linspace(lo, hi, n)
    if not lo > 0:
        raise ModelError(f"a log-spaced range needs LO > 0 Hz (use lin:LO:HI:N from 0), got {text!r}", where=where)
    return np.geomspace(lo, hi, n) if n > 1 else np.array([lo])


def _freq_array(freq_hz) -> np.ndarray:
    f = np.atleast_1d(np.asarray(freq_hz, float)).ravel()
    if f.size == 0 or not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ModelError("the frequencies must be finite and >= 0 Hz", where="--freq")
    return f


def frf(model, input: str, output: str, freq_hz, *, lumped: bool = False, scenario: str | None = None,
        at: float | None = None, operating: dict | None = None, sliding: float = 0.0,
        use_cache: bool = True) -> FRFResult:
    """The frequency response from the source value ``input`` (``component.param``) to ``output`` at
    ``freq_hz`` [Hz] (see the module docstring).  ``scenario``: the scenario's model changes (and, with
    ``lumped`` and ``at``, the state of its simulation at time ``at``); ``operating``: operating inputs
    ``{name: SI}`` over the model's ``[analysis.operating_point]``; ``sliding`` (``lumped``, static point):
    the rigid-body sliding speed as in ``hpsnet linearise --sliding`` (at rest the smoothed friction
    linearises to a huge viscous damper; the exact form leaves friction out, like every linear analysis)."""
    from hpsnet.model.model import as_model

    f = _freq_array(freq_hz)
    m = as_model(model)
    if lumped:
        from .linearise import linearise

        if at is not None and scenario is None:
            raise ModelError("--at needs --scenario (the simulation that gives the state)", where="--at")
        if at is not None and operating:
            raise ModelError("give either --scenario/--at (state from a simulation) or an operating input, not both",
                             where="--operating")
        lin = linearise(m, scenario, at=at, operating=operating, sliding=sliding, inputs=[input], use_cache=use_cache)
        H = lin.frequency_response(f, input, output)
        return FRFResult(m.name, input, output, f, H, "lumped", lin.where, _unit(m, input),
                         {"n_states": len(lin.states)})
    if at is not None:
        raise ModelError("--at (a simulated state) applies to --lumped; the exact response is at the operating point",
                         where="--at")
    if sliding:
        raise ModelError("--sliding applies to --lumped (the exact form leaves friction out)", where="--sliding")
    return _network_frf(m, input, output, f, scenario=scenario, operating=operating, use_cache=use_cache)


def _unit(model, name):
    cname, _, pname = name.partition(".")
    comp = model.components.get(cname)
    spec = type(comp).parameters.get(pname) if comp is not None else None
    return spec.unit if spec is not None else ""


# =========================================================================== the exact (network) form
class _MechanicalNetwork:
    """The network form of a model without hydraulics: T(s) = M s² + C s + K over the DOFs."""

    def __init__(self, mi, use_cache):
        from hpsnet.assembly.operating import OperatingPoint
        from hpsnet.assembly.system import mechanical

        cm = mechanical(mi, use_cache=use_cache)
        self.M, self.C, self.K = (np.asarray(a, float) for a in cm.matrices())
        self.unknowns = list(cm.dofs)
        self.kinds = ["mech"] * len(self.unknowns)
        self.rows = [f"DOF {d}" for d in self.unknowns]
        self.names = []
        self.values = np.zeros(0)
        self.inputs = {}
        self.op = OperatingPoint([], np.zeros(0), {})
        self.row_scale = self.col_scale = None

    def T(self, s):
        s = np.atleast_1d(np.asarray(s, complex))
        return self.M[None] * s[:, None, None] ** 2 + self.C[None] * s[:, None, None] + self.K[None]


def _frf_network(mi, names, use_cache):
    """The compiled full network of the input model ``mi`` (cached) and ``F = ∂rows/∂u`` per input."""
    from hpsnet.assembly.frequency import compile_network

    return cache.cached(mi, "network-coupled-full", lambda: compile_network(mi, "coupled", eliminate=False),
                        use_cache=use_cache)


def _forcing(mi, name, cn):
    """{row label: sympy expression} of ∂(row)/∂u for the input ``name`` in the rows of the full network
    (labels as :func:`hpsnet.assembly.frequency.assemble_network` writes them), and the mechanical projection."""
    import sympy as sp

    from hpsnet.assembly.operating import collect, strip_frozen
    from hpsnet.assembly.symbolic import jacobian

    col = collect(mi)
    u = col.psym[name + INPUT_SUFFIX]
    cname = name.split(".")[0]
    hyd = [n for n in mi.nodes if not mi.node_kind[n].mechanical]
    mech = [n for n in mi.nodes if mi.node_kind[n].mechanical]
    F = {}
    freq_comps = set(col.freq)
    mech_force = {}
    for c, rec in col.time.items():
        if c != cname:
            continue                  # the input symbol is this component's only
        for node, e, lin in rec.flows:
            d = sp.diff(strip_frozen(e), u)
            if d == 0:
                continue
            if node in hyd:
                F[f"node {node}"] = F.get(f"node {node}", 0) + d
            else:
                mech_force[node] = mech_force.get(node, 0) + d
        recr = col.freq[c] if c in freq_comps else rec
        label = "frequency residual" if c in freq_comps else "residual"
        for k, r in enumerate(recr.residuals):
            d = sp.diff(strip_frozen(r), u)
            if d != 0:
                F[f"{c}: {label} #{k + 1}"] = d
    if mech_force:
        from hpsnet.assembly.mechanics import assemble

        sysm = assemble(mi)
        U = list(sysm.u)
        xq = sp.Matrix([sysm.node_coords[n] for n in mech])
        Tm = jacobian(list(xq), U)
        for i, d in enumerate(U):
            tot = sum((Tm[mech.index(n), i] * fv for n, fv in mech_force.items()), sp.Integer(0))
            if tot != 0:
                F[f"DOF {d.name}"] = tot
    return F, col


def _op_subs(mi, col, cn):
    """Numeric values of every symbol at the operating point (parameters, t = 0, velocities 0, node
    potentials and component variables at the steady state)."""
    import sympy as sp

    from hpsnet.assembly.operating import steady_problem

    sub = {col.t: 0}
    for n, v in zip(cn.names, cn.values):
        sub[col.psym[n]] = float(v)
    for n, p in col.psym.items():
        sub.setdefault(p, float(mi.symbols[n]))
    op = cn.op.as_dict() if cn.op is not None else {}
    if any(not mi.node_kind[n].mechanical for n in mi.nodes):
        prob = steady_problem(mi, col, check=False)
        mech_op = prob.mech_op
        inp = {sym: float(cn.op.inputs.get(k, 0.0)) for k, sym in prob.inputs.items()}
    else:
        prob, mech_op, inp = None, {}, {}
    for n, (x, v, a) in col.node_syms.items():
        sub[v] = 0
        sub[a] = 0
        if mi.node_kind[n].mechanical:
            sub[x] = float(sp.sympify(mech_op[x], strict=True).xreplace(inp)) if x in mech_op else 0.0
        else:
            sub[x] = op.get(n, 0.0)
    for rec in list(col.time.values()) + list(col.freq.values()):
        for var in rec.variables:
            sub[var] = op.get(var.name, 0.0)
            sub[sp.Symbol(var.name + "'")] = 0
    return sub, prob


def _is_parameter(model, key):
    c, _, p = key.partition(".")
    return c in model.params and p in model.params[c]


def _output_row(mi, output, cn, col, sub, sc_signals):
    """(c0, c1): the output's linearised row over ``cn.unknowns`` (y = (c0 + s·c1)·X)."""
    import sympy as sp

    from .timedomain.signals import parse_signal

    unknowns = list(cn.unknowns)
    X = {n: sp.Symbol(f"__X{j}") for j, n in enumerate(unknowns)}
    V = {n: sp.Symbol(f"__V{j}") for j, n in enumerate(unknowns)}
    mech = [n for n in mi.nodes if mi.node_kind[n].mechanical]
    dofs = [u for u, k in zip(cn.unknowns, cn.kinds) if k == "mech"]
    from hpsnet.model.names import ParameterNames

    values = {p: sp.Float(sub[p]) for p in col.psym.values()}    # every parameter name, at its value
    ns = {k: sp.sympify(v, strict=True).xreplace(values) for k, v in ParameterNames(mi, col.psym).as_dict().items()}
    node_x, node_v = {}, {}
    if mech and dofs:
        from hpsnet.assembly.mechanics import assemble
        from hpsnet.assembly.symbolic import jacobian

        sysm = assemble(mi)
        U = list(sysm.u)
        Tm = jacobian([sysm.node_coords[n] for n in mech], U).xreplace(sub)     # numbers: the parameters' values
        for i, n in enumerate(mech):
            x0 = sub[col.node_syms[n][0]]
            node_x[n] = sp.Float(x0) + sum((Tm[i, j] * X[U[j].name] for j in range(len(U)) if U[j].name in X), sp.Integer(0))
            node_v[n] = sum((Tm[i, j] * V[U[j].name] for j in range(len(U)) if U[j].name in V), sp.Integer(0))
    for n in mi.nodes:
        if mi.node_kind[n].mechanical:
            ns[n] = node_x.get(n, sp.Integer(0))
            ns[n + ".v"] = node_v.get(n, sp.Integer(0))
        else:
            x0 = sub[col.node_syms[n][0]]
            ns[n] = sp.Float(x0) + X[n] if n in X else sp.Float(x0)
    for (c, p), n in mi.port_node.items():
        ns[f"{c}.{p}"] = ns[n]
        if n + ".v" in ns:
            ns[f"{c}.{p}.v"] = ns[n + ".v"]
    for u in unknowns:
        if u not in ns:                          # component variables (tank.q, a line's q_a)
            ns[u] = sp.Float(sub.get(sp.Symbol(u), 0.0)) + X[u]
    for d in dofs:
        ns[d] = X[d]
        ns[d + ".v"] = V[d]
    quantities = [k for k in ns if k not in col.psym and not _is_parameter(mi, k)]
    signals = {}
    for sname, text in sc_signals.items():
        try:
            signals[sname] = ns[sname] = parse_signal(text, ns, f"signals {sname!r}")
        except ModelError:
            continue                             # a signal of quantities the network has not (a reaction)
    if output not in ns or output not in quantities and output not in signals:
        names = list(dofs) + [d + ".v" for d in dofs] + [n for n in unknowns if n not in dofs] + list(signals)
        raise ModelError(f"unknown output {output!r}{suggest(output, quantities + list(signals))}; outputs: DOFs (and "
                         f"DOF.v), node ids, component.port, component variables, signals ({', '.join(signals) or 'none'})"
                         f"{'; e.g. ' + ', '.join(names[:6]) if names else ''}", file=mi.file, where="--output")
    e = sp.sympify(ns[output], strict=True)
    zero = {s: 0 for s in list(X.values()) + list(V.values())}
    c0 = np.array([complex(sp.diff(e, X[n]).xreplace(zero).xreplace(sub)) for n in unknowns])
    c1 = np.array([complex(sp.diff(e, V[n]).xreplace(zero).xreplace(sub)) for n in unknowns])
    if not (np.any(c0) or np.any(c1)):
        raise ModelError(f"output {output!r} does not depend on the network's unknowns (a constant at the operating point)",
                         file=mi.file, where="--output")
    return c0, c1


def _io_vectors(m, mi, input, output, cn, signals):
    """(F, c0, c1): the input's forcing column ``∂(rows)/∂u`` and the output's row ``c0 + s·c1`` over the
    network's unknowns, at the operating point (numbers)."""
    check_inputs_enter(mi, [input])
    Fexpr, col = _forcing(mi, input, cn)
    sub, _prob = _op_subs(mi, col, cn)
    label = {r: i for i, r in enumerate(cn.rows)}
    Fv = np.zeros(len(cn.rows), complex)
    for r, e in Fexpr.items():
        if r not in label:           # pragma: no cover - the labels are assemble_network's
            raise ModelError(f"internal: no network row {r!r}", file=m.file)
        Fv[label[r]] = complex(e.xreplace(sub))
    if not np.any(Fv):
        raise ModelError(f"input {input!r} does not enter the small-signal equations at the operating point "
                         "(choose a source's value: a force, torque or flow)", file=m.file, where="--input")
    c0, c1 = _output_row(mi, output, cn, col, sub, signals)
    return Fv, c0, c1


def _network_frf(m, input, output, f, *, scenario=None, operating=None, use_cache=True) -> FRFResult:
    from hpsnet.assembly.characteristic import default_inputs
    from hpsnet.model.inputs import resolve
    from .timedomain.compile import scenario_model
    from .timedomain.scenario import read_scenario

    sc = read_scenario(m.raw, scenario, m.file, t_end=None if scenario else 1.0)
    run = scenario_model(m, sc)
    mi = input_model(run, [input])
    given = {**default_inputs(run), **resolve(run, operating or {}, origin="--operating")}
    if any(not mi.node_kind[n].mechanical for n in mi.nodes):
        cn = _frf_network(mi, [input], use_cache)
        cn._model = mi
        cn.file = m.file
        cn.values = np.array([mi.symbols[n] for n in cn.names], float)
        cn.inputs = {k: v for k, v in given.items() if v is not None}
        cn.set_operating_point()
        cn.equilibrate()
    else:
        cn = _MechanicalNetwork(mi, use_cache)
    # the forcing column and the output row at this operating point: symbolic work, cached (a warm run
    # neither flattens the model nor imports sympy), keyed on the input model's digest and what else
    # they depend on (the output, the operating inputs, the scenario's signals)
    spec = json.dumps({"input": input, "output": output, "signals": sc.signals,
                       "inputs": {k: repr(float(v)) for k, v in sorted(cn.inputs.items())}}, sort_keys=True)
    name = "frf-io-" + hashlib.sha256(spec.encode()).hexdigest()[:20]
    Fv, c0, c1 = cache.cached(mi, name, lambda: _io_vectors(m, mi, input, output, cn, sc.signals), use_cache=use_cache)
    s = 2j * np.pi * f
    Ts = cn.T(s)                                   # equilibrated: R·T·C
    rhs = -(cn.row_scale * Fv) if cn.row_scale is not None else -Fv
    H = np.empty(f.size, complex)
    for k in range(f.size):
        y = np.linalg.solve(Ts[k], rhs)
        X = y * cn.col_scale if cn.col_scale is not None else y
        H[k] = (c0 + s[k] * c1) @ X
    inp = ", ".join(f"{k} = {v:g}" for k, v in cn.inputs.items())
    where = "operating point" + (f" ({inp}, SI)" if inp else "") + (f", scenario {sc.name!r}" if scenario else "")
    return FRFResult(m.name, input, output, f, H, "network", where, _unit(m, input), {"unknowns": len(cn.unknowns)})
