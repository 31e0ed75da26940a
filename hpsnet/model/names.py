"""The names an expression of a model file may use, and their dimensions.

Every expression field -- a source's ``tau`` / ``F`` / ``omega``, a scenario's ``set`` value, a
signal -- may name (SPEC §10):

* every model symbol: each ``[parameters]`` name, whether a component binds it or not, each
  literal ``component.param`` and each ``fluid.property`` a component uses;
* every component parameter as ``component.param``, whatever it is bound to: the symbol it names
  (``torsion_bar.k`` -> ``K_B``), its default (a number), a table of model parameters (its value
  there), or a source's expression (that expression: ``driver.tau`` in a signal is the applied
  torque; an expression that names itself, directly or through others, is an error).

:class:`ParameterNames` is that namespace (name -> sympy expression), resolved lazily so that a
source's expression is parsed once and only when named.  :func:`parameter_dims` gives each name's
SI dimension for :mod:`hpsnet.core.dimensions`.  A lookup table of the network's state (a
component's declared table, ``gear.ratio``) is a function, not a value: it is no name.
"""
from __future__ import annotations

from collections.abc import Mapping

from hpsnet.core.dimensions import dimension_of
from hpsnet.core.errors import ModelError

#: the kinds of names a signal may use (the hint of an unknown name)
NAMES_HINT = ("names: t, parameters, DOFs (and NAME.v), ports (component.port), node ids, component variables, "
              "reactions, earlier signals")


class ParameterNames(Mapping):
    """The parameter namespace of ``model``: name -> sympy expression.

    ``psym``: the symbol of each model symbol (default: ``sympy.Symbol(name)``); ``t``: the time
    symbol, also listed as the name ``"t"`` when given."""

    def __init__(self, model, psym: Mapping | None = None, t=None):
        import sympy as sp

        self.model = model
        self.psym = dict(psym) if psym is not None else {n: sp.Symbol(n) for n in model.symbols}
        self.t = t
        self._time = t if t is not None else sp.Symbol("t")
        self._keys: dict[str, tuple] = {n: ("symbol", n) for n in model.symbols}
        for cname, pvs in model.params.items():
            for pname, pv in pvs.items():
                key = f"{cname}.{pname}"
                if key in self._keys or (pv.table is not None and not pv.of):
                    continue
                self._keys[key] = ("param", cname, pname)
        if t is not None:
            self._keys["t"] = ("t",)
        self._values: dict = {}
        self._resolving: list[str] = []

    def __iter__(self):
        return iter(self._keys)

    def __len__(self):
        return len(self._keys)

    def __contains__(self, key):
        return key in self._keys

    def __getitem__(self, key):
        if key in self._values:
            return self._values[key]
        kind = self._keys[key]
        if kind[0] == "symbol":
            val = self.psym[kind[1]]
        elif kind[0] == "t":
            val = self._time
        else:
            val = self.parameter(*kind[1:])
        self._values[key] = val
        return val

    def parameter(self, cname: str, pname: str):
        """The value of the component parameter ``cname.pname`` (also where a model symbol of that name
        exists: a model built with the parameter rebound, e.g. an input added to a literal)."""
        key = f"{cname}.{pname}"
        if ("param", key) not in self._values:
            self._values[("param", key)] = self._parameter(key, cname, pname)
        return self._values[("param", key)]

    def _parameter(self, key: str, cname: str, pname: str):
        import sympy as sp

        pv = self.model.params[cname][pname]
        if pv.symbol is not None:
            return self.psym[pv.symbol]
        if pv.table is not None:                # a table of model parameters (or of t): its value there
            from .table_functions import TableHandle

            return TableHandle(self.model.tables[pv.table])(*[self._argument(n) for n in pv.of])
        if pv.expr is not None:
            return self._expression(key, cname, pname, pv.expr)
        return sp.Float(pv.constant)

    def _argument(self, name: str):
        return self._time if name == "t" else self[name]

    def _expression(self, key: str, cname: str, pname: str, text: str):
        from hpsnet.core.expr import parse

        comp = self.model.components[cname]
        where = f"component {cname!r} ({comp.type_name()}): parameter {pname!r}"
        if key in self._resolving:
            chain = " -> ".join(self._resolving[self._resolving.index(key):] + [key])
            raise ModelError(f"the expression names itself ({chain})", file=self.model.file, where=where)
        self._resolving.append(key)
        try:
            return parse(text, self, where=where, file=self.model.file, t=self._time)
        finally:
            self._resolving.pop()

    def as_dict(self) -> dict:
        """Every name with its value (each source's expression parsed)."""
        return {k: self[k] for k in self._keys}


