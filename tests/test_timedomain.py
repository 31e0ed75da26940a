"""Time-domain engine: analytic mechanical cases, hand-written valve-cylinder RHS (eqs 3.20-3.27),
Jacobian vs finite differences, lumped pipe vs the exact transfer matrix, scenarios and bad input."""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from hpsnet.analysis import timedomain as td
from hpsnet.analysis.timedomain.initial import state_scales
from hpsnet.cli.app import main
from hpsnet.core.errors import ModelError

ROOT = Path(__file__).resolve().parents[1]
RHO, BETA, NU = 816.0, 1.613e9, 7e-6
FLUID = f"""
[fluid]
density = "{RHO} kg/m^3"
bulk_modulus = "{BETA} Pa"
kinematic_viscosity = "{NU} m^2/s"
"""


M, K, D, F0 = 2.0, 800.0, 4.0, 10.0
MSD = f"""
[model]
name = "msd"
[components.mass]
type = "translational.Mass"
m = "{M} kg"
[components.spring]
type = "translational.Spring"
k = "{K} N/m"
d = "{D} N*s/m"
[components.ground]
type = "translational.Fixed"
[components.force]
type = "translational.ForceSource"
F = "0"
[[connections]]
ports = ["mass.flange", "spring.a", "force.flange"]
[[connections]]
ports = ["spring.b", "ground.flange"]

[analysis.signals]
spring_force = "spring.k*mass + spring.d*mass.v"

[scenarios.step]
t_end = 1.0
rtol = 1e-8
set = {{ "force.F" = "10" }}

[scenarios.sine]
t_end = 1.5
rtol = 1e-8
set = {{ "force.F" = "{F0}*sin(30*t)" }}

[scenarios.blowup]
t_end = 1.0
set = {{ "force.F" = "1/(0.3 - t)**3" }}
"""


def test_step_force_closed_form(write_model):
    res = td.simulate(write_model(MSD), "step")
    wn = math.sqrt(K / M)
    z = D / (2 * math.sqrt(K * M))
    wd = wn * math.sqrt(1 - z * z)
    t = res.t
    x = F0 / K * (1 - np.exp(-z * wn * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t)))
    assert np.max(np.abs(res["mass"] - x)) < 1e-5 * F0 / K
    assert res.columns[:2] == ["mass", "mass.v"]
    np.testing.assert_allclose(res["spring_force"], K * res["mass"] + D * res["mass.v"], rtol=1e-12, atol=1e-12)
    assert res.t[1] - res.t[0] == pytest.approx(1 / 20000)


def test_sine_force_closed_form(write_model):
    res = td.simulate(write_model(MSD), "sine")
    w = 30.0
    # x'' + 2 z wn x' + wn^2 x = (F0/M) sin(w t), x(0) = x'(0) = 0
    c, k, m = D, K, M
    den = (k - m * w * w) ** 2 + (c * w) ** 2
    A = F0 * (k - m * w * w) / den          # sin coefficient of the particular solution
    B = -F0 * c * w / den                   # cos coefficient
    s = -c / (2 * m)
    wd = math.sqrt(k / m - s * s)
    # homogeneous e^{st}(C1 cos wd t + C2 sin wd t): x(0) = B + C1 = 0, x'(0) = A w + s C1 + wd C2 = 0
    C1 = -B
    C2 = -(A * w + s * C1) / wd
    t = res.t
    x = A * np.sin(w * t) + B * np.cos(w * t) + np.exp(s * t) * (C1 * np.cos(wd * t) + C2 * np.sin(wd * t))
    assert np.max(np.abs(res["mass"] - x)) < 1e-5 * np.max(np.abs(x))


