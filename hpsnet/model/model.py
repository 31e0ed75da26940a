"""Model files (TOML, SPEC §3): loading, validation, the network graph.

``load(path)`` returns a :class:`Model`: components (instances of library
classes, in file order), the nodes formed by the connections (a networkx
graph of ports whose connected components are the physical nodes), and the
parameter table -- every parameter that is given in the file becomes a named
symbol (a model-level name such as ``K_B``, or ``component.param`` for a
literal), with its SI value.  Everything wrong with the file is reported as a
:class:`~hpsnet.core.errors.ModelError` naming the file and the thing at fault.

The stages of a build are :mod:`hpsnet.model.build`; reductions :mod:`hpsnet.model.reductions`.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hpsnet.core import cache
from hpsnet.core.errors import ModelError
from hpsnet.core.names import suggest
from hpsnet.core.ports import PortKind
from . import library
from .build import build_parts
from .component import Component
from .modelfile import read_text, resolve_extends
from .reductions import reduced  # noqa: F401  (re-exported: hpsnet.model.model.reduced)
from .tableargs import table_file_texts
from .validate import check_set_expressions, validate_file, validate_model
from .values import ComponentValues, ParamValue  # noqa: F401  (re-exported)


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
    #: the ``[parameters]`` entries no component binds (symbols too: expressions may name them, a study vary them)
    free: tuple[str, ...] = ()
    #: what :func:`hpsnet.model.validate.validate_file` validated (a loaded file: its scenarios, reductions, signals)
    checked: dict[str, Any] = field(default_factory=dict)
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

    def rebuild(self, raw: dict, digest: str) -> "Model":
        """A model of this file's libraries from other tables ``raw`` (a reduction's), built by the
        loader and cached under ``digest``."""
        return cached_build(raw, self.file, digest, self.libraries)

    def variant(self, set: dict | None = None, replace: dict | None = None, *, origin: str = "variant") -> "Model":
        """A new model: this one with parameter values set and components replaced, validated
        exactly as the file is (the same loader, bounds, components' ``validate`` and sources'
        expressions: :func:`hpsnet.model.validate.validate_model`; the file's scenarios were
        validated when it was loaded).

        ``set``: ``{name: value}`` with ``name`` a ``[parameters]`` name, ``component.param`` or
        ``fluid.property``, and ``value`` a quantity string, a number (SI) or, for a source's
        expression parameter, an expression of t.  ``replace``: ``{component: table}``, a component
        table as in the file (``type`` and parameters; same ports).  ``origin`` names the request in
        error messages (``"[scenarios.rate_3]"``).  The variant's digest (its cache key) is the
        base's and the request's; a variant built once is unpickled on the next run.
        """
        import copy

        set, replace = dict(set or {}), dict(replace or {})
        if not set and not replace:
            return self
        raw = copy.deepcopy(self.raw)
        _apply_replace(self, raw, replace, origin)
        expressions = [e for e in (_apply_set(self, raw, key, val, origin) for key, val in set.items()) if e]
        digest = _variant_digest(self, set, replace)
        k = cache.key_for_digest(digest, self.libraries)
        hit = cache.get(k, "model")
        if isinstance(hit, Model):          # validated when it was built
            hit.file = self.file
            return hit
        m = _build_variant(self, raw, digest, set, origin)
        if expressions:
            check_set_expressions(m, expressions, origin)
        try:
            validate_model(m)
        except ModelError as exc:
            raise ModelError(exc.message, file=self.file, where=f"{origin} ({exc.where})" if exc.where else origin) from None
        cache.put(k, "model", m)
        return m


def _apply_replace(model: Model, raw: dict, replace: dict, origin: str) -> None:
    comps = raw.setdefault("components", {})
    for cname, table in replace.items():
        if cname not in comps:
            raise model.error(f"replace: no component {cname!r} in the model{suggest(cname, comps)}", where=f"{origin} replace")
        if not isinstance(table, dict) or "type" not in table:
            raise model.error("a replacement is a component table with a 'type'", where=f"{origin} replace {cname!r}")
        comps[cname] = dict(table)


def _apply_set(model: Model, raw: dict, key: str, val, origin: str) -> tuple[str, str] | None:
    """``raw`` with ``key = val`` set; (key, text) when the value is a source's expression."""
    where = f"{origin} set {key!r}"
    comps = raw.setdefault("components", {})
    if isinstance(val, bool) or not isinstance(val, (int, float, str)):
        raise model.error(f"expected a quantity, a number (SI) or an expression of t, got {val!r}", where=where)
    if "." not in key:
        params = raw.get("parameters") or {}
        if key not in params:
            raise model.error(f"unknown parameter {key!r}{suggest(key, params)}; give component.param or a model "
                              f"parameter ({', '.join(params) or 'the model has no [parameters]'})", where=where)
        params[key] = val
        return None
    cname, _, pname = key.partition(".")
    if cname == "fluid" and cname not in comps:
        fluid = raw.get("fluid") or {}
        if pname not in fluid:
            raise model.error(f"the [fluid] table has no {pname!r}{suggest(pname, fluid)}", where=where)
        fluid[pname] = val
        return None
    if cname not in comps:
        raise model.error(f"unknown component {cname!r}{suggest(cname, comps)}", where=where)
    cls = library.resolve(comps[cname].get("type"), model.libraries)
    spec = cls.parameters.get(pname)
    if spec is None:
        raise model.error(f"component {cname!r} ({cls.type_name()}) has no parameter {pname!r}{suggest(pname, cls.parameters)}; "
                          f"parameters: {', '.join(cls.parameters) or 'none'}", where=where)
    comps[cname][pname] = val
    if spec.expression:
        return key, repr(float(val)) if isinstance(val, (int, float)) else val
    return None


