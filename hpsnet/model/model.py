"""Model files (TOML, SPEC §3): loading, validation, the network graph.

``load(path)`` returns a :class:`Model`: components (instances of library
classes, in file order), the nodes formed by the connections (a networkx
graph of ports whose connected components are the physical nodes), and the
parameter table -- every parameter that is given in the file becomes a named
symbol (a model-level name such as ``K_B``, or ``component.param`` for a
literal), with its SI value.  Everything wrong with the file is reported as a
:class:`~hpsnet.core.errors.ModelError` naming the file and the thing at fault.
"""
from __future__ import annotations

import difflib
import hashlib
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hpsnet.core import cache
from . import library
from .component import Component
from hpsnet.core.errors import ModelError
from hpsnet.core.ports import PortKind
from .modelfile import read_text, resolve_extends
from hpsnet.core.names import suggest
from hpsnet.core.units import to_si, unit_quantity

IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
IDENT_DOTTED = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


@dataclass(frozen=True)
class ParamValue:
    """How a component parameter is bound after loading -- never its value twice.

    ``symbol``: the name of the model symbol it is (``"K_B"``, ``"torsion_bar.k"``,
    ``"fluid.density"``), whose SI value lives only in ``Model.symbols``;
    ``constant``: the SI value of a default the file does not give (not a symbol);
    ``expr``: the text of an expression of t (sources); ``table``: the key of a lookup table in
    ``Model.tables`` (``"gear.ratio"``).  Exactly one is set.  ``of``: for a parameter that is
    not declared a table but is given as one, the names of its arguments (model parameters, or
    ``t`` for a source's expression).
    """

    symbol: str | None
    constant: float | None = None
    expr: str | None = None
    table: str | None = None
    of: tuple | None = None


class ComponentValues(Mapping):
    """A component's parameter values and options, read through the model's single store.

    ``comp.values["k"]`` is ``Model.symbols[symbol]`` for a given parameter, the default for
    an omitted one, ``None`` for an expression; options are held here (they are no symbols).
    """

    def __init__(self, symbols: dict, params: dict, options: dict, tables: dict | None = None):
        self._symbols, self._params, self._options = symbols, params, options
        self._tables = tables if tables is not None else {}

    def __getitem__(self, key):
        if key in self._options:
            return self._options[key]
        pv = self._params[key]
        if pv.symbol is not None:
            return self._symbols[pv.symbol]
        if pv.of and "t" not in pv.of:          # a table of model parameters: its value at theirs
            return float(self._tables[pv.table](*[self._symbols[n] for n in pv.of]))
        return pv.constant

    def __iter__(self):
        yield from self._params
        yield from (k for k in self._options if k not in self._params)

    def __len__(self):
        return len(self._params) + len([k for k in self._options if k not in self._params])


