"""Building a model from its TOML tables: every check of the loader, in named stages.

:func:`build_parts` reads the tables of a model file (``[model] extends`` already resolved) and
returns the fields of a :class:`hpsnet.model.model.Model`: sections, libraries, ``[parameters]``,
``[analysis]``, ``[fluid]``, the components (each parameter bound: a symbol, a default, an
expression, a lookup table), the ``[parameters]`` entries no component binds, and the
connections joined into nodes.  Everything wrong is a :class:`~hpsnet.core.errors.ModelError`
naming the thing at fault (the caller adds the file).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hpsnet.core.errors import ModelError
from hpsnet.core.names import suggest
from hpsnet.core.ports import PortKind
from hpsnet.core.units import to_si, unit_quantity
from . import library
from .component import Component
from .tableargs import load_table, table_arguments
from .values import IDENT, IDENT_DOTTED, ComponentValues, ParamValue

SECTIONS = ("model", "parameters", "fluid", "components", "connections", "scenarios", "analysis")


@dataclass
class Store:
    """What the stages share while a model is built: the raw ``[parameters]`` and ``[fluid]``
    tables and the symbols (SI values and units), lookup tables and units of the model
    parameters found so far."""

    mparams_raw: dict
    fluid_raw: dict
    symbols: dict = field(default_factory=dict)
    symbol_units: dict = field(default_factory=dict)
    tables: dict = field(default_factory=dict)
    model_param_unit: dict = field(default_factory=dict)   # model param -> (unit, first user)


def build_parts(raw: dict, fname: str, digest: str) -> dict[str, Any]:
    """The keyword arguments of :class:`hpsnet.model.model.Model` for the tables ``raw``."""
    meta, libraries = sections(raw)
    comps_raw = _components_table(raw)
    mparams_raw = _parameters_table(raw, comps_raw)
    _analysis_tables(raw)
    fluid_raw = _fluid_table(raw, comps_raw)
    store = Store(mparams_raw, fluid_raw)
    components: dict[str, Component] = {}
    params: dict[str, dict[str, ParamValue]] = {}
    for cname, table in comps_raw.items():
        components[cname], params[cname] = component(cname, table, libraries, store, fname)
    free = free_parameters(store)
    nodes, node_kind, port_node, edges = connect(raw.get("connections", []), components)
    scen = raw.get("scenarios", {})
    return dict(file=fname, name=str(meta.get("name", Path(fname).stem)), description=str(meta.get("description", "")),
                components=components, params=params, symbols=store.symbols, symbol_units=store.symbol_units,
                nodes=nodes, node_kind=node_kind, port_node=port_node, edges=edges, raw=raw, digest=digest,
                libraries=libraries, scenarios=scen if isinstance(scen, dict) else {}, fluid=raw.get("fluid", {}),
                tables=store.tables, free=free)


# =========================================================================== sections
def sections(raw: dict) -> tuple[dict, tuple[str, ...]]:
    """The ``[model]`` table and the component libraries, after checking the section names."""
    for key in raw:
        if key not in SECTIONS:
            raise ModelError(f"unknown section [{key}]{suggest(key, SECTIONS)}; sections: {', '.join(sorted(SECTIONS))}")
    meta = raw.get("model", {})
    if not isinstance(meta, dict):
        raise ModelError("[model] must be a table")
    libs = meta.get("libraries", [])
    if not isinstance(libs, list) or not all(isinstance(x, str) and IDENT_DOTTED.match(x) for x in libs):
        raise ModelError("[model] libraries must be a list of importable package names, e.g. [\"mylib\"]", where="[model] libraries")
    for lib in libs:
        library.check_package(lib)
    return meta, tuple(libs) + library.DEFAULT_LIBRARIES


def _components_table(raw: dict) -> dict:
    comps_raw = raw.get("components")
    if not isinstance(comps_raw, dict) or not comps_raw:
        raise ModelError("the model has no [components.NAME] tables")
    return comps_raw


def _parameters_table(raw: dict, comps_raw: dict) -> dict:
    mparams_raw = raw.get("parameters", {})
    if not isinstance(mparams_raw, dict):
        raise ModelError("[parameters] must be a table of NAME = value")
    for pname in mparams_raw:
        if not IDENT.match(pname):
            raise ModelError(f"parameter name {pname!r} is not an identifier", where="[parameters]")
        if pname in comps_raw:
            raise ModelError(f"duplicate name {pname!r}: used for a model parameter and a component", where="[parameters]")
    return mparams_raw


def _analysis_tables(raw: dict) -> None:
    analysis = raw.get("analysis", {})
    if not isinstance(analysis, dict):
        raise ModelError("[analysis] must be a table ([analysis.signals], [analysis.operating_point], ...)", where="[analysis]")
    for key in ("signals", "operating_point", "reductions"):
        if key in analysis and not isinstance(analysis[key], dict):
            raise ModelError(f"[analysis.{key}] must be a table", where=f"[analysis.{key}]")
    if not isinstance(raw.get("scenarios", {}), dict):
        raise ModelError("[scenarios] must be a table of [scenarios.NAME] tables", where="[scenarios]")


def _fluid_table(raw: dict, comps_raw: dict) -> dict:
    fluid_raw = raw.get("fluid", {})
    if not isinstance(fluid_raw, dict):
        raise ModelError("[fluid] must be a table of property = value", where="[fluid]")
    if "fluid" in comps_raw:
        raise ModelError("'fluid' is reserved for the [fluid] table's symbols (fluid.density, ...)", where="component 'fluid'")
    return fluid_raw


# =========================================================================== components
def component(cname: str, table, libraries: tuple[str, ...], store: Store, fname: str) -> tuple[Component, dict]:
    """The component ``cname`` of the file and its parameters' bindings (symbols go to ``store``)."""
    cls, where = _component_class(cname, table, libraries)
    given = {k: v for k, v in table.items() if k != "type"}
    opt_values = _options(cls, given, where)
    for k in given:
        if k not in cls.parameters:
            known = list(cls.parameters) + list(getattr(cls, "options", {}))
            raise ModelError(f"unknown parameter {k!r}{suggest(k, known)}; parameters: {', '.join(known) or 'none'}", where=where)
    pv = {pname: _bind(cname, pname, spec, given, store, where, fname) for pname, spec in cls.parameters.items()}
    cvalues = ComponentValues(store.symbols, pv, opt_values, store.tables)
    for bad, msg in cls.validate(dict(cvalues)):
        raise ModelError(msg, where=f"{where}: parameter {bad!r}")
    return cls(cname, cvalues), pv


