"""tyre.Tyre with ground = "bristle": the ground torque builds up with the patch's rotation (Dahl, smoothed).

Closed form of φ_slide·ż = φ̇·(1 − z·tanh(β·φ̇)) while the patch slides one way (tanh = ±1):
turning forward from z = 0:  z = 1 − exp(−φ/φ_slide);
after a reversal at (φ1, z1): z = (1 + z1)·exp(−(φ1 − φ)/φ_slide) − 1.
The wheel is driven at a constant speed through a stiff, damped twist spring, so the twist torque
k·(θ_w − φ) equals the ground torque T_g·z up to the patch's inertia (checked to 1 %).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from hpsnet.analysis import timedomain as td
from hpsnet.analysis.modal import analyse
from hpsnet.assembly.system import mechanical

TG, PHS, K, OMEGA, T_REV = 30.0, 0.05, 2.0e4, 0.2, 1.0

MODEL = f"""
[model]
name = "bristle"
[components.wheel]
type = "rotational.Inertia"
J = "0.5 kg*m^2"
[components.tyre]
type = "tyre.Tyre"
k_twist = "{K} N*m/rad"
d_twist = "20 N*m*s/rad"
J_patch = "0.01 kg*m^2"
k_lat = "1e5 N/m"
T_ground = "{TG} N*m"
ground = "bristle"
phi_slide = "{PHS} rad"
[components.lat]
type = "translational.Fixed"
[components.driver]
type = "rotational.SpeedSource"
omega = "{OMEGA}"
[[connections]]
ports = ["driver.flange", "wheel.flange", "tyre.wheel_rot"]
[[connections]]
ports = ["tyre.wheel_lat", "lat.flange"]

[analysis.signals]
twist_torque = "tyre.k_twist*(tyre.wheel_rot - tyre.patch)"
bristle = "tyre.z"

[scenarios.forward]
t_end = 0.8
rtol = 1e-7
[scenarios.reverse]
t_end = 1.8
rtol = 1e-7
set = {{ "driver.omega" = "step({T_REV}, {OMEGA}, -{OMEGA})" }}
"""


@pytest.fixture
def path(write_model):
    return str(write_model(MODEL, "bristle.toml"))


def test_build_up_follows_the_closed_form(path):
    r = td.simulate(path, "forward")
    phi, z, tq = r["tyre.patch"], r["bristle"], r["twist_torque"]
    m = r.t > 0.05                              # past the start-up transient of the stiff twist spring
    zc = 1 - np.exp(-phi[m] / PHS)
    assert np.max(np.abs(z[m] - zc)) < 1e-3
    assert np.max(np.abs(tq[m] - TG * z[m])) < 0.01 * TG
    # after several phi_slide the full scrub torque is developed
    assert phi[-1] / PHS > 3 and abs(tq[-1] / TG - (1 - math.exp(-phi[-1] / PHS))) < 0.01


def test_reversal_unloads_through_the_same_stiffness(path):
    r = td.simulate(path, "reverse")
    phi, z = r["tyre.patch"], r["bristle"]
    i1 = int(np.searchsorted(r.t, T_REV))
    phi1, z1 = phi[i1], z[i1]
    assert z1 > 0.9
    m = r.t > T_REV + 0.05
    zc = (1 + z1) * np.exp(-(phi1 - phi[m]) / PHS) - 1
    assert np.max(np.abs(z[m] - zc)) < 2e-3
    assert z[-1] < -0.9                          # sliding the other way: the torque has reversed


def test_linear_analyses_leave_the_bristle_out(path):
    """Like every friction, the ground contact is time-domain only: the patch's free mode is the
    twist spring alone (ω² = k/J_patch with the wheel prescribed)."""
    cm = mechanical(path, use_cache=False)
    M, C, K_ = cm.matrices()
    f = analyse(M, C, K_, cm.dofs).frequencies_hz
    assert np.allclose(sorted(f), [math.sqrt(K / 0.01) / (2 * math.pi)], rtol=1e-9)
