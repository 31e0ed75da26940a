"""Operating inputs: what components declare, and values for them in SI.

A component declares named *operating inputs* as the difference of two of its ports'
potentials (``operating_inputs = {"twist": ("spool", "sleeve")}`` on a valve, see
:class:`hpsnet.model.component.Component`).  The unit of an input is the potential unit of those
ports' kind (:mod:`hpsnet.core.ports`: ``rot`` -> rad, ``trans`` -> m, ``hyd`` -> Pa), so a value
``"0.5 deg"`` or ``"1 mm"`` is read with the unit the input physically has -- never from its name.

Values come from a model's ``[analysis.operating_point]`` table (:func:`from_model`) or from
the command line (``--input NAME=VALUE``); both go through :func:`resolve`, which rejects a
name no component declares (naming it, and listing the declared ones).
"""
from __future__ import annotations

from dataclasses import dataclass

from hpsnet.core.errors import ModelError
from hpsnet.core.names import suggest
from hpsnet.core.ports import PortKind

TABLE = "[analysis.operating_point]"


@dataclass(frozen=True)
class Declared:
    """One declared operating input: ``name`` = x(component.ports[0]) − x(component.ports[1])."""

    name: str
    component: str
    ports: tuple[str, str]
    kind: PortKind

    @property
    def unit(self) -> str:
        return self.kind.potential_unit


def declared(model) -> dict[str, Declared]:
    """The operating inputs the model's components declare, by name (first declaration wins;
    components declaring one name must agree on its kind)."""
    out: dict[str, Declared] = {}
    for cname, comp in model.components.items():
        kinds = comp.node_kinds()
        for iname, ports in getattr(comp, "operating_inputs", {}).items():
            where = f"component {cname!r} ({comp.type_name()})"
            if not (isinstance(ports, tuple) and len(ports) == 2 and all(p in kinds for p in ports)):
                raise model.error(f"operating input {iname!r} must be a pair of its ports, got {ports!r}", where=where)
            ka, kb = kinds[ports[0]], kinds[ports[1]]
            if ka != kb:
                raise model.error(f"operating input {iname!r} joins ports of different kinds ({ka.name}, {kb.name})", where=where)
            d = Declared(iname, cname, tuple(ports), ka)
            prev = out.setdefault(iname, d)
            if prev.kind != d.kind:
                raise model.error(f"operating input {iname!r} is {d.kind.name} here but {prev.kind.name} in component "
                                  f"{prev.component!r}", where=where)
    return out


def _unknown(model, name, decl, origin) -> ModelError:
    listed = ", ".join(decl) if decl else "none"
    return model.error(f"unknown operating input {name!r}{suggest(str(name), decl)}; the components declare: {listed}",
                       where=origin)


def resolve(model, given: dict | None, *, origin: str = "--input") -> dict[str, float]:
    """``{name: SI value}`` of ``given`` (``{name: number (SI) or quantity string}``), each read in
    the unit of its declared port kind; an undeclared name is an error naming it (``origin``
    says where the values come from: ``"--input"``, the ``[analysis.operating_point]`` table)."""
    from hpsnet.core.units import to_si

    if not given:
        return {}
    decl = declared(model)
    out = {}
    for name, value in given.items():
        if name not in decl:
            raise _unknown(model, name, decl, origin)
        if value is None:
            continue
        if isinstance(value, str):
            try:
                value = float(value)       # a bare number is SI (and needs no unit parser)
            except ValueError:
                pass
        try:
            out[name] = to_si(value, decl[name].unit, what=f"{origin} {name}")
        except ModelError as exc:
            raise exc.located(file=model.file)
    return out


def from_model(model) -> dict[str, float]:
    """The model's ``[analysis.operating_point]`` inputs in SI (``twist = "0.5 deg"`` on a valve's rot ports)."""
    table = (model.raw.get("analysis") or {}).get("operating_point") or {}
    if not isinstance(table, dict):
        raise model.error(f"{TABLE} must be a table of operating inputs, NAME = value "
                          f"(declared: {', '.join(declared(model)) or 'none'})")
    if not table:
        return {}
    from hpsnet.core import cache

    # through the derivation cache (keyed on the model's content): a warm run reads no quantity, so
    # it imports no unit parser (pint); an invalid table raises, and is not stored
    return dict(cache.cached(model, "operating-inputs", lambda: resolve(model, table, origin=TABLE)))


def single(model, name: str | None = None, *, origin: str | None = "--input") -> Declared:
    """The declared input ``name``, or, without a name, the model's only declared input
    (an error listing them when there are several or none)."""
    decl = declared(model)
    if name is not None:
        if name not in decl:
            raise _unknown(model, name, decl, origin)
        return decl[name]
    if len(decl) == 1:
        return next(iter(decl.values()))
    if not decl:
        raise model.error("no component declares an operating input (operating_inputs)", where=origin)
    raise model.error(f"the model declares {len(decl)} operating inputs ({', '.join(decl)}); name one", where=origin)


def parse_assignments(items, *, origin: str = "--input") -> dict[str, str]:
    """``["NAME=VALUE", ...]`` (command-line ``--input``) -> ``{NAME: "VALUE"}`` (later ones win)."""
    out = {}
    for item in items or ():
        name, eq, value = str(item).partition("=")
        name, value = name.strip(), value.strip()
        if not eq or not name or not value:
            raise ModelError(f"{origin} {item!r}: use NAME=VALUE, e.g. {origin} twist=0.5deg")
        out[name] = value
    return out