@dataclass
class Model:
    file: str
    name: str
    description: str
    components: dict[str, Component]
    params: dict[str, dict[str, ParamValue]]          # component -> param -> value
    symbols: dict[str, float]                          # symbol name -> SI value (the model's parameters)
    symbol_units: dict[str, str]
    nodes: dict[str, list[tuple[str, str]]]            # node id -> [(component, port-or-internal)]
    node_kind: dict[str, PortKind]
    port_node: dict[tuple[str, str], str]
    edges: list[tuple[tuple[str, str], tuple[str, str]]]   # port-to-port joins from the connections
    raw: dict[str, Any]
    digest: str
    libraries: tuple[str, ...] = library.DEFAULT_LIBRARIES
    scenarios: dict[str, Any] = field(default_factory=dict)
    fluid: dict[str, Any] = field(default_factory=dict)
    #: the lookup tables the file gives (:class:`hpsnet.core.tables.Table`), by ``component.param``;
    #: their content is part of ``digest``
    tables: dict[str, Any] = field(default_factory=dict)
    #: the flattened equations (:func:`hpsnet.assembly.flatten.flatten`), built on first use
    _flat: Any = field(default=None, repr=False, compare=False)

    @property
    def graph(self):
        """The network as a networkx graph: one vertex per port (``(component, port)``), edges from
        the connections, plus an edge between the ports of each component (attribute ``component``).
        Its vertex sets joined by connections are the physical nodes."""
        import networkx as nx

        g = nx.Graph()
        for c, comp in self.components.items():
            names = list(comp.ports) + list(comp.internal)
            for n in names:
                g.add_node((c, n), kind=comp.node_kinds()[n].name)
            for a, b in zip(names, names[1:]):
                g.add_edge((c, a), (c, b), component=c)
        for a, b in self.edges:
            g.add_edge(a, b, component=None)
        return g

    def error(self, message: str, where: str | None = None) -> ModelError:
        return ModelError(message, file=self.file, where=where)

    def __getstate__(self):
        state = dict(self.__dict__)
        state.pop("_flat", None)         # derived symbols are rebuilt, never pickled with the model
        return state

    def with_values(self, values: dict[str, float]) -> "Model":
        """The model with parameter values changed, by symbol name (``K_B``, ``torsion_bar.k``,
        ``fluid.density``): :meth:`variant` with ``set = values``."""
        return self.variant(set=values)

    def variant(self, set: dict | None = None, replace: dict | None = None, *, origin: str = "variant") -> "Model":
        """A new model: this one with parameter values set and components replaced, validated
        exactly as the file is (the same loader, bounds and ``validate``).

        ``set``: ``{name: value}`` with ``name`` a ``[parameters]`` name, ``component.param`` or
        ``fluid.property``, and ``value`` a quantity string, a number (SI) or, for a source's
        expression parameter, an expression of t.  ``replace``: ``{component: table}``, a component
        table as in the file (``type`` and parameters; same ports).  ``origin`` names the request in
        error messages (``"[scenarios.rate_3]"``).  The variant's digest (its cache key) is the
        base's and the request's; a variant built once is unpickled on the next run.
        """
        import copy
        import json

        set, replace = dict(set or {}), dict(replace or {})
        if not set and not replace:
            return self
        raw = copy.deepcopy(self.raw)
        comps = raw.setdefault("components", {})
        for cname, table in replace.items():
            if cname not in comps:
                raise self.error(f"replace: no component {cname!r} in the model{suggest(cname, comps)}", where=f"{origin} replace")
            if not isinstance(table, dict) or "type" not in table:
                raise self.error("a replacement is a component table with a 'type'", where=f"{origin} replace {cname!r}")
            comps[cname] = dict(table)
        expressions = []
        for key, val in set.items():
            where = f"{origin} set {key!r}"
            if isinstance(val, bool) or not isinstance(val, (int, float, str)):
                raise self.error(f"expected a quantity, a number (SI) or an expression of t, got {val!r}", where=where)
            if "." not in key:
                params = raw.get("parameters") or {}
                if key not in params:
                    raise self.error(f"unknown parameter {key!r}{suggest(key, params)}; give component.param or a model "
                                     f"parameter ({', '.join(params) or 'the model has no [parameters]'})", where=where)
                params[key] = val
                continue
            cname, _, pname = key.partition(".")
            if cname == "fluid" and cname not in comps:
                fluid = raw.get("fluid") or {}
                if pname not in fluid:
                    raise self.error(f"the [fluid] table has no {pname!r}{suggest(pname, fluid)}", where=where)
                fluid[pname] = val
                continue
            if cname not in comps:
                raise self.error(f"unknown component {cname!r}{suggest(cname, comps)}", where=where)
            cls = library.resolve(comps[cname].get("type"), self.libraries)
            spec = cls.parameters.get(pname)
            if spec is None:
                raise self.error(f"component {cname!r} ({cls.type_name()}) has no parameter {pname!r}{suggest(pname, cls.parameters)}; "
                                 f"parameters: {', '.join(cls.parameters) or 'none'}", where=where)
            comps[cname][pname] = val
            if spec.expression:
                expressions.append((key, repr(float(val)) if isinstance(val, (int, float)) else val))
        spec_text = json.dumps({"set": set, "replace": replace}, sort_keys=True, default=str)
        spec_text += "\0".join(_table_file_texts(replace, Path(self.file).parent))
        digest = hashlib.sha256(f"{self.digest}\0variant\0{spec_text}".encode()).hexdigest()
        k = cache.key_for_digest(digest, self.libraries)
        hit = cache.get(k, "model")
        if isinstance(hit, Model):          # validated when it was built
            hit.file = self.file
            return hit
        try:
            m = _build(raw, self.file, digest)
        except ModelError as exc:
            hit = [k for k in set if _names_key(self, exc.where or "", k)]
            where = f"{origin} set {hit[0]!r}" if len(hit) == 1 else origin
            raise ModelError(exc.message, file=self.file, where=f"{where} ({exc.where})" if exc.where else where) from None
        if expressions:
            from hpsnet.core.expr import parse as parse_expression

            allowed = _expression_names(m)
            for key, text in expressions:
                parse_expression(text, allowed, where=f"{origin} set {key!r}", file=self.file)
        cache.put(k, "model", m)
        return m


