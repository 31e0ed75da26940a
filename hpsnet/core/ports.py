"""Port kinds: the physical domains a port can belong to.

Each kind has an *across* (potential) variable shared by all ports on a node
and a *through* (flow) variable; flows are positive INTO the component and
sum to zero at a node (Kirchhoff/d'Alembert).  ``mechanical`` kinds carry
inertia and become degrees of freedom; the hydraulic kind carries pressure.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PortKind:
    name: str
    potential: str
    potential_unit: str
    flow: str
    flow_unit: str
    mechanical: bool


ROT = PortKind("rot", "angle", "rad", "torque", "N*m", True)
TRANS = PortKind("trans", "displacement", "m", "force", "N", True)
HYD = PortKind("hyd", "pressure", "Pa", "flow", "m^3/s", False)

KINDS = {k.name: k for k in (ROT, TRANS, HYD)}