def test_undamped_chain_conserves_energy(write_model):
    k1, k2, k3, m1, m2, m3 = 1e4, 2e4, 5e3, 1.0, 2.0, 0.5
    text = f"""
[model]
name = "chain"
[components.m1]
type = "translational.Mass"
m = "{m1} kg"
[components.m2]
type = "translational.Mass"
m = "{m2} kg"
[components.m3]
type = "translational.Mass"
m = "{m3} kg"
[components.s1]
type = "translational.Spring"
k = "{k1} N/m"
[components.s2]
type = "translational.Spring"
k = "{k2} N/m"
[components.s3]
type = "translational.Spring"
k = "{k3} N/m"
[components.g]
type = "translational.Fixed"
[[connections]]
ports = ["g.flange", "s1.a"]
[[connections]]
ports = ["s1.b", "m1.flange", "s2.a"]
[[connections]]
ports = ["s2.b", "m2.flange", "s3.a"]
[[connections]]
ports = ["s3.b", "m3.flange"]
[analysis.signals]
energy = "m1.m*m1.v**2/2 + m2.m*m2.v**2/2 + m3.m*m3.v**2/2 + s1.k*m1**2/2 + s2.k*(m2 - m1)**2/2 + s3.k*(m3 - m2)**2/2"
[scenarios.free]
t_end = 0.5
rtol = 1e-8
initial = {{ m1 = 0.01, m3 = -0.02, "m2.v" = 0.5 }}
"""
    res = td.simulate(write_model(text), "free")
    e = res["energy"]
    e0 = 0.5 * k1 * 0.01 ** 2 + 0.5 * k2 * 0.01 ** 2 + 0.5 * k3 * 0.02 ** 2 + 0.5 * m2 * 0.25
    assert e[0] == pytest.approx(e0, rel=1e-12)
    assert np.max(np.abs(e - e0)) / e0 < 1e-6
    assert np.std(res["m1"]) > 1e-3     # it does move


def _driven(omega: str, k: float) -> str:
    """A spring driven by a SpeedSource against ground, beside an independent held rotor."""
    return f"""
[model]
name = "driven"
[components.drive]
type = "rotational.SpeedSource"
omega = "{omega}"
[components.spring]
type = "rotational.Spring"
k = "{k} N*m/rad"
[components.ground]
type = "rotational.Fixed"
[components.rotor]
type = "rotational.Inertia"
J = "0.1 kg*m^2"
[components.holder]
type = "rotational.Spring"
k = "10 N*m/rad"
[components.ground2]
type = "rotational.Fixed"
[[connections]]
ports = ["drive.flange", "spring.a"]
[[connections]]
ports = ["spring.b", "ground.flange"]
[[connections]]
ports = ["rotor.flange", "holder.a"]
[[connections]]
ports = ["holder.b", "ground2.flange"]
[analysis.signals]
drive_angle = "drive.flange"
[scenarios.run]
t_end = 0.5
"""


def test_speed_source_reaction_is_k_omega_t(write_model):
    k, w = 50.0, 2.0
    res = td.simulate(write_model(_driven(str(w), k)), "run")
    np.testing.assert_allclose(res["drive.torque"], k * w * res.t, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res["drive_angle"], w * res.t, rtol=1e-12, atol=1e-15)
    assert "rotor" in res.columns and "drive" not in res.columns


def test_speed_source_with_a_ramped_speed(write_model):
    """omega = ramp(0, 0.2, 0, 3): the prescribed angle is the integral of a Piecewise (its
    generated code uses Min/Max); angle and reaction follow the closed form."""
    k = 50.0
    res = td.simulate(write_model(_driven("ramp(0, 0.2, 0, 3)", k)), "run")
    t = res.t
    angle = np.where(t < 0.2, 7.5 * t ** 2, 0.3 + 3.0 * (t - 0.2))      # ∫ ramp: 15·t²/2, then 3 rad/s
    np.testing.assert_allclose(res["drive_angle"], angle, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res["drive.torque"], k * angle, rtol=1e-9, atol=1e-10)


# ----------------------------------------------------------------------------- valve-cylinder-mass by hand
VC = dict(Q=1.2e-4, Cd=0.7, B1=0.3e-3, B2=0.385e-3, W1=2.5e-3, W2=8e-3, R=0.011, phi_key=0.035, Ap=8.8e-4, V=1e-4,
          m=20.0, k=5e4, d=300.0, w=0.02)
