"""Ideal mechanical transformers between a rotational and a translational node.

They tie the potentials (x = N·φ) and, being ideal (no inertia, no loss),
their flows are the constraint reactions: τ = −N·F, so power is conserved.
The framework eliminates the constrained node; this is what produces the
K_P/N², K_P/N, l·K_TR, l²·K_TR entries of the thesis's Table 3.1.
:class:`VariableRackPinion` is configuration-dependent (φ = G(x), nonlinear): the framework
eliminates its pinion-side node exactly (see :mod:`hpsnet.assembly.mechanics`).
"""
from hpsnet.model.component import Component, Param
from hpsnet.core.ports import ROT, TRANS


class RackPinion(Component):
    """Rack and pinion: x_rack = N·φ_pinion, N in m/rad (rack travel per pinion radian).

    Beware the thesis's Table 4.1 value "1.04e-4 m/rad": see models/hps_typical.toml.
    """

    summary = "rack-pinion gear x = N·φ"
    ports = {"pinion": ROT, "rack": TRANS}
    parameters = {"N": Param("m/rad", positive=True, doc="rack travel per pinion angle")}

    def equations(self, eq):
        eq.constraint(eq.x("rack") - self.N * eq.x("pinion"))


class Lever(Component):
    """Lever/steering arm: x = l·φ (tie-rod end travel per wheel steer angle)."""

    summary = "lever / steering arm x = l·φ"
    ports = {"rot": ROT, "trans": TRANS}
    parameters = {"l": Param("m", positive=True, doc="arm length")}

    def equations(self, eq):
        eq.constraint(eq.x("trans") - self.l * eq.x("rot"))


class VariableRackPinion(Component):
    """Variable-ratio rack and pinion (thesis 6.2): N(x) = dx/dφ, a table of the rack position x.

    The exact holonomic constraint: dφ = dx/N(x), so φ_pinion = G(x_rack) with
    G(x) = ∫₀ˣ dξ/N(ξ) (``ratio.integral(reciprocal=True)``, G' = 1/N).  The framework eliminates
    the pinion-side node (the constraint is explicit in it, φ − G(x) = 0): the node coordinates
    become nonlinear in the DOFs, the velocity φ̇ = ẋ/N(x), the acceleration φ̈ = ẍ/N − N'ẋ²/N²,
    and the reactions τ = F·N(x) (ideal: no inertia, no loss, power conserved).  Linear analyses
    linearise about a configuration (``hpsnet modal --at rack=X``; without it, about x = 0).

    Two slips of the thesis this avoids (eq 6.1 and the "re-determined at every time step" scheme
    of 6.3.4): eq 6.1 writes the mesh twist as θ_P − x_R/N(x_R), which is not the kinematics of a
    variable ratio (the pinion angle is ∫dx/N, not x/N(x); the two agree only for constant N),
    and re-determining the matrices with N frozen per step drops the velocity terms
    (N'ẋ²/N² above) of the exact constraint.
    """

    summary = "variable-ratio rack-pinion gear dx/dφ = N(x) (table of the rack position)"
    ports = {"pinion": ROT, "rack": TRANS}
    parameters = {"ratio": Param("m/rad", positive=True, table=("m",),
                                 doc="rack travel per pinion angle N(x) = dx/dφ against the rack position x")}

    def equations(self, eq):
        G = self.ratio.integral(reciprocal=True)
        eq.constraint(eq.x("pinion") - G(eq.x("rack")))
