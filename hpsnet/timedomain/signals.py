"""Derived signals: expressions of states, ports, parameters and t.

Derived signals: ``[analysis.signals]`` (model-wide) and
``[scenarios.NAME.signals]`` (per scenario, adding to / replacing the
model-wide ones), ``name = "expression"``.  Names usable in an expression:
``t``; model parameters (``K_B``) and component parameters
(``cylinder.piston_area``); DOF names (``rack``, ``tyre_L.patch``) and their
velocities (``rack.v``); any port ``component.port`` (its node's angle,
displacement or pressure; ``component.port.v`` for a mechanical velocity);
hydraulic node ids; component variables (``tank.q``); reactions of
single-node constraints (``wheel_input.torque``, ``body.force``); signals
defined before.  Example (``hps_typical``)::

    [analysis.signals]
    twist_angle = "valve.spool - valve.sleeve"
    boost_force = "A_p*(cylinder.A - cylinder.B)"
    cylinder_pressure = "cylinder.A"

:func:`parse_signal` turns such a text into a sympy expression over a namespace
(name -> expression); :func:`hpsnet.timedomain.derive.derive` builds the
namespace of a model.
"""
from __future__ import annotations

import re

from ..errors import ModelError
from ..names import suggest


_DOTTED = re.compile(r"(?<![\w.])([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)+)")


def parse_signal(text: str, namespace: dict, where: str):
    """Parse ``text`` with names from ``namespace`` (name -> sympy expression)."""
    import sympy as sp

    from ..mechanics import _parse_expression

    holders, back = {}, {}

    def rep(mo):
        name = mo.group(1)
        if name not in holders:
            holders[name] = f"__n{len(holders)}"
            back[holders[name]] = name
        return holders[name]

    if not isinstance(text, str):
        raise ModelError(f"expected an expression (string), got {text!r}", where=where)
    t2 = _DOTTED.sub(rep, text)
    plain = set(re.findall(r"(?<![\w.])([A-Za-z_]\w*)", t2))
    allowed = {"t": sp.Symbol("t")}
    for h in holders.values():
        allowed[h] = sp.Symbol(h)
    for n in plain:
        if n in namespace:
            allowed[n] = sp.Symbol(n)
    try:
        expr = _parse_expression(t2, allowed, where)
    except ModelError as exc:
        msg = exc.message
        for h, n in back.items():
            msg = msg.replace(h, n)
        mo = re.search(r"unknown name\(s\) ([^;]+)", msg)
        if mo:
            first = mo.group(1).split(",")[0].strip()
            msg = msg.replace(mo.group(0), mo.group(0) + suggest(first, namespace), 1)
        msg = re.sub(r"; allowed: t and the model parameters", "; names: t, parameters, DOFs (and NAME.v), ports (component.port), "
                     "node ids, component variables, reactions, earlier signals", msg)
        raise ModelError(msg.replace(t2, text), where=where) from None
    unknown = [back.get(s.name, s.name) for s in expr.free_symbols if back.get(s.name, s.name) not in namespace and s.name != "t"]
    if unknown:
        close = "".join(suggest(u, namespace) for u in unknown[:1])
        raise ModelError(f"expression {text!r} uses unknown name(s) {', '.join(sorted(unknown))}{close}", where=where)
    sub = {}
    for s in expr.free_symbols:
        n = back.get(s.name, s.name)
        if n != "t":
            sub[s] = namespace[n]
    return expr.xreplace(sub)