def load(path: str | Path, *, text: str | None = None) -> Model:
    """Load and validate a model file.

    ``[model] extends = "base.toml"`` (relative to the file) makes the file a variant of
    another: its tables override the base's key by key -- e.g. a file that only changes
    some ``[parameters]`` and keeps the base's components and connections.
    """
    path = Path(path)
    fname = str(path)
    if text is None:
        text = read_text(path)
    raw, texts = resolve_extends(path, text)
    texts = texts + _table_file_texts(raw.get("components"), path.parent)
    digest = hashlib.sha256("\n\0\n".join(texts).encode("utf-8")).hexdigest()
    try:
        return _cached_build(raw, fname, digest, _libraries(raw))
    except ModelError as exc:
        raise exc.located(file=fname)


def as_model(path_or_model) -> "Model":
    """A loaded :class:`Model` as it is, or the model file at a path loaded."""
    return path_or_model if isinstance(path_or_model, Model) else load(path_or_model)


def _libraries(raw) -> tuple[str, ...]:
    meta = raw.get("model", {})
    libs = meta.get("libraries", ()) if isinstance(meta, dict) else ()
    if not isinstance(libs, list) or not all(isinstance(x, str) and x for x in libs):
        libs = ()            # _build reports a malformed list
    return tuple(libs) + library.DEFAULT_LIBRARIES


def _load_table(val: dict, key: str, axis_units: tuple, spec, fname: str, where: str):
    """The :class:`hpsnet.core.tables.Table` a parameter's TOML table gives, its values checked finite and
    within the parameter's bounds (one-line errors naming the file and the parameter)."""
    from hpsnet.core.table_reading import check_values, from_spec

    tab = from_spec(val, name=key, axis_units=axis_units, unit=spec.unit, base_dir=Path(fname).parent,
                    file=fname, where=where)
    try:
        check_values(tab.values, "y", lambda m: ModelError(m, file=fname, where=where))
        tab.check_bounds(positive=spec.positive, nonnegative=spec.nonnegative)
    except ModelError as exc:
        raise ModelError(exc.message, file=fname, where=where) from None
    return tab


def _cached_build(raw: dict, fname: str, digest: str, libraries: tuple[str, ...]) -> "Model":
    """``_build`` through the derivation cache: a model once validated is unpickled (no pint),
    keyed on its content digest and the code of hpsnet and of every library it uses."""
    k = cache.key_for_digest(digest, libraries)
    hit = cache.get(k, "model")
    if isinstance(hit, Model):
        hit.file = fname
        return hit
    m = _build(raw, fname, digest)
    cache.put(k, "model", m)
    return m


