"""One validation of a model file: everything any command reads from it, checked when it is loaded.

:func:`validate_model` checks what a model's equations read that the build does not: each source's
expression of t -- its grammar, its names (:class:`hpsnet.model.names.ParameterNames`) and its
dimension against its parameter's unit (:mod:`hpsnet.core.dimensions`).  Every model is built with
it (a file, a variant, a reduction).

:func:`validate_file` (run by :func:`hpsnet.model.model.load`, so by every command, once per file
content: the validated model is cached) adds what the other tables of the file give:

* ``[analysis.operating_point]`` (the declared operating inputs, in their units);
* every ``[analysis.reductions.NAME]`` (the reduced model built);
* ``[analysis.signals]`` and, for every ``[scenarios.NAME]``: its keys and values, its ``set`` and
  ``replace`` applied (:meth:`~hpsnet.model.model.Model.variant`: the scenario's model validated
  as a file is, expression-typed ``set`` values parsed with the scenario model's names and checked
  against their parameter's unit), its signals (grammar, names, dimensional consistency), the names
  of its ``outputs``, ``plot`` panels and ``initial`` states.

A name that only the time-domain derivation decides -- which inertia is a DOF, a component's
variables and reactions, which unknowns are states -- is accepted here when a component could give
it, and checked exactly by :mod:`hpsnet.analysis.timedomain.validate` (``hpsnet check`` for every
scenario; every time-domain command for its own).
"""
from __future__ import annotations

from hpsnet.core import dimensions
from hpsnet.core.errors import ModelError
from hpsnet.core.names import suggest
from .names import NAMES_HINT, ParameterNames, SignalNames, parameter_dims
from .reductions import reduced
from .scenario import model_signals, read_scenario, scenario_model, scenario_names


def validate_model(model) -> None:
    """Each source's expression of the model parsed and its dimension checked against its parameter's unit."""
    exprs = [(c, p, pv.expr) for c, pvs in model.params.items() for p, pv in pvs.items() if pv.expr is not None]
    if not exprs:
        return
    import sympy as sp

    names = ParameterNames(model, t=sp.Symbol("t"))
    dims = parameter_dims(model)
    for cname, pname, text in exprs:
        comp = model.components[cname]
        where = f"component {cname!r} ({comp.type_name()}): parameter {pname!r}"
        names.parameter(cname, pname)                 # parsed (grammar, names; an expression naming itself)
        dimensions.check(text, dims, where=where, file=model.file, unit=comp.parameters[pname].unit)


def check_set_expressions(model, expressions, origin: str) -> None:
    """A variant's expression-typed ``set`` values ``[(component.param, text)]``: parsed with the
    variant's names, their dimension checked against the parameter's unit."""
    import sympy as sp

    from hpsnet.core.expr import parse

    names = ParameterNames(model, t=sp.Symbol("t"))
    dims = parameter_dims(model)
    for key, text in expressions:
        cname, _, pname = key.partition(".")
        where = f"{origin} set {key!r}"
        parse(text, names, where=where, file=model.file)
        dimensions.check(text, dims, where=where, file=model.file, unit=model.components[cname].parameters[pname].unit)


def validate_file(model) -> dict:
    """Everything the commands read from the file, checked (see the module's docstring); returns
    what was validated: ``{"scenarios": [...], "reductions": [...], "signals": [...]}``."""
    from .inputs import TABLE, resolve

    validate_model(model)
    op = (model.raw.get("analysis") or {}).get("operating_point") or {}
    if op:
        resolve(model, op, origin=TABLE)
    reductions = list((model.raw.get("analysis") or {}).get("reductions") or {})
    for name in reductions:
        reduced(model, name)
    signals = model_signals(model.raw)
    check_signals(model, signals)
    scenarios = scenario_names(model.raw)
    for name in scenarios:
        validate_scenario(model, name)
    return {"scenarios": scenarios, "reductions": reductions, "signals": list(signals)}


def validate_scenario(model, name: str):
    """``[scenarios.NAME]`` read, its model built (``set``/``replace``), its signals, outputs, plot
    panels and initial states checked as far as the file decides them; returns the scenario."""
    sc = read_scenario(model.raw, name, model.file)
    run = scenario_model(model, sc)
    where = f"[scenarios.{name}]"
    ns = check_signals(run, sc.signals, f"{where} ")
    for out in sc.outputs or ():
        if out not in ns:
            raise model.error(f"unknown signal {out!r}{suggest(out, list(ns))}; outputs name signals ({', '.join(sc.signals) or 'none'}), "
                              "DOFs (and DOF.v), node ids, ports, component variables, reactions or parameters", where=f"{where} outputs")
    for panel in sc.plot or ():
        for sig in panel:
            _column(run, sc, sig, f"{where} plot", "a plot panel")
    for state in sc.initial:
        _state(run, state, f"{where} initial")
    return sc


def check_signals(model, signals: dict, origin: str = "") -> SignalNames:
    """Each signal parsed (grammar, names as far as the file decides them) and its dimensions checked
    for consistency (``origin``: the scenario, in messages); returns the namespace with the signals in it."""
    if not signals:
        return SignalNames(model)
    from hpsnet.core.expr import parse

    ns = SignalNames(model)
    for sname, text in signals.items():
        where = f"{origin}signals {sname!r}"
        e = parse(text, ns, where=where, file=model.file, hint=NAMES_HINT)
        ns.add_signal(sname, e, dimensions.check(text, ns.dims, where=where, file=model.file))
    return ns


def _column(model, sc, name: str, where: str, what: str) -> None:
    """``name`` may be a column of the scenario's result: one of its outputs, else a signal, a
    hydraulic node id, a DOF (and DOF.v) or a reaction."""
    if sc.outputs is not None:
        if name not in sc.outputs:
            raise model.error(f"unknown signal {name!r} in {what}{suggest(name, sc.outputs)}; the scenario's outputs: "
                              f"{', '.join(sc.outputs) or 'none'}", where=where)
        return
    hyd = [n for n in model.nodes if not model.node_kind[n].mechanical]
    if name in sc.signals or name in hyd or _equation_name(model, name):
        return
    raise model.error(f"unknown signal {name!r} in {what}{suggest(name, list(sc.signals) + hyd)}; the result's columns are "
                      f"DOFs (and DOF.v), hydraulic node ids, reactions and signals ({', '.join(sc.signals) or 'none'})",
                      where=where)


def _state(model, name: str, where: str) -> None:
    """``name`` may be a state: a DOF (and DOF.v), a hydraulic node id or a component variable."""
    hyd = [n for n in model.nodes if not model.node_kind[n].mechanical]
    if name in hyd or _equation_name(model, name):
        return
    raise model.error(f"unknown state {name!r}{suggest(name, hyd)}; states are DOFs (and DOF.v), hydraulic node ids "
                      "and component variables", where=where)


def _equation_name(model, name: str) -> bool:
    """Whether a component's equations could give ``name``: a DOF (the component carrying an inertia, or
    its internal node; with ``.v``), a variable or a reaction -- not a port or a parameter."""
    c, _, rest = name.partition(".")
    comp = model.components.get(c)
    if comp is None:
        return False
    base = rest[:-2] if rest.endswith(".v") else rest
    return base not in comp.ports and rest not in model.params.get(c, {})
