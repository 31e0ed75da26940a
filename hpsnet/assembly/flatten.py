"""The flattening step: every component's equations, run once per model and context.

This is the only place in hpsnet that runs components' ``equations`` and ``frequency``
methods.  :func:`flatten` returns the :class:`Flat` of a loaded
:class:`~hpsnet.model.model.Model` (memoised on the model object, so the mechanical assembly, the
operating point, the small-signal network form and the time-domain derivation of one model
all start from the same symbols):

* the symbols: ``t``, the Laplace variable ``s``, one symbol per model parameter (named as
  in ``Model.symbols``) and ``(x, v, a)`` per node (the potential and its first two time
  derivatives, named ``node``, ``node'``, ``node''``);
* per component and **context**, a :class:`ComponentEquations` -- its flows into nodes,
  residuals, internal variables and ideal constraints:

  - ``"time"``: ``equations(eq)`` as written (the nonlinear time domain and the mechanical
    assembly; ``eq.frozen`` is the identity);
  - ``"linear"``: ``equations(eq)`` with ``eq.linearising`` set, so ``eq.frozen(e)`` marks
    the parts a small-signal model holds at their operating-point value;
  - ``"freq"``: ``frequency(eq)`` of the components that define it (phasors in ``s``).

Parameters are bound to the components before their equations run: a symbol for every value
the file gives (a ``[parameters]`` name or ``component.param``), a number for a default, and
the parsed expression of ``t`` for source expressions.  Structural checks that do not depend
on the analysis are made here, once: every internal variable has its residual.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hpsnet.model.component import Equations
from hpsnet.core.errors import ModelError

CONTEXTS = ("time", "linear", "freq")


@dataclass
class ComponentEquations:
    """What one component wrote in one context."""

    name: str
    flows: list            # [(node id, expr, linear)]
    residuals: list        # [expr]  (expr = 0)
    variables: list        # [Symbol]  internal unknowns, in declaration order
    constraints: list      # [expr]  ideal constraints expr = 0
    constraint_nodes: list  # per constraint: the node ids whose potential it involves


@dataclass
class Flat:
    model: Any
    t: Any
    s: Any
    psym: dict             # parameter name -> Symbol
    node_syms: dict        # node id -> (x, v, a)
    allowed: Any           # names an expression of a source may use: t and the parameters (hpsnet.model.names.ParameterNames)
    _contexts: dict = field(default_factory=dict, repr=False)
    _memo: dict = field(default_factory=dict, repr=False)

    @property
    def mech_nodes(self) -> list[str]:
        return [n for n in self.model.nodes if self.model.node_kind[n].mechanical]

    @property
    def hyd_nodes(self) -> list[str]:
        return [n for n in self.model.nodes if not self.model.node_kind[n].mechanical]

    def params(self) -> list:
        """Parameter symbols in model order (the order of every parameter vector)."""
        return [self.psym[n] for n in self.model.symbols]

    def context(self, name: str) -> dict[str, ComponentEquations]:
        """{component: ComponentEquations} of a context (``"time"``, ``"linear"``, ``"freq"``),
        in file order; ``"freq"`` holds only the components that define ``frequency``."""
        if name not in CONTEXTS:
            raise ValueError(f"unknown context {name!r}")
        if name not in self._contexts:
            self._contexts[name] = self._run(name)
        return self._contexts[name]

    def memo(self, key, build):
        """A derived result of this model, computed once (the mechanical assembly, ...)."""
        if key not in self._memo:
            self._memo[key] = build()
        return self._memo[key]

    # ------------------------------------------------------------------ running equations
    def _run(self, context: str) -> dict[str, ComponentEquations]:
        import sympy as sp

        model = self.model
        out = {}
        for cname, comp in model.components.items():
            method = getattr(comp, "frequency", None) if context == "freq" else comp.equations
            if not callable(method):
                continue
            bind_parameters(model, cname, self.psym, self.allowed)
            local = {p: model.port_node[(cname, p)] for p in comp.ports}
            local.update({i: model.port_node[(cname, i)] for i in comp.internal})
            eq = Equations(comp, local, self.node_syms, self.t, sp, linearising=(context != "time"),
                           s=(self.s if context == "freq" else None))
            try:
                method(eq)
            except ModelError as exc:
                raise exc.located(file=model.file, where=f"component {cname!r}")
            constraints = [sp.sympify(c) for c in eq.constraints]
            cnodes = [[n for n in dict.fromkeys(local.values()) if self.node_syms[n][0] in c.free_symbols] for c in constraints]
            rec = ComponentEquations(cname, [(ft.node, sp.sympify(ft.expr), ft.linear) for ft in eq.flows],
                                     [sp.sympify(r) for r in eq.residuals], list(eq.variables), constraints, cnodes)
            if len(rec.residuals) != len(rec.variables):
                what = "frequency" if context == "freq" else "equations"
                raise model.error(f"{what} declare {len(rec.variables)} internal variable(s) but {len(rec.residuals)} residual(s)",
                                  where=f"component {cname!r}")
            out[cname] = rec
        return out


def flatten(model) -> Flat:
    """The :class:`Flat` of ``model`` (built once per model object)."""
    fl = getattr(model, "_flat", None)
    if fl is not None:
        return fl
    import sympy as sp

    from hpsnet.model.names import ParameterNames

    t = sp.Symbol("t")
    psym = {name: sp.Symbol(name) for name in model.symbols}
    allowed = ParameterNames(model, psym, t)
    node_syms = {nid: (sp.Symbol(nid), sp.Symbol(nid + "'"), sp.Symbol(nid + "''")) for nid in model.nodes}
    fl = Flat(model, t, sp.Symbol("s"), psym, node_syms, allowed)
    model._flat = fl
    return fl


def bind_parameters(model, cname: str, psym: dict, allowed) -> None:
    """Bind a component's parameters to sympy values for its ``equations``: a symbol (given in
    the file), a number (a default), a parsed expression of t (sources; ``allowed`` is the model's
    :class:`hpsnet.model.names.ParameterNames`), or a lookup table's callable
    (:mod:`hpsnet.model.table_functions`)."""
    import sympy as sp

    comp = model.components[cname]
    for pname, pv in model.params[cname].items():
        if pv.expr is not None:
            try:
                val = allowed.parameter(cname, pname)
            except ModelError as exc:
                raise exc.located(file=model.file)
        elif getattr(pv, "table", None) is not None:
            from hpsnet.model.table_functions import TableHandle

            val = TableHandle(model.tables[pv.table])
            if getattr(pv, "of", None):           # a table of model parameters or of t: its value
                val = val(*[allowed[n] for n in pv.of])
        elif pv.symbol is not None:
            val = psym[pv.symbol]
        else:
            c = pv.constant
            val = sp.Float(c) if c != int(c) else sp.Integer(int(c))
        spec = comp.parameters.get(pname)
        if spec is not None and spec.table is not None and getattr(pv, "table", None) is None:
            from hpsnet.model.table_functions import ConstantHandle  # a number given for a table: a constant table

            val = ConstantHandle(val, f"{cname}.{pname}", len(spec.table))
        setattr(comp, pname, val)
