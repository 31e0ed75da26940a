"""Simplified steering tyre (thesis Fig. 3.6, eqs 3.6–3.12).

The rigid wheel (an Inertia on ``wheel_rot``) is joined to the contact patch
(internal DOF ``patch``, inertia J_patch) by the tyre's twist spring/damper;
the patch is loaded by ground friction T_g·tanh(β·φ̇_patch) (time domain
only).  Laterally, the wheel centre (``wheel_lat``) is held to the ground by
the tyre's lateral stiffness/damping (eq 3.8).
"""
from hpsnet.component import Component, Param
from hpsnet.ports import ROT, TRANS


class Tyre(Component):
    summary = "tyre: twist spring to a contact-patch DOF, lateral spring to ground, ground friction"
    ports = {"wheel_rot": ROT, "wheel_lat": TRANS}
    internal = {"patch": ROT}
    parameters = {
        "k_twist": Param("N*m/rad", positive=True, doc="tyre twist stiffness (wheel to patch)"),
        "d_twist": Param("N*m*s/rad", default=0.0, nonnegative=True, doc="tyre twist damping"),
        "J_patch": Param("kg*m^2", positive=True, doc="contact patch inertia about the steer axis"),
        "k_lat": Param("N/m", positive=True, doc="lateral stiffness, wheel centre to ground"),
        "d_lat": Param("N*s/m", default=0.0, nonnegative=True, doc="lateral damping"),
        "T_ground": Param("N*m", default=0.0, nonnegative=True, doc="ground friction torque amplitude on the patch"),
        "beta": Param("s/rad", default=1000.0, positive=True, doc="tanh sharpness of the ground friction"),
    }

    def equations(self, eq):
        tw = self.k_twist * (eq.x("wheel_rot") - eq.x("patch")) + self.d_twist * (eq.v("wheel_rot") - eq.v("patch"))
        eq.flow("wheel_rot", tw)
        eq.flow("patch", -tw + self.J_patch * eq.a("patch"))
        eq.flow("patch", self.T_ground * eq.sym.tanh(self.beta * eq.v("patch")), linear=False)
        eq.flow("wheel_lat", self.k_lat * eq.x("wheel_lat") + self.d_lat * eq.v("wheel_lat"))
