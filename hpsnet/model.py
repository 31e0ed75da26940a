"""Model files (TOML, SPEC §3): loading, validation, the network graph.

``load(path)`` returns a :class:`Model`: components (instances of library
classes, in file order), the nodes formed by the connections (a networkx
graph of ports whose connected components are the physical nodes), and the
parameter table -- every parameter that is given in the file becomes a named
symbol (a model-level name such as ``K_B``, or ``component.param`` for a
literal), with its SI value.  Everything wrong with the file is reported as a
:class:`~hpsnet.errors.ModelError` naming the file and the thing at fault.
"""
from __future__ import annotations

import difflib
import hashlib
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import library
from .component import Component
from .errors import ModelError
from .ports import PortKind
from .units import to_si

IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass
class ParamValue:
    """A component parameter after loading.

    ``symbol``: the name of the symbol it is (``"K_B"`` or ``"torsion_bar.k"``),
    or ``None`` for a default constant; ``value``: SI magnitude; ``expr``: the
    text of an expression of t (sources), else ``None``.
    """

    symbol: str | None
    value: float | None
    expr: str | None = None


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

    def with_values(self, values: dict[str, float]) -> "Model":
        """A shallow copy whose parameter values are updated (same structure)."""
        import copy

        m = copy.copy(self)
        m.symbols = dict(self.symbols)
        for k, v in values.items():
            if k not in m.symbols:
                raise self.error(f"unknown parameter {k!r}; parameters: {', '.join(m.symbols)}")
            m.symbols[k] = float(v)
        return m


def _read_text(path: Path) -> str:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ModelError("no such model file", file=str(path)) from None
    except OSError as exc:
        raise ModelError(f"cannot read: {exc.strerror}", file=str(path)) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise ModelError("not a UTF-8 text file", file=str(path)) from None


def _parse(text: str, fname: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"malformed TOML: {exc}", file=fname) from None


