"""Simplified steering tyre (thesis Fig. 3.6, eqs 3.6–3.12).

The rigid wheel (an Inertia on ``wheel_rot``) is joined to the contact patch
(internal DOF ``patch``, inertia J_patch) by the tyre's twist spring/damper;
the patch is loaded by ground friction (time domain only; linear analyses
leave it out, as they leave out every friction).  Laterally, the wheel centre
(``wheel_lat``) is held to the ground by the tyre's lateral stiffness/damping
(eq 3.8).

Ground friction, option ``ground``:

* ``"tanh"`` (default, thesis eq 3.11): T = T_g·tanh(β·φ̇_patch) -- the full
  scrub torque as soon as the patch moves;
* ``"bristle"``: the parking torque builds up with the patch's rotation, as a
  tyre's does while its tread deflects before the whole footprint slides
  (Dahl's friction model, smoothed): T = T_g·z, with the internal variable
  z (|z| ≤ 1) obeying φ_slide·ż = φ̇·(1 − z·tanh(β·φ̇)).  From rest, turning
  one way, z = 1 − exp(−φ/φ_slide): the torque reaches 63 % of T_g after
  φ_slide of patch rotation and its initial stiffness is T_g/φ_slide; on a
  reversal it unloads through the same stiffness (hysteresis, no jump).
  The thesis's model has no such build-up, but its results show one: its
  torsion-bar twist "keeps increasing until the 1.0 second mark" at 3 rad/s.
* ``"stribeck"``: the bristle build-up above with a sliding friction that
  FALLS with the patch's speed (velocity weakening, Stribeck):
  T = T_g·z·μ(φ̇)/μ_s,  μ(φ̇)/μ_s = r + (1 − r)·exp(−(φ̇/ω_s)²),
  r = ``stribeck_ratio`` (μ_k/μ_s), ω_s = ``stribeck_speed``.  The factor acts
  at once (the sliding part of the footprint carries μ(v_slip)·pressure); at a
  patch speed φ̇ it is a negative damper T_g·z·(1 − r)·(2φ̇/ω_s²)·exp(−(φ̇/ω_s)²)
  on the patch, zero at rest and growing with the steering rate while
  φ̇ < ω_s/√2 -- with z's build-up, what makes a fast parking manoeuvre
  shudder, a faster one earlier, and a slow one not at all.  Rubber on a dry
  road loses part of its static (stick) friction once the footprint slides
  (stick-slip of the tread, the tyre side of parking "judder"); the thesis
  names "friction between the road and tyres" among the causes of shudder
  (ch. 2) but models none of it.  r = 1 is ``"bristle"``.
"""
from hpsnet.model.component import Component, Option, Param
from hpsnet.core.ports import ROT, TRANS

from ._partial import smoothed_coulomb, spring_damper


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
        "phi_slide": Param("rad", default=0.035, positive=True,
                           doc="ground = bristle/stribeck: patch rotation over which the ground torque builds up (63 %)"),
        "stribeck_ratio": Param("", default=1.0, positive=True,
                                doc="ground = stribeck: kinetic/static friction ratio mu_k/mu_s (1: no weakening)"),
        "stribeck_speed": Param("rad/s", default=0.6, positive=True,
                                doc="ground = stribeck: patch speed over which the friction falls from mu_s towards mu_k"),
    }
    options = {"ground": Option(("tanh", "bristle", "stribeck"), "tanh",
                                "ground friction: full scrub torque at once (tanh), built up over phi_slide (bristle), "
                                "or built up and falling with the sliding speed (stribeck)")}

    def equations(self, eq):
        tw = spring_damper(self.k_twist, self.d_twist, eq.x("wheel_rot") - eq.x("patch"), eq.v("wheel_rot") - eq.v("patch"))
        eq.flow("wheel_rot", tw)
        eq.flow("patch", -tw + self.J_patch * eq.a("patch"))
        w = eq.v("patch")
        if self.ground in ("bristle", "stribeck"):
            z = eq.variable("z")
            eq.residual(self.phi_slide * eq.der(z) - w * (1 - z * eq.sym.tanh(self.beta * w)))
            if self.ground == "stribeck":
                r = self.stribeck_ratio
                mu = r + (1 - r) * eq.sym.exp(-(w / self.stribeck_speed) ** 2)
                eq.flow("patch", self.T_ground * z * mu, linear=False)
            else:
                eq.flow("patch", self.T_ground * z, linear=False)
        else:
            eq.flow("patch", smoothed_coulomb(eq.sym, self.T_ground, self.beta, w), linear=False)
        eq.flow("wheel_lat", spring_damper(self.k_lat, self.d_lat, eq.x("wheel_lat"), eq.v("wheel_lat")))

    def frequency(self, eq):
        """Nothing beyond the linear mechanical part (M, C, K): the ground friction, and with it the
        bristle state z, is time-domain only like every friction."""