VALVE_CYL = f"""
[model]
name = "valve_cylinder"
{FLUID}
[components.pump]
type = "hydraulic.Pump"
flow = "{VC['Q']} m^3/s"
ripple = 0
[components.valve]
type = "hydraulic.OpenCentreValve"
Cd = {VC['Cd']}
B1 = "{VC['B1']} m"
B2 = "{VC['B2']} m"
W1 = "{VC['W1']} m"
W2 = "{VC['W2']} m"
R = "{VC['R']} m"
phi_key = "{VC['phi_key']} rad"
area_min = "1e-14 m^2"
phi_smooth = "1e-12 rad"
p_transition = "1e-3 Pa"
[components.tank]
type = "hydraulic.Tank"
[components.cylinder]
type = "hydraulic.Cylinder"
piston_area = "{VC['Ap']} m^2"
volume = "{VC['V']} m^3"
[components.rack]
type = "translational.Mass"
m = "{VC['m']} kg"
[components.load]
type = "translational.Spring"
k = "{VC['k']} N/m"
d = "{VC['d']} N*s/m"
[components.frame]
type = "translational.Fixed"
[components.input]
type = "rotational.SpeedSource"
omega = "{VC['w']}"
[components.sleeve_ground]
type = "rotational.Fixed"
[[connections]]
ports = ["pump.out", "valve.P"]
[[connections]]
ports = ["valve.T", "tank.port"]
[[connections]]
ports = ["valve.A", "cylinder.A"]
[[connections]]
ports = ["valve.B", "cylinder.B"]
[[connections]]
ports = ["cylinder.rod", "rack.flange", "load.a"]
[[connections]]
ports = ["cylinder.housing", "load.b", "frame.flange"]
[[connections]]
ports = ["input.flange", "valve.spool"]
[[connections]]
ports = ["valve.sleeve", "sleeve_ground.flange"]
[analysis.signals]
twist_angle = "valve.spool - valve.sleeve"
boost_force = "cylinder.piston_area*(cylinder.A - cylinder.B)"
cylinder_pressure = "cylinder.A - cylinder.B"
supply = "valve.P"
[scenarios.run]
t_end = 0.15
"""


def _area_closing(phi):
    """Eq 3.27 (continuous form, see hydraulic._closing_area)."""
    c = VC
    if phi <= c["phi_key"]:
        return c["B1"] * c["W1"] + (c["B2"] - c["R"] * phi) * c["W2"]
    a_key = c["B1"] * c["W1"] + (c["B2"] - c["R"] * c["phi_key"]) * c["W2"]
    return a_key - c["R"] * (phi - c["phi_key"]) * c["W1"]


def _q(A, dp):
    """Eq 3.20 (signed)."""
    return VC["Cd"] * A * math.copysign(math.sqrt(2 * abs(dp) / RHO), dp)


def _hand_rhs(t, x, v, pA, pB):
    """Eqs 3.21-3.26 for the four-orifice bridge with the supply pressure solved from Q = q1 + q2 (3.21, 3.23)."""
    from scipy.optimize import brentq

    c = VC
    phi = c["w"] * t
    A1, A2 = _area_closing(-phi), _area_closing(phi)     # opening, closing
    def qs(ps):
        return _q(A1, ps - pA) + _q(A2, ps - pB) - c["Q"]
    ps = brentq(qs, max(pA, pB) - 1e7, max(pA, pB) + 1e8, xtol=1e-12, rtol=1e-15)
    q1, q2 = _q(A1, ps - pA), _q(A2, ps - pB)
    q3, q4 = _q(A1, pB - 0.0), _q(A2, pA - 0.0)
    VA = VB = c["V"] / 2
    dpA = BETA / VA * (q1 - q4 - c["Ap"] * v)            # 3.26 per chamber (Q_L = q1 - q4, 3.22)
    dpB = BETA / VB * (q2 - q3 + c["Ap"] * v)
    acc = (c["Ap"] * (pA - pB) - c["k"] * x - c["d"] * v) / c["m"]
    return np.array([v, acc, dpA, dpB]), ps