def _build(raw: dict, fname: str, digest: str) -> Model:
    known_sections = {"model", "parameters", "fluid", "components", "connections", "scenarios", "analysis"}
    for key in raw:
        if key not in known_sections:
            raise ModelError(f"unknown section [{key}]{suggest(key, known_sections)}; sections: {', '.join(sorted(known_sections))}")
    meta = raw.get("model", {})
    if not isinstance(meta, dict):
        raise ModelError("[model] must be a table")
    libs = meta.get("libraries", [])
    if not isinstance(libs, list) or not all(isinstance(x, str) and IDENT_DOTTED.match(x) for x in libs):
        raise ModelError("[model] libraries must be a list of importable package names, e.g. [\"mylib\"]", where="[model] libraries")
    for lib in libs:
        library.check_package(lib)
    libraries = tuple(libs) + library.DEFAULT_LIBRARIES

    comps_raw = raw.get("components")
    if not isinstance(comps_raw, dict) or not comps_raw:
        raise ModelError("the model has no [components.NAME] tables")
    mparams_raw = raw.get("parameters", {})
    if not isinstance(mparams_raw, dict):
        raise ModelError("[parameters] must be a table of NAME = value")
    for pname in mparams_raw:
        if not IDENT.match(pname):
            raise ModelError(f"parameter name {pname!r} is not an identifier", where="[parameters]")
        if pname in comps_raw:
            raise ModelError(f"duplicate name {pname!r}: used for a model parameter and a component", where="[parameters]")

    analysis = raw.get("analysis", {})
    if not isinstance(analysis, dict):
        raise ModelError("[analysis] must be a table ([analysis.signals], [analysis.operating_point], ...)", where="[analysis]")
    for key in ("signals", "operating_point", "reductions"):
        if key in analysis and not isinstance(analysis[key], dict):
            raise ModelError(f"[analysis.{key}] must be a table", where=f"[analysis.{key}]")
    if not isinstance(raw.get("scenarios", {}), dict):
        raise ModelError("[scenarios] must be a table of [scenarios.NAME] tables", where="[scenarios]")

    fluid_raw = raw.get("fluid", {})
    if not isinstance(fluid_raw, dict):
        raise ModelError("[fluid] must be a table of property = value", where="[fluid]")
    if "fluid" in comps_raw:
        raise ModelError("'fluid' is reserved for the [fluid] table's symbols (fluid.density, ...)", where="component 'fluid'")

    components: dict[str, Component] = {}
    params: dict[str, dict[str, ParamValue]] = {}
    symbols: dict[str, float] = {}
    symbol_units: dict[str, str] = {}
    tables: dict[str, Any] = {}
    model_param_unit: dict[str, tuple[str, str]] = {}   # model param -> (unit, first user)

    for cname, table in comps_raw.items():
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
        where = f"component {cname!r} ({cls.type_name()})"
        given = {k: v for k, v in table.items() if k != "type"}
        options = getattr(cls, "options", {})
        opt_values = {}
        for oname, opt in options.items():
            if oname in given:
                oval = given.pop(oname)
                if oval not in opt.choices or isinstance(oval, bool) != any(isinstance(c, bool) for c in opt.choices):
                    raise ModelError(f"must be one of {', '.join(repr(c) for c in opt.choices)}, got {oval!r}", where=f"{where}: option {oname!r}")
                opt_values[oname] = oval
            else:
                opt_values[oname] = opt.default
        for k in given:
            if k not in cls.parameters:
                known = list(cls.parameters) + list(options)
                plist = ", ".join(known) or "none"
                raise ModelError(f"unknown parameter {k!r}{suggest(k, known)}; parameters: {plist}", where=where)
        pv: dict[str, ParamValue] = {}
        for pname, spec in cls.parameters.items():
            pwhere = f"{where}: parameter {pname!r}"
            if pname not in given and spec.fluid is not None and spec.fluid in fluid_raw:
                # a fluid property the component omits: the model's [fluid] table supplies it
                fsym = f"fluid.{spec.fluid}"
                fwhere = f"[fluid] {spec.fluid!r} (used by {where}, parameter {pname!r})"
                fval = fluid_raw[spec.fluid]
                if isinstance(fval, str) and IDENT.match(fval.strip()) and fval.strip() in mparams_raw:
                    fval = mparams_raw[fval.strip()]
                value = to_si(fval, spec.unit, what=fwhere)
                if spec.positive and not value > 0:
                    raise ModelError(f"must be positive, got {value:g} {spec.unit}", where=fwhere)
                if spec.nonnegative and value < 0:
                    raise ModelError(f"must not be negative, got {value:g} {spec.unit}", where=fwhere)
                symbols[fsym] = value
                symbol_units[fsym] = spec.unit
                pv[pname] = ParamValue(fsym)
                continue
            if pname not in given:
                if spec.default is None and spec.fluid is not None:
                    raise ModelError(
                        f"missing parameter {pname!r} ({spec.doc or 'no description'}, {spec.unit}): "
                        f"give it here or as {spec.fluid!r} in the model's [fluid] table",
                        where=where,
                    )
                if spec.default is None:
                    raise ModelError(f"missing parameter {pname!r} ({spec.doc or 'no description'}, {spec.unit})", where=where)
                if spec.expression:
                    pv[pname] = ParamValue(None, expr=str(spec.default))
                else:
                    pv[pname] = ParamValue(None, constant=float(spec.default))
                continue
            val = given[pname]
            if isinstance(val, dict):        # a lookup table: declared (Param.table) or of model parameters
                tkey = f"{cname}.{pname}"
                names = None
                if spec.table is not None:
                    axis_units = tuple(spec.table)
                else:
                    names, axis_units = _table_arguments(val, spec, pname, mparams_raw, symbols, symbol_units,
                                                         model_param_unit, where, pwhere)
                tables[tkey] = _load_table({k: v for k, v in val.items() if k != "of" or spec.table is not None},
                                           tkey, axis_units, spec, fname, pwhere)
                pv[pname] = ParamValue(None, table=tkey, of=names)
                continue
            if spec.expression:
                if isinstance(val, (int, float)) and not isinstance(val, bool):
                    val = repr(to_si(val, spec.unit, what=pwhere))
                if not isinstance(val, str):
                    raise ModelError("expected an expression of t (a string) or a number", where=pwhere)
                pv[pname] = ParamValue(None, expr=val)
                continue
            if isinstance(val, str) and IDENT.match(val.strip()) and val.strip() in mparams_raw:
                ref = val.strip()
                prev = model_param_unit.get(ref)
                value = to_si(mparams_raw[ref], spec.unit, what=f"{pwhere} = {ref!r} (from [parameters])")
                if prev and prev[0] != spec.unit:
                    if unit_quantity(prev[0]).dimensionality != unit_quantity(spec.unit).dimensionality:
                        raise ModelError(f"model parameter {ref!r} is used with unit {spec.unit!r} here and {prev[0]!r} by {prev[1]}", where=pwhere)
                model_param_unit.setdefault(ref, (spec.unit, where))
                symbols[ref] = value
                symbol_units[ref] = spec.unit
                sym = ref
            elif isinstance(val, str) and IDENT.match(val.strip()) and not _looks_like_unit(val.strip()):
                raise ModelError(f"{val!r} is neither a quantity nor a model parameter{suggest(val.strip(), mparams_raw)}", where=pwhere)
            else:
                value = to_si(val, spec.unit, what=pwhere)
                sym = f"{cname}.{pname}"
                symbols[sym] = value
                symbol_units[sym] = spec.unit
            if spec.positive and not value > 0:
                raise ModelError(f"must be positive, got {value:g} {spec.unit}", where=pwhere)
            if spec.nonnegative and value < 0:
                raise ModelError(f"must not be negative, got {value:g} {spec.unit}", where=pwhere)
            pv[pname] = ParamValue(sym)
        cvalues = ComponentValues(symbols, pv, opt_values, tables)
        for bad, msg in cls.validate(dict(cvalues)):
            raise ModelError(msg, where=f"{where}: parameter {bad!r}")
        comp = cls(cname, cvalues)
        components[cname] = comp
        params[cname] = pv
    # a plain-number [parameters] entry that no component binds is a symbol too (SI), so an
    # expression can name it (the FMU export's inputs: hpsnet.outputs.fmu)
    for pname, pval in mparams_raw.items():
        if pname not in symbols and isinstance(pval, (int, float)) and not isinstance(pval, bool):
            symbols[pname] = float(pval)
            symbol_units[pname] = ""

    # ---- connections -> nodes -------------------------------------------------
    conns = raw.get("connections", [])
    if not isinstance(conns, list):
        raise ModelError("'connections' must be an array of tables: [[connections]] ports = [...]")
    # union-find over ports (written out: the physical nodes are needed on every run, and
    # importing networkx costs a quarter of a second on the cold path; Model.graph gives the nx view)
    kinds: dict[tuple[str, str], PortKind] = {}
    parent: dict[tuple[str, str], tuple[str, str]] = {}
    for cname, comp in components.items():
        for pname, kind in comp.ports.items():
            parent[(cname, pname)] = (cname, pname)
            kinds[(cname, pname)] = kind
        for iname, kind in comp.internal.items():
            parent[(cname, iname)] = (cname, iname)
            kinds[(cname, iname)] = kind

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    edges = []
    listed_in: dict[tuple[str, str], int] = {}       # port -> the connection that lists it
    for i, conn in enumerate(conns, 1):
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
                raise ModelError(
                    f"joins ports of different kinds: {'.'.join(resolved[0])!r} is {k0.name} ({k0.potential}), "
                    f"{'.'.join(r)!r} is {kinds[r].name} ({kinds[r].potential})",
                    where=cwhere,
                )
        for r in resolved:
            if r in listed_in:
                raise ModelError(f"port {'.'.join(r)!r} is listed in connection #{listed_in[r]} and in connection #{i}; "
                                 "a node's ports go in one connection (merge the two lists)", where=cwhere)
            listed_in[r] = i
        for a, b in zip(resolved, resolved[1:]):
            edges.append((a, b))
            ra, rb = find(a), find(b)
            if ra != rb:
                parent[rb] = ra

    nodes: dict[str, list[tuple[str, str]]] = {}
    port_node: dict[tuple[str, str], str] = {}
    node_kind: dict[str, PortKind] = {}
    order = {n: i for i, n in enumerate(parent)}
    groups: dict = {}
    for n in parent:
        groups.setdefault(find(n), []).append(n)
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

    scen = raw.get("scenarios", {})
    return Model(
        file=fname,
        name=str(meta.get("name", Path(fname).stem)),
        description=str(meta.get("description", "")),
        components=components,
        params=params,
        symbols=symbols,
        symbol_units=symbol_units,
        nodes=nodes,
        node_kind=node_kind,
        port_node=port_node,
        edges=edges,
        raw=raw,
        digest=digest,
        libraries=libraries,
        scenarios=scen if isinstance(scen, dict) else {},
        fluid=raw.get("fluid", {}),
        tables=tables,
    )


