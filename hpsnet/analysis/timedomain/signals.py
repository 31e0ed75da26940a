"""Derived signals: expressions of states, ports, parameters and t.

Derived signals: ``[analysis.signals]`` (model-wide) and
``[scenarios.NAME.signals]`` (per scenario, adding to / replacing the
model-wide ones), ``name = "expression"``.  Names usable in an expression:
``t``; model parameters (``K_B``, bound to a component parameter or not) and component
parameters (``cylinder.piston_area``, whatever they are bound to: :mod:`hpsnet.model.names`); DOF names (``rack``, ``tyre_L.patch``) and their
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
(name -> expression); :func:`hpsnet.analysis.timedomain.derive.derive` builds the
namespace of a model.
"""
from __future__ import annotations

from hpsnet.core.errors import ModelError
from hpsnet.core.expr import parse as parse_expression
from hpsnet.model.names import NAMES_HINT


def parse_signal(text: str, namespace: dict, where: str):
    """Parse ``text`` (the expression language, :mod:`hpsnet.core.expr`) with names from ``namespace``
    (name -> sympy expression; dotted names such as ``cylinder.A`` are looked up whole)."""
    if not isinstance(text, str):
        raise ModelError(f"expected an expression (string), got {text!r}", where=where)
    return parse_expression(text, namespace, where=where, hint=NAMES_HINT)
