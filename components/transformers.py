"""Ideal mechanical transformers between a rotational and a translational node.

They tie the potentials (x = N·φ) and, being ideal (no inertia, no loss),
their flows are the constraint reactions: τ = −N·F, so power is conserved.
The framework eliminates the constrained node; this is what produces the
K_P/N², K_P/N, l·K_TR, l²·K_TR entries of the thesis's Table 3.1.
"""
from hpsnet.component import Component, Param
from hpsnet.ports import ROT, TRANS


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
