"""Translational mechanics: displacement x [m] across, force F [N] through.

Spring and Friction declare only ports and parameters: their equations are the
two-port laws of :mod:`components._partial`, shared with the other mechanical domain.
"""
from hpsnet.model.component import Component, Param
from hpsnet.core.ports import TRANS

from . import _partial


class Mass(Component):
    """Rigid mass: F = m·ẍ.  Its node is a degree of freedom named after it."""

    summary = "mass m on one flange (a DOF)"
    ports = {"flange": TRANS}
    parameters = {"m": Param("kg", positive=True, doc="mass")}

    def equations(self, eq):
        eq.flow("flange", self.m * eq.a("flange"))


class Spring(_partial.PartialSpringDamper):
    """Linear spring with a parallel viscous damper: F_a = k(xa−xb) + d(ẋa−ẋb)."""

    summary = "linear spring k with parallel damper d"
    ports = {"a": TRANS, "b": TRANS}
    parameters = {
        "k": Param("N/m", nonnegative=True, doc="stiffness"),
        "d": Param("N*s/m", default=0.0, nonnegative=True, doc="parallel damping"),
    }


class Fixed(Component):
    """Fixed translational reference: x = 0."""

    summary = "translational ground, x = 0"
    ports = {"flange": TRANS}

    def equations(self, eq):
        eq.constraint(eq.x("flange"))


class ForceSource(Component):
    """Applied force F(t) acting on the node (positive in the +x sense)."""

    summary = "applied force F(t)"
    ports = {"flange": TRANS}
    parameters = {"F": Param("N", default="0", expression=True, doc="force, expression of t [N]")}

    def equations(self, eq):
        eq.flow("flange", -self.F)


class Friction(_partial.PartialFriction):
    """Coulomb friction between two flanges, smoothed: F_a = F0·tanh(β(ẋa−ẋb)).

    Nonlinear: time-domain residual only; linear analyses leave it out.
    """

    summary = "smoothed Coulomb friction F0·tanh(β·Δv)"
    ports = {"a": TRANS, "b": TRANS}
    parameters = {
        "F0": Param("N", nonnegative=True, doc="friction force amplitude"),
        "beta": Param("s/m", default=1000.0, positive=True, doc="tanh sharpness (thesis: 1000)"),
    }
    amplitude = "F0"          # the parameter PartialFriction's law scales