def reduced(model: Model, name: str) -> Model:
    """The model as reduced by ``[analysis.reductions.NAME]``: ``remove`` = components taken out
    (their ports drop out of the connections), ``connect`` = extra connections (lists of ports).

    This is how a layout states a simplification an analysis needs -- e.g. the thesis's
    chapter-5 circuit, which keeps only the high-pressure line (the low-pressure side at tank
    pressure) -- without a second model file.
    """
    import copy

    table = ((model.raw.get("analysis") or {}).get("reductions") or {})
    if name not in table:
        raise model.error(f"unknown reduction {name!r}{suggest(name, table)}; the model defines: {', '.join(table) or 'none'} "
                          "([analysis.reductions.NAME] remove = [...], connect = [[...], ...])")
    spec = table[name]
    where = f"[analysis.reductions.{name}]"
    if not isinstance(spec, dict) or set(spec) - {"remove", "connect", "description"}:
        raise model.error("keys: remove = [components], connect = [[ports], ...], description", where=where)
    remove = spec.get("remove", [])
    for c in remove:
        if c not in model.components:
            raise model.error(f"remove: no component {c!r}{suggest(c, model.components)}", where=where)
    raw = copy.deepcopy(model.raw)
    for c in remove:
        raw["components"].pop(c)
    conns = []
    for conn in raw.get("connections", []):
        ports = [p for p in conn.get("ports", []) if p.split(".")[0] not in remove]
        if len(ports) >= 2:
            conns.append({"ports": ports})
    for extra in spec.get("connect", []):
        if not isinstance(extra, list) or len(extra) < 2:
            raise model.error("connect entries are lists of at least two ports", where=where)
        conns.append({"ports": list(extra)})
    raw["connections"] = _merge_connections(conns)
    try:
        digest = hashlib.sha256(f"{model.digest}\0reduction\0{name}".encode()).hexdigest()
        return _cached_build(raw, model.file, digest, model.libraries)
    except ModelError as exc:
        raise exc.located(file=model.file, where=where)


