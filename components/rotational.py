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