def parameter_dims(model) -> dict:
    """Name -> SI dimension (pint dimensionality) of every parameter name: a symbol's unit; a
    ``component.param`` bound otherwise (a default, a table, an expression) has its parameter's unit.
    ``None`` for a ``[parameters]`` entry no component binds that is a bare number (its unit is
    unknown, so it is not checked)."""
    free = set(getattr(model, "free", ()))
    out = {}
    for name, unit in model.symbol_units.items():
        out[name] = None if name in free and not unit else dimension_of(unit)
    for cname, pvs in model.params.items():
        spec = model.components[cname].parameters
        for pname, pv in pvs.items():
            key = f"{cname}.{pname}"
            if key not in out:
                out[key] = out.get(pv.symbol) if pv.symbol is not None else dimension_of(spec[pname].unit)
    return out


class SignalNames(Mapping):
    """The names a signal may use, as far as the model file decides them (a signal is checked
    again, exactly, when the time domain is derived: :mod:`hpsnet.analysis.timedomain.derive`).

    The parameter names (:class:`ParameterNames`), node ids and ports (``component.port``, internal
    nodes ``component.internal``; ``.v`` on mechanical ones), signals defined before, and the
    names a component's equations give: a DOF is named after the component carrying its inertia
    (a bare component name), a component variable or a reaction is ``component.NAME`` -- those
    are accepted here and decided by the derivation.  Values are placeholder symbols whose
    dimensions :attr:`dims` holds (a port's potential unit; ``None`` for the names the
    equations give)."""

    def __init__(self, model):
        import sympy as sp

        self.model = model
        self.params = ParameterNames(model)
        self.dims = parameter_dims(model)
        self.fixed: dict = {}
        for nid in model.nodes:
            self._node(nid, nid)
        for (c, p), nid in model.port_node.items():
            self._node(f"{c}.{p}", nid)
        self._owned = sp.Symbol

    def _node(self, name: str, nid: str) -> None:
        import sympy as sp

        kind = self.model.node_kind[nid]
        self.fixed[name] = sp.Symbol(f"node:{nid}")
        self.dims[name] = dimension_of(kind.potential_unit)
        if kind.mechanical:
            self.fixed[name + ".v"] = sp.Symbol(f"node:{nid}.v")
            self.dims[name + ".v"] = dimension_of(f"({kind.potential_unit})/s")

    def owned(self, key: str) -> bool:
        """Whether ``key`` is a name a component's equations may give (a DOF, a variable, a reaction)."""
        head, dot, _ = key.partition(".")
        return head in self.model.components and key not in self.params and (not dot or key not in self.fixed)

    def add_signal(self, name: str, expr, dim) -> None:
        self.fixed[name] = expr
        self.dims[name] = dim

    def __contains__(self, key):
        return key in self.fixed or key in self.params or self.owned(key)

    def __getitem__(self, key):
        if key in self.fixed:
            return self.fixed[key]
        if key in self.params:
            return self.params[key]
        if self.owned(key):
            return self._owned(f"owned:{key}")
        raise KeyError(key)

    def __iter__(self):
        yield from self.params
        yield from (k for k in self.fixed if k not in self.params)
        yield from (c for c in self.model.components if c not in self.fixed)    # the DOFs they may carry

    def __len__(self):
        return len(list(iter(self)))