def _merge_connections(conns: list[dict]) -> list[dict]:
    """Connections sharing a port merged into one (a reduction's ``connect`` joins ports to nodes that
    exist: in a file, a port in two connections is an error)."""
    out: list[list] = []
    for conn in conns:
        if not all(isinstance(p, str) for p in conn["ports"]):
            out.append(list(conn["ports"]))        # _build reports it
            continue
        ports = list(dict.fromkeys(conn["ports"]))
        hit = [k for k, group in enumerate(out) if set(ports) & {g for g in group if isinstance(g, str)}]
        for k in reversed(hit):
            ports = [p for p in out.pop(k) if p not in ports] + ports
        out.append(ports)
    return [{"ports": p} for p in out]


def _table_arguments(val: dict, spec, pname: str, mparams_raw: dict, symbols: dict, symbol_units: dict,
                     model_param_unit: dict, where: str, pwhere: str) -> tuple[tuple, tuple]:
    """(argument names, SI axis units) of a parameter that is not declared a table but is given as
    one: ``of = "NAME"`` (or two names, a 2-D table) of ``[parameters]`` entries, or ``t`` (the
    default for a source's expression).  The model parameters an axis names become symbols with
    the SI unit of the axis's ``x_unit``/``x2_unit``."""
    of = val.get("of", "t" if spec.expression else None)
    if of is None:
        raise ModelError(f"a table for {pname!r} (not declared a table by its component) needs of = \"NAME\", the "
                         f"[parameters] entry it is a table of ({', '.join(mparams_raw) or 'the model has no [parameters]'})",
                         where=pwhere)
    names = [of] if isinstance(of, str) else of
    if not isinstance(names, list) or not 1 <= len(names) <= 2 or not all(isinstance(n, str) for n in names):
        raise ModelError(f"of must name one or two model parameters, got {of!r}", where=pwhere)
    from hpsnet.core.units import registry

    axis_units = []
    for n, uk in zip(names, ("x_unit", "x2_unit")):
        n = n.strip()
        if n == "t":
            if not spec.expression:
                raise ModelError(f"{pname!r} is a constant parameter: a table of t is for a source's expression", where=pwhere)
            axis_units.append("s")
            continue
        if n not in mparams_raw:
            raise ModelError(f"of = {n!r} is not a model parameter{suggest(n, mparams_raw)}; [parameters]: "
                             f"{', '.join(mparams_raw) or 'none'}", where=pwhere)
        xu = val.get(uk)
        if not isinstance(xu, str):
            raise ModelError(f"give {uk} = \"...\": the unit of the axis {n!r}", where=pwhere)
        try:
            q = unit_quantity(xu.strip())
            au = f"{q.to_base_units().units:~}"
            registry().Quantity(1.0, au)
        except Exception:
            raise ModelError(f"{uk} = {xu!r} is not a unit", where=pwhere) from None
        prev = model_param_unit.get(n)
        if prev and unit_quantity(prev[0]).dimensionality != unit_quantity(au).dimensionality:
            raise ModelError(f"model parameter {n!r} is used with unit {au!r} here and {prev[0]!r} by {prev[1]}", where=pwhere)
        if n not in symbols:
            symbols[n] = to_si(mparams_raw[n], au, what=f"{pwhere}: of = {n!r} (from [parameters])")
            symbol_units[n] = au
        model_param_unit.setdefault(n, (au, where))
        axis_units.append(au)
    return tuple(n.strip() for n in names), tuple(axis_units)


