"""The declarative component base.

A component class states, like a Modelica model:

* ``ports``     – ``{name: PortKind}``; every port must be connected;
* ``internal``  – ``{name: PortKind}`` internal nodes the component owns
  (a tyre's contact patch); an internal node that carries inertia becomes a
  DOF named ``component.internal``;
* ``parameters`` – ``{name: Param(unit, ...)}`` with units and bounds;
* ``equations(self, eq)`` – the physics, written with the symbols that the
  :class:`Equations` context hands out: ``eq.x(port)``, ``eq.v(port)``,
  ``eq.a(port)`` (potential and its first two time derivatives at the node of
  a port), ``eq.flow(port, expr)`` (the flow into the component at that
  port), ``eq.constraint(expr)`` (an ideal holonomic constraint
  ``expr = 0``; the component's port flows are then the reactions, which do
  no virtual work), and ``eq.sym`` (the sympy module, for ``tanh`` & co.).
  Parameters are read as attributes (``self.k``) and are sympy symbols (or
  numbers) while ``equations`` runs.

Flows marked ``linear=False`` (friction) are part of the nonlinear time-domain
residual only; linear analyses leave them out (documented per component).

The framework never names a component: it only reads these declarations.
Component modules must not import sympy at module level (the warm, cached
path of the CLI does not import sympy at all).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from .ports import PortKind


@dataclass(frozen=True)
class Param:
    """A component parameter.

    ``unit``: pint unit string of the SI value (``"N*m/rad"``).
    ``default``: value used when the file omits it (``None`` = required).
    ``positive``/``nonnegative``: bounds checked at load time.
    ``expression``: the value is an expression of ``t`` (sources), SI units.
    """

    unit: str = ""
    default: Any = None
    positive: bool = False
    nonnegative: bool = False
    expression: bool = False
    doc: str = ""


@dataclass
class FlowTerm:
    node: str
    expr: Any
    linear: bool = True


class Component:
    """Base class of all components.  Subclasses only declare."""

    ports: ClassVar[dict[str, PortKind]] = {}
    internal: ClassVar[dict[str, PortKind]] = {}
    parameters: ClassVar[dict[str, Param]] = {}
    #: one-line summary used by ``hpsnet components`` and error messages
    summary: ClassVar[str] = ""

    def __init__(self, name: str, values: dict[str, Any]):
        self.name = name
        self.values = dict(values)  # parameter name -> SI float / symbol / expression text

    # -- introspection -------------------------------------------------------
    @classmethod
    def type_name(cls) -> str:
        mod = cls.__module__.split(".")[-1]
        return f"{mod}.{cls.__name__}"

    def node_kinds(self) -> dict[str, PortKind]:
        out = dict(self.ports)
        out.update(self.internal)
        return out

    def equations(self, eq: "Equations") -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<{self.type_name()} {self.name}>"


@dataclass
class Equations:
    """The context a component writes its equations into.

    Created by the assembler for one component; maps the component's port
    and internal-node names to the network's node symbols.
    """

    component: Component
    nodes: dict[str, str]            # local port/internal name -> node id
    symbols: dict[str, tuple]        # node id -> (x, v, a) sympy symbols
    t: Any
    sym: Any                          # the sympy module
    flows: list[FlowTerm] = field(default_factory=list)
    constraints: list[Any] = field(default_factory=list)

    def _node(self, port: str) -> str:
        try:
            return self.nodes[port]
        except KeyError:
            raise KeyError(f"{self.component!r} has no port or internal node {port!r}") from None

    def x(self, port: str):
        return self.symbols[self._node(port)][0]

    def v(self, port: str):
        return self.symbols[self._node(port)][1]

    def a(self, port: str):
        return self.symbols[self._node(port)][2]

    def flow(self, port: str, expr, *, linear: bool = True) -> None:
        self.flows.append(FlowTerm(self._node(port), expr, linear))

    def constraint(self, expr) -> None:
        self.constraints.append(expr)
