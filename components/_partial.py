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

The laws themselves (:func:`spring_damper`, :func:`smoothed_coulomb`, :func:`contact_force`)
are plain functions, so a component whose element is not a two-port of its own (the tyre's
twist spring to its contact patch, its ground friction) states the same physics with them.

:class:`PartialHardStop` is the elastic gap with two bounds (Modelica's ``ElastoGap``,
Simscape's Translational/Rotational Hard Stop): free between ``lower`` and ``upper``,
beyond them a contact force that never pulls, C¹ so that a stiff integrator steps through
the contact on its analytic Jacobian (see :func:`contact_force`).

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


def smooth_onset(sym, x, width):
    """0 for x ≤ 0, x for x ≥ width, and the C¹ cubic x²(2w − x)/w² between (value and slope
    match at both ends; monotone; never above x).  Exactly zero -- with a zero derivative --
    for x ≤ 0: a linearisation there sees nothing.  Returns the ``Piecewise``."""
    return sym.Piecewise((0, x <= 0), (x ** 2 * (2 * width - x) / width ** 2, x < width), (x, True))


def _power(x, n, width):
    """xⁿ where it matters (x > 0), real and finite with finite derivatives everywhere: generated code evaluates
    every piece of a ``Piecewise`` (its common sub-expressions are hoisted), so a negative x to a fractional
    power (complex) or 0 to a negative power (the derivative's n·xⁿ⁻¹) must not appear.  An integer n: xⁿ as
    it is; otherwise (x² + ε²)^(n/2) with ε = 1e-12·width -- xⁿ to a relative 1e-24 wherever x ≥ width."""
    if getattr(n, "is_Integer", False) or (isinstance(n, (int, float)) and float(n).is_integer()):
        return x ** int(n)
    return (x ** 2 + (width * 1e-12) ** 2) ** (n / 2)


def contact_force(sym, pen, rate, k, d, n, width):
    """The push of a one-sided compliant contact (≥ 0): max(k·penⁿ + d·ṗen, 0), made C¹.

    ``pen``: the penetration (> 0 in contact), ``rate`` its time derivative, ``width`` the
    penetration over which the contact comes in.  Three C¹ pieces (hand-written: no library
    states a C¹ ElastoGap; Modelica's is C⁰ in the damping and C¹ only in the spring):

    * the spring acts on the rounded penetration ψ = :func:`smooth_onset` (pen, width): k·ψⁿ,
      which is k·penⁿ exactly once pen ≥ width (for n = 1 the bare k·pen has a kink at 0);
    * the damper comes in with the smoothstep σ = 3ξ² − 2ξ³ of ξ = pen/width (1 for
      pen ≥ width): d·ṗen·σ, so the force does not jump when the contact starts at a speed;
    * the sum f is clipped so the contact never pulls, C¹: :func:`smooth_onset` (f, F_w) with
      the force scale F_w = k·widthⁿ -- f itself wherever f ≥ F_w.

    Zero, with zero derivatives, for pen ≤ 0 (free), written as one flat ``Piecewise`` in
    the penetration (no ``Piecewise`` inside a condition).  With n ≥ 1 every piece is C¹, and
    so is the whole.  The errors against the sharp law are confined to pen < width and to
    f < F_w: for an impact they scale with width/pen_max.
    """
    xi = pen / width
    f_in = k * _power(pen ** 2 * (2 * width - pen) / width ** 2, n, width) + d * rate * xi ** 2 * (3 - 2 * xi)
    f_out = k * _power(pen, n, width) + d * rate
    fw = k * width ** n

    def clip(f):
        return f ** 2 * (2 * fw - f) / fw ** 2

    inside = pen < width
    return sym.Piecewise(
        (0, pen <= 0),
        (0, sym.And(inside, f_in <= 0)), (clip(f_in), sym.And(inside, f_in < fw)), (f_in, inside),
        (0, f_out <= 0), (clip(f_out), f_out < fw), (f_out, True))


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


class PartialHardStop(PartialCompliant):
    """Two-sided elastic gap (Modelica ``ElastoGap``, twice): the relative position Δx = x_a − x_b
    is free between ``lower`` and ``upper``; beyond ``upper`` the penetration is Δx − upper,
    beyond ``lower`` it is lower − Δx, and the contact pushes back with :func:`contact_force`
    (k·penⁿ + d·ṗen, never pulling, C¹ over ``width``).

    The flow into ``a`` is f = F(Δx − upper, Δv) − F(lower − Δx, −Δv): ``a`` is pushed back
    towards the gap from either side, ``b`` the other way.  Linear analyses linearise it at
    their operating point like any other flow: at rest inside the gap it contributes exactly
    nothing (zero force, zero stiffness and damping); in contact (a bound that excludes the
    reference position Δx = 0) its tangent stiffness k·n·penⁿ⁻¹ and damping d.
    :meth:`linear_note` says which.

    The subclass declares the parameters ``lower``, ``upper``, ``k``, ``d``, ``n`` and
    ``width`` with its domain's units, and names the position unit in ``position_unit``.
    """

    position_unit: ClassVar[str] = ""

    @classmethod
    def validate(cls, values):
        lo, hi = values.get("lower"), values.get("upper")
        if lo is not None and hi is not None and not lo < hi:
            return [("lower", f"must be below upper: lower = {lo:g}, upper = {hi:g} {cls.position_unit}")]
        n = values.get("n")
        if n is not None and n < 1:
            return [("n", f"the contact exponent must be >= 1 (a C1 contact force), got {n:g}")]
        return []

    def law(self, eq):
        sym, dx, dv = eq.sym, self.dx(eq), self.dv(eq)

        def push(pen, rate):
            return contact_force(sym, pen, rate, self.k, self.d, self.n, self.width)

        return push(dx - self.upper, dv) - push(self.lower - dx, -dv)

    def linear_note(self, at):
        """What linear analyses see of this stop at their linearisation point (``at.x(port)``:
        a port's potential there; None when the analysis does not fix it)."""
        xa, xb = at.x("a"), at.x("b")
        if xa is None or xb is None:
            return None
        v, u = self.values, self.position_unit
        dx = xa - xb
        pen = max(dx - v["upper"], v["lower"] - dx)
        if pen <= 0:
            return (f"open at the linearisation point (relative position {dx:g} {u} inside [{v['lower']:g}, {v['upper']:g}]): "
                    "no stiffness or damping in linear analyses")
        return (f"IN CONTACT at the linearisation point (penetration {pen:g} {u}): linear analyses include its tangent "
                f"stiffness k*n*pen^(n-1) and damping d")