def test_generated_rhs_and_jacobian_equal_hand_written(write_model):
    ct = td.compiled(write_model(VALVE_CYL), "run")
    assert ct.states[:2] == ["rack", "rack.v"]
    assert len(ct.algebraic) == 1          # the supply node: no capacitance -> inner Newton (index 1)
    prob = ct.problem()
    ia, ib = ct.states.index("valve.A"), ct.states.index("valve.B")
    rng = np.random.default_rng(1)
    for t in (0.1, 0.5, 1.2, 2.5):         # twist 2 mrad .. 50 mrad: both branches of eq 3.27
        y = np.zeros(4)
        y[0], y[1] = rng.normal(0, 1e-3), rng.normal(0, 1e-2)
        y[ia], y[ib] = 2e6 + rng.normal(0, 2e5), 1e6 + rng.normal(0, 2e5)
        f = prob.rhs(t, y)
        fh, ps = _hand_rhs(t, y[0], y[1], y[ia], y[ib])
        order = [0, 1, ia, ib]
        np.testing.assert_allclose(f[order], fh, rtol=1e-9, atol=1e-12 * np.max(np.abs(fh)))
        assert prob.z[0] == pytest.approx(ps, rel=1e-10)
        # Jacobian: implicit-function form vs central differences of the hand-written RHS
        J = prob.jac(t, y).toarray()
        Jh = np.zeros((4, 4))
        for j, (k, h) in enumerate(zip(order, (1e-7, 1e-6, 10.0, 10.0))):
            args = [y[0], y[1], y[ia], y[ib]]
            ap, am = list(args), list(args)
            ap[j] += h
            am[j] -= h
            Jh[:, j] = (_hand_rhs(t, *ap)[0] - _hand_rhs(t, *am)[0]) / (2 * h)
        Jo = J[np.ix_(order, order)]
        colscale = np.max(np.abs(Jh), axis=0)
        assert np.all(np.abs(Jo - Jh) <= 2e-5 * np.abs(Jh) + 1e-6 * colscale[None, :]), (Jo, Jh)


def test_valve_cylinder_simulates_and_boosts(write_model):
    res = td.simulate(write_model(VALVE_CYL), "run")
    assert res.complete
    # twisting the spool opens P->A: chamber A pressurises, the rack moves +, the load spring balances it
    assert res["cylinder_pressure"][-1] > 0
    assert res["rack"][-1] > 0
    np.testing.assert_allclose(res["boost_force"], VC["Ap"] * res["cylinder_pressure"], rtol=1e-12)
    assert set(["twist_angle", "boost_force", "cylinder_pressure", "valve.A", "valve.B", "pump.out", "valve.T"]) <= set(res.columns)
    np.testing.assert_allclose(res["valve.T"], 0.0)


# ----------------------------------------------------------------------------- hydraulic demo: Jacobian vs FD
def _demo_with_scenario(write_model):
    text = (ROOT / "models" / "hps_hydraulic_demo.toml").read_text()
    text += """
[components.driver]
type = "rotational.TorqueSource"
tau = "0"
"""
    text = text.replace('ports = ["steering_wheel.flange", "torsion_bar.a", "valve.spool"]',
                        'ports = ["steering_wheel.flange", "torsion_bar.a", "valve.spool", "driver.flange"]')
    text += """
[analysis.signals]
twist_angle = "valve.spool - valve.sleeve"
boost_force = "cylinder.piston_area*(cylinder.A - cylinder.B)"
cylinder_pressure = "cylinder.A - cylinder.B"

[scenarios.ramp]
t_end = 0.1
set = { "driver.tau" = "ramp(0, 0.05, 0, 2)" }
"""
    return write_model(text, "demo.toml")


def test_jacobian_matches_finite_differences_on_demo(write_model):
    ct = td.compiled(_demo_with_scenario(write_model), "ramp")
    prob = ct.problem()
    y0 = td.initial_state(prob, ct.scenario)
    scale = state_scales(ct, y0)
    rng = np.random.default_rng(3)
    y = y0 + 0.05 * scale * rng.normal(size=y0.size)
    y[0] += 0.02     # a twisted valve
    t = 0.0123
    J = prob.jac(t, y).toarray()
    Jfd = np.zeros_like(J)
    for j in range(y.size):
        h = 1e-6 * scale[j]
        yp, ym = y.copy(), y.copy()
        yp[j] += h
        ym[j] -= h
        Jfd[:, j] = (prob.rhs(t, yp) - prob.rhs(t, ym)) / (2 * h)
    err = np.abs(J - Jfd) * scale[None, :]
    ref = np.abs(Jfd) * scale[None, :]
    tol = 1e-5 * np.max(ref, axis=1, keepdims=True) + 1e-300
    assert np.all(err <= tol), np.max(err / tol)
    # the pattern is sparse
    assert prob.jac(t, y).nnz < 0.2 * y.size ** 2


