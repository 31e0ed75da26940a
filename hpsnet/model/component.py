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
  numbers) while ``equations`` runs; a table parameter (``Param(..., table=("m",))``)
  is a callable: ``self.ratio(x)`` is the table at ``x`` (see :mod:`hpsnet.core.tables`;
  ``self.ratio.integral(reciprocal=True)(x)`` = ∫_0^x dξ/N(ξ) and
  ``self.ratio.inverse_integral(reciprocal=True)(phi)`` its inverse, 1-D).

Flows marked ``linear=False`` (friction) are part of the nonlinear time-domain
residual only; linear analyses leave them out (documented per component).

Internal unknowns and equations (hydraulic lines, reaction flows):

* ``eq.variable(name)`` -- an internal unknown of the component (a sympy
  symbol named ``component.name``, unique per component); ``eq.der(var)`` is
  its time derivative (a symbol ``component.name'``);
* ``eq.residual(expr)`` -- an equation ``expr = 0`` owned by the component
  (an ODE when it contains ``eq.der``/``eq.v``, else algebraic);
* ``eq.frozen(expr)`` -- ``expr`` in the time domain, but a constant (its
  operating-point value) when the equations are linearised: a way to leave a
  dependence out of a small-signal model (the thesis's constant valve
  impedance, eq 5.13).

Frequency domain: a component may define ``frequency(self, eq)``; linear
frequency-domain analyses then use it INSTEAD of linearising ``equations``.
There ``eq.s`` is the Laplace variable, ``eq.x(port)`` the phasor of the port's
potential, ``eq.v = s·x``, ``eq.a = s²·x``, ``eq.der(var) = s·var``, and
``eq.variable``/``eq.residual``/``eq.flow`` work as in the time domain but may
be entire transcendental functions of ``s``.  ``eq.cosh_sqrt(z)`` and
``eq.sinhc_sqrt(z)`` (= cosh√z and sinh√z/√z, both entire in z: no branch of
the square root) are the building blocks of distributed lines.
Components that define ``frequency`` should still write their small-signal
``frequency`` about the same operating point that ``equations`` give.

A :class:`Param` with ``fluid="density"`` (etc.) takes its value from the
model's ``[fluid]`` table when the component does not give it.

The framework never names a component: it only reads these declarations.
Component modules must not import sympy at module level (the warm, cached
path of the CLI does not import sympy at all).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from hpsnet.core.ports import PortKind


@dataclass(frozen=True)
class Param:
    """A component parameter.

    ``unit``: pint unit string of the SI value (``"N*m/rad"``).
    ``default``: value used when the file omits it (``None`` = required).
    ``positive``/``nonnegative``: bounds checked at load time.
    ``expression``: the value is an expression of ``t`` (sources), SI units.
    ``table``: the value is a 1-D or 2-D lookup table of arguments with these SI units.
    """

    unit: str = ""
    default: Any = None
    positive: bool = False
    nonnegative: bool = False
    expression: bool = False
    doc: str = ""
    #: name of the model's ``[fluid]`` entry that supplies the value when the
    #: component omits it (``"density"``, ``"bulk_modulus"``, ...)
    fluid: str | None = None
    #: a lookup table (:mod:`hpsnet.core.tables`): the SI units of its axes, ``("m",)`` for a 1-D table
    #: of an argument in m, ``("rad", "m/s")`` for a 2-D one; ``unit`` is the unit of its values.
    #: In ``equations`` the parameter is a callable, ``self.ratio(x)`` (x in SI) a sympy expression
    #: that differentiates analytically; a plain number given for it is a constant table.
    table: tuple | None = None


@dataclass(frozen=True)
class Option:
    """A non-numeric, structural choice of a component (``boundary = "flow"``).

    ``choices``: the allowed values (strings or booleans); ``default``: used
    when the file omits it.  Options are not parameters: they are no symbols,
    they select the form of the equations.  The value is an attribute of the
    component (``self.boundary``) and is in ``self.values``.
    """

    choices: tuple = ()
    default: Any = None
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
    #: structural choices ``{name: Option(...)}`` (not symbols)
    options: ClassVar[dict[str, "Option"]] = {}
    #: named operating-point inputs that are the difference of two mechanical port
    #: potentials, ``{"twist": ("spool", "sleeve")}`` (used by steady-state analyses)
    operating_inputs: ClassVar[dict[str, tuple[str, str]]] = {}
    #: one-line summary used by ``hpsnet components`` and error messages
    summary: ClassVar[str] = ""

    def __init__(self, name: str, values):
        self.name = name
        #: parameter name -> SI value (``None`` for an expression), options included: a read-only
        #: view of the model's single value store (:class:`hpsnet.model.model.ComponentValues`)
        self.values = values
        for oname, opt in self.options.items():
            setattr(self, oname, self.values.get(oname, opt.default))

    @classmethod
    def validate(cls, values: dict[str, Any]) -> list[tuple[str, str]]:
        """Checks beyond the declared bounds: ``[(parameter, message), ...]`` (empty = fine).

        ``values``: parameter name -> SI float (``None`` for expressions), options included.
        """
        return []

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
    #: internal unknowns (sympy symbols) in declaration order
    variables: list[Any] = field(default_factory=list)
    #: equations expr = 0 owned by the component
    residuals: list[Any] = field(default_factory=list)
    #: the Laplace variable in a frequency-domain context, else ``None``
    s: Any = None
    #: set by linear analyses that linearise ``equations`` (``eq.frozen`` then marks its argument)
    linearising: bool = False

    def _node(self, port: str) -> str:
        try:
            return self.nodes[port]
        except KeyError:
            raise KeyError(f"{self.component!r} has no port or internal node {port!r}") from None

    def x(self, port: str):
        return self.symbols[self._node(port)][0]

    def v(self, port: str):
        if self.s is not None:
            return self.s * self.symbols[self._node(port)][0]
        return self.symbols[self._node(port)][1]

    def a(self, port: str):
        if self.s is not None:
            return self.s ** 2 * self.symbols[self._node(port)][0]
        return self.symbols[self._node(port)][2]

    @property
    def frequency_domain(self) -> bool:
        return self.s is not None

    def variable(self, name: str):
        """A new internal unknown ``component.name`` of this component."""
        full = f"{self.component.name}.{name}"
        if any(v.name == full for v in self.variables):
            from hpsnet.core.errors import ModelError

            raise ModelError(f"internal variable {name!r} declared twice", where=f"component {self.component.name!r}")
        v = self.sym.Symbol(full)
        self.variables.append(v)
        return v

    def der(self, var):
        """Time derivative of an internal variable (``s·var`` in the frequency domain)."""
        if self.s is not None:
            return self.s * var
        return self.sym.Symbol(var.name + "'")

    def residual(self, expr) -> None:
        self.residuals.append(expr)

    def frozen(self, expr):
        """``expr`` held at its operating-point value by linearisation (identity otherwise)."""
        if not self.linearising:
            return expr
        return self.sym.Function("frozen")(expr)

    def cosh_sqrt(self, z):
        """cosh(√z), entire in z."""
        from hpsnet.core.special import special

        return special()[0](z)

    def sinhc_sqrt(self, z):
        """sinh(√z)/√z, entire in z (= 1 at z = 0)."""
        from hpsnet.core.special import special

        return special()[1](z)

    def flow(self, port: str, expr, *, linear: bool = True) -> None:
        self.flows.append(FlowTerm(self._node(port), expr, linear))

    def constraint(self, expr) -> None:
        self.constraints.append(expr)
