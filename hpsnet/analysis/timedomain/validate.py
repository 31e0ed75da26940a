"""The time-domain half of the one validation: the names of a scenario that only the derivation decides.

The loader checks everything a model file decides by itself (:mod:`hpsnet.model.validate`, every
command).  Whether a signal's, an output's, a plot panel's or an initial value's name is a DOF, a
component variable, a reaction or a state is decided when the scenario's time-domain system is
derived (:func:`hpsnet.analysis.timedomain.derive.derive`); :func:`check_scenario` derives it (no code
generation) and makes the checks the time-domain commands make -- with the same functions
(:func:`output_expressions`, :func:`check_plot`, :func:`check_initial`, used by
:func:`~hpsnet.analysis.timedomain.compile.compile_time`, :func:`~hpsnet.analysis.timedomain.compile.compiled`
and :func:`~hpsnet.analysis.timedomain.initial.initial_state`).  ``hpsnet check`` runs it for every
scenario (and for the model as written, the scenario of the commands run without one); the names it
finds are cached with the scenario's model, so a second check derives nothing.
"""
from __future__ import annotations

from hpsnet.core import cache
from hpsnet.core.errors import ModelError
from hpsnet.core.names import suggest


def output_expressions(ts, sc, file) -> tuple[list, list]:
    """(names, expressions) of the scenario's result columns (``outputs``, else every signal the
    derivation gives); an unknown name, or one that depends on something that is not a state, is an error."""
    import sympy as sp

    names = sc.outputs if sc.outputs is not None else ts.columns
    exprs = []
    for nme in names:
        if nme not in ts.namespace:
            raise ModelError(f"unknown signal {nme!r}{suggest(nme, ts.namespace)}; signals: {', '.join(ts.columns)}",
                             file=file, where=f"[scenarios.{sc.name}] outputs")
        exprs.append(ts.namespace[nme])
    known = set(ts.params) | set(ts.y) | set(ts.z) | {ts.t}
    for nme, e in zip(names, exprs):
        extra = sp.sympify(e, strict=True).free_symbols - known
        if extra:
            raise ModelError(f"signal {nme!r} depends on {', '.join(sorted(str(x) for x in extra))}, which is not a state "
                             "(a time derivative or an eliminated quantity)", file=file, where=f"signal {nme!r}")
    return list(names), exprs


def check_plot(sc, columns, file) -> None:
    """Every signal a ``plot`` panel names is a column of the result."""
    columns = list(columns)
    for panel in sc.plot or ():
        for name in panel:
            if name not in columns:
                raise ModelError(f"unknown signal {name!r} in a plot panel{suggest(name, columns)}; signals: {', '.join(columns)}",
                                 file=file, where=f"[scenarios.{sc.name}] plot")


def check_initial(sc, states, file) -> None:
    """Every name of the scenario's ``initial`` values is a state."""
    for k in sc.initial:
        if k not in states:
            raise ModelError(f"unknown state {k!r}{suggest(k, states)}; states: {', '.join(states)}", file=file,
                             where=f"[scenarios.{sc.name}] initial")


def check_scenario(model, name: str | None, *, use_cache: bool = True, progress=None) -> dict:
    """Derive the scenario ``name`` (``None``: the model as written, 1 s) and check its signals,
    outputs, plot panels and initial states; returns ``{"columns": [...], "states": [...]}``."""
    from .derive import derive
    from .scenario import read_scenario, scenario_model

    sc = read_scenario(model.raw, name, model.file, t_end=None if name else 1.0)
    run = scenario_model(model, sc)

    def build():
        if progress is not None:
            progress(f"check: deriving the time domain of {('scenario ' + repr(name)) if name else 'the model as written'}")
        try:
            ts = derive(run, sc)
        except ModelError as exc:
            raise exc.located(file=model.file)
        columns, _ = output_expressions(ts, sc, model.file)
        return {"columns": columns, "states": [s.name for s in ts.y]}

    rec = cache.cached(run, f"time-names-{sc.structure_key()}", build, use_cache=use_cache)
    check_plot(sc, rec["columns"], model.file)
    check_initial(sc, rec["states"], model.file)
    return rec
