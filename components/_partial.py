"""Partial components: the structure and physics several library components share.

Like Modelica's partial models (``Modelica.Mechanics.Rotational.Interfaces.PartialCompliant``
and its translational twin), these classes are not types a model file can name: the
library lists only classes defined in its public modules, and this module's name starts
with ``_`` (see :func:`hpsnet.model.library.available`).  A concrete component subclasses one
of them and only declares its ports (the domain), parameters (names, units, docs),
summary and docstring; the equations are written here, once, for every domain.

:class:`PartialCompliant` is the two-port element: ports ``a`` and ``b`` of one kind,
the relative potential Δx = x_a − x_b and velocity Δv = ẋ_a − ẋ_b, and equal and
opposite flows -- ``f`` into the component at ``a``, ``−f`` at ``b`` (flows are
positive INTO the component).  This is Modelica's PartialCompliant with the sense of
the relative variable reversed (Modelica: φ_rel = φ_b − φ_a, τ at flange_b, −τ at
flange_a): hpsnet states an element's law as the flow into ``a`` driven by ``a``
relative to ``b``, the way its components and the thesis's equations are written.

The laws themselves (:func:`spring_damper`, :func:`smoothed_coulomb`) are plain
functions, so a component whose element is not a two-port of its own (the tyre's twist
spring to its contact patch, its ground friction) states the same physics with them.

No sympy at module level (see :mod:`hpsnet.model.component`).
"""
from typing import ClassVar

from hpsnet.model.component import Component


# -- laws ---------------------------------------------------------------------------
def spring_damper(k, d, dx, dv):
    """Linear spring with a parallel viscous damper: f = k·Δx + d·Δv."""
    return k * dx + d * dv


def smoothed_coulomb(sym, amplitude, beta, dv):
    """Coulomb friction smoothed by a tanh: f = amplitude·tanh(β·Δv)."""
    return amplitude * sym.tanh(beta * dv)


# -- two-port base ---------------------------------------------------------------------
class PartialCompliant(Component):
    """Two ports ``a``, ``b`` of one kind with equal and opposite flows driven by their
    relative motion.

    A subclass declares ``ports = {"a": KIND, "b": KIND}`` and its parameters, and
    writes :meth:`law` -- the flow ``f`` into ``a`` (``−f`` into ``b``) -- with
    :meth:`dx` and :meth:`dv`.  ``linear_flow = False`` marks the flows as nonlinear
    (time-domain residual only; linear analyses leave them out, as for friction).
    """

    #: the flows take part in linear analyses (``False``: time-domain residual only)
    linear_flow: ClassVar[bool] = True

    @staticmethod
    def dx(eq):
        """Relative potential x_a − x_b."""
        return eq.x("a") - eq.x("b")

    @staticmethod
    def dv(eq):
        """Relative velocity ẋ_a − ẋ_b (s·(x_a − x_b) in the frequency domain)."""
        return eq.v("a") - eq.v("b")

    def law(self, eq):  # pragma: no cover - abstract
        """The flow into the component at ``a``."""
        raise NotImplementedError

    def equations(self, eq):
        f = self.law(eq)
        eq.flow("a", f, linear=self.linear_flow)
        eq.flow("b", -f, linear=self.linear_flow)


class PartialSpringDamper(PartialCompliant):
    """Linear spring ``k`` with a parallel viscous damper ``d``: f = k·Δx + d·Δv.

    The subclass declares the parameters ``k`` and ``d`` (with its domain's units).
    """

    def law(self, eq):
        return spring_damper(self.k, self.d, self.dx(eq), self.dv(eq))


class PartialFriction(PartialCompliant):
    """Coulomb friction, smoothed: f = amplitude·tanh(β·Δv).

    Nonlinear: part of the time-domain residual only; linear (modal, frequency-domain)
    analyses leave it out.  The subclass declares ``beta`` and the amplitude parameter,
    and names the latter in ``amplitude`` (``"T0"`` for a torque, ``"F0"`` for a force).
    """

    linear_flow = False
    #: name of the parameter holding the friction amplitude
    amplitude: ClassVar[str] = ""

    def law(self, eq):
        return smoothed_coulomb(eq.sym, getattr(self, self.amplitude), self.beta, self.dv(eq))