def _merge(base: dict, child: dict) -> dict:
    """Child tables override the base key by key (recursively); arrays and values replace."""
    out = dict(base)
    for k, v in child.items():
        out[k] = _merge(base[k], v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
    return out


def _resolve(path: Path, text: str, seen=()) -> tuple[dict, list[str]]:
    """(raw table with ``[model] extends`` resolved, texts of the file and its ancestors)."""
    raw = _parse(text, str(path))
    ext = (raw.get("model") or {}).get("extends") if isinstance(raw.get("model"), dict) else None
    if ext is None:
        return raw, [text]
    if not isinstance(ext, str):
        raise ModelError("[model] extends must be the path of the base model file", file=str(path))
    base_path = (path.parent / ext).resolve()
    if base_path in seen:
        raise ModelError(f"[model] extends {ext!r} makes a cycle", file=str(path))
    try:
        base_raw, texts = _resolve(base_path, _read_text(base_path), seen + (path.resolve(),))
    except ModelError as exc:
        raise exc.located(file=str(path), where=f"[model] extends = {ext!r}")
    merged = _merge(base_raw, raw)
    merged["model"] = dict(merged.get("model", {}))
    merged["model"].pop("extends", None)
    return merged, texts + [text]


def source_bytes(path) -> bytes:
    """The bytes a derivation of ``path`` depends on: the file and every file it extends (cache key)."""
    path = Path(path)
    _, texts = _resolve(path, _read_text(path))
    return "\n\0\n".join(texts).encode("utf-8")


def load(path: str | Path, *, text: str | None = None) -> Model:
    """Load and validate a model file.

    ``[model] extends = "base.toml"`` (relative to the file) makes the file a variant of
    another: its tables override the base's key by key -- e.g. a file that only changes
    some ``[parameters]`` and keeps the base's components and connections.
    """
    path = Path(path)
    fname = str(path)
    if text is None:
        text = _read_text(path)
    raw, texts = _resolve(path, text)
    try:
        return _build(raw, fname, "\n\0\n".join(texts))
    except ModelError as exc:
        raise exc.located(file=fname)


def _suggest(name: str, options) -> str:
    options = list(options)
    close = difflib.get_close_matches(name, options, n=1)
    if not close:  # case-only typos ('j' for 'J')
        lower = {o.lower(): o for o in options}
        close = [lower[c] for c in difflib.get_close_matches(name.lower(), list(lower), n=1)]
    return f"; did you mean {close[0]!r}?" if close else ""


def _build(raw: dict, fname: str, text: str) -> Model:
    known_sections = {"model", "parameters", "fluid", "components", "connections", "scenarios", "analysis"}
    for key in raw:
        if key not in known_sections:
            raise ModelError(f"unknown section [{key}]{_suggest(key, known_sections)}; sections: {', '.join(sorted(known_sections))}")
    meta = raw.get("model", {})
    if not isinstance(meta, dict):
        raise ModelError("[model] must be a table")
    libraries = tuple(meta.get("libraries", ())) + library.DEFAULT_LIBRARIES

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

    fluid_raw = raw.get("fluid", {})
    if not isinstance(fluid_raw, dict):
        raise ModelError("[fluid] must be a table of property = value", where="[fluid]")
    if "fluid" in comps_raw:
        raise ModelError("'fluid' is reserved for the [fluid] table's symbols (fluid.density, ...)", where="component 'fluid'")

    components: dict[str, Component] = {}
    params: dict[str, dict[str, ParamValue]] = {}
    symbols: dict[str, float] = {}
    symbol_units: dict[str, str] = {}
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
                raise ModelError(f"unknown parameter {k!r}{_suggest(k, known)}; parameters: {plist}", where=where)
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
                pv[pname] = ParamValue(fsym, value)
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
                    pv[pname] = ParamValue(None, None, str(spec.default))
                else:
                    pv[pname] = ParamValue(None, float(spec.default))
                continue
            val = given[pname]
            if spec.expression:
                if isinstance(val, (int, float)) and not isinstance(val, bool):
                    val = repr(float(val))
                if not isinstance(val, str):
                    raise ModelError("expected an expression of t (a string) or a number", where=pwhere)
                pv[pname] = ParamValue(None, None, val)
                continue
            if isinstance(val, str) and IDENT.match(val.strip()) and val.strip() in mparams_raw:
                ref = val.strip()
                prev = model_param_unit.get(ref)
                value = to_si(mparams_raw[ref], spec.unit, what=f"{pwhere} = {ref!r} (from [parameters])")
                if prev and prev[0] != spec.unit:
                    from .units import _unit
                    if _unit(prev[0]).dimensionality != _unit(spec.unit).dimensionality:
                        raise ModelError(f"model parameter {ref!r} is used with unit {spec.unit!r} here and {prev[0]!r} by {prev[1]}", where=pwhere)
                model_param_unit.setdefault(ref, (spec.unit, where))
                symbols[ref] = value
                symbol_units[ref] = spec.unit
                sym = ref
            elif isinstance(val, str) and IDENT.match(val.strip()) and not _looks_like_unit(val.strip()):
                raise ModelError(f"{val!r} is neither a quantity nor a model parameter{_suggest(val.strip(), mparams_raw)}", where=pwhere)
            else:
                value = to_si(val, spec.unit, what=pwhere)
                sym = f"{cname}.{pname}"
                symbols[sym] = value
                symbol_units[sym] = spec.unit
            if spec.positive and not value > 0:
                raise ModelError(f"must be positive, got {value:g} {spec.unit}", where=pwhere)
            if spec.nonnegative and value < 0:
                raise ModelError(f"must not be negative, got {value:g} {spec.unit}", where=pwhere)
            pv[pname] = ParamValue(sym, value)
        cvalues = {k: v.value for k, v in pv.items()}
        cvalues.update(opt_values)
        for bad, msg in cls.validate(cvalues):
            raise ModelError(msg, where=f"{where}: parameter {bad!r}")
        comp = cls(cname, cvalues)
        components[cname] = comp
        params[cname] = pv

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
                raise ModelError(f"unknown component {c!r} in {p!r}{_suggest(c, components)}", where=cwhere)
            comp = components[c]
            if q not in comp.ports:
                hint = " (an internal node cannot be connected)" if q in comp.internal else _suggest(q, comp.ports)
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
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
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
        raise model.error(f"unknown reduction {name!r}{_suggest(name, table)}; the model defines: {', '.join(table) or 'none'} "
                          "([analysis.reductions.NAME] remove = [...], connect = [[...], ...])")
    spec = table[name]
    where = f"[analysis.reductions.{name}]"
    if not isinstance(spec, dict) or set(spec) - {"remove", "connect", "description"}:
        raise model.error("keys: remove = [components], connect = [[ports], ...], description", where=where)
    remove = spec.get("remove", [])
    for c in remove:
        if c not in model.components:
            raise model.error(f"remove: no component {c!r}{_suggest(c, model.components)}", where=where)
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
    raw["connections"] = conns
    try:
        return _build(raw, model.file, "")
    except ModelError as exc:
        raise exc.located(file=model.file, where=where)


def _looks_like_unit(s: str) -> bool:
    """True when a bare identifier is a unit name pint knows (e.g. 'kg')."""
    from .units import registry

    try:
        registry().Unit(s)
        return True
    except Exception:
        return False