def test_demo_ramp_builds_pressure(write_model):
    res = td.simulate(_demo_with_scenario(write_model), "ramp")
    assert res["twist_angle"][-1] > 0.01
    assert res["boost_force"][-1] > 50
    assert res.stats["wall_s"] < 10


# ----------------------------------------------------------------------------- lumped pipe vs exact transfer matrix
def test_lumped_pipe_matches_exact_transfer_matrix(write_model):
    from hpsnet.components.hydraulic import equivalent_bulk_modulus

    L, ri, e, E = 0.4, 0.005, 0.004, 2.1e11
    Q, alpha, vanes, rpm = 1.0e-4, 0.02, 10, 900.0
    area, Cd, pt = 4e-6, 0.7, 1e9           # p_transition >> dp: a linear (laminar) load
    text = f"""
[model]
name = "pipe_test"
{FLUID}
[components.pump]
type = "hydraulic.Pump"
flow = "{Q} m^3/s"
ripple = {alpha}
vanes = {vanes}
speed_rpm = "{rpm} rpm"
[components.line]
type = "hydraulic.Pipe"
length = "{L} m"
inner_radius = "{ri} m"
wall_thickness = "{e} m"
wall_modulus = "{E} Pa"
[components.load]
type = "hydraulic.Orifice"
area = "{area} m^2"
Cd = {Cd}
p_transition = "{pt} Pa"
[components.tank]
type = "hydraulic.Tank"
[[connections]]
ports = ["pump.out", "line.a"]
[[connections]]
ports = ["line.b", "load.a"]
[[connections]]
ports = ["load.b", "tank.port"]
[scenarios.ripple]
t_end = 0.08
rtol = 1e-7
"""
    res = td.simulate(write_model(text), "ripple")
    f = vanes * rpm / 60
    w = 2 * math.pi * f
    t = res.t
    sel = t >= t[-1] - 6 / f       # six whole periods at the end
    p = res["pump.out"][sel]
    X = np.column_stack([np.sin(w * t[sel]), np.cos(w * t[sel]), np.ones(sel.sum())])
    cs = np.linalg.lstsq(X, p, rcond=None)[0]
    amp_sim = math.hypot(cs[0], cs[1])
    # exact: [p_b; -q_b] = T [p_a; q_a], outflow at b = G p_b (linearised orifice at the mean drop)
    mu = RHO * NU
    A = math.pi * ri ** 2
    be = equivalent_bulk_modulus(BETA, ri, ri + e, E, 0.3)
    Rp, Lp, Cp = 8 * mu / (math.pi * ri ** 4), RHO / A, A / be
    s = 1j * w
    gam = np.sqrt(Cp * s * (Lp * s + Rp))
    Zc = (Lp * s + Rp) / gam
    T11 = T22 = np.cosh(gam * L)
    T12 = -Zc * np.sinh(gam * L)
    T21 = -np.sinh(gam * L) / Zc
    k0 = Cd * area * math.sqrt(2 / RHO)
    pbar = cs[2]
    dp = pbar - Rp * L * Q
    G = k0 * (pt ** 2 - dp ** 2 / 2 + dp ** 2) / (dp ** 2 + pt ** 2) ** 1.25   # d/d(dp) of dp/(dp^2+pt^2)^(1/4)
    qa = Q * alpha
    pa = (G * T12 + T22) * qa / (-(T21 + G * T11))
    amp_exact = abs(pa)
    assert amp_sim == pytest.approx(amp_exact, rel=0.01)