def _component_class(cname: str, table, libraries) -> tuple[type[Component], str]:
    where = f"component {cname!r}"
    if not IDENT.match(cname):
        raise ModelError("component names must be identifiers (letters, digits, _)", where=where)
    if not isinstance(table, dict):
        raise ModelError("must be a table with a 'type' key", where=where)
    tname = table.get("type")
    if tname is None:
        raise ModelError("has no 'type'", where=where)
    try:
        cls = library.resolve(tname, libraries)
    except ModelError as exc:
        raise exc.located(where=where)
    return cls, f"component {cname!r} ({cls.type_name()})"


def _options(cls, given: dict, where: str) -> dict:
    """The component's option values (removed from ``given``): the file's, checked, or the defaults."""
    opt_values = {}
    for oname, opt in getattr(cls, "options", {}).items():
        if oname in given:
            oval = given.pop(oname)
            if oval not in opt.choices or isinstance(oval, bool) != any(isinstance(c, bool) for c in opt.choices):
                raise ModelError(f"must be one of {', '.join(repr(c) for c in opt.choices)}, got {oval!r}", where=f"{where}: option {oname!r}")
            opt_values[oname] = oval
        else:
            opt_values[oname] = opt.default
    return opt_values


def _bind(cname: str, pname: str, spec, given: dict, store: Store, where: str, fname: str) -> ParamValue:
    """How one component parameter is bound: the ``[fluid]`` table's value, a default, a lookup
    table, an expression of t, a model parameter or a literal."""
    pwhere = f"{where}: parameter {pname!r}"
    if pname not in given and spec.fluid is not None and spec.fluid in store.fluid_raw:
        return _fluid_value(pname, spec, store, where)
    if pname not in given:
        return _default(pname, spec, where)
    val = given[pname]
    if isinstance(val, dict):        # a lookup table: declared (Param.table) or of model parameters
        tkey = f"{cname}.{pname}"
        names = None
        if spec.table is not None:
            axis_units = tuple(spec.table)
        else:
            names, axis_units = table_arguments(val, spec, pname, store, where, pwhere)
        store.tables[tkey] = load_table({k: v for k, v in val.items() if k != "of" or spec.table is not None},
                                        tkey, axis_units, spec, fname, pwhere)
        return ParamValue(None, table=tkey, of=names)
    if spec.expression:
        if isinstance(val, (int, float)) and not isinstance(val, bool):
            val = repr(to_si(val, spec.unit, what=pwhere))
        if not isinstance(val, str):
            raise ModelError("expected an expression of t (a string) or a number", where=pwhere)
        return ParamValue(None, expr=val)
    return _symbol_value(val, spec, f"{cname}.{pname}", store, where, pwhere)