def _table_file_texts(components, base_dir: Path) -> list[str]:
    """The contents of the CSV files the component tables name (relative to ``base_dir``), for
    the model's digest: editing a table file re-derives.  A file that cannot be read contributes
    a marker (loading reports it)."""
    from hpsnet.core.files import read_bytes
    from hpsnet.core.table_reading import table_files

    out = []
    if not isinstance(components, dict):
        return out
    for cname, table in components.items():
        if not isinstance(table, dict):
            continue
        for pname, val in table.items():
            for rel in table_files(val):
                try:
                    data = read_bytes(base_dir / rel)
                    out.append(f"table {cname}.{pname} {rel}\0" + hashlib.sha256(data).hexdigest())
                except OSError:
                    out.append(f"table {cname}.{pname} {rel}\0unreadable")
    return out


def _looks_like_unit(s: str) -> bool:
    """True when a bare identifier is a unit name pint knows (e.g. 'kg')."""
    from hpsnet.core.units import registry

    try:
        registry().Unit(s)
        return True
    except Exception:
        return False


def _names_key(model: "Model", where: str, key: str) -> bool:
    """Whether an error location names the ``set`` key (``K_B``, ``component.param``, ``fluid.x``)
    or a component parameter bound to it."""
    if "." in key:
        c, _, p = key.partition(".")
        return f"component {c!r}" in where and f"parameter {p!r}" in where or f"[fluid] {p!r}" in where
    users = [(c, p) for c, pvs in model.params.items() for p, pv in pvs.items() if pv.symbol == key]
    return f"{key!r}" in where or any(f"component {c!r}" in where and f"parameter {p!r}" in where for c, p in users)


def _expression_names(model: "Model") -> dict:
    import sympy as sp

    names = {n: sp.Symbol(n) for n in model.symbols}
    names["t"] = sp.Symbol("t")
    return names