def _variant_digest(model: Model, set: dict, replace: dict) -> str:
    import json

    spec_text = json.dumps({"set": set, "replace": replace}, sort_keys=True, default=str)
    spec_text += "\0".join(table_file_texts(replace, Path(model.file).parent))
    return hashlib.sha256(f"{model.digest}\0variant\0{spec_text}".encode()).hexdigest()


def _build_variant(model: Model, raw: dict, digest: str, set: dict, origin: str) -> Model:
    """The variant's model; an error is located at the ``set`` key it comes from, when one does."""
    try:
        return Model(**build_parts(raw, model.file, digest))
    except ModelError as exc:
        hit = [k for k in set if _names_key(model, exc.where or "", k)]
        where = f"{origin} set {hit[0]!r}" if len(hit) == 1 else origin
        raise ModelError(exc.message, file=model.file, where=f"{where} ({exc.where})" if exc.where else where) from None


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
    texts = texts + table_file_texts(raw.get("components"), path.parent)
    digest = hashlib.sha256("\n\0\n".join(texts).encode("utf-8")).hexdigest()
    k = cache.key_for_digest(digest, _libraries(raw))
    hit = cache.get(k, "model")
    if isinstance(hit, Model):          # validated when it was built
        hit.file = fname
        return hit
    try:
        m = build_model(raw, fname, digest)
        m.checked = validate_file(m)
    except ModelError as exc:
        raise exc.located(file=fname)
    cache.put(k, "model", m)
    return m


def as_model(path_or_model) -> "Model":
    """A loaded :class:`Model` as it is, or the model file at a path loaded."""
    return path_or_model if isinstance(path_or_model, Model) else load(path_or_model)


def _libraries(raw) -> tuple[str, ...]:
    meta = raw.get("model", {})
    libs = meta.get("libraries", ()) if isinstance(meta, dict) else ()
    if not isinstance(libs, list) or not all(isinstance(x, str) and x for x in libs):
        libs = ()            # the build reports a malformed list
    return tuple(libs) + library.DEFAULT_LIBRARIES


def build_model(raw: dict, fname: str, digest: str) -> Model:
    """The :class:`Model` of the tables ``raw`` (every check of :mod:`hpsnet.model.build`, and its
    sources' expressions: :func:`hpsnet.model.validate.validate_model`)."""
    m = Model(**build_parts(raw, fname, digest))
    validate_model(m)
    return m


def cached_build(raw: dict, fname: str, digest: str, libraries: tuple[str, ...]) -> "Model":
    """:func:`build_model` through the derivation cache: a model once validated is unpickled (no pint),
    keyed on its content digest and the code of hpsnet and of every library it uses."""
    k = cache.key_for_digest(digest, libraries)
    hit = cache.get(k, "model")
    if isinstance(hit, Model):
        hit.file = fname
        return hit
    m = build_model(raw, fname, digest)
    cache.put(k, "model", m)
    return m


def _names_key(model: "Model", where: str, key: str) -> bool:
    """Whether an error location names the ``set`` key (``K_B``, ``component.param``, ``fluid.x``)
    or a component parameter bound to it."""
    if "." in key:
        c, _, p = key.partition(".")
        return f"component {c!r}" in where and f"parameter {p!r}" in where or f"[fluid] {p!r}" in where
    users = [(c, p) for c, pvs in model.params.items() for p, pv in pvs.items() if pv.symbol == key]
    return f"{key!r}" in where or any(f"component {c!r}" in where and f"parameter {p!r}" in where for c, p in users)