def _fluid_value(pname: str, spec, store: Store, where: str) -> ParamValue:
    """A fluid property the component omits: the model's ``[fluid]`` table supplies it."""
    fwhere = f"[fluid] {spec.fluid!r} (used by {where}, parameter {pname!r})"
    fval = store.fluid_raw[spec.fluid]
    if isinstance(fval, str) and IDENT.match(fval.strip()) and fval.strip() in store.mparams_raw:
        return _symbol_value(fval, spec, None, store, where, fwhere)     # the [parameters] entry is the symbol
    fsym = f"fluid.{spec.fluid}"
    value = to_si(fval, spec.unit, what=fwhere)
    _check_bounds(value, spec, fwhere)
    store.symbols[fsym] = value
    store.symbol_units[fsym] = spec.unit
    return ParamValue(fsym)


def _default(pname: str, spec, where: str) -> ParamValue:
    if spec.default is None and spec.fluid is not None:
        raise ModelError(f"missing parameter {pname!r} ({spec.doc or 'no description'}, {spec.unit}): "
                         f"give it here or as {spec.fluid!r} in the model's [fluid] table", where=where)
    if spec.default is None:
        raise ModelError(f"missing parameter {pname!r} ({spec.doc or 'no description'}, {spec.unit})", where=where)
    if spec.expression:
        return ParamValue(None, expr=str(spec.default))
    return ParamValue(None, constant=float(spec.default))


def _symbol_value(val, spec, literal: str | None, store: Store, where: str, pwhere: str) -> ParamValue:
    """A parameter given as the name of a ``[parameters]`` entry (that symbol) or as a quantity
    (the symbol ``component.param``)."""
    mparams_raw = store.mparams_raw
    if isinstance(val, str) and IDENT.match(val.strip()) and val.strip() in mparams_raw:
        ref = val.strip()
        prev = store.model_param_unit.get(ref)
        value = to_si(mparams_raw[ref], spec.unit, what=f"{pwhere} = {ref!r} (from [parameters])")
        if prev and prev[0] != spec.unit:
            if unit_quantity(prev[0]).dimensionality != unit_quantity(spec.unit).dimensionality:
                raise ModelError(f"model parameter {ref!r} is used with unit {spec.unit!r} here and {prev[0]!r} by {prev[1]}", where=pwhere)
        store.model_param_unit.setdefault(ref, (spec.unit, where))
        sym = ref
    elif isinstance(val, str) and IDENT.match(val.strip()) and not _looks_like_unit(val.strip()):
        raise ModelError(f"{val!r} is neither a quantity nor a model parameter{suggest(val.strip(), mparams_raw)}", where=pwhere)
    else:
        value = to_si(val, spec.unit, what=pwhere)
        sym = literal
    store.symbols[sym] = value
    store.symbol_units[sym] = spec.unit
    _check_bounds(value, spec, pwhere)
    return ParamValue(sym)


def _check_bounds(value: float, spec, where: str) -> None:
    if spec.positive and not value > 0:
        raise ModelError(f"must be positive, got {value:g} {spec.unit}", where=where)
    if spec.nonnegative and value < 0:
        raise ModelError(f"must not be negative, got {value:g} {spec.unit}", where=where)


def _looks_like_unit(s: str) -> bool:
    """True when a bare identifier is a unit name pint knows (e.g. 'kg')."""
    from hpsnet.core.units import registry

    try:
        registry().Unit(s)
        return True
    except Exception:
        return False


def free_parameters(store: Store) -> tuple[str, ...]:
    """The ``[parameters]`` entries no component binds: each a symbol too, so that every expression
    field can name it and a study can vary it (SPEC §10).  Its unit is its own: a quantity is
    converted to SI base units (``"2 N*m"``: 2, a torque); a bare number is SI with no known unit
    (dimensional analysis leaves it free).  Returns their names."""
    from hpsnet.core.units import quantity_si

    free = []
    for pname, pval in store.mparams_raw.items():
        if pname in store.symbols:
            continue
        store.symbols[pname], store.symbol_units[pname] = quantity_si(pval, what=f"[parameters] {pname!r}")
        free.append(pname)
    return tuple(free)