# ----------------------------------------------------------------------------- CLI and bad input
def test_cli_csv_header_and_json(tmp_path, capsys, write_model):
    path = str(write_model(VALVE_CYL))
    out = tmp_path / "r.csv"
    rc = main(["simulate", path, "--scenario", "run", "--t-end", "0.05", "--out", str(out), "--json"])
    assert rc == 0
    import json

    j = json.loads(capsys.readouterr().out)
    assert j["t_end"] == 0.05 and j["samples"] == 1001
    assert "boost_force" in j["extrema"]
    head = out.read_text().splitlines()[0].split(",")
    assert head[:3] == ["t", "rack", "rack.v"]
    assert {"twist_angle", "boost_force", "cylinder_pressure", "valve.A"} <= set(head)
    png = tmp_path / "r.png"
    assert main(["simulate", path, "--scenario", "run", "--t-end", "0.02", "--plot", str(png)]) == 0
    assert png.stat().st_size > 1000


def _err(run_cli, argv):
    rc, _, err = run_cli(argv)
    assert rc == 2
    return err


def test_unknown_scenario_suggests(write_model, run_cli):
    err = _err(run_cli, ["simulate", write_model(MSD), "--scenario", "stepp"])
    assert "unknown scenario 'stepp'" in err and "did you mean 'step'" in err


def test_bad_expression_and_unknown_names(write_model, run_cli):
    bad = MSD.replace('set = { "force.F" = "10" }', 'set = { "force.F" = "10*sin(30*t" }')
    err = _err(run_cli, ["simulate", write_model(bad), "--scenario", "step"])
    assert "[scenarios.step] set 'force.F'" in err and "cannot parse" in err
    bad = MSD.replace('set = { "force.F" = "10" }', 'set = { "force.F" = "10*omega" }')
    err = _err(run_cli, ["simulate", write_model(bad, "b2.toml"), "--scenario", "step"])
    assert "unknown name" in err and "omega" in err
    bad = MSD.replace('set = { "force.F" = "10" }', 'set = { "forse.F" = "10" }')
    err = _err(run_cli, ["simulate", write_model(bad, "b3.toml"), "--scenario", "step"])
    assert "unknown component 'forse'" in err and "did you mean 'force'" in err
    bad = MSD.replace('set = { "force.F" = "10" }', 'set = { "force.G" = "10" }')
    err = _err(run_cli, ["simulate", write_model(bad, "b4.toml"), "--scenario", "step"])
    assert "no parameter 'G'" in err
    bad = MSD.replace('spring_force = "spring.k*mass + spring.d*mass.v"', 'spring_force = "spring.k*mas"')
    err = _err(run_cli, ["simulate", write_model(bad, "b5.toml"), "--scenario", "step"])
    assert "signals 'spring_force'" in err and "mas" in err and "did you mean 'mass'" in err


def test_t_end_must_be_positive(write_model, run_cli):
    path = write_model(MSD)
    err = _err(run_cli, ["simulate", path, "--scenario", "step", "--t-end", "0"])
    assert "t_end must be > 0" in err
    bad = MSD.replace("t_end = 1.0\nrtol = 1e-8", "t_end = -1.0\nrtol = 1e-8", 1)
    err = _err(run_cli, ["simulate", write_model(bad, "neg.toml"), "--scenario", "step"])
    assert "[scenarios.step] t_end" in err and "must be > 0" in err


def test_integration_failure_keeps_partial_file(tmp_path, write_model, run_cli):
    path = write_model(MSD)
    out = tmp_path / "res.csv"
    err = _err(run_cli, ["simulate", path, "--scenario", "blowup", "--out", str(out)])
    assert "integration failed at t = 0.29" in err or "integration failed at t = 0.3" in err
    assert "mass" in err                       # names the state that blew up
    assert not out.exists()                    # never a truncated file under the real name
    part = tmp_path / "res.partial.csv"
    assert part.exists() and "partial results up to" in err
    data = np.loadtxt(part, delimiter=",", skiprows=1)
    assert data[-1, 0] > 0.28 and np.all(np.isfinite(data[:, 1]))
    with pytest.raises(td.IntegrationError) as ei:
        td.simulate(path, "blowup")
    assert ei.value.partial is not None and not ei.value.partial.complete
    assert 0.28 < ei.value.t_reached <= 0.3
