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


class HardStop(_partial.PartialHardStop):
    """Two-sided end stop (Modelica ``ElastoGap``, Simscape's Translational Hard Stop): the relative
    position x_a − x_b is free in [lower, upper]; beyond, a contact force k·penⁿ + d·ṗen that never
    pulls, C¹ over ``width`` (:func:`components._partial.contact_force`).  A rack end stop: ``a`` on
    the rack, ``b`` on the housing.

    Linear analyses linearise it at their operating point: open there, it contributes nothing; in
    contact, its tangent stiffness and damping (they say which).
    """

    summary = "two-sided end stop: free in [lower, upper], C1 contact k*pen^n + d*pen' beyond, never pulling"
    ports = {"a": TRANS, "b": TRANS}
    position_unit = "m"
    parameters = {
        "lower": Param("m", doc="lower bound of x_a - x_b"),
        "upper": Param("m", doc="upper bound of x_a - x_b"),
        "k": Param("N/m", positive=True, doc="contact stiffness (for n != 1: an SI number, N/m^n)"),
        "d": Param("N*s/m", default=0.0, nonnegative=True, doc="contact damping"),
        "n": Param("", default=1, doc="contact force exponent (>= 1; 1.5: Hertz)"),
        "width": Param("m", default=1e-5, positive=True,
                       doc="penetration over which the contact comes in (C1 onset; exact law beyond it)"),
    }