# =========================================================================== connections -> nodes
def connect(conns, components: dict) -> tuple[dict, dict, dict, list]:
    """(nodes, node kinds, port -> node, port-to-port edges) of the ``[[connections]]``.

    A union-find over ports, written out: the physical nodes are needed on every run, and
    importing networkx costs a quarter of a second on the cold path (``Model.graph`` gives the nx view)."""
    if not isinstance(conns, list):
        raise ModelError("'connections' must be an array of tables: [[connections]] ports = [...]")
    kinds: dict[tuple[str, str], PortKind] = {}
    for cname, comp in components.items():
        kinds.update({(cname, p): k for p, k in comp.ports.items()})
        kinds.update({(cname, i): k for i, k in comp.internal.items()})
    uf = _UnionFind(kinds)
    edges = []
    listed_in: dict[tuple[str, str], int] = {}       # port -> the connection that lists it
    for i, conn in enumerate(conns, 1):
        resolved = _connection_ports(conn, i, components, kinds)
        for r in resolved:
            if r in listed_in:
                raise ModelError(f"port {'.'.join(r)!r} is listed in connection #{listed_in[r]} and in connection #{i}; "
                                 "a node's ports go in one connection (merge the two lists)", where=f"connection #{i}")
            listed_in[r] = i
        for a, b in zip(resolved, resolved[1:]):
            edges.append((a, b))
            uf.join(a, b)
    nodes, node_kind, port_node = _nodes(uf, kinds, components)
    return nodes, node_kind, port_node, edges


class _UnionFind:
    def __init__(self, items):
        self.parent = {n: n for n in items}

    def find(self, a):
        parent = self.parent
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    def join(self, a, b):
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[rb] = ra


def _connection_ports(conn, i: int, components: dict, kinds: dict) -> list[tuple[str, str]]:
    """The ports of connection #i, checked: existing, listed once, of one kind."""
    cwhere = f"connection #{i}"
    ports = conn.get("ports") if isinstance(conn, dict) else None
    if not isinstance(ports, list) or len(ports) < 2 or not all(isinstance(p, str) for p in ports):
        raise ModelError("needs ports = [\"comp.port\", \"comp.port\", ...] with at least two ports", where=cwhere)
    if isinstance(conn, dict) and set(conn) - {"ports"}:
        raise ModelError(f"unknown key(s) {sorted(set(conn) - {'ports'})}", where=cwhere)
    seen = set()
    resolved = []
    for p in ports:
        if p.count(".") != 1:
            raise ModelError(f"{p!r} is not of the form component.port", where=cwhere)
        c, q = p.split(".")
        if c not in components:
            raise ModelError(f"unknown component {c!r} in {p!r}{suggest(c, components)}", where=cwhere)
        comp = components[c]
        if q not in comp.ports:
            hint = " (an internal node cannot be connected)" if q in comp.internal else suggest(q, comp.ports)
            raise ModelError(f"component {c!r} ({comp.type_name()}) has no port {q!r}{hint}; ports: {', '.join(comp.ports) or 'none'}", where=cwhere)
        if (c, q) in seen:
            raise ModelError(f"port {p!r} is listed twice", where=cwhere)
        seen.add((c, q))
        resolved.append((c, q))
    k0 = kinds[resolved[0]]
    for r in resolved[1:]:
        if kinds[r].name != k0.name:
            raise ModelError(f"joins ports of different kinds: {'.'.join(resolved[0])!r} is {k0.name} ({k0.potential}), "
                             f"{'.'.join(r)!r} is {kinds[r].name} ({kinds[r].potential})", where=cwhere)
    return resolved


def _nodes(uf: _UnionFind, kinds: dict, components: dict) -> tuple[dict, dict, dict]:
    """The physical nodes (named after their first port, in file order); an unconnected port is an error."""
    nodes: dict[str, list[tuple[str, str]]] = {}
    port_node: dict[tuple[str, str], str] = {}
    node_kind: dict[str, PortKind] = {}
    order = {n: i for i, n in enumerate(uf.parent)}
    groups: dict = {}
    for n in uf.parent:
        groups.setdefault(uf.find(n), []).append(n)
    for cc in sorted(groups.values(), key=lambda s: min(order[n] for n in s)):
        members = sorted(cc, key=order.get)
        c0, p0 = members[0]
        if len(members) == 1 and p0 in components[c0].ports:
            raise ModelError(f"port '{c0}.{p0}' ({kinds[members[0]].name}) is not connected", where=f"component {c0!r}")
        nid = f"{c0}.{p0}"
        nodes[nid] = members
        node_kind[nid] = kinds[members[0]]
        for m in members:
            port_node[m] = nid
    return nodes, node_kind, port_node
