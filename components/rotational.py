"""Rotational mechanics: angle φ [rad] across, torque τ [N·m] through.

Spring and Friction declare only ports and parameters: their equations are the
two-port laws of :mod:`components._partial`, shared with the other mechanical domain.
"""
from hpsnet.model.component import Component, Param
from hpsnet.core.ports import ROT

from . import _partial


class Inertia(Component):
    """Rigid rotor: τ = J·φ̈.  Its node is a degree of freedom named after it."""

    summary = "rotational inertia J on one flange (a DOF)"
    ports = {"flange": ROT}
    parameters = {"J": Param("kg*m^2", positive=True, doc="moment of inertia")}

    def equations(self, eq):
        eq.flow("flange", self.J * eq.a("flange"))


class Spring(_partial.PartialSpringDamper):
    """Torsional spring with a parallel viscous damper: τ_a = k(φa−φb) + d(φ̇a−φ̇b)."""

    summary = "torsional spring k with parallel damper d"
    ports = {"a": ROT, "b": ROT}
    parameters = {
        "k": Param("N*m/rad", nonnegative=True, doc="torsional stiffness"),
        "d": Param("N*m*s/rad", default=0.0, nonnegative=True, doc="parallel damping"),
    }


class Fixed(Component):
    """Fixed rotational reference: φ = 0 (the torque is the reaction)."""

    summary = "rotational ground, φ = 0"
    ports = {"flange": ROT}

    def equations(self, eq):
        eq.constraint(eq.x("flange"))


class TorqueSource(Component):
    """Applied torque τ(t) acting on the node (positive in the +φ sense)."""

    summary = "applied torque τ(t)"
    ports = {"flange": ROT}
    parameters = {"tau": Param("N*m", default="0", expression=True, doc="torque, expression of t [N·m]")}

    def equations(self, eq):
        eq.flow("flange", -self.tau)


class SpeedSource(Component):
    """Prescribed angular speed ω(t): φ(t) = ∫₀ᵗ ω dt (φ(0) = 0).

    The node's angle is then prescribed and its torque is a reaction (an
    output).  In linear free-vibration analyses a prescribed node is fixed.
    """

    summary = "prescribed angular speed ω(t) (angle = its integral)"
    ports = {"flange": ROT}
    parameters = {"omega": Param("rad/s", default="0", expression=True, doc="speed, expression of t [rad/s]")}

    def equations(self, eq):
        s = eq.sym
        tau = s.Dummy("tau")
        eq.constraint(eq.x("flange") - s.integrate(self.omega.subs(eq.t, tau), (tau, 0, eq.t)))


class Friction(_partial.PartialFriction):
    """Coulomb friction between two flanges, smoothed: τ_a = T0·tanh(β(φ̇a−φ̇b)).

    Nonlinear: part of the time-domain residual only.  Linear (modal,
    frequency-domain) analyses leave it out, as the thesis does for free
    vibration (a stuck dry contact has no defined small-signal stiffness).
    """

    summary = "smoothed Coulomb friction T0·tanh(β·Δω)"
    ports = {"a": ROT, "b": ROT}
    parameters = {
        "T0": Param("N*m", nonnegative=True, doc="friction torque amplitude"),
        "beta": Param("s/rad", default=1000.0, positive=True, doc="tanh sharpness (thesis: 1000)"),
    }
    amplitude = "T0"          # the parameter PartialFriction's law scales


class HardStop(_partial.PartialHardStop):
    """Two-sided angular stop (Modelica ``ElastoGap``, Simscape's Rotational Hard Stop): the relative
    angle φ_a − φ_b is free in [lower, upper]; beyond, a contact torque k·penⁿ + d·ṗen that never
    pulls, C¹ over ``width`` (:func:`components._partial.contact_force`).  A rotary valve's torsion-bar
    (fail-safe) stop: ``a`` on the input shaft, ``b`` on the pinion -- past it the wheel drives the
    pinion directly.

    Linear analyses linearise it at their operating point: open there, it contributes nothing; in
    contact, its tangent stiffness and damping (they say which).
    """

    summary = "two-sided angular stop: free in [lower, upper], C1 contact k*pen^n + d*pen' beyond, never pulling"
    ports = {"a": ROT, "b": ROT}
    position_unit = "rad"
    parameters = {
        "lower": Param("rad", doc="lower bound of phi_a - phi_b"),
        "upper": Param("rad", doc="upper bound of phi_a - phi_b"),
        "k": Param("N*m/rad", positive=True, doc="contact stiffness (for n != 1: an SI number, N*m/rad^n)"),
        "d": Param("N*m*s/rad", default=0.0, nonnegative=True, doc="contact damping"),
        "n": Param("", default=1, doc="contact torque exponent (>= 1)"),
        "width": Param("rad", default=1e-5, positive=True,
                       doc="penetration over which the contact comes in (C1 onset; exact law beyond it)"),
    }
